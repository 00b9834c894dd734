//! Benchmarks of every allocator on `ukwial` (3 × 4, the horizontal subsystem) and
//! `bluerov2_heavy` (6 × 8), for feasible and saturating wrenches, with the `wls-alloc` crate
//! solving the same problem in the same run as the peer.
//!
//! `cargo bench --bench allocators` runs Criterion (median per call over a cycling set of
//! wrenches), then a per-call latency distribution (p50 / p99 / max of individually timed
//! calls) for the iterative methods and the peer, and prints the ratios.
//! Measurements, not tests: nothing here fails on a slow machine.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::Criterion;
use rov_thrust_allocator::config::{Config, Method, SaturationPolicy};
use rov_thrust_allocator::params::{load_param_files, ParamValue};
use rov_thrust_allocator::{cli, Allocator};
use wls_alloc::wls::ControlAllocator;
use wls_alloc::{MatA, VecN};

const WRENCHES: usize = 64;

fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// The two benchmark vehicles: ukwial's horizontal subsystem (3 × 4) and the BlueROV2 Heavy.
fn vehicles() -> Vec<(&'static str, Config)> {
    let mut ukwial =
        load_param_files(&[repo("params/ukwial.yaml")], "thrust_allocator", "/").unwrap();
    ukwial.insert(
        "dofs".into(),
        ParamValue::StringArray(vec!["surge".into(), "sway".into(), "yaw".into()]),
    );
    ukwial.insert(
        "thruster_names".into(),
        ParamValue::StringArray(["hfl", "hfr", "hrl", "hrr"].map(String::from).to_vec()),
    );
    ukwial.retain(|k, _| !k.starts_with("thrusters.vert.") && k != "dof_priority.heave");
    let heavy = load_param_files(
        &[repo("params/bluerov2_heavy.yaml")],
        "thrust_allocator",
        "/",
    )
    .unwrap();
    vec![
        ("ukwial_3x4", Config::from_params(&ukwial).unwrap()),
        ("bluerov2_heavy_6x8", Config::from_params(&heavy).unwrap()),
    ]
}

/// Deterministic wrenches: each DOF at a fraction of its attainable range (feasible: within
/// ±`lo`..`hi` of it in a mixed direction).
fn wrenches(config: &Config, lo: f64, hi: f64) -> Vec<Vec<f64>> {
    let ranges = cli::attainable_range(config).unwrap();
    let mut seed: u64 = 0x9e3779b97f4a7c15;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let m = config.dofs.len();
    (0..WRENCHES)
        .map(|_| {
            (0..m)
                .map(|i| {
                    let (_, max, min) = ranges[i];
                    let frac = (lo + (hi - lo) * next()) / (m as f64).sqrt();
                    if next() < 0.5 {
                        frac * max
                    } else {
                        frac * min
                    }
                })
                .collect()
        })
        .collect()
}

fn cases() -> Vec<(Method, SaturationPolicy, &'static str)> {
    vec![
        (Method::Qp, SaturationPolicy::Redistribute, "qp"),
        (Method::Wls, SaturationPolicy::Redistribute, "wls"),
        (
            Method::Pseudoinverse,
            SaturationPolicy::Clip,
            "pseudoinverse+clip",
        ),
        (
            Method::Pseudoinverse,
            SaturationPolicy::Scale,
            "pseudoinverse+scale",
        ),
        (
            Method::Pseudoinverse,
            SaturationPolicy::Redistribute,
            "pseudoinverse+redistribute",
        ),
        (
            Method::Svd,
            SaturationPolicy::Redistribute,
            "svd+redistribute",
        ),
        (
            Method::Walsh,
            SaturationPolicy::Redistribute,
            "walsh+redistribute",
        ),
    ]
}

