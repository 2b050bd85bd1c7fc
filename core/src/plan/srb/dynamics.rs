//! One step of the single rigid body's linearised dynamics (docs/ALGORITHMS.md 10.2).

use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector3};

use super::model::{SrbModel, OMEGA, POSITION, STATE, THETA, VELOCITY};

/// The map of one step of length `h` with the forces held:
/// `x+ = A x + B u + c`, `u = [f_LF, f_RF, f_LH, f_RH]` (world frame, N).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    pub a: SMatrix<f64, STATE, STATE>,
    pub b: SMatrix<f64, STATE, 12>,
    pub c: SVector<f64, STATE>,
}

/// The skew matrix `[r]x` with `[r]x f = r x f`.
pub fn skew(r: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -r.z, r.y, r.z, 0.0, -r.x, -r.y, r.x, 0.0)
}

/// The world-frame inverse inertia at yaw `yaw` (roll and pitch neglected).
pub fn world_inverse_inertia(model: &SrbModel, yaw: f64) -> Matrix3<f64> {
    let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
    rz.matrix() * model.inertia_inverse * rz.matrix().transpose()
}

/// The continuous dynamics [10-1..10-3], linearised about the reference yaw
/// `yaw` and with the lever arms `levers[i] = r_i - p_ref` held,
///
/// `dtheta = R_z(yaw)^T omega`, `dp = v`,
/// `domega = I_W^-1 sum r_i x f_i`, `dv = sum f_i / m + g`,
///
/// integrated exactly over `h` for constant forces: the state part of the
/// system matrix is nilpotent (`A_c^2 = 0`), so `exp(A_c h) = I + A_c h` and
/// the input enters through `(h I + h^2/2 A_c)`.
pub fn transition(model: &SrbModel, yaw: f64, levers: &[Vector3<f64>; 4], h: f64) -> Transition {
    let rz_t: Matrix3<f64> = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
        .matrix()
        .transpose();
    let iw_inv = world_inverse_inertia(model, yaw);
    let mut a = SMatrix::<f64, STATE, STATE>::identity();
    a.fixed_view_mut::<3, 3>(THETA, OMEGA)
        .copy_from(&(rz_t * h));
    a.fixed_view_mut::<3, 3>(POSITION, VELOCITY)
        .copy_from(&(Matrix3::identity() * h));
    let mut b = SMatrix::<f64, STATE, 12>::zeros();
    let inv_m = 1.0 / model.mass;
    for (i, r) in levers.iter().enumerate() {
        let turn = iw_inv * skew(r);
        b.fixed_view_mut::<3, 3>(OMEGA, 3 * i)
            .copy_from(&(turn * h));
        b.fixed_view_mut::<3, 3>(THETA, 3 * i)
            .copy_from(&(rz_t * turn * (0.5 * h * h)));
        b.fixed_view_mut::<3, 3>(VELOCITY, 3 * i)
            .copy_from(&(Matrix3::identity() * (inv_m * h)));
        b.fixed_view_mut::<3, 3>(POSITION, 3 * i)
            .copy_from(&(Matrix3::identity() * (inv_m * 0.5 * h * h)));
    }
    let mut c = SVector::<f64, STATE>::zeros();
    c[VELOCITY + 2] = -model.gravity * h;
    c[POSITION + 2] = -0.5 * model.gravity * h * h;
    Transition { a, b, c }
}

impl Transition {
    /// The state after the step.
    pub fn apply(&self, x: &SVector<f64, STATE>, u: &SVector<f64, 12>) -> SVector<f64, STATE> {
        self.a * x + self.b * u + self.c
    }
}

/// Linear and angular acceleration the forces `f` give the body whose CoM is
/// at lever arms `levers` from the feet, at yaw `yaw` [10-2, 10-3].
pub fn accelerations(
    model: &SrbModel,
    yaw: f64,
    levers: &[Vector3<f64>; 4],
    f: &[Vector3<f64>; 4],
) -> (Vector3<f64>, Vector3<f64>) {
    let total: Vector3<f64> = f.iter().sum();
    let moment: Vector3<f64> = levers.iter().zip(f).map(|(r, f)| r.cross(f)).sum();
    let a = total / model.mass - Vector3::new(0.0, 0.0, model.gravity);
    (a, world_inverse_inertia(model, yaw) * moment)
}
