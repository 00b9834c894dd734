//! A catalogue of bad configurations, through the built binary: each case is
//! `params/ukwial.yaml` with a second section that overrides one parameter (rcl applies
//! sections in file order), written to a file of its own. Both ways the binary reads a
//! params file must refuse it with exit code 2 and one `error: …` line naming the file,
//! the parameter path, the value and the reason: the node (`--ros-args --params-file`;
//! it fails before any DDS entity exists) and `inspect --params-file`.
//!
//! `config_errors.rs` checks each error's exact text at the `Config` level; this file checks
//! that what reaches the user from the binary keeps all three parts. The same file-level
//! hazards the fuzzer covers (YAML bombs, non-UTF-8, devices) are at the end.

use std::io::Read;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Longest the binary may take to refuse a file (it exits before any DDS traffic).
const EXIT_TIMEOUT: Duration = Duration::from_secs(20);

/// One bad configuration: the override section's lines (flat dotted names), and the three
/// parts its error must contain.
struct Case {
    name: &'static str,
    yaml: &'static str,
    key: &'static str,
    value: &'static str,
    reason: &'static str,
}

const fn case(
    name: &'static str,
    yaml: &'static str,
    key: &'static str,
    value: &'static str,
    reason: &'static str,
) -> Case {
    Case {
        name,
        yaml,
        key,
        value,
        reason,
    }
}

