//! The vehicle as the node runs it: a validated configuration, its allocator, and the
//! node's defensive check of every allocator output. The node's one way into the numerical
//! core (the parameter services validate through [`Vehicle::rebuild`]).

use std::time::{Duration, Instant};

use crate::alloc::{Allocator, FallbackReason, Status};
use crate::config::{Config, ConfigError, NodeSettings, Validation};
use crate::dof::Dof;
use crate::params::{self, ParamMap};

use super::args::RosArgs;
use super::error::NodeError;
use super::names::NodeIdentity;

/// Slack, in N, by which a thrust may exceed a limit before the node's own check calls
/// the allocator output unsafe (the allocator clamps exactly; this only absorbs rounding).
pub const LIMIT_SLACK_N: f64 = 1e-9;

/// The parameter map at start-up: the params files' sections for this node (rcl
/// matching; later files override earlier ones), then the `-p` overrides for it.
pub fn startup_params(args: &RosArgs, id: &NodeIdentity) -> Result<ParamMap, NodeError> {
    let mut map = if args.params_files.is_empty() {
        ParamMap::new()
    } else {
        params::load_param_files(&args.params_files, &id.name, &id.namespace)?
    };
    for p in args
        .params
        .iter()
        .filter(|p| id.matches_prefix(p.node.as_deref()))
    {
        map.insert(p.name.clone(), p.value.clone());
    }
    Ok(map)
}

/// How one allocation ended, as the node reports it.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    Ok,
    Saturated,
    /// `max_current` bounds the thrust.
    CurrentLimited,
    /// Thrusts inside dead bands are not produced; the wrench is missed by them.
    DeadBand,
    /// The configured method could not answer; another one produced the output.
    Fallback(FallbackReason),
    /// No usable output: the node commands zero thrust instead.
    Failed(String),
}

/// One allocation, ready to publish: every vector has one entry per thruster.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    pub thrust: Vec<f64>,
    pub command: Vec<f64>,
    pub saturated: Vec<bool>,
    /// Full 6-DOF T·f, [Fx, Fy, Fz, Mx, My, Mz].
    pub achieved: [f64; 6],
    pub outcome: Outcome,
    pub method_used: &'static str,
    pub iterations: u32,
    /// Wall time of the allocator call, µs.
    pub solve_time_us: f64,
    /// A per thruster (0 without a measured curve) and their total.
    pub current: Vec<f64>,
    pub total_current: f64,
}

/// A validated configuration with its built allocator and its standing output.
pub struct Vehicle {
    config: Config,
    allocator: Allocator,
    names: Vec<String>,
    units: Vec<String>,
    enabled: Vec<bool>,
    uncontrollable: Vec<String>,
    /// The wrench axes this vehicle does not allocate (not in `dofs`).
    unconfigured: Vec<Dof>,
    /// Command of each thruster at zero thrust (a table curve's neutral, e.g. 1500 µs).
    zero_command: Vec<f64>,
    /// Thrust limits of each thruster at the supply voltage, N (file order).
    limits: Vec<(f64, f64)>,
    /// Whether some thruster has current data (then the current is reported).
    has_current: bool,
    /// The standing output, overwritten in place by [`Vehicle::solve`] and
    /// [`Vehicle::command_zero`] (no allocation per wrench).
    solution: Solution,
    /// `wrench_timeout` and `wrench_max_age` as durations, converted once.
    wrench_timeout: Duration,
    wrench_max_age: Duration,
}

