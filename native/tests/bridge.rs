//! `quadctl emulate` and `quadctl bridge` as real processes over a real
//! pseudo-terminal, in real time. The tests run one at a time (a lock): each
//! needs the CPU for its two real-time processes. Children are ended by
//! their own handles only (`Child::kill`, i.e. their PIDs).
//!
//! The control rate is `QUADCTL_TEST_RATE` (default 400 Hz).

#[path = "support/bridge_runs.rs"]
mod bridge_runs;
#[path = "../../core/tests/support/erd.rs"]
mod erd;
#[path = "support/mcap_read.rs"]
mod mcap_read;

use std::io::{BufRead, BufReader};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

static SERIAL: Mutex<()> = Mutex::new(());

/// Emulator arguments for the tests that are not about the link's timing.
const STALL_TOLERANT_WATCHDOG: [&str; 2] = ["--watchdog-ms", "500"];

/// How long a Disabled robot takes to get there: the damping after a
/// Disable, and a little for the emulator to report it.
fn disable_damping() -> Duration {
    Duration::from_micros(quadcore::protocol::timing::DISABLE_DAMPING_US)
        + Duration::from_millis(300)
}

fn rate() -> String {
    std::env::var("QUADCTL_TEST_RATE").unwrap_or_else(|_| "400".into())
}

