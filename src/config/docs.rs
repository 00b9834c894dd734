//! Every parameter, documented once: its type, unit, default, meaning and whether the running
//! node may change it. The reference in docs/configuration.md (`thrust_allocator docs params`,
//! in `cli::docs`) and `ros2 param describe` are generated from these
//! lists, and the reader takes each default from here.

use std::fmt;

use crate::dof::Dof;
use crate::params::ParamValue;

/// A parameter's default: the value the reader takes when the key is absent, or, for a key
/// without one, what the table says instead ("required", "-").
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamDefault {
    /// No default value; the text says whether and when the key is needed.
    None(&'static str),
    Bool(bool),
    Int(i64),
    Double(f64),
    Str(&'static str),
    Strings(&'static [&'static str]),
    Ints(&'static [i64]),
}

impl ParamDefault {
    /// The default as a parameter value, read exactly as a given value would be.
    pub fn value(&self) -> Option<ParamValue> {
        match *self {
            ParamDefault::None(_) => None,
            ParamDefault::Bool(b) => Some(ParamValue::Bool(b)),
            ParamDefault::Int(i) => Some(ParamValue::Integer(i)),
            ParamDefault::Ints(v) => Some(ParamValue::IntegerArray(v.to_vec())),
            ParamDefault::Double(d) => Some(ParamValue::Double(d)),
            ParamDefault::Str(s) => Some(ParamValue::String(s.to_string())),
            ParamDefault::Strings(v) => Some(ParamValue::StringArray(
                v.iter().map(|s| s.to_string()).collect(),
            )),
        }
    }
}

/// As the parameter reference and `ros2 param describe` show it.
impl fmt::Display for ParamDefault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamDefault::None(text) => f.write_str(text),
            ParamDefault::Bool(b) => write!(f, "{b}"),
            ParamDefault::Int(i) => write!(f, "{i}"),
            ParamDefault::Ints(v) => {
                let items: Vec<String> = v.iter().map(i64::to_string).collect();
                write!(f, "[{}]", items.join(", "))
            }
            ParamDefault::Double(d) => write!(f, "{d:?}"),
            ParamDefault::Str("") => f.write_str("\"\""),
            ParamDefault::Str(s) => f.write_str(s),
            ParamDefault::Strings(v) => write!(f, "[{}]", v.join(", ")),
        }
    }
}

/// Largest accepted DOF priority. Priorities multiply the slack penalty; beyond this ratio the
/// weighted least-squares problem loses more precision than it gains in priority.
pub const MAX_DOF_PRIORITY: f64 = 1e4;
/// Plausibility bound of |min_thrust| and max_thrust, N: beyond it a value is a typo (or a unit
/// mix-up) that would overflow the matrix arithmetic (`config::MAX_THRUST`).
pub const THRUST_LIMIT: f64 = 1e7;
/// Accepted thruster weights: relative, and beyond this range the solvers lose precision.
pub const WEIGHT_RANGE: (f64, f64) = (1e-6, 1e6);

/// The closed interval a numeric parameter's descriptor publishes (`floating_point_range`,
/// step 0; an integer parameter's `integer_range`, step 1), so that rqt_reconfigure shows a slider and `ros2 param describe` the bounds. ROS
/// ranges are closed: an open end (`> 0`) is published as its closed bound and the validator,
/// whose rule the description states, refuses the end itself; a side without a bound is
/// `f64::MAX` (or `-f64::MAX`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamRange {
    pub from: f64,
    pub to: f64,
}

const fn range(from: f64, to: f64) -> Option<ParamRange> {
    Some(ParamRange { from, to })
}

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
    /// The default the reader uses, or why there is none.
    pub default: ParamDefault,
    /// What it means and what is valid.
    pub description: &'static str,
    /// Whether a running node refuses to change it (the geometry, which is the allocator layout,
    /// and what is applied once at start-up, such as the threads' scheduling).
    pub read_only: bool,
    /// The bounds of a numeric parameter, from the constants the validators use.
    pub range: Option<ParamRange>,
}

const fn doc(
    name: &'static str,
    ty: &'static str,
    unit: &'static str,
    default: ParamDefault,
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
        range: None,
    }
}

impl ParamDoc {
    const fn bounded(self, range: Option<ParamRange>) -> ParamDoc {
        ParamDoc { range, ..self }
    }
}

use ParamDefault::{Bool, Double, Int, Ints, None as NoDefault, Str, Strings};

