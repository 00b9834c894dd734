//! Vehicle and allocator configuration.
//!
//! Two layers, after ripgrep's "low" and "high" arguments:
//!
//! * [`ParamMap`] is the literal input ([`crate::params`]): ROS 2 parameters with flat dotted
//!   names (`thrusters.hfl.max_thrust`), exactly what a params-file section, `-p name:=value`
//!   or a `ros2 param set` provides.
//! * [`Config`] is the validated vehicle: [`Config::from_params`] checks every key and value and
//!   is the only way to get one, so the node validates a live parameter change exactly as it
//!   validates the file. [`Config::to_params`] goes back, with every default filled in.
//!
//! Every key, its unit, default and meaning is listed once, in [`PARAMETERS`] and
//! [`THRUSTER_PARAMETERS`]/[`CURVE_PARAMETERS`]; docs/configuration.md (`thrust_allocator docs params`), `ros2 param describe` and
//! the reader's defaults all come from that list.
//!
//! The rooms: [`docs`] (the parameter list), [`error`], [`choices`] (the enums a string
//! parameter names), `reader` (typed values with their defaults), `read` (validation of the
//! top-level keys) and `thrusters` (one thruster's and one curve's block); this file holds the validated types.

pub mod choices;
mod description;
pub mod docs;
pub mod error;
mod measured_curve;
mod read;
mod reader;
mod thrusters;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

use nalgebra::DMatrix;

use crate::dof::Dof;
use crate::geometry::{self, Controllability, Mounting};
use crate::params::{load_param_files, ParamMap, ParamValue};
use crate::thruster::Curve;
use crate::urdf::{FoundBy, Selection};

pub use choices::{DeadbandPolicy, Method, SaturationPolicy};
pub use docs::{
    describe, ParamDefault, ParamDoc, CURVE_PARAMETERS, PARAMETERS, THRUSTER_DEFAULT_PARAMETERS,
    THRUSTER_PARAMETERS,
};
pub use error::ConfigError;

/// Largest number of thrusters a vehicle may have. The allocators keep fixed work buffers sized
/// from the configuration; the cap only bounds what a typo in a file can ask for.
pub const MAX_THRUSTERS: usize = 64;

/// Directions shorter than this (before normalisation) are rejected as zero-length.
pub const MIN_DIRECTION_NORM: f64 = 1e-9;

/// Plausibility bounds: values beyond them are typos (or unit mix-ups) that would overflow the
/// matrix arithmetic, so they are refused with the parameter named.
pub const MAX_POSITION: f64 = 1e3; // m, per component
pub const MAX_DIRECTION_COMPONENT: f64 = 1e6;
pub const MAX_EFFECTIVENESS: f64 = 1e3; // N or N·m per N, per component
                                        // MAX_DOF_PRIORITY, MAX_THRUST and WEIGHT_RANGE live in docs.rs: the descriptors publish them.
pub use docs::{MAX_DOF_PRIORITY, THRUST_LIMIT as MAX_THRUST, WEIGHT_RANGE};

/// One validated thruster.
#[derive(Clone, Debug, PartialEq)]
pub struct ThrusterConfig {
    pub name: String,
    pub mounting: Mounting,
    /// N, ≤ 0.
    pub min_thrust: f64,
    /// N, ≥ 0, > min_thrust.
    pub max_thrust: f64,
    /// Diagonal of H, > 0.
    pub weight: f64,
    pub enabled: bool,
    /// N/s; `None` = no rate limit.
    pub max_rate: Option<f64>,
    /// Name of the thrust curve, if any.
    pub curve: Option<String>,
}

/// Node-only settings that live in the same params file.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeSettings {
    pub body_frame: String,
    /// s.
    pub wrench_timeout: f64,
    /// s: a waiting wrench received longer ago than this is skipped, unless it is the newest.
    pub wrench_max_age: f64,
    /// s: `battery_state` is stale after this long without a good message.
    pub battery_timeout: f64,
    /// s: time constant of the low-pass filter on the battery voltage; 0 = none.
    pub voltage_filter: f64,
    pub publish_thruster_topics: bool,
    pub use_sim_time: bool,
    pub scheduling: Scheduling,
}

/// How the node's threads are scheduled: `realtime_priority` and `cpu_affinity`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Scheduling {
    /// SCHED_FIFO priority, 1 to 99; 0 = ordinary scheduling.
    pub realtime_priority: u8,
    /// The CPUs the threads may run on, each once; empty = any.
    pub cpu_affinity: Vec<usize>,
}

