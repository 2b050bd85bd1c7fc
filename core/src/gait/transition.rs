//! Where to switch from one gait to another on the fly.
//!
//! A gait's clock maps every foot to stance or swing, so a switch at an
//! arbitrary moment and phase can put a foot that is in the air "in stance"
//! (it would have to land at once) or lift a foot that the body stands on. A
//! trot and a pace share no stance set at all (diagonal against lateral
//! pairs). [`transition`] waits for the moment at which the stance sets agree
//! best. Candidate moments are each touchdown of the current gait and a point
//! late in the support that follows it ([`LATE_IN_SUPPORT`]); candidate phases
//! of the new gait are its touchdowns (where its stance set is the largest
//! around). Each pair is scored:
//!
//! - a foot the new gait has in stance that is in the air then: it would be
//!   slammed down, [`AIRBORNE_COST`] each;
//! - a foot the current gait keeps down that the new one lifts at once: 1 each;
//! - a switch right at a touchdown that lifts feet while the landing ones are
//!   to carry the body: 1 (they may not be down yet).
//!
//! A foot that stands on across the switch stands longer than either gait's
//! own stance; the planner places it for that (`SwitchAhead` in
//! `plan::motion`), which it can do only from the foot's liftoff on: a moment
//! is *prepared* when every such foot lifted off after the switch was asked
//! for. The pair taken is the cheapest, then prepared, then the earliest
//! (within two cycles of the current gait), then the lowest phase; the phases
//! as cheap at that moment are reported too, for the control loop to choose
//! from by the measured motion.
//!
//! From a trot to a pace that is a trot touchdown a cycle to a cycle and a
//! half away, continued at the pace's four-foot support (`0` or `0.5`): the
//! feet just landed stay down with the others until the pace lifts its first
//! lateral pair, and the planner, which re-plans from the measured state
//! [2-19], starts the lateral sway from there. From a pace to a trot it is late
//! in the pace's four-foot support (its sway towards the pair just landed is
//! braked most there), continued with either diagonal.

use super::Gait;

/// Score of a foot the new gait would put in stance while it is in the air.
pub const AIRBORNE_COST: u32 = 8;

/// The second candidate moment after each touchdown lies this share of the
/// way to the current gait's next event.
pub const LATE_IN_SUPPORT: f64 = 0.8;

/// Phases just before an event are evaluated this far (in phase) before it.
const BEFORE: f64 = 1e-7;

/// The chosen switch: after `delay` seconds of the current gait, continue
/// with the new gait at `phase`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    pub delay: f64,
    pub phase: f64,
    /// The score of the pair (0: every foot down stays down, none lands early).
    pub cost: u32,
    /// The new gait's phases that score the same at that moment (`phase`
    /// among them, the first `alternatives_len`): from a pace to a trot either
    /// diagonal pair may go on standing, and which one suits the body's motion
    /// only the measured state tells (see `Locomotion::set_gait`).
    pub alternatives: [f64; 4],
    pub alternatives_len: usize,
}

fn stance_mask(gait: &Gait, phase: f64) -> u8 {
    (0..4).fold(0, |m, leg| {
        if gait.in_stance(leg, phase) {
            m | (1 << leg)
        } else {
            m
        }
    })
}

