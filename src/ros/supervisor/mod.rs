//! What the node decides, without DDS: input screening, the watchdog, status and
//! diagnostics. Time is passed in (a monotonic `Instant` for the watchdog and dt, a
//! ROS stamp for messages the node originates), so every rule is unit-tested with
//! synthetic time.
//!
//! States: `Idle` (started, no valid wrench yet) and `Watchdog` (no valid wrench for
//! `wrench_timeout`) both command zero thrust, once on entry and then every
//! `wrench_timeout` so late subscribers see it; `Active` allocates every valid wrench.
//! A rejected wrench (non-finite, or a frame other than `body_frame`) changes nothing
//! but the counters and the status: the previous command stands until the watchdog acts.
//! So does a stale one: stamped before the last allocated wrench (reordered or late on the
//! link, or a second publisher behind the first), counted in `stale_count`, so the
//! thrusters are never driven backwards in time. A zero stamp (`ros2 topic pub` without
//! `--stamp`) is not ordered and never stale; the order restarts when the watchdog trips.
//!
//! This file holds the state and the decisions; [`messages`] builds what is published (in
//! place: a valid wrench allocates no memory) and holds the texts.

pub mod messages;

use std::time::{Duration, Instant};

use crate::alloc::screen::screen_wrench;

use super::log::LogLevel;
use super::msgs::{AllocationStatus, DiagnosticArray, DiagnosticStatus, Time, WrenchStamped};
use super::vehicle::{Outcome, Vehicle};
use super::writers::Sample;
use crate::battery::{Battery, Refusal, VoltageSource};

use messages::{Counts, Diagnostic, Messages, SaturatedNames, Text};
pub use messages::{LogEvent, LogText, Logs, Outputs, HARDWARE_ID, LOG_THROTTLE};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Idle,
    Active,
    Watchdog,
}

/// The last valid wrench: its stamp, its components and when it arrived.
#[derive(Clone, Copy, Debug)]
struct Input {
    stamp: Time,
    wrench: [f64; 6],
    arrived: Instant,
}

/// The node's state machine.
pub struct Supervisor {
    vehicle: Vehicle,
    messages: Messages,
    node_name: String,
    mode: Mode,
    last_input: Option<Input>,
    /// When the allocator last ran (the origin of dt).
    last_solve: Option<Instant>,
    /// The wrench the standing output (the vehicle's solution) was computed for.
    last_desired: [f64; 6],
    /// When zero thrust was last published in Idle/Watchdog.
    zero_sent_at: Option<Instant>,
    rejected: u64,
    skipped: u64,
    stale: u64,
    /// The configuration's identity: +1 per [`Supervisor::reconfigure`].
    generation: u64,
    /// Stamp of the last allocated wrench, if non-zero (the stale check's reference).
    last_stamp: Option<Time>,
    /// Publishers on the wrench topic, as the node last counted them.
    publishers: usize,
    period_start: Instant,
    period_valid: u64,
    period_rejected: u64,
    period_stale: u64,
    last_reject_reason: String,
    /// The supply voltage: `supply_voltage`, then the filtered `battery_state` readings.
    battery: Battery,
}

/// The battery of a vehicle's configuration (its measured curves' voltage range).
fn battery_of(vehicle: &Vehicle) -> Battery {
    let c = vehicle.config();
    Battery::new(
        c.supply_voltage,
        c.node.voltage_filter,
        c.node.battery_timeout,
        vehicle.measured_voltages(),
    )
}

impl Supervisor {
    /// One `battery_state` voltage reading at `now`. A good one moves the voltage the
    /// thrust curves are evaluated at (limits, dead bands, currents: from the next
    /// allocation on); a bad one is counted and changes nothing.
    pub fn on_battery(&mut self, volts: f64, now: Instant) -> Result<f64, Refusal> {
        let v = self.battery.reading(volts, now)?;
        // Re-evaluate the curves only when the filtered voltage moved by 5 mV or more.
        if (v - self.vehicle.voltage()).abs() >= crate::battery::VOLTAGE_STEP {
            self.vehicle.set_voltage(v);
        }
        Ok(v)
    }

    /// The voltage state (source, refusals).
    pub fn battery(&self) -> &Battery {
        &self.battery
    }

