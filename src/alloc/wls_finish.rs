//! The finishes of [`WlsEngine`]'s answers: the refinement of an answer to a wrench it meets
//! onto the exact problem T_F f_F = ρ (after either step), the least-norm finish of the QR
//! step, and the polish of another solver's answer (`qp`'s). The active-set method itself, its
//! steps and its multipliers are in the parent module.

use super::super::free_set::{cholesky_solve, least_norm_same_wrench};
use super::super::status::ACHIEVED_TOLERANCE;
use super::{
    free_miss, WlsEngine, EXACT_REFINEMENT_STEPS, MULTIPLIER_TOLERANCE, POLISH_BOUND_TOLERANCE,
    POLISH_CORRECTIONS,
};

impl WlsEngine {
    /// After a QR step of [`Self::free_optimum`] on a wrench it meets: moves f_F
    /// (`self.target`) from J's optimum to a solution of the exact problem's constraint
    /// T_F f_F = ρ, as [`Self::refine_exact`] does after a range-space step. J's answer misses ρ
    /// by ~ρ·H/(Γ σ²) along T_F's weakest direction: 6e-6 N on a random square 6 × 6 layout
    /// with σ_min = 1.1e-3 (whose G the range-space step declines), where the pseudo-inverse
    /// is exact. Each proximal step `f_F ← f_F + argmin ‖Γ^½(T_F Δ − (ρ − T_F f_F))‖² +
    /// ‖H_F^½ Δ‖²` (the same factors, another right-hand side) multiplies that error by
    /// H/(Γ σ² + H) < 1; [`EXACT_REFINEMENT_STEPS`] of them take it to rounding. The
    /// null-space part is left to [`Self::least_norm_target`].
    ///
    /// The multipliers follow: a step has H Δ = T_Fᵀ Γ r' (r' the miss after it), so
    /// y ← y + Γ r' after each step, from J's y = Γ s (`self.s`), which the optimality checks
    /// then read. If the refined point does not miss ρ by less than J's did (a T_F so poorly
    /// conditioned that the steps are themselves rounding), J's point and multipliers are put
    /// back and the result is false.
    fn refine_exact_qr(&mut self) -> bool {
        let m = self.problem.m;
        let miss_of_j = (0..m)
            .map(|r| (self.s[r] / self.problem.gamma[r]).abs())
            .fold(0.0f64, f64::max);
        for &j in &self.free {
            self.refine_from[j] = self.target[j];
        }
        self.refine_y.copy_from_slice(&self.s[..m]);
        for step in 0..=EXACT_REFINEMENT_STEPS {
            let miss = &mut self.miss;
            free_miss(
                &self.problem.t,
                self.problem.k,
                &self.free,
                &self.target,
                &self.rho,
                |r, x| miss[r] = x,
            );
            if step > 0 {
                for r in 0..m {
                    self.s[r] += self.problem.gamma[r] * self.miss[r];
                }
            }
            if step < EXACT_REFINEMENT_STEPS {
                self.stacked_step(true);
            }
        }
        let miss = self.miss.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        if miss <= miss_of_j {
            return true;
        }
        for &j in &self.free {
            self.target[j] = self.refine_from[j];
        }
        self.s[..m].copy_from_slice(&self.refine_y);
        false
    }

    /// Whether every free thruster of `self.target` is within its bounds (to
    /// [`POLISH_BOUND_TOLERANCE`]).
    fn target_within(&self, lb: &[f64], ub: &[f64]) -> bool {
        self.free.iter().all(|&j| {
            let x = self.target[j];
            let slack = POLISH_BOUND_TOLERANCE * (1.0 + lb[j].abs().max(ub[j].abs()));
            x >= lb[j] - slack && x <= ub[j] + slack
        })
    }

    /// Whether no active bound's multiplier (from `self.s`) is below the tolerance.
    fn multipliers_hold(&self, lb: &[f64], ub: &[f64]) -> bool {
        match self.worst_multiplier(lb, ub, false) {
            Some((_, l, scale)) => l >= -MULTIPLIER_TOLERANCE * scale,
            None => true,
        }
    }

    /// The free thrusters take `self.target`, clamped to their bounds.
    fn commit_target(&mut self, lb: &[f64], ub: &[f64]) {
        for &j in &self.free {
            self.f[j] = self.target[j].max(lb[j]).min(ub[j]);
        }
    }

