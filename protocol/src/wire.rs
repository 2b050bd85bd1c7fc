//! Frame layout, messages, encode and one-shot decode.

use core::fmt;

/// Protocol version carried in byte 0 of every frame. Version 2 added
/// sessions (the session field of the header, Hello and Welcome); a frame of
/// any other version, version 1 included, is rejected with
/// [`ProtocolError::Version`].
pub const PROTOCOL_VERSION: u8 = 2;
/// Actuated joints, in the model's canonical order: LF_HAA, LF_HFE, LF_KFE,
/// RF_*, LH_*, RH_* (index = 3 * leg + joint).
pub const NUM_JOINTS: usize = 12;
/// `[version u8][type u8][seq u16 LE][session u32 LE]`.
pub const HEADER_LEN: usize = 8;
/// CRC-32/ISO-HDLC, little-endian, after the payload.
pub const CRC_LEN: usize = 4;
/// Command: 12 x (q, dq, tau_ff, kp, kd) f32.
pub const COMMAND_PAYLOAD_LEN: usize = NUM_JOINTS * 5 * 4;
/// State: see [`StateMsg`].
pub const STATE_PAYLOAD_LEN: usize = 212;
/// Ping: `nonce u32`.
pub const PING_PAYLOAD_LEN: usize = 4;
/// Hello: `nonce u32`.
pub const HELLO_PAYLOAD_LEN: usize = 4;
/// Welcome: `nonce u32` (the Hello's).
pub const WELCOME_PAYLOAD_LEN: usize = 4;
/// Pong: `nonce u32`, `t_us u64`.
pub const PONG_PAYLOAD_LEN: usize = 12;
/// Error: `code u16`, `detail u32`.
pub const ERROR_PAYLOAD_LEN: usize = 6;
/// The largest payload of any message (Command).
pub const MAX_PAYLOAD_LEN: usize = COMMAND_PAYLOAD_LEN;
/// The largest frame before COBS: header + largest payload + CRC (252).
pub const MAX_FRAME_LEN: usize = HEADER_LEN + MAX_PAYLOAD_LEN + CRC_LEN;
/// The largest frame on the wire: COBS of [`MAX_FRAME_LEN`] bytes plus the
/// `0x00` delimiter (254). A buffer of this size holds any encoded frame.
pub const MAX_ENCODED_LEN: usize = cobs::max_encoding_length(MAX_FRAME_LEN) + 1;

const CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// CRC-32/ISO-HDLC (the zlib/PNG/Ethernet CRC-32): poly 0x04C11DB7, init
/// 0xFFFFFFFF, reflected in and out, xorout 0xFFFFFFFF, check value
/// (CRC of ASCII "123456789") 0xCBF43926.
pub fn crc32(bytes: &[u8]) -> u32 {
    CRC.checksum(bytes)
}

/// Message type byte (byte 1 of a frame). Bit 7 set: robot -> PC.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum MessageType {
    Command = 0x01,
    Enable = 0x02,
    Disable = 0x03,
    EStop = 0x04,
    Ping = 0x05,
    Hello = 0x06,
    State = 0x81,
    Pong = 0x82,
    Error = 0x83,
    Welcome = 0x84,
}

impl MessageType {
    pub const ALL: [MessageType; 10] = [
        MessageType::Command,
        MessageType::Enable,
        MessageType::Disable,
        MessageType::EStop,
        MessageType::Ping,
        MessageType::Hello,
        MessageType::State,
        MessageType::Pong,
        MessageType::Error,
        MessageType::Welcome,
    ];

    pub fn from_u8(b: u8) -> Option<Self> {
        Self::ALL.iter().copied().find(|t| *t as u8 == b)
    }

    /// The exact payload length of this type (every message is fixed-size).
    pub const fn payload_len(self) -> usize {
        match self {
            MessageType::Command => COMMAND_PAYLOAD_LEN,
            MessageType::Enable | MessageType::Disable | MessageType::EStop => 0,
            MessageType::Ping => PING_PAYLOAD_LEN,
            MessageType::Hello => HELLO_PAYLOAD_LEN,
            MessageType::Welcome => WELCOME_PAYLOAD_LEN,
            MessageType::State => STATE_PAYLOAD_LEN,
            MessageType::Pong => PONG_PAYLOAD_LEN,
            MessageType::Error => ERROR_PAYLOAD_LEN,
        }
    }

