//! Physics plant (rapier3d multibody): state conversion, dynamics against the
//! model's ABA, contact, torque limits, pushes, determinism and sensors.

#![allow(clippy::needless_range_loop)] // index loops over q, u and their pairs read best

use nalgebra::{UnitQuaternion, Vector3};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::model::{aba, Data, Quadruped};
use quadcore::sim::{NoiseSettings, Plant, PlantSettings, SimError};

const KP: f64 = 200.0;
const KD: f64 = 5.0;

/// Each `got[i]` within `tol` of `want[i]` (`name[i]` names one that is not).
fn assert_each_close(name: &str, got: &[f64], want: &[f64], tol: f64) {
    for i in 0..got.len() {
        assert!(
            (got[i] - want[i]).abs() < tol,
            "{name}[{i}]: {} vs {}",
            got[i],
            want[i]
        );
    }
}

fn standing_q(robot: &Quadruped, height: f64) -> Vec<f64> {
    let mut q = vec![0.0; 19];
    q[2] = height;
    q[3] = 1.0;
    q[7..].copy_from_slice(&DEFAULT_STANDING_JOINTS);
    let _ = robot;
    q
}

fn pd(q: &[f64; 19], u: &[f64; 18]) -> [f64; 12] {
    let mut tau = [0.0; 12];
    for j in 0..12 {
        tau[j] = KP * (DEFAULT_STANDING_JOINTS[j] - q[7 + j]) - KD * u[6 + j];
    }
    tau
}

/// Steps the PD-held robot for `steps` steps.
fn run_pd(plant: &mut Plant, steps: usize) {
    for _ in 0..steps {
        let s = plant.state();
        let r = plant.step(&pd(&s.q, &s.u));
        assert!(r.state_finite);
    }
}

/// A robot standing still on its feet after settling with PD control.
fn settled(robot: &Quadruped, settings: PlantSettings) -> Plant {
    let h = robot.standing_height(&DEFAULT_STANDING_JOINTS);
    let mut plant = Plant::new(robot, settings).unwrap();
    plant
        .reset(&standing_q(robot, h + 0.01), &[0.0; 18])
        .unwrap();
    run_pd(&mut plant, 1500);
    plant
}

#[test]
fn state_round_trip() {
    let robot = default_robot();
    let mut plant = Plant::new(&robot, PlantSettings::default()).unwrap();
    let rot = UnitQuaternion::from_euler_angles(0.2, -0.3, 1.1);
    let mut q = standing_q(&robot, 1.5);
    q[0] = 0.3;
    q[1] = -0.7;
    q[3] = rot.w;
    q[4] = rot.i;
    q[5] = rot.j;
    q[6] = rot.k;
    for j in 0..12 {
        q[7 + j] += 0.05 * (j as f64 - 5.5) / 5.5;
    }
    let u: Vec<f64> = (0..18).map(|i| 0.3 * ((i as f64) * 0.7).sin()).collect();
    plant.reset(&q, &u).unwrap();
    let s = plant.state();
    assert_each_close("q", &s.q, &q, 1e-9);
    assert_each_close("u", &s.u, &u, 1e-6);
    assert_eq!(s.time, 0.0);
    // A non-normalized quaternion is normalized.
    let mut q2 = q.clone();
    for x in &mut q2[3..7] {
        *x *= 3.0;
    }
    plant.reset(&q2, &u).unwrap();
    let s = plant.state();
    for i in 3..7 {
        assert!((s.q[i] - q[i]).abs() < 1e-9);
    }
}