/// A child killed (by its handle) when dropped.
struct Proc {
    child: Child,
    stdout: Receiver<String>,
    stderr: Arc<Mutex<Vec<String>>>,
    stdin: Option<ChildStdin>,
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn spawn(args: &[&str]) -> Proc {
    spawn_with_stdin(args, Stdio::piped())
}

fn spawn_with_stdin(args: &[&str], stdin: Stdio) -> Proc {
    let mut child = Command::new(env!("CARGO_BIN_EXE_quadctl"))
        .args(args)
        .stdin(stdin)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("quadctl starts");
    let (tx, rx) = channel();
    let out = child.stdout.take().expect("stdout");
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let lines = Arc::new(Mutex::new(Vec::new()));
    let err = child.stderr.take().expect("stderr");
    let l2 = lines.clone();
    std::thread::spawn(move || {
        for line in BufReader::new(err).lines().map_while(Result::ok) {
            l2.lock().unwrap().push(line);
        }
    });
    let stdin = child.stdin.take();
    Proc {
        child,
        stdout: rx,
        stderr: lines,
        stdin,
    }
}

impl Proc {
    fn line(&self, timeout: Duration) -> String {
        self.stdout
            .recv_timeout(timeout)
            .unwrap_or_else(|_| panic!("no stdout line; stderr: {:?}", self.stderr()))
    }
    fn stderr(&self) -> Vec<String> {
        self.stderr.lock().unwrap().clone()
    }
    /// Waits for the exit (bounded); the exit code.
    fn wait(&mut self, timeout: Duration) -> i32 {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().expect("try_wait") {
                return s.code().unwrap_or(-1);
            }
            assert!(
                t0.elapsed() < timeout,
                "process still running after {timeout:?}; stderr: {:?}",
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    /// The last stdout line as JSON (the summary).
    fn summary(&self, timeout: Duration) -> serde_json::Value {
        let line = self.line(timeout);
        serde_json::from_str(&line).unwrap_or_else(|_| panic!("not JSON: {line}"))
    }
}

/// An emulator on a fresh pty; its device path.
fn emulator(extra: &[&str]) -> (Proc, String) {
    let mut args = vec!["emulate", "--pty"];
    args.extend_from_slice(extra);
    let p = spawn(&args);
    let first = p.line(Duration::from_secs(20));
    let path = first
        .strip_prefix("PTY ")
        .unwrap_or_else(|| panic!("first line is not 'PTY <path>': {first}"))
        .to_string();
    (p, path)
}

/// `quadctl bridge --port PATH --rate R` plus `extra` (and `--max-missed 40` unless given).
fn bridge_on(path: &str, extra: &[&str]) -> Proc {
    let r = rate();
    let mut args = vec!["bridge", "--port", path, "--rate", &r];
    // A State gap on the shared test machine is not what these runs test (a
    // fresh clone's run stopped a stand-up test on "no State for 25.8 ms"
    // with two suites on two cores); the State timeout has its own test.
    if !extra.contains(&"--max-missed") {
        args.extend_from_slice(&["--max-missed", "40"]);
    }
    args.extend_from_slice(extra);
    spawn(&args)
}

/// Waits for a bridge that must stop by itself: non-zero exit, `message` on
/// stderr; its summary.
fn expect_stop(bridge: &mut Proc, message: &str) -> serde_json::Value {
    let code = bridge.wait(Duration::from_secs(30));
    let b = bridge.summary(Duration::from_secs(5));
    println!("bridge: {b}");
    assert_ne!(code, 0, "{b}");
    let err = bridge.stderr().join("\n");
    assert!(err.contains(message), "{err}");
    b
}

/// Stops the emulator by closing its stdin; its summary.
fn finish_emulator(mut e: Proc) -> serde_json::Value {
    drop(e.stdin.take());
    let s = e.summary(Duration::from_secs(10));
    assert_eq!(e.wait(Duration::from_secs(10)), 0, "{:?}", e.stderr());
    s
}

/// Attempts of a trotting test: the controller runs on the state estimate
/// through a real-time link on a shared, loaded machine and now and then
/// stumbles (a re-plan tick is late, the estimate drifts); one stumble in a
/// run is retried, and every attempt is printed.
const ATTEMPTS: usize = 3;

/// Stand 2 s, trot 10 s at 0.5 m/s; Err(why) when the robot did not make it.
fn trot_once() -> Result<(), String> {
    let (emu, path) = emulator(&[]);
    let log = std::env::temp_dir().join(format!("quadctl-bridge-{}.jsonl", std::process::id()));
    let log_s = log.to_string_lossy().to_string();
    let r = rate();
    let mut bridge = spawn(&[
        "bridge",
        "--port",
        &path,
        "--rate",
        &r,
        "--vx",
        "0.5",
        "--stand",
        "2",
        "--duration",
        "10",
        "--log",
        &log_s,
        // A State gap of 25 ms is the default stop; the shared test machine
        // stalls that long now and then, which is not what this test is about.
        "--max-missed",
        "40",
    ]);
    let code = bridge.wait(Duration::from_secs(60));
    let b = bridge.summary(Duration::from_secs(5));
    println!("bridge: {b}");
    let e = finish_emulator(emu);
    println!("emulator: {e}");
    // The log has one flushed line per tick, whatever the outcome.
    let text = std::fs::read_to_string(&log).expect("log");
    let _ = std::fs::remove_file(&log);
    let ticks = b["ticks"].as_u64().unwrap();
    assert_eq!(text.lines().count() as u64, ticks);
    if code != 0 {
        return Err(format!("bridge stopped: {:?}", bridge.stderr()));
    }
    let x = e["base_position"][0].as_f64().unwrap();
    if e["fell"] != false || x <= 2.0 {
        return Err(format!("fell or moved only {x} m: {e}"));
    }
    assert_eq!(e["watchdog_trips"], 0, "{e}");
    let last: serde_json::Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    assert_eq!(last["mode"], "walk");
    Ok(())
}

/// Runs `once` up to `ATTEMPTS` times (printing every failure); panics when none passed.
fn with_attempts(what: &str, once: fn() -> Result<(), String>) {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut failures = Vec::new();
    for attempt in 1..=ATTEMPTS {
        match once() {
            Ok(()) => return,
            Err(why) => {
                println!("attempt {attempt} failed: {why}");
                failures.push(why);
            }
        }
    }
    panic!("{what} failed {ATTEMPTS} times: {failures:?}");
}

#[test]
fn bridge_stands_and_trots_the_emulated_robot() {
    with_attempts("the trot", trot_once);
}

/// Trots 2 s, kills the bridge; Err when the bridge stopped by itself first.
fn kill_once() -> Result<(), String> {
    let (emu, path) = emulator(&[]);
    let r = rate();
    let mut bridge = spawn(&[
        "bridge",
        "--port",
        &path,
        "--rate",
        &r,
        "--vx",
        "0.5",
        "--stand",
        "1",
        "--duration",
        "30",
    ]);
    std::thread::sleep(Duration::from_secs(3));
    if bridge.child.try_wait().unwrap().is_some() {
        let _ = finish_emulator(emu);
        return Err(format!("the bridge stopped early: {:?}", bridge.stderr()));
    }
    bridge.child.kill().expect("kill the bridge");
    let _ = bridge.child.wait();
    // Killed mid-trot: the safe state sets the robot down on its body softly.
    let l = landing(&emu, Duration::from_secs(15));
    println!("landing: {l}");
    let v = l["impact_speed"].as_f64().unwrap();
    if v > 0.5 {
        let _ = finish_emulator(emu);
        return Err(format!("the body hit the ground at {v:.2} m/s: {l}"));
    }
    let errs = emu.stderr.clone();
    let e = finish_emulator(emu);
    println!("emulator: {e}");
    assert_eq!(e["watchdog_trips"], 1, "{e}");
    let lines = errs.lock().unwrap().clone();
    let trip = lines
        .iter()
        .filter_map(|l| l.strip_prefix("EVENT "))
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find(|v| v["event"] == "watchdog")
        .unwrap_or_else(|| panic!("no watchdog event: {lines:?}"));
    println!("trip: {trip}");
    let idle = trip["idle_ms"].as_f64().unwrap();
    // 50 ms + one 1 ms emulator tick; slack for a loaded machine's scheduler.
    assert!(
        (50.0..=51.0 + 10.0).contains(&idle),
        "watchdog after {idle} ms"
    );
    assert_eq!(e["link_state"], "Damping", "{e}");
    Ok(())
}

#[test]
fn killing_the_bridge_trips_the_emulator_watchdog() {
    with_attempts("killing the bridge", kill_once);
}

#[test]
fn stopping_the_emulator_stops_the_bridge_with_a_message() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (mut emu, path) = emulator(&[]);
    let r = rate();
    let mut bridge = spawn(&[
        "bridge",
        "--port",
        &path,
        "--rate",
        &r,
        "--stand",
        "1",
        "--duration",
        "30",
    ]);
    std::thread::sleep(Duration::from_secs(2));
    assert!(
        bridge.child.try_wait().unwrap().is_none(),
        "{:?}",
        bridge.stderr()
    );
    emu.child.kill().expect("kill the emulator");
    let t0 = Instant::now();
    let code = bridge.wait(Duration::from_secs(10));
    let dt = t0.elapsed();
    let b = bridge.summary(Duration::from_secs(5));
    println!("bridge exited {code} after {dt:?}: {b}");
    assert_ne!(code, 0);
    let err = bridge.stderr().join("\n");
    assert!(
        err.contains("no State from the robot for") && err.contains("limit 10 ticks"),
        "{err}"
    );
    // 10 ticks (25 ms at 400 Hz) plus process teardown and scheduling slack.
    assert!(dt < Duration::from_millis(1000), "{dt:?}");
}

#[test]
fn corrupted_frames_are_counted_and_too_many_stop_the_bridge() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let r = rate();
    // 1 % of the frames damaged: control goes on, the counters show it. A State gap
    // of 40 ticks and a 500 ms watchdog are tolerated here: this case is about
    // corruption, and a loaded machine can stall a process for tens of
    // milliseconds (on a fresh clone's CI run the robot's 50 ms watchdog
    // tripped 53 ms after the Enable, the bridge's ticks up to 20 ms late).
    let (emu, path) = emulator(&[
        "--corrupt",
        "0.01",
        STALL_TOLERANT_WATCHDOG[0],
        STALL_TOLERANT_WATCHDOG[1],
    ]);
    let mut bridge = spawn(&[
        "bridge",
        "--port",
        &path,
        "--rate",
        &r,
        "--stand",
        "3",
        "--duration",
        "0",
        "--max-missed",
        "40",
    ]);
    let code = bridge.wait(Duration::from_secs(30));
    let b = bridge.summary(Duration::from_secs(5));
    println!("low rate: {b}");
    assert_eq!(code, 0, "{b} {:?}", bridge.stderr());
    assert!(b["crc_errors"].as_u64().unwrap() + b["frames_bad"].as_u64().unwrap() > 0);
    let e = finish_emulator(emu);
    assert!(e["tx_corrupted"].as_u64().unwrap() > 0, "{e}");
    assert_eq!(e["fell"], false, "{e}");
    // 30 %: the bridge stops with the CRC message.
    let (emu, path) = emulator(&["--corrupt", "0.3"]);
    let mut bridge = bridge_on(&path, &["--stand", "3", "--duration", "0"]);
    expect_stop(&mut bridge, "CRC/frame error rate too high");
    let _ = finish_emulator(emu);
}

/// SIGTERM (as Ctrl-C) on the bridge: it stops commanding, sends Disable (or
/// EStop with --estop) and exits 0; the robot damps without a watchdog trip.
#[test]
fn a_signal_makes_the_bridge_disable_or_estop_the_robot() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let r = rate();
    for (extra, sent, final_state) in [
        (None, "Disable", "Disabled"),
        (Some("--estop"), "EStop", "EStopped"),
    ] {
        // Without the bridge's Disable the 500 ms watchdog would still trip
        // (and fail the count below); it rides out a stall of this machine.
        let (emu, path) = emulator(&STALL_TOLERANT_WATCHDOG);
        let mut args = vec![
            "bridge",
            "--port",
            &path,
            "--rate",
            &r,
            "--stand",
            "30",
            "--duration",
            "0",
            // This test is about the signal, not about a State gap: on a loaded
            // machine the bridge twice stopped within the first 1.5 s, most
            // likely on the default 25 ms gap (the trot test's reason too).
            "--max-missed",
            "40",
        ];
        args.extend(extra);
        let mut bridge = spawn(&args);
        std::thread::sleep(Duration::from_millis(1500));
        assert!(
            bridge.child.try_wait().unwrap().is_none(),
            "{:?}",
            bridge.stderr()
        );
        // SAFETY: a signal to the child this test started (its own PID).
        let rc = unsafe { libc::kill(bridge.child.id() as i32, libc::SIGTERM) };
        assert_eq!(rc, 0);
        let code = bridge.wait(Duration::from_secs(5));
        let b = bridge.summary(Duration::from_secs(5));
        println!("bridge: {b}");
        assert_eq!(code, 0, "{:?}", bridge.stderr());
        assert!(b["exit"].as_str().unwrap().contains("interrupted"), "{b}");
        assert_eq!(b["sent_on_exit"], sent);
        // Disable: the damping (the safe state), then off.
        std::thread::sleep(disable_damping());
        let e = finish_emulator(emu);
        println!("emulator: {e}");
        assert_eq!(e["watchdog_trips"], 0, "{e}");
        assert_eq!(e["link_state"], final_state, "{e}");
    }
}

