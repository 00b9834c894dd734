//! The monitor's side of DDS: a ros2-client node of its own that subscribes to the node's
//! outputs with the QoS the node publishes them with, and calls the node's parameter
//! services (`get_parameters`, `set_parameters`, as `ros2 param` does). Everything is
//! polled, never awaited, so the screen keeps refreshing while a call is under way.

use std::time::{Duration, Instant};

use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces::{
    GetParametersRequest, GetParametersResponse, SetParametersRequest, SetParametersResponse,
};
use ros2_client::{
    Client, Context, Message, MessageTypeName, Name, Node, NodeName, NodeOptions, Parameter,
    ParameterValue, RmwRequestId, ServiceMapping, ServiceTypeName, Subscription,
};
use serde::de::DeserializeOwned;

use super::model::{Model, Notice};
use super::target::Target;
use crate::ros::entities::reliable_qos;
use crate::ros::msgs::{AllocationStatus, DiagnosticArray, ThrustCommand, MSGS_PACKAGE};
use crate::ros::participant::create_context;
use crate::ros::security::{self, SecurityEnv};
use crate::ros::{Network, NodeError};

/// A request unanswered for this long is sent again: a request sent before the node's
/// service has matched the monitor's client is lost (the services are volatile). Every
/// request the monitor sends is idempotent (a set names the value, it does not toggle).
pub const SERVICE_RETRY: Duration = Duration::from_millis(500);

/// A request unanswered for this long is given up, and the screen says so.
pub const SERVICE_TIMEOUT: Duration = Duration::from_secs(10);

/// What the link heard.
#[derive(Debug)]
pub enum Event {
    /// Boxed: much larger than the other variants.
    Status(Box<AllocationStatus>),
    Command(ThrustCommand),
    Diagnostics(DiagnosticArray),
    /// `get_parameters` answered: the names asked for and their values (NOT_SET where the
    /// node has no such parameter).
    Params(Vec<String>, Vec<ParameterValue>),
    /// `set_parameters` answered for `name = value`: `Err` holds the node's reason.
    SetResult {
        name: String,
        value: String,
        result: Result<(), String>,
    },
    /// No answer within [`SERVICE_TIMEOUT`].
    NoAnswer {
        service: &'static str,
        what: String,
    },
}

/// A request under way: every id it was sent with, when it was first and last sent.
struct Pending<Req> {
    req: Req,
    ids: Vec<RmwRequestId>,
    first: Instant,
    last: Instant,
}

struct Calls<Req: Message + Clone + 'static, Resp: Message + 'static> {
    service: &'static str,
    client: Client<Req, Resp>,
    pending: Vec<Pending<Req>>,
}

impl<Req: Message + Clone + 'static, Resp: Message + 'static> Calls<Req, Resp> {
    fn new(
        node: &mut Node,
        target: &Target,
        service: &'static str,
        type_name: &str,
    ) -> Result<Self, NodeError> {
        let name = Name::new(&target.fqn, service)
            .map_err(|e| NodeError::Name(format!("service {}/{service}: {e}", target.fqn)))?;
        let client = node
            .create_client(
                ServiceMapping::Enhanced,
                &name,
                &ServiceTypeName::new("rcl_interfaces", type_name),
                reliable_qos(),
                reliable_qos(),
            )
            .map_err(|e| NodeError::dds(format!("client of {}/{service}", target.fqn), e))?;
        Ok(Calls {
            service,
            client,
            pending: Vec::new(),
        })
    }

    fn send(&mut self, req: Req, now: Instant) {
        let mut p = Pending {
            req,
            ids: Vec::new(),
            first: now,
            last: now,
        };
        // A write that fails now is retried like an unanswered one.
        if let Ok(id) = self.client.send_request(p.req.clone()) {
            p.ids.push(id);
        }
        self.pending.push(p);
    }

