//! Physics plant: the simulated robot that the closed-loop tests and the web
//! page control, built on rapier3d's reduced-coordinate multibodies (f64).
//!
//! One [`Plant`] holds a rapier world with a fixed ground box (top face at
//! z = 0) and the robot as a multibody: a free base, one revolute multibody
//! joint per model joint (URDF position limits as joint limits, zero joint
//! damping), each body a rigid body with the model's mass, centre of mass and
//! inertia. The feet touch the ground as spheres of the leg's foot radius at
//! each foot point. So that a robot that falls lands on its body and legs
//! rather than sinking through the floor, the base's URDF collision shapes
//! and a massless capsule along each thigh and shank (its "bones", stopping
//! short of the foot) touch the ground too; walking touches it with the feet
//! alone ([`Plant::body_on_ground`] tells otherwise). Every shape is in a
//! collision group that meets only the ground: links never collide with
//! each other.
//!
//! Joint torques: rapier has no joint-torque input for multibodies, so every
//! step the plant applies `+tau a` to the joint's child body and `-tau a` to its
//! parent, `a` the joint axis in the world; the multibody solver maps those
//! link torques through the Jacobian transpose, so the joint sees exactly
//! `tau` and no other degree of freedom sees anything (a couple is internal).
//!
//! Conventions are those of the model (docs/ALGORITHMS.md section 0): `q` (19) =
//! base position in I, base quaternion (w, x, y, z), 12 joint angles; `u` (18)
//! = base linear velocity of the base origin in I, base angular velocity in B,
//! 12 joint rates. rapier's free root works with the velocity of the base's
//! centre of mass and the angular velocity in I; the plant converts both ways.
//!
//! Bad input never panics: wrong lengths or non-finite states are
//! [`SimError`]s; a non-finite torque is applied as 0 and counted
//! ([`StepReport::non_finite_torques`], [`Plant::non_finite_torque_count`]);
//! torques beyond the URDF effort limit are clamped to it. Should a step
//! ever leave a non-finite state, the plant marks itself diverged
//! ([`Plant::diverged`]) and ignores steps until the next reset, so rapier is
//! never handed a non-finite world.
//!
//! Determinism: the plant uses rapier's `enhanced-determinism` feature and a
//! seeded xorshift/SplitMix generator for sensor noise, so two plants built
//! with the same settings and fed the same inputs give bit-identical states.

mod noise;
mod plant;

pub use noise::NoiseRng;
pub use plant::Plant;

use nalgebra::Vector3;

/// Sensor noise, as standard deviations of zero-mean Gaussian noise added to
/// each reading (all zero by default: perfect sensors).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseSettings {
    /// Joint encoder position noise (rad).
    pub encoder_position_std: f64,
    /// Joint velocity noise (rad/s).
    pub encoder_velocity_std: f64,
    /// IMU gyro noise per axis (rad/s).
    pub gyro_std: f64,
    /// IMU accelerometer noise per axis (m/s^2).
    pub accel_std: f64,
    /// IMU orientation noise: a rotation by a random vector of this std per
    /// axis (rad), applied in the base frame.
    pub orientation_std: f64,
    /// Seed of the deterministic noise generator.
    pub seed: u64,
}

impl Default for NoiseSettings {
    fn default() -> Self {
        Self {
            encoder_position_std: 0.0,
            encoder_velocity_std: 0.0,
            gyro_std: 0.0,
            accel_std: 0.0,
            orientation_std: 0.0,
            seed: 0x5EED_0FC0_FFEE,
        }
    }
}

impl NoiseSettings {
    /// The noise of a real robot's data path, seeded with `seed`: encoders
    /// 1 mrad and 0.05 rad/s, gyro 0.01 rad/s, accelerometer 0.1 m/s^2,
    /// attitude 2 mrad. What `quadctl emulate --noise`, the search's trials
    /// and the closed-loop tests on the state estimate read.
    pub fn real_robot(seed: u64) -> Self {
        Self {
            encoder_position_std: 1e-3,
            encoder_velocity_std: 0.05,
            gyro_std: 0.01,
            accel_std: 0.1,
            orientation_std: 0.002,
            seed,
        }
    }
}

