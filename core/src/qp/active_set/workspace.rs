//! The solver's buffers and its working-set bookkeeping: the factors `J` and
//! `R` of the active constraint normals, kept current by a Householder
//! reflection when a constraint enters and Givens rotations when one leaves,
//! and the step directions and primal-dual point they give.

use super::view::QpView;
use super::ActiveSetSettings;
use crate::math::{axpy, dot};
use crate::qp::QpError;

#[derive(Clone, Debug, Default)]
pub(super) struct Workspace {
    pub(super) cap_n: usize,
    pub(super) cap_eq: usize,
    pub(super) cap_in: usize,
    pub(super) n: usize,
    pub(super) m_eq: usize,
    pub(super) m_in: usize,
    /// `J = L^-T Q`, column-major, stride n.
    pub(super) j: Vec<f64>,
    /// `R`, upper triangular, column-major, stride n.
    pub(super) r: Vec<f64>,
    /// `1 / R_kk`.
    pub(super) r_inv_diag: Vec<f64>,
    pub(super) x: Vec<f64>,
    pub(super) x_total: Vec<f64>,
    pub(super) g_eff: Vec<f64>,
    pub(super) d: Vec<f64>,
    pub(super) z: Vec<f64>,
    pub(super) rv: Vec<f64>,
    pub(super) np: Vec<f64>,
    pub(super) w: Vec<f64>,
    pub(super) hw: Vec<f64>,
    pub(super) u: Vec<f64>,
    pub(super) active: Vec<usize>,
    pub(super) active_flag: Vec<bool>,
    /// Inverse row norms of `a_in` (0 for a zero row).
    pub(super) row_norm: Vec<f64>,
    /// `a_in` row-major (row `i` at `i * n`): contiguous rows for the violations.
    pub(super) a_in_rows: Vec<f64>,
    /// The same rows' nonzeros (row `i`'s at `sparse_start[i]..sparse_start[i + 1]`),
    /// kept where `a_in` is mostly zeros ([`Workspace::sparse`]): the
    /// violation scan after every working-set change then reads only them
    /// (the CoM plan's ZMP rows touch one spline of the horizon's).
    pub(super) sparse_start: Vec<usize>,
    pub(super) sparse_col: Vec<usize>,
    pub(super) sparse_val: Vec<f64>,
    pub(super) sparse: bool,
    /// The equality rows' nonzeros, kept as the inequalities' are where the
    /// rows are mostly zeros (`eq_sparse`, loaded with the equalities).
    pub(super) eq_start: Vec<usize>,
    pub(super) eq_col: Vec<usize>,
    pub(super) eq_val: Vec<f64>,
    pub(super) eq_sparse: bool,
    /// Where the nonzeros of the constraint `np` holds are kept, if they
    /// are: `J^T np` then reads only their rows of `J`.
    pub(super) np_sparse: SparseNormal,
    /// The working set's state after the equalities, kept while the caller
    /// promises the same Hessian factor and `A_eq` ([`Workspace::equalities`]).
    pub(super) equalities: EqualityStage,
    pub(super) b_eq_eff: Vec<f64>,
    pub(super) b_in_eff: Vec<f64>,
    pub(super) skipped_eq: Vec<usize>,
    pub(super) warm: Vec<usize>,
    pub(super) active_out: Vec<usize>,
    pub(super) y_eq: Vec<f64>,
    pub(super) y_in: Vec<f64>,
    pub(super) iterations: usize,
    pub(super) objective: f64,
}

/// The constraint normal `np` as stored nonzeros, or not.
#[derive(Clone, Copy, Debug, Default)]
pub(super) enum SparseNormal {
    #[default]
    Dense,
    Inequality(usize),
    Equality(usize),
}

