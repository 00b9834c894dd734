//! The unconstrained closed-form methods — generalised inverse (eq. 8–10), SVD (eq. 11–16) and
//! Walsh matrix (eq. 17–23) — as one precomputed k × m map `f = P τ`, plus the saturation
//! policies that keep their output within limits.

use nalgebra::DMatrix;

use super::dense::{free_columns_least_squares, StackedWork};
use crate::config::SaturationPolicy;
use crate::dof::Dof;

/// Regularisation μ of the redistribution re-solve, relative to max|T|² / max H: the free
/// thrusters solve `min ‖T_F f_F − τ_r‖² + μ‖H_F^½ f_F‖²` by QR. Small enough not to bend a
/// well-posed solve (relative error ~μ), large enough to keep the answer unique and bounded
/// when the free thrusters no longer span every DOF.
pub const REDISTRIBUTE_REGULARISATION: f64 = 1e-12;

/// Relative tolerance of the Walsh structure test: |tᵢⱼ| equal within this fraction of the row.
pub const WALSH_TOLERANCE: f64 = 1e-9;

/// Weighted generalised inverse `T* = H⁻¹Tᵀ(T H⁻¹ Tᵀ)⁻¹` (eq. 8–9; eq. 10 when all weights
/// are equal). When `T H⁻¹ Tᵀ` is singular (a DOF lost to a thruster fault) it is the weighted
/// least-squares minimum-norm inverse `H^{-1/2} (T H^{-1/2})⁺` instead, computed by SVD.
pub fn weighted_pseudoinverse(t: &DMatrix<f64>, weights: &[f64]) -> DMatrix<f64> {
    let hinv = DMatrix::from_fn(t.ncols(), t.ncols(), |i, j| {
        if i == j {
            1.0 / weights[i]
        } else {
            0.0
        }
    });
    let hinv_tt = &hinv * t.transpose();
    let gram = t * &hinv_tt;
    if let Some(chol) = gram.clone().cholesky() {
        let inv = chol.inverse();
        let smax = gram.diagonal().max();
        // Accept the closed form only when it is well conditioned; otherwise use the SVD route.
        if inv.iter().all(|v| v.is_finite()) && inv.norm() * smax < 1e12 {
            return hinv_tt * inv;
        }
    }
    let sqrt_hinv = DMatrix::from_fn(t.ncols(), t.ncols(), |i, j| {
        if i == j {
            1.0 / weights[i].sqrt()
        } else {
            0.0
        }
    });
    let scaled = t * &sqrt_hinv;
    sqrt_hinv * svd_inverse(&scaled, crate::geometry::RANK_TOLERANCE)
}

/// `V S* Uᵀ` from `T = U S Vᵀ` (eq. 11–16): `S*` inverts the singular values above
/// `floor × σ_max` and zeroes the rest, so a near-singular T gives a bounded map.
pub fn svd_inverse(t: &DMatrix<f64>, floor: f64) -> DMatrix<f64> {
    let (m, k) = t.shape();
    if k == 0 {
        return DMatrix::zeros(0, m);
    }
    let svd = t.clone().svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u.as_ref(), svd.v_t.as_ref()) else {
        return DMatrix::zeros(k, m);
    };
    let smax = svd.singular_values.max();
    let mut p = DMatrix::zeros(k, m);
    for (idx, &s) in svd.singular_values.iter().enumerate() {
        if s > floor * smax && s > 0.0 {
            // p += v_idx · (1/s) · u_idxᵀ
            for i in 0..k {
                for j in 0..m {
                    p[(i, j)] += v_t[(idx, i)] * u[(j, idx)] / s;
                }
            }
        }
    }
    p
}

