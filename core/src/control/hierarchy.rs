//! Prioritized least squares with inequalities (de Lasa et al. 2010, Bellicoso
//! et al. 2016; docs/ALGORITHMS.md 6.2): each level is solved in the null
//! space of the equality tasks above it, keeping the inequality slacks of the
//! higher levels frozen at their optimal values.
//!
//! [`HierarchyWorkspace`] does the work in buffers sized once (the whole-body
//! controller keeps one and solves allocation free every tick);
//! [`solve_hierarchy`] is the one-shot form over [`Level`]s.
//!
//! Null spaces come from a Householder QR with column pivoting of the stacked
//! task rows (rank revealing: the rank is the number of pivots above
//! `tol * |R_00|`); the basis is orthonormal, so the regularization `||z||^2`
//! of a level is `||x||^2` up to a constant whatever basis the QR picks.

use nalgebra::{DMatrix, DVector};

use crate::math::{axpy, dot};
use crate::qp::active_set::{ActiveSetSolver, QpView};
use crate::qp::QpError;

/// One priority level: hard equalities, a least-squares task, inequalities.
#[derive(Clone, Debug)]
pub struct Level {
    /// `A_eq x = b_eq`, met exactly (e.g. the equations of motion).
    pub a_eq: DMatrix<f64>,
    pub b_eq: DVector<f64>,
    /// `min ||A x - b||^2` (a motion task).
    pub a_task: DMatrix<f64>,
    pub b_task: DVector<f64>,
    /// `D x <= f`, softened by slacks `v` with `min ||v||^2` when it cannot hold.
    pub d: DMatrix<f64>,
    pub f: DVector<f64>,
}

impl Level {
    pub fn new(n: usize) -> Self {
        Self {
            a_eq: DMatrix::zeros(0, n),
            b_eq: DVector::zeros(0),
            a_task: DMatrix::zeros(0, n),
            b_task: DVector::zeros(0),
            d: DMatrix::zeros(0, n),
            f: DVector::zeros(0),
        }
    }
}

/// The result: the solution, the remaining null-space dimension after each
/// level, and the slack each level's inequalities needed.
#[derive(Clone, Debug)]
pub struct HierarchySolution {
    pub x: DVector<f64>,
    pub null_dims: Vec<usize>,
    pub slacks: Vec<f64>,
    /// A lower level could not be solved and was left out.
    pub truncated: bool,
}

/// A level in reused row-major buffers (row `r` of `A` is `a[r * n..(r + 1) * n]`).
#[derive(Clone, Debug, Default)]
pub struct LevelBuffers {
    n: usize,
    eq_rows: usize,
    task_rows: usize,
    in_rows: usize,
    pub a_eq: Vec<f64>,
    pub b_eq: Vec<f64>,
    pub a_task: Vec<f64>,
    pub b_task: Vec<f64>,
    pub d: Vec<f64>,
    pub f: Vec<f64>,
}

impl LevelBuffers {
    /// Buffers with room for `n` variables and the given row counts (empty shape).
    pub fn with_capacity(n: usize, eq: usize, task: usize, ineq: usize) -> Self {
        Self {
            n: 0,
            eq_rows: 0,
            task_rows: 0,
            in_rows: 0,
            a_eq: Vec::with_capacity(eq * n),
            b_eq: Vec::with_capacity(eq),
            a_task: Vec::with_capacity(task * n),
            b_task: Vec::with_capacity(task),
            d: Vec::with_capacity(ineq * n),
            f: Vec::with_capacity(ineq),
        }
    }

    /// Sets the shape and zeroes everything (allocation free within the capacity).
    pub fn reset(&mut self, n: usize, eq: usize, task: usize, ineq: usize) {
        self.n = n;
        self.eq_rows = eq;
        self.task_rows = task;
        self.in_rows = ineq;
        for (v, len) in [
            (&mut self.a_eq, eq * n),
            (&mut self.b_eq, eq),
            (&mut self.a_task, task * n),
            (&mut self.b_task, task),
            (&mut self.d, ineq * n),
            (&mut self.f, ineq),
        ] {
            v.clear();
            v.resize(len, 0.0);
        }
    }

