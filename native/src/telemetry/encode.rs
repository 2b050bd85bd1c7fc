//! Samples turned into the channels' messages: the joint states, the
//! transform tree of the URDF, the contact forces, the command, the base
//! state, the link's health and the scene markers of ticks and plans.

use nalgebra::{UnitQuaternion, Vector3};
use quadcore::model::{forward_kinematics, point_position, Data, Quadruped};
use quadcore::plan::motion::MotionPlan;
use serde_json::json;

use super::messages::{
    arrow, line, r, r12, sphere, to_bytes, Arrow, BaseState, CommandMsg, ContactForces, Entity,
    Foot, FrameTransforms, JointStates, Line, LinkMsg, Quat, SceneUpdate, Sphere, Time, Transform,
    BLUE, GREEN, GREY, LINE_LOOP, LINE_STRIP, ORANGE, RED, V3,
};
use super::{LinkHealth, Options, Tick, LINK, WORLD};

/// A joint of the URDF as the transform tree needs it.
struct TfJoint {
    parent: String,
    child: String,
    origin: UnitQuaternion<f64>,
    translation: Vector3<f64>,
    axis: Vector3<f64>,
    kind: TfKind,
    /// Index into the 12 joints, for the moving ones.
    index: Option<usize>,
}

#[derive(Clone, Copy, PartialEq)]
enum TfKind {
    Fixed,
    Revolute,
    Prismatic,
}

/// Turns samples into the channels' JSON messages (on the writer thread).
pub struct Encoder {
    robot: Quadruped,
    data: Data,
    root: String,
    joints: Vec<TfJoint>,
    names: Vec<String>,
    urdf: String,
    link: bool,
}

const LEGS: [&str; 4] = ["LF", "RF", "LH", "RH"];

impl Encoder {
    pub fn new(o: &Options) -> Result<Self, String> {
        let urdf = urdf_rs::read_from_string(&o.urdf)
            .map_err(|e| format!("the robot's URDF cannot be read for the log: {e}"))?;
        let names = o.robot.joint_names();
        let children: std::collections::HashSet<&str> =
            urdf.joints.iter().map(|j| j.child.link.as_str()).collect();
        let root = urdf
            .links
            .iter()
            .map(|l| l.name.as_str())
            .find(|l| !children.contains(l))
            .unwrap_or("base")
            .to_string();
        let joints = urdf
            .joints
            .iter()
            .map(|j| {
                use urdf_rs::JointType as J;
                let kind = match j.joint_type {
                    J::Revolute | J::Continuous => TfKind::Revolute,
                    J::Prismatic => TfKind::Prismatic,
                    _ => TfKind::Fixed,
                };
                let [r, p, y] = *j.origin.rpy;
                let axis = Vector3::from(*j.axis.xyz);
                TfJoint {
                    parent: j.parent.link.clone(),
                    child: j.child.link.clone(),
                    origin: UnitQuaternion::from_euler_angles(r, p, y),
                    translation: Vector3::from(*j.origin.xyz),
                    axis: axis.try_normalize(1e-12).unwrap_or_else(Vector3::x),
                    kind,
                    index: names.iter().position(|n| *n == j.name),
                }
            })
            .collect();
        Ok(Self {
            data: Data::new(&o.robot.model),
            robot: o.robot.clone(),
            root,
            joints,
            names,
            urdf: o.urdf.clone(),
            link: o.link,
        })
    }

    pub fn robot_description(&self) -> Vec<u8> {
        to_bytes(&json!({ "data": self.urdf }))
    }

