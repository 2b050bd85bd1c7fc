//! The robot-side safety state machine, shared by the emulator and any
//! firmware port. Pure: time is passed in (microseconds, monotonic).
//!
//! Sessions: a Hello opens a new session unless the current one is live
//! (the robot is Enabled: its watchdog has not tripped, so its PC fed it
//! within the timeout). Session ids are handed out by the robot, one after
//! the other from a per-boot start, so a session that was replaced never
//! matches the current one again: its Enable, Disable and Commands are
//! dropped and counted, however new their seq. EStop and Ping are obeyed
//! from any session; the e-stop stays latched across sessions.

use super::seq::SequenceTracker;
use super::status;
use super::timing;
use super::wire::{
    CommandMsg, ErrorCode, Frame, JointCommand, Message, ProtocolError, StateMsg, NUM_JOINTS,
};

/// Robot link states (the code is the `detail` of a NotEnabled error).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum LinkState {
    /// Drives off (zero torque). Initial state after power-up.
    Disabled = 0,
    /// Commands are applied.
    Enabled = 1,
    /// Drives damp (kp = 0, kd = damping gain, no feed-forward).
    Damping = 2,
    /// E-stop latched: damping until power cycle.
    EStopped = 3,
}

/// What the drives must do now. (Held by value: no allocation, so the large
/// variant is not boxed.)
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum Actuation {
    /// Zero torque.
    Off,
    /// `tau = -kd * dq_meas` on every joint.
    Damp { kd: f32 },
    /// Apply this command (the latest valid one).
    Command(CommandMsg),
}

/// The safe state of [`Actuation::Damp`] (docs/PROTOCOL.md section 5.5)
/// as joint targets, so that drives which take a Command's targets take it
/// too: every joint damped with `kd`, the abduction (HAA) joints also held
/// at `hold` (their angles when the safe state began) with a stiffness of
/// [`timing::ABDUCTION_HOLD_RATE`] times `kd`, so that the legs do not splay
/// and the feet stay under the sinking body. Applied as
/// `tau = tau_ff + kp (q - q_meas) + kd (dq - dq_meas)` it is
/// `-kd dq_meas`, plus `kp_hold (q_hold - q_meas)` on the HAA joints.
pub fn safe_state_command(kd: f32, hold: &[f32; NUM_JOINTS]) -> CommandMsg {
    let kp_hold = timing::ABDUCTION_HOLD_RATE * kd;
    let mut c = CommandMsg::default();
    for (j, (jc, q)) in c.joints.iter_mut().zip(hold).enumerate() {
        *jc = JointCommand {
            q: *q,
            dq: 0.0,
            tau_ff: 0.0,
            // Joint order LF_HAA, LF_HFE, LF_KFE, RF_HAA, ...: HAA is every third.
            kp: if j % 3 == 0 { kp_hold } else { 0.0 },
            kd,
        };
    }
    c
}

/// Robot-side timing and damping parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotLinkConfig {
    /// Enabled -> Damping when no valid Command came for this long (since
    /// the last valid Command, or since the Enable). Default 50 ms.
    pub watchdog_timeout_us: u64,
    /// After a Disable: time spent in Damping before Disabled. Default 1 s.
    pub disable_damping_us: u64,
    /// Damping gain, N m s / rad. Default 1.0.
    pub damping_kd: f32,
    /// At most one rate-limited Error report per this interval. Default 20 ms.
    pub min_error_interval_us: u64,
}

impl Default for RobotLinkConfig {
    fn default() -> Self {
        Self {
            watchdog_timeout_us: timing::WATCHDOG_TIMEOUT_US,
            disable_damping_us: timing::DISABLE_DAMPING_US,
            damping_kd: timing::DAMPING_KD,
            min_error_interval_us: timing::MIN_ERROR_INTERVAL_US,
        }
    }
}

/// The result of [`RobotLink::tick`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tick {
    pub actuation: Actuation,
    /// An Error message to send to the PC (the watchdog trip), if any.
    pub report: Option<Message>,
}

