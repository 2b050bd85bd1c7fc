//! The ZMP and its support-polygon edge constraint [2-12..2-17], flat ground (n = e_z).

use nalgebra::{Vector2, Vector3};

/// Explicit ZMP on the ground plane [2-12]: `x - z ddx / (g0 + ddz)`, or `None`
/// when the vertical contact force would not be positive (`g0 + ddz <= 0`).
pub fn zmp(p: &Vector3<f64>, a: &Vector3<f64>, g0: f64) -> Option<Vector2<f64>> {
    let den = g0 + a.z;
    if den <= 1e-9 {
        return None;
    }
    Some(Vector2::new(p.x - p.z * a.x / den, p.y - p.z * a.y / den))
}

/// Edge constraint [2-16], in the sign that is non-negative exactly when the ZMP
/// lies on the inner side of the edge `d . x + r >= 0` (d the unit inward normal):
///
/// `h(p, a) = (g0 + a_z)(d . p_xy + r) - p_z (d . a_xy)`.
///
/// This is `-(d^T S(n) S(p)(g - a) + r n^T (g - a))` for n = e_z, g = (0, 0, -g0):
/// the notes' form multiplied by `n^T F^gi = -m (g0 + a_z) < 0`, hence the flipped sign.
#[inline]
pub fn edge_constraint(
    d: &Vector2<f64>,
    r: f64,
    p: &Vector3<f64>,
    a: &Vector3<f64>,
    g0: f64,
) -> f64 {
    (g0 + a.z) * (d.x * p.x + d.y * p.y + r) - p.z * (d.x * a.x + d.y * a.y)
}

/// How far the ZMP lies outside the edge (m, 0 inside), from the edge constraint:
/// `-h / (g0 + a_z)`. Near liftoff the normal force vanishes and the ZMP is
/// undefined, so the divisor is kept at least a tenth of `g0`: the figure stays
/// finite and bounds the true distance wherever the force is a tenth of the weight or more.
pub fn outside_distance(
    d: &Vector2<f64>,
    r: f64,
    p: &Vector3<f64>,
    a: &Vector3<f64>,
    g0: f64,
) -> f64 {
    let h = edge_constraint(d, r, p, a, g0);
    (-h / (g0 + a.z).max(0.1 * g0)).max(0.0)
}

/// Gradient of [`edge_constraint`] with respect to `p` and `a` [2-17].
#[inline]
pub fn edge_gradient(
    d: &Vector2<f64>,
    r: f64,
    p: &Vector3<f64>,
    a: &Vector3<f64>,
    g0: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let w = g0 + a.z;
    let dp = Vector3::new(w * d.x, w * d.y, -(d.x * a.x + d.y * a.y));
    let da = Vector3::new(-p.z * d.x, -p.z * d.y, d.x * p.x + d.y * p.y + r);
    (dp, da)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The constraint is non-negative exactly when the explicit ZMP is inside the half-plane.
    #[test]
    fn sign_agrees_with_explicit_zmp() {
        let mut seed = 99u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..5000 {
            let ang = 3.2 * next();
            let d = Vector2::new(ang.cos(), ang.sin());
            let r = 0.3 * next();
            let p = Vector3::new(0.3 * next(), 0.3 * next(), 0.5 + 0.1 * next());
            let a = Vector3::new(5.0 * next(), 5.0 * next(), 5.0 * next());
            let h = edge_constraint(&d, r, &p, &a, 9.81);
            let z = zmp(&p, &a, 9.81).expect("positive normal force");
            let inside = d.dot(&z) + r;
            assert_eq!(h >= 0.0, inside >= 0.0, "h {h} vs explicit {inside}");
            assert!((h - (9.81 + a.z) * inside).abs() < 1e-12);
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let d = Vector2::new(0.6, -0.8);
        let (r, g0) = (0.12, 9.81);
        let p = Vector3::new(0.1, -0.2, 0.5);
        let a = Vector3::new(1.5, -0.7, 2.0);
        let (gp, ga) = edge_gradient(&d, r, &p, &a, g0);
        let e = 1e-6;
        for i in 0..3 {
            let mut dp = Vector3::zeros();
            dp[i] = e;
            let fd_p = (edge_constraint(&d, r, &(p + dp), &a, g0)
                - edge_constraint(&d, r, &(p - dp), &a, g0))
                / (2.0 * e);
            let fd_a = (edge_constraint(&d, r, &p, &(a + dp), g0)
                - edge_constraint(&d, r, &p, &(a - dp), g0))
                / (2.0 * e);
            assert!((fd_p - gp[i]).abs() < 1e-8 && (fd_a - ga[i]).abs() < 1e-8);
        }
    }
}