    /// One tick's messages. Typed (serialised straight from these structs,
    /// no JSON tree built): this runs 400 times a second beside the loop.
    pub fn tick(&mut self, t: &Tick, out: &mut Vec<(usize, Vec<u8>)>) {
        let timestamp = Time::of(t.time_ns);
        let q = &t.q;
        out.push((
            1,
            to_bytes(&JointStates {
                timestamp,
                name: &self.names,
                position: r12(std::array::from_fn(|j| q[7 + j])),
                velocity: r12(std::array::from_fn(|j| t.u[6 + j])),
                effort: r12(t.tau),
            }),
        ));

        forward_kinematics(&self.robot.model, &mut self.data, q);
        let feet: [Vector3<f64>; 4] = std::array::from_fn(|k| {
            let leg = &self.robot.legs[k];
            point_position(&self.data, leg.foot_body, &leg.foot_offset)
        });
        let mut transforms = Vec::with_capacity(self.joints.len() + 5);
        transforms.push(Transform {
            timestamp,
            parent_frame_id: WORLD,
            child_frame_id: &self.root,
            translation: V3::of(&[q[0], q[1], q[2]]),
            rotation: Quat::wxyz(&[q[3], q[4], q[5], q[6]]),
        });
        for j in &self.joints {
            let x = j.index.map_or(0.0, |i| q[7 + i]);
            let (rot, trans) = match j.kind {
                TfKind::Fixed => (j.origin, j.translation),
                TfKind::Revolute => (
                    j.origin * UnitQuaternion::from_scaled_axis(j.axis * x),
                    j.translation,
                ),
                TfKind::Prismatic => (j.origin, j.translation + j.origin * (j.axis * x)),
            };
            transforms.push(Transform {
                timestamp,
                parent_frame_id: &j.parent,
                child_frame_id: &j.child,
                translation: V3::of(&[trans.x, trans.y, trans.z]),
                rotation: Quat::wxyz(&[rot.w, rot.i, rot.j, rot.k]),
            });
        }
        for (k, p) in feet.iter().enumerate() {
            transforms.push(Transform {
                timestamp,
                parent_frame_id: WORLD,
                child_frame_id: CONTACT_FRAMES[k],
                translation: V3::of(&[p.x, p.y, p.z]),
                rotation: Quat::wxyz(&[1.0, 0.0, 0.0, 0.0]),
            });
        }
        out.push((2, to_bytes(&FrameTransforms { transforms })));

        out.push((
            3,
            to_bytes(&ContactForces {
                timestamp,
                feet: std::array::from_fn(|k| Foot {
                    leg: LEGS[k],
                    contact: t.contacts[k],
                    measured: t.measured_forces.map(|f| V3::of(&f[k])),
                    planned: V3::of(&t.planned_forces[k]),
                }),
            }),
        ));
        out.push((
            4,
            to_bytes(&CommandMsg {
                timestamp,
                mode: t.mode,
                vx: r(t.command[0]),
                vy: r(t.command[1]),
                wz: r(t.command[2]),
            }),
        ));
        out.push((
            5,
            to_bytes(&BaseState {
                timestamp,
                source: t.state_source,
                position: V3::of(&[q[0], q[1], q[2]]),
                orientation: Quat::wxyz(&[q[3], q[4], q[5], q[6]]),
                linear_velocity: V3::of(&[t.u[0], t.u[1], t.u[2]]),
                angular_velocity: V3::of(&[t.u[3], t.u[4], t.u[5]]),
                contacts: t.contacts,
            }),
        ));
        if let (true, Some(l)) = (self.link, t.link) {
            out.push((
                LINK,
                to_bytes(&LinkMsg {
                    timestamp,
                    health: LinkHealth {
                        round_trip_us: l.round_trip_us.map(r),
                        ..l
                    },
                }),
            ));
        }

        // The measured ZMP: the centre of pressure of the measured forces
        // (the controller's where nothing measures them) at the feet.
        let forces = t.measured_forces.unwrap_or(t.planned_forces);
        let fz: f64 = forces.iter().map(|f| f[2].max(0.0)).sum();
        let zmp = (fz > 1.0).then(|| {
            let s = (0..4).fold([0.0; 2], |a, k| {
                let w = forces[k][2].max(0.0);
                [a[0] + w * feet[k].x, a[1] + w * feet[k].y]
            });
            [s[0] / fz, s[1] / fz]
        });
        let mut spheres = Vec::with_capacity(3);
        if let Some(z) = zmp {
            spheres.push(sphere(&[z[0], z[1], 0.0], 0.03, RED));
        }
        if let Some(z) = t.zmp_reference {
            spheres.push(sphere(&[z[0], z[1], 0.0], 0.03, GREEN));
        }
        spheres.push(sphere(&t.com_reference, 0.04, BLUE));
        let arrows: Vec<Arrow> = (0..4)
            .filter(|&k| t.contacts[k])
            .filter_map(|k| arrow(&feet[k], &forces[k]))
            .collect();
        out.push((
            8,
            to_bytes(&SceneUpdate {
                deletions: [],
                entities: vec![
                    Entity::new(timestamp, "zmp_and_com_reference").spheres(spheres),
                    Entity::new(timestamp, "contact_forces").arrows(arrows),
                ],
            }),
        ));
    }

