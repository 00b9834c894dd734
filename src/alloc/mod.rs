//! Allocators: one [`Allocator`] built per configuration, called once per tick.
//!
//! Everything that depends only on the configuration — the matrix, inverses, solver set-ups and
//! work buffers — is made in [`Allocator::new`]. [`Allocator::allocate`] only fills buffers it
//! owns: no allocation on the hot path.
//!
//! Every output, for every method and every finite input, is finite and within each thruster's
//! limits (and rate limits, when `max_rate` and `dt` are given). A non-finite wrench is an
//! error and leaves the previous output untouched.

pub mod dense;
pub mod linear;
pub mod qp;
pub mod status;
pub mod wls;

use crate::config::{Config, ConfigError, Method, SaturationPolicy};
use crate::dof::Dof;
use crate::geometry;
use linear::LinearEngine;
use qp::QpEngine;
use wls::WlsEngine;

pub use status::{
    AllocError, Allocation, FallbackReason, Status, ACHIEVED_TOLERANCE, BOUND_SLACK,
    SATURATION_TOLERANCE,
};

enum Engine {
    Qp(Box<QpEngine>),
    Wls(WlsEngine),
    Linear(LinearEngine),
}

/// A built allocator for one configuration.
pub struct Allocator {
    config: Config,
    method: Method,
    /// Why the configured method is not the one running (walsh after a fault), if so.
    degraded: Option<String>,
    engine: Engine,
    /// Fallbacks for `qp`: the active-set method, then the scaled pseudo-inverse.
    fallback_wls: Option<WlsEngine>,
    fallback_scaled: LinearEngine,
    /// Full 6 × k matrix of the enabled thrusters by columns (`[c * 6 + r]`), for the
    /// achieved wrench as six independent accumulations.
    full_enabled: Vec<f64>,
    dof_rows: Vec<usize>,
    enabled: Vec<usize>,
    uncontrollable: Vec<Dof>,
    units: Vec<String>,
    curves: Vec<Option<crate::thruster::Curve>>,
    commands: Vec<f64>,
    /// Limits, rate limits and saturation tolerances of the enabled thrusters.
    min: Vec<f64>,
    max: Vec<f64>,
    rate: Vec<Option<f64>>,
    has_rate: bool,
    saturation_tol: Vec<f64>,
    // Per-call state.
    prev: Vec<f64>,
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
        let engine = match config.method {
            Method::Qp => Engine::Qp(Box::new(
                QpEngine::new(&t_rows, m, k, &weights, &priority).map_err(|e| {
                    ConfigError::Invalid {
                        key: "method".into(),
                        value: "\"qp\"".into(),
                        reason: e,
                    }
                })?,
            )),
            Method::Wls => Engine::Wls(WlsEngine::new(&t_rows, m, k, &weights, &priority)),
            Method::Pseudoinverse => Engine::Linear(LinearEngine::new(
                &pinv,
                &t,
                weights.clone(),
                config.saturation,
            )),
            Method::Svd => Engine::Linear(LinearEngine::new(
                &linear::svd_inverse(&t, config.svd_floor),
                &t,
                vec![1.0; k],
                config.saturation,
            )),
            Method::Walsh => match linear::walsh_inverse(&t, &config.dofs, &names) {
                Ok(p) => Engine::Linear(LinearEngine::new(&p, &t, vec![1.0; k], config.saturation)),
                Err(reason) => {
                    // Refuse a vehicle that lacks the structure; only a vehicle that has it with
                    // every thruster running and lost it to a fault degrades to pseudoinverse.
                    let mut whole = config.clone();
                    whole.thrusters.iter_mut().for_each(|t| t.enabled = true);
                    let all_names: Vec<&str> =
                        whole.thrusters.iter().map(|t| t.name.as_str()).collect();
                    let structured = enabled.len() < config.thrusters.len()
                        && linear::walsh_inverse(
                            &whole.allocation_matrix(),
                            &whole.dofs,
                            &all_names,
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
                    Engine::Linear(LinearEngine::new(
                        &pinv,
                        &t,
                        weights.clone(),
                        config.saturation,
                    ))
                }
            },
        };
        let fallback_wls = matches!(config.method, Method::Qp)
            .then(|| WlsEngine::new(&t_rows, m, k, &weights, &priority));
        let fallback_scaled =
            LinearEngine::new(&pinv, &t, weights.clone(), SaturationPolicy::Scale);

        let full_m = config.full_matrix();
        let n = config.thrusters.len();
        let full_enabled: Vec<f64> = (0..6 * k)
            .map(|x| full_m[(x % 6, enabled[x / 6])])
            .collect();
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
        let th = |f: fn(&crate::config::ThrusterConfig) -> f64| {
            enabled
                .iter()
                .map(|&i| f(&config.thrusters[i]))
                .collect::<Vec<f64>>()
        };
        let rate: Vec<Option<f64>> = enabled
            .iter()
            .map(|&i| config.thrusters[i].max_rate)
            .collect();
        let (min, max) = (th(|t| t.min_thrust), th(|t| t.max_thrust));
        let saturation_tol = th(|t| SATURATION_TOLERANCE * (t.max_thrust - t.min_thrust));
        Ok(Allocator {
            config: config.clone(),
            method: config.method,
            degraded,
            engine,
            fallback_wls,
            fallback_scaled,
            full_enabled,
            dof_rows: config.dofs.iter().map(|d| d.index()).collect(),
            enabled,
            uncontrollable,
            units,
            curves: (0..n).map(|i| config.curve_of(i).cloned()).collect(),
            commands: vec![0.0; n],
            min,
            max,
            has_rate: rate.iter().any(|r| r.is_some()),
            rate,
            saturation_tol,
            prev: vec![0.0; n],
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
            *c = match &self.curves[i] {
                Some(curve) => curve.command(f),
                None => f,
            };
        }
        &self.commands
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
        // Keep the rate-limit origin: the thrusters that still run continue from where they were.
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
                .map_or(0.0, |j| previous.prev[j]);
            self.prev[i] = if th.enabled {
                last.max(th.min_thrust).min(th.max_thrust)
            } else {
                0.0
            };
        }
    }

