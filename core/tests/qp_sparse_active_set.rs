//! The sparse primal-dual active-set method against clarabel (an
//! interior-point method nobody here wrote) on random sparse QPs with
//! equalities and inequalities, cold, warm from the solution's own working
//! set and warm from a wrong one; its fallback; an infeasible problem.

use quadcore::qp::sparse_active_set::{solve_sparse_warm, SparseActiveSetSettings};
use quadcore::qp::{solve_sparse, QpError, QpSettings, SparseQp};

/// A small deterministic generator (xorshift), so the cases are the same every run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
    fn index(&mut self, n: usize) -> usize {
        ((self.next() * n as f64) as usize).min(n - 1)
    }
}

/// A banded problem like a horizon's: each row touches a few neighbouring
/// variables; the inequalities hold at a point of their own with a third
/// of them tight there, so the optimum has rows active.
fn random_problem(rng: &mut Rng, n: usize, meq: usize, min: usize) -> SparseQp {
    let mut qp = SparseQp::new(n);
    for i in 0..n {
        qp.least_squares(&[(i, 1.0)], rng.uniform(-2.0, 2.0), rng.uniform(0.1, 5.0));
        if i + 1 < n && rng.next() < 0.5 {
            let j = i + 1;
            qp.least_squares(&[(i, 1.0), (j, -1.0)], 0.0, rng.uniform(0.0, 1.0));
        }
    }
    let x0: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
    let row = |rng: &mut Rng| {
        let at = rng.index(n);
        let width = 1 + rng.index(4);
        let entries: Vec<(usize, f64)> = (at..(at + width).min(n))
            .map(|c| (c, rng.uniform(-1.0, 1.0)))
            .collect();
        let value: f64 = entries.iter().map(|&(c, v)| v * x0[c]).sum();
        (entries, value)
    };
    for _ in 0..meq {
        let (e, v) = row(rng);
        qp.equality(&e, v);
    }
    for _ in 0..min {
        let (e, v) = row(rng);
        let margin = if rng.next() < 0.33 {
            0.0
        } else {
            rng.uniform(0.0, 0.5)
        };
        qp.inequality(&e, v + margin);
    }
    qp
}

/// Clarabel at a tighter tolerance than its default (whose 1e-7 leaves
/// these optima 4e-5 off in x).
fn reference(qp: &SparseQp) -> Vec<f64> {
    let tight = QpSettings {
        tolerance: 1e-11,
        max_iterations: 300,
        ..QpSettings::default()
    };
    let s = solve_sparse(qp, &tight).expect("clarabel solves it");
    s.x.iter().copied().collect()
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn matches_clarabel_cold_and_warm() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let settings = SparseActiveSetSettings::default();
    let (mut active_rows, mut fell_back) = (0, 0);
    for case in 0..40 {
        let n = 20 + rng.index(60);
        let qp = random_problem(&mut rng, n, n / 4, n);
        let expected = reference(&qp);
        let cold = solve_sparse_warm(&qp, &[], &[], &settings).expect("solved");
        // Where the set does not settle clarabel answers, at its default
        // tolerance.
        fell_back += usize::from(cold.fell_back);
        let tolerance = if cold.fell_back { 1e-4 } else { 1e-6 };
        let off = distance(&cold.x, &expected);
        assert!(off < tolerance, "case {case}: cold {off:e} from clarabel");
        assert!(qp.violation(&cold.x) < 1e-7, "case {case}: feasible");
        active_rows += cold.active.iter().filter(|&&a| a).count();
        // From its own working set: one factorization, the same point
        // (from clarabel's tight rows, a few, to the optimum).
        let again = solve_sparse_warm(&qp, &cold.active, &[], &settings).expect("solved");
        assert!(!again.fell_back, "case {case}");
        if cold.fell_back {
            assert!(again.iterations <= 6, "case {case}: {}", again.iterations);
            assert!(distance(&again.x, &expected) < 1e-6, "case {case}");
        } else {
            assert_eq!(again.iterations, 1, "case {case}");
            assert!(distance(&again.x, &cold.x) < 1e-9, "case {case}");
        }
        // From a wrong one (a fifth of the rows flipped): the same optimum.
        let wrong: Vec<bool> = cold
            .active
            .iter()
            .map(|&a| if rng.next() < 0.2 { !a } else { a })
            .collect();
        let warm = solve_sparse_warm(&qp, &wrong, &[], &settings).expect("solved");
        fell_back += usize::from(warm.fell_back);
        let tolerance = if warm.fell_back { 1e-4 } else { 1e-6 };
        let off = distance(&warm.x, &expected);
        assert!(off < tolerance, "case {case}: warm {off:e} from clarabel");
    }
    assert!(
        active_rows > 40 * 5,
        "the cases have active rows ({active_rows})"
    );
    // Random problems far from their start are where the method can swap
    // rows for ever; it gives up early (9 of these 80 starts; 17 with full
    // steps) and clarabel answers. A method that never settled fails here.
    assert!(fell_back <= 12, "{fell_back} of 80 starts did not settle");
}

#[test]
fn falls_back_to_clarabel_when_the_set_does_not_settle() {
    let mut rng = Rng(12345);
    let qp = random_problem(&mut rng, 40, 10, 40);
    let capped = SparseActiveSetSettings {
        max_iterations: 1,
        ..SparseActiveSetSettings::default()
    };
    let s = solve_sparse_warm(&qp, &[], &[], &capped).expect("solved");
    assert!(
        s.fell_back,
        "one factorization from an empty set cannot settle here"
    );
    assert!(distance(&s.x, &reference(&qp)) < 1e-4);
    // Its working set, read off clarabel's solution, starts the next solve right.
    let next = solve_sparse_warm(&qp, &s.active, &[], &SparseActiveSetSettings::default())
        .expect("solved");
    assert!(!next.fell_back);
    assert!(next.iterations <= 2, "{} factorizations", next.iterations);
}

#[test]
fn contradicting_rows_are_infeasible_not_a_compromise() {
    // x <= -1 and x >= 1: both rows held as equalities factor (regularized)
    // to x = 0 with positive multipliers; the solver must not return it.
    let mut qp = SparseQp::new(2);
    qp.least_squares(&[(0, 1.0)], 0.0, 1.0);
    qp.least_squares(&[(1, 1.0)], 0.0, 1.0);
    qp.inequality(&[(0, 1.0)], -1.0);
    qp.inequality(&[(0, -1.0)], -1.0);
    let r = solve_sparse_warm(&qp, &[true, true], &[], &SparseActiveSetSettings::default());
    assert_eq!(r, Err(QpError::Infeasible));
}

#[test]
fn refuses_non_finite_input() {
    let mut qp = SparseQp::new(2);
    qp.least_squares(&[(0, 1.0)], f64::NAN, 1.0);
    let r = solve_sparse_warm(&qp, &[], &[], &SparseActiveSetSettings::default());
    assert!(matches!(r, Err(QpError::InvalidInput(_))));
}
