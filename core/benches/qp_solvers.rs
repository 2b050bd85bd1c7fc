//! Per-solve cost of the dense active-set solver (cold, and warm started from the
//! previous solve's active set on a slightly perturbed problem) against clarabel
//! (`quadcore::qp::solve`, cold, default tuning) on WBC-size (30 vars, 18 eq,
//! 40 ineq) and CoM-size (40 vars, 15 eq, 90 ineq) random feasible QPs with dense
//! SPD Hessians. Prints one JSON line per problem and solver (median and p99 in us).
//!
//! Also writes the problems (and the active-set objectives) to
//! `$CARGO_TARGET_DIR/qp_problems.json` (default `target/`) for
//! `tests/reference/bench_qp.py`, which times DAQP on the same problems.
//!
//! `cargo bench -p quadcore --bench qp_solvers`

use std::hint::black_box;
use std::time::Instant;

use nalgebra::DMatrix;
use quadcore::qp::active_set::{ActiveSetSolver, HessianFactor};
use quadcore::qp::{self, DenseQp, QpSettings};
use serde_json::json;

const PROBLEMS: usize = 50;

#[path = "../tests/support/rng.rs"]
mod rng;
use rng::SplitMix64 as Rng;
#[path = "../tests/support/qp_fixture.rs"]
mod qp_fixture;
use qp_fixture::{feasible_qp, RandomMatrices};

/// A random feasible QP with a dense SPD Hessian (condition about 1e2-1e3), a third
/// of the inequalities tight at the feasible point, and its next-tick perturbation
/// (gradient and feasible point moved by 1e-3).
fn problem_pair(rng: &mut Rng, n: usize, m_eq: usize, m_in: usize) -> (DenseQp, DenseQp) {
    let qp = feasible_qp(rng, n, m_eq, m_in, |m| {
        &m * m.transpose() / n as f64 + DMatrix::identity(n, n) * 0.01
    });
    let mut next = qp.clone();
    let delta = rng.vector(n) * 1e-3;
    next.gradient += rng.vector(n) * 1e-3;
    next.b_eq += &qp.a_eq * &delta;
    next.b_in += &qp.a_in * &delta;
    (qp, next)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

/// Times each call of `f(i)` (i cycling over the problems) and returns (median, p99) in us.
fn time<F: FnMut(usize)>(samples: usize, mut f: F) -> (f64, f64) {
    for i in 0..samples / 10 + PROBLEMS {
        f(i % PROBLEMS);
    }
    let mut us = Vec::with_capacity(samples);
    for s in 0..samples {
        let t = Instant::now();
        f(s % PROBLEMS);
        us.push(t.elapsed().as_secs_f64() * 1e6);
    }
    us.sort_by(f64::total_cmp);
    (percentile(&us, 0.5), percentile(&us, 0.99))
}

fn print(problem: &str, solver: &str, (median, p99): (f64, f64), iterations: f64) {
    println!(
        "{}",
        json!({
            "problem": problem,
            "solver": solver,
            "median_us": (median * 100.0).round() / 100.0,
            "p99_us": (p99 * 100.0).round() / 100.0,
            "mean_iterations": (iterations * 10.0).round() / 10.0,
        })
    );
}

fn qp_json(qp: &DenseQp) -> serde_json::Value {
    let rows = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|r| m.row(r).iter().copied().collect())
            .collect()
    };
    json!({
        "H": rows(&qp.hessian),
        "g": qp.gradient.as_slice(),
        "A_eq": rows(&qp.a_eq),
        "b_eq": qp.b_eq.as_slice(),
        "A_in": rows(&qp.a_in),
        "b_in": qp.b_in.as_slice(),
    })
}