    /// Starts in Idle and returns the start-up zero command.
    pub fn new(
        vehicle: Vehicle,
        node_name: &str,
        now: Instant,
        stamp: Time,
    ) -> (Supervisor, Outputs) {
        let messages = Messages::new(&vehicle);
        let battery = battery_of(&vehicle);
        let mut s = Supervisor {
            battery,
            vehicle,
            messages,
            node_name: node_name.to_string(),
            mode: Mode::Idle,
            last_input: None,
            last_solve: None,
            last_desired: [0.0; 6],
            zero_sent_at: None,
            rejected: 0,
            skipped: 0,
            stale: 0,
            generation: 0,
            last_stamp: None,
            publishers: 0,
            period_start: now,
            period_valid: 0,
            period_rejected: 0,
            period_stale: 0,
            last_reject_reason: String::new(),
        };
        let out = s.publish_zero(now, stamp, Text::Static(messages::IDLE));
        (s, out)
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    pub fn rejected_count(&self) -> u64 {
        self.rejected
    }

    pub fn skipped_count(&self) -> u64 {
        self.skipped
    }

    pub fn stale_count(&self) -> u64 {
        self.stale
    }

    /// The node's count of publishers on the wrench topic, for the diagnostics.
    pub fn set_publishers(&mut self, count: usize) {
        self.publishers = count;
    }

    fn counts(&self) -> Counts {
        Counts {
            rejected: self.rejected,
            skipped: self.skipped,
            stale: self.stale,
            generation: self.generation,
        }
    }

    fn timeout(&self) -> Duration {
        self.vehicle.wrench_timeout()
    }

    /// Why `msg` must not be allocated, if it must not (the rule is shared with `replay`).
    fn screen(&self, msg: &WrenchStamped) -> Result<[f64; 6], String> {
        let w = msg.wrench.to_array();
        let body = &self.vehicle.settings().body_frame;
        screen_wrench(&w, &msg.header.frame_id, body)?;
        Ok(w)
    }

    /// A wrench arrived; `superseded` newer-than-processed ones were dropped before it.
    pub fn on_wrench(&mut self, msg: &WrenchStamped, superseded: u64, now: Instant) -> Outputs {
        self.skipped += superseded;
        let w = match self.screen(msg) {
            Ok(w) => w,
            Err(reason) => return self.reject(msg.header.stamp, reason),
        };
        let stamp = msg.header.stamp;
        if let Some(last) = self.last_stamp.filter(|last| is_stale(stamp, *last)) {
            return self.stale(stamp, last);
        }
        if stamp != Time::default() {
            self.last_stamp = Some(stamp);
        }
        let resumed = self.mode == Mode::Watchdog;
        let dt = match self.mode {
            Mode::Active => self
                .last_solve
                .map(|t| now.saturating_duration_since(t).as_secs_f64()),
            Mode::Idle | Mode::Watchdog => {
                // The thrusters were commanded to zero: rate limits start from there, over
                // the time since that zero command went out.
                self.vehicle.reset();
                self.zero_sent_at
                    .map(|t| now.saturating_duration_since(t).as_secs_f64())
            }
        };
        self.mode = Mode::Active;
        self.last_input = Some(Input {
            stamp: msg.header.stamp,
            wrench: w,
            arrived: now,
        });
        self.period_valid += 1;
        let mut logs = Logs::default();
        if resumed {
            logs.push(LogEvent {
                level: LogLevel::Info,
                key: "resumed",
                throttle: None,
                message: LogText::Static(messages::RESUMED),
            });
        }
        self.allocate(msg.header.stamp, w, dt, now, logs)
    }

    /// A sample from the `wrench` reader, sorted by its writer's type: [`Supervisor::on_wrench`],
    /// or [`Supervisor::on_undecodable`] / [`Supervisor::on_wrong_writer`] stamped `stamp()`;
    /// `superseded` are counted either way.
    pub fn on_sample(
        &mut self,
        sample: Sample,
        superseded: u64,
        now: Instant,
        stamp: impl FnOnce() -> Time,
    ) -> Outputs {
        match sample {
            Sample::Wrench(msg) => self.on_wrench(&msg, superseded, now),
            Sample::Undecodable(e) => {
                self.skipped += superseded;
                self.on_undecodable(&e, stamp())
            }
            Sample::Refused(e) => {
                self.skipped += superseded;
                self.on_wrong_writer(&e, stamp())
            }
        }
    }

    /// An undecodable sample counts as a rejected wrench.
    pub fn on_undecodable(&mut self, reason: &str, stamp: Time) -> Outputs {
        self.reject(stamp, format!("undecodable message ({reason})"))
    }

    /// A sample from a writer that is not a `WrenchStamped` writer (see `super::writers`)
    /// counts as a rejected wrench; `reason` names the writer's type.
    pub fn on_wrong_writer(&mut self, reason: &str, stamp: Time) -> Outputs {
        self.reject(stamp, format!("not a wrench: {reason}"))
    }

    /// A stale wrench: counted, reported, not allocated.
    fn stale(&mut self, stamp: Time, last: Time) -> Outputs {
        self.stale += 1;
        self.period_stale += 1;
        let counts = self.counts();
        let mut out = self.messages.status(
            &self.vehicle,
            &self.last_desired,
            counts,
            stamp,
            AllocationStatus::STATUS_REJECTED_INPUT,
            Text::Stale { stamp, last },
        );
        out.logs.push(LogEvent {
            level: LogLevel::Warn,
            key: "stale",
            throttle: Some(LOG_THROTTLE),
            message: LogText::StatusText,
        });
        out
    }

    fn reject(&mut self, stamp: Time, reason: String) -> Outputs {
        self.rejected += 1;
        self.period_rejected += 1;
        self.last_reject_reason = reason;
        let counts = self.counts();
        let mut out = self.messages.status(
            &self.vehicle,
            &self.last_desired,
            counts,
            stamp,
            AllocationStatus::STATUS_REJECTED_INPUT,
            Text::Rejected(&self.last_reject_reason),
        );
        let text = out.status.as_ref().map_or("", |s| s.status_text.as_str());
        let message = format!("{text} ({} rejected so far)", self.rejected);
        out.logs.push(LogEvent {
            level: LogLevel::Warn,
            key: "rejected",
            throttle: Some(LOG_THROTTLE),
            message: LogText::Owned(message),
        });
        out
    }

    /// Allocates `w` and describes the outcome; `logs` are the event's lines so far.
    fn allocate(
        &mut self,
        stamp: Time,
        w: [f64; 6],
        dt: Option<f64>,
        now: Instant,
        logs: Logs,
    ) -> Outputs {
        self.vehicle.solve(&w, dt);
        self.last_solve = Some(now);
        self.last_desired = w;
        let counts = self.counts();
        let v = &self.vehicle;
        let s = v.solution();
        let desired = &self.last_desired;
        // A commanded DOF that the vehicle does not control is unallocated, not ok.
        let uncontrolled = v
            .unconfigured_dofs()
            .iter()
            .any(|d| desired[d.index()] != 0.0);
        // Everything but OK is also logged, throttled, under its own key.
        let (code, text, log) = match &s.outcome {
            Outcome::Ok if uncontrolled => (
                AllocationStatus::STATUS_SATURATED,
                Text::Uncontrolled {
                    dofs: v.unconfigured_dofs(),
                    desired,
                },
                Some((LogLevel::Warn, "uncontrolled")),
            ),
            Outcome::Ok => (
                AllocationStatus::STATUS_OK,
                Text::Static(messages::OK),
                None,
            ),
            Outcome::Saturated => (
                AllocationStatus::STATUS_SATURATED,
                Text::Saturated {
                    names: SaturatedNames {
                        names: v.names(),
                        saturated: &s.saturated,
                    },
                    worst_residual: messages::worst_residual(desired, &s.achieved),
                },
                Some((LogLevel::Warn, "saturated")),
            ),
            Outcome::CurrentLimited => (
                AllocationStatus::STATUS_CURRENT_LIMITED,
                Text::CurrentLimited {
                    total: v.total_current(),
                    budget: v.max_current(),
                    worst_residual: messages::worst_residual(desired, &s.achieved),
                },
                Some((LogLevel::Warn, "current_limited")),
            ),
            Outcome::DeadBand => (
                AllocationStatus::STATUS_DEAD_BAND,
                Text::DeadBand {
                    worst_residual: messages::worst_residual(desired, &s.achieved),
                },
                None,
            ),
            Outcome::Fallback(reason) => (
                AllocationStatus::STATUS_FALLBACK,
                Text::Fallback(*reason),
                Some((LogLevel::Warn, "fallback")),
            ),
            Outcome::Failed(reason) => (
                AllocationStatus::STATUS_FAILED,
                Text::Failed(reason),
                Some((LogLevel::Error, "failed")),
            ),
        };
        let mut out = self.messages.all(v, desired, counts, stamp, code, text);
        out.logs = logs;
        if let Some((level, key)) = log {
            out.logs.push(LogEvent {
                level,
                key,
                throttle: Some(LOG_THROTTLE),
                message: LogText::StatusText,
            });
        }
        out
    }

    fn publish_zero(&mut self, now: Instant, stamp: Time, text: Text<'static>) -> Outputs {
        self.vehicle.command_zero(Outcome::Ok);
        self.last_desired = [0.0; 6];
        self.zero_sent_at = Some(now);
        let code = match self.mode {
            Mode::Watchdog => AllocationStatus::STATUS_WATCHDOG,
            Mode::Idle | Mode::Active => AllocationStatus::STATUS_IDLE,
        };
        let counts = self.counts();
        self.messages
            .all(&self.vehicle, &self.last_desired, counts, stamp, code, text)
    }

    fn watchdog_text(&self, now: Instant, arrived: Instant) -> Text<'static> {
        Text::Watchdog {
            silent_s: now.saturating_duration_since(arrived).as_secs_f64(),
            timeout_s: self.vehicle.settings().wrench_timeout,
        }
    }

