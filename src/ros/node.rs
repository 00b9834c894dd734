//! DDS wiring: creates the node, its topics and parameter services, and runs the loop
//! that feeds [`Supervisor`] and publishes what it decides.

use std::time::{Duration, Instant};

use futures::{pin_mut, FutureExt, StreamExt};
use ros2_client::dds::rustdds::StatusEvented;
use ros2_client::qos::{History, QosProfile};
use ros2_client::rcl_interfaces::{
    DescribeParametersRequest, DescribeParametersResponse, GetParameterTypesRequest,
    GetParameterTypesResponse, GetParametersRequest, GetParametersResponse, ListParametersRequest,
    ListParametersResponse, SetParametersAtomicallyResponse, SetParametersRequest,
    SetParametersResponse,
};
use ros2_client::{
    Context, MessageInfo, MessageTypeName, Node, NodeName, NodeOptions, Subscription,
};

use super::args::{self, RosArgs};
use super::backlog::stale_prefix;
use super::clock::RosClock;
use super::dds_threads::Watch;
use super::description::{self, StringMsg, Waiting};
pub use super::entities::QOS_DEPTH;
use super::entities::{publisher, ros_name, server, thruster_publishers};
use super::error::NodeError;
use super::late_writers::LateWriters;
use super::log::{LogLevel, Logger};
use super::msgs::{BatteryState, KeyValue, WrenchStamped, MSGS_PACKAGE};
use super::names::NodeIdentity;
use super::pacer::Pacer;
use super::params::{self, ParamStore};
use super::participant::create_context;
use super::reply_hold::{HeldReplies, HOLD_POLL};
use super::reply_limit::Replies;
use super::sched::{self, Applied};
use super::security::Decision;
use super::services::{Clients, Request};
use super::supervisor::{messages, Supervisor, LOG_THROTTLE};
use super::vehicle::{self, Vehicle};
use super::writers::{Sample, WrenchWriters};
use super::Network;
use crate::config::{Config, ConfigError, Scheduling};
use crate::params::ParamMap;
use param_calls::{apply, requested, respond, ParamServer};
use publishers::{report, Publishers};

mod param_calls;
mod publishers;

/// The parameter that switches the node's time to `/clock`.
const USE_SIM_TIME: &str = crate::config::docs::USE_SIM_TIME.name;

/// Period of the loop that runs the watchdog; bounds how late the watchdog trips.
pub const TICK_PERIOD: Duration = Duration::from_millis(20);

/// The `/diagnostics` value counting parameter-service requests that decoded in neither
/// service mapping (`super::services`).
pub const UNDECODABLE_REQUESTS_KEY: &str = "undecodable_request_count";

/// The `/diagnostics` value saying how the node's threads are scheduled (`super::sched`).
pub const SCHEDULING_KEY: &str = "scheduling";

/// Period of `/diagnostics`.
pub const DIAGNOSTICS_PERIOD: Duration = Duration::from_secs(1);

/// Time given to DDS to deliver the final zero command before the node exits.
pub const SHUTDOWN_FLUSH: Duration = Duration::from_millis(300);

/// Wrenches the reader holds: 0.1 s at 1 kHz, so a stall of the loop (a parameter set's
/// rebuild on a busy computer) loses none uncounted: the drain counts them in `skipped_count`.
pub const WRENCH_QUEUE: usize = 100;

/// How often (in wakes of the wrench branch) the wrench reader's notification socket is
/// emptied (`serve`).
const NOTIFICATIONS_DRAIN_EVERY: u32 = 64;

/// `battery_state`: sensor data (best effort, keep last 5, volatile), as rclcpp's
/// `SensorDataQoS`; a reliable publisher matches it too.
fn battery_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(ros2_client::qos::Reliability::BestEffort)
        .history(History::KeepLast { depth: 5 })
}

/// Best effort, volatile, keep last [`WRENCH_QUEUE`]: matches both reliable (`ros2 topic
/// pub`, rclcpp default) and best-effort (sensor-data) writers.
fn wrench_qos() -> QosProfile {
    QosProfile::subscription_default().history(History::KeepLast {
        depth: WRENCH_QUEUE,
    })
}

/// When this process received a taken sample, in ns since the epoch (`super::backlog`).
fn received_ns<E>(taken: &Result<(WrenchStamped, MessageInfo), E>) -> Option<i64> {
    taken
        .as_ref()
        .ok()?
        .1
        .received_timestamp()
        .map(|t| t.to_nanos())
}

