//! The attainable range of each DOF alone, for `thrust_allocator inspect` (and the benchmark's
//! wrenches): per DOF two LPs solved with Clarabel.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus};

use super::sparse::{bounded_thrust_b, bounded_thrust_cones, bounded_thrust_rows, csc};
use super::status::status_text;
use crate::config::Config;
use crate::dof::Dof;

/// Maximum and minimum of one DOF alone (the others held at 0) within the thrust limits: two
/// LPs `max ±t  s.t.  T f = t eᵢ,  f_min ≤ f ≤ f_max`, solved with Clarabel. One
/// `(dof, max, min)` per configured DOF, in `dofs` order.
pub fn attainable_range(config: &Config) -> Result<Vec<(Dof, f64, f64)>, String> {
    let t = config.allocation_matrix();
    let (m, k) = t.shape();
    let t_rows: Vec<f64> = (0..m * k).map(|x| t[(x / k, x % k)]).collect();
    let enabled = config.enabled_indices();
    // The limits at the supply voltage (a measured curve's there, narrowed by the params).
    let lb: Vec<f64> = enabled
        .iter()
        .map(|&i| config.limits_at(i, config.supply_voltage).0)
        .collect();
    let ub: Vec<f64> = enabled
        .iter()
        .map(|&i| config.limits_at(i, config.supply_voltage).1)
        .collect();
    // x = [f; t]; rows: T f − eᵢ t = 0 (m), f ≤ ub (k), −f ≤ −lb (k).
    let mut b = vec![0.0; m + 2 * k];
    bounded_thrust_b(&mut b, &vec![0.0; m], &lb, &ub);
    let thrust_rows = bounded_thrust_rows(&t_rows, m, k);
    let cones = bounded_thrust_cones(m, k);
    let mut ranges = Vec::with_capacity(m);
    for (row, dof) in config.dofs.iter().enumerate() {
        let mut entries = thrust_rows.clone();
        entries.push((row, k, -1.0));
        let a = csc(m + 2 * k, k + 1, entries);
        let mut extremes = [0.0; 2];
        for (slot, sign) in [1.0, -1.0].into_iter().enumerate() {
            let mut q = vec![0.0; k + 1];
            q[k] = -sign;
            let p = CscMatrix::zeros((k + 1, k + 1));
            let settings = DefaultSettingsBuilder::default()
                .verbose(false)
                .build()
                .map_err(|e| e.to_string())?;
            let mut solver =
                DefaultSolver::new(&p, &q, &a, &b, &cones, settings).map_err(|e| e.to_string())?;
            solver.solve();
            extremes[slot] = match solver.solution.status {
                SolverStatus::Solved | SolverStatus::AlmostSolved => solver.solution.x[k],
                other => {
                    return Err(format!(
                        "attainable range of {dof}: clarabel ended with status {}",
                        status_text(other)
                    ))
                }
            };
        }
        ranges.push((*dof, extremes[0], extremes[1]));
    }
    Ok(ranges)
}

/// Why a 2-D slice of the attainable set could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SliceError {
    /// An axis or a held DOF is not one of the configuration's DOFs.
    #[error("{dof} is not controlled by this vehicle file (dofs: {controlled})")]
    NotControlled { dof: Dof, controlled: String },
    /// Both axes name the same DOF.
    #[error("both axes are {0}; pick two different DOFs")]
    SameAxes(Dof),
    /// No thrust within the limits gives the held DOFs their values.
    #[error("the slice is empty: no thrust within the limits holds {held}")]
    Empty { held: String },
    /// Clarabel did not solve one of the support LPs.
    #[error("attainable slice: clarabel ended with status {0}")]
    Solver(&'static str),
    /// The refinement did not close within its LP budget.
    #[error("attainable slice: the polygon did not close within {0} LPs")]
    Budget(usize),
}

/// A 2-D slice of the attainable wrench set `{T f : f_min ≤ f ≤ f_max}` (enabled thrusters;
/// a disabled one gives 0): the wrenches whose DOFs other than `x` and `y` take the `held`
/// values. It is a convex polygon; `vertices` go counter-clockwise in the (x, y) plane, with
/// no repeated or collinear vertex (1 vertex: a point, 2: a segment).
#[derive(Debug, Clone, PartialEq)]
pub struct Slice {
    pub x: Dof,
    pub y: Dof,
    /// Every configured DOF other than x and y, with its value (N or N·m).
    pub held: Vec<(Dof, f64)>,
    pub vertices: Vec<[f64; 2]>,
    /// Support LPs solved.
    pub lps: usize,
}

