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

mod null_space;
mod workspace;

pub use null_space::null_space;
pub use workspace::HierarchyWorkspace;

use nalgebra::{DMatrix, DVector};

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
