//! The gait being designed: its edits, at the designer's resolution of a hundredth of the
//! cycle, and their undo history. The history is the document's, kept here and not in a
//! front end, so that every front end (the page, a future native one) undoes alike.
//!
//! One change is one undo step. A gesture (a drag of a timeline edge, however many moves it
//! takes) is one change: [`GaitEditor::begin_gesture`] and [`GaitEditor::end_gesture`]
//! bracket it. Every gait the editor holds, and every one in its history, is valid, so
//! undo and redo cannot fail.

use std::collections::VecDeque;

use super::error::GaitError;
use super::pattern::{Gait, GaitPreset, LegPhases};

/// The resolution of the edits of a phase: a hundredth of the cycle.
pub const PHASE_STEP: f64 = 0.01;
/// Steps of [`PHASE_STEP`] in a cycle.
const STEPS: i64 = 100;
/// The most changes that can be undone; older ones are forgotten.
pub const HISTORY_LIMIT: usize = 200;

/// One of the two edges of a leg's stance on the timeline.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StanceEdge {
    Touchdown,
    Liftoff,
}

impl StanceEdge {
    /// `"touchdown"` or `"liftoff"`, as the gait file names them.
    pub fn from_name(name: &str) -> Option<StanceEdge> {
        match name {
            "touchdown" => Some(StanceEdge::Touchdown),
            "liftoff" => Some(StanceEdge::Liftoff),
            _ => None,
        }
    }
}

/// `phase` on the designer's grid, wrapped into [0, 1): the nearest hundredth, halves up.
/// The hundredths are `k / 100` exactly as a decimal reads, so they print as `0.07`.
pub fn snap_phase(phase: f64) -> f64 {
    let k = (phase / PHASE_STEP + 0.5).floor();
    // What is no phase stays as it is, for the validation to refuse with its value.
    if !k.is_finite() || k.abs() > 1e15 {
        return phase;
    }
    (k as i64).rem_euclid(STEPS) as f64 / STEPS as f64
}

/// The gait being designed and its undo history.
#[derive(Clone, Debug)]
pub struct GaitEditor {
    gait: Gait,
    /// Gaits before the changes that can be undone, the latest last.
    back: VecDeque<Gait>,
    /// Gaits of the changes undone, which can be redone, the latest undone last.
    forward: Vec<Gait>,
    /// The gait when the gesture in progress began.
    gesture: Option<Gait>,
}

impl GaitEditor {
    /// An editor of `gait` (validated) with no history.
    pub fn new(gait: Gait) -> Result<GaitEditor, GaitError> {
        gait.validate()?;
        Ok(GaitEditor {
            gait,
            back: VecDeque::new(),
            forward: Vec::new(),
            gesture: None,
        })
    }

    pub fn gait(&self) -> &Gait {
        &self.gait
    }

    /// The preset the gait is (name and all), if it is one.
    pub fn preset(&self) -> Option<GaitPreset> {
        GaitPreset::of(&self.gait)
    }

    pub fn can_undo(&self) -> bool {
        !self.back.is_empty() || self.gesture.as_ref().is_some_and(|g| *g != self.gait)
    }

    pub fn can_redo(&self) -> bool {
        !self.forward.is_empty()
    }

    /// Starts over with `gait` (validated) and no history: a gait opened, not a change of
    /// the one being designed (a link's gait, the one kept from the last visit). On error
    /// nothing changes.
    pub fn open(&mut self, gait: Gait) -> Result<(), GaitError> {
        *self = GaitEditor::new(gait)?;
        Ok(())
    }

    /// Uses `gait` (validated): one change, or part of the gesture in progress. Whether the
    /// gait changed (the same gait again is no change); on error nothing changes.
    pub fn set(&mut self, gait: Gait) -> Result<bool, GaitError> {
        gait.validate()?;
        if gait == self.gait {
            return Ok(false);
        }
        let before = std::mem::replace(&mut self.gait, gait);
        if self.gesture.is_none() {
            self.record(before);
        }
        Ok(true)
    }

    /// The preset `p`.
    pub fn set_preset(&mut self, p: GaitPreset) -> Result<bool, GaitError> {
        self.set(Gait::preset(p))
    }

    /// The cycle, in seconds.
    pub fn set_cycle(&mut self, cycle: f64) -> Result<bool, GaitError> {
        let mut g = self.gait.clone();
        g.cycle = cycle;
        self.set(g)
    }

    /// Leg `leg`'s phases, as they are given.
    pub fn set_leg(&mut self, leg: usize, phases: LegPhases) -> Result<bool, GaitError> {
        let mut g = self.gait.clone();
        *g.legs
            .get_mut(leg)
            .ok_or(GaitError::NoSuchLeg { index: leg })? = phases;
        self.set(g)
    }

