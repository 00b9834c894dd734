//! Small dense kernels on caller-owned buffers, so that the hot path does not allocate.
//! Matrices are row-major slices unless a function says otherwise.

/// Slots of a cache kept per set of thrusters, the set a u64 bit mask (bit j: thruster j in
/// it): one slot per set for up to 8 thrusters (the set is the slot), else
/// [`SetSlots::LARGE`] slots direct-mapped by a hash of the set. Only for k ≤ 63, so that
/// `u64::MAX` is never a set and can mark an empty slot.
#[derive(Clone, Copy, Debug)]
pub struct SetSlots {
    count: usize,
    direct: bool,
}

impl SetSlots {
    pub const LARGE: usize = 32;

    pub fn new(k: usize) -> Option<SetSlots> {
        (k > 0 && k <= 63).then(|| SetSlots {
            count: if k <= 8 { 1 << k } else { SetSlots::LARGE },
            direct: k <= 8,
        })
    }

    pub fn count(&self) -> usize {
        self.count
    }

    /// The bit mask of the set of thrusters `set` (indices < 64).
    pub fn mask(set: &[usize]) -> u64 {
        set.iter().fold(0u64, |acc, &j| acc | (1u64 << j))
    }

    /// The slot of the set `mask`.
    pub fn of(&self, mask: u64) -> usize {
        if self.direct {
            mask as usize
        } else {
            (mask.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 59) as usize % self.count
        }
    }
}

/// Work buffers of [`free_columns_least_squares`] for an m × k matrix.
#[derive(Clone, Debug)]
pub struct StackedWork {
    qr: Vec<f64>,
    rhs: Vec<f64>,
}

impl StackedWork {
    pub fn new(m: usize, k: usize) -> StackedWork {
        StackedWork {
            qr: vec![0.0; (m + k) * k],
            rhs: vec![0.0; m + k],
        }
    }
}

/// The regularised least squares over the columns `free` of the m × k row-major `t`:
///
/// ```text
/// min ‖ [S T_F; D_F] x − [S ρ; 0] ‖,   S = diag(row_scale),  D = diag(diagonal)
/// ```
///
/// by the banded QR below, calling `out(j, xⱼ)` for each free column j. Used by the active-set
/// step (S = Γ^½, D = H^½) and by the redistribution (S = I, D = (μH)^½).
#[allow(clippy::too_many_arguments)]
pub fn free_columns_least_squares(
    t: &[f64],
    m: usize,
    k: usize,
    free: &[usize],
    row_scale: Option<&[f64]>,
    diagonal: &[f64],
    rho: &[f64],
    work: &mut StackedWork,
    mut out: impl FnMut(usize, f64),
) {
    let nf = free.len();
    let rows = m + nf;
    let scale = |r: usize| row_scale.map_or(1.0, |s| s[r]);
    let (qr, rhs) = (&mut work.qr[..rows * nf], &mut work.rhs[..rows]);
    qr.iter_mut().for_each(|x| *x = 0.0);
    for (c, &j) in free.iter().enumerate() {
        for r in 0..m {
            qr[c * rows + r] = scale(r) * t[r * k + j];
        }
        qr[c * rows + m + c] = diagonal[j];
    }
    for r in 0..m {
        rhs[r] = scale(r) * rho[r];
    }
    rhs[m..].iter_mut().for_each(|x| *x = 0.0);
    householder_least_squares_stacked(qr, rows, nf, m, rhs);
    for (c, &j) in free.iter().enumerate() {
        out(j, rhs[c]);
    }
}

/// Least squares `min ‖A x − b‖` by Householder QR, for a column-major `rows × cols` matrix `a`
/// (rows ≥ cols, full column rank), overwriting `a` and `b`; the solution is left in `b[..cols]`.
/// The general case of the stacked form below, for its tests.
#[cfg(test)]
pub fn householder_least_squares(a: &mut [f64], rows: usize, cols: usize, b: &mut [f64]) {
    householder_least_squares_stacked(a, rows, cols, rows, b)
}

