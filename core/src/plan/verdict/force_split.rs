//! The contact forces a point-mass plan implies: its wrench split among the
//! stance feet by a small QP.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use crate::qp::active_set::ActiveSetSolver;
use crate::qp::DenseQp;

/// Splits the contact force `total` among the feet at `feet` (ground points)
/// with no moment about `com`, each force in its friction pyramid: the
/// shortfalls of the force and the moment are made as small as they can be
/// first (weighted far above the rest), then, among the splits that achieve
/// that, the one with the smallest joint torques relative to their limits
/// (`torque_rows[i]`: leg `i`'s `J^T` with each row divided by the joint's
/// limit). So a torque is only reported over its limit where no split of the
/// planned wrench keeps the joints within theirs (up to the sum-of-squares
/// choice, which spreads the load rather than minimising the worst joint).
pub(super) struct ForceSplit {
    solver: Vec<Option<ActiveSetSolver>>,
}

impl ForceSplit {
    pub(super) fn new() -> Self {
        Self {
            solver: (0..=4).map(|_| None).collect(),
        }
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn split(
        &mut self,
        feet: &[Vector3<f64>],
        torque_rows: &[Matrix3<f64>],
        com: &Vector3<f64>,
        total: &Vector3<f64>,
        mu: f64,
        lever: f64,
        weight: f64,
    ) -> Vec<Vector3<f64>> {
        let n = feet.len();
        if n == 0 {
            return Vec::new();
        }
        let nv = 3 * n;
        // Rows: the three force components, then the three moments scaled by
        // 1 / lever (a newton of force at the CoM height is as dear as its moment).
        let mut a = DMatrix::zeros(6, nv);
        for (i, r) in feet.iter().enumerate() {
            let d = (r - com) / lever;
            for c in 0..3 {
                a[(c, 3 * i + c)] = 1.0;
            }
            // (d x f): rows of the skew matrix of d.
            let s = Matrix3::new(0.0, -d.z, d.y, d.z, 0.0, -d.x, -d.y, d.x, 0.0);
            a.view_mut((3, 3 * i), (3, 3)).copy_from(&s);
        }
        let mut b = DVector::zeros(6);
        b.rows_mut(0, 3).copy_from(total);
        // A shortfall of 1 % of the weight costs 100, a joint at its limit 1.
        let w = 1e6 / (weight * weight).max(1e-9);
        let mut qp = DenseQp::new(nv);
        qp.hessian = a.transpose() * &a * (2.0 * w);
        for (i, t) in torque_rows.iter().enumerate() {
            let block = t.transpose() * t * 2.0 + Matrix3::identity() * 1e-9;
            let mut view = qp.hessian.view_mut((3 * i, 3 * i), (3, 3));
            view += block;
        }
        qp.gradient = -(a.transpose() * &b) * (2.0 * w);
        let mut a_in = DMatrix::zeros(4 * n, nv);
        for i in 0..n {
            for (k, (axis, sign)) in [(0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)]
                .into_iter()
                .enumerate()
            {
                // sign f_t - mu f_z <= 0
                a_in[(4 * i + k, 3 * i + axis)] = sign;
                a_in[(4 * i + k, 3 * i + 2)] = -mu;
            }
        }
        qp.a_in = a_in;
        qp.b_in = DVector::zeros(4 * n);
        let solver = self.solver[n].get_or_insert_with(|| ActiveSetSolver::new(nv, 0, 4 * n));
        match solver.solve(&qp) {
            Ok(s) => (0..n)
                .map(|i| Vector3::new(s.x[3 * i], s.x[3 * i + 1], s.x[3 * i + 2]))
                .collect(),
            // No split: share the vertical load evenly (torques still judged).
            Err(_) => vec![Vector3::new(0.0, 0.0, total.z.max(0.0) / n as f64); n],
        }
    }
}
