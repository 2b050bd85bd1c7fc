//! An example robot firmware: the control tick of docs/PROTOCOL.md section
//! 5.4, written against traits rather than one microcontroller's HAL, so
//! that it builds for any of them (`make test` builds it for
//! `thumbv7em-none-eabihf`, a Cortex-M4F) and its tick runs on the PC too,
//! against fakes (`firmware/tests/tick.rs`).
//!
//! A port supplies four things and calls [`Firmware::run`] (or
//! [`Firmware::tick`] from a 400 Hz timer interrupt):
//!
//! * the UART to the PC: `embedded_io` [`Read`] + [`ReadReady`] + [`Write`]
//!   (what the embedded-hal 1.0 HALs implement for their serial ports);
//! * a monotonic clock in microseconds since boot: [`Clock`];
//! * the twelve joint drives: [`Drives`] (read the joints, take impedance
//!   targets or switch off, report a fault);
//! * the base's sensors: [`BaseSensors`] (IMU, foot contacts).
//!
//! Everything the protocol decides (sessions, watchdog, damping timer,
//! e-stop latch, error reports and their rate limit) is
//! [`quadproto::RobotLink`]'s; this crate only moves bytes, samples and
//! targets between it and the hardware. No allocation, no `f64`.

#![no_std]
#![forbid(unsafe_code)]

use embedded_hal::delay::DelayNs;
use embedded_io::{Read, ReadReady, Write};
use quadproto::{
    encode, safe_state_command, timing, Actuation, Decoder, ErrorCode, Frame, JointCommand,
    LinkState, Message, ProtocolError, RobotLink, RobotLinkConfig, StateMsg, MAX_ENCODED_LEN,
    NUM_JOINTS,
};

/// A monotonic clock, microseconds since boot. embedded-hal 1.0 has no
/// clock trait: a free-running timer extended to 64 bits, or an RTIC or
/// embassy monotonic, gives this. It must never go backwards; the watchdog
/// and the damping timer are measured with it.
pub trait Clock {
    fn now_us(&mut self) -> u64;
}

/// One sample of every joint, in the protocol's joint order (LF_HAA,
/// LF_HFE, LF_KFE, RF_*, LH_*, RH_*), in the robot description's signs and
/// zeros.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointSample {
    /// Positions, rad.
    pub q: [f32; NUM_JOINTS],
    /// Velocities, rad/s.
    pub dq: [f32; NUM_JOINTS],
    /// Measured or estimated torques, N m.
    pub tau: [f32; NUM_JOINTS],
}

/// The twelve joint drives.
pub trait Drives {
    /// Samples every joint.
    fn read(&mut self) -> JointSample;
    /// Every drive applies
    /// `tau = tau_ff + kp (q - q_meas) + kd (dq - dq_meas)`, clamped to its
    /// torque limit, until the next call: a Command's targets and the safe
    /// state's alike, so a drive that runs this law itself at a higher rate
    /// takes them as they are.
    fn set_targets(&mut self, targets: &[JointCommand; NUM_JOINTS]);
    /// Zero torque on every joint (state Disabled).
    fn off(&mut self);
    /// An active drive fault (over-temperature, under-voltage, a drive that
    /// stopped answering), as a code in `0x0100..=0xFFFF` (lower codes are
    /// taken as `0x0100`), or None when every drive is healthy. While one is
    /// active the robot damps and refuses Enable.
    fn fault(&mut self) -> Option<u16> {
        None
    }
}

/// One IMU sample, in the base frame (x forward, y left, z up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuSample {
    /// Orientation, unit quaternion w, x, y, z (base -> world).
    pub quat: [f32; 4],
    /// Angular rate, rad/s.
    pub gyro: [f32; 3],
    /// Specific force, m/s^2 (+9.81 on z when level and still).
    pub accel: [f32; 3],
}

impl Default for ImuSample {
    fn default() -> Self {
        Self {
            quat: [1.0, 0.0, 0.0, 0.0],
            gyro: [0.0; 3],
            accel: [0.0, 0.0, timing::GRAVITY],
        }
    }
}

/// The base's sensors.
pub trait BaseSensors {
    fn imu(&mut self) -> ImuSample;
    /// Foot contact bits: bit 0 LF, 1 RF, 2 LH, 3 RH. A robot without foot
    /// sensors reports 0; the PC estimates contacts itself.
    fn contacts(&mut self) -> u8 {
        0
    }
}

/// What a port sets per robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config {
    /// The link's timers and the safe state's damping gain.
    pub link: RobotLinkConfig,
    /// Differs from boot to boot (a hardware random number, or a boot
    /// counter kept in flash shifted left by 16): sessions of an earlier
    /// boot then never match the current one (docs/PROTOCOL.md 2.6).
    pub boot_id: u32,
    /// Joint position bounds (rad): a Command's target positions are
    /// clamped into them (docs/PROTOCOL.md 3.1).
    pub joint_limits: [(f32, f32); NUM_JOINTS],
    /// At most this many bytes are taken from the UART in one tick, so that
    /// a flood of bytes delays the drives by a bounded time; the rest wait
    /// for the next tick. The default is two ticks' worth at 2 Mbaud.
    pub rx_budget: usize,
}

