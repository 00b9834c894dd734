//! `use_robot_description`: the geometry from the `robot_description` topic.
//!
//! Until a description arrives the node has no thrusters: it commands zero thrust (an empty
//! command), status IDLE, "waiting for robot_description". A description is validated like a
//! parameter change; accepted, it (re)configures the allocator; refused, the previous geometry
//! (or the waiting state) stays and the reason is logged and shown in diagnostics.

use std::time::{Duration, Instant};

use ros2_client::qos::{Durability, History, QosProfile};
use serde::{Deserialize, Serialize};

use super::log::LogLevel;
use super::msgs::{
    AllocationStatus, DiagnosticArray, DiagnosticStatus, Header, KeyValue, ThrustCommand, Time,
    Wrench,
};
use super::supervisor::{LogEvent, Outputs, HARDWARE_ID};
use crate::config::describe;
use crate::params::ParamMap;

/// The relative topic robot_state_publisher publishes the description on.
pub const TOPIC: &str = "robot_description";

/// The status text while no description has been accepted.
pub const WAITING: &str = "waiting for robot_description";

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

/// The node before a description is accepted.
pub struct Waiting {
    node_name: String,
    body_frame: String,
    sent_at: Option<Instant>,
    /// Why the last description was refused.
    pub refused: Option<String>,
}

impl Waiting {
    pub fn new(node_name: &str, body_frame: &str) -> Waiting {
        Waiting {
            node_name: node_name.to_string(),
            body_frame: body_frame.to_string(),
            sent_at: None,
            refused: None,
        }
    }

    fn text(&self) -> String {
        match &self.refused {
            Some(r) => format!("{WAITING}; the last one was refused: {r}"),
            None => WAITING.to_string(),
        }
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
        let header = Header {
            stamp,
            frame_id: self.body_frame.clone(),
        };
        Outputs {
            command: Some(ThrustCommand {
                header: header.clone(),
                ..ThrustCommand::default()
            }),
            status: Some(AllocationStatus {
                header,
                desired: Wrench::default(),
                achieved: Wrench::default(),
                unallocated: Wrench::default(),
                status: AllocationStatus::STATUS_IDLE,
                status_text: self.text(),
                ..AllocationStatus::default()
            }),
            achieved: None,
            logs: Vec::new(),
        }
    }

    /// A refused description: logged, and shown in the status and diagnostics.
    pub fn refuse(&mut self, reason: String) -> Outputs {
        self.refused = Some(reason.clone());
        self.sent_at = None;
        Outputs {
            logs: vec![refusal_log(&reason)],
            ..Outputs::default()
        }
    }

    pub fn diagnostics(&self, stamp: Time) -> DiagnosticArray {
        let level = if self.refused.is_some() {
            DiagnosticStatus::ERROR
        } else {
            DiagnosticStatus::WARN
        };
        let mut d = DiagnosticArray {
            header: Header {
                stamp,
                frame_id: String::new(),
            },
            status: vec![DiagnosticStatus {
                level,
                name: format!("{}: allocation", self.node_name),
                message: format!("{}; zero thrust commanded", self.text()),
                hardware_id: HARDWARE_ID.to_string(),
                values: vec![KeyValue {
                    key: "watchdog".into(),
                    value: "idle".into(),
                }],
            }],
        };
        add_refusal(&mut d, self.refused.as_deref());
        d
    }
}

pub fn refusal_log(reason: &str) -> LogEvent {
    LogEvent {
        level: LogLevel::Error,
        key: "robot_description",
        throttle: None,
        message: format!("robot_description refused, the previous geometry stays: {reason}"),
    }
}

/// Adds the last refusal, if any, to a diagnostic (`robot_description` key; at least WARN).
pub fn add_refusal(d: &mut DiagnosticArray, refused: Option<&str>) {
    let Some(reason) = refused else { return };
    if let Some(s) = d.status.first_mut() {
        s.level = s.level.max(DiagnosticStatus::WARN);
        s.message = format!("{}; robot_description refused: {reason}", s.message);
        s.values.push(KeyValue {
            key: "robot_description".into(),
            value: format!("refused: {reason}"),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::ParamValue;

    #[test]
    fn waiting_commands_zero_with_status_idle_and_repeats() {
        let mut w = Waiting::new("ta", "base_link");
        let t0 = Instant::now();
        let out = w.on_tick(t0, Time::default());
        let status = out.status.unwrap();
        assert_eq!(status.status, AllocationStatus::STATUS_IDLE);
        assert_eq!(status.status_text, WAITING);
        assert!(out.command.unwrap().thrust.is_empty());
        assert_eq!(
            w.on_tick(t0 + REPEAT / 2, Time::default()),
            Outputs::default()
        );
        assert!(w.on_tick(t0 + REPEAT, Time::default()).command.is_some());
        let out = w.refuse("bad".into());
        assert_eq!(out.logs.len(), 1);
        let d = w.diagnostics(Time::default());
        assert_eq!(d.status[0].level, DiagnosticStatus::ERROR);
        assert!(d.status[0]
            .values
            .iter()
            .any(|kv| kv.key == "robot_description"));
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
}
