//! `use_robot_description`: the geometry from the `robot_description` topic.
//!
//! Until a description arrives the node has no thrusters: it commands zero thrust (an empty
//! command), status IDLE, "waiting for robot_description". A description is validated like a
//! parameter change; accepted, it (re)configures the allocator; refused, the previous geometry
//! (or the waiting state) stays and the reason is logged and shown in diagnostics.

use std::fmt::Write as _;
use std::sync::Arc;
use std::time::{Duration, Instant};

use ros2_client::qos::{Durability, History, QosProfile};
use ros2_client::{MessageTypeName, Name, Node, Subscription};
use serde::{Deserialize, Serialize};

use super::error::NodeError;
use super::log::LogLevel;
use super::msgs::{
    AllocationStatus, DiagnosticArray, DiagnosticStatus, Header, KeyValue, ThrustCommand, Time,
};
use super::supervisor::messages::Text;
use super::supervisor::{LogEvent, LogText, Outputs, Supervisor, HARDWARE_ID};
use super::vehicle::Vehicle;
use crate::config::{describe, docs, ConfigError};
use crate::params::{ParamMap, ParamValue};

/// The relative topic robot_state_publisher publishes the description on.
pub const TOPIC: &str = "robot_description";

/// How often the waiting zero command is repeated, for late subscribers.
pub const REPEAT: Duration = Duration::from_millis(500);

/// `std_msgs/msg/String`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StringMsg {
    pub data: String,
}

impl ros2_client::Message for StringMsg {}

