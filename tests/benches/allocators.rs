//! Benchmarks of every allocator on `ukwial` (3 × 4, the horizontal subsystem) and
//! `bluerov2_heavy` (6 × 8), for feasible and saturating wrenches, with the `wls-alloc` crate
//! solving the same problem in the same run as the peer, and the floor: the bare
//! matrix–vector product `f = P τ` (nalgebra's fixed-size `SMatrix`, and the project's own
//! kernel, `LinearEngine::solve` with `clip`), which every closed form does and then some.
//!
//! `cargo bench --bench allocators` runs Criterion (median per call over a cycling set of
//! wrenches), then a per-call latency distribution (p50 / p99 / max of individually timed
//! calls) for the iterative methods and the peer, and prints the ratios.
//! `python3 tests/benches/floor_table.py` runs it and prints each median as a multiple of the
//! floor and of the peer in the same run. Measurements, not tests: nothing here fails on a
//! slow machine.

mod shared;

use std::time::Duration;

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion};
use shared::{distribution, rows, vehicles, wrenches, Visit, SETS, WRENCHES};

type Distribution = (Duration, Duration, Duration);

/// Benches each row in one Criterion group; the iterative methods and the peer also get a
/// per-call distribution.
struct Bench<'a, 'b> {
    group: BenchmarkGroup<'a, WallTime>,
    vehicle: &'static str,
    set: &'static str,
    table: &'b mut Vec<(&'static str, &'static str, String, Distribution)>,
}

impl Visit for Bench<'_, '_> {
    fn visit<F: FnMut(usize)>(&mut self, label: &str, mut f: F) {
        self.group.bench_function(label, |b| {
            let mut i = 0;
            b.iter(|| {
                i = (i + 1) % WRENCHES;
                f(i)
            })
        });
        let calls = match label {
            "qp" => 5_000,
            "wls" | "peer:wls-alloc" => 50_000,
            _ => return,
        };
        let d = distribution(calls, &mut f);
        self.table
            .push((self.vehicle, self.set, label.to_string(), d));
    }
}

fn main() {
    let mut criterion = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_millis(1200))
        .configure_from_args();
    let mut table = Vec::new();
    for (vname, config) in vehicles() {
        for (set, lo, hi) in SETS {
            let ws = wrenches(&config, lo, hi);
            let mut bench = Bench {
                group: criterion.benchmark_group(format!("{vname}/{set}")),
                vehicle: vname,
                set,
                table: &mut table,
            };
            rows(&config, &ws, &mut bench);
            bench.group.finish();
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
