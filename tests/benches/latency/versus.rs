//! `-- --cpp`: the node against the C++ node a user would write instead, alternated in one run.
//!
//! ```text
//! tests/benches/rclcpp_peer/build.sh                       # once: rclcpp on the Kilted wheels (~4 min)
//! tests/ros2/netns.sh cargo bench --bench latency -- --cpp
//! ```
//!
//! Subjects, each started fresh, measured and stopped in turn, [`ROUNDS`] rounds (node, rclcpp
//! peer, rclpy peer; `LATENCY_ROUNDS` changes the count), each at 400 Hz and 1 kHz for 5 s
//! after a 1 s warm-up, by the same Rust probe (UDP on loopback for every subject):
//! - the node (the built binary, `params/ukwial.yaml`): latency to its `thrust_command` (what a
//!   thruster driver acts on, published first) and, from the same wrenches, to its
//!   `achieved_wrench` (its second output);
//! - the rclcpp peer (`tests/benches/rclcpp_peer/peer_alloc.cpp`: the same vehicle, an Eigen
//!   pseudo-inverse, clamping, `achieved_wrench` with the header copied; rclcpp's
//!   single-threaded executor, reliable keep-last 10): latency to its `achieved_wrench`, its
//!   only output;
//! - the rclpy peer (`tests/ros2/peer_node.py`), to its `thrust_command`, when its venv exists.
//!
//! Then one table with every round, and the ratios node / rclcpp peer per round and their
//! median, for p50 and p99, at each rate.

use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

use crate::measure::{handshake, rate_scenarios, LegStats, Row, Tags, ThreadUse};
use crate::phases::{self, Setup};
use crate::probe::{NodeReaders, Subject};
use crate::procs::spawn;
use crate::report::fmt_us;
use crate::{repo, DROP_AFTER, PEER_UP_TIMEOUT};

/// Alternated rounds of all subjects.
pub const ROUNDS: usize = 3;

/// The slowest replies listed per row (where the tail is, in time).
const SLOWEST_LISTED: usize = 12;

/// The rclcpp peer's binary and its environment script, from `LATENCY_CPP_VENV` (default
/// `/tmp/rclcpp-venv`, where `tests/benches/rclcpp_peer/build.sh` puts it).
fn cpp_peer() -> Result<(PathBuf, PathBuf), String> {
    let venv = PathBuf::from(
        std::env::var("LATENCY_CPP_VENV").unwrap_or_else(|_| "/tmp/rclcpp-venv".into()),
    );
    let bin = venv.join("bin/peer_alloc");
    if !bin.is_file() {
        return Err(format!(
            "no rclcpp peer at {}: build it with tests/benches/rclcpp_peer/build.sh (VENV={} to put it there)",
            bin.display(),
            venv.display()
        ));
    }
    Ok((bin, repo("tests/benches/rclcpp_peer/env.sh")))
}

fn rounds() -> Result<usize, String> {
    match std::env::var("LATENCY_ROUNDS") {
        Err(_) => Ok(ROUNDS),
        Ok(v) => v
            .parse::<usize>()
            .ok()
            .filter(|&n| n > 0)
            .ok_or_else(|| format!("LATENCY_ROUNDS={v}: expected a count > 0")),
    }
}

/// One measured row and the round it came from.
struct Measured {
    round: usize,
    row: Row,
}

