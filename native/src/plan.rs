//! `quadctl plan`: one planned horizon from the robot standing (or a given state).

use std::time::Instant;

use nalgebra::{Vector2, Vector3};
use quadcore::plan::motion::{plan_motion, MotionPlan, PlanStart, VelocityCommand};
use quadcore::plan::verdict::{judge, settle, Verdict, VerdictSettings};
use serde::Deserialize;
use serde_json::{json, Value};

use crate::flags::Walk;
use crate::robot_arg::load_robot;

/// Optional start state; missing fields keep the standing robot's values.
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct StateFile {
    base_position: Option<[f64; 3]>,
    base_yaw: Option<f64>,
    base_velocity: Option<[f64; 3]>,
    com_position: Option<[f64; 3]>,
    com_velocity: Option<[f64; 3]>,
    com_acceleration: Option<[f64; 3]>,
    feet: Option<[[f64; 3]; 4]>,
    phase: Option<f64>,
}

struct Args {
    walk: Walk,
    json: bool,
    state: Option<String>,
    from_rest: bool,
    point_mass: bool,
}

fn parse(args: &[String]) -> Result<Args, String> {
    let mut a = Args {
        walk: Walk::default(),
        json: false,
        state: None,
        from_rest: false,
        point_mass: false,
    };
    crate::flags::each("plan", args, |f, flag| {
        match flag {
            "--state" => a.state = Some(f.value()?),
            "--json" => a.json = true,
            "--from-rest" => a.from_rest = true,
            "--point-mass" => a.point_mass = true,
            _ => return f.walk_flag(flag, &mut a.walk),
        }
        Ok(true)
    })?;
    crate::flags::check_command("plan", a.walk.v)?;
    Ok(a)
}

pub fn usage() -> String {
    use crate::flags::line;
    format!(
        "\
quadctl plan: one planned horizon and its verdict: feasible, or each reason (kind, leg, where in
the cycle, by how much); then the segments, support polygons, CoM splines and footholds. The
plan is the walk's own: planned standing but moving at the command, re-planned every 50 ms for
two cycles as the control loop does.

USAGE:
    quadctl plan [--robot ROBOT] [--gait G | --link URL] [--vx V] [--vy V] [--wz W]
                 [--state FILE.json] [--from-rest] [--point-mass] [--json]

FLAGS:
{}{}{}{}{}
EXIT STATUS:
    0  planned and feasible; 3  planned, the verdict infeasible (the plan is still printed);
    1  a flag was refused, or the robot, gait or state could not be read or planned
",
        crate::flags::robot_gait_command_help(),
        line(
            "--state FILE.json",
            "plan from this state: any of base_position, base_yaw, base_velocity, com_position, \
             com_velocity, com_acceleration, feet, phase"
        ),
        line(
            "--from-rest",
            "plan from standing still instead of the walk's own start"
        ),
        line(
            "--point-mass",
            "the point-mass loop's plan (quadctl sim --point-mass), judged on it"
        ),
        line("--json", "the plan and its verdict as JSON instead of text"),
    )
}

fn v3(x: [f64; 3]) -> Vector3<f64> {
    Vector3::new(x[0], x[1], x[2])
}

pub fn run(args: &[String]) -> Result<(), String> {
    let a = parse(args)?;
    let (robot, is_default) = load_robot(&a.walk.robot)?;
    let gait = a.walk.gait.load()?;
    let joints = crate::robot_arg::standing_joints(&robot, is_default);
    // The plan the control loop makes, with or without its body plan.
    let settings = quadcore::assess::loop_settings(&robot, &joints, !a.point_mass).planner;
    let command = VelocityCommand {
        v: Vector2::new(a.walk.v[0], a.walk.v[1]),
        omega_z: a.walk.v[2],
    };
    // Without a given state the plan timed, judged and printed is the walk's
    // own (see `settle`): standing, already moving at the command, re-planned
    // as the control loop does.
    let mut start = PlanStart::standing(&robot, &joints);
    let mut previous = None;
    if let Some(path) = &a.state {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read state file '{path}': {e}"))?;
        let s: StateFile = serde_json::from_str(&text).map_err(|e| format!("{path}: {e}"))?;
        if let Some(p) = s.base_position {
            start.base_position = v3(p)
        }
        if let Some(y) = s.base_yaw {
            start.base_yaw = y
        }
        if let Some(v) = s.base_velocity {
            start.base_velocity = v3(v)
        }
        if let Some(p) = s.com_position {
            start.com.p = v3(p)
        }
        if let Some(v) = s.com_velocity {
            start.com.v = v3(v)
        }
        if let Some(acc) = s.com_acceleration {
            start.com.a = v3(acc)
        }
        if let Some(f) = s.feet {
            start.feet = f.map(v3)
        }
        if let Some(ph) = s.phase {
            start.phase = ph
        }
    }
    if a.state.is_none() && !a.from_rest {
        let s = settle(&robot, &joints, &gait, &command, &settings).map_err(|e| e.to_string())?;
        start = s.start;
        previous = Some((s.previous, s.shift));
    }
    let warm = previous.as_ref().map(|(p, shift)| (p, *shift));
    let t0 = Instant::now();
    let plan =
        plan_motion(&robot, &gait, &start, &command, &settings, warm).map_err(|e| e.to_string())?;
    let solve_ms = t0.elapsed().as_secs_f64() * 1e3;
    let verdict = judge(
        &robot,
        &joints,
        &plan,
        &settings,
        &VerdictSettings::default(),
    );
    let report = report(&plan, &verdict, solve_ms);
    let text = if a.json {
        serde_json::to_string_pretty(&report).map_err(|e| e.to_string())? + "\n"
    } else {
        render_text(&report)
    };
    crate::write_stdout(&text)?;
    if verdict.feasible {
        Ok(())
    } else {
        Err(INFEASIBLE.into())
    }
}

