//! The speed check: whether the robot walks a gait at a commanded velocity in
//! the closed loop, answered by running the page's own simulation (a
//! [`Designer`] without a view) for a few seconds at that command. The page
//! runs one trial per speed in a Web Worker, so that the view goes on, and
//! hands each trial to a [`SpeedCheck`], which says what it found: the
//! verdicts, their thresholds and their words are decided here, the page
//! only shows them.

use quadcore::gait::Gait;
use quadcore::model::Quadruped;
use serde::{Deserialize, Serialize};

use crate::designer::{yaw_of, Designer, STAND_BEFORE_WALK};

/// Seconds of walking a trial may ask for.
pub const MAX_WALK_S: f64 = 20.0;
/// The share of the walk, at its end, over which the speed reached is measured
/// (the start accelerates).
const MEASURED_SHARE: f64 = 0.5;

/// What one trial found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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

/// The speeds a check tries along its axis are this far apart, from this up.
pub const CHECK_STEP: f64 = 0.25;
/// Seconds each trial of a check walks.
pub const CHECK_WALK_S: f64 = 4.0;
/// The most trials one check runs.
const MAX_TRIALS: usize = 12;
/// Plans letting the ZMP this far out of the support (m) are said.
const SLACK_SAID: f64 = 0.005;
/// A joint at its torque limit this share of the time is said.
const TORQUE_SHARE_SAID: f64 = 0.01;

/// The axis of the command a check goes along.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CheckAxis {
    Forward,
    Lateral,
    Yaw,
}

impl CheckAxis {
    /// `forward`, `lateral` or `yaw`, as the page's select names them.
    pub fn from_name(name: &str) -> Result<CheckAxis, String> {
        match name {
            "forward" => Ok(CheckAxis::Forward),
            "lateral" => Ok(CheckAxis::Lateral),
            "yaw" => Ok(CheckAxis::Yaw),
            _ => Err(format!(
                "a speed check goes forward, lateral or yaw, not '{name}'"
            )),
        }
    }

    /// Its index in a command (forward, lateral, yaw rate).
    pub fn index(self) -> usize {
        self as usize
    }

    pub fn unit(self) -> &'static str {
        match self {
            CheckAxis::Yaw => "rad/s",
            _ => "m/s",
        }
    }

    /// Which way along it the check goes, in words.
    pub fn words(self) -> &'static str {
        match self {
            CheckAxis::Forward => "forward",
            CheckAxis::Lateral => "to the left",
            CheckAxis::Yaw => "turning left",
        }
    }
}

/// How a trial went, for its colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// It walked.
    Good,
    /// It stayed up, but did not reach the speed.
    Warn,
    /// It fell, hit the ground with something but a foot, or the loop stopped.
    Bad,
}

/// One trial, said.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialLine {
    pub level: Level,
    pub text: String,
}

/// A check as the page shows it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CheckReport {
    pub running: bool,
    /// While running, how far it is; then the summary (empty before any trial).
    pub head: String,
    /// What the speeds checked come to, once the check is over (empty before).
    pub summary: String,
    /// One line per trial, slowest first.
    pub lines: Vec<TrialLine>,
}

/// A speed check: the speeds tried, the trials as they come, and what they say.
#[derive(Clone, Debug)]
pub struct SpeedCheck {
    axis: CheckAxis,
    gait_name: String,
    commands: Vec<[f64; 3]>,
    trials: Vec<SpeedTrial>,
    running: bool,
}

