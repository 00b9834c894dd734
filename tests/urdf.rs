//! Geometry from the robot description (issue 7 §3): the shipped URDF gives the params file's
//! T, random kinematic chains agree with an independent computation, thruster_manager's
//! selection rules and name mapping, `thruster_defaults`, and every error with its message.

mod common;

use std::path::PathBuf;
use std::process::Command;

use nalgebra::{UnitQuaternion, Vector3};
use rov_thrust_allocator::config::{Config, ConfigError, Validation};
use rov_thrust_allocator::params::{ParamMap, ParamValue};
use rov_thrust_allocator::urdf::{thruster_name, FoundBy, MAX_URDF_BYTES};
use rov_thrust_allocator::Allocator;

use common::{params, repo, set};

fn d(x: f64) -> ParamValue {
    ParamValue::Double(x)
}
fn s(x: &str) -> ParamValue {
    ParamValue::String(x.into())
}
fn b(x: bool) -> ParamValue {
    ParamValue::Bool(x)
}
fn strings(x: &[&str]) -> ParamValue {
    ParamValue::StringArray(x.iter().map(|s| s.to_string()).collect())
}

/// A vehicle whose description comes from the topic, limits from `thruster_defaults`.
fn topic_map() -> ParamMap {
    let mut m = ParamMap::new();
    set(&mut m, "use_robot_description", b(true));
    set(&mut m, "thruster_defaults.min_thrust", d(-10.0));
    set(&mut m, "thruster_defaults.max_thrust", d(10.0));
    m
}

/// The configuration of `map` with the robot description `urdf`.
fn with_description(map: &ParamMap, urdf: &str) -> Result<Config, ConfigError> {
    Config::from_params_with_description(map, Validation::Strict, Some(urdf))
}

fn error_of(map: &ParamMap, urdf: &str) -> String {
    match with_description(map, urdf) {
        Ok(_) => panic!("the description was accepted"),
        Err(e) => e.to_string(),
    }
}

/// A URDF around `body`, with `base_link`.
fn robot(body: &str) -> String {
    format!("<?xml version=\"1.0\"?>\n<robot name=\"r\">\n  <link name=\"base_link\"/>\n{body}</robot>\n")
}

fn joint(name: &str, parent: &str, child: &str, xyz: &str, rpy: &str, axis: &str) -> String {
    format!(
        "  <link name=\"{child}\"/>\n  <joint name=\"{name}\" type=\"continuous\"><parent link=\"{parent}\"/><child link=\"{child}\"/><origin xyz=\"{xyz}\" rpy=\"{rpy}\"/><axis xyz=\"{axis}\"/></joint>\n"
    )
}

fn plugin(joint: &str, name: &str) -> String {
    format!("  <gazebo><plugin filename=\"x\" name=\"{name}\"><joint_name>{joint}</joint_name></plugin></gazebo>\n")
}

/// Six thrusters along ±x/±y/±z axes placed so that every DOF is controlled: a valid vehicle
/// for the error tests to break one thing of.
fn six(extra: &str) -> String {
    let mut body = String::new();
    let t = [
        ("t_a", "1 0 0", "0 0 0", "1 0 0"),
        ("t_b", "0 1 0", "0 0 0", "0 1 0"),
        ("t_c", "0 0 1", "0 0 0", "0 0 1"),
        ("t_d", "0 1 0", "0 0 0", "1 0 0"),
        ("t_e", "0 0 1", "0 0 0", "1 0 0"),
        ("t_f", "0 0 1", "0 0 0", "0 1 0"),
    ];
    for (n, xyz, rpy, axis) in t {
        body.push_str(&joint(n, "base_link", &format!("{n}_link"), xyz, rpy, axis));
        body.push_str(&plugin(n, "gz::sim::systems::Thruster"));
    }
    body.push_str(extra);
    robot(&body)
}

/// Checks that `msg` contains every text.
macro_rules! contains {
    ($msg:expr, $($text:expr),+) => {{
        let msg: &str = &$msg;
        $(assert!(msg.contains($text), "expected `{}` in: {msg}", $text);)+
    }};
}

// ------------------------------------------------------------------- the shipped vehicle

