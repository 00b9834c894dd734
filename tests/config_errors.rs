//! Negative tests: one per configuration error, each checking that the message names the
//! parameter, the value and the reason.

mod common;

use common::{params, repo, set};
use rov_thrust_allocator::config::{Config, ConfigError};
use rov_thrust_allocator::params::{parse_params_yaml, ParamValue};
use rov_thrust_allocator::Allocator;

fn ukwial_with(edit: impl FnOnce(&mut rov_thrust_allocator::params::ParamMap)) -> String {
    let mut p = params("params/ukwial.yaml");
    edit(&mut p);
    match Config::from_params(&p) {
        Ok(_) => panic!("the edited configuration was accepted"),
        Err(e) => e.to_string(),
    }
}

fn d(x: f64) -> ParamValue {
    ParamValue::Double(x)
}

fn s(x: &str) -> ParamValue {
    ParamValue::String(x.into())
}

#[test]
fn config_rejects_max_thrust_not_above_min_thrust() {
    let msg = ukwial_with(|p| {
        set(p, "thrusters.hfl.min_thrust", d(0.0));
        set(p, "thrusters.hfl.max_thrust", d(0.0));
    });
    assert_eq!(
        msg,
        "thrusters.hfl.max_thrust (0 N) must be greater than min_thrust (0 N)"
    );
}

#[test]
fn config_rejects_negative_max_thrust() {
    let msg = ukwial_with(|p| set(p, "thrusters.hfl.max_thrust", d(-5.0)));
    assert!(
        msg.starts_with("thrusters.hfl.max_thrust (-5 N) must be >= 0 N"),
        "{msg}"
    );
}

#[test]
fn config_rejects_positive_min_thrust() {
    let msg = ukwial_with(|p| set(p, "thrusters.hrr.min_thrust", d(10.0)));
    assert!(
        msg.starts_with("thrusters.hrr.min_thrust (10 N) must be <= 0 N"),
        "{msg}"
    );
}

#[test]
fn config_rejects_zero_length_direction() {
    let msg = ukwial_with(|p| {
        set(
            p,
            "thrusters.vert.direction",
            ParamValue::DoubleArray(vec![0.0, 0.0, 0.0]),
        )
    });
    assert_eq!(
        msg,
        "thrusters.vert.direction ([0, 0, 0]) has zero length: a thrust axis needs a direction"
    );
}

#[test]
fn config_rejects_direction_of_wrong_length() {
    let msg = ukwial_with(|p| {
        set(
            p,
            "thrusters.vert.direction",
            ParamValue::DoubleArray(vec![0.0, 1.0]),
        )
    });
    assert_eq!(
        msg,
        "thrusters.vert.direction ([0, 1]) must have 3 numbers, has 2"
    );
}

#[test]
fn config_rejects_unknown_top_level_key_and_lists_valid_ones() {
    let msg = ukwial_with(|p| set(p, "methd", s("qp")));
    assert!(
        msg.starts_with("unknown parameter `methd`; valid parameters here are: method, dofs,"),
        "{msg}"
    );
}

#[test]
fn config_rejects_unknown_thruster_key_and_lists_valid_ones() {
    let msg = ukwial_with(|p| set(p, "thrusters.hfl.max_thust", d(5.0)));
    assert!(msg.starts_with("unknown parameter `thrusters.hfl.max_thust`; valid parameters here are: thrusters.hfl.{position, direction"), "{msg}");
}

#[test]
fn config_rejects_block_for_unlisted_thruster() {
    let msg = ukwial_with(|p| set(p, "thrusters.extra.max_thrust", d(5.0)));
    assert!(
        msg.contains("unknown parameter `thrusters.extra.max_thrust`")
            && msg.contains("hfl, hfr, hrl, hrr, vert"),
        "{msg}"
    );
}

#[test]
fn config_rejects_unknown_method_and_names_the_choices() {
    let msg = ukwial_with(|p| set(p, "method", s("nonsense")));
    assert_eq!(msg, "method (\"nonsense\") is not a method; choose one of qp | wls | pseudoinverse | svd | walsh");
}

#[test]
fn config_rejects_unknown_saturation_policy() {
    let msg = ukwial_with(|p| set(p, "saturation", s("squash")));
    assert_eq!(msg, "saturation (\"squash\") is not a saturation policy; choose one of clip | scale | redistribute");
}