fn main() {
    let mut exported = Vec::new();
    let mut rng = Rng(2024);
    for (name, n, m_eq, m_in) in [("wbc", 30, 18, 40), ("com", 40, 15, 90)] {
        let pairs: Vec<(DenseQp, DenseQp)> = (0..PROBLEMS)
            .map(|_| problem_pair(&mut rng, n, m_eq, m_in))
            .collect();
        let mut solver = ActiveSetSolver::new(n, m_eq, m_in);
        // Reference answers and the warm-start sets.
        let mut active = Vec::new();
        let (mut cold_it, mut warm_it) = (0usize, 0usize);
        let mut records = Vec::new();
        for (base, next) in &pairs {
            let s = solver.solve(base).expect("active set solves the base");
            let base_obj = s.objective;
            let set = s.active_set.to_vec();
            let cold = solver.solve(next).expect("active set solves the next");
            let next_obj = cold.objective;
            cold_it += cold.iterations;
            let warm = solver.solve_warm(next, &set).expect("warm");
            warm_it += warm.iterations;
            assert!((warm.objective - next_obj).abs() <= 1e-8 * (1.0 + next_obj.abs()));
            let c = qp::solve(next, &QpSettings::default()).expect("clarabel");
            assert!(
                (c.objective - next_obj).abs() <= 1e-5 * (1.0 + next_obj.abs()),
                "clarabel {} vs active set {next_obj}",
                c.objective
            );
            records.push(json!({
                "base": qp_json(base),
                "next": qp_json(next),
                "base_objective": base_obj,
                "next_objective": next_obj,
                "base_active": set,
            }));
            active.push(set);
        }
        let k = PROBLEMS as f64;
        let cold = time(20_000, |i| {
            black_box(solver.solve(black_box(&pairs[i].1)).is_ok());
        });
        print(name, "active_set_cold", cold, cold_it as f64 / k);
        let warm = time(20_000, |i| {
            black_box(
                solver
                    .solve_warm(black_box(&pairs[i].1), &active[i])
                    .is_ok(),
            );
        });
        print(name, "active_set_warm", warm, warm_it as f64 / k);
        // The WBC use: H constant across levels, factored once.
        let factors: Vec<HessianFactor> = pairs
            .iter()
            .map(|(_, next)| {
                HessianFactor::from_hessian(&next.hessian, solver.settings()).expect("SPD")
            })
            .collect();
        let mut scratch = HessianFactor::new(n);
        let settings_as = *solver.settings();
        let factor = time(20_000, |i| {
            black_box(
                scratch
                    .factor(black_box(&pairs[i].1.hessian), &settings_as)
                    .is_ok(),
            );
        });
        print(name, "hessian_factor_only", factor, 0.0);
        let factored = time(20_000, |i| {
            black_box(
                solver
                    .solve_with_factor(black_box(&pairs[i].1), &factors[i], &[])
                    .is_ok(),
            );
        });
        print(
            name,
            "active_set_cold_given_factor",
            factored,
            cold_it as f64 / k,
        );
        let mut c_it = 0.0;
        let settings = QpSettings::default();
        for (_, next) in &pairs {
            c_it += qp::solve(next, &settings).expect("clarabel").iterations as f64;
        }
        let clarabel = time(1_000, |i| {
            black_box(qp::solve(black_box(&pairs[i].1), &settings).is_ok());
        });
        print(name, "clarabel_cold", clarabel, c_it / k);
        exported.push(json!({
            "problem": name,
            "n": n, "m_eq": m_eq, "m_in": m_in,
            "active_set_cold_median_us": cold.0,
            "active_set_warm_median_us": warm.0,
            "clarabel_cold_median_us": clarabel.0,
            "pairs": records,
        }));
    }
    let dir = std::env::var("CARGO_TARGET_DIR")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../target").to_string());
    let path = std::path::Path::new(&dir).join("qp_problems.json");
    let written = std::fs::create_dir_all(&dir)
        .and_then(|_| std::fs::write(&path, serde_json::to_string(&exported).unwrap_or_default()));
    match written {
        Ok(()) => eprintln!("problems written to {}", path.display()),
        Err(e) => eprintln!("could not write {}: {e}", path.display()),
    }
}