impl Vehicle {
    /// Builds the allocator of a configuration validated as a params file is
    /// ([`Config::from_params`]); the standing output is zero thrust.
    pub fn new(config: Config) -> Result<Vehicle, ConfigError> {
        let allocator = Allocator::new(&config)?;
        let names: Vec<String> = config.thrusters.iter().map(|t| t.name.clone()).collect();
        let enabled = config.thrusters.iter().map(|t| t.enabled).collect();
        let units = allocator.command_units().to_vec();
        let uncontrollable = allocator
            .uncontrollable_dofs()
            .iter()
            .map(|d| d.name().to_string())
            .collect();
        let unconfigured = Dof::ALL
            .into_iter()
            .filter(|d| !config.dofs.contains(d))
            .collect();
        let zero_command = zero_commands(&allocator);
        let limits = (0..config.thrusters.len())
            .map(|i| config.limits_at(i, allocator.voltage()))
            .collect();
        let has_current = allocator
            .curves_at()
            .iter()
            .any(|c| c.as_ref().is_some_and(|c| c.current(0.0).is_some()));
        let n = names.len();
        let solution = Solution {
            thrust: vec![0.0; n],
            command: zero_command.clone(),
            saturated: vec![false; n],
            achieved: [0.0; 6],
            outcome: Outcome::Ok,
            method_used: config.method.as_str(),
            iterations: 0,
            solve_time_us: 0.0,
            current: vec![0.0; n],
            total_current: 0.0,
        };
        let seconds = |s: f64| Duration::try_from_secs_f64(s).unwrap_or(Duration::MAX);
        let wrench_timeout = seconds(config.node.wrench_timeout);
        let wrench_max_age = seconds(config.node.wrench_max_age);
        Ok(Vehicle {
            config,
            allocator,
            names,
            units,
            enabled,
            uncontrollable,
            unconfigured,
            zero_command,
            limits,
            has_current,
            solution,
            wrench_timeout,
            wrench_max_age,
        })
    }

    /// The validated configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The lowest and highest voltage of the vehicle's measured curves, if it has any.
    pub fn measured_voltages(&self) -> Option<(f64, f64)> {
        self.config.measured_voltages()
    }

    /// V: the supply voltage the curves are evaluated at.
    pub fn voltage(&self) -> f64 {
        self.allocator.voltage()
    }

    /// Whether the voltage lies outside a measured curve's tables (the nearest is used).
    pub fn voltage_clamped(&self) -> bool {
        self.allocator.voltage_clamped()
    }

    /// Evaluates the thrusters' curves at `voltage` (V): the limits, the dead bands, the
    /// currents and the neutral commands follow from the next allocation on.
    pub fn set_voltage(&mut self, voltage: f64) {
        self.allocator.set_voltage(voltage);
        self.zero_command = zero_commands(&self.allocator);
        for (i, l) in self.limits.iter_mut().enumerate() {
            *l = self.config.limits_at(i, voltage);
        }
    }

    /// Thrust limits of each thruster at the supply voltage, N.
    pub fn limits(&self) -> &[(f64, f64)] {
        &self.limits
    }

    /// A: the total current of the standing output.
    pub fn total_current(&self) -> f64 {
        self.solution.total_current
    }

    /// A: `max_current` (0 = no budget).
    pub fn max_current(&self) -> f64 {
        self.config.max_current
    }

    /// Whether some thruster has current data.
    pub fn has_current(&self) -> bool {
        self.has_current
    }

    /// Validates `map` for a parameter change in the running node and builds the allocator.
    /// The one difference from a params file: disabling thrusters (a fault) may leave DOFs
    /// uncontrollable. That is accepted (they are reported in `uncontrollable_dofs`),
    /// provided the same map with every thruster enabled is valid.
    pub fn rebuild(map: &ParamMap) -> Result<Vehicle, ConfigError> {
        Vehicle::rebuild_with(map, None)
    }

    /// Validates `map` as a params file is, with the robot description's text (the
    /// `robot_description` message; see [`Config::from_params_with_description`]), and builds
    /// the allocator: the first description a `use_robot_description` node accepts.
    pub fn build_with(map: &ParamMap, description: Option<&str>) -> Result<Vehicle, ConfigError> {
        Vehicle::new(Config::from_params_with_description(
            map,
            Validation::Strict,
            description,
        )?)
    }

