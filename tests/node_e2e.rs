//! End-to-end tests of the ROS 2 node over real DDS on this host.
//!
//! Each test starts its own node (in-process through `ros::spawn`, or the built binary for
//! signals) in a namespace of its own, and talks to it from a second ros2-client participant
//! (the probe of `support`). All tests of one run share a DDS domain derived from the process
//! id (100..230), so concurrent runs do not see each other. In the loopback tier
//! (`tests/ros2/netns.sh`) all participants use only the loopback interface
//! (`ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` for the binary); in the two-host tier
//! (`tests/ros2/twohost.sh`) every node is the binary on the "vehicle" namespace and the
//! probe is on "topside", across a 1500-byte-MTU link (see `support::Tier`). Every wait has a timeout whose failure message says what never
//! happened. The binary's argument errors are tested in `cli.rs`.

#![cfg(feature = "node")]

mod support;

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use ros2_client::parameters::raw;
use ros2_client::qos::{History, QosProfile};
use ros2_client::rcl_interfaces::{
    DescribeParametersRequest, DescribeParametersResponse, GetParametersRequest,
    GetParametersResponse, ListParametersRequest, ListParametersResponse,
};
use ros2_client::ParameterValue;
use rov_thrust_allocator::ros::{self, msgs::*};
use support::{
    binary, close, network, node_args, qos, recorder, start, unique_ns, wrench, Probe,
    DISCOVERY_TIMEOUT, FOLLOW_UP_TIMEOUT,
};

/// Paper example 1 (Garus; see ../shared/paper/NOTES.md): τ = [X 300 N, Y −50 N, N 10 N·m].
const PAPER_THRUST: [f64; 5] = [67.471, 103.957, -119.018, -52.411, 0.0];
/// The golden values are printed to 3 decimals.
const PAPER_TOL_N: f64 = 1e-3;
/// Body frame of params/ukwial.yaml.
const UKWIAL_FRAME: &str = "base_link_frd";

fn paper_wrench(sec: i32, frame: &str) -> WrenchStamped {
    wrench(sec, [300.0, -50.0, 0.0, 0.0, 0.0, 10.0], frame)
}

#[test]
fn paper_example_is_allocated_over_dds_with_the_stamp_copied() {
    let ns = unique_ns("paper");
    let node = start(&ns, &[]);
    let mut p = Probe::new(&ns, qos());
    let msg = paper_wrench(1000, UKWIAL_FRAME);
    let cmd = p.command_for(&msg, "no thrust_command with the wrench's stamp arrived");
    assert_eq!(cmd.header.stamp, msg.header.stamp);
    assert_eq!(cmd.header.frame_id, UKWIAL_FRAME);
    assert_eq!(cmd.name, ["hfl", "hfr", "hrl", "hrr", "vert"]);
    assert!(
        close(&cmd.thrust, &PAPER_THRUST, PAPER_TOL_N),
        "thrust {:?}, paper {PAPER_THRUST:?}",
        cmd.thrust
    );
    assert_eq!(cmd.command_unit, vec!["rev/s"; 5]);
    assert!(cmd.saturated.iter().all(|s| !s));

    let status = p.status_for(
        msg.header.stamp,
        "no allocation_status with the wrench's stamp arrived",
    );
    assert_eq!(
        status.status,
        AllocationStatus::STATUS_OK,
        "{}",
        status.status_text
    );
    assert_eq!(status.method, "wls");
    assert!(close(
        &status.achieved.to_array(),
        &msg.wrench.to_array(),
        PAPER_TOL_N
    ));
    let achieved = p.until(
        None,
        FOLLOW_UP_TIMEOUT,
        "no achieved_wrench with the wrench's stamp arrived",
        |p| p.achieved.latest(msg.header.stamp),
    );
    assert!(close(
        &achieved.wrench.to_array(),
        &msg.wrench.to_array(),
        PAPER_TOL_N
    ));
    node.shutdown().expect("clean shutdown");
}

