//! End-to-end latency of the `thrust_allocator` node over DDS, with the rclpy allocator of
//! `tests/ros2/peer_node.py` measured the same way as the peer. A measurement, not a test:
//! targets are checked and printed, but only a broken set-up (a process that never comes up,
//! a timeout) makes it exit non-zero.
//!
//! ```text
//! cargo build --release && cargo bench --bench latency --no-run   # outside: may fetch crates
//! tests/ros2/netns.sh cargo bench --bench latency                # loopback-only namespace
//! ```
//!
//! A Rust ros2-client probe (its own DDS participant, loopback only) publishes
//! `geometry_msgs/msg/WrenchStamped` on `wrench` (reliable, keep-last 10, like `ros2 topic pub`),
//! every message with a unique `header.stamp` (`sec` = phase tag, `nanosec` = sequence number),
//! and matches the `thrust_command` replies by stamp: latency = receipt of the command minus
//! the instant just before `publish`. A wrench with no command within [`DROP_AFTER`] is a drop.
//!
//! Phases, in order (about 3 min in all):
//! 1. the node (the built binary, `--ros-args --params-file params/ukwial.yaml`, a domain of
//!    its own): 400 Hz and 1 kHz, each 5 s after a 1 s warm-up;
//! 2. a 10 kHz flood for 2 s: latency of the commands that came back, and the node's
//!    `skipped_count` (from `allocation_status`): the node acts on the newest wrench, at most
//!    1250 a second (its allocation budget, `src/ros/pacer.rs`);
//! 3. VmRSS of the node at start and under the 10 kHz flood, every 10⁵ wrenches until 10⁶
//!    (cumulative, all phases; ~110 s), then 400 Hz for 5 s again (nothing may be lost);
//! 4. the rclpy peer (venv of `tests/ros2/setup_env.sh`, namespace `/bench`), after the node
//!    is stopped: 400 Hz and 1 kHz as in 1. Skipped, with a note, if the venv is missing.
//!
//! The probe's readers are reliable unless `LATENCY_READER_QOS=best_effort`. Then one table.
//! `cargo test --all-targets` runs this binary without `--bench`: it then only says so and
//! exits.
//!
//! With `-- --memory` it runs phases 1 to 3 only (the node's memory; about 2.5 min). With
//! `-- --soak` it runs the soak instead (`soak`: 400 Hz for 30 min with a parameter change
//! every 10 s, one row per minute; `LATENCY_SOAK_MINUTES` shortens it):
//!
//! ```text
//! tests/ros2/netns.sh cargo bench --bench latency -- --soak
//! ```
//!
//! With `-- --cpp` it compares the node with a C++ rclcpp node instead, in alternated rounds
//! (`versus`; the peer is built by `tests/benches/rclcpp_peer/build.sh`):
//!
//! ```text
//! tests/ros2/netns.sh cargo bench --bench latency -- --cpp
//! ```
//!
//! Modules: `msgs` (the probe's own message mirrors, an independent check of the node's wire
//! format), `probe` (the DDS participants and their receiver threads), `procs` (the
//! processes measured), `soak` (the soak), `measure` (schedules and latency rows), `phases` (one function per
//! phase above), `report` (the table and the targets) and `versus` (the rclcpp comparison).

mod measure;
mod msgs;
mod phases;
mod probe;
mod procs;
mod report;
mod soak;
mod versus;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use measure::Tags;

// ----------------------------------------------------------------------------- settings

/// A wrench with no command within this is a drop.
const DROP_AFTER: Duration = Duration::from_millis(100);
const WARM_UP: Duration = Duration::from_secs(1);
const MEASURE: Duration = Duration::from_secs(5);
const FLOOD_RATE: f64 = 10_000.0;
const FLOOD_FOR: Duration = Duration::from_secs(2);
/// Cumulative wrenches sent to the node at which its RSS is read (besides at start).
const RSS_AT: [u64; 2] = [100_000, 1_000_000];
/// RSS phase (a flood at `FLOOD_RATE`): VmRSS is read every this many wrenches.
const RSS_CHUNK: u64 = 100_000;
/// Bound of the RSS phase (10⁶ wrenches take ~110 s at the ~9 kHz the probe reaches).
const RSS_PHASE_LIMIT: Duration = Duration::from_secs(400);
const NODE_UP_TIMEOUT: Duration = Duration::from_secs(20);
const PEER_UP_TIMEOUT: Duration = Duration::from_secs(40);
const STOP_TIMEOUT: Duration = Duration::from_secs(5);

