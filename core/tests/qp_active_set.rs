//! The dense active-set solver against clarabel on random feasible strictly convex
//! QPs, KKT residuals, degenerate and infeasible problems, warm starts, and the
//! allocation-free solve (counted by a global allocator that tallies the
//! allocations of the measuring thread only).

use nalgebra::{DMatrix, DVector};
use quadcore::qp::active_set::{
    solve_dense, ActiveSetSettings, ActiveSetSolution, ActiveSetSolver, HessianFactor,
};
use quadcore::qp::{self, DenseQp, QpError, QpSettings};

#[path = "support/alloc_count.rs"]
mod alloc_count;
use alloc_count::count;

#[path = "support/rng.rs"]
mod rng;
use rng::SplitMix64 as Rng;
#[path = "support/qp_fixture.rs"]
mod qp_fixture;
use qp_fixture::{feasible_qp, RandomMatrices};

/// A random feasible strictly convex QP: `b_in = a_in x0 + margin`, a third of the
/// margins zero (active at `x0`).
fn random_qp(rng: &mut Rng, n: usize, m_eq: usize, m_in: usize) -> DenseQp {
    feasible_qp(rng, n, m_eq, m_in, |m| {
        &m * m.transpose() + DMatrix::identity(n, n) * 0.1
    })
}

/// A generator seeded with `seed` and a solver that grows to each problem.
fn seeded(seed: u64) -> (Rng, ActiveSetSolver) {
    (Rng(seed), ActiveSetSolver::new(1, 0, 0))
}

fn reference(qp: &DenseQp) -> qp::QpSolution {
    let settings = QpSettings {
        tolerance: 1e-10,
        max_iterations: 200,
        ..QpSettings::default()
    };
    qp::solve(qp, &settings).expect("clarabel solves the reference")
}

/// Largest KKT residuals (stationarity, primal, dual, complementarity), each scaled.
fn kkt(qp: &DenseQp, s: &ActiveSetSolution<'_>) -> [f64; 4] {
    let x = DVector::from_column_slice(s.x);
    let y_eq = DVector::from_column_slice(s.eq_multipliers);
    let y_in = DVector::from_column_slice(s.ineq_multipliers);
    let grad = &qp.hessian * &x + &qp.gradient;
    let scale = 1.0 + grad.amax().max(qp.gradient.amax());
    let stat = (&grad + qp.a_eq.transpose() * &y_eq + qp.a_in.transpose() * &y_in).amax() / scale;
    let primal = qp.violation(&x) / (1.0 + x.amax());
    let dual = y_in.iter().fold(0.0f64, |m, v| m.max(-v));
    let slack = &qp.a_in * &x - &qp.b_in;
    let comp = slack
        .iter()
        .zip(y_in.iter())
        .fold(0.0f64, |m, (s, y)| m.max((s * y).abs()))
        / scale;
    [stat, primal, dual, comp]
}

fn assert_kkt(qp: &DenseQp, s: &ActiveSetSolution<'_>, tol: f64, what: &str) {
    let r = kkt(qp, s);
    assert!(
        r.iter().all(|v| *v <= tol),
        "{what}: KKT residuals {r:?} above {tol}"
    );
}

fn assert_same_objective(a: f64, b: f64, tol: f64, what: &str) {
    assert!(
        (a - b).abs() <= tol * (1.0 + b.abs()),
        "{what}: objective {a} vs reference {b}"
    );
}

#[test]
fn random_qps_match_clarabel_and_meet_kkt() {
    let mut rng = Rng(7);
    let mut solver = ActiveSetSolver::new(2, 0, 0);
    let mut solved = 0;
    let mut worst = [0.0f64; 5];
    for &n in &[2usize, 3, 5, 8, 12, 20, 30, 40] {
        for _ in 0..300 {
            let m_eq = rng.below(n);
            let m_in = rng.below(2 * n + 1);
            let qp = random_qp(&mut rng, n, m_eq, m_in);
            let reference = reference(&qp);
            let s = solver.solve(&qp).expect("active set solves a feasible QP");
            let what = format!("n {n} m_eq {m_eq} m_in {m_in}");
            assert_same_objective(s.objective, reference.objective, 1e-8, &what);
            assert_kkt(&qp, &s, 1e-8, &what);
            let r = kkt(&qp, &s);
            let rel = (s.objective - reference.objective).abs() / (1.0 + reference.objective.abs());
            for (w, v) in worst.iter_mut().zip(r.iter().chain([rel].iter())) {
                *w = w.max(*v);
            }
            assert_eq!(s.regularization, 0.0);
            solved += 1;
        }
    }
    eprintln!("{solved} random QPs; worst [stat, primal, dual, comp, objective] {worst:?}");
}

