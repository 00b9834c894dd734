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
//! Phases, in order (about 1.5 min in all):
//! 1. the node (the built binary, `--ros-args --params-file params/ukwial.yaml`, a domain of
//!    its own): 400 Hz and 1 kHz, each 5 s after a 1 s warm-up;
//! 2. a 10 kHz flood for 2 s: latency of the commands that came back, and the node's
//!    `skipped_count` (from `allocation_status`): the node acts on the newest wrench only;
//! 3. VmRSS of the node at start, after 10⁵ and after 10⁶ wrenches (sent in bursts, each burst
//!    waiting for the command answering its last wrench, so the node is never flooded);
//! 4. the rclpy peer (venv of `tests/ros2/setup_env.sh`, namespace `/bench`), after the node
//!    is stopped: 400 Hz and 1 kHz as in 1. Skipped, with a note, if the venv is missing.
//!
//! The probe's readers are reliable unless `LATENCY_READER_QOS=best_effort`. Then one table. `cargo test --all-targets` runs this binary without `--bench`: it then
//! only says so and exits.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::fs::File;
use std::net::{IpAddr, Ipv4Addr};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use futures::{FutureExt, StreamExt};
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::qos::{History, QosProfile};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, Subscription,
};
use serde::{Deserialize, Serialize};

// ----------------------------------------------------------------------------- settings

/// A wrench with no command within this is a drop.
const DROP_AFTER: Duration = Duration::from_millis(100);
const WARM_UP: Duration = Duration::from_secs(1);
const MEASURE: Duration = Duration::from_secs(5);
const FLOOD_RATE: f64 = 10_000.0;
const FLOOD_FOR: Duration = Duration::from_secs(2);
/// Cumulative wrenches sent to the node at which its RSS is read (besides at start).
const RSS_AT: [u64; 2] = [100_000, 1_000_000];
/// RSS phase: wrenches per burst; then wait (at most `BURST_WAIT`) for the command
/// answering the burst's last wrench.
const BURST: u64 = 10;
const BURST_WAIT: Duration = Duration::from_millis(50);
/// Bound of the RSS phase (10⁶ wrenches take ~30 s on 2 cores).
const RSS_PHASE_LIMIT: Duration = Duration::from_secs(150);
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

// ------------------------------------------------------------------- message mirrors
// Our own mirrors (serde field order = CDR wire order = .msg order), so the probe does not
// share the wire format with the node it measures.

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
struct Time {
    sec: i32,
    nanosec: u32,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct Header {
    stamp: Time,
    frame_id: String,
}

#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
struct Wrench {
    force: Vector3,
    torque: Vector3,
}

/// `geometry_msgs/msg/WrenchStamped`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct WrenchStamped {
    header: Header,
    wrench: Wrench,
}

/// `rov_thrust_allocator_msgs/msg/ThrustCommand`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct ThrustCommand {
    header: Header,
    name: Vec<String>,
    thrust: Vec<f64>,
    command: Vec<f64>,
    command_unit: Vec<String>,
    saturated: Vec<bool>,
}

/// `rov_thrust_allocator_msgs/msg/AllocationStatus`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct AllocationStatus {
    header: Header,
    method: String,
    method_used: String,
    desired: Wrench,
    achieved: Wrench,
    unallocated: Wrench,
    name: Vec<String>,
    saturated: Vec<bool>,
    enabled: Vec<bool>,
    status: u8,
    status_text: String,
    solve_time_us: f64,
    iterations: u32,
    rejected_count: u64,
    skipped_count: u64,
    uncontrollable_dofs: Vec<String>,
}

const MSGS: &str = "rov_thrust_allocator_msgs";
/// `body_frame` of params/ukwial.yaml (the node rejects other non-empty frames).
const FRAME: &str = "base_link_frd";

// ------------------------------------------------------------------------- subjects

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Subject {
    Node,
    Peer,
    /// The probe's floor: one DDS hop on loopback into a second participant of this process
    /// (the path of one leg of a round trip through a subject, without the subject).
    Hop,
}

impl Subject {
    fn label(self) -> &'static str {
        match self {
            Subject::Node => "node",
            Subject::Peer => "rclpy peer",
            Subject::Hop => "1 DDS hop",
        }
    }
    fn index(self) -> usize {
        self as usize
    }
    /// The peer runs in its own namespace so no stray reply of the other can be counted.
    fn wrench_topic(self) -> &'static str {
        match self {
            Subject::Node => "/wrench",
            Subject::Peer => "/bench/wrench",
            Subject::Hop => "/latency_probe/hop",
        }
    }
}

// ------------------------------------------------------------------------ the probe

enum Event {
    Command {
        subject: Subject,
        stamp: Time,
        at: Instant,
    },
    Status {
        skipped: u64,
        rejected: u64,
    },
}

/// What came back, gathered from the receiver thread's events.
struct Collector {
    rx: Receiver<Event>,
    /// First receipt of a command (for `Hop`: of the wrench) per stamp, per subject.
    replies: [HashMap<Time, Instant>; 3],
    commands: [u64; 3],
    /// Latest (skipped_count, rejected_count) of the node, and how many statuses came.
    status: Option<(u64, u64)>,
    statuses: u64,
}

