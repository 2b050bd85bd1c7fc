//! Serial-link plumbing shared by `quadctl emulate` and `quadctl bridge`:
//! a non-blocking framed port on top of `serialport`, a monotonic clock in
//! microseconds, the stop flag of Ctrl-C / SIGTERM and timing statistics.

use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use quadcore::protocol::{encode, Decoder, Frame, Message, ProtocolError, MAX_ENCODED_LEN};
use quadcore::sim::NoiseRng;
use serialport::{SerialPort, TTYPort};

/// Opens a serial device (a UART, a USB CDC port or a pseudo-terminal).
pub fn open_port(path: &str, baud: u32) -> Result<TTYPort, String> {
    let mut port = serialport::new(path, baud)
        .timeout(Duration::ZERO)
        .open_native()
        .map_err(|e| format!("cannot open serial port '{path}': {e}"))?;
    port.set_timeout(Duration::ZERO)
        .map_err(|e| format!("serial port '{path}': {e}"))?;
    Ok(port)
}

/// A framed, non-blocking link: reads whatever is there, writes whole frames
/// or drops them (a full output buffer never blocks the control loop).
pub struct Link {
    port: TTYPort,
    decoder: Decoder,
    seq: u16,
    session: u32,
    rx: Vec<u8>,
    /// Frames written completely.
    pub tx_frames: u64,
    /// Frames dropped or cut short because the port would block.
    pub tx_dropped: u64,
    /// Frames in which one bit was flipped on purpose (`--corrupt`).
    pub tx_corrupted: u64,
    corrupt: Option<(f64, NoiseRng)>,
}

impl Link {
    pub fn new(mut port: TTYPort) -> Self {
        let _ = port.set_timeout(Duration::ZERO);
        Self {
            port,
            decoder: Decoder::new(),
            seq: 0,
            session: 0,
            rx: vec![0; 8192],
            tx_frames: 0,
            tx_dropped: 0,
            tx_corrupted: 0,
            corrupt: None,
        }
    }

    /// Flips one random bit in each outgoing frame with probability `rate`.
    pub fn set_corruption(&mut self, rate: f64, seed: u64) {
        if rate > 0.0 {
            self.corrupt = Some((rate, NoiseRng::new(seed)));
        }
    }

    pub fn decoder(&self) -> &Decoder {
        &self.decoder
    }

    /// The session every frame from now on carries in its header (the PC's
    /// once granted; the robot's current one).
    pub fn set_session(&mut self, session: u32) {
        self.session = session;
    }

    /// The seq the next frame sent gets.
    pub fn next_seq(&self) -> u16 {
        self.seq
    }

    /// Reads every byte available now and passes each decoded frame (or
    /// decode error) to `f`. Returns the number of bytes read.
    pub fn poll(&mut self, mut f: impl FnMut(Result<Frame, ProtocolError>)) -> usize {
        let mut total = 0;
        loop {
            let avail = self.port.bytes_to_read().unwrap_or(0) as usize;
            if avail == 0 {
                break;
            }
            let n = avail.min(self.rx.len());
            match self.port.read(&mut self.rx[..n]) {
                Ok(0) | Err(_) => break,
                Ok(k) => {
                    total += k;
                    self.decoder.feed(&self.rx[..k], &mut f);
                }
            }
        }
        total
    }

    /// Encodes and writes one frame; false when it could not be written whole.
    pub fn send(&mut self, msg: &Message) -> bool {
        let mut buf = [0u8; MAX_ENCODED_LEN];
        let Ok(n) = encode(msg, self.seq, self.session, &mut buf) else {
            return false;
        };
        self.seq = self.seq.wrapping_add(1);
        if let Some((rate, rng)) = self.corrupt.as_mut() {
            if rng.uniform() < *rate {
                let bit = (rng.next_u64() % (n as u64 * 8)) as usize;
                buf[bit / 8] ^= 1 << (bit % 8);
                self.tx_corrupted += 1;
            }
        }
        let mut off = 0;
        while off < n {
            match self.port.write(&buf[off..n]) {
                Ok(0) | Err(_) => break,
                Ok(k) => off += k,
            }
        }
        if off == n {
            self.tx_frames += 1;
            true
        } else {
            self.tx_dropped += 1;
            if off > 0 {
                // A cut frame: end it so the next one decodes.
                let _ = self.port.write(&[0]);
            }
            false
        }
    }
}

/// Monotonic microseconds since the clock was made.
pub struct Clock(Instant);

impl Clock {
    pub fn new() -> Self {
        Self(Instant::now())
    }
    pub fn now_us(&self) -> u64 {
        self.0.elapsed().as_micros() as u64
    }
    /// Sleeps until `deadline_us` (returns at once when it has passed).
    pub fn sleep_until(&self, deadline_us: u64) {
        let now = self.now_us();
        if deadline_us > now {
            std::thread::sleep(Duration::from_micros(deadline_us - now));
        }
    }
}

/// Set by Ctrl-C (SIGINT) and SIGTERM.
pub fn stop_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    // A second handler cannot be installed; the first one is enough.
    let _ = ctrlc::set_handler(move || f.store(true, Ordering::SeqCst));
    flag
}

/// p50, p99 and max of the samples (0 when empty), as JSON.
pub fn stats(samples: &mut [f64]) -> serde_json::Value {
    if samples.is_empty() {
        return serde_json::json!({"n": 0, "p50": 0.0, "p99": 0.0, "max": 0.0});
    }
    samples.sort_by(|a, b| a.total_cmp(b));
    let at = |p: f64| samples[((samples.len() - 1) as f64 * p).round() as usize];
    serde_json::json!({
        "n": samples.len(),
        "p50": at(0.5),
        "p99": at(0.99),
        "max": samples[samples.len() - 1],
    })
}

/// Puts the calling thread (and the threads it starts later) on the
/// SCHED_FIFO real-time policy at `priority` (1..=99), as a robot PC runs its
/// control loop; false (and nothing changed) without the privilege.
pub fn realtime(priority: i32) -> bool {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: plain system call on the calling thread with a valid parameter.
    unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) == 0 }
}

/// CPU seconds (user + system) used so far by the whole process, or by the
/// calling thread alone when `thread` (Linux `RUSAGE_THREAD`).
pub fn cpu_seconds(thread: bool) -> f64 {
    let who = if thread {
        libc::RUSAGE_THREAD
    } else {
        libc::RUSAGE_SELF
    };
    // SAFETY: getrusage fills the struct we own.
    let mut r: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(who, &mut r) } != 0 {
        return f64::NAN;
    }
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(r.ru_utime) + t(r.ru_stime)
}

/// A random non-zero u32, different in every process (std's per-process
/// hash keys, mixed with the clock): a PC's Hello nonce, an emulated
/// robot's boot id.
pub fn random_u32() -> u32 {
    use std::hash::BuildHasher;
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let h = std::collections::hash_map::RandomState::new().hash_one(t);
    ((h >> 32) as u32 ^ h as u32).max(1)
}
