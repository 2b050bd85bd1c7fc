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
use crate::gait::Gait;
use crate::model::{forward_kinematics, point_jacobian, Data, LegIk, Quadruped};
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
    /// The ZMP leaves the support polygon: the forces would have a moment
    /// about the CoM that the plan's motion does not contain.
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

/// Vertical push each leg can hold at the joints' effort limits, standing on
/// `joints` (N): the largest `f` with every `|J^T (0, 0, f)|` within the limit.
pub fn max_vertical_push(robot: &Quadruped, joints: &[f64; 12]) -> [f64; 4] {
    let model = &robot.model;
    let mut q = crate::model::config::neutral(model);
    q.as_mut_slice()[7..19].copy_from_slice(joints);
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, q.as_slice());
    let mut jac = DMatrix::zeros(3, model.nv());
    std::array::from_fn(|k| {
        let leg = &robot.legs[k];
        point_jacobian(model, &data, leg.foot_body, &leg.foot_offset, &mut jac);
        leg.bodies
            .iter()
            .map(|&b| {
                let lever = jac[(2, model.dof_of(b))].abs();
                let effort = model.bodies[b].limits.effort;
                if lever < 1e-9 || !effort.is_finite() {
                    f64::INFINITY
                } else {
                    effort / lever
                }
            })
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

/// Per-leg inverse kinematics at the planned stance: the base placed so that
/// the robot's CoM is at the plan's (level, at the plan's heading), each foot
/// solved onto its planned position by damped Gauss-Newton within the joint
/// limits. Warm-started from the last solution, so dense samples cost a few
/// iterations each.
struct StanceKinematics<'a> {
    robot: &'a Quadruped,
    data: Data,
    q: DVector<f64>,
    jac: DMatrix<f64>,
    /// CoM in the base frame at the standing joints.
    com_in_base: Vector3<f64>,
    seed: [f64; 12],
}

impl<'a> StanceKinematics<'a> {
    fn new(robot: &'a Quadruped, joints: &[f64; 12]) -> Self {
        let model = &robot.model;
        let mut q = crate::model::config::neutral(model);
        q.as_mut_slice()[7..19].copy_from_slice(joints);
        let mut data = Data::new(model);
        let com = crate::model::center_of_mass(model, &mut data, q.as_slice());
        Self {
            robot,
            data,
            q,
            jac: DMatrix::zeros(3, model.nv()),
            com_in_base: com,
            seed: *joints,
        }
    }

    fn place_base(&mut self, com: &Vector3<f64>, yaw: f64) {
        let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
        let base = com - rot * self.com_in_base;
        let qv = self.q.as_mut_slice();
        qv[0..3].copy_from_slice(base.as_slice());
        qv[3] = rot.w;
        qv[4] = rot.i;
        qv[5] = rot.j;
        qv[6] = rot.k;
    }

    /// Solves `leg` onto `target`; returns the distance it misses by and the
    /// leg's 3 x 3 world-frame foot Jacobian there. From the last solution
    /// first; where that stalls (a stretched leg, a joint limit on the way),
    /// again from the standing pose.
    fn solve_leg(&mut self, leg: usize, target: &Vector3<f64>) -> (f64, Matrix3<f64>) {
        let warm = self.solve_leg_from_current(leg, target);
        if warm.0 < 1e-4 {
            return warm;
        }
        let kept: [f64; 3] = std::array::from_fn(|i| self.q[7 + 3 * leg + i]);
        for i in 0..3 {
            self.q[7 + 3 * leg + i] = self.seed[3 * leg + i];
        }
        let fresh = self.solve_leg_from_current(leg, target);
        if fresh.0 <= warm.0 {
            return fresh;
        }
        for (i, k) in kept.iter().enumerate() {
            self.q[7 + 3 * leg + i] = *k;
        }
        warm
    }

    fn solve_leg_from_current(&mut self, leg: usize, target: &Vector3<f64>) -> (f64, Matrix3<f64>) {
        let ik = LegIk {
            iterations: 40,
            tolerance: 1e-6,
            damping: 1e-4,
            within_limits: true,
        };
        let miss = self.robot.solve_leg(
            leg,
            target,
            &ik,
            &mut self.data,
            self.q.as_mut_slice(),
            &mut self.jac,
        );
        let cols = self.robot.legs[leg]
            .bodies
            .map(|b| self.robot.model.dof_of(b));
        (miss, Matrix3::from_fn(|r, c| self.jac[(r, cols[c])]))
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
                    let kind = if after_flight && j == 0 {
                        ReasonKind::Landing
                    } else {
                        ReasonKind::Reach
                    };
                    c.add(kind, Some(l), 0, t, miss, "m", None, || {
                        format!(
                            "{} cannot reach its foothold from the planned base: {:.0} mm short (CoM at {:.3} m)",
                            LEG_NAMES[l],
                            1e3 * miss,
                            p.z
                        )
                    });
                }
            }
            let torque_rows: Vec<Matrix3<f64>> = legs
                .iter()
                .zip(&jacobians)
                .map(|(&l, jac)| {
                    let mut t = jac.transpose();
                    for (r, &b) in robot.legs[l].bodies.iter().enumerate() {
                        let limit = model.bodies[b].limits.effort;
                        let scale = if limit.is_finite() && limit > 0.0 {
                            1.0 / limit
                        } else {
                            0.0
                        };
                        t.row_mut(r).scale_mut(scale);
                    }
                    t
                })
                .collect();
            let forces = split.split(&feet, &torque_rows, &p, &force, vs.mu, lever, weight);
            for (i, &l) in legs.iter().enumerate() {
                let jac = jacobians[i];
                let tau = jac.transpose() * forces[i];
                for (jn, &b) in robot.legs[l].bodies.iter().enumerate() {
                    let limit = model.bodies[b].limits.effort;
                    let excess = tau[jn].abs() - limit;
                    if limit.is_finite() && excess > 1e-6 {
                        c.add(
                            ReasonKind::Torque,
                            Some(l),
                            1 + jn,
                            t,
                            excess,
                            "N m",
                            // The push the joint cannot give: the force
                            // scaled down until the torque is at its limit.
                            Some(forces[i].norm() * excess / tau[jn].abs() * dt_m),
                            || {
                                format!(
                                "{} {} needs {:.0} N m for a {:.0} N push, its limit is {:.0} N m",
                                LEG_NAMES[l],
                                JOINT_NAMES[jn],
                                tau[jn].abs(),
                                forces[i].norm(),
                                limit
                            )
                            },
                        );
                    }
                }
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
    let mut notes = Vec::new();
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
    let pushes = max_vertical_push(robot, joints);
    launch_reasons(gait, &pushes, mass, g0, settings.min_segment, &mut reasons);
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
        let com = plan.com.state(dt);
        let yaw = plan.start.base_yaw + command.omega_z * dt;
        let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
        PlanStart {
            base_position: com.p + rot * offset,
            base_yaw: yaw,
            base_velocity: com.v,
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
