//! The embedded default robot: an ANYmal-C-class quadruped (about 50 kg)
//! written for this project from published figures, primitive geometry only.

use super::quadruped::Quadruped;

/// URDF text of the default robot.
pub const DEFAULT_ROBOT_URDF: &str = include_str!("default_robot.urdf");

/// Nominal standing joint angles of the default robot, canonical order:
/// knees bent inward ("X" stance), feet roughly below the hips.
pub const DEFAULT_STANDING_JOINTS: [f64; 12] = [
    0.0, 0.6, -1.2, // LF
    0.0, 0.6, -1.2, // RF
    0.0, -0.6, 1.2, // LH
    0.0, -0.6, 1.2, // RH
];

/// The default robot, parsed and identified.
pub fn default_robot() -> Quadruped {
    Quadruped::from_urdf_str(DEFAULT_ROBOT_URDF).expect("the embedded default robot is valid")
}