    /// The row-major copy of a [`Level`] (allocates).
    pub fn from_level(level: &Level, n: usize) -> Self {
        let mut b =
            Self::with_capacity(n, level.a_eq.nrows(), level.a_task.nrows(), level.d.nrows());
        b.reset(n, level.a_eq.nrows(), level.a_task.nrows(), level.d.nrows());
        let fill = |dst: &mut [f64], m: &DMatrix<f64>| {
            for r in 0..m.nrows() {
                for c in 0..n.min(m.ncols()) {
                    dst[r * n + c] = m[(r, c)];
                }
            }
        };
        fill(&mut b.a_eq, &level.a_eq);
        fill(&mut b.a_task, &level.a_task);
        fill(&mut b.d, &level.d);
        b.b_eq.copy_from_slice(level.b_eq.as_slice());
        b.b_task.copy_from_slice(level.b_task.as_slice());
        b.f.copy_from_slice(level.f.as_slice());
        b
    }

    pub fn n(&self) -> usize {
        self.n
    }

    pub fn eq_rows(&self) -> usize {
        self.eq_rows
    }

    pub fn task_rows(&self) -> usize {
        self.task_rows
    }

    pub fn in_rows(&self) -> usize {
        self.in_rows
    }

    fn valid(&self, n: usize) -> bool {
        self.n == n
            && self.a_eq.len() == self.eq_rows * n
            && self.b_eq.len() == self.eq_rows
            && self.a_task.len() == self.task_rows * n
            && self.b_task.len() == self.task_rows
            && self.d.len() == self.in_rows * n
            && self.f.len() == self.in_rows
    }
}

/// Warm start of one level's QP: the working set of the last solve of that shape.
#[derive(Clone, Debug, Default)]
struct WarmSlot {
    shape: (usize, usize, usize),
    valid: bool,
    set: Vec<usize>,
}

/// Most levels a workspace keeps warm starts for (more levels still solve, cold).
const WARM_LEVELS: usize = 4;

/// Buffers of the hierarchical solve, sized once.
#[derive(Clone, Debug)]
pub struct HierarchyWorkspace {
    solver: ActiveSetSolver,
    n: usize,
    x: Vec<f64>,
    null_dims: Vec<usize>,
    slacks: Vec<f64>,
    truncated: bool,
    /// Null-space basis `Z` (n x k, column-major), identity while `z_identity`.
    z: Vec<f64>,
    z_tmp: Vec<f64>,
    k: usize,
    z_identity: bool,
    /// Inequalities of the levels above (row-major) and their bounds.
    d_all: Vec<f64>,
    f_all: Vec<f64>,
    m_all: usize,
    /// Stacked projected rows `[A_eq Z; A Z]`, row-major (= their transpose
    /// column-major, which the QR factors in place).
    stacked: Vec<f64>,
    resid: Vec<f64>,
    span: Vec<(usize, usize)>,
    hess: Vec<f64>,
    grad: Vec<f64>,
    qa_eq: Vec<f64>,
    qb_eq: Vec<f64>,
    qa_in: Vec<f64>,
    qb_in: Vec<f64>,
    sol: Vec<f64>,
    tau: Vec<f64>,
    perm: Vec<usize>,
    norms: Vec<f64>,
    q2: Vec<f64>,
    y: Vec<f64>,
    warm: [[WarmSlot; WARM_LEVELS]; 2],
    /// Use the previous working sets as warm starts.
    pub warm_start: bool,
}

impl HierarchyWorkspace {
    /// Room for `n` variables, `eq` equality and `task` task rows per level and
    /// `ineq` inequality rows in all levels together.
    pub fn new(n: usize, eq: usize, task: usize, ineq: usize) -> Self {
        let rows = eq + task.max(n);
        let nv = n + ineq;
        let mut ws = Self {
            solver: ActiveSetSolver::new(nv, eq, ineq),
            n: 0,
            x: Vec::new(),
            null_dims: Vec::new(),
            slacks: Vec::new(),
            truncated: false,
            z: Vec::new(),
            z_tmp: Vec::new(),
            k: 0,
            z_identity: true,
            d_all: Vec::new(),
            f_all: Vec::new(),
            m_all: 0,
            stacked: Vec::new(),
            resid: Vec::new(),
            span: Vec::new(),
            hess: Vec::new(),
            grad: Vec::new(),
            qa_eq: Vec::new(),
            qb_eq: Vec::new(),
            qa_in: Vec::new(),
            qb_in: Vec::new(),
            sol: Vec::new(),
            tau: Vec::new(),
            perm: Vec::new(),
            norms: Vec::new(),
            q2: Vec::new(),
            y: Vec::new(),
            warm: Default::default(),
            warm_start: true,
        };
        ws.reserve(n, rows, ineq, 8);
        ws
    }