    /// Whether J's optimum on the current active set meets τ: its slack Γ⁻¹y (`self.s` holds
    /// Γ s = y) within the [`ACHIEVED_TOLERANCE`] of [`WlsProblem::meets`].
    fn meets_on_active_set(&self, tau: &[f64]) -> bool {
        let m = self.problem.m;
        let scale = tau.iter().take(m).fold(0.0f64, |a, t| a.max(t.abs()));
        (0..m).all(|r| {
            (self.s[r] / self.problem.gamma[r]).abs() <= ACHIEVED_TOLERANCE * (1.0 + scale)
        })
    }

    /// After a range-space step of [`Self::free_optimum`] (its factor of G + Γ⁻¹ still in
    /// `self.gram`): moves y (`self.s`) and f_F (`self.target`) from J's optimum on the current
    /// active set to that of the equality-constrained problem `min f_FᵀH_F f_F  s.t.
    /// T_F f_F = ρ` (`qp`'s exact stage), whose y solves G y = ρ. J's y is off by a relative
    /// ~Γ⁻¹/λ_min(G): 1e-12 for a well-conditioned T_F, but ~4e-7 for one with
    /// σ_min = 1.6e-3 (a random layout the property tests found), which the thrust shows at
    /// ~3e-6 relative. Each step `y ← (G + Γ⁻¹)⁻¹(ρ + Γ⁻¹ y)` (proximal point: no residual to
    /// form, no cancellation, the factor reused) multiplies the error along each eigenvector
    /// of G by Γ⁻¹/(λ + Γ⁻¹) < 1; [`EXACT_REFINEMENT_STEPS`] of them take 4e-7 to ~1e-20.
    fn refine_exact(&mut self) {
        let m = self.problem.m;
        for _ in 0..EXACT_REFINEMENT_STEPS {
            for r in 0..m {
                self.s[r] = self.rho[r] + self.s[r] / self.problem.gamma[r];
            }
            cholesky_solve(&self.gram, m, &mut self.s);
        }
        self.free_from_y();
    }

    /// Polishes another solver's answer (`qp`: Clarabel's) on the active set it identified:
    /// with the thrusters of `active` (−1 at lb, +1 at ub, 0 free) held at those bounds, solves
    /// for the free optimum (the active-set method's step) and checks the optimality
    /// conditions: every free thruster within its bounds (to [`POLISH_BOUND_TOLERANCE`], then
    /// clamped) and every active bound's multiplier ≥ 0 (to [`MULTIPLIER_TOLERANCE`], as the
    /// active-set method judges them). The problem is J's or, with `exact`, that of `qp`'s
    /// exact stage (T f = τ; see `Self::refine_exact`). Both are strictly convex (H > 0), so
    /// a point that passes is *the* optimum: it is written to `out` and the result is true.
    ///
    /// An interior-point answer can misread a bound whose slack and dual are both still small
    /// when it stops (seen: slack 2e-4 N and dual 5e-3 at Clarabel's Solved, the bound in fact
    /// inactive). The check then fails on that thruster, so a failed check corrects the active
    /// set as an active-set step would, without its line search — the free thruster furthest
    /// outside its bounds is put on that bound, else the active bound with the most negative
    /// multiplier is released — and checks again, up to [`POLISH_CORRECTIONS`] times. The check
    /// is what makes a point the optimum, not the way its active set was found. If no active
    /// set passes, `out` is left alone and the result is false. The last point tried becomes
    /// the warm start either way.
    pub fn polish(
        &mut self,
        tau: &[f64],
        lb: &[f64],
        ub: &[f64],
        active: &[i8],
        exact: bool,
        out: &mut [f64],
    ) -> bool {
        let k = self.problem.k;
        for i in 0..k {
            // A fixed thruster (lb = ub) is active whatever the other solver said.
            self.active[i] = if lb[i] >= ub[i] && active[i] == 0 {
                1
            } else {
                active[i]
            };
            match self.active[i] {
                -1 => self.f[i] = lb[i],
                1 => self.f[i] = ub[i],
                _ => {}
            }
        }
        for _ in 0..=POLISH_CORRECTIONS {
            self.free.clear();
            self.free.extend((0..k).filter(|&i| self.active[i] == 0));
            // For the exact problem either step's answer is refined onto T_F f_F = ρ (the
            // range-space step with its factor; the QR step with its factors, if the point
            // meets ρ), so the checks below read the exact problem's point and multipliers.
            // The QR step's answer is then finished on the least-norm thrust with its wrench;
            // if that finish declines (see least_norm_same_wrench), the QR point stays and is
            // checked as it is.
            if self.free_optimum(tau) {
                if exact {
                    self.refine_exact();
                }
            } else {
                if exact && self.meets_on_active_set(tau) {
                    self.refine_exact_qr();
                }
                self.least_norm_target();
            }
            // The free thruster furthest outside its bounds (relative to 1 + |bound|).
            let mut outside: Option<(usize, i8, f64)> = None;
            for &j in &self.free {
                let x = self.target[j];
                let size = 1.0 + lb[j].abs().max(ub[j].abs());
                let slack = POLISH_BOUND_TOLERANCE * size;
                let (side, by) = if x > ub[j] + slack {
                    (1, (x - ub[j]) / size)
                } else if x < lb[j] - slack {
                    (-1, (lb[j] - x) / size)
                } else if x.is_nan() {
                    return false;
                } else {
                    continue;
                };
                if outside.is_none_or(|(_, _, b)| by > b) {
                    outside = Some((j, side, by));
                }
            }
            if let Some((j, side, _)) = outside {
                self.active[j] = side;
                self.f[j] = if side > 0 { ub[j] } else { lb[j] };
                continue;
            }
            for &j in &self.free {
                self.f[j] = self.target[j].max(lb[j]).min(ub[j]);
            }
            match self.worst_multiplier(lb, ub, true) {
                Some((i, l, scale)) if l < -MULTIPLIER_TOLERANCE * scale => self.active[i] = 0,
                _ => {
                    out[..k].copy_from_slice(&self.f);
                    return true;
                }
            }
        }
        false
    }

