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
    let lb: Vec<f64> = enabled
        .iter()
        .map(|&i| config.thrusters[i].min_thrust)
        .collect();
    let ub: Vec<f64> = enabled
        .iter()
        .map(|&i| config.thrusters[i].max_thrust)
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
