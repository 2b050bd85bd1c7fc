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

use std::sync::Arc;

use nalgebra::{Matrix3, Vector3};

use super::command_limits::CommandLimits;
use super::command_shaping::CommandShaper;
use super::wbc::{MotionReference, WbcError, WbcOutput, WbcSettings, WholeBodyController};
use crate::gait::{transition, Gait};
use crate::math::heading_yaw as yaw_of;
use crate::model::{center_of_mass, Data, FootKinematics, Quadruped};
use crate::plan::com::ComState;
use crate::plan::motion::{
    oscillating_axes, plan_motion, MotionPlan, PlanError, PlanStart, PlannerSettings, SwitchAhead,
    VelocityCommand,
};
use crate::plan::swing::{SwingPoint, SwingTrajectory};
use crate::plan::tilt::tilt_acceleration;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocomotionSettings {
    pub planner: PlannerSettings,
    pub wbc: WbcSettings,
    /// A new horizon is planned this often (s).
    pub replan_period: f64,
    /// Stand-up: joint-space PD from the initial pose to the nominal one over this time (s).
    pub stand_up_duration: f64,
    /// The stand-up PD's gains (N m/rad, N m s/rad), scaled to the robot's
    /// weight and height ([`STAND_UP_STIFFNESS`]).
    pub stand_up_kp: f64,
    pub stand_up_kd: f64,
    /// How far below its target a late foot searches for the ground (m).
    pub late_touchdown_depth: f64,
    /// Swing progress after which a measured contact counts as an early touchdown.
    pub early_touchdown_progress: f64,
    /// The standing joint angles the stand-up goes to: the robot's own
    /// stance, the one the planner's heights and footholds were built for
    /// (another robot's angles would hand the standing controller a pose
    /// its references do not match).
    pub nominal_joints: [f64; 12],
    /// Along the axes where the gait's own motion swings within a cycle (see
    /// [`oscillating_axes`]), the footholds' inverted-pendulum term sees the
    /// command plus this share of the cycle-averaged velocity error.
    pub cycle_average_gain: f64,
    /// The walk tracks the command through a reference that changes by at most
    /// this much per second (m/s^2, norm of the planar velocity), as a real
    /// robot accelerates: from a standstill straight to 1 m/s, the first
    /// strides of the 0.8 s trot pitch the body over (2 m/s^2 falls in the
    /// plant, 1.3 m/s^2 walks). NaN or not positive: no limit.
    pub max_command_acceleration: f64,
    /// For gaits that stand on one end's feet (forward in [`oscillating_axes`]:
    /// the bound), the planar limit is at most this (m/s^2). Each pair pushes
    /// for 0.16 s of the bound's 0.4 s cycle; from rest at 1 m/s^2 the knees
    /// ran at their 80 N m limit through the first strides (tilt 0.38 rad,
    /// base down to 0.454 m at 0.5 m/s; 2 m/s^2 fell at 1 m/s), at 0.5 m/s^2
    /// they stay below it (tilt 0.31 rad, 0.48 m, 0 to 1 m/s). NaN or not
    /// positive: `max_command_acceleration` alone.
    pub end_support_command_acceleration: f64,
    /// The same for the yaw rate (rad/s^2).
    pub max_yaw_acceleration: f64,
    /// Integral rate (1/s) of the planner's velocity correction: each second the
    /// command the planner is given moves by this share of the cycle-averaged
    /// velocity error (see [`Locomotion::planner_command`]).
    pub velocity_correction_rate: f64,
    /// Along each axis of the yaw frame the correction stays within this share
    /// of the commanded planar speed (so a standing robot is never driven, and
    /// a push, a stumble or a gait transition's sideways sway cannot wind it
    /// up without bound). Of the speed, not of the command along the axis:
    /// held to the lateral command, zero, the gallop tracking the body plan
    /// drifted 0.16 m/s sideways at 0.5 m/s forward (0.02 with the speed's).
    pub velocity_correction_limit: f64,
    /// Time constant (s) of the low-pass filter on the measured base
    /// velocity's planar deviation from the tracked CoM reference, which a
    /// body plan starts from beyond the tracked plan's velocity (see
    /// `Locomotion::plan_job`).
    pub velocity_offset_time: f64,
    /// For gaits whose base pitches or rolls through the cycle (the plan's
    /// tilt, [`crate::plan::tilt::TiltPlan`]), the walk starts with the base
    /// leaning on four feet for this long (s) to `entry_lean_scale` times the
    /// plan's extreme tilt, and the gait clock then starts at that extreme's
    /// phase: the periodic motion has its rate near zero there, so it is
    /// joined from rest without the offset a level start leaves (a bound
    /// started level on its front pair pitches nose-up by 0.5 rad and more).
    /// The command reference (`max_command_acceleration`) holds while leaning,
    /// so the first stride starts the ramp from rest as the base does.
    pub entry_lean_duration: f64,
    pub entry_lean_scale: f64,
    /// For the gaits whose base tilts (the plan's [`crate::plan::tilt::TiltPlan`]
    /// is not level), a swing foot's reference stays within this distance (m)
    /// of its HAA joint (the legs reach about 0.6 m, see `FootholdParams::l_max`). A
    /// bound's pitching lifts the front hips in the hind stance until a swing
    /// reference near the ground is out of reach; tracked anyway, the knee
    /// runs to its stop and the straight leg's singular Jacobian flings the
    /// foot 0.6 m ahead of its reference (measured: 0.93 m ahead of the CoM,
    /// the reference 0.5 m), and the pair lands late or not at all.
    pub swing_reach: f64,
    /// Track the body plan (docs/ALGORITHMS.md 10.4: the CoM and the base's
    /// roll and pitch as the single-rigid-body plan's forces move them, one
    /// model for every gait, no tilt reference, no entry lean) instead of the
    /// point-mass plan with its derived tilt. Off by default: see
    /// [`LocomotionSettings::tracking_body_plan`] for what it walks.
    pub track_body_plan: bool,
    /// With `track_body_plan`, `swing_reach` applies to the plans whose body
    /// plan tilts the base beyond this (rad): the bound's and gallop's (0.15
    /// to 0.45), not the trot's, pace's or pronk's (below 0.04; clipped at
    /// 0.55 m, the 1 m/s trot's swing feet landed 0.1 s late).
    pub swing_reach_tilt: f64,
    /// Every command the loop is given is clamped to these first; the front
    /// ends read their ranges here.
    pub command_limits: CommandLimits,
}

