//! End-to-end tests of the ROS 2 node over real DDS on this host.
//!
//! Each test starts its own node (in-process through `ros::spawn`, or the built binary for
//! exit codes and signals) in a namespace of its own, and talks to it from a second
//! ros2-client participant. All tests of one run share a DDS domain derived from the process
//! id (100..230), so concurrent runs do not see each other, and all participants use only
//! the loopback interface (`ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` for the binary), so
//! nothing leaves the host. Every wait has a timeout whose failure message says what never
//! happened.

#![cfg(feature = "node")]

use std::net::{IpAddr, Ipv4Addr};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::parameters::raw;
use ros2_client::qos::{History, QosProfile};
use ros2_client::rcl_interfaces::{
    DescribeParametersRequest, DescribeParametersResponse, GetParametersRequest,
    GetParametersResponse, ListParametersRequest, ListParametersResponse, SetParametersRequest,
    SetParametersResponse,
};
use ros2_client::{
    Client, Context, Message, MessageTypeName, Name, Node, NodeName, NodeOptions, Parameter,
    ParameterValue, Publisher, ServiceMapping, ServiceTypeName, Subscription,
};
use rov_thrust_allocator::ros::{self, msgs::*};
use serde::de::DeserializeOwned;

/// Paper example 1 (Garus; see ../shared/paper/NOTES.md): τ = [X 300 N, Y −50 N, N 10 N·m].
const PAPER_THRUST: [f64; 5] = [67.471, 103.957, -119.018, -52.411, 0.0];
/// The golden values are printed to 3 decimals.
const PAPER_TOL_N: f64 = 1e-3;
/// Body frame of params/ukwial.yaml.
const UKWIAL_FRAME: &str = "base_link_frd";
/// Longest wait for DDS discovery plus the first answer.
const DISCOVERY_TIMEOUT: Duration = Duration::from_secs(15);
/// Longest wait for a service reply, and the interval at which the request is repeated.
const SERVICE_TIMEOUT: Duration = Duration::from_secs(10);
const SERVICE_RETRY: Duration = Duration::from_millis(500);
/// Interval at which the probe republishes its wrench until the node answers.
const REPUBLISH: Duration = Duration::from_millis(50);

fn domain_id() -> u16 {
    100 + (std::process::id() % 130) as u16
}

fn network() -> ros::Network {
    ros::Network {
        domain_id: domain_id(),
        localhost_only: true,
    }
}

fn participant(localhost_only: bool) -> Context {
    let mut builder = DomainParticipantBuilder::new(domain_id());
    if localhost_only {
        builder = builder.with_only_networks([IpAddr::from(Ipv4Addr::LOCALHOST)]);
    }
    Context::from_domain_participant(builder.build().expect("probe DDS participant"))
        .expect("probe context")
}

fn ukwial() -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("params/ukwial.yaml")
        .display()
        .to_string()
}