    /// Forgets the previous thrust (the rate-limit origin and warm start) and sets it to zero,
    /// as after the node commanded zero thrust.
    pub fn reset(&mut self) {
        self.prev.iter_mut().for_each(|x| *x = 0.0);
        if let Engine::Wls(w) = &mut self.engine {
            w.reset();
        }
        if let Some(w) = &mut self.fallback_wls {
            w.reset();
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
        for (i, &row) in self.dof_rows.iter().enumerate() {
            self.tau[i] = wrench[row];
        }
        self.run(dt)
    }

    /// Allocates τ given in the configured DOFs (in `dofs` order). `dt` (s since the previous
    /// call) enables the rate limits; `None` ignores them.
    pub fn allocate(&mut self, tau: &[f64], dt: Option<f64>) -> Result<&Allocation, AllocError> {
        if tau.len() != self.dof_rows.len() {
            return Err(AllocError::Dimension {
                expected: self.dof_rows.len(),
                got: tau.len(),
            });
        }
        for (i, &v) in tau.iter().enumerate() {
            if !v.is_finite() {
                return Err(AllocError::NonFinite {
                    dof: self.config.dofs[i],
                    value: v,
                });
            }
        }
        self.tau.copy_from_slice(tau);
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
                for (c, &i) in self.enabled.iter().enumerate() {
                    let (mut lo, mut hi) = (self.min[c], self.max[c]);
                    if let Some(rate) = self.rate[c] {
                        lo = lo.max(self.prev[i] - rate * dt);
                        hi = hi.min(self.prev[i] + rate * dt);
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
            (&self.min[..], &self.max[..])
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
        let (iterations, iterative) = match &mut self.engine {
            // Finite and within bounds by construction (the final clamp below also maps a NaN
            // from an overflowing τ to a bound-respecting value).
            Engine::Linear(e) => (e.solve(&self.tau, lb, ub, &mut self.f), false),
            Engine::Wls(e) => (e.solve(&self.tau, lb, ub, &mut self.f), true),
            Engine::Qp(e) => match e.solve(&self.tau, lb, ub, &mut self.f) {
                Ok(it) => (it, true),
                Err(failure) => {
                    method_used = Method::Wls;
                    fallback = Some(FallbackReason::QpFailed(failure));
                    let it = match &mut self.fallback_wls {
                        Some(w) => w.solve(&self.tau, lb, ub, &mut self.f),
                        None => 0,
                    };
                    (it, true)
                }
            },
        };
        // Last line of defence for the iterative solvers: a non-finite or clearly
        // out-of-bounds answer is replaced by the scaled pseudo-inverse.
        if iterative {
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
                self.fallback_scaled.solve(&self.tau, lb, ub, &mut self.f);
            }
        }

        // Publish: clamp, scatter to file order, saturation flags, T·f, unallocated.
        let out = &mut self.out;
        if self.enabled.len() != out.thrust.len() {
            out.thrust.iter_mut().for_each(|x| *x = 0.0);
            out.saturated.iter_mut().for_each(|x| *x = false);
        }
        let k = self.f.len();
        for ((f, &lo), &hi) in self.f.iter_mut().zip(lb).zip(ub) {
            let v = if f.is_nan() {
                0.0f64.max(lo).min(hi)
            } else {
                f.max(lo).min(hi)
            };
            *f = v;
        }
        if k == out.thrust.len() {
            out.thrust.copy_from_slice(&self.f);
        } else {
            for (&f, &i) in self.f.iter().zip(&self.enabled) {
                out.thrust[i] = f;
            }
        }
        let mut achieved = [0.0; 6];
        for (col, &f) in self.full_enabled.chunks_exact(6).zip(&self.f) {
            for (a, &t) in achieved.iter_mut().zip(col) {
                *a += t * f;
            }
        }
        out.achieved6 = achieved;
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for (i, &row) in self.dof_rows.iter().enumerate() {
            let (tau, achieved) = (self.tau[i], out.achieved6[row]);
            out.desired[i] = tau;
            out.achieved[i] = achieved;
            out.unallocated[i] = tau - achieved;
            worst = worst.max((tau - achieved).abs());
            scale = scale.max(tau.abs());
        }
        let met = worst <= ACHIEVED_TOLERANCE * (1.0 + scale);
        out.status = match fallback {
            Some(reason) => Status::Fallback { reason },
            None if met => Status::Ok,
            None => Status::Saturated,
        };
        // Saturation flags: at a bound. A bound of 0 N is the neutral command of a two-way
        // thruster, not a limit, unless it is the thruster's own limit (a one-way thruster) and
        // the wrench is not met.
        for c in 0..k {
            let (f, lo, hi, tol) = (self.f[c], lb[c], ub[c], self.saturation_tol[c]);
            let limit = |bound: f64, own: f64| bound.abs() > tol || (own == 0.0 && !met);
            out.saturated[self.enabled[c]] = (f - lo <= tol && limit(lo, self.min[c]))
                || (hi - f <= tol && limit(hi, self.max[c]));
        }
        out.method_used = method_used;
        out.iterations = iterations;
        self.prev.copy_from_slice(&self.out.thrust);
        Ok(&self.out)
    }

    /// Largest |unallocated| of the last output, in N or N·m.
    pub fn worst_residual(&self) -> f64 {
        self.out.unallocated.iter().fold(0.0, |a, v| a.max(v.abs()))
    }

    /// The objective `J(f) = fᵀHf + (Tf − τ)ᵀΓ(Tf − τ)` that `qp` and `wls` minimise, for the
    /// enabled thrusters' part of `thrust` (file order) and τ in the configured DOFs.
    pub fn objective(&self, tau: &[f64], thrust: &[f64]) -> f64 {
        let t = self.config.allocation_matrix();
        let (m, k) = t.shape();
        let weights: Vec<f64> = self
            .enabled
            .iter()
            .map(|&i| self.config.thrusters[i].weight)
            .collect();
        let priority: Vec<f64> = self
            .config
            .dofs
            .iter()
            .map(|d| self.config.dof_priority[d.index()])
            .collect();
        let t_rows: Vec<f64> = (0..m * k).map(|x| t[(x / k, x % k)]).collect();
        let f: Vec<f64> = self.enabled.iter().map(|&i| thrust[i]).collect();
        WlsEngine::new(&t_rows, m, k, &weights, &priority).objective(tau, &f)
    }
}
