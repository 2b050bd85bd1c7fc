//! Support polygon sequence (docs/ALGORITHMS.md 2.4, consumed by section 3): one support
//! polygon per contact segment, built from where each stance foot stands.
//!
//! Foot positions: a foot in stance at `t = 0` stands at `current_feet[leg]` until it lifts off;
//! after its k-th touchdown in the horizon (k = 0, 1, ...) it stands at `footholds[leg][k]`. A
//! foot in swing at `t = 0` therefore lands first at `footholds[leg][0]`, and a touchdown exactly
//! at `t = 0` (or merged to it) is such a first touchdown too: the foot stands at
//! `footholds[leg][0]` from the start.

use nalgebra::Vector2;

use super::error::{leg_name, GaitError};
use super::polygon::{PolygonOptions, SupportKind, SupportPolygon};
use super::schedule::{ContactSchedule, EventKind};

/// One contact segment with its support polygon.
#[derive(Clone, Debug, PartialEq)]
pub struct SupportSegment {
    pub start: f64,
    pub duration: f64,
    pub stance: [bool; 4],
    pub polygon: SupportPolygon,
    /// Where each stance foot stands during the segment (`None` in swing).
    pub feet: [Option<Vector2<f64>>; 4],
}

/// The support polygons of a contact schedule, one per segment, in time order.
#[derive(Clone, Debug, PartialEq)]
pub struct SupportSequence {
    horizon: f64,
    segments: Vec<SupportSegment>,
}

fn finite(p: &Vector2<f64>) -> bool {
    p.x.is_finite() && p.y.is_finite()
}

impl SupportSequence {
    /// Builds the polygon of every segment of `schedule` (see the module docs for which foot
    /// stands where).
    ///
    /// Errors: invalid `options` ([`PolygonOptions::validate`]); fewer than
    /// [`ContactSchedule::touchdowns_needed`] footholds for a leg; a foot position that is used
    /// and is not finite.
    pub fn new(
        schedule: &ContactSchedule,
        current_feet: [Vector2<f64>; 4],
        footholds: &[Vec<Vector2<f64>>; 4],
        options: &PolygonOptions,
    ) -> Result<SupportSequence, GaitError> {
        options.validate()?;
        for (leg, fh) in footholds.iter().enumerate() {
            let needed = schedule.touchdowns_needed(leg);
            if fh.len() < needed {
                return Err(GaitError::NotEnoughFootholds {
                    leg: leg_name(leg),
                    needed,
                    given: fh.len(),
                });
            }
            if let Some(k) = fh[..needed].iter().position(|p| !finite(p)) {
                return Err(GaitError::NonFiniteFoot {
                    leg: leg_name(leg),
                    index: Some(k),
                });
            }
        }

        let events = schedule.events();
        let mut next_event = 0;
        let mut pos = current_feet;
        let mut landed = [0usize; 4];
        let mut segments = Vec::with_capacity(schedule.segments().len());
        for seg in schedule.segments() {
            while let Some(e) = events.get(next_event) {
                if e.time > seg.start {
                    break;
                }
                if e.kind == EventKind::Touchdown {
                    // Counts were checked above; `get` keeps this panic-free regardless.
                    if let Some(p) = footholds[e.leg].get(landed[e.leg]) {
                        pos[e.leg] = *p;
                    }
                    landed[e.leg] += 1;
                }
                next_event += 1;
            }
            let mut feet = [None; 4];
            let mut pts = [Vector2::zeros(); 4];
            let mut n = 0;
            for leg in 0..4 {
                if seg.stance[leg] {
                    if !finite(&pos[leg]) {
                        return Err(GaitError::NonFiniteFoot {
                            leg: leg_name(leg),
                            index: landed[leg].checked_sub(1),
                        });
                    }
                    feet[leg] = Some(pos[leg]);
                    pts[n] = pos[leg];
                    n += 1;
                }
            }
            segments.push(SupportSegment {
                start: seg.start,
                duration: seg.duration,
                stance: seg.stance,
                polygon: SupportPolygon::from_feet(&pts[..n], options),
                feet,
            });
        }
        Ok(SupportSequence {
            horizon: schedule.horizon(),
            segments,
        })
    }

    /// The segments in time order.
    pub fn segments(&self) -> &[SupportSegment] {
        &self.segments
    }

    /// Number of segments.
    pub fn len(&self) -> usize {
        self.segments.len()
    }

    /// Whether there is no segment (never the case for a sequence built from a schedule).
    pub fn is_empty(&self) -> bool {
        self.segments.is_empty()
    }

    /// Horizon duration in seconds.
    pub fn horizon(&self) -> f64 {
        self.horizon
    }

    /// The segment containing time `t`, `None` outside `[0, horizon)` or for NaN.
    pub fn segment_at(&self, t: f64) -> Option<&SupportSegment> {
        if !(0.0..self.horizon).contains(&t) {
            return None;
        }
        let n = self.segments.partition_point(|s| s.start <= t);
        n.checked_sub(1).and_then(|k| self.segments.get(k))
    }

    /// Whether the CoM acceleration may jump at the junction between segments `k` and `k + 1`
    /// (docs/ALGORITHMS.md 2.4, [2-6]): true when either support is a line, a point or a flight, or
    /// the two polygons do not overlap. False when there is no such junction.
    pub fn acceleration_may_jump(&self, k: usize) -> bool {
        let (Some(a), Some(b)) = (self.segments.get(k), self.segments.get(k + 1)) else {
            return false;
        };
        let weak = |p: &SupportPolygon| p.kind != SupportKind::Polygon;
        weak(&a.polygon) || weak(&b.polygon) || !a.polygon.overlaps(&b.polygon)
    }
}
