//! The walk's own plan: settled into the gait from standing before it is
//! judged.

use nalgebra::{UnitQuaternion, Vector3};

use super::{judge, Verdict, VerdictSettings};
use crate::gait::Gait;
use crate::model::Quadruped;
use crate::plan::motion::{
    plan_motion, MotionPlan, PlanError, PlanStart, PlannerSettings, VelocityCommand,
};

/// Gait cycles walked in plans before [`judge_gait`] judges one: the first
/// plan starts with the feet where the robot stands, not where a walk puts them.
pub const SETTLING_CYCLES: f64 = 2.0;

/// How often [`judge_gait`] re-plans while settling (s): the control loop's
/// re-plan period (`LocomotionSettings::replan_period`).
pub const SETTLING_REPLAN_PERIOD: f64 = 0.05;

/// Where the walk's own plan starts ([`settle`]), and the plan before it,
/// whose time `shift` is that start (the warm start of the next plan).
#[derive(Clone, Debug)]
pub struct Settled {
    pub start: PlanStart,
    pub previous: MotionPlan,
    pub shift: f64,
}

/// The gait walked at `command`: a horizon planned from `robot` standing on
/// `joints` but already moving at the command, then re-planned every
/// [`SETTLING_REPLAN_PERIOD`] from where the last plan is then (CoM state,
/// feet on their footholds or along their swings, warm-started: as the
/// control loop re-plans) for [`SETTLING_CYCLES`] cycles; returns where the
/// next plan starts. A plan from rest would also hold the whole acceleration
/// to the command in one cycle (the control loop spreads it over seconds),
/// and the first plan from standing steps out of a stance the walk never has.
pub fn settle(
    robot: &Quadruped,
    joints: &[f64; 12],
    gait: &Gait,
    command: &VelocityCommand,
    settings: &PlannerSettings,
) -> Result<Settled, PlanError> {
    let mut start = PlanStart::standing(robot, joints);
    let v = Vector3::new(command.v.x, command.v.y, 0.0);
    start.base_velocity = v;
    start.com.v = v;
    let offset = start.base_position - start.com.p;
    let mut plan = plan_motion(robot, gait, &start, command, settings, None)?;
    let steps = (SETTLING_CYCLES * gait.cycle / SETTLING_REPLAN_PERIOD).ceil() as usize;
    let dt = (SETTLING_CYCLES * gait.cycle / steps.max(1) as f64).min(plan.horizon());
    let next_start = |plan: &MotionPlan| {
        // Where the body plan has the robot then (its tilt and turn
        // included), else the point-mass plan.
        let (com, tilt, omega) = match &plan.body {
            Some(b) => {
                let x = b.at(dt);
                let com = crate::plan::com::ComState {
                    p: x.state.p,
                    v: x.state.v,
                    a: x.acceleration,
                };
                (com, x.state.theta.xy(), x.state.omega)
            }
            None => (
                plan.com.state(dt),
                nalgebra::Vector2::zeros(),
                Vector3::zeros(),
            ),
        };
        let yaw = plan.start.base_yaw + command.omega_z * dt;
        let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
        PlanStart {
            base_position: com.p + rot * offset,
            base_yaw: yaw,
            base_velocity: com.v,
            base_tilt: tilt,
            base_angular_velocity: omega,
            contact_forces: plan.body.as_ref().map(|b| b.forces[b.step_at(dt)]),
            com,
            feet: std::array::from_fn(|l| plan.foot(l, dt).p),
            phase: (plan.schedule.start_phase() + dt / gait.cycle).rem_euclid(1.0),
        }
    };
    // The last of the `steps` re-plans is the caller's.
    for _ in 1..steps {
        let next = next_start(&plan);
        plan = plan_motion(robot, gait, &next, command, settings, Some((&plan, dt)))?;
    }
    Ok(Settled {
        start: next_start(&plan),
        previous: plan,
        shift: dt,
    })
}

/// The walk's own plan at `command` (planned from where [`settle`] leaves
/// it) and its verdict: what `quadctl plan` and the agreement measurement judge.
pub fn judge_gait(
    robot: &Quadruped,
    joints: &[f64; 12],
    gait: &Gait,
    command: &VelocityCommand,
    settings: &PlannerSettings,
) -> Result<(MotionPlan, Verdict), PlanError> {
    let s = settle(robot, joints, gait, command, settings)?;
    let warm = Some((&s.previous, s.shift));
    let plan = plan_motion(robot, gait, &s.start, command, settings, warm)?;
    let verdict = judge(robot, joints, &plan, settings, &VerdictSettings::default());
    Ok((plan, verdict))
}
