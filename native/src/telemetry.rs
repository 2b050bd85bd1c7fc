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

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;
use std::time::Instant;

use nalgebra::{UnitQuaternion, Vector3};
use quadcore::model::{forward_kinematics, point_position, Data, Quadruped};
use quadcore::plan::motion::MotionPlan;
use serde::Serialize;
use serde_json::{json, Value};

/// Samples the queue holds: 20 s of ticks at 400 Hz, so that a writer held
/// up by a slow disk for seconds loses nothing.
pub const QUEUE: usize = 8192;

/// How long the writer sleeps when the queue is empty: a live viewer sees a
/// sample at most this much later.
const POLL: std::time::Duration = std::time::Duration::from_millis(2);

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

#[derive(Clone, Copy, Debug, Default)]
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

// Not boxed: a boxed tick would allocate on the loop; the queue's slots are
// allocated once, at their largest.
#[allow(clippy::large_enum_variant)]
enum Sample {
    Tick(Tick),
    Plan { time_ns: u64, plan: Arc<MotionPlan> },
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

/// The producer's end: cheap calls from the loop, a report at the end.
pub struct Recorder {
    tx: Option<SyncSender<Sample>>,
    full: Full,
    sent: u64,
    dropped: u64,
    /// Time spent handing samples over (ns), the tick's share of logging.
    handover_ns: u64,
    writer: Option<std::thread::JoinHandle<Result<WriterEnd, String>>>,
    /// The live server's bound address.
    pub live_addr: Option<String>,
    mcap_path: Option<String>,
}

struct WriterEnd {
    samples: u64,
    messages: u64,
    cpu_s: f64,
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

impl Recorder {
    /// Opens the file and starts the server here (their errors come back at
    /// once, before any tick), then starts the writer thread. Call it before
    /// the caller takes a real-time priority: the writer and the server's
    /// threads inherit the scheduling of the thread that starts them.
    pub fn start(o: Options) -> Result<Self, String> {
        let mcap = match &o.mcap {
            Some(path) => Some(McapOut::create(path, &o)?),
            None => None,
        };
        #[cfg(feature = "live")]
        let live = match &o.live {
            Some(addr) => Some(crate::live::LiveOut::start(addr, &o)?),
            None => None,
        };
        #[cfg(not(feature = "live"))]
        if o.live.is_some() {
            return Err("--foxglove: this quadctl was built without the live view \
                        (the cargo feature `live`)"
                .into());
        }
        #[cfg(feature = "live")]
        let live_addr = live.as_ref().map(|l| l.addr.clone());
        #[cfg(not(feature = "live"))]
        let live_addr = None;
        let mut enc = Encoder::new(&o)?;
        let (tx, rx) = sync_channel::<Sample>(QUEUE);
        let mcap_path = o.mcap.clone();
        let writer = std::thread::Builder::new()
            .name("log-writer".into())
            .spawn(move || {
                let mut outs = Outs {
                    mcap,
                    #[cfg(feature = "live")]
                    live,
                };
                write_loop(&mut enc, &mut outs, rx)
            })
            .map_err(|e| format!("cannot start the log writer: {e}"))?;
        Ok(Self {
            tx: Some(tx),
            full: o.full,
            sent: 0,
            dropped: 0,
            handover_ns: 0,
            writer: Some(writer),
            live_addr,
            mcap_path,
        })
    }

    fn hand_over(&mut self, s: Sample) {
        let Some(tx) = &self.tx else { return };
        let t0 = Instant::now();
        let ok = match self.full {
            Full::Drop => match tx.try_send(s) {
                Ok(()) => true,
                Err(TrySendError::Full(_)) => false,
                Err(TrySendError::Disconnected(_)) => {
                    // The writer stopped (it said why on stderr): stop feeding it.
                    self.tx = None;
                    false
                }
            },
            Full::Wait => {
                let ok = tx.send(s).is_ok();
                if !ok {
                    self.tx = None;
                }
                ok
            }
        };
        self.handover_ns += t0.elapsed().as_nanos() as u64;
        if ok {
            self.sent += 1;
        } else {
            self.dropped += 1;
        }
    }

    /// Logs a tick.
    pub fn tick(&mut self, t: &Tick) {
        self.hand_over(Sample::Tick(*t));
    }

    /// Logs a new plan (drawn on `/plan`).
    pub fn plan(&mut self, time_ns: u64, plan: Arc<MotionPlan>) {
        self.hand_over(Sample::Plan { time_ns, plan });
    }

