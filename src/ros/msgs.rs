//! Rust mirrors of the ROS 2 messages the node uses.
//!
//! Serde serializes struct fields in declaration order, which is also the CDR wire
//! order, so every struct here lists its fields exactly as its `.msg` file does. Our
//! own two messages (`msgs/msg/ThrustCommand.msg`, `msgs/msg/AllocationStatus.msg`)
//! also carry a field table (`FIELDS`) that a test compares with the `.msg` file.

use serde::{Deserialize, Serialize};

/// Package that holds our message definitions (`msgs/package.xml`).
pub const MSGS_PACKAGE: &str = "rov_thrust_allocator_msgs";

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the epoch. Kept as the
/// two wire fields so a stamp is copied bit for bit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// From nanoseconds since the epoch (saturating at the i32 seconds range).
    pub fn from_nanos(nanos: i64) -> Time {
        const NS_PER_S: i64 = 1_000_000_000;
        let sec = nanos
            .div_euclid(NS_PER_S)
            .clamp(i32::MIN as i64, i32::MAX as i64) as i32;
        let nanosec = nanos.rem_euclid(NS_PER_S) as u32;
        Time { sec, nanosec }
    }
}

/// `rosgraph_msgs/msg/Clock`: the simulation time a simulator (Gazebo through
/// `ros_gz_bridge`) publishes on `/clock`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Wrench`: force (N) and torque (N·m).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Wrench {
    pub force: Vector3,
    pub torque: Vector3,
}

impl Wrench {
    /// In the core's order: [surge X, sway Y, heave Z, roll K, pitch M, yaw N].
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.force.x,
            self.force.y,
            self.force.z,
            self.torque.x,
            self.torque.y,
            self.torque.z,
        ]
    }

    pub fn from_array(t: &[f64; 6]) -> Wrench {
        Wrench {
            force: Vector3 {
                x: t[0],
                y: t[1],
                z: t[2],
            },
            torque: Vector3 {
                x: t[3],
                y: t[4],
                z: t[5],
            },
        }
    }
}

/// `geometry_msgs/msg/WrenchStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WrenchStamped {
    pub header: Header,
    pub wrench: Wrench,
}

/// `sensor_msgs/msg/BatteryState` (ROS 2: every field, in `.msg` order, for CDR).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BatteryState {
    pub header: Header,
    /// V.
    pub voltage: f32,
    pub temperature: f32,
    pub current: f32,
    pub charge: f32,
    pub capacity: f32,
    pub design_capacity: f32,
    pub percentage: f32,
    pub power_supply_status: u8,
    pub power_supply_health: u8,
    pub power_supply_technology: u8,
    pub present: bool,
    pub cell_voltage: Vec<f32>,
    pub cell_temperature: Vec<f32>,
    pub location: String,
    pub serial_number: String,
}

/// `std_msgs/msg/Float64`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64 {
    pub data: f64,
}

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}

/// `diagnostic_msgs/msg/DiagnosticStatus`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    pub level: u8,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    pub const OK: u8 = 0;
    pub const WARN: u8 = 1;
    pub const ERROR: u8 = 2;
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/msg/DiagnosticArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    pub header: Header,
    pub status: Vec<DiagnosticStatus>,
}

/// `rov_thrust_allocator_msgs/msg/ThrustCommand`: one entry per thruster, file order.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ThrustCommand {
    pub header: Header,
    pub name: Vec<String>,
    /// N, along each thruster's unit direction; 0 for disabled thrusters.
    pub thrust: Vec<f64>,
    /// Mapped actuator command, unit in `command_unit`.
    pub command: Vec<f64>,
    pub command_unit: Vec<String>,
    pub saturated: Vec<bool>,
}

impl ThrustCommand {
    /// (field name, ROS type) in `.msg` order.
    pub const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("header", "std_msgs/Header"),
        ("name", "string[]"),
        ("thrust", "float64[]"),
        ("command", "float64[]"),
        ("command_unit", "string[]"),
        ("saturated", "bool[]"),
    ];
}

