//! Measured T200 curves, the supply voltage, the current budget and the dead band: golden
//! values against Blue Robotics' sheets (data/t200/), and properties of every method.

mod common;

use proptest::prelude::*;
use rov_thrust_allocator::alloc::{Allocator, Status};
use rov_thrust_allocator::config::{Config, DeadbandPolicy, Method, SaturationPolicy};
use rov_thrust_allocator::thruster::{Curve, CurveAt};

/// Force (N) and current (A) of one sheet, as the CSV has them, by pulse width.
struct Sheet {
    voltage: f64,
    pwm: Vec<f64>,
    force: Vec<f64>,
    current: Vec<f64>,
}

fn sheet(v: u32) -> Sheet {
    let text =
        std::fs::read_to_string(common::repo(&format!("data/t200/t200_{v}V.csv"))).expect("sheet");
    let mut s = Sheet {
        voltage: v as f64,
        pwm: vec![],
        force: vec![],
        current: vec![],
    };
    for line in text.lines().skip(1) {
        let c: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        s.pwm.push(c[0]);
        s.current.push(c[2]);
        s.force.push(c[5] * 9.80665);
    }
    s
}

/// The isotonic fit by its min-max formula, fit_i = max_{j<=i} min_{k>=i} mean(y[j..=k]):
/// another way to the least-squares monotone fit than the crate's pool-adjacent-violators.
fn isotonic_by_formula(y: &[f64]) -> Vec<f64> {
    let n = y.len();
    let mut prefix = vec![0.0; n + 1];
    for i in 0..n {
        prefix[i + 1] = prefix[i] + y[i];
    }
    let mean = |j: usize, k: usize| (prefix[k + 1] - prefix[j]) / (k + 1 - j) as f64;
    (0..n)
        .map(|i| {
            (0..=i)
                .map(|j| (i..n).map(|k| mean(j, k)).fold(f64::INFINITY, f64::min))
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect()
}

fn t200() -> Curve {
    let config = common::load("params/bluerov2_heavy.yaml");
    config.curves["t200"].clone()
}

fn measured(c: &Curve, v: f64) -> rov_thrust_allocator::thruster::AtVoltage {
    match c.at(v) {
        CurveAt::Measured(m) => m,
        other => panic!("not measured: {other:?}"),
    }
}

const SHEETS: [u32; 6] = [10, 12, 14, 16, 18, 20];

#[test]
fn at_each_sheet_voltage_force_and_current_are_the_sheet_after_the_monotone_fix() {
    let c = t200();
    let mut fixed_rows = 0;
    for v in SHEETS {
        let s = sheet(v);
        let fit = isotonic_by_formula(&s.force);
        let at = measured(&c, s.voltage);
        assert!(!at.clamped());
        for i in 0..s.pwm.len() {
            let f = at.force_at(s.pwm[i]);
            assert!(
                (f - fit[i]).abs() <= 1e-9,
                "{v} V, {} us: {f} vs {}",
                s.pwm[i],
                fit[i]
            );
            assert_eq!(
                at.current_at(s.pwm[i]),
                s.current[i],
                "{v} V, {} us",
                s.pwm[i]
            );
            if (fit[i] - s.force[i]).abs() > 1e-9 {
                fixed_rows += 1;
            }
        }
    }
    // The README of the data: one or two rows out of order at 10, 12, 14 and 18 V.
    assert!(
        (4..=12).contains(&fixed_rows),
        "{fixed_rows} rows changed by the fix"
    );
}

#[test]
fn between_sheets_force_and_current_interpolate_linearly_in_voltage() {
    let c = t200();
    let (a, b) = (sheet(14), sheet(16));
    let (fa, fb) = (isotonic_by_formula(&a.force), isotonic_by_formula(&b.force));
    let at = measured(&c, 14.8);
    // 14.8 V is 0.4 of the way from 14 V to 16 V.
    for i in 0..a.pwm.len() {
        let want = 0.6 * fa[i] + 0.4 * fb[i];
        assert!((at.force_at(a.pwm[i]) - want).abs() < 1e-9);
        let want = 0.6 * a.current[i] + 0.4 * b.current[i];
        assert!((at.current_at(a.pwm[i]) - want).abs() < 1e-9);
    }
    // The command of a thrust gives back that thrust.
    for f in [-30.0, -5.0, -0.6, 0.6, 3.0, 12.5, 40.0] {
        let cmd = at.command(f);
        assert!((at.force_at(cmd) - f).abs() < 1e-9, "{f} N -> {cmd} us");
    }
}

#[test]
fn the_limits_at_13_v_lie_between_the_12_and_14_v_sheets() {
    let c = t200();
    let (lo12, hi12) = (sheet(12).force[0], *sheet(12).force.last().unwrap());
    let (lo14, hi14) = (sheet(14).force[0], *sheet(14).force.last().unwrap());
    let at = measured(&c, 13.0);
    assert!(
        at.max_thrust() > hi12 && at.max_thrust() < hi14,
        "{}",
        at.max_thrust()
    );
    assert!(
        at.min_thrust() < lo12 && at.min_thrust() > lo14,
        "{}",
        at.min_thrust()
    );
    // And the allocator's limits follow: the params file gives none of its own.
    let mut config = common::load("params/bluerov2_heavy.yaml");
    config.supply_voltage = 13.0;
    let allocator = Allocator::new(&config).unwrap();
    let (min, max) = allocator.limits();
    assert!(min.iter().all(|&m| m == at.min_thrust()));
    assert!(max.iter().all(|&m| m == at.max_thrust()));
}

#[test]
fn the_16_v_sheet_gives_what_the_old_hand_made_table_got_wrong() {
    // The table these files used to ship mapped 10 N to 1660 us and 20 N to 1740 us.
    let at = measured(&t200(), 16.0);
    assert!(
        (at.force_at(1660.0) - 12.5).abs() < 0.05,
        "{}",
        at.force_at(1660.0)
    );
    assert!(
        (at.force_at(1740.0) - 23.8).abs() < 0.05,
        "{}",
        at.force_at(1740.0)
    );
    // The dead band: 1472-1528 us give 0 N; neutral is their middle.
    assert_eq!(at.neutral, 1500.0);
    assert_eq!(at.force_at(1472.0), 0.0);
    assert_eq!(at.force_at(1528.0), 0.0);
    assert!(at.force_at(1532.0) > 0.0 && at.force_at(1468.0) < 0.0);
}

#[test]
fn outside_the_measured_voltages_the_nearest_sheet_is_used_and_said() {
    let mut config = common::load("params/bluerov2_heavy.yaml");
    config.supply_voltage = 25.0;
    let allocator = Allocator::new(&config).unwrap();
    assert!(allocator.voltage_clamped());
    assert_eq!(
        allocator.limits().1[0],
        measured(&t200(), 20.0).max_thrust()
    );
}

#[test]
fn a_small_wrench_inside_the_dead_bands_is_reported_as_not_produced() {
    // surge 0.4 N on the Heavy asks each horizontal thruster for 0.07 N, which no T200 gives.
    let config = common::load("params/bluerov2_heavy.yaml");
    for method in common::ALL_METHODS {
        let mut a = Allocator::new(&common::with_method(&config, method)).unwrap();
        let out = a
            .allocate_wrench(&[0.4, 0.0, 0.0, 0.0, 0.0, 0.0], None)
            .unwrap();
        assert_eq!(out.status, Status::DeadBand, "{method}");
        assert!(
            out.thrust.iter().all(|&f| f == 0.0),
            "{method}: {:?}",
            out.thrust
        );
        assert_eq!(out.achieved[0], 0.0);
        assert_eq!(out.unallocated[0], 0.4);
    }
}

#[test]
fn max_current_needs_a_measured_curve_on_every_enabled_thruster() {
    let mut map = common::params("params/ukwial.yaml");
    common::set(
        &mut map,
        "max_current",
        rov_thrust_allocator::params::ParamValue::Double(10.0),
    );
    let e = Config::from_params(&map).unwrap_err().to_string();
    assert!(
        e.starts_with("max_current (10 A) needs the current of every enabled thruster"),
        "{e}"
    );
}

/// Every (method, policy) the node can run on the Heavy.
fn engines() -> Vec<(Method, SaturationPolicy)> {
    let mut v = vec![
        (Method::Qp, SaturationPolicy::Redistribute),
        (Method::Wls, SaturationPolicy::Redistribute),
    ];
    for m in [Method::Pseudoinverse, Method::Svd, Method::Walsh] {
        for p in [
            SaturationPolicy::Clip,
            SaturationPolicy::Scale,
            SaturationPolicy::Redistribute,
        ] {
            v.push((m, p));
        }
    }
    v
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn every_method_keeps_the_budget_the_limits_and_reports_what_the_thrusters_give(
        raw in prop::array::uniform6(-1.0f64..1.0),
        size in prop_oneof![Just(0.3), Just(5.0), Just(60.0), Just(400.0)],
        voltage in 9.0f64..21.0,
        budget in prop_oneof![Just(0.0), 2.0f64..150.0],
        engine in 0usize..11,
    ) {
        let (method, policy) = engines()[engine];
        let mut config = common::load("params/bluerov2_heavy.yaml");
        config.method = method;
        config.saturation = policy;
        config.supply_voltage = voltage;
        config.max_current = budget;
        config.deadband = DeadbandPolicy::Ignore;
        let curve = t200();
        let at = curve.at(voltage);
        let (lo, hi) = at.limits().unwrap();
        let t = config.full_matrix();
        let mut a = Allocator::new(&config).unwrap();
        let wrench: [f64; 6] = std::array::from_fn(|i| raw[i] * size);
        a.allocate_wrench(&wrench, None).unwrap();
        let out = a.currents().clone();
        let mut total = 0.0;
        for (i, &f) in out.thrust.iter().enumerate() {
            prop_assert!(f.is_finite());
            prop_assert!(f >= lo && f <= hi, "{f} N outside [{lo}, {hi}] at {voltage} V");
            // What the thruster gives: a thrust inside the dead band would not be produced.
            prop_assert_eq!(at.produced(f), f);
            let current = at.current(f).unwrap();
            prop_assert!((out.current[i] - current).abs() <= 1e-12);
            total += current;
        }
        prop_assert!((out.total_current - total).abs() <= 1e-9);
        if budget > 0.0 {
            prop_assert!(total <= budget * (1.0 + 1e-9), "{total} A > {budget} A ({method}, {policy})");
        }
        for r in 0..6 {
            let tf: f64 = (0..8).map(|c| t[(r, c)] * out.thrust[c]).sum();
            prop_assert!((out.achieved6[r] - tf).abs() <= 1e-9 * (1.0 + tf.abs()));
        }
        if out.status == Status::Ok {
            prop_assert!(out.unallocated.iter().all(|u| u.abs() <= 1e-6 * (1.0 + size)));
        }
    }
}

/// The problem `qp` solves with a budget, solved independently: Clarabel on the slack form
/// (x = [f; s; c], the slack s and the current epigraph c explicit, not condensed), objective
/// (fᵀHf + sᵀΓs)/Γ₀. Returns f.
fn budget_reference(
    t: &[f64],
    m: usize,
    k: usize,
    tau: &[f64],
    lb: &[f64],
    ub: &[f64],
    priority: &[f64],
    lines: &[Vec<(f64, f64)>],
    budget: f64,
) -> Vec<f64> {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::*;
    let n = k + m + k;
    let gamma0 = rov_thrust_allocator::alloc::qp::SLACK_PENALTY;
    // P = 2 diag(1/Γ₀ (f), Π (s), 0 (c)); unit thruster weights.
    let mut p = vec![vec![0.0; n]; n];
    for j in 0..k {
        p[j][j] = 2.0 / gamma0;
    }
    for r in 0..m {
        p[k + r][k + r] = 2.0 * priority[r];
    }
    let mut a: Vec<Vec<f64>> = Vec::new();
    let mut b = Vec::new();
    for r in 0..m {
        let mut row = vec![0.0; n];
        row[..k].copy_from_slice(&t[r * k..(r + 1) * k]);
        row[k + r] = 1.0;
        a.push(row);
        b.push(tau[r]);
    }
    for j in 0..k {
        let mut up = vec![0.0; n];
        up[j] = 1.0;
        a.push(up);
        b.push(ub[j]);
        let mut down = vec![0.0; n];
        down[j] = -1.0;
        a.push(down);
        b.push(-lb[j]);
    }
    for (i, ls) in lines.iter().enumerate() {
        for &(slope, intercept) in ls {
            let mut row = vec![0.0; n];
            row[i] = slope;
            row[k + m + i] = -1.0;
            a.push(row);
            b.push(-intercept);
        }
    }
    let mut row = vec![0.0; n];
    row[k + m..].iter_mut().for_each(|x| *x = 1.0);
    a.push(row);
    b.push(budget);
    let rows = a.len();
    let pm = CscMatrix::from(&p).to_triu();
    let am = CscMatrix::from(&a);
    let cones = [
        SupportedConeT::ZeroConeT(m),
        SupportedConeT::NonnegativeConeT(rows - m),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .unwrap();
    let mut solver = DefaultSolver::new(&pm, &vec![0.0; n], &am, &b, &cones, settings).unwrap();
    solver.solve();
    assert!(
        matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ),
        "reference: {:?}",
        solver.solution.status
    );
    solver.solution.x[..k].to_vec()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn qp_with_a_budget_is_optimal_and_within_it(
        raw in prop::array::uniform6(-1.0f64..1.0),
        size in prop_oneof![Just(30.0), Just(100.0), Just(300.0)],
        voltage in 10.0f64..20.0,
        budget in 3.0f64..120.0,
    ) {
        use rov_thrust_allocator::alloc::qp::QpEngine;
        use rov_thrust_allocator::alloc::thrusters::{CurrentModel, CURRENT_SEGMENTS};
        use rov_thrust_allocator::alloc::Engine;
        let mut config = common::load("params/bluerov2_heavy.yaml");
        config.supply_voltage = voltage;
        let t = config.allocation_matrix();
        let (m, k) = t.shape();
        let t_rows: Vec<f64> = (0..m * k).map(|x| t[(x / k, x % k)]).collect();
        let priority: Vec<f64> = config.dofs.iter().map(|d| config.dof_priority[d.index()]).collect();
        let at = measured(&t200(), voltage);
        let (lb, ub) = (vec![at.min_thrust(); k], vec![at.max_thrust(); k]);
        let lines = vec![at.current_bound(CURRENT_SEGMENTS); k];
        let model = CurrentModel { lines: lines.clone() };
        let mut e = QpEngine::new(&t_rows, m, k, &vec![1.0; k], &priority).unwrap();
        e.set_current_budget(Some(model.clone()), budget).unwrap();
        let tau: Vec<f64> = raw.iter().map(|r| r * size).collect();
        let mut f = vec![0.0; k];
        let idle = model.total(&vec![0.0; k]);
        if idle > budget {
            // Below the model's idle current (its lift over the data, a few tenths of an
            // ampere a thruster at high voltage) no thrust fits the model: qp fails, and the
            // allocator falls back (scaled to the data's current).
            prop_assert!(e.solve(&tau, &lb, &ub, &mut f).is_err(), "{idle} A idle > {budget} A");
            return Ok(());
        }
        e.solve(&tau, &lb, &ub, &mut f).unwrap();
        // The active set answered (not Clarabel, its fallback, which is the reference below).
        prop_assert_eq!(e.active_set_declines(), 0);
        // Within the model's budget (so within the data's), and the limits.
        prop_assert!(model.total(&f) <= budget * (1.0 + 1e-7) + 1e-7, "{} A > {budget} A", model.total(&f));
        let data: f64 = f.iter().map(|&x| at.current(x)).sum();
        prop_assert!(data <= budget * (1.0 + 1e-7) + 1e-7, "data {data} A > {budget} A");
        for j in 0..k {
            prop_assert!(f[j] >= lb[j] && f[j] <= ub[j]);
        }
        // Optimal: the independent solve finds no lower objective.
        let reference = budget_reference(&t_rows, m, k, &tau, &lb, &ub, &priority, &lines, budget);
        let j = |f: &[f64]| {
            let mut s = 0.0;
            for r in 0..m {
                let tf: f64 = (0..k).map(|c| t_rows[r * k + c] * f[c]).sum();
                s += priority[r] * (tau[r] - tf).powi(2);
            }
            s + f.iter().map(|x| x * x).sum::<f64>() / rov_thrust_allocator::alloc::qp::SLACK_PENALTY
        };
        let (jq, jr) = (j(&f), j(&reference));
        prop_assert!(jq <= jr * (1.0 + 1e-6) + 1e-6, "qp J {jq} > reference J {jr}");
    }
}

#[test]
fn the_current_bound_is_never_below_the_data() {
    use rov_thrust_allocator::alloc::thrusters::CURRENT_SEGMENTS;
    let c = t200();
    for v in [10.0, 12.7, 14.8, 16.0, 16.8, 20.0] {
        let at = measured(&c, v);
        let lines = at.current_bound(CURRENT_SEGMENTS);
        assert!(lines.len() <= CURRENT_SEGMENTS + 2);
        let (lo, hi) = (at.min_thrust(), at.max_thrust());
        for i in 0..=4000 {
            let f = lo + (hi - lo) * i as f64 / 4000.0;
            let bound = lines
                .iter()
                .map(|&(a, b)| a * f + b)
                .fold(f64::MIN, f64::max);
            // The data's current at the command of f (0 A inside the dead band).
            assert!(
                bound >= at.current(f) - 1e-12,
                "{v} V, {f} N: {bound} < {}",
                at.current(f)
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// With rate limits, a falling voltage and a budget between calls, over a run of wrenches:
    /// every output within the limits at its voltage, within the budget, produced by the
    /// thrusters (nothing inside a dead band but 0 N), achieved = T f; and a thruster at rest
    /// is not held at 0 N by a rate window narrower than its dead band.
    #[test]
    fn rate_limits_the_dead_band_and_the_budget_agree_over_a_run(
        raws in prop::collection::vec(prop::array::uniform6(-1.0f64..1.0), 8..20),
        size in prop_oneof![Just(2.0), Just(40.0), Just(300.0)],
        rate in prop_oneof![Just(50.0), Just(300.0), Just(5000.0)],
        budget in prop_oneof![Just(0.0), 10.0f64..120.0],
        engine in 0usize..11,
        policy in prop_oneof![Just(DeadbandPolicy::Ignore), Just(DeadbandPolicy::Nullspace)],
    ) {
        let (method, saturation) = engines()[engine];
        let mut config = common::load("params/bluerov2_heavy.yaml");
        config.method = method;
        config.saturation = saturation;
        config.max_current = budget;
        config.deadband = policy;
        config.supply_voltage = 16.8;
        for t in config.thrusters.iter_mut() {
            t.max_rate = Some(rate);
        }
        let t = config.full_matrix();
        let curve = t200();
        let mut a = Allocator::new(&config).unwrap();
        for (n, raw) in raws.iter().enumerate() {
            // The pack sags from 16.8 V by 0.25 V a call.
            let voltage = 16.8 - 0.25 * n as f64;
            a.set_voltage(voltage);
            let at = curve.at(voltage);
            let (lo, hi) = at.limits().unwrap();
            let wrench: [f64; 6] = std::array::from_fn(|i| raw[i] * size);
            a.allocate_wrench(&wrench, Some(0.01)).unwrap();
            let out = a.currents().clone();
            for &f in &out.thrust {
                prop_assert!(f.is_finite() && f >= lo && f <= hi, "{f} N outside [{lo}, {hi}] at {voltage} V");
                prop_assert_eq!(at.produced(f), f);
            }
            if budget > 0.0 {
                prop_assert!(out.total_current <= budget * (1.0 + 1e-9), "{} A > {budget} A", out.total_current);
            }
            for r in 0..6 {
                let tf: f64 = (0..8).map(|c| t[(r, c)] * out.thrust[c]).sum();
                prop_assert!((out.achieved6[r] - tf).abs() <= 1e-9 * (1.0 + tf.abs()));
            }
        }
    }
}

#[test]
fn a_thruster_at_rest_starts_despite_a_rate_window_inside_its_dead_band() {
    // 50 N/s at 1 kHz is a 0.05 N window, inside the T200's 0.40 N band at 16 V: the thruster
    // starts at once at the band's edge and ramps from there.
    let mut config = common::load("params/bluerov2_heavy.yaml");
    config.method = Method::Wls;
    for t in config.thrusters.iter_mut() {
        t.max_rate = Some(50.0);
    }
    let mut a = Allocator::new(&config).unwrap();
    let mut surge = 0.0;
    for _ in 0..200 {
        surge = a
            .allocate_wrench(&[20.0, 0.0, 0.0, 0.0, 0.0, 0.0], Some(0.001))
            .unwrap()
            .achieved[0];
    }
    // 200 ms at 50 N/s: 10 N more per horizontal thruster than the band's edge, at most.
    assert!(surge > 5.0, "surge {surge} N after 200 ms");
}

#[test]
fn nullspace_keeps_the_wrench_where_ignore_loses_it_to_the_dead_band() {
    // heave 1 N on the Heavy asks each vertical for 0.25 N, inside its band: ignore gives
    // nothing; nullspace puts the four verticals' share on fewer of them (or reports as
    // ignore where it cannot). Sway 30 N keeps the horizontals well outside their bands.
    let wrench = [0.0, 30.0, 1.0, 0.0, 0.0, 0.0];
    let mut config = common::load("params/bluerov2_heavy.yaml");
    config.method = Method::Wls;
    let mut ignore = Allocator::new(&config).unwrap();
    let lost = ignore.allocate_wrench(&wrench, None).unwrap().clone();
    assert_eq!(lost.status, Status::DeadBand);
    assert_eq!(lost.achieved[2], 0.0);
    config.deadband = DeadbandPolicy::Nullspace;
    let mut nullspace = Allocator::new(&config).unwrap();
    let kept = nullspace.allocate_wrench(&wrench, None).unwrap();
    let at = measured(&t200(), 16.0);
    for &f in &kept.thrust {
        assert_eq!(at.produced(f), f, "{:?}", kept.thrust);
    }
    // Two diagonal verticals take 0.5 N each (a pair gives no roll or pitch), the other two
    // stop: the wrench is met.
    assert_eq!(kept.status, Status::Ok, "{:?}", kept.thrust);
    assert!(
        kept.unallocated.iter().all(|u| u.abs() < 1e-9),
        "{:?}",
        kept.unallocated
    );
    let mut verticals: Vec<f64> = kept.thrust[4..].to_vec();
    verticals.sort_by(f64::total_cmp);
    assert!((verticals[0] - 0.0).abs() < 1e-12 && (verticals[1] - 0.0).abs() < 1e-12);
    assert!((verticals[2] - 0.5).abs() < 1e-9 && (verticals[3] - 0.5).abs() < 1e-9);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// `wls` and the closed forms' budget scale: the factor s it finds is the largest that
    /// fits, not just one that fits (s = 0 would pass the other tests): the data's current
    /// at s fits the budget, and at s (1 + 1e-4) it does not (the search stops within 1e-6 of
    /// the budget; 1e-4 more thrust draws about 0.01 A more at 60 A).
    #[test]
    fn the_budget_scale_is_the_largest_that_fits(
        raw in prop::array::uniform8(-1.0f64..1.0),
        voltage in 10.0f64..20.0,
        budget in 5.0f64..120.0,
    ) {
        use rov_thrust_allocator::alloc::thrusters::Models;
        let mut config = common::load("params/bluerov2_heavy.yaml");
        config.max_current = budget;
        let mut models = Models::new(&config, voltage);
        let at: Vec<std::sync::Arc<CurveAt>> = models.at.iter().map(|c| c.clone().unwrap()).collect();
        let base: Vec<f64> = raw
            .iter()
            .zip(&at)
            .map(|(&r, c)| {
                let (lo, hi) = c.limits().unwrap();
                c.produced(if r > 0.0 { r * hi } else { -r * lo })
            })
            .collect();
        let mut f = base.clone();
        let limited = models.limit_current(&mut f);
        let total = models.total_current(&f);
        prop_assert!(total <= budget * (1.0 + 1e-12), "{total} A > {budget} A");
        if !limited {
            prop_assert_eq!(&f, &base);
            return Ok(());
        }
        // s from the thruster of largest base thrust, outside its dead band.
        let j = (0..8).max_by(|&a, &b| base[a].abs().total_cmp(&base[b].abs())).unwrap();
        prop_assume!(f[j] != 0.0);
        let s = f[j] / base[j];
        prop_assume!(s < 0.999);
        let bigger: Vec<f64> = base.iter().zip(&at).map(|(&b, c)| c.produced(s * (1.0 + 1e-4) * b)).collect();
        let more = models.total_current(&bigger);
        prop_assert!(more > budget, "s = {s}: {total} A fits, and so does {more} A at s (1 + 1e-4): not the largest");
    }
}
