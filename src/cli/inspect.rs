//! `thrust_allocator inspect`: the configuration matrix with its rank, singular values and
//! condition number, the Walsh structure, the URDF's thrusters, each thruster's limits, dead
//! band and largest current at the supply voltage, and the attainable range of each DOF.

use std::fmt::Write as _;

use serde_json::{json, Map, Value};

use super::{attainable_range, load, shown, InspectArgs};
use crate::alloc::walsh::{walsh_matrix, walsh_structure, WalshStructure};
use crate::config::{self, Config};

/// The Walsh groups for `inspect --json`: per group its order n, its thrusters in Walsh-column
/// order, and per DOF the row of Wₙ used and the signed qᵢ.
fn walsh_json(w: &WalshStructure, config: &Config, names: &[&str]) -> Value {
    json!(w
        .groups
        .iter()
        .map(|g| json!({
            "order": g.order,
            "thrusters": g.thrusters.iter().map(|&j| names[j]).collect::<Vec<_>>(),
            "dofs": g.dofs.iter().zip(&g.walsh_rows).zip(&g.q).map(|((&i, &r), &q)| json!({
                "dof": config.dofs[i].name(),
                "walsh_row": r,
                "q": q,
            })).collect::<Vec<_>>(),
        }))
        .collect::<Vec<_>>())
}

/// The Walsh groups for `inspect`: per group the thrusters in Walsh-column order, then each
/// DOF as `q × w_r` with the row's signs.
fn walsh_text(s: &mut String, w: &WalshStructure, config: &Config, names: &[&str]) {
    for g in &w.groups {
        let thrusters: Vec<&str> = g.thrusters.iter().map(|&j| names[j]).collect();
        let _ = writeln!(s, "  W{} on {{{}}}:", g.order, thrusters.join(", "));
        let wn = walsh_matrix(g.order);
        for ((&i, &r), &q) in g.dofs.iter().zip(&g.walsh_rows).zip(&g.q) {
            let signs: Vec<&str> = wn[r]
                .iter()
                .map(|&x| if x > 0 { "+" } else { "-" })
                .collect();
            let _ = writeln!(
                s,
                "    {:<6} = {:>9.4} x row {} [{}]",
                config.dofs[i].name(),
                shown(q),
                r,
                signs.join(" ")
            );
        }
        let unused: Vec<String> = (0..g.order)
            .filter(|r| !g.walsh_rows.contains(r))
            .map(|r| r.to_string())
            .collect();
        if !unused.is_empty() {
            let _ = writeln!(s, "    null space: row {}", unused.join(", "));
        }
    }
}