    fn reserve(&mut self, n: usize, rows: usize, ineq: usize, levels: usize) {
        let nv = n + ineq;
        let grow = |v: &mut Vec<f64>, len: usize| {
            if v.len() < len {
                v.resize(len, 0.0);
            }
        };
        grow(&mut self.x, n);
        grow(&mut self.z, n * n);
        grow(&mut self.z_tmp, n * n);
        grow(&mut self.d_all, ineq * n);
        grow(&mut self.f_all, ineq);
        grow(&mut self.stacked, rows.max(ineq) * n);
        grow(&mut self.resid, rows.max(ineq));
        grow(&mut self.hess, nv * nv);
        grow(&mut self.grad, nv);
        grow(&mut self.qa_eq, rows * nv);
        grow(&mut self.qb_eq, rows);
        grow(&mut self.qa_in, ineq * nv);
        grow(&mut self.qb_in, ineq);
        grow(&mut self.sol, nv);
        grow(&mut self.tau, rows.max(n));
        grow(&mut self.norms, rows.max(n));
        grow(&mut self.q2, n * n);
        grow(&mut self.y, n.max(rows));
        if self.perm.len() < rows.max(n) {
            self.perm.resize(rows.max(n), 0);
        }
        if self.span.len() < rows.max(ineq) {
            self.span.resize(rows.max(ineq), (0, 0));
        }
        reserve_total(&mut self.null_dims, levels);
        reserve_total(&mut self.slacks, levels);
        for slots in &mut self.warm {
            for s in slots {
                reserve_total(&mut s.set, ineq);
            }
        }
        self.solver.reserve(nv, rows, ineq);
    }

    /// Forgets the warm starts (call when the problem changes structurally, e.g.
    /// another set of feet in contact with the same row counts).
    pub fn forget_warm_start(&mut self) {
        for slots in &mut self.warm {
            for s in slots {
                s.valid = false;
            }
        }
    }

    /// The solution of the last [`Self::solve`].
    pub fn x(&self) -> &[f64] {
        &self.x[..self.n]
    }

    /// Null-space dimension left after each level solved.
    pub fn null_dims(&self) -> &[usize] {
        &self.null_dims
    }

    /// Largest frozen slack of each level solved.
    pub fn slacks(&self) -> &[f64] {
        &self.slacks
    }

    /// A lower level could not be solved and was left out.
    pub fn truncated(&self) -> bool {
        self.truncated
    }

    /// Solves the levels in priority order.
    ///
    /// Fast path first: a level with no least-squares task (the physics level) is
    /// not solved as a QP of its own; its equalities are met by the least-norm
    /// solution and its inequalities go down to the next level as hard constraints
    /// (zero slack). Only if that makes a later QP infeasible is the hierarchy
    /// solved again with the level's slack QP, as de Lasa et al. state it.
    pub fn solve(
        &mut self,
        levels: &[LevelBuffers],
        n: usize,
        regularization: f64,
    ) -> Result<(), QpError> {
        if levels.iter().any(|l| !l.valid(n)) {
            return Err(QpError::InvalidInput(
                "a level does not match the variable count".into(),
            ));
        }
        let eq = levels.iter().map(|l| l.eq_rows).max().unwrap_or(0);
        let task = levels.iter().map(|l| l.task_rows).max().unwrap_or(0);
        let ineq: usize = levels.iter().map(|l| l.in_rows).sum();
        self.reserve(n, eq + task.max(n), ineq, levels.len());
        match self.solve_levels(levels, n, regularization, true) {
            Ok(()) if !self.truncated => Ok(()),
            _ => self.solve_levels(levels, n, regularization, false),
        }
    }

