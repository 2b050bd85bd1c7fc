//! Leg inverse kinematics at a planned stance (docs/ALGORITHMS.md 8.2), for
//! the verdict's torques and reach and the body plan's torque rows.

use nalgebra::{DMatrix, DVector, Matrix3, UnitQuaternion, Vector3};

use crate::model::{Data, LegIk, Quadruped};

/// Per-leg inverse kinematics at the planned stance: the base placed so that
/// the robot's CoM is at the plan's (level, at the plan's heading), each foot
/// solved onto its planned position by damped Gauss-Newton within the joint
/// limits. Warm-started from the last solution, so dense samples cost a few
/// iterations each.
pub(crate) struct StanceKinematics<'a> {
    robot: &'a Quadruped,
    data: Data,
    q: DVector<f64>,
    jac: DMatrix<f64>,
    /// CoM in the base frame at the standing joints.
    com_in_base: Vector3<f64>,
    seed: [f64; 12],
}

impl<'a> StanceKinematics<'a> {
    pub(crate) fn new(robot: &'a Quadruped, joints: &[f64; 12]) -> Self {
        let model = &robot.model;
        let mut q = crate::model::config::neutral(model);
        q.as_mut_slice()[7..19].copy_from_slice(joints);
        let mut data = Data::new(model);
        let com = crate::model::center_of_mass(model, &mut data, q.as_slice());
        Self {
            robot,
            data,
            q,
            jac: DMatrix::zeros(3, model.nv()),
            com_in_base: com,
            seed: *joints,
        }
    }

    pub(crate) fn place_base(&mut self, com: &Vector3<f64>, yaw: f64) {
        self.place_base_turned(
            com,
            &UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        );
    }

    /// The base turned to `rot`, placed so that the robot's CoM is at `com`.
    pub(crate) fn place_base_turned(&mut self, com: &Vector3<f64>, rot: &UnitQuaternion<f64>) {
        let base = com - rot * self.com_in_base;
        let qv = self.q.as_mut_slice();
        qv[0..3].copy_from_slice(base.as_slice());
        qv[3] = rot.w;
        qv[4] = rot.i;
        qv[5] = rot.j;
        qv[6] = rot.k;
    }

    /// Solves `leg` onto `target`; returns the distance it misses by and the
    /// leg's 3 x 3 world-frame foot Jacobian there. From the last solution
    /// first; where that stalls (a stretched leg, a joint limit on the way),
    /// again from the standing pose.
    pub(crate) fn solve_leg(&mut self, leg: usize, target: &Vector3<f64>) -> (f64, Matrix3<f64>) {
        let warm = self.solve_leg_from_current(leg, target);
        if warm.0 < 1e-4 {
            return warm;
        }
        let kept: [f64; 3] = std::array::from_fn(|i| self.q[7 + 3 * leg + i]);
        for i in 0..3 {
            self.q[7 + 3 * leg + i] = self.seed[3 * leg + i];
        }
        let fresh = self.solve_leg_from_current(leg, target);
        if fresh.0 <= warm.0 {
            return fresh;
        }
        for (i, k) in kept.iter().enumerate() {
            self.q[7 + 3 * leg + i] = *k;
        }
        warm
    }

    fn solve_leg_from_current(&mut self, leg: usize, target: &Vector3<f64>) -> (f64, Matrix3<f64>) {
        let ik = LegIk {
            iterations: 40,
            tolerance: 1e-6,
            damping: 1e-4,
            within_limits: true,
        };
        let miss = self.robot.solve_leg(
            leg,
            target,
            &ik,
            &mut self.data,
            self.q.as_mut_slice(),
            &mut self.jac,
        );
        let cols = self.robot.legs[leg]
            .bodies
            .map(|b| self.robot.model.dof_of(b));
        (miss, Matrix3::from_fn(|r, c| self.jac[(r, cols[c])]))
    }

    /// `diag(1 / limit) J^T` of `leg` for its world-frame foot Jacobian
    /// `jac` (a joint without a limit: a row of zeros).
    pub(crate) fn torque_per_force(&self, leg: usize, jac: &Matrix3<f64>) -> Matrix3<f64> {
        let model = &self.robot.model;
        let mut t = jac.transpose();
        for (r, &b) in self.robot.legs[leg].bodies.iter().enumerate() {
            let limit = model.bodies[b].limits.effort;
            let scale = if limit.is_finite() && limit > 0.0 {
                1.0 / limit
            } else {
                0.0
            };
            t.row_mut(r).scale_mut(scale);
        }
        t
    }
}
