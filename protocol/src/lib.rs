//! The robot bridge wire format: the frames a PC and the robot's firmware
//! exchange over a serial link, and the pure state machines both ends run.
//!
//! `docs/PROTOCOL.md` is the normative description (byte by byte); this
//! crate is its reference implementation, shared by the PC (`quadcore`
//! re-exports it as `quadcore::protocol`; `quadctl bridge`), the emulator
//! and a robot's firmware (`firmware/` is an example). It is `no_std`
//! without `alloc` and uses no `f64`, so it builds for a Cortex-M4F
//! (`thumbv7em-none-eabihf`) as it is. Everything here is pure: no I/O, no
//! clocks (time is passed in as microseconds), no allocation.
//!
//! A frame before COBS is
//! `[version u8][type u8][seq u16 LE][session u32 LE][payload ...][crc u32 LE]`,
//! the CRC being CRC-32/ISO-HDLC over every byte before it. On the wire it is
//! COBS-encoded and followed by one `0x00` delimiter. Version 2: a PC opens a
//! session (Hello, Welcome) and its Enable, Disable and Commands count only
//! in the robot's current session; [`timing`] holds every timing and stop
//! number of the link.

#![no_std]
#![forbid(unsafe_code)]

mod decoder;
mod monitor;
mod robot;
mod seq;
pub mod timing;
mod wire;

pub use decoder::{Decoder, DecoderStats};
pub use monitor::{LinkMonitor, MonitorConfig, StopReason, MAX_ERROR_WINDOW};
pub use robot::{safe_state_command, Actuation, LinkState, RobotLink, RobotLinkConfig, Tick};
pub use seq::{SeqEvent, SequenceTracker};
pub use wire::{
    crc32, decode_frame, encode, encode_frame, CommandMsg, ErrorCode, Frame, JointCommand, Message,
    MessageType, ProtocolError, StateMsg, COMMAND_PAYLOAD_LEN, CRC_LEN, ERROR_PAYLOAD_LEN,
    HEADER_LEN, HELLO_PAYLOAD_LEN, MAX_ENCODED_LEN, MAX_FRAME_LEN, MAX_PAYLOAD_LEN, NUM_JOINTS,
    PING_PAYLOAD_LEN, PONG_PAYLOAD_LEN, PROTOCOL_VERSION, STATE_PAYLOAD_LEN, WELCOME_PAYLOAD_LEN,
};

/// Status flag bits of [`StateMsg::status`].
pub mod status {
    /// The robot is in `Enabled` and applies Commands.
    pub const ENABLED: u16 = 1 << 0;
    /// The drives are damping (kp = 0, kd = damping gain, no feed-forward).
    pub const DAMPING: u16 = 1 << 1;
    /// The e-stop is latched (until power cycle).
    pub const ESTOP: u16 = 1 << 2;
    /// The command watchdog has tripped since the last Enable.
    pub const WATCHDOG_TRIPPED: u16 = 1 << 3;
    /// A fault is active (see [`super::StateMsg::fault_code`]).
    pub const FAULT: u16 = 1 << 4;
    /// Enabled and at least one Command applied since the Enable.
    pub const COMMAND_ACTIVE: u16 = 1 << 5;
    /// Every defined bit; the others are reserved and sent as 0.
    pub const ALL: u16 = ENABLED | DAMPING | ESTOP | WATCHDOG_TRIPPED | FAULT | COMMAND_ACTIVE;
}
