//! The robot bridge wire format: round trips, known answers (the frames in
//! docs/PROTOCOL.md), rejection and counting of every kind of bad frame,
//! resynchronization, the robot-side state machine, the PC-side monitor,
//! and no allocation in the hot paths.

use quadcore::protocol::*;

// ---------------------------------------------------------------- helpers

#[path = "support/alloc_count.rs"]
mod alloc_count;
use alloc_count::count as count_allocs;

/// SplitMix64: seeded, reproducible.
struct Rng(u64);
impl Rng {
    fn u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.u64() % n as u64) as usize
    }
    fn byte(&mut self) -> u8 {
        self.u64() as u8
    }
    /// Any f32 bit pattern that is finite.
    fn finite_f32(&mut self) -> f32 {
        loop {
            let v = f32::from_bits(self.u64() as u32);
            if v.is_finite() {
                return v;
            }
        }
    }
}

fn hex(b: &[u8]) -> String {
    b.iter()
        .map(|x| format!("{x:02X}"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn enc(msg: &Message, seq: u16) -> Vec<u8> {
    let mut out = [0u8; MAX_ENCODED_LEN];
    let n = encode(msg, seq, &mut out).expect("encode");
    out[..n].to_vec()
}

/// The frame before COBS (without delimiter).
fn raw_of(wire: &[u8]) -> Vec<u8> {
    assert_eq!(*wire.last().unwrap(), 0);
    let mut v = wire[..wire.len() - 1].to_vec();
    let n = cobs::decode_in_place(&mut v).unwrap();
    v.truncate(n);
    v
}

fn decode_all(bytes: &[u8]) -> (Vec<Result<Frame, ProtocolError>>, DecoderStats) {
    let mut d = Decoder::new();
    let mut v = Vec::new();
    d.feed(bytes, |r| v.push(r));
    (v, *d.stats())
}

fn decode_one(bytes: &[u8]) -> Result<Frame, ProtocolError> {
    let (v, _) = decode_all(bytes);
    assert_eq!(v.len(), 1, "expected one frame result, got {v:?}");
    v[0]
}

fn command(t_us: u32, f: impl Fn(usize, usize) -> f32) -> CommandMsg {
    let mut c = CommandMsg {
        t_us,
        ..Default::default()
    };
    for (j, jc) in c.joints.iter_mut().enumerate() {
        *jc = JointCommand {
            q: f(j, 0),
            dq: f(j, 1),
            tau_ff: f(j, 2),
            kp: f(j, 3),
            kd: f(j, 4),
        };
    }
    c
}

fn sample_command() -> CommandMsg {
    command(1_000_000, |j, k| match k {
        0 => 0.1 * j as f32 - 0.5,
        1 => -0.25,
        2 => 1.5,
        3 => 40.0,
        _ => 1.0,
    })
}

fn random_command_buf(r: &mut Rng) -> CommandMsg {
    let vals: Vec<f32> = (0..60).map(|_| r.finite_f32()).collect();
    command(r.u64() as u32, |j, k| {
        let v = vals[j * 5 + k];
        if k >= 3 {
            v.abs()
        } else {
            v
        }
    })
}

fn random_state(r: &mut Rng) -> StateMsg {
    let mut s = StateMsg {
        t_us: r.u64(),
        contacts: r.byte() & 0x0F,
        status: r.u64() as u16,
        rx_crc_errors: r.u64() as u32,
        rx_bad_frames: r.u64() as u32,
        last_cmd_seq: r.u64() as u16,
        fault_code: r.u64() as u16,
        last_cmd_t_us: r.u64() as u32,
        ..Default::default()
    };
    for v in
        s.q.iter_mut()
            .chain(&mut s.dq)
            .chain(&mut s.tau)
            .chain(&mut s.quat)
            .chain(&mut s.gyro)
            .chain(&mut s.accel)
    {
        *v = f32::from_bits(r.u64() as u32); // any pattern, NaN included
    }
    s
}

fn level_state() -> StateMsg {
    StateMsg {
        t_us: 123_456,
        quat: [1.0, 0.0, 0.0, 0.0],
        accel: [0.0, 0.0, 9.81],
        contacts: 0x0F,
        status: status::ENABLED | status::COMMAND_ACTIVE,
        ..Default::default()
    }
}

fn all_messages() -> Vec<Message> {
    let mut r = Rng(7);
    vec![
        Message::Command(sample_command()),
        Message::Enable,
        Message::Disable,
        Message::EStop,
        Message::Ping { nonce: 0xDEAD_BEEF },
        Message::State(level_state()),
        Message::Pong {
            nonce: 0xDEAD_BEEF,
            t_us: u64::MAX,
        },
        Message::error(ErrorCode::WatchdogTripped, 50_000),
        Message::State(random_state(&mut r)),
    ]
}

/// Round trip, compared bit for bit: decode gives the same message and
/// re-encoding gives the same bytes.
fn assert_round_trip(msg: &Message, seq: u16) {
    let wire = enc(msg, seq);
    assert_eq!(wire.len(), msg.msg_type().encoded_len());
    assert!(wire[..wire.len() - 1].iter().all(|b| *b != 0));
    let f = decode_one(&wire).unwrap_or_else(|e| panic!("{msg:?}: {e}"));
    assert_eq!(f.seq, seq);
    assert_eq!(enc(&f.message, seq), wire, "bits differ for {msg:?}");
    assert_eq!(f.message.msg_type(), msg.msg_type());
}

// ---------------------------------------------------------------- CRC, sizes

#[test]
fn crc_is_crc32_iso_hdlc_with_its_check_value() {
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    assert_eq!(crc32(b""), 0);
}

#[test]
fn frame_sizes() {
    assert_eq!(MAX_FRAME_LEN, 252);
    assert_eq!(MAX_ENCODED_LEN, 254);
    assert_eq!(COMMAND_PAYLOAD_LEN, 244);
    assert_eq!(STATE_PAYLOAD_LEN, 212);
    assert_eq!(MessageType::Command.encoded_len(), 254);
    assert_eq!(MessageType::State.encoded_len(), 222);
    assert_eq!(MessageType::Enable.encoded_len(), 10);
    assert_eq!(MessageType::Ping.encoded_len(), 14);
    assert_eq!(MessageType::Pong.encoded_len(), 22);
    assert_eq!(MessageType::Error.encoded_len(), 16);
    for t in MessageType::ALL {
        assert_eq!(MessageType::from_u8(t as u8), Some(t));
        assert!(t.encoded_len() <= MAX_ENCODED_LEN);
    }
    for c in ErrorCode::ALL {
        assert_eq!(ErrorCode::from_u16(c as u16), Some(c));
    }
    // Bandwidth at 400 Hz each way (10 bits per byte on a UART 8N1): the
    // Command stream does not fit 921600 baud, both fit 2 Mbaud at about half load.
    let cmd_bps = 400 * 10 * MessageType::Command.encoded_len();
    let state_bps = 400 * 10 * MessageType::State.encoded_len();
    println!("PC->robot {cmd_bps} bit/s, robot->PC {state_bps} bit/s");
    assert_eq!((cmd_bps, state_bps), (1_016_000, 888_000));
    assert!(cmd_bps > 921_600);
    assert!(cmd_bps * 100 / 2_000_000 == 50 && state_bps * 100 / 2_000_000 == 44);
}

#[test]
fn small_buffers_are_refused() {
    let msg = Message::Command(sample_command());
    let mut out = [0u8; MAX_ENCODED_LEN];
    for n in 0..MAX_ENCODED_LEN {
        assert!(matches!(
            encode(&msg, 1, &mut out[..n]),
            Err(ProtocolError::BufferTooSmall { needed: 254 })
        ));
    }
    assert_eq!(encode(&msg, 1, &mut out), Ok(254));
    assert_eq!(
        encode_frame(1, 1, 0, &[0u8; MAX_PAYLOAD_LEN + 1], &mut out),
        Err(ProtocolError::PayloadTooLong { len: 245 })
    );
}

// ---------------------------------------------------------------- round trips

#[test]
fn every_message_round_trips() {
    for (i, m) in all_messages().iter().enumerate() {
        for seq in [0u16, 1, 0x00FF, 0x0100, 0x7FFF, 0x8000, 0xFFFE, 0xFFFF] {
            assert_round_trip(m, seq.wrapping_add(i as u16));
        }
        let f = decode_one(&enc(m, 42)).unwrap();
        if !matches!(m, Message::State(_)) || i == 5 {
            assert_eq!(&f.message, m);
        }
    }
}

#[test]
fn extreme_values_round_trip_bit_exactly() {
    let specials = [
        0.0,
        -0.0,
        f32::MIN_POSITIVE,
        -f32::MIN_POSITIVE,
        f32::from_bits(1), // smallest subnormal
        -f32::from_bits(1),
        f32::from_bits(0x007F_FFFF), // largest subnormal
        f32::MAX,
        f32::MIN,
        f32::EPSILON,
        1.0,
        -1.0,
    ];
    for (i, &v) in specials.iter().enumerate() {
        let gain = if v.is_sign_negative() { -v } else { v };
        let c = command(u32::MAX - i as u32, |j, k| match k {
            3 | 4 => gain,
            _ => specials[(i + j + k) % specials.len()],
        });
        let m = Message::Command(c);
        assert_round_trip(&m, i as u16);
        // -0.0 gains are accepted (not negative).
        let f = decode_one(&enc(&m, 0)).unwrap();
        let Message::Command(d) = f.message else {
            panic!()
        };
        for (a, b) in c.joints.iter().zip(&d.joints) {
            assert_eq!(a.q.to_bits(), b.q.to_bits());
            assert_eq!(a.dq.to_bits(), b.dq.to_bits());
            assert_eq!(a.tau_ff.to_bits(), b.tau_ff.to_bits());
            assert_eq!(a.kp.to_bits(), b.kp.to_bits());
            assert_eq!(a.kd.to_bits(), b.kd.to_bits());
        }
        let mut s = level_state();
        s.q = [v; 12];
        s.dq = [-v; 12];
        s.tau
            .iter_mut()
            .enumerate()
            .for_each(|(k, x)| *x = specials[k % specials.len()]);
        s.t_us = if i % 2 == 0 { u64::MAX } else { 0 };
        s.rx_crc_errors = u32::MAX;
        s.last_cmd_seq = u16::MAX;
        assert_round_trip(&Message::State(s), 0xFFFF);
    }
    // State carries NaN and inf through unchanged (the PC monitor judges).
    let mut s = level_state();
    s.q[0] = f32::NAN;
    s.q[1] = f32::from_bits(0xFFC0_0001);
    s.dq[0] = f32::INFINITY;
    s.tau[0] = f32::NEG_INFINITY;
    assert_round_trip(&Message::State(s), 9);
    for (code, detail) in [(0u16, 0u32), (u16::MAX, u32::MAX), (0x0100, 7)] {
        assert_round_trip(&Message::Error { code, detail }, 3);
    }
    for nonce in [0, 1, u32::MAX] {
        assert_round_trip(&Message::Ping { nonce }, 3);
        assert_round_trip(&Message::Pong { nonce, t_us: 0 }, 3);
    }
}

#[test]
fn random_messages_round_trip() {
    let mut r = Rng(0x5EED);
    for i in 0..2000u32 {
        let seq = r.u64() as u16;
        let m = if i % 2 == 0 {
            Message::Command(random_command_buf(&mut r))
        } else {
            Message::State(random_state(&mut r))
        };
        assert_round_trip(&m, seq);
    }
}

// ---------------------------------------------------------------- known answers

const PING_RAW: &str = "01 05 01 00 78 56 34 12 3B 7B C5 BE";
const PING_WIRE: &str = "04 01 05 01 09 78 56 34 12 3B 7B C5 BE 00";
const ENABLE_RAW: &str = "01 02 02 00 95 0E 4A A8";
const ENABLE_WIRE: &str = "04 01 02 02 05 95 0E 4A A8 00";
const COMMAND_RAW_HEAD: &str = "01 01 03 00 40 42 0F 00 00 00 00 BF 00 00 80 BE \
                                00 00 C0 3F 00 00 20 42 00 00 80 3F CD CC CC BE";
const COMMAND_WIRE_HEAD: &str = "04 01 01 03 04 40 42 0F 01 01 01 02 BF 01 03 80 \
                                 BE 01 03 C0 3F 01 03 20 42 01 07 80 3F CD CC CC";
const COMMAND_WIRE_TAIL: &str = "07 80 3F F3 C4 68 83 00";

fn example_frames() -> (Vec<u8>, Vec<u8>, Vec<u8>) {
    (
        enc(&Message::Ping { nonce: 0x1234_5678 }, 1),
        enc(&Message::Enable, 2),
        enc(&Message::Command(sample_command()), 3),
    )
}

#[test]
fn documented_examples_known_answers() {
    let (ping, enable, cmd) = example_frames();
    assert_eq!(hex(&raw_of(&ping)), PING_RAW);
    assert_eq!(hex(&ping), PING_WIRE);
    assert_eq!(hex(&raw_of(&enable)), ENABLE_RAW);
    assert_eq!(hex(&enable), ENABLE_WIRE);
    assert_eq!(hex(&raw_of(&cmd)[..32]), COMMAND_RAW_HEAD);
    assert_eq!(hex(&cmd[..32]), COMMAND_WIRE_HEAD);
    assert_eq!(hex(&cmd[cmd.len() - 8..]), COMMAND_WIRE_TAIL);
    assert_eq!(cmd.len(), 254);
    // And the document shows exactly these bytes (16 per line there).
    let doc = include_str!("../../docs/PROTOCOL.md");
    let lines = |s: &str| -> Vec<String> {
        let b: Vec<&str> = s.split(' ').collect();
        b.chunks(16).map(|c| c.join(" ")).collect()
    };
    for s in [
        PING_RAW,
        PING_WIRE,
        ENABLE_RAW,
        ENABLE_WIRE,
        COMMAND_RAW_HEAD,
        COMMAND_WIRE_HEAD,
        COMMAND_WIRE_TAIL,
    ]
    .iter()
    .flat_map(|s| lines(s))
    {
        assert!(doc.contains(&s), "docs/PROTOCOL.md lacks `{s}`");
    }
    // The documented bytes decode back to the documented messages.
    let f = decode_one(&ping).unwrap();
    assert_eq!(
        f,
        Frame {
            seq: 1,
            message: Message::Ping { nonce: 0x1234_5678 }
        }
    );
    assert_eq!(decode_one(&enable).unwrap().message, Message::Enable);
}

// ---------------------------------------------------------------- rejections

#[test]
fn each_kind_of_bad_frame_is_rejected_and_counted() {
    let mut out = [0u8; MAX_ENCODED_LEN];
    let mut d = Decoder::new();
    let push = |bytes: &[u8], d: &mut Decoder| {
        let mut v = Vec::new();
        d.feed(bytes, |r| v.push(r));
        v
    };
    // Wrong version.
    let n = encode_frame(2, MessageType::Enable as u8, 0, &[], &mut out).unwrap();
    assert_eq!(
        push(&out[..n], &mut d),
        [Err(ProtocolError::Version { got: 2 })]
    );
    // Unknown type.
    let n = encode_frame(1, 0x42, 0, &[], &mut out).unwrap();
    assert_eq!(
        push(&out[..n], &mut d),
        [Err(ProtocolError::UnknownType { got: 0x42 })]
    );
    // Wrong payload length (one byte too short, one too long, empty).
    for (t, len) in [
        (MessageType::Ping, 3),
        (MessageType::Ping, 5),
        (MessageType::Enable, 1),
        (MessageType::Command, 243),
        (MessageType::State, 0),
    ] {
        let n = encode_frame(1, t as u8, 0, &vec![1u8; len], &mut out).unwrap();
        assert_eq!(
            push(&out[..n], &mut d),
            [Err(ProtocolError::Length {
                msg_type: t as u8,
                got: len,
                expected: t.payload_len()
            })]
        );
    }
    // Bad CRC (a payload bit flipped before COBS).
    let mut raw = raw_of(&enc(&Message::Ping { nonce: 5 }, 1));
    raw[5] ^= 0x10;
    let mut w = vec![0u8; MAX_ENCODED_LEN];
    let m = cobs::encode(&raw, &mut w);
    w.truncate(m);
    w.push(0);
    assert!(matches!(
        push(&w, &mut d)[..],
        [Err(ProtocolError::Crc { .. })]
    ));
    // Too short: 1..=7 decoded bytes.
    for k in 1..8 {
        let raw = vec![0x11u8; k];
        let mut w = vec![0u8; k + 2];
        let m = cobs::encode(&raw, &mut w);
        w.truncate(m);
        w.push(0);
        assert_eq!(push(&w, &mut d), [Err(ProtocolError::TooShort { len: k })]);
    }
    // Invalid COBS: a code byte pointing past the delimiter.
    assert_eq!(
        push(&[0x05, 0x01, 0x02, 0x00], &mut d),
        [Err(ProtocolError::Cobs)]
    );
    // Overlong: 300 non-zero bytes, then the delimiter: one error only,
    // then a valid frame decodes.
    let mut w = vec![0x33u8; 300];
    w.push(0);
    w.extend(enc(&Message::Enable, 9));
    let v = push(&w, &mut d);
    assert_eq!(v.len(), 2);
    assert_eq!(v[0], Err(ProtocolError::Overlong));
    assert_eq!(v[1].unwrap().message, Message::Enable);
    // Empty frames are ignored, not counted.
    assert!(push(&[0, 0, 0], &mut d).is_empty());
    let s = *d.stats();
    assert_eq!(
        s,
        DecoderStats {
            frames_ok: 1,
            crc_errors: 1,
            framing_errors: 7 + 1 + 1,
            version_errors: 1,
            length_errors: 5,
            unknown_type: 1,
            value_errors: 0,
        }
    );
    assert_eq!(s.errors(), 17);
    assert_eq!(s.bad_frames(), 16);
}

#[test]
fn non_finite_and_negative_gain_commands_are_rejected() {
    let mut out = [0u8; MAX_ENCODED_LEN];
    let mut d = Decoder::new();
    let mut expected = 0;
    for joint in [0usize, 5, 11] {
        for field in 0..5 {
            for bad in [
                f32::NAN,
                f32::INFINITY,
                f32::NEG_INFINITY,
                -1.0,
                -f32::MIN_POSITIVE,
            ] {
                let c = command(7, |j, k| if j == joint && k == field { bad } else { 0.5 });
                let negative = bad.is_finite();
                if negative && field < 3 {
                    // Negative targets and torques are fine.
                    assert!(c.validate().is_ok());
                    continue;
                }
                let want = if negative {
                    ProtocolError::NegativeGain {
                        joint: joint as u8,
                        field: field as u8,
                    }
                } else {
                    ProtocolError::NonFinite {
                        joint: joint as u8,
                        field: field as u8,
                    }
                };
                // encode refuses it ...
                assert_eq!(encode(&Message::Command(c), 0, &mut out), Err(want));
                // ... and a hand-made frame with it is rejected on decode.
                let mut payload = [0u8; COMMAND_PAYLOAD_LEN];
                payload[..4].copy_from_slice(&7u32.to_le_bytes());
                for j in 0..12 {
                    let f = [
                        c.joints[j].q,
                        c.joints[j].dq,
                        c.joints[j].tau_ff,
                        c.joints[j].kp,
                        c.joints[j].kd,
                    ];
                    for (k, v) in f.iter().enumerate() {
                        let o = 4 + 20 * j + 4 * k;
                        payload[o..o + 4].copy_from_slice(&v.to_le_bytes());
                    }
                }
                let n = encode_frame(1, 0x01, 3, &payload, &mut out).unwrap();
                let mut got = None;
                d.feed(&out[..n], |r| got = Some(r));
                assert_eq!(got, Some(Err(want)));
                assert!(!want.to_string().is_empty());
                expected += 1;
            }
        }
    }
    assert_eq!(d.stats().value_errors, expected);
    assert_eq!(d.stats().frames_ok, 0);
}

#[test]
fn truncated_frames_are_rejected_and_counted() {
    for m in all_messages() {
        let w = enc(&m, 77);
        for cut in 1..w.len() - 1 {
            let mut t = w[..cut].to_vec();
            t.push(0);
            let (v, s) = decode_all(&t);
            assert_eq!(v.len(), 1);
            assert!(v[0].is_err(), "truncated at {cut}: {:?}", v[0]);
            assert_eq!(s.frames_ok, 0);
            assert_eq!(s.errors(), 1);
        }
    }
}

#[test]
fn every_single_bit_flip_of_a_command_frame_is_rejected() {
    let w = enc(&Message::Command(sample_command()), 0x1234);
    let mut flips = 0;
    for i in 0..w.len() {
        for b in 0..8 {
            let mut t = w.clone();
            t[i] ^= 1 << b;
            // A flip may create or remove a delimiter; close with one more.
            t.push(0);
            let (v, s) = decode_all(&t);
            assert!(
                v.iter().all(|r| r.is_err()),
                "flip of bit {b} of byte {i} accepted"
            );
            assert_eq!(s.frames_ok, 0);
            assert_eq!(s.errors() as usize, v.len());
            assert!(!v.is_empty() || i == w.len() - 1);
            flips += 1;
        }
    }
    assert_eq!(flips, 254 * 8);
}

#[test]
fn random_bytes_never_panic_and_every_result_is_counted() {
    let mut r = Rng(0xF022);
    let mut d = Decoder::new();
    let mut results = 0u32;
    let mut oks = 0u32;
    for case in 0..20_000 {
        let len = r.below(400);
        // Half the cases are sparse in zeros, so long runs and overlong
        // frames happen too.
        let zero_every = if case % 2 == 0 { 16 } else { 1000 };
        let bytes: Vec<u8> = (0..len)
            .map(|_| {
                if r.below(zero_every) == 0 {
                    0
                } else {
                    r.byte() | 1
                }
            })
            .collect();
        d.feed(&bytes, |res| {
            results += 1;
            oks += res.is_ok() as u32;
        });
    }
    let s = *d.stats();
    assert_eq!(s.frames_ok, oks);
    assert_eq!(s.frames_ok + s.errors(), results);
    assert!(results > 10_000);
    assert!(s.framing_errors > 0 && s.crc_errors > 0);
    assert_eq!(oks, 0, "random bytes made a valid frame");
}

#[test]
fn frames_embedded_in_garbage_are_all_recovered() {
    let mut r = Rng(0xBADC0DE);
    let mut stream = Vec::new();
    let mut sent = Vec::new();
    for i in 0..2000u16 {
        // Garbage of any content (zeros included), then a delimiter.
        let g = r.below(300);
        stream.extend((0..g).map(|_| r.byte()));
        stream.push(0);
        let m = match i % 3 {
            0 => Message::Command(random_command_buf(&mut r)),
            1 => Message::State(random_state(&mut r)),
            _ => Message::Ping {
                nonce: r.u64() as u32,
            },
        };
        stream.extend(enc(&m, i));
        sent.push((i, enc(&m, i)));
    }
    let mut d = Decoder::new();
    let mut got = Vec::new();
    // Feed in random-sized chunks.
    let mut at = 0;
    while at < stream.len() {
        let n = (1 + r.below(64)).min(stream.len() - at);
        d.feed(&stream[at..at + n], |res| {
            if let Ok(f) = res {
                got.push(f)
            }
        });
        at += n;
    }
    assert_eq!(got.len(), sent.len());
    for (f, (seq, wire)) in got.iter().zip(&sent) {
        assert_eq!(f.seq, *seq);
        assert_eq!(&enc(&f.message, f.seq), wire);
    }
    assert_eq!(d.stats().frames_ok, 2000);
    assert!(d.stats().errors() > 0);
}

#[test]
fn garbage_without_a_delimiter_costs_only_the_next_frame() {
    let mut stream = vec![0x55u8, 0x66, 0x77];
    stream.extend(enc(&Message::Enable, 1)); // merged with the garbage: lost
    stream.extend(enc(&Message::Disable, 2));
    let (v, s) = decode_all(&stream);
    assert_eq!(v.len(), 2);
    assert!(v[0].is_err());
    assert_eq!(v[1].unwrap().message, Message::Disable);
    assert_eq!(s.frames_ok, 1);
    // A 0x00 before a frame (a sender may send one) shields it: the
    // garbage becomes a frame of its own, rejected.
    let mut stream = vec![0x55u8, 0x66, 0x77, 0x00];
    stream.extend(enc(&Message::Enable, 1));
    let (v, s) = decode_all(&stream);
    assert_eq!(v.len(), 2);
    assert_eq!(v[0], Err(ProtocolError::Cobs));
    assert_eq!(v[1].unwrap().message, Message::Enable);
    assert_eq!((s.frames_ok, s.framing_errors), (1, 1));
}

#[test]
fn back_to_back_frames_decode_in_order() {
    let msgs = all_messages();
    let mut stream = Vec::new();
    for round in 0..50u16 {
        for (i, m) in msgs.iter().enumerate() {
            stream.extend(enc(m, round * 100 + i as u16));
        }
    }
    let (v, s) = decode_all(&stream);
    assert_eq!(v.len(), 50 * msgs.len());
    for (k, r) in v.iter().enumerate() {
        let f = r.unwrap();
        let (round, i) = (k / msgs.len(), k % msgs.len());
        assert_eq!(f.seq, (round * 100 + i) as u16);
        assert_eq!(f.message.msg_type(), msgs[i].msg_type());
    }
    assert_eq!(s.errors(), 0);
    // push() byte by byte gives the same.
    let mut d = Decoder::new();
    let n = stream.iter().filter_map(|b| d.push(*b)).count();
    assert_eq!(n, v.len());
}

// ---------------------------------------------------------------- sequence

#[test]
fn sequence_tracker_gaps_duplicates_reordering_and_wrap() {
    let mut t = SequenceTracker::new();
    assert_eq!(t.observe(65533), SeqEvent::First);
    assert_eq!(t.observe(65534), SeqEvent::InOrder);
    assert_eq!(t.observe(65535), SeqEvent::InOrder);
    assert_eq!(t.observe(0), SeqEvent::InOrder);
    assert_eq!(t.observe(0), SeqEvent::Duplicate);
    assert_eq!(t.observe(3), SeqEvent::Gap { missed: 2 });
    assert_eq!(t.observe(2), SeqEvent::Stale { behind: 1 });
    assert_eq!(t.observe(65535), SeqEvent::Stale { behind: 4 });
    assert_eq!(t.observe(4), SeqEvent::InOrder);
    assert_eq!(t.observe(4 + 0x7FFF), SeqEvent::Gap { missed: 0x7FFE });
    assert_eq!(t.newest(), Some(4 + 0x7FFF));
    assert_eq!(t.observe(4), SeqEvent::Stale { behind: 0x7FFF });
    assert_eq!(
        (t.received, t.missed, t.duplicates, t.stale),
        (11, 2 + 0x7FFE, 1, 3)
    );
    t.reset();
    assert_eq!(t.observe(4), SeqEvent::First);
    assert!(SeqEvent::Gap { missed: 1 }.is_new() && !SeqEvent::Duplicate.is_new());
}

// ---------------------------------------------------------------- robot link

fn frame(seq: u16, message: Message) -> Frame {
    Frame { seq, message }
}

const MS: u64 = 1000;

#[test]
fn robot_link_enable_command_and_watchdog_trips_at_exactly_the_timeout() {
    let mut l = RobotLink::new(RobotLinkConfig::default());
    assert_eq!(l.state(), LinkState::Disabled);
    assert_eq!(l.tick(0).actuation, Actuation::Off);
    // Commands before Enable are ignored and reported.
    let c = sample_command();
    assert_eq!(
        l.on_frame(0, &frame(1, Message::Command(c))),
        Some(Message::error(ErrorCode::NotEnabled, 0))
    );
    assert_eq!(l.on_frame(10 * MS, &frame(2, Message::Enable)), None);
    assert_eq!(l.state(), LinkState::Enabled);
    // Enabled without a command yet: damping.
    assert_eq!(l.tick(10 * MS).actuation, Actuation::Damp { kd: 1.0 });
    assert_eq!(l.status_flags(), status::ENABLED);
    // 400 Hz commands keep it enabled.
    let mut t = 10 * MS;
    for seq in 3..100u16 {
        t += 2500;
        assert_eq!(l.on_frame(t, &frame(seq, Message::Command(c))), None);
        assert_eq!(l.tick(t).actuation, Actuation::Command(c));
    }
    assert_eq!(l.status_flags(), status::ENABLED | status::COMMAND_ACTIVE);
    let mut s = StateMsg::default();
    l.fill_state(&mut s);
    assert_eq!((s.last_cmd_seq, s.last_cmd_t_us), (99, c.t_us));
    // Silence: still applying at timeout - 1 us, damping at the timeout.
    let last = t;
    let tk = l.tick(last + 50 * MS - 1);
    assert_eq!(tk.actuation, Actuation::Command(c));
    assert_eq!(tk.report, None);
    let tk = l.tick(last + 50 * MS);
    assert_eq!(tk.actuation, Actuation::Damp { kd: 1.0 });
    assert_eq!(
        tk.report,
        Some(Message::error(ErrorCode::WatchdogTripped, 50_000))
    );
    assert_eq!(l.state(), LinkState::Damping);
    assert!(l.watchdog_tripped());
    assert_eq!(l.status_flags(), status::DAMPING | status::WATCHDOG_TRIPPED);
    assert_eq!(l.tick(last + 51 * MS).report, None); // reported once
                                                     // It stays damping, whatever Commands come, until a new Enable.
    for k in 0..1000u64 {
        let now = last + 60 * MS + k * 2500;
        l.on_frame(now, &frame(100 + k as u16, Message::Command(c)));
        assert_eq!(l.tick(now).actuation, Actuation::Damp { kd: 1.0 });
    }
    let now = last + 3_000 * MS;
    l.on_frame(now, &frame(2000, Message::Enable));
    assert_eq!(l.state(), LinkState::Enabled);
    assert!(!l.watchdog_tripped());
    // The watchdog also runs from the Enable when no Command follows.
    assert_eq!(
        l.tick(now + 50 * MS - 1).actuation,
        Actuation::Damp { kd: 1.0 }
    );
    assert_eq!(l.state(), LinkState::Enabled);
    l.tick(now + 50 * MS);
    assert_eq!(l.state(), LinkState::Damping);
}

#[test]
fn robot_link_a_command_after_the_timeout_is_not_applied() {
    let mut l = RobotLink::new(RobotLinkConfig::default());
    l.on_frame(0, &frame(1, Message::Enable));
    let c = sample_command();
    l.on_frame(MS, &frame(2, Message::Command(c)));
    // No tick in between: the late command still finds the watchdog tripped.
    let r = l.on_frame(51 * MS, &frame(3, Message::Command(c)));
    assert_eq!(r, Some(Message::error(ErrorCode::NotEnabled, 2)));
    assert_eq!(l.tick(51 * MS).actuation, Actuation::Damp { kd: 1.0 });
}

#[test]
fn robot_link_stale_and_duplicate_commands_are_ignored() {
    let cfg = RobotLinkConfig {
        min_error_interval_us: 0,
        ..Default::default()
    };
    let mut l = RobotLink::new(cfg);
    l.on_frame(0, &frame(10, Message::Enable));
    let a = sample_command();
    let mut b = a;
    b.joints[0].q = 1.0;
    assert_eq!(l.on_frame(1, &frame(12, Message::Command(a))), None);
    assert_eq!(
        l.on_frame(2, &frame(11, Message::Command(b))),
        Some(Message::error(ErrorCode::StaleCommand, 11))
    );
    assert_eq!(
        l.on_frame(3, &frame(12, Message::Command(b))),
        Some(Message::error(ErrorCode::StaleCommand, 12))
    );
    assert_eq!(l.tick(4).actuation, Actuation::Command(a));
    // A stale command does not feed the watchdog.
    assert_eq!(l.tick(1 + 50 * MS).actuation, Actuation::Damp { kd: 1.0 });
}

#[test]
fn robot_link_disable_damps_then_disables() {
    let mut l = RobotLink::new(RobotLinkConfig::default());
    l.on_frame(0, &frame(1, Message::Enable));
    l.on_frame(MS, &frame(2, Message::Command(sample_command())));
    l.on_frame(2 * MS, &frame(3, Message::Disable));
    assert_eq!(l.state(), LinkState::Damping);
    assert_eq!(l.tick(2 * MS).actuation, Actuation::Damp { kd: 1.0 });
    assert_eq!(l.tick(1002 * MS - 1).actuation, Actuation::Damp { kd: 1.0 });
    assert_eq!(l.tick(1002 * MS).actuation, Actuation::Off);
    assert_eq!(l.state(), LinkState::Disabled);
    assert!(!l.watchdog_tripped());
    assert_eq!(l.status_flags(), 0);
    // Disable after a watchdog trip also ends in Disabled.
    l.on_frame(2000 * MS, &frame(4, Message::Enable));
    l.tick(2050 * MS);
    assert_eq!(l.state(), LinkState::Damping);
    l.on_frame(2060 * MS, &frame(5, Message::Disable));
    l.tick(3060 * MS);
    assert_eq!(l.state(), LinkState::Disabled);
    assert!(l.watchdog_tripped()); // kept until the next Enable
}

#[test]
fn robot_link_estop_latches() {
    for before in [LinkState::Disabled, LinkState::Enabled, LinkState::Damping] {
        let mut l = RobotLink::new(RobotLinkConfig::default());
        match before {
            LinkState::Enabled => {
                l.on_frame(0, &frame(1, Message::Enable));
                l.on_frame(1, &frame(2, Message::Command(sample_command())));
            }
            LinkState::Damping => {
                l.on_frame(0, &frame(1, Message::Enable));
                l.tick(60 * MS);
            }
            _ => {}
        }
        assert_eq!(l.state(), before);
        l.on_frame(100 * MS, &frame(10, Message::EStop));
        assert_eq!(l.state(), LinkState::EStopped);
        assert_eq!(
            l.status_flags() & (status::ESTOP | status::DAMPING),
            status::ESTOP | status::DAMPING
        );
        assert_eq!(
            l.on_frame(200 * MS, &frame(11, Message::Enable)),
            Some(Message::error(ErrorCode::EStopLatched, 0))
        );
        l.on_frame(300 * MS, &frame(12, Message::Disable));
        l.on_frame(400 * MS, &frame(13, Message::Command(sample_command())));
        for t in [400 * MS, 10_000 * MS, 1_000_000 * MS] {
            assert_eq!(l.tick(t).actuation, Actuation::Damp { kd: 1.0 });
            assert_eq!(l.state(), LinkState::EStopped);
        }
        // Only a power cycle (a new RobotLink) clears it.
        assert_eq!(RobotLink::new(*l.config()).state(), LinkState::Disabled);
    }
}

#[test]
fn robot_link_ping_errors_faults_and_rate_limit() {
    let mut l = RobotLink::new(RobotLinkConfig::default());
    assert_eq!(
        l.on_frame(5, &frame(1, Message::Ping { nonce: 99 })),
        Some(Message::Pong { nonce: 99, t_us: 5 })
    );
    // Decode errors: counted, reported at most every 20 ms.
    let crc = ProtocolError::Crc {
        computed: 1,
        received: 2,
    };
    assert_eq!(
        l.on_decode_error(MS, &crc),
        Some(Message::error(ErrorCode::Crc, 1))
    );
    assert_eq!(l.on_decode_error(2 * MS, &crc), None);
    assert_eq!(l.on_decode_error(3 * MS, &ProtocolError::Cobs), None);
    assert_eq!(
        l.on_decode_error(21 * MS, &ProtocolError::UnknownType { got: 0x42 }),
        Some(Message::error(ErrorCode::UnknownType, 0x42))
    );
    let mut s = StateMsg::default();
    l.fill_state(&mut s);
    assert_eq!((s.rx_crc_errors, s.rx_bad_frames), (2, 2));
    // A fault damps and blocks Enable until cleared.
    l.on_frame(30 * MS, &frame(2, Message::Enable));
    l.set_fault(31 * MS, 0x0101);
    assert_eq!(l.state(), LinkState::Damping);
    assert_eq!(l.status_flags(), status::DAMPING | status::FAULT);
    assert_eq!(
        l.on_frame(32 * MS, &frame(3, Message::Enable)),
        Some(Message::error(ErrorCode::FaultActive, 0x0101))
    );
    l.clear_fault();
    assert_eq!(l.on_frame(33 * MS, &frame(4, Message::Enable)), None);
    assert_eq!(l.state(), LinkState::Enabled);
}

// ---------------------------------------------------------------- PC monitor

#[test]
fn monitor_stops_after_n_missing_states() {
    let mut m = LinkMonitor::new(MonitorConfig::default(), 0);
    let s = level_state();
    let mut t = 0;
    for seq in 0..400u16 {
        t = seq as u64 * 2500;
        m.on_frame(t, &frame(seq, Message::State(s)));
        assert_eq!(m.poll(t), None);
    }
    assert!(m.armed());
    // 10 ticks (25 ms) without a State: stop at exactly 25 ms.
    assert_eq!(m.poll(t + 25 * MS - 1), None);
    assert_eq!(
        m.poll(t + 25 * MS),
        Some(StopReason::StateTimeout { age_us: 25 * MS })
    );
    // Latched: a late State does not clear it.
    m.on_frame(t + 26 * MS, &frame(400, Message::State(s)));
    assert!(m.poll(t + 26 * MS).is_some());
    m.reset(t + 26 * MS);
    assert_eq!(m.poll(t + 26 * MS), None);
    // Duplicates or stale States do not count as fresh.
    let mut m = LinkMonitor::new(MonitorConfig::default(), 0);
    m.on_frame(0, &frame(5, Message::State(s)));
    for k in 1..20u64 {
        m.on_frame(k * 2500, &frame(5 - (k % 3) as u16, Message::State(s)));
    }
    assert!(matches!(
        m.poll(25 * MS),
        Some(StopReason::StateTimeout { .. })
    ));
    // Nothing at all from the start also stops.
    let mut m = LinkMonitor::new(MonitorConfig::default(), 1000);
    assert_eq!(m.poll(1000 + 25 * MS - 1), None);
    assert!(m.poll(1000 + 25 * MS).is_some());
}

#[test]
fn monitor_stops_above_the_error_rate() {
    let s = level_state();
    let err = ProtocolError::Crc {
        computed: 0,
        received: 1,
    };
    // 10 bad in every 200 (5 %) is tolerated, for ever.
    let mut m = LinkMonitor::new(MonitorConfig::default(), 0);
    let mut seq = 0u16;
    for k in 0..10_000u32 {
        let t = k as u64 * 2500;
        if k % 20 == 0 {
            m.on_decode_error(&err);
        } else {
            m.on_frame(t, &frame(seq, Message::State(s)));
            seq = seq.wrapping_add(1);
        }
        assert_eq!(m.poll(t), None, "at {k}");
    }
    assert_eq!(m.bad_in_window(), 10);
    // The 11th within 200 frames stops it.
    let mut m = LinkMonitor::new(MonitorConfig::default(), 0);
    for k in 0..100u16 {
        m.on_frame(0, &frame(k, Message::State(s)));
    }
    for _ in 0..10 {
        m.on_decode_error(&err);
    }
    assert_eq!(m.poll(0), None);
    m.on_decode_error(&ProtocolError::Cobs);
    assert_eq!(
        m.poll(0),
        Some(StopReason::ErrorRate {
            bad: 11,
            window: 200
        })
    );
    // Errors slide out of the window.
    let mut m = LinkMonitor::new(MonitorConfig::default(), 0);
    for _ in 0..10 {
        m.on_decode_error(&err);
    }
    for k in 0..200u16 {
        m.on_frame(0, &frame(k, Message::State(s)));
    }
    assert_eq!(m.bad_in_window(), 0);
    for _ in 0..10 {
        m.on_decode_error(&err);
    }
    assert_eq!(m.poll(0), None);
}

#[test]
fn monitor_stops_on_limits_tilt_and_robot_status() {
    let mut cfg = MonitorConfig::default();
    cfg.joint_limits[4] = (-1.0, 1.0);
    let ok = level_state();
    let check = |s: StateMsg| {
        let mut m = LinkMonitor::new(cfg, 0);
        m.on_frame(0, &frame(0, Message::State(ok)));
        m.on_frame(1, &frame(1, Message::State(s)));
        m.poll(1)
    };
    assert_eq!(check(ok), None);
    let mut s = ok;
    s.q[4] = 1.01;
    assert_eq!(check(s), Some(StopReason::JointLimit { joint: 4, q: 1.01 }));
    s.q[4] = -1.0;
    assert_eq!(check(s), None);
    // Tilt: rotation about x by 0.7 rad is fine, by 0.9 rad is not.
    for (angle, stop) in [(0.7f32, false), (0.9, true), (3.0, true)] {
        let mut s = ok;
        s.quat = [(angle / 2.0).cos(), (angle / 2.0).sin(), 0.0, 0.0];
        let r = check(s);
        assert_eq!(r.is_some(), stop, "{angle}: {r:?}");
        if let Some(StopReason::Tilt { tilt_rad }) = r {
            assert!((tilt_rad - angle).abs() < 1e-3);
        }
    }
    // Yaw alone is no tilt.
    s = ok;
    s.quat = [0.0, 0.0, 0.0, 1.0];
    assert_eq!(check(s), None);
    let mut s = ok;
    s.dq[3] = f32::NAN;
    assert_eq!(check(s), Some(StopReason::NonFiniteState));
    s = ok;
    s.quat = [0.0; 4];
    assert_eq!(check(s), Some(StopReason::NonFiniteState));
    for flags in [
        status::ESTOP | status::DAMPING,
        status::DAMPING | status::WATCHDOG_TRIPPED,
        0,
    ] {
        let mut s = ok;
        s.status = flags;
        assert_eq!(check(s), Some(StopReason::RobotStatus { status: flags }));
    }
    // Before the robot was seen Enabled, a disabled robot is no reason to stop.
    let mut m = LinkMonitor::new(cfg, 0);
    let mut s = ok;
    s.status = status::DAMPING | status::WATCHDOG_TRIPPED;
    m.on_frame(0, &frame(0, Message::State(s)));
    assert_eq!(m.poll(0), None);
    assert!(!m.armed());
}

// ---------------------------------------------------------------- end to end

#[test]
fn robot_link_and_monitor_over_the_wire() {
    // PC sends Enable then Commands at 400 Hz; the robot answers with State
    // per tick; one of every 50 robot frames is corrupted (2 %).
    let mut robot = RobotLink::new(RobotLinkConfig::default());
    let mut rdec = Decoder::new();
    let mut pdec = Decoder::new();
    let mut mon = LinkMonitor::new(MonitorConfig::default(), 0);
    let mut buf = [0u8; MAX_ENCODED_LEN];
    let mut pc_seq = 0u16;
    let mut robot_seq = 0u16;
    for k in 0..4000u64 {
        let t = k * 2500;
        let msg = if k == 0 {
            Message::Enable
        } else {
            Message::Command(sample_command())
        };
        let n = encode(&msg, pc_seq, &mut buf).unwrap();
        pc_seq = pc_seq.wrapping_add(1);
        let mut replies = Vec::new();
        rdec.feed(&buf[..n], |r| match r {
            Ok(f) => replies.extend(robot.on_frame(t, &f)),
            Err(e) => replies.extend(robot.on_decode_error(t, &e)),
        });
        assert!(replies.is_empty());
        let tick = robot.tick(t);
        assert!(k == 0 || matches!(tick.actuation, Actuation::Command(_)));
        let mut s = level_state();
        robot.fill_state(&mut s);
        let n = encode(&Message::State(s), robot_seq, &mut buf).unwrap();
        robot_seq = robot_seq.wrapping_add(1);
        if k % 50 == 7 {
            buf[n / 2] ^= 0x04;
        }
        pdec.feed(&buf[..n], |r| match r {
            Ok(f) => mon.on_frame(t, &f),
            Err(e) => mon.on_decode_error(&e),
        });
        assert_eq!(mon.poll(t), None, "tick {k}");
    }
    assert_eq!(pdec.stats().crc_errors, 80);
    assert_eq!(mon.sequence().missed, 80);
    // Now the robot's replies stop: the PC stops 25 ms later.
    let last = 3999 * 2500;
    assert_eq!(mon.poll(last + 25 * MS - 1), None);
    assert!(matches!(
        mon.poll(last + 25 * MS),
        Some(StopReason::StateTimeout { .. })
    ));
    // And the PC's commands stop: the robot damps 50 ms after the last one.
    assert!(matches!(
        robot.tick(last + 50 * MS - 1).actuation,
        Actuation::Command(_)
    ));
    assert_eq!(
        robot.tick(last + 50 * MS).actuation,
        Actuation::Damp { kd: 1.0 }
    );
}

// ---------------------------------------------------------------- allocation

#[test]
fn encode_decode_and_state_machines_do_not_allocate() {
    assert!(count_allocs(|| drop(std::hint::black_box(vec![1u8; 16]))) >= 1);
    let msgs = all_messages();
    let mut buf = [0u8; MAX_ENCODED_LEN];
    let mut d = Decoder::new();
    let mut robot = RobotLink::new(RobotLinkConfig::default());
    let mut mon = LinkMonitor::new(MonitorConfig::default(), 0);
    let mut garbage = [0u8; 512];
    let mut r = Rng(3);
    garbage.iter_mut().for_each(|b| *b = r.byte());
    let mut ok = 0;
    let n = count_allocs(|| {
        for round in 0..20u16 {
            for (i, m) in msgs.iter().enumerate() {
                let seq = round * 16 + i as u16;
                let len = encode(m, seq, &mut buf).unwrap();
                let t = seq as u64 * 2500;
                d.feed(&buf[..len], |res| match res {
                    Ok(f) => {
                        ok += 1;
                        std::hint::black_box(robot.on_frame(t, &f));
                        mon.on_frame(t, &f);
                    }
                    Err(e) => {
                        std::hint::black_box(robot.on_decode_error(t, &e));
                        mon.on_decode_error(&e);
                    }
                });
                std::hint::black_box(robot.tick(t));
                std::hint::black_box(mon.poll(t));
            }
            d.feed(&garbage, |res| {
                std::hint::black_box(res.is_ok());
            });
            d.push(0);
        }
    });
    assert_eq!(n, 0, "allocated {n} times");
    assert_eq!(ok, 20 * msgs.len());
}