    /// Samples dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Closes the queue, waits for the writer to finish the file and stop
    /// the server; the summary's `log` entry.
    pub fn finish(mut self) -> Result<Value, String> {
        drop(self.tx.take());
        let end = match self.writer.take().map(|w| w.join()) {
            Some(Ok(r)) => r?,
            _ => return Err("the log writer panicked".into()),
        };
        let n = (self.sent + self.dropped).max(1) as f64;
        Ok(json!({
            "mcap": self.mcap_path,
            "foxglove": self.live_addr,
            "samples": self.sent,
            "dropped": self.dropped,
            "messages": end.messages,
            "handover_us_per_sample": self.handover_ns as f64 * 1e-3 / n,
            "writer_us_per_sample": end.cpu_s * 1e6 / (end.samples.max(1) as f64),
        }))
    }
}

impl Drop for Recorder {
    /// A run that ends early (an error return) still closes its file.
    fn drop(&mut self) {
        drop(self.tx.take());
        if let Some(w) = self.writer.take() {
            let _ = w.join();
        }
    }
}

struct Outs {
    mcap: Option<McapOut>,
    #[cfg(feature = "live")]
    live: Option<crate::live::LiveOut>,
}

impl Outs {
    fn write(
        &mut self,
        topic: usize,
        log_ns: u64,
        publish_ns: u64,
        data: &[u8],
    ) -> Result<(), String> {
        if let Some(m) = &mut self.mcap {
            m.write(topic, log_ns, publish_ns, data)?;
        }
        #[cfg(feature = "live")]
        if let Some(l) = &mut self.live {
            l.write(topic, log_ns, data);
        }
        Ok(())
    }
}

fn write_loop(
    enc: &mut Encoder,
    outs: &mut Outs,
    rx: Receiver<Sample>,
) -> Result<WriterEnd, String> {
    let mut end = WriterEnd {
        samples: 0,
        messages: 0,
        cpu_s: 0.0,
    };
    let cpu0 = crate::link::cpu_seconds(true);
    let mut failed: Option<String> = None;
    let description = enc.robot_description();
    let mut described = false;
    loop {
        // Polled, never blocked on: a sender that finds the writer asleep
        // in the channel would have to wake it (a system call on the tick).
        let s = match rx.try_recv() {
            Ok(s) => s,
            Err(TryRecvError::Empty) => {
                std::thread::sleep(POLL);
                continue;
            }
            Err(TryRecvError::Disconnected) => break,
        };
        if failed.is_some() {
            // Drain the queue so the loop is never held by a broken file.
            continue;
        }
        let (time_ns, publish_ns) = match &s {
            Sample::Tick(t) => (t.time_ns, t.publish_ns),
            Sample::Plan { time_ns, .. } => (*time_ns, *time_ns),
        };
        let mut messages = Vec::new();
        if !described {
            messages.push((0, description.clone()));
            described = true;
        }
        match &s {
            Sample::Tick(t) => enc.tick(t, &mut messages),
            Sample::Plan { time_ns, plan } => messages.push((7, enc.plan(*time_ns, plan))),
        }
        for (topic, data) in &messages {
            if let Err(e) = outs.write(*topic, time_ns, publish_ns, data) {
                eprintln!("quadctl: the log cannot be written ({e}); logging stops");
                failed = Some(e);
                break;
            }
            end.messages += 1;
        }
        #[cfg(feature = "live")]
        if let Some(l) = &mut outs.live {
            // A viewer that connects later still gets the robot to draw.
            l.keep_described(time_ns, &description);
        }
        end.samples += 1;
    }
    end.cpu_s = crate::link::cpu_seconds(true) - cpu0;
    if let Some(m) = outs.mcap.take() {
        let r = m.finish();
        if failed.is_none() {
            r?;
        }
    }
    #[cfg(feature = "live")]
    if let Some(l) = outs.live.take() {
        l.stop();
    }
    match failed {
        Some(e) => Err(format!("the log cannot be written: {e}")),
        None => Ok(end),
    }
}

/// The MCAP file: one schema and one channel per topic, the URDF attached,
/// the command line as metadata.
struct McapOut {
    w: mcap::Writer<BufWriter<File>>,
    channels: Vec<Option<u16>>,
    sequence: u32,
}

impl McapOut {
    fn create(path: &str, o: &Options) -> Result<Self, String> {
        let file = File::create(path).map_err(|e| format!("cannot create log '{path}': {e}"))?;
        let err = |e: mcap::McapError| format!("cannot write log '{path}': {e}");
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Lz4))
            .profile("")
            .library(format!("quadctl {}", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(err)?;
        let mut channels = Vec::new();
        for (i, (topic, name, _)) in TOPICS.iter().enumerate() {
            if i == LINK && !o.link {
                channels.push(None);
                continue;
            }
            let schema = serde_json::to_vec(&schema(i)).map_err(|e| e.to_string())?;
            let sid = w.add_schema(name, "jsonschema", &schema).map_err(err)?;
            let cid = w
                .add_channel(sid, topic, "json", &BTreeMap::new())
                .map_err(err)?;
            channels.push(Some(cid));
        }
        w.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: "robot.urdf".into(),
            media_type: "application/xml".into(),
            data: std::borrow::Cow::Borrowed(o.urdf.as_bytes()),
        })
        .map_err(err)?;
        w.write_metadata(&mcap::records::Metadata {
            name: "quadctl".into(),
            metadata: o.metadata.clone(),
        })
        .map_err(err)?;
        Ok(Self {
            w,
            channels,
            sequence: 0,
        })
    }

    fn write(
        &mut self,
        topic: usize,
        log_ns: u64,
        publish_ns: u64,
        data: &[u8],
    ) -> Result<(), String> {
        let Some(channel_id) = self.channels[topic] else {
            return Ok(());
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.w
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence: self.sequence,
                    log_time: log_ns,
                    publish_time: publish_ns,
                },
                data,
            )
            .map_err(|e| e.to_string())
    }

    fn finish(mut self) -> Result<(), String> {
        self.w.finish().map_err(|e| e.to_string())?;
        Ok(())
    }
}

/// A joint of the URDF as the transform tree needs it.
struct TfJoint {
    parent: String,
    child: String,
    origin: UnitQuaternion<f64>,
    translation: Vector3<f64>,
    axis: Vector3<f64>,
    kind: TfKind,
    /// Index into the 12 joints, for the moving ones.
    index: Option<usize>,
}

