//! Forward kinematics: body poses, twists and velocity-product accelerations,
//! and the translational Jacobian `J_C` and bias `dJ_C u` of body-fixed points [1-8].

use nalgebra::DMatrix;

use super::config::{base_position, base_rotation};
use super::data::Data;
use super::robot::{Body, JointKind, Model, BASE};
use super::spatial::{axis_angle, skew, Mat3, Motion, Pose, Vec3};

/// Pose of a body in its parent at joint position `qi`.
#[inline]
pub(crate) fn joint_pose(body: &Body, qi: f64) -> Pose {
    match body.kind {
        JointKind::Revolute => {
            let r = axis_angle(&body.axis, qi);
            // Most URDF joint origins have no rotation: skip the product then.
            let rot = if body.placement.rot == Mat3::identity() {
                r
            } else {
                body.placement.rot * r
            };
            Pose {
                rot,
                trans: body.placement.trans,
            }
        }
        JointKind::Prismatic => Pose {
            rot: body.placement.rot,
            trans: body.placement.trans + body.placement.rot * body.axis * qi,
        },
        JointKind::Floating => body.placement,
    }
}

/// Joint motion subspace in body coordinates.
#[inline]
pub(crate) fn joint_subspace(body: &Body) -> Motion {
    match body.kind {
        JointKind::Revolute => Motion::new(body.axis, Vec3::zeros()),
        JointKind::Prismatic => Motion::new(Vec3::zeros(), body.axis),
        JointKind::Floating => Motion::ZERO,
    }
}

/// Base twist in base coordinates from `u` (linear velocity given in I).
#[inline]
pub(crate) fn base_twist(rot0: &nalgebra::Matrix3<f64>, u: &[f64]) -> Motion {
    Motion::new(
        Vec3::new(u[3], u[4], u[5]),
        rot0.transpose() * Vec3::new(u[0], u[1], u[2]),
    )
}

/// Joint placements (`x_parent`), joint subspaces and the base pose
/// (`x_world[BASE]`) at `q`: all the recursive dynamics algorithms need.
pub fn update_joint_placements(model: &Model, data: &mut Data, q: &[f64]) {
    let base = Pose::new(base_rotation(q), base_position(q));
    data.x_parent[BASE] = base;
    data.x_world[BASE] = base;
    for i in 1..model.bodies.len() {
        let b = &model.bodies[i];
        data.x_parent[i] = joint_pose(b, q[7 + i - 1]);
        data.s[i] = joint_subspace(b);
    }
}

/// Body poses (`x_parent`, `x_world`) and joint subspaces at `q`.
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) {
    update_joint_placements(model, data, q);
    for i in 1..model.bodies.len() {
        let p = model.bodies[i].parent;
        data.x_world[i] = data.x_world[p].compose(&data.x_parent[i]);
    }
}

/// [`forward_kinematics`] of the base and the bodies from it to `tip` only:
/// what a point Jacobian of `tip` reads (the other bodies' poses are left
/// as they were). A leg's inverse kinematics iterates on it.
pub fn forward_kinematics_to(model: &Model, data: &mut Data, q: &[f64], tip: usize) {
    if tip == BASE {
        let base = Pose::new(base_rotation(q), base_position(q));
        data.x_parent[BASE] = base;
        data.x_world[BASE] = base;
        return;
    }
    let b = &model.bodies[tip];
    forward_kinematics_to(model, data, q, b.parent);
    data.x_parent[tip] = joint_pose(b, q[7 + tip - 1]);
    data.s[tip] = joint_subspace(b);
    data.x_world[tip] = data.x_world[b.parent].compose(&data.x_parent[tip]);
}

/// [`forward_kinematics`] plus body twists `v` and the velocity-product
/// accelerations `a_bias` (the spatial accelerations at `du = 0`, no gravity).
pub fn forward_kinematics_velocity(model: &Model, data: &mut Data, q: &[f64], u: &[f64]) {
    forward_kinematics(model, data, q);
    let v0 = base_twist(&data.x_world[BASE].rot, u);
    data.v[BASE] = v0;
    // d/dt (R^T v_I) at zero du is -omega x v_B: the base's own bias.
    data.a_bias[BASE] = Motion::new(Vec3::zeros(), -v0.w.cross(&v0.v));
    for i in 1..model.bodies.len() {
        let p = model.bodies[i].parent;
        let vj = data.s[i].scaled(u[6 + i - 1]);
        let v = data.x_parent[i].motion_to_child(&data.v[p]) + vj;
        data.v[i] = v;
        data.a_bias[i] = data.x_parent[i].motion_to_child(&data.a_bias[p]) + v.cross_motion(&vj);
    }
}

/// Position in I of a point fixed at `offset` in `body` (after forward kinematics).
#[inline]
pub fn point_position(data: &Data, body: usize, offset: &Vec3) -> Vec3 {
    data.x_world[body].transform_point(offset)
}

/// Velocity in I of a body-fixed point (after [`forward_kinematics_velocity`]).
pub fn point_velocity(data: &Data, body: usize, offset: &Vec3) -> Vec3 {
    let v = &data.v[body];
    data.x_world[body].rot * (v.v + v.w.cross(offset))
}

/// `dJ u` of a body-fixed point in I: its classical acceleration when `du = 0`
/// (after [`forward_kinematics_velocity`]).
pub fn point_bias_acceleration(data: &Data, body: usize, offset: &Vec3) -> Vec3 {
    let v = &data.v[body];
    let a = &data.a_bias[body];
    let local = a.v + a.w.cross(offset) + v.w.cross(&(v.v + v.w.cross(offset)));
    data.x_world[body].rot * local
}

/// Translational Jacobian (3 x nv) in I of a body-fixed point, so that
/// `v_point = J u` (after [`forward_kinematics`]). `out` must be 3 x nv.
pub fn point_jacobian(
    model: &Model,
    data: &Data,
    body: usize,
    offset: &Vec3,
    out: &mut DMatrix<f64>,
) {
    debug_assert_eq!(out.nrows(), 3);
    debug_assert_eq!(out.ncols(), model.nv());
    out.fill(0.0);
    let p = point_position(data, body, offset);
    let base = &data.x_world[BASE];
    out.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&nalgebra::Matrix3::identity());
    out.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(-skew(&(p - base.trans)) * base.rot));
    let mut j = body;
    while j != BASE {
        let b = &model.bodies[j];
        let xw = &data.x_world[j];
        let axis = xw.rot * b.axis;
        let col = match b.kind {
            JointKind::Revolute => axis.cross(&(p - xw.trans)),
            JointKind::Prismatic => axis,
            JointKind::Floating => Vec3::zeros(),
        };
        out.fixed_view_mut::<3, 1>(0, model.dof_of(j))
            .copy_from(&col);
        j = b.parent;
    }
}