impl LocomotionSettings {
    pub fn for_robot(robot: &Quadruped, joints: &[f64; 12]) -> Self {
        let mut planner = PlannerSettings::for_robot(robot, joints);
        // The point-mass loop does not read the body plan: not solved per re-plan.
        planner.body = None;
        let weight_height =
            robot.model.total_mass() * planner.com.gravity * robot.standing_height(joints);
        Self {
            planner,
            wbc: WbcSettings::default(),
            replan_period: 0.05,
            stand_up_duration: 1.5,
            stand_up_kp: STAND_UP_STIFFNESS * weight_height,
            stand_up_kd: STAND_UP_DAMPING * weight_height,
            late_touchdown_depth: 0.04,
            early_touchdown_progress: 0.6,
            nominal_joints: *joints,
            cycle_average_gain: 1.0,
            max_command_acceleration: 1.0,
            end_support_command_acceleration: 0.5,
            max_yaw_acceleration: 2.0,
            velocity_correction_rate: 0.5,
            velocity_correction_limit: 0.3,
            velocity_offset_time: 3.0,
            swing_reach: 0.55,
            track_body_plan: false,
            swing_reach_tilt: 0.1,
            entry_lean_duration: 0.5,
            entry_lean_scale: 0.8,
            command_limits: CommandLimits::DEFAULT,
        }
    }