/// Directions of the first support LPs (evenly spaced); the refinement adds the rest.
const FIRST_DIRECTIONS: usize = 16;
/// At most this many LPs per slice (a polygon from 8 thrusters has far fewer vertices).
const LP_BUDGET: usize = 4096;
/// A support point further than this × the polygon's size beyond an edge is a new vertex;
/// closer, the edge is a true edge (Clarabel solves to ~1e-9 relative).
const EDGE_TOLERANCE: f64 = 1e-7;
/// A thrust within this × (max − min) of a limit is put on it when a vertex is polished.
const SNAP_TOLERANCE: f64 = 1e-6;

/// The exact slice, from its vertices: support LPs `max d·(T_x f, T_y f)  s.t.  T_h f = held,
/// f_min ≤ f ≤ f_max` (Clarabel). Starting from `FIRST_DIRECTIONS` directions, each edge
/// between two consecutive support points is tested with an LP along its outward normal: a
/// point beyond the edge is a vertex between them, none means the edge is an edge of the
/// slice. Each support point is then polished onto the thrust limits it touches (the free
/// thrusts re-solved from the held rows by least squares), so vertices are exact to rounding.
///
/// `held` gives values for DOFs other than x and y; configured DOFs it leaves out are held at 0.
pub fn attainable_slice(
    config: &Config,
    x: Dof,
    y: Dof,
    held: &[(Dof, f64)],
) -> Result<Slice, SliceError> {
    let controlled = || {
        config
            .dofs
            .iter()
            .map(|d| d.name())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let row_of = |dof: Dof| {
        config
            .dofs
            .iter()
            .position(|&d| d == dof)
            .ok_or(SliceError::NotControlled {
                dof,
                controlled: controlled(),
            })
    };
    let (rx, ry) = (row_of(x)?, row_of(y)?);
    if x == y {
        return Err(SliceError::SameAxes(x));
    }
    for &(d, _) in held {
        row_of(d)?;
    }
    let held: Vec<(Dof, f64)> = config
        .dofs
        .iter()
        .filter(|&&d| d != x && d != y)
        .map(|&d| {
            let v = held.iter().find(|(h, _)| *h == d).map_or(0.0, |(_, v)| *v);
            (d, v)
        })
        .collect();
    let held_rows: Vec<usize> = held
        .iter()
        .map(|&(d, _)| row_of(d))
        .collect::<Result<_, _>>()?;

    let t = config.allocation_matrix();
    let k = t.ncols();
    let enabled = config.enabled_indices();
    // The limits at the supply voltage (a measured curve's there, narrowed by the params).
    let lb: Vec<f64> = enabled
        .iter()
        .map(|&i| config.limits_at(i, config.supply_voltage).0)
        .collect();
    let ub: Vec<f64> = enabled
        .iter()
        .map(|&i| config.limits_at(i, config.supply_voltage).1)
        .collect();
    let h = held_rows.len();
    let th: Vec<f64> = held_rows
        .iter()
        .flat_map(|&r| (0..k).map(move |j| (r, j)))
        .map(|(r, j)| t[(r, j)])
        .collect();
    let tx: Vec<f64> = (0..k).map(|j| t[(rx, j)]).collect();
    let ty: Vec<f64> = (0..k).map(|j| t[(ry, j)]).collect();
    let held_values: Vec<f64> = held.iter().map(|&(_, v)| v).collect();
    let mut problem = SupportProblem {
        a: csc(h + 2 * k, k, bounded_thrust_rows(&th, h, k)),
        b: {
            let mut b = vec![0.0; h + 2 * k];
            bounded_thrust_b(&mut b, &held_values, &lb, &ub);
            b
        },
        th: nalgebra::DMatrix::from_row_slice(h, k, &th),
        held: held_values,
        tx,
        ty,
        lb,
        ub,
        lps: 0,
    };
    let held_text = || {
        held.iter()
            .map(|(d, v)| format!("{d}={v} {}", d.unit()))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut points: Vec<[f64; 2]> = Vec::new();
    for i in 0..FIRST_DIRECTIONS {
        let angle = std::f64::consts::TAU * i as f64 / FIRST_DIRECTIONS as f64;
        let p = match problem.support([angle.cos(), angle.sin()]) {
            Err(SupportFailure::Infeasible) => return Err(SliceError::Empty { held: held_text() }),
            Err(SupportFailure::Status(s)) => return Err(SliceError::Solver(s)),
            Ok(p) => p,
        };
        points.push(p);
    }
    let size = points
        .iter()
        .flat_map(|p| points.iter().map(move |q| (p[0] - q[0]).hypot(p[1] - q[1])))
        .fold(0.0, f64::max);
    let tol = EDGE_TOLERANCE * size.max(f64::MIN_POSITIVE);
    dedup_cyclic(&mut points, tol);
    let mut i = 0;
    while points.len() >= 2 && i < points.len() {
        let p = points[i];
        let q = points[(i + 1) % points.len()];
        let e = [q[0] - p[0], q[1] - p[1]];
        let len = e[0].hypot(e[1]);
        // Outward normal of edge p → q of a counter-clockwise polygon.
        let n = [e[1] / len, -e[0] / len];
        if problem.lps >= LP_BUDGET {
            return Err(SliceError::Budget(LP_BUDGET));
        }
        let r = problem.support(n).map_err(|f| match f {
            SupportFailure::Infeasible => SliceError::Empty { held: held_text() },
            SupportFailure::Status(s) => SliceError::Solver(s),
        })?;
        let beyond = n[0] * (r[0] - p[0]) + n[1] * (r[1] - p[1]);
        let dist = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
        let new = dist(r, p) > tol && dist(r, q) > tol;
        if beyond > tol && new {
            points.insert(i + 1, r);
        } else {
            i += 1;
        }
    }
    drop_collinear(&mut points, tol);
    Ok(Slice {
        x,
        y,
        held,
        vertices: points,
        lps: problem.lps,
    })
}

enum SupportFailure {
    Infeasible,
    Status(&'static str),
}

/// The support LP of a slice: `min −(d_x T_x + d_y T_y) f  s.t.  T_h f = held, lb ≤ f ≤ ub`.
struct SupportProblem {
    a: CscMatrix<f64>,
    b: Vec<f64>,
    th: nalgebra::DMatrix<f64>,
    held: Vec<f64>,
    tx: Vec<f64>,
    ty: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
    lps: usize,
}

impl SupportProblem {
    /// The point of the slice furthest along `d`, polished onto the limits it touches.
    fn support(&mut self, d: [f64; 2]) -> Result<[f64; 2], SupportFailure> {
        let k = self.tx.len();
        let c: Vec<f64> = (0..k)
            .map(|j| d[0] * self.tx[j] + d[1] * self.ty[j])
            .collect();
        let q: Vec<f64> = c.iter().map(|v| -v).collect();
        let p = CscMatrix::zeros((k, k));
        let h = self.held.len();
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-10)
            .tol_gap_rel(1e-10)
            .tol_feas(1e-10)
            .build()
            .map_err(|_| SupportFailure::Status("invalid settings"))?;
        let cones = bounded_thrust_cones(h, k);
        let mut solver = DefaultSolver::new(&p, &q, &self.a, &self.b, &cones, settings)
            .map_err(|_| SupportFailure::Status("invalid problem data"))?;
        solver.solve();
        self.lps += 1;
        let f = match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => solver.solution.x.clone(),
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                return Err(SupportFailure::Infeasible)
            }
            other => return Err(SupportFailure::Status(status_text(other))),
        };
        let f = self.polish(&f, &c).unwrap_or(f);
        let dot = |row: &[f64]| row.iter().zip(&f).map(|(a, b)| a * b).sum::<f64>();
        Ok([dot(&self.tx), dot(&self.ty)])
    }

    /// `f` with the thrusts near a limit put on it and the others moved (least change) so the
    /// held rows hold exactly again; `None` when that leaves the limits, breaks the held rows
    /// or lowers the objective `c·f` (then the solver's point stands).
    fn polish(&self, f: &[f64], c: &[f64]) -> Option<Vec<f64>> {
        let k = f.len();
        let mut g = f.to_vec();
        let mut free = Vec::new();
        for (j, gj) in g.iter_mut().enumerate() {
            let (lo, hi) = (self.lb[j], self.ub[j]);
            let snap = SNAP_TOLERANCE * (hi - lo).max(f64::MIN_POSITIVE);
            if (*gj - hi).abs() <= snap {
                *gj = hi;
            } else if (*gj - lo).abs() <= snap {
                *gj = lo;
            } else {
                free.push(j);
            }
        }
        let h = self.held.len();
        if h > 0 {
            let residual = nalgebra::DVector::from_iterator(
                h,
                (0..h).map(|r| self.held[r] - (0..k).map(|j| self.th[(r, j)] * g[j]).sum::<f64>()),
            );
            if !free.is_empty() {
                let a = nalgebra::DMatrix::from_fn(h, free.len(), |r, c| self.th[(r, free[c])]);
                let step = a.svd(true, true).solve(&residual, 1e-12).ok()?;
                for (c, &j) in free.iter().enumerate() {
                    g[j] += step[c];
                }
            }
            let scale = self.held.iter().fold(1.0, |m: f64, v| m.max(v.abs()));
            for r in 0..h {
                let v: f64 = (0..k).map(|j| self.th[(r, j)] * g[j]).sum();
                if (v - self.held[r]).abs() > 1e-9 * scale {
                    return None;
                }
            }
        }
        let inside = (0..k).all(|j| g[j] >= self.lb[j] && g[j] <= self.ub[j]);
        let value = |x: &[f64]| c.iter().zip(x).map(|(a, b)| a * b).sum::<f64>();
        let scale = c
            .iter()
            .zip(&self.ub)
            .zip(&self.lb)
            .map(|((a, u), l)| a.abs() * u.abs().max(l.abs()))
            .sum::<f64>();
        (inside && value(&g) >= value(f) - 1e-9 * scale.max(1.0)).then_some(g)
    }
}

