//! The firmware example's tick on the PC, against a fake UART, clock,
//! drives and IMU: frames as the bridge encodes them go in, the drives'
//! targets and the robot's frames come out, and the robot's frames are
//! judged by the PC's own decoder and link monitor.

use std::cell::Cell;
use std::collections::VecDeque;
use std::rc::Rc;

use quadfirmware::{
    BaseSensors, Clock, Config, Drive, Drives, Firmware, ImuSample, JointSample, TickReport,
};
use quadproto::{
    encode, safe_state_command, status, timing, CommandMsg, Decoder, ErrorCode, Frame,
    JointCommand, LinkMonitor, LinkState, Message, MonitorConfig, StateMsg, StopReason,
    MAX_ENCODED_LEN, NUM_JOINTS,
};

const BOOT_ID: u32 = 0x5A17_0000;
const SESSION: u32 = BOOT_ID + 1;
const TICK: u64 = timing::STATE_PERIOD_US;
// The default robot's numbers of docs/PROTOCOL.md 5.5.
const MASS: f32 = 49.4;
const SEGMENT: f32 = 0.35;

#[derive(Default)]
struct FakeUart {
    rx: VecDeque<u8>,
    tx: Vec<u8>,
    /// The next read fails (an overrun) and loses 10 bytes.
    fail_read: bool,
}

impl embedded_io::ErrorType for FakeUart {
    type Error = embedded_io::ErrorKind;
}

impl embedded_io::ReadReady for FakeUart {
    fn read_ready(&mut self) -> Result<bool, Self::Error> {
        Ok(!self.rx.is_empty() || self.fail_read)
    }
}

impl embedded_io::Read for FakeUart {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        if std::mem::take(&mut self.fail_read) {
            self.rx.drain(..self.rx.len().min(10));
            return Err(embedded_io::ErrorKind::Other);
        }
        let n = buf.len().min(self.rx.len());
        for (b, x) in buf.iter_mut().zip(self.rx.drain(..n)) {
            *b = x;
        }
        Ok(n)
    }
}

impl embedded_io::Write for FakeUart {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        self.tx.extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

#[derive(Clone, Default)]
struct FakeClock(Rc<Cell<u64>>);

impl FakeClock {
    fn set(&self, t: u64) {
        self.0.set(t);
    }
    fn advance(&self, dt: u64) {
        self.0.set(self.0.get() + dt);
    }
}

impl Clock for FakeClock {
    fn now_us(&mut self) -> u64 {
        self.0.get()
    }
}

#[derive(Default)]
struct FakeDrives {
    sample: JointSample,
    /// None: off.
    targets: Option<[JointCommand; NUM_JOINTS]>,
    offs: u32,
    fault: Option<u16>,
}

impl FakeDrives {
    /// The torques the drives apply now, by the law of docs/PROTOCOL.md 3.1.
    fn torques(&self) -> [f32; NUM_JOINTS] {
        let Some(t) = self.targets else {
            return [0.0; NUM_JOINTS];
        };
        std::array::from_fn(|j| {
            let c = &t[j];
            c.tau_ff + c.kp * (c.q - self.sample.q[j]) + c.kd * (c.dq - self.sample.dq[j])
        })
    }
}

impl Drives for FakeDrives {
    fn read(&mut self) -> JointSample {
        self.sample
    }
    fn set_targets(&mut self, targets: &[JointCommand; NUM_JOINTS]) {
        self.targets = Some(*targets);
    }
    fn off(&mut self) {
        self.targets = None;
        self.offs += 1;
    }
    fn fault(&mut self) -> Option<u16> {
        self.fault
    }
}

#[derive(Default)]
struct FakeBase {
    imu: ImuSample,
    contacts: u8,
}

impl BaseSensors for FakeBase {
    fn imu(&mut self) -> ImuSample {
        self.imu
    }
    fn contacts(&mut self) -> u8 {
        self.contacts
    }
}

type Robot = Firmware<FakeUart, FakeClock, FakeDrives, FakeBase>;

fn sample() -> JointSample {
    JointSample {
        q: std::array::from_fn(|j| 0.1 * j as f32 - 0.5),
        dq: std::array::from_fn(|j| 0.02 * j as f32 - 0.1),
        tau: std::array::from_fn(|j| j as f32),
    }
}

fn robot() -> (Robot, FakeClock) {
    let clock = FakeClock::default();
    let mut config = Config::for_robot(MASS, SEGMENT, BOOT_ID).expect("the landing rule's gain");
    config.joint_limits = [(-1.0, 1.0); NUM_JOINTS];
    let drives = FakeDrives {
        sample: sample(),
        ..FakeDrives::default()
    };
    let base = FakeBase {
        contacts: 0xF5,
        ..FakeBase::default()
    };
    let fw = Firmware::new(FakeUart::default(), clock.clone(), drives, base, config);
    (fw, clock)
}

/// The PC's end: encodes as the bridge does, decodes the robot's frames.
struct Pc {
    seq: u16,
    session: u32,
    decoder: Decoder,
}

impl Pc {
    fn new() -> Self {
        Self {
            seq: 0,
            session: 0,
            decoder: Decoder::new(),
        }
    }