    /// These settings tracking the body plan (`track_body_plan`), its model
    /// built for `robot` standing on `joints`. Measured in the plant: every
    /// preset walks with it at 0.5 m/s within 10 %, the bound and the gallop
    /// without a tilt reference or an entry lean; of the closed-loop suite
    /// run on it, the gallop at 0.3 m/s drifts 0.04 m/s sideways, the trot
    /// falls after the suite's 25 N s lateral push (at other push times as
    /// often as the point-mass loop: 2 and 1 of 16), and the 1 m/s trot on
    /// the state estimate with command latency and stalls falls on 2 of 20
    /// noise seeds (none with the point-mass loop) (docs/ALGORITHMS.md 10.4).
    pub fn tracking_body_plan(mut self, robot: &Quadruped, joints: &[f64; 12]) -> Self {
        self.track_body_plan = true;
        self.planner.body = PlannerSettings::for_robot(robot, joints).body;
        self
    }
}

/// The stand-up's joint stiffness per unit of the robot's weight times its
/// standing height (N m/rad per N m): the default robot's 300 N m/rad at
/// 49.4 kg and 0.554 m. Fixed gains for every robot made a 2.5 kg Solo-12's
/// 31 g shanks ring unstable at the drives' 1 kHz (its plant diverged);
/// scaled, each robot sags about as far under its own weight.
const STAND_UP_STIFFNESS: f64 = 1.117;
/// The same for the stand-up's joint damping (N m s/rad per N m): the
/// default robot's 8 N m s/rad.
const STAND_UP_DAMPING: f64 = 0.0298;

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

/// The start of a walk (see [`LocomotionSettings::entry_lean_duration`]).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Entry {
    /// Decided at the first walking tick (it knows the command).
    Pending,
    /// Leaning on four feet from `start` to `end` to the tilt `target`.
    Lean {
        start: f64,
        end: f64,
        target: nalgebra::Vector2<f64>,
    },
    Done,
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