    fn solve_levels(
        &mut self,
        levels: &[LevelBuffers],
        n: usize,
        regularization: f64,
        defer_physics: bool,
    ) -> Result<(), QpError> {
        self.n = n;
        self.x[..n].fill(0.0);
        self.k = n;
        self.z_identity = true;
        self.m_all = 0;
        self.null_dims.clear();
        self.slacks.clear();
        self.truncated = false;
        for (li, level) in levels.iter().enumerate() {
            let k = self.k;
            if k == 0 {
                self.null_dims.push(0);
                self.slacks.push(0.0);
                continue;
            }
            let m_new = level.in_rows;
            if defer_physics && level.task_rows == 0 && m_new > 0 && self.null_dims.is_empty() {
                self.deferred_level(level);
                continue;
            }
            match self.qp_level(li, level, regularization, defer_physics) {
                Ok(()) => {}
                // A lower level that cannot be solved (numerically infeasible against the
                // frozen higher constraints) keeps the higher levels' solution.
                Err(e) if self.null_dims.is_empty() => return Err(e),
                Err(_) => {
                    self.truncated = true;
                    break;
                }
            }
        }
        Ok(())
    }

    /// The fast path of the physics level: least-norm solution of its equalities,
    /// its inequalities handed down with zero slack.
    fn deferred_level(&mut self, level: &LevelBuffers) {
        let n = self.n;
        let k = self.k;
        let meq = level.eq_rows;
        self.project(&level.a_eq, &level.b_eq, meq, 0);
        let rank = self.factor_stacked(meq, k);
        // Least-norm z with (A_eq Z) z = b_eq - A_eq x: R^T w = P^T r, z = Q [w; 0].
        let y = &mut self.y[..k];
        y.fill(0.0);
        for c in 0..rank {
            let col = &self.stacked[c * k..c * k + c];
            let mut s = self.resid[self.perm[c]];
            for (i, ri) in col.iter().enumerate() {
                s -= ri * y[i];
            }
            y[c] = s / self.stacked[c * k + c];
        }
        for j in (0..rank).rev() {
            apply_reflector(&self.stacked[j * k..(j + 1) * k], j, self.tau[j], y);
        }
        self.add_step_from(YSource::Y);
        for r in 0..level.in_rows {
            self.d_all[r * n..(r + 1) * n].copy_from_slice(&level.d[r * n..(r + 1) * n]);
            // Hard at the next level (zero slack); each level solved adds room.
            self.f_all[r] = level.f[r];
        }
        self.m_all = level.in_rows;
        self.slacks.push(0.0);
        self.update_null_space(rank, k);
        self.null_dims.push(self.k);
    }

