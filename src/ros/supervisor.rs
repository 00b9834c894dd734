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

use std::time::{Duration, Instant};

use super::core::{Engine, Outcome, Solution};
use super::log::LogLevel;
use super::msgs::{
    AllocationStatus, DiagnosticArray, DiagnosticStatus, Header, KeyValue, ThrustCommand, Time,
    Wrench, WrenchStamped,
};

/// `hardware_id` of the diagnostic status.
pub const HARDWARE_ID: &str = "rov_thrust_allocator";

/// Minimum time between two console/rosout lines of the same kind.
pub const LOG_THROTTLE: Duration = Duration::from_secs(2);

/// A log line the node should emit; `throttle` lines share a rate limit per `key`.
#[derive(Clone, Debug, PartialEq)]
pub struct LogEvent {
    pub level: LogLevel,
    pub key: &'static str,
    pub throttle: Option<Duration>,
    pub message: String,
}

/// What to publish after an event.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outputs {
    pub command: Option<ThrustCommand>,
    pub status: Option<AllocationStatus>,
    pub achieved: Option<WrenchStamped>,
    pub logs: Vec<LogEvent>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Idle,
    Active,
    Watchdog,
}

/// The node's state machine.
pub struct Supervisor {
    engine: Engine,
    node_name: String,
    mode: Mode,
    /// Last valid wrench and when it arrived.
    last_input: Option<(WrenchStamped, Instant)>,
    /// When the allocator last ran (the origin of dt).
    last_solve: Option<Instant>,
    /// The standing output and the wrench it was computed for.
    last_solution: Solution,
    last_desired: [f64; 6],
    /// When zero thrust was last published in Idle/Watchdog.
    zero_sent_at: Option<Instant>,
    rejected: u64,
    skipped: u64,
    period_start: Instant,
    period_valid: u64,
    period_rejected: u64,
    last_reject_reason: String,
}

fn vector_names() -> [&'static str; 6] {
    [
        "force.x", "force.y", "force.z", "torque.x", "torque.y", "torque.z",
    ]
}

