//! The Walsh-matrix method (eq. 17–23 and appendix A of the paper): the Walsh matrices, and
//! the map `f = ¼ W_fᵀ Q⁻¹ τ` for a configuration matrix that has the Walsh structure, or the
//! reason it has not.

use nalgebra::DMatrix;
use thiserror::Error;

use crate::dof::Dof;

/// Relative tolerance of the Walsh structure test: |tᵢⱼ| equal within this fraction of the row.
pub const WALSH_TOLERANCE: f64 = 1e-9;

/// Why a configuration matrix lacks the Walsh structure. `group` names an independent group of
/// DOF rows and thruster columns, e.g. "the group {surge, sway, yaw} driven by {hfl, hfr, hrl,
/// hrr}".
#[derive(Clone, Debug, Error, PartialEq)]
pub enum WalshError {
    #[error("thruster {thruster} acts on none of the configured DOFs")]
    ActsOnNoDof { thruster: String },
    #[error("{group} has {thrusters} enabled thrusters; the Walsh method needs exactly 4 (or 1 thruster for 1 DOF)")]
    NotFourThrusters { group: String, thrusters: usize },
    #[error("{group} has {dofs} DOFs; 4 thrusters give at most 3 independent Walsh rows")]
    TooManyDofs { group: String, dofs: usize },
    /// `row`: the row's entries, `{:.4}`, comma-separated.
    #[error("row {dof} of {group} is [{row}]: the Walsh method needs entries of equal magnitude (identical, symmetrically placed thrusters)")]
    UnequalMagnitudes {
        dof: Dof,
        group: String,
        row: String,
    },
    /// `signs`: the row's signs, `+` or `-`, comma-separated.
    #[error("row {dof} of {group} has sign pattern [{signs}], which is not an unused non-constant row of the Walsh matrix W4, so T is not row-orthogonal")]
    NotAWalshRow {
        dof: Dof,
        group: String,
        signs: String,
    },
}

/// The Walsh matrix of order `n` (a power of two): Hadamard recursion `H₂ₙ = [[Hₙ, Hₙ], [Hₙ,
/// −Hₙ]]`, `H₁ = [1]`, rows reordered by sequency (number of sign changes), as in the paper's
/// appendix A.
pub fn walsh_matrix(n: usize) -> Vec<Vec<i8>> {
    assert!(
        n.is_power_of_two(),
        "Walsh matrix order must be a power of two"
    );
    let mut h: Vec<Vec<i8>> = vec![vec![1]];
    while h.len() < n {
        let size = h.len();
        let mut next = vec![vec![0i8; 2 * size]; 2 * size];
        for i in 0..size {
            for j in 0..size {
                next[i][j] = h[i][j];
                next[i][j + size] = h[i][j];
                next[i + size][j] = h[i][j];
                next[i + size][j + size] = -h[i][j];
            }
        }
        h = next;
    }
    let sign_changes = |row: &Vec<i8>| row.windows(2).filter(|w| w[0] != w[1]).count();
    h.sort_by_key(sign_changes);
    h
}

