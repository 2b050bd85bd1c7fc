//! The recorder: the loop's cheap hand-over of samples into a bounded
//! queue, and the writer thread that encodes them and writes every output.

use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;
use std::time::Instant;

use quadcore::plan::motion::MotionPlan;
use serde_json::{json, Value};

use super::encode::Encoder;
use super::mcap_out::McapOut;
use super::{Full, Options, Tick};

/// Samples the queue holds: 20 s of ticks at 400 Hz, so that a writer held
/// up by a slow disk for seconds loses nothing.
pub const QUEUE: usize = 8192;

/// How long the writer sleeps when the queue is empty: a live viewer sees a
/// sample at most this much later.
const POLL: std::time::Duration = std::time::Duration::from_millis(2);

// Not boxed: a boxed tick would allocate on the loop; the queue's slots are
// allocated once, at their largest.
#[allow(clippy::large_enum_variant)]
enum Sample {
    Tick(Tick),
    Plan { time_ns: u64, plan: Arc<MotionPlan> },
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
            // The file first: a message it cannot take stops the logging, and
            // goes to no viewer either.
            let written = outs
                .mcap
                .as_mut()
                .map_or(Ok(()), |m| m.write(*topic, time_ns, publish_ns, data));
            if let Err(e) = written {
                eprintln!("quadctl: the log cannot be written ({e}); logging stops");
                failed = Some(e);
                break;
            }
            #[cfg(feature = "live")]
            if let Some(l) = &mut outs.live {
                l.write(*topic, time_ns, data);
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

#[cfg(test)]
mod tests {
    use super::super::test_support::{options, tick_at};
    use super::*;
    use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};

    /// Handing ticks over allocates nothing, also when the queue is full and
    /// they are dropped; every tick is either sent or counted as dropped, and
    /// the file closes with what was sent.
    #[test]
    fn the_hand_over_allocates_nothing_and_counts_what_it_drops() {
        let robot = default_robot();
        let path = std::env::temp_dir().join(format!("quadctl-unit-{}.mcap", std::process::id()));
        let mut rec =
            Recorder::start(options(Some(path.to_string_lossy().into_owned()))).expect("starts");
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
}
