//! What the thrusters really do at the supply voltage, applied to every engine's answer: the
//! dead band (a thrust a thruster does not produce is 0 N) and the current budget
//! (`max_current`: the thrust scaled along its direction until the total current fits).
//!
//! Built per voltage ([`Models::new`]): each thruster's curve evaluated there
//! ([`crate::thruster::CurveAt`]). Per call, only the enabled thrusters' columns are touched.

use std::collections::HashMap;
use std::sync::Arc;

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
    /// Per thruster, file order; thrusters of the same curve share one evaluation (one table
    /// in the cache for the budget search, not eight).
    pub at: Vec<Option<Arc<CurveAt>>>,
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
    /// A: the enabled thrusters' current at 0 N.
    idle: f64,
    /// p of the power law I − I(0) ∝ |thrust|^p that the budget search starts from.
    exponent: f64,
}

/// p of I(f) − I(0) ≈ c |f|^p for the enabled thrusters' data at this voltage, from their
/// current at half and at all of each side's limit (the mean over thrusters and sides: 1.6
/// for the T200 at 16 V), within [1, 3]; 1.5 without current data.
fn current_exponent(at: &[Option<Arc<CurveAt>>], enabled: &[usize]) -> f64 {
    let (mut sum, mut count) = (0.0, 0);
    for c in enabled.iter().filter_map(|&i| at[i].as_deref()) {
        let (Some(idle), Some((lo, hi))) = (c.current(0.0), c.limits()) else {
            continue;
        };
        for limit in [lo, hi] {
            let (Some(full), Some(half)) = (c.current(limit), c.current(0.5 * limit)) else {
                continue;
            };
            let p = ((full - idle) / (half - idle)).ln() / std::f64::consts::LN_2;
            if p.is_finite() {
                sum += p.clamp(1.0, 3.0);
                count += 1;
            }
        }
    }
    if count == 0 {
        1.5
    } else {
        sum / count as f64
    }
}

impl Models {
    pub fn new(config: &Config, voltage: f64) -> Models {
        let n = config.thrusters.len();
        let mut shared: HashMap<&str, Arc<CurveAt>> = HashMap::new();
        let at: Vec<Option<Arc<CurveAt>>> = (0..n)
            .map(|i| {
                let name = config.thrusters[i].curve.as_deref()?;
                let curve = config.curve_of(i)?;
                Some(
                    shared
                        .entry(name)
                        .or_insert_with(|| Arc::new(curve.at(voltage)))
                        .clone(),
                )
            })
            .collect();
        let enabled = config.enabled_indices();
        let band: Vec<(f64, f64)> = enabled
            .iter()
            .map(|&i| at[i].as_ref().map_or((0.0, 0.0), |c| c.deadband()))
            .collect();
        let idle = enabled
            .iter()
            .filter_map(|&i| at[i].as_ref().and_then(|c| c.current(0.0)))
            .sum();
        Models {
            exponent: current_exponent(&at, &enabled),
            idle,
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
            .map(|&i| match self.at[i].as_deref() {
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
            .any(|c| matches!(c.as_deref(), Some(CurveAt::Measured(m)) if m.clamped()))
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
    /// thrust of `s f` for the largest `s` in [0, 1] found whose current fits.
    ///
    /// `I(s)`, the data's current along the direction, is piecewise linear on the rows and
    /// noisy (neither Newton's method on its segments nor false position took fewer than ten
    /// evaluations on the T200 sheets), but grows like a power of the thrust: p = 1.6 for the
    /// T200 ([`Models::new`] reads p off the data at the voltage). So the first step is the
    /// power law's answer from the idle current I(0) and I(1),
    /// s = ((B − I(0)) / (I(1) − I(0)))^(1/p), the second Newton's step with the power law's
    /// slope there, and each next one the secant through the last two points, or a bisection
    /// of the bracket when a step falls outside it. It aims 5e-7 of the budget inside it, so
    /// that the points it lands on fit, and keeps the bracket `I(lo)` fitting, `I(hi)` not. It
    /// stops once `I(lo)` is within 1e-6 of the budget (60 µA of 60 A) or the bracket is below
    /// 1e-12, and only ever returns a fitting `lo`: 4.7 evaluations of the currents a call on
    /// saturating BlueROV2 Heavy wrenches at 60 A (I(1) among them), against 10.6 by false
    /// position in `s`.
    pub fn limit_current(&mut self, f: &mut [f64]) -> bool {
        let budget = self.max_current;
        if budget <= 0.0 {
            return false;
        }
        let fits = |total: f64| total <= budget * (1.0 + CURRENT_TOLERANCE);
        self.base.copy_from_slice(f);
        let at_one = self.along(1.0);
        if fits(at_one) {
            return false;
        }
        let idle = self.idle;
        if !fits(idle) {
            // The budget is below the idle current: zero thrust is the least there is.
            self.scaled(0.0, f);
            return true;
        }
        // h(s) = I(s) − B + aim: h(lo) ≤ aim < h(hi). A step that falls outside the bracket,
        // or next to one of its ends, is a bisection instead.
        let aim = 5e-7 * budget;
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        let mut g_lo = idle - budget;
        // The first step: the power law's answer, s = ((B − aim − I(0)) / (I(1) − I(0)))^(1/p);
        // the second, Newton's step with the power law's slope there, p (I(s) − I(0)) / s;
        // then secants through the last two points.
        let p = self.exponent;
        let (mut s1, mut h1) = (1.0_f64, at_one - budget + aim);
        let mut s2 = ((budget - aim - idle) / (at_one - idle)).powf(1.0 / p);
        let mut h2 = f64::NAN;
        for step in 0..60 {
            if hi - lo < 1e-12 || g_lo >= -1e-6 * budget {
                break;
            }
            let width = hi - lo;
            let mut s = if step == 0 {
                s2
            } else if step == 1 {
                let slope = p * (h2 + budget - aim - idle) / s2;
                s2 - h2 / slope
            } else if h2 != h1 {
                s2 - h2 * (s2 - s1) / (h2 - h1)
            } else {
                f64::NAN
            };
            if !(s > lo && s < hi) || (s - lo).min(hi - s) < 1e-6 * width {
                s = 0.5 * (lo + hi);
            }
            let g = self.along(s) - budget;
            if g <= budget * CURRENT_TOLERANCE {
                lo = s;
                g_lo = g;
            } else {
                hi = s;
            }
            if step > 0 {
                (s1, h1) = (s2, h2);
            }
            (s2, h2) = (s, g + aim);
        }
        self.scaled(lo, f);
        true
    }

    /// The data's total current at the produced thrust of `s` × the saved base thrust.
    fn along(&self, s: f64) -> f64 {
        let mut total = 0.0;
        for (&b, &i) in self.base.iter().zip(&self.enabled) {
            if let Some(c) = self.at[i].as_ref().and_then(|c| c.current(s * b)) {
                total += c;
            }
        }
        total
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
