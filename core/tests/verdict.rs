//! The plan's verdict: what it says of gaits whose answer is known, checked
//! against closed-form figures and finite differences.

mod common;

use nalgebra::Vector2;
use quadcore::gait::{Gait, GaitPreset, LegPhases};
use quadcore::model::default_robot::DEFAULT_STANDING_JOINTS;
use quadcore::model::{config, forward_kinematics, point_position, Data, Quadruped};
use quadcore::plan::motion::{PlannerSettings, VelocityCommand};
use quadcore::plan::verdict::{judge_gait, max_vertical_push, ReasonKind, Verdict};

fn verdict_of(robot: &Quadruped, gait: &Gait, vx: f64) -> Verdict {
    let joints = DEFAULT_STANDING_JOINTS;
    let settings = PlannerSettings::for_robot(robot, &joints);
    let command = VelocityCommand {
        v: Vector2::new(vx, 0.0),
        omega_z: 0.0,
    };
    let (_, v) = judge_gait(robot, &joints, gait, &command, &settings).expect("planned");
    println!("{}: {v:#?}", gait.name);
    for r in &v.reasons {
        assert!((0.0..1.0).contains(&r.phase), "{r:?}");
        assert!((0.0..1.0).contains(&r.phase_from) && (0.0..1.0).contains(&r.phase_to));
        assert!(r.amount > 0.0 && r.amount.is_finite(), "{r:?}");
        assert!(!r.message.is_empty() && !r.unit.is_empty());
    }
    assert_eq!(v.feasible, v.reasons.is_empty());
    v
}

fn uniform(name: &str, cycle: f64, legs: [(f64, f64); 4]) -> Gait {
    Gait::new(name, cycle, legs.map(|(td, lo)| LegPhases::new(td, lo))).expect("valid gait")
}

fn kinds(v: &Verdict) -> Vec<ReasonKind> {
    v.reasons.iter().map(|r| r.kind).collect()
}

/// The number a note gives between `after` and the next `before`.
fn number_in(note: &str, after: &str, before: &str) -> f64 {
    note.split(after)
        .nth(1)
        .and_then(|r| r.split(before).next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("no number after '{after}' in: {note}"))
}

#[test]
fn a_trot_and_a_static_walk_are_feasible() {
    let robot = common::robot();
    for (p, vx) in [(GaitPreset::Trot, 0.5), (GaitPreset::StaticWalk, 0.1)] {
        let v = verdict_of(&robot, &Gait::preset(p), vx);
        assert!(v.feasible, "{p:?}: {}", v.summary());
        assert!(v.summary().starts_with("feasible"));
    }
}

/// The point-mass plan of a bound puts the ZMP of each end's pair under the
/// CoM, tens of centimetres from the feet; the body plan carries that moment
/// by pitching the body, so the verdict, which judges the body plan, notes
/// the point-mass plan's excursion and has no support reason.
#[test]
fn a_bound_is_judged_on_its_body_plan() {
    let robot = common::robot();
    let v = verdict_of(&robot, &Gait::preset(GaitPreset::Bound), 0.5);
    assert!(!kinds(&v).contains(&ReasonKind::Support), "{v:?}");
    let note = v
        .notes
        .iter()
        .find(|n| n.contains("point-mass plan's ZMP leaves the support"))
        .expect("the excursion is noted");
    let mm = number_in(note, "by ", " mm");
    assert!(mm > 200.0, "{note}");
}

/// A 0.5 s pronk standing 0.2 of its cycle: each 0.4 s flight needs a
/// take-off at g 0.4 / 2 = 1.962 m/s upward, and 0.1 s of four feet pushing
/// at their torque limits cannot turn the previous landing into that.
#[test]
fn a_flight_no_stance_can_launch_is_said_with_its_numbers() {
    let robot = common::robot();
    let gait = uniform("pronk duty 0.2", 0.5, [(0.0, 0.2); 4]);
    let v = verdict_of(&robot, &gait, 0.2);
    assert!(!v.feasible);
    let launch = v
        .reasons
        .iter()
        .find(|r| r.kind == ReasonKind::Landing && r.leg.is_none())
        .expect("a launch reason");
    let g = 9.81;
    let needed = 0.5 * g * 0.4;
    let mass = robot.model.total_mass();
    let push: f64 = max_vertical_push(&robot, &DEFAULT_STANDING_JOINTS)
        .iter()
        .sum();
    let possible = push * 0.1 / mass - g * 0.1 - 0.5 * g * 0.4;
    assert!(
        (launch.amount - (needed - possible)).abs() < 1e-9,
        "{launch:?} vs {needed} - {possible}"
    );
    assert!(launch.message.contains("1.96 m/s"), "{}", launch.message);
    assert!((launch.phase - 0.2).abs() < 1e-9, "{launch:?}");
    assert_eq!(launch.unit, "m/s");
    // Four legs in swing for 0.8 of a 1 s cycle: worse still, and the
    // horizon's last flight lands with the CoM far below the ground.
    let long = verdict_of(&robot, &uniform("flight 0.8", 1.0, [(0.0, 0.2); 4]), 0.2);
    assert!(long.reasons.iter().any(|r| r.kind == ReasonKind::Landing));
    let launch_long = long
        .reasons
        .iter()
        .find(|r| r.kind == ReasonKind::Landing && r.leg.is_none())
        .expect("launch");
    assert!(launch_long.amount > launch.amount, "{launch_long:?}");
}

