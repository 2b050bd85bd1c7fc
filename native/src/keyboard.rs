//! Velocity commands for `quadctl bridge` from its standard input: keys when
//! stdin is a terminal, JSON lines otherwise (and after `{` on a terminal).
//!
//! Keys (one press = one step): `w`/`s` forward/backward, `a`/`d` left/right,
//! `q`/`e` turn left/right, space: stop (all zero), `x`: e-stop. The terminal
//! is put in cbreak mode (no line buffering, no echo; Ctrl-C still raises
//! SIGINT, so the bridge's safe exit runs) and restored when the reader is
//! dropped.

use std::io::Read;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// One key press changes the command by this much (m/s, rad/s).
pub const STEP: [f64; 3] = [0.1, 0.1, 0.1];
/// Keys never command more than this (m/s, m/s, rad/s): the loop's limits;
/// JSON lines are clamped to the same bounds.
pub const LIMIT: [f64; 3] = quadcore::control::CommandLimits::DEFAULT.as_array();

/// What the input asked for.
#[derive(Clone, Debug, PartialEq)]
pub enum Input {
    /// The command changed to these values.
    Velocity([f64; 3]),
    EStop,
    /// A JSON line that could not be read (the command is unchanged).
    Bad(String),
    None,
}

/// The effect of one key on the command `v`.
pub fn key(v: &mut [f64; 3], k: u8) -> Input {
    let (axis, sign) = match k.to_ascii_lowercase() {
        b'w' => (0, 1.0),
        b's' => (0, -1.0),
        b'a' => (1, 1.0),
        b'd' => (1, -1.0),
        b'q' => (2, 1.0),
        b'e' => (2, -1.0),
        b' ' => {
            *v = [0.0; 3];
            return Input::Velocity(*v);
        }
        b'x' => return Input::EStop,
        _ => return Input::None,
    };
    // Rounded to the step so repeated presses land on round values.
    let per_unit = (1.0 / STEP[axis]).round();
    let x = ((v[axis] + sign * STEP[axis]) * per_unit).round() / per_unit;
    v[axis] = x.clamp(-LIMIT[axis], LIMIT[axis]);
    Input::Velocity(*v)
}

/// The effect of one JSON line (`{"vx":..,"vy":..,"wz":..,"estop":true}`,
/// every field optional) on the command `v`.
pub fn json_line(v: &mut [f64; 3], line: &str) -> Input {
    if line.trim().is_empty() {
        return Input::None;
    }
    let Ok(j) = serde_json::from_str::<serde_json::Value>(line) else {
        return Input::Bad(line.to_string());
    };
    if j["estop"].as_bool() == Some(true) {
        return Input::EStop;
    }
    if !j.is_object() {
        return Input::Bad(line.to_string());
    }
    for (k, name) in ["vx", "vy", "wz"].iter().enumerate() {
        if let Some(x) = j[*name].as_f64().filter(|x| x.is_finite()) {
            v[k] = x.clamp(-LIMIT[k], LIMIT[k]);
        }
    }
    Input::Velocity(*v)
}

/// Restores the terminal's settings when dropped.
pub struct TerminalGuard {
    saved: Option<libc::termios>,
}

impl TerminalGuard {
    /// Puts stdin in cbreak mode if it is a terminal; `None` inside when not.
    pub fn cbreak() -> Self {
        // SAFETY: isatty/tcgetattr/tcsetattr on fd 0 with a termios we own.
        unsafe {
            if libc::isatty(0) != 1 {
                return Self { saved: None };
            }
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(0, &mut t) != 0 {
                return Self { saved: None };
            }
            let saved = t;
            t.c_lflag &= !(libc::ICANON | libc::ECHO);
            t.c_lflag |= libc::ISIG;
            t.c_cc[libc::VMIN] = 1;
            t.c_cc[libc::VTIME] = 0;
            if libc::tcsetattr(0, libc::TCSANOW, &t) != 0 {
                return Self { saved: None };
            }
            Self { saved: Some(saved) }
        }
    }

