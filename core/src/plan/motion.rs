//! The whole planner of one horizon: contact schedule -> footholds -> support
//! polygons -> CoM SQP -> swing trajectories, bundled as the [`MotionPlan`] the
//! controller and the page both read.

use nalgebra::{Vector2, Vector3};

use super::com::{
    plan_com_warm, ComOptions, ComPlan, ComPlanError, ComSegment, ComState, PathReference,
};
use super::foothold::{
    optimize_footholds_projection, FootholdError, FootholdInput, FootholdParams, ReachRegion,
};
use super::srb::{plan_srb, SrbModel, SrbPlan, SrbSettings};
use super::swing::{SwingError, SwingPoint, SwingTrajectory};
use super::tilt::{TiltModel, TiltPlan};
use crate::gait::{
    ContactSchedule, EventKind, Gait, GaitError, PolygonOptions, SupportSequence,
    DEFAULT_MIN_SEGMENT,
};
use crate::model::Quadruped;

/// Everything the planner is tuned by.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannerSettings {
    pub com: ComOptions,
    pub footholds: FootholdParams,
    pub polygon: PolygonOptions,
    /// Swing apex above the higher end point (m).
    pub swing_apex: f64,
    /// Downward foot speed at the planned touchdown (m/s; see
    /// [`SwingTrajectory::with_touchdown_speed`]): the foot arrives moving, so
    /// a millimetre of height error shifts the touchdown by 1 mm / speed
    /// instead of the ~10 ms a foot coming to rest takes for its last millimetre.
    pub swing_touchdown_speed: f64,
    /// The most a re-plan may add to a swinging foot's acceleration (m/s^2)
    /// by moving its foothold: the foothold of a foot in the air moves at
    /// most `a T^2 / 5.77` from where the last plan put it, `T` the time to
    /// its touchdown (docs/ALGORITHMS.md 4.5). [`PlannerSettings::for_robot`]
    /// takes what the legs' joints can give a foot ([`foot_acceleration_limit`]).
    pub swing_retarget_acceleration: f64,
    /// CoM height above the ground the plan keeps (m).
    pub com_height: f64,
    /// Contact segments shorter than this are merged (s).
    pub min_segment: f64,
    /// Horizon length in gait cycles.
    pub horizon_cycles: f64,
    /// Where each foot stands under its hip in the nominal stance, in the base
    /// frame (x, y of the foot; z of the hip): the "hip projection" of the
    /// default foothold and the centre of the reachability polygon.
    pub nominal_feet: [Vector3<f64>; 4],
    /// For gaits that stand on one side's pair (pace), the lateral offsets of
    /// `nominal_feet` are scaled by this: the CoM sways from one support line to
    /// the other, and the nearer the lines, the slower the sway (the default
    /// robot's feet stand 0.285 m out; at full width the pace crosses at 0.85 m/s).
    pub line_gait_width_scale: f64,
    /// For the same gaits, the footholds' inverted-pendulum gain is scaled by
    /// this (the pace's lateral mode, fed back on the cycle-averaged velocity,
    /// grows over a few cycles with the full gain).
    pub line_gait_ip_scale: f64,
    /// For gaits without a flight phase, the hard bound on the CoM's height
    /// deviation from the reference (`ComOptions::max_height_deviation`, m): the
    /// SQP may otherwise heave the body by 10 cm and more to ease a two-foot
    /// line's ZMP constraint, which stretches the legs straight.
    pub grounded_height_deviation: f64,
    /// For statically stable gaits (three or more feet down at every instant,
    /// see [`statically_stable`]), the footholds' velocity-tracking weight
    /// `w_velocity` is scaled by this. The CoM of such a gait only moves
    /// inside its support triangles, so the footholds lead it: with the
    /// default weights the static walk's plan averages 0.083 m/s for a 0.1 m/s
    /// command, with twice the weight on the neutral point 0.089 m/s.
    pub static_gait_velocity_weight_scale: f64,
    /// For gaits that stand on one end's feet (bound, gallop: see
    /// [`oscillating_axes`]), the support polygons the CoM plan's ZMP must
    /// stay in are grown by this (m). A line of two feet 0.4 m ahead of the
    /// CoM (0.51 m high) holds the point-mass ZMP only with a backward push
    /// of 0.77 times the normal force, outside the friction cone: there the
    /// body pitches instead, and [`TiltPlan`] turns the ZMP's offset from the
    /// feet into the pitch reference (0.35: bound steady cycles pitch about
    /// +-0.29 rad; 0.2 and less leave the plan braking at the friction limit).
    pub end_support_growth: f64,
    /// For the same gaits, the growth of the polygon around a single foot
    /// (m) instead of [`end_support_growth`](Self::end_support_growth), as in
    /// the gallop's phases between the two feet of a pair. Grown as far as an
    /// end pair's line, it lets the ZMP sit 0.4 m to the side of the one foot:
    /// a roll moment that the tilt bound (and the roll inertia, a fifth of the
    /// pitch's) cannot follow, and the body falls off the foot. Measured in
    /// the plant, 20 s at 0.5 m/s of a 0.4 s rotary gallop, duty 0.4, 0.1
    /// cycle between a pair's feet: 0 and 0.05 tip over, 0.08 to 0.12 gallop
    /// (min height 0.47 m, max tilt 0.33 rad), 0.15 sinks to 0.26 m at
    /// 0.3 m/s, 0.2 and more fall, as does 0.35 (the end pairs' growth). With
    /// 0.35 the lead between a pair's feet could be at most 0.05 cycle.
    pub single_foot_support_growth: f64,
    /// For the same gaits, the forward offsets of `nominal_feet` are scaled
    /// by this: the nearer the feet to the CoM, the smaller the moment of
    /// their push and the pitching.
    pub end_support_length_scale: f64,
    /// For the same gaits, the CoM height the plan keeps is shifted by this
    /// (m). Two effects pull against each other: straighter legs have a
    /// shorter knee lever (each end's pair carries the whole weight for 0.4 of
    /// the cycle, and at the standing knee bend the 80 N m knees hold only
    /// 1.75 times a pair's share), but a pitching base lifts the far end's
    /// hips, and with the CoM at standing height a bound's front hips rise
    /// beyond the legs' reach of the ground in the hind stance. Measured in
    /// the plant at 0.5 m/s: +0.03 falls in the third cycle, 0 near 2.4 s,
    /// -0.03 bounds 20 s, -0.05 falls in the first cycle.
    pub end_support_height: f64,
    /// The robot's mass and locked inertia for the base tilt the plan implies
    /// ([`TiltPlan`]); `max_angle` 0 keeps the base level. For the bound 0.25
    /// rad (0.3 lifts the front hips out of reach and collapses within 20 s,
    /// 0.2 pitches too little for the plan's moments).
    pub tilt: TiltModel,
    /// A gait switch ahead (set by the control loop while one waits, `None`
    /// otherwise): the feet that land before it are placed for it.
    pub switch_ahead: Option<SwitchAhead>,
    /// The single-rigid-body model and its plan's settings (docs/ALGORITHMS.md
    /// section 10); `None` plans the point-mass motion only.
    pub body: Option<(SrbModel, SrbSettings)>,
}