#[derive(Clone, Copy, PartialEq)]
enum TfKind {
    Fixed,
    Revolute,
    Prismatic,
}

/// Turns samples into the channels' JSON messages (on the writer thread).
struct Encoder {
    robot: Quadruped,
    data: Data,
    root: String,
    joints: Vec<TfJoint>,
    names: Vec<String>,
    urdf: String,
    link: bool,
}

const LEGS: [&str; 4] = ["LF", "RF", "LH", "RH"];

impl Encoder {
    fn new(o: &Options) -> Result<Self, String> {
        let urdf = urdf_rs::read_from_string(&o.urdf)
            .map_err(|e| format!("the robot's URDF cannot be read for the log: {e}"))?;
        let names = o.robot.joint_names();
        let children: std::collections::HashSet<&str> =
            urdf.joints.iter().map(|j| j.child.link.as_str()).collect();
        let root = urdf
            .links
            .iter()
            .map(|l| l.name.as_str())
            .find(|l| !children.contains(l))
            .unwrap_or("base")
            .to_string();
        let joints = urdf
            .joints
            .iter()
            .map(|j| {
                use urdf_rs::JointType as J;
                let kind = match j.joint_type {
                    J::Revolute | J::Continuous => TfKind::Revolute,
                    J::Prismatic => TfKind::Prismatic,
                    _ => TfKind::Fixed,
                };
                let [r, p, y] = *j.origin.rpy;
                let axis = Vector3::from(*j.axis.xyz);
                TfJoint {
                    parent: j.parent.link.clone(),
                    child: j.child.link.clone(),
                    origin: UnitQuaternion::from_euler_angles(r, p, y),
                    translation: Vector3::from(*j.origin.xyz),
                    axis: axis.try_normalize(1e-12).unwrap_or_else(Vector3::x),
                    kind,
                    index: names.iter().position(|n| *n == j.name),
                }
            })
            .collect();
        Ok(Self {
            data: Data::new(&o.robot.model),
            robot: o.robot.clone(),
            root,
            joints,
            names,
            urdf: o.urdf.clone(),
            link: o.link,
        })
    }

    fn robot_description(&self) -> Vec<u8> {
        to_bytes(&json!({ "data": self.urdf }))
    }

    /// One tick's messages. Typed (serialised straight from these structs,
    /// no JSON tree built): this runs 400 times a second beside the loop.
    fn tick(&mut self, t: &Tick, out: &mut Vec<(usize, Vec<u8>)>) {
        let timestamp = Time::of(t.time_ns);
        let q = &t.q;
        out.push((
            1,
            to_bytes(&JointStates {
                timestamp,
                name: &self.names,
                position: r12(std::array::from_fn(|j| q[7 + j])),
                velocity: r12(std::array::from_fn(|j| t.u[6 + j])),
                effort: r12(t.tau),
            }),
        ));

        forward_kinematics(&self.robot.model, &mut self.data, q);
        let feet: [Vector3<f64>; 4] = std::array::from_fn(|k| {
            let leg = &self.robot.legs[k];
            point_position(&self.data, leg.foot_body, &leg.foot_offset)
        });
        let mut transforms = Vec::with_capacity(self.joints.len() + 5);
        transforms.push(Transform {
            timestamp,
            parent_frame_id: WORLD,
            child_frame_id: &self.root,
            translation: V3::of(&[q[0], q[1], q[2]]),
            rotation: Quat::wxyz(&[q[3], q[4], q[5], q[6]]),
        });
        for j in &self.joints {
            let x = j.index.map_or(0.0, |i| q[7 + i]);
            let (rot, trans) = match j.kind {
                TfKind::Fixed => (j.origin, j.translation),
                TfKind::Revolute => (
                    j.origin * UnitQuaternion::from_scaled_axis(j.axis * x),
                    j.translation,
                ),
                TfKind::Prismatic => (j.origin, j.translation + j.origin * (j.axis * x)),
            };
            transforms.push(Transform {
                timestamp,
                parent_frame_id: &j.parent,
                child_frame_id: &j.child,
                translation: V3::of(&[trans.x, trans.y, trans.z]),
                rotation: Quat::wxyz(&[rot.w, rot.i, rot.j, rot.k]),
            });
        }
        for (k, p) in feet.iter().enumerate() {
            transforms.push(Transform {
                timestamp,
                parent_frame_id: WORLD,
                child_frame_id: CONTACT_FRAMES[k],
                translation: V3::of(&[p.x, p.y, p.z]),
                rotation: Quat::wxyz(&[1.0, 0.0, 0.0, 0.0]),
            });
        }
        out.push((2, to_bytes(&FrameTransforms { transforms })));

        out.push((
            3,
            to_bytes(&ContactForces {
                timestamp,
                feet: std::array::from_fn(|k| Foot {
                    leg: LEGS[k],
                    contact: t.contacts[k],
                    measured: t.measured_forces.map(|f| V3::of(&f[k])),
                    planned: V3::of(&t.planned_forces[k]),
                }),
            }),
        ));
        out.push((
            4,
            to_bytes(&CommandMsg {
                timestamp,
                mode: t.mode,
                vx: r(t.command[0]),
                vy: r(t.command[1]),
                wz: r(t.command[2]),
            }),
        ));
        out.push((
            5,
            to_bytes(&BaseState {
                timestamp,
                source: t.state_source,
                position: V3::of(&[q[0], q[1], q[2]]),
                orientation: Quat::wxyz(&[q[3], q[4], q[5], q[6]]),
                linear_velocity: V3::of(&[t.u[0], t.u[1], t.u[2]]),
                angular_velocity: V3::of(&[t.u[3], t.u[4], t.u[5]]),
                contacts: t.contacts,
            }),
        ));
        if let (true, Some(l)) = (self.link, t.link) {
            out.push((
                LINK,
                to_bytes(&LinkMsg {
                    timestamp,
                    tick: l.tick,
                    late_us: l.late_us,
                    round_trip_us: l.round_trip_us.map(r),
                    fresh_state: l.fresh_state,
                    fresh_command: l.fresh_command,
                    stale_commands: l.stale_commands,
                    frames_ok: l.frames_ok,
                    frames_bad: l.frames_bad,
                    crc_errors: l.crc_errors,
                    status: l.status,
                    log_dropped: l.log_dropped,
                }),
            ));
        }

        // The measured ZMP: the centre of pressure of the measured forces
        // (the controller's where nothing measures them) at the feet.
        let forces = t.measured_forces.unwrap_or(t.planned_forces);
        let fz: f64 = forces.iter().map(|f| f[2].max(0.0)).sum();
        let zmp = (fz > 1.0).then(|| {
            let s = (0..4).fold([0.0; 2], |a, k| {
                let w = forces[k][2].max(0.0);
                [a[0] + w * feet[k].x, a[1] + w * feet[k].y]
            });
            [s[0] / fz, s[1] / fz]
        });
        let mut spheres = Vec::with_capacity(3);
        if let Some(z) = zmp {
            spheres.push(sphere(&[z[0], z[1], 0.0], 0.03, RED));
        }
        if let Some(z) = t.zmp_reference {
            spheres.push(sphere(&[z[0], z[1], 0.0], 0.03, GREEN));
        }
        spheres.push(sphere(&t.com_reference, 0.04, BLUE));
        let arrows: Vec<Arrow> = (0..4)
            .filter(|&k| t.contacts[k])
            .filter_map(|k| arrow(&feet[k], &forces[k]))
            .collect();
        out.push((
            8,
            to_bytes(&SceneUpdate {
                deletions: [],
                entities: vec![
                    Entity::new(timestamp, "zmp_and_com_reference").spheres(spheres),
                    Entity::new(timestamp, "contact_forces").arrows(arrows),
                ],
            }),
        ));
    }

