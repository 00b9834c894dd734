//! Golden tests: the paper's numerical examples (tests/data/golden/*.yaml, one file per
//! example, each with its tolerances and their reasons) reproduced on params/ukwial.yaml.

mod common;

use std::collections::BTreeMap;

use common::{load, repo, with_method, ALL_METHODS};
use rov_thrust_allocator::alloc::walsh::walsh_matrix;
use rov_thrust_allocator::config::Method;
use rov_thrust_allocator::dof::Dof;
use rov_thrust_allocator::{Allocator, Status};
use serde::Deserialize;

#[derive(Deserialize)]
struct Example {
    params_file: String,
    wrench: BTreeMap<String, f64>,
    thrusters: Vec<String>,
    exact: Vec<f64>,
    closed_form_tolerance: f64,
    iterative_tolerance: f64,
    printed: Vec<f64>,
    printed_tolerance: f64,
    singular_values: Option<Vec<f64>>,
    singular_value_tolerance: Option<f64>,
    u: Option<Vec<Vec<f64>>>,
    v_first: Option<Vec<f64>>,
    walsh: Option<Vec<Vec<i8>>>,
}

fn example(name: &str) -> Example {
    let path = repo(&format!("tests/data/golden/{name}.yaml"));
    let text = std::fs::read_to_string(&path).expect("golden file");
    serde_yaml::from_str(&text).expect("golden file parses")
}

fn wrench(e: &Example) -> [f64; 6] {
    let mut w = [0.0; 6];
    for (k, v) in &e.wrench {
        w[Dof::parse(k).expect("dof name").index()] = *v;
    }
    w
}

fn check_every_method(e: &Example) {
    let config = load(&e.params_file);
    let names: Vec<&str> = config.thrusters.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, e.thrusters, "thruster order of {}", e.params_file);
    for method in ALL_METHODS {
        let mut a =
            Allocator::new(&with_method(&config, method)).expect("ukwial builds for every method");
        let out = a.allocate_wrench(&wrench(e), None).expect("finite wrench");
        let tol = match method {
            Method::Qp | Method::Wls => e.iterative_tolerance,
            _ => e.closed_form_tolerance,
        };
        for (i, name) in e.thrusters.iter().enumerate() {
            let f = out.thrust[i];
            assert!(
                (f - e.exact[i]).abs() <= tol,
                "{method}: {name} = {f} N, exact {} N (tol {tol})",
                e.exact[i]
            );
            assert!(
                (f - e.printed[i]).abs() <= e.printed_tolerance,
                "{method}: {name} = {f} N, paper prints {} N",
                e.printed[i]
            );
        }
        assert!(
            out.thrust[4].abs() < 1e-9,
            "{method}: vertical thruster {} N",
            out.thrust[4]
        );
        assert_eq!(out.status, Status::Ok, "{method}");
        assert!(
            out.unallocated.iter().all(|u| u.abs() < 1e-6),
            "{method}: unallocated {:?}",
            out.unallocated
        );
    }
}

#[test]
fn example1_svd_is_reproduced_by_every_method() {
    check_every_method(&example("paper_example1_svd"));
}

#[test]
fn example2_walsh_is_reproduced_by_every_method() {
    check_every_method(&example("paper_example2_walsh"));
}

