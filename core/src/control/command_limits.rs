//! The one set of velocity-command limits. The loop clamps every command to
//! it, and every front end reads it from here: the page's sliders (through
//! wasm), the bridge's keys and JSON lines, the gamepad, and the range
//! checks of `quadctl plan`, `sim` and `bridge`.

use crate::plan::motion::VelocityCommand;

/// Largest command magnitude per axis of the yaw frame.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct CommandLimits {
    /// Forward and backward speed (m/s).
    pub forward: f64,
    /// Sideways speed (m/s).
    pub lateral: f64,
    /// Yaw rate (rad/s).
    pub yaw_rate: f64,
}

impl CommandLimits {
    /// What the controller is built and measured for: the agreement cases
    /// command up to 1.2 m/s forward, 0.5 m/s sideways and 1 rad/s of turn;
    /// the trot walks 1.2 m/s; beyond 1.5 m/s no preset keeps up.
    pub const DEFAULT: CommandLimits = CommandLimits {
        forward: 1.5,
        lateral: 0.5,
        yaw_rate: 1.0,
    };

    /// The limits as `[forward, lateral, yaw rate]`, the order of the
    /// command's axes (`vx`, `vy`, `wz`).
    pub const fn as_array(&self) -> [f64; 3] {
        [self.forward, self.lateral, self.yaw_rate]
    }

    /// The command with each axis clamped to its limit. A non-finite axis
    /// is left as it is, for the loop's own non-finite handling to refuse;
    /// a non-finite or negative limit leaves its axis unlimited.
    pub fn clamp(&self, command: &VelocityCommand) -> VelocityCommand {
        let c = |x: f64, limit: f64| {
            if x.is_finite() && limit.is_finite() && limit >= 0.0 {
                x.clamp(-limit, limit)
            } else {
                x
            }
        };
        VelocityCommand {
            v: nalgebra::Vector2::new(c(command.v.x, self.forward), c(command.v.y, self.lateral)),
            omega_z: c(command.omega_z, self.yaw_rate),
        }
    }

    /// Whether each axis of `[vx, vy, wz]` is within its limit, and if not,
    /// the first axis that is not (0, 1 or 2).
    pub fn first_outside(&self, v: [f64; 3]) -> Option<usize> {
        let limits = self.as_array();
        (0..3).find(|&i| v[i].is_nan() || v[i].abs() > limits[i])
    }
}

impl Default for CommandLimits {
    fn default() -> Self {
        Self::DEFAULT
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn clamps_each_axis_and_leaves_nan_to_the_loop() {
        let l = CommandLimits::DEFAULT;
        let c = l.clamp(&VelocityCommand {
            v: Vector2::new(3.0, -0.7),
            omega_z: 0.4,
        });
        assert_eq!(c.v, Vector2::new(l.forward, -l.lateral));
        assert_eq!(c.omega_z, 0.4);
        let nan = l.clamp(&VelocityCommand {
            v: Vector2::new(f64::NAN, 0.0),
            omega_z: 0.0,
        });
        assert!(nan.v.x.is_nan());
        assert_eq!(l.first_outside([0.0, 0.0, 0.0]), None);
        assert_eq!(l.first_outside([0.0, 0.6, 0.0]), Some(1));
        assert_eq!(l.first_outside([0.0, 0.0, f64::NAN]), Some(2));
    }
}
