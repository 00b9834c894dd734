//! `wls`: the constrained allocation problem solved exactly by a dense active-set method
//! (Härkegård, "Efficient active set algorithms for solving constrained least squares problems
//! in aircraft control allocation", CDC 2002), started from the better of the previous solution
//! (warm start) and the clipped unconstrained optimum.
//!
//! Problem (shared with `qp`, see [`super::qp`]):
//!
//! ```text
//! minimise  J(f) = fᵀ H f + (T f − τ)ᵀ Γ (T f − τ)      subject to  lb ≤ f ≤ ub
//! ```
//!
//! i.e. the paper's eq. 4–5 with the slack s = τ − T f penalised by Γ = [`SLACK_PENALTY`] ·
//! max(H) · diag(DOF priorities).
//!
//! Each active-set step needs the optimum over the free thrusters F with the active ones held
//! at their bounds. With ρ = τ − T_A f_A that optimum is the regularised weighted least-norm
//! solution
//!
//! ```text
//! f_F = H_F⁻¹ T_Fᵀ y,   (Γ⁻¹ + T_F H_F⁻¹ T_Fᵀ) y = ρ          (range-space form, m × m)
//! ```
//!
//! solved by Cholesky. When the free thrusters no longer span every DOF that m × m matrix is
//! as ill-conditioned as Γ is large, and the step is instead the stacked least-squares problem
//! `min ‖[Γ^½ T_F; H_F^½] f_F − [Γ^½ ρ; 0]‖` solved by Householder QR. That step is backward
//! stable, but its residual is large (the wrench is not met) and its condition ~Γ^½, so the part
//! of f_F that only the small H term decides — the null space of T_F — carries an error of
//! ~κ²·eps·|residual| (0.01 N was seen on the BlueROV2 Heavy far beyond its limits). So the
//! answer of a QR step is finished on the least-H-norm thrust with the same wrench
//! (`free_set::least_norm_same_wrench`: J's optimum has exactly that form, and that matrix has T_F's
//! condition, not Γ's), which takes the null-space part to rounding.
//!
//! J's optimum meets an attainable wrench only to ~|τ|/(Γ σ²) along T_F's weakest direction;
//! either step's answer to a wrench it meets is therefore refined onto the exact problem's
//! T_F f_F = ρ by two proximal steps on the step's own factors, and kept if it passes the
//! optimality check (`WlsEngine::refine_exact`, `WlsEngine::refine_exact_qr`).

use super::dense::{free_columns_least_squares, SetSlots, StackedWork};
use super::engine::Engine;
pub use super::free_set::RANGE_SPACE_MIN_PIVOT;
use super::free_set::{cholesky_solve, factor_range_space, LeastNormWork, StepCache};
use super::status::{SolveFailure, ACHIEVED_TOLERANCE};

/// Γ / max(H): how much more one unit of unallocated wrench costs than one unit of thrust.
/// With it J's optimum meets an attainable wrench to ≈ |τ| / (Γ σ_min²), ~1e-8 relative for
/// a poorly conditioned T (σ_min = 0.01), and the thrust along T's weakest direction is off by
/// ~1/(Γ σ_min²): 4e-7 at σ_min = 1.6e-3, seen as a 3e-6 N miss on a random layout. So an
/// attainable wrench is finished on the exact problem (`WlsEngine::exact_finish`). The
/// range-space step only adds Γ⁻¹ to a diagonal, so there the large Γ costs no precision (for
/// the QR step, see the module doc).
pub const SLACK_PENALTY: f64 = 1e12;

/// Active-set iterations before the method stops with its current feasible point.
pub const MAX_ITERATIONS: u32 = 100;

/// Relative tolerance on the Lagrange multipliers below which an active bound is optimal.
pub const MULTIPLIER_TOLERANCE: f64 = 1e-12;

/// How far (relative to 1 + the larger |bound|) a free thruster of a polished answer may lie
/// outside its bounds and still pass as optimal (then clamped): rounding, not a different
/// active set.
pub const POLISH_BOUND_TOLERANCE: f64 = 1e-9;