    /// Periodic check: trips the watchdog, and repeats the zero command while idle.
    pub fn on_tick(&mut self, now: Instant, stamp: Time) -> Outputs {
        let timeout = self.timeout();
        match self.mode {
            Mode::Active => {
                let Some(input) = self.last_input else {
                    return Outputs::default();
                };
                if now.saturating_duration_since(input.arrived) < timeout {
                    return Outputs::default();
                }
                self.mode = Mode::Watchdog;
                // A new stream may start from any stamp (an autopilot restarted on sim time).
                self.last_stamp = None;
                self.vehicle.reset();
                let text = self.watchdog_text(now, input.arrived);
                let mut out = self.publish_zero(now, stamp, text);
                out.logs.push(LogEvent {
                    level: LogLevel::Warn,
                    key: "watchdog",
                    throttle: None,
                    message: LogText::StatusText,
                });
                out
            }
            Mode::Idle | Mode::Watchdog => {
                let due = self
                    .zero_sent_at
                    .is_none_or(|t| now.saturating_duration_since(t) >= timeout);
                if !due {
                    return Outputs::default();
                }
                let text = match (self.mode, self.last_input) {
                    (Mode::Watchdog, Some(input)) => self.watchdog_text(now, input.arrived),
                    _ => Text::Static(messages::IDLE),
                };
                self.publish_zero(now, stamp, text)
            }
        }
    }

