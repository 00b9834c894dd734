//! Small problems whose optimum is derived by hand. Γ = SLACK_PENALTY · max(H) · priority
//! is so large that an attainable wrench is met to ~1e-12, so the exact answers of the
//! equality-constrained problem are expected to 1e-9.

use super::super::free_set::{least_norm_same_wrench, LeastNormWork};
use super::*;

const LB: [f64; 3] = [-10.0, -10.0, -10.0];
const UB: [f64; 3] = [10.0, 10.0, 10.0];

fn solve(e: &mut WlsEngine, tau: &[f64], lb: &[f64], ub: &[f64]) -> (Vec<f64>, u32) {
    let mut f = vec![f64::NAN; lb.len()];
    let it = e.solve(tau, lb, ub, &mut f).expect("wls never fails");
    (f, it)
}

fn assert_close(got: &[f64], want: &[f64]) {
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 1e-9, "got {got:?}, want {want:?}");
    }
}

#[test]
fn two_equal_thrusters_share_one_dof_equally() {
    // T = [1, 1], H = I, τ = 2: min f₁² + f₂² s.t. f₁ + f₂ = 2 gives f = [1, 1].
    let mut e = WlsEngine::new(&[1.0, 1.0], 1, 2, &[1.0, 1.0], &[1.0]);
    let (f, it) = solve(&mut e, &[2.0], &LB[..2], &UB[..2]);
    assert_close(&f, &[1.0, 1.0]);
    assert!(it >= 1);
}

#[test]
fn weights_split_the_wrench_inversely() {
    // H = diag(1, 3): f = H⁻¹Tᵀy with f₁ + f₂ = y + y/3 = 4, so y = 3 and f = [3, 1].
    let mut e = WlsEngine::new(&[1.0, 1.0], 1, 2, &[1.0, 3.0], &[1.0]);
    let (f, _) = solve(&mut e, &[4.0], &LB[..2], &UB[..2]);
    assert_close(&f, &[3.0, 1.0]);
}

#[test]
fn an_active_bound_leaves_the_rest_to_the_free_thruster() {
    // τ = 3 with f₁ ≤ 1: the unconstrained [1.5, 1.5] breaks the bound, so f₁ = 1 and
    // f₂ = 2. Its multiplier is λ₁ = t₁ᵀΓs − h₁f₁ = y − f₁ = 2 − 1 = 1 > 0 (y = f₂ = 2):
    // the bound stays active. J = 1 + 4 = 5.
    let mut e = WlsEngine::new(&[1.0, 1.0], 1, 2, &[1.0, 1.0], &[1.0]);
    let (f, _) = solve(&mut e, &[3.0], &LB[..2], &[1.0, 10.0]);
    assert_close(&f, &[1.0, 2.0]);
    assert!((e.problem().objective(&[3.0], &f) - 5.0).abs() < 1e-6);
}

#[test]
fn an_unattainable_wrench_saturates_both_thrusters() {
    // τ = 5 with |fᵢ| ≤ 1: both at +1, 3 N unallocated; J = 2 + Γ·3² with Γ = 1e12.
    let mut e = WlsEngine::new(&[1.0, 1.0], 1, 2, &[1.0, 1.0], &[1.0]);
    let (f, _) = solve(&mut e, &[5.0], &[-1.0, -1.0], &[1.0, 1.0]);
    assert_close(&f, &[1.0, 1.0]);
    let j = e.problem().objective(&[5.0], &f);
    assert!((j - 9e12).abs() < 1e-3 * 9e12, "{j}");
    assert!(!e.problem().meets(&[5.0], &f));
}

#[test]
fn minimum_norm_over_three_thrusters_for_two_dofs() {
    // T = [[1, 0, 1], [0, 1, 1]], H = I, τ = [1, 1]: f = Tᵀ(TTᵀ)⁻¹τ with
    // TTᵀ = [[2, 1], [1, 2]], (TTᵀ)⁻¹τ = [1/3, 1/3], so f = [1/3, 1/3, 2/3].
    let t = [1.0, 0.0, 1.0, 0.0, 1.0, 1.0];
    let mut e = WlsEngine::new(&t, 2, 3, &[1.0; 3], &[1.0, 1.0]);
    let (f, _) = solve(&mut e, &[1.0, 1.0], &LB, &UB);
    assert_close(&f, &[1.0 / 3.0, 1.0 / 3.0, 2.0 / 3.0]);
    assert!(e.problem().meets(&[1.0, 1.0], &f));
}

#[test]
fn priorities_weigh_the_unallocated_dofs() {
    // One thruster on two DOFs (T = [1; 1], the QR step: fewer free thrusters than DOFs),
    // τ = [1, 3], priorities [3, 1]: J = f² + Γ₀(3(f − 1)² + (f − 3)²) is least at
    // f(2 + 8Γ₀) = 12Γ₀, f = 1.5 − O(1/Γ₀).
    let mut e = WlsEngine::new(&[1.0, 1.0], 2, 1, &[1.0], &[3.0, 1.0]);
    let (f, _) = solve(&mut e, &[1.0, 3.0], &LB[..1], &UB[..1]);
    assert_close(&f, &[1.5]);
}

