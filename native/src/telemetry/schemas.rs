//! The channels' JSON schemas.

use serde_json::{json, Value};

use super::{LINK, TOPICS};

/// The JSON schema of topic `i` in [`TOPICS`]: written for the fields these
/// messages carry (for Foxglove's types, the subset of theirs we fill).
pub fn schema(i: usize) -> Value {
    let num = || json!({ "type": "number" });
    let int = || json!({ "type": "integer" });
    let boolean = || json!({ "type": "boolean" });
    let string = || json!({ "type": "string" });
    let array = |items: Value| json!({ "type": "array", "items": items });
    let obj = |title: &str, props: Value| json!({ "title": title, "type": "object", "properties": props });
    let time = obj("time", json!({ "sec": int(), "nsec": int() }));
    let vec3 = obj("Vector3", json!({ "x": num(), "y": num(), "z": num() }));
    let nullable_vec3 = json!({ "anyOf": [vec3.clone(), { "type": "null" }] });
    let quaternion = obj(
        "Quaternion",
        json!({ "x": num(), "y": num(), "z": num(), "w": num() }),
    );
    let pose = obj(
        "Pose",
        json!({ "position": vec3.clone(), "orientation": quaternion.clone() }),
    );
    let rgba = obj(
        "Color",
        json!({ "r": num(), "g": num(), "b": num(), "a": num() }),
    );
    let mut s = match i {
        0 => obj("std_msgs/String", json!({ "data": string() })),
        1 => obj(
            "quadctl.JointStates",
            json!({
                "timestamp": time,
                "name": array(string()),
                "position": array(num()),
                "velocity": array(num()),
                "effort": array(num()),
            }),
        ),
        2 => obj(
            "foxglove.FrameTransforms",
            json!({
                "transforms": array(obj("foxglove.FrameTransform", json!({
                    "timestamp": time,
                    "parent_frame_id": string(),
                    "child_frame_id": string(),
                    "translation": vec3,
                    "rotation": quaternion,
                }))),
            }),
        ),
        3 => obj(
            "quadctl.ContactForces",
            json!({
                "timestamp": time,
                "feet": array(obj("foot", json!({
                    "leg": string(),
                    "contact": boolean(),
                    "measured": nullable_vec3,
                    "planned": vec3,
                }))),
            }),
        ),
        4 => obj(
            "quadctl.Command",
            json!({ "timestamp": time, "mode": string(), "vx": num(), "vy": num(), "wz": num() }),
        ),
        5 => obj(
            "quadctl.BaseState",
            json!({
                "timestamp": time,
                "source": string(),
                "position": vec3,
                "orientation": quaternion,
                "linear_velocity": vec3,
                "angular_velocity": vec3,
                "contacts": array(boolean()),
            }),
        ),
        LINK => obj(
            "quadctl.LinkHealth",
            json!({
                "timestamp": time,
                "tick": int(),
                "late_us": int(),
                "round_trip_us": { "type": ["number", "null"] },
                "fresh_state": boolean(),
                "fresh_command": boolean(),
                "stale_commands": int(),
                "frames_ok": int(),
                "frames_bad": int(),
                "crc_errors": int(),
                "status": int(),
                "log_dropped": int(),
            }),
        ),
        _ => {
            let sphere = obj(
                "foxglove.SpherePrimitive",
                json!({ "pose": pose, "size": vec3, "color": rgba }),
            );
            let line = obj(
                "foxglove.LinePrimitive",
                json!({
                    "type": int(),
                    "pose": pose,
                    "thickness": num(),
                    "scale_invariant": boolean(),
                    "points": array(vec3.clone()),
                    "color": rgba,
                    "colors": array(rgba.clone()),
                    "indices": array(int()),
                }),
            );
            let arrow = obj(
                "foxglove.ArrowPrimitive",
                json!({
                    "pose": pose,
                    "shaft_length": num(),
                    "shaft_diameter": num(),
                    "head_length": num(),
                    "head_diameter": num(),
                    "color": rgba,
                }),
            );
            let entity = obj(
                "foxglove.SceneEntity",
                json!({
                    "timestamp": time,
                    "frame_id": string(),
                    "id": string(),
                    "lifetime": time,
                    "frame_locked": boolean(),
                    "metadata": array(json!({})),
                    "arrows": array(arrow),
                    "cubes": array(json!({})),
                    "spheres": array(sphere),
                    "cylinders": array(json!({})),
                    "lines": array(line),
                    "triangles": array(json!({})),
                    "texts": array(json!({})),
                    "models": array(json!({})),
                }),
            );
            obj(
                "foxglove.SceneUpdate",
                json!({ "deletions": array(json!({})), "entities": array(entity) }),
            )
        }
    };
    s["description"] = json!(TOPICS[i].2);
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every schema is a JSON object schema naming the fields its messages carry.
    #[test]
    fn every_topic_has_an_object_schema() {
        for (i, (topic, name, _)) in TOPICS.iter().enumerate() {
            let s = schema(i);
            assert_eq!(s["type"], "object", "{topic}");
            assert_eq!(s["title"], *name, "{topic}");
            assert!(s["properties"].as_object().is_some_and(|p| !p.is_empty()));
        }
    }
}