impl Collector {
    fn absorb(&mut self, e: Event) {
        match e {
            Event::Command { subject, stamp, at } => {
                self.commands[subject.index()] += 1;
                self.replies[subject.index()].entry(stamp).or_insert(at);
            }
            Event::Status { skipped, rejected } => {
                self.status = Some((skipped, rejected));
                self.statuses += 1;
            }
        }
    }

    fn pump(&mut self) {
        while let Ok(e) = self.rx.try_recv() {
            self.absorb(e);
        }
    }

    /// Absorbs events until `done` holds or `deadline`; `Err(())` on the deadline.
    fn until(
        &mut self,
        deadline: Instant,
        mut done: impl FnMut(&Collector) -> bool,
    ) -> Result<(), ()> {
        self.pump();
        loop {
            if done(self) {
                return Ok(());
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(());
            }
            match self.rx.recv_timeout(deadline - now) {
                Ok(e) => self.absorb(e),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return Err(()),
            }
        }
    }

    /// Absorbs everything that arrives until `until`.
    fn settle(&mut self, until: Instant) {
        let _ = self.until(until, |_| false);
    }
}

struct Probe {
    _context: Context,
    _node: Node,
    _hop_context: Context,
    _hop_node: Node,
    wrench: Vec<Publisher<WrenchStamped>>,
    col: Collector,
    stop: Vec<smol::channel::Sender<()>>,
    receivers: Vec<JoinHandle<()>>,
    /// Wrenches published per subject, all phases.
    sent: [u64; 3],
    publish_errors: u64,
}

/// QoS of the probe's readers (`thrust_command`, `allocation_status`, the hop), from
/// `LATENCY_READER_QOS`: `reliable` (default: what an rclcpp/rclpy consumer of the node's
/// reliable topics gets by default) or `best_effort`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ReaderQos {
    Reliable,
    BestEffort,
}

impl ReaderQos {
    fn from_env() -> Result<ReaderQos, String> {
        match std::env::var("LATENCY_READER_QOS").as_deref() {
            Err(_) | Ok("") | Ok("reliable") => Ok(ReaderQos::Reliable),
            Ok("best_effort") => Ok(ReaderQos::BestEffort),
            Ok(v) => Err(format!(
                "LATENCY_READER_QOS={v}: expected reliable or best_effort"
            )),
        }
    }
    fn label(self) -> &'static str {
        match self {
            ReaderQos::Reliable => "reliable",
            ReaderQos::BestEffort => "best_effort",
        }
    }
}

fn qos_reliable(depth: usize) -> QosProfile {
    QosProfile::publisher_default().history(History::KeepLast { depth })
}

fn topic_name(full: &str) -> Result<Name, String> {
    Name::parse(full).map_err(|e| format!("topic name {full}: {e}"))
}

fn new_context(domain_id: u16) -> Result<Context, String> {
    let participant = DomainParticipantBuilder::new(domain_id)
        .with_only_networks([IpAddr::from(Ipv4Addr::LOCALHOST)])
        .build()
        .map_err(|e| {
            format!("probe: cannot create a DDS participant in domain {domain_id}: {e}")
        })?;
    Context::from_domain_participant(participant)
        .map_err(|e| format!("probe: cannot create a ros2-client context: {e}"))
}