/// The working set once the equalities are in. It depends only on the
/// Hessian's factor and `A_eq`, so a sequence of problems that share both (an
/// SQP's linearizations, a regularized solve's refinements) adds its
/// equalities once; `J` and `R` keep their part in the workspace.
#[derive(Clone, Debug, Default)]
pub(super) struct EqualityStage {
    /// The caller keeps the factor and `A_eq` fixed ([`super::ActiveSetSolver::keep_equalities`]).
    pub(super) fixed: bool,
    /// The stage below is that of the fixed factor and `A_eq`, for `n` and `m_eq`.
    pub(super) cached: Option<(usize, usize)>,
    pub(super) active: Vec<usize>,
    pub(super) skipped: Vec<usize>,
}

impl Workspace {
    pub(super) fn reserve(&mut self, n: usize, m_eq: usize, m_in: usize) {
        if n > self.cap_n {
            self.cap_n = n;
            self.j.resize(n * n, 0.0);
            self.r.resize(n * n, 0.0);
            for v in [
                &mut self.x,
                &mut self.x_total,
                &mut self.g_eff,
                &mut self.d,
                &mut self.z,
                &mut self.rv,
                &mut self.np,
                &mut self.w,
                &mut self.hw,
                &mut self.r_inv_diag,
            ] {
                v.resize(n, 0.0);
            }
            self.u.reserve(n + 1);
            self.active.reserve(n + 1);
        }
        if m_eq > self.cap_eq {
            self.cap_eq = m_eq;
            self.b_eq_eff.resize(m_eq, 0.0);
            self.y_eq.resize(m_eq, 0.0);
            self.skipped_eq.reserve(m_eq);
        }
        // Room for every entry of the equality rows, as for the
        // inequalities' below: no problem that fits grows them.
        let entries = self.cap_n * self.cap_eq;
        self.eq_col
            .reserve(entries.saturating_sub(self.eq_col.len()));
        self.eq_val
            .reserve(entries.saturating_sub(self.eq_val.len()));
        self.eq_start
            .reserve((self.cap_eq + 1).saturating_sub(self.eq_start.len()));
        if m_in > self.cap_in {
            self.cap_in = m_in;
            self.active_flag.resize(m_in, false);
            self.row_norm.resize(m_in, 0.0);
            self.b_in_eff.resize(m_in, 0.0);
            self.y_in.resize(m_in, 0.0);
            self.warm.reserve(m_in);
            self.active_out.reserve(m_in);
        }
        if self.a_in_rows.len() < self.cap_n * self.cap_in {
            self.a_in_rows.resize(self.cap_n * self.cap_in, 0.0);
            // Room for every entry, so no sparse problem that fits grows them.
            let entries = self.cap_n * self.cap_in;
            self.sparse_col
                .reserve(entries.saturating_sub(self.sparse_col.len()));
            self.sparse_val
                .reserve(entries.saturating_sub(self.sparse_val.len()));
        }
        self.sparse_start
            .reserve((self.cap_in + 1).saturating_sub(self.sparse_start.len()));
    }

    /// Stores `a_in`'s rows (column-major `a`, `min` rows): dense, and as
    /// their nonzeros where fewer than a third of the entries are nonzero
    /// (a sparse dot product costs about three dense ones per entry read).
    pub(super) fn load_rows(&mut self, a: &[f64], n: usize, min: usize) {
        let rows = &mut self.a_in_rows[..min * n];
        let mut nonzeros = 0;
        for k in 0..n {
            for (i, aik) in a[k * min..(k + 1) * min].iter().enumerate() {
                rows[i * n + k] = *aik;
                nonzeros += usize::from(*aik != 0.0);
            }
        }
        for (i, v) in self.row_norm[..min].iter_mut().enumerate() {
            let row = &rows[i * n..(i + 1) * n];
            let s = dot(row, row);
            // Stored as inverse norms (0 for a zero row).
            *v = if s > 0.0 { 1.0 / s.sqrt() } else { 0.0 };
        }
        self.sparse = 3 * nonzeros < min * n;
        if !self.sparse {
            return;
        }
        store_nonzeros(
            (
                &mut self.sparse_start,
                &mut self.sparse_col,
                &mut self.sparse_val,
            ),
            min,
            n,
            |i, k| rows[i * n + k],
        );
    }

