//! `quadctl sim --log FILE.mcap` read back with the `mcap` crate, the flags'
//! refusals, and `--foxglove` served to a WebSocket client on 127.0.0.1.
//! Children are ended by their own handles only.

use std::process::{Command, Stdio};

use quadcore::model::default_robot::DEFAULT_ROBOT_URDF;
use serde_json::Value;

#[path = "support/mcap_read.rs"]
mod mcap_read;
use mcap_read::{check_common, read_mcap, scratch, CHANNELS};

fn quadctl(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_quadctl"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("quadctl runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_sim_mcap_log_reads_back_with_every_channel_and_the_simulation_clock() {
    let dir = scratch("sim");
    let path = dir.join("run.mcap");
    let p = path.to_str().expect("utf-8 path");
    let (code, out, err) = quadctl(&[
        "sim",
        "--vx",
        "0.3",
        "--stand",
        "0.5",
        "--duration",
        "1",
        "--log",
        p,
    ]);
    assert_eq!(code, 0, "{err}");
    let summary: Value = serde_json::from_str(&out).expect("summary");
    let ticks = summary["control_ticks"].as_u64().expect("ticks") as usize;
    // 1.5 s at 400 Hz.
    assert_eq!(ticks, 600);
    // Flat out, the recorder waits for the writer rather than drop a tick.
    assert_eq!(summary["log"]["dropped"], 0);
    let bytes = std::fs::read(&path).expect("the log");
    let topics = read_mcap(&bytes);
    let mut want: Vec<&str> = CHANNELS.to_vec();
    want.sort();
    assert_eq!(topics.keys().map(String::as_str).collect::<Vec<_>>(), want);
    let times = check_common(&topics, ticks);
    // The simulation's clock: the first tick at 0, then every 2.5 ms on
    // average (the 1 kHz plant puts each tick on a whole millisecond).
    assert_eq!(times[0], 0);
    for (k, t) in times.iter().enumerate() {
        let nominal = k as i64 * 2_500_000;
        assert!(
            (*t as i64 - nominal).abs() <= 1_000_000,
            "tick {k} at {t} ns"
        );
        assert_eq!(t % 1_000_000, 0, "tick {k} at {t} ns");
    }
    // Published at the same simulated time it was measured.
    assert!(topics["/joint_states"].iter().all(|m| m.0 == m.1));
    // No /link: a simulation has no serial link.
    assert!(!topics.contains_key("/link"));
    // The robot is attached, as the file's viewers expect.
    let summary_rec = mcap::Summary::read(&bytes).expect("summary").expect("one");
    let index = summary_rec
        .attachment_indexes
        .iter()
        .find(|a| a.name == "robot.urdf")
        .expect("robot.urdf attached");
    let urdf = mcap::read::attachment(&bytes, index).expect("attachment");
    assert_eq!(urdf.data.as_ref(), DEFAULT_ROBOT_URDF.as_bytes());
    // The walk is commanded: stand first, then walk at 0.3 m/s.
    let command = &topics["/command"];
    assert_eq!(command[0].2["mode"], "stand");
    assert_eq!(command[ticks - 1].2["mode"], "walk");
    assert_eq!(command[ticks - 1].2["vx"], 0.3);
    // Feet on the ground carry the weight: the measured forces add up to
    // about the robot's weight while it stands.
    let feet = topics["/contact_forces"][100].2["feet"]
        .as_array()
        .expect("feet")
        .clone();
    let fz: f64 = feet
        .iter()
        .map(|f| f["measured"]["z"].as_f64().expect("measured z"))
        .sum();
    let mass = quadcore::model::default_robot::default_robot()
        .model
        .total_mass();
    assert!(
        (fz / (mass * 9.81) - 1.0).abs() < 0.2,
        "{fz} N for {mass} kg"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn log_and_live_flags_refuse_bad_input_clearly() {
    let dir = scratch("refuse");
    let missing = dir.join("no-such-dir").join("run.mcap");
    let (code, _, err) = quadctl(&[
        "sim",
        "--duration",
        "0.1",
        "--log",
        missing.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("cannot create log"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for bad in ["host:", "70000", "[::1]:x"] {
        let (code, _, err) = quadctl(&["sim", "--duration", "0.1", "--foxglove", bad]);
        assert_eq!(code, 1, "{bad}");
        assert!(err.contains("--foxglove"), "{bad}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let (code, _, err) = quadctl(&["sim", "--speed", "0"]);
    assert_eq!(code, 1);
    assert!(err.contains("--speed must be in (0, 100]"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(not(feature = "live"))]
#[test]
fn without_the_live_feature_foxglove_says_so() {
    let (code, _, err) = quadctl(&["sim", "--duration", "0.1", "--foxglove"]);
    assert_eq!(code, 1);
    assert!(err.contains("built without the live view"), "{err}");
}

#[cfg(feature = "live")]
#[test]
fn a_busy_port_is_refused_clearly() {
    let busy = std::net::TcpListener::bind("127.0.0.1:0").expect("a port");
    let port = busy.local_addr().expect("addr").port().to_string();
    let (code, _, err) = quadctl(&["sim", "--duration", "0.1", "--foxglove", &port]);
    assert_eq!(code, 1);
    assert!(err.contains("cannot listen on 127.0.0.1:"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[cfg(feature = "live")]
#[test]
fn the_live_view_streams_joint_states_to_a_client_on_loopback() {
    use mcap_read::stamp_ns;
    use std::io::{BufRead, BufReader};
    use std::time::{Duration, Instant};
    use tungstenite::client::IntoClientRequest;
    use tungstenite::Message;

    let mut child = Command::new(env!("CARGO_BIN_EXE_quadctl"))
        .args([
            "sim",
            "--stand",
            "30",
            "--duration",
            "0",
            "--foxglove",
            "127.0.0.1:0",
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("quadctl starts");
    struct Kill(std::process::Child);
    impl Drop for Kill {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let stderr = child.stderr.take().expect("stderr");
    let child = Kill(child);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let url = loop {
        let line = rx
            .recv_timeout(Duration::from_secs(30))
            .expect("the live view's address on stderr");
        if let Some(url) = line.strip_prefix("sim: Foxglove live view on ") {
            break url.to_string();
        }
    };
    assert!(url.starts_with("ws://127.0.0.1:"), "{url}");
    let mut request = url.as_str().into_client_request().expect("request");
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.sdk.v1".parse().expect("header"),
    );
    let (mut ws, _) = tungstenite::connect(request).expect("connects");
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(Duration::from_secs(5)))
            .expect("timeout");
    }
    let t0 = Instant::now();
    let mut channel: Option<u64> = None;
    let mut got: Vec<(u64, Value)> = Vec::new();
    while got.len() < 3 {
        assert!(t0.elapsed() < Duration::from_secs(30), "no joint states");
        match ws.read().expect("a message") {
            Message::Text(text) => {
                let v: Value = serde_json::from_str(text.as_str()).expect("JSON");
                if v["op"] != "advertise" || channel.is_some() {
                    continue;
                }
                let advertised = v["channels"].as_array().expect("channels");
                let joints = advertised
                    .iter()
                    .find(|c| c["topic"] == "/joint_states")
                    .expect("/joint_states advertised");
                assert_eq!(joints["encoding"], "json");
                assert_eq!(joints["schemaName"], "quadctl.JointStates");
                let id = joints["id"].as_u64().expect("id");
                channel = Some(id);
                let subscribe = serde_json::json!({
                    "op": "subscribe",
                    "subscriptions": [{ "id": 7, "channelId": id }],
                });
                ws.send(Message::Text(subscribe.to_string().into()))
                    .expect("subscribes");
            }
            Message::Binary(b) if b.first() == Some(&1) && b.len() > 13 => {
                assert_eq!(u32::from_le_bytes(b[1..5].try_into().unwrap()), 7);
                let log_time = u64::from_le_bytes(b[5..13].try_into().unwrap());
                let v: Value = serde_json::from_slice(&b[13..]).expect("JSON joint states");
                got.push((log_time, v));
            }
            _ => {}
        }
    }
    let names = quadcore::model::default_robot::default_robot().joint_names();
    for (log_time, v) in &got {
        assert_eq!(v["name"].as_array().map(Vec::len), Some(12));
        assert_eq!(v["name"][0], names[0].as_str());
        assert_eq!(stamp_ns(&v["timestamp"]), *log_time);
    }
    // The simulation's clock runs on between messages.
    assert!(
        got.windows(2).all(|w| w[0].0 < w[1].0),
        "{:?}",
        got.iter().map(|g| g.0).collect::<Vec<_>>()
    );
    drop(child);
}
