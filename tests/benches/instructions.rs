//! Instructions per call of every row of the `allocators` benchmark (the floor, each allocator,
//! the peer), counted by valgrind's callgrind: independent of the machine's load, unlike time.
//!
//! `cargo bench --no-default-features --bench instructions [FILTER]` runs, for each row whose
//! `vehicle/set/label` contains FILTER, this binary twice under
//! `valgrind --tool=callgrind`: once for one pass over the 64 wrenches (warm-up: caches and
//! warm starts filled) and once for that plus `passes` more; the difference of the two totals,
//! divided by the extra calls, is the cost of one call with the set-up (parameter files,
//! `Allocator::new`) cancelled out. Prints each row as a multiple of the nalgebra floor and
//! of the peer. `--run VEHICLE SET LABEL CALLS` (used by the above) just makes the calls, for
//! `callgrind_annotate` on one row. Without valgrind it says so and measures nothing.

mod shared;

use std::process::Command;

use shared::{rows, vehicles, wrenches, Visit, NALGEBRA_FLOOR, SETS, WRENCHES};

/// Passes over the wrench set counted after the warm-up pass: many for the cheap rows, since
/// the set-up's count differs by a few thousand instructions from one process to the next
/// (hash maps with random seeds), which the extra calls must dilute to well under one
/// instruction per call.
fn passes(label: &str) -> usize {
    match label {
        "qp" => 4,
        "wls" | "peer:wls-alloc" => 16,
        _ => 64,
    }
}

/// Makes `calls` calls of the row `label`, cycling over the wrenches.
struct Run<'a> {
    label: &'a str,
    calls: usize,
    found: bool,
}

impl Visit for Run<'_> {
    fn visit<F: FnMut(usize)>(&mut self, label: &str, mut f: F) {
        if label == self.label {
            for i in 0..self.calls {
                f(i % WRENCHES);
            }
            self.found = true;
        }
    }
}

/// Collects the labels of the rows.
struct Labels(Vec<String>);

impl Visit for Labels {
    fn visit<F: FnMut(usize)>(&mut self, label: &str, _: F) {
        self.0.push(label.to_string());
    }
}

/// Total instructions callgrind counted for `--run vehicle set label calls`.
fn count(exe: &str, vehicle: &str, set: &str, label: &str, calls: usize) -> Result<u64, String> {
    let out_file =
        std::env::temp_dir().join(format!("instructions-{}.callgrind", std::process::id()));
    let out = Command::new("valgrind")
        .arg("--tool=callgrind")
        .arg(format!("--callgrind-out-file={}", out_file.display()))
        .args([exe, "--run", vehicle, set, label, &calls.to_string()])
        .output()
        .map_err(|e| format!("cannot run valgrind: {e}"))?;
    let _ = std::fs::remove_file(&out_file);
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        return Err(format!(
            "valgrind failed on {vehicle}/{set}/{label}:\n{stderr}"
        ));
    }
    stderr
        .lines()
        .find_map(|l| l.split("Collected :").nth(1))
        .and_then(|n| n.trim().parse().ok())
        .ok_or_else(|| format!("no \"Collected :\" line in callgrind's output:\n{stderr}"))
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    if args.first().map(String::as_str) == Some("--run") {
        let [_, vehicle, set, label, calls] = &args[..] else {
            eprintln!("usage: instructions --run VEHICLE SET LABEL CALLS");
            std::process::exit(2);
        };
        let calls: usize = calls.parse().expect("CALLS: a number");
        let (_, config) = vehicles()
            .into_iter()
            .find(|(v, _)| v == vehicle)
            .expect("VEHICLE: ukwial_3x4 or bluerov2_heavy_6x8");
        let (_, lo, hi) = SETS.into_iter().find(|(s, ..)| s == set).expect("SET");
        let mut run = Run {
            label,
            calls,
            found: false,
        };
        rows(&config, &wrenches(&config, lo, hi), &mut run);
        assert!(run.found, "no row {label}");
        return;
    }
    let filter = args.first().cloned().unwrap_or_default();
    if Command::new("valgrind").arg("--version").output().is_err() {
        println!("valgrind is not installed: no instruction counts");
        return;
    }
    let exe = std::env::current_exe().expect("own path");
    let exe = exe.to_str().expect("a UTF-8 path");
    println!(
        "instructions per call (callgrind; mean over 64 passes over the {WRENCHES} wrenches after \
         a warm-up pass; wls and the peer 16, qp 4)"
    );
    println!(
        "{:<20} {:<11} {:<28} {:>12} {:>9} {:>9}",
        "vehicle", "wrenches", "row", "instr/call", "x floor", "x peer"
    );
    for (vehicle, config) in vehicles() {
        for (set, lo, hi) in SETS {
            let mut labels = Labels(Vec::new());
            rows(&config, &wrenches(&config, lo, hi), &mut labels);
            let mut counted = Vec::new();
            for label in labels.0 {
                let always = label == NALGEBRA_FLOOR || label == "peer:wls-alloc";
                if !always && !format!("{vehicle}/{set}/{label}").contains(&filter) {
                    continue;
                }
                let passes = passes(&label);
                let per_call = count(exe, vehicle, set, &label, WRENCHES).and_then(|base| {
                    let n = WRENCHES * (1 + passes);
                    Ok((count(exe, vehicle, set, &label, n)? - base) as f64
                        / (passes * WRENCHES) as f64)
                });
                match per_call {
                    Ok(x) => counted.push((label, x)),
                    Err(e) => {
                        eprintln!("{e}");
                        std::process::exit(1);
                    }
                }
            }
            let of = |name: &str| counted.iter().find(|(l, _)| l == name).map(|r| r.1);
            let (floor, peer) = (of(NALGEBRA_FLOOR), of("peer:wls-alloc"));
            for (label, x) in &counted {
                let ratio =
                    |base: Option<f64>| base.map_or("-".into(), |b| format!("{:.2}", x / b));
                println!(
                    "{:<20} {:<11} {:<28} {:>12.1} {:>9} {:>9}",
                    vehicle,
                    set,
                    label,
                    x,
                    ratio(floor),
                    ratio(peer)
                );
            }
        }
    }
}