/// Proximal steps that take a range-space answer from J's optimum to the exact problem's
/// (`WlsEngine::refine_exact`).
pub const EXACT_REFINEMENT_STEPS: usize = 2;

/// How many times [`WlsEngine::polish`] may correct the active set it was given (one bound
/// added or released each time) before it declines. 3 was enough for the slack form of `qp`'s
/// slack stage; its condensed form left a random 3-DOF layout 4 bounds off.
pub const POLISH_CORRECTIONS: usize = 8;

/// ρ − T_F f_F, row by row (`rho.len()` rows of the row-major m × k `t`), for the free
/// thrusters `free` of `target`, handed to `out(row, miss)`.
#[inline(always)]
fn free_miss(
    t: &[f64],
    k: usize,
    free: &[usize],
    target: &[f64],
    rho: &[f64],
    mut out: impl FnMut(usize, f64),
) {
    for (r, &rho_r) in rho.iter().enumerate() {
        let row = &t[r * k..(r + 1) * k];
        let tf: f64 = free.iter().map(|&j| row[j] * target[j]).sum();
        out(r, rho_r - tf);
    }
}

/// Γ per DOF row: [`SLACK_PENALTY`] × max(H) × priority.
fn gamma_for(weights: &[f64], priority: &[f64]) -> Vec<f64> {
    let hmax = weights.iter().cloned().fold(0.0, f64::max);
    priority.iter().map(|p| SLACK_PENALTY * hmax * p).collect()
}

/// H⁻¹Tᵀ(Γ⁻¹ + T H⁻¹ Tᵀ)⁻¹ (k × m) by columns; zero when the m × m matrix cannot be inverted.
fn unconstrained_map(t: &[f64], m: usize, k: usize, h: &[f64], gamma: &[f64]) -> Vec<f64> {
    let tm = nalgebra::DMatrix::from_row_slice(m, k, t);
    let hinv_tt = nalgebra::DMatrix::from_fn(k, m, |i, j| tm[(j, i)] / h[i]);
    let mut g = &tm * &hinv_tt;
    for r in 0..m {
        g[(r, r)] += 1.0 / gamma[r];
    }
    match g.try_inverse() {
        Some(inv) => {
            let u = hinv_tt * inv;
            (0..m * k).map(|x| u[(x % k, x / k)]).collect()
        }
        None => vec![0.0; m * k],
    }
}

/// The problem `wls` and `qp` solve: `J(f) = fᵀHf + (Tf − τ)ᵀΓ(Tf − τ)` for one
/// configuration (T, H and Γ), kept by the allocator to evaluate J without an engine.
#[derive(Clone, Debug)]
pub struct WlsProblem {
    m: usize,
    k: usize,
    /// m × k, row-major.
    t: Vec<f64>,
    /// Γ per DOF row.
    gamma: Vec<f64>,
    /// H diagonal.
    h: Vec<f64>,
}

impl WlsProblem {
    /// `t`: m × k row-major allocation matrix; `weights`: H diagonal; `priority`: per DOF row.
    pub fn new(t: &[f64], m: usize, k: usize, weights: &[f64], priority: &[f64]) -> WlsProblem {
        WlsProblem {
            m,
            k,
            t: t.to_vec(),
            gamma: gamma_for(weights, priority),
            h: weights.to_vec(),
        }
    }

    /// J(f) = fᵀHf + (Tf − τ)ᵀΓ(Tf − τ), the objective `wls` and `qp` minimise; `f` holds the
    /// enabled thrusters (k).
    pub fn objective(&self, tau: &[f64], f: &[f64]) -> f64 {
        // The thruster count known at compile time for the common sizes.
        match self.k {
            4 => self.objective_k(4, tau, f),
            8 => self.objective_k(8, tau, f),
            k => self.objective_k(k, tau, f),
        }
    }