    pub fn plan(&self, time_ns: u64, plan: &MotionPlan) -> Vec<u8> {
        let timestamp = Time::of(time_ns);
        let horizon = plan.horizon();
        let n = ((horizon / 0.02).ceil() as usize).clamp(2, 2000);
        let ts = (0..=n).map(|i| horizon * i as f64 / n as f64);
        let com: Vec<V3> = ts
            .clone()
            .map(|t| {
                let p = plan.com_position(t);
                V3::of(&[p.x, p.y, p.z])
            })
            .collect();
        let zmp: Vec<V3> = ts
            .filter_map(|t| plan.zmp(t).map(|z| V3::of(&[z.x, z.y, 0.0])))
            .collect();
        let polygons: Vec<Line> = plan
            .support
            .segments()
            .iter()
            .filter(|s| s.polygon.vertices.len() >= 2)
            .map(|s| {
                let pts = s
                    .polygon
                    .vertices
                    .iter()
                    .map(|v| V3::of(&[v.x, v.y, 0.0]))
                    .collect();
                line(LINE_LOOP, pts, 0.005, GREY)
            })
            .collect();
        let footholds: Vec<Sphere> = plan
            .footholds
            .iter()
            .flatten()
            .map(|p| sphere(&[p.x, p.y, p.z], 0.03, ORANGE))
            .collect();
        let swings: Vec<Line> = plan
            .swings
            .iter()
            .map(|s| {
                let (t0, t1) = (s.trajectory.liftoff_time(), s.trajectory.touchdown_time());
                let pts = (0..=20)
                    .map(|i| {
                        let p = s.trajectory.eval(t0 + (t1 - t0) * i as f64 / 20.0).p;
                        V3::of(&[p.x, p.y, p.z])
                    })
                    .collect();
                line(LINE_STRIP, pts, 0.006, ORANGE)
            })
            .collect();
        to_bytes(&SceneUpdate {
            deletions: [],
            entities: vec![
                Entity::new(timestamp, "com_path").lines(vec![line(LINE_STRIP, com, 0.01, BLUE)]),
                Entity::new(timestamp, "zmp_planned")
                    .lines(vec![line(LINE_STRIP, zmp, 0.008, GREEN)]),
                Entity::new(timestamp, "support_polygons").lines(polygons),
                Entity::new(timestamp, "footholds").spheres(footholds),
                Entity::new(timestamp, "swing_paths").lines(swings),
            ],
        })
    }
}

const CONTACT_FRAMES: [&str; 4] = ["LF_contact", "RF_contact", "LH_contact", "RH_contact"];

#[cfg(test)]
mod tests {
    use super::super::test_support::{options, rotation, tick_at, vector};
    use super::*;
    use nalgebra::Matrix3;
    use quadcore::model::default_robot::DEFAULT_STANDING_JOINTS;
    use serde_json::Value;

    fn encoder() -> (Encoder, Quadruped) {
        let o = options(None);
        (Encoder::new(&o).expect("the default robot"), o.robot)
    }

