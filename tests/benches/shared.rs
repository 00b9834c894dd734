//! What both benchmark binaries (`allocators`: Criterion; `instructions`: callgrind counts)
//! measure: the two vehicles, their wrench sets, the allocator cases, the peer and the floor.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use nalgebra::{DMatrix, SMatrix, SVector};
use rov_thrust_allocator::alloc::linear::{weighted_pseudoinverse, LinearEngine};
use rov_thrust_allocator::alloc::Engine;
use rov_thrust_allocator::config::{Config, Method, SaturationPolicy};
use rov_thrust_allocator::params::{load_param_files, ParamValue};
use rov_thrust_allocator::{cli, Allocator};
use wls_alloc::wls::ControlAllocator;
use wls_alloc::{MatA, VecN};

pub const WRENCHES: usize = 64;

pub fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// The two benchmark vehicles: ukwial's horizontal subsystem (3 × 4) and the BlueROV2 Heavy.
pub fn vehicles() -> Vec<(&'static str, Config)> {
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
pub fn wrenches(config: &Config, lo: f64, hi: f64) -> Vec<Vec<f64>> {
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

pub fn cases() -> Vec<(Method, SaturationPolicy, &'static str)> {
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
pub fn peer(config: &Config, wrenches: &[Vec<f64>]) -> Box<dyn FnMut(usize)> {
    let t = config.allocation_matrix();
    let (m, k) = t.shape();
    let rows: Vec<f32> = (0..m * k).map(|x| t[(x / k, x % k)] as f32).collect();
    // The limits in force at the supply voltage, as the allocator has them.
    let n = config.thrusters.len();
    let lo: Vec<f32> = (0..n)
        .map(|i| config.limits_at(i, config.supply_voltage).0 as f32)
        .collect();
    let hi: Vec<f32> = (0..n)
        .map(|i| config.limits_at(i, config.supply_voltage).1 as f32)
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

/// One call of the allocator `a` on wrench i, as every allocator row measures it.
pub fn allocator_call(mut a: Allocator, wrenches: &[Vec<f64>]) -> impl FnMut(usize) {
    let ws = wrenches.to_vec();
    move |i: usize| {
        black_box(
            a.allocate(black_box(&ws[i]), None)
                .map(|o| o.thrust[0])
                .unwrap_or(0.0),
        );
    }
}

/// The vehicle's weighted pseudo-inverse P (k × m), the map every closed form's floor applies.
fn floor_map(config: &Config) -> DMatrix<f64> {
    let weights: Vec<f64> = config.thrusters.iter().map(|t| t.weight).collect();
    weighted_pseudoinverse(&config.allocation_matrix(), &weights)
}

/// The floor: the bare matrix–vector product `f = P τ` with nalgebra's fixed-size `SMatrix`
/// (K × M known at compile time), on the same wrenches, nothing else.
pub fn nalgebra_floor<const K: usize, const M: usize>(
    config: &Config,
    wrenches: &[Vec<f64>],
) -> impl FnMut(usize) {
    let p = floor_map(config);
    assert_eq!(p.shape(), (K, M), "floor size");
    let p = SMatrix::<f64, K, M>::from_fn(|i, j| p[(i, j)]);
    let ws: Vec<SVector<f64, M>> = wrenches
        .iter()
        .map(|w| SVector::<f64, M>::from_column_slice(w))
        .collect();
    move |i: usize| {
        black_box(p * black_box(ws[i]));
    }
}

/// The project's own kernel: `LinearEngine::solve` with `clip`, which is only `f = P τ` (the
/// fixed-size map for 4 and 8 thrusters), without the allocator around it (no input checks,
/// no output pass).
pub fn engine_floor(config: &Config, wrenches: &[Vec<f64>]) -> impl FnMut(usize) {
    let weights: Vec<f64> = config.thrusters.iter().map(|t| t.weight).collect();
    let mut engine = LinearEngine::new(
        &floor_map(config),
        &config.allocation_matrix(),
        weights,
        SaturationPolicy::Clip,
    );
    let n = config.thrusters.len();
    let lb: Vec<f64> = (0..n)
        .map(|i| config.limits_at(i, config.supply_voltage).0)
        .collect();
    let ub: Vec<f64> = (0..n)
        .map(|i| config.limits_at(i, config.supply_voltage).1)
        .collect();
    let mut f = vec![0.0; lb.len()];
    let ws = wrenches.to_vec();
    move |i: usize| {
        let _ = engine.solve(black_box(&ws[i]), &lb, &ub, &mut f);
        black_box(&mut f);
    }
}

/// The wrench sets: each DOF at this range of fractions of its attainable range.
pub const SETS: [(&str, f64, f64); 2] = [("feasible", 0.05, 0.6), ("saturating", 1.5, 3.0)];

/// What is done with each measured call (bench it, or run it under callgrind), generic so that
/// every row is called directly, without a virtual call around it.
pub trait Visit {
    fn visit<F: FnMut(usize)>(&mut self, label: &str, f: F);
}

/// Visits the floor rows of one vehicle: the nalgebra product and the project's kernel.
pub fn floors(config: &Config, wrenches: &[Vec<f64>], v: &mut impl Visit) {
    match (config.thrusters.len(), config.dofs.len()) {
        (4, 3) => v.visit(NALGEBRA_FLOOR, nalgebra_floor::<4, 3>(config, wrenches)),
        (8, 6) => v.visit(NALGEBRA_FLOOR, nalgebra_floor::<8, 6>(config, wrenches)),
        _ => unreachable!("benchmark vehicles are 3x4 and 6x8"),
    }
    v.visit("floor:engine-matvec", engine_floor(config, wrenches));
}

/// The label of the floor every ratio is taken against.
pub const NALGEBRA_FLOOR: &str = "floor:nalgebra-matvec";

/// Visits every row of one vehicle and wrench set: the floors, each allocator case that
/// builds, and the peer.
pub fn rows(config: &Config, wrenches: &[Vec<f64>], v: &mut impl Visit) {
    floors(config, wrenches, v);
    for (method, policy, label) in cases() {
        let mut c = config.clone();
        c.method = method;
        c.saturation = policy;
        if let Ok(a) = Allocator::new(&c) {
            v.visit(label, allocator_call(a, wrenches));
        }
    }
    v.visit("peer:wls-alloc", peer(config, wrenches));
}

/// Runs `f` on each wrench in turn, `calls` times, timing each call.
#[allow(
    dead_code,
    reason = "the instructions bench counts instructions, it times nothing"
)]
pub fn distribution(calls: usize, mut f: impl FnMut(usize)) -> (Duration, Duration, Duration) {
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