    /// Stores the nonzeros of `A_eq` (column-major `a`, `meq` rows) where
    /// fewer than a third of its entries are nonzero (as [`Self::load_rows`]).
    pub(super) fn load_equality_rows(&mut self, a: &[f64], n: usize, meq: usize) {
        // The count stops at the third that makes the rows dense (the
        // whole-body controller's, about half nonzeros, every tick).
        let dense_at = (meq * n).div_ceil(3);
        let nonzeros = a[..n * meq]
            .iter()
            .filter(|v| **v != 0.0)
            .take(dense_at)
            .count();
        self.eq_sparse = nonzeros < dense_at;
        if !self.eq_sparse {
            return;
        }
        store_nonzeros(
            (&mut self.eq_start, &mut self.eq_col, &mut self.eq_val),
            meq,
            n,
            |c, k| a[c + k * meq],
        );
    }

    /// `a_i x` of inequality row `i`.
    #[inline]
    pub(super) fn row_times(&self, i: usize, x: &[f64]) -> f64 {
        if self.sparse {
            let (a, b) = (self.sparse_start[i], self.sparse_start[i + 1]);
            self.sparse_col[a..b]
                .iter()
                .zip(&self.sparse_val[a..b])
                .map(|(&k, &v)| v * x[k])
                .sum()
        } else {
            let n = self.n;
            dot(&self.a_in_rows[i * n..(i + 1) * n], x)
        }
    }

    /// Loads the normal of constraint `c` in `n^T x >= b` form into `np`.
    #[inline]
    pub(super) fn load_normal(&mut self, p: &QpView<'_>, c: usize) {
        let n = self.n;
        self.np_sparse = if c < self.m_eq {
            if self.eq_sparse {
                SparseNormal::Equality(c)
            } else {
                SparseNormal::Dense
            }
        } else if self.sparse {
            SparseNormal::Inequality(c - self.m_eq)
        } else {
            SparseNormal::Dense
        };
        if c < self.m_eq {
            let m = self.m_eq;
            let a = p.a_eq;
            for k in 0..n {
                self.np[k] = a[c + k * m];
            }
        } else {
            let i = c - self.m_eq;
            for (d, a) in self.np[..n]
                .iter_mut()
                .zip(&self.a_in_rows[i * n..(i + 1) * n])
            {
                *d = -a;
            }
        }
    }

    /// Right side of constraint `c` in `n^T x >= b` form.
    #[inline]
    pub(super) fn rhs(&self, c: usize) -> f64 {
        if c < self.m_eq {
            self.b_eq_eff[c]
        } else {
            -self.b_in_eff[c - self.m_eq]
        }
    }

    /// `d = J^T np`; returns (|d|^2, |d[q..]|^2).
    pub(super) fn compute_d(&mut self) -> (f64, f64) {
        let n = self.n;
        let q = self.active.len();
        let np = &self.np[..n];
        let (mut all, mut free) = (0.0, 0.0);
        // A sparse row's nonzeros, with the sign `np` has: an inequality's
        // is negated (`np` is in `n^T x >= b` form), an equality's is not.
        let nonzeros = match self.np_sparse {
            SparseNormal::Dense => None,
            SparseNormal::Inequality(i) => {
                let span = self.sparse_start[i]..self.sparse_start[i + 1];
                Some((&self.sparse_col[span.clone()], &self.sparse_val[span], -1.0))
            }
            SparseNormal::Equality(c) => {
                let span = self.eq_start[c]..self.eq_start[c + 1];
                Some((&self.eq_col[span.clone()], &self.eq_val[span], 1.0))
            }
        };
        for k in 0..n {
            let col = &self.j[k * n..(k + 1) * n];
            let v: f64 = match nonzeros {
                Some((cols, vals, sign)) => {
                    sign * cols
                        .iter()
                        .zip(vals)
                        .map(|(&i, &a)| col[i] * a)
                        .sum::<f64>()
                }
                None => dot(col, np),
            };
            self.d[k] = v;
            all += v * v;
            if k >= q {
                free += v * v;
            }
        }
        (all, free)
    }