impl Config {
    /// A robot of `mass_kg` whose longest thigh or shank is `segment_m`
    /// long: the safe state's damping from the landing rule
    /// (docs/PROTOCOL.md 5.5), the protocol's timers, no joint bounds. None
    /// when the rule has no gain for these numbers (not finite, not
    /// positive).
    pub fn for_robot(mass_kg: f32, segment_m: f32, boot_id: u32) -> Option<Self> {
        let kd = timing::landing_damping(mass_kg, segment_m, timing::MAX_LANDING_SPEED)?;
        Some(Self {
            link: RobotLinkConfig {
                damping_kd: kd,
                ..RobotLinkConfig::default()
            },
            boot_id,
            joint_limits: [(f32::NEG_INFINITY, f32::INFINITY); NUM_JOINTS],
            rx_budget: RX_BUDGET,
        })
    }
}

/// 2 Mbaud, 8N1, is 200 bytes per ms: 500 a 2.5 ms tick.
const RX_BUDGET: usize = 1000;

/// What the drives were told in a tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Drive {
    /// Zero torque (Disabled).
    Off,
    /// The safe state: damping, the abduction joints held (Damping,
    /// EStopped, and Enabled before its first Command).
    Safe,
    /// The latest valid Command.
    Command,
}

/// One tick's outcome, for a port's diagnostics (and the tests).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TickReport {
    pub now_us: u64,
    /// The link state after the tick.
    pub state: LinkState,
    pub drive: Drive,
    /// Frames accepted and rejected by the decoder in this tick.
    pub frames: u16,
    pub rejected: u16,
}

/// Counts of the firmware's own (wrapping): what the link's State does not
/// carry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    pub ticks: u32,
    pub rx_bytes: u32,
    /// Reads that failed (a UART overrun, a framing or parity error).
    pub rx_errors: u32,
    pub tx_frames: u32,
    /// Frames that could not be written.
    pub tx_errors: u32,
    /// Ticks [`Firmware::run`] started a whole period or more late.
    pub overruns: u32,
}

/// The robot side of the link over real peripherals: the UART `U`, the
/// clock `C`, the drives `D` and the base sensors `S`.
pub struct Firmware<U, C, D, S> {
    uart: U,
    clock: C,
    drives: D,
    sensors: S,
    config: Config,
    link: RobotLink,
    decoder: Decoder,
    /// One counter for every frame the robot sends (docs/PROTOCOL.md 2.5).
    tx_seq: u16,
    /// The joint angles when the safe state began: its abduction joints are
    /// held there (docs/PROTOCOL.md 5.5).
    hold: Option<[f32; NUM_JOINTS]>,
    /// The drive fault passed to the link (0: none).
    fault: u16,
    stats: Stats,
}

