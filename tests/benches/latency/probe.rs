//! The probe: a ros2-client participant that publishes wrenches to each subject and stamps
//! every reply with its arrival instant, plus a second participant for the one-hop floor.

use std::collections::HashMap;
use std::net::{IpAddr, Ipv4Addr};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::thread::{self, JoinHandle};
use std::time::Instant;

use futures::{FutureExt, StreamExt};
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::qos::{History, QosProfile};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, Subscription,
};

use crate::msgs::{
    AllocationStatus, Header, ThrustCommand, Time, Vector3, Wrench, WrenchStamped, FRAME, MSGS,
};

// ------------------------------------------------------------------------- subjects

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Subject {
    Node,
    Peer,
    /// The probe's floor: one DDS hop on loopback into a second participant of this process
    /// (the path of one leg of a round trip through a subject, without the subject).
    Hop,
    /// The C++ rclcpp peer (tests/benches/rclcpp_peer): its only output, `achieved_wrench`.
    Cpp,
    /// The node's `achieved_wrench` (its second output) for the node's wrenches: the same
    /// output as the C++ peer's. Never published to.
    NodeAchieved,
}

/// Subjects, by index.
pub const SUBJECTS: usize = 5;

impl Subject {
    pub fn label(self) -> &'static str {
        match self {
            Subject::Node => "node",
            Subject::Peer => "rclpy peer",
            Subject::Hop => "1 DDS hop",
            Subject::Cpp => "rclcpp peer",
            Subject::NodeAchieved => "node (achieved_wrench)",
        }
    }
    pub fn index(self) -> usize {
        self as usize
    }
    /// The peer runs in its own namespace so no stray reply of the other can be counted.
    pub fn wrench_topic(self) -> &'static str {
        match self {
            Subject::Node => "/wrench",
            Subject::Peer => "/bench/wrench",
            Subject::Hop => "/latency_probe/hop",
            Subject::Cpp => "/cpp/wrench",
            Subject::NodeAchieved => "/wrench",
        }
    }
}

// ------------------------------------------------------------------------ the probe

/// Wall-clock times (ns since the epoch, one clock for every process here) of a reply: its
/// writer's DDS source timestamp (when the subject called publish), when the probe's RustDDS
/// event loop received it, and when the probe's receiver thread took it.
#[derive(Clone, Copy, Debug)]
pub struct Legs {
    pub written: Option<i64>,
    pub received: Option<i64>,
    pub taken: i64,
}

impl Legs {
    fn of(info: &ros2_client::MessageInfo) -> Legs {
        Legs {
            written: info.source_timestamp().map(|t| t.to_nanos()),
            received: info.received_timestamp().map(|t| t.to_nanos()),
            taken: wall_ns(),
        }
    }
}

/// Now on the wall clock, in ns since the epoch.
pub fn wall_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64)
}

enum Event {
    Command {
        subject: Subject,
        stamp: Time,
        at: Instant,
        legs: Legs,
    },
    Status {
        skipped: u64,
        rejected: u64,
    },
}

/// What came back, gathered from the receiver thread's events.
pub struct Collector {
    rx: Receiver<Event>,
    /// First receipt of a command (for `Hop`: of the wrench) per stamp, per subject.
    pub replies: [HashMap<Time, Instant>; SUBJECTS],
    /// The wall-clock legs of that first receipt.
    pub legs: [HashMap<Time, Legs>; SUBJECTS],
    pub commands: [u64; SUBJECTS],
    /// Latest (skipped_count, rejected_count) of the node, and how many statuses came.
    pub status: Option<(u64, u64)>,
    pub statuses: u64,
}

impl Collector {
    fn absorb(&mut self, e: Event) {
        match e {
            Event::Command {
                subject,
                stamp,
                at,
                legs,
            } => {
                self.commands[subject.index()] += 1;
                self.replies[subject.index()].entry(stamp).or_insert(at);
                self.legs[subject.index()].entry(stamp).or_insert(legs);
            }
            Event::Status { skipped, rejected } => {
                self.status = Some((skipped, rejected));
                self.statuses += 1;
            }
        }
    }

