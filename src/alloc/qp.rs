//! `qp`: the paper's constrained QP (eq. 4–5) solved with Clarabel, in a form that stays
//! feasible, as a two-stage (lexicographic) solve:
//!
//! 1. **Exact stage.** `min fᵀHf  s.t.  T f = τ,  lb ≤ f ≤ ub` — eq. 4–5 as written. When τ is
//!    attainable this is solved and *is* the answer: the slack is never used, so it cannot bend
//!    an attainable wrench.
//! 2. **Slack stage**, only when stage 1 is infeasible (τ outside the attainable set):
//!    `min fᵀHf + sᵀΓs  s.t.  T f + s = τ,  lb ≤ f ≤ ub`, with Γ = [`SLACK_PENALTY`] · max(H) ·
//!    diag(DOF priorities), the same objective as [`super::wls`]. It is solved condensed, the
//!    slack eliminated (s = τ − T f): `min ½fᵀPf + qᵀf  s.t.  lb ≤ f ≤ ub` with
//!    P = 2(H/Γ₀ + TᵀΠT) and q = −2TᵀΠτ (Π = diag of the priorities), scaled by 1/Γ₀
//!    (Γ₀ = SLACK_PENALTY · max H) so the solver sees numbers of order one. The same problem,
//!    with k variables and 2k rows instead of k + m and m + 2k: 0.78 of the instructions of
//!    the slack form on saturating 6 × 8 wrenches (docs/benchmarks.md).
//!
//! Which stage runs is decided by a cheap probe: the active-set method of [`super::wls`]
//! (≈1 µs) tells whether τ is attainable. Attainable: the exact stage (and the slack stage
//! only if Clarabel does not call it solved); not attainable: the slack stage alone, instead of
//! first paying for an infeasibility certificate. The probe only picks the stage; Clarabel
//! produces the answer. The same active-set engine is the allocator's fallback when neither
//! stage is usable ([`Engine::fallback`]).
//!
//! **Polish.** An interior-point answer is optimal only to Clarabel's tolerance, and the slack
//! stage's fᵀHf term sits 1e-12 below its slack term, under that tolerance: on its own it leaves
//! the null-space part of f (which only fᵀHf decides) wherever the iterations stopped — up to
//! O(1) N when the exact stage failed (MaxIterations) and the slack stage answered an
//! attainable wrench. So, as OSQP polishes, the active set is read off Clarabel's answer (a
//! bound is active where its dual exceeds its slack), the free thrusters are solved with the
//! active ones at their bounds ([`WlsEngine::polish`]: in the exact stage for the optimum of
//! the exact problem, T f = τ, not of J, whose Γ⁻¹ would move a poorly conditioned answer by
//! ~1e-6) and the optimality conditions are checked. Clarabel can stop Solved with a bound's
//! slack and dual both still small (seen: 2e-4 N and 5e-3, the bound in fact inactive), so a
//! failed check corrects the active set by one bound and checks again, a few times. A point
//! that passes is the optimum (both problems are strictly convex) and is the answer, else
//! Clarabel's is, with the thrusters of its active set placed exactly on their bounds (it
//! stops a few µN inside them, which would leave a thruster at its limit unflagged). The
//! polish also applies when the free thrusters do not span the DOFs (a lost DOF, or far beyond
//! the limits): its QR step is finished on the least-norm thrust with its wrench (`wls` module
//! doc), where Clarabel's answer, whose fᵀHf term is below its tolerance, was seen 4.6 N per
//! thruster off in the null space (ukwial with `vert` lost).
//!
//! In the slack stage the polish is tried on Clarabel's last iterate whatever its status (the
//! check certifies the answer, not the status): seen to rescue a MaxIterations on a random
//! 6 × 8 layout far outside its limits.
//!
//! Both solvers are built once per configuration; each call only updates `b` (τ and the
//! bounds; in the slack stage the bounds, and q from τ). Any status other than Solved /
//! AlmostSolved from the stage that decides, with no polished answer, is a failure, which the
//! allocator answers with its documented fallback.
//!
//! The exact stage's constraint rows and cones are those of [`super::sparse`]; the slack
//! stage has only its bound rows.
//!
//! **Current budget** (`max_current`). When the answer's modelled current is over the
//! budget, the budgeted slack stage is solved exactly by the active set of module
//! `budget_set`, with Clarabel (module `qp_budget`) where that declines. The probe
//! goes first: when its answer (J's optimum, which is also the slack stage's) is clearly over
//! the budget, the stages without the budget are not solved at all.

