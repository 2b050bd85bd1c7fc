//! The messages' shapes, serialised straight from these structs (no JSON
//! tree built), in the field names of their schemas (`schemas`).

use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;

use super::{LinkHealth, WORLD};

pub fn to_bytes<T: Serialize>(v: &T) -> Vec<u8> {
    serde_json::to_vec(v).unwrap_or_default()
}

/// Six decimals (a micrometre, a microradian, a micronewton): more digits
/// only grow the file, the shortest exact form of an f64 runs to 17.
pub fn r(x: f64) -> f64 {
    if x.abs() < 1e9 {
        (x * 1e6).round() / 1e6
    } else {
        x
    }
}

pub fn r12(x: [f64; 12]) -> [f64; 12] {
    x.map(r)
}

#[derive(Serialize, Clone, Copy)]
pub struct Time {
    pub sec: u64,
    pub nsec: u64,
}

impl Time {
    pub fn of(ns: u64) -> Self {
        Self {
            sec: ns / 1_000_000_000,
            nsec: ns % 1_000_000_000,
        }
    }
}

#[derive(Serialize, Clone, Copy)]
pub struct V3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl V3 {
    pub fn of(p: &[f64; 3]) -> Self {
        let [x, y, z] = p.map(r);
        Self { x, y, z }
    }
}

/// Foxglove's quaternion fields, x y z w.
#[derive(Serialize, Clone, Copy)]
pub struct Quat {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quat {
    /// From w x y z, the model's order.
    pub fn wxyz(q: &[f64; 4]) -> Self {
        let [w, x, y, z] = q.map(r);
        Self { x, y, z, w }
    }
}

#[derive(Serialize)]
pub struct JointStates<'a> {
    pub timestamp: Time,
    pub name: &'a [String],
    pub position: [f64; 12],
    pub velocity: [f64; 12],
    pub effort: [f64; 12],
}

#[derive(Serialize)]
pub struct Transform<'a> {
    pub timestamp: Time,
    pub parent_frame_id: &'a str,
    pub child_frame_id: &'a str,
    pub translation: V3,
    pub rotation: Quat,
}

#[derive(Serialize)]
pub struct FrameTransforms<'a> {
    pub transforms: Vec<Transform<'a>>,
}

#[derive(Serialize)]
pub struct Foot {
    pub leg: &'static str,
    pub contact: bool,
    pub measured: Option<V3>,
    pub planned: V3,
}

#[derive(Serialize)]
pub struct ContactForces {
    pub timestamp: Time,
    pub feet: [Foot; 4],
}

#[derive(Serialize)]
pub struct CommandMsg {
    pub timestamp: Time,
    pub mode: &'static str,
    pub vx: f64,
    pub vy: f64,
    pub wz: f64,
}

#[derive(Serialize)]
pub struct BaseState {
    pub timestamp: Time,
    pub source: &'static str,
    pub position: V3,
    pub orientation: Quat,
    pub linear_velocity: V3,
    pub angular_velocity: V3,
    pub contacts: [bool; 4],
}

/// The link's health as `/link` carries it: the fields of [`LinkHealth`],
/// stamped.
#[derive(Serialize)]
pub struct LinkMsg {
    pub timestamp: Time,
    #[serde(flatten)]
    pub health: LinkHealth,
}

pub type Rgba = [f64; 4];
pub const RED: Rgba = [0.9, 0.1, 0.1, 1.0];
pub const GREEN: Rgba = [0.1, 0.8, 0.2, 1.0];
pub const BLUE: Rgba = [0.2, 0.4, 1.0, 1.0];
pub const ORANGE: Rgba = [1.0, 0.6, 0.1, 1.0];
pub const GREY: Rgba = [0.6, 0.6, 0.6, 1.0];

#[derive(Serialize, Clone, Copy)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

impl Color {
    pub fn of([r, g, b, a]: Rgba) -> Self {
        Self { r, g, b, a }
    }
}

#[derive(Serialize, Clone, Copy)]
pub struct PoseMsg {
    pub position: V3,
    pub orientation: Quat,
}

pub const IDENTITY: [f64; 4] = [1.0, 0.0, 0.0, 0.0];

#[derive(Serialize)]
pub struct Sphere {
    pub pose: PoseMsg,
    pub size: V3,
    pub color: Color,
}

pub fn sphere(p: &[f64; 3], d: f64, c: Rgba) -> Sphere {
    Sphere {
        pose: PoseMsg {
            position: V3::of(p),
            orientation: Quat::wxyz(&IDENTITY),
        },
        size: V3::of(&[d, d, d]),
        color: Color::of(c),
    }
}