    pub fn pump(&mut self) {
        while let Ok(e) = self.rx.try_recv() {
            self.absorb(e);
        }
    }

    /// Absorbs events until `done` holds or `deadline`; `Err(())` on the deadline.
    pub fn until(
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
    pub fn settle(&mut self, until: Instant) {
        let _ = self.until(until, |_| false);
    }
}

/// Fields drop in this order: the endpoints before their nodes, the nodes before the contexts
/// (whose event loops must still be there to remove them).
pub struct Probe {
    wrench: Vec<Publisher<WrenchStamped>>,
    pub col: Collector,
    stop: Vec<smol::channel::Sender<()>>,
    receivers: Vec<JoinHandle<()>>,
    /// Wrenches published per subject, all phases.
    pub sent: [u64; SUBJECTS],
    /// Wall-clock time (ns) just before each publish, per subject and stamp.
    pub sent_wall: [HashMap<Time, i64>; SUBJECTS],
    pub publish_errors: u64,
    _hop_node: Node,
    _node: Node,
    _hop_context: Context,
    context: Context,
}

/// QoS of the probe's readers (`thrust_command`, `allocation_status`, the hop), from
/// `LATENCY_READER_QOS`: `reliable` (default: what an rclcpp/rclpy consumer of the node's
/// reliable topics gets by default) or `best_effort`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReaderQos {
    Reliable,
    BestEffort,
}

impl ReaderQos {
    pub fn from_env() -> Result<ReaderQos, String> {
        match std::env::var("LATENCY_READER_QOS").as_deref() {
            Err(_) | Ok("") | Ok("reliable") => Ok(ReaderQos::Reliable),
            Ok("best_effort") => Ok(ReaderQos::BestEffort),
            Ok(v) => Err(format!(
                "LATENCY_READER_QOS={v}: expected reliable or best_effort"
            )),
        }
    }
    pub fn label(self) -> &'static str {
        match self {
            ReaderQos::Reliable => "reliable",
            ReaderQos::BestEffort => "best_effort",
        }
    }
}

/// Which of the node's outputs the probe reads, from `LATENCY_NODE_READERS`: `all` (default:
/// `thrust_command`, `achieved_wrench` and `allocation_status`, as a driver and a monitor
/// together would) or `thrust_command` (only what a thruster driver reads: the node's other
/// writers then have no reader, as the C++ peer's single output has one). `thrust_command`
/// leaves the node's skips uncounted (`allocation_status` carries them), so only `--cpp`
/// takes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NodeReaders {
    All,
    ThrustCommand,
}

