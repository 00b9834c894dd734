//! Property tests on random vehicles and wrenches (proptest).

mod common;

use proptest::prelude::*;
use rov_thrust_allocator::config::{Config, Method, SaturationPolicy};
use rov_thrust_allocator::dof::Dof;
use rov_thrust_allocator::params::{ParamMap, ParamValue};
use rov_thrust_allocator::{Allocator, Status};

/// One random thruster: position, direction, min and max thrust, weight.
type RandomThruster = ([f64; 3], [f64; 3], f64, f64, f64);

/// A random vehicle: the DOFs, and per thruster position, direction, limits and weight.
#[derive(Clone, Debug)]
struct Vehicle {
    dofs: Vec<Dof>,
    thrusters: Vec<RandomThruster>,
    max_rate: Option<f64>,
}

fn vehicle(equal_weights: bool) -> impl Strategy<Value = Vehicle> {
    let dofs = prop_oneof![
        Just(Dof::ALL.to_vec()),
        Just(vec![Dof::Surge, Dof::Sway, Dof::Yaw]),
        Just(vec![Dof::Surge, Dof::Sway, Dof::Heave, Dof::Yaw]),
        Just(vec![
            Dof::Surge,
            Dof::Heave,
            Dof::Roll,
            Dof::Pitch,
            Dof::Yaw
        ]),
    ];
    dofs.prop_flat_map(move |dofs| {
        let m = dofs.len();
        let thruster = (
            prop::array::uniform3(-0.5f64..0.5),
            prop::array::uniform3(-1.0f64..1.0).prop_filter("non-zero direction", |d| {
                d.iter().map(|x| x * x).sum::<f64>() > 0.05
            }),
            -100.0f64..-5.0,
            5.0f64..100.0,
            if equal_weights {
                (1.0f64..=1.0).boxed()
            } else {
                (0.5f64..2.0).boxed()
            },
        );
        (
            Just(dofs),
            prop::collection::vec(thruster, m..m + 4),
            prop::option::of(50.0f64..500.0),
        )
    })
    .prop_map(|(dofs, thrusters, max_rate)| Vehicle {
        dofs,
        thrusters,
        max_rate,
    })
    // A random layout that cannot control its DOFs is rejected at load time (tested in
    // config_errors.rs); keep the ones that load, so no property passes vacuously.
    .prop_filter("controllable layout", |v| {
        config(v, Method::Wls, SaturationPolicy::Clip).is_some()
    })
}

fn params(v: &Vehicle, method: Method, policy: SaturationPolicy, with_rate: bool) -> ParamMap {
    let mut p = ParamMap::new();
    p.insert("method".into(), ParamValue::String(method.as_str().into()));
    p.insert(
        "saturation".into(),
        ParamValue::String(policy.as_str().into()),
    );
    p.insert(
        "dofs".into(),
        ParamValue::StringArray(v.dofs.iter().map(|d| d.name().to_string()).collect()),
    );
    let names: Vec<String> = (0..v.thrusters.len()).map(|i| format!("t{i}")).collect();
    p.insert(
        "thruster_names".into(),
        ParamValue::StringArray(names.clone()),
    );
    for (name, (pos, dir, lo, hi, w)) in names.iter().zip(&v.thrusters) {
        let k = |f: &str| format!("thrusters.{name}.{f}");
        p.insert(k("position"), ParamValue::DoubleArray(pos.to_vec()));
        p.insert(k("direction"), ParamValue::DoubleArray(dir.to_vec()));
        p.insert(k("min_thrust"), ParamValue::Double(*lo));
        p.insert(k("max_thrust"), ParamValue::Double(*hi));
        p.insert(k("weight"), ParamValue::Double(*w));
        if let (true, Some(rate)) = (with_rate, v.max_rate) {
            p.insert(k("max_rate"), ParamValue::Double(rate));
        }
    }
    p
}

