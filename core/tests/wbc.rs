//! The hierarchical controller on its own: priorities, standing statics.

use nalgebra::{DMatrix, DVector, Vector3};
use quadcore::control::wbc::{TaskPriorities, WbcError, WbcOutput};
use quadcore::control::{solve_hierarchy, Level, WbcSettings, WholeBodyController};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::plan::motion::PlanStart;
use quadcore::plan::swing::SwingPoint;

#[path = "support/wbc_fixture.rs"]
mod wbc_fixture;
use wbc_fixture::standing_reference;

/// A lower-priority task that conflicts with a higher one is met only in the
/// higher one's null space; the higher one is met exactly.
#[test]
fn higher_priority_wins_and_lower_lives_in_its_null_space() {
    let n = 3;
    // Level 1: x0 + x1 = 1. Level 2: x0 = 5, x1 = 5 (conflicts), and x2 = 2.
    let mut l1 = Level::new(n);
    l1.a_task = DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 0.0]);
    l1.b_task = DVector::from_column_slice(&[1.0]);
    let mut l2 = Level::new(n);
    l2.a_task = DMatrix::from_row_slice(3, 3, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    l2.b_task = DVector::from_column_slice(&[5.0, 5.0, 2.0]);
    let sol = solve_hierarchy(&[l1.clone(), l2.clone()], n, 1e-12).expect("solved");
    let x = &sol.x;
    assert!(
        (x[0] + x[1] - 1.0).abs() < 1e-9,
        "higher level violated: {x}"
    );
    // In the null space (1, -1, 0) and (0, 0, 1): the best compromise is x0 = x1 = 0.5, x2 = 2.
    assert!(
        (x[0] - 0.5).abs() < 1e-6 && (x[1] - 0.5).abs() < 1e-6 && (x[2] - 2.0).abs() < 1e-6,
        "{x}"
    );
    // Swapping the priorities swaps who wins.
    let sol = solve_hierarchy(&[l2, l1], n, 1e-12).expect("solved");
    assert!((sol.x[0] - 5.0).abs() < 1e-6 && (sol.x[1] - 5.0).abs() < 1e-6);
    assert_eq!(sol.null_dims, vec![0, 0]);
}

/// An inequality of a higher level binds the lower level's task.
#[test]
fn higher_inequalities_bound_lower_tasks() {
    let n = 2;
    let mut l1 = Level::new(n);
    l1.d = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
    l1.f = DVector::from_column_slice(&[1.0]); // x0 <= 1
    let mut l2 = Level::new(n);
    l2.a_task = DMatrix::identity(2, 2);
    l2.b_task = DVector::from_column_slice(&[3.0, -2.0]);
    let sol = solve_hierarchy(&[l1, l2], n, 1e-12).expect("solved");
    assert!(
        (sol.x[0] - 1.0).abs() < 1e-6 && (sol.x[1] + 2.0).abs() < 1e-6,
        "{}",
        sol.x
    );
}

#[test]
fn standing_still_the_feet_carry_the_weight() {
    let (robot, start, q) = wbc_fixture::standing_robot();
    let u = vec![0.0; 18];
    let mut wbc = WholeBodyController::new(&robot, WbcSettings::default());
    let out = wbc
        .compute(&robot, &q, &u, &standing_reference(&start))
        .expect("controls");
    let total: Vector3<f64> = out.forces.iter().sum();
    let weight = robot.model.total_mass() * 9.81;
    assert!(
        (total.z - weight).abs() < 1e-6 * weight,
        "{total} vs {weight}"
    );
    assert!(total.xy().norm() < 1e-6);
    assert!(
        out.du.amax() < 1e-4,
        "standing still needs no acceleration: {}",
        out.du.amax()
    );
    // Torques are gravity compensation: the same as inverse dynamics with these forces.
    let mut data = quadcore::model::Data::new(&robot.model);
    let mut feet = quadcore::model::FootKinematics::new(&robot.model);
    feet.update(&robot, &mut data, &q, &u);
    let h = quadcore::model::nonlinear_effects(&robot.model, &mut data, &q, &u).to_vec();
    for j in 0..12 {
        let mut expected = h[6 + j];
        for leg in 0..4 {
            for k in 0..3 {
                expected -= feet.jacobian[leg][(k, 6 + j)] * out.forces[leg][k];
            }
        }
        assert!(
            (out.tau[j] - expected).abs() < 1e-3,
            "joint {j}: {} vs {expected}",
            out.tau[j]
        );
        assert!(out.tau[j].abs() < 80.0);
    }
    assert!(out.friction_use.iter().all(|f| *f <= 1.0 + 1e-9));
}

