//! Recursive Newton-Euler: inverse dynamics `tau = M(q) du + h(q, u)` [1-1].

use super::data::Data;
use super::kinematics::{base_twist, update_joint_placements};
use super::robot::{Model, BASE};
use super::spatial::{Motion, Vec3};

/// Generalized forces that produce `du` at `(q, u)` with no contact forces,
/// written to `data.tau`. Base rows: force in I, then moment in B.
pub fn rnea<'a>(model: &Model, data: &'a mut Data, q: &[f64], u: &[f64], du: &[f64]) -> &'a [f64] {
    update_joint_placements(model, data, q);
    let rot0 = data.x_world[BASE].rot;
    let v0 = base_twist(&rot0, u);
    // Base spatial acceleration in B with gravity as a fictitious upward acceleration:
    // d/dt(R^T v_I) = R^T a_I - omega x v_B.
    let a_lin_world = Vec3::new(du[0], du[1], du[2]) - model.gravity;
    let a0 = Motion::new(
        Vec3::new(du[3], du[4], du[5]),
        rot0.transpose() * a_lin_world - v0.w.cross(&v0.v),
    );
    data.v[BASE] = v0;
    data.a[BASE] = a0;
    let i0 = &model.bodies[BASE].inertia;
    data.f[BASE] = i0.mul_motion(&a0) + v0.cross_force(&i0.mul_motion(&v0));
    for i in 1..model.bodies.len() {
        let b = &model.bodies[i];
        let s = data.s[i];
        let dof = 6 + i - 1;
        let vj = s.scaled(u[dof]);
        let xp = &data.x_parent[i];
        let v = xp.motion_to_child(&data.v[b.parent]) + vj;
        let a = xp.motion_to_child(&data.a[b.parent]) + s.scaled(du[dof]) + v.cross_motion(&vj);
        data.v[i] = v;
        data.a[i] = a;
        let inertia = &b.inertia;
        data.f[i] = inertia.mul_motion(&a) + v.cross_force(&inertia.mul_motion(&v));
    }
    for i in (1..model.bodies.len()).rev() {
        let f = data.f[i];
        data.tau[6 + i - 1] = f.dot(&data.s[i]);
        let fp = data.x_parent[i].force_to_parent(&f);
        let p = model.bodies[i].parent;
        data.f[p] += fp;
    }
    let f0 = data.f[BASE];
    let f_world = rot0 * f0.f;
    data.tau[0] = f_world.x;
    data.tau[1] = f_world.y;
    data.tau[2] = f_world.z;
    data.tau[3] = f0.n.x;
    data.tau[4] = f0.n.y;
    data.tau[5] = f0.n.z;
    data.tau.as_slice()
}

/// `h(q, u)`: Coriolis, centrifugal and gravity terms (RNEA at `du = 0`),
/// left in `data.nle`.
pub fn nonlinear_effects<'a>(model: &Model, data: &'a mut Data, q: &[f64], u: &[f64]) -> &'a [f64] {
    const ZERO: [f64; 64] = [0.0; 64];
    if model.nv() <= ZERO.len() {
        rnea(model, data, q, u, &ZERO[..model.nv()]);
    } else {
        let zero = vec![0.0; model.nv()];
        rnea(model, data, q, u, &zero);
    }
    data.nle.copy_from(&data.tau);
    data.nle.as_slice()
}