impl<U, C, D, S> Firmware<U, C, D, S>
where
    U: Read + ReadReady + Write,
    C: Clock,
    D: Drives,
    S: BaseSensors,
{
    /// At power-up: Disabled, no session, the drives off.
    pub fn new(uart: U, clock: C, mut drives: D, sensors: S, config: Config) -> Self {
        drives.off();
        Self {
            uart,
            clock,
            drives,
            sensors,
            link: RobotLink::with_boot_id(config.link, config.boot_id),
            config,
            decoder: Decoder::new(),
            tx_seq: 0,
            hold: None,
            fault: 0,
            stats: Stats::default(),
        }
    }

    /// One control tick (docs/PROTOCOL.md 5.4), at the clock's time:
    ///
    /// 1. the received bytes through the decoder into the link, answering
    ///    Pings and Hellos and reporting rejected frames;
    /// 2. the drives' fault, the watchdog and the damping timer;
    /// 3. the drives: off, the safe state, or the latest Command;
    /// 4. a State with the samples and the link's fields.
    pub fn tick(&mut self) -> TickReport {
        let now = self.clock.now_us();
        let (frames, rejected) = self.receive(now);

        match self.drives.fault() {
            Some(code) => {
                let code = code.max(ErrorCode::Fault as u16);
                if code != self.fault {
                    self.link.set_fault(now, code);
                    self.fault = code;
                }
            }
            None if self.fault != 0 => {
                // The robot stays where the fault put it until an Enable.
                self.link.clear_fault();
                self.fault = 0;
            }
            None => {}
        }
        let tick = self.link.tick(now);
        if let Some(report) = tick.report {
            self.send(&report);
        }

        let joints = self.drives.read();
        let drive = match tick.actuation {
            Actuation::Off => {
                self.hold = None;
                self.drives.off();
                Drive::Off
            }
            Actuation::Damp { kd } => {
                let hold = self.hold.get_or_insert(joints.q);
                self.drives
                    .set_targets(&safe_state_command(kd, hold).joints);
                Drive::Safe
            }
            Actuation::Command(mut c) => {
                self.hold = None;
                for (jc, (lo, hi)) in c.joints.iter_mut().zip(self.config.joint_limits) {
                    // max/min rather than clamp: no panic on bounds a port
                    // got wrong.
                    jc.q = jc.q.max(lo).min(hi);
                }
                self.drives.set_targets(&c.joints);
                Drive::Command
            }
        };

        let imu = self.sensors.imu();
        let mut state = StateMsg {
            t_us: now,
            q: joints.q,
            dq: joints.dq,
            tau: joints.tau,
            quat: imu.quat,
            gyro: imu.gyro,
            accel: imu.accel,
            // Bits 4..7 are defined as 0.
            contacts: self.sensors.contacts() & 0x0F,
            ..StateMsg::default()
        };
        self.link.fill_state(&mut state);
        self.send(&Message::State(state));

        self.stats.ticks = self.stats.ticks.wrapping_add(1);
        TickReport {
            now_us: now,
            state: self.link.state(),
            drive,
            frames,
            rejected,
        }
    }

    /// Ticks every [`timing::STATE_PERIOD_US`] (400 Hz) for ever, waiting
    /// with `delay` in between. A tick that starts a whole period late is
    /// counted ([`Stats::overruns`]) and the schedule restarts from it,
    /// rather than running the missed ticks back to back.
    pub fn run<Dl: DelayNs>(&mut self, delay: &mut Dl) -> ! {
        let period = timing::STATE_PERIOD_US;
        let mut next = self.clock.now_us();
        loop {
            self.tick();
            next += period;
            let now = self.clock.now_us();
            if now < next {
                // At most one period: a clock that jumped cannot stall the loop.
                delay.delay_us((next - now).min(period) as u32);
            } else if now - next >= period {
                self.stats.overruns = self.stats.overruns.wrapping_add(1);
                next = now;
            }
        }
    }

    /// Step 1 of the tick; returns the frames accepted and rejected.
    fn receive(&mut self, now: u64) -> (u16, u16) {
        let (mut frames, mut rejected) = (0u16, 0u16);
        let mut budget = self.config.rx_budget;
        let mut chunk = [0u8; 64];
        while budget > 0 {
            match self.uart.read_ready() {
                Ok(true) => {}
                Ok(false) => break,
                Err(_) => {
                    self.stats.rx_errors = self.stats.rx_errors.wrapping_add(1);
                    break;
                }
            }
            let n = budget.min(chunk.len());
            let got = match self.uart.read(&mut chunk[..n]) {
                Ok(0) => break,
                Ok(k) => k.min(n),
                Err(_) => {
                    // Bytes were lost: the frame they belonged to is
                    // dropped here, and the decoder is in step again at
                    // the next delimiter.
                    self.stats.rx_errors = self.stats.rx_errors.wrapping_add(1);
                    self.decoder.reset();
                    break;
                }
            };
            budget -= got;
            self.stats.rx_bytes = self.stats.rx_bytes.wrapping_add(got as u32);
            for &b in &chunk[..got] {
                match self.decoder.push(b) {
                    Some(Ok(frame)) => {
                        frames = frames.wrapping_add(1);
                        self.on_frame(now, &frame);
                    }
                    Some(Err(e)) => {
                        rejected = rejected.wrapping_add(1);
                        self.on_decode_error(now, &e);
                    }
                    None => {}
                }
            }
        }
        (frames, rejected)
    }

    fn on_frame(&mut self, now: u64, frame: &Frame) {
        if let Some(reply) = self.link.on_frame(now, frame) {
            self.send(&reply);
        }
    }

    fn on_decode_error(&mut self, now: u64, err: &ProtocolError) {
        if let Some(reply) = self.link.on_decode_error(now, err) {
            self.send(&reply);
        }
    }

    /// Sends a frame in the current session (after a Hello: the one it
    /// granted, which the Welcome announces).
    fn send(&mut self, m: &Message) {
        let mut buf = [0u8; MAX_ENCODED_LEN];
        // A robot sends no Command, the only message encode can refuse, and
        // MAX_ENCODED_LEN holds any frame: this never fails.
        let Ok(n) = encode(m, self.tx_seq, self.link.session(), &mut buf) else {
            return;
        };
        self.tx_seq = self.tx_seq.wrapping_add(1);
        match self.uart.write_all(&buf[..n]) {
            Ok(()) => self.stats.tx_frames = self.stats.tx_frames.wrapping_add(1),
            Err(_) => self.stats.tx_errors = self.stats.tx_errors.wrapping_add(1),
        }
    }

    pub fn link(&self) -> &RobotLink {
        &self.link
    }

    pub fn decoder(&self) -> &Decoder {
        &self.decoder
    }

    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    pub fn uart(&mut self) -> &mut U {
        &mut self.uart
    }

    pub fn drives(&mut self) -> &mut D {
        &mut self.drives
    }

    pub fn sensors(&mut self) -> &mut S {
        &mut self.sensors
    }

    pub fn clock(&mut self) -> &mut C {
        &mut self.clock
    }

    /// Gives the peripherals back.
    pub fn release(self) -> (U, C, D, S) {
        (self.uart, self.clock, self.drives, self.sensors)
    }
}