/// Each leg's vertical push at the torque limits, by finite differences of
/// the foot's height in the joints (virtual work: `tau_j = f dz/dq_j`).
#[test]
fn the_vertical_push_matches_finite_differences() {
    let robot = common::robot();
    let joints = DEFAULT_STANDING_JOINTS;
    let pushes = max_vertical_push(&robot, &joints);
    let model = &robot.model;
    let mut data = Data::new(model);
    for (k, leg) in robot.legs.iter().enumerate() {
        let mut best = f64::INFINITY;
        for &b in &leg.bodies {
            let mut dz = |h: f64| {
                let mut q = config::neutral(model);
                q.as_mut_slice()[7..19].copy_from_slice(&joints);
                q[7 + b - 1] += h;
                forward_kinematics(model, &mut data, q.as_slice());
                point_position(&data, leg.foot_body, &leg.foot_offset).z
            };
            let h = 1e-6;
            let lever = ((dz(h) - dz(-h)) / (2.0 * h)).abs();
            if lever > 1e-9 {
                best = best.min(model.bodies[b].limits.effort / lever);
            }
        }
        assert!(
            (pushes[k] - best).abs() < 1e-5 * best,
            "leg {k}: {} vs {best}",
            pushes[k]
        );
    }
}

/// A robot whose joints hold an eighth of the default's torque cannot trot:
/// the verdict names the legs (the full robot's trot is feasible, above).
#[test]
fn weak_joints_are_named() {
    let mut weak = common::robot();
    for leg in weak.legs.clone() {
        for b in leg.bodies {
            weak.model.bodies[b].limits.effort = 10.0;
        }
    }
    let v = verdict_of(&weak, &Gait::preset(GaitPreset::Trot), 0.5);
    assert!(!v.feasible);
    let legs: Vec<usize> = v
        .reasons
        .iter()
        .filter(|r| r.kind == ReasonKind::Torque && r.unit == "N m")
        .filter_map(|r| r.leg)
        .collect();
    for l in 0..4 {
        assert!(legs.contains(&l), "leg {l} not named: {legs:?}");
    }
    // The body plan holds its forces to the joints' limits, so the weak legs
    // let the body fall (support) and the joints holding their limits say why.
    assert!(kinds(&v).contains(&ReasonKind::Support), "{v:?}");
}

/// A stance of 1 ms is planned as a leg in the air (a note), a swing of
/// 10 ms cannot be stepped (a timing reason on that leg).
#[test]
fn timing_that_cannot_be_stepped_is_said() {
    let robot = common::robot();
    let three = uniform(
        "three legs",
        1.0,
        [(0.45, 0.25), (0.95, 0.75), (0.2, 0.0), (0.7, 0.701)],
    );
    let v = verdict_of(&robot, &three, 0.1);
    assert!(
        v.notes.iter().any(|n| n.starts_with("RH's stance")),
        "{v:?}"
    );
    let flick = uniform(
        "flick",
        1.0,
        [(0.0, 0.99), (0.5, 0.49), (0.5, 0.49), (0.0, 0.99)],
    );
    let v = verdict_of(&robot, &flick, 0.1);
    let timing: Vec<_> = v
        .reasons
        .iter()
        .filter(|r| r.kind == ReasonKind::Timing)
        .collect();
    assert_eq!(timing.len(), 4, "{timing:?}");
    assert!(timing.iter().all(|r| (r.amount - 0.01).abs() < 1e-9));
}

/// The 0.8 s trot's 0.4 s stance carries each hip 0.6 m at 1.5 m/s, beyond
/// the two reach polygons' span (0.47 m on the default robot), so the verdict
/// says why its footholds go where the hip passes at mid-stance; at 1 m/s
/// (0.4 m) it says nothing of it.
#[test]
fn a_stride_beyond_the_planners_reach_is_noted() {
    let robot = common::robot();
    let trot = Gait::preset(GaitPreset::Trot);
    let stride_notes = |v: &Verdict| {
        v.notes
            .iter()
            .filter(|n| n.contains("farther than the planner's reach spans"))
            .cloned()
            .collect::<Vec<_>>()
    };
    let fast = stride_notes(&verdict_of(&robot, &trot, 1.5));
    assert_eq!(fast.len(), 4, "{fast:?}");
    for n in &fast {
        // "carries its hip 0.60 m" (the command, as the planner predicts it).
        let d = number_in(n, "carries its hip ", " m");
        assert!((0.5..0.8).contains(&d), "{n}");
    }
    assert!(stride_notes(&verdict_of(&robot, &trot, 1.0)).is_empty());
}