pub const METHOD: ParamDoc = doc(
    "method",
    "string",
    "",
    Str("wls"),
    "allocation method: qp | wls | pseudoinverse | svd | walsh",
    false,
);
pub const DOFS: ParamDoc = doc(
    "dofs",
    "string array",
    "",
    Strings(&["surge", "sway", "heave", "roll", "pitch", "yaw"]),
    "controlled DOFs, any subset of surge, sway, heave, roll, pitch, yaw; the rows of T",
    true,
);
pub const THRUSTER_NAMES: ParamDoc = doc(
    "thruster_names",
    "string array",
    "",
    NoDefault("required without a URDF"),
    "thruster names, in output order; each has a thrusters.<name> block; with a URDF, the thruster joints to use, in this order (default: the joints the urdf.* rules find, sorted by name)",
    true,
);
pub const SATURATION: ParamDoc = doc(
    "saturation",
    "string",
    "",
    Str("redistribute"),
    "how pseudoinverse, svd and walsh respect limits: clip | scale | redistribute",
    false,
);
pub const DOF_PRIORITY: ParamDoc = doc("dof_priority.<dof>", "double", "", Double(1.0), "weight of this DOF's unallocated wrench in qp and wls (slack penalty 1e12 x priority x max weight); a larger value makes that axis give way last when saturated; (0, 1e4]", false).bounded(range(0.0, MAX_DOF_PRIORITY));
pub const SVD_FLOOR: ParamDoc = doc("svd_floor", "double", "", Double(1e-9), "svd: singular values below svd_floor x the largest are treated as zero (near-singular T); [0, 1)", false).bounded(range(0.0, 1.0));
pub const BODY_FRAME: ParamDoc = doc(
    "body_frame",
    "string",
    "",
    Str("base_link"),
    "node: frame_id a wrench must carry (an empty frame_id is accepted as this frame); with a URDF the default is urdf.control_frame",
    false,
);
pub const WRENCH_TIMEOUT: ParamDoc = doc(
    "wrench_timeout",
    "double",
    "s",
    Double(0.5),
    "node: watchdog; with no valid wrench for this long the node commands zero thrust; > 0",
    false,
)
.bounded(range(0.0, f64::MAX));
pub const WRENCH_MAX_AGE: ParamDoc = doc(
    "wrench_max_age",
    "double",
    "s",
    Double(0.02),
    "node: of the wrenches found waiting at once, each is allocated in order except one received longer ago than this, which is skipped and counted in skipped_count; the newest is always allocated; (0, wrench_timeout]",
    false,
)
.bounded(range(0.0, f64::MAX));
pub const PUBLISH_THRUSTER_TOPICS: ParamDoc = doc("publish_thruster_topics", "bool", "", Bool(false), "node: also publish thrusters/<name>/cmd_thrust (std_msgs/Float64, N), the gz-sim Thruster plugin convention", true);
pub const USE_SIM_TIME: ParamDoc = doc("use_sim_time", "bool", "", Bool(false), "node: stamp the node's own messages (diagnostics, idle and watchdog commands) with /clock (rosgraph_msgs/Clock) instead of the system clock, 0 until the first /clock; the watchdog and rate limits keep wall-clock time", false);

/// Highest SCHED_FIFO priority Linux grants (`sched_get_priority_max(SCHED_FIFO)`).
pub const MAX_REALTIME_PRIORITY: i64 = 99;
/// CPUs an affinity mask can name (glibc's `CPU_SETSIZE`).
pub const MAX_CPUS: i64 = 1024;
pub const REALTIME_PRIORITY: ParamDoc = doc("realtime_priority", "integer", "", Int(0), "node: run the node's threads (its loop and RustDDS's) under SCHED_FIFO at this priority, so that when woken they run ahead of ordinary processes; needs CAP_SYS_NICE or an rtprio limit (ulimit -r) at least this high, else a warning and ordinary scheduling (/diagnostics scheduling says which); 0 = off; [0, 99]", true).bounded(range(0.0, MAX_REALTIME_PRIORITY as f64));
pub const CPU_AFFINITY: ParamDoc = doc("cpu_affinity", "integer array", "", Ints(&[]), "node: the CPUs (numbered from 0) the node's threads may run on, e.g. [1] to keep them off a core that other work uses; CPUs this process may not use are a warning (none usable: no affinity); [] = any CPU; each in [0, 1023]", true);

