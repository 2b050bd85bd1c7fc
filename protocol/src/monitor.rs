//! PC-side link monitor: state freshness, bad-frame rate, joint limits and
//! tilt. Pure: time is passed in (microseconds, monotonic).

use super::seq::SequenceTracker;
use super::status;
use super::timing;
use super::wire::{Frame, Message, ProtocolError, StateMsg, NUM_JOINTS};

/// The largest supported bad-frame window.
pub const MAX_ERROR_WINDOW: u16 = 256;

/// PC-side stop criteria.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MonitorConfig {
    /// The PC's control period, microseconds. Default 2500 (400 Hz).
    pub tick_us: u64,
    /// Stop when no new State came for this many ticks. Default 10 (25 ms).
    pub max_missed_ticks: u32,
    /// Frames in the bad-frame window (1..=256). Default 200.
    pub error_window: u16,
    /// Stop when more than `max_error_rate * error_window` of the last
    /// `error_window` frames were rejected. Default 0.05 (> 10 of 200).
    pub max_error_rate: f32,
    /// Joint position bounds (rad), canonical joint order. Default: none.
    pub joint_limits: [(f32, f32); NUM_JOINTS],
    /// Stop when the base tilt (angle between base z and world z) exceeds
    /// this, rad. Default 0.8 (about 46 degrees).
    pub max_tilt_rad: f32,
}

impl Default for MonitorConfig {
    fn default() -> Self {
        Self {
            tick_us: timing::COMMAND_PERIOD_US,
            max_missed_ticks: timing::MAX_MISSED_STATES,
            error_window: timing::ERROR_WINDOW,
            max_error_rate: timing::MAX_ERROR_RATE,
            joint_limits: [(f32::NEG_INFINITY, f32::INFINITY); NUM_JOINTS],
            max_tilt_rad: timing::MAX_TILT_RAD,
        }
    }
}

/// Why the PC must stop commanding (latched until [`LinkMonitor::reset`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StopReason {
    /// No new State for `age_us` (>= max_missed_ticks * tick_us).
    StateTimeout { age_us: u64 },
    /// `bad` of the last `window` frames were rejected.
    ErrorRate { bad: u16, window: u16 },
    /// A joint position outside its bounds.
    JointLimit { joint: u8, q: f32 },
    /// Base tilt beyond the bound.
    Tilt { tilt_rad: f32 },
    /// A NaN/inf or zero-norm quaternion in a State.
    NonFiniteState,
    /// The robot reports ESTOP or FAULT, or left ENABLED after having been
    /// seen Enabled.
    RobotStatus { status: u16 },
    /// A State of another session than the PC's (`session`, the robot's
    /// current one): another PC took the robot over.
    SessionLost { session: u32 },
}

/// PC side of the link: feed it every decoded frame and decode error, and
/// call [`LinkMonitor::poll`] every control tick; stop commanding (send
/// Disable) when it returns a reason.
#[derive(Clone, Debug)]
pub struct LinkMonitor {
    config: MonitorConfig,
    window_len: u16,
    last_state_us: u64,
    bits: [u64; 4],
    head: u16,
    filled: u16,
    bad: u16,
    armed: bool,
    session: Option<u32>,
    seq: SequenceTracker,
    stop: Option<StopReason>,
}

impl LinkMonitor {
    /// Starts monitoring at `now_us` (the State timeout runs from here).
    pub fn new(config: MonitorConfig, now_us: u64) -> Self {
        Self {
            window_len: config.error_window.clamp(1, MAX_ERROR_WINDOW),
            config,
            last_state_us: now_us,
            bits: [0; 4],
            head: 0,
            filled: 0,
            bad: 0,
            armed: false,
            session: None,
            seq: SequenceTracker::new(),
            stop: None,
        }
    }

    pub fn config(&self) -> &MonitorConfig {
        &self.config
    }

    /// The PC's session (from the robot's Welcome): from now on every State
    /// must carry it, or the monitor stops with [`StopReason::SessionLost`].
    pub fn set_session(&mut self, session: u32) {
        self.session = Some(session);
    }

    pub fn session(&self) -> Option<u32> {
        self.session
    }

