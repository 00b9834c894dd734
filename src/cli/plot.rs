//! `thrust_allocator plot attainable` and `thrust_allocator plot thrusters`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use serde_json::{json, Map, Value};

use super::{load, parse_dof_values, parse_wrench, FileArgs};
use crate::alloc::attainable::attainable_slice;
use crate::alloc::Allocator;
use crate::config::Config;
use crate::dof::Dof;
use crate::geometry::Mounting;
use crate::plot::{self, AttainablePlot, ThrusterMark};

#[derive(Args, Debug)]
pub struct PlotArgs {
    #[command(subcommand)]
    pub what: PlotCommand,
}

#[derive(Subcommand, Debug)]
pub enum PlotCommand {
    /// The exact 2-D slice of the attainable wrench set for two DOFs (the others held), with
    /// an optional request and what each method achieves.
    Attainable(AttainableArgs),
    /// The thruster layout: top (x-y) and side (x-z) views with positions, directions, names.
    Thrusters(ThrustersArgs),
}

#[derive(Args, Debug)]
pub struct AttainableArgs {
    #[command(flatten)]
    pub files: FileArgs,
    /// DOF on the horizontal axis (surge, sway, heave, roll, pitch, yaw).
    #[arg(long, value_name = "DOF")]
    pub x: String,
    /// DOF on the vertical axis.
    #[arg(long, value_name = "DOF")]
    pub y: String,
    /// Values of the other DOFs, e.g. sway=0,heave=20 (N, N·m). A DOF left out takes its
    /// --wrench value, else 0.
    #[arg(long, value_name = "DOF=VALUE,...", allow_hyphen_values = true)]
    pub fix: Option<String>,
    /// A desired wrench to draw, e.g. surge=300,yaw=40, with each method's achieved wrench.
    #[arg(long, value_name = "DOF=VALUE,...", allow_hyphen_values = true)]
    pub wrench: Option<String>,
    /// Methods to allocate --wrench with, comma separated (default: the file's method).
    #[arg(long, value_name = "METHOD,...")]
    pub method: Option<String>,
    /// Override the file's saturation policy for every method: clip | scale | redistribute.
    #[arg(long, value_name = "POLICY")]
    pub saturation: Option<String>,
    /// Output picture: .svg or .png.
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    pub output: PathBuf,
}

#[derive(Args, Debug)]
pub struct ThrustersArgs {
    #[command(flatten)]
    pub files: FileArgs,
    /// Draw the measured thrust curves instead of the layout: force and current against the
    /// command for each table, the data points and the fitted (monotone) curve; with
    /// --voltage (repeatable), the curves interpolated at those voltages instead.
    #[arg(long)]
    pub curves: bool,
    /// Output picture: .svg or .png.
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    pub output: PathBuf,
}

/// Runs a plot command; the report (text or JSON) is returned for stdout.
pub fn run(args: &PlotArgs) -> Result<String, String> {
    match &args.what {
        PlotCommand::Attainable(a) => attainable(a),
        PlotCommand::Thrusters(t) => thrusters(t),
    }
}

fn parse_axis(flag: &str, text: &str) -> Result<Dof, String> {
    Dof::parse(text.trim()).ok_or_else(|| {
        format!("{flag}: `{text}` is not a DOF; use surge, sway, heave, roll, pitch, yaw")
    })
}

