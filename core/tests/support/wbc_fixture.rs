//! The whole-body controller's references that its tests and benchmarks
//! ask of it (included with `#[path]`).
#![allow(dead_code)]

use nalgebra::{Matrix3, Vector3};
use quadcore::control::MotionReference;
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::model::Quadruped;
use quadcore::plan::motion::PlanStart;
use quadcore::plan::swing::SwingPoint;

/// The default robot standing on its stance: the robot, the start of a
/// plan there and its configuration `q`.
pub fn standing_robot() -> (Quadruped, PlanStart, [f64; 19]) {
    let robot = default_robot();
    let start = PlanStart::standing(&robot, &DEFAULT_STANDING_JOINTS);
    let q = robot.standing_configuration(&DEFAULT_STANDING_JOINTS, 0.0);
    (robot, start, q)
}

/// Standing still where `start` stands: the CoM at rest, the base level,
/// every foot on the ground where it stands.
pub fn standing_reference(start: &PlanStart) -> MotionReference {
    MotionReference {
        com_position: start.com.p,
        com_velocity: Vector3::zeros(),
        com_acceleration: Vector3::zeros(),
        base_orientation: Matrix3::identity(),
        base_angular_velocity: Vector3::zeros(),
        base_angular_acceleration: Vector3::zeros(),
        feet: lifted_feet(start, 0.0, Vector3::zeros()),
        contacts: [true; 4],
    }
}

/// Every foot `lift` above where `start` stands, moving at `velocity`
/// (what a foot in swing is asked; a foot in stance ignores it).
pub fn lifted_feet(start: &PlanStart, lift: f64, velocity: Vector3<f64>) -> [SwingPoint; 4] {
    std::array::from_fn(|k| SwingPoint {
        p: start.feet[k] + Vector3::new(0.0, 0.0, lift),
        v: velocity,
        a: Vector3::zeros(),
    })
}
