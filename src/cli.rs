//! The offline commands: `thrust_allocator allocate`, `inspect`, `plot` (in [`plot`]),
//! `replay` and `docs` (in [`docs`]).
//!
//! They read the same params files as the node, so a vehicle file can be tried before ROS is
//! ever started.

use std::fmt::Write as _;
use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::alloc::{Allocator, Status};
use crate::config::{self, Config};
use crate::dof::Dof;
use crate::params::{self, ParamValue};

pub mod docs;
mod inspect;
pub mod plot;

pub use inspect::inspect;

/// Default node name, used to pick the params-file section.
pub const DEFAULT_NODE_NAME: &str = "thrust_allocator";

#[derive(Parser, Debug)]
#[command(
    name = "thrust_allocator",
    version,
    about = "Thrust allocation for ROVs (Garus): wrench in, per-thruster thrust out",
    long_about = "Thrust allocation for ROVs (Garus): wrench in, per-thruster thrust out.\n\n\
                  With no subcommand, or with --ros-args, it runs as a ROS 2 node:\n  \
                  thrust_allocator --ros-args --params-file params/ukwial.yaml"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Allocate one wrench offline and print thrust, command, achieved and unallocated wrench.
    Allocate(AllocateArgs),
    /// Print the configuration matrix, its rank and singular values, and the attainable range
    /// of each DOF.
    Inspect(InspectArgs),
    /// Draw the attainable set or the thruster layout (SVG or PNG, by the -o extension).
    Plot(plot::PlotArgs),
    /// Live terminal view of a running node: wrench desired / achieved / unallocated, thrust
    /// per thruster, status; keys switch the method and toggle thrusters (ROS 2, over DDS).
    Monitor(MonitorArgs),
    /// Run a recorded bag's WrenchStamped messages through one or more methods and compare.
    Replay(ReplayArgs),
    /// Generate documentation from the code (the parameter reference of docs/configuration.md).
    Docs(docs::DocsArgs),
}

#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// The bag: a rosbag2 directory (with metadata.yaml), or one .mcap or .db3 file.
    #[arg(value_name = "BAG")]
    pub bag: PathBuf,
    #[command(flatten)]
    pub files: FileArgs,
    /// Topic of the geometry_msgs/msg/WrenchStamped messages.
    #[arg(long, value_name = "TOPIC", default_value = "/wrench")]
    pub topic: String,
    /// Topic of sensor_msgs/msg/BatteryState messages: when the bag has it, its voltages move
    /// the supply voltage as the node's battery_state does (filtered, bad readings refused);
    /// else supply_voltage (or --voltage) holds throughout.
    #[arg(long, value_name = "TOPIC", default_value = "/battery_state")]
    pub battery_topic: String,
    /// Method to replay (repeatable, or comma-separated; each is an independent run):
    /// qp | wls | pseudoinverse | svd | walsh. Default: the file's method.
    #[arg(long = "method", value_name = "METHOD", value_delimiter = ',')]
    pub methods: Vec<String>,
    /// Override the file's saturation policy: clip | scale | redistribute.
    #[arg(long, value_name = "POLICY")]
    pub saturation: Option<String>,
    /// Write one JSON line per wrench and method (allocate --json's keys plus index, stamp,
    /// method).
    #[arg(long, value_name = "FILE")]
    pub jsonl: Option<PathBuf>,
    /// Write a new MCAP bag of each method's thrust_command, allocation_status and
    /// achieved_wrench beside the input: a directory (rosbag2), or a file ending in .mcap.
    #[arg(long, value_name = "OUT_BAG")]
    pub write: Option<PathBuf>,
    /// Draw desired vs achieved per DOF and thrust per thruster over time, one line per
    /// method (SVG or PNG, by the extension).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// The --plot panels to draw, comma separated: DOF names, `voltage`, `current`,
    /// thruster names (default: all).
    #[arg(long, value_name = "PANEL,...", value_delimiter = ',')]
    pub panels: Vec<String>,
}

/// How a command that ran ended: everything done, or part of the input unread (exit 1).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Done {
    Complete,
    /// The message says what was left out.
    Partial(String),
}