pub fn run() -> Result<(), String> {
    phases::check_network()?;
    let t_all = Instant::now();
    let rounds = rounds()?;
    let (cpp_bin, cpp_env) = cpp_peer()?;
    let setup = Setup::new()?;
    let mut probe = setup.probe()?;
    let mut tags = Tags(1000);
    let mut out: Vec<Measured> = Vec::new();
    let mut notes = Vec::new();
    // The node's achieved_wrench is timed only when the probe reads it.
    let timed_achieved = setup.node_readers == NodeReaders::All;
    let push = |round: usize, rows: Vec<Row>, out: &mut Vec<Measured>| {
        out.extend(
            rows.into_iter()
                .filter(|row| timed_achieved || row.subject != Subject::NodeAchieved)
                .map(|row| Measured { round, row }),
        );
    };
    for round in 1..=rounds {
        println!("round {round} of {rounds}");
        let (mut node, _) = phases::start_node(&setup, &mut probe, &mut tags)?;
        let mut rows = Vec::new();
        rate_scenarios(
            &mut probe,
            Subject::Node,
            Some(node.pid()),
            &mut tags,
            &mut rows,
        );
        node.check_alive()?;
        phases::stop_node(node, &mut notes);
        push(round, rows, &mut out);

        let mut cmd = Command::new("bash");
        cmd.arg("-c")
            .arg(format!(
                ". \"$1\" && exec {}\"$2\" --ros-args -r __ns:=/cpp",
                setup.peer_exec()
            ))
            .arg("peer")
            .arg(&cpp_env)
            .arg(&cpp_bin);
        if let Ok(venv) = std::env::var("LATENCY_CPP_VENV") {
            cmd.env("VENV", venv);
        }
        setup.ros_env(&mut cmd);
        let mut cpp = spawn("rclcpp peer (peer_alloc)", cmd, setup.log("rclcpp"))?;
        let h = handshake(
            &mut probe,
            Subject::Cpp,
            tags.next(),
            PEER_UP_TIMEOUT,
            Some(&mut cpp),
        )?;
        println!(
            "rclcpp peer answers wrenches (after {:.2} s)",
            h.as_secs_f64()
        );
        let mut rows = Vec::new();
        rate_scenarios(
            &mut probe,
            Subject::Cpp,
            Some(cpp.pid()),
            &mut tags,
            &mut rows,
        );
        cpp.check_alive()?;
        if let Err(e) = cpp.stop() {
            notes.push(e);
        }
        push(round, rows, &mut out);

        let mut rows = Vec::new();
        phases::peer(&setup, &mut probe, &mut tags, &mut rows, &mut notes)?;
        push(round, rows, &mut out);
    }
    print!("{}", render(&out, &notes, probe.publish_errors, t_all));
    Ok(())
}

