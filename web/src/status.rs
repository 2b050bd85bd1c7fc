//! The status panel's words: what the simulation is doing and how fast, what
//! the planner and the joints are up to, the plan's verdict and what went
//! wrong. Decided here, from the designer's state, with their thresholds; the
//! page only shows the lines.

use quadcore::plan::verdict::ReasonKind;
use serde::{Deserialize, Serialize};

use crate::designer::DesignerState;

/// The status says the browser cannot keep up once the simulation has run
/// slower than asked for this long (ms): the first frames after a load or a
/// reset (shaders compiling, the model building) are slow on every machine.
pub const SLOW_AFTER_MS: f64 = 2000.0;
/// Below this share of the speed asked for, the simulation is behind.
const BEHIND_SHARE: f64 = 0.95;
/// ZMP slack (mm) from which the plan's slack is said as a warning, and from
/// which as bad (the gait is hard to balance).
const SLACK_WARN_MM: f64 = 0.5;
const SLACK_BAD_MM: f64 = 10.0;
/// From this many joints at their torque limit at once, it is bad.
const LIMITED_BAD: usize = 4;

/// How a line is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Tone {
    Plain,
    Warn,
    Bad,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Line {
    pub tone: Tone,
    pub text: String,
}

fn line(tone: Tone, text: String) -> Line {
    Line { tone, text }
}

/// What the status needs of a plan verdict (the worker's `plan_verdict`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct VerdictSeen {
    pub feasible: bool,
    pub reasons: Vec<ReasonSeen>,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct ReasonSeen {
    pub kind: ReasonKind,
    pub message: String,
}

/// A reason's kind in the status's words.
fn kind_words(k: ReasonKind) -> &'static str {
    match k {
        ReasonKind::Unilateral => "the feet would pull",
        ReasonKind::Friction => "friction",
        ReasonKind::Support => "support",
        ReasonKind::Torque => "joint torque",
        ReasonKind::Reach => "reach",
        ReasonKind::Landing => "landing",
        ReasonKind::Timing => "timing",
    }
}

/// What the view reports beside the state: frames per second, the fraction
/// of full resolution drawn, and whether that is the automatic choice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewFacts {
    pub fps: f64,
    pub render_scale: f32,
    pub auto_resolution: bool,
}

/// The status, and what it remembers between refreshes.
#[derive(Clone, Debug, Default)]
pub struct Status {
    /// Since when (ms) the simulation has run slower than asked.
    behind_since: Option<f64>,
    /// The last verdict the worker gave, or its error.
    verdict: Option<Result<VerdictSeen, String>>,
}

impl Status {
    /// The worker's answer: a verdict, or why there is none.
    pub fn set_verdict(&mut self, verdict: Option<Result<VerdictSeen, String>>) {
        self.verdict = verdict;
    }

    /// The plan verdict's line; `judging`: a change is waiting to be judged
    /// or being judged. None before anything was asked.
    pub fn verdict_line(&self, judging: bool) -> Option<Line> {
        let v = match &self.verdict {
            Some(Err(e)) => {
                return Some(line(Tone::Warn, format!("Plan verdict: not judged ({e})")));
            }
            None if judging => return Some(line(Tone::Plain, "Plan verdict: judging…".into())),
            None => return None,
            Some(Ok(v)) => v,
        };
        let stale = if judging {
            " (judging the change…)"
        } else {
            ""
        };
        if v.feasible {
            return Some(line(
                Tone::Plain,
                format!("Plan verdict: feasible — the plan obeys its physics{stale}"),
            ));
        }
        let mut kinds: Vec<&str> = Vec::new();
        for r in &v.reasons {
            let w = kind_words(r.kind);
            if !kinds.contains(&w) {
                kinds.push(w);
            }
        }
        let first = v.reasons.first().map(|r| r.message.as_str()).unwrap_or("");
        Some(line(
            Tone::Bad,
            format!(
                "Plan verdict: infeasible ({}): {first} — marked on the timeline{stale}",
                kinds.join(", ")
            ),
        ))
    }

