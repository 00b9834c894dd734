//! N allocations of fixed saturating BlueROV2 Heavy (6 × 8) wrenches, for instruction counts
//! under callgrind, which do not depend on the load of the machine (issue 11 §3):
//!
//! ```sh
//! cargo build --release --no-default-features --example qp_callgrind
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!     target/release/examples/qp_callgrind qp 640      # then with 0 calls, and wls / peer
//! ```
//!
//! Instructions per call = (Ir(N) − Ir(0)) / N: the set-up is the same in both runs. The
//! wrenches are those of `tests/benches/allocators.rs` (each DOF at 1.5–3 × its attainable
//! range / √m, mixed signs: saturating), cycled; `wls` and the `wls-alloc` peer (`peer`) on
//! the same wrenches are the reference in the same build.

use std::hint::black_box;
use std::path::PathBuf;

use rov_thrust_allocator::config::{Config, Method, SaturationPolicy};
use rov_thrust_allocator::params::load_param_files;
use rov_thrust_allocator::Allocator;
use wls_alloc::wls::ControlAllocator;
use wls_alloc::{MatA, VecN};

// The benches' wrench generator, not a copy of it.
#[path = "../tests/benches/shared.rs"]
#[allow(
    dead_code,
    reason = "the example uses only the wrench generator of the benches' shared rows"
)]
mod shared;

use shared::{wrenches, WRENCHES};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (what, calls) = match (args.get(1), args.get(2).map(|n| n.parse::<usize>())) {
        (Some(w), Some(Ok(n))) => (w.as_str(), n),
        _ => {
            eprintln!("usage: qp_callgrind qp|wls|peer CALLS");
            std::process::exit(2);
        }
    };
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let params = load_param_files(
        &[repo.join("params/bluerov2_heavy.yaml")],
        "thrust_allocator",
        "/",
    )
    .unwrap();
    let mut config = Config::from_params(&params).unwrap();
    let ws = wrenches(&config, 1.5, 3.0);
    let mut sum = 0.0;
    match what {
        "qp" | "wls" => {
            config.method = if what == "qp" {
                Method::Qp
            } else {
                Method::Wls
            };
            config.saturation = SaturationPolicy::Redistribute;
            let mut a = Allocator::new(&config).unwrap();
            for i in 0..calls {
                let out = a.allocate(black_box(&ws[i % WRENCHES]), None).unwrap();
                sum += out.thrust[0];
            }
        }
        "peer" => {
            let t = config.allocation_matrix();
            let (m, k) = t.shape();
            assert_eq!((m, k), (6, 8));
            let rows: Vec<f32> = (0..m * k).map(|x| t[(x / k, x % k)] as f32).collect();
            let v = config.supply_voltage;
            let lo = VecN::<8>::from_iterator((0..8).map(|i| config.limits_at(i, v).0 as f32));
            let hi = VecN::<8>::from_iterator((0..8).map(|i| config.limits_at(i, v).1 as f32));
            let wv = VecN::<6>::from_iterator(
                config
                    .dofs
                    .iter()
                    .map(|d| config.dof_priority[d.index()] as f32),
            );
            let wu = VecN::<8>::from_iterator(config.thrusters.iter().map(|t| t.weight as f32));
            let mut alloc = ControlAllocator::<8, 6, 14>::new(
                &MatA::<6, 8>::from_row_slice(&rows),
                &wv,
                wu,
                2e-9,
                4e5,
            );
            let ud = VecN::<8>::zeros();
            let ws: Vec<VecN<6>> = ws
                .iter()
                .map(|w| VecN::<6>::from_iterator(w.iter().map(|&x| x as f32)))
                .collect();
            for i in 0..calls {
                black_box(alloc.solve(black_box(&ws[i % WRENCHES]), &ud, &lo, &hi, 100));
            }
        }
        _ => {
            eprintln!("unknown allocator {what}: qp, wls or peer");
            std::process::exit(2);
        }
    }
    println!("{what} {calls} calls, sum of thrust[0] {sum}");
}