/// The peer: wls-alloc on the same matrix, limits, weights and wrenches (f32, its own γ
/// choice), as a call `solve(i)` on wrench i (one virtual call, ~1 ns, against ≥ 300 ns).
fn peer(config: &Config, wrenches: &[Vec<f64>]) -> Box<dyn FnMut(usize)> {
    let t = config.allocation_matrix();
    let (m, k) = t.shape();
    let rows: Vec<f32> = (0..m * k).map(|x| t[(x / k, x % k)] as f32).collect();
    let lo: Vec<f32> = config
        .thrusters
        .iter()
        .map(|t| t.min_thrust as f32)
        .collect();
    let hi: Vec<f32> = config
        .thrusters
        .iter()
        .map(|t| t.max_thrust as f32)
        .collect();
    let wv: Vec<f32> = config
        .dofs
        .iter()
        .map(|d| config.dof_priority[d.index()] as f32)
        .collect();
    let wu: Vec<f32> = config.thrusters.iter().map(|t| t.weight as f32).collect();
    macro_rules! peer_of {
        ($nu:literal, $nv:literal, $nc:literal) => {{
            let mut alloc = ControlAllocator::<$nu, $nv, $nc>::new(
                &MatA::<$nv, $nu>::from_row_slice(&rows),
                &VecN::<$nv>::from_column_slice(&wv),
                VecN::<$nu>::from_column_slice(&wu),
                2e-9,
                4e5,
            );
            let (lo, hi) = (
                VecN::<$nu>::from_column_slice(&lo),
                VecN::<$nu>::from_column_slice(&hi),
            );
            let ud = VecN::<$nu>::zeros();
            let ws: Vec<VecN<$nv>> = wrenches
                .iter()
                .map(|w| VecN::<$nv>::from_iterator(w.iter().map(|&x| x as f32)))
                .collect();
            Box::new(move |i: usize| {
                black_box(alloc.solve(black_box(&ws[i]), &ud, &lo, &hi, 100));
            })
        }};
    }
    match (m, k) {
        (3, 4) => peer_of!(4, 3, 7),
        (6, 8) => peer_of!(8, 6, 14),
        _ => unreachable!("benchmark vehicles are 3x4 and 6x8"),
    }
}

/// Runs `f` on each wrench in turn, `calls` times, timing each call.
fn distribution(calls: usize, mut f: impl FnMut(usize)) -> (Duration, Duration, Duration) {
    for i in 0..1000 {
        f(i % WRENCHES);
    }
    let mut samples = Vec::with_capacity(calls);
    for i in 0..calls {
        let t0 = Instant::now();
        f(i % WRENCHES);
        samples.push(t0.elapsed());
    }
    samples.sort();
    (
        samples[calls / 2],
        samples[calls * 99 / 100],
        samples[calls - 1],
    )
}

fn main() {
    let mut criterion = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_millis(1200))
        .configure_from_args();
    let mut table = Vec::new();
    for (vname, config) in vehicles() {
        for (set, lo, hi) in [("feasible", 0.05, 0.6), ("saturating", 1.5, 3.0)] {
            let ws = wrenches(&config, lo, hi);
            let mut group = criterion.benchmark_group(format!("{vname}/{set}"));
            for (method, policy, label) in cases() {
                let mut c = config.clone();
                c.method = method;
                c.saturation = policy;
                let Ok(mut a) = Allocator::new(&c) else {
                    continue;
                }; // walsh on the Heavy
                group.bench_function(label, |b| {
                    let mut i = 0;
                    b.iter(|| {
                        i = (i + 1) % WRENCHES;
                        black_box(
                            a.allocate(black_box(&ws[i]), None)
                                .map(|o| o.thrust[0])
                                .unwrap_or(0.0),
                        )
                    })
                });
                if matches!(method, Method::Qp | Method::Wls) {
                    let calls = if method == Method::Qp { 5_000 } else { 50_000 };
                    let d = distribution(calls, |i| {
                        black_box(a.allocate(&ws[i], None).map(|o| o.thrust[0]).unwrap_or(0.0));
                    });
                    table.push((vname, set, label.to_string(), d));
                }
            }
            let mut solve_peer = peer(&config, &ws);
            group.bench_function("peer:wls-alloc", |b| {
                let mut i = 0;
                b.iter(|| {
                    i = (i + 1) % WRENCHES;
                    solve_peer(i)
                })
            });
            let d = distribution(50_000, &mut solve_peer);
            table.push((vname, set, "peer:wls-alloc".into(), d));
            group.finish();
        }
    }

    println!("\nper-call latency (individually timed calls, includes ~20-40 ns timer overhead):");
    println!(
        "{:<20} {:<11} {:<16} {:>10} {:>10} {:>10} {:>12}",
        "vehicle", "wrenches", "allocator", "p50", "p99", "max", "p50/peer"
    );
    for (v, s, label, (p50, p99, max)) in &table {
        let peer = table
            .iter()
            .find(|r| r.0 == *v && r.1 == *s && r.2 == "peer:wls-alloc")
            .map(|r| r.3 .0);
        let ratio = peer.map_or("-".to_string(), |p| {
            format!("{:.2}", p50.as_secs_f64() / p.as_secs_f64())
        });
        println!(
            "{:<20} {:<11} {:<16} {:>10.2?} {:>10.2?} {:>10.2?} {:>12}",
            v, s, label, p50, p99, max, ratio
        );
    }
    criterion.final_summary();
}