    /// Swaps in a new configuration (a parameter set was accepted) and republishes: the
    /// last valid wrench re-allocated when active, zero thrust otherwise.
    pub fn reconfigure(&mut self, mut vehicle: Vehicle, now: Instant, stamp: Time) -> Outputs {
        let c = vehicle.config();
        self.battery.reconfigure(
            c.supply_voltage,
            c.node.voltage_filter,
            c.node.battery_timeout,
            vehicle.measured_voltages(),
        );
        // The new vehicle is built at supply_voltage; the battery's reading, if any, stands.
        if self.battery.source(now) != VoltageSource::Parameter {
            vehicle.set_voltage(self.battery.voltage());
        }
        // The thrusters are where the old allocator left them: rate limits continue from
        // there (within the limits at the voltage just set).
        vehicle.continue_from(&self.vehicle);
        self.vehicle = vehicle;
        self.generation += 1;
        self.messages.configure(&self.vehicle);
        match (self.mode, self.last_input) {
            (Mode::Active, Some(input)) => {
                let dt = self
                    .last_solve
                    .map(|t| now.saturating_duration_since(t).as_secs_f64());
                self.allocate(input.stamp, input.wrench, dt, now, Logs::default())
            }
            _ => {
                let text = match self.mode {
                    Mode::Watchdog => messages::WATCHDOG_RECONFIGURED,
                    _ => messages::IDLE_RECONFIGURED,
                };
                self.publish_zero(now, stamp, Text::Static(text))
            }
        }
    }

    /// Zero thrust on the way out.
    pub fn shutdown(&mut self, now: Instant, stamp: Time) -> Outputs {
        self.mode = Mode::Idle;
        self.publish_zero(now, stamp, Text::Static(messages::SHUTDOWN))
    }

