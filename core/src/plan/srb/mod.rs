//! The single-rigid-body plan (docs/ALGORITHMS.md section 10): the base's
//! position and orientation and every foot's force over the horizon, on one
//! model, so that a gait that stands on one end's pair or one foot is planned
//! as the body rotating, and a flight as a ballistic arc that lands.
//!
//! The point-mass CoM plan (section 3) gives the reference (the CoM's path
//! across the ground, the footholds); this plan is the motion: forces in
//! their friction pyramids and within the legs' strength, the body's rotation
//! what their moments give.

pub mod dynamics;
pub mod model;
pub mod problem;

use nalgebra::{Matrix3, Rotation3, Vector3};

pub use model::{SrbModel, SrbState};
pub use problem::{SrbStep, SrbWeights};

use crate::model::Quadruped;
use crate::plan::com::QpBackend;
use crate::plan::motion::MotionPlan;
use crate::plan::stance::StanceKinematics;
use crate::qp::QpError;
use dynamics::accelerations;

/// How the horizon is cut and weighed: one set for every gait.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SrbSettings {
    /// Longest step (s); each contact segment is cut into equal steps no longer.
    pub max_step: f64,
    pub weights: SrbWeights,
    /// A landing's CoM height may lie this far below and above the standing
    /// height (m): where the legs still reach and have stroke left to brake.
    pub landing_below: f64,
    pub landing_above: f64,
    /// The share of each joint's torque limit the plan's forces may use: the
    /// rest is the controller's, for its feedback and the legs' own dynamics.
    pub torque_share: f64,
    /// The force plan's QP solver (docs/ALGORITHMS.md 10.6).
    pub backend: QpBackend,
}

impl SrbSettings {
    /// For a robot whose CoM stands at `com_height`.
    pub fn for_height(com_height: f64) -> Self {
        Self {
            max_step: 0.03,
            weights: SrbWeights::default(),
            landing_below: 0.2 * com_height,
            landing_above: 0.05 * com_height,
            torque_share: 0.85,
            backend: QpBackend::ActiveSet,
        }
    }
}

/// The body's motion at one instant of the plan.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SrbPoint {
    pub state: SrbState,
    /// CoM acceleration and angular acceleration (world).
    pub acceleration: Vector3<f64>,
    pub angular_acceleration: Vector3<f64>,
}

/// The planned motion: states at the step boundaries, each step's forces held.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SrbPlan {
    /// Boundary times from the plan's start; `times.len() == states.len()`.
    pub times: Vec<f64>,
    pub states: Vec<SrbState>,
    /// Per step: the stance, the feet's forces (world, N), the accelerations they give.
    pub stance: Vec<[bool; 4]>,
    pub forces: Vec<[Vector3<f64>; 4]>,
    pub feet: Vec<[Vector3<f64>; 4]>,
    /// Per step, each leg's torque rows the forces were held to ([`SrbStep::torque_per_force`]).
    pub torque_per_force: Vec<[Matrix3<f64>; 4]>,
    accelerations: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// The yaw each step was linearised about.
    yaws: Vec<f64>,
    /// The largest miss of a landing's height band (m); 0 when every flight lands in it.
    pub landing_miss: f64,
    /// The QP's factorizations (its interior-point iterations where the
    /// active set did not settle).
    pub iterations: u32,
    /// Per step, the mask of the force plan's rows that were active
    /// (`problem::row_bit`): the next re-plan's start, matched by time.
    pub active_rows: Vec<u64>,
    /// The force plan's QP objective (relative: for comparing solvers).
    pub cost: f64,
    /// The active set did not settle and clarabel solved the QP.
    pub fell_back: bool,
}

impl SrbPlan {
    /// Number of steps.
    pub fn steps(&self) -> usize {
        self.forces.len()
    }

    /// The step that holds time `t` (clamped to the plan).
    pub fn step_at(&self, t: f64) -> usize {
        let n = self.steps();
        if n == 0 {
            return 0;
        }
        let k = self.times.partition_point(|&tk| tk <= t);
        k.saturating_sub(1).min(n - 1)
    }

    /// The motion at `t`, exact for the model: the forces are constant
    /// within a step, so the velocities are linear and the positions
    /// quadratic in time [10-4]. Beyond the plan's end the last step goes on.
    pub fn at(&self, t: f64) -> SrbPoint {
        if self.steps() == 0 {
            return SrbPoint {
                state: self.states.first().copied().unwrap_or_default(),
                ..Default::default()
            };
        }
        let k = self.step_at(t);
        let s = (t - self.times[k]).max(0.0);
        let x = &self.states[k];
        let (a, alpha) = self.accelerations[k];
        let rz_t = Rotation3::from_axis_angle(&Vector3::z_axis(), self.yaws[k]).inverse();
        let turned = x.omega * s + alpha * (0.5 * s * s);
        SrbPoint {
            state: SrbState {
                theta: x.theta + rz_t * turned,
                p: x.p + x.v * s + a * (0.5 * s * s),
                omega: x.omega + alpha * s,
                v: x.v + a * s,
            },
            acceleration: a,
            angular_acceleration: alpha,
        }
    }