/// One re-planning problem, posed at a tick and solvable anywhere (it owns
/// everything it needs but the robot): the state at `time`, the command, the
/// gait, the settings and the previous plan for the warm start.
#[derive(Clone, Debug)]
pub struct PlanJob {
    /// Identifies the job for [`Locomotion::accept_plan`].
    pub id: u64,
    /// Measurement time the plan starts at (its local time 0).
    pub time: f64,
    pub start: PlanStart,
    pub command: VelocityCommand,
    // Shared with the loop, so posing a job copies no plan and no gait.
    gait: Arc<Gait>,
    settings: PlannerSettings,
    warm: Option<(Arc<MotionPlan>, f64)>,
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

/// A gait change waiting for its moment (see [`Locomotion::set_gait`]).
#[derive(Clone, Debug)]
struct PendingGait {
    gait: Arc<Gait>,
    /// When the switch happens (measurement time) and the new gait's phase then.
    at: f64,
    phase: f64,
    /// When it was asked for.
    asked: f64,
    /// Phases of the new gait as good as `phase` by their stance sets; the
    /// measured state picks among them at the switch.
    alternatives: [f64; 4],
    alternatives_len: usize,
}

pub struct Locomotion {
    pub robot: Quadruped,
    /// The gait walked now (shared with the planning jobs; [`Locomotion::set_gait`]
    /// replaces it, while walking at the next good moment).
    pub gait: Arc<Gait>,
    pending_gait: Option<PendingGait>,
    pub settings: LocomotionSettings,
    wbc: WholeBodyController,
    data: Data,
    feet: FootKinematics,
    mode: Mode,
    mode_start: f64,
    stand_from: [f64; 12],
    gait_start: f64,
    plan: Option<(Arc<MotionPlan>, f64)>,
    swings: [Option<SwingTrajectory>; 4],
    in_contact: [bool; 4],
    /// The foot touched down before its planned touchdown and stays down until
    /// the planned stance begins (see `walk_tick`).
    landed_early: [bool; 4],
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

/// The swing point `p` moved onto the sphere of radius `reach` about `hip`
/// where it lies outside, its outward velocity and acceleration removed: a
/// pitching base lifts a hip beyond the leg's reach of the ground (a bound's
/// front hips in the hind stance), and a target out of reach drives the knee
/// to its stop, where the straight leg's singular Jacobian flings the foot.
fn within_reach(p: SwingPoint, hip: &Vector3<f64>, reach: f64) -> SwingPoint {
    let d = p.p - hip;
    let n = d.norm();
    if !(reach > 0.0 && n > reach) {
        return p;
    }
    let u = d / n;
    let outward = |v: Vector3<f64>| v - u * v.dot(&u).max(0.0);
    SwingPoint {
        p: hip + u * reach,
        v: outward(p.v),
        a: outward(p.a),
    }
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
            pending_gait: None,
            settings,
            wbc,
            data,
            feet,
            mode: Mode::Stand,
            mode_start: 0.0,
            stand_from: settings.nominal_joints,
            gait_start: 0.0,
            plan: None,
            swings: [None, None, None, None],
            in_contact: [true; 4],
            landed_early: [false; 4],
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

    fn forget_jobs(&mut self) {
        self.job_ready = None;
        self.job_outstanding = None;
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
            // Tracking the body plan, from four feet where the fewest legs
            // lift at once (the point-mass loop enters through its lean).
            let entry = if self.settings.track_body_plan {
                self.gait.entry_phase()
            } else {
                0.0
            };
            self.gait_start = m.time - entry * self.gait.cycle;
            self.plan = None;
            self.forget_jobs();
            self.yaw_reference = yaw_of(&m.q);
            self.velocity_offset = nalgebra::Vector2::zeros();
            self.landed_early = [false; 4];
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
        self.swings = [None, None, None, None];
        self.yaw_reference = yaw_of(&m.q);
        self.command.stop();
        self.entry = Entry::Done;
    }

    /// Replaces the gait. Standing, at once (the phase of the clock is kept).
    /// Walking, at the moment the two gaits' stance sets agree best and the
    /// feet that stand on across it could be placed for it (see
    /// [`transition`]: a trot touchdown 1 to 1.5 cycles away for a trot to a
    /// pace, the pace's four-foot support for the way back), continued at the
    /// new gait's phase that keeps the feet down that are down; where two
    /// phases are as good (either diagonal of a trot), the one whose support
    /// the body's motion fits (its capture point nearest the support line).
    /// Until then the current gait is walked on, its steps placed for the
    /// switch ([`SwitchAhead`]); then the plan is dropped and the first plan of the
    /// new gait starts from the measured state [2-19]. A second call before the
    /// switch replaces the waiting gait (the moment is counted afresh unless
    /// only its cycle differs), and
    /// [`Locomotion::requested_gait`] is the gait asked for last. Jobs posed
    /// before the call are stale either way.
    pub fn set_gait(&mut self, gait: Gait, m: &Measurement) {
        self.forget_jobs();
        if self.mode != Mode::Walk || !m.time.is_finite() {
            self.pending_gait = None;
            self.install_gait(Arc::new(gait), m.time, self.phase(m.time));
            return;
        }
        // The same footfall pattern again (the preset picked twice, only the
        // cycle edited): its moment stands, so edits do not put it off.
        if let Some(p) = &mut self.pending_gait {
            if p.gait.legs == gait.legs {
                p.gait = Arc::new(gait);
                return;
            }
        }
        let t = transition(&self.gait, self.phase(m.time), &gait);
        self.pending_gait = Some(PendingGait {
            gait: Arc::new(gait),
            at: m.time + t.delay,
            phase: t.phase,
            asked: m.time,
            alternatives: t.alternatives,
            alternatives_len: t.alternatives_len.min(4),
        });
    }

    /// The gait asked for last: the one walked, or the one waiting to take over.
    pub fn requested_gait(&self) -> &Gait {
        match &self.pending_gait {
            Some(p) => &p.gait,
            None => &self.gait,
        }
    }

    /// When a gait waiting to take over will (measurement time), if one is.
    pub fn gait_switch_time(&self) -> Option<f64> {
        self.pending_gait.as_ref().map(|p| p.at)
    }

    /// The new gait's clock reads `phase` at time `at`.
    fn install_gait(&mut self, gait: Arc<Gait>, at: f64, phase: f64) {
        self.gait = gait;
        if at.is_finite() && phase.is_finite() {
            self.gait_start = at - phase * self.gait.cycle;
        }
        self.plan = None;
        self.forget_jobs();
    }

    /// Leaving the walk, a waiting gait is not lost: it takes over at once.
    fn take_pending_gait_now(&mut self, m: &Measurement) {
        if let Some(p) = self.pending_gait.take() {
            self.install_gait(p.gait, m.time, self.phase(m.time));
        }
    }

    /// Switches to the waiting gait once its moment has come. Its clock is set
    /// from the moment, not the tick, so the phase never reads before the
    /// chosen one (just before a touchdown the stance set is another).
    fn switch_gait_if_due(&mut self, m: &Measurement) {
        if self.pending_gait.as_ref().is_some_and(|p| m.time >= p.at) {
            if let Some(p) = self.pending_gait.take() {
                let mut phase = p.phase;
                let mut fit = self.support_fit(m, &p.gait, phase);
                for &alt in &p.alternatives[..p.alternatives_len] {
                    let f = self.support_fit(m, &p.gait, alt);
                    if f < fit - 1e-9 {
                        (phase, fit) = (alt, f);
                    }
                }
                self.install_gait(p.gait, p.at, phase);
            }
        }
    }

    /// How far the capture point `c + v / omega` (the inverted-pendulum term
    /// of the footholds [2-20]) lies from the support the new gait starts on at `phase` (0 for three
    /// feet or more, or none): a pace's four-foot support ends with the body
    /// swaying towards the pair just landed, and of the two diagonals a trot
    /// may go on with, the one along that motion keeps it, the other has the
    /// body tip off its line at once.
    fn support_fit(&self, m: &Measurement, gait: &Gait, phase: f64) -> f64 {
        let mut feet = [nalgebra::Vector2::zeros(); 4];
        let mut n = 0;
        for leg in 0..4 {
            if gait.in_stance(leg, phase) {
                feet[n] = self.feet.position[leg].xy();
                n += 1;
            }
        }
        let h = self.settings.planner.com_height.max(1e-3);
        let omega = (self.settings.planner.com.gravity.abs() / h).sqrt();
        let capture = nalgebra::Vector2::new(m.q[0] + m.u[0] / omega, m.q[1] + m.u[1] / omega);
        match n {
            1 => (capture - feet[0]).norm(),
            2 => {
                let d = feet[1] - feet[0];
                let len = d.norm();
                if len < 1e-6 {
                    (capture - feet[0]).norm()
                } else {
                    let normal = nalgebra::Vector2::new(-d.y, d.x) / len;
                    (capture - feet[0]).dot(&normal).abs()
                }
            }
            _ => 0.0,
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
    /// The command rate limited (`max_command_acceleration`, or for the
    /// gaits that stand on one end's pair `end_support_command_acceleration`).
    fn limit_command(&mut self, command: &VelocityCommand, dt: f64) -> VelocityCommand {
        let unlimited = |a: f64| a.is_nan() || a <= 0.0;
        let mut a = self.settings.max_command_acceleration;
        let end = self.settings.end_support_command_acceleration;
        if end > 0.0 && (unlimited(a) || a > end) && oscillating_axes(&self.gait)[0] {
            a = end;
        }
        self.command
            .rate_limited(command, dt, a, self.settings.max_yaw_acceleration)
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

    /// The re-planning problem at measurement `m` [2-19 starts from the measured state].
    fn plan_job(&mut self, m: &Measurement, command: &VelocityCommand) -> PlanJob {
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
        settings.switch_ahead = self.switch_ahead(m);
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

    /// What the steps landing before a waiting gait switch must know of it
    /// (only those whose swing starts after the switch was asked for: a foot
    /// retargeted late in its swing lands moving and pushes the body): how
    /// long each of them will stand (the rest of the current gait's stance
    /// until the switch, then the new gait's until its liftoff) and whether
    /// they take the new gait's stance width.
    fn switch_ahead(&self, m: &Measurement) -> Option<SwitchAhead> {
        let p = self.pending_gait.as_ref()?;
        let (old, new) = (&*self.gait, &*p.gait);
        let phase = self.phase(m.time);
        let line_gait = oscillating_axes(new)[1];
        let mut ahead = SwitchAhead {
            stance_duration: [None; 4],
            line_gait: [false; 4],
        };
        for leg in 0..4 {
            let touchdown = m.time + (old.legs[leg].touchdown - phase).rem_euclid(1.0) * old.cycle;
            let liftoff = touchdown - (1.0 - old.stance_fraction(leg)) * old.cycle;
            if liftoff < p.asked - 1e-6 {
                continue;
            }
            ahead.line_gait[leg] = line_gait;
            if touchdown <= p.at + 1e-6 {
                // Which of the equally good phases the switch takes is known only
                // then: a foot is placed for the longest stance it may get.
                let after = p.alternatives[..p.alternatives_len]
                    .iter()
                    .filter(|&&phase| new.in_stance(leg, phase))
                    .map(|&phase| (new.legs[leg].liftoff - phase).rem_euclid(1.0) * new.cycle)
                    .fold(0.0, f64::max);
                ahead.stance_duration[leg] = Some(p.at - touchdown + after);
            }
        }
        Some(ahead)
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

    /// The entry lean of a walk (see [`LocomotionSettings::entry_lean_duration`]):
    /// the tick's command while leaning, `None` once walking.
    fn entry_tick(
        &mut self,
        m: &Measurement,
        command: &VelocityCommand,
    ) -> Option<Result<JointCommand, LocomotionError>> {
        // The tick that decides the entry solves a plan: reported as a re-plan.
        let mut planned = false;
        if self.entry == Entry::Pending {
            self.entry = Entry::Done;
            let duration = self.settings.entry_lean_duration;
            let lean = !self.settings.track_body_plan && duration.is_finite() && duration > 0.0;
            if lean && oscillating_axes(&self.gait)[0] {
                let phase = self.phase(m.time);
                let job = self.plan_job(m, command);
                planned = true;
                let extreme = job
                    .solve(&self.robot)
                    .ok()
                    .and_then(|plan| plan.tilt.extreme(self.gait.cycle));
                if let Some((t, angle)) = extreme {
                    let end = m.time + duration;
                    self.gait_start = end - (phase * self.gait.cycle + t);
                    let target = angle * self.settings.entry_lean_scale;
                    self.entry = Entry::Lean {
                        start: m.time,
                        end,
                        target,
                    };
                }
            }
        }
        let Entry::Lean { start, end, target } = self.entry else {
            return None;
        };
        if m.time >= end {
            self.entry = Entry::Done;
            self.plan = None;
            self.command.forget_track();
            return None;
        }
        // Quintic blend from level, at rest at both ends.
        let d = end - start;
        let s = ((m.time - start) / d).clamp(0.0, 1.0);
        let blend = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        let blend_rate = 30.0 * s * s * (1.0 - s) * (1.0 - s) / d;
        let out = self.four_feet_tick(m, &(target * blend), &(target * blend_rate));
        self.last.replanned = planned;
        Some(out)
    }

    /// Tracks `plan` from now on; its local time 0 is `t0`.
    fn install_plan(&mut self, plan: MotionPlan, t0: f64, now: f64) {
        // Active swings keep flying; they only re-aim at the new footholds.
        let t = now - t0;
        for leg in 0..4 {
            if plan.in_stance(leg, t) {
                continue;
            }
            if let Some(sw) = &mut self.swings[leg] {
                if let Some(k) = plan.touchdown_times[leg].iter().position(|&td| td > t) {
                    let target = plan.footholds[leg][k];
                    let td = t0 + plan.touchdown_times[leg][k];
                    let _ = sw.retarget(now, target, td.max(now + 0.02));
                }
            }
        }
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
            self.settings.velocity_correction_rate,
            self.settings.velocity_correction_limit,
        );
        // A re-plan less than a minimum segment before a contact event would
        // merge that event to the plan's start [docs/ALGORITHMS.md 2.2]: the liftoff would
        // come up to 20 ms early, before the incoming feet are down (a flight
        // the trot does not plan). It waits for the event instead.
        let due = match &self.plan {
            None => true,
            Some((_, t0)) => {
                m.time - t0 >= self.settings.replan_period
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
        let mut contacts = [false; 4];
        for leg in 0..4 {
            let planned = plan.in_stance(leg, t);
            // A foot within a centimetre of the ground counts as down (contact sensing flickers).
            let near_ground = self.feet.position[leg].z < self.robot.legs[leg].foot_radius + 0.01;
            let c = if planned {
                self.landed_early[leg] = false;
                // Late touchdown: a foot planned down that feels nothing and is still
                // in the air keeps searching downward.
                match (&mut self.swings[leg], m.contacts[leg] || near_ground) {
                    (Some(sw), false) if m.time < sw.touchdown_time() + 0.15 => {
                        let _ = sw.extend_downward(m.time, 0.3, self.settings.late_touchdown_depth);
                        false
                    }
                    _ => true,
                }
            } else if self.landed_early[leg] {
                // A foot that touched down early stays down until its planned
                // stance: taken for a liftoff, it would fly a second swing to the
                // same foothold and land after the planned touchdown (a short
                // flight at every pair switch of a fast trot).
                true
            } else {
                match &self.swings[leg] {
                    // Early touchdown: late in the swing, a felt contact is a contact.
                    Some(sw) if m.contacts[leg] => {
                        let progress = (m.time - sw.liftoff_time())
                            / (sw.touchdown_time() - sw.liftoff_time()).max(1e-6);
                        let early = progress > self.settings.early_touchdown_progress;
                        self.landed_early[leg] = early;
                        early
                    }
                    _ => false,
                }
            };
            if c {
                if let Some(sw) = &mut self.swings[leg] {
                    sw.touchdown_early(m.time);
                }
                self.swings[leg] = None;
            } else if self.swings[leg].is_none() && self.in_contact[leg] {
                // Liftoff: a new swing from where the foot is to the planned foothold.
                let k = plan.touchdown_times[leg]
                    .iter()
                    .position(|&td| td > t + 1e-6);
                if let Some(k) = k {
                    let td = t0 + plan.touchdown_times[leg][k];
                    if let Ok(sw) = SwingTrajectory::new(
                        self.feet.position[leg],
                        m.time,
                        plan.footholds[leg][k],
                        td.max(m.time + 0.02),
                        self.settings.planner.swing_apex,
                    )
                    .and_then(|s| {
                        s.with_touchdown_speed(self.settings.planner.swing_touchdown_speed)
                    }) {
                        self.swings[leg] = Some(sw);
                    }
                }
            }
            contacts[leg] = c;
        }
        self.in_contact = contacts;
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
        let robot = &self.robot;
        let feet = std::array::from_fn(|leg| match &self.swings[leg] {
            Some(sw) => {
                let hip = base + base_rotation * robot.legs[leg].hip_in_base;
                within_reach(sw.eval(m.time), &hip, reach)
            }
            None => SwingPoint {
                p: self.feet.position[leg],
                v: Vector3::zeros(),
                a: Vector3::zeros(),
            },
        });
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