    /// The 1 Hz diagnostic; resets the per-period counters.
    pub fn diagnostics(&mut self, now: Instant, stamp: Time) -> DiagnosticArray {
        let elapsed = now
            .saturating_duration_since(self.period_start)
            .as_secs_f64();
        let rate = if elapsed > 0.0 {
            self.period_valid as f64 / elapsed
        } else {
            0.0
        };
        let s = self.vehicle.solution();
        let saturated = SaturatedNames {
            names: self.vehicle.names(),
            saturated: &s.saturated,
        };
        let (mut level, mut summary) = self.diagnostic_summary(now, elapsed, saturated);
        // A battery that stopped reporting: its last voltage is still in use, say so.
        if let VoltageSource::Stale { since } = self.battery.source(now) {
            if level == DiagnosticStatus::OK {
                level = DiagnosticStatus::WARN;
                summary = Text::BatteryStale {
                    since_s: since.as_secs_f64(),
                    voltage: self.vehicle.voltage(),
                };
            }
        }
        let watchdog = match self.mode {
            Mode::Idle => "idle",
            Mode::Active => "ok",
            Mode::Watchdog => "tripped",
        };
        let msg = Diagnostic {
            node_name: &self.node_name,
            level,
            summary,
            method: self.vehicle.method(),
            saturated,
            worst_residual: messages::worst_residual(&self.last_desired, &s.achieved),
            input_rate_hz: rate,
            solve_time_us: s.solve_time_us,
            counts: self.counts(),
            publishers: self.publishers,
            watchdog,
            supply_voltage: self.vehicle.voltage(),
            voltage_source: voltage_source_text(&self.battery, now, self.vehicle.voltage_clamped()),
            battery_refused: self.battery.refused,
            total_current: s.total_current,
            max_current: self.vehicle.max_current(),
        }
        .to_msg(stamp);
        self.period_start = now;
        self.period_valid = 0;
        self.period_rejected = 0;
        self.period_stale = 0;
        msg
    }

    fn diagnostic_summary<'a>(
        &'a self,
        now: Instant,
        elapsed: f64,
        saturated: SaturatedNames<'a>,
    ) -> (u8, Text<'a>) {
        let outcome = &self.vehicle.solution().outcome;
        if let Outcome::Failed(reason) = outcome {
            return (DiagnosticStatus::ERROR, Text::Failed(reason));
        }
        if self.publishers > 1 {
            return (
                DiagnosticStatus::WARN,
                Text::Publishers {
                    count: self.publishers,
                },
            );
        }
        if self.mode == Mode::Watchdog {
            let silent_s = self.last_input.as_ref().map_or(0.0, |i| {
                now.saturating_duration_since(i.arrived).as_secs_f64()
            });
            return (DiagnosticStatus::WARN, Text::WatchdogSummary { silent_s });
        }
        if self.period_rejected > 0 {
            return (
                DiagnosticStatus::WARN,
                Text::RejectedSummary {
                    count: self.period_rejected,
                    elapsed_s: elapsed,
                    last_reason: &self.last_reject_reason,
                },
            );
        }
        if self.period_stale > 0 {
            return (
                DiagnosticStatus::WARN,
                Text::StaleSummary {
                    count: self.period_stale,
                    elapsed_s: elapsed,
                },
            );
        }
        match (&self.mode, outcome) {
            (Mode::Idle, _) => (DiagnosticStatus::OK, Text::Static(messages::IDLE)),
            (_, Outcome::Fallback(reason)) => (DiagnosticStatus::WARN, Text::Fallback(*reason)),
            (_, Outcome::Saturated) => (DiagnosticStatus::WARN, Text::SaturatedSummary(saturated)),
            (_, Outcome::CurrentLimited) => (
                DiagnosticStatus::WARN,
                Text::CurrentLimited {
                    total: self.vehicle.total_current(),
                    budget: self.vehicle.max_current(),
                    worst_residual: messages::worst_residual(
                        &self.last_desired,
                        &self.vehicle.solution().achieved,
                    ),
                },
            ),
            _ => (DiagnosticStatus::OK, Text::Static(messages::OK)),
        }
    }
}

/// `stamp` is older than `last` (both ROS times; a zero stamp is never stale).
fn is_stale(stamp: Time, last: Time) -> bool {
    stamp != Time::default() && (stamp.sec, stamp.nanosec) < (last.sec, last.nanosec)
}

#[cfg(test)]
mod order_tests;
#[cfg(test)]
pub(crate) mod tests;

/// Which voltage is in use and why, for `/diagnostics`.
fn voltage_source_text(battery: &Battery, now: Instant, clamped: bool) -> String {
    let mut s = match battery.source(now) {
        VoltageSource::Parameter => "supply_voltage (no battery_state reading yet)".to_string(),
        VoltageSource::Battery => "battery_state (filtered)".to_string(),
        VoltageSource::Stale { since } => format!(
            "battery_state stale for {:.1} s: its last filtered voltage",
            since.as_secs_f64()
        ),
    };
    if let Some((v, why)) = battery.last_refusal {
        let _ =
            std::fmt::Write::write_fmt(&mut s, format_args!("; last refused reading {v} V {why}"));
    }
    if clamped {
        s.push_str("; outside a thrust curve's measured voltages: its nearest table is used");
    }
    s
}
