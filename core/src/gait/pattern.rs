//! Gait patterns: cycle duration and per-leg touchdown / liftoff phases (docs/ALGORITHMS.md 2.1),
//! the published presets (the same section) and the versioned JSON gait file.
//!
//! # Phases
//!
//! A phase is a fraction of the gait cycle in [0, 1). Leg `i` (order LF, RF, LH, RH) is in
//! stance on the cyclic interval `[touchdown, liftoff)`, which wraps past 1 when
//! `liftoff < touchdown`, and in swing on `[liftoff, touchdown)`. At its touchdown phase a leg is
//! in stance, at its liftoff phase in swing.
//!
//! # Gait file (format `quadcore-gait`, version 1)
//!
//! ```json
//! {
//!   "format": "quadcore-gait",
//!   "version": 1,
//!   "name": "trot",
//!   "cycle_s": 0.8,
//!   "legs": {
//!     "LF": { "touchdown": 0.0, "liftoff": 0.5 },
//!     "RF": { "touchdown": 0.5, "liftoff": 0.0 },
//!     "LH": { "touchdown": 0.5, "liftoff": 0.0 },
//!     "RH": { "touchdown": 0.0, "liftoff": 0.5 }
//!   }
//! }
//! ```
//!
//! All five top-level fields, all four legs and both phases of each leg are required; any other
//! field is an error, as is a `format` other than `"quadcore-gait"` or a `version` other than 1
//! (checked first, so a newer file reports its version rather than an unknown field). Numbers
//! are JSON numbers (so NaN and infinities cannot be written); `cycle_s` is in seconds.
//! [`Gait::from_json`] runs [`Gait::validate`]. [`Gait::to_json`] writes the shortest decimal
//! that reads back to the same `f64`, so a round trip is exact.

use serde::Serialize;
use serde_json::{Map, Value};

use super::error::{leg_name, GaitError};

/// Longest accepted gait cycle, in seconds. Anything slower is taken for a unit mistake.
pub const MAX_CYCLE: f64 = 10.0;
/// Touchdown and liftoff closer than this (in phase) count as equal: a zero-length stance.
pub const PHASE_TOLERANCE: f64 = 1e-9;
/// Value of the `format` field of a gait file.
pub const GAIT_FORMAT: &str = "quadcore-gait";
/// The gait file version this code writes and reads.
pub const GAIT_FORMAT_VERSION: u64 = 1;

/// Cycles from phase `from` to the next phase `to` strictly after it, in
/// (0, 1]: the same phase is a whole cycle on.
fn cycles_after(from: f64, to: f64) -> f64 {
    let d = wrap01(to - from);
    if d < 1e-9 {
        1.0
    } else {
        d
    }
}

/// Wraps a phase into [0, 1) (`rem_euclid` can round up to exactly 1 for tiny negatives).
pub(crate) fn wrap01(x: f64) -> f64 {
    let r = x.rem_euclid(1.0);
    if r >= 1.0 {
        0.0
    } else {
        r
    }
}

/// Touchdown and liftoff phase of one leg, fractions of the cycle in [0, 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegPhases {
    pub touchdown: f64,
    pub liftoff: f64,
}

impl LegPhases {
    pub const fn new(touchdown: f64, liftoff: f64) -> Self {
        Self { touchdown, liftoff }
    }
}

/// A stretch of the cycle over which the same legs are in stance ([`Gait::stance_intervals`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StanceInterval {
    /// Phase where it starts, in [0, 1).
    pub start: f64,
    /// Its length as a fraction of the cycle.
    pub length: f64,
    /// Which legs (LF, RF, LH, RH) are down.
    pub stance: [bool; 4],
}

/// A periodic gait: cycle duration and, per leg (LF, RF, LH, RH), its stance interval.
#[derive(Clone, Debug, PartialEq)]
pub struct Gait {
    pub name: String,
    /// Cycle (stride) duration in seconds.
    pub cycle: f64,
    pub legs: [LegPhases; 4],
}

/// The preset gaits of docs/ALGORITHMS.md 2.1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum GaitPreset {
    StaticWalk,
    Trot,
    FlyingTrot,
    Pace,
    Bound,
    Pronk,
    Gallop,
}