#[test]
fn the_shipped_urdf_gives_the_params_files_matrix_column_for_column() {
    let by_params = common::load("params/bluerov2_heavy.yaml");
    let by_urdf = common::load("params/bluerov2_heavy_urdf.yaml");
    assert!(by_urdf.urdf.is_some());
    // Without thruster_names: the joints sorted by name, as thruster_manager gives them.
    let names: Vec<&str> = by_urdf.thrusters.iter().map(|t| t.name.as_str()).collect();
    let mut sorted = names.clone();
    sorted.sort();
    assert_eq!(names, sorted);
    assert_eq!(names.len(), 8);
    let (tp, tu) = (by_params.full_matrix(), by_urdf.full_matrix());
    for (j, t) in by_urdf.thrusters.iter().enumerate() {
        let i = by_params
            .thrusters
            .iter()
            .position(|p| p.name == t.name)
            .unwrap_or_else(|| panic!("{} is not in the params file", t.name));
        for r in 0..6 {
            assert!(
                (tp[(r, i)] - tu[(r, j)]).abs() < 1e-12,
                "{} row {r}: params {} urdf {}",
                t.name,
                tp[(r, i)],
                tu[(r, j)]
            );
        }
        let p = &by_params.thrusters[i];
        assert_eq!(
            (p.min_thrust, p.max_thrust, p.weight, p.enabled, &p.curve),
            (t.min_thrust, t.max_thrust, t.weight, t.enabled, &t.curve),
            "{}",
            t.name
        );
    }
}

#[test]
fn thruster_names_in_the_params_files_order_give_its_matrix_exactly() {
    let by_params = common::load("params/bluerov2_heavy.yaml");
    let mut map = params("params/bluerov2_heavy_urdf.yaml");
    let names: Vec<&str> = by_params
        .thrusters
        .iter()
        .map(|t| t.name.as_str())
        .collect();
    set(&mut map, "thruster_names", strings(&names));
    let by_urdf = Config::from_params(&map).unwrap();
    let (tp, tu) = (by_params.allocation_matrix(), by_urdf.allocation_matrix());
    assert_eq!(tp.shape(), tu.shape());
    assert!((tp - tu).abs().max() < 1e-12);
    // And the two allocate the same thrust.
    let w = [150.0, -20.0, 50.0, 1.0, -2.0, 5.0];
    let mut ap = Allocator::new(&by_params).unwrap();
    let mut au = Allocator::new(&by_urdf).unwrap();
    let fp = ap.allocate_wrench(&w, None).unwrap().thrust.clone();
    let fu = au.allocate_wrench(&w, None).unwrap().thrust.clone();
    for (x, y) in fp.iter().zip(&fu) {
        assert!((x - y).abs() < 1e-6, "{fp:?} vs {fu:?}");
    }
}

#[test]
fn urdf_vehicles_round_trip_through_parameters() {
    // From the file: to_params names the file, not the mountings.
    let c = common::load("params/bluerov2_heavy_urdf.yaml");
    let p = c.to_params();
    assert!(!p
        .keys()
        .any(|k| k.ends_with(".position") || k.ends_with(".direction")));
    assert!(!p.contains_key("thruster_names"));
    assert!(
        !p.contains_key("thrusters.front_port.curve"),
        "left to thruster_defaults"
    );
    assert_eq!(
        p.get("thruster_defaults.curve"),
        Some(&ParamValue::String("t200".into()))
    );
    // The limits come from the measured curve: each thruster's widest, as its own value (so
    // that it can be derated live), over the 10-20 V tables.
    let widest = match &c.curves["t200"] {
        rov_thrust_allocator::thruster::Curve::Measured { curve, .. } => curve.envelope().1,
        _ => panic!("t200 is measured"),
    };
    assert_eq!(p.get("thrusters.front_port.max_thrust"), Some(&d(widest)));
    assert_eq!(Config::from_params(&p).unwrap(), c);
    // From the topic: with the same description.
    let text = std::fs::read_to_string(repo("urdf/bluerov2_heavy.urdf")).unwrap();
    let mut m = params("params/bluerov2_heavy_urdf.yaml");
    m.remove("urdf_file");
    set(&mut m, "use_robot_description", b(true));
    set(&mut m, "thrusters.rear_port.max_thrust", d(30.0));
    let c = with_description(&m, &text).unwrap();
    let p = c.to_params();
    assert_eq!(p.get("thrusters.rear_port.max_thrust"), Some(&d(30.0)));
    assert_eq!(with_description(&p, &text).unwrap(), c);
    // The running node revalidates a file vehicle with the text it read at start-up.
    let c = common::load("params/bluerov2_heavy_urdf.yaml");
    let mut p = c.to_params();
    set(&mut p, "urdf_file", s("/nonexistent.urdf"));
    let again = Config::from_params_with_description(
        &p,
        Validation::Strict,
        Some(&c.urdf.as_ref().unwrap().text),
    )
    .unwrap();
    assert_eq!(again.full_matrix(), c.full_matrix());
}

