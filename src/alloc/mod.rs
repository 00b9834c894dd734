//! Allocators: one [`Allocator`] built per configuration, called once per tick.
//!
//! Everything that depends only on the configuration — the matrix, inverses, solver set-ups and
//! work buffers — is made in [`Allocator::new`]. [`Allocator::allocate`] only fills buffers it
//! owns: no allocation on the hot path.
//!
//! Every output, for every method and every finite input, is finite and within each thruster's
//! limits (and rate limits, when `max_rate` and `dt` are given). A non-finite wrench is an
//! error and leaves the previous output untouched.
//!
//! This file builds the allocator and runs the fallback chain; the engines implement one
//! [`Engine`] trait (`linear`: pseudoinverse, svd and walsh; `wls`; `qp`), `output` is the
//! output pass shared by all of them and [`status`] the types of what one call reports.

pub mod attainable;
mod budget_set;
pub mod deadband;
pub mod dense;
pub mod engine;
mod free_set;
pub mod linear;
mod output;
pub mod qp;
mod qp_budget;
pub mod screen;
pub mod sparse;
pub mod status;
pub mod thrusters;
pub mod walsh;
pub mod wls;

use crate::config::{Config, ConfigError, DeadbandPolicy, Method, SaturationPolicy};
use crate::dof::Dof;
use crate::geometry;
use linear::LinearEngine;
use output::{Answer, OutputPass};
use qp::QpEngine;
use thrusters::Models;
use wls::{WlsEngine, WlsProblem};

pub use engine::Engine;
pub use status::{
    AllocError, Allocation, FallbackReason, SolveFailure, Status, ACHIEVED_TOLERANCE, BOUND_SLACK,
    SATURATION_TOLERANCE,
};
pub use walsh::WalshError;

/// A built allocator for one configuration.
pub struct Allocator {
    config: Config,
    method: Method,
    /// Why the configured method is not the one running (walsh after a fault), if so.
    degraded: Option<String>,
    /// The configured method's engine (`pseudoinverse` when walsh is degraded). Its own
    /// fallback (`qp`: its `wls` probe) answers when it fails.
    engine: Box<dyn Engine + Send + Sync>,
    /// Whether the engine's output is checked (see [`Engine::checked_output`]).
    checked: bool,
    /// The last fallback: the scaled pseudo-inverse, for a bad output.
    fallback_scaled: LinearEngine,
    /// T, H and Γ, for [`Allocator::objective`].
    problem: WlsProblem,
    /// The output pass: also the DOF rows, the enabled thrusters and their limits.
    pass: OutputPass,
    uncontrollable: Vec<Dof>,
    units: Vec<String>,
    /// The curves at the supply voltage: dead bands, currents, the budget.
    models: Models,
    /// `deadband: nullspace`.
    nullspace: Option<deadband::NullspaceDeadband>,
    commands: Vec<f64>,
    /// Rate limits of the enabled thrusters.
    rate: Vec<Option<f64>>,
    has_rate: bool,
    // Per-call state.
    /// The rate-limit origin when `prev_is_last` is false (after `reset` or `continue_from`);
    /// otherwise the origin is the last output's thrust, which is not copied here per call.
    prev: Vec<f64>,
    prev_is_last: bool,
    tau: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
    f: Vec<f64>,
    out: Allocation,
}

