//! How often the planner's feasibility verdict agrees with what the closed
//! loop does: a seeded set of gaits and commands ([`cases`]), each planned
//! once from standing for the verdict and walked once in the plant
//! ([`trial`]) for the truth.
//!
//! A verdict is a function of the robot, its stance, the gait and the
//! command, answered before anything walks. Today's is only implied
//! ([`implied_verdict_today`]); others are meant to be set beside it: a
//! second verdict is one more `bool` in [`CaseResult`], one more call in
//! [`run_case`], and [`Agreement::of_verdict`] with a closure that reads it,
//! while the trials (the expensive part) stay as they are.

pub mod cases;
pub mod trial;

use std::collections::BTreeMap;

use nalgebra::Vector2;
use serde::Serialize;

pub use cases::{generate_cases, Case, RobotChoice, SplitMix64};
pub use trial::{closed_loop_trial, untracked_axis, TrialOutcome, TrialSettings};

use crate::control::LocomotionSettings;
use crate::gait::Gait;
use crate::model::default_robot::DEFAULT_STANDING_JOINTS;
use crate::model::Quadruped;
use crate::plan::motion::PlanError;
use crate::plan::motion::{plan_motion, PlanStart, PlannerSettings, VelocityCommand};
use crate::plan::verdict::{judge_gait, Verdict};

/// The most a plan's ZMP may leave its support polygons (m) for today's
/// implied verdict to call it feasible.
pub const IMPLIED_ZMP_TOLERANCE: f64 = 0.01;

/// Today's verdict, implied by how the planner's output is read: a gait at
/// a command is feasible when one horizon planned from standing
/// ([`PlanStart::standing`], [`PlannerSettings::for_robot`]) succeeds and
/// its ZMP leaves the support by at most [`IMPLIED_ZMP_TOLERANCE`].
pub fn implied_verdict_today(
    robot: &Quadruped,
    joints: &[f64; 12],
    gait: &Gait,
    command: [f64; 3],
) -> bool {
    let start = PlanStart::standing(robot, joints);
    let mut settings = PlannerSettings::for_robot(robot, joints);
    settings.body = None;
    let command = VelocityCommand {
        v: Vector2::new(command[0], command[1]),
        omega_z: command[2],
    };
    match plan_motion(robot, gait, &start, &command, &settings, None) {
        Ok(plan) => plan.zmp_outside_support <= IMPLIED_ZMP_TOLERANCE,
        Err(_) => false,
    }
}

/// The joint angles a robot of `choice` stands on: the default robot's own
/// stance, else the generic bent-knee pose (as `quadctl` does).
pub fn standing_joints(choice: &RobotChoice, robot: &Quadruped) -> [f64; 12] {
    match choice {
        RobotChoice::Default => robot.standing_joints(Some(DEFAULT_STANDING_JOINTS)),
        RobotChoice::ExampleRobotData(_) => robot.standing_joints(None),
    }
}

/// Whether a verdict ([`gait_verdict`]) says feasible, and the kinds of its
/// reasons (`"error"` where no plan was made).
pub fn verdict_in_brief(verdict: Result<Verdict, PlanError>) -> (bool, Vec<String>) {
    match verdict {
        Ok(v) => (
            v.feasible,
            v.kinds().iter().map(|k| k.name().to_string()).collect(),
        ),
        Err(_) => (false, vec!["error".into()]),
    }
}

/// The verdict on `gait` at `command` (vx, vy, wz) for `robot` standing on
/// `joints`: the plan the control loop makes ([`loop_settings`]), settled
/// and judged ([`judge_gait`]). What the agreement measurement and the
/// page's verdict ask.
pub fn gait_verdict(
    robot: &Quadruped,
    joints: &[f64; 12],
    gait: &Gait,
    command: [f64; 3],
    track_body_plan: bool,
) -> Result<Verdict, PlanError> {
    let settings = loop_settings(robot, joints, track_body_plan).planner;
    let command = VelocityCommand {
        v: Vector2::new(command[0], command[1]),
        omega_z: command[2],
    };
    judge_gait(robot, joints, gait, &command, &settings).map(|(_, v)| v)
}