    fn plan(&self, time_ns: u64, plan: &MotionPlan) -> Vec<u8> {
        let timestamp = Time::of(time_ns);
        let horizon = plan.horizon();
        let n = ((horizon / 0.02).ceil() as usize).clamp(2, 2000);
        let ts = (0..=n).map(|i| horizon * i as f64 / n as f64);
        let com: Vec<V3> = ts
            .clone()
            .map(|t| {
                let p = plan.com_position(t);
                V3::of(&[p.x, p.y, p.z])
            })
            .collect();
        let zmp: Vec<V3> = ts
            .filter_map(|t| plan.zmp(t).map(|z| V3::of(&[z.x, z.y, 0.0])))
            .collect();
        let polygons: Vec<Line> = plan
            .support
            .segments()
            .iter()
            .filter(|s| s.polygon.vertices.len() >= 2)
            .map(|s| {
                let pts = s
                    .polygon
                    .vertices
                    .iter()
                    .map(|v| V3::of(&[v.x, v.y, 0.0]))
                    .collect();
                line(LINE_LOOP, pts, 0.005, GREY)
            })
            .collect();
        let footholds: Vec<Sphere> = plan
            .footholds
            .iter()
            .flatten()
            .map(|p| sphere(&[p.x, p.y, p.z], 0.03, ORANGE))
            .collect();
        let swings: Vec<Line> = plan
            .swings
            .iter()
            .map(|s| {
                let (t0, t1) = (s.trajectory.liftoff_time(), s.trajectory.touchdown_time());
                let pts = (0..=20)
                    .map(|i| {
                        let p = s.trajectory.eval(t0 + (t1 - t0) * i as f64 / 20.0).p;
                        V3::of(&[p.x, p.y, p.z])
                    })
                    .collect();
                line(LINE_STRIP, pts, 0.006, ORANGE)
            })
            .collect();
        to_bytes(&SceneUpdate {
            deletions: [],
            entities: vec![
                Entity::new(timestamp, "com_path").lines(vec![line(LINE_STRIP, com, 0.01, BLUE)]),
                Entity::new(timestamp, "zmp_planned")
                    .lines(vec![line(LINE_STRIP, zmp, 0.008, GREEN)]),
                Entity::new(timestamp, "support_polygons").lines(polygons),
                Entity::new(timestamp, "footholds").spheres(footholds),
                Entity::new(timestamp, "swing_paths").lines(swings),
            ],
        })
    }
}

const CONTACT_FRAMES: [&str; 4] = ["LF_contact", "RF_contact", "LH_contact", "RH_contact"];

fn to_bytes<T: Serialize>(v: &T) -> Vec<u8> {
    serde_json::to_vec(v).unwrap_or_default()
}

/// Six decimals (a micrometre, a microradian, a micronewton): more digits
/// only grow the file, the shortest exact form of an f64 runs to 17.
fn r(x: f64) -> f64 {
    if x.abs() < 1e9 {
        (x * 1e6).round() / 1e6
    } else {
        x
    }
}