#[test]
fn a_warm_start_and_a_reset_reach_the_same_optimum() {
    let mut e = WlsEngine::new(&[1.0, 1.0], 1, 2, &[1.0, 1.0], &[1.0]);
    let (lb, ub) = (&LB[..2], &[1.0, 10.0][..]);
    let _ = solve(&mut e, &[3.0], lb, ub); // leaves f₁ active at its bound
    let (warm, _) = solve(&mut e, &[2.0], lb, ub);
    e.reset();
    let (cold, _) = solve(&mut e, &[2.0], lb, ub);
    assert_close(&warm, &[1.0, 1.0]);
    assert_close(&cold, &[1.0, 1.0]);
}

/// T = [[1, 1], [1, 1 + δ]] with δ = 4e-3: σ_min² = λ_min(TTᵀ) ≈ δ²/4 = 4e-6, still the
/// range-space step (its last Cholesky pivot δ²/2 is 4e-6 of the largest entry). τ = T·[1,
/// −1] = [0, −δ] lies along the weak direction, where J's optimum keeps only λ/(λ + Γ⁻¹)
/// of the answer: [1, −1]·(1 − 2.5e-7).
fn poorly_conditioned() -> (WlsEngine, [f64; 2]) {
    let d = 4e-3;
    let e = WlsEngine::new(&[1.0, 1.0, 1.0, 1.0 + d], 2, 2, &[1.0, 1.0], &[1.0, 1.0]);
    (e, [0.0, -d])
}

#[test]
fn a_poorly_conditioned_attainable_wrench_gets_the_exact_answer_not_js() {
    let (mut e, tau) = poorly_conditioned();
    let (f, _) = solve(&mut e, &tau, &LB[..2], &UB[..2]);
    assert_close(&f, &[1.0, -1.0]);
    // J's own optimum on the same (empty) active set, as the range-space step gives it.
    e.free.clear();
    e.free.extend([0, 1]);
    e.active.iter_mut().for_each(|a| *a = 0);
    assert!(e.free_optimum(&tau));
    let bias = (e.target[0] - 1.0).abs();
    assert!(bias > 1e-7 && bias < 1e-6, "J's optimum is off by {bias}");
    // The exact-stage polish reaches the exact answer too.
    let mut out = [f64::NAN; 2];
    assert!(e.polish(&tau, &LB[..2], &UB[..2], &[0, 0], true, &mut out));
    assert_close(&out, &[1.0, -1.0]);
}

#[test]
fn an_unattainable_wrench_is_left_to_j() {
    // Same T, τ = [0, −3δ]: the exact answer [3, −3] breaks |f| ≤ 2, so the slack stays.
    let (mut e, tau) = poorly_conditioned();
    let tau = [3.0 * tau[0], 3.0 * tau[1]];
    let (f, _) = solve(&mut e, &tau, &[-2.0, -2.0], &[2.0, 2.0]);
    assert!(!e.problem().meets(&tau, &f), "{f:?}");
    assert!(f.iter().all(|x| x.abs() <= 2.0), "{f:?}");
}

#[test]
fn polish_releases_a_bound_misread_as_active() {
    // τ = 2, f₁ ≤ 1.5: the optimum [1, 1] is inside. Given f₁ at its bound: f = [1.5, 0.5],
    // λ₁ = y − f₁ = 0.5 − 1.5 < 0, so the bound is released and [1, 1] passes.
    let mut e = WlsEngine::new(&[1.0, 1.0], 1, 2, &[1.0, 1.0], &[1.0]);
    for exact in [false, true] {
        let mut out = [f64::NAN; 2];
        assert!(e.polish(&[2.0], &LB[..2], &[1.5, 10.0], &[1, 0], exact, &mut out));
        assert_close(&out, &[1.0, 1.0]);
    }
}

#[test]
fn polish_adds_a_bound_misread_as_free() {
    // τ = 3, f₁ ≤ 1: given both free, [1.5, 1.5] breaks f₁'s bound; with it active,
    // [1, 2] has λ₁ = 2 − 1 = 1 ≥ 0 and passes.
    let mut e = WlsEngine::new(&[1.0, 1.0], 1, 2, &[1.0, 1.0], &[1.0]);
    for exact in [false, true] {
        let mut out = [f64::NAN; 2];
        assert!(e.polish(&[3.0], &LB[..2], &[1.0, 10.0], &[0, 0], exact, &mut out));
        assert_close(&out, &[1.0, 2.0]);
    }
}

#[test]
fn the_objective_by_hand() {
    // T = [1, 1], H = diag(1, 3), priority 1: Γ = 1e12 · max H = 3e12.
    let p = WlsProblem::new(&[1.0, 1.0], 1, 2, &[1.0, 3.0], &[1.0]);
    // f = [1, 2], τ = 3: Tf = τ, J = 1·1 + 3·4 = 13.
    assert_eq!(p.objective(&[3.0], &[1.0, 2.0]), 13.0);
    assert!(p.meets(&[3.0], &[1.0, 2.0]));
    // f = 0, τ = 1: J = Γ · 1.
    assert_eq!(p.objective(&[1.0], &[0.0, 0.0]), 3e12);
    assert!(!p.meets(&[1.0], &[0.0, 0.0]));
}

