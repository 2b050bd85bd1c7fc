//! What the telemetry's unit tests build their samples and read their
//! messages with.

use std::collections::BTreeMap;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use quadcore::model::default_robot::{default_robot, DEFAULT_ROBOT_URDF};
use serde_json::Value;

use super::{Full, Options, Tick};

/// The default robot's options, writing to `mcap` (if any).
pub fn options(mcap: Option<String>) -> Options {
    Options {
        mcap,
        live: None,
        full: Full::Drop,
        robot: default_robot(),
        urdf: DEFAULT_ROBOT_URDF.into(),
        link: false,
        metadata: BTreeMap::new(),
    }
}

/// A tick standing at `q`, the feet down, 100 N planned on each.
pub fn tick_at(q: [f64; 19]) -> Tick {
    Tick {
        time_ns: 1_234_567_891,
        publish_ns: 1_234_567_891,
        q,
        u: [0.0; 18],
        tau: [0.0; 12],
        contacts: [true; 4],
        measured_forces: None,
        planned_forces: [[0.0, 0.0, 100.0]; 4],
        command: [0.0; 3],
        mode: "stand",
        com_reference: [0.0; 3],
        zmp_reference: None,
        state_source: "plant",
        link: None,
    }
}

/// A quaternion message's rotation.
pub fn rotation(v: &Value) -> UnitQuaternion<f64> {
    let f = |k: &str| v[k].as_f64().expect(k);
    UnitQuaternion::from_quaternion(Quaternion::new(f("w"), f("x"), f("y"), f("z")))
}

/// A vector message's vector.
pub fn vector(v: &Value) -> Vector3<f64> {
    let f = |k: &str| v[k].as_f64().expect(k);
    Vector3::new(f("x"), f("y"), f("z"))
}
