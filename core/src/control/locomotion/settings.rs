//! The control loop's settings: one documented struct, each default in its
//! field's doc or [`LocomotionSettings::for_robot`].

use crate::control::wbc::WbcSettings;
use crate::control::CommandLimits;
use crate::model::Quadruped;
use crate::plan::motion::PlannerSettings;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocomotionSettings {
    pub planner: PlannerSettings,
    pub wbc: WbcSettings,
    /// A new horizon is planned this often (s).
    pub replan_period: f64,
    /// Stand-up: joint-space PD from the initial pose to the nominal one over this time (s).
    pub stand_up_duration: f64,
    /// The stand-up PD's gains (N m/rad, N m s/rad), scaled to the robot's
    /// weight and height (`STAND_UP_STIFFNESS`).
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
    /// [`crate::plan::motion::oscillating_axes`]), the footholds' inverted-pendulum term sees the
    /// command plus this share of the cycle-averaged velocity error.
    pub cycle_average_gain: f64,
    /// The walk tracks the command through a reference that changes by at most
    /// this much per second (m/s^2, norm of the planar velocity), as a real
    /// robot accelerates; one rate for every gait. From a standstill straight
    /// to 1 m/s the first strides of the 0.8 s trot pitch the body over (2 m/s^2
    /// fell in the plant, 1.3 walked). Over the 210 agreement cases, 1 m/s^2
    /// for every gait walked 93; with the bound-like gaits (standing on one
    /// end's pair) held to 0.5, 98; 0.5 for every gait walks 98 as well,
    /// without the per-gait rule (the perturbed pronks and free gaits with an
    /// end-pair phase needed the slower start as much as the bound), and
    /// agrees with the verdict on 1.9 % more. NaN or not positive: no limit.
    pub max_command_acceleration: f64,
    /// The same for the yaw rate (rad/s^2).
    pub max_yaw_acceleration: f64,
    /// Integral rate (1/s) of the planner's velocity correction: each second the
    /// command the planner is given moves by this share of the cycle-averaged
    /// velocity error (see [`super::Locomotion::planner_command`]).
    pub velocity_correction_rate: f64,
    /// Along each axis of the yaw frame the correction stays within this share
    /// of the commanded planar speed (so a standing robot is never driven, and
    /// a push, a stumble or a gait transition's sideways sway cannot wind it
    /// up without bound). Of the speed, not of the command along the axis:
    /// held to the lateral command, zero, the gallop tracking the body plan
    /// drifted 0.16 m/s sideways at 0.5 m/s forward (0.02 with the speed's).
    /// At 0.3 of the speed the gallop at 0.3 m/s drifted 0.048 m/s sideways,
    /// its correction at the limit all the while; at 0.5 it drifts 0.019.
    pub velocity_correction_limit: f64,
    /// The correction's limit is taken of at least this speed (m/s), so
    /// that a walk commanded slower than it, in place included, still
    /// corrects its drift: at zero command the pronk drifted 0.07 m/s
    /// backward and the flying trot 0.08, neither corrected at all.
    pub velocity_correction_min_speed: f64,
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
    /// model for every gait, no tilt reference, no entry lean), the default;
    /// off ([`LocomotionSettings::point_mass`]), the point-mass plan with its
    /// derived tilt, kept to compare against.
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
    /// Whether the default loop ([`LocomotionSettings::for_robot`]) tracks
    /// the body plan: what the agreement trials and the page's verdict ask
    /// of the loop they judge, read here rather than repeated.
    pub const TRACKS_BODY_PLAN: bool = true;

    pub fn for_robot(robot: &Quadruped, joints: &[f64; 12]) -> Self {
        let planner = PlannerSettings::for_robot(robot, joints);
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
            max_command_acceleration: 0.5,
            max_yaw_acceleration: 2.0,
            velocity_correction_rate: 0.5,
            velocity_correction_limit: 0.5,
            velocity_correction_min_speed: 0.2,
            velocity_offset_time: 3.0,
            swing_reach: 0.55,
            track_body_plan: LocomotionSettings::TRACKS_BODY_PLAN,
            swing_reach_tilt: 0.1,
            entry_lean_duration: 0.5,
            entry_lean_scale: 0.8,
            command_limits: CommandLimits::DEFAULT,
        }
    }

    /// These settings with the point-mass loop instead of the body plan
    /// (`track_body_plan` off, no body plan solved per re-plan): the loop
    /// before the body plan, its tilt derived from the ZMP's error and its
    /// walks entered through a lean (docs/ALGORITHMS.md 9), kept for
    /// comparison (`quadctl sim --point-mass`, `quadctl agree --point-mass-loop`).
    pub fn point_mass(mut self) -> Self {
        self.track_body_plan = false;
        self.planner = self.planner.with_point_mass_patches();
        self.planner.body = None;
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