#[derive(Args, Debug, Clone)]
pub struct FileArgs {
    /// ROS 2 params file (repeatable; later files override earlier ones).
    #[arg(long = "params-file", value_name = "FILE", required = true)]
    pub params_file: Vec<PathBuf>,
    /// Node name whose section (or `/**`) is read from the params file.
    #[arg(long = "node-name", value_name = "NAME", default_value = DEFAULT_NODE_NAME)]
    pub node_name: String,
    /// Take the thruster geometry from this URDF (sets `urdf_file`; relative to the working
    /// directory); limits still come from the params file.
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<PathBuf>,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Supply voltage, V: sets `supply_voltage`, where measured thrust curves are evaluated
    /// (`plot attainable` takes several: one slice each).
    #[arg(long, value_name = "V", allow_hyphen_values = true)]
    pub voltage: Vec<f64>,
}

#[derive(Args, Debug)]
pub struct AllocateArgs {
    #[command(flatten)]
    pub files: FileArgs,
    /// Override the file's method: qp | wls | pseudoinverse | svd | walsh.
    #[arg(long, value_name = "METHOD")]
    pub method: Option<String>,
    /// Override the file's saturation policy: clip | scale | redistribute.
    #[arg(long, value_name = "POLICY")]
    pub saturation: Option<String>,
    /// Desired wrench, e.g. surge=300,sway=-50,yaw=10 (N, N·m); DOFs left out are 0.
    #[arg(long, value_name = "DOF=VALUE,...", allow_hyphen_values = true)]
    pub wrench: String,
}

#[derive(Args, Debug)]
pub struct InspectArgs {
    #[command(flatten)]
    pub files: FileArgs,
}

/// `monitor`: which node to watch, and how. Plain data: the monitor itself lives in
/// `ros::monitor` (feature `node`), which `main` hands these to.
#[derive(Args, Debug, Clone)]
pub struct MonitorArgs {
    /// Namespace of the node, e.g. /rov1.
    #[arg(long, value_name = "NS", default_value = "/")]
    pub namespace: String,
    /// Name of the node.
    #[arg(long = "node-name", value_name = "NAME", default_value = DEFAULT_NODE_NAME)]
    pub node_name: String,
    /// Print one snapshot and exit (with --json: as one JSON object) instead of the live view.
    #[arg(long)]
    pub once: bool,
    /// With --once: print the snapshot as one JSON object.
    #[arg(long, requires = "once")]
    pub json: bool,
    /// With --once: seconds to wait for the node's messages before giving up (exit 2).
    #[arg(long, value_name = "SECONDS", default_value_t = 5.0, requires = "once")]
    pub timeout: f64,
}

/// Runs a parsed command, writing its report to stdout. The error is the user-facing message.
pub fn run(cli: Cli) -> Result<Done, String> {
    let out = match cli.command {
        Command::Allocate(a) => allocate(&a)?,
        Command::Inspect(i) => inspect(&i)?,
        Command::Plot(p) => plot::run(&p)?,
        Command::Docs(d) => docs::run(&d)?,
        // `main` runs the monitor (it needs the ROS 2 layer, which this module must not import).
        Command::Monitor(_) => {
            return Err("monitor: run it through the thrust_allocator binary".into())
        }
        Command::Replay(r) => {
            let replayed = replay(&r)?;
            print!("{}", replayed.report);
            return Ok(match replayed.truncated {
                Some(t) => Done::Partial(format!("truncated bag: {t}")),
                None => Done::Complete,
            });
        }
    };
    print!("{out}");
    Ok(Done::Complete)
}

/// `replay`: one configuration per `--method` (the file's own without one), then the runs.
pub fn replay(args: &ReplayArgs) -> Result<crate::replay::Replayed, String> {
    if let Some(p) = &args.plot {
        crate::replay::plot::check_target(p)?;
    }
    let methods: Vec<Option<&String>> = if args.methods.is_empty() {
        vec![None]
    } else {
        args.methods.iter().map(Some).collect()
    };
    let mut configs: Vec<Config> = Vec::new();
    for m in methods {
        let c = load(
            &args.files,
            &[("method", m), ("saturation", args.saturation.as_ref())],
        )?;
        if configs.iter().any(|k| k.method == c.method) {
            return Err(format!("--method: {} is given twice", c.method));
        }
        configs.push(c);
    }
    let replayed = crate::replay::replay(&crate::replay::Options {
        bag: &args.bag,
        topic: &args.topic,
        battery_topic: &args.battery_topic,
        configs,
        json: args.files.json,
        jsonl: args.jsonl.clone(),
        write: args.write.clone(),
    })?;
    if let Some(p) = &args.plot {
        let file_name = |p: &std::path::Path| {
            p.file_name().map_or_else(
                || p.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            )
        };
        let vehicles: Vec<String> = args
            .files
            .params_file
            .iter()
            .map(|f| file_name(f))
            .collect();
        let title = format!(
            "replay of {} on {}",
            file_name(&args.bag),
            vehicles.join(" + ")
        );
        let runs: Vec<_> = replayed
            .runs
            .iter()
            .zip(&replayed.series)
            .map(|((c, _), points)| (c, points.as_slice()))
            .collect();
        let t0 = replayed.samples.first().map_or(0.0, |s| s.seconds());
        crate::replay::plot::draw(p, &title, &runs, t0, &args.panels)?;
    }
    Ok(replayed)
}

