//! The one control-loop type the page and the bridge both run: gait clock,
//! planner (re-planned every `replan_period`), swing legs with early and late
//! touchdown handling, and the whole-body controller.
//!
//! `step(measurement, command)` -> joint command. Time is passed in; nothing
//! here reads a clock, starts a thread or allocates per tick beyond the planner.
//!
//! Planning runs inline by default (the page, `quadctl sim`, the tests: a
//! re-plan tick takes the solve time). With [`Locomotion::set_external_planning`]
//! the loop only poses the problem ([`Locomotion::take_plan_job`]) and keeps
//! tracking the current plan while someone else solves it ([`PlanJob::solve`],
//! e.g. a planner thread) and hands the result back
//! ([`Locomotion::accept_plan`]): every tick then costs one controller solve
//! (docs/ALGORITHMS.md 7.3: the optimization runs in parallel with the loop).

mod entry;
mod gait_switch;
mod legs;
mod plan_job;
mod settings;

use std::sync::Arc;

use nalgebra::{Matrix3, Vector3};

use super::command_shaping::CommandShaper;
use super::wbc::{MotionReference, WbcError, WbcOutput, WholeBodyController};
use crate::gait::Gait;
use crate::math::heading_yaw as yaw_of;
use crate::model::{Data, FootKinematics, Quadruped};
use crate::plan::motion::{MotionPlan, PlanError, VelocityCommand};
use crate::plan::swing::SwingPoint;
use crate::plan::tilt::tilt_acceleration;
use entry::Entry;
use gait_switch::{support_fit, GaitSwitch};
use legs::Legs;
pub use plan_job::PlanJob;
pub use settings::LocomotionSettings;

/// What the loop reads each tick: the (estimated or simulated) state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    pub time: f64,
    pub q: [f64; 19],
    pub u: [f64; 18],
    /// Foot contact sensing (or the plant's contact flags).
    pub contacts: [bool; 4],
}

/// Per-joint command: feed-forward torque plus an optional PD around a
/// position and velocity (the form the robot's drives take).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointCommand {
    pub tau: [f64; 12],
    pub q: [f64; 12],
    pub qd: [f64; 12],
    pub kp: [f64; 12],
    pub kd: [f64; 12],
}

impl JointCommand {
    /// The torque the drive applies for the measured joint state.
    pub fn torque(&self, q: &[f64], qd: &[f64]) -> [f64; 12] {
        std::array::from_fn(|j| {
            self.tau[j] + self.kp[j] * (self.q[j] - q[j]) + self.kd[j] * (self.qd[j] - qd[j])
        })
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    StandUp,
    Stand,
    Walk,
}

#[derive(Clone, Debug, PartialEq)]
pub enum LocomotionError {
    Plan(PlanError),
    Control(WbcError),
    InvalidMeasurement(String),
}

impl std::fmt::Display for LocomotionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LocomotionError::Plan(e) => write!(f, "planning failed: {e}"),
            LocomotionError::Control(e) => write!(f, "{e}"),
            LocomotionError::InvalidMeasurement(m) => write!(f, "invalid measurement: {m}"),
        }
    }
}

impl std::error::Error for LocomotionError {}

/// What the last tick did, for logs, plots and the page.
#[derive(Clone, Debug, Default)]
pub struct TickReport {
    pub replanned: bool,
    pub contacts: [bool; 4],
    pub forces: [Vector3<f64>; 4],
    pub friction_use: [f64; 4],
    pub com_reference: Vector3<f64>,
    pub com_velocity_reference: Vector3<f64>,
    pub com_acceleration_reference: Vector3<f64>,
    pub zmp_reference: Option<nalgebra::Vector2<f64>>,
    /// How far the tracked plan's ZMP leaves its support polygons (m; see
    /// [`MotionPlan::zmp_outside_support`]).
    pub plan_slack: f64,
    /// The last re-plan failed (the previous plan is still tracked).
    pub plan_error: Option<String>,
    /// Inequality slack the whole-body controller needed, largest over its levels
    /// (0 when every limit and friction pyramid could be met).
    pub wbc_slack: f64,
    /// The acceleration-limited command the walk tracked this tick
    /// ([`LocomotionSettings::max_command_acceleration`]).
    pub command_reference: VelocityCommand,
}

