//! The SQP loop: linearize the ZMP constraints at the iterate, solve the convex
//! QP (cost Hessian only: the indefinite constraint Hessian [2-18] is dropped),
//! repeat until no sample moves (docs/ALGORITHMS.md 3.6).

use nalgebra::{DMatrix, DVector};

use super::hermite::HermiteMap;
use super::problem::{
    base_problem, first_stance_start, layout, sample_state, sample_windows, splines_from,
    warm_rows, zmp_row_tags, zmp_rows, Linearization, RowTag, Sample, SparseRows, Variables,
};
use super::zmp::outside_distance;
use super::{ComOptions, ComPlan, ComPlanError, ComSegment, ComState, PathReference, QpBackend};
use crate::qp::{self, active_set, DenseQp, QpError, QpSettings};

fn check_input(
    segments: &[ComSegment],
    initial: &ComState,
    reference: &PathReference,
) -> Result<(), ComPlanError> {
    if segments.is_empty() {
        return Err(ComPlanError::InvalidInput(
            "the horizon has no segments".into(),
        ));
    }
    for (k, s) in segments.iter().enumerate() {
        if !(s.duration.is_finite() && s.duration > 1e-4) {
            return Err(ComPlanError::InvalidInput(format!(
                "segment {k} has duration {} s",
                s.duration
            )));
        }
        if s.edges
            .iter()
            .any(|(d, r)| !(d.x.is_finite() && d.y.is_finite() && r.is_finite()))
        {
            return Err(ComPlanError::InvalidInput(format!(
                "segment {k} has a non-finite polygon edge"
            )));
        }
    }
    let finite = |v: &nalgebra::Vector3<f64>| v.iter().all(|x| x.is_finite());
    if !(finite(&initial.p) && finite(&initial.v) && finite(&initial.a)) {
        return Err(ComPlanError::InvalidInput(
            "the initial CoM state is not finite".into(),
        ));
    }
    let r = reference;
    if ![
        r.start.x, r.start.y, r.yaw, r.v_ref.x, r.v_ref.y, r.omega_z, r.height,
    ]
    .iter()
    .all(|x| x.is_finite())
        || r.height <= 0.0
    {
        return Err(ComPlanError::InvalidInput(
            "the path reference (start, command, height > 0) is not finite".into(),
        ));
    }
    Ok(())
}

/// Largest movement of the CoM over the samples between two iterates (m).
fn step_size(vars: &Variables, samples: &[Sample], a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    samples
        .iter()
        .map(|s| {
            let blk = vars.block[s.segment].unwrap_or(0);
            (sample_state(a, blk, s.t).0 - sample_state(b, blk, s.t).0).amax()
        })
        .fold(0.0, f64::max)
}

/// Largest softening used, as distance outside the polygon (m): at the samples,
/// and between them in the softened start of the horizon, where the dense
/// refinement adds no hard samples (on a grid eight times finer than the samples).
fn zmp_slack(
    segments: &[ComSegment],
    vars: &Variables,
    samples: &[Sample],
    x: &DVector<f64>,
    g0: f64,
) -> f64 {
    let mut worst: f64 = 0.0;
    let soft_until = samples
        .iter()
        .filter(|s| s.slack.is_some())
        .map(|s| s.time)
        .fold(f64::NEG_INFINITY, f64::max);
    for (i, s) in samples.iter().enumerate() {
        let blk = vars.block[s.segment].unwrap_or(0);
        let mut check = |t: f64| {
            let (p, a) = sample_state(x, blk, t);
            for (d, r) in &segments[s.segment].edges {
                worst = worst.max(outside_distance(d, *r, &p, &a, g0));
            }
        };
        check(s.t);
        let next = samples.get(i + 1).filter(|n| n.segment == s.segment);
        if let Some(n) = next {
            if s.time < soft_until {
                for j in 1..8 {
                    check(s.t + (n.t - s.t) * j as f64 / 8.0);
                }
            }
        }
    }
    worst
}

/// `x - A^+ (A x - b)`: the nearest point that meets `A x = b` exactly (to rounding).
fn project_onto_equalities(
    a: &nalgebra::DMatrix<f64>,
    b: &DVector<f64>,
    x: &DVector<f64>,
) -> DVector<f64> {
    if a.nrows() == 0 {
        return x.clone();
    }
    let r = a * x - b;
    let gram = a * a.transpose();
    match gram.clone().cholesky() {
        Some(ch) => x - a.transpose() * ch.solve(&r),
        None => match gram.svd(true, true).solve(&r, 1e-12) {
            Ok(y) => x - a.transpose() * y,
            Err(_) => x.clone(),
        },
    }
}