    /// Frame length before COBS.
    pub const fn frame_len(self) -> usize {
        HEADER_LEN + self.payload_len() + CRC_LEN
    }

    /// Frame length on the wire (COBS + delimiter). Every frame is shorter
    /// than 254 bytes before COBS, so COBS adds exactly one byte.
    pub const fn encoded_len(self) -> usize {
        self.frame_len() + 2
    }
}

/// Error codes of [`Message::Error`] (robot -> PC).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u16)]
pub enum ErrorCode {
    /// A frame with a bad CRC was received. detail: robot's CRC error count.
    Crc = 0x0001,
    /// Invalid COBS, overlong or too short frame. detail: bad frame count.
    Framing = 0x0002,
    /// Unsupported protocol version. detail: the version byte received.
    Version = 0x0003,
    /// Unknown message type. detail: the type byte received.
    UnknownType = 0x0004,
    /// Payload length wrong for the type. detail: `type << 16 | length`.
    Length = 0x0005,
    /// Command with a NaN/inf value or a negative gain, not applied.
    /// detail: `joint << 8 | field` (field 0 q, 1 dq, 2 tau_ff, 3 kp, 4 kd).
    InvalidCommand = 0x0006,
    /// Command received while not Enabled, ignored. detail: the robot's
    /// [`super::LinkState`] code.
    NotEnabled = 0x0007,
    /// Enable or Command refused: the e-stop is latched.
    EStopLatched = 0x0008,
    /// The watchdog tripped: no valid Command for the timeout. detail:
    /// microseconds since the last valid Command (or the Enable).
    WatchdogTripped = 0x0009,
    /// Enable refused: a fault is active. detail: the fault code.
    FaultActive = 0x000A,
    /// Enable, Disable or Command of the current session with a duplicate
    /// or older seq, ignored. detail: its seq.
    StaleFrame = 0x000B,
    /// Hello refused: the current session is live (the robot is Enabled).
    /// detail: the Hello's nonce.
    SessionBusy = 0x000C,
    /// Enable, Disable or Command of another session (or of none, session
    /// 0), dropped. detail: the frame's session.
    WrongSession = 0x000D,
    /// Firmware-specific fault (drive, temperature, voltage); detail is
    /// firmware-defined. Codes 0x0100..=0xFFFF are reserved for faults.
    Fault = 0x0100,
}

impl ErrorCode {
    pub const ALL: [ErrorCode; 14] = [
        ErrorCode::Crc,
        ErrorCode::Framing,
        ErrorCode::Version,
        ErrorCode::UnknownType,
        ErrorCode::Length,
        ErrorCode::InvalidCommand,
        ErrorCode::NotEnabled,
        ErrorCode::EStopLatched,
        ErrorCode::WatchdogTripped,
        ErrorCode::FaultActive,
        ErrorCode::StaleFrame,
        ErrorCode::SessionBusy,
        ErrorCode::WrongSession,
        ErrorCode::Fault,
    ];

    pub fn from_u16(c: u16) -> Option<Self> {
        Self::ALL.iter().copied().find(|e| *e as u16 == c)
    }

    /// The error code a decoder error is reported with.
    pub fn of(err: &ProtocolError) -> Self {
        match err {
            ProtocolError::Crc { .. } => ErrorCode::Crc,
            ProtocolError::Version { .. } => ErrorCode::Version,
            ProtocolError::UnknownType { .. } => ErrorCode::UnknownType,
            ProtocolError::Length { .. } => ErrorCode::Length,
            ProtocolError::NonFinite { .. } | ProtocolError::NegativeGain { .. } => {
                ErrorCode::InvalidCommand
            }
            _ => ErrorCode::Framing,
        }
    }
}

/// Why a frame could not be encoded or was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProtocolError {
    /// The output buffer is too small; `needed` bytes suffice.
    BufferTooSmall { needed: usize },
    /// A payload longer than [`MAX_PAYLOAD_LEN`] was given to `encode_frame`.
    PayloadTooLong { len: usize },
    /// More than `MAX_ENCODED_LEN - 1` bytes arrived without a delimiter;
    /// bytes are dropped up to the next `0x00`.
    Overlong,
    /// The bytes between two delimiters are not valid COBS.
    Cobs,
    /// The decoded frame is shorter than 8 bytes, or shorter than header +
    /// CRC (12 bytes) with the version byte of this version.
    TooShort { len: usize },
    /// CRC mismatch.
    Crc { computed: u32, received: u32 },
    /// Unsupported protocol version.
    Version { got: u8 },
    /// Unknown message type byte.
    UnknownType { got: u8 },
    /// Payload length does not match the message type.
    Length {
        msg_type: u8,
        got: usize,
        expected: usize,
    },
    /// NaN or infinite value in a Command (field: 0 q, 1 dq, 2 tau_ff, 3 kp, 4 kd).
    NonFinite { joint: u8, field: u8 },
    /// Negative kp or kd in a Command (field 3 kp, 4 kd).
    NegativeGain { joint: u8, field: u8 },
}

