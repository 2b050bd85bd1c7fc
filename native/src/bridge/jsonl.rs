//! `--log FILE.jsonl`: every tick as a JSON line, written on a thread of
//! its own.

use std::io::Write;
use std::sync::mpsc::Receiver;

use quadcore::protocol::NUM_JOINTS;

/// One tick of the log, as the tick thread hands it to the log writer.
pub struct TickLine {
    pub tick: u64,
    pub t: f64,
    pub late_us: u64,
    pub robot_t: f64,
    pub fresh_state: bool,
    pub fresh_command: bool,
    pub standing_up: bool,
    pub walk: bool,
    pub vcmd: [f64; 3],
    pub q: [f64; 19],
    pub v: [f64; 3],
    pub status: u16,
    pub contacts: u8,
    pub rtt_us: Option<f64>,
}

/// The log writer thread: one JSON object a line, flushed per line.
pub fn write_log(file: std::fs::File, lines: Receiver<TickLine>) {
    let mut w = std::io::BufWriter::new(file);
    for l in lines {
        let line = serde_json::json!({
            "tick": l.tick,
            "t": l.t,
            "late_us": l.late_us,
            "robot_t": l.robot_t,
            "fresh_state": l.fresh_state,
            "fresh_command": l.fresh_command,
            "mode": if l.standing_up { "stand_up" } else if l.walk { "walk" } else { "stand" },
            "vcmd": l.vcmd,
            "p": [l.q[0], l.q[1], l.q[2]],
            "quat": [l.q[3], l.q[4], l.q[5], l.q[6]],
            "v": l.v,
            "joints": &l.q[7..7 + NUM_JOINTS],
            "status": l.status,
            "contacts": l.contacts,
            "rtt_us": l.rtt_us,
        });
        if writeln!(w, "{line}").and_then(|_| w.flush()).is_err() {
            eprintln!("bridge: the log cannot be written; logging stops");
            break;
        }
    }
}