/// The control loop's settings for `robot` standing on `joints`, tracking
/// the body plan or not: what the trials walk and the verdict judges.
pub fn loop_settings(
    robot: &Quadruped,
    joints: &[f64; 12],
    track_body_plan: bool,
) -> LocomotionSettings {
    let settings = LocomotionSettings::for_robot(robot, joints);
    if track_body_plan {
        settings
    } else {
        settings.point_mass()
    }
}

/// One case: what the verdicts said and what the closed loop did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CaseResult {
    pub case: Case,
    /// The planner's verdict ([`gait_verdict`], [`verdict_in_brief`]).
    pub said_feasible: bool,
    /// The kinds of the verdict's reasons.
    pub reasons: Vec<String>,
    /// The implied verdict before there was one ([`implied_verdict_today`]),
    /// kept as the baseline.
    pub implied_feasible: bool,
    pub outcome: TrialOutcome,
}

impl CaseResult {
    /// Whether the verdict matched the trial.
    pub fn agrees(&self) -> bool {
        self.said_feasible == self.outcome.walks
    }
}

/// Runs one case: the verdict, then the trial. `robot` must be the robot
/// `case.robot` names, `joints` its stance ([`standing_joints`]).
/// What `quadctl agree` runs for every case.
pub fn run_case(
    case: &Case,
    robot: &Quadruped,
    joints: &[f64; 12],
    settings: &TrialSettings,
) -> CaseResult {
    // On the plan the control loop makes (its `LocomotionSettings::planner`:
    // the body plan where it tracks one, else the point-mass plan).
    let verdict = gait_verdict(
        robot,
        joints,
        &case.gait,
        case.command,
        settings.track_body_plan,
    );
    let (said_feasible, reasons) = verdict_in_brief(verdict);
    CaseResult {
        said_feasible,
        reasons,
        implied_feasible: implied_verdict_today(robot, joints, &case.gait, case.command),
        outcome: closed_loop_trial(robot, joints, &case.gait, case.command, settings),
        case: case.clone(),
    }
}

/// How a verdict fared over a set of cases. The shares are of all cases
/// (0 where there are none), so `agreement + false_feasible_share +
/// false_infeasible_share` is 1.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Agreement {
    pub cases: usize,
    /// Cases that walked in the closed loop.
    pub walked: usize,
    pub walked_share: f64,
    /// Cases the verdict called feasible.
    pub said_feasible: usize,
    pub said_feasible_share: f64,
    /// Cases where the verdict matched the trial.
    pub agreed: usize,
    pub agreement: f64,
    /// Said feasible, did not walk.
    pub false_feasible: usize,
    pub false_feasible_share: f64,
    /// Said infeasible, walked.
    pub false_infeasible: usize,
    pub false_infeasible_share: f64,
}

impl Agreement {
    /// The planner's verdict ([`CaseResult::said_feasible`]) against the trials.
    pub fn of(results: &[CaseResult]) -> Agreement {
        Self::of_verdict(results, |r| r.said_feasible)
    }

    /// Any verdict read from the results against the trials.
    pub fn of_verdict(results: &[CaseResult], verdict: impl Fn(&CaseResult) -> bool) -> Agreement {
        let mut a = Agreement {
            cases: results.len(),
            ..Agreement::default()
        };
        for r in results {
            let (said, walked) = (verdict(r), r.outcome.walks);
            a.walked += usize::from(walked);
            a.said_feasible += usize::from(said);
            a.agreed += usize::from(said == walked);
            a.false_feasible += usize::from(said && !walked);
            a.false_infeasible += usize::from(!said && walked);
        }
        let share = |k: usize| {
            if a.cases == 0 {
                0.0
            } else {
                k as f64 / a.cases as f64
            }
        };
        a.walked_share = share(a.walked);
        a.said_feasible_share = share(a.said_feasible);
        a.agreement = share(a.agreed);
        a.false_feasible_share = share(a.false_feasible);
        a.false_infeasible_share = share(a.false_infeasible);
        a
    }