/// Plant accelerations over one step in free flight against the model's ABA.
///
/// From rest the plant's semi-implicit Euler step is `u1 = u0 + dt M^-1 (tau - g)`,
/// so the finite difference of `u` matches ABA up to the second-order terms of
/// converting rapier's (centre-of-mass velocity, world angular velocity) back
/// to `u` after the step. Measured, relative to the largest acceleration: zero
/// torques 4e-16 (free fall, no joint acceleration), joint torques 3.0e-8 at
/// dt = 1e-3 and 3.0e-10 at 1e-4 (the dt^2 scaling shows it is that
/// conversion, not a model mismatch: a wrong mass, inertia, axis or torque
/// mapping would give an error independent of dt, as a swapped principal
/// inertia did, 1.3e-4). With a velocity, the step is first order in dt
/// (rapier's semi-implicit Coriolis and gyroscopic terms): 2.2e-4 at 1e-3,
/// 2.2e-6 at 1e-5. The tolerances leave a factor of 5 to 30 on these.
fn free_flight_case(u0: &[f64], tau: [f64; 12], dt: f64, rel_tol: f64) {
    let robot = default_robot();
    let settings = PlantSettings {
        dt,
        ..PlantSettings::default()
    };
    let mut plant = Plant::new(&robot, settings).unwrap();
    let q0 = standing_q(&robot, 2.0);
    plant.reset(&q0, u0).unwrap();
    let s0 = plant.state();
    plant.step(&tau);
    let s1 = plant.state();
    let mut gen = vec![0.0; 18];
    gen[6..].copy_from_slice(&tau);
    let mut data = Data::new(&robot.model);
    let ddu = aba(&robot.model, &mut data, &s0.q, &s0.u, &gen).to_vec();
    let scale = ddu.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let mut worst = (0.0f64, 0usize);
    for i in 0..18 {
        let fd = (s1.u[i] - s0.u[i]) / dt;
        let err = (fd - ddu[i]).abs() / scale;
        if err > worst.0 {
            worst = (err, i);
        }
    }
    let i = worst.1;
    let worst = worst.0;
    assert!(
        worst < rel_tol,
        "dt {dt}: ddu[{i}]: plant {:.6} vs aba {:.6} (scale {scale:.3}, rel {worst:.2e})",
        (s1.u[i] - s0.u[i]) / dt,
        ddu[i]
    );
    println!("free flight dt {dt}: worst relative error {worst:.2e} at {i} (scale {scale:.3})");
}

#[test]
fn free_flight_matches_aba_at_rest() {
    free_flight_case(&[0.0; 18], [0.0; 12], 1e-3, 1e-12);
}

#[test]
fn free_flight_matches_aba_with_torques() {
    let mut tau = [0.0; 12];
    tau[0] = 10.0; // LF HAA
    tau[4] = -15.0; // RF HFE
    tau[8] = 7.0; // LH KFE
    tau[11] = -5.0; // RH KFE
    free_flight_case(&[0.0; 18], tau, 1e-3, 1e-6);
    free_flight_case(&[0.0; 18], tau, 1e-4, 1e-8);
    // Every joint at once, each with its own torque.
    let all: [f64; 12] =
        std::array::from_fn(|j| 4.0 * (j as f64 + 1.0) * if j % 2 == 0 { 1.0 } else { -1.0 });
    free_flight_case(&[0.0; 18], all, 1e-3, 1e-6);
}

#[test]
fn free_flight_matches_aba_with_velocity() {
    let u: Vec<f64> = (0..18)
        .map(|i| 0.8 * ((i as f64) * 1.3 + 0.2).cos())
        .collect();
    let mut tau = [0.0; 12];
    tau[1] = 12.0;
    tau[5] = -9.0;
    free_flight_case(&u, tau, 1e-3, 1e-3);
    free_flight_case(&u, tau, 1e-5, 1e-5);
}

#[test]
fn drop_and_settle() {
    let robot = default_robot();
    let h = robot.standing_height(&DEFAULT_STANDING_JOINTS);
    let mut plant = Plant::new(&robot, PlantSettings::default()).unwrap();
    plant
        .reset(&standing_q(&robot, h + 0.1), &[0.0; 18])
        .unwrap();
    run_pd(&mut plant, 2000);
    let s = plant.state();
    assert!((plant.time() - 2.0).abs() < 1e-9);
    assert!(
        (s.q[2] - h).abs() < 0.03,
        "base height {} vs standing height {h}",
        s.q[2]
    );
    let speed = s.u.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    assert!(speed < 0.05, "largest velocity {speed}");
    let sensors = plant.sensors();
    assert_eq!(sensors.foot_contacts, [true; 4]);
    assert!(
        !plant.body_on_ground(),
        "standing, a body other than a foot meets the ground"
    );
    let total: Vector3<f64> = sensors.foot_forces.iter().sum();
    let weight = robot.model.total_mass() * 9.81;
    println!(
        "settled: height {:.4} (standing {h:.4}), forces {total:?}, weight {weight:.2}",
        s.q[2]
    );
    assert!(
        (total.z - weight).abs() < 0.05 * weight,
        "vertical ground force {} vs weight {weight}",
        total.z
    );
    assert!(total.xy().norm() < 0.05 * weight);
    // Feet stay on the ground at the contact height.
    assert!(s.q.iter().chain(s.u.iter()).all(|x| x.is_finite()));
}