impl SpeedCheck {
    /// A check of the gait `gait_name` along `axis`, at [`CHECK_STEP`] up to
    /// `max` (m/s or rad/s), the other two axes at `base` (the command set).
    pub fn new(
        axis: CheckAxis,
        max: f64,
        base: [f64; 3],
        gait_name: &str,
    ) -> Result<SpeedCheck, String> {
        let most = CHECK_STEP * MAX_TRIALS as f64;
        if !(max.is_finite() && (CHECK_STEP - 1e-9..=most + 1e-9).contains(&max)) {
            return Err(format!(
                "a speed check goes up to {CHECK_STEP} to {most} {}, not {max}",
                axis.unit()
            ));
        }
        if base.iter().any(|x| !x.is_finite()) {
            return Err(format!("the command {base:?} is not finite"));
        }
        let k = axis.index();
        let commands = (1..=MAX_TRIALS)
            .map(|i| CHECK_STEP * i as f64)
            .take_while(|v| *v <= max + 1e-9)
            .map(|v| {
                let mut c = base;
                c[k] = v;
                c
            })
            .collect();
        Ok(SpeedCheck {
            axis,
            gait_name: gait_name.to_string(),
            commands,
            trials: Vec::new(),
            running: true,
        })
    }

    pub fn axis(&self) -> CheckAxis {
        self.axis
    }

    /// The commands to try, in order.
    pub fn commands(&self) -> &[[f64; 3]] {
        &self.commands
    }

    pub fn trials(&self) -> &[SpeedTrial] {
        &self.trials
    }

    pub fn running(&self) -> bool {
        self.running
    }

    /// A trial's result, as it comes.
    pub fn record(&mut self, trial: SpeedTrial) {
        self.trials.push(trial);
    }

    /// The check is over (done, stopped or failed): its summary is said.
    pub fn finish(&mut self) {
        self.running = false;
    }

    /// Forgets the trials (they were of a gait or robot no longer designed).
    pub fn discard(&mut self) {
        self.trials.clear();
        self.running = false;
    }

    /// The trials, slowest along the axis first.
    fn sorted(&self) -> Vec<&SpeedTrial> {
        let k = self.axis.index();
        let mut v: Vec<&SpeedTrial> = self.trials.iter().collect();
        v.sort_by(|a, b| a.command[k].total_cmp(&b.command[k]));
        v
    }

    /// What the check says now.
    pub fn report(&self) -> CheckReport {
        let (k, unit, words) = (self.axis.index(), self.axis.unit(), self.axis.words());
        let sorted = self.sorted();
        // The fastest speed up to which every speed walked.
        let up_to = sorted
            .iter()
            .take_while(|t| t.walks)
            .last()
            .map(|t| t.command[k]);
        let summary = match (self.running, sorted.last(), up_to) {
            (true, _, _) | (_, None, _) => String::new(),
            (false, Some(_), None) => "Walks none of the speeds checked.".into(),
            (false, Some(last), Some(v)) if v == last.command[k] => {
                format!("Walks every speed checked, up to {v:.2} {unit} {words}.")
            }
            (false, Some(_), Some(v)) => format!("Walks up to {v:.2} {unit} {words}."),
        };
        let head = if self.running {
            format!(
                "Checking {} {words}: {} of {} speeds…",
                self.gait_name,
                sorted.len(),
                self.commands.len()
            )
        } else {
            summary.clone()
        };
        CheckReport {
            running: self.running,
            head,
            summary,
            lines: sorted.iter().map(|t| trial_line(t, self.axis)).collect(),
        }
    }
}

