//! The DDS harness of the end-to-end tests: a second ros2-client participant (the probe)
//! that drives the node under test, records what it publishes, waits with timeouts whose
//! failure says what never happened, and calls the node's parameter services.
//!
//! All participants of one test run share a DDS domain derived from the process id
//! (100..230), so concurrent runs do not see each other. Where they talk depends on the
//! tier ([`Tier`]): in the loopback tier (`tests/ros2/netns.sh`) the node runs in this
//! process and everything uses only the loopback interface; in the two-host tier
//! (`tests/ros2/twohost.sh`) the node is the built binary, started on the "vehicle"
//! namespace through `ROV_NODE_LAUNCHER`, and the probe talks to it from the "topside"
//! namespace over a 1500-byte-MTU link, on the topside address only.

use std::net::{IpAddr, Ipv4Addr};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::parameters::raw;
use ros2_client::qos::{History, QosProfile};
use ros2_client::rcl_interfaces::{
    GetParametersRequest, GetParametersResponse, SetParametersRequest, SetParametersResponse,
};
use ros2_client::{
    Client, Context, Message, MessageTypeName, Name, Node, NodeName, NodeOptions, Parameter,
    ParameterValue, Publisher, ServiceMapping, ServiceTypeName, Subscription,
};
use rov_thrust_allocator::ros::{self, msgs::*};
use serde::de::DeserializeOwned;

/// Longest wait for DDS discovery plus the first answer.
pub const DISCOVERY_TIMEOUT: Duration = Duration::from_secs(15);
/// Longest wait for a service reply, and the interval at which the request is repeated.
const SERVICE_TIMEOUT: Duration = Duration::from_secs(10);
const SERVICE_RETRY: Duration = Duration::from_millis(500);
/// Interval at which the probe republishes its wrench until the node answers.
pub const REPUBLISH: Duration = Duration::from_millis(50);
/// Longest wait for a message that follows one already received.
pub const FOLLOW_UP_TIMEOUT: Duration = Duration::from_secs(5);

// ----------------------------------------------------------------------------- the network

pub fn domain_id() -> u16 {
    100 + (std::process::id() % 130) as u16
}

/// Where the tests run, from the environment that `tests/ros2/netns.sh` or
/// `tests/ros2/twohost.sh` set up.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Tier {
    /// One host, loopback only (MTU 65536): the node in this process.
    Loopback,
    /// Two hosts on a 1500-byte-MTU link (`ROV_TIER=twohost`): the node is the binary,
    /// run through `launcher` on the vehicle; the probe uses `topside` only.
    TwoHost {
        launcher: Vec<String>,
        topside: Ipv4Addr,
        mtu: usize,
    },
}

pub fn tier() -> Tier {
    if std::env::var("ROV_TIER").as_deref() != Ok("twohost") {
        return Tier::Loopback;
    }
    let var = |k: &str| {
        std::env::var(k).unwrap_or_else(|_| {
            panic!("ROV_TIER=twohost without {k}: run through tests/ros2/twohost.sh")
        })
    };
    let launcher: Vec<String> = var("ROV_NODE_LAUNCHER")
        .split_whitespace()
        .map(str::to_string)
        .collect();
    assert!(!launcher.is_empty(), "ROV_NODE_LAUNCHER is empty");
    Tier::TwoHost {
        launcher,
        topside: var("ROV_TOPSIDE_ADDR")
            .parse()
            .expect("ROV_TOPSIDE_ADDR is an IPv4 address"),
        mtu: var("ROV_LINK_MTU")
            .parse()
            .expect("ROV_LINK_MTU is a number"),
    }
}

/// The network of a node started in this process (loopback tier; in the two-host tier
/// only for nodes that fail before touching DDS).
pub fn network() -> ros::Network {
    ros::Network {
        domain_id: domain_id(),
        localhost_only: true,
    }
}

/// The probe's own DDS participant: loopback only, or the topside address only.
fn participant() -> Context {
    let only = match tier() {
        Tier::Loopback => Ipv4Addr::LOCALHOST,
        Tier::TwoHost { topside, .. } => topside,
    };
    let builder =
        DomainParticipantBuilder::new(domain_id()).with_only_networks([IpAddr::from(only)]);
    // Its RustDDS threads block signals: a SIGCHLD of a binary the test started must not end
    // them (rov_thrust_allocator::ros::dds_threads).
    let participant =
        rov_thrust_allocator::ros::dds_threads::with_signals_blocked(|| builder.build());
    Context::from_domain_participant(participant.expect("probe DDS participant"))
        .expect("probe context")
}