    /// Answers that arrived (with their requests), and the requests given up on; resends
    /// what is due.
    fn poll(&mut self, now: Instant) -> (Vec<(Req, Resp)>, Vec<Req>) {
        let mut answered = Vec::new();
        while let Ok(Some((id, resp))) = self.client.receive_response() {
            // A late answer to a request already answered (it was sent twice) is dropped.
            if let Some(i) = self.pending.iter().position(|p| p.ids.contains(&id)) {
                answered.push((self.pending.remove(i).req, resp));
            }
        }
        let mut expired = Vec::new();
        let mut i = 0;
        while i < self.pending.len() {
            let p = &mut self.pending[i];
            if now.saturating_duration_since(p.first) >= SERVICE_TIMEOUT {
                expired.push(self.pending.remove(i).req);
                continue;
            }
            if now.saturating_duration_since(p.last) >= SERVICE_RETRY {
                p.last = now;
                if let Ok(id) = self.client.send_request(p.req.clone()) {
                    p.ids.push(id);
                }
            }
            i += 1;
        }
        (answered, expired)
    }
}

/// The monitor's DDS node.
pub struct Link {
    // Dropped last: the node and its entities belong to it.
    _context: Context,
    _node: Node,
    status: Subscription<AllocationStatus>,
    command: Subscription<ThrustCommand>,
    diagnostics: Subscription<DiagnosticArray>,
    get: Calls<GetParametersRequest, GetParametersResponse>,
    set: Calls<SetParametersRequest, SetParametersResponse>,
}

fn subscription<M: DeserializeOwned + 'static>(
    node: &mut Node,
    topic: &str,
    package: &str,
    type_name: &str,
) -> Result<Subscription<M>, NodeError> {
    let name =
        Name::parse(topic).map_err(|e| NodeError::Name(format!("topic name '{topic}': {e}")))?;
    let t = node
        .create_topic(
            &name,
            MessageTypeName::new(package, type_name),
            &reliable_qos(),
        )
        .map_err(|e| NodeError::dds(format!("topic {topic}"), e))?;
    node.create_subscription(&t, Some(reliable_qos()))
        .map_err(|e| NodeError::dds(format!("subscription {topic}"), e))
}

