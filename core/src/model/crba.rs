//! Composite rigid-body algorithm: the joint-space mass matrix `M(q)` [1-1].

use super::data::Data;
use super::kinematics::update_joint_placements;
use super::robot::{Model, BASE};
use super::spatial::skew;

/// Writes `M(q)` (nv x nv, symmetric) to `data.mass_matrix`. Rows and columns
/// follow `u`: base linear velocity in I, base angular velocity in B, joints.
pub fn crba<'a>(model: &Model, data: &'a mut Data, q: &[f64]) -> &'a nalgebra::DMatrix<f64> {
    update_joint_placements(model, data, q);
    let n = model.bodies.len();
    for i in 0..n {
        data.ic[i] = model.bodies[i].inertia;
    }
    for i in (1..n).rev() {
        let p = model.bodies[i].parent;
        let moved = data.ic[i].to_parent(&data.x_parent[i]);
        data.ic[p] += moved;
    }
    let rot0 = data.x_world[BASE].rot;
    let m = &mut data.mass_matrix;
    for i in 1..n {
        let di = 6 + i - 1;
        let mut f = data.ic[i].mul_motion(&data.s[i]);
        m[(di, di)] = f.dot(&data.s[i]);
        let mut j = i;
        loop {
            f = data.x_parent[j].force_to_parent(&f);
            j = model.bodies[j].parent;
            if j == BASE {
                break;
            }
            let dj = 6 + j - 1;
            let v = f.dot(&data.s[j]);
            m[(dj, di)] = v;
            m[(di, dj)] = v;
        }
        let fl = rot0 * f.f;
        for k in 0..3 {
            m[(k, di)] = fl[k];
            m[(di, k)] = fl[k];
            m[(3 + k, di)] = f.n[k];
            m[(di, 3 + k)] = f.n[k];
        }
    }
    let ic0 = &data.ic[BASE];
    let lin_ang = rot0 * skew(&ic0.h).transpose();
    for r in 0..3 {
        for c in 0..3 {
            m[(r, c)] = if r == c { ic0.m } else { 0.0 };
            m[(r, 3 + c)] = lin_ang[(r, c)];
            m[(3 + c, r)] = lin_ang[(r, c)];
            m[(3 + r, 3 + c)] = ic0.ibar[(r, c)];
        }
    }
    m
}