    #[inline(always)]
    fn objective_k(&self, k: usize, tau: &[f64], f: &[f64]) -> f64 {
        let m = self.m;
        let (f, h) = (&f[..k], &self.h[..k]);
        let mut j: f64 = h.iter().zip(f).map(|(&h, &f)| h * f * f).sum();
        for (r, &tau_r) in tau.iter().enumerate().take(m) {
            let row = &self.t[r * k..(r + 1) * k];
            let e = row.iter().zip(f).map(|(x, y)| x * y).sum::<f64>() - tau_r;
            j += self.gamma[r] * e * e;
        }
        j
    }

    /// Whether `T f` meets τ: every |τᵣ − (T f)ᵣ| ≤ [`ACHIEVED_TOLERANCE`] × (1 + |τ|∞).
    pub fn meets(&self, tau: &[f64], f: &[f64]) -> bool {
        let (m, k) = (self.m, self.k);
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for (r, &tau_r) in tau.iter().enumerate().take(m) {
            let row = &self.t[r * k..(r + 1) * k];
            let tf: f64 = row.iter().zip(f).map(|(a, b)| a * b).sum();
            worst = worst.max((tau_r - tf).abs());
            scale = scale.max(tau_r.abs());
        }
        worst <= ACHIEVED_TOLERANCE * (1.0 + scale)
    }
}

#[derive(Clone, Debug)]
pub struct WlsEngine {
    problem: WlsProblem,
    /// √Γ per DOF row.
    sqrt_gamma: Vec<f64>,
    inv_h: Vec<f64>,
    sqrt_h: Vec<f64>,
    /// Active set: −1 at lb, +1 at ub, 0 free (warm start).
    active: Vec<i8>,
    /// Current point (warm start).
    f: Vec<f64>,
    // Work buffers.
    rho: Vec<f64>,
    s: Vec<f64>,
    gram: Vec<f64>,
    target: Vec<f64>,
    /// ρ − T_F f_F, for the proximal steps of [`Self::refine_exact_qr`].
    miss: Vec<f64>,
    /// J's free thrust and multipliers, put back if [`Self::refine_exact_qr`] does not help.
    refine_from: Vec<f64>,
    refine_y: Vec<f64>,
    free: Vec<usize>,
    work: StackedWork,
    step_cache: Option<StepCache>,
    /// For the null-space finish of the QR step ([`least_norm_same_wrench`](super::free_set::least_norm_same_wrench)).
    least_norm: LeastNormWork,
    /// T by columns (`t_cols[j * m + r]`), for f_F = H_F⁻¹ T_Fᵀ y.
    t_cols: Vec<f64>,
    /// The unconstrained optimum map H⁻¹Tᵀ(Γ⁻¹ + T H⁻¹ Tᵀ)⁻¹ by columns (`[j * k + i]`), for
    /// the clipped cold start; and the candidate point and active set it gives.
    unconstrained: Vec<f64>,
    cold_f: Vec<f64>,
    cold_active: Vec<i8>,
}

impl WlsEngine {
    /// `t`: m × k row-major allocation matrix; `weights`: H diagonal; `priority`: per DOF row.
    pub fn new(t: &[f64], m: usize, k: usize, weights: &[f64], priority: &[f64]) -> WlsEngine {
        let problem = WlsProblem::new(t, m, k, weights, priority);
        WlsEngine {
            sqrt_gamma: problem.gamma.iter().map(|g| g.sqrt()).collect(),
            problem,
            inv_h: weights.iter().map(|h| 1.0 / h).collect(),
            sqrt_h: weights.iter().map(|h| h.sqrt()).collect(),
            active: vec![0; k],
            f: vec![0.0; k],
            rho: vec![0.0; m],
            s: vec![0.0; m],
            gram: vec![0.0; m * m],
            target: vec![0.0; k],
            miss: vec![0.0; m],
            refine_from: vec![0.0; k],
            refine_y: vec![0.0; m],
            free: Vec::with_capacity(k),
            work: StackedWork::new(m, k),
            step_cache: StepCache::new(m, k),
            least_norm: LeastNormWork::new(m, k),
            t_cols: (0..k * m).map(|x| t[(x % m) * k + x / m]).collect(),
            unconstrained: unconstrained_map(t, m, k, weights, &gamma_for(weights, priority)),
            cold_f: vec![0.0; k],
            cold_active: vec![0; k],
        }
    }

