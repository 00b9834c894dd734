//! What `replay` prints: one allocation as `allocate --json` reports it (shared with
//! `allocate`), the per-method summary as JSON, and the summary as tables.

use std::fmt::Write as _;

use serde_json::{json, Map, Value};

use crate::alloc::{Allocator, Status};
use crate::config::Config;

use super::run::Stats;

/// The status text of the allocator's last allocation (as the node and `allocate` say it).
pub fn status_text(allocator: &Allocator) -> String {
    let a = allocator.last();
    match &a.status {
        Status::Fallback { reason } => allocator
            .degraded_reason()
            .map_or_else(|| reason.to_string(), str::to_string),
        Status::Saturated => "the desired wrench exceeds the thrust limits; see unallocated".into(),
        Status::Ok => "desired wrench achieved".into(),
        Status::CurrentLimited => format!(
            "current-limited: the total current is held to max_current ({} A); see unallocated",
            allocator.config().max_current
        ),
        Status::DeadBand => {
            "thrusts inside the thrusters' dead bands are not produced; see unallocated".into()
        }
    }
}

fn by_dof(config: &Config, v: &[f64]) -> Value {
    let mut m = Map::new();
    for (d, x) in config.dofs.iter().zip(v) {
        m.insert(d.name().into(), json!(x));
    }
    Value::Object(m)
}

/// The allocator's last allocation with the keys of `allocate --json`.
pub fn allocation_json(config: &Config, allocator: &mut Allocator) -> Value {
    let commands = allocator.commands().to_vec();
    allocator.currents();
    let units = allocator.command_units();
    let a = allocator.last();
    let voltage = allocator.voltage();
    let limits: Vec<(f64, f64)> = (0..config.thrusters.len())
        .map(|i| config.limits_at(i, voltage))
        .collect();
    let n = config.thrusters.len();
    let curve = |i: usize, v: Value| {
        if config.curve_of(i).is_some() {
            v
        } else {
            Value::Null
        }
    };
    let names: Vec<&str> = config.thrusters.iter().map(|t| t.name.as_str()).collect();
    json!({
        "method": config.method.as_str(),
        "method_used": a.method_used.as_str(),
        "thrusters": names,
        "thrust": a.thrust,
        "command": (0..n).map(|i| curve(i, json!(commands[i]))).collect::<Vec<_>>(),
        "command_unit": (0..n).map(|i| curve(i, json!(units[i]))).collect::<Vec<_>>(),
        "desired": by_dof(config, &a.desired),
        "achieved": by_dof(config, &a.achieved),
        "unallocated": by_dof(config, &a.unallocated),
        "saturated": a.saturated,
        "status": a.status.as_str(),
        "status_text": status_text(allocator),
        "iterations": a.iterations,
        "supply_voltage": voltage,
        "current": a.current,
        "total_current": a.total_current,
        "max_current": config.max_current,
        "min_thrust": limits.iter().map(|l| l.0).collect::<Vec<_>>(),
        "max_thrust": limits.iter().map(|l| l.1).collect::<Vec<_>>(),
    })
}

/// One method's summary as JSON.
pub fn stats_json(config: &Config, s: &Stats) -> Value {
    let names: Vec<&str> = config.thrusters.iter().map(|t| t.name.as_str()).collect();
    let per_thruster = |v: &[f64]| -> Value {
        let mut m = Map::new();
        for (n, x) in names.iter().zip(v) {
            m.insert((*n).into(), json!(x));
        }
        Value::Object(m)
    };
    json!({
        "allocated": s.allocated,
        "rejected": s.rejected,
        "failed": s.failed,
        "watchdog_gaps": s.watchdog,
        "saturated_wrenches": s.saturated,
        "current_limited_wrenches": s.current_limited,
        "total_current_peak_a": s.current_peak,
        "saturated_time_fraction": s.saturated_fraction(),
        "output_time_s": s.output_time,
        "unallocated_max": by_dof(config, &s.unallocated_max),
        "unallocated_rms": by_dof(config, &s.unallocated_rms()),
        "thrust_peak_n": per_thruster(&s.thrust_peak),
        "thrust_rms_n": per_thruster(&s.thrust_rms()),
        "thrust_impulse_ns": s.impulse,
        "solve_time_us_p50": s.solve_quantile(0.5),
        "solve_time_us_p99": s.solve_quantile(0.99),
    })
}