impl Scheduling {
    /// The two keys alone, validated as [`Config::from_params`] does: for a node that has no
    /// vehicle yet (`use_robot_description`).
    pub fn from_params(map: &ParamMap) -> Result<Scheduling, ConfigError> {
        read::read_scheduling(&mut reader::Reader::new(map))
    }
}

/// How strictly [`Config::from_params_with`] checks that the thrusters control every DOF.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Validation {
    /// The enabled thrusters must control every configured DOF (a params file, the CLI).
    Strict,
    /// Disabled thrusters may leave DOFs uncontrollable, provided every thruster enabled would
    /// control them all: a live fault in the running node, whose lost DOFs are reported.
    AllowLostDofs,
}

/// Where a URDF vehicle's robot description comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum DescriptionSource {
    /// `urdf_file`, as given (a relative path is resolved against the params file that set
    /// it when the file is loaded).
    File(String),
    /// `use_robot_description`: the `robot_description` topic.
    Topic,
}

/// The geometry of a vehicle read from a robot description.
#[derive(Clone, Debug, PartialEq)]
pub struct UrdfGeometry {
    pub source: DescriptionSource,
    /// `urdf.control_frame`: the link the columns of T are expressed and taken about.
    pub control_frame: String,
    /// `urdf.use_gz_plugin` and `urdf.thruster_prefix`.
    pub selection: Selection,
    /// `thruster_names` as given, if it was (then exactly those joints, in that order).
    pub names_given: Option<Vec<String>>,
    /// Per thruster, in [`Config::thrusters`] order: its joint and the rule that found it.
    pub joints: Vec<(String, FoundBy)>,
    /// The description the geometry was computed from; pass it back to
    /// [`Config::from_params_with_description`] to revalidate without reading the file again.
    pub text: Arc<str>,
}

/// A validated vehicle and allocator configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    pub method: Method,
    /// Controlled DOFs, in wrench order (sorted, unique).
    pub dofs: Vec<Dof>,
    pub saturation: SaturationPolicy,
    /// V: the voltage measured curves are evaluated at, unless the node's battery says else.
    pub supply_voltage: f64,
    /// A: budget for the total thruster current; 0 = none.
    pub max_current: f64,
    /// What a thrust inside a dead band becomes.
    pub deadband: DeadbandPolicy,
    /// Indexed by [`Dof::index`].
    pub dof_priority: [f64; 6],
    pub svd_floor: f64,
    pub thrusters: Vec<ThrusterConfig>,
    pub curves: BTreeMap<String, Curve>,
    pub node: NodeSettings,
    /// `thruster_defaults.<key>` as given, by key (`max_thrust`, …).
    pub thruster_defaults: ParamMap,
    /// The robot description's geometry, when the mountings come from one.
    pub urdf: Option<UrdfGeometry>,
}

impl Config {
    /// Validates a full parameter map. Every error names the parameter, the value and why.
    pub fn from_params(map: &ParamMap) -> Result<Config, ConfigError> {
        Config::from_params_with(map, Validation::Strict)
    }

    /// [`Config::from_params`] with a choice of how strict the controllability check is.
    pub fn from_params_with(map: &ParamMap, validation: Validation) -> Result<Config, ConfigError> {
        Config::from_params_with_description(map, validation, None)
    }

    /// [`Config::from_params_with`] with the robot description's text, when the caller has it:
    /// the `robot_description` message for `use_robot_description` (without it, the error is
    /// [`ConfigError::NoDescription`]), or the text of `urdf_file` read before (then the file
    /// is not read again). Ignored when the geometry comes from the parameters.
    pub fn from_params_with_description(
        map: &ParamMap,
        validation: Validation,
        description: Option<&str>,
    ) -> Result<Config, ConfigError> {
        let config = read::read_config(map, description)?;
        match validation {
            Validation::Strict => config.check_controllable()?,
            Validation::AllowLostDofs => {
                let mut whole = config.clone();
                whole.thrusters.iter_mut().for_each(|t| t.enabled = true);
                whole.check_controllable()?;
            }
        }
        Ok(config)
    }

    /// Rejects a configuration whose enabled thrusters cannot produce every configured DOF.
    fn check_controllable(&self) -> Result<(), ConfigError> {
        let report = self.controllability();
        if report.uncontrollable.is_empty() {
            return Ok(());
        }
        let dofs: Vec<&str> = report.uncontrollable.iter().map(|d| d.name()).collect();
        let disabled: Vec<&str> = self
            .thrusters
            .iter()
            .filter(|t| !t.enabled)
            .map(|t| t.name.as_str())
            .collect();
        let hint = if disabled.is_empty() {
            "remove them from dofs, or add thrusters that act on them".to_string()
        } else {
            format!(
                "disabled: {}; remove the DOFs from dofs or enable thrusters",
                disabled.join(", ")
            )
        };
        Err(ConfigError::Uncontrollable {
            dofs: dofs.join(", "),
            rank: report.rank,
            m: self.dofs.len(),
            hint,
        })
    }

