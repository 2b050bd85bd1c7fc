//! Whole-body controller tick (all levels) on the default robot for every
//! contact count: standing on four feet, three (one swing foot), trotting on two
//! with two swing feet, one, and flight. JSON lines, median and p99 in
//! microseconds (core/tests/no_alloc.rs checks that a tick allocates nothing).
//! Then the full control tick (`Locomotion::step`: contact logic, swings, WBC)
//! in the plant, trotting at 0.5 m/s, plain ticks and re-plan ticks apart.

use std::time::Instant;

use nalgebra::Vector2;
use nalgebra::Vector3;
use quadcore::control::{
    Locomotion, LocomotionSettings, Measurement, MotionReference, WbcSettings, WholeBodyController,
};
use quadcore::gait::{Gait, GaitPreset};
use quadcore::model::default_robot::DEFAULT_STANDING_JOINTS;
use quadcore::plan::motion::VelocityCommand;
use quadcore::sim::{Plant, PlantSettings};

#[path = "../tests/support/wbc_fixture.rs"]
mod wbc_fixture;
use wbc_fixture::{lifted_feet, standing_reference};

fn main() {
    let (robot, start, q) = wbc_fixture::standing_robot();
    let mut u = vec![0.0; 18];
    u[0] = 0.3;
    u[5] = 0.1;
    let mut wbc = WholeBodyController::new(&robot, WbcSettings::default());
    for (name, contacts) in [
        ("stand_4_contacts", [true; 4]),
        ("walk_3_contacts", [false, true, true, true]),
        ("trot_2_contacts", [true, false, false, true]),
        ("single_1_contact", [false, false, false, true]),
        ("flight_0_contacts", [false; 4]),
    ] {
        let reference = MotionReference {
            com_position: start.com.p + Vector3::new(0.01, 0.0, 0.0),
            com_velocity: Vector3::new(0.3, 0.0, 0.0),
            feet: lifted_feet(&start, 0.05, Vector3::new(0.5, 0.0, 0.2)),
            contacts,
            ..standing_reference(&start)
        };
        for _ in 0..200 {
            wbc.compute(&robot, &q, &u, &reference).expect("controls");
        }
        let mut t = Vec::with_capacity(2000);
        for _ in 0..2000 {
            let s = Instant::now();
            let out = wbc.compute(&robot, &q, &u, &reference).expect("controls");
            t.push(s.elapsed().as_secs_f64() * 1e6);
            std::hint::black_box(out);
        }
        t.sort_by(f64::total_cmp);
        println!(
            "{{\"case\":\"{name}\",\"median_us\":{:.2},\"p99_us\":{:.2}}}",
            t[t.len() / 2],
            t[(t.len() - 1) * 99 / 100]
        );
    }
    control_tick(&robot);
}

fn percentiles(mut t: Vec<f64>) -> (f64, f64, usize) {
    t.sort_by(f64::total_cmp);
    if t.is_empty() {
        return (0.0, 0.0, 0);
    }
    (t[t.len() / 2], t[(t.len() - 1) * 99 / 100], t.len())
}

/// The full control tick in the closed loop: 1 s standing, 6 s trotting.
fn control_tick(robot: &quadcore::model::Quadruped) {
    let mut plant = Plant::new(robot, PlantSettings::default()).expect("plant");
    let q = robot.standing_configuration(&DEFAULT_STANDING_JOINTS, 0.005);
    plant.reset(&q, &[0.0; 18]).expect("reset");
    let mut loco = Locomotion::new(
        robot.clone(),
        Gait::preset(GaitPreset::Trot),
        LocomotionSettings::for_robot(robot, &DEFAULT_STANDING_JOINTS),
    );
    let cmd = VelocityCommand {
        v: Vector2::new(0.5, 0.0),
        omega_z: 0.0,
    };
    let (mut plain, mut replan) = (Vec::with_capacity(4000), Vec::with_capacity(400));
    let mut tau = [0.0; 12];
    let mut next_tick = 0.0;
    let mut walking = false;
    while plant.time() < 7.0 {
        if plant.time() >= next_tick - 1e-9 {
            next_tick += 0.0025;
            let s = plant.state();
            let m = Measurement {
                time: s.time,
                q: s.q,
                u: s.u,
                contacts: plant.sensors().foot_contacts,
            };
            if !walking && s.time >= 1.0 {
                loco.walk(&m);
                walking = true;
            }
            let v = if walking {
                cmd
            } else {
                VelocityCommand::default()
            };
            let t0 = Instant::now();
            let c = loco.step(&m, &v).expect("tick");
            let us = t0.elapsed().as_secs_f64() * 1e6;
            if walking {
                if loco.last.replanned {
                    replan.push(us);
                } else {
                    plain.push(us);
                }
            }
            tau = c.tau;
        }
        plant.step(&tau);
    }
    for (name, t) in [
        ("control_tick_plain", plain),
        ("control_tick_replan", replan),
    ] {
        let (median, p99, n) = percentiles(t);
        println!(
            "{{\"case\":\"{name}\",\"median_us\":{median:.2},\"p99_us\":{p99:.2},\"ticks\":{n}}}"
        );
    }
}
