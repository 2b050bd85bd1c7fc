//! Errors of gait, contact-schedule and support-polygon construction.

use std::fmt;

use crate::model::LegId;

/// The name of leg `leg` (0..4 in the order LF, RF, LH, RH), or `"?"` for an index out of range.
pub fn leg_name(leg: usize) -> &'static str {
    LegId::ALL.get(leg).map(|l| l.name()).unwrap_or("?")
}

/// A longer, human-readable leg name for messages.
fn leg_long(leg: &str) -> &'static str {
    match leg {
        "LF" => "left front",
        "RF" => "right front",
        "LH" => "left hind",
        "RH" => "right hind",
        _ => "unknown leg",
    }
}

/// Everything that can be wrong with a gait, a gait file, a contact schedule or a support
/// polygon sequence. Every variant names the offending leg, field or value.
#[derive(Debug, Clone, PartialEq)]
pub enum GaitError {
    /// The cycle duration is not a finite number in (0, [`MAX_CYCLE`](super::MAX_CYCLE)] seconds.
    InvalidCycle { cycle: f64 },
    /// A touchdown or liftoff phase (`which`) is NaN, infinite or outside [0, 1).
    InvalidPhase {
        leg: &'static str,
        which: &'static str,
        value: f64,
    },
    /// A leg's touchdown and liftoff phases coincide (within 1e-9), so it never stands.
    ZeroStance { leg: &'static str },
    /// The horizon is NaN, infinite, zero or negative.
    InvalidHorizon { horizon: f64 },
    /// The horizon spans more than [`MAX_CYCLES_IN_HORIZON`](super::MAX_CYCLES_IN_HORIZON) cycles.
    HorizonTooLong { horizon: f64, cycle: f64 },
    /// The start phase is NaN or infinite.
    InvalidStartPhase { phase: f64 },
    /// The minimum segment duration is NaN, infinite or negative.
    InvalidMinSegment { min_segment: f64 },
    /// A polygon option is out of its valid range.
    InvalidOption {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    /// A leg touches down more often in the horizon than footholds were given for it.
    NotEnoughFootholds {
        leg: &'static str,
        needed: usize,
        given: usize,
    },
    /// A foot position the sequence needs is NaN or infinite. `index` is `None` for the
    /// current foot position, `Some(k)` for the k-th foothold.
    NonFiniteFoot {
        leg: &'static str,
        index: Option<usize>,
    },
    /// A leg index out of 0..4 (LF, RF, LH, RH).
    NoSuchLeg { index: usize },
    /// No preset has this name.
    UnknownPreset { name: String },
    /// The text is not valid JSON.
    Json { message: String },
    /// The JSON document is not a quadcore gait file (wrong or missing `format`).
    UnknownFormat { found: String },
    /// The gait file's version is not one this code reads.
    UnsupportedVersion { found: String },
    /// A required field is missing from the gait file.
    MissingField { field: String },
    /// One of the four legs is missing from the gait file's `legs` object.
    MissingLeg { leg: String },
    /// The gait file holds a field this format does not define.
    UnknownField { field: String },
    /// A field of the gait file has the wrong JSON type.
    WrongType {
        field: String,
        expected: &'static str,
        found: String,
    },
}

impl fmt::Display for GaitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GaitError::InvalidCycle { cycle } => write!(
                f,
                "gait cycle duration {cycle} s is invalid: it must be a finite number of seconds \
                 greater than 0 and at most {} s",
                super::MAX_CYCLE
            ),
            GaitError::InvalidPhase { leg, which, value } => write!(
                f,
                "leg {leg} ({}): {which} phase {value} is invalid: phases are fractions of the \
                 cycle in [0, 1)",
                leg_long(leg)
            ),
            GaitError::ZeroStance { leg } => write!(
                f,
                "leg {leg} ({}): touchdown and liftoff phases are equal, so the leg would never \
                 be in stance",
                leg_long(leg)
            ),
            GaitError::InvalidHorizon { horizon } => write!(
                f,
                "horizon {horizon} s is invalid: it must be a finite duration greater than 0"
            ),
            GaitError::HorizonTooLong { horizon, cycle } => write!(
                f,
                "horizon {horizon} s spans more than {} gait cycles of {cycle} s",
                super::MAX_CYCLES_IN_HORIZON
            ),
            GaitError::InvalidStartPhase { phase } => {
                write!(
                    f,
                    "start phase {phase} is invalid: it must be a finite number"
                )
            }
            GaitError::InvalidMinSegment { min_segment } => write!(
                f,
                "minimum segment duration {min_segment} s is invalid: it must be finite and \
                 not negative"
            ),
            GaitError::InvalidOption {
                name,
                value,
                expected,
            } => write!(f, "polygon option {name} = {value} is invalid: {expected}"),
            GaitError::NotEnoughFootholds { leg, needed, given } => write!(
                f,
                "leg {leg} ({}) touches down {needed} time(s) in the horizon but {given} \
                 foothold(s) were given",
                leg_long(leg)
            ),
            GaitError::NonFiniteFoot { leg, index: None } => write!(
                f,
                "leg {leg} ({}): the current foot position is not finite",
                leg_long(leg)
            ),
            GaitError::NonFiniteFoot {
                leg,
                index: Some(k),
            } => write!(
                f,
                "leg {leg} ({}): foothold {k} is not finite",
                leg_long(leg)
            ),
            GaitError::NoSuchLeg { index } => write!(
                f,
                "there is no leg {index}: legs are 0 to 3 (LF, RF, LH, RH)"
            ),
            GaitError::UnknownPreset { name } => write!(
                f,
                "unknown gait preset {name:?}; known presets: {}",
                super::GaitPreset::ALL.map(|p| p.name()).join(", ")
            ),
            GaitError::Json { message } => write!(f, "gait file is not valid JSON: {message}"),
            GaitError::UnknownFormat { found } => write!(
                f,
                "not a quadcore gait file: \"format\" is {found}, expected \"{}\"",
                super::GAIT_FORMAT
            ),
            GaitError::UnsupportedVersion { found } => write!(
                f,
                "unsupported gait file version {found}; this code reads version {}",
                super::GAIT_FORMAT_VERSION
            ),
            GaitError::MissingField { field } => {
                write!(f, "gait file is missing the field \"{field}\"")
            }
            GaitError::MissingLeg { leg } => write!(
                f,
                "gait file is missing leg {leg} ({}) in \"legs\"",
                leg_long(leg)
            ),
            GaitError::UnknownField { field } => {
                write!(f, "gait file has an unknown field \"{field}\"")
            }
            GaitError::WrongType {
                field,
                expected,
                found,
            } => write!(
                f,
                "gait file field \"{field}\" must be {expected}, found {found}"
            ),
        }
    }
}

impl std::error::Error for GaitError {}