    /// The problem this engine solves.
    pub fn problem(&self) -> &WlsProblem {
        &self.problem
    }

    /// The optimum over the free thrusters with the active ones fixed, into `self.target`;
    /// leaves Γ s (s = the slack at that optimum) in `self.s`. Returns false when it took the
    /// QR step (no range-space factor in `self.gram` then); true for the range-space step and
    /// when no thruster is free.
    fn free_optimum(&mut self, tau: &[f64]) -> bool {
        let (m, k) = (self.problem.m, self.problem.k);
        // ρ = τ − T_A f_A
        for (r, &tau_r) in tau.iter().enumerate().take(m) {
            let row = &self.problem.t[r * k..(r + 1) * k];
            let mut acc = tau_r;
            for ((&t, &active), &f) in row.iter().zip(&self.active).zip(&self.f) {
                if active != 0 {
                    acc -= t * f;
                }
            }
            self.rho[r] = acc;
        }
        if self.free.is_empty() {
            for r in 0..m {
                self.s[r] = self.problem.gamma[r] * self.rho[r];
            }
            return true;
        }
        // Range space: the Cholesky factor of G = T_F H_F⁻¹ T_Fᵀ + Γ⁻¹ (in `self.gram`). Fewer
        // free thrusters than DOFs cannot span them: go straight to QR.
        let well_posed = self.free.len() >= m && self.range_space_factor();
        if well_posed {
            // y = G⁻¹ ρ (in self.s), then f_F = H_F⁻¹ T_Fᵀ y. At this optimum Γ s = y exactly
            // (s = ρ − T_F f_F = Γ⁻¹ y), which gives the multipliers without cancellation.
            self.s.copy_from_slice(&self.rho);
            cholesky_solve(&self.gram, m, &mut self.s);
            self.free_from_y();
            return true;
        }
        // Null space reached: stacked least squares by QR, rows [Γ^½ T_F; H_F^½].
        self.stacked_step(false);
        let (gamma, s) = (&self.problem.gamma, &mut self.s);
        free_miss(
            &self.problem.t,
            k,
            &self.free,
            &self.target,
            &self.rho,
            |r, x| s[r] = gamma[r] * x,
        );
        false
    }

    /// The QR step's stacked least squares over the free thrusters,
    /// `min ‖Γ^½(T_F x − r)‖² + ‖H_F^½ x‖²`: with `correction` false, r = ρ and x is written to
    /// `self.target`; with it, r = `self.miss` and x is added to `self.target` (a proximal
    /// step of [`Self::refine_exact_qr`]). The factors of a free set seen before come from the
    /// cache.
    fn stacked_step(&mut self, correction: bool) {
        let (m, k) = (self.problem.m, self.problem.k);
        let (rhs, target) = if correction {
            (&self.miss, &mut self.target)
        } else {
            (&self.rho, &mut self.target)
        };
        let mut write = |j: usize, x: f64| {
            if correction {
                target[j] += x;
            } else {
                target[j] = x;
            }
        };
        match self.step_cache.as_mut() {
            Some(cache) => cache.least_squares(
                &self.problem.t,
                m,
                k,
                SetSlots::mask(&self.free),
                &self.free,
                &self.sqrt_gamma,
                &self.sqrt_h,
                rhs,
                &mut write,
            ),
            None => free_columns_least_squares(
                &self.problem.t,
                m,
                k,
                &self.free,
                Some(&self.sqrt_gamma),
                &self.sqrt_h,
                rhs,
                &mut self.work,
                &mut write,
            ),
        }
    }

