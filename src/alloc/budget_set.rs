//! `qp` with a current budget, solved exactly by a primal active-set method on the
//! piecewise-linear budget (about 25 µs on the BlueROV2 Heavy): the problem of
//! [`super::qp_budget`] (whose Clarabel solve stays as the fallback, and as the independent
//! check of the tests),
//!
//! ```text
//! minimise  φ(f) = (τ − T f)ᵀ Π (τ − T f) + fᵀ (H/Γ₀) f
//! subject to  lb ≤ f ≤ ub,   G(f) = Σ_i g_i(f_i) ≤ B,   g_i(x) = max_j (a_ij x + b_ij)
//! ```
//!
//! `qp`'s condensed slack stage (the objective J / Γ₀) with the convex piecewise-linear
//! over-estimate g_i of each thruster's current ([`crate::thruster::AtVoltage::current_bound`]).
//!
//! **Why an active set is exact here.** Each g_i is linear between its kinks (the x where two
//! of its lines meet), so once every thruster is known to lie at a bound, at a kink, or
//! inside one segment j(i), the budget is the linear equality Σ a_{i j(i)} f_i = B − Σ b… and
//! the problem is an equality-constrained least-squares problem. The method keeps such a
//! working set W:
//!
//! * *fixed* thrusters (at `lb`, at `ub`, or at a kink of g_i) and *free* ones, each with its
//!   segment;
//! * the budget, on or off.
//!
//! Each step solves the equality problem of W ([`BudgetActiveSet::eqp`]) and walks towards its
//! answer until a free thruster meets a bound (then fixed there) or a kink (then it goes on
//! into the next segment, or, if it cannot move at all, wants back into the one it left,
//! stays fixed at the kink), or, with the budget off, until G reaches B (the budget goes on). At the answer of W it reads the
//! multipliers off the gradient g = ∇φ: μ of the budget from the free thrusters
//! (g_F + μ a_F = 0), then for each fixed thruster the KKT condition
//! 0 ∈ g_i + μ ∂g_i(f_i) + N_[lb,ub](f_i), with ∂g_i the interval of slopes at a kink. The
//! fixed thruster that breaks it most is freed onto the segment it wants; if none does, and
//! μ ≥ 0, the point satisfies the KKT conditions of a strictly convex problem, to the check's
//! tolerance (1e-10 of the gradient's scale): the optimum, found exactly rather than
//! approached as an interior point is. φ only falls along the way (a primal method), from a
//! feasible start: the answer without the budget scaled towards 0 N until G fits.
//!
//! **Numerics.** The equality problem is `min ‖A x − c‖` over the free thrusters, A = [Π^½ T_F;
//! (H_F/Γ₀)^½], subject to aᵀx = β: the constraint is removed by eliminating the free thruster
//! of largest |a| (a pivot: the other columns change by at most one multiple of its own), and
//! the rest is a least-squares problem of the same form, a dense block on a diagonal one, by
//! Householder QR ([`super::dense::householder_least_squares_stacked`]): backward stable, with
//! the condition of `wls`'s stacked step (~Γ₀^½ · ‖T‖), not that of normal equations.
//!
//! **When it declines** (`None`, and the caller uses Clarabel): a thruster without a line in
//! its model, 0 N outside some thruster's bounds (rate limits), the budget below the model's
//! idle current, the budget on with no free thruster of non-zero slope (μ is then not
//! determined by the free thrusters), an answer over the budget (never seen; checked), or no
//! optimum within [`MAX_STEPS`] steps (none seen in 12 000 random problems of 2 to 6 DOFs).

#![allow(
    clippy::needless_range_loop,
    reason = "dense index arithmetic over rows and columns reads as the formulas"
)]

use super::dense::householder_least_squares_stacked;
use super::thrusters::CurrentModel;

/// Working-set changes before the method gives up and Clarabel solves instead.
pub const MAX_STEPS: usize = 80;

/// Relative tolerance of the KKT checks (on the scale of the gradient).
const KKT_TOLERANCE: f64 = 1e-10;