pub const SUPPLY_VOLTAGE: ParamDoc = doc("supply_voltage", "double", "V", Double(16.0), "the supply voltage measured curves are evaluated at when no battery_state message says otherwise (a tether-powered vehicle; before the first good message); outside a curve's tables, the nearest table (with a warning); (0, 1000]", false).bounded(range(0.0, 1000.0));
pub const MAX_CURRENT: ParamDoc = doc("max_current", "double", "A", Double(0.0), "budget for the total current of the enabled thrusters (their measured curves' current at the commanded thrust and the voltage); every method keeps within it (qp: exactly, as a constraint; the others: the thrust scaled to it); needs a measured curve on every enabled thruster; 0 = off; >= 0", false).bounded(range(0.0, f64::MAX));
pub const DEADBAND_POLICY: ParamDoc = doc("deadband", "string", "", Str("ignore"), "a thrust inside a thruster's dead band: ignore (it gives 0 N, and the achieved wrench and status dead_band say so) | nullspace (it goes to 0 N and the other thrusters take its part along the null space of T, the wrench unchanged, with a hysteresis; where they cannot, as ignore)", false);
pub const BATTERY_TIMEOUT: ParamDoc = doc("battery_timeout", "double", "s", Double(5.0), "node: battery_state is stale after this long without a good message (diagnostics WARN; the last good voltage stays in use); > 0", false).bounded(range(0.0, f64::MAX));
pub const VOLTAGE_FILTER: ParamDoc = doc("voltage_filter", "double", "s", Double(2.0), "node: time constant of the first-order low-pass filter on the battery_state voltage, so that sag under load does not feed back into the thrust; 0 = unfiltered; >= 0", false).bounded(range(0.0, f64::MAX));

pub const URDF_FILE: ParamDoc = doc("urdf_file", "string", "", Str(""), "robot description (plain URDF) that gives the thruster geometry; a relative path is resolved against the params file that sets it (the working directory for -p and --urdf); \"\" = the thrusters.<name> mountings", true);
pub const USE_ROBOT_DESCRIPTION: ParamDoc = doc("use_robot_description", "bool", "", Bool(false), "node: the geometry comes from the robot_description topic (std_msgs/String, transient_local, as robot_state_publisher publishes it); zero thrust until it arrives; not with urdf_file", true);
pub const URDF_CONTROL_FRAME: ParamDoc = doc("urdf.control_frame", "string", "", Str("base_link"), "URDF: the link the wrench and its moments are about (need not be the root); body_frame defaults to it and, if given, must name the same frame", true);
pub const URDF_USE_GZ_PLUGIN: ParamDoc = doc("urdf.use_gz_plugin", "bool", "", Bool(true), "URDF: the <joint_name>s of every <gazebo><plugin> whose name contains systems::Thruster are thrusters", true);
pub const URDF_THRUSTER_PREFIX: ParamDoc = doc("urdf.thruster_prefix", "string", "", Str(""), "URDF: every joint whose name starts with this is a thruster (with the plugin rule: the union); \"\" = off", true);

/// Top-level parameters. `dof_priority.<dof>` stands for one key per DOF.
pub const PARAMETERS: &[ParamDoc] = &[
    METHOD,
    DOFS,
    THRUSTER_NAMES,
    URDF_FILE,
    USE_ROBOT_DESCRIPTION,
    URDF_CONTROL_FRAME,
    URDF_USE_GZ_PLUGIN,
    URDF_THRUSTER_PREFIX,
    SATURATION,
    DOF_PRIORITY,
    SVD_FLOOR,
    BODY_FRAME,
    WRENCH_TIMEOUT,
    WRENCH_MAX_AGE,
    PUBLISH_THRUSTER_TOPICS,
    USE_SIM_TIME,
    REALTIME_PRIORITY,
    CPU_AFFINITY,
    SUPPLY_VOLTAGE,
    MAX_CURRENT,
    DEADBAND_POLICY,
    BATTERY_TIMEOUT,
    VOLTAGE_FILTER,
];

