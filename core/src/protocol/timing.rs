//! Every number of the link's timing and stop rules, in one place: the
//! robot's state machine, the PC's monitor, `quadctl bridge`, the emulator
//! and `docs/PROTOCOL.md` (sections 5.1 and 6, checked against these by
//! `core/tests/protocol.rs`) all take them from here.

/// The robot sends a State this often, in every state (400 Hz).
pub const STATE_PERIOD_US: u64 = 2_500;
/// The PC sends a Command this often while Running (400 Hz by default;
/// `quadctl bridge --rate` changes it).
pub const COMMAND_PERIOD_US: u64 = 2_500;
/// Enabled -> Damping when no valid, newer Command of the session came for
/// this long (or since the Enable when none came).
pub const WATCHDOG_TIMEOUT_US: u64 = 50_000;
/// After a Disable: damping for this long, then Disabled.
pub const DISABLE_DAMPING_US: u64 = 1_000_000;
/// The damping gain of Damping and EStopped, N m s / rad (a firmware
/// setting; this is the reference firmware's and the emulator's default).
pub const DAMPING_KD: f32 = 1.0;
/// At most one rate-limited Error per this interval.
pub const MIN_ERROR_INTERVAL_US: u64 = 20_000;

/// Connecting: the PC waits this long for the robot's first State.
pub const FIRST_STATE_TIMEOUT_US: u64 = 2_000_000;
/// The PC repeats an unanswered Hello, and an Enable not yet answered by a
/// State with ENABLED in its session, this often.
pub const HANDSHAKE_REPEAT_US: u64 = 100_000;
/// The PC gives up when it has no session, or the robot is not Enabled in
/// it, this long after its first Hello.
pub const HANDSHAKE_LIMIT_US: u64 = 1_000_000;
/// Running: the PC stops when no new State came for this many of its
/// control periods (25 ms at 400 Hz).
pub const MAX_MISSED_STATES: u32 = 10;
/// The PC's bad-frame window: the last this many frames from the robot.
pub const ERROR_WINDOW: u16 = 200;
/// The PC stops when more than this share of the window was rejected.
pub const MAX_ERROR_RATE: f32 = 0.05;
/// The PC stops beyond this base tilt (angle of base z from world z), rad.
pub const MAX_TILT_RAD: f32 = 0.8;
/// The PC (`quadctl bridge`) stops when the estimated base height is below
/// this share of the robot's standing height, once it stands.
pub const MIN_HEIGHT_FRACTION: f64 = 0.5;
/// Disable and EStop are sent this many times in a row (each repeat is
/// harmless; one survives a corrupted frame).
pub const STOP_REPEATS: usize = 3;
