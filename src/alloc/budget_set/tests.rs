//! The active set's tests: hand-solved problems, and random ones against Clarabel.
use super::*;

#[test]
fn the_envelope_drops_lines_that_are_nowhere_the_maximum() {
    // max(−x, 0.1, x, 2x − 10): 0.1 is the maximum on [−0.1, 0.1]; 2x − 10 from 10 on;
    // 0.5x − 100 never.
    let (lines, kinks) = upper_envelope(&[
        (1.0, 0.0),
        (-1.0, 0.0),
        (0.5, -100.0),
        (0.0, 0.1),
        (2.0, -10.0),
    ]);
    assert_eq!(
        lines,
        vec![(-1.0, 0.0), (0.0, 0.1), (1.0, 0.0), (2.0, -10.0)]
    );
    assert_eq!(kinks, vec![-0.1, 0.1, 10.0]);
}

/// One thruster per DOF (T = I), unit priorities, g(x) = |x| (two lines, kink at 0):
/// min Σ (τ_i − f_i)² s.t. Σ |f_i| ≤ B is the projection of τ onto the ℓ₁ ball:
/// soft-thresholding by the λ with Σ max(|τ_i| − λ, 0) = B.
#[test]
fn the_l1_ball_projection_is_soft_thresholding() {
    let k = 3;
    let t: Vec<f64> = (0..k * k)
        .map(|x| if x / k == x % k { 1.0 } else { 0.0 })
        .collect();
    let model = CurrentModel {
        lines: vec![vec![(-1.0, 0.0), (1.0, 0.0)]; k],
    };
    let mut s = BudgetActiveSet::new(&t, k, k, &[1.0; 3], &[1.0; 3], 1e12, &model, 4.0);
    // τ = [5, −2, 0.5]: λ = 1.5 gives 3.5 + 0.5 + 0 = 4.
    let tau = [5.0, -2.0, 0.5];
    let mut out = [0.0; 3];
    s.solve(&tau, &[-10.0; 3], &[10.0; 3], &tau, &mut out)
        .expect("solved");
    for (got, want) in out.iter().zip([3.5, -0.5, 0.0]) {
        assert!((got - want).abs() < 1e-9, "{out:?}");
    }
    // With f₁ ≤ 2 (at its bound for λ < 3): 2 + (2 − λ) + max(0.5 − λ, 0) = 4 at λ = 0.25.
    s.solve(
        &tau,
        &[-10.0; 3],
        &[2.0, 10.0, 10.0],
        &[2.0, -2.0, 0.5],
        &mut out,
    )
    .expect("solved");
    for (got, want) in out.iter().zip([2.0, -1.75, 0.25]) {
        assert!((got - want).abs() < 1e-9, "{out:?}");
    }
}

/// Random m × 8 layouts (m = 2, 3, 4, 6) with a T200-like current (chords of
/// 0.02 |x|^1.5 + 0.1 A at 11 knots), random wrenches up to three times the limits and
/// budgets: the active set answers every one (it never declines here), within the bounds
/// and the model's budget, and its objective is never above that of Clarabel's solve of
/// the epigraph form (module `qp_budget`), to Clarabel's tolerance (its answer may lie a
/// few µA over the budget, which lowers its objective by up to ~1e-6 relative).
#[test]
fn it_answers_random_problems_as_well_as_clarabel() {
    use super::super::qp_budget::BudgetQp;
    let mut seed: u64 = 0x2545f4914f6cdd1d;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let k = 8;
    let knots: Vec<f64> = (0..=10).map(|j| -40.0 + 9.0 * j as f64).collect();
    let c = |x: f64| 0.02 * x.abs().powf(1.5) + 0.1;
    let chords: Vec<(f64, f64)> = knots
        .windows(2)
        .map(|w| {
            let a = (c(w[1]) - c(w[0])) / (w[1] - w[0]);
            (a, c(w[0]) - a * w[0])
        })
        .collect();
    let model = CurrentModel {
        lines: vec![chords; k],
    };
    let (lb, ub) = (vec![-40.0; k], vec![50.0; k]);
    let phi = |t: &[f64], m: usize, tau: &[f64], f: &[f64]| -> f64 {
        let mut s = f.iter().map(|x| x * x).sum::<f64>() / 1e12;
        for r in 0..m {
            let tf: f64 = (0..k).map(|i| t[r * k + i] * f[i]).sum();
            s += (tau[r] - tf).powi(2);
        }
        s
    };
    for case in 0..400 {
        let m = [2, 3, 4, 6][case % 4];
        let t: Vec<f64> = (0..m * k).map(|_| 2.0 * next() - 1.0).collect();
        let budget = 5.0 + 80.0 * next();
        let tau: Vec<f64> = (0..m).map(|_| (2.0 * next() - 1.0) * 150.0).collect();
        let weights = vec![1.0; k];
        let priority = vec![1.0; m];
        let mut set = BudgetActiveSet::new(&t, m, k, &weights, &priority, 1e12, &model, budget);
        let mut clarabel =
            BudgetQp::new(&t, m, k, &weights, &priority, model.clone(), budget).unwrap();
        // The start: the optimum without the budget would do; any point within the
        // bounds is a valid start, so take τ's least-squares direction clipped.
        let start: Vec<f64> = (0..k)
            .map(|i| {
                let x: f64 = (0..m).map(|r| t[r * k + i] * tau[r]).sum();
                x.clamp(lb[i], ub[i])
            })
            .collect();
        let mut f = vec![0.0; k];
        let steps = set.solve(&tau, &lb, &ub, &start, &mut f);
        assert!(steps.is_some(), "case {case}: declined");
        assert!(
            model.total(&f) <= budget * (1.0 + 1e-9),
            "case {case}: over budget"
        );
        assert!((0..k).all(|i| f[i] >= lb[i] && f[i] <= ub[i]));
        let mut g = vec![0.0; k];
        clarabel.solve(&tau, &lb, &ub, &mut g).unwrap();
        let (ours, theirs) = (phi(&t, m, &tau, &f), phi(&t, m, &tau, &g));
        assert!(
            ours <= theirs * (1.0 + 2e-6) + 1e-7,
            "case {case}: φ {ours} > Clarabel's {theirs}"
        );
    }
}

#[test]
fn it_declines_when_zero_thrust_is_outside_the_bounds_or_over_the_budget() {
    let model = CurrentModel {
        lines: vec![vec![(-1.0, 1.0), (1.0, 1.0)]],
    };
    let mut s = BudgetActiveSet::new(&[1.0], 1, 1, &[1.0], &[1.0], 1e12, &model, 0.5);
    let mut out = [0.0];
    // Idle current 1 A > 0.5 A.
    assert!(s
        .solve(&[3.0], &[-10.0], &[10.0], &[3.0], &mut out)
        .is_none());
    let mut s = BudgetActiveSet::new(&[1.0], 1, 1, &[1.0], &[1.0], 1e12, &model, 2.0);
    assert!(s.solve(&[3.0], &[1.0], &[10.0], &[3.0], &mut out).is_none());
    assert!(s
        .solve(&[3.0], &[-10.0], &[10.0], &[3.0], &mut out)
        .is_some());
    assert!((out[0] - 1.0).abs() < 1e-9, "{out:?}");
}