/// Wrenches found waiting at once are each allocated while young (`wrench_max_age`, 20 ms by
/// default); older ones, save the newest, are skipped and counted (src/ros/backlog.rs).
#[test]
fn a_burst_of_young_wrenches_is_allocated_in_full_and_old_ones_are_skipped_and_counted() {
    const BURST: i32 = 40;
    let ns = unique_ns("backlog");
    let node = start(&ns, &[]);
    let mut p = Probe::new(&ns, qos());
    let burst_from = |p: &mut Probe, base: i32| -> (usize, u64) {
        let first = paper_wrench(base, UKWIAL_FRAME);
        p.command_for(&first, "no thrust_command for the wrench before the burst");
        let before = p.status_for(
            first.header.stamp,
            "no allocation_status for the wrench before the burst",
        );
        let burst: Vec<WrenchStamped> = (1..=BURST)
            .map(|k| paper_wrench(base + k, UKWIAL_FRAME))
            .collect();
        for m in &burst {
            p.wrench.publish(m.clone()).expect("publish");
        }
        let last = p.status_for(
            burst[burst.len() - 1].header.stamp,
            "the burst's newest wrench was not allocated",
        );
        p.pump();
        let answered = burst
            .iter()
            .filter(|m| p.statuses.latest(m.header.stamp).is_some())
            .count();
        (answered, last.skipped_count - before.skipped_count)
    };
    // Young: every wrench of the burst is allocated, none skipped.
    let (answered, skipped) = burst_from(&mut p, 3000);
    assert_eq!(
        (answered, skipped),
        (BURST as usize, 0),
        "(answered, skipped) of {BURST} young wrenches"
    );
    // Every waiting wrench older than 1 ns: only those the node took one by one are allocated;
    // every other one is counted.
    let r = p.set("wrench_max_age", ParameterValue::Double(1e-9));
    assert!(r.successful, "{}", r.reason);
    let (answered, skipped) = burst_from(&mut p, 4000);
    eprintln!(
        "a burst of {BURST} with wrench_max_age 1 ns: {answered} allocated, {skipped} skipped"
    );
    assert_eq!(
        answered as u64 + skipped,
        BURST as u64,
        "{answered} answered, {skipped} skipped of {BURST}"
    );
    // And the bound is validated like the file.
    let r = p.set("wrench_max_age", ParameterValue::Double(0.0));
    assert!(!r.successful);
    assert!(r.reason.contains("wrench_max_age"), "{}", r.reason);
    node.shutdown().expect("clean shutdown");
}

#[test]
fn saturation_is_reported_and_thruster_topics_follow_with_a_best_effort_writer() {
    let ns = unique_ns("saturation");
    let node = start(&ns, &["-p", "publish_thruster_topics:=true"]);
    // Sensor-data style writer: the node's best-effort reader must still match it.
    let mut p = Probe::new(
        &ns,
        QosProfile::subscription_default().history(History::KeepLast { depth: 5 }),
    );
    let mut hfl = recorder::<Float64>(
        &mut p.node,
        &format!("/{ns}/thrusters/hfl/cmd_thrust"),
        "std_msgs",
        "Float64",
    );
    let msg = wrench(2000, [5000.0, 0.0, 0.0, 0.0, 0.0, 0.0], "");
    let cmd = p.command_for(
        &msg,
        "no thrust_command for the force.x = 5000 N wrench arrived",
    );
    assert!(
        cmd.thrust.iter().all(|f| f.abs() <= 150.0),
        "thrust outside ±150 N: {:?}",
        cmd.thrust
    );
    assert!(
        cmd.saturated.iter().any(|s| *s),
        "no thruster reported saturated: {:?}",
        cmd.saturated
    );
    let status = p.status_for(
        msg.header.stamp,
        "no allocation_status for the saturating wrench arrived",
    );
    assert_eq!(
        status.status,
        AllocationStatus::STATUS_SATURATED,
        "{}",
        status.status_text
    );
    assert!(
        status.unallocated.force.x > 1000.0,
        "unallocated {:?}",
        status.unallocated
    );
    let last = |hfl: &support::Recorder<Float64>| hfl.got.last().map(|(_, m)| m.data);
    let carried = p.poll(Some(&msg), Duration::from_secs(5), |_| {
        hfl.pump();
        last(&hfl).filter(|f| (f - cmd.thrust[0]).abs() < 1e-9)
    });
    assert_eq!(
        carried.or_else(|| last(&hfl)),
        Some(cmd.thrust[0]),
        "thrusters/hfl/cmd_thrust never carried hfl's thrust"
    );
    node.shutdown().expect("clean shutdown");
}

#[test]
fn watchdog_commands_zero_thrust_when_wrenches_stop_and_clears_when_they_return() {
    let ns = unique_ns("watchdog");
    let node = start(&ns, &["-p", "wrench_timeout:=0.3"]);
    let mut p = Probe::new(&ns, qos());
    let msg = paper_wrench(3000, UKWIAL_FRAME);
    p.command_for(&msg, "no thrust_command for the first wrench arrived");
    let stopped = Instant::now();
    let zero = p.until(
        None,
        Duration::from_secs(3),
        "no zero thrust_command after the wrenches stopped",
        |p| {
            p.commands
                .since(stopped)
                .find(|c| c.thrust.iter().all(|f| *f == 0.0))
                .cloned()
        },
    );
    assert_eq!(zero.thrust.len(), 5);
    let wd = p.until(
        None,
        Duration::from_secs(3),
        "no allocation_status STATUS_WATCHDOG",
        |p| {
            p.statuses
                .since(stopped)
                .find(|s| s.status == AllocationStatus::STATUS_WATCHDOG)
                .cloned()
        },
    );
    assert!(wd.status_text.contains("watchdog"), "{}", wd.status_text);
    // Repeated at a low rate for late joiners.
    p.until(
        None,
        Duration::from_secs(3),
        "the zero command was not repeated while the watchdog held",
        |p| {
            (p.commands
                .since(stopped)
                .filter(|c| c.thrust.iter().all(|f| *f == 0.0))
                .count()
                >= 2)
                .then_some(())
        },
    );
    let diag = p.until(
        None,
        Duration::from_secs(4),
        "no WARN diagnostic while the watchdog held",
        |p| {
            p.diagnostics
                .since(stopped)
                .flat_map(|a| a.status.iter())
                .find(|s| s.level == DiagnosticStatus::WARN)
                .cloned()
        },
    );
    assert_eq!(diag.name, "thrust_allocator: allocation");
    assert_eq!(diag.hardware_id, "rov_thrust_allocator");
    let watchdog = diag
        .values
        .iter()
        .find(|kv| kv.key == "watchdog")
        .map(|kv| kv.value.as_str());
    assert_eq!(watchdog, Some("tripped"));

    let again = paper_wrench(3001, UKWIAL_FRAME);
    let cmd = p.command_for(&again, "allocation did not resume after the watchdog");
    assert!(close(&cmd.thrust, &PAPER_THRUST, PAPER_TOL_N));
    node.shutdown().expect("clean shutdown");
}

