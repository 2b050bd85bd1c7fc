//! `quadctl sim`: the closed loop (planner + whole-body controller) driving the
//! rapier3d plant, with a per-tick JSON-lines log and a summary.

use std::io::Write;
use std::time::Instant;

use nalgebra::{Vector2, Vector3};
use quadcore::control::closed_loop::{tilt, TickLog};
use quadcore::control::fall::{Fall, FallRule};
use quadcore::control::{ClosedLoop, Mode};
use quadcore::math::heading_yaw;
use quadcore::plan::motion::VelocityCommand;
use quadcore::protocol::timing::{MAX_TILT_RAD, MIN_HEIGHT_FRACTION};

use crate::flags::{self, Range, Walk};
use crate::robot_arg::load_robot;
use crate::stop::Stop;
use crate::telemetry::{Full, Tick};

struct Push {
    time: f64,
    force: Vector3<f64>,
    duration: f64,
}

struct Args {
    walk: Walk,
    duration: f64,
    stand: f64,
    push: Option<Push>,
    log: Option<String>,
    rate: f64,
    point_mass: bool,
    foxglove: Option<String>,
    speed: Option<f64>,
}

/// `--speed`: how many times real time the run is paced to.
const SPEED: Range = Range::above(0.0, 100.0, "x real time");

/// A push's force on each axis (N): ten times the default robot's weight,
/// far past any push a gait survives; more only makes the plant diverge.
const PUSH_FORCE: Range = Range::symmetric(5000.0, "N");
/// How long a push lasts (s).
const PUSH_DURATION: Range = Range::above(0.0, 10.0, "s");

fn parse_push(s: &str) -> Result<Push, String> {
    let parts: Vec<&str> = s.split(':').collect();
    let err = || format!("sim: --push takes T:FX,FY,FZ:DT (seconds, newtons, seconds), not '{s}'");
    if parts.len() != 3 {
        return Err(err());
    }
    let num = |x: &str| x.trim().parse::<f64>().ok().filter(|v| v.is_finite());
    let f: Vec<f64> = parts[1].split(',').filter_map(num).collect();
    let (Some(time), [fx, fy, fz], Some(duration)) = (num(parts[0]), f.as_slice(), num(parts[2]))
    else {
        return Err(err());
    };
    for (axis, x) in ["FX", "FY", "FZ"].iter().zip([fx, fy, fz]) {
        PUSH_FORCE.check("sim", &format!("--push's {axis}"), *x)?;
    }
    PUSH_DURATION.check("sim", "--push's DT", duration)?;
    Ok(Push {
        time,
        force: Vector3::new(*fx, *fy, *fz),
        duration,
    })
}

fn parse(args: &[String]) -> Result<Args, String> {
    let mut a = Args {
        walk: Walk::default(),
        duration: 10.0,
        stand: 1.0,
        push: None,
        log: None,
        rate: 400.0,
        point_mass: false,
        foxglove: None,
        speed: None,
    };
    crate::flags::each("sim", args, |f, flag| {
        match flag {
            "--duration" => a.duration = f.number_in(flags::DURATION)?,
            "--stand" => a.stand = f.number_in(flags::STAND)?,
            "--rate" => a.rate = f.number_in(flags::CONTROL_RATE)?,
            "--push" => a.push = Some(parse_push(&f.value()?)?),
            "--log" => a.log = Some(f.value()?),
            "--point-mass" => a.point_mass = true,
            "--foxglove" => a.foxglove = Some(f.live_addr()?),
            "--speed" => a.speed = Some(f.number_in(SPEED)?),
            _ => return f.walk_flag(flag, &mut a.walk),
        }
        Ok(true)
    })?;
    flags::check_command("sim", a.walk.v)?;
    flags::check_run_length("sim", a.stand, a.duration)?;
    // A live view of a run that ends before the viewer connects shows
    // nothing: with --foxglove the run keeps to real time unless told otherwise.
    if a.foxglove.is_some() && a.speed.is_none() {
        a.speed = Some(1.0);
    }
    if let Some(p) = &a.push {
        // From the start of the run to the end of the walk, in the walk's time.
        Range::closed(-a.stand, a.duration, "s").check("sim", "--push's T", p.time)?;
    }
    Ok(a)
}