/// The catalogue. Counted in docs/reliability.md, "Bad input".
const CATALOGUE: &[Case] = &[
    // top-level choices and lists
    case(
        "method_unknown",
        "method: nonsense",
        "method",
        "\"nonsense\"",
        "is not a method; choose one of qp | wls | pseudoinverse | svd | walsh",
    ),
    case(
        "method_number",
        "method: 3",
        "method",
        "3",
        "must be a string",
    ),
    case(
        "saturation_unknown",
        "saturation: squash",
        "saturation",
        "\"squash\"",
        "is not a saturation policy",
    ),
    case(
        "dofs_unknown_name",
        "dofs: [surge, spin]",
        "dofs",
        "spin",
        "which is not a DOF",
    ),
    case(
        "dofs_repeated",
        "dofs: [surge, sway, heave, yaw, yaw]",
        "dofs",
        "yaw",
        "twice",
    ),
    case(
        "dofs_empty",
        "dofs: []",
        "dofs",
        "[]",
        "must list at least one DOF",
    ),
    case(
        "dofs_mixed_types",
        "dofs: [surge, 3]",
        "dofs",
        "[surge, 3]",
        "mixes types in one list",
    ),
    case(
        "dofs_a_string",
        "dofs: surge",
        "dofs",
        "\"surge\"",
        "must be",
    ),
    case(
        "dofs_nested_list",
        "dofs: [[surge], [sway]]",
        "dofs",
        "[[surge], [sway]]",
        "nested list",
    ),
    case(
        "svd_floor_above_one",
        "svd_floor: 1.5",
        "svd_floor",
        "1.5",
        "must be in [0, 1)",
    ),
    case(
        "svd_floor_negative",
        "svd_floor: -0.1",
        "svd_floor",
        "-0.1",
        "must be in [0, 1)",
    ),
    case(
        "wrench_timeout_zero",
        "wrench_timeout: 0.0",
        "wrench_timeout",
        "0 s",
        "must be greater than 0 s",
    ),
    case(
        "wrench_timeout_negative",
        "wrench_timeout: -1.0",
        "wrench_timeout",
        "-1 s",
        "must be greater than 0 s",
    ),
    case(
        "wrench_timeout_nan",
        "wrench_timeout: .nan",
        "wrench_timeout",
        "NaN",
        "must be a finite number",
    ),
    case(
        "wrench_timeout_a_string",
        "wrench_timeout: fast",
        "wrench_timeout",
        "\"fast\"",
        "must be a number",
    ),
    case(
        "wrench_timeout_null",
        "wrench_timeout: ~",
        "wrench_timeout",
        "null",
        "is empty (null)",
    ),
    case(
        "wrench_max_age_zero",
        "wrench_max_age: 0.0",
        "wrench_max_age",
        "0 s",
        "must be greater than 0 s and at most wrench_timeout (0.5 s)",
    ),
    case(
        "wrench_max_age_over_the_timeout",
        "wrench_max_age: 0.6",
        "wrench_max_age",
        "0.6 s",
        "must be greater than 0 s and at most wrench_timeout (0.5 s)",
    ),
    case(
        "realtime_priority_over_99",
        "realtime_priority: 100",
        "realtime_priority",
        "100",
        "must be 0 (off) or a SCHED_FIFO priority from 1 to 99",
    ),
    case(
        "realtime_priority_not_whole",
        "realtime_priority: 5.5",
        "realtime_priority",
        "5.5",
        "must be a whole number (integer)",
    ),
    case(
        "cpu_affinity_negative",
        "cpu_affinity: [1, -1]",
        "cpu_affinity",
        "-1",
        "must be a CPU number from 0 to 1023",
    ),
    case(
        "cpu_affinity_not_a_list",
        "cpu_affinity: 1",
        "cpu_affinity",
        "1",
        "a list of whole numbers",
    ),
    case(
        "dof_priority_negative",
        "dof_priority.yaw: -1.0",
        "dof_priority.yaw",
        "-1",
        "must be in (0, 1e4]",
    ),
    case(
        "dof_priority_zero",
        "dof_priority.heave: 0.0",
        "dof_priority.heave",
        "0",
        "must be in (0, 1e4]",
    ),
    case(
        "dof_priority_too_large",
        "dof_priority.surge: 1.0e5",
        "dof_priority.surge",
        "100000",
        "must be in (0, 1e4]",
    ),
    case(
        "body_frame_a_number",
        "body_frame: 3",
        "body_frame",
        "3",
        "must be a string",
    ),
    case(
        "publish_thruster_topics_a_number",
        "publish_thruster_topics: 1",
        "publish_thruster_topics",
        "1",
        "must be true or false (bool), not integer",
    ),
    case(
        "use_sim_time_a_string",
        "use_sim_time: \"yes\"",
        "use_sim_time",
        "\"yes\"",
        "must be true or false (bool), not string",
    ),
    case(
        "thruster_names_repeated",
        "thruster_names: [hfl, hfl, hrl, hrr, vert]",
        "thruster_names",
        "\"hfl\"",
        "appears twice",
    ),
    case(
        "thruster_names_not_a_ros_name",
        "thruster_names: [hfl, \"front left\", hrl, hrr, vert]",
        "thruster_names",
        "\"front left\"",
        "must be a ROS name",
    ),
    // thruster limits
    case(
        "max_thrust_not_above_min",
        "thrusters.hfl.max_thrust: -150.0",
        "thrusters.hfl.max_thrust",
        "-150 N",
        "must be",
    ),
    case(
        "max_thrust_negative",
        "thrusters.hfl.max_thrust: -5.0",
        "thrusters.hfl.max_thrust",
        "-5 N",
        "must be >= 0 N",
    ),
    case(
        "min_thrust_positive",
        "thrusters.hrr.min_thrust: 10.0",
        "thrusters.hrr.min_thrust",
        "10 N",
        "must be <= 0 N",
    ),
    case(
        "max_thrust_absurd",
        "thrusters.vert.max_thrust: 1.0e300",
        "thrusters.vert.max_thrust",
        "1e300 N",
        "is beyond 1e7 N",
    ),
    case(
        "max_thrust_infinite",
        "thrusters.hfl.max_thrust: .inf",
        "thrusters.hfl.max_thrust",
        "inf",
        "must be a finite number",
    ),
    case(
        "max_thrust_nan",
        "thrusters.hfl.max_thrust: .nan",
        "thrusters.hfl.max_thrust",
        "NaN",
        "must be a finite number",
    ),
    case(
        "max_thrust_a_string",
        "thrusters.hfl.max_thrust: lots",
        "thrusters.hfl.max_thrust",
        "\"lots\"",
        "must be a number (double), not string",
    ),
    case(
        "max_thrust_a_list",
        "thrusters.hfl.max_thrust: [1.0, 2.0]",
        "thrusters.hfl.max_thrust",
        "[1, 2]",
        "must be a number",
    ),
    case(
        "min_thrust_a_bool",
        "thrusters.hfr.min_thrust: true",
        "thrusters.hfr.min_thrust",
        "true",
        "must be a number",
    ),
    case(
        "weight_zero",
        "thrusters.hfr.weight: 0.0",
        "thrusters.hfr.weight",
        "0",
        "must be",
    ),
    case(
        "weight_absurd",
        "thrusters.vert.weight: 1.0e300",
        "thrusters.vert.weight",
        "1e300",
        "must be in [1e-6, 1e6]",
    ),
    case(
        "max_rate_negative",
        "thrusters.hfr.max_rate: -1.0",
        "thrusters.hfr.max_rate",
        "-1 N/s",
        "must be >= 0 N/s",
    ),
    case(
        "enabled_a_string",
        "thrusters.hfl.enabled: \"no\"",
        "thrusters.hfl.enabled",
        "\"no\"",
        "must be true or false (bool), not string",
    ),
    case(
        "curve_unit_a_number",
        "curves.ukwial_propeller.unit: 3",
        "curves.ukwial_propeller.unit",
        "3",
        "must be a string",
    ),
    // mountings
    case(
        "direction_zero",
        "thrusters.vert.direction: [0.0, 0.0, 0.0]",
        "thrusters.vert.direction",
        "[0, 0, 0]",
        "has zero length",
    ),
    case(
        "direction_two_numbers",
        "thrusters.vert.direction: [0.0, 1.0]",
        "thrusters.vert.direction",
        "[0, 1]",
        "must have 3 numbers, has 2",
    ),
    case(
        "direction_strings",
        "thrusters.vert.direction: [a, b, c]",
        "thrusters.vert.direction",
        "[\"a\", \"b\", \"c\"]",
        "must be",
    ),
    case(
        "position_in_millimetres",
        "thrusters.vert.position: [0.0, 0.0, 1.0e300]",
        "thrusters.vert.position",
        "[0, 0, 1e300]",
        "is beyond 1000 m",
    ),
    case(
        "position_four_numbers",
        "thrusters.vert.position: [0.0, 0.0, 0.0, 1.0]",
        "thrusters.vert.position",
        "[0, 0, 0, 1]",
        "must have 3 numbers, has 4",
    ),
    case(
        "effectiveness_all_zero",
        "thrusters.hfl.effectiveness: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
        "thrusters.hfl.effectiveness",
        "[0, 0, 0, 0, 0, 0]",
        "is all zeros",
    ),
    case(
        "effectiveness_too_short",
        "thrusters.hfl.effectiveness: [1.0, 0.0]",
        "thrusters.hfl.effectiveness",
        "[1, 0]",
        "must have 6 numbers",
    ),
    // curves
    case(
        "curve_undefined",
        "thrusters.hfl.curve: t300",
        "thrusters.hfl.curve",
        "\"t300\"",
        "names no curve; defined curves: ukwial_propeller",
    ),
    case(
        "curve_type_unknown",
        "curves.ukwial_propeller.type: cubic",
        "curves.ukwial_propeller.type",
        "\"cubic\"",
        "is not a curve type",
    ),
    case(
        "curve_k_reverse_zero",
        "curves.ukwial_propeller.k_reverse: 0.0",
        "curves.ukwial_propeller.k_reverse",
        "0",
        "must be greater than 0",
    ),
    case(
        "curve_k_forward_negative",
        "curves.ukwial_propeller.k_forward: -1.0",
        "curves.ukwial_propeller.k_forward",
        "-1",
        "must be greater than 0",
    ),
    case(
        "curve_deadband_negative",
        "curves.ukwial_propeller.deadband: -1.0",
        "curves.ukwial_propeller.deadband",
        "-1 N",
        "must be >= 0 N",
    ),
];