/// The largest serialized sample (CDR with its 4-byte encapsulation header) that RustDDS
/// 0.15.1 sends unfragmented from a reliable writer to a reader reached over an
/// interface of this MTU: the datagram budget `mtu - 48` (`payload_budget_for_mtu`,
/// src/rtps/constant.rs) less a HEARTBEAT (32) and the DATA submessage overhead (48)
/// (`max_unfragmented_serialized_payload`, src/rtps/writer.rs). Larger replies go out as
/// DATA_FRAG, which 0.15.1 writes malformed when it carries inline QoS, as every service
/// reply does (docs/rustdds-datafrag-inline-qos.md).
pub fn largest_unfragmented_reply(mtu: usize) -> usize {
    mtu - 48 - 32 - 48
}

pub fn qos() -> QosProfile {
    QosProfile::publisher_default().history(History::KeepLast { depth: 50 })
}

// ----------------------------------------------------------------------- the node under test

pub fn ukwial() -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("params/ukwial.yaml")
        .display()
        .to_string()
}

/// Node arguments: the Ukwial params file, namespace `/<ns>`, `/diagnostics` kept in the
/// namespace so that parallel tests do not read each other's diagnostics.
pub fn node_args(ns: &str, extra: &[&str]) -> Vec<String> {
    node_args_for(&ukwial(), ns, extra)
}