/// `rov_thrust_allocator_msgs/msg/AllocationStatus`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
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
    pub stale_count: u64,
    pub uncontrollable_dofs: Vec<String>,
    pub config_generation: u64,
    pub supply_voltage: f64,
    pub current: Vec<f64>,
    pub total_current: f64,
    pub max_current: f64,
    pub min_thrust: Vec<f64>,
    pub max_thrust: Vec<f64>,
}

impl AllocationStatus {
    pub const STATUS_OK: u8 = 0;
    pub const STATUS_SATURATED: u8 = 1;
    pub const STATUS_FALLBACK: u8 = 2;
    pub const STATUS_REJECTED_INPUT: u8 = 3;
    pub const STATUS_WATCHDOG: u8 = 4;
    pub const STATUS_IDLE: u8 = 5;
    pub const STATUS_FAILED: u8 = 6;
    pub const STATUS_CURRENT_LIMITED: u8 = 7;
    pub const STATUS_DEAD_BAND: u8 = 8;

    /// (name, ROS type, value) of the constants, in `.msg` order.
    pub const CONSTANTS: &'static [(&'static str, &'static str, u8)] = &[
        ("STATUS_OK", "uint8", Self::STATUS_OK),
        ("STATUS_SATURATED", "uint8", Self::STATUS_SATURATED),
        ("STATUS_FALLBACK", "uint8", Self::STATUS_FALLBACK),
        (
            "STATUS_REJECTED_INPUT",
            "uint8",
            Self::STATUS_REJECTED_INPUT,
        ),
        ("STATUS_WATCHDOG", "uint8", Self::STATUS_WATCHDOG),
        ("STATUS_IDLE", "uint8", Self::STATUS_IDLE),
        ("STATUS_FAILED", "uint8", Self::STATUS_FAILED),
        (
            "STATUS_CURRENT_LIMITED",
            "uint8",
            Self::STATUS_CURRENT_LIMITED,
        ),
        ("STATUS_DEAD_BAND", "uint8", Self::STATUS_DEAD_BAND),
    ];

    /// (field name, ROS type) in `.msg` order.
    pub const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("header", "std_msgs/Header"),
        ("method", "string"),
        ("method_used", "string"),
        ("desired", "geometry_msgs/Wrench"),
        ("achieved", "geometry_msgs/Wrench"),
        ("unallocated", "geometry_msgs/Wrench"),
        ("name", "string[]"),
        ("saturated", "bool[]"),
        ("enabled", "bool[]"),
        ("status", "uint8"),
        ("status_text", "string"),
        ("solve_time_us", "float64"),
        ("iterations", "uint32"),
        ("rejected_count", "uint64"),
        ("skipped_count", "uint64"),
        ("stale_count", "uint64"),
        ("uncontrollable_dofs", "string[]"),
        ("config_generation", "uint64"),
        ("supply_voltage", "float64"),
        ("current", "float64[]"),
        ("total_current", "float64"),
        ("max_current", "float64"),
        ("min_thrust", "float64[]"),
        ("max_thrust", "float64[]"),
    ];
}

macro_rules! impl_message {
    ($($t:ty),*) => { $(impl ros2_client::Message for $t {})* };
}
impl_message!(
    BatteryState,
    Time,
    Header,
    Vector3,
    Wrench,
    WrenchStamped,
    Float64,
    KeyValue,
    DiagnosticStatus,
    DiagnosticArray,
    ThrustCommand,
    AllocationStatus
);

#[cfg(test)]
mod tests {
    use super::*;
    use ros2_client::dds::rustdds::{
        no_key::{DeserializerAdapter, SerializerAdapter},
        CDRDeserializerAdapter, CDRSerializerAdapter, RepresentationIdentifier,
    };