impl Allocator {
    /// Builds the allocator: matrix, inverses, solver set-ups and buffers.
    ///
    /// Fails when the configured method cannot work on this vehicle: `walsh` on a matrix without
    /// the Walsh structure. A vehicle whose structure was lost to a disabled thruster is not an
    /// error: it runs `pseudoinverse` and reports the fallback on every call.
    pub fn new(config: &Config) -> Result<Allocator, ConfigError> {
        let t = config.allocation_matrix();
        let (m, k) = t.shape();
        let enabled = config.enabled_indices();
        let weights: Vec<f64> = enabled
            .iter()
            .map(|&i| config.thrusters[i].weight)
            .collect();
        let priority: Vec<f64> = config
            .dofs
            .iter()
            .map(|d| config.dof_priority[d.index()])
            .collect();
        let t_rows: Vec<f64> = (0..m * k).map(|x| t[(x / k, x % k)]).collect();
        let names: Vec<&str> = enabled
            .iter()
            .map(|&i| config.thrusters[i].name.as_str())
            .collect();
        let pinv = linear::weighted_pseudoinverse(&t, &weights);

        let mut degraded = None;
        let engine: Box<dyn Engine + Send + Sync> = match config.method {
            Method::Qp => Box::new(QpEngine::new(&t_rows, m, k, &weights, &priority).map_err(
                |e| ConfigError::Invalid {
                    key: "method".into(),
                    value: "\"qp\"".into(),
                    reason: e,
                },
            )?),
            Method::Wls => Box::new(WlsEngine::new(&t_rows, m, k, &weights, &priority)),
            Method::Pseudoinverse => Box::new(LinearEngine::new(
                &pinv,
                &t,
                weights.clone(),
                config.saturation,
            )),
            Method::Svd => Box::new(LinearEngine::new(
                &linear::svd_inverse(&t, config.svd_floor),
                &t,
                vec![1.0; k],
                config.saturation,
            )),
            Method::Walsh => match walsh::walsh_inverse(&t, &config.dofs, &names, &weights) {
                // Weights are equal within each group; redistribution keeps them.
                Ok(p) => Box::new(LinearEngine::new(
                    &p,
                    &t,
                    weights.clone(),
                    config.saturation,
                )),
                Err(reason) => {
                    // Refuse a vehicle that lacks the structure; only a vehicle that has it with
                    // every thruster running and lost it to a fault degrades to pseudoinverse.
                    let mut whole = config.clone();
                    whole.thrusters.iter_mut().for_each(|t| t.enabled = true);
                    let all_names: Vec<&str> =
                        whole.thrusters.iter().map(|t| t.name.as_str()).collect();
                    let all_weights: Vec<f64> = whole.thrusters.iter().map(|t| t.weight).collect();
                    let structured = enabled.len() < config.thrusters.len()
                        && walsh::walsh_inverse(
                            &whole.allocation_matrix(),
                            &whole.dofs,
                            &all_names,
                            &all_weights,
                        )
                        .is_ok();
                    if !structured {
                        return Err(ConfigError::Invalid {
                            key: "method".into(),
                            value: "\"walsh\"".into(),
                            reason: format!("cannot be used on this vehicle: {reason}"),
                        });
                    }
                    degraded = Some(format!("walsh does not apply with thrusters disabled: {reason}; using pseudoinverse"));
                    Box::new(LinearEngine::new(
                        &pinv,
                        &t,
                        weights.clone(),
                        config.saturation,
                    ))
                }
            },
        };
        let fallback_scaled =
            LinearEngine::new(&pinv, &t, weights.clone(), SaturationPolicy::Scale);

        let n = config.thrusters.len();
        let units = (0..n)
            .map(|i| {
                config
                    .curve_of(i)
                    .map_or("N".to_string(), |c| c.unit().to_string())
            })
            .collect();
        let uncontrollable = geometry::analyse(&t, &config.dofs).uncontrollable;
        let method_used = if degraded.is_some() {
            Method::Pseudoinverse
        } else {
            config.method
        };
        let rate: Vec<Option<f64>> = enabled
            .iter()
            .map(|&i| config.thrusters[i].max_rate)
            .collect();
        let models = Models::new(config, config.supply_voltage);
        let mut engine = engine;
        set_budget(&mut *engine, &models)?;
        Ok(Allocator {
            config: config.clone(),
            method: config.method,
            degraded,
            checked: engine.checked_output(),
            engine,
            fallback_scaled,
            problem: WlsProblem::new(&t_rows, m, k, &weights, &priority),
            pass: OutputPass::new(config, config.supply_voltage),
            uncontrollable,
            units,
            models,
            nullspace: (config.deadband == DeadbandPolicy::Nullspace)
                .then(|| deadband::NullspaceDeadband::new(&t_rows, m, k, &weights)),
            commands: vec![0.0; n],
            has_rate: rate.iter().any(|r| r.is_some()),
            rate,
            prev: vec![0.0; n],
            prev_is_last: false,
            tau: vec![0.0; m],
            lb: vec![0.0; k],
            ub: vec![0.0; k],
            f: vec![0.0; k],
            out: Allocation {
                thrust: vec![0.0; n],
                desired: vec![0.0; m],
                achieved: vec![0.0; m],
                unallocated: vec![0.0; m],
                achieved6: [0.0; 6],
                saturated: vec![false; n],
                current: vec![0.0; n],
                total_current: 0.0,
                status: Status::Ok,
                method_used,
                iterations: 0,
            },
        })
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The configured method.
    pub fn method(&self) -> Method {
        self.method
    }

    /// DOFs the enabled thrusters cannot produce (after a fault).
    pub fn uncontrollable_dofs(&self) -> &[Dof] {
        &self.uncontrollable
    }

    /// Why the configured method is not the one running (walsh after a fault), if so.
    pub fn degraded_reason(&self) -> Option<&str> {
        self.degraded.as_deref()
    }

    /// The mapped command of each thruster for the last output (unit in
    /// [`Allocator::command_units`]); the thrust in N where no curve is configured. Kept out of
    /// [`Allocator::allocate`] so that callers who drive thrust directly do not pay for it.
    pub fn commands(&mut self) -> &[f64] {
        for (i, c) in self.commands.iter_mut().enumerate() {
            let f = self.out.thrust[i];
            *c = match &self.models.at[i] {
                Some(curve) => curve.command(f),
                None => f,
            };
        }
        &self.commands
    }

    /// The current of each thruster for the last output (A, file order; 0 without current
    /// data) and their total, filled into [`Allocation::current`] and
    /// [`Allocation::total_current`]. Computed by every call when `max_current` is set.
    pub fn currents(&mut self) -> &Allocation {
        self.out.total_current = self
            .models
            .currents(&self.out.thrust, &mut self.out.current);
        &self.out
    }

    /// V: the supply voltage the curves are evaluated at, as set.
    pub fn voltage(&self) -> f64 {
        self.models.voltage
    }

    /// Whether the voltage lies outside some measured curve's tables (the nearest is used).
    pub fn voltage_clamped(&self) -> bool {
        self.models.clamped()
    }

    /// Each thruster's curve at the supply voltage (file order), where it has one.
    pub fn curves_at(&self) -> &[Option<std::sync::Arc<crate::thruster::CurveAt>>] {
        &self.models.at
    }

    /// The limits in force of each enabled thruster (engine order) at the supply voltage, N.
    pub fn limits(&self) -> (&[f64], &[f64]) {
        (&self.pass.min, &self.pass.max)
    }

    /// Evaluates the curves at supply voltage `voltage` (V, finite and > 0): the thrust
    /// limits, dead bands and currents follow from the next call on. Allocates (the curves at
    /// the new voltage); not for every tick.
    pub fn set_voltage(&mut self, voltage: f64) {
        // The rate-limit origin into the new limits (a voltage drop narrows them).
        for (i, th) in self.config.thrusters.iter().enumerate() {
            let origin = if self.prev_is_last {
                self.out.thrust[i]
            } else {
                self.prev[i]
            };
            let (lo, hi) = self.config.limits_at(i, voltage);
            self.prev[i] = if th.enabled {
                origin.max(lo).min(hi)
            } else {
                0.0
            };
        }
        self.prev_is_last = false;
        self.models = Models::new(&self.config, voltage);
        self.pass = OutputPass::new(&self.config, voltage);
        if set_budget(&mut *self.engine, &self.models).is_err() {
            // The budgeted solver could not be built at this voltage: the engine answers
            // without it, and the allocator's scaling keeps the budget.
            let _ = self.engine.set_current_budget(None, 0.0);
        }
    }

    /// Unit of each thruster's command: "N" without a curve.
    pub fn command_units(&self) -> &[String] {
        &self.units
    }

    /// The last output (zero thrust before the first call).
    pub fn last(&self) -> &Allocation {
        &self.out
    }

    /// Rebuilds with one thruster enabled or disabled (a fault), keeping the method. DOFs that
    /// become uncontrollable are reported by [`Allocator::uncontrollable_dofs`], not refused.
    pub fn set_enabled(&mut self, thruster: &str, enabled: bool) -> Result<(), ConfigError> {
        let mut config = self.config.clone();
        let Some(t) = config.thrusters.iter_mut().find(|t| t.name == thruster) else {
            return Err(ConfigError::Invalid {
                key: format!("thrusters.{thruster}.enabled"),
                value: enabled.to_string(),
                reason: "names no thruster".into(),
            });
        };
        t.enabled = enabled;
        let mut rebuilt = Allocator::new(&config)?;
        // Keep the voltage and the rate-limit origin: the thrusters that still run continue
        // from where they were.
        if rebuilt.voltage() != self.voltage() {
            rebuilt.set_voltage(self.voltage());
        }
        rebuilt.continue_from(self);
        *self = rebuilt;
        Ok(())
    }

    /// Starts from where `previous` (an allocator of an earlier configuration of the same
    /// vehicle) left the thrusters: the rate-limit origin becomes its last thrust, matched by
    /// thruster name and clamped to this configuration's limits; disabled thrusters start at 0.
    pub fn continue_from(&mut self, previous: &Allocator) {
        for (i, th) in self.config.thrusters.iter().enumerate() {
            let last = previous
                .config
                .thrusters
                .iter()
                .position(|p| p.name == th.name)
                .map_or(0.0, |j| previous.origin()[j]);
            self.prev[i] = if th.enabled {
                {
                    let (lo, hi) = self.config.limits_at(i, self.models.voltage);
                    last.max(lo).min(hi)
                }
            } else {
                0.0
            };
        }
        self.prev_is_last = false;
    }

    /// The thrust the rate limits start from (file order).
    fn origin(&self) -> &[f64] {
        if self.prev_is_last {
            &self.out.thrust
        } else {
            &self.prev
        }
    }

    /// Forgets the previous thrust (the rate-limit origin and warm start) and sets it to zero,
    /// as after the node commanded zero thrust.
    pub fn reset(&mut self) {
        self.prev.iter_mut().for_each(|x| *x = 0.0);
        self.prev_is_last = false;
        self.engine.reset();
        if let Some(ns) = self.nullspace.as_mut() {
            ns.reset();
        }
    }

    /// Allocates a full body wrench `[Fx, Fy, Fz, Mx, My, Mz]`; components of DOFs that are not
    /// configured are not allocated (they show in `desired6 − achieved6`).
    pub fn allocate_wrench(
        &mut self,
        wrench: &[f64; 6],
        dt: Option<f64>,
    ) -> Result<&Allocation, AllocError> {
        for d in Dof::ALL {
            if !wrench[d.index()].is_finite() {
                return Err(AllocError::NonFinite {
                    dof: d,
                    value: wrench[d.index()],
                });
            }
        }
        for (i, &row) in self.pass.dof_rows.iter().enumerate() {
            self.tau[i] = wrench[row];
        }
        self.run(dt)
    }

    /// Allocates τ given in the configured DOFs (in `dofs` order). `dt` (s since the previous
    /// call) enables the rate limits; `None` ignores them.
    pub fn allocate(&mut self, tau: &[f64], dt: Option<f64>) -> Result<&Allocation, AllocError> {
        if tau.len() != self.tau.len() {
            return Err(AllocError::Dimension {
                expected: self.tau.len(),
                got: tau.len(),
            });
        }
        let finite = match tau.len() {
            3 => copy_if_finite::<3>(tau, &mut self.tau),
            6 => copy_if_finite::<6>(tau, &mut self.tau),
            _ => copy_if_finite::<0>(tau, &mut self.tau),
        };
        if !finite {
            let (i, &v) = tau
                .iter()
                .enumerate()
                .find(|(_, v)| !v.is_finite())
                .expect("a non-finite component");
            return Err(AllocError::NonFinite {
                dof: self.config.dofs[i],
                value: v,
            });
        }
        self.run(dt)
    }

    fn run(&mut self, dt: Option<f64>) -> Result<&Allocation, AllocError> {
        if let Some(dt) = dt {
            if !(dt.is_finite() && dt >= 0.0) {
                return Err(AllocError::BadDt { dt });
            }
        }
        // Bounds of the enabled thrusters: the limits, narrowed by the rate limits when dt is
        // known (only then are they copied).
        let rate_limited = match (self.has_rate, dt) {
            (true, Some(dt)) => {
                let prev = if self.prev_is_last {
                    &self.out.thrust
                } else {
                    &self.prev
                };
                let bands = self.models.bands();
                for (c, &i) in self.pass.enabled.iter().enumerate() {
                    let (min, max) = (self.pass.min[c], self.pass.max[c]);
                    let (mut lo, mut hi) = (min, max);
                    if let Some(rate) = self.rate[c] {
                        lo = lo.max(prev[i] - rate * dt);
                        hi = hi.min(prev[i] + rate * dt);
                        // A thruster at rest (or inside its dead band) may start at once at
                        // the smallest thrust it gives: a window inside the band would hold it
                        // at 0 N for good.
                        let (below, above) = bands[c];
                        if prev[i] >= below && prev[i] <= above {
                            lo = lo.min(below.max(min));
                            hi = hi.max(above.min(max));
                        }
                        // After a voltage drop the origin may lie above the new limits.
                        lo = lo.min(hi);
                    }
                    self.lb[c] = lo;
                    self.ub[c] = hi;
                }
                true
            }
            _ => false,
        };
        let (lb, ub) = if rate_limited {
            (&self.lb[..], &self.ub[..])
        } else {
            (&self.pass.min[..], &self.pass.max[..])
        };

        let mut fallback = self
            .degraded
            .as_ref()
            .map(|_| FallbackReason::WalshStructureLost);
        let mut method_used = if self.degraded.is_some() {
            Method::Pseudoinverse
        } else {
            self.method
        };
        let engine = &mut *self.engine;
        let iterations = match engine.solve(&self.tau, lb, ub, &mut self.f) {
            Ok(it) => it,
            // Only `qp` fails; its fallback is `wls`, which does not.
            Err(failure) => {
                method_used = Method::Wls;
                fallback = Some(FallbackReason::QpFailed(failure));
                match engine.fallback() {
                    Some(w) => w.solve(&self.tau, lb, ub, &mut self.f).unwrap_or_else(|_| {
                        // Unreachable; the check below replaces this output.
                        self.f.iter_mut().for_each(|x| *x = f64::NAN);
                        0
                    }),
                    None => 0,
                }
            }
        };
        // Last line of defence for the iterative solvers: a non-finite or clearly
        // out-of-bounds answer is replaced by the scaled pseudo-inverse.
        if self.checked {
            let bad = self
                .f
                .iter()
                .zip(lb.iter().zip(ub))
                .any(|(&f, (&lo, &hi))| {
                    !f.is_finite()
                        || f < lo - BOUND_SLACK * (1.0 + lo.abs())
                        || f > hi + BOUND_SLACK * (1.0 + hi.abs())
                });
            if bad {
                fallback = Some(FallbackReason::BadOutput(method_used));
                method_used = Method::Pseudoinverse;
                // The scaled pseudo-inverse never fails.
                let _ = self.fallback_scaled.solve(&self.tau, lb, ub, &mut self.f);
            }
        }

        // What the thrusters really give: the dead band, then the current budget.
        let models = &mut self.models;
        let (mut zeroed, mut limited) = (false, false);
        if models.has_band || models.max_current > 0.0 {
            for ((f, &lo), &hi) in self.f.iter_mut().zip(lb).zip(ub) {
                let v = if f.is_nan() { 0.0 } else { *f };
                *f = v.max(lo).min(hi);
            }
            if let (true, Some(ns)) = (models.has_band, self.nullspace.as_mut()) {
                ns.apply(&mut self.f, models.bands(), lb, ub);
            }
            zeroed = models.has_band && models.apply_deadband(&mut self.f);
            limited = models.limit_current(&mut self.f);
        }
        let answer = Answer {
            fallback,
            method_used,
            iterations,
        };
        // The dead band and the budget move thrust towards 0 N, and win over a rate limit
        // (they are what the thruster gives and what the battery allows): the output pass's
        // bounds then reach 0 N.
        if rate_limited && (zeroed || limited || self.nullspace.is_some()) {
            for (lo, hi) in self.lb.iter_mut().zip(self.ub.iter_mut()) {
                *lo = lo.min(0.0);
                *hi = hi.max(0.0);
            }
        }
        let (lb, ub) = if rate_limited {
            (&self.lb[..], &self.ub[..])
        } else {
            (&self.pass.min[..], &self.pass.max[..])
        };
        self.pass
            .publish(&mut self.f, &self.tau, lb, ub, answer, &mut self.out);
        let limited = limited || (fallback.is_none() && self.engine.current_limited());
        if !matches!(self.out.status, Status::Fallback { .. } | Status::Ok) {
            if limited {
                self.out.status = Status::CurrentLimited;
            } else if zeroed && !self.out.saturated.iter().any(|&s| s) {
                self.out.status = Status::DeadBand;
            }
        }
        if self.models.max_current > 0.0 {
            self.out.total_current = self
                .models
                .currents(&self.out.thrust, &mut self.out.current);
        }
        // The next rate-limit origin is this output's thrust (read there, not copied).
        self.prev_is_last = true;
        Ok(&self.out)
    }

    /// The objective `J(f) = fᵀHf + (Tf − τ)ᵀΓ(Tf − τ)` that `qp` and `wls` minimise, for the
    /// enabled thrusters' part of `thrust` (file order) and τ in the configured DOFs.
    pub fn objective(&self, tau: &[f64], thrust: &[f64]) -> f64 {
        let f: Vec<f64> = self.pass.enabled.iter().map(|&i| thrust[i]).collect();
        self.problem.objective(tau, &f)
    }
}

/// Gives the engine the current budget of `models` (its current model and `max_current`), or
/// none when there is no budget.
fn set_budget(engine: &mut dyn Engine, models: &Models) -> Result<(), ConfigError> {
    let model = (models.max_current > 0.0)
        .then(|| models.current_model())
        .flatten();
    engine
        .set_current_budget(model, models.max_current)
        .map_err(|reason| ConfigError::Invalid {
            key: "max_current".into(),
            value: format!("{} A", models.max_current),
            reason,
        })
}

/// Copies `src` into `dst` (the same length) if every entry is finite; false, and `dst`
/// untouched, if not. With `N` > 0 the length is known at compile time (the common DOF counts):
/// one pass of comparisons without a branch each, and the copy as a few moves.
#[inline(always)]
fn copy_if_finite<const N: usize>(src: &[f64], dst: &mut [f64]) -> bool {
    let n = if N > 0 { N } else { src.len() };
    let (src, dst) = (&src[..n], &mut dst[..n]);
    if !src.iter().fold(true, |ok, v| ok & v.is_finite()) {
        return false;
    }
    dst.copy_from_slice(src);
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_allocator_can_move_to_and_be_shared_with_another_thread() {
        fn send_sync<T: Send + Sync>() {}
        send_sync::<Allocator>();
    }
}
