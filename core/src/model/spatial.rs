//! Spatial (6D) algebra in Featherstone's form, angular part first.
//!
//! Small `Copy` value types over nalgebra's fixed-size vectors, so every
//! recursive algorithm runs on the stack and allocates nothing.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

pub type Vec3 = Vector3<f64>;
pub type Mat3 = Matrix3<f64>;

/// Skew-symmetric matrix `S(a)` with `S(a) b = a x b`.
#[inline]
pub fn skew(a: &Vec3) -> Mat3 {
    Mat3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// A spatial motion vector (twist or spatial acceleration) in some body's coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    /// Angular part.
    pub w: Vec3,
    /// Linear part: velocity of the point at the frame origin (spatial, not classical).
    pub v: Vec3,
}

/// A spatial force vector (wrench) in some body's coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Force {
    /// Moment about the frame origin.
    pub n: Vec3,
    /// Force.
    pub f: Vec3,
}

/// What a spatial vector type of two 3-vector halves (`$first` the angular
/// one) does alike: its sum, and its conversions to and from one 6-vector,
/// the halves stacked.
macro_rules! six_vector {
    ($ty:ident, $first:ident, $second:ident) => {
        impl $ty {
            #[inline]
            pub fn as_vector6(&self) -> Vector6<f64> {
                let (a, b) = (&self.$first, &self.$second);
                Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
            }

            #[inline]
            pub fn from_vector6(x: &Vector6<f64>) -> Self {
                Self {
                    $first: Vec3::new(x[0], x[1], x[2]),
                    $second: Vec3::new(x[3], x[4], x[5]),
                }
            }
        }

        impl std::ops::Add for $ty {
            type Output = $ty;
            #[inline]
            fn add(self, o: $ty) -> $ty {
                $ty {
                    $first: self.$first + o.$first,
                    $second: self.$second + o.$second,
                }
            }
        }
    };
}

six_vector!(Motion, w, v);
six_vector!(Force, n, f);

impl Motion {
    pub const ZERO: Motion = Motion {
        w: Vec3::new(0.0, 0.0, 0.0),
        v: Vec3::new(0.0, 0.0, 0.0),
    };

    #[inline]
    pub fn new(w: Vec3, v: Vec3) -> Self {
        Self { w, v }
    }

    /// Motion cross product `self x m`.
    #[inline]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            w: self.w.cross(&m.w),
            v: self.w.cross(&m.v) + self.v.cross(&m.w),
        }
    }

    /// Force cross product `self x* f`.
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            n: self.w.cross(&f.n) + self.v.cross(&f.f),
            f: self.w.cross(&f.f),
        }
    }

    #[inline]
    pub fn scaled(&self, s: f64) -> Motion {
        Motion {
            w: self.w * s,
            v: self.v * s,
        }
    }
}

impl Force {
    pub const ZERO: Force = Force {
        n: Vec3::new(0.0, 0.0, 0.0),
        f: Vec3::new(0.0, 0.0, 0.0),
    };

    /// Power pairing `m . f`.
    #[inline]
    pub fn dot(&self, m: &Motion) -> f64 {
        self.n.dot(&m.w) + self.f.dot(&m.v)
    }
}

impl std::ops::AddAssign for Force {
    #[inline]
    fn add_assign(&mut self, o: Force) {
        self.n += o.n;
        self.f += o.f;
    }
}

impl std::ops::Sub for Force {
    type Output = Force;
    #[inline]
    fn sub(self, o: Force) -> Force {
        Force {
            n: self.n - o.n,
            f: self.f - o.f,
        }
    }
}

/// Pose of a child frame in a parent frame: `x_parent = rot * x_child + trans`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Child-to-parent rotation.
    pub rot: Mat3,
    /// Child origin in parent coordinates.
    pub trans: Vec3,
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Pose {
    pub const IDENTITY: Pose = Pose {
        rot: Mat3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        trans: Vec3::new(0.0, 0.0, 0.0),
    };

    #[inline]
    pub fn new(rot: Mat3, trans: Vec3) -> Self {
        Self { rot, trans }
    }

    /// URDF `<origin xyz rpy>`: fixed-axis roll, pitch, yaw, `R = Rz(y) Ry(p) Rx(r)`.
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        Self {
            rot: rpy_to_matrix(rpy),
            trans: Vec3::new(xyz[0], xyz[1], xyz[2]),
        }
    }

    /// Composition `self * other` (other expressed in self's child frame).
    #[inline]
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            rot: self.rot * other.rot,
            trans: self.rot * other.trans + self.trans,
        }
    }

    #[inline]
    pub fn inverse(&self) -> Pose {
        let rt = self.rot.transpose();
        Pose {
            rot: rt,
            trans: -(rt * self.trans),
        }
    }

    #[inline]
    pub fn transform_point(&self, p: &Vec3) -> Vec3 {
        self.rot * p + self.trans
    }

    /// Motion from parent to child coordinates.
    #[inline]
    pub fn motion_to_child(&self, m: &Motion) -> Motion {
        let rt = self.rot.transpose();
        Motion {
            w: rt * m.w,
            v: rt * (m.v - self.trans.cross(&m.w)),
        }
    }

    /// Motion from child to parent coordinates.
    #[inline]
    pub fn motion_to_parent(&self, m: &Motion) -> Motion {
        let w = self.rot * m.w;
        Motion {
            w,
            v: self.rot * m.v + self.trans.cross(&w),
        }
    }

    /// Force from child to parent coordinates (`X^T f` for the motion transform X parent->child).
    #[inline]
    pub fn force_to_parent(&self, f: &Force) -> Force {
        let ff = self.rot * f.f;
        Force {
            n: self.rot * f.n + self.trans.cross(&ff),
            f: ff,
        }
    }

    /// Motion transform parent -> child as a 6x6 matrix (angular first).
    pub fn motion_matrix_to_child(&self) -> Matrix6<f64> {
        let rt = self.rot.transpose();
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&rt);
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&rt);
        x.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(-(rt * skew(&self.trans))));
        x
    }
}

