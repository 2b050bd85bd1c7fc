//! Dense active-set QP solver: the Goldfarb-Idnani dual method (the algorithm of
//! quadprog), in pure Rust, for the small per-tick QPs where an interior-point
//! solver pays too much per call.
//!
//! Problem (the [`DenseQp`] of this module's parent):
//! `min 1/2 x^T H x + g^T x  s.t.  A_eq x = b_eq,  A_in x <= b_in`.
//!
//! # Method
//!
//! `H = L L^T` is factored once (or given as a [`HessianFactor`]); the solver keeps
//! `J = L^-T Q` and the upper-triangular `R` of the QR factorization
//! `L^-1 N = Q [R; 0]` of the active constraint normals `N`, updated by Givens
//! rotations when a constraint enters or leaves the working set (never refactored).
//! The equalities enter first and never leave; inequalities given as a warm start
//! enter next (those that are linearly dependent on the ones already in are
//! skipped, and those whose multiplier comes out negative are dropped again until
//! the start is dual feasible); then the dual method adds the most violated
//! inequality (violation divided by the row norm) until none is violated by more
//! than [`ActiveSetSettings::feasibility_tolerance`].
//!
//! * Linearly dependent equalities are skipped; if one is not met at the solution
//!   of the others the problem is [`QpError::Infeasible`].
//! * A violated inequality whose normal is dependent on the working set and which no
//!   multiplier sign change can make room for proves primal infeasibility
//!   ([`QpError::Infeasible`]), as in Goldfarb-Idnani's theory.
//! * Dependency test: the part of `J^T n` outside the active columns must keep more
//!   than [`ActiveSetSettings::dependency_tolerance`] of its norm.
//! * Iteration cap: [`QpError::Failed`]; non-finite input or mismatched shapes:
//!   [`QpError::InvalidInput`].
//!
//! # Semi-definite Hessians
//!
//! When the Cholesky of `H` meets a pivot below `1e-12 * (1 + max |H_ii|)` the
//! factor is taken of `H + rho I` with
//! `rho = regularization * (1 + max |H_ii|)` (default `regularization = 1e-8`) and
//! the solve runs proximal-point refinements: each solves for the step `dx` of
//! `min 1/2 dx^T (H + rho I) dx + (H x_k + g)^T dx` under the constraints shifted to
//! `x_k`, warm started from the previous active set, until the step is below
//! `1e-12 * (1 + |x|_inf)` (at most [`ActiveSetSettings::max_refinements`], then
//! [`QpError::Failed`]). The fixed point satisfies the original KKT conditions, so
//! the answer is that of the unregularized problem whenever the problem is strictly
//! convex on the null space of its active constraints (for example a rank-deficient
//! `H` that the equalities make strictly convex). If even `H + rho I` has a
//! non-positive pivot (`H` indefinite), the input is [`QpError::InvalidInput`].
//! Only the symmetric part `(H + H^T) / 2` is used.
//!
//! # Allocation
//!
//! [`ActiveSetSolver::new`] sizes every buffer; the solve calls allocate nothing for
//! problems that fit (error values aside, which carry a message). A larger problem
//! grows the buffers once ([`ActiveSetSolver::reserve`]). A caller that keeps its
//! problem in reused buffers of varying shape passes a [`QpView`] (borrowed packed
//! slices) to [`ActiveSetSolver::solve_view_warm`] instead of a [`DenseQp`].

use nalgebra::DMatrix;

use super::{DenseQp, QpError, QpSolution};
use crate::math::{axpy, dot};

/// Tolerances and caps of the active-set solver.
#[derive(Clone, Copy, Debug)]
pub struct ActiveSetSettings {
    /// An inequality counts as violated when `(a_i x - b_i) / |a_i|` exceeds this.
    pub feasibility_tolerance: f64,
    /// A constraint is linearly dependent on the working set when the part of
    /// `J^T n` outside the active columns is below this fraction of its norm.
    pub dependency_tolerance: f64,
    /// Cap on working-set changes (adds and drops) per solve; [`QpError::Failed`] past it.
    pub max_iterations: usize,
    /// Relative Tikhonov term `rho = regularization * (1 + max |H_ii|)` used when
    /// `H` is (numerically) only semi-definite.
    pub regularization: f64,
    /// Cap on the proximal refinements of a regularized solve.
    pub max_refinements: usize,
}

