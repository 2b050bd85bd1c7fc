//! The speed check: whether the robot walks a gait at a commanded velocity in
//! the closed loop, answered by running the page's own simulation (a
//! [`Designer`] without a view) for a few seconds at that command. The page
//! runs one trial per speed in a Web Worker, so that the view goes on.

use quadcore::gait::Gait;
use quadcore::model::Quadruped;
use serde::Serialize;

use crate::designer::{yaw_of, Designer, STAND_BEFORE_WALK};

/// Seconds of walking a trial may ask for.
pub const MAX_WALK_S: f64 = 20.0;
/// The share of the walk, at its end, over which the speed reached is measured
/// (the start accelerates).
const MEASURED_SHARE: f64 = 0.5;

/// What one trial found.
#[derive(Clone, Debug, Serialize)]
pub struct SpeedTrial {
    /// The robot's name (the URDF's).
    pub robot: String,
    /// The command tried: forward, lateral (m/s), yaw rate (rad/s).
    pub command: [f64; 3],
    /// Simulated time at which the walk began (it stands before).
    pub walk_start: f64,
    /// Seconds walked (less than asked when the trial stopped on a fall).
    pub walked_s: f64,
    /// Mean velocity over the last half of the walk, in the robot's heading
    /// frame: forward, lateral (m/s), yaw rate (rad/s).
    pub reached: [f64; 3],
    /// Simulated time of the fall (the page's rule), if it fell.
    pub fell_at: Option<f64>,
    /// The loop stopped on an error.
    pub error: Option<String>,
    /// Largest distance the tracked plans let the ZMP leave its support over
    /// the last half of the walk (m).
    pub max_plan_slack: f64,
    /// The first re-plan that failed, if one did (the robot follows its last
    /// plan then, as the page's status says).
    pub plan_error: Option<String>,
    /// Simulated time at which something but a foot (a knee, the base) first
    /// touched the ground, if it did.
    pub body_contact_at: Option<f64>,
    /// The share of the ticks of the walk's last half at which a joint was at
    /// its torque limit (as the page's status counts it): the legs could give
    /// no more.
    pub torque_limited_share: f64,
    /// The first axis of the command (0 forward, 1 lateral, 2 yaw) whose
    /// speed reached is off: by more than 25 % of the command or 0.05 m/s
    /// (0.1 rad/s for the yaw rate).
    pub untracked: Option<usize>,
    /// Whether it walked: on its feet alone, no fall, no error, every axis
    /// of the command reached.
    pub walks: bool,
}

/// The least error [`SpeedTrial::untracked`] allows per axis.
const TRACKING_FLOOR: [f64; 3] = [0.05, 0.05, 0.1];