/// Now, in ns since the Unix epoch: the clock of RustDDS's receive times.
fn unix_now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

/// Everything about the node that is known before DDS is touched.
pub struct Plan {
    pub args: RosArgs,
    pub id: NodeIdentity,
    /// `None` while a `use_robot_description` node waits for the description.
    pub vehicle: Option<Vehicle>,
    /// The start-up parameters (what the first description is validated with).
    pub startup: ParamMap,
    pub topics: Topics,
    /// SROS2: how the participant is secured (`Off` unless [`super::run`] reads the
    /// environment), and a permissive fall-back to warn about.
    pub security: Decision,
    /// `realtime_priority` and `cpu_affinity` (`super::sched`).
    pub scheduling: Scheduling,
}

/// Fully qualified names of the node's topics, after remapping.
pub struct Topics {
    pub wrench: String,
    pub thrust_command: String,
    pub allocation_status: String,
    pub achieved_wrench: String,
    pub diagnostics: String,
    /// `thrusters/<name>/cmd_thrust`, one per thruster, if `publish_thruster_topics`.
    pub thruster_commands: Vec<String>,
    /// `robot_description`, if `use_robot_description`.
    pub robot_description: Option<String>,
    /// `battery_state` (sensor_msgs/BatteryState): the supply voltage.
    pub battery_state: String,
}

/// `thrusters/<name>/cmd_thrust` of the vehicle's thrusters, if `publish_thruster_topics`.
fn thruster_topics(
    id: &NodeIdentity,
    args: &RosArgs,
    vehicle: &Vehicle,
) -> Result<Vec<String>, NodeError> {
    if !vehicle.settings().publish_thruster_topics {
        return Ok(Vec::new());
    }
    vehicle
        .names()
        .iter()
        .map(|n| {
            id.resolve_topic(&format!("thrusters/{n}/cmd_thrust"), &args.remaps)
                .map_err(NodeError::Name)
        })
        .collect()
}

/// Parses the command line, loads and validates the configuration (once, as a params
/// file) and resolves the topic names. Every user error surfaces here, before any DDS
/// entity exists. A `use_robot_description` node has no vehicle yet: everything else is
/// valid, the geometry is to come.
pub fn plan(argv: &[String]) -> Result<Plan, NodeError> {
    let args = args::parse(argv)?;
    let id = NodeIdentity::from_args(&args).map_err(NodeError::Name)?;
    let map = vehicle::startup_params(&args, &id)?;
    let scheduling = Scheduling::from_params(&map).map_err(|e| NodeError::config(e, &args))?;
    let vehicle = match Config::from_params(&map) {
        Err(ConfigError::NoDescription) => None,
        Err(e) => return Err(NodeError::config(e, &args)),
        Ok(config) => Some(Vehicle::new(config).map_err(NodeError::unattributed)?),
    };
    let resolve = |name: &str| {
        id.resolve_topic(name, &args.remaps)
            .map_err(NodeError::Name)
    };
    let thruster_commands = match &vehicle {
        Some(v) => thruster_topics(&id, &args, v)?,
        None => Vec::new(),
    };
    let robot_description = if description::wanted(&map) {
        Some(resolve(description::TOPIC)?)
    } else {
        None
    };
    let topics = Topics {
        wrench: resolve("wrench")?,
        thrust_command: resolve("thrust_command")?,
        allocation_status: resolve("allocation_status")?,
        achieved_wrench: resolve("achieved_wrench")?,
        diagnostics: resolve("/diagnostics")?,
        thruster_commands,
        robot_description,
        battery_state: resolve("battery_state")?,
    };
    Ok(Plan {
        args,
        id,
        vehicle,
        startup: map,
        topics,
        security: Decision::default(),
        scheduling,
    })
}

/// Everything [`run`] needs before it serves: the plan, the DDS context, its threads and the
/// node, the logger and the declared parameters.
type Started = (Plan, (Context, Watch), Node, Logger, ParamMap);

