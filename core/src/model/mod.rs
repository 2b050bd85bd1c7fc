//! Robot model: URDF -> floating-base tree, quadruped structure, and the
//! rigid-body algorithms (one per file, each writing into [`Data`]).

pub mod aba;
pub mod com;
pub mod config;
pub mod crba;
pub mod data;
pub mod default_robot;
pub mod error;
pub mod kinematics;
pub mod quadruped;
pub mod report;
pub mod rnea;
pub mod robot;
pub mod spatial;
pub mod urdf;

pub use aba::aba;
pub use com::center_of_mass;
pub use crba::crba;
pub use data::Data;
pub use error::ModelError;
pub use kinematics::{
    forward_kinematics, forward_kinematics_velocity, point_bias_acceleration, point_jacobian,
    point_position, point_velocity,
};
pub use quadruped::{FootKinematics, Leg, LegId, LegIk, Quadruped};
pub use rnea::{nonlinear_effects, rnea};
pub use robot::{Body, Frame, Geometry, JointKind, JointLimits, Model, Shape, BASE};
pub use urdf::model_from_urdf_str;