#[test]
fn a_swing_foot_task_accelerates_the_foot_towards_its_target() {
    let (robot, start, q) = wbc_fixture::standing_robot();
    let u = vec![0.0; 18];
    let mut reference = standing_reference(&start);
    reference.contacts = [false, true, true, true];
    reference.feet[0].p += Vector3::new(0.0, 0.0, 0.05);
    let mut wbc = WholeBodyController::new(&robot, WbcSettings::default());
    let out = wbc.compute(&robot, &q, &u, &reference).expect("controls");
    let mut data = quadcore::model::Data::new(&robot.model);
    let mut feet = quadcore::model::FootKinematics::new(&robot.model);
    feet.update(&robot, &mut data, &q, &u);
    let acc = &feet.jacobian[0] * out.du;
    assert!(acc[2] > 1.0, "the LF foot should accelerate up, got {acc}");
    assert_eq!(out.forces[0], Vector3::zeros());
    // The stance feet do not move.
    for leg in 1..4 {
        assert!((&feet.jacobian[leg] * out.du + feet.bias[leg]).amax() < 1e-6);
    }
}

/// The controller keeps its working sets between ticks (warm starts): a tick
/// after many others gives what a fresh controller gives, for every contact set,
/// and the levels report the null spaces the priorities leave.
#[test]
fn warm_started_ticks_match_a_fresh_controller() {
    let (robot, start, mut q) = wbc_fixture::standing_robot();
    let mut u = vec![0.0; 18];
    u[0] = 0.3;
    u[5] = 0.1;
    let mut warm = WholeBodyController::new(&robot, WbcSettings::default());
    for set in 0..16u32 {
        let mut reference = standing_reference(&start);
        reference.contacts = std::array::from_fn(|k| set & (1 << k) != 0);
        reference.com_velocity = Vector3::new(0.3, 0.0, 0.0);
        for k in 0..4 {
            reference.feet[k].p += Vector3::new(0.02, 0.0, 0.05);
        }
        let mut last = None;
        for tick in 0..5 {
            // Nearby states tick to tick, as in the control loop.
            q[7] = DEFAULT_STANDING_JOINTS[0] + 0.01 * tick as f64;
            last = Some(warm.compute(&robot, &q, &u, &reference).expect("controls"));
        }
        let out = last.expect("ran");
        let fresh = WholeBodyController::new(&robot, WbcSettings::default())
            .compute(&robot, &q, &u, &reference)
            .expect("controls");
        let scale = fresh.tau.iter().fold(1.0f64, |m, t| m.max(t.abs()));
        for j in 0..12 {
            assert!(
                (out.tau[j] - fresh.tau[j]).abs() < 1e-7 * scale,
                "contacts {set:04b} joint {j}: {} vs {}",
                out.tau[j],
                fresh.tau[j]
            );
        }
        assert!((out.du - fresh.du).amax() < 1e-7 * (1.0 + fresh.du.amax()));
        assert_eq!(out.null_dims, fresh.null_dims);
        assert_eq!(out.levels_solved, 3, "contacts {set:04b}");
        // Level 1 leaves n - (6 + 3 n_c) = 12 dimensions whatever the contacts.
        assert_eq!(out.null_dims[0], 12, "contacts {set:04b}");
        if set == 0b1111 {
            // Four contacts: the 6 motion rows fix 6 of them.
            assert_eq!(out.null_dims[1], 6);
        }
    }
}

