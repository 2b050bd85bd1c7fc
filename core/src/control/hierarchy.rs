//! Prioritized least squares with inequalities (de Lasa et al. 2010, Bellicoso
//! et al. 2016; ALGORITHMS.md section 6): each level is solved in the null
//! space of the equality tasks above it, keeping the inequality slacks of the
//! higher levels frozen at their optimal values.

use nalgebra::{DMatrix, DVector};

use crate::qp::{active_set, DenseQp, QpError};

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

/// Orthonormal basis of the null space of `a` (rows x k), by a full QR of `a^T`.
pub fn null_space(a: &DMatrix<f64>, tol: f64) -> DMatrix<f64> {
    let (r, k) = a.shape();
    if r == 0 {
        return DMatrix::identity(k, k);
    }
    let qr = a.transpose().qr();
    let rr = qr.r();
    let scale = (0..rr.nrows().min(rr.ncols()))
        .map(|i| rr[(i, i)].abs())
        .fold(0.0, f64::max);
    // Column pivoting is absent: count the rank from the SVD instead (cheap at these sizes).
    let sv = a.clone().svd(false, false).singular_values;
    let rank = sv.iter().filter(|s| **s > tol * scale.max(1e-300)).count();
    let mut qt = DMatrix::<f64>::identity(k, k);
    qr.q_tr_mul(&mut qt);
    // Rows of Q^T beyond the rank span the null space of a.
    let mut z = DMatrix::zeros(k, k - rank.min(k));
    for (c, row) in (rank..k).enumerate() {
        for i in 0..k {
            z[(i, c)] = qt[(row, i)];
        }
    }
    z
}

/// Solves the levels in priority order.
///
/// Fast path first: a level with no least-squares task (the physics level) is
/// not solved as a QP of its own; its equalities are met by the least-norm
/// solution and its inequalities go down to the next level as hard constraints
/// (zero slack). Only if that makes a later QP infeasible is the hierarchy
/// solved again with the level's slack QP, as de Lasa et al. state it.
pub fn solve_hierarchy(
    levels: &[Level],
    n: usize,
    regularization: f64,
) -> Result<HierarchySolution, QpError> {
    match solve_levels(levels, n, regularization, true) {
        Ok(sol) if !sol.truncated => Ok(sol),
        _ => solve_levels(levels, n, regularization, false),
    }
}

/// Least-norm `z` with `a z = b` (`a` of full row rank; SVD otherwise).
fn least_norm(a: &DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
    let gram = a * a.transpose();
    match gram.clone().cholesky() {
        Some(ch) => a.transpose() * ch.solve(b),
        None => a
            .clone()
            .svd(true, true)
            .solve(b, 1e-12)
            .unwrap_or_else(|_| DVector::zeros(a.ncols())),
    }
}