impl Probe {
    fn new(domain_id: u16, reader_qos: ReaderQos) -> Result<Probe, String> {
        let dds =
            |what: &str, e: &dyn std::fmt::Display| format!("probe: cannot create {what}: {e}");
        let context = new_context(domain_id)?;
        let mut node = context
            .new_node(
                NodeName::new("/", &format!("latency_probe_{}", std::process::id()))
                    .map_err(|e| e.to_string())?,
                NodeOptions::new().enable_rosout(false),
            )
            .map_err(|e| dds("the probe node", &e))?;
        // ros2 topic pub: reliable, volatile, keep last 10.
        let pub_qos = qos_reliable(10);
        let sub_qos = match reader_qos {
            ReaderQos::Reliable => qos_reliable(1000),
            ReaderQos::BestEffort => {
                QosProfile::subscription_default().history(History::KeepLast { depth: 1000 })
            }
        };
        let mut wrench = Vec::new();
        let mut commands: Vec<Subscription<ThrustCommand>> = Vec::new();
        let wrench_type = || MessageTypeName::new("geometry_msgs", "WrenchStamped");
        for s in [Subject::Node, Subject::Peer, Subject::Hop] {
            let t = node
                .create_topic(&topic_name(s.wrench_topic())?, wrench_type(), &pub_qos)
                .map_err(|e| dds("topic wrench", &e))?;
            wrench.push(
                node.create_publisher(&t, Some(pub_qos.clone()))
                    .map_err(|e| dds("publisher wrench", &e))?,
            );
        }
        for ns in ["", "/bench"] {
            let t = node
                .create_topic(
                    &topic_name(&format!("{ns}/thrust_command"))?,
                    MessageTypeName::new(MSGS, "ThrustCommand"),
                    &sub_qos,
                )
                .map_err(|e| dds("topic thrust_command", &e))?;
            commands.push(
                node.create_subscription(&t, Some(sub_qos.clone()))
                    .map_err(|e| dds("subscription thrust_command", &e))?,
            );
        }
        let t = node
            .create_topic(
                &topic_name("/allocation_status")?,
                MessageTypeName::new(MSGS, "AllocationStatus"),
                &sub_qos,
            )
            .map_err(|e| dds("topic allocation_status", &e))?;
        let status: Subscription<AllocationStatus> = node
            .create_subscription(&t, Some(sub_qos.clone()))
            .map_err(|e| dds("subscription allocation_status", &e))?;
        let spinner = node.spinner().map_err(|e| dds("the probe's spinner", &e))?;

        let (tx, rx) = mpsc::channel();
        let (stop_tx, stop_rx) = smol::channel::bounded::<()>(1);
        let peer_commands = commands.pop().unwrap();
        let node_commands = commands.pop().unwrap();
        let tx_hop = tx.clone();
        let receiver = thread::Builder::new()
            .name("probe-rx".into())
            .spawn(move || receive(spinner, node_commands, peer_commands, status, tx, stop_rx))
            .map_err(|e| format!("probe: cannot start the receiver thread: {e}"))?;

        // The second participant, for the one-hop floor.
        let hop_context = new_context(domain_id)?;
        let mut hop_node = hop_context
            .new_node(
                NodeName::new("/", &format!("latency_probe_hop_{}", std::process::id()))
                    .map_err(|e| e.to_string())?,
                NodeOptions::new().enable_rosout(false),
            )
            .map_err(|e| dds("the probe's hop node", &e))?;
        let t = hop_node
            .create_topic(
                &topic_name(Subject::Hop.wrench_topic())?,
                wrench_type(),
                &sub_qos,
            )
            .map_err(|e| dds("topic hop", &e))?;
        let hop_sub: Subscription<WrenchStamped> = hop_node
            .create_subscription(&t, Some(sub_qos.clone()))
            .map_err(|e| dds("subscription hop", &e))?;
        let (hop_stop_tx, hop_stop_rx) = smol::channel::bounded::<()>(1);
        let hop_receiver = thread::Builder::new()
            .name("probe-hop-rx".into())
            .spawn(move || receive_hop(hop_sub, tx_hop, hop_stop_rx))
            .map_err(|e| format!("probe: cannot start the hop receiver thread: {e}"))?;
        Ok(Probe {
            _context: context,
            _node: node,
            _hop_context: hop_context,
            _hop_node: hop_node,
            wrench,
            col: Collector {
                rx,
                replies: [HashMap::new(), HashMap::new(), HashMap::new()],
                commands: [0, 0, 0],
                status: None,
                statuses: 0,
            },
            stop: vec![stop_tx, hop_stop_tx],
            receivers: vec![receiver, hop_receiver],
            sent: [0, 0, 0],
            publish_errors: 0,
        })
    }

    /// Publishes wrench `seq` of phase `tag` to `s`; returns the instant just before.
    fn publish(&mut self, s: Subject, tag: i32, seq: u32) -> Instant {
        let msg = WrenchStamped {
            header: Header {
                stamp: Time {
                    sec: tag,
                    nanosec: seq,
                },
                frame_id: FRAME.into(),
            },
            // The paper's example (feasible: no saturation, no throttled log lines), varied a little.
            wrench: Wrench {
                force: Vector3 {
                    x: 300.0 + (seq % 7) as f64,
                    y: -50.0,
                    z: (seq % 5) as f64,
                },
                torque: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: 10.0,
                },
            },
        };
        let t = Instant::now();
        if self.wrench[s.index()].publish(msg).is_err() {
            self.publish_errors += 1;
        }
        self.sent[s.index()] += 1;
        t
    }
}

impl Drop for Probe {
    fn drop(&mut self) {
        for stop in self.stop.drain(..) {
            let _ = stop.send_blocking(());
        }
        for r in self.receivers.drain(..) {
            let _ = r.join();
        }
    }
}

/// The receiver thread: stamps each command with its arrival instant, as early as ros2-client
/// hands it over.
fn receive(
    spinner: ros2_client::Spinner,
    node_commands: Subscription<ThrustCommand>,
    peer_commands: Subscription<ThrustCommand>,
    status: Subscription<AllocationStatus>,
    tx: Sender<Event>,
    stop: smol::channel::Receiver<()>,
) {
    smol::block_on(async {
        let spin = spinner.spin().fuse();
        let a = node_commands.async_stream();
        let b = peer_commands.async_stream();
        let c = status.async_stream();
        let stop = stop.recv().fuse();
        futures::pin_mut!(spin, a, b, c, stop);
        loop {
            let e = futures::select! {
                _ = spin => continue,
                _ = stop => break,
                m = a.select_next_some() => match m {
                    Ok((m, _)) => Event::Command { subject: Subject::Node, stamp: m.header.stamp, at: Instant::now() },
                    Err(_) => continue,
                },
                m = b.select_next_some() => match m {
                    Ok((m, _)) => Event::Command { subject: Subject::Peer, stamp: m.header.stamp, at: Instant::now() },
                    Err(_) => continue,
                },
                m = c.select_next_some() => match m {
                    Ok((m, _)) => Event::Status { skipped: m.skipped_count, rejected: m.rejected_count },
                    Err(_) => continue,
                },
            };
            if tx.send(e).is_err() {
                break;
            }
        }
    });
}

