//! Streaming frame decoder with a fixed-size buffer.

use super::wire::{decode_frame, Frame, ProtocolError, MAX_ENCODED_LEN};

/// Counts of what a [`Decoder`] has seen (wrapping counters).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DecoderStats {
    /// Frames accepted.
    pub frames_ok: u32,
    /// Frames with a CRC mismatch.
    pub crc_errors: u32,
    /// Invalid COBS, overlong (no delimiter within `MAX_ENCODED_LEN` bytes)
    /// or too short frames.
    pub framing_errors: u32,
    /// Frames with an unsupported version.
    pub version_errors: u32,
    /// Frames whose payload length does not match their type.
    pub length_errors: u32,
    /// Frames with an unknown type byte.
    pub unknown_type: u32,
    /// Commands with NaN/inf values or negative gains.
    pub value_errors: u32,
}

impl DecoderStats {
    /// Every rejected frame.
    pub fn errors(&self) -> u32 {
        self.crc_errors
            .wrapping_add(self.framing_errors)
            .wrapping_add(self.version_errors)
            .wrapping_add(self.length_errors)
            .wrapping_add(self.unknown_type)
            .wrapping_add(self.value_errors)
    }

    /// Rejected frames other than CRC errors.
    pub fn bad_frames(&self) -> u32 {
        self.errors().wrapping_sub(self.crc_errors)
    }

    fn count(&mut self, r: &Result<Frame, ProtocolError>) {
        let c = match r {
            Ok(_) => &mut self.frames_ok,
            Err(ProtocolError::Crc { .. }) => &mut self.crc_errors,
            Err(ProtocolError::Version { .. }) => &mut self.version_errors,
            Err(ProtocolError::UnknownType { .. }) => &mut self.unknown_type,
            Err(ProtocolError::Length { .. }) => &mut self.length_errors,
            Err(ProtocolError::NonFinite { .. } | ProtocolError::NegativeGain { .. }) => {
                &mut self.value_errors
            }
            Err(_) => &mut self.framing_errors,
        };
        *c = c.wrapping_add(1);
    }
}

/// Byte-at-a-time decoder. Bytes are collected up to a `0x00` delimiter,
/// then COBS-decoded in place and checked by [`decode_frame`]. Empty frames
/// (consecutive delimiters) are ignored silently. After garbage it
/// resynchronizes at the next delimiter; more than `MAX_ENCODED_LEN - 1`
/// bytes without one give one [`ProtocolError::Overlong`] and are dropped
/// up to the next delimiter. No allocation; about 260 bytes of state.
#[derive(Clone, Debug)]
pub struct Decoder {
    buf: [u8; MAX_ENCODED_LEN],
    len: usize,
    discarding: bool,
    stats: DecoderStats,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    pub const fn new() -> Self {
        Self {
            buf: [0; MAX_ENCODED_LEN],
            len: 0,
            discarding: false,
            stats: DecoderStats {
                frames_ok: 0,
                crc_errors: 0,
                framing_errors: 0,
                version_errors: 0,
                length_errors: 0,
                unknown_type: 0,
                value_errors: 0,
            },
        }
    }

    pub fn stats(&self) -> &DecoderStats {
        &self.stats
    }

    /// Drops a partial frame (keeps the statistics).
    pub fn reset(&mut self) {
        self.len = 0;
        self.discarding = false;
    }

    /// Feeds one byte; returns a result when a frame ended (or overflowed).
    pub fn push(&mut self, byte: u8) -> Option<Result<Frame, ProtocolError>> {
        if byte == 0 {
            let n = self.len;
            let was_discarding = self.discarding;
            self.reset();
            if was_discarding || n == 0 {
                return None;
            }
            let r = match cobs::decode_in_place(&mut self.buf[..n]) {
                Ok(m) => decode_frame(&self.buf[..m]),
                Err(_) => Err(ProtocolError::Cobs),
            };
            self.stats.count(&r);
            return Some(r);
        }
        if self.discarding {
            return None;
        }
        // The longest valid encoded frame is MAX_ENCODED_LEN - 1 bytes.
        if self.len == MAX_ENCODED_LEN - 1 {
            self.discarding = true;
            self.len = 0;
            let r = Err(ProtocolError::Overlong);
            self.stats.count(&r);
            return Some(r);
        }
        self.buf[self.len] = byte;
        self.len += 1;
        None
    }

    /// Feeds a chunk of bytes, calling `f` for each frame result.
    pub fn feed(&mut self, bytes: &[u8], mut f: impl FnMut(Result<Frame, ProtocolError>)) {
        for &b in bytes {
            if let Some(r) = self.push(b) {
                f(r);
            }
        }
    }
}