impl Default for ActiveSetSettings {
    fn default() -> Self {
        Self {
            feasibility_tolerance: 1e-9,
            dependency_tolerance: 1e-10,
            max_iterations: 1000,
            regularization: 1e-8,
            max_refinements: 100,
        }
    }
}

/// Relative Cholesky pivot below which `H` is treated as semi-definite.
const PIVOT_TOLERANCE: f64 = 1e-12;
/// Relative step size that ends the proximal refinements.
const REFINEMENT_TOLERANCE: f64 = 1e-12;

/// `J0 = L^-T` for `H = L L^T` (or `H + rho I = L L^T`), reusable across solves with
/// the same Hessian (the whole-body controller's levels, for example).
#[derive(Clone, Debug)]
pub struct HessianFactor {
    n: usize,
    /// `L^-T`, column-major with stride `n` (upper triangular).
    j0: Vec<f64>,
    /// Cholesky scratch.
    l: Vec<f64>,
    /// Substitution scratch.
    y: Vec<f64>,
    rho: f64,
}

impl HessianFactor {
    /// An empty factor with room for `n` variables (factor it with [`Self::factor`]).
    pub fn new(n: usize) -> Self {
        Self {
            n: 0,
            j0: vec![0.0; n * n],
            l: vec![0.0; n * n],
            y: vec![0.0; n],
            rho: 0.0,
        }
    }

    /// Factors `hessian` (see the module doc for the regularization).
    pub fn from_hessian(
        hessian: &DMatrix<f64>,
        settings: &ActiveSetSettings,
    ) -> Result<Self, QpError> {
        let mut f = Self::new(hessian.nrows());
        f.factor(hessian, settings)?;
        Ok(f)
    }

    /// Refactors in place (allocation free when the size fits).
    pub fn factor(
        &mut self,
        hessian: &DMatrix<f64>,
        settings: &ActiveSetSettings,
    ) -> Result<(), QpError> {
        let n = hessian.nrows();
        if hessian.ncols() != n {
            return Err(QpError::InvalidInput("the Hessian is not square".into()));
        }
        self.factor_slice(hessian.as_slice(), n, settings)
    }

    /// [`Self::factor`] of an `n x n` Hessian packed column-major in `hessian`.
    pub fn factor_slice(
        &mut self,
        hessian: &[f64],
        n: usize,
        settings: &ActiveSetSettings,
    ) -> Result<(), QpError> {
        if hessian.len() != n * n {
            return Err(QpError::InvalidInput("the Hessian is not square".into()));
        }
        if !hessian.iter().all(|v| v.is_finite()) {
            return Err(QpError::InvalidInput(
                "non-finite number in the Hessian".into(),
            ));
        }
        self.factor_finite(hessian, n, settings)
    }

    /// [`Self::factor_slice`] of a Hessian known to be finite and `n x n`.
    fn factor_finite(
        &mut self,
        hessian: &[f64],
        n: usize,
        settings: &ActiveSetSettings,
    ) -> Result<(), QpError> {
        self.reserve(n);
        self.n = n;
        let max_diag = (0..n).fold(0.0f64, |m, i| m.max(hessian[i + i * n].abs()));
        let scale = 1.0 + max_diag;
        let pivot_min = PIVOT_TOLERANCE * scale;
        self.rho = 0.0;
        if !cholesky(hessian, n, 0.0, pivot_min, &mut self.l[..n * n]) {
            self.rho = settings.regularization * scale;
            if self.rho.is_nan()
                || self.rho <= 0.0
                || !cholesky(hessian, n, self.rho, 0.0, &mut self.l[..n * n])
            {
                self.n = 0;
                return Err(QpError::InvalidInput(
                    "the Hessian is not positive semi-definite".into(),
                ));
            }
        }
        inverse_transpose(&self.l[..n * n], n, &mut self.j0[..n * n], &mut self.y);
        Ok(())
    }