    /// Moves one edge of leg `leg`'s stance to `phase`, on the grid ([`snap_phase`]).
    pub fn move_edge(
        &mut self,
        leg: usize,
        edge: StanceEdge,
        phase: f64,
    ) -> Result<bool, GaitError> {
        let mut p = *self
            .gait
            .legs
            .get(leg)
            .ok_or(GaitError::NoSuchLeg { index: leg })?;
        let phase = snap_phase(phase);
        match edge {
            StanceEdge::Touchdown => p.touchdown = phase,
            StanceEdge::Liftoff => p.liftoff = phase,
        }
        self.set_leg(leg, p)
    }

    /// Shifts leg `leg`'s whole stance by `by` of the cycle (on the grid), keeping its duty
    /// factor: from where the gesture in progress found it, so that a drag moves the stance
    /// by the drag's length however many moves it takes; without a gesture, from where it is.
    pub fn shift_stance(&mut self, leg: usize, by: f64) -> Result<bool, GaitError> {
        let from = self.gesture.as_ref().unwrap_or(&self.gait);
        let p = *from
            .legs
            .get(leg)
            .ok_or(GaitError::NoSuchLeg { index: leg })?;
        if !by.is_finite() {
            return Err(GaitError::InvalidPhase {
                leg: super::leg_name(leg),
                which: "touchdown",
                value: p.touchdown + by,
            });
        }
        // The shift on the grid first: off-grid edges then land on the grid together.
        let by = (by / PHASE_STEP + 0.5).floor() * PHASE_STEP;
        let shifted = LegPhases::new(snap_phase(p.touchdown + by), snap_phase(p.liftoff + by));
        self.set_leg(leg, shifted)
    }

    /// A gesture starts: its changes count as one, recorded when it ends.
    pub fn begin_gesture(&mut self) {
        self.end_gesture();
        self.gesture = Some(self.gait.clone());
    }

    /// The gesture in progress ends: one change, if it changed the gait. Whether it did.
    pub fn end_gesture(&mut self) -> bool {
        match self.gesture.take() {
            Some(before) if before != self.gait => {
                self.record(before);
                true
            }
            _ => false,
        }
    }

    /// Goes back one change (a gesture in progress ends first). Whether there was one.
    pub fn undo(&mut self) -> bool {
        self.end_gesture();
        match self.back.pop_back() {
            Some(before) => {
                self.forward.push(std::mem::replace(&mut self.gait, before));
                true
            }
            None => false,
        }
    }

    /// Goes forward one change undone. Whether there was one.
    pub fn redo(&mut self) -> bool {
        self.end_gesture();
        match self.forward.pop() {
            Some(after) => {
                self.back
                    .push_back(std::mem::replace(&mut self.gait, after));
                true
            }
            None => false,
        }
    }