impl GaitPreset {
    pub const ALL: [GaitPreset; 7] = [
        GaitPreset::StaticWalk,
        GaitPreset::Trot,
        GaitPreset::FlyingTrot,
        GaitPreset::Pace,
        GaitPreset::Bound,
        GaitPreset::Pronk,
        GaitPreset::Gallop,
    ];

    /// The snake_case name, also the name of the preset's [`Gait`].
    pub fn name(self) -> &'static str {
        match self {
            GaitPreset::StaticWalk => "static_walk",
            GaitPreset::Trot => "trot",
            GaitPreset::FlyingTrot => "flying_trot",
            GaitPreset::Pace => "pace",
            GaitPreset::Bound => "bound",
            GaitPreset::Pronk => "pronk",
            GaitPreset::Gallop => "gallop",
        }
    }

    /// The preset that `gait` is, name and all (a preset edited, or renamed, is none).
    pub fn of(gait: &Gait) -> Option<GaitPreset> {
        GaitPreset::ALL
            .into_iter()
            .find(|p| Gait::preset(*p) == *gait)
    }

    /// The preset with this snake_case name (surrounding white space and ASCII case ignored).
    pub fn from_name(name: &str) -> Result<GaitPreset, GaitError> {
        let key = name.trim();
        GaitPreset::ALL
            .into_iter()
            .find(|p| p.name().eq_ignore_ascii_case(key))
            .ok_or_else(|| GaitError::UnknownPreset {
                name: name.to_string(),
            })
    }
}

impl std::str::FromStr for GaitPreset {
    type Err = GaitError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        GaitPreset::from_name(s)
    }
}

const fn lp(touchdown: f64, liftoff: f64) -> LegPhases {
    LegPhases::new(touchdown, liftoff)
}

impl Gait {
    /// A gait, validated.
    pub fn new(name: &str, cycle: f64, legs: [LegPhases; 4]) -> Result<Gait, GaitError> {
        let g = Gait {
            name: name.to_string(),
            cycle,
            legs,
        };
        g.validate()?;
        Ok(g)
    }

    /// The preset gaits, with the published ANYmal stride durations and swing fractions
    /// (docs/ALGORITHMS.md 2.1; duty factor = 1 - swing fraction):
    ///
    /// | preset        | cycle  | duty | legs                                                   |
    /// |---------------|--------|------|--------------------------------------------------------|
    /// | `static_walk` | 1.0 s  | 0.8  | one leg swings at a time, LH, LF, RH, RF, swings 0.2 of the cycle starting at 0, 0.25, 0.5, 0.75, so four-leg support phases of 0.05 s separate them |
    /// | `trot`        | 0.8 s  | 0.5  | LF+RH stance [0, 0.5), RF+LH [0.5, 1)                  |
    /// | `flying_trot` | 0.69 s | 0.35 | LF+RH [0, 0.35), RF+LH [0.5, 0.85): two flights        |
    /// | `pace`        | 0.95 s | 0.6  | LF+LH [0, 0.6), RF+RH [0.5, 0.1): double support       |
    /// | `bound`       | 0.4 s  | 0.4  | LF+RF [0, 0.4), LH+RH [0.5, 0.9): two flights          |
    /// | `pronk`       | 0.5 s  | 0.6  | all four [0, 0.6), flight [0.6, 1)                     |
    /// | `gallop`      | 0.4 s  | 0.38 | rotary gallop LH [0, 0.38), RH [0.1, 0.48), RF [0.5, 0.88), LF [0.6, 0.98): two flights |
    ///
    /// The gallop is the rotary (dog / cheetah) gallop: the footfalls go round the body,
    /// LH, RH, RF, LF, the hind pair and the fore pair each 0.1 cycle (40 ms) apart, a short
    /// flight (0.02 cycle) after each pair. Its timings are this project's choice (no ANYmal
    /// figures exist), made for what the default robot (49 kg, 80 N m knees) carries. Over a
    /// cycle the feet's vertical impulse is `m g T`, shared by four stances of `duty T`: each
    /// foot averages `m g / (4 duty)` in stance, 0.83 mg (about 400 N) at duty 0.3, all that
    /// the knees hold at the standing bend, so the earlier 0.45 s / duty 0.3 gallop collapsed
    /// in its first strides (as it still does with this cycle and lead). At duty 0.38 it is
    /// 0.66 mg (about 320 N), near the bound's 0.625 mg. Measured in the plant, 20 s from
    /// standing (with `PlannerSettings::single_foot_support_growth` 0.1): 0 to 0.8 m/s gallop
    /// (min height 0.45 m, max tilt 0.38 rad), 0.9 falls; at 0.5 m/s duty 0.35 tips over and
    /// 0.3 collapses; duty 0.4 with a lead of 0.08 (flights of
    /// 0.02) or 0.1 (none) also gallops.
    pub fn preset(p: GaitPreset) -> Gait {
        let (cycle, legs) = match p {
            // LF, RF, LH, RH
            GaitPreset::StaticWalk => (
                1.0,
                [lp(0.45, 0.25), lp(0.95, 0.75), lp(0.2, 0.0), lp(0.7, 0.5)],
            ),
            GaitPreset::Trot => (
                0.8,
                [lp(0.0, 0.5), lp(0.5, 0.0), lp(0.5, 0.0), lp(0.0, 0.5)],
            ),
            GaitPreset::FlyingTrot => (
                0.69,
                [lp(0.0, 0.35), lp(0.5, 0.85), lp(0.5, 0.85), lp(0.0, 0.35)],
            ),
            GaitPreset::Pace => (
                0.95,
                [lp(0.0, 0.6), lp(0.5, 0.1), lp(0.0, 0.6), lp(0.5, 0.1)],
            ),
            GaitPreset::Bound => (
                0.4,
                [lp(0.0, 0.4), lp(0.0, 0.4), lp(0.5, 0.9), lp(0.5, 0.9)],
            ),
            GaitPreset::Pronk => (0.5, [lp(0.0, 0.6); 4]),
            GaitPreset::Gallop => (
                0.4,
                [lp(0.6, 0.98), lp(0.5, 0.88), lp(0.0, 0.38), lp(0.1, 0.48)],
            ),
        };
        Gait {
            name: p.name().to_string(),
            cycle,
            legs,
        }
    }

