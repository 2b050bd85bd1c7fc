//! The SQP loop: linearize the ZMP constraints at the iterate, solve the convex
//! QP (cost Hessian only: the indefinite constraint Hessian [2-18] is dropped),
//! repeat until no sample moves (ALGORITHMS.md 3.6).

use nalgebra::DVector;

use super::problem::{
    base_problem, layout, sample_state, splines_from, zmp_rows, Linearization, Sample, Variables,
};
use super::zmp::edge_constraint;
use super::{ComOptions, ComPlan, ComPlanError, ComSegment, ComState, PathReference};
use crate::qp::{self, DenseQp, QpError, QpSettings};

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

/// Largest softening used, as distance outside the polygon (m), at the samples.
fn zmp_slack(
    segments: &[ComSegment],
    vars: &Variables,
    samples: &[Sample],
    x: &DVector<f64>,
    g0: f64,
) -> f64 {
    let mut worst: f64 = 0.0;
    for s in samples {
        let blk = vars.block[s.segment].unwrap_or(0);
        let (p, a) = sample_state(x, blk, s.t);
        let w = (g0 + a.z).max(1e-6);
        for (d, r) in &segments[s.segment].edges {
            let h = edge_constraint(d, *r, &p, &a, g0);
            if h < 0.0 {
                worst = worst.max(-h / w);
            }
        }
    }
    worst
}

struct Solved {
    x: DVector<f64>,
    iterations: usize,
    n_in: usize,
}

fn run_sqp(
    segments: &[ComSegment],
    vars: &Variables,
    samples: &[Sample],
    base: &DenseQp,
    options: &ComOptions,
    height: f64,
    warm: Option<(&ComPlan, f64)>,
) -> Result<Solved, QpError> {
    let settings = QpSettings::default();
    let mut iterate: Option<DVector<f64>> = None;
    let mut iterations = 0;
    let mut n_in = 0;
    while iterations < options.max_iterations.max(1) {
        let at = match (&iterate, warm) {
            (Some(x), _) => Linearization::Iterate(x),
            (None, Some((plan, shift))) => Linearization::Plan(plan, shift),
            (None, None) => Linearization::InvertedPendulum,
        };
        let (za, zb) = zmp_rows(segments, vars, samples, at, height, options.gravity);
        let mut qp = base.clone();
        let m0 = qp.a_in.nrows();
        qp.a_in = qp.a_in.clone().resize_vertically(m0 + za.nrows(), 0.0);
        qp.a_in.rows_mut(m0, za.nrows()).copy_from(&za);
        qp.b_in = qp.b_in.clone().resize_vertically(m0 + zb.len(), 0.0);
        qp.b_in.rows_mut(m0, zb.len()).copy_from(&zb);
        n_in = qp.a_in.nrows();
        let sol = qp::solve(&qp, &settings)?;
        iterations += 1;
        let done = iterate
            .as_ref()
            .map(|prev| step_size(vars, samples, prev, &sol.x) < options.step_tolerance)
            .unwrap_or(false);
        iterate = Some(sol.x);
        if done {
            break;
        }
    }
    Ok(Solved {
        x: iterate.unwrap_or_else(|| DVector::zeros(vars.n)),
        iterations,
        n_in,
    })
}

/// Optimizes the CoM motion over `segments` from `initial` (ALGORITHMS.md section 3).
///
/// The first `soft_fraction` of the ZMP samples are softened [3.5]; should the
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
        let (vars, samples) = layout(segments, options, all_soft);
        let base = base_problem(segments, &vars, &samples, initial, reference, options);
        let n_eq = base.a_eq.nrows();
        run_sqp(
            segments,
            &vars,
            &samples,
            &base,
            options,
            reference.height,
            warm,
        )
        .map(|s| (vars, samples, s, n_eq))
    };
    let (vars, samples, solved, n_eq) = match attempt(false) {
        Ok(r) => r,
        Err(QpError::Infeasible) | Err(QpError::Failed(_)) => {
            fully_softened = true;
            attempt(true).map_err(|e| ComPlanError::Solver(e.to_string()))?
        }
        Err(e) => return Err(ComPlanError::Solver(e.to_string())),
    };
    let x = &solved.x;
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
        n_equalities: n_eq,
        n_inequalities: solved.n_in,
    })
}