/// The PC-side joint check: a URDF whose limits exclude the robot's pose
/// makes the bridge stop at once with the joint named, and disable the robot.
#[test]
fn a_joint_outside_its_limits_stops_the_bridge() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let urdf = quadcore::model::default_robot::DEFAULT_ROBOT_URDF;
    // The first knee (LF_KFE) limited to [-1.0, 0.1]: the standing knee is at -1.2.
    let narrowed = urdf.replacen(
        r#"lower="-2.7" upper="0.1""#,
        r#"lower="-1.0" upper="0.1""#,
        1,
    );
    assert_ne!(
        narrowed, urdf,
        "the test's URDF edit found nothing to change"
    );
    let file = std::env::temp_dir().join(format!("quadctl-limits-{}.urdf", std::process::id()));
    std::fs::write(&file, narrowed).expect("write urdf");
    let (emu, path) = emulator(&[]);
    let file_s = file.to_string_lossy().to_string();
    let mut bridge = bridge_on(
        &path,
        &["--robot", &file_s, "--stand", "5", "--duration", "0"],
    );
    let b = expect_stop(
        &mut bridge,
        "joint 2 (LF_KFE) at -1.200 rad is outside its bounds [-1.100, 0.200]",
    );
    let _ = std::fs::remove_file(&file);
    assert_eq!(b["sent_on_exit"], "Disable");
    // Stopped within a few ticks of the first State, not after the stand.
    assert!(b["ticks"].as_u64().unwrap() < 20, "{b}");
    std::thread::sleep(disable_damping());
    let e = finish_emulator(emu);
    assert_eq!(e["link_state"], "Disabled", "{e}");
    assert_eq!(e["watchdog_trips"], 0, "{e}");
}