    /// Checks the cycle (finite, in (0, [`MAX_CYCLE`]]), every phase (finite, in [0, 1)) and
    /// that every leg has a stance of non-zero length. The first problem found is returned.
    pub fn validate(&self) -> Result<(), GaitError> {
        if !self.cycle.is_finite() || self.cycle <= 0.0 || self.cycle > MAX_CYCLE {
            return Err(GaitError::InvalidCycle { cycle: self.cycle });
        }
        for (i, l) in self.legs.iter().enumerate() {
            for (which, value) in [("touchdown", l.touchdown), ("liftoff", l.liftoff)] {
                if !value.is_finite() || !(0.0..1.0).contains(&value) {
                    return Err(GaitError::InvalidPhase {
                        leg: leg_name(i),
                        which,
                        value,
                    });
                }
            }
            let s = wrap01(l.liftoff - l.touchdown);
            if s < PHASE_TOLERANCE {
                return Err(GaitError::ZeroStance { leg: leg_name(i) });
            }
        }
        Ok(())
    }

    /// Fraction of the cycle leg `leg` spends in stance (0 for a leg index out of range).
    pub fn stance_fraction(&self, leg: usize) -> f64 {
        match self.legs.get(leg) {
            Some(l) => wrap01(l.liftoff - l.touchdown),
            None => 0.0,
        }
    }

    /// Duty factor of leg `leg`: stance duration over cycle duration (same as
    /// [`stance_fraction`](Self::stance_fraction)).
    pub fn duty_factor(&self, leg: usize) -> f64 {
        self.stance_fraction(leg)
    }

    /// Position of `phase` in the cycle relative to the leg's touchdown, in [0, 1).
    fn since_touchdown(&self, leg: usize, phase: f64) -> Option<(f64, f64)> {
        let l = self.legs.get(leg)?;
        if !phase.is_finite() || !l.touchdown.is_finite() || !l.liftoff.is_finite() {
            return None;
        }
        let d = wrap01(wrap01(phase) - wrap01(l.touchdown));
        Some((d, self.stance_fraction(leg)))
    }

    /// Whether leg `leg` is in stance at `phase` (any finite phase, taken modulo 1). False for a
    /// leg index out of range or a non-finite phase.
    pub fn in_stance(&self, leg: usize, phase: f64) -> bool {
        matches!(self.since_touchdown(leg, phase), Some((d, s)) if d < s)
    }