pub const POSITION: ParamDoc = doc(
    "position",
    "double array",
    "m",
    NoDefault("required (or the planar keys, or effectiveness)"),
    "[x, y, z] of the thruster in the body frame, from the centre of gravity; with a URDF the joint gives the mounting, and this key (or any other mounting key) is an error",
    true,
);
pub const DIRECTION: ParamDoc = doc(
    "direction",
    "double array",
    "",
    NoDefault("required with position"),
    "[x, y, z] thrust axis for positive thrust; normalised on load",
    true,
);
pub const ALPHA_DEG: ParamDoc = doc(
    "alpha_deg",
    "double",
    "deg",
    NoDefault("-"),
    "planar form (paper): angle from the x (roll) axis to the thrust axis, about z",
    true,
);
pub const DISTANCE: ParamDoc = doc(
    "distance",
    "double",
    "m",
    NoDefault("-"),
    "planar form: distance d from the centre of gravity in the x-y plane",
    true,
);
pub const PHI_DEG: ParamDoc = doc("phi_deg", "double", "deg", NoDefault("-"), "planar form: angle from the x axis to the line from the centre of gravity to the thruster, about z", true);
pub const Z: ParamDoc = doc(
    "z",
    "double",
    "m",
    Double(0.0),
    "planar form: height of the thruster on the z axis",
    true,
);
pub const EFFECTIVENESS: ParamDoc = doc("effectiveness", "double array", "N, N·m per N", NoDefault("-"), "the column of T given directly, [Fx, Fy, Fz, Mx, My, Mz] per newton of thrust (a vehicle specified by its matrix)", true);
pub const MIN_THRUST: ParamDoc = doc(
    "min_thrust",
    "double",
    "N",
    NoDefault("required (measured curve: its widest)"),
    "most negative thrust (reverse); <= 0; with a measured curve, the limit at a voltage is the curve's there, narrowed (never widened) by this",
    false,
)
.bounded(range(-THRUST_LIMIT, 0.0));
pub const MAX_THRUST: ParamDoc = doc(
    "max_thrust",
    "double",
    "N",
    NoDefault("required (measured curve: its widest)"),
    "largest positive thrust; >= 0 and > min_thrust; with a measured curve, the limit at a voltage is the curve's there, narrowed (never widened) by this",
    false,
)
.bounded(range(0.0, THRUST_LIMIT));
pub const WEIGHT: ParamDoc = doc(
    "weight",
    "double",
    "",
    Double(1.0),
    "diagonal entry of H in f'Hf: a larger weight makes this thruster work less; > 0",
    false,
)
.bounded(range(WEIGHT_RANGE.0, WEIGHT_RANGE.1));
pub const ENABLED: ParamDoc = doc(
    "enabled",
    "bool",
    "",
    Bool(true),
    "false = faulted: the allocator is rebuilt without it and it gets 0 N",
    false,
);
pub const MAX_RATE: ParamDoc = doc("max_rate", "double", "N/s", Double(0.0), "largest change of thrust per second (qp, wls and the saturation policies, when dt is known); 0 = no rate limit", false).bounded(range(0.0, f64::MAX));
pub const CURVE: ParamDoc = doc("curve", "string", "", Str(""), "name of a curves.<curve> block mapping thrust to a command; \"\" = none (command = thrust in N)", false);

/// Per-thruster parameters, `thrusters.<name>.<key>`.
pub const THRUSTER_PARAMETERS: &[ParamDoc] = &[
    POSITION,
    DIRECTION,
    ALPHA_DEG,
    DISTANCE,
    PHI_DEG,
    Z,
    EFFECTIVENESS,
    MIN_THRUST,
    MAX_THRUST,
    WEIGHT,
    ENABLED,
    MAX_RATE,
    CURVE,
];

/// `thruster_defaults.<key>`: the same keys as [`THRUSTER_PARAMETERS`]' limits and settings,
/// applied to every thruster whose `thrusters.<name>` block does not give the key.
pub const THRUSTER_DEFAULT_PARAMETERS: &[ParamDoc] = &[
    thruster_default(MIN_THRUST),
    thruster_default(MAX_THRUST),
    thruster_default(WEIGHT),
    thruster_default(MAX_RATE),
    thruster_default(CURVE),
    thruster_default(ENABLED),
];

const fn thruster_default(d: ParamDoc) -> ParamDoc {
    ParamDoc {
        default: NoDefault("-"),
        description: "for every thruster whose thrusters.<name> block does not give this key; same unit and range as there",
        ..d
    }
}