/// What `plan` says on its error stream, after the plan, when the verdict is
/// "infeasible" (the exit status is then 3: planned, but not walkable).
pub const INFEASIBLE: &str = "the plan is infeasible (see its verdict)";
fn report(plan: &MotionPlan, verdict: &Verdict, solve_ms: f64) -> Value {
    json!({
        "format": "quadcore-plan",
        "version": 1,
        "verdict": verdict.report(),
        "start": {"phase": plan.start.phase, "com": [plan.start.com.p.x, plan.start.com.p.y, plan.start.com.p.z], "com_velocity": [plan.start.com.v.x, plan.start.com.v.y, plan.start.com.v.z]},
        "gait": plan.gait.name,
        "gait_definition": serde_json::from_str::<Value>(&plan.gait.to_json()).unwrap_or(Value::Null),
        "command": {"vx": plan.command.v.x, "vy": plan.command.v.y, "wz": plan.command.omega_z},
        "horizon": plan.horizon(),
        "coefficient_order": "a5 a4 a3 a2 a1 a0, local time from the segment start",
        "segments": plan.segments_report(true),
        "footholds": plan.footholds_report(),
        "zmp_slack": plan.com.zmp_slack,
        "zmp_outside_support": plan.zmp_outside_support,
        "height_slack": plan.com.height_slack,
        "fully_softened": plan.com.fully_softened,
        "sqp_iterations": plan.com.iterations,
        "qp_size": {"variables": plan.com.n_variables, "equalities": plan.com.n_equalities, "inequalities": plan.com.n_inequalities},
        "solve_time_ms": solve_ms,
        "body": plan.body.as_ref().map(|b| {
            let (tilt, at) = b.peak_tilt();
            json!({
                "steps": b.steps(),
                "peak_tilt": tilt,
                "peak_tilt_time": at,
                "landing_miss": b.landing_miss,
                "times": b.times,
                "com": b.states.iter().map(|x| [x.p.x, x.p.y, x.p.z]).collect::<Vec<_>>(),
                "roll_pitch_yaw": b.states.iter().map(|x| [x.theta.x, x.theta.y, x.theta.z]).collect::<Vec<_>>(),
                "forces": b.forces.iter().map(|f| f.iter().map(|v| [v.x, v.y, v.z]).collect::<Vec<_>>()).collect::<Vec<_>>(),
            })
        }),
    })
}

fn render_text(r: &Value) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let v = &r["verdict"];
    let _ = writeln!(s, "{}", v["summary"].as_str().unwrap_or(""));
    for reason in v["reasons"].as_array().into_iter().flatten() {
        let _ = writeln!(
            s,
            "  {:10} {:2} at {:.2}-{:.2} of the cycle: {}",
            reason["kind"].as_str().unwrap_or(""),
            reason["leg"].as_str().unwrap_or("  "),
            reason["phase_from"].as_f64().unwrap_or(0.0),
            reason["phase_to"].as_f64().unwrap_or(0.0),
            reason["message"].as_str().unwrap_or("")
        );
    }
    for note in v["notes"].as_array().into_iter().flatten() {
        let _ = writeln!(s, "  note: {}", note.as_str().unwrap_or(""));
    }
    let _ = writeln!(
        s,
        "{} over {:.3} s: {} SQP iterations, solved in {:.2} ms; ZMP outside the support by {:.4} m (slack {:.4} m), height slack {:.4} m{}",
        r["gait"].as_str().unwrap_or(""),
        r["horizon"].as_f64().unwrap_or(0.0),
        r["sqp_iterations"],
        r["solve_time_ms"].as_f64().unwrap_or(0.0),
        r["zmp_outside_support"].as_f64().unwrap_or(0.0),
        r["zmp_slack"].as_f64().unwrap_or(0.0),
        r["height_slack"].as_f64().unwrap_or(0.0),
        if r["fully_softened"].as_bool() == Some(true) { " (every ZMP sample had to be softened)" } else { "" }
    );
    if let Some(b) = r["body"].as_object() {
        let _ = writeln!(
            s,
            "body plan: {} steps, the base tilts at most {:.3} rad (at {:.3} s), landings within their band{}",
            b["steps"],
            b["peak_tilt"].as_f64().unwrap_or(0.0),
            b["peak_tilt_time"].as_f64().unwrap_or(0.0),
            match b["landing_miss"].as_f64() {
                Some(m) if m > 1e-3 => format!(" but {m:.3} m out"),
                _ => String::new(),
            }
        );
    }
    for seg in r["segments"].as_array().into_iter().flatten() {
        let stance: Vec<&str> = seg["stance"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(Value::as_str)
            .collect();
        let _ = writeln!(
            s,
            "  {:6.3} s +{:5.3} s  {:8} {}",
            seg["start"].as_f64().unwrap_or(0.0),
            seg["duration"].as_f64().unwrap_or(0.0),
            seg["support"].as_str().unwrap_or(""),
            if stance.is_empty() {
                "(flight, ballistic)".to_string()
            } else {
                stance.join(" ")
            }
        );
    }
    for f in r["footholds"].as_array().into_iter().flatten() {
        let steps: Vec<String> = f["touchdowns"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|t| {
                let p = &t["position"];
                format!(
                    "{:.3} s ({:+.3}, {:+.3})",
                    t["time"].as_f64().unwrap_or(0.0),
                    p[0].as_f64().unwrap_or(0.0),
                    p[1].as_f64().unwrap_or(0.0)
                )
            })
            .collect();
        let _ = writeln!(
            s,
            "  foothold {}: {}",
            f["leg"].as_str().unwrap_or(""),
            steps.join(", ")
        );
    }
    s
}
