//! Generalized coordinates on SE(3) x R^n: `q = [r_IB; q_IB (w,x,y,z); q_j]`,
//! `u = [I_v_B; B_omega_IB; dq_j]` (docs/ALGORITHMS.md section 0).

use nalgebra::{DVector, Quaternion, UnitQuaternion};

use super::error::ModelError;
use super::robot::Model;
use super::spatial::{quat_to_matrix, Mat3, Vec3};

/// Base rotation (base to inertial) from `q`; the quaternion is normalized.
#[inline]
pub fn base_rotation(q: &[f64]) -> Mat3 {
    let n = (q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6]).sqrt();
    quat_to_matrix(q[3] / n, q[4] / n, q[5] / n, q[6] / n)
}

#[inline]
pub fn base_position(q: &[f64]) -> Vec3 {
    Vec3::new(q[0], q[1], q[2])
}

/// The configuration with the base at the origin, identity orientation, joints at zero.
pub fn neutral(model: &Model) -> DVector<f64> {
    let mut q = DVector::zeros(model.nq());
    q[3] = 1.0;
    q
}

/// Checks lengths and finiteness of a state; the quaternion must not be zero.
pub fn check_state(model: &Model, q: &[f64], u: Option<&[f64]>) -> Result<(), ModelError> {
    check_entries("q", q, model.nq())?;
    let n = (q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6]).sqrt();
    if n < 1e-9 {
        return Err(ModelError::State(
            "the base quaternion q[3..7] is zero".into(),
        ));
    }
    if let Some(u) = u {
        check_vector(model, "u", u)?;
    }
    Ok(())
}

/// Checks that a velocity-sized vector has `nv` finite entries.
pub fn check_vector(model: &Model, name: &str, x: &[f64]) -> Result<(), ModelError> {
    check_entries(name, x, model.nv())
}

/// Checks that `x` (called `name` in the error) has `len` finite entries.
fn check_entries(name: &str, x: &[f64], len: usize) -> Result<(), ModelError> {
    if x.len() != len {
        return Err(ModelError::State(format!(
            "{name} has {} numbers, the model needs {len}",
            x.len()
        )));
    }
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(ModelError::State(format!("{name}[{i}] is not finite")));
    }
    Ok(())
}

/// `q (+) u dt`: base position moves with the inertial-frame velocity, the
/// orientation by the exponential map of the body-frame angular velocity.
pub fn integrate(q: &[f64], u: &[f64], dt: f64, out: &mut [f64]) {
    for i in 0..3 {
        out[i] = q[i] + u[i] * dt;
    }
    let rot = UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[4], q[5], q[6]));
    let dr = UnitQuaternion::from_scaled_axis(Vec3::new(u[3], u[4], u[5]) * dt);
    let r = rot * dr;
    out[3] = r.w;
    out[4] = r.i;
    out[5] = r.j;
    out[6] = r.k;
    for i in 7..q.len() {
        out[i] = q[i] + u[i - 1] * dt;
    }
}