    fn reserve(&mut self, n: usize) {
        if self.j0.len() < n * n || self.y.len() < n {
            self.j0.resize(n * n, 0.0);
            self.l.resize(n * n, 0.0);
            self.y.resize(n, 0.0);
        }
    }

    /// Number of variables of the factored Hessian (0 before any factorization).
    pub fn n(&self) -> usize {
        self.n
    }

    /// The Tikhonov term added to the diagonal (0 for a positive definite `H`).
    pub fn regularization(&self) -> f64 {
        self.rho
    }
}

/// Lower Cholesky factor of `(H + H^T)/2 + rho I` into `l` (column-major, stride n).
fn cholesky(h: &[f64], n: usize, rho: f64, pivot_min: f64, l: &mut [f64]) -> bool {
    for c in 0..n {
        for r in c..n {
            l[r + c * n] = 0.5 * (h[r + c * n] + h[c + r * n]);
        }
        l[c + c * n] += rho;
    }
    for j in 0..n {
        let (left, right) = l.split_at_mut(j * n);
        let colj = &mut right[j..n];
        for k in 0..j {
            let colk = &left[k * n + j..k * n + n];
            let ljk = colk[0];
            if ljk != 0.0 {
                for (a, b) in colj.iter_mut().zip(colk) {
                    *a -= ljk * b;
                }
            }
        }
        let d = colj[0];
        if d.is_nan() || d <= pivot_min {
            return false;
        }
        let s = d.sqrt();
        colj[0] = s;
        let inv = 1.0 / s;
        for v in &mut colj[1..] {
            *v *= inv;
        }
    }
    true
}

/// `j = L^-T` (upper triangular, column-major) from the lower factor `l`. Column
/// `i` of `L^-T` is row `i` of `L^-1`, which row-oriented forward substitution
/// builds from the columns before it: `(e_i - sum_{k<i} L_ik col_k) / L_ii`
/// (contiguous axpys and writes; `y` holds the reciprocal diagonal).
fn inverse_transpose(l: &[f64], n: usize, j: &mut [f64], y: &mut [f64]) {
    for (i, yi) in y[..n].iter_mut().enumerate() {
        *yi = 1.0 / l[i + i * n];
    }
    for i in 0..n {
        let (prev, cur) = j.split_at_mut(i * n);
        let col = &mut cur[..n];
        col.fill(0.0);
        let inv = y[i];
        col[i] = inv;
        for k in 0..i {
            let lik = l[i + k * n];
            if lik != 0.0 {
                axpy(-lik * inv, &prev[k * n..k * n + k + 1], &mut col[..k + 1]);
            }
        }
    }
}

/// Solution of [`ActiveSetSolver`], borrowed from its buffers.
#[derive(Clone, Copy, Debug)]
pub struct ActiveSetSolution<'a> {
    pub x: &'a [f64],
    pub objective: f64,
    /// Working-set changes (adds and drops of inequalities), refinements included.
    pub iterations: usize,
    /// Rows of `a_in` in the final working set, ascending (pass to the next warm start).
    pub active_set: &'a [usize],
    /// Multipliers with `H x + g + A_eq^T y_eq + A_in^T y_in = 0`, `y_in >= 0`
    /// (0 for skipped dependent equalities and inactive inequalities).
    pub eq_multipliers: &'a [f64],
    pub ineq_multipliers: &'a [f64],
    /// The Tikhonov term used (0 for a positive definite Hessian).
    pub regularization: f64,
}

impl ActiveSetSolution<'_> {
    /// The same answer in the type [`super::solve`] returns (allocates).
    pub fn to_qp_solution(&self) -> QpSolution {
        QpSolution {
            x: nalgebra::DVector::from_column_slice(self.x),
            objective: self.objective,
            iterations: self.iterations as u32,
            reduced_accuracy: false,
        }
    }
}

/// Goldfarb-Idnani dual active-set solver with preallocated workspace.
#[derive(Clone, Debug)]
pub struct ActiveSetSolver {
    settings: ActiveSetSettings,
    factor: HessianFactor,
    ws: Workspace,
}