#[derive(Clone)]
pub struct Locomotion {
    pub robot: Quadruped,
    /// The gait walked now (shared with the planning jobs; [`Locomotion::set_gait`]
    /// replaces it, while walking at the next good moment).
    pub gait: Arc<Gait>,
    switch: GaitSwitch,
    pub settings: LocomotionSettings,
    wbc: WholeBodyController,
    data: Data,
    feet: FootKinematics,
    mode: Mode,
    mode_start: f64,
    stand_from: [f64; 12],
    gait_start: f64,
    /// Per leg, the time until which a walk from standing keeps it down
    /// ([`crate::gait::Gait::first_liftoffs`]); minus infinity: none.
    held_until: [f64; 4],
    plan: Option<(Arc<MotionPlan>, f64)>,
    legs: Legs,
    /// The command on its way to the planner (reference, correction, averages).
    command: CommandShaper,
    yaw_reference: f64,
    entry: Entry,
    last_time: Option<f64>,
    /// The measured base velocity's planar deviation from the tracked CoM
    /// reference, low-passed (world, m/s): what a body plan starts from
    /// beyond the tracked plan's velocity.
    velocity_offset: nalgebra::Vector2<f64>,
    /// Plans are solved by the owner (see the module docs).
    external_planning: bool,
    /// A posed job not yet taken by the owner.
    job_ready: Option<PlanJob>,
    /// Id and start time of the job being solved outside (ticks do not pose another).
    job_outstanding: Option<(u64, f64)>,
    next_job_id: u64,
    pub last: TickReport,
}

/// Roll and pitch as the rotation vector (world x, y) of the base's rotation
/// with its yaw taken off: `R = exp([tilt, 0]) R_z(yaw)`, as the reference is built.
fn tilt_of(q: &[f64]) -> nalgebra::Vector2<f64> {
    let r = crate::model::config::base_rotation(q);
    let yaw = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), yaw_of(q));
    let tilt = nalgebra::Rotation3::from_matrix_unchecked(r * yaw.matrix().transpose());
    tilt.scaled_axis().xy()
}

/// World x, y components of the base's angular velocity (`u[3..6]` is in the base frame).
fn tilt_rate_of(q: &[f64], u: &[f64]) -> nalgebra::Vector2<f64> {
    let r = crate::model::config::base_rotation(q);
    (r * Vector3::new(u[3], u[4], u[5])).xy()
}

