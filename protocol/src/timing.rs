//! Every number of the link's timing and stop rules, in one place: the
//! robot's state machine, the PC's monitor, `quadctl bridge`, the emulator,
//! the firmware example and `docs/PROTOCOL.md` (sections 5.1 and 6, checked
//! against these by `protocol/tests/protocol.rs`) all take them from here.

/// The robot sends a State this often, in every state (400 Hz).
pub const STATE_PERIOD_US: u64 = 2_500;
/// The PC sends a Command this often while Running (400 Hz by default;
/// `quadctl bridge --rate` changes it).
pub const COMMAND_PERIOD_US: u64 = 2_500;
/// Enabled -> Damping when no valid, newer Command of the session came for
/// this long (or since the Enable when none came).
pub const WATCHDOG_TIMEOUT_US: u64 = 50_000;
/// After a Disable: damping for this long, then Disabled (drives off). Longer
/// than a robot takes to sink onto its body in the safe state (the default
/// robot, the slowest of the tested ones, about 6 s from its stance), so
/// that switching the drives off never drops it.
pub const DISABLE_DAMPING_US: u64 = 8_000_000;
/// The damping gain of Damping and EStopped, N m s / rad, of a
/// [`super::RobotLinkConfig::default`]. No robot's: a firmware sets its own
/// from [`landing_damping`] (the emulator does, from the URDF).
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
pub const MIN_HEIGHT_FRACTION: f32 = 0.5;
/// Disable and EStop are sent this many times in a row (each repeat is
/// harmless; one survives a corrupted frame).
pub const STOP_REPEATS: usize = 3;

/// The safe state (Damping, EStopped) lowers the robot onto its body at no
/// more than this vertical speed (m/s) when the body first touches the
/// ground.
pub const MAX_LANDING_SPEED: f32 = 0.5;
/// Standard gravity (m/s^2) of the landing rule.
pub const GRAVITY: f32 = 9.81;
/// The landing rule's margin over its quasi-static estimate: what the
/// estimate leaves out (the body's own inertia, weight shared unequally,
/// two legs only mid-trot, feet that slide) made Go1 land at 0.61 m/s with
/// the bare estimate, at 0.42 m/s with twice it.
pub const LANDING_MARGIN: f32 = 2.0;
/// In the safe state the abduction (HAA) joints are also held at their
/// angles of the moment it began, with a stiffness of this rate (1/s) times
/// the damping gain: the legs do not splay and the feet stay under the body.
pub const ABDUCTION_HOLD_RATE: f32 = 10.0;

/// The damping gain (N m s / rad) with which a robot of `mass_kg` standing
/// on four two-segment legs, the longer segment (thigh or shank)
/// `segment_m` long, sinks onto its body no faster than `speed` m/s:
/// `LANDING_MARGIN * mass * g * segment^2 / (4 * speed)` (docs/PROTOCOL.md
/// section 5.5 derives it). None unless every input is finite and positive.
pub fn landing_damping(mass_kg: f32, segment_m: f32, speed: f32) -> Option<f32> {
    let ok = |x: f32| x.is_finite() && x > 0.0;
    if !(ok(mass_kg) && ok(segment_m) && ok(speed)) {
        return None;
    }
    let kd = LANDING_MARGIN * mass_kg * GRAVITY * segment_m * segment_m / (4.0 * speed);
    kd.is_finite().then_some(kd)
}