/// `inspect`: the report as text (tables or JSON).
pub fn inspect(args: &InspectArgs) -> Result<String, String> {
    let config = load(&args.files, &[])?;
    let full = config.full_matrix();
    let t = config.allocation_matrix();
    let analysis = config.controllability();
    let enabled = config.enabled_indices();
    let names: Vec<&str> = enabled
        .iter()
        .map(|&i| config.thrusters[i].name.as_str())
        .collect();
    let weights: Vec<f64> = enabled
        .iter()
        .map(|&i| config.thrusters[i].weight)
        .collect();
    let walsh = walsh_structure(&t, &config.dofs, &names, &weights);
    let ranges = attainable_range(&config)?;

    if args.files.json {
        let rows: Vec<Value> = (0..t.nrows())
            .map(|r| json!((0..t.ncols()).map(|c| t[(r, c)]).collect::<Vec<_>>()))
            .collect();
        let full_rows: Vec<Value> = (0..6)
            .map(|r| json!((0..full.ncols()).map(|c| full[(r, c)]).collect::<Vec<_>>()))
            .collect();
        let mut range = Map::new();
        for (d, hi, lo) in &ranges {
            range.insert(
                d.name().into(),
                json!({"max": hi, "min": lo, "unit": d.unit()}),
            );
        }
        let v = json!({
            "method": config.method.as_str(),
            "dofs": config.dofs.iter().map(|d| d.name()).collect::<Vec<_>>(),
            "thrusters": names,
            "matrix": rows,
            "full_matrix": full_rows,
            "rank": analysis.rank,
            "singular_values": analysis.singular_values,
            "condition_number": if analysis.condition_number.is_finite() { json!(analysis.condition_number) } else { Value::Null },
            "uncontrollable": analysis.uncontrollable.iter().map(|d| d.name()).collect::<Vec<_>>(),
            "walsh_applies": walsh.is_ok(),
            "walsh_reason": walsh.as_ref().err().map(|e| e.to_string()),
            "walsh_groups": walsh.as_ref().map_or(Value::Null, |w| walsh_json(w, &config, &names)),
            "attainable": range,
            "supply_voltage": config.supply_voltage,
            "max_current": config.max_current,
            "limits": thruster_limits(&config).iter().map(|l| json!({
                "thruster": l.name, "min_thrust": l.min, "max_thrust": l.max,
                "max_current": l.max_current, "deadband": l.deadband.map(|(a, b)| json!([a, b])),
            })).collect::<Vec<_>>(),
            "urdf": urdf_json(&config),
        });
        return Ok(format!(
            "{}\n",
            serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?
        ));
    }

    let mut s = urdf_text(&config);
    let _ = writeln!(
        s,
        "configuration matrix T ({} DOFs x {} enabled thrusters):",
        t.nrows(),
        t.ncols()
    );
    let w = names.iter().map(|n| n.len()).max().unwrap_or(0).max(9);
    let _ = write!(s, "{:<8}", "");
    for n in &names {
        let _ = write!(s, " {:>w$}", n);
    }
    let _ = writeln!(s);
    for (r, d) in config.dofs.iter().enumerate() {
        let _ = write!(s, "{:<8}", d.name());
        for c in 0..t.ncols() {
            let _ = write!(s, " {:>w$.4}", shown(t[(r, c)]));
        }
        let _ = writeln!(s);
    }
    let sv: Vec<String> = analysis
        .singular_values
        .iter()
        .map(|v| format!("{v:.4}"))
        .collect();
    let _ = writeln!(s);
    let _ = writeln!(s, "rank: {} of {}", analysis.rank, t.nrows());
    let _ = writeln!(s, "singular values: {}", sv.join(", "));
    if analysis.condition_number.is_finite() {
        let _ = writeln!(s, "condition number: {:.4}", analysis.condition_number);
    } else {
        let _ = writeln!(s, "condition number: infinite (rank deficient)");
    }
    if !analysis.uncontrollable.is_empty() {
        let u: Vec<&str> = analysis.uncontrollable.iter().map(|d| d.name()).collect();
        let _ = writeln!(s, "uncontrollable: {}", u.join(", "));
    }
    match &walsh {
        Ok(w) => {
            let _ = writeln!(s, "walsh: applies");
            walsh_text(&mut s, w, &config, &names);
        }
        Err(reason) => {
            let _ = writeln!(s, "walsh: does not apply: {reason}");
        }
    }
    let limits = thruster_limits(&config);
    if limits.iter().any(|l| l.max_current.is_some()) {
        let _ = writeln!(s);
        let budget = if config.max_current > 0.0 {
            format!("; max_current {} A for all", config.max_current)
        } else {
            String::new()
        };
        let clamped = (0..config.thrusters.len()).any(|i| {
            matches!(
                config.curve_of(i).map(|c| c.at(config.supply_voltage)),
                Some(crate::thruster::CurveAt::Measured(m)) if m.clamped()
            )
        });
        let note = if clamped {
            "; outside a curve's measured voltages: its nearest table"
        } else {
            ""
        };
        let _ = writeln!(
            s,
            "thrust limits at {} V (measured curves{budget}{note}):",
            config.supply_voltage
        );
        let w = limits
            .iter()
            .map(|l| l.name.len())
            .max()
            .unwrap_or(0)
            .max(8);
        let _ = writeln!(
            s,
            "  {:<w$} {:>10} {:>10} {:>16} {:>15}",
            "thruster", "min [N]", "max [N]", "dead band [N]", "max current [A]"
        );
        for l in &limits {
            let band = l
                .deadband
                .map_or("-".to_string(), |(a, b)| format!("{a:.3} .. {b:.3}"));
            let current = l.max_current.map_or("-".to_string(), |c| format!("{c:.2}"));
            let _ = writeln!(
                s,
                "  {:<w$} {:>10.3} {:>10.3} {:>16} {:>15}",
                l.name, l.min, l.max, band, current
            );
        }
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "attainable range of each DOF alone (others held at 0, within thrust limits):"
    );
    for (d, hi, lo) in &ranges {
        let _ = writeln!(
            s,
            "  {:<6} {:>10.3} .. {:>10.3} {}",
            d.name(),
            lo,
            hi,
            d.unit()
        );
    }
    Ok(s)
}