impl Supervisor {
    /// Starts in Idle and returns the start-up zero command.
    pub fn new(
        engine: Engine,
        node_name: &str,
        now: Instant,
        stamp: Time,
    ) -> (Supervisor, Outputs) {
        let zero = engine.zero(Outcome::Ok);
        let mut s = Supervisor {
            engine,
            node_name: node_name.to_string(),
            mode: Mode::Idle,
            last_input: None,
            last_solve: None,
            last_solution: zero,
            last_desired: [0.0; 6],
            zero_sent_at: None,
            rejected: 0,
            skipped: 0,
            period_start: now,
            period_valid: 0,
            period_rejected: 0,
            last_reject_reason: String::new(),
        };
        let out = s.publish_zero(
            now,
            stamp,
            "idle: no wrench received yet; zero thrust commanded".into(),
        );
        (s, out)
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    pub fn rejected_count(&self) -> u64 {
        self.rejected
    }

    pub fn skipped_count(&self) -> u64 {
        self.skipped
    }

    fn timeout(&self) -> Duration {
        Duration::try_from_secs_f64(self.engine.settings().wrench_timeout).unwrap_or(Duration::MAX)
    }

    fn header(&self, stamp: Time) -> Header {
        Header {
            stamp,
            frame_id: self.engine.settings().body_frame.clone(),
        }
    }

    /// Why `msg` must not be allocated, if it must not.
    fn screen(&self, msg: &WrenchStamped) -> Result<[f64; 6], String> {
        let w = msg.wrench.to_array();
        if let Some(i) = w.iter().position(|v| !v.is_finite()) {
            return Err(format!(
                "{} is {}, not a finite number",
                vector_names()[i],
                w[i]
            ));
        }
        let body = &self.engine.settings().body_frame;
        let frame = &msg.header.frame_id;
        if !frame.is_empty() && frame != body {
            return Err(format!(
                "frame_id '{frame}' is not the body frame '{body}' (parameter body_frame)"
            ));
        }
        Ok(w)
    }

    /// A wrench arrived; `superseded` newer-than-processed ones were dropped before it.
    pub fn on_wrench(&mut self, msg: &WrenchStamped, superseded: u64, now: Instant) -> Outputs {
        self.skipped += superseded;
        let w = match self.screen(msg) {
            Ok(w) => w,
            Err(reason) => return self.reject(msg.header.stamp, reason),
        };
        let mut logs = Vec::new();
        let dt = match self.mode {
            Mode::Active => self
                .last_solve
                .map(|t| now.saturating_duration_since(t).as_secs_f64()),
            Mode::Idle | Mode::Watchdog => {
                if self.mode == Mode::Watchdog {
                    logs.push(LogEvent {
                        level: LogLevel::Info,
                        key: "resumed",
                        throttle: None,
                        message: "valid wrenches resumed; watchdog cleared".into(),
                    });
                }
                // The thrusters were commanded to zero: rate limits start from there, over
                // the time since that zero command went out.
                self.engine.reset();
                self.zero_sent_at
                    .map(|t| now.saturating_duration_since(t).as_secs_f64())
            }
        };
        self.mode = Mode::Active;
        self.last_input = Some((msg.clone(), now));
        self.period_valid += 1;
        let mut out = self.allocate(msg.header.stamp, w, dt, now);
        logs.append(&mut out.logs);
        out.logs = logs;
        out
    }

    /// An undecodable sample counts as a rejected wrench.
    pub fn on_undecodable(&mut self, reason: &str, stamp: Time) -> Outputs {
        self.reject(stamp, format!("undecodable message ({reason})"))
    }

    fn reject(&mut self, stamp: Time, reason: String) -> Outputs {
        self.rejected += 1;
        self.period_rejected += 1;
        let text = format!("rejected wrench: {reason}; previous command stands");
        self.last_reject_reason = reason;
        let status = self.status_msg(stamp, AllocationStatus::STATUS_REJECTED_INPUT, text.clone());
        Outputs {
            command: None,
            status: Some(status),
            achieved: None,
            logs: vec![LogEvent {
                level: LogLevel::Warn,
                key: "rejected",
                throttle: Some(LOG_THROTTLE),
                message: format!("{text} ({} rejected so far)", self.rejected),
            }],
        }
    }

    fn allocate(&mut self, stamp: Time, w: [f64; 6], dt: Option<f64>, now: Instant) -> Outputs {
        let solution = self.engine.solve(&w, dt);
        self.last_solve = Some(now);
        self.last_desired = w;
        self.last_solution = solution;
        let (code, text, log) = self.describe_outcome();
        let mut out = self.outputs(stamp, code, text);
        out.logs.extend(log);
        out
    }

    /// Status code, text and optional log line for the standing solution.
    fn describe_outcome(&self) -> (u8, String, Option<LogEvent>) {
        // Everything but OK is also logged, throttled, under its own key.
        let logged = |code: u8, level: LogLevel, key: &'static str, text: String| {
            let log = LogEvent {
                level,
                key,
                throttle: Some(LOG_THROTTLE),
                message: text.clone(),
            };
            (code, text, Some(log))
        };
        // A commanded DOF that the vehicle does not control is unallocated, not ok.
        let uncontrolled: Vec<&str> = self
            .engine
            .unconfigured_dofs()
            .iter()
            .filter(|d| self.last_desired[d.index()] != 0.0)
            .map(|d| d.name())
            .collect();
        match &self.last_solution.outcome {
            Outcome::Ok if !uncontrolled.is_empty() => logged(
                AllocationStatus::STATUS_SATURATED,
                LogLevel::Warn,
                "uncontrolled",
                format!(
                    "unallocated: {} not controlled by this vehicle (see unallocated); the controlled DOFs are met",
                    uncontrolled.join(", ")
                ),
            ),
            Outcome::Ok => (AllocationStatus::STATUS_OK, "ok".into(), None),
            Outcome::Saturated => logged(
                AllocationStatus::STATUS_SATURATED,
                LogLevel::Warn,
                "saturated",
                format!(
                    "saturated: {} at a limit; worst unallocated {:.3} (N or N·m)",
                    self.saturated_names(),
                    self.worst_residual()
                ),
            ),
            Outcome::Fallback(reason) => logged(
                AllocationStatus::STATUS_FALLBACK,
                LogLevel::Warn,
                "fallback",
                format!("fallback: {reason}"),
            ),
            Outcome::Failed(reason) => logged(
                AllocationStatus::STATUS_FALLBACK,
                LogLevel::Error,
                "failed",
                format!("allocation failed: {reason}; zero thrust commanded"),
            ),
        }
    }

    fn saturated_names(&self) -> String {
        let names: Vec<&str> = self
            .engine
            .names()
            .iter()
            .zip(&self.last_solution.saturated)
            .filter(|(_, s)| **s)
            .map(|(n, _)| n.as_str())
            .collect();
        if names.is_empty() {
            "none".into()
        } else {
            names.join(", ")
        }
    }