#[derive(Clone, Debug, Default)]
struct Workspace {
    cap_n: usize,
    cap_eq: usize,
    cap_in: usize,
    n: usize,
    m_eq: usize,
    m_in: usize,
    /// `J = L^-T Q`, column-major, stride n.
    j: Vec<f64>,
    /// `R`, upper triangular, column-major, stride n.
    r: Vec<f64>,
    /// `1 / R_kk`.
    r_inv_diag: Vec<f64>,
    x: Vec<f64>,
    x_total: Vec<f64>,
    g_eff: Vec<f64>,
    d: Vec<f64>,
    z: Vec<f64>,
    rv: Vec<f64>,
    np: Vec<f64>,
    w: Vec<f64>,
    hw: Vec<f64>,
    u: Vec<f64>,
    active: Vec<usize>,
    active_flag: Vec<bool>,
    /// Inverse row norms of `a_in` (0 for a zero row).
    row_norm: Vec<f64>,
    /// `a_in` row-major (row `i` at `i * n`): contiguous rows for the violations.
    a_in_rows: Vec<f64>,
    b_eq_eff: Vec<f64>,
    b_in_eff: Vec<f64>,
    skipped_eq: Vec<usize>,
    warm: Vec<usize>,
    active_out: Vec<usize>,
    y_eq: Vec<f64>,
    y_in: Vec<f64>,
    iterations: usize,
    objective: f64,
}

