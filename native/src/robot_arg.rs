//! Loading the robot named on the command line.

use quadcore::model::default_robot::DEFAULT_ROBOT_URDF;
use quadcore::model::Quadruped;

/// `default` or a URDF path -> the identified quadruped and whether it is the default.
pub fn load_robot(arg: &str) -> Result<(Quadruped, bool), String> {
    if arg == "default" {
        return Quadruped::from_urdf_str(DEFAULT_ROBOT_URDF)
            .map(|q| (q, true))
            .map_err(|e| e.to_string());
    }
    let text =
        std::fs::read_to_string(arg).map_err(|e| format!("cannot read robot file '{arg}': {e}"))?;
    Quadruped::from_urdf_str(&text)
        .map(|q| (q, false))
        .map_err(|e| format!("{arg}: {e}"))
}

/// The standing joint angles every command starts from: the default robot's
/// own stance, else the generic bent-knee pose ([`Quadruped::standing_joints`]).
pub fn standing_joints(robot: &Quadruped, is_default: bool) -> [f64; 12] {
    robot.standing_joints(
        is_default.then_some(quadcore::model::default_robot::DEFAULT_STANDING_JOINTS),
    )
}

/// The URDF text of the robot named on the command line (for logs, whose
/// viewers draw the robot from it).
pub fn robot_urdf(arg: &str) -> Result<String, String> {
    if arg == "default" {
        return Ok(DEFAULT_ROBOT_URDF.to_string());
    }
    std::fs::read_to_string(arg).map_err(|e| format!("cannot read robot file '{arg}': {e}"))
}