    /// Clears the latch, the window, the armed flag and the session;
    /// restarts the clock.
    pub fn reset(&mut self, now_us: u64) {
        *self = Self::new(self.config, now_us);
    }

    /// The seq tracker of the frames received from the robot.
    pub fn sequence(&self) -> &SequenceTracker {
        &self.seq
    }

    /// Rejected frames among the last `window_len()` (or fewer seen).
    pub fn bad_in_window(&self) -> u16 {
        self.bad
    }

    pub fn window_len(&self) -> u16 {
        self.window_len
    }

    /// Whether a State with ENABLED has been seen since the start or reset.
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// The latched stop reason.
    pub fn stop_reason(&self) -> Option<StopReason> {
        self.stop
    }

    fn latch(&mut self, r: StopReason) {
        if self.stop.is_none() {
            self.stop = Some(r);
        }
    }

    fn record(&mut self, bad: bool) {
        let (w, b) = ((self.head / 64) as usize, self.head % 64);
        if self.filled == self.window_len {
            if self.bits[w] >> b & 1 == 1 {
                self.bad -= 1;
            }
        } else {
            self.filled += 1;
        }
        if bad {
            self.bits[w] |= 1 << b;
            self.bad += 1;
        } else {
            self.bits[w] &= !(1 << b);
        }
        self.head = (self.head + 1) % self.window_len;
        let limit = self.config.max_error_rate * self.window_len as f32;
        if self.bad as f32 > limit {
            self.latch(StopReason::ErrorRate {
                bad: self.bad,
                window: self.window_len,
            });
        }
    }

    /// A frame decoded from the robot; a new State refreshes the timeout
    /// and is checked against the bounds.
    pub fn on_frame(&mut self, now_us: u64, frame: &Frame) {
        self.record(false);
        let ev = self.seq.observe(frame.seq);
        if let Message::State(s) = &frame.message {
            if ev.is_new() {
                self.last_state_us = now_us;
                if self.session.is_some_and(|own| own != frame.session) {
                    return self.latch(StopReason::SessionLost {
                        session: frame.session,
                    });
                }
                self.check_state(s);
            }
        }
    }

    /// A frame from the robot was rejected by the decoder.
    pub fn on_decode_error(&mut self, _err: &ProtocolError) {
        self.record(true);
    }

    fn check_state(&mut self, s: &StateMsg) {
        let all =
            s.q.iter()
                .chain(&s.dq)
                .chain(&s.tau)
                .chain(&s.quat)
                .chain(&s.gyro)
                .chain(&s.accel);
        let [w, x, y, z] = s.quat;
        let n = w * w + x * x + y * y + z * z;
        if all.clone().any(|v| !v.is_finite()) || !n.is_finite() || n <= 1e-12 {
            return self.latch(StopReason::NonFiniteState);
        }
        if s.status & (status::ESTOP | status::FAULT) != 0
            || (self.armed && s.status & status::ENABLED == 0)
        {
            return self.latch(StopReason::RobotStatus { status: s.status });
        }
        if s.status & status::ENABLED != 0 {
            self.armed = true;
        }
        for (j, (q, (lo, hi))) in s.q.iter().zip(self.config.joint_limits).enumerate() {
            if *q < lo || *q > hi {
                return self.latch(StopReason::JointLimit {
                    joint: j as u8,
                    q: *q,
                });
            }
        }
        // Base z in world: its z component is 1 - 2 (x^2 + y^2) / |q|^2.
        let cz = (1.0 - 2.0 * (x * x + y * y) / n).clamp(-1.0, 1.0);
        let tilt = libm::acosf(cz);
        if tilt > self.config.max_tilt_rad {
            self.latch(StopReason::Tilt { tilt_rad: tilt });
        }
    }

    /// Checks the State timeout at `now_us`; returns the latched reason to
    /// stop, if any. Call every control tick.
    pub fn poll(&mut self, now_us: u64) -> Option<StopReason> {
        let age_us = now_us.saturating_sub(self.last_state_us);
        if age_us >= self.config.tick_us * self.config.max_missed_ticks as u64 {
            self.latch(StopReason::StateTimeout { age_us });
        }
        self.stop
    }
}