/// The validated config, or None for the rare random layout that cannot control its DOFs.
fn config(v: &Vehicle, method: Method, policy: SaturationPolicy) -> Option<Config> {
    Config::from_params(&params(v, method, policy, false)).ok()
}

/// Every method × policy combination that works on any layout.
fn engines() -> Vec<(Method, SaturationPolicy)> {
    let mut v = vec![
        (Method::Qp, SaturationPolicy::Redistribute),
        (Method::Wls, SaturationPolicy::Redistribute),
    ];
    for m in [Method::Pseudoinverse, Method::Svd] {
        for p in SaturationPolicy::ALL {
            v.push((m, *p));
        }
    }
    v
}

/// A wrench T f₀ with f₀ a fraction of the limits: attainable by construction.
fn attainable(config: &Config, fractions: &[f64]) -> Vec<f64> {
    let t = config.allocation_matrix();
    (0..t.nrows())
        .map(|r| {
            (0..t.ncols())
                .map(|j| {
                    let th = &config.thrusters[j];
                    let x = fractions[j % fractions.len()];
                    t[(r, j)]
                        * if x >= 0.0 {
                            x * th.max_thrust
                        } else {
                            -x * th.min_thrust
                        }
                })
                .sum()
        })
        .collect()
}

fn wrench_for(config: &Config, raw: &[f64]) -> Vec<f64> {
    config
        .dofs
        .iter()
        .enumerate()
        .map(|(i, _)| raw[i % raw.len()])
        .collect()
}

