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
    /// The base's position minus the CoM's at the standing pose (world, yaw
    /// zero): where each next start puts the base.
    base_offset: Vector3<f64>,
}

impl Settled {
    /// The walk one re-plan on: plans from [`Self::start`], warm-started
    /// from the plan before (as the control loop re-plans every
    /// [`SETTLING_REPLAN_PERIOD`]), and moves on to where that plan has the
    /// robot `shift` later.
    pub fn replan(
        self,
        robot: &Quadruped,
        gait: &Gait,
        command: &VelocityCommand,
        settings: &PlannerSettings,
    ) -> Result<Settled, PlanError> {
        let warm = Some((&self.previous, self.shift));
        let plan = plan_motion(robot, gait, &self.start, command, settings, warm)?;
        Ok(Self::after(
            plan,
            self.shift,
            self.base_offset,
            gait,
            command,
        ))
    }

    /// Where `plan` has the robot `dt` in: its body plan's CoM, tilt, turn
    /// and forces (else the point-mass plan's CoM, level), the feet on
    /// their footholds or along their swings.
    fn after(
        plan: MotionPlan,
        dt: f64,
        base_offset: Vector3<f64>,
        gait: &Gait,
        command: &VelocityCommand,
    ) -> Settled {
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
        let start = PlanStart {
            base_position: com.p + rot * base_offset,
            base_yaw: yaw,
            base_velocity: com.v,
            base_tilt: tilt,
            base_angular_velocity: omega,
            contact_forces: plan.body.as_ref().map(|b| b.forces[b.step_at(dt)]),
            com,
            feet: std::array::from_fn(|l| plan.foot(l, dt).p),
            phase: (plan.schedule.start_phase() + dt / gait.cycle).rem_euclid(1.0),
            // The chain starts moving at the command, its legs on the clock:
            // no walk from standing to hold them down.
            held: [0.0; 4],
        };
        Settled {
            start,
            previous: plan,
            shift: dt,
            base_offset,
        }
    }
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
    let plan = plan_motion(robot, gait, &start, command, settings, None)?;
    let steps = (SETTLING_CYCLES * gait.cycle / SETTLING_REPLAN_PERIOD).ceil() as usize;
    let dt = (SETTLING_CYCLES * gait.cycle / steps.max(1) as f64).min(plan.horizon());
    let mut settled = Settled::after(plan, dt, offset, gait, command);
    // The last of the `steps` re-plans is the caller's.
    for _ in 1..steps {
        settled = settled.replan(robot, gait, command, settings)?;
    }
    Ok(settled)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::GaitPreset;
    use crate::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};

    /// One more re-plan starts where its plan has the robot `shift` later,
    /// a re-plan period further into the gait's cycle.
    #[test]
    fn a_replan_moves_the_walk_one_period_on() {
        let robot = default_robot();
        let gait = Gait::preset(GaitPreset::Trot);
        let command = VelocityCommand {
            v: nalgebra::Vector2::new(0.5, 0.0),
            omega_z: 0.2,
        };
        let settings = PlannerSettings::for_robot(&robot, &DEFAULT_STANDING_JOINTS);
        let s =
            settle(&robot, &DEFAULT_STANDING_JOINTS, &gait, &command, &settings).expect("settles");
        let (phase, yaw, dt, from) = (s.start.phase, s.start.base_yaw, s.shift, s.start.com.p);
        assert!((dt - SETTLING_REPLAN_PERIOD).abs() < 1e-9, "{dt}");
        let next = s
            .replan(&robot, &gait, &command, &settings)
            .expect("re-plans");
        let body = next.previous.body.as_ref().expect("a body plan");
        let x = body.at(dt);
        assert!((next.start.com.p - x.state.p).norm() < 1e-12);
        assert!((next.start.com.v - x.state.v).norm() < 1e-12);
        let advanced = (next.start.phase - phase).rem_euclid(1.0);
        assert!((advanced - dt / gait.cycle).abs() < 1e-9, "{advanced}");
        assert!((next.start.base_yaw - yaw - command.omega_z * dt).abs() < 1e-9);
        // The plan re-planned from the settled start is the walk's next one.
        assert!((next.previous.start.com.p - from).norm() < 1e-12);
    }
}