/// The hop receiver thread: stamps each wrench with its arrival instant.
fn receive_hop(
    sub: Subscription<WrenchStamped>,
    tx: Sender<Event>,
    stop: smol::channel::Receiver<()>,
) {
    smol::block_on(async {
        let a = sub.async_stream();
        let stop = stop.recv().fuse();
        futures::pin_mut!(a, stop);
        loop {
            let e = futures::select! {
                _ = stop => break,
                m = a.select_next_some() => match m {
                    Ok((m, _)) => Event::Command { subject: Subject::Hop, stamp: m.header.stamp, at: Instant::now() },
                    Err(_) => continue,
                },
            };
            if tx.send(e).is_err() {
                break;
            }
        }
    });
}

// ------------------------------------------------------------------------ processes

/// A child process that is killed if still running when dropped.
struct Proc {
    what: String,
    child: Child,
    log: PathBuf,
}

impl Proc {
    fn pid(&self) -> u32 {
        self.child.id()
    }

    fn log_tail(&self) -> String {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        let tail = lines[lines.len().saturating_sub(15)..].join("\n    ");
        format!(
            "{} log {} (last lines):\n    {}",
            self.what,
            self.log.display(),
            tail
        )
    }

    /// `Err` with the exit status and log tail if the process has ended.
    fn check_alive(&mut self) -> Result<(), String> {
        match self.child.try_wait() {
            Ok(Some(st)) => Err(format!(
                "{} exited early ({st})\n{}",
                self.what,
                self.log_tail()
            )),
            _ => Ok(()),
        }
    }

    /// SIGINT, then up to `STOP_TIMEOUT` for it to end (then SIGKILL).
    fn stop(mut self) -> Result<ExitStatus, String> {
        let _ = Command::new("kill")
            .arg("-INT")
            .arg(self.pid().to_string())
            .status();
        let deadline = Instant::now() + STOP_TIMEOUT;
        while Instant::now() < deadline {
            if let Ok(Some(st)) = self.child.try_wait() {
                return Ok(st);
            }
            thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        Err(format!(
            "{} did not end within {STOP_TIMEOUT:?} of SIGINT (killed)",
            self.what
        ))
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

fn spawn(what: &str, mut cmd: Command, log: PathBuf) -> Result<Proc, String> {
    let out = File::create(&log).map_err(|e| format!("cannot create {}: {e}", log.display()))?;
    let err = out.try_clone().map_err(|e| e.to_string())?;
    let child = cmd
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err)
        .spawn()
        .map_err(|e| format!("cannot start {what}: {e}"))?;
    Ok(Proc {
        what: what.into(),
        child,
        log,
    })
}

/// (VmRSS, VmHWM) of `pid` in kB.
fn rss_kb(pid: u32) -> Result<(u64, u64), String> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status"))
        .map_err(|e| format!("/proc/{pid}/status: {e}"))?;
    let field = |key: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse::<u64>().ok())
            .ok_or_else(|| format!("no {key} in /proc/{pid}/status"))
    };
    Ok((field("VmRSS:")?, field("VmHWM:")?))
}

// ------------------------------------------------------------------------ measurement

struct Row {
    scenario: String,
    subject: Subject,
    sent: usize,
    answered: usize,
    p50: Option<Duration>,
    p99: Option<Duration>,
    max: Option<Duration>,
    drops: usize,
    /// Node only: skipped_count and rejected_count increase over the scenario.
    skipped: Option<u64>,
    rejected: Option<u64>,
}

/// Latency stats of the wrenches `sends` (sequence = index) of phase `tag`.
fn evaluate(col: &Collector, s: Subject, tag: i32, sends: &[Instant], scenario: &str) -> Row {
    let replies = &col.replies[s.index()];
    let mut lat: Vec<Duration> = Vec::with_capacity(sends.len());
    let mut drops = 0;
    for (i, sent) in sends.iter().enumerate() {
        match replies.get(&Time {
            sec: tag,
            nanosec: i as u32,
        }) {
            Some(at) => {
                let l = at.saturating_duration_since(*sent);
                if l > DROP_AFTER {
                    drops += 1;
                }
                lat.push(l);
            }
            None => drops += 1,
        }
    }
    lat.sort_unstable();
    let pct =
        |q: f64| (!lat.is_empty()).then(|| lat[((lat.len() - 1) as f64 * q).round() as usize]);
    Row {
        scenario: scenario.into(),
        subject: s,
        sent: sends.len(),
        answered: lat.len(),
        p50: pct(0.50),
        p99: pct(0.99),
        max: lat.last().copied(),
        drops,
        skipped: None,
        rejected: None,
    }
}