/// What the footholds of the steps that land before a gait switch must know
/// about the gait after it (see [`Locomotion::set_gait`](crate::control::Locomotion::set_gait)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwitchAhead {
    /// Per leg, how long the stance that its next touchdown begins lasts (s),
    /// where that stance runs into the new gait (the rest of the current
    /// gait's stance plus the new gait's until its liftoff); `None` where the
    /// current gait's own stance applies. The velocity-tracking foothold puts
    /// the foot half of it ahead [2-20], so a foot that stands on across the
    /// switch is not left behind its hip.
    pub stance_duration: [Option<f64>; 4],
    /// Per leg, whether the new gait's stance width applies to its next
    /// step already: the new gait stands on one side's pair (pace), whose
    /// narrower stance (`line_gait_width_scale`) it then starts on, rather than
    /// on the current gait's wider support lines. The control loop sets it only
    /// for steps whose swing starts after the switch was asked for (moving a
    /// landing foot sideways late in its swing would push the body).
    pub line_gait: [bool; 4],
}

impl PlannerSettings {
    /// The point-mass loop's per-gait settings (docs/ALGORITHMS.md 9.1) that
    /// the body-plan loop does without: `line_gait_ip_scale` 0.5,
    /// `static_gait_velocity_weight_scale` 2 and `end_support_height`
    /// -0.03 m. Without them the body-plan loop passes its whole closed-loop
    /// suite; the point-mass loop's bound falls at 4 s without the height.
    pub fn with_point_mass_patches(mut self) -> Self {
        self.line_gait_ip_scale = 0.5;
        self.static_gait_velocity_weight_scale = 2.0;
        self.end_support_height = -0.03;
        self
    }

