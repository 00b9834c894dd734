//! The offline commands, run as the built binary.

mod common;

use std::process::{Command, Output};

use common::repo;

fn run(args: &[&str]) -> Output {
    run_with(args, &[])
}

/// Runs the binary with `args` and the environment variables `env` set.
fn run_with(args: &[&str], env: &[(&str, &str)]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_thrust_allocator"))
        .args(args)
        .current_dir(repo(""))
        .env("RUST_BACKTRACE", "1")
        .envs(env.iter().copied())
        .output()
        .expect("the binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A failure: exit code 2, one `error: …` line naming `what`, no panic or backtrace.
fn assert_user_error(args: &[&str], what: &str) {
    assert_user_error_with(args, &[], what);
}

/// [`assert_user_error`] with the environment variables `env` set.
fn assert_user_error_with(args: &[&str], env: &[(&str, &str)], what: &str) {
    let o = run_with(args, env);
    let err = stderr(&o);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{args:?}: exit {:?}, stderr {err}",
        o.status.code()
    );
    assert!(err.starts_with("error: "), "{args:?}: {err}");
    assert!(err.contains(what), "{args:?}: expected `{what}` in {err}");
    assert!(
        !err.contains("panicked") && !err.contains("stack backtrace"),
        "{args:?}: {err}"
    );
}

const PAPER: &[&str] = &[
    "allocate",
    "--params-file",
    "params/ukwial.yaml",
    "--wrench",
    "surge=300,sway=-50,yaw=10",
];

#[test]
fn allocate_prints_the_paper_example() {
    let o = run(PAPER);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    for (name, f) in [
        ("hfl", "67.471"),
        ("hfr", "103.957"),
        ("hrl", "-119.018"),
        ("hrr", "-52.411"),
    ] {
        let line = out
            .lines()
            .find(|l| l.starts_with(name))
            .unwrap_or_else(|| panic!("no {name} row in\n{out}"));
        assert!(line.contains(f), "{line}");
        assert!(
            line.contains("rev/s"),
            "the propeller curve is shown: {line}"
        );
    }
    assert!(out.contains("status: ok"), "{out}");
}

#[test]
fn allocate_json_has_the_documented_keys_and_values() {
    for method in ["qp", "wls", "pseudoinverse", "svd", "walsh"] {
        let mut args = PAPER.to_vec();
        args.extend(["--json", "--method", method]);
        let o = run(&args);
        assert!(o.status.success(), "{method}: {}", stderr(&o));
        let v: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("one JSON object");
        for key in [
            "method",
            "thrusters",
            "thrust",
            "command",
            "desired",
            "achieved",
            "unallocated",
            "saturated",
            "status",
        ] {
            assert!(v.get(key).is_some(), "{method}: key {key} missing in {v}");
        }
        assert_eq!(v["method"], method);
        assert_eq!(
            v["thrusters"],
            serde_json::json!(["hfl", "hfr", "hrl", "hrr", "vert"])
        );
        let f: Vec<f64> = v["thrust"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let exact = [
            67.47121031992477,
            103.95736110864667,
            -119.01760207250209,
            -52.410969356069344,
            0.0,
        ];
        for (a, b) in f.iter().zip(exact) {
            assert!((a - b).abs() < 1e-6, "{method}: {f:?}");
        }
        assert_eq!(v["desired"]["surge"], 300.0);
        assert_eq!(v["desired"]["heave"], 0.0, "DOFs left out are 0");
        assert!((v["achieved"]["yaw"].as_f64().unwrap() - 10.0).abs() < 1e-6);
        assert_eq!(v["status"], "ok");
        assert_eq!(
            v["saturated"],
            serde_json::json!([false, false, false, false, false])
        );
    }
}

#[test]
fn allocate_reports_saturation_and_null_commands_without_curve() {
    let dir = std::env::temp_dir().join(format!("rta-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let nocurve = dir.join("nocurve.yaml");
    let text = std::fs::read_to_string(repo("params/ukwial.yaml"))
        .unwrap()
        .replace("curve: ukwial_propeller", "curve: \"\"");
    std::fs::write(&nocurve, text).unwrap();
    let o = run(&[
        "allocate",
        "--params-file",
        nocurve.to_str().unwrap(),
        "--wrench",
        "surge=2000",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["status"], "saturated");
    assert_eq!(
        v["command"],
        serde_json::json!([null, null, null, null, null])
    );
    // 4 × 0.875 × 150 N = 525 N is the most surge there is.
    assert!(
        (v["achieved"]["surge"].as_f64().unwrap() - 525.0).abs() < 1e-6,
        "{v}"
    );
    assert!(
        (v["unallocated"]["surge"].as_f64().unwrap() - 1475.0).abs() < 1e-6,
        "{v}"
    );
    assert_eq!(
        v["saturated"],
        serde_json::json!([true, true, true, true, false])
    );
}

#[test]
fn inspect_prints_matrix_rank_walsh_and_ranges() {
    let o = run(&["inspect", "--params-file", "params/ukwial.yaml"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("rank: 4 of 4"), "{out}");
    assert!(out.contains("walsh: applies"), "{out}");
    assert!(
        out.contains("  W4 on {hfl, hfr, hrl, hrr}:\n    surge  =    0.8750 x row 1 [+ + - -]\n"),
        "{out}"
    );
    assert!(
        out.contains("    null space: row 0\n  W1 on {vert}:\n"),
        "{out}"
    );
    assert!(out.contains("surge       0.8750"), "{out}");
    let o = run(&[
        "inspect",
        "--params-file",
        "params/bluerov2_heavy.yaml",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["rank"], 6);
    // Horizontal {surge, sway, yaw} and vertical {heave, roll, pitch}, each a W4 group.
    assert_eq!(v["walsh_applies"], true, "{v}");
    assert_eq!(v["walsh_groups"][1]["order"], 4);
    assert_eq!(v["walsh_groups"][1]["dofs"][0]["dof"], "heave");
    assert_eq!(v["walsh_groups"][1]["dofs"][0]["walsh_row"], 0);
    let o = run(&[
        "inspect",
        "--params-file",
        "tests/data/sixteen_thrusters.yaml",
        "--json",
    ]);
    let u: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(u["walsh_applies"], false);
    assert!(
        u["walsh_reason"]
            .as_str()
            .unwrap()
            .contains("has 16 enabled thrusters"),
        "{u}"
    );
    // Four verticals push up 4 x the T200's largest force at 16 V (the 1900 us row of
    // data/t200/t200_16V.csv, kgf) at most, and down 4 x its 1100 us row.
    let sheet = std::fs::read_to_string(common::repo("data/t200/t200_16V.csv")).unwrap();
    let kgf = |line: &str| line.split(',').nth(5).unwrap().parse::<f64>().unwrap() * 9.80665;
    let rows: Vec<&str> = sheet.lines().skip(1).collect();
    let (down, up) = (kgf(rows[0]), kgf(rows[rows.len() - 1]));
    assert!(
        (v["attainable"]["heave"]["max"].as_f64().unwrap() - 4.0 * up).abs() < 1e-6,
        "{v}"
    );
    assert!(
        (v["attainable"]["heave"]["min"].as_f64().unwrap() - 4.0 * down).abs() < 1e-6,
        "{v}"
    );
}

#[test]
fn bad_params_file_is_an_error_naming_it() {
    assert_user_error(
        &[
            "allocate",
            "--params-file",
            "params/missing.yaml",
            "--wrench",
            "surge=1",
        ],
        "params/missing.yaml: cannot read",
    );
}

#[test]
fn bad_method_flag_is_an_error_naming_the_choices() {
    assert_user_error(
        &[
            "allocate",
            "--params-file",
            "params/ukwial.yaml",
            "--method",
            "magic",
            "--wrench",
            "surge=1",
        ],
        "method (\"magic\") is not a method; choose one of qp | wls",
    );
}

#[test]
fn wrench_with_uncontrolled_dof_is_an_error() {
    assert_user_error(
        &[
            "allocate",
            "--params-file",
            "params/ukwial.yaml",
            "--wrench",
            "roll=5",
        ],
        "roll is not controlled by this vehicle file",
    );
}

#[test]
fn wrench_with_unknown_dof_is_an_error() {
    assert_user_error(
        &[
            "allocate",
            "--params-file",
            "params/ukwial.yaml",
            "--wrench",
            "thrust=5",
        ],
        "`thrust` is not a DOF",
    );
}

#[test]
fn wrench_with_non_number_is_an_error() {
    assert_user_error(
        &[
            "allocate",
            "--params-file",
            "params/ukwial.yaml",
            "--wrench",
            "surge=abc",
        ],
        "surge = `abc` is not a number",
    );
}

#[test]
fn wrench_with_nan_is_an_error() {
    assert_user_error(
        &[
            "allocate",
            "--params-file",
            "params/ukwial.yaml",
            "--wrench",
            "surge=NaN",
        ],
        "surge (NaN) must be a finite number",
    );
}

#[test]
fn walsh_on_a_vehicle_without_structure_is_an_error() {
    assert_user_error(
        &[
            "allocate",
            "--params-file",
            "tests/data/sixteen_thrusters.yaml",
            "--method",
            "walsh",
            "--wrench",
            "surge=1",
        ],
        "cannot be used on this vehicle",
    );
}

#[test]
fn unknown_flag_is_a_usage_error() {
    let o = run(&[
        "allocate",
        "--params-file",
        "params/ukwial.yaml",
        "--wrench",
        "surge=1",
        "--bogus",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).starts_with("error: unexpected argument '--bogus'"),
        "{}",
        stderr(&o)
    );
}

/// The node's command line (`--ros-args …`): each bad argument is refused before the node
/// touches DDS.
#[cfg(feature = "node")]
mod node_arguments {
    use super::{assert_user_error_with, repo};

    /// [`assert_user_error_with`] on a DDS domain of this run and the loopback interface
    /// only, so that a binary that started anyway would meet no other run; `env` comes last
    /// and overrides either.
    fn assert_node_usage_error(args: &[&str], env: &[(&str, &str)], what: &str) {
        let domain = (100 + std::process::id() % 130).to_string();
        let mut all = vec![
            ("ROS_DOMAIN_ID", domain.as_str()),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
        ];
        all.extend_from_slice(env);
        assert_user_error_with(args, &all, what);
    }

    fn ukwial() -> String {
        repo("params/ukwial.yaml").display().to_string()
    }

    #[test]
    fn binary_rejects_an_unknown_ros_argument() {
        assert_node_usage_error(
            &["--ros-args", "--frobnicate"],
            &[],
            "unknown ROS argument '--frobnicate'",
        );
    }

    #[test]
    fn binary_rejects_a_flag_without_its_value() {
        assert_node_usage_error(
            &["--ros-args", "--params-file"],
            &[],
            "--params-file needs a value",
        );
    }

    #[test]
    fn binary_rejects_a_parameter_without_assignment() {
        assert_node_usage_error(&["--ros-args", "-p", "method=qp"], &[], "'method=qp'");
    }

    #[test]
    fn binary_rejects_a_parameter_value_that_is_not_yaml() {
        assert_node_usage_error(
            &["--ros-args", "-p", "weights:=[1, true]"],
            &[],
            "-p 'weights:=[1, true]'",
        );
    }

    #[test]
    fn binary_rejects_a_missing_params_file() {
        assert_node_usage_error(
            &["--ros-args", "--params-file", "/nonexistent/ukwial.yaml"],
            &[],
            "/nonexistent/ukwial.yaml",
        );
    }

    #[test]
    fn binary_rejects_an_invalid_parameter_override() {
        let file = ukwial();
        assert_node_usage_error(
            &[
                "--ros-args",
                "--params-file",
                &file,
                "-p",
                "method:=nonsense",
            ],
            &[],
            "method",
        );
    }

    #[test]
    fn binary_rejects_an_unknown_parameter() {
        let file = ukwial();
        assert_node_usage_error(
            &["--ros-args", "--params-file", &file, "-p", "no_such_key:=1"],
            &[],
            "no_such_key",
        );
    }

    #[test]
    fn binary_rejects_a_start_without_thrusters() {
        assert_node_usage_error(&["--ros-args"], &[], "thruster_names");
    }

    #[test]
    fn binary_rejects_an_unknown_log_level() {
        assert_node_usage_error(
            &["--ros-args", "--log-level", "loud"],
            &[],
            "--log-level 'loud'",
        );
    }

    #[test]
    fn binary_rejects_an_invalid_node_name() {
        assert_node_usage_error(
            &["--ros-args", "-r", "__node:=9lives"],
            &[],
            "__node:=9lives",
        );
    }

    #[test]
    fn binary_rejects_an_invalid_namespace() {
        assert_node_usage_error(&["--ros-args", "-r", "__ns:=/a//b"], &[], "__ns:=/a//b");
    }

    #[test]
    fn binary_rejects_a_remap_to_an_invalid_topic_name() {
        let file = ukwial();
        assert_node_usage_error(
            &[
                "--ros-args",
                "--params-file",
                &file,
                "-r",
                "wrench:=bad-name",
            ],
            &[],
            "wrench:=bad-name",
        );
    }

    #[test]
    fn binary_rejects_an_argument_outside_the_ros_scope() {
        assert_node_usage_error(&["--ros-args", "--", "stray"], &[], "'stray'");
    }

    #[test]
    fn binary_rejects_a_bad_ros_domain_id() {
        assert_node_usage_error(
            &["--ros-args"],
            &[("ROS_DOMAIN_ID", "abc")],
            "ROS_DOMAIN_ID 'abc'",
        );
    }
}