/// Keys on a real terminal (a pseudo-terminal as the bridge's stdin): `w`
/// five times commands 0.5 m/s and the robot walks, space stops it, `x`
/// e-stops; the terminal's settings are restored on exit.
#[test]
fn keys_on_a_terminal_drive_and_estop_the_robot() {
    use serialport::TTYPort;
    use std::io::Write;
    use std::os::fd::{AsRawFd, FromRawFd, IntoRawFd};
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (mut master, slave) = TTYPort::pair().expect("a pseudo-terminal for stdin");
    let slave_fd = slave.into_raw_fd();
    // A cooked terminal, as a shell leaves it.
    // SAFETY: termios calls on the slave fd this test owns.
    let cooked = unsafe {
        let mut t: libc::termios = std::mem::zeroed();
        assert_eq!(libc::tcgetattr(slave_fd, &mut t), 0);
        t.c_lflag |= libc::ICANON | libc::ECHO | libc::ISIG;
        assert_eq!(libc::tcsetattr(slave_fd, libc::TCSANOW, &t), 0);
        t.c_lflag
    };
    // The keys are under test here, not the link's timing: a 500 ms watchdog
    // rides out a stall of this machine (once, the bridge's tick came 54 ms
    // late and the default 50 ms watchdog ended the run before the keys did).
    let (emu, path) = emulator(&STALL_TOLERANT_WATCHDOG);
    let r = rate();
    let log = std::env::temp_dir().join(format!("quadctl-keys-{}.jsonl", std::process::id()));
    let log_s = log.to_string_lossy().to_string();
    // SAFETY: the fd is ours and handed over to the child's stdin only.
    let stdin = unsafe { Stdio::from_raw_fd(libc::dup(slave_fd)) };
    let mut bridge = spawn_with_stdin(
        &[
            "bridge",
            "--port",
            &path,
            "--rate",
            &r,
            "--stand",
            "1",
            "--duration",
            "60",
            "--log",
            &log_s,
            "--max-missed",
            "40",
        ],
        stdin,
    );
    std::thread::sleep(Duration::from_millis(1500));
    master.write_all(b"wwwww").expect("keys");
    std::thread::sleep(Duration::from_secs(4));
    master.write_all(b" ").expect("space");
    std::thread::sleep(Duration::from_millis(1500));
    master.write_all(b"x").expect("x");
    let code = bridge.wait(Duration::from_secs(10));
    let b = bridge.summary(Duration::from_secs(5));
    println!("bridge: {b}");
    let err = bridge.stderr().join("\n");
    assert_eq!(code, 0, "{err}");
    assert!(
        b["exit"].as_str().unwrap().contains("e-stop requested"),
        "{b}"
    );
    assert_eq!(b["sent_on_exit"], "EStop");
    assert!(err.contains("bridge: keys:"), "{err}");
    assert!(err.contains("command vx 0.50 m/s, vy 0.00 m/s"), "{err}");
    // SAFETY: as above.
    let restored = unsafe {
        let mut t: libc::termios = std::mem::zeroed();
        assert_eq!(libc::tcgetattr(master.as_raw_fd(), &mut t), 0);
        t.c_lflag
    };
    let flags = libc::ICANON | libc::ECHO;
    assert_eq!(
        restored & flags,
        cooked & flags,
        "terminal settings not restored"
    );
    // SAFETY: closing the fd this test kept.
    unsafe { libc::close(slave_fd) };

    let text = std::fs::read_to_string(&log).expect("log");
    let _ = std::fs::remove_file(&log);
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let vcmd = |l: &serde_json::Value| l["vcmd"][0].as_f64().unwrap();
    let first_fast = lines
        .iter()
        .position(|l| (vcmd(l) - 0.5).abs() < 1e-9)
        .expect("the keys commanded 0.5 m/s");
    let stopped = lines[first_fast..]
        .iter()
        .position(|l| vcmd(l) == 0.0)
        .map(|k| k + first_fast)
        .expect("space stopped the command");
    let x = |l: &serde_json::Value| l["p"][0].as_f64().unwrap();
    let advanced = x(&lines[stopped]) - x(&lines[first_fast]);
    println!("walked {advanced:.2} m at the keys' 0.5 m/s");
    assert!(advanced > 1.0, "walked only {advanced} m");
    let e = finish_emulator(emu);
    println!("emulator: {e}");
    assert_eq!(e["link_state"], "EStopped", "{e}");
    assert_eq!(e["fell"], false, "{e}");
}

/// The PC-side fall check: an estimated base height below `--min-height`
/// (here set above the standing height) stops the bridge and disables the robot.
#[test]
fn a_base_below_the_height_bound_stops_the_bridge() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (emu, path) = emulator(&[]);
    let extra = ["--stand", "5", "--duration", "0", "--min-height", "0.65"];
    let mut bridge = bridge_on(&path, &extra);
    let b = expect_stop(&mut bridge, "is below the bound 0.650 m: the robot fell");
    assert_eq!(b["sent_on_exit"], "Disable");
    assert!(b["ticks"].as_u64().unwrap() < 100, "{b}");
    std::thread::sleep(disable_damping());
    let e = finish_emulator(emu);
    assert_eq!(e["link_state"], "Disabled", "{e}");
}

/// A robot switched on lying on the floor (the emulator's `--lying`: it
/// collapsed from its stance with the drives off, body and legs on the
/// ground): with the default fall rules the bridge stands it up, saying so,
/// then stands 1 s and trots 4 s at 0.3 m/s without being called fallen.
/// `robot`: `default` or a URDF path.
fn stand_up_from_the_floor_once(robot: &str) -> Result<(), String> {
    // The stand-up is under test here, not the link's timing (a 56 ms stall
    // of this shared machine once tripped the default 50 ms watchdog).
    let (emu, path) = emulator(&[
        "--lying",
        "--robot",
        robot,
        STALL_TOLERANT_WATCHDOG[0],
        STALL_TOLERANT_WATCHDOG[1],
    ]);
    let log = std::env::temp_dir().join(format!("quadctl-standup-{}.jsonl", std::process::id()));
    let log_s = log.to_string_lossy().to_string();
    let r = rate();
    let mut bridge = spawn(&[
        "bridge",
        "--port",
        &path,
        "--rate",
        &r,
        "--robot",
        robot,
        "--vx",
        "0.3",
        "--stand",
        "1",
        "--duration",
        "4",
        "--log",
        &log_s,
        // As in the trot test: a State gap on the shared machine is not under test.
        "--max-missed",
        "40",
    ]);
    let code = bridge.wait(Duration::from_secs(60));
    let b = bridge.summary(Duration::from_secs(5));
    println!("bridge ({robot}): {b}");
    let errs = emu.stderr.clone();
    let e = finish_emulator(emu);
    println!("emulator ({robot}): {e}");
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    let _ = std::fs::remove_file(&log);
    let lying = errs
        .lock()
        .unwrap()
        .iter()
        .filter_map(|l| l.strip_prefix("EVENT "))
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find(|v| v["event"] == "lying")
        .expect("the emulator reports the lying pose");
    println!("lying ({robot}): {lying}");
    let err = bridge.stderr().join("\n");
    if code != 0 {
        return Err(format!("bridge stopped: {err}"));
    }
    // Lying: the base far below the bridge's default bound (half the stance).
    let from = b["stand_up"]["from_height"].as_f64().unwrap();
    let lying_height = lying["base_height"].as_f64().unwrap();
    assert_eq!(b["stand_up"]["ran"], true, "{b}");
    assert!(err.contains("standing up from the floor: base at"), "{err}");
    assert!(err.contains("stood up in"), "{err}");
    let seconds = b["stand_up"]["seconds"].as_f64().expect("stood up");
    println!(
        "{robot}: lying at {lying_height:.3} m (estimated {from:.3} m), up after {seconds:.2} s"
    );
    assert!(seconds <= 5.0, "{b}");
    // One fall rule on both sides of the link, the robot's own.
    let rule = &b["fall_rule"];
    assert_eq!(rule, &e["fall_rule"], "{b} {e}");
    assert!(
        rule["min_base_height"].as_f64().unwrap() > lying_height,
        "{b}"
    );
    if e["fell"] != false || e["stood_up_at"].is_null() {
        return Err(format!("fell after standing up: {e}"));
    }
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(
        lines.first().map(|l| l["mode"].clone()),
        Some("stand_up".into())
    );
    assert_eq!(lines.last().map(|l| l["mode"].clone()), Some("walk".into()));
    let x = e["base_position"][0].as_f64().unwrap();
    if x < 0.5 {
        return Err(format!("trotted only {x} m: {e}"));
    }
    Ok(())
}