    /// The status of state `s` at wall time `now_ms`, the view as `view`
    /// says, the verdict judging (see [`Self::verdict_line`]) or not.
    pub fn lines(
        &mut self,
        s: &DesignerState,
        view: ViewFacts,
        judging: bool,
        now_ms: f64,
    ) -> Vec<Line> {
        let mut out = Vec::new();
        let walking = s.mode == "walk";
        let mut head = match s.mode.as_str() {
            "walk" => format!("Walking ({})", s.gait_name),
            "stand" => "Standing".into(),
            "stand_up" => "Standing up".into(),
            "damping" => "Drives damping".into(),
            "stopped" => "Stopped".into(),
            other => other.into(),
        };
        if s.paused {
            head.push_str(", paused");
        }
        out.push(line(
            Tone::Plain,
            format!("{head} · sim time {:.2} s", s.time),
        ));
        let rtf = s.real_time_factor;
        let behind = !s.paused && s.mode != "damping" && rtf < BEHIND_SHARE * s.speed;
        if !behind {
            self.behind_since = None;
        } else if self.behind_since.is_none() {
            self.behind_since = Some(now_ms);
        }
        let slow = behind
            && self
                .behind_since
                .is_some_and(|t| now_ms - t >= SLOW_AFTER_MS);
        let slow_motion = if s.speed < 1.0 {
            format!(" (slow motion {}×)", s.speed)
        } else {
            String::new()
        };
        let resolution = if view.render_scale >= 1.0 {
            String::new()
        } else {
            format!(
                " · {} % resolution{}",
                (100.0 * view.render_scale).round(),
                if view.auto_resolution { " (auto)" } else { "" }
            )
        };
        out.push(line(
            if slow { Tone::Warn } else { Tone::Plain },
            format!(
                "Real-time factor {rtf:.2}×{slow_motion}{} · {:.0} fps{resolution}",
                if slow {
                    " — this browser cannot simulate in real time"
                } else {
                    ""
                },
                view.fps
            ),
        ));
        match (s.plan_solve_ms, s.plan_tick_ms) {
            (Some(solve), Some(tick)) if s.mode != "damping" => out.push(line(
                Tone::Plain,
                format!(
                    "Planner ≈ {solve:.1} ms per plan (re-plan tick {tick:.1} ms, plain tick {:.2} ms)",
                    s.tick_ms
                ),
            )),
            _ if walking => out.push(line(Tone::Plain, "Planner: no plan yet".into())),
            _ => {}
        }
        if walking {
            out.push(slack_line(1000.0 * s.plan_slack));
        }
        let limited = &s.torque_limited_joints;
        if walking && !limited.is_empty() {
            out.push(line(
                if limited.len() >= LIMITED_BAD {
                    Tone::Bad
                } else {
                    Tone::Warn
                },
                format!(
                    "At the torque limit: {} — the legs cannot push harder; slower, or a quicker cycle, asks less",
                    limited.join(", ")
                ),
            ));
        }
        if let Some(v) = self.verdict_line(judging) {
            out.push(v);
        }
        if let Some(e) = &s.plan_error {
            out.push(line(
                Tone::Bad,
                format!("This gait is infeasible: {e}. The robot keeps following its last feasible plan."),
            ));
        }
        if let Some(e) = &s.sim_error {
            out.push(line(
                Tone::Bad,
                format!("The simulation stopped: {e}. Press Reset."),
            ));
        }
        if s.body_on_ground && !s.fallen && walking {
            out.push(line(
                Tone::Warn,
                "A knee or the body touches the ground: the legs fold too far, or a landing is too hard".into(),
            ));
        }
        if s.fallen {
            out.push(line(
                Tone::Bad,
                format!(
                    "The robot has fallen (base below {:.2} m, or tilted over {:.1} rad){}. Press Reset.",
                    s.fall_height,
                    s.fall_tilt,
                    if s.mode == "damping" {
                        ": the drives damp, as on the robot when the bridge stops"
                    } else {
                        ""
                    }
                ),
            ));
        }
        out
    }
}

