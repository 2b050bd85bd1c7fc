//! [`HierarchyWorkspace`]: the level-by-level solve in buffers sized once,
//! each level's QP posed in the null space `Z` of the equalities and tasks
//! above it, with the inequalities of the higher levels frozen at their slacks.

use super::null_space::{apply_reflector, nonzero_span, null_basis, pivoted_qr};
use super::LevelBuffers;
use crate::math::{axpy, dot};
use crate::qp::active_set::{ActiveSetSolver, QpView};
use crate::qp::QpError;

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