/// Node arguments: the Ukwial params file, namespace `/<ns>`, `/diagnostics` kept in the
/// namespace so that parallel tests do not read each other's diagnostics.
fn node_args(ns: &str, extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = [
        "--ros-args",
        "--params-file",
        &ukwial(),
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

fn unique_ns(test: &str) -> String {
    format!("e2e_{}_{test}", std::process::id())
}

fn qos() -> QosProfile {
    QosProfile::publisher_default().history(History::KeepLast { depth: 50 })
}

fn paper_wrench(sec: i32, frame: &str) -> WrenchStamped {
    wrench(sec, [300.0, -50.0, 0.0, 0.0, 0.0, 10.0], frame)
}

fn wrench(sec: i32, w: [f64; 6], frame: &str) -> WrenchStamped {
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

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

/// A second participant that drives the node and records what it publishes.
struct Probe {
    node: Node,
    ns: String,
    wrench: Publisher<WrenchStamped>,
    commands: Recorder<ThrustCommand>,
    statuses: Recorder<AllocationStatus>,
    achieved: Recorder<WrenchStamped>,
    diagnostics: Recorder<DiagnosticArray>,
}

struct Recorder<M: 'static> {
    sub: Subscription<M>,
    got: Vec<(Instant, M)>,
}

impl<M: DeserializeOwned + 'static> Recorder<M> {
    fn pump(&mut self) {
        while let Ok(Some((m, _))) = self.sub.take() {
            self.got.push((Instant::now(), m));
        }
    }

    fn since(&self, t: Instant) -> impl Iterator<Item = &M> {
        self.got
            .iter()
            .filter(move |(at, _)| *at >= t)
            .map(|(_, m)| m)
    }
}

impl Probe {
    fn new(ns: &str, wrench_qos: QosProfile) -> Probe {
        Probe::on(participant(true), ns, wrench_qos)
    }

    fn on(context: Context, ns: &str, wrench_qos: QosProfile) -> Probe {
        let mut node = context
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

    fn pump(&mut self) {
        self.commands.pump();
        self.statuses.pump();
        self.achieved.pump();
        self.diagnostics.pump();
    }

    /// Publishes `msg` (when given) every [`REPUBLISH`] and pumps until `found` returns
    /// something, or panics with `what` after `timeout`.
    fn until<T>(
        &mut self,
        msg: Option<&WrenchStamped>,
        timeout: Duration,
        what: &str,
        mut found: impl FnMut(&Probe) -> Option<T>,
    ) -> T {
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
                return t;
            }
            if Instant::now() >= deadline {
                panic!(
                    "{what} within {timeout:?} (received {} thrust_command, {} allocation_status, last status: {:?})",
                    self.commands.got.len(),
                    self.statuses.got.len(),
                    self.statuses
                        .got
                        .last()
                        .map(|(_, s)| (s.status, s.status_text.clone(), s.rejected_count))
                );
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Publishes `msg` until a thrust_command with its stamp arrives.
    fn command_for(&mut self, msg: &WrenchStamped, what: &str) -> ThrustCommand {
        let stamp = msg.header.stamp;
        self.until(Some(msg), DISCOVERY_TIMEOUT, what, |p| {
            p.commands
                .got
                .iter()
                .rev()
                .find(|(_, c)| c.header.stamp == stamp)
                .map(|(_, c)| c.clone())
        })
    }

    fn status_for(&mut self, stamp: Time, what: &str) -> AllocationStatus {
        self.until(None, Duration::from_secs(5), what, |p| {
            p.statuses
                .got
                .iter()
                .rev()
                .find(|(_, s)| s.header.stamp == stamp)
                .map(|(_, s)| s.clone())
        })
    }

    fn client<Req: Message + Clone + 'static, Resp: Message + 'static>(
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
    fn call<Req: Message + Clone + 'static, Resp: Message + 'static>(
        &mut self,
        service: &str,
        type_name: &str,
        req: Req,
    ) -> Resp {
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
        let deadline = Instant::now() + SERVICE_TIMEOUT;
        loop {
            let id = client.send_request(req.clone()).expect("send request");
            let retry_at = Instant::now() + SERVICE_RETRY;
            while Instant::now() < retry_at {
                match client.receive_response() {
                    Ok(Some((rid, resp))) if rid == id => return resp,
                    Ok(_) => std::thread::sleep(Duration::from_millis(5)),
                    Err(e) => panic!("bad response from {service}: {e}"),
                }
            }
            assert!(
                Instant::now() < deadline,
                "no response from {service} within {SERVICE_TIMEOUT:?}"
            );
        }
    }

    fn set(&mut self, name: &str, value: ParameterValue) -> raw::SetParametersResult {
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

    fn get(&mut self, name: &str) -> ParameterValue {
        let req = GetParametersRequest {
            names: vec![name.into()],
        };
        let mut resp: GetParametersResponse = self.call("get_parameters", "GetParameters", req);
        ParameterValue::from(resp.values.remove(0))
    }
}

fn topic(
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

fn recorder<M: DeserializeOwned + 'static>(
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
    }
}

fn start(ns: &str, extra: &[&str]) -> ros::NodeHandle {
    start_on(network(), ns, extra)
}

fn start_on(net: ros::Network, ns: &str, extra: &[&str]) -> ros::NodeHandle {
    match ros::spawn(node_args(ns, extra), net) {
        Ok(h) => h,
        Err(e) => panic!("node did not start: {e}"),
    }
}

#[test]
fn paper_example_is_allocated_over_dds_with_the_stamp_copied() {
    let ns = unique_ns("paper");
    let node = start(&ns, &[]);
    let mut p = Probe::new(&ns, qos());
    let msg = paper_wrench(1000, UKWIAL_FRAME);
    let cmd = p.command_for(&msg, "no thrust_command with the wrench's stamp arrived");
    assert_eq!(cmd.header.stamp, msg.header.stamp);
    assert_eq!(cmd.header.frame_id, UKWIAL_FRAME);
    assert_eq!(cmd.name, ["hfl", "hfr", "hrl", "hrr", "vert"]);
    assert!(
        close(&cmd.thrust, &PAPER_THRUST, PAPER_TOL_N),
        "thrust {:?}, paper {PAPER_THRUST:?}",
        cmd.thrust
    );
    assert_eq!(cmd.command_unit, vec!["rev/s"; 5]);
    assert!(cmd.saturated.iter().all(|s| !s));

    let status = p.status_for(
        msg.header.stamp,
        "no allocation_status with the wrench's stamp arrived",
    );
    assert_eq!(
        status.status,
        AllocationStatus::STATUS_OK,
        "{}",
        status.status_text
    );
    assert_eq!(status.method, "wls");
    assert!(close(
        &status.achieved.to_array(),
        &msg.wrench.to_array(),
        PAPER_TOL_N
    ));
    let achieved = p.until(
        None,
        Duration::from_secs(5),
        "no achieved_wrench with the wrench's stamp arrived",
        |p| {
            p.achieved
                .got
                .iter()
                .find(|(_, a)| a.header.stamp == msg.header.stamp)
                .map(|(_, a)| a.clone())
        },
    );
    assert!(close(
        &achieved.wrench.to_array(),
        &msg.wrench.to_array(),
        PAPER_TOL_N
    ));
    node.shutdown().expect("clean shutdown");
}

#[test]
fn saturation_is_reported_and_thruster_topics_follow_with_a_best_effort_writer() {
    let ns = unique_ns("saturation");
    let node = start(&ns, &["-p", "publish_thruster_topics:=true"]);
    // Sensor-data style writer: the node's best-effort reader must still match it.
    let mut p = Probe::new(
        &ns,
        QosProfile::subscription_default().history(History::KeepLast { depth: 5 }),
    );
    let hfl_topic = topic(
        &p.node,
        &format!("/{ns}/thrusters/hfl/cmd_thrust"),
        "std_msgs",
        "Float64",
    );
    let hfl: Subscription<Float64> = p
        .node
        .create_subscription(&hfl_topic, Some(qos()))
        .expect("hfl subscription");
    let msg = wrench(2000, [5000.0, 0.0, 0.0, 0.0, 0.0, 0.0], "");
    let cmd = p.command_for(
        &msg,
        "no thrust_command for the force.x = 5000 N wrench arrived",
    );
    assert!(
        cmd.thrust.iter().all(|f| f.abs() <= 150.0),
        "thrust outside ±150 N: {:?}",
        cmd.thrust
    );
    assert!(
        cmd.saturated.iter().any(|s| *s),
        "no thruster reported saturated: {:?}",
        cmd.saturated
    );
    let status = p.status_for(
        msg.header.stamp,
        "no allocation_status for the saturating wrench arrived",
    );
    assert_eq!(
        status.status,
        AllocationStatus::STATUS_SATURATED,
        "{}",
        status.status_text
    );
    assert!(
        status.unallocated.force.x > 1000.0,
        "unallocated {:?}",
        status.unallocated
    );
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut last = None;
    while Instant::now() < deadline {
        let _ = p.wrench.publish(msg.clone());
        while let Ok(Some((m, _))) = hfl.take() {
            last = Some(m.data);
        }
        if last.is_some_and(|f| (f - cmd.thrust[0]).abs() < 1e-9) {
            break;
        }
        std::thread::sleep(REPUBLISH);
    }
    assert_eq!(
        last,
        Some(cmd.thrust[0]),
        "thrusters/hfl/cmd_thrust never carried hfl's thrust"
    );
    node.shutdown().expect("clean shutdown");
}

#[test]
fn watchdog_commands_zero_thrust_when_wrenches_stop_and_clears_when_they_return() {
    let ns = unique_ns("watchdog");
    let node = start(&ns, &["-p", "wrench_timeout:=0.3"]);
    let mut p = Probe::new(&ns, qos());
    let msg = paper_wrench(3000, UKWIAL_FRAME);
    p.command_for(&msg, "no thrust_command for the first wrench arrived");
    let stopped = Instant::now();
    let zero = p.until(
        None,
        Duration::from_secs(3),
        "no zero thrust_command after the wrenches stopped",
        |p| {
            p.commands
                .since(stopped)
                .find(|c| c.thrust.iter().all(|f| *f == 0.0))
                .cloned()
        },
    );
    assert_eq!(zero.thrust.len(), 5);
    let wd = p.until(
        None,
        Duration::from_secs(3),
        "no allocation_status STATUS_WATCHDOG",
        |p| {
            p.statuses
                .since(stopped)
                .find(|s| s.status == AllocationStatus::STATUS_WATCHDOG)
                .cloned()
        },
    );
    assert!(wd.status_text.contains("watchdog"), "{}", wd.status_text);
    // Repeated at a low rate for late joiners.
    p.until(
        None,
        Duration::from_secs(3),
        "the zero command was not repeated while the watchdog held",
        |p| {
            (p.commands
                .since(stopped)
                .filter(|c| c.thrust.iter().all(|f| *f == 0.0))
                .count()
                >= 2)
                .then_some(())
        },
    );
    let diag = p.until(
        None,
        Duration::from_secs(4),
        "no WARN diagnostic while the watchdog held",
        |p| {
            p.diagnostics
                .since(stopped)
                .flat_map(|a| a.status.iter())
                .find(|s| s.level == DiagnosticStatus::WARN)
                .cloned()
        },
    );
    assert_eq!(diag.name, "thrust_allocator: allocation");
    assert_eq!(diag.hardware_id, "rov_thrust_allocator");
    let watchdog = diag
        .values
        .iter()
        .find(|kv| kv.key == "watchdog")
        .map(|kv| kv.value.as_str());
    assert_eq!(watchdog, Some("tripped"));

    let again = paper_wrench(3001, UKWIAL_FRAME);
    let cmd = p.command_for(&again, "allocation did not resume after the watchdog");
    assert!(close(&cmd.thrust, &PAPER_THRUST, PAPER_TOL_N));
    node.shutdown().expect("clean shutdown");
}

/// Publishes `msg` until the node reports it rejected (matched by stamp), or fails with `what`.
fn rejected_status(p: &mut Probe, msg: &WrenchStamped, what: &str) -> AllocationStatus {
    p.until(Some(msg), DISCOVERY_TIMEOUT, what, |p| {
        p.statuses
            .got
            .iter()
            .rev()
            .find(|(_, s)| {
                s.header.stamp == msg.header.stamp
                    && s.status == AllocationStatus::STATUS_REJECTED_INPUT
            })
            .map(|(_, s)| s.clone())
    })
}

#[test]
fn nan_and_wrong_frame_wrenches_are_rejected_and_the_previous_command_stands() {
    let ns = unique_ns("reject");
    let node = start(&ns, &["-p", "wrench_timeout:=30.0"]);
    let mut p = Probe::new(&ns, qos());
    let good = paper_wrench(4000, UKWIAL_FRAME);
    let cmd = p.command_for(&good, "no thrust_command for the valid wrench arrived");
    let after_good = Instant::now();

    let nan = wrench(4001, [f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0], UKWIAL_FRAME);
    let rejected = rejected_status(&mut p, &nan, "no STATUS_REJECTED_INPUT for the NaN wrench");
    assert!(
        rejected.status_text.contains("NaN"),
        "{}",
        rejected.status_text
    );
    let count_after_nan = rejected.rejected_count;
    assert!(count_after_nan >= 1);

    let odom = wrench(4002, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0], "odom");
    let rejected = rejected_status(
        &mut p,
        &odom,
        "no STATUS_REJECTED_INPUT for the odom wrench",
    );
    assert!(
        rejected.status_text.contains("'odom'"),
        "{}",
        rejected.status_text
    );
    assert!(rejected.rejected_count > count_after_nan);

    p.pump();
    for c in p.commands.since(after_good) {
        assert_ne!(
            c.header.stamp, nan.header.stamp,
            "a thrust_command was published for the NaN wrench"
        );
        assert_ne!(
            c.header.stamp, odom.header.stamp,
            "a thrust_command was published for the odom wrench"
        );
        assert!(
            close(&c.thrust, &cmd.thrust, 0.0),
            "the standing command changed to {:?}",
            c.thrust
        );
    }
    node.shutdown().expect("clean shutdown");
}

#[test]
fn parameter_sets_are_refused_with_a_reason_or_applied_live() {
    let ns = unique_ns("params");
    let node = start(&ns, &[]);
    let mut p = Probe::new(&ns, qos());

    let refused = p.set("method", ParameterValue::String("nonsense".into()));
    assert!(!refused.successful, "method=nonsense was accepted");
    assert!(
        refused.reason.contains("method") && refused.reason.contains("nonsense"),
        "{}",
        refused.reason
    );
    assert_eq!(
        p.get("method"),
        ParameterValue::String("wls".into()),
        "a refused set changed method"
    );

    let geometry = p.set(
        "thrusters.hfl.effectiveness",
        ParameterValue::DoubleArray(vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
    );
    assert!(
        !geometry.successful && geometry.reason.contains("read-only"),
        "{}",
        geometry.reason
    );

    let described: DescribeParametersResponse = p.call(
        "describe_parameters",
        "DescribeParameters",
        DescribeParametersRequest {
            names: vec![
                "thrusters.hfl.effectiveness".into(),
                "wrench_timeout".into(),
            ],
        },
    );
    assert!(described.values[0].read_only && !described.values[1].read_only);
    assert!(
        described.values[1].description.contains("[s]"),
        "{}",
        described.values[1].description
    );

    let listed: ListParametersResponse = p.call(
        "list_parameters",
        "ListParameters",
        ListParametersRequest {
            prefixes: vec![],
            depth: 0,
        },
    );
    for name in [
        "method",
        "thrusters.hrr.enabled",
        "wrench_timeout",
        "dof_priority.yaw",
        "use_sim_time",
    ] {
        assert!(
            listed.result.names.iter().any(|n| n == name),
            "{name} not listed"
        );
    }

    // `ros2 param dump` asks for every value at once.
    let all: GetParametersResponse = p.call(
        "get_parameters",
        "GetParameters",
        GetParametersRequest {
            names: listed.result.names.clone(),
        },
    );
    assert_eq!(all.values.len(), listed.result.names.len());
    assert!(all
        .values
        .iter()
        .all(|v| v.ptype != raw::ParameterType::NOT_SET));

    let accepted = p.set("method", ParameterValue::String("pseudoinverse".into()));
    assert!(
        accepted.successful,
        "method=pseudoinverse refused: {}",
        accepted.reason
    );
    let msg = paper_wrench(5000, UKWIAL_FRAME);
    let status = p.until(
        Some(&msg),
        DISCOVERY_TIMEOUT,
        "no allocation_status with method pseudoinverse",
        |p| {
            p.statuses
                .got
                .iter()
                .find(|(_, s)| s.header.stamp == msg.header.stamp && s.method == "pseudoinverse")
                .map(|(_, s)| s.clone())
        },
    );
    assert_eq!(status.method_used, "pseudoinverse");
    node.shutdown().expect("clean shutdown");
}

#[test]
fn disabling_a_thruster_at_run_time_zeroes_it_and_the_others_resolve() {
    let ns = unique_ns("disable");
    let node = start(&ns, &["-p", "wrench_timeout:=30.0"]);
    let mut p = Probe::new(&ns, qos());
    // Feasible with hfl, hfr and hrl alone (hand solution ≈ [36.5, 49.6, -28.1] N).
    let w = [100.0, -20.0, 0.0, 0.0, 0.0, 5.0];
    let before = p.command_for(
        &wrench(6000, w, UKWIAL_FRAME),
        "no thrust_command before the fault",
    );
    assert!(before.thrust[3].abs() > 1.0);

    let result = p.set("thrusters.hrr.enabled", ParameterValue::Boolean(false));
    assert!(
        result.successful,
        "thrusters.hrr.enabled=false refused: {}",
        result.reason
    );
    let msg = wrench(6001, w, UKWIAL_FRAME);
    let after = p.command_for(&msg, "no thrust_command after disabling hrr");
    assert_eq!(after.thrust[3], 0.0, "disabled hrr still commanded");
    assert!(
        !close(&after.thrust[..3], &before.thrust[..3], 1e-3),
        "the others did not re-solve"
    );
    let status = p.status_for(msg.header.stamp, "no allocation_status after disabling hrr");
    assert_eq!(status.enabled, [true, true, true, false, true]);
    assert_eq!(
        status.status,
        AllocationStatus::STATUS_OK,
        "{}",
        status.status_text
    );
    assert!(
        close(&status.achieved.to_array(), &w, 1e-6),
        "achieved {:?}",
        status.achieved
    );
    node.shutdown().expect("clean shutdown");
}

#[test]
fn spawn_reports_a_bad_params_file_instead_of_starting() {
    let err = ros::spawn(
        vec![
            "--ros-args".into(),
            "--params-file".into(),
            "/nonexistent/params.yaml".into(),
        ],
        network(),
    )
    .err()
    .expect("the node started without its params file");
    assert!(err.contains("/nonexistent/params.yaml"), "{err}");
}

// ----------------------------------------------------------------------------------------------
// The binary: signals and exit codes
// ----------------------------------------------------------------------------------------------

fn binary() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_thrust_allocator"));
    c.env("ROS_DOMAIN_ID", domain_id().to_string());
    c.env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");
    c
}

#[test]
fn sigterm_publishes_zero_thrust_and_exits_zero() {
    signal_stops_the_binary_with_zero_thrust("TERM", 7000);
}

#[test]
fn sigint_publishes_zero_thrust_and_exits_zero() {
    signal_stops_the_binary_with_zero_thrust("INT", 7100);
}

fn signal_stops_the_binary_with_zero_thrust(signal: &str, stamp_sec: i32) {
    let ns = unique_ns(&format!("sig{}", signal.to_lowercase()));
    let log_path = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("{ns}.log"));
    let log_file = std::fs::File::create(&log_path).expect("create the binary's log file");
    let mut child = binary()
        .args(node_args(
            &ns,
            &["-p", "wrench_timeout:=30.0", "--log-level", "info"],
        ))
        .stdout(Stdio::null())
        .stderr(log_file)
        .spawn()
        .expect("start the binary");
    let log = || std::fs::read_to_string(&log_path).unwrap_or_default();
    let mut p = Probe::new(&ns, qos());
    let msg = paper_wrench(stamp_sec, UKWIAL_FRAME);
    let deadline = Instant::now() + DISCOVERY_TIMEOUT;
    let cmd = loop {
        let _ = p.wrench.publish(msg.clone());
        std::thread::sleep(REPUBLISH);
        p.pump();
        if let Some((_, c)) = p
            .commands
            .got
            .iter()
            .find(|(_, c)| c.header.stamp == msg.header.stamp)
        {
            break c.clone();
        }
        if let Ok(Some(status)) = child.try_wait() {
            panic!(
                "the binary exited ({status}) before answering a wrench; its log:\n{}",
                log()
            );
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!(
                "the binary never answered a wrench within {DISCOVERY_TIMEOUT:?} ({} thrust_command received); its log:\n{}",
                p.commands.got.len(),
                log()
            );
        }
    };
    assert!(close(&cmd.thrust, &PAPER_THRUST, PAPER_TOL_N));
    let signalled = Instant::now();
    let status = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .expect("run kill");
    assert!(status.success(), "kill -{signal} failed");
    let zero = p.until(
        None,
        Duration::from_secs(5),
        &format!("no zero thrust_command after SIG{signal}"),
        |p| {
            p.commands
                .since(signalled)
                .find(|c| c.thrust.iter().all(|f| *f == 0.0))
                .cloned()
        },
    );
    assert_eq!(zero.thrust.len(), 5);
    let deadline = Instant::now() + Duration::from_secs(5);
    let exit = loop {
        if let Some(s) = child.try_wait().expect("wait for the binary") {
            break s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!(
                "the binary did not exit within 5 s of SIG{signal}; its log:\n{}",
                log()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(
        exit.code(),
        Some(0),
        "exit status after SIG{signal}: {exit}; log:\n{}",
        log()
    );
    assert!(
        log().contains("shutting down"),
        "no shutdown line in the log:\n{}",
        log()
    );
}

/// Runs the binary with `args` (and `env`), expecting exit code 2 and an `error:` line
/// that contains `needle`.
fn expect_usage_error(args: &[&str], env: &[(&str, &str)], needle: &str) {
    let mut c = binary();
    c.args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    let out = c.output().expect("run the binary");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "exit status for {args:?}: {} (stderr: {stderr})",
        out.status
    );
    assert!(
        stderr.starts_with("error: "),
        "stderr for {args:?} does not start with `error: `: {stderr}"
    );
    assert!(
        stderr.contains(needle),
        "stderr for {args:?} does not mention {needle:?}: {stderr}"
    );
}

#[test]
fn binary_rejects_an_unknown_ros_argument() {
    expect_usage_error(
        &["--ros-args", "--frobnicate"],
        &[],
        "unknown ROS argument '--frobnicate'",
    );
}

#[test]
fn binary_rejects_a_flag_without_its_value() {
    expect_usage_error(
        &["--ros-args", "--params-file"],
        &[],
        "--params-file needs a value",
    );
}

#[test]
fn binary_rejects_a_parameter_without_assignment() {
    expect_usage_error(&["--ros-args", "-p", "method=qp"], &[], "'method=qp'");
}

#[test]
fn binary_rejects_a_parameter_value_that_is_not_yaml() {
    expect_usage_error(
        &["--ros-args", "-p", "weights:=[1, true]"],
        &[],
        "-p 'weights:=[1, true]'",
    );
}

#[test]
fn binary_rejects_a_missing_params_file() {
    expect_usage_error(
        &["--ros-args", "--params-file", "/nonexistent/ukwial.yaml"],
        &[],
        "/nonexistent/ukwial.yaml",
    );
}

#[test]
fn binary_rejects_an_invalid_parameter_override() {
    let file = ukwial();
    expect_usage_error(
        &[
            "--ros-args",
            "--params-file",
            &file,
            "-p",
            "method:=nonsense",
        ],
        &[],
        "method",
    );
}

#[test]
fn binary_rejects_an_unknown_parameter() {
    let file = ukwial();
    expect_usage_error(
        &["--ros-args", "--params-file", &file, "-p", "no_such_key:=1"],
        &[],
        "no_such_key",
    );
}

#[test]
fn binary_rejects_a_start_without_thrusters() {
    expect_usage_error(&["--ros-args"], &[], "thruster_names");
}

#[test]
fn binary_rejects_an_unknown_log_level() {
    expect_usage_error(
        &["--ros-args", "--log-level", "loud"],
        &[],
        "--log-level 'loud'",
    );
}

#[test]
fn binary_rejects_an_invalid_node_name() {
    expect_usage_error(
        &["--ros-args", "-r", "__node:=9lives"],
        &[],
        "__node:=9lives",
    );
}

#[test]
fn binary_rejects_an_invalid_namespace() {
    expect_usage_error(&["--ros-args", "-r", "__ns:=/a//b"], &[], "__ns:=/a//b");
}

#[test]
fn binary_rejects_a_remap_to_an_invalid_topic_name() {
    let file = ukwial();
    expect_usage_error(
        &[
            "--ros-args",
            "--params-file",
            &file,
            "-r",
            "wrench:=bad-name",
        ],
        &[],
        "wrench:=bad-name",
    );
}

#[test]
fn binary_rejects_an_argument_outside_the_ros_scope() {
    expect_usage_error(&["--ros-args", "--", "stray"], &[], "'stray'");
}

#[test]
fn binary_rejects_a_bad_ros_domain_id() {
    expect_usage_error(
        &["--ros-args"],
        &[("ROS_DOMAIN_ID", "abc")],
        "ROS_DOMAIN_ID 'abc'",
    );
}
