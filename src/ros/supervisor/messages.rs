//! What the supervisor publishes and logs, built in place: the reused outgoing messages,
//! their texts (one constant or one formatter each), and the diagnostic array.
//!
//! The command, status and achieved-wrench messages are kept between events and overwritten
//! field by field; names, units, `enabled` and the frame are written only when the
//! configuration changes ([`Messages::configure`]). An [`Outputs`] hands them out as `Arc`s
//! (a reference count, not a copy): once the node has published and dropped them they are
//! unique again and the next event writes into the same memory. A caller that keeps an
//! `Outputs` keeps what it saw (copy on write).

use std::fmt::{self, Write as _};
use std::sync::Arc;
use std::time::Duration;

use crate::alloc::FallbackReason;
use crate::dof::Dof;
use crate::ros::log::LogLevel;
use crate::ros::msgs::{
    AllocationStatus, DiagnosticArray, DiagnosticStatus, Header, KeyValue, ThrustCommand, Time,
    Wrench, WrenchStamped,
};
use crate::ros::vehicle::{Solution, Vehicle};

/// `hardware_id` of the diagnostic status.
pub const HARDWARE_ID: &str = "rov_thrust_allocator";

/// Minimum time between two console/rosout lines of the same kind.
pub const LOG_THROTTLE: Duration = Duration::from_secs(2);

/// Status text of an allocation that met the desired wrench.
pub const OK: &str = "ok";
/// Started, no valid wrench yet (status and diagnostics).
pub const IDLE: &str = "idle: no wrench received yet; zero thrust commanded";
/// A parameter change while idle.
pub const IDLE_RECONFIGURED: &str = "idle: configuration changed; zero thrust commanded";
/// A parameter change while the watchdog holds zero thrust.
pub const WATCHDOG_RECONFIGURED: &str = "watchdog: configuration changed; zero thrust commanded";
/// The node is stopping.
pub const SHUTDOWN: &str = "shutting down: zero thrust commanded";
/// The first valid wrench after the watchdog tripped (a log line).
pub const RESUMED: &str = "valid wrenches resumed; watchdog cleared";
/// `use_robot_description`: no description accepted yet; zero thrust, no thrusters (status
/// text, and the start of the diagnostic summary).
pub const WAITING_FOR_DESCRIPTION: &str = "waiting for robot_description";
/// A wrench that arrived while waiting for the description (a throttled log line).
pub const WRENCH_IGNORED_WAITING: &str = "wrench ignored: waiting for robot_description";