#[test]
fn a_relative_urdf_file_is_resolved_against_the_params_file() {
    let dir = std::env::temp_dir().join(format!("rta-urdf-rel-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    std::fs::write(dir.join("sub/robot.urdf"), six("")).unwrap();
    let yaml = "/**:\n  ros__parameters:\n    urdf_file: sub/robot.urdf\n    thruster_defaults:\n      min_thrust: -1.0\n      max_thrust: 1.0\n";
    std::fs::write(dir.join("v.yaml"), yaml).unwrap();
    let c = Config::from_files(&[dir.join("v.yaml")], "thrust_allocator", "/").unwrap();
    assert_eq!(c.thrusters.len(), 6);
    let std::process::Output { status, .. } = Command::new(env!("CARGO_BIN_EXE_thrust_allocator"))
        .args(["inspect", "--params-file"])
        .arg(dir.join("v.yaml"))
        .current_dir("/")
        .output()
        .unwrap();
    assert!(status.success(), "from any working directory");
}

// ------------------------------------------------------------------- kinematics

/// xorshift64*: deterministic random numbers without a dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn below(&mut self, n: usize) -> usize {
        ((self.next() * n as f64) as usize).min(n - 1)
    }
}

/// URDF rpy by quaternions: rotate about x by r, then about the fixed y by p, then about the
/// fixed z by y (each factor a rotation about a world axis, composed left to right).
fn rpy_quaternion(rpy: [f64; 3]) -> UnitQuaternion<f64> {
    let qx = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), rpy[0]);
    let qy = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), rpy[1]);
    let qz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rpy[2]);
    qz * qy * qx
}

#[test]
fn random_kinematic_chains_agree_with_an_independent_computation() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut checked = 0;
    for case in 0..200 {
        let n = 2 + rng.below(9); // joints
                                  // Joint i attaches link l{i+1} to an earlier link: a random tree rooted at l0.
        let mut parents = Vec::new();
        let mut xyz = Vec::new();
        let mut rpy = Vec::new();
        let mut axes = Vec::new();
        let mut body = String::from("  <link name=\"l0\"/>\n");
        for i in 0..n {
            let parent = rng.below(i + 1);
            let o = [
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            ];
            let a = [
                rng.range(-3.2, 3.2),
                rng.range(-1.6, 1.6),
                rng.range(-3.2, 3.2),
            ];
            let mut axis = [
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            ];
            if axis.iter().all(|x| x.abs() < 0.1) {
                axis = [0.0, 0.0, 1.0];
            }
            let name = if i % 2 == 0 {
                format!("thr{i}")
            } else {
                format!("link_joint{i}")
            };
            body.push_str(&format!(
                "  <link name=\"l{}\"/>\n  <joint name=\"{name}\" type=\"{}\"><parent link=\"l{parent}\"/><child link=\"l{}\"/><origin xyz=\"{:e} {:e} {:e}\" rpy=\"{:e} {:e} {:e}\"/><axis xyz=\"{:e} {:e} {:e}\"/></joint>\n",
                i + 1,
                if i % 2 == 0 { "continuous" } else { "fixed" },
                i + 1, o[0], o[1], o[2], a[0], a[1], a[2], axis[0], axis[1], axis[2]
            ));
            parents.push(parent);
            xyz.push(o);
            rpy.push(a);
            axes.push(axis);
        }
        let text = format!("<robot name=\"random\">\n{body}</robot>\n");
        // Pose of every link in l0 by quaternions: q_child = q_parent·q_joint,
        // t_child = t_parent + q_parent·xyz.
        let mut q = vec![UnitQuaternion::identity(); n + 1];
        let mut t = vec![Vector3::zeros(); n + 1];
        for i in 0..n {
            let p = parents[i];
            t[i + 1] = t[p] + q[p] * Vector3::from(xyz[i]);
            q[i + 1] = q[p] * rpy_quaternion(rpy[i]);
        }
        let control = rng.below(n + 1);
        let mut map = topic_map();
        set(&mut map, "urdf.control_frame", s(&format!("l{control}")));
        set(&mut map, "body_frame", s(&format!("l{control}")));
        set(&mut map, "urdf.use_gz_plugin", b(false));
        set(&mut map, "urdf.thruster_prefix", s("thr"));
        set(&mut map, "dofs", strings(&["surge"])); // any chain is valid for the check below
        let config = match with_description(&map, &text) {
            Ok(c) => c,
            // A random chain may not control surge at all; the mountings are all we check.
            Err(ConfigError::Uncontrollable { .. }) => continue,
            Err(e) => panic!("case {case}: {e}\n{text}"),
        };
        checked += 1;
        let thrusters: Vec<usize> = (0..n).step_by(2).collect();
        let mut names: Vec<String> = thrusters.iter().map(|i| format!("thr{i}")).collect();
        names.sort();
        let got: Vec<&str> = config.thrusters.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(got, names, "case {case}: sorted by name");
        for (col, th) in config.thrusters.iter().enumerate() {
            let i: usize = th.name[3..].parse().unwrap();
            let (qc, tc) = (q[control], t[control]);
            // The joint frame is the child link's frame with the joint at zero.
            let pos = qc.inverse() * (t[i + 1] - tc);
            let axis = qc.inverse() * q[i + 1] * Vector3::from(axes[i]).normalize();
            let m = pos.cross(&axis);
            let want = [axis.x, axis.y, axis.z, m.x, m.y, m.z];
            let full = config.full_matrix();
            for r in 0..6 {
                assert!(
                    (full[(r, col)] - want[r]).abs() < 1e-9,
                    "case {case}, {}, row {r}: {} vs {}\n{text}",
                    th.name,
                    full[(r, col)],
                    want[r]
                );
            }
        }
    }
    assert!(checked > 150, "only {checked} random chains were checked");
}

