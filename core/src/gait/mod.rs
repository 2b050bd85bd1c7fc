//! Gait patterns, contact schedules and support polygon sequences (docs/ALGORITHMS.md section 2).
//!
//! - [`pattern`]: [`Gait`] (cycle and per-leg touchdown / liftoff phases), the presets of
//!   docs/ALGORITHMS.md 2.1, and the versioned JSON gait file;
//! - [`schedule`]: the [`ContactSchedule`] of a gait over a horizon, with short segments
//!   merged away;
//! - [`polygon`]: [`SupportPolygon`], the convex support region as half-planes [2-15],
//!   including the line, point and flight cases;
//! - [`sequence`]: the [`SupportSequence`], one polygon per contact segment, for the CoM motion
//!   optimization of docs/ALGORITHMS.md section 3;
//! - [`transition`]: when and at which phase to switch from one gait to another on the fly;
//! - [`editor`]: the gait being designed, its edits at the designer's resolution and their
//!   undo history;
//! - [`share`]: the designer page's share link, read and written (also by `quadctl --link`).
//!
//! Legs are indexed 0..4 in the order LF, RF, LH, RH (see [`crate::model::LegId`]).

pub mod editor;
pub mod error;
pub mod pattern;
pub mod polygon;
pub mod schedule;
pub mod sequence;
pub mod share;
pub mod transition;

pub use editor::{GaitEditor, StanceEdge, HISTORY_LIMIT, PHASE_STEP};
pub use error::{leg_name, GaitError};
pub(crate) use pattern::wrap01;
pub use pattern::{
    Gait, GaitPreset, LegPhases, StanceInterval, GAIT_FORMAT, GAIT_FORMAT_VERSION, MAX_CYCLE,
    PHASE_TOLERANCE,
};
pub use polygon::{
    Edge, PolygonOptions, SupportKind, SupportPolygon, GEOMETRY_TOLERANCE,
    MAX_MARGIN_FRACTION_OF_INRADIUS, MAX_POINT_SIDES,
};
pub use schedule::{
    ContactEvent, ContactSchedule, ContactSegment, EventKind, DEFAULT_MIN_SEGMENT,
    MAX_CYCLES_IN_HORIZON, MIN_SEGMENT_FLOOR,
};
pub use sequence::{SupportSegment, SupportSequence};
pub use share::{LinkError, ShareLink};
pub use transition::{transition, Transition};