#[test]
fn the_default_robot_stands_up_from_the_floor_and_trots() {
    with_attempts("the default robot's stand-up", || {
        stand_up_from_the_floor_once("default")
    });
}

#[test]
fn anymal_c_and_go1_stand_up_from_the_floor_and_trot() {
    for (name, urdf) in [
        ("ANYmal C", "anymal_c_simple_description/urdf/anymal.urdf"),
        ("Go1", "go1_description/urdf/go1.urdf"),
    ] {
        let path = erd::erd_robot(urdf).to_string_lossy().to_string();
        println!("{name}: {path}");
        let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let mut failures = Vec::new();
        for attempt in 1..=ATTEMPTS {
            match stand_up_from_the_floor_once(&path) {
                Ok(()) => break,
                Err(why) => {
                    println!("{name}: attempt {attempt} failed: {why}");
                    failures.push(why);
                }
            }
        }
        assert!(failures.len() < ATTEMPTS, "{name}: {failures:?}");
    }
}

/// A robot that does not get up in time (here the height bound is above its
/// stance) is stopped with the reason and the bound it missed, and disabled.
#[test]
fn a_stand_up_that_does_not_get_up_in_time_stops_the_bridge() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (emu, path) = emulator(&[
        "--lying",
        STALL_TOLERANT_WATCHDOG[0],
        STALL_TOLERANT_WATCHDOG[1],
    ]);
    let extra = [
        &bridge_runs::BELOW_THE_HEIGHT_BOUND[..],
        &["--stand-up-limit", "2.5"],
    ]
    .concat();
    let mut bridge = bridge_on(&path, &extra);
    let b = expect_stop(
        &mut bridge,
        "the robot did not stand up within 2.5 s (--stand-up-limit): base at",
    );
    assert_eq!(b["stop"]["rule"], "stand_up_timeout", "{b}");
    assert!(b["stand_up"]["seconds"].is_null(), "{b}");
    let t = b["stop"]["time"].as_f64().unwrap();
    assert!((2.5..3.0).contains(&t), "{b}");
    assert!(bridge
        .stderr()
        .join("\n")
        .contains("below the bound 0.650 m (--min-height)"));
    assert_eq!(b["sent_on_exit"], "Disable");
    std::thread::sleep(disable_damping());
    let e = finish_emulator(emu);
    assert_eq!(e["link_state"], "Disabled", "{e}");
}

// ---------------------------------------------------------------- sessions

/// An emulator with `n` ports (`--ptys n`: one robot, n serial links, as
/// two PCs on one robot); its device paths.
fn emulator_ports(n: usize, extra: &[&str]) -> (Proc, Vec<String>) {
    let n_s = n.to_string();
    let mut args = vec!["emulate", "--ptys", &n_s];
    args.extend_from_slice(extra);
    let p = spawn(&args);
    let paths = (0..n)
        .map(|_| {
            let line = p.line(Duration::from_secs(20));
            line.strip_prefix("PTY ")
                .unwrap_or_else(|| panic!("not 'PTY <path>': {line}"))
                .to_string()
        })
        .collect();
    (p, paths)
}