    /// Chained from `world`, the transforms put every URDF link where the
    /// model's forward kinematics puts it: the URDF's origins (rpy), axes
    /// and the joint angles are read the way the model reads them.
    #[test]
    fn the_transform_tree_agrees_with_forward_kinematics() {
        let (mut enc, robot) = encoder();
        let mut q = robot.standing_configuration(&DEFAULT_STANDING_JOINTS, 0.0);
        for j in 0..12 {
            q[7 + j] += 0.3 * (j as f64 - 5.5) / 5.5;
        }
        let base = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.7);
        q[3..7].copy_from_slice(&[base.w, base.i, base.j, base.k]);
        let mut out = Vec::new();
        enc.tick(&tick_at(q), &mut out);
        let tf: Value = serde_json::from_slice(&out[1].1).expect("JSON");
        assert_eq!(out[1].0, 2);
        let mut parent = std::collections::HashMap::new();
        for t in tf["transforms"].as_array().expect("transforms") {
            assert_eq!(t["timestamp"], json!({ "sec": 1, "nsec": 234_567_891 }));
            let child = t["child_frame_id"].as_str().expect("child").to_string();
            let p = t["parent_frame_id"].as_str().expect("parent").to_string();
            let pose = (vector(&t["translation"]), rotation(&t["rotation"]));
            assert!(
                parent.insert(child, (p, pose)).is_none(),
                "one parent a frame"
            );
        }
        let world_pose = |name: &str| {
            let (mut p, mut r) = (Vector3::zeros(), UnitQuaternion::identity());
            let mut at = name.to_string();
            while at != WORLD {
                let (up, (t, rot)) = &parent[&at];
                p = rot * p + t;
                r = rot * r;
                at = up.clone();
            }
            (p, r)
        };
        forward_kinematics(&robot.model, &mut enc.data, &q);
        // Every link of the URDF: the base, three moving and a foot per leg, more fixed ones.
        assert!(
            robot.model.frames.len() > 16,
            "{}",
            robot.model.frames.len()
        );
        for frame in &robot.model.frames {
            let x = &enc.data.x_world[frame.body];
            let want_p = x.transform_point(&frame.placement.trans);
            let want_r: Matrix3<f64> = x.rot * frame.placement.rot;
            let (p, r) = world_pose(&frame.name);
            assert!(
                (p - want_p).norm() < 1e-5,
                "{}: {p} vs {want_p}",
                frame.name
            );
            assert!(
                (r.to_rotation_matrix().matrix() - want_r).norm() < 1e-5,
                "{}",
                frame.name
            );
        }
        for (k, leg) in robot.legs.iter().enumerate() {
            let want = point_position(&enc.data, leg.foot_body, &leg.foot_offset);
            let (p, _) = world_pose(&format!("{}_contact", LEGS[k]));
            assert!((p - want).norm() < 1e-5, "{}", LEGS[k]);
        }
    }

    /// The measured ZMP is the centre of pressure of the feet's vertical
    /// forces: with all the weight on two feet, midway between them.
    #[test]
    fn the_measured_zmp_is_the_centre_of_pressure() {
        let (mut enc, robot) = encoder();
        let q = robot.standing_configuration(&DEFAULT_STANDING_JOINTS, 0.0);
        let mut t = tick_at(q);
        t.measured_forces = Some([[0.0, 0.0, 250.0], [0.0; 3], [0.0; 3], [0.0, 0.0, 250.0]]);
        let mut out = Vec::new();
        enc.tick(&t, &mut out);
        let markers: Value = serde_json::from_slice(&out.last().expect("markers").1).unwrap();
        let zmp = vector(&markers["entities"][0]["spheres"][0]["pose"]["position"]);
        forward_kinematics(&robot.model, &mut enc.data, &q);
        let foot = |k: usize| {
            let leg = &robot.legs[k];
            point_position(&enc.data, leg.foot_body, &leg.foot_offset)
        };
        let mid = (foot(0) + foot(3)) / 2.0;
        assert!((zmp.xy() - mid.xy()).norm() < 1e-5, "{zmp} vs {mid}");
        // Only the feet in contact carry an arrow, each from its own foot.
        t.contacts = [true, false, false, true];
        out.clear();
        enc.tick(&t, &mut out);
        let markers: Value = serde_json::from_slice(&out.last().unwrap().1).unwrap();
        let arrows = markers["entities"][1]["arrows"].as_array().unwrap();
        assert_eq!(arrows.len(), 2);
    }
}