    /// Loads and validates params files for `node_name` in `namespace` (see [`load_param_files`]).
    pub fn from_files(
        paths: &[PathBuf],
        node_name: &str,
        namespace: &str,
    ) -> Result<Config, ConfigError> {
        let map = load_param_files(paths, node_name, namespace)?;
        Config::from_params(&map).map_err(|e| match paths {
            [one] => ConfigError::in_file(one, e),
            _ => e,
        })
    }

    /// The configuration as ROS parameters, every default filled in.
    pub fn to_params(&self) -> ParamMap {
        use ParamValue as P;
        let mut m = ParamMap::new();
        m.insert("method".into(), P::String(self.method.as_str().into()));
        m.insert(
            "dofs".into(),
            P::StringArray(self.dofs.iter().map(|d| d.name().to_string()).collect()),
        );
        m.insert(
            "saturation".into(),
            P::String(self.saturation.as_str().into()),
        );
        // Only the DOFs the vehicle controls: the others' priorities do not apply.
        for d in &self.dofs {
            m.insert(
                format!("dof_priority.{d}"),
                P::Double(self.dof_priority[d.index()]),
            );
        }
        m.insert("svd_floor".into(), P::Double(self.svd_floor));
        m.insert("supply_voltage".into(), P::Double(self.supply_voltage));
        m.insert("max_current".into(), P::Double(self.max_current));
        m.insert("deadband".into(), P::String(self.deadband.as_str().into()));
        m.insert(
            "battery_timeout".into(),
            P::Double(self.node.battery_timeout),
        );
        m.insert("voltage_filter".into(), P::Double(self.node.voltage_filter));
        m.insert("body_frame".into(), P::String(self.node.body_frame.clone()));
        m.insert("wrench_timeout".into(), P::Double(self.node.wrench_timeout));
        m.insert("wrench_max_age".into(), P::Double(self.node.wrench_max_age));
        m.insert(
            "publish_thruster_topics".into(),
            P::Bool(self.node.publish_thruster_topics),
        );
        m.insert("use_sim_time".into(), P::Bool(self.node.use_sim_time));
        let sched = &self.node.scheduling;
        m.insert(
            "realtime_priority".into(),
            P::Integer(i64::from(sched.realtime_priority)),
        );
        m.insert(
            "cpu_affinity".into(),
            P::IntegerArray(sched.cpu_affinity.iter().map(|&c| c as i64).collect()),
        );
        m.insert(
            "thruster_names".into(),
            P::StringArray(self.thrusters.iter().map(|t| t.name.clone()).collect()),
        );
        m.insert("urdf_file".into(), P::String(String::new()));
        m.insert("use_robot_description".into(), P::Bool(false));
        m.insert(
            "urdf.control_frame".into(),
            P::String(docs::URDF_CONTROL_FRAME.default.to_string()),
        );
        m.insert("urdf.use_gz_plugin".into(), P::Bool(true));
        m.insert("urdf.thruster_prefix".into(), P::String(String::new()));
        if let Some(u) = &self.urdf {
            description::description_params(u, &mut m);
        }
        for (key, value) in &self.thruster_defaults {
            m.insert(format!("thruster_defaults.{key}"), value.clone());
        }
        for t in &self.thrusters {
            let k = |f: &str| format!("thrusters.{}.{f}", t.name);
            // A setting equal to its thruster_defaults entry is left to it.
            let mut setting = |f: &str, v: ParamValue| {
                if self.thruster_defaults.get(f) != Some(&v) {
                    m.insert(k(f), v);
                }
            };
            setting("min_thrust", P::Double(t.min_thrust));
            setting("max_thrust", P::Double(t.max_thrust));
            setting("weight", P::Double(t.weight));
            setting("enabled", P::Bool(t.enabled));
            setting("max_rate", P::Double(t.max_rate.unwrap_or(0.0)));
            setting("curve", P::String(t.curve.clone().unwrap_or_default()));
            if self.urdf.is_some() {
                continue; // the mounting is the description's
            }
            match &t.mounting {
                Mounting::Vector {
                    position,
                    direction,
                } => {
                    m.insert(k("position"), P::DoubleArray(position.to_vec()));
                    m.insert(k("direction"), P::DoubleArray(direction.to_vec()));
                }
                Mounting::Planar {
                    alpha_deg,
                    distance,
                    phi_deg,
                    z,
                } => {
                    m.insert(k("alpha_deg"), P::Double(*alpha_deg));
                    m.insert(k("distance"), P::Double(*distance));
                    m.insert(k("phi_deg"), P::Double(*phi_deg));
                    m.insert(k("z"), P::Double(*z));
                }
                Mounting::Effectiveness(c) => {
                    m.insert(k("effectiveness"), P::DoubleArray(c.to_vec()));
                }
            }
        }
        for (name, c) in &self.curves {
            for (key, value) in curve_params(c) {
                m.insert(format!("curves.{name}.{key}"), value);
            }
        }
        m
    }

