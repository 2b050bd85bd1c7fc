//! A re-planning problem posed by the loop and solvable anywhere (inline or
//! on a planner thread: docs/ALGORITHMS.md 7.3).

use std::sync::Arc;

use nalgebra::Vector3;

use super::{Locomotion, Measurement, Mode};
use crate::gait::Gait;
use crate::math::heading_yaw as yaw_of;
use crate::model::{center_of_mass, Quadruped};
use crate::plan::com::ComState;
use crate::plan::motion::{
    plan_motion, MotionPlan, PlanError, PlanStart, PlannerSettings, VelocityCommand,
};

/// One re-planning problem, posed at a tick and solvable anywhere (it owns
/// everything it needs but the robot): the state at `time`, the command, the
/// gait, the settings and the previous plan for the warm start.
#[derive(Clone, Debug)]
pub struct PlanJob {
    /// Identifies the job for [`super::Locomotion::accept_plan`].
    pub id: u64,
    /// Measurement time the plan starts at (its local time 0).
    pub time: f64,
    pub start: PlanStart,
    pub command: VelocityCommand,
    // Shared with the loop, so posing a job copies no plan and no gait.
    pub(super) gait: Arc<Gait>,
    pub(super) settings: PlannerSettings,
    pub(super) warm: Option<(Arc<MotionPlan>, f64)>,
}

impl PlanJob {
    /// Solves the problem (the CoM SQP, footholds, swings): milliseconds.
    pub fn solve(&self, robot: &Quadruped) -> Result<MotionPlan, PlanError> {
        plan_motion(
            robot,
            &self.gait,
            &self.start,
            &self.command,
            &self.settings,
            self.warm.as_ref().map(|(p, dt)| (&**p, *dt)),
        )
    }
}

/// The loop as the owner of its plan jobs: posing them, handing them out
/// under external planning, taking their results back.
impl Locomotion {
    /// Plans outside the tick (true) or inline (false, the default). Even
    /// with external planning the first plan after `walk` or `set_gait` is
    /// solved inline: there is nothing to track before it.
    pub fn set_external_planning(&mut self, on: bool) {
        self.external_planning = on;
        self.forget_jobs();
    }

    /// The re-planning problem posed by the last tick, if any (external
    /// planning only); solve it and give the result to [`Locomotion::accept_plan`].
    pub fn take_plan_job(&mut self) -> Option<PlanJob> {
        self.job_ready.take()
    }

    /// A solved job: the plan is tracked from the next tick on (its local time
    /// runs from the job's measurement time). A job posed before a `walk`,
    /// `stand` or `set_gait` is stale and ignored (false); a failed solve keeps
    /// the current plan and is reported in `last.plan_error`.
    pub fn accept_plan(&mut self, id: u64, result: Result<MotionPlan, PlanError>) -> bool {
        let job_time = match self.job_outstanding {
            Some((i, t)) if i == id && self.mode == Mode::Walk && self.plan.is_some() => t,
            _ => return false,
        };
        self.job_outstanding = None;
        let now = self.last_time.unwrap_or(job_time);
        match result {
            Ok(plan) => {
                self.install_plan(plan, job_time, now);
                self.last.plan_error = None;
                true
            }
            Err(e) => {
                self.last.plan_error = Some(e.to_string());
                false
            }
        }
    }

    pub(super) fn forget_jobs(&mut self) {
        self.job_ready = None;
        self.job_outstanding = None;
    }

    /// The re-planning problem at measurement `m` [2-19 starts from the measured state].
    pub(super) fn plan_job(&mut self, m: &Measurement, command: &VelocityCommand) -> PlanJob {
        let model = &self.robot.model;
        let com = center_of_mass(model, &mut self.data, &m.q);
        // CoM velocity J_com u, without a temporary vector.
        let jcom = &self.data.com_jacobian;
        let v: Vector3<f64> =
            Vector3::from_fn(|r, _| (0..m.u.len()).map(|c| jcom[(r, c)] * m.u[c]).sum());
        // The CoM's acceleration, and with a body plan the base's roll, pitch
        // and turn and the feet's forces, where the tracked plan has them now:
        // the next plan continues the tracked one, and the controller's PD
        // corrects the measured deviation from it. (Started from the measured
        // tilt, the body plan followed every disturbance instead of
        // correcting it: the 1 m/s trot on the estimate with latency and
        // stalls fell on 5 of 20 noise seeds, 3 without the forces' continuity.)
        let tracked = self.plan.as_ref().map(|(p, t0)| (p, m.time - t0));
        let a = tracked
            .map(|(p, t)| match &p.body {
                Some(b) => b.at(t).acceleration,
                None => p.com_acceleration(t),
            })
            .unwrap_or_else(Vector3::zeros);
        let body_now = tracked.and_then(|(p, t)| p.body.as_ref().map(|b| (b, t)));
        let (tilt, turn) = body_now
            .map(|(b, t)| b.at(t).state)
            .map(|x| (x.theta.xy(), x.omega))
            .unwrap_or_default();
        let mut settings = self.settings.planner;
        settings.switch_ahead = self.switch.ahead(&self.gait, self.phase(m.time), m.time);
        // With a body plan the CoM's velocity is the tracked plan's too, plus
        // the slow part of the measured deviation from it (`velocity_offset`,
        // planar); its position the measured one. Started from the measured
        // (estimated, 4 ms late) velocity, every re-plan answered the
        // velocity error with its first forces, a second feedback loop on a
        // noisy signal beside the controller's PD: the 1 m/s trot on the
        // estimate with latency and stalls fell on 7 of noise seeds 0-19 (9
        // with the average of the two; 0 with the plan's velocity, 4 of
        // seeds 20-59). Without the offset nothing told the plan what the
        // controller did not deliver: the bound ran at 0.61 m/s for a
        // 0.5 m/s command, its plan at 0.35 (0.50 with the offset; the trot
        // with latency fell on 2 of seeds 0-19 and 5 of 20-59 with a 3 s
        // filter, on 7 of 0-19 with 0.3 s).
        let v = body_now.map_or(v, |(b, t)| {
            let o = self.velocity_offset;
            b.at(t).state.v + Vector3::new(o.x, o.y, 0.0)
        });
        let start = PlanStart {
            base_position: Vector3::new(m.q[0], m.q[1], m.q[2]),
            base_yaw: yaw_of(&m.q),
            base_velocity: self.command.stepping_velocity(
                m,
                command,
                &self.gait,
                self.settings.cycle_average_gain,
            ),
            base_tilt: tilt,
            base_angular_velocity: turn,
            contact_forces: body_now.map(|(b, t)| b.forces[b.step_at(t)]),
            com: ComState {
                p: com,
                v: Vector3::new(v[0], v[1], v[2]),
                a,
            },
            feet: self.feet.position,
            phase: self.phase(m.time),
            held: self.held_until.map(|t| (t - m.time).max(0.0)),
        };
        self.next_job_id += 1;
        PlanJob {
            id: self.next_job_id,
            time: m.time,
            start,
            command: self.command.planner_command(command),
            gait: Arc::clone(&self.gait),
            settings,
            warm: self
                .plan
                .as_ref()
                .map(|(p, t0)| (Arc::clone(p), m.time - t0)),
        }
    }
}