/// The text of a status or diagnostic, with what it needs; written with `Display`, into the
/// reused `status_text` (no allocation once its capacity suffices).
#[derive(Clone, Copy, Debug)]
pub enum Text<'a> {
    Static(&'static str),
    /// No valid wrench for `silent_s` (status text).
    Watchdog {
        silent_s: f64,
        timeout_s: f64,
    },
    /// The same, in the diagnostic summary.
    WatchdogSummary {
        silent_s: f64,
    },
    /// A commanded DOF that the vehicle does not control (the Ok outcome otherwise).
    Uncontrolled {
        dofs: &'a [Dof],
        desired: &'a [f64; 6],
    },
    Saturated {
        names: SaturatedNames<'a>,
        worst_residual: f64,
    },
    /// The same, in the diagnostic summary.
    SaturatedSummary(SaturatedNames<'a>),
    /// The thrust scaled to the current budget (A).
    CurrentLimited {
        total: f64,
        budget: f64,
        worst_residual: f64,
    },
    /// Thrusts inside dead bands not produced.
    DeadBand {
        worst_residual: f64,
    },
    /// `battery_state` stopped: the last filtered voltage (V) stays in use.
    BatteryStale {
        since_s: f64,
        voltage: f64,
    },
    Fallback(FallbackReason),
    Failed(&'a str),
    Rejected(&'a str),
    /// No robot description accepted yet; `refused` is why the last one was refused.
    Waiting {
        refused: Option<&'a str>,
    },
    /// The same, in the diagnostic summary.
    WaitingSummary {
        refused: Option<&'a str>,
    },
    /// A refused robot description (a log line).
    DescriptionRefused(&'a str),
    /// The same, appended to the diagnostic summary (`<summary>; <this>`).
    DescriptionRefusedSummary(&'a str),
    /// A wrench stamped before the last allocated one (reordered or stale): not allocated.
    Stale {
        stamp: Time,
        last: Time,
    },
    /// Stale wrenches during a diagnostic period.
    StaleSummary {
        count: u64,
        elapsed_s: f64,
    },
    /// More than one publisher on the wrench topic (diagnostic summary).
    Publishers {
        count: usize,
    },
    /// Wrenches rejected during a diagnostic period.
    RejectedSummary {
        count: u64,
        elapsed_s: f64,
        last_reason: &'a str,
    },
}

impl fmt::Display for Text<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Text::Static(s) => f.write_str(s),
            Text::Watchdog {
                silent_s,
                timeout_s,
            } => write!(
                f,
                "watchdog: no valid wrench for {silent_s:.3} s (wrench_timeout {timeout_s} s); zero thrust commanded"
            ),
            Text::WatchdogSummary { silent_s } => write!(
                f,
                "watchdog: no valid wrench for {silent_s:.1} s; zero thrust commanded"
            ),
            Text::Uncontrolled { dofs, desired } => {
                f.write_str("unallocated: ")?;
                let commanded = dofs.iter().filter(|d| desired[d.index()] != 0.0);
                for (i, d) in commanded.enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    f.write_str(d.name())?;
                }
                f.write_str(
                    " not controlled by this vehicle (see unallocated); the controlled DOFs are met",
                )
            }
            Text::Saturated {
                names,
                worst_residual,
            } => write!(
                f,
                "saturated: {names} at a limit; worst unallocated {worst_residual:.3} (N or N·m)"
            ),
            Text::SaturatedSummary(names) => write!(f, "saturated: {names} at a limit"),
            Text::CurrentLimited {
                total,
                budget,
                worst_residual,
            } => write!(
                f,
                "current-limited: {total:.2} A of max_current {budget} A; worst unallocated {worst_residual:.3} (N or N·m)"
            ),
            Text::BatteryStale { since_s, voltage } => write!(
                f,
                "battery_state stale: no good reading for {since_s:.1} s; its last voltage, {voltage:.2} V, stays in use"
            ),
            Text::DeadBand { worst_residual } => write!(
                f,
                "dead band: thrusts inside the thrusters' dead bands are not produced; worst unallocated {worst_residual:.3} (N or N·m)"
            ),
            Text::Fallback(reason) => write!(f, "fallback: {reason}"),
            Text::Failed(reason) => {
                write!(f, "allocation failed: {reason}; zero thrust commanded")
            }
            Text::Rejected(reason) => {
                write!(f, "rejected wrench: {reason}; previous command stands")
            }
            Text::Waiting { refused: None } => f.write_str(WAITING_FOR_DESCRIPTION),
            Text::Waiting {
                refused: Some(reason),
            } => write!(
                f,
                "{WAITING_FOR_DESCRIPTION}; the last one was refused: {reason}"
            ),
            Text::WaitingSummary { refused } => {
                write!(f, "{}; zero thrust commanded", Text::Waiting { refused })
            }
            Text::DescriptionRefused(reason) => write!(
                f,
                "robot_description refused, the previous geometry stays: {reason}"
            ),
            Text::DescriptionRefusedSummary(reason) => {
                write!(f, "robot_description refused: {reason}")
            }
            Text::Stale { stamp, last } => write!(
                f,
                "stale wrench: stamp {}.{:09} s is older than the last allocated {}.{:09} s; not allocated, previous command stands",
                stamp.sec, stamp.nanosec, last.sec, last.nanosec
            ),
            Text::StaleSummary { count, elapsed_s } => write!(
                f,
                "{count} stale wrench(es) (stamped before the last allocated one: reordered or late) in the last {elapsed_s:.1} s, not allocated"
            ),
            Text::Publishers { count } => write!(
                f,
                "{count} publishers on the wrench topic (expected 1): wrenches of all are allocated, any stamped before the last allocated one is dropped as stale"
            ),
            Text::RejectedSummary {
                count,
                elapsed_s,
                last_reason,
            } => write!(
                f,
                "rejected {count} wrench(es) in the last {elapsed_s:.1} s: {last_reason}"
            ),
        }
    }
}

/// The thrusters at a limit, `a, b`, or `none`.
#[derive(Clone, Copy, Debug)]
pub struct SaturatedNames<'a> {
    pub names: &'a [String],
    pub saturated: &'a [bool],
}

impl fmt::Display for SaturatedNames<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut at_limit = self
            .names
            .iter()
            .zip(self.saturated)
            .filter(|(_, s)| **s)
            .map(|(n, _)| n);
        match at_limit.next() {
            None => f.write_str("none"),
            Some(first) => {
                f.write_str(first)?;
                at_limit.try_for_each(|n| write!(f, ", {n}"))
            }
        }
    }
}

/// Largest |desired − achieved| over all six DOFs (a commanded DOF the vehicle does not
/// control counts), N or N·m.
pub fn worst_residual(desired: &[f64; 6], achieved: &[f64; 6]) -> f64 {
    desired
        .iter()
        .zip(achieved)
        .map(|(d, a)| (d - a).abs())
        .fold(0.0, f64::max)
}