// Targets, checked at the end.
const TARGET_P50: Duration = Duration::from_micros(200);
const TARGET_P99: Duration = Duration::from_millis(2);
const TARGET_RATIO: f64 = 0.5;
const TARGET_RSS_KB: u64 = 30 * 1024;
/// "Flat": RSS after 10⁶ wrenches at most this much above RSS after 10⁵.
const FLAT_KB: u64 = 1024;

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// What the probe's RustDDS logs, on stderr: errors, or the level `LATENCY_DDS_LOG` names
/// (`warn`, `info`, `debug`). Without it a RustDDS thread that gives up says so nowhere.
struct DdsLog;

impl log::Log for DdsLog {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::max_level()
    }
    fn log(&self, r: &log::Record) {
        if self.enabled(r.metadata()) {
            eprintln!(
                "probe DDS {} [{}] {}: {}",
                r.level(),
                std::thread::current().name().unwrap_or("?"),
                r.target(),
                r.args()
            );
        }
    }
    fn flush(&self) {}
}

fn dds_log() {
    let level = std::env::var("LATENCY_DDS_LOG")
        .ok()
        .and_then(|v| v.parse::<log::LevelFilter>().ok())
        .unwrap_or(log::LevelFilter::Error);
    if log::set_logger(&DdsLog).is_ok() {
        log::set_max_level(level);
    }
}

fn main() {
    dds_log();
    if !std::env::args().any(|a| a == "--bench") {
        println!(
            "latency: a measurement; run it with `tests/ros2/netns.sh cargo bench --bench latency`"
        );
        return;
    }
    let result = if std::env::args().any(|a| a == "--soak") {
        soak::run()
    } else if std::env::args().any(|a| a == "--cpp") {
        versus::run()
    } else if std::env::args().any(|a| a == "--memory") {
        run_memory()
    } else {
        run()
    };
    match result {
        Ok(()) => {}
        Err(e) => {
            eprintln!("latency: ERROR: {e}");
            std::process::exit(1);
        }
    }
}

/// `--memory`: the node's phases that concern memory only (start, 400 Hz and 1 kHz, the
/// flood, the RSS phase, 400 Hz after it), then the report without the peer.
fn run_memory() -> Result<(), String> {
    phases::check_network()?;
    let t_all = Instant::now();
    let setup = phases::Setup::new()?;
    setup.counting_skips()?;
    let mut probe = setup.probe()?;
    let mut tags = Tags(1000);
    let mut rows = Vec::new();
    let mut notes =
        vec!["--memory: the one-hop floor and the rclpy peer were not measured".to_string()];
    let (mut node, rss_start) = phases::start_node(&setup, &mut probe, &mut tags)?;
    let rss_after_rates = phases::node_rates(&mut probe, &mut node, &mut tags, &mut rows)?;
    let flood = phases::flood(&mut probe, &mut node, &mut tags, &mut rows)?;
    let rss = phases::rss(&mut probe, &mut node, &mut tags, rss_start)?;
    phases::after_flood(&mut probe, &mut node, &mut tags, &mut rows)?;
    let node_status = probe.col.status;
    phases::stop_node(node, &mut notes);
    let results = report::Results {
        rows,
        notes,
        rss_after_rates,
        flood,
        rss,
        node_status,
        peer_ran: false,
        publish_errors: probe.publish_errors,
    };
    print!("{}", report::render(&results, setup.reader_qos, t_all));
    Ok(())
}

/// The phases in order, then the report.
fn run() -> Result<(), String> {
    phases::check_network()?;
    let t_all = Instant::now();
    let setup = phases::Setup::new()?;
    setup.counting_skips()?;
    let mut probe = setup.probe()?;
    let mut tags = Tags(1000);
    let mut rows = Vec::new();
    let mut notes = Vec::new();

    phases::hop_floor(&mut probe, &mut tags, &mut rows)?;
    let (mut node, rss_start) = phases::start_node(&setup, &mut probe, &mut tags)?;
    let rss_after_rates = phases::node_rates(&mut probe, &mut node, &mut tags, &mut rows)?;
    let flood = phases::flood(&mut probe, &mut node, &mut tags, &mut rows)?;
    let rss = phases::rss(&mut probe, &mut node, &mut tags, rss_start)?;
    phases::after_flood(&mut probe, &mut node, &mut tags, &mut rows)?;
    let node_status = probe.col.status;
    phases::stop_node(node, &mut notes);
    let peer_ran = phases::peer(&setup, &mut probe, &mut tags, &mut rows, &mut notes)?;

    let results = report::Results {
        rows,
        notes,
        rss_after_rates,
        flood,
        rss,
        node_status,
        peer_ran,
        publish_errors: probe.publish_errors,
    };
    print!("{}", report::render(&results, setup.reader_qos, t_all));
    Ok(())
}
