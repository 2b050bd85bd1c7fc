//! Contact schedule over a horizon (docs/ALGORITHMS.md 2.2): the sorted touchdown and liftoff
//! events and the segments between them, each with a fixed set of stance feet.
//!
//! Time `t` is relative to the horizon start; the gait is at phase `start_phase` at `t = 0` and
//! advances by `t / cycle`, wrapping periodically. Events are collected in `[0, horizon)`.
//!
//! # Merging short segments
//!
//! A segment shorter than `min_segment` (default [`DEFAULT_MIN_SEGMENT`] = 20 ms) is removed by
//! moving the events that bound it to one common time, repeatedly, shortest segment first:
//!
//! - an interior segment: the events at both its ends move to its midpoint;
//! - the first segment `[0, e1)`: the events at `e1` move to `t = 0` (the first segment is
//!   absorbed into the second; the stance at `t = 0` becomes the one after those events);
//! - the last segment `[e_m, horizon)`: the events at `e_m` move to the horizon end and are
//!   dropped from the schedule (the last segment is absorbed into the one before it).
//!
//! When the events of one leg meet at a common time they are reduced to their net effect: a
//! touchdown and a liftoff of the same leg cancel (a stance or a swing shorter than the minimum
//! segment disappears), and a time left with no event stops being a segment boundary. So no
//! segment is shorter than `min_segment`, except the single segment of a horizon that is itself
//! shorter; two neighbouring segments always differ in their stance set; and each leg's events
//! alternate between touchdown and liftoff. Exactly coincident events (e.g. a trot's diagonal
//! switch) are always merged: the effective minimum is at least [`MIN_SEGMENT_FLOOR`].

use super::error::GaitError;
use super::pattern::{wrap01, Gait};

/// Default minimum segment duration in seconds (docs/ALGORITHMS.md 2.2).
pub const DEFAULT_MIN_SEGMENT: f64 = 0.02;
/// Segments shorter than this are merged even when `min_segment` is smaller (seconds).
pub const MIN_SEGMENT_FLOOR: f64 = 1e-9;
/// Most gait cycles a horizon may span (bounds the size of a schedule).
pub const MAX_CYCLES_IN_HORIZON: f64 = 100.0;

/// What happens to a leg at a contact event.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EventKind {
    /// The foot makes contact; the leg is in stance from this time on.
    Touchdown,
    /// The foot breaks contact; the leg is in swing from this time on.
    Liftoff,
}

/// A touchdown or liftoff of leg `leg` (0..4: LF, RF, LH, RH) at `time` (seconds from the
/// horizon start, after merging).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactEvent {
    pub time: f64,
    pub leg: usize,
    pub kind: EventKind,
}

/// The interval `[start, start + duration)` with a fixed set of stance legs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactSegment {
    pub start: f64,
    pub duration: f64,
    pub stance: [bool; 4],
}

impl ContactSegment {
    /// End time `start + duration`.
    pub fn end(&self) -> f64 {
        self.start + self.duration
    }

    /// Number of legs in stance.
    pub fn stance_count(&self) -> usize {
        self.stance.iter().filter(|&&s| s).count()
    }

    /// Whether no leg is in stance.
    pub fn is_flight(&self) -> bool {
        self.stance_count() == 0
    }
}

/// A boundary between segments: its time and, per leg, the net transition happening there.
#[derive(Clone, Copy, Debug)]
struct Boundary {
    time: f64,
    kinds: [Option<EventKind>; 4],
}

impl Boundary {
    fn is_empty(&self) -> bool {
        self.kinds.iter().all(Option::is_none)
    }

    /// Absorbs `later` (whose transitions come after this boundary's) into this one.
    fn absorb(&mut self, later: &Boundary) {
        for (a, b) in self.kinds.iter_mut().zip(later.kinds.iter()) {
            *a = match (*a, *b) {
                (x, None) => x,
                (None, y) => y,
                // Opposite transitions of one leg cancel; equal ones (never produced by a valid
                // gait) keep the later.
                (Some(x), Some(y)) if x != y => None,
                (_, y) => y,
            };
        }
    }
}

