//! What the thrusters really do at the supply voltage, applied to every engine's answer: the
//! dead band (a thrust a thruster does not produce is 0 N) and the current budget
//! (`max_current`: the thrust scaled along its direction until the total current fits).
//!
//! Built per voltage ([`Models::new`]): each thruster's curve evaluated there
//! ([`crate::thruster::CurveAt`]). Per call, only the enabled thrusters' columns are touched.

use crate::config::Config;
use crate::thruster::CurveAt;

/// Relative slack of the budget test: a total within `B (1 + this)` counts as within.
pub const CURRENT_TOLERANCE: f64 = 1e-12;

/// Lines per thruster of the current model (the bound's segments).
pub const CURRENT_SEGMENTS: usize = 8;

/// The convex upper bound of each enabled thruster's current: lines `(a, b)` per thruster.
#[derive(Clone, Debug, PartialEq)]
pub struct CurrentModel {
    pub lines: Vec<Vec<(f64, f64)>>,
}

impl CurrentModel {
    /// A: Σ_i max_j (a_ij f_i + b_ij), the model's total current at thrust `f`.
    pub fn total(&self, f: &[f64]) -> f64 {
        f.iter()
            .zip(&self.lines)
            .map(|(&f, lines)| {
                lines
                    .iter()
                    .map(|&(a, b)| a * f + b)
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .sum()
    }
}

/// The thrusters' curves at one voltage.
pub struct Models {
    /// V, as asked.
    pub voltage: f64,
    /// Per thruster, file order.
    pub at: Vec<Option<CurveAt>>,
    /// Per enabled thruster (engine column): the thrusts strictly between which (0 apart) it
    /// gives nothing.
    band: Vec<(f64, f64)>,
    pub has_band: bool,
    /// File index of each enabled thruster.
    enabled: Vec<usize>,
    /// A; 0 = no budget.
    pub max_current: f64,
    /// Per enabled thruster: the thrust before scaling (budget search).
    base: Vec<f64>,
}

impl Models {
    pub fn new(config: &Config, voltage: f64) -> Models {
        let n = config.thrusters.len();
        let at: Vec<Option<CurveAt>> = (0..n)
            .map(|i| config.curve_of(i).map(|c| c.at(voltage)))
            .collect();
        let enabled = config.enabled_indices();
        let band: Vec<(f64, f64)> = enabled
            .iter()
            .map(|&i| at[i].as_ref().map_or((0.0, 0.0), |c| c.deadband()))
            .collect();
        Models {
            voltage,
            has_band: band.iter().any(|&(lo, hi)| lo < 0.0 || hi > 0.0),
            base: vec![0.0; enabled.len()],
            at,
            band,
            enabled,
            max_current: config.max_current,
        }
    }

    /// The convex upper bound of each enabled thruster's current (engine columns), if every
    /// one has current data.
    pub fn current_model(&self) -> Option<CurrentModel> {
        let lines = self
            .enabled
            .iter()
            .map(|&i| match &self.at[i] {
                Some(CurveAt::Measured(m)) => Some(m.current_bound(CURRENT_SEGMENTS)),
                _ => None,
            })
            .collect::<Option<Vec<_>>>()?;
        Some(CurrentModel { lines })
    }

    /// Whether a thruster's curve was evaluated outside its measured voltages (clamped).
    pub fn clamped(&self) -> bool {
        self.at
            .iter()
            .any(|c| matches!(c, Some(CurveAt::Measured(m)) if m.clamped()))
    }

    /// Each enabled thruster's (engine column) dead band: the thrusts strictly between which
    /// (0 apart) it gives nothing.
    pub fn bands(&self) -> &[(f64, f64)] {
        &self.band
    }

    /// Zeroes each thrust (engine columns) its thruster does not produce; whether any was.
    #[inline]
    pub fn apply_deadband(&self, f: &mut [f64]) -> bool {
        let mut any = false;
        for (f, &(lo, hi)) in f.iter_mut().zip(&self.band) {
            if *f > lo && *f < hi && *f != 0.0 {
                *f = 0.0;
                any = true;
            }
        }
        any
    }

    /// A drawn by the enabled thrusters at thrust `f` (engine columns; 0 for a thruster
    /// without current data).
    pub fn total_current(&self, f: &[f64]) -> f64 {
        f.iter()
            .zip(&self.enabled)
            .map(|(&f, &i)| {
                self.at[i]
                    .as_ref()
                    .and_then(|c| c.current(f))
                    .unwrap_or(0.0)
            })
            .sum()
    }

    /// The current of each thruster (file order) at `thrust` (file order), into `out`; their
    /// sum. A disabled thruster, or one without current data, draws 0 A here.
    pub fn currents(&self, thrust: &[f64], out: &mut [f64]) -> f64 {
        let mut total = 0.0;
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.at[i]
                .as_ref()
                .and_then(|c| c.current(thrust[i]))
                .unwrap_or(0.0);
            total += *o;
        }
        total
    }

    /// Keeps the total current within the budget: if `f` (engine columns, within their
    /// limits, dead band applied) draws more than `max_current`, it becomes the produced
    /// thrust of `s f` for the largest `s` in [0, 1] found whose current fits. The search
    /// brackets s, `I(lo)` fitting and `I(hi)` not, and only ever returns a fitting `lo`: each
    /// step is the false-position point of the bracket (Illinois: the end kept twice has its
    /// excess halved), a bisection when that does not shrink the bracket by a quarter, and it
    /// stops once `I(lo)` is within 1e-6 of the budget (60 µA of 60 A) or the bracket is below
    /// 1e-12.
    pub fn limit_current(&mut self, f: &mut [f64]) -> bool {
        let budget = self.max_current;
        if budget <= 0.0 {
            return false;
        }
        let fits = |total: f64| total <= budget * (1.0 + CURRENT_TOLERANCE);
        let at_one = self.total_current(f);
        if fits(at_one) {
            return false;
        }
        self.base.copy_from_slice(f);
        // g(s) = I(s) − B: g(lo) ≤ 0 < g(hi). I(0) is the idle current (0 A for the T200).
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        self.scaled(0.0, f);
        let idle = self.total_current(f);
        if !fits(idle) {
            // The budget is below the idle current: zero thrust is the least there is.
            return true;
        }
        let (mut g_lo, mut g_hi) = (idle - budget, at_one - budget);
        let mut kept = 0i8; // +1: hi kept last time, −1: lo kept.
        for _ in 0..60 {
            if hi - lo < 1e-12 || g_lo >= -1e-6 * budget {
                break;
            }
            let width = hi - lo;
            let mut s = lo - g_lo * width / (g_hi - g_lo);
            if !(s > lo && s < hi) || (s - lo).min(hi - s) < 0.25 * width * 1e-3 {
                s = 0.5 * (lo + hi);
            }
            self.scaled(s, f);
            let g = self.total_current(f) - budget;
            if g <= budget * CURRENT_TOLERANCE {
                lo = s;
                g_lo = g;
                if kept == 1 {
                    g_hi *= 0.5;
                }
                kept = 1;
            } else {
                hi = s;
                g_hi = g;
                if kept == -1 {
                    g_lo *= 0.5;
                }
                kept = -1;
            }
            // A bracket that shrank by less than a quarter: bisect once.
            if hi - lo > 0.75 * width {
                let mid = 0.5 * (lo + hi);
                self.scaled(mid, f);
                let g = self.total_current(f) - budget;
                if g <= budget * CURRENT_TOLERANCE {
                    lo = mid;
                    g_lo = g;
                } else {
                    hi = mid;
                    g_hi = g;
                }
                kept = 0;
            }
        }
        self.scaled(lo, f);
        true
    }

    /// `f` = the produced thrust of `s` × the saved base thrust.
    fn scaled(&self, s: f64, f: &mut [f64]) {
        for ((f, &b), &i) in f.iter_mut().zip(&self.base).zip(&self.enabled) {
            let v = s * b;
            *f = match &self.at[i] {
                Some(c) => c.produced(v),
                None => v,
            };
        }
    }
}
