//! The single rigid body a quadruped is planned as (docs/ALGORITHMS.md 10.1).

use nalgebra::{Matrix3, SVector, Vector3};

use crate::model::{forward_kinematics, point_jacobian, Data, Quadruped};
use crate::plan::motion::locked_inertia;
use crate::plan::verdict::CONTACT_FRICTION;

/// The robot as one rigid body with massless legs: constant for one robot
/// and stance, shared by every plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SrbModel {
    pub mass: f64,
    /// Locked rotational inertia about the CoM, base frame (kg m^2).
    pub inertia: Matrix3<f64>,
    /// Its inverse, kept because every step of every plan needs it.
    pub inertia_inverse: Matrix3<f64>,
    pub gravity: f64,
    /// Friction coefficient of the pyramids (the whole-body controller's).
    pub mu: f64,
    /// Per leg, the joint torques a foot force gives, each row divided by its
    /// joint's effort limit (`diag(1 / limit) J^T` at the standing pose, base
    /// frame): the force `f` keeps every joint within its limit where
    /// `|T f| <= 1` row by row. A row of zeros is a joint without a limit.
    pub torque_per_force: [Matrix3<f64>; 4],
    /// The standing joints the model was built at (the seed of the legs'
    /// inverse kinematics at each step's stance).
    pub joints: [f64; 12],
}

impl SrbModel {
    /// `robot` standing on `joints`, under gravity `gravity` (m/s^2).
    pub fn for_robot(robot: &Quadruped, joints: &[f64; 12], gravity: f64) -> Self {
        let inertia = locked_inertia(robot, joints);
        Self {
            mass: robot.model.total_mass(),
            inertia,
            inertia_inverse: inertia.try_inverse().unwrap_or_else(Matrix3::identity),
            gravity,
            mu: CONTACT_FRICTION,
            torque_per_force: torque_per_force(robot, joints),
            joints: *joints,
        }
    }

    /// The body's weight (N).
    pub fn weight(&self) -> f64 {
        self.mass * self.gravity
    }
}

/// Each leg's `diag(1 / limit) J^T` standing on `joints` (base frame; see
/// [`SrbModel::torque_per_force`]).
pub fn torque_per_force(robot: &Quadruped, joints: &[f64; 12]) -> [Matrix3<f64>; 4] {
    let model = &robot.model;
    let mut q = crate::model::config::neutral(model);
    q.as_mut_slice()[7..19].copy_from_slice(joints);
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, q.as_slice());
    let mut jac = nalgebra::DMatrix::zeros(3, model.nv());
    std::array::from_fn(|k| {
        let leg = &robot.legs[k];
        point_jacobian(model, &data, leg.foot_body, &leg.foot_offset, &mut jac);
        Matrix3::from_fn(|r, c| {
            let b = leg.bodies[r];
            let effort = model.bodies[b].limits.effort;
            if effort.is_finite() && effort > 0.0 {
                jac[(c, model.dof_of(b))] / effort
            } else {
                0.0
            }
        })
    })
}

/// The body's state: roll, pitch, yaw `theta` (rad), CoM position `p` (m),
/// angular velocity `omega` (world frame, rad/s), CoM velocity `v` (m/s).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SrbState {
    pub theta: Vector3<f64>,
    pub p: Vector3<f64>,
    pub omega: Vector3<f64>,
    pub v: Vector3<f64>,
}

/// Index of each part in the state vector `x = [theta, p, omega, v]`.
pub const THETA: usize = 0;
pub const POSITION: usize = 3;
pub const OMEGA: usize = 6;
pub const VELOCITY: usize = 9;
pub const STATE: usize = 12;

impl SrbState {
    pub fn to_vector(&self) -> SVector<f64, STATE> {
        let mut x = SVector::<f64, STATE>::zeros();
        x.fixed_rows_mut::<3>(THETA).copy_from(&self.theta);
        x.fixed_rows_mut::<3>(POSITION).copy_from(&self.p);
        x.fixed_rows_mut::<3>(OMEGA).copy_from(&self.omega);
        x.fixed_rows_mut::<3>(VELOCITY).copy_from(&self.v);
        x
    }

    pub fn from_vector(x: &SVector<f64, STATE>) -> Self {
        Self {
            theta: x.fixed_rows::<3>(THETA).into(),
            p: x.fixed_rows::<3>(POSITION).into(),
            omega: x.fixed_rows::<3>(OMEGA).into(),
            v: x.fixed_rows::<3>(VELOCITY).into(),
        }
    }

    pub fn is_finite(&self) -> bool {
        self.to_vector().iter().all(|v| v.is_finite())
    }
}
