//! `quadctl emulate`: the robot behind the serial protocol. The rapier3d
//! plant runs in real time at 1 kHz; frames from the PC go through the
//! protocol `Decoder` into the `RobotLink` safety state machine (sessions,
//! watchdog), whose actuation drives the joints; a State frame goes out
//! every 2.5 ms. With `--ptys N` the robot has N ports (a robot with two
//! serial links, or two PCs on one bus): every port feeds the one state
//! machine, States go out on every port, an answer on the port that asked.

use std::io::{BufRead, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use quadcore::control::fall::{tilt, FallRule};
use quadcore::protocol::{
    safe_state_command, timing, Actuation, CommandMsg, ErrorCode, LinkState, Message, RobotLink,
    RobotLinkConfig, StateMsg, NUM_JOINTS,
};
use quadcore::sim::{NoiseSettings, Plant, PlantSettings};
use serialport::TTYPort;

use crate::flags::{self, Range};
use crate::link::{open_port, stop_flag, Clock, Link};
use crate::robot_arg::load_robot;

/// Physics period, µs.
const STEP_US: u64 = 1000;
/// State period, µs (400 Hz).
const STATE_US: u64 = timing::STATE_PERIOD_US;
/// Behind real time by more than this: give the lost time up (counted).
const MAX_BEHIND_US: u64 = 50_000;

struct Args {
    pty: bool,
    ptys: usize,
    port: Option<String>,
    baud: u32,
    robot: String,
    noise: bool,
    duration: Option<f64>,
    corrupt: f64,
    watchdog_ms: f64,
    damping_kd: Option<f64>,
    lying: bool,
    rt: bool,
}

/// Pseudo-terminals of `--ptys`.
const PTYS: Range = Range::closed(1.0, 4.0, "ports");
/// The probability per frame that one bit of it is flipped.
const CORRUPT: Range = Range::closed(0.0, 1.0, "");
/// The safe state's damping gain, when given instead of the landing rule's.
const DAMPING_KD: Range = Range::closed(0.0, 1000.0, "N m s/rad");
/// The robot's watchdog: no Command for this long and it damps.
const WATCHDOG_MS: Range = Range::above(0.0, 10_000.0, "ms");

fn parse(args: &[String]) -> Result<Args, String> {
    let mut a = Args {
        pty: false,
        ptys: 1,
        port: None,
        baud: 2_000_000,
        robot: "default".into(),
        noise: false,
        duration: None,
        corrupt: 0.0,
        watchdog_ms: timing::WATCHDOG_TIMEOUT_US as f64 / 1000.0,
        damping_kd: None,
        lying: false,
        rt: true,
    };
    crate::flags::each("emulate", args, |f, flag| {
        match flag {
            "--pty" => a.pty = true,
            "--ptys" => {
                a.pty = true;
                a.ptys = f.whole_in(PTYS)? as usize;
            }
            "--port" => a.port = Some(f.value()?),
            "--baud" => a.baud = f.whole_in(flags::BAUD)? as u32,
            "--robot" => a.robot = f.value()?,
            "--noise" => a.noise = true,
            "--lying" => a.lying = true,
            "--no-rt" => a.rt = false,
            "--duration" => a.duration = Some(f.number_in(flags::DURATION)?),
            "--corrupt" => a.corrupt = f.number_in(CORRUPT)?,
            "--watchdog-ms" => a.watchdog_ms = f.number_in(WATCHDOG_MS)?,
            "--damping-kd" => a.damping_kd = Some(f.number_in(DAMPING_KD)?),
            _ => return Ok(false),
        }
        Ok(true)
    })?;
    if a.pty == a.port.is_some() {
        return Err(
            "emulate: give exactly one of --pty, --ptys N or --port PATH (quadctl emulate --help)"
                .into(),
        );
    }
    Ok(a)
}

pub fn usage() -> String {
    use crate::flags::line;
    format!(
        "\
quadctl emulate: the robot behind the serial protocol: the physics plant in real time at 1 kHz,
frames from the PC through the protocol decoder into the robot's safety state machine
(watchdog), a State frame out every 2.5 ms. Events go to stderr as `EVENT {{json}}`; a JSON
summary goes to stdout on exit (the duration, SIGINT/SIGTERM, or stdin closed).

USAGE:
    quadctl emulate (--pty | --ptys N | --port PATH) [--baud N] [--robot ROBOT] [--noise]
                    [--lying] [--duration S] [--corrupt P] [--watchdog-ms MS] [--damping-kd KD]
                    [--no-rt]

The safe state (Damping, EStopped) damps every joint with the gain of the landing rule (the
robot's mass and longest leg segment, docs/PROTOCOL.md section 5.5) unless --damping-kd gives one;
the summary's `landings` report how fast the body touched the ground each time it sank.

FLAGS:
{}{}{}{}{}{}{}{}{}{}{}{}
EXIT STATUS:
    0  ended (duration, signal, stdin closed); 1  a flag was refused, or the port or robot could
       not be opened
",
        line(
            "--pty",
            "open a pseudo-terminal and print `PTY <device>` on stdout first"
        ),
        line(
            "--ptys N",
            &format!("open N pseudo-terminals, in {PTYS}, printing `PTY <device>` for each: one robot, N ports")
        ),
        line("--port PATH", "or use this serial device"),
        line(
            "--baud N",
            &format!(
                "the port's speed, a whole number in {} (default 2000000)",
                flags::BAUD
            )
        ),
        line(
            "--robot ROBOT",
            "a URDF file, or `default` (the embedded ANYmal-C-class robot; the default)"
        ),
        line(
            "--noise",
            "seeded sensor noise on the encoders, gyro, accelerometer and orientation"
        ),
        line(
            "--lying",
            "start lying on the floor: the robot collapsed from its stance with the drives off"
        ),
        line(
            "--duration S",
            &format!(
                "run for this long, in {} (default: until stopped)",
                flags::DURATION
            )
        ),
        line(
            "--corrupt P",
            &format!(
                "flip one bit in an outgoing frame with this probability, in {CORRUPT} (default 0)"
            )
        ),
        line(
            "--watchdog-ms MS",
            &format!(
                "the watchdog's timeout, in {WATCHDOG_MS} (default {})",
                timing::WATCHDOG_TIMEOUT_US / 1000
            )
        ),
        line(
            "--damping-kd KD",
            &format!("the safe state's damping gain, in {DAMPING_KD} (default: the landing rule's)")
        ),
        line("--no-rt", "keep the normal scheduler (no SCHED_FIFO)"),
    )
}

/// The safe state's sinking: from the moment the drives fell back to
/// damping (a watchdog trip, a Disable, an EStop) until the body (base or a
/// leg's bone) first touches the ground.
struct Sinking {
    since: f64,
    cause: &'static str,
    max_down: f64,
    /// The base's downward speed before each of the last steps.
    recent: [f64; IMPACT_WINDOW],
}

/// Steps over which the impact speed is taken (the largest downward speed
/// in them): the step in which the body hits resolves the contact, and the
/// contact shows in the plant's contact list one step later, so the speed
/// just before the touch is reported is already the speed after the impact.
const IMPACT_WINDOW: usize = 5;

/// The torques of joint targets as a drive applies them (docs/PROTOCOL.md
/// section 3.1), the Commands' and the safe state's alike
/// ([`safe_state_command`], the rule a firmware applies too).
fn impedance_torques(s: &quadcore::sim::PlantState, c: &CommandMsg) -> [f64; NUM_JOINTS] {
    std::array::from_fn(|j| {
        let jc = &c.joints[j];
        jc.tau_ff as f64
            + jc.kp as f64 * (jc.q as f64 - s.q[7 + j])
            + jc.kd as f64 * (jc.dq as f64 - s.u[6 + j])
    })
}

fn now_wall(c: &Clock) -> f64 {
    c.now_us() as f64 * 1e-6
}

fn event(v: serde_json::Value) {
    eprintln!("EVENT {v}");
}

pub fn run(args: &[String]) -> Result<(), String> {
    let a = parse(args)?;
    let (robot, is_default) = load_robot(&a.robot)?;
    let joints = crate::robot_arg::standing_joints(&robot, is_default);
    let mut settings = PlantSettings::default();
    if a.noise {
        settings.noise = NoiseSettings::real_robot(11);
    }
    let mut plant = Plant::new(&robot, settings).map_err(|e| e.to_string())?;
    let q0 = robot.standing_configuration(&joints, 0.005);
    plant.reset(&q0, &[0.0; 18]).map_err(|e| e.to_string())?;
    if a.lying {
        lie_down(&mut plant)?;
        let s = plant.state();
        event(serde_json::json!({
            "event": "lying",
            "base_height": s.q[2],
            "tilt": tilt(&s.q),
            "joints": &s.q[7..],
        }));
    }
    // The summary's fall bound is the one rule the PC side and the page judge by.
    let standing_height = robot.standing_height(&joints);
    let fall_rule = FallRule::for_standing_height(standing_height);

    // With --pty the emulator keeps the slave end open too: the pty then
    // survives a bridge that closes it (or is killed) and can be reopened.
    let mut links = Vec::new();
    let mut _slaves: Vec<TTYPort> = Vec::new();
    if a.pty {
        for _ in 0..a.ptys {
            let (master, slave) =
                TTYPort::pair().map_err(|e| format!("cannot open a pseudo-terminal: {e}"))?;
            let name = slave
                .name()
                .ok_or("the pseudo-terminal has no device path")?;
            crate::write_stdout(&format!("PTY {name}\n"))?;
            links.push(Link::new(master));
            _slaves.push(slave);
        }
        let _ = std::io::stdout().flush();
    } else {
        links.push(Link::new(open_port(
            a.port.as_deref().unwrap_or(""),
            a.baud,
        )?));
    }
    use serialport::SerialPort;
    for (k, link) in links.iter_mut().enumerate() {
        link.set_corruption(a.corrupt, 0xC0FFEE + k as u64);
    }

    let stop = stop_flag();
    let eof = Arc::new(AtomicBool::new(false));
    {
        let eof = eof.clone();
        std::thread::spawn(move || {
            let stdin = std::io::stdin();
            for line in stdin.lock().lines() {
                if line.is_err() {
                    break;
                }
            }
            eof.store(true, Ordering::SeqCst);
        });
    }

    // A new process is a power cycle: a new boot id, so no session of an
    // earlier run is current again.
    // The safe state's gain: the landing rule for this robot, as its
    // firmware would set it.
    let mass = robot.model.total_mass();
    let segment = robot.longest_leg_segment();
    let damping_kd = match a.damping_kd {
        Some(kd) => kd as f32,
        None => timing::landing_damping(mass as f32, segment as f32, timing::MAX_LANDING_SPEED)
            .ok_or_else(|| {
                format!(
                    "emulate: no landing damping for a robot of {mass} kg with legs of {segment} m (give --damping-kd)"
                )
            })?,
    };
    event(serde_json::json!({
        "event": "safe_state",
        "mass_kg": mass,
        "longest_segment_m": segment,
        "damping_kd": damping_kd,
        "rule": a.damping_kd.is_none(),
    }));
    let mut rl = RobotLink::with_boot_id(
        RobotLinkConfig {
            watchdog_timeout_us: (a.watchdog_ms * 1000.0).round() as u64,
            damping_kd,
            ..RobotLinkConfig::default()
        },
        crate::link::random_u32(),
    );
    let mut sinking: Option<Sinking> = None;
    // The joint angles when the drives last fell back to the safe state: the
    // abduction joints are held there.
    let mut abduction_hold: Option<[f32; NUM_JOINTS]> = None;
    let mut landings: Vec<serde_json::Value> = Vec::new();
    // The emulated firmware loop on SCHED_FIFO (priority 70) when allowed.
    let realtime = a.rt && crate::link::realtime(70);
    let clock = Clock::new();
    let cpu_start = crate::link::cpu_seconds(false);
    let mut next_step = 0u64;
    let mut next_state = 0u64;
    let (mut trips, mut overruns, mut behind_us_max) = (0u64, 0u64, 0u64);
    let mut last_cmd_wall: Option<u64> = None;
    let (mut min_height, mut max_tilt) = (f64::INFINITY, 0.0f64);
    let mut diverged = false;
    // (port, answer); port None: to every port.
    let mut replies: Vec<(Option<usize>, Message)> = Vec::new();
    let (mut hellos_refused, mut enables_refused_estop) = (0u64, 0u64);
    let mut session = rl.session();
    let mut last_state = rl.state();
    let mut started: Option<u64> = None;
    // A robot started lying is below the fall bound until it has stood up
    // (its base at 80 % of its stance's height): falls count from then on.
    let mut stood_up_at: Option<f64> = (!a.lying).then_some(0.0);
    let reason = loop {
        if stop.load(Ordering::SeqCst) {
            break "signal";
        }
        if eof.load(Ordering::SeqCst) {
            break "stdin closed";
        }
        if a.duration.is_some_and(|d| now_wall(&clock) >= d) {
            break "duration";
        }
        clock.sleep_until(next_step);
        let now = clock.now_us();
        let behind = now.saturating_sub(next_step);
        behind_us_max = behind_us_max.max(behind);
        if behind > MAX_BEHIND_US {
            overruns += 1;
            next_step = now;
        }
        for (k, link) in links.iter_mut().enumerate() {
            link.poll(|r| match r {
                Ok(frame) => {
                    let is_cmd = matches!(frame.message, Message::Command(_));
                    let is_enable = frame.message == Message::Enable;
                    let reply = rl.on_frame(now, &frame);
                    if is_cmd && reply.is_none() {
                        last_cmd_wall = Some(now);
                    }
                    if is_enable && reply == Some(Message::error(ErrorCode::EStopLatched, 0)) {
                        enables_refused_estop += 1;
                    }
                    replies.extend(reply.map(|m| (Some(k), m)));
                }
                Err(e) => replies.extend(rl.on_decode_error(now, &e).map(|m| (Some(k), m))),
            });
            // Every frame carries the robot's current session, a Welcome the
            // one it grants.
            if rl.session() != session {
                session = rl.session();
                event(serde_json::json!({
                    "event": "session",
                    "session": session,
                    "port": k,
                    "state": format!("{:?}", rl.state()),
                    "wall_ms": now as f64 / 1000.0,
                }));
            }
        }
        let tick = rl.tick(now);
        replies.extend(tick.report.map(|m| (None, m)));
        for link in links.iter_mut() {
            link.set_session(rl.session());
        }
        for (port, m) in replies.drain(..) {
            if let Message::Error { code, detail } = m {
                if code == ErrorCode::SessionBusy as u16 {
                    hellos_refused += 1;
                    event(serde_json::json!({
                        "event": "hello_refused",
                        "port": port,
                        "session": rl.session(),
                        "wall_ms": now as f64 / 1000.0,
                    }));
                }
                if code == ErrorCode::WatchdogTripped as u16 {
                    trips += 1;
                    event(serde_json::json!({
                        "event": "watchdog",
                        "wall_ms": now as f64 / 1000.0,
                        "idle_ms": detail as f64 / 1000.0,
                        "since_last_command_ms":
                            last_cmd_wall.map(|t| (now - t) as f64 / 1000.0),
                        "sim_time": plant.time(),
                    }));
                }
            }
            match port {
                Some(k) => {
                    links[k].send(&m);
                }
                None => links.iter_mut().for_each(|l| {
                    l.send(&m);
                }),
            }
        }
        if rl.state() != last_state {
            // Leaving Enabled: the drives fall back to damping; the robot sinks
            // (unless its body is down already) until its body touches.
            if last_state == LinkState::Enabled && started.is_some() && !plant.body_on_ground() {
                sinking = Some(Sinking {
                    since: plant.time(),
                    cause: match (rl.state(), rl.watchdog_tripped()) {
                        (LinkState::EStopped, _) => "estop",
                        (_, true) => "watchdog",
                        _ => "disable",
                    },
                    max_down: 0.0,
                    recent: [0.0; IMPACT_WINDOW],
                });
            }
            if rl.state() == LinkState::Enabled {
                sinking = None;
            }
            abduction_hold = None;
            // A robot enabled again lying down (a new session after a fall or
            // a damped sink) has to stand up before a fall counts again.
            if rl.state() == LinkState::Enabled {
                let s = plant.state();
                if s.q[2] < 0.8 * standing_height || tilt(&s.q) > fall_rule.max_tilt {
                    stood_up_at = None;
                }
            }
            event(serde_json::json!({
                "event": "state",
                "from": format!("{last_state:?}"),
                "to": format!("{:?}", rl.state()),
                "wall_ms": now as f64 / 1000.0,
            }));
            last_state = rl.state();
        }
        // The robot is held on its stand (physics paused) until the first Enable.
        if started.is_none() && rl.state() == LinkState::Enabled {
            started = Some(now);
        }
        let s = plant.state();
        let tau: [f64; NUM_JOINTS] = match tick.actuation {
            Actuation::Off => [0.0; NUM_JOINTS],
            Actuation::Damp { kd } => {
                let hold = abduction_hold
                    .get_or_insert_with(|| std::array::from_fn(|j| s.q[7 + j] as f32));
                impedance_torques(&s, &safe_state_command(kd, hold))
            }
            Actuation::Command(c) => impedance_torques(&s, &c),
        };
        let down_before = -plant.state().u[2];
        if started.is_some() {
            let report = plant.step(&tau);
            if !report.state_finite {
                diverged = true;
                break "the plant diverged";
            }
            if let Some(sk) = sinking.as_mut() {
                sk.max_down = sk.max_down.max(down_before);
                sk.recent.rotate_left(1);
                sk.recent[IMPACT_WINDOW - 1] = down_before;
                if plant.body_on_ground() {
                    let impact = sk.recent.iter().copied().fold(0.0, f64::max);
                    let landing = serde_json::json!({
                        "cause": sk.cause,
                        "impact_speed": impact,
                        "max_sink_speed": sk.max_down,
                        "seconds": plant.time() - sk.since,
                        "link_state": format!("{:?}", rl.state()),
                    });
                    event(serde_json::json!({"event": "landing", "landing": landing}));
                    landings.push(landing);
                    sinking = None;
                }
            }
        }
        // A fall counts while the PC is in charge (Enabled); after a Disable
        // or a watchdog trip the damped robot is meant to sink down.
        if rl.state() == LinkState::Enabled {
            let s = plant.state();
            if stood_up_at.is_none()
                && s.q[2] >= 0.8 * standing_height
                && tilt(&s.q) <= fall_rule.max_tilt
            {
                stood_up_at = Some(s.time);
            }
            if stood_up_at.is_some() {
                min_height = min_height.min(s.q[2]);
                max_tilt = max_tilt.max(tilt(&s.q));
            }
        }
        next_step += STEP_US;
        if now >= next_state {
            next_state += STATE_US;
            if now > next_state + MAX_BEHIND_US {
                next_state = now + STATE_US;
            }
            let sens = plant.sensors();
            let f = |x: f64| x as f32;
            let mut st = StateMsg {
                // Robot time: the wall clock until the start, then the start
                // plus the simulated time (monotonic; it lags when the plant does).
                t_us: started.map_or(now, |t0| t0 + (plant.time() * 1e6).round() as u64),
                q: sens.joint_positions.map(f),
                dq: sens.joint_velocities.map(f),
                tau: plant.applied_torques().map(f),
                quat: sens.imu_orientation.map(f),
                gyro: sens.imu_angular_velocity.map(f),
                accel: sens.imu_linear_acceleration.map(f),
                contacts: sens
                    .foot_contacts
                    .iter()
                    .enumerate()
                    .fold(0u8, |m, (k, &c)| m | ((c as u8) << k)),
                ..StateMsg::default()
            };
            rl.fill_state(&mut st);
            for link in links.iter_mut() {
                link.send(&Message::State(st));
            }
        }
    };
    let s = plant.state();
    let mut stats = quadcore::protocol::DecoderStats::default();
    let (mut tx_frames, mut tx_dropped, mut tx_corrupted) = (0, 0, 0);
    for l in &links {
        let d = l.decoder().stats();
        stats.frames_ok += d.frames_ok;
        stats.crc_errors += d.crc_errors;
        stats.framing_errors += d.framing_errors;
        stats.version_errors += d.version_errors;
        stats.length_errors += d.length_errors;
        stats.unknown_type += d.unknown_type;
        stats.value_errors += d.value_errors;
        tx_frames += l.tx_frames;
        tx_dropped += l.tx_dropped;
        tx_corrupted += l.tx_corrupted;
    }
    // Nothing judged before the robot stood up (the height is still infinite).
    let fell = diverged
        || (min_height.is_finite() && fall_rule.judge_pose(min_height, max_tilt).is_some());
    let summary = serde_json::json!({
        "exit": reason,
        "sim_time": s.time,
        "wall_time": clock.now_us() as f64 / 1e6,
        "cpu_percent": (1000.0 * (crate::link::cpu_seconds(false) - cpu_start)
            / (clock.now_us() as f64 * 1e-6).max(1e-9))
            .round()
            / 10.0,
        "base_position": [s.q[0], s.q[1], s.q[2]],
        "min_height_enabled": min_height,
        "max_tilt_enabled": max_tilt,
        "fell": fell,
        "fall_rule": { "min_base_height": fall_rule.min_base_height, "max_tilt": fall_rule.max_tilt },
        "started_lying": a.lying,
        "stood_up_at": stood_up_at,
        "link_state": format!("{:?}", rl.state()),
        "started": started.is_some(),
        "watchdog_trips": trips,
        "damping_kd": damping_kd,
        "landings": landings,
        "impact_speed": landings
            .iter()
            .filter_map(|l| l["impact_speed"].as_f64())
            .reduce(f64::max),
        "session": rl.session(),
        "sessions_granted": rl.sessions_granted(),
        "hellos_refused": hellos_refused,
        "enables_refused_estop": enables_refused_estop,
        "rx_foreign": rl.rx_foreign(),
        "frames_ok": stats.frames_ok,
        "frames_bad": stats.errors(),
        "crc_errors": stats.crc_errors,
        "version_errors": stats.version_errors,
        "tx_frames": tx_frames,
        "tx_dropped": tx_dropped,
        "tx_corrupted": tx_corrupted,
        "overruns": overruns,
        "realtime": realtime,
        "max_behind_ms": behind_us_max as f64 / 1000.0,
    });
    crate::write_stdout(&format!("{summary}\n"))?;
    let _ = std::io::stdout().flush();
    Ok(())
}

/// Drives off, lightly damped (a drive that is switched off still brakes a
/// little), until the robot has collapsed from its stance onto the floor: it
/// lies as a robot switched on after being switched off does, on its belly
/// and legs, the legs folded or splayed as its geometry lets them. The plant
/// then starts from that pose at rest, its clock at zero.
fn lie_down(plant: &mut Plant) -> Result<(), String> {
    const DAMPING: f64 = 2.0;
    const SETTLE_S: f64 = 3.0;
    let steps = (SETTLE_S / plant.dt()).round() as usize;
    for _ in 0..steps {
        let s = plant.state();
        let tau: [f64; NUM_JOINTS] = std::array::from_fn(|j| -DAMPING * s.u[6 + j]);
        if !plant.step(&tau).state_finite {
            return Err("emulate: the plant diverged while lying down".into());
        }
    }
    let q = plant.state().q;
    plant.reset(&q, &[0.0; 18]).map_err(|e| e.to_string())
}