/// Least squares `min ‖A x − b‖` by Householder QR, for a column-major `rows × cols` matrix `a`
/// (rows ≥ cols, full column rank) of the form `A = [D; diag]`: a dense `top × cols` block on a
/// diagonal block (row `top + j` has its only entry in column j), as in regularised least
/// squares. Overwrites `a` and `b`; the solution is left in `b[..cols]`. Below row `top + j`
/// column j and all reflectors before it are zero there, so reflector j only spans rows
/// `j ..= top + j`, which halves the work. `top = rows` is the general case.
pub fn householder_least_squares_stacked(
    a: &mut [f64],
    rows: usize,
    cols: usize,
    top: usize,
    b: &mut [f64],
) {
    for j in 0..cols {
        let end = (top + j + 1).min(rows);
        let col = j * rows;
        let mut norm = 0.0;
        for i in j..end {
            norm += a[col + i] * a[col + i];
        }
        let norm = norm.sqrt();
        if norm == 0.0 {
            continue;
        }
        let alpha = if a[col + j] > 0.0 { -norm } else { norm };
        // v = x − α e₁, stored in place; R[j][j] = α.
        a[col + j] -= alpha;
        let mut vnorm2 = 0.0;
        for i in j..end {
            vnorm2 += a[col + i] * a[col + i];
        }
        if vnorm2 > 0.0 {
            for c in j + 1..cols {
                let cc = c * rows;
                let mut dot = 0.0;
                for i in j..end {
                    dot += a[col + i] * a[cc + i];
                }
                let s = 2.0 * dot / vnorm2;
                for i in j..end {
                    a[cc + i] -= s * a[col + i];
                }
            }
            let mut dot = 0.0;
            for i in j..end {
                dot += a[col + i] * b[i];
            }
            let s = 2.0 * dot / vnorm2;
            for i in j..end {
                b[i] -= s * a[col + i];
            }
        }
        a[col + j] = alpha;
    }
    // Back substitution R x = (Qᵀ b)[..cols]; R's strict upper part is in a[c*rows + i], i < c.
    for i in (0..cols).rev() {
        let mut s = b[i];
        for c in i + 1..cols {
            s -= a[c * rows + i] * b[c];
        }
        let r = a[i * rows + i];
        b[i] = if r != 0.0 { s / r } else { 0.0 };
    }
}

/// The factorisation half of [`householder_least_squares_stacked`], kept so that the same
/// matrix can be solved for many right-hand sides: `a` is left with R on and above the
/// diagonal and the reflectors' tails below it; `head[j]` is the reflector's first entry and
/// `vnorm2[j]` its squared norm (0: no reflector). [`householder_solve_stacked`] then gives
/// bit for bit what the one-pass function gives.
pub fn householder_factor_stacked(
    a: &mut [f64],
    rows: usize,
    cols: usize,
    top: usize,
    head: &mut [f64],
    vnorm2: &mut [f64],
) {
    for j in 0..cols {
        let end = (top + j + 1).min(rows);
        let col = j * rows;
        vnorm2[j] = 0.0;
        let mut norm = 0.0;
        for i in j..end {
            norm += a[col + i] * a[col + i];
        }
        let norm = norm.sqrt();
        if norm == 0.0 {
            head[j] = a[col + j];
            continue;
        }
        let alpha = if a[col + j] > 0.0 { -norm } else { norm };
        a[col + j] -= alpha;
        let mut v2 = 0.0;
        for i in j..end {
            v2 += a[col + i] * a[col + i];
        }
        if v2 > 0.0 {
            for c in j + 1..cols {
                let cc = c * rows;
                let mut dot = 0.0;
                for i in j..end {
                    dot += a[col + i] * a[cc + i];
                }
                let s = 2.0 * dot / v2;
                for i in j..end {
                    a[cc + i] -= s * a[col + i];
                }
            }
        }
        vnorm2[j] = v2;
        head[j] = a[col + j];
        a[col + j] = alpha;
    }
}

