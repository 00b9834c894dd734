//! `deadband: nullspace`: thrusts inside their thrusters' dead bands are moved to zero along
//! the null space of T, the wrench unchanged, where the other thrusters can take it.
//!
//! Given a thrust f (engine columns, within `[lb, ub]`), the thrusters whose thrust lies inside
//! their dead band (and, for the hysteresis, those held at zero on the previous call whose
//! thrust is below [`HYSTERESIS`] × their band's edge) are stopped one at a time, held ones
//! first, then the smallest thrust first. Stopping thruster i (with the set Z stopped before
//! it) gives the wrench it carried, r = Tᵢ fᵢ, to the thrusters still free, F, by the least
//! weighted change: Δ_F = H_F⁻¹ T_Fᵀ (T_F H_F⁻¹ T_Fᵀ)⁻¹ r, so that T f' = T f. The move is
//! taken only if every thrust stays within its bounds and T_F H_F⁻¹ T_Fᵀ is not singular (the
//! free thrusters span the DOFs); otherwise thruster i keeps its thrust (and may still move to
//! take another's part). Stopping one at a time lets, say, two diagonal verticals of four take a
//! small heave that all four could not give. What stays inside a band at the end is reported as
//! the 0 N it gives (as `deadband: ignore`).
//!
//! Built once per configuration; a call does not allocate.

/// A thruster held at zero comes back only when asked for more than this × its band's edge:
/// a thrust hovering at the edge does not make the thruster start and stop each tick.
pub const HYSTERESIS: f64 = 1.5;

/// Pivots below this × the largest diagonal entry count as singular.
const PIVOT: f64 = 1e-10;

pub struct NullspaceDeadband {
    m: usize,
    k: usize,
    /// T, m × k row-major, and 1/H.
    t: Vec<f64>,
    w_inv: Vec<f64>,
    /// Thrusters held at zero by the last call.
    held: Vec<bool>,
    // Work buffers: stopped on this call, and tried without success.
    zero: Vec<bool>,
    tried: Vec<bool>,
    trial: Vec<f64>,
    gram: Vec<f64>,
    rhs: Vec<f64>,
}

impl NullspaceDeadband {
    /// `t`: m × k row-major; `weights`: H's diagonal.
    pub fn new(t: &[f64], m: usize, k: usize, weights: &[f64]) -> NullspaceDeadband {
        NullspaceDeadband {
            m,
            k,
            t: t.to_vec(),
            w_inv: weights.iter().map(|w| 1.0 / w).collect(),
            held: vec![false; k],
            zero: vec![false; k],
            tried: vec![false; k],
            trial: vec![0.0; k],
            gram: vec![0.0; m * m],
            rhs: vec![0.0; m],
        }
    }

    /// Forgets the hysteresis (after zero thrust was commanded).
    pub fn reset(&mut self) {
        self.held.iter_mut().for_each(|h| *h = false);
    }

    /// Moves `f` (k, within `[lb, ub]`) as the module doc says; `band`: each thruster's
    /// `(below, above)`. Whether it moved.
    pub fn apply(&mut self, f: &mut [f64], band: &[(f64, f64)], lb: &[f64], ub: &[f64]) -> bool {
        let k = self.k;
        self.zero.iter_mut().for_each(|z| *z = false);
        self.tried.iter_mut().for_each(|t| *t = false);
        let mut moved = false;
        loop {
            // The next thruster to stop: held at zero last time first, then the smallest
            // thrust inside its band.
            let wants = |i: usize, f: &[f64]| {
                let (lo, hi) = band[i];
                let inside = f[i] != 0.0 && f[i] > lo && f[i] < hi;
                let edge = if f[i] > 0.0 { hi } else { -lo };
                inside || (self.held[i] && f[i] != 0.0 && f[i].abs() < HYSTERESIS * edge)
            };
            let next = (0..k)
                .filter(|&i| !self.zero[i] && !self.tried[i] && wants(i, f))
                .min_by(|&a, &b| {
                    (!self.held[a], f[a].abs())
                        .partial_cmp(&(!self.held[b], f[b].abs()))
                        .unwrap_or(std::cmp::Ordering::Equal)
                });
            let Some(i) = next else { break };
            let (lo, hi) = band[i];
            if f[i].abs() <= 1e-12 * (1.0 + hi - lo) {
                // Rounding, not a thrust: nothing to move.
                f[i] = 0.0;
                self.zero[i] = true;
                continue;
            }
            self.zero[i] = true;
            if self.step(f, lb, ub) {
                f.copy_from_slice(&self.trial);
                moved = true;
            } else {
                self.zero[i] = false;
                self.tried[i] = true;
            }
        }
        // Held next time: the thrusters stopped here, and those left inside their bands
        // (reported as the 0 N they give).
        for i in 0..k {
            let (lo, hi) = band[i];
            self.held[i] = self.zero[i] || (f[i] > lo && f[i] < hi);
        }
        moved
    }