fn load(files: &FileArgs, overrides: &[(&str, Option<&String>)]) -> Result<Config, String> {
    let mut map = params::load_param_files(&files.params_file, &files.node_name, "/")
        .map_err(|e| e.to_string())?;
    let urdf = files
        .urdf
        .as_ref()
        .map(|p| p.to_string_lossy().into_owned());
    let overrides: Vec<(&str, Option<&String>)> = overrides
        .iter()
        .copied()
        .chain([("urdf_file", urdf.as_ref())])
        .collect();
    for (key, value) in &overrides {
        if let Some(v) = value {
            map.insert((*key).to_string(), ParamValue::String((*v).clone()));
        }
    }
    let voltage = match files.voltage.as_slice() {
        [] => None,
        [v] => Some(*v),
        more => {
            return Err(format!(
                "--voltage: given {} times; this command takes one supply voltage",
                more.len()
            ))
        }
    };
    if let Some(v) = voltage {
        map.insert("supply_voltage".into(), ParamValue::Double(v));
    }
    // Say where the error came from: a flag that overrides the file, or the file.
    let from = |e: config::ConfigError| {
        if let Some(key) = e.key().filter(|k| {
            overrides.iter().any(|(o, v)| o == k && v.is_some())
                || (*k == "supply_voltage" && voltage.is_some())
        }) {
            let flag = match key {
                "urdf_file" => "urdf",
                "supply_voltage" => "voltage",
                k => k,
            };
            return format!("--{flag}: {e}");
        }
        match files.params_file.as_slice() {
            [one] => format!("{}: {e}", one.display()),
            _ => e.to_string(),
        }
    };
    Config::from_params(&map).map_err(from)
}

/// Parses `surge=300,sway=-50,yaw=10` into a 6-DOF wrench, refusing DOFs the file does not
/// control.
pub fn parse_wrench(text: &str, controlled: &[Dof]) -> Result<[f64; 6], String> {
    let mut wrench = [0.0; 6];
    for (dof, v) in parse_dof_values("--wrench", text, controlled)? {
        wrench[dof.index()] = v;
    }
    Ok(wrench)
}

/// Parses `DOF=VALUE,...` for `flag` (e.g. `--wrench`, `--fix`) into the DOFs given, in the
/// order given, refusing DOFs the file does not control.
pub fn parse_dof_values(
    flag: &str,
    text: &str,
    controlled: &[Dof],
) -> Result<Vec<(Dof, f64)>, String> {
    let mut given = Vec::new();
    let mut seen = [false; 6];
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let Some((name, value)) = part.split_once('=') else {
            return Err(format!(
                "{flag}: `{part}` must be DOF=VALUE, e.g. surge=300"
            ));
        };
        let name = name.trim();
        let dof = Dof::parse(name).ok_or_else(|| {
            format!("{flag}: `{name}` is not a DOF; use surge, sway, heave, roll, pitch, yaw")
        })?;
        let v: f64 = value
            .trim()
            .parse()
            .map_err(|_| format!("{flag}: {name} = `{}` is not a number", value.trim()))?;
        if !v.is_finite() {
            return Err(format!("{flag}: {name} ({v}) must be a finite number"));
        }
        if seen[dof.index()] {
            return Err(format!("{flag}: {name} is given twice"));
        }
        if !controlled.contains(&dof) {
            let names: Vec<&str> = controlled.iter().map(|d| d.name()).collect();
            return Err(format!(
                "{flag}: {name} is not controlled by this vehicle file (dofs: {})",
                names.join(", ")
            ));
        }
        seen[dof.index()] = true;
        given.push((dof, v));
    }
    Ok(given)
}