    /// Largest |desired − achieved| over all six DOFs (a commanded DOF the vehicle does not
    /// control counts), N or N·m.
    fn worst_residual(&self) -> f64 {
        self.last_desired
            .iter()
            .zip(&self.last_solution.achieved)
            .map(|(d, a)| (d - a).abs())
            .fold(0.0, f64::max)
    }

    fn status_msg(&self, stamp: Time, code: u8, text: String) -> AllocationStatus {
        let s = &self.last_solution;
        let desired = self.last_desired;
        let unallocated: Vec<f64> = desired
            .iter()
            .zip(&s.achieved)
            .map(|(d, a)| d - a)
            .collect();
        let mut u = [0.0; 6];
        u.copy_from_slice(&unallocated);
        AllocationStatus {
            header: self.header(stamp),
            method: self.engine.method().to_string(),
            method_used: s.method_used.to_string(),
            desired: Wrench::from_array(&desired),
            achieved: Wrench::from_array(&s.achieved),
            unallocated: Wrench::from_array(&u),
            name: self.engine.names().to_vec(),
            saturated: s.saturated.clone(),
            enabled: self.engine.enabled().to_vec(),
            status: code,
            status_text: text,
            solve_time_us: s.solve_time_us,
            iterations: s.iterations,
            rejected_count: self.rejected,
            skipped_count: self.skipped,
            uncontrollable_dofs: self.engine.uncontrollable_dofs().to_vec(),
        }
    }

    /// Command, status and achieved wrench for the standing solution.
    fn outputs(&self, stamp: Time, code: u8, text: String) -> Outputs {
        let s = &self.last_solution;
        let command = ThrustCommand {
            header: self.header(stamp),
            name: self.engine.names().to_vec(),
            thrust: s.thrust.clone(),
            command: s.command.clone(),
            command_unit: self.engine.command_units().to_vec(),
            saturated: s.saturated.clone(),
        };
        let achieved = WrenchStamped {
            header: self.header(stamp),
            wrench: Wrench::from_array(&s.achieved),
        };
        Outputs {
            command: Some(command),
            status: Some(self.status_msg(stamp, code, text)),
            achieved: Some(achieved),
            logs: Vec::new(),
        }
    }

    fn publish_zero(&mut self, now: Instant, stamp: Time, text: String) -> Outputs {
        self.last_solution = self.engine.zero(Outcome::Ok);
        self.last_desired = [0.0; 6];
        self.zero_sent_at = Some(now);
        let code = match self.mode {
            Mode::Watchdog => AllocationStatus::STATUS_WATCHDOG,
            Mode::Idle | Mode::Active => AllocationStatus::STATUS_IDLE,
        };
        self.outputs(stamp, code, text)
    }