    /// Progress in [0, 1) through the current stance of leg `leg` at `phase`, `None` in swing.
    pub fn stance_phase(&self, leg: usize, phase: f64) -> Option<f64> {
        match self.since_touchdown(leg, phase)? {
            (d, s) if d < s => Some((d / s).clamp(0.0, 1.0)),
            _ => None,
        }
    }

    /// Progress in [0, 1) through the current swing of leg `leg` at `phase`, `None` in stance.
    pub fn swing_phase(&self, leg: usize, phase: f64) -> Option<f64> {
        match self.since_touchdown(leg, phase)? {
            (d, s) if d >= s && s < 1.0 => Some(((d - s) / (1.0 - s)).clamp(0.0, 1.0)),
            _ => None,
        }
    }

    /// Number of legs in stance at `phase`.
    pub fn stance_count(&self, phase: f64) -> usize {
        (0..4).filter(|&i| self.in_stance(i, phase)).count()
    }

    /// Whether some phase of the cycle has no leg in stance. Exact: the stance set only changes
    /// at the eight event phases (see [`Self::stance_intervals`]).
    pub fn has_flight_phase(&self) -> bool {
        let finite = self
            .legs
            .iter()
            .all(|l| l.touchdown.is_finite() && l.liftoff.is_finite());
        let (intervals, n) = self.stance_intervals();
        finite && intervals[..n].iter().any(|i| i.stance == [false; 4])
    }

    /// The cycle cut at its event phases into the intervals over which the set of legs in
    /// stance stays the same, in phase order from the first event: the first `n` of the array
    /// (empty intervals left out; one interval over the whole cycle for a gait without finite
    /// events). Allocation-free: the control loop asks this on its ticks.
    pub fn stance_intervals(&self) -> ([StanceInterval; 8], usize) {
        let mut phases = [0.0; 8];
        let mut count = 0;
        for p in self.legs.iter().flat_map(|l| [l.touchdown, l.liftoff]) {
            if p.is_finite() {
                phases[count] = wrap01(p);
                count += 1;
            }
        }
        let phases = &mut phases[..count];
        phases.sort_by(f64::total_cmp);
        let mut out = [StanceInterval {
            start: 0.0,
            length: 1.0,
            stance: [false; 4],
        }; 8];
        if phases.is_empty() {
            out[0].stance = std::array::from_fn(|l| self.in_stance(l, 0.0));
            return (out, 1);
        }
        let mut n = 0;
        for k in 0..phases.len() {
            let a = phases[k];
            let b = phases.get(k + 1).copied().unwrap_or(phases[0] + 1.0);
            if b - a >= 1e-9 {
                let mid = wrap01(0.5 * (a + b));
                out[n] = StanceInterval {
                    start: a,
                    length: b - a,
                    stance: std::array::from_fn(|l| self.in_stance(l, mid)),
                };
                n += 1;
            }
        }
        (out, n)
    }

    /// The phase a walk from standing starts at: the liftoff that opens the
    /// longest stretch of the cycle without another liftoff (the first of
    /// equals). The walk starts on four feet and each leg stays down until its
    /// own first liftoff ([`Gait::first_liftoffs`]; docs/ALGORITHMS.md 7.3), so
    /// from here the body has the longest time on four feet before a foot
    /// leaves: the time to put its CoM where the gait's first support needs it
    /// (the pace's sway onto one side's pair, a bound's pitch, a pronk's
    /// launch). Entered where the most legs stand instead, the legs in swing
    /// there lifted at once: an ANYmal C gallop whose three-legged interval
    /// lasted a thousandth of its cycle stood on one foot at once and fell
    /// 0.43 s into the walk, and Go1's pace in place had 0.05 s to start its
    /// sway and fell sideways 0.85 s in.
    pub fn entry_phase(&self) -> f64 {
        let lifts: [f64; 4] = std::array::from_fn(|leg| wrap01(self.legs[leg].liftoff));
        let mut best = (lifts[0], -1.0);
        for &a in &lifts {
            let gap = lifts
                .iter()
                .map(|&b| cycles_after(a, b))
                .fold(1.0, f64::min);
            if gap > best.1 + 1e-9 || (gap > best.1 - 1e-9 && a < best.0) {
                best = (a, gap);
            }
        }
        best.0
    }