    /// The Cholesky factor of G = T_F H_F⁻¹ T_Fᵀ + Γ⁻¹ for the free set `self.free` into
    /// `self.gram` (lower triangle), or false when a pivot falls below
    /// [`RANGE_SPACE_MIN_PIVOT`] (then the QR step answers). G depends only on which thrusters
    /// are free, so a free set seen before copies its factor from the cache instead of forming
    /// and factoring G: the same numbers, bit for bit.
    fn range_space_factor(&mut self) -> bool {
        let m = self.problem.m;
        let Some(cache) = self.step_cache.as_mut() else {
            return factor_range_space(
                &self.problem.t,
                self.problem.m,
                self.problem.k,
                &self.problem.gamma,
                &self.inv_h,
                &self.free,
                &mut self.gram,
            );
        };
        let mask = SetSlots::mask(&self.free);
        let slot = cache.slot(mask);
        let factor = &mut cache.factors[slot * m * m..(slot + 1) * m * m];
        if cache.tags[slot] != mask {
            cache.ok[slot] = factor_range_space(
                &self.problem.t,
                m,
                self.problem.k,
                &self.problem.gamma,
                &self.inv_h,
                &self.free,
                factor,
            );
            cache.tags[slot] = mask;
        }
        self.gram.copy_from_slice(factor);
        cache.ok[slot]
    }

    /// f_F = H_F⁻¹ T_Fᵀ y into `self.target`, y in `self.s`.
    fn free_from_y(&mut self) {
        match self.problem.m {
            3 => self.free_from_y_m(3),
            4 => self.free_from_y_m(4),
            6 => self.free_from_y_m(6),
            m => self.free_from_y_m(m),
        }
    }

    #[inline(always)]
    fn free_from_y_m(&mut self, m: usize) {
        let y = &self.s[..m];
        for &j in &self.free {
            // Column j of T (`t_cols`, contiguous), summed over the rows in order.
            let col = &self.t_cols[j * m..(j + 1) * m];
            let mut acc = 0.0;
            for (&t, &y) in col.iter().zip(y) {
                acc += t * y;
            }
            self.target[j] = acc * self.inv_h[j];
        }
    }

    /// The most negative multiplier of the active bounds at the current point, with the
    /// magnitude it is judged against: `(i, λᵢ, scale)`, or None when no bound is active. Needs
    /// Γ s of the free optimum in `self.s` ([`Self::free_optimum`]). λᵢ = ±(tᵢᵀ Γ s − hᵢ fᵢ),
    /// half the negative gradient of J, signed so that λᵢ ≥ 0 means the bound holds J down.
    /// With `skip_fixed`, a thruster with lb = ub (a rate limit at dt = 0), which is held
    /// whatever the sign, is left out ([`Self::polish`]; the active-set loop keeps its
    /// historical behaviour).
    fn worst_multiplier(
        &self,
        lb: &[f64],
        ub: &[f64],
        skip_fixed: bool,
    ) -> Option<(usize, f64, f64)> {
        let (m, k) = (self.problem.m, self.problem.k);
        let mut worst: Option<(usize, f64)> = None;
        let mut scale: f64 = 0.0;
        for i in 0..k {
            if self.active[i] == 0 || (skip_fixed && lb[i] >= ub[i]) {
                continue;
            }
            let mut g = -self.problem.h[i] * self.f[i];
            let mut size = (self.problem.h[i] * self.f[i]).abs();
            for r in 0..m {
                let term = self.problem.t[r * k + i] * self.s[r];
                g += term;
                size += term.abs();
            }
            scale = scale.max(size);
            let lambda = self.active[i] as f64 * g;
            if worst.is_none_or(|(_, l)| lambda < l) {
                worst = Some((i, lambda));
            }
        }
        worst.map(|(i, l)| (i, l, scale))
    }

