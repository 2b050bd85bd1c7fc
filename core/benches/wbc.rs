//! Whole-body controller tick (all levels) on the default robot for every
//! contact count: standing on four feet, three (one swing foot), trotting on two
//! with two swing feet, one, and flight. JSON lines, median and p99 in
//! microseconds (core/tests/no_alloc.rs checks that a tick allocates nothing).

use std::time::Instant;

use nalgebra::{Matrix3, Vector3};
use quadcore::control::{MotionReference, WbcSettings, WholeBodyController};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::plan::motion::PlanStart;
use quadcore::plan::swing::SwingPoint;

fn main() {
    let robot = default_robot();
    let start = PlanStart::standing(&robot, &DEFAULT_STANDING_JOINTS);
    let mut q = vec![0.0; 19];
    q[2] = start.base_position.z;
    q[3] = 1.0;
    q[7..].copy_from_slice(&DEFAULT_STANDING_JOINTS);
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
            com_acceleration: Vector3::zeros(),
            base_orientation: Matrix3::identity(),
            base_angular_velocity: Vector3::zeros(),
            base_angular_acceleration: Vector3::zeros(),
            feet: std::array::from_fn(|k| SwingPoint {
                p: start.feet[k] + Vector3::new(0.0, 0.0, 0.05),
                v: Vector3::new(0.5, 0.0, 0.2),
                a: Vector3::zeros(),
            }),
            contacts,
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
}
