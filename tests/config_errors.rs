//! Negative tests: one per configuration error, each checking that the message names the
//! parameter, the value and the reason.
//!
//! Most are one line of a table: `rejects!(test_name: error => check "text")`, where the
//! error comes from one of the helpers below (a shipped file with an edit, a params YAML
//! text, or Walsh on a vehicle) and the check is `is`, `starts_with`, `ends_with`, `contains`
//! (every text given) or `contains_one_of`.

mod common;

use common::{params, repo, set};
use rov_thrust_allocator::config::{Config, ConfigError};
use rov_thrust_allocator::params::{parse_params_yaml, ParamMap, ParamValue};
use rov_thrust_allocator::Allocator;

/// The error of params/ukwial.yaml after `edit`.
fn ukwial_with(edit: impl FnOnce(&mut ParamMap)) -> String {
    file_with("params/ukwial.yaml", edit)
}

/// The error of the params file `path` after `edit`.
fn file_with(path: &str, edit: impl FnOnce(&mut ParamMap)) -> String {
    let mut p = params(path);
    edit(&mut p);
    match Config::from_params(&p) {
        Ok(_) => panic!("the edited configuration was accepted"),
        Err(e) => e.to_string(),
    }
}

/// The error of a params file with this text, for the node `/thrust_allocator`.
fn yaml_error(text: &str) -> String {
    match parse_params_yaml(text, "thrust_allocator", "/") {
        Ok(_) => panic!("the params text was accepted"),
        Err(e) => e.to_string(),
    }
}

/// Walsh's refusal of the params file `path` after `edit` (which must load).
fn walsh_refusal(path: &str, edit: impl FnOnce(&mut ParamMap)) -> String {
    let mut p = params(path);
    set(&mut p, "method", s("walsh"));
    edit(&mut p);
    let c = Config::from_params(&p).unwrap();
    Allocator::new(&c)
        .err()
        .expect("walsh must refuse")
        .to_string()
}

fn d(x: f64) -> ParamValue {
    ParamValue::Double(x)
}

fn s(x: &str) -> ParamValue {
    ParamValue::String(x.into())
}

fn doubles(x: &[f64]) -> ParamValue {
    ParamValue::DoubleArray(x.to_vec())
}

fn strings(x: &[&str]) -> ParamValue {
    ParamValue::StringArray(x.iter().map(|s| s.to_string()).collect())
}

/// Checks the error message `$msg` as the test says.
macro_rules! check {
    ($msg:expr, is $text:expr) => {{
        let msg: &str = &$msg;
        assert_eq!(msg, $text)
    }};
    ($msg:expr, starts_with $text:expr) => {{
        let msg: &str = &$msg;
        assert!(msg.starts_with($text), "{msg}")
    }};
    ($msg:expr, ends_with $text:expr) => {{
        let msg: &str = &$msg;
        assert!(msg.ends_with($text), "{msg}")
    }};
    ($msg:expr, contains $($text:expr),+) => {{
        let msg: &str = &$msg;
        assert!(true $(&& msg.contains($text))+, "{msg}")
    }};
    ($msg:expr, contains_one_of $($text:expr),+) => {{
        let msg: &str = &$msg;
        assert!(false $(|| msg.contains($text))+, "{msg}")
    }};
}