impl NodeReaders {
    pub fn from_env() -> Result<NodeReaders, String> {
        match std::env::var("LATENCY_NODE_READERS").as_deref() {
            Err(_) | Ok("") | Ok("all") => Ok(NodeReaders::All),
            Ok("thrust_command") => Ok(NodeReaders::ThrustCommand),
            Ok(v) => Err(format!(
                "LATENCY_NODE_READERS={v}: expected all or thrust_command"
            )),
        }
    }
    pub fn label(self) -> &'static str {
        match self {
            NodeReaders::All => "thrust_command, achieved_wrench, allocation_status",
            NodeReaders::ThrustCommand => "thrust_command only",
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
    let builder = DomainParticipantBuilder::new(domain_id)
        .with_only_networks([IpAddr::from(Ipv4Addr::LOCALHOST)]);
    // RustDDS ends its threads when a signal interrupts their wait: a SIGCHLD of an exiting
    // child did (one in ~10 subject restarts, "dp_event_loop poll failed: Interrupted"), and the
    // probe then never heard from anyone again. So its threads block signals.
    let participant =
        rov_thrust_allocator::ros::dds_threads::with_signals_blocked(|| builder.build()).map_err(
            |e| format!("probe: cannot create a DDS participant in domain {domain_id}: {e}"),
        )?;
    Context::from_domain_participant(participant)
        .map_err(|e| format!("probe: cannot create a ros2-client context: {e}"))
}

impl Probe {
    pub fn new(
        domain_id: u16,
        reader_qos: ReaderQos,
        node_readers: NodeReaders,
    ) -> Result<Probe, String> {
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
        for s in [Subject::Node, Subject::Peer, Subject::Hop, Subject::Cpp] {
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
        let all = node_readers == NodeReaders::All;
        let mut achieved: Vec<Option<Subscription<WrenchStamped>>> = Vec::new();
        for (ns, wanted) in [("", all), ("/cpp", true)] {
            if !wanted {
                achieved.push(None);
                continue;
            }
            let t = node
                .create_topic(
                    &topic_name(&format!("{ns}/achieved_wrench"))?,
                    wrench_type(),
                    &sub_qos,
                )
                .map_err(|e| dds("topic achieved_wrench", &e))?;
            achieved.push(Some(
                node.create_subscription(&t, Some(sub_qos.clone()))
                    .map_err(|e| dds("subscription achieved_wrench", &e))?,
            ));
        }
        let cpp_achieved = achieved.pop().flatten();
        let node_achieved = achieved.pop().flatten();
        let status: Option<Subscription<AllocationStatus>> = if all {
            let t = node
                .create_topic(
                    &topic_name("/allocation_status")?,
                    MessageTypeName::new(MSGS, "AllocationStatus"),
                    &sub_qos,
                )
                .map_err(|e| dds("topic allocation_status", &e))?;
            Some(
                node.create_subscription(&t, Some(sub_qos.clone()))
                    .map_err(|e| dds("subscription allocation_status", &e))?,
            )
        } else {
            None
        };
        let spinner = node.spinner().map_err(|e| dds("the probe's spinner", &e))?;

        let (tx, rx) = mpsc::channel();
        let (stop_tx, stop_rx) = smol::channel::bounded::<()>(1);
        let peer_commands = commands.pop().unwrap();
        let node_commands = commands.pop().unwrap();
        let tx_hop = tx.clone();
        let receiver = thread::Builder::new()
            .name("probe-rx".into())
            .spawn(move || {
                receive(
                    spinner,
                    [node_commands, peer_commands],
                    [node_achieved, cpp_achieved],
                    status,
                    tx,
                    stop_rx,
                )
            })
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
            context,
            _node: node,
            _hop_context: hop_context,
            _hop_node: hop_node,
            wrench,
            col: Collector {
                rx,
                replies: std::array::from_fn(|_| HashMap::new()),
                legs: std::array::from_fn(|_| HashMap::new()),
                commands: [0; SUBJECTS],
                status: None,
                statuses: 0,
            },
            stop: vec![stop_tx, hop_stop_tx],
            receivers: vec![receiver, hop_receiver],
            sent: [0; SUBJECTS],
            sent_wall: std::array::from_fn(|_| HashMap::new()),
            publish_errors: 0,
        })
    }

