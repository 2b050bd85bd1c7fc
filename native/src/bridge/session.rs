//! The link's side of the bridge: the session handshake and Enabling, and
//! the conversions of the robot's States and the controller's commands.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use nalgebra::Vector3;
use quadcore::control::JointCommand;
use quadcore::estimate::EstimatorInput;
use quadcore::protocol::{status, timing, CommandMsg, ErrorCode, Message, ProtocolError, StateMsg};

use crate::link::{Clock, Link};
use crate::stop::Stop;

/// The end of a successful handshake: the session the robot granted, the
/// newest State (Enabled in it) and when it arrived (the phase of the
/// robot's States).
pub struct Session {
    pub id: u32,
    pub last: StateMsg,
    pub last_at: u64,
}

/// Connecting, the session handshake and Enabling (docs/PROTOCOL.md section
/// 6): waits for the robot's first State, sends Hello until a Welcome with
/// its nonce comes, then Enable until a State of the session shows ENABLED;
/// both repeated every `HANDSHAKE_REPEAT_US`, given up `HANDSHAKE_LIMIT_US`
/// after the first Hello. No Command goes out before. Err: why, and
/// whether a session had been granted.
pub fn open_session(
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

pub fn estimator_input(s: &StateMsg, dt: f64) -> EstimatorInput {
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

pub fn to_msg(c: &JointCommand) -> CommandMsg {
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