/// Robot side of the link.
///
/// The firmware loop, every control tick at time `now_us`: feed received
/// bytes to a [`super::Decoder`], pass each `Ok(frame)` to
/// [`RobotLink::on_frame`] and each `Err` to [`RobotLink::on_decode_error`]
/// (sending any message they return), then call [`RobotLink::tick`] and
/// apply its actuation; fill the State with [`RobotLink::fill_state`].
#[derive(Clone, Debug)]
pub struct RobotLink {
    config: RobotLinkConfig,
    state: LinkState,
    /// Some(t): Damping entered by a Disable, Disabled at t.
    damping_until: Option<u64>,
    watchdog_tripped: bool,
    watchdog_pending: Option<u64>,
    fault_code: u16,
    /// Time of the last valid Command or of the Enable.
    last_valid_us: u64,
    command: Option<CommandMsg>,
    last_cmd_seq: u16,
    /// The current session (0: none granted since boot).
    session: u32,
    /// The id the next Hello gets.
    next_session: u32,
    sessions_granted: u32,
    /// seq of the frames of the current session.
    seq: SequenceTracker,
    last_error_us: Option<u64>,
    rx_crc_errors: u32,
    rx_bad_frames: u32,
    rx_foreign: u32,
}

impl RobotLink {
    /// A robot link whose sessions are numbered 1, 2, 3, ...: for tests.
    /// A firmware uses [`RobotLink::with_boot_id`], so that a session of an
    /// earlier boot does not come back as a current one.
    pub fn new(config: RobotLinkConfig) -> Self {
        Self::with_boot_id(config, 0)
    }

    /// A robot link whose first session is `boot_id + 1` (then + 2, ...;
    /// 0 is skipped, it means "no session"). `boot_id` differs from boot to
    /// boot: a hardware random number, or a boot counter kept in flash
    /// shifted left by 16 (65 536 sessions a boot before ranges overlap).
    pub fn with_boot_id(config: RobotLinkConfig, boot_id: u32) -> Self {
        Self {
            config,
            state: LinkState::Disabled,
            damping_until: None,
            watchdog_tripped: false,
            watchdog_pending: None,
            fault_code: 0,
            last_valid_us: 0,
            command: None,
            last_cmd_seq: 0,
            session: 0,
            next_session: boot_id.wrapping_add(1).max(1),
            sessions_granted: 0,
            seq: SequenceTracker::new(),
            last_error_us: None,
            rx_crc_errors: 0,
            rx_bad_frames: 0,
            rx_foreign: 0,
        }
    }

    /// The current session (0: none granted since boot); every frame the
    /// robot sends carries it in its header.
    pub fn session(&self) -> u32 {
        self.session
    }

    /// Sessions granted since boot.
    pub fn sessions_granted(&self) -> u32 {
        self.sessions_granted
    }

    /// Enable, Disable and Command frames of another session dropped since
    /// boot (wrapping).
    pub fn rx_foreign(&self) -> u32 {
        self.rx_foreign
    }

    /// Whether the current session is live: the robot is Enabled, so the
    /// session's PC has fed the watchdog within its timeout. A Hello is
    /// refused while it is.
    pub fn session_live(&self) -> bool {
        self.state == LinkState::Enabled
    }

    pub fn config(&self) -> &RobotLinkConfig {
        &self.config
    }

    pub fn state(&self) -> LinkState {
        self.state
    }

    pub fn watchdog_tripped(&self) -> bool {
        self.watchdog_tripped
    }

    /// The seq tracker of the frames of the current session.
    pub fn sequence(&self) -> &SequenceTracker {
        &self.seq
    }

    /// The status flags of the State message.
    pub fn status_flags(&self) -> u16 {
        let mut f = 0;
        match self.state {
            LinkState::Disabled => {}
            LinkState::Enabled => {
                f |= status::ENABLED;
                if self.command.is_some() {
                    f |= status::COMMAND_ACTIVE;
                }
            }
            LinkState::Damping => f |= status::DAMPING,
            LinkState::EStopped => f |= status::ESTOP | status::DAMPING,
        }
        if self.watchdog_tripped {
            f |= status::WATCHDOG_TRIPPED;
        }
        if self.fault_code != 0 {
            f |= status::FAULT;
        }
        f
    }