// ------------------------------------------------------------------- selection and names

#[test]
fn plugins_of_both_spellings_and_the_prefix_are_united_and_sorted() {
    let body = [
        joint("z_plugin", "base_link", "a", "1 0 0", "0 0 0", "1 0 0"),
        plugin("z_plugin", "gz::sim::systems::Thruster"),
        joint("m_ign", "base_link", "b", "0 1 0", "0 0 0", "0 1 0"),
        plugin("m_ign", "ignition::gazebo::systems::Thruster"),
        joint("thr_both", "base_link", "c", "0 0 1", "0 0 0", "0 0 1"),
        plugin("thr_both", "gz::sim::systems::Thruster"),
        joint("thr_prefix", "base_link", "d", "0 1 0", "0 0 0", "1 0 0"),
        joint("other", "base_link", "e", "0 0 1", "0 0 0", "1 0 0"),
        plugin("other", "gz::sim::systems::JointController"),
    ]
    .concat();
    let mut m = topic_map();
    set(&mut m, "dofs", strings(&["surge", "sway", "heave"]));
    set(&mut m, "urdf.thruster_prefix", s("thr_"));
    let c = with_description(&m, &robot(&body)).unwrap();
    let u = c.urdf.as_ref().unwrap();
    let found: Vec<(&str, FoundBy)> = u.joints.iter().map(|(j, f)| (j.as_str(), *f)).collect();
    assert_eq!(
        found,
        [
            ("m_ign", FoundBy::Plugin),
            ("thr_both", FoundBy::Both),
            ("thr_prefix", FoundBy::Prefix),
            ("z_plugin", FoundBy::Plugin),
        ]
    );
    // Only the plugin rule, or only the prefix.
    set(&mut m, "urdf.thruster_prefix", s(""));
    let c = with_description(&m, &robot(&body)).unwrap();
    assert_eq!(c.thrusters.len(), 3);
    set(&mut m, "urdf.thruster_prefix", s("thr_"));
    set(&mut m, "urdf.use_gz_plugin", b(false));
    set(&mut m, "dofs", strings(&["surge", "heave"]));
    let c = with_description(&m, &robot(&body)).unwrap();
    let names: Vec<&str> = c.thrusters.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, ["thr_both", "thr_prefix"]);
}

#[test]
fn positive_thrust_pushes_along_plus_axis_whatever_the_propeller_coefficient() {
    let body = format!(
        "{}  <gazebo><plugin filename=\"x\" name=\"gz::sim::systems::Thruster\"><joint_name>t</joint_name><thrust_coefficient>-0.02</thrust_coefficient></plugin></gazebo>\n",
        joint("t", "base_link", "p", "0 0 0", "0 0 0", "0 0 -1")
    );
    let mut m = topic_map();
    set(&mut m, "dofs", strings(&["heave"]));
    let c = with_description(&m, &robot(&body)).unwrap();
    let column: Vec<f64> = c.full_matrix().column(0).iter().copied().collect();
    assert_eq!(column, [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]);
}