    /// `z = J[:, q..] d[q..]` (the primal step direction).
    pub(super) fn compute_z(&mut self) {
        let n = self.n;
        let q = self.active.len();
        let z = &mut self.z[..n];
        z.fill(0.0);
        for k in q..n {
            let dk = self.d[k];
            if dk != 0.0 {
                axpy(dk, &self.j[k * n..(k + 1) * n], z);
            }
        }
    }

    /// `rv = R^-1 d[..q]` (the dual step direction).
    pub(super) fn compute_r(&mut self) {
        let n = self.n;
        let q = self.active.len();
        // Column-oriented back substitution (contiguous columns of R).
        let rv = &mut self.rv[..q];
        rv.copy_from_slice(&self.d[..q]);
        for k in (0..q).rev() {
            let col = &self.r[k * n..k * n + k + 1];
            let v = rv[k] * self.r_inv_diag[k];
            rv[k] = v;
            if v != 0.0 {
                axpy(-v, &col[..k], &mut rv[..k]);
            }
        }
    }

    /// Adds constraint `c` (with `d = J^T n_c` computed) to the working set: one
    /// Householder reflection of the free columns `J[:, q..]` maps `d[q..]` onto
    /// its first entry (the orthogonal update Givens rotations would make, in
    /// fewer flops).
    pub(super) fn add(&mut self, c: usize, multiplier: f64) {
        let n = self.n;
        let q = self.active.len();
        if q + 1 < n {
            let d2 = &mut self.d[q..n];
            let tail: f64 = d2[1..].iter().map(|v| v * v).sum();
            if tail > 0.0 {
                let norm = (d2[0] * d2[0] + tail).sqrt();
                let alpha = if d2[0] >= 0.0 { -norm } else { norm };
                let v0 = d2[0] - alpha;
                d2[0] = v0;
                let beta = 2.0 / (v0 * v0 + tail);
                let hw = &mut self.hw[..n];
                hw.fill(0.0);
                for (k, &vk) in d2.iter().enumerate() {
                    if vk != 0.0 {
                        axpy(vk, &self.j[(q + k) * n..(q + k + 1) * n], hw);
                    }
                }
                for (k, &vk) in d2.iter().enumerate() {
                    if vk != 0.0 {
                        axpy(-beta * vk, hw, &mut self.j[(q + k) * n..(q + k + 1) * n]);
                    }
                }
                d2.fill(0.0);
                d2[0] = alpha;
            }
        }
        for i in 0..=q {
            self.r[i + q * n] = self.d[i];
        }
        self.r_inv_diag[q] = 1.0 / self.d[q];
        self.active.push(c);
        self.u.push(multiplier);
        if c >= self.m_eq {
            self.active_flag[c - self.m_eq] = true;
        }
    }

