//! Hierarchical whole-body controller (ALGORITHMS.md section 6): decision
//! `[du; lambda]`, three priority levels, joint torques by [3-11].

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::hierarchy::{solve_hierarchy, Level};
use crate::model::config::base_rotation;
use crate::model::{
    center_of_mass, crba, forward_kinematics_velocity, nonlinear_effects, point_bias_acceleration,
    Data, FootKinematics, Quadruped,
};
use crate::plan::swing::SwingPoint;
use crate::qp::QpError;

/// PD gains of the motion tasks [3-8, 3-9].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WbcGains {
    pub kp_com: f64,
    pub kd_com: f64,
    pub kp_orientation: f64,
    pub kd_orientation: f64,
    pub kp_swing: f64,
    pub kd_swing: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WbcSettings {
    /// Friction coefficient of the pyramid [3-3..3-6]. The pyramid's corners reach
    /// `sqrt(2) mu`, so 0.55 keeps the whole pyramid inside a 0.8 friction cone.
    pub mu: f64,
    pub gains: WbcGains,
    /// Weight of `du` against `lambda` in the last level (makes the solution unique).
    pub du_weight: f64,
    /// Scale on the URDF torque limits [3-7].
    pub torque_limit_scale: f64,
}

impl Default for WbcSettings {
    fn default() -> Self {
        Self {
            mu: 0.55,
            gains: WbcGains {
                kp_com: 100.0,
                kd_com: 20.0,
                kp_orientation: 150.0,
                kd_orientation: 25.0,
                kp_swing: 800.0,
                kd_swing: 60.0,
            },
            du_weight: 1e-3,
            torque_limit_scale: 1.0,
        }
    }
}

/// What the controller tracks this tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionReference {
    pub com_position: Vector3<f64>,
    pub com_velocity: Vector3<f64>,
    pub com_acceleration: Vector3<f64>,
    /// Desired base orientation (base to world).
    pub base_orientation: Matrix3<f64>,
    /// Desired base angular velocity and acceleration in the world frame.
    pub base_angular_velocity: Vector3<f64>,
    pub base_angular_acceleration: Vector3<f64>,
    /// Desired foot motion (used for the feet not in contact).
    pub feet: [SwingPoint; 4],
    /// Feet in contact this tick.
    pub contacts: [bool; 4],
}

#[derive(Clone, Debug)]
pub struct WbcOutput {
    pub tau: [f64; 12],
    pub du: DVector<f64>,
    /// Contact forces in the world frame (zero for feet not in contact).
    pub forces: [Vector3<f64>; 4],
    /// `max(|lambda_x|, |lambda_y|) / (mu lambda_n)` per contact foot: 1 is the
    /// edge of the friction pyramid the controller enforces.
    pub friction_use: [f64; 4],
    /// Inequality slack needed per level (0 when the limits could all be met).
    pub slacks: Vec<f64>,
    pub null_dims: Vec<usize>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum WbcError {
    InvalidState(String),
    Solver(QpError),
}

impl std::fmt::Display for WbcError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WbcError::InvalidState(m) => write!(f, "whole-body controller: invalid state: {m}"),
            WbcError::Solver(e) => write!(f, "whole-body controller: {e}"),
        }
    }
}

impl std::error::Error for WbcError {}

/// The controller with its scratch buffers.
#[derive(Clone, Debug)]
pub struct WholeBodyController {
    pub settings: WbcSettings,
    data: Data,
    feet: FootKinematics,
}

/// Rotation vector of `r` (log map of SO(3)).
pub fn rotation_log(r: &Matrix3<f64>) -> Vector3<f64> {
    let rot = nalgebra::Rotation3::from_matrix_unchecked(*r);
    rot.scaled_axis()
}

impl WholeBodyController {
    pub fn new(robot: &Quadruped, settings: WbcSettings) -> Self {
        Self {
            settings,
            data: Data::new(&robot.model),
            feet: FootKinematics::new(&robot.model),
        }
    }

