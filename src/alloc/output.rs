//! The output pass of every allocation, whichever engine answered: clamp to the bounds, thrust
//! in file order, the achieved and unallocated wrench, the status and the saturation flags.

use super::status::{Allocation, FallbackReason, Status, ACHIEVED_TOLERANCE, SATURATION_TOLERANCE};
use crate::config::{Config, Method};

/// What the output pass needs of one configuration, made once in [`super::Allocator::new`].
pub struct OutputPass {
    /// Row in the 6-DOF wrench of each configured DOF.
    pub dof_rows: Vec<usize>,
    /// File index of each enabled thruster (the engines' columns).
    pub enabled: Vec<usize>,
    /// Thrust limits of the enabled thrusters.
    pub min: Vec<f64>,
    pub max: Vec<f64>,
    /// Full 6 × k matrix of the enabled thrusters by columns (`[c * 6 + r]`), for the
    /// achieved wrench as six independent accumulations.
    full_enabled: Vec<f64>,
    /// Saturation tolerance of each enabled thruster.
    saturation_tol: Vec<f64>,
}

/// Which engine answered, why, and after how many iterations.
pub struct Answer {
    pub fallback: Option<FallbackReason>,
    pub method_used: Method,
    pub iterations: u32,
}

impl OutputPass {
    /// The limits are those at supply voltage `voltage` (V): see [`Config::limits_at`].
    pub fn new(config: &Config, voltage: f64) -> OutputPass {
        let enabled = config.enabled_indices();
        let full_m = config.full_matrix();
        let full_enabled: Vec<f64> = (0..6 * enabled.len())
            .map(|x| full_m[(x % 6, enabled[x / 6])])
            .collect();
        let limits: Vec<(f64, f64)> = enabled
            .iter()
            .map(|&i| config.limits_at(i, voltage))
            .collect();
        OutputPass {
            dof_rows: config.dofs.iter().map(|d| d.index()).collect(),
            min: limits.iter().map(|l| l.0).collect(),
            max: limits.iter().map(|l| l.1).collect(),
            saturation_tol: limits
                .iter()
                .map(|(lo, hi)| SATURATION_TOLERANCE * (hi - lo))
                .collect(),
            full_enabled,
            enabled,
        }
    }

    /// Publishes the engine's answer `f` (k, clamped here to `[lb, ub]`) for `tau` into `out`:
    /// thrust in file order, saturation flags, T·f, unallocated, status. The common sizes run
    /// with the thruster count known at compile time (unrolled loops, no bounds checks).
    /// Out of line, with its fixed-size variants inlined in it: inlined into the allocator's
    /// run as well, Criterion measured redistribution on saturating 6 × 8 wrenches at 164 ns
    /// against 108 ns (same instructions, give or take 3 %).
    #[inline(never)]
    pub fn publish(
        &self,
        f: &mut [f64],
        tau: &[f64],
        lb: &[f64],
        ub: &[f64],
        answer: Answer,
        out: &mut Allocation,
    ) {
        match (self.dof_rows.len(), f.len()) {
            (3, 4) => self.publish_fixed::<3, 4>(f, tau, lb, ub, answer, out),
            (_, 4) => self.publish_fixed::<0, 4>(f, tau, lb, ub, answer, out),
            (6, 8) => self.publish_fixed::<6, 8>(f, tau, lb, ub, answer, out),
            (_, 8) => self.publish_fixed::<0, 8>(f, tau, lb, ub, answer, out),
            _ => self.publish_any(self.dof_rows.len(), f, tau, lb, ub, answer, out),
        }
    }

    /// K thrusters, and M DOFs when M > 0 (else as many as configured). Always inlined into
    /// [`Self::publish`]: the compiler's own choice varied with unrelated code (3 × 4 `clip`
    /// 510 or 557 instructions per call).
    #[inline(always)]
    fn publish_fixed<const M: usize, const K: usize>(
        &self,
        f: &mut [f64],
        tau: &[f64],
        lb: &[f64],
        ub: &[f64],
        answer: Answer,
        out: &mut Allocation,
    ) {
        let f: &mut [f64; K] = f.try_into().expect("K thrusters");
        let lb: &[f64; K] = lb[..K].try_into().expect("K bounds");
        let ub: &[f64; K] = ub[..K].try_into().expect("K bounds");
        let m = if M > 0 { M } else { self.dof_rows.len() };
        self.publish_any(m, f, tau, lb, ub, answer, out)
    }

