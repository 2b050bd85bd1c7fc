//! Judging a plan against the physics it claims (docs/ALGORITHMS.md section 8).
//!
//! A plan is only as good as the model it obeys. The verdict samples the plan
//! densely (far more often than the planner's own constraint samples) and asks
//! of every stance instant what the robot would have to do to follow it:
//! which contact forces the CoM motion needs, whether they push, stay inside
//! the friction pyramid and pass through the support (no moment about the
//! CoM: the plan has no angular momentum), which joint torques they cost
//! through the leg Jacobians at the planned stance, whether the feet can reach
//! their footholds, whether every flight lands where the legs reach and can be
//! launched at all, and whether the gait's timing can be executed.
//!
//! Each failure is a [`Reason`] naming its kind, the leg (where it applies to
//! one), where in the cycle it happens and by how much, in units.

use nalgebra::{DMatrix, DVector, Matrix3, UnitQuaternion, Vector3};

use super::motion::{
    plan_motion, MotionPlan, PlanError, PlanStart, PlannerSettings, VelocityCommand,
};
use super::srb::SrbPlan;
use super::stance::StanceKinematics;
use crate::control::fall::{Fall, FallRule};
use crate::gait::Gait;
use crate::model::Quadruped;
use crate::qp::active_set::ActiveSetSolver;
use crate::qp::DenseQp;

/// The friction coefficient of the pyramids the plan is judged with: the
/// whole-body controller's (its `WbcSettings::mu` defaults to this), so the
/// verdict asks of a plan what the controller will allow its contacts.
pub const CONTACT_FRICTION: f64 = 0.55;

/// What a reason is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReasonKind {
    /// The contacts would have to pull on the ground.
    Unilateral,
    /// The horizontal force exceeds what the friction pyramids give.
    Friction,
    /// The support cannot carry the motion: judging a point-mass plan, its
    /// ZMP leaves the support polygon (the forces would have a moment about
    /// the CoM that the plan's motion does not contain); judging a body plan,
    /// the planned body falls by the closed loop's rule.
    Support,
    /// A joint would need more torque than its URDF effort limit.
    Torque,
    /// A foot cannot reach its planned foothold from the planned base.
    Reach,
    /// A flight lands where the legs do not reach, or no stance can launch it.
    Landing,
    /// The gait's timing cannot be executed (a swing too short to step).
    Timing,
}

impl ReasonKind {
    pub fn name(self) -> &'static str {
        match self {
            ReasonKind::Unilateral => "unilateral",
            ReasonKind::Friction => "friction",
            ReasonKind::Support => "support",
            ReasonKind::Torque => "torque",
            ReasonKind::Reach => "reach",
            ReasonKind::Landing => "landing",
            ReasonKind::Timing => "timing",
        }
    }
}

/// One way the plan fails the physics.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Reason {
    pub kind: ReasonKind,
    /// The leg (LF 0, RF 1, LH 2, RH 3) where the reason is about one.
    pub leg: Option<usize>,
    /// Horizon time of the worst instant (s).
    pub time: f64,
    /// Gait phase of the worst instant, a fraction of the cycle in [0, 1).
    pub phase: f64,
    /// The gait phases from which to which it applies (the first and the last
    /// failing instant of the horizon; `phase_to < phase_from` wraps the cycle).
    pub phase_from: f64,
    pub phase_to: f64,
    /// How far beyond the bound the worst instant is, in `unit`.
    pub amount: f64,
    pub unit: String,
    /// In words, with the numbers.
    pub message: String,
    /// For the force-like kinds (unilateral, friction, torque): the CoM
    /// velocity the missing force takes away over the horizon (m/s), the
    /// integral of the shortfall divided by the mass. Below
    /// [`VerdictSettings::velocity_tolerance`] the reason is only a note: the
    /// controller's tracking absorbs an instant's excess.
    pub velocity_shortfall: Option<f64>,
}

/// Whether the plan obeys the physics, and where it does not.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Verdict {
    pub feasible: bool,
    /// Every failure, worst first within its kind.
    pub reasons: Vec<Reason>,
    /// Facts about the gait that do not make it infeasible (a stance too
    /// short to bear weight, planned as a leg that stays in the air).
    pub notes: Vec<String>,
}