pub fn usage() -> String {
    use crate::flags::line;
    format!(
        "\
quadctl sim: the closed loop (planner + whole-body controller) in the physics plant (control at
--rate, physics at 1 kHz): stands --stand seconds at zero command, then walks --duration seconds
at the command; stops at the first fall. Prints a JSON summary (mean velocity and its error,
lowest base height, largest tilt, peak torques, real-time factor, and `stop`: the rule that
ended the run early, its value and time, or null).

USAGE:
    quadctl sim [--robot ROBOT] [--gait G | --link URL] [--vx V] [--vy V] [--wz W]
                [--duration S] [--stand S] [--push T:FX,FY,FZ:DT] [--log FILE.jsonl|FILE.mcap]
                [--rate HZ] [--point-mass] [--speed X] [--foxglove [ADDR]]

FLAGS:
{}{}{}{}{}{}{}{}{}
FALL RULES (as the agreement trials and the page judge them):
    base height   below {} of the robot's standing base height
    tilt          the base tilted beyond {} rad from vertical

EXIT STATUS:
    0  the run ended at its duration, standing; 1  the robot fell or the loop stopped (stderr and
       the summary's `stop` say which rule, the value and the time), or a flag was refused
",
        flags::robot_gait_command_help(),
        line(
            "--duration S",
            &format!("walking time, in {} (default 10)", flags::DURATION)
        ),
        line(
            "--stand S",
            &format!(
                "standing time before the walk, in {} (default 1)",
                flags::STAND
            )
        ),
        line(
            "--push T:FX,FY,FZ:DT",
            &format!(
                "push the base at T s after the walk starts (from -stand to --duration) with a \
                 world-frame force, each axis in {PUSH_FORCE}, for DT in {PUSH_DURATION}"
            )
        ),
        line(
            "--log FILE",
            "FILE.jsonl: every control tick as a JSON line (state, torques, contacts, forces); \
             FILE.mcap: an MCAP file for Foxglove and the mcap readers (joint states, transforms, \
             contact forces, command, base state, the plan as 3D markers, the URDF; README)"
        ),
        line(
            "--rate HZ",
            &format!("control rate, in {} (default 400)", flags::CONTROL_RATE)
        ),
        line(
            "--point-mass",
            "the point-mass loop (its tilt derived from the ZMP's error) instead of the body plan"
        ),
        line(
            "--speed X",
            &format!(
                "pace the run to X times real time, in {SPEED} (default: as fast as it computes; \
                 1 with --foxglove)"
            )
        ),
        flags::live_help(),
        MIN_HEIGHT_FRACTION,
        MAX_TILT_RAD,
    )
}

/// The fall rule the tick breaks, if any ([`FallRule::judge`], the rule of
/// [`ClosedLoop::fallen`]), named with its value.
fn fall(tick: &TickLog, rule: &FallRule, stand: f64) -> Option<Stop> {
    let o = tick.base_orientation;
    let p = tick.base_position;
    let q = [p[0], p[1], p[2], o[0], o[1], o[2], o[3]];
    let fall = rule.judge(&q)?;
    let message = format!("the robot fell {}: {fall}", when(tick.time, stand));
    Some(match fall {
        Fall::Low { height, bound } => {
            Stop::crossed("base_height", height, bound, "m", tick.time, message)
        }
        Fall::Tilted { tilt, bound } => {
            Stop::crossed("tilt", tilt, bound, "rad", tick.time, message)
        }
        Fall::NotFinite | Fall::BodyOnGround => Stop::plain(fall.rule(), tick.time, message),
    })
}

/// Simulation seconds as the log's nanoseconds.
fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