#[test]
fn thruster_names_pick_exactly_those_joints_in_that_order_by_joint_or_mapped_name() {
    let body = [
        joint(
            "rexrov/thruster_0_joint",
            "base_link",
            "a",
            "0 0 0",
            "0 0 0",
            "1 0 0",
        ),
        joint(
            "rexrov/thruster_1_joint",
            "base_link",
            "b",
            "0 0 0",
            "0 0 0",
            "0 1 0",
        ),
        joint("fin", "base_link", "c", "0 0 0", "0 0 0", "0 0 1"),
    ]
    .concat();
    assert_eq!(
        thruster_name("rexrov/thruster_0_joint"),
        "rexrov_thruster_0_joint"
    );
    let mut m = topic_map();
    set(&mut m, "dofs", strings(&["surge", "sway", "heave"]));
    set(
        &mut m,
        "thruster_names",
        strings(&["fin", "rexrov_thruster_1_joint", "rexrov/thruster_0_joint"]),
    );
    set(
        &mut m,
        "thrusters.rexrov_thruster_1_joint.max_thrust",
        d(3.0),
    );
    let c = with_description(&m, &robot(&body)).unwrap();
    let names: Vec<&str> = c.thrusters.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(
        names,
        ["fin", "rexrov_thruster_1_joint", "rexrov_thruster_0_joint"]
    );
    assert_eq!(c.thrusters[1].max_thrust, 3.0);
    assert_eq!(c.thrusters[0].max_thrust, 10.0);
    let joints: Vec<&str> = c
        .urdf
        .as_ref()
        .unwrap()
        .joints
        .iter()
        .map(|(j, _)| j.as_str())
        .collect();
    assert_eq!(
        joints,
        ["fin", "rexrov/thruster_1_joint", "rexrov/thruster_0_joint"]
    );
    assert_eq!(with_description(&c.to_params(), &robot(&body)).unwrap(), c);
}

#[test]
fn thruster_defaults_apply_unless_a_thruster_overrides_them_and_round_trip() {
    let mut m = params("params/ukwial.yaml");
    for t in ["hfl", "hfr", "hrl", "hrr", "vert"] {
        m.remove(&format!("thrusters.{t}.max_rate"));
        m.remove(&format!("thrusters.{t}.weight"));
    }
    set(&mut m, "thruster_defaults.max_rate", d(100.0));
    set(&mut m, "thruster_defaults.weight", d(2.0));
    set(&mut m, "thrusters.vert.weight", d(3.0));
    let c = Config::from_params(&m).unwrap();
    assert_eq!(c.thrusters[0].max_rate, Some(100.0));
    assert_eq!(c.thrusters[0].weight, 2.0);
    assert_eq!(c.thrusters[4].weight, 3.0);
    let p = c.to_params();
    assert!(!p.contains_key("thrusters.hfl.weight"));
    assert_eq!(p.get("thrusters.vert.weight"), Some(&d(3.0)));
    assert_eq!(Config::from_params(&p).unwrap(), c);
}

// ------------------------------------------------------------------- errors

#[test]
fn a_thruster_without_limits_from_either_source_is_named() {
    let mut m = topic_map();
    m.remove("thruster_defaults.min_thrust");
    contains!(
        error_of(&m, &six("")),
        "missing parameter `thrusters.t_a.min_thrust`: give it, or thruster_defaults.min_thrust"
    );
}

#[test]
fn a_thruster_block_for_a_joint_the_urdf_does_not_have_is_named() {
    let mut m = topic_map();
    set(&mut m, "thrusters.t_z.max_thrust", d(5.0));
    contains!(
        error_of(&m, &six("")),
        "unknown parameter `thrusters.t_z.max_thrust`",
        "thrusters of the URDF (t_a, t_b, t_c, t_d, t_e, t_f)",
        "robot_description (topic) has no joint `t_z`"
    );
}

#[test]
fn a_thruster_block_for_a_joint_that_is_no_thruster_says_so() {
    let mut m = topic_map();
    set(&mut m, "thrusters.fin.max_thrust", d(5.0));
    let extra = joint("fin", "base_link", "fin_link", "0 0 0", "0 0 0", "1 0 0");
    contains!(
        error_of(&m, &six(&extra)),
        "unknown parameter `thrusters.fin.max_thrust`",
        "joint `fin` is not a thruster by the urdf.* rules; list it in thruster_names"
    );
}