/// Where a thruster is in the working set.
#[derive(Clone, Copy, Debug, PartialEq)]
enum State {
    Lower,
    Upper,
    /// At kink p of g_i (between lines p and p + 1).
    Kink(usize),
    /// Free, inside segment j (line j: between kinks j − 1 and j).
    Free(usize),
}

/// What stopped a step.
#[derive(Clone, Copy)]
enum Block {
    Bound(usize, State),
    Kink(usize, usize),
    Budget,
}

/// The budgeted problem of one configuration at one voltage, with its work space.
pub struct BudgetActiveSet {
    m: usize,
    k: usize,
    /// T, m × k row-major.
    t: Vec<f64>,
    /// Π^½ per DOF row.
    sqrt_pi: Vec<f64>,
    /// H/Γ₀ per thruster.
    h: Vec<f64>,
    /// Per thruster: the lines (a, b), slopes strictly increasing, and the kinks between them.
    lines: Vec<Vec<(f64, f64)>>,
    kinks: Vec<Vec<f64>>,
    budget: f64,
    f: Vec<f64>,
    target: Vec<f64>,
    step: Vec<f64>,
    grad: Vec<f64>,
    state: Vec<State>,
    free: Vec<usize>,
    matrix: Vec<f64>,
    rhs: Vec<f64>,
    reflector: Vec<f64>,
    residual: Vec<f64>,
    /// The equality problem with the pivot eliminated: matrix and right-hand side.
    reduced: Vec<f64>,
    reduced_rhs: Vec<f64>,
    /// Thrusters not to be freed from their bound again this solve (anti-cycling).
    pinned: Vec<bool>,
    /// max Π × max |T|, for [`BudgetActiveSet::rounding_floor`].
    pi_t_max: f64,
}

/// The lines of a convex piecewise-linear function sorted by slope, those that are nowhere
/// the maximum dropped, and the kinks between consecutive ones.
fn upper_envelope(lines: &[(f64, f64)]) -> (Vec<(f64, f64)>, Vec<f64>) {
    let mut sorted: Vec<(f64, f64)> = lines.to_vec();
    sorted.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.total_cmp(&y.1)));
    // Equal slopes: the largest intercept wins.
    sorted.dedup_by(|later, earlier| {
        if later.0 == earlier.0 {
            earlier.1 = earlier.1.max(later.1);
            true
        } else {
            false
        }
    });
    let mut hull: Vec<(f64, f64)> = Vec::with_capacity(sorted.len());
    let cross = |p: (f64, f64), q: (f64, f64)| (q.1 - p.1) / (p.0 - q.0);
    for l in sorted {
        while hull.len() >= 2 {
            let (p, q) = (hull[hull.len() - 2], hull[hull.len() - 1]);
            // q is nowhere the maximum if l overtakes p no later than q does.
            if cross(p, l) <= cross(p, q) {
                hull.pop();
            } else {
                break;
            }
        }
        hull.push(l);
    }
    let kinks = hull.windows(2).map(|w| cross(w[0], w[1])).collect();
    (hull, kinks)
}

