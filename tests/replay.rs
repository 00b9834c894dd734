//! `thrust_allocator replay`, run as the built binary on bags written by the real `rosbags`
//! Python package (tests/replay/make_bags.py) in both storages, and its written bag read
//! back with `rosbags` (tests/replay/read_bag.py) with the types of msgs/msg/*.msg.
//!
//! Needs the test venv (tests/ros2/setup_env.sh installs `rosbags` into it; `ROS2_VENV`
//! picks another one).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use common::repo;
use serde_json::Value;

const HEAVY: &str = "params/bluerov2_heavy.yaml";

fn python() -> PathBuf {
    let venv = std::env::var_os("ROS2_VENV")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo("target/ros2-venv"));
    let py = venv.join("bin/python");
    assert!(
        py.exists(),
        "{} is missing: run tests/ros2/setup_env.sh (it installs rosbags) or set ROS2_VENV",
        py.display()
    );
    py
}

/// The bags of make_bags.py, written once per test process.
fn bags() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = repo(&format!("target/replay-tests/{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let o = Command::new(python())
            .arg(repo("tests/replay/make_bags.py"))
            .arg(&dir)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "make_bags.py: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        dir
    })
}

fn bag(name: &str) -> String {
    bags().join(name).to_string_lossy().into_owned()
}

fn scratch(name: &str) -> PathBuf {
    bags().join(name)
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_thrust_allocator"))
        .args(args)
        .current_dir(repo(""))
        .env("RUST_BACKTRACE", "1")
        .output()
        .expect("the binary runs")
}

fn ok_json(args: &[&str]) -> Value {
    let o = run(args);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("JSON")
}

/// exit 2, one `error:` naming `what`, no panic.
fn assert_user_error(args: &[&str], what: &str) {
    let o = run(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.starts_with("error: "), "{args:?}: {err}");
    assert!(err.contains(what), "{args:?}: expected `{what}` in {err}");
    assert!(!err.contains("panicked"), "{err}");
}

