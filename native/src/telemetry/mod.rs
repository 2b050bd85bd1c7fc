//! Logs and live data in the shapes robotics tools read: an MCAP file
//! (`--log FILE.mcap`) and, with the `live` feature, the Foxglove WebSocket
//! protocol (`--foxglove`). Both carry the same channels, each a JSON
//! message with a JSON schema: Foxglove's well-known `foxglove.FrameTransforms`
//! and `foxglove.SceneUpdate` for what the 3D panel draws, schemas of our own
//! (`quadctl.*`) for the numbers the plots read; see [`TOPICS`].
//!
//! The tick only copies a fixed-size [`Tick`] into a bounded queue (no
//! allocation, no lock held across a write); a writer thread of its own
//! encodes and writes. When the queue is full a real-time loop drops the
//! sample and counts it ([`Full::Drop`]); an offline simulation waits for
//! the writer instead ([`Full::Wait`]), since there no deadline is missed and
//! the file should hold every tick.

mod encode;
mod mcap_out;
mod messages;
mod recorder;
mod schemas;
#[cfg(test)]
mod test_support;

pub use recorder::Recorder;
pub use schemas::schema;

use std::collections::BTreeMap;

use quadcore::model::Quadruped;

/// The address `--foxglove` binds without one: loopback only, the port
/// Foxglove's app proposes for a WebSocket connection.
pub const DEFAULT_LIVE_ADDR: &str = "127.0.0.1:8765";

/// `--foxglove`'s `HOST:PORT`, or a port alone (on 127.0.0.1).
pub fn parse_live_addr(s: &str) -> Result<(String, u16), String> {
    let bad = || format!("--foxglove takes HOST:PORT or PORT, not '{s}'");
    let (host, port) = match s.rsplit_once(':') {
        Some((h, p)) => (h.trim_start_matches('[').trim_end_matches(']'), p),
        None => ("127.0.0.1", s),
    };
    let port = port.parse::<u16>().map_err(|_| bad())?;
    if host.is_empty() {
        return Err(bad());
    }
    Ok((host.to_string(), port))
}

/// Whether `--log` names an MCAP file (any other name is JSON lines).
pub fn is_mcap(path: &str) -> bool {
    path.to_ascii_lowercase().ends_with(".mcap")
}

/// The world frame every pose and marker is given in.
pub const WORLD: &str = "world";

/// One control tick, as the loop hands it over: plain numbers, copied.
#[derive(Clone, Copy, Debug)]
pub struct Tick {
    /// When the tick's state was measured, on the simulation's or the
    /// robot's clock (ns): the messages' log time and their `timestamp`.
    pub time_ns: u64,
    /// When it was logged on the host's clock (ns; the simulation's clock in
    /// `sim`): the messages' publish time.
    pub publish_ns: u64,
    /// Base position, quaternion w x y z, 12 joints (the model's `q`).
    pub q: [f64; 19],
    /// Base linear velocity (world), angular velocity (base), 12 joint rates.
    pub u: [f64; 18],
    /// Joint torques (N m): applied in the plant, measured on the robot.
    pub tau: [f64; 12],
    pub contacts: [bool; 4],
    /// Ground forces on the feet as measured (world frame, N), where the
    /// source measures them (the plant does; the robot's link does not).
    pub measured_forces: Option<[[f64; 3]; 4]>,
    /// Contact forces the whole-body controller asked for (world frame, N).
    pub planned_forces: [[f64; 3]; 4],
    /// The velocity command: forward, lateral (m/s), yaw rate (rad/s).
    pub command: [f64; 3],
    pub mode: &'static str,
    /// The controller's CoM and ZMP references this tick.
    pub com_reference: [f64; 3],
    pub zmp_reference: Option<[f64; 2]>,
    /// Where the base state comes from: "plant" (ground truth) or "estimator".
    pub state_source: &'static str,
    /// The serial link's health (the bridge only).
    pub link: Option<LinkHealth>,
}

/// The serial link's health at a tick (the bridge's `/link` channel).
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct LinkHealth {
    pub tick: u64,
    pub late_us: u64,
    pub round_trip_us: Option<f64>,
    pub fresh_state: bool,
    pub fresh_command: bool,
    pub stale_commands: u64,
    pub frames_ok: u64,
    pub frames_bad: u64,
    pub crc_errors: u64,
    pub status: u16,
    /// Samples the recorder dropped so far (its queue full).
    pub log_dropped: u64,
}