impl Link {
    /// A node `<name>_monitor_<pid>` in the target's namespace, on `network`, secured as
    /// `ROS_SECURITY_*` ask (with SROS2, `ROS_SECURITY_ENCLAVE_OVERRIDE` names its enclave).
    pub fn open(target: &Target, network: Network) -> Result<Link, NodeError> {
        let decision = security::resolve(&SecurityEnv::from_env(), None)?;
        // RustDDS's threads are kept from signals (its own SIGINT/SIGTERM/SIGHUP); the monitor
        // does not watch them.
        let (context, _threads) = create_context(network, &decision.security)?;
        let own = format!("{}_monitor_{}", target.name, std::process::id());
        let node_name = NodeName::new(&target.namespace, &own)
            .map_err(|e| NodeError::Name(format!("node name {}/{own}: {e}", target.namespace)))?;
        let mut node = context
            .new_node(
                node_name,
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .map_err(|e| NodeError::dds(format!("node {own}"), e))?;
        let status = subscription(
            &mut node,
            &target.allocation_status,
            MSGS_PACKAGE,
            "AllocationStatus",
        )?;
        let command = subscription(
            &mut node,
            &target.thrust_command,
            MSGS_PACKAGE,
            "ThrustCommand",
        )?;
        let diagnostics = subscription(
            &mut node,
            &target.diagnostics,
            "diagnostic_msgs",
            "DiagnosticArray",
        )?;
        let get = Calls::new(&mut node, target, "get_parameters", "GetParameters")?;
        let set = Calls::new(&mut node, target, "set_parameters", "SetParameters")?;
        Ok(Link {
            _context: context,
            _node: node,
            status,
            command,
            diagnostics,
            get,
            set,
        })
    }

    /// Asks for these parameters' values (answered by an [`Event::Params`]).
    pub fn get(&mut self, names: Vec<String>, now: Instant) {
        self.get.send(GetParametersRequest { names }, now);
    }

    /// Asks the node to set one parameter (answered by an [`Event::SetResult`]).
    pub fn set(&mut self, name: &str, value: ParameterValue, now: Instant) {
        let req = SetParametersRequest {
            parameter: vec![raw::Parameter::from(Parameter {
                name: name.to_string(),
                value,
            })],
        };
        self.set.send(req, now);
    }

    /// Feeds what arrived into the model, and asks for the parameters that are due.
    pub fn feed(&mut self, model: &mut Model, now: Instant) {
        for event in self.poll(now) {
            match event {
                Event::Status(m) => model.on_status(*m, now),
                Event::Command(m) => model.on_command(m, now),
                Event::Diagnostics(m) => model.on_diagnostics(m, now),
                Event::Params(names, values) => model.on_params(names, values),
                Event::SetResult {
                    name,
                    value,
                    result,
                } => {
                    model.notice = Some(match result {
                        Ok(()) => Notice {
                            text: format!("{name} = {value}: accepted by the node"),
                            refused: false,
                        },
                        Err(reason) => Notice {
                            text: format!("! {name} = {value} refused by the node: {reason}"),
                            refused: true,
                        },
                    })
                }
                // A read is asked again at the next refresh; a change the user asked for says so.
                Event::NoAnswer { service, what } => {
                    if service == "set_parameters" {
                        model.notice = Some(Notice {
                            text: format!(
                                "! {what}: no answer from {} set_parameters within {} s",
                                model.node,
                                SERVICE_TIMEOUT.as_secs()
                            ),
                            refused: true,
                        });
                    }
                }
            }
        }
        for names in model.params_due(now) {
            self.get(names, now);
        }
    }
}

impl Link {
    /// Everything that arrived since the last poll, in topic order.
    pub fn poll(&mut self, now: Instant) -> Vec<Event> {
        let mut out = Vec::new();
        while let Ok(Some((m, _))) = self.status.take() {
            out.push(Event::Status(Box::new(m)));
        }
        while let Ok(Some((m, _))) = self.command.take() {
            out.push(Event::Command(m));
        }
        while let Ok(Some((m, _))) = self.diagnostics.take() {
            out.push(Event::Diagnostics(m));
        }
        let (answered, expired) = self.get.poll(now);
        for (req, resp) in answered {
            let values = resp.values.into_iter().map(ParameterValue::from).collect();
            out.push(Event::Params(req.names, values));
        }
        for req in expired {
            out.push(Event::NoAnswer {
                service: self.get.service,
                what: req.names.join(", "),
            });
        }
        let (answered, expired) = self.set.poll(now);
        for (req, resp) in answered {
            let (name, value) = describe(&req);
            let result = match resp.results.first() {
                Some(r) if r.successful => Ok(()),
                Some(r) => Err(r.reason.clone()),
                None => Err("the node answered with no result".into()),
            };
            out.push(Event::SetResult {
                name,
                value,
                result,
            });
        }
        for req in expired {
            let (name, value) = describe(&req);
            out.push(Event::NoAnswer {
                service: self.set.service,
                what: format!("{name} = {value}"),
            });
        }
        out
    }
}

/// The one parameter of a set request, as `name` and its value in words.
fn describe(req: &SetParametersRequest) -> (String, String) {
    match req.parameter.first() {
        Some(p) => {
            let p = Parameter::from(p.clone());
            let value = match p.value {
                ParameterValue::Boolean(b) => b.to_string(),
                ParameterValue::String(s) => s,
                ParameterValue::Double(d) => d.to_string(),
                ParameterValue::Integer(i) => i.to_string(),
                _ => "(value)".to_string(),
            };
            (p.name, value)
        }
        None => (String::new(), String::new()),
    }
}
