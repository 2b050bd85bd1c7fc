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

mod dual;
mod factor;
mod view;
mod workspace;

pub use factor::HessianFactor;
pub use view::QpView;

use super::{DenseQp, QpError, QpSolution};
use view::check;
use workspace::Workspace;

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

    /// With `on`, the solves that follow promise the same Hessian factor and
    /// the same equality rows `A_eq` (their right sides may change) as the
    /// first of them: the equalities are eliminated once, at that first
    /// solve, and the later ones start from the working set it left after
    /// them. Off (the default) forgets that state. An SQP whose
    /// linearizations change only the inequalities saves the equalities' share
    /// of every solve after its first (the CoM plan's 72 of a static walk's
    /// 147 variables).
    pub fn keep_equalities(&mut self, on: bool) {
        self.ws.equalities.fixed = on;
        self.ws.equalities.cached = None;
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