/// Publishes to `s` at `rate` for `dur` as wrenches `0..` of phase `tag`, on a fixed
/// schedule. After a late wake-up the probe catches up, but never sends two wrenches closer
/// than `min_gap` periods (0 for the flood; ½ otherwise, so a stall of the probe cannot hand
/// the subject two wrenches at once, which the node would rightly coalesce).
fn run_rate(
    p: &mut Probe,
    s: Subject,
    tag: i32,
    rate: f64,
    dur: Duration,
    min_gap: f64,
) -> Vec<Instant> {
    let n = (rate * dur.as_secs_f64()).round() as u32;
    let period = Duration::from_secs_f64(1.0 / rate);
    let gap = period.mul_f64(min_gap);
    let mut due = Instant::now() + Duration::from_millis(1);
    let mut sends: Vec<Instant> = Vec::with_capacity(n as usize);
    for i in 0..n {
        if let Some(last) = sends.last() {
            due = (due + period).max(*last + gap);
        }
        let now = Instant::now();
        if due > now {
            thread::sleep(due - now);
        }
        sends.push(p.publish(s, tag, i));
        if i % 256 == 0 {
            p.col.pump();
        }
    }
    sends
}

/// Sends a wrench every 50 ms until one comes back (discovery done, both ways).
fn handshake(
    p: &mut Probe,
    s: Subject,
    tag: i32,
    timeout: Duration,
    mut proc: Option<&mut Proc>,
) -> Result<Duration, String> {
    let t0 = Instant::now();
    let deadline = t0 + timeout;
    let mut seq = 0u32;
    while Instant::now() < deadline {
        if let Some(proc) = proc.as_mut() {
            proc.check_alive()?;
        }
        p.publish(s, tag, seq);
        let replies_to = seq;
        seq += 1;
        let wait = (Instant::now() + Duration::from_millis(50)).min(deadline);
        let got = p.col.until(wait, |c| {
            (0..=replies_to).any(|i| {
                c.replies[s.index()].contains_key(&Time {
                    sec: tag,
                    nanosec: i,
                })
            })
        });
        if got.is_ok() {
            return Ok(t0.elapsed());
        }
    }
    Err(format!(
        "the {} never answered any of {seq} wrenches on {} with a thrust_command carrying its stamp within {timeout:?} \
         (messages seen from it: {})\n{}",
        s.label(),
        s.wrench_topic(),
        p.col.commands[s.index()],
        proc.map_or(String::new(), |p| p.log_tail())
    ))
}

/// Tags (`header.stamp.sec`) of the phases; all distinct, so replies never mix.
struct Tags(i32);
impl Tags {
    fn next(&mut self) -> i32 {
        self.0 += 1;
        self.0
    }
}

/// 400 Hz and 1 kHz, each after a warm-up, against `s`.
fn rate_scenarios(p: &mut Probe, s: Subject, tags: &mut Tags, rows: &mut Vec<Row>) {
    for (label, rate) in [("400 Hz", 400.0), ("1 kHz", 1000.0)] {
        let warm = tags.next();
        let sends = run_rate(p, s, warm, rate, WARM_UP, 0.5);
        p.col.settle(*sends.last().unwrap() + DROP_AFTER);
        let before = p.col.status;
        let tag = tags.next();
        let sends = run_rate(p, s, tag, rate, MEASURE, 0.5);
        p.col
            .settle(*sends.last().unwrap() + DROP_AFTER + Duration::from_millis(100));
        let mut row = evaluate(
            &p.col,
            s,
            tag,
            &sends,
            &format!("{label} x {} s", MEASURE.as_secs()),
        );
        if s == Subject::Node {
            if let (Some(b), Some(a)) = (before, p.col.status) {
                row.skipped = Some(a.0 - b.0);
                row.rejected = Some(a.1 - b.1);
            }
        }
        rows.push(row);
    }
}

fn fmt_us(d: Option<Duration>) -> String {
    match d {
        Some(d) => format!("{:.0}", d.as_secs_f64() * 1e6),
        None => "-".into(),
    }
}

fn mb(kb: u64) -> String {
    format!("{:.1} MB", kb as f64 / 1024.0)
}

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn main() {
    if !std::env::args().any(|a| a == "--bench") {
        println!(
            "latency: a measurement; run it with `tests/ros2/netns.sh cargo bench --bench latency`"
        );
        return;
    }
    match run() {
        Ok(()) => {}
        Err(e) => {
            eprintln!("latency: ERROR: {e}");
            std::process::exit(1);
        }
    }
}

