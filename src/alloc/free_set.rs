//! The linear algebra of `wls`'s active-set step per set of free thrusters F: the
//! range-space Cholesky factor of `T_F H_F⁻¹ T_Fᵀ + Γ⁻¹` and its triangular solves, and the
//! cache of that factor and of the QR step's Householder factors per free set (see
//! [`super::wls`] for the step itself).

use super::dense::{householder_factor_stacked, householder_solve_stacked, SetSlots};

/// The range-space step is used while the Cholesky pivots of `T_F H_F⁻¹ T_Fᵀ + Γ⁻¹` stay above
/// this fraction of its largest diagonal entry; below it the QR step takes over.
pub const RANGE_SPACE_MIN_PIVOT: f64 = 1e-6;

/// Solves L Lᵀ x = b in place (`x` holds b), L the lower triangle of `l` (m × m, row-major).
pub fn cholesky_solve(l: &[f64], m: usize, x: &mut [f64]) {
    // The DOF count known at compile time for the common sizes (unrolled, no bounds checks).
    match m {
        3 => cholesky_solve_m(l, 3, x),
        4 => cholesky_solve_m(l, 4, x),
        6 => cholesky_solve_m(l, 6, x),
        _ => cholesky_solve_m(l, m, x),
    }
}

#[inline(always)]
fn cholesky_solve_m(l: &[f64], m: usize, x: &mut [f64]) {
    cholesky_solve_leading(&l[..m * m], m, m, x);
}

/// Solves L Lᵀ x = b in place for the leading n × n block of the lower triangle of `l`
/// (row-major, row stride `stride` ≥ n); `x` holds b (n).
#[inline(always)]
fn cholesky_solve_leading(l: &[f64], stride: usize, n: usize, x: &mut [f64]) {
    let x = &mut x[..n];
    for i in 0..n {
        let mut acc = x[i];
        for p in 0..i {
            acc -= l[i * stride + p] * x[p];
        }
        x[i] = acc / l[i * stride + i];
    }
    for i in (0..n).rev() {
        let mut acc = x[i];
        for p in i + 1..n {
            acc -= l[p * stride + i] * x[p];
        }
        x[i] = acc / l[i * stride + i];
    }
}

/// Relative size (to G's largest diagonal entry) below which a pivot of the pivoted Cholesky
/// factor of `T_F H_F⁻¹ T_Fᵀ` in [`least_norm_same_wrench`] counts as zero: the DOF rows left
/// are combinations of those kept (a σ ratio of 1e-6), or rows the free thrusters do not reach.
pub const LEAST_NORM_MIN_PIVOT: f64 = 1e-12;

/// Work space of [`least_norm_same_wrench`]: m × m, and m for the right-hand side and the
/// pivot order; and per free set (the slots of [`SetSlots`]) whether T_F has a null space at
/// all, so that a free set whose thrust has none to correct costs nothing the next time.
#[derive(Clone, Debug)]
pub struct LeastNormWork {
    g: Vec<f64>,
    y: Vec<f64>,
    w: Vec<f64>,
    perm: Vec<usize>,
    /// The new thrust, k.
    x: Vec<f64>,
    /// The rank of T_F found by the last factorisation.
    rank: usize,
    slots: Option<SetSlots>,
    /// Free set each slot describes (`u64::MAX`: none), and whether its T_F has full column
    /// rank (no null space).
    tags: Vec<u64>,
    full_column_rank: Vec<bool>,
}

impl LeastNormWork {
    pub fn new(m: usize, k: usize) -> LeastNormWork {
        let slots = SetSlots::new(k);
        let n = slots.map_or(0, |s| s.count());
        LeastNormWork {
            g: vec![0.0; m * m],
            y: vec![0.0; m],
            w: vec![0.0; m],
            perm: vec![0; m],
            x: vec![0.0; k],
            rank: 0,
            slots,
            tags: vec![u64::MAX; n],
            full_column_rank: vec![false; n],
        }
    }

    /// Whether the free set `free` is known to have a T_F of full column rank: its
    /// least-norm thrust is then the only thrust with its wrench, and there is nothing to
    /// correct.
    pub fn known_full_column_rank(&self, free: &[usize]) -> bool {
        self.slots.is_some_and(|s| {
            let mask = SetSlots::mask(free);
            let slot = s.of(mask);
            self.tags[slot] == mask && self.full_column_rank[slot]
        })
    }

    /// Records what the last [`least_norm_same_wrench`] found of T_F for the free set `free`.
    pub fn record(&mut self, free: &[usize]) {
        if let Some(s) = self.slots {
            let mask = SetSlots::mask(free);
            let slot = s.of(mask);
            self.tags[slot] = mask;
            self.full_column_rank[slot] = self.rank == free.len();
        }
    }
}