/// The solve half: `b` (rows) becomes the least-squares solution in `b[..cols]`, from the
/// factors of [`householder_factor_stacked`].
pub fn householder_solve_stacked(
    a: &[f64],
    rows: usize,
    cols: usize,
    top: usize,
    head: &[f64],
    vnorm2: &[f64],
    b: &mut [f64],
) {
    for j in 0..cols {
        let v2 = vnorm2[j];
        if v2 > 0.0 {
            let end = (top + j + 1).min(rows);
            let col = j * rows;
            let mut dot = head[j] * b[j];
            for i in j + 1..end {
                dot += a[col + i] * b[i];
            }
            let s = 2.0 * dot / v2;
            b[j] -= s * head[j];
            for i in j + 1..end {
                b[i] -= s * a[col + i];
            }
        }
    }
    for i in (0..cols).rev() {
        let mut s = b[i];
        for c in i + 1..cols {
            s -= a[c * rows + i] * b[c];
        }
        let r = a[i * rows + i];
        b[i] = if r != 0.0 { s / r } else { 0.0 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stacked_qr_matches_general_qr() {
        // A = [[1, 2], [3, 4], [0.5, 0], [0, 0.5]] (dense 2 × 2 on a diagonal), b = [1, 2, 0, 0].
        let a0 = [1.0, 3.0, 0.5, 0.0, 2.0, 4.0, 0.0, 0.5];
        let (mut a1, mut a2) = (a0, a0);
        let (mut b1, mut b2) = ([1.0, 2.0, 0.0, 0.0], [1.0, 2.0, 0.0, 0.0]);
        householder_least_squares(&mut a1, 4, 2, &mut b1);
        householder_least_squares_stacked(&mut a2, 4, 2, 2, &mut b2);
        assert!(
            (b1[0] - b2[0]).abs() < 1e-14 && (b1[1] - b2[1]).abs() < 1e-14,
            "{b1:?} {b2:?}"
        );
    }

    #[test]
    fn householder_solves_overdetermined_fit() {
        // Fit x to A = [1; 1; 1] (column), b = [1, 2, 3]: the mean, 2.
        let mut a = [1.0, 1.0, 1.0];
        let mut b = [1.0, 2.0, 3.0];
        householder_least_squares(&mut a, 3, 1, &mut b);
        assert!((b[0] - 2.0).abs() < 1e-12);
        // A = [[1, 0], [0, 1], [1, 1]] (column-major), b = [1, 2, 3]: exact x = [1, 2].
        let mut a = [1.0, 0.0, 1.0, 0.0, 1.0, 1.0];
        let mut b = [1.0, 2.0, 3.0];
        householder_least_squares(&mut a, 3, 2, &mut b);
        assert!(
            (b[0] - 1.0).abs() < 1e-12 && (b[1] - 2.0).abs() < 1e-12,
            "{b:?}"
        );
    }

    #[test]
    fn factor_then_solve_is_bit_for_bit_the_one_pass_solve() {
        // Stacked (top = 2) and general shapes; the entries need not have the stacked form, as
        // both functions do the same operations on them.
        for (rows, cols, top) in [(5usize, 3usize, 2usize), (4, 3, 4)] {
            let a0: Vec<f64> = (0..rows * cols)
                .map(|x| ((x * 7 + 3) % 11) as f64 / 3.0 - 1.5)
                .collect();
            let b0: Vec<f64> = (0..rows).map(|x| x as f64 * 0.7 - 1.0).collect();
            let (mut a1, mut b1) = (a0.clone(), b0.clone());
            householder_least_squares_stacked(&mut a1, rows, cols, top, &mut b1);
            let (mut a2, mut b2) = (a0.clone(), b0.clone());
            let (mut head, mut v2) = (vec![0.0; cols], vec![0.0; cols]);
            householder_factor_stacked(&mut a2, rows, cols, top, &mut head, &mut v2);
            householder_solve_stacked(&a2, rows, cols, top, &head, &v2, &mut b2);
            assert_eq!(b1[..cols], b2[..cols]);
        }
    }
}