impl Workspace {
    fn reserve(&mut self, n: usize, m_eq: usize, m_in: usize) {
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
        }
    }

    /// Loads the normal of constraint `c` in `n^T x >= b` form into `np`.
    #[inline]
    fn load_normal(&mut self, p: &QpView<'_>, c: usize) {
        let n = self.n;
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
    fn rhs(&self, c: usize) -> f64 {
        if c < self.m_eq {
            self.b_eq_eff[c]
        } else {
            -self.b_in_eff[c - self.m_eq]
        }
    }

    /// `d = J^T np`; returns (|d|^2, |d[q..]|^2).
    fn compute_d(&mut self) -> (f64, f64) {
        let n = self.n;
        let q = self.active.len();
        let np = &self.np[..n];
        let (mut all, mut free) = (0.0, 0.0);
        for k in 0..n {
            let col = &self.j[k * n..(k + 1) * n];
            let v: f64 = dot(col, np);
            self.d[k] = v;
            all += v * v;
            if k >= q {
                free += v * v;
            }
        }
        (all, free)
    }

    /// `z = J[:, q..] d[q..]` (the primal step direction).
    fn compute_z(&mut self) {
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
    fn compute_r(&mut self) {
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
    fn add(&mut self, c: usize, multiplier: f64) {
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
    fn drop_at(&mut self, pos: usize) {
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
    fn primal_dual(&mut self) {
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

    fn count_iteration(&mut self, settings: &ActiveSetSettings) -> Result<(), QpError> {
        self.iterations += 1;
        if self.iterations > settings.max_iterations {
            return Err(QpError::Failed(format!(
                "active-set iteration cap {} reached",
                settings.max_iterations
            )));
        }
        Ok(())
    }

    /// One dual active-set solve with the current `g_eff`, `b_*_eff` and `warm`.
    fn inner(
        &mut self,
        p: &QpView<'_>,
        f: &HessianFactor,
        st: &ActiveSetSettings,
    ) -> Result<(), QpError> {
        let (n, meq, min) = (self.n, self.m_eq, self.m_in);
        self.j[..n * n].copy_from_slice(&f.j0[..n * n]);
        self.active.clear();
        self.u.clear();
        self.active_flag[..min].fill(false);
        self.skipped_eq.clear();
        let dep2 = st.dependency_tolerance * st.dependency_tolerance;
        for c in 0..meq {
            self.load_normal(p, c);
            let (all, free) = self.compute_d();
            let independent = free > dep2 * all;
            if !independent || self.active.len() >= n {
                self.skipped_eq.push(c);
                continue;
            }
            self.add(c, 0.0);
        }
        let q_eq = self.active.len();
        for idx in 0..self.warm.len() {
            let i = self.warm[idx];
            if i >= min || self.active_flag[i] || self.row_norm[i] == 0.0 {
                continue;
            }
            if self.active.len() >= n {
                break;
            }
            self.load_normal(p, meq + i);
            let (all, free) = self.compute_d();
            if free > dep2 * all {
                self.add(meq + i, 0.0);
            }
        }
        loop {
            self.primal_dual();
            let mut worst = None;
            let mut worst_u = 0.0;
            for k in q_eq..self.active.len() {
                if self.u[k] < worst_u {
                    worst_u = self.u[k];
                    worst = Some(k);
                }
            }
            match worst {
                Some(k) => {
                    self.drop_at(k);
                    self.count_iteration(st)?;
                }
                None => break,
            }
        }
        for idx in 0..self.skipped_eq.len() {
            let c = self.skipped_eq[idx];
            let a = p.a_eq;
            let mut res = -self.b_eq_eff[c];
            let mut scale = self.b_eq_eff[c].abs();
            for k in 0..n {
                let t = a[c + k * meq] * self.x[k];
                res += t;
                scale = scale.max(t.abs());
            }
            if res.abs() > st.feasibility_tolerance * (1.0 + scale) {
                return Err(QpError::Infeasible);
            }
        }
        loop {
            // The most violated inactive row (violation over row norm), in one pass.
            let mut best = usize::MAX;
            let mut best_v = st.feasibility_tolerance;
            let x = &self.x[..n];
            for i in 0..min {
                if self.active_flag[i] {
                    continue;
                }
                let s = dot(&self.a_in_rows[i * n..(i + 1) * n], x) - self.b_in_eff[i];
                let inv_norm = self.row_norm[i];
                if inv_norm == 0.0 {
                    if s > st.feasibility_tolerance {
                        return Err(QpError::Infeasible);
                    }
                    continue;
                }
                let v = s * inv_norm;
                if v > best_v {
                    best_v = v;
                    best = i;
                }
            }
            if best == usize::MAX {
                break;
            }
            self.count_iteration(st)?;
            let c = meq + best;
            self.load_normal(p, c);
            let bp = self.rhs(c);
            let mut u_plus = 0.0;
            let (all, _) = self.compute_d();
            loop {
                // d stays J^T n_p through drops (drop_at rotates it with J).
                let q = self.active.len();
                let free: f64 = self.d[q..n].iter().map(|v| v * v).sum();
                self.compute_r();
                // Ratio test min u_k / r_k over r_k > 0, by cross-multiplication
                // (one division instead of one per active constraint).
                let mut l = usize::MAX;
                let (mut best_u, mut best_r) = (f64::INFINITY, 1.0);
                for k in q_eq..q {
                    let rk = self.rv[k];
                    if rk > 0.0 && (l == usize::MAX || self.u[k] * best_r < best_u * rk) {
                        best_u = self.u[k];
                        best_r = rk;
                        l = k;
                    }
                }
                let t1 = if l == usize::MAX {
                    f64::INFINITY
                } else {
                    best_u / best_r
                };
                let independent = free > dep2 * all;
                if !independent {
                    // No primal step possible: a pure dual step, or infeasibility.
                    if l == usize::MAX {
                        return Err(QpError::Infeasible);
                    }
                    for k in 0..q {
                        self.u[k] -= t1 * self.rv[k];
                    }
                    u_plus += t1;
                    self.u[l] = 0.0;
                    self.drop_at(l);
                    self.count_iteration(st)?;
                    continue;
                }
                self.compute_z();
                // Slack of the new constraint in n^T x >= b form (negative when violated).
                let slack = dot(&self.np[..n], &self.x[..n]) - bp;
                let t2 = (-slack / free).max(0.0);
                let t = t1.min(t2);
                axpy(t, &self.z[..n], &mut self.x[..n]);
                for k in 0..q {
                    self.u[k] -= t * self.rv[k];
                }
                u_plus += t;
                if t2 <= t1 {
                    self.add(c, u_plus);
                    break;
                }
                self.u[l] = 0.0;
                self.drop_at(l);
                self.count_iteration(st)?;
            }
        }
        Ok(())
    }

    fn run(
        &mut self,
        p: &QpView<'_>,
        f: &HessianFactor,
        st: &ActiveSetSettings,
    ) -> Result<(), QpError> {
        let (n, meq, min) = (p.n, p.m_eq, p.m_in);
        self.n = n;
        self.m_eq = meq;
        self.m_in = min;
        self.iterations = 0;
        {
            let a = p.a_in;
            let rows = &mut self.a_in_rows[..min * n];
            for k in 0..n {
                for (i, aik) in a[k * min..(k + 1) * min].iter().enumerate() {
                    rows[i * n + k] = *aik;
                }
            }
            for (i, v) in self.row_norm[..min].iter_mut().enumerate() {
                let row = &rows[i * n..(i + 1) * n];
                let s = dot(row, row);
                // Stored as inverse norms (0 for a zero row).
                *v = if s > 0.0 { 1.0 / s.sqrt() } else { 0.0 };
            }
        }
        self.g_eff[..n].copy_from_slice(p.gradient);
        self.b_eq_eff[..meq].copy_from_slice(p.b_eq);
        self.b_in_eff[..min].copy_from_slice(p.b_in);
        self.x_total[..n].fill(0.0);
        let mut refinements = 0;
        loop {
            self.inner(p, f, st)?;
            let mut step = 0.0f64;
            let mut size = 0.0f64;
            for k in 0..n {
                self.x_total[k] += self.x[k];
                step = step.max(self.x[k].abs());
                size = size.max(self.x_total[k].abs());
            }
            if f.rho == 0.0 || step <= REFINEMENT_TOLERANCE * (1.0 + size) {
                break;
            }
            refinements += 1;
            if refinements > st.max_refinements {
                return Err(QpError::Failed(
                    "proximal refinements of the semi-definite problem did not converge".into(),
                ));
            }
            // Next: warm start from this working set, problem shifted to x_total.
            self.warm.clear();
            for k in 0..self.active.len() {
                if self.active[k] >= meq {
                    self.warm.push(self.active[k] - meq);
                }
            }
            let h = p.hessian;
            self.g_eff[..n].copy_from_slice(p.gradient);
            for k in 0..n {
                let xk = self.x_total[k];
                if xk != 0.0 {
                    axpy(xk, &h[k * n..(k + 1) * n], &mut self.g_eff[..n]);
                }
            }
            self.b_eq_eff[..meq].copy_from_slice(p.b_eq);
            let a = p.a_eq;
            for k in 0..n {
                axpy(
                    -self.x_total[k],
                    &a[k * meq..(k + 1) * meq],
                    &mut self.b_eq_eff[..meq],
                );
            }
            self.b_in_eff[..min].copy_from_slice(p.b_in);
            let a = p.a_in;
            for k in 0..n {
                axpy(
                    -self.x_total[k],
                    &a[k * min..(k + 1) * min],
                    &mut self.b_in_eff[..min],
                );
            }
        }
        // Outputs.
        self.y_eq[..meq].fill(0.0);
        self.y_in[..min].fill(0.0);
        self.active_out.clear();
        for k in 0..self.active.len() {
            let c = self.active[k];
            if c < meq {
                self.y_eq[c] = -self.u[k];
            } else {
                self.y_in[c - meq] = self.u[k];
                self.active_out.push(c - meq);
            }
        }
        self.active_out.sort_unstable();
        let h = p.hessian;
        let x = &self.x_total[..n];
        let mut obj = 0.0;
        for k in 0..n {
            obj += x[k] * (0.5 * dot(&h[k * n..(k + 1) * n], x) + p.gradient[k]);
        }
        self.objective = obj;
        Ok(())
    }

    fn solution(&self, rho: f64) -> ActiveSetSolution<'_> {
        ActiveSetSolution {
            x: &self.x_total[..self.n],
            objective: self.objective,
            iterations: self.iterations,
            active_set: &self.active_out,
            eq_multipliers: &self.y_eq[..self.m_eq],
            ineq_multipliers: &self.y_in[..self.m_in],
            regularization: rho,
        }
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

fn check(p: &QpView<'_>) -> Result<(), QpError> {
    let (n, meq, min) = (p.n, p.m_eq, p.m_in);
    let shapes_ok = p.hessian.len() == n * n
        && p.gradient.len() == n
        && p.a_eq.len() == meq * n
        && p.b_eq.len() == meq
        && p.a_in.len() == min * n
        && p.b_in.len() == min;
    if !shapes_ok {
        return Err(QpError::InvalidInput("dimensions do not match".into()));
    }
    // v * 0 is NaN exactly for non-finite v: a vectorizable test (independent lanes).
    let finite = |s: &[f64]| {
        let mut acc = [0.0f64; 8];
        let chunks = s.chunks_exact(8);
        let tail = chunks.remainder().iter().fold(0.0, |a, v| a + v * 0.0);
        for c in chunks {
            for (a, v) in acc.iter_mut().zip(c) {
                *a += v * 0.0;
            }
        }
        acc.iter().sum::<f64>() + tail == 0.0
    };
    if !(finite(p.hessian)
        && finite(p.gradient)
        && finite(p.a_eq)
        && finite(p.b_eq)
        && finite(p.a_in)
        && finite(p.b_in))
    {
        return Err(QpError::InvalidInput(
            "non-finite number in the problem".into(),
        ));
    }
    Ok(())
}

/// A QP in borrowed, packed column-major slices (leading dimension = rows), so a
/// caller can keep its problem in reused buffers of any capacity:
/// `min 1/2 x^T H x + g^T x  s.t.  A_eq x = b_eq,  A_in x <= b_in`.
#[derive(Clone, Copy, Debug)]
pub struct QpView<'a> {
    pub n: usize,
    pub m_eq: usize,
    pub m_in: usize,
    /// `n x n`.
    pub hessian: &'a [f64],
    pub gradient: &'a [f64],
    /// `m_eq x n`.
    pub a_eq: &'a [f64],
    pub b_eq: &'a [f64],
    /// `m_in x n`.
    pub a_in: &'a [f64],
    pub b_in: &'a [f64],
}

impl<'a> QpView<'a> {
    /// The view of a [`DenseQp`] (its matrices are packed column-major already).
    pub fn of(p: &'a DenseQp) -> Result<Self, QpError> {
        let n = p.gradient.len();
        let shapes_ok = p.hessian.shape() == (n, n)
            && p.a_eq.ncols() == n
            && p.a_in.ncols() == n
            && p.a_eq.nrows() == p.b_eq.len()
            && p.a_in.nrows() == p.b_in.len();
        if !shapes_ok {
            return Err(QpError::InvalidInput("dimensions do not match".into()));
        }
        Ok(Self {
            n,
            m_eq: p.b_eq.len(),
            m_in: p.b_in.len(),
            hessian: p.hessian.as_slice(),
            gradient: p.gradient.as_slice(),
            a_eq: p.a_eq.as_slice(),
            b_eq: p.b_eq.as_slice(),
            a_in: p.a_in.as_slice(),
            b_in: p.b_in.as_slice(),
        })
    }
}

impl ActiveSetSolver {
    /// A solver with buffers for `n` variables, `m_eq` equalities, `m_in` inequalities.
    pub fn new(n: usize, m_eq: usize, m_in: usize) -> Self {
        Self::with_settings(n, m_eq, m_in, ActiveSetSettings::default())
    }

    pub fn with_settings(n: usize, m_eq: usize, m_in: usize, settings: ActiveSetSettings) -> Self {
        let mut s = Self {
            settings,
            factor: HessianFactor::new(n),
            ws: Workspace::default(),
        };
        s.ws.reserve(n, m_eq, m_in);
        s
    }

    /// Grows the buffers (never shrinks); solves of problems that fit allocate nothing.
    pub fn reserve(&mut self, n: usize, m_eq: usize, m_in: usize) {
        self.ws.reserve(n, m_eq, m_in);
        self.factor.reserve(n);
    }

    pub fn settings(&self) -> &ActiveSetSettings {
        &self.settings
    }

    pub fn settings_mut(&mut self) -> &mut ActiveSetSettings {
        &mut self.settings
    }

    /// Inequality rows active at the last successful solve (empty after a failure).
    pub fn active_set(&self) -> &[usize] {
        &self.ws.active_out
    }

    /// Cold solve (empty initial working set).
    pub fn solve(&mut self, problem: &DenseQp) -> Result<ActiveSetSolution<'_>, QpError> {
        self.solve_view_warm(&QpView::of(problem)?, &[])
    }

    /// Solve warm started from the inequality rows `initial_active` (out-of-range,
    /// repeated and linearly dependent rows are skipped).
    pub fn solve_warm(
        &mut self,
        problem: &DenseQp,
        initial_active: &[usize],
    ) -> Result<ActiveSetSolution<'_>, QpError> {
        self.solve_view_warm(&QpView::of(problem)?, initial_active)
    }

    /// [`Self::solve_warm`] of a problem in borrowed slices.
    pub fn solve_view_warm(
        &mut self,
        problem: &QpView<'_>,
        initial_active: &[usize],
    ) -> Result<ActiveSetSolution<'_>, QpError> {
        check(problem)?;
        self.reserve(problem.n, problem.m_eq, problem.m_in);
        self.set_warm(initial_active.iter().copied(), problem.m_in);
        self.factor_and_run(problem)
    }

    /// Solve warm started from the working set of the previous solve.
    pub fn solve_from_last(&mut self, problem: &DenseQp) -> Result<ActiveSetSolution<'_>, QpError> {
        self.solve_view_from_last(&QpView::of(problem)?)
    }

    /// [`Self::solve_from_last`] of a problem in borrowed slices.
    pub fn solve_view_from_last(
        &mut self,
        problem: &QpView<'_>,
    ) -> Result<ActiveSetSolution<'_>, QpError> {
        check(problem)?;
        self.reserve(problem.n, problem.m_eq, problem.m_in);
        let m_in = problem.m_in;
        self.ws.warm.clear();
        self.ws.active_flag[..m_in].fill(false);
        for k in 0..self.ws.active_out.len() {
            let i = self.ws.active_out[k];
            if i < m_in && !self.ws.active_flag[i] {
                self.ws.active_flag[i] = true;
                self.ws.warm.push(i);
            }
        }
        self.factor_and_run(problem)
    }

    /// Solve with a precomputed factor of `problem.hessian` (not re-checked: it must
    /// be the factor of this Hessian), warm started from `initial_active`.
    pub fn solve_with_factor(
        &mut self,
        problem: &DenseQp,
        factor: &HessianFactor,
        initial_active: &[usize],
    ) -> Result<ActiveSetSolution<'_>, QpError> {
        let problem = QpView::of(problem)?;
        check(&problem)?;
        if factor.n != problem.n {
            return Err(QpError::InvalidInput(
                "the Hessian factor has another size".into(),
            ));
        }
        self.reserve(problem.n, problem.m_eq, problem.m_in);
        self.set_warm(initial_active.iter().copied(), problem.m_in);
        let result = self.ws.run(&problem, factor, &self.settings);
        self.finish(result, factor.rho)
    }

    fn set_warm(&mut self, rows: impl Iterator<Item = usize>, m_in: usize) {
        self.ws.warm.clear();
        let flags = &mut self.ws.active_flag[..m_in];
        flags.fill(false);
        for i in rows {
            if i < m_in && !flags[i] {
                flags[i] = true;
                self.ws.warm.push(i);
            }
        }
    }

    fn factor_and_run(&mut self, problem: &QpView<'_>) -> Result<ActiveSetSolution<'_>, QpError> {
        if let Err(e) = self
            .factor
            .factor_finite(problem.hessian, problem.n, &self.settings)
        {
            self.ws.active_out.clear();
            return Err(e);
        }
        let result = self.ws.run(problem, &self.factor, &self.settings);
        self.finish(result, self.factor.rho)
    }

    fn finish(
        &mut self,
        result: Result<(), QpError>,
        rho: f64,
    ) -> Result<ActiveSetSolution<'_>, QpError> {
        match result {
            Ok(()) => Ok(self.ws.solution(rho)),
            Err(e) => {
                self.ws.active_out.clear();
                Err(e)
            }
        }
    }
}

/// One-shot solve with the same output type as [`super::solve`] (allocates its workspace).
pub fn solve_dense(problem: &DenseQp) -> Result<QpSolution, QpError> {
    let mut solver = ActiveSetSolver::new(problem.n(), problem.b_eq.len(), problem.b_in.len());
    solver.solve(problem).map(|s| s.to_qp_solution())
}
