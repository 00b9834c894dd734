//! Vehicle and allocator configuration.
//!
//! Two layers, after ripgrep's "low" and "high" arguments:
//!
//! * [`ParamMap`] is the literal input: ROS 2 parameters with flat dotted names
//!   (`thrusters.hfl.max_thrust`), exactly what a params-file section, `-p name:=value` or a
//!   `ros2 param set` provides. [`load_param_files`] reads params-file YAML into it with rcl's
//!   section matching.
//! * [`Config`] is the validated vehicle: [`Config::from_params`] checks every key and value and
//!   is the only way to get one, so the node validates a live parameter change exactly as it
//!   validates the file. [`Config::to_params`] goes back, with every default filled in.
//!
//! Every key, its unit, default and meaning is listed once, in [`PARAMETERS`] and
//! [`THRUSTER_PARAMETERS`]/[`CURVE_PARAMETERS`]; the README table and `ros2 param describe`
//! are generated from the same list.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use thiserror::Error;

use crate::dof::Dof;
use crate::geometry::{self, Controllability, Mounting};
use crate::params::{fmt_num, load_param_files, ParamMap, ParamValue, ParamsError};
use crate::thruster::{Curve, CurveError};

/// Largest number of thrusters a vehicle may have. The allocators keep fixed work buffers sized
/// from the configuration; the cap only bounds what a typo in a file can ask for.
pub const MAX_THRUSTERS: usize = 64;

/// Largest accepted DOF priority. Priorities multiply the slack penalty; beyond this ratio the
/// weighted least-squares problem loses more precision than it gains in priority.
pub const MAX_DOF_PRIORITY: f64 = 1e4;

/// Directions shorter than this (before normalisation) are rejected as zero-length.
pub const MIN_DIRECTION_NORM: f64 = 1e-9;

/// Plausibility bounds: values beyond them are typos (or unit mix-ups) that would overflow the
/// matrix arithmetic, so they are refused with the parameter named.
pub const MAX_POSITION: f64 = 1e3; // m, per component
pub const MAX_DIRECTION_COMPONENT: f64 = 1e6;
pub const MAX_EFFECTIVENESS: f64 = 1e3; // N or N·m per N, per component
pub const MAX_THRUST: f64 = 1e7; // N, |min_thrust| and max_thrust
pub const WEIGHT_RANGE: (f64, f64) = (1e-6, 1e6);

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// A configuration that cannot be used, with the parameter, the value and the reason.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum ConfigError {
    #[error("{file}: cannot read: {reason}", file = file.display())]
    Io { file: PathBuf, reason: String },
    #[error("invalid YAML: {reason}")]
    Yaml { reason: String },
    #[error("no parameters for node {node}: expected a top-level `{tried}` section with `ros__parameters`")]
    NoSection { node: String, tried: String },
    #[error("missing parameter `{key}`: {hint}")]
    Missing { key: String, hint: String },
    #[error("unknown parameter `{key}`; valid parameters here are: {valid}")]
    Unknown { key: String, valid: String },
    #[error("{key} ({value}) must be {expected}, not {got}")]
    WrongType {
        key: String,
        value: String,
        expected: &'static str,
        got: &'static str,
    },
    #[error("{key} ({value}) {reason}")]
    Invalid {
        key: String,
        value: String,
        reason: String,
    },
    #[error("the enabled thrusters cannot control {dofs}: the configuration matrix has rank {rank} for {m} DOFs ({hint})")]
    Uncontrollable {
        dofs: String,
        rank: usize,
        m: usize,
        hint: String,
    },
    #[error("{file}: {inner}", file = file.display())]
    InFile {
        file: PathBuf,
        inner: Box<ConfigError>,
    },
}

impl From<ParamsError> for ConfigError {
    fn from(e: ParamsError) -> ConfigError {
        match e {
            ParamsError::Io { file, reason } => ConfigError::Io { file, reason },
            ParamsError::Yaml { reason } => ConfigError::Yaml { reason },
            ParamsError::NoSection { node, tried } => ConfigError::NoSection { node, tried },
            ParamsError::Invalid { key, value, reason } => {
                ConfigError::Invalid { key, value, reason }
            }
            ParamsError::InFile { file, inner } => ConfigError::InFile {
                file,
                inner: Box::new((*inner).into()),
            },
        }
    }
}

impl ConfigError {
    fn in_file(path: &Path, e: ConfigError) -> ConfigError {
        ConfigError::InFile {
            file: path.to_path_buf(),
            inner: Box::new(e),
        }
    }

