//! What the URDF loader understood of a robot, as JSON: the one shape
//! `quadctl inspect --json` prints and the Python package's `Robot.info()`
//! returns.

use serde_json::{json, Value};

use super::quadruped::{Quadruped, JOINT_ROLES};

/// A finite number, or null (an unbounded joint limit).
fn finite_or_null(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

/// The robot's name, base link and masses, `nq` and `nv`, its joints by
/// name, each leg (its joints with axis, limits and their index in `q` and
/// `u`; its hip; its foot's link, offset, radius and how it was found),
/// every link's mass, and its standing height at zero joints.
pub fn robot_report(robot: &Quadruped) -> Value {
    let m = &robot.model;
    let legs: Vec<Value> = robot
        .legs
        .iter()
        .map(|leg| {
            let joints: Vec<Value> = leg
                .bodies
                .iter()
                .zip(JOINT_ROLES)
                .map(|(&b, role)| {
                    let body = &m.bodies[b];
                    json!({
                        "role": role,
                        "name": body.joint_name,
                        "child_link": body.name,
                        "kind": body.kind,
                        "axis": [body.axis.x, body.axis.y, body.axis.z],
                        "lower": finite_or_null(body.limits.lower),
                        "upper": finite_or_null(body.limits.upper),
                        "effort": body.limits.effort,
                        "velocity": body.limits.velocity,
                        "q_index": 7 + b - 1,
                        "u_index": 6 + b - 1,
                    })
                })
                .collect();
            json!({
                "leg": leg.id.name(),
                "joints": joints,
                "hip_in_base": [leg.hip_in_base.x, leg.hip_in_base.y, leg.hip_in_base.z],
                "foot": {
                    "body_link": m.bodies[leg.foot_body].name,
                    "offset": [leg.foot_offset.x, leg.foot_offset.y, leg.foot_offset.z],
                    "radius": leg.foot_radius,
                    "source": leg.foot_source,
                },
            })
        })
        .collect();
    let links: Vec<Value> = m
        .frames
        .iter()
        .map(|f| json!({"name": f.name, "body_link": m.bodies[f.body].name, "mass": f.mass}))
        .collect();
    json!({
        "name": m.name,
        "base_link": m.bodies[super::robot::BASE].name,
        "base_mass": m.bodies[super::robot::BASE].inertia.m,
        "total_mass": m.total_mass(),
        "nq": m.nq(),
        "nv": m.nv(),
        "joint_names": robot.joint_names(),
        "legs": legs,
        "links": links,
        "standing_height_zero_joints": robot.standing_height(&[0.0; 12]),
    })
}
