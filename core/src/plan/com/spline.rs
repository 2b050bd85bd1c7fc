//! Quintic CoM splines in local time [1-9..1-11] and their acceleration cost [2-1].

use nalgebra::{Matrix6, Vector3};

/// `eta(t) = [t^5 t^4 t^3 t^2 t 1]` [1-9].
#[inline]
pub fn eta(t: f64) -> [f64; 6] {
    let t2 = t * t;
    let t3 = t2 * t;
    [t3 * t2, t2 * t2, t3, t2, t, 1.0]
}

/// `deta(t) = [5t^4 4t^3 3t^2 2t 1 0]` [1-10].
#[inline]
pub fn deta(t: f64) -> [f64; 6] {
    let t2 = t * t;
    [5.0 * t2 * t2, 4.0 * t2 * t, 3.0 * t2, 2.0 * t, 1.0, 0.0]
}

/// `ddeta(t) = [20t^3 12t^2 6t 2 0 0]` [1-11] (the notes print `deta` here by mistake).
#[inline]
pub fn ddeta(t: f64) -> [f64; 6] {
    let t2 = t * t;
    [20.0 * t2 * t, 12.0 * t2, 6.0 * t, 2.0, 0.0, 0.0]
}

#[inline]
fn dot6(a: &[f64; 6], c: &[f64; 6]) -> f64 {
    a.iter().zip(c).map(|(x, y)| x * y).sum()
}

/// `Q_k` with `int_0^T ddx(t)^2 dt = alpha^T Q_k alpha` for one axis [2-1]
/// (rows and columns a5, a4, a3, a2, a1, a0).
pub fn acceleration_cost(duration: f64) -> Matrix6<f64> {
    let t = duration;
    let (t2, t3) = (t * t, t * t * t);
    let (t4, t5, t6) = (t3 * t, t3 * t2, t3 * t3);
    let t7 = t4 * t3;
    let mut q = Matrix6::zeros();
    let block = [
        [400.0 / 7.0 * t7, 40.0 * t6, 24.0 * t5, 10.0 * t4],
        [40.0 * t6, 28.8 * t5, 18.0 * t4, 8.0 * t3],
        [24.0 * t5, 18.0 * t4, 12.0 * t3, 6.0 * t2],
        [10.0 * t4, 8.0 * t3, 6.0 * t2, 4.0 * t],
    ];
    for (r, row) in block.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            q[(r, c)] = *v;
        }
    }
    q
}

/// One segment of the CoM motion: a quintic per axis in local time.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ComSpline {
    /// Start of the segment in horizon time (s).
    pub start: f64,
    pub duration: f64,
    /// Coefficients `[a5 a4 a3 a2 a1 a0]` for x, y, z.
    pub coeffs: [[f64; 6]; 3],
    /// A flight segment: the arc follows from the previous segment and gravity,
    /// it has no free coefficients.
    pub ballistic: bool,
}

impl ComSpline {
    /// The ballistic arc from position `p0` and velocity `v0` under gravity `g`.
    pub fn ballistic(
        start: f64,
        duration: f64,
        p0: Vector3<f64>,
        v0: Vector3<f64>,
        g: Vector3<f64>,
    ) -> Self {
        let mut coeffs = [[0.0; 6]; 3];
        for ax in 0..3 {
            coeffs[ax] = [0.0, 0.0, 0.0, 0.5 * g[ax], v0[ax], p0[ax]];
        }
        Self {
            start,
            duration,
            coeffs,
            ballistic: true,
        }
    }

    #[inline]
    fn eval(&self, basis: [f64; 6]) -> Vector3<f64> {
        Vector3::new(
            dot6(&basis, &self.coeffs[0]),
            dot6(&basis, &self.coeffs[1]),
            dot6(&basis, &self.coeffs[2]),
        )
    }

    /// Position at local time `t`.
    pub fn position(&self, t: f64) -> Vector3<f64> {
        self.eval(eta(t))
    }

    pub fn velocity(&self, t: f64) -> Vector3<f64> {
        self.eval(deta(t))
    }

    pub fn acceleration(&self, t: f64) -> Vector3<f64> {
        self.eval(ddeta(t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `Q_k` against Simpson integration of the squared acceleration.
    #[test]
    fn acceleration_cost_matches_numerical_integration() {
        let coeffs = [0.7, -1.3, 2.1, 0.4, -0.8, 0.3];
        for &dt in &[0.05, 0.2, 0.4, 1.1] {
            let q = acceleration_cost(dt);
            let a = nalgebra::Vector6::from_column_slice(&coeffs);
            let exact = a.dot(&(q * a));
            let n = 2000;
            let h = dt / n as f64;
            let f = |t: f64| dot6(&ddeta(t), &coeffs).powi(2);
            let mut s = f(0.0) + f(dt);
            for i in 1..n {
                s += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
            }
            let numeric = s * h / 3.0;
            assert!(
                (exact - numeric).abs() < 1e-9 * numeric.abs().max(1.0),
                "{exact} vs {numeric}"
            );
        }
    }

    #[test]
    fn basis_derivatives_match_finite_differences() {
        let t = 0.37;
        let e = 1e-6;
        for i in 0..6 {
            let d = (eta(t + e)[i] - eta(t - e)[i]) / (2.0 * e);
            assert!((d - deta(t)[i]).abs() < 1e-8);
            let dd = (deta(t + e)[i] - deta(t - e)[i]) / (2.0 * e);
            assert!((dd - ddeta(t)[i]).abs() < 1e-8);
        }
    }
}