    /// For a walk from standing started at `phase`: each leg's first liftoff,
    /// in cycles from `phase` (in (0, 1]; a leg lifting at `phase` itself
    /// lifts a cycle later). Until then the leg stays down, whatever the
    /// gait's clock says: a foot that the clock has in swing at the start
    /// skips that swing rather than leave the ground at once.
    pub fn first_liftoffs(&self, phase: f64) -> [f64; 4] {
        std::array::from_fn(|leg| cycles_after(phase, self.legs[leg].liftoff))
    }

    /// The gait as a version-1 gait file (see the module docs). Non-finite numbers, which only
    /// an invalid gait holds, are written as `null` and rejected when read back.
    pub fn to_json(&self) -> String {
        #[derive(Serialize)]
        struct FilePhases {
            touchdown: f64,
            liftoff: f64,
        }
        #[derive(Serialize)]
        #[allow(non_snake_case)]
        struct FileLegs {
            LF: FilePhases,
            RF: FilePhases,
            LH: FilePhases,
            RH: FilePhases,
        }
        #[derive(Serialize)]
        struct File<'a> {
            format: &'a str,
            version: u64,
            name: &'a str,
            cycle_s: f64,
            legs: FileLegs,
        }
        let p = |i: usize| FilePhases {
            touchdown: self.legs[i].touchdown,
            liftoff: self.legs[i].liftoff,
        };
        let file = File {
            format: GAIT_FORMAT,
            version: GAIT_FORMAT_VERSION,
            name: &self.name,
            cycle_s: self.cycle,
            legs: FileLegs {
                LF: p(0),
                RF: p(1),
                LH: p(2),
                RH: p(3),
            },
        };
        // Serializing plain structs of strings and f64 cannot fail.
        serde_json::to_string_pretty(&file).unwrap_or_default()
    }

    /// Reads a version-1 gait file (see the module docs) and validates the gait.
    pub fn from_json(text: &str) -> Result<Gait, GaitError> {
        let value: Value = serde_json::from_str(text).map_err(|e| GaitError::Json {
            message: e.to_string(),
        })?;
        let obj = as_object(&value, "(document)")?;
        match obj.get("format") {
            None => {
                return Err(GaitError::MissingField {
                    field: "format".into(),
                })
            }
            Some(Value::String(s)) if s == GAIT_FORMAT => {}
            Some(other) => {
                return Err(GaitError::UnknownFormat {
                    found: short_json(other),
                })
            }
        }
        match obj.get("version") {
            None => {
                return Err(GaitError::MissingField {
                    field: "version".into(),
                })
            }
            Some(Value::Number(n)) if n.as_u64() == Some(GAIT_FORMAT_VERSION) => {}
            Some(other) => {
                return Err(GaitError::UnsupportedVersion {
                    found: short_json(other),
                })
            }
        }
        check_fields(obj, "", &["format", "version", "name", "cycle_s", "legs"])?;
        let name = match required(obj, "", "name")? {
            Value::String(s) => s.clone(),
            other => {
                return Err(GaitError::WrongType {
                    field: "name".into(),
                    expected: "a string",
                    found: describe(other),
                })
            }
        };
        let cycle = number(required(obj, "", "cycle_s")?, "cycle_s")?;
        let legs_obj = as_object(required(obj, "", "legs")?, "legs")?;
        let names = ["LF", "RF", "LH", "RH"];
        check_fields(legs_obj, "legs.", &names)?;
        let mut legs = [LegPhases::new(0.0, 0.0); 4];
        for (i, leg) in names.iter().enumerate() {
            let path = format!("legs.{leg}");
            let l = legs_obj.get(*leg).ok_or_else(|| GaitError::MissingLeg {
                leg: (*leg).to_string(),
            })?;
            let l = as_object(l, &path)?;
            let prefix = format!("{path}.");
            check_fields(l, &prefix, &["touchdown", "liftoff"])?;
            let td = number(
                required(l, &prefix, "touchdown")?,
                &format!("{prefix}touchdown"),
            )?;
            let lo = number(
                required(l, &prefix, "liftoff")?,
                &format!("{prefix}liftoff"),
            )?;
            legs[i] = LegPhases::new(td, lo);
        }
        let g = Gait { name, cycle, legs };
        g.validate()?;
        Ok(g)
    }
}

