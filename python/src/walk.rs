//! Gaits, plans with their verdicts, and the closed loop in the plant.

use nalgebra::{Vector2, Vector3};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use quadcore::assess::loop_settings;
use quadcore::control::{ClosedLoop, CommandLimits};
use quadcore::gait::{Gait, GaitPreset};
use quadcore::plan::motion::{plan_motion, MotionPlan, PlanStart, VelocityCommand};
use quadcore::plan::verdict::{judge, judge_gait, Verdict, VerdictSettings};
use serde_json::{json, Value};

use crate::convert::{array1, fixed, from_py, quads, rows, to_py, value_error};
use crate::robot::{robot_or_default, Robot};

/// A gait from what Python gave: a preset's name, a gait file's JSON text,
/// a gait file as a dict, or a path (str or `os.PathLike`) to a gait file.
pub fn gait_of(obj: &Bound<'_, PyAny>) -> PyResult<Gait> {
    if let Ok(s) = obj.cast::<PyString>() {
        let s = s.to_str()?;
        if let Ok(p) = s.parse::<GaitPreset>() {
            return Ok(Gait::preset(p));
        }
        if s.trim_start().starts_with('{') {
            return Gait::from_json(s).map_err(value_error);
        }
        return gait_file(std::path::Path::new(s));
    }
    if obj.cast::<PyDict>().is_ok() {
        return Gait::from_json(&from_py(obj)?.to_string()).map_err(value_error);
    }
    if let Ok(path) = obj.extract::<std::path::PathBuf>() {
        return gait_file(&path);
    }
    Err(value_error(format!(
        "a gait is a preset name ({}), a gait file's JSON text or dict, or a path, not a {}",
        preset_names().join(", "),
        obj.get_type().name()?
    )))
}

fn preset_names() -> Vec<&'static str> {
    GaitPreset::ALL.iter().map(|p| p.name()).collect()
}

fn gait_file(path: &std::path::Path) -> PyResult<Gait> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        value_error(format!(
            "'{}' is neither a gait preset ({}) nor a readable gait file: {e}",
            path.display(),
            preset_names().join(", ")
        ))
    })?;
    Gait::from_json(&text).map_err(|e| value_error(format!("{}: {e}", path.display())))
}

/// The gait file (a dict) of `gait`.
pub fn gait_value(gait: &Gait) -> Value {
    serde_json::from_str(&gait.to_json()).unwrap_or(Value::Null)
}

/// A velocity command (forward, lateral m/s, yaw rate rad/s in the yaw
/// frame) within the loop's limits, as `quadctl` checks its flags.
pub fn command_of(vx: f64, vy: f64, wz: f64) -> PyResult<[f64; 3]> {
    command_check(vx, vy, wz).map_err(value_error)
}

pub fn command_check(vx: f64, vy: f64, wz: f64) -> Result<[f64; 3], String> {
    let v = [vx, vy, wz];
    let limits = CommandLimits::DEFAULT.as_array();
    if let Some(i) = CommandLimits::DEFAULT.first_outside(v) {
        let (name, unit) = [("vx", "m/s"), ("vy", "m/s"), ("wz", "rad/s")][i];
        return Err(format!(
            "{name} must be in [-{l}, {l}] {unit}, not {}",
            v[i],
            l = limits[i]
        ));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(format!(
            "{} must be finite, not {}",
            ["vx", "vy", "wz"][i],
            v[i]
        ));
    }
    Ok(v)
}

pub fn velocity(v: [f64; 3]) -> VelocityCommand {
    VelocityCommand {
        v: Vector2::new(v[0], v[1]),
        omega_z: v[2],
    }
}

/// The preset gaits' names.
#[pyfunction]
pub fn gait_presets() -> Vec<&'static str> {
    preset_names()
}

/// The gait file (a dict: format, version, name, cycle_s, legs with
/// touchdown and liftoff phases) of a preset or of any gait argument,
/// validated: edit it and pass it back as a gait.
#[pyfunction]
pub fn gait<'py>(py: Python<'py>, gait: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    to_py(py, &gait_value(&gait_of(gait)?))
}

