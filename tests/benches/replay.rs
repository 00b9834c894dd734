//! Replay throughput: wrenches per second through `replay`'s decode, screening and one
//! method's run (statistics included), on one core, for wls and pseudoinverse on the
//! BlueROV2 Heavy. The bag's bytes are made in memory (CDR WrenchStamped as rmw writes them),
//! so the figure leaves out only reading the file.
//!
//!     cargo bench --bench replay
//!
//! The machine is shared: compare the two methods of the same run, not absolute figures.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

use rov_thrust_allocator::config::{Config, Method};
use rov_thrust_allocator::replay::bag::Raw;
use rov_thrust_allocator::replay::cdr::Writer;
use rov_thrust_allocator::replay::{decode_all, run};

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

fn bench(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/params/bluerov2_heavy.yaml");
    let base = Config::from_files(&[path.into()], "thrust_allocator", "/").unwrap();
    let raws = messages();
    let mut g = c.benchmark_group("replay_bluerov2_heavy");
    g.throughput(Throughput::Elements(N as u64));
    for method in [Method::Wls, Method::Pseudoinverse] {
        let mut config = base.clone();
        config.method = method;
        g.bench_with_input(
            BenchmarkId::from_parameter(method.as_str()),
            &config,
            |b, config| {
                b.iter(|| {
                    let samples = decode_all(&raws, &config.node.body_frame);
                    run::run(config, &samples, |_| {}).unwrap()
                })
            },
        );
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