#[test]
fn solve_dense_matches_qp_solve() {
    let mut rng = Rng(11);
    for _ in 0..50 {
        let qp = random_qp(&mut rng, 10, 4, 15);
        let a = solve_dense(&qp).expect("solved");
        let b = reference(&qp);
        assert_same_objective(a.objective, b.objective, 1e-8, "solve_dense");
        assert!((&a.x - &b.x).amax() < 1e-6);
        assert!(!a.reduced_accuracy);
    }
}

#[test]
fn duplicated_and_redundant_constraints() {
    let (mut rng, mut solver) = seeded(23);
    for case in 0..200 {
        let n = 3 + rng.below(15);
        let m_eq = rng.below(n - 1);
        let m_in = 1 + rng.below(2 * n);
        let qp = random_qp(&mut rng, n, m_eq, m_in);
        let reference = reference(&qp);
        let mut deg = qp.clone();
        // Duplicate every inequality row (some twice) and add redundant equalities.
        let extra = m_in + m_in / 2;
        let mut a_in = DMatrix::zeros(m_in + extra, n);
        let mut b_in = DVector::zeros(m_in + extra);
        for i in 0..m_in + extra {
            let src = if i < m_in { i } else { (i - m_in) % m_in };
            // Scaled copies are the same constraint.
            let scale = if i < m_in {
                1.0
            } else {
                0.5 + rng.uniform() * 3.0
            };
            a_in.row_mut(i).copy_from(&(qp.a_in.row(src) * scale));
            b_in[i] = qp.b_in[src] * scale;
        }
        deg.a_in = a_in;
        deg.b_in = b_in;
        if m_eq > 0 {
            let k = 1 + rng.below(3);
            let mut a_eq = DMatrix::zeros(m_eq + k, n);
            let mut b_eq = DVector::zeros(m_eq + k);
            a_eq.rows_mut(0, m_eq).copy_from(&qp.a_eq);
            b_eq.rows_mut(0, m_eq).copy_from(&qp.b_eq);
            for e in 0..k {
                let c = rng.vector(m_eq);
                a_eq.row_mut(m_eq + e)
                    .copy_from(&(c.transpose() * &qp.a_eq));
                b_eq[m_eq + e] = c.dot(&qp.b_eq);
            }
            deg.a_eq = a_eq;
            deg.b_eq = b_eq;
        }
        let s = solver.solve(&deg).expect("degenerate but feasible");
        let what = format!("degenerate case {case}");
        assert_same_objective(s.objective, reference.objective, 1e-8, &what);
        assert_kkt(&deg, &s, 1e-8, &what);
    }
}

#[test]
fn semidefinite_hessian_made_strictly_convex_by_equalities() {
    let (mut rng, mut solver) = seeded(31);
    for case in 0..100 {
        let n = 4 + rng.below(16);
        let k = 1 + rng.below(n - 1); // rank of H
        let z = rng.matrix(n, k);
        let m_in = rng.below(2 * n);
        let mut qp = random_qp(&mut rng, n, n - k, m_in);
        qp.hessian = &z * z.transpose();
        let reference = reference(&qp);
        let s = solver
            .solve(&qp)
            .expect("strictly convex on the equality null space");
        let what = format!("semidefinite case {case} (n {n}, rank {k})");
        assert!(s.regularization > 0.0, "{what}: regularized");
        assert_same_objective(s.objective, reference.objective, 1e-8, &what);
        assert_kkt(&qp, &s, 1e-8, &what);
    }
    // Zero Hessian (an LP) with a bounded vertex solution: min x + y on the box.
    let mut qp = DenseQp::new(2);
    qp.gradient = DVector::from_column_slice(&[1.0, 1.0]);
    qp.a_eq = DMatrix::from_row_slice(1, 2, &[1.0, -1.0]);
    qp.b_eq = DVector::from_column_slice(&[0.5]);
    qp.a_in = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, -1.0]);
    qp.b_in = DVector::from_column_slice(&[1.0, 1.0]);
    let s = solver.solve(&qp).expect("LP vertex");
    assert!(
        (s.x[0] + 0.5).abs() < 1e-9 && (s.x[1] + 1.0).abs() < 1e-9,
        "{:?}",
        s.x
    );
}