    fn invalid(
        key: impl Into<String>,
        value: impl fmt::Display,
        reason: impl Into<String>,
    ) -> ConfigError {
        ConfigError::Invalid {
            key: key.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    /// The parameter the error is about, if it is about one.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Missing { key, .. }
            | ConfigError::Unknown { key, .. }
            | ConfigError::WrongType { key, .. }
            | ConfigError::Invalid { key, .. } => Some(key),
            ConfigError::InFile { inner, .. } => inner.key(),
            _ => None,
        }
    }

    /// The error without the file it came from.
    pub fn root(&self) -> &ConfigError {
        match self {
            ConfigError::InFile { inner, .. } => inner.root(),
            other => other,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Choices
// ---------------------------------------------------------------------------------------------

macro_rules! choice_enum {
    ($(#[$doc:meta])* $name:ident { $($(#[$vdoc:meta])* $variant:ident => $text:literal),+ $(,)? }) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum $name { $($(#[$vdoc])* $variant),+ }
        impl $name {
            pub const ALL: &'static [$name] = &[$($name::$variant),+];
            pub fn as_str(self) -> &'static str { match self { $($name::$variant => $text),+ } }
            pub fn parse(s: &str) -> Option<$name> { $name::ALL.iter().copied().find(|v| v.as_str() == s) }
            /// The valid spellings, for error messages.
            pub fn choices() -> String { $name::ALL.iter().map(|v| v.as_str()).collect::<Vec<_>>().join(" | ") }
        }
        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result { f.write_str(self.as_str()) }
        }
    };
}

choice_enum! {
    /// Allocation method (see the crate docs and README for each).
    Method {
        /// Constrained QP (paper eq. 4–5) solved by Clarabel.
        Qp => "qp",
        /// The same QP solved exactly by the dense active-set method in [`crate::alloc::wls`].
        Wls => "wls",
        /// Weighted generalised inverse (eq. 8–10).
        Pseudoinverse => "pseudoinverse",
        /// Singular value decomposition (eq. 11–16).
        Svd => "svd",
        /// Walsh matrix (eq. 17–23), for symmetric 4-thruster groups.
        Walsh => "walsh",
    }
}

choice_enum! {
    /// How `pseudoinverse`, `svd` and `walsh` keep thrust within limits.
    SaturationPolicy {
        /// Clamp each thruster to its limits (direction of the wrench may change).
        Clip => "clip",
        /// Scale the whole thrust vector by one factor, keeping the wrench direction.
        Scale => "scale",
        /// Redistributed pseudo-inverse: fix saturated thrusters, re-solve with the rest.
        Redistribute => "redistribute",
    }
}

// ---------------------------------------------------------------------------------------------
// Parameter documentation: the one list
// ---------------------------------------------------------------------------------------------

/// Documentation of one parameter.
#[derive(Clone, Copy, Debug)]
pub struct ParamDoc {
    /// Name; in [`THRUSTER_PARAMETERS`] the part after `thrusters.<name>.`, in
    /// [`CURVE_PARAMETERS`] after `curves.<curve>.`.
    pub name: &'static str,
    /// ROS type.
    pub ty: &'static str,
    /// Unit, or "" for none.
    pub unit: &'static str,
    /// Default as text, or "required".
    pub default: &'static str,
    /// What it means and what is valid.
    pub description: &'static str,
    /// Whether a running node refuses to change it (the geometry: the allocator layout).
    pub read_only: bool,
}

const fn doc(
    name: &'static str,
    ty: &'static str,
    unit: &'static str,
    default: &'static str,
    description: &'static str,
    read_only: bool,
) -> ParamDoc {
    ParamDoc {
        name,
        ty,
        unit,
        default,
        description,
        read_only,
    }
}

/// Top-level parameters. `dof_priority.<dof>` stands for one key per DOF.
pub const PARAMETERS: &[ParamDoc] = &[
    doc("method", "string", "", "wls", "allocation method: qp | wls | pseudoinverse | svd | walsh", false),
    doc("dofs", "string array", "", "[surge, sway, heave, roll, pitch, yaw]", "controlled DOFs, any subset of surge, sway, heave, roll, pitch, yaw; the rows of T", true),
    doc("thruster_names", "string array", "", "required", "thruster names, in output order; each has a thrusters.<name> block", true),
    doc("saturation", "string", "", "redistribute", "how pseudoinverse, svd and walsh respect limits: clip | scale | redistribute", false),
    doc("dof_priority.<dof>", "double", "", "1.0", "weight of this DOF's unallocated wrench in qp and wls (slack penalty 1e12 x priority x max weight); a larger value makes that axis give way last when saturated; (0, 1e4]", false),
    doc("svd_floor", "double", "", "1e-9", "svd: singular values below svd_floor x the largest are treated as zero (near-singular T); [0, 1)", false),
    doc("body_frame", "string", "", "base_link", "node: frame_id a wrench must carry (an empty frame_id is accepted as this frame)", false),
    doc("wrench_timeout", "double", "s", "0.5", "node: watchdog; with no valid wrench for this long the node commands zero thrust; > 0", false),
    doc("publish_thruster_topics", "bool", "", "false", "node: also publish thrusters/<name>/cmd_thrust (std_msgs/Float64, N), the gz-sim Thruster plugin convention", true),
    doc("use_sim_time", "bool", "", "false", "node: standard ROS parameter; accepted for compatibility (the allocator only uses message stamps and wall-clock dt)", true),
];

/// Per-thruster parameters, `thrusters.<name>.<key>`.
pub const THRUSTER_PARAMETERS: &[ParamDoc] = &[
    doc("position", "double array", "m", "required (or the planar keys, or effectiveness)", "[x, y, z] of the thruster in the body frame, from the centre of gravity", true),
    doc("direction", "double array", "", "required with position", "[x, y, z] thrust axis for positive thrust; normalised on load", true),
    doc("alpha_deg", "double", "deg", "-", "planar form (paper): angle from the x (roll) axis to the thrust axis, about z", true),
    doc("distance", "double", "m", "-", "planar form: distance d from the centre of gravity in the x-y plane", true),
    doc("phi_deg", "double", "deg", "-", "planar form: angle from the x axis to the line from the centre of gravity to the thruster, about z", true),
    doc("z", "double", "m", "0.0", "planar form: height of the thruster on the z axis", true),
    doc("effectiveness", "double array", "N, N·m per N", "-", "the column of T given directly, [Fx, Fy, Fz, Mx, My, Mz] per newton of thrust (a vehicle specified by its matrix)", true),
    doc("min_thrust", "double", "N", "required", "most negative thrust (reverse); <= 0", false),
    doc("max_thrust", "double", "N", "required", "largest positive thrust; >= 0 and > min_thrust", false),
    doc("weight", "double", "", "1.0", "diagonal entry of H in f'Hf: a larger weight makes this thruster work less; > 0", false),
    doc("enabled", "bool", "", "true", "false = faulted: the allocator is rebuilt without it and it gets 0 N", false),
    doc("max_rate", "double", "N/s", "0.0", "largest change of thrust per second (qp, wls and the saturation policies, when dt is known); 0 = no rate limit", false),
    doc("curve", "string", "", "\"\"", "name of a curves.<curve> block mapping thrust to a command; \"\" = none (command = thrust in N)", false),
];

/// Thrust-curve parameters, `curves.<curve>.<key>`.
pub const CURVE_PARAMETERS: &[ParamDoc] = &[
    doc(
        "type",
        "string",
        "",
        "required",
        "quadratic (f = K n|n|, to revolutions) | table (monotone lookup, thrust to command)",
        false,
    ),
    doc(
        "k_forward",
        "double",
        "N/(rev/s)^2",
        "required for quadratic",
        "K for positive thrust; > 0",
        false,
    ),
    doc(
        "k_reverse",
        "double",
        "N/(rev/s)^2",
        "required for quadratic",
        "K for negative thrust; > 0",
        false,
    ),
    doc(
        "thrust",
        "double array",
        "N",
        "required for table",
        "table abscissae, strictly increasing",
        false,
    ),
    doc(
        "command",
        "double array",
        "table unit",
        "required for table",
        "command at each thrust, monotone; interpolated linearly",
        false,
    ),
    doc(
        "unit",
        "string",
        "",
        "us (table), rev/s (quadratic)",
        "unit of the command, shown in outputs",
        false,
    ),
    doc(
        "deadband",
        "double",
        "N",
        "0.0",
        "|thrust| below this gives the command at 0 N (neutral); >= 0",
        false,
    ),
];

/// Describes a flat parameter name, matching `thrusters.<name>.*`, `curves.<curve>.*` and
/// `dof_priority.*`.
pub fn describe(key: &str) -> Option<ParamDoc> {
    if let Some(rest) = key.strip_prefix("thrusters.") {
        let (_, field) = rest.rsplit_once('.')?;
        return THRUSTER_PARAMETERS
            .iter()
            .find(|d| d.name == field)
            .copied();
    }
    if let Some(rest) = key.strip_prefix("curves.") {
        let (_, field) = rest.rsplit_once('.')?;
        return CURVE_PARAMETERS.iter().find(|d| d.name == field).copied();
    }
    if let Some(dof) = key.strip_prefix("dof_priority.") {
        Dof::parse(dof)?;
        return PARAMETERS
            .iter()
            .find(|d| d.name == "dof_priority.<dof>")
            .copied();
    }
    PARAMETERS.iter().find(|d| d.name == key).copied()
}

// ---------------------------------------------------------------------------------------------
// Validated configuration
// ---------------------------------------------------------------------------------------------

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
    pub publish_thruster_topics: bool,
    pub use_sim_time: bool,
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

/// A validated vehicle and allocator configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    pub method: Method,
    /// Controlled DOFs, in wrench order (sorted, unique).
    pub dofs: Vec<Dof>,
    pub saturation: SaturationPolicy,
    /// Indexed by [`Dof::index`].
    pub dof_priority: [f64; 6],
    pub svd_floor: f64,
    pub thrusters: Vec<ThrusterConfig>,
    pub curves: BTreeMap<String, Curve>,
    pub node: NodeSettings,
}

/// Reads typed values out of a [`ParamMap`], remembering which keys were used so that the rest
/// can be reported as unknown.
struct Reader<'a> {
    map: &'a ParamMap,
    used: std::collections::BTreeSet<&'a str>,
}

impl<'a> Reader<'a> {
    fn get(&mut self, key: &str) -> Option<&'a ParamValue> {
        let (k, v) = self.map.get_key_value(key)?;
        self.used.insert(k.as_str());
        Some(v)
    }