impl Verdict {
    /// The kinds of its reasons, each once, in the reasons' order.
    pub fn kinds(&self) -> Vec<ReasonKind> {
        let mut kinds = Vec::new();
        for r in &self.reasons {
            if !kinds.contains(&r.kind) {
                kinds.push(r.kind);
            }
        }
        kinds
    }

    /// The verdict in words, one line (the first thing `quadctl plan` prints).
    pub fn summary(&self) -> String {
        if self.feasible {
            return "feasible: the plan's forces push, stay in their friction pyramids and the support, within the joints' torque limits, and every flight lands".into();
        }
        let kinds: Vec<&str> = self.kinds().iter().map(|k| k.name()).collect();
        format!(
            "infeasible ({}): {}",
            kinds.join(", "),
            self.reasons
                .first()
                .map(|r| r.message.as_str())
                .unwrap_or("")
        )
    }
}

/// How closely the verdict looks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VerdictSettings {
    pub mu: f64,
    /// The ZMP may leave its polygon by this much before it counts (m).
    pub support_tolerance: f64,
    /// A force shortfall smaller than this share of the weight does not count.
    pub force_tolerance: f64,
    /// A foot missing its foothold by less than this counts as reached (m).
    pub reach_tolerance: f64,
    /// Samples per support segment.
    pub samples_per_segment: usize,
    /// A force-like reason whose shortfall costs the CoM less velocity than
    /// this over the horizon does not make the plan infeasible (m/s): the
    /// walk's tracking tolerance (a tenth of the command plus 0.05 m/s).
    pub velocity_tolerance: f64,
}

impl Default for VerdictSettings {
    fn default() -> Self {
        Self {
            mu: CONTACT_FRICTION,
            support_tolerance: 0.01,
            force_tolerance: 0.01,
            reach_tolerance: 0.005,
            samples_per_segment: 24,
            velocity_tolerance: 0.05,
        }
    }
}

const LEG_NAMES: [&str; 4] = ["LF", "RF", "LH", "RH"];
const JOINT_NAMES: [&str; 3] = ["HAA", "HFE", "KFE"];

/// Collects failing samples into one reason per (kind, leg, joint).
struct Collector {
    cycle: f64,
    start_phase: f64,
    open: Vec<(ReasonKind, Option<usize>, usize, Reason)>,
}

impl Collector {
    fn phase(&self, t: f64) -> f64 {
        (self.start_phase + t / self.cycle).rem_euclid(1.0)
    }

    /// Records a failing instant; `message` is only built for the worst one.
    #[allow(clippy::too_many_arguments)]
    fn add(
        &mut self,
        kind: ReasonKind,
        leg: Option<usize>,
        sub: usize,
        t: f64,
        amount: f64,
        unit: &str,
        shortfall: Option<f64>,
        message: impl FnOnce() -> String,
    ) {
        let phase = self.phase(t);
        if let Some((_, _, _, r)) = self
            .open
            .iter_mut()
            .find(|(k, l, s, _)| *k == kind && *l == leg && *s == sub)
        {
            r.phase_to = phase;
            if let (Some(total), Some(more)) = (r.velocity_shortfall.as_mut(), shortfall) {
                *total += more;
            }
            if amount > r.amount {
                r.amount = amount;
                r.time = t;
                r.phase = phase;
                r.message = message();
            }
            return;
        }
        self.open.push((
            kind,
            leg,
            sub,
            Reason {
                kind,
                leg,
                time: t,
                phase,
                phase_from: phase,
                phase_to: phase,
                amount,
                unit: unit.into(),
                message: message(),
                velocity_shortfall: shortfall,
            },
        ));
    }
}

impl Collector {
    /// `leg` missing its foothold by `miss` (m) from the pose `from` says; at
    /// the first sample after a flight a landing reason, else a reach reason.
    fn reach(
        &mut self,
        leg: usize,
        t: f64,
        miss: f64,
        landing: bool,
        from: impl FnOnce() -> String,
    ) {
        let kind = if landing {
            ReasonKind::Landing
        } else {
            ReasonKind::Reach
        };
        self.add(kind, Some(leg), 0, t, miss, "m", None, || {
            format!(
                "{} cannot reach its foothold from {}: {:.0} mm short",
                LEG_NAMES[leg],
                from(),
                1e3 * miss
            )
        });
    }