/// One thruster's limits at the supply voltage, for `inspect`.
struct Limits<'a> {
    name: &'a str,
    min: f64,
    max: f64,
    /// A: the largest current over its measured rows (None without a measured curve).
    max_current: Option<f64>,
    /// N: the thrusts it does not give (None without a dead band).
    deadband: Option<(f64, f64)>,
}

fn thruster_limits(config: &Config) -> Vec<Limits<'_>> {
    (0..config.thrusters.len())
        .map(|i| {
            let (min, max) = config.limits_at(i, config.supply_voltage);
            let at = config.curve_of(i).map(|c| c.at(config.supply_voltage));
            let max_current = match &at {
                Some(crate::thruster::CurveAt::Measured(m)) => Some(m.max_current()),
                _ => None,
            };
            let deadband = at
                .map(|c| c.deadband())
                .filter(|&(a, b)| a < 0.0 || b > 0.0);
            Limits {
                name: &config.thrusters[i].name,
                min,
                max,
                max_current,
                deadband,
            }
        })
        .collect()
}

/// Where a URDF vehicle's thrusters came from, for `inspect --json` (null without a URDF).
fn urdf_json(config: &Config) -> Value {
    let Some(u) = &config.urdf else {
        return Value::Null;
    };
    let thrusters: Vec<Value> = config
        .thrusters
        .iter()
        .zip(&u.joints)
        .map(|(t, (joint, by))| {
            let (position, direction) = mounting_vectors(&t.mounting);
            json!({"name": t.name, "joint": joint, "found_by": by.as_str(),
                   "position": position, "direction": direction})
        })
        .collect();
    json!({
        "source": source_text(&u.source),
        "control_frame": u.control_frame,
        "thrusters": thrusters,
    })
}

fn source_text(source: &config::DescriptionSource) -> String {
    match source {
        config::DescriptionSource::File(p) => format!("urdf_file {p}"),
        config::DescriptionSource::Topic => "robot_description topic".into(),
    }
}

fn mounting_vectors(m: &crate::geometry::Mounting) -> ([f64; 3], [f64; 3]) {
    let c = m.column();
    let u = [c[0], c[1], c[2]];
    match m {
        crate::geometry::Mounting::Vector { position, .. } => (*position, u),
        _ => ([f64::NAN; 3], u),
    }
}

/// `inspect`'s table of a URDF vehicle's thrusters: name, joint, rule, position and axis in
/// the control frame ("" without a URDF).
fn urdf_text(config: &Config) -> String {
    let mut s = String::new();
    let Some(u) = &config.urdf else {
        return s;
    };
    let _ = writeln!(
        s,
        "thrusters from {} (control frame {}):",
        source_text(&u.source),
        u.control_frame
    );
    let wn = config
        .thrusters
        .iter()
        .map(|t| t.name.len())
        .max()
        .unwrap_or(0)
        .max(8);
    let wj = u
        .joints
        .iter()
        .map(|(j, _)| j.len())
        .max()
        .unwrap_or(0)
        .max(5);
    let _ = writeln!(
        s,
        "  {:<wn$} {:<wj$} {:<17} {:<26} axis",
        "thruster", "joint", "found by", "position [m]"
    );
    let v = |x: [f64; 3]| {
        format!(
            "[{:.4}, {:.4}, {:.4}]",
            shown(x[0]),
            shown(x[1]),
            shown(x[2])
        )
    };
    for (t, (joint, by)) in config.thrusters.iter().zip(&u.joints) {
        let (p, d) = mounting_vectors(&t.mounting);
        let _ = writeln!(
            s,
            "  {:<wn$} {:<wj$} {:<17} {:<26} {}",
            t.name,
            joint,
            by.as_str(),
            v(p),
            v(d)
        );
    }
    let _ = writeln!(s);
    s
}