    fn wrong(key: &str, v: &ParamValue, expected: &'static str) -> ConfigError {
        ConfigError::WrongType {
            key: key.into(),
            value: v.to_string(),
            expected,
            got: v.type_name(),
        }
    }

    fn f64_opt(&mut self, key: &str) -> Result<Option<f64>, ConfigError> {
        match self.get(key) {
            None => Ok(None),
            Some(ParamValue::Double(d)) => finite(key, *d).map(Some),
            Some(ParamValue::Integer(i)) => Ok(Some(*i as f64)),
            Some(v) => Err(Self::wrong(key, v, "a number (double)")),
        }
    }

    fn f64_or(&mut self, key: &str, default: f64) -> Result<f64, ConfigError> {
        Ok(self.f64_opt(key)?.unwrap_or(default))
    }

    fn f64_req(&mut self, key: &str, hint: &str) -> Result<f64, ConfigError> {
        self.f64_opt(key)?.ok_or_else(|| ConfigError::Missing {
            key: key.into(),
            hint: hint.into(),
        })
    }

    fn bool_or(&mut self, key: &str, default: bool) -> Result<bool, ConfigError> {
        match self.get(key) {
            None => Ok(default),
            Some(ParamValue::Bool(b)) => Ok(*b),
            Some(v) => Err(Self::wrong(key, v, "true or false (bool)")),
        }
    }