#[test]
fn nan_and_wrong_frame_wrenches_are_rejected_and_the_previous_command_stands() {
    let ns = unique_ns("reject");
    let node = start(&ns, &["-p", "wrench_timeout:=30.0"]);
    let mut p = Probe::new(&ns, qos());
    let good = paper_wrench(4000, UKWIAL_FRAME);
    let cmd = p.command_for(&good, "no thrust_command for the valid wrench arrived");
    let after_good = Instant::now();

    let nan = wrench(4001, [f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0], UKWIAL_FRAME);
    let rejected = p.rejected_status(&nan, "no STATUS_REJECTED_INPUT for the NaN wrench");
    assert!(
        rejected.status_text.contains("NaN"),
        "{}",
        rejected.status_text
    );
    let count_after_nan = rejected.rejected_count;
    assert!(count_after_nan >= 1);

    let odom = wrench(4002, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0], "odom");
    let rejected = p.rejected_status(&odom, "no STATUS_REJECTED_INPUT for the odom wrench");
    assert!(
        rejected.status_text.contains("'odom'"),
        "{}",
        rejected.status_text
    );
    assert!(rejected.rejected_count > count_after_nan);

    p.pump();
    for c in p.commands.since(after_good) {
        assert_ne!(
            c.header.stamp, nan.header.stamp,
            "a thrust_command was published for the NaN wrench"
        );
        assert_ne!(
            c.header.stamp, odom.header.stamp,
            "a thrust_command was published for the odom wrench"
        );
        assert!(
            close(&c.thrust, &cmd.thrust, 0.0),
            "the standing command changed to {:?}",
            c.thrust
        );
    }
    node.shutdown().expect("clean shutdown");
}