/// Dropped upside down with the joints limp, the robot lands on its base's
/// collision box (0.16 m tall) and rests there, instead of sinking through the
/// ground as it did when only the feet met it. The feet report no force: the
/// body's contact is not a foot's.
#[test]
fn a_robot_upside_down_lands_on_its_base() {
    let robot = default_robot();
    let mut plant = Plant::new(&robot, PlantSettings::default()).unwrap();
    let mut q = standing_q(&robot, 0.4);
    // Half a turn about x: (w, x, y, z) = (0, 1, 0, 0).
    (q[3], q[4]) = (0.0, 1.0);
    plant.reset(&q, &[0.0; 18]).unwrap();
    let mut lowest = f64::INFINITY;
    for _ in 0..1500 {
        assert!(plant.step(&[0.0; 12]).state_finite);
        lowest = lowest.min(plant.state().q[2]);
    }
    let s = plant.state();
    println!(
        "upside down: base at {:.4} m after 1.5 s, lowest {lowest:.4} m",
        s.q[2]
    );
    assert!(lowest > 0.06, "the base sank to {lowest} m");
    assert!(
        plant.body_on_ground(),
        "the base rests on the ground, yet no body meets it"
    );
    assert!(
        (s.q[2] - 0.08).abs() < 0.02,
        "resting at {} m, the box's half height is 0.08",
        s.q[2]
    );
    assert!(
        s.u[..3].iter().all(|v| v.abs() < 0.05),
        "still moving: {:?}",
        &s.u[..3]
    );
    assert!(
        plant.foot_forces().iter().all(|f| f.norm() < 1e-9),
        "foot forces {:?}",
        plant.foot_forces()
    );
}

/// Lying on its side with the joints limp, the robot rests on its legs as
/// well as its body: every joint and foot stays above the ground (a capsule's
/// radius into it at most), where, when only the feet and the base met the
/// ground, the lower legs sank through it.
#[test]
fn a_robot_on_its_side_rests_on_its_legs() {
    use quadcore::model::{forward_kinematics, quadruped::foot_pose};
    let robot = default_robot();
    let mut plant = Plant::new(&robot, PlantSettings::default()).unwrap();
    let mut q = standing_q(&robot, 0.3);
    // A quarter turn about x: lying on its left side.
    let a = std::f64::consts::FRAC_PI_4;
    (q[3], q[4]) = (a.cos(), a.sin());
    plant.reset(&q, &[0.0; 18]).unwrap();
    let mut data = Data::new(&robot.model);
    // The lowest joint or foot while landing, and once at rest (the last 0.5 s).
    let (mut landing, mut resting) = (f64::INFINITY, f64::INFINITY);
    for k in 0..2000 {
        assert!(plant.step(&[0.0; 12]).state_finite);
        if k % 10 == 0 {
            forward_kinematics(&robot.model, &mut data, &plant.state().q);
            let lowest = robot.legs.iter().fold(f64::INFINITY, |m, leg| {
                let foot = foot_pose(&data, leg).trans.z - leg.foot_radius;
                leg.bodies
                    .iter()
                    .map(|&b| data.x_world[b].trans.z)
                    .fold(m.min(foot), f64::min)
            });
            landing = landing.min(lowest);
            if k >= 1500 {
                resting = resting.min(lowest);
            }
        }
    }
    println!(
        "on its side: the lowest joint or foot at {landing:.4} m landing, {resting:.4} m at rest"
    );
    assert!(
        resting > -0.005,
        "at rest, a leg lies {resting} m in the ground"
    );
    assert!(
        plant.body_on_ground(),
        "lying on its side, no body meets the ground"
    );
    assert!(
        landing > -0.03,
        "landing, a leg went {landing} m into the ground"
    );
}

#[test]
fn torque_limits_and_nan() {
    let robot = default_robot();
    let mut plant = Plant::new(&robot, PlantSettings::default()).unwrap();
    plant.reset(&standing_q(&robot, 2.0), &[0.0; 18]).unwrap();
    let mut tau = [0.0; 12];
    tau[1] = 1000.0;
    tau[2] = -1000.0;
    let r = plant.step(&tau);
    assert_eq!(r.clamped_torques, 2);
    let lim = plant.effort_limits();
    assert_eq!(lim[1], robot.model.bodies[2].limits.effort);
    assert_eq!(plant.applied_torques()[1], lim[1]);
    assert_eq!(plant.applied_torques()[2], -lim[2]);

    // The clamped step moves like the model driven at the limit.
    let mut plant2 = Plant::new(&robot, PlantSettings::default()).unwrap();
    plant2.reset(&standing_q(&robot, 2.0), &[0.0; 18]).unwrap();
    let mut at_limit = [0.0; 12];
    at_limit[1] = lim[1];
    at_limit[2] = -lim[2];
    plant2.step(&at_limit);
    assert_eq!(plant.state(), plant2.state());

    // NaN and infinite torques: no panic, applied as zero, counted, state finite.
    let mut bad = [0.0; 12];
    bad[0] = f64::NAN;
    bad[5] = f64::INFINITY;
    bad[9] = f64::NEG_INFINITY;
    let mut finite = true;
    for _ in 0..200 {
        let r = plant.step(&bad);
        assert_eq!(r.non_finite_torques, 3);
        finite &= r.state_finite;
    }
    assert!(finite && plant.state().is_finite());
    assert_eq!(plant.non_finite_torque_count(), 600);
    assert_eq!(plant.applied_torques()[0], 0.0);
    // All-NaN torques on a standing robot.
    let mut plant = settled(&robot, PlantSettings::default());
    for _ in 0..300 {
        plant.step(&[f64::NAN; 12]);
    }
    assert!(plant.state().is_finite());
}

