//! The unconstrained closed-form methods — generalised inverse (eq. 8–10), SVD (eq. 11–16) and
//! Walsh matrix (eq. 17–23, built in [`super::walsh`]) — as one precomputed k × m map
//! `f = P τ`, plus the saturation policies that keep their output within limits.

use nalgebra::DMatrix;

use super::dense::{
    free_columns_least_squares, householder_factor_stacked, householder_solve_stacked, SetSlots,
    StackedWork,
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

/// Rows of the redistribution's padded vectors: every DOF, so that its products have a size
/// known at compile time (the rows of DOFs that are not configured are zero).
const ROWS: usize = 6;

/// The redistribution re-solve's solution maps, per set of fixed thrusters. The regularised
/// least squares `min ‖T_F f_F − τ_r‖² + μ‖H_F^½ f_F‖²` of the free thrusters is linear in
/// τ_r: `f_F = X_F τ_r`, with `X_F` depending only on which thrusters are fixed. A set seen
/// before costs a k × 6 product (the map padded with zero rows for the fixed thrusters and
/// zero columns for the DOFs past m); a new one a Householder factorisation of
/// `[T_F; (μH_F)^½]` and m solves (the columns of `X_F`). The answer is always `X_F τ_r`,
/// whether the map was cached or just built, so it does not depend on what came before.
/// Applying the map rounds differently from solving with the factors: the achieved wrench
/// agrees to 1e-12 relative, f by up to ~1e-9 N where a free set is nearly rank deficient
/// (the part of f that only the tiny regularisation decides); the unit tests bound both.
/// Preallocated; filled on first use (no allocation per call).
#[derive(Clone, Debug)]
struct MapCache {
    slots: SetSlots,
    /// Fixed set (bit j: thruster j fixed) held by each slot; `u64::MAX`: empty.
    tags: Vec<u64>,
    /// Per slot (stride 6 k): `X_F` as a k × 6 map by columns, zero in the fixed thrusters'
    /// rows and in the columns of DOFs past m: `maps[slot * 6 * k + i * k + j]`.
    maps: Vec<f64>,
    /// Building a map: the (m + k) × k column-major block, `head`, `vnorm2` (k each), and the
    /// right-hand side (m + k).
    qr: Vec<f64>,
    head: Vec<f64>,
    vnorm2: Vec<f64>,
    rhs: Vec<f64>,
}

impl MapCache {
    fn new(m: usize, k: usize) -> Option<MapCache> {
        // Fixed sets are bit masks of a u64 (none for k = 64: there is no empty tag).
        let slots = SetSlots::new(k)?;
        let n = slots.count();
        Some(MapCache {
            slots,
            tags: vec![u64::MAX; n],
            maps: vec![0.0; n * ROWS * k],
            qr: vec![0.0; (m + k) * k],
            head: vec![0.0; k],
            vnorm2: vec![0.0; k],
            rhs: vec![0.0; m + k],
        })
    }

    fn slot(&self, mask: u64) -> usize {
        self.slots.of(mask)
    }

    /// `X_F` of the free columns `free` of the m × k row-major `b`, with damping `damping`,
    /// into the slot's map: the stacked block factored once, then solved for each unit vector
    /// eᵢ of the first m rows.
    fn build(
        &mut self,
        b: &[f64],
        m: usize,
        k: usize,
        free: &[usize],
        damping: &[f64],
        slot: usize,
    ) {
        let nf = free.len();
        let rows = m + nf;
        let qr = &mut self.qr[..rows * nf];
        let (head, vnorm2) = (&mut self.head[..nf], &mut self.vnorm2[..nf]);
        qr.iter_mut().for_each(|x| *x = 0.0);
        for (c, &j) in free.iter().enumerate() {
            for r in 0..m {
                qr[c * rows + r] = b[r * k + j];
            }
            qr[c * rows + m + c] = damping[j];
        }
        householder_factor_stacked(qr, rows, nf, m, head, vnorm2);
        let map = &mut self.maps[slot * ROWS * k..(slot + 1) * ROWS * k];
        map.iter_mut().for_each(|x| *x = 0.0);
        let rhs = &mut self.rhs[..rows];
        for (i, col) in map.chunks_exact_mut(k).take(m).enumerate() {
            rhs.iter_mut().for_each(|x| *x = 0.0);
            rhs[i] = 1.0;
            householder_solve_stacked(qr, rows, nf, m, head, vnorm2, rhs);
            for (&x, &j) in rhs.iter().zip(free) {
                col[j] = x;
            }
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
    /// The same by columns padded to [`ROWS`] (`tcols[j * ROWS + r]`), for the residual.
    tcols: Vec<f64>,
    policy: SaturationPolicy,
    /// √(μ hⱼ) per thruster.
    damping: Vec<f64>,
    fixed: Vec<bool>,
    /// The fixed thrusters' thrust, 0 for the free ones.
    fixed_thrust: Vec<f64>,
    /// `X_F τ_r` for every thruster (k).
    candidate: Vec<f64>,
    free: Vec<usize>,
    residual: Vec<f64>,
    cache: Option<MapCache>,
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
        // The padded products hold every DOF; fixed sets are bit masks of a u64.
        assert!(m <= ROWS, "{m} DOF rows: a wrench has {ROWS}");
        assert!(k <= 64, "{k} thrusters: at most 64");
        let bmax = b.amax();
        let hmax = weights.iter().cloned().fold(f64::MIN_POSITIVE, f64::max);
        let mu = REDISTRIBUTE_REGULARISATION * bmax * bmax / hmax;
        let damping = weights.iter().map(|h| (mu * h).sqrt()).collect();
        LinearEngine {
            m,
            k,
            p: (0..k * m).map(|x| p[(x % k, x / k)]).collect(),
            b: (0..m * k).map(|x| b[(x / k, x % k)]).collect(),
            tcols: (0..k * ROWS)
                .map(|x| {
                    if x % ROWS < m {
                        b[(x % ROWS, x / ROWS)]
                    } else {
                        0.0
                    }
                })
                .collect(),
            policy,
            damping,
            fixed: vec![false; k],
            fixed_thrust: vec![0.0; k],
            candidate: vec![0.0; k],
            free: Vec::with_capacity(k),
            residual: vec![0.0; m],
            cache: match policy {
                SaturationPolicy::Redistribute => MapCache::new(m, k),
                _ => None,
            },
            work: StackedWork::new(m, k),
        }
    }
}

/// `f = P τ` for P by columns (`p[j * K + i]`), with the thruster count K known at compile
/// time so that the K accumulations are unrolled and vectorised, and the DOF count M too when
/// M > 0 (then the loop over the columns unrolls as well).
#[inline(always)]
fn map_fixed<const M: usize, const K: usize>(p: &[f64], tau: &[f64], f: &mut [f64]) {
    let m = if M > 0 { M } else { tau.len() };
    let mut acc = [0.0; K];
    for (col, &t) in p[..m * K].chunks_exact(K).zip(&tau[..m]) {
        let col: &[f64; K] = col.try_into().expect("chunks of K");
        for (a, &p) in acc.iter_mut().zip(col) {
            *a += p * t;
        }
    }
    f[..K].copy_from_slice(&acc);
}

/// `f = P τ` for any thruster count (P by columns, `p[j * k + i]`). Out of line, so that the
/// common sizes' path through [`LinearEngine::solve`] keeps few registers to save.
#[inline(never)]
fn map_any(p: &[f64], tau: &[f64], f: &mut [f64]) {
    let k = f.len();
    f.iter_mut().for_each(|x| *x = 0.0);
    if k == 0 {
        return;
    }
    for (col, &t) in p.chunks_exact(k).zip(tau) {
        for (fi, &pij) in f.iter_mut().zip(col) {
            *fi += pij * t;
        }
    }
}

/// Whether a thruster is outside its bounds: a branch-free test (no early exit), so that the
/// common answer, none, costs one comparison pass.
#[inline(always)]
fn outside(f: &[f64], lb: &[f64], ub: &[f64]) -> bool {
    f.iter()
        .zip(lb.iter().zip(ub))
        .fold(false, |out, (&fi, (&lo, &hi))| out | (fi > hi) | (fi < lo))
}

/// [`outside`] with the thruster count known at compile time (compared as arrays: vectorised).
#[inline(always)]
fn outside_k(f: &[f64], lb: &[f64], ub: &[f64]) -> bool {
    match f.len() {
        4 => outside_fixed::<4>(f, lb, ub),
        8 => outside_fixed::<8>(f, lb, ub),
        _ => outside(f, lb, ub),
    }
}

#[inline(always)]
fn outside_fixed<const K: usize>(f: &[f64], lb: &[f64], ub: &[f64]) -> bool {
    let (f, lb, ub): (&[f64; K], &[f64; K], &[f64; K]) = (
        f[..K].try_into().expect("K thrusters"),
        lb[..K].try_into().expect("K thrusters"),
        ub[..K].try_into().expect("K thrusters"),
    );
    let mut out = [false; K];
    for ((o, &x), (&lo, &hi)) in out.iter_mut().zip(f).zip(lb.iter().zip(ub)) {
        *o = (x > hi) | (x < lo);
    }
    out.iter().fold(false, |a, &o| a | o)
}

/// `scale`: f times the largest λ ∈ [0, 1] with λ f within bounds (bounds contain 0 unless a
/// rate limit moved them; the output pass's clamp covers that case). Out of line, with its
/// divisions, for the wrenches that need it.
#[inline(never)]
fn scale_into_bounds(f: &mut [f64], lb: &[f64], ub: &[f64]) {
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
        match (m, k) {
            (3, 4) => map_fixed::<3, 4>(&self.p, tau, f),
            (_, 4) => map_fixed::<0, 4>(&self.p, tau, f),
            (6, 8) => map_fixed::<6, 8>(&self.p, tau, f),
            (_, 8) => map_fixed::<0, 8>(&self.p, tau, f),
            _ => map_any(&self.p, tau, f),
        }
        match self.policy {
            SaturationPolicy::Clip => Ok(0),
            SaturationPolicy::Scale => {
                if outside_k(f, lb, ub) {
                    scale_into_bounds(f, lb, ub);
                }
                Ok(0)
            }
            SaturationPolicy::Redistribute => {
                if !outside_k(f, lb, ub) {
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
    /// Out of line, so that the feasible path through [`Engine::solve`] stays small; the
    /// common thruster counts run with k known at compile time.
    #[inline(never)]
    fn redistribute(&mut self, tau: &[f64], lb: &[f64], ub: &[f64], f: &mut [f64]) -> u32 {
        match self.k {
            4 => self.redistribute_k(4, tau, lb, ub, f),
            8 => self.redistribute_k(8, tau, lb, ub, f),
            k => self.redistribute_k(k, tau, lb, ub, f),
        }
    }

    #[inline(always)]
    fn redistribute_k(
        &mut self,
        k: usize,
        tau: &[f64],
        lb: &[f64],
        ub: &[f64],
        f: &mut [f64],
    ) -> u32 {
        let m = self.m;
        let (f, lb, ub) = (&mut f[..k], &lb[..k], &ub[..k]);
        let fixed = &mut self.fixed[..k];
        let fixed_thrust = &mut self.fixed_thrust[..k];
        fixed.iter_mut().for_each(|x| *x = false);
        fixed_thrust.iter_mut().for_each(|x| *x = 0.0);
        let mut tau6 = [0.0; ROWS];
        tau6[..m].copy_from_slice(&tau[..m]);
        let all = if k >= 64 { u64::MAX } else { (1u64 << k) - 1 };
        // The fixed set as a bit mask too (the map cache's tag, k ≤ 63 when there is a cache).
        let mut mask = 0u64;
        let mut rounds = 0;
        loop {
            let mut newly = false;
            let thrusters = f
                .iter_mut()
                .zip(fixed.iter_mut())
                .zip(fixed_thrust.iter_mut());
            for (j, (((fi, fixed), fx), (&lo, &hi))) in thrusters.zip(lb.iter().zip(ub)).enumerate()
            {
                if !*fixed && (*fi > hi || *fi < lo) {
                    *fi = fi.max(lo).min(hi);
                    *fixed = true;
                    *fx = *fi;
                    newly = true;
                    mask |= 1u64.wrapping_shl(j as u32);
                }
            }
            if !newly || mask == all {
                break;
            }
            rounds += 1;
            // τ_r = τ − Σ_fixed tⱼ fⱼ (a free thruster's term is tⱼ · 0, no branch per entry).
            let mut residual = tau6;
            for (col, &x) in self.tcols.chunks_exact(ROWS).zip(fixed_thrust.iter()) {
                let col: &[f64; ROWS] = col.try_into().expect("ROWS rows");
                for (r, &t) in residual.iter_mut().zip(col) {
                    *r -= t * x;
                }
            }
            let Some(cache) = self.cache.as_mut() else {
                self.residual.copy_from_slice(&residual[..m]);
                self.free.clear();
                self.free.extend((0..k).filter(|&j| !fixed[j]));
                // Without a map cache (k = 64, the most a configuration has): the stacked least squares
                // min ‖[T_F; √μ H_F^½] f_F − [τ_r; 0]‖ by QR, each round.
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
                continue;
            };
            // f_F = X_F τ_r from the map of this fixed set, built the first time it is seen
            // (the weighted least-norm answer when T_F still spans τ_r).
            let slot = cache.slot(mask);
            if cache.tags[slot] != mask {
                self.free.clear();
                self.free.extend((0..k).filter(|&j| !fixed[j]));
                cache.build(&self.b, m, k, &self.free, &self.damping, slot);
                cache.tags[slot] = mask;
            }
            let map = &cache.maps[slot * ROWS * k..(slot + 1) * ROWS * k];
            let candidate = &mut self.candidate[..k];
            candidate.iter_mut().for_each(|x| *x = 0.0);
            for (col, &r) in map.chunks_exact(k).zip(&residual) {
                for (c, &x) in candidate.iter_mut().zip(&col[..k]) {
                    *c += x * r;
                }
            }
            for ((fi, &c), &fixed) in f.iter_mut().zip(candidate.iter()).zip(fixed.iter()) {
                *fi = if fixed { *fi } else { c };
            }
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

    /// Saturating wrenches for [`engine`]'s ±1 N limits.
    fn wrench(x: usize) -> [f64; 3] {
        [
            (x as f64 * 0.37).sin() * 4.0,
            (x as f64 * 0.91).cos() * 3.0,
            (x as f64 * 0.13).sin() * 2.0,
        ]
    }

    #[test]
    fn the_cached_maps_give_the_householder_least_squares_answer() {
        let mut cached = engine();
        let mut uncached = engine();
        uncached.cache = None;
        let (lb, ub) = ([-1.0; 6], [1.0; 6]);
        let mut rounds = 0;
        // Each wrench twice: the second time every round's fixed set is in the cache.
        for x in 0..40 {
            let tau = wrench(x);
            for _ in 0..2 {
                let (mut f1, mut f2) = ([0.0; 6], [0.0; 6]);
                let r1 = cached.solve(&tau, &lb, &ub, &mut f1).unwrap();
                let r2 = uncached.solve(&tau, &lb, &ub, &mut f2).unwrap();
                assert_eq!(r1, r2, "rounds, tau {tau:?}");
                // X_F τ_r and the QR solve round differently: by up to cond(T_F) ulps in f
                // (about 1e-11 N here), and by ulps of |τ| in the achieved wrench T f.
                for (a, b) in f1.iter().zip(&f2) {
                    assert!((a - b).abs() <= 1e-9, "tau {tau:?}: {f1:?} vs {f2:?}");
                }
                for (r, tau_r) in tau.iter().enumerate() {
                    let achieved =
                        |f: &[f64; 6]| (0..6).map(|j| cached.b[r * 6 + j] * f[j]).sum::<f64>();
                    let (a1, a2) = (achieved(&f1), achieved(&f2));
                    assert!(
                        (a1 - a2).abs() <= 1e-13 * (1.0 + tau_r.abs()),
                        "row {r}: {a1} vs {a2}"
                    );
                }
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

    #[test]
    fn a_redistributed_answer_does_not_depend_on_the_wrenches_before_it() {
        let mut warm = engine();
        let (lb, ub) = ([-1.0; 6], [1.0; 6]);
        for x in (0..40).rev() {
            let tau = wrench(x);
            let (mut f1, mut f2) = ([0.0; 6], [0.0; 6]);
            let r1 = warm.solve(&tau, &lb, &ub, &mut f1).unwrap();
            let r2 = engine().solve(&tau, &lb, &ub, &mut f2).unwrap();
            assert_eq!((r1, f1), (r2, f2), "tau {tau:?}");
        }
    }

    /// Cached against uncached (QR each round) and warm against fresh on `t` (m × k, by rows)
    /// with limits ±`limit`, over `wrenches`; returns the largest difference in f between the
    /// cached and uncached answers, and the number of redistribution rounds.
    fn compare(t: DMatrix<f64>, limit: f64, wrenches: &[Vec<f64>]) -> (f64, u32) {
        let k = t.ncols();
        let p = weighted_pseudoinverse(&t, &vec![1.0; k]);
        let new = || LinearEngine::new(&p, &t, vec![1.0; k], SaturationPolicy::Redistribute);
        let (mut cached, mut uncached) = (new(), new());
        uncached.cache = None;
        let (lb, ub) = (vec![-limit; k], vec![limit; k]);
        let (mut worst, mut rounds) = (0.0f64, 0);
        for tau in wrenches {
            let (mut f1, mut f2, mut f3) = (vec![0.0; k], vec![0.0; k], vec![0.0; k]);
            let r1 = cached.solve(tau, &lb, &ub, &mut f1).unwrap();
            uncached.solve(tau, &lb, &ub, &mut f2).unwrap();
            new().solve(tau, &lb, &ub, &mut f3).unwrap();
            assert_eq!(f1, f3, "warm and fresh differ, tau {tau:?}");
            for (a, b) in f1.iter().zip(&f2) {
                worst = worst.max((a - b).abs());
            }
            for r in 0..t.nrows() {
                let achieved = |f: &[f64]| (0..k).map(|j| t[(r, j)] * f[j]).sum::<f64>();
                let (a1, a2) = (achieved(&f1), achieved(&f2));
                let scale = 1.0 + tau[r].abs();
                assert!(
                    (a1 - a2).abs() <= 1e-12 * scale,
                    "row {r}: {a1} vs {a2}, tau {tau:?}"
                );
            }
            rounds += r1;
        }
        (worst, rounds)
    }

    #[test]
    fn more_than_8_thrusters_use_the_hashed_slots_with_the_same_answers() {
        // 3 × 10, unstructured, ±1 N: many fixed sets, more than the 32 hashed slots hold.
        let t = DMatrix::from_fn(3, 10, |i, j| ((i * 10 + j) * 7 % 13) as f64 / 6.0 - 1.0);
        let wrenches: Vec<Vec<f64>> = (0..300).map(|x| wrench(x).to_vec()).collect();
        let (worst, rounds) = compare(t, 1.0, &wrenches);
        assert!(rounds > 300, "the wrenches must saturate ({rounds} rounds)");
        assert!(worst <= 1e-9, "f differs by {worst}");
    }

    #[test]
    fn a_nearly_rank_deficient_free_set_keeps_the_achieved_wrench() {
        // Sway thrusters 2 and 3 saturate first; surge thrusters 0 and 1 are left nearly
        // parallel (cond ≈ 2e4), so X_F's entries are large and cancel in X_F τ_r.
        let t = DMatrix::from_row_slice(2, 4, &[1.0, 1.0, 0.0, 0.0, 0.0, 1e-4, 1.0, 1.0]);
        let wrenches: Vec<Vec<f64>> = (0..100)
            .map(|x| {
                vec![
                    (x as f64 * 0.37).sin() * 30.0,
                    (x as f64 * 0.91).cos() * 3.0,
                ]
            })
            .collect();
        let (worst, rounds) = compare(t, 10.0, &wrenches);
        assert!(rounds > 50, "the wrenches must saturate ({rounds} rounds)");
        // 1.3e-9 N seen (limits ±10 N): the near-null-space part, which μ alone decides.
        assert!(worst <= 1e-8, "f differs by {worst}");
    }
}
