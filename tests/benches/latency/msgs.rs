//! The probe's own mirrors of the messages (serde field order = CDR wire order = .msg
//! order), so the probe does not share the wire format with the node it measures.

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct Wrench {
    pub force: Vector3,
    pub torque: Vector3,
}

/// `geometry_msgs/msg/WrenchStamped`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct WrenchStamped {
    pub header: Header,
    pub wrench: Wrench,
}

/// `rov_thrust_allocator_msgs/msg/ThrustCommand`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ThrustCommand {
    pub header: Header,
    pub name: Vec<String>,
    pub thrust: Vec<f64>,
    pub command: Vec<f64>,
    pub command_unit: Vec<String>,
    pub saturated: Vec<bool>,
}

/// `rov_thrust_allocator_msgs/msg/AllocationStatus`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct AllocationStatus {
    pub header: Header,
    pub method: String,
    pub method_used: String,
    pub desired: Wrench,
    pub achieved: Wrench,
    pub unallocated: Wrench,
    pub name: Vec<String>,
    pub saturated: Vec<bool>,
    pub enabled: Vec<bool>,
    pub status: u8,
    pub status_text: String,
    pub solve_time_us: f64,
    pub iterations: u32,
    pub rejected_count: u64,
    pub skipped_count: u64,
    pub uncontrollable_dofs: Vec<String>,
}

pub const MSGS: &str = "rov_thrust_allocator_msgs";
/// `body_frame` of params/ukwial.yaml (the node rejects other non-empty frames).
pub const FRAME: &str = "base_link_frd";