    /// Each thruster's mounting, file order.
    pub fn mountings(&self) -> Vec<Mounting> {
        self.thrusters.iter().map(|t| t.mounting.clone()).collect()
    }

    /// Whether each thruster is enabled, file order.
    pub fn enabled_mask(&self) -> Vec<bool> {
        self.thrusters.iter().map(|t| t.enabled).collect()
    }

    /// The full 6 × n matrix of every thruster (see [`geometry::full_matrix`]).
    pub fn full_matrix(&self) -> DMatrix<f64> {
        geometry::full_matrix(&self.mountings())
    }

    /// The allocation matrix: configured DOF rows × enabled thruster columns.
    pub fn allocation_matrix(&self) -> DMatrix<f64> {
        geometry::allocation_matrix(&self.mountings(), &self.dofs, &self.enabled_mask())
    }

    /// Rank, singular values and uncontrollable DOFs of [`Config::allocation_matrix`].
    pub fn controllability(&self) -> Controllability {
        geometry::analyse(&self.allocation_matrix(), &self.dofs)
    }

    /// Indices (file order) of the enabled thrusters.
    pub fn enabled_indices(&self) -> Vec<usize> {
        self.thrusters
            .iter()
            .enumerate()
            .filter(|(_, t)| t.enabled)
            .map(|(i, _)| i)
            .collect()
    }

    /// The thruster's curve, if it has one.
    pub fn curve_of(&self, thruster: usize) -> Option<&Curve> {
        self.thrusters[thruster]
            .curve
            .as_ref()
            .and_then(|c| self.curves.get(c))
    }

    /// The lowest and highest voltage of the measured curves' tables, if there is one.
    pub fn measured_voltages(&self) -> Option<(f64, f64)> {
        self.curves
            .values()
            .filter_map(|c| match c {
                Curve::Measured { curve, .. } => Some(curve.voltage_range()),
                _ => None,
            })
            .reduce(|a, b| (a.0.min(b.0), a.1.max(b.1)))
    }

    /// The thruster's limits at `voltage` (V), N: its `min_thrust`/`max_thrust`, narrowed to
    /// its measured curve's limits there when it has one.
    pub fn limits_at(&self, thruster: usize, voltage: f64) -> (f64, f64) {
        let t = &self.thrusters[thruster];
        match self
            .curve_of(thruster)
            .map(|c| c.at(voltage))
            .and_then(|c| c.limits())
        {
            Some((lo, hi)) => (t.min_thrust.max(lo), t.max_thrust.min(hi)),
            None => (t.min_thrust, t.max_thrust),
        }
    }
}