    fn qp_level(
        &mut self,
        li: usize,
        level: &LevelBuffers,
        regularization: f64,
        defer_physics: bool,
    ) -> Result<(), QpError> {
        let n = self.n;
        let k = self.k;
        let meq = level.eq_rows;
        let mt = level.task_rows;
        let m_new = level.in_rows;
        let m_old = self.m_all;
        let nv = k + m_new;
        let min = m_old + m_new;
        // Stacked rows: A_eq Z (residuals b_eq - A_eq x), then A Z (b - A x).
        self.project(&level.a_eq, &level.b_eq, meq, 0);
        self.project(&level.a_task, &level.b_task, mt, meq);
        // Hessian: 2 (A Z)^T (A Z) + reg I, 2 I on the slacks; gradient -2 (A Z)^T r.
        let hess = &mut self.hess[..nv * nv];
        hess.fill(0.0);
        let grad = &mut self.grad[..nv];
        grad.fill(0.0);
        for r in meq..meq + mt {
            let row = &self.stacked[r * k..(r + 1) * k];
            let res = self.resid[r];
            for (j, &aj) in row.iter().enumerate() {
                if aj == 0.0 {
                    continue;
                }
                grad[j] -= 2.0 * aj * res;
                let col = &mut hess[j * nv..j * nv + k];
                let s = 2.0 * aj;
                for (h, ai) in col.iter_mut().zip(row) {
                    *h += s * ai;
                }
            }
        }
        for i in 0..k {
            hess[i + i * nv] += regularization;
        }
        for i in k..nv {
            hess[i + i * nv] = 2.0;
        }
        let qa_eq = &mut self.qa_eq[..meq * nv];
        qa_eq.fill(0.0);
        for r in 0..meq {
            for j in 0..k {
                qa_eq[r + j * meq] = self.stacked[r * k + j];
            }
            self.qb_eq[r] = self.resid[r];
        }
        // Inequalities: [D_all Z 0; D Z -I] (z, v) <= [f_all - D_all x; f - D x].
        let tolerance = self.solver.settings().feasibility_tolerance;
        let qa_in = &mut self.qa_in[..min * nv];
        qa_in.fill(0.0);
        {
            let x = &self.x[..n];
            let z = &self.z[..n * k];
            let mut prev: &[f64] = &[];
            let mut prev_dx = 0.0;
            for i in 0..min {
                let (row, f) = if i < m_old {
                    (&self.d_all[i * n..(i + 1) * n], self.f_all[i])
                } else {
                    let r = i - m_old;
                    (&level.d[r * n..(r + 1) * n], level.f[r])
                };
                let (lo, hi) = nonzero_span(row);
                // Two-sided limits come as a row and its negation: project once.
                let negated = i > 0
                    && prev.len() == n
                    && row[lo..hi]
                        .iter()
                        .zip(&prev[lo..hi])
                        .all(|(a, b)| *a == -*b)
                    && nonzero_span(prev) == (lo, hi);
                let dx = if negated {
                    -prev_dx
                } else {
                    dot(&row[lo..hi], &x[lo..hi])
                };
                prev = row;
                prev_dx = dx;
                let mut b = f - dx;
                if i < m_old && b < 0.0 {
                    // A row from above that the level above met only to the solver's
                    // tolerance (or to rounding) is met exactly here: such violations
                    // at a degenerate vertex would otherwise make this level
                    // numerically infeasible.
                    let row = &row[lo..hi];
                    let scale = f.abs()
                        + row
                            .iter()
                            .zip(&x[lo..hi])
                            .map(|(a, b)| (a * b).abs())
                            .sum::<f64>();
                    if -b <= tolerance * dot(row, row).sqrt() + ROUNDING * scale {
                        b = 0.0;
                    }
                }
                self.qb_in[i] = b;
                if self.z_identity {
                    for j in lo..hi {
                        qa_in[i + j * min] = row[j];
                    }
                } else if negated {
                    for j in 0..k {
                        qa_in[i + j * min] = -qa_in[i - 1 + j * min];
                    }
                } else {
                    let mut proj = 0.0;
                    for j in 0..k {
                        let v = dot(&row[lo..hi], &z[j * n + lo..j * n + hi]);
                        qa_in[i + j * min] = v;
                        proj += v * v;
                    }
                    // A row this level cannot move (its projection is rounding noise)
                    // is a zero row: only its current value counts.
                    let full = dot(&row[lo..hi], &row[lo..hi]);
                    if proj <= PROJECTION_NOISE * PROJECTION_NOISE * full {
                        for j in 0..k {
                            qa_in[i + j * min] = 0.0;
                        }
                    }
                }
            }
            for i in 0..m_new {
                qa_in[m_old + i + (k + i) * min] = -1.0;
            }
        }
        let view = QpView {
            n: nv,
            m_eq: meq,
            m_in: min,
            hessian: &self.hess[..nv * nv],
            gradient: &self.grad[..nv],
            a_eq: &self.qa_eq[..meq * nv],
            b_eq: &self.qb_eq[..meq],
            a_in: &self.qa_in[..min * nv],
            b_in: &self.qb_in[..min],
        };
        let shape = (nv, meq, min);
        let path = usize::from(!defer_physics);
        let slot = if li < WARM_LEVELS {
            Some(&mut self.warm[path][li])
        } else {
            None
        };
        let warm: &[usize] = match &slot {
            Some(s) if self.warm_start && s.valid && s.shape == shape => &s.set,
            _ => &[],
        };
        let result = self.solver.solve_view_warm(&view, warm);
        let slot = if li < WARM_LEVELS {
            Some(&mut self.warm[path][li])
        } else {
            None
        };
        let sol = match result {
            Ok(sol) => sol,
            Err(e) => {
                if let Some(s) = slot {
                    s.valid = false;
                }
                return Err(e);
            }
        };
        if let Some(s) = slot {
            s.set.clear();
            s.set.extend_from_slice(sol.active_set);
            s.shape = shape;
            s.valid = true;
        }
        self.sol[..nv].copy_from_slice(sol.x);
        self.add_step_from(YSource::Sol);
        let mut worst: f64 = 0.0;
        if m_new > 0 {
            for i in 0..m_new {
                let v = self.sol[k + i].max(0.0);
                worst = worst.max(v);
                let r = m_old + i;
                self.d_all[r * n..(r + 1) * n].copy_from_slice(&level.d[i * n..(i + 1) * n]);
                // The frozen slack gets a hair of room so rounding in the null-space
                // projection cannot make the next level infeasible.
                self.f_all[r] = level.f[i] + (v + FROZEN_ROOM);
            }
            self.m_all = m_old + m_new;
        }
        self.slacks.push(worst);
        // Lower levels may not disturb this level's equalities and task.
        let rows = meq + mt;
        if rows > 0 {
            let rank = self.factor_stacked(rows, k);
            self.update_null_space(rank, k);
        }
        self.null_dims.push(self.k);
        Ok(())
    }