#[test]
fn cached_step_factors_give_the_uncached_answers_bit_for_bit() {
    // 3 DOFs, 6 thrusters with no structure and ±1 N limits: the wrenches below saturate,
    // so both the range-space and the QR steps run, on many free sets, warm started.
    let t: Vec<f64> = (0..18).map(|x| ((x * 7) % 11) as f64 / 5.0 - 1.0).collect();
    let h = [1.0, 2.0, 1.0, 1.5, 1.0, 3.0];
    let new = || WlsEngine::new(&t, 3, 6, &h, &[1.0, 2.0, 1.0]);
    let (mut cached, mut uncached) = (new(), new());
    uncached.step_cache = None;
    let (lb, ub) = ([-1.0; 6], [1.0; 6]);
    for x in 0..200 {
        let tau = [
            (x as f64 * 0.37).sin() * 4.0,
            (x as f64 * 0.91).cos() * 3.0,
            (x as f64 * 0.13).sin() * 2.0,
        ];
        let (f1, i1) = solve(&mut cached, &tau, &lb, &ub);
        let (f2, i2) = solve(&mut uncached, &tau, &lb, &ub);
        assert_eq!((f1, i1), (f2, i2), "tau {tau:?}");
    }
    let cache = cached.step_cache.as_ref().unwrap();
    let filled = |tags: &[u64]| tags.iter().filter(|&&t| t != u64::MAX).count();
    assert!(filled(&cache.tags) > 1, "range-space factors cached");
    assert!(filled(&cache.qr_tags) > 1, "QR factors cached");
}

/// [`least_norm_same_wrench`] on a 2-DOF, 3-thruster problem; whether it replaced `x`.
fn least_norm_2x3(
    t: &[f64; 6],
    inv_h: &[f64; 3],
    free: &[usize],
    x: &mut [f64; 3],
    work: &mut LeastNormWork,
) -> bool {
    least_norm_same_wrench(t, 2, 3, inv_h, free, x, work)
}

#[test]
fn the_least_norm_finish_removes_a_null_space_part_and_keeps_the_wrench() {
    // T = [[1, 1, 0], [0, 0, 0]]: the second DOF is reached by no thruster (zero pivot), the
    // first by two; H = diag(1, 1, 2). x = [3, 1, 5] gives the wrench [4, 0]; the least-H-norm
    // thrust with it is [2, 2, 0].
    let t = [1.0, 1.0, 0.0, 0.0, 0.0, 0.0];
    let mut work = LeastNormWork::new(2, 3);
    let mut x = [3.0, 1.0, 5.0];
    assert!(least_norm_2x3(
        &t,
        &[1.0, 1.0, 0.5],
        &[0, 1, 2],
        &mut x,
        &mut work
    ));
    assert_close(&x, &[2.0, 2.0, 0.0]);
    // Dependent rows, T = [[1, 2], [2, 4]], H = diag(1, 4): w = T [4, 0] = [4, 8]; the least
    // H-norm thrust on f₁ + 2f₂ = 4 is H⁻¹Tᵀy ∝ [1, 1/2]: [2, 1]. Only free thrusters move.
    let t = [1.0, 2.0, 7.0, 2.0, 4.0, 0.0];
    let inv_h = [1.0, 0.25, 1.0];
    let mut x = [4.0, 0.0, 9.0];
    assert!(least_norm_2x3(&t, &inv_h, &[0, 1], &mut x, &mut work));
    assert_close(&x, &[2.0, 1.0, 9.0]);
    // No thruster reaches any DOF: nothing to do, x unchanged.
    let mut x = [1.0, 2.0, 3.0];
    assert!(!least_norm_2x3(
        &[0.0; 6],
        &inv_h,
        &[0, 1, 2],
        &mut x,
        &mut work
    ));
    assert_eq!(x, [1.0, 2.0, 3.0]);
}

#[test]
fn a_free_set_without_null_space_is_remembered_and_one_with_is_not() {
    // T = [[1, 1, 0], [0, 0, 1]]: {0, 2} has full column rank (nothing to correct), {0, 1, 2}
    // a null space (f₀ − f₁), which must be corrected every time.
    let t = [1.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let inv_h = [1.0; 3];
    let mut work = LeastNormWork::new(2, 3);
    assert!(least_norm_2x3(
        &t,
        &inv_h,
        &[0, 2],
        &mut [2.0, 0.0, 1.0],
        &mut work
    ));
    work.record(&[0, 2]);
    assert!(work.known_full_column_rank(&[0, 2]));
    let mut x = [3.0, 1.0, 1.0];
    assert!(least_norm_2x3(&t, &inv_h, &[0, 1, 2], &mut x, &mut work));
    work.record(&[0, 1, 2]);
    assert!(!work.known_full_column_rank(&[0, 1, 2]));
    assert!(!work.known_full_column_rank(&[0, 1]), "never seen");
    assert_close(&x, &[2.0, 2.0, 1.0]);
}