/// The JSON text of a value, cut to 80 characters, for error messages.
fn short_json(v: &Value) -> String {
    cut(v.to_string())
}

fn cut(s: String) -> String {
    if s.len() > 80 {
        let mut end = 77;
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        format!("{}...", &s[..end])
    } else {
        s
    }
}

/// A short description of a JSON value for error messages.
fn describe(v: &Value) -> String {
    let s = match v {
        Value::Null => "null".to_string(),
        Value::Bool(b) => format!("the boolean {b}"),
        Value::Number(n) => format!("the number {n}"),
        Value::String(s) => format!("the string {s:?}"),
        Value::Array(_) => "an array".to_string(),
        Value::Object(_) => "an object".to_string(),
    };
    cut(s)
}

fn as_object<'a>(v: &'a Value, field: &str) -> Result<&'a Map<String, Value>, GaitError> {
    v.as_object().ok_or_else(|| GaitError::WrongType {
        field: field.to_string(),
        expected: "an object",
        found: describe(v),
    })
}

fn required<'a>(
    obj: &'a Map<String, Value>,
    prefix: &str,
    key: &str,
) -> Result<&'a Value, GaitError> {
    obj.get(key).ok_or_else(|| GaitError::MissingField {
        field: format!("{prefix}{key}"),
    })
}

fn check_fields(obj: &Map<String, Value>, prefix: &str, known: &[&str]) -> Result<(), GaitError> {
    match obj.keys().find(|k| !known.contains(&k.as_str())) {
        Some(k) => Err(GaitError::UnknownField {
            field: format!("{prefix}{k}"),
        }),
        None => Ok(()),
    }
}

fn number(v: &Value, field: &str) -> Result<f64, GaitError> {
    match v.as_f64() {
        Some(x) if v.is_number() => Ok(x),
        _ => Err(GaitError::WrongType {
            field: field.to_string(),
            expected: "a number",
            found: describe(v),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap01_stays_below_one() {
        assert_eq!(wrap01(-1e-20), 0.0);
        assert_eq!(wrap01(1.0), 0.0);
        assert!((wrap01(-0.25) - 0.75).abs() < 1e-15);
        assert!(wrap01(f64::NAN).is_nan());
    }

    #[test]
    fn stance_boundaries_follow_the_convention() {
        let g = Gait::preset(GaitPreset::Trot);
        // LF: stance [0, 0.5)
        assert!(g.in_stance(0, 0.0));
        assert!(g.in_stance(0, 0.4999));
        assert!(!g.in_stance(0, 0.5));
        // RF: stance [0.5, 1) wrapping to 0
        assert!(g.in_stance(1, 0.5));
        assert!(!g.in_stance(1, 0.0));
        assert!(g.in_stance(1, -0.25)); // = 0.75
        assert!(!g.in_stance(7, 0.1));
        assert!(!g.in_stance(0, f64::NAN));
        assert_eq!(g.stance_phase(0, 0.25), Some(0.5));
        assert_eq!(g.swing_phase(0, 0.75), Some(0.5));
        assert_eq!(g.swing_phase(0, 0.25), None);
        assert_eq!(g.stance_phase(0, 0.75), None);
    }

    #[test]
    fn wrapping_stance_phase() {
        let g = Gait::new(
            "w",
            1.0,
            [lp(0.9, 0.1), lp(0.0, 0.5), lp(0.0, 0.5), lp(0.0, 0.5)],
        )
        .expect("valid");
        assert!((g.duty_factor(0) - 0.2).abs() < 1e-12);
        assert!((g.stance_phase(0, 0.0).expect("stance") - 0.5).abs() < 1e-12);
        assert!((g.swing_phase(0, 0.5).expect("swing") - 0.5).abs() < 1e-12);
    }

    #[test]
    fn validate_names_the_leg() {
        let mut g = Gait::preset(GaitPreset::Trot);
        g.legs[2].liftoff = g.legs[2].touchdown;
        let e = g.validate().expect_err("zero stance");
        assert_eq!(e, GaitError::ZeroStance { leg: "LH" });
        assert!(e.to_string().contains("LH"));
    }
}