/// Removes consecutive points (cyclically) closer than `tol` to each other.
fn dedup_cyclic(points: &mut Vec<[f64; 2]>, tol: f64) {
    let mut out: Vec<[f64; 2]> = Vec::with_capacity(points.len());
    for &p in points.iter() {
        if out
            .last()
            .is_none_or(|q| (p[0] - q[0]).hypot(p[1] - q[1]) > tol)
        {
            out.push(p);
        }
    }
    while out.len() > 1 {
        let (a, b) = (out[0], out[out.len() - 1]);
        if (a[0] - b[0]).hypot(a[1] - b[1]) > tol {
            break;
        }
        out.pop();
    }
    *points = out;
}

/// Removes vertices that lie on the segment between their neighbours (within `tol`).
fn drop_collinear(points: &mut Vec<[f64; 2]>, tol: f64) {
    let mut changed = true;
    while changed && points.len() > 2 {
        changed = false;
        let n = points.len();
        for i in 0..n {
            let (a, p, b) = (points[(i + n - 1) % n], points[i], points[(i + 1) % n]);
            let ab = [b[0] - a[0], b[1] - a[1]];
            let len = ab[0].hypot(ab[1]);
            // Distance of p from the line a–b.
            let off = if len > 0.0 {
                (ab[0] * (p[1] - a[1]) - ab[1] * (p[0] - a[0])).abs() / len
            } else {
                0.0
            };
            if off <= tol {
                points.remove(i);
                changed = true;
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Planar vehicle (surge, sway, yaw), thrust limits ±10 N: t1 at y = +1 m and t2 at
    /// y = −1 m push along x, t3 at the origin along y, and t4 at y = +2 m along x, disabled
    /// unless `t4_enabled`. Column of t1: u = x, r × u = (0, 1, 0) × (1, 0, 0) = (0, 0, −1),
    /// so surge = f1 + f2 (+ f4), yaw = f2 − f1 (− 2 f4), sway = f3.
    fn planar(t4_enabled: bool) -> Config {
        let text = format!(
            "/**:\n  ros__parameters:\n    dofs: [surge, sway, yaw]\n    thruster_names: [t1, t2, t3, t4]\n    thrusters:\n      t1: {{position: [0.0, 1.0, 0.0], direction: [1.0, 0.0, 0.0], min_thrust: -10.0, max_thrust: 10.0}}\n      t2: {{position: [0.0, -1.0, 0.0], direction: [1.0, 0.0, 0.0], min_thrust: -10.0, max_thrust: 10.0}}\n      t3: {{position: [0.0, 0.0, 0.0], direction: [0.0, 1.0, 0.0], min_thrust: -10.0, max_thrust: 10.0}}\n      t4: {{position: [0.0, 2.0, 0.0], direction: [1.0, 0.0, 0.0], min_thrust: -10.0, max_thrust: 10.0, enabled: {t4_enabled}}}\n"
        );
        let map = crate::params::parse_params_yaml(&text, "thrust_allocator", "/").unwrap();
        Config::from_params(&map).unwrap()
    }

    fn close(a: &[[f64; 2]], b: &[[f64; 2]]) -> bool {
        a.len() == b.len()
            && (0..a.len()).any(|shift| {
                (0..a.len()).all(|i| {
                    let (p, q) = (a[(i + shift) % a.len()], b[i]);
                    (p[0] - q[0]).abs() < 1e-9 && (p[1] - q[1]).abs() < 1e-9
                })
            })
    }

    #[test]
    fn the_surge_yaw_slice_of_two_side_thrusters_is_the_diamond_of_their_box() {
        // (surge, yaw) = (f1 + f2, f2 − f1) over the square |f1|, |f2| ≤ 10: the square's
        // corners map to (20, 0), (0, 20), (−20, 0), (0, −20); sway = f3 = 0 is held.
        let s = attainable_slice(&planar(false), Dof::Surge, Dof::Yaw, &[]).unwrap();
        assert_eq!(s.held, vec![(Dof::Sway, 0.0)]);
        let want = [[20.0, 0.0], [0.0, 20.0], [-20.0, 0.0], [0.0, -20.0]];
        assert!(close(&s.vertices, &want), "{:?}", s.vertices);
    }

    #[test]
    fn the_surge_sway_slice_with_yaw_held_is_a_box() {
        // yaw = f2 − f1 = 4 and surge = f1 + f2: f1 = (surge − 4)/2, f2 = (surge + 4)/2, both
        // within ±10, so surge ∈ [−16, 16]; sway = f3 ∈ [−10, 10]. Listed counter-clockwise.
        let s =
            attainable_slice(&planar(false), Dof::Surge, Dof::Sway, &[(Dof::Yaw, 4.0)]).unwrap();
        let want = [[16.0, -10.0], [16.0, 10.0], [-16.0, 10.0], [-16.0, -10.0]];
        assert!(close(&s.vertices, &want), "{:?}", s.vertices);
    }

    #[test]
    fn a_disabled_thruster_gives_zero_and_an_enabled_one_widens_the_slice() {
        // Disabled, t4 leaves the diamond of the first test. Enabled, it adds f4 (1, −2),
        // |f4| ≤ 10: the diamond's corners ± (10, −20) are (30, −20), (10, 0), (−10, −20),
        // (10, −40) and (10, 20), (−10, 40), (−30, 20), (−10, 0); their hull is a hexagon
        // (the two (±10, 0) are inside), counter-clockwise from (30, −20).
        let s = attainable_slice(&planar(true), Dof::Surge, Dof::Yaw, &[]).unwrap();
        let hexagon = [
            [30.0, -20.0],
            [10.0, 20.0],
            [-10.0, 40.0],
            [-30.0, 20.0],
            [-10.0, -20.0],
            [10.0, -40.0],
        ];
        assert!(close(&s.vertices, &hexagon), "{:?}", s.vertices);
    }

    #[test]
    fn held_values_beyond_the_limits_give_an_empty_slice_and_bad_dofs_are_named() {
        let c = planar(false);
        let e = attainable_slice(&c, Dof::Surge, Dof::Yaw, &[(Dof::Sway, 15.0)]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the slice is empty: no thrust within the limits holds sway=15 N"
        );
        let e = attainable_slice(&c, Dof::Surge, Dof::Heave, &[]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "heave is not controlled by this vehicle file (dofs: surge, sway, yaw)"
        );
        let e = attainable_slice(&c, Dof::Yaw, Dof::Yaw, &[]).unwrap_err();
        assert_eq!(e, SliceError::SameAxes(Dof::Yaw));
    }
}