    /// Joint torques that track `reference` at the measured state `(q, u)`.
    pub fn compute(
        &mut self,
        robot: &Quadruped,
        q: &[f64],
        u: &[f64],
        reference: &MotionReference,
    ) -> Result<WbcOutput, WbcError> {
        let model = &robot.model;
        crate::model::config::check_state(model, q, Some(u))
            .map_err(|e| WbcError::InvalidState(e.to_string()))?;
        let nv = model.nv();
        let contacts: Vec<usize> = (0..4).filter(|&k| reference.contacts[k]).collect();
        let nc = contacts.len();
        let n = nv + 3 * nc;
        let m = crba(model, &mut self.data, q).clone();
        let h = DVector::from_column_slice(nonlinear_effects(model, &mut self.data, q, u));
        let com = center_of_mass(model, &mut self.data, q);
        let jcom = self.data.com_jacobian.clone();
        self.feet.update(robot, &mut self.data, q, u);
        // CoM bias: mass-weighted velocity-product accelerations of the body centres of mass.
        forward_kinematics_velocity(model, &mut self.data, q, u);
        let mut com_bias = Vector3::zeros();
        for (i, b) in model.bodies.iter().enumerate() {
            com_bias += point_bias_acceleration(&self.data, i, &b.inertia.com()) * b.inertia.m;
        }
        com_bias /= model.total_mass();
        let uvec = DVector::from_column_slice(u);
        let com_vel = &jcom * &uvec;
        let rot = base_rotation(q);
        let omega_b = Vector3::new(u[3], u[4], u[5]);

        // Level 1: floating-base equations of motion [3-1], no contact motion [3-2],
        // friction pyramids [3-3..3-6], torque limits [3-7].
        let mut l1 = Level::new(n);
        l1.a_eq = DMatrix::zeros(6 + 3 * nc, n);
        l1.b_eq = DVector::zeros(6 + 3 * nc);
        l1.a_eq.view_mut((0, 0), (6, nv)).copy_from(&m.rows(0, 6));
        for (c, &leg) in contacts.iter().enumerate() {
            let j = &self.feet.jacobian[leg];
            // -J_fb^T lambda
            for r in 0..6 {
                for k in 0..3 {
                    l1.a_eq[(r, nv + 3 * c + k)] = -j[(k, r)];
                }
            }
            l1.a_eq.view_mut((6 + 3 * c, 0), (3, nv)).copy_from(j);
            for k in 0..3 {
                l1.b_eq[6 + 3 * c + k] = -self.feet.bias[leg][k];
            }
        }
        for r in 0..6 {
            l1.b_eq[r] = -h[r];
        }
        let mu = self.settings.mu;
        let nj = nv - 6;
        l1.d = DMatrix::zeros(4 * nc + 2 * nj, n);
        l1.f = DVector::zeros(4 * nc + 2 * nj);
        for c in 0..nc {
            let o = nv + 3 * c;
            let rows = [(0usize, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)];
            for (i, (axis, sign)) in rows.iter().enumerate() {
                // sign * lambda_t - mu lambda_n <= 0
                l1.d[(4 * c + i, o + axis)] = *sign;
                l1.d[(4 * c + i, o + 2)] = -mu;
            }
        }
        for jn in 0..nj {
            let row = 6 + jn;
            let limit = model.bodies[jn + 1].limits.effort * self.settings.torque_limit_scale;
            let limit = if limit.is_finite() && limit > 0.0 {
                limit
            } else {
                1e6
            };
            let r0 = 4 * nc + 2 * jn;
            for col in 0..nv {
                l1.d[(r0, col)] = m[(row, col)];
                l1.d[(r0 + 1, col)] = -m[(row, col)];
            }
            for (c, &leg) in contacts.iter().enumerate() {
                for k in 0..3 {
                    let v = -self.feet.jacobian[leg][(k, row)];
                    l1.d[(r0, nv + 3 * c + k)] = v;
                    l1.d[(r0 + 1, nv + 3 * c + k)] = -v;
                }
            }
            l1.f[r0] = limit - h[row];
            l1.f[r0 + 1] = limit + h[row];
        }

        // Level 2: CoM [3-8], base orientation [3-9], swing feet.
        let g = self.settings.gains;
        let swing: Vec<usize> = (0..4).filter(|&k| !reference.contacts[k]).collect();
        let mut l2 = Level::new(n);
        let rows2 = 6 + 3 * swing.len();
        l2.a_task = DMatrix::zeros(rows2, n);
        l2.b_task = DVector::zeros(rows2);
        l2.a_task.view_mut((0, 0), (3, nv)).copy_from(&jcom);
        let com_acc = reference.com_acceleration
            + (reference.com_velocity - Vector3::new(com_vel[0], com_vel[1], com_vel[2]))
                * g.kd_com
            + (reference.com_position - com) * g.kp_com
            - com_bias;
        l2.b_task.rows_mut(0, 3).copy_from(&com_acc);
        for k in 0..3 {
            l2.a_task[(3 + k, 3 + k)] = 1.0;
        }
        let err = rotation_log(&(rot.transpose() * reference.base_orientation));
        let omega_d_b = rot.transpose() * reference.base_angular_velocity;
        let ang_acc = rot.transpose() * reference.base_angular_acceleration
            + err * g.kp_orientation
            + (omega_d_b - omega_b) * g.kd_orientation;
        l2.b_task.rows_mut(3, 3).copy_from(&ang_acc);
        for (s, &leg) in swing.iter().enumerate() {
            let r = 6 + 3 * s;
            l2.a_task
                .view_mut((r, 0), (3, nv))
                .copy_from(&self.feet.jacobian[leg]);
            let vel = &self.feet.jacobian[leg] * &uvec;
            let d = &reference.feet[leg];
            let acc = d.a
                + (d.v - Vector3::new(vel[0], vel[1], vel[2])) * g.kd_swing
                + (d.p - self.feet.position[leg]) * g.kp_swing
                - self.feet.bias[leg];
            l2.b_task.rows_mut(r, 3).copy_from(&acc);
        }

        // Level 3: contact-force minimization [3-10], a little du for uniqueness.
        let mut l3 = Level::new(n);
        l3.a_task = DMatrix::zeros(n, n);
        l3.b_task = DVector::zeros(n);
        let w = self.settings.du_weight.sqrt();
        for i in 0..nv {
            l3.a_task[(i, i)] = w;
        }
        for i in nv..n {
            l3.a_task[(i, i)] = 1.0;
        }

        let sol = solve_hierarchy(&[l1, l2, l3], n, 1e-9).map_err(WbcError::Solver)?;
        let x = &sol.x;
        let du = x.rows(0, nv).into_owned();
        let mut forces = [Vector3::zeros(); 4];
        let mut friction_use = [0.0; 4];
        for (c, &leg) in contacts.iter().enumerate() {
            let f = Vector3::new(x[nv + 3 * c], x[nv + 3 * c + 1], x[nv + 3 * c + 2]);
            forces[leg] = f;
            friction_use[leg] = if f.z > 1e-9 {
                f.x.abs().max(f.y.abs()) / (mu * f.z)
            } else {
                0.0
            };
        }
        // Joint torques [3-11]: tau = M_j du - J_s,j^T lambda + h_j.
        let mut tau = [0.0; 12];
        let mdu = &m * &du;
        for (jn, t) in tau.iter_mut().enumerate().take(nj.min(12)) {
            let row = 6 + jn;
            let mut v = mdu[row] + h[row];
            for (c, &leg) in contacts.iter().enumerate() {
                for k in 0..3 {
                    v -= self.feet.jacobian[leg][(k, row)] * x[nv + 3 * c + k];
                }
            }
            *t = v;
        }
        Ok(WbcOutput {
            tau,
            du,
            forces,
            friction_use,
            slacks: sol.slacks,
            null_dims: sol.null_dims,
        })
    }
}