fn ukwial() -> String {
    std::fs::read_to_string(repo("params/ukwial.yaml")).expect("params/ukwial.yaml")
}

fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn dir() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("bad_configs");
    std::fs::create_dir_all(&d).expect("the catalogue's directory");
    d
}

/// `params/ukwial.yaml` and a `thrust_allocator` section with `lines` (4-space indented).
fn write_case(name: &str, lines: &str) -> PathBuf {
    let mut text = ukwial();
    text.push_str("thrust_allocator:\n  ros__parameters:\n");
    for l in lines.lines() {
        text.push_str(&format!("    {l}\n"));
    }
    write_bytes(name, text.as_bytes())
}

fn write_bytes(name: &str, bytes: &[u8]) -> PathBuf {
    let path = dir().join(format!("{name}.yaml"));
    std::fs::write(&path, bytes).expect("write the case's params file");
    path
}

/// Runs the binary (loopback-only DDS settings, in case a case were accepted), kills it
/// after [`EXIT_TIMEOUT`]; its exit code and stderr.
fn run(args: &[&str]) -> (Option<i32>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_thrust_allocator"))
        .args(args)
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .env(
            "ROS_DOMAIN_ID",
            (100 + std::process::id() % 130).to_string(),
        )
        .env("RUST_BACKTRACE", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let deadline = Instant::now() + EXIT_TIMEOUT;
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "{args:?}: still running after {EXIT_TIMEOUT:?} (the configuration was accepted?)"
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let mut err = String::new();
    child
        .stderr
        .take()
        .expect("stderr")
        .read_to_string(&mut err)
        .expect("read stderr");
    (status.code(), err)
}

/// Exit 2, one `error: ` line, no panic, and every part in it.
fn assert_refused(how: &str, code: Option<i32>, err: &str, parts: &[&str]) {
    assert_eq!(code, Some(2), "{how}: exit {code:?}, stderr: {err}");
    assert!(err.starts_with("error: "), "{how}: {err}");
    assert_eq!(err.lines().count(), 1, "{how}: not one line: {err}");
    assert!(!err.contains("panicked"), "{how}: {err}");
    for part in parts {
        assert!(err.contains(part), "{how}: `{part}` missing in: {err}");
    }
}

/// Both ways the binary reads a params file refuse it with every part in the message.
fn assert_binary_refuses(name: &str, path: &std::path::Path, parts: &[&str]) {
    let file = path.to_str().expect("a UTF-8 path");
    let mut all = vec![file];
    all.extend(parts);
    // Without the `node` feature the binary has no node to start.
    if cfg!(feature = "node") {
        let (code, err) = run(&["--ros-args", "--params-file", file]);
        assert_refused(&format!("{name} (node)"), code, &err, &all);
    }
    let (code, err) = run(&["inspect", "--params-file", file]);
    assert_refused(&format!("{name} (inspect)"), code, &err, &all);
}

#[test]
fn every_bad_configuration_of_the_catalogue_is_refused_naming_parameter_value_and_reason() {
    assert!(CATALOGUE.len() >= 40, "{} cases", CATALOGUE.len());
    let mut names: Vec<&str> = CATALOGUE.iter().map(|c| c.name).collect();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), CATALOGUE.len(), "case names repeat");
    // The base file itself is accepted, so each refusal is the case's own.
    let (code, err) = run(&[
        "inspect",
        "--params-file",
        repo("params/ukwial.yaml").to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let mut failures = Vec::new();
    for c in CATALOGUE {
        let path = write_case(c.name, c.yaml);
        // Each case's message must name the parameter as `key (value) reason`.
        let named = format!("{} (", c.key);
        let result = std::panic::catch_unwind(|| {
            assert_binary_refuses(c.name, &path, &[&named, c.value, c.reason])
        });
        if let Err(e) = result {
            let text = e
                .downcast_ref::<String>()
                .cloned()
                .unwrap_or_else(|| "?".into());
            failures.push(text);
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        CATALOGUE.len(),
        failures.join("\n")
    );
    println!(
        "bad configurations: {} cases, each refused by the node and by inspect",
        CATALOGUE.len()
    );
}

/// `-p` overrides are configurations too: the node names the override it came from.
#[cfg(feature = "node")]
#[test]
fn a_bad_override_is_refused_naming_the_flag_value_and_reason() {
    let file = repo("params/ukwial.yaml");
    let file = file.to_str().unwrap();
    for (rule, parts) in [
        (
            "method:=nonsense",
            &["-p method", "\"nonsense\"", "is not a method"][..],
        ),
        (
            "thrusters.hfl.max_thrust:=-5.0",
            &["-p thrusters.hfl.max_thrust", "-5 N", "must be >= 0 N"][..],
        ),
        (
            "wrench_timeout:=[1, true]",
            &["-p 'wrench_timeout:=[1, true]'", "mixes types"][..],
        ),
    ] {
        let (code, err) = run(&["--ros-args", "--params-file", file, "-p", rule]);
        assert_refused(rule, code, &err, parts);
    }
}

/// The file-level hazards: no parameter to name, so the error names the file and the
/// reason (and where in the file, for YAML).
#[test]
fn broken_params_files_are_refused_naming_the_file_and_the_reason() {
    let bomb = {
        let anchor = vec!["1"; 4000].join(", ");
        let refs = vec!["*w"; 4000].join(", ");
        format!("w: &w [{anchor}]\nthrust_allocator:\n  ros__parameters:\n    x: [{refs}]\n")
    };
    let mut not_utf8 = ukwial().into_bytes();
    not_utf8.extend(b"thrust_allocator:\n  ros__parameters:\n    body_frame: \xff\n");
    let cases: Vec<(&str, Vec<u8>, Vec<&str>)> = vec![
        (
            "yaml_syntax",
            b"thrust_allocator:\n  ros__parameters:\n    method: [qp\n".to_vec(),
            vec!["invalid YAML:", "line"],
        ),
        (
            "yaml_bomb",
            bomb.into_bytes(),
            vec!["invalid YAML:", "more than 100000 values (MAX_YAML_VALUES"],
        ),
        (
            "not_utf8",
            not_utf8,
            vec!["invalid YAML: not UTF-8 text (invalid utf-8 sequence"],
        ),
        (
            "no_section",
            b"other_node:\n  ros__parameters:\n    method: qp\n".to_vec(),
            vec!["no parameters for node /thrust_allocator"],
        ),
        (
            "not_a_map",
            b"- a\n- b\n".to_vec(),
            vec!["invalid YAML: a params file must be a map"],
        ),
    ];
    for (name, bytes, parts) in cases {
        let path = write_bytes(name, &bytes);
        assert_binary_refuses(name, &path, &parts);
    }
    // A device is read through the size cap, not without end.
    let (code, err) = run(&["inspect", "--params-file", "/dev/zero"]);
    assert_refused(
        "/dev/zero",
        code,
        &err,
        &["/dev/zero: cannot read: larger than the 4 MiB cap"],
    );
}