    fn str_opt(&mut self, key: &str) -> Result<Option<&'a str>, ConfigError> {
        match self.get(key) {
            None => Ok(None),
            Some(ParamValue::String(s)) => Ok(Some(s.as_str())),
            Some(v) => Err(Self::wrong(key, v, "a string")),
        }
    }

    fn strings_opt(&mut self, key: &str) -> Result<Option<&'a [String]>, ConfigError> {
        match self.get(key) {
            None => Ok(None),
            Some(ParamValue::StringArray(s)) => Ok(Some(s.as_slice())),
            Some(v) => Err(Self::wrong(key, v, "a list of strings")),
        }
    }

    fn doubles_opt(&mut self, key: &str) -> Result<Option<Vec<f64>>, ConfigError> {
        match self.get(key) {
            None => Ok(None),
            Some(ParamValue::DoubleArray(d)) => {
                for x in d {
                    finite(key, *x)?;
                }
                Ok(Some(d.clone()))
            }
            Some(ParamValue::IntegerArray(i)) => Ok(Some(i.iter().map(|&x| x as f64).collect())),
            Some(v) => Err(Self::wrong(key, v, "a list of numbers")),
        }
    }

    fn vec_n<const N: usize>(&mut self, key: &str) -> Result<Option<[f64; N]>, ConfigError> {
        let Some(v) = self.doubles_opt(key)? else {
            return Ok(None);
        };
        let arr: [f64; N] = v.as_slice().try_into().map_err(|_| {
            ConfigError::invalid(
                key,
                ParamValue::DoubleArray(v.clone()),
                format!("must have {N} numbers, has {}", v.len()),
            )
        })?;
        Ok(Some(arr))
    }
}