#[test]
fn parameter_sets_are_refused_with_a_reason_or_applied_live() {
    let ns = unique_ns("params");
    let node = start(&ns, &[]);
    let mut p = Probe::new(&ns, qos());

    let refused = p.set("method", ParameterValue::String("nonsense".into()));
    assert!(!refused.successful, "method=nonsense was accepted");
    assert!(
        refused.reason.contains("method") && refused.reason.contains("nonsense"),
        "{}",
        refused.reason
    );
    assert_eq!(
        p.get("method"),
        ParameterValue::String("wls".into()),
        "a refused set changed method"
    );

    let geometry = p.set(
        "thrusters.hfl.effectiveness",
        ParameterValue::DoubleArray(vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
    );
    assert!(
        !geometry.successful && geometry.reason.contains("read-only"),
        "{}",
        geometry.reason
    );

    let described: DescribeParametersResponse = p.call(
        "describe_parameters",
        "DescribeParameters",
        DescribeParametersRequest {
            names: vec![
                "thrusters.hfl.effectiveness".into(),
                "wrench_timeout".into(),
            ],
        },
    );
    assert!(described.values[0].read_only && !described.values[1].read_only);
    assert!(
        described.values[1].description.contains("[s]"),
        "{}",
        described.values[1].description
    );

    // `ros2 param list` and `ros2 param dump`: all names, then every value at once.
    let list_all = ListParametersRequest {
        prefixes: vec![],
        depth: 0,
    };
    match support::tier() {
        support::Tier::Loopback => {
            let listed: ListParametersResponse =
                p.call("list_parameters", "ListParameters", list_all);
            for name in [
                "method",
                "thrusters.hrr.enabled",
                "wrench_timeout",
                "dof_priority.yaw",
                "use_sim_time",
            ] {
                assert!(
                    listed.result.names.iter().any(|n| n == name),
                    "{name} not listed"
                );
            }
            let all: GetParametersResponse = p.call(
                "get_parameters",
                "GetParameters",
                GetParametersRequest {
                    names: listed.result.names.clone(),
                },
            );
            assert_eq!(all.values.len(), listed.result.names.len());
            assert!(all
                .values
                .iter()
                .all(|v| v.ptype != raw::ParameterType::NOT_SET));
        }
        support::Tier::TwoHost { mtu, .. } => {
            // Today's behaviour across a 1500-byte-MTU link (RustDDS 0.15.1): both replies
            // (~1.7 and ~3.6 KB for Ukwial) exceed one datagram, are sent as DATA_FRAG with
            // the request identity in inline QoS, are written malformed and never arrive
            // (docs/rustdds-datafrag-inline-qos.md). A small listing does arrive.
            let limit = support::largest_unfragmented_reply(mtu);
            let lost: Option<ListParametersResponse> = p.try_call(
                "list_parameters",
                "ListParameters",
                list_all,
                Duration::from_secs(4),
            );
            assert!(
                lost.is_none(),
                "list_parameters of all parameters (over {limit} bytes) ARRIVED across the \
                 {mtu}-MTU link: the RustDDS DATA_FRAG bug looks fixed; drop this branch and the \
                 docs/ros2.md's warning"
            );
            let small: ListParametersResponse = p.call(
                "list_parameters",
                "ListParameters",
                ListParametersRequest {
                    prefixes: vec!["thrusters.hrr".into()],
                    depth: 0,
                },
            );
            assert!(
                small
                    .result
                    .names
                    .iter()
                    .any(|n| n == "thrusters.hrr.enabled"),
                "{:?}",
                small.result.names
            );
        }
    }

    let accepted = p.set("method", ParameterValue::String("pseudoinverse".into()));
    assert!(
        accepted.successful,
        "method=pseudoinverse refused: {}",
        accepted.reason
    );
    let msg = paper_wrench(5000, UKWIAL_FRAME);
    let status = p.until(
        Some(&msg),
        DISCOVERY_TIMEOUT,
        "no allocation_status with method pseudoinverse",
        |p| {
            p.statuses
                .latest_where(msg.header.stamp, |s| s.method == "pseudoinverse")
        },
    );
    assert_eq!(status.method_used, "pseudoinverse");
    node.shutdown().expect("clean shutdown");
}

#[test]
fn disabling_a_thruster_at_run_time_zeroes_it_and_the_others_resolve() {
    let ns = unique_ns("disable");
    let node = start(&ns, &["-p", "wrench_timeout:=30.0"]);
    let mut p = Probe::new(&ns, qos());
    // Feasible with hfl, hfr and hrl alone (hand solution ≈ [36.5, 49.6, -28.1] N).
    let w = [100.0, -20.0, 0.0, 0.0, 0.0, 5.0];
    let before = p.command_for(
        &wrench(6000, w, UKWIAL_FRAME),
        "no thrust_command before the fault",
    );
    assert!(before.thrust[3].abs() > 1.0);

    let result = p.set("thrusters.hrr.enabled", ParameterValue::Boolean(false));
    assert!(
        result.successful,
        "thrusters.hrr.enabled=false refused: {}",
        result.reason
    );
    let msg = wrench(6001, w, UKWIAL_FRAME);
    let after = p.command_for(&msg, "no thrust_command after disabling hrr");
    assert_eq!(after.thrust[3], 0.0, "disabled hrr still commanded");
    assert!(
        !close(&after.thrust[..3], &before.thrust[..3], 1e-3),
        "the others did not re-solve"
    );
    let status = p.status_for(msg.header.stamp, "no allocation_status after disabling hrr");
    assert_eq!(status.enabled, [true, true, true, false, true]);
    assert_eq!(
        status.status,
        AllocationStatus::STATUS_OK,
        "{}",
        status.status_text
    );
    assert!(
        close(&status.achieved.to_array(), &w, 1e-6),
        "achieved {:?}",
        status.achieved
    );
    node.shutdown().expect("clean shutdown");
}

#[test]
fn spawn_reports_a_bad_params_file_instead_of_starting() {
    let err = ros::spawn(
        vec![
            "--ros-args".into(),
            "--params-file".into(),
            "/nonexistent/params.yaml".into(),
        ],
        network(),
    )
    .err()
    .expect("the node started without its params file")
    .to_string();
    assert!(err.contains("/nonexistent/params.yaml"), "{err}");
}

// ----------------------------------------------------------------------------------------------
// The binary: signals and exit codes
// ----------------------------------------------------------------------------------------------

#[test]
fn sigterm_publishes_zero_thrust_and_exits_zero() {
    signal_stops_the_binary_with_zero_thrust("TERM", 7000);
}

#[test]
fn sigint_publishes_zero_thrust_and_exits_zero() {
    signal_stops_the_binary_with_zero_thrust("INT", 7100);
}

/// A SIGINT that the kernel hands to one of RustDDS's threads (a process-directed signal goes
/// to any thread that does not block it: the second SIGINT of a Ctrl-C under `ros2 launch`)
/// would end RustDDS's wait, and with it the participant. Each of them gets one here, aimed
/// at it; DDS must go on (a wrench is still answered), and the process's SIGINT must still
/// command zero thrust that arrives.
#[test]
fn a_sigint_aimed_at_each_dds_thread_leaves_dds_running_and_zero_thrust_still_arrives() {
    let ns = unique_ns("sigdds");
    let mut cmd = binary();
    cmd.args(node_args(
        &ns,
        &["-p", "wrench_timeout:=30.0", "--log-level", "info"],
    ));
    let (mut child, log_path, mut p, _) = spawn_answering(cmd, &ns, 7200);
    let log = || std::fs::read_to_string(&log_path).unwrap_or_default();
    let pid = child.id() as libc::pid_t;
    let dds: Vec<(libc::pid_t, String)> = tasks(child.id())
        .into_iter()
        .filter(|(_, name, _)| name.starts_with("RustDDS"))
        .map(|(tid, name, _)| (tid as libc::pid_t, name))
        .collect();
    assert_eq!(
        dds.len(),
        2,
        "RustDDS's event loop and discovery threads: {dds:?}"
    );
    for (tid, name) in &dds {
        // SAFETY: tgkill only sends a signal.
        let r = unsafe { libc::syscall(libc::SYS_tgkill, pid, *tid, libc::SIGINT) };
        assert_eq!(r, 0, "tgkill SIGINT to {name} ({tid})");
    }
    std::thread::sleep(Duration::from_millis(300));
    for (tid, name) in &dds {
        assert!(
            std::path::Path::new(&format!("/proc/{pid}/task/{tid}")).exists(),
            "RustDDS's {name} ended after a SIGINT aimed at it; log:\n{}",
            log()
        );
    }
    let msg = paper_wrench(7201, UKWIAL_FRAME);
    let again = p.poll(Some(&msg), DISCOVERY_TIMEOUT, |p| {
        p.commands.latest(msg.header.stamp)
    });
    if again.is_none() {
        let _ = child.kill();
        panic!(
            "no answer after a SIGINT aimed at RustDDS's threads; log:\n{}",
            log()
        );
    }
    kill_for_zero_thrust_and_exit_0("INT", &mut child, &mut p, &log);
}

/// Stopped and continued (Ctrl-Z and `fg`, a debugger attaching), the process's RustDDS
/// threads end whatever their mask (RustDDS 0.15.1 ends them on EINTR). The node must not run
/// on deaf and mute: it exits with status 2 and says why. (In the two-host tier the launcher,
/// `nsenter ... --`, execs the binary, so the signals reach the node itself.)
#[test]
fn stopped_and_continued_the_binary_exits_with_status_2_and_says_that_dds_stopped() {
    let ns = unique_ns("sigstop");
    let mut cmd = binary();
    cmd.args(node_args(&ns, &["-p", "wrench_timeout:=30.0"]));
    let (mut child, log_path, mut p, _) = spawn_answering(cmd, &ns, 7300);
    let log = || std::fs::read_to_string(&log_path).unwrap_or_default();
    // A stop does not always end them: under the load of the other tests the node once went
    // on for 5 s (presumably its threads were not in epoll_wait at the stop). So stop and
    // continue until the node exits, and between times it must still answer: never deaf.
    let mut exit = None;
    for cycle in 1..=10 {
        for sig in ["-STOP", "-CONT"] {
            let status = Command::new("kill")
                .args([sig, &child.id().to_string()])
                .status()
                .expect("run kill");
            assert!(status.success(), "kill {sig}");
            std::thread::sleep(Duration::from_millis(200));
        }
        // The node looks at its DDS threads once a second.
        let deadline = Instant::now() + Duration::from_secs(2);
        while exit.is_none() && Instant::now() < deadline {
            exit = child.try_wait().expect("wait for the binary");
            std::thread::sleep(Duration::from_millis(20));
        }
        if exit.is_some() {
            break;
        }
        let msg = paper_wrench(7300 + cycle, UKWIAL_FRAME);
        let answered = p.poll(Some(&msg), Duration::from_secs(5), |p| {
            p.commands.latest(msg.header.stamp)
        });
        if answered.is_none() {
            let _ = child.kill();
            panic!(
                "after stop and continue {cycle} the binary neither exited nor answered; log:\n{}",
                log()
            );
        }
    }
    let Some(exit) = exit else {
        let _ = child.kill();
        panic!(
            "10 stops and continues and DDS never ended; log:\n{}",
            log()
        );
    };
    let l = log();
    assert_eq!(exit.code(), Some(2), "exit status: {exit}; log:\n{l}");
    // Both end at the continue; a check between their two exits names only the first.
    assert!(
        l.contains("error: DDS stopped: RustDDS's ")
            && (l.contains("event loop") || l.contains("discovery thread"))
            && l.contains("stopped and continued"),
        "{l}"
    );
}

/// Waits for `child` to exit, at most `within`; kills it and panics with its log if it does not.
fn wait_exit(
    child: &mut std::process::Child,
    within: Duration,
    log: &dyn Fn() -> String,
) -> std::process::ExitStatus {
    let deadline = Instant::now() + within;
    loop {
        if let Some(s) = child.try_wait().expect("wait for the binary") {
            return s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!(
                "the binary did not exit within {within:?}; its log:\n{}",
                log()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Starts `cmd` (the binary) with its stderr in `<ns>.log` under the test's temporary directory.
fn spawn_logged(mut cmd: Command, ns: &str) -> (std::process::Child, PathBuf) {
    let log_path = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("{ns}.log"));
    let log_file = std::fs::File::create(&log_path).expect("create the binary's log file");
    let child = cmd
        .stdout(Stdio::null())
        .stderr(log_file)
        .spawn()
        .expect("start the binary");
    (child, log_path)
}

/// Starts `cmd` (the binary) as [`spawn_logged`] does and a probe in `ns`, and returns them
/// with the log's path once the binary has answered a paper wrench stamped `stamp_sec` (and
/// that answer); panics with its log if it exits first or does not answer in time.
fn spawn_answering(
    cmd: Command,
    ns: &str,
    stamp_sec: i32,
) -> (std::process::Child, PathBuf, Probe, ThrustCommand) {
    let (mut child, log_path) = spawn_logged(cmd, ns);
    let log = || std::fs::read_to_string(&log_path).unwrap_or_default();
    let mut p = Probe::new(ns, qos());
    let msg = paper_wrench(stamp_sec, UKWIAL_FRAME);
    let answered = p.poll(Some(&msg), DISCOVERY_TIMEOUT, |p| {
        let cmd = p.commands.latest(msg.header.stamp);
        if cmd.is_none() {
            if let Ok(Some(status)) = child.try_wait() {
                panic!(
                    "the binary exited ({status}) before answering a wrench; its log:\n{}",
                    log()
                );
            }
        }
        cmd
    });
    let Some(cmd) = answered else {
        let _ = child.kill();
        panic!(
            "the binary never answered a wrench within {DISCOVERY_TIMEOUT:?} ({} thrust_command received); its log:\n{}",
            p.commands.got.len(),
            log()
        );
    };
    (child, log_path, p, cmd)
}

/// The threads of process `pid`: (thread id, name, its `/proc` directory).
fn tasks(pid: u32) -> Vec<(u32, String, PathBuf)> {
    std::fs::read_dir(format!("/proc/{pid}/task"))
        .expect("the binary's threads")
        .flatten()
        .filter_map(|t| {
            let tid = t.file_name().to_str()?.parse().ok()?;
            let name = std::fs::read_to_string(t.path().join("comm")).unwrap_or_default();
            Some((tid, name.trim().to_string(), t.path()))
        })
        .collect()
}

fn signal_stops_the_binary_with_zero_thrust(signal: &str, stamp_sec: i32) {
    let ns = unique_ns(&format!("sig{}", signal.to_lowercase()));
    let mut cmd = binary();
    cmd.args(node_args(
        &ns,
        &["-p", "wrench_timeout:=30.0", "--log-level", "info"],
    ));
    let (mut child, log_path, mut p, cmd) = spawn_answering(cmd, &ns, stamp_sec);
    let log = || std::fs::read_to_string(&log_path).unwrap_or_default();
    assert!(close(&cmd.thrust, &PAPER_THRUST, PAPER_TOL_N));
    kill_for_zero_thrust_and_exit_0(signal, &mut child, &mut p, &log);
}

/// Sends SIG`signal` to `child` (the binary), and asserts that zero thrust arrives within 5 s
/// and that the binary exits 0 within 5 s more, with its shutdown line logged.
fn kill_for_zero_thrust_and_exit_0(
    signal: &str,
    child: &mut std::process::Child,
    p: &mut Probe,
    log: &dyn Fn() -> String,
) {
    let signalled = Instant::now();
    let status = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .expect("run kill");
    assert!(status.success(), "kill -{signal} failed");
    let zero = p.until(
        None,
        Duration::from_secs(5),
        &format!("no zero thrust_command after SIG{signal}"),
        |p| {
            p.commands
                .since(signalled)
                .find(|c| c.thrust.iter().all(|f| *f == 0.0))
                .cloned()
        },
    );
    assert_eq!(zero.thrust.len(), 5);
    let exit = wait_exit(child, Duration::from_secs(5), log);
    assert_eq!(
        exit.code(),
        Some(0),
        "exit status after SIG{signal}: {exit}; log:\n{}",
        log()
    );
    assert!(
        log().contains("shutting down"),
        "no shutdown line in the log:\n{}",
        log()
    );
}

/// A `sensor_msgs/BatteryState` with only the voltage set.
fn battery(volts: f32) -> BatteryState {
    BatteryState {
        voltage: volts,
        present: true,
        ..BatteryState::default()
    }
}

#[test]
fn the_battery_voltage_moves_the_limits_and_the_current_budget_holds_live() {
    let ns = unique_ns("battery");
    let heavy = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("params/bluerov2_heavy.yaml")
        .display()
        .to_string();
    // Unfiltered, so that one reading is the voltage in use.
    let node = support::start_for(
        &heavy,
        &ns,
        &["-p", "voltage_filter:=0.0", "-p", "battery_timeout:=1.0"],
    );
    let mut p = Probe::new(&ns, support::qos());
    let battery_topic = support::topic(
        &p.node,
        &format!("/{ns}/battery_state"),
        "sensor_msgs",
        "BatteryState",
    );
    let batteries = p
        .node
        .create_publisher::<BatteryState>(&battery_topic, Some(support::qos()))
        .expect("battery_state publisher");
    let full = wrench(100, [400.0, 0.0, 0.0, 0.0, 0.0, 0.0], "");
    let status = p.until(
        Some(&full),
        Duration::from_secs(20),
        "no status at 16.8 V",
        |p| {
            let _ = batteries.publish(battery(16.8));
            p.statuses
                .latest(full.header.stamp)
                .filter(|s| (s.supply_voltage - 16.8).abs() < 1e-3)
        },
    );
    assert_eq!(
        status.status,
        AllocationStatus::STATUS_SATURATED,
        "{}",
        status.status_text
    );
    let surge_full = status.achieved.force.x;
    assert!(status.total_current > 50.0, "{} A", status.total_current);
    // The battery sags to 13 V: the same saturating wrench gives less, live.
    let low = wrench(101, [400.0, 0.0, 0.0, 0.0, 0.0, 0.0], "");
    let status = p.until(
        Some(&low),
        Duration::from_secs(10),
        "no status at 13 V",
        |p| {
            let _ = batteries.publish(battery(13.0));
            p.statuses
                .latest(low.header.stamp)
                .filter(|s| (s.supply_voltage - 13.0).abs() < 1e-3)
        },
    );
    assert_eq!(status.status, AllocationStatus::STATUS_SATURATED);
    assert!(
        status.achieved.force.x < 0.85 * surge_full,
        "13 V: {} N, 16.8 V: {surge_full} N",
        status.achieved.force.x
    );
    // Bad readings change nothing.
    for v in [f32::NAN, 0.0, -5.0, 400.0] {
        let _ = batteries.publish(battery(v));
    }
    let after = wrench(102, [400.0, 0.0, 0.0, 0.0, 0.0, 0.0], "");
    std::thread::sleep(Duration::from_millis(300));
    let status = p.until(
        Some(&after),
        Duration::from_secs(10),
        "no status after bad readings",
        |p| p.statuses.latest(after.header.stamp),
    );
    assert!(
        (status.supply_voltage - 13.0).abs() < 1e-3,
        "{} V",
        status.supply_voltage
    );
    // A budget, set live, holds; a negative one is refused.
    let refused = p.set("max_current", ParameterValue::Double(-1.0));
    assert!(!refused.successful);
    assert!(refused.reason.contains("max_current"), "{}", refused.reason);
    let set = p.set("max_current", ParameterValue::Double(20.0));
    assert!(set.successful, "{}", set.reason);
    let limited = wrench(103, [400.0, 0.0, 0.0, 0.0, 0.0, 0.0], "");
    let status = p.until(
        Some(&limited),
        Duration::from_secs(10),
        "no current-limited status",
        |p| p.statuses.latest(limited.header.stamp),
    );
    assert_eq!(
        status.status,
        AllocationStatus::STATUS_CURRENT_LIMITED,
        "{}",
        status.status_text
    );
    assert!(
        status.total_current <= 20.0 * (1.0 + 1e-9),
        "{} A",
        status.total_current
    );
    assert!((status.current.iter().sum::<f64>() - status.total_current).abs() < 1e-9);
    assert_eq!(status.max_current, 20.0);
    // The battery falls silent: after battery_timeout the diagnostics say it is stale, with
    // the last voltage still in use, and count the refused readings.
    let silent = Instant::now();
    let diag = p.until(
        None,
        Duration::from_secs(6),
        "no stale-battery diagnostic",
        |p| {
            p.diagnostics
                .since(silent + Duration::from_millis(1100))
                .flat_map(|a| a.status.iter())
                .find(|s| {
                    s.values.iter().any(|kv| {
                        kv.key == "voltage_source" && kv.value.starts_with("battery_state stale")
                    })
                })
                .cloned()
        },
    );
    let value = |k: &str| {
        diag.values
            .iter()
            .find(|kv| kv.key == k)
            .map(|kv| kv.value.clone())
            .unwrap_or_default()
    };
    assert_eq!(value("supply_voltage"), "13.000");
    assert!(value("battery_refused_count").parse::<u64>().unwrap() >= 4);
    node.shutdown().expect("clean shutdown");
}

/// `realtime_priority` and `cpu_affinity`: the node's threads (RustDDS's too) run under
/// SCHED_FIFO on the CPUs asked for, and `/diagnostics` says so; where the system refuses
/// (no CAP_SYS_NICE, no rtprio limit: `setpriv` drops the capability), the node says why in
/// its log and runs ordinarily scheduled, allocating as before.
#[test]
fn realtime_scheduling_is_applied_to_every_dds_thread_or_refused_with_the_reason() {
    // Whether this process may use SCHED_FIFO 20, asked as the node asks (in a thread of its
    // own, which is then dropped).
    let granted = std::thread::spawn(|| {
        ros::sched::apply(&rov_thrust_allocator::config::Scheduling {
            realtime_priority: 20,
            cpu_affinity: Vec::new(),
        })
        .warning
        .is_none()
    })
    .join()
    .expect("probe thread");
    run_scheduled("rt", 3101, granted, None);
    // Without CAP_SYS_NICE and with an rtprio limit of 0, where this machine can take them
    // away (root can): refused. Checked first on `chrt`, so that a set-up where the wrapper
    // cannot refuse (or cannot run) is said, not failed.
    let wrapper = [
        "prlimit",
        "--rtprio=0:0",
        "setpriv",
        "--bounding-set",
        "-sys_nice",
        "--",
    ];
    let runs = |argv: &[&str]| {
        Command::new(wrapper[0])
            .args(&wrapper[1..])
            .args(argv)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    if runs(&["true"]) && !runs(&["chrt", "-f", "20", "true"]) {
        run_scheduled("rtrefused", 3102, false, Some(&wrapper));
    } else {
        eprintln!(
            "the refused case is not run: `{}` cannot take SCHED_FIFO away here",
            wrapper.join(" ")
        );
    }
}

/// The `Cpus_allowed_list` of a `/proc/.../status` text, e.g. "0-1".
fn cpus_allowed_list(status: &str) -> Option<String> {
    status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
        .map(|l| l.trim().to_string())
}

/// The first CPU this process may use, and how it reads in the node's `scheduling` value when
/// the node asks for that CPU alone (all the machine's CPUs read "any CPU").
fn first_cpu() -> (usize, String) {
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    let list = cpus_allowed_list(&status).expect("Cpus_allowed_list");
    let first: usize = list
        .split(|c: char| !c.is_ascii_digit())
        .next()
        .and_then(|n| n.parse().ok())
        .expect("a CPU number");
    // SAFETY: sysconf has no memory effects.
    let online = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    let shown = if online == 1 {
        "any CPU".to_string()
    } else {
        format!("CPUs [{first}]")
    };
    (first, shown)
}

fn run_scheduled(name: &str, stamp_sec: i32, granted: bool, prefix: Option<&[&str]>) {
    let ns = unique_ns(name);
    let (cpu, cpus) = first_cpu();
    let affinity = format!("cpu_affinity:=[{cpu}]");
    let mut cmd = binary();
    cmd.args(node_args(
        &ns,
        &[
            "-p",
            "realtime_priority:=20",
            "-p",
            &affinity,
            "--log-level",
            "info",
        ],
    ));
    if let Some(prefix) = prefix {
        let mut wrapped = Command::new(prefix[0]);
        wrapped
            .args(&prefix[1..])
            .arg(cmd.get_program())
            .args(cmd.get_args());
        for (k, v) in cmd.get_envs() {
            match v {
                Some(v) => wrapped.env(k, v),
                None => wrapped.env_remove(k),
            };
        }
        cmd = wrapped;
    }
    let (mut child, log_path, mut p, cmd) = spawn_answering(cmd, &ns, stamp_sec);
    let log = || std::fs::read_to_string(&log_path).unwrap_or_default();
    assert!(close(&cmd.thrust, &PAPER_THRUST, PAPER_TOL_N));
    let expected = if granted {
        format!("SCHED_FIFO 20, {cpus}")
    } else {
        format!("SCHED_OTHER, {cpus}")
    };
    let seen = p.until(
        None,
        Duration::from_secs(4),
        "no /diagnostics with a scheduling value",
        |p| {
            p.diagnostics
                .got
                .iter()
                .flat_map(|(_, a)| a.status.iter())
                .flat_map(|s| s.values.iter())
                .find(|kv| kv.key == ros::node::SCHEDULING_KEY)
                .map(|kv| kv.value.clone())
        },
    );
    // In the loopback tier the child is the node itself: every DDS thread is checked.
    let comm = std::fs::read_to_string(format!("/proc/{}/comm", child.id())).unwrap_or_default();
    let mut threads = Vec::new();
    if comm.trim() == "thrust_allocato" {
        for (_, name, dir) in tasks(child.id()) {
            let stat = std::fs::read_to_string(dir.join("stat")).unwrap_or_default();
            // Fields after the ")": state is 3rd; rt_priority is field 40, policy 41.
            let fields: Vec<&str> = stat
                .rsplit_once(')')
                .map_or("", |(_, r)| r)
                .split_whitespace()
                .collect();
            let (prio, policy) = (fields.get(37).copied(), fields.get(38).copied());
            let status = std::fs::read_to_string(dir.join("status")).unwrap_or_default();
            let allowed = cpus_allowed_list(&status).unwrap_or_default();
            threads.push((
                name,
                prio.map(str::to_string),
                policy.map(str::to_string),
                allowed,
            ));
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    assert_eq!(seen, expected, "diagnostics scheduling; log:\n{}", log());
    if granted {
        assert!(
            log().contains(&format!("scheduling: {expected}")),
            "{}",
            log()
        );
    } else {
        let l = log();
        assert!(
            l.contains("realtime_priority 20 not applied: SCHED_FIFO refused"),
            "{l}"
        );
        assert!(l.contains("CAP_SYS_NICE"), "{l}");
    }
    if !threads.is_empty() {
        let dds: Vec<_> = threads
            .iter()
            .filter(|t| t.0.starts_with("RustDDS"))
            .collect();
        assert!(dds.len() >= 2, "RustDDS's threads not found: {threads:?}");
        for t in dds
            .iter()
            .copied()
            .chain(threads.iter().filter(|t| t.0 == "thrust_allocato"))
        {
            let (policy, prio) = if granted { ("1", "20") } else { ("0", "0") };
            assert_eq!(
                (t.2.as_deref(), t.1.as_deref()),
                (Some(policy), Some(prio)),
                "{t:?} of {threads:?}"
            );
            assert_eq!(t.3, cpu.to_string(), "{t:?}");
        }
        // The signal thread was made before: it keeps the process's scheduling.
        let signals = threads
            .iter()
            .find(|t| t.0 == "signals")
            .expect("the signal thread");
        assert_eq!(signals.2.as_deref(), Some("0"), "{signals:?}");
    }
}