    /// One move of the zero set's wrench onto the others, into `trial`; false if singular or
    /// out of bounds.
    fn step(&mut self, f: &[f64], lb: &[f64], ub: &[f64]) -> bool {
        let (m, k) = (self.m, self.k);
        let t = &self.t;
        // r = Σ_{i∈Z} T_i f_i; G = T_F H_F⁻¹ T_Fᵀ.
        for r in 0..m {
            self.rhs[r] = (0..k)
                .filter(|&i| self.zero[i])
                .map(|i| t[r * k + i] * f[i])
                .sum();
            for c in 0..m {
                self.gram[r * m + c] = (0..k)
                    .filter(|&i| !self.zero[i])
                    .map(|i| t[r * k + i] * self.w_inv[i] * t[c * k + i])
                    .sum();
            }
        }
        if !solve_in_place(&mut self.gram, &mut self.rhs, m) {
            return false;
        }
        // Δ_F = H_F⁻¹ T_Fᵀ y.
        for i in 0..k {
            self.trial[i] = if self.zero[i] {
                0.0
            } else {
                let d: f64 = (0..m).map(|r| t[r * k + i] * self.rhs[r]).sum();
                f[i] + self.w_inv[i] * d
            };
            let v = self.trial[i];
            if !v.is_finite() || v < lb[i] || v > ub[i] {
                return false;
            }
        }
        true
    }
}

/// Solves `a x = b` (n × n, row-major) by Gaussian elimination with partial pivoting,
/// overwriting `b` with x; false if a pivot is below [`PIVOT`] × the largest diagonal entry.
fn solve_in_place(a: &mut [f64], b: &mut [f64], n: usize) -> bool {
    let scale = (0..n).map(|i| a[i * n + i].abs()).fold(0.0, f64::max);
    if !(scale > 0.0) {
        return false;
    }
    for col in 0..n {
        let p = (col..n)
            .max_by(|&x, &y| a[x * n + col].abs().total_cmp(&a[y * n + col].abs()))
            .unwrap_or(col);
        if !(a[p * n + col].abs() > PIVOT * scale) {
            return false;
        }
        if p != col {
            for c in 0..n {
                a.swap(p * n + c, col * n + c);
            }
            b.swap(p, col);
        }
        for r in col + 1..n {
            let factor = a[r * n + col] / a[col * n + col];
            for c in col..n {
                a[r * n + c] -= factor * a[col * n + c];
            }
            b[r] -= factor * b[col];
        }
    }
    for col in (0..n).rev() {
        let s: f64 = (col + 1..n).map(|c| a[col * n + c] * b[c]).sum();
        b[col] = (b[col] - s) / a[col * n + col];
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three thrusters on one DOF, unit weights: 0.3 N on the first is inside its band
    /// (±0.5 N); moving it to zero gives 0.15 N more to each other one.
    #[test]
    fn a_thrust_inside_its_band_moves_to_the_others_and_the_wrench_stays() {
        let mut d = NullspaceDeadband::new(&[1.0, 1.0, 1.0], 1, 3, &[1.0; 3]);
        let band = [(-0.5, 0.5); 3];
        let (lb, ub) = ([-10.0; 3], [10.0; 3]);
        let mut f = [0.3, 2.0, 3.0];
        assert!(d.apply(&mut f, &band, &lb, &ub));
        assert_eq!(f[0], 0.0);
        assert!(
            (f[1] - 2.15).abs() < 1e-12 && (f[2] - 3.15).abs() < 1e-12,
            "{f:?}"
        );
        assert!((f.iter().sum::<f64>() - 5.3).abs() < 1e-12);
    }

    #[test]
    fn a_thruster_held_at_zero_stays_there_until_asked_for_more_than_the_hysteresis() {
        let mut d = NullspaceDeadband::new(&[1.0, 1.0], 1, 2, &[1.0; 2]);
        let band = [(-0.5, 0.5); 2];
        let (lb, ub) = ([-10.0; 2], [10.0; 2]);
        let mut f = [0.4, 5.0];
        assert!(d.apply(&mut f, &band, &lb, &ub));
        assert_eq!(f, [0.0, 5.4]);
        // Next tick it is asked for 0.6 N: outside the band, but under 1.5 × 0.5 N: held.
        let mut f = [0.6, 5.0];
        assert!(d.apply(&mut f, &band, &lb, &ub));
        assert_eq!(f, [0.0, 5.6]);
        // 0.8 N is above 0.75 N: it runs again.
        let mut f = [0.8, 5.0];
        assert!(!d.apply(&mut f, &band, &lb, &ub));
        assert_eq!(f, [0.8, 5.0]);
    }

    #[test]
    fn no_move_when_the_others_cannot_take_the_wrench_within_their_bounds() {
        // One DOF, two thrusters: moving 0.4 N onto the second would put it at 10.4 N > 10 N.
        let mut d = NullspaceDeadband::new(&[1.0, 1.0], 1, 2, &[1.0; 2]);
        let mut f = [0.4, 10.0];
        assert!(!d.apply(&mut f, &[(-0.5, 0.5); 2], &[-10.0; 2], &[10.0; 2]));
        assert_eq!(f, [0.4, 10.0]);
        // Two DOFs, the second only the first thruster's: the other cannot take it (singular).
        let mut d = NullspaceDeadband::new(&[1.0, 1.0, 1.0, 0.0], 2, 2, &[1.0; 2]);
        let mut f = [0.4, 3.0];
        assert!(!d.apply(&mut f, &[(-0.5, 0.5); 2], &[-10.0; 2], &[10.0; 2]));
        assert_eq!(f, [0.4, 3.0]);
    }
}