impl Locomotion {
    pub fn new(robot: Quadruped, gait: Gait, settings: LocomotionSettings) -> Self {
        let wbc = WholeBodyController::new(&robot, settings.wbc);
        let data = Data::new(&robot.model);
        let feet = FootKinematics::new(&robot.model);
        Self {
            robot,
            gait: Arc::new(gait),
            switch: GaitSwitch::default(),
            settings,
            wbc,
            data,
            feet,
            mode: Mode::Stand,
            mode_start: 0.0,
            stand_from: settings.nominal_joints,
            gait_start: 0.0,
            held_until: [f64::NEG_INFINITY; 4],
            plan: None,
            legs: Legs::default(),
            command: CommandShaper::new(),
            yaw_reference: 0.0,
            entry: Entry::Done,
            last_time: None,
            velocity_offset: nalgebra::Vector2::zeros(),
            external_planning: false,
            job_ready: None,
            job_outstanding: None,
            next_job_id: 0,
            last: TickReport::default(),
        }
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn plan(&self) -> Option<&MotionPlan> {
        self.plan.as_ref().map(|(p, _)| &**p)
    }

    /// The tracked plan with its start time (the loop's clock, s): a plan's
    /// times count from there.
    pub fn timed_plan(&self) -> Option<(&MotionPlan, f64)> {
        self.plan.as_ref().map(|(p, t0)| (&**p, *t0))
    }

    /// The tracked plan, shared: a logger takes it from the tick without
    /// copying it (cloning the `Arc` allocates nothing).
    pub fn shared_plan(&self) -> Option<Arc<MotionPlan>> {
        self.plan.as_ref().map(|(p, _)| p.clone())
    }

    /// Start with the joint-space stand-up from the measured pose.
    pub fn stand_up(&mut self, m: &Measurement) {
        self.take_pending_gait_now(m);
        self.mode = Mode::StandUp;
        self.mode_start = m.time;
        self.stand_from.copy_from_slice(&m.q[7..19]);
    }

    /// Walk with the gait from the next tick on (the gait clock starts at phase 0).
    pub fn walk(&mut self, m: &Measurement) {
        if self.mode != Mode::Walk {
            self.mode = Mode::Walk;
            // Tracking the body plan, from four feet, each leg down until
            // its first liftoff, where the gait lifts none for longest (the
            // point-mass loop enters through its lean at phase 0).
            self.held_until = [f64::NEG_INFINITY; 4];
            let entry = if self.settings.track_body_plan {
                let entry = self.gait.entry_phase();
                let first = self.gait.first_liftoffs(entry);
                self.held_until = first.map(|d| m.time + d * self.gait.cycle);
                entry
            } else {
                0.0
            };
            self.gait_start = m.time - entry * self.gait.cycle;
            self.plan = None;
            self.forget_jobs();
            self.yaw_reference = yaw_of(&m.q);
            self.velocity_offset = nalgebra::Vector2::zeros();
            self.legs.start_walk();
            // Walking starts from standing: the reference accelerates from rest.
            self.command.start_walk();
            self.entry = Entry::Pending;
        }
    }

    /// Stop walking: back to standing on four feet (at the next tick).
    pub fn stand(&mut self, m: &Measurement) {
        self.take_pending_gait_now(m);
        self.mode = Mode::Stand;
        self.mode_start = m.time;
        self.plan = None;
        self.forget_jobs();
        self.legs.stop();
        self.yaw_reference = yaw_of(&m.q);
        self.command.stop();
        self.entry = Entry::Done;
    }

    /// Replaces the gait. Standing, at once (the phase of the clock is kept).
    /// Walking, at the moment the two gaits' stance sets agree best and the
    /// feet that stand on across it could be placed for it (see
    /// [`crate::gait::transition`]: a trot touchdown 1 to 1.5 cycles away for a trot to a
    /// pace, the pace's four-foot support for the way back), continued at the
    /// new gait's phase that keeps the feet down that are down; where two
    /// phases are as good (either diagonal of a trot), the one whose support
    /// the body's motion fits (its capture point nearest the support line).
    /// Until then the current gait is walked on, its steps placed for the
    /// switch ([`crate::plan::motion::SwitchAhead`]); then the plan is dropped and the first plan of the
    /// new gait starts from the measured state [2-19]. A second call before the
    /// switch replaces the waiting gait (the moment is counted afresh unless
    /// only its cycle differs), and
    /// [`Locomotion::requested_gait`] is the gait asked for last. Jobs posed
    /// before the call are stale either way.
    pub fn set_gait(&mut self, gait: Gait, m: &Measurement) {
        self.forget_jobs();
        if self.mode != Mode::Walk || !m.time.is_finite() {
            self.switch.clear();
            self.install_gait(Arc::new(gait), m.time, self.phase(m.time));
            return;
        }
        self.switch
            .request(&self.gait, self.phase(m.time), gait, m.time);
    }

    /// The gait asked for last: the one walked, or the one waiting to take over.
    pub fn requested_gait(&self) -> &Gait {
        self.switch.waiting().unwrap_or(&self.gait)
    }

    /// When a gait waiting to take over will (measurement time), if one is.
    pub fn gait_switch_time(&self) -> Option<f64> {
        self.switch.time()
    }

    /// The new gait's clock reads `phase` at time `at`.
    fn install_gait(&mut self, gait: Arc<Gait>, at: f64, phase: f64) {
        self.gait = gait;
        // The new gait's clock holds its legs; the feet down stay down by
        // the switch's choice of phase.
        self.held_until = [f64::NEG_INFINITY; 4];
        if at.is_finite() && phase.is_finite() {
            self.gait_start = at - phase * self.gait.cycle;
        }
        self.plan = None;
        self.forget_jobs();
    }

    /// Leaving the walk, a waiting gait is not lost: it takes over at once.
    fn take_pending_gait_now(&mut self, m: &Measurement) {
        if let Some(p) = self.switch.take() {
            self.install_gait(p.gait, m.time, self.phase(m.time));
        }
    }

    /// Switches to the waiting gait once its moment has come. Its clock is set
    /// from the moment, not the tick, so the phase never reads before the
    /// chosen one (just before a touchdown the stance set is another).
    fn switch_gait_if_due(&mut self, m: &Measurement) {
        if let Some(p) = self.switch.take_due(m.time) {
            // Of the equally good phases, the one whose support the body's
            // motion fits: its capture point nearest the support line.
            let h = self.settings.planner.com_height.max(1e-3);
            let omega = (self.settings.planner.com.gravity.abs() / h).sqrt();
            let capture = nalgebra::Vector2::new(m.q[0] + m.u[0] / omega, m.q[1] + m.u[1] / omega);
            let feet = &self.feet.position;
            let phase = p.best_phase(|phase| support_fit(feet, &p.gait, phase, capture));
            self.install_gait(p.gait, p.at, phase);
        }
    }

    pub fn phase(&self, t: f64) -> f64 {
        ((t - self.gait_start) / self.gait.cycle).rem_euclid(1.0)
    }

    fn check(m: &Measurement) -> Result<(), LocomotionError> {
        if m.time.is_finite() && m.q.iter().chain(m.u.iter()).all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(LocomotionError::InvalidMeasurement(
                "a non-finite number in the state".into(),
            ))
        }
    }