/// The tick as the recorder takes it: the measurement the controller saw,
/// the plant's joint rates and foot forces, the controller's references.
fn log_tick(loop_: &ClosedLoop, tick: &TickLog, cmd: &VelocityCommand, walking: bool) -> Tick {
    let plant = loop_.plant.state();
    let last = &loop_.control.last;
    let p = tick.base_position;
    let o = tick.base_orientation;
    let v = tick.base_linear_velocity;
    let w = tick.base_angular_velocity;
    let j = tick.joint_positions;
    let ns = nanos(tick.time);
    let xyz = |f: &Vector3<f64>| [f.x, f.y, f.z];
    Tick {
        time_ns: ns,
        publish_ns: ns,
        q: std::array::from_fn(|i| match i {
            0..=2 => p[i],
            3..=6 => o[i - 3],
            _ => j[i - 7],
        }),
        u: std::array::from_fn(|i| match i {
            0..=2 => v[i],
            3..=5 => w[i - 3],
            _ => plant.u[i],
        }),
        tau: tick.joint_torques,
        contacts: tick.contacts,
        measured_forces: Some(loop_.plant.foot_forces().each_ref().map(xyz)),
        planned_forces: last.forces.each_ref().map(xyz),
        command: [cmd.v.x, cmd.v.y, cmd.omega_z],
        mode: match (loop_.control.mode(), walking) {
            (Mode::StandUp, _) => "stand_up",
            (Mode::Walk, _) | (_, true) => "walk",
            _ => "stand",
        },
        com_reference: xyz(&last.com_reference),
        zmp_reference: last.zmp_reference.map(|z| [z.x, z.y]),
        state_source: if loop_.estimator.is_some() {
            "estimator"
        } else {
            "plant"
        },
        link: None,
    }
}

/// "at 3.210 s (2.210 s into the walk)".
fn when(time: f64, stand: f64) -> String {
    if time < stand {
        format!("at {time:.3} s (standing)")
    } else {
        format!("at {time:.3} s ({:.3} s into the walk)", time - stand)
    }
}