    /// Defaults for `robot` standing with joint angles `joints`: the CoM height
    /// and the nominal foot positions come from its kinematics.
    pub fn for_robot(robot: &Quadruped, joints: &[f64; 12]) -> Self {
        let start = PlanStart::standing(robot, joints);
        let nominal_feet = std::array::from_fn(|k| {
            let f = start.feet[k] - start.base_position;
            Vector3::new(f.x, f.y, robot.legs[k].hip_in_base.z)
        });
        Self {
            com: ComOptions::default(),
            footholds: FootholdParams::default(),
            polygon: PolygonOptions::default(),
            swing_apex: 0.08,
            swing_touchdown_speed: 0.3,
            swing_retarget_acceleration: foot_acceleration_limit(robot, joints),
            com_height: start.com.p.z,
            min_segment: DEFAULT_MIN_SEGMENT,
            horizon_cycles: 1.0,
            nominal_feet,
            line_gait_width_scale: 0.6,
            line_gait_ip_scale: 1.0,
            grounded_height_deviation: 0.04,
            static_gait_velocity_weight_scale: 1.0,
            switch_ahead: None,
            body: Some((
                SrbModel::for_robot(robot, joints, ComOptions::default().gravity),
                SrbSettings::for_height(start.com.p.z),
            )),
            end_support_growth: 0.35,
            single_foot_support_growth: 0.1,
            end_support_length_scale: 0.85,
            end_support_height: 0.0,
            tilt: TiltModel {
                mass: robot.model.total_mass(),
                inertia: locked_inertia(robot, joints),
                max_angle: 0.25,
                dt: 0.0025,
                kp: 144.0,
                kd: 24.0,
                authority: 0.1,
            },
        }
    }
}

/// The state a plan starts from (inertial frame, flat ground at z = 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanStart {
    pub base_position: Vector3<f64>,
    pub base_yaw: f64,
    pub base_velocity: Vector3<f64>,
    /// Base roll and pitch (rad, about the yaw frame's x and y axes, as the
    /// body plan's [docs/ALGORITHMS.md 10.2]).
    pub base_tilt: Vector2<f64>,
    /// Base angular velocity (world, rad/s).
    pub base_angular_velocity: Vector3<f64>,
    /// The feet's forces the tracked body plan has now (world, N), where
    /// there is one: the next body plan starts from them (docs/ALGORITHMS.md 10.3).
    pub contact_forces: Option<[Vector3<f64>; 4]>,
    pub com: ComState,
    /// Foot contact points.
    pub feet: [Vector3<f64>; 4],
    /// Gait phase at the start of the horizon.
    pub phase: f64,
    /// Per leg, the time (s from the start) until which it stays down
    /// whatever the gait's clock says, its first liftoff of a walk from
    /// standing ([`Gait::first_liftoffs`], docs/ALGORITHMS.md 7.3); 0: the
    /// clock's stance.
    pub held: [f64; 4],
}

/// High-level velocity command in the torso's yaw frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VelocityCommand {
    pub v: Vector2<f64>,
    pub omega_z: f64,
}

/// One planned swing of one leg.
#[derive(Clone, Debug)]
pub struct Swing {
    pub leg: usize,
    pub trajectory: SwingTrajectory,
}

/// The planned motion over one horizon.
#[derive(Clone, Debug)]
pub struct MotionPlan {
    pub gait: Gait,
    pub start: PlanStart,
    pub command: VelocityCommand,
    pub schedule: ContactSchedule,
    pub support: SupportSequence,
    pub com: ComPlan,
    /// Footholds of every touchdown of each leg in the horizon, then the first one after it.
    pub footholds: [Vec<Vector3<f64>>; 4],
    pub touchdown_times: [Vec<f64>; 4],
    /// Reach region of each foothold [2-22]: its touchdown and liftoff polygons.
    pub reach: [Vec<ReachRegion>; 4],
    pub swings: Vec<Swing>,
    /// The base roll and pitch the CoM plan implies where its ZMP leaves the support.
    pub tilt: TiltPlan,
    /// The body's motion and the feet's forces on the single-rigid-body model
    /// (docs/ALGORITHMS.md section 10; `None` where [`PlannerSettings::body`]
    /// is, or where its QP failed).
    pub body: Option<SrbPlan>,
    /// How far the plan's ZMP leaves the support polygons of its segments (m):
    /// the ZMP slack, and for the gaits whose polygons the plan grows
    /// ([`PlannerSettings::end_support_growth`]) also what the growth lets it
    /// use (sampled 8 times as densely as the constraints), for which the base
    /// tilt ([`MotionPlan::tilt`]) stands in. What the page and the logs
    /// report as the plan's slack.
    pub zmp_outside_support: f64,
}

/// Why a horizon could not be planned; each part says what was wrong.
#[derive(Clone, Debug, PartialEq)]
pub enum PlanError {
    Gait(GaitError),
    Footholds(FootholdError),
    Com(ComPlanError),
    Swing(SwingError),
    InvalidInput(String),
}

impl std::fmt::Display for PlanError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlanError::Gait(e) => write!(f, "gait: {e}"),
            PlanError::Footholds(e) => write!(f, "footholds: {e}"),
            PlanError::Com(e) => write!(f, "{e}"),
            PlanError::Swing(e) => write!(f, "swing legs: {e}"),
            PlanError::InvalidInput(m) => write!(f, "invalid planner input: {m}"),
        }
    }
}

