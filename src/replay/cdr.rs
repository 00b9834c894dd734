//! The few ROS 2 messages `replay` reads and writes, in CDR (XCDR1, little endian, as rmw
//! serialises them and rosbag2 stores them), with their `ros2msg` schemas for MCAP.
//!
//! Layout: a 4-byte encapsulation header (`00 01 00 00` = CDR little endian), then the fields
//! in order, each primitive aligned to its size counted from the end of that header; a string
//! is a `uint32` length (with its NUL) then the bytes and the NUL; a sequence is a `uint32`
//! count then the elements. The field lists match `msgs/msg/*.msg` and the node's
//! `ros::msgs` (the tests read the bags written here with `rosbags`, from the `.msg` files).

/// Message type names, as rosbag2 records them.
pub const WRENCH_STAMPED: &str = "geometry_msgs/msg/WrenchStamped";
pub const THRUST_COMMAND: &str = "rov_thrust_allocator/msg/ThrustCommand";
pub const ALLOCATION_STATUS: &str = "rov_thrust_allocator/msg/AllocationStatus";
pub const BATTERY_STATE: &str = "sensor_msgs/msg/BatteryState";

/// The stamp and voltage of a CDR `sensor_msgs/msg/BatteryState` (its first fields:
/// `header`, then `float32 voltage`): `(sec, nanosec, volts)`.
pub fn decode_battery_voltage(data: &[u8]) -> Result<(i32, u32, f32), DecodeError> {
    let short = || {
        DecodeError(format!(
            "{} bytes is too short for a BatteryState",
            data.len()
        ))
    };
    let (little, b) = encapsulation(data, short)?;
    let word = |at: usize| -> Result<[u8; 4], DecodeError> {
        b.get(at..at + 4)
            .and_then(|x| x.try_into().ok())
            .ok_or_else(short)
    };
    let u32v = |at: usize| -> Result<u32, DecodeError> {
        let x = word(at)?;
        Ok(if little {
            u32::from_le_bytes(x)
        } else {
            u32::from_be_bytes(x)
        })
    };
    let sec = u32v(0)? as i32;
    let nanosec = u32v(4)?;
    let len = u32v(8)? as usize;
    let at = (12 + len).next_multiple_of(4);
    let x = word(at)?;
    let volts = if little {
        f32::from_le_bytes(x)
    } else {
        f32::from_be_bytes(x)
    };
    Ok((sec, nanosec, volts))
}

/// The byte order a CDR encapsulation header gives (true: little endian), and the message
/// after it; `short` is the error for a message without a header.
fn encapsulation(
    data: &[u8],
    short: impl Fn() -> DecodeError,
) -> Result<(bool, &[u8]), DecodeError> {
    let little = match data.get(..2) {
        Some([0, 1]) | Some([0, 3]) => true,
        Some([0, 0]) | Some([0, 2]) => false,
        Some(h) => {
            return Err(DecodeError(format!(
                "encapsulation {:02x}{:02x} is not CDR",
                h[0], h[1]
            )))
        }
        None => return Err(short()),
    };
    Ok((little, &data[4.min(data.len())..]))
}

/// One decoded `geometry_msgs/msg/WrenchStamped`; `frame_id` borrows the message bytes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WrenchIn<'a> {
    /// `header.stamp`: seconds and nanoseconds.
    pub sec: i32,
    pub nanosec: u32,
    pub frame_id: &'a str,
    /// `[force.x, force.y, force.z, torque.x, torque.y, torque.z]`, N and N·m.
    pub wrench: [f64; 6],
}

/// Why a message could not be decoded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DecodeError(pub String);

/// Decodes a CDR `WrenchStamped` (little or big endian).
pub fn decode_wrench_stamped(data: &[u8]) -> Result<WrenchIn<'_>, DecodeError> {
    let short = || {
        DecodeError(format!(
            "{} bytes is too short for a WrenchStamped",
            data.len()
        ))
    };
    let (little, b) = encapsulation(data, short)?;
    let rd4 = |at: usize| -> Option<[u8; 4]> { b.get(at..at + 4)?.try_into().ok() };
    let u32v = |at: usize| {
        rd4(at).map(|x| {
            if little {
                u32::from_le_bytes(x)
            } else {
                u32::from_be_bytes(x)
            }
        })
    };
    let sec = u32v(0).ok_or_else(short)? as i32;
    let nanosec = u32v(4).ok_or_else(short)?;
    let len = u32v(8).ok_or_else(short)? as usize;
    let text = b.get(12..12 + len).ok_or_else(short)?;
    let frame_id = match text.split_last() {
        Some((0, s)) => std::str::from_utf8(s)
            .map_err(|_| DecodeError("header.frame_id is not UTF-8".into()))?,
        Some(_) => return Err(DecodeError("header.frame_id has no terminating NUL".into())),
        None => "",
    };
    let start = (12 + len).next_multiple_of(8);
    let raw = b.get(start..start + 48).ok_or_else(short)?;
    let mut wrench = [0.0; 6];
    for (w, c) in wrench.iter_mut().zip(raw.chunks_exact(8)) {
        let x: [u8; 8] = c.try_into().map_err(|_| short())?;
        *w = if little {
            f64::from_le_bytes(x)
        } else {
            f64::from_be_bytes(x)
        };
    }
    Ok(WrenchIn {
        sec,
        nanosec,
        frame_id,
        wrench,
    })
}

