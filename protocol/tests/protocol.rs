//! The robot bridge wire format: round trips, known answers (the frames in
//! docs/PROTOCOL.md), rejection and counting of every kind of bad frame,
//! resynchronization, the robot-side state machine, the PC-side monitor,
//! and no allocation in the hot paths.

use quadproto::*;

// ---------------------------------------------------------------- helpers

// The allocation counter the core's tests use (one copy, in core/tests/support).
#[path = "../../core/tests/support/alloc_count.rs"]
mod alloc_count;
use alloc_count::count as count_allocs;

// The seeded generators the core's tests use.
#[path = "../../core/tests/support/rng.rs"]
mod rng;
use rng::SplitMix64 as Rng;

/// What the protocol's tests draw beyond the generator's own numbers.
trait WireRng {
    fn byte(&mut self) -> u8;
    fn finite_f32(&mut self) -> f32;
}

impl WireRng for Rng {
    fn byte(&mut self) -> u8 {
        self.next_u64() as u8
    }
    /// Any f32 bit pattern that is finite.
    fn finite_f32(&mut self) -> f32 {
        loop {
            let v = f32::from_bits(self.next_u64() as u32);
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

/// The session of the frames of the tests that are not about sessions.
const SESSION: u32 = 0x1122_3344;

fn enc(msg: &Message, seq: u16) -> Vec<u8> {
    enc_in(msg, seq, SESSION)
}

fn enc_in(msg: &Message, seq: u16, session: u32) -> Vec<u8> {
    let mut out = [0u8; MAX_ENCODED_LEN];
    let n = encode(msg, seq, session, &mut out).expect("encode");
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

fn command(f: impl Fn(usize, usize) -> f32) -> CommandMsg {
    let mut c = CommandMsg::default();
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
    command(|j, k| match k {
        0 => 0.1 * j as f32 - 0.5,
        1 => -0.25,
        2 => 1.5,
        3 => 40.0,
        _ => 1.0,
    })
}

fn random_command_buf(r: &mut Rng) -> CommandMsg {
    let vals: Vec<f32> = (0..60).map(|_| r.finite_f32()).collect();
    command(|j, k| {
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
        t_us: r.next_u64(),
        contacts: r.byte() & 0x0F,
        status: r.next_u64() as u16,
        rx_crc_errors: r.next_u64() as u32,
        rx_bad_frames: r.next_u64() as u32,
        last_cmd_seq: r.next_u64() as u16,
        fault_code: r.next_u64() as u16,
        rx_foreign: r.next_u64() as u32,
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
        *v = f32::from_bits(r.next_u64() as u32); // any pattern, NaN included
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
        Message::Hello { nonce: 0x0BAD_F00D },
        Message::Welcome { nonce: 0x0BAD_F00D },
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
    assert_eq!((f.seq, f.session), (seq, SESSION));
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
    assert_eq!(HEADER_LEN, 8);
    assert_eq!(MAX_FRAME_LEN, 252);
    assert_eq!(MAX_ENCODED_LEN, 254);
    assert_eq!(COMMAND_PAYLOAD_LEN, 240);
    assert_eq!(STATE_PAYLOAD_LEN, 212);
    assert_eq!(MessageType::Command.encoded_len(), 254);
    assert_eq!(MessageType::State.encoded_len(), 226);
    assert_eq!(MessageType::Enable.encoded_len(), 14);
    assert_eq!(MessageType::Ping.encoded_len(), 18);
    assert_eq!(MessageType::Hello.encoded_len(), 18);
    assert_eq!(MessageType::Welcome.encoded_len(), 18);
    assert_eq!(MessageType::Pong.encoded_len(), 26);
    assert_eq!(MessageType::Error.encoded_len(), 20);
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
    assert_eq!((cmd_bps, state_bps), (1_016_000, 904_000));
    assert!(cmd_bps > 921_600);
    assert!(cmd_bps * 100 / 2_000_000 == 50 && state_bps * 100 / 2_000_000 == 45);
}

#[test]
fn small_buffers_are_refused() {
    let msg = Message::Command(sample_command());
    let mut out = [0u8; MAX_ENCODED_LEN];
    for n in 0..MAX_ENCODED_LEN {
        assert!(matches!(
            encode(&msg, 1, SESSION, &mut out[..n]),
            Err(ProtocolError::BufferTooSmall { needed: 254 })
        ));
    }
    assert_eq!(encode(&msg, 1, SESSION, &mut out), Ok(254));
    assert_eq!(
        encode_frame(2, 1, 0, SESSION, &[0u8; MAX_PAYLOAD_LEN + 1], &mut out),
        Err(ProtocolError::PayloadTooLong { len: 241 })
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
        if !matches!(m, Message::State(_)) || i == 7 {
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
        let c = command(|j, k| match k {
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
        let seq = r.next_u64() as u16;
        let m = if i % 2 == 0 {
            Message::Command(random_command_buf(&mut r))
        } else {
            Message::State(random_state(&mut r))
        };
        assert_round_trip(&m, seq);
    }
}

// ---------------------------------------------------------------- known answers

/// The session of the worked examples: the first one of a robot whose boot
/// id is 0x5A17_0000.
const DOC_SESSION: u32 = 0x5A17_0001;
const DOC_NONCE: u32 = 0x9E37_79B9;

/// The documented Command: joint i has q = -0.5 + 0.125 i (exact in
/// binary, so f32 and f64 arithmetic agree), dq = -0.25, tau_ff = 1.5,
/// kp = 40, kd = 1.
fn doc_command() -> CommandMsg {
    command(|j, k| match k {
        0 => -0.5 + 0.125 * j as f32,
        1 => -0.25,
        2 => 1.5,
        3 => 40.0,
        _ => 1.0,
    })
}

/// (name, frame on the wire) of every worked example of section 8, in the
/// order of the restart it walks through.
fn doc_examples() -> Vec<(&'static str, Vec<u8>)> {
    let busy = Message::error(ErrorCode::SessionBusy, 0x0C0F_FEE0);
    let wrong = Message::error(ErrorCode::WrongSession, 0x5A17_0001);
    vec![
        ("ping", enc_in(&Message::Ping { nonce: 0x1234_5678 }, 1, 0)),
        ("hello", enc_in(&Message::Hello { nonce: DOC_NONCE }, 2, 0)),
        (
            "welcome",
            enc_in(&Message::Welcome { nonce: DOC_NONCE }, 0x0230, DOC_SESSION),
        ),
        ("enable", enc_in(&Message::Enable, 3, DOC_SESSION)),
        (
            "command",
            enc_in(&Message::Command(doc_command()), 4, DOC_SESSION),
        ),
        ("busy", enc_in(&busy, 0x0231, DOC_SESSION)),
        ("wrong", enc_in(&wrong, 0x0232, 0x5A17_0002)),
    ]
}

/// 16 bytes a line, as the document shows frames.
fn block(b: &[u8]) -> String {
    b.chunks(16).map(hex).collect::<Vec<_>>().join("\n")
}

const DOC: &str = include_str!("../../docs/PROTOCOL.md");

#[test]
fn documented_examples_known_answers() {
    let ex = doc_examples();
    let wire = |name: &str| ex.iter().find(|(n, _)| *n == name).unwrap().1.clone();
    // A few known answers written out here too, so that a change of the
    // encoder cannot move the document and this test along with it.
    assert_eq!(
        hex(&raw_of(&wire("enable"))),
        "02 02 03 00 01 00 17 5A 8A E0 8D 00"
    );
    assert_eq!(
        hex(&wire("enable")),
        "04 02 02 03 02 01 06 17 5A 8A E0 8D 01 00"
    );
    assert_eq!(
        hex(&wire("hello")),
        "04 02 06 02 01 01 01 01 09 B9 79 37 9E 36 0E 44 C7 00"
    );
    let cmd = wire("command");
    assert_eq!(cmd.len(), 254);
    assert_eq!(hex(&cmd[cmd.len() - 8..]), "07 80 3F 50 C9 AE C9 00");
    // The document shows every example in full, frame and wire, as blocks of
    // 16 bytes a line.
    for (name, w) in &ex {
        for b in [block(&raw_of(w)), block(w)] {
            assert!(
                DOC.contains(&b),
                "docs/PROTOCOL.md lacks the {name} example:\n{b}"
            );
        }
    }
    // Its joint targets as bytes (q = -0.5 + 0.125 i).
    for (j, jc) in doc_command().joints.iter().enumerate() {
        let row = format!("| {j} | {} | `{}` |", jc.q, hex(&jc.q.to_le_bytes()));
        assert!(DOC.contains(&row), "docs/PROTOCOL.md lacks `{row}`");
    }
    // The documented bytes decode back to the documented messages.
    let f = decode_one(&wire("welcome")).unwrap();
    assert_eq!(
        f,
        Frame {
            seq: 0x0230,
            session: DOC_SESSION,
            message: Message::Welcome { nonce: DOC_NONCE }
        }
    );
    let f = decode_one(&wire("command")).unwrap();
    assert_eq!(f.message, Message::Command(doc_command()));
    assert_eq!((f.seq, f.session), (4, DOC_SESSION));
    let f = decode_one(&wire("wrong")).unwrap();
    assert_eq!(
        f.message,
        Message::error(ErrorCode::WrongSession, DOC_SESSION)
    );
}

/// The version 1 frames of the version 1 document (Ping seq 1, Enable seq
/// 2) are refused as version 1, with a message that says why, and the robot
/// answers them with Error Version (detail 1); nothing in them is acted on.
#[test]
fn version_1_frames_are_refused_with_a_clear_error() {
    let v1_ping = "04 01 05 01 09 78 56 34 12 3B 7B C5 BE 00";
    let v1_enable = "04 01 02 02 05 95 0E 4A A8 00";
    let mut l = granted(RobotLinkConfig::default());
    for (k, w) in [v1_ping, v1_enable].iter().enumerate() {
        assert!(
            DOC.contains(w),
            "docs/PROTOCOL.md lacks the version 1 frame `{w}`"
        );
        let bytes: Vec<u8> = w
            .split(' ')
            .map(|b| u8::from_str_radix(b, 16).unwrap())
            .collect();
        let (v, stats) = decode_all(&bytes);
        assert_eq!(v, [Err(ProtocolError::Version { got: 1 })]);
        assert_eq!((stats.version_errors, stats.frames_ok), (1, 0));
        let e = ProtocolError::Version { got: 1 };
        assert!(e.to_string().contains("predates sessions"), "{e}");
        let t = 100 * MS * (k as u64 + 1);
        assert_eq!(
            l.on_decode_error(t, &e),
            Some(Message::error(ErrorCode::Version, 1))
        );
    }
    assert_eq!(l.state(), LinkState::Disabled);
    let mut s = StateMsg::default();
    l.fill_state(&mut s);
    assert_eq!(s.rx_bad_frames, 2);
}

/// Every timing and stop number of the document's tables is the protocol
/// module's (the bridge, the monitor and the robot link read them there).
#[test]
fn the_documented_timings_are_the_protocol_modules() {
    use quadproto::timing::*;
    let ms = |us: u64| us as f64 / 1000.0;
    let rows = [
        format!(
            "| State from the robot | **{} Hz**, every {} ms",
            1_000_000 / STATE_PERIOD_US,
            ms(STATE_PERIOD_US)
        ),
        format!(
            "| Command from the PC | {} Hz",
            1_000_000 / COMMAND_PERIOD_US
        ),
        format!(
            "| watchdog timeout | **{} ms** ({} Command periods)",
            ms(WATCHDOG_TIMEOUT_US),
            WATCHDOG_TIMEOUT_US / COMMAND_PERIOD_US
        ),
        format!(
            "| damping after Disable | {} s, then Disabled |",
            DISABLE_DAMPING_US as f64 / 1e6
        ),
        format!("| Error rate limit | one per {} ms", ms(MIN_ERROR_INTERVAL_US)),
        format!(
            "| first State (Connecting) | {} s |",
            FIRST_STATE_TIMEOUT_US as f64 / 1e6
        ),
        format!(
            "| Hello and Enable repeat | every {} ms until answered |",
            ms(HANDSHAKE_REPEAT_US)
        ),
        format!(
            "| handshake limit | {} s from the first Hello |",
            HANDSHAKE_LIMIT_US as f64 / 1e6
        ),
        format!(
            "| StateTimeout | no new State for N = {MAX_MISSED_STATES} control periods at {} Hz: `now - last State >= {} ms`",
            1_000_000 / COMMAND_PERIOD_US,
            ms(MAX_MISSED_STATES as u64 * COMMAND_PERIOD_US)
        ),
        format!(
            "more than {} % of the last {ERROR_WINDOW} frames from the robot rejected",
            MAX_ERROR_RATE * 100.0
        ),
        format!("| Tilt | base tilt (angle between base z and world z, `acos(1 - 2 (x^2 + y^2))` for the unit quaternion) above {MAX_TILT_RAD} rad |"),
        format!(
            "| BaseHeight | the estimated base height below {MIN_HEIGHT_FRACTION} of the standing height"
        ),
        format!("sends Disable {STOP_REPEATS} times (EStop {STOP_REPEATS} times"),
        "| damping gain | set for the robot by the landing rule (section 5.5) |".to_string(),
        format!(
            "first touches the ground at no more than\n{MAX_LANDING_SPEED} m/s** downward"
        ),
        format!("`kp_hold = {ABDUCTION_HOLD_RATE} /s * kd_damp`"),
        format!("kd_damp = {LANDING_MARGIN} m g l^2 / (4 v_max)"),
        format!(
            "Disabled after {} s instead of waiting",
            DISABLE_DAMPING_US as f64 / 1e6
        ),
    ];
    for row in rows {
        assert!(DOC.contains(&row), "docs/PROTOCOL.md lacks `{row}`");
    }
    // The landing rule's gains as the document lists them (the emulator's
    // masses and segment lengths), and its refusals.
    for (m, l, kd) in [
        (49.4f32, 0.35f32, 59.4f32),
        (52.1348, 0.3278, 55.0),
        (13.1, 0.213, 5.83),
    ] {
        let got = landing_damping(m, l, MAX_LANDING_SPEED).unwrap();
        assert!((got - kd).abs() < 0.05 * kd / 10.0, "{m} kg, {l} m: {got}");
        assert!(DOC.contains(&format!(" {kd:.1}")) || DOC.contains(&format!(" {kd}")));
    }
    for (m, l, v) in [
        (0.0, 0.3, 0.5),
        (10.0, -0.3, 0.5),
        (10.0, 0.3, 0.0),
        (f32::NAN, 0.3, 0.5),
        (f32::MAX, 1e30, 1e-30),
    ] {
        assert_eq!(landing_damping(m, l, v), None, "{m} {l} {v}");
    }
    // The defaults of the state machines are these numbers.
    let r = RobotLinkConfig::default();
    assert_eq!(
        (
            r.watchdog_timeout_us,
            r.disable_damping_us,
            r.min_error_interval_us
        ),
        (
            WATCHDOG_TIMEOUT_US,
            DISABLE_DAMPING_US,
            MIN_ERROR_INTERVAL_US
        )
    );
    assert_eq!(r.damping_kd, DAMPING_KD);
    let m = MonitorConfig::default();
    assert_eq!(
        (m.tick_us, m.max_missed_ticks, m.error_window),
        (COMMAND_PERIOD_US, MAX_MISSED_STATES, ERROR_WINDOW)
    );
    assert_eq!(
        (m.max_error_rate, m.max_tilt_rad),
        (MAX_ERROR_RATE, MAX_TILT_RAD)
    );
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
    // Wrong version (3; version 1 has a test of its own).
    let n = encode_frame(3, MessageType::Enable as u8, 0, SESSION, &[], &mut out).unwrap();
    assert_eq!(
        push(&out[..n], &mut d),
        [Err(ProtocolError::Version { got: 3 })]
    );
    // Unknown type.
    let n = encode_frame(PROTOCOL_VERSION, 0x42, 0, SESSION, &[], &mut out).unwrap();
    assert_eq!(
        push(&out[..n], &mut d),
        [Err(ProtocolError::UnknownType { got: 0x42 })]
    );
    // Wrong payload length (one byte too short, one too long, empty).
    for (t, len) in [
        (MessageType::Ping, 3),
        (MessageType::Ping, 5),
        (MessageType::Enable, 1),
        (MessageType::Command, 239),
        (MessageType::State, 0),
        (MessageType::Hello, 0),
        (MessageType::Welcome, 8),
    ] {
        let n = encode_frame(
            PROTOCOL_VERSION,
            t as u8,
            0,
            SESSION,
            &vec![1u8; len],
            &mut out,
        )
        .unwrap();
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
    // Too short: 1..=7 decoded bytes (before the CRC check), and 8..=11
    // bytes of this version with a valid CRC (shorter than a header and CRC).
    for k in 1..8 {
        let raw = vec![0x11u8; k];
        let mut w = vec![0u8; k + 2];
        let m = cobs::encode(&raw, &mut w);
        w.truncate(m);
        w.push(0);
        assert_eq!(push(&w, &mut d), [Err(ProtocolError::TooShort { len: k })]);
    }
    for k in 8..12 {
        let mut raw = vec![0x11u8; k - 4];
        raw[0] = PROTOCOL_VERSION;
        raw.extend(crc32(&raw).to_le_bytes());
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
            framing_errors: 7 + 4 + 1 + 1,
            version_errors: 1,
            length_errors: 7,
            unknown_type: 1,
            value_errors: 0,
        }
    );
    assert_eq!(s.errors(), 23);
    assert_eq!(s.bad_frames(), 22);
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
                let c = command(|j, k| if j == joint && k == field { bad } else { 0.5 });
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
                assert_eq!(
                    encode(&Message::Command(c), 0, SESSION, &mut out),
                    Err(want)
                );
                // ... and a hand-made frame with it is rejected on decode.
                let mut payload = [0u8; COMMAND_PAYLOAD_LEN];
                for j in 0..12 {
                    let f = [
                        c.joints[j].q,
                        c.joints[j].dq,
                        c.joints[j].tau_ff,
                        c.joints[j].kp,
                        c.joints[j].kd,
                    ];
                    for (k, v) in f.iter().enumerate() {
                        let o = 20 * j + 4 * k;
                        payload[o..o + 4].copy_from_slice(&v.to_le_bytes());
                    }
                }
                let n =
                    encode_frame(PROTOCOL_VERSION, 0x01, 3, SESSION, &payload, &mut out).unwrap();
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
                nonce: r.next_u64() as u32,
            },
        };
        let session = r.next_u64() as u32;
        stream.extend(enc_in(&m, i, session));
        sent.push((i, session, enc_in(&m, i, session)));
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
    for (f, (seq, session, wire)) in got.iter().zip(&sent) {
        assert_eq!((f.seq, f.session), (*seq, *session));
        assert_eq!(&enc_in(&f.message, f.seq, f.session), wire);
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

/// A frame of the first session of a `RobotLink::new` (1).
fn frame(seq: u16, message: Message) -> Frame {
    frame_in(1, seq, message)
}

fn frame_in(session: u32, seq: u16, message: Message) -> Frame {
    Frame {
        seq,
        session,
        message,
    }
}

/// A robot link in its first session (1), granted to a Hello at time 0.
fn granted(config: RobotLinkConfig) -> RobotLink {
    let mut l = RobotLink::new(config);
    let hello = frame_in(0, 0, Message::Hello { nonce: 5 });
    assert_eq!(l.on_frame(0, &hello), Some(Message::Welcome { nonce: 5 }));
    assert_eq!(l.session(), 1);
    l
}

/// A link that reports every error (none held back by the rate limit).
fn every_error() -> RobotLinkConfig {
    RobotLinkConfig {
        min_error_interval_us: 0,
        ..Default::default()
    }
}

const MS: u64 = 1000;

#[test]
fn robot_link_enable_command_and_watchdog_trips_at_exactly_the_timeout() {
    let mut l = granted(RobotLinkConfig::default());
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
    assert_eq!(s.last_cmd_seq, 99);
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
    let mut l = granted(RobotLinkConfig::default());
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
    let mut l = granted(every_error());
    l.on_frame(0, &frame(10, Message::Enable));
    let a = sample_command();
    let mut b = a;
    b.joints[0].q = 1.0;
    assert_eq!(l.on_frame(1, &frame(12, Message::Command(a))), None);
    assert_eq!(
        l.on_frame(2, &frame(11, Message::Command(b))),
        Some(Message::error(ErrorCode::StaleFrame, 11))
    );
    assert_eq!(
        l.on_frame(3, &frame(12, Message::Command(b))),
        Some(Message::error(ErrorCode::StaleFrame, 12))
    );
    assert_eq!(l.tick(4).actuation, Actuation::Command(a));
    // A stale command does not feed the watchdog.
    assert_eq!(l.tick(1 + 50 * MS).actuation, Actuation::Damp { kd: 1.0 });
}

#[test]
fn robot_link_disable_damps_then_disables() {
    // The damping after a Disable: 8 s (a robot in the safe state takes
    // seconds to sink onto its body; the drives go off only then).
    const DAMPING: u64 = 8_000 * MS;
    assert_eq!(timing::DISABLE_DAMPING_US, DAMPING);
    let mut l = granted(RobotLinkConfig::default());
    l.on_frame(0, &frame(1, Message::Enable));
    l.on_frame(MS, &frame(2, Message::Command(sample_command())));
    l.on_frame(2 * MS, &frame(3, Message::Disable));
    assert_eq!(l.state(), LinkState::Damping);
    assert_eq!(l.tick(2 * MS).actuation, Actuation::Damp { kd: 1.0 });
    assert_eq!(
        l.tick(2 * MS + DAMPING - 1).actuation,
        Actuation::Damp { kd: 1.0 }
    );
    assert_eq!(l.tick(2 * MS + DAMPING).actuation, Actuation::Off);
    assert_eq!(l.state(), LinkState::Disabled);
    assert!(!l.watchdog_tripped());
    assert_eq!(l.status_flags(), 0);
    // Disable after a watchdog trip also ends in Disabled.
    let t = 20_000 * MS;
    l.on_frame(t, &frame(4, Message::Enable));
    l.tick(t + 50 * MS);
    assert_eq!(l.state(), LinkState::Damping);
    l.on_frame(t + 60 * MS, &frame(5, Message::Disable));
    l.tick(t + 60 * MS + DAMPING);
    assert_eq!(l.state(), LinkState::Disabled);
    assert!(l.watchdog_tripped()); // kept until the next Enable
}

#[test]
fn robot_link_estop_latches() {
    for before in [LinkState::Disabled, LinkState::Enabled, LinkState::Damping] {
        let mut l = granted(RobotLinkConfig::default());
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
    let mut l = granted(RobotLinkConfig::default());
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

// ---------------------------------------------------------------- sessions

fn hello(l: &mut RobotLink, t: u64, nonce: u32) -> Option<Message> {
    l.on_frame(t, &frame_in(0, 0, Message::Hello { nonce }))
}

/// A PC restart: the first PC's session (1) trots, the PC dies, the
/// watchdog damps; a second PC's Hello opens session 2 without a power
/// cycle, its seqs start anew (at 0, far behind the first PC's), it enables
/// and commands. Every frame of session 1 that arrives after that (a
/// replayed or delayed Command, with a seq newer than any seen, an Enable,
/// a Disable) is dropped and counted, before and after session 2 enabled.
#[test]
fn robot_link_a_restarted_pc_opens_a_new_session_and_old_frames_are_never_applied() {
    let mut l = granted(every_error());
    let old = sample_command();
    l.on_frame(MS, &frame_in(1, 100, Message::Enable));
    let mut t = MS;
    for seq in 101..2000u16 {
        t += 2500;
        assert_eq!(
            l.on_frame(t, &frame_in(1, seq, Message::Command(old))),
            None
        );
    }
    // The PC dies: the watchdog damps, the session is no longer live.
    assert!(l.session_live());
    l.tick(t + 50 * MS);
    assert_eq!(l.state(), LinkState::Damping);
    assert!(!l.session_live());
    // The new PC: Hello, Welcome with its nonce, session 2.
    let t = t + 400 * MS;
    assert_eq!(
        hello(&mut l, t, 0xAB),
        Some(Message::Welcome { nonce: 0xAB })
    );
    assert_eq!((l.session(), l.sessions_granted()), (2, 2));
    // The robot still damps: a session alone moves nothing.
    assert_eq!(l.tick(t).actuation, Actuation::Damp { kd: 1.0 });
    // Session 1's frames are foreign now, whatever their seq.
    let replay = |l: &mut RobotLink, t: u64, seq: u16, m: Message| {
        assert_eq!(
            l.on_frame(t, &frame_in(1, seq, m)),
            Some(Message::error(ErrorCode::WrongSession, 1))
        );
    };
    replay(&mut l, t + 1, 2000, Message::Enable);
    assert_eq!(l.state(), LinkState::Damping);
    replay(&mut l, t + 2, 2001, Message::Command(old));
    assert_eq!(l.tick(t + 2).actuation, Actuation::Damp { kd: 1.0 });
    // Session 2 enables from seq 0 and commands.
    let mut new = sample_command();
    new.joints[3].q = 0.75;
    assert_eq!(l.on_frame(t + 3, &frame_in(2, 0, Message::Enable)), None);
    assert_eq!(l.state(), LinkState::Enabled);
    assert!(!l.watchdog_tripped());
    assert_eq!(
        l.on_frame(t + 4, &frame_in(2, 1, Message::Command(new))),
        None
    );
    assert_eq!(l.tick(t + 4).actuation, Actuation::Command(new));
    // A replay while session 2 is live: not applied, and does not feed the
    // watchdog; session 1's Disable does not stop session 2 either.
    replay(&mut l, t + 5, 2002, Message::Command(old));
    replay(&mut l, t + 6, 2003, Message::Disable);
    assert_eq!(l.tick(t + 6).actuation, Actuation::Command(new));
    assert_eq!(l.state(), LinkState::Enabled);
    assert_eq!(
        l.tick(t + 4 + 50 * MS).actuation,
        Actuation::Damp { kd: 1.0 }
    );
    let mut s = StateMsg::default();
    l.fill_state(&mut s);
    assert_eq!((s.rx_foreign, s.last_cmd_seq), (4, 1));
    assert_eq!(l.rx_foreign(), 4);
    // Frames of no session (0) are foreign too: Enable needs a Hello first.
    assert_eq!(
        l.on_frame(t + 100 * MS, &frame_in(0, 9, Message::Enable)),
        Some(Message::error(ErrorCode::WrongSession, 0))
    );
}

/// Within a session, an Enable or Disable that is not newer is not applied
/// either: a delayed Enable cannot re-enable a robot its watchdog damped.
#[test]
fn robot_link_stale_enable_and_disable_of_the_session_are_ignored() {
    let mut l = granted(every_error());
    l.on_frame(0, &frame(10, Message::Enable));
    l.on_frame(MS, &frame(11, Message::Command(sample_command())));
    l.tick(60 * MS);
    assert_eq!(l.state(), LinkState::Damping);
    assert_eq!(
        l.on_frame(61 * MS, &frame(10, Message::Enable)),
        Some(Message::error(ErrorCode::StaleFrame, 10))
    );
    assert_eq!(l.state(), LinkState::Damping);
    l.on_frame(62 * MS, &frame(12, Message::Enable));
    assert_eq!(l.state(), LinkState::Enabled);
    assert_eq!(
        l.on_frame(63 * MS, &frame(11, Message::Disable)),
        Some(Message::error(ErrorCode::StaleFrame, 11))
    );
    assert_eq!(l.state(), LinkState::Enabled);
}

/// Two PCs: while the first one's session is live (Enabled and fed), every
/// Hello of the second is refused with SessionBusy and its nonce (each one
/// answered, not rate-limited), its frames are dropped, and the first PC
/// goes on; once the first one disables, the second gets a session.
#[test]
fn robot_link_a_second_pc_is_refused_while_the_first_is_live() {
    let mut l = granted(RobotLinkConfig::default());
    let c = sample_command();
    l.on_frame(0, &frame(1, Message::Enable));
    let mut t = 0;
    for seq in 2..400u16 {
        t += 2500;
        assert_eq!(l.on_frame(t, &frame(seq, Message::Command(c))), None);
        if seq % 40 == 0 {
            // The second PC asks, and tries its luck with an Enable and a Command.
            let busy = Some(Message::error(ErrorCode::SessionBusy, 0xB0B));
            assert_eq!(hello(&mut l, t, 0xB0B), busy);
            assert_eq!(hello(&mut l, t, 0xB0B), busy);
            l.on_frame(t, &frame_in(0, seq, Message::Enable));
            l.on_frame(t, &frame_in(2, seq, Message::Command(sample_command())));
        }
        assert_eq!(l.tick(t).actuation, Actuation::Command(c));
    }
    assert_eq!((l.session(), l.sessions_granted()), (1, 1));
    assert_eq!(l.rx_foreign(), 2 * 9);
    assert!(l.session_live());
    // The first PC disables: not live, even while damping; the second PC is
    // granted session 2 and the first PC's frames are foreign from then on.
    l.on_frame(t + 1, &frame(400, Message::Disable));
    assert!(!l.session_live());
    assert_eq!(
        hello(&mut l, t + 2, 0xB0B),
        Some(Message::Welcome { nonce: 0xB0B })
    );
    assert_eq!(l.session(), 2);
    l.on_frame(t + 3, &frame(401, Message::Enable));
    assert_eq!(l.state(), LinkState::Damping);
}

/// The e-stop is latched across sessions: a new session is granted (the
/// PC can talk to the robot) but its Enable is refused with EStopLatched,
/// its Commands are not applied, until a power cycle. And an EStop is
/// obeyed from any session, or none: any PC on the link can stop the robot.
#[test]
fn robot_link_the_estop_survives_a_new_session() {
    let mut l = granted(RobotLinkConfig::default());
    l.on_frame(0, &frame(1, Message::Enable));
    l.on_frame(MS, &frame(2, Message::Command(sample_command())));
    // A stranger's EStop (no session) stops the live session.
    l.on_frame(2 * MS, &frame_in(0, 77, Message::EStop));
    assert_eq!(l.state(), LinkState::EStopped);
    assert!(!l.session_live());
    assert_eq!(
        hello(&mut l, 3 * MS, 9),
        Some(Message::Welcome { nonce: 9 })
    );
    assert_eq!(l.session(), 2);
    for (k, t) in [4 * MS, 500 * MS, 100_000 * MS].into_iter().enumerate() {
        assert_eq!(
            l.on_frame(t, &frame_in(2, 2 * k as u16, Message::Enable)),
            Some(Message::error(ErrorCode::EStopLatched, 0))
        );
        l.on_frame(
            t,
            &frame_in(2, 2 * k as u16 + 1, Message::Command(sample_command())),
        );
        assert_eq!(l.tick(t).actuation, Actuation::Damp { kd: 1.0 });
        assert_eq!(l.state(), LinkState::EStopped);
    }
    // A power cycle (a new RobotLink, a new boot id) clears it.
    let mut fresh = RobotLink::with_boot_id(*l.config(), 0x0003_0000);
    assert_eq!(fresh.state(), LinkState::Disabled);
    assert_eq!(hello(&mut fresh, 0, 1), Some(Message::Welcome { nonce: 1 }));
    assert_eq!(fresh.session(), 0x0003_0001);
    assert_eq!(
        fresh.on_frame(1, &frame_in(0x0003_0001, 0, Message::Enable)),
        None
    );
    assert_eq!(fresh.state(), LinkState::Enabled);
}

/// Session ids: one after the other from the boot id, never 0.
#[test]
fn robot_link_session_ids_follow_the_boot_id_and_skip_zero() {
    let mut l = RobotLink::with_boot_id(RobotLinkConfig::default(), u32::MAX - 1);
    assert_eq!(l.session(), 0);
    let mut got = Vec::new();
    for k in 0..3 {
        hello(&mut l, k, 1);
        got.push(l.session());
    }
    assert_eq!(got, [u32::MAX, 1, 2]);
}

// ---------------------------------------------------------------- PC monitor

/// The safe state as joint targets is the law of docs/PROTOCOL.md 5.5:
/// `-kd dq` on every joint, `+ 10 kd (q_hold - q)` on the abduction joints.
#[test]
fn the_safe_state_command_damps_every_joint_and_holds_the_abduction_joints() {
    let kd = 59.4;
    let hold: [f32; NUM_JOINTS] = std::array::from_fn(|j| 0.1 * j as f32 - 0.6);
    let c = safe_state_command(kd, &hold);
    assert_eq!(c.validate(), Ok(()));
    let (q, dq) = (0.25f32, -0.5f32);
    for (j, jc) in c.joints.iter().enumerate() {
        let tau = jc.tau_ff + jc.kp * (jc.q - q) + jc.kd * (jc.dq - dq);
        let want = -kd * dq
            + if j % 3 == 0 {
                timing::ABDUCTION_HOLD_RATE * kd * (hold[j] - q)
            } else {
                0.0
            };
        assert!((tau - want).abs() < 1e-3, "joint {j}: {tau} {want}");
    }
}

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

/// Once the PC has its session, a State of another session (another PC
/// took over) stops it; before, States of any session are fine.
#[test]
fn monitor_stops_when_the_robot_is_in_another_session() {
    let s = level_state();
    let mut m = LinkMonitor::new(MonitorConfig::default(), 0);
    m.on_frame(0, &frame_in(7, 0, Message::State(s)));
    assert_eq!(m.poll(0), None);
    m.set_session(8);
    for seq in 1..100u16 {
        m.on_frame(seq as u64 * 2500, &frame_in(8, seq, Message::State(s)));
        assert_eq!(m.poll(seq as u64 * 2500), None);
    }
    m.on_frame(250 * MS, &frame_in(9, 100, Message::State(s)));
    assert_eq!(
        m.poll(250 * MS),
        Some(StopReason::SessionLost { session: 9 })
    );
}

// ---------------------------------------------------------------- end to end

#[test]
fn robot_link_and_monitor_over_the_wire() {
    // PC sends Enable then Commands at 400 Hz; the robot answers with State
    // per tick; one of every 50 robot frames is corrupted (2 %).
    let mut robot = RobotLink::new(RobotLinkConfig::default());
    let mut session = 0;
    let mut rdec = Decoder::new();
    let mut pdec = Decoder::new();
    let mut mon = LinkMonitor::new(MonitorConfig::default(), 0);
    let mut buf = [0u8; MAX_ENCODED_LEN];
    let mut pc_seq = 0u16;
    let mut robot_seq = 0u16;
    for k in 0..4000u64 {
        let t = k * 2500;
        let msg = match k {
            0 => Message::Hello { nonce: 77 },
            1 => Message::Enable,
            _ => Message::Command(sample_command()),
        };
        let n = encode(&msg, pc_seq, session, &mut buf).unwrap();
        pc_seq = pc_seq.wrapping_add(1);
        let mut replies = Vec::new();
        rdec.feed(&buf[..n], |r| match r {
            Ok(f) => replies.extend(robot.on_frame(t, &f)),
            Err(e) => replies.extend(robot.on_decode_error(t, &e)),
        });
        if k == 0 {
            assert_eq!(replies, [Message::Welcome { nonce: 77 }]);
            session = robot.session();
        } else {
            assert!(replies.is_empty());
        }
        let tick = robot.tick(t);
        assert!(k <= 1 || matches!(tick.actuation, Actuation::Command(_)));
        let mut s = level_state();
        robot.fill_state(&mut s);
        let n = encode(&Message::State(s), robot_seq, robot.session(), &mut buf).unwrap();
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
                let len = encode(m, seq, SESSION, &mut buf).unwrap();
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