    /// Largest roll or pitch over the plan (rad) and when.
    pub fn peak_tilt(&self) -> (f64, f64) {
        self.states
            .iter()
            .zip(&self.times)
            .map(|(x, &t)| (x.theta.x.abs().max(x.theta.y.abs()), t))
            .fold((0.0, 0.0), |m, v| if v.0 > m.0 { v } else { m })
    }
}

/// The first of the legs' last planned touchdowns at or after `t` (s; to
/// within a nanosecond), or infinity when none is: where a horizon that
/// ends in flight lands.
pub(crate) fn first_touchdown_from(plan: &MotionPlan, t: f64) -> f64 {
    plan.touchdown_times
        .iter()
        .filter_map(|times| times.last().copied())
        .filter(|&td| td >= t - 1e-9)
        .fold(f64::INFINITY, f64::min)
}

/// The steps of `plan`'s horizon: each contact segment cut into equal steps
/// of at most `max_step`; a horizon that ends in flight goes on to the next
/// touchdown and one step after it, so that its landing is planned too.
/// `previous` is the body plan being tracked and the time shift to it (its
/// time `t + shift` is this plan's `t`): where it reaches, the torque rows
/// are taken at its CoM height.
pub fn steps_of(
    robot: &Quadruped,
    model: &SrbModel,
    plan: &MotionPlan,
    settings: &SrbSettings,
    com_height: f64,
    previous: Option<(&SrbPlan, f64)>,
) -> Vec<SrbStep> {
    let mut kin = StanceKinematics::new(robot, &model.joints);
    let horizon = plan.horizon();
    let yaw0 = plan.start.base_yaw;
    let wz = plan.command.omega_z;
    let end = plan.com.state(horizon);
    let reference_at = |t: f64| {
        let (p, v) = if t <= horizon {
            (plan.com_position(t), plan.com_velocity(t))
        } else {
            (end.p + end.v * (t - horizon), end.v)
        };
        SrbState {
            theta: Vector3::new(0.0, 0.0, yaw0 + wz * t),
            p: Vector3::new(p.x, p.y, com_height),
            omega: Vector3::new(0.0, 0.0, wz),
            v: Vector3::new(v.x, v.y, 0.0),
        }
    };
    let mut spans: Vec<(f64, f64, [bool; 4])> = plan
        .schedule
        .segments()
        .iter()
        .map(|s| (s.start, s.end(), s.stance))
        .collect();
    if spans.last().is_some_and(|s| s.2.iter().all(|&c| !c)) {
        let landing = first_touchdown_from(plan, horizon);
        if landing.is_finite() {
            if let Some(last) = spans.last_mut() {
                last.1 = landing;
            }
            let stance = std::array::from_fn(|leg| plan.in_stance(leg, landing + 1e-6));
            spans.push((landing, landing + settings.max_step, stance));
        }
    }
    let mut steps = Vec::new();
    let mut airborne = false;
    for &(t0, t1, stance) in &spans {
        let n = ((t1 - t0) / settings.max_step).ceil().max(1.0) as usize;
        let h = (t1 - t0) / n as f64;
        let flight = stance.iter().all(|&c| !c);
        for j in 0..n {
            let (a, b) = (t0 + j as f64 * h, t0 + (j + 1) as f64 * h);
            let mid = 0.5 * (a + b);
            let at_mid = reference_at(mid);
            // The pose the torque rows are taken at: level at the
            // reference, at the previous plan's CoM height where it reaches
            // (re-planned every 50 ms, each plan linearised about the last
            // one). At the standing height a pronk's plan sat 8 cm lower
            // with its knees at 115 N m of their 80 in the verdict, which
            // judges the planned pose: 29 of the 210 agreement cases walked
            // although their plan's torques did not hold. The previous
            // plan's tilt too made the bound's re-plans pitch further each
            // time (0.58 rad within two cycles) until the body fell.
            let mut pose = at_mid;
            if let Some((prev, shift)) = previous {
                let t = mid + shift;
                if t <= prev.times.last().copied().unwrap_or(0.0) {
                    let x = prev.at(t).state;
                    pose.p.z = x.p.z;
                }
            }
            let feet: [Vector3<f64>; 4] = std::array::from_fn(|leg| plan.foot(leg, mid).p);
            steps.push(SrbStep {
                duration: h,
                stance,
                feet,
                reference: reference_at(b),
                linearised_at: at_mid.p,
                lands: j == 0 && airborne && !flight,
                torque_per_force: torque_rows(&mut kin, model, &pose, &feet, &stance),
            });
        }
        airborne = flight;
    }
    steps
}