/// The switch from `from`, now at phase `phase`, to `to` (see the module
/// docs). The delay is less than two cycles of `from`. A non-finite phase, or
/// a gait that holds non-finite numbers, gives a switch now at phase 0.
pub fn transition(from: &Gait, phase: f64, to: &Gait) -> Transition {
    let now = Transition {
        delay: 0.0,
        phase: 0.0,
        cost: u32::MAX,
        alternatives: [0.0; 4],
        alternatives_len: 1,
    };
    if !(phase.is_finite() && from.cycle.is_finite() && from.cycle > 0.0) {
        return now;
    }
    let phase = phase.rem_euclid(1.0);
    let mut events = [0.0f64; 8];
    for (k, l) in from.legs.iter().enumerate() {
        events[2 * k] = l.touchdown;
        events[2 * k + 1] = l.liftoff;
    }
    if events
        .iter()
        .chain(to.legs.iter().map(|l| &l.touchdown))
        .any(|e| !e.is_finite())
    {
        return now;
    }
    // (cost, unprepared, delay, phase) of the best pair so far, compared in that
    // order, and its moment.
    let mut best: Option<((u32, bool, f64, f64), Moment)> = None;
    for old in &from.legs {
        // The touchdown, and most of the way to the current gait's next event
        // after it (a pace's four-foot support brakes the sway towards the pair
        // just landed: the later in it, the less of the sway the new gait gets).
        let gap = events
            .iter()
            .map(|e| (e - old.touchdown).rem_euclid(1.0))
            .filter(|d| *d > 1e-9)
            .fold(1.0, f64::min);
        for (offset, at_touchdown) in [(0.0, true), (LATE_IN_SUPPORT * gap, false)] {
            let moment = Moment::new(from, old.touchdown + offset, at_touchdown);
            let mut ahead = (moment.phase - phase).rem_euclid(1.0);
            // An event this tick, up to rounding, is now rather than a cycle away.
            if ahead > 1.0 - 1e-9 {
                ahead = 0.0;
            }
            for cycles in 0..2 {
                let delay = (ahead + cycles as f64) * from.cycle;
                for new in &to.legs {
                    let next = stance_mask(to, new.touchdown);
                    let unprepared = (0..4).any(|leg| {
                        next & moment.down & (1 << leg) != 0
                            && landed_before(from, leg, moment.phase, delay)
                                < prepare_time(from, leg)
                    });
                    let candidate = (moment.cost(next), unprepared, delay, new.touchdown);
                    let better = match &best {
                        None => true,
                        Some((b, _)) => {
                            (candidate.0, candidate.1) < (b.0, b.1)
                                || ((candidate.0, candidate.1) == (b.0, b.1)
                                    && (candidate.2 < b.2 - 1e-9
                                        || (candidate.2 < b.2 + 1e-9 && candidate.3 < b.3 - 1e-12)))
                        }
                    };
                    if better {
                        best = Some((candidate, moment));
                    }
                }
            }
        }
    }
    let Some(((cost, _, delay, phase), moment)) = best else {
        return now;
    };
    let mut t = Transition {
        delay,
        phase,
        cost,
        alternatives: [phase; 4],
        alternatives_len: 1,
    };
    for new in &to.legs {
        let known = t.alternatives[..t.alternatives_len]
            .iter()
            .any(|a| (a - new.touchdown).abs() < 1e-12);
        if !known && moment.cost(stance_mask(to, new.touchdown)) == cost {
            t.alternatives[t.alternatives_len] = new.touchdown;
            t.alternatives_len += 1;
        }
    }
    t
}

/// A candidate moment of the current gait and its feet.
#[derive(Clone, Copy, Debug)]
struct Moment {
    phase: f64,
    /// Feet down: in stance just before or just after.
    down: u8,
    /// Feet the current gait keeps down after it.
    after: u8,
    /// Feet landing at it (only at a touchdown).
    landing: u8,
}

impl Moment {
    fn new(gait: &Gait, phase: f64, at_touchdown: bool) -> Moment {
        let phase = phase.rem_euclid(1.0);
        let before = stance_mask(gait, phase - BEFORE);
        let after = stance_mask(gait, phase);
        Moment {
            phase,
            down: before | after,
            after,
            landing: if at_touchdown { after & !before } else { 0 },
        }
    }

    /// The score of continuing with a gait whose stance set is `next`.
    fn cost(&self, next: u8) -> u32 {
        let lifted = self.after & !next;
        // At the touchdown itself the landing feet may not be down yet: a bad
        // moment when they are to carry the body while others lift.
        let unsure = lifted != 0 && self.landing & next != 0;
        AIRBORNE_COST * (next & !self.down).count_ones() + lifted.count_ones() + u32::from(unsure)
    }
}

/// How long before `delay` from now (the event at phase `event`) `leg` last
/// touched down, as time from now: the event itself for a foot landing then.
fn landed_before(gait: &Gait, leg: usize, event: f64, delay: f64) -> f64 {
    let age = (event - gait.legs[leg].touchdown).rem_euclid(1.0);
    // A foot landing at the event has age 0 (or, up to rounding, a whole cycle).
    let age = if age > 1.0 - 1e-9 { 0.0 } else { age };
    delay - age * gait.cycle
}