    /// The active-set method for `tau` within `[lb, ub]`, writing `out` (k). Returns the
    /// iterations used.
    fn active_set(&mut self, tau: &[f64], lb: &[f64], ub: &[f64], out: &mut [f64]) -> u32 {
        let (m, k) = (self.problem.m, self.problem.k);
        // Warm start: previous point and active set, made feasible for the new bounds.
        for i in 0..k {
            self.f[i] = match self.active[i] {
                -1 => lb[i],
                1 => ub[i],
                _ => self.f[i].max(lb[i]).min(ub[i]),
            };
            if !self.f[i].is_finite() {
                self.f[i] = 0.0f64.max(lb[i]).min(ub[i]);
                self.active[i] = 0;
            }
        }
        // Cold start: the unconstrained optimum clipped to the bounds, the clipped thrusters
        // active. When the wrench jumped, it is often nearer the answer; keep the better of
        // the two starting points by the objective (both are feasible).
        self.cold_f.iter_mut().for_each(|x| *x = 0.0);
        for (j, &t) in tau.iter().enumerate().take(m) {
            for (f, &u) in self
                .cold_f
                .iter_mut()
                .zip(&self.unconstrained[j * k..(j + 1) * k])
            {
                *f += u * t;
            }
        }
        for i in 0..k {
            let f = self.cold_f[i];
            (self.cold_f[i], self.cold_active[i]) = if f >= ub[i] {
                (ub[i], 1)
            } else if f <= lb[i] {
                (lb[i], -1)
            } else if f.is_finite() {
                (f, 0)
            } else {
                (0.0f64.max(lb[i]).min(ub[i]), 0)
            };
        }
        if self.problem.objective(tau, &self.cold_f) < self.problem.objective(tau, &self.f) {
            self.f.copy_from_slice(&self.cold_f);
            self.active.copy_from_slice(&self.cold_active);
        }
        let mut iterations = 0;
        while iterations < MAX_ITERATIONS {
            iterations += 1;
            self.free.clear();
            self.free.extend((0..k).filter(|&i| self.active[i] == 0));
            let range_space = self.free_optimum(tau);
            // Step towards the free optimum as far as the bounds allow.
            let mut alpha = 1.0;
            let mut blocking: Option<(usize, i8)> = None;
            for &j in &self.free {
                let (from, to) = (self.f[j], self.target[j]);
                if to > ub[j] && to > from {
                    let a = (ub[j] - from) / (to - from);
                    if a < alpha {
                        alpha = a;
                        blocking = Some((j, 1));
                    }
                } else if to < lb[j] && to < from {
                    let a = (lb[j] - from) / (to - from);
                    if a < alpha {
                        alpha = a;
                        blocking = Some((j, -1));
                    }
                }
            }
            let alpha = alpha.max(0.0);
            for &j in &self.free {
                self.f[j] += alpha * (self.target[j] - self.f[j]);
            }
            if let Some((j, side)) = blocking {
                self.f[j] = if side > 0 { ub[j] } else { lb[j] };
                self.active[j] = side;
                continue;
            }
            // Optimal on this active set (the full step reached the free optimum, so Γ s is in
            // self.s): all multipliers ≥ 0 means optimal, else release the most negative.
            match self.worst_multiplier(lb, ub, false) {
                Some((i, l, scale)) if l < -MULTIPLIER_TOLERANCE * scale => self.active[i] = 0,
                _ => {
                    if range_space {
                        self.exact_finish(tau, lb, ub);
                    } else {
                        self.least_norm_finish(tau, lb, ub);
                    }
                    break;
                }
            }
        }
        out[..k].copy_from_slice(&self.f);
        iterations
    }
}

impl Engine for WlsEngine {
    /// Solves for `tau` within `[lb, ub]`, writing `out` (k). Returns the iterations used;
    /// never fails (after [`MAX_ITERATIONS`] it returns its current feasible point).
    fn solve(
        &mut self,
        tau: &[f64],
        lb: &[f64],
        ub: &[f64],
        out: &mut [f64],
    ) -> Result<u32, SolveFailure> {
        Ok(self.active_set(tau, lb, ub, out))
    }

    /// Forgets the warm start (after a reset to zero thrust).
    fn reset(&mut self) {
        self.active.iter_mut().for_each(|w| *w = 0);
        self.f.iter_mut().for_each(|x| *x = 0.0);
    }
}

#[path = "wls_finish.rs"]
mod finish;

#[cfg(test)]
#[path = "wls_tests.rs"]
mod tests;