/// The `EVENT {json}` lines a process wrote to stderr so far.
fn events(lines: &Arc<Mutex<Vec<String>>>) -> Vec<serde_json::Value> {
    lines
        .lock()
        .unwrap()
        .iter()
        .filter_map(|l| l.strip_prefix("EVENT "))
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

/// The sessions the emulated robot granted, in order.
fn sessions_granted(lines: &Arc<Mutex<Vec<String>>>) -> Vec<serde_json::Value> {
    events(lines)
        .into_iter()
        .filter(|e| e["event"] == "session")
        .collect()
}

/// A trotting bridge (the first PC) on `path`; Err when it stopped by itself
/// within `after`.
fn trotting_bridge(path: &str, after: Duration, extra: &[&str]) -> Result<Proc, String> {
    let mut args = vec![
        "--vx",
        "0.3",
        "--stand",
        "1",
        "--duration",
        "30",
        // A State gap of the shared machine is not what these tests are about.
        "--max-missed",
        "40",
    ];
    args.extend_from_slice(extra);
    let mut b = bridge_on(path, &args);
    std::thread::sleep(after);
    if b.child.try_wait().unwrap().is_some() {
        let _ = b.child.wait();
        return Err(format!("the first bridge stopped early: {:?}", b.stderr()));
    }
    Ok(b)
}

/// PC restart mid-trot: the first bridge is killed (by its own PID) while
/// it trots; the robot's watchdog damps it and it sinks; a second bridge on
/// the same port, same robot boot, opens a new session (the robot grants it
/// though the first PC never said goodbye), enables, stands the robot up
/// again from wherever it lies and trots.
fn restart_once() -> Result<(), String> {
    let (emu, path) = emulator(&[]);
    let first = trotting_bridge(&path, Duration::from_secs(3), &[])?;
    let mut first = first;
    first.child.kill().expect("kill the first bridge");
    let _ = first.child.wait();
    // A PC program restarts in seconds; by then the damped robot lies still
    // (a stand-up started while it still falls is another test's matter).
    std::thread::sleep(Duration::from_secs(2));
    let trips: Vec<_> = events(&emu.stderr)
        .into_iter()
        .filter(|e| e["event"] == "watchdog")
        .collect();
    assert_eq!(trips.len(), 1, "{trips:?}");
    let log = std::env::temp_dir().join(format!("quadctl-restart-{}.jsonl", std::process::id()));
    let log_s = log.to_string_lossy().to_string();
    let mut second = bridge_on(
        &path,
        &[
            "--vx",
            "0.3",
            "--stand",
            "1",
            "--duration",
            "3",
            "--max-missed",
            "40",
            "--log",
            &log_s,
        ],
    );
    let code = second.wait(Duration::from_secs(60));
    let b = second.summary(Duration::from_secs(5));
    println!("second bridge: {b}");
    let granted = sessions_granted(&emu.stderr);
    let e = finish_emulator(emu);
    println!("emulator: {e}");
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    let _ = std::fs::remove_file(&log);
    if code != 0 {
        return Err(format!("second bridge stopped: {:?}", second.stderr()));
    }
    // Two sessions on one boot: the second granted while the robot damped
    // after the watchdog trip, and it is the one the second bridge used.
    assert_eq!(e["sessions_granted"], 2, "{e}");
    assert_eq!(granted.len(), 2, "{granted:?}");
    assert_ne!(granted[0]["session"], granted[1]["session"]);
    assert_eq!(granted[1]["state"], "Damping", "{granted:?}");
    assert_eq!(b["session"], granted[1]["session"], "{b}");
    assert!(
        granted[1]["wall_ms"].as_f64() > trips[0]["wall_ms"].as_f64(),
        "{granted:?} {trips:?}"
    );
    assert!(second.stderr().join("\n").contains(&format!(
        "session {:#010x} opened",
        b["session"].as_u64().unwrap()
    )));
    assert_eq!(e["watchdog_trips"], 1, "{e}");
    if e["fell"] != false {
        return Err(format!("fell after the restart: {e}"));
    }
    // It stood and walked again under the second PC.
    let last: serde_json::Value =
        serde_json::from_str(text.lines().last().ok_or("empty log")?).unwrap();
    assert_eq!(last["mode"], "walk");
    let x = b["estimated_position"][0].as_f64().unwrap();
    if x < 0.4 {
        return Err(format!("the second bridge trotted only {x} m: {b}"));
    }
    Ok(())
}

#[test]
fn a_restarted_pc_opens_a_new_session_and_trots_again() {
    with_attempts("the PC restart", restart_once);
}

/// Frames of the old session sent again after the restart (on the robot's
/// second port, while the second bridge trots on the first): Commands that
/// would fold every leg at full gain, a Disable and an Enable, all with
/// seqs newer than any the robot saw. None is applied: the robot counts
/// them as foreign and the second bridge trots on, never losing ENABLED.
fn replay_once() -> Result<(), String> {
    use quadcore::protocol::{encode, CommandMsg, JointCommand, Message, MAX_ENCODED_LEN};
    use std::io::Write;
    // The default watchdog: a longer one holds the last trot Command while
    // the robot falls out of its gait and leaves it in poses no stand-up undoes.
    let (emu, paths) = emulator_ports(2, &[]);
    let mut first = trotting_bridge(&paths[0], Duration::from_secs(3), &[])?;
    first.child.kill().expect("kill the first bridge");
    let _ = first.child.wait();
    let old = sessions_granted(&emu.stderr)[0]["session"]
        .as_u64()
        .expect("the first session") as u32;
    // The watchdog trips, the robot settles, the second PC starts.
    std::thread::sleep(Duration::from_secs(2));
    let mut second = bridge_on(
        &paths[0],
        &[
            "--vx",
            "0.3",
            "--stand",
            "1",
            "--duration",
            "4",
            "--max-missed",
            "40",
        ],
    );
    std::thread::sleep(Duration::from_millis(2500));
    let mut port = serialport::new(&paths[1], 2_000_000)
        .open_native()
        .expect("the robot's second port");
    let fold = CommandMsg {
        joints: [JointCommand {
            q: 2.5,
            dq: 0.0,
            tau_ff: 0.0,
            kp: 500.0,
            kd: 1.0,
        }; 12],
    };
    let mut buf = [0u8; MAX_ENCODED_LEN];
    let mut replayed = 0u64;
    for k in 0..300u16 {
        let msg = match k % 50 {
            10 => Message::Disable,
            20 => Message::Enable,
            _ => Message::Command(fold),
        };
        // Newer than both PCs' seqs (about 1 200 and 1 000 frames so far):
        // only the session keeps these from being applied.
        let n = encode(&msg, 5_000 + k, old, &mut buf).unwrap();
        port.write_all(&buf[..n]).expect("write the replay");
        replayed += 1;
        std::thread::sleep(Duration::from_millis(5));
    }
    drop(port);
    let code = second.wait(Duration::from_secs(60));
    let b = second.summary(Duration::from_secs(5));
    println!("second bridge: {b}");
    let e = finish_emulator(emu);
    println!("emulator: {e}");
    if code != 0 {
        return Err(format!("second bridge stopped: {:?}", second.stderr()));
    }
    assert_ne!(b["session"].as_u64(), Some(old as u64), "{b}");
    assert!(e["rx_foreign"].as_u64().unwrap() >= replayed, "{e}");
    assert_eq!(e["sessions_granted"], 2, "{e}");
    if e["fell"] != false {
        return Err(format!("fell: {e}"));
    }
    Ok(())
}

#[test]
fn an_old_sessions_frames_replayed_after_a_restart_are_not_applied() {
    with_attempts("the replay", replay_once);
}

/// Two PCs fighting: while the first bridge's session is live and fed, the
/// second (on the robot's second port) is refused every Hello, gives up
/// after the handshake limit with the reason, and sends nothing that could
/// disturb the first; the first trots on to the end of its run.
fn two_pcs_once() -> Result<(), String> {
    let (emu, paths) = emulator_ports(2, &STALL_TOLERANT_WATCHDOG);
    let mut first = bridge_on(
        &paths[0],
        &[
            "--vx",
            "0.3",
            "--stand",
            "1",
            "--duration",
            "5",
            "--max-missed",
            "40",
        ],
    );
    std::thread::sleep(Duration::from_secs(2));
    if first.child.try_wait().unwrap().is_some() {
        let _ = finish_emulator(emu);
        return Err(format!(
            "the first bridge stopped early: {:?}",
            first.stderr()
        ));
    }
    let mut second = bridge_on(&paths[1], &["--stand", "1", "--duration", "1"]);
    let b2 = expect_stop(&mut second, "another PC's session is live");
    assert_eq!(b2["stop"]["rule"], "session_refused", "{b2}");
    assert_eq!(b2["sent_on_exit"], "nothing", "{b2}");
    assert!(b2["session"].is_null(), "{b2}");
    let code = first.wait(Duration::from_secs(60));
    let b1 = first.summary(Duration::from_secs(5));
    println!("first bridge: {b1}");
    std::thread::sleep(disable_damping());
    let e = finish_emulator(emu);
    println!("emulator: {e}");
    if code != 0 {
        return Err(format!("the first bridge stopped: {:?}", first.stderr()));
    }
    assert_eq!(e["sessions_granted"], 1, "{e}");
    assert_eq!(b1["session"], e["session"], "{b1} {e}");
    // Hello every 100 ms for 1 s, each refused.
    let refused = e["hellos_refused"].as_u64().unwrap();
    assert!((8..=12).contains(&refused), "{e}");
    assert_eq!(e["rx_foreign"], 0, "{e}");
    assert_eq!(e["watchdog_trips"], 0, "{e}");
    assert_eq!(e["link_state"], "Disabled", "{e}");
    if e["fell"] != false {
        return Err(format!("fell: {e}"));
    }
    Ok(())
}

#[test]
fn a_second_pc_is_refused_while_the_first_ones_session_is_live() {
    with_attempts("two PCs", two_pcs_once);
}

/// The e-stop survives a PC restart: the first bridge e-stops the robot on
/// exit; the second gets a session but its Enable is refused (the e-stop is
/// latched) and it stops saying so; only a power cycle (a new emulator
/// process) lets a bridge enable the robot again.
#[test]
fn the_estop_survives_a_pc_restart_until_a_power_cycle() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (emu, path) = emulator(&STALL_TOLERANT_WATCHDOG);
    let mut first = bridge_on(
        &path,
        &[
            "--stand",
            "30",
            "--duration",
            "0",
            "--estop",
            "--max-missed",
            "40",
        ],
    );
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: a signal to the child this test started (its own PID).
    assert_eq!(
        unsafe { libc::kill(first.child.id() as i32, libc::SIGTERM) },
        0
    );
    assert_eq!(
        first.wait(Duration::from_secs(5)),
        0,
        "{:?}",
        first.stderr()
    );
    let b1 = first.summary(Duration::from_secs(5));
    assert_eq!(b1["sent_on_exit"], "EStop", "{b1}");
    let mut second = bridge_on(&path, &["--stand", "1", "--duration", "1"]);
    let b2 = expect_stop(&mut second, "its e-stop is latched");
    assert_eq!(b2["stop"]["rule"], "estop_latched", "{b2}");
    assert!(second
        .stderr()
        .join("\n")
        .contains("until it is power-cycled"));
    let e = finish_emulator(emu);
    println!("emulator: {e}");
    assert_eq!(e["link_state"], "EStopped", "{e}");
    assert_eq!(e["sessions_granted"], 2, "{e}");
    assert!(e["enables_refused_estop"].as_u64().unwrap() >= 1, "{e}");
    // Power cycle: a new robot process; a bridge enables and stands it.
    let (emu, path) = emulator(&STALL_TOLERANT_WATCHDOG);
    let mut third = bridge_on(
        &path,
        &["--stand", "1", "--duration", "0", "--max-missed", "40"],
    );
    assert_eq!(
        third.wait(Duration::from_secs(30)),
        0,
        "{:?}",
        third.stderr()
    );
    let e = finish_emulator(emu);
    assert_eq!(e["sessions_granted"], 1, "{e}");
    assert_eq!(e["enables_refused_estop"], 0, "{e}");
    assert_ne!(e["link_state"], "EStopped", "{e}");
}