struct Solved {
    x: DVector<f64>,
    iterations: usize,
    n_in: usize,
    /// The tags of the rows active at the last QP's optimum, by time.
    active_rows: Vec<RowTag>,
}

/// Times between the samples where the ZMP leaves its polygon by more than
/// `tol` (local maxima of the violation on a grid `density` times finer),
/// outside the softened start of the horizon.
fn dense_violations(
    segments: &[ComSegment],
    vars: &Variables,
    samples: &[Sample],
    x: &DVector<f64>,
    g0: f64,
    density: usize,
    tol: f64,
) -> Vec<Sample> {
    let soft_until = samples
        .iter()
        .filter(|s| s.slack.is_some())
        .map(|s| s.time)
        .fold(f64::NEG_INFINITY, f64::max);
    let mut out = Vec::new();
    for (k, seg) in segments.iter().enumerate() {
        let Some(blk) = vars.block[k] else { continue };
        let per_seg = samples.iter().filter(|s| s.segment == k).count().max(2) - 1;
        let n = per_seg * density;
        let viol = |t: f64| {
            let (p, a) = sample_state(x, blk, t);
            seg.edges
                .iter()
                .map(|(d, r)| outside_distance(d, *r, &p, &a, g0))
                .fold(0.0, f64::max)
        };
        let values: Vec<f64> = (0..=n)
            .map(|j| viol(seg.duration * j as f64 / n as f64))
            .collect();
        for j in 1..n {
            let t = seg.duration * j as f64 / n as f64;
            let time = vars.segment_start[k] + t;
            if values[j] > tol
                && values[j] >= values[j - 1]
                && values[j] >= values[j + 1]
                && time > soft_until
            {
                out.push(Sample {
                    segment: k,
                    t,
                    time,
                    slack: None,
                });
            }
        }
    }
    out
}

/// `top` over `bottom` (the same number of columns).
fn stack_rows(top: &DMatrix<f64>, bottom: &DMatrix<f64>) -> DMatrix<f64> {
    let m0 = top.nrows();
    DMatrix::from_fn(m0 + bottom.nrows(), top.ncols(), |i, k| {
        if i < m0 {
            top[(i, k)]
        } else {
            bottom[(i - m0, k)]
        }
    })
}

fn stack_values(top: &DVector<f64>, bottom: &DVector<f64>) -> DVector<f64> {
    let m0 = top.len();
    DVector::from_fn(m0 + bottom.len(), |i, _| {
        if i < m0 {
            top[i]
        } else {
            bottom[i - m0]
        }
    })
}

/// The QP over the spline coefficients: the base problem with the ZMP rows
/// `za x <= zb` after its own inequalities.
fn with_rows(base: &DenseQp, zmp: &SparseRows, n: usize) -> DenseQp {
    let (za, zb) = zmp.to_dense(n);
    DenseQp {
        a_in: stack_rows(&base.a_in, &za),
        b_in: stack_values(&base.b_in, &zb),
        ..base.clone()
    }
}

