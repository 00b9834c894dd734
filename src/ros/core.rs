//! The one place where the node meets the numerical core: configuration loading and
//! validation, the allocator call, and the defensive check of its output.

use std::time::Instant;

use crate::alloc::{Allocator, Status};
use crate::config::{self, Config, NodeSettings, Validation};
use crate::dof::Dof;
use crate::params::{self, ParamMap};

use super::args::RosArgs;
use super::names::NodeIdentity;

/// Slack, in N, by which a thrust may exceed a limit before the node's own check calls
/// the allocator output unsafe (the allocator clamps exactly; this only absorbs rounding).
pub const LIMIT_SLACK_N: f64 = 1e-9;

/// The parameter map at start-up: the params files' sections for this node (rcl
/// matching; later files override earlier ones), then the `-p` overrides for it.
pub fn startup_params(args: &RosArgs, id: &NodeIdentity) -> Result<ParamMap, String> {
    let mut map = if args.params_files.is_empty() {
        ParamMap::new()
    } else {
        params::load_param_files(&args.params_files, &id.name, &id.namespace)
            .map_err(|e| e.to_string())?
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

/// Says where a start-up configuration error came from: a `-p name:=value` override, or the
/// params file when there is one.
pub fn attribute(e: &config::ConfigError, args: &RosArgs) -> String {
    if let Some(p) = e
        .key()
        .and_then(|k| args.params.iter().rev().find(|p| p.name == k))
    {
        return format!("-p {}:={}: {e}", p.name, p.value);
    }
    match args.params_files.as_slice() {
        [one] => format!("{}: {e}", one.display()),
        _ => e.to_string(),
    }
}

/// How one allocation ended, as the node reports it.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    Ok,
    Saturated,
    /// The configured method could not answer; another one produced the output.
    Fallback(String),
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
}

/// A validated configuration with its built allocator.
pub struct Engine {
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
}

impl Engine {
    /// Validates `map` as the core validates a params file and builds the allocator.
    pub fn build(map: &ParamMap) -> Result<Engine, String> {
        Engine::build_with(map, None)
    }

    /// [`Engine::build`] with the robot description's text (the `robot_description`
    /// message; see [`Config::from_params_with_description`]).
    pub fn build_with(map: &ParamMap, description: Option<&str>) -> Result<Engine, String> {
        let config = Config::from_params_with_description(map, Validation::Strict, description)
            .map_err(|e| e.to_string())?;
        Engine::from_config(config)
    }

    /// Like [`Engine::build`], for a parameter change in the running node. The one
    /// difference from a params file: disabling thrusters (a fault) may leave DOFs
    /// uncontrollable. That is accepted (they are reported in `uncontrollable_dofs`),
    /// provided the same map with every thruster enabled is valid.
    pub fn rebuild(map: &ParamMap) -> Result<Engine, String> {
        Engine::rebuild_with(map, None)
    }

    /// [`Engine::rebuild`] with the robot description's text: the running node passes the
    /// one its geometry came from ([`Engine::description`]), so a parameter change neither
    /// rereads `urdf_file` nor forgets a `robot_description` message, or a new message.
    pub fn rebuild_with(map: &ParamMap, description: Option<&str>) -> Result<Engine, String> {
        let config =
            Config::from_params_with_description(map, Validation::AllowLostDofs, description)
                .map_err(|e| e.to_string())?;
        Engine::from_config(config)
    }

    /// The robot description the geometry came from, if it came from one.
    pub fn description(&self) -> Option<&str> {
        self.config.urdf.as_ref().map(|u| &*u.text)
    }

    /// Whether the geometry comes from the `robot_description` topic.
    pub fn uses_robot_description(&self) -> bool {
        self.config
            .urdf
            .as_ref()
            .is_some_and(|u| u.source == config::DescriptionSource::Topic)
    }

    fn from_config(config: Config) -> Result<Engine, String> {
        let allocator = Allocator::new(&config).map_err(|e| e.to_string())?;
        let names = config.thrusters.iter().map(|t| t.name.clone()).collect();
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
        let zero_command = (0..config.thrusters.len())
            .map(|i| config.curve_of(i).map_or(0.0, |c| c.command(0.0)))
            .collect();
        Ok(Engine {
            config,
            allocator,
            names,
            units,
            enabled,
            uncontrollable,
            unconfigured,
            zero_command,
        })
    }

    /// Every parameter of this configuration, defaults filled in (what the node declares).
    pub fn params(&self) -> ParamMap {
        self.config.to_params()
    }

    pub fn settings(&self) -> &NodeSettings {
        &self.config.node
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

    /// Zero thrust on every thruster, each command at its zero-thrust value.
    pub fn zero(&self, outcome: Outcome) -> Solution {
        let n = self.names.len();
        Solution {
            thrust: vec![0.0; n],
            command: self.zero_command.clone(),
            saturated: vec![false; n],
            achieved: [0.0; 6],
            outcome,
            method_used: self.method(),
            iterations: 0,
            solve_time_us: 0.0,
        }
    }

    /// Takes over the previous engine's thrust as the rate-limit origin (after a parameter
    /// change rebuilt the allocator).
    pub fn continue_from(&mut self, previous: &Engine) {
        self.allocator.continue_from(&previous.allocator);
    }

    /// Forgets the previous thrust (rate-limit origin), after zero thrust was commanded.
    pub fn reset(&mut self) {
        self.allocator.reset();
    }

    /// Allocates `wrench` ([Fx, Fy, Fz, Mx, My, Mz], N and N·m). `dt` (s since the last
    /// allocation) enables rate limits. Never returns an unsafe output: an allocator
    /// error or an output that fails [`Engine::check`] becomes zero thrust with
    /// [`Outcome::Failed`].
    pub fn solve(&mut self, wrench: &[f64; 6], dt: Option<f64>) -> Solution {
        let started = Instant::now();
        let result = self
            .allocator
            .allocate_wrench(wrench, dt)
            .map(|a| Solution {
                thrust: a.thrust.clone(),
                command: Vec::new(),
                saturated: a.saturated.clone(),
                achieved: a.achieved6,
                outcome: match &a.status {
                    Status::Ok => Outcome::Ok,
                    Status::Saturated => Outcome::Saturated,
                    Status::Fallback { reason } => Outcome::Fallback(reason.to_string()),
                },
                method_used: a.method_used.as_str(),
                iterations: a.iterations,
                solve_time_us: 0.0,
            });
        let solve_time_us = started.elapsed().as_secs_f64() * 1e6;
        let solution = match result {
            Err(e) => self.zero(Outcome::Failed(e.to_string())),
            Ok(s) => Solution {
                command: self.allocator.commands().to_vec(),
                ..s
            },
        };
        let solution = match self.check(&solution) {
            Ok(()) => self.clamped(solution),
            Err(reason) => {
                self.allocator.reset();
                self.zero(Outcome::Failed(format!(
                    "allocator output failed the node's safety check ({reason}); zero thrust commanded"
                )))
            }
        };
        Solution {
            solve_time_us,
            ..solution
        }
    }

    /// `s` with each thrust clamped exactly into its limits (the check allows
    /// [`LIMIT_SLACK_N`] of rounding; the published value never exceeds a limit).
    fn clamped(&self, mut s: Solution) -> Solution {
        for (f, t) in s.thrust.iter_mut().zip(&self.config.thrusters) {
            *f = f.clamp(t.min_thrust, t.max_thrust);
        }
        s
    }

    /// Rows of the configured DOFs in the 6-DOF wrench.
    /// The wrench axes this vehicle does not allocate (computed when the engine is built).
    pub fn unconfigured_dofs(&self) -> &[Dof] {
        &self.unconfigured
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
            if f < t.min_thrust - LIMIT_SLACK_N || f > t.max_thrust + LIMIT_SLACK_N {
                return Err(format!(
                    "{}: thrust {f} N outside [{}, {}] N",
                    t.name, t.min_thrust, t.max_thrust
                ));
            }
            if !t.enabled && f != 0.0 {
                return Err(format!("{}: disabled but commanded {f} N", t.name));
            }
        }
        Ok(())
    }
}