    /// Drops the constraint at working-set position `pos`.
    pub(super) fn drop_at(&mut self, pos: usize) {
        let n = self.n;
        let q = self.active.len();
        let c = self.active[pos];
        if c >= self.m_eq {
            self.active_flag[c - self.m_eq] = false;
        }
        for k in pos..q - 1 {
            for i in 0..=k + 1 {
                self.r[i + k * n] = self.r[i + (k + 1) * n];
            }
        }
        for k in pos..q - 1 {
            let a = self.r[k + k * n];
            let b = self.r[k + 1 + k * n];
            self.r[k + 1 + k * n] = 0.0;
            if b == 0.0 {
                continue;
            }
            // |a|, |b| are entries of R: far from overflow, no need for hypot.
            let h = (a * a + b * b).sqrt();
            let ih = 1.0 / h;
            let (cs, sn) = (a * ih, b * ih);
            self.r[k + k * n] = h;
            for jj in k + 1..q - 1 {
                let (x, y) = (self.r[k + jj * n], self.r[k + 1 + jj * n]);
                self.r[k + jj * n] = cs * x + sn * y;
                self.r[k + 1 + jj * n] = cs * y - sn * x;
            }
            let (left, right) = self.j.split_at_mut((k + 1) * n);
            rotate(&mut left[k * n..(k + 1) * n], &mut right[..n], cs, sn);
            // Keeps d = J^T n of the constraint being added current.
            let (x, y) = (self.d[k], self.d[k + 1]);
            self.d[k] = cs * x + sn * y;
            self.d[k + 1] = cs * y - sn * x;
        }
        for k in pos..q - 1 {
            self.r_inv_diag[k] = 1.0 / self.r[k + k * n];
        }
        self.active.remove(pos);
        self.u.remove(pos);
    }

    /// Primal and dual solution of the working set taken as equalities:
    /// `x = -J2 J2^T g + J1 R^-T b_A`, `u = R^-1 (R^-T b_A + J1^T g)`.
    pub(super) fn primal_dual(&mut self) {
        let n = self.n;
        let q = self.active.len();
        for k in 0..n {
            self.w[k] = dot(&self.j[k * n..(k + 1) * n], &self.g_eff[..n]);
        }
        // rv <- R^-T b_A (forward substitution).
        for i in 0..q {
            let mut s = self.rhs(self.active[i]);
            for k in 0..i {
                s -= self.r[k + i * n] * self.rv[k];
            }
            self.rv[i] = s * self.r_inv_diag[i];
        }
        let x = &mut self.x[..n];
        x.fill(0.0);
        for k in 0..n {
            let coef = if k < q { self.rv[k] } else { -self.w[k] };
            if coef != 0.0 {
                axpy(coef, &self.j[k * n..(k + 1) * n], x);
            }
        }
        // d[..q] <- rv + w, then u = R^-1 d.
        for k in 0..q {
            self.d[k] = self.rv[k] + self.w[k];
        }
        self.compute_r();
        for k in 0..q {
            self.u[k] = self.rv[k];
        }
    }

    pub(super) fn count_iteration(&mut self, settings: &ActiveSetSettings) -> Result<(), QpError> {
        self.iterations += 1;
        if self.iterations > settings.max_iterations {
            return Err(QpError::Failed(format!(
                "active-set iteration cap {} reached",
                settings.max_iterations
            )));
        }
        Ok(())
    }
}

/// The nonzeros of the `rows x n` matrix whose entry `(i, k)` is
/// `entry(i, k)`, row by row: row `i`'s columns and values at
/// `start[i]..start[i + 1]` (the buffers keep their capacity).
fn store_nonzeros(
    (start, col, val): (&mut Vec<usize>, &mut Vec<usize>, &mut Vec<f64>),
    rows: usize,
    n: usize,
    entry: impl Fn(usize, usize) -> f64,
) {
    start.clear();
    col.clear();
    val.clear();
    start.push(0);
    for i in 0..rows {
        for k in 0..n {
            let v = entry(i, k);
            if v != 0.0 {
                col.push(k);
                val.push(v);
            }
        }
        start.push(col.len());
    }
}

/// `(a, b) <- (c a + s b, c b - s a)` elementwise.
#[inline]
fn rotate(a: &mut [f64], b: &mut [f64], c: f64, s: f64) {
    for (ai, bi) in a.iter_mut().zip(b.iter_mut()) {
        let (x, y) = (*ai, *bi);
        *ai = c * x + s * y;
        *bi = c * y - s * x;
    }
}
