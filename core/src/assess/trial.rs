//! One closed-loop trial: does the robot walk this gait at this command?
//! Answered the way `quadctl sim` runs the loop (planner, whole-body
//! controller and the rapier plant, ground truth fed back), so that a trial
//! and a `quadctl sim` run of the same gait and command are the same motion.
//!
//! "Walks" is judged on what the plant did, never on what the planner said:
//! no loop error, no fall, and the velocity reached at the end of the walk
//! matches the command on every axis, the axes commanded zero included (a
//! robot asked to go straight that drifts sideways at 0.2 m/s does not walk
//! the command).

use nalgebra::Vector2;
use serde::Serialize;

use crate::control::{ClosedLoop, LocomotionSettings};
use crate::gait::Gait;
use crate::model::Quadruped;
use crate::plan::motion::VelocityCommand;

/// How long a trial stands and walks, and how closely it must track.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrialSettings {
    /// Standing at zero command before walking (s), as `quadctl sim --stand`.
    pub stand_s: f64,
    /// Walking at the command (s).
    pub walk_s: f64,
    /// The last part of the walk over which the velocity reached is averaged
    /// (s): the start accelerates and may settle over a few cycles.
    pub measured_s: f64,
    /// Control rate (Hz); the plant steps at its own 1 kHz.
    pub control_rate: f64,
    /// Per axis the reached velocity may miss the command by
    /// `relative_tolerance * |command| + absolute_tolerance`.
    pub relative_tolerance: f64,
    /// m/s on the planar axes, rad/s on the yaw rate.
    pub absolute_tolerance: f64,
    /// The loop tracks the body plan (`LocomotionSettings::track_body_plan`).
    pub track_body_plan: bool,
}

impl Default for TrialSettings {
    fn default() -> Self {
        Self {
            stand_s: 1.0,
            walk_s: 20.0,
            measured_s: 10.0,
            track_body_plan: LocomotionSettings::TRACKS_BODY_PLAN,
            control_rate: 400.0,
            relative_tolerance: 0.1,
            absolute_tolerance: 0.05,
        }
    }
}

/// What a trial found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialOutcome {
    /// No loop error, no fall, every axis of the command reached.
    pub walks: bool,
    /// Simulated time (from the start of the trial, standing included) at
    /// which [`ClosedLoop::fallen`] first held; the trial stopped there.
    pub fell_at: Option<f64>,
    /// Mean velocity over the measured window: forward and lateral (m/s) in
    /// the heading frame, yaw rate (rad/s). Where the trial stopped before
    /// the window, the mean since walking began (zeros if it never walked).
    pub reached: [f64; 3],
    /// The first axis (0 forward, 1 lateral, 2 yaw) that `reached` misses
    /// by more than the tolerance.
    pub untracked: Option<usize>,
    /// The loop's error (a failed plan, a failed controller, a diverged
    /// plant) or the set-up's; the trial stopped there.
    pub error: Option<String>,
}

pub use crate::math::heading_yaw;

/// The world-frame yaw rate from the base-frame angular velocity `omega`:
/// the z row of the base rotation times `omega`.
pub fn world_yaw_rate(q: &[f64], omega: [f64; 3]) -> f64 {
    let (w, x, y, z) = (q[3], q[4], q[5], q[6]);
    2.0 * (x * z - w * y) * omega[0]
        + 2.0 * (y * z + w * x) * omega[1]
        + (1.0 - 2.0 * (x * x + y * y)) * omega[2]
}

/// The first axis on which `reached` misses `command` by more than
/// `relative_tolerance * |command axis| + absolute_tolerance`.
pub fn untracked_axis(
    reached: [f64; 3],
    command: [f64; 3],
    settings: &TrialSettings,
) -> Option<usize> {
    (0..3).find(|&i| {
        let allowed = settings.relative_tolerance * command[i].abs() + settings.absolute_tolerance;
        // A NaN misses too.
        let error = (reached[i] - command[i]).abs();
        error.is_nan() || error > allowed
    })
}

fn failed(error: String) -> TrialOutcome {
    TrialOutcome {
        walks: false,
        fell_at: None,
        reached: [0.0; 3],
        untracked: None,
        error: Some(error),
    }
}