impl ProtocolError {
    /// The `detail` field of the [`ErrorCode`] report of this error, for
    /// the errors whose detail is the error itself (version, type, length,
    /// invalid command); 0 otherwise.
    pub fn detail(&self) -> u32 {
        match *self {
            ProtocolError::Version { got } | ProtocolError::UnknownType { got } => got as u32,
            ProtocolError::Length { msg_type, got, .. } => {
                ((msg_type as u32) << 16) | (got.min(0xFFFF) as u32)
            }
            ProtocolError::NonFinite { joint, field }
            | ProtocolError::NegativeGain { joint, field } => ((joint as u32) << 8) | field as u32,
            _ => 0,
        }
    }
}

impl fmt::Display for ProtocolError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ProtocolError::BufferTooSmall { needed } => {
                write!(f, "output buffer too small ({needed} bytes needed)")
            }
            ProtocolError::PayloadTooLong { len } => {
                write!(f, "payload of {len} bytes exceeds {MAX_PAYLOAD_LEN}")
            }
            ProtocolError::Overlong => write!(
                f,
                "frame longer than {} bytes without a delimiter",
                MAX_ENCODED_LEN - 1
            ),
            ProtocolError::Cobs => write!(f, "invalid COBS encoding"),
            ProtocolError::TooShort { len } => write!(f, "frame of {len} bytes is too short"),
            ProtocolError::Crc { computed, received } => write!(
                f,
                "CRC mismatch: computed {computed:#010x}, received {received:#010x}"
            ),
            ProtocolError::Version { got: 1 } => write!(
                f,
                "protocol version 1, expected {PROTOCOL_VERSION}: the other end predates sessions (update it to version {PROTOCOL_VERSION})"
            ),
            ProtocolError::Version { got } => {
                write!(f, "protocol version {got}, expected {PROTOCOL_VERSION}")
            }
            ProtocolError::UnknownType { got } => write!(f, "unknown message type {got:#04x}"),
            ProtocolError::Length {
                msg_type,
                got,
                expected,
            } => write!(
                f,
                "message type {msg_type:#04x} with a {got}-byte payload, expected {expected}"
            ),
            ProtocolError::NonFinite { joint, field } => write!(
                f,
                "non-finite {} for joint {joint} in a Command",
                FIELD_NAMES[*field as usize % 5]
            ),
            ProtocolError::NegativeGain { joint, field } => write!(
                f,
                "negative {} for joint {joint} in a Command",
                FIELD_NAMES[*field as usize % 5]
            ),
        }
    }
}

impl core::error::Error for ProtocolError {}

const FIELD_NAMES: [&str; 5] = ["q", "dq", "tau_ff", "kp", "kd"];

/// One joint's command: the drive applies
/// `tau = tau_ff + kp (q - q_meas) + kd (dq - dq_meas)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointCommand {
    /// Target position, rad.
    pub q: f32,
    /// Target velocity, rad/s.
    pub dq: f32,
    /// Feed-forward torque, N m.
    pub tau_ff: f32,
    /// Position gain, N m / rad (>= 0).
    pub kp: f32,
    /// Velocity gain, N m s / rad (>= 0).
    pub kd: f32,
}

impl JointCommand {
    fn fields(&self) -> [f32; 5] {
        [self.q, self.dq, self.tau_ff, self.kp, self.kd]
    }
}

/// PC -> robot joint command (type 0x01). Its session is the frame's
/// (header); the robot echoes the seq of the last one it applied in
/// [`StateMsg::last_cmd_seq`], from which the PC measures the round trip.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CommandMsg {
    /// Per joint, in canonical joint order.
    pub joints: [JointCommand; NUM_JOINTS],
}