/// Touchdown and liftoff events of a gait over a horizon, and the segments between them.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactSchedule {
    cycle: f64,
    start_phase: f64,
    horizon: f64,
    min_segment: f64,
    segments: Vec<ContactSegment>,
    events: Vec<ContactEvent>,
    touchdowns: [Vec<f64>; 4],
}

impl ContactSchedule {
    /// The schedule of `gait` (validated first) over `[0, horizon)` seconds, the gait being at
    /// `start_phase` (any finite number, taken modulo 1) at `t = 0`; segments shorter than
    /// `min_segment` seconds are merged away as described in the module docs.
    ///
    /// Errors: an invalid gait; `horizon` not finite or `<= 0`, or longer than
    /// [`MAX_CYCLES_IN_HORIZON`] cycles; `start_phase` not finite; `min_segment` not finite or
    /// negative.
    pub fn new(
        gait: &Gait,
        start_phase: f64,
        horizon: f64,
        min_segment: f64,
    ) -> Result<ContactSchedule, GaitError> {
        Self::with_held_legs(gait, start_phase, horizon, min_segment, &[0.0; 4])
    }

    /// As [`ContactSchedule::new`], with leg `i` down over `[0, held[i])`
    /// whatever the gait's clock says: its events before then are dropped
    /// (a walk from standing, [`Gait::first_liftoffs`]; `held[i]` is where its
    /// clock has a liftoff, so from then on it follows the clock). A hold
    /// that is not a positive number holds nothing.
    pub fn with_held_legs(
        gait: &Gait,
        start_phase: f64,
        horizon: f64,
        min_segment: f64,
        held: &[f64; 4],
    ) -> Result<ContactSchedule, GaitError> {
        gait.validate()?;
        if !horizon.is_finite() || horizon <= 0.0 {
            return Err(GaitError::InvalidHorizon { horizon });
        }
        if horizon > MAX_CYCLES_IN_HORIZON * gait.cycle {
            return Err(GaitError::HorizonTooLong {
                horizon,
                cycle: gait.cycle,
            });
        }
        if !start_phase.is_finite() {
            return Err(GaitError::InvalidStartPhase { phase: start_phase });
        }
        if !min_segment.is_finite() || min_segment < 0.0 {
            return Err(GaitError::InvalidMinSegment { min_segment });
        }
        let s = wrap01(start_phase);
        let cycle = gait.cycle;

        // Nominal events, grouped by exact time.
        let mut raw: Vec<(f64, usize, EventKind)> = Vec::with_capacity(8 * 4);
        for (leg, l) in gait.legs.iter().enumerate() {
            for (kind, phase) in [
                (EventKind::Touchdown, l.touchdown),
                (EventKind::Liftoff, l.liftoff),
            ] {
                let first = wrap01(phase - s);
                let mut n = 0.0;
                // The cap is redundant with the horizon check above; it only guards the loop.
                while n <= MAX_CYCLES_IN_HORIZON + 1.0 {
                    let t = (first + n) * cycle;
                    if t >= horizon {
                        break;
                    }
                    raw.push((t, leg, kind));
                    n += 1.0;
                }
            }
        }
        raw.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        // A held leg keeps no event before its first liftoff at or after the hold.
        let mut waiting: [bool; 4] = std::array::from_fn(|leg| held[leg] > 0.0);
        raw.retain(|&(t, leg, kind)| {
            if waiting[leg] && kind == EventKind::Liftoff && t >= held[leg] - 1e-9 {
                waiting[leg] = false;
            }
            !waiting[leg]
        });

        // Stance just before t = 0: the opposite of each leg's first event's result.
        let mut before = [false; 4];
        for (leg, b) in before.iter_mut().enumerate() {
            *b = match raw.iter().find(|e| e.1 == leg) {
                Some(e) => e.2 == EventKind::Liftoff,
                None => held[leg] > 0.0 || gait.in_stance(leg, s + 0.5 * horizon / cycle),
            };
        }

        // Boundary 0 sits at t = 0 and is always kept; the others lie in (0, horizon).
        let mut bounds: Vec<Boundary> = Vec::with_capacity(raw.len() + 1);
        bounds.push(Boundary {
            time: 0.0,
            kinds: [None; 4],
        });
        for &(t, leg, kind) in &raw {
            let need_new = bounds.last().is_none_or(|b| b.time != t);
            if need_new {
                bounds.push(Boundary {
                    time: t,
                    kinds: [None; 4],
                });
            }
            if let Some(b) = bounds.last_mut() {
                let mut single = Boundary {
                    time: t,
                    kinds: [None; 4],
                };
                single.kinds[leg] = Some(kind);
                b.absorb(&single);
            }
        }

        // Merge short segments, shortest first.
        let eff_min = min_segment.max(MIN_SEGMENT_FLOOR);
        loop {
            // Drop interior boundaries that no longer change anything.
            let mut k = 1;
            while k < bounds.len() {
                if bounds[k].is_empty() {
                    bounds.remove(k);
                } else {
                    k += 1;
                }
            }
            let m = bounds.len() - 1; // interior boundaries; segments 0..=m
            if m == 0 {
                break;
            }
            let mut shortest: Option<(usize, f64)> = None;
            for i in 0..=m {
                let end = if i < m { bounds[i + 1].time } else { horizon };
                let len = end - bounds[i].time;
                if len < eff_min && shortest.is_none_or(|(_, l)| len < l) {
                    shortest = Some((i, len));
                }
            }
            let Some((i, _)) = shortest else { break };
            if i == 0 {
                let b1 = bounds.remove(1);
                bounds[0].absorb(&b1);
            } else if i == m {
                bounds.pop();
            } else {
                let b = bounds.remove(i + 1);
                let mid = 0.5 * (bounds[i].time + b.time);
                bounds[i].absorb(&b);
                bounds[i].time = mid;
            }
        }

        // Segments, events and per-leg touchdown times.
        let mut segments = Vec::with_capacity(bounds.len());
        let mut events = Vec::with_capacity(raw.len());
        let mut touchdowns: [Vec<f64>; 4] = Default::default();
        let mut stance = before;
        for (k, b) in bounds.iter().enumerate() {
            for (leg, kind) in b.kinds.iter().enumerate() {
                if let Some(kind) = *kind {
                    stance[leg] = kind == EventKind::Touchdown;
                    events.push(ContactEvent {
                        time: b.time,
                        leg,
                        kind,
                    });
                    if kind == EventKind::Touchdown {
                        touchdowns[leg].push(b.time);
                    }
                }
            }
            let end = bounds.get(k + 1).map_or(horizon, |n| n.time);
            segments.push(ContactSegment {
                start: b.time,
                duration: end - b.time,
                stance,
            });
        }

        Ok(ContactSchedule {
            cycle,
            start_phase: s,
            horizon,
            min_segment,
            segments,
            events,
            touchdowns,
        })
    }