#[test]
fn config_rejects_unknown_dof() {
    let msg = ukwial_with(|p| {
        set(
            p,
            "dofs",
            ParamValue::StringArray(vec!["surge".into(), "spin".into()]),
        )
    });
    assert!(
        msg.contains("dofs ([\"surge\", \"spin\"]) names `spin`, which is not a DOF"),
        "{msg}"
    );
}

#[test]
fn config_rejects_repeated_dof() {
    let msg = ukwial_with(|p| {
        set(
            p,
            "dofs",
            ParamValue::StringArray(vec!["yaw".into(), "yaw".into()]),
        )
    });
    assert!(msg.ends_with("lists `yaw` twice"), "{msg}");
}

#[test]
fn config_rejects_missing_thruster_names() {
    let msg = ukwial_with(|p| {
        p.remove("thruster_names");
    });
    assert!(
        msg.starts_with("missing parameter `thruster_names`"),
        "{msg}"
    );
}

#[test]
fn config_rejects_thruster_without_mounting() {
    let msg = ukwial_with(|p| {
        p.remove("thrusters.vert.position");
        p.remove("thrusters.vert.direction");
    });
    assert!(
        msg.starts_with("missing parameter `thrusters.vert.position`: give position"),
        "{msg}"
    );
}

#[test]
fn config_rejects_repeated_thruster_name() {
    let msg = ukwial_with(|p| {
        set(
            p,
            "thruster_names",
            ParamValue::StringArray(vec!["hfl".into(), "hfl".into()]),
        );
    });
    assert_eq!(msg, "thruster_names (\"hfl\") appears twice");
}

#[test]
fn config_rejects_thruster_name_that_is_not_a_ros_name() {
    let msg = ukwial_with(|p| {
        set(
            p,
            "thruster_names",
            ParamValue::StringArray(vec!["front left".into()]),
        )
    });
    assert_eq!(
        msg,
        "thruster_names (\"front left\") must be a ROS name: letters, digits and underscores"
    );
}

#[test]
fn config_rejects_non_positive_weight() {
    let msg = ukwial_with(|p| set(p, "thrusters.hfr.weight", d(0.0)));
    assert!(
        msg.starts_with("thrusters.hfr.weight (0) must be greater than 0"),
        "{msg}"
    );
}

#[test]
fn config_rejects_negative_max_rate() {
    let msg = ukwial_with(|p| set(p, "thrusters.hfr.max_rate", d(-1.0)));
    assert_eq!(
        msg,
        "thrusters.hfr.max_rate (-1 N/s) must be >= 0 N/s (0 = no rate limit)"
    );
}

#[test]
fn config_rejects_value_of_wrong_type() {
    let msg = ukwial_with(|p| set(p, "thrusters.hfl.max_thrust", s("lots")));
    assert_eq!(
        msg,
        "thrusters.hfl.max_thrust (\"lots\") must be a number (double), not string"
    );
}

#[test]
fn config_rejects_non_finite_number() {
    let msg = ukwial_with(|p| set(p, "thrusters.hfl.max_thrust", d(f64::NAN)));
    assert_eq!(
        msg,
        "thrusters.hfl.max_thrust (NaN) must be a finite number"
    );
}

#[test]
fn config_rejects_two_mountings_for_one_thruster() {
    let msg = ukwial_with(|p| set(p, "thrusters.vert.alpha_deg", d(10.0)));
    assert!(
        msg.starts_with("thrusters.vert (several mountings) must give exactly one of"),
        "{msg}"
    );
}

#[test]
fn config_rejects_incomplete_planar_mounting() {
    let mut p = params("tests/data/ukwial_planar.yaml");
    p.remove("thrusters.hfr.distance");
    let msg = Config::from_params(&p).unwrap_err().to_string();
    assert!(
        msg.starts_with("missing parameter `thrusters.hfr.distance`: the planar form needs"),
        "{msg}"
    );
}

#[test]
fn config_rejects_reference_to_undefined_curve() {
    let msg = ukwial_with(|p| set(p, "thrusters.hfl.curve", s("t300")));
    assert_eq!(
        msg,
        "thrusters.hfl.curve (\"t300\") names no curve; defined curves: ukwial_propeller"
    );
}

#[test]
fn config_rejects_non_monotone_curve_table() {
    let mut p = params("params/bluerov2.yaml");
    set(
        &mut p,
        "curves.t200.command",
        ParamValue::DoubleArray(vec![
            1100.0, 1160.0, 1240.0, 1330.0, 1430.0, 1500.0, 1570.0, 1660.0, 1740.0, 1800.0, 1790.0,
            1900.0,
        ]),
    );
    let msg = Config::from_params(&p).unwrap_err().to_string();
    assert!(
        msg.starts_with("curves.t200.command ([1100, 1160, 1240, 1330, 1430, 1500, 1570, 1660, 1740, 1800, 1790, 1900]) must be monotone"),
        "{msg}"
    );
}