    /// Moves the command reference toward `command` by at most the settings'
    /// accelerations times `dt`.
    /// A non-finite command passes unchanged (the planner rejects it) and
    /// leaves the reference as it was.
    /// The command rate limited (`max_command_acceleration`, `max_yaw_acceleration`).
    fn limit_command(&mut self, command: &VelocityCommand, dt: f64) -> VelocityCommand {
        self.command.rate_limited(
            command,
            dt,
            self.settings.max_command_acceleration,
            self.settings.max_yaw_acceleration,
        )
    }

    /// One control tick.
    pub fn step(
        &mut self,
        m: &Measurement,
        command: &VelocityCommand,
    ) -> Result<JointCommand, LocomotionError> {
        Self::check(m)?;
        if self.last_time.is_none() && self.mode == Mode::Stand {
            // Built standing: hold the heading the robot has (an IMU's yaw is
            // arbitrary), not yaw 0, which the stand turned the base to.
            self.yaw_reference = yaw_of(&m.q);
        }
        let dt = self
            .last_time
            .map(|t| (m.time - t).clamp(0.0, 0.1))
            .unwrap_or(0.0);
        self.last_time = Some(m.time);
        self.feet.update(&self.robot, &mut self.data, &m.q, &m.u);
        match self.mode {
            Mode::StandUp => Ok(self.stand_up_tick(m)),
            Mode::Stand => self.stand_tick(m),
            Mode::Walk => {
                // While leaning on four feet the base stays put: ramping the
                // reference then hands the first stride 0.5 m/s more than the
                // base has (the bound from 0.55 m/s reared up and fell).
                let command = if matches!(self.entry, Entry::Lean { .. }) {
                    self.command.reference()
                } else {
                    let limited = self.settings.command_limits.clamp(command);
                    self.limit_command(&limited, dt)
                };
                self.last.command_reference = command;
                self.walk_tick(m, &command, dt)
            }
        }
    }