/// The text of a log line.
#[derive(Clone, Debug, PartialEq)]
pub enum LogText {
    Static(&'static str),
    Owned(String),
    /// The `status_text` of the status in the same [`Outputs`] (an outcome's throttled line:
    /// nothing is formatted twice, nothing allocated per wrench).
    StatusText,
}

/// A log line the node should emit; `throttle` lines share a rate limit per `key`.
#[derive(Clone, Debug, PartialEq)]
pub struct LogEvent {
    pub level: LogLevel,
    pub key: &'static str,
    pub throttle: Option<Duration>,
    pub message: LogText,
}

/// The log lines of one event, in order. The first is held inline, so an event with one
/// line (an outcome's throttled warning) allocates nothing.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Logs {
    first: Option<LogEvent>,
    more: Vec<LogEvent>,
}

impl Logs {
    pub fn push(&mut self, event: LogEvent) {
        if self.first.is_none() {
            self.first = Some(event);
        } else {
            self.more.push(event);
        }
    }

    pub fn iter(&self) -> impl Iterator<Item = &LogEvent> {
        self.first.iter().chain(&self.more)
    }

    pub fn is_empty(&self) -> bool {
        self.first.is_none()
    }
}

/// What to publish after an event.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outputs {
    pub command: Option<Arc<ThrustCommand>>,
    pub status: Option<Arc<AllocationStatus>>,
    pub achieved: Option<Arc<WrenchStamped>>,
    pub logs: Logs,
}

impl Outputs {
    /// The text of `event`.
    pub fn log_text<'a>(&'a self, event: &'a LogEvent) -> &'a str {
        match &event.message {
            LogText::Static(s) => s,
            LogText::Owned(s) => s,
            LogText::StatusText => self.status.as_ref().map_or("", |s| &s.status_text),
        }
    }
}

/// Counters every status carries.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    pub rejected: u64,
    pub skipped: u64,
    pub stale: u64,
    /// Identity of the configuration in use: 0 at start, +1 per accepted change.
    pub generation: u64,
}

/// The reused outgoing messages.
#[derive(Debug)]
pub struct Messages {
    command: Arc<ThrustCommand>,
    status: Arc<AllocationStatus>,
    achieved: Arc<WrenchStamped>,
}

/// `to = from`, reusing `to`'s buffer.
fn resize_copy<T: Clone + PartialEq>(to: &mut Vec<T>, from: &[T]) {
    if to.as_slice() != from {
        to.clear();
        to.extend_from_slice(from);
    }
}

impl Messages {
    pub fn new(vehicle: &Vehicle) -> Messages {
        let mut m = Messages {
            command: Arc::default(),
            status: Arc::default(),
            achieved: Arc::default(),
        };
        m.configure(vehicle);
        m
    }

    /// Writes what only a configuration change can change: thruster names, units,
    /// `enabled`, uncontrollable DOFs, the configured method and the body frame.
    pub fn configure(&mut self, vehicle: &Vehicle) {
        let n = vehicle.names().len();
        let frame = &vehicle.settings().body_frame;
        let command = Arc::make_mut(&mut self.command);
        set_str(&mut command.header.frame_id, frame);
        resize_copy(&mut command.name, vehicle.names());
        resize_copy(&mut command.command_unit, vehicle.command_units());
        command.thrust.resize(n, 0.0);
        command.command.resize(n, 0.0);
        command.saturated.resize(n, false);
        let status = Arc::make_mut(&mut self.status);
        set_str(&mut status.header.frame_id, frame);
        set_str(&mut status.method, vehicle.method());
        resize_copy(&mut status.name, vehicle.names());
        resize_copy(&mut status.enabled, vehicle.enabled());
        resize_copy(
            &mut status.uncontrollable_dofs,
            vehicle.uncontrollable_dofs(),
        );
        status.saturated.resize(n, false);
        let achieved = Arc::make_mut(&mut self.achieved);
        set_str(&mut achieved.header.frame_id, frame);
    }

    /// Command, status and achieved wrench for the standing solution of `vehicle`, which
    /// was computed for `desired`.
    pub fn all(
        &mut self,
        vehicle: &Vehicle,
        desired: &[f64; 6],
        counts: Counts,
        stamp: Time,
        code: u8,
        text: Text<'_>,
    ) -> Outputs {
        let s = vehicle.solution();
        let command = Arc::make_mut(&mut self.command);
        command.header.stamp = stamp;
        command.thrust.copy_from_slice(&s.thrust);
        command.command.copy_from_slice(&s.command);
        command.saturated.copy_from_slice(&s.saturated);
        let achieved = Arc::make_mut(&mut self.achieved);
        achieved.header.stamp = stamp;
        achieved.wrench = Wrench::from_array(&s.achieved);
        let mut out = self.status(vehicle, desired, counts, stamp, code, text);
        out.command = Some(Arc::clone(&self.command));
        out.achieved = Some(Arc::clone(&self.achieved));
        out
    }