fn plan_value(plan: &MotionPlan, verdict: &Verdict) -> Value {
    json!({
        "verdict": verdict.report(),
        "gait": gait_value(&plan.gait),
        "command": [plan.command.v.x, plan.command.v.y, plan.command.omega_z],
        "start_phase": plan.start.phase,
        "horizon": plan.horizon(),
        "segments": plan.segments_report(false),
        "footholds": plan.footholds_report(),
        "zmp_slack": plan.com.zmp_slack,
        "zmp_outside_support": plan.zmp_outside_support,
        "height_slack": plan.com.height_slack,
        "sqp_iterations": plan.com.iterations,
    })
}

/// The CoM of the plan sampled every 10 ms, and the body plan's steps, as arrays.
fn plan_arrays<'py>(py: Python<'py>, plan: &MotionPlan, out: &Bound<'py, PyDict>) -> PyResult<()> {
    let n = (plan.horizon() / 0.01).floor() as usize + 1;
    let times: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
    let pos: Vec<[f64; 3]> = times.iter().map(|&t| plan.com.position(t).into()).collect();
    let vel: Vec<[f64; 3]> = times.iter().map(|&t| plan.com.velocity(t).into()).collect();
    let com = PyDict::new(py);
    com.set_item("time", array1(py, &times))?;
    com.set_item("position", rows(py, &pos))?;
    com.set_item("velocity", rows(py, &vel))?;
    out.set_item("com", com)?;
    let body = match &plan.body {
        Some(b) => {
            let d = PyDict::new(py);
            let (tilt, at) = b.peak_tilt();
            d.set_item("steps", b.steps())?;
            d.set_item("peak_tilt", tilt)?;
            d.set_item("peak_tilt_time", at)?;
            d.set_item("landing_miss", b.landing_miss)?;
            d.set_item("time", array1(py, &b.times))?;
            let com: Vec<[f64; 3]> = b.states.iter().map(|x| x.p.into()).collect();
            let rpy: Vec<[f64; 3]> = b.states.iter().map(|x| x.theta.into()).collect();
            let forces: Vec<[[f64; 3]; 4]> = b.forces.iter().map(|f| f.map(Into::into)).collect();
            d.set_item("com", rows(py, &com))?;
            d.set_item("roll_pitch_yaw", rows(py, &rpy))?;
            d.set_item("forces", quads(py, &forces))?;
            d.into_any()
        }
        None => py.None().into_bound(py),
    };
    out.set_item("body", body)
}

/// Plans `gait` at the command (vx, vy m/s, wz rad/s) for `robot` (the
/// default robot when None) and judges the plan, as `quadctl plan --json`
/// does: the walk's own plan (standing but moving at the command,
/// re-planned every 50 ms for two cycles as the loop does), or one from
/// standing still (`from_rest`). `point_mass` plans and judges with the
/// point-mass loop instead of the body plan. A dict: `verdict` (feasible,
/// summary, kinds, reasons, notes), the gait file, segments, footholds,
/// slacks, `com` samples and the `body` plan as numpy arrays.
#[pyfunction]
#[pyo3(signature = (gait, vx=0.0, vy=0.0, wz=0.0, *, robot=None, from_rest=false, point_mass=false))]
#[allow(clippy::too_many_arguments)]
pub fn plan<'py>(
    py: Python<'py>,
    gait: &Bound<'py, PyAny>,
    vx: f64,
    vy: f64,
    wz: f64,
    robot: Option<PyRef<'py, Robot>>,
    from_rest: bool,
    point_mass: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let gait = gait_of(gait)?;
    let command = velocity(command_of(vx, vy, wz)?);
    let robot = robot_or_default(robot)?;
    let (r, joints) = (&robot.robot, robot.joints);
    let settings = loop_settings(r, &joints, !point_mass).planner;
    let result = py.detach(|| {
        if from_rest {
            let start = PlanStart::standing(r, &joints);
            plan_motion(r, &gait, &start, &command, &settings, None).map(|plan| {
                let v = judge(r, &joints, &plan, &settings, &VerdictSettings::default());
                (plan, v)
            })
        } else {
            judge_gait(r, &joints, &gait, &command, &settings)
        }
    });
    let (plan, verdict) = result.map_err(value_error)?;
    let out = to_py(py, &plan_value(&plan, &verdict))?.cast_into::<PyDict>()?;
    plan_arrays(py, &plan, &out)?;
    Ok(out)
}