    fn stand_up_tick(&mut self, m: &Measurement) -> JointCommand {
        let s = ((m.time - self.mode_start) / self.settings.stand_up_duration).clamp(0.0, 1.0);
        // Smooth (quintic) blend from the initial pose to the nominal stance.
        let blend = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        let q = std::array::from_fn(|j| {
            self.stand_from[j] + blend * (self.settings.nominal_joints[j] - self.stand_from[j])
        });
        if s >= 1.0 {
            self.mode = Mode::Stand;
            self.mode_start = m.time;
            self.yaw_reference = yaw_of(&m.q);
        }
        JointCommand {
            tau: [0.0; 12],
            q,
            qd: [0.0; 12],
            kp: [self.settings.stand_up_kp; 12],
            kd: [self.settings.stand_up_kd; 12],
        }
    }

    fn torque_command(&mut self, out: &WbcOutput, m: &Measurement) -> JointCommand {
        self.last.forces = out.forces;
        self.last.friction_use = out.friction_use;
        self.last.wbc_slack = out.slacks.iter().fold(0.0, |a: f64, &s| a.max(s));
        // The limits are a level-1 task; where even that needed slack, the drive limit holds.
        let bodies = &self.robot.model.bodies;
        let tau = std::array::from_fn(|j| {
            let limit = bodies[j + 1].limits.effort;
            if limit.is_finite() && limit > 0.0 {
                out.tau[j].clamp(-limit, limit)
            } else {
                out.tau[j]
            }
        });
        JointCommand {
            tau,
            q: std::array::from_fn(|j| m.q[7 + j]),
            qd: std::array::from_fn(|j| m.u[6 + j]),
            kp: [0.0; 12],
            kd: [0.0; 12],
        }
    }

