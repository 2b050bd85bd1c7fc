//! What the planner's tests and benchmarks plan from (included with
//! `#[path]`).
#![allow(dead_code)]

use nalgebra::Vector2;
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::model::Quadruped;
use quadcore::plan::motion::{PlanStart, PlannerSettings, VelocityCommand};

/// The default robot on its stance, the start of a plan from standing
/// there, and the planner's settings for it.
pub fn default_planning() -> (Quadruped, PlanStart, PlannerSettings) {
    let robot = default_robot();
    let start = PlanStart::standing(&robot, &DEFAULT_STANDING_JOINTS);
    let settings = PlannerSettings::for_robot(&robot, &DEFAULT_STANDING_JOINTS);
    (robot, start, settings)
}

/// `vx` forward and `vy` sideways (m/s), turning at `wz` (rad/s).
pub fn command(vx: f64, vy: f64, wz: f64) -> VelocityCommand {
    VelocityCommand {
        v: Vector2::new(vx, vy),
        omega_z: wz,
    }
}
