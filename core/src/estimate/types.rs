//! Inputs, parameters, outputs and errors of the state estimator.

use nalgebra::{UnitQuaternion, Vector3};

use crate::model::spatial::quat_to_matrix;

/// Dimension of the filter state `[p; v; f_LF; f_RF; f_LH; f_RH]`.
pub const STATE_DIM: usize = 18;
/// Index of the base position (3) in the state.
pub const STATE_POSITION: usize = 0;
/// Index of the base linear velocity (3) in the state.
pub const STATE_VELOCITY: usize = 3;

/// Index of foot `k`'s position (3) in the state (`k` in LF, RF, LH, RH order).
#[inline]
pub const fn state_foot(k: usize) -> usize {
    6 + 3 * k
}

/// Standard gravity along -z of I (docs/ALGORITHMS.md section 0).
pub const GRAVITY: f64 = 9.81;

/// One sample of the sensors, everything at the same instant.
///
/// Filled from the robot's drivers, or from a simulator with
/// [`EstimatorInput::from_generalized`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorInput {
    /// Time since the previous sample, s (> 0, at most [`EstimatorParams::max_dt`]).
    pub dt: f64,
    /// The IMU's attitude estimate, base to I, Hamilton (w, x, y, z); need not
    /// be exactly unit (it is normalized), must not be zero.
    pub imu_orientation: [f64; 4],
    /// Gyro: base angular velocity in the base frame, rad/s.
    pub imu_angular_velocity: Vector3<f64>,
    /// Accelerometer: specific force in the base frame, m/s^2 (at rest, level:
    /// +9.81 along base z).
    pub imu_linear_acceleration: Vector3<f64>,
    /// Joint encoders, canonical order (LF, RF, LH, RH x HAA, HFE, KFE), rad.
    pub joint_positions: [f64; 12],
    /// Joint rates, same order, rad/s.
    pub joint_velocities: [f64; 12],
    /// Foot contact flags, LF, RF, LH, RH.
    pub contacts: [bool; 4],
}

impl Default for EstimatorInput {
    /// Standing still and level, all feet in contact, `dt` = 0 (set it).
    fn default() -> Self {
        Self {
            dt: 0.0,
            imu_orientation: [1.0, 0.0, 0.0, 0.0],
            imu_angular_velocity: Vector3::zeros(),
            imu_linear_acceleration: Vector3::new(0.0, 0.0, GRAVITY),
            joint_positions: [0.0; 12],
            joint_velocities: [0.0; 12],
            contacts: [true; 4],
        }
    }
}

impl EstimatorInput {
    /// Ideal sensors from a simulator's generalized state: `q` (19) and `u`
    /// (18) in the project's conventions, the base's linear acceleration in I
    /// (`d/dt u[0..3]`, m/s^2) and the contact flags. The IMU is taken at the
    /// base origin: specific force `R^T (a - g)`. Add noise afterwards as wanted.
    /// Missing entries (short slices) are left at their defaults.
    pub fn from_generalized(
        dt: f64,
        q: &[f64],
        u: &[f64],
        base_acceleration_world: &Vector3<f64>,
        contacts: [bool; 4],
    ) -> Self {
        let mut input = Self {
            dt,
            contacts,
            ..Self::default()
        };
        if q.len() >= 19 && u.len() >= 18 {
            input.imu_orientation = [q[3], q[4], q[5], q[6]];
            input.imu_angular_velocity = Vector3::new(u[3], u[4], u[5]);
            input.joint_positions.copy_from_slice(&q[7..19]);
            input.joint_velocities.copy_from_slice(&u[6..18]);
            let n = (q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6]).sqrt();
            if n > 1e-12 {
                let r = quat_to_matrix(q[3] / n, q[4] / n, q[5] / n, q[6] / n);
                input.imu_linear_acceleration =
                    r.transpose() * (base_acceleration_world - Vector3::new(0.0, 0.0, -GRAVITY));
            }
        }
        input
    }

    /// First non-finite or malformed field, if any.
    pub(crate) fn check(&self, max_dt: f64) -> Result<(), EstimateError> {
        if !self.dt.is_finite() || self.dt <= 0.0 || self.dt > max_dt {
            return Err(EstimateError::BadTimeStep);
        }
        if self.imu_orientation.iter().any(|x| !x.is_finite()) {
            return Err(EstimateError::NonFinite("imu_orientation"));
        }
        let n2: f64 = self.imu_orientation.iter().map(|x| x * x).sum();
        if n2 < 1e-12 {
            return Err(EstimateError::ZeroQuaternion);
        }
        if self.imu_angular_velocity.iter().any(|x| !x.is_finite()) {
            return Err(EstimateError::NonFinite("imu_angular_velocity"));
        }
        if self.imu_linear_acceleration.iter().any(|x| !x.is_finite()) {
            return Err(EstimateError::NonFinite("imu_linear_acceleration"));
        }
        if self.joint_positions.iter().any(|x| !x.is_finite()) {
            return Err(EstimateError::NonFinite("joint_positions"));
        }
        if self.joint_velocities.iter().any(|x| !x.is_finite()) {
            return Err(EstimateError::NonFinite("joint_velocities"));
        }
        Ok(())
    }
}

