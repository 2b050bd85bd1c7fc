//! State estimation for the real robot (docs/ALGORITHMS.md 7.1): base pose and
//! velocity from the IMU and the leg kinematics.
//!
//! # The filter
//!
//! A linear Kalman filter over leg odometry and the IMU, in the simplified form
//! used on MIT Cheetah 3 (after Bloesch et al., "State Estimation for Legged
//! Robots", RSS 2012, with the orientation left to the IMU):
//!
//! - **Orientation** is not estimated: it is the IMU's own attitude estimate
//!   (`imu_orientation`, normalized), and the angular velocity is the gyro's.
//!   The yaw therefore drifts as the IMU's does.
//! - **State** (18): base position `p` (3, I), base linear velocity `v` (3, I),
//!   foot positions `f_1..f_4` (4 x 3, I), in that order
//!   ([`STATE_POSITION`], [`STATE_VELOCITY`], [`state_foot`]).
//! - **Process model**, driven by the IMU's specific force `a_B` rotated to I
//!   plus gravity, `a = R a_B + g` (averaged over the step, trapezoid rule):
//!   `p += v dt + a dt^2 / 2`, `v += a dt`, `f_k` unchanged. Process noise:
//!   white acceleration noise of density `accel_noise` on `(p, v)` (continuous
//!   model: `q [dt^3/3, dt^2/2; dt^2/2, dt]`), a random walk of density
//!   `foot_noise_stance` for the feet in contact and `foot_noise_swing` (large)
//!   for the feet in the air or detected slipping, plus a small
//!   `position_noise` random walk on `p`.
//! - **Measurements**, sequential 3-vector (and scalar) updates, all linear:
//!   1. every foot, in stance or not: the relative position from forward
//!      kinematics, `f_k - p = R p_rel,B(q_j)`, noise `kinematics_noise`;
//!      for a swing foot this only moves the foot state (its own process noise
//!      is large), for a stance foot it ties the base to the fixed foot;
//!   2. every settled stance foot (in contact for more than `contact_settle`,
//!      10 ms: a foot that just touched down is still moving): the base
//!      velocity from the leg, a foot at rest gives
//!      `v = -R (J_leg(q_j) dq_j + omega x p_rel,B)`, noise `velocity_noise`;
//!      a chi-square gate (`velocity_gate`, 3 dof) against the predicted state
//!      rejects a foot whose implied velocity disagrees (a slip) and
//!      lets that foot move freely for the step (swing process noise); when
//!      every settled stance foot fails the gate, all are accepted (the prediction is
//!      then the suspect, e.g. after a kick);
//!   3. optional pseudo-measurement on flat ground (`ground_height: Some(h)`):
//!      every stance foot's contact point is on the plane `z = h`, i.e. the
//!      foot-point height is `h + foot_radius`, noise `foot_height_noise`.
//!      This makes the base height observable (no vertical drift) but is wrong
//!      on stairs or slopes: set `ground_height: None` there.
//!
//! Horizontal position (and yaw) are unobservable: they drift as a random
//! walk, bounded only by the quality of the odometry.
//!
//! # Assumptions and limitations
//!
//! - The IMU sits at the base frame origin with its axes along the base axes
//!   (no lever arm: a real mounting offset adds `omega x (omega x r) + alpha x r`
//!   to the specific force; rotate/translate the readings before feeding them).
//! - No accelerometer or gyro bias is estimated; an accelerometer bias shows up
//!   as a velocity bias only to the extent the leg measurements do not correct it.
//! - Contact flags are trusted as given (except for the velocity gate).
//! - Not thread-shared: one [`Estimator`] per control loop.
//!
//! # Allocation and failure
//!
//! [`Estimator::new`] allocates the kinematics scratch ([`crate::model::Data`]);
//! [`Estimator::update`] allocates nothing (fixed-size nalgebra matrices) and
//! never panics: a non-finite or malformed input is rejected with an
//! [`EstimateError`], the previous estimate is kept, and
//! [`BaseEstimate::rejected_updates`] counts it.

mod filter;
mod types;

pub use filter::Estimator;
pub use types::{
    state_foot, BaseEstimate, EstimateError, EstimatorInput, EstimatorParams, GRAVITY, STATE_DIM,
    STATE_POSITION, STATE_VELOCITY,
};
