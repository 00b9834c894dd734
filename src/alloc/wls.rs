//! `wls`: the constrained allocation problem solved exactly by a dense active-set method
//! (Härkegård, "Efficient active set algorithms for solving constrained least squares problems
//! in aircraft control allocation", CDC 2002), warm-started from the previous active set.
//!
//! Problem (shared with `qp`, see [`super::qp`]):
//!
//! ```text
//! minimise  J(f) = fᵀ H f + (T f − τ)ᵀ Γ (T f − τ)      subject to  lb ≤ f ≤ ub
//! ```
//!
//! i.e. the paper's eq. 4–5 with the slack s = τ − T f penalised by Γ = [`SLACK_PENALTY`] ·
//! max(H) · diag(DOF priorities). Written as `min ‖A f − b‖²` with `A = [Γ^½ T; H^½]`,
//! `b = [Γ^½ τ; 0]`, each active-set step is a least-squares solve by Householder QR on the
//! free columns (no normal equations, so the large Γ costs no precision).

use super::dense::householder_least_squares;

/// Γ / max(H): how much more one unit of unallocated wrench costs than one unit of thrust.
/// With it an attainable wrench is met to ≈ |H f| / (Γ σ_min²) ≈ 1e-8 for f ~ 100 N, well inside
/// the 1e-6 the allocators promise, while the QR solve keeps ~1e-11 relative precision.
pub const SLACK_PENALTY: f64 = 1e10;

/// Active-set iterations before the method stops with its current feasible point.
pub const MAX_ITERATIONS: u32 = 100;

/// Relative tolerance on the Lagrange multipliers (× |A|·|b|) below which a bound is optimal.
pub const MULTIPLIER_TOLERANCE: f64 = 1e-14;

#[derive(Clone, Debug)]
pub struct WlsEngine {
    m: usize,
    k: usize,
    /// (m + k) × k, row-major.
    a: Vec<f64>,
    /// √Γ per DOF row, to build b.
    sqrt_gamma: Vec<f64>,
    scale_a: f64,
    /// Active set: −1 at lb, +1 at ub, 0 free (warm start).
    active: Vec<i8>,
    /// Current point (warm start).
    f: Vec<f64>,
    // Work buffers.
    d: Vec<f64>,
    qr: Vec<f64>,
    rhs: Vec<f64>,
    free: Vec<usize>,
    step: Vec<f64>,
}

impl WlsEngine {
    /// `t`: m × k row-major allocation matrix; `weights`: H diagonal; `priority`: per DOF row.
    pub fn new(t: &[f64], m: usize, k: usize, weights: &[f64], priority: &[f64]) -> WlsEngine {
        let hmax = weights.iter().cloned().fold(0.0, f64::max);
        let sqrt_gamma: Vec<f64> = priority.iter().map(|p| (SLACK_PENALTY * hmax * p).sqrt()).collect();
        let p = m + k;
        let mut a = vec![0.0; p * k];
        for r in 0..m {
            for j in 0..k {
                a[r * k + j] = sqrt_gamma[r] * t[r * k + j];
            }
        }
        for j in 0..k {
            a[(m + j) * k + j] = weights[j].sqrt();
        }
        let scale_a = a.iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
        WlsEngine {
            m,
            k,
            a,
            sqrt_gamma,
            scale_a,
            active: vec![0; k],
            f: vec![0.0; k],
            d: vec![0.0; p],
            qr: vec![0.0; p * k],
            rhs: vec![0.0; p],
            free: Vec::with_capacity(k),
            step: vec![0.0; k],
        }
    }

    /// Forgets the warm start (after a reset to zero thrust).
    pub fn reset(&mut self) {
        self.active.iter_mut().for_each(|w| *w = 0);
        self.f.iter_mut().for_each(|x| *x = 0.0);
    }