    /// One parsed line of a `.msg` file: a field or a constant.
    #[derive(Clone, Debug, PartialEq, Eq)]
    pub enum MsgLine {
        Field {
            name: String,
            ros_type: String,
        },
        Constant {
            name: String,
            ros_type: String,
            value: String,
        },
    }

    /// Parses the fields and constants of a `.msg` file (comments and blank lines are
    /// skipped; default values after a field name are ignored). Enough of the rosidl
    /// grammar for our own files.
    pub fn parse_msg(text: &str) -> Result<Vec<MsgLine>, String> {
        let mut out = Vec::new();
        for (number, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let (ros_type, rest) = line
                .split_once(char::is_whitespace)
                .ok_or_else(|| format!("line {}: '{line}' has no field name", number + 1))?;
            let rest = rest.trim();
            if let Some((name, value)) = rest.split_once('=') {
                out.push(MsgLine::Constant {
                    name: name.trim().to_string(),
                    ros_type: ros_type.to_string(),
                    value: value.trim().to_string(),
                });
            } else {
                let name = rest.split_whitespace().next().unwrap_or(rest);
                out.push(MsgLine::Field {
                    name: name.to_string(),
                    ros_type: ros_type.to_string(),
                });
            }
        }
        Ok(out)
    }

    fn msg_file(name: &str) -> String {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("msgs/msg")
            .join(name);
        std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
    }

    fn fields_of(lines: &[MsgLine]) -> Vec<(String, String)> {
        lines
            .iter()
            .filter_map(|l| match l {
                MsgLine::Field { name, ros_type } => Some((name.clone(), ros_type.clone())),
                MsgLine::Constant { .. } => None,
            })
            .collect()
    }

    fn constants_of(lines: &[MsgLine]) -> Vec<(String, String, String)> {
        lines
            .iter()
            .filter_map(|l| match l {
                MsgLine::Constant {
                    name,
                    ros_type,
                    value,
                } => Some((name.clone(), ros_type.clone(), value.clone())),
                MsgLine::Field { .. } => None,
            })
            .collect()
    }

    fn table(t: &[(&str, &str)]) -> Vec<(String, String)> {
        t.iter()
            .map(|(n, ty)| (n.to_string(), ty.to_string()))
            .collect()
    }

    /// Top-level keys of a JSON object, in the order they were serialized.
    fn json_keys_in_order(json: &str) -> Vec<String> {
        let mut keys = Vec::new();
        let (mut depth, mut in_string, mut escaped) = (0usize, false, false);
        let mut current = String::new();
        let mut chars = json.chars().peekable();
        while let Some(c) = chars.next() {
            if in_string {
                if escaped {
                    escaped = false;
                } else if c == '\\' {
                    escaped = true;
                } else if c == '"' {
                    in_string = false;
                    if depth == 1 && chars.peek() == Some(&':') {
                        keys.push(std::mem::take(&mut current));
                    }
                    current.clear();
                } else {
                    current.push(c);
                }
                continue;
            }
            match c {
                '"' => in_string = true,
                '{' | '[' => depth += 1,
                '}' | ']' => depth -= 1,
                _ => {}
            }
        }
        keys
    }

    fn field_names(t: &[(&str, &str)]) -> Vec<String> {
        t.iter().map(|(n, _)| n.to_string()).collect()
    }

    #[test]
    fn thrust_command_fields_match_msg_file() {
        let lines = parse_msg(&msg_file("ThrustCommand.msg")).unwrap();
        assert_eq!(fields_of(&lines), table(ThrustCommand::FIELDS));
        assert!(constants_of(&lines).is_empty());
        let json = serde_json::to_string(&ThrustCommand::default()).unwrap();
        assert_eq!(
            json_keys_in_order(&json),
            field_names(ThrustCommand::FIELDS)
        );
    }