    /// Rows `A Z` of `rows` rows of the row-major `a` into `stacked[at..]`
    /// (row-major, length k each) and `b - A x` into `resid[at..]`.
    fn project(&mut self, a: &[f64], b: &[f64], rows: usize, at: usize) {
        let n = self.n;
        let k = self.k;
        for r in 0..rows {
            let row = &a[r * n..(r + 1) * n];
            let (lo, hi) = nonzero_span(row);
            self.span[at + r] = (lo, hi);
            self.resid[at + r] = b[r] - dot(&row[lo..hi], &self.x[lo..hi]);
            let out = &mut self.stacked[(at + r) * k..(at + r + 1) * k];
            if self.z_identity {
                out.copy_from_slice(row);
            } else {
                for (j, o) in out.iter_mut().enumerate() {
                    *o = dot(&row[lo..hi], &self.z[j * n + lo..j * n + hi]);
                }
            }
        }
    }

    /// Pivoted QR of the transpose of the first `rows` stacked rows (k x rows).
    fn factor_stacked(&mut self, rows: usize, k: usize) -> usize {
        pivoted_qr(
            &mut self.stacked[..rows * k],
            k,
            rows,
            &mut self.tau,
            &mut self.perm,
            &mut self.norms,
            NULL_SPACE_TOLERANCE,
        )
    }

    /// `Z <- Z Q[:, rank..]` after [`Self::factor_stacked`].
    fn update_null_space(&mut self, rank: usize, k: usize) {
        if rank == 0 {
            return;
        }
        let n = self.n;
        let kn = k - rank;
        null_basis(&self.stacked, k, rank, &self.tau, &mut self.q2[..k * kn]);
        if self.z_identity {
            self.z[..n * kn].copy_from_slice(&self.q2[..n * kn]);
            self.z_identity = false;
        } else {
            let out = &mut self.z_tmp[..n * kn];
            out.fill(0.0);
            for c in 0..kn {
                let o = &mut out[c * n..(c + 1) * n];
                for j in 0..k {
                    let q = self.q2[j + c * k];
                    if q != 0.0 {
                        axpy(q, &self.z[j * n..(j + 1) * n], o);
                    }
                }
            }
            self.z[..n * kn].copy_from_slice(out);
        }
        self.k = kn;
    }

    /// `x += Z s` with `s` the first k entries of `y` or `sol`.
    fn add_step_from(&mut self, src: YSource) {
        let n = self.n;
        let k = self.k;
        let s = match src {
            YSource::Y => &self.y[..k],
            YSource::Sol => &self.sol[..k],
        };
        let x = &mut self.x[..n];
        if self.z_identity {
            for (xi, si) in x.iter_mut().zip(s) {
                *xi += si;
            }
        } else {
            for (j, &sj) in s.iter().enumerate() {
                if sj != 0.0 {
                    axpy(sj, &self.z[j * n..(j + 1) * n], x);
                }
            }
        }
    }
}

/// Capacity for `total` elements in all (`Vec::reserve` counts from the length).
fn reserve_total<T>(v: &mut Vec<T>, total: usize) {
    if v.capacity() < total {
        v.reserve(total - v.len());
    }
}

#[derive(Clone, Copy)]
enum YSource {
    Y,
    Sol,
}

/// Room added to the bound of every inequality handed down to the lower levels.
const FROZEN_ROOM: f64 = 1e-7;
/// Relative size of the violations of higher-level inequalities taken as rounding.
const ROUNDING: f64 = 1e-12;
/// Relative norm below which an inequality row projected on the null space is zero.
const PROJECTION_NOISE: f64 = 1e-11;
/// Relative pivot below which a stacked task row counts as dependent.
const NULL_SPACE_TOLERANCE: f64 = 1e-9;

