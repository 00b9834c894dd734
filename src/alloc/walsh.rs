//! The Walsh-matrix method (eq. 17–23 and appendix A of the paper), generalised: the Walsh
//! matrices, and the map `f = (1/n) W_Sᵀ Q⁻¹ τ` for a configuration matrix whose independent
//! groups have the Walsh structure, or the reason it has not.
//!
//! A group of n = 1, 2, 4 or 8 thrusters has the structure when its r DOF rows are
//! `tᵢ = qᵢ wᵢ`, with w₁ … w_r r *distinct* rows of Wₙ (the constant row included) read in some
//! order of the group's thrusters. The rows of Wₙ are orthogonal with `Wₙ Wₙᵀ = n I`, so
//! `T_g T_gᵀ = n Q²` and `T_g⁺ = T_gᵀ (T_g T_gᵀ)⁻¹ = (1/n) W_Sᵀ Q⁻¹`: the minimum-norm solution,
//! exactly. The paper's layout is the case n = 4 with the constant row unused.

use nalgebra::DMatrix;
use thiserror::Error;

use crate::dof::Dof;

/// Relative tolerance of the Walsh structure test: |tᵢⱼ| equal within this fraction of the row.
pub const WALSH_TOLERANCE: f64 = 1e-9;

/// Relative tolerance of the equal-weight test within a group.
pub const WEIGHT_TOLERANCE: f64 = 1e-12;

/// Group sizes the method accepts: the orders of the Walsh matrices it uses.
pub const GROUP_SIZES: [usize; 4] = [1, 2, 4, 8];

/// Why a configuration matrix lacks the Walsh structure. `group` names an independent group of
/// DOF rows and thruster columns, e.g. "the group {surge, sway, yaw} driven by {hfl, hfr, hrl,
/// hrr}".
#[derive(Clone, Debug, Error, PartialEq)]
pub enum WalshError {
    #[error("thruster {thruster} acts on none of the configured DOFs")]
    ActsOnNoDof { thruster: String },
    #[error("{group} has {thrusters} enabled thrusters; the Walsh method needs groups of 1, 2, 4 or 8 thrusters")]
    GroupSize { group: String, thrusters: usize },
    #[error("{group} has {dofs} DOFs; {thrusters} thruster(s) give at most {thrusters} independent Walsh rows")]
    TooManyDofs {
        group: String,
        dofs: usize,
        thrusters: usize,
    },
    /// `row`: the row's entries, `{:.4}`, comma-separated.
    #[error("row {dof} of {group} is [{row}]: the Walsh method needs entries of equal magnitude (identical, symmetrically placed thrusters)")]
    UnequalMagnitudes {
        dof: Dof,
        group: String,
        row: String,
    },
    /// `signs`: the rows' signs, `+` or `-`, as `dof [+, -, …]`, semicolon-separated.
    #[error("the rows of {group} have sign patterns {signs}, which are not plus or minus distinct rows of the Walsh matrix W{order} in any order of its thrusters, so T is not row-orthogonal")]
    NotWalshRows {
        group: String,
        order: usize,
        signs: String,
    },
    /// `weights`: the group's weights, comma-separated.
    #[error("{group} has unequal weights [{weights}]: the Walsh method is the equal-weight (H = I) solution and would ignore them; use pseudoinverse for weighted allocation")]
    UnequalWeights { group: String, weights: String },
}

/// One independent group that has the Walsh structure.
#[derive(Clone, Debug, PartialEq)]
pub struct WalshGroup {
    /// Order n of the Walsh matrix (the group's thruster count).
    pub order: usize,
    /// Rows of T (configured DOFs, by index) of the group.
    pub dofs: Vec<usize>,
    /// Columns of T (enabled thrusters, by index) in Walsh-column order: `thrusters[c]` is
    /// column c of Wₙ.
    pub thrusters: Vec<usize>,
    /// Row of Wₙ (sequency order, 0 = constant) of each DOF in `dofs`.
    pub walsh_rows: Vec<usize>,
    /// Signed qᵢ of each DOF: `T[dofᵢ][thrusters[c]] = qᵢ Wₙ[walsh_rowsᵢ][c]`.
    pub q: Vec<f64>,
}

