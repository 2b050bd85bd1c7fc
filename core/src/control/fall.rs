//! The one rule by which a robot counts as fallen. The page, `quadctl sim`,
//! the agreement trials, the bridge, the robot emulator and the plan's
//! verdict all ask this rule; none keeps its own bounds.

use crate::model::Quadruped;
use crate::protocol::timing::{MAX_TILT_RAD, MIN_HEIGHT_FRACTION};

pub use crate::math::tilt;

/// Why a state counts as fallen, with the value and the bound it crossed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fall {
    /// The base is below `bound` (m).
    Low { height: f64, bound: f64 },
    /// The base is tilted beyond `bound` (rad).
    Tilted { tilt: f64, bound: f64 },
    /// The state holds a non-finite number.
    NotFinite,
    /// Something but a foot touches the ground (the body, a knee): known
    /// where the ground truth is, in the plant ([`crate::control::ClosedLoop::fall`]).
    BodyOnGround,
}

impl Fall {
    /// The rule's name, as logs and summaries print it.
    pub fn rule(&self) -> &'static str {
        match self {
            Fall::Low { .. } => "height",
            Fall::Tilted { .. } => "tilt",
            Fall::NotFinite => "not_finite",
            Fall::BodyOnGround => "body_contact",
        }
    }
}

impl std::fmt::Display for Fall {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fall::Low { height, bound } => write!(
                f,
                "the base height {height:.4} m is below the bound {bound:.4} m"
            ),
            Fall::Tilted { tilt, bound } => write!(
                f,
                "the base tilt {tilt:.4} rad ({:.2} deg) exceeds the bound {bound:.3} rad ({:.2} deg)",
                tilt.to_degrees(),
                bound.to_degrees()
            ),
            Fall::NotFinite => write!(f, "the base state holds a non-finite number"),
            Fall::BodyOnGround => write!(f, "the body (not a foot) touches the ground"),
        }
    }
}

/// The fall rule of one robot: the base below a share of the robot's own
/// standing height, or tilted beyond a fixed angle. Of the standing height,
/// so that it scales with the robot (a Solo-12 stands at 0.27 m, an ANYmal
/// at 0.55 m); the share and the angle are the link protocol's
/// (`protocol::timing`), which a firmware applies too.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FallRule {
    /// Base height below which the robot has fallen (m, above flat ground).
    pub min_base_height: f64,
    /// Tilt beyond which the robot has fallen (rad).
    pub max_tilt: f64,
}

impl FallRule {
    /// The rule for `robot` standing on `joints`.
    pub fn for_robot(robot: &Quadruped, joints: &[f64; 12]) -> Self {
        Self::for_standing_height(robot.standing_height(joints))
    }

    /// The rule for a robot whose base stands at `standing_height` (m).
    pub fn for_standing_height(standing_height: f64) -> Self {
        Self {
            min_base_height: f64::from(MIN_HEIGHT_FRACTION) * standing_height,
            max_tilt: f64::from(MAX_TILT_RAD),
        }
    }

    /// Whether the configuration `q` (base position, quaternion w x y z,
    /// joints) has fallen, and why. A NaN bound never judges a robot upright.
    pub fn judge(&self, q: &[f64]) -> Option<Fall> {
        if q.len() < 7 || !q[..7].iter().all(|x| x.is_finite()) {
            return Some(Fall::NotFinite);
        }
        self.judge_pose(q[2], tilt(q))
    }

    /// The same for a base height (m) and a tilt (rad) known otherwise (a
    /// plan's, an estimate's).
    pub fn judge_pose(&self, height: f64, tilt: f64) -> Option<Fall> {
        if !(height.is_finite() && tilt.is_finite()) {
            return Some(Fall::NotFinite);
        }
        // A NaN bound judges fallen: compared, it would judge nothing.
        if height < self.min_base_height || self.min_base_height.is_nan() {
            return Some(Fall::Low {
                height,
                bound: self.min_base_height,
            });
        }
        if tilt > self.max_tilt || self.max_tilt.is_nan() {
            return Some(Fall::Tilted {
                tilt,
                bound: self.max_tilt,
            });
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(z: f64, roll: f64) -> [f64; 19] {
        let mut q = [0.0; 19];
        q[2] = z;
        q[3] = (0.5 * roll).cos();
        q[4] = (0.5 * roll).sin();
        q
    }

    #[test]
    fn low_tilted_and_upright() {
        let rule = FallRule::for_standing_height(0.6);
        assert!((rule.min_base_height - 0.3).abs() < 1e-12);
        assert_eq!(rule.judge(&pose(0.55, 0.1)), None);
        assert!(matches!(
            rule.judge(&pose(0.29, 0.0)),
            Some(Fall::Low { .. })
        ));
        let t = rule.max_tilt + 0.05;
        match rule.judge(&pose(0.55, t)) {
            Some(Fall::Tilted { tilt, .. }) => assert!((tilt - t).abs() < 1e-9),
            other => panic!("{other:?}"),
        }
        assert_eq!(rule.judge(&pose(f64::NAN, 0.0)), Some(Fall::NotFinite));
        assert_eq!(rule.judge(&[0.0; 3]), Some(Fall::NotFinite));
    }

    #[test]
    fn a_nan_bound_judges_fallen() {
        let rule = FallRule::for_standing_height(f64::NAN);
        assert!(matches!(
            rule.judge(&pose(0.55, 0.0)),
            Some(Fall::Low { .. })
        ));
    }

    /// The tilt of a pure yaw is zero; of a roll, the roll.
    #[test]
    fn tilt_ignores_yaw() {
        let yaw = 1.2f64;
        let q = [
            0.0,
            0.0,
            0.5,
            (0.5 * yaw).cos(),
            0.0,
            0.0,
            (0.5 * yaw).sin(),
        ];
        assert!(tilt(&q).abs() < 1e-9);
        assert!((tilt(&pose(0.5, 0.3)) - 0.3).abs() < 1e-9);
    }
}
