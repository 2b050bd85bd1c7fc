//! What scoring a gait variant takes and gives (docs/ALGORITHMS.md 11.3):
//! its settings, the variant, its result. The verdict first, then the
//! closed loop with sensor noise on the state estimate and a push, then
//! pushes of growing size at three phases of the cycle ([`super::evaluation`]
//! runs them).
//!
//! Every number comes from the plant: the velocity reached, the joints'
//! mechanical work ([`crate::control::ClosedLoop::joint_work`]), the ground
//! forces where the feet stand. The verdict only decides whether a variant
//! is worth simulating.

use serde::{Deserialize, Serialize};

use super::space::{gait_from_value, gait_to_value};
use crate::assess::TrialSettings;
use crate::gait::Gait;

/// How a variant is simulated and scored.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvaluationSettings {
    /// Standing before the walk (s).
    pub stand_s: f64,
    /// Walking at the command (s).
    pub walk_s: f64,
    /// The last part of the walk over which velocity, cost of transport and
    /// CoP margin are measured (s).
    pub measured_s: f64,
    /// Control rate (Hz).
    pub control_rate: f64,
    /// Per axis the reached velocity may miss the command by
    /// `relative_tolerance * |command| + absolute_tolerance` (m/s, rad/s).
    pub relative_tolerance: f64,
    pub absolute_tolerance: f64,
    /// The sensors read with the real robot's noise and the controller sees
    /// the state estimate (else the plant's true state).
    pub sensor_noise: bool,
    /// The walk's own push: the lateral velocity it gives the whole robot
    /// (m/s; the impulse is this times the mass), 0 for none.
    pub push_speed: f64,
    /// When in the walk it comes (s from the walk's start).
    pub push_at: f64,
    /// How long any push lasts (s).
    pub push_duration: f64,
    /// Push margin: the bisection's steps per phase (0: no margin measured).
    pub margin_probes: usize,
    /// The largest lateral velocity change the margin tries (m/s).
    pub margin_max_speed: f64,
    /// How long after a probe's push the robot must stay up (s).
    pub probe_s: f64,
    /// Only variants the verdict calls feasible are simulated.
    pub filter_by_verdict: bool,
}

impl Default for EvaluationSettings {
    fn default() -> Self {
        Self {
            stand_s: 1.0,
            walk_s: 9.0,
            measured_s: 4.0,
            control_rate: 400.0,
            // The agreement trials' tolerance: one rule for "walks the command".
            relative_tolerance: TrialSettings::default().relative_tolerance,
            absolute_tolerance: TrialSettings::default().absolute_tolerance,
            sensor_noise: true,
            push_speed: 0.2,
            push_at: 3.0,
            push_duration: 0.1,
            margin_probes: 4,
            margin_max_speed: 1.0,
            probe_s: 2.0,
            filter_by_verdict: true,
        }
    }
}

impl EvaluationSettings {
    /// Short walks and one margin probe: for tests and quick looks.
    pub fn quick() -> Self {
        Self {
            walk_s: 4.0,
            measured_s: 2.0,
            push_at: 1.0,
            margin_probes: 1,
            probe_s: 1.0,
            ..Self::default()
        }
    }

    pub fn validate(&self) -> Result<(), String> {
        let positive = |x: f64| x.is_finite() && x > 0.0;
        let ok = self.stand_s.is_finite()
            && self.stand_s >= 0.0
            && positive(self.walk_s)
            && positive(self.measured_s)
            && self.measured_s <= self.walk_s
            && positive(self.control_rate)
            && self.relative_tolerance.is_finite()
            && self.relative_tolerance >= 0.0
            && self.absolute_tolerance.is_finite()
            && self.absolute_tolerance >= 0.0
            && self.push_speed.is_finite()
            && self.push_speed >= 0.0
            && self.push_at.is_finite()
            && self.push_at >= 0.0
            && positive(self.push_duration)
            && self.margin_max_speed.is_finite()
            && self.margin_max_speed >= 0.0
            && positive(self.probe_s)
            && self.margin_probes <= 32;
        if ok {
            Ok(())
        } else {
            Err(format!("invalid evaluation settings: {self:?}"))
        }
    }

    pub(super) fn trial(&self) -> TrialSettings {
        TrialSettings {
            relative_tolerance: self.relative_tolerance,
            absolute_tolerance: self.absolute_tolerance,
            ..TrialSettings::default()
        }
    }
}

/// The objective of a variant the verdict ruled out (not simulated).
pub const OBJECTIVE_INFEASIBLE: f64 = 1000.0;
/// Objectives of simulated variants that do not walk start here; those
/// that fell add the share of the walk they missed, so the optimizer still
/// learns which of the failures came closer.
pub const OBJECTIVE_FELL: f64 = 200.0;
/// Objectives of variants that stayed up but missed the command start here.
pub const OBJECTIVE_UNTRACKED: f64 = 100.0;

/// A variant: a point of the search space and its gait.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Variant {
    /// The variant's number within its search (0, 1, 2, ... in proposal order).
    pub id: usize,
    pub generation: usize,
    /// Its point in the unit cube ([`super::SearchSpace::gait`]).
    pub z: Vec<f64>,
    #[serde(serialize_with = "gait_to_value", deserialize_with = "gait_from_value")]
    pub gait: Gait,
}

/// What the evaluation of one variant found; one line of a search's
/// results file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VariantResult {
    pub id: usize,
    pub generation: usize,
    /// The variant's gait file.
    #[serde(serialize_with = "gait_to_value", deserialize_with = "gait_from_value")]
    pub gait: Gait,
    /// The verdict said feasible, and the kinds of its reasons.
    pub feasible: bool,
    pub reasons: Vec<String>,
    /// Whether the closed loop ran (not when the verdict filtered it out).
    pub simulated: bool,
    /// No fall, no loop error, every axis of the command tracked.
    pub walks: bool,
    /// Time of the fall, from the start of the trial (s).
    pub fell_at: Option<f64>,
    /// Mean velocity over the measured window (heading frame m/s, rad/s).
    pub reached: [f64; 3],
    pub error: Option<String>,
    /// Joint work over weight times distance, over the measured window:
    /// `sum |tau qdot| dt / (m g d)`, `d` the planar path length.
    pub cost_of_transport: Option<f64>,
    /// Mean mechanical power of the joints over the measured window (W).
    pub mean_power: Option<f64>,
    /// The largest lateral impulse survived (N s), the least over the three
    /// phases, and each phase's.
    pub push_margin: Option<f64>,
    pub push_margins: Vec<f64>,
    /// Mean signed distance of the measured centre of pressure inside the
    /// support of the feet in contact (m, positive inside), over the
    /// measured window's stance instants.
    pub cop_margin: Option<f64>,
    /// What the optimizer minimizes: the cost of transport of a walking
    /// variant, else a penalty ([`OBJECTIVE_INFEASIBLE`], [`OBJECTIVE_FELL`],
    /// [`OBJECTIVE_UNTRACKED`]).
    pub objective: f64,
    /// Scored over several commands ([`evaluate_over`]): each command's own
    /// scores, in order, up to the first at which the variant does not walk
    /// (empty for one command).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub per_command: Vec<CommandScore>,
}

/// A variant's scores at one of several commands ([`evaluate_over`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CommandScore {
    pub command: [f64; 3],
    pub feasible: bool,
    pub walks: bool,
    pub fell_at: Option<f64>,
    pub reached: [f64; 3],
    pub cost_of_transport: Option<f64>,
    pub push_margin: Option<f64>,
    pub objective: f64,
}
