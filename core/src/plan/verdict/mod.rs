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

mod collector;
mod force_split;
mod gait_checks;
mod point_mass;
mod rigid_body;
mod settle;

pub use gait_checks::max_vertical_push;
pub use settle::{judge_gait, settle, Settled, SETTLING_CYCLES, SETTLING_REPLAN_PERIOD};

use collector::Collector;
use gait_checks::{launch_reasons, timing_reasons};

use super::motion::{MotionPlan, PlannerSettings};
use crate::model::Quadruped;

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

    /// The verdict as JSON, the one shape `quadctl plan --json` prints under
    /// `verdict` and the Python package returns: `feasible`, `summary`,
    /// `kinds`, `reasons` (each with its kind, leg by name, times, phases,
    /// amount, unit, message and velocity shortfall) and `notes`.
    pub fn report(&self) -> serde_json::Value {
        let reasons: Vec<serde_json::Value> = self
            .reasons
            .iter()
            .map(|r| {
                serde_json::json!({
                    "kind": r.kind.name(),
                    "leg": r.leg.map(crate::gait::leg_name),
                    "time": r.time,
                    "phase": r.phase,
                    "phase_from": r.phase_from,
                    "phase_to": r.phase_to,
                    "amount": r.amount,
                    "unit": r.unit,
                    "message": r.message,
                    "velocity_shortfall": r.velocity_shortfall,
                })
            })
            .collect();
        serde_json::json!({
            "feasible": self.feasible,
            "summary": self.summary(),
            "kinds": self.kinds().iter().map(|k| k.name()).collect::<Vec<_>>(),
            "reasons": reasons,
            "notes": self.notes,
        })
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

/// Judges `plan` (made with `settings` for `robot` standing on `joints`).
pub fn judge(
    robot: &Quadruped,
    joints: &[f64; 12],
    plan: &MotionPlan,
    settings: &PlannerSettings,
    vs: &VerdictSettings,
) -> Verdict {
    let judge = Judge {
        robot,
        joints,
        settings,
        vs,
    };
    match &plan.body {
        Some(body) => judge.rigid_body(plan, body),
        None => judge.point_mass(plan),
    }
}

/// What every part of a verdict reads besides the plan: the robot standing
/// on `joints`, the settings the plan was made with, the verdict's own.
#[derive(Clone, Copy)]
struct Judge<'a> {
    robot: &'a Quadruped,
    joints: &'a [f64; 12],
    settings: &'a PlannerSettings,
    vs: &'a VerdictSettings,
}

impl Judge<'_> {
    /// The reasons collected, sorted; the brief ones and those of the softened
    /// start as notes; the gait's own launch and timing reasons and the
    /// plan's stride notes added.
    fn finish(&self, plan: &MotionPlan, c: Collector, mut notes: Vec<String>) -> Verdict {
        let gait = &plan.gait;
        stride_notes(plan, &mut notes);
        let mut reasons: Vec<Reason> = Vec::new();
        for (_, _, _, r) in c.open {
            match r.velocity_shortfall {
                Some(_) if r.kind == ReasonKind::Support => notes.push(format!(
                    "{} (at the start of the horizon, where the planner softens the support)",
                    r.message
                )),
                Some(dv) if dv < self.vs.velocity_tolerance => notes.push(format!(
                    "{} (only briefly: a {:.3} m/s shortfall of the CoM's velocity, within what tracking absorbs)",
                    r.message, dv
                )),
                _ => reasons.push(r),
            }
        }
        let mass = self.robot.model.total_mass();
        let pushes = max_vertical_push(self.robot, self.joints);
        launch_reasons(
            gait,
            &pushes,
            mass,
            self.settings.com.gravity,
            self.settings.min_segment,
            &mut reasons,
        );
        timing_reasons(gait, self.settings.min_segment, &mut reasons, &mut notes);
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
}

/// A note per leg whose stance, at the command, carries its hip farther than
/// the planner's reach polygons span from both of its ends (docs 4.3): the
/// footholds then go where the hip passes at mid-stance. Not a reason: the
/// legs' inverse kinematics at the planned body (the `reach` reason) judges
/// what they really reach; this says why the footholds are where they are.
fn stride_notes(plan: &MotionPlan, notes: &mut Vec<String>) {
    for (leg, regions) in plan.reach.iter().enumerate() {
        if let Some(r) = regions.iter().find(|r| r.stretched) {
            notes.push(format!(
                "{}'s stance carries its hip {:.2} m, farther than the planner's reach spans from both of its ends: its footholds go where the hip passes at mid-stance (a shorter stance or a slower command asks less)",
                LEG_NAMES[leg],
                (r.liftoff_center - r.touchdown_center).norm()
            ));
        }
    }
}

fn stance_names(stance: &[bool; 4]) -> String {
    let down: Vec<&str> = (0..4)
        .filter(|&l| stance[l])
        .map(|l| LEG_NAMES[l])
        .collect();
    down.join(" ")
}