/// Columns `lo..hi` holding every nonzero of `row` (empty for a zero row).
#[inline]
fn nonzero_span(row: &[f64]) -> (usize, usize) {
    let lo = row.iter().position(|v| *v != 0.0).unwrap_or(row.len());
    let hi = row.iter().rposition(|v| *v != 0.0).map_or(lo, |i| i + 1);
    (lo, hi)
}

/// Householder QR with column pivoting of the `rows x cols` column-major `a` in
/// place (LAPACK layout: `R` on and above the diagonal, the reflector vectors
/// below it with an implicit leading 1, factors in `tau`, column order in
/// `perm`). Stops at the first pivot with norm at most `tol * |R_00|`; returns
/// the rank.
fn pivoted_qr(
    a: &mut [f64],
    rows: usize,
    cols: usize,
    tau: &mut [f64],
    perm: &mut [usize],
    norms: &mut [f64],
    tol: f64,
) -> usize {
    for (c, p) in perm[..cols].iter_mut().enumerate() {
        *p = c;
    }
    let steps = rows.min(cols);
    let mut r00 = 0.0;
    // Squared norms of the remaining parts of the columns, downdated after each
    // step and recomputed where cancellation has eaten their accuracy.
    for c in 0..cols {
        let col = &a[c * rows..(c + 1) * rows];
        norms[c] = dot(col, col);
    }
    for j in 0..steps {
        let mut best = j;
        let mut best_norm = -1.0;
        for (c, &nc) in norms.iter().enumerate().take(cols).skip(j) {
            if nc > best_norm {
                best_norm = nc;
                best = c;
            }
        }
        // The pivot's norm exactly (the downdated value only chose it).
        let col = &a[best * rows + j..(best + 1) * rows];
        let exact = dot(col, col);
        norms[best] = exact;
        best_norm = exact;
        let norm = best_norm.max(0.0).sqrt();
        if j == 0 {
            r00 = norm;
        }
        if norm <= tol * r00 || norm == 0.0 {
            return j;
        }
        if best != j {
            for i in 0..rows {
                a.swap(i + j * rows, i + best * rows);
            }
            perm.swap(j, best);
            norms.swap(j, best);
        }
        let (left, right) = a.split_at_mut((j + 1) * rows);
        let col = &mut left[j * rows + j..];
        let alpha = col[0];
        let beta = if alpha >= 0.0 { -norm } else { norm };
        let v0 = alpha - beta;
        let inv = 1.0 / v0;
        for v in &mut col[1..] {
            *v *= inv;
        }
        tau[j] = (beta - alpha) / beta;
        col[0] = beta;
        let v = &col[1..];
        let t = tau[j];
        for c in j + 1..cols {
            let cc = &mut right[(c - j - 1) * rows + j..(c - j) * rows];
            let w = cc[0] + dot(v, &cc[1..]);
            if w != 0.0 {
                cc[0] -= t * w;
                axpy(-t * w, v, &mut cc[1..]);
            }
            // Row j leaves the remaining part.
            let left = norms[c] - cc[0] * cc[0];
            norms[c] = if left > 1e-8 * norms[c] {
                left
            } else {
                dot(&cc[1..], &cc[1..])
            };
        }
    }
    steps
}

/// `y <- H_j y` for the reflector stored in column `col` (below row j) of a QR.
#[inline]
fn apply_reflector(col: &[f64], j: usize, tau: f64, y: &mut [f64]) {
    let v = &col[j + 1..];
    let w = y[j] + dot(v, &y[j + 1..]);
    if w != 0.0 {
        y[j] -= tau * w;
        axpy(-tau * w, v, &mut y[j + 1..]);
    }
}

/// `Q[:, rank..]` (`rows x (rows - rank)`, column-major) of a QR from [`pivoted_qr`].
fn null_basis(a: &[f64], rows: usize, rank: usize, tau: &[f64], out: &mut [f64]) {
    let kn = rows - rank;
    out[..rows * kn].fill(0.0);
    for c in 0..kn {
        let y = &mut out[c * rows..(c + 1) * rows];
        y[rank + c] = 1.0;
        // Q e = H_0 ... H_{rank-1} e; H_j touches rows j.. only.
        for j in (0..rank).rev() {
            apply_reflector(&a[j * rows..(j + 1) * rows], j, tau[j], y);
        }
    }
}