    /// The schedule over the default horizon, one gait cycle, with the default minimum segment.
    pub fn one_cycle(gait: &Gait, start_phase: f64) -> Result<ContactSchedule, GaitError> {
        ContactSchedule::new(gait, start_phase, gait.cycle, DEFAULT_MIN_SEGMENT)
    }

    /// The segments in time order; they tile `[0, horizon)`.
    pub fn segments(&self) -> &[ContactSegment] {
        &self.segments
    }

    /// All events in time order (ties by leg index), at their merged times.
    pub fn events(&self) -> &[ContactEvent] {
        &self.events
    }

    /// Horizon duration in seconds.
    pub fn horizon(&self) -> f64 {
        self.horizon
    }

    /// Gait phase at `t = 0`, in [0, 1).
    pub fn start_phase(&self) -> f64 {
        self.start_phase
    }

    /// The gait's cycle duration in seconds.
    pub fn cycle(&self) -> f64 {
        self.cycle
    }

    /// The minimum segment duration this schedule was built with.
    pub fn min_segment(&self) -> f64 {
        self.min_segment
    }

    /// Index of the segment containing `t`, `None` outside `[0, horizon)` or for NaN.
    pub fn segment_index_at(&self, t: f64) -> Option<usize> {
        if !(0.0..self.horizon).contains(&t) {
            return None;
        }
        let n = self.segments.partition_point(|s| s.start <= t);
        n.checked_sub(1)
    }