/// The verdict alone (a dict: feasible, summary, kinds, reasons, notes) on
/// `gait` at the command: what `plan(...)["verdict"]` says.
#[pyfunction]
#[pyo3(signature = (gait, vx=0.0, vy=0.0, wz=0.0, *, robot=None, point_mass=false))]
pub fn verdict<'py>(
    py: Python<'py>,
    gait: &Bound<'py, PyAny>,
    vx: f64,
    vy: f64,
    wz: f64,
    robot: Option<PyRef<'py, Robot>>,
    point_mass: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let gait = gait_of(gait)?;
    let command = command_of(vx, vy, wz)?;
    let robot = robot_or_default(robot)?;
    let (r, joints) = (&robot.robot, robot.joints);
    let v = py
        .detach(|| quadcore::assess::gait_verdict(r, &joints, &gait, command, !point_mass))
        .map_err(value_error)?;
    to_py(py, &v.report())
}

/// One control tick of the log, in the order of [`TickLog`]'s fields.
#[derive(Default)]
struct Log {
    time: Vec<f64>,
    base_position: Vec<[f64; 3]>,
    base_orientation: Vec<[f64; 4]>,
    base_linear_velocity: Vec<[f64; 3]>,
    base_angular_velocity: Vec<[f64; 3]>,
    joint_positions: Vec<[f64; 12]>,
    joint_torques: Vec<[f64; 12]>,
    contacts: Vec<[bool; 4]>,
    contact_forces: Vec<[[f64; 3]; 4]>,
    ground_forces: Vec<[[f64; 3]; 4]>,
}

struct Run {
    log: Log,
    stop: Option<Value>,
    walk_start: Option<f64>,
    peak_torque: [f64; 12],
    clamped: u64,
}

struct Push {
    at: f64,
    force: Vector3<f64>,
    duration: f64,
}

#[allow(clippy::too_many_arguments)]
fn run_loop(
    robot: &Robot,
    gait: Gait,
    command: [f64; 3],
    stand: f64,
    duration: f64,
    rate: f64,
    point_mass: bool,
    push: Option<Push>,
) -> Result<Run, String> {
    let (r, joints) = (&robot.robot, robot.joints);
    let mut sim = ClosedLoop::standing(r, &joints, gait, 1.0 / rate)?;
    if point_mass {
        sim.control.settings = loop_settings(r, &joints, false);
    }
    let walk = velocity(command);
    let end = stand + duration;
    let mut run = Run {
        log: Log::default(),
        stop: None,
        walk_start: None,
        peak_torque: [0.0; 12],
        clamped: 0,
    };
    let mut cmd = VelocityCommand::default();
    let mut pushed = false;
    while sim.plant.time() < end - 1e-9 {
        let now = sim.plant.time();
        if run.walk_start.is_none() && now >= stand - 1e-9 {
            let m = sim.measurement();
            sim.control.walk(&m);
            run.walk_start = Some(m.time);
            cmd = walk;
        }
        if let Some(p) = push.as_ref().filter(|p| !pushed && now >= p.at - 1e-9) {
            sim.push(p.force, p.duration);
            pushed = true;
        }
        let log = &mut run.log;
        let ticked = sim.run_one_tick(&cmd, |loop_, tick| {
            log.time.push(tick.time);
            log.base_position.push(tick.base_position);
            log.base_orientation.push(tick.base_orientation);
            log.base_linear_velocity.push(tick.base_linear_velocity);
            log.base_angular_velocity.push(tick.base_angular_velocity);
            log.joint_positions.push(tick.joint_positions);
            log.joint_torques.push(tick.joint_torques);
            log.contacts.push(tick.contacts);
            log.contact_forces
                .push(loop_.control.last.forces.map(Into::into));
            log.ground_forces
                .push(loop_.plant.foot_forces().map(Into::into));
        });
        let time = sim.plant.time();
        if let Err(e) = ticked {
            run.stop = Some(
                json!({"rule": "loop_error", "time": time, "message": format!("the loop stopped at {time:.3} s: {e}")}),
            );
            break;
        }
        if let Some(fall) = sim.fall() {
            run.stop = Some(
                json!({"rule": fall.rule(), "time": time, "message": format!("the robot fell at {time:.3} s: {fall}")}),
            );
            break;
        }
    }
    run.peak_torque = sim.peak_torque;
    run.clamped = sim.clamped;
    Ok(run)
}

