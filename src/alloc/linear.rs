//! The unconstrained closed-form methods — generalised inverse (eq. 8–10), SVD (eq. 11–16) and
//! Walsh matrix (eq. 17–23, built in [`super::walsh`]) — as one precomputed k × m map
//! `f = P τ`, plus the saturation policies that keep their output within limits.

use nalgebra::DMatrix;

use super::dense::{
    free_columns_least_squares, householder_factor_stacked, householder_solve_stacked, StackedWork,
};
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

/// Slots of the redistribution's factor cache: one per fixed set for up to 8 thrusters (the
/// fixed set is the slot), else this many, direct-mapped by a hash of the set.
const FACTOR_SLOTS_LARGE: usize = 32;

/// The redistribution re-solve's Householder factors, per set of fixed thrusters: the matrix
/// `[T_F; (μH_F)^½]` depends only on which thrusters are fixed, so a set seen before costs a
/// solve, not a factorisation. Preallocated; filled on first use (no allocation per call).
#[derive(Clone, Debug)]
struct FactorCache {
    slots: usize,
    /// Up to 8 thrusters: the fixed set is the slot; else a hash of it.
    direct: bool,
    /// Fixed set (bit j: thruster j fixed) held by each slot; `u64::MAX`: empty.
    tags: Vec<u64>,
    /// Per slot: the factored (m + k) × k column-major block, and `head`, `vnorm2` (k each).
    qr: Vec<f64>,
    head: Vec<f64>,
    vnorm2: Vec<f64>,
}

impl FactorCache {
    fn new(m: usize, k: usize) -> Option<FactorCache> {
        // Fixed sets are bit masks of a u64, and all-fixed (u64::MAX for k = 64) never solves.
        if k == 0 || k > 63 {
            return None;
        }
        let slots = if k <= 8 { 1 << k } else { FACTOR_SLOTS_LARGE };
        Some(FactorCache {
            slots,
            direct: k <= 8,
            tags: vec![u64::MAX; slots],
            qr: vec![0.0; slots * (m + k) * k],
            head: vec![0.0; slots * k],
            vnorm2: vec![0.0; slots * k],
        })
    }

    fn slot(&self, mask: u64) -> usize {
        if self.direct {
            mask as usize
        } else {
            (mask.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 59) as usize % self.slots
        }
    }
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
    rhs: Vec<f64>,
    cache: Option<FactorCache>,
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
            rhs: vec![0.0; m + k],
            cache: match policy {
                SaturationPolicy::Redistribute => FactorCache::new(m, k),
                _ => None,
            },
            work: StackedWork::new(m, k),
        }
    }

    /// Re-solves the free thrusters for `residual` as the stacked least squares
    /// min ‖[T_F; √μ H_F^½] f_F − [τ_r; 0]‖, from the cached factors of this fixed set when
    /// there are (bit for bit the uncached answer).
    fn resolve_free(&mut self, f: &mut [f64]) {
        let (m, k) = (self.m, self.k);
        let Some(cache) = self.cache.as_mut() else {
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
            return;
        };
        let mask = self
            .fixed
            .iter()
            .enumerate()
            .fold(0u64, |acc, (j, &x)| acc | (u64::from(x) << j));
        let slot = cache.slot(mask);
        let nf = self.free.len();
        let rows = m + nf;
        let stride = (m + k) * k;
        let qr = &mut cache.qr[slot * stride..slot * stride + rows * nf];
        let head = &mut cache.head[slot * k..slot * k + nf];
        let vnorm2 = &mut cache.vnorm2[slot * k..slot * k + nf];
        if cache.tags[slot] != mask {
            // The same block as free_columns_least_squares builds (S = I, D = (μH)^½).
            qr.iter_mut().for_each(|x| *x = 0.0);
            for (c, &j) in self.free.iter().enumerate() {
                for r in 0..m {
                    qr[c * rows + r] = self.b[r * k + j];
                }
                qr[c * rows + m + c] = self.damping[j];
            }
            householder_factor_stacked(qr, rows, nf, m, head, vnorm2);
            cache.tags[slot] = mask;
        }
        let rhs = &mut self.rhs[..rows];
        rhs[..m].copy_from_slice(&self.residual);
        rhs[m..].iter_mut().for_each(|x| *x = 0.0);
        householder_solve_stacked(qr, rows, nf, m, head, vnorm2, rhs);
        for (c, &j) in self.free.iter().enumerate() {
            f[j] = rhs[c];
        }
    }
}

/// `f = P τ` for P by columns (`p[j * K + i]`), with the thruster count K known at compile
/// time so that the K accumulations are unrolled and vectorised.
fn map_fixed<const K: usize>(p: &[f64], tau: &[f64], f: &mut [f64]) {
    let mut acc = [0.0; K];
    for (col, &t) in p.chunks_exact(K).zip(tau) {
        let col: &[f64; K] = col.try_into().expect("chunks of K");
        for (a, &p) in acc.iter_mut().zip(col) {
            *a += p * t;
        }
    }
    f[..K].copy_from_slice(&acc);
}