/// [`node_args`] with another params file (a path).
pub fn node_args_for(params: &str, ns: &str, extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = [
        "--ros-args",
        "--params-file",
        params,
        "-r",
        &format!("__ns:=/{ns}"),
        "-r",
        &format!("/diagnostics:=/{ns}/diagnostics"),
        "--log-level",
        "error",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

pub fn unique_ns(test: &str) -> String {
    format!("e2e_{}_{test}", std::process::id())
}

/// The node under test: in this process (loopback tier), or the binary on the vehicle
/// (two-host tier).
pub enum NodeUnderTest {
    InProcess(ros::NodeHandle),
    Vehicle(VehicleNode),
}

/// The binary started on the vehicle, with its stderr log; dropping it (a test that
/// panicked) kills it, so that it cannot outlive the test.
pub struct VehicleNode {
    child: Child,
    log: PathBuf,
}

impl NodeUnderTest {
    /// Stops the node as a signal would (zero thrust first) and waits for it; `Err` says
    /// why it did not stop cleanly.
    pub fn shutdown(self) -> Result<(), String> {
        match self {
            NodeUnderTest::InProcess(h) => h.shutdown().map_err(|e| e.to_string()),
            NodeUnderTest::Vehicle(mut v) => v.stop(),
        }
    }
}

impl VehicleNode {
    fn stop(&mut self) -> Result<(), String> {
        let log = || std::fs::read_to_string(&self.log).unwrap_or_default();
        if let Ok(Some(status)) = self.child.try_wait() {
            return Err(format!(
                "the node had already exited ({status}); its log:\n{}",
                log()
            ));
        }
        let _ = Command::new("kill")
            .args(["-INT", &self.child.id().to_string()])
            .status();
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            match self.child.try_wait() {
                Ok(Some(s)) if s.success() => return Ok(()),
                Ok(Some(s)) => {
                    return Err(format!(
                        "the node exited with {s} after SIGINT; its log:\n{}",
                        log()
                    ))
                }
                _ if Instant::now() > deadline => {
                    let _ = self.child.kill();
                    let _ = self.child.wait();
                    return Err(format!(
                        "the node did not exit within 5 s of SIGINT; its log:\n{}",
                        log()
                    ));
                }
                _ => std::thread::sleep(Duration::from_millis(20)),
            }
        }
    }
}

impl Drop for VehicleNode {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Starts the node in namespace `/<ns>` with `extra` arguments: in this process, or in
/// the two-host tier as the binary on the vehicle (its stderr in the test's target tmp
/// dir). The binary is up when the probe sees it: every probe wait allows for discovery.
pub fn start(ns: &str, extra: &[&str]) -> NodeUnderTest {
    start_for(&ukwial(), ns, extra)
}

/// [`start`] with another params file (a path).
pub fn start_for(params: &str, ns: &str, extra: &[&str]) -> NodeUnderTest {
    let node_args = |ns: &str, extra: &[&str]| node_args_for(params, ns, extra);
    match tier() {
        Tier::Loopback => match ros::spawn(node_args(ns, extra), network()) {
            Ok(h) => NodeUnderTest::InProcess(h),
            Err(e) => panic!("node did not start: {e}"),
        },
        Tier::TwoHost { .. } => {
            let log = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("{ns}.log"));
            let log_file = std::fs::File::create(&log).expect("create the node's log file");
            let child = binary()
                .args(node_args(ns, extra))
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(log_file)
                .spawn()
                .expect("start the node binary on the vehicle");
            NodeUnderTest::Vehicle(VehicleNode { child, log })
        }
    }
}

/// The built binary on this run's domain: loopback only, or in the two-host tier on the
/// vehicle (through the launcher), discovering over the link (`SUBNET`).
pub fn binary() -> Command {
    let bin = env!("CARGO_BIN_EXE_thrust_allocator");
    let (mut c, range) = match tier() {
        Tier::Loopback => (Command::new(bin), "LOCALHOST"),
        Tier::TwoHost { launcher, .. } => {
            let mut c = Command::new(&launcher[0]);
            c.args(&launcher[1..]).arg(bin);
            (c, "SUBNET")
        }
    };
    c.env("ROS_DOMAIN_ID", domain_id().to_string());
    c.env("ROS_AUTOMATIC_DISCOVERY_RANGE", range);
    c.env_remove("ROS_LOCALHOST_ONLY");
    c
}

// -------------------------------------------------------------------------------- messages

pub fn wrench(sec: i32, w: [f64; 6], frame: &str) -> WrenchStamped {
    WrenchStamped {
        header: Header {
            stamp: Time {
                sec,
                nanosec: 123_456_789,
            },
            frame_id: frame.into(),
        },
        wrench: Wrench::from_array(&w),
    }
}

pub fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

/// A message that carries a `header.stamp`, so that an answer can be matched to its wrench.
pub trait Stamped {
    fn stamp(&self) -> Time;
}

impl Stamped for ThrustCommand {
    fn stamp(&self) -> Time {
        self.header.stamp
    }
}

impl Stamped for AllocationStatus {
    fn stamp(&self) -> Time {
        self.header.stamp
    }
}

impl Stamped for WrenchStamped {
    fn stamp(&self) -> Time {
        self.header.stamp
    }
}

// -------------------------------------------------------------------------------- recorder

/// Every message of one topic, with its arrival instant.
pub struct Recorder<M: 'static> {
    sub: Subscription<M>,
    pub got: Vec<(Instant, M)>,
    /// Samples that never reached this reader: gaps in each writer's sequence numbers
    /// (lost on the way, or overwritten in a writer's history before they were acknowledged).
    pub missed: u64,
    last_seq: Vec<(ros2_client::Gid, i64)>,
}

impl<M: DeserializeOwned + 'static> Recorder<M> {
    pub fn pump(&mut self) {
        while let Ok(Some((m, info))) = self.sub.take() {
            let (gid, seq) = (info.publisher_gid(), info.sequence_number());
            match self.last_seq.iter_mut().find(|(g, _)| *g == gid) {
                Some((_, last)) => {
                    self.missed += (seq - *last - 1).max(0) as u64;
                    *last = seq;
                }
                None => self.last_seq.push((gid, seq)),
            }
            self.got.push((Instant::now(), m));
        }
    }

    /// The messages that arrived at or after `t`.
    pub fn since(&self, t: Instant) -> impl Iterator<Item = &M> {
        self.got
            .iter()
            .filter(move |(at, _)| *at >= t)
            .map(|(_, m)| m)
    }
}

impl<M: Stamped + Clone + 'static> Recorder<M> {
    /// The latest message with this stamp.
    pub fn latest(&self, stamp: Time) -> Option<M> {
        self.latest_where(stamp, |_| true)
    }

    /// The latest message with this stamp for which `also` holds.
    pub fn latest_where(&self, stamp: Time, also: impl Fn(&M) -> bool) -> Option<M> {
        self.got
            .iter()
            .rev()
            .find(|(_, m)| m.stamp() == stamp && also(m))
            .map(|(_, m)| m.clone())
    }
}