/// A curve's parameters, under `curves.<name>.`.
fn curve_params(curve: &Curve) -> Vec<(String, ParamValue)> {
    match curve {
        Curve::Quadratic {
            k_forward,
            k_reverse,
            deadband,
            unit,
        } => vec![
            ("type", ParamValue::String("quadratic".into())),
            ("k_forward", ParamValue::Double(*k_forward)),
            ("k_reverse", ParamValue::Double(*k_reverse)),
            ("deadband", ParamValue::Double(*deadband)),
            ("unit", ParamValue::String(unit.clone())),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect(),
        Curve::Table {
            thrust,
            command,
            deadband,
            unit,
            ..
        } => vec![
            ("type", ParamValue::String("table".into())),
            ("thrust", ParamValue::DoubleArray(thrust.clone())),
            ("command", ParamValue::DoubleArray(command.clone())),
            ("deadband", ParamValue::Double(*deadband)),
            ("unit", ParamValue::String(unit.clone())),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect(),
        Curve::Measured { curve, unit, files } => {
            let mut p = vec![
                ("type".to_string(), ParamValue::String("measured".into())),
                ("unit".to_string(), ParamValue::String(unit.clone())),
                ("force_unit".to_string(), ParamValue::String("N".into())),
            ];
            // `files` is in the order of the tables (by voltage).
            for ((label, file), table) in files.iter().zip(&curve.tables) {
                let t = |f: &str| format!("tables.{label}.{f}");
                p.push((t("voltage"), ParamValue::Double(table.voltage)));
                match file {
                    Some(path) => p.push((t("file"), ParamValue::String(path.clone()))),
                    None => {
                        p.push((t("command"), ParamValue::DoubleArray(table.command.clone())));
                        p.push((t("force"), ParamValue::DoubleArray(table.raw_force.clone())));
                        p.push((t("current"), ParamValue::DoubleArray(table.current.clone())));
                    }
                }
            }
            p
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Six thrusters along the six unit wrench axes: every DOF is controlled, and every other key
    /// is left to its default.
    fn minimal() -> ParamMap {
        let mut map = ParamMap::new();
        let names: Vec<String> = (0..6).map(|i| format!("t{i}")).collect();
        map.insert("thruster_names".into(), ParamValue::StringArray(names));
        for i in 0..6 {
            let mut column = vec![0.0; 6];
            column[i] = 1.0;
            let k = |f: &str| format!("thrusters.t{i}.{f}");
            map.insert(k("effectiveness"), ParamValue::DoubleArray(column));
            map.insert(k("min_thrust"), ParamValue::Double(-10.0));
            map.insert(k("max_thrust"), ParamValue::Double(10.0));
        }
        map
    }

    #[test]
    fn every_documented_default_is_the_value_the_reader_uses() {
        let config = Config::from_params(&minimal()).expect("the minimal vehicle is valid");
        let params = config.to_params();
        let mut checked = 0;
        for doc in PARAMETERS {
            let Some(default) = doc.default.value() else {
                continue;
            };
            let keys: Vec<String> = match doc.name.strip_suffix(".<dof>") {
                Some(prefix) => Dof::ALL.iter().map(|d| format!("{prefix}.{d}")).collect(),
                None => vec![doc.name.to_string()],
            };
            for key in keys {
                assert_eq!(params.get(&key), Some(&default), "{key}");
                checked += 1;
            }
        }
        for doc in THRUSTER_PARAMETERS.iter().filter(|d| d.name != "z") {
            if let Some(default) = doc.default.value() {
                let key = format!("thrusters.t0.{}", doc.name);
                assert_eq!(params.get(&key), Some(&default), "{key}");
                checked += 1;
            }
        }
        // method, dofs, urdf_file, use_robot_description, the 3 urdf.* keys, saturation,
        // 6 priorities, svd_floor, body_frame, wrench_timeout, wrench_max_age,
        // publish_thruster_topics, use_sim_time, realtime_priority, cpu_affinity,
        // supply_voltage, max_current, deadband, battery_timeout, voltage_filter; weight,
        // enabled, max_rate, curve.
        assert_eq!(checked, 31);
        assert_eq!(config.method, Method::Wls);
        assert_eq!(config.node.wrench_timeout, 0.5);
    }

    #[test]
    fn a_planar_thruster_without_z_sits_at_the_documented_height() {
        let mut map = minimal();
        map.remove("thrusters.t0.effectiveness");
        map.insert("thrusters.t0.alpha_deg".into(), ParamValue::Double(0.0));
        map.insert("thrusters.t0.distance".into(), ParamValue::Double(0.0));
        map.insert("thrusters.t0.phi_deg".into(), ParamValue::Double(0.0));
        let config = Config::from_params(&map).expect("valid");
        assert_eq!(
            config.thrusters[0].mounting,
            Mounting::Planar {
                alpha_deg: 0.0,
                distance: 0.0,
                phi_deg: 0.0,
                z: 0.0
            }
        );
        assert_eq!(docs::Z.default, ParamDefault::Double(0.0));
    }

    #[test]
    fn only_the_priorities_of_controlled_dofs_are_parameters() {
        let mut map = minimal();
        map.insert(
            "dofs".into(),
            ParamValue::StringArray(["surge", "sway", "heave", "yaw"].map(String::from).to_vec()),
        );
        map.insert("dof_priority.roll".into(), ParamValue::Double(3.0));
        let config = Config::from_params(&map).expect("valid");
        let params = config.to_params();
        let listed: Vec<&str> = params
            .keys()
            .filter_map(|k| k.strip_prefix("dof_priority."))
            .collect();
        assert_eq!(listed, ["heave", "surge", "sway", "yaw"]);
        // The roll priority does not apply: the configuration round-trips without it.
        assert_eq!(Config::from_params(&params).expect("valid"), config);
        // It is still checked.
        map.insert("dof_priority.roll".into(), ParamValue::Double(-1.0));
        let e = Config::from_params(&map).unwrap_err().to_string();
        assert_eq!(e, "dof_priority.roll (-1) must be in (0, 1e4]");
    }
}