    /// [`Vehicle::rebuild`] with the robot description's text: the running node passes the
    /// one its geometry came from ([`Vehicle::description`]), so a parameter change neither
    /// rereads `urdf_file` nor forgets a `robot_description` message, or a new message.
    pub fn rebuild_with(map: &ParamMap, description: Option<&str>) -> Result<Vehicle, ConfigError> {
        Vehicle::new(Config::from_params_with_description(
            map,
            Validation::AllowLostDofs,
            description,
        )?)
    }

    /// The robot description the geometry came from, if it came from one.
    pub fn description(&self) -> Option<&str> {
        self.config.urdf.as_ref().map(|u| &*u.text)
    }

    /// Every parameter of this configuration, defaults filled in (what the node declares).
    pub fn params(&self) -> ParamMap {
        self.config.to_params()
    }

    pub fn settings(&self) -> &NodeSettings {
        &self.config.node
    }

    /// `wrench_timeout`: the watchdog.
    pub fn wrench_timeout(&self) -> Duration {
        self.wrench_timeout
    }

    /// `wrench_max_age`: the age past which a waiting wrench is skipped.
    pub fn wrench_max_age(&self) -> Duration {
        self.wrench_max_age
    }

    pub fn method(&self) -> &'static str {
        self.config.method.as_str()
    }

    /// Thruster names, file order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    pub fn command_units(&self) -> &[String] {
        &self.units
    }

    pub fn enabled(&self) -> &[bool] {
        &self.enabled
    }

    pub fn uncontrollable_dofs(&self) -> &[String] {
        &self.uncontrollable
    }

    /// The wrench axes this vehicle does not allocate (computed when the vehicle is built).
    pub fn unconfigured_dofs(&self) -> &[Dof] {
        &self.unconfigured
    }

    /// The standing output: the last of [`Vehicle::solve`] or [`Vehicle::command_zero`].
    pub fn solution(&self) -> &Solution {
        &self.solution
    }

    /// Makes zero thrust the standing output (each command at its zero-thrust value).
    pub fn command_zero(&mut self, outcome: Outcome) -> &Solution {
        Self::zero_into(
            &mut self.solution,
            &self.zero_command,
            self.config.method.as_str(),
        );
        self.solution.outcome = outcome;
        &self.solution
    }

    fn zero_into(s: &mut Solution, zero_command: &[f64], method: &'static str) {
        s.thrust.fill(0.0);
        s.current.fill(0.0);
        s.total_current = 0.0;
        s.command.copy_from_slice(zero_command);
        s.saturated.fill(false);
        s.achieved = [0.0; 6];
        s.method_used = method;
        s.iterations = 0;
        s.solve_time_us = 0.0;
    }

    /// Takes over the previous vehicle's thrust as the rate-limit origin (after a parameter
    /// change rebuilt the allocator).
    pub fn continue_from(&mut self, previous: &Vehicle) {
        self.allocator.continue_from(&previous.allocator);
    }

    /// Forgets the previous thrust (rate-limit origin), after zero thrust was commanded.
    pub fn reset(&mut self) {
        self.allocator.reset();
    }

    /// Allocates `wrench` ([Fx, Fy, Fz, Mx, My, Mz], N and N·m) into the standing output.
    /// `dt` (s since the last allocation) enables rate limits. Never produces an unsafe
    /// output: an allocator error or an output that fails [`Vehicle::check`] becomes zero
    /// thrust with [`Outcome::Failed`]. Allocates no memory unless it fails.
    pub fn solve(&mut self, wrench: &[f64; 6], dt: Option<f64>) -> &Solution {
        let started = Instant::now();
        let result = self.allocator.allocate_wrench(wrench, dt);
        let solve_time_us = started.elapsed().as_secs_f64() * 1e6;
        let n = self.names.len();
        let s = &mut self.solution;
        // An output of the wrong length cannot be copied: it fails the safety check as a
        // whole (a defect guard; the allocator sizes its output by the configuration).
        let mut wrong_length = None;
        let failed = match result {
            Err(e) => Some(e.to_string()),
            Ok(a) if a.thrust.len() != n || a.saturated.len() != n => {
                wrong_length = Some(a.thrust.len());
                None
            }
            Ok(a) => {
                s.thrust.copy_from_slice(&a.thrust);
                s.saturated.copy_from_slice(&a.saturated);
                s.achieved = a.achieved6;
                s.outcome = match &a.status {
                    Status::Ok => Outcome::Ok,
                    Status::Saturated => Outcome::Saturated,
                    Status::CurrentLimited => Outcome::CurrentLimited,
                    Status::DeadBand => Outcome::DeadBand,
                    Status::Fallback { reason } => Outcome::Fallback(*reason),
                };
                s.method_used = a.method_used.as_str();
                s.iterations = a.iterations;
                None
            }
        };
        if failed.is_none() && wrong_length.is_none() {
            let commands = self.allocator.commands();
            if commands.len() == n {
                self.solution.command.copy_from_slice(commands);
            } else {
                wrong_length = Some(n);
            }
            if self.has_current && wrong_length.is_none() {
                let a = self.allocator.currents();
                self.solution.current.copy_from_slice(&a.current);
                self.solution.total_current = a.total_current;
            }
        }
        let unsafe_output = match wrong_length {
            Some(len) => Err(format!("{len} thrusts for {n} thrusters")),
            None if failed.is_none() => self.check(&self.solution),
            None => Ok(()),
        };
        if let Some(reason) = failed {
            self.command_zero(Outcome::Failed(reason));
        } else if let Err(reason) = unsafe_output {
            self.allocator.reset();
            self.command_zero(Outcome::Failed(format!(
                "allocator output failed the node's safety check ({reason}); zero thrust commanded"
            )));
        } else {
            self.clamp();
        }
        self.solution.solve_time_us = solve_time_us;
        &self.solution
    }

    /// Clamps each thrust of the standing output exactly into its limits (the check allows
    /// [`LIMIT_SLACK_N`] of rounding; the published value never exceeds a limit).
    fn clamp(&mut self) {
        for (f, &(lo, hi)) in self.solution.thrust.iter_mut().zip(&self.limits) {
            *f = f.clamp(lo, hi);
        }
    }

    /// The node's own check of an output: right length, finite, within limits, zero
    /// for disabled thrusters. The core guarantees all of this; the node does not rely on it.
    pub fn check(&self, s: &Solution) -> Result<(), String> {
        let n = self.names.len();
        if s.thrust.len() != n || s.command.len() != n || s.saturated.len() != n {
            return Err(format!("{} thrusts for {n} thrusters", s.thrust.len()));
        }
        if let Some(i) = s.achieved.iter().position(|v| !v.is_finite()) {
            return Err(format!("achieved wrench component {i} is not finite"));
        }
        for (i, t) in self.config.thrusters.iter().enumerate() {
            let (f, c) = (s.thrust[i], s.command[i]);
            if !f.is_finite() || !c.is_finite() {
                return Err(format!(
                    "{}: thrust {f} N, command {c} is not finite",
                    t.name
                ));
            }
            let (lo, hi) = self.limits[i];
            if f < lo - LIMIT_SLACK_N || f > hi + LIMIT_SLACK_N {
                return Err(format!(
                    "{}: thrust {f} N outside [{lo}, {hi}] N (the limits at {} V)",
                    t.name,
                    self.voltage()
                ));
            }
            if !t.enabled && f != 0.0 {
                return Err(format!("{}: disabled but commanded {f} N", t.name));
            }
        }
        let budget = self.config.max_current;
        if budget > 0.0 && !(s.total_current <= budget * (1.0 + 1e-9)) {
            return Err(format!(
                "total current {} A exceeds max_current {budget} A",
                s.total_current
            ));
        }
        Ok(())
    }
}

/// Each thruster's command at zero thrust, at the allocator's voltage.
fn zero_commands(allocator: &Allocator) -> Vec<f64> {
    allocator
        .curves_at()
        .iter()
        .map(|c| c.as_ref().map_or(0.0, |c| c.command(0.0)))
        .collect()
}