/// What one trial says, along `axis`.
pub fn trial_line(t: &SpeedTrial, axis: CheckAxis) -> TrialLine {
    let (k, unit) = (axis.index(), axis.unit());
    let v = format!("{:.2} {unit}", t.command[k]);
    let bad = |text: String| TrialLine {
        level: Level::Bad,
        text,
    };
    if let Some(e) = &t.error {
        return bad(format!("{v}: the simulation stopped: {e}"));
    }
    if t.fell_at.is_some() {
        return bad(format!("{v}: falls after {:.1} s", t.walked_s));
    }
    if let Some(at) = t.body_contact_at {
        return bad(format!(
            "{v}: a knee or the body hits the ground {:.1} s into the walk",
            at - t.walk_start
        ));
    }
    let mut notes = Vec::new();
    if t.max_plan_slack >= SLACK_SAID {
        notes.push(format!(
            "its plans let the ZMP out of the support by up to {:.0} mm",
            1000.0 * t.max_plan_slack
        ));
    }
    if t.torque_limited_share >= TORQUE_SHARE_SAID {
        notes.push(format!(
            "a joint at its torque limit {:.0} % of the time",
            100.0 * t.torque_limited_share
        ));
    }
    if let Some(e) = &t.plan_error {
        notes.push(format!(
            "its planner refused a horizon ({e}) and it followed its last plan"
        ));
    }
    let notes = if notes.is_empty() {
        String::new()
    } else {
        format!(" — {}", notes.join("; "))
    };
    if t.walks {
        return TrialLine {
            level: Level::Good,
            text: format!("{v}: walks, reaching {:.2} {unit}{notes}", t.reached[k]),
        };
    }
    let off = match t.untracked {
        Some(0) => format!("goes {:.2} m/s forward", t.reached[0]),
        Some(1) => format!("goes {:.2} m/s sideways", t.reached[1]),
        Some(_) => format!("turns at {:.2} rad/s", t.reached[2]),
        None => "its speed could not be measured".into(),
    };
    TrialLine {
        level: Level::Warn,
        text: format!("{v}: stays up but {off}{notes}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadcore::gait::GaitPreset;
    use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};

    fn trial(gait: GaitPreset, command: [f64; 3], walk_s: f64) -> SpeedTrial {
        trial_of(Gait::preset(gait), command, walk_s)
    }

    fn trial_of(gait: Gait, command: [f64; 3], walk_s: f64) -> SpeedTrial {
        let name = format!("{} over {} s", gait.name, gait.cycle);
        let t = speed_trial(
            default_robot(),
            Some(DEFAULT_STANDING_JOINTS),
            gait,
            command,
            walk_s,
        )
        .expect("trial");
        println!("{name} at {command:?}: {t:?}");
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
        // Slowed to a 1.2 s cycle and asked for 1.2 m/s, the trot drives its
        // knees to their limit (the page's status names them then): its
        // stride is beyond the legs' reach.
        let mut slow_cycle = Gait::preset(GaitPreset::Trot);
        slow_cycle.cycle = 1.2;
        let fast = trial_of(slow_cycle, [1.2, 0.0, 0.0], 3.0);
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

    /// A trial that walked at `v` along the axis `k` as commanded.
    fn walked(k: usize, v: f64) -> SpeedTrial {
        let mut command = [0.0; 3];
        command[k] = v;
        SpeedTrial {
            robot: "r".into(),
            command,
            walk_start: STAND_BEFORE_WALK,
            walked_s: CHECK_WALK_S,
            reached: command,
            fell_at: None,
            error: None,
            max_plan_slack: 0.0,
            plan_error: None,
            body_contact_at: None,
            torque_limited_share: 0.0,
            untracked: None,
            walks: true,
        }
    }

    #[test]
    fn a_check_tries_its_speeds_along_its_axis_the_others_as_commanded() {
        let c = SpeedCheck::new(CheckAxis::Yaw, 1.0, [0.2, -0.1, 0.7], "trot").unwrap();
        assert_eq!(
            c.commands(),
            [0.25, 0.5, 0.75, 1.0].map(|w| [0.2, -0.1, w]).as_slice()
        );
        let c = SpeedCheck::new(CheckAxis::Forward, 0.5, [0.0; 3], "trot").unwrap();
        assert_eq!(c.commands(), [[0.25, 0.0, 0.0], [0.5, 0.0, 0.0]].as_slice());
        for max in [0.1, f64::NAN, 1e9] {
            assert!(SpeedCheck::new(CheckAxis::Forward, max, [0.0; 3], "trot").is_err());
        }
        assert!(SpeedCheck::new(CheckAxis::Lateral, 1.0, [f64::NAN, 0.0, 0.0], "t").is_err());
        assert!(CheckAxis::from_name("sideways").is_err());
        assert_eq!(CheckAxis::from_name("lateral"), Ok(CheckAxis::Lateral));
    }

    #[test]
    fn the_summary_is_the_speed_up_to_which_every_speed_walked() {
        let mut c = SpeedCheck::new(CheckAxis::Forward, 1.0, [0.0; 3], "trot").unwrap();
        assert_eq!(c.report().head, "Checking trot forward: 0 of 4 speeds…");
        // Out of order, as a worker might finish them.
        c.record(walked(0, 0.5));
        c.record(walked(0, 0.25));
        let r = c.report();
        assert!(r.running && r.summary.is_empty());
        assert_eq!(r.head, "Checking trot forward: 2 of 4 speeds…");
        assert_eq!(r.lines[0].text, "0.25 m/s: walks, reaching 0.25 m/s");
        c.finish();
        assert_eq!(
            c.report().summary,
            "Walks every speed checked, up to 0.50 m/s forward."
        );
        let mut fell = walked(0, 0.75);
        (fell.walks, fell.fell_at, fell.walked_s) = (false, Some(2.0), 1.5);
        c.record(fell);
        c.record(walked(0, 1.0));
        let r = c.report();
        assert_eq!(r.summary, "Walks up to 0.50 m/s forward.");
        assert_eq!(r.head, r.summary);
        assert_eq!(
            r.lines[2],
            TrialLine {
                level: Level::Bad,
                text: "0.75 m/s: falls after 1.5 s".into()
            }
        );
        let mut none = SpeedCheck::new(CheckAxis::Lateral, 0.5, [0.0; 3], "pace").unwrap();
        let mut slow = walked(1, 0.25);
        (slow.walks, slow.untracked, slow.reached[1]) = (false, Some(1), 0.1);
        none.record(slow);
        none.finish();
        let r = none.report();
        assert_eq!(r.summary, "Walks none of the speeds checked.");
        assert_eq!(
            r.lines[0],
            TrialLine {
                level: Level::Warn,
                text: "0.25 m/s: stays up but goes 0.10 m/s sideways".into()
            }
        );
        none.discard();
        assert!(none.report().lines.is_empty() && none.report().summary.is_empty());
    }

    #[test]
    fn what_a_trial_says_past_its_thresholds() {
        let axis = CheckAxis::Yaw;
        let line = |t: &SpeedTrial| trial_line(t, axis).text;
        let mut t = walked(2, 0.5);
        t.max_plan_slack = 0.0049;
        t.torque_limited_share = 0.0099;
        assert_eq!(line(&t), "0.50 rad/s: walks, reaching 0.50 rad/s");
        t.max_plan_slack = 0.012;
        t.torque_limited_share = 0.2;
        t.plan_error = Some("no QP solution".into());
        assert_eq!(
            line(&t),
            "0.50 rad/s: walks, reaching 0.50 rad/s — its plans let the ZMP out of the \
             support by up to 12 mm; a joint at its torque limit 20 % of the time; its \
             planner refused a horizon (no QP solution) and it followed its last plan"
        );
        let mut hit = walked(2, 0.5);
        (hit.walks, hit.body_contact_at) = (false, Some(STAND_BEFORE_WALK + 1.26));
        assert_eq!(
            trial_line(&hit, axis),
            TrialLine {
                level: Level::Bad,
                text: "0.50 rad/s: a knee or the body hits the ground 1.3 s into the walk".into()
            }
        );
        // The loop's error says more than the fall it caused.
        hit.error = Some("the plant blew up".into());
        hit.fell_at = Some(1.0);
        assert_eq!(
            line(&hit),
            "0.50 rad/s: the simulation stopped: the plant blew up"
        );
        let mut off = walked(2, 0.5);
        (off.walks, off.untracked, off.reached[0]) = (false, Some(0), 0.2);
        assert_eq!(line(&off), "0.50 rad/s: stays up but goes 0.20 m/s forward");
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