    fn wire(&mut self, m: &Message) -> Vec<u8> {
        let mut buf = [0u8; MAX_ENCODED_LEN];
        let n = encode(m, self.seq, self.session, &mut buf).expect("encodable");
        self.seq = self.seq.wrapping_add(1);
        buf[..n].to_vec()
    }

    fn send(&mut self, fw: &mut Robot, m: &Message) {
        let w = self.wire(m);
        fw.uart().rx.extend(w);
    }

    /// Every frame the robot sent since the last call, each decoded.
    fn receive(&mut self, fw: &mut Robot) -> Vec<Frame> {
        let tx = std::mem::take(&mut fw.uart().tx);
        let mut frames = Vec::new();
        self.decoder
            .feed(&tx, |r| frames.push(r.expect("a valid frame")));
        frames
    }
}

fn states(frames: &[Frame]) -> Vec<StateMsg> {
    frames
        .iter()
        .filter_map(|f| match f.message {
            Message::State(s) => Some(s),
            _ => None,
        })
        .collect()
}

fn errors(frames: &[Frame]) -> Vec<(u16, u32)> {
    frames
        .iter()
        .filter_map(|f| match f.message {
            Message::Error { code, detail } => Some((code, detail)),
            _ => None,
        })
        .collect()
}

fn command(q: f32) -> CommandMsg {
    CommandMsg {
        joints: std::array::from_fn(|j| JointCommand {
            q: q + 0.01 * j as f32,
            dq: 0.25,
            tau_ff: 1.5,
            kp: 40.0,
            kd: 2.0,
        }),
    }
}

/// Hello, Welcome, Enable: the robot Enabled in the PC's session.
fn enabled(fw: &mut Robot, clock: &FakeClock, pc: &mut Pc) {
    pc.send(fw, &Message::Hello { nonce: 0x9E37_79B9 });
    fw.tick();
    let welcome = pc.receive(fw);
    assert_eq!(welcome[0].message, Message::Welcome { nonce: 0x9E37_79B9 });
    pc.session = welcome[0].session;
    clock.advance(TICK);
    pc.send(fw, &Message::Enable);
    assert_eq!(fw.tick().state, LinkState::Enabled);
    pc.receive(fw);
}

/// A robot Enabled in the session of the PC returned with it.
fn enabled_robot() -> (Robot, FakeClock, Pc) {
    let (mut fw, clock) = robot();
    let mut pc = Pc::new();
    enabled(&mut fw, &clock, &mut pc);
    (fw, clock, pc)
}

#[test]
fn at_power_up_the_drives_are_off_and_states_go_out_every_tick() {
    let (mut fw, clock) = robot();
    let mut pc = Pc::new();
    assert_eq!(fw.drives().offs, 1, "the drives are switched off at once");
    for k in 0..4u64 {
        clock.set(1_000 + k * TICK);
        let r = fw.tick();
        assert_eq!(
            r,
            TickReport {
                now_us: 1_000 + k * TICK,
                state: LinkState::Disabled,
                drive: Drive::Off,
                frames: 0,
                rejected: 0,
            }
        );
        let frames = pc.receive(&mut fw);
        assert_eq!(frames.len(), 1);
        assert_eq!((frames[0].seq, frames[0].session), (k as u16, 0));
        let Message::State(s) = frames[0].message else {
            panic!("{:?}", frames[0])
        };
        let want = sample();
        assert_eq!(
            (s.t_us, s.q, s.dq, s.tau),
            (r.now_us, want.q, want.dq, want.tau)
        );
        assert_eq!(s.quat, [1.0, 0.0, 0.0, 0.0]);
        assert_eq!(s.accel, [0.0, 0.0, timing::GRAVITY]);
        assert_eq!(s.contacts, 0x05, "bits 4..7 are sent as 0");
        assert_eq!(s.status, 0);
    }
    assert_eq!(fw.drives().torques(), [0.0; NUM_JOINTS]);
}

#[test]
fn a_bridge_opens_a_session_enables_and_commands_the_drives() {
    let (mut fw, clock) = robot();
    let mut pc = Pc::new();
    let mut monitor = LinkMonitor::new(MonitorConfig::default(), 0);
    pc.send(&mut fw, &Message::Ping { nonce: 7 });
    pc.send(&mut fw, &Message::Hello { nonce: 0x9E37_79B9 });
    assert_eq!(fw.tick().frames, 2);
    let frames = pc.receive(&mut fw);
    assert_eq!(frames[0].message, Message::Pong { nonce: 7, t_us: 0 });
    assert_eq!(frames[0].session, 0);
    assert_eq!(frames[1].message, Message::Welcome { nonce: 0x9E37_79B9 });
    assert_eq!(
        frames[1].session, SESSION,
        "the Welcome carries the new session"
    );
    assert_eq!(frames[2].session, SESSION);
    pc.session = SESSION;
    monitor.set_session(SESSION);

    // Enabled, no Command yet: the safe state.
    clock.advance(TICK);
    pc.send(&mut fw, &Message::Enable);
    let r = fw.tick();
    assert_eq!((r.state, r.drive), (LinkState::Enabled, Drive::Safe));
    let s = states(&pc.receive(&mut fw))[0];
    assert_eq!(s.status, status::ENABLED);

    // A Command: its targets, positions clamped into the joint bounds.
    let c = command(0.9);
    for k in 0..40u16 {
        clock.advance(TICK);
        pc.send(&mut fw, &Message::Command(c));
        let r = fw.tick();
        assert_eq!(
            (r.state, r.drive, r.frames),
            (LinkState::Enabled, Drive::Command, 1)
        );
        let targets = fw.drives().targets.expect("targets");
        for (j, t) in targets.iter().enumerate() {
            let want = JointCommand {
                q: c.joints[j].q.min(1.0),
                ..c.joints[j]
            };
            assert_eq!(*t, want, "joint {j}");
        }
        let tau = fw.drives().torques();
        let m = sample();
        for (j, t) in tau.iter().enumerate() {
            let want =
                1.5 + 40.0 * ((0.9 + 0.01 * j as f32).min(1.0) - m.q[j]) + 2.0 * (0.25 - m.dq[j]);
            assert!((t - want).abs() < 1e-4, "joint {j}: {t} {want}");
        }
        let frames = pc.receive(&mut fw);
        let s = states(&frames)[0];
        assert_eq!(s.status, status::ENABLED | status::COMMAND_ACTIVE);
        assert_eq!(s.last_cmd_seq, pc.seq - 1);
        for f in &frames {
            monitor.on_frame(r.now_us, f);
        }
        assert_eq!(monitor.poll(r.now_us), None, "tick {k}");
    }
    assert!(monitor.armed());
    // Pong, Welcome and a State; then a State a tick.
    assert_eq!(fw.stats().tx_frames, 3 + 1 + 40);
}

#[test]
fn the_watchdog_trips_into_the_safe_state_holding_the_abduction_joints() {
    let (mut fw, clock, mut pc) = enabled_robot();
    clock.advance(TICK);
    pc.send(&mut fw, &Message::Command(command(0.2)));
    let last = fw.tick().now_us;
    pc.receive(&mut fw);
    // The Commands stop: 50 ms later to the microsecond the robot damps.
    clock.set(last + timing::WATCHDOG_TIMEOUT_US - 1);
    assert_eq!(fw.tick().drive, Drive::Command);
    pc.receive(&mut fw);
    clock.set(last + timing::WATCHDOG_TIMEOUT_US);
    let r = fw.tick();
    assert_eq!((r.state, r.drive), (LinkState::Damping, Drive::Safe));
    let frames = pc.receive(&mut fw);
    assert_eq!(
        errors(&frames),
        [(
            ErrorCode::WatchdogTripped as u16,
            timing::WATCHDOG_TIMEOUT_US as u32
        )]
    );
    assert_eq!(
        states(&frames)[0].status,
        status::DAMPING | status::WATCHDOG_TRIPPED
    );
    let kd = fw.config().link.damping_kd;
    assert!((kd - 59.4).abs() < 0.05, "{kd}");
    let hold = sample().q;
    assert_eq!(
        fw.drives().targets,
        Some(safe_state_command(kd, &hold).joints)
    );
    // The body sinks, the joints move: the abduction joints are pulled back
    // to where they were, every joint is damped.
    let moved = JointSample {
        q: hold.map(|q| q + 0.05),
        dq: [0.4; NUM_JOINTS],
        ..sample()
    };
    fw.drives().sample = moved;
    for _ in 0..10 {
        clock.advance(TICK);
        assert_eq!(fw.tick().drive, Drive::Safe);
    }
    assert_eq!(
        fw.drives().targets,
        Some(safe_state_command(kd, &hold).joints),
        "held at the angles of the moment the safe state began"
    );
    let tau = fw.drives().torques();
    for (j, t) in tau.iter().enumerate() {
        let damp = -kd * 0.4;
        let want = if j % 3 == 0 {
            damp - timing::ABDUCTION_HOLD_RATE * kd * 0.05
        } else {
            damp
        };
        assert!(
            (t - want).abs() < 1e-3 * want.abs(),
            "joint {j}: {t} {want}"
        );
    }
    // The PC's monitor sees the robot leave Enabled.
    let mut monitor = LinkMonitor::new(MonitorConfig::default(), 0);
    let s = StateMsg {
        status: status::ENABLED,
        quat: [1.0, 0.0, 0.0, 0.0],
        ..StateMsg::default()
    };
    monitor.on_frame(
        0,
        &Frame {
            seq: 0,
            session: SESSION,
            message: Message::State(s),
        },
    );
    for f in pc.receive(&mut fw) {
        monitor.on_frame(1, &f);
    }
    assert!(matches!(
        monitor.poll(1),
        Some(StopReason::RobotStatus { .. })
    ));
    // A new session's Enable takes the drives back.
    enabled(&mut fw, &clock, &mut pc);
    clock.advance(TICK);
    pc.send(&mut fw, &Message::Command(command(0.0)));
    assert_eq!(fw.tick().drive, Drive::Command);
    assert_eq!(fw.link().sessions_granted(), 2);
}

#[test]
fn a_disable_damps_then_switches_the_drives_off() {
    let (mut fw, clock, mut pc) = enabled_robot();
    clock.advance(TICK);
    pc.send(&mut fw, &Message::Disable);
    let t0 = fw.tick().now_us;
    assert_eq!(fw.tick().drive, Drive::Safe);
    clock.set(t0 + timing::DISABLE_DAMPING_US - 1);
    assert_eq!(fw.tick().drive, Drive::Safe);
    clock.set(t0 + timing::DISABLE_DAMPING_US);
    let r = fw.tick();
    assert_eq!((r.state, r.drive), (LinkState::Disabled, Drive::Off));
    assert_eq!(fw.drives().targets, None);
    assert_eq!(
        states(&pc.receive(&mut fw)).last().map(|s| s.status),
        Some(0)
    );
}

#[test]
fn bad_frames_are_counted_reported_and_never_acted_on() {
    let (mut fw, clock, mut pc) = enabled_robot();
    // A Command with one bit flipped: a CRC error, not applied.
    clock.advance(TICK);
    let mut w = pc.wire(&Message::Command(command(0.3)));
    w[40] ^= 0x10;
    fw.uart().rx.extend(w);
    let r = fw.tick();
    assert_eq!((r.frames, r.rejected, r.drive), (0, 1, Drive::Safe));
    let frames = pc.receive(&mut fw);
    assert_eq!(errors(&frames), [(ErrorCode::Crc as u16, 1)]);
    assert_eq!(states(&frames)[0].rx_crc_errors, 1);
    // Garbage, a second Command of another session, and a lost byte.
    clock.advance(TICK);
    fw.uart().rx.extend([0x13, 0x37, 0x00]);
    let own = pc.session;
    pc.session = own + 7;
    pc.send(&mut fw, &Message::Command(command(0.3)));
    pc.session = own;
    let r = fw.tick();
    assert_eq!((r.frames, r.rejected, r.drive), (1, 1, Drive::Safe));
    let s = states(&pc.receive(&mut fw))[0];
    assert_eq!((s.rx_bad_frames, s.rx_foreign), (1, 1));
    // An overrun loses bytes in the middle of a Command: the part before
    // it is dropped, the part after it is one bad frame, and the decoder is
    // in step at the next frame.
    clock.advance(TICK);
    let w = pc.wire(&Message::Command(command(0.3)));
    fw.uart().rx.extend(&w[..100]);
    assert_eq!(fw.tick().frames, 0);
    fw.uart().rx.extend(&w[100..]);
    fw.uart().fail_read = true;
    clock.advance(TICK);
    assert_eq!(fw.tick().frames, 0);
    assert_eq!(fw.stats().rx_errors, 1);
    pc.send(&mut fw, &Message::Command(command(0.3)));
    clock.advance(TICK);
    let r = fw.tick();
    assert_eq!((r.frames, r.rejected, r.drive), (1, 1, Drive::Command));
    let s = states(&pc.receive(&mut fw)).pop().expect("a State");
    // The tail is valid COBS: its CRC fails.
    assert_eq!((s.rx_crc_errors, s.rx_bad_frames), (2, 1));
}

#[test]
fn a_drive_fault_damps_and_refuses_enable_until_it_clears() {
    let (mut fw, clock, mut pc) = enabled_robot();
    clock.advance(TICK);
    pc.send(&mut fw, &Message::Command(command(0.0)));
    assert_eq!(fw.tick().drive, Drive::Command);
    pc.receive(&mut fw);
    fw.drives().fault = Some(0x0142);
    clock.advance(TICK);
    pc.send(&mut fw, &Message::Command(command(0.0)));
    let r = fw.tick();
    assert_eq!((r.state, r.drive), (LinkState::Damping, Drive::Safe));
    let frames = pc.receive(&mut fw);
    let s = states(&frames)[0];
    assert_eq!(
        (s.status, s.fault_code),
        (status::DAMPING | status::FAULT, 0x0142)
    );
    clock.advance(TICK);
    pc.send(&mut fw, &Message::Enable);
    fw.tick();
    assert_eq!(
        errors(&pc.receive(&mut fw)),
        [(ErrorCode::FaultActive as u16, 0x0142)]
    );
    // A fault with a protocol error's code is reported as the generic one.
    fw.drives().fault = Some(3);
    clock.advance(TICK);
    fw.tick();
    assert_eq!(
        states(&pc.receive(&mut fw))[0].fault_code,
        ErrorCode::Fault as u16
    );
    fw.drives().fault = None;
    clock.advance(TICK);
    assert_eq!(
        fw.tick().state,
        LinkState::Damping,
        "cleared, still damping"
    );
    assert_eq!(states(&pc.receive(&mut fw))[0].fault_code, 0);
    pc.send(&mut fw, &Message::Enable);
    clock.advance(TICK);
    assert_eq!(fw.tick().state, LinkState::Enabled);
}

#[test]
fn an_estop_from_any_pc_latches_the_safe_state() {
    let (mut fw, clock, mut pc) = enabled_robot();
    let mut stranger = Pc::new();
    clock.advance(TICK);
    stranger.send(&mut fw, &Message::EStop);
    let r = fw.tick();
    assert_eq!((r.state, r.drive), (LinkState::EStopped, Drive::Safe));
    clock.advance(TICK);
    pc.send(&mut fw, &Message::Enable);
    pc.send(&mut fw, &Message::Command(command(0.0)));
    assert_eq!(fw.tick().drive, Drive::Safe);
    let frames = pc.receive(&mut fw);
    assert_eq!(
        errors(&frames)[0],
        (ErrorCode::EStopLatched as u16, 0),
        "the Enable is answered"
    );
    assert_eq!(
        states(&frames).last().map(|s| s.status),
        Some(status::ESTOP | status::DAMPING)
    );
}

#[test]
fn a_flood_of_bytes_is_taken_a_budget_a_tick() {
    let (mut fw, _clock) = robot();
    let budget = fw.config().rx_budget;
    fw.uart().rx.extend(std::iter::repeat_n(0x55u8, 3 * budget));
    let r = fw.tick();
    assert_eq!(fw.stats().rx_bytes as usize, budget);
    assert_eq!(fw.uart().rx.len(), 2 * budget);
    // No delimiter within a frame's length: one overlong frame, then dropped.
    assert_eq!(r.rejected, 1);
    fw.tick();
    fw.tick();
    assert!(fw.uart().rx.is_empty());
    assert_eq!(fw.decoder().stats().framing_errors, 1);
}

/// A delay that moves the fake clock, and ends `run` after a set time.
struct FakeDelay {
    clock: FakeClock,
    until_us: u64,
}

impl embedded_hal::delay::DelayNs for FakeDelay {
    fn delay_ns(&mut self, ns: u32) {
        self.clock.advance((ns as u64).div_ceil(1000));
        if self.clock.0.get() >= self.until_us {
            panic!("the test's end");
        }
    }
}

#[test]
fn run_ticks_at_400_hz() {
    let (mut fw, clock) = robot();
    let mut delay = FakeDelay {
        clock: clock.clone(),
        until_us: 1_000_000,
    };
    let ended = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| fw.run(&mut delay)));
    assert!(ended.is_err());
    let mut pc = Pc::new();
    let s = states(&pc.receive(&mut fw));
    assert_eq!(s.len(), 400);
    assert!(s.windows(2).all(|w| w[1].t_us - w[0].t_us == TICK));
    assert_eq!(fw.stats().overruns, 0);
}
