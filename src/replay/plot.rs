//! `replay --plot`: what each method made of the dive, over time. One panel per configured DOF
//! (the desired wrench once, and each method's achieved wrench), then one panel per thruster
//! (each method's thrust), over the bag's time from its first message.

use std::path::Path;

use crate::config::Config;
use crate::plot::{time_series, Panel, PlotError, Series};

use super::Point;

/// Refuses a `--plot` path that names neither SVG nor PNG, before the bag is read.
pub fn check_target(path: &Path) -> Result<(), String> {
    PlotError::check_extension(path).map_err(|e| format!("--plot: {e}"))
}

/// The panels with their names (for `--panels`): per DOF `desired` and `<method> achieved`, per thruster `<method>`. `runs` are
/// the methods in the order replayed, each with its allocated wrenches; `t0_s` is the time that
/// becomes 0 on the x axis.
pub fn panels(runs: &[(&Config, &[Point])], t0_s: f64) -> Vec<(String, Panel)> {
    let Some(&(first, first_points)) = runs.first() else {
        return Vec::new();
    };
    let line = |label: String, points: &[Point], value: &dyn Fn(&Point) -> f64| Series {
        label,
        points: points.iter().map(|p| (p.time_s - t0_s, value(p))).collect(),
        dots: false,
        color: None,
    };
    let mut out = Vec::new();
    let mut keys: Vec<String> = Vec::new();
    for (i, dof) in first.dofs.iter().enumerate() {
        let mut series = vec![line("desired".into(), first_points, &|p| p.desired[i])];
        for &(config, points) in runs {
            series.push(line(
                format!("{} achieved", config.method.as_str()),
                points,
                &|p| p.achieved[i],
            ));
        }
        keys.push(dof.name().to_string());
        out.push(Panel {
            title: format!("{}: desired and achieved", dof.name()),
            y_label: format!("{} [{}]", dof.name(), dof.unit()),
            series,
        });
    }
    let measured = |c: &Config| {
        c.curves
            .values()
            .any(|c| matches!(c, crate::thruster::Curve::Measured { .. }))
    };
    if runs.iter().any(|&(c, _)| measured(c)) {
        keys.push("voltage".into());
        out.push(Panel {
            title: "supply voltage the curves are evaluated at".into(),
            y_label: "voltage [V]".into(),
            series: vec![line("voltage".into(), first_points, &|p| p.voltage)],
        });
        let mut series: Vec<Series> = runs
            .iter()
            .map(|&(config, points)| {
                line(config.method.as_str().to_string(), points, &|p| {
                    p.total_current
                })
            })
            .collect();
        if first.max_current > 0.0 {
            let budget = first.max_current;
            series.push(line("max_current".into(), first_points, &|_| budget));
        }
        keys.push("current".into());
        out.push(Panel {
            title: "total thruster current".into(),
            y_label: "current [A]".into(),
            series,
        });
    }
    for (j, thruster) in first.thrusters.iter().enumerate() {
        let series = runs
            .iter()
            .map(|&(config, points)| {
                line(config.method.as_str().to_string(), points, &|p| p.thrust[j])
            })
            .collect();
        keys.push(thruster.name.clone());
        out.push(Panel {
            title: if measured(first) {
                format!(
                    "thruster {} (limits: its measured curve's at the voltage)",
                    thruster.name
                )
            } else {
                format!(
                    "thruster {} (limits {} to {} N)",
                    thruster.name, thruster.min_thrust, thruster.max_thrust
                )
            },
            y_label: "thrust [N]".into(),
            series,
        });
    }
    keys.into_iter().zip(out).collect()
}

/// Draws [`panels`] to `path` (SVG or PNG by its extension), titled with the bag and vehicle.
pub fn draw(
    path: &Path,
    title: &str,
    runs: &[(&Config, &[Point])],
    t0_s: f64,
    only: &[String],
) -> Result<(), String> {
    let all = panels(runs, t0_s);
    if let Some(bad) = only.iter().find(|k| !all.iter().any(|(key, _)| key == *k)) {
        let valid: Vec<&str> = all.iter().map(|(k, _)| k.as_str()).collect();
        return Err(format!(
            "--panels: no panel `{bad}`; the panels are: {}",
            valid.join(", ")
        ));
    }
    let panels: Vec<Panel> = all
        .into_iter()
        .filter(|(k, _)| only.is_empty() || only.contains(k))
        .map(|(_, p)| p)
        .collect();
    time_series(
        path,
        title,
        "time since the bag's first message [s]",
        &panels,
    )
    .map_err(|e| format!("--plot: {e}"))
}