/// What every method shares: the bag and the screening.
pub struct Header<'a> {
    /// Where the supply voltage came from.
    pub voltage: &'a str,
    pub bag: &'a str,
    pub storage: &'a str,
    pub topic: &'a str,
    pub messages: usize,
    /// Rejection reasons with their counts (the same for every method).
    pub rejected: &'a [(String, u64)],
    pub truncated: Option<&'a str>,
    pub duration_s: f64,
}

pub fn summary_json(h: &Header<'_>, runs: &[(Config, Stats)]) -> Value {
    let mut methods = Map::new();
    for (c, s) in runs {
        methods.insert(c.method.as_str().into(), stats_json(c, s));
    }
    let reasons: Vec<Value> = h
        .rejected
        .iter()
        .map(|(r, n)| json!({"reason": r, "count": n}))
        .collect();
    json!({
        "bag": h.bag,
        "storage": h.storage,
        "topic": h.topic,
        "voltage": h.voltage,
        "wrenches": h.messages,
        "duration_s": h.duration_s,
        "rejected": h.rejected.iter().map(|(_, n)| n).sum::<u64>(),
        "rejected_reasons": reasons,
        "truncated": h.truncated,
        "methods": methods,
    })
}

/// The summary as tables: one row per method, then per DOF and per thruster.
pub fn summary_table(h: &Header<'_>, runs: &[(Config, Stats)]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "bag: {} ({}), topic {}: {} wrenches over {:.3} s",
        h.bag, h.storage, h.topic, h.messages, h.duration_s
    );
    let _ = writeln!(s, "supply voltage: {}", h.voltage);
    let total: u64 = h.rejected.iter().map(|(_, n)| n).sum();
    let _ = writeln!(s, "rejected by the node's screening: {total}");
    for (r, n) in h.rejected {
        let _ = writeln!(s, "  {n} x {r}");
    }
    if let Some(t) = h.truncated {
        let _ = writeln!(s, "truncated: {t}");
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "{:<14} {:>9} {:>8} {:>6} {:>10} {:>12} {:>10} {:>10}",
        "method",
        "allocated",
        "rejected",
        "failed",
        "saturated",
        "Σ|f|dt [Ns]",
        "p50 [µs]",
        "p99 [µs]"
    );
    for (_, st) in runs {
        let _ = writeln!(
            s,
            "{:<14} {:>9} {:>8} {:>6} {:>9.1}% {:>12.2} {:>10.2} {:>10.2}",
            st.method,
            st.allocated,
            st.rejected,
            st.failed,
            100.0 * st.saturated_fraction(),
            st.impulse,
            st.solve_quantile(0.5),
            st.solve_quantile(0.99)
        );
    }
    let Some((config, _)) = runs.first() else {
        return s;
    };
    let _ = writeln!(s);
    let _ = writeln!(s, "unallocated, max / RMS (N, N·m):");
    let _ = write!(s, "{:<14}", "method");
    for d in &config.dofs {
        let _ = write!(s, " {:>17}", d.name());
    }
    let _ = writeln!(s);
    for (_, st) in runs {
        let _ = write!(s, "{:<14}", st.method);
        for (m, r) in st.unallocated_max.iter().zip(st.unallocated_rms()) {
            let _ = write!(s, " {:>17}", format!("{m:.2} / {r:.2}"));
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "thrust, peak |f| / RMS (N):");
    let w = config
        .thrusters
        .iter()
        .map(|t| t.name.len())
        .max()
        .unwrap_or(0)
        .max(8);
    let _ = write!(s, "{:<w$}", "thruster");
    for (_, st) in runs {
        let _ = write!(s, " {:>17}", st.method);
    }
    let _ = writeln!(s);
    for (i, t) in config.thrusters.iter().enumerate() {
        let _ = write!(s, "{:<w$}", t.name);
        for (_, st) in runs {
            let v = format!("{:.2} / {:.2}", st.thrust_peak[i], st.thrust_rms()[i]);
            let _ = write!(s, " {v:>17}");
        }
        let _ = writeln!(s);
    }
    s
}