pub fn topic(
    node: &Node,
    name: &str,
    package: &str,
    type_name: &str,
) -> ros2_client::dds::rustdds::Topic {
    node.create_topic(
        &Name::parse(name).expect("topic name"),
        MessageTypeName::new(package, type_name),
        &qos(),
    )
    .expect("topic")
}

pub fn recorder<M: DeserializeOwned + 'static>(
    node: &mut Node,
    name: &str,
    package: &str,
    type_name: &str,
) -> Recorder<M> {
    let t = topic(node, name, package, type_name);
    Recorder {
        sub: node
            .create_subscription(&t, Some(qos()))
            .expect("subscription"),
        got: Vec::new(),
        missed: 0,
        last_seq: Vec::new(),
    }
}

// ----------------------------------------------------------------------------------- probe

/// A second participant that drives the node and records what it publishes.
pub struct Probe {
    pub node: Node,
    ns: String,
    pub wrench: Publisher<WrenchStamped>,
    pub commands: Recorder<ThrustCommand>,
    pub statuses: Recorder<AllocationStatus>,
    pub achieved: Recorder<WrenchStamped>,
    pub diagnostics: Recorder<DiagnosticArray>,
}

impl Probe {
    /// A probe for the node in namespace `/<ns>`; its wrench writer uses `wrench_qos`.
    pub fn new(ns: &str, wrench_qos: QosProfile) -> Probe {
        let mut node = participant()
            .new_node(
                NodeName::new(&format!("/{ns}"), "probe").expect("probe node name"),
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .expect("probe node");
        let spinner = node.spinner().expect("probe spinner");
        std::thread::spawn(move || smol::block_on(spinner.spin()));
        let wrench_topic = topic(
            &node,
            &format!("/{ns}/wrench"),
            "geometry_msgs",
            "WrenchStamped",
        );
        let wrench = node
            .create_publisher(&wrench_topic, Some(wrench_qos))
            .expect("wrench publisher");
        let commands = recorder(
            &mut node,
            &format!("/{ns}/thrust_command"),
            MSGS_PACKAGE,
            "ThrustCommand",
        );
        let statuses = recorder(
            &mut node,
            &format!("/{ns}/allocation_status"),
            MSGS_PACKAGE,
            "AllocationStatus",
        );
        let achieved = recorder(
            &mut node,
            &format!("/{ns}/achieved_wrench"),
            "geometry_msgs",
            "WrenchStamped",
        );
        let diagnostics = recorder(
            &mut node,
            &format!("/{ns}/diagnostics"),
            "diagnostic_msgs",
            "DiagnosticArray",
        );
        Probe {
            node,
            ns: ns.to_string(),
            wrench,
            commands,
            statuses,
            achieved,
            diagnostics,
        }
    }

    pub fn pump(&mut self) {
        self.commands.pump();
        self.statuses.pump();
        self.achieved.pump();
        self.diagnostics.pump();
    }

    /// Publishes `msg` (when given) every [`REPUBLISH`] and pumps until `found` returns
    /// something, or `None` after `timeout`.
    pub fn poll<T>(
        &mut self,
        msg: Option<&WrenchStamped>,
        timeout: Duration,
        mut found: impl FnMut(&Probe) -> Option<T>,
    ) -> Option<T> {
        let deadline = Instant::now() + timeout;
        let mut next_publish = Instant::now();
        loop {
            if let Some(m) = msg {
                if Instant::now() >= next_publish {
                    let _ = self.wrench.publish(m.clone());
                    next_publish = Instant::now() + REPUBLISH;
                }
            }
            self.pump();
            if let Some(t) = found(self) {
                return Some(t);
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// [`Probe::poll`], but panics with `what` (and what did arrive) after `timeout`.
    pub fn until<T>(
        &mut self,
        msg: Option<&WrenchStamped>,
        timeout: Duration,
        what: &str,
        found: impl FnMut(&Probe) -> Option<T>,
    ) -> T {
        match self.poll(msg, timeout, found) {
            Some(t) => t,
            None => panic!(
                "{what} within {timeout:?} (received {} thrust_command, {} allocation_status, last status: {:?})",
                self.commands.got.len(),
                self.statuses.got.len(),
                self.statuses
                    .got
                    .last()
                    .map(|(_, s)| (s.status, s.status_text.clone(), s.rejected_count))
            ),
        }
    }

    /// Publishes `msg` until a thrust_command with its stamp arrives.
    pub fn command_for(&mut self, msg: &WrenchStamped, what: &str) -> ThrustCommand {
        let stamp = msg.header.stamp;
        self.until(Some(msg), DISCOVERY_TIMEOUT, what, |p| {
            p.commands.latest(stamp)
        })
    }

    /// Waits for an allocation_status with this stamp.
    pub fn status_for(&mut self, stamp: Time, what: &str) -> AllocationStatus {
        self.until(None, FOLLOW_UP_TIMEOUT, what, |p| p.statuses.latest(stamp))
    }

    /// Publishes `msg` until the node reports it rejected (matched by stamp).
    pub fn rejected_status(&mut self, msg: &WrenchStamped, what: &str) -> AllocationStatus {
        let stamp = msg.header.stamp;
        self.until(Some(msg), DISCOVERY_TIMEOUT, what, |p| {
            p.statuses.latest_where(stamp, |s| {
                s.status == AllocationStatus::STATUS_REJECTED_INPUT
            })
        })
    }

    // ------------------------------------------------------------------------- services

    pub fn client<Req: Message + Clone + 'static, Resp: Message + 'static>(
        &mut self,
        service: &str,
        type_name: &str,
    ) -> Client<Req, Resp> {
        let fqn = format!("/{}/thrust_allocator", self.ns);
        self.node
            .create_client(
                ServiceMapping::Enhanced,
                &Name::new(&fqn, service).expect("service name"),
                &ServiceTypeName::new("rcl_interfaces", type_name),
                qos(),
                qos(),
            )
            .expect("service client")
    }

    /// Calls `service` on the node under test and waits for its answer.
    pub fn call<Req: Message + Clone + 'static, Resp: Message + 'static>(
        &mut self,
        service: &str,
        type_name: &str,
        req: Req,
    ) -> Resp {
        match self.try_call(service, type_name, req, SERVICE_TIMEOUT) {
            Some(resp) => resp,
            None => panic!("no response from {service} within {SERVICE_TIMEOUT:?}"),
        }
    }

    /// [`Probe::call`], but `None` when no answer came within `timeout` (the service
    /// itself must appear within [`DISCOVERY_TIMEOUT`]).
    pub fn try_call<Req: Message + Clone + 'static, Resp: Message + 'static>(
        &mut self,
        service: &str,
        type_name: &str,
        req: Req,
        timeout: Duration,
    ) -> Option<Resp> {
        let client: Client<Req, Resp> = self.client(service, type_name);
        let matched = smol::block_on(smol::future::or(
            async {
                client.wait_for_service(&self.node).await;
                true
            },
            async {
                smol::Timer::after(DISCOVERY_TIMEOUT).await;
                false
            },
        ));
        assert!(
            matched,
            "the node's {service} service never appeared within {DISCOVERY_TIMEOUT:?}"
        );
        // The client may see the server before the server sees the client; a reply sent
        // before that is lost (volatile), so ask again. Every request here is idempotent.
        let deadline = Instant::now() + timeout;
        loop {
            let id = client.send_request(req.clone()).expect("send request");
            let retry_at = Instant::now() + SERVICE_RETRY;
            while Instant::now() < retry_at {
                match client.receive_response() {
                    Ok(Some((rid, resp))) if rid == id => return Some(resp),
                    Ok(_) => std::thread::sleep(Duration::from_millis(5)),
                    Err(e) => panic!("bad response from {service}: {e}"),
                }
            }
            if Instant::now() >= deadline {
                return None;
            }
        }
    }

    /// Sets one parameter of the node under test; its result.
    pub fn set(&mut self, name: &str, value: ParameterValue) -> raw::SetParametersResult {
        let req = SetParametersRequest {
            parameter: vec![Parameter {
                name: name.into(),
                value,
            }
            .into()],
        };
        let mut resp: SetParametersResponse = self.call("set_parameters", "SetParameters", req);
        assert_eq!(
            resp.results.len(),
            1,
            "set_parameters must answer once per parameter"
        );
        resp.results.remove(0)
    }

    /// One parameter of the node under test.
    pub fn get(&mut self, name: &str) -> ParameterValue {
        let req = GetParametersRequest {
            names: vec![name.into()],
        };
        let mut resp: GetParametersResponse = self.call("get_parameters", "GetParameters", req);
        ParameterValue::from(resp.values.remove(0))
    }
}
