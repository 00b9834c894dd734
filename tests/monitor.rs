//! `thrust_allocator monitor` against a running node, over real DDS.
//!
//! The live view runs in tmux (a detached session on a socket of its own, `tmux -L`), the
//! test reads the screen with `tmux capture-pane -p` and types with `tmux send-keys`,
//! while a probe (`support::Probe`) publishes wrenches to the node and records what the
//! node publishes, so that every number on the screen is compared with the node's own.
//! `--once --json` is compared with the node's messages and with `allocate --json` for the
//! same wrench. Run inside `tests/ros2/netns.sh` (as `tests/run.sh` does): DDS stays on
//! loopback. Needs tmux (`tests/ros2/setup_env.sh` installs it when missing).

#![cfg(feature = "node")]

#[allow(dead_code)]
mod support;

use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use ros2_client::ParameterValue;
use rov_thrust_allocator::ros::{self, msgs::*};
use serde_json::Value;
use support::{
    binary, domain_id, network, qos, ukwial, unique_ns, wrench, Probe, DISCOVERY_TIMEOUT, REPUBLISH,
};

/// Body frame of params/ukwial.yaml.
const FRAME: &str = "base_link_frd";
/// Paper example 1: surge 300 N, sway −50 N, yaw 10 N·m.
const PAPER: [f64; 6] = [300.0, -50.0, 0.0, 0.0, 0.0, 10.0];
/// The live view runs against BlueROV2 Heavy (6 DOFs, 8 thrusters, PWM commands) with the
/// first thruster's weight 2 ([`heavy_unequal_weights`]), so that the node refuses `walsh`
/// for it (Walsh is the equal-weights solution).
const HEAVY_FRAME: &str = "base_link";
/// Within its limits.
const HEAVY_OK: [f64; 6] = [30.0, 0.0, 10.0, 0.0, 0.0, 2.0];
/// Beyond them (the README's saturated example).
const HEAVY_TOO_MUCH: [f64; 6] = [150.0, 0.0, 50.0, 0.0, 0.0, 5.0];
const DOFS: [&str; 6] = ["surge", "sway", "heave", "roll", "pitch", "yaw"];
/// Width and height of the tmux window (a long refusal reason wraps onto more lines).
const COLUMNS: u16 = 250;
const ROWS: u16 = 40;
/// Longest wait for the screen to show something the node has already published (the
/// monitor's own discovery included).
const SCREEN_TIMEOUT: Duration = Duration::from_secs(20);

fn params(file: &str) -> String {
    format!("{}/params/{file}", env!("CARGO_MANIFEST_DIR"))
}

/// params/bluerov2_heavy.yaml with `weight: 2.0` for its first thruster, written to a file of
/// this test run; `walsh` applies to the shipped file, and refuses this one.
fn heavy_unequal_weights() -> String {
    let text = std::fs::read_to_string(params("bluerov2_heavy.yaml")).expect("read the Heavy");
    let at = text
        .find("weight: 1.0")
        .expect("the Heavy's first thruster has weight: 1.0");
    let changed = format!(
        "{}weight: 2.0{}",
        &text[..at],
        &text[at + "weight: 1.0".len()..]
    )
    // The copy lives elsewhere: its T200 tables by absolute path.
    .replace(
        "file: ../data/",
        &format!("file: {}/data/", env!("CARGO_MANIFEST_DIR")),
    );
    let path =
        std::env::temp_dir().join(format!("rov_monitor_heavy_w2_{}.yaml", std::process::id()));
    std::fs::write(&path, changed).expect("write the test vehicle");
    path.display().to_string()
}

