//! `qp`: the paper's constrained QP (eq. 4–5) solved with Clarabel, in a form that stays
//! feasible, as a two-stage (lexicographic) solve:
//!
//! 1. **Exact stage.** `min fᵀHf  s.t.  T f = τ,  lb ≤ f ≤ ub` — eq. 4–5 as written. When τ is
//!    attainable this is solved and *is* the answer: the slack is never used, so it cannot bend
//!    an attainable wrench.
//! 2. **Slack stage**, only when stage 1 is infeasible (τ outside the attainable set):
//!    `min fᵀHf + sᵀΓs  s.t.  T f + s = τ,  lb ≤ f ≤ ub`, with Γ = [`SLACK_PENALTY`] · max(H) ·
//!    diag(DOF priorities), the same objective as [`super::wls`]. It is solved scaled by 1/Γ₀
//!    (Γ₀ = SLACK_PENALTY · max H) so the solver sees numbers of order one.
//!
//! Which stage runs is decided by a cheap probe: the active-set method of [`super::wls`]
//! (≈1 µs) tells whether τ is attainable. Attainable: the exact stage (and the slack stage
//! only if Clarabel does not call it solved); not attainable: the slack stage alone, instead of
//! first paying for an infeasibility certificate. The probe only picks the stage; Clarabel
//! produces the answer.
//!
//! Both solvers are built once per configuration; each call only updates the right-hand side
//! `b` (τ and the bounds). Any status other than Solved / AlmostSolved from the stage that
//! decides is a failure, which the allocator answers with its documented fallback.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::status::SolveFailure;
pub use super::wls::SLACK_PENALTY;

/// Interior-point iterations per stage.
pub const MAX_ITERATIONS: u32 = 60;

/// Clarabel's optimality and feasibility tolerances, 10× tighter than its defaults so that the
/// exact stage meets T f = τ and the constrained optimum well inside 1e-6 (the golden and
/// property tests check both). Iterative refinement is off: on these tiny, well-equilibrated
/// KKT systems it costs ~25 % of the time and changes no tested digit.
pub const TOLERANCE: f64 = 1e-9;

pub struct QpEngine {
    m: usize,
    k: usize,
    exact: DefaultSolver<f64>,
    slack: DefaultSolver<f64>,
    /// b of the exact stage: [τ; ub; −lb].
    b_exact: Vec<f64>,
    /// b of the slack stage: [τ; ub; −lb] (same layout).
    b_slack: Vec<f64>,
    /// Attainability probe, and the matrix (m × k row-major) to check its residual.
    probe: super::wls::WlsEngine,
    t: Vec<f64>,
    probe_f: Vec<f64>,
}

fn settings() -> Result<DefaultSettings<f64>, String> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .max_iter(MAX_ITERATIONS)
        .tol_gap_abs(TOLERANCE)
        .tol_gap_rel(TOLERANCE)
        .tol_feas(TOLERANCE)
        .tol_ktratio(1e-8)
        .max_threads(1)
        .iterative_refinement_enable(false)
        .build()
        .map_err(|e| format!("clarabel settings: {e}"))
}