/// A robot that speaks version 1 (here the test itself, on a pseudo-terminal
/// it owns, sending the version 1 Ping of the version 1 document every
/// 10 ms): the bridge does not hang or guess; it stops after the first-State
/// time saying which version the robot speaks.
#[test]
fn a_version_1_robot_is_named_as_such() {
    use serialport::{SerialPort, TTYPort};
    use std::io::Write;
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (mut master, slave) = TTYPort::pair().expect("a pseudo-terminal");
    let path = slave.name().expect("its path");
    let v1_ping = [
        0x04u8, 0x01, 0x05, 0x01, 0x09, 0x78, 0x56, 0x34, 0x12, 0x3B, 0x7B, 0xC5, 0xBE, 0x00,
    ];
    let mut bridge = bridge_on(&path, &["--stand", "1", "--duration", "0"]);
    let t0 = Instant::now();
    while bridge.child.try_wait().unwrap().is_none() && t0.elapsed() < Duration::from_secs(10) {
        let _ = master.write_all(&v1_ping);
        std::thread::sleep(Duration::from_millis(10));
    }
    let b = expect_stop(
        &mut bridge,
        "speaks protocol version 1; this bridge speaks version 2",
    );
    assert_eq!(b["stop"]["rule"], "version", "{b}");
    assert_eq!(b["sent_on_exit"], "nothing", "{b}");
    drop(slave);
}

// ---------------------------------------------------------------- safe state