#[test]
fn a_zero_axis_is_named_with_its_joint() {
    let text = six("").replace("<joint name=\"t_c\" type=\"continuous\"><parent link=\"base_link\"/><child link=\"t_c_link\"/><origin xyz=\"0 0 1\" rpy=\"0 0 0\"/><axis xyz=\"0 0 1\"/>",
        "<joint name=\"t_c\" type=\"continuous\"><parent link=\"base_link\"/><child link=\"t_c_link\"/><origin xyz=\"0 0 1\" rpy=\"0 0 0\"/><axis xyz=\"0 0 0\"/>");
    assert_eq!(error_of(&topic_map(), &text),
        "robot_description (topic) has joint `t_c` with a zero axis (<axis xyz=\"0 0 0\">): a thruster needs a thrust axis");
}

#[test]
fn a_link_missing_from_the_chain_is_named() {
    // t_a hangs from `arm`, whose link element is missing.
    let text = six("").replace("<parent link=\"base_link\"/><child link=\"t_a_link\"/>", "<parent link=\"arm\"/><child link=\"t_a_link\"/>")
        .replace("</robot>", "  <joint name=\"arm_joint\" type=\"fixed\"><parent link=\"base_link\"/><child link=\"arm\"/></joint>\n</robot>");
    assert_eq!(error_of(&topic_map(), &text),
        "robot_description (topic) has no <link> `arm`, which the chain from joint `t_a` to the control frame needs");
}

#[test]
fn a_joint_missing_from_the_chain_to_the_control_frame_is_named() {
    // t_a hangs from `arm`, a link no joint attaches to base_link.
    let text = six("<link name=\"arm\"/>\n").replace(
        "<parent link=\"base_link\"/><child link=\"t_a_link\"/>",
        "<parent link=\"arm\"/><child link=\"t_a_link\"/>",
    );
    assert_eq!(error_of(&topic_map(), &text),
        "robot_description (topic) has joint `t_a` not connected to the control frame `base_link`: its chain ends at link `arm`, the control frame's at `base_link` (a joint is missing)");
}

#[test]
fn a_control_frame_that_is_not_in_the_urdf_is_named() {
    let mut m = topic_map();
    set(&mut m, "urdf.control_frame", s("hull"));
    set(&mut m, "body_frame", s("hull"));
    contains!(error_of(&m, &six("")),
        "urdf.control_frame (\"hull\") is not a link of robot_description (topic) (links: base_link, t_a_link");
}

#[test]
fn body_frame_defaults_to_the_control_frame() {
    // Only urdf.control_frame is set: body_frame follows it (a wrench in that frame is the
    // node's), and it stays so through the parameters the node declares.
    let text = six("").replace("base_link", "rexrov/base_link");
    let mut m = topic_map();
    m.remove("body_frame");
    set(&mut m, "urdf.control_frame", s("rexrov/base_link"));
    let config = with_description(&m, &text).expect("accepted without body_frame");
    assert_eq!(config.node.body_frame, "rexrov/base_link");
    let again = with_description(&config.to_params(), &text).expect("its parameters load");
    assert_eq!(again.node.body_frame, "rexrov/base_link");
    // Without a URDF the default stays base_link.
    let plain = common::load("params/bluerov2_heavy.yaml");
    assert_eq!(plain.node.body_frame, "base_link");
}

#[test]
fn a_body_frame_other_than_the_control_frame_is_refused() {
    let mut m = topic_map();
    set(&mut m, "body_frame", s("base_footprint"));
    assert_eq!(error_of(&m, &six("")),
        "body_frame (\"base_footprint\") must name urdf.control_frame (\"base_link\"): the wrench is allocated about the control frame");
}

#[test]
fn malformed_xml_is_refused_with_its_position() {
    let text = six("").replace("</robot>", "<link name=\"x\">\n</robot>");
    contains!(
        error_of(&topic_map(), &text),
        "robot_description (topic) is malformed XML: expected 'link' tag, not 'robot' at "
    );
    contains!(
        error_of(&topic_map(), "<model/>"),
        "has root element <model>, not <robot>"
    );
    contains!(
        error_of(
            &topic_map(),
            &six("").replace("rpy=\"0 0 0\"", "rpy=\"0 0\"")
        ),
        "has joint `t_a` with <origin rpy=\"0 0\">, which must be three finite numbers"
    );
}