#[test]
fn config_rejects_non_positive_propeller_coefficient() {
    let msg = ukwial_with(|p| set(p, "curves.ukwial_propeller.k_reverse", d(0.0)));
    assert_eq!(
        msg,
        "curves.ukwial_propeller.k_reverse (0) must be greater than 0 N/(rev/s)^2"
    );
}

#[test]
fn config_rejects_unknown_curve_type() {
    let msg = ukwial_with(|p| set(p, "curves.ukwial_propeller.type", s("cubic")));
    assert_eq!(
        msg,
        "curves.ukwial_propeller.type (\"cubic\") is not a curve type; choose quadratic | table"
    );
}

#[test]
fn config_rejects_non_positive_wrench_timeout() {
    let msg = ukwial_with(|p| set(p, "wrench_timeout", d(0.0)));
    assert_eq!(msg, "wrench_timeout (0 s) must be greater than 0 s");
}

#[test]
fn config_rejects_dof_priority_out_of_range() {
    let msg = ukwial_with(|p| set(p, "dof_priority.yaw", d(-1.0)));
    assert_eq!(msg, "dof_priority.yaw (-1) must be in (0, 1e4]");
}

#[test]
fn config_rejects_vehicle_that_cannot_control_a_dof_and_names_it_with_the_rank() {
    // Ukwial has no thruster for roll.
    let msg = ukwial_with(|p| {
        set(
            p,
            "dofs",
            ParamValue::StringArray(vec![
                "surge".into(),
                "sway".into(),
                "roll".into(),
                "yaw".into(),
            ]),
        );
    });
    assert!(msg.starts_with("the enabled thrusters cannot control roll: the configuration matrix has rank 3 for 4 DOFs"), "{msg}");
}

#[test]
fn config_rejects_disabling_the_only_heave_thruster() {
    let msg = ukwial_with(|p| set(p, "thrusters.vert.enabled", ParamValue::Bool(false)));
    assert!(msg.starts_with("the enabled thrusters cannot control heave: the configuration matrix has rank 3 for 4 DOFs (disabled: vert"), "{msg}");
}

#[test]
fn walsh_refuses_a_vehicle_without_the_walsh_structure_and_says_what_is_missing() {
    let mut p = params("params/bluerov2_heavy.yaml");
    set(&mut p, "method", s("walsh"));
    let c = Config::from_params(&p).unwrap();
    let msg = Allocator::new(&c)
        .err()
        .expect("walsh must refuse")
        .to_string();
    assert!(
        msg.starts_with("method (\"walsh\") cannot be used on this vehicle:"),
        "{msg}"
    );
    assert!(
        msg.contains("not row-orthogonal") || msg.contains("exactly 4"),
        "{msg}"
    );
}

#[test]
fn walsh_refuses_unequal_magnitudes() {
    let mut p = params("params/ukwial.yaml");
    set(&mut p, "method", s("walsh"));
    set(
        &mut p,
        "thrusters.hfl.effectiveness",
        ParamValue::DoubleArray(vec![0.9, 0.485, 0.0, 0.0, 0.0, 0.332]),
    );
    let c = Config::from_params(&p).unwrap();
    let msg = Allocator::new(&c)
        .err()
        .expect("walsh must refuse")
        .to_string();
    assert!(msg.contains("row surge of the group {surge, sway, yaw} driven by {hfl, hfr, hrl, hrr} is [0.9000, 0.8750, -0.8750, -0.8750]"), "{msg}");
    assert!(msg.contains("equal magnitude"), "{msg}");
}

#[test]
fn params_file_without_a_section_for_the_node_is_rejected() {
    let e = parse_params_yaml(
        "other_node:\n  ros__parameters: {method: qp}\n",
        "thrust_allocator",
        "/",
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "no parameters for node /thrust_allocator: expected a top-level `/**`, `thrust_allocator`, `/thrust_allocator` section with `ros__parameters`"
    );
}

#[test]
fn params_file_with_invalid_yaml_is_rejected() {
    let e =
        parse_params_yaml("thrust_allocator: [unclosed\n", "thrust_allocator", "/").unwrap_err();
    assert!(e.to_string().starts_with("invalid YAML:"), "{e}");
}

