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

impl std::fmt::Display for QpError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            QpError::Infeasible => write!(f, "the constraints cannot all be met"),
            QpError::Unbounded => write!(f, "the cost is unbounded below"),
            QpError::Failed(m) => write!(f, "the QP solver failed: {m}"),
            QpError::InvalidInput(m) => write!(f, "invalid QP: {m}"),
        }
    }
}

impl std::error::Error for QpError {}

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
    let n = p.n();
    let shapes_ok = p.hessian.shape() == (n, n)
        && p.a_eq.ncols() == n
        && p.a_in.ncols() == n
        && p.a_eq.nrows() == p.b_eq.len()
        && p.a_in.nrows() == p.b_in.len();
    if !shapes_ok {
        return Err(QpError::InvalidInput("dimensions do not match".into()));
    }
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
    let mut b = Vec::with_capacity(meq + min);
    b.extend(problem.b_eq.iter());
    b.extend(problem.b_in.iter());
    let mut cones = Vec::with_capacity(2);
    if meq > 0 {
        cones.push(SupportedConeT::ZeroConeT(meq));
    }
    if min > 0 {
        cones.push(SupportedConeT::NonnegativeConeT(min));
    }
    let mut solver = DefaultSolver::new(
        &p,
        problem.gradient.as_slice(),
        &a,
        &b,
        &cones,
        settings_for(settings),
    )
    .map_err(|e| QpError::InvalidInput(e.to_string()))?;
    solver.solve();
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
    Ok(QpSolution {
        objective: problem.objective(&x),
        x,
        iterations: sol.iterations,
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
}