/// The vehicle as named in titles: the params files' names (and the URDF's).
fn vehicle_name(files: &FileArgs) -> String {
    let name = |p: &Path| {
        p.file_name().map_or_else(
            || p.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    };
    let mut s: Vec<String> = files.params_file.iter().map(|p| name(p)).collect();
    if let Some(u) = &files.urdf {
        s.push(name(u));
    }
    s.join(" + ")
}

fn axis_label(d: Dof) -> String {
    format!("{} [{}]", d.name(), d.unit())
}

/// `plot attainable`.
pub fn attainable(args: &AttainableArgs) -> Result<String, String> {
    plot::PlotError::check_extension(&args.output).map_err(|e| format!("-o: {e}"))?;
    let x = parse_axis("--x", &args.x)?;
    let y = parse_axis("--y", &args.y)?;
    if x == y {
        return Err(format!("--x and --y are both {x}; pick two different DOFs"));
    }
    // Several --voltage: the slice at each (the first is the main one, with the methods).
    let voltages = args.files.voltage.clone();
    let mut files = args.files.clone();
    files.voltage = voltages.first().map(|&v| vec![v]).unwrap_or_default();
    let args = &AttainableArgs {
        files,
        x: args.x.clone(),
        y: args.y.clone(),
        fix: args.fix.clone(),
        wrench: args.wrench.clone(),
        method: args.method.clone(),
        saturation: args.saturation.clone(),
        output: args.output.clone(),
    };
    let config = load(&args.files, &[("saturation", args.saturation.as_ref())])?;
    let controlled = |flag: &str, d: Dof| {
        if config.dofs.contains(&d) {
            Ok(())
        } else {
            let names: Vec<&str> = config.dofs.iter().map(|d| d.name()).collect();
            Err(format!(
                "{flag}: {d} is not controlled by this vehicle file (dofs: {})",
                names.join(", ")
            ))
        }
    };
    controlled("--x", x)?;
    controlled("--y", y)?;
    let fix = match &args.fix {
        Some(text) => parse_dof_values("--fix", text, &config.dofs)?,
        None => Vec::new(),
    };
    if let Some((d, _)) = fix.iter().find(|(d, _)| *d == x || *d == y) {
        return Err(format!(
            "--fix: {d} is an axis of the plot (--x {x}, --y {y}); only the other DOFs are held"
        ));
    }
    let wrench = match &args.wrench {
        Some(text) => Some(parse_wrench(text, &config.dofs)?),
        None => None,
    };
    // Held DOFs: --fix, else the request's value (so the slice is the one the request lies
    // in), else 0.
    let held: Vec<(Dof, f64)> = config
        .dofs
        .iter()
        .filter(|&&d| d != x && d != y)
        .map(|&d| {
            let v = fix
                .iter()
                .find(|(f, _)| *f == d)
                .map(|&(_, v)| v)
                .or(wrench.map(|w| w[d.index()]))
                .unwrap_or(0.0);
            (d, v)
        })
        .collect();
    // An empty slice comes from the held values: name the flag they came from.
    let slice = attainable_slice(&config, x, y, &held).map_err(|e| match e {
        crate::alloc::attainable::SliceError::Empty { .. } if args.fix.is_some() => {
            format!("--fix: {e}")
        }
        crate::alloc::attainable::SliceError::Empty { .. } if args.wrench.is_some() => {
            format!("--wrench (its values hold the DOFs --fix leaves out): {e}")
        }
        other => other.to_string(),
    })?;

    let mut more = Vec::new();
    for &v in voltages.iter().skip(1) {
        let mut files = args.files.clone();
        files.voltage = vec![v];
        let c = load(&files, &[("saturation", args.saturation.as_ref())])?;
        let s = attainable_slice(&c, x, y, &held).map_err(|e| format!("--voltage {v}: {e}"))?;
        more.push((v, s.vertices));
    }
    let at = |v: f64| format!("attainable at {} V", crate::params::fmt_num(v));

    let methods: Vec<String> = match &args.method {
        Some(list) => list
            .split(',')
            .map(str::trim)
            .filter(|m| !m.is_empty())
            .map(str::to_string)
            .collect(),
        None => vec![config.method.as_str().to_string()],
    };
    if methods.is_empty() {
        return Err("--method: give at least one method, e.g. wls,pseudoinverse".into());
    }
    let mut achieved = Vec::new();
    let mut achieved_json = Map::new();
    if let Some(w) = wrench {
        for m in &methods {
            let c = load(
                &args.files,
                &[
                    ("method", Some(m)),
                    ("saturation", args.saturation.as_ref()),
                ],
            )?;
            let point = achieved_point(&c, &w, x, y)?;
            achieved_json.insert(m.clone(), json!(point));
            achieved.push((m.clone(), point));
        }
    }
    let desired = wrench.map(|w| [w[x.index()], w[y.index()]]);
    let held_text: Vec<String> = held
        .iter()
        .map(|(d, v)| format!("{d}={} {}", crate::params::fmt_num(*v), d.unit()))
        .collect();
    let title = format!(
        "{}: attainable {x}-{y}{}",
        vehicle_name(&args.files),
        if held_text.is_empty() {
            String::new()
        } else {
            format!(", held {}", held_text.join(", "))
        }
    );
    plot::attainable(
        &args.output,
        &AttainablePlot {
            title,
            x_label: axis_label(x),
            y_label: axis_label(y),
            vertices: slice.vertices.clone(),
            label: voltages.first().map_or(String::new(), |&v| at(v)),
            more: more.iter().map(|(v, s)| (at(*v), s.clone())).collect(),
            desired,
            achieved,
        },
    )
    .map_err(|e| e.to_string())?;

    if args.files.json {
        let mut held_json = Map::new();
        for (d, v) in &held {
            held_json.insert(d.name().into(), json!(v));
        }
        let v = json!({
            "output": args.output.display().to_string(),
            "x": x.name(),
            "y": y.name(),
            "held": held_json,
            "vertices": slice.vertices,
            "supply_voltage": config.supply_voltage,
            "slices": more.iter().map(|(v, s)| json!({"supply_voltage": v, "vertices": s})).collect::<Vec<_>>(),
            "lps": slice.lps,
            "desired": desired,
            "achieved": Value::Object(achieved_json),
        });
        return Ok(format!(
            "{}\n",
            serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?
        ));
    }
    let mut s = String::new();
    for (v, vertices) in &more {
        let _ = writeln!(s, "slice at {v} V: {} vertices", vertices.len());
    }
    let _ = writeln!(
        s,
        "wrote {}: {x}-{y} slice with {} vertices ({} LPs){}",
        args.output.display(),
        slice.vertices.len(),
        slice.lps,
        if held_text.is_empty() {
            String::new()
        } else {
            format!(", held {}", held_text.join(", "))
        }
    );
    Ok(s)
}

/// What `config`'s method achieves for `wrench`, in the plot's DOFs.
fn achieved_point(config: &Config, wrench: &[f64; 6], x: Dof, y: Dof) -> Result<[f64; 2], String> {
    let mut allocator = Allocator::new(config).map_err(|e| e.to_string())?;
    let a = allocator
        .allocate_wrench(wrench, None)
        .map_err(|e| e.to_string())?;
    let row = |d: Dof| config.dofs.iter().position(|&c| c == d).unwrap_or(0);
    Ok([a.achieved[row(x)], a.achieved[row(y)]])
}

/// Position and unit direction of a mounting, if it has a position.
fn mounting_pose(m: &Mounting) -> Option<([f64; 3], [f64; 3])> {
    let c = m.column();
    let u = [c[0], c[1], c[2]];
    match m {
        Mounting::Vector { position, .. } => Some((*position, u)),
        Mounting::Planar {
            distance,
            phi_deg,
            z,
            ..
        } => {
            let phi = phi_deg.to_radians();
            Some(([distance * phi.cos(), distance * phi.sin(), *z], u))
        }
        Mounting::Effectiveness(_) => None,
    }
}

/// `plot thrusters`.
pub fn thrusters(args: &ThrustersArgs) -> Result<String, String> {
    plot::PlotError::check_extension(&args.output).map_err(|e| format!("-o: {e}"))?;
    if args.curves {
        // --voltage here picks the voltages to draw the curves at.
        let mut files = args.files.clone();
        files.voltage.clear();
        return curves(args, &load(&files, &[])?);
    }
    let config = load(&args.files, &[])?;
    let mut marks = Vec::new();
    for t in &config.thrusters {
        let Some((position, direction)) = mounting_pose(&t.mounting) else {
            return Err(format!(
                "thrusters.{}: given as an effectiveness column, with no position to draw; plot thrusters needs position and direction (or the planar form)",
                t.name
            ));
        };
        marks.push(ThrusterMark {
            name: t.name.clone(),
            position,
            direction,
            enabled: t.enabled,
        });
    }
    let frame = if config.node.body_frame.is_empty() {
        "the body frame".to_string()
    } else {
        format!("body frame {}", config.node.body_frame)
    };
    let frame = match &config.urdf {
        Some(u) => format!("URDF control frame {}", u.control_frame),
        None => frame,
    };
    let note = format!(
        "{frame}, right-handed, origin at the centre of gravity; REP 103 base_link: x forward, y left, z up \
         (an FRD file, y starboard, z down, is drawn in its own axes: seen from below and from port)"
    );
    let title = format!(
        "{}: thruster layout ({} thrusters)",
        vehicle_name(&args.files),
        marks.len()
    );
    plot::thrusters(&args.output, &title, &note, &marks).map_err(|e| e.to_string())?;
    if args.files.json {
        let list: Vec<Value> = marks
            .iter()
            .map(|m| json!({"name": m.name, "position": m.position, "direction": m.direction, "enabled": m.enabled}))
            .collect();
        let v = json!({"output": args.output.display().to_string(), "thrusters": list});
        return Ok(format!(
            "{}\n",
            serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?
        ));
    }
    Ok(format!(
        "wrote {}: {} thrusters, top and side views\n",
        args.output.display(),
        marks.len()
    ))
}

/// `plot thrusters --curves`: every measured curve's tables, force and current against the
/// command.
fn curves(args: &ThrustersArgs, config: &Config) -> Result<String, String> {
    use crate::plot::{time_series, Panel, Series};
    use crate::thruster::Curve;
    let measured: Vec<(&String, &crate::thruster::Measured, &str)> = config
        .curves
        .iter()
        .filter_map(|(name, c)| match c {
            Curve::Measured { curve, unit, .. } => Some((name, curve.as_ref(), unit.as_str())),
            _ => None,
        })
        .collect();
    let Some(&(_, _, unit)) = measured.first() else {
        return Err(
            "--curves: this vehicle has no measured curve (curves.<curve>.type: measured)".into(),
        );
    };
    let mut force = Vec::new();
    let mut current = Vec::new();
    let mut colour = 0;
    for (name, curve, _) in &measured {
        let prefix = if measured.len() > 1 {
            format!("{name} ")
        } else {
            String::new()
        };
        for &v in &args.files.voltage {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("--voltage {v}: must be a voltage above 0 V"));
            }
            let at = curve.at(v);
            let rows: Vec<(f64, f64, f64)> = at.rows().collect();
            let clamped = if at.clamped() { " (nearest table)" } else { "" };
            let label = format!("{prefix}{} V{clamped}", crate::params::fmt_num(v));
            force.push(Series {
                label: label.clone(),
                points: rows.iter().map(|r| (r.0, r.1)).collect(),
                dots: false,
                color: Some(colour),
            });
            current.push(Series {
                label,
                points: rows.iter().map(|r| (r.0, r.2)).collect(),
                dots: false,
                color: Some(colour),
            });
            colour += 1;
        }
        if !args.files.voltage.is_empty() {
            continue;
        }
        for t in &curve.tables {
            let v = crate::params::fmt_num(t.voltage);
            let pts = |ys: &[f64]| {
                t.command
                    .iter()
                    .copied()
                    .zip(ys.iter().copied())
                    .collect::<Vec<_>>()
            };
            let series = |label: String, ys: &[f64], dots: bool| Series {
                label,
                points: pts(ys),
                dots,
                color: Some(colour),
            };
            force.push(series(format!("{prefix}{v} V data"), &t.raw_force, true));
            force.push(series(format!("{prefix}{v} V fitted"), &t.force, false));
            current.push(series(format!("{prefix}{v} V data"), &t.current, true));
            current.push(series(format!("{prefix}{v} V"), &t.current, false));
            colour += 1;
        }
    }
    let x_label = format!("command [{unit}]");
    let panels = [
        Panel {
            title: if args.files.voltage.is_empty() {
                "thrust (data: dots; monotone fit: line)".into()
            } else {
                "thrust (the tables interpolated at each voltage)".into()
            },
            y_label: "thrust [N]".into(),
            series: force,
        },
        Panel {
            title: "current of one thruster".into(),
            y_label: "current [A]".into(),
            series: current,
        },
    ];
    let title = format!("{}: measured thrust curves", vehicle_name(&args.files));
    time_series(&args.output, &title, &x_label, &panels).map_err(|e| e.to_string())?;
    let tables: usize = measured.iter().map(|(_, c, _)| c.tables.len()).sum();
    if args.files.json {
        let list: Vec<Value> = measured
            .iter()
            .map(|(name, c, _)| json!({"curve": name, "voltages": c.tables.iter().map(|t| t.voltage).collect::<Vec<_>>()}))
            .collect();
        let v = json!({"output": args.output.display().to_string(), "curves": list});
        return Ok(format!(
            "{}\n",
            serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?
        ));
    }
    let drawn = if args.files.voltage.is_empty() {
        format!("{tables} tables")
    } else {
        format!("at {} voltages", args.files.voltage.len())
    };
    Ok(format!(
        "wrote {}: {} measured curve(s), {drawn}, force and current against the command\n",
        args.output.display(),
        measured.len()
    ))
}
