//! Replay throughput: wrenches per second through `replay`'s decode, screening and one
//! method's run (statistics included), on one core, for wls and pseudoinverse on the
//! BlueROV2 Heavy. The bag's bytes are made in memory (CDR WrenchStamped as rmw writes them),
//! so the figure leaves out only reading the file.
//!
//!     cargo bench --bench replay
//!
//! The machine is shared: compare the two methods of the same run, not absolute figures.
//!
//! `REPLAY_BENCH_ONCE=METHOD:REPS` skips Criterion and replays the bag `REPS` times through
//! [`once`] (and [`allocator_only`], the floor) with METHOD, for instruction counts
//! independent of the machine's load:
//!
//!     REPLAY_BENCH_ONCE=wls:10 valgrind --tool=callgrind target/release/deps/replay-HASH
//!     callgrind_annotate --inclusive=yes callgrind.out.PID | grep replay::once

use std::hint::black_box;

use criterion::{criterion_group, BenchmarkId, Criterion, Throughput};

use rov_thrust_allocator::config::{Config, Method};
use rov_thrust_allocator::replay::bag::Raw;
use rov_thrust_allocator::replay::cdr::Writer;
use rov_thrust_allocator::replay::{decode_all, run};
use rov_thrust_allocator::Allocator;

const N: usize = 10_000;

/// A dive-like sweep at 50 Hz that saturates part of the time.
fn messages() -> Vec<Raw> {
    (0..N)
        .map(|i| {
            let t = i as f64 * 0.02;
            let w = [
                150.0 * (0.5 * t).sin(),
                25.0 * (0.3 * t).cos(),
                -30.0 + 10.0 * t.sin(),
                2.0 * (0.7 * t).sin(),
                -1.5 * (0.9 * t).cos(),
                12.0 * (0.4 * t + 1.0).sin(),
            ];
            let mut m = Writer::new();
            m.header(100 + t as i32, ((t % 1.0) * 1e9) as u32, "base_link");
            m.wrench(&w);
            Raw {
                receive_ns: (t * 1e9) as u64,
                data: m.finish(),
            }
        })
        .collect()
}

fn heavy() -> Config {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/params/bluerov2_heavy.yaml");
    Config::from_files(&[path.into()], "thrust_allocator", "/").unwrap()
}

/// What one Criterion iteration does: decode and screen the bag, then one method's run.
#[inline(never)]
fn once(config: &Config, raws: &[Raw]) -> run::Stats {
    let samples = decode_all(raws, &config.node.body_frame);
    run::run(config, &samples, &[], |_| {}).unwrap()
}

/// The floor: the allocator alone on the same wrenches and dts (already decoded), a new
/// allocator per pass as `run` makes one.
#[inline(never)]
fn allocator_only(config: &Config, wrenches: &[([f64; 6], Option<f64>)]) -> f64 {
    let mut allocator = Allocator::new(config).unwrap();
    let mut sum = 0.0;
    for (w, dt) in wrenches {
        sum += allocator.allocate_wrench(w, *dt).unwrap().thrust[0];
    }
    sum
}

/// The decoded wrenches with dt from their stamps, as `run` computes it (no gaps here).
fn decoded(config: &Config, raws: &[Raw]) -> Vec<([f64; 6], Option<f64>)> {
    let samples = decode_all(raws, &config.node.body_frame);
    let mut last: Option<i128> = None;
    samples
        .iter()
        .map(|s| {
            let dt = last.map(|t| ((s.time_ns - t) as f64 * 1e-9).max(0.0));
            last = Some(s.time_ns);
            (s.wrench, dt)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let base = heavy();
    let raws = messages();
    let mut g = c.benchmark_group("replay_bluerov2_heavy");
    g.throughput(Throughput::Elements(N as u64));
    for method in [Method::Wls, Method::Pseudoinverse] {
        let mut config = base.clone();
        config.method = method;
        g.bench_with_input(
            BenchmarkId::from_parameter(method.as_str()),
            &config,
            |b, config| b.iter(|| once(config, &raws)),
        );
        let wrenches = decoded(&config, &raws);
        g.bench_with_input(
            BenchmarkId::new("allocator_only", method.as_str()),
            &config,
            |b, config| b.iter(|| allocator_only(config, &wrenches)),
        );
    }
    g.finish();
}

criterion_group!(benches, bench);
fn main() {
    if let Some(arg) = std::env::var_os("REPLAY_BENCH_ONCE") {
        let arg = arg.to_string_lossy();
        let usage = "REPLAY_BENCH_ONCE=METHOD:REPS, e.g. wls:10";
        let (method, reps) = arg.split_once(':').expect(usage);
        let mut config = heavy();
        config.method = Method::parse(method).expect(usage);
        let reps: usize = reps.parse().expect(usage);
        let raws = messages();
        let wrenches = decoded(&config, &raws);
        for _ in 0..reps {
            black_box(once(&config, &raws));
            black_box(allocator_only(&config, &wrenches));
        }
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
