//! Small numeric helpers used across the core, each written once: the
//! base's heading and tilt from a configuration, and the slice kernels of
//! the dense solvers.

/// The heading: the yaw of the base's x axis turned into the world
/// (`atan2` of its y and x components), which stays right when the base
/// also rolls and pitches. `q` holds the quaternion at 3..7 as w, x, y, z.
pub fn heading_yaw(q: &[f64]) -> f64 {
    let (w, x, y, z) = (q[3], q[4], q[5], q[6]);
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// Base tilt from vertical (rad): the angle between the base's z axis and
/// the world's, from the configuration's quaternion `q[3..7]` (w, x, y, z).
pub fn tilt(q: &[f64]) -> f64 {
    let (x, y) = (q[4], q[5]);
    // The z component of the base z axis in the world (R's third column).
    let zz = 1.0 - 2.0 * (x * x + y * y);
    zz.clamp(-1.0, 1.0).acos()
}

/// `a . b` over the shorter of the two.
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    // Four accumulators: lets the compiler vectorize without reassociation licence.
    let len = a.len().min(b.len());
    let (a, b) = (&a[..len], &b[..len]);
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        acc[0] += x[0] * y[0];
        acc[1] += x[1] * y[1];
        acc[2] += x[2] * y[2];
        acc[3] += x[3] * y[3];
    }
    let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// `y += alpha x` over the shorter of the two.
#[inline]
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A base turned 1.2 rad, rolled and pitched: the heading stays 1.2,
    /// where `2 atan2(z, w)` (right only without roll and pitch) moves; the
    /// tilt is the angle of the base's z axis from vertical.
    #[test]
    fn heading_and_tilt_of_a_rolled_and_pitched_base() {
        let (roll, pitch, yaw) = (0.4f64, 0.3f64, 1.2f64);
        let r = nalgebra::UnitQuaternion::from_euler_angles(roll, pitch, yaw);
        let q = [0.0, 0.0, 0.5, r.w, r.i, r.j, r.k];
        assert!((heading_yaw(&q) - yaw).abs() < 1e-12);
        assert!((2.0 * q[6].atan2(q[3]) - yaw).abs() > 1e-3);
        let z = r * nalgebra::Vector3::z();
        assert!((tilt(&q) - z.z.acos()).abs() < 1e-12);
    }

    #[test]
    fn dot_and_axpy_against_the_plain_sums() {
        let a: Vec<f64> = (0..11).map(|i| i as f64 * 0.5 - 2.0).collect();
        let b: Vec<f64> = (0..11).map(|i| (i as f64).sin()).collect();
        let plain: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert!((dot(&a, &b) - plain).abs() < 1e-12);
        assert_eq!(
            dot(&a[..3], &b),
            a[..3].iter().zip(&b).map(|(x, y)| x * y).sum::<f64>()
        );
        let mut y = b.clone();
        axpy(2.0, &a, &mut y);
        for i in 0..11 {
            assert_eq!(y[i], b[i] + 2.0 * a[i]);
        }
    }
}