/// The Walsh structure of a configuration matrix: its groups and the map `f = P τ`.
#[derive(Clone, Debug)]
pub struct WalshStructure {
    pub groups: Vec<WalshGroup>,
    /// k × m: `P[thrusters[c]][dofᵢ] = Wₙ[walsh_rowsᵢ][c] / (n qᵢ)` for each group (eq. 23).
    pub inverse: DMatrix<f64>,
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

/// Builds the Walsh-method map `f = P τ` (eq. 17–23, generalised as in the module doc) for T,
/// or says why T lacks the structure. See [`walsh_structure`].
pub fn walsh_inverse(
    t: &DMatrix<f64>,
    dofs: &[Dof],
    thruster_names: &[&str],
    weights: &[f64],
) -> Result<DMatrix<f64>, WalshError> {
    walsh_structure(t, dofs, thruster_names, weights).map(|s| s.inverse)
}

/// The Walsh structure of T: T is split into independent groups (DOF rows and thruster columns
/// that share no entries, like the paper's horizontal and vertical subsystems); each group must
/// be n = 1, 2, 4 or 8 thrusters of equal weight whose rows are `qᵢ wᵢ`, with wᵢ distinct rows
/// of Wₙ in some order of the group's thrusters. Weights may differ between groups: the
/// weighted minimum-norm problem separates by group, and within a group of equal weights its
/// answer is the unweighted one.
pub fn walsh_structure(
    t: &DMatrix<f64>,
    dofs: &[Dof],
    thruster_names: &[&str],
    weights: &[f64],
) -> Result<WalshStructure, WalshError> {
    let (m, k) = t.shape();
    let scale = t.amax().max(f64::MIN_POSITIVE);
    let nz = |i: usize, j: usize| t[(i, j)].abs() > WALSH_TOLERANCE * scale;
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
    let mut found = Vec::new();
    for g in 0..groups {
        let rows: Vec<usize> = (0..m).filter(|&i| row_group[i] == g).collect();
        let cols: Vec<usize> = (0..k).filter(|&j| col_group[j] == g).collect();
        if cols.is_empty() {
            // A DOF no enabled thruster acts on (after a fault): nothing to allocate to it; the
            // allocator reports it as uncontrollable.
            continue;
        }
        let row_names: Vec<&str> = rows.iter().map(|&i| dofs[i].name()).collect();
        let col_names: Vec<&str> = cols.iter().map(|&j| thruster_names[j]).collect();
        let what = format!(
            "the group {{{}}} driven by {{{}}}",
            row_names.join(", "),
            col_names.join(", ")
        );
        let n = cols.len();
        if !GROUP_SIZES.contains(&n) {
            return Err(WalshError::GroupSize {
                group: what,
                thrusters: n,
            });
        }
        if rows.len() > n {
            return Err(WalshError::TooManyDofs {
                group: what,
                dofs: rows.len(),
                thrusters: n,
            });
        }
        let mut signs = Vec::with_capacity(rows.len());
        for &i in &rows {
            let q = t[(i, cols[0])].abs();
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
            signs.push(
                cols.iter()
                    .map(|&j| if t[(i, j)] >= 0.0 { 1 } else { -1 })
                    .collect::<Vec<i8>>(),
            );
        }
        let w = walsh_matrix(n);
        let Some((column_of, matched)) = match_walsh_rows(&signs, &w) else {
            let patterns: Vec<String> = rows
                .iter()
                .zip(&signs)
                .map(|(&i, s)| {
                    let s: Vec<&str> = s.iter().map(|&x| if x > 0 { "+" } else { "-" }).collect();
                    format!("{} [{}]", dofs[i].name(), s.join(", "))
                })
                .collect();
            return Err(WalshError::NotWalshRows {
                group: what,
                order: n,
                signs: patterns.join("; "),
            });
        };
        let h0 = weights[cols[0]];
        if cols
            .iter()
            .any(|&j| (weights[j] - h0).abs() > WEIGHT_TOLERANCE * h0.abs())
        {
            let ws: Vec<String> = cols.iter().map(|&j| format!("{}", weights[j])).collect();
            return Err(WalshError::UnequalWeights {
                group: what,
                weights: ws.join(", "),
            });
        }
        let mut thrusters = vec![0; n];
        for (c, &j) in cols.iter().enumerate() {
            thrusters[column_of[c]] = j;
        }
        let mut q = Vec::with_capacity(rows.len());
        for (&i, &r) in rows.iter().zip(&matched) {
            // tᵢⱼ = qᵢ wᵣ,π(j) with qᵢ signed, so fⱼ += wᵣ,π(j) τᵢ / (n qᵢ) (eq. 23).
            let qi = t[(i, cols[0])] / f64::from(w[r][column_of[0]]);
            for (c, &j) in cols.iter().enumerate() {
                p[(j, i)] = f64::from(w[r][column_of[c]]) / (n as f64 * qi);
            }
            q.push(qi);
        }
        found.push(WalshGroup {
            order: n,
            dofs: rows,
            thrusters,
            walsh_rows: matched,
            q,
        });
    }
    Ok(WalshStructure {
        groups: found,
        inverse: p,
    })
}

/// Finds an order of a group's thrusters (`column_of[c]`: the Walsh column of the group's c-th
/// thruster) under which every sign row in `signs` is ± a row of `w`, each a different one.
/// Returns the order and the Walsh row of each sign row, the file order first when it works.
/// A depth-first search over the columns: a mask per sign row of the (Walsh row, sign) pairs
/// still consistent with the columns placed so far prunes the 8! orders to a few.
fn match_walsh_rows(signs: &[Vec<i8>], w: &[Vec<i8>]) -> Option<(Vec<usize>, Vec<usize>)> {
    let n = w.len();
    // consistent[wc][s]: bit 2r (row r, +) or 2r + 1 (row r, −) set when that signed row has
    // sign s (0: +, 1: −) in Walsh column wc.
    let mut consistent = vec![[0u32; 2]; n];
    for (wc, cons) in consistent.iter_mut().enumerate() {
        for (r, row) in w.iter().enumerate() {
            let plus = usize::from(row[wc] < 0);
            cons[plus] |= 1 << (2 * r);
            cons[1 - plus] |= 1 << (2 * r + 1);
        }
    }
    struct Search<'a> {
        signs: &'a [Vec<i8>],
        consistent: Vec<[u32; 2]>,
        column_of: Vec<usize>,
    }
    fn place(s: &mut Search, c: usize, used: u32, masks: &[u32]) -> Option<Vec<usize>> {
        let n = s.consistent.len();
        if c == n {
            // Each mask now holds one (row, sign) pair; the rows must be distinct.
            let rows: Vec<usize> = masks
                .iter()
                .map(|m| m.trailing_zeros() as usize / 2)
                .collect();
            let mut seen = 0u32;
            for &r in &rows {
                if seen & (1 << r) != 0 {
                    return None;
                }
                seen |= 1 << r;
            }
            return Some(rows);
        }
        for wc in 0..n {
            if used & (1 << wc) != 0 {
                continue;
            }
            let next: Vec<u32> = masks
                .iter()
                .zip(s.signs)
                .map(|(&m, row)| m & s.consistent[wc][usize::from(row[c] < 0)])
                .collect();
            if next.contains(&0) {
                continue;
            }
            s.column_of[c] = wc;
            if let Some(rows) = place(s, c + 1, used | (1 << wc), &next) {
                return Some(rows);
            }
        }
        None
    }
    let mut search = Search {
        signs,
        consistent,
        column_of: vec![0; n],
    };
    let all = (1u32 << (2 * n)) - 1;
    let rows = place(&mut search, 0, 0, &vec![all; signs.len()])?;
    Some((search.column_of, rows))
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
            &[1.0; 4],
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
    fn the_constant_row_serves_heave_as_in_the_bluerov2_heavy_verticals() {
        // Heave [1 1 1 1] = w₀, roll 0.22·[− + − +] = −0.22·w₃, pitch 0.12·[− − + +] = −0.12·w₁
        // (thrusters front-starboard, front-port, rear-starboard, rear-port). P[j][i] = ¼ wᵢⱼ / qᵢ:
        // heave 1 N puts ¼ N on each; roll 1 N·m puts ∓1/0.88 N on the starboard/port pair.
        let t = DMatrix::from_row_slice(
            3,
            4,
            &[
                1.0, 1.0, 1.0, 1.0, -0.22, 0.22, -0.22, 0.22, -0.12, -0.12, 0.12, 0.12,
            ],
        );
        let s = walsh_structure(
            &t,
            &[Dof::Heave, Dof::Roll, Dof::Pitch],
            &["vfs", "vfp", "vrs", "vrp"],
            &[2.0; 4],
        )
        .expect("the Walsh structure");
        assert_eq!(s.groups.len(), 1);
        let g = &s.groups[0];
        assert_eq!((g.order, g.walsh_rows.clone()), (4, vec![0, 3, 1]));
        assert_eq!(g.thrusters, vec![0, 1, 2, 3]);
        assert_eq!(g.q, vec![1.0, -0.22, -0.12]);
        let p = &s.inverse;
        assert_eq!(p[(0, 0)], 0.25);
        assert!((p[(0, 1)] + 1.0 / 0.88).abs() < 1e-15 && (p[(1, 1)] - 1.0 / 0.88).abs() < 1e-15);
        assert!((&t * p - DMatrix::<f64>::identity(3, 3)).amax() < 1e-15);
    }