/// What the tick does when the writer is behind and the queue is full.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Full {
    /// Drop the sample and count it (a loop with deadlines).
    Drop,
    /// Wait for room (an offline run: nothing misses a deadline).
    Wait,
}

/// The channels: topic, schema name, what it carries.
pub const TOPICS: [(&str, &str, &str); 9] = [
    (
        "/robot_description",
        "std_msgs/String",
        "the URDF text in `data` (also attached as robot.urdf)",
    ),
    (
        "/joint_states",
        "quadctl.JointStates",
        "joint names, positions (rad), velocities (rad/s), torques (`effort`, N m)",
    ),
    (
        "/tf",
        "foxglove.FrameTransforms",
        "world -> base link (the base pose), every URDF joint parent -> child, world -> each foot's contact point",
    ),
    (
        "/contact_forces",
        "quadctl.ContactForces",
        "per foot: contact, measured force (the plant's; null on the robot) and the controller's force (N, world)",
    ),
    (
        "/command",
        "quadctl.Command",
        "the mode and the velocity command (m/s, rad/s)",
    ),
    (
        "/estimator",
        "quadctl.BaseState",
        "the base state the controller used: position, orientation, velocities, contacts, its source",
    ),
    (
        "/link",
        "quadctl.LinkHealth",
        "the bridge's tick lateness, round trip, fresh and stale ticks, frames ok and bad, log drops",
    ),
    (
        "/plan",
        "foxglove.SceneUpdate",
        "each new plan: CoM path, planned ZMP, support polygons, footholds, swing paths",
    ),
    (
        "/markers",
        "foxglove.SceneUpdate",
        "each tick: measured and reference ZMP, contact force arrows",
    ),
];

/// The index of `/link` in [`TOPICS`], the channel only the bridge has.
const LINK: usize = 6;

/// Where the records go and what they describe.
pub struct Options {
    /// The MCAP file to write.
    pub mcap: Option<String>,
    /// The live server's address (`host:port`).
    pub live: Option<String>,
    pub full: Full,
    pub robot: Quadruped,
    pub urdf: String,
    /// Whether the link's channel exists (the bridge).
    pub link: bool,
    /// Written into the file's metadata (`quadctl` record).
    pub metadata: BTreeMap<String, String>,
}

/// What a command (`sim` or `bridge`) asks of the recorder: its `--log`
/// (an MCAP file when the name says so), its `--foxglove` address, and what
/// the file's metadata records.
pub struct Request<'a> {
    /// The subcommand's name, for the messages and the metadata.
    pub command: &'a str,
    pub args: &'a [String],
    /// Whose clock stamps the messages (`simulation`, `robot`).
    pub clock: &'a str,
    pub log: Option<&'a String>,
    pub live: Option<&'a String>,
    pub full: Full,
    pub robot: &'a Quadruped,
    /// The `--robot` argument, read again for the URDF text the file carries.
    pub robot_arg: &'a str,
    pub link: bool,
}

/// The recorder a command's flags ask for, started (and its live address
/// printed), or `None` when they ask for neither a file nor a live view.
pub fn start_requested(r: Request) -> Result<Option<Recorder>, String> {
    let mcap = r.log.filter(|p| is_mcap(p)).cloned();
    if mcap.is_none() && r.live.is_none() {
        return Ok(None);
    }
    let metadata = [
        (
            "command".to_string(),
            format!("quadctl {} {}", r.command, r.args.join(" ")),
        ),
        ("clock".to_string(), r.clock.to_string()),
    ];
    let recorder = Recorder::start(Options {
        mcap,
        live: r.live.cloned(),
        full: r.full,
        robot: r.robot.clone(),
        urdf: crate::robot_arg::robot_urdf(r.robot_arg)?,
        link: r.link,
        metadata: metadata.into_iter().collect(),
    })
    .map_err(|e| format!("{}: {e}", r.command))?;
    if let Some(addr) = &recorder.live_addr {
        eprintln!("{}: Foxglove live view on {addr}", r.command);
    }
    Ok(Some(recorder))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn live_addresses_take_a_host_and_a_port_or_a_port() {
        assert_eq!(parse_live_addr("8766").unwrap(), ("127.0.0.1".into(), 8766));
        assert_eq!(
            parse_live_addr("0.0.0.0:9000").unwrap(),
            ("0.0.0.0".into(), 9000)
        );
        assert_eq!(parse_live_addr("[::1]:9000").unwrap(), ("::1".into(), 9000));
        for bad in ["", "host:", ":80", "127.0.0.1:70000", "x"] {
            assert!(parse_live_addr(bad).is_err(), "{bad}");
        }
    }
}