use clarabel::solver::{DefaultSolution, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use super::budget_set::BudgetActiveSet;
use super::engine::Engine;
use super::qp_budget::BudgetQp;
use super::sparse::{
    bounded_thrust_b, bounded_thrust_cones, bounded_thrust_rows, clarabel_settings,
    condensed_slack, csc,
};
use super::status::SolveFailure;
use super::thrusters::CurrentModel;
use super::wls::WlsEngine;
pub use super::wls::SLACK_PENALTY;

/// Interior-point iterations per stage.
pub const MAX_ITERATIONS: u32 = 60;

/// Clarabel's optimality and feasibility tolerances, 10× tighter than its defaults so that the
/// exact stage meets T f = τ and the constrained optimum well inside 1e-6 (the golden and
/// property tests check both). Iterative refinement is off: on these tiny, well-equilibrated
/// KKT systems it costs ~25 % of the time and changes no tested digit.
pub const TOLERANCE: f64 = 1e-9;

/// Clarabel's optimality and feasibility tolerances in the slack stage, 100× looser than the
/// exact stage's: its answer is polished, and the polish's check — not
/// Clarabel's tolerance — is what makes it the optimum; Clarabel's answer only needs to be
/// near enough for its active set to be read (or corrected by the polish). Where the polish
/// declines (the free thrusters do not span the DOFs) Clarabel's answer stands; the property
/// tests (J of `qp` within 1e-6 of `wls`'s, saturated or not) pass at 2000 cases with it.
/// Saves 12 % of `qp`'s instructions on saturating 6 × 8 wrenches (`examples/qp_callgrind`).
pub const SLACK_TOLERANCE: f64 = 1e-7;

pub struct QpEngine {
    m: usize,
    k: usize,
    exact: DefaultSolver<f64>,
    slack: DefaultSolver<f64>,
    /// b of the exact stage: [τ; ub; −lb].
    b_exact: Vec<f64>,
    /// b of the condensed slack stage: the bound part `[m..]` of `b_exact`, copied (Clarabel's
    /// `update_b` takes a sized type, not a slice).
    b_slack: Vec<f64>,
    /// q of the condensed slack stage: −2TᵀΠτ.
    q_slack: Vec<f64>,
    /// −2TᵀΠ, k × m row-major: q = q_of_tau · τ.
    q_of_tau: Vec<f64>,
    /// The active-set method: attainability probe, and the fallback.
    wls: WlsEngine,
    probe_f: Vec<f64>,
    /// The active set Clarabel's answer identifies, for the polish.
    active: Vec<i8>,
    /// The problem's data, for the budgeted problem: T (row-major), H, the priorities.
    t: Vec<f64>,
    weights: Vec<f64>,
    priority: Vec<f64>,
    /// The current budget as a constraint (`max_current`), and whether it bounded the last
    /// answer.
    budget: Option<BudgetQp>,
    /// The same problem by an active set (module `budget_set`): Clarabel's `budget` answers
    /// only where it declines.
    budget_set: Option<BudgetActiveSet>,
    /// The active set's start: the answer without the budget.
    budget_start: Vec<f64>,
    active_set_declines: u64,
    budget_limited: bool,
}

/// The active set of a Clarabel answer to either stage, whose rows are `m` equalities (the
/// exact stage's `T f = τ`; none in the condensed slack stage) then `f ≤ ub` and `−f ≤ −lb`:
/// a bound is active where its dual exceeds its slack, i.e. on the side of the
/// complementarity pair (slack · dual → 0) that went to zero.
fn active_set_of(solution: &DefaultSolution<f64>, m: usize, k: usize, active: &mut [i8]) {
    let (s, z) = (&solution.s, &solution.z);
    for (j, a) in active.iter_mut().enumerate().take(k) {
        let (up, low) = (m + j, m + k + j);
        *a = if z[up] > s[up] && z[up] >= z[low] {
            1
        } else if z[low] > s[low] {
            -1
        } else {
            0
        };
    }
}

/// Clarabel's thrust when the polish does not apply, with each thruster its active set puts on
/// a bound placed exactly on that bound: an interior-point answer only approaches an active
/// bound to within its tolerance (a few µN), which would leave a thruster that is at its limit
/// unflagged as saturated. The free thrusters keep Clarabel's values.
fn on_active_bounds(x: &[f64], active: &[i8], lb: &[f64], ub: &[f64], out: &mut [f64]) {
    for (j, f) in out.iter_mut().enumerate().take(lb.len()) {
        *f = match active[j] {
            1 => ub[j],
            -1 => lb[j],
            _ => x[j],
        };
    }
}

impl QpEngine {
    /// `t`: m × k row-major; `weights`: H diagonal; `priority`: per DOF row.
    pub fn new(
        t: &[f64],
        m: usize,
        k: usize,
        weights: &[f64],
        priority: &[f64],
    ) -> Result<QpEngine, String> {
        // The exact stage's constraint rows: [T f = τ] then [f ≤ ub] then [−f ≤ −lb].
        let a_exact = bounded_thrust_rows(t, m, k);
        let rows = m + 2 * k;
        let cones = bounded_thrust_cones(m, k);
        let b0 = vec![0.0; rows];

        // Stage 1: x = f, objective fᵀHf = ½ xᵀ(2H)x.
        let p_exact = csc(k, k, (0..k).map(|j| (j, j, 2.0 * weights[j])).collect());
        let exact = DefaultSolver::new(
            &p_exact,
            &vec![0.0; k],
            &csc(rows, k, a_exact),
            &b0,
            &cones,
            clarabel_settings(TOLERANCE, MAX_ITERATIONS)?,
        )
        .map_err(|e| format!("clarabel setup (exact stage): {e}"))?;

        // Stage 2, condensed: the slack s = τ − T f eliminated, x = f alone, objective
        // (fᵀHf + (τ − Tf)ᵀΓ(τ − Tf))/Γ₀ = fᵀ(H/Γ₀ + TᵀΠT)f − 2τᵀΠTf + const (Π = diag of the
        // priorities), i.e. P = 2(H/Γ₀ + TᵀΠT), q = −2TᵀΠτ, and only the bound rows.
        let gamma0 = SLACK_PENALTY * weights.iter().cloned().fold(0.0, f64::max);
        let (p_slack, tpt) = condensed_slack(t, m, k, weights, priority, gamma0);
        let slack = DefaultSolver::new(
            &csc(k, k, p_slack),
            &vec![0.0; k],
            // The bound rows alone: no equality rows.
            &csc(2 * k, k, bounded_thrust_rows(t, 0, k)),
            &vec![0.0; 2 * k],
            &[SupportedConeT::NonnegativeConeT(2 * k)],
            clarabel_settings(SLACK_TOLERANCE, MAX_ITERATIONS)?,
        )
        .map_err(|e| format!("clarabel setup (slack stage): {e}"))?;

        Ok(QpEngine {
            m,
            k,
            exact,
            slack,
            b_exact: b0,
            b_slack: vec![0.0; 2 * k],
            q_slack: vec![0.0; k],
            q_of_tau: tpt,
            wls: WlsEngine::new(t, m, k, weights, priority),
            probe_f: vec![0.0; k],
            active: vec![0; k],
            t: t.to_vec(),
            weights: weights.to_vec(),
            priority: priority.to_vec(),
            budget: None,
            budget_set: None,
            budget_start: vec![0.0; k],
            active_set_declines: 0,
            budget_limited: false,
        })
    }
}

impl Engine for QpEngine {
    /// Solves for τ within `[lb, ub]` into `out` (k), then, when a current budget is set and
    /// the answer's modelled current exceeds it, the budgeted problem: by the active set of
    /// module `budget_set`, or by Clarabel (module `qp_budget`) where that declines. The probe
    /// decides first: where `wls`'s answer (J's optimum, which the slack stage's answer is too)
    /// is clearly over the budget, the solve without it is skipped. Returns the total
    /// iterations (interior-point, or working-set changes), or why no stage produced a
    /// solution.
    fn solve(
        &mut self,
        tau: &[f64],
        lb: &[f64],
        ub: &[f64],
        out: &mut [f64],
    ) -> Result<u32, SolveFailure> {
        self.budget_limited = false;
        let (m, k) = (self.m, self.k);
        let Some(model_budget) = self.budget.as_ref().map(|b| b.budget) else {
            return self.solve_without_budget(tau, lb, ub, out, false);
        };
        // The probe never fails.
        let _ = self
            .wls
            .solve(&tau[..m], &lb[..k], &ub[..k], &mut self.probe_f);
        let over = |model: f64| model > model_budget * (1.0 + 1e-9) + 1e-9;
        let model_total =
            |e: &QpEngine, f: &[f64]| e.budget.as_ref().map_or(0.0, |b| b.model.total(f));
        let mut iterations = 0;
        if over(model_total(self, &self.probe_f)) {
            self.budget_start.copy_from_slice(&self.probe_f);
        } else {
            iterations = self.solve_without_budget(tau, lb, ub, out, true)?;
            if model_total(self, out) <= model_budget {
                return Ok(iterations);
            }
            self.budget_start.copy_from_slice(&out[..k]);
        }
        let mut answered = None;
        if let Some(set) = self.budget_set.as_mut() {
            let start = &self.budget_start;
            answered = set.solve(&tau[..m], &lb[..k], &ub[..k], start, out);
            if answered.is_none() {
                self.active_set_declines += 1;
            }
        }
        let steps = match answered {
            Some(steps) => steps,
            None => {
                let budget = self.budget.as_mut().expect("checked above");
                budget.solve(&tau[..m], &lb[..k], &ub[..k], out)?
            }
        };
        // Limited where the budget binds at the answer (the probe's margin can let an answer
        // through that the budget does not in fact bound).
        self.budget_limited = model_total(self, out) >= model_budget * (1.0 - 1e-6);
        Ok(iterations + steps)
    }

    fn set_current_budget(
        &mut self,
        model: Option<CurrentModel>,
        budget: f64,
    ) -> Result<(), String> {
        self.budget_set = match &model {
            Some(model) if budget > 0.0 => {
                let gamma0 = SLACK_PENALTY * self.weights.iter().cloned().fold(0.0, f64::max);
                Some(BudgetActiveSet::new(
                    &self.t,
                    self.m,
                    self.k,
                    &self.weights,
                    &self.priority,
                    gamma0,
                    model,
                    budget,
                ))
            }
            _ => None,
        };
        self.budget = match model {
            Some(model) if budget > 0.0 => Some(BudgetQp::new(
                &self.t,
                self.m,
                self.k,
                &self.weights,
                &self.priority,
                model,
                budget,
            )?),
            _ => None,
        };
        Ok(())
    }

    fn current_limited(&self) -> bool {
        self.budget_limited
    }

    /// Forgets the warm start of the active-set probe.
    fn reset(&mut self) {
        self.wls.reset();
    }

    /// `wls`, the probe's engine.
    fn fallback(&mut self) -> Option<&mut dyn Engine> {
        Some(&mut self.wls)
    }
}

impl QpEngine {
    /// How many budgeted solves the active set declined, left to Clarabel (module
    /// `budget_set`: expected only for 0 N outside rate-limited bounds or a budget below the
    /// model's idle current).
    pub fn active_set_declines(&self) -> u64 {
        self.active_set_declines
    }

    /// The two stages without the current budget (the module doc), after the probe if
    /// `probed` (its answer in `probe_f`).
    fn solve_without_budget(
        &mut self,
        tau: &[f64],
        lb: &[f64],
        ub: &[f64],
        out: &mut [f64],
        probed: bool,
    ) -> Result<u32, SolveFailure> {
        let (m, k) = (self.m, self.k);
        let (tau, lb, ub) = (&tau[..m], &lb[..k], &ub[..k]);
        bounded_thrust_b(&mut self.b_exact, tau, lb, ub);
        let usable =
            |s: SolverStatus| matches!(s, SolverStatus::Solved | SolverStatus::AlmostSolved);
        // Data updates cannot fail here: presolve is off and the structure never changes. Each
        // stage's data is updated only when that stage runs.
        let data_error = SolveFailure {
            stage: 0,
            status: SolverStatus::NumericalError,
        };
        // The probe never fails (and may have run already: `probed`).
        if !probed {
            let _ = self.wls.solve(tau, lb, ub, &mut self.probe_f);
        }
        let mut iterations = 0;
        if self.wls.problem().meets(tau, &self.probe_f) {
            if self.exact.update_b(&self.b_exact).is_err() {
                return Err(data_error);
            }
            self.exact.solve();
            iterations += self.exact.info.iterations;
            if usable(self.exact.solution.status) {
                active_set_of(&self.exact.solution, m, k, &mut self.active);
                if !self.wls.polish(tau, lb, ub, &self.active, true, out) {
                    on_active_bounds(&self.exact.solution.x, &self.active, lb, ub, out);
                }
                return Ok(iterations);
            }
        }
        for (j, q) in self.q_slack.iter_mut().enumerate() {
            *q = (0..m).map(|r| self.q_of_tau[j * m + r] * tau[r]).sum();
        }
        self.b_slack.copy_from_slice(&self.b_exact[m..]);
        if self.slack.update_b(&self.b_slack).is_err()
            || self.slack.update_q(&self.q_slack).is_err()
        {
            return Err(data_error);
        }
        self.slack.solve();
        iterations += self.slack.info.iterations;
        // The polish's check, not Clarabel's status, certifies an answer: the active set of an
        // iterate Clarabel stopped on without calling it solved (seen: MaxIterations on a
        // random 6 × 8 layout far outside its limits) is tried too. Only a usable status lets
        // Clarabel's own answer stand when the polish declines.
        let status = self.slack.solution.status;
        active_set_of(&self.slack.solution, 0, k, &mut self.active);
        if self.wls.polish(tau, lb, ub, &self.active, false, out) {
            return Ok(iterations);
        }
        if usable(status) {
            on_active_bounds(&self.slack.solution.x, &self.active, lb, ub, out);
            return Ok(iterations);
        }
        Err(SolveFailure { stage: 2, status })
    }
}

#[cfg(test)]
mod tests {
    //! The hand-derived problems of the `wls` tests, solved by Clarabel: the exact stage when
    //! the wrench is attainable, the slack stage when not. Clarabel's tolerance is 1e-9; the
    //! answers are expected to 1e-6.

    use super::*;

    fn solve(e: &mut QpEngine, tau: &[f64], lb: &[f64], ub: &[f64]) -> Vec<f64> {
        let mut f = vec![f64::NAN; lb.len()];
        let it = e.solve(tau, lb, ub, &mut f).expect("clarabel solves it");
        assert!(it >= 1);
        f
    }

    fn assert_close(got: &[f64], want: &[f64]) {
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "got {got:?}, want {want:?}");
        }
    }

    fn two_thrusters(weights: &[f64]) -> QpEngine {
        QpEngine::new(&[1.0, 1.0], 1, 2, weights, &[1.0]).unwrap()
    }

    #[test]
    fn exact_stage_splits_the_wrench_inversely_to_the_weights() {
        // min f₁² + 3f₂² s.t. f₁ + f₂ = 4: f = H⁻¹Tᵀy, y(1 + 1/3) = 4, f = [3, 1].
        let mut e = two_thrusters(&[1.0, 3.0]);
        let f = solve(&mut e, &[4.0], &[-10.0, -10.0], &[10.0, 10.0]);
        assert_close(&f, &[3.0, 1.0]);
    }

    #[test]
    fn exact_stage_with_one_bound_active() {
        // τ = 3, f₁ ≤ 1: the unconstrained [1.5, 1.5] breaks the bound; f = [1, 2].
        let mut e = two_thrusters(&[1.0, 1.0]);
        let f = solve(&mut e, &[3.0], &[-10.0, -10.0], &[1.0, 10.0]);
        assert_close(&f, &[1.0, 2.0]);
    }

    #[test]
    fn thrusters_on_active_bounds_are_placed_exactly_on_them() {
        // Clarabel stops a few µN inside an active bound; the active set says which bound.
        let x = [4.999_996_1, 1.0, -2.999_999_8];
        let (lb, ub) = ([-5.0, -5.0, -3.0], [5.0, 5.0, 5.0]);
        let mut out = [0.0; 3];
        on_active_bounds(&x, &[1, 0, -1], &lb, &ub, &mut out);
        assert_eq!(out, [5.0, 1.0, -3.0]);
    }

    #[test]
    fn slack_stage_saturates_both_thrusters() {
        // τ = 5, |fᵢ| ≤ 1: T f = τ is infeasible; min (fᵀf)/Γ₀ + s² s.t. f₁ + f₂ + s = 5 puts
        // both thrusters at +1 and s = 3.
        let mut e = two_thrusters(&[1.0, 1.0]);
        let f = solve(&mut e, &[5.0], &[-1.0, -1.0], &[1.0, 1.0]);
        assert_close(&f, &[1.0, 1.0]);
    }

    #[test]
    fn slack_stage_weighs_the_dofs_by_priority() {
        // One thruster on two DOFs, τ = [1, 3], priorities [3, 1]: T f = τ is infeasible;
        // 3(f − 1)² + (f − 3)² (+ f²/Γ₀) is least at f = 6/4 = 1.5.
        let mut e = QpEngine::new(&[1.0, 1.0], 2, 1, &[1.0], &[3.0, 1.0]).unwrap();
        let f = solve(&mut e, &[1.0, 3.0], &[-10.0], &[10.0]);
        assert_close(&f, &[1.5]);
    }

    #[test]
    fn the_fallback_is_the_probe_engine_and_agrees() {
        let mut e = two_thrusters(&[1.0, 1.0]);
        let f = solve(&mut e, &[3.0], &[-10.0, -10.0], &[1.0, 10.0]);
        let mut g = [0.0; 2];
        let wls = e.fallback().expect("qp falls back to wls");
        wls.solve(&[3.0], &[-10.0, -10.0], &[1.0, 10.0], &mut g)
            .unwrap();
        assert_close(&g, &f);
    }
}
