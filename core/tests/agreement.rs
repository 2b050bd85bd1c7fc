//! The agreement harness (`quadcore::assess`) on cases whose outcome is not
//! in doubt: a trot that walks, a gait that cannot, a command the reached
//! velocity clearly misses, and today's implied verdict on a preset it
//! accepts and one it rejects; then a few generated cases end to end through
//! [`run_case`], the path `quadctl agree` takes.

#[path = "support/erd.rs"]
mod erd;

use quadcore::assess::{
    closed_loop_trial, generate_cases, implied_verdict_today, run_case, standing_joints,
    untracked_axis, Agreement, RobotChoice, TrialSettings,
};
use quadcore::gait::{Gait, GaitPreset, LegPhases};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::model::Quadruped;

const GO1: &str = "go1_description/urdf/go1.urdf";

#[test]
fn a_trot_at_half_a_metre_per_second_walks_and_misses_a_sideways_command() {
    let robot = default_robot();
    let s = TrialSettings::default();
    let trot = Gait::preset(GaitPreset::Trot);
    let o = closed_loop_trial(&robot, &DEFAULT_STANDING_JOINTS, &trot, [0.5, 0.0, 0.0], &s);
    println!("trot 0.5 m/s: {o:?}");
    assert!(o.walks, "{o:?}");
    assert!(o.fell_at.is_none() && o.error.is_none() && o.untracked.is_none());
    assert!((o.reached[0] - 0.5).abs() <= 0.1, "{o:?}");
    assert!(
        o.reached[1].abs() <= 0.05 && o.reached[2].abs() <= 0.05,
        "{o:?}"
    );
    // What it reached going forward, judged against a sideways command of
    // the same speed: the forward axis is the first one off (by 0.5 m/s,
    // ten times the 0.05 m/s allowed on an axis commanded zero).
    assert_eq!(untracked_axis(o.reached, [0.0, 0.5, 0.0], &s), Some(0));
    assert_eq!(untracked_axis(o.reached, [0.5, 0.5, 0.0], &s), Some(1));
    assert_eq!(untracked_axis(o.reached, [0.5, 0.0, 0.5], &s), Some(2));
}

#[test]
fn a_trot_at_zero_command_walks_on_the_spot() {
    let robot = default_robot();
    let trot = Gait::preset(GaitPreset::Trot);
    let o = closed_loop_trial(
        &robot,
        &DEFAULT_STANDING_JOINTS,
        &trot,
        [0.0; 3],
        &TrialSettings::default(),
    );
    println!("trot at zero: {o:?}");
    assert!(o.walks, "{o:?}");
    assert!(o.reached.iter().all(|x| x.abs() <= 0.05), "{o:?}");
}

/// All four legs in the air for 0.8 s of every 1 s cycle: a jump of about
/// 0.8 m apex every second, from stances of 0.2 s that would have to push
/// five times the robot's weight.
#[test]
fn four_legs_in_swing_for_most_of_the_cycle_does_not_walk() {
    let robot = default_robot();
    let gait = Gait::new("flight80", 1.0, [LegPhases::new(0.0, 0.2); 4]).expect("valid");
    let o = closed_loop_trial(
        &robot,
        &DEFAULT_STANDING_JOINTS,
        &gait,
        [0.5, 0.0, 0.0],
        &TrialSettings::default(),
    );
    println!("flight 80 %: {o:?}");
    assert!(!o.walks, "{o:?}");
    assert!(
        o.fell_at.is_some() || o.error.is_some() || o.untracked.is_some(),
        "not walked without a reason: {o:?}"
    );
}

#[test]
fn todays_verdict_takes_the_trot_and_refuses_the_bound() {
    let robot = default_robot();
    let j = DEFAULT_STANDING_JOINTS;
    let cmd = [0.5, 0.0, 0.0];
    assert!(implied_verdict_today(
        &robot,
        &j,
        &Gait::preset(GaitPreset::Trot),
        cmd
    ));
    // The bound's plan leaves its support by about 0.39 m.
    assert!(!implied_verdict_today(
        &robot,
        &j,
        &Gait::preset(GaitPreset::Bound),
        cmd
    ));
}

fn load(choice: &RobotChoice) -> Quadruped {
    match choice {
        RobotChoice::Default => default_robot(),
        RobotChoice::ExampleRobotData(rel) => {
            let text = std::fs::read_to_string(erd::erd_robot(rel)).expect("readable");
            Quadruped::from_urdf_str(&text).expect("a quadruped")
        }
    }
}

/// A few generated cases (the default robot and a Go1 in turn) through
/// `run_case`, on short walks: one result per case, in order, and the
/// figures add up. The trial is deterministic: a case run twice gives the
/// same result (what lets `quadctl agree` spread cases over threads).
#[test]
fn generated_cases_run_end_to_end() {
    let robots = [
        RobotChoice::Default,
        RobotChoice::ExampleRobotData(GO1.into()),
    ];
    let cases = generate_cases(5, 4, &robots);
    let settings = TrialSettings {
        walk_s: 3.0,
        measured_s: 1.5,
        ..TrialSettings::default()
    };
    let loaded: Vec<(Quadruped, [f64; 12])> = robots
        .iter()
        .map(|c| {
            let r = load(c);
            let j = standing_joints(c, &r);
            (r, j)
        })
        .collect();
    let results: Vec<_> = cases
        .iter()
        .map(|c| {
            let (robot, joints) = &loaded[robots.iter().position(|r| r == &c.robot).unwrap()];
            let r = run_case(c, robot, joints, &settings);
            println!("{}", serde_json::to_string(&r).expect("JSON"));
            r
        })
        .collect();
    assert_eq!(results.len(), cases.len());
    for (r, c) in results.iter().zip(&cases) {
        assert_eq!(&r.case, c);
        let o = &r.outcome;
        assert!(o.reached.iter().all(|x| x.is_finite()), "{r:?}");
        if o.walks {
            assert!(o.fell_at.is_none() && o.error.is_none() && o.untracked.is_none());
        }
        if let Some(t) = o.fell_at {
            assert!(!o.walks && t > 0.0 && t <= settings.stand_s + settings.walk_s + 0.01);
        }
    }
    let a = Agreement::of(&results);
    assert_eq!(a.cases, 4);
    assert_eq!(a.agreed + a.false_feasible + a.false_infeasible, a.cases);
    assert_eq!(a.walked, results.iter().filter(|r| r.outcome.walks).count());
    assert_eq!(
        a.said_feasible,
        results.iter().filter(|r| r.said_feasible).count()
    );
    assert!((a.agreement + a.false_feasible_share + a.false_infeasible_share - 1.0).abs() < 1e-12);
    let by_robot = Agreement::by(&results, |r| r.case.robot.clone());
    assert_eq!(by_robot.values().map(|a| a.cases).sum::<usize>(), 4);
    let again = run_case(&cases[1], &loaded[1].0, &loaded[1].1, &settings);
    assert_eq!(again, results[1]);
}