fn rel_close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn output_is_finite_and_within_limits_for_every_method_and_input(
        v in vehicle(false),
        raw in prop::collection::vec(prop_oneof![-1e3f64..1e3, -1e7f64..1e7, Just(0.0)], 6),
    ) {
        for (method, policy) in engines() {
            let Some(c) = config(&v, method, policy) else { return Ok(()) };
            let mut a = Allocator::new(&c).unwrap();
            let tau = wrench_for(&c, &raw);
            let out = a.allocate(&tau, None).unwrap().clone();
            prop_assert!(a.commands().iter().all(|c| c.is_finite()));
            for (i, th) in c.thrusters.iter().enumerate() {
                let f = out.thrust[i];
                prop_assert!(f.is_finite(), "{method}/{policy}: thrust {f}");
                prop_assert!(f >= th.min_thrust && f <= th.max_thrust, "{method}/{policy}: {f} outside [{}, {}]", th.min_thrust, th.max_thrust);
            }
            prop_assert!(out.achieved.iter().chain(&out.unallocated).all(|x| x.is_finite()));
        }
    }

    #[test]
    fn achieved_is_t_times_f_and_unallocated_is_the_difference(
        v in vehicle(false),
        raw in prop::collection::vec(-500.0f64..500.0, 6),
    ) {
        for (method, policy) in engines() {
            let Some(c) = config(&v, method, policy) else { return Ok(()) };
            let full = c.full_matrix();
            let mut a = Allocator::new(&c).unwrap();
            let tau = wrench_for(&c, &raw);
            let out = a.allocate(&tau, None).unwrap();
            for r in 0..6 {
                let tf: f64 = (0..c.thrusters.len()).map(|j| full[(r, j)] * out.thrust[j]).sum();
                prop_assert!((tf - out.achieved6[r]).abs() < 1e-9 * (1.0 + tf.abs()));
            }
            for (i, d) in c.dofs.iter().enumerate() {
                prop_assert_eq!(out.achieved[i], out.achieved6[d.index()]);
                prop_assert!((out.unallocated[i] - (tau[i] - out.achieved[i])).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn wrench_is_met_exactly_whenever_nothing_saturates(
        v in vehicle(false),
        fractions in prop::collection::vec(-0.9f64..0.9, 10),
        raw in prop::collection::vec(-300.0f64..300.0, 6),
        use_raw in any::<bool>(),
    ) {
        for (method, policy) in engines() {
            let Some(c) = config(&v, method, policy) else { return Ok(()) };
            let tau = if use_raw { wrench_for(&c, &raw) } else { attainable(&c, &fractions) };
            let mut a = Allocator::new(&c).unwrap();
            let out = a.allocate(&tau, None).unwrap();
            if out.saturated.iter().all(|s| !s) {
                let scale = tau.iter().fold(1.0f64, |m, x| m.max(x.abs()));
                for u in &out.unallocated {
                    prop_assert!(u.abs() <= 1e-6 * scale, "{method}/{policy}: unallocated {:?} with nothing saturated", out.unallocated);
                }
                prop_assert_eq!(&out.status, &Status::Ok);
            }
        }
    }

    #[test]
    fn attainable_wrench_is_met_by_qp_and_wls(
        v in vehicle(false),
        fractions in prop::collection::vec(-0.95f64..0.95, 10),
    ) {
        for method in [Method::Qp, Method::Wls] {
            let Some(c) = config(&v, method, SaturationPolicy::Redistribute) else { return Ok(()) };
            let tau = attainable(&c, &fractions);
            let mut a = Allocator::new(&c).unwrap();
            let out = a.allocate(&tau, None).unwrap();
            let scale = tau.iter().fold(1.0f64, |m, x| m.max(x.abs()));
            for u in &out.unallocated {
                prop_assert!(u.abs() <= 1e-6 * scale, "{method}: attainable tau {tau:?} left {:?}", out.unallocated);
            }
        }
    }

    #[test]
    fn all_methods_agree_when_feasible(
        v in vehicle(true),
        raw in prop::collection::vec(-5.0f64..5.0, 6),
    ) {
        let Some(c) = config(&v, Method::Pseudoinverse, SaturationPolicy::Clip) else { return Ok(()) };
        let tau = wrench_for(&c, &raw);
        let mut pinv = Allocator::new(&c).unwrap();
        let reference = pinv.allocate(&tau, None).unwrap().clone();
        // Feasible for the unconstrained minimum-norm answer: strictly inside every limit.
        let inside = c.thrusters.iter().zip(&reference.thrust)
            .all(|(th, f)| *f > th.min_thrust * 0.999 && *f < th.max_thrust * 0.999);
        prop_assume!(inside);
        for method in [Method::Qp, Method::Wls, Method::Svd] {
            let mut other = Allocator::new(&common::with_method(&c, method)).unwrap();
            let out = other.allocate(&tau, None).unwrap();
            for (a, b) in out.thrust.iter().zip(&reference.thrust) {
                prop_assert!(rel_close(*a, *b, 1e-6), "{method}: {:?} vs pseudoinverse {:?}", out.thrust, reference.thrust);
            }
        }
    }

    #[test]
    fn wls_and_qp_reach_the_same_objective_saturated_or_not(
        v in vehicle(false),
        raw in prop::collection::vec(prop_oneof![-100.0f64..100.0, -2000.0f64..2000.0], 6),
    ) {
        let Some(c) = config(&v, Method::Wls, SaturationPolicy::Redistribute) else { return Ok(()) };
        let tau = wrench_for(&c, &raw);
        let mut wls = Allocator::new(&c).unwrap();
        let mut qp = Allocator::new(&common::with_method(&c, Method::Qp)).unwrap();
        let fw = wls.allocate(&tau, None).unwrap().thrust.clone();
        let out_qp = qp.allocate(&tau, None).unwrap().clone();
        prop_assert!(!matches!(out_qp.status, Status::Fallback { .. }), "qp fell back: {:?}", out_qp.status);
        let jw = wls.objective(&tau, &fw);
        let jq = wls.objective(&tau, &out_qp.thrust);
        prop_assert!((jw - jq).abs() <= 1e-6 * jw.abs().max(jq.abs()).max(1e-9), "J(wls) = {jw}, J(qp) = {jq}");
        // J is blind to the thrust's null-space part when a wrench is far outside (its slack
        // term is ~1e12 times larger): the thrust itself must agree too (one optimum).
        let scale = fw.iter().chain(&out_qp.thrust).fold(1.0f64, |a, x| a.max(x.abs()));
        for (a, b) in fw.iter().zip(&out_qp.thrust) {
            prop_assert!((a - b).abs() <= 1e-9 * scale, "thrust: wls {fw:?}, qp {:?}", out_qp.thrust);
        }
    }

    #[test]
    fn permuting_the_thrusters_permutes_the_thrust(
        v in vehicle(false),
        raw in prop::collection::vec(-300.0f64..300.0, 6),
    ) {
        let mut reversed = v.clone();
        reversed.thrusters.reverse();
        for (method, policy) in [(Method::Wls, SaturationPolicy::Redistribute), (Method::Pseudoinverse, SaturationPolicy::Clip), (Method::Pseudoinverse, SaturationPolicy::Redistribute)] {
            let (Some(c), Some(cr)) = (config(&v, method, policy), config(&reversed, method, policy)) else { return Ok(()) };
            let tau = wrench_for(&c, &raw);
            let f = Allocator::new(&c).unwrap().allocate(&tau, None).unwrap().thrust.clone();
            let fr = Allocator::new(&cr).unwrap().allocate(&tau, None).unwrap().thrust.clone();
            let n = f.len();
            for i in 0..n {
                prop_assert!(rel_close(f[i], fr[n - 1 - i], 1e-6), "{method}/{policy}: {f:?} vs reversed {fr:?}");
            }
        }
    }

    #[test]
    fn a_disabled_thruster_gets_zero_thrust(
        v in vehicle(false),
        which in 0usize..16,
        raw in prop::collection::vec(-300.0f64..300.0, 6),
    ) {
        for (method, policy) in engines() {
            let Some(c) = config(&v, method, policy) else { return Ok(()) };
            let j = which % c.thrusters.len();
            let mut a = Allocator::new(&c).unwrap();
            a.set_enabled(&c.thrusters[j].name, false).unwrap();
            let tau = wrench_for(&c, &raw);
            let out = a.allocate(&tau, None).unwrap();
            prop_assert_eq!(out.thrust[j], 0.0, "{}/{}", method, policy);
            prop_assert!(!out.saturated[j]);
            for (i, th) in c.thrusters.iter().enumerate() {
                prop_assert!(out.thrust[i] >= th.min_thrust && out.thrust[i] <= th.max_thrust);
            }
        }
    }

    #[test]
    fn rate_limits_hold_between_calls(
        v in vehicle(false),
        raws in prop::collection::vec(prop::collection::vec(-500.0f64..500.0, 6), 2..5),
        dt in 0.001f64..0.05,
        rate in 50.0f64..500.0,
    ) {
        let mut v = v;
        v.max_rate = Some(rate);
        for (method, policy) in engines() {
            let Ok(c) = Config::from_params(&params(&v, method, policy, true)) else { return Ok(()) };
            let mut a = Allocator::new(&c).unwrap();
            let mut prev = vec![0.0; c.thrusters.len()];
            for raw in &raws {
                let tau = wrench_for(&c, raw);
                let out = a.allocate(&tau, Some(dt)).unwrap();
                for (f, p) in out.thrust.iter().zip(&prev) {
                    prop_assert!((f - p).abs() <= rate * dt * (1.0 + 1e-9) + 1e-9, "{method}/{policy}: {p} -> {f} in {dt} s at {rate} N/s");
                }
                prev = out.thrust.clone();
            }
        }
    }
}

#[test]
fn non_finite_wrench_is_an_error_and_keeps_the_previous_output() {
    let c = common::load("params/ukwial.yaml");
    for method in common::ALL_METHODS {
        let mut a = Allocator::new(&common::with_method(&c, method)).unwrap();
        let before = a
            .allocate(&[300.0, -50.0, 0.0, 10.0], None)
            .unwrap()
            .clone();
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let err = a.allocate(&[bad, 0.0, 0.0, 0.0], None).unwrap_err();
            assert!(err.to_string().contains("surge"), "{err}");
            assert_eq!(
                a.last(),
                &before,
                "{method}: output changed after a rejected wrench"
            );
        }
    }
}

#[test]
fn a_fault_that_loses_a_dof_is_reported_and_the_rest_is_still_allocated() {
    let c = common::load("params/ukwial.yaml");
    for method in common::ALL_METHODS {
        let mut a = Allocator::new(&common::with_method(&c, method)).unwrap();
        a.set_enabled("vert", false).unwrap();
        assert_eq!(a.uncontrollable_dofs(), &[Dof::Heave], "{method}");
        // heave = 20 N cannot be produced any more; the horizontal wrench still is.
        let out = a
            .allocate(&[300.0, -50.0, 20.0, 10.0], None)
            .unwrap()
            .clone();
        assert_eq!(out.thrust[4], 0.0, "{method}");
        assert!(
            (out.unallocated[2] - 20.0).abs() < 1e-9,
            "{method}: {:?}",
            out.unallocated
        );
        for i in [0, 1, 3] {
            assert!(
                out.unallocated[i].abs() < 1e-6,
                "{method}: {:?}",
                out.unallocated
            );
        }
        if method == Method::Walsh {
            // 4 horizontal + 0 vertical keeps the Walsh structure: no fallback needed.
            assert_eq!(out.method_used, Method::Walsh);
        }
        a.set_enabled("vert", true).unwrap();
        assert!(a.uncontrollable_dofs().is_empty());
    }
}

/// The H-weighted component of `f` along the null space of T (restricted to the thrusters
/// `keep`), relative to |f|: zero at the optimum of J, whose thrust is H⁻¹Tᵀ(Γ s).
fn null_space_part(c: &Config, keep: &[usize], f: &[f64]) -> f64 {
    let t = c.allocation_matrix();
    let tk = nalgebra::DMatrix::from_fn(t.nrows(), keep.len(), |r, j| t[(r, keep[j])]);
    let svd = tk.clone().svd(false, true);
    let v_t = svd.v_t.unwrap();
    let rank = svd.singular_values.iter().filter(|&&s| s > 1e-9).count();
    let hf: Vec<f64> = keep.iter().map(|&j| c.thrusters[j].weight * f[j]).collect();
    let size = keep.iter().fold(1.0f64, |a, &j| a.max(f[j].abs()));
    (rank..keep.len())
        .map(|n| {
            (0..keep.len())
                .map(|j| v_t[(n, j)] * hf[j])
                .sum::<f64>()
                .abs()
        })
        .fold(0.0, f64::max)
        / size
}

#[test]
fn far_outside_the_limits_the_thrust_has_no_null_space_part() {
    // The parts of a saturated thrust that only fᵀHf decides (the null space of the free
    // thrusters, 1e-12 below the slack term in J) are still J's optimum: wls's QR step is
    // finished on the least-norm thrust with its wrench, and qp's slack stage is polished by it.
    // Before: ukwial with `vert` lost, qp put 4.6 N per thruster there and wls 2e-4 N; the
    // BlueROV2 Heavy at surge = 1000 N had wls's verticals at ±0.010 N.
    let c = common::load("params/ukwial.yaml");
    let mut answers = Vec::new();
    for method in [Method::Wls, Method::Qp] {
        let mut a = Allocator::new(&common::with_method(&c, method)).unwrap();
        a.set_enabled("vert", false).unwrap();
        let f = a
            .allocate(&[300.0, -50.0, 20.0, 10.0], None)
            .unwrap()
            .thrust
            .clone();
        let part = null_space_part(&c, &[0, 1, 2, 3], &f);
        assert!(part < 1e-12, "{method}: null-space part {part:e} of {f:?}");
        answers.push(f);
    }
    for (w, q) in answers[0].iter().zip(&answers[1]) {
        assert!(
            (w - q).abs() < 1e-9,
            "wls {:?} vs qp {:?}",
            answers[0],
            answers[1]
        );
    }
    let c = common::load("params/bluerov2_heavy.yaml");
    for method in [Method::Wls, Method::Qp] {
        let mut a = Allocator::new(&common::with_method(&c, method)).unwrap();
        let out = a
            .allocate(&[1000.0, 0.0, 0.0, 0.0, 0.0, 0.0], None)
            .unwrap()
            .clone();
        assert!(
            matches!(out.status, Status::Saturated),
            "{method}: {:?}",
            out.status
        );
        for (j, th) in c
            .thrusters
            .iter()
            .enumerate()
            .filter(|(_, t)| t.name.starts_with("vertical"))
        {
            assert!(
                out.thrust[j].abs() < 1e-9,
                "{method}: {} at {} N",
                th.name,
                out.thrust[j]
            );
        }
    }
}

#[test]
fn walsh_falls_back_to_the_pseudoinverse_and_says_so_when_a_fault_breaks_its_structure() {
    let c = common::with_method(&common::load("params/ukwial.yaml"), Method::Walsh);
    let mut a = Allocator::new(&c).unwrap();
    a.set_enabled("hrr", false).unwrap();
    let out = a.allocate(&[100.0, 0.0, 0.0, 0.0], None).unwrap().clone();
    assert!(
        matches!(out.status, Status::Fallback { .. }),
        "{:?}",
        out.status
    );
    assert_eq!(out.method_used, Method::Pseudoinverse);
    assert!(
        a.degraded_reason().unwrap().contains("3 enabled thrusters"),
        "{:?}",
        a.degraded_reason()
    );
    assert_eq!(out.thrust[3], 0.0);
    assert!(
        out.unallocated.iter().all(|u| u.abs() < 1e-6),
        "3 thrusters still make surge: {:?}",
        out.unallocated
    );
}

proptest! {
    #[test]
    fn planar_mounting_gives_the_same_column_as_position_and_direction(
        alpha in -360.0f64..360.0,
        distance in 0.0f64..2.0,
        phi in -360.0f64..360.0,
        z in -1.0f64..1.0,
    ) {
        use rov_thrust_allocator::geometry::Mounting;
        let planar = Mounting::Planar { alpha_deg: alpha, distance, phi_deg: phi, z }.column();
        let (a, p) = (alpha.to_radians(), phi.to_radians());
        let vector = Mounting::Vector {
            position: [distance * p.cos(), distance * p.sin(), z],
            direction: [a.cos(), a.sin(), 0.0],
        }
        .column();
        for (x, y) in planar.iter().zip(&vector) {
            prop_assert!((x - y).abs() < 1e-12);
        }
        // The paper's yaw entry: d sin(α − φ).
        prop_assert!((planar[5] - distance * (a - p).sin()).abs() < 1e-12);
    }
}

#[test]
fn dof_priorities_decide_which_axis_gives_way_when_saturated() {
    // Far more surge and yaw than ukwial can make together: with yaw ranked 100× higher, the
    // yaw error must shrink and the surge error grow, for qp and wls alike.
    let tau = [600.0, 0.0, 0.0, 150.0];
    for method in [Method::Qp, Method::Wls] {
        let base = common::with_method(&common::load("params/ukwial.yaml"), method);
        let mut yaw_first = base.clone();
        yaw_first.dof_priority[Dof::Yaw.index()] = 100.0;
        let even = Allocator::new(&base)
            .unwrap()
            .allocate(&tau, None)
            .unwrap()
            .clone();
        let ranked = Allocator::new(&yaw_first)
            .unwrap()
            .allocate(&tau, None)
            .unwrap()
            .clone();
        assert_eq!(even.status, Status::Saturated);
        assert!(
            ranked.unallocated[3].abs() < 0.2 * even.unallocated[3].abs(),
            "{method}: yaw {:?} vs {:?}",
            ranked.unallocated,
            even.unallocated
        );
        assert!(
            ranked.unallocated[0].abs() > even.unallocated[0].abs(),
            "{method}: surge {:?} vs {:?}",
            ranked.unallocated,
            even.unallocated
        );
    }
}

#[test]
fn a_one_way_thruster_held_at_zero_is_flagged_only_while_the_wrench_is_not_met() {
    let mut p = common::params("params/ukwial.yaml");
    common::set(&mut p, "thrusters.vert.min_thrust", ParamValue::Double(0.0));
    let c = Config::from_params(&p).unwrap();
    for method in [Method::Wls, Method::Qp, Method::Pseudoinverse] {
        let mut a = Allocator::new(&common::with_method(&c, method)).unwrap();
        // heave −20 N: the one-way vertical thruster stays at 0 N, its limit.
        let out = a.allocate(&[0.0, 0.0, -20.0, 0.0], None).unwrap().clone();
        assert_eq!(out.status, Status::Saturated, "{method}");
        assert!(out.saturated[4], "{method}: {:?}", out.saturated);
        // No heave asked: at 0 N but not limiting anything.
        let out = a.allocate(&[100.0, 0.0, 0.0, 0.0], None).unwrap().clone();
        assert!(!out.saturated[4], "{method}: {:?}", out.saturated);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Random symmetric 4-thruster layouts (the Walsh structure of the paper's vehicle): walsh
    /// equals the Moore–Penrose answer when nothing saturates, and stays within limits always.
    #[test]
    fn walsh_matches_the_pseudoinverse_on_symmetric_layouts_and_respects_limits(
        a in 0.05f64..1.0,
        b in 0.05f64..1.0,
        alpha_deg in 5.0f64..85.0,
        limit in 10.0f64..200.0,
        raw in prop::collection::vec(prop_oneof![-50.0f64..50.0, -2000.0f64..2000.0], 3),
    ) {
        let (c, s) = (alpha_deg.to_radians().cos(), alpha_deg.to_radians().sin());
        // hfl, hfr, hrl, hrr as in params/ukwial.yaml (FRD): toe-in vectored corners.
        let layout = [([a, -b], [c, s]), ([a, b], [c, -s]), ([-a, -b], [-c, s]), ([-a, b], [-c, -s])];
        let mut p = ParamMap::new();
        p.insert("dofs".into(), ParamValue::StringArray(vec!["surge".into(), "sway".into(), "yaw".into()]));
        p.insert("thruster_names".into(), ParamValue::StringArray(["t0", "t1", "t2", "t3"].map(String::from).to_vec()));
        for (i, (pos, dir)) in layout.iter().enumerate() {
            let k = |f: &str| format!("thrusters.t{i}.{f}");
            p.insert(k("position"), ParamValue::DoubleArray(vec![pos[0], pos[1], 0.0]));
            p.insert(k("direction"), ParamValue::DoubleArray(vec![dir[0], dir[1], 0.0]));
            p.insert(k("min_thrust"), ParamValue::Double(-limit));
            p.insert(k("max_thrust"), ParamValue::Double(limit));
        }
        let base = Config::from_params(&p).unwrap();
        for policy in SaturationPolicy::ALL {
            let mut walsh = base.clone();
            walsh.method = Method::Walsh;
            walsh.saturation = *policy;
            let mut pinv = walsh.clone();
            pinv.method = Method::Pseudoinverse;
            let fw = Allocator::new(&walsh).expect("symmetric layout has the Walsh structure").allocate(&raw, None).unwrap().clone();
            let fp = Allocator::new(&pinv).unwrap().allocate(&raw, None).unwrap().clone();
            for f in &fw.thrust {
                prop_assert!(f.is_finite() && f.abs() <= limit);
            }
            if fw.saturated.iter().all(|s| !s) {
                for (x, y) in fw.thrust.iter().zip(&fp.thrust) {
                    prop_assert!(rel_close(*x, *y, 1e-9), "{policy}: walsh {:?} vs pinv {:?}", fw.thrust, fp.thrust);
                }
                prop_assert_eq!(&fw.status, &Status::Ok);
            }
        }
    }
}

/// A random square layout (6 DOFs, 6 thrusters) with σ_min(T) = 1.1e-3, whose
/// T H⁻¹ Tᵀ the range-space step declines (pivot below 1e-6 of its largest), on a wrench every
/// thruster meets well inside its limits: the answer is T⁻¹τ. `wls` and `qp` (its polish)
/// answered J's optimum from the QR step, 6e-6 N off along T's weakest direction, which
/// `all_methods_agree_when_feasible` found (its regression seed a33af6f0).
#[test]
fn an_attainable_wrench_on_a_poorly_conditioned_square_layout_is_met_exactly() {
    let v = Vehicle {
        dofs: Dof::ALL.to_vec(),
        thrusters: vec![
            (
                [0.33658, 0.14418, 0.48635],
                [0.04352, 0.01183, 0.23904],
                -5.0,
                25.06,
                1.0,
            ),
            (
                [0.29245, -0.15752, 0.29371],
                [0.0, -0.79351, -0.74769],
                -5.0,
                49.68,
                1.0,
            ),
            (
                [-0.44359, 0.43397, -0.16781],
                [-0.44445, 0.67944, -0.18017],
                -5.0,
                77.24,
                1.0,
            ),
            (
                [0.43501, 0.41937, -0.19368],
                [0.77820, 0.78844, -0.09387],
                -82.22,
                5.0,
                1.0,
            ),
            (
                [-0.26010, 0.05155, 0.08864],
                [0.69010, -0.38472, -0.79372],
                -5.0,
                5.0,
                1.0,
            ),
            (
                [-0.43912, -0.09710, -0.44938],
                [0.86095, -0.27629, 0.13041],
                -5.0,
                77.80,
                1.0,
            ),
        ],
        max_rate: None,
    };
    let c = config(&v, Method::Wls, SaturationPolicy::Redistribute).unwrap();
    let t = c.allocation_matrix();
    let sigma = t.clone().svd(false, false).singular_values;
    let sigma_min = sigma.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(
        sigma_min < 2e-3,
        "the layout is no longer poorly conditioned: σ_min = {sigma_min}"
    );
    let tau = vec![-3.5936, -1.3270, -4.5157, 4.3049, -2.7355, -3.5397];
    let exact = t
        .clone()
        .lu()
        .solve(&nalgebra::DVector::from_vec(tau.clone()))
        .unwrap();
    let inside = c
        .thrusters
        .iter()
        .zip(exact.iter())
        .all(|(th, f)| *f > th.min_thrust * 0.999 && *f < th.max_thrust * 0.999);
    assert!(inside, "T⁻¹τ = {exact:?} is not inside the limits");
    let scale = exact.iter().fold(1.0f64, |a, x| a.max(x.abs()));
    for method in [Method::Wls, Method::Qp] {
        let mut a = Allocator::new(&common::with_method(&c, method)).unwrap();
        let out = a.allocate(&tau, None).unwrap();
        assert_eq!(out.status, Status::Ok, "{method}");
        assert_eq!(out.method_used, method);
        for (f, x) in out.thrust.iter().zip(exact.iter()) {
            assert!(
                (f - x).abs() <= 1e-9 * scale,
                "{method}: {:?}, T⁻¹τ {exact:?}",
                out.thrust
            );
        }
    }
}
