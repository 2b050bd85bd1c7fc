//! URDF -> [`Model`]: parsing with `urdf-rs`, validation, and merging of fixed
//! joints into the body that carries them (rotors, IMUs and feet often hang
//! on fixed joints; they change the inertia, not the degrees of freedom).

use std::collections::HashMap;

use super::error::ModelError;
use super::robot::{Body, Frame, Geometry, JointKind, JointLimits, Model, Shape, BASE, NO_PARENT};
use super::spatial::{Mat3, Pose, RigidInertia, Vec3};

const GRAVITY: Vec3 = Vec3::new(0.0, 0.0, -9.81);
const DEFAULT_VISUAL_RGBA: [f32; 4] = [0.6, 0.62, 0.66, 1.0];
const COLLISION_RGBA: [f32; 4] = [0.5, 0.5, 0.5, 0.5];

/// Builds the floating-base tree of a URDF given as text.
pub fn model_from_urdf_str(text: &str) -> Result<Model, ModelError> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| ModelError::Parse(e.to_string()))?;
    model_from_urdf(&robot)
}

fn check_finite(what: &str, values: &[f64]) -> Result<(), ModelError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(ModelError::NonFinite(format!("{what}: {values:?}")))
    }
}

fn pose_of(what: &str, p: &urdf_rs::Pose) -> Result<Pose, ModelError> {
    check_finite(&format!("{what} origin xyz"), &p.xyz.0)?;
    check_finite(&format!("{what} origin rpy"), &p.rpy.0)?;
    Ok(Pose::from_xyz_rpy(p.xyz.0, p.rpy.0))
}

fn link_inertia(link: &urdf_rs::Link) -> Result<RigidInertia, ModelError> {
    let i = &link.inertial;
    let what = format!("link '{}'", link.name);
    let origin = pose_of(&format!("{what} inertial"), &i.origin)?;
    let t = &i.inertia;
    check_finite(
        &format!("{what} mass and inertia"),
        &[i.mass.value, t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz],
    )?;
    if i.mass.value < 0.0 {
        return Err(ModelError::Inertia(format!(
            "{what} has negative mass {}",
            i.mass.value
        )));
    }
    let i_frame = Mat3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    let eig = i_frame.symmetric_eigenvalues();
    let scale = eig.iter().map(|e| e.abs()).fold(1e-12, f64::max);
    if eig.iter().any(|&e| e < -1e-6 * scale) {
        return Err(ModelError::Inertia(format!(
            "{what} has an inertia tensor that is not positive semi-definite (eigenvalues {:.3e}, {:.3e}, {:.3e})",
            eig[0], eig[1], eig[2]
        )));
    }
    let i_com = origin.rot * i_frame * origin.rot.transpose();
    Ok(RigidInertia::from_com(i.mass.value, origin.trans, i_com))
}

fn shape_of(what: &str, g: &urdf_rs::Geometry) -> Result<Shape, ModelError> {
    let s = match g {
        urdf_rs::Geometry::Box { size } => {
            check_finite(what, &size.0)?;
            Shape::Box { size: size.0 }
        }
        urdf_rs::Geometry::Cylinder { radius, length } => {
            check_finite(what, &[*radius, *length])?;
            Shape::Cylinder {
                radius: *radius,
                length: *length,
            }
        }
        urdf_rs::Geometry::Capsule { radius, length } => {
            check_finite(what, &[*radius, *length])?;
            Shape::Capsule {
                radius: *radius,
                length: *length,
            }
        }
        urdf_rs::Geometry::Sphere { radius } => {
            check_finite(what, &[*radius])?;
            Shape::Sphere { radius: *radius }
        }
        urdf_rs::Geometry::Mesh { filename, scale } => Shape::Mesh {
            filename: filename.clone(),
            scale: scale.as_ref().map(|s| s.0).unwrap_or([1.0; 3]),
        },
    };
    Ok(s)
}