#[test]
fn vertex_with_more_active_constraints_than_variables() {
    let (mut rng, mut solver) = seeded(41);
    for case in 0..100 {
        let n = 2 + rng.below(10);
        let m_in = n + 1 + rng.below(2 * n);
        // All constraints pass through x* = 0 and the unconstrained minimum lies in
        // their common cone's outside: a degenerate vertex.
        let mut qp = DenseQp::new(n);
        let m = rng.matrix(n, n);
        qp.hessian = &m * m.transpose() + DMatrix::identity(n, n);
        let mut a_in = DMatrix::zeros(m_in, n);
        for i in 0..n {
            a_in[(i, i)] = 1.0; // x_i <= 0
        }
        for i in n..m_in {
            let w = DVector::from_fn(n, |_, _| rng.uniform());
            a_in.row_mut(i).copy_from(&w.transpose()); // positive combos of the bounds
        }
        qp.a_in = a_in;
        qp.b_in = DVector::zeros(m_in);
        qp.gradient = -(&qp.hessian * DVector::from_element(n, 1.0));
        let s = solver.solve(&qp).expect("degenerate vertex");
        let what = format!("vertex case {case}");
        let x = DVector::from_column_slice(s.x);
        let reference = reference(&qp);
        assert_same_objective(s.objective, reference.objective, 1e-8, &what);
        assert_kkt(&qp, &s, 1e-8, &what);
        assert!(s.active_set.len() <= n, "{what}: independent working set");
        let _ = x;
    }
    // The textbook one: x <= 0, y <= 0, x + y <= 0 with the minimum at (1, 1).
    let mut qp = DenseQp::new(2);
    qp.hessian = DMatrix::identity(2, 2);
    qp.gradient = DVector::from_column_slice(&[-1.0, -1.0]);
    qp.a_in = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
    qp.b_in = DVector::zeros(3);
    let s = solver.solve(&qp).expect("vertex");
    assert!(s.x.iter().all(|v| v.abs() < 1e-12), "{:?}", s.x);
    assert_kkt(&qp, &s, 1e-12, "textbook vertex");
}

#[test]
fn infeasible_problems_are_reported() {
    let mut solver = ActiveSetSolver::new(2, 2, 2);
    // x <= 1 and -x <= -2.
    let mut qp = DenseQp::new(1);
    qp.hessian[(0, 0)] = 2.0;
    qp.gradient[0] = -4.0;
    qp.a_in = DMatrix::from_row_slice(2, 1, &[1.0, -1.0]);
    qp.b_in = DVector::from_column_slice(&[1.0, -2.0]);
    assert_eq!(solver.solve(&qp).err(), Some(QpError::Infeasible));
    // Inconsistent equalities x + y = 1, 2x + 2y = 3.
    let mut qp = DenseQp::new(2);
    qp.hessian = DMatrix::identity(2, 2);
    qp.a_eq = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 2.0, 2.0]);
    qp.b_eq = DVector::from_column_slice(&[1.0, 3.0]);
    assert_eq!(solver.solve(&qp).err(), Some(QpError::Infeasible));
    // An equality against an inequality: x + y = 1 and x + y <= 0.
    qp.a_eq = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
    qp.b_eq = DVector::from_column_slice(&[1.0]);
    qp.a_in = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
    qp.b_in = DVector::from_column_slice(&[0.0]);
    assert_eq!(solver.solve(&qp).err(), Some(QpError::Infeasible));
    // A zero row with a negative bound: 0 <= -1.
    let mut qp = DenseQp::new(2);
    qp.hessian = DMatrix::identity(2, 2);
    qp.a_in = DMatrix::zeros(1, 2);
    qp.b_in = DVector::from_column_slice(&[-1.0]);
    assert_eq!(solver.solve(&qp).err(), Some(QpError::Infeasible));
    // Random: a feasible problem plus a row that a nonnegative combination of two
    // others contradicts.
    let mut rng = Rng(53);
    for _ in 0..300 {
        let n = 2 + rng.below(20);
        let m_in = 2 + rng.below(2 * n);
        let m_eq = rng.below(n);
        let mut qp = random_qp(&mut rng, n, m_eq, m_in);
        let (i, j) = (rng.below(m_in), rng.below(m_in));
        let (wi, wj) = (rng.uniform() + 0.1, rng.uniform() + 0.1);
        let row = -(qp.a_in.row(i) * wi + qp.a_in.row(j) * wj);
        let b = -(qp.b_in[i] * wi + qp.b_in[j] * wj) - 0.1 - rng.uniform();
        qp.a_in = qp.a_in.clone().insert_row(m_in, 0.0);
        qp.a_in.row_mut(m_in).copy_from(&row);
        qp.b_in = qp.b_in.clone().push(b);
        assert_eq!(solver.solve(&qp).err(), Some(QpError::Infeasible));
        // And warm started from everything.
        let all: Vec<usize> = (0..=m_in).collect();
        assert_eq!(
            solver.solve_warm(&qp, &all).err(),
            Some(QpError::Infeasible)
        );
    }
}