    /// The status alone, describing the standing solution (after a rejected wrench).
    pub fn status(
        &mut self,
        vehicle: &Vehicle,
        desired: &[f64; 6],
        counts: Counts,
        stamp: Time,
        code: u8,
        text: Text<'_>,
    ) -> Outputs {
        let s: &Solution = vehicle.solution();
        let status = Arc::make_mut(&mut self.status);
        status.header.stamp = stamp;
        set_str(&mut status.method_used, s.method_used);
        status.desired = Wrench::from_array(desired);
        status.achieved = Wrench::from_array(&s.achieved);
        let mut unallocated = [0.0; 6];
        for (u, (d, a)) in unallocated.iter_mut().zip(desired.iter().zip(&s.achieved)) {
            *u = d - a;
        }
        status.unallocated = Wrench::from_array(&unallocated);
        status.saturated.copy_from_slice(&s.saturated);
        status.status = code;
        status.status_text.clear();
        // Writing into a String cannot fail.
        let _ = write!(status.status_text, "{text}");
        status.solve_time_us = s.solve_time_us;
        status.iterations = s.iterations;
        status.rejected_count = counts.rejected;
        status.skipped_count = counts.skipped;
        status.stale_count = counts.stale;
        status.config_generation = counts.generation;
        status.supply_voltage = vehicle.voltage();
        status.current.clear();
        status.current.extend_from_slice(&s.current);
        status.total_current = s.total_current;
        status.max_current = vehicle.max_current();
        status.min_thrust.clear();
        status.max_thrust.clear();
        for &(lo, hi) in vehicle.limits() {
            status.min_thrust.push(lo);
            status.max_thrust.push(hi);
        }
        Outputs {
            status: Some(Arc::clone(&self.status)),
            ..Outputs::default()
        }
    }
}

/// `to = from`, reusing `to`'s buffer.
fn set_str(to: &mut String, from: &str) {
    if to != from {
        to.clear();
        to.push_str(from);
    }
}

/// The 1 Hz diagnostic (allocates; not on the per-wrench path).
pub struct Diagnostic<'a> {
    pub node_name: &'a str,
    pub level: u8,
    pub summary: Text<'a>,
    pub method: &'a str,
    pub saturated: SaturatedNames<'a>,
    pub worst_residual: f64,
    pub input_rate_hz: f64,
    pub solve_time_us: f64,
    pub counts: Counts,
    /// Publishers discovered on the wrench topic.
    pub publishers: usize,
    /// `idle`, `ok` or `tripped`.
    pub watchdog: &'static str,
    /// V in use, and where it comes from.
    pub supply_voltage: f64,
    pub voltage_source: String,
    pub battery_refused: u64,
    /// A.
    pub total_current: f64,
    pub max_current: f64,
}

impl Diagnostic<'_> {
    pub fn to_msg(&self, stamp: Time) -> DiagnosticArray {
        let kv = |k: &str, v: String| KeyValue {
            key: k.to_string(),
            value: v,
        };
        let values = vec![
            kv("method", self.method.to_string()),
            kv("saturated", self.saturated.to_string()),
            kv("worst_residual", format!("{:.6}", self.worst_residual)),
            kv("input_rate_hz", format!("{:.3}", self.input_rate_hz)),
            kv("solve_time_us", format!("{:.3}", self.solve_time_us)),
            kv("rejected_count", self.counts.rejected.to_string()),
            kv("skipped_count", self.counts.skipped.to_string()),
            kv("stale_count", self.counts.stale.to_string()),
            kv("wrench_publishers", self.publishers.to_string()),
            kv("config_generation", self.counts.generation.to_string()),
            kv("watchdog", self.watchdog.to_string()),
            kv("supply_voltage", format!("{:.3}", self.supply_voltage)),
            kv("voltage_source", self.voltage_source.clone()),
            kv("battery_refused_count", self.battery_refused.to_string()),
            kv("total_current", format!("{:.3}", self.total_current)),
            kv("max_current", format!("{}", self.max_current)),
        ];
        DiagnosticArray {
            header: Header {
                stamp,
                frame_id: String::new(),
            },
            status: vec![DiagnosticStatus {
                level: self.level,
                name: format!("{}: allocation", self.node_name),
                message: self.summary.to_string(),
                hardware_id: HARDWARE_ID.to_string(),
                values,
            }],
        }
    }
}
