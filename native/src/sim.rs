//! `quadctl sim`: the closed loop (planner + whole-body controller) driving the
//! rapier3d plant, with a per-tick JSON-lines log and a summary.

use std::io::Write;
use std::time::Instant;

use nalgebra::{Vector2, Vector3};
use quadcore::control::closed_loop::tilt;
use quadcore::control::ClosedLoop;
use quadcore::plan::motion::VelocityCommand;

use crate::gait_arg::GaitArg;
use crate::robot_arg::load_robot;

struct Push {
    time: f64,
    force: Vector3<f64>,
    duration: f64,
}

struct Args {
    robot: String,
    gait: GaitArg,
    v: [f64; 3],
    duration: f64,
    stand: f64,
    push: Option<Push>,
    log: Option<String>,
    rate: f64,
}

fn parse_push(s: &str) -> Result<Push, String> {
    let parts: Vec<&str> = s.split(':').collect();
    let err = || format!("--push takes T:FX,FY,FZ:DT (seconds, newtons, seconds), not '{s}'");
    if parts.len() != 3 {
        return Err(err());
    }
    let num = |x: &str| x.trim().parse::<f64>().ok().filter(|v| v.is_finite());
    let f: Vec<f64> = parts[1].split(',').filter_map(num).collect();
    match (num(parts[0]), f.as_slice(), num(parts[2])) {
        (Some(t), [fx, fy, fz], Some(dt)) if dt > 0.0 => Ok(Push {
            time: t,
            force: Vector3::new(*fx, *fy, *fz),
            duration: dt,
        }),
        _ => Err(err()),
    }
}

fn parse(args: &[String]) -> Result<Args, String> {
    let mut a = Args {
        robot: "default".into(),
        gait: GaitArg::Named("trot".into()),
        v: [0.0; 3],
        duration: 10.0,
        stand: 1.0,
        push: None,
        log: None,
        rate: 400.0,
    };
    let mut f = crate::flags::Flags::new("sim", args);
    while let Some(flag) = f.next_flag() {
        match flag {
            "--robot" => a.robot = f.value()?,
            "--gait" => a.gait = GaitArg::Named(f.value()?),
            "--link" => (a.gait, a.v) = GaitArg::from_link(&f.value()?)?,
            "--vx" => a.v[0] = f.number()?,
            "--vy" => a.v[1] = f.number()?,
            "--wz" => a.v[2] = f.number()?,
            "--duration" => a.duration = f.number()?,
            "--stand" => a.stand = f.number()?,
            "--rate" => a.rate = f.number()?,
            "--push" => a.push = Some(parse_push(&f.value()?)?),
            "--log" => a.log = Some(f.value()?),
            other => return Err(f.unknown(other)),
        }
    }
    if !(a.duration > 0.0 && a.duration <= 3600.0) {
        return Err("sim: --duration must be in (0, 3600] s".into());
    }
    if !(a.rate >= 50.0 && a.rate <= 2000.0) {
        return Err("sim: --rate must be in [50, 2000] Hz".into());
    }
    Ok(a)
}

pub fn run(args: &[String]) -> Result<(), String> {
    let a = parse(args)?;
    let (robot, is_default) = load_robot(&a.robot)?;
    let gait = a.gait.load()?;
    let joints = crate::robot_arg::standing_joints(&robot, is_default);
    let mut sim = ClosedLoop::standing(&robot, &joints, gait, 1.0 / a.rate)?;
    let mut log = match &a.log {
        Some(path) => Some(std::io::BufWriter::new(
            std::fs::File::create(path).map_err(|e| format!("cannot create log '{path}': {e}"))?,
        )),
        None => None,
    };
    let command = VelocityCommand {
        v: Vector2::new(a.v[0], a.v[1]),
        omega_z: a.v[2],
    };
    let total = a.stand + a.duration;
    let wall = Instant::now();
    let (mut min_height, mut max_tilt, mut ticks) = (f64::INFINITY, 0.0f64, 0usize);
    let mut walk_start: Option<([f64; 3], f64, f64)> = None;
    let mut errors = Vec::new();
    let mut sum_err = 0.0;
    let mut n_err = 0usize;
    let mut phase_end = a.stand;
    let mut stage = 0;
    let mut pushed = false;
    while sim.plant.time() < total - 1e-9 {
        let until = match (&a.push, pushed) {
            (Some(p), false)
                if p.time + a.stand < phase_end && p.time + a.stand > sim.plant.time() =>
            {
                p.time + a.stand
            }
            _ => phase_end,
        };
        let cmd = if stage == 0 {
            VelocityCommand::default()
        } else {
            command
        };
        let result = sim.run_until(until, &cmd, |loop_, tick| {
            ticks += 1;
            min_height = min_height.min(tick.base_position[2]);
            let o = tick.base_orientation;
            max_tilt = max_tilt.max(tilt(&[0.0, 0.0, 0.0, o[0], o[1], o[2], o[3]]));
            if stage == 1 && tick.time > a.stand + 2.0 {
                let v = Vector2::new(tick.base_linear_velocity[0], tick.base_linear_velocity[1]);
                let yaw = 2.0 * o[3].atan2(o[0]);
                let (s, c) = yaw.sin_cos();
                let want = Vector2::new(
                    c * command.v.x - s * command.v.y,
                    s * command.v.x + c * command.v.y,
                );
                sum_err += (v - want).norm();
                n_err += 1;
            }
            if let Some(w) = log.as_mut() {
                let mut line = serde_json::to_value(tick).unwrap_or_default();
                line["forces"] =
                    serde_json::json!(loop_.control.last.forces.map(|f| [f.x, f.y, f.z]));
                let _ = writeln!(w, "{line}");
            }
        });
        if let Err(e) = result {
            errors.push(e.to_string());
            break;
        }
        if let (Some(p), false) = (&a.push, pushed) {
            if (sim.plant.time() - (p.time + a.stand)).abs() < 1e-6 {
                sim.push(p.force, p.duration);
                pushed = true;
                continue;
            }
        }
        if stage == 0 {
            stage = 1;
            phase_end = total;
            let m = sim.measurement();
            sim.control.walk(&m);
        }
        if stage == 1 && walk_start.is_none() {
            let m = sim.measurement();
            walk_start = Some(([m.q[0], m.q[1], m.q[2]], m.time, 0.0));
        }
    }
    if let Some(w) = log.as_mut() {
        w.flush().map_err(|e| e.to_string())?;
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let end = sim.plant.state();
    let fell =
        min_height < sim.fall_height() || max_tilt > quadcore::control::closed_loop::FALL_TILT;
    let walked = walk_start.map(|(p0, t0, _)| {
        let dt = (end.time - t0).max(1e-9);
        ((end.q[0] - p0[0]) / dt, (end.q[1] - p0[1]) / dt)
    });
    let summary = serde_json::json!({
        "simulated_s": end.time,
        "control_ticks": ticks,
        "mean_velocity": walked.map(|(x, y)| [x, y]),
        "command": a.v,
        "mean_velocity_error": if n_err > 0 { sum_err / n_err as f64 } else { 0.0 },
        "min_base_height": min_height,
        "max_tilt_rad": max_tilt,
        "fell": fell,
        "peak_torque": sim.peak_torque,
        "clamped_torques": sim.clamped,
        "real_time_factor": end.time / wall_s.max(1e-9),
        "errors": errors,
    });
    crate::write_stdout(
        &(serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())? + "\n"),
    )?;
    if fell || !errors.is_empty() {
        Err("the robot fell or the loop stopped (see the summary)".into())
    } else {
        Ok(())
    }
}
