//! Centre of mass and its Jacobian.

use super::data::Data;
use super::kinematics::forward_kinematics;
use super::robot::{JointKind, Model, BASE};
use super::spatial::{skew, Vec3};

/// Writes the CoM in I to `data.com` and its Jacobian (3 x nv) to `data.com_jacobian`.
pub fn center_of_mass(model: &Model, data: &mut Data, q: &[f64]) -> Vec3 {
    forward_kinematics(model, data, q);
    let n = model.bodies.len();
    for i in 0..n {
        let b = &model.bodies[i];
        let xw = &data.x_world[i];
        data.subtree_mass[i] = b.inertia.m;
        data.subtree_mc[i] = xw.rot * b.inertia.h + xw.trans * b.inertia.m;
    }
    for i in (1..n).rev() {
        let p = model.bodies[i].parent;
        let (m, mc) = (data.subtree_mass[i], data.subtree_mc[i]);
        data.subtree_mass[p] += m;
        data.subtree_mc[p] += mc;
    }
    let total = data.subtree_mass[BASE];
    let com = data.subtree_mc[BASE] / total;
    data.com = com;
    let jac = &mut data.com_jacobian;
    jac.fill(0.0);
    let base = &data.x_world[BASE];
    jac.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&nalgebra::Matrix3::identity());
    jac.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(-skew(&(com - base.trans)) * base.rot));
    for i in 1..n {
        let b = &model.bodies[i];
        let xw = &data.x_world[i];
        let axis = xw.rot * b.axis;
        let col = match b.kind {
            JointKind::Revolute => {
                axis.cross(&(data.subtree_mc[i] - xw.trans * data.subtree_mass[i])) / total
            }
            JointKind::Prismatic => axis * (data.subtree_mass[i] / total),
            JointKind::Floating => Vec3::zeros(),
        };
        jac.fixed_view_mut::<3, 1>(0, 6 + i - 1).copy_from(&col);
    }
    com
}