#[test]
fn lateral_push_moves_the_base() {
    let robot = default_robot();
    let mut plant = settled(&robot, PlantSettings::default());
    let y0 = plant.state().q[1];
    plant.push(Vector3::new(0.0, 100.0, 0.0), 0.2).unwrap();
    let mut friction_y = 0.0;
    for k in 0..1000 {
        let s = plant.state();
        plant.step(&pd(&s.q, &s.u));
        if (100..200).contains(&k) {
            friction_y += plant.foot_forces().iter().map(|f| f.y).sum::<f64>() / 100.0;
        }
    }
    let s = plant.state();
    let dy = s.q[1] - y0;
    println!("push: lateral displacement {dy:.4} m, mean friction y during push {friction_y:.1} N");
    assert!(dy > 1e-3, "lateral displacement {dy}");
    assert!(s.is_finite());
    assert!(s.q[2] > 0.3, "the robot fell: height {}", s.q[2]);
    // Friction on the feet opposes the push.
    assert!(friction_y < 0.0);
}

#[test]
fn deterministic() {
    let robot = default_robot();
    let settings = PlantSettings {
        noise: NoiseSettings {
            encoder_position_std: 1e-3,
            gyro_std: 1e-2,
            ..NoiseSettings::default()
        },
        ..PlantSettings::default()
    };
    let run = || {
        let mut plant = Plant::new(&robot, settings).unwrap();
        plant
            .reset(
                &standing_q(
                    &robot,
                    robot.standing_height(&DEFAULT_STANDING_JOINTS) + 0.05,
                ),
                &[0.0; 18],
            )
            .unwrap();
        plant.push(Vector3::new(30.0, -20.0, 0.0), 0.3).unwrap();
        let mut readings = Vec::new();
        for _ in 0..1000 {
            let s = plant.sensors();
            let mut q = [0.0; 19];
            let mut u = [0.0; 18];
            q[7..].copy_from_slice(&s.joint_positions);
            u[6..].copy_from_slice(&s.joint_velocities);
            plant.step(&pd(&q, &u));
            readings.push(s.imu_angular_velocity);
        }
        (plant.state(), readings, *plant.foot_forces())
    };
    let a = run();
    let b = run();
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
    assert_eq!(a.2, b.2);
}

#[test]
fn imu_at_rest() {
    let robot = default_robot();
    let mut plant = settled(&robot, PlantSettings::default());
    let mut acc = Vector3::zeros();
    let mut gyro = Vector3::zeros();
    let n = 200;
    for _ in 0..n {
        let s = plant.state();
        plant.step(&pd(&s.q, &s.u));
        let r = plant.sensors();
        acc += Vector3::from(r.imu_linear_acceleration) / n as f64;
        gyro += Vector3::from(r.imu_angular_velocity) / n as f64;
    }
    println!("imu at rest: accel {acc:?}, gyro {gyro:?}");
    assert!((acc.z - 9.81).abs() < 0.05, "accel {acc:?}");
    assert!(acc.xy().norm() < 0.1, "accel {acc:?}");
    assert!(gyro.norm() < 1e-2, "gyro {gyro:?}");
    // Right after a reset the IMU reads gravity exactly (zero acceleration memory).
    let mut plant = Plant::new(&robot, PlantSettings::default()).unwrap();
    plant.reset(&standing_q(&robot, 2.0), &[0.0; 18]).unwrap();
    let r = plant.sensors();
    assert!((r.imu_linear_acceleration[2] - 9.81).abs() < 1e-12);
    // In free fall the accelerometer reads zero.
    plant.step(&[0.0; 12]);
    plant.step(&[0.0; 12]);
    let r = plant.sensors();
    assert!(Vector3::from(r.imu_linear_acceleration).norm() < 1e-6);
    assert_eq!(r.foot_contacts, [false; 4]);
}