/// Moves the free thrusters `free` of `x` to the least-H-norm thrust that gives the same
/// wrench, `x_F ← H_F⁻¹ T_Fᵀ y` with `T_F H_F⁻¹ T_Fᵀ y = T_F x_F`, by a Cholesky factor with
/// diagonal pivoting that stops at the first pivot below [`LEAST_NORM_MIN_PIVOT`] (the rows
/// T_F does not span, whose part of the wrench the other rows already fix). J's optimum over
/// F has this form exactly (its gradient condition is H_F f_F = T_Fᵀ Γ s), and so does the
/// answer here, whatever null-space error x_F carried; the matrix has T_F's condition
/// squared, not Γ's. Returns false, leaving `x` unchanged, when no free thruster reaches any
/// DOF (G = 0), when the new thrust does not give the old wrench to 1e-9 relative (a DOF
/// dropped that mattered), or when its H-norm is not below the old one's (the least-norm
/// thrust cannot be larger: if it is, rounding on an ill-conditioned T_F, whose squared
/// condition this matrix carries, made it worse than what it replaces).
#[allow(
    clippy::too_many_arguments,
    reason = "the free-set step's data, as in factor_range_space"
)]
pub fn least_norm_same_wrench(
    t: &[f64],
    m: usize,
    k: usize,
    inv_h: &[f64],
    free: &[usize],
    x: &mut [f64],
    work: &mut LeastNormWork,
) -> bool {
    let LeastNormWork {
        g,
        y,
        w,
        perm,
        x: xn,
        rank: found_rank,
        ..
    } = work;
    *found_rank = 0;
    free_gram(t, m, k, inv_h, free, g);
    let mut gmax: f64 = 0.0;
    for r in 0..m {
        let tr = &t[r * k..(r + 1) * k];
        w[r] = free.iter().map(|&j| tr[j] * x[j]).sum();
        for c in 0..r {
            g[c * m + r] = g[r * m + c];
        }
        gmax = gmax.max(g[r * m + r]);
        perm[r] = r;
    }
    if gmax <= 0.0 {
        return false;
    }
    // Right-looking Cholesky with symmetric pivoting on the full matrix (both triangles of the
    // trailing block kept up to date, so rows and columns can be swapped).
    let mut rank = m;
    for p in 0..m {
        let (mut best, mut d) = (p, g[p * m + p]);
        for i in p + 1..m {
            if g[i * m + i] > d {
                (best, d) = (i, g[i * m + i]);
            }
        }
        if d <= LEAST_NORM_MIN_PIVOT * gmax {
            rank = p;
            break;
        }
        if best != p {
            perm.swap(p, best);
            for c in 0..m {
                g.swap(p * m + c, best * m + c);
            }
            for r in 0..m {
                g.swap(r * m + p, r * m + best);
            }
        }
        let l = d.sqrt();
        g[p * m + p] = l;
        for q in p + 1..m {
            g[q * m + p] /= l;
        }
        for q in p + 1..m {
            for r in p + 1..m {
                g[q * m + r] -= g[q * m + p] * g[r * m + p];
            }
        }
    }
    *found_rank = rank;
    // L Lᵀ y_perm = w_perm on the kept rows; y = 0 on the others.
    for i in 0..rank {
        y[i] = w[perm[i]];
    }
    cholesky_solve_leading(g, m, rank, y);
    // x_F = H_F⁻¹ T_Fᵀ y, checked against the wrench before it replaces x_F.
    for &j in free {
        xn[j] = (0..rank).map(|i| t[perm[i] * k + j] * y[i]).sum::<f64>() * inv_h[j];
    }
    let size = w.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    for r in 0..m {
        let tr = &t[r * k..(r + 1) * k];
        let got: f64 = free.iter().map(|&j| tr[j] * xn[j]).sum();
        // Written so that a NaN fails it.
        let close = (got - w[r]).abs() <= 1e-9 * (1.0 + size);
        if !close {
            return false;
        }
    }
    let h_norm = |v: &[f64]| free.iter().map(|&j| v[j] * v[j] / inv_h[j]).sum::<f64>();
    let (before, after) = (h_norm(x), h_norm(xn));
    // Written so that a NaN fails it.
    let smaller = after <= before * (1.0 + 1e-12) + f64::MIN_POSITIVE;
    if !smaller {
        return false;
    }
    for &j in free {
        x[j] = xn[j];
    }
    true
}

/// The lower triangle of T_F H_F⁻¹ T_Fᵀ (m × m, row-major) over the free thrusters `free`
/// of the m × k row-major `t`, into `gram`.
fn free_gram(t: &[f64], m: usize, k: usize, inv_h: &[f64], free: &[usize], gram: &mut [f64]) {
    for r in 0..m {
        for c in 0..=r {
            let (tr, tc) = (&t[r * k..(r + 1) * k], &t[c * k..(c + 1) * k]);
            let mut acc = 0.0;
            for &j in free {
                acc += tr[j] * tc[j] * inv_h[j];
            }
            gram[r * m + c] = acc;
        }
    }
}