    pub fn is_terminal(&self) -> bool {
        self.saved.is_some()
    }
}

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        if let Some(t) = self.saved {
            // SAFETY: restores the settings read from the same fd.
            unsafe {
                libc::tcsetattr(0, libc::TCSANOW, &t);
            }
        }
    }
}

/// Reads stdin on its own thread until EOF: keys (on a terminal) and JSON
/// lines change `velocity`; `x` or `{"estop":true}` sets `estop`. Every
/// change is reported on stderr.
pub fn spawn_reader(
    velocity: Arc<Mutex<[f64; 3]>>,
    estop: Arc<AtomicBool>,
    terminal: bool,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let mut stdin = std::io::stdin().lock();
        let mut line: Option<Vec<u8>> = if terminal { None } else { Some(Vec::new()) };
        let mut byte = [0u8; 1];
        loop {
            match stdin.read(&mut byte) {
                Ok(0) | Err(_) => break,
                Ok(_) => {}
            }
            let b = byte[0];
            let mut v = *velocity.lock().unwrap_or_else(|e| e.into_inner());
            let input = match line.as_mut() {
                Some(buf) if b == b'\n' || b == b'\r' => {
                    let text = String::from_utf8_lossy(buf).into_owned();
                    buf.clear();
                    if terminal {
                        line = None;
                    }
                    json_line(&mut v, &text)
                }
                Some(buf) => {
                    buf.push(b);
                    Input::None
                }
                None if b == b'{' => {
                    line = Some(vec![b]);
                    Input::None
                }
                None => key(&mut v, b),
            };
            match input {
                Input::Velocity(v) => {
                    *velocity.lock().unwrap_or_else(|e| e.into_inner()) = v;
                    eprintln!(
                        "bridge: command vx {:.2} m/s, vy {:.2} m/s, wz {:.2} rad/s",
                        v[0], v[1], v[2]
                    );
                }
                Input::EStop => {
                    estop.store(true, Ordering::SeqCst);
                    eprintln!("bridge: e-stop requested");
                }
                Input::Bad(l) => eprintln!("bridge: ignoring input line (not a JSON object): {l}"),
                Input::None => {}
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_step_clamp_and_stop() {
        let mut v = [0.0; 3];
        for _ in 0..3 {
            key(&mut v, b'w');
        }
        assert_eq!(v, [0.3, 0.0, 0.0]);
        key(&mut v, b'D');
        key(&mut v, b'q');
        assert_eq!(v, [0.3, -0.1, 0.1]);
        for _ in 0..20 {
            key(&mut v, b'a');
        }
        assert_eq!(v[1], LIMIT[1]);
        assert_eq!(key(&mut v, b' '), Input::Velocity([0.0; 3]));
        assert_eq!(key(&mut v, b'x'), Input::EStop);
        assert_eq!(key(&mut v, b'z'), Input::None);
        assert_eq!(v, [0.0; 3]);
    }

    #[test]
    fn json_lines_set_fields_and_reject_garbage() {
        let mut v = [0.1, 0.2, 0.3];
        assert_eq!(
            json_line(&mut v, r#"{"vx": 0.5}"#),
            Input::Velocity([0.5, 0.2, 0.3])
        );
        assert_eq!(
            json_line(&mut v, r#"{"wz": 9}"#),
            Input::Velocity([0.5, 0.2, 1.0])
        );
        assert!(matches!(json_line(&mut v, "{not json"), Input::Bad(_)));
        assert!(matches!(json_line(&mut v, "[1, 2]"), Input::Bad(_)));
        assert_eq!(json_line(&mut v, r#"{"vx": "fast"}"#), Input::Velocity(v));
        assert_eq!(json_line(&mut v, r#"{"estop": true}"#), Input::EStop);
        assert_eq!(json_line(&mut v, "  "), Input::None);
        assert_eq!(v, [0.5, 0.2, 1.0]);
    }
}