/// Runs the closed loop in the physics plant, as `quadctl sim` does: the
/// robot (the default one when None) stands `stand` s, then walks `gait`
/// at the command (vx, vy m/s, wz rad/s) for `duration` s with the
/// controller at `rate` Hz (the plant at 1 kHz), stopping at the first
/// fall. `push` = (t, (fx, fy, fz), dt): a push on the base (world frame,
/// N) t s after the walk starts, for dt s.
///
/// A dict of numpy arrays, one row per control tick: `time` (n),
/// `base_position` (n, 3), `base_orientation` (n, 4; w, x, y, z),
/// `base_linear_velocity` (n, 3; world frame), `base_angular_velocity`
/// (n, 3; base frame), `joint_positions` and `joint_torques` (n, 12),
/// `contacts` (n, 4; bool), `contact_forces` (n, 4, 3; the controller's)
/// and `ground_forces` (n, 4, 3; the plant's); and `fell`, `stop` (None,
/// or a dict: rule, time, message), `walk_start` (s), `peak_torque` (12),
/// `clamped_torques`.
#[pyfunction]
#[pyo3(signature = (gait, vx=0.0, vy=0.0, wz=0.0, *, duration=5.0, stand=1.0, robot=None, rate=400.0, point_mass=false, push=None))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    gait: &Bound<'py, PyAny>,
    vx: f64,
    vy: f64,
    wz: f64,
    duration: f64,
    stand: f64,
    robot: Option<PyRef<'py, Robot>>,
    rate: f64,
    point_mass: bool,
    push: Option<(f64, Vec<f64>, f64)>,
) -> PyResult<Bound<'py, PyDict>> {
    let gait = gait_of(gait)?;
    let command = command_of(vx, vy, wz)?;
    let in_range = |name: &str, x: f64, lo: f64, hi: f64, unit: &str| {
        if x.is_finite() && (lo..=hi).contains(&x) {
            Ok(x)
        } else {
            Err(value_error(format!(
                "{name} must be in [{lo}, {hi}] {unit}, not {x}"
            )))
        }
    };
    in_range("stand", stand, 0.0, 3600.0, "s")?;
    in_range("duration", duration, 0.0, 3600.0, "s")?;
    in_range("rate", rate, 50.0, 2000.0, "Hz")?;
    if stand + duration <= 0.0 {
        return Err(value_error(
            "stand and duration are both 0: nothing to simulate",
        ));
    }
    let push = match push {
        Some((t, f, dt)) => Some(Push {
            at: stand + in_range("push's time", t, -stand, duration, "s")?,
            force: Vector3::from(fixed::<3>("push's force", &f)?),
            duration: in_range("push's duration", dt, 0.0, 10.0, "s")?,
        }),
        None => None,
    };
    let robot = robot_or_default(robot)?;
    let r: &Robot = &robot;
    let run = py
        .detach(|| run_loop(r, gait, command, stand, duration, rate, point_mass, push))
        .map_err(value_error)?;
    let out = PyDict::new(py);
    let l = &run.log;
    out.set_item("time", array1(py, &l.time))?;
    out.set_item("base_position", rows(py, &l.base_position))?;
    out.set_item("base_orientation", rows(py, &l.base_orientation))?;
    out.set_item("base_linear_velocity", rows(py, &l.base_linear_velocity))?;
    out.set_item("base_angular_velocity", rows(py, &l.base_angular_velocity))?;
    out.set_item("joint_positions", rows(py, &l.joint_positions))?;
    out.set_item("joint_torques", rows(py, &l.joint_torques))?;
    let contacts =
        numpy::ndarray::Array2::from_shape_fn((l.contacts.len(), 4), |(i, k)| l.contacts[i][k]);
    out.set_item("contacts", numpy::IntoPyArray::into_pyarray(contacts, py))?;
    out.set_item("contact_forces", quads(py, &l.contact_forces))?;
    out.set_item("ground_forces", quads(py, &l.ground_forces))?;
    out.set_item(
        "fell",
        run.stop.as_ref().is_some_and(|s| s["rule"] != "loop_error"),
    )?;
    out.set_item(
        "stop",
        to_py(py, run.stop.as_ref().unwrap_or(&Value::Null))?,
    )?;
    out.set_item("walk_start", run.walk_start)?;
    out.set_item("peak_torque", array1(py, &run.peak_torque))?;
    out.set_item("clamped_torques", run.clamped)?;
    Ok(out)
}