/// Builds the model of an already parsed URDF.
pub fn model_from_urdf(robot: &urdf_rs::Robot) -> Result<Model, ModelError> {
    if robot.links.is_empty() {
        return Err(ModelError::Structure("the robot has no links".into()));
    }
    let mut link_index: HashMap<&str, usize> = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if link_index.insert(l.name.as_str(), i).is_some() {
            return Err(ModelError::Structure(format!(
                "link name '{}' is used twice",
                l.name
            )));
        }
    }
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut child_joints: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    let mut joint_names: HashMap<&str, ()> = HashMap::new();
    for (j, joint) in robot.joints.iter().enumerate() {
        if joint_names.insert(joint.name.as_str(), ()).is_some() {
            return Err(ModelError::Structure(format!(
                "joint name '{}' is used twice",
                joint.name
            )));
        }
        let lookup = |name: &str| {
            link_index.get(name).copied().ok_or_else(|| {
                ModelError::Structure(format!(
                    "joint '{}' refers to link '{}', which does not exist",
                    joint.name, name
                ))
            })
        };
        let p = lookup(&joint.parent.link)?;
        let c = lookup(&joint.child.link)?;
        if p == c {
            return Err(ModelError::Structure(format!(
                "joint '{}' connects link '{}' to itself (a loop)",
                joint.name, joint.parent.link
            )));
        }
        if let Some(other) = parent_joint[c] {
            return Err(ModelError::Structure(format!(
                "link '{}' is the child of two joints ('{}' and '{}'): the URDF has a closed loop",
                joint.child.link, robot.joints[other].name, joint.name
            )));
        }
        parent_joint[c] = Some(j);
        child_joints[p].push(j);
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&i| parent_joint[i].is_none())
        .collect();
    let mut root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err(ModelError::Structure(
                "every link has a parent joint: the URDF has a closed loop".into(),
            ))
        }
        many => {
            return Err(ModelError::Structure(format!(
                "the URDF is not one connected tree: {} root links ({})",
                many.len(),
                many.iter()
                    .map(|&i| robot.links[i].name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )))
        }
    };
    // A world dummy attached by an explicit floating joint: the child is the base.
    while child_joints[root].len() == 1
        && robot.joints[child_joints[root][0]].joint_type == urdf_rs::JointType::Floating
    {
        let j = &robot.joints[child_joints[root][0]];
        root = link_index[j.child.link.as_str()];
    }

    let mut model = Model {
        name: robot.name.clone(),
        bodies: vec![Body {
            name: robot.links[root].name.clone(),
            joint_name: "root".into(),
            parent: NO_PARENT,
            kind: JointKind::Floating,
            placement: Pose::IDENTITY,
            axis: Vec3::zeros(),
            inertia: RigidInertia::ZERO,
            limits: JointLimits {
                lower: f64::NEG_INFINITY,
                upper: f64::INFINITY,
                effort: f64::INFINITY,
                velocity: f64::INFINITY,
            },
        }],
        frames: Vec::new(),
        visuals: Vec::new(),
        collisions: Vec::new(),
        gravity: GRAVITY,
    };

    // Depth-first walk: (link, body it belongs to, link frame in body coordinates).
    let mut stack = vec![(root, BASE, Pose::IDENTITY)];
    let mut visited = vec![false; robot.links.len()];
    while let Some((li, body, in_body)) = stack.pop() {
        visited[li] = true;
        let link = &robot.links[li];
        let inertia = link_inertia(link)?;
        model.bodies[body].inertia += inertia.to_parent(&in_body);
        model.frames.push(Frame {
            name: link.name.clone(),
            body,
            mass: inertia.m,
            placement: in_body,
        });
        for (k, v) in link.visual.iter().enumerate() {
            let what = format!("link '{}' visual {k}", link.name);
            let color = v
                .material
                .as_ref()
                .and_then(|m| {
                    m.color.as_ref().map(|c| c.rgba.0).or_else(|| {
                        robot
                            .materials
                            .iter()
                            .find(|g| g.name == m.name)
                            .and_then(|g| g.color.as_ref().map(|c| c.rgba.0))
                    })
                })
                .map(|c| c.map(|x| x as f32))
                .unwrap_or(DEFAULT_VISUAL_RGBA);
            model.visuals.push(Geometry {
                body,
                link: link.name.clone(),
                placement: in_body.compose(&pose_of(&what, &v.origin)?),
                shape: shape_of(&what, &v.geometry)?,
                color,
            });
        }
        for (k, c) in link.collision.iter().enumerate() {
            let what = format!("link '{}' collision {k}", link.name);
            model.collisions.push(Geometry {
                body,
                link: link.name.clone(),
                placement: in_body.compose(&pose_of(&what, &c.origin)?),
                shape: shape_of(&what, &c.geometry)?,
                color: COLLISION_RGBA,
            });
        }
        // Push in reverse so children are visited in file order.
        for &j in child_joints[li].iter().rev() {
            let joint = &robot.joints[j];
            let child = link_index[joint.child.link.as_str()];
            let origin = pose_of(&format!("joint '{}'", joint.name), &joint.origin)?;
            let kind = match joint.joint_type {
                urdf_rs::JointType::Fixed => {
                    stack.push((child, body, in_body.compose(&origin)));
                    continue;
                }
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    JointKind::Revolute
                }
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                ref other => {
                    return Err(ModelError::Structure(format!(
                        "joint '{}' has type {:?}, which is not supported (revolute, continuous, prismatic and fixed are)",
                        joint.name, other
                    )))
                }
            };
            check_finite(&format!("joint '{}' axis", joint.name), &joint.axis.xyz.0)?;
            let axis = Vec3::from(joint.axis.xyz.0);
            if axis.norm() < 1e-9 {
                return Err(ModelError::Structure(format!(
                    "joint '{}' has a zero axis",
                    joint.name
                )));
            }
            let l = &joint.limit;
            let limits = if joint.joint_type == urdf_rs::JointType::Continuous {
                JointLimits {
                    lower: f64::NEG_INFINITY,
                    upper: f64::INFINITY,
                    effort: l.effort,
                    velocity: l.velocity,
                }
            } else {
                JointLimits {
                    lower: l.lower,
                    upper: l.upper,
                    effort: l.effort,
                    velocity: l.velocity,
                }
            };
            if [limits.lower, limits.upper, limits.effort, limits.velocity]
                .iter()
                .any(|x| x.is_nan())
            {
                return Err(ModelError::NonFinite(format!(
                    "joint '{}' limits",
                    joint.name
                )));
            }
            // A reversed range or a negative drive limit is a typo, not a
            // choice: refused by name rather than clamped into something else.
            if limits.lower > limits.upper {
                return Err(ModelError::Structure(format!(
                    "joint '{}' has its lower limit ({}) above its upper limit ({})",
                    joint.name, limits.lower, limits.upper
                )));
            }
            for (what, value) in [("effort", limits.effort), ("velocity", limits.velocity)] {
                if value < 0.0 {
                    return Err(ModelError::Structure(format!(
                        "joint '{}' has a negative {what} limit ({value})",
                        joint.name
                    )));
                }
            }
            model.bodies.push(Body {
                name: joint.child.link.clone(),
                joint_name: joint.name.clone(),
                parent: body,
                kind,
                placement: in_body.compose(&origin),
                axis: axis.normalize(),
                inertia: RigidInertia::ZERO,
                limits,
            });
            stack.push((child, model.bodies.len() - 1, Pose::IDENTITY));
        }
    }
    if let Some(i) = visited.iter().position(|v| !v) {
        return Err(ModelError::Structure(format!(
            "link '{}' is not reachable from the root link '{}'",
            robot.links[i].name, robot.links[root].name
        )));
    }
    validate_masses(&model)?;
    Ok(model)
}

/// Every moving body needs mass (its joint would have zero inertia and the
/// forward dynamics would divide by zero); the base, with what is fixed to it, too.
fn validate_masses(model: &Model) -> Result<(), ModelError> {
    for (i, b) in model.bodies.iter().enumerate() {
        if b.inertia.m <= 0.0 {
            let what = if i == BASE {
                format!("the base link '{}'", b.name)
            } else {
                format!("link '{}' (moved by joint '{}')", b.name, b.joint_name)
            };
            return Err(ModelError::Inertia(format!(
                "{what} has no mass, counting every link fixed to it: its <inertial> is missing or its mass is zero"
            )));
        }
    }
    Ok(())
}