    fn orientation_reference(&self) -> Matrix3<f64> {
        *nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), self.yaw_reference).matrix()
    }

    /// The yaw reference tilted by roll and pitch `tilt` (world axes).
    fn tilted_reference(&self, tilt: &nalgebra::Vector2<f64>) -> Matrix3<f64> {
        let tilt = nalgebra::Rotation3::new(Vector3::new(tilt.x, tilt.y, 0.0));
        tilt.matrix() * self.orientation_reference()
    }

    fn stand_tick(&mut self, m: &Measurement) -> Result<JointCommand, LocomotionError> {
        let zero = nalgebra::Vector2::zeros();
        self.four_feet_tick(m, &zero, &zero)
    }

    /// Standing on four feet with the base at roll and pitch `tilt` (world
    /// axes), turning at `rate`.
    fn four_feet_tick(
        &mut self,
        m: &Measurement,
        tilt: &nalgebra::Vector2<f64>,
        rate: &nalgebra::Vector2<f64>,
    ) -> Result<JointCommand, LocomotionError> {
        let centre = self
            .feet
            .position
            .iter()
            .fold(Vector3::zeros(), |a, p| a + p)
            / 4.0;
        let target = Vector3::new(centre.x, centre.y, self.settings.planner.com_height);
        let reference = MotionReference {
            com_position: target,
            com_velocity: Vector3::zeros(),
            com_acceleration: Vector3::zeros(),
            base_orientation: self.tilted_reference(tilt),
            base_angular_velocity: Vector3::new(rate.x, rate.y, 0.0),
            base_angular_acceleration: Vector3::zeros(),
            feet: std::array::from_fn(|k| SwingPoint {
                p: self.feet.position[k],
                v: Vector3::zeros(),
                a: Vector3::zeros(),
            }),
            contacts: [true; 4],
        };
        self.last.contacts = [true; 4];
        self.last.com_reference = target;
        self.last.replanned = false;
        let out = self
            .wbc
            .compute(&self.robot, &m.q, &m.u, &reference)
            .map_err(LocomotionError::Control)?;
        Ok(self.torque_command(&out, m))
    }

    fn record_base(&mut self, m: &Measurement, command: &VelocityCommand, dt: f64) {
        self.command.record(m, command, dt);
        // Against the reference the last tick tracked; a non-finite sample
        // (or setting) restarts the filter rather than poisoning it. Only a
        // body plan starts from it.
        if self.settings.track_body_plan {
            let deviation =
                nalgebra::Vector2::new(m.u[0], m.u[1]) - self.last.com_velocity_reference.xy();
            let share = (dt / self.settings.velocity_offset_time).min(1.0);
            let e = self.velocity_offset + (deviation - self.velocity_offset) * share;
            self.velocity_offset = if e.iter().all(|x| x.is_finite()) {
                e
            } else {
                nalgebra::Vector2::zeros()
            };
        }
    }

    /// The velocity the planner aims at: the command plus the integral of
    /// the cycle-averaged velocity error ([`CommandShaper::planner_command`]).
    pub fn planner_command(&self, command: &VelocityCommand) -> VelocityCommand {
        self.command.planner_command(command)
    }

    /// Time from `t` to the gait's next touchdown or liftoff (s), by its clock;
    /// a cycle when it has none.
    fn time_to_next_event(&self, t: f64) -> f64 {
        let phase = self.phase(t);
        let cycle = self.gait.cycle;
        self.gait
            .legs
            .iter()
            .flat_map(|l| [l.touchdown, l.liftoff])
            .filter(|p| p.is_finite())
            .map(|p| {
                let d = (p - phase).rem_euclid(1.0);
                // An event just passed (rounding) is not ahead.
                if d > 1.0 - 1e-9 {
                    cycle
                } else {
                    d * cycle
                }
            })
            .fold(cycle, f64::min)
    }

    /// Tracks `plan` from now on; its local time 0 is `t0`.
    fn install_plan(&mut self, plan: MotionPlan, t0: f64, now: f64) {
        self.legs.retarget(&plan, t0, now);
        self.plan = Some((Arc::new(plan), t0));
    }

    fn replan(
        &mut self,
        m: &Measurement,
        command: &VelocityCommand,
    ) -> Result<(), LocomotionError> {
        let job = self.plan_job(m, command);
        let plan = job.solve(&self.robot).map_err(LocomotionError::Plan)?;
        self.install_plan(plan, m.time, m.time);
        Ok(())
    }

    #[allow(clippy::needless_range_loop)] // four legs, each touching several per-leg arrays
    fn walk_tick(
        &mut self,
        m: &Measurement,
        command: &VelocityCommand,
        dt: f64,
    ) -> Result<JointCommand, LocomotionError> {
        if let Some(out) = self.entry_tick(m, command) {
            return out;
        }
        self.yaw_reference += command.omega_z * dt;
        self.switch_gait_if_due(m);
        self.record_base(m, command, dt);
        self.command.update_correction(
            m,
            command,
            dt,
            self.gait.cycle,
            crate::control::command_shaping::CorrectionGains {
                rate: self.settings.velocity_correction_rate,
                limit_share: self.settings.velocity_correction_limit,
                min_speed: self.settings.velocity_correction_min_speed,
            },
        );
        // A re-plan less than a minimum segment before a contact event would
        // merge that event to the plan's start [docs/ALGORITHMS.md 2.2]: the liftoff would
        // come up to 20 ms early, before the incoming feet are down (a flight
        // the trot does not plan). It waits for the event instead. The period
        // is compared with a rounding margin: twenty 2.5 ms ticks sum to a
        // hair under 50 ms, and without it every re-plan came a tick late,
        // 52.5 ms apart, drifting against the gait's events (the 1 m/s trot
        // then re-aimed its swing feet by 4 cm 21 ms before touchdown).
        let due = match &self.plan {
            None => true,
            Some((_, t0)) => {
                m.time - t0 >= self.settings.replan_period - 1e-9
                    && self.time_to_next_event(m.time) >= self.settings.planner.min_segment
            }
        };
        // A failed re-plan keeps the previous plan (and says so); no plan at all is an error.
        let mut replanned = false;
        if due && self.external_planning && self.plan.is_some() {
            if self.job_outstanding.is_none() {
                let job = self.plan_job(m, command);
                self.job_outstanding = Some((job.id, job.time));
                self.job_ready = Some(job);
            }
        } else if due {
            match self.replan(m, command) {
                Ok(()) => replanned = true,
                Err(e) if self.plan.is_none() => return Err(e),
                Err(e) => self.last.plan_error = Some(e.to_string()),
            }
        }
        if replanned {
            self.last.plan_error = None;
        }
        self.last.replanned = replanned;
        let (plan, t0) = match &self.plan {
            Some((p, t0)) => (p, *t0),
            None => return Err(LocomotionError::InvalidMeasurement("no plan".into())),
        };
        let t = m.time - t0;
        // Contact state: the plan, corrected by what the feet feel.
        let contacts = self.legs.contacts(
            plan,
            t0,
            m,
            &self.feet.position,
            &self.robot,
            &self.settings,
        );
        let base_rotation = crate::model::config::base_rotation(&m.q);
        let base = Vector3::new(m.q[0], m.q[1], m.q[2]);
        // Only where the base tilts: a level base keeps its hips at standing
        // height. Applied to every gait, the flying trot, the pronk, the
        // sideways trot and the trot/flying-trot switch fell (not analysed).
        let tilts = if self.settings.track_body_plan {
            plan.body
                .as_ref()
                .is_some_and(|b| b.peak_tilt().0 > self.settings.swing_reach_tilt)
        } else {
            !plan.tilt.is_level()
        };
        let reach = if tilts {
            self.settings.swing_reach
        } else {
            0.0
        };
        let feet = self.legs.references(
            m.time,
            &self.feet.position,
            &base,
            &base_rotation,
            &self.robot,
            reach,
        );
        // The base turns where the plan's contact forces cannot pass through
        // the CoM: roll and pitch get the acceleration that follows the plan's
        // tilt within what the contacts can give; the yaw keeps its PD.
        let tilt = plan.tilt.at(t);
        let (angle, rate, alpha) = if plan.tilt.is_level() {
            (tilt.angle, tilt.rate, tilt.acceleration)
        } else {
            let (angle, rate) = (tilt_of(&m.q), tilt_rate_of(&m.q, &m.u));
            let tm = &self.settings.planner.tilt;
            let g = self.settings.planner.com.gravity;
            let normal = if contacts.iter().any(|&c| c) {
                tm.mass * (g + plan.com_acceleration(t).z)
            } else {
                0.0
            };
            let alpha = tilt_acceleration(&tilt, &angle, &rate, normal, self.yaw_reference, tm);
            (angle, rate, alpha)
        };
        let body = plan.body.as_ref().filter(|_| self.settings.track_body_plan);
        let reference = match body {
            // The body plan's motion (docs/ALGORITHMS.md 10.4): its roll and
            // pitch are about the yaw frame's axes [10-1].
            Some(body) => {
                let b = body.at(t);
                let tilt =
                    nalgebra::Rotation3::new(Vector3::new(b.state.theta.x, b.state.theta.y, 0.0));
                let (w, dw) = (b.state.omega, b.angular_acceleration);
                MotionReference {
                    com_position: b.state.p,
                    com_velocity: b.state.v,
                    com_acceleration: b.acceleration,
                    base_orientation: self.orientation_reference() * tilt.matrix(),
                    base_angular_velocity: Vector3::new(w.x, w.y, command.omega_z),
                    base_angular_acceleration: Vector3::new(dw.x, dw.y, 0.0),
                    feet,
                    contacts,
                }
            }
            None => MotionReference {
                com_position: plan.com_position(t),
                com_velocity: plan.com_velocity(t),
                com_acceleration: plan.com_acceleration(t),
                base_orientation: self.tilted_reference(&angle),
                base_angular_velocity: Vector3::new(rate.x, rate.y, command.omega_z),
                base_angular_acceleration: Vector3::new(alpha.x, alpha.y, 0.0),
                feet,
                contacts,
            },
        };
        self.last.contacts = contacts;
        self.last.com_reference = reference.com_position;
        self.last.com_velocity_reference = reference.com_velocity;
        self.last.com_acceleration_reference = reference.com_acceleration;
        self.last.zmp_reference = plan.zmp(t);
        self.last.plan_slack = plan.zmp_outside_support;
        let out = self
            .wbc
            .compute(&self.robot, &m.q, &m.u, &reference)
            .map_err(LocomotionError::Control)?;
        Ok(self.torque_command(&out, m))
    }
}