fn start(plan: Plan, network: Network) -> Result<Started, NodeError> {
    let mut log = Logger::new(
        &plan.id.logger_name(),
        &plan.args.log_levels,
        plan.args.stdout_logs,
    );
    if let Some(warning) = &plan.security.warning {
        log.log(LogLevel::Warn, warning);
    }
    let (context, threads) = create_context(network, &plan.security.security)?;
    if threads.is_empty() {
        log.log(
            LogLevel::Warn,
            "RustDDS's threads cannot be watched here (no /proc/self/task): if they end (the \
             process stopped and continued), the node will not notice",
        );
    }
    if let super::security::Security::Enclave { enclave, dir } = &plan.security.security {
        let dir = dir.display();
        log.log(
            LogLevel::Info,
            &format!("SROS2: secured with enclave {enclave} ({dir})"),
        );
    }
    let declared = plan
        .vehicle
        .as_ref()
        .map_or_else(|| plan.startup.clone(), Vehicle::params);
    let mut options = NodeOptions::new()
        .enable_rosout(plan.args.rosout_logs)
        // Our own services answer (see `params`); ros2-client's store only mirrors the
        // values so that /parameter_events are published.
        .start_parameter_services(false)
        // A new robot_description declares new thruster parameters: the mirror takes them too,
        // so that their /parameter_events are published (our store decides what is declared).
        .allow_undeclared_parameters(true);
    for (name, value) in &declared {
        options = options.declare_parameter(name, params::to_ros(value));
    }
    let node_name = NodeName::new(&plan.id.namespace, &plan.id.name).map_err(|e| {
        NodeError::Name(format!("node name {}: {e}", plan.id.fully_qualified_name()))
    })?;
    let node = context
        .new_node(node_name, options)
        .map_err(|e| NodeError::dds(format!("node {}", plan.id.fully_qualified_name()), e))?;
    if plan.args.rosout_logs {
        log.attach_rosout(node.logging_handle());
    }
    Ok((plan, (context, threads), node, log, declared))
}

/// Runs the node of `plan` until `stop` yields or closes. `ready` is called once: with
/// `Ok` when the node is up, or with the start-up error (which is also returned).
pub fn run(
    plan: Plan,
    network: Network,
    stop: smol::channel::Receiver<()>,
    ready: impl FnOnce(Result<(), NodeError>),
) -> Result<(), NodeError> {
    // Before the participant exists: its threads inherit the scheduling.
    let scheduled = sched::apply(&plan.scheduling);
    let setup = start(plan, network);
    let (plan, (context, threads), mut node, mut log, declared) = match setup {
        Ok(s) => s,
        Err(e) => {
            ready(Err(e.clone()));
            return Err(e);
        }
    };
    let mut ready = Some(ready);
    let asked = plan.scheduling != Scheduling::default();
    match &scheduled.warning {
        Some(w) => log.log(LogLevel::Warn, w),
        None if asked => log.log(
            LogLevel::Info,
            &format!("scheduling: {}", scheduled.summary),
        ),
        None => {}
    }
    let result = smol::block_on(serve(
        plan,
        (&context, &threads),
        &mut node,
        &mut log,
        &scheduled,
        ParamStore::new(declared),
        &stop,
        &mut ready,
    ));
    if let Some(ready) = ready.take() {
        ready(result.clone());
    }
    result
}