#[test]
fn bad_input_and_iteration_cap() {
    let mut rng = Rng(61);
    let qp = random_qp(&mut rng, 10, 3, 20);
    let mut solver = ActiveSetSolver::new(10, 3, 20);
    let mut nan = qp.clone();
    nan.b_in[3] = f64::NAN;
    assert!(matches!(solver.solve(&nan), Err(QpError::InvalidInput(_))));
    let mut nan = qp.clone();
    nan.hessian[(2, 2)] = f64::INFINITY;
    assert!(matches!(solver.solve(&nan), Err(QpError::InvalidInput(_))));
    let mut bad = qp.clone();
    bad.b_eq = DVector::zeros(2);
    assert!(matches!(solver.solve(&bad), Err(QpError::InvalidInput(_))));
    let mut indefinite = qp.clone();
    indefinite.hessian = -DMatrix::identity(10, 10);
    assert!(matches!(
        solver.solve(&indefinite),
        Err(QpError::InvalidInput(_))
    ));
    let cold = solver.solve(&qp).expect("solved").iterations;
    assert!(cold >= 2, "needs a few iterations ({cold})");
    solver.settings_mut().max_iterations = 1;
    assert!(matches!(solver.solve(&qp), Err(QpError::Failed(_))));
    *solver.settings_mut() = ActiveSetSettings::default();
    assert!(solver.solve(&qp).is_ok());
    // The factor must match the size.
    let f = HessianFactor::from_hessian(&DMatrix::identity(3, 3), &ActiveSetSettings::default())
        .expect("identity");
    assert!(matches!(
        solver.solve_with_factor(&qp, &f, &[]),
        Err(QpError::InvalidInput(_))
    ));
}

#[test]
fn warm_start_gives_the_same_solution_in_no_more_iterations() {
    let (mut rng, mut solver) = seeded(71);
    let (mut cold_total, mut warm_total, mut cases, mut not_fewer) = (0, 0, 0, 0);
    for &n in &[5usize, 10, 20, 30, 40] {
        for _ in 0..60 {
            let m_eq = rng.below(n / 2 + 1);
            let m_in = n + rng.below(2 * n);
            let qp = random_qp(&mut rng, n, m_eq, m_in);
            let first = solver.solve(&qp).expect("solved");
            let active: Vec<usize> = first.active_set.to_vec();
            let obj = first.objective;
            // The exact working set: no iteration at all.
            let again = solver.solve_warm(&qp, &active).expect("warm");
            assert_eq!(again.iterations, 0);
            assert_same_objective(again.objective, obj, 1e-10, "same problem");
            // A slightly perturbed problem, the next tick.
            let mut next = qp.clone();
            next.gradient += rng.vector(n) * 1e-3;
            // Shift the feasible point by delta: still feasible.
            let delta = rng.vector(n) * 1e-3;
            next.b_in += &qp.a_in * &delta + rng.vector(m_in).map(|v| 1e-3 * v.abs());
            next.b_eq += &qp.a_eq * &delta;
            let cold = solver.solve(&next).expect("cold");
            let (cold_obj, cold_it) = (cold.objective, cold.iterations);
            let cold_x = cold.x.to_vec();
            let warm = solver.solve_warm(&next, &active).expect("warm");
            assert_same_objective(warm.objective, cold_obj, 1e-10, "warm vs cold");
            let dx = warm
                .x
                .iter()
                .zip(&cold_x)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(dx < 1e-8, "warm and cold solutions differ by {dx}");
            assert_kkt(&next, &warm, 1e-8, "warm");
            if warm.iterations > cold_it {
                not_fewer += 1;
            }
            cold_total += cold_it;
            warm_total += warm.iterations;
            cases += 1;
            // solve_from_last: warm from the working set just found.
            let last = solver.solve_from_last(&next).expect("from last");
            assert_eq!(last.iterations, 0);
        }
    }
    eprintln!("warm {warm_total} vs cold {cold_total} iterations over {cases} cases");
    assert_eq!(
        not_fewer, 0,
        "warm start took more iterations in {not_fewer} cases"
    );
}