#[allow(clippy::too_many_arguments)]
fn run_sqp(
    segments: &[ComSegment],
    vars: &Variables,
    samples: &[Sample],
    base: &DenseQp,
    base_tags: &[RowTag],
    initial: &ComState,
    options: &ComOptions,
    height: f64,
    warm: Option<(&ComPlan, f64)>,
) -> Result<Solved, QpError> {
    let settings = QpSettings::default();
    // The cost, and with it the Hessian's factor, is the same for every
    // linearization: factored once. Each QP starts from the working set of
    // the one before (the base rows keep their indices, and the ZMP rows
    // theirs: refinement samples are appended), so after the first only the
    // rows that the new linearization moves change.
    // The active set solves in junction states (hermite.rs): the same QP
    // without the junction equalities, in about half the variables.
    let (hermite, mut reduced) = (options.backend == QpBackend::ActiveSet)
        .then(|| {
            let start = first_stance_start(segments, vars, initial, options.gravity);
            HermiteMap::reduced(segments, vars, start, base)
        })
        .flatten()
        .unzip();
    let mut solver = reduced.as_ref().map(|r| {
        // Sized for the base rows, the samples' ZMP rows and a round of
        // refinement samples: each growth fills the row buffers anew.
        let zmp: usize = samples
            .iter()
            .map(|s| segments[s.segment].edges.len())
            .sum();
        let rows = base.a_in.nrows() + zmp + zmp / 8;
        let mut solver = active_set::ActiveSetSolver::new(r.hessian.nrows(), r.a_eq.nrows(), rows);
        solver.keep_equalities(true);
        solver
    });
    let factor = match (&solver, &reduced) {
        (Some(s), Some(r)) => {
            active_set::HessianFactor::from_hessian(&r.hessian, s.settings()).ok()
        }
        _ => None,
    };
    // The base rows over the states, once: only the ZMP rows change.
    let base_rows = hermite.as_ref().map(|h| {
        let m0 = base.a_in.nrows();
        let (mut a, mut b) = (DMatrix::zeros(m0, h.n), DVector::zeros(m0));
        h.inequalities_into(
            &SparseRows::of_dense(&base.a_in, &base.b_in),
            0,
            &mut a,
            &mut b,
        );
        (a, b)
    });
    // The tags of every row for the samples, the first QP's rows: a
    // re-plan starts that QP from the rows that held in the plan before
    // (the same bound within half a sample spacing), not from none (the
    // dual method then adds them one by one, each a pass over every row:
    // 45 for the static walk's first QP, 64 for the gallop's).
    let row_tags = |zmp_samples: &[Sample]| {
        let mut tags = base_tags.to_vec();
        zmp_row_tags(segments, zmp_samples, &sample_windows(samples), &mut tags);
        tags
    };
    let mut working_set: Vec<usize> = match (warm, &solver) {
        (Some((plan, shift)), Some(_)) if !plan.active_rows.is_empty() => {
            warm_rows(&row_tags(samples), &plan.active_rows, shift)
        }
        _ => Vec::new(),
    };
    // How many of the ZMP samples the last active-set solve had rows for.
    let mut solved_samples = None;
    let mut iterate: Option<DVector<f64>> = None;
    let mut iterations = 0;
    let mut n_in = 0;
    // ZMP rows at the samples, plus the times the dense check adds.
    let mut zmp_samples = samples.to_vec();
    let mut refinements = 0;
    let cap = options.max_iterations.max(1) + options.max_refinements;
    while iterations < cap {
        let at = match (&iterate, warm) {
            (Some(x), _) => Linearization::Iterate(x),
            (None, Some((plan, shift))) => Linearization::Plan(plan, shift),
            (None, None) => Linearization::InvertedPendulum,
        };
        let zmp = zmp_rows(segments, vars, &zmp_samples, at, height, options.gravity);
        n_in = base.a_in.nrows() + zmp.len();
        let sol = match (
            solver.as_mut(),
            factor.as_ref(),
            reduced.as_mut(),
            &hermite,
            &base_rows,
        ) {
            // The active set, falling back to clarabel should it fail numerically.
            (Some(solver), Some(factor), Some(reduced), Some(hermite), Some((a0, b0))) => {
                // The base rows (copied where the row count changed), then
                // this linearization's ZMP rows.
                let m0 = a0.nrows();
                if reduced.a_in.nrows() != n_in {
                    reduced.a_in = DMatrix::zeros(n_in, hermite.n);
                    reduced.a_in.rows_mut(0, m0).copy_from(a0);
                    reduced.b_in = DVector::zeros(n_in);
                    reduced.b_in.rows_mut(0, m0).copy_from(b0);
                }
                hermite.inequalities_into(&zmp, m0, &mut reduced.a_in, &mut reduced.b_in);
                match solver.solve_with_factor(reduced, factor, &working_set) {
                    Ok(s) => {
                        solved_samples = Some(zmp_samples.len());
                        working_set.clear();
                        working_set.extend_from_slice(s.active_set);
                        let mut sol = s.to_qp_solution();
                        sol.x = hermite.coefficients(sol.x.as_slice());
                        sol
                    }
                    Err(QpError::Failed(_)) | Err(QpError::InvalidInput(_)) => {
                        solved_samples = None;
                        working_set.clear();
                        qp::solve(&with_rows(base, &zmp, vars.n), &settings)?
                    }
                    Err(e) => return Err(e),
                }
            }
            // clarabel chosen, or a Hessian the active set could not factor.
            _ => {
                solved_samples = None;
                qp::solve(&with_rows(base, &zmp, vars.n), &settings)?
            }
        };
        iterations += 1;
        let step = iterate
            .as_ref()
            .map(|prev| step_size(vars, samples, prev, &sol.x));
        let converged = step.is_some_and(|s| s < options.step_tolerance);
        // Near the answer: a step within ten tolerances, or the first QP of
        // a warm start (linearized at the plan before).
        let near = step.map_or(warm.is_some(), |s| s < 10.0 * options.step_tolerance);
        // The dense check runs after every QP near the answer, not only once
        // the SQP has converged: the times it adds then shape the iterations
        // still to come instead of starting a round of their own (each round
        // took two more QPs: one to move, one to confirm). Far from it (a
        // cold start's first steps) the rounds would be spent on times the
        // answer does not need: the gallop planned from standing ended 4 mm
        // outside its support between samples.
        let mut refined = false;
        if refinements < options.max_refinements && (near || converged) {
            let extra: Vec<Sample> = dense_violations(
                segments,
                vars,
                samples,
                &sol.x,
                options.gravity,
                8,
                options.dense_tolerance,
            )
            .into_iter()
            .filter(|e| {
                !zmp_samples
                    .iter()
                    .any(|s| s.segment == e.segment && (s.t - e.t).abs() < 1e-9)
            })
            .collect();
            if !extra.is_empty() {
                zmp_samples.extend(extra);
                refinements += 1;
                refined = true;
            }
        }
        iterate = Some(sol.x);
        if !refined && (converged || iterations >= options.max_iterations.max(1) + refinements) {
            break;
        }
    }
    let active_rows = solved_samples.map_or_else(Vec::new, |k| {
        let tags = row_tags(&zmp_samples[..k]);
        let mut active: Vec<RowTag> = working_set
            .iter()
            .filter_map(|&i| tags.get(i).copied())
            .collect();
        active.sort_by(|a, b| a.time.total_cmp(&b.time));
        active
    });
    Ok(Solved {
        x: iterate.unwrap_or_else(|| DVector::zeros(vars.n)),
        iterations,
        n_in,
        active_rows,
    })
}