#[test]
fn a_description_over_the_size_cap_is_refused() {
    let big = six(&format!("<!-- {} -->\n", "x".repeat(MAX_URDF_BYTES)));
    contains!(
        error_of(&topic_map(), &big),
        "robot_description (topic) is larger than the 4 MiB cap for a robot description"
    );
    let path = std::env::temp_dir().join(format!("rta-big-{}.urdf", std::process::id()));
    std::fs::write(&path, &big).unwrap();
    let mut m = topic_map();
    m.remove("use_robot_description");
    set(&mut m, "urdf_file", s(path.to_str().unwrap()));
    let e = Config::from_params(&m).unwrap_err().to_string();
    contains!(
        e,
        &format!(
            "urdf_file ({}) is larger than the 4 MiB cap",
            path.display()
        )
    );
    std::fs::remove_file(path).ok();
}

#[test]
fn no_thrusters_says_which_rules_found_none_and_lists_the_joints() {
    let text = robot(&joint("fin", "base_link", "a", "0 0 0", "0 0 0", "1 0 0"));
    assert_eq!(error_of(&topic_map(), &text),
        "robot_description (topic) has no thrusters: urdf.use_gz_plugin found no <gazebo><plugin> named *systems::Thruster* with a <joint_name>; urdf.thruster_prefix is \"\" (off); the joints are: fin");
    let mut m = topic_map();
    set(&mut m, "urdf.use_gz_plugin", b(false));
    set(&mut m, "urdf.thruster_prefix", s("thruster_"));
    assert_eq!(error_of(&m, &text),
        "robot_description (topic) has no thrusters: no joint name starts with urdf.thruster_prefix \"thruster_\"; urdf.use_gz_plugin is false; the joints are: fin");
}

#[test]
fn both_sources_at_once_is_an_error() {
    let mut m = topic_map();
    set(&mut m, "urdf_file", s("urdf/bluerov2_heavy.urdf"));
    assert_eq!(error_of(&m, &six("")),
        "urdf_file (\"urdf/bluerov2_heavy.urdf\") cannot be set with use_robot_description: true; take the geometry from one source, the file or the robot_description topic");
}

#[test]
fn without_a_description_the_topic_vehicle_waits_for_it() {
    let e = Config::from_params(&topic_map()).unwrap_err();
    assert_eq!(e, ConfigError::NoDescription);
    assert_eq!(e.to_string(), "waiting for robot_description");
}

#[test]
fn a_mounting_key_for_a_urdf_thruster_is_refused() {
    let mut m = topic_map();
    set(
        &mut m,
        "thrusters.t_b.position",
        ParamValue::DoubleArray(vec![0.0; 3]),
    );
    assert_eq!(error_of(&m, &six("")),
        "thrusters.t_b.position (given) cannot be set with use_robot_description: the URDF joint gives the mounting; remove the key");
}

#[test]
fn a_xacro_file_is_refused_with_the_command_that_expands_it() {
    let mut m = topic_map();
    m.remove("use_robot_description");
    set(&mut m, "urdf_file", s("robot.urdf.xacro"));
    contains!(Config::from_params(&m).unwrap_err().to_string(),
        "urdf_file (robot.urdf.xacro) is a xacro file; this node reads plain URDF: expand it first, e.g. `xacro robot.urdf.xacro > robot.urdf`");
    let text = six("").replace("<robot name=\"r\">", "<robot name=\"r\" xmlns:xacro=\"http://www.ros.org/wiki/xacro\"><xacro:property name=\"a\" value=\"1\"/>");
    contains!(
        error_of(&topic_map(), &text),
        "uses xacro (<xacro:property>)"
    );
}

#[test]
fn a_missing_urdf_file_is_named() {
    let mut m = topic_map();
    m.remove("use_robot_description");
    set(&mut m, "urdf_file", s("/nonexistent/robot.urdf"));
    assert_eq!(Config::from_params(&m).unwrap_err().to_string(),
        "urdf_file (/nonexistent/robot.urdf) cannot be read: no such file or directory (os error 2)");
}

#[test]
fn thruster_names_that_are_not_joints_are_named() {
    let mut m = topic_map();
    set(&mut m, "thruster_names", strings(&["t_a", "t_q"]));
    assert_eq!(error_of(&m, &six("")),
        "thruster_names (\"t_q\") is not a joint of robot_description (topic); the joints are: t_a, t_b, t_c, t_d, t_e, t_f");
}

#[test]
fn a_joint_whose_thruster_name_is_no_ros_token_is_refused() {
    let extra = joint("t::g", "base_link", "g", "0 0 0", "0 0 0", "1 0 0");
    let mut m = topic_map();
    set(&mut m, "urdf.thruster_prefix", s("t"));
    assert_eq!(error_of(&m, &six(&extra)),
        "robot_description (topic) has thruster joint `t::g`, whose thruster name `t__g` is not a ROS name token (it must not start with a digit or contain `__`, as `thrusters/<name>/cmd_thrust` and `thrusters.<name>.*` need); rename the joint");
}