fn solve_levels(
    levels: &[Level],
    n: usize,
    regularization: f64,
    defer_physics: bool,
) -> Result<HierarchySolution, QpError> {
    let mut x = DVector::zeros(n);
    let mut z = DMatrix::<f64>::identity(n, n);
    // Inequalities of the levels above, with their frozen slacks.
    let mut d_all = DMatrix::<f64>::zeros(0, n);
    let mut f_all = DVector::<f64>::zeros(0);
    let mut null_dims = Vec::with_capacity(levels.len());
    let mut slacks = Vec::with_capacity(levels.len());
    let mut truncated = false;
    for level in levels {
        let k = z.ncols();
        if k == 0 {
            null_dims.push(0);
            slacks.push(0.0);
            continue;
        }
        let m_new = level.d.nrows();
        let m_old = d_all.nrows();
        if defer_physics && level.a_task.nrows() == 0 && m_new > 0 && null_dims.is_empty() {
            let aeq_z = &level.a_eq * &z;
            let r = &level.b_eq - &level.a_eq * &x;
            let zs = least_norm(&aeq_z, &r);
            x += &z * zs;
            d_all = level.d.clone();
            f_all = level.f.clone();
            slacks.push(0.0);
            let nz = null_space(&aeq_z, 1e-9);
            z = &z * nz;
            null_dims.push(z.ncols());
            continue;
        }
        // Variables: z (k) then this level's slacks (m_new).
        let nv = k + m_new;
        let mut qp = DenseQp::new(nv);
        let az = &level.a_task * &z;
        let resid = &level.b_task - &level.a_task * &x;
        let h = az.transpose() * &az * 2.0;
        qp.hessian.view_mut((0, 0), (k, k)).copy_from(&h);
        let g = -(az.transpose() * &resid) * 2.0;
        qp.gradient.rows_mut(0, k).copy_from(&g);
        for i in 0..k {
            qp.hessian[(i, i)] += regularization;
        }
        for i in 0..m_new {
            qp.hessian[(k + i, k + i)] = 2.0;
        }
        let aeq_z = &level.a_eq * &z;
        qp.a_eq = DMatrix::zeros(aeq_z.nrows(), nv);
        qp.a_eq.view_mut((0, 0), aeq_z.shape()).copy_from(&aeq_z);
        qp.b_eq = &level.b_eq - &level.a_eq * &x;
        qp.a_in = DMatrix::zeros(m_old + m_new, nv);
        qp.b_in = DVector::zeros(m_old + m_new);
        if m_old > 0 {
            let dz = &d_all * &z;
            qp.a_in.view_mut((0, 0), (m_old, k)).copy_from(&dz);
            qp.b_in
                .rows_mut(0, m_old)
                .copy_from(&(&f_all - &d_all * &x));
        }
        if m_new > 0 {
            let dz = &level.d * &z;
            qp.a_in.view_mut((m_old, 0), (m_new, k)).copy_from(&dz);
            for i in 0..m_new {
                qp.a_in[(m_old + i, k + i)] = -1.0;
            }
            qp.b_in
                .rows_mut(m_old, m_new)
                .copy_from(&(&level.f - &level.d * &x));
        }
        let sol = match active_set::solve_dense(&qp) {
            Ok(sol) => sol,
            // A lower level that cannot be solved (numerically infeasible against the
            // frozen higher constraints) keeps the higher levels' solution.
            Err(e) if null_dims.is_empty() => return Err(e),
            Err(_) => {
                truncated = true;
                break;
            }
        };
        let zs = sol.x.rows(0, k).into_owned();
        x += &z * &zs;
        let mut worst: f64 = 0.0;
        if m_new > 0 {
            let v = sol.x.rows(k, m_new);
            let frozen = DVector::from_iterator(m_new, v.iter().map(|s| s.max(0.0)));
            worst = frozen.iter().fold(0.0, |a: f64, b| a.max(*b));
            d_all = d_all.resize_vertically(m_old + m_new, 0.0);
            d_all.rows_mut(m_old, m_new).copy_from(&level.d);
            f_all = f_all.resize_vertically(m_old + m_new, 0.0);
            // The frozen slack gets a hair of room so rounding in the null-space
            // projection cannot make the next level infeasible.
            let room = frozen.map(|v| v + 1e-7);
            f_all.rows_mut(m_old, m_new).copy_from(&(&level.f + room));
        }
        slacks.push(worst);
        // Lower levels may not disturb this level's equalities and task.
        let mut stacked = DMatrix::zeros(aeq_z.nrows() + az.nrows(), k);
        stacked.view_mut((0, 0), aeq_z.shape()).copy_from(&aeq_z);
        stacked
            .view_mut((aeq_z.nrows(), 0), az.shape())
            .copy_from(&az);
        let nz = null_space(&stacked, 1e-9);
        z = &z * nz;
        null_dims.push(z.ncols());
    }
    Ok(HierarchySolution {
        x,
        null_dims,
        slacks,
        truncated,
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
        assert_eq!(null_space(&b, 1e-9).ncols(), 2);
    }
}