impl std::error::Error for PlanError {}

impl From<GaitError> for PlanError {
    fn from(e: GaitError) -> Self {
        PlanError::Gait(e)
    }
}
impl From<FootholdError> for PlanError {
    fn from(e: FootholdError) -> Self {
        PlanError::Footholds(e)
    }
}
impl From<ComPlanError> for PlanError {
    fn from(e: ComPlanError) -> Self {
        PlanError::Com(e)
    }
}
impl From<SwingError> for PlanError {
    fn from(e: SwingError) -> Self {
        PlanError::Swing(e)
    }
}

/// Which horizontal axes of the gait's own periodic motion swing back and forth
/// within a cycle (yaw frame: forward, lateral). A support of feet all on one
/// side (pace: a lateral pair) makes the CoM sway sideways from one support
/// line to the other; a support of feet all at one end (bound: the fore or the
/// hind pair) makes it surge and pitch; a single foot does both. Diagonal pairs,
/// three or four feet, and flight leave the horizontal velocity nearly steady.
pub fn oscillating_axes(gait: &Gait) -> [bool; 2] {
    let (intervals, n) = gait.stance_intervals();
    let mut axes = [false; 2];
    for stance in intervals[..n].iter().map(|i| &i.stance) {
        // LF 0, RF 1, LH 2, RH 3: left = even, front = 0 or 1.
        let Some(first) = (0..4).find(|&l| stance[l]) else {
            continue;
        };
        let down = || (0..4).filter(|&l| stance[l]);
        axes[0] |= down().all(|l| (l < 2) == (first < 2));
        axes[1] |= down().all(|l| l % 2 == first % 2);
    }
    axes
}

/// Whether at least three feet of the gait are down at every phase (a static
/// walk): its support is always a polygon with area, never a line or a point.
pub fn statically_stable(gait: &Gait) -> bool {
    let (intervals, n) = gait.stance_intervals();
    intervals[..n]
        .iter()
        .all(|i| i.stance.iter().filter(|&&s| s).count() >= 3)
}

/// Time of the first touchdown of `leg` at or after `t` (gait time from the horizon start).
fn next_touchdown(gait: &Gait, start_phase: f64, leg: usize, t: f64) -> f64 {
    let phase = (start_phase + t / gait.cycle).rem_euclid(1.0);
    let mut d = gait.legs[leg].touchdown - phase;
    if d.abs() < 1e-9 {
        d = 0.0;
    } else if d < 0.0 {
        d += 1.0;
    }
    t + d * gait.cycle
}

/// The foothold `p` of `leg`, in the air and touching down `t` from now,
/// moved toward the foothold the last plan (`warm`) gave the same touchdown
/// no further than the swing can still follow: a re-aim by `d` in the time
/// `t` left asks the foot for `5.77 d / t^2` more acceleration (the peak of a
/// quintic from rest to rest, `10 sqrt(3) / 3`), which
/// [`PlannerSettings::swing_retarget_acceleration`] bounds. Unbounded, a
/// foothold moved 14 cm 46 ms before touchdown (the 25 N s push, caught by
/// the swinging fore foot) was more than the leg could follow: the foot
/// lagged, overshot its target by 18 cm and landed with 3.3 kN.
fn within_swing_reach(
    p: Vector2<f64>,
    leg: usize,
    t: f64,
    warm: Option<(&MotionPlan, f64)>,
    settings: &PlannerSettings,
) -> Vector2<f64> {
    let Some((prev, shift)) = warm else { return p };
    let tolerance = settings.min_segment.max(1e-6);
    let j = prev.touchdown_times[leg]
        .iter()
        .position(|&td| (td - shift - t).abs() <= tolerance);
    let Some(old) = j.and_then(|j| prev.footholds[leg].get(j)).map(|f| f.xy()) else {
        return p;
    };
    let reach = settings.swing_retarget_acceleration.max(0.0) * t * t / (10.0 * 3f64.sqrt() / 3.0);
    let d = p - old;
    let n = d.norm();
    if n > reach && n.is_finite() {
        old + d * (reach / n)
    } else {
        p
    }
}

