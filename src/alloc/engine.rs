//! The one interface of the allocation engines (`linear`, `wls`, `qp`): the allocator holds one
//! engine per configuration and calls [`Engine::solve`] once per tick.
//!
//! This file imports no engine, so every engine can implement the trait without an import
//! circle.

use super::status::SolveFailure;
use super::thrusters::CurrentModel;

/// A solver for `τ ≈ T f` within `[lb, ub]`, built once per configuration.
pub trait Engine {
    /// Solves for `tau` (m, in the configured DOFs) within `[lb, ub]` (k, the enabled
    /// thrusters), writing `f` (k). Returns the iterations used (active-set or interior-point
    /// iterations, redistribution rounds; 0 for a plain closed form), or why there is no
    /// usable answer. It must not allocate.
    fn solve(
        &mut self,
        tau: &[f64],
        lb: &[f64],
        ub: &[f64],
        f: &mut [f64],
    ) -> Result<u32, SolveFailure>;

    /// Whether the allocator checks the output (finite, within the bounds up to
    /// [`super::status::BOUND_SLACK`]) and replaces a bad one: true for the iterative solvers,
    /// false for a closed form that is within its bounds by construction.
    fn checked_output(&self) -> bool {
        true
    }

    /// Forgets any warm start (after the node commanded zero thrust).
    fn reset(&mut self) {}

    /// Takes the current budget as a constraint of its own, where the engine can (`qp`):
    /// `model` bounds each thruster's current, `budget` (A) their total. `None`: no budget.
    /// An engine that cannot leaves the budget to the allocator, which scales the thrust.
    /// Builds solvers: called when the configuration or the voltage changes, not per tick.
    fn set_current_budget(
        &mut self,
        _model: Option<CurrentModel>,
        _budget: f64,
    ) -> Result<(), String> {
        Ok(())
    }

    /// Whether the last answer was bounded by the engine's own current budget.
    fn current_limited(&self) -> bool {
        false
    }

    /// The engine that answers when [`Engine::solve`] fails (`qp`: its active-set probe,
    /// `wls`), if any.
    fn fallback(&mut self) -> Option<&mut dyn Engine> {
        None
    }
}