/// Plant parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantSettings {
    /// Physics time step (s), default 1 ms.
    pub dt: f64,
    /// rapier's `num_solver_iterations`, which is its substep count; 1 is
    /// stable for the default robot at 1 ms.
    pub solver_iterations: usize,
    /// Coulomb friction coefficient of feet and ground (both get this value,
    /// combined by average).
    pub ground_friction: f64,
    /// Restitution of feet and ground.
    pub restitution: f64,
    /// Viscous joint damping per joint (N m s / rad); rapier's default 0.1 is
    /// replaced by this (default 0).
    pub joint_damping: f64,
    /// Normal contact force (N) above which a foot counts as in contact.
    pub contact_force_threshold: f64,
    pub noise: NoiseSettings,
}

impl Default for PlantSettings {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            solver_iterations: 1,
            ground_friction: 0.8,
            restitution: 0.0,
            joint_damping: 0.0,
            contact_force_threshold: 1.0,
            noise: NoiseSettings::default(),
        }
    }
}

/// Why a plant could not be built or reset.
#[derive(Clone, Debug, PartialEq)]
pub enum SimError {
    /// The robot model cannot be simulated (joint kind, mass, inertia, size).
    Model(String),
    /// A setting is out of range.
    Settings(String),
    /// A state given to [`Plant::reset`] has the wrong length or is not finite.
    State(String),
}

error_display!(SimError {
    SimError::Model(m) => "robot model cannot be simulated: {m}";
    SimError::Settings(m) => "invalid plant settings: {m}";
    SimError::State(m) => "invalid plant state: {m}";
});

/// Ground-truth state of the plant in the model's conventions.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantState {
    /// Generalized position (19): base position, quaternion (w, x, y, z), joints.
    pub q: [f64; 19],
    /// Generalized velocity (18): base origin velocity in I, angular velocity in B, joint rates.
    pub u: [f64; 18],
    /// Simulated time (s) since the last reset.
    pub time: f64,
}

impl PlantState {
    /// True when every number of the state is finite.
    pub fn is_finite(&self) -> bool {
        self.q.iter().chain(self.u.iter()).all(|x| x.is_finite()) && self.time.is_finite()
    }
}

/// What the robot's sensors read (with the configured noise).
#[derive(Clone, Debug, PartialEq)]
pub struct Sensors {
    /// Joint encoder angles (rad), canonical order.
    pub joint_positions: [f64; 12],
    /// Joint rates (rad/s).
    pub joint_velocities: [f64; 12],
    /// Base orientation (w, x, y, z), base to world.
    pub imu_orientation: [f64; 4],
    /// Base angular velocity in the base frame (rad/s).
    pub imu_angular_velocity: [f64; 3],
    /// Specific force at the base origin in the base frame (m/s^2): the
    /// acceleration minus gravity, so a robot at rest reads about +9.81 along
    /// the world's up axis. The acceleration is the finite difference of the
    /// base-origin velocity over the last step (zero right after a reset).
    pub imu_linear_acceleration: [f64; 3],
    /// Foot in contact: normal ground force above the threshold.
    pub foot_contacts: [bool; 4],
    /// Ground force on each foot in I (N), normal plus friction, from the
    /// last step's contact impulses (noise-free).
    pub foot_forces: [Vector3<f64>; 4],
    /// Simulated time of the reading (s).
    pub time: f64,
}

/// What one [`Plant::step`] did with its input.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StepReport {
    /// Torques that were NaN or infinite and were applied as 0.
    pub non_finite_torques: usize,
    /// Torques clamped to the effort limit.
    pub clamped_torques: usize,
    /// False if the state is not finite after the step (the plant diverged:
    /// it skips steps until [`Plant::reset`]).
    pub state_finite: bool,
}