/// How far the plan let the ZMP out of its support (mm), said.
fn slack_line(mm: f64) -> Line {
    if mm < SLACK_WARN_MM {
        let used = if mm > 1e-3 {
            "under half a millimetre"
        } else {
            "none"
        };
        return line(
            Tone::Plain,
            format!("Slack used: {used}, the plan keeps the ZMP inside its support polygons"),
        );
    }
    if mm < SLACK_BAD_MM {
        return line(
            Tone::Warn,
            format!("Slack used: the plan had to let the ZMP leave its support polygon by up to {mm:.1} mm"),
        );
    }
    line(
        Tone::Bad,
        format!(
            "Slack used: the plan had to let the ZMP leave its support polygon by up to {:.1} cm — the gait is hard to balance at this speed",
            mm / 10.0
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const VIEW: ViewFacts = ViewFacts {
        fps: 59.6,
        render_scale: 1.0,
        auto_resolution: true,
    };

    fn walking() -> DesignerState {
        DesignerState {
            time: 12.3456,
            mode: "walk".into(),
            gait_name: "trot".into(),
            speed: 1.0,
            real_time_factor: 1.0,
            plan_solve_ms: Some(1.234),
            plan_tick_ms: Some(1.5),
            tick_ms: 0.25,
            fall_height: 0.2,
            fall_tilt: 1.2,
            ..DesignerState::default()
        }
    }

    fn texts(lines: &[Line]) -> Vec<&str> {
        lines.iter().map(|l| l.text.as_str()).collect()
    }

    #[test]
    fn a_walk_is_said_with_its_timings_and_slack() {
        let mut st = Status::default();
        let lines = st.lines(&walking(), VIEW, false, 0.0);
        assert_eq!(
            texts(&lines),
            [
                "Walking (trot) · sim time 12.35 s",
                "Real-time factor 1.00× · 60 fps",
                "Planner ≈ 1.2 ms per plan (re-plan tick 1.5 ms, plain tick 0.25 ms)",
                "Slack used: none, the plan keeps the ZMP inside its support polygons",
            ]
        );
        assert!(lines.iter().all(|l| l.tone == Tone::Plain));
        let mut s = walking();
        (s.plan_solve_ms, s.paused, s.speed) = (None, true, 0.25);
        let lines = st.lines(
            &s,
            ViewFacts {
                render_scale: 0.5,
                ..VIEW
            },
            false,
            0.0,
        );
        assert_eq!(lines[0].text, "Walking (trot), paused · sim time 12.35 s");
        assert_eq!(
            lines[1].text,
            "Real-time factor 1.00× (slow motion 0.25×) · 60 fps · 50 % resolution (auto)"
        );
        assert_eq!(lines[2].text, "Planner: no plan yet");
    }

    #[test]
    fn slack_and_torque_limits_past_their_thresholds() {
        assert_eq!(
            slack_line(0.0004).text,
            "Slack used: none, the plan keeps the ZMP inside its support polygons"
        );
        assert!(slack_line(0.2).text.contains("under half a millimetre"));
        let warn = slack_line(0.5);
        assert_eq!(
            (warn.tone, warn.text.ends_with("by up to 0.5 mm")),
            (Tone::Warn, true)
        );
        let bad = slack_line(12.0);
        assert_eq!(bad.tone, Tone::Bad);
        assert!(
            bad.text
                .contains("by up to 1.2 cm — the gait is hard to balance"),
            "{}",
            bad.text
        );
        let mut st = Status::default();
        let mut s = walking();
        s.torque_limited_joints = vec!["LF_KFE".into(), "RH_KFE".into(), "LH_HFE".into()];
        let said = |st: &mut Status, s: &DesignerState| {
            st.lines(s, VIEW, false, 0.0)
                .into_iter()
                .find(|l| l.text.starts_with("At the torque limit"))
        };
        let l = said(&mut st, &s).expect("said");
        assert_eq!(l.tone, Tone::Warn);
        assert!(l
            .text
            .starts_with("At the torque limit: LF_KFE, RH_KFE, LH_HFE — "));
        s.torque_limited_joints.push("RF_KFE".into());
        assert_eq!(said(&mut st, &s).expect("said").tone, Tone::Bad);
        // Standing, the limits are not the gait's.
        s.mode = "stand".into();
        assert!(said(&mut st, &s).is_none());
    }

    #[test]
    fn lagging_is_said_only_once_it_has_lasted() {
        let mut st = Status::default();
        let mut s = walking();
        s.real_time_factor = 0.5;
        let warned = |st: &mut Status, s: &DesignerState, t: f64| {
            st.lines(s, VIEW, false, t)[1].tone == Tone::Warn
        };
        assert!(!warned(&mut st, &s, 1000.0));
        assert!(!warned(&mut st, &s, 2999.0));
        assert!(warned(&mut st, &s, 3000.0));
        assert!(st.lines(&s, VIEW, false, 3000.0)[1]
            .text
            .contains("this browser cannot simulate in real time"));
        // Caught up, the clock starts again.
        s.real_time_factor = 0.99;
        assert!(!warned(&mut st, &s, 3100.0));
        s.real_time_factor = 0.5;
        assert!(!warned(&mut st, &s, 3200.0) && warned(&mut st, &s, 5200.0));
        // Paused or damping, there is nothing to keep up with.
        s.paused = true;
        assert!(!warned(&mut st, &s, 9000.0));
    }

    #[test]
    fn the_plan_verdict_in_words() {
        let mut st = Status::default();
        assert_eq!(st.verdict_line(false), None);
        assert_eq!(
            st.verdict_line(true).expect("line").text,
            "Plan verdict: judging…"
        );
        st.set_verdict(Some(Ok(VerdictSeen {
            feasible: true,
            reasons: vec![],
        })));
        assert_eq!(
            st.verdict_line(true).expect("line").text,
            "Plan verdict: feasible — the plan obeys its physics (judging the change…)"
        );
        let reason = |kind, message: &str| ReasonSeen {
            kind,
            message: message.into(),
        };
        st.set_verdict(Some(Ok(VerdictSeen {
            feasible: false,
            reasons: vec![
                reason(ReasonKind::Landing, "the flight needs 2 m/s"),
                reason(ReasonKind::Unilateral, "LF pulls"),
                reason(ReasonKind::Landing, "again"),
            ],
        })));
        let l = st.verdict_line(false).expect("line");
        assert_eq!(l.tone, Tone::Bad);
        assert_eq!(
            l.text,
            "Plan verdict: infeasible (landing, the feet would pull): the flight needs 2 m/s — marked on the timeline"
        );
        st.set_verdict(Some(Err("the worker could not run".into())));
        let l = st.verdict_line(false).expect("line");
        assert_eq!(
            (l.tone, l.text.as_str()),
            (
                Tone::Warn,
                "Plan verdict: not judged (the worker could not run)"
            )
        );
    }

    #[test]
    fn a_fall_and_errors_are_said() {
        let mut st = Status::default();
        let mut s = walking();
        (s.mode, s.fallen, s.body_on_ground) = ("damping".into(), true, true);
        s.sim_error = Some("boom".into());
        let lines = st.lines(&s, VIEW, false, 0.0);
        let t = texts(&lines);
        assert!(t[0].starts_with("Drives damping"));
        assert!(!t.iter().any(|l| l.starts_with("Planner")), "{t:?}");
        assert!(t.contains(&"The simulation stopped: boom. Press Reset."));
        assert!(!t.iter().any(|l| l.contains("touches the ground")), "{t:?}");
        assert_eq!(
            t.last().copied(),
            Some("The robot has fallen (base below 0.20 m, or tilted over 1.2 rad): the drives damp, as on the robot when the bridge stops. Press Reset.")
        );
        let mut knee = walking();
        knee.body_on_ground = true;
        knee.plan_error = Some("no plan".into());
        let t = st.lines(&knee, VIEW, false, 0.0);
        assert!(t
            .iter()
            .any(|l| l.tone == Tone::Warn && l.text.starts_with("A knee or the body")));
        assert!(t.iter().any(|l| l.text == "This gait is infeasible: no plan. The robot keeps following its last feasible plan."));
    }
}