/// CSC builder from (row, col, value) triplets in column order.
fn csc(rows: usize, cols: usize, mut entries: Vec<(usize, usize, f64)>) -> CscMatrix<f64> {
    entries.sort_by_key(|&(r, c, _)| (c, r));
    let mut colptr = vec![0usize; cols + 1];
    let mut rowval = Vec::with_capacity(entries.len());
    let mut nzval = Vec::with_capacity(entries.len());
    for &(r, c, v) in &entries {
        colptr[c + 1] += 1;
        rowval.push(r);
        nzval.push(v);
    }
    for c in 0..cols {
        colptr[c + 1] += colptr[c];
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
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
        let hmax = weights.iter().cloned().fold(0.0, f64::max);
        let gamma0 = SLACK_PENALTY * hmax;
        // Constraint rows shared by both stages: [T f (+ s) = τ] then [f ≤ ub] then [−f ≤ −lb].
        let mut a_exact = Vec::new();
        for r in 0..m {
            for j in 0..k {
                if t[r * k + j] != 0.0 {
                    a_exact.push((r, j, t[r * k + j]));
                }
            }
        }
        for j in 0..k {
            a_exact.push((m + j, j, 1.0));
            a_exact.push((m + k + j, j, -1.0));
        }
        let rows = m + 2 * k;
        let cones = [
            SupportedConeT::ZeroConeT(m),
            SupportedConeT::NonnegativeConeT(2 * k),
        ];
        let b0 = vec![0.0; rows];

        // Stage 1: x = f, objective fᵀHf = ½ xᵀ(2H)x.
        let p_exact = csc(k, k, (0..k).map(|j| (j, j, 2.0 * weights[j])).collect());
        let exact = DefaultSolver::new(
            &p_exact,
            &vec![0.0; k],
            &csc(rows, k, a_exact.clone()),
            &b0,
            &cones,
            settings()?,
        )
        .map_err(|e| format!("clarabel setup (exact stage): {e}"))?;

        // Stage 2: x = [f; s], objective (fᵀHf + sᵀΓs)/Γ₀.
        let mut p_slack: Vec<(usize, usize, f64)> =
            (0..k).map(|j| (j, j, 2.0 * weights[j] / gamma0)).collect();
        p_slack.extend((0..m).map(|r| (k + r, k + r, 2.0 * priority[r])));
        let mut a_slack = a_exact;
        a_slack.extend((0..m).map(|r| (r, k + r, 1.0)));
        let slack = DefaultSolver::new(
            &csc(k + m, k + m, p_slack),
            &vec![0.0; k + m],
            &csc(rows, k + m, a_slack),
            &b0,
            &cones,
            settings()?,
        )
        .map_err(|e| format!("clarabel setup (slack stage): {e}"))?;

        Ok(QpEngine {
            m,
            k,
            exact,
            slack,
            b_exact: b0.clone(),
            b_slack: b0,
            probe: super::wls::WlsEngine::new(t, m, k, weights, priority),
            t: t.to_vec(),
            probe_f: vec![0.0; k],
        })
    }

    /// Solves for τ within `[lb, ub]` into `out` (k). Returns the total interior-point
    /// iterations, or why neither stage produced a solution.
    pub fn solve(
        &mut self,
        tau: &[f64],
        lb: &[f64],
        ub: &[f64],
        out: &mut [f64],
    ) -> Result<u32, SolveFailure> {
        let (m, k) = (self.m, self.k);
        for b in [&mut self.b_exact, &mut self.b_slack] {
            b[..m].copy_from_slice(&tau[..m]);
            for j in 0..k {
                b[m + j] = ub[j];
                b[m + k + j] = -lb[j];
            }
        }
        let usable =
            |s: SolverStatus| matches!(s, SolverStatus::Solved | SolverStatus::AlmostSolved);

        // Data updates cannot fail here: presolve is off and the structure never changes.
        if self.exact.update_b(&self.b_exact).is_err()
            || self.slack.update_b(&self.b_slack).is_err()
        {
            return Err(SolveFailure {
                stage: 0,
                status: SolverStatus::NumericalError,
            });
        }
        self.probe.solve(tau, lb, ub, &mut self.probe_f);
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for r in 0..m {
            let row = &self.t[r * k..(r + 1) * k];
            let tf: f64 = row.iter().zip(&self.probe_f).map(|(a, b)| a * b).sum();
            worst = worst.max((tau[r] - tf).abs());
            scale = scale.max(tau[r].abs());
        }
        let mut iterations = 0;
        if worst <= super::status::ACHIEVED_TOLERANCE * (1.0 + scale) {
            self.exact.solve();
            iterations += self.exact.info.iterations;
            if usable(self.exact.solution.status) {
                out[..k].copy_from_slice(&self.exact.solution.x[..k]);
                return Ok(iterations);
            }
        }
        self.slack.solve();
        iterations += self.slack.info.iterations;
        if usable(self.slack.solution.status) {
            out[..k].copy_from_slice(&self.slack.solution.x[..k]);
            return Ok(iterations);
        }
        Err(SolveFailure {
            stage: 2,
            status: self.slack.solution.status,
        })
    }
}