#[test]
fn precomputed_factor_gives_the_same_answer() {
    let mut rng = Rng(83);
    let qp = random_qp(&mut rng, 30, 18, 40);
    let settings = ActiveSetSettings::default();
    let factor = HessianFactor::from_hessian(&qp.hessian, &settings).expect("SPD");
    assert_eq!(factor.n(), 30);
    assert_eq!(factor.regularization(), 0.0);
    let mut solver = ActiveSetSolver::new(30, 18, 40);
    let a = solver.solve(&qp).expect("solved");
    let (obj, x) = (a.objective, a.x.to_vec());
    let b = solver.solve_with_factor(&qp, &factor, &[]).expect("solved");
    assert_eq!(b.objective, obj);
    assert_eq!(b.x, &x[..]);
}

/// Zeroes each row of `a` but for (at most) three random entries.
fn keep_three_per_row(rng: &mut Rng, a: &mut DMatrix<f64>) {
    let n = a.ncols();
    for i in 0..a.nrows() {
        let keep = [rng.below(n), rng.below(n), rng.below(n)];
        for k in 0..n {
            if !keep.contains(&k) {
                a[(i, k)] = 0.0;
            }
        }
    }
}

/// Inequality rows with at most three nonzeros each (the CoM plan's ZMP rows
/// touch one spline of the horizon's): the solver then scans their nonzeros
/// only, and must find what clarabel finds.
#[test]
fn sparse_inequality_rows_match_clarabel() {
    let mut rng = Rng(211);
    let mut solver = ActiveSetSolver::new(2, 0, 0);
    let mut with_active = 0;
    let mut cases = 0;
    for &n in &[12usize, 20, 40] {
        for _ in 0..60 {
            let m_eq = rng.below(n / 2);
            let m_in = 3 * n;
            let mut qp = random_qp(&mut rng, n, m_eq, m_in);
            keep_three_per_row(&mut rng, &mut qp.a_in);
            // Feasible at a point of its own, a third of the rows tight there.
            let x0 = rng.vector(n);
            qp.b_eq = &qp.a_eq * &x0;
            let margins = DVector::from_fn(m_in, |_, _| {
                if rng.uniform() < 0.33 {
                    0.0
                } else {
                    rng.uniform()
                }
            });
            qp.b_in = &qp.a_in * &x0 + margins;
            let expected = reference(&qp);
            let s = solver.solve(&qp).expect("active set solves a feasible QP");
            let what = format!("sparse rows, n {n} m_eq {m_eq} m_in {m_in}");
            assert_same_objective(s.objective, expected.objective, 1e-8, &what);
            assert_kkt(&qp, &s, 1e-8, &what);
            with_active += usize::from(!s.active_set.is_empty());
            cases += 1;
        }
    }
    // The scan must have found violated rows, not only confirmed a free optimum.
    assert!(
        2 * with_active > cases,
        "{with_active} of {cases} with active rows"
    );
}

/// Equality rows with at most three nonzeros each (the CoM plan's junctions
/// touch two splines): the solver reads their nonzeros only when it brings
/// them into the working set, and must find what clarabel finds, with sparse
/// and with dense inequality rows.
#[test]
fn sparse_equality_rows_match_clarabel() {
    let mut rng = Rng(227);
    let mut solver = ActiveSetSolver::new(2, 0, 0);
    for &n in &[12usize, 20, 40] {
        for case in 0..40 {
            let m_eq = 1 + rng.below(n / 2);
            let m_in = 2 * n;
            let mut qp = random_qp(&mut rng, n, m_eq, m_in);
            keep_three_per_row(&mut rng, &mut qp.a_eq);
            if case % 2 == 0 {
                keep_three_per_row(&mut rng, &mut qp.a_in);
            }
            let x0 = rng.vector(n);
            qp.b_eq = &qp.a_eq * &x0;
            let margins = DVector::from_fn(m_in, |_, _| rng.uniform() - 0.2);
            qp.b_in = &qp.a_in * &x0 + margins.map(|v: f64| v.max(0.0));
            let expected = reference(&qp);
            let s = solver.solve(&qp).expect("active set solves a feasible QP");
            let what = format!("sparse equalities, n {n} m_eq {m_eq} m_in {m_in}");
            assert_same_objective(s.objective, expected.objective, 1e-8, &what);
            assert_kkt(&qp, &s, 1e-8, &what);
        }
    }
}

