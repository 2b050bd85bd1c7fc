//! Per-frame cost of the bridge protocol: encode and decode of a Command
//! and a State, and one robot-side tick. Prints one JSON line per case:
//! mean nanoseconds per operation over batches, median of the batches.
//!
//! `cargo bench -p quadproto --bench protocol`

use std::hint::black_box;
use std::time::Instant;

use quadproto::{
    encode, CommandMsg, Decoder, Frame, JointCommand, Message, RobotLink, RobotLinkConfig,
    StateMsg, MAX_ENCODED_LEN,
};

const BATCH: usize = 1000;
const BATCHES: usize = 200;

fn bench(name: &str, mut f: impl FnMut(usize)) {
    for i in 0..BATCH {
        f(i);
    }
    let mut per_op: Vec<f64> = (0..BATCHES)
        .map(|b| {
            let t = Instant::now();
            for i in 0..BATCH {
                f(b * BATCH + i);
            }
            t.elapsed().as_nanos() as f64 / BATCH as f64
        })
        .collect();
    per_op.sort_by(|a, b| a.total_cmp(b));
    println!(
        "{{\"bench\":\"protocol/{name}\",\"median_ns\":{:.1},\"p99_ns\":{:.1}}}",
        per_op[BATCHES / 2],
        per_op[BATCHES * 99 / 100]
    );
}

fn main() {
    let mut cmd = CommandMsg::default();
    for (j, jc) in cmd.joints.iter_mut().enumerate() {
        *jc = JointCommand {
            q: 0.1 * j as f32,
            dq: -0.2,
            tau_ff: 1.5,
            kp: 40.0,
            kd: 1.0,
        };
    }
    let state = StateMsg {
        quat: [1.0, 0.0, 0.0, 0.0],
        accel: [0.0, 0.0, 9.81],
        ..Default::default()
    };
    let mut buf = [0u8; MAX_ENCODED_LEN];
    for (name, msg) in [
        ("command", Message::Command(cmd)),
        ("state", Message::State(state)),
    ] {
        bench(&format!("encode_{name}"), |i| {
            black_box(encode(black_box(&msg), i as u16, 1, &mut buf).unwrap());
        });
        let n = encode(&msg, 0, 1, &mut buf).unwrap();
        let wire = buf[..n].to_vec();
        let mut d = Decoder::new();
        bench(&format!("decode_{name}"), |_| {
            let mut got: Option<Frame> = None;
            d.feed(black_box(&wire), |r| got = r.ok());
            black_box(got.unwrap());
        });
    }
    let mut link = RobotLink::new(RobotLinkConfig::default());
    let hello = Frame {
        seq: 0,
        session: 0,
        message: Message::Hello { nonce: 7 },
    };
    link.on_frame(0, &hello);
    let session = link.session();
    let enable = Frame {
        seq: 0,
        session,
        message: Message::Enable,
    };
    link.on_frame(0, &enable);
    bench("robot_link_command_and_tick", |i| {
        let t = i as u64 * 2500;
        let f = Frame {
            seq: (i + 1) as u16,
            session,
            message: Message::Command(cmd),
        };
        black_box(link.on_frame(t, &f));
        black_box(link.tick(t));
    });
}