fn node_args(ns: &str, name: &str, params_file: &str) -> Vec<String> {
    [
        "--ros-args",
        "--params-file",
        params_file,
        "-r",
        &format!("__ns:=/{ns}"),
        "-r",
        &format!("__node:={name}"),
        "--log-level",
        "error",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn start_node(ns: &str, name: &str, params_file: &str) -> ros::NodeHandle {
    ros::spawn(node_args(ns, name, params_file), network())
        .unwrap_or_else(|e| panic!("node did not start: {e}"))
}

// ------------------------------------------------------------------------------------ tmux

/// A tmux server of its own, with one window running the monitor; killed on drop.
struct Tmux {
    socket: String,
}

impl Tmux {
    fn tmux(&self, args: &[&str]) -> Output {
        Command::new("tmux")
            .args(["-L", &self.socket, "-f", "/dev/null"])
            .args(args)
            .output()
            .unwrap_or_else(|e| {
                panic!("cannot run tmux ({e}); tests/ros2/setup_env.sh installs it (apt-get install tmux)")
            })
    }

    /// Starts `thrust_allocator monitor ARGS` in a detached `COLUMNS`×`ROWS` window; the pane
    /// stays after the monitor exits, so that its exit status and screen can be read.
    fn monitor(test: &str, args: &[&str]) -> Tmux {
        let t = Tmux {
            socket: format!("rov_monitor_{}_{test}", std::process::id()),
        };
        let _ = std::fs::remove_file(t.status_file());
        // The pane's shell writes the monitor's exit status to a file: tmux's own
        // `pane_dead_status` stayed empty in about 1 run in 6 (the pane dead, no status after
        // 5 s), so the test reads it from the shell instead.
        let command = format!(
            "env ROS_DOMAIN_ID={} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST {} monitor {}; echo $? > {}",
            domain_id(),
            env!("CARGO_BIN_EXE_thrust_allocator"),
            args.join(" "),
            t.status_file().display()
        );
        let (x, y) = (COLUMNS.to_string(), ROWS.to_string());
        let out = t.tmux(&[
            "new-session",
            "-d",
            "-s",
            "mon",
            "-x",
            &x,
            "-y",
            &y,
            &command,
            ";",
            "set-option",
            "-t",
            "mon",
            "remain-on-exit",
            "on",
        ]);
        assert!(
            out.status.success(),
            "tmux new-session failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        t
    }

    fn screen(&self) -> String {
        let out = self.tmux(&["capture-pane", "-p", "-t", "mon"]);
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    fn keys(&self, keys: &[&str]) {
        let mut args = vec!["send-keys", "-t", "mon"];
        args.extend_from_slice(keys);
        assert!(
            self.tmux(&args).status.success(),
            "tmux send-keys {keys:?} failed"
        );
    }

    /// Where the pane's shell writes the monitor's exit status.
    fn status_file(&self) -> PathBuf {
        std::env::temp_dir().join(format!("{}.status", self.socket))
    }

    /// The monitor's exit status, as the pane's shell saw it (`signal N` for a signal).
    fn exit_status(&self) -> String {
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            let text = std::fs::read_to_string(self.status_file()).unwrap_or_default();
            if text.ends_with('\n') {
                let code: i32 = text.trim().parse().expect("an exit status");
                return if code > 128 {
                    format!("signal {}", code - 128)
                } else {
                    code.to_string()
                };
            }
            assert!(
                Instant::now() < deadline,
                "the monitor's exit status never came (pane: dead {}):\n{}",
                self.pane("#{pane_dead}"),
                self.screen()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn pane(&self, format: &str) -> String {
        let out = self.tmux(&["display-message", "-p", "-t", "mon", format]);
        String::from_utf8_lossy(&out.stdout).trim().to_string()
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.tmux(&["kill-server"]);
        let _ = std::fs::remove_file(self.status_file());
    }
}

/// The screen line that contains `what` (its first), or "".
fn line<'a>(screen: &'a str, what: &str) -> &'a str {
    screen.lines().find(|l| l.contains(what)).unwrap_or("")
}

/// Publishes `msg` every [`REPUBLISH`] (when given) and reads the screen until `ok` holds;
/// panics with `what` and the last screen after `timeout`.
fn until_screen(
    t: &Tmux,
    p: &mut Probe,
    msg: Option<&WrenchStamped>,
    what: &str,
    mut ok: impl FnMut(&str, &mut Probe) -> bool,
) -> String {
    let deadline = Instant::now() + SCREEN_TIMEOUT;
    let mut next_read = Instant::now();
    loop {
        if let Some(m) = msg {
            let _ = p.wrench.publish(m.clone());
        }
        p.pump();
        if Instant::now() >= next_read {
            let s = t.screen();
            if ok(&s, p) {
                return s;
            }
            if Instant::now() >= deadline {
                panic!("{what} within {SCREEN_TIMEOUT:?}; the screen:\n{s}");
            }
            next_read = Instant::now() + Duration::from_millis(200);
        }
        std::thread::sleep(REPUBLISH);
    }
}

/// The line of thruster `index` (its key, `1` for the first, then its name).
fn thruster<'a>(screen: &'a str, index: usize, name: &str) -> &'a str {
    line(screen, &format!(" {}  {name} ", index + 1))
}

/// The word after `label` on a line.
fn after<'a>(l: &'a str, label: &str) -> Option<&'a str> {
    l.split_once(label)?.1.split_whitespace().next()
}

