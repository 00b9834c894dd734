//! What one allocation reports: its status, why a fallback answered, the refused inputs, the
//! output itself, and the tolerances those are judged with.

use thiserror::Error;

use crate::config::Method;
use crate::dof::Dof;
use clarabel::solver::SolverStatus;

/// A DOF counts as achieved when |unallocated| ≤ this × (1 + |τ|∞).
pub const ACHIEVED_TOLERANCE: f64 = 1e-6;

/// An iterative solver's answer may overshoot a bound by this × (1 + |bound|) (interior-point
/// tolerance) and is then clamped; a larger violation is treated as a defect and replaced.
pub const BOUND_SLACK: f64 = 1e-6;

/// A thruster counts as saturated when within this × (max − min) of a bound (a 0 N bound only
/// when it is a one-way thruster's limit and the wrench is not met).
pub const SATURATION_TOLERANCE: f64 = 1e-7;

/// Outcome of one allocation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Status {
    /// The desired wrench is achieved (within [`ACHIEVED_TOLERANCE`]).
    Ok,
    /// Limits prevent the desired wrench; `unallocated` says by how much.
    Saturated,
    /// The configured method could not answer; `method_used` produced the output.
    Fallback { reason: FallbackReason },
    /// `max_current` bounds the thrust: the total current is at the budget and the desired
    /// wrench is not achieved.
    CurrentLimited,
    /// Thrusts inside their thrusters' dead bands are not produced, and the wrench is missed
    /// by what they would have given (no thruster at a limit).
    DeadBand,
}

/// Why a fallback method produced the output.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FallbackReason {
    /// Clarabel ended both stages without a solution; `wls` answered.
    QpFailed(SolveFailure),
    /// The method returned a non-finite or out-of-limit thrust; the scaled pseudo-inverse
    /// answered (a defect guard: no test has produced it).
    BadOutput(Method),
    /// `walsh` lost its structure to a disabled thruster; `pseudoinverse` answers (see
    /// [`Allocator::degraded_reason`](crate::alloc::Allocator::degraded_reason)).
    WalshStructureLost,
}

impl std::fmt::Display for FallbackReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FallbackReason::QpFailed(failure) => write!(f, "{failure}; used wls"),
            FallbackReason::BadOutput(m) => write!(
                f,
                "{m} returned a non-finite or out-of-limit thrust; used the scaled pseudoinverse"
            ),
            FallbackReason::WalshStructureLost => write!(
                f,
                "walsh does not apply with these thrusters disabled; used pseudoinverse"
            ),
        }
    }
}

impl Status {
    pub fn as_str(&self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Saturated => "saturated",
            Status::Fallback { .. } => "fallback",
            Status::CurrentLimited => "current_limited",
            Status::DeadBand => "dead_band",
        }
    }
}

/// An input the allocator refuses.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum AllocError {
    #[error("rejected wrench: {dof} is {value}, not a finite number")]
    NonFinite { dof: Dof, value: f64 },
    #[error("rejected wrench: it has {got} components, the allocator controls {expected} DOFs")]
    Dimension { expected: usize, got: usize },
    #[error("rejected time step: dt ({dt} s) must be finite and >= 0")]
    BadDt { dt: f64 },
}

/// The result of one call. Thruster-indexed vectors have one entry per thruster in file order
/// (disabled thrusters get 0 N); DOF-indexed vectors follow the configured `dofs`.
#[derive(Clone, Debug, PartialEq)]
pub struct Allocation {
    /// N.
    pub thrust: Vec<f64>,
    /// Desired wrench in the configured DOFs.
    pub desired: Vec<f64>,
    /// T·f in the configured DOFs.
    pub achieved: Vec<f64>,
    /// desired − achieved in the configured DOFs.
    pub unallocated: Vec<f64>,
    /// The full 6-DOF body wrench of the commanded thrust, `[Fx, Fy, Fz, Mx, My, Mz]`.
    pub achieved6: [f64; 6],
    pub saturated: Vec<bool>,
    /// A per thruster, file order, when the configuration's `max_current` is set (the
    /// budget needs them); else 0 until [`crate::alloc::Allocator::currents`] fills them in.
    pub current: Vec<f64>,
    /// A: the sum of `current`.
    pub total_current: f64,
    pub status: Status,
    pub method_used: Method,
    /// Active-set or interior-point iterations, redistribution rounds; 0 for plain closed forms.
    pub iterations: u32,
}

/// Why an iterative solver gave no usable answer (Clarabel, for `qp`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SolveFailure {
    pub stage: u8,
    pub status: SolverStatus,
}

impl std::fmt::Display for SolveFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "clarabel stage {} ended with status {}",
            self.stage,
            status_text(self.status)
        )
    }
}

/// Clarabel's status in words, for messages.
pub fn status_text(status: SolverStatus) -> &'static str {
    match status {
        SolverStatus::Unsolved => "unsolved",
        SolverStatus::Solved => "solved",
        SolverStatus::AlmostSolved => "almost solved",
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            "primal infeasible"
        }
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => "dual infeasible",
        SolverStatus::MaxIterations => "iteration limit reached",
        SolverStatus::MaxTime => "time limit reached",
        SolverStatus::NumericalError => "numerical error",
        SolverStatus::InsufficientProgress => "insufficient progress",
        SolverStatus::CallbackTerminated => "stopped by callback",
    }
}