    /// Periodic check: trips the watchdog, and repeats the zero command while idle.
    pub fn on_tick(&mut self, now: Instant, stamp: Time) -> Outputs {
        let timeout = self.timeout();
        match self.mode {
            Mode::Active => {
                let Some((_, arrived)) = &self.last_input else {
                    return Outputs::default();
                };
                let silent = now.saturating_duration_since(*arrived);
                if silent < timeout {
                    return Outputs::default();
                }
                self.mode = Mode::Watchdog;
                self.engine.reset();
                let text = format!(
                    "watchdog: no valid wrench for {:.3} s (wrench_timeout {} s); zero thrust commanded",
                    silent.as_secs_f64(),
                    self.engine.settings().wrench_timeout
                );
                let mut out = self.publish_zero(now, stamp, text.clone());
                out.logs.push(LogEvent {
                    level: LogLevel::Warn,
                    key: "watchdog",
                    throttle: None,
                    message: text,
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
                let text = match (self.mode, &self.last_input) {
                    (Mode::Watchdog, Some((_, arrived))) => format!(
                        "watchdog: no valid wrench for {:.3} s (wrench_timeout {} s); zero thrust commanded",
                        now.saturating_duration_since(*arrived).as_secs_f64(),
                        self.engine.settings().wrench_timeout
                    ),
                    _ => "idle: no wrench received yet; zero thrust commanded".to_string(),
                };
                self.publish_zero(now, stamp, text)
            }
        }
    }

    /// Swaps in a new configuration (a parameter set was accepted) and republishes: the
    /// last valid wrench re-allocated when active, zero thrust otherwise.
    pub fn reconfigure(&mut self, mut engine: Engine, now: Instant, stamp: Time) -> Outputs {
        // The thrusters are where the old allocator left them: rate limits continue from there.
        engine.continue_from(&self.engine);
        self.engine = engine;
        match (self.mode, self.last_input.clone()) {
            (Mode::Active, Some((msg, _))) => {
                let dt = self
                    .last_solve
                    .map(|t| now.saturating_duration_since(t).as_secs_f64());
                self.allocate(msg.header.stamp, msg.wrench.to_array(), dt, now)
            }
            _ => {
                let text = match self.mode {
                    Mode::Watchdog => "watchdog: configuration changed; zero thrust commanded",
                    _ => "idle: configuration changed; zero thrust commanded",
                };
                self.publish_zero(now, stamp, text.into())
            }
        }
    }

    /// Zero thrust on the way out.
    pub fn shutdown(&mut self, now: Instant, stamp: Time) -> Outputs {
        self.mode = Mode::Idle;
        self.publish_zero(now, stamp, "shutting down: zero thrust commanded".into())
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
        let (level, message) = self.diagnostic_summary(now, elapsed);
        let watchdog = match self.mode {
            Mode::Idle => "idle",
            Mode::Active => "ok",
            Mode::Watchdog => "tripped",
        };
        let kv = |k: &str, v: String| KeyValue {
            key: k.to_string(),
            value: v,
        };
        let values = vec![
            kv("method", self.engine.method().to_string()),
            kv("saturated", self.saturated_names()),
            kv("worst_residual", format!("{:.6}", self.worst_residual())),
            kv("input_rate_hz", format!("{rate:.3}")),
            kv(
                "solve_time_us",
                format!("{:.3}", self.last_solution.solve_time_us),
            ),
            kv("rejected_count", self.rejected.to_string()),
            kv("skipped_count", self.skipped.to_string()),
            kv("watchdog", watchdog.to_string()),
        ];
        self.period_start = now;
        self.period_valid = 0;
        self.period_rejected = 0;
        DiagnosticArray {
            header: Header {
                stamp,
                frame_id: String::new(),
            },
            status: vec![DiagnosticStatus {
                level,
                name: format!("{}: allocation", self.node_name),
                message,
                hardware_id: HARDWARE_ID.to_string(),
                values,
            }],
        }
    }

    fn diagnostic_summary(&self, now: Instant, elapsed: f64) -> (u8, String) {
        if let Outcome::Failed(reason) = &self.last_solution.outcome {
            return (
                DiagnosticStatus::ERROR,
                format!("allocation failed: {reason}; zero thrust commanded"),
            );
        }
        if self.mode == Mode::Watchdog {
            let silent = self.last_input.as_ref().map_or(0.0, |(_, t)| {
                now.saturating_duration_since(*t).as_secs_f64()
            });
            return (
                DiagnosticStatus::WARN,
                format!("watchdog: no valid wrench for {silent:.1} s; zero thrust commanded"),
            );
        }
        if self.period_rejected > 0 {
            return (
                DiagnosticStatus::WARN,
                format!(
                    "rejected {} wrench(es) in the last {elapsed:.1} s: {}",
                    self.period_rejected, self.last_reject_reason
                ),
            );
        }
        match (&self.mode, &self.last_solution.outcome) {
            (Mode::Idle, _) => (
                DiagnosticStatus::OK,
                "idle: no wrench received yet; zero thrust commanded".into(),
            ),
            (_, Outcome::Fallback(reason)) => {
                (DiagnosticStatus::WARN, format!("fallback: {reason}"))
            }
            (_, Outcome::Saturated) => (
                DiagnosticStatus::WARN,
                format!("saturated: {} at a limit", self.saturated_names()),
            ),
            _ => (DiagnosticStatus::OK, "ok".into()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::parse_params_yaml;
    use crate::ros::msgs::Vector3;

    /// Ukwial's horizontal subsystem (Garus, example 1) as effectiveness columns plus one
    /// vertical thruster; limits ±200 N so the paper's wrench is feasible.
    const UKWIAL: &str = r#"
/**:
  ros__parameters:
    method: pseudoinverse
    dofs: [surge, sway, heave, yaw]
    thruster_names: [hfl, hfr, hrl, hrr, vert]
    wrench_timeout: 0.5
    thrusters:
      hfl: {effectiveness: [0.875, 0.485, 0.0, 0.0, 0.0, 0.332], min_thrust: -200.0, max_thrust: 200.0}
      hfr: {effectiveness: [0.875, -0.485, 0.0, 0.0, 0.0, -0.332], min_thrust: -200.0, max_thrust: 200.0}
      hrl: {effectiveness: [-0.875, 0.485, 0.0, 0.0, 0.0, -0.332], min_thrust: -200.0, max_thrust: 200.0}
      hrr: {effectiveness: [-0.875, -0.485, 0.0, 0.0, 0.0, 0.332], min_thrust: -200.0, max_thrust: 200.0}
      vert: {effectiveness: [0.0, 0.0, 1.0, 0.0, 0.0, 0.0], min_thrust: -100.0, max_thrust: 100.0}
"#;

    const TOL_N: f64 = 1e-3;

    fn engine(extra: &[(&str, crate::params::ParamValue)]) -> Engine {
        let mut map = parse_params_yaml(UKWIAL, "thrust_allocator", "/").unwrap();
        for (k, v) in extra {
            map.insert(k.to_string(), v.clone());
        }
        match Engine::build(&map) {
            Ok(e) => e,
            Err(e) => panic!("test config invalid: {e}"),
        }
    }

    fn wrench(stamp_sec: i32, fx: f64, fy: f64, tz: f64, frame: &str) -> WrenchStamped {
        WrenchStamped {
            header: Header {
                stamp: Time {
                    sec: stamp_sec,
                    nanosec: 7,
                },
                frame_id: frame.into(),
            },
            wrench: Wrench {
                force: Vector3 {
                    x: fx,
                    y: fy,
                    z: 0.0,
                },
                torque: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: tz,
                },
            },
        }
    }

    fn start() -> (Supervisor, Outputs, Instant) {
        let t0 = Instant::now();
        let (s, out) = Supervisor::new(engine(&[]), "alloc", t0, Time { sec: 1, nanosec: 0 });
        (s, out, t0)
    }

    fn ms(t0: Instant, ms: u64) -> Instant {
        t0 + Duration::from_millis(ms)
    }

    #[test]
    fn start_up_commands_zero_thrust_with_status_idle() {
        let (s, out, _) = start();
        assert_eq!(s.mode(), Mode::Idle);
        let cmd = out.command.unwrap();
        assert_eq!(cmd.thrust, vec![0.0; 5]);
        assert_eq!(cmd.name, vec!["hfl", "hfr", "hrl", "hrr", "vert"]);
        assert_eq!(cmd.command_unit, vec!["N"; 5]);
        assert_eq!(out.status.unwrap().status, AllocationStatus::STATUS_IDLE);
    }

    #[test]
    fn paper_wrench_is_allocated_and_stamp_copied() {
        let (mut s, _, t0) = start();
        let out = s.on_wrench(&wrench(42, 300.0, -50.0, 10.0, "base_link"), 0, ms(t0, 10));
        let cmd = out.command.unwrap();
        assert_eq!(
            cmd.header.stamp,
            Time {
                sec: 42,
                nanosec: 7
            }
        );
        assert_eq!(cmd.header.frame_id, "base_link");
        let expected = [67.471, 103.957, -119.018, -52.411, 0.0];
        for (got, want) in cmd.thrust.iter().zip(expected) {
            assert!(
                (got - want).abs() < TOL_N,
                "thrust {:?} != {expected:?}",
                cmd.thrust
            );
        }
        let status = out.status.unwrap();
        assert_eq!(
            status.status,
            AllocationStatus::STATUS_OK,
            "{}",
            status.status_text
        );
        assert!((status.achieved.force.x - 300.0).abs() < 1e-6);
        assert_eq!(
            out.achieved.unwrap().header.stamp,
            Time {
                sec: 42,
                nanosec: 7
            }
        );
        assert_eq!(s.mode(), Mode::Active);
    }

    #[test]
    fn empty_frame_id_counts_as_body_frame() {
        let (mut s, _, t0) = start();
        assert!(s
            .on_wrench(&wrench(1, 10.0, 0.0, 0.0, ""), 0, ms(t0, 1))
            .command
            .is_some());
    }

    #[test]
    fn saturation_is_reported_and_limits_hold() {
        let (mut s, _, t0) = start();
        let out = s.on_wrench(&wrench(1, 5000.0, 0.0, 0.0, "base_link"), 0, ms(t0, 1));
        let cmd = out.command.unwrap();
        assert!(
            cmd.thrust.iter().all(|f| f.abs() <= 200.0),
            "{:?}",
            cmd.thrust
        );
        assert!(cmd.saturated.iter().any(|s| *s));
        let status = out.status.unwrap();
        assert_eq!(status.status, AllocationStatus::STATUS_SATURATED);
        assert!(status.unallocated.force.x > 0.0);
        assert!(out.logs.iter().any(|l| l.key == "saturated"));
    }

    #[test]
    fn non_finite_wrench_is_rejected_and_previous_command_stands() {
        let (mut s, _, t0) = start();
        s.on_wrench(&wrench(1, 300.0, -50.0, 10.0, "base_link"), 0, ms(t0, 1));
        let out = s.on_wrench(&wrench(2, f64::NAN, 0.0, 0.0, "base_link"), 0, ms(t0, 2));
        assert!(
            out.command.is_none(),
            "no new command for a rejected wrench"
        );
        let status = out.status.unwrap();
        assert_eq!(status.status, AllocationStatus::STATUS_REJECTED_INPUT);
        assert!(
            status.status_text.contains("force.x is NaN"),
            "{}",
            status.status_text
        );
        assert_eq!(status.rejected_count, 1);
        assert!(
            (status.desired.force.x - 300.0).abs() < 1e-9,
            "status describes the standing command"
        );
        assert_eq!(s.mode(), Mode::Active);
    }

    #[test]
    fn wrong_frame_is_rejected_with_both_frames_named() {
        let (mut s, _, t0) = start();
        let out = s.on_wrench(&wrench(2, 1.0, 0.0, 0.0, "odom"), 0, ms(t0, 2));
        let status = out.status.unwrap();
        assert_eq!(status.status, AllocationStatus::STATUS_REJECTED_INPUT);
        assert!(
            status.status_text.contains("'odom'") && status.status_text.contains("'base_link'")
        );
        assert_eq!(
            s.mode(),
            Mode::Idle,
            "a rejected wrench does not start allocation"
        );
    }

    #[test]
    fn rejected_wrenches_do_not_feed_the_watchdog() {
        let (mut s, _, t0) = start();
        s.on_wrench(&wrench(1, 300.0, 0.0, 0.0, "base_link"), 0, ms(t0, 0));
        s.on_wrench(
            &wrench(2, f64::INFINITY, 0.0, 0.0, "base_link"),
            0,
            ms(t0, 400),
        );
        let out = s.on_tick(ms(t0, 501), Time::default());
        assert_eq!(s.mode(), Mode::Watchdog);
        assert_eq!(
            out.status.unwrap().status,
            AllocationStatus::STATUS_WATCHDOG
        );
    }

    #[test]
    fn watchdog_zeroes_then_repeats_each_timeout_then_clears() {
        let (mut s, _, t0) = start();
        s.on_wrench(&wrench(1, 300.0, -50.0, 10.0, "base_link"), 0, ms(t0, 0));
        assert_eq!(s.on_tick(ms(t0, 499), Time::default()), Outputs::default());
        let out = s.on_tick(ms(t0, 500), Time { sec: 9, nanosec: 0 });
        let cmd = out.command.unwrap();
        assert_eq!(cmd.thrust, vec![0.0; 5]);
        assert_eq!(cmd.header.stamp, Time { sec: 9, nanosec: 0 });
        assert!(out
            .logs
            .iter()
            .any(|l| l.key == "watchdog" && l.level == LogLevel::Warn));
        assert_eq!(s.on_tick(ms(t0, 900), Time::default()), Outputs::default());
        let again = s.on_tick(ms(t0, 1000), Time::default());
        assert_eq!(
            again.status.unwrap().status,
            AllocationStatus::STATUS_WATCHDOG
        );
        let diag = s.diagnostics(ms(t0, 1000), Time::default());
        assert_eq!(diag.status[0].level, DiagnosticStatus::WARN);
        let back = s.on_wrench(&wrench(3, 300.0, -50.0, 10.0, "base_link"), 0, ms(t0, 1100));
        assert_eq!(back.status.unwrap().status, AllocationStatus::STATUS_OK);
        assert!(back.logs.iter().any(|l| l.key == "resumed"));
        assert_eq!(s.mode(), Mode::Active);
    }

    #[test]
    fn idle_zero_is_repeated_for_late_joiners() {
        let (mut s, _, t0) = start();
        assert!(s.on_tick(ms(t0, 100), Time::default()).command.is_none());
        let out = s.on_tick(ms(t0, 500), Time::default());
        assert_eq!(out.status.unwrap().status, AllocationStatus::STATUS_IDLE);
    }

    #[test]
    fn skipped_wrenches_are_counted() {
        let (mut s, _, t0) = start();
        let out = s.on_wrench(&wrench(1, 1.0, 0.0, 0.0, "base_link"), 3, ms(t0, 1));
        assert_eq!(out.status.unwrap().skipped_count, 3);
        assert_eq!(s.skipped_count(), 3);
    }

    #[test]
    fn reconfigure_reallocates_the_last_wrench_with_a_disabled_thruster() {
        let (mut s, _, t0) = start();
        s.on_wrench(&wrench(5, 300.0, -50.0, 10.0, "base_link"), 0, ms(t0, 1));
        let disabled = engine(&[(
            "thrusters.hrr.enabled",
            crate::params::ParamValue::Bool(false),
        )]);
        let out = s.reconfigure(disabled, ms(t0, 2), Time::default());
        let cmd = out.command.unwrap();
        assert_eq!(cmd.header.stamp, Time { sec: 5, nanosec: 7 });
        assert_eq!(cmd.thrust[3], 0.0);
        let status = out.status.unwrap();
        assert_eq!(status.enabled, vec![true, true, true, false, true]);
        assert!(
            (status.achieved.force.x - 300.0).abs() < 1e-6,
            "{}",
            status.status_text
        );
        assert!((status.achieved.torque.z - 10.0).abs() < 1e-6);
    }

    #[test]
    fn a_fault_that_loses_a_dof_is_accepted_live_but_not_at_start_up() {
        let mut map = parse_params_yaml(UKWIAL, "thrust_allocator", "/").unwrap();
        map.insert(
            "thrusters.vert.enabled".into(),
            crate::params::ParamValue::Bool(false),
        );
        assert!(
            Engine::build(&map).is_err(),
            "a params file that cannot produce heave is refused"
        );
        let engine = match Engine::rebuild(&map) {
            Ok(e) => e,
            Err(e) => panic!("disabling vert at run time refused: {e}"),
        };
        assert_eq!(engine.uncontrollable_dofs(), ["heave"]);
        let (mut s, _, t0) = start();
        s.on_wrench(&wrench(1, 300.0, -50.0, 10.0, "base_link"), 0, ms(t0, 1));
        let out = s.reconfigure(engine, ms(t0, 2), Time::default());
        let status = out.status.unwrap();
        assert_eq!(status.uncontrollable_dofs, ["heave"]);
        assert_eq!(out.command.unwrap().thrust[4], 0.0);
        // Other refusals still hold: an invalid value is refused even with a fault.
        map.insert(
            "method".into(),
            crate::params::ParamValue::String("nonsense".into()),
        );
        assert!(Engine::rebuild(&map)
            .err()
            .is_some_and(|e| e.contains("method")));
    }

    #[test]
    fn safety_check_refuses_non_finite_out_of_limit_and_disabled_thrust() {
        let e = engine(&[(
            "thrusters.hrr.enabled",
            crate::params::ParamValue::Bool(false),
        )]);
        let ok = e.zero(Outcome::Ok);
        assert_eq!(e.check(&ok), Ok(()));
        let with = |i: usize, f: f64| {
            let mut s = ok.clone();
            s.thrust[i] = f;
            e.check(&s)
        };
        assert!(with(0, f64::NAN).unwrap_err().contains("hfl"));
        assert!(with(1, 200.0 + 1e-6).unwrap_err().contains("outside"));
        assert!(with(3, 1.0).unwrap_err().contains("disabled"));
        assert_eq!(with(2, -200.0), Ok(()));
        let mut short = ok.clone();
        short.thrust.pop();
        assert!(e.check(&short).is_err());
    }

    #[test]
    fn diagnostics_carry_the_documented_keys() {
        let (mut s, _, t0) = start();
        s.on_wrench(&wrench(1, 1.0, 0.0, 0.0, "base_link"), 0, ms(t0, 500));
        let d = s.diagnostics(ms(t0, 1000), Time::default());
        let st = &d.status[0];
        assert_eq!(st.name, "alloc: allocation");
        assert_eq!(st.hardware_id, HARDWARE_ID);
        assert_eq!(st.level, DiagnosticStatus::OK, "{}", st.message);
        let keys: Vec<&str> = st.values.iter().map(|kv| kv.key.as_str()).collect();
        assert_eq!(
            keys,
            [
                "method",
                "saturated",
                "worst_residual",
                "input_rate_hz",
                "solve_time_us",
                "rejected_count",
                "skipped_count",
                "watchdog"
            ]
        );
        assert_eq!(st.values[3].value, "1.000");
    }

    #[test]
    fn shutdown_commands_zero() {
        let (mut s, _, t0) = start();
        s.on_wrench(&wrench(1, 300.0, 0.0, 0.0, "base_link"), 0, ms(t0, 1));
        let out = s.shutdown(ms(t0, 2), Time::default());
        assert_eq!(out.command.unwrap().thrust, vec![0.0; 5]);
        assert!(out.status.unwrap().status_text.contains("shutting down"));
    }

    fn rate_limited(rate: f64) -> Vec<(String, crate::params::ParamValue)> {
        ["hfl", "hfr", "hrl", "hrr", "vert"]
            .iter()
            .map(|n| {
                (
                    format!("thrusters.{n}.max_rate"),
                    crate::params::ParamValue::Double(rate),
                )
            })
            .collect()
    }

    fn engine_with(extra: &[(String, crate::params::ParamValue)]) -> Engine {
        let refs: Vec<(&str, crate::params::ParamValue)> =
            extra.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
        engine(&refs)
    }

    #[test]
    fn a_commanded_dof_the_vehicle_does_not_control_is_reported_not_ok() {
        let (mut s, _, t0) = start();
        let mut w = wrench(3, 300.0, -50.0, 10.0, "");
        w.wrench.torque.x = 50.0; // roll: ukwial has no roll row
        let status = s.on_wrench(&w, 0, ms(t0, 1)).status.unwrap();
        assert_eq!(
            status.status,
            AllocationStatus::STATUS_SATURATED,
            "{}",
            status.status_text
        );
        assert!(
            status.status_text.contains("roll not controlled"),
            "{}",
            status.status_text
        );
        assert!((status.unallocated.torque.x - 50.0).abs() < 1e-9);
        assert!(
            (status.achieved.force.x - 300.0).abs() < 1e-6,
            "the controlled DOFs are still met"
        );
    }

    #[test]
    fn the_first_wrench_after_start_up_is_rate_limited_from_zero() {
        let t0 = Instant::now();
        let (mut s, _) = Supervisor::new(
            engine_with(&rate_limited(100.0)),
            "alloc",
            t0,
            Time::default(),
        );
        // 100 ms after the start-up zero command, at 100 N/s: at most 10 N per thruster.
        let cmd = s
            .on_wrench(&wrench(2, 300.0, -50.0, 10.0, ""), 0, ms(t0, 100))
            .command
            .unwrap();
        assert!(
            cmd.thrust.iter().all(|f| f.abs() <= 10.0 + 1e-9),
            "{:?}",
            cmd.thrust
        );
        assert!(cmd.thrust.iter().any(|f| f.abs() > 9.0), "{:?}", cmd.thrust);
    }

    #[test]
    fn a_parameter_change_continues_from_the_standing_thrust() {
        let t0 = Instant::now();
        let (mut s, _) = Supervisor::new(
            engine_with(&rate_limited(1000.0)),
            "alloc",
            t0,
            Time::default(),
        );
        // Ramp up to the paper's wrench (≤ 119 N needs 0.12 s at 1000 N/s).
        let mut last = Vec::new();
        for i in 1..=40 {
            last = s
                .on_wrench(&wrench(2, 300.0, -50.0, 10.0, ""), 0, ms(t0, 10 * i))
                .command
                .unwrap()
                .thrust;
        }
        assert!((last[0] - 67.471).abs() < 1e-2, "{last:?}");
        // Switch method 10 ms later: the new allocator may move each thruster by 10 N at most.
        let mut next = rate_limited(1000.0);
        next.push((
            "method".into(),
            crate::params::ParamValue::String("wls".into()),
        ));
        let cmd = s
            .reconfigure(engine_with(&next), ms(t0, 410), Time::default())
            .command
            .unwrap();
        for (a, b) in cmd.thrust.iter().zip(&last) {
            assert!(
                (a - b).abs() <= 10.0 + 1e-6,
                "{:?} after {last:?}",
                cmd.thrust
            );
        }
        assert!(
            (cmd.thrust[0] - 67.471).abs() < 1e-2,
            "it keeps the standing thrust: {:?}",
            cmd.thrust
        );
    }
}