    #[test]
    fn allocation_status_fields_and_constants_match_msg_file() {
        let lines = parse_msg(&msg_file("AllocationStatus.msg")).unwrap();
        assert_eq!(fields_of(&lines), table(AllocationStatus::FIELDS));
        let constants: Vec<(String, String, String)> = AllocationStatus::CONSTANTS
            .iter()
            .map(|(n, t, v)| (n.to_string(), t.to_string(), v.to_string()))
            .collect();
        assert_eq!(constants_of(&lines), constants);
        let json = serde_json::to_string(&AllocationStatus::default()).unwrap();
        assert_eq!(
            json_keys_in_order(&json),
            field_names(AllocationStatus::FIELDS)
        );
    }

    fn cdr_round_trip<T>(value: &T) -> (Vec<u8>, T)
    where
        T: Serialize + for<'de> Deserialize<'de> + 'static,
    {
        let bytes = CDRSerializerAdapter::<T>::to_bytes(value).unwrap().to_vec();
        let back =
            CDRDeserializerAdapter::<T>::from_bytes(&bytes, RepresentationIdentifier::CDR_LE)
                .unwrap();
        (bytes, back)
    }

    #[test]
    fn messages_survive_a_cdr_round_trip() {
        let header = Header {
            stamp: Time {
                sec: 17,
                nanosec: 999_999_999,
            },
            frame_id: "base_link".into(),
        };
        let cmd = ThrustCommand {
            header: header.clone(),
            name: vec!["hfl".into(), "vert".into()],
            thrust: vec![67.471, -0.0],
            command: vec![12.5, 0.0],
            command_unit: vec!["rev/s".into(), "N".into()],
            saturated: vec![false, true],
        };
        assert_eq!(cdr_round_trip(&cmd).1, cmd);
        let status = AllocationStatus {
            header,
            method: "qp".into(),
            method_used: "pseudoinverse".into(),
            desired: Wrench::from_array(&[300.0, -50.0, 0.0, 0.0, 0.0, 10.0]),
            status: AllocationStatus::STATUS_FALLBACK,
            status_text: "fallback".into(),
            solve_time_us: 12.5,
            iterations: 7,
            rejected_count: 3,
            skipped_count: u64::MAX,
            stale_count: 5,
            uncontrollable_dofs: vec!["roll".into()],
            config_generation: 11,
            ..Default::default()
        };
        assert_eq!(cdr_round_trip(&status).1, status);
    }

    #[test]
    fn header_cdr_layout_is_sec_nanosec_then_string() {
        // 4 bytes sec, 4 bytes nanosec, 4 bytes length (incl. NUL), then "ab\0".
        let (bytes, _) = cdr_round_trip(&Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "ab".into(),
        });
        assert_eq!(
            bytes,
            vec![1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0]
        );
    }

    #[test]
    fn time_from_nanos_splits_negative_times_like_rclcpp() {
        assert_eq!(
            Time::from_nanos(1_500_000_000),
            Time {
                sec: 1,
                nanosec: 500_000_000
            }
        );
        assert_eq!(
            Time::from_nanos(-1_500_000_000),
            Time {
                sec: -2,
                nanosec: 500_000_000
            }
        );
    }

    #[test]
    fn wrench_array_order_is_force_then_torque() {
        let w = Wrench::from_array(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(
            w.force,
            Vector3 {
                x: 1.0,
                y: 2.0,
                z: 3.0
            }
        );
        assert_eq!(
            w.torque,
            Vector3 {
                x: 4.0,
                y: 5.0,
                z: 6.0
            }
        );
        assert_eq!(w.to_array(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    #[test]
    fn parse_msg_reads_fields_constants_and_defaults() {
        let lines = parse_msg("# c\nuint8 A=1  # x\n\nfloat64 x 0.5\nstring[] names\n").unwrap();
        assert_eq!(
            lines,
            vec![
                MsgLine::Constant {
                    name: "A".into(),
                    ros_type: "uint8".into(),
                    value: "1".into()
                },
                MsgLine::Field {
                    name: "x".into(),
                    ros_type: "float64".into()
                },
                MsgLine::Field {
                    name: "names".into(),
                    ros_type: "string[]".into()
                },
            ]
        );
    }
}