#[test]
fn example1_singular_values_and_u_match_the_paper() {
    let e = example("paper_example1_svd");
    let config = load(&e.params_file);
    // The horizontal subsystem: surge, sway, yaw rows; the four horizontal thrusters.
    let t = config.allocation_matrix();
    let rows = [0usize, 1, 3];
    let h = nalgebra::DMatrix::from_fn(3, 4, |i, j| t[(rows[i], j)]);
    let svd = h.clone().svd(true, true);
    let mut sv: Vec<f64> = svd.singular_values.iter().copied().collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    let want = e.singular_values.unwrap();
    let tol = e.singular_value_tolerance.unwrap();
    for (got, want) in sv.iter().zip(&want) {
        assert!(
            (got - want).abs() <= tol,
            "singular values {sv:?}, NOTES.md {want:?}"
        );
    }
    let u = svd.u.clone().unwrap();
    let v_t = svd.v_t.clone().unwrap();
    let (want_u, v_first) = (e.u.unwrap(), e.v_first.unwrap());
    // Each singular pair (uᵢ, vᵢ) is unique up to a common sign: take the sign that gives vᵢ
    // the paper's first entry, then U must be the paper's diag(1, −1, 1).
    for i in 0..3 {
        let sign = (v_t[(i, 0)] * v_first[i]).signum();
        assert!((v_t[(i, 0)] * sign - v_first[i]).abs() < 1e-3, "Vᵀ = {v_t}");
        for r in 0..3 {
            assert!(
                (u[(r, i)] * sign - want_u[r][i]).abs() < 1e-9,
                "U = {u} (pair {i} signed {sign})"
            );
        }
    }
    // And U S Vᵀ is T again, so the signs are consistent.
    let rebuilt = &u * nalgebra::DMatrix::from_diagonal(&svd.singular_values) * svd.v_t.unwrap();
    assert!((rebuilt - h).amax() < 1e-12);
}

#[test]
fn example2_walsh_matrix_is_the_sign_pattern_of_t() {
    let e = example("paper_example2_walsh");
    let config = load(&e.params_file);
    let t = config.allocation_matrix();
    let w = e.walsh.unwrap();
    assert_eq!(w[0], vec![1, 1, 1, 1]);
    for (r, row) in [0usize, 1, 3].iter().enumerate() {
        let signs: Vec<i8> = (0..4)
            .map(|j| if t[(*row, j)] >= 0.0 { 1 } else { -1 })
            .collect();
        assert_eq!(signs, w[r + 1], "sign row {r}");
    }
    // The paper's W is W4 with rows permuted: every row of it is a row of the sequency W4.
    let w4 = walsh_matrix(4);
    for row in &w {
        assert!(w4.contains(row), "{row:?} is not a Walsh row");
    }
}

#[test]
fn ukwial_matrix_equals_notes_to_three_decimals() {
    let config = load("params/ukwial.yaml");
    let t = config.allocation_matrix();
    let notes = [
        [0.875, 0.875, -0.875, -0.875],
        [0.485, -0.485, 0.485, -0.485],
        [0.332, -0.332, -0.332, 0.332],
    ];
    // Rows surge, sway, yaw of the 4-DOF matrix; columns the horizontal thrusters.
    for (r, row) in [0usize, 1, 3].into_iter().enumerate() {
        for j in 0..4 {
            assert!(
                (t[(row, j)] - notes[r][j]).abs() < 5e-4,
                "T[{row}][{j}] = {}",
                t[(row, j)]
            );
        }
    }
}

#[test]
fn planar_geometry_reproduces_the_paper_matrix_to_three_decimals() {
    let config = load("tests/data/ukwial_planar.yaml");
    let t = config.allocation_matrix();
    let notes = [
        [0.875, 0.875, -0.875, -0.875],
        [0.485, -0.485, 0.485, -0.485],
        [0.332, -0.332, -0.332, 0.332],
    ];
    for r in 0..3 {
        for j in 0..4 {
            let rounded = (t[(r, j)] * 1000.0).round() / 1000.0;
            assert_eq!(rounded, notes[r][j], "T[{r}][{j}] = {}", t[(r, j)]);
        }
    }
    // The planar vehicle is still Walsh-structured, and its result is within the paper's
    // printed tolerance.
    let mut a = Allocator::new(&with_method(&config, Method::Walsh)).expect("walsh applies");
    let out = a.allocate(&[300.0, -50.0, 10.0], None).unwrap();
    for (f, p) in out.thrust.iter().zip([67.5, 104.0, -119.1, -52.4]) {
        assert!((f - p).abs() < 0.1, "{f} vs printed {p}");
    }
}