async fn serve(
    plan: Plan,
    (context, dds_threads): (&Context, &Watch),
    node: &mut Node,
    log: &mut Logger,
    scheduled: &Applied,
    mut store: ParamStore,
    stop: &smol::channel::Receiver<()>,
    ready: &mut Option<impl FnOnce(Result<(), NodeError>)>,
) -> Result<(), NodeError> {
    let Plan {
        args,
        id,
        vehicle,
        startup,
        topics,
        security,
        scheduling: _,
    } = plan;
    let fqn = id.fully_qualified_name();
    let mut replies = Replies::new(context.domain_participant(), &fqn);
    let mut writers = WrenchWriters::new(context.domain_participant());
    // Which service mapping each client speaks (`super::services`).
    let mut clients = Clients::new(context.domain_participant());
    // ros2-client's Spinner is not run: it would subscribe `/clock` as
    // `builtin_interfaces/msg/Time` (see `super::clock`); the node needs none of its
    // discovery bookkeeping, and answers its parameter services itself.
    // While waiting for a robot description there is no vehicle yet: the start-up
    // parameters say whether to follow `/clock`.
    let use_sim_time = match &vehicle {
        Some(v) => v.settings().use_sim_time,
        None => matches!(
            startup.get(USE_SIM_TIME),
            Some(crate::params::ParamValue::Bool(true))
        ),
    };
    let mut clock = RosClock::new(node, use_sim_time)?;

    let wrench_topic = node
        .create_topic(
            &ros_name(&topics.wrench)?,
            MessageTypeName::new("geometry_msgs", "WrenchStamped"),
            &wrench_qos(),
        )
        .map_err(|e| NodeError::dds(format!("topic {}", topics.wrench), e))?;
    let wrench_sub: Subscription<WrenchStamped> = node
        .create_subscription(&wrench_topic, Some(wrench_qos()))
        .map_err(|e| NodeError::dds(format!("subscription {}", topics.wrench), e))?;
    let battery_topic = node
        .create_topic(
            &ros_name(&topics.battery_state)?,
            MessageTypeName::new("sensor_msgs", "BatteryState"),
            &battery_qos(),
        )
        .map_err(|e| NodeError::dds(format!("topic {}", topics.battery_state), e))?;
    let battery_sub: Subscription<BatteryState> = node
        .create_subscription(&battery_topic, Some(battery_qos()))
        .map_err(|e| NodeError::dds(format!("subscription {}", topics.battery_state), e))?;
    let description_sub: Option<Subscription<StringMsg>> = match &topics.robot_description {
        Some(name) => Some(description::subscribe(node, name)?),
        None => None,
    };
    let mut pubs = Publishers {
        command: publisher(node, &topics.thrust_command, MSGS_PACKAGE, "ThrustCommand")?,
        status: publisher(
            node,
            &topics.allocation_status,
            MSGS_PACKAGE,
            "AllocationStatus",
        )?,
        achieved: publisher(
            node,
            &topics.achieved_wrench,
            "geometry_msgs",
            "WrenchStamped",
        )?,
        diagnostics: publisher(
            node,
            &topics.diagnostics,
            "diagnostic_msgs",
            "DiagnosticArray",
        )?,
        thrusters: thruster_publishers(node, &topics.thruster_commands)?,
    };
    let get_srv: ParamServer<GetParametersRequest, GetParametersResponse> =
        server(node, &fqn, "get_parameters", "GetParameters")?;
    let types_srv: ParamServer<GetParameterTypesRequest, GetParameterTypesResponse> =
        server(node, &fqn, "get_parameter_types", "GetParameterTypes")?;
    let set_srv: ParamServer<SetParametersRequest, SetParametersResponse> =
        server(node, &fqn, "set_parameters", "SetParameters")?;
    let atomic_srv: ParamServer<SetParametersRequest, SetParametersAtomicallyResponse> = server(
        node,
        &fqn,
        "set_parameters_atomically",
        "SetParametersAtomically",
    )?;
    let list_srv: ParamServer<ListParametersRequest, ListParametersResponse> =
        server(node, &fqn, "list_parameters", "ListParameters")?;
    let describe_srv: ParamServer<DescribeParametersRequest, DescribeParametersResponse> =
        server(node, &fqn, "describe_parameters", "DescribeParameters")?;

    let started = Instant::now();
    let mut waiting = Waiting::new(&id.name, &startup);
    let mut sup = match vehicle {
        Some(vehicle) => {
            let (sup, first) = Supervisor::new(vehicle, &id.name, started, clock.now());
            pubs.publish(first, log);
            log.log(
                LogLevel::Info,
                &format!(
                    "{fqn} up (domain {}): wrench on {}, method {}, {} thrusters; zero thrust commanded until a wrench arrives",
                    node.domain_id(),
                    topics.wrench,
                    sup.vehicle().method(),
                    sup.vehicle().names().len()
                ),
            );
            Some(sup)
        }
        None => {
            pubs.publish(waiting.on_tick(started, clock.now()), log);
            log.log(
                LogLevel::Info,
                &format!(
                    "{fqn} up (domain {}): {} on {}; zero thrust commanded until it arrives",
                    node.domain_id(),
                    messages::WAITING_FOR_DESCRIPTION,
                    topics
                        .robot_description
                        .as_deref()
                        .unwrap_or(description::TOPIC)
                ),
            );
            None
        }
    };
    if let Some(ready) = ready.take() {
        ready(Ok(()));
    }

    let wrenches = wrench_sub.async_stream();
    let batteries = battery_sub.async_stream();
    let descriptions = match &description_sub {
        Some(s) => s.async_stream().left_stream(),
        None => futures::stream::pending().right_stream(),
    };
    let ticks = StreamExt::fuse(smol::Timer::interval(TICK_PERIOD));
    let get_reqs = get_srv.receive_request_stream();
    let types_reqs = types_srv.receive_request_stream();
    let set_reqs = set_srv.receive_request_stream();
    let atomic_reqs = atomic_srv.receive_request_stream();
    let list_reqs = list_srv.receive_request_stream();
    let describe_reqs = describe_srv.receive_request_stream();
    let stop_stream = stop.clone();
    // Replies wait for the client's reply reader to be matched (`super::reply_hold`); the
    // participant's status events say when a reader is.
    let status = context.domain_participant().status_listener();
    let status_events = StreamExt::fuse(status.as_async_status_stream());
    let mut pending = HeldReplies::new(context.domain_participant());
    // A new Fast DDS writer's first sample, asked for again within milliseconds
    // (`super::late_writers`).
    let mut late = LateWriters::new(
        context.domain_participant(),
        // The wrench reader is best effort; the description's is reliable.
        description_sub.as_ref().map(|s| s.guid()),
        matches!(security.security, super::security::Security::Off),
    );
    pin_mut!(
        status_events,
        wrenches,
        batteries,
        descriptions,
        ticks,
        get_reqs,
        types_reqs,
        set_reqs,
        atomic_reqs,
        list_reqs,
        describe_reqs,
        stop_stream
    );
    let mut next_diagnostics = started + DIAGNOSTICS_PERIOD;
    let mut wrench_wakes: u32 = 0;
    let mut backlog: Vec<Sample> = Vec::with_capacity(WRENCH_QUEUE + 1);
    // The waiting wrenches' receive times (ns since the epoch), oldest first.
    let mut wrench_received: Vec<Option<i64>> = Vec::with_capacity(WRENCH_QUEUE + 1);
    // Bounds the allocation rate, and with it the memory RustDDS holds (see `super::pacer`).
    let mut pacer = Pacer::for_node(started);
    let mut held = StreamExt::fuse(smol::Timer::never());
    // Wakes the loop while replies are held (`super::reply_hold`), to send each once it may.
    let mut hold_timer = StreamExt::fuse(smol::Timer::never());
    let mut hold_armed = false;

    // The wrench branch, in a macro so that the pre-poll below and the select! share it.
    macro_rules! on_wrench {
        ($sample:expr) => {{
            let sample = $sample;
            let now = Instant::now();
            // Drain what queued behind this sample, oldest first. Each wrench is
            // allocated in order, but one received more than `wrench_max_age` ago (save
            // the newest) is skipped and counted (`super::backlog`). Either way the last
            // command is for the newest wrench.
            backlog.clear();
            wrench_received.clear();
            // Each sample is sorted by its writer's type first (`super::writers`); the
            // skipping counts wrenches only, so their receive times alone are kept: every
            // undecodable or refused sample is counted as rejected, and never hides a
            // wrench queued before it. The queue is drained from the stream:
            // `Subscription::take` would also empty RustDDS's notification socket, two
            // syscalls per wake; that is done once every NOTIFICATIONS_DRAIN_EVERY wakes
            // instead (the socket only signals, and RustDDS ignores a full one).
            wrench_wakes = wrench_wakes.wrapping_add(1);
            let mut drain_socket = wrench_wakes % NOTIFICATIONS_DRAIN_EVERY == 0;
            let mut taken = Some(sample);
            while let Some(t) = taken.take().or_else(|| {
                if std::mem::take(&mut drain_socket) {
                    match wrench_sub.take() {
                        Ok(Some(t)) => Some(Ok(t)),
                        Ok(None) => None,
                        Err(e) => Some(Err(e)),
                    }
                } else {
                    wrenches.next().now_or_never().flatten()
                }
            }) {
                let at = received_ns(&t);
                let sorted = writers.sort(t);
                if matches!(sorted, Sample::Wrench(_)) {
                    wrench_received.push(at);
                }
                backlog.push(sorted);
            }
            let Some(sup) = sup.as_mut() else {
                log.throttled(
                    "waiting",
                    LOG_THROTTLE,
                    LogLevel::Warn,
                    messages::WRENCH_IGNORED_WAITING,
                );
                continue;
            };
            let skip = stale_prefix(
                &wrench_received,
                unix_now_ns(),
                sup.vehicle().wrench_max_age(),
            );
            let mut nth = 0;
            for sample in backlog.drain(..) {
                let superseded = match sample {
                    Sample::Wrench(_) => {
                        nth += 1;
                        if nth <= skip {
                            continue;
                        }
                        if nth == skip + 1 {
                            skip as u64
                        } else {
                            0
                        }
                    }
                    Sample::Undecodable(_) | Sample::Refused(_) => 0,
                };
                if let Some((sample, superseded)) = pacer.offer(now, sample, superseded) {
                    pubs.publish(sup.on_sample(sample, superseded, now, || clock.now()), log);
                }
            }
            if let Some(at) = pacer.due(now) {
                held.get_mut().set_at(at);
            }
        }};
    }
    // Whether the last wake was served by the pre-poll.
    let mut prepolled = false;
    // Why the loop ended, when it was not asked to stop.
    let mut failure: Option<NodeError> = None;

    loop {
        // A waiting wrench is served before the other branches are polled (each poll of a
        // RustDDS stream takes its locks), but never twice in a row this way: the select!
        // after it picks among the ready branches at random, so a flood of wrenches cannot
        // starve the others. The task only sleeps in that select!, after it has polled every
        // branch, so the no-op waker `now_or_never` leaves on the stream never stands alone.
        if !prepolled {
            if let Some(sample) = wrenches.next().now_or_never().flatten() {
                prepolled = true;
                on_wrench!(sample);
                continue;
            }
        }
        prepolled = false;
        futures::select! {
            _ = stop_stream.next() => break,
            sample = wrenches.select_next_some() => on_wrench!(sample),
            sample = batteries.select_next_some() => {
                let Some(sup) = sup.as_mut() else { continue };
                match sample {
                    Ok((msg, _)) => {
                        if let Err(why) = sup.on_battery(f64::from(msg.voltage), Instant::now()) {
                            log.throttled("battery_refused", LOG_THROTTLE, LogLevel::Warn, &format!(
                                "battery_state voltage {} V refused: it {why}; the voltage stays {:.3} V",
                                msg.voltage, sup.vehicle().voltage()
                            ));
                        }
                    }
                    Err(e) => log.throttled("battery_undecodable", LOG_THROTTLE, LogLevel::Warn, &format!(
                        "battery_state sample not decodable: {e}"
                    )),
                }
            }
            _ = held.select_next_some() => {
                let now = Instant::now();
                if let (Some((sample, superseded)), Some(sup)) = (pacer.release(now), sup.as_mut()) {
                    pubs.publish(sup.on_sample(sample, superseded, now, || clock.now()), log);
                }
                if let Some(at) = pacer.due(now) {
                    held.get_mut().set_at(at);
                }
            }
            sample = descriptions.select_next_some() => {
                let text = match sample {
                    Ok((msg, _)) => msg.data,
                    Err(e) => {
                        log.log(LogLevel::Warn, &format!("robot_description not decodable: {e}"));
                        continue;
                    }
                };
                match description::validate(&text, sup.as_ref(), store.values()) {
                    Ok(vehicle) => {
                        if sup.as_ref().is_none_or(|s| s.vehicle().names() != vehicle.names()) {
                            // Never leave the loop here: that would skip the zero command of
                            // the shutdown. A description whose topics cannot be made is refused.
                            match thruster_topics(&id, &args, &vehicle)
                                .and_then(|topics| thruster_publishers(node, &topics))
                            {
                                Ok(publishers) => pubs.thrusters = publishers,
                                Err(e) => {
                                    log.log(LogLevel::Error, &format!("robot_description refused, the geometry stays: its thruster topics cannot be made: {e}"));
                                    continue;
                                }
                            }
                        }
                        store = ParamStore::new(vehicle.params());
                        let out = waiting.accept(vehicle, &mut sup, Instant::now(), clock.now());
                        pubs.publish(out, log);
                    }
                    Err(reason) => pubs.publish(waiting.refuse(&reason), log),
                }
            }
            event = status_events.select_next_some() => {
                late.on_event(&event, Instant::now());
                pending.on_event(&event, Instant::now(), &mut replies, log);
            }
            _ = ticks.select_next_some() => {
                let now = Instant::now();
                pending.flush(now, &mut replies, log);
                let out = waiting.on_tick_of(sup.as_mut(), now, clock.now());
                pubs.publish(out, log);
                if now >= next_diagnostics {
                    next_diagnostics = now + DIAGNOSTICS_PERIOD;
                    if let Some(ended) = dds_threads.ended() {
                        failure = Some(NodeError::DdsStopped(ended));
                        break;
                    }
                    if let Some(s) = sup.as_mut() {
                        s.set_publishers(node.publisher_count(&topics.wrench));
                    }
                    let mut diag = waiting.diagnostics_of(sup.as_mut(), now, clock.now());
                    if let Some(s) = diag.status.first_mut() {
                        s.values.push(KeyValue {
                            key: UNDECODABLE_REQUESTS_KEY.into(),
                            value: clients.undecodable().to_string(),
                        });
                        s.values.push(KeyValue {
                            key: SCHEDULING_KEY.into(),
                            value: scheduled.summary.clone(),
                        });
                    }
                    report(pubs.diagnostics.publish(diag), "/diagnostics", log);
                }
            }
            req = get_reqs.select_next_some() => if let Some(Request { id, form, client_id, body: req }) = clients.accept("get_parameters", req, log) {
                let values = store.get(&req.names);
                respond(&get_srv, (id, form, client_id), GetParametersResponse { values }, "get_parameters", &fqn, &mut pending, &mut replies, log);
            },
            req = types_reqs.select_next_some() => if let Some(Request { id, form, client_id, body: req }) = clients.accept("get_parameter_types", req, log) {
                let values = store.types(&req.names);
                respond(&types_srv, (id, form, client_id), GetParameterTypesResponse { values }, "get_parameter_types", &fqn, &mut pending, &mut replies, log);
            },
            req = list_reqs.select_next_some() => if let Some(Request { id, form, client_id, body: req }) = clients.accept("list_parameters", req, log) {
                let result = store.list(&req.prefixes, req.depth);
                respond(&list_srv, (id, form, client_id), ListParametersResponse { result }, "list_parameters", &fqn, &mut pending, &mut replies, log);
            },
            req = describe_reqs.select_next_some() => if let Some(Request { id, form, client_id, body: req }) = clients.accept("describe_parameters", req, log) {
                let values = store.describe(&req.names);
                respond(&describe_srv, (id, form, client_id), DescribeParametersResponse { values }, "describe_parameters", &fqn, &mut pending, &mut replies, log);
            },
            req = set_reqs.select_next_some() => if let Some(Request { id, form, client_id, body: req }) = clients.accept("set_parameters", req, log) {
                let outcome = store.set_each(requested(req), |m| description::rebuild(m, sup.as_ref()));
                let results = apply(outcome, sup.as_mut(), node, &mut clock, &pubs, log);
                respond(&set_srv, (id, form, client_id), SetParametersResponse { results }, "set_parameters", &fqn, &mut pending, &mut replies, log);
            },
            req = atomic_reqs.select_next_some() => if let Some(Request { id, form, client_id, body: req }) = clients.accept("set_parameters_atomically", req, log) {
                let outcome = store.set_atomically(requested(req), |m| description::rebuild(m, sup.as_ref()));
                let mut results = apply(outcome, sup.as_mut(), node, &mut clock, &pubs, log);
                let result = results.pop().unwrap_or(ros2_client::parameters::raw::SetParametersResult {
                    successful: false,
                    reason: "empty request".into(),
                });
                respond(&atomic_srv, (id, form, client_id), SetParametersAtomicallyResponse { result }, "set_parameters_atomically", &fqn, &mut pending, &mut replies, log);
            },
            _ = hold_timer.select_next_some() => {
                hold_armed = false;
                pending.flush(Instant::now(), &mut replies, log);
                late.flush(Instant::now(), log);
            },
        }
        if (!pending.is_empty() || !late.is_empty()) && !hold_armed {
            hold_timer.get_mut().set_after(HOLD_POLL);
            hold_armed = true;
        }
    }

    if let Some(sup) = sup.as_mut() {
        let out = sup.shutdown(Instant::now(), clock.now());
        pubs.publish(out, log);
    }
    // After a failure the caller prints the error (`main`: `error: ...`, exit status 2).
    if failure.is_none() {
        log.log(LogLevel::Info, "shutting down: zero thrust commanded");
    }
    // Also after a failure: the zero thrust may still go out if RustDDS's sending thread is
    // still there.
    smol::Timer::after(SHUTDOWN_FLUSH).await;
    failure.map_or(Ok(()), Err)
}