#[test]
fn missing_params_file_is_named() {
    let e = Config::from_files(&[repo("params/none.yaml")], "thrust_allocator", "/").unwrap_err();
    assert!(matches!(e, ConfigError::Io { .. }));
    assert!(
        e.to_string()
            .contains("params/none.yaml: cannot read: no such file or directory"),
        "{e}"
    );
}

#[test]
fn errors_from_a_file_name_the_file() {
    let dir = std::env::temp_dir().join(format!("rta-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.yaml");
    let text = std::fs::read_to_string(repo("params/ukwial.yaml"))
        .unwrap()
        .replace("max_thrust: 150.0               # N", "max_thrust: -5.0");
    std::fs::write(&path, text).unwrap();
    let e = Config::from_files(&[path.clone()], "thrust_allocator", "/")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with(&format!(
            "{}: thrusters.hfl.max_thrust (-5 N) must be >= 0 N",
            path.display()
        )),
        "{e}"
    );
}

#[test]
fn sections_are_matched_as_rcl_does() {
    let text = "/**:\n  ros__parameters:\n    method: qp\n/rov1/alloc:\n  ros__parameters:\n    method: svd\nalloc:\n  ros__parameters:\n    saturation: clip\n";
    let m = parse_params_yaml(text, "alloc", "/rov1").unwrap();
    assert_eq!(
        m.get("method"),
        Some(&ParamValue::String("svd".into())),
        "the fully qualified section overrides /**"
    );
    assert_eq!(
        m.get("saturation"),
        Some(&ParamValue::String("clip".into()))
    );
    let m = parse_params_yaml(text, "other", "/").unwrap();
    assert_eq!(
        m.get("method"),
        Some(&ParamValue::String("qp".into())),
        "only /** applies to another node"
    );
}

#[test]
fn shipped_vehicles_load_and_round_trip_through_parameters() {
    for f in [
        "params/ukwial.yaml",
        "params/bluerov2.yaml",
        "params/bluerov2_heavy.yaml",
    ] {
        let c = common::load(f);
        let again = Config::from_params(&c.to_params()).unwrap();
        assert_eq!(c, again, "{f}");
        Allocator::new(&c).unwrap();
    }
}

#[test]
fn config_rejects_thrusters_whose_lines_all_meet_in_one_point() {
    // Four thrusters whose thrust lines all pass through (0.3, 0.1): no yaw independent of the
    // forces, so T has rank 2 for 3 DOFs (an eigenvalue-based rank would call it 3).
    let mut p = rov_thrust_allocator::params::ParamMap::new();
    set(
        &mut p,
        "dofs",
        ParamValue::StringArray(vec!["surge".into(), "sway".into(), "yaw".into()]),
    );
    set(
        &mut p,
        "thruster_names",
        ParamValue::StringArray(["a", "b", "c", "d"].map(String::from).to_vec()),
    );
    for (name, dir) in [
        ("a", [1.0, 0.0]),
        ("b", [0.0, 1.0]),
        ("c", [1.0, 1.0]),
        ("d", [1.0, -1.0]),
    ] {
        // position = (0.3, 0.1) − 0.5 · direction: on the line through the common point.
        let pos = vec![0.3 - 0.5 * dir[0], 0.1 - 0.5 * dir[1], 0.0];
        set(
            &mut p,
            &format!("thrusters.{name}.position"),
            ParamValue::DoubleArray(pos),
        );
        set(
            &mut p,
            &format!("thrusters.{name}.direction"),
            ParamValue::DoubleArray(vec![dir[0], dir[1], 0.0]),
        );
        set(&mut p, &format!("thrusters.{name}.min_thrust"), d(-10.0));
        set(&mut p, &format!("thrusters.{name}.max_thrust"), d(10.0));
    }
    let msg = Config::from_params(&p).unwrap_err().to_string();
    assert!(
        msg.contains("configuration matrix has rank 2 for 3 DOFs"),
        "{msg}"
    );
}

#[test]
fn config_names_every_dof_lost_and_the_true_rank_when_three_thrusters_are_off() {
    let msg = ukwial_with(|p| {
        for t in ["hfl", "hfr", "hrl"] {
            set(
                p,
                &format!("thrusters.{t}.enabled"),
                ParamValue::Bool(false),
            );
        }
    });
    assert!(msg.starts_with("the enabled thrusters cannot control surge, sway, yaw: the configuration matrix has rank 2 for 4 DOFs"), "{msg}");
}