/// Reliable, transient_local, keep last 1: robot_state_publisher's QoS, so a late-joining
/// node still gets the latched description.
pub fn qos() -> QosProfile {
    QosProfile::publisher_default()
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// Whether the start-up parameters ask for the description from the topic.
pub fn wanted(startup: &ParamMap) -> bool {
    startup.get("use_robot_description") == Some(&ParamValue::Bool(true))
}

/// The subscription to `full_name` (the resolved `robot_description`).
pub fn subscribe(node: &mut Node, full_name: &str) -> Result<Subscription<StringMsg>, NodeError> {
    let name = Name::parse(full_name)
        .map_err(|e| NodeError::Name(format!("topic name '{full_name}': {e}")))?;
    let topic = node
        .create_topic(&name, MessageTypeName::new("std_msgs", "String"), &qos())
        .map_err(|e| NodeError::dds(format!("topic {full_name}"), e))?;
    node.create_subscription(&topic, Some(qos()))
        .map_err(|e| NodeError::dds(format!("subscription {full_name}"), e))
}

/// The parameters a new description is validated with: the node's, less the per-thruster
/// keys that only restate their documented default (the declared parameters carry one for
/// every thruster; they must not pin the thruster set of the old description).
pub fn params_for_new_description(values: &ParamMap) -> ParamMap {
    values
        .iter()
        .filter(|(k, v)| {
            !(k.starts_with("thrusters.")
                && describe(k).and_then(|d| d.default.value()).as_ref() == Some(*v))
        })
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect()
}

/// Validates a received description: the first one with the node's parameters as a params
/// file is validated, a later one like a parameter change ([`params_for_new_description`]).
pub fn validate(
    text: &str,
    sup: Option<&Supervisor>,
    values: &ParamMap,
) -> Result<Vehicle, ConfigError> {
    match sup {
        None => Vehicle::build_with(values, Some(text)),
        Some(_) => Vehicle::rebuild_with(&params_for_new_description(values), Some(text)),
    }
}

/// Validates a parameter change with the description the running geometry came from (so
/// `urdf_file` is read once); refused while no description has been accepted.
pub fn rebuild(map: &ParamMap, sup: Option<&Supervisor>) -> Result<Vehicle, ConfigError> {
    match sup {
        Some(s) => Vehicle::rebuild_with(map, s.vehicle().description()),
        None => Err(ConfigError::NoDescription),
    }
}

/// The robot description's side of the node: the state before a description is accepted
/// (zero thrust, no thrusters, IDLE) and the last refusal, which shows in the diagnostics
/// until a description is accepted.
pub struct Waiting {
    node_name: String,
    /// The waiting zero command and status, reused (only the stamp and text change).
    command: Arc<ThrustCommand>,
    status: Arc<AllocationStatus>,
    sent_at: Option<Instant>,
    /// Why the last description was refused.
    refused: Option<String>,
}

impl Waiting {
    /// `body_frame` of the start-up parameters is the messages' frame; without it, as the
    /// configuration will have it: `urdf.control_frame` when the geometry comes from a URDF,
    /// else the default.
    pub fn new(node_name: &str, startup: &ParamMap) -> Waiting {
        let string = |key: &str| match startup.get(key) {
            Some(ParamValue::String(f)) => Some(f.clone()),
            _ => None,
        };
        let from_urdf = matches!(
            startup.get("use_robot_description"),
            Some(ParamValue::Bool(true))
        ) || startup.contains_key("urdf_file");
        let frame_id = string("body_frame")
            .or_else(|| from_urdf.then(|| string("urdf.control_frame")).flatten())
            .unwrap_or_else(|| {
                if from_urdf {
                    docs::URDF_CONTROL_FRAME.default.to_string()
                } else {
                    docs::BODY_FRAME.default.to_string()
                }
            });
        let header = Header {
            stamp: Time::default(),
            frame_id,
        };
        Waiting {
            node_name: node_name.to_string(),
            command: Arc::new(ThrustCommand {
                header: header.clone(),
                ..ThrustCommand::default()
            }),
            status: Arc::new(AllocationStatus {
                header,
                status: AllocationStatus::STATUS_IDLE,
                ..AllocationStatus::default()
            }),
            sent_at: None,
            refused: None,
        }
    }

    pub fn refused(&self) -> Option<&str> {
        self.refused.as_deref()
    }

    /// The zero command (no thrusters yet) and the IDLE status, every [`REPEAT`].
    pub fn on_tick(&mut self, now: Instant, stamp: Time) -> Outputs {
        if self
            .sent_at
            .is_some_and(|t| now.saturating_duration_since(t) < REPEAT)
        {
            return Outputs::default();
        }
        self.sent_at = Some(now);
        Arc::make_mut(&mut self.command).header.stamp = stamp;
        let status = Arc::make_mut(&mut self.status);
        status.header.stamp = stamp;
        status.status_text.clear();
        let _ = write!(
            status.status_text,
            "{}",
            Text::Waiting {
                refused: self.refused.as_deref()
            }
        );
        Outputs {
            command: Some(Arc::clone(&self.command)),
            status: Some(Arc::clone(&self.status)),
            ..Outputs::default()
        }
    }

    /// A refused description: logged, and shown in the diagnostics (and, while waiting, in
    /// the status, from the next repetition on, which is due at once).
    pub fn refuse(&mut self, reason: &ConfigError) -> Outputs {
        let reason = reason.to_string();
        let mut out = Outputs::default();
        out.logs.push(LogEvent {
            level: LogLevel::Error,
            key: "robot_description",
            throttle: None,
            message: LogText::Owned(Text::DescriptionRefused(&reason).to_string()),
        });
        self.refused = Some(reason);
        self.sent_at = None;
        out
    }

    /// An accepted description: swaps its vehicle in (or starts the supervisor with it) and
    /// forgets the last refusal.
    pub fn accept(
        &mut self,
        vehicle: Vehicle,
        sup: &mut Option<Supervisor>,
        now: Instant,
        stamp: Time,
    ) -> Outputs {
        self.refused = None;
        let message = format!(
            "robot_description accepted: {} thrusters ({})",
            vehicle.names().len(),
            vehicle.names().join(", ")
        );
        let mut out = match sup {
            Some(s) => s.reconfigure(vehicle, now, stamp),
            None => {
                let (s, first) = Supervisor::new(vehicle, &self.node_name, now, stamp);
                *sup = Some(s);
                first
            }
        };
        out.logs.push(LogEvent {
            level: LogLevel::Info,
            key: "robot_description",
            throttle: None,
            message: LogText::Owned(message),
        });
        out
    }

    /// The periodic tick: the supervisor's, or the waiting zero command.
    pub fn on_tick_of(
        &mut self,
        sup: Option<&mut Supervisor>,
        now: Instant,
        stamp: Time,
    ) -> Outputs {
        match sup {
            Some(s) => s.on_tick(now, stamp),
            None => self.on_tick(now, stamp),
        }
    }

    /// The 1 Hz diagnostic: the supervisor's, or the waiting state's; the last refusal is
    /// added either way.
    pub fn diagnostics_of(
        &self,
        sup: Option<&mut Supervisor>,
        now: Instant,
        stamp: Time,
    ) -> DiagnosticArray {
        let mut d = match sup {
            Some(s) => s.diagnostics(now, stamp),
            None => self.diagnostics(stamp),
        };
        add_refusal(&mut d, self.refused.as_deref());
        d
    }

    fn diagnostics(&self, stamp: Time) -> DiagnosticArray {
        let level = if self.refused.is_some() {
            DiagnosticStatus::ERROR
        } else {
            DiagnosticStatus::WARN
        };
        let summary = Text::WaitingSummary {
            refused: self.refused.as_deref(),
        };
        DiagnosticArray {
            header: Header {
                stamp,
                frame_id: String::new(),
            },
            status: vec![DiagnosticStatus {
                level,
                name: format!("{}: allocation", self.node_name),
                message: summary.to_string(),
                hardware_id: HARDWARE_ID.to_string(),
                values: vec![KeyValue {
                    key: "watchdog".into(),
                    value: "idle".into(),
                }],
            }],
        }
    }
}

/// Adds the last refusal, if any, to a diagnostic (`robot_description` key; at least WARN).
fn add_refusal(d: &mut DiagnosticArray, refused: Option<&str>) {
    let Some(reason) = refused else { return };
    if let Some(s) = d.status.first_mut() {
        s.level = s.level.max(DiagnosticStatus::WARN);
        let _ = write!(s.message, "; {}", Text::DescriptionRefusedSummary(reason));
        s.values.push(KeyValue {
            key: "robot_description".into(),
            value: format!("refused: {reason}"),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::supervisor::messages::WAITING_FOR_DESCRIPTION;

    #[test]
    fn waiting_commands_zero_with_status_idle_and_repeats() {
        let mut startup = ParamMap::new();
        startup.insert("body_frame".into(), ParamValue::String("hull".into()));
        let mut w = Waiting::new("ta", &startup);
        let t0 = Instant::now();
        let out = w.on_tick(t0, Time::default());
        let status = out.status.unwrap();
        assert_eq!(status.status, AllocationStatus::STATUS_IDLE);
        assert_eq!(status.status_text, WAITING_FOR_DESCRIPTION);
        assert_eq!(status.header.frame_id, "hull");
        assert!(out.command.unwrap().thrust.is_empty());
        assert_eq!(
            w.on_tick(t0 + REPEAT / 2, Time::default()),
            Outputs::default()
        );
        assert!(w.on_tick(t0 + REPEAT, Time::default()).command.is_some());
        let out = w.refuse(&ConfigError::NoDescription);
        assert_eq!(out.logs.iter().count(), 1);
        let text = w.on_tick(t0 + REPEAT, Time::default()).status.unwrap();
        assert_eq!(
            text.status_text,
            format!(
                "{WAITING_FOR_DESCRIPTION}; the last one was refused: {WAITING_FOR_DESCRIPTION}"
            )
        );
        let d = w.diagnostics_of(None, t0, Time::default());
        assert_eq!(d.status[0].level, DiagnosticStatus::ERROR);
        assert!(d.status[0].message.contains("robot_description refused"));
        assert!(d.status[0]
            .values
            .iter()
            .any(|kv| kv.key == "robot_description"));
    }

    #[test]
    fn waiting_messages_carry_the_frame_the_configuration_will_have() {
        let frame = |pairs: &[(&str, ParamValue)]| {
            let startup: ParamMap = pairs
                .iter()
                .map(|(k, v)| (k.to_string(), v.clone()))
                .collect();
            let mut w = Waiting::new("ta", &startup);
            let out = w.on_tick(Instant::now(), Time::default());
            out.status.unwrap().header.frame_id.clone()
        };
        let s = |x: &str| ParamValue::String(x.into());
        // A URDF and only urdf.control_frame: body_frame will default to it.
        assert_eq!(
            frame(&[
                ("use_robot_description", ParamValue::Bool(true)),
                ("urdf.control_frame", s("rexrov/base_link")),
            ]),
            "rexrov/base_link"
        );
        // body_frame given wins; without a URDF the default is base_link.
        assert_eq!(
            frame(&[
                ("urdf_file", s("v.urdf")),
                ("urdf.control_frame", s("hull")),
                ("body_frame", s("hull")),
            ]),
            "hull"
        );
        assert_eq!(frame(&[("urdf.control_frame", s("hull"))]), "base_link");
    }

    #[test]
    fn restated_defaults_do_not_pin_the_thrusters() {
        let mut m = ParamMap::new();
        m.insert("thrusters.a.weight".into(), ParamValue::Double(1.0));
        m.insert("thrusters.a.max_thrust".into(), ParamValue::Double(5.0));
        m.insert("thrusters.a.enabled".into(), ParamValue::Bool(true));
        m.insert("method".into(), ParamValue::String("wls".into()));
        let kept: Vec<String> = params_for_new_description(&m).into_keys().collect();
        assert_eq!(kept, ["method", "thrusters.a.max_thrust"]);
    }

    #[test]
    fn a_parameter_change_is_refused_while_waiting() {
        assert_eq!(
            rebuild(&ParamMap::new(), None).err(),
            Some(ConfigError::NoDescription)
        );
    }
}
