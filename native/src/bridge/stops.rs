//! The stop rules' bounds and the reasons the link monitor stops with,
//! described with the values and bounds they crossed.

use quadcore::protocol::{status, StopReason, NUM_JOINTS};

use super::cli::Args;
use crate::stop::Stop;

/// The bounds the monitor holds each joint to: the URDF's position limits
/// widened by `margin` (a drive at its stop reads a little past it); joints
/// without limits are not checked.
pub fn joint_bounds(robot: &quadcore::model::Quadruped, margin: f64) -> [(f32, f32); NUM_JOINTS] {
    std::array::from_fn(|j| match robot.model.bodies.get(j + 1) {
        Some(b) if b.limits.lower.is_finite() && b.limits.upper.is_finite() => (
            (b.limits.lower - margin) as f32,
            (b.limits.upper + margin) as f32,
        ),
        _ => (f32::NEG_INFINITY, f32::INFINITY),
    })
}

/// The base tilt from vertical (rad) of an IMU orientation (w, x, y, z), as
/// the link monitor measures it.
pub fn tilt_of(quat: &[f32; 4]) -> f32 {
    let [w, x, y, z] = *quat;
    let n = w * w + x * x + y * y + z * z;
    (1.0 - 2.0 * (x * x + y * y) / n).clamp(-1.0, 1.0).acos()
}

/// The monitor's stop reason, with its values and the bound it crossed, at
/// `time` (s from the first tick).
pub fn describe(
    r: &StopReason,
    a: &Args,
    tick_us: u64,
    joints: &[String],
    bounds: &[(f32, f32); NUM_JOINTS],
    time: f64,
) -> Stop {
    let at = format!("at {time:.3} s");
    match r {
        StopReason::StateTimeout { age_us } => {
            let ms = *age_us as f64 / 1000.0;
            let limit_ms = (a.max_missed as u64 * tick_us) as f64 / 1000.0;
            Stop::crossed(
                "state_timeout",
                ms,
                limit_ms,
                "ms",
                time,
                format!(
                    "{at}: no State from the robot for {} ticks ({ms:.1} ms; limit {} ticks): link lost",
                    age_us / tick_us,
                    a.max_missed
                ),
            )
        }
        StopReason::ErrorRate { bad, window } => Stop::crossed(
            "error_rate",
            *bad as f64 / (*window).max(1) as f64,
            a.max_error_rate as f64,
            "",
            time,
            format!(
                "{at}: CRC/frame error rate too high: {bad} of the last {window} frames from the robot rejected (limit {:.1} %)",
                a.max_error_rate * 100.0
            ),
        ),
        StopReason::JointLimit { joint, q } => {
            let j = *joint as usize;
            let (lo, hi) = bounds.get(j).copied().unwrap_or((f32::NAN, f32::NAN));
            let bound = if *q < lo { lo } else { hi };
            Stop::crossed(
                "joint_limit",
                *q as f64,
                bound as f64,
                "rad",
                time,
                format!(
                    "{at}: joint {j} ({}) at {q:.3} rad is outside its bounds [{lo:.3}, {hi:.3}] rad (URDF limits +- {:.3})",
                    joints.get(j).map(String::as_str).unwrap_or("?"),
                    a.joint_margin
                ),
            )
        }
        StopReason::Tilt { tilt_rad } => Stop::crossed(
            "tilt",
            *tilt_rad as f64,
            a.max_tilt as f64,
            "rad",
            time,
            format!(
                "{at}: base tilt {:.1} deg exceeds the bound {:.1} deg (--max-tilt)",
                tilt_rad.to_degrees(),
                a.max_tilt.to_degrees()
            ),
        ),
        StopReason::NonFiniteState => Stop::plain(
            "non_finite_state",
            time,
            format!("{at}: the robot sent a non-finite State"),
        ),
        StopReason::SessionLost { session } => Stop::plain(
            "session_lost",
            time,
            format!(
                "{at}: the robot's session is now {session:#010x}, not this bridge's: another PC took the robot over"
            ),
        ),
        StopReason::RobotStatus { status } => Stop::plain(
            "robot_status",
            time,
            format!(
                "{at}: the robot left Enabled or reports ESTOP/FAULT (status 0x{status:04x}{})",
                if status & status::WATCHDOG_TRIPPED != 0 {
                    ", its watchdog tripped"
                } else {
                    ""
                }
            ),
        ),
    }
}