/// The Walsh matrix of order `n` (a power of two): Hadamard recursion `H₂ₙ = [[Hₙ, Hₙ], [Hₙ,
/// −Hₙ]]`, `H₁ = [1]`, rows reordered by sequency (number of sign changes), as in the paper's
/// appendix A.
pub fn walsh_matrix(n: usize) -> Vec<Vec<i8>> {
    assert!(
        n.is_power_of_two(),
        "Walsh matrix order must be a power of two"
    );
    let mut h: Vec<Vec<i8>> = vec![vec![1]];
    while h.len() < n {
        let size = h.len();
        let mut next = vec![vec![0i8; 2 * size]; 2 * size];
        for i in 0..size {
            for j in 0..size {
                next[i][j] = h[i][j];
                next[i][j + size] = h[i][j];
                next[i + size][j] = h[i][j];
                next[i + size][j + size] = -h[i][j];
            }
        }
        h = next;
    }
    let sign_changes = |row: &Vec<i8>| row.windows(2).filter(|w| w[0] != w[1]).count();
    h.sort_by_key(sign_changes);
    h
}

/// Builds the Walsh-method map `f = ¼ W_fᵀ Q⁻¹ τ` (eq. 17–23) for T, or says why T lacks the
/// structure. T is split into independent groups (DOF rows and thruster columns that share no
/// entries, like the paper's horizontal and vertical subsystems); each group must be one
/// thruster for one DOF, or exactly 4 thrusters whose rows are `qᵢ · wᵢ`, with wᵢ distinct
/// non-constant rows of W₄ (which makes T row-orthogonal).
pub fn walsh_inverse(
    t: &DMatrix<f64>,
    dofs: &[Dof],
    thruster_names: &[&str],
) -> Result<DMatrix<f64>, String> {
    let (m, k) = t.shape();
    let scale = t.amax().max(f64::MIN_POSITIVE);
    let nz = |i: usize, j: usize| t[(i, j)].abs() > WALSH_TOLERANCE * scale;
    let w4 = walsh_matrix(4);
    let mut p = DMatrix::zeros(k, m);
    // Connected components of the bipartite row/column graph.
    let mut row_group = vec![usize::MAX; m];
    let mut col_group = vec![usize::MAX; k];
    let mut groups = 0;
    for start in 0..m {
        if row_group[start] != usize::MAX {
            continue;
        }
        let mut stack = vec![(true, start)];
        row_group[start] = groups;
        while let Some((is_row, idx)) = stack.pop() {
            if is_row {
                for j in 0..k {
                    if nz(idx, j) && col_group[j] == usize::MAX {
                        col_group[j] = groups;
                        stack.push((false, j));
                    }
                }
            } else {
                for i in 0..m {
                    if nz(i, idx) && row_group[i] == usize::MAX {
                        row_group[i] = groups;
                        stack.push((true, i));
                    }
                }
            }
        }
        groups += 1;
    }
    if let Some(j) = col_group.iter().position(|&g| g == usize::MAX) {
        return Err(format!(
            "thruster {} acts on none of the configured DOFs",
            thruster_names[j]
        ));
    }
    for g in 0..groups {
        let rows: Vec<usize> = (0..m).filter(|&i| row_group[i] == g).collect();
        let cols: Vec<usize> = (0..k).filter(|&j| col_group[j] == g).collect();
        let row_names: Vec<&str> = rows.iter().map(|&i| dofs[i].name()).collect();
        let col_names: Vec<&str> = cols.iter().map(|&j| thruster_names[j]).collect();
        let what = format!(
            "the group {{{}}} driven by {{{}}}",
            row_names.join(", "),
            col_names.join(", ")
        );
        if cols.is_empty() {
            // A DOF no enabled thruster acts on (after a fault): nothing to allocate to it; the
            // allocator reports it as uncontrollable.
            continue;
        }
        if rows.len() == 1 && cols.len() == 1 {
            p[(cols[0], rows[0])] = 1.0 / t[(rows[0], cols[0])];
            continue;
        }
        if cols.len() != 4 {
            return Err(format!(
                "{what} has {} enabled thrusters; the Walsh method needs exactly 4 (or 1 thruster for 1 DOF)",
                cols.len()
            ));
        }
        if rows.len() > 3 {
            return Err(format!(
                "{what} has {} DOFs; 4 thrusters give at most 3 independent Walsh rows",
                rows.len()
            ));
        }
        let mut used = [false; 4];
        for &i in &rows {
            let q = t[(i, cols[0])].abs();
            let signs: Vec<i8> = cols
                .iter()
                .map(|&j| if t[(i, j)] >= 0.0 { 1 } else { -1 })
                .collect();
            if cols
                .iter()
                .any(|&j| (t[(i, j)].abs() - q).abs() > WALSH_TOLERANCE * q.max(scale))
            {
                let vals: Vec<String> = cols.iter().map(|&j| format!("{:.4}", t[(i, j)])).collect();
                return Err(format!(
                    "row {} of {what} is [{}]: the Walsh method needs entries of equal magnitude (identical, symmetrically placed thrusters)",
                    dofs[i].name(),
                    vals.join(", ")
                ));
            }
            // Match ±(row of W₄); the overall sign goes into qᵢ.
            let found = (1..4).find(|&r| {
                let same = w4[r].iter().zip(&signs).all(|(a, b)| a == b);
                let flipped = w4[r].iter().zip(&signs).all(|(a, b)| *a == -*b);
                !used[r] && (same || flipped)
            });
            let Some(r) = found else {
                return Err(format!(
                    "row {} of {what} has sign pattern [{}], which is not an unused non-constant row of the Walsh matrix W4, so T is not row-orthogonal",
                    dofs[i].name(),
                    signs.iter().map(|&x| if x > 0 { "+" } else { "-" }).collect::<Vec<_>>().join(", ")
                ));
            };
            used[r] = true;
            // tᵢⱼ = qᵢ wᵢⱼ with qᵢ = tᵢ₁/wᵢ₁ (signed), so fⱼ += ¼ wᵢⱼ τᵢ / qᵢ.
            let qi = t[(i, cols[0])] / w4[r][0] as f64;
            for (c, &j) in cols.iter().enumerate() {
                p[(j, i)] = 0.25 * w4[r][c] as f64 / qi;
            }
        }
    }
    Ok(p)
}

