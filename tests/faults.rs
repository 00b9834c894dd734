//! Network faults between the autopilot (the probe, on "topside") and the node (on the
//! "vehicle"): loss, delay with jitter, duplication, reordering, a partition and its heal,
//! the autopilot's and the node's restarts, and a second publisher on `wrench`.
//!
//! The faults come from tests/ros2/impair_link.py, a layer-2 forwarder in a "link"
//! namespace between the two hosts (`ROV_LINK_IMPAIR=1 tests/ros2/twohost.sh`), which
//! stands in for `tc netem`: this machine's kernel has no sch_netem. The tests that need it
//! say SKIPPED and pass when run without it (the loopback tier of `cargo test`); the
//! restarts and the second publisher need no impairment and run in every tier. The link is
//! shared by the tests of this process, so they take turns (`LINK_LOCK`).
//!
//! Every wrench is stamped with the wall clock at publication (both hosts share it), so the
//! stamps of the node's commands can be compared with the instants the probe acted at.

#![cfg(feature = "node")]

#[allow(dead_code)] // the shared harness: this file uses part of it
mod support;

use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use rov_thrust_allocator::params::parse_params_yaml;
use rov_thrust_allocator::ros::msgs::*;
use rov_thrust_allocator::Config;
use support::{qos, start, unique_ns, Probe, DISCOVERY_TIMEOUT};

/// Body frame of params/ukwial.yaml.
const FRAME: &str = "base_link_frd";
/// The node's watchdog period (`ros::node::TICK_PERIOD`).
const TICK: Duration = rov_thrust_allocator::ros::node::TICK_PERIOD;
/// Allowed on top of `wrench_timeout + TICK` for the zero command's stamp: the wrench's
/// way across the link and the scheduling of a node on a shared, loaded machine.
const WATCHDOG_SLACK: Duration = Duration::from_millis(60);

static LINK_LOCK: Mutex<()> = Mutex::new(());

fn take_turn() -> MutexGuard<'static, ()> {
    LINK_LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

// ------------------------------------------------------------------------------- the link

/// The impairing link's control and counters (`ROV_LINK_CTL`, `ROV_LINK_STATS`).
struct Link {
    ctl: PathBuf,
    stats: PathBuf,
}

impl Link {
    /// The link of `ROV_LINK_IMPAIR=1 tests/ros2/twohost.sh`, or `None` (and a SKIPPED line).
    fn for_test(test: &str) -> Option<Link> {
        let link = Link::if_any();
        if link.is_none() {
            eprintln!(
                "faults::{test}: SKIPPED: needs the impairing link (ROV_LINK_IMPAIR=1 tests/ros2/twohost.sh)"
            );
        }
        link
    }

    /// The impairing link, made clean, if this tier has one.
    fn if_any() -> Option<Link> {
        match (
            std::env::var_os("ROV_LINK_CTL"),
            std::env::var_os("ROV_LINK_STATS"),
        ) {
            (Some(ctl), Some(stats)) => {
                let link = Link {
                    ctl: ctl.into(),
                    stats: stats.into(),
                };
                link.set("");
                Some(link)
            }
            _ => None,
        }
    }

