//! The node's ROS time: wall-clock time, or with `use_sim_time` the latest `/clock`
//! (`rosgraph_msgs/msg/Clock`), as rclcpp's TimeSource does. It stamps the node's own
//! messages: diagnostics, the start-up, idle, watchdog, failure and shutdown commands.
//! (Commands that answer a wrench carry the wrench's stamp.)
//!
//! Like rclcpp, the `/clock` subscription exists only while `use_sim_time` is true, with
//! rclcpp's clock QoS (best effort, keep last 1, volatile: it matches reliable and
//! best-effort publishers), and the time is 0 until the first `/clock` message arrives.
//!
//! ros2-client 0.12.1 has a sim-time of its own, but its `Spinner` subscribes `/clock` with
//! the type `builtin_interfaces/msg/Time` (node.rs, `Spinner::spin`), which never matches a
//! simulator's `rosgraph_msgs/msg/Clock`, and NodeOptions cannot retype or disable it; so
//! the node does not run that spinner (`super::node`), and keeps its time here.

use ros2_client::qos::{History, QosProfile};
use ros2_client::{MessageTypeName, Name, Node, Subscription};

use super::error::NodeError;
use super::msgs::{Clock, Time};

/// The topic rclcpp's TimeSource reads (absolute: the namespace does not apply).
pub const CLOCK_TOPIC: &str = "/clock";

/// rclcpp's `ClockQoS`: best effort, volatile, keep last 1.
fn clock_qos() -> QosProfile {
    QosProfile::subscription_default().history(History::KeepLast { depth: 1 })
}

/// Wall-clock or simulated time.
pub struct RosClock {
    sim: Option<Subscription<Clock>>,
    latest: Time,
}

impl RosClock {
    /// The clock for `use_sim_time`; subscribes `/clock` if it is true.
    pub fn new(node: &mut Node, use_sim_time: bool) -> Result<RosClock, NodeError> {
        let mut clock = RosClock {
            sim: None,
            latest: Time::default(),
        };
        clock.set_use_sim_time(node, use_sim_time)?;
        Ok(clock)
    }

    /// Whether the time follows `/clock`.
    pub fn use_sim_time(&self) -> bool {
        self.sim.is_some()
    }

    /// Switches between wall-clock and `/clock` time (a `use_sim_time` change). Switching on
    /// starts again from 0 until a `/clock` message arrives, as rclcpp does.
    pub fn set_use_sim_time(&mut self, node: &mut Node, on: bool) -> Result<(), NodeError> {
        if on == self.use_sim_time() {
            return Ok(());
        }
        if !on {
            self.sim = None;
            return Ok(());
        }
        let name = Name::parse(CLOCK_TOPIC)
            .map_err(|e| NodeError::Name(format!("topic name '{CLOCK_TOPIC}': {e}")))?;
        let topic = node
            .create_topic(
                &name,
                MessageTypeName::new("rosgraph_msgs", "Clock"),
                &clock_qos(),
            )
            .map_err(|e| NodeError::dds(format!("topic {CLOCK_TOPIC}"), e))?;
        let sub = node
            .create_subscription(&topic, Some(clock_qos()))
            .map_err(|e| NodeError::dds(format!("subscription {CLOCK_TOPIC}"), e))?;
        self.latest = Time::default();
        self.sim = Some(sub);
        Ok(())
    }

    /// The current ROS time: the newest `/clock` received with `use_sim_time`, else the
    /// system clock.
    pub fn now(&mut self) -> Time {
        let Some(sub) = &self.sim else {
            return wall_now();
        };
        while let Ok(Some((msg, _))) = sub.take() {
            self.latest = msg.clock;
        }
        self.latest
    }
}

fn wall_now() -> Time {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos().min(i64::MAX as u128) as i64);
    Time::from_nanos(nanos)
}