impl BudgetActiveSet {
    /// `t`: m × k row-major; `weights`: H diagonal; `priority`: per DOF row; `gamma0`:
    /// `qp`'s Γ₀ (the objective's scale).
    #[allow(
        clippy::too_many_arguments,
        reason = "the problem's data, as BudgetQp::new takes it"
    )]
    pub fn new(
        t: &[f64],
        m: usize,
        k: usize,
        weights: &[f64],
        priority: &[f64],
        gamma0: f64,
        model: &CurrentModel,
        budget: f64,
    ) -> BudgetActiveSet {
        let (lines, kinks) = model.lines.iter().map(|l| upper_envelope(l)).unzip();
        let rows = m + k;
        BudgetActiveSet {
            m,
            k,
            t: t.to_vec(),
            sqrt_pi: priority.iter().map(|p| p.sqrt()).collect(),
            h: weights.iter().map(|w| w / gamma0).collect(),
            lines,
            kinks,
            budget,
            f: vec![0.0; k],
            target: vec![0.0; k],
            step: vec![0.0; k],
            grad: vec![0.0; k],
            state: vec![State::Free(0); k],
            free: Vec::with_capacity(k),
            matrix: vec![0.0; rows * k],
            rhs: vec![0.0; rows],
            reflector: vec![0.0; k],
            residual: vec![0.0; m],
            reduced: vec![0.0; rows * k],
            reduced_rhs: vec![0.0; rows],
            pinned: vec![false; k],
            pi_t_max: priority.iter().fold(0.0_f64, |a, &p| a.max(p))
                * t.iter().fold(0.0_f64, |a, x| a.max(x.abs())),
        }
    }

    /// g_i(x).
    #[inline]
    fn g(&self, i: usize, x: f64) -> f64 {
        let (a, b) = self.lines[i][self.segment_left(i, x)];
        a * x + b
    }

    /// G(f).
    fn total(&self, f: &[f64]) -> f64 {
        (0..self.k).map(|i| self.g(i, f[i])).sum()
    }

    /// The segment of g_i that holds x, the left one at a kink.
    #[inline]
    fn segment_left(&self, i: usize, x: f64) -> usize {
        self.kinks[i].partition_point(|&q| q < x)
    }

    /// The segment of g_i that holds x, the right one at a kink.
    #[inline]
    fn segment_right(&self, i: usize, x: f64) -> usize {
        self.kinks[i].partition_point(|&q| q <= x)
    }

    /// The value of a fixed thruster.
    fn fixed_value(&self, i: usize, lb: &[f64], ub: &[f64]) -> f64 {
        match self.state[i] {
            State::Lower => lb[i],
            State::Upper => ub[i],
            State::Kink(p) => self.kinks[i][p],
            State::Free(_) => self.f[i],
        }
    }

    /// The largest α in [0, α_max] with G(f + α p) ≤ B, given G(f) ≤ B: G along the line is
    /// convex and piecewise linear, so Newton's method from α_max with the left slope stays
    /// above the root and ends on it in finitely many steps; a bisection guards it.
    fn budget_step(&self, f: &[f64], p: &[f64], alpha_max: f64) -> f64 {
        let at = |alpha: f64| -> f64 {
            (0..self.k)
                .map(|i| self.g(i, f[i] + alpha * p[i]))
                .sum::<f64>()
                - self.budget
        };
        let fits = |excess: f64| excess <= 1e-13 * self.budget;
        if fits(at(alpha_max)) {
            return alpha_max;
        }
        let (mut lo, mut hi) = (0.0, alpha_max);
        let mut alpha = alpha_max;
        for _ in 0..64 {
            let excess = at(alpha);
            if fits(excess) {
                lo = alpha;
                if excess >= -1e-12 * self.budget || hi - lo < 1e-15 {
                    return alpha;
                }
            } else {
                hi = alpha;
            }
            // The slope of G at α on the side of smaller α.
            let slope: f64 = (0..self.k)
                .map(|i| {
                    let x = f[i] + alpha * p[i];
                    let j = if p[i] > 0.0 {
                        self.segment_left(i, x)
                    } else {
                        self.segment_right(i, x)
                    };
                    p[i] * self.lines[i][j].0
                })
                .sum();
            let newton = alpha - excess / slope;
            alpha = if slope > 0.0 && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
        }
        lo
    }

    /// Solves the equality problem of the working set into `target` (fixed thrusters at their
    /// values). With the budget on, the free thrusters' segments make it Σ a_i f_i = β.
    fn eqp(&mut self, tau: &[f64], lb: &[f64], ub: &[f64], budget_on: bool) {
        let (m, k) = (self.m, self.k);
        self.free.clear();
        for i in 0..k {
            if let State::Free(_) = self.state[i] {
                self.free.push(i);
            } else {
                self.target[i] = self.fixed_value(i, lb, ub);
            }
        }
        let n = self.free.len();
        if n == 0 {
            return;
        }
        // ρ = τ − T_X f_X.
        for r in 0..m {
            let mut rho = tau[r];
            for i in 0..k {
                if !matches!(self.state[i], State::Free(_)) {
                    rho -= self.t[r * k + i] * self.target[i];
                }
            }
            self.rhs[r] = self.sqrt_pi[r] * rho;
        }
        let rows = m + n;
        for c in 0..n {
            self.rhs[m + c] = 0.0;
        }
        // A = [Π^½ T_F; (H_F/Γ₀)^½], column-major.
        for (c, &i) in self.free.iter().enumerate() {
            let col = &mut self.matrix[c * rows..(c + 1) * rows];
            for r in 0..m {
                col[r] = self.sqrt_pi[r] * self.t[r * k + i];
            }
            col[m..].iter_mut().for_each(|x| *x = 0.0);
            col[m + c] = self.h[i].sqrt();
        }
        // The budget row: a_F and β.
        let mut beta = self.budget;
        let mut norm2 = 0.0;
        if budget_on {
            for i in 0..k {
                match self.state[i] {
                    State::Free(j) => beta -= self.lines[i][j].1,
                    _ => beta -= self.g(i, self.target[i]),
                }
            }
            for (c, &i) in self.free.iter().enumerate() {
                let State::Free(j) = self.state[i] else {
                    unreachable!()
                };
                self.reflector[c] = self.lines[i][j].0;
                norm2 += self.reflector[c] * self.reflector[c];
            }
        }
        if !budget_on || norm2 == 0.0 {
            householder_least_squares_stacked(&mut self.matrix, rows, n, m, &mut self.rhs);
            for (c, &i) in self.free.iter().enumerate() {
                self.target[i] = self.rhs[c];
            }
            return;
        }
        // Eliminate the free thruster with the largest |a| (the pivot p, so |a_c / a_p| ≤ 1):
        // x_p = (β − Σ_{c≠p} a_c x_c) / a_p. Column c ≠ p becomes A_c − (a_c / a_p) A_p, and
        // A_p's one H entry (row m + p) a dense row, moved up to row m, so that the problem
        // over the other n − 1 keeps the form [dense (m + 1) rows; diagonal].
        let a = &self.reflector[..n];
        let p = (0..n)
            .max_by(|&x, &y| a[x].abs().total_cmp(&a[y].abs()))
            .expect("n > 0");
        let (ap, hp) = (a[p], self.matrix[p * rows + m + p]);
        let xp0 = beta / ap;
        let rhs = &mut self.reduced_rhs[..rows];
        for r in 0..m {
            rhs[r] = self.rhs[r] - self.matrix[p * rows + r] * xp0;
        }
        rhs[m] = -hp * xp0;
        rhs[m + 1..].iter_mut().for_each(|x| *x = 0.0);
        let reduced = &mut self.reduced[..rows * (n - 1)];
        for (j, c) in (0..n).filter(|&c| c != p).enumerate() {
            let ratio = a[c] / ap;
            let dst = &mut reduced[j * rows..(j + 1) * rows];
            for r in 0..m {
                dst[r] = self.matrix[c * rows + r] - ratio * self.matrix[p * rows + r];
            }
            dst[m] = -ratio * hp;
            dst[m + 1..].iter_mut().for_each(|x| *x = 0.0);
            dst[m + 1 + j] = self.matrix[c * rows + m + c];
        }
        if n > 1 {
            householder_least_squares_stacked(reduced, rows, n - 1, m + 1, rhs);
        }
        let mut rest = 0.0;
        let mut j = 0;
        for (c, &i) in self.free.iter().enumerate() {
            if c != p {
                self.target[i] = rhs[j];
                rest += a[c] * rhs[j];
                j += 1;
            }
        }
        self.target[self.free[p]] = (beta - rest) / ap;
    }

    /// The rounding of ∇φ at `f`: 1e-13 × max Π × max |T| × (|τ|∞ + max_r Σ_i |T_ri f_i|).
    fn rounding_floor(&self, tau: &[f64]) -> f64 {
        let (m, k) = (self.m, self.k);
        let tau_max = tau.iter().fold(0.0_f64, |a, x| a.max(x.abs()));
        let tf_max = (0..m)
            .map(|r| {
                (0..k)
                    .map(|i| (self.t[r * k + i] * self.f[i]).abs())
                    .sum::<f64>()
            })
            .fold(0.0_f64, f64::max);
        1e-13 * self.pi_t_max * (tau_max + tf_max)
    }

    /// ∇φ(f) into `grad`: 2 Tᵀ Π (T f − τ) + 2 (H/Γ₀) f.
    fn gradient(&mut self, tau: &[f64]) {
        let (m, k) = (self.m, self.k);
        for r in 0..m {
            let tf: f64 = (0..k).map(|i| self.t[r * k + i] * self.f[i]).sum();
            self.residual[r] = self.sqrt_pi[r] * self.sqrt_pi[r] * (tf - tau[r]);
        }
        for i in 0..k {
            let tr: f64 = (0..m).map(|r| self.t[r * k + i] * self.residual[r]).sum();
            self.grad[i] = 2.0 * (tr + self.h[i] * self.f[i]);
        }
    }

    /// The optimum within `[lb, ub]` and the budget, into `out`, from `start` (the optimum
    /// without the budget, within the bounds; its G above B): the working-set changes it took,
    /// or `None` when it declines (module doc).
    pub fn solve(
        &mut self,
        tau: &[f64],
        lb: &[f64],
        ub: &[f64],
        start: &[f64],
        out: &mut [f64],
    ) -> Option<u32> {
        let k = self.k;
        if self.lines.iter().any(Vec::is_empty)
            || (0..k).any(|i| !(lb[i] <= 0.0 && 0.0 <= ub[i] && start[i].is_finite()))
        {
            return None;
        }
        let idle: f64 = (0..k).map(|i| self.g(i, 0.0)).sum();
        if idle > self.budget {
            return None;
        }
        // The start: start × the largest s in [0, 1] whose G fits.
        self.f.iter_mut().for_each(|x| *x = 0.0);
        let s = self.budget_step(&self.f, start, 1.0);
        for i in 0..k {
            self.f[i] = (s * start[i]).max(lb[i]).min(ub[i]);
            let x = self.f[i];
            self.state[i] = if lb[i] >= ub[i] || x >= ub[i] {
                State::Upper
            } else if x <= lb[i] {
                State::Lower
            } else {
                State::Free(self.segment_left(i, x))
            };
        }
        let mut budget_on = self.total(&self.f) >= self.budget * (1.0 - 1e-12);
        self.pinned.iter_mut().for_each(|p| *p = false);
        let mut released: Option<(usize, State)> = None;
        for steps in 0..MAX_STEPS {
            self.eqp(tau, lb, ub, budget_on);
            // Walk towards the target until something blocks.
            let mut alpha = 1.0;
            let mut block = None;
            for i in 0..k {
                self.step[i] = self.target[i] - self.f[i];
                let State::Free(j) = self.state[i] else {
                    continue;
                };
                let (x, p) = (self.f[i], self.step[i]);
                let mut consider = |limit: f64, what: Block| {
                    let a = ((limit - x) / p).max(0.0);
                    if a < alpha {
                        alpha = a;
                        block = Some(what);
                    }
                };
                if p > 0.0 {
                    if self.target[i] > ub[i] {
                        consider(ub[i], Block::Bound(i, State::Upper));
                    }
                    if budget_on && j < self.kinks[i].len() && self.target[i] > self.kinks[i][j] {
                        consider(self.kinks[i][j], Block::Kink(i, j));
                    }
                } else if p < 0.0 {
                    if self.target[i] < lb[i] {
                        consider(lb[i], Block::Bound(i, State::Lower));
                    }
                    if budget_on && j > 0 && self.target[i] < self.kinks[i][j - 1] {
                        consider(self.kinks[i][j - 1], Block::Kink(i, j - 1));
                    }
                }
            }
            if !budget_on {
                let a = self.budget_step(&self.f, &self.step, alpha);
                if a < alpha {
                    alpha = a;
                    block = Some(Block::Budget);
                }
            }
            for i in 0..k {
                if let State::Free(_) = self.state[i] {
                    self.f[i] += alpha * self.step[i];
                }
            }
            match block {
                Some(Block::Bound(i, side)) => {
                    self.f[i] = if side == State::Upper { ub[i] } else { lb[i] };
                    self.state[i] = side;
                    // Freed from this bound by the last check and back on it without a step:
                    // its multiplier's sign was rounding; it is not freed again this solve.
                    if alpha == 0.0 && released == Some((i, side)) {
                        self.pinned[i] = true;
                    }
                    released = None;
                    continue;
                }
                Some(Block::Kink(i, p)) => {
                    self.f[i] = self.kinks[i][p];
                    // A thruster that got there moves on into the next segment; one that
                    // cannot move (it wants back into the segment it just left) stays at the
                    // kink, and the multipliers decide.
                    self.state[i] = match self.state[i] {
                        State::Free(j) if alpha > 0.0 => {
                            State::Free(if j == p { p + 1 } else { p })
                        }
                        _ => State::Kink(p),
                    };
                    continue;
                }
                Some(Block::Budget) => {
                    budget_on = true;
                    for i in 0..k {
                        if let State::Free(_) = self.state[i] {
                            self.state[i] = State::Free(self.segment_left(i, self.f[i]));
                        }
                    }
                    continue;
                }
                None => {}
            }
            // At the optimum of the working set: the multipliers.
            self.gradient(tau);
            let mut mu = 0.0;
            if budget_on {
                let (mut ag, mut aa) = (0.0, 0.0);
                for i in 0..k {
                    if let State::Free(j) = self.state[i] {
                        let a = self.lines[i][j].0;
                        ag += a * self.grad[i];
                        aa += a * a;
                    }
                }
                if aa == 0.0 {
                    return None;
                }
                mu = -ag / aa;
            }
            let scale = (0..k)
                .map(|i| {
                    let slope = self.lines[i].iter().map(|l| l.0.abs()).fold(0.0, f64::max);
                    self.grad[i].abs() + mu.abs() * slope
                })
                .fold(0.0, f64::max)
                .max(f64::MIN_POSITIVE);
            // Plus the gradient's own rounding: Tᵀ Π (T f − τ) carries ~eps |T| (|τ| + |T f|)
            // however small the residual is (an attainable wrench, the budget off: g is then
            // only the 1e-12 H term, below that rounding, and a bound's multiplier of that size
            // means nothing).
            let tol = KKT_TOLERANCE * scale + self.rounding_floor(tau);
            if budget_on && mu < -tol {
                // Only the budget goes: the thrusters at kinks stay there until the check
                // below frees them one at a time (with μ = 0). Freeing them all at once moved
                // them onto steeper segments, G rose at once, the budget came back after a
                // zero step with the same working set, and the same step repeated to
                // MAX_STEPS (seen: 2-4 in 3000 random 2-6 DOF problems).
                budget_on = false;
                continue;
            }
            let mu = mu.max(0.0);
            // The fixed thruster that breaks its KKT condition most, and where it goes.
            let mut worst: Option<(usize, State, f64)> = None;
            for i in 0..k {
                let g = self.grad[i];
                let x = self.f[i];
                let (by, to) = match self.state[i] {
                    State::Free(_) => continue,
                    _ if lb[i] >= ub[i] || self.pinned[i] => continue,
                    State::Upper => {
                        let j = self.segment_left(i, x);
                        (g + mu * self.lines[i][j].0, State::Free(j))
                    }
                    State::Lower => {
                        let j = self.segment_right(i, x);
                        (-(g + mu * self.lines[i][j].0), State::Free(j))
                    }
                    State::Kink(p) => {
                        let right = -(g + mu * self.lines[i][p + 1].0);
                        let left = g + mu * self.lines[i][p].0;
                        if right >= left {
                            (right, State::Free(p + 1))
                        } else {
                            (left, State::Free(p))
                        }
                    }
                };
                if by > tol && worst.is_none_or(|(_, _, w)| by > w) {
                    worst = Some((i, to, by));
                }
            }
            match worst {
                Some((i, to, _)) => {
                    released = Some((i, self.state[i]));
                    self.state[i] = to;
                }
                None => {
                    for i in 0..k {
                        out[i] = self.f[i].max(lb[i]).min(ub[i]);
                    }
                    // The steps keep G ≤ B by construction; checked, not assumed.
                    if self.total(out) > self.budget * (1.0 + 1e-9) {
                        return None;
                    }
                    return Some(steps as u32 + 1);
                }
            }
        }
        None
    }
}

#[cfg(test)]
mod tests;
