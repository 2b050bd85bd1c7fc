//! `quadctl bridge`: the PC side of the robot link. A fixed-rate loop (sleep
//! to absolute deadlines) reads the States, feeds the state estimator, asks
//! the controller for a command and sends it; the `LinkMonitor` stops it.
//!
//! Timing: a re-plan (every 50 ms) takes milliseconds, more than a 2.5 ms
//! period, so it runs on a planner thread of its own: `Locomotion` is set to
//! external planning, poses each re-planning problem (`take_plan_job`) and
//! keeps tracking the current plan until the solved one comes back
//! (`accept_plan`). The controller (one whole-body QP a tick, ~0.1 ms) runs
//! on a controller thread: each tick hands it the newest measurement and
//! waits for the answer at most `BUDGET` of the period; an answer in time is
//! sent at once (fresh), otherwise the previous command is sent again (stale:
//! the torques of the last tick, as a drive holds them) and the late answer
//! goes out on the next tick. (`QUADCTL_BRIDGE_BUDGET` overrides that share,
//! e.g. 3 to always wait for the controller and let the tick run late.) The
//! tick, controller and planner threads run SCHED_FIFO when allowed (`--no-rt`
//! to keep the normal scheduler; the planner one priority lower); the summary
//! says which.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use nalgebra::{Vector2, Vector3};
use quadcore::control::{
    FallRule, JointCommand, Locomotion, LocomotionSettings, Measurement, Mode, PlanJob,
};
use quadcore::estimate::{Estimator, EstimatorInput, EstimatorParams};
use quadcore::plan::motion::{MotionPlan, VelocityCommand};
use quadcore::protocol::{
    status, timing, CommandMsg, ErrorCode, LinkMonitor, Message, MonitorConfig, ProtocolError,
    StateMsg, StopReason, NUM_JOINTS,
};

use crate::flags::{self, Range};
use crate::gait_arg::GaitArg;
use crate::link::{open_port, stats, stop_flag, Clock, Link};
use crate::robot_arg::load_robot;
use crate::stop::Stop;
use crate::telemetry::{Full, LinkHealth, Recorder, Tick};

/// Share of the period a tick waits for the controller's answer.
const BUDGET: f64 = 0.8;
/// Share of the period a tick waits for a State that is not there yet at
/// its deadline (the robot's States and the ticks run at the same rate; the
/// ticks are phase-aligned to the first State, this absorbs the jitter).
const STATE_WAIT: f64 = 0.3;

struct Args {
    port: String,
    baud: u32,
    robot: String,
    gait: GaitArg,
    rate: f64,
    v: [f64; 3],
    stand: f64,
    duration: Option<f64>,
    log: Option<String>,
    max_missed: u32,
    max_error_rate: f32,
    max_tilt: f32,
    min_height: Option<f64>,
    joint_margin: f64,
    stand_up_limit: f64,
    estop: bool,
    rt: bool,
    foxglove: Option<String>,
}

fn parse(args: &[String]) -> Result<Args, String> {
    let mut a = Args {
        port: String::new(),
        baud: 2_000_000,
        robot: "default".into(),
        gait: GaitArg::Named("trot".into()),
        rate: 400.0,
        v: [0.0; 3],
        stand: 2.0,
        duration: None,
        log: None,
        max_missed: timing::MAX_MISSED_STATES,
        max_error_rate: timing::MAX_ERROR_RATE,
        max_tilt: timing::MAX_TILT_RAD,
        min_height: None,
        joint_margin: 0.1,
        stand_up_limit: 5.0,
        estop: false,
        rt: true,
        foxglove: None,
    };
    let mut f = crate::flags::Flags::new("bridge", args);
    while let Some(flag) = f.next_flag() {
        match flag {
            "--port" => a.port = f.value()?,
            "--baud" => a.baud = f.whole_in(flags::BAUD)? as u32,
            "--robot" => a.robot = f.value()?,
            "--gait" => a.gait = GaitArg::Named(f.value()?),
            "--link" => (a.gait, a.v) = GaitArg::from_link(&f.value()?)?,
            "--rate" => a.rate = f.number_in(flags::CONTROL_RATE)?,
            "--vx" => a.v[0] = f.command_axis(0)?,
            "--vy" => a.v[1] = f.command_axis(1)?,
            "--wz" => a.v[2] = f.command_axis(2)?,
            "--stand" => a.stand = f.number_in(flags::STAND)?,
            "--duration" => a.duration = Some(f.number_in(flags::DURATION)?),
            "--log" => a.log = Some(f.value()?),
            "--max-missed" => a.max_missed = f.whole_in(MAX_MISSED)? as u32,
            "--max-error-rate" => a.max_error_rate = f.number_in(MAX_ERROR_RATE)? as f32,
            "--max-tilt" => a.max_tilt = f.number_in(MAX_TILT)? as f32,
            "--min-height" => a.min_height = Some(f.number_in(MIN_HEIGHT)?),
            "--joint-margin" => a.joint_margin = f.number_in(JOINT_MARGIN)?,
            "--stand-up-limit" => a.stand_up_limit = f.number_in(STAND_UP_LIMIT)?,
            "--estop" => a.estop = true,
            "--no-rt" => a.rt = false,
            "--foxglove" => {
                let addr = f
                    .optional_value()
                    .unwrap_or_else(|| crate::telemetry::DEFAULT_LIVE_ADDR.into());
                crate::telemetry::parse_live_addr(&addr).map_err(|e| format!("bridge: {e}"))?;
                a.foxglove = Some(addr);
            }
            other => return Err(f.unknown(other)),
        }
    }
    if a.port.is_empty() {
        return Err("bridge: --port PATH is required (quadctl bridge --help)".into());
    }
    flags::check_command("bridge", a.v)?;
    if let Some(d) = a.duration {
        flags::check_run_length("bridge", a.stand, d)?;
    }
    Ok(a)
}