    /// `leg`'s joint torques `J^T f` against their URDF limits at `t`, each
    /// excess a torque reason with the push it costs (`dt_m`: the sample's
    /// seconds over the mass).
    fn torque(
        &mut self,
        robot: &Quadruped,
        leg: usize,
        t: f64,
        jac: &Matrix3<f64>,
        f: &Vector3<f64>,
        dt_m: f64,
    ) {
        let tau = jac.transpose() * f;
        for (jn, &b) in robot.legs[leg].bodies.iter().enumerate() {
            let limit = robot.model.bodies[b].limits.effort;
            let excess = tau[jn].abs() - limit;
            if limit.is_finite() && excess > 1e-6 {
                // The push the joint cannot give: the force scaled down
                // until the torque is at its limit.
                let short = f.norm() * excess / tau[jn].abs() * dt_m;
                self.add(
                    ReasonKind::Torque,
                    Some(leg),
                    1 + jn,
                    t,
                    excess,
                    "N m",
                    Some(short),
                    || {
                        format!(
                            "{} {} needs {:.0} N m for a {:.0} N push, its limit is {:.0} N m",
                            LEG_NAMES[leg],
                            JOINT_NAMES[jn],
                            tau[jn].abs(),
                            f.norm(),
                            limit
                        )
                    },
                );
            }
        }
    }
}

/// Vertical push each leg can hold at the joints' effort limits, standing on
/// `joints` (N): the largest `f` with every `|J^T (0, 0, f)|` within the limit.
pub fn max_vertical_push(robot: &Quadruped, joints: &[f64; 12]) -> [f64; 4] {
    crate::plan::srb::model::torque_per_force(robot, joints).map(|t| {
        t.column(2)
            .iter()
            .map(|per_newton| 1.0 / per_newton.abs())
            .fold(f64::INFINITY, f64::min)
    })
}

/// The gait's flights, and whether the stances between them can launch them
/// at the legs' torque limits (docs/ALGORITHMS.md 8.3): over a stance of
/// duration `T_s` the vertical velocity can change by at most
/// `(sum of the pushes of the legs down) / m * dt - g T_s`, and it must turn
/// the previous flight's landing `-g t_prev / 2` into this one's take-off
/// `g t_f / 2` (flights of a periodic gait land as high as they took off).
fn launch_reasons(
    gait: &Gait,
    pushes: &[f64; 4],
    mass: f64,
    g0: f64,
    min_segment: f64,
    out: &mut Vec<Reason>,
) {
    let (all, n) = gait.stance_intervals();
    // (start phase, length in phases, total push of the legs down) per
    // interval; those shorter than the schedule resolves are merged away.
    let intervals: Vec<(f64, f64, f64)> = all[..n]
        .iter()
        .map(|i| {
            let push = (0..4).filter(|&l| i.stance[l]).map(|l| pushes[l]).sum();
            (i.start, i.length, push)
        })
        .filter(|i| i.1 * gait.cycle >= min_segment)
        .collect();
    let flights: Vec<usize> = (0..intervals.len())
        .filter(|&k| intervals[k].2 == 0.0)
        .collect();
    if flights.is_empty() {
        return;
    }
    for (n, &f) in flights.iter().enumerate() {
        let prev = flights[(n + flights.len() - 1) % flights.len()];
        // The stance intervals between the previous flight and this one.
        let mut k = (prev + 1) % intervals.len();
        let (mut stance_t, mut impulse) = (0.0, 0.0);
        while k != f {
            let dt = intervals[k].1 * gait.cycle;
            stance_t += dt;
            impulse += intervals[k].2 * dt;
            k = (k + 1) % intervals.len();
        }
        let t_f = intervals[f].1 * gait.cycle;
        let t_prev = intervals[prev].1 * gait.cycle;
        let needed = 0.5 * g0 * t_f;
        let possible = impulse / mass - g0 * stance_t - 0.5 * g0 * t_prev;
        if possible + 1e-9 < needed {
            let phase = intervals[f].0;
            out.push(Reason {
                kind: ReasonKind::Landing,
                leg: None,
                time: 0.0,
                phase,
                phase_from: phase,
                phase_to: (phase + intervals[f].1).rem_euclid(1.0),
                amount: needed - possible,
                unit: "m/s".into(),
                message: format!(
                    "the {:.2} s flight at {:.2} of the cycle needs a take-off at {:.2} m/s upward; the {:.2} s of stance before it, pushing at the legs' torque limits, launch at most {:.2} m/s",
                    t_f, phase, needed, stance_t, possible
                ),
                velocity_shortfall: None,
            });
        }
    }
}