impl Pose {
    /// `X^T I X` for a symmetric 6x6 (articulated) inertia `I` in child
    /// coordinates, X the motion transform parent -> child: the same inertia in
    /// parent coordinates, computed blockwise (about half the work of two 6x6 products).
    pub fn inertia6_to_parent(&self, ia: &Matrix6<f64>) -> Matrix6<f64> {
        let r = &self.rot;
        let rt = r.transpose();
        let a: Mat3 = ia.fixed_view::<3, 3>(0, 0).into_owned();
        let b: Mat3 = ia.fixed_view::<3, 3>(0, 3).into_owned();
        let c: Mat3 = ia.fixed_view::<3, 3>(3, 3).into_owned();
        let a1 = r * a * rt;
        let b1 = r * b * rt;
        let c1 = r * c * rt;
        let s = skew(&self.trans);
        let b1s = b1 * s;
        let sc = s * c1;
        let a2 = a1 - b1s - b1s.transpose() - sc * s;
        let b2 = b1 + sc;
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&a2);
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&b2);
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&b2.transpose());
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&c1);
        out
    }
}

/// Rotation matrix from URDF roll-pitch-yaw.
pub fn rpy_to_matrix(rpy: [f64; 3]) -> Mat3 {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    Mat3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// Rotation by `angle` about the unit `axis` (Rodrigues, written out: no matrix products).
#[inline]
pub fn axis_angle(axis: &Vec3, angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    let (x, y, z) = (axis.x, axis.y, axis.z);
    Mat3::new(
        t * x * x + c,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        t * y * y + c,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        t * z * z + c,
    )
}

/// Rotation matrix of a unit quaternion stored (w, x, y, z).
#[inline]
pub fn quat_to_matrix(w: f64, x: f64, y: f64, z: f64) -> Mat3 {
    Mat3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    )
}

/// Rigid-body inertia about a frame origin: mass `m`, first moment `h = m c`,
/// rotational inertia `ibar` about the origin (not the centre of mass).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RigidInertia {
    pub m: f64,
    pub h: Vec3,
    pub ibar: Mat3,
}

impl RigidInertia {
    pub const ZERO: RigidInertia = RigidInertia {
        m: 0.0,
        h: Vec3::new(0.0, 0.0, 0.0),
        ibar: Mat3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// From mass, centre of mass and rotational inertia about the centre of mass.
    pub fn from_com(m: f64, com: Vec3, i_com: Mat3) -> Self {
        let sc = skew(&com);
        Self {
            m,
            h: com * m,
            ibar: i_com - sc * sc * m,
        }
    }

    /// Centre of mass (origin for a massless body).
    pub fn com(&self) -> Vec3 {
        if self.m > 0.0 {
            self.h / self.m
        } else {
            Vec3::zeros()
        }
    }

    /// Rotational inertia about the centre of mass.
    pub fn inertia_about_com(&self) -> Mat3 {
        if self.m > 0.0 {
            let sc = skew(&self.com());
            self.ibar + sc * sc * self.m
        } else {
            self.ibar
        }
    }

    /// `I v` (momentum of a body moving with twist v).
    #[inline]
    pub fn mul_motion(&self, v: &Motion) -> Force {
        Force {
            n: self.ibar * v.w + self.h.cross(&v.v),
            f: v.v * self.m - self.h.cross(&v.w),
        }
    }

    /// The same inertia expressed in the parent frame of `pose`.
    #[inline]
    pub fn to_parent(&self, pose: &Pose) -> RigidInertia {
        let rh = pose.rot * self.h;
        let p = &pose.trans;
        // -S(Rh)S(p) - S(p)S(Rh) - m S(p)S(p), with S(a)S(b) = b a^T - (a.b) I.
        let outer = p * rh.transpose();
        let shift = Mat3::identity() * (2.0 * rh.dot(p) + self.m * p.dot(p))
            - outer
            - outer.transpose()
            - p * p.transpose() * self.m;
        RigidInertia {
            m: self.m,
            h: rh + p * self.m,
            ibar: pose.rot * self.ibar * pose.rot.transpose() + shift,
        }
    }

    /// 6x6 spatial inertia matrix (angular first).
    pub fn as_matrix6(&self) -> Matrix6<f64> {
        let sh = skew(&self.h);
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.ibar);
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&sh);
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&sh.transpose());
        out.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Mat3::identity() * self.m));
        out
    }
}