    /// The stance set at time `t`, `None` outside `[0, horizon)`.
    pub fn stance_at(&self, t: f64) -> Option<[bool; 4]> {
        self.segment_index_at(t).map(|k| self.segments[k].stance)
    }

    /// Whether segment `k` is a flight phase (no leg in stance); false if there is no segment `k`.
    pub fn is_flight(&self, k: usize) -> bool {
        self.segments.get(k).is_some_and(ContactSegment::is_flight)
    }

    /// Times of the touchdowns of leg `leg` within the horizon (empty for an index out of range).
    pub fn touchdown_times(&self, leg: usize) -> &[f64] {
        self.touchdowns.get(leg).map_or(&[], |v| v.as_slice())
    }

    /// How many footholds leg `leg` needs: its number of touchdowns within the horizon.
    pub fn touchdowns_needed(&self, leg: usize) -> usize {
        self.touchdown_times(leg).len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::{GaitPreset, LegPhases};

    /// A gait of `cycle` seconds with the legs' (touchdown, liftoff) phases.
    fn gait(name: &str, cycle: f64, phases: [(f64, f64); 4]) -> Gait {
        Gait {
            name: name.into(),
            cycle,
            legs: phases.map(|(touchdown, liftoff)| LegPhases::new(touchdown, liftoff)),
        }
    }

    #[test]
    fn trot_one_cycle_from_zero() {
        let g = Gait::preset(GaitPreset::Trot);
        let s = ContactSchedule::one_cycle(&g, 0.0).expect("schedule");
        assert_eq!(s.segments().len(), 2);
        assert_eq!(s.segments()[0].stance, [true, false, false, true]);
        assert_eq!(s.segments()[1].stance, [false, true, true, false]);
        assert!((s.segments()[1].start - 0.4).abs() < 1e-12);
        // touchdowns of LF and RH at t = 0, of RF and LH at 0.4
        assert_eq!(s.touchdowns_needed(0), 1);
        assert_eq!(s.touchdowns_needed(1), 1);
        assert_eq!(s.touchdown_times(0), &[0.0]);
        assert_eq!(s.touchdowns_needed(9), 0);
    }

    #[test]
    fn short_interior_segment_merges_at_midpoint() {
        // LF lifts off 10 ms before RF touches down: a 10 ms flight-ish segment.
        let g = gait("t", 1.0, [(0.0, 0.49), (0.5, 0.0), (0.5, 0.0), (0.0, 0.49)]);
        let s = ContactSchedule::new(&g, 0.0, 1.0, 0.02).expect("schedule");
        assert_eq!(s.segments().len(), 2);
        assert!((s.segments()[1].start - 0.495).abs() < 1e-12);
        let raw = ContactSchedule::new(&g, 0.0, 1.0, 0.0).expect("schedule");
        assert_eq!(raw.segments().len(), 3);
        assert!(raw.is_flight(1));
    }

    #[test]
    fn short_stance_disappears() {
        let g = gait("t", 1.0, [(0.3, 0.31), (0.0, 0.9), (0.0, 0.9), (0.0, 0.9)]);
        let s = ContactSchedule::new(&g, 0.05, 1.0, 0.02).expect("schedule");
        assert_eq!(s.touchdowns_needed(0), 0);
        assert!(s.segments().iter().all(|seg| !seg.stance[0]));
    }

    #[test]
    fn bad_parameters() {
        let g = Gait::preset(GaitPreset::Trot);
        for h in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                ContactSchedule::new(&g, 0.0, h, 0.02),
                Err(GaitError::InvalidHorizon { .. })
            ));
        }
        assert!(matches!(
            ContactSchedule::new(&g, f64::NAN, 1.0, 0.02),
            Err(GaitError::InvalidStartPhase { .. })
        ));
        assert!(matches!(
            ContactSchedule::new(&g, 0.0, 1.0, -0.1),
            Err(GaitError::InvalidMinSegment { .. })
        ));
        assert!(matches!(
            ContactSchedule::new(&g, 0.0, 1e6, 0.02),
            Err(GaitError::HorizonTooLong { .. })
        ));
    }
}