/// Timing that cannot be executed: a swing shorter than the planner resolves
/// (the foot would have to lift and land within it); and, as notes, stances
/// that short (planned as a leg that stays in the air).
fn timing_reasons(gait: &Gait, min_segment: f64, out: &mut Vec<Reason>, notes: &mut Vec<String>) {
    for (l, name) in LEG_NAMES.iter().enumerate() {
        let stance = gait.stance_fraction(l);
        let swing = 1.0 - stance;
        let phases = gait.legs[l];
        if swing > 1e-12 && swing * gait.cycle < min_segment {
            let phase = phases.liftoff.rem_euclid(1.0);
            out.push(Reason {
                kind: ReasonKind::Timing,
                leg: Some(l),
                time: 0.0,
                phase,
                phase_from: phase,
                phase_to: phases.touchdown.rem_euclid(1.0),
                amount: min_segment - swing * gait.cycle,
                unit: "s".into(),
                message: format!(
                    "{name}'s swing lasts {:.1} ms ({:.3} of the cycle): a foot cannot lift and land in less than the {:.0} ms the planner resolves",
                    1e3 * swing * gait.cycle,
                    swing,
                    1e3 * min_segment
                ),
                velocity_shortfall: None,
            });
        }
        if stance * gait.cycle < min_segment {
            notes.push(format!(
                "{name}'s stance lasts {:.1} ms ({:.3} of the cycle), shorter than the {:.0} ms the planner resolves: it is planned as a leg that stays in the air",
                1e3 * stance * gait.cycle,
                stance,
                1e3 * min_segment
            ));
        }
    }
}

/// Splits the contact force `total` among the feet at `feet` (ground points)
/// with no moment about `com`, each force in its friction pyramid: the
/// shortfalls of the force and the moment are made as small as they can be
/// first (weighted far above the rest), then, among the splits that achieve
/// that, the one with the smallest joint torques relative to their limits
/// (`torque_rows[i]`: leg `i`'s `J^T` with each row divided by the joint's
/// limit). So a torque is only reported over its limit where no split of the
/// planned wrench keeps the joints within theirs (up to the sum-of-squares
/// choice, which spreads the load rather than minimising the worst joint).
struct ForceSplit {
    solver: Vec<Option<ActiveSetSolver>>,
}