/// States missed in a row before the link counts as lost (ticks).
const MAX_MISSED: Range = Range::closed(1.0, 1000.0, "ticks");
/// Share of the robot's frames rejected (CRC, framing) before stopping.
const MAX_ERROR_RATE: Range = Range::closed(0.0, 1.0, "");
/// Base tilt from vertical that stops the bridge; near a right angle the
/// robot lies on its side and no larger tilt means anything.
const MAX_TILT: Range = Range::above(0.0, 1.5, "rad");
/// Estimated base height below which the robot counts as fallen.
const MIN_HEIGHT: Range = Range::closed(0.0, 5.0, "m");
/// How far past its URDF limits a joint may read (a drive at its stop reads
/// a little beyond it).
const JOINT_MARGIN: Range = Range::closed(0.0, 1.0, "rad");
/// The stand-up from the floor must have the robot up (base above the
/// height bound and within the tilt bound) within this time from the first tick.
const STAND_UP_LIMIT: Range = Range::above(0.0, 60.0, "s");
/// A robot whose joints all read within this of its stance (rad), level
/// within the tilt bound, is standing already and skips the stand-up.
const STANDING_JOINT_TOLERANCE: f64 = 0.3;
/// How often a stand-up in progress says where the base is (s).
const STAND_UP_REPORT_S: f64 = 0.5;