impl Engine for LinearEngine {
    /// `f = P τ` made to respect `[lb, ub]` by the policy. Returns the redistribution rounds
    /// (0 for clip and scale); never fails. The answer is within the bounds except for `clip`
    /// (and `scale` under rate limits that exclude 0), which the allocator's output pass clamps.
    fn solve(
        &mut self,
        tau: &[f64],
        lb: &[f64],
        ub: &[f64],
        f: &mut [f64],
    ) -> Result<u32, SolveFailure> {
        let (m, k) = (self.m, self.k);
        let f = &mut f[..k];
        let tau = &tau[..m];
        match k {
            4 => map_fixed::<4>(&self.p, tau, f),
            8 => map_fixed::<8>(&self.p, tau, f),
            _ => {
                f.iter_mut().for_each(|x| *x = 0.0);
                for (j, &t) in tau.iter().enumerate() {
                    let col = &self.p[j * k..(j + 1) * k];
                    for (fi, &pij) in f.iter_mut().zip(col) {
                        *fi += pij * t;
                    }
                }
            }
        }
        match self.policy {
            SaturationPolicy::Clip => Ok(0),
            SaturationPolicy::Scale => {
                // Largest λ ∈ [0, 1] with λ f within bounds (bounds contain 0 unless a rate
                // limit moved them; the final clamp covers that case).
                let mut lambda: f64 = 1.0;
                for ((&fi, &lo), &hi) in f.iter().zip(lb).zip(ub) {
                    if fi > hi && fi > 0.0 {
                        lambda = lambda.min((hi / fi).max(0.0));
                    } else if fi < lo && fi < 0.0 {
                        lambda = lambda.min((lo / fi).max(0.0));
                    }
                }
                if lambda < 1.0 {
                    f.iter_mut().for_each(|fi| *fi *= lambda);
                }
                Ok(0)
            }
            SaturationPolicy::Redistribute => {
                // Branch-free test (no early exit): whether anything is outside the bounds.
                let outside = f
                    .iter()
                    .zip(lb.iter().zip(ub))
                    .fold(false, |out, (&fi, (&lo, &hi))| out | (fi > hi) | (fi < lo));
                if !outside {
                    return Ok(0);
                }
                Ok(self.redistribute(tau, lb, ub, f))
            }
        }
    }

    /// Within the bounds by construction, up to the output pass's clamp (which also maps a
    /// NaN from an overflowing τ to a bound-respecting value).
    fn checked_output(&self) -> bool {
        false
    }
}

impl LinearEngine {
    /// Redistribution of an `f` with a thruster outside `[lb, ub]`: fix those at their bound,
    /// re-solve the free ones for the rest of τ, until none is outside. Returns the rounds.
    /// Out of line, so that the feasible path through [`Engine::solve`] stays small.
    #[inline(never)]
    fn redistribute(&mut self, tau: &[f64], lb: &[f64], ub: &[f64], f: &mut [f64]) -> u32 {
        let k = self.k;
        let mut rounds = 0;
        self.fixed.iter_mut().for_each(|x| *x = false);
        loop {
            let mut newly = false;
            let bounds = lb[..k].iter().zip(&ub[..k]);
            for ((fi, fixed), (&lo, &hi)) in f.iter_mut().zip(self.fixed.iter_mut()).zip(bounds) {
                if !*fixed && (*fi > hi || *fi < lo) {
                    *fi = fi.max(lo).min(hi);
                    *fixed = true;
                    newly = true;
                }
            }
            if !newly || self.fixed.iter().all(|&x| x) {
                break;
            }
            rounds += 1;
            // Re-solve the free thrusters for τ_r = τ − Σ_fixed tⱼ fⱼ (the weighted
            // least-norm answer when T_F still spans τ_r).
            self.free.clear();
            self.free.extend((0..k).filter(|&j| !self.fixed[j]));
            // In the same order as a sum over the fixed ones, without a branch per entry: a
            // free thruster's term is tⱼ · 0.
            let rows = self.b.chunks_exact(k).zip(self.residual.iter_mut());
            for ((row, residual), &t) in rows.zip(tau) {
                let mut s = t;
                for ((&b, &fixed), &fj) in row.iter().zip(&self.fixed).zip(f.iter()) {
                    s -= b * if fixed { fj } else { 0.0 };
                }
                *residual = s;
            }
            self.resolve_free(f);
        }
        rounds
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3 × 6 matrix with no structure, its pseudo-inverse, and tight limits (±1 N), so that
    /// most wrenches saturate and redistribution runs one or more rounds.
    fn engine() -> LinearEngine {
        let t = DMatrix::from_fn(3, 6, |i, j| ((i * 6 + j) * 7 % 11) as f64 / 5.0 - 1.0);
        let p = weighted_pseudoinverse(&t, &[1.0; 6]);
        LinearEngine::new(&p, &t, vec![1.0; 6], SaturationPolicy::Redistribute)
    }

    #[test]
    fn cached_redistribution_factors_give_the_uncached_answer_bit_for_bit() {
        let mut cached = engine();
        let mut uncached = engine();
        uncached.cache = None;
        let (lb, ub) = ([-1.0; 6], [1.0; 6]);
        let mut rounds = 0;
        // Each wrench twice: the second time every round's fixed set is in the cache.
        for x in 0..40 {
            let tau = [
                (x as f64 * 0.37).sin() * 4.0,
                (x as f64 * 0.91).cos() * 3.0,
                (x as f64 * 0.13).sin() * 2.0,
            ];
            for _ in 0..2 {
                let (mut f1, mut f2) = ([0.0; 6], [0.0; 6]);
                let r1 = cached.solve(&tau, &lb, &ub, &mut f1).unwrap();
                let r2 = uncached.solve(&tau, &lb, &ub, &mut f2).unwrap();
                assert_eq!((r1, f1), (r2, f2), "tau {tau:?}");
                rounds += r1;
            }
        }
        assert!(rounds > 40, "the wrenches must saturate ({rounds} rounds)");
        let filled = cached
            .cache
            .as_ref()
            .unwrap()
            .tags
            .iter()
            .filter(|&&t| t != u64::MAX);
        assert!(filled.count() > 1);
    }
}