impl CommandMsg {
    /// Rejects NaN/inf anywhere and negative gains.
    pub fn validate(&self) -> Result<(), ProtocolError> {
        for (j, jc) in self.joints.iter().enumerate() {
            for (k, v) in jc.fields().iter().enumerate() {
                if !v.is_finite() {
                    return Err(ProtocolError::NonFinite {
                        joint: j as u8,
                        field: k as u8,
                    });
                }
                if k >= 3 && *v < 0.0 {
                    return Err(ProtocolError::NegativeGain {
                        joint: j as u8,
                        field: k as u8,
                    });
                }
            }
        }
        Ok(())
    }
}

/// Robot -> PC state (type 0x81).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StateMsg {
    /// Robot time of the sample, microseconds since boot.
    pub t_us: u64,
    /// Joint positions, rad.
    pub q: [f32; NUM_JOINTS],
    /// Joint velocities, rad/s.
    pub dq: [f32; NUM_JOINTS],
    /// Measured (or estimated) joint torques, N m.
    pub tau: [f32; NUM_JOINTS],
    /// IMU orientation, unit quaternion w, x, y, z (base frame -> world).
    pub quat: [f32; 4],
    /// Angular rate in the base frame, rad/s.
    pub gyro: [f32; 3],
    /// Linear acceleration in the base frame, specific force (reads +9.81
    /// on z when level and at rest), m/s^2.
    pub accel: [f32; 3],
    /// Foot contact bitmask: bit 0 LF, 1 RF, 2 LH, 3 RH; bits 4-7 are 0.
    pub contacts: u8,
    /// Status flags, see [`super::status`].
    pub status: u16,
    /// Frames with a bad CRC the robot has received since boot (wrapping).
    pub rx_crc_errors: u32,
    /// Other frames the robot rejected since boot (framing, version, type,
    /// length, invalid values; wrapping).
    pub rx_bad_frames: u32,
    /// seq of the last Command the robot applied (in the current session).
    pub last_cmd_seq: u16,
    /// Active fault code (0: none); an [`ErrorCode`] value.
    pub fault_code: u16,
    /// Enable, Disable and Command frames of another session (or of none)
    /// the robot dropped since boot (wrapping).
    pub rx_foreign: u32,
}

/// Every message of the protocol.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Message {
    /// PC -> robot: joint targets and gains, applied only while Enabled.
    Command(CommandMsg),
    /// PC -> robot: go to Enabled (from Disabled or Damping), in the
    /// frame's session, which must be the robot's current one.
    Enable,
    /// PC -> robot: damp, then disable (current session only).
    Disable,
    /// PC -> robot: latch the e-stop (damping until power cycle); obeyed
    /// from any session, or none.
    EStop,
    /// PC -> robot: the robot answers with a Pong with the same nonce.
    Ping { nonce: u32 },
    /// PC -> robot: asks for a new session; the robot answers with a
    /// Welcome (same nonce, the new session in its header) unless the
    /// current session is live (Error SessionBusy).
    Hello { nonce: u32 },
    /// Robot -> PC: the answer to a Hello; the session granted is the
    /// frame's header session.
    Welcome { nonce: u32 },
    /// Robot -> PC: sensors and link status.
    State(StateMsg),
    /// Robot -> PC: answer to a Ping; `t_us` is the robot time.
    Pong { nonce: u32, t_us: u64 },
    /// Robot -> PC: something was rejected or went wrong; `code` is an
    /// [`ErrorCode`] value (kept raw so unknown codes still decode).
    Error { code: u16, detail: u32 },
}

impl Message {
    pub fn msg_type(&self) -> MessageType {
        match self {
            Message::Command(_) => MessageType::Command,
            Message::Enable => MessageType::Enable,
            Message::Disable => MessageType::Disable,
            Message::EStop => MessageType::EStop,
            Message::Ping { .. } => MessageType::Ping,
            Message::Hello { .. } => MessageType::Hello,
            Message::Welcome { .. } => MessageType::Welcome,
            Message::State(_) => MessageType::State,
            Message::Pong { .. } => MessageType::Pong,
            Message::Error { .. } => MessageType::Error,
        }
    }

    /// An Error message with a known code.
    pub fn error(code: ErrorCode, detail: u32) -> Self {
        Message::Error {
            code: code as u16,
            detail,
        }
    }
}

/// A decoded frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub seq: u16,
    /// The session the frame belongs to: the PC's for PC -> robot frames
    /// (0 before it has one), the robot's current one for robot -> PC
    /// frames (0 when none was granted since boot).
    pub session: u32,
    pub message: Message,
}

struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
}

