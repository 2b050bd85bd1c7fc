//! One thin layer over the QP solver (clarabel), so each optimization states
//! its problem (cost, equalities, inequalities) and none carries solver plumbing.
//!
//! Problem: `min 1/2 x^T H x + g^T x  s.t.  A_eq x = b_eq,  A_in x <= b_in`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

pub mod active_set;
pub mod sparse_active_set;

/// A dense convex QP.
#[derive(Clone, Debug)]
pub struct DenseQp {
    /// Symmetric positive semi-definite Hessian `H` (n x n).
    pub hessian: DMatrix<f64>,
    pub gradient: DVector<f64>,
    pub a_eq: DMatrix<f64>,
    pub b_eq: DVector<f64>,
    pub a_in: DMatrix<f64>,
    pub b_in: DVector<f64>,
}

impl DenseQp {
    /// An empty problem in `n` variables (zero cost, no constraints).
    pub fn new(n: usize) -> Self {
        Self {
            hessian: DMatrix::zeros(n, n),
            gradient: DVector::zeros(n),
            a_eq: DMatrix::zeros(0, n),
            b_eq: DVector::zeros(0),
            a_in: DMatrix::zeros(0, n),
            b_in: DVector::zeros(0),
        }
    }

    pub fn n(&self) -> usize {
        self.gradient.len()
    }

    /// Objective value at `x`.
    pub fn objective(&self, x: &DVector<f64>) -> f64 {
        0.5 * x.dot(&(&self.hessian * x)) + self.gradient.dot(x)
    }

    /// Whether the matrices and vectors fit the `n` of the gradient: both
    /// solvers refuse the problem before reading it otherwise.
    pub(crate) fn check_shapes(&self) -> Result<(), QpError> {
        let n = self.n();
        let shapes_ok = self.hessian.shape() == (n, n)
            && self.a_eq.ncols() == n
            && self.a_in.ncols() == n
            && self.a_eq.nrows() == self.b_eq.len()
            && self.a_in.nrows() == self.b_in.len();
        if shapes_ok {
            Ok(())
        } else {
            Err(QpError::InvalidInput("dimensions do not match".into()))
        }
    }

    /// Largest violation of any constraint at `x` (0 when feasible).
    pub fn violation(&self, x: &DVector<f64>) -> f64 {
        let eq = (&self.a_eq * x - &self.b_eq).amax();
        let ineq = (&self.a_in * x - &self.b_in)
            .iter()
            .fold(0.0f64, |m, v| m.max(*v));
        if self.b_eq.is_empty() {
            ineq
        } else {
            eq.max(ineq)
        }
    }
}

/// Solver tolerances; the defaults are the tuning TOOLCHAIN.md measured as fastest.
#[derive(Clone, Copy, Debug)]
pub struct QpSettings {
    pub tolerance: f64,
    pub max_iterations: u32,
    pub equilibration_iterations: u32,
    pub iterative_refinement: bool,
}

impl Default for QpSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-7,
            max_iterations: 100,
            equilibration_iterations: 3,
            iterative_refinement: false,
        }
    }
}