    /// Writes the link fields of a State (status, fault, last command, rx
    /// error counters); the sensor fields are the firmware's.
    pub fn fill_state(&self, s: &mut StateMsg) {
        s.status = self.status_flags();
        s.fault_code = self.fault_code;
        s.last_cmd_seq = self.last_cmd_seq;
        s.rx_crc_errors = self.rx_crc_errors;
        s.rx_bad_frames = self.rx_bad_frames;
        s.rx_foreign = self.rx_foreign;
    }

    /// Applies the timers up to `now_us`: the watchdog (trips when
    /// `now - last valid Command >= watchdog_timeout_us`) and the end of
    /// the damping after a Disable.
    fn advance(&mut self, now_us: u64) {
        match self.state {
            LinkState::Enabled => {
                let idle = now_us.saturating_sub(self.last_valid_us);
                if idle >= self.config.watchdog_timeout_us {
                    self.state = LinkState::Damping;
                    self.damping_until = None;
                    self.command = None;
                    self.watchdog_tripped = true;
                    self.watchdog_pending = Some(idle);
                }
            }
            LinkState::Damping => {
                if let Some(t) = self.damping_until {
                    if now_us >= t {
                        self.state = LinkState::Disabled;
                        self.damping_until = None;
                    }
                }
            }
            LinkState::Disabled | LinkState::EStopped => {}
        }
    }

    fn rate_limited(&mut self, now_us: u64, code: ErrorCode, detail: u32) -> Option<Message> {
        if let Some(t) = self.last_error_us {
            if now_us.saturating_sub(t) < self.config.min_error_interval_us {
                return None;
            }
        }
        self.last_error_us = Some(now_us);
        Some(Message::error(code, detail))
    }

    /// Handles a frame from the PC; returns the reply to send, if any (a
    /// Pong, a Welcome, or an Error for a refused request). Send it, as
    /// every frame, with [`RobotLink::session`] in its header (after this
    /// call: a Welcome carries the session it grants). Robot -> PC messages
    /// are ignored.
    pub fn on_frame(&mut self, now_us: u64, frame: &Frame) -> Option<Message> {
        self.advance(now_us);
        match &frame.message {
            Message::Ping { nonce } => {
                return Some(Message::Pong {
                    nonce: *nonce,
                    t_us: now_us,
                })
            }
            Message::EStop => {
                // From anyone: a stop is never refused.
                self.state = LinkState::EStopped;
                self.command = None;
                self.damping_until = None;
                return None;
            }
            Message::Hello { nonce } => return Some(self.hello(*nonce)),
            Message::State(_)
            | Message::Pong { .. }
            | Message::Error { .. }
            | Message::Welcome { .. } => return None,
            Message::Command(_) | Message::Enable | Message::Disable => {}
        }
        // Enable, Disable, Command: only the current session's, and only
        // newer than every frame of the session seen so far.
        if frame.session == 0 || frame.session != self.session {
            self.rx_foreign = self.rx_foreign.wrapping_add(1);
            return self.rate_limited(now_us, ErrorCode::WrongSession, frame.session);
        }
        let is_new = self.seq.observe(frame.seq).is_new();
        match &frame.message {
            Message::Command(c) => {
                if self.state == LinkState::EStopped {
                    return self.rate_limited(now_us, ErrorCode::EStopLatched, 0);
                }
                if self.state != LinkState::Enabled {
                    return self.rate_limited(now_us, ErrorCode::NotEnabled, self.state as u32);
                }
                if !is_new {
                    return self.rate_limited(now_us, ErrorCode::StaleFrame, frame.seq as u32);
                }
                if let Err(e) = c.validate() {
                    self.rx_bad_frames = self.rx_bad_frames.wrapping_add(1);
                    return self.rate_limited(now_us, ErrorCode::InvalidCommand, e.detail());
                }
                self.command = Some(*c);
                self.last_valid_us = now_us;
                self.last_cmd_seq = frame.seq;
                None
            }
            Message::Enable => {
                if !is_new {
                    return self.rate_limited(now_us, ErrorCode::StaleFrame, frame.seq as u32);
                }
                if self.state == LinkState::EStopped {
                    return Some(Message::error(ErrorCode::EStopLatched, 0));
                }
                if self.fault_code != 0 {
                    return Some(Message::error(
                        ErrorCode::FaultActive,
                        self.fault_code as u32,
                    ));
                }
                if self.state != LinkState::Enabled {
                    self.state = LinkState::Enabled;
                    self.damping_until = None;
                    self.watchdog_tripped = false;
                    self.command = None;
                    self.last_valid_us = now_us;
                }
                None
            }
            _ => {
                // Disable.
                if !is_new {
                    return self.rate_limited(now_us, ErrorCode::StaleFrame, frame.seq as u32);
                }
                match self.state {
                    LinkState::Enabled => {
                        self.state = LinkState::Damping;
                        self.command = None;
                        self.damping_until = Some(now_us + self.config.disable_damping_us);
                    }
                    LinkState::Damping if self.damping_until.is_none() => {
                        self.damping_until = Some(now_us + self.config.disable_damping_us);
                    }
                    _ => {}
                }
                None
            }
        }
    }