/// `allocate`: the report as text (table or JSON).
pub fn allocate(args: &AllocateArgs) -> Result<String, String> {
    let config = load(
        &args.files,
        &[
            ("method", args.method.as_ref()),
            ("saturation", args.saturation.as_ref()),
        ],
    )?;
    let wrench = parse_wrench(&args.wrench, &config.dofs)?;
    let mut allocator = Allocator::new(&config).map_err(|e| e.to_string())?;
    let units = allocator.command_units().to_vec();
    allocator
        .allocate_wrench(&wrench, None)
        .map_err(|e| e.to_string())?;
    let commands = allocator.commands().to_vec();
    let a = allocator.currents().clone();
    let measured = allocator
        .curves_at()
        .iter()
        .any(|c| c.as_ref().is_some_and(|c| c.current(0.0).is_some()));
    let names: Vec<&str> = config.thrusters.iter().map(|t| t.name.as_str()).collect();
    let status_text = crate::replay::report::status_text(&allocator);

    if args.files.json {
        let v = crate::replay::report::allocation_json(&config, &mut allocator);
        return Ok(format!(
            "{}\n",
            serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?
        ));
    }

    let mut s = String::new();
    let used = if a.method_used != config.method {
        format!(" (output by {})", a.method_used)
    } else {
        String::new()
    };
    let _ = writeln!(
        s,
        "method: {}{used}   status: {}   iterations: {}",
        config.method,
        a.status.as_str(),
        a.iterations
    );
    if let Status::Fallback { .. } = &a.status {
        let _ = writeln!(s, "fallback: {status_text}");
    }
    if measured {
        let clamped = if allocator.voltage_clamped() {
            " (outside a curve's tables: the nearest table is used)"
        } else {
            ""
        };
        let budget = if config.max_current > 0.0 {
            format!(" of max_current {} A", config.max_current)
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "supply voltage: {} V{clamped}   total current: {:.2} A{budget}",
            allocator.voltage(),
            a.total_current
        );
    }
    if matches!(a.status, Status::CurrentLimited | Status::DeadBand) {
        let _ = writeln!(s, "{status_text}");
    }
    let _ = writeln!(s);
    let w = names.iter().map(|n| n.len()).max().unwrap_or(0).max(8);
    let current_head = if measured { "  current [A]" } else { "" };
    let _ = writeln!(
        s,
        "{:<w$} {:>12} {:>14}  {:<6}{current_head} saturated",
        "thruster", "thrust [N]", "command", "unit"
    );
    for (i, name) in names.iter().enumerate() {
        let (cmd, unit) = match config.curve_of(i) {
            Some(_) => (format!("{:.3}", shown(commands[i])), units[i].as_str()),
            None => ("-".to_string(), ""),
        };
        let state = if !config.thrusters[i].enabled {
            "disabled"
        } else if a.saturated[i] {
            "yes"
        } else {
            "no"
        };
        let current = if measured {
            format!("  {:>11.2}", a.current[i])
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "{:<w$} {:>12.3} {:>14}  {:<6}{current} {}",
            name,
            shown(a.thrust[i]),
            cmd,
            unit,
            state
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "{:<8} {:>12} {:>12} {:>12}  unit",
        "dof", "desired", "achieved", "unallocated"
    );
    for (i, d) in config.dofs.iter().enumerate() {
        let _ = writeln!(
            s,
            "{:<8} {:>12.3} {:>12.3} {:>12.3}  {}",
            d.name(),
            shown(a.desired[i]),
            shown(a.achieved[i]),
            shown(a.unallocated[i]),
            d.unit()
        );
    }
    Ok(s)
}

/// The attainable range of each DOF alone: see [`crate::alloc::attainable`] (kept here for the
/// callers of `cli::attainable_range`, e.g. the allocator benchmark).
pub use crate::alloc::attainable::attainable_range;

/// A value for a 3–4 decimal table: values that would print as "-0.000" print as 0.
pub(crate) fn shown(x: f64) -> f64 {
    if x.abs() < 5e-5 {
        0.0
    } else {
        x
    }
}
