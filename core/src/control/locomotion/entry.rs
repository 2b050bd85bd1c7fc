//! The start of a walk: for the point-mass loop's gaits whose base tilts,
//! a lean on four feet to the plan's extreme tilt before the gait clock
//! starts there (see [`super::LocomotionSettings::entry_lean_duration`]).

use super::{JointCommand, Locomotion, LocomotionError, Measurement};
use crate::plan::motion::{oscillating_axes, VelocityCommand};

/// The start of a walk (see [`super::LocomotionSettings::entry_lean_duration`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Entry {
    /// Decided at the first walking tick (it knows the command).
    Pending,
    /// Leaning on four feet from `start` to `end` to the tilt `target`.
    Lean {
        start: f64,
        end: f64,
        target: nalgebra::Vector2<f64>,
    },
    Done,
}

impl Locomotion {
    /// The entry lean of a walk (see [`super::LocomotionSettings::entry_lean_duration`]):
    /// the tick's command while leaning, `None` once walking.
    pub(super) fn entry_tick(
        &mut self,
        m: &Measurement,
        command: &VelocityCommand,
    ) -> Option<Result<JointCommand, LocomotionError>> {
        // The tick that decides the entry solves a plan: reported as a re-plan.
        let mut planned = false;
        if self.entry == Entry::Pending {
            self.entry = Entry::Done;
            let duration = self.settings.entry_lean_duration;
            let lean = !self.settings.track_body_plan && duration.is_finite() && duration > 0.0;
            if lean && oscillating_axes(&self.gait)[0] {
                let phase = self.phase(m.time);
                let job = self.plan_job(m, command);
                planned = true;
                let extreme = job
                    .solve(&self.robot)
                    .ok()
                    .and_then(|plan| plan.tilt.extreme(self.gait.cycle));
                if let Some((t, angle)) = extreme {
                    let end = m.time + duration;
                    self.gait_start = end - (phase * self.gait.cycle + t);
                    let target = angle * self.settings.entry_lean_scale;
                    self.entry = Entry::Lean {
                        start: m.time,
                        end,
                        target,
                    };
                }
            }
        }
        let Entry::Lean { start, end, target } = self.entry else {
            return None;
        };
        if m.time >= end {
            self.entry = Entry::Done;
            self.plan = None;
            self.command.forget_track();
            return None;
        }
        // Quintic blend from level, at rest at both ends.
        let d = end - start;
        let s = ((m.time - start) / d).clamp(0.0, 1.0);
        let blend = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        let blend_rate = 30.0 * s * s * (1.0 - s) * (1.0 - s) / d;
        let out = self.four_feet_tick(m, &(target * blend), &(target * blend_rate));
        self.last.replanned = planned;
        Some(out)
    }
}