impl Writer<'_> {
    fn bytes(&mut self, b: &[u8]) {
        self.buf[self.pos..self.pos + b.len()].copy_from_slice(b);
        self.pos += b.len();
    }
    fn u8(&mut self, v: u8) {
        self.bytes(&[v]);
    }
    fn u16(&mut self, v: u16) {
        self.bytes(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.bytes(&v.to_le_bytes());
    }
    fn f32s(&mut self, v: &[f32]) {
        v.iter().for_each(|x| self.f32(*x));
    }
}

struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&self.buf[self.pos..self.pos + N]);
        self.pos += N;
        a
    }
    fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
    fn f32s<const N: usize>(&mut self) -> [f32; N] {
        let mut a = [0f32; N];
        a.iter_mut().for_each(|x| *x = self.f32());
        a
    }
}

/// Writes the payload of `msg` into `buf` (at least its payload length).
fn write_payload(msg: &Message, buf: &mut [u8]) -> usize {
    let mut w = Writer { buf, pos: 0 };
    match msg {
        Message::Command(c) => {
            for j in &c.joints {
                w.f32s(&j.fields());
            }
        }
        Message::Enable | Message::Disable | Message::EStop => {}
        Message::Ping { nonce } | Message::Hello { nonce } | Message::Welcome { nonce } => {
            w.u32(*nonce)
        }
        Message::State(s) => {
            w.u64(s.t_us);
            w.f32s(&s.q);
            w.f32s(&s.dq);
            w.f32s(&s.tau);
            w.f32s(&s.quat);
            w.f32s(&s.gyro);
            w.f32s(&s.accel);
            w.u8(s.contacts);
            w.u8(0); // reserved
            w.u16(s.status);
            w.u32(s.rx_crc_errors);
            w.u32(s.rx_bad_frames);
            w.u16(s.last_cmd_seq);
            w.u16(s.fault_code);
            w.u32(s.rx_foreign);
        }
        Message::Pong { nonce, t_us } => {
            w.u32(*nonce);
            w.u64(*t_us);
        }
        Message::Error { code, detail } => {
            w.u16(*code);
            w.u32(*detail);
        }
    }
    w.pos
}

fn read_payload(t: MessageType, p: &[u8]) -> Result<Message, ProtocolError> {
    let mut r = Reader { buf: p, pos: 0 };
    let msg = match t {
        MessageType::Command => {
            let mut c = CommandMsg::default();
            for j in c.joints.iter_mut() {
                let [q, dq, tau_ff, kp, kd] = r.f32s::<5>();
                *j = JointCommand {
                    q,
                    dq,
                    tau_ff,
                    kp,
                    kd,
                };
            }
            c.validate()?;
            Message::Command(c)
        }
        MessageType::Enable => Message::Enable,
        MessageType::Disable => Message::Disable,
        MessageType::EStop => Message::EStop,
        MessageType::Ping => Message::Ping { nonce: r.u32() },
        MessageType::Hello => Message::Hello { nonce: r.u32() },
        MessageType::Welcome => Message::Welcome { nonce: r.u32() },
        MessageType::State => {
            let t_us = r.u64();
            let q = r.f32s();
            let dq = r.f32s();
            let tau = r.f32s();
            let quat = r.f32s();
            let gyro = r.f32s();
            let accel = r.f32s();
            let contacts = r.u8();
            let _reserved = r.u8();
            Message::State(StateMsg {
                t_us,
                q,
                dq,
                tau,
                quat,
                gyro,
                accel,
                contacts,
                status: r.u16(),
                rx_crc_errors: r.u32(),
                rx_bad_frames: r.u32(),
                last_cmd_seq: r.u16(),
                fault_code: r.u16(),
                rx_foreign: r.u32(),
            })
        }
        MessageType::Pong => Message::Pong {
            nonce: r.u32(),
            t_us: r.u64(),
        },
        MessageType::Error => Message::Error {
            code: r.u16(),
            detail: r.u32(),
        },
    };
    debug_assert_eq!(r.pos, t.payload_len());
    Ok(msg)
}