impl ForceSplit {
    fn new() -> Self {
        Self {
            solver: (0..=4).map(|_| None).collect(),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn split(
        &mut self,
        feet: &[Vector3<f64>],
        torque_rows: &[Matrix3<f64>],
        com: &Vector3<f64>,
        total: &Vector3<f64>,
        mu: f64,
        lever: f64,
        weight: f64,
    ) -> Vec<Vector3<f64>> {
        let n = feet.len();
        if n == 0 {
            return Vec::new();
        }
        let nv = 3 * n;
        // Rows: the three force components, then the three moments scaled by
        // 1 / lever (a newton of force at the CoM height is as dear as its moment).
        let mut a = DMatrix::zeros(6, nv);
        for (i, r) in feet.iter().enumerate() {
            let d = (r - com) / lever;
            for c in 0..3 {
                a[(c, 3 * i + c)] = 1.0;
            }
            // (d x f): rows of the skew matrix of d.
            let s = Matrix3::new(0.0, -d.z, d.y, d.z, 0.0, -d.x, -d.y, d.x, 0.0);
            a.view_mut((3, 3 * i), (3, 3)).copy_from(&s);
        }
        let mut b = DVector::zeros(6);
        b.rows_mut(0, 3).copy_from(total);
        // A shortfall of 1 % of the weight costs 100, a joint at its limit 1.
        let w = 1e6 / (weight * weight).max(1e-9);
        let mut qp = DenseQp::new(nv);
        qp.hessian = a.transpose() * &a * (2.0 * w);
        for (i, t) in torque_rows.iter().enumerate() {
            let block = t.transpose() * t * 2.0 + Matrix3::identity() * 1e-9;
            let mut view = qp.hessian.view_mut((3 * i, 3 * i), (3, 3));
            view += block;
        }
        qp.gradient = -(a.transpose() * &b) * (2.0 * w);
        let mut a_in = DMatrix::zeros(4 * n, nv);
        for i in 0..n {
            for (k, (axis, sign)) in [(0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)]
                .into_iter()
                .enumerate()
            {
                // sign f_t - mu f_z <= 0
                a_in[(4 * i + k, 3 * i + axis)] = sign;
                a_in[(4 * i + k, 3 * i + 2)] = -mu;
            }
        }
        qp.a_in = a_in;
        qp.b_in = DVector::zeros(4 * n);
        let solver = self.solver[n].get_or_insert_with(|| ActiveSetSolver::new(nv, 0, 4 * n));
        match solver.solve(&qp) {
            Ok(s) => (0..n)
                .map(|i| Vector3::new(s.x[3 * i], s.x[3 * i + 1], s.x[3 * i + 2]))
                .collect(),
            // No split: share the vertical load evenly (torques still judged).
            Err(_) => vec![Vector3::new(0.0, 0.0, total.z.max(0.0) / n as f64); n],
        }
    }
}

/// Judges `plan` (made with `settings` for `robot` standing on `joints`).
pub fn judge(
    robot: &Quadruped,
    joints: &[f64; 12],
    plan: &MotionPlan,
    settings: &PlannerSettings,
    vs: &VerdictSettings,
) -> Verdict {
    match &plan.body {
        Some(body) => judge_body(robot, joints, plan, body, settings, vs),
        None => judge_point_mass(robot, joints, plan, settings, vs),
    }
}

/// The point-mass plan alone (where it has no body plan): its forces must
/// pass through the CoM, so its ZMP must stay in the support.
fn judge_point_mass(
    robot: &Quadruped,
    joints: &[f64; 12],
    plan: &MotionPlan,
    settings: &PlannerSettings,
    vs: &VerdictSettings,
) -> Verdict {
    let model = &robot.model;
    let mass = model.total_mass();
    let g0 = settings.com.gravity;
    let weight = mass * g0;
    let gait = &plan.gait;
    let mut c = Collector {
        cycle: gait.cycle,
        start_phase: plan.schedule.start_phase(),
        open: Vec::new(),
    };
    let mut kin = StanceKinematics::new(robot, joints);
    let mut split = ForceSplit::new();
    let lever = settings.com_height.max(0.05);
    let yaw_at = |t: f64| plan.start.base_yaw + plan.command.omega_z * t;
    let n = vs.samples_per_segment.max(2);
    let segments = plan.support.segments();
    let soft_until = settings.com.soft_fraction * plan.horizon();
    for (k, seg) in segments.iter().enumerate() {
        let after_flight = k > 0 && segments[k - 1].polygon.is_flight();
        if seg.polygon.is_flight() {
            continue;
        }
        // Seconds per sample over the mass: a shortfall (N) times this is
        // the CoM velocity it costs (the end samples count half).
        for j in 0..=n {
            let w = if j == 0 || j == n { 0.5 } else { 1.0 };
            let dt_m = w * seg.duration / n as f64 / mass;
            let t = seg.start + seg.duration * (j as f64 / n as f64).clamp(1e-6, 1.0 - 1e-6);
            let p = plan.com_position(t);
            let a = plan.com_acceleration(t);
            let force = mass * (a + Vector3::new(0.0, 0.0, g0));
            if force.z < -vs.force_tolerance * weight {
                c.add(ReasonKind::Unilateral, None, 0, t, -force.z, "N", Some(-force.z * dt_m), || {
                    format!(
                        "the CoM falls faster than gravity ({:.2} m/s^2 down): the feet would pull {:.0} N on the ground",
                        -a.z,
                        -force.z
                    )
                });
            }
            let fz = force.z.max(0.0);
            let over = force.x.abs().max(force.y.abs()) - vs.mu * fz;
            if over > vs.force_tolerance * weight {
                c.add(ReasonKind::Friction, None, 0, t, over, "N", Some(over * dt_m), || {
                    format!(
                        "the CoM's horizontal acceleration ({:.2} m/s^2) needs a friction coefficient of {:.2}, the pyramids allow {:.2}",
                        a.xy().norm(),
                        force.x.abs().max(force.y.abs()) / fz.max(1e-9),
                        vs.mu
                    )
                });
            }
            let out = plan
                .zmp(t)
                .map_or(0.0, |z| -seg.polygon.signed_distance(&z));
            // The planner softens the ZMP at the start of its horizon, where
            // the measured state may already be outside the support: a plan
            // claims the support only after that (the start is a note).
            let softened = t < soft_until;
            if out > vs.support_tolerance {
                let sub = usize::from(softened);
                c.add(ReasonKind::Support, None, sub, t, out, "m", softened.then_some(0.0), || {
                    format!(
                        "the ZMP is {:.0} mm outside the support of {}: the forces would turn the body, and the plan has no angular motion",
                        1e3 * out,
                        stance_names(&seg.stance)
                    )
                });
            }
            // The forces of the feet down, and what they cost the joints.
            let legs: Vec<usize> = (0..4).filter(|&l| seg.stance[l]).collect();
            let feet: Vec<Vector3<f64>> = legs
                .iter()
                .map(|&l| {
                    let f = plan.foot(l, t).p;
                    Vector3::new(f.x, f.y, 0.0)
                })
                .collect();
            kin.place_base(&p, yaw_at(t));
            let mut jacobians = Vec::with_capacity(legs.len());
            for &l in &legs {
                let target = plan.foot(l, t).p;
                let (miss, jac) = kin.solve_leg(l, &target);
                jacobians.push(jac);
                if miss > vs.reach_tolerance {
                    c.reach(l, t, miss, after_flight && j == 0, || {
                        format!("the planned base (CoM at {:.3} m)", p.z)
                    });
                }
            }
            let torque_rows: Vec<Matrix3<f64>> = legs
                .iter()
                .zip(&jacobians)
                .map(|(&l, jac)| kin.torque_per_force(l, jac))
                .collect();
            let forces = split.split(&feet, &torque_rows, &p, &force, vs.mu, lever, weight);
            for (i, &l) in legs.iter().enumerate() {
                c.torque(robot, l, t, &jacobians[i], &forces[i], dt_m);
            }
        }
    }
    // A horizon that ends in flight: the arc goes on to the next touchdown,
    // where the legs must reach the ground.
    if let Some(last) = segments.last().filter(|s| s.polygon.is_flight()) {
        let end = last.start + last.duration;
        let next = plan
            .touchdown_times
            .iter()
            .filter_map(|t| t.last().copied())
            .filter(|&t| t >= end - 1e-9)
            .fold(f64::INFINITY, f64::min);
        if next.is_finite() {
            let dt = next - end;
            let (p0, v0) = (plan.com_position(end), plan.com_velocity(end));
            let p = p0 + v0 * dt + Vector3::new(0.0, 0.0, -0.5 * g0 * dt * dt);
            kin.place_base(&p, yaw_at(next));
            for (l, times) in plan.touchdown_times.iter().enumerate() {
                let Some(&td) = times.last() else {
                    continue;
                };
                if (td - next).abs() > 1e-6 {
                    continue;
                }
                let Some(target) = plan.footholds[l].last().copied() else {
                    continue;
                };
                let (miss, _) = kin.solve_leg(l, &target);
                if miss > vs.reach_tolerance {
                    c.add(ReasonKind::Landing, Some(l), 0, next, miss, "m", None, || {
                        format!(
                            "the flight at the end of the horizon lands with the CoM at {:.3} m, where {} misses its foothold by {:.0} mm",
                            p.z,
                            LEG_NAMES[l],
                            1e3 * miss
                        )
                    });
                }
            }
        }
    }
    finish(robot, joints, gait, settings, vs, c, Vec::new())
}

/// The reasons collected, sorted; the brief ones and those of the softened
/// start as notes; the gait's own launch and timing reasons added.
fn finish(
    robot: &Quadruped,
    joints: &[f64; 12],
    gait: &Gait,
    settings: &PlannerSettings,
    vs: &VerdictSettings,
    c: Collector,
    mut notes: Vec<String>,
) -> Verdict {
    let mut reasons: Vec<Reason> = Vec::new();
    for (_, _, _, r) in c.open {
        match r.velocity_shortfall {
            Some(_) if r.kind == ReasonKind::Support => notes.push(format!(
                "{} (at the start of the horizon, where the planner softens the support)",
                r.message
            )),
            Some(dv) if dv < vs.velocity_tolerance => notes.push(format!(
                "{} (only briefly: a {:.3} m/s shortfall of the CoM's velocity, within what tracking absorbs)",
                r.message, dv
            )),
            _ => reasons.push(r),
        }
    }
    let mass = robot.model.total_mass();
    let pushes = max_vertical_push(robot, joints);
    launch_reasons(
        gait,
        &pushes,
        mass,
        settings.com.gravity,
        settings.min_segment,
        &mut reasons,
    );
    timing_reasons(gait, settings.min_segment, &mut reasons, &mut notes);
    // Kinds in a fixed order, the worst first within each.
    reasons.sort_by(|a, b| {
        (a.kind as u8)
            .cmp(&(b.kind as u8))
            .then(b.amount.total_cmp(&a.amount))
    });
    Verdict {
        feasible: reasons.is_empty(),
        reasons,
        notes,
    }
}

/// Samples per body-plan step (its steps are at most 30 ms).
const BODY_SAMPLES_PER_STEP: usize = 4;

/// The body plan (docs/ALGORITHMS.md 10, 8.7): its forces are in their
/// pyramids and its rotation is what their moments give by construction, so
/// what is judged is what the model leaves out or only bounds: the torques
/// through the leg Jacobians at the planned (tilted) pose, the feet's reach
/// from it, the landings, and whether the planned body falls by the closed
/// loop's own rule (too low or too tilted): the support then cannot carry it.
fn judge_body(
    robot: &Quadruped,
    joints: &[f64; 12],
    plan: &MotionPlan,
    body: &SrbPlan,
    settings: &PlannerSettings,
    vs: &VerdictSettings,
) -> Verdict {
    let model = &robot.model;
    let mass = model.total_mass();
    let weight = mass * settings.com.gravity;
    let gait = &plan.gait;
    let mut c = Collector {
        cycle: gait.cycle,
        start_phase: plan.schedule.start_phase(),
        open: Vec::new(),
    };
    let mut notes = Vec::new();
    let mut kin = StanceKinematics::new(robot, joints);
    let band = settings
        .body
        .as_ref()
        .map(|(_, b)| {
            (
                settings.com_height - b.landing_below,
                settings.com_height + b.landing_above,
            )
        })
        .unwrap_or((0.0, f64::INFINITY));
    // The closed loop's fall rule judges the base; the planned body's base
    // rides where it stands above the CoM.
    let rule = FallRule::for_robot(robot, joints);
    let base_above_com = robot.standing_height(joints) - settings.com_height;
    let share = settings.body.as_ref().map_or(1.0, |(_, b)| b.torque_share);
    // Per leg and joint: the worst instant where the planned force holds the
    // joint at the plan's share of its limit (what stops the body holding up).
    let mut saturated: Vec<(usize, usize, f64, f64)> = Vec::new();
    for k in 0..body.steps() {
        let stance = body.stance[k];
        if stance.iter().all(|&s| !s) {
            continue;
        }
        let lands = k > 0 && body.stance[k - 1].iter().all(|&s| !s);
        let (t0, t1) = (body.times[k], body.times[k + 1]);
        let dt_m = (t1 - t0) / BODY_SAMPLES_PER_STEP as f64 / mass;
        for j in 0..BODY_SAMPLES_PER_STEP {
            let t = t0 + (t1 - t0) * (j as f64 + 0.5) / BODY_SAMPLES_PER_STEP as f64;
            let x = body.at(t).state;
            // The closed loop's fall rule, applied to the planned body.
            let tilt = x.theta.xy().norm();
            if let Some(fall) = rule.judge_pose(x.p.z + base_above_com, tilt) {
                let (amount, unit) = match fall {
                    Fall::Low { height, bound } => (bound - height, "m"),
                    Fall::Tilted { tilt, bound } => (tilt - bound, "rad"),
                    Fall::NotFinite | Fall::BodyOnGround => (f64::INFINITY, "m"),
                };
                c.add(ReasonKind::Support, None, 0, t, amount, unit, None, || {
                    format!(
                        "on {} the planned body falls: CoM at {:.3} m, tilted {:.2} rad: {fall}",
                        stance_names(&stance),
                        x.p.z,
                        tilt,
                    )
                });
            }
            let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), x.theta.z)
                * UnitQuaternion::from_scaled_axis(Vector3::new(x.theta.x, x.theta.y, 0.0));
            kin.place_base_turned(&x.p, &rot);
            for l in (0..4).filter(|&l| stance[l]) {
                let target = body.feet[k][l];
                let f = body.forces[k][l];
                let over = f.x.abs().max(f.y.abs()) - vs.mu * f.z;
                if over > vs.force_tolerance * weight {
                    c.add(ReasonKind::Friction, Some(l), 0, t, over, "N", Some(over * dt_m), || {
                        format!(
                            "{}'s planned force needs a friction coefficient of {:.2}, the pyramids allow {:.2}",
                            LEG_NAMES[l],
                            f.x.abs().max(f.y.abs()) / f.z.max(1e-9),
                            vs.mu
                        )
                    });
                }
                // Joints the plan holds at its share of their limits (its own rows).
                let held = body.torque_per_force[k][l] * f;
                for jn in 0..3 {
                    let b = robot.legs[l].bodies[jn];
                    let limit = model.bodies[b].limits.effort;
                    if limit.is_finite()
                        && held[jn].abs() >= 0.98 * share
                        && !saturated.iter().any(|s| s.0 == l && s.1 == jn)
                    {
                        saturated.push((l, jn, t, limit));
                    }
                }
                let (miss, jac) = kin.solve_leg(l, &target);
                if miss > vs.reach_tolerance {
                    c.reach(l, t, miss, lands && j == 0, || {
                        format!(
                            "the planned body (CoM at {:.3} m, roll {:.2}, pitch {:.2} rad)",
                            x.p.z, x.theta.x, x.theta.y
                        )
                    });
                    continue;
                }
                c.torque(robot, l, t, &jac, &f, dt_m);
            }
        }
        if lands {
            let z = body.states[k].p.z;
            let miss = (band.0 - z).max(z - band.1);
            if miss > vs.reach_tolerance {
                c.add(ReasonKind::Landing, None, 0, t0, miss, "m", None, || {
                    format!(
                        "the flight lands with the CoM at {:.3} m, outside the {:.3} to {:.3} m the legs reach and can brake from",
                        z, band.0, band.1
                    )
                });
            }
        }
    }
    // A body that falls falls for want of force: the joints that held the
    // plan's share of their limits are why.
    if c.open
        .iter()
        .any(|(k, _, s, _)| *k == ReasonKind::Support && *s == 0)
    {
        for &(l, jn, t, limit) in &saturated {
            let held = share * limit;
            c.add(ReasonKind::Torque, Some(l), 1 + jn, t, held, "N m", None, || {
                format!(
                    "{} {} holds {:.0} N m, the plan's {:.0} % of its {:.0} N m limit, and the body still falls: the joint is too weak for this motion",
                    LEG_NAMES[l],
                    JOINT_NAMES[jn],
                    held,
                    100.0 * share,
                    limit
                )
            });
        }
    }
    if plan.zmp_outside_support > vs.support_tolerance {
        notes.push(format!(
            "the point-mass plan's ZMP leaves the support by {:.0} mm; the body plan carries the moment by turning the body (at most {:.2} rad)",
            1e3 * plan.zmp_outside_support,
            body.peak_tilt().0
        ));
    }
    finish(robot, joints, gait, settings, vs, c, notes)
}

fn stance_names(stance: &[bool; 4]) -> String {
    let down: Vec<&str> = (0..4)
        .filter(|&l| stance[l])
        .map(|l| LEG_NAMES[l])
        .collect();
    down.join(" ")
}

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