    /// Solves for `tau` within `[lb, ub]`, writing `out` (k). Returns the iterations used.
    pub fn solve(&mut self, tau: &[f64], lb: &[f64], ub: &[f64], out: &mut [f64]) -> u32 {
        let (m, k) = (self.m, self.k);
        let p = m + k;
        // Warm start: previous point and active set, made feasible for the new bounds.
        for i in 0..k {
            self.f[i] = match self.active[i] {
                -1 => lb[i],
                1 => ub[i],
                _ => self.f[i].clamp(lb[i], ub[i]),
            };
            if !self.f[i].is_finite() {
                self.f[i] = 0.0f64.clamp(lb[i], ub[i]);
                self.active[i] = 0;
            }
        }
        // d = b − A f
        let mut bnorm: f64 = 0.0;
        for r in 0..p {
            let b = if r < m { self.sqrt_gamma[r] * tau[r] } else { 0.0 };
            bnorm = bnorm.max(b.abs());
            let row = &self.a[r * k..(r + 1) * k];
            self.d[r] = b - row.iter().zip(&self.f).map(|(x, y)| x * y).sum::<f64>();
        }
        let tol = MULTIPLIER_TOLERANCE * self.scale_a * (bnorm + self.scale_a);

        let mut iterations = 0;
        while iterations < MAX_ITERATIONS {
            iterations += 1;
            self.free.clear();
            self.free.extend((0..k).filter(|&i| self.active[i] == 0));
            let nf = self.free.len();
            // p_F = argmin ‖A_F p − d‖ (column-major copy of the free columns).
            for (c, &j) in self.free.iter().enumerate() {
                for r in 0..p {
                    self.qr[c * p + r] = self.a[r * k + j];
                }
            }
            self.rhs[..p].copy_from_slice(&self.d[..p]);
            if nf > 0 {
                householder_least_squares(&mut self.qr[..nf * p], p, nf, &mut self.rhs[..p]);
            }
            for (c, &j) in self.free.iter().enumerate() {
                self.step[j] = self.rhs[c];
            }
            // Largest feasible fraction α of the step, and the bound that blocks it.
            let mut alpha = 1.0;
            let mut blocking: Option<(usize, i8)> = None;
            for &j in &self.free {
                let s = self.step[j];
                let target = self.f[j] + s;
                if target > ub[j] && s > 0.0 {
                    let a = (ub[j] - self.f[j]) / s;
                    if a < alpha {
                        alpha = a;
                        blocking = Some((j, 1));
                    }
                } else if target < lb[j] && s < 0.0 {
                    let a = (lb[j] - self.f[j]) / s;
                    if a < alpha {
                        alpha = a;
                        blocking = Some((j, -1));
                    }
                }
            }
            let alpha = alpha.max(0.0);
            for &j in &self.free {
                self.f[j] += alpha * self.step[j];
            }
            // d −= α A_F p_F
            for r in 0..p {
                let row = &self.a[r * k..(r + 1) * k];
                let mut s = 0.0;
                for &j in &self.free {
                    s += row[j] * self.step[j];
                }
                self.d[r] -= alpha * s;
            }
            if let Some((j, side)) = blocking {
                self.f[j] = if side > 0 { ub[j] } else { lb[j] };
                self.active[j] = side;
                continue;
            }
            // Full step taken: optimal on this active set. Check the multipliers
            // λᵢ = wᵢ (Aᵀ d)ᵢ of the active bounds; all ≥ 0 means optimal.
            let mut worst: Option<(usize, f64)> = None;
            for i in 0..k {
                if self.active[i] == 0 {
                    continue;
                }
                let mut g = 0.0;
                for r in 0..p {
                    g += self.a[r * k + i] * self.d[r];
                }
                let lambda = self.active[i] as f64 * g;
                if lambda < -tol && worst.is_none_or(|(_, l)| lambda < l) {
                    worst = Some((i, lambda));
                }
            }
            match worst {
                None => break,
                Some((i, _)) => self.active[i] = 0,
            }
        }
        out[..k].copy_from_slice(&self.f);
        iterations
    }

    /// J(f) = fᵀHf + (Tf − τ)ᵀΓ(Tf − τ), the objective this method minimises (for tests).
    pub fn objective(&self, tau: &[f64], f: &[f64]) -> f64 {
        let (m, k) = (self.m, self.k);
        let mut j = 0.0;
        for r in 0..m + k {
            let row = &self.a[r * k..(r + 1) * k];
            let b = if r < m { self.sqrt_gamma[r] * tau[r] } else { 0.0 };
            let e = row.iter().zip(f).map(|(x, y)| x * y).sum::<f64>() - b;
            j += e * e;
        }
        j
    }
}