    /// [`Agreement::of`] per group of cases (by robot, by gait family...),
    /// the groups in `key`'s order.
    pub fn by<K: Ord>(
        results: &[CaseResult],
        key: impl Fn(&CaseResult) -> K,
    ) -> BTreeMap<K, Agreement> {
        let mut groups: BTreeMap<K, Vec<CaseResult>> = BTreeMap::new();
        for r in results {
            groups.entry(key(r)).or_default().push(r.clone());
        }
        groups
            .into_iter()
            .map(|(k, rs)| (k, Agreement::of(&rs)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::GaitPreset;

    fn result(index: usize, said: bool, walks: bool) -> CaseResult {
        CaseResult {
            case: Case {
                index,
                robot: RobotChoice::Default,
                gait: Gait::preset(GaitPreset::Trot),
                command: [0.5, 0.0, 0.0],
            },
            said_feasible: said,
            reasons: Vec::new(),
            implied_feasible: !said,
            outcome: TrialOutcome {
                walks,
                fell_at: (!walks).then_some(3.0),
                reached: [0.5, 0.0, 0.0],
                untracked: None,
                error: None,
            },
        }
    }

    #[test]
    fn agreement_counts_and_shares_exactly() {
        // 8 cases: 3 said and walked, 1 said and fell, 2 not said and walked,
        // 2 not said and fell.
        let pattern = [
            (true, true),
            (true, true),
            (true, true),
            (true, false),
            (false, true),
            (false, true),
            (false, false),
            (false, false),
        ];
        let results: Vec<CaseResult> = pattern
            .iter()
            .enumerate()
            .map(|(i, &(s, w))| result(i, s, w))
            .collect();
        let a = Agreement::of(&results);
        assert_eq!((a.cases, a.walked, a.said_feasible, a.agreed), (8, 5, 4, 5));
        assert_eq!((a.false_feasible, a.false_infeasible), (1, 2));
        assert_eq!(a.walked_share, 0.625);
        assert_eq!(a.said_feasible_share, 0.5);
        assert_eq!(a.agreement, 0.625);
        assert_eq!(a.false_feasible_share, 0.125);
        assert_eq!(a.false_infeasible_share, 0.25);
        assert_eq!(
            a.agreement + a.false_feasible_share + a.false_infeasible_share,
            1.0
        );
        assert_eq!(results.iter().filter(|r| r.agrees()).count(), 5);
        // Another verdict read from the same results: "always feasible".
        let always = Agreement::of_verdict(&results, |_| true);
        assert_eq!(
            (
                always.agreed,
                always.false_feasible,
                always.false_infeasible
            ),
            (5, 3, 0)
        );
        let none = Agreement::of(&[]);
        assert_eq!(none, Agreement::default());
    }

    #[test]
    fn agreement_by_group() {
        let mut results = vec![result(0, true, true), result(1, false, true)];
        results[1].case.robot = RobotChoice::ExampleRobotData("go1".into());
        let by = Agreement::by(&results, |r| r.case.robot.clone());
        assert_eq!(by.len(), 2);
        assert_eq!(by[&RobotChoice::Default].agreed, 1);
        assert_eq!(
            by[&RobotChoice::ExampleRobotData("go1".into())].false_infeasible,
            1
        );
    }

    #[test]
    fn the_default_robot_stands_on_its_own_stance() {
        let robot = crate::model::default_robot::default_robot();
        assert_eq!(
            standing_joints(&RobotChoice::Default, &robot),
            DEFAULT_STANDING_JOINTS
        );
        assert_ne!(
            standing_joints(&RobotChoice::ExampleRobotData("x".into()), &robot),
            DEFAULT_STANDING_JOINTS
        );
    }
}