/// A precomputed linear map with a saturation policy and the buffers it needs.
#[derive(Clone, Debug)]
pub struct LinearEngine {
    m: usize,
    k: usize,
    /// P stored by columns (`p[j * k + i]` = P[i][j]), so that `f = Σⱼ P[:, j] τⱼ` runs k
    /// independent accumulations instead of k latency-bound dot products.
    p: Vec<f64>,
    /// m × k, row-major (for redistribution).
    b: Vec<f64>,
    policy: SaturationPolicy,
    /// √(μ hⱼ) per thruster.
    damping: Vec<f64>,
    fixed: Vec<bool>,
    free: Vec<usize>,
    residual: Vec<f64>,
    work: StackedWork,
}

impl LinearEngine {
    pub fn new(
        p: &DMatrix<f64>,
        b: &DMatrix<f64>,
        weights: Vec<f64>,
        policy: SaturationPolicy,
    ) -> LinearEngine {
        let (k, m) = p.shape();
        let bmax = b.amax();
        let hmax = weights.iter().cloned().fold(f64::MIN_POSITIVE, f64::max);
        let mu = REDISTRIBUTE_REGULARISATION * bmax * bmax / hmax;
        let damping = weights.iter().map(|h| (mu * h).sqrt()).collect();
        LinearEngine {
            m,
            k,
            p: (0..k * m).map(|x| p[(x % k, x / k)]).collect(),
            b: (0..m * k).map(|x| b[(x / k, x % k)]).collect(),
            policy,
            damping,
            fixed: vec![false; k],
            free: Vec::with_capacity(k),
            residual: vec![0.0; m],
            work: StackedWork::new(m, k),
        }
    }

    pub fn policy(&self) -> SaturationPolicy {
        self.policy
    }