    /// Puts `words` (impair_link.py's `key=value` words; "" = clean) in force and waits
    /// until the forwarder reports them.
    fn set(&self, words: &str) {
        let tmp = self.ctl.with_extension("tmp");
        std::fs::write(&tmp, words).expect("write the link control file");
        std::fs::rename(&tmp, &self.ctl).expect("replace the link control file");
        let want = words
            .split_whitespace()
            .map(|w| {
                let (k, v) = w.split_once('=').expect("key=value");
                (k.to_string(), v.parse::<f64>().expect("a number"))
            })
            .collect::<Vec<_>>();
        let deadline = Instant::now() + Duration::from_secs(3);
        loop {
            let control = &self.stats()["control"];
            let in_force = control.as_object().is_some_and(|c| {
                c.iter().all(|(k, v)| {
                    let wanted = want.iter().find(|(w, _)| w == k).map_or(0.0, |(_, x)| *x);
                    v.as_f64() == Some(wanted)
                })
            });
            if in_force {
                return;
            }
            assert!(
                Instant::now() < deadline,
                "the link forwarder did not take '{words}' within 3 s (its control: {control})"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// The forwarder's counters (`a_to_b` = topside to vehicle).
    fn stats(&self) -> serde_json::Value {
        let text = std::fs::read_to_string(&self.stats).unwrap_or_default();
        serde_json::from_str(&text).unwrap_or(serde_json::Value::Null)
    }

    fn counter(&self, direction: &str, name: &str) -> u64 {
        self.stats()[direction][name].as_u64().unwrap_or(0)
    }
}

// ------------------------------------------------------------------------------- helpers

fn stamp_now() -> Time {
    let d = SystemTime::now().duration_since(UNIX_EPOCH).expect("clock");
    Time {
        sec: d.as_secs() as i32,
        nanosec: d.subsec_nanos(),
    }
}

fn secs(t: Time) -> f64 {
    t.sec as f64 + t.nanosec as f64 * 1e-9
}

fn key(t: Time) -> (i32, u32) {
    (t.sec, t.nanosec)
}

/// The i-th wrench of a test: a slowly turning demand that saturates now and then.
fn demand(i: usize, stamp: Time) -> WrenchStamped {
    let a = i as f64 / 40.0;
    WrenchStamped {
        header: Header {
            stamp,
            frame_id: FRAME.into(),
        },
        wrench: Wrench::from_array(&[
            400.0 * a.sin(),
            120.0 * a.cos(),
            50.0,
            0.0,
            0.0,
            30.0 * (2.0 * a).sin(),
        ]),
    }
}

/// (min, max) thrust per thruster of params/ukwial.yaml, in `thruster_names` order.
fn limits() -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(support::ukwial()).expect("read params/ukwial.yaml");
    let map = parse_params_yaml(&text, "thrust_allocator", "/").expect("ukwial params");
    let config = Config::from_params(&map).expect("ukwial config");
    config
        .thrusters
        .iter()
        .map(|t| (t.min_thrust, t.max_thrust))
        .collect()
}

fn is_zero(c: &ThrustCommand) -> bool {
    c.thrust.iter().all(|f| *f == 0.0)
}

fn diag_value(s: &DiagnosticStatus, key: &str) -> Option<String> {
    s.values
        .iter()
        .find(|kv| kv.key == key)
        .map(|kv| kv.value.clone())
}

/// What one impaired run sent and saw.
struct Run {
    sent: Vec<Time>,
    commands: Vec<ThrustCommand>,
    statuses: Vec<AllocationStatus>,
}

/// Publishes wrenches at `rate_hz` for `duration` through the link as `words` make it,
/// then cleans the link and collects what followed for a second.
fn impaired_run(p: &mut Probe, link: &Link, words: &str, rate_hz: f64, duration: Duration) -> Run {
    // The node must be answering first (discovery over a clean link).
    let first = demand(0, stamp_now());
    p.command_for(&first, "no thrust_command before the link was impaired");
    link.set(words);
    let from = Instant::now();
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let mut sent = Vec::new();
    let mut next = Instant::now();
    while from.elapsed() < duration {
        if Instant::now() >= next {
            let stamp = stamp_now();
            let _ = p.wrench.publish(demand(sent.len() + 1, stamp));
            sent.push(stamp);
            next += period;
        }
        p.pump();
        std::thread::sleep(Duration::from_micros(500));
    }
    link.set("");
    let settle = Instant::now();
    while settle.elapsed() < Duration::from_secs(1) {
        p.pump();
        std::thread::sleep(Duration::from_millis(5));
    }
    let commands = p.commands.since(from).cloned().collect();
    let statuses = p.statuses.since(from).cloned().collect();
    Run {
        sent,
        commands,
        statuses,
    }
}

/// What holds under every fault: finite thrust within limits; the commands' stamps never go
/// back (each allocated wrench is newer than the last); no command for a wrench reported
/// stale. Returns (allocated wrenches, stale count of the last status).
fn check_run(run: &Run, what: &str) -> (usize, u64) {
    let limits = limits();
    for c in &run.commands {
        for (i, (f, (lo, hi))) in c.thrust.iter().zip(&limits).enumerate() {
            assert!(
                f.is_finite() && *f >= lo - 1e-9 && *f <= hi + 1e-9,
                "{what}: thruster {} thrust {f} N outside [{lo}, {hi}] N or not finite",
                c.name[i]
            );
        }
    }
    for w in run.commands.windows(2) {
        assert!(
            key(w[1].header.stamp) >= key(w[0].header.stamp),
            "{what}: a command for stamp {} s followed one for {} s: the thrusters went back in time",
            secs(w[1].header.stamp),
            secs(w[0].header.stamp)
        );
    }
    let stale: Vec<(i32, u32)> = run
        .statuses
        .iter()
        .filter(|s| s.status_text.starts_with("stale wrench"))
        .map(|s| key(s.header.stamp))
        .collect();
    let commanded: std::collections::BTreeSet<(i32, u32)> =
        run.commands.iter().map(|c| key(c.header.stamp)).collect();
    for s in &stale {
        assert!(
            !commanded.contains(s),
            "{what}: the wrench stamped {s:?} was reported stale and yet allocated"
        );
    }
    let sent: std::collections::BTreeSet<(i32, u32)> = run.sent.iter().map(|t| key(*t)).collect();
    let allocated = commanded.intersection(&sent).count();
    let stale_count = run.statuses.last().map_or(0, |s| s.stale_count);
    eprintln!(
        "faults: {what}: {} wrenches sent, {allocated} allocated, {} stale reported, stale_count {stale_count}, {} commands",
        run.sent.len(),
        stale.len(),
        run.commands.len()
    );
    (allocated, stale_count)
}

fn node_and_probe(test: &str, extra: &[&str]) -> (support::NodeUnderTest, Probe) {
    let ns = unique_ns(test);
    let node = start(&ns, extra);
    let p = Probe::new(&ns, qos());
    (node, p)
}

// --------------------------------------------------------------------------------- tests

#[test]
fn five_and_twenty_percent_loss_keep_thrust_finite_within_limits_and_in_order() {
    let _turn = take_turn();
    let Some(link) = Link::for_test("loss") else {
        return;
    };
    for loss in [5.0, 20.0] {
        let (node, mut p) = node_and_probe(&format!("loss{loss}"), &[]);
        let dropped_before = link.counter("a_to_b", "dropped");
        let run = impaired_run(
            &mut p,
            &link,
            &format!("loss={loss}"),
            100.0,
            Duration::from_secs(3),
        );
        let dropped = link.counter("a_to_b", "dropped") - dropped_before;
        let (allocated, _) = check_run(&run, &format!("{loss}% loss"));
        eprintln!("faults: {loss}% loss: the link dropped {dropped} frames towards the vehicle");
        assert!(dropped > 0, "the link dropped nothing at {loss}% loss");
        // Best-effort wrenches are lost with their frames; at most 20 % of them, and a
        // lost one's frame may carry others: more than half must get through.
        assert!(
            allocated * 2 > run.sent.len(),
            "{loss}% loss: only {allocated} of {} wrenches allocated",
            run.sent.len()
        );
        node.shutdown().expect("clean shutdown");
    }
}

#[test]
fn delay_with_jitter_reorders_and_stale_wrenches_are_counted_not_allocated() {
    let _turn = take_turn();
    let Some(link) = Link::for_test("delay") else {
        return;
    };
    let (node, mut p) = node_and_probe("delay", &[]);
    let run = impaired_run(
        &mut p,
        &link,
        "delay_ms=50 jitter_ms=20",
        100.0,
        Duration::from_secs(3),
    );
    let (allocated, stale) = check_run(&run, "50 ms ± 20 ms delay");
    assert!(allocated > run.sent.len() / 4, "{allocated} allocated");
    // 10 ms apart with ±20 ms of jitter: wrenches overtake each other.
    assert!(
        stale > 0,
        "no stale wrench counted under ±20 ms jitter at 100 Hz"
    );
    node.shutdown().expect("clean shutdown");
}

#[test]
fn duplicated_frames_allocate_each_wrench_at_most_once() {
    let _turn = take_turn();
    let Some(link) = Link::for_test("duplication") else {
        return;
    };
    let (node, mut p) = node_and_probe("dup", &[]);
    let dup_before = link.counter("a_to_b", "duplicated");
    let run = impaired_run(&mut p, &link, "dup=30", 100.0, Duration::from_secs(3));
    let duplicated = link.counter("a_to_b", "duplicated") - dup_before;
    assert!(duplicated > 0, "the link duplicated nothing");
    let (allocated, _) = check_run(&run, "30% duplication");
    let mut stamps: Vec<(i32, u32)> = run.commands.iter().map(|c| key(c.header.stamp)).collect();
    let n = stamps.len();
    stamps.dedup();
    assert_eq!(
        stamps.len(),
        n,
        "a wrench was allocated twice ({duplicated} frames duplicated)"
    );
    assert!(
        allocated * 10 >= run.sent.len() * 9,
        "{allocated} allocated"
    );
    eprintln!("faults: 30% duplication: {duplicated} frames duplicated towards the vehicle, each wrench allocated once");
    node.shutdown().expect("clean shutdown");
}

#[test]
fn reordered_wrenches_are_counted_stale_and_never_drive_the_thrusters_back_in_time() {
    let _turn = take_turn();
    let Some(link) = Link::for_test("reorder") else {
        return;
    };
    let (node, mut p) = node_and_probe("reorder", &[]);
    let held_before = link.counter("a_to_b", "held_back");
    let run = impaired_run(
        &mut p,
        &link,
        "reorder=25 reorder_ms=30",
        100.0,
        Duration::from_secs(3),
    );
    let held = link.counter("a_to_b", "held_back") - held_before;
    let (allocated, stale) = check_run(&run, "25% reordered by 30 ms");
    eprintln!(
        "faults: 25% reordered by 30 ms: the link held back {held} frames towards the vehicle"
    );
    assert!(held > 0, "the link held nothing back");
    assert!(
        stale > 0,
        "no stale wrench counted with 25% of frames 30 ms late"
    );
    assert!(allocated > run.sent.len() / 2, "{allocated} allocated");
    node.shutdown().expect("clean shutdown");
}

#[test]
fn a_two_second_partition_zeroes_thrust_within_the_timeout_and_heals_within_a_second() {
    let _turn = take_turn();
    let Some(link) = Link::for_test("partition") else {
        return;
    };
    const TIMEOUT: f64 = 0.3;
    let (node, mut p) = node_and_probe("partition", &["-p", "wrench_timeout:=0.3"]);
    p.command_for(
        &demand(0, stamp_now()),
        "no thrust_command before the partition",
    );
    let period = Duration::from_millis(20);
    let mut next = Instant::now();
    let mut i = 1;
    let mut publish_for = |p: &mut Probe, d: Duration| {
        let until = Instant::now() + d;
        while Instant::now() < until {
            if Instant::now() >= next {
                let _ = p.wrench.publish(demand(i, stamp_now()));
                i += 1;
                next += period;
            }
            p.pump();
            std::thread::sleep(Duration::from_millis(1));
        }
    };
    publish_for(&mut p, Duration::from_secs(1));
    let cut_stamp = stamp_now();
    link.set("partition=1");
    publish_for(&mut p, Duration::from_secs(2));
    // The forwarder takes a new control within 10 ms of its writing: the heal is timed
    // from the writing (so a late pick-up counts against the node).
    let healed = Instant::now();
    let healed_stamp = stamp_now();
    link.set("");
    publish_for(&mut p, Duration::from_secs(2));

    // The node's side, from the stamps of what it published (retransmitted after the heal):
    // the last wrench it allocated before the cut, then its zero command.
    let commands: Vec<ThrustCommand> = p.commands.got.iter().map(|(_, c)| c.clone()).collect();
    let last_before = commands
        .iter()
        .filter(|c| !is_zero(c) && key(c.header.stamp) < key(healed_stamp))
        .map(|c| c.header.stamp)
        .max_by_key(|t| key(*t))
        .expect("no command allocated before the partition");
    assert!(
        key(last_before) <= key(cut_stamp) || secs(last_before) - secs(cut_stamp) < 0.05,
        "a wrench published during the partition was allocated before the heal"
    );
    let zero = commands
        .iter()
        .find(|c| is_zero(c) && key(c.header.stamp) > key(last_before))
        .expect(
            "no zero thrust_command after the link went quiet (none retransmitted after the heal)",
        );
    let quiet_to_zero = secs(zero.header.stamp) - secs(last_before);
    let bound = TIMEOUT + TICK.as_secs_f64() + WATCHDOG_SLACK.as_secs_f64();
    eprintln!(
        "faults: partition: zero thrust {:.3} s after the last wrench allocated (wrench_timeout {TIMEOUT} s + tick {} s)",
        quiet_to_zero,
        TICK.as_secs_f64()
    );
    assert!(
        quiet_to_zero <= bound,
        "zero thrust came {quiet_to_zero:.3} s after the link went quiet, more than wrench_timeout + one tick (+{} s slack) = {bound:.3} s",
        WATCHDOG_SLACK.as_secs_f64()
    );
    let watchdog = p.statuses.got.iter().any(|(_, s)| {
        s.status == AllocationStatus::STATUS_WATCHDOG && key(s.header.stamp) > key(last_before)
    });
    assert!(watchdog, "no STATUS_WATCHDOG during the partition");
    // The probe's side: allocation of a wrench published after the heal.
    let resumed = p
        .commands
        .got
        .iter()
        .find(|(at, c)| *at >= healed && !is_zero(c) && key(c.header.stamp) >= key(healed_stamp))
        .map(|(at, _)| at.duration_since(healed))
        .expect("no allocation after the heal");
    eprintln!(
        "faults: partition: allocation resumed {:.3} s after the heal",
        resumed.as_secs_f64()
    );
    assert!(
        resumed <= Duration::from_secs(1),
        "allocation resumed {resumed:?} after the heal, more than 1 s"
    );
    node.shutdown().expect("clean shutdown");
}

#[test]
fn the_autopilot_restarting_with_an_earlier_clock_is_allocated_again_after_the_watchdog() {
    let _turn = take_turn();
    // A clean link where there is one: this test needs no impairment.
    let _link = Link::if_any();
    let ns = unique_ns("autopilot");
    let node = start(&ns, &["-p", "wrench_timeout:=0.3"]);
    let mut first = Probe::new(&ns, qos());
    first.command_for(
        &demand(0, stamp_now()),
        "no thrust_command for the first autopilot",
    );
    drop(first);
    // The autopilot's process restarts: a new participant, and a clock that starts over
    // (sim time), so every wrench of it is older than the last one allocated.
    let restarted_at = Instant::now();
    let mut second = Probe::new(&ns, qos());
    let mut msg = demand(7, Time { sec: 1, nanosec: 0 });
    let cmd = second.until(
        None,
        DISCOVERY_TIMEOUT,
        "no thrust_command for the restarted autopilot's wrench",
        |p| {
            let _ = p.wrench.publish(msg.clone());
            p.commands.latest(msg.header.stamp)
        },
    );
    assert!(!is_zero(&cmd));
    eprintln!(
        "faults: autopilot restart: allocated again {:.3} s after the restart",
        restarted_at.elapsed().as_secs_f64()
    );
    // The node allocates the new stream in order from there on.
    msg.header.stamp.sec = 2;
    second.command_for(
        &msg,
        "no thrust_command for the restarted autopilot's next wrench",
    );
    // And counts one publisher again once the first one's participant is gone.
    second.until(
        None,
        Duration::from_secs(15),
        "the diagnostics never counted 1 publisher on wrench after the restart",
        |p| {
            let _ = p.wrench.publish(msg.clone());
            p.diagnostics.got.iter().rev().take(1).find_map(|(_, d)| {
                (diag_value(&d.status[0], "wrench_publishers").as_deref() == Some("1"))
                    .then_some(())
            })
        },
    );
    node.shutdown().expect("clean shutdown");
}

#[test]
fn a_restarted_node_is_seen_again_and_its_first_command_is_zero() {
    let _turn = take_turn();
    // A clean link where there is one: this test needs no impairment.
    let _link = Link::if_any();
    let ns = unique_ns("noderestart");
    let node = start(&ns, &["-p", "wrench_timeout:=0.3"]);
    let mut p = Probe::new(&ns, qos());
    let before = p.command_for(
        &demand(3, stamp_now()),
        "no thrust_command before the restart",
    );
    assert!(!is_zero(&before));
    node.shutdown().expect("clean shutdown");
    let restart_stamp = stamp_now();
    let restarted = Instant::now();
    let node = start(&ns, &["-p", "wrench_timeout:=0.3"]);
    // No wrench is sent until the new node is seen: whatever it commands first is its own.
    let first = p.until(
        None,
        DISCOVERY_TIMEOUT,
        "the probe never saw the restarted node",
        |p| {
            p.commands
                .since(restarted)
                .find(|c| key(c.header.stamp) > key(restart_stamp))
                .cloned()
        },
    );
    assert!(
        is_zero(&first),
        "the restarted node's first command is not zero: {:?}",
        first.thrust
    );
    let status = p.until(
        None,
        Duration::from_secs(5),
        "no status from the restarted node",
        |p| {
            p.statuses
                .since(restarted)
                .find(|s| key(s.header.stamp) > key(restart_stamp))
                .cloned()
        },
    );
    assert_eq!(
        status.status,
        AllocationStatus::STATUS_IDLE,
        "{}",
        status.status_text
    );
    eprintln!(
        "faults: node restart: seen again {:.3} s after the restart, first command zero (STATUS_IDLE)",
        restarted.elapsed().as_secs_f64()
    );
    let after = p.command_for(
        &demand(5, stamp_now()),
        "no thrust_command after the restart",
    );
    assert!(!is_zero(&after));
    node.shutdown().expect("clean shutdown");
}

#[test]
fn a_second_publisher_on_wrench_makes_the_diagnostics_warn_with_the_count() {
    let _turn = take_turn();
    // A clean link where there is one: this test needs no impairment.
    let _link = Link::if_any();
    let ns = unique_ns("twopub");
    let node = start(&ns, &[]);
    let mut p = Probe::new(&ns, qos());
    p.command_for(
        &demand(0, stamp_now()),
        "no thrust_command for the first publisher",
    );
    let second = Probe::new(&ns, qos());
    let mut i = 1;
    let diag = p.until(
        None,
        Duration::from_secs(15),
        "no WARN diagnostic naming 2 publishers on wrench",
        |p| {
            // Both autopilots command, interleaved.
            let _ = p.wrench.publish(demand(i, stamp_now()));
            let _ = second.wrench.publish(demand(i + 1, stamp_now()));
            i += 2;
            std::thread::sleep(Duration::from_millis(15));
            p.diagnostics.got.iter().rev().find_map(|(_, d)| {
                let s = &d.status[0];
                (s.level == DiagnosticStatus::WARN
                    && diag_value(s, "wrench_publishers").as_deref() == Some("2"))
                .then(|| s.clone())
            })
        },
    );
    assert!(
        diag.message.starts_with("2 publishers on the wrench topic"),
        "{}",
        diag.message
    );
    eprintln!(
        "faults: two publishers: /diagnostics WARN '{}'",
        diag.message
    );
    // Allocation went on, in stamp order.
    let run = Run {
        sent: Vec::new(),
        commands: p.commands.got.iter().map(|(_, c)| c.clone()).collect(),
        statuses: p.statuses.got.iter().map(|(_, s)| s.clone()).collect(),
    };
    check_run(&run, "two publishers");
    assert!(run.commands.iter().filter(|c| !is_zero(c)).count() > 10);
    node.shutdown().expect("clean shutdown");
}
