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

mod cli;
mod control;
mod jsonl;
mod session;
mod stops;

pub use cli::usage;

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::channel;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use nalgebra::Vector2;
use quadcore::control::{FallRule, JointCommand, Locomotion, LocomotionSettings, Measurement};
use quadcore::estimate::{Estimator, EstimatorParams};
use quadcore::plan::motion::VelocityCommand;
use quadcore::protocol::{
    status, timing, LinkMonitor, Message, MonitorConfig, StateMsg, StopReason,
};

use cli::parse;
use control::{controller, Request, Shared};
use jsonl::{write_log, TickLine};
use session::{estimator_input, open_session, to_msg, Session};
use stops::{describe, joint_bounds, tilt_of};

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
/// A robot whose joints all read within this of its stance (rad), level
/// within the tilt bound, is standing already and skips the stand-up.
const STANDING_JOINT_TOLERANCE: f64 = 0.3;
/// How often a stand-up in progress says where the base is (s).
const STAND_UP_REPORT_S: f64 = 0.5;

pub fn run(args: &[String]) -> Result<(), String> {
    let a = parse(args)?;
    let (robot, is_default) = load_robot(&a.walk.robot)?;
    let gait = a.walk.gait.load()?;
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
        robot_arg: &a.walk.robot,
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
    let velocity = Arc::new(Mutex::new(a.walk.v));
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