    /// A change from `before`: undoable, and what was undone can no longer be redone.
    fn record(&mut self, before: Gait) {
        self.back.push_back(before);
        if self.back.len() > HISTORY_LIMIT {
            self.back.pop_front();
        }
        self.forward.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn editor() -> GaitEditor {
        GaitEditor::new(Gait::preset(GaitPreset::Trot)).unwrap()
    }

    #[test]
    fn undo_and_redo_step_through_the_changes() {
        let mut e = editor();
        assert!(!e.can_undo() && !e.can_redo() && !e.undo() && !e.redo());
        let trot = e.gait().clone();
        assert!(e.set_preset(GaitPreset::Pace).unwrap());
        let pace = e.gait().clone();
        assert!(e.set_cycle(0.7).unwrap());
        let slow = e.gait().clone();
        // The same gait again is no change.
        assert!(!e.set_cycle(0.7).unwrap());
        assert!(e.undo() && *e.gait() == pace);
        assert!(e.undo() && *e.gait() == trot);
        assert!(!e.can_undo() && !e.undo() && *e.gait() == trot);
        assert!(e.redo() && *e.gait() == pace);
        assert!(e.redo() && *e.gait() == slow && !e.can_redo());
        // A new change drops what could be redone.
        e.undo();
        e.set_preset(GaitPreset::Bound).unwrap();
        assert!(!e.can_redo());
        assert!(e.undo() && *e.gait() == pace);
    }

    #[test]
    fn a_gesture_is_one_change_however_many_moves() {
        let mut e = editor();
        let before = e.gait().clone();
        e.begin_gesture();
        assert!(!e.can_undo());
        for k in 1..=10 {
            e.move_edge(0, StanceEdge::Liftoff, 0.5 + 0.01 * k as f64)
                .unwrap();
        }
        assert!(e.can_undo(), "undo is offered during the drag");
        assert!(e.end_gesture());
        let dragged = e.gait().clone();
        assert_eq!(dragged.legs[0].liftoff, 0.6);
        assert!(e.undo() && *e.gait() == before && !e.can_undo());
        assert!(e.redo() && *e.gait() == dragged);
        // A gesture that ends where it began is no change; one undone mid-drag ends first.
        e.begin_gesture();
        e.move_edge(0, StanceEdge::Liftoff, 0.7).unwrap();
        e.move_edge(0, StanceEdge::Liftoff, 0.6).unwrap();
        assert!(!e.end_gesture());
        e.begin_gesture();
        e.move_edge(0, StanceEdge::Liftoff, 0.7).unwrap();
        assert!(e.undo() && *e.gait() == dragged);
        assert!(e.undo() && *e.gait() == before);
    }

    #[test]
    fn refused_edits_change_nothing() {
        let mut e = editor();
        let before = e.gait().clone();
        // LF's liftoff onto its touchdown: a stance of no length.
        let err = e.move_edge(0, StanceEdge::Liftoff, 0.001).unwrap_err();
        assert_eq!(err, GaitError::ZeroStance { leg: "LF" });
        assert!(e.set_cycle(-1.0).is_err() && e.set_cycle(f64::NAN).is_err());
        assert_eq!(
            e.move_edge(4, StanceEdge::Touchdown, 0.1),
            Err(GaitError::NoSuchLeg { index: 4 })
        );
        assert!(e.shift_stance(9, 0.1).is_err() && e.shift_stance(0, f64::INFINITY).is_err());
        assert!(e.move_edge(0, StanceEdge::Touchdown, f64::NAN).is_err());
        let mut bad = before.clone();
        bad.legs[2].touchdown = 1.5;
        assert!(e.set(bad.clone()).is_err() && e.open(bad).is_err());
        assert_eq!(*e.gait(), before);
        assert!(!e.can_undo());
    }

    #[test]
    fn edges_land_on_hundredths_and_wrap() {
        assert_eq!(snap_phase(0.074), 0.07);
        assert_eq!(snap_phase(0.075), 0.08);
        assert_eq!(snap_phase(0.3 + 0.1 * 3.0), 0.6);
        assert_eq!(snap_phase(1.004), 0.0);
        assert_eq!(snap_phase(0.996), 0.0);
        assert_eq!(snap_phase(-0.25), 0.75);
        for k in 0..100 {
            let p = snap_phase(k as f64 / 100.0 + 0.003);
            assert_eq!(p.to_string(), format!("{}", k as f64 / 100.0));
        }
    }

    #[test]
    fn a_shifted_stance_keeps_its_duty_and_a_drag_shifts_from_where_it_began() {
        let mut e = editor();
        // LH's stance [0.5, 1) by 0.2: [0.7, 0.2), wrapping past the cycle's end.
        e.begin_gesture();
        for k in 1..=8 {
            e.shift_stance(2, 0.025 * k as f64).unwrap();
        }
        e.end_gesture();
        let lh = e.gait().legs[2];
        assert_eq!((lh.touchdown, lh.liftoff), (0.7, 0.2));
        assert!((e.gait().duty_factor(2) - 0.5).abs() < 1e-12);
        // The arrow keys: from where it is.
        e.shift_stance(0, -0.01).unwrap();
        e.shift_stance(0, -0.01).unwrap();
        assert_eq!(e.gait().legs[0], LegPhases::new(0.98, 0.48));
        assert!(e.undo() && e.undo() && e.undo());
        assert_eq!(*e.gait(), Gait::preset(GaitPreset::Trot));
    }

    #[test]
    fn the_history_forgets_its_oldest_changes_past_its_limit() {
        let mut e = editor();
        for k in 0..HISTORY_LIMIT + 20 {
            e.set_cycle(1.0 + 0.01 * (k % 50) as f64 + 0.5 * (k / 50) as f64)
                .unwrap();
        }
        let mut n = 0;
        while e.undo() {
            n += 1;
        }
        assert_eq!(n, HISTORY_LIMIT);
        assert_ne!(*e.gait(), Gait::preset(GaitPreset::Trot));
    }

    #[test]
    fn presets_are_matched_name_and_all() {
        let mut e = editor();
        assert_eq!(e.preset(), Some(GaitPreset::Trot));
        e.move_edge(0, StanceEdge::Liftoff, 0.6).unwrap();
        assert_eq!(e.preset(), None);
        // Dragged back: the trot again.
        e.move_edge(0, StanceEdge::Liftoff, 0.5).unwrap();
        assert_eq!(e.preset(), Some(GaitPreset::Trot));
        for p in GaitPreset::ALL {
            e.set_preset(p).unwrap();
            assert_eq!(e.preset(), Some(p));
        }
        let mut renamed = Gait::preset(GaitPreset::Pace);
        renamed.name = "my pace".into();
        e.set(renamed).unwrap();
        assert_eq!(e.preset(), None);
        // A gait opened starts a history of its own.
        e.open(Gait::preset(GaitPreset::Bound)).unwrap();
        assert!(!e.can_undo() && !e.can_redo());
        assert_eq!(e.preset(), Some(GaitPreset::Bound));
    }
}