/// One test: `rejects!(name: error message => how "text", …)`.
macro_rules! rejects {
    ($(#[$attr:meta])* $name:ident: $msg:expr => $how:ident $($text:expr),+ $(,)?) => {
        $(#[$attr])*
        #[test]
        fn $name() {
            check!($msg, $how $($text),+);
        }
    };
}

// ------------------------------------------------------------------------------ thrusters

rejects!(config_rejects_max_thrust_not_above_min_thrust:
    ukwial_with(|p| {
        set(p, "thrusters.hfl.min_thrust", d(0.0));
        set(p, "thrusters.hfl.max_thrust", d(0.0));
    })
    => is "thrusters.hfl.max_thrust (0 N) must be greater than min_thrust (0 N)");

rejects!(config_rejects_negative_max_thrust:
    ukwial_with(|p| set(p, "thrusters.hfl.max_thrust", d(-5.0)))
    => starts_with "thrusters.hfl.max_thrust (-5 N) must be >= 0 N");

rejects!(config_rejects_positive_min_thrust:
    ukwial_with(|p| set(p, "thrusters.hrr.min_thrust", d(10.0)))
    => starts_with "thrusters.hrr.min_thrust (10 N) must be <= 0 N");

rejects!(config_rejects_zero_length_direction:
    ukwial_with(|p| set(p, "thrusters.vert.direction", doubles(&[0.0, 0.0, 0.0])))
    => is "thrusters.vert.direction ([0, 0, 0]) has zero length: a thrust axis needs a direction");

rejects!(config_rejects_direction_of_wrong_length:
    ukwial_with(|p| set(p, "thrusters.vert.direction", doubles(&[0.0, 1.0])))
    => is "thrusters.vert.direction ([0, 1]) must have 3 numbers, has 2");

rejects!(config_rejects_unknown_top_level_key_and_lists_valid_ones:
    ukwial_with(|p| set(p, "methd", s("qp")))
    => starts_with "unknown parameter `methd`; valid parameters here are: method, dofs,");

rejects!(config_rejects_unknown_thruster_key_and_lists_valid_ones:
    ukwial_with(|p| set(p, "thrusters.hfl.max_thust", d(5.0)))
    => starts_with "unknown parameter `thrusters.hfl.max_thust`; valid parameters here are: thrusters.hfl.{position, direction");

rejects!(config_rejects_block_for_unlisted_thruster:
    ukwial_with(|p| set(p, "thrusters.extra.max_thrust", d(5.0)))
    => contains "unknown parameter `thrusters.extra.max_thrust`", "hfl, hfr, hrl, hrr, vert");

// --------------------------------------------------------------------------- choices, DOFs

rejects!(config_rejects_unknown_method_and_names_the_choices:
    ukwial_with(|p| set(p, "method", s("nonsense")))
    => is "method (\"nonsense\") is not a method; choose one of qp | wls | pseudoinverse | svd | walsh");

rejects!(config_rejects_unknown_saturation_policy:
    ukwial_with(|p| set(p, "saturation", s("squash")))
    => is "saturation (\"squash\") is not a saturation policy; choose one of clip | scale | redistribute");

rejects!(config_rejects_unknown_dof:
    ukwial_with(|p| set(p, "dofs", strings(&["surge", "spin"])))
    => contains "dofs ([\"surge\", \"spin\"]) names `spin`, which is not a DOF");

rejects!(config_rejects_repeated_dof:
    ukwial_with(|p| set(p, "dofs", strings(&["yaw", "yaw"])))
    => ends_with "lists `yaw` twice");

// ------------------------------------------------------------------------- names, mountings

rejects!(config_rejects_missing_thruster_names:
    ukwial_with(|p| {
        p.remove("thruster_names");
    })
    => starts_with "missing parameter `thruster_names`");

rejects!(config_rejects_thruster_without_mounting:
    ukwial_with(|p| {
        p.remove("thrusters.vert.position");
        p.remove("thrusters.vert.direction");
    })
    => starts_with "missing parameter `thrusters.vert.position`: give position");

rejects!(config_rejects_repeated_thruster_name:
    ukwial_with(|p| set(p, "thruster_names", strings(&["hfl", "hfl"])))
    => is "thruster_names (\"hfl\") appears twice");

rejects!(config_rejects_thruster_name_that_is_not_a_ros_name:
    ukwial_with(|p| set(p, "thruster_names", strings(&["front left"])))
    => is "thruster_names (\"front left\") must be a ROS name: letters, digits and underscores");

// ---------------------------------------------------------------------------------- values

rejects!(config_rejects_non_positive_weight:
    ukwial_with(|p| set(p, "thrusters.hfr.weight", d(0.0)))
    => starts_with "thrusters.hfr.weight (0) must be greater than 0");

rejects!(config_rejects_negative_max_rate:
    ukwial_with(|p| set(p, "thrusters.hfr.max_rate", d(-1.0)))
    => is "thrusters.hfr.max_rate (-1 N/s) must be >= 0 N/s (0 = no rate limit)");

rejects!(config_rejects_value_of_wrong_type:
    ukwial_with(|p| set(p, "thrusters.hfl.max_thrust", s("lots")))
    => is "thrusters.hfl.max_thrust (\"lots\") must be a number (double), not string");

rejects!(config_rejects_non_finite_number:
    ukwial_with(|p| set(p, "thrusters.hfl.max_thrust", d(f64::NAN)))
    => is "thrusters.hfl.max_thrust (NaN) must be a finite number");

rejects!(config_rejects_two_mountings_for_one_thruster:
    ukwial_with(|p| set(p, "thrusters.vert.alpha_deg", d(10.0)))
    => starts_with "thrusters.vert (several mountings) must give exactly one of");

rejects!(config_rejects_incomplete_planar_mounting:
    file_with("tests/data/ukwial_planar.yaml", |p| {
        p.remove("thrusters.hfr.distance");
    })
    => starts_with "missing parameter `thrusters.hfr.distance`: the planar form needs");

// ---------------------------------------------------------------------------------- curves

rejects!(config_rejects_reference_to_undefined_curve:
    ukwial_with(|p| set(p, "thrusters.hfl.curve", s("t300")))
    => is "thrusters.hfl.curve (\"t300\") names no curve; defined curves: ukwial_propeller");

rejects!(config_rejects_non_monotone_curve_table:
    file_with("params/bluerov2.yaml", |p| {
        p.retain(|k, _| !k.starts_with("curves.t200."));
        set(p, "curves.t200.type", s("table"));
        set(p, "curves.t200.thrust", doubles(&[
            -40.0, -30.0, -20.0, -10.0, -2.0, 0.0, 2.0, 10.0, 20.0, 30.0, 40.0, 51.5,
        ]));
        set(p, "curves.t200.command", doubles(&[
            1100.0, 1160.0, 1240.0, 1330.0, 1430.0, 1500.0, 1570.0, 1660.0, 1740.0, 1800.0, 1790.0,
            1900.0,
        ]));
    })
    => starts_with "curves.t200.command ([1100, 1160, 1240, 1330, 1430, 1500, 1570, 1660, 1740, 1800, 1790, 1900]) must be monotone");

rejects!(config_rejects_non_positive_propeller_coefficient:
    ukwial_with(|p| set(p, "curves.ukwial_propeller.k_reverse", d(0.0)))
    => is "curves.ukwial_propeller.k_reverse (0) must be greater than 0 N/(rev/s)^2");

rejects!(config_rejects_unknown_curve_type:
    ukwial_with(|p| set(p, "curves.ukwial_propeller.type", s("cubic")))
    => is "curves.ukwial_propeller.type (\"cubic\") is not a curve type; choose quadratic | table | measured");

// ------------------------------------------------------------------ measured curves, battery

/// The BlueROV2's measured T200 curve with table `v16` replaced by inline rows.
fn inline_t200(command: &[f64], force: &[f64], current: &[f64]) -> String {
    file_with("params/bluerov2.yaml", |p| {
        p.remove("curves.t200.tables.v16.file");
        set(p, "curves.t200.tables.v16.command", doubles(command));
        set(p, "curves.t200.tables.v16.force", doubles(force));
        set(p, "curves.t200.tables.v16.current", doubles(current));
    })
}

rejects!(config_rejects_a_measured_table_without_its_voltage:
    file_with("params/bluerov2.yaml", |p| {
        p.remove("curves.t200.tables.v12.voltage");
    })
    => starts_with "missing parameter `curves.t200.tables.v12.voltage`: the supply voltage the table was measured at");

rejects!(config_rejects_a_measured_table_file_that_does_not_exist:
    file_with("params/bluerov2.yaml", |p| {
        set(p, "curves.t200.tables.v12.file", s("no/such/t200_12V.csv"));
    })
    => starts_with "curves.t200.tables.v12.file (\"no/such/t200_12V.csv\") cannot be read:");

rejects!(config_rejects_a_measured_table_given_both_as_file_and_inline:
    file_with("params/bluerov2.yaml", |p| {
        set(p, "curves.t200.tables.v12.force", doubles(&[-1.0, 0.0, 1.0]));
    })
    => is "curves.t200.tables.v12.force (given) cannot be set with file: give the rows in the file or inline, not both");

rejects!(config_rejects_inline_rows_of_unequal_length:
    inline_t200(&[1100.0, 1500.0, 1900.0], &[-40.0, 0.0, 50.0], &[20.0, 0.0])
    => is "curves.t200.tables.v16.current (2 rows) must have as many rows as command (3)");

rejects!(config_rejects_a_measured_table_that_gives_no_reverse_thrust:
    inline_t200(&[1100.0, 1500.0, 1900.0], &[0.0, 0.0, 50.0], &[0.0, 0.0, 20.0])
    => starts_with "curves.t200.tables.v16.force ([0, 50] N) must run from a reverse (negative) force to a forward (positive) one");

rejects!(config_rejects_a_negative_measured_current:
    inline_t200(&[1100.0, 1500.0, 1900.0], &[-40.0, 0.0, 50.0], &[20.0, -0.5, 20.0])
    => is "curves.t200.tables.v16.current (-0.5 A) row 2 is negative: a thruster draws current, it does not give it");

rejects!(config_rejects_a_dead_band_on_a_measured_curve:
    file_with("params/bluerov2.yaml", |p| set(p, "curves.t200.deadband", d(0.2)))
    => starts_with "curves.t200.deadband (given) does not apply to a measured curve");

rejects!(config_rejects_an_unknown_force_unit:
    file_with("params/bluerov2.yaml", |p| set(p, "curves.t200.force_unit", s("lbf")))
    => is "curves.t200.force_unit (\"lbf\") is not a force unit; choose N | kgf");

rejects!(config_rejects_a_supply_voltage_of_zero:
    file_with("params/bluerov2.yaml", |p| set(p, "supply_voltage", d(0.0)))
    => is "supply_voltage (0 V) must be in (0, 1000] V");

rejects!(config_rejects_a_negative_current_budget:
    file_with("params/bluerov2.yaml", |p| set(p, "max_current", d(-3.0)))
    => is "max_current (-3 A) must be >= 0 A (0 = no budget)");

rejects!(config_rejects_an_unknown_dead_band_policy:
    file_with("params/bluerov2.yaml", |p| set(p, "deadband", s("push")))
    => is "deadband (\"push\") is not a dead-band policy; choose one of ignore | nullspace");

rejects!(config_rejects_a_battery_timeout_of_zero:
    file_with("params/bluerov2.yaml", |p| set(p, "battery_timeout", d(0.0)))
    => is "battery_timeout (0 s) must be greater than 0 s");

rejects!(config_rejects_a_curve_table_that_does_not_span_zero:
    ukwial_with(|p| {
        set(p, "curves.ukwial_propeller.type", s("table"));
        for k in ["k_forward", "k_reverse"] {
            p.remove(&format!("curves.ukwial_propeller.{k}"));
        }
        set(p, "curves.ukwial_propeller.thrust", doubles(&[1.0, 2.0]));
        set(p, "curves.ukwial_propeller.command", doubles(&[1600.0, 1700.0]));
    })
    => is "curves.ukwial_propeller.thrust ([1, 2] N) must span 0 N, so zero thrust has a command");

rejects!(config_rejects_a_negative_deadband:
    ukwial_with(|p| set(p, "curves.ukwial_propeller.deadband", d(-1.0)))
    => is "curves.ukwial_propeller.deadband (-1 N) must be >= 0 N");

// ------------------------------------------------------------------------- node and ranges

rejects!(config_rejects_non_positive_wrench_timeout:
    ukwial_with(|p| set(p, "wrench_timeout", d(0.0)))
    => is "wrench_timeout (0 s) must be greater than 0 s");

rejects!(config_rejects_dof_priority_out_of_range:
    ukwial_with(|p| set(p, "dof_priority.yaw", d(-1.0)))
    => is "dof_priority.yaw (-1) must be in (0, 1e4]");

rejects!(config_rejects_a_position_in_millimetres:
    ukwial_with(|p| set(p, "thrusters.vert.position", doubles(&[0.0, 0.0, 1e300])))
    => starts_with "thrusters.vert.position ([0, 0, 1e300]) is beyond 1000 m from the centre of gravity");

rejects!(config_rejects_an_absurd_thrust_limit:
    ukwial_with(|p| set(p, "thrusters.vert.max_thrust", d(1e300)))
    => starts_with "thrusters.vert.max_thrust (1e300 N) is beyond 1e7 N");

rejects!(config_rejects_an_absurd_weight:
    ukwial_with(|p| set(p, "thrusters.vert.weight", d(1e300)))
    => starts_with "thrusters.vert.weight (1e300) must be in [1e-6, 1e6]");

rejects!(config_rejects_an_all_zero_effectiveness:
    ukwial_with(|p| set(p, "thrusters.hfl.effectiveness", doubles(&[0.0; 6])))
    => is "thrusters.hfl.effectiveness ([0, 0, 0, 0, 0, 0]) is all zeros: the thruster would do nothing");

rejects!(config_rejects_svd_floor_out_of_range:
    ukwial_with(|p| set(p, "svd_floor", d(1.5)))
    => is "svd_floor (1.5) must be in [0, 1)");

rejects!(config_rejects_an_empty_dof_list:
    ukwial_with(|p| set(p, "dofs", strings(&[])))
    => is "dofs ([]) must list at least one DOF");

// ---------------------------------------------------------------------------- controllability

rejects!(
    /// Ukwial has no thruster for roll.
    config_rejects_vehicle_that_cannot_control_a_dof_and_names_it_with_the_rank:
    ukwial_with(|p| set(p, "dofs", strings(&["surge", "sway", "roll", "yaw"])))
    => starts_with "the enabled thrusters cannot control roll: the configuration matrix has rank 3 for 4 DOFs");

rejects!(config_rejects_disabling_the_only_heave_thruster:
    ukwial_with(|p| set(p, "thrusters.vert.enabled", ParamValue::Bool(false)))
    => starts_with "the enabled thrusters cannot control heave: the configuration matrix has rank 3 for 4 DOFs (disabled: vert");

rejects!(config_names_every_dof_lost_and_the_true_rank_when_three_thrusters_are_off:
    ukwial_with(|p| {
        for t in ["hfl", "hfr", "hrl"] {
            set(p, &format!("thrusters.{t}.enabled"), ParamValue::Bool(false));
        }
    })
    => starts_with "the enabled thrusters cannot control surge, sway, yaw: the configuration matrix has rank 2 for 4 DOFs");

#[test]
fn config_rejects_thrusters_whose_lines_all_meet_in_one_point() {
    // Four thrusters whose thrust lines all pass through (0.3, 0.1): no yaw independent of the
    // forces, so T has rank 2 for 3 DOFs (an eigenvalue-based rank would call it 3).
    let mut p = ParamMap::new();
    set(&mut p, "dofs", strings(&["surge", "sway", "yaw"]));
    set(&mut p, "thruster_names", strings(&["a", "b", "c", "d"]));
    for (name, dir) in [
        ("a", [1.0, 0.0]),
        ("b", [0.0, 1.0]),
        ("c", [1.0, 1.0]),
        ("d", [1.0, -1.0]),
    ] {
        // position = (0.3, 0.1) − 0.5 · direction: on the line through the common point.
        let pos = [0.3 - 0.5 * dir[0], 0.1 - 0.5 * dir[1], 0.0];
        set(&mut p, &format!("thrusters.{name}.position"), doubles(&pos));
        set(
            &mut p,
            &format!("thrusters.{name}.direction"),
            doubles(&[dir[0], dir[1], 0.0]),
        );
        set(&mut p, &format!("thrusters.{name}.min_thrust"), d(-10.0));
        set(&mut p, &format!("thrusters.{name}.max_thrust"), d(10.0));
    }
    let msg = Config::from_params(&p).unwrap_err().to_string();
    check!(msg, contains "configuration matrix has rank 2 for 3 DOFs");
}

// ----------------------------------------------------------------------------------- walsh

/// The BlueROV2 Heavy with its rear-port vertical mounted upside down: every row keeps equal
/// magnitudes, but heave reads [+ + + −], no row of W₄ in any order.
fn flip_rear_port_vertical(p: &mut ParamMap) {
    set(
        p,
        "thrusters.vertical_rear_port.direction",
        doubles(&[0.0, 0.0, -1.0]),
    );
}

#[test]
fn walsh_refuses_a_vehicle_without_the_walsh_structure_and_says_what_is_missing() {
    let msg = walsh_refusal("params/bluerov2_heavy.yaml", flip_rear_port_vertical);
    check!(msg, starts_with "method (\"walsh\") cannot be used on this vehicle:");
    check!(msg, contains "the rows of the group {heave, roll, pitch} driven by {vertical_front_starboard, vertical_front_port, vertical_rear_starboard, vertical_rear_port} have sign patterns heave [+, +, +, -]; roll [-, +, -, -]; pitch [-, -, +, -]",
                "which are not plus or minus distinct rows of the Walsh matrix W4 in any order of its thrusters, so T is not row-orthogonal");
}

rejects!(walsh_refuses_unequal_magnitudes:
    walsh_refusal("params/ukwial.yaml", |p| {
        set(p, "thrusters.hfl.effectiveness", doubles(&[0.9, 0.485, 0.0, 0.0, 0.0, 0.332]));
    })
    => contains "row surge of the group {surge, sway, yaw} driven by {hfl, hfr, hrl, hrr} is [0.9000, 0.8750, -0.8750, -0.8750]",
                "equal magnitude");

rejects!(walsh_refuses_unequal_weights_within_a_group:
    walsh_refusal("params/bluerov2_heavy.yaml", |p| {
        set(p, "thrusters.vertical_front_port.weight", d(2.0));
    })
    => is "method (\"walsh\") cannot be used on this vehicle: the group {heave, roll, pitch} driven by {vertical_front_starboard, vertical_front_port, vertical_rear_starboard, vertical_rear_port} has unequal weights [1, 2, 1, 1]: the Walsh method is the equal-weight (H = I) solution and would ignore them; use pseudoinverse for weighted allocation");

rejects!(walsh_refuses_a_group_of_a_size_without_a_walsh_matrix:
    walsh_refusal("tests/data/sixteen_thrusters.yaml", |_| {})
    => contains "has 16 enabled thrusters; the Walsh method needs groups of 1, 2, 4 or 8 thrusters");

rejects!(walsh_refuses_an_unstructured_vehicle_even_with_a_thruster_disabled_in_the_file:
    walsh_refusal("params/bluerov2_heavy.yaml", |p| {
        flip_rear_port_vertical(p);
        set(p, "thrusters.vertical_rear_starboard.enabled", ParamValue::Bool(false));
    })
    => starts_with "method (\"walsh\") cannot be used on this vehicle:");

// ------------------------------------------------------------------------------ params files

rejects!(params_file_without_a_section_for_the_node_is_rejected:
    yaml_error("other_node:\n  ros__parameters: {method: qp}\n")
    => is "no parameters for node /thrust_allocator: expected a top-level `/**`, `thrust_allocator`, `/thrust_allocator` section with `ros__parameters`");

rejects!(params_file_with_invalid_yaml_is_rejected:
    yaml_error("thrust_allocator: [unclosed\n")
    => starts_with "invalid YAML:");

rejects!(config_rejects_a_list_of_mixed_types:
    yaml_error("/**:\n  ros__parameters:\n    dofs: [surge, 3]\n")
    => is "dofs ([surge, 3]) mixes types in one list, which ROS parameters cannot hold");

rejects!(params_section_that_is_not_a_map_is_rejected:
    yaml_error("thrust_allocator:\n  ros__parameters:\n")
    => is "invalid YAML: section `thrust_allocator` has no `ros__parameters` map (parameter names to values)");

#[test]
fn missing_params_file_is_named() {
    let e = Config::from_files(&[repo("params/none.yaml")], "thrust_allocator", "/").unwrap_err();
    assert!(matches!(e, ConfigError::Io { .. }));
    check!(e.to_string(), contains "params/none.yaml: cannot read: no such file or directory");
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
    let e = Config::from_files(std::slice::from_ref(&path), "thrust_allocator", "/")
        .unwrap_err()
        .to_string();
    let expected = format!(
        "{}: thrusters.hfl.max_thrust (-5 N) must be >= 0 N",
        path.display()
    );
    check!(e, starts_with expected.as_str());
}

#[test]
fn sections_are_matched_as_rcl_does() {
    let text = "/**:\n  ros__parameters:\n    method: qp\n/rov1/alloc:\n  ros__parameters:\n    method: svd\nalloc:\n  ros__parameters:\n    saturation: clip\n";
    let m = parse_params_yaml(text, "alloc", "/rov1").unwrap();
    assert_eq!(
        m.get("method"),
        Some(&s("svd")),
        "the fully qualified section overrides /**"
    );
    assert_eq!(m.get("saturation"), Some(&s("clip")));
    let m = parse_params_yaml(text, "other", "/").unwrap();
    assert_eq!(
        m.get("method"),
        Some(&s("qp")),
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
