//! The node's parameter services: the reply in its client's form, held until the client's
//! reader is matched, and an accepted parameter set swapped in.

use std::time::Instant;

use ros2_client::rcl_interfaces::SetParametersRequest;
use ros2_client::{Message, Node, Parameter, RmwRequestId, Server};

use super::{report, Publishers, USE_SIM_TIME};
use crate::ros::clock::RosClock;
use crate::ros::log::{LogLevel, Logger};
use crate::ros::params::{self, SetOutcome};
use crate::ros::reply_hold::{ClientReader, HeldReplies};
use crate::ros::reply_limit::{reply_topic, Replies};
use crate::ros::services::{Form, Incoming, Reply};
use crate::ros::supervisor::Supervisor;
use crate::ros::vehicle::Vehicle;

/// A parameter server: both service mappings on one reader and one writer (`super::services`).
pub(super) type ParamServer<Req, Resp> = Server<Incoming<Req>, Reply<Resp>>;

/// Sends a parameter-service reply in its client's form once the client's reply reader is
/// matched ([`super::reply_hold`]), first warning (once per process) when it is larger than
/// RustDDS sends unfragmented to the client, which then never receives it
/// ([`super::reply_limit`]).
#[allow(clippy::too_many_arguments)]
pub(super) fn respond<'a, Req: 'static, Resp: Message + 'static>(
    srv: &'a ParamServer<Req, Resp>,
    (id, form, client_id): (RmwRequestId, Form, Option<Vec<u8>>),
    reply: Resp,
    service: &'static str,
    fqn: &str,
    pending: &mut HeldReplies<'a>,
    replies: &mut Replies,
    log: &mut Logger,
) {
    let client = ClientReader::of(&id, client_id.as_deref());
    let reply = Reply::new(form, reply);
    let send = move |replies: &mut Replies, log: &mut Logger| {
        if let Some(warning) = replies.check(service, &id, &reply) {
            log.log(LogLevel::Warn, &warning);
        }
        report(srv.send_response(id, reply), service, log);
    };
    pending.offer(
        Instant::now(),
        client,
        reply_topic(fqn, service),
        send,
        replies,
        log,
    );
}

pub(super) fn requested(req: SetParametersRequest) -> Vec<(String, ros2_client::ParameterValue)> {
    req.parameter
        .into_iter()
        .map(|p| {
            let p = Parameter::from(p);
            (p.name, p.value)
        })
        .collect()
}

/// Swaps in an accepted configuration, mirrors changed values into ros2-client's store
/// (which publishes /parameter_events), logs, and converts the results for the wire.
pub(super) fn apply(
    outcome: SetOutcome<Vehicle>,
    sup: Option<&mut Supervisor>,
    node: &mut Node,
    clock: &mut RosClock,
    pubs: &Publishers,
    log: &mut Logger,
) -> Vec<ros2_client::parameters::raw::SetParametersResult> {
    let SetOutcome {
        results,
        accepted,
        changed,
    } = outcome;
    for (name, value) in &changed {
        if let Err(e) = node.set_parameter(name, params::to_ros(value)) {
            log.log(
                LogLevel::Debug,
                &format!("parameter event for {name} not published: {e}"),
            );
        }
        log.log(LogLevel::Info, &format!("parameter {name} set to {value}"));
        if let (USE_SIM_TIME, crate::params::ParamValue::Bool(on)) = (name.as_str(), value) {
            if let Err(e) = clock.set_use_sim_time(node, *on) {
                log.log(LogLevel::Error, &format!("use_sim_time {on}: {e}"));
            }
        }
    }
    for reason in results.iter().filter_map(|r| r.as_ref().err()) {
        log.log(
            LogLevel::Warn,
            &format!("parameter change refused: {reason}"),
        );
    }
    if let (Some(vehicle), Some(sup)) = (accepted, sup) {
        let out = sup.reconfigure(vehicle, Instant::now(), clock.now());
        pubs.publish(out, log);
    }
    results.into_iter().map(Into::into).collect()
}