/// Stands `robot` (on `own_stance`, see [`Designer::new`]) with `gait`, then
/// walks it at `command` for `walk_s` seconds, stopping at a fall.
pub fn speed_trial(
    robot: Quadruped,
    own_stance: Option<[f64; 12]>,
    gait: Gait,
    command: [f64; 3],
    walk_s: f64,
) -> Result<SpeedTrial, String> {
    if !(walk_s.is_finite() && walk_s > 0.0 && walk_s <= MAX_WALK_S) {
        return Err(format!(
            "a speed trial walks for (0, {MAX_WALK_S}] s, not {walk_s}"
        ));
    }
    if command.iter().any(|x| !x.is_finite()) {
        return Err(format!(
            "a speed trial's command is not finite: {command:?}"
        ));
    }
    let name = robot.model.name.clone();
    let mut d = Designer::new(robot, own_stance, gait)?;
    d.set_command(command[0], command[1], command[2]);
    // The command as the designer holds it (clamped to its limits).
    let command = [d.command.v.x, d.command.v.y, d.command.omega_z];
    let start = STAND_BEFORE_WALK;
    let end = start + walk_s;
    let measure_from = end - MEASURED_SHARE * walk_s;
    let clock = || 0.0;
    let (mut sum, mut samples) = ([0.0; 3], 0usize);
    let (mut max_slack, mut plan_error, mut fell_at) = (0.0f64, None, None);
    let (mut limited_ticks, mut body_contact_at) = (0usize, None);
    while d.time() < end - 1e-9 {
        if !d.tick(&clock) {
            break;
        }
        let t = d.time();
        if t < start {
            continue;
        }
        let plant = &d.sim.plant;
        if body_contact_at.is_none() && plant.body_on_ground() {
            body_contact_at = Some(t);
        }
        let last = &d.sim.control.last;
        if plan_error.is_none() {
            plan_error.clone_from(&last.plan_error);
        }
        // The designer stops commanding at the fall (the page's rule).
        if !d.sim.commanding() {
            fell_at = Some(t);
            break;
        }
        if t < measure_from {
            continue;
        }
        // Past the start (the lean into the walk, the acceleration): what
        // the gait does at this speed.
        max_slack = max_slack.max(last.plan_slack);
        limited_ticks += usize::from(d.at_torque_limit());
        let s = plant.state();
        let u = &s.u;
        let (sy, cy) = yaw_of(&s.q).sin_cos();
        // The base's angular velocity is in its own frame: its z is the
        // yaw rate where the base is level, as it is walking.
        sum[0] += cy * u[0] + sy * u[1];
        sum[1] += -sy * u[0] + cy * u[1];
        sum[2] += u[5];
        samples += 1;
    }
    let error = d.state().sim_error;
    let reached = sum.map(|x| x / samples.max(1) as f64);
    let walked_s = (d.time() - start).max(0.0);
    let untracked = (0..3).find(|&i| {
        (reached[i] - command[i]).abs() > (0.25 * command[i].abs()).max(TRACKING_FLOOR[i])
    });
    let walks = fell_at.is_none()
        && error.is_none()
        && body_contact_at.is_none()
        && samples > 0
        && untracked.is_none();
    Ok(SpeedTrial {
        robot: name,
        command,
        walk_start: start,
        walked_s,
        reached,
        fell_at,
        error,
        max_plan_slack: max_slack,
        plan_error,
        body_contact_at,
        torque_limited_share: limited_ticks as f64 / samples.max(1) as f64,
        untracked,
        walks,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadcore::gait::GaitPreset;
    use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};

    fn trial(gait: GaitPreset, command: [f64; 3], walk_s: f64) -> SpeedTrial {
        let t = speed_trial(
            default_robot(),
            Some(DEFAULT_STANDING_JOINTS),
            Gait::preset(gait),
            command,
            walk_s,
        )
        .expect("trial");
        println!("{gait:?} at {command:?}: {t:?}");
        t
    }

    #[test]
    fn a_trot_walks_at_its_command_and_stands_at_zero() {
        let t = trial(GaitPreset::Trot, [0.5, 0.0, 0.0], 3.0);
        assert!(t.walks && t.fell_at.is_none(), "{t:?}");
        assert!((t.reached[0] - 0.5).abs() < 0.1, "{t:?}");
        assert!((t.walked_s - 3.0).abs() < 0.01, "{t:?}");
        assert!(
            t.torque_limited_share < 0.01 && t.body_contact_at.is_none() && t.plan_error.is_none(),
            "{t:?}"
        );
        // Asked for 1.2 m/s, the trot drives its knees to their limit (the
        // page's status names them then).
        let fast = trial(GaitPreset::Trot, [1.2, 0.0, 0.0], 3.0);
        assert!(fast.torque_limited_share > 0.05, "{fast:?}");
        let still = trial(GaitPreset::Trot, [0.0, 0.0, 0.0], 2.0);
        assert!(still.walks && still.reached[0].abs() < 0.05, "{still:?}");
        let turn = trial(GaitPreset::Trot, [0.0, 0.0, 0.5], 3.0);
        assert!(
            turn.walks && (turn.reached[2] - 0.5).abs() < 0.125,
            "{turn:?}"
        );
    }

    /// A command beyond what the gait can do is reported as not walked: the
    /// robot falls or does not reach the speed.
    #[test]
    fn a_speed_out_of_reach_is_not_walked() {
        let t = trial(GaitPreset::StaticWalk, [1.5, 0.0, 0.0], 3.0);
        assert!(!t.walks, "{t:?}");
        assert!(
            t.fell_at.is_some() || t.reached[0] < 0.75 * 1.5,
            "says it failed without a reason: {t:?}"
        );
    }

    #[test]
    fn bad_trials_are_refused() {
        let robot = default_robot;
        let gait = || Gait::preset(GaitPreset::Trot);
        for walk_s in [0.0, -1.0, f64::NAN, 1e9] {
            assert!(speed_trial(robot(), None, gait(), [0.5, 0.0, 0.0], walk_s).is_err());
        }
        assert!(speed_trial(robot(), None, gait(), [f64::NAN, 0.0, 0.0], 1.0).is_err());
    }
}
