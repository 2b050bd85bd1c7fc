//! A gait change asked for while walking, waiting for its moment: when the
//! two gaits' stance sets agree best ([`transition`]), which of the new
//! gait's equally good phases it takes, and what the steps landing before it
//! must know of it ([`SwitchAhead`]).

use std::sync::Arc;

use nalgebra::{Vector2, Vector3};

use crate::gait::{transition, Gait};
use crate::plan::motion::{oscillating_axes, SwitchAhead};

/// A gait change waiting for its moment (see [`super::Locomotion::set_gait`]).
#[derive(Clone, Debug)]
pub(super) struct PendingGait {
    pub gait: Arc<Gait>,
    /// When the switch happens (measurement time) and the new gait's phase then.
    pub at: f64,
    pub phase: f64,
    /// When it was asked for.
    asked: f64,
    /// Phases of the new gait as good as `phase` by their stance sets; the
    /// measured state picks among them at the switch.
    alternatives: [f64; 4],
    alternatives_len: usize,
}

impl PendingGait {
    /// Of the equally good phases, the one `fit` finds best (smallest; the
    /// planned one where they tie).
    pub fn best_phase(&self, fit: impl Fn(f64) -> f64) -> f64 {
        let mut phase = self.phase;
        let mut best = fit(phase);
        for &alt in &self.alternatives[..self.alternatives_len] {
            let f = fit(alt);
            if f < best - 1e-9 {
                (phase, best) = (alt, f);
            }
        }
        phase
    }
}

/// The waiting gait, if any.
#[derive(Clone, Debug, Default)]
pub(super) struct GaitSwitch {
    pending: Option<PendingGait>,
}

impl GaitSwitch {
    /// Asks for `gait` while walking `current` at `phase` at time `now`. A
    /// second request with the same footfall pattern (the preset picked
    /// twice, only the cycle edited) keeps its moment, so edits do not put it
    /// off; any other replaces the waiting gait and counts its moment afresh.
    pub fn request(&mut self, current: &Gait, phase: f64, gait: Gait, now: f64) {
        if let Some(p) = &mut self.pending {
            if p.gait.legs == gait.legs {
                p.gait = Arc::new(gait);
                return;
            }
        }
        let t = transition(current, phase, &gait);
        self.pending = Some(PendingGait {
            gait: Arc::new(gait),
            at: now + t.delay,
            phase: t.phase,
            asked: now,
            alternatives: t.alternatives,
            alternatives_len: t.alternatives_len.min(4),
        });
    }

    pub fn clear(&mut self) {
        self.pending = None;
    }

    pub fn waiting(&self) -> Option<&Gait> {
        self.pending.as_ref().map(|p| &*p.gait)
    }

    /// When the waiting gait takes over (measurement time).
    pub fn time(&self) -> Option<f64> {
        self.pending.as_ref().map(|p| p.at)
    }

    /// The waiting gait, now (leaving the walk, it is not lost).
    pub fn take(&mut self) -> Option<PendingGait> {
        self.pending.take()
    }

    /// The waiting gait once its moment has come at `now`.
    pub fn take_due(&mut self, now: f64) -> Option<PendingGait> {
        if self.pending.as_ref().is_some_and(|p| now >= p.at) {
            self.pending.take()
        } else {
            None
        }
    }

    /// What the steps landing before the switch must know of it (only those
    /// whose swing starts after the switch was asked for: a foot retargeted
    /// late in its swing lands moving and pushes the body), walking `old` at
    /// `phase` at time `now`: how long each of them will stand (the rest of
    /// the current gait's stance until the switch, then the new gait's until
    /// its liftoff) and whether they take the new gait's stance width.
    pub fn ahead(&self, old: &Gait, phase: f64, now: f64) -> Option<SwitchAhead> {
        let p = self.pending.as_ref()?;
        let new = &*p.gait;
        let line_gait = oscillating_axes(new)[1];
        let mut ahead = SwitchAhead {
            stance_duration: [None; 4],
            line_gait: [false; 4],
        };
        for leg in 0..4 {
            let touchdown = now + (old.legs[leg].touchdown - phase).rem_euclid(1.0) * old.cycle;
            let liftoff = touchdown - (1.0 - old.stance_fraction(leg)) * old.cycle;
            if liftoff < p.asked - 1e-6 {
                continue;
            }
            ahead.line_gait[leg] = line_gait;
            if touchdown <= p.at + 1e-6 {
                // Which of the equally good phases the switch takes is known only
                // then: a foot is placed for the longest stance it may get.
                let after = p.alternatives[..p.alternatives_len]
                    .iter()
                    .filter(|&&phase| new.in_stance(leg, phase))
                    .map(|&phase| (new.legs[leg].liftoff - phase).rem_euclid(1.0) * new.cycle)
                    .fold(0.0, f64::max);
                ahead.stance_duration[leg] = Some(p.at - touchdown + after);
            }
        }
        Some(ahead)
    }
}

/// How far the capture point `capture` (`c + v / omega`, the inverted-pendulum
/// term of the footholds [2-20]) lies from the support `gait` starts on at
/// `phase` with the feet at `feet` (0 for three feet or more, or none): a
/// pace's four-foot support ends with the body swaying towards the pair just
/// landed, and of the two diagonals a trot may go on with, the one along that
/// motion keeps it, the other has the body tip off its line at once.
pub(super) fn support_fit(
    feet: &[Vector3<f64>; 4],
    gait: &Gait,
    phase: f64,
    capture: Vector2<f64>,
) -> f64 {
    let mut down = [Vector2::zeros(); 4];
    let mut n = 0;
    for (leg, foot) in feet.iter().enumerate() {
        if gait.in_stance(leg, phase) {
            down[n] = foot.xy();
            n += 1;
        }
    }
    match n {
        1 => (capture - down[0]).norm(),
        2 => {
            let d = down[1] - down[0];
            let len = d.norm();
            if len < 1e-6 {
                (capture - down[0]).norm()
            } else {
                let normal = Vector2::new(-d.y, d.x) / len;
                (capture - down[0]).dot(&normal).abs()
            }
        }
        _ => 0.0,
    }
}