/// Builds the Walsh-method map `f = ¼ W_fᵀ Q⁻¹ τ` (eq. 17–23) for T, or says why T lacks the
/// structure. T is split into independent groups (DOF rows and thruster columns that share no
/// entries, like the paper's horizontal and vertical subsystems); each group must be one
/// thruster for one DOF, or exactly 4 thrusters whose rows are `qᵢ · wᵢ`, with wᵢ distinct
/// non-constant rows of W₄ (which makes T row-orthogonal).
pub fn walsh_inverse(
    t: &DMatrix<f64>,
    dofs: &[Dof],
    thruster_names: &[&str],
) -> Result<DMatrix<f64>, WalshError> {
    let (m, k) = t.shape();
    let scale = t.amax().max(f64::MIN_POSITIVE);
    let nz = |i: usize, j: usize| t[(i, j)].abs() > WALSH_TOLERANCE * scale;
    let w4 = walsh_matrix(4);
    let mut p = DMatrix::zeros(k, m);
    // Connected components of the bipartite row/column graph.
    let mut row_group = vec![usize::MAX; m];
    let mut col_group = vec![usize::MAX; k];
    let mut groups = 0;
    for start in 0..m {
        if row_group[start] != usize::MAX {
            continue;
        }
        let mut stack = vec![(true, start)];
        row_group[start] = groups;
        while let Some((is_row, idx)) = stack.pop() {
            if is_row {
                for (j, group) in col_group.iter_mut().enumerate() {
                    if nz(idx, j) && *group == usize::MAX {
                        *group = groups;
                        stack.push((false, j));
                    }
                }
            } else {
                for (i, group) in row_group.iter_mut().enumerate() {
                    if nz(i, idx) && *group == usize::MAX {
                        *group = groups;
                        stack.push((true, i));
                    }
                }
            }
        }
        groups += 1;
    }
    if let Some(j) = col_group.iter().position(|&g| g == usize::MAX) {
        return Err(WalshError::ActsOnNoDof {
            thruster: thruster_names[j].to_string(),
        });
    }
    for g in 0..groups {
        let rows: Vec<usize> = (0..m).filter(|&i| row_group[i] == g).collect();
        let cols: Vec<usize> = (0..k).filter(|&j| col_group[j] == g).collect();
        let row_names: Vec<&str> = rows.iter().map(|&i| dofs[i].name()).collect();
        let col_names: Vec<&str> = cols.iter().map(|&j| thruster_names[j]).collect();
        let what = format!(
            "the group {{{}}} driven by {{{}}}",
            row_names.join(", "),
            col_names.join(", ")
        );
        if cols.is_empty() {
            // A DOF no enabled thruster acts on (after a fault): nothing to allocate to it; the
            // allocator reports it as uncontrollable.
            continue;
        }
        if rows.len() == 1 && cols.len() == 1 {
            p[(cols[0], rows[0])] = 1.0 / t[(rows[0], cols[0])];
            continue;
        }
        if cols.len() != 4 {
            return Err(WalshError::NotFourThrusters {
                group: what,
                thrusters: cols.len(),
            });
        }
        if rows.len() > 3 {
            return Err(WalshError::TooManyDofs {
                group: what,
                dofs: rows.len(),
            });
        }
        let mut used = [false; 4];
        for &i in &rows {
            let q = t[(i, cols[0])].abs();
            let signs: Vec<i8> = cols
                .iter()
                .map(|&j| if t[(i, j)] >= 0.0 { 1 } else { -1 })
                .collect();
            if cols
                .iter()
                .any(|&j| (t[(i, j)].abs() - q).abs() > WALSH_TOLERANCE * q.max(scale))
            {
                let vals: Vec<String> = cols.iter().map(|&j| format!("{:.4}", t[(i, j)])).collect();
                return Err(WalshError::UnequalMagnitudes {
                    dof: dofs[i],
                    group: what,
                    row: vals.join(", "),
                });
            }
            // Match ±(row of W₄); the overall sign goes into qᵢ.
            let found = (1..4).find(|&r| {
                let same = w4[r].iter().zip(&signs).all(|(a, b)| a == b);
                let flipped = w4[r].iter().zip(&signs).all(|(a, b)| *a == -*b);
                !used[r] && (same || flipped)
            });
            let Some(r) = found else {
                return Err(WalshError::NotAWalshRow {
                    dof: dofs[i],
                    group: what,
                    signs: signs
                        .iter()
                        .map(|&x| if x > 0 { "+" } else { "-" })
                        .collect::<Vec<_>>()
                        .join(", "),
                });
            };
            used[r] = true;
            // tᵢⱼ = qᵢ wᵢⱼ with qᵢ = tᵢ₁/wᵢ₁ (signed), so fⱼ += ¼ wᵢⱼ τᵢ / qᵢ.
            let qi = t[(i, cols[0])] / w4[r][0] as f64;
            for (c, &j) in cols.iter().enumerate() {
                p[(j, i)] = 0.25 * w4[r][c] as f64 / qi;
            }
        }
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn as_i8(rows: &[[i8; 8]]) -> Vec<Vec<i8>> {
        rows.iter().map(|r| r.to_vec()).collect()
    }

    #[test]
    fn walsh_matrices_match_the_paper_appendix() {
        assert_eq!(walsh_matrix(2), vec![vec![1, 1], vec![1, -1]]);
        assert_eq!(
            walsh_matrix(4),
            vec![
                vec![1, 1, 1, 1],
                vec![1, 1, -1, -1],
                vec![1, -1, -1, 1],
                vec![1, -1, 1, -1]
            ]
        );
        let w8 = as_i8(&[
            [1, 1, 1, 1, 1, 1, 1, 1],
            [1, 1, 1, 1, -1, -1, -1, -1],
            [1, 1, -1, -1, -1, -1, 1, 1],
            [1, 1, -1, -1, 1, 1, -1, -1],
            [1, -1, -1, 1, 1, -1, -1, 1],
            [1, -1, -1, 1, -1, 1, 1, -1],
            [1, -1, 1, -1, -1, 1, -1, 1],
            [1, -1, 1, -1, 1, -1, 1, -1],
        ]);
        assert_eq!(walsh_matrix(8), w8);
    }

    #[test]
    fn walsh_matrix_is_orthogonal() {
        let w = walsh_matrix(8);
        for a in 0..8 {
            for b in 0..8 {
                let dot: i32 = (0..8).map(|j| (w[a][j] * w[b][j]) as i32).sum();
                assert_eq!(dot, if a == b { 8 } else { 0 });
            }
        }
    }

    #[test]
    fn walsh_inverse_of_a_symmetric_group_by_hand() {
        // Rows qᵢ·wᵢ of W₄ (w₁ = [+ + − −], w₂ = [+ − − +], w₃ = [+ − + −]) with q = [2, ½, 1]:
        // P[j][i] = ¼ wᵢⱼ / qᵢ, and T P = I (the rows are orthogonal with |wᵢ|² = 4).
        let w = [
            [1.0, 1.0, -1.0, -1.0],
            [1.0, -1.0, -1.0, 1.0],
            [1.0, -1.0, 1.0, -1.0],
        ];
        let q = [2.0, 0.5, 1.0];
        let t = DMatrix::from_fn(3, 4, |i, j| q[i] * w[i][j]);
        let p = walsh_inverse(
            &t,
            &[Dof::Surge, Dof::Sway, Dof::Yaw],
            &["a", "b", "c", "d"],
        )
        .expect("the Walsh structure");
        for j in 0..4 {
            for i in 0..3 {
                assert_eq!(p[(j, i)], 0.25 * w[i][j] / q[i]);
            }
        }
        let tp = &t * &p;
        assert!((tp - DMatrix::<f64>::identity(3, 3)).amax() < 1e-15);
    }

    #[test]
    fn walsh_inverse_says_why_the_structure_is_missing() {
        let two = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
        let e = walsh_inverse(&two, &[Dof::Heave], &["a", "b"]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the group {heave} driven by {a, b} has 2 enabled thrusters; the Walsh method needs \
             exactly 4 (or 1 thruster for 1 DOF)"
        );
        let idle = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let e = walsh_inverse(&idle, &[Dof::Heave], &["a", "b"]).unwrap_err();
        assert_eq!(
            e,
            WalshError::ActsOnNoDof {
                thruster: "b".into()
            }
        );
        assert_eq!(
            e.to_string(),
            "thruster b acts on none of the configured DOFs"
        );
    }
}
