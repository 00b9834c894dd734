//! The supervisor with synthetic time: every rule of `supervisor`, one test each.

use super::*;
use crate::config::Config;
use crate::params::parse_params_yaml;
use crate::ros::msgs::{Header, Vector3, Wrench};
use crate::ros::pacer::Pacer;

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

pub(super) fn vehicle(extra: &[(&str, crate::params::ParamValue)]) -> Vehicle {
    let mut map = parse_params_yaml(UKWIAL, "thrust_allocator", "/").unwrap();
    for (k, v) in extra {
        map.insert(k.to_string(), v.clone());
    }
    match Config::from_params(&map).and_then(Vehicle::new) {
        Ok(e) => e,
        Err(e) => panic!("test config invalid: {e}"),
    }
}

pub(super) fn wrench(stamp_sec: i32, fx: f64, fy: f64, tz: f64, frame: &str) -> WrenchStamped {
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

pub(super) fn start() -> (Supervisor, Outputs, Instant) {
    let t0 = Instant::now();
    let (s, out) = Supervisor::new(vehicle(&[]), "alloc", t0, Time { sec: 1, nanosec: 0 });
    (s, out, t0)
}

pub(super) fn ms(t0: Instant, ms: u64) -> Instant {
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
    assert!(status.status_text.contains("'odom'") && status.status_text.contains("'base_link'"));
    assert_eq!(
        s.mode(),
        Mode::Idle,
        "a rejected wrench does not start allocation"
    );
}

#[test]
fn a_sample_from_a_writer_of_another_type_is_rejected_counted_and_logged_throttled() {
    let (mut s, _, t0) = start();
    s.on_wrench(&wrench(1, 300.0, -50.0, 10.0, "base_link"), 0, ms(t0, 1));
    let reason = "from a writer of type geometry_msgs::msg::dds_::PoseStamped_, not \
                  geometry_msgs::msg::dds_::WrenchStamped_";
    for n in 1..=2 {
        let out = s.on_wrong_writer(reason, Time { sec: 2, nanosec: 0 });
        assert!(out.command.is_none(), "no new command for a refused sample");
        let status = out.status.as_ref().unwrap();
        assert_eq!(status.status, AllocationStatus::STATUS_REJECTED_INPUT);
        assert_eq!(
            status.status_text,
            format!("rejected wrench: not a wrench: {reason}; previous command stands")
        );
        assert_eq!(status.rejected_count, n);
        assert!(
            (status.desired.force.x - 300.0).abs() < 1e-9,
            "status describes the standing command"
        );
        let logs: Vec<_> = out.logs.iter().collect();
        assert_eq!(logs.len(), 1);
        assert_eq!(logs[0].level, LogLevel::Warn);
        assert_eq!(logs[0].key, "rejected");
        assert_eq!(logs[0].throttle, Some(LOG_THROTTLE));
        assert_eq!(
            out.log_text(logs[0]),
            format!("{} ({n} rejected so far)", status.status_text)
        );
    }
    assert_eq!(s.mode(), Mode::Active);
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
fn an_undecodable_sample_still_counts_the_wrenches_it_superseded() {
    let (mut s, _, t0) = start();
    let out = s.on_sample(
        Sample::Undecodable("truncated".into()),
        4,
        ms(t0, 1),
        Time::default,
    );
    let status = out.status.unwrap();
    assert_eq!(status.skipped_count, 4);
    assert_eq!(status.rejected_count, 1);
}

#[test]
fn reconfigure_reallocates_the_last_wrench_with_a_disabled_thruster() {
    let (mut s, _, t0) = start();
    s.on_wrench(&wrench(5, 300.0, -50.0, 10.0, "base_link"), 0, ms(t0, 1));
    let disabled = vehicle(&[(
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
        Config::from_params(&map).and_then(Vehicle::new).is_err(),
        "a params file that cannot produce heave is refused"
    );
    let faulty = match Vehicle::rebuild(&map) {
        Ok(e) => e,
        Err(e) => panic!("disabling vert at run time refused: {e}"),
    };
    assert_eq!(faulty.uncontrollable_dofs(), ["heave"]);
    let (mut s, _, t0) = start();
    s.on_wrench(&wrench(1, 300.0, -50.0, 10.0, "base_link"), 0, ms(t0, 1));
    let out = s.reconfigure(faulty, ms(t0, 2), Time::default());
    let status = out.status.unwrap();
    assert_eq!(status.uncontrollable_dofs, ["heave"]);
    assert_eq!(out.command.unwrap().thrust[4], 0.0);
    // Other refusals still hold: an invalid value is refused even with a fault.
    map.insert(
        "method".into(),
        crate::params::ParamValue::String("nonsense".into()),
    );
    assert!(Vehicle::rebuild(&map)
        .err()
        .is_some_and(|e| e.to_string().contains("method")));
}

#[test]
fn safety_check_refuses_non_finite_out_of_limit_and_disabled_thrust() {
    let mut e = vehicle(&[(
        "thrusters.hrr.enabled",
        crate::params::ParamValue::Bool(false),
    )]);
    let ok = e.command_zero(Outcome::Ok).clone();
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
            "stale_count",
            "wrench_publishers",
            "config_generation",
            "watchdog",
            "supply_voltage",
            "voltage_source",
            "battery_refused_count",
            "total_current",
            "max_current"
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

fn vehicle_with(extra: &[(String, crate::params::ParamValue)]) -> Vehicle {
    let refs: Vec<(&str, crate::params::ParamValue)> =
        extra.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    vehicle(&refs)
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
        vehicle_with(&rate_limited(100.0)),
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
        vehicle_with(&rate_limited(1000.0)),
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
            .thrust
            .clone();
    }
    assert!((last[0] - 67.471).abs() < 1e-2, "{last:?}");
    // Switch method 10 ms later: the new allocator may move each thruster by 10 N at most.
    let mut next = rate_limited(1000.0);
    next.push((
        "method".into(),
        crate::params::ParamValue::String("wls".into()),
    ));
    let cmd = s
        .reconfigure(vehicle_with(&next), ms(t0, 410), Time::default())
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

#[test]
fn a_failed_allocation_commands_zero_with_its_own_status_code() {
    let (mut s, _, t0) = start();
    s.on_wrench(&wrench(1, 300.0, -50.0, 10.0, "base_link"), 0, ms(t0, 1));
    // A non-finite dt is refused by the allocator: the one failure reachable from outside.
    let w = wrench(2, 300.0, -50.0, 10.0, "base_link").wrench.to_array();
    let out = s.allocate(
        Time { sec: 2, nanosec: 7 },
        w,
        Some(f64::NAN),
        ms(t0, 2),
        Logs::default(),
    );
    assert_eq!(out.command.as_ref().unwrap().thrust, vec![0.0; 5]);
    let status = out.status.as_ref().unwrap();
    assert_eq!(
        status.status,
        AllocationStatus::STATUS_FAILED,
        "{}",
        status.status_text
    );
    assert!(
        status
            .status_text
            .starts_with("allocation failed: rejected time step")
            && status.status_text.ends_with("; zero thrust commanded"),
        "{}",
        status.status_text
    );
    let log = out.logs.iter().find(|l| l.key == "failed").unwrap();
    assert_eq!(log.level, LogLevel::Error);
    assert_eq!(out.log_text(log), status.status_text);
    let diag = s.diagnostics(ms(t0, 3), Time::default());
    assert_eq!(diag.status[0].level, DiagnosticStatus::ERROR);
}

/// Counts the heap allocations of the current thread (the lib's unit-test binary has no
/// other global allocator; tests on other threads do not disturb the count).
pub(crate) mod counting {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    struct Counting;

    thread_local! {
        static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    }

    fn count() {
        // `try_with`: a thread being torn down has no counter left; it does not matter.
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
    }

    // SAFETY: every call is passed through to `System` unchanged; counting touches only a
    // const-initialised thread-local `Cell`, which never allocates.
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            count();
            unsafe { System.alloc(layout) }
        }
        unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
            count();
            unsafe { System.alloc_zeroed(layout) }
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            count();
            unsafe { System.realloc(ptr, layout, new_size) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            unsafe { System.dealloc(ptr, layout) }
        }
    }

    #[global_allocator]
    static COUNTING: Counting = Counting;

    /// Heap allocations made by `f` on this thread.
    pub fn allocations_in(f: impl FnOnce()) -> u64 {
        let before = ALLOCATIONS.with(Cell::get);
        f();
        ALLOCATIONS.with(Cell::get) - before
    }
}

/// Allocations per wrench once the node is running: `wrenches` sent one after the other
/// (10 ms apart) after a few of warm-up, through the node's [`Pacer`] as its loop does,
/// each output dropped as the node drops it after publishing. (The samples are made
/// beforehand: decoding one is RustDDS's allocation, not the node's.)
fn allocations_per_wrench(method: &str, w: &WrenchStamped) -> u64 {
    let t0 = Instant::now();
    let vehicle = vehicle(&[("method", crate::params::ParamValue::String(method.into()))]);
    let (mut s, _) = Supervisor::new(vehicle, "alloc", t0, Time::default());
    let mut pacer = Pacer::for_node(t0);
    let n = 100;
    let mut samples: Vec<Sample> = (0..5 + n).map(|_| Sample::Wrench(w.clone())).collect();
    let mut feed = |s: &mut Supervisor, i: u64, sample| {
        let now = ms(t0, 10 * i);
        let (sample, superseded) = pacer
            .offer(now, sample, 0)
            .expect("100 Hz is within the budget");
        drop(s.on_sample(sample, superseded, now, Time::default));
    };
    let mut warm_up = samples.drain(..5);
    for i in 0..5 {
        feed(&mut s, i, warm_up.next().unwrap());
    }
    drop(warm_up);
    let total = counting::allocations_in(|| {
        for (i, sample) in (5..).zip(samples.drain(..)) {
            feed(&mut s, i, sample);
        }
    });
    total / n
}

/// The same for the allocator alone (the numerical core, without the node).
fn core_allocations_per_wrench(method: &str, w: &WrenchStamped) -> u64 {
    let mut map = parse_params_yaml(UKWIAL, "thrust_allocator", "/").unwrap();
    map.insert(
        "method".into(),
        crate::params::ParamValue::String(method.into()),
    );
    let config = Config::from_params(&map).unwrap();
    let mut a = crate::alloc::Allocator::new(&config).unwrap();
    let w = w.wrench.to_array();
    for _ in 0..5 {
        let _ = a.allocate_wrench(&w, Some(0.01));
        a.commands();
    }
    let n = 100;
    let total = counting::allocations_in(|| {
        for _ in 0..n {
            let _ = a.allocate_wrench(&w, Some(0.01));
            a.commands();
        }
    });
    total / n
}

#[test]
fn a_valid_wrench_allocates_no_heap_memory_in_the_node() {
    let ok = wrench(1, 300.0, -50.0, 10.0, "base_link");
    let saturated = wrench(1, 5000.0, 0.0, 0.0, "base_link");
    let mut uncontrolled = ok.clone();
    uncontrolled.wrench.torque.x = 50.0; // roll: ukwial has no roll row
    for method in ["pseudoinverse", "svd", "wls", "qp", "walsh"] {
        for (what, w) in [
            ("ok", &ok),
            ("saturated", &saturated),
            ("uncontrolled", &uncontrolled),
        ] {
            let node = allocations_per_wrench(method, w);
            let core = core_allocations_per_wrench(method, w);
            // The node (screening, the safety check, status texts, the three messages and
            // the throttled log line) adds nothing to what the allocator itself does.
            assert_eq!(
                node, core,
                "{method}, {what}: {node} allocations per wrench, {core} of them in the allocator"
            );
            // Today only qp allocates, inside Clarabel's solve (one per call).
            if method != "qp" {
                assert_eq!(node, 0, "{method}, {what}: {node} allocations per wrench");
            }
        }
    }
}