/// Optimizes the CoM motion over `segments` from `initial` (docs/ALGORITHMS.md section 3).
///
/// The first `soft_fraction` of the ZMP samples are softened (docs/ALGORITHMS.md 3.5); should the
/// QP still be infeasible, every sample is softened and the plan says so.
pub fn plan_com(
    segments: &[ComSegment],
    initial: &ComState,
    reference: &PathReference,
    options: &ComOptions,
) -> Result<ComPlan, ComPlanError> {
    plan_com_warm(segments, initial, reference, options, None)
}

/// [`plan_com`] warm-started from a previous plan shifted by `shift` seconds
/// (its horizon time `t + shift` corresponds to the new plan's `t`): the first
/// SQP iteration linearizes there instead of at the inverted pendulum.
pub fn plan_com_warm(
    segments: &[ComSegment],
    initial: &ComState,
    reference: &PathReference,
    options: &ComOptions,
    warm: Option<(&ComPlan, f64)>,
) -> Result<ComPlan, ComPlanError> {
    check_input(segments, initial, reference)?;
    let g0 = options.gravity;
    let mut fully_softened = false;
    let attempt = |all_soft: bool| {
        // The fully softened retry also drops the hard bound on the height band.
        let relaxed = ComOptions {
            max_height_deviation: f64::INFINITY,
            ..*options
        };
        let options = if all_soft { &relaxed } else { options };
        let (vars, samples) = layout(segments, options, all_soft);
        let (base, base_tags) =
            base_problem(segments, &vars, &samples, initial, reference, options);
        let n_eq = (base.a_eq.clone(), base.b_eq.clone());
        run_sqp(
            segments,
            &vars,
            &samples,
            &base,
            &base_tags,
            initial,
            options,
            reference.height,
            warm,
        )
        .map(|s| (vars, samples, s, n_eq))
    };
    let (vars, samples, solved, base_eq) = match attempt(false) {
        Ok(r) => r,
        Err(QpError::Infeasible) | Err(QpError::Failed(_)) => {
            fully_softened = true;
            attempt(true).map_err(|e| ComPlanError::Solver(e.to_string()))?
        }
        Err(e) => return Err(ComPlanError::Solver(e.to_string())),
    };
    // The QP meets the equalities to its tolerance; junctions must hold to
    // rounding, so project onto them (a least-norm correction of ~1e-9).
    let x = &project_onto_equalities(&base_eq.0, &base_eq.1, &solved.x);
    let splines = splines_from(segments, &vars, x, initial, g0);
    if splines
        .iter()
        .any(|s| s.coeffs.iter().flatten().any(|c| !c.is_finite()))
    {
        return Err(ComPlanError::Solver("the solution is not finite".into()));
    }
    Ok(ComPlan {
        splines,
        gravity: g0,
        iterations: solved.iterations,
        zmp_slack: zmp_slack(segments, &vars, &samples, x, g0),
        height_slack: x[vars.eps_z].max(0.0),
        fully_softened,
        n_variables: vars.n,
        n_equalities: base_eq.0.nrows(),
        n_inequalities: solved.n_in,
        active_rows: solved.active_rows,
    })
}
