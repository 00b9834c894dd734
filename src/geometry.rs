//! Thruster geometry → configuration matrix T (pure, no allocator logic).
//!
//! Column i of the full 6-DOF matrix is `[uᵢ; rᵢ × uᵢ]`: the force of one newton of thrust along
//! the unit axis uᵢ and its moment about the centre of gravity, rᵢ being the thruster position.
//! The allocation matrix keeps the rows of the configured DOFs and the columns of the enabled
//! thrusters.

use nalgebra::DMatrix;

use crate::dof::Dof;

/// Relative threshold (× the largest singular value) under which a singular value counts as
/// zero when the rank is computed.
pub const RANK_TOLERANCE: f64 = 1e-9;

/// A DOF counts as uncontrollable when this fraction (squared) of its unit vector lies outside
/// the range of T.
pub const UNCONTROLLABLE_TOLERANCE: f64 = 1e-6;

/// `[u; r × u]` for position `r` (m) and direction `u` (normalised here).
pub fn column(r: [f64; 3], u: [f64; 3]) -> [f64; 6] {
    let n = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
    let u = [u[0] / n, u[1] / n, u[2] / n];
    [
        u[0],
        u[1],
        u[2],
        r[1] * u[2] - r[2] * u[1],
        r[2] * u[0] - r[0] * u[2],
        r[0] * u[1] - r[1] * u[0],
    ]
}

/// How a thruster's column of T is given.
#[derive(Clone, Debug, PartialEq)]
pub enum Mounting {
    /// Position (m) and direction in the body frame, as given; [`Mounting::column`] normalises
    /// the direction (so a round trip through parameters is exact).
    Vector {
        position: [f64; 3],
        direction: [f64; 3],
    },
    /// The paper's planar form: thrust axis at `alpha_deg` from x, thruster at `distance` m
    /// from the centre of gravity along the line at `phi_deg` from x, at height `z`.
    /// Equivalent to position `[d cos φ, d sin φ, z]` and direction `[cos α, sin α, 0]`, so the
    /// yaw row is `d sin(α − φ)` (angles about +z, counter-clockwise seen from +z).
    Planar {
        alpha_deg: f64,
        distance: f64,
        phi_deg: f64,
        z: f64,
    },
    /// The column of T itself, `[Fx, Fy, Fz, Mx, My, Mz]` per newton.
    Effectiveness([f64; 6]),
}

impl Mounting {
    /// The 6-DOF column `[u; r × u]` (or the given effectiveness).
    pub fn column(&self) -> [f64; 6] {
        match self {
            Mounting::Vector {
                position,
                direction,
            } => column(*position, *direction),
            Mounting::Planar {
                alpha_deg,
                distance,
                phi_deg,
                z,
            } => {
                let (a, p) = (alpha_deg.to_radians(), phi_deg.to_radians());
                column(
                    [distance * p.cos(), distance * p.sin(), *z],
                    [a.cos(), a.sin(), 0.0],
                )
            }
            Mounting::Effectiveness(c) => *c,
        }
    }
}

/// The full 6 × n matrix (all thrusters, enabled or not), wrench rows in [`Dof::ALL`] order.
pub fn full_matrix(mountings: &[Mounting]) -> DMatrix<f64> {
    let mut t = DMatrix::zeros(6, mountings.len());
    for (j, mounting) in mountings.iter().enumerate() {
        for (i, v) in mounting.column().iter().enumerate() {
            t[(i, j)] = *v;
        }
    }
    t
}

/// The allocation matrix: the rows of `dofs` × the columns of the thrusters whose `enabled`
/// entry is true (one entry per mounting).
pub fn allocation_matrix(mountings: &[Mounting], dofs: &[Dof], enabled: &[bool]) -> DMatrix<f64> {
    let full = full_matrix(mountings);
    let cols: Vec<usize> = (0..mountings.len()).filter(|&j| enabled[j]).collect();
    DMatrix::from_fn(dofs.len(), cols.len(), |i, j| {
        full[(dofs[i].index(), cols[j])]
    })
}

/// Rank, singular values and which DOFs the enabled thrusters cannot produce.
#[derive(Clone, Debug, PartialEq)]
pub struct Controllability {
    pub rank: usize,
    /// Descending.
    pub singular_values: Vec<f64>,
    /// σ_max / σ_min over the m singular values (∞ when rank-deficient).
    pub condition_number: f64,
    /// DOFs whose direction is not in the range of T.
    pub uncontrollable: Vec<Dof>,
}

/// Analyses an m × k matrix whose rows are `dofs`.
pub fn analyse(t: &DMatrix<f64>, dofs: &[Dof]) -> Controllability {
    let m = t.nrows();
    if t.ncols() == 0 {
        return Controllability {
            rank: 0,
            singular_values: vec![0.0; m],
            condition_number: f64::INFINITY,
            uncontrollable: dofs.to_vec(),
        };
    }
    // SVD of [T 0] (m zero columns appended), so that U is complete (m × m) even when T has
    // fewer columns than rows; the zero columns change no singular value. Singular values are
    // accurate to ~eps·σ_max, so a rank-deficient T shows zeros near 1e-16, not the 1e-8 that
    // the eigenvalues of T Tᵀ would give.
    let k = t.ncols();
    let padded = DMatrix::from_fn(m, k + m, |i, j| if j < k { t[(i, j)] } else { 0.0 });
    let svd = padded.svd(true, false);
    let mut pairs: Vec<(f64, usize)> = svd
        .singular_values
        .iter()
        .enumerate()
        .map(|(i, &s)| (s, i))
        .collect();
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let sigma: Vec<f64> = pairs.iter().map(|p| p.0).take(m).collect();
    let smax = sigma.first().copied().unwrap_or(0.0);
    let tol = RANK_TOLERANCE * smax.max(f64::MIN_POSITIVE);
    let rank = sigma.iter().filter(|&&s| s > tol).count();
    // A DOF e_d is controllable iff it lies in range(T) = span of the left singular vectors with
    // σ > tol, i.e. iff its component in the left null space vanishes.
    let mut uncontrollable = Vec::new();
    if let Some(u) = svd.u.as_ref() {
        for (row, dof) in dofs.iter().enumerate() {
            let mut null_part = 0.0;
            for &(s, idx) in pairs.iter().take(m) {
                if s <= tol {
                    let v = u[(row, idx)];
                    null_part += v * v;
                }
            }
            if null_part > UNCONTROLLABLE_TOLERANCE {
                uncontrollable.push(*dof);
            }
        }
    }
    let condition_number = match sigma.last() {
        Some(&smin) if rank == m && smin > 0.0 => smax / smin,
        _ => f64::INFINITY,
    };
    Controllability {
        rank,
        singular_values: sigma,
        condition_number,
        uncontrollable,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_is_direction_and_moment() {
        // r = (1, 2, 0), u = (0, 0, 1): r × u = (2·1 − 0, 0 − 1·1, 0) = (2, −1, 0).
        let c = column([1.0, 2.0, 0.0], [0.0, 0.0, 2.0]);
        assert_eq!(c, [0.0, 0.0, 1.0, 2.0, -1.0, 0.0]);
    }

    #[test]
    fn rank_deficient_matrix_names_the_missing_dof() {
        // Two thrusters both along x: surge is reachable, sway is not.
        let t = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 0.0, 0.0]);
        let c = analyse(&t, &[Dof::Surge, Dof::Sway]);
        assert_eq!(c.rank, 1);
        assert_eq!(c.uncontrollable, vec![Dof::Sway]);
        assert!(c.condition_number.is_infinite());
    }
}
