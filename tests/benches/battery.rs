//! What the thrusters' measured curves and the current budget cost, on the BlueROV2 Heavy
//! (6 × 8), in one run:
//!
//! * a closed form (`pseudoinverse` + `redistribute`) with its commands, on the hand-made 16 V
//!   thrust → PWM table these files used to ship, and on the measured T200 curves (10-20 V
//!   tables at 16 V: the dead band, the inverse search over 201 rows), with and without the
//!   currents;
//! * `wls` and `qp` on saturating wrenches without and with `max_current` (60 A): `wls` then
//!   scales the thrust to the budget, `qp` solves with the budget as a constraint.
//!
//! `cargo bench --bench battery` prints Criterion's medians, then p50 / p99 / max of
//! individually timed calls. Measurements, not tests.

#[allow(dead_code, reason = "this bench uses only some of the shared helpers")]
mod shared;

use std::hint::black_box;
use std::time::Duration;

use criterion::Criterion;
use rov_thrust_allocator::config::{Config, Method, SaturationPolicy};
use rov_thrust_allocator::params::{load_param_files, ParamValue};
use rov_thrust_allocator::Allocator;
use shared::{distribution as percentiles, repo, wrenches, WRENCHES};

fn heavy() -> rov_thrust_allocator::params::ParamMap {
    load_param_files(
        &[repo("params/bluerov2_heavy.yaml")],
        "thrust_allocator",
        "/",
    )
    .unwrap()
}

/// The Heavy with the hand-made 16 V table (the old shipped curve) and its limits.
fn heavy_with_table() -> Config {
    let mut m = heavy();
    m.retain(|k, _| !k.starts_with("curves.t200."));
    let d = |v: &[f64]| ParamValue::DoubleArray(v.to_vec());
    m.insert(
        "curves.t200.type".into(),
        ParamValue::String("table".into()),
    );
    m.insert("curves.t200.unit".into(), ParamValue::String("us".into()));
    m.insert("curves.t200.deadband".into(), ParamValue::Double(0.2));
    m.insert(
        "curves.t200.thrust".into(),
        d(&[
            -40.0, -30.0, -20.0, -10.0, -2.0, 0.0, 2.0, 10.0, 20.0, 30.0, 40.0, 51.5,
        ]),
    );
    m.insert(
        "curves.t200.command".into(),
        d(&[
            1100.0, 1160.0, 1240.0, 1330.0, 1430.0, 1500.0, 1570.0, 1660.0, 1740.0, 1800.0, 1850.0,
            1900.0,
        ]),
    );
    let names: Vec<String> = match &m["thruster_names"] {
        ParamValue::StringArray(n) => n.clone(),
        _ => unreachable!(),
    };
    for n in names {
        m.insert(
            format!("thrusters.{n}.min_thrust"),
            ParamValue::Double(-40.0),
        );
        m.insert(
            format!("thrusters.{n}.max_thrust"),
            ParamValue::Double(51.5),
        );
    }
    Config::from_params(&m).unwrap()
}

fn with(config: &Config, method: Method, budget: f64) -> Config {
    let mut c = config.clone();
    c.method = method;
    c.saturation = SaturationPolicy::Redistribute;
    c.max_current = budget;
    c
}

fn main() {
    let mut criterion = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_millis(1200))
        .configure_from_args();
    let measured = Config::from_params(&heavy()).unwrap();
    let table = heavy_with_table();
    let feasible = wrenches(&measured, 0.05, 0.6);
    let saturating = wrenches(&measured, 1.5, 3.0);

    let mut g = criterion.benchmark_group("bluerov2_heavy_6x8/curves");
    for (label, config, currents) in [
        ("table: pseudoinverse+commands", &table, false),
        ("measured: pseudoinverse+commands", &measured, false),
        ("measured: pseudoinverse+commands+currents", &measured, true),
    ] {
        let mut a = Allocator::new(&with(config, Method::Pseudoinverse, 0.0)).unwrap();
        let mut i = 0;
        g.bench_function(label, |b| {
            b.iter(|| {
                i = (i + 1) % WRENCHES;
                a.allocate(black_box(&feasible[i]), None).unwrap();
                black_box(a.commands());
                if currents {
                    black_box(a.currents());
                }
            })
        });
    }
    g.finish();

    let mut rows = Vec::new();
    let mut g = criterion.benchmark_group("bluerov2_heavy_6x8/saturating");
    for (label, method, budget) in [
        ("wls", Method::Wls, 0.0),
        ("wls+max_current", Method::Wls, 60.0),
        ("qp", Method::Qp, 0.0),
        ("qp+max_current", Method::Qp, 60.0),
    ] {
        let mut a = Allocator::new(&with(&measured, method, budget)).unwrap();
        let mut i = 0;
        g.bench_function(label, |b| {
            b.iter(|| {
                i = (i + 1) % WRENCHES;
                black_box(a.allocate(black_box(&saturating[i]), None).unwrap());
            })
        });
        let calls = if method == Method::Qp { 5_000 } else { 50_000 };
        let d = percentiles(calls, |i| {
            black_box(a.allocate(&saturating[i], None).unwrap());
        });
        rows.push((label, d));
    }
    g.finish();
    println!("\nper-call latency, saturating 6 x 8 wrenches (individually timed calls):");
    println!(
        "{:<18} {:>10} {:>10} {:>10}",
        "allocator", "p50", "p99", "max"
    );
    for (label, (p50, p99, max)) in rows {
        println!("{label:<18} {p50:>10.2?} {p99:>10.2?} {max:>10.2?}");
    }
    criterion.final_summary();
}