/// `diag(1 / limit) J^T` of each stance leg with the base at `at` (its CoM,
/// roll, pitch and yaw) and the foot on `feet` (the leg's inverse
/// kinematics); the standing pose's, turned to the yaw, for a leg that does
/// not reach.
fn torque_rows(
    kin: &mut StanceKinematics,
    model: &SrbModel,
    at: &SrbState,
    feet: &[Vector3<f64>; 4],
    stance: &[bool; 4],
) -> [Matrix3<f64>; 4] {
    let yaw = at.theta.z;
    let rz_t = *Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
        .inverse()
        .matrix();
    let standing = model.torque_per_force.map(|t| t * rz_t);
    if !stance.iter().any(|&s| s) {
        return standing;
    }
    let rot = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
        * nalgebra::UnitQuaternion::from_scaled_axis(Vector3::new(at.theta.x, at.theta.y, 0.0));
    kin.place_base_turned(&at.p, &rot);
    std::array::from_fn(|leg| {
        if !stance[leg] {
            return standing[leg];
        }
        let (miss, jac) = kin.solve_leg(leg, &feet[leg]);
        if miss > 0.01 {
            return standing[leg];
        }
        kin.torque_per_force(leg, &jac)
    })
}

/// The body's state where `plan` starts.
pub fn start_of(plan: &MotionPlan) -> SrbState {
    let s = &plan.start;
    SrbState {
        theta: Vector3::new(s.base_tilt.x, s.base_tilt.y, s.base_yaw),
        p: s.com.p,
        omega: s.base_angular_velocity,
        v: s.com.v,
    }
}

/// The active rows `previous` (a body plan and the time shift to it, as
/// for [`steps_of`]) had at each of `steps`' middles: where a re-plan's QP
/// starts. Empty without a previous plan (or one without masks).
pub fn warm_rows(steps: &[SrbStep], previous: Option<(&SrbPlan, f64)>) -> Vec<u64> {
    let Some((prev, shift)) = previous.filter(|(p, _)| !p.active_rows.is_empty()) else {
        return Vec::new();
    };
    let end = prev.times.last().copied().unwrap_or(0.0);
    let mut t = 0.0;
    steps
        .iter()
        .map(|s| {
            let mid = t + 0.5 * s.duration + shift;
            t += s.duration;
            if mid > end {
                0
            } else {
                prev.active_rows[prev.step_at(mid)]
            }
        })
        .collect()
}

/// Plans the body's motion and forces over `steps` from `x0` [10-4..10-7];
/// `warm` as for [`problem::solve`] ([`warm_rows`]).
pub fn plan_steps(
    model: &SrbModel,
    settings: &SrbSettings,
    com_height: f64,
    steps: &[SrbStep],
    x0: &SrbState,
    previous: &Option<[Vector3<f64>; 4]>,
    warm: &[u64],
) -> Result<SrbPlan, QpError> {
    if steps.is_empty() || !x0.is_finite() {
        return Err(QpError::InvalidInput(
            "an empty horizon or a non-finite start".into(),
        ));
    }
    let band = (
        com_height - settings.landing_below,
        com_height + settings.landing_above,
    );
    let solved = problem::solve(
        model,
        &settings.weights,
        band,
        settings.torque_share,
        steps,
        x0,
        previous,
        // From standing (no plan before) the active set has nothing to start
        // from: from no rows it took up to 20 factorizations (the flying
        // trot's did not settle, 6.2 ms against clarabel's 4.6) and the
        // page's first pace plan twice clarabel's time. Clarabel makes the
        // first plan, and its tight rows start the next.
        match settings.backend {
            QpBackend::ActiveSet if !warm.is_empty() => Some(warm),
            _ => None,
        },
    )?;
    let mut times = Vec::with_capacity(steps.len() + 1);
    let mut t = 0.0;
    times.push(t);
    for s in steps {
        t += s.duration;
        times.push(t);
    }
    let mut states = Vec::with_capacity(steps.len() + 1);
    states.push(*x0);
    states.extend(solved.states);
    let accelerations = steps
        .iter()
        .zip(&solved.forces)
        .map(|(s, f)| {
            let levers = std::array::from_fn(|i| s.feet[i] - s.linearised_at);
            accelerations(model, s.reference.theta.z, &levers, f)
        })
        .collect();
    Ok(SrbPlan {
        times,
        states,
        stance: steps.iter().map(|s| s.stance).collect(),
        forces: solved.forces,
        feet: steps.iter().map(|s| s.feet).collect(),
        torque_per_force: steps.iter().map(|s| s.torque_per_force).collect(),
        accelerations,
        yaws: steps.iter().map(|s| s.reference.theta.z).collect(),
        landing_miss: solved.landing_miss,
        iterations: solved.iterations,
        active_rows: solved.active_rows,
        cost: solved.cost,
        fell_back: solved.fell_back,
    })
}

/// The single-rigid-body plan of `plan`'s horizon, from where it starts;
/// `previous` as for [`steps_of`].
pub fn plan_srb(
    robot: &Quadruped,
    model: &SrbModel,
    settings: &SrbSettings,
    com_height: f64,
    plan: &MotionPlan,
    previous: Option<(&SrbPlan, f64)>,
) -> Result<SrbPlan, QpError> {
    let steps = steps_of(robot, model, plan, settings, com_height, previous);
    plan_steps(
        model,
        settings,
        com_height,
        &steps,
        &start_of(plan),
        &plan.start.contact_forces,
        &warm_rows(&steps, previous),
    )
}