impl std::ops::Add for RigidInertia {
    type Output = RigidInertia;
    fn add(self, o: RigidInertia) -> RigidInertia {
        RigidInertia {
            m: self.m + o.m,
            h: self.h + o.h,
            ibar: self.ibar + o.ibar,
        }
    }
}

impl std::ops::AddAssign for RigidInertia {
    fn add_assign(&mut self, o: RigidInertia) {
        self.m += o.m;
        self.h += o.h;
        self.ibar += o.ibar;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_pose() -> Pose {
        Pose::from_xyz_rpy([0.3, -0.2, 0.5], [0.4, -0.7, 1.1])
    }

    #[test]
    fn motion_round_trip_and_matrix_agree() {
        let p = sample_pose();
        let m = Motion::new(Vec3::new(0.1, -0.4, 0.9), Vec3::new(1.0, 2.0, -0.5));
        let c = p.motion_to_child(&m);
        let back = p.motion_to_parent(&c);
        assert!((back.w - m.w).norm() < 1e-14 && (back.v - m.v).norm() < 1e-14);
        let x = p.motion_matrix_to_child();
        assert!((x * m.as_vector6() - c.as_vector6()).norm() < 1e-14);
    }

    #[test]
    fn force_transform_preserves_power() {
        let p = sample_pose();
        let m_child = Motion::new(Vec3::new(0.3, 0.2, -0.1), Vec3::new(-1.0, 0.5, 0.7));
        let f_child = Force {
            n: Vec3::new(2.0, -1.0, 0.3),
            f: Vec3::new(0.4, 0.8, -2.0),
        };
        let m_parent = p.motion_to_parent(&m_child);
        let f_parent = p.force_to_parent(&f_child);
        assert!((f_parent.dot(&m_parent) - f_child.dot(&m_child)).abs() < 1e-13);
    }

    #[test]
    fn inertia_transform_matches_matrix_congruence() {
        let p = sample_pose();
        let i = RigidInertia::from_com(
            2.5,
            Vec3::new(0.1, -0.05, 0.2),
            Mat3::new(0.3, 0.01, -0.02, 0.01, 0.2, 0.03, -0.02, 0.03, 0.25),
        );
        let x = p.motion_matrix_to_child();
        let expected = x.transpose() * i.as_matrix6() * x;
        let got = i.to_parent(&p).as_matrix6();
        assert!(
            (expected - got).norm() < 1e-12,
            "{}",
            (expected - got).norm()
        );
        let v = Motion::new(Vec3::new(0.2, 0.1, 0.3), Vec3::new(0.5, -0.2, 0.1));
        assert!((i.mul_motion(&v).as_vector6() - i.as_matrix6() * v.as_vector6()).norm() < 1e-13);
    }

    #[test]
    fn blockwise_inertia6_transform_matches_matrix_congruence() {
        let p = sample_pose();
        let mut ia = RigidInertia::from_com(
            1.5,
            Vec3::new(-0.2, 0.1, 0.05),
            Mat3::new(0.2, 0.01, 0.0, 0.01, 0.3, -0.02, 0.0, -0.02, 0.1),
        )
        .as_matrix6();
        // A rank-one update like the articulated-body one: no longer a rigid inertia.
        let u = nalgebra::Vector6::new(0.3, -0.1, 0.2, 0.5, 0.4, -0.6);
        ia -= u * u.transpose() * 0.7;
        let x = p.motion_matrix_to_child();
        let expected = x.transpose() * ia * x;
        assert!((p.inertia6_to_parent(&ia) - expected).norm() < 1e-12);
    }

    #[test]
    fn axis_angle_matches_exponential_map() {
        let axis = Vec3::new(0.3, -0.5, 0.8).normalize();
        let r = axis_angle(&axis, 0.7);
        let expected =
            nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), 0.7);
        assert!((r - expected.matrix()).norm() < 1e-14);
    }

    #[test]
    fn rpy_matches_axis_angle_product() {
        let rpy = [0.4, -0.7, 1.1];
        let r = axis_angle(&Vec3::z(), rpy[2])
            * axis_angle(&Vec3::y(), rpy[1])
            * axis_angle(&Vec3::x(), rpy[0]);
        assert!((r - rpy_to_matrix(rpy)).norm() < 1e-14);
    }
}
