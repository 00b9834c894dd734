//! The generalised Walsh method: on every sign-structured layout it is the pseudo-inverse
//! (random groups of 1, 2, 4 and 8 thrusters, random qᵢ, Walsh rows, weights per group and
//! thruster order), the shipped BlueROV2 files' golden values, and the refusals.

mod common;

use std::collections::BTreeMap;

use common::{load, repo, with_method};
use proptest::prelude::*;
use rov_thrust_allocator::alloc::linear::weighted_pseudoinverse;
use rov_thrust_allocator::alloc::walsh::{walsh_matrix, walsh_structure, WalshError};
use rov_thrust_allocator::config::{Config, Method, SaturationPolicy};
use rov_thrust_allocator::dof::Dof;
use rov_thrust_allocator::params::{ParamMap, ParamValue};
use rov_thrust_allocator::{Allocator, Status};
use serde::Deserialize;

/// Relative agreement of walsh and the pseudo-inverse, of the largest entry: both are a few
/// flops from the same exact answer (the pseudo-inverse's Cholesky of T H⁻¹ Tᵀ, condition
/// ≤ (5 / 0.2)² here, loses at most ~1e-13).
const AGREEMENT: f64 = 1e-12;

/// A random sign-structured layout: the 6 DOFs split into groups, each group n thrusters
/// (the smallest of n ∈ {1, 2, 4, 8} that is at least the requested size and its DOF count)
/// whose rows are ±qᵢ times distinct rows of Wₙ, one weight per group, all thrusters in a
/// random order. Returns the parameters and, per thruster, its group.
#[allow(clippy::too_many_arguments)]
fn layout(
    dof_order: &[usize],
    cuts: &[bool],
    sizes: &[usize],
    row_keys: &[Vec<u32>],
    q: &[f64],
    negative: &[bool],
    weights: &[f64],
    order_keys: &[u32],
) -> (ParamMap, Vec<usize>) {
    // Groups of DOFs: a new group after position p when cuts[p].
    let mut groups: Vec<Vec<usize>> = vec![vec![dof_order[0]]];
    for p in 1..6 {
        if cuts[p - 1] {
            groups.push(Vec::new());
        }
        groups.last_mut().unwrap().push(dof_order[p]);
    }
    let mut columns: Vec<([f64; 6], usize)> = Vec::new();
    for (g, dofs) in groups.iter().enumerate() {
        let n = [1usize, 2, 4, 8]
            .into_iter()
            .find(|&n| n >= dofs.len() && n >= [1, 2, 4, 8][sizes[g] % 4])
            .unwrap();
        let w = walsh_matrix(n);
        // Distinct rows: 0..n sorted by random keys, the first |dofs| of them.
        let mut rows: Vec<usize> = (0..n).collect();
        rows.sort_by_key(|&r| row_keys[g][r]);
        // Thruster c of the group: entry qᵢ Wₙ[rowᵢ][c] in each of its DOFs.
        let walsh_columns = (0..n).map(|c| w.iter().map(|row| row[c]).collect::<Vec<i8>>());
        for wc in walsh_columns {
            let mut col = [0.0; 6];
            for (i, &d) in dofs.iter().enumerate() {
                let qi = if negative[d] { -q[d] } else { q[d] };
                col[d] = qi * f64::from(wc[rows[i]]);
            }
            columns.push((col, g));
        }
    }
    // Random thruster order.
    let mut idx: Vec<usize> = (0..columns.len()).collect();
    idx.sort_by_key(|&j| (order_keys[j % order_keys.len()], j));
    let mut p = ParamMap::new();
    p.insert(
        "dofs".into(),
        ParamValue::StringArray(Dof::ALL.iter().map(|d| d.name().to_string()).collect()),
    );
    let names: Vec<String> = (0..idx.len()).map(|i| format!("t{i}")).collect();
    p.insert("thruster_names".into(), ParamValue::StringArray(names));
    let mut group_of = Vec::new();
    for (i, &j) in idx.iter().enumerate() {
        let (col, g) = columns[j];
        let k = |f: &str| format!("thrusters.t{i}.{f}");
        p.insert(k("effectiveness"), ParamValue::DoubleArray(col.to_vec()));
        p.insert(k("min_thrust"), ParamValue::Double(-1e6));
        p.insert(k("max_thrust"), ParamValue::Double(1e6));
        p.insert(k("weight"), ParamValue::Double(weights[g]));
        group_of.push(g);
    }
    (p, group_of)
}

