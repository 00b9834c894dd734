//! `qp` with a current budget (`max_current`): the total current as one more convex
//! constraint, solved by Clarabel when `qp`'s answer without it draws more than the budget
//! and the active set of [`super::budget_set`] (the same problem, exactly, in about 25
//! microseconds instead of ~150) declines it: 0 N outside a thruster's bounds under rate
//! limits, a budget below the model's idle current, and the other cases its module doc lists.
//!
//! The current of thruster i is bounded above by a convex piecewise-linear function of its
//! thrust, `g_i(f_i) = max_j (a_ij f_i + b_ij)` ([`crate::thruster::AtVoltage::current_bound`]:
//! never below the measured current). With epigraph variables `c_i ≥ g_i(f_i)` the budget is
//! linear, and the problem is `qp`'s condensed slack stage (the same objective J, so the DOF
//! priorities decide which axis gives way) plus rows:
//!
//! ```text
//! x = [f; c]:  min ½ fᵀ P f + qᵀ f            (P, q: qp's condensed slack stage)
//!              lb ≤ f ≤ ub
//!              a_ij f_i − c_i ≤ −b_ij          (every thruster i, every line j)
//!              Σ c_i ≤ max_current
//! ```
//!
//! Its answer meets the budget for the model, hence for the data: Σ current(f_i) ≤ Σ g_i(f_i)
//! ≤ Σ c_i ≤ max_current. The model depends on the voltage: the solver is built again when the
//! voltage changes ([`BudgetQp::new`]), never per tick.
//!
//! No polish follows, unlike `qp` without a budget: the budget row couples the thrusters, so
//! fixing an active set of bounds does not give the optimum. Clarabel's tolerance (1e-9)
//! leaves the part of f that only the 1e-12-weighted fᵀHf term decides (its null-space part)
//! less precise than without a budget; the thrust is within its limits and the budget
//! whatever it is.

use clarabel::solver::{DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use super::sparse::{clarabel_settings, condensed_slack, csc};
use super::wls::SLACK_PENALTY;

/// Clarabel's tolerances and iteration limit for the budgeted problem: those of `qp`'s exact
/// stage.
const TOLERANCE: f64 = 1e-9;
const MAX_ITERATIONS: u32 = 60;
use super::status::SolveFailure;
use super::thrusters::CurrentModel;

/// The budgeted problem of one configuration at one voltage.
pub struct BudgetQp {
    m: usize,
    k: usize,
    pub model: CurrentModel,
    pub budget: f64,
    solver: DefaultSolver<f64>,
    /// b: [ub; −lb; −b_ij …; budget].
    b: Vec<f64>,
    /// q: [−2TᵀΠτ; 0].
    q: Vec<f64>,
    q_of_tau: Vec<f64>,
}

impl BudgetQp {
    pub fn new(
        t: &[f64],
        m: usize,
        k: usize,
        weights: &[f64],
        priority: &[f64],
        model: CurrentModel,
        budget: f64,
    ) -> Result<BudgetQp, String> {
        let gamma0 = SLACK_PENALTY * weights.iter().cloned().fold(0.0, f64::max);
        let (p, q_of_tau) = condensed_slack(t, m, k, weights, priority, gamma0);
        let n_lines: usize = model.lines.iter().map(Vec::len).sum();
        let rows = 2 * k + n_lines + 1;
        let mut a = Vec::with_capacity(2 * k + 2 * n_lines + k);
        let mut b = vec![0.0; rows];
        for j in 0..k {
            a.push((j, j, 1.0));
            a.push((k + j, j, -1.0));
        }
        let mut row = 2 * k;
        for (i, lines) in model.lines.iter().enumerate() {
            for &(slope, intercept) in lines {
                a.push((row, i, slope));
                a.push((row, k + i, -1.0));
                b[row] = -intercept;
                row += 1;
            }
        }
        for i in 0..k {
            a.push((row, k + i, 1.0));
        }
        b[row] = budget;
        let solver = DefaultSolver::new(
            &csc(2 * k, 2 * k, p),
            &vec![0.0; 2 * k],
            &csc(rows, 2 * k, a),
            &b,
            &[SupportedConeT::NonnegativeConeT(rows)],
            clarabel_settings(TOLERANCE, MAX_ITERATIONS)?,
        )
        .map_err(|e| format!("clarabel setup (current budget): {e}"))?;
        Ok(BudgetQp {
            m,
            k,
            model,
            budget,
            solver,
            b,
            q: vec![0.0; 2 * k],
            q_of_tau,
        })
    }

    /// Solves for τ within `[lb, ub]` and the budget into `out` (k): the iterations, or why
    /// there is no usable answer.
    pub fn solve(
        &mut self,
        tau: &[f64],
        lb: &[f64],
        ub: &[f64],
        out: &mut [f64],
    ) -> Result<u32, SolveFailure> {
        let (m, k) = (self.m, self.k);
        for j in 0..k {
            self.b[j] = ub[j];
            self.b[k + j] = -lb[j];
            self.q[j] = (0..m).map(|r| self.q_of_tau[j * m + r] * tau[r]).sum();
        }
        let data_error = SolveFailure {
            stage: 3,
            status: SolverStatus::NumericalError,
        };
        if self.solver.update_b(&self.b).is_err() || self.solver.update_q(&self.q).is_err() {
            return Err(data_error);
        }
        self.solver.solve();
        let status = self.solver.solution.status;
        if !matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
            return Err(SolveFailure { stage: 3, status });
        }
        let x = &self.solver.solution.x;
        for j in 0..k {
            out[j] = x[j].max(lb[j]).min(ub[j]);
        }
        Ok(self.solver.info.iterations)
    }
}