/// The first `name` event of the emulator, waited for (bounded).
fn wait_event(emu: &Proc, name: &str, within: Duration) -> serde_json::Value {
    let t0 = Instant::now();
    loop {
        if let Some(e) = events(&emu.stderr).into_iter().find(|e| e["event"] == name) {
            return e;
        }
        assert!(
            t0.elapsed() < within,
            "no {name} event within {within:?}: {:?}",
            emu.stderr()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The first landing the emulator reports, waited for (bounded).
fn landing(emu: &Proc, within: Duration) -> serde_json::Value {
    wait_event(emu, "landing", within)["landing"].clone()
}

/// The bridge stands the robot (`robot`: default or a URDF) and is then
/// stopped by `how`: killed (the watchdog trips), SIGTERM (Disable) or
/// SIGTERM with --estop (EStop). In each the drives fall back to the safe
/// state, and the robot sinks onto its body: its base's vertical speed when
/// the body first touches the ground is at most 0.5 m/s (with the old
/// 1.0 N m s/rad it is 2.0 m/s for the default robot). The emulator's gain
/// is the landing rule's for the robot's mass and legs.
fn soft_landing(robot: &str, how: &str) -> serde_json::Value {
    let (emu, path) = emulator(&["--robot", robot]);
    let safe = wait_event(&emu, "safe_state", Duration::from_secs(5));
    let kd = quadcore::protocol::timing::landing_damping(
        safe["mass_kg"].as_f64().unwrap() as f32,
        safe["longest_segment_m"].as_f64().unwrap() as f32,
        quadcore::protocol::timing::MAX_LANDING_SPEED,
    )
    .unwrap();
    assert_eq!(safe["damping_kd"].as_f64().unwrap() as f32, kd, "{safe}");
    let mut args = vec![
        "--robot",
        robot,
        "--stand",
        "30",
        "--duration",
        "0",
        "--max-missed",
        "40",
    ];
    if how == "estop" {
        args.push("--estop");
    }
    let mut bridge = bridge_on(&path, &args);
    std::thread::sleep(Duration::from_secs(3));
    assert!(
        bridge.child.try_wait().unwrap().is_none(),
        "{:?}",
        bridge.stderr()
    );
    if how == "kill" {
        bridge.child.kill().expect("kill the bridge");
        let _ = bridge.child.wait();
    } else {
        // SAFETY: a signal to the child this test started (its own PID).
        assert_eq!(
            unsafe { libc::kill(bridge.child.id() as i32, libc::SIGTERM) },
            0
        );
        assert_eq!(
            bridge.wait(Duration::from_secs(5)),
            0,
            "{:?}",
            bridge.stderr()
        );
    }
    let l = landing(&emu, Duration::from_secs(15));
    let e = finish_emulator(emu);
    println!("{robot} ({how}, kd {kd:.2}): landing {l}");
    let cause = match how {
        "kill" => "watchdog",
        "term" => "disable",
        _ => "estop",
    };
    assert_eq!(l["cause"], cause, "{l}");
    let v = l["impact_speed"].as_f64().unwrap();
    assert!(
        v <= 0.5,
        "{robot} ({how}): the body hit the ground at {v:.2} m/s: {l}"
    );
    // Still in the safe state when it touched (not switched off mid-air).
    assert_ne!(l["link_state"], "Disabled", "{l}");
    assert_eq!(e["fell"], false, "{e}");
    l
}

#[test]
fn the_safe_state_lowers_the_default_robot_softly_after_a_trip_a_disable_and_an_estop() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    for how in ["kill", "term", "estop"] {
        soft_landing("default", how);
    }
}

#[test]
fn the_safe_state_lowers_anymal_c_and_go1_softly_after_a_watchdog_trip() {
    for urdf in [
        "anymal_c_simple_description/urdf/anymal.urdf",
        "go1_description/urdf/go1.urdf",
    ] {
        let path = erd::erd_robot(urdf).to_string_lossy().to_string();
        let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        soft_landing(&path, "kill");
    }
}

/// The old gain, given on purpose: the same trip drops the default robot
/// (the emulator's measurement sees a drop when there is one).
#[test]
fn the_old_damping_gain_drops_the_default_robot() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (emu, path) = emulator(&["--damping-kd", "1"]);
    let mut bridge = bridge_on(
        &path,
        &["--stand", "30", "--duration", "0", "--max-missed", "40"],
    );
    std::thread::sleep(Duration::from_secs(3));
    bridge.child.kill().expect("kill the bridge");
    let _ = bridge.child.wait();
    let l = landing(&emu, Duration::from_secs(10));
    let _ = finish_emulator(emu);
    println!("kd 1: landing {l}");
    assert!(l["impact_speed"].as_f64().unwrap() > 1.0, "{l}");
}

/// A bridge run's MCAP log holds every channel, the link's among them, on
/// the robot's clock: a tick's messages carry the time of the State it used,
/// so the time moves on exactly at the ticks that got a fresh State. Whatever
/// the run's outcome, the file is complete (the writer finishes it).
#[test]
fn a_bridge_mcap_log_reads_back_on_the_robots_clock() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = mcap_read::scratch("bridge");
    let path = dir.join("bridge.mcap");
    let p = path.to_str().expect("utf-8 path");
    let (emu, pty) = emulator(&STALL_TOLERANT_WATCHDOG);
    let mut extra = vec![
        "--vx",
        "0.3",
        "--stand",
        "1.5",
        "--duration",
        "1",
        "--log",
        p,
    ];
    extra.extend(["--max-missed", "40"]);
    if cfg!(feature = "live") {
        // The live view on the side: the bridge starts it before its loop.
        extra.extend(["--foxglove", "127.0.0.1:0"]);
    }
    let mut bridge = bridge_on(&pty, &extra);
    let _code = bridge.wait(Duration::from_secs(60));
    let b = bridge.summary(Duration::from_secs(5));
    println!("bridge: {b}");
    let _ = finish_emulator(emu);
    if cfg!(feature = "live") {
        let err = bridge.stderr().join("\n");
        assert!(
            err.contains("bridge: Foxglove live view on ws://127.0.0.1:"),
            "{err}"
        );
    }
    let ticks = b["ticks"].as_u64().expect("ticks");
    assert!(ticks > 200, "{b}");
    let dropped = b["log"]["dropped"].as_u64().expect("log.dropped");
    let bytes = std::fs::read(&path).expect("the log");
    let topics = mcap_read::read_mcap(&bytes);
    let mut want: Vec<&str> = mcap_read::CHANNELS.to_vec();
    want.push("/link");
    want.sort();
    assert_eq!(topics.keys().map(String::as_str).collect::<Vec<_>>(), want);
    let link = &topics["/link"];
    let logged = link.len() as u64;
    assert!(
        logged <= ticks && logged + dropped >= ticks,
        "{logged} of {ticks}, {dropped} dropped"
    );
    let times = mcap_read::check_common(&topics, logged as usize);
    let mut fresh = 0;
    for k in 1..link.len() {
        let (t0, t1) = (times[k - 1], times[k]);
        let l = &link[k].2;
        assert!(l["tick"].as_u64() > link[k - 1].2["tick"].as_u64());
        if l["tick"].as_u64() == link[k - 1].2["tick"].as_u64().map(|t| t + 1) {
            if l["fresh_state"] == true {
                assert!(
                    t1 > t0,
                    "tick {}: a fresh State moves the robot's clock on",
                    l["tick"]
                );
                fresh += 1;
            } else {
                assert_eq!(t1, t0, "tick {}: no fresh State, the same time", l["tick"]);
            }
        }
        // Published on the host's clock, which never stops.
        assert!(link[k].1 > link[k - 1].1);
        assert!(l["late_us"].as_u64().is_some() && l["frames_ok"].as_u64().is_some());
    }
    assert!(fresh > logged / 2, "{fresh} fresh States in {logged} ticks");
    // The estimator is the bridge's source of the base state.
    assert_eq!(topics["/estimator"][0].2["source"], "estimator");
    assert_eq!(
        topics["/contact_forces"][0].2["feet"][0]["measured"],
        serde_json::Value::Null
    );
    let _ = std::fs::remove_dir_all(&dir);
}