    /// Moves the free thrusters of `self.target` to the least-norm thrust with the same wrench:
    /// the QR step's null-space part carries an error ~κ²·eps·|residual| (module doc), J's
    /// optimum has none ([`least_norm_same_wrench`]). The wrench, so Γ s and the multipliers,
    /// stay as they were.
    fn least_norm_target(&mut self) -> bool {
        if self.least_norm.known_full_column_rank(&self.free) {
            // No null space: the QR step's thrust is the only one with its wrench.
            return true;
        }
        let done = least_norm_same_wrench(
            &self.problem.t,
            self.problem.m,
            self.problem.k,
            &self.inv_h,
            &self.free,
            &mut self.target,
            &mut self.least_norm,
        );
        self.least_norm.record(&self.free);
        done
    }

    /// The active-set method has found J's optimum on its active set by a QR step (the free
    /// thrusters do not span the DOFs, or span them too poorly for the range-space step):
    /// when that point meets τ, moves it onto T_F f_F = ρ ([`Self::refine_exact_qr`]), then
    /// takes it to the least-norm thrust with its wrench ([`Self::least_norm_target`]), and
    /// keeps the result if it stays within the bounds (to [`POLISH_BOUND_TOLERANCE`], then
    /// clamped) and, when refined, its multipliers hold; else J's point. Once per solve, not
    /// per step: the steps before only lead to this active set.
    pub(super) fn least_norm_finish(&mut self, tau: &[f64], lb: &[f64], ub: &[f64]) {
        for &j in &self.free {
            self.target[j] = self.f[j];
        }
        let refined = self.meets_on_active_set(tau) && self.refine_exact_qr();
        if !self.least_norm_target() && !refined {
            return;
        }
        if self.target_within(lb, ub) && (!refined || self.multipliers_hold(lb, ub)) {
            self.commit_target(lb, ub);
        }
    }

    /// The active-set method has found J's optimum on its active set by a range-space step. If
    /// that point meets τ (J's slack Γ⁻¹y within the [`WlsProblem::meets`] tolerance), the
    /// exact problem's optimum on the same active set ([`Self::refine_exact`]) replaces it when
    /// it passes the optimality check of [`Self::polish`]: then T f = τ to rounding instead of
    /// to ~|τ|/(Γ σ_min²), which a poorly conditioned T needs to meet the 1e-6 promise. An
    /// unattainable wrench is left to J, and so is a refined point that fails the check.
    pub(super) fn exact_finish(&mut self, tau: &[f64], lb: &[f64], ub: &[f64]) {
        if !self.meets_on_active_set(tau) {
            return;
        }
        self.refine_exact();
        if self.target_within(lb, ub) && self.multipliers_hold(lb, ub) {
            self.commit_target(lb, ub);
        }
    }
}