fn r12(x: [f64; 12]) -> [f64; 12] {
    x.map(r)
}

// The messages' shapes, in the field names of their schemas below.

#[derive(Serialize, Clone, Copy)]
struct Time {
    sec: u64,
    nsec: u64,
}

impl Time {
    fn of(ns: u64) -> Self {
        Self {
            sec: ns / 1_000_000_000,
            nsec: ns % 1_000_000_000,
        }
    }
}

#[derive(Serialize, Clone, Copy)]
struct V3 {
    x: f64,
    y: f64,
    z: f64,
}

impl V3 {
    fn of(p: &[f64; 3]) -> Self {
        Self {
            x: r(p[0]),
            y: r(p[1]),
            z: r(p[2]),
        }
    }
}

/// Foxglove's quaternion fields, x y z w.
#[derive(Serialize, Clone, Copy)]
struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

impl Quat {
    /// From w x y z, the model's order.
    fn wxyz(q: &[f64; 4]) -> Self {
        Self {
            x: r(q[1]),
            y: r(q[2]),
            z: r(q[3]),
            w: r(q[0]),
        }
    }
}

#[derive(Serialize)]
struct JointStates<'a> {
    timestamp: Time,
    name: &'a [String],
    position: [f64; 12],
    velocity: [f64; 12],
    effort: [f64; 12],
}

#[derive(Serialize)]
struct Transform<'a> {
    timestamp: Time,
    parent_frame_id: &'a str,
    child_frame_id: &'a str,
    translation: V3,
    rotation: Quat,
}

#[derive(Serialize)]
struct FrameTransforms<'a> {
    transforms: Vec<Transform<'a>>,
}

#[derive(Serialize)]
struct Foot {
    leg: &'static str,
    contact: bool,
    measured: Option<V3>,
    planned: V3,
}

#[derive(Serialize)]
struct ContactForces {
    timestamp: Time,
    feet: [Foot; 4],
}

#[derive(Serialize)]
struct CommandMsg {
    timestamp: Time,
    mode: &'static str,
    vx: f64,
    vy: f64,
    wz: f64,
}

#[derive(Serialize)]
struct BaseState {
    timestamp: Time,
    source: &'static str,
    position: V3,
    orientation: Quat,
    linear_velocity: V3,
    angular_velocity: V3,
    contacts: [bool; 4],
}

#[derive(Serialize)]
struct LinkMsg {
    timestamp: Time,
    tick: u64,
    late_us: u64,
    round_trip_us: Option<f64>,
    fresh_state: bool,
    fresh_command: bool,
    stale_commands: u64,
    frames_ok: u64,
    frames_bad: u64,
    crc_errors: u64,
    status: u16,
    log_dropped: u64,
}

type Rgba = [f64; 4];
const RED: Rgba = [0.9, 0.1, 0.1, 1.0];
const GREEN: Rgba = [0.1, 0.8, 0.2, 1.0];
const BLUE: Rgba = [0.2, 0.4, 1.0, 1.0];
const ORANGE: Rgba = [1.0, 0.6, 0.1, 1.0];
const GREY: Rgba = [0.6, 0.6, 0.6, 1.0];

#[derive(Serialize, Clone, Copy)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

impl Color {
    fn of(c: Rgba) -> Self {
        Self {
            r: c[0],
            g: c[1],
            b: c[2],
            a: c[3],
        }
    }
}

#[derive(Serialize, Clone, Copy)]
struct PoseMsg {
    position: V3,
    orientation: Quat,
}

const IDENTITY: [f64; 4] = [1.0, 0.0, 0.0, 0.0];

#[derive(Serialize)]
struct Sphere {
    pose: PoseMsg,
    size: V3,
    color: Color,
}

fn sphere(p: &[f64; 3], d: f64, c: Rgba) -> Sphere {
    Sphere {
        pose: PoseMsg {
            position: V3::of(p),
            orientation: Quat::wxyz(&IDENTITY),
        },
        size: V3::of(&[d, d, d]),
        color: Color::of(c),
    }
}

/// Foxglove's line types.
const LINE_STRIP: u8 = 0;
const LINE_LOOP: u8 = 1;

#[derive(Serialize)]
struct Line {
    #[serde(rename = "type")]
    kind: u8,
    pose: PoseMsg,
    thickness: f64,
    scale_invariant: bool,
    points: Vec<V3>,
    color: Color,
    colors: [Color; 0],
    indices: [u32; 0],
}

fn line(kind: u8, points: Vec<V3>, thickness: f64, c: Rgba) -> Line {
    Line {
        kind,
        pose: PoseMsg {
            position: V3::of(&[0.0; 3]),
            orientation: Quat::wxyz(&IDENTITY),
        },
        thickness,
        scale_invariant: false,
        points,
        color: Color::of(c),
        colors: [],
        indices: [],
    }
}

#[derive(Serialize)]
struct Arrow {
    pose: PoseMsg,
    shaft_length: f64,
    shaft_diameter: f64,
    head_length: f64,
    head_diameter: f64,
    color: Color,
}

/// Metres of arrow per newton of contact force.
const ARROW_SCALE: f64 = 1e-3;

