//! The unconstrained closed-form methods — generalised inverse (eq. 8–10), SVD (eq. 11–16) and
//! Walsh matrix (eq. 17–23, built in [`super::walsh`]) — as one precomputed k × m map
//! `f = P τ`, plus the saturation policies that keep their output within limits.

use nalgebra::DMatrix;

use super::dense::{free_columns_least_squares, StackedWork};
use super::engine::Engine;
use super::status::SolveFailure;
use crate::config::SaturationPolicy;

/// Regularisation μ of the redistribution re-solve, relative to max|T|² / max H: the free
/// thrusters solve `min ‖T_F f_F − τ_r‖² + μ‖H_F^½ f_F‖²` by QR. Small enough not to bend a
/// well-posed solve (relative error ~μ), large enough to keep the answer unique and bounded
/// when the free thrusters no longer span every DOF.
pub const REDISTRIBUTE_REGULARISATION: f64 = 1e-12;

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
}

impl Engine for LinearEngine {
    /// `f = P τ` made to respect `[lb, ub]` by the policy. Returns the redistribution rounds
    /// (0 for clip and scale); never fails.
    fn solve(
        &mut self,
        tau: &[f64],
        lb: &[f64],
        ub: &[f64],
        f: &mut [f64],
    ) -> Result<u32, SolveFailure> {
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
                    for (r, &t) in tau.iter().enumerate().take(m) {
                        let row = &self.b[r * k..(r + 1) * k];
                        let mut s = t;
                        for ((&b, &fixed), &fj) in row.iter().zip(&self.fixed).zip(f.iter()) {
                            if fixed {
                                s -= b * fj;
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
        Ok(rounds)
    }

    /// Finite and within the bounds by construction (the allocator's final clamp also maps a
    /// NaN from an overflowing τ to a bound-respecting value).
    fn checked_output(&self) -> bool {
        false
    }
}