pub fn run(args: &[String]) -> Result<(), String> {
    let a = parse(args)?;
    let (robot, is_default) = load_robot(&a.walk.robot)?;
    let gait = a.walk.gait.load()?;
    let joints = crate::robot_arg::standing_joints(&robot, is_default);
    let mut sim = ClosedLoop::standing(&robot, &joints, gait, 1.0 / a.rate)?;
    if a.point_mass {
        sim.control.settings = quadcore::assess::loop_settings(&robot, &joints, false);
    }
    let mut log = match a.log.as_ref().filter(|p| !crate::telemetry::is_mcap(p)) {
        Some(path) => Some(std::io::BufWriter::new(
            std::fs::File::create(path).map_err(|e| format!("cannot create log '{path}': {e}"))?,
        )),
        None => None,
    };
    let mut recorder = crate::telemetry::start_requested(crate::telemetry::Request {
        command: "sim",
        args,
        clock: "simulation",
        log: a.log.as_ref(),
        live: a.foxglove.as_ref(),
        // Paced, the loop keeps a deadline; flat out, the file keeps every tick.
        full: if a.speed.is_some() {
            Full::Drop
        } else {
            Full::Wait
        },
        robot: &robot,
        robot_arg: &a.walk.robot,
        link: false,
    })?;
    let mut plan_logged = false;
    let command = VelocityCommand {
        v: Vector2::new(a.walk.v[0], a.walk.v[1]),
        omega_z: a.walk.v[2],
    };
    let total = a.stand + a.duration;
    let push_at = a.push.as_ref().map(|p| a.stand + p.time);
    let fall_rule = sim.fall_rule;
    let wall = Instant::now();
    let (mut min_height, mut max_tilt, mut ticks) = (f64::INFINITY, 0.0f64, 0usize);
    let mut walk_start: Option<([f64; 3], f64)> = None;
    let mut stop: Option<Stop> = None;
    let mut sum_err = 0.0;
    let mut n_err = 0usize;
    let (mut walking, mut pushed) = (false, false);
    // One control period at a time, cut at the walk's start and the push, so
    // that the run ends at the tick that broke a fall rule.
    while sim.plant.time() < total - 1e-9 && stop.is_none() {
        let now = sim.plant.time();
        if !walking && now >= a.stand - 1e-9 {
            let m = sim.measurement();
            sim.control.walk(&m);
            walk_start = Some(([m.q[0], m.q[1], m.q[2]], m.time));
            walking = true;
        }
        if let (Some(p), Some(at), false) = (&a.push, push_at, pushed) {
            if now >= at - 1e-9 {
                sim.push(p.force, p.duration);
                pushed = true;
            }
        }
        let mut until = (now + sim.control_period).min(total);
        if !walking {
            until = until.min(a.stand);
        }
        if let (Some(at), false) = (push_at, pushed) {
            until = until.min(at);
        }
        let cmd = if walking {
            command
        } else {
            VelocityCommand::default()
        };
        let result = sim.run_until(until, &cmd, |loop_, tick| {
            if stop.is_some() {
                return;
            }
            ticks += 1;
            min_height = min_height.min(tick.base_position[2]);
            let o = tick.base_orientation;
            max_tilt = max_tilt.max(tilt(&[0.0, 0.0, 0.0, o[0], o[1], o[2], o[3]]));
            if walking && tick.time > a.stand + 2.0 {
                let v = Vector2::new(tick.base_linear_velocity[0], tick.base_linear_velocity[1]);
                let yaw = heading_yaw(&[0.0, 0.0, 0.0, o[0], o[1], o[2], o[3]]);
                let (s, c) = yaw.sin_cos();
                let want = Vector2::new(
                    c * command.v.x - s * command.v.y,
                    s * command.v.x + c * command.v.y,
                );
                sum_err += (v - want).norm();
                n_err += 1;
            }
            if let Some(r) = recorder.as_mut() {
                r.tick(&log_tick(loop_, tick, &cmd, walking));
                let control = &loop_.control;
                if control.last.replanned || !plan_logged {
                    if let Some(plan) = control.shared_plan() {
                        r.plan(nanos(tick.time), plan);
                        plan_logged = true;
                    }
                }
            }
            if let Some(w) = log.as_mut() {
                let mut line = serde_json::to_value(tick).unwrap_or_default();
                line["forces"] =
                    serde_json::json!(loop_.control.last.forces.map(|f| [f.x, f.y, f.z]));
                let _ = writeln!(w, "{line}");
            }
            stop = fall(tick, &fall_rule, a.stand);
        });
        if let Err(e) = result {
            let time = sim.plant.time();
            let message = format!("the loop stopped {}: {e}", when(time, a.stand));
            stop = Some(Stop::plain("loop_error", time, message));
        }
        if let Some(speed) = a.speed {
            let due = std::time::Duration::from_secs_f64(sim.plant.time() / speed);
            if let Some(ahead) = due.checked_sub(wall.elapsed()) {
                std::thread::sleep(ahead);
            }
        }
    }
    let log_summary = match recorder.take() {
        Some(r) => Some(r.finish().map_err(|e| format!("sim: {e}"))?),
        None => None,
    };
    if let Some(w) = log.as_mut() {
        w.flush().map_err(|e| e.to_string())?;
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let end = sim.plant.state();
    let fell = stop.as_ref().is_some_and(|s| s.rule != "loop_error");
    let walked = walk_start.map(|(p0, t0)| {
        let dt = (end.time - t0).max(1e-9);
        ((end.q[0] - p0[0]) / dt, (end.q[1] - p0[1]) / dt)
    });
    let mut summary = serde_json::json!({
        "simulated_s": end.time,
        "control_ticks": ticks,
        "mean_velocity": walked.map(|(x, y)| [x, y]),
        "command": a.walk.v,
        "mean_velocity_error": if n_err > 0 { sum_err / n_err as f64 } else { 0.0 },
        "min_base_height": min_height,
        "max_tilt_rad": max_tilt,
        "fell": fell,
        "fall_rule": { "min_base_height": fall_rule.min_base_height, "max_tilt": fall_rule.max_tilt },
        "stop": stop.as_ref().map(Stop::json),
        "peak_torque": sim.peak_torque,
        "clamped_torques": sim.clamped,
        "real_time_factor": end.time / wall_s.max(1e-9),
        "errors": stop.iter().map(|s| s.message.as_str()).collect::<Vec<_>>(),
    });
    if let Some(l) = log_summary {
        summary["log"] = l;
    }
    crate::write_stdout(
        &(serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())? + "\n"),
    )?;
    match stop {
        Some(s) => Err(format!("sim: {}", s.message)),
        None => Ok(()),
    }
}