fn jsonl(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn mcap_and_sqlite3_bags_of_the_same_dive_give_the_same_report() {
    let mut reports = Vec::new();
    for storage in ["mcap", "sqlite3"] {
        let b = bag(&format!("dive_{storage}"));
        let v = ok_json(&[
            "replay",
            &b,
            "--params-file",
            HEAVY,
            "--method",
            "wls",
            "--method",
            "pseudoinverse",
            "--json",
        ]);
        assert_eq!(v["storage"], storage);
        assert_eq!(v["topic"], "/wrench");
        assert_eq!(v["wrenches"], 200);
        // NaN (40), frame odom (41), the 4-byte message (77); the empty frame (42) passes.
        assert_eq!(v["rejected"], 3, "{v:#}");
        let reasons = v["rejected_reasons"].to_string();
        assert!(reasons.contains("force.z is NaN"), "{reasons}");
        assert!(reasons.contains("frame_id 'odom'"), "{reasons}");
        assert!(reasons.contains("undecodable"), "{reasons}");
        for m in ["wls", "pseudoinverse"] {
            let s = &v["methods"][m];
            assert_eq!(s["allocated"], 197, "{m}");
            assert_eq!(s["watchdog_gaps"], 1, "{m}: the 1 s gap");
            let f = s["saturated_time_fraction"].as_f64().unwrap();
            assert!(
                f > 0.0 && f < 1.0,
                "{m}: the dive saturates part of the time: {f}"
            );
            assert!(s["unallocated_max"]["surge"].as_f64().unwrap() > 1.0);
            assert!(s["thrust_peak_n"]["front_port"].as_f64().unwrap() <= 51.5);
            assert!(s["thrust_impulse_ns"].as_f64().unwrap() > 0.0);
            assert!(
                s["solve_time_us_p99"].as_f64().unwrap()
                    >= s["solve_time_us_p50"].as_f64().unwrap()
            );
        }
        let mut v = v;
        for k in ["bag", "storage"] {
            v.as_object_mut().unwrap().remove(k);
        }
        for m in ["wls", "pseudoinverse"] {
            let s = v["methods"][m].as_object_mut().unwrap();
            s.remove("solve_time_us_p50");
            s.remove("solve_time_us_p99");
        }
        reports.push(v);
    }
    assert_eq!(reports[0], reports[1]);
}

#[test]
fn every_replayed_wrench_equals_allocate_on_the_same_wrench() {
    let expected: Vec<Value> =
        serde_json::from_str(&std::fs::read_to_string(bags().join("dive_wrenches.json")).unwrap())
            .unwrap();
    let out = scratch("per_wrench.jsonl");
    let b = bag("dive_mcap");
    let o = run(&[
        "replay",
        &b,
        "--params-file",
        HEAVY,
        "--method",
        "wls,pseudoinverse,qp",
        "--jsonl",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let lines = jsonl(&out);
    assert_eq!(lines.len(), 3 * 200, "one line per wrench and method");
    let mut compared = 0;
    for line in &lines {
        let i = line["index"].as_u64().unwrap() as usize;
        let e = &expected[i];
        let method = line["method"].as_str().unwrap();
        let Some(w) = e["wrench"].as_array().filter(|_| e["frame"] != "odom") else {
            assert_eq!(line["status"], "rejected_input", "{i}: {line}");
            continue;
        };
        let stamp = line["stamp"].as_f64().unwrap();
        assert!((stamp - e["stamp"].as_f64().unwrap()).abs() < 1e-6, "{i}");
        // Every 7th wrench (and so some saturated ones) through `allocate --json`.
        if !i.is_multiple_of(7) {
            continue;
        }
        let names = ["surge", "sway", "heave", "roll", "pitch", "yaw"];
        let text: Vec<String> = names
            .iter()
            .zip(w)
            .map(|(n, x)| format!("{n}={:?}", x.as_f64().unwrap()))
            .collect();
        let mut a = ok_json(&[
            "allocate",
            "--params-file",
            HEAVY,
            "--method",
            method,
            "--wrench",
            &text.join(","),
            "--json",
        ]);
        let mut l = line.clone();
        for k in ["index", "stamp"] {
            l.as_object_mut().unwrap().remove(k);
        }
        // The keys of allocate --json, plus index, stamp and method.
        let ka: Vec<&String> = a.as_object().unwrap().keys().collect();
        let kl: Vec<&String> = l.as_object().unwrap().keys().collect();
        assert_eq!(ka, kl, "{i} {method}");
        // qp and wls warm-start from the previous wrench live, allocate starts cold: the
        // iteration count may differ, the answer may not.
        for v in [&mut a, &mut l] {
            v.as_object_mut().unwrap().remove("iterations");
        }
        assert_close(&a, &l, &format!("{i} {method}"));
        compared += 1;
    }
    assert!(compared >= 3 * 27, "{compared}");
}

/// Equal JSON, numbers within 1e-6 (relative) for the iterative methods.
fn assert_close(a: &Value, b: &Value, at: &str) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!((x - y).abs() <= 1e-6 * (1.0 + x.abs()), "{at}: {x} vs {y}");
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            x.iter().zip(y).for_each(|(x, y)| assert_close(x, y, at));
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (k, v) in x {
                assert_close(v, &y[k], &format!("{at}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

#[test]
fn zero_stamps_fall_back_to_the_receive_time() {
    for storage in ["mcap", "sqlite3"] {
        let out = scratch(&format!("zero_{storage}.jsonl"));
        let b = bag(&format!("zero_stamps_{storage}"));
        let o = run(&[
            "replay",
            &b,
            "--params-file",
            HEAVY,
            "--jsonl",
            out.to_str().unwrap(),
        ]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let lines = jsonl(&out);
        assert_eq!(lines.len(), 20);
        for (i, l) in lines.iter().enumerate() {
            let want = 1_700_000_000.0 + 0.02 * i as f64;
            let got = l["stamp"].as_f64().unwrap();
            assert!((got - want).abs() < 1e-5, "{storage} {i}: {got} vs {want}");
        }
        let table = String::from_utf8_lossy(&o.stdout);
        assert!(table.contains("20 wrenches over 0.380 s"), "{table}");
    }
}

#[test]
fn the_written_bag_reads_back_with_rosbags_in_the_nodes_message_types() {
    let out = scratch("written_bag");
    let b = bag("dive_sqlite3");
    let per = scratch("written.jsonl");
    let o = run(&[
        "replay",
        &b,
        "--params-file",
        HEAVY,
        "--method",
        "wls",
        "--method",
        "scale_check",
    ]);
    // (an unknown method is refused before anything is written)
    assert_eq!(o.status.code(), Some(2));
    let o = run(&[
        "replay",
        &b,
        "--params-file",
        HEAVY,
        "--method",
        "wls,pseudoinverse",
        "--write",
        out.to_str().unwrap(),
        "--jsonl",
        per.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let r = Command::new(python())
        .arg(repo("tests/replay/read_bag.py"))
        .arg(&out)
        .arg(repo("msgs/msg"))
        .output()
        .unwrap();
    assert!(
        r.status.success(),
        "read_bag.py: {}",
        String::from_utf8_lossy(&r.stderr)
    );
    let v: Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(v["/wrench"]["type"], "geometry_msgs/msg/WrenchStamped");
    assert_eq!(
        v["/wrench"]["count"], 200,
        "the input wrench, beside the outputs"
    );
    let lines = jsonl(&per);
    for m in ["wls", "pseudoinverse"] {
        let cmd = &v[format!("/{m}/thrust_command")];
        let status = &v[format!("/{m}/allocation_status")];
        let achieved = &v[format!("/{m}/achieved_wrench")];
        assert_eq!(cmd["type"], "rov_thrust_allocator/msg/ThrustCommand");
        assert_eq!(status["type"], "rov_thrust_allocator/msg/AllocationStatus");
        assert_eq!(achieved["type"], "geometry_msgs/msg/WrenchStamped");
        assert_eq!(cmd["count"], 197, "{m}: one command per allocated wrench");
        assert_eq!(
            status["count"], 200,
            "{m}: a status for every wrench, rejected ones too"
        );
        assert_eq!(achieved["count"], 197);
        let allocated: Vec<&Value> = lines
            .iter()
            .filter(|l| l["method"] == m && l["status"] != "rejected_input")
            .collect();
        for (msg, line) in cmd["messages"].as_array().unwrap().iter().zip(&allocated) {
            assert_eq!(msg["name"], line["thrusters"]);
            assert_eq!(
                msg["thrust"], line["thrust"],
                "{m}: the decoded thrust is the replayed one"
            );
            assert_eq!(msg["command"], line["command"]);
            assert_eq!(msg["header"]["frame_id"], "base_link");
            let stamp = msg["header"]["stamp"]["sec"].as_f64().unwrap()
                + msg["header"]["stamp"]["nanosec"].as_f64().unwrap() * 1e-9;
            assert!((stamp - line["stamp"].as_f64().unwrap()).abs() < 1e-6);
        }
        let statuses = status["messages"].as_array().unwrap();
        let rejected: Vec<&Value> = statuses.iter().filter(|s| s["status"] == 3).collect();
        assert_eq!(rejected.len(), 3);
        assert_eq!(rejected[2]["rejected_count"], 3);
        // The fields after it decode as written (no stale rule in a replay, one configuration).
        assert_eq!(rejected[2]["stale_count"], 0);
        assert_eq!(rejected[2]["config_generation"], 0);
        assert!(rejected[1]["status_text"]
            .as_str()
            .unwrap()
            .contains("'odom'"));
        let first = &statuses[0];
        assert_eq!(first["method"], m);
        assert_eq!(first["name"].as_array().unwrap().len(), 8);
        assert_eq!(first["enabled"], Value::from(vec![true; 8]));
        assert!(
            statuses.iter().any(|s| s["status"] == 1),
            "{m}: some saturate"
        );
    }
}

#[test]
fn a_truncated_bag_is_replayed_up_to_where_it_stops_and_exits_1() {
    // sqlite3 keeps its tables' first pages up front: cut later to leave messages.
    let cases = [
        ("mcap", "dive_mcap/dive_mcap.mcap", 6),
        ("sqlite3", "dive_sqlite3/dive_sqlite3.db3", 8),
    ];
    for (storage, file, tenths) in cases {
        let full = std::fs::read(bags().join(file)).unwrap();
        let cut = scratch(&format!(
            "cut.{}",
            if storage == "mcap" { "mcap" } else { "db3" }
        ));
        std::fs::write(&cut, &full[..full.len() * tenths / 10]).unwrap();
        let o = run(&[
            "replay",
            cut.to_str().unwrap(),
            "--params-file",
            HEAVY,
            "--json",
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{storage}: {err}");
        assert!(
            err.starts_with("error: ") && err.contains("truncated"),
            "{err}"
        );
        assert!(err.contains("reading stopped"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        let v: Value = serde_json::from_slice(&o.stdout).unwrap();
        let n = v["wrenches"].as_u64().unwrap();
        assert!(n > 0 && n < 200, "{storage}: replayed {n} of 200");
        assert!(v["truncated"]
            .as_str()
            .unwrap()
            .contains(&format!("replayed the {n} wrenches")));
    }
}

#[test]
fn bad_bags_are_refused_with_a_clear_error() {
    let text = scratch("notes.txt");
    std::fs::write(&text, "not a bag\n").unwrap();
    let empty = scratch("empty_dir");
    std::fs::create_dir_all(&empty).unwrap();
    let ros1 = scratch("old.bag");
    std::fs::write(&ros1, "#ROSBAG V2.0\n\0\0\0\0").unwrap();
    let other = scratch("other_storage");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(
        other.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: hdf5\n  relative_file_paths: [x.h5]\n",
    )
    .unwrap();
    let p = |x: &Path| x.to_str().unwrap().to_string();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec![p(&text)], "not a bag"),
        (vec![p(&empty)], "not a bag: a directory without metadata.yaml"),
        (vec![p(&scratch("nowhere"))], "no such file or directory"),
        (vec![p(&ros1)], "a ROS 1 bag, a storage format replay does not read"),
        (vec![p(&other)], "storage_identifier hdf5 is a storage format replay does not read"),
        (
            vec![bag("dive_mcap"), "--topic".into(), "/cmd_wrench".into()],
            "no topic /cmd_wrench in the bag; its topics: /depth (std_msgs/msg/Float64, 20 messages), /note (std_msgs/msg/String, 1 messages), /wrench (geometry_msgs/msg/WrenchStamped, 200 messages)",
        ),
        (
            vec![bag("dive_sqlite3"), "--topic".into(), "note".into()],
            "--topic: /note has type std_msgs/msg/String, not geometry_msgs/msg/WrenchStamped",
        ),
        (vec![bag("dive_mcap"), "--method".into(), "magic".into()], "magic"),
    ];
    for (extra, what) in cases {
        let mut args: Vec<&str> = vec!["replay"];
        args.extend(extra.iter().map(String::as_str));
        args.extend(["--params-file", HEAVY]);
        assert_user_error(&args, what);
    }
    // A --write target that exists is refused before anything is overwritten.
    assert_user_error(
        &[
            "replay",
            &bag("dive_mcap"),
            "--params-file",
            HEAVY,
            "--write",
            &bag("dive_mcap"),
        ],
        "already exists",
    );
}

/// Every `<text>` element's text and the number of drawn lines (polylines of more than two
/// points: legend samples have two) of an SVG, which must parse as XML.
fn svg_texts_and_lines(path: &Path) -> (Vec<String>, usize) {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("the SVG parses as XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let texts = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or("").trim().to_string())
        .collect();
    let lines = doc
        .descendants()
        .filter(|n| n.has_tag_name("polyline"))
        .filter(|n| {
            n.attribute("points")
                .unwrap_or("")
                .split_whitespace()
                .count()
                > 2
        })
        .count();
    (texts, lines)
}

#[test]
fn plot_draws_a_panel_per_dof_and_per_thruster_with_a_line_per_method() {
    let svg = scratch("report.svg");
    let png = scratch("report.png");
    for out in [&svg, &png] {
        let o = run(&[
            "replay",
            &bag("dive_mcap"),
            "--params-file",
            HEAVY,
            "--method",
            "wls,pseudoinverse",
            "--plot",
            out.to_str().unwrap(),
        ]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let (texts, lines) = svg_texts_and_lines(&svg);
    let count = |s: &str| texts.iter().filter(|t| *t == s).count();
    assert_eq!(
        count("replay of dive_mcap on bluerov2_heavy.yaml"),
        1,
        "{texts:?}"
    );
    let dofs = ["surge", "sway", "heave", "roll", "pitch", "yaw"];
    for d in dofs {
        assert_eq!(count(&format!("{d}: desired and achieved")), 1, "{d}");
    }
    let heavy = std::fs::read_to_string(repo(HEAVY)).unwrap();
    let thrusters = heavy.matches("curve: t200").count();
    assert_eq!(thrusters, 8, "the Heavy's thrusters");
    assert_eq!(
        texts
            .iter()
            .filter(|t| t.starts_with("thruster ") && t.contains("(limits"))
            .count(),
        thrusters
    );
    // Legends: desired and each method's achieved in every DOF panel, each method in every
    // thruster panel.
    assert_eq!(count("desired"), 6);
    assert_eq!(count("wls achieved"), 6);
    assert_eq!(count("pseudoinverse achieved"), 6);
    // Each method in every thruster panel and in the total-current panel (measured curves).
    assert_eq!(count("wls"), thrusters + 1);
    assert_eq!(count("pseudoinverse"), thrusters + 1);
    assert_eq!(count("voltage"), 1);
    // 197 allocated wrenches per method: 3 lines per DOF panel, 2 per thruster panel, 1 in the
    // voltage panel and 2 in the current panel.
    assert_eq!(lines, 6 * 3 + thrusters * 2 + 1 + 2);

    let decoder = png::Decoder::new(std::fs::File::open(&png).unwrap());
    let mut reader = decoder.read_info().expect("a PNG header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("PNG pixel data");
    // 1000 px wide; a 40 px title band and 260 px per panel, 6 + 2 + 8 panels.
    assert_eq!((info.width, info.height), (1000, 40 + 16 * 260));

    assert_user_error(
        &[
            "replay",
            &bag("dive_mcap"),
            "--params-file",
            HEAVY,
            "--plot",
            scratch("report.pdf").to_str().unwrap(),
        ],
        "--plot: ",
    );
}

#[test]
fn a_battery_dive_moves_the_limits_and_the_budget_holds_on_every_wrench() {
    // make_bags.py's battery_dive: 60 s, /battery_state from 16.8 V to 13 V (with sag), one
    // NaN and one 0 V reading; the BlueROV2 Heavy with and without max_current 60 A.
    let budget = scratch("budget60.yaml");
    std::fs::write(&budget, "/**:\n  ros__parameters:\n    max_current: 60.0\n").unwrap();
    let lines = |extra: &[&str]| -> Vec<Value> {
        let out = scratch(&format!("battery{}.jsonl", extra.len()));
        let dive = bag("battery_dive");
        let mut args = vec!["replay", dive.as_str(), "--params-file", HEAVY];
        args.extend_from_slice(extra);
        let out_s = out.to_str().unwrap().to_string();
        args.extend_from_slice(&["--method", "wls,qp,pseudoinverse", "--jsonl", &out_s]);
        let o = run(&args);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let report = String::from_utf8_lossy(&o.stdout).to_string();
        assert!(
            report.contains("supply voltage: /battery_state (120 readings, 12.66-16.80 V"),
            "{report}"
        );
        assert!(report.contains("2 not a voltage"), "{report}");
        std::fs::read_to_string(&out)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    };
    let free = lines(&[]);
    let limited = lines(&["--params-file", budget.to_str().unwrap()]);
    assert_eq!(free.len(), 3 * 1200);
    let peak = |v: &[Value]| {
        v.iter()
            .map(|l| l["total_current"].as_f64().unwrap())
            .fold(0.0, f64::max)
    };
    assert!(peak(&free) > 80.0, "without a budget: {} A", peak(&free));
    for l in &limited {
        let total = l["total_current"].as_f64().unwrap();
        assert!(
            total <= 60.0 * (1.0 + 1e-9),
            "{} at {}: {total} A",
            l["method"],
            l["stamp"]
        );
    }
    assert!(limited.iter().any(|l| l["status"] == "current_limited"));
    // The voltage falls, and the limits with it: the last wrench's max_thrust is the curve's
    // near 13 V, a quarter below the first's.
    let (first, last) = (&free[0], &free[1199]);
    let v0 = first["supply_voltage"].as_f64().unwrap();
    let v1 = last["supply_voltage"].as_f64().unwrap();
    assert!(v0 > 16.7 && v1 < 13.2, "{v0} V -> {v1} V");
    let max = |l: &Value| l["max_thrust"][0].as_f64().unwrap();
    assert!(
        max(last) < 0.8 * max(first),
        "{} N -> {} N",
        max(first),
        max(last)
    );
    for l in &free {
        for (f, hi) in l["thrust"]
            .as_array()
            .unwrap()
            .iter()
            .zip(l["max_thrust"].as_array().unwrap())
        {
            assert!(f.as_f64().unwrap() <= hi.as_f64().unwrap());
        }
    }
}