#[test]
fn joints_that_map_to_one_thruster_name_are_refused() {
    let extra = [
        joint("t/g", "base_link", "g", "0 0 0", "0 0 0", "1 0 0"),
        joint("t_g", "base_link", "h", "0 0 0", "0 0 0", "1 0 0"),
    ]
    .concat();
    let mut m = topic_map();
    set(&mut m, "urdf.thruster_prefix", s("t"));
    assert_eq!(error_of(&m, &six(&extra)),
        "robot_description (topic) has thruster joints `t/g` and `t_g`, which both map to the thruster name `t_g`; rename one");
}

#[test]
fn a_plugin_for_a_joint_the_urdf_does_not_have_is_named() {
    contains!(
        error_of(
            &topic_map(),
            &six(&plugin("t_x", "gz::sim::systems::Thruster"))
        ),
        "has a <gazebo> Thruster plugin for joint `t_x`, which is not a <joint> of the URDF"
    );
}

#[test]
fn a_link_with_two_parent_joints_is_refused() {
    let extra = "  <joint name=\"again\" type=\"fixed\"><parent link=\"base_link\"/><child link=\"t_a_link\"/></joint>\n";
    assert_eq!(error_of(&topic_map(), &six(extra)),
        "robot_description (topic) has link `t_a_link` as the child of two joints, `t_a` and `again`: a URDF is a tree");
}

#[test]
fn bad_thruster_defaults_are_named() {
    let mut m = topic_map();
    set(&mut m, "thruster_defaults.max_thrust", d(-5.0));
    contains!(
        error_of(&m, &six("")),
        "thruster_defaults.max_thrust (-5 N) must be >= 0 N"
    );
    let mut m = topic_map();
    set(&mut m, "thruster_defaults.curve", s("t200"));
    contains!(
        error_of(&m, &six("")),
        "thruster_defaults.curve (\"t200\") names no curve"
    );
    let mut m = topic_map();
    set(&mut m, "thruster_defaults.max_thust", d(5.0));
    assert_eq!(error_of(&m, &six("")),
        "unknown parameter `thruster_defaults.max_thust`; valid parameters here are: thruster_defaults.{min_thrust, max_thrust, weight, max_rate, curve, enabled}");
    let mut m = topic_map();
    set(&mut m, "thruster_defaults.enabled", s("yes"));
    contains!(
        error_of(&m, &six("")),
        "thruster_defaults.enabled (",
        "must be true or false (bool), not string"
    );
}

// ------------------------------------------------------------------- the CLI

fn cli(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_thrust_allocator"))
        .args(args)
        .current_dir(repo(""))
        .output()
        .unwrap()
}

#[test]
fn inspect_shows_the_joint_mapping_and_allocate_takes_urdf() {
    let dir = std::env::temp_dir().join(format!("rta-urdf-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = six("")
        .replace("\"t_a\"", "\"rov/t_a\"")
        .replace(">t_a<", ">rov/t_a<");
    let urdf: PathBuf = dir.join("six.urdf");
    std::fs::write(&urdf, text).unwrap();
    let limits = dir.join("limits.yaml");
    std::fs::write(&limits, "/**:\n  ros__parameters:\n    thruster_defaults:\n      min_thrust: -10.0\n      max_thrust: 10.0\n").unwrap();
    let (u, l) = (urdf.to_str().unwrap(), limits.to_str().unwrap());
    let o = cli(&["inspect", "--params-file", l, "--urdf", u]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    contains!(
        out,
        "thrusters from urdf_file",
        "(control frame base_link)",
        "rov_t_a",
        "rov/t_a",
        "gz plugin"
    );
    let o = cli(&["inspect", "--params-file", l, "--urdf", u, "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["urdf"]["thrusters"][0]["joint"], "rov/t_a");
    assert_eq!(v["urdf"]["thrusters"][0]["name"], "rov_t_a");
    let o = cli(&[
        "allocate",
        "--params-file",
        l,
        "--urdf",
        u,
        "--wrench",
        "surge=5",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = cli(&["inspect", "--params-file", l, "--urdf", "/nonexistent.urdf"]);
    assert_eq!(o.status.code(), Some(2));
    contains!(
        String::from_utf8_lossy(&o.stderr),
        "--urdf: urdf_file (/nonexistent.urdf) cannot be read"
    );
}
