//! The Goldfarb-Idnani dual iterations over the working set of [`Workspace`],
//! and the proximal refinements of a regularized (semi-definite) solve.

use super::factor::HessianFactor;
use super::view::QpView;
use super::workspace::Workspace;
use super::{ActiveSetSettings, ActiveSetSolution};
use crate::math::{axpy, dot};
use crate::qp::QpError;

/// Relative step size that ends the proximal refinements.
const REFINEMENT_TOLERANCE: f64 = 1e-12;

impl Workspace {
    /// One dual active-set solve with the current `g_eff`, `b_*_eff` and `warm`,
    /// starting from `J = j0` (the Hessian factor's `L^-T`).
    fn inner(&mut self, p: &QpView<'_>, j0: &[f64], st: &ActiveSetSettings) -> Result<(), QpError> {
        let (n, meq, min) = (self.n, self.m_eq, self.m_in);
        self.active_flag[..min].fill(false);
        let dep2 = st.dependency_tolerance * st.dependency_tolerance;
        if !self.restore_equalities() {
            self.load_equality_rows(p.a_eq, n, meq);
            self.j[..n * n].copy_from_slice(&j0[..n * n]);
            self.active.clear();
            self.u.clear();
            self.skipped_eq.clear();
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
            self.store_equalities();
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
                let s = self.row_times(i, x) - self.b_in_eff[i];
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

    pub(super) fn run(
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
        self.load_rows(p.a_in, n, min);
        self.g_eff[..n].copy_from_slice(p.gradient);
        self.b_eq_eff[..meq].copy_from_slice(p.b_eq);
        self.b_in_eff[..min].copy_from_slice(p.b_in);
        self.x_total[..n].fill(0.0);
        let mut refinements = 0;
        loop {
            self.inner(p, &f.j0, st)?;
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
            let x = &self.x_total[..n];
            shift_bounds(&mut self.b_eq_eff[..meq], p.b_eq, p.a_eq, x);
            shift_bounds(&mut self.b_in_eff[..min], p.b_in, p.a_in, x);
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

    /// Takes the working set back to its equalities, where the stage is kept
    /// for this problem's size; false where they must be added. `J` and `R`
    /// need no restoring: the equalities enter first and never leave, so
    /// every later change rotated only `J`'s free columns and `R`'s later
    /// columns, and the free columns of any solve's final `J` span what those
    /// of the stage did (the start `x = -J2 J2^T g + ...` depends only on that span).
    fn restore_equalities(&mut self) -> bool {
        let (n, meq) = (self.n, self.m_eq);
        let e = &self.equalities;
        if !(e.fixed && e.cached == Some((n, meq))) {
            return false;
        }
        let q = e.active.len();
        self.active.clear();
        self.active.extend_from_slice(&e.active);
        self.u.clear();
        self.u.resize(q, 0.0);
        self.skipped_eq.clear();
        self.skipped_eq.extend_from_slice(&e.skipped);
        true
    }

    /// Keeps the working set after the equalities, where the caller fixed them.
    fn store_equalities(&mut self) {
        let (n, meq) = (self.n, self.m_eq);
        let e = &mut self.equalities;
        if !e.fixed {
            return;
        }
        e.active.clear();
        e.active.extend_from_slice(&self.active);
        e.skipped.clear();
        e.skipped.extend_from_slice(&self.skipped_eq);
        e.cached = Some((n, meq));
    }

    pub(super) fn solution(&self, rho: f64) -> ActiveSetSolution<'_> {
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

/// `out = b - A x` for the column-major `A` of `b.len()` rows: the bounds of
/// the problem shifted to the point `x`.
fn shift_bounds(out: &mut [f64], b: &[f64], a: &[f64], x: &[f64]) {
    let rows = b.len();
    out.copy_from_slice(b);
    for (k, &xk) in x.iter().enumerate() {
        axpy(-xk, &a[k * rows..(k + 1) * rows], out);
    }
}