/// The Cholesky factor of G = T_F H_F⁻¹ T_Fᵀ + Γ⁻¹ over the free thrusters `free`, in place in
/// `gram` (m × m, lower triangle); false when a pivot falls below [`RANGE_SPACE_MIN_PIVOT`] of
/// G's largest diagonal entry.
/// `t`: m × k row-major; `gamma`: Γ per row; `inv_h`: H⁻¹ per thruster.
pub fn factor_range_space(
    t: &[f64],
    m: usize,
    k: usize,
    gamma: &[f64],
    inv_h: &[f64],
    free: &[usize],
    gram: &mut [f64],
) -> bool {
    free_gram(t, m, k, inv_h, free, gram);
    let mut gmax: f64 = 0.0;
    for r in 0..m {
        gram[r * m + r] += 1.0 / gamma[r];
        gmax = gmax.max(gram[r * m + r]);
    }
    for i in 0..m {
        for j in 0..=i {
            let mut acc = gram[i * m + j];
            for p in 0..j {
                acc -= gram[i * m + p] * gram[j * m + p];
            }
            if i == j {
                if acc <= RANGE_SPACE_MIN_PIVOT * gmax {
                    return false;
                }
                gram[i * m + i] = acc.sqrt();
            } else {
                gram[i * m + j] = acc / gram[j * m + j];
            }
        }
    }
    true
}

/// The free-set step's factors per free set (bit j: thruster j free): the range-space
/// Cholesky factor (`WlsEngine::range_space_factor`) and the QR step's Householder factors
/// of `[Γ^½ T_F; H_F^½]`, both depending only on which thrusters are free. A free set seen
/// before costs the solves, not the factorisations, with the same numbers bit for bit.
/// Preallocated; filled on first use.
#[derive(Clone, Debug)]
pub struct StepCache {
    slots: SetSlots,
    /// Free set whose range-space factor each slot holds; `u64::MAX`: empty (never a free set,
    /// k ≤ 63).
    pub tags: Vec<u64>,
    /// Per slot: the m × m factor, and whether G was well posed.
    pub factors: Vec<f64>,
    pub ok: Vec<bool>,
    /// Free set whose QR factors each slot holds, and per slot the factored (m + k) × k
    /// column-major block, `head` and `vnorm2` (k each).
    pub qr_tags: Vec<u64>,
    qr: Vec<f64>,
    head: Vec<f64>,
    vnorm2: Vec<f64>,
    /// The QR step's right-hand side (m + k).
    rhs: Vec<f64>,
}

impl StepCache {
    pub fn new(m: usize, k: usize) -> Option<StepCache> {
        let slots = SetSlots::new(k)?;
        let n = slots.count();
        Some(StepCache {
            slots,
            tags: vec![u64::MAX; n],
            factors: vec![0.0; n * m * m],
            ok: vec![false; n],
            qr_tags: vec![u64::MAX; n],
            qr: vec![0.0; n * (m + k) * k],
            head: vec![0.0; n * k],
            vnorm2: vec![0.0; n * k],
            rhs: vec![0.0; m + k],
        })
    }

    /// The QR step `min ‖[S T_F; D_F] x − [S ρ; 0]‖` over the free columns (`mask`, `free`)
    /// of the m × k row-major `t` (S = diag(row_scale), D = diag(diagonal)), calling
    /// `out(j, xⱼ)`: what [`super::dense::free_columns_least_squares`] computes, bit for bit, from factors
    /// made the first time this free set is seen.
    #[allow(clippy::too_many_arguments)]
    pub fn least_squares(
        &mut self,
        t: &[f64],
        m: usize,
        k: usize,
        mask: u64,
        free: &[usize],
        row_scale: &[f64],
        diagonal: &[f64],
        rho: &[f64],
        mut out: impl FnMut(usize, f64),
    ) {
        let slot = self.slot(mask);
        let nf = free.len();
        let rows = m + nf;
        let stride = (m + k) * k;
        let qr = &mut self.qr[slot * stride..slot * stride + rows * nf];
        let head = &mut self.head[slot * k..slot * k + nf];
        let vnorm2 = &mut self.vnorm2[slot * k..slot * k + nf];
        if self.qr_tags[slot] != mask {
            // The block free_columns_least_squares builds.
            qr.iter_mut().for_each(|x| *x = 0.0);
            for (c, &j) in free.iter().enumerate() {
                for r in 0..m {
                    qr[c * rows + r] = row_scale[r] * t[r * k + j];
                }
                qr[c * rows + m + c] = diagonal[j];
            }
            householder_factor_stacked(qr, rows, nf, m, head, vnorm2);
            self.qr_tags[slot] = mask;
        }
        let rhs = &mut self.rhs[..rows];
        for r in 0..m {
            rhs[r] = row_scale[r] * rho[r];
        }
        rhs[m..].iter_mut().for_each(|x| *x = 0.0);
        householder_solve_stacked(qr, rows, nf, m, head, vnorm2, rhs);
        for (c, &j) in free.iter().enumerate() {
            out(j, rhs[c]);
        }
    }

    pub fn slot(&self, mask: u64) -> usize {
        self.slots.of(mask)
    }
}