/// A sequence of problems that share the Hessian and `A_eq` (an SQP's
/// linearizations): with the equalities kept, every solve after the first
/// starts from their stored elimination and answers as a fresh solver does,
/// positive definite or regularized; off again, a problem with other
/// equalities is solved from scratch.
#[test]
fn kept_equalities_give_the_answers_of_fresh_solves() {
    let mut rng = Rng(223);
    for semidefinite in [false, true] {
        let (n, m_eq, m_in) = (24, 10, 40);
        let mut first = random_qp(&mut rng, n, m_eq, m_in);
        if semidefinite {
            let z = rng.matrix(n, n - m_eq);
            first.hessian = &z * z.transpose();
        }
        let settings = ActiveSetSettings::default();
        let factor = HessianFactor::from_hessian(&first.hessian, &settings).expect("factor");
        let mut kept = ActiveSetSolver::new(n, m_eq, m_in);
        kept.keep_equalities(true);
        let mut working_set: Vec<usize> = Vec::new();
        for round in 0..6 {
            let mut qp = first.clone();
            if round > 0 {
                let x0 = rng.vector(n);
                qp.b_eq = &qp.a_eq * &x0;
                qp.gradient = rng.vector(n) * 3.0;
                qp.a_in = rng.matrix(m_in, n);
                qp.b_in = &qp.a_in * &x0 + DVector::from_fn(m_in, |_, _| rng.uniform());
            }
            let expected = ActiveSetSolver::new(n, m_eq, m_in)
                .solve(&qp)
                .expect("fresh solve")
                .to_qp_solution();
            let s = kept
                .solve_with_factor(&qp, &factor, &working_set)
                .expect("kept solve");
            let what = format!("semidefinite {semidefinite}, round {round}");
            assert_same_objective(s.objective, expected.objective, 1e-9, &what);
            let dx = (DVector::from_column_slice(s.x) - &expected.x).amax();
            assert!(
                dx < 1e-7 * (1.0 + expected.x.amax()),
                "{what}: x differs by {dx}"
            );
            assert_kkt(&qp, &s, 1e-7, &what);
            working_set = s.active_set.to_vec();
        }
        kept.keep_equalities(false);
        let other = random_qp(&mut rng, n, m_eq, m_in);
        let expected = reference(&other);
        let s = kept
            .solve(&other)
            .expect("solved after the equalities changed");
        assert_same_objective(s.objective, expected.objective, 1e-8, "other equalities");
    }
}

#[test]
fn solves_do_not_allocate() {
    let mut rng = Rng(97);
    let qp = random_qp(&mut rng, 30, 18, 40);
    let small = random_qp(&mut rng, 12, 4, 20);
    let mut psd = random_qp(&mut rng, 10, 6, 12);
    let z = rng.matrix(10, 4);
    psd.hessian = &z * z.transpose();
    let mut solver = ActiveSetSolver::new(30, 18, 40);
    let settings = ActiveSetSettings::default();
    let factor = HessianFactor::from_hessian(&qp.hessian, &settings).expect("SPD");
    let mut refactor = HessianFactor::new(30);
    let active: Vec<usize> = solver.solve(&qp).expect("solved").active_set.to_vec();
    let mut kept = ActiveSetSolver::new(30, 18, 40);
    kept.keep_equalities(true);
    assert!(kept.solve_with_factor(&qp, &factor, &[]).is_ok());
    let mut sparse = qp.clone();
    for i in 0..40 {
        for k in 3..30 {
            sparse.a_in[(i, (i + k) % 30)] = 0.0;
        }
    }
    sparse.b_in = DVector::from_element(40, 10.0);
    // Sanity: the counter does see allocations.
    assert!(count(|| drop(std::hint::black_box(vec![1u8; 16]))) >= 1);
    let n = count(|| {
        for _ in 0..5 {
            assert!(solver.solve(&qp).is_ok());
            assert!(solver.solve_warm(&qp, &active).is_ok());
            assert!(solver.solve_from_last(&qp).is_ok());
            assert!(solver.solve_with_factor(&qp, &factor, &active).is_ok());
            assert!(kept.solve_with_factor(&qp, &factor, &active).is_ok());
            assert!(solver.solve(&sparse).is_ok());
            assert!(solver.solve(&small).is_ok());
            assert!(solver.solve(&psd).is_ok());
            assert!(refactor.factor(&qp.hessian, &settings).is_ok());
        }
    });
    assert_eq!(n, 0, "the solves allocated {n} times");
}
