//! Articulated-body algorithm: forward dynamics `du = M^-1 (tau - h)` [1-1],
//! in O(n) without forming `M`.

use nalgebra::{Matrix6, Vector6};

use super::data::Data;
use super::kinematics::{base_twist, update_joint_placements};
use super::robot::{Model, BASE};
use super::spatial::{Force, Motion, Vec3};

/// Generalized accelerations for generalized forces `tau` (base rows: force in
/// I, moment in B; joint rows: joint torques), written to `data.ddu`.
pub fn aba<'a>(model: &Model, data: &'a mut Data, q: &[f64], u: &[f64], tau: &[f64]) -> &'a [f64] {
    update_joint_placements(model, data, q);
    let n = model.bodies.len();
    let rot0 = data.x_world[BASE].rot;
    let v0 = base_twist(&rot0, u);
    data.v[BASE] = v0;
    let i0 = &model.bodies[BASE].inertia;
    data.ia[BASE] = i0.as_matrix6();
    let applied = Force {
        n: Vec3::new(tau[3], tau[4], tau[5]),
        f: rot0.transpose() * Vec3::new(tau[0], tau[1], tau[2]),
    };
    data.pa[BASE] = v0.cross_force(&i0.mul_motion(&v0)) - applied;
    for i in 1..n {
        let b = &model.bodies[i];
        let vj = data.s[i].scaled(u[6 + i - 1]);
        let v = data.x_parent[i].motion_to_child(&data.v[b.parent]) + vj;
        data.v[i] = v;
        data.c[i] = v.cross_motion(&vj);
        data.ia[i] = b.inertia.as_matrix6();
        data.pa[i] = v.cross_force(&b.inertia.mul_motion(&v));
    }
    for i in (1..n).rev() {
        let s = data.s[i].as_vector6();
        let ia = data.ia[i];
        let uu = ia * s;
        let d_inv = 1.0 / s.dot(&uu);
        let uj = tau[6 + i - 1] - data.pa[i].as_vector6().dot(&s);
        data.uu[i] = uu;
        data.d_inv[i] = d_inv;
        data.u_joint[i] = uj;
        let ia_art: Matrix6<f64> = ia - uu * uu.transpose() * d_inv;
        let pa_art: Vector6<f64> =
            data.pa[i].as_vector6() + ia_art * data.c[i].as_vector6() + uu * (uj * d_inv);
        let p = model.bodies[i].parent;
        let moved = data.x_parent[i].inertia6_to_parent(&ia_art);
        data.ia[p] += moved;
        let moved = data.x_parent[i].force_to_parent(&Force::from_vector6(&pa_art));
        data.pa[p] += moved;
    }
    // Fictitious base acceleration (gravity offset), the articulated inertia is SPD.
    let a0 = match data.ia[BASE].cholesky() {
        Some(ch) => -ch.solve(&data.pa[BASE].as_vector6()),
        None => {
            -data.ia[BASE].try_inverse().unwrap_or_else(Matrix6::zeros) * data.pa[BASE].as_vector6()
        }
    };
    data.a[BASE] = Motion::from_vector6(&a0);
    for i in 1..n {
        let p = model.bodies[i].parent;
        let a = data.x_parent[i].motion_to_child(&data.a[p]) + data.c[i];
        let ddq = (data.u_joint[i] - data.uu[i].dot(&a.as_vector6())) * data.d_inv[i];
        data.ddu[6 + i - 1] = ddq;
        data.a[i] = a + data.s[i].scaled(ddq);
    }
    let a_base = data.a[BASE];
    let lin_body = a_base.v + rot0.transpose() * model.gravity;
    let a_world = rot0 * (lin_body + v0.w.cross(&v0.v));
    for k in 0..3 {
        data.ddu[k] = a_world[k];
        data.ddu[3 + k] = a_base.w[k];
    }
    data.ddu.as_slice()
}