    #[test]
    fn a_group_in_another_thruster_order_is_matched_by_reordering_its_columns() {
        // Rows 1, 2 and 5 of W₈ with Walsh columns 3 and 4 swapped: row 1 then reads
        // [+ + + − + − − −] and row 5 [+ − − − + + + −], no rows of W₈ (nor their negatives),
        // yet the search finds an order, and T P = I exactly.
        let w8 = walsh_matrix(8);
        let order = [0, 1, 2, 4, 3, 5, 6, 7];
        let picked = [1, 2, 5];
        let q = [0.5, 2.0, -1.5];
        let t = DMatrix::from_fn(3, 8, |i, j| q[i] * f64::from(w8[picked[i]][order[j]]));
        let in_file_order: Vec<i8> = (0..8).map(|j| w8[picked[0]][order[j]]).collect();
        assert!(!w8
            .iter()
            .any(|r| *r == in_file_order || r.iter().zip(&in_file_order).all(|(a, b)| *a == -*b)));
        let names = ["a", "b", "c", "d", "e", "f", "g", "h"];
        let s = walsh_structure(&t, &[Dof::Surge, Dof::Sway, Dof::Yaw], &names, &[1.0; 8])
            .expect("the Walsh structure");
        assert_eq!(s.groups[0].order, 8);
        assert!((&t * &s.inverse - DMatrix::<f64>::identity(3, 3)).amax() < 1e-15);
        // The reported structure is T again: T[dofᵢ][thrusters[c]] = qᵢ W₈[walsh_rowsᵢ][c].
        let g = &s.groups[0];
        for (i, (&r, &qi)) in g.walsh_rows.iter().zip(&g.q).enumerate() {
            for (c, &j) in g.thrusters.iter().enumerate() {
                assert_eq!(t[(i, j)], qi * f64::from(w8[r][c]));
            }
        }
    }

