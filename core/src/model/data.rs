//! Per-call scratch of the dynamics algorithms, sized once from a [`Model`].

use nalgebra::{DMatrix, DVector, Matrix6, Vector6};

use super::robot::Model;
use super::spatial::{Force, Motion, Pose, RigidInertia, Vec3};

/// Buffers the algorithms write into. Create one per thread with [`Data::new`];
/// no algorithm allocates after that.
#[derive(Clone, Debug)]
pub struct Data {
    /// Body pose in its parent body frame at the current `q`.
    pub x_parent: Vec<Pose>,
    /// Body pose in the inertial frame.
    pub x_world: Vec<Pose>,
    /// Body twist in body coordinates.
    pub v: Vec<Motion>,
    /// Spatial acceleration in body coordinates (RNEA: with gravity offset;
    /// kinematics: the velocity-product bias, zero `du`, no gravity).
    pub a: Vec<Motion>,
    pub a_bias: Vec<Motion>,
    /// Body wrenches of the RNEA backward pass.
    pub f: Vec<Force>,
    /// Composite rigid-body inertias (CRBA) in body coordinates.
    pub ic: Vec<RigidInertia>,
    /// Articulated-body inertias, bias forces and joint terms (ABA).
    pub ia: Vec<Matrix6<f64>>,
    pub pa: Vec<Force>,
    pub c: Vec<Motion>,
    pub uu: Vec<Vector6<f64>>,
    pub d_inv: Vec<f64>,
    pub u_joint: Vec<f64>,
    /// Joint axis (motion subspace) in body coordinates, as a twist.
    pub s: Vec<Motion>,
    /// Subtree mass and first moment in the inertial frame (CoM Jacobian).
    pub subtree_mass: Vec<f64>,
    pub subtree_mc: Vec<Vec3>,
    /// Joint-space mass matrix `M` (nv x nv), written by CRBA.
    pub mass_matrix: DMatrix<f64>,
    /// Generalized forces written by RNEA.
    pub tau: DVector<f64>,
    /// Nonlinear effects `h(q, u)` (Coriolis, centrifugal, gravity),
    /// written by `nonlinear_effects`: its own field, so that an RNEA run
    /// for another purpose does not overwrite what a controller reads.
    pub nle: DVector<f64>,
    /// Generalized accelerations written by ABA.
    pub ddu: DVector<f64>,
    /// Centre of mass in I and its Jacobian (3 x nv).
    pub com: Vec3,
    pub com_jacobian: DMatrix<f64>,
}

impl Data {
    pub fn new(model: &Model) -> Self {
        let nb = model.bodies.len();
        let nv = model.nv();
        Self {
            x_parent: vec![Pose::IDENTITY; nb],
            x_world: vec![Pose::IDENTITY; nb],
            v: vec![Motion::ZERO; nb],
            a: vec![Motion::ZERO; nb],
            a_bias: vec![Motion::ZERO; nb],
            f: vec![Force::ZERO; nb],
            ic: vec![RigidInertia::ZERO; nb],
            ia: vec![Matrix6::zeros(); nb],
            pa: vec![Force::ZERO; nb],
            c: vec![Motion::ZERO; nb],
            uu: vec![Vector6::zeros(); nb],
            d_inv: vec![0.0; nb],
            u_joint: vec![0.0; nb],
            s: vec![Motion::ZERO; nb],
            subtree_mass: vec![0.0; nb],
            subtree_mc: vec![Vec3::zeros(); nb],
            mass_matrix: DMatrix::zeros(nv, nv),
            tau: DVector::zeros(nv),
            nle: DVector::zeros(nv),
            ddu: DVector::zeros(nv),
            com: Vec3::zeros(),
            com_jacobian: DMatrix::zeros(3, nv),
        }
    }
}