    /// A Hello: a new session, unless the current one is live. The drives
    /// keep doing what they do (a new session starts in the state the old
    /// one left, Disabled, Damping or EStopped); only its Enable moves them.
    fn hello(&mut self, nonce: u32) -> Message {
        if self.session_live() {
            return Message::error(ErrorCode::SessionBusy, nonce);
        }
        self.session = self.next_session;
        self.next_session = self.next_session.wrapping_add(1).max(1);
        self.sessions_granted = self.sessions_granted.wrapping_add(1);
        // Sequence numbers are per session: the new PC starts where it likes.
        self.seq = SequenceTracker::new();
        self.last_cmd_seq = 0;
        Message::Welcome { nonce }
    }

    /// Counts a rejected frame; returns a (rate-limited) Error report.
    pub fn on_decode_error(&mut self, now_us: u64, err: &ProtocolError) -> Option<Message> {
        self.advance(now_us);
        let code = ErrorCode::of(err);
        let detail = match err {
            ProtocolError::Crc { .. } => {
                self.rx_crc_errors = self.rx_crc_errors.wrapping_add(1);
                self.rx_crc_errors
            }
            _ => {
                self.rx_bad_frames = self.rx_bad_frames.wrapping_add(1);
                match code {
                    ErrorCode::Framing => self.rx_bad_frames,
                    _ => err.detail(),
                }
            }
        };
        self.rate_limited(now_us, code, detail)
    }

    /// A firmware fault (drive, temperature, ...): Enabled -> Damping with
    /// the FAULT flag; Enable is refused until [`RobotLink::clear_fault`].
    pub fn set_fault(&mut self, now_us: u64, code: u16) {
        self.advance(now_us);
        self.fault_code = code;
        if self.state == LinkState::Enabled {
            self.state = LinkState::Damping;
            self.command = None;
            self.damping_until = None;
        }
    }

    /// Clears the fault; the robot stays where it is until a new Enable.
    pub fn clear_fault(&mut self) {
        self.fault_code = 0;
    }

    /// Runs the timers and says what the drives must do now.
    pub fn tick(&mut self, now_us: u64) -> Tick {
        self.advance(now_us);
        let report = self.watchdog_pending.take().map(|idle| {
            self.last_error_us = Some(now_us);
            Message::error(ErrorCode::WatchdogTripped, idle.min(u32::MAX as u64) as u32)
        });
        let damp = Actuation::Damp {
            kd: self.config.damping_kd,
        };
        let actuation = match self.state {
            LinkState::Disabled => Actuation::Off,
            LinkState::Enabled => self.command.map_or(damp, Actuation::Command),
            LinkState::Damping | LinkState::EStopped => damp,
        };
        Tick { actuation, report }
    }
}