fn finite(key: &str, x: f64) -> Result<f64, ConfigError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(ConfigError::invalid(key, x, "must be a finite number"))
    }
}

impl Config {
    /// Validates a full parameter map. Every error names the parameter, the value and why.
    pub fn from_params(map: &ParamMap) -> Result<Config, ConfigError> {
        Config::from_params_with(map, Validation::Strict)
    }

    /// [`Config::from_params`] with a choice of how strict the controllability check is.
    pub fn from_params_with(map: &ParamMap, validation: Validation) -> Result<Config, ConfigError> {
        let mut r = Reader {
            map,
            used: Default::default(),
        };

        let method = match r.str_opt("method")? {
            None => Method::Wls,
            Some(s) => Method::parse(s).ok_or_else(|| {
                ConfigError::invalid(
                    "method",
                    format!("\"{s}\""),
                    format!("is not a method; choose one of {}", Method::choices()),
                )
            })?,
        };
        let saturation = match r.str_opt("saturation")? {
            None => SaturationPolicy::Redistribute,
            Some(s) => SaturationPolicy::parse(s).ok_or_else(|| {
                ConfigError::invalid(
                    "saturation",
                    format!("\"{s}\""),
                    format!(
                        "is not a saturation policy; choose one of {}",
                        SaturationPolicy::choices()
                    ),
                )
            })?,
        };

        let dofs = match r.strings_opt("dofs")? {
            None => Dof::ALL.to_vec(),
            Some(names) => {
                let mut dofs = Vec::new();
                for n in names {
                    let d = Dof::parse(n).ok_or_else(|| {
                        ConfigError::invalid(
                            "dofs",
                            ParamValue::StringArray(names.to_vec()),
                            format!("names `{n}`, which is not a DOF; use surge, sway, heave, roll, pitch, yaw"),
                        )
                    })?;
                    if dofs.contains(&d) {
                        return Err(ConfigError::invalid(
                            "dofs",
                            ParamValue::StringArray(names.to_vec()),
                            format!("lists `{n}` twice"),
                        ));
                    }
                    dofs.push(d);
                }
                if dofs.is_empty() {
                    return Err(ConfigError::invalid(
                        "dofs",
                        "[]",
                        "must list at least one DOF",
                    ));
                }
                dofs.sort();
                dofs
            }
        };

        let mut dof_priority = [1.0; 6];
        for d in Dof::ALL {
            let key = format!("dof_priority.{d}");
            if let Some(p) = r.f64_opt(&key)? {
                if !(p > 0.0 && p <= MAX_DOF_PRIORITY) {
                    return Err(ConfigError::invalid(
                        &key,
                        p,
                        format!("must be in (0, {MAX_DOF_PRIORITY:e}]"),
                    ));
                }
                dof_priority[d.index()] = p;
            }
        }

        let svd_floor = r.f64_or("svd_floor", 1e-9)?;
        if !(0.0..1.0).contains(&svd_floor) {
            return Err(ConfigError::invalid(
                "svd_floor",
                svd_floor,
                "must be in [0, 1)",
            ));
        }

        let body_frame = r.str_opt("body_frame")?.unwrap_or("base_link").to_string();
        let wrench_timeout = r.f64_or("wrench_timeout", 0.5)?;
        if wrench_timeout <= 0.0 {
            return Err(ConfigError::invalid(
                "wrench_timeout",
                format!("{} s", fmt_num(wrench_timeout)),
                "must be greater than 0 s",
            ));
        }
        let publish_thruster_topics = r.bool_or("publish_thruster_topics", false)?;
        let use_sim_time = r.bool_or("use_sim_time", false)?;

        // Curves first, so thrusters can refer to them.
        let curve_names: std::collections::BTreeSet<&str> = map
            .keys()
            .filter_map(|k| k.strip_prefix("curves.")?.split_once('.').map(|(c, _)| c))
            .collect();
        let mut curves = BTreeMap::new();
        for c in curve_names {
            let curve = read_curve(&mut r, c)?;
            curves.insert(c.to_string(), curve);
        }

        let names = r.strings_opt("thruster_names")?.ok_or_else(|| ConfigError::Missing {
            key: "thruster_names".into(),
            hint: "list the thrusters in output order, e.g. thruster_names: [t1, t2, t3, t4], each with a thrusters.<name> block".into(),
        })?;
        if names.is_empty() {
            return Err(ConfigError::invalid(
                "thruster_names",
                "[]",
                "must name at least one thruster",
            ));
        }
        if names.len() > MAX_THRUSTERS {
            return Err(ConfigError::invalid(
                "thruster_names",
                format!("{} names", names.len()),
                format!("lists more than {MAX_THRUSTERS} thrusters"),
            ));
        }
        let mut thrusters = Vec::with_capacity(names.len());
        for (i, name) in names.iter().enumerate() {
            if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                return Err(ConfigError::invalid(
                    "thruster_names",
                    format!("\"{name}\""),
                    "must be a ROS name: letters, digits and underscores",
                ));
            }
            if names[..i].contains(name) {
                return Err(ConfigError::invalid(
                    "thruster_names",
                    format!("\"{name}\""),
                    "appears twice",
                ));
            }
            thrusters.push(read_thruster(&mut r, name, &curves)?);
        }