/// Stands `robot` on `joints` (lifted 5 mm, as `quadctl sim`), then walks
/// `gait` at `command` (forward, lateral m/s, yaw rate rad/s in the heading
/// frame) for `settings.walk_s`, stopping at a fall or a loop error.
/// Deterministic: the same arguments give the same outcome on every run.
pub fn closed_loop_trial(
    robot: &Quadruped,
    joints: &[f64; 12],
    gait: &Gait,
    command: [f64; 3],
    settings: &TrialSettings,
) -> TrialOutcome {
    let s = settings;
    let valid = s.stand_s.is_finite()
        && s.stand_s >= 0.0
        && s.walk_s.is_finite()
        && s.walk_s > 0.0
        && s.measured_s > 0.0
        && s.measured_s <= s.walk_s
        && s.control_rate.is_finite()
        && s.control_rate > 0.0;
    if !valid {
        return failed(format!("invalid trial settings: {s:?}"));
    }
    if command.iter().any(|x| !x.is_finite()) {
        return failed(format!("the command is not finite: {command:?}"));
    }
    let mut sim = match ClosedLoop::standing(robot, joints, gait.clone(), 1.0 / s.control_rate) {
        Ok(sim) => sim,
        Err(e) => return failed(e),
    };
    if !s.track_body_plan {
        sim.control.settings = super::loop_settings(robot, joints, false);
    }
    let velocity = VelocityCommand {
        v: Vector2::new(command[0], command[1]),
        omega_z: command[2],
    };
    let walk_from = s.stand_s;
    let end = walk_from + s.walk_s;
    let measure_from = end - s.measured_s;
    let (mut walking, mut fell_at, mut error) = (false, None, None);
    // Standing still until the walk starts, then the trial's command.
    let mut cmd = VelocityCommand::default();
    // Sums over the measured window and over the whole walk.
    let (mut window, mut window_n) = ([0.0; 3], 0usize);
    let (mut whole, mut whole_n) = ([0.0; 3], 0usize);
    while sim.plant.time() < end - 1e-9 {
        if !walking && sim.plant.time() >= walk_from - 1e-9 {
            let m = sim.measurement();
            sim.control.walk(&m);
            walking = true;
            cmd = velocity;
        }
        let mut sample = None;
        let r = sim.run_one_tick(&cmd, |_, tick| {
            let o = tick.base_orientation;
            let q = [0.0, 0.0, 0.0, o[0], o[1], o[2], o[3]];
            let (sy, cy) = heading_yaw(&q).sin_cos();
            let [vx, vy, _] = tick.base_linear_velocity;
            sample = Some((
                tick.time,
                [
                    cy * vx + sy * vy,
                    -sy * vx + cy * vy,
                    world_yaw_rate(&q, tick.base_angular_velocity),
                ],
            ));
        });
        if let Err(e) = r {
            error = Some(e.to_string());
            break;
        }
        if sim.fallen() {
            fell_at = Some(sim.plant.time());
            break;
        }
        if let (true, Some((t, v))) = (walking, sample) {
            for i in 0..3 {
                whole[i] += v[i];
            }
            whole_n += 1;
            if t >= measure_from - 1e-9 {
                for i in 0..3 {
                    window[i] += v[i];
                }
                window_n += 1;
            }
        }
    }
    let reached = if window_n > 0 {
        window.map(|x| x / window_n as f64)
    } else if whole_n > 0 {
        whole.map(|x| x / whole_n as f64)
    } else {
        [0.0; 3]
    };
    let untracked = untracked_axis(reached, command, s);
    TrialOutcome {
        walks: error.is_none() && fell_at.is_none() && window_n > 0 && untracked.is_none(),
        fell_at,
        reached,
        untracked,
        error,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The quaternion (w, x, y, z) of yaw `a` after roll `r` (intrinsic z then x).
    fn q_of(yaw: f64, roll: f64) -> [f64; 7] {
        let (sz, cz) = (0.5 * yaw).sin_cos();
        let (sx, cx) = (0.5 * roll).sin_cos();
        // q = qz * qx
        [0.0, 0.0, 0.0, cz * cx, cz * sx, sz * sx, sz * cx]
    }

    #[test]
    fn the_heading_is_the_yaw_of_the_x_axis_under_roll() {
        for yaw in [-3.0, -1.0, 0.0, 0.4, 2.5] {
            for roll in [0.0, 0.3, -0.6] {
                let q = q_of(yaw, roll);
                let h = heading_yaw(&q);
                assert!((h - yaw).abs() < 1e-12, "yaw {yaw} roll {roll}: {h}");
                // A level base's yaw rate is its body z rate; rolled, a body
                // z rate shows in the world's z scaled by cos(roll).
                let w = world_yaw_rate(&q, [0.0, 0.0, 1.0]);
                assert!((w - roll.cos()).abs() < 1e-12, "{w}");
            }
        }
    }

    #[test]
    fn every_axis_must_track_the_zero_ones_too() {
        let s = TrialSettings::default();
        assert_eq!(untracked_axis([0.5, 0.0, 0.0], [0.5, 0.0, 0.0], &s), None);
        // 0.1 * 0.5 + 0.05 = 0.1 allowed forward.
        assert_eq!(untracked_axis([0.41, 0.0, 0.0], [0.5, 0.0, 0.0], &s), None);
        assert_eq!(
            untracked_axis([0.39, 0.0, 0.0], [0.5, 0.0, 0.0], &s),
            Some(0)
        );
        assert_eq!(
            untracked_axis([0.5, 0.2, 0.0], [0.5, 0.0, 0.0], &s),
            Some(1)
        );
        assert_eq!(
            untracked_axis([0.5, 0.0, -0.06], [0.5, 0.0, 0.0], &s),
            Some(2)
        );
        assert_eq!(
            untracked_axis([f64::NAN, 0.0, 0.0], [0.5, 0.0, 0.0], &s),
            Some(0)
        );
    }

    #[test]
    fn bad_settings_are_an_error_not_a_walk() {
        let robot = crate::model::default_robot::default_robot();
        let gait = Gait::preset(crate::gait::GaitPreset::Trot);
        let j = crate::model::default_robot::DEFAULT_STANDING_JOINTS;
        let s = TrialSettings {
            measured_s: 30.0,
            ..TrialSettings::default()
        };
        let o = closed_loop_trial(&robot, &j, &gait, [0.5, 0.0, 0.0], &s);
        assert!(!o.walks && o.error.is_some(), "{o:?}");
        let o = closed_loop_trial(
            &robot,
            &j,
            &gait,
            [f64::NAN, 0.0, 0.0],
            &TrialSettings::default(),
        );
        assert!(!o.walks && o.error.is_some(), "{o:?}");
    }
}
