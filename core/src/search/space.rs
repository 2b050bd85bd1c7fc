//! Which timings of a gait a search may change, and the map from the
//! optimizer's unit cube to gaits (docs/ALGORITHMS.md 11.1).
//!
//! A point is `z` in `[0, 1]^d`, one coordinate per free timing, in this
//! order: the cycle (when free), the four legs' duty factors (when free),
//! the touchdown phases of RF, LH and RH (when free). LF's touchdown stays
//! where the starting gait has it: moving every leg by the same phase is the
//! same gait entered elsewhere in its cycle, and a free LF would only make
//! the optimizer search a direction that changes nothing.

use serde::{Deserialize, Serialize};

use crate::gait::{wrap01, Gait, GaitError, LegPhases};

/// The shortest and longest duty factor a search may give a leg: a stance
/// shorter than a twentieth of the cycle bears no weight, and a leg always
/// in stance never swings.
pub const DUTY_LIMITS: [f64; 2] = [0.05, 0.95];

/// The search's freedom around a starting gait.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SearchSpace {
    /// The gait the search starts from: its timings where they are not
    /// free, and its own point ([`Self::start`]) in the first generation.
    #[serde(with = "gait_file")]
    pub base: Gait,
    /// Cycle bounds (s) when the cycle may change.
    pub cycle: Option<[f64; 2]>,
    /// Duty factor bounds, each leg on its own, when the duties may change.
    pub duty: Option<[f64; 2]>,
    /// How far (a fraction of the cycle, at most 0.5 = anywhere) each of RF,
    /// LH and RH may move its touchdown from the starting gait's, relative
    /// to LF, when the phases may change.
    pub phase: Option<f64>,
}

impl SearchSpace {
    /// The default freedom around `base` for the timings asked free: the
    /// cycle within 0.6 to 1.5 times its own, each duty within 0.2 of the
    /// range the legs have (inside [`DUTY_LIMITS`]), the phases 0.15 of the
    /// cycle either way. What `quadctl search` and the page start from.
    pub fn around(base: Gait, cycle: bool, duty: bool, phase: bool) -> SearchSpace {
        let [dmin, dmax] = DUTY_LIMITS;
        let duties = (0..4).map(|l| base.stance_fraction(l));
        let lo = duties.clone().fold(f64::INFINITY, f64::min);
        let hi = duties.fold(f64::NEG_INFINITY, f64::max);
        let c = base.cycle;
        SearchSpace {
            cycle: cycle.then(|| [0.6 * c, (1.5 * c).min(crate::gait::MAX_CYCLE)]),
            duty: duty.then(|| [(lo - 0.2).clamp(dmin, dmax), (hi + 0.2).clamp(dmin, dmax)]),
            phase: phase.then_some(0.15),
            base,
        }
    }

    /// Checks the bounds: a cycle within (0, [`crate::gait::MAX_CYCLE`]]
    /// with `lo <= hi`, duties within [`DUTY_LIMITS`], a phase range in
    /// (0, 0.5], and at least one timing free.
    pub fn validate(&self) -> Result<(), String> {
        self.base
            .validate()
            .map_err(|e| format!("the starting gait: {e}"))?;
        if let Some([lo, hi]) = self.cycle {
            let ok = lo.is_finite()
                && hi.is_finite()
                && lo > 0.0
                && lo <= hi
                && hi <= crate::gait::MAX_CYCLE;
            if !ok {
                return Err(format!(
                    "cycle bounds [{lo}, {hi}] s: need 0 < low <= high <= {} s",
                    crate::gait::MAX_CYCLE
                ));
            }
        }
        if let Some([lo, hi]) = self.duty {
            let [dmin, dmax] = DUTY_LIMITS;
            let ok = lo.is_finite() && hi.is_finite() && lo >= dmin && lo <= hi && hi <= dmax;
            if !ok {
                return Err(format!(
                    "duty bounds [{lo}, {hi}]: need {dmin} <= low <= high <= {dmax}"
                ));
            }
        }
        if let Some(r) = self.phase {
            if !(r.is_finite() && r > 0.0 && r <= 0.5) {
                return Err(format!("phase range {r}: need a fraction in (0, 0.5]"));
            }
        }
        if self.dimension() == 0 {
            return Err("no timing is free: allow the cycle, the duties or the phases".into());
        }
        Ok(())
    }

    /// How many numbers a point has.
    pub fn dimension(&self) -> usize {
        usize::from(self.cycle.is_some())
            + 4 * usize::from(self.duty.is_some())
            + 3 * usize::from(self.phase.is_some())
    }

    /// The starting gait's point: its own cycle and duties (clamped into the
    /// bounds), its own phases (the middle of each phase range).
    pub fn start(&self) -> Vec<f64> {
        let unit = |x: f64, [lo, hi]: [f64; 2]| {
            if hi > lo {
                ((x - lo) / (hi - lo)).clamp(0.0, 1.0)
            } else {
                0.5
            }
        };
        let mut z = Vec::with_capacity(self.dimension());
        if let Some(b) = self.cycle {
            z.push(unit(self.base.cycle, b));
        }
        if let Some(b) = self.duty {
            z.extend((0..4).map(|leg| unit(self.base.stance_fraction(leg), b)));
        }
        if self.phase.is_some() {
            z.extend([0.5; 3]);
        }
        z
    }

    /// The gait at point `z` (each coordinate clamped into [0, 1]), named
    /// after the starting gait. An error only where the timings make no
    /// gait, which the bounds of [`Self::validate`] rule out.
    pub fn gait(&self, z: &[f64]) -> Result<Gait, GaitError> {
        let mut it = z.iter().map(|x| {
            if x.is_finite() {
                x.clamp(0.0, 1.0)
            } else {
                0.5
            }
        });
        let mut take = || it.next().unwrap_or(0.5);
        let lerp = |t: f64, [lo, hi]: [f64; 2]| lo + t * (hi - lo);
        let cycle = match self.cycle {
            Some(b) => lerp(take(), b),
            None => self.base.cycle,
        };
        let duty: [f64; 4] = match self.duty {
            Some(b) => std::array::from_fn(|_| lerp(take(), b)),
            None => std::array::from_fn(|leg| self.base.stance_fraction(leg)),
        };
        let mut touchdown: [f64; 4] = std::array::from_fn(|leg| self.base.legs[leg].touchdown);
        if let Some(range) = self.phase {
            for t in touchdown.iter_mut().skip(1) {
                *t = wrap01(*t + (2.0 * take() - 1.0) * range);
            }
        }
        let legs = std::array::from_fn(|leg| {
            LegPhases::new(touchdown[leg], wrap01(touchdown[leg] + duty[leg]))
        });
        Gait::new(&self.base.name, cycle, legs)
    }
}

/// A gait as its gait file inside a serialized struct.
mod gait_file {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    use crate::gait::Gait;

    pub fn serialize<S: Serializer>(gait: &Gait, s: S) -> Result<S::Ok, S::Error> {
        let v: serde_json::Value =
            serde_json::from_str(&gait.to_json()).map_err(serde::ser::Error::custom)?;
        v.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Gait, D::Error> {
        let v = serde_json::Value::deserialize(d)?;
        Gait::from_json(&v.to_string()).map_err(serde::de::Error::custom)
    }
}

pub(crate) use gait_file::{deserialize as gait_from_value, serialize as gait_to_value};