pub const CURVE_TYPE: ParamDoc = doc(
    "type",
    "string",
    "",
    NoDefault("required"),
    "quadratic (f = K n|n|, to revolutions) | table (monotone lookup, thrust to command) | measured (tables of command, force and current at supply voltages)",
    false,
);
pub const K_FORWARD: ParamDoc = doc(
    "k_forward",
    "double",
    "N/(rev/s)^2",
    NoDefault("required for quadratic"),
    "K for positive thrust; > 0",
    false,
)
.bounded(range(0.0, f64::MAX));
pub const K_REVERSE: ParamDoc = doc(
    "k_reverse",
    "double",
    "N/(rev/s)^2",
    NoDefault("required for quadratic"),
    "K for negative thrust; > 0",
    false,
)
.bounded(range(0.0, f64::MAX));
pub const TABLE_THRUST: ParamDoc = doc(
    "thrust",
    "double array",
    "N",
    NoDefault("required for table"),
    "table abscissae, strictly increasing",
    false,
);
pub const TABLE_COMMAND: ParamDoc = doc(
    "command",
    "double array",
    "table unit",
    NoDefault("required for table"),
    "command at each thrust, monotone; interpolated linearly",
    false,
);
/// The unit's default depends on the curve type; [`crate::thruster::Curve`] fills it in.
pub const UNIT: ParamDoc = doc(
    "unit",
    "string",
    "",
    NoDefault("us (table), rev/s (quadratic)"),
    "unit of the command, shown in outputs",
    false,
);
pub const DEADBAND: ParamDoc = doc(
    "deadband",
    "double",
    "N",
    Double(0.0),
    "quadratic, table: |thrust| up to this gives the command at 0 N (neutral) and the thruster gives 0 N; >= 0 (a measured curve's dead band is its rows of zero force)",
    false,
)
.bounded(range(0.0, f64::MAX));
pub const FORCE_UNIT: ParamDoc = doc("force_unit", "string", "", Str("N"), "measured: unit of the inline tables' force, N | kgf (a CSV file's header names its own: force_kgf or force_n)", false);
pub const TABLE_VOLTAGE: ParamDoc = doc("tables.<table>.voltage", "double", "V", NoDefault("required for measured"), "measured: the supply voltage this table was measured at; between two tables force and current interpolate linearly in voltage", false).bounded(range(0.0, 1000.0));
pub const TABLE_FILE: ParamDoc = doc("tables.<table>.file", "string", "", Str(""), "measured: CSV file of the table (columns pwm_us or command, force_kgf or force_n, current_a; a relative path is resolved against the params file that sets it); \"\" = inline rows", false);
pub const TABLE_ROW_COMMAND: ParamDoc = doc(
    "tables.<table>.command",
    "double array",
    "curve unit",
    NoDefault("inline tables"),
    "measured, inline: the command of each row (e.g. ESC pulse width)",
    false,
);
pub const TABLE_ROW_FORCE: ParamDoc = doc(
    "tables.<table>.force",
    "double array",
    "force_unit",
    NoDefault("inline tables"),
    "measured, inline: the thrust of each row; made non-decreasing by pool-adjacent-violators",
    false,
);
pub const TABLE_ROW_CURRENT: ParamDoc = doc(
    "tables.<table>.current",
    "double array",
    "A",
    NoDefault("inline tables"),
    "measured, inline: the current one thruster draws at each row; >= 0",
    false,
);

/// Thrust-curve parameters, `curves.<curve>.<key>`.
pub const CURVE_PARAMETERS: &[ParamDoc] = &[
    CURVE_TYPE,
    K_FORWARD,
    K_REVERSE,
    TABLE_THRUST,
    TABLE_COMMAND,
    UNIT,
    DEADBAND,
    FORCE_UNIT,
    TABLE_VOLTAGE,
    TABLE_FILE,
    TABLE_ROW_COMMAND,
    TABLE_ROW_FORCE,
    TABLE_ROW_CURRENT,
];

/// Describes a flat parameter name, matching `thrusters.<name>.*`, `thruster_defaults.*`,
/// `curves.<curve>.*` and `dof_priority.*`.
pub fn describe(key: &str) -> Option<ParamDoc> {
    if let Some(rest) = key.strip_prefix("thrusters.") {
        let (_, field) = rest.rsplit_once('.')?;
        return THRUSTER_PARAMETERS
            .iter()
            .find(|d| d.name == field)
            .copied();
    }
    if let Some(field) = key.strip_prefix("thruster_defaults.") {
        return THRUSTER_DEFAULT_PARAMETERS
            .iter()
            .find(|d| d.name == field)
            .copied();
    }
    if let Some(rest) = key.strip_prefix("curves.") {
        let (_, field) = rest.split_once('.')?;
        if let Some(table_field) = field.strip_prefix("tables.") {
            let (_, f) = table_field.rsplit_once('.')?;
            return CURVE_PARAMETERS
                .iter()
                .find(|d| d.name.strip_prefix("tables.<table>.") == Some(f))
                .copied();
        }
        return CURVE_PARAMETERS.iter().find(|d| d.name == field).copied();
    }
    if let Some(dof) = key.strip_prefix("dof_priority.") {
        Dof::parse(dof)?;
        return Some(DOF_PRIORITY);
    }
    PARAMETERS.iter().find(|d| d.name == key).copied()
}