fn finite3(v: &Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn check_start(start: &PlanStart, command: &VelocityCommand) -> Result<(), PlanError> {
    let ok = finite3(&start.base_position)
        && finite3(&start.base_velocity)
        && start.base_yaw.is_finite()
        && finite3(&start.com.p)
        && finite3(&start.com.v)
        && finite3(&start.com.a)
        && start.feet.iter().all(finite3)
        && start.phase.is_finite()
        && start.held.iter().all(|h| h.is_finite())
        && command.v.iter().all(|x| x.is_finite())
        && command.omega_z.is_finite();
    if ok {
        Ok(())
    } else {
        Err(PlanError::InvalidInput(
            "the start state or the command holds a non-finite number".into(),
        ))
    }
}

/// Plans one horizon from `start` (docs/ALGORITHMS.md sections 2 to 5).
///
/// `warm` is a previous plan and its time shift (its time `t + shift` is the
/// new plan's `t`), used to start the SQP.
pub fn plan_motion(
    robot: &Quadruped,
    gait: &Gait,
    start: &PlanStart,
    command: &VelocityCommand,
    settings: &PlannerSettings,
    warm: Option<(&MotionPlan, f64)>,
) -> Result<MotionPlan, PlanError> {
    check_start(start, command)?;
    if !(settings.com_height.is_finite() && settings.com_height > 0.0) {
        return Err(PlanError::InvalidInput(format!(
            "CoM height {} m",
            settings.com_height
        )));
    }
    let horizon = settings.horizon_cycles * gait.cycle;
    let schedule = ContactSchedule::with_held_legs(
        gait,
        start.phase,
        horizon,
        settings.min_segment,
        &start.held,
    )?;

    // Touchdown times: those in the horizon (after merging) and the next one
    // after it (after the hold, for a leg held beyond the horizon).
    let touchdown_times: [Vec<f64>; 4] = std::array::from_fn(|leg| {
        let mut t = schedule.touchdown_times(leg).to_vec();
        let from = horizon.max(start.held[leg]);
        t.push(next_touchdown(gait, schedule.start_phase(), leg, from));
        t
    });

    // A leg counts as down at the start unless its first event is a touchdown after t = 0.
    let start_in_stance = |leg: usize| {
        schedule
            .events()
            .iter()
            .find(|e| e.leg == leg)
            .map(|e| e.kind == EventKind::Liftoff || e.time < 1e-9)
            .unwrap_or(true)
    };
    // Footholds, one QP round per touchdown index [2-20].
    let rounds = touchdown_times.iter().map(Vec::len).max().unwrap_or(0);
    let mut footholds: [Vec<Vector3<f64>>; 4] = Default::default();
    let mut reach: [Vec<ReachRegion>; 4] = Default::default();
    let mut hips = settings.nominal_feet;
    let mut foothold_params = settings.footholds;
    let axes = oscillating_axes(gait);
    let line_gait = axes[1] && !axes[0];
    for (leg, h) in hips.iter_mut().enumerate() {
        if line_gait || settings.switch_ahead.is_some_and(|s| s.line_gait[leg]) {
            h.y *= settings.line_gait_width_scale;
        }
    }
    if line_gait {
        foothold_params.k_ip *= settings.line_gait_ip_scale;
    }
    if statically_stable(gait) {
        foothold_params.w_velocity *= settings.static_gait_velocity_weight_scale;
    }
    if axes[0] {
        for h in hips.iter_mut() {
            h.x *= settings.end_support_length_scale;
        }
    }
    let own_stance: [f64; 4] = std::array::from_fn(|leg| gait.stance_fraction(leg) * gait.cycle);
    for k in 0..rounds {
        let touchdown_in = std::array::from_fn(|leg| {
            let t = &touchdown_times[leg];
            t[k.min(t.len() - 1)]
        });
        let input = FootholdInput {
            base_position: start.base_position,
            base_yaw: start.base_yaw,
            base_velocity: if k == 0 {
                start.base_velocity
            } else {
                let (s, c) = start.base_yaw.sin_cos();
                Vector3::new(
                    c * command.v.x - s * command.v.y,
                    s * command.v.x + c * command.v.y,
                    0.0,
                )
            },
            v_ref: command.v,
            omega_ref: command.omega_z,
            hips_in_base: hips,
            touchdown_in,
            stance_duration: std::array::from_fn(|leg| match settings.switch_ahead {
                Some(a) if k == 0 => a.stance_duration[leg]
                    .filter(|d| d.is_finite() && *d >= 0.0)
                    .unwrap_or(own_stance[leg]),
                _ => own_stance[leg],
            }),
            previous: None,
            terrain_height: 0.0,
        };
        let plan = optimize_footholds_projection(&input, &foothold_params)?;
        for leg in 0..4 {
            if k < touchdown_times[leg].len() {
                // A foot already down that "touches down" at the very start stays where it is.
                let p = if k == 0 && touchdown_times[leg][0] < 1e-9 && start_in_stance(leg) {
                    start.feet[leg].xy()
                } else if k == 0 && !start_in_stance(leg) {
                    within_swing_reach(
                        plan.footholds[leg],
                        leg,
                        touchdown_times[leg][0],
                        warm,
                        settings,
                    )
                } else {
                    plan.footholds[leg]
                };
                footholds[leg].push(Vector3::new(p.x, p.y, robot.legs[leg].foot_radius));
                reach[leg].push(plan.region(leg));
            }
        }
    }

    // Support polygons of every segment.
    let current_xy = std::array::from_fn(|leg| start.feet[leg].xy());
    let in_horizon: [Vec<Vector2<f64>>; 4] = std::array::from_fn(|leg| {
        let n = schedule.touchdown_times(leg).len();
        footholds[leg][..n].iter().map(|p| p.xy()).collect()
    });
    let support = SupportSequence::new(&schedule, current_xy, &in_horizon, &settings.polygon)?;

    // CoM motion.
    let growth = |stance: &[bool; 4]| {
        if !axes[0] {
            0.0
        } else if stance.iter().filter(|&&s| s).count() == 1 {
            settings.single_foot_support_growth.max(0.0)
        } else {
            settings.end_support_growth.max(0.0)
        }
    };
    let segments: Vec<ComSegment> = support
        .segments()
        .iter()
        .enumerate()
        .map(|(k, s)| ComSegment {
            duration: s.duration,
            edges: s
                .polygon
                .edges
                .iter()
                .map(|e| (e.normal, e.offset + growth(&s.stance)))
                .collect(),
            acceleration_may_jump: support.acceleration_may_jump(k),
        })
        .collect();
    let mut reference = path_reference(&support, start, command, settings, horizon);
    if axes[0] {
        reference.height += settings.end_support_height;
    }
    let mut com_options = settings.com;
    if !gait.has_flight_phase() {
        com_options.max_height_deviation = com_options
            .max_height_deviation
            .min(settings.grounded_height_deviation);
    }
    let com = plan_com_warm(
        &segments,
        &start.com,
        &reference,
        &com_options,
        warm.map(|(p, shift)| (&p.com, shift)),
    )?;

    // Swing legs: from each liftoff (or from now, for a leg already in the air).
    let mut swings = Vec::new();
    for leg in 0..4 {
        let first_stance = schedule
            .segments()
            .first()
            .map(|s| s.stance[leg])
            .unwrap_or(true);
        let mut lifts: Vec<f64> = schedule
            .events()
            .iter()
            .filter(|e| e.leg == leg && e.kind == EventKind::Liftoff)
            .map(|e| e.time)
            .collect();
        if !first_stance {
            lifts.insert(0, 0.0);
        }
        for t0 in lifts {
            let td_index = touchdown_times[leg].iter().position(|&t| t > t0 + 1e-9);
            let Some(k) = td_index else { continue };
            let t1 = touchdown_times[leg][k];
            let p0 = if k == 0 {
                start.feet[leg]
            } else {
                footholds[leg][k - 1]
            };
            let trajectory =
                SwingTrajectory::new(p0, t0, footholds[leg][k], t1, settings.swing_apex)?
                    .with_touchdown_speed(settings.swing_touchdown_speed)?;
            swings.push(Swing { leg, trajectory });
        }
    }

    // Elsewhere the supports hold the ZMP (or a little slack does): level base as before.
    let tilt = if axes[0] {
        TiltPlan::from_plan(&com, &support, start.base_yaw, &settings.tilt)
    } else {
        TiltPlan::level()
    };
    let mut plan = MotionPlan {
        gait: gait.clone(),
        start: *start,
        command: *command,
        schedule,
        support,
        com,
        footholds,
        touchdown_times,
        reach,
        swings,
        tilt,
        body: None,
        zmp_outside_support: 0.0,
    };
    let grown = settings.end_support_growth > 0.0 || settings.single_foot_support_growth > 0.0;
    plan.zmp_outside_support = if axes[0] && grown {
        plan.com.zmp_slack.max(zmp_outside_support(
            &plan,
            8 * settings.com.samples_per_segment,
            settings.com.gravity,
        ))
    } else {
        plan.com.zmp_slack
    };
    if let Some((model, body)) = &settings.body {
        let previous = warm.and_then(|(p, shift)| p.body.as_ref().map(|b| (b, shift)));
        plan.body = plan_srb(robot, model, body, settings.com_height, &plan, previous).ok();
    }
    Ok(plan)
}

/// The largest distance of the plan's ZMP outside its segments' support
/// polygons (flights excluded) at `samples` points per segment [2-16] (the
/// plan passes 8 per constraint sample: the largest excursion falls between them).
fn zmp_outside_support(plan: &MotionPlan, samples: usize, g: f64) -> f64 {
    let n = samples.max(1);
    let mut worst: f64 = 0.0;
    for seg in plan.support.segments() {
        if seg.polygon.is_flight() {
            continue;
        }
        for j in 0..=n {
            let t = seg.start + seg.duration * (j as f64 / n as f64).clamp(1e-9, 1.0 - 1e-9);
            let (p, a) = (plan.com_position(t), plan.com_acceleration(t));
            for e in &seg.polygon.edges {
                worst = worst.max(super::com::zmp::outside_distance(
                    &e.normal, e.offset, &p, &a, g,
                ));
            }
        }
    }
    worst
}

/// The path regularizer [2-2]: it passes the time-averaged footprint centre at
/// mid-horizon (docs/ALGORITHMS.md 3.2), moving with the command.
fn path_reference(
    support: &SupportSequence,
    start: &PlanStart,
    command: &VelocityCommand,
    settings: &PlannerSettings,
    horizon: f64,
) -> PathReference {
    let mut sum = Vector2::zeros();
    let mut weight = 0.0;
    for s in support.segments() {
        let feet: Vec<Vector2<f64>> = s.feet.iter().flatten().copied().collect();
        if feet.is_empty() {
            continue;
        }
        let c = feet.iter().fold(Vector2::zeros(), |a, p| a + p) / feet.len() as f64;
        sum += c * s.duration;
        weight += s.duration;
    }
    let centre = if weight > 0.0 {
        sum / weight
    } else {
        start.com.p.xy()
    };
    let (s, c) = start.base_yaw.sin_cos();
    let v_world = Vector2::new(
        c * command.v.x - s * command.v.y,
        s * command.v.x + c * command.v.y,
    );
    PathReference {
        start: centre - v_world * (0.5 * horizon),
        yaw: start.base_yaw,
        v_ref: command.v,
        omega_z: command.omega_z,
        height: settings.com_height,
    }
}

/// The horizontal acceleration every foot can be given in the air, from
/// its leg's joints' effort limits, standing on `joints` (m/s^2): per leg and
/// per horizontal axis `d` of the base, the operational-space torques
/// `tau = J^T Lambda d` of a unit foot acceleration, `Lambda = (J M^-1 J^T)^-1`
/// with `J` the foot Jacobian and `M` the leg's block of the mass matrix (the
/// base held), scaled up to the first joint at its limit; the least over the
/// legs and axes (gravity and speed terms left out). The default robot's is
/// 239 m/s^2 (its hip abduction sets it), ANYmal C's 118, Go1's 320.
/// Infinite where no joint has a limit; 0 where a leg's matrices are singular.
pub fn foot_acceleration_limit(robot: &Quadruped, joints: &[f64; 12]) -> f64 {
    use crate::model::{config, crba, forward_kinematics, point_jacobian, Data};
    use nalgebra::Matrix3;
    let model = &robot.model;
    let mut q = config::neutral(model);
    q.as_mut_slice()[7..19].copy_from_slice(joints);
    let mut data = Data::new(model);
    crba(model, &mut data, q.as_slice());
    forward_kinematics(model, &mut data, q.as_slice());
    let mut jac = nalgebra::DMatrix::zeros(3, model.nv());
    let mut least = f64::INFINITY;
    for leg in &robot.legs {
        point_jacobian(model, &data, leg.foot_body, &leg.foot_offset, &mut jac);
        let dofs = leg.bodies.map(|b| model.dof_of(b));
        let j = Matrix3::from_fn(|r, c| jac[(r, dofs[c])]);
        let m = Matrix3::from_fn(|r, c| data.mass_matrix[(dofs[r], dofs[c])]);
        let lambda = m
            .try_inverse()
            .and_then(|mi| (j * mi * j.transpose()).try_inverse());
        let Some(lambda) = lambda else { return 0.0 };
        for axis in [Vector3::x(), Vector3::y()] {
            let tau = j.transpose() * lambda * axis;
            for (k, &b) in leg.bodies.iter().enumerate() {
                let effort = model.bodies[b].limits.effort;
                if effort.is_finite() && effort > 0.0 && tau[k].abs() > 0.0 {
                    least = least.min(effort / tau[k].abs());
                }
            }
        }
    }
    least
}

/// Rotational inertia of the whole robot about its CoM, base frame, with the
/// joints locked at `joints` (the composite inertia of the CRBA's root).
pub fn locked_inertia(robot: &Quadruped, joints: &[f64; 12]) -> nalgebra::Matrix3<f64> {
    use crate::model::{config, crba, Data};
    let model = &robot.model;
    let mut q = config::neutral(model);
    q.as_mut_slice()[7..19].copy_from_slice(joints);
    let mut data = Data::new(model);
    crba(model, &mut data, q.as_slice());
    data.ic[0].inertia_about_com()
}

impl PlanStart {
    /// The robot standing still on flat ground with joint angles `joints`
    /// (canonical order), base level at yaw 0, gait phase 0.
    pub fn standing(robot: &Quadruped, joints: &[f64; 12]) -> PlanStart {
        use crate::model::{center_of_mass, config, forward_kinematics, point_position, Data};
        let model = &robot.model;
        let height = robot.standing_height(joints);
        let mut q = config::neutral(model);
        q[2] = height;
        q.as_mut_slice()[7..19].copy_from_slice(joints);
        let mut data = Data::new(model);
        let com = center_of_mass(model, &mut data, q.as_slice());
        forward_kinematics(model, &mut data, q.as_slice());
        let feet = std::array::from_fn(|k| {
            let leg = &robot.legs[k];
            point_position(&data, leg.foot_body, &leg.foot_offset)
        });
        PlanStart {
            base_position: Vector3::new(0.0, 0.0, height),
            base_yaw: 0.0,
            base_velocity: Vector3::zeros(),
            base_tilt: Vector2::zeros(),
            base_angular_velocity: Vector3::zeros(),
            contact_forces: None,
            com: ComState {
                p: com,
                v: Vector3::zeros(),
                a: Vector3::zeros(),
            },
            feet,
            phase: 0.0,
            held: [0.0; 4],
        }
    }
}

impl MotionPlan {
    /// The support segments as JSON, the shape `quadctl plan --json` and the
    /// Python package's `plan()` give: start, duration, stance feet by name,
    /// flight, support kind, the polygon's vertices, whether the CoM flies
    /// ballistically; with `splines`, a stance segment's spline coefficients
    /// per axis (`a5 .. a0`, local time).
    pub fn segments_report(&self, splines: bool) -> serde_json::Value {
        let segments: Vec<serde_json::Value> = self
            .support
            .segments()
            .iter()
            .zip(&self.com.splines)
            .map(|(seg, spline)| {
                let stance: Vec<&str> = (0..4)
                    .filter(|&l| seg.stance[l])
                    .map(crate::gait::leg_name)
                    .collect();
                let mut v = serde_json::json!({
                    "start": seg.start,
                    "duration": seg.duration,
                    "stance": stance,
                    "flight": seg.polygon.is_flight(),
                    "support": format!("{:?}", seg.polygon.kind).to_lowercase(),
                    "polygon": seg.polygon.vertices.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(),
                    "ballistic": spline.ballistic,
                });
                if splines && !spline.ballistic {
                    v["spline"] = serde_json::json!({
                        "x": spline.coeffs[0],
                        "y": spline.coeffs[1],
                        "z": spline.coeffs[2],
                    });
                }
                v
            })
            .collect();
        serde_json::Value::Array(segments)
    }

    /// Each leg's footholds as JSON (`quadctl plan --json`, the Python
    /// package): the leg by name and its touchdowns' times and positions.
    pub fn footholds_report(&self) -> serde_json::Value {
        (0..4)
            .map(|l| {
                serde_json::json!({
                    "leg": crate::gait::leg_name(l),
                    "touchdowns": self.touchdown_times[l].iter().zip(&self.footholds[l])
                        .map(|(t, p)| serde_json::json!({"time": t, "position": [p.x, p.y, p.z]}))
                        .collect::<Vec<_>>(),
                })
            })
            .collect()
    }

    pub fn horizon(&self) -> f64 {
        self.schedule.horizon()
    }

    pub fn com_position(&self, t: f64) -> Vector3<f64> {
        self.com.position(t)
    }

    pub fn com_velocity(&self, t: f64) -> Vector3<f64> {
        self.com.velocity(t)
    }

    pub fn com_acceleration(&self, t: f64) -> Vector3<f64> {
        self.com.acceleration(t)
    }

    /// Planned ZMP (`None` in flight).
    pub fn zmp(&self, t: f64) -> Option<Vector2<f64>> {
        self.com.zmp(t)
    }

    /// Whether `leg` is planned in contact at `t`.
    pub fn in_stance(&self, leg: usize, t: f64) -> bool {
        match self.schedule.stance_at(t) {
            Some(s) => s[leg],
            None if t < self.start.held[leg] => true,
            None => self.gait.in_stance(
                leg,
                (self.schedule.start_phase() + t / self.gait.cycle).rem_euclid(1.0),
            ),
        }
    }

    /// Planned foot position, velocity and acceleration at `t`.
    pub fn foot(&self, leg: usize, t: f64) -> SwingPoint {
        if let Some(s) = self.swings.iter().find(|s| {
            s.leg == leg && t >= s.trajectory.liftoff_time() && t <= s.trajectory.touchdown_time()
        }) {
            return s.trajectory.eval(t);
        }
        let landed = self.touchdown_times[leg].iter().rposition(|&td| td <= t);
        let p = match landed {
            Some(k) => self.footholds[leg][k],
            None => self.start.feet[leg],
        };
        SwingPoint {
            p,
            v: Vector3::zeros(),
            a: Vector3::zeros(),
        }
    }
}