fn f3(x: f64) -> String {
    format!("{x:.3}")
}

/// `allocate --json` on a params file, for the non-zero components of `w`.
fn allocate(params_file: &str, w: &[f64; 6]) -> Value {
    let wrench: Vec<String> = DOFS
        .iter()
        .zip(w)
        .filter(|(_, v)| **v != 0.0)
        .map(|(d, v)| format!("{d}={v}"))
        .collect();
    let out = Command::new(env!("CARGO_BIN_EXE_thrust_allocator"))
        .args([
            "allocate",
            "--params-file",
            params_file,
            "--json",
            "--wrench",
            &wrench.join(","),
        ])
        .output()
        .expect("run allocate");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("allocate --json is JSON")
}

fn double(v: ParameterValue) -> f64 {
    match v {
        ParameterValue::Double(d) => d,
        other => panic!("not a double: {other:?}"),
    }
}

// ----------------------------------------------------------------------------------- tests

#[test]
fn live_view_shows_the_nodes_numbers_switches_method_and_shows_a_refusal() {
    let ns = unique_ns("monitor_tui");
    let heavy = heavy_unequal_weights();
    let node = start_node(&ns, "thrust_allocator", &heavy);
    let mut p = Probe::new(&ns, qos());
    let t = Tmux::monitor("tui", &["--namespace", &format!("/{ns}")]);

    // A wrench within the limits: every thruster's thrust and command as the node published
    // them, and as `allocate` computes them; the limits as the node's parameters say.
    let msg = wrench(10, HEAVY_OK, HEAVY_FRAME);
    let cmd = p.command_for(&msg, "no thrust_command for the first wrench");
    let status = p.status_for(
        msg.header.stamp,
        "no allocation_status for the first wrench",
    );
    assert_eq!(
        status.status,
        AllocationStatus::STATUS_OK,
        "{}",
        status.status_text
    );
    let offline = allocate(&heavy, &HEAVY_OK);
    // The limits in force, as the status carries them (the measured curves' at the supply
    // voltage, inside the thrusters' parameters, which default to the curves' widest).
    let limits: Vec<(f64, f64)> = status
        .min_thrust
        .iter()
        .copied()
        .zip(status.max_thrust.iter().copied())
        .collect();
    assert_eq!(limits.len(), cmd.name.len());
    for (n, &(lo, hi)) in cmd.name.iter().zip(&limits) {
        let (plo, phi) = (
            double(p.get(&format!("thrusters.{n}.min_thrust"))),
            double(p.get(&format!("thrusters.{n}.max_thrust"))),
        );
        assert!(
            plo <= lo && hi <= phi,
            "{n}: [{lo}, {hi}] not inside [{plo}, {phi}]"
        );
    }
    let first = &cmd.name[0];
    let screen = until_screen(
        &t,
        &mut p,
        Some(&msg),
        "the screen never showed the first wrench",
        |s, _| {
            line(s, " surge ").contains(&f3(HEAVY_OK[0]))
                && thruster(s, 0, first).contains(&f3(cmd.thrust[0]))
                && thruster(s, 0, first).contains(&f3(limits[0].0))
        },
    );
    for (i, name) in cmd.name.iter().enumerate() {
        let l = thruster(&screen, i, name);
        let expected = [
            f3(cmd.thrust[i]),
            f3(offline["thrust"][i].as_f64().unwrap()),
            f3(cmd.command[i]),
            cmd.command_unit[i].clone(),
            f3(limits[i].0),
            f3(limits[i].1),
        ];
        for e in &expected {
            assert!(
                l.contains(e.as_str()),
                "thruster {name}: {e} not on its line `{l}`"
            );
        }
        assert!(!l.contains("SAT") && !l.contains("OFF"), "{l}");
    }
    for (i, dof) in DOFS.iter().enumerate() {
        let l = line(&screen, &format!(" {dof} "));
        for v in [
            status.desired.to_array()[i],
            status.achieved.to_array()[i],
            status.unallocated.to_array()[i],
        ] {
            assert!(l.contains(&f3(v)), "{dof}: {} not on `{l}`", f3(v));
        }
        assert!(!l.contains("SAT"), "{l}");
    }
    assert!(
        line(&screen, "method wls").contains("status ok | "),
        "{screen}"
    );

    // Rate and watchdog come from the node's 1 Hz /diagnostics: the screen shows the values
    // of one of the last two the node published.
    let mut diagnostics: support::Recorder<DiagnosticArray> = support::recorder(
        &mut p.node,
        "/diagnostics",
        "diagnostic_msgs",
        "DiagnosticArray",
    );
    let ours = |d: &DiagnosticArray, key: &str| -> Option<String> {
        let s = d
            .status
            .iter()
            .find(|s| s.name == "thrust_allocator: allocation")?;
        Some(s.values.iter().find(|kv| kv.key == key)?.value.clone())
    };
    let mut shown_rate = 0.0;
    until_screen(
        &t,
        &mut p,
        Some(&msg),
        "the screen never showed the node's input rate and watchdog",
        |s, _| {
            diagnostics.pump();
            let l = line(s, " input ");
            let Some(rate) = after(l, " input ").and_then(|r| r.parse::<f64>().ok()) else {
                return false;
            };
            shown_rate = rate;
            let published: Vec<(String, String)> = diagnostics
                .got
                .iter()
                .rev()
                .take(2)
                .filter_map(|(_, d)| Some((ours(d, "input_rate_hz")?, ours(d, "watchdog")?)))
                .collect();
            rate > 2.0
                && l.contains("watchdog ok")
                && published.iter().any(|(r, w)| {
                    r.parse::<f64>()
                        .is_ok_and(|r| format!("{r:.1}") == format!("{rate:.1}"))
                        && l.contains(&format!("watchdog {w}"))
                })
        },
    );
    assert!(
        shown_rate < 200.0,
        "input rate {shown_rate} Hz while wrenches go out every 50 ms"
    );

    // Beyond the limits: the saturated DOFs and the thrusters at their limits are marked.
    let big = wrench(20, HEAVY_TOO_MUCH, HEAVY_FRAME);
    let big_cmd = p.command_for(&big, "no thrust_command for the saturating wrench");
    let big_status = p.status_for(
        big.header.stamp,
        "no allocation_status for the saturating wrench",
    );
    assert_eq!(big_status.status, AllocationStatus::STATUS_SATURATED);
    let screen = until_screen(
        &t,
        &mut p,
        Some(&big),
        "the screen never showed the saturating wrench",
        |s, _| {
            line(s, " surge ").contains(&f3(HEAVY_TOO_MUCH[0]))
                && line(s, " heave ").contains(&f3(HEAVY_TOO_MUCH[2]))
        },
    );
    let mut marked = 0;
    for (i, dof) in DOFS.iter().enumerate() {
        let l = line(&screen, &format!(" {dof} "));
        let (d, a, u) = (
            big_status.desired.to_array()[i],
            big_status.achieved.to_array()[i],
            big_status.unallocated.to_array()[i],
        );
        for v in [d, a, u] {
            assert!(l.contains(&f3(v)), "{dof}: {} not on `{l}`", f3(v));
        }
        let saturated = u.abs() > 1e-6 * (1.0 + d.abs());
        assert_eq!(
            l.trim_end_matches([' ', '│']).ends_with("SAT"),
            saturated,
            "{dof}: unallocated {u}: `{l}`"
        );
        marked += usize::from(saturated);
    }
    assert!(marked > 0, "no DOF saturated: {big_status:?}");
    assert!(
        line(&screen, "method wls").contains("status saturated"),
        "{screen}"
    );
    for (i, name) in big_cmd.name.iter().enumerate() {
        let l = thruster(&screen, i, name);
        assert!(l.contains(&f3(big_cmd.thrust[i])), "{name}: `{l}`");
        assert_eq!(
            l.contains("SAT"),
            big_cmd.saturated[i],
            "{name}: saturated {} but `{l}`",
            big_cmd.saturated[i]
        );
    }
    assert!(
        big_cmd.saturated.iter().any(|s| *s),
        "the wrench saturates no thruster: {big_cmd:?}"
    );

    // `m` twice: the node's method becomes pseudoinverse, then svd, and the screen shows it.
    for method in ["pseudoinverse", "svd"] {
        t.keys(&["m"]);
        let screen = until_screen(
            &t,
            &mut p,
            Some(&big),
            &format!("the method never became {method} on screen"),
            |s, _| {
                line(s, " status ").contains(&format!("method {method} "))
                    && s.contains(&format!("method = {method}: accepted by the node"))
            },
        );
        let used = p.until(
            Some(&big),
            support::FOLLOW_UP_TIMEOUT,
            "no allocation_status with the new method reached the probe",
            |p| {
                p.statuses
                    .got
                    .iter()
                    .rev()
                    .find(|(_, s)| s.method == method)
                    .map(|(_, s)| s.method_used.clone())
            },
        );
        assert!(
            line(&screen, " status ").contains(&format!("(used: {used})")),
            "{screen}"
        );
        assert_eq!(p.get("method"), ParameterValue::String(method.into()));
    }

    // `m` again asks for walsh, which the node refuses for this vehicle (unequal weights): its
    // reason is shown.
    t.keys(&["m"]);
    let screen = until_screen(
        &t,
        &mut p,
        Some(&big),
        "no refusal on screen after m",
        |s, _| s.contains("refused by the node"),
    );
    let refused = p.set("method", ParameterValue::String("walsh".into()));
    assert!(
        !refused.successful,
        "the node accepted walsh for BlueROV2 Heavy"
    );
    let at = screen
        .lines()
        .position(|l| l.contains("refused by the node"))
        .unwrap();
    let shown: String = screen
        .lines()
        .skip(at)
        .collect::<String>()
        .split_whitespace()
        .collect();
    let expected: String = format!("! method = walsh refused by the node: {}", refused.reason)
        .split_whitespace()
        .collect();
    let shown: String = shown.replace('│', "");
    assert!(
        shown.contains(&expected),
        "the node's reason `{}` is not on screen:\n{screen}",
        refused.reason
    );
    assert_eq!(p.get("method"), ParameterValue::String("svd".into()));

    // A thruster key: the first thruster off, marked OFF.
    t.keys(&["1"]);
    let screen = until_screen(
        &t,
        &mut p,
        Some(&big),
        "the first thruster never showed OFF",
        |s, _| thruster(s, 0, first).contains("OFF"),
    );
    assert!(
        screen.contains(&format!(
            "thrusters.{first}.enabled = false: accepted by the node"
        )),
        "{screen}"
    );
    assert_eq!(
        p.get(&format!("thrusters.{first}.enabled")),
        ParameterValue::Boolean(false)
    );

    // The node goes away: no stale numbers shown as live.
    node.shutdown().expect("node shutdown");
    let screen = until_screen(
        &t,
        &mut p,
        None,
        "no `no data` line after the node stopped",
        |s, _| s.contains(&format!("no data from /{ns}/thrust_allocator")),
    );
    assert!(line(&screen, " surge ").is_empty(), "{screen}");

    // `q` quits with status 0 and leaves the alternate screen.
    t.keys(&["q"]);
    let deadline = Instant::now() + Duration::from_secs(5);
    while t.pane("#{pane_dead}") != "1" {
        assert!(
            Instant::now() < deadline,
            "the monitor did not quit on q:\n{}",
            t.screen()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(t.exit_status(), "0");
    assert_eq!(
        t.pane("#{alternate_on}"),
        "0",
        "the terminal was left on the alternate screen"
    );
}

#[test]
fn live_view_without_a_node_says_no_data_and_ctrl_c_restores_the_terminal() {
    let ns = unique_ns("monitor_nobody");
    let t = Tmux::monitor(
        "nobody",
        &["--namespace", &format!("/{ns}"), "--node-name", "ghost"],
    );
    let deadline = Instant::now() + SCREEN_TIMEOUT;
    loop {
        let s = t.screen();
        if s.contains(&format!("no data from /{ns}/ghost")) {
            assert_eq!(
                t.pane("#{alternate_on}"),
                "1",
                "the live view is not on the alternate screen"
            );
            break;
        }
        assert!(Instant::now() < deadline, "no `no data` line:\n{s}");
        std::thread::sleep(Duration::from_millis(100));
    }
    t.keys(&["C-c"]);
    let deadline = Instant::now() + Duration::from_secs(5);
    while t.pane("#{pane_dead}") != "1" {
        assert!(
            Instant::now() < deadline,
            "the monitor did not quit on Ctrl-C:\n{}",
            t.screen()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(t.exit_status(), "0");
    assert_eq!(
        t.pane("#{alternate_on}"),
        "0",
        "the terminal was left on the alternate screen"
    );
}

#[test]
fn once_json_is_one_snapshot_of_the_nodes_numbers() {
    let ns = unique_ns("monitor_once");
    let node = start_node(&ns, "mon_once", &ukwial());
    let mut p = Probe::new(&ns, qos());
    let msg = wrench(30, PAPER, FRAME);
    let cmd = p.command_for(&msg, "no thrust_command for the paper wrench");
    let status = p.status_for(
        msg.header.stamp,
        "no allocation_status for the paper wrench",
    );
    let mut child = binary()
        .args([
            "monitor",
            "--once",
            "--json",
            "--namespace",
            &format!("/{ns}"),
            "--node-name",
            "mon_once",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start monitor --once");
    // Wrenches keep flowing while it looks.
    let deadline = Instant::now() + DISCOVERY_TIMEOUT;
    while child.try_wait().expect("wait for the monitor").is_none() {
        assert!(
            Instant::now() < deadline,
            "monitor --once did not exit within {DISCOVERY_TIMEOUT:?}"
        );
        let _ = p.wrench.publish(msg.clone());
        std::thread::sleep(REPUBLISH);
    }
    let out = child.wait_with_output().expect("monitor output");
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.trim().lines().count(), 1, "one JSON line: {text}");
    let snap: Value = serde_json::from_str(&text).expect("JSON");
    assert_eq!(snap["node"], format!("/{ns}/mon_once"));
    assert_eq!(snap["live"], true);
    assert_eq!(snap["method"], "wls");
    assert_eq!(snap["method_used"], status.method_used);
    assert_eq!(snap["status"], "ok");
    assert_eq!(snap["status_text"], status.status_text);
    assert_eq!(snap["watchdog"], "ok", "{snap}");
    assert!(
        snap["input_rate_hz"].as_f64().is_some_and(|r| r > 0.0),
        "{snap}"
    );
    let offline = allocate(&ukwial(), &PAPER);
    let thrusters = snap["thrusters"].as_array().expect("thrusters");
    assert_eq!(thrusters.len(), cmd.name.len());
    for (i, th) in thrusters.iter().enumerate() {
        assert_eq!(th["name"], cmd.name[i]);
        let near = |key: &str, want: f64| th[key].as_f64().is_some_and(|v| (v - want).abs() < 1e-9);
        assert!(
            near("thrust", cmd.thrust[i]),
            "{th} vs the node's {}",
            cmd.thrust[i]
        );
        assert!(
            near("command", cmd.command[i]),
            "{th} vs the node's {}",
            cmd.command[i]
        );
        assert_eq!(th["command_unit"], cmd.command_unit[i]);
        let f = offline["thrust"][i].as_f64().unwrap();
        assert!(
            (th["thrust"].as_f64().unwrap() - f).abs() < 1e-9,
            "{th} vs allocate {f}"
        );
        assert_eq!(
            th["min_thrust"],
            offline_limit(&cmd.name[i], "min_thrust"),
            "{th}"
        );
        assert_eq!(
            th["max_thrust"],
            offline_limit(&cmd.name[i], "max_thrust"),
            "{th}"
        );
        assert_eq!(th["saturated"], false);
        assert_eq!(th["enabled"], true);
    }
    let dofs = snap["dofs"].as_object().expect("dofs");
    assert_eq!(
        dofs.keys().collect::<Vec<_>>(),
        ["surge", "sway", "heave", "yaw"]
    );
    for (dof, i) in [("surge", 0), ("sway", 1), ("heave", 2), ("yaw", 5)] {
        assert_eq!(dofs[dof]["desired"].as_f64(), Some(PAPER[i]));
        let achieved = dofs[dof]["achieved"].as_f64().unwrap();
        assert!(
            (achieved - status.achieved.to_array()[i]).abs() < 1e-9,
            "{dof}: {achieved}"
        );
        assert_eq!(dofs[dof]["saturated"], false);
    }
    node.shutdown().expect("node shutdown");
}

/// A limit of params/ukwial.yaml, as the file gives it.
fn offline_limit(thruster: &str, key: &str) -> Value {
    let text = std::fs::read_to_string(ukwial()).unwrap();
    let yaml: serde_yaml::Value = serde_yaml::from_str(&text).unwrap();
    let v = &yaml["/**"]["ros__parameters"]["thrusters"][thruster][key];
    Value::from(
        v.as_f64()
            .unwrap_or_else(|| panic!("{thruster}.{key} in ukwial.yaml")),
    )
}

#[test]
fn once_without_a_node_is_an_error_naming_it() {
    let ns = unique_ns("monitor_none");
    let started = Instant::now();
    let out = binary()
        .args([
            "monitor",
            "--once",
            "--json",
            "--namespace",
            &format!("/{ns}"),
            "--timeout",
            "1",
        ])
        .output()
        .expect("run monitor");
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with(&format!(
            "error: no data from /{ns}/thrust_allocator within 1 s"
        )),
        "{err}"
    );
    assert!(
        started.elapsed() < Duration::from_secs(10),
        "the 1 s timeout took {:?}",
        started.elapsed()
    );
}

#[test]
fn monitor_flags_are_checked_before_dds() {
    for (args, expected) in [
        (
            vec!["--once", "--timeout", "0"],
            "error: --timeout: 0 s must be a positive number of seconds",
        ),
        (
            vec!["--once", "--timeout", "nan"],
            "error: --timeout: NaN s must be a positive number of seconds",
        ),
        (
            vec!["--once", "--namespace", "/1rov"],
            "error: --namespace: `/1rov`: ",
        ),
        (
            vec!["--once", "--node-name", "a/b"],
            "error: --node-name: `a/b`: ",
        ),
        (
            vec!["--json"],
            "error: the following required arguments were not provided:",
        ),
    ] {
        let out = binary()
            .arg("monitor")
            .args(&args)
            .output()
            .expect("run monitor");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.starts_with(expected), "{args:?}: {err}");
    }
    let help = binary().args(["--help"]).output().expect("run --help");
    let text = String::from_utf8_lossy(&help.stdout);
    assert!(
        text.contains("monitor") && text.contains("Live terminal view"),
        "{text}"
    );
}