    /// `m`: the number of configured DOFs (a constant where [`Self::publish_fixed`] knows it).
    #[inline(always)]
    #[allow(
        clippy::too_many_arguments,
        reason = "the DOF count is passed so that it is a constant after inlining"
    )]
    fn publish_any(
        &self,
        m: usize,
        f: &mut [f64],
        tau: &[f64],
        lb: &[f64],
        ub: &[f64],
        answer: Answer,
        out: &mut Allocation,
    ) {
        let k = f.len();
        let (lb, ub) = (&lb[..k], &ub[..k]);
        let (min, max, tols) = (&self.min[..k], &self.max[..k], &self.saturation_tol[..k]);
        if self.enabled.len() != out.thrust.len() {
            out.thrust.iter_mut().for_each(|x| *x = 0.0);
            out.saturated.iter_mut().for_each(|x| *x = false);
        }
        // NaN → 0, then into [lo, hi] (lo first, as `v.max(lo).min(hi)`); the bounds are not
        // NaN, so the comparisons are single max and min instructions.
        for ((f, &lo), &hi) in f.iter_mut().zip(lb).zip(ub) {
            let v = if f.is_nan() { 0.0 } else { *f };
            let v = if v > lo { v } else { lo };
            *f = if v < hi { v } else { hi };
        }
        let mut achieved = [0.0; 6];
        // Sliced to 6 k entries: with k known, so is the number of columns (no per-column check).
        for (col, &f) in self.full_enabled[..6 * k].chunks_exact(6).zip(f.iter()) {
            let col: &[f64; 6] = col.try_into().expect("6 rows");
            for (a, &t) in achieved.iter_mut().zip(col) {
                *a += t * f;
            }
        }
        out.achieved6 = achieved;
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        let (desired, got, unallocated) = (
            &mut out.desired[..m],
            &mut out.achieved[..m],
            &mut out.unallocated[..m],
        );
        let rows = self.dof_rows[..m].iter().zip(&tau[..m]);
        let outs = desired
            .iter_mut()
            .zip(got.iter_mut())
            .zip(unallocated.iter_mut());
        for ((&row, &tau), ((desired, got), unallocated)) in rows.zip(outs) {
            let achieved = achieved[row];
            *desired = tau;
            *got = achieved;
            *unallocated = tau - achieved;
            // As f64::max: neither is NaN (τ is finite and f within finite bounds).
            let (miss, size) = ((tau - achieved).abs(), tau.abs());
            worst = if miss > worst { miss } else { worst };
            scale = if size > scale { size } else { scale };
        }
        let met = worst <= ACHIEVED_TOLERANCE * (1.0 + scale);
        out.status = match answer.fallback {
            Some(reason) => Status::Fallback { reason },
            None if met => Status::Ok,
            None => Status::Saturated,
        };
        // Thrust in file order and the saturation flags (see `saturated`).
        if k == out.thrust.len() {
            for (t, &f) in out.thrust[..k].iter_mut().zip(f.iter()) {
                *t = f;
            }
            let bounds = lb.iter().zip(ub).zip(tols);
            let limits = min.iter().zip(max);
            let flags = out.saturated[..k].iter_mut().zip(f.iter());
            for ((s, &f), (((&lo, &hi), &tol), (&min, &max))) in flags.zip(bounds.zip(limits)) {
                *s = saturated(f, lo, hi, tol, min, max, met);
            }
        } else {
            for c in 0..k {
                out.thrust[self.enabled[c]] = f[c];
                out.saturated[self.enabled[c]] =
                    saturated(f[c], lb[c], ub[c], tols[c], min[c], max[c], met);
            }
        }
        out.method_used = answer.method_used;
        out.iterations = answer.iterations;
    }
}

/// Whether thrust `f` in `[lo, hi]` is at a bound (within `tol`). A bound of 0 N is the
/// neutral command of a two-way thruster, not a limit, unless it is the thruster's own limit
/// (`min`, `max`: a one-way thruster) and the wrench is not `met`. Short circuits: most
/// thrusters are far from both bounds, which the first comparison of each side tells.
#[inline(always)]
fn saturated(f: f64, lo: f64, hi: f64, tol: f64, min: f64, max: f64, met: bool) -> bool {
    let limit = |bound: f64, own: f64| bound.abs() > tol || (own == 0.0 && !met);
    (f - lo <= tol && limit(lo, min)) || (hi - f <= tol && limit(hi, max))
}