#[test]
fn encoder_noise_statistics() {
    let robot = default_robot();
    let std = 0.01;
    let settings = PlantSettings {
        noise: NoiseSettings {
            encoder_position_std: std,
            gyro_std: 0.02,
            seed: 42,
            ..NoiseSettings::default()
        },
        ..PlantSettings::default()
    };
    let mut plant = Plant::new(&robot, settings).unwrap();
    plant.reset(&standing_q(&robot, 2.0), &[0.0; 18]).unwrap();
    let truth = plant.state();
    // 500 readings x 12 joints = 6000 samples: the sample std is within 5 %
    // of the true one with overwhelming probability (its relative spread is
    // 1/sqrt(2 n) = 0.9 %), and the seed makes the outcome fixed anyway.
    let (mut sum, mut sum2, mut n) = (0.0, 0.0, 0.0);
    let (mut g2, mut gn) = (0.0, 0.0);
    for _ in 0..500 {
        let r = plant.sensors();
        for j in 0..12 {
            let e = r.joint_positions[j] - truth.q[7 + j];
            sum += e;
            sum2 += e * e;
            n += 1.0;
            // Velocities are noise-free in this configuration.
            assert_eq!(r.joint_velocities[j], truth.u[6 + j]);
        }
        for k in 0..3 {
            let e = r.imu_angular_velocity[k] - truth.u[3 + k];
            g2 += e * e;
            gn += 1.0;
        }
    }
    let mean = sum / n;
    let sd = (sum2 / n - mean * mean).sqrt();
    println!("encoder noise: mean {mean:.2e}, std {sd:.5} (configured {std})");
    assert!(mean.abs() < 4.0 * std / n.sqrt());
    assert!((sd - std).abs() < 0.05 * std);
    let gsd = (g2 / gn).sqrt();
    assert!((gsd - 0.02).abs() < 0.1 * 0.02, "gyro std {gsd}");
    // Reset reseeds: the same readings again.
    plant.reset(&truth.q, &truth.u).unwrap();
    let a = plant.sensors();
    plant.reset(&truth.q, &truth.u).unwrap();
    let b = plant.sensors();
    assert_eq!(a, b);
}

#[test]
fn bad_input_is_an_error() {
    let robot = default_robot();
    let bad_dt = PlantSettings {
        dt: f64::NAN,
        ..PlantSettings::default()
    };
    assert!(matches!(
        Plant::new(&robot, bad_dt),
        Err(SimError::Settings(_))
    ));
    let bad_noise = PlantSettings {
        noise: NoiseSettings {
            accel_std: -1.0,
            ..NoiseSettings::default()
        },
        ..PlantSettings::default()
    };
    assert!(Plant::new(&robot, bad_noise).is_err());
    let mut plant = Plant::new(&robot, PlantSettings::default()).unwrap();
    let q = standing_q(&robot, 1.0);
    assert!(matches!(
        plant.reset(&q[..18], &[0.0; 18]),
        Err(SimError::State(_))
    ));
    assert!(plant.reset(&q, &[0.0; 17]).is_err());
    let mut qn = q.clone();
    qn[9] = f64::NAN;
    assert!(plant.reset(&qn, &[0.0; 18]).is_err());
    let mut qz = q.clone();
    qz[3..7].fill(0.0);
    assert!(plant.reset(&qz, &[0.0; 18]).is_err());
    let mut u = [0.0; 18];
    u[4] = f64::INFINITY;
    assert!(plant.reset(&q, &u).is_err());
    let mut fast = [0.0; 18];
    fast[7] = 1e4;
    assert!(plant.reset(&q, &fast).is_err());
    let mut far = q.clone();
    far[0] = 1e7;
    assert!(plant.reset(&far, &[0.0; 18]).is_err());
    assert!(plant.push(Vector3::new(f64::NAN, 0.0, 0.0), 1.0).is_err());
    assert!(plant
        .push(Vector3::new(1.0, 0.0, 0.0), f64::INFINITY)
        .is_err());
    // A failed reset leaves a usable plant.
    plant.reset(&q, &[0.0; 18]).unwrap();
    let r = plant.step(&[0.0; 12]);
    assert!(r.state_finite && !plant.diverged());
    assert!(plant.state().is_finite());
    // Massless bodies cannot be simulated.
    let mut light = robot.clone();
    light.model.bodies[3].inertia.m = 0.0;
    assert!(matches!(
        Plant::new(&light, PlantSettings::default()),
        Err(SimError::Model(_))
    ));
}