    /// `f = P τ` made to respect `[lb, ub]` by the policy. Returns the redistribution rounds
    /// (0 for clip and scale).
    pub fn solve(&mut self, tau: &[f64], lb: &[f64], ub: &[f64], f: &mut [f64]) -> u32 {
        let (m, k) = (self.m, self.k);
        let f = &mut f[..k];
        f.iter_mut().for_each(|x| *x = 0.0);
        for (j, &t) in tau.iter().enumerate().take(m) {
            let col = &self.p[j * k..(j + 1) * k];
            for (fi, &pij) in f.iter_mut().zip(col) {
                *fi += pij * t;
            }
        }
        let mut rounds = 0;
        match self.policy {
            SaturationPolicy::Clip => {}
            SaturationPolicy::Scale => {
                // Largest λ ∈ [0, 1] with λ f within bounds (bounds contain 0 unless a rate
                // limit moved them; the final clamp covers that case).
                let mut lambda: f64 = 1.0;
                for i in 0..k {
                    if f[i] > ub[i] && f[i] > 0.0 {
                        lambda = lambda.min((ub[i] / f[i]).max(0.0));
                    } else if f[i] < lb[i] && f[i] < 0.0 {
                        lambda = lambda.min((lb[i] / f[i]).max(0.0));
                    }
                }
                for fi in f.iter_mut().take(k) {
                    *fi *= lambda;
                }
            }
            SaturationPolicy::Redistribute => {
                self.fixed.iter_mut().for_each(|x| *x = false);
                loop {
                    let mut newly = false;
                    for i in 0..k {
                        if !self.fixed[i] && (f[i] > ub[i] || f[i] < lb[i]) {
                            f[i] = f[i].max(lb[i]).min(ub[i]);
                            self.fixed[i] = true;
                            newly = true;
                        }
                    }
                    if !newly || self.fixed.iter().all(|&x| x) {
                        break;
                    }
                    rounds += 1;
                    // Re-solve the free thrusters for τ_r = τ − Σ_fixed tⱼ fⱼ as the stacked
                    // least squares min ‖[T_F; √μ H_F^½] f_F − [τ_r; 0]‖ (the weighted
                    // least-norm answer when T_F still spans τ_r).
                    self.free.clear();
                    self.free.extend((0..k).filter(|&j| !self.fixed[j]));
                    for r in 0..m {
                        let mut s = tau[r];
                        for j in 0..k {
                            if self.fixed[j] {
                                s -= self.b[r * k + j] * f[j];
                            }
                        }
                        self.residual[r] = s;
                    }
                    free_columns_least_squares(
                        &self.b,
                        m,
                        k,
                        &self.free,
                        None,
                        &self.damping,
                        &self.residual,
                        &mut self.work,
                        |j, x| f[j] = x,
                    );
                }
            }
        }
        for i in 0..k {
            f[i] = f[i].max(lb[i]).min(ub[i]);
        }
        rounds
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn as_i8(rows: &[[i8; 8]]) -> Vec<Vec<i8>> {
        rows.iter().map(|r| r.to_vec()).collect()
    }

    #[test]
    fn walsh_matrices_match_the_paper_appendix() {
        assert_eq!(walsh_matrix(2), vec![vec![1, 1], vec![1, -1]]);
        assert_eq!(
            walsh_matrix(4),
            vec![
                vec![1, 1, 1, 1],
                vec![1, 1, -1, -1],
                vec![1, -1, -1, 1],
                vec![1, -1, 1, -1]
            ]
        );
        let w8 = as_i8(&[
            [1, 1, 1, 1, 1, 1, 1, 1],
            [1, 1, 1, 1, -1, -1, -1, -1],
            [1, 1, -1, -1, -1, -1, 1, 1],
            [1, 1, -1, -1, 1, 1, -1, -1],
            [1, -1, -1, 1, 1, -1, -1, 1],
            [1, -1, -1, 1, -1, 1, 1, -1],
            [1, -1, 1, -1, -1, 1, -1, 1],
            [1, -1, 1, -1, 1, -1, 1, -1],
        ]);
        assert_eq!(walsh_matrix(8), w8);
    }

    #[test]
    fn walsh_matrix_is_orthogonal() {
        let w = walsh_matrix(8);
        for a in 0..8 {
            for b in 0..8 {
                let dot: i32 = (0..8).map(|j| (w[a][j] * w[b][j]) as i32).sum();
                assert_eq!(dot, if a == b { 8 } else { 0 });
            }
        }
    }
}