pub fn usage() -> String {
    use crate::flags::line;
    format!(
        "\
quadctl bridge: the PC side of the robot link: open a session (protocol version 2: Hello,
Welcome; refused while another PC's session is live), Enable, stand, walk over a serial port, the
controller at --rate (planner and whole-body controller on threads of their own). It walks at
the command of --vx, --vy, --wz; then stdin changes it: keys on a terminal (w/s a/d q/e, space
stop, x e-stop) or JSON lines ({{\"vx\":0.3}}, {{\"estop\":true}}), each clamped to +-{} m/s
forward, +-{} m/s sideways, +-{} rad/s. Stops on link loss, bad frames, tilt, a fall, joint
limits, Ctrl-C; then sends Disable (or EStop) and prints a JSON summary whose `exit` and `stop`
say why (the rule, the value, the time).

USAGE:
    quadctl bridge --port PATH [--baud N] [--robot ROBOT] [--gait G | --link URL] [--rate HZ]
                   [--vx V] [--vy V] [--wz W] [--stand S] [--duration S]
                   [--log FILE.jsonl|FILE.mcap] [--foxglove [ADDR]]
                   [--max-missed N] [--max-error-rate R] [--max-tilt RAD] [--min-height M]
                   [--joint-margin RAD] [--stand-up-limit S] [--estop] [--no-rt]

A robot that does not report its stance (lying on the floor, legs folded or splayed) is stood
up first: its joints move from where they are to the robot's stance. The height and tilt rules
apply once it is up; --stand and --duration count from then.

FLAGS:
{}{}{}{}{}{}{}{}{}{}{}{}{}{}{}{}
EXIT STATUS:
    0  the duration ended, Ctrl-C / SIGTERM, or an e-stop asked on stdin; 1  a stop rule stopped
       it (stderr and the summary say which), the robot did not answer, or a flag was refused
",
        crate::keyboard::LIMIT[0],
        crate::keyboard::LIMIT[1],
        crate::keyboard::LIMIT[2],
        line("--port PATH", "the serial device (a UART, a USB CDC port, a pseudo-terminal); required"),
        line("--baud N", &format!("the port's speed, a whole number in {} (default 2000000)", flags::BAUD)),
        flags::robot_gait_command_help(),
        line("--rate HZ", &format!("control rate, in {} (default 400)", flags::CONTROL_RATE)),
        line("--stand S", &format!("standing time before walking, in {} (default 2)", flags::STAND)),
        line(
            "--duration S",
            &format!("walking time after the stand, in {} (default: until stopped)", flags::DURATION)
        ),
        line(
            "--log FILE",
            "FILE.jsonl: every tick as a JSON line; FILE.mcap: an MCAP file for Foxglove and the \
             mcap readers (the sim's channels on the robot's clock, and the link's health; README)"
        ),
        line(
            "--foxglove [ADDR]",
            &format!(
                "serve the MCAP log's channels live over the Foxglove WebSocket protocol on ADDR \
                 (HOST:PORT or PORT; default {})",
                crate::telemetry::DEFAULT_LIVE_ADDR
            )
        ),
        line(
            "--max-missed N",
            &format!("stop after N ticks without a State, a whole number in {MAX_MISSED} (default {})", timing::MAX_MISSED_STATES)
        ),
        line(
            "--max-error-rate R",
            &format!("stop when this share of the robot's frames is rejected, in {MAX_ERROR_RATE} (default {})", timing::MAX_ERROR_RATE)
        ),
        line("--max-tilt RAD", &format!("stop beyond this base tilt, in {MAX_TILT} (default {})", timing::MAX_TILT_RAD)),
        line(
            "--min-height M",
            &format!("stop below this estimated base height, in {MIN_HEIGHT} (default: {} of the standing height)", timing::MIN_HEIGHT_FRACTION)
        ),
        line(
            "--joint-margin RAD",
            &format!("stop when a joint reads this far past its URDF limits, in {JOINT_MARGIN} (default 0.1)")
        ),
        line(
            "--stand-up-limit S",
            &format!("stop when a stand-up from the floor is not up within S, in {STAND_UP_LIMIT} (default 5)")
        ),
        line("--estop", "send EStop instead of Disable on exit"),
        line("--no-rt", "keep the normal scheduler (no SCHED_FIFO)"),
    )
}

/// A request to the controller thread.
struct Request {
    id: u64,
    m: Measurement,
    v: VelocityCommand,
    walk: bool,
}

struct Reply {
    id: u64,
    cmd: Result<JointCommand, String>,
    /// The loop was still in its stand-up after this tick.
    standing_up: bool,
    compute_us: f64,
    replanned: bool,
    /// For the log: the controller's contact forces and references, and
    /// the plan when a new one is tracked (shared, not copied).
    forces: [[f64; 3]; 4],
    com_reference: [f64; 3],
    zmp_reference: Option<[f64; 2]>,
    plan: Option<Arc<MotionPlan>>,
}

#[derive(Default)]
struct Shared {
    request: Mutex<Option<Request>>,
    request_cv: Condvar,
    reply: Mutex<Option<Reply>>,
    reply_cv: Condvar,
    quit: AtomicBool,
}

/// The planner thread: solves the jobs the controller poses, newest first
/// (a job queued behind a newer one is stale); returns its CPU seconds.
fn planner(
    robot: quadcore::model::Quadruped,
    jobs: Receiver<PlanJob>,
    plans: Sender<PlanResult>,
    rt: bool,
) -> f64 {
    if rt {
        crate::link::realtime(58);
    }
    while let Ok(mut job) = jobs.recv() {
        while let Ok(newer) = jobs.try_recv() {
            job = newer;
        }
        let t0 = Instant::now();
        let plan = job.solve(&robot);
        let solve_us = t0.elapsed().as_secs_f64() * 1e6;
        if plans.send((job.id, plan, solve_us)).is_err() {
            break;
        }
    }
    crate::link::cpu_seconds(true)
}

type PlanResult = (
    u64,
    Result<quadcore::plan::motion::MotionPlan, quadcore::plan::motion::PlanError>,
    f64,
);

/// What the controller thread leaves behind: its CPU seconds and the planner's
/// (thread CPU seconds, solve times in us).
struct ControllerEnd {
    cpu: f64,
    planner_cpu: f64,
    solve_us: Vec<f64>,
}

/// The controller thread, with the planner thread it starts.
fn controller(
    mut loco: Locomotion,
    shared: Arc<Shared>,
    rt: bool,
    mut stand_up: bool,
) -> ControllerEnd {
    if rt {
        crate::link::realtime(59);
    }
    loco.set_external_planning(true);
    let (job_tx, job_rx) = channel::<PlanJob>();
    let (plan_tx, plan_rx) = channel::<PlanResult>();
    let planner_thread = {
        let robot = loco.robot.clone();
        std::thread::spawn(move || planner(robot, job_rx, plan_tx, rt))
    };
    let mut solve_us = Vec::with_capacity(1 << 14);
    let end = |solve_us: Vec<f64>, job_tx: Sender<PlanJob>, t: std::thread::JoinHandle<f64>| {
        drop(job_tx);
        ControllerEnd {
            cpu: crate::link::cpu_seconds(true),
            planner_cpu: t.join().unwrap_or(f64::NAN),
            solve_us,
        }
    };
    let mut walking = false;
    loop {
        let req = {
            let mut g = shared.request.lock().unwrap_or_else(|e| e.into_inner());
            loop {
                if shared.quit.load(Ordering::SeqCst) {
                    drop(g);
                    return end(solve_us, job_tx, planner_thread);
                }
                if let Some(r) = g.take() {
                    break r;
                }
                g = shared.request_cv.wait(g).unwrap_or_else(|e| e.into_inner());
            }
        };
        if stand_up {
            // From the pose of the first measurement, whatever it is.
            loco.stand_up(&req.m);
            stand_up = false;
        }
        if req.walk && !walking {
            loco.walk(&req.m);
            walking = true;
        }
        let t0 = Instant::now();
        let mut replanned = false;
        while let Ok((id, plan, us)) = plan_rx.try_recv() {
            replanned |= loco.accept_plan(id, plan);
            if solve_us.len() < solve_us.capacity() {
                solve_us.push(us);
            }
        }
        let cmd = loco.step(&req.m, &req.v).map_err(|e| e.to_string());
        let replanned = replanned || loco.last.replanned;
        let xyz = |f: &Vector3<f64>| [f.x, f.y, f.z];
        let reply = Reply {
            id: req.id,
            cmd,
            standing_up: loco.mode() == Mode::StandUp,
            compute_us: t0.elapsed().as_secs_f64() * 1e6,
            replanned,
            forces: loco.last.forces.each_ref().map(xyz),
            com_reference: xyz(&loco.last.com_reference),
            zmp_reference: loco.last.zmp_reference.map(|z| [z.x, z.y]),
            plan: if replanned { loco.shared_plan() } else { None },
        };
        *shared.reply.lock().unwrap_or_else(|e| e.into_inner()) = Some(reply);
        shared.reply_cv.notify_all();
        // Posed after the answer went out: the planner never delays a tick.
        if let Some(job) = loco.take_plan_job() {
            let _ = job_tx.send(job);
        }
    }
}

fn estimator_input(s: &StateMsg, dt: f64) -> EstimatorInput {
    let d = |x: f32| x as f64;
    EstimatorInput {
        dt,
        imu_orientation: s.quat.map(d),
        imu_angular_velocity: Vector3::from(s.gyro.map(d)),
        imu_linear_acceleration: Vector3::from(s.accel.map(d)),
        joint_positions: s.q.map(d),
        joint_velocities: s.dq.map(d),
        contacts: std::array::from_fn(|k| s.contacts >> k & 1 == 1),
    }
}

/// The bounds the monitor holds each joint to: the URDF's position limits
/// widened by `margin` (a drive at its stop reads a little past it); joints
/// without limits are not checked.
fn joint_bounds(robot: &quadcore::model::Quadruped, margin: f64) -> [(f32, f32); NUM_JOINTS] {
    std::array::from_fn(|j| match robot.model.bodies.get(j + 1) {
        Some(b) if b.limits.lower.is_finite() && b.limits.upper.is_finite() => (
            (b.limits.lower - margin) as f32,
            (b.limits.upper + margin) as f32,
        ),
        _ => (f32::NEG_INFINITY, f32::INFINITY),
    })
}

/// The base tilt from vertical (rad) of an IMU orientation (w, x, y, z), as
/// the link monitor measures it.
fn tilt_of(quat: &[f32; 4]) -> f32 {
    let [w, x, y, z] = *quat;
    let n = w * w + x * x + y * y + z * z;
    (1.0 - 2.0 * (x * x + y * y) / n).clamp(-1.0, 1.0).acos()
}

/// The monitor's stop reason, with its values and the bound it crossed, at
/// `time` (s from the first tick).
fn describe(
    r: &StopReason,
    a: &Args,
    tick_us: u64,
    joints: &[String],
    bounds: &[(f32, f32); NUM_JOINTS],
    time: f64,
) -> Stop {
    let at = format!("at {time:.3} s");
    match r {
        StopReason::StateTimeout { age_us } => {
            let ms = *age_us as f64 / 1000.0;
            let limit_ms = (a.max_missed as u64 * tick_us) as f64 / 1000.0;
            Stop::crossed(
                "state_timeout",
                ms,
                limit_ms,
                "ms",
                time,
                format!(
                    "{at}: no State from the robot for {} ticks ({ms:.1} ms; limit {} ticks): link lost",
                    age_us / tick_us,
                    a.max_missed
                ),
            )
        }
        StopReason::ErrorRate { bad, window } => Stop::crossed(
            "error_rate",
            *bad as f64 / (*window).max(1) as f64,
            a.max_error_rate as f64,
            "",
            time,
            format!(
                "{at}: CRC/frame error rate too high: {bad} of the last {window} frames from the robot rejected (limit {:.1} %)",
                a.max_error_rate * 100.0
            ),
        ),
        StopReason::JointLimit { joint, q } => {
            let j = *joint as usize;
            let (lo, hi) = bounds.get(j).copied().unwrap_or((f32::NAN, f32::NAN));
            let bound = if *q < lo { lo } else { hi };
            Stop::crossed(
                "joint_limit",
                *q as f64,
                bound as f64,
                "rad",
                time,
                format!(
                    "{at}: joint {j} ({}) at {q:.3} rad is outside its bounds [{lo:.3}, {hi:.3}] rad (URDF limits +- {:.3})",
                    joints.get(j).map(String::as_str).unwrap_or("?"),
                    a.joint_margin
                ),
            )
        }
        StopReason::Tilt { tilt_rad } => Stop::crossed(
            "tilt",
            *tilt_rad as f64,
            a.max_tilt as f64,
            "rad",
            time,
            format!(
                "{at}: base tilt {:.1} deg exceeds the bound {:.1} deg (--max-tilt)",
                tilt_rad.to_degrees(),
                a.max_tilt.to_degrees()
            ),
        ),
        StopReason::NonFiniteState => Stop::plain(
            "non_finite_state",
            time,
            format!("{at}: the robot sent a non-finite State"),
        ),
        StopReason::SessionLost { session } => Stop::plain(
            "session_lost",
            time,
            format!(
                "{at}: the robot's session is now {session:#010x}, not this bridge's: another PC took the robot over"
            ),
        ),
        StopReason::RobotStatus { status } => Stop::plain(
            "robot_status",
            time,
            format!(
                "{at}: the robot left Enabled or reports ESTOP/FAULT (status 0x{status:04x}{})",
                if status & status::WATCHDOG_TRIPPED != 0 {
                    ", its watchdog tripped"
                } else {
                    ""
                }
            ),
        ),
    }
}

/// One tick of the log, as the tick thread hands it to the log writer.
struct TickLine {
    tick: u64,
    t: f64,
    late_us: u64,
    robot_t: f64,
    fresh_state: bool,
    fresh_command: bool,
    standing_up: bool,
    walk: bool,
    vcmd: [f64; 3],
    q: [f64; 19],
    v: [f64; 3],
    status: u16,
    contacts: u8,
    rtt_us: Option<f64>,
}

/// The log writer thread: one JSON object a line, flushed per line.
fn write_log(file: std::fs::File, lines: Receiver<TickLine>) {
    let mut w = std::io::BufWriter::new(file);
    for l in lines {
        let line = serde_json::json!({
            "tick": l.tick,
            "t": l.t,
            "late_us": l.late_us,
            "robot_t": l.robot_t,
            "fresh_state": l.fresh_state,
            "fresh_command": l.fresh_command,
            "mode": if l.standing_up { "stand_up" } else if l.walk { "walk" } else { "stand" },
            "vcmd": l.vcmd,
            "p": [l.q[0], l.q[1], l.q[2]],
            "quat": [l.q[3], l.q[4], l.q[5], l.q[6]],
            "v": l.v,
            "joints": &l.q[7..7 + NUM_JOINTS],
            "status": l.status,
            "contacts": l.contacts,
            "rtt_us": l.rtt_us,
        });
        if writeln!(w, "{line}").and_then(|_| w.flush()).is_err() {
            eprintln!("bridge: the log cannot be written; logging stops");
            break;
        }
    }
}

fn to_msg(c: &JointCommand) -> CommandMsg {
    let f = |x: f64| x as f32;
    CommandMsg {
        joints: std::array::from_fn(|j| quadcore::protocol::JointCommand {
            q: f(c.q[j]),
            dq: f(c.qd[j]),
            tau_ff: f(c.tau[j]),
            kp: f(c.kp[j]).max(0.0),
            kd: f(c.kd[j]).max(0.0),
        }),
    }
}

/// The end of a successful handshake: the session the robot granted, the
/// newest State (Enabled in it) and when it arrived (the phase of the
/// robot's States).
struct Session {
    id: u32,
    last: StateMsg,
    last_at: u64,
}

/// Connecting, the session handshake and Enabling (docs/PROTOCOL.md section
/// 6): waits for the robot's first State, sends Hello until a Welcome with
/// its nonce comes, then Enable until a State of the session shows ENABLED;
/// both repeated every `HANDSHAKE_REPEAT_US`, given up `HANDSHAKE_LIMIT_US`
/// after the first Hello. No Command goes out before. Err: why, and
/// whether a session had been granted.
fn open_session(
    link: &mut Link,
    clock: &Clock,
    [stop, estop_request]: [&AtomicBool; 2],
    port: &str,
) -> Result<Session, (Stop, bool)> {
    let t0 = clock.now_us();
    let secs = |now: u64| now.saturating_sub(t0) as f64 * 1e-6;
    let nonce = crate::link::random_u32();
    let limit_s = timing::HANDSHAKE_LIMIT_US as f64 * 1e-6;
    let mut last: Option<(StateMsg, u64)> = None;
    let mut version: Option<u8> = None;
    let mut session: Option<u32> = None;
    let mut hello_at: Option<u64> = None;
    let mut next_send = 0u64;
    let (mut busy, mut estop, mut enabled) = (false, false, false);
    let mut fault: Option<u32> = None;
    loop {
        let now = clock.now_us();
        let mut welcomed: Option<u32> = None;
        link.poll(|r| match r {
            Ok(f) => match f.message {
                Message::State(s) => {
                    last = Some((s, now));
                    enabled |= session == Some(f.session) && s.status & status::ENABLED != 0;
                }
                Message::Welcome { nonce: n } if n == nonce && session.is_none() => {
                    welcomed = Some(f.session);
                }
                Message::Error { code, detail } => {
                    let ours = session.is_some();
                    match ErrorCode::from_u16(code) {
                        Some(ErrorCode::SessionBusy) if detail == nonce => busy = true,
                        Some(ErrorCode::EStopLatched) if ours => estop = true,
                        Some(ErrorCode::FaultActive) if ours => fault = Some(detail),
                        _ => {}
                    }
                }
                _ => {}
            },
            Err(ProtocolError::Version { got }) => version = Some(got),
            Err(_) => {}
        });
        if let Some(id) = welcomed {
            session = Some(id);
            link.set_session(id);
            eprintln!("bridge: session {id:#010x} opened; enabling");
            link.send(&Message::Enable);
            next_send = now + timing::HANDSHAKE_REPEAT_US;
        }
        let granted = session.is_some();
        let at = format!("at {:.3} s", secs(now));
        if estop {
            let message = format!(
                "{at}: the robot refused the Enable: its e-stop is latched (an EStop since it was powered up); it stays stopped until it is power-cycled"
            );
            return Err((Stop::plain("estop_latched", secs(now), message), granted));
        }
        if let Some(code) = fault {
            let message =
                format!("{at}: the robot refused the Enable: fault {code:#06x} is active");
            return Err((Stop::plain("fault_active", secs(now), message), granted));
        }
        if let (true, Some(id), Some((s, at))) = (enabled, session, last) {
            return Ok(Session {
                id,
                last: s,
                last_at: at,
            });
        }
        if last.is_none() && now.saturating_sub(t0) >= timing::FIRST_STATE_TIMEOUT_US {
            let message = match version {
                Some(v) => format!(
                    "the robot on '{port}' speaks protocol version {v}; this bridge speaks version {} (update the robot's firmware)",
                    quadcore::protocol::PROTOCOL_VERSION
                ),
                None => format!(
                    "no State from the robot on '{port}' within {} s",
                    timing::FIRST_STATE_TIMEOUT_US / 1_000_000
                ),
            };
            let rule = if version.is_some() {
                "version"
            } else {
                "no_state"
            };
            return Err((Stop::plain(rule, secs(now), message), false));
        }
        if hello_at.is_some_and(|h| now.saturating_sub(h) >= timing::HANDSHAKE_LIMIT_US) {
            let (rule, message) = match session {
                Some(id) => (
                    "not_enabled",
                    format!("{at}: the robot did not become Enabled in session {id:#010x} within {limit_s:.1} s"),
                ),
                None if busy => (
                    "session_refused",
                    format!(
                        "{at}: the robot refused a session for {limit_s:.1} s (SessionBusy): another PC's session is live (the robot is Enabled and fed); stop that PC, or wait until its watchdog trips"
                    ),
                ),
                None => (
                    "no_welcome",
                    format!("{at}: the robot did not answer the Hello within {limit_s:.1} s"),
                ),
            };
            return Err((Stop::plain(rule, secs(now), message), granted));
        }
        if estop_request.load(Ordering::SeqCst) {
            // Obeyed from any session or none: sent whether or not we hold one.
            for _ in 0..timing::STOP_REPEATS {
                link.send(&Message::EStop);
            }
            let message =
                format!("{at}: e-stop requested before the robot was Enabled; sent EStop");
            return Err((Stop::plain("estop_requested", secs(now), message), granted));
        }
        if stop.load(Ordering::SeqCst) {
            let message = "interrupted before the robot was Enabled".to_string();
            return Err((Stop::plain("interrupted", secs(now), message), granted));
        }
        if last.is_some() && now >= next_send {
            if granted {
                link.send(&Message::Enable);
            } else {
                link.send(&Message::Hello { nonce });
                hello_at.get_or_insert(now);
            }
            next_send = now + timing::HANDSHAKE_REPEAT_US;
        }
        std::thread::sleep(Duration::from_micros(100));
    }
}

pub fn run(args: &[String]) -> Result<(), String> {
    let a = parse(args)?;
    let (robot, is_default) = load_robot(&a.robot)?;
    let gait = a.gait.load()?;
    let joints = crate::robot_arg::standing_joints(&robot, is_default);
    let settings = LocomotionSettings::for_robot(&robot, &joints);
    let mut estimator = Estimator::new(&robot, EstimatorParams::default());
    let bounds = joint_bounds(&robot, a.joint_margin);
    // The robot's fall rule (as the page and `quadctl sim` judge) unless given.
    let min_height = a
        .min_height
        .unwrap_or_else(|| FallRule::for_robot(&robot, &joints).min_base_height);
    let joint_names = robot.joint_names();
    // Started before this thread takes its real-time priority, which the
    // writer's and the server's threads would inherit.
    let mut recorder = crate::telemetry::start_requested(crate::telemetry::Request {
        command: "bridge",
        args,
        clock: "robot",
        log: a.log.as_ref(),
        live: a.foxglove.as_ref(),
        full: Full::Drop,
        robot: &robot,
        robot_arg: &a.robot,
        link: true,
    })?;
    let loco = Locomotion::new(robot, gait, settings);
    let port = open_port(&a.port, a.baud)?;
    let mut link = Link::new(port);
    // The log is written by a thread of its own: a write that blocks (a busy
    // disk) never delays a tick; every line is flushed as it is written.
    let (log, log_writer) = match a.log.as_ref().filter(|p| !crate::telemetry::is_mcap(p)) {
        Some(path) => {
            let file = std::fs::File::create(path)
                .map_err(|e| format!("cannot create log '{path}': {e}"))?;
            let (tx, rx) = channel::<TickLine>();
            (
                Some(tx),
                Some(std::thread::spawn(move || write_log(file, rx))),
            )
        }
        None => (None, None),
    };
    let stop = stop_flag();

    // Velocity commands from stdin: keys on a terminal, JSON lines otherwise.
    let velocity = Arc::new(Mutex::new(a.v));
    let estop_request = Arc::new(AtomicBool::new(false));
    let terminal = crate::keyboard::TerminalGuard::cbreak();
    if terminal.is_terminal() {
        eprintln!(
            "bridge: keys: w/s forward/back, a/d left/right, q/e turn, space stop, x e-stop, Ctrl-C exit"
        );
    }
    crate::keyboard::spawn_reader(
        velocity.clone(),
        estop_request.clone(),
        terminal.is_terminal(),
    );

    // Real-time scheduling for the tick (priority 60) and the controller
    // thread (59, set there), when the process may.
    let realtime = a.rt && crate::link::realtime(60);
    let clock = Clock::new();
    let tick_us = (1e6 / a.rate).round() as u64;
    let budget = std::env::var("QUADCTL_BRIDGE_BUDGET")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .unwrap_or(BUDGET);

    // Connecting, the session handshake, Enabling (sections 6 of the
    // protocol): the loop starts once the robot is Enabled in our session.
    let Session {
        id: session,
        last: first,
        last_at: first_at,
    } = match open_session(&mut link, &clock, [&stop, &estop_request], &a.port) {
        Ok(s) => s,
        Err((stop, granted)) => {
            // A session granted but not enabled: disable it (nothing moves, the
            // robot ends in Disabled). Without one there is nothing to disable;
            // an e-stop went out already.
            let estop = stop.rule == "estop_requested";
            let sent = if estop {
                "EStop"
            } else if granted {
                for _ in 0..timing::STOP_REPEATS {
                    link.send(&Message::Disable);
                }
                "Disable"
            } else {
                "nothing"
            };
            let summary = serde_json::json!({
                "exit": stop.message,
                "ok": false,
                "stop": stop.json(),
                "session": null,
                "sent_on_exit": sent,
                "ticks": 0,
            });
            crate::write_stdout(&format!("{summary}\n"))?;
            return Err(format!("bridge: stopped: {}", stop.message));
        }
    };
    estimator
        .reset_on_ground(&estimator_input(&first, 0.0))
        .map_err(|e| format!("bridge: cannot start the estimator: {e}"))?;
    // Standing already (a robot put on its feet, a restarted PC): the fall
    // rules hold from the first tick. Otherwise the robot is stood up first
    // and the rules wait for it: lying on the floor it is below every bound.
    let standing = tilt_of(&first.quat) <= a.max_tilt
        && first
            .q
            .iter()
            .zip(&joints)
            .all(|(q, s)| (*q as f64 - s).abs() <= STANDING_JOINT_TOLERANCE);

    let shared = Arc::new(Shared::default());
    let worker = {
        let shared = shared.clone();
        std::thread::spawn(move || controller(loco, shared, realtime, !standing))
    };

    let mut monitor = LinkMonitor::new(
        MonitorConfig {
            tick_us,
            max_missed_ticks: a.max_missed,
            max_error_rate: a.max_error_rate,
            // Tilt is judged here, after the stand-up (the monitor's latch
            // would stop a robot lying on its side before it is up).
            max_tilt_rad: f32::INFINITY,
            joint_limits: bounds,
            ..MonitorConfig::default()
        },
        clock.now_us(),
    );
    monitor.set_session(session);
    let mut last = first;
    let mut last_t_us = first.t_us;
    let measurement_of = |s: &StateMsg, est: &Estimator| {
        let jq = s.q.map(|x| x as f64);
        let jd = s.dq.map(|x| x as f64);
        Measurement {
            time: s.t_us as f64 * 1e-6,
            q: est.q(&jq),
            u: est.u(&jd),
            contacts: std::array::from_fn(|k| s.contacts >> k & 1 == 1),
        }
    };
    let mut m = measurement_of(&first, &estimator);
    // The tick at which the robot counted as up (the stand and the walk
    // count from it); None while it stands up.
    let mut up_tick: Option<u64> = standing.then_some(0);
    let mut loop_standing_up = !standing;
    let stand_up_from = m.q[2];
    let mut stood_up_after: Option<f64> = standing.then_some(0.0);
    let mut next_report = 0.0;

    // Ticks start one period after the newest State arrived: each tick then
    // finds a State just received (the smallest measurement age).
    let start = first_at + tick_us;
    let stand_ticks = (a.stand * a.rate).round() as u64;
    let run_ticks = a
        .duration
        .map(|d| stand_ticks + (d * a.rate).round() as u64);
    let mut current: Option<JointCommand> = None;
    // The controller's last forces and references, for the log.
    let mut control_forces = [[0.0; 3]; 4];
    let mut com_reference = [0.0; 3];
    let mut zmp_reference: Option<[f64; 2]> = None;
    // Room for the samples of the whole run up front (none grows in the loop
    // for runs up to ten minutes at 400 Hz).
    let capacity = run_ticks
        .map_or(240_000, |n| n + 4 * a.rate as u64)
        .min(1 << 20) as usize;
    let sample_buffer = || Vec::<f64>::with_capacity(capacity);
    let (mut lateness, mut periods, mut rtts, mut computes) = (
        sample_buffer(),
        sample_buffer(),
        sample_buffer(),
        sample_buffer(),
    );
    let cpu_start = (
        crate::link::cpu_seconds(false),
        crate::link::cpu_seconds(true),
    );
    let (mut stale, mut states, mut late_ticks, mut replans) = (0u64, 0u64, 0u64, 0u64);
    // When each Command went out, by seq: the robot echoes the seq of the
    // last one it applied, which gives the round trip.
    let mut sent_at = [(0u16, u64::MAX); 256];
    let mut last_echo: Option<u16> = None;
    let mut prev_wake: Option<u64> = None;
    let mut tick: u64 = 0;
    let mut outcome: Result<&str, Stop> = Ok("duration");
    let since_start = |now: u64| now.saturating_sub(start) as f64 * 1e-6;
    loop {
        if up_tick.zip(run_ticks).is_some_and(|(u, n)| tick >= u + n) {
            break;
        }
        if stop.load(Ordering::SeqCst) {
            outcome = Ok("interrupted (Ctrl-C / SIGTERM)");
            break;
        }
        if estop_request.load(Ordering::SeqCst) {
            outcome = Ok("e-stop requested (key x or {\"estop\": true} on stdin)");
            break;
        }
        let deadline = start + tick * tick_us;
        clock.sleep_until(deadline);
        let now = clock.now_us();
        let late = now.saturating_sub(deadline);
        lateness.push(late as f64);
        if late > tick_us / 2 {
            late_ticks += 1;
        }
        if let Some(p) = prev_wake {
            periods.push((now - p) as f64);
        }
        prev_wake = Some(now);

        let mut fresh_state = false;
        let mut rtt: Option<f64> = None;
        loop {
            let t = clock.now_us();
            link.poll(|r| match r {
                Ok(f) => {
                    monitor.on_frame(t, &f);
                    match f.message {
                        Message::State(s) if s.t_us > last_t_us => {
                            let dt = (s.t_us - last_t_us) as f64 * 1e-6;
                            let _ = estimator.update(&estimator_input(&s, dt));
                            last_t_us = s.t_us;
                            last = s;
                            states += 1;
                            fresh_state = true;
                            if s.status & status::COMMAND_ACTIVE != 0
                                && last_echo != Some(s.last_cmd_seq)
                            {
                                last_echo = Some(s.last_cmd_seq);
                                let (seq, at) = sent_at[s.last_cmd_seq as usize % 256];
                                if seq == s.last_cmd_seq && at <= t {
                                    rtt = Some((t - at) as f64);
                                }
                            }
                        }
                        Message::Error { code, detail } => {
                            eprintln!("bridge: robot reports error code {code} (detail {detail})");
                        }
                        _ => {}
                    }
                }
                Err(e) => monitor.on_decode_error(&e),
            });
            if fresh_state || clock.now_us() >= deadline + (tick_us as f64 * STATE_WAIT) as u64 {
                break;
            }
            std::thread::sleep(Duration::from_micros(50));
        }
        if let Some(r) = rtt {
            rtts.push(r);
        }
        if let Some(reason) = monitor.poll(clock.now_us()) {
            let time = since_start(clock.now_us());
            outcome = Err(describe(&reason, &a, tick_us, &joint_names, &bounds, time));
            break;
        }
        if fresh_state {
            m = measurement_of(&last, &estimator);
            let tilt = tilt_of(&last.quat);
            let time = since_start(now);
            if up_tick.is_none() {
                let is_up = m.q[2] >= min_height && tilt <= a.max_tilt;
                if !loop_standing_up && is_up {
                    up_tick = Some(tick);
                    stood_up_after = Some(time);
                    eprintln!(
                        "bridge: stood up in {time:.2} s: base at {:.2} m, tilt {:.1} deg",
                        m.q[2],
                        tilt.to_degrees()
                    );
                } else if time > a.stand_up_limit {
                    let why = if tilt > a.max_tilt {
                        format!(
                            "base tilt {:.1} deg beyond the bound {:.1} deg (--max-tilt)",
                            tilt.to_degrees(),
                            a.max_tilt.to_degrees()
                        )
                    } else {
                        format!(
                            "base at {:.3} m, below the bound {min_height:.3} m (--min-height)",
                            m.q[2]
                        )
                    };
                    outcome = Err(Stop::crossed(
                        "stand_up_timeout",
                        time,
                        a.stand_up_limit,
                        "s",
                        time,
                        format!(
                            "at {time:.3} s: the robot did not stand up within {:.1} s (--stand-up-limit): {why}",
                            a.stand_up_limit
                        ),
                    ));
                    break;
                } else if time >= next_report {
                    eprintln!(
                        "bridge: standing up from the floor: base at {:.2} m",
                        m.q[2]
                    );
                    next_report += STAND_UP_REPORT_S;
                }
            } else if tilt > a.max_tilt {
                let reason = StopReason::Tilt { tilt_rad: tilt };
                outcome = Err(describe(&reason, &a, tick_us, &joint_names, &bounds, time));
                break;
            }
            // A fall the tilt bound misses (the legs folding): the estimated base
            // height, once the robot has stood up under command.
            if up_tick.is_some() && m.q[2] < min_height {
                let time = since_start(now);
                outcome = Err(Stop::crossed(
                    "base_height",
                    m.q[2],
                    min_height,
                    "m",
                    time,
                    format!(
                        "at {time:.3} s: the estimated base height {:.3} m is below the bound {min_height:.3} m: the robot fell (--min-height)",
                        m.q[2]
                    ),
                ));
                break;
            }
        }
        let walk = up_tick.is_some_and(|u| tick >= u + stand_ticks);
        let v = if walk {
            *velocity.lock().unwrap_or_else(|e| e.into_inner())
        } else {
            [0.0; 3]
        };
        let vcmd = VelocityCommand {
            v: Vector2::new(v[0], v[1]),
            omega_z: v[2],
        };
        {
            let mut g = shared.request.lock().unwrap_or_else(|e| e.into_inner());
            *g = Some(Request {
                id: tick,
                m,
                v: vcmd,
                walk,
            });
            shared.request_cv.notify_one();
        }
        // Wait for the answer to this tick, at most BUDGET of the period.
        let wait_until = deadline + (tick_us as f64 * budget) as u64;
        let reply = {
            let mut g = shared.reply.lock().unwrap_or_else(|e| e.into_inner());
            loop {
                if g.as_ref().is_some_and(|r| r.id == tick) {
                    break g.take();
                }
                let n = clock.now_us();
                if n >= wait_until {
                    break g.take();
                }
                g = shared
                    .reply_cv
                    .wait_timeout(g, Duration::from_micros(wait_until - n))
                    .unwrap_or_else(|e| e.into_inner())
                    .0;
            }
        };
        let mut fresh = false;
        if let Some(r) = reply {
            computes.push(r.compute_us);
            control_forces = r.forces;
            com_reference = r.com_reference;
            zmp_reference = r.zmp_reference;
            if let (Some(rec), Some(plan)) = (recorder.as_mut(), r.plan) {
                rec.plan(last.t_us.saturating_mul(1000), plan);
            }
            replans += r.replanned as u64;
            fresh = r.id == tick;
            loop_standing_up = r.standing_up;
            match r.cmd {
                Ok(c) => current = Some(c),
                Err(e) => {
                    let time = since_start(clock.now_us());
                    let message = format!("at {time:.3} s: the controller failed: {e}");
                    outcome = Err(Stop::plain("controller_error", time, message));
                    break;
                }
            }
        }
        if !fresh {
            stale += 1;
        }
        if let Some(c) = &current {
            let seq = link.next_seq();
            sent_at[seq as usize % 256] = (seq, clock.now_us());
            link.send(&Message::Command(to_msg(c)));
        }
        if let Some(rec) = recorder.as_mut() {
            let d = link.decoder().stats();
            let f = |x: f32| x as f64;
            rec.tick(&Tick {
                time_ns: last.t_us.saturating_mul(1000),
                publish_ns: clock.now_us().saturating_mul(1000),
                q: m.q,
                u: m.u,
                tau: last.tau.map(f),
                contacts: m.contacts,
                measured_forces: None,
                planned_forces: control_forces,
                command: v,
                mode: if up_tick.is_none() {
                    "stand_up"
                } else if walk {
                    "walk"
                } else {
                    "stand"
                },
                com_reference,
                zmp_reference,
                state_source: "estimator",
                link: Some(LinkHealth {
                    tick,
                    late_us: late,
                    round_trip_us: rtt,
                    fresh_state,
                    fresh_command: fresh,
                    stale_commands: stale,
                    frames_ok: d.frames_ok as u64,
                    frames_bad: d.errors() as u64,
                    crc_errors: d.crc_errors as u64,
                    status: last.status,
                    log_dropped: rec.dropped(),
                }),
            });
        }
        if let Some(w) = &log {
            let _ = w.send(TickLine {
                tick,
                t: now as f64 * 1e-6,
                late_us: late,
                robot_t: last.t_us as f64 * 1e-6,
                fresh_state,
                fresh_command: fresh,
                standing_up: up_tick.is_none(),
                walk,
                vcmd: v,
                q: m.q,
                v: [m.u[0], m.u[1], m.u[2]],
                status: last.status,
                contacts: last.contacts,
                rtt_us: rtt,
            });
        }
        tick += 1;
    }
    // Stop commanding: Disable (the robot damps, then switches off) or EStop.
    let final_msg = if a.estop || estop_request.load(Ordering::SeqCst) {
        Message::EStop
    } else {
        Message::Disable
    };
    for _ in 0..timing::STOP_REPEATS {
        link.send(&final_msg);
        std::thread::sleep(Duration::from_millis(2));
    }
    shared.quit.store(true, Ordering::SeqCst);
    shared.request_cv.notify_all();
    drop(log);
    if let Some(w) = log_writer {
        let _ = w.join();
    }
    let log_summary = recorder.take().map(Recorder::finish);
    let wall = (clock.now_us() - start) as f64 * 1e-6;
    let tick_cpu = crate::link::cpu_seconds(true) - cpu_start.1;
    let ended = worker.join().ok();
    let controller_cpu = ended.as_ref().map_or(f64::NAN, |e| e.cpu);
    let planner_cpu = ended.as_ref().map_or(f64::NAN, |e| e.planner_cpu);
    let mut solves = ended.map(|e| e.solve_us).unwrap_or_default();
    let process_cpu = crate::link::cpu_seconds(false) - cpu_start.0;
    let percent = |s: f64| (100.0 * s / wall.max(1e-9) * 10.0).round() / 10.0;
    let dstats = *link.decoder().stats();
    let mut summary = serde_json::json!({
        "exit": match &outcome { Ok(r) => r.to_string(), Err(s) => s.message.clone() },
        "ok": outcome.is_ok(),
        "stop": outcome.as_ref().err().map(Stop::json),
        "sent_on_exit": if final_msg == Message::EStop { "EStop" } else { "Disable" },
        "fall_rule": { "min_base_height": min_height, "max_tilt": a.max_tilt as f64 },
        "session": session,
        "stand_up": {
            "ran": !standing,
            "from_height": stand_up_from,
            "seconds": stood_up_after,
        },
        "rate_hz": a.rate,
        "realtime": realtime,
        "ticks": tick,
        "wall_time": wall,
        "cpu_percent": {
            "process": percent(process_cpu),
            "tick_thread": percent(tick_cpu),
            "controller_thread": percent(controller_cpu),
            "planner_thread": percent(planner_cpu),
        },
        "plan_solve_us": stats(&mut solves),
        "late_ticks": late_ticks,
        "stale_commands": stale,
        "replans": replans,
        "lateness_us": stats(&mut lateness),
        "period_us": stats(&mut periods),
        "round_trip_us": stats(&mut rtts),
        "controller_us": stats(&mut computes),
        "states": states,
        "frames_ok": dstats.frames_ok,
        "frames_bad": dstats.errors(),
        "crc_errors": dstats.crc_errors,
        "robot_rx_crc_errors": last.rx_crc_errors,
        "estimated_position": [m.q[0], m.q[1], m.q[2]],
        "tx_frames": link.tx_frames,
        "tx_dropped": link.tx_dropped,
    });
    let log_error = match log_summary {
        Some(Ok(l)) => {
            summary["log"] = l;
            None
        }
        Some(Err(e)) => Some(e),
        None => None,
    };
    crate::write_stdout(&format!("{summary}\n"))?;
    let _ = std::io::stdout().flush();
    drop(terminal);
    if let Some(e) = log_error {
        return Err(format!("bridge: {e}"));
    }
    match outcome {
        Ok(_) => Ok(()),
        Err(stop) => Err(format!(
            "bridge: stopped: {}; sent {}",
            stop.message,
            if final_msg == Message::EStop {
                "EStop"
            } else {
                "Disable"
            }
        )),
    }
}
