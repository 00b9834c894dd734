//! Small dense kernels on caller-owned buffers, so that the hot path does not allocate.
//! Matrices are row-major slices unless a function says otherwise.

/// Solves `(M + δI) y = r` for a symmetric positive semi-definite `m × m` matrix `M`, in place
/// (`a` is overwritten by its Cholesky factor, `y` starts as `r`). `δ = damping · trace(M)/m`
/// keeps the solve bounded when `M` is singular: components of `r` outside the range of `M`
/// are then damped instead of blowing up.
pub fn damped_cholesky_solve(a: &mut [f64], m: usize, damping: f64, y: &mut [f64]) {
    let trace: f64 = (0..m).map(|i| a[i * m + i]).sum();
    let delta = damping * (trace / m as f64).max(f64::MIN_POSITIVE);
    for i in 0..m {
        a[i * m + i] += delta;
    }
    // Cholesky–Banachiewicz: L in the lower triangle of `a`.
    for i in 0..m {
        for j in 0..=i {
            let mut s = a[i * m + j];
            for k in 0..j {
                s -= a[i * m + k] * a[j * m + k];
            }
            if i == j {
                a[i * m + i] = s.max(delta).sqrt();
            } else {
                a[i * m + j] = s / a[j * m + j];
            }
        }
    }
    // L z = r, then Lᵀ y = z.
    for i in 0..m {
        let mut s = y[i];
        for k in 0..i {
            s -= a[i * m + k] * y[k];
        }
        y[i] = s / a[i * m + i];
    }
    for i in (0..m).rev() {
        let mut s = y[i];
        for k in i + 1..m {
            s -= a[k * m + i] * y[k];
        }
        y[i] = s / a[i * m + i];
    }
}

/// Least squares `min ‖A x − b‖` by Householder QR, for a column-major `rows × cols` matrix `a`
/// (rows ≥ cols, full column rank), overwriting `a` and `b`; the solution is left in `b[..cols]`.
pub fn householder_least_squares(a: &mut [f64], rows: usize, cols: usize, b: &mut [f64]) {
    for j in 0..cols {
        let col = j * rows;
        let mut norm = 0.0;
        for i in j..rows {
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
        for i in j..rows {
            vnorm2 += a[col + i] * a[col + i];
        }
        if vnorm2 > 0.0 {
            for c in j + 1..cols {
                let cc = c * rows;
                let mut dot = 0.0;
                for i in j..rows {
                    dot += a[col + i] * a[cc + i];
                }
                let s = 2.0 * dot / vnorm2;
                for i in j..rows {
                    a[cc + i] -= s * a[col + i];
                }
            }
            let mut dot = 0.0;
            for i in j..rows {
                dot += a[col + i] * b[i];
            }
            let s = 2.0 * dot / vnorm2;
            for i in j..rows {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_spd_system() {
        // M = [[4, 2], [2, 3]], r = [2, 1] → y = M⁻¹ r = [0.5, 0].
        let mut a = [4.0, 2.0, 2.0, 3.0];
        let mut y = [2.0, 1.0];
        damped_cholesky_solve(&mut a, 2, 0.0, &mut y);
        assert!((y[0] - 0.5).abs() < 1e-12 && y[1].abs() < 1e-12, "{y:?}");
    }

    #[test]
    fn cholesky_stays_bounded_on_singular_matrix() {
        // M = [[1, 0], [0, 0]], r = [1, 1]: the second component is outside range(M).
        let mut a = [1.0, 0.0, 0.0, 0.0];
        let mut y = [1.0, 1.0];
        damped_cholesky_solve(&mut a, 2, 1e-9, &mut y);
        assert!((y[0] - 1.0).abs() < 1e-6);
        assert!(y.iter().all(|v| v.is_finite()));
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
        assert!((b[0] - 1.0).abs() < 1e-12 && (b[1] - 2.0).abs() < 1e-12, "{b:?}");
    }
}