#[test]
fn walsh_refuses_an_unstructured_vehicle_even_with_a_thruster_disabled_in_the_file() {
    let mut p = params("params/bluerov2_heavy.yaml");
    set(&mut p, "method", s("walsh"));
    set(
        &mut p,
        "thrusters.vertical_rear_port.enabled",
        ParamValue::Bool(false),
    );
    let c = Config::from_params(&p).unwrap();
    let msg = Allocator::new(&c)
        .err()
        .expect("walsh must refuse")
        .to_string();
    assert!(
        msg.starts_with("method (\"walsh\") cannot be used on this vehicle:"),
        "{msg}"
    );
}

#[test]
fn config_rejects_a_position_in_millimetres() {
    let msg = ukwial_with(|p| {
        set(
            p,
            "thrusters.vert.position",
            ParamValue::DoubleArray(vec![0.0, 0.0, 1e300]),
        )
    });
    assert!(
        msg.starts_with(
            "thrusters.vert.position ([0, 0, 1e300]) is beyond 1000 m from the centre of gravity"
        ),
        "{msg}"
    );
}

#[test]
fn config_rejects_an_absurd_thrust_limit() {
    let msg = ukwial_with(|p| set(p, "thrusters.vert.max_thrust", d(1e300)));
    assert!(
        msg.starts_with("thrusters.vert.max_thrust (1e300 N) is beyond 1e7 N"),
        "{msg}"
    );
}

#[test]
fn config_rejects_an_absurd_weight() {
    let msg = ukwial_with(|p| set(p, "thrusters.vert.weight", d(1e300)));
    assert!(
        msg.starts_with("thrusters.vert.weight (1e300) must be in [1e-6, 1e6]"),
        "{msg}"
    );
}

#[test]
fn config_rejects_an_all_zero_effectiveness() {
    let msg = ukwial_with(|p| {
        set(
            p,
            "thrusters.hfl.effectiveness",
            ParamValue::DoubleArray(vec![0.0; 6]),
        )
    });
    assert_eq!(msg, "thrusters.hfl.effectiveness ([0, 0, 0, 0, 0, 0]) is all zeros: the thruster would do nothing");
}

#[test]
fn config_rejects_svd_floor_out_of_range() {
    let msg = ukwial_with(|p| set(p, "svd_floor", d(1.5)));
    assert_eq!(msg, "svd_floor (1.5) must be in [0, 1)");
}

#[test]
fn config_rejects_a_curve_table_that_does_not_span_zero() {
    let msg = ukwial_with(|p| {
        set(p, "curves.ukwial_propeller.type", s("table"));
        for k in ["k_forward", "k_reverse"] {
            p.remove(&format!("curves.ukwial_propeller.{k}"));
        }
        set(
            p,
            "curves.ukwial_propeller.thrust",
            ParamValue::DoubleArray(vec![1.0, 2.0]),
        );
        set(
            p,
            "curves.ukwial_propeller.command",
            ParamValue::DoubleArray(vec![1600.0, 1700.0]),
        );
    });
    assert_eq!(
        msg,
        "curves.ukwial_propeller.thrust ([1, 2] N) must span 0 N, so zero thrust has a command"
    );
}

#[test]
fn config_rejects_a_negative_deadband() {
    let msg = ukwial_with(|p| set(p, "curves.ukwial_propeller.deadband", d(-1.0)));
    assert_eq!(
        msg,
        "curves.ukwial_propeller.deadband (-1 N) must be >= 0 N"
    );
}

#[test]
fn config_rejects_an_empty_dof_list() {
    let msg = ukwial_with(|p| set(p, "dofs", ParamValue::StringArray(vec![])));
    assert_eq!(msg, "dofs ([]) must list at least one DOF");
}

#[test]
fn config_rejects_a_list_of_mixed_types() {
    let e = parse_params_yaml(
        "/**:\n  ros__parameters:\n    dofs: [surge, 3]\n",
        "thrust_allocator",
        "/",
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "dofs ([surge, 3]) mixes types in one list, which ROS parameters cannot hold"
    );
}

#[test]
fn params_section_that_is_not_a_map_is_rejected() {
    let e = parse_params_yaml(
        "thrust_allocator:\n  ros__parameters:\n",
        "thrust_allocator",
        "/",
    )
    .unwrap_err();
    assert_eq!(e.to_string(), "invalid YAML: section `thrust_allocator` has no `ros__parameters` map (parameter names to values)");
}