/// Tuning of the filter. Noise figures are standard deviations; "density"
/// means per sqrt(s) of a continuous white-noise process (variance grows as
/// `density^2 * dt`), so the tuning does not depend on the sample rate.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EstimatorParams {
    /// Acceleration noise density on the base, m/s^2/sqrt(Hz). Covers the
    /// accelerometer noise and, mostly, the attitude error leaking gravity
    /// into the horizontal (1 degree: 0.17 m/s^2). Default 0.5.
    pub accel_noise: f64,
    /// Random walk density of the base position, m/sqrt(s) (numerical
    /// safety, keeps `P` well conditioned). Default 1e-3.
    pub position_noise: f64,
    /// Random walk density of a stance foot, m/sqrt(s): how much a foot in
    /// contact may creep. Default 0.005.
    pub foot_noise_stance: f64,
    /// Random walk density of a swing (or slipping) foot, m/sqrt(s): large,
    /// so the foot follows the kinematics and tells nothing about the base.
    /// Default 5.0.
    pub foot_noise_swing: f64,
    /// Relative foot position from forward kinematics, m (encoder noise times
    /// leg length plus model error). Default 0.005.
    pub kinematics_noise: f64,
    /// Base velocity from a stance leg, m/s (joint-rate noise times leg
    /// length, foot rolling). Default 0.05.
    pub velocity_noise: f64,
    /// Chi-square gate (3 dof) on a stance leg's velocity innovation; above it
    /// the foot is taken as slipping for that step. `f64::INFINITY` turns the
    /// gate off. Default 25 (3-dof tail probability about 1.5e-5).
    pub velocity_gate: f64,
    /// Flat-ground pseudo-measurement: height of the ground plane in I, m,
    /// or `None` to turn it off (stairs, slopes, unknown terrain). Default `Some(0.0)`.
    pub ground_height: Option<f64>,
    /// Noise of the flat-ground pseudo-measurement, m. Default 0.01.
    pub foot_height_noise: f64,
    /// Initial standard deviations set by [`super::Estimator::reset`]: base
    /// position (m), base velocity (m/s), feet (m, added to `kinematics_noise`).
    /// Defaults 0.01, 0.1, 0.01.
    pub initial_position_std: f64,
    pub initial_velocity_std: f64,
    pub initial_foot_std: f64,
    /// Largest accepted time step, s; a longer gap is rejected (reset instead).
    /// Default 0.1.
    pub max_dt: f64,
    /// Sphere feet roll on the ground: a stance foot's centre moves at
    /// `omega_foot x (r e_z)`, which the leg-odometry velocity accounts for
    /// (without it the base speed reads low by about r / leg length). Default
    /// true; false for point feet.
    pub foot_rolling: bool,
    /// A foot's leg-odometry velocity is used only once it has been in
    /// contact this long, s: at touchdown the foot still moves (impact, the
    /// last of the swing), and read as fixed it would tell the base to move
    /// at the foot's impact speed. Default 0.01 (0 uses every contact at once).
    #[serde(default = "default_contact_settle")]
    pub contact_settle: f64,
}

fn default_contact_settle() -> f64 {
    0.01
}

impl Default for EstimatorParams {
    fn default() -> Self {
        Self {
            accel_noise: 0.5,
            position_noise: 1e-3,
            foot_noise_stance: 0.005,
            foot_noise_swing: 5.0,
            kinematics_noise: 0.005,
            velocity_noise: 0.05,
            velocity_gate: 25.0,
            ground_height: Some(0.0),
            foot_height_noise: 0.01,
            initial_position_std: 0.01,
            initial_velocity_std: 0.1,
            initial_foot_std: 0.01,
            max_dt: 0.1,
            foot_rolling: true,
            contact_settle: default_contact_settle(),
        }
    }
}

