//! `quadctl bridge`'s flags, their ranges and its help.

use quadcore::protocol::timing;

use crate::flags::{self, Range, Walk};

pub struct Args {
    pub port: String,
    pub baud: u32,
    pub walk: Walk,
    pub rate: f64,
    pub stand: f64,
    pub duration: Option<f64>,
    pub log: Option<String>,
    pub max_missed: u32,
    pub max_error_rate: f32,
    pub max_tilt: f32,
    pub min_height: Option<f64>,
    pub joint_margin: f64,
    pub stand_up_limit: f64,
    pub estop: bool,
    pub rt: bool,
    pub foxglove: Option<String>,
}

pub fn parse(args: &[String]) -> Result<Args, String> {
    let mut a = Args {
        port: String::new(),
        baud: 2_000_000,
        walk: Walk::default(),
        rate: 400.0,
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
    crate::flags::each("bridge", args, |f, flag| {
        match flag {
            "--port" => a.port = f.value()?,
            "--baud" => a.baud = f.whole_in(flags::BAUD)? as u32,
            "--rate" => a.rate = f.number_in(flags::CONTROL_RATE)?,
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
            "--foxglove" => a.foxglove = Some(f.live_addr()?),
            _ => return f.walk_flag(flag, &mut a.walk),
        }
        Ok(true)
    })?;
    if a.port.is_empty() {
        return Err("bridge: --port PATH is required (quadctl bridge --help)".into());
    }
    flags::check_command("bridge", a.walk.v)?;
    if let Some(d) = a.duration {
        flags::check_run_length("bridge", a.stand, d)?;
    }
    Ok(a)
}

/// States missed in a row before the link counts as lost (ticks).
pub const MAX_MISSED: Range = Range::closed(1.0, 1000.0, "ticks");
/// Share of the robot's frames rejected (CRC, framing) before stopping.
pub const MAX_ERROR_RATE: Range = Range::closed(0.0, 1.0, "");
/// Base tilt from vertical that stops the bridge; near a right angle the
/// robot lies on its side and no larger tilt means anything.
pub const MAX_TILT: Range = Range::above(0.0, 1.5, "rad");
/// Estimated base height below which the robot counts as fallen.
pub const MIN_HEIGHT: Range = Range::closed(0.0, 5.0, "m");
/// How far past its URDF limits a joint may read (a drive at its stop reads
/// a little beyond it).
pub const JOINT_MARGIN: Range = Range::closed(0.0, 1.0, "rad");
/// The stand-up from the floor must have the robot up (base above the
/// height bound and within the tilt bound) within this time from the first tick.
pub const STAND_UP_LIMIT: Range = Range::above(0.0, 60.0, "s");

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
        flags::live_help(),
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