/// An arrow from `at` along the force `f` (an arrow points along its +x).
fn arrow(at: &Vector3<f64>, f: &[f64; 3]) -> Option<Arrow> {
    let f = Vector3::from(*f);
    let d = f.try_normalize(1e-9)?;
    // Straight back along -x: any half turn about an axis across x.
    let rot = UnitQuaternion::rotation_between(&Vector3::x(), &d).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    });
    let len = f.norm() * ARROW_SCALE;
    Some(Arrow {
        pose: PoseMsg {
            position: V3::of(&[at.x, at.y, at.z]),
            orientation: Quat::wxyz(&[rot.w, rot.i, rot.j, rot.k]),
        },
        shaft_length: r(0.8 * len),
        shaft_diameter: 0.015,
        head_length: r(0.2 * len),
        head_diameter: 0.035,
        color: Color::of(RED),
    })
}

/// A scene entity in the world frame that stays until replaced (same id).
#[derive(Serialize)]
struct Entity {
    timestamp: Time,
    frame_id: &'static str,
    id: &'static str,
    lifetime: Time,
    frame_locked: bool,
    metadata: [u8; 0],
    arrows: Vec<Arrow>,
    cubes: [u8; 0],
    spheres: Vec<Sphere>,
    cylinders: [u8; 0],
    lines: Vec<Line>,
    triangles: [u8; 0],
    texts: [u8; 0],
    models: [u8; 0],
}

impl Entity {
    fn new(timestamp: Time, id: &'static str) -> Self {
        Self {
            timestamp,
            frame_id: WORLD,
            id,
            lifetime: Time::of(0),
            frame_locked: false,
            metadata: [],
            arrows: Vec::new(),
            cubes: [],
            spheres: Vec::new(),
            cylinders: [],
            lines: Vec::new(),
            triangles: [],
            texts: [],
            models: [],
        }
    }

    fn spheres(mut self, s: Vec<Sphere>) -> Self {
        self.spheres = s;
        self
    }

    fn lines(mut self, l: Vec<Line>) -> Self {
        self.lines = l;
        self
    }

    fn arrows(mut self, a: Vec<Arrow>) -> Self {
        self.arrows = a;
        self
    }
}

#[derive(Serialize)]
struct SceneUpdate {
    deletions: [u8; 0],
    entities: Vec<Entity>,
}