impl EstimatorParams {
    /// All noise figures finite and positive (the gate may be infinite).
    pub(crate) fn valid(&self) -> bool {
        let pos = |x: f64| x.is_finite() && x > 0.0;
        pos(self.accel_noise)
            && pos(self.position_noise)
            && pos(self.foot_noise_stance)
            && pos(self.foot_noise_swing)
            && pos(self.kinematics_noise)
            && pos(self.velocity_noise)
            && self.velocity_gate > 0.0
            && self.ground_height.is_none_or(|h| h.is_finite())
            && pos(self.foot_height_noise)
            && pos(self.initial_position_std)
            && pos(self.initial_velocity_std)
            && pos(self.initial_foot_std)
            && pos(self.max_dt)
            && self.contact_settle.is_finite()
            && self.contact_settle >= 0.0
    }
}

/// The filter's output after the latest accepted update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaseEstimate {
    /// Base position in I, m.
    pub position: Vector3<f64>,
    /// Base linear velocity in I, m/s.
    pub velocity: Vector3<f64>,
    /// Base orientation, base to I, (w, x, y, z), unit (the IMU's, normalized).
    pub orientation: [f64; 4],
    /// Base angular velocity in the base frame, rad/s (the gyro's).
    pub angular_velocity: Vector3<f64>,
    /// Foot points (the same points as [`crate::model::Leg::foot_offset`]) in I, m.
    pub foot_positions: [Vector3<f64>; 4],
    /// Standard deviations (square roots of the covariance diagonal).
    pub position_std: Vector3<f64>,
    pub velocity_std: Vector3<f64>,
    pub foot_std: [Vector3<f64>; 4],
    /// Contact flags of the latest update.
    pub contacts: [bool; 4],
    /// Stance feet whose velocity measurement failed the gate in the latest
    /// update (taken as slipping).
    pub slipping: [bool; 4],
    /// Time integrated since the last reset, s.
    pub time: f64,
    /// Accepted updates since the last reset.
    pub updates: u64,
    /// Rejected updates (bad input or numerical failure) since the last reset.
    pub rejected_updates: u64,
    /// Whether the latest call to `update` was rejected (the estimate is then
    /// the previous one).
    pub last_rejected: bool,
}

impl BaseEstimate {
    pub(crate) fn zero() -> Self {
        Self {
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            orientation: [1.0, 0.0, 0.0, 0.0],
            angular_velocity: Vector3::zeros(),
            foot_positions: [Vector3::zeros(); 4],
            position_std: Vector3::zeros(),
            velocity_std: Vector3::zeros(),
            foot_std: [Vector3::zeros(); 4],
            contacts: [false; 4],
            slipping: [false; 4],
            time: 0.0,
            updates: 0,
            rejected_updates: 0,
            last_rejected: false,
        }
    }

    /// The orientation as a unit quaternion.
    pub fn rotation(&self) -> UnitQuaternion<f64> {
        let [w, x, y, z] = self.orientation;
        UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(w, x, y, z))
    }
}

/// Why an update (or a reset) was rejected. The estimate is left unchanged.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EstimateError {
    /// `update` before the first `reset`.
    NotReset,
    /// `dt` not finite, not positive or above `max_dt`.
    BadTimeStep,
    /// A field holds NaN or infinity (its name).
    NonFinite(&'static str),
    /// The orientation quaternion is (nearly) zero.
    ZeroQuaternion,
    /// The parameters hold a non-finite or non-positive noise figure.
    BadParams,
    /// The filter produced a non-finite or non-positive-definite result
    /// (numerical failure); the step was undone.
    Numerical,
}

error_display!(EstimateError {
    Self::NotReset => "the estimator has not been reset yet";
    Self::BadTimeStep => "the time step is not finite, not positive or too long";
    Self::NonFinite(field) => "input field '{field}' is not finite";
    Self::ZeroQuaternion => "the IMU orientation quaternion is zero";
    Self::BadParams => "the estimator parameters are not finite and positive";
    Self::Numerical => "numerical failure in the filter; step undone";
});