/// Frames raw header + payload + CRC in `raw`, then COBS-encodes it into
/// `out` followed by the `0x00` delimiter. Returns the bytes written.
fn finish(raw: &mut [u8; MAX_FRAME_LEN], n: usize, out: &mut [u8]) -> Result<usize, ProtocolError> {
    let crc = crc32(&raw[..n]);
    raw[n..n + CRC_LEN].copy_from_slice(&crc.to_le_bytes());
    let n = n + CRC_LEN;
    let needed = cobs::max_encoding_length(n) + 1;
    let k =
        cobs::try_encode(&raw[..n], out).map_err(|_| ProtocolError::BufferTooSmall { needed })?;
    *out.get_mut(k)
        .ok_or(ProtocolError::BufferTooSmall { needed })? = 0;
    Ok(k + 1)
}

fn header(raw: &mut [u8; MAX_FRAME_LEN], version: u8, msg_type: u8, seq: u16, session: u32) {
    raw[0] = version;
    raw[1] = msg_type;
    raw[2..4].copy_from_slice(&seq.to_le_bytes());
    raw[4..8].copy_from_slice(&session.to_le_bytes());
}

/// Encodes `msg` with sequence number `seq` in `session` as one complete
/// wire frame (COBS, trailing `0x00` included) into `out`; returns its
/// length. `out` of [`MAX_ENCODED_LEN`] bytes always suffices. A Command
/// that fails [`CommandMsg::validate`] is refused. No allocation.
pub fn encode(
    msg: &Message,
    seq: u16,
    session: u32,
    out: &mut [u8],
) -> Result<usize, ProtocolError> {
    if let Message::Command(c) = msg {
        c.validate()?;
    }
    let mut raw = [0u8; MAX_FRAME_LEN];
    header(
        &mut raw,
        PROTOCOL_VERSION,
        msg.msg_type() as u8,
        seq,
        session,
    );
    let n = write_payload(msg, &mut raw[HEADER_LEN..]);
    finish(&mut raw, HEADER_LEN + n, out)
}

/// Low-level encoder of an arbitrary frame (any version, type byte and
/// payload, with a correct CRC): for fault injection and tests. The payload
/// is at most [`MAX_PAYLOAD_LEN`] bytes.
pub fn encode_frame(
    version: u8,
    msg_type: u8,
    seq: u16,
    session: u32,
    payload: &[u8],
    out: &mut [u8],
) -> Result<usize, ProtocolError> {
    if payload.len() > MAX_PAYLOAD_LEN {
        return Err(ProtocolError::PayloadTooLong { len: payload.len() });
    }
    let mut raw = [0u8; MAX_FRAME_LEN];
    header(&mut raw, version, msg_type, seq, session);
    raw[HEADER_LEN..HEADER_LEN + payload.len()].copy_from_slice(payload);
    finish(&mut raw, HEADER_LEN + payload.len(), out)
}

/// The shortest frame of version 1 (whose header had no session): frames
/// this long reach the version check, so a version 1 frame is refused as
/// one ([`ProtocolError::Version`]), not as too short.
const MIN_CHECKED_LEN: usize = 4 + CRC_LEN;

/// Decodes one frame that is already COBS-decoded (no delimiter): checks,
/// in this order, the length (>= 8), the CRC, the version, the length
/// again (>= 12, a version 2 header and CRC), the type, the payload length
/// and (Command) the values.
pub fn decode_frame(raw: &[u8]) -> Result<Frame, ProtocolError> {
    if raw.len() < MIN_CHECKED_LEN {
        return Err(ProtocolError::TooShort { len: raw.len() });
    }
    let body = raw.len() - CRC_LEN;
    let computed = crc32(&raw[..body]);
    let received = u32::from_le_bytes([raw[body], raw[body + 1], raw[body + 2], raw[body + 3]]);
    if computed != received {
        return Err(ProtocolError::Crc { computed, received });
    }
    if raw[0] != PROTOCOL_VERSION {
        return Err(ProtocolError::Version { got: raw[0] });
    }
    if raw.len() < HEADER_LEN + CRC_LEN {
        return Err(ProtocolError::TooShort { len: raw.len() });
    }
    let t = MessageType::from_u8(raw[1]).ok_or(ProtocolError::UnknownType { got: raw[1] })?;
    let payload = &raw[HEADER_LEN..body];
    if payload.len() != t.payload_len() {
        return Err(ProtocolError::Length {
            msg_type: raw[1],
            got: payload.len(),
            expected: t.payload_len(),
        });
    }
    let seq = u16::from_le_bytes([raw[2], raw[3]]);
    let session = u32::from_le_bytes([raw[4], raw[5], raw[6], raw[7]]);
    Ok(Frame {
        seq,
        session,
        message: read_payload(t, payload)?,
    })
}