/// Foxglove's line types.
pub const LINE_STRIP: u8 = 0;
pub const LINE_LOOP: u8 = 1;

#[derive(Serialize)]
pub struct Line {
    #[serde(rename = "type")]
    pub kind: u8,
    pub pose: PoseMsg,
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<V3>,
    pub color: Color,
    pub colors: [Color; 0],
    pub indices: [u32; 0],
}

pub fn line(kind: u8, points: Vec<V3>, thickness: f64, c: Rgba) -> Line {
    Line {
        kind,
        pose: PoseMsg {
            position: V3::of(&[0.0; 3]),
            orientation: Quat::wxyz(&IDENTITY),
        },
        thickness,
        scale_invariant: false,
        points,
        color: Color::of(c),
        colors: [],
        indices: [],
    }
}

#[derive(Serialize)]
pub struct Arrow {
    pub pose: PoseMsg,
    pub shaft_length: f64,
    pub shaft_diameter: f64,
    pub head_length: f64,
    pub head_diameter: f64,
    pub color: Color,
}

/// Metres of arrow per newton of contact force.
pub const ARROW_SCALE: f64 = 1e-3;

/// An arrow from `at` along the force `f` (an arrow points along its +x).
pub fn arrow(at: &Vector3<f64>, f: &[f64; 3]) -> Option<Arrow> {
    let f = Vector3::from(*f);
    let d = f.try_normalize(1e-9)?;
    // Straight back along -x: any half turn about an axis across x.
    let rot = UnitQuaternion::rotation_between(&Vector3::x(), &d).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    });
    let len = f.norm() * ARROW_SCALE;
    Some(Arrow {
        pose: PoseMsg {
            position: V3::of(&[at.x, at.y, at.z]),
            orientation: Quat::wxyz(&[rot.w, rot.i, rot.j, rot.k]),
        },
        shaft_length: r(0.8 * len),
        shaft_diameter: 0.015,
        head_length: r(0.2 * len),
        head_diameter: 0.035,
        color: Color::of(RED),
    })
}

/// A scene entity in the world frame that stays until replaced (same id).
#[derive(Serialize)]
pub struct Entity {
    pub timestamp: Time,
    pub frame_id: &'static str,
    pub id: &'static str,
    pub lifetime: Time,
    pub frame_locked: bool,
    pub metadata: [u8; 0],
    pub arrows: Vec<Arrow>,
    pub cubes: [u8; 0],
    pub spheres: Vec<Sphere>,
    pub cylinders: [u8; 0],
    pub lines: Vec<Line>,
    pub triangles: [u8; 0],
    pub texts: [u8; 0],
    pub models: [u8; 0],
}

impl Entity {
    pub fn new(timestamp: Time, id: &'static str) -> Self {
        Self {
            timestamp,
            frame_id: WORLD,
            id,
            lifetime: Time::of(0),
            frame_locked: false,
            metadata: [],
            arrows: Vec::new(),
            cubes: [],
            spheres: Vec::new(),
            cylinders: [],
            lines: Vec::new(),
            triangles: [],
            texts: [],
            models: [],
        }
    }

    pub fn spheres(mut self, s: Vec<Sphere>) -> Self {
        self.spheres = s;
        self
    }

    pub fn lines(mut self, l: Vec<Line>) -> Self {
        self.lines = l;
        self
    }

    pub fn arrows(mut self, a: Vec<Arrow>) -> Self {
        self.arrows = a;
        self
    }
}

#[derive(Serialize)]
pub struct SceneUpdate {
    pub deletions: [u8; 0],
    pub entities: Vec<Entity>,
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{rotation, vector};
    use super::*;

    /// A force arrow starts at the foot and points along the force, its
    /// length the force's at the arrow scale; no force, no arrow.
    #[test]
    fn arrows_point_along_the_force() {
        let at = Vector3::new(0.3, -0.2, 0.0);
        for f in [[0.0, 0.0, 400.0], [-50.0, 20.0, 300.0], [-200.0, 0.0, 0.0]] {
            let a = serde_json::to_value(arrow(&at, &f).expect("an arrow")).unwrap();
            assert_eq!(vector(&a["pose"]["position"]), Vector3::new(0.3, -0.2, 0.0));
            let d = rotation(&a["pose"]["orientation"]) * Vector3::x();
            let want = Vector3::from(f).normalize();
            assert!((d - want).norm() < 1e-5, "{f:?}: {d}");
            let len = a["shaft_length"].as_f64().unwrap() + a["head_length"].as_f64().unwrap();
            assert!((len - Vector3::from(f).norm() * ARROW_SCALE).abs() < 1e-5);
        }
        assert!(arrow(&at, &[0.0; 3]).is_none());
    }
}