/// A foot standing on across the switch must be placed for its longer stance
/// (see `SwitchAhead` in the planner) from its liftoff on: its touchdown lies
/// at least a swing after the switch was asked for.
fn prepare_time(gait: &Gait, leg: usize) -> f64 {
    (1.0 - gait.stance_fraction(leg)) * gait.cycle
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::GaitPreset;

    fn all_presets() -> impl Iterator<Item = Gait> {
        GaitPreset::ALL.into_iter().map(Gait::preset)
    }

    /// The phase of `from` at which the switch happens.
    fn moment(from: &Gait, phase: f64, t: &Transition) -> f64 {
        (phase + t.delay / from.cycle).rem_euclid(1.0)
    }

    #[test]
    fn trot_to_pace_waits_for_a_prepared_trot_touchdown_and_enters_the_four_foot_support() {
        let trot = Gait::preset(GaitPreset::Trot);
        let pace = Gait::preset(GaitPreset::Pace);
        for phase in [0.0, 0.1, 0.3, 0.6, 0.95] {
            let t = transition(&trot, phase, &pace);
            // At a trot touchdown (0 or 0.5) ...
            let at = moment(&trot, phase, &t);
            assert!(
                at.rem_euclid(0.5).min(0.5 - at.rem_euclid(0.5)) < 1e-9,
                "{phase}: {t:?}"
            );
            // ... whose feet, the landing pair and the pair standing on, all
            // lifted after the switch was asked for: a cycle to a cycle and a half.
            assert!(t.delay >= trot.cycle - 1e-9, "{phase}: {t:?}");
            assert!(t.delay < 1.5 * trot.cycle + 1e-9, "{phase}: {t:?}");
            assert_eq!(t.cost, 0, "{t:?}");
            assert_eq!(pace.stance_count(t.phase), 4, "{t:?}");
        }
    }

    #[test]
    fn pace_to_trot_switches_late_in_the_four_foot_support_with_either_diagonal() {
        let trot = Gait::preset(GaitPreset::Trot);
        let pace = Gait::preset(GaitPreset::Pace);
        for phase in [0.05, 0.3, 0.55, 0.8] {
            let t = transition(&pace, phase, &trot);
            let at = moment(&pace, phase, &t);
            // The four-foot supports are [0, 0.1) and [0.5, 0.6).
            let late = 0.1 * LATE_IN_SUPPORT;
            assert!((at.rem_euclid(0.5) - late).abs() < 1e-9, "{phase}: {t:?}");
            // Two of the four feet lift: either diagonal may go on standing.
            assert_eq!(t.cost, 2, "{t:?}");
            assert_eq!(t.alternatives_len, 2, "{t:?}");
            let (a, b) = (t.alternatives[0], t.alternatives[1]);
            assert!(((a - b).abs() - 0.5).abs() < 1e-12, "{t:?}");
            assert_eq!(trot.stance_count(t.phase), 2);
        }
    }

    #[test]
    fn trot_and_flying_trot_keep_their_common_timing() {
        let trot = Gait::preset(GaitPreset::Trot);
        let flying = Gait::preset(GaitPreset::FlyingTrot);
        // Trot phase 0.2: the touchdown at 0.5 comes before the landing pair's
        // swing could be planned for the switch; at 0 (phase 1.0) LF and RH
        // land, as at the flying trot's 0.
        let t = transition(&trot, 0.2, &flying);
        assert!((t.delay - 0.8 * trot.cycle).abs() < 1e-9, "{t:?}");
        assert!(t.phase.abs() < 1e-12, "{t:?}");
        assert_eq!(t.cost, 0);
        let back = transition(&flying, 0.6, &trot);
        assert!((back.delay - 0.9 * flying.cycle).abs() < 1e-9, "{back:?}");
        assert!((back.phase - 0.5).abs() < 1e-12, "{back:?}");
        assert_eq!(back.cost, 0);
    }

    /// Every switch waits less than two cycles; from a gait whose touchdowns
    /// find all four feet down (static walk, trot, pace: no flight) no switch
    /// puts an airborne foot in stance.
    #[test]
    fn every_switch_waits_less_than_two_cycles_and_never_slams_a_foot_down() {
        for from in all_presets() {
            let grounded = from.legs.iter().all(|l| {
                stance_mask(&from, l.touchdown - BEFORE) | stance_mask(&from, l.touchdown) == 0b1111
            });
            for to in all_presets() {
                for k in 0..20 {
                    let phase = k as f64 / 20.0 + 0.013;
                    let t = transition(&from, phase, &to);
                    let what = format!("{} -> {} at {phase}: {t:?}", from.name, to.name);
                    assert!(t.delay >= 0.0 && t.delay < 2.0 * from.cycle, "{what}");
                    assert!((0.0..1.0).contains(&t.phase), "{what}");
                    assert!(!grounded || t.cost < AIRBORNE_COST, "{what}");
                    assert!((1..=4).contains(&t.alternatives_len), "{what}");
                }
            }
        }
    }

    #[test]
    fn bad_phases_switch_now() {
        let trot = Gait::preset(GaitPreset::Trot);
        let t = transition(&trot, f64::NAN, &trot);
        assert_eq!((t.delay, t.phase), (0.0, 0.0));
        let mut broken = trot.clone();
        broken.cycle = f64::NAN;
        assert_eq!(transition(&broken, 0.3, &trot).delay, 0.0);
        broken = trot.clone();
        broken.legs[2].touchdown = f64::INFINITY;
        assert_eq!(transition(&trot, 0.3, &broken).delay, 0.0);
    }
}