/// A CDR little-endian writer (XCDR1 alignment from the end of the encapsulation header).
pub struct Writer {
    buf: Vec<u8>,
}

impl Default for Writer {
    fn default() -> Self {
        Writer::new()
    }
}

impl Writer {
    pub fn new() -> Writer {
        Writer {
            buf: vec![0, 1, 0, 0],
        }
    }

    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn u64(&mut self, v: u64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    pub fn len_of(&mut self, n: usize) {
        self.u32(n as u32);
    }

    pub fn strings<S: AsRef<str>>(&mut self, v: &[S]) {
        self.len_of(v.len());
        for s in v {
            self.string(s.as_ref());
        }
    }

    pub fn f64s(&mut self, v: &[f64]) {
        self.len_of(v.len());
        for &x in v {
            self.f64(x);
        }
    }

    pub fn bools(&mut self, v: &[bool]) {
        self.len_of(v.len());
        for &x in v {
            self.bool(x);
        }
    }

    /// `std_msgs/Header`.
    pub fn header(&mut self, sec: i32, nanosec: u32, frame_id: &str) {
        self.i32(sec);
        self.u32(nanosec);
        self.string(frame_id);
    }

    /// `geometry_msgs/Wrench` from `[Fx, Fy, Fz, Mx, My, Mz]`.
    pub fn wrench(&mut self, w: &[f64; 6]) {
        for &x in w {
            self.f64(x);
        }
    }

    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

const SEPARATOR: &str =
    "================================================================================\n";

const TIME: &str = "int32 sec\nuint32 nanosec\n";
const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const VECTOR3: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const WRENCH: &str = "Vector3 force\nVector3 torque\n";

fn with_deps(top: &str, deps: &[(&str, &str)]) -> String {
    let mut s = top.to_string();
    for (name, text) in deps {
        s.push_str(SEPARATOR);
        s.push_str("MSG: ");
        s.push_str(name);
        s.push('\n');
        s.push_str(text);
    }
    s
}

/// The `ros2msg` schema text (the message, then each dependency after a `MSG:` line) of each
/// type `replay` writes, as rosbag2's MCAP storage records it.
pub fn schema_text(type_name: &str) -> String {
    let header = [
        ("std_msgs/Header", HEADER),
        ("builtin_interfaces/Time", TIME),
    ];
    let wrench = [
        ("geometry_msgs/Wrench", WRENCH),
        ("geometry_msgs/Vector3", VECTOR3),
    ];
    match type_name {
        WRENCH_STAMPED => with_deps(
            "std_msgs/Header header\nWrench wrench\n",
            &[header[0], header[1], wrench[0], wrench[1]],
        ),
        THRUST_COMMAND => with_deps(include_str!("../../msgs/msg/ThrustCommand.msg"), &header),
        ALLOCATION_STATUS => with_deps(
            include_str!("../../msgs/msg/AllocationStatus.msg"),
            &[header[0], header[1], wrench[0], wrench[1]],
        ),
        _ => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A WrenchStamped as rmw writes it: stamp 7 s 5 ns, frame "base_link" (10 bytes with the
    /// NUL: 4 + 4 + 4 + 10 = 22, padded to 24), then six float64.
    fn sample() -> Vec<u8> {
        let mut w = Writer::new();
        w.header(7, 5, "base_link");
        w.wrench(&[1.0, -2.0, 3.5, 0.25, 0.0, -9.0]);
        w.finish()
    }

    #[test]
    fn a_written_wrench_stamped_decodes_to_the_same_fields() {
        let b = sample();
        assert_eq!(b.len(), 4 + 24 + 48);
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        let m = decode_wrench_stamped(&b).unwrap();
        assert_eq!((m.sec, m.nanosec, m.frame_id), (7, 5, "base_link"));
        assert_eq!(m.wrench, [1.0, -2.0, 3.5, 0.25, 0.0, -9.0]);
    }

    #[test]
    fn every_truncation_of_a_wrench_stamped_is_an_error_not_a_panic() {
        let b = sample();
        for n in 0..b.len() {
            assert!(decode_wrench_stamped(&b[..n]).is_err(), "{n} bytes decoded");
        }
    }

    #[test]
    fn a_big_endian_wrench_stamped_decodes() {
        let mut b = vec![0, 0, 0, 0];
        b.extend_from_slice(&3i32.to_be_bytes());
        b.extend_from_slice(&4u32.to_be_bytes());
        b.extend_from_slice(&1u32.to_be_bytes());
        b.push(0);
        b.extend_from_slice(&[0; 3]);
        for x in [1.0f64, 2.0, 3.0, 4.0, 5.0, 6.0] {
            b.extend_from_slice(&x.to_be_bytes());
        }
        let m = decode_wrench_stamped(&b).unwrap();
        assert_eq!((m.sec, m.nanosec, m.frame_id), (3, 4, ""));
        assert_eq!(m.wrench, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    #[test]
    fn schemas_name_every_dependency_once() {
        let s = schema_text(ALLOCATION_STATUS);
        assert!(s.contains("MSG: std_msgs/Header\n"));
        assert!(s.contains("MSG: geometry_msgs/Vector3\n"));
        assert_eq!(s.matches("MSG: ").count(), 4);
    }
}
