//! The sparse (CSC) problem data shared by the Clarabel problems: `qp`'s two stages and the
//! attainable-range LPs. Both constrain the thrust the same way, `T f (+ …) = τ` then
//! `lb ≤ f ≤ ub`, with `b = [τ; ub; −lb]`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSettingsBuilder, SupportedConeT};

/// A CSC matrix from (row, col, value) triplets, in any order (they are sorted by column, then
/// row).
pub fn csc(rows: usize, cols: usize, mut entries: Vec<(usize, usize, f64)>) -> CscMatrix<f64> {
    entries.sort_by_key(|&(r, c, _)| (c, r));
    let mut colptr = vec![0usize; cols + 1];
    let mut rowval = Vec::with_capacity(entries.len());
    let mut nzval = Vec::with_capacity(entries.len());
    for &(r, c, v) in &entries {
        colptr[c + 1] += 1;
        rowval.push(r);
        nzval.push(v);
    }
    for c in 0..cols {
        colptr[c + 1] += colptr[c];
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

/// The triplets of the thrust columns (0..k) of the constraint rows `[T; I; −I]`: the
/// non-zeros of the row-major m × k `t` in rows 0..m (`T f … = τ`), then `f ≤ ub` in rows
/// m..m + k and `−f ≤ −lb` in rows m + k..m + 2k. Callers append their other columns.
pub fn bounded_thrust_rows(t: &[f64], m: usize, k: usize) -> Vec<(usize, usize, f64)> {
    let mut entries = Vec::with_capacity(m * k + 2 * k);
    for r in 0..m {
        for j in 0..k {
            if t[r * k + j] != 0.0 {
                entries.push((r, j, t[r * k + j]));
            }
        }
    }
    for j in 0..k {
        entries.push((m + j, j, 1.0));
        entries.push((m + k + j, j, -1.0));
    }
    entries
}

/// The cones of those rows: m equalities, then 2k inequalities.
pub fn bounded_thrust_cones(m: usize, k: usize) -> [SupportedConeT<f64>; 2] {
    [
        SupportedConeT::ZeroConeT(m),
        SupportedConeT::NonnegativeConeT(2 * k),
    ]
}

/// Writes `b = [τ; ub; −lb]` (m + 2k).
pub fn bounded_thrust_b(b: &mut [f64], tau: &[f64], lb: &[f64], ub: &[f64]) {
    let (m, k) = (tau.len(), lb.len());
    b[..m].copy_from_slice(tau);
    for j in 0..k {
        b[m + j] = ub[j];
        b[m + k + j] = -lb[j];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triplets_in_any_order_give_one_csc_matrix() {
        // [[1, 0, 2], [0, 3, 0]]: colptr [0, 1, 2, 3], rows [0, 1, 0].
        let a = csc(2, 3, vec![(0, 2, 2.0), (1, 1, 3.0), (0, 0, 1.0)]);
        assert_eq!(a.colptr, vec![0, 1, 2, 3]);
        assert_eq!(a.rowval, vec![0, 1, 0]);
        assert_eq!(a.nzval, vec![1.0, 3.0, 2.0]);
    }

    #[test]
    fn bounded_rows_are_t_then_plus_and_minus_identity() {
        // T = [1, 0] (m = 1, k = 2): column 0 holds T₀₀ = 1, +1 (row 1), −1 (row 3); column 1
        // holds +1 (row 2), −1 (row 4); the zero T₀₁ is left out.
        let a = csc(5, 2, bounded_thrust_rows(&[1.0, 0.0], 1, 2));
        assert_eq!(a.colptr, vec![0, 3, 5]);
        assert_eq!(a.rowval, vec![0, 1, 3, 2, 4]);
        assert_eq!(a.nzval, vec![1.0, 1.0, -1.0, 1.0, -1.0]);
        let mut b = [0.0; 5];
        bounded_thrust_b(&mut b, &[7.0], &[-1.0, -2.0], &[3.0, 4.0]);
        assert_eq!(b, [7.0, 3.0, 4.0, 1.0, 2.0]);
    }
}

/// The condensed slack stage's data (see the `qp` module doc), with Γ₀ = `gamma0`: the upper triangle of
/// P = 2(H/Γ₀ + TᵀΠT) as (row, col, value) triplets, and −2TᵀΠ (k × m row-major), so that
/// q = (−2TᵀΠ) τ.
pub fn condensed_slack(
    t: &[f64],
    m: usize,
    k: usize,
    weights: &[f64],
    priority: &[f64],
    gamma0: f64,
) -> (Vec<(usize, usize, f64)>, Vec<f64>) {
    let mut p = Vec::with_capacity(k * (k + 1) / 2);
    for j in 0..k {
        for i in 0..=j {
            let ttpt: f64 = (0..m)
                .map(|r| priority[r] * t[r * k + i] * t[r * k + j])
                .sum();
            let v = 2.0 * (ttpt + if i == j { weights[j] / gamma0 } else { 0.0 });
            if v != 0.0 {
                p.push((i, j, v));
            }
        }
    }
    let mut q_of_tau = vec![0.0; k * m];
    for j in 0..k {
        for r in 0..m {
            q_of_tau[j * m + r] = -2.0 * priority[r] * t[r * k + j];
        }
    }
    (p, q_of_tau)
}

/// Clarabel settings of `qp`'s problems: no output, no presolve, one thread, no iterative
/// refinement, this optimality and feasibility `tolerance` and at most `max_iterations`.
pub fn clarabel_settings(
    tolerance: f64,
    max_iterations: u32,
) -> Result<DefaultSettings<f64>, String> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .max_iter(max_iterations)
        .tol_gap_abs(tolerance)
        .tol_gap_rel(tolerance)
        .tol_feas(tolerance)
        .tol_ktratio(1e-8)
        .max_threads(1)
        .iterative_refinement_enable(false)
        .build()
        .map_err(|e| format!("clarabel settings: {e}"))
}