/// A swing leg whose knee runs at its limit, with a swing task that does not
/// stop it (the foot asked to keep its velocity): with the joint-limit rows
/// the controller brakes the knee so that, run on over the lookahead, it stops
/// at the limit; without them it runs on past it.
#[test]
fn joint_limits_brake_a_knee_running_into_its_stop() {
    let robot = default_robot();
    let start = PlanStart::standing(&robot, &DEFAULT_STANDING_JOINTS);
    // LF knee (joint 2, limits -2.7..0.1) 0.15 rad inside its upper limit,
    // straightening at 4 rad/s: 0.05 s on it is 0.05 rad past the stop.
    let mut q = robot.standing_configuration(&DEFAULT_STANDING_JOINTS, 0.0);
    let knee = robot.model.bodies[3].limits;
    q[7 + 2] = knee.upper - 0.15;
    let mut u = vec![0.0; 18];
    u[6 + 2] = 4.0;
    let mut data = quadcore::model::Data::new(&robot.model);
    let mut feet = quadcore::model::FootKinematics::new(&robot.model);
    feet.update(&robot, &mut data, &q, &u);
    let foot_velocity = &feet.jacobian[0] * nalgebra::DVector::from_column_slice(&u);
    let mut reference = standing_reference(&start);
    reference.contacts = [false, true, true, true];
    reference.feet[0] = SwingPoint {
        p: feet.position[0],
        v: Vector3::new(foot_velocity[0], foot_velocity[1], foot_velocity[2]),
        a: Vector3::zeros(),
    };
    let t = WbcSettings::default().joint_limit_lookahead;
    let knee_after_lookahead = |settings: WbcSettings| {
        let mut wbc = WholeBodyController::new(&robot, settings);
        let out = wbc.compute(&robot, &q, &u, &reference).expect("controls");
        q[9] + u[8] * t + 0.5 * out.du[8] * t * t
    };
    let with_rows = knee_after_lookahead(WbcSettings::default());
    assert!(
        with_rows <= knee.upper + 1e-6,
        "the knee runs to {with_rows}, past its limit {}",
        knee.upper
    );
    let without = knee_after_lookahead(WbcSettings {
        joint_limit_margin: 0.0,
        ..WbcSettings::default()
    });
    assert!(
        without > knee.upper + 0.02,
        "without the rows the knee should run past its limit: {without}"
    );
}

/// The motion tasks' levels come from the settings (`WbcSettings::priorities`).
/// A swing foot asked to rise faster than the torque limits allow competes
/// with the base in level 2; moved to level 3, the base's tasks are met
/// first and the swing foot gets what is left. A level other than 2 or 3 is
/// an error, not a panic.
#[test]
fn the_settings_order_the_motion_tasks() {
    let robot = default_robot();
    let start = PlanStart::standing(&robot, &DEFAULT_STANDING_JOINTS);
    let q = robot.standing_configuration(&DEFAULT_STANDING_JOINTS, 0.0);
    let u = vec![0.0; 18];
    let mut reference = standing_reference(&start);
    reference.contacts = [false, true, true, true];
    reference.feet[0].p += Vector3::new(0.0, 0.0, 0.5);
    let solve = |priorities: TaskPriorities| {
        let settings = WbcSettings {
            priorities,
            ..WbcSettings::default()
        };
        WholeBodyController::new(&robot, settings).compute(&robot, &q, &u, &reference)
    };
    let mut data = quadcore::model::Data::new(&robot.model);
    quadcore::model::center_of_mass(&robot.model, &mut data, &q);
    let mut feet = quadcore::model::FootKinematics::new(&robot.model);
    feet.update(&robot, &mut data, &q, &u);
    // At rest on the reference the base's tasks ask for no acceleration at
    // all (no bias, no PD error); the swing foot's for its PD's.
    let base_error = |out: &WbcOutput| {
        let com = &data.com_jacobian * out.du;
        (com.norm().powi(2) + out.du.fixed_rows::<3>(3).norm().powi(2)).sqrt()
    };
    let swing_acceleration = |out: &WbcOutput| (&feet.jacobian[0] * out.du)[2];
    let equal = solve(TaskPriorities::default()).expect("controls");
    let base_first = solve(TaskPriorities {
        swing: 3,
        ..TaskPriorities::default()
    })
    .expect("controls");
    assert!(
        base_error(&equal) > 1e-2,
        "the swing and the base conflict in level 2: base error {}",
        base_error(&equal)
    );
    assert!(
        base_error(&base_first) < 0.1 * base_error(&equal),
        "base first: base error {} vs {} with equal levels",
        base_error(&base_first),
        base_error(&equal)
    );
    assert!(
        swing_acceleration(&base_first) < swing_acceleration(&equal),
        "the swing foot gets less: {} vs {}",
        swing_acceleration(&base_first),
        swing_acceleration(&equal)
    );
    assert!(swing_acceleration(&base_first) > 0.0, "but still rises");
    for bad in [0, 1, 4] {
        let r = solve(TaskPriorities {
            com: bad,
            ..TaskPriorities::default()
        });
        assert!(
            matches!(r, Err(WbcError::InvalidSettings(_))),
            "priority {bad}: {r:?}"
        );
    }
}