fn ratio(a: Option<Duration>, b: Option<Duration>) -> Option<f64> {
    Some(a?.as_secs_f64() / b?.as_secs_f64())
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

fn fmt_ratio(r: Option<f64>) -> String {
    r.map_or("-".into(), |r| format!("{r:.2}"))
}

fn render(out: &[Measured], notes: &[String], publish_errors: u64, t_all: Instant) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(s, "\n| round | scenario | subject (output timed) | sent | answered | p50 (µs) | p99 (µs) | max (µs) | drops (> {} ms or none) | node skipped |", DROP_AFTER.as_millis());
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for m in out {
        let r = &m.row;
        let output = match r.subject {
            Subject::Node | Subject::Peer => "thrust_command",
            _ => "achieved_wrench",
        };
        let label = match r.subject {
            Subject::NodeAchieved => "node".to_string(),
            s => s.label().to_string(),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {label} ({output}) | {} | {} | {} | {} | {} | {} | {} |",
            m.round,
            r.scenario,
            r.sent,
            r.answered,
            fmt_us(r.p50),
            fmt_us(r.p99),
            fmt_us(r.max),
            r.drops,
            r.skipped.map_or("-".into(), |k| k.to_string()),
        );
    }
    let _ = writeln!(s, "\nnode / rclcpp peer, per round (median):");
    for scenario in ["400 Hz", "1 kHz"] {
        for (node, what) in [
            (Subject::Node, "thrust_command"),
            (Subject::NodeAchieved, "achieved_wrench"),
        ] {
            let mut p50 = Vec::new();
            let mut p99 = Vec::new();
            let rounds = out.iter().map(|m| m.round).max().unwrap_or(0);
            for round in 1..=rounds {
                let find = |s: Subject| {
                    out.iter()
                        .find(|m| {
                            m.round == round
                                && m.row.subject == s
                                && m.row.scenario.starts_with(scenario)
                        })
                        .map(|m| &m.row)
                };
                let (Some(n), Some(c)) = (find(node), find(Subject::Cpp)) else {
                    continue;
                };
                if let Some(r) = ratio(n.p50, c.p50) {
                    p50.push(r);
                }
                if let Some(r) = ratio(n.p99, c.p99) {
                    p99.push(r);
                }
            }
            let list = |v: &[f64]| {
                v.iter()
                    .map(|r| format!("{r:.2}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let _ = writeln!(
                s,
                "  {scenario}, node's {what}: p50 {} ({}), p99 {} ({})",
                list(&p50),
                fmt_ratio(median(p50.clone())),
                list(&p99),
                fmt_ratio(median(p99.clone())),
            );
        }
    }
    let _ = writeln!(
        s,
        "\nwhere the time goes, p50 / p99 per leg in µs (median over rounds): probe publish -> subject publish (the DDS source timestamp of the reply) | -> probe's RustDDS receives it | -> probe's thread takes it"
    );
    for scenario in ["400 Hz", "1 kHz"] {
        for subject in [
            Subject::Node,
            Subject::NodeAchieved,
            Subject::Cpp,
            Subject::Peer,
        ] {
            let legs: Vec<LegStats> = out
                .iter()
                .filter(|m| m.row.subject == subject && m.row.scenario.starts_with(scenario))
                .filter_map(|m| m.row.legs)
                .collect();
            if legs.is_empty() {
                continue;
            }
            let leg = |f: fn(&LegStats) -> (f64, f64)| {
                let p50 = median(legs.iter().map(|l| f(l).0).collect()).unwrap_or(f64::NAN);
                let p99 = median(legs.iter().map(|l| f(l).1).collect()).unwrap_or(f64::NAN);
                format!("{p50:.0} / {p99:.0}")
            };
            let _ = writeln!(
                s,
                "  {scenario} {:<24} {:>14} | {:>14} | {:>14}",
                subject.label(),
                leg(|l| l.to_write),
                leg(|l| l.to_receive),
                leg(|l| l.to_take),
            );
        }
    }
    let _ = writeln!(
        s,
        "\nthe subject's threads, per wrench (median over rounds): µs on a CPU, µs woken but waiting for one, wake-ups"
    );
    for scenario in ["400 Hz", "1 kHz"] {
        for subject in [Subject::Node, Subject::Cpp, Subject::Peer] {
            let rows: Vec<&Row> = out
                .iter()
                .filter(|m| m.row.subject == subject && m.row.scenario.starts_with(scenario))
                .map(|m| &m.row)
                .collect();
            let Some(first) = rows.first() else { continue };
            let mut parts = Vec::new();
            let (mut cpu_all, mut wait_all) = (0.0, 0.0);
            for t in &first.threads {
                let of = |f: fn(&ThreadUse) -> f64| {
                    median(
                        rows.iter()
                            .filter_map(|r| r.threads.iter().find(|u| u.name == t.name).map(f))
                            .collect(),
                    )
                    .unwrap_or(f64::NAN)
                };
                let (cpu, wait, runs) = (of(|u| u.on_cpu_us), of(|u| u.waiting_us), of(|u| u.runs));
                cpu_all += cpu;
                wait_all += wait;
                parts.push(format!("{} {cpu:.1} / {wait:.1} / {runs:.2}", t.name));
            }
            let _ = writeln!(
                s,
                "  {scenario} {}: all threads {cpu_all:.1} µs on a CPU, {wait_all:.1} µs waiting; {}",
                subject.label(),
                parts.join("; ")
            );
        }
    }
    let _ = writeln!(
        s,
        "\nreplies over {} ms: how many, and the {SLOWEST_LISTED} slowest (s after the scenario's first wrench: latency in ms):",
        crate::measure::SLOW.as_millis()
    );
    for m in out {
        let r = &m.row;
        if r.slow.is_empty() || r.subject == Subject::NodeAchieved {
            continue;
        }
        let mut slowest = r.slow.clone();
        slowest.sort_by(|a, b| b.1.cmp(&a.1));
        slowest.truncate(SLOWEST_LISTED);
        slowest.sort_by(|a, b| a.0.total_cmp(&b.0));
        let list: Vec<String> = slowest
            .iter()
            .map(|(t, l)| format!("{t:.3}:{:.1}", l.as_secs_f64() * 1e3))
            .collect();
        let _ = writeln!(
            s,
            "  round {} {} {}: {} over; {}",
            m.round,
            r.scenario,
            r.subject.label(),
            r.slow.len(),
            list.join(" ")
        );
    }
    for n in notes {
        let _ = writeln!(s, "note: {n}");
    }
    if publish_errors > 0 {
        let _ = writeln!(
            s,
            "note: {publish_errors} wrenches could not be published by the probe"
        );
    }
    let _ = writeln!(s, "total {:.1} s", t_all.elapsed().as_secs_f64());
    s
}