fn run() -> Result<(), String> {
    if std::env::var("ROV_NETNS").as_deref() != Ok("1")
        && std::env::var("ROV_ALLOW_HOST_NETWORK").as_deref() != Ok("1")
    {
        return Err("not in a loopback-only network namespace: run `tests/ros2/netns.sh cargo bench --bench latency` \
                    (or set ROV_ALLOW_HOST_NETWORK=1 to measure on the host network, loopback interface only)"
            .into());
    }
    let t_all = Instant::now();
    let domain = 150 + (std::process::id() % 80) as u16;
    let logs = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let bin = env!("CARGO_BIN_EXE_thrust_allocator");
    let params = repo("params/ukwial.yaml");
    println!(
        "latency: domain {domain}, node {bin}, params {}, logs in {}",
        params.display(),
        logs.display()
    );
    let reader_qos = ReaderQos::from_env()?;
    println!(
        "probe: wrench writers reliable keep-last 10; readers {} keep-last 1000 (LATENCY_READER_QOS)",
        reader_qos.label()
    );

    let mut probe = Probe::new(domain, reader_qos)?;
    let mut tags = Tags(1000);
    let mut rows = Vec::new();
    let mut notes = Vec::new();

    // ---- the probe's floor: one hop between two participants of this process
    handshake(&mut probe, Subject::Hop, tags.next(), NODE_UP_TIMEOUT, None)?;
    rate_scenarios(&mut probe, Subject::Hop, &mut tags, &mut rows);

    // ---- the node
    let mut cmd = Command::new(bin);
    cmd.args(["--ros-args", "--params-file"])
        .arg(&params)
        .env("ROS_DOMAIN_ID", domain.to_string());
    if std::env::var("ROV_NETNS").as_deref() != Ok("1") {
        cmd.env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");
    }
    let mut node = spawn(
        "node (thrust_allocator)",
        cmd,
        logs.join(format!("latency-{}-node.log", std::process::id())),
    )?;
    let t0 = Instant::now();
    let up = probe.col.until(t0 + NODE_UP_TIMEOUT, |c| c.commands[0] > 0);
    node.check_alive()?;
    up.map_err(|()| {
        format!(
            "the node never published a thrust_command (its start-up zero thrust) on /thrust_command within {NODE_UP_TIMEOUT:?}\n{}",
            node.log_tail()
        )
    })?;
    let (rss_start, _) = rss_kb(node.pid())?;
    println!(
        "node up: first thrust_command after {:.2} s; VmRSS {}",
        t0.elapsed().as_secs_f64(),
        mb(rss_start)
    );
    let h = handshake(
        &mut probe,
        Subject::Node,
        tags.next(),
        NODE_UP_TIMEOUT,
        Some(&mut node),
    )?;
    println!("node answers wrenches (handshake {:.2} s)", h.as_secs_f64());

    rate_scenarios(&mut probe, Subject::Node, &mut tags, &mut rows);
    node.check_alive()?;
    let rss_after_rates = (probe.sent[0], rss_kb(node.pid())?.0);

    // ---- flood
    let tag = tags.next();
    p_settle(&mut probe, Duration::from_millis(200));
    let before = probe
        .col
        .status
        .ok_or("no allocation_status received from the node before the flood")?;
    let statuses_before = probe.col.statuses;
    let sends = run_rate(&mut probe, Subject::Node, tag, FLOOD_RATE, FLOOD_FOR, 0.0);
    probe
        .col
        .settle(*sends.last().unwrap() + Duration::from_millis(300));
    let after = probe.col.status.unwrap_or(before);
    let mut flood = evaluate(
        &probe.col,
        Subject::Node,
        tag,
        &sends,
        &format!("10 kHz flood {} s", FLOOD_FOR.as_secs()),
    );
    flood.skipped = Some(after.0 - before.0);
    flood.rejected = Some(after.1 - before.1);
    let flood_statuses = probe.col.statuses - statuses_before;
    let flood_achieved_rate =
        sends.len() as f64 / (*sends.last().unwrap() - sends[0]).as_secs_f64();
    rows.push(flood);
    node.check_alive()?;
    let rss_after_flood = (probe.sent[0], rss_kb(node.pid())?.0);

    // ---- RSS after 10^5 and 10^6 wrenches (cumulative, all phases)
    let mut rss_lines = vec![(0u64, rss_start)];
    let mut stalls = 0u64;
    let mut curve: Vec<u64> = Vec::new();
    let mut next_sample = 100_000u64;
    let t_rss = Instant::now();
    let mut tag = tags.next();
    let mut seq: u32 = 0;
    for target in RSS_AT {
        while probe.sent[0] < target {
            if t_rss.elapsed() > RSS_PHASE_LIMIT {
                return Err(format!(
                    "RSS phase: only {} of {} wrenches sent within {RSS_PHASE_LIMIT:?} ({stalls} bursts got no command within {BURST_WAIT:?})",
                    probe.sent[0], RSS_AT[1]
                ));
            }
            if seq as u64 + BURST > 999_999_999 {
                tag = tags.next();
                seq = 0;
                probe.col.replies[0].clear();
            }
            let n = BURST.min(target - probe.sent[0]) as u32;
            for _ in 0..n {
                probe.publish(Subject::Node, tag, seq);
                seq += 1;
            }
            let last = Time {
                sec: tag,
                nanosec: seq - 1,
            };
            if probe
                .col
                .until(Instant::now() + BURST_WAIT, |c| {
                    c.replies[0].contains_key(&last)
                })
                .is_err()
            {
                stalls += 1;
                node.check_alive()?;
            }
            if probe.col.replies[0].len() > 200_000 {
                probe.col.replies[0].clear();
            }
            if probe.sent[0] >= next_sample {
                next_sample += 100_000;
                curve.push(rss_kb(node.pid())?.0);
            }
        }
        p_settle(&mut probe, Duration::from_millis(300));
        let (kb, _) = rss_kb(node.pid())?;
        println!("node VmRSS after {} wrenches: {}", probe.sent[0], mb(kb));
        rss_lines.push((probe.sent[0], kb));
    }
    let rss_phase = t_rss.elapsed();
    let (_, hwm) = rss_kb(node.pid())?;
    let node_status = probe.col.status;

    match node.stop() {
        Ok(st) if st.success() => {}
        Ok(st) => notes.push(format!("node exited with {st} on SIGINT")),
        Err(e) => notes.push(e),
    }

    // ---- the rclpy peer
    let python = repo("target/ros2-venv/bin/python");
    let mut peer_ran = false;
    if python.is_file() {
        let mut cmd = Command::new("bash");
        cmd.current_dir(repo(""))
            .arg("-c")
            .arg(". tests/ros2/env.sh && exec \"$ROS2_VENV/bin/python\" tests/ros2/peer_node.py --params \"$1\" --ros-args -r __ns:=/bench")
            .arg("peer")
            .arg(&params)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("PYTHONDONTWRITEBYTECODE", "1");
        if std::env::var("ROV_NETNS").as_deref() != Ok("1") {
            cmd.env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");
        }
        let mut peer = spawn(
            "rclpy peer (tests/ros2/peer_node.py)",
            cmd,
            logs.join(format!("latency-{}-peer.log", std::process::id())),
        )?;
        let h = handshake(
            &mut probe,
            Subject::Peer,
            tags.next(),
            PEER_UP_TIMEOUT,
            Some(&mut peer),
        )?;
        println!(
            "rclpy peer answers wrenches (after {:.2} s)",
            h.as_secs_f64()
        );
        rate_scenarios(&mut probe, Subject::Peer, &mut tags, &mut rows);
        peer.check_alive()?;
        if let Err(e) = peer.stop() {
            notes.push(e);
        }
        peer_ran = true;
    } else {
        notes.push(format!(
            "rclpy peer skipped: no venv at {} (run tests/ros2/setup_env.sh)",
            python.display()
        ));
    }

    // ---- report
    let mut out = String::new();
    let _ = writeln!(
        out,
        "\nend-to-end latency, wrench publish -> thrust_command receipt (µs); drop = no command within {} ms; probe readers {}",
        DROP_AFTER.as_millis(),
        reader_qos.label()
    );
    let _ = writeln!(
        out,
        "{:<18} {:<11} {:>6} {:>8} {:>8} {:>8} {:>8} {:>6} {:>8} {:>8}",
        "scenario",
        "subject",
        "sent",
        "answered",
        "p50",
        "p99",
        "max",
        "drops",
        "skipped",
        "rejected"
    );
    for r in &rows {
        let opt = |v: Option<u64>| v.map_or("-".to_string(), |v| v.to_string());
        let _ = writeln!(
            out,
            "{:<18} {:<11} {:>6} {:>8} {:>8} {:>8} {:>8} {:>6} {:>8} {:>8}",
            r.scenario,
            r.subject.label(),
            r.sent,
            r.answered,
            fmt_us(r.p50),
            fmt_us(r.p99),
            fmt_us(r.max),
            r.drops,
            opt(r.skipped),
            opt(r.rejected)
        );
    }
    let find = |scenario: &str, s: Subject| {
        rows.iter()
            .find(|r| r.scenario.starts_with(scenario) && r.subject == s)
    };
    let mut ratios = Vec::new();
    for sc in ["400 Hz", "1 kHz"] {
        let ratio = match (
            find(sc, Subject::Node).and_then(|r| r.p50),
            find(sc, Subject::Peer).and_then(|r| r.p50),
        ) {
            (Some(n), Some(p)) => Some(n.as_secs_f64() / p.as_secs_f64()),
            _ => None,
        };
        let _ = writeln!(
            out,
            "ratio node p50 / peer p50 at {sc:<6}: {}",
            ratio.map_or("n/a".to_string(), |r| format!("{r:.3}"))
        );
        ratios.push(ratio);
    }
    for sc in ["400 Hz", "1 kHz"] {
        if let (Some(n), Some(h)) = (
            find(sc, Subject::Node).and_then(|r| r.p50),
            find(sc, Subject::Hop).and_then(|r| r.p50),
        ) {
            let _ = writeln!(
                out,
                "floor at {sc:<6}: a round trip is 2 DDS hops = 2 x {} µs; node p50 minus that: {:.0} µs",
                fmt_us(Some(h)),
                (n.as_secs_f64() - 2.0 * h.as_secs_f64()) * 1e6
            );
        }
    }
    let flood = find("10 kHz", Subject::Node).unwrap();
    let skipped = flood.skipped.unwrap_or(0);
    let lost = (flood.sent as u64)
        .saturating_sub(flood.answered as u64 + skipped + flood.rejected.unwrap_or(0));
    let _ = writeln!(
        out,
        "flood: sent {} at {:.0} Hz; the node answered {}, skipped_count +{} (superseded by a newer wrench), rejected +{}, \
         neither (lost before the node) {}; {} allocation_status messages",
        flood.sent,
        flood_achieved_rate,
        flood.answered,
        skipped,
        flood.rejected.unwrap_or(0),
        lost,
        flood_statuses
    );
    for (i, (n, kb)) in rss_lines.iter().enumerate() {
        let _ = writeln!(out, "node VmRSS after {n:>7} wrenches: {}", mb(*kb));
        if i == 0 {
            let _ = writeln!(
                out,
                "  (after 400 Hz + 1 kHz, {:>6} wrenches: {}; after the flood, {:>6}: {})",
                rss_after_rates.0,
                mb(rss_after_rates.1),
                rss_after_flood.0,
                mb(rss_after_flood.1)
            );
        }
    }
    let _ = writeln!(
        out,
        "node VmRSS every 10^5 wrenches of the RSS phase (MB): {}",
        curve
            .iter()
            .map(|kb| format!("{:.1}", *kb as f64 / 1024.0))
            .collect::<Vec<_>>()
            .join(" ")
    );
    let _ = writeln!(
        out,
        "node VmHWM (peak RSS) {}; RSS phase {:.1} s, {} bursts of {BURST} without a command within {} ms; node skipped_count total {}",
        mb(hwm),
        rss_phase.as_secs_f64(),
        stalls,
        BURST_WAIT.as_millis(),
        node_status.map_or("-".to_string(), |s| s.0.to_string())
    );
    if probe.publish_errors > 0 {
        let _ = writeln!(out, "probe: {} publish calls failed", probe.publish_errors);
    }
    for n in &notes {
        let _ = writeln!(out, "note: {n}");
    }

    // ---- targets
    let mut verdicts: Vec<(String, Option<bool>)> = Vec::new();
    let node_rows: Vec<&Row> = ["400 Hz", "1 kHz"]
        .iter()
        .filter_map(|s| find(s, Subject::Node))
        .collect();
    verdicts.push((
        format!("node p50 <= {} µs (400 Hz, 1 kHz)", TARGET_P50.as_micros()),
        Some(
            node_rows
                .iter()
                .all(|r| r.p50.is_some_and(|d| d <= TARGET_P50)),
        ),
    ));
    verdicts.push((
        format!("node p99 <= {} ms (400 Hz, 1 kHz)", TARGET_P99.as_millis()),
        Some(
            node_rows
                .iter()
                .all(|r| r.p99.is_some_and(|d| d <= TARGET_P99)),
        ),
    ));
    verdicts.push((
        "node: no drop at 400 Hz".into(),
        Some(find("400 Hz", Subject::Node).is_some_and(|r| r.drops == 0)),
    ));
    verdicts.push((
        format!("node p50 <= {TARGET_RATIO} x peer p50 (400 Hz, 1 kHz)"),
        if peer_ran {
            Some(ratios.iter().all(|r| r.is_some_and(|r| r <= TARGET_RATIO)))
        } else {
            None
        },
    ));
    verdicts.push((
        format!(
            "flood: bounded latency (p99 <= {} ms, max <= {} ms) and skipping counted",
            TARGET_P99.as_millis(),
            DROP_AFTER.as_millis()
        ),
        Some(
            flood.p99.is_some_and(|d| d <= TARGET_P99)
                && flood.max.is_some_and(|d| d <= DROP_AFTER)
                && skipped > 0,
        ),
    ));
    let rss_max = rss_lines
        .iter()
        .map(|(_, kb)| *kb)
        .max()
        .unwrap_or(0)
        .max(hwm);
    let flat = rss_lines[2].1 <= rss_lines[1].1 + FLAT_KB;
    verdicts.push((
        format!(
            "node RSS <= {} (peak) and flat (10^6 <= 10^5 + {})",
            mb(TARGET_RSS_KB),
            mb(FLAT_KB)
        ),
        Some(rss_max <= TARGET_RSS_KB && flat),
    ));
    let _ = writeln!(out, "targets:");
    for (what, ok) in &verdicts {
        let v = match ok {
            Some(true) => "met",
            Some(false) => "NOT MET",
            None => "n/a",
        };
        let _ = writeln!(out, "  {v:<8} {what}");
    }
    let _ = writeln!(out, "total {:.1} s", t_all.elapsed().as_secs_f64());
    print!("{out}");
    Ok(())
}

/// Absorbs what arrives for `d`.
fn p_settle(p: &mut Probe, d: Duration) {
    p.col.settle(Instant::now() + d);
}
