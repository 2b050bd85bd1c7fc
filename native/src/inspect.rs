//! `quadctl inspect`: what the model loader understood of a URDF.

use quadcore::model::default_robot::DEFAULT_STANDING_JOINTS;
use quadcore::model::Quadruped;
use serde_json::{json, Value};

use crate::robot_arg::load_robot;

pub fn usage() -> String {
    format!(
        "\
quadctl inspect: what the model loader understood of a robot: legs with joint names, axes and
limits, the foot frames and radii, link masses, total mass, the standing height, the standing
joints every command starts from and the foot acceleration a swing can be re-aimed with.

USAGE:
    quadctl inspect ROBOT [--json]

ARGUMENTS:
{}{}
EXIT STATUS:
    0  printed; 1  the robot could not be read or identified, or a bad argument
",
        crate::flags::line(
            "ROBOT",
            "a URDF file, or `default` (the embedded ANYmal-C-class robot)"
        ),
        crate::flags::line("--json", "the report as JSON instead of text"),
    )
}

pub fn run(args: &[String]) -> Result<(), String> {
    let mut robot_arg = None;
    let mut as_json = false;
    for a in args {
        match a.as_str() {
            "--json" => as_json = true,
            s if s.starts_with('-') => {
                return Err(format!(
                    "inspect: unknown option '{s}' (quadctl inspect --help lists them)"
                ))
            }
            s if robot_arg.is_none() => robot_arg = Some(s.to_string()),
            s => return Err(format!("inspect: unexpected argument '{s}'")),
        }
    }
    let robot_arg = robot_arg.ok_or("inspect: name a URDF file or `default`")?;
    let (robot, is_default) = load_robot(&robot_arg)?;
    let report = report(&robot, is_default);
    let text = if as_json {
        serde_json::to_string_pretty(&report).map_err(|e| e.to_string())? + "\n"
    } else {
        render_text(&report)
    };
    crate::write_stdout(&text)
}

fn report(robot: &Quadruped, is_default: bool) -> Value {
    let mut out = quadcore::model::report::robot_report(robot);
    if is_default {
        out["nominal_joints"] = json!(DEFAULT_STANDING_JOINTS);
        out["standing_height"] = json!(robot.standing_height(&DEFAULT_STANDING_JOINTS));
    }
    let joints = crate::robot_arg::standing_joints(robot, is_default);
    out["standing_joints"] = json!(joints);
    // The planner's bound on re-aiming a swinging foot (docs/ALGORITHMS.md
    // 4.5), read from its settings for this robot. Infinite (no joint
    // limit) is written as null.
    let a = quadcore::plan::motion::PlannerSettings::for_robot(robot, &joints)
        .swing_retarget_acceleration;
    out["swing_retarget_acceleration"] = if a.is_finite() { json!(a) } else { Value::Null };
    out
}

fn render_text(r: &Value) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "robot        {}", r["name"].as_str().unwrap_or(""));
    let _ = writeln!(
        s,
        "base link    {} ({:.3} kg with fixed links)",
        r["base_link"].as_str().unwrap_or(""),
        r["base_mass"].as_f64().unwrap_or(0.0)
    );
    let _ = writeln!(
        s,
        "total mass   {:.3} kg",
        r["total_mass"].as_f64().unwrap_or(0.0)
    );
    let _ = writeln!(
        s,
        "standing     {:.4} m base height at zero joints{}",
        r["standing_height_zero_joints"].as_f64().unwrap_or(0.0),
        r.get("standing_height")
            .and_then(Value::as_f64)
            .map(|h| format!(", {h:.4} m in the nominal stance"))
            .unwrap_or_default()
    );
    let _ = writeln!(
        s,
        "swing        a foot re-aimed at up to {} m/s^2 (its leg's joints at their limits)",
        r["swing_retarget_acceleration"]
            .as_f64()
            .map(|a| format!("{a:.1}"))
            .unwrap_or_else(|| "any".into())
    );
    for leg in r["legs"].as_array().into_iter().flatten() {
        let foot = &leg["foot"];
        let _ = writeln!(
            s,
            "leg {}       hip at {}   foot: {} ({}, r = {} m)",
            leg["leg"].as_str().unwrap_or(""),
            fmt_vec(&leg["hip_in_base"]),
            foot["body_link"].as_str().unwrap_or(""),
            foot["source"].as_str().unwrap_or(""),
            foot["radius"]
        );
        for j in leg["joints"].as_array().into_iter().flatten() {
            let lim = |k: &str| {
                j[k].as_f64()
                    .map(|x| format!("{x:+.3}"))
                    .unwrap_or_else(|| "inf".into())
            };
            let _ = writeln!(
                s,
                "  {}  {:<24} [{}, {}] rad, {} N m, {} rad/s",
                j["role"].as_str().unwrap_or(""),
                j["name"].as_str().unwrap_or(""),
                lim("lower"),
                lim("upper"),
                j["effort"],
                j["velocity"]
            );
        }
    }
    let _ = writeln!(s, "links");
    for l in r["links"].as_array().into_iter().flatten() {
        let _ = writeln!(
            s,
            "  {:<40} {:>8.4} kg  (on body {})",
            l["name"].as_str().unwrap_or(""),
            l["mass"].as_f64().unwrap_or(0.0),
            l["body_link"].as_str().unwrap_or("")
        );
    }
    s
}

fn fmt_vec(v: &Value) -> String {
    let xs: Vec<String> = v
        .as_array()
        .into_iter()
        .flatten()
        .map(|x| format!("{:+.4}", x.as_f64().unwrap_or(0.0)))
        .collect();
    format!("({})", xs.join(", "))
}