/// Orthonormal basis of the null space of `a` (rows x k), by a Householder QR
/// with column pivoting of `a^T` (rank: pivots above `tol * |R_00|`).
pub fn null_space(a: &DMatrix<f64>, tol: f64) -> DMatrix<f64> {
    let (r, k) = a.shape();
    if r == 0 {
        return DMatrix::identity(k, k);
    }
    let mut at = a.transpose();
    let mut tau = vec![0.0; r.max(k)];
    let mut perm = vec![0; r.max(k)];
    let mut norms = vec![0.0; r.max(k)];
    let rank = pivoted_qr(
        at.as_mut_slice(),
        k,
        r,
        &mut tau,
        &mut perm,
        &mut norms,
        tol,
    );
    let mut z = DMatrix::zeros(k, k - rank);
    null_basis(at.as_slice(), k, rank, &tau, z.as_mut_slice());
    z
}

/// Solves the levels in priority order (one-shot [`HierarchyWorkspace::solve`]; allocates).
pub fn solve_hierarchy(
    levels: &[Level],
    n: usize,
    regularization: f64,
) -> Result<HierarchySolution, QpError> {
    let buffers: Vec<LevelBuffers> = levels
        .iter()
        .map(|l| LevelBuffers::from_level(l, n))
        .collect();
    let eq = levels.iter().map(|l| l.a_eq.nrows()).max().unwrap_or(0);
    let task = levels.iter().map(|l| l.a_task.nrows()).max().unwrap_or(0);
    let ineq = levels.iter().map(|l| l.d.nrows()).sum();
    let mut ws = HierarchyWorkspace::new(n, eq, task, ineq);
    ws.solve(&buffers, n, regularization)?;
    Ok(HierarchySolution {
        x: DVector::from_column_slice(ws.x()),
        null_dims: ws.null_dims().to_vec(),
        slacks: ws.slacks().to_vec(),
        truncated: ws.truncated(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn null_space_is_orthonormal_and_annihilated() {
        let a = DMatrix::from_row_slice(2, 4, &[1.0, 2.0, 0.0, -1.0, 0.0, 1.0, 1.0, 3.0]);
        let z = null_space(&a, 1e-9);
        assert_eq!(z.ncols(), 2);
        assert!((&a * &z).amax() < 1e-12);
        assert!((z.transpose() * &z - DMatrix::identity(2, 2)).amax() < 1e-12);
        // A rank-deficient task (a repeated row) removes only one dimension.
        let b = DMatrix::from_row_slice(2, 3, &[1.0, 1.0, 0.0, 2.0, 2.0, 0.0]);
        let zb = null_space(&b, 1e-9);
        assert_eq!(zb.ncols(), 2);
        assert!((&b * &zb).amax() < 1e-12);
        // A zero first row (the case an unpivoted QR gets wrong) and a wide matrix.
        let c = DMatrix::from_row_slice(2, 3, &[0.0, 0.0, 0.0, 0.0, 0.0, 2.0]);
        let zc = null_space(&c, 1e-9);
        assert_eq!(zc.ncols(), 2);
        assert!((&c * &zc).amax() < 1e-12);
        assert!((zc.transpose() * &zc - DMatrix::identity(2, 2)).amax() < 1e-12);
        let zero = DMatrix::<f64>::zeros(2, 3);
        assert_eq!(null_space(&zero, 1e-9).ncols(), 3);
        let full = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
        assert_eq!(null_space(&full, 1e-9).ncols(), 0);
    }

    /// The row-major workspace and the least-norm fast path on a small problem.
    #[test]
    fn deferred_level_is_the_least_norm_solution() {
        let mut l1 = Level::new(3);
        l1.a_eq = DMatrix::from_row_slice(1, 3, &[1.0, 2.0, 2.0]);
        l1.b_eq = DVector::from_column_slice(&[3.0]);
        l1.d = DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
        l1.f = DVector::from_column_slice(&[10.0]);
        let sol = solve_hierarchy(&[l1], 3, 1e-12).expect("solved");
        // Least norm of x0 + 2 x1 + 2 x2 = 3 is (1, 2, 2) / 3.
        assert!((sol.x[0] - 1.0 / 3.0).abs() < 1e-12, "{}", sol.x);
        assert!((sol.x[1] - 2.0 / 3.0).abs() < 1e-12);
        assert!((sol.x[2] - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(sol.null_dims, vec![2]);
    }
}