fn weights_of(c: &Config) -> Vec<f64> {
    c.thrusters.iter().map(|t| t.weight).collect()
}

fn names_of(c: &Config) -> Vec<&str> {
    c.thrusters.iter().map(|t| t.name.as_str()).collect()
}

prop_compose! {
    fn layouts()(
        dof_order in Just((0..6).collect::<Vec<usize>>()).prop_shuffle(),
        cuts in prop::collection::vec(any::<bool>(), 5),
        sizes in prop::collection::vec(0usize..4, 6),
        row_keys in prop::collection::vec(prop::collection::vec(any::<u32>(), 8), 6),
        q in prop::collection::vec(0.2f64..5.0, 6),
        negative in prop::collection::vec(any::<bool>(), 6),
        weights in prop::collection::vec(0.5f64..4.0, 6),
        order_keys in prop::collection::vec(any::<u32>(), 48),
    ) -> (ParamMap, Vec<usize>) {
        layout(&dof_order, &cuts, &sizes, &row_keys, &q, &negative, &weights, &order_keys)
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    /// The map, and the allocation through the allocator, equal the (weighted) pseudo-inverse's
    /// to 1e-12 relative on every sign-structured layout.
    #[test]
    fn walsh_equals_the_pseudoinverse_on_every_sign_structured_layout(
        (params, _groups) in layouts(),
        tau in prop::collection::vec(-100.0f64..100.0, 6),
    ) {
        let config = Config::from_params(&params).unwrap();
        let t = config.allocation_matrix();
        let weights = weights_of(&config);
        let s = walsh_structure(&t, &config.dofs, &names_of(&config), &weights)
            .map_err(|e| TestCaseError::fail(format!("refused: {e}")))?;
        prop_assert!(s.groups.iter().all(|g| [1, 2, 4, 8].contains(&g.order)));
        let pinv = weighted_pseudoinverse(&t, &weights);
        let scale = pinv.amax();
        let diff = (&s.inverse - &pinv).amax();
        prop_assert!(diff <= AGREEMENT * scale, "walsh {} vs pinv {} ({diff:e})", s.inverse, pinv);
        for policy in SaturationPolicy::ALL {
            let mut walsh = with_method(&config, Method::Walsh);
            walsh.saturation = *policy;
            let pinv = with_method(&walsh, Method::Pseudoinverse);
            let fw = Allocator::new(&walsh).unwrap().allocate(&tau, None).unwrap().clone();
            let fp = Allocator::new(&pinv).unwrap().allocate(&tau, None).unwrap().clone();
            prop_assert_eq!(&fw.status, &Status::Ok);
            prop_assert_eq!(fw.method_used, Method::Walsh);
            let big = fp.thrust.iter().fold(0.0f64, |a, f| a.max(f.abs()));
            for (x, y) in fw.thrust.iter().zip(&fp.thrust) {
                prop_assert!((x - y).abs() <= AGREEMENT * big, "{policy}: walsh {:?} vs pinv {:?}", fw.thrust, fp.thrust);
            }
        }
    }

    /// One entry of a group of two or more thrusters off by 1–50 %: refused, naming the row.
    #[test]
    fn a_layout_with_one_entry_off_is_refused_naming_the_row(
        (mut params, groups) in layouts(),
        pick in any::<prop::sample::Index>(),
        off in 0.01f64..0.5,
    ) {
        let sizes: Vec<usize> = groups.iter().map(|g| groups.iter().filter(|h| *h == g).count()).collect();
        let candidates: Vec<usize> = (0..groups.len()).filter(|&j| sizes[j] >= 2).collect();
        prop_assume!(!candidates.is_empty());
        let j = candidates[pick.index(candidates.len())];
        let key = format!("thrusters.t{j}.effectiveness");
        let ParamValue::DoubleArray(mut col) = params[&key].clone() else { unreachable!() };
        let d = col.iter().position(|&x| x != 0.0).unwrap();
        col[d] *= 1.0 + off;
        params.insert(key, ParamValue::DoubleArray(col));
        let config = Config::from_params(&params).unwrap();
        let e = walsh_structure(&config.allocation_matrix(), &config.dofs, &names_of(&config), &weights_of(&config)).unwrap_err();
        prop_assert!(matches!(e, WalshError::UnequalMagnitudes { dof, .. } if dof.index() == d), "{e}");
        let refusal = Allocator::new(&with_method(&config, Method::Walsh)).err().map(|e| e.to_string()).unwrap_or_default();
        prop_assert!(refusal.contains(&format!("row {} of the group", Dof::ALL[d].name())), "{refusal}");
        prop_assert!(refusal.contains("equal magnitude"), "{refusal}");
    }
}

#[derive(Deserialize)]
struct Golden {
    params_file: String,
    wrench: BTreeMap<String, f64>,
    thrusters: Vec<String>,
    exact: Vec<f64>,
    closed_form_tolerance: f64,
}

fn golden(name: &str) -> Golden {
    let text = std::fs::read_to_string(repo(&format!("tests/data/golden/{name}.yaml"))).unwrap();
    serde_yaml::from_str(&text).expect("golden file parses")
}

/// Walsh, the pseudo-inverse and the SVD on a shipped file against the hand-computed values.
fn check_golden(name: &str) {
    let g = golden(name);
    let config = load(&g.params_file);
    assert_eq!(names_of(&config), g.thrusters);
    let mut w = [0.0; 6];
    for (k, v) in &g.wrench {
        w[Dof::parse(k).unwrap().index()] = *v;
    }
    for method in [Method::Walsh, Method::Pseudoinverse, Method::Svd] {
        let mut a = Allocator::new(&with_method(&config, method)).expect("builds");
        let out = a.allocate_wrench(&w, None).unwrap();
        assert_eq!(out.status, Status::Ok, "{method}");
        assert_eq!(out.method_used, method);
        for (i, name) in g.thrusters.iter().enumerate() {
            assert!(
                (out.thrust[i] - g.exact[i]).abs() <= g.closed_form_tolerance,
                "{name}: {method} {} N, golden {} N",
                out.thrust[i],
                g.exact[i]
            );
        }
    }
}

#[test]
fn bluerov2_heavy_walsh_matches_its_golden_values_and_the_pseudoinverse() {
    check_golden("bluerov2_heavy_walsh");
}

#[test]
fn bluerov2_walsh_matches_its_golden_values_and_the_pseudoinverse() {
    check_golden("bluerov2_walsh");
}

#[test]
fn bluerov2_heavy_splits_into_horizontal_and_vertical_w4_groups() {
    let c = load("params/bluerov2_heavy.yaml");
    let s = walsh_structure(
        &c.allocation_matrix(),
        &c.dofs,
        &names_of(&c),
        &weights_of(&c),
    )
    .unwrap();
    let dofs =
        |g: usize| -> Vec<&str> { s.groups[g].dofs.iter().map(|&i| c.dofs[i].name()).collect() };
    assert_eq!(s.groups.len(), 2);
    assert_eq!(dofs(0), ["surge", "sway", "yaw"]);
    assert_eq!(dofs(1), ["heave", "roll", "pitch"]);
    assert_eq!((s.groups[0].order, s.groups[1].order), (4, 4));
    // Heave uses the constant row, which the paper's layout keeps for the null space.
    assert_eq!(s.groups[1].walsh_rows, [0, 3, 1]);
    assert_eq!(s.groups[0].walsh_rows, [1, 3, 2]);
}

#[test]
fn bluerov2_verticals_are_a_w2_group_for_heave_and_roll() {
    let c = load("params/bluerov2.yaml");
    let s = walsh_structure(
        &c.allocation_matrix(),
        &c.dofs,
        &names_of(&c),
        &weights_of(&c),
    )
    .unwrap();
    let g = &s.groups[1];
    assert_eq!(g.order, 2);
    let dofs: Vec<&str> = g.dofs.iter().map(|&i| c.dofs[i].name()).collect();
    assert_eq!(dofs, ["heave", "roll"]);
    assert_eq!(g.walsh_rows, [0, 1]);
    assert!((g.q[1] + 0.11).abs() < 1e-12, "roll q {}", g.q[1]);
}

#[test]
fn an_unstructured_layout_is_still_refused_with_the_reason() {
    // The Heavy's rear-port vertical upside down: heave reads [+ + + −], a 3 : 1 split that no
    // row of W₄ has in any thruster order.
    let mut p = common::params("params/bluerov2_heavy.yaml");
    common::set(
        &mut p,
        "thrusters.vertical_rear_port.direction",
        ParamValue::DoubleArray(vec![0.0, 0.0, -1.0]),
    );
    p.insert("method".into(), ParamValue::String("walsh".into()));
    let config = Config::from_params(&p).unwrap();
    let e = Allocator::new(&config)
        .err()
        .expect("walsh refuses")
        .to_string();
    assert!(
        e.contains("heave [+, +, +, -]") && e.contains("not row-orthogonal"),
        "{e}"
    );
}