/// The JSON schema of topic `i` in [`TOPICS`]: written for the fields these
/// messages carry (for Foxglove's types, the subset of theirs we fill).
pub fn schema(i: usize) -> Value {
    let num = || json!({ "type": "number" });
    let int = || json!({ "type": "integer" });
    let boolean = || json!({ "type": "boolean" });
    let string = || json!({ "type": "string" });
    let array = |items: Value| json!({ "type": "array", "items": items });
    let obj = |title: &str, props: Value| json!({ "title": title, "type": "object", "properties": props });
    let time = obj("time", json!({ "sec": int(), "nsec": int() }));
    let vec3 = obj("Vector3", json!({ "x": num(), "y": num(), "z": num() }));
    let nullable_vec3 = json!({ "anyOf": [vec3.clone(), { "type": "null" }] });
    let quaternion = obj(
        "Quaternion",
        json!({ "x": num(), "y": num(), "z": num(), "w": num() }),
    );
    let pose = obj(
        "Pose",
        json!({ "position": vec3.clone(), "orientation": quaternion.clone() }),
    );
    let rgba = obj(
        "Color",
        json!({ "r": num(), "g": num(), "b": num(), "a": num() }),
    );
    let mut s = match i {
        0 => obj("std_msgs/String", json!({ "data": string() })),
        1 => obj(
            "quadctl.JointStates",
            json!({
                "timestamp": time,
                "name": array(string()),
                "position": array(num()),
                "velocity": array(num()),
                "effort": array(num()),
            }),
        ),
        2 => obj(
            "foxglove.FrameTransforms",
            json!({
                "transforms": array(obj("foxglove.FrameTransform", json!({
                    "timestamp": time,
                    "parent_frame_id": string(),
                    "child_frame_id": string(),
                    "translation": vec3,
                    "rotation": quaternion,
                }))),
            }),
        ),
        3 => obj(
            "quadctl.ContactForces",
            json!({
                "timestamp": time,
                "feet": array(obj("foot", json!({
                    "leg": string(),
                    "contact": boolean(),
                    "measured": nullable_vec3,
                    "planned": vec3,
                }))),
            }),
        ),
        4 => obj(
            "quadctl.Command",
            json!({ "timestamp": time, "mode": string(), "vx": num(), "vy": num(), "wz": num() }),
        ),
        5 => obj(
            "quadctl.BaseState",
            json!({
                "timestamp": time,
                "source": string(),
                "position": vec3,
                "orientation": quaternion,
                "linear_velocity": vec3,
                "angular_velocity": vec3,
                "contacts": array(boolean()),
            }),
        ),
        LINK => obj(
            "quadctl.LinkHealth",
            json!({
                "timestamp": time,
                "tick": int(),
                "late_us": int(),
                "round_trip_us": { "type": ["number", "null"] },
                "fresh_state": boolean(),
                "fresh_command": boolean(),
                "stale_commands": int(),
                "frames_ok": int(),
                "frames_bad": int(),
                "crc_errors": int(),
                "status": int(),
                "log_dropped": int(),
            }),
        ),
        _ => {
            let sphere = obj(
                "foxglove.SpherePrimitive",
                json!({ "pose": pose, "size": vec3, "color": rgba }),
            );
            let line = obj(
                "foxglove.LinePrimitive",
                json!({
                    "type": int(),
                    "pose": pose,
                    "thickness": num(),
                    "scale_invariant": boolean(),
                    "points": array(vec3.clone()),
                    "color": rgba,
                    "colors": array(rgba.clone()),
                    "indices": array(int()),
                }),
            );
            let arrow = obj(
                "foxglove.ArrowPrimitive",
                json!({
                    "pose": pose,
                    "shaft_length": num(),
                    "shaft_diameter": num(),
                    "head_length": num(),
                    "head_diameter": num(),
                    "color": rgba,
                }),
            );
            let entity = obj(
                "foxglove.SceneEntity",
                json!({
                    "timestamp": time,
                    "frame_id": string(),
                    "id": string(),
                    "lifetime": time,
                    "frame_locked": boolean(),
                    "metadata": array(json!({})),
                    "arrows": array(arrow),
                    "cubes": array(json!({})),
                    "spheres": array(sphere),
                    "cylinders": array(json!({})),
                    "lines": array(line),
                    "triangles": array(json!({})),
                    "texts": array(json!({})),
                    "models": array(json!({})),
                }),
            );
            obj(
                "foxglove.SceneUpdate",
                json!({ "deletions": array(json!({})), "entities": array(entity) }),
            )
        }
    };
    s["description"] = json!(TOPICS[i].2);
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Quaternion};
    use quadcore::model::default_robot::{
        default_robot, DEFAULT_ROBOT_URDF, DEFAULT_STANDING_JOINTS,
    };

    fn encoder() -> (Encoder, Quadruped) {
        let robot = default_robot();
        let o = Options {
            mcap: None,
            live: None,
            full: Full::Drop,
            robot: robot.clone(),
            urdf: DEFAULT_ROBOT_URDF.into(),
            link: false,
            metadata: BTreeMap::new(),
        };
        (Encoder::new(&o).expect("the default robot"), robot)
    }

    fn tick_at(q: [f64; 19]) -> Tick {
        Tick {
            time_ns: 1_234_567_891,
            publish_ns: 1_234_567_891,
            q,
            u: [0.0; 18],
            tau: [0.0; 12],
            contacts: [true; 4],
            measured_forces: None,
            planned_forces: [[0.0, 0.0, 100.0]; 4],
            command: [0.0; 3],
            mode: "stand",
            com_reference: [0.0; 3],
            zmp_reference: None,
            state_source: "plant",
            link: None,
        }
    }

    fn rotation(v: &Value) -> UnitQuaternion<f64> {
        let f = |k: &str| v[k].as_f64().expect(k);
        UnitQuaternion::from_quaternion(Quaternion::new(f("w"), f("x"), f("y"), f("z")))
    }

    fn vector(v: &Value) -> Vector3<f64> {
        let f = |k: &str| v[k].as_f64().expect(k);
        Vector3::new(f("x"), f("y"), f("z"))
    }

    /// Chained from `world`, the transforms put every URDF link where the
    /// model's forward kinematics puts it: the URDF's origins (rpy), axes
    /// and the joint angles are read the way the model reads them.
    #[test]
    fn the_transform_tree_agrees_with_forward_kinematics() {
        let (mut enc, robot) = encoder();
        let mut q = robot.standing_configuration(&DEFAULT_STANDING_JOINTS, 0.0);
        for j in 0..12 {
            q[7 + j] += 0.3 * (j as f64 - 5.5) / 5.5;
        }
        let base = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.7);
        q[3..7].copy_from_slice(&[base.w, base.i, base.j, base.k]);
        let mut out = Vec::new();
        enc.tick(&tick_at(q), &mut out);
        let tf: Value = serde_json::from_slice(&out[1].1).expect("JSON");
        assert_eq!(out[1].0, 2);
        let mut parent = std::collections::HashMap::new();
        for t in tf["transforms"].as_array().expect("transforms") {
            assert_eq!(t["timestamp"], json!({ "sec": 1, "nsec": 234_567_891 }));
            let child = t["child_frame_id"].as_str().expect("child").to_string();
            let p = t["parent_frame_id"].as_str().expect("parent").to_string();
            let pose = (vector(&t["translation"]), rotation(&t["rotation"]));
            assert!(
                parent.insert(child, (p, pose)).is_none(),
                "one parent a frame"
            );
        }
        let world_pose = |name: &str| {
            let (mut p, mut r) = (Vector3::zeros(), UnitQuaternion::identity());
            let mut at = name.to_string();
            while at != WORLD {
                let (up, (t, rot)) = &parent[&at];
                p = rot * p + t;
                r = rot * r;
                at = up.clone();
            }
            (p, r)
        };
        forward_kinematics(&robot.model, &mut enc.data, &q);
        // Every link of the URDF: the base, three moving and a foot per leg, more fixed ones.
        assert!(
            robot.model.frames.len() > 16,
            "{}",
            robot.model.frames.len()
        );
        for frame in &robot.model.frames {
            let x = &enc.data.x_world[frame.body];
            let want_p = x.transform_point(&frame.placement.trans);
            let want_r: Matrix3<f64> = x.rot * frame.placement.rot;
            let (p, r) = world_pose(&frame.name);
            assert!(
                (p - want_p).norm() < 1e-5,
                "{}: {p} vs {want_p}",
                frame.name
            );
            assert!(
                (r.to_rotation_matrix().matrix() - want_r).norm() < 1e-5,
                "{}",
                frame.name
            );
        }
        for (k, leg) in robot.legs.iter().enumerate() {
            let want = point_position(&enc.data, leg.foot_body, &leg.foot_offset);
            let (p, _) = world_pose(&format!("{}_contact", LEGS[k]));
            assert!((p - want).norm() < 1e-5, "{}", LEGS[k]);
        }
    }

    /// A force arrow starts at the foot and points along the force, its
    /// length the force's at the arrow scale; no force, no arrow.
    #[test]
    fn arrows_point_along_the_force() {
        let at = Vector3::new(0.3, -0.2, 0.0);
        for f in [[0.0, 0.0, 400.0], [-50.0, 20.0, 300.0], [-200.0, 0.0, 0.0]] {
            let a = serde_json::to_value(arrow(&at, &f).expect("an arrow")).unwrap();
            assert_eq!(vector(&a["pose"]["position"]), Vector3::new(0.3, -0.2, 0.0));
            let d = rotation(&a["pose"]["orientation"]) * Vector3::x();
            let want = Vector3::from(f).normalize();
            assert!((d - want).norm() < 1e-5, "{f:?}: {d}");
            let len = a["shaft_length"].as_f64().unwrap() + a["head_length"].as_f64().unwrap();
            assert!((len - Vector3::from(f).norm() * ARROW_SCALE).abs() < 1e-5);
        }
        assert!(arrow(&at, &[0.0; 3]).is_none());
    }

    /// The measured ZMP is the centre of pressure of the feet's vertical
    /// forces: with all the weight on two feet, midway between them.
    #[test]
    fn the_measured_zmp_is_the_centre_of_pressure() {
        let (mut enc, robot) = encoder();
        let q = robot.standing_configuration(&DEFAULT_STANDING_JOINTS, 0.0);
        let mut t = tick_at(q);
        t.measured_forces = Some([[0.0, 0.0, 250.0], [0.0; 3], [0.0; 3], [0.0, 0.0, 250.0]]);
        let mut out = Vec::new();
        enc.tick(&t, &mut out);
        let markers: Value = serde_json::from_slice(&out.last().expect("markers").1).unwrap();
        let zmp = vector(&markers["entities"][0]["spheres"][0]["pose"]["position"]);
        forward_kinematics(&robot.model, &mut enc.data, &q);
        let foot = |k: usize| {
            let leg = &robot.legs[k];
            point_position(&enc.data, leg.foot_body, &leg.foot_offset)
        };
        let mid = (foot(0) + foot(3)) / 2.0;
        assert!((zmp.xy() - mid.xy()).norm() < 1e-5, "{zmp} vs {mid}");
        // Only the feet in contact carry an arrow, each from its own foot.
        t.contacts = [true, false, false, true];
        out.clear();
        enc.tick(&t, &mut out);
        let markers: Value = serde_json::from_slice(&out.last().unwrap().1).unwrap();
        let arrows = markers["entities"][1]["arrows"].as_array().unwrap();
        assert_eq!(arrows.len(), 2);
    }

    /// Handing ticks over allocates nothing, also when the queue is full and
    /// they are dropped; every tick is either sent or counted as dropped, and
    /// the file closes with what was sent.
    #[test]
    fn the_hand_over_allocates_nothing_and_counts_what_it_drops() {
        let robot = default_robot();
        let path = std::env::temp_dir().join(format!("quadctl-unit-{}.mcap", std::process::id()));
        let mut rec = Recorder::start(Options {
            mcap: Some(path.to_string_lossy().into_owned()),
            live: None,
            full: Full::Drop,
            robot: robot.clone(),
            urdf: DEFAULT_ROBOT_URDF.into(),
            link: false,
            metadata: BTreeMap::new(),
        })
        .expect("starts");
        let t = tick_at(robot.standing_configuration(&DEFAULT_STANDING_JOINTS, 0.0));
        rec.tick(&t);
        // The counter does see this binary's allocations.
        assert!(crate::alloc_count::count(|| drop(std::hint::black_box(vec![1u8; 16]))) >= 1);
        // Faster than any writer: the queue fills and the rest is dropped.
        let n = 3 * QUEUE as u64;
        let allocations = crate::alloc_count::count(|| {
            for _ in 0..n {
                rec.tick(&t);
            }
        });
        assert_eq!(allocations, 0);
        assert!(rec.dropped() > 0, "the queue never filled");
        let summary = rec.finish().expect("the file closes");
        let (sent, dropped) = (summary["samples"].as_u64(), summary["dropped"].as_u64());
        assert_eq!(sent.zip(dropped).map(|(s, d)| s + d), Some(n + 1));
        let bytes = std::fs::read(&path).expect("the file");
        let _ = std::fs::remove_file(&path);
        let joint_states = mcap::MessageStream::new(&bytes)
            .expect("MCAP")
            .filter_map(Result::ok)
            .filter(|m| m.channel.topic == "/joint_states")
            .count() as u64;
        assert_eq!(Some(joint_states), sent);
    }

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

    /// Every schema is a JSON object schema naming the fields its messages carry.
    #[test]
    fn every_topic_has_an_object_schema() {
        for (i, (topic, name, _)) in TOPICS.iter().enumerate() {
            let s = schema(i);
            assert_eq!(s["type"], "object", "{topic}");
            assert_eq!(s["title"], *name, "{topic}");
            assert!(s["properties"].as_object().is_some_and(|p| !p.is_empty()));
        }
    }
}