    /// What the probe's participant has discovered of `s`: the readers of its wrench topic and
    /// the writers of its reply topics, with their GUIDs and locators (why a subject that is
    /// alive may not answer).
    pub fn discovery_of(&self, s: Subject) -> String {
        let dp = self.context.domain_participant();
        let wrench = format!("rt{}", s.wrench_topic());
        let ns = s.wrench_topic().trim_end_matches("/wrench");
        let replies = [
            format!("rt{ns}/thrust_command"),
            format!("rt{ns}/achieved_wrench"),
        ];
        let readers: Vec<String> = dp
            .discovered_readers()
            .iter()
            .filter(|r| *r.subscription_topic_data.topic_name() == wrench)
            .map(|r| {
                format!(
                    "{:?} at {:?}",
                    r.reader_proxy.remote_reader_guid, r.reader_proxy.unicast_locator_list
                )
            })
            .collect();
        let writers: Vec<String> = dp
            .discovered_writers()
            .iter()
            .filter(|w| replies.contains(w.publication_topic_data.topic_name()))
            .map(|w| {
                format!(
                    "{} {:?} at {:?}",
                    w.publication_topic_data.topic_name(),
                    w.writer_proxy.remote_writer_guid,
                    w.writer_proxy.unicast_locator_list
                )
            })
            .collect();
        format!(
            "the probe has discovered {} reader(s) of {wrench}: [{}]; {} writer(s) of its replies: [{}]",
            readers.len(),
            readers.join("; "),
            writers.len(),
            writers.join("; ")
        )
    }

    /// Publishes wrench `seq` of phase `tag` to `s`; returns the instant just before.
    pub fn publish(&mut self, s: Subject, tag: i32, seq: u32) -> Instant {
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
        let stamp = msg.header.stamp;
        self.sent_wall[s.index()].insert(stamp, wall_ns());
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
    [node_commands, peer_commands]: [Subscription<ThrustCommand>; 2],
    [node_achieved, cpp_achieved]: [Option<Subscription<WrenchStamped>>; 2],
    status: Option<Subscription<AllocationStatus>>,
    tx: Sender<Event>,
    stop: smol::channel::Receiver<()>,
) {
    /// A subscription's stream, or one that never yields when the probe does not read it.
    type Read<M> = ros2_client::ReadResult<(M, ros2_client::MessageInfo)>;
    fn stream_of<M: 'static + serde::de::DeserializeOwned>(
        s: &Option<Subscription<M>>,
    ) -> futures::stream::Fuse<futures::stream::LocalBoxStream<'_, Read<M>>> {
        match s {
            Some(s) => s.async_stream().boxed_local().fuse(),
            None => futures::stream::pending().boxed_local().fuse(),
        }
    }
    smol::block_on(async {
        let spin = spinner.spin().fuse();
        let a = node_commands.async_stream();
        let b = peer_commands.async_stream();
        let c = stream_of(&status);
        let d = stream_of(&node_achieved);
        let e = stream_of(&cpp_achieved);
        let stop = stop.recv().fuse();
        futures::pin_mut!(spin, a, b, c, d, e, stop);
        loop {
            let e = futures::select! {
                _ = spin => continue,
                _ = stop => break,
                m = a.select_next_some() => match m {
                    Ok((m, info)) => Event::Command { subject: Subject::Node, stamp: m.header.stamp, at: Instant::now(), legs: Legs::of(&info) },
                    Err(_) => continue,
                },
                m = b.select_next_some() => match m {
                    Ok((m, info)) => Event::Command { subject: Subject::Peer, stamp: m.header.stamp, at: Instant::now(), legs: Legs::of(&info) },
                    Err(_) => continue,
                },
                m = c.select_next_some() => match m {
                    Ok((m, _)) => Event::Status { skipped: m.skipped_count, rejected: m.rejected_count },
                    Err(_) => continue,
                },
                m = d.select_next_some() => match m {
                    Ok((m, info)) => Event::Command { subject: Subject::NodeAchieved, stamp: m.header.stamp, at: Instant::now(), legs: Legs::of(&info) },
                    Err(_) => continue,
                },
                m = e.select_next_some() => match m {
                    Ok((m, info)) => Event::Command { subject: Subject::Cpp, stamp: m.header.stamp, at: Instant::now(), legs: Legs::of(&info) },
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
                    Ok((m, info)) => Event::Command { subject: Subject::Hop, stamp: m.header.stamp, at: Instant::now(), legs: Legs::of(&info) },
                    Err(_) => continue,
                },
            };
            if tx.send(e).is_err() {
                break;
            }
        }
    });
}