        // Anything not read is unknown: a typo must not be silently ignored.
        let known_thrusters: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
        for key in map.keys() {
            if r.used.contains(key.as_str()) {
                continue;
            }
            return Err(unknown_key(key, &known_thrusters));
        }

        let config = Config {
            method,
            dofs,
            saturation,
            dof_priority,
            svd_floor,
            thrusters,
            curves,
            node: NodeSettings {
                body_frame,
                wrench_timeout,
                publish_thruster_topics,
                use_sim_time,
            },
        };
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
        for d in Dof::ALL {
            m.insert(
                format!("dof_priority.{d}"),
                P::Double(self.dof_priority[d.index()]),
            );
        }
        m.insert("svd_floor".into(), P::Double(self.svd_floor));
        m.insert("body_frame".into(), P::String(self.node.body_frame.clone()));
        m.insert("wrench_timeout".into(), P::Double(self.node.wrench_timeout));
        m.insert(
            "publish_thruster_topics".into(),
            P::Bool(self.node.publish_thruster_topics),
        );
        m.insert("use_sim_time".into(), P::Bool(self.node.use_sim_time));
        m.insert(
            "thruster_names".into(),
            P::StringArray(self.thrusters.iter().map(|t| t.name.clone()).collect()),
        );
        for t in &self.thrusters {
            let k = |f: &str| format!("thrusters.{}.{f}", t.name);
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
            m.insert(k("min_thrust"), P::Double(t.min_thrust));
            m.insert(k("max_thrust"), P::Double(t.max_thrust));
            m.insert(k("weight"), P::Double(t.weight));
            m.insert(k("enabled"), P::Bool(t.enabled));
            m.insert(k("max_rate"), P::Double(t.max_rate.unwrap_or(0.0)));
            m.insert(k("curve"), P::String(t.curve.clone().unwrap_or_default()));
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
}

fn unknown_key(key: &str, thrusters: &[&str]) -> ConfigError {
    if let Some(rest) = key.strip_prefix("thrusters.") {
        let (name, field) = rest.split_once('.').unwrap_or((rest, ""));
        if !thrusters.contains(&name) {
            return ConfigError::Unknown {
                key: key.into(),
                valid: format!(
                    "thrusters.<name>.* for the names in thruster_names ({})",
                    thrusters.join(", ")
                ),
            };
        }
        let _ = field;
        let fields: Vec<&str> = THRUSTER_PARAMETERS.iter().map(|d| d.name).collect();
        return ConfigError::Unknown {
            key: key.into(),
            valid: format!("thrusters.{name}.{{{}}}", fields.join(", ")),
        };
    }
    if let Some(rest) = key.strip_prefix("curves.") {
        let name = rest.split('.').next().unwrap_or(rest);
        let fields: Vec<&str> = CURVE_PARAMETERS.iter().map(|d| d.name).collect();
        return ConfigError::Unknown {
            key: key.into(),
            valid: format!("curves.{name}.{{{}}}", fields.join(", ")),
        };
    }
    let mut valid: Vec<String> = PARAMETERS.iter().map(|d| d.name.to_string()).collect();
    valid.push("thrusters.<name>.*".into());
    valid.push("curves.<curve>.*".into());
    ConfigError::Unknown {
        key: key.into(),
        valid: valid.join(", "),
    }
}

fn read_thruster(
    r: &mut Reader<'_>,
    name: &str,
    curves: &BTreeMap<String, Curve>,
) -> Result<ThrusterConfig, ConfigError> {
    let k = |f: &str| format!("thrusters.{name}.{f}");
    let position = r.vec_n::<3>(&k("position"))?;
    let direction = r.vec_n::<3>(&k("direction"))?;
    let alpha = r.f64_opt(&k("alpha_deg"))?;
    let distance = r.f64_opt(&k("distance"))?;
    let phi = r.f64_opt(&k("phi_deg"))?;
    let z = r.f64_opt(&k("z"))?;
    let effectiveness = r.vec_n::<6>(&k("effectiveness"))?;

    let vector_given = position.is_some() || direction.is_some();
    let planar_given = alpha.is_some() || distance.is_some() || phi.is_some() || z.is_some();
    let forms = [vector_given, planar_given, effectiveness.is_some()]
        .iter()
        .filter(|&&b| b)
        .count();
    if forms > 1 {
        return Err(ConfigError::invalid(
            format!("thrusters.{name}"),
            "several mountings",
            "must give exactly one of: position + direction, alpha_deg + distance + phi_deg (+ z), or effectiveness",
        ));
    }
    let mounting = if let Some(c) = effectiveness {
        if c.iter().any(|x| x.abs() > MAX_EFFECTIVENESS) {
            return Err(ConfigError::invalid(
                k("effectiveness"),
                ParamValue::DoubleArray(c.to_vec()),
                format!("has an entry beyond {MAX_EFFECTIVENESS} (N or N·m per N of thrust)"),
            ));
        }
        if c.iter().all(|x| *x == 0.0) {
            return Err(ConfigError::invalid(
                k("effectiveness"),
                ParamValue::DoubleArray(c.to_vec()),
                "is all zeros: the thruster would do nothing",
            ));
        }
        Mounting::Effectiveness(c)
    } else if planar_given {
        let need = |v: Option<f64>, f: &str| {
            v.ok_or_else(|| ConfigError::Missing {
                key: k(f),
                hint: "the planar form needs alpha_deg, distance and phi_deg".into(),
            })
        };
        let distance = need(distance, "distance")?;
        if distance > MAX_POSITION || z.is_some_and(|z| z.abs() > MAX_POSITION) {
            return Err(ConfigError::invalid(
                format!("thrusters.{name}"),
                format!("distance {distance} m, z {} m", z.unwrap_or(0.0)),
                format!("puts the thruster beyond {MAX_POSITION} m from the centre of gravity; distances are in metres"),
            ));
        }
        if distance < 0.0 {
            return Err(ConfigError::invalid(
                k("distance"),
                format!("{distance} m"),
                "must be >= 0 m",
            ));
        }
        Mounting::Planar {
            alpha_deg: need(alpha, "alpha_deg")?,
            distance,
            phi_deg: need(phi, "phi_deg")?,
            z: z.unwrap_or(0.0),
        }
    } else {
        let position = position.ok_or_else(|| ConfigError::Missing {
            key: k("position"),
            hint: "give position [x, y, z] (m) and direction [x, y, z], or the planar alpha_deg/distance/phi_deg, or effectiveness".into(),
        })?;
        let d = direction.ok_or_else(|| ConfigError::Missing {
            key: k("direction"),
            hint: "the thrust axis [x, y, z] in the body frame".into(),
        })?;
        if position.iter().any(|x| x.abs() > MAX_POSITION) {
            return Err(ConfigError::invalid(
                k("position"),
                ParamValue::DoubleArray(position.to_vec()),
                format!("is beyond {MAX_POSITION} m from the centre of gravity; positions are in metres"),
            ));
        }
        if d.iter().any(|x| x.abs() > MAX_DIRECTION_COMPONENT) {
            return Err(ConfigError::invalid(
                k("direction"),
                ParamValue::DoubleArray(d.to_vec()),
                format!("has a component beyond {MAX_DIRECTION_COMPONENT:e}; give the axis as a (roughly) unit vector"),
            ));
        }
        let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if norm < MIN_DIRECTION_NORM {
            return Err(ConfigError::invalid(
                k("direction"),
                ParamValue::DoubleArray(d.to_vec()),
                "has zero length: a thrust axis needs a direction",
            ));
        }
        Mounting::Vector {
            position,
            direction: d,
        }
    };

    let min_thrust = r.f64_req(
        &k("min_thrust"),
        "the most negative thrust in N (e.g. -40.0)",
    )?;
    let max_thrust = r.f64_req(
        &k("max_thrust"),
        "the largest positive thrust in N (e.g. 50.0)",
    )?;
    if min_thrust > 0.0 {
        return Err(ConfigError::invalid(
            k("min_thrust"),
            format!("{} N", fmt_num(min_thrust)),
            "must be <= 0 N: zero thrust must be allowed, it is the safe command",
        ));
    }
    if max_thrust < 0.0 {
        return Err(ConfigError::invalid(
            k("max_thrust"),
            format!("{} N", fmt_num(max_thrust)),
            "must be >= 0 N: zero thrust must be allowed, it is the safe command",
        ));
    }
    if min_thrust < -MAX_THRUST || max_thrust > MAX_THRUST {
        let (key, v) = if max_thrust > MAX_THRUST {
            ("max_thrust", max_thrust)
        } else {
            ("min_thrust", min_thrust)
        };
        return Err(ConfigError::invalid(
            k(key),
            format!("{} N", fmt_num(v)),
            format!("is beyond {MAX_THRUST:e} N; thrust limits are in newtons"),
        ));
    }
    if max_thrust <= min_thrust {
        return Err(ConfigError::invalid(
            k("max_thrust"),
            format!("{} N", fmt_num(max_thrust)),
            format!(
                "must be greater than min_thrust ({} N)",
                fmt_num(min_thrust)
            ),
        ));
    }
    let weight = r.f64_or(&k("weight"), 1.0)?;
    if weight > WEIGHT_RANGE.1 || (weight > 0.0 && weight < WEIGHT_RANGE.0) {
        return Err(ConfigError::invalid(
            k("weight"),
            fmt_num(weight),
            format!("must be in [{:e}, {:e}]: weights are relative, and beyond that range the solvers lose precision", WEIGHT_RANGE.0, WEIGHT_RANGE.1),
        ));
    }
    if weight <= 0.0 {
        return Err(ConfigError::invalid(
            k("weight"),
            fmt_num(weight),
            "must be greater than 0 (it is a diagonal entry of the positive definite H)",
        ));
    }
    let enabled = r.bool_or(&k("enabled"), true)?;
    let max_rate = r.f64_or(&k("max_rate"), 0.0)?;
    if max_rate < 0.0 {
        return Err(ConfigError::invalid(
            k("max_rate"),
            format!("{} N/s", fmt_num(max_rate)),
            "must be >= 0 N/s (0 = no rate limit)",
        ));
    }
    let curve = match r.str_opt(&k("curve"))? {
        None | Some("") => None,
        Some(c) => {
            if !curves.contains_key(c) {
                let have: Vec<&str> = curves.keys().map(|s| s.as_str()).collect();
                return Err(ConfigError::invalid(
                    k("curve"),
                    format!("\"{c}\""),
                    if have.is_empty() {
                        "names no curve: there is no curves.<name> block".to_string()
                    } else {
                        format!("names no curve; defined curves: {}", have.join(", "))
                    },
                ));
            }
            Some(c.to_string())
        }
    };
    Ok(ThrusterConfig {
        name: name.to_string(),
        mounting,
        min_thrust,
        max_thrust,
        weight,
        enabled,
        max_rate: (max_rate > 0.0).then_some(max_rate),
        curve,
    })
}

fn read_curve(r: &mut Reader<'_>, name: &str) -> Result<Curve, ConfigError> {
    let k = |f: &str| format!("curves.{name}.{f}");
    let ty = r.str_opt(&k("type"))?.ok_or_else(|| ConfigError::Missing {
        key: k("type"),
        hint: "quadratic or table".into(),
    })?;
    let unit = r.str_opt(&k("unit"))?.map(str::to_string);
    let deadband = r.f64_or(&k("deadband"), 0.0)?;
    let err = |e: CurveError| ConfigError::invalid(k(e.field), e.value, e.reason);
    match ty {
        "quadratic" => {
            let kf = r.f64_req(
                &k("k_forward"),
                "K in f = K n|n| for positive thrust, N/(rev/s)^2",
            )?;
            let kr = r.f64_req(
                &k("k_reverse"),
                "K in f = K n|n| for negative thrust, N/(rev/s)^2",
            )?;
            Curve::quadratic(kf, kr, deadband, unit).map_err(err)
        }
        "table" => {
            let thrust = r
                .doubles_opt(&k("thrust"))?
                .ok_or_else(|| ConfigError::Missing {
                    key: k("thrust"),
                    hint: "the table's thrust values in N, increasing".into(),
                })?;
            let command = r
                .doubles_opt(&k("command"))?
                .ok_or_else(|| ConfigError::Missing {
                    key: k("command"),
                    hint: "the command at each thrust value".into(),
                })?;
            Curve::table(thrust, command, deadband, unit).map_err(err)
        }
        other => Err(ConfigError::invalid(
            k("type"),
            format!("\"{other}\""),
            "is not a curve type; choose quadratic | table",
        )),
    }
}

/// A curve's parameters, under `curves.<name>.`.
fn curve_params(curve: &Curve) -> Vec<(&'static str, ParamValue)> {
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
        ],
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
        ],
    }
}
