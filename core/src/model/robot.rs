//! The constant part of a floating-base robot model: a kinematic tree of
//! bodies, each moved by one single-degree-of-freedom joint, with the fixed
//! links of the URDF merged into the body that carries them.
//!
//! Per-call scratch lives in [`super::Data`], so the algorithms allocate nothing.

use super::spatial::{Pose, RigidInertia, Vec3};

/// Index of the floating base in [`Model::bodies`].
pub const BASE: usize = 0;
/// Sentinel parent of the base.
pub const NO_PARENT: usize = usize::MAX;

/// How a joint moves its child body.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// The six-DoF root joint of the base.
    Floating,
    /// Rotation about `axis` (URDF revolute and continuous).
    Revolute,
    /// Translation along `axis`.
    Prismatic,
}

/// Joint limits as the URDF states them (continuous joints: infinite position limits).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct JointLimits {
    pub lower: f64,
    pub upper: f64,
    pub effort: f64,
    pub velocity: f64,
}

/// One moving body: a URDF link plus every link fixed to it.
#[derive(Clone, Debug)]
pub struct Body {
    /// Name of the URDF link that starts this body.
    pub name: String,
    /// Name of the joint that moves it (`root` for the base).
    pub joint_name: String,
    pub parent: usize,
    pub kind: JointKind,
    /// Joint frame in the parent body frame at zero joint position.
    pub placement: Pose,
    /// Unit joint axis in the body frame.
    pub axis: Vec3,
    /// Inertia of the body and of all links merged into it, in the body frame.
    pub inertia: RigidInertia,
    pub limits: JointLimits,
}

/// A named frame attached to a body (every URDF link becomes one).
#[derive(Clone, Debug)]
pub struct Frame {
    pub name: String,
    pub body: usize,
    /// Mass of the URDF link this frame stands for.
    pub mass: f64,
    /// Frame in body coordinates.
    pub placement: Pose,
}

/// Primitive geometry of a visual or collision element.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Shape {
    Box {
        size: [f64; 3],
    },
    Cylinder {
        radius: f64,
        length: f64,
    },
    Capsule {
        radius: f64,
        length: f64,
    },
    Sphere {
        radius: f64,
    },
    /// A mesh reference (often `package://...`), kept for renderers that can load it.
    Mesh {
        filename: String,
        scale: [f64; 3],
    },
}

/// A visual or collision element attached to a body.
#[derive(Clone, Debug)]
pub struct Geometry {
    pub body: usize,
    /// URDF link the element was declared in.
    pub link: String,
    /// Element frame in body coordinates.
    pub placement: Pose,
    pub shape: Shape,
    /// RGBA colour (visuals; collisions get a neutral grey).
    pub color: [f32; 4],
}

/// A floating-base kinematic tree with single-DoF joints.
///
/// Bodies are in topological order (a parent before its children) and body
/// `i >= 1` owns joint `i - 1`, so its position is `q[7 + i - 1]` and its rate `u[6 + i - 1]`.
#[derive(Clone, Debug)]
pub struct Model {
    pub name: String,
    pub bodies: Vec<Body>,
    pub frames: Vec<Frame>,
    pub visuals: Vec<Geometry>,
    pub collisions: Vec<Geometry>,
    /// Gravity in the inertial frame.
    pub gravity: Vec3,
}

impl Model {
    /// Number of joints besides the floating base.
    #[inline]
    pub fn n_joints(&self) -> usize {
        self.bodies.len() - 1
    }

    /// Length of the generalized position `q` (base position, quaternion, joints).
    #[inline]
    pub fn nq(&self) -> usize {
        7 + self.n_joints()
    }

    /// Length of the generalized velocity `u`.
    #[inline]
    pub fn nv(&self) -> usize {
        6 + self.n_joints()
    }

    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.inertia.m).sum()
    }

    /// Index in `u` of the joint that moves body `i >= 1`.
    #[inline]
    pub fn dof_of(&self, body: usize) -> usize {
        6 + body - 1
    }

    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }

    pub fn joint_index(&self, joint_name: &str) -> Option<usize> {
        self.bodies
            .iter()
            .skip(1)
            .position(|b| b.joint_name == joint_name)
    }

    pub fn frame(&self, name: &str) -> Option<&Frame> {
        self.frames.iter().find(|f| f.name == name)
    }

    /// Children of a body, in body order.
    pub fn children(&self, body: usize) -> impl Iterator<Item = usize> + '_ {
        self.bodies
            .iter()
            .enumerate()
            .filter(move |(_, b)| b.parent == body)
            .map(|(i, _)| i)
    }

    /// Rebuilds the tree with the bodies in `order` (a permutation of all body
    /// indices that starts with the base and keeps parents before children).
    pub fn reordered(&self, order: &[usize]) -> Model {
        assert_eq!(order.len(), self.bodies.len());
        let mut new_index = vec![usize::MAX; order.len()];
        for (new, &old) in order.iter().enumerate() {
            new_index[old] = new;
        }
        let bodies = order
            .iter()
            .map(|&old| {
                let mut b = self.bodies[old].clone();
                if b.parent != NO_PARENT {
                    b.parent = new_index[b.parent];
                }
                b
            })
            .collect();
        let remap = |g: &Geometry| Geometry {
            body: new_index[g.body],
            ..g.clone()
        };
        Model {
            name: self.name.clone(),
            bodies,
            frames: self
                .frames
                .iter()
                .map(|f| Frame {
                    body: new_index[f.body],
                    ..f.clone()
                })
                .collect(),
            visuals: self.visuals.iter().map(remap).collect(),
            collisions: self.collisions.iter().map(remap).collect(),
            gravity: self.gravity,
        }
    }
}