    #[test]
    fn a_two_thruster_group_is_a_w2_group() {
        // BlueROV2 verticals at y = ∓0.11 m: heave [1 1] = w₀, roll [−0.11 0.11] = −0.11·w₁.
        let t = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, -0.11, 0.11]);
        let s = walsh_structure(&t, &[Dof::Heave, Dof::Roll], &["vs", "vp"], &[1.0; 2]).unwrap();
        assert_eq!(s.groups[0].walsh_rows, vec![0, 1]);
        // heave 1 N: ½ N each; roll 1 N·m: ∓1/0.22 N.
        assert_eq!(s.inverse[(0, 0)], 0.5);
        assert!((s.inverse[(0, 1)] + 1.0 / 0.22).abs() < 1e-13);
    }

    #[test]
    fn walsh_inverse_says_why_the_structure_is_missing() {
        let three = DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 1.0]);
        let e = walsh_inverse(&three, &[Dof::Heave], &["a", "b", "c"], &[1.0; 3]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the group {heave} driven by {a, b, c} has 3 enabled thrusters; the Walsh method \
             needs groups of 1, 2, 4 or 8 thrusters"
        );
        let idle = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let e = walsh_inverse(&idle, &[Dof::Heave], &["a", "b"], &[1.0; 2]).unwrap_err();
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
        // [+ + + −] splits 3 : 1, and every row of W₄ splits 4 : 0 or 2 : 2, in any order.
        let odd = DMatrix::from_row_slice(1, 4, &[1.0, 1.0, 1.0, -1.0]);
        let e = walsh_inverse(&odd, &[Dof::Surge], &["a", "b", "c", "d"], &[1.0; 4]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the rows of the group {surge} driven by {a, b, c, d} have sign patterns \
             surge [+, +, +, -], which are not plus or minus distinct rows of the Walsh matrix \
             W4 in any order of its thrusters, so T is not row-orthogonal"
        );
        // Two rows of the same pattern are not distinct rows.
        let same = DMatrix::from_row_slice(2, 2, &[1.0, -1.0, 2.0, -2.0]);
        let e = walsh_inverse(&same, &[Dof::Surge, Dof::Yaw], &["a", "b"], &[1.0; 2]).unwrap_err();
        assert!(
            matches!(e, WalshError::NotWalshRows { order: 2, .. }),
            "{e}"
        );
        let one = DMatrix::from_row_slice(2, 1, &[1.0, 2.0]);
        let e = walsh_inverse(&one, &[Dof::Surge, Dof::Yaw], &["a"], &[1.0]).unwrap_err();
        assert!(
            matches!(
                e,
                WalshError::TooManyDofs {
                    dofs: 2,
                    thrusters: 1,
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn walsh_refuses_unequal_weights_within_a_group_and_accepts_them_between_groups() {
        let t = DMatrix::from_row_slice(2, 3, &[1.0, 1.0, 0.0, 0.0, 0.0, 2.0]);
        let dofs = [Dof::Heave, Dof::Surge];
        let e = walsh_inverse(&t, &dofs, &["a", "b", "c"], &[1.0, 2.0, 1.0]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the group {heave} driven by {a, b} has unequal weights [1, 2]: the Walsh method is \
             the equal-weight (H = I) solution and would ignore them; use pseudoinverse for \
             weighted allocation"
        );
        // Weight 1 on {a, b} and 5 on {c}: each group's weighted minimum-norm answer is its own.
        let p = walsh_inverse(&t, &dofs, &["a", "b", "c"], &[1.0, 1.0, 5.0]).unwrap();
        assert_eq!((p[(0, 0)], p[(1, 0)], p[(2, 1)]), (0.5, 0.5, 0.5));
    }
}