#[derive(Clone, Debug)]
pub struct QpSolution {
    pub x: DVector<f64>,
    pub objective: f64,
    pub iterations: u32,
    /// The solver reached only its reduced accuracy.
    pub reduced_accuracy: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub enum QpError {
    Infeasible,
    Unbounded,
    /// Iteration cap, time limit, numerical trouble.
    Failed(String),
    /// Dimensions that do not match or non-finite numbers.
    InvalidInput(String),
}

error_display!(QpError {
    QpError::Infeasible => "the constraints cannot all be met";
    QpError::Unbounded => "the cost is unbounded below";
    QpError::Failed(m) => "the QP solver failed: {m}";
    QpError::InvalidInput(m) => "invalid QP: {m}";
});

fn csc_from_dense(m: &DMatrix<f64>, upper_only: bool) -> CscMatrix<f64> {
    let (rows, cols) = m.shape();
    let mut colptr = Vec::with_capacity(cols + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for c in 0..cols {
        let last = if upper_only { (c + 1).min(rows) } else { rows };
        for r in 0..last {
            let v = m[(r, c)];
            if v != 0.0 {
                rowval.push(r);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

fn check(p: &DenseQp) -> Result<(), QpError> {
    p.check_shapes()?;
    let finite = |s: &[f64]| s.iter().all(|v| v.is_finite());
    if !(finite(p.hessian.as_slice())
        && finite(p.gradient.as_slice())
        && finite(p.a_eq.as_slice())
        && finite(p.b_eq.as_slice())
        && finite(p.a_in.as_slice())
        && finite(p.b_in.as_slice()))
    {
        return Err(QpError::InvalidInput(
            "non-finite number in the problem".into(),
        ));
    }
    Ok(())
}

fn settings_for(s: &QpSettings) -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(s.max_iterations)
        .tol_gap_abs(s.tolerance)
        .tol_gap_rel(s.tolerance)
        .tol_feas(s.tolerance)
        .tol_ktratio(s.tolerance.max(1e-8))
        .equilibrate_max_iter(s.equilibration_iterations)
        .iterative_refinement_enable(s.iterative_refinement)
        .presolve_enable(false)
        .build()
        .unwrap_or_default()
}

/// Solves a dense convex QP.
pub fn solve(problem: &DenseQp, settings: &QpSettings) -> Result<QpSolution, QpError> {
    check(problem)?;
    let n = problem.n();
    let (meq, min) = (problem.b_eq.len(), problem.b_in.len());
    let p = csc_from_dense(&problem.hessian, true);
    let mut a_all = DMatrix::zeros(meq + min, n);
    a_all.rows_mut(0, meq).copy_from(&problem.a_eq);
    a_all.rows_mut(meq, min).copy_from(&problem.a_in);
    let a = csc_from_dense(&a_all, false);
    let b: Vec<f64> = problem
        .b_eq
        .iter()
        .chain(problem.b_in.iter())
        .copied()
        .collect();
    let (x, iterations, reduced_accuracy) =
        run_clarabel(&p, problem.gradient.as_slice(), &a, &b, meq, settings)?;
    Ok(QpSolution {
        objective: problem.objective(&x),
        x,
        iterations,
        reduced_accuracy,
    })
}

/// `min 1/2 x^T P x + q^T x` s.t. the first `meq` rows of `A x + s = b` with
/// `s = 0`, the rest with `s >= 0`: the one place clarabel is called.
fn run_clarabel(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    meq: usize,
    settings: &QpSettings,
) -> Result<(DVector<f64>, u32, bool), QpError> {
    let min = b.len() - meq;
    let mut cones = Vec::with_capacity(2);
    if meq > 0 {
        cones.push(SupportedConeT::ZeroConeT(meq));
    }
    if min > 0 {
        cones.push(SupportedConeT::NonnegativeConeT(min));
    }
    let mut solver = DefaultSolver::new(p, q, a, b, &cones, settings_for(settings))
        .map_err(|e| QpError::InvalidInput(e.to_string()))?;
    solver.solve();
    solution_of(&solver)
}

/// The solution of a finished clarabel solve, or why there is none.
fn solution_of(solver: &DefaultSolver<f64>) -> Result<(DVector<f64>, u32, bool), QpError> {
    let sol = &solver.solution;
    let reduced_accuracy = match sol.status {
        SolverStatus::Solved => false,
        SolverStatus::AlmostSolved => true,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            return Err(QpError::Infeasible)
        }
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
            return Err(QpError::Unbounded)
        }
        other => return Err(QpError::Failed(format!("{other:?}"))),
    };
    let x = DVector::from_column_slice(&sol.x);
    if x.iter().any(|v| !v.is_finite()) {
        return Err(QpError::Failed("non-finite solution".into()));
    }
    Ok((x, sol.iterations, reduced_accuracy))
}

/// A sparse convex QP given by its nonzero entries (row, column, value);
/// repeated entries add up. The Hessian's entries may be given on either
/// side of the diagonal: only their sum into the upper triangle is used, so
/// give each off-diagonal pair once, as `(i, j)` or `(j, i)`, with its value.
#[derive(Clone, Debug, Default)]
pub struct SparseQp {
    pub n: usize,
    pub hessian: Vec<(usize, usize, f64)>,
    pub gradient: Vec<f64>,
    pub a_eq: Vec<(usize, usize, f64)>,
    pub b_eq: Vec<f64>,
    pub a_in: Vec<(usize, usize, f64)>,
    pub b_in: Vec<f64>,
}

impl SparseQp {
    /// An empty problem in `n` variables.
    pub fn new(n: usize) -> Self {
        Self {
            n,
            gradient: vec![0.0; n],
            ..Self::default()
        }
    }

    /// Adds an equality row `sum a x = b` from its (column, value) entries; returns its index.
    pub fn equality(&mut self, entries: &[(usize, f64)], b: f64) -> usize {
        let r = self.b_eq.len();
        self.a_eq.extend(entries.iter().map(|&(c, v)| (r, c, v)));
        self.b_eq.push(b);
        r
    }

    /// Adds an inequality row `sum a x <= b`; returns its index.
    pub fn inequality(&mut self, entries: &[(usize, f64)], b: f64) -> usize {
        let r = self.b_in.len();
        self.a_in.extend(entries.iter().map(|&(c, v)| (r, c, v)));
        self.b_in.push(b);
        r
    }

    /// Adds `w/2 (a x - b)^2` to the cost, `a` given by its (column, value) entries.
    pub fn least_squares(&mut self, entries: &[(usize, f64)], b: f64, w: f64) {
        for (i, &(ci, vi)) in entries.iter().enumerate() {
            self.gradient[ci] -= w * vi * b;
            for (j, &(cj, vj)) in entries.iter().enumerate().skip(i) {
                // A column named twice is one variable: its cross term lands on the diagonal twice.
                let twice = if j != i && ci == cj { 2.0 } else { 1.0 };
                self.hessian.push((ci, cj, twice * w * vi * vj));
            }
        }
    }

    /// Objective value at `x`.
    pub fn objective(&self, x: &[f64]) -> f64 {
        let quad: f64 = self
            .hessian
            .iter()
            .map(|&(i, j, v)| {
                if i == j {
                    0.5 * v * x[i] * x[i]
                } else {
                    v * x[i] * x[j]
                }
            })
            .sum();
        quad + self.gradient.iter().zip(x).map(|(g, x)| g * x).sum::<f64>()
    }

    /// Largest violation of any constraint at `x` (0 when feasible).
    pub fn violation(&self, x: &[f64]) -> f64 {
        let mut eq = self.b_eq.iter().map(|b| -b).collect::<Vec<_>>();
        for &(r, c, v) in &self.a_eq {
            eq[r] += v * x[c];
        }
        let mut ineq = self.b_in.iter().map(|b| -b).collect::<Vec<_>>();
        for &(r, c, v) in &self.a_in {
            ineq[r] += v * x[c];
        }
        eq.iter()
            .map(|e| e.abs())
            .chain(ineq.iter().map(|e| e.max(0.0)))
            .fold(0.0, f64::max)
    }

    fn check(&self) -> Result<(), QpError> {
        let n = self.n;
        let (meq, min) = (self.b_eq.len(), self.b_in.len());
        let inside = |t: &[(usize, usize, f64)], rows: usize| {
            t.iter()
                .all(|&(r, c, v)| r < rows && c < n && v.is_finite())
        };
        if self.gradient.len() != n
            || !inside(&self.hessian, n)
            || !inside(&self.a_eq, meq)
            || !inside(&self.a_in, min)
        {
            return Err(QpError::InvalidInput(
                "an entry outside the problem's dimensions, or not finite".into(),
            ));
        }
        let finite = |s: &[f64]| s.iter().all(|v| v.is_finite());
        if !(finite(&self.gradient) && finite(&self.b_eq) && finite(&self.b_in)) {
            return Err(QpError::InvalidInput(
                "non-finite number in the problem".into(),
            ));
        }
        Ok(())
    }
}

/// Compressed columns of the entries `(row, column, value)` in a `rows x cols`
/// matrix, summing repeats; `upper` folds each entry into the upper triangle.
fn csc_from_triplets(
    rows: usize,
    cols: usize,
    entries: impl Iterator<Item = (usize, usize, f64)>,
    upper: bool,
) -> CscMatrix<f64> {
    let mut t: Vec<(usize, usize, f64)> = entries
        .map(|(r, c, v)| if upper && r > c { (c, r, v) } else { (r, c, v) })
        .collect();
    t.sort_unstable_by_key(|&(r, c, _)| (c, r));
    let mut colptr = Vec::with_capacity(cols + 1);
    let mut rowval = Vec::with_capacity(t.len());
    let mut nzval: Vec<f64> = Vec::with_capacity(t.len());
    colptr.push(0);
    let mut k = 0;
    for c in 0..cols {
        while k < t.len() && t[k].1 == c {
            let r = t[k].0;
            let mut v = 0.0;
            while k < t.len() && t[k].1 == c && t[k].0 == r {
                v += t[k].2;
                k += 1;
            }
            rowval.push(r);
            nzval.push(v);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

/// Solves a sparse convex QP.
pub fn solve_sparse(problem: &SparseQp, settings: &QpSettings) -> Result<QpSolution, QpError> {
    problem.check()?;
    let n = problem.n;
    let (meq, min) = (problem.b_eq.len(), problem.b_in.len());
    let p = csc_from_triplets(n, n, problem.hessian.iter().copied(), true);
    let a = csc_from_triplets(
        meq + min,
        n,
        problem
            .a_eq
            .iter()
            .copied()
            .chain(problem.a_in.iter().map(|&(r, c, v)| (r + meq, c, v))),
        false,
    );
    let b: Vec<f64> = problem.b_eq.iter().chain(&problem.b_in).copied().collect();
    let (x, iterations, reduced_accuracy) =
        run_clarabel(&p, &problem.gradient, &a, &b, meq, settings)?;
    Ok(QpSolution {
        objective: problem.objective(x.as_slice()),
        x,
        iterations,
        reduced_accuracy,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Equality-constrained QP against its KKT system solved directly.
    #[test]
    fn equality_qp_matches_kkt_solution() {
        let h = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.0, 1.0, 3.0, 0.5, 0.0, 0.5, 2.0]);
        let g = DVector::from_column_slice(&[1.0, -2.0, 0.5]);
        let a = DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 1.0]);
        let b = DVector::from_column_slice(&[1.0]);
        let mut qp = DenseQp::new(3);
        qp.hessian = h.clone();
        qp.gradient = g.clone();
        qp.a_eq = a.clone();
        qp.b_eq = b.clone();
        let sol = solve(&qp, &QpSettings::default()).expect("solved");
        let mut kkt = DMatrix::zeros(4, 4);
        kkt.view_mut((0, 0), (3, 3)).copy_from(&h);
        kkt.view_mut((0, 3), (3, 1)).copy_from(&a.transpose());
        kkt.view_mut((3, 0), (1, 3)).copy_from(&a);
        let rhs = DVector::from_column_slice(&[-g[0], -g[1], -g[2], b[0]]);
        let exact = kkt.lu().solve(&rhs).expect("regular KKT");
        assert!((sol.x - exact.rows(0, 3)).amax() < 1e-6);
    }

    /// min (x - 2)^2 s.t. x <= 1 has the active-bound solution x = 1.
    #[test]
    fn active_inequality_and_infeasibility() {
        let mut qp = DenseQp::new(1);
        qp.hessian[(0, 0)] = 2.0;
        qp.gradient[0] = -4.0;
        qp.a_in = DMatrix::from_element(1, 1, 1.0);
        qp.b_in = DVector::from_element(1, 1.0);
        let sol = solve(&qp, &QpSettings::default()).expect("solved");
        assert!((sol.x[0] - 1.0).abs() < 1e-6);
        // x <= 1 and -x <= -2 cannot both hold.
        qp.a_in = DMatrix::from_row_slice(2, 1, &[1.0, -1.0]);
        qp.b_in = DVector::from_column_slice(&[1.0, -2.0]);
        assert_eq!(
            solve(&qp, &QpSettings::default()).err(),
            Some(QpError::Infeasible)
        );
        qp.b_in[0] = f64::NAN;
        assert!(matches!(
            solve(&qp, &QpSettings::default()),
            Err(QpError::InvalidInput(_))
        ));
    }

    /// The same QP given sparsely (entries on either side of the diagonal,
    /// a repeated entry summed) and densely: one solution, which the dense
    /// active-set solver (another method) finds too.
    #[test]
    fn sparse_qp_matches_the_dense_one() {
        let h = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0]);
        let g = DVector::from_column_slice(&[-1.0, 2.0, -0.5]);
        let mut dense = DenseQp::new(3);
        dense.hessian = h.clone();
        dense.gradient = g.clone();
        dense.a_eq = DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 1.0]);
        dense.b_eq = DVector::from_column_slice(&[0.5]);
        dense.a_in = DMatrix::from_row_slice(2, 3, &[1.0, -1.0, 0.0, 0.0, 1.0, 2.0]);
        dense.b_in = DVector::from_column_slice(&[0.1, -0.2]);
        let mut sparse = SparseQp::new(3);
        for i in 0..3 {
            for j in i..3 {
                // Off-diagonal entries below the diagonal, the (0, 0) entry in two halves.
                if i == 0 && j == 0 {
                    sparse.hessian.push((0, 0, 1.5));
                    sparse.hessian.push((0, 0, 2.5));
                } else {
                    sparse.hessian.push((j, i, h[(i, j)]));
                }
            }
        }
        sparse.gradient = g.iter().copied().collect();
        sparse.equality(&[(0, 1.0), (1, 1.0), (2, 1.0)], 0.5);
        sparse.inequality(&[(0, 1.0), (1, -1.0)], 0.1);
        sparse.inequality(&[(1, 1.0), (2, 2.0)], -0.2);
        let a = solve(&dense, &QpSettings::default()).expect("dense");
        let b = solve_sparse(&sparse, &QpSettings::default()).expect("sparse");
        let c = active_set::solve_dense(&dense).expect("active set");
        assert!((&a.x - &b.x).amax() < 1e-6, "{} vs {}", a.x, b.x);
        assert!((&c.x - &b.x).amax() < 1e-6, "{} vs {}", c.x, b.x);
        assert!((a.objective - b.objective).abs() < 1e-6);
        assert!(sparse.violation(b.x.as_slice()) < 1e-6);
        // Least squares: w/2 (x0 + 2 x1 - 1)^2 alone has its minimum on that line.
        let mut ls = SparseQp::new(2);
        ls.least_squares(&[(0, 1.0), (1, 2.0)], 1.0, 2.0);
        ls.least_squares(&[(0, 1.0)], 0.0, 1e-6);
        ls.least_squares(&[(1, 1.0)], 0.0, 1e-6);
        let x = solve_sparse(&ls, &QpSettings::default())
            .expect("least squares")
            .x;
        assert!((x[0] + 2.0 * x[1] - 1.0).abs() < 1e-4, "{x}");
        sparse.b_in[0] = f64::NAN;
        assert!(matches!(
            solve_sparse(&sparse, &QpSettings::default()),
            Err(QpError::InvalidInput(_))
        ));
    }
}
