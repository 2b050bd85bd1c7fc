//! `quadctl` as a user runs it: real process, real stdin and stdout.

use std::io::{BufRead, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[path = "support/bridge_runs.rs"]
mod bridge_runs;

fn quadctl(args: &[&str], stdin: &str) -> (i32, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_quadctl"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("quadctl starts");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(stdin.as_bytes())
        .expect("write stdin");
    let out = child.wait_with_output().expect("quadctl ends");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `quadctl` with no stdin, failed when it runs longer than `limit` (a flag
/// that is not refused may start an endless run).
fn quadctl_within(args: &[&str], limit: Duration) -> (i32, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_quadctl"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("quadctl starts");
    let t0 = Instant::now();
    while child.try_wait().expect("try_wait").is_none() {
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("quadctl {args:?} still ran after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = child.wait_with_output().expect("quadctl ends");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

const SUBCOMMANDS: [&str; 8] = [
    "inspect", "dynamics", "plan", "sim", "agree", "search", "emulate", "bridge",
];

fn neutral_line() -> String {
    let mut q = vec![0.0; 19];
    q[3] = 1.0;
    serde_json::json!({"q": q, "u": vec![0.0; 18]}).to_string()
}

#[test]
fn inspect_default_reports_the_embedded_robot() {
    let (code, out, err) = quadctl(&["inspect", "default", "--json"], "");
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    let mass = v["total_mass"].as_f64().expect("mass");
    assert!((45.0..55.0).contains(&mass), "{mass}");
    let legs = v["legs"].as_array().expect("legs");
    let ids: Vec<&str> = legs
        .iter()
        .map(|l| l["leg"].as_str().unwrap_or(""))
        .collect();
    assert_eq!(ids, ["LF", "RF", "LH", "RH"]);
    assert_eq!(v["joint_names"][1], "LF_HFE");
    assert_eq!(legs[0]["foot"]["radius"], 0.03);
    let h = v["standing_height"].as_f64().expect("height");
    assert!((0.45..0.65).contains(&h), "{h}");
}

#[test]
fn inspect_text_names_legs_and_limits() {
    let (code, out, _) = quadctl(&["inspect", "default"], "");
    assert_eq!(code, 0);
    assert!(
        out.contains("leg RH") && out.contains("RH_KFE") && out.contains("80.0 N m"),
        "{out}"
    );
}

#[test]
fn dynamics_at_rest_holds_the_weight() {
    let (code, out, err) = quadctl(&["dynamics", "default"], &format!("{}\n", neutral_line()));
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("JSON line");
    let h: Vec<f64> = serde_json::from_value(v["h"].clone()).expect("h");
    let (_, info, _) = quadctl(&["inspect", "default", "--json"], "");
    let mass = serde_json::from_str::<serde_json::Value>(&info).expect("json")["total_mass"]
        .as_f64()
        .expect("mass");
    assert!((h[2] - mass * 9.81).abs() < 1e-9, "{}", h[2]);
    assert_eq!(v["M"].as_array().map(|m| m.len()), Some(18));
    assert_eq!(v["feet"].as_array().map(|f| f.len()), Some(4));
}

#[test]
fn dynamics_reports_bad_lines_and_goes_on() {
    let input = [
        r#"{"q": [NaN], "u": []}"#.to_string(),
        r#"{"q": [1, 2, 3], "u": []}"#.to_string(),
        serde_json::json!({"q": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0,0,0,0,0,0,0,0,0,0,0,0], "u": vec![0.0; 18]}).to_string(),
        r#"{"q": [0,0,0,1,0,0,0,0,0,0,0,0,0,0,0,0,0,0,1e999], "u": []}"#.to_string(),
        neutral_line(),
    ]
    .join("\n");
    let (code, out, err) = quadctl(&["dynamics", "default"], &input);
    assert_ne!(code, 0, "bad lines must make the exit status non-zero");
    assert!(err.contains("4 line(s)"), "{err}");
    let lines: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).expect("every output line is JSON"))
        .collect();
    assert_eq!(lines.len(), 5);
    let e0 = lines[0]["error"].as_str().expect("error");
    assert!(e0.starts_with("line 1: bad JSON"), "{e0}");
    assert!(lines[1]["error"]
        .as_str()
        .expect("e")
        .contains("q has 3 numbers"));
    assert!(lines[2]["error"]
        .as_str()
        .expect("e")
        .contains("quaternion"));
    assert!(lines[3]["error"].as_str().is_some());
    assert!(
        lines[4].get("M").is_some(),
        "a good line after bad ones is still evaluated"
    );
}

#[test]
fn a_broken_urdf_file_gets_a_clear_error() {
    let dir = std::env::temp_dir().join(format!("quadctl-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp dir");
    let path = dir.join("broken.urdf");
    std::fs::write(&path, "<robot name=\"x\"><link name=\"base\"></robot>").expect("write");
    let (code, _, err) = quadctl(&["inspect", path.to_str().expect("utf8")], "");
    assert_ne!(code, 0);
    assert!(
        err.contains("broken.urdf") && err.contains("could not be parsed"),
        "{err}"
    );
    let (code, _, err) = quadctl(&["inspect", "/nonexistent/robot.urdf"], "");
    assert_ne!(code, 0);
    assert!(err.contains("cannot read robot file"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn plan_prints_segments_splines_and_footholds() {
    let (code, out, err) = quadctl(&["plan", "--gait", "pronk", "--vx", "0.5", "--json"], "");
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    let segs = v["segments"].as_array().expect("segments");
    assert!(segs
        .iter()
        .any(|s| s["flight"] == true && s["ballistic"] == true && s.get("spline").is_none()));
    let stance = segs
        .iter()
        .find(|s| s["flight"] == false)
        .expect("a stance segment");
    assert_eq!(stance["spline"]["x"].as_array().map(|c| c.len()), Some(6));
    // Polygon vertices counter-clockwise: positive shoelace area.
    let poly: Vec<(f64, f64)> = stance["polygon"]
        .as_array()
        .expect("polygon")
        .iter()
        .map(|p| (p[0].as_f64().unwrap_or(0.0), p[1].as_f64().unwrap_or(0.0)))
        .collect();
    let area: f64 = (0..poly.len())
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            a.0 * b.1 - b.0 * a.1
        })
        .sum();
    assert!(area > 0.0, "{poly:?}");
    assert_eq!(v["footholds"].as_array().map(|f| f.len()), Some(4));
    assert!(v["sqp_iterations"].as_u64().unwrap_or(0) >= 1);
}

/// The verdict comes first: a trot at 0.5 m/s is feasible (exit 0); the
/// bound's point-mass plan (`--point-mass`) leaves its support (exit 3, the
/// reason in JSON and in words, the plan still printed), while the default
/// loop's body plan carries that moment by turning the body and says so.
#[test]
fn plan_says_its_verdict_first() {
    let (code, out, err) = quadctl(&["plan", "--gait", "trot", "--vx", "0.5", "--json"], "");
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    assert_eq!(v["verdict"]["feasible"], true, "{}", v["verdict"]);
    assert_eq!(v["verdict"]["reasons"].as_array().map(|r| r.len()), Some(0));
    let (_, text, _) = quadctl(&["plan", "--gait", "bound", "--vx", "0.5"], "");
    assert!(
        text.contains("the body plan carries the moment by turning the body"),
        "{text}"
    );
    assert!(!text.starts_with("infeasible (support"), "{text}");
    let (code, out, err) = quadctl(
        &[
            "plan",
            "--gait",
            "bound",
            "--vx",
            "0.5",
            "--point-mass",
            "--json",
        ],
        "",
    );
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("infeasible"), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    assert_eq!(v["verdict"]["feasible"], false);
    let reasons = v["verdict"]["reasons"].as_array().expect("reasons");
    let support = reasons
        .iter()
        .find(|r| r["kind"] == "support")
        .expect("a support reason");
    assert_eq!(support["unit"], "m");
    assert!(support["amount"].as_f64().unwrap_or(0.0) > 0.2, "{support}");
    let phase = support["phase"].as_f64().expect("phase");
    assert!((0.0..1.0).contains(&phase), "{support}");
    assert!(v["segments"].as_array().is_some_and(|s| !s.is_empty()));
    let (code, text, _) = quadctl(
        &["plan", "--gait", "bound", "--vx", "0.5", "--point-mass"],
        "",
    );
    assert_eq!(code, 3);
    let first = text.lines().next().unwrap_or("");
    assert!(first.starts_with("infeasible (support"), "{text}");
    assert!(text.contains("ZMP outside the support by 0."), "{text}");
}

#[test]
fn plan_refuses_a_bad_gait_clearly() {
    let dir = std::env::temp_dir().join(format!("quadctl-gait-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp dir");
    let path = dir.join("bad.json");
    std::fs::write(
        &path,
        r#"{"format": "quadcore-gait", "version": 1, "name": "x", "cycle_s": 0.0, "legs": {}}"#,
    )
    .expect("write");
    let (code, _, err) = quadctl(&["plan", "--gait", path.to_str().expect("utf8")], "");
    assert_ne!(code, 0);
    assert!(err.contains("bad.json"), "{err}");
    let (code, _, err) = quadctl(&["plan", "--gait", "moonwalk"], "");
    assert_ne!(code, 0);
    assert!(err.contains("trot"), "the error lists the presets: {err}");
    let (code, _, err) = quadctl(&["plan", "--vx", "NaN"], "");
    assert_ne!(code, 0);
    assert!(err.contains("finite"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn agree_refuses_bad_flags_clearly() {
    let (code, _, err) = quadctl(&["agree", "--cases", "0"], "");
    assert_ne!(code, 0);
    assert!(err.contains("--cases"), "{err}");
    let (code, _, err) = quadctl(&["agree", "--cases", "many"], "");
    assert_ne!(code, 0);
    assert!(err.contains("many"), "{err}");
    let (code, _, err) = quadctl(&["agree", "--robots", "default,robodog"], "");
    assert_ne!(code, 0);
    assert!(
        err.contains("robodog") && err.contains("go1"),
        "names the robot and the known ones: {err}"
    );
    let (code, _, err) = quadctl(
        &["agree", "--robots", "go1", "--erd", "/nonexistent/robots"],
        "",
    );
    assert_ne!(code, 0);
    assert!(err.contains("make setup-python"), "{err}");
    let (code, _, err) = quadctl(&["agree", "--threads", "0"], "");
    assert_ne!(code, 0);
    assert!(err.contains("--threads"), "{err}");
    let (code, _, err) = quadctl(&["agree", "--walk"], "");
    assert_ne!(code, 0);
    assert!(err.contains("--walk"), "{err}");
}

/// Two cases on one thread and on two: the same lines, the same JSON (the
/// trials are deterministic), and a summary whose figures add up.
#[test]
fn agree_results_do_not_depend_on_the_threads() {
    let dir = std::env::temp_dir().join(format!("quadctl-agree-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp dir");
    let mut runs = Vec::new();
    for threads in ["1", "2"] {
        let path = dir.join(format!("agree-{threads}.jsonl"));
        let (code, out, err) = quadctl(
            &[
                "agree",
                "--cases",
                "2",
                "--seed",
                "3",
                "--robots",
                "default",
                "--threads",
                threads,
                "--jsonl",
                path.to_str().expect("utf8"),
            ],
            "",
        );
        assert_eq!(code, 0, "{err}");
        let jsonl = std::fs::read_to_string(&path).expect("the JSON lines");
        let lines: Vec<serde_json::Value> = jsonl
            .lines()
            .map(|l| serde_json::from_str(l).expect("JSON"))
            .collect();
        assert_eq!(lines.len(), 2, "{jsonl}");
        for (i, v) in lines.iter().enumerate() {
            assert_eq!(v["case"]["index"], i);
            assert!(v["said_feasible"].is_boolean() && v["outcome"]["walks"].is_boolean());
            assert_eq!(
                v["agree"].as_bool(),
                Some(v["said_feasible"] == v["outcome"]["walks"])
            );
        }
        assert!(out.contains("verdict agreed with the loop:"), "{out}");
        assert!(out.contains("wall time:"), "{out}");
        let without_wall: Vec<&str> = out.lines().filter(|l| !l.contains("wall time")).collect();
        runs.push((without_wall.join("\n"), jsonl));
    }
    assert_eq!(runs[0], runs[1]);
    std::fs::remove_dir_all(&dir).ok();
}

/// `--help` and `-h`, anywhere on the line, print the subcommand's own usage
/// and exit 0 without running it; every flag of its synopsis is explained.
#[test]
fn every_subcommand_answers_help_with_its_own_usage() {
    let (code, overview, err) = quadctl(&["--help"], "");
    assert_eq!(code, 0, "{err}");
    for name in SUBCOMMANDS {
        assert!(overview.contains(&format!("quadctl {name} ")), "{overview}");
        let (code, help, err) = quadctl(&[name, "--help"], "");
        assert_eq!(code, 0, "{name}: {err}");
        assert!(err.is_empty(), "{name}: {err}");
        assert!(help.starts_with(&format!("quadctl {name}: ")), "{help}");
        for section in ["USAGE:", "EXIT STATUS:"] {
            assert!(
                help.contains(section),
                "{name} --help lacks {section}:\n{help}"
            );
        }
        let (code, short, _) = quadctl(&[name, "-h"], "");
        assert_eq!((code, &short), (0, &help), "{name} -h");
        let (code, again, _) = quadctl(&["help", name], "");
        assert_eq!((code, &again), (0, &help), "quadctl help {name}");
        // Every `--flag` of the synopsis has a line of its own below it.
        let usage = &help[help.find("USAGE:").unwrap_or(0)..];
        let (synopsis, rest) = usage.split_once("\n\n").unwrap_or((usage, ""));
        let flags: Vec<&str> = synopsis
            .split(|c: char| c.is_whitespace() || "[]()|".contains(c))
            .filter(|w| w.starts_with("--"))
            .collect();
        assert!(
            name == "dynamics" || !flags.is_empty(),
            "{name}: {synopsis}"
        );
        for flag in flags {
            assert!(
                rest.lines()
                    .any(|l| l.trim_start().starts_with(&format!("{flag} "))
                        || l.trim_start() == flag),
                "{name} --help does not explain {flag}:\n{help}"
            );
        }
    }
    // Not a run: a sim of an hour, an emulator that would open a pty.
    let (code, help, _) = quadctl_within(
        &["sim", "--duration", "3600", "--help"],
        Duration::from_secs(10),
    );
    assert_eq!(code, 0);
    assert!(
        help.contains("--stand S") && help.contains("[0, 3600] s"),
        "{help}"
    );
    let (code, help, _) = quadctl_within(&["emulate", "--pty", "-h"], Duration::from_secs(10));
    assert_eq!(code, 0);
    assert!(!help.contains("PTY /"), "{help}");
    let (code, _, err) = quadctl(&["help", "fly"], "");
    assert_ne!(code, 0);
    assert!(err.contains("unknown command 'fly'"), "{err}");
}

/// Each refused value: a non-zero exit (at once, no run), and an error that
/// names the flag and its range.
#[test]
fn out_of_range_flags_are_refused_naming_the_flag_and_its_range() {
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["sim", "--stand", "1e9"],
            &["--stand", "[0, 3600] s", "1000000000"],
        ),
        (&["sim", "--stand", "-1"], &["--stand", "[0, 3600] s"]),
        (
            &["sim", "--duration", "-0.5"],
            &["--duration", "[0, 3600] s"],
        ),
        (
            &["sim", "--stand", "0", "--duration", "0"],
            &["--stand", "--duration", "nothing"],
        ),
        (&["sim", "--rate", "10"], &["--rate", "[50, 2000] Hz"]),
        (
            &["sim", "--rate", "inf"],
            &["--rate", "finite", "[50, 2000] Hz"],
        ),
        (
            &["sim", "--vx", "NaN"],
            &["--vx", "finite", "[-1.5, 1.5] m/s"],
        ),
        (&["sim", "--vy", "2"], &["--vy", "[-0.5, 0.5] m/s"]),
        (&["sim", "--wz", "-1e9"], &["--wz", "[-1, 1] rad/s"]),
        (
            &["sim", "--push", "1:0,1e6,0:0.1"],
            &["--push", "FY", "[-5000, 5000] N"],
        ),
        (
            &["sim", "--push", "1:0,100,0:0"],
            &["--push", "DT", "(0, 10] s"],
        ),
        (
            &["sim", "--push", "20:0,100,0:0.1"],
            &["--push", "T", "[-1, 10] s"],
        ),
        (&["plan", "--wz", "4"], &["--wz", "[-1, 1] rad/s"]),
        (&["search", "--budget", "0"], &["--budget", "[1, 1000000]"]),
        (
            &["search", "--population", "1"],
            &["--population", "[2, 4096]"],
        ),
        (&["search", "--phase", "0.7"], &["--phase", "(0, 0.5]"]),
        (&["search", "--cycle", "0.8"], &["--cycle", "LO,HI"]),
        (&["search", "--cycle", "0.9,0.4"], &["cycle bounds", "0.9"]),
        (&["search", "--duty", "0.01,0.5"], &["duty bounds", "0.05"]),
        (&["search", "--vx", "3"], &["--vx", "[-1.5, 1.5] m/s"]),
        (
            &["bridge", "--port", "/nonexistent", "--stand", "-1"],
            &["--stand", "[0, 3600] s"],
        ),
        (
            &["bridge", "--port", "/nonexistent", "--duration", "1e9"],
            &["--duration", "[0, 3600] s"],
        ),
        (
            &["bridge", "--port", "/nonexistent", "--rate", "1e9"],
            &["--rate", "[50, 2000] Hz"],
        ),
        (
            &["bridge", "--port", "/nonexistent", "--baud", "1e20"],
            &["--baud", "whole number", "[1200, 12000000]"],
        ),
        (
            &["bridge", "--port", "/nonexistent", "--max-missed", "0"],
            &["--max-missed", "[1, 1000] ticks"],
        ),
        (
            &["bridge", "--port", "/nonexistent", "--max-error-rate", "2"],
            &["--max-error-rate", "[0, 1]"],
        ),
        (
            &["bridge", "--port", "/nonexistent", "--max-tilt", "0"],
            &["--max-tilt", "(0, 1.5] rad"],
        ),
        (
            &["bridge", "--port", "/nonexistent", "--min-height", "-1"],
            &["--min-height", "[0, 5] m"],
        ),
        (
            &["bridge", "--port", "/nonexistent", "--joint-margin", "5"],
            &["--joint-margin", "[0, 1] rad"],
        ),
        (
            &["emulate", "--pty", "--corrupt", "1.5"],
            &["--corrupt", "[0, 1]"],
        ),
        (
            &["emulate", "--pty", "--watchdog-ms", "0"],
            &["--watchdog-ms", "(0, 10000] ms"],
        ),
        (
            &["emulate", "--pty", "--duration", "-1"],
            &["--duration", "[0, 3600] s"],
        ),
        (
            &["emulate", "--pty", "--baud", "-9600"],
            &["--baud", "[1200, 12000000]"],
        ),
        (&["agree", "--threads", "1000"], &["--threads", "[1, 256]"]),
    ];
    for (args, wanted) in cases {
        let (code, out, err) = quadctl_within(args, Duration::from_secs(10));
        assert_eq!(code, 1, "{args:?}: {out}{err}");
        assert!(out.is_empty(), "{args:?} ran: {out}");
        assert!(
            err.starts_with(&format!("quadctl: {}: ", args[0])),
            "{args:?}: {err}"
        );
        for w in *wanted {
            assert!(err.contains(w), "{args:?}: the error lacks '{w}': {err}");
        }
    }
}

/// The RFC 4648 base64url of `bytes`, as the page writes a share link's gait.
fn base64url(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
    let mut s = String::new();
    for chunk in bytes.chunks(3) {
        let v = chunk
            .iter()
            .enumerate()
            .fold(0u32, |v, (k, &b)| v | u32::from(b) << (16 - 8 * k));
        for k in 0..=chunk.len() {
            s.push(A[(v >> (18 - 6 * k) & 63) as usize] as char);
        }
    }
    s
}

/// `plan`, `sim` and `bridge` hold the velocity command to one rule: the
/// same value is refused by all three with the same words, from a flag or
/// from a share link.
#[test]
fn plan_sim_and_bridge_share_the_command_limit() {
    let mut messages = Vec::new();
    for cmd in ["plan", "sim", "bridge"] {
        let mut args = vec![cmd, "--vx", "1e9"];
        if cmd == "bridge" {
            args.extend(["--port", "/nonexistent"]);
        }
        let (code, _, err) = quadctl_within(&args, Duration::from_secs(10));
        assert_eq!(code, 1, "{cmd}: {err}");
        let prefix = format!("quadctl: {cmd}: ");
        let rest = err.strip_prefix(&prefix).unwrap_or_else(|| panic!("{err}"));
        assert!(
            rest.contains("--vx") && rest.contains("[-1.5, 1.5] m/s"),
            "{err}"
        );
        messages.push(rest.to_string());
        // Inside the limit it is not refused.
        let ok = ["plan", "--vx", "1.5", "--json"];
        if cmd == "plan" {
            let (code, _, err) = quadctl(&ok, "");
            assert!(code == 0 || code == 3, "{err}");
        }
    }
    assert!(messages.windows(2).all(|m| m[0] == m[1]), "{messages:?}");
    let (_, plan, _) = quadctl(&["plan", "--json"], "");
    let gait = serde_json::from_str::<serde_json::Value>(&plan).expect("JSON")["gait_definition"]
        .to_string();
    let link = format!(
        "http://host/index.html?gait={}&vx=9",
        base64url(gait.as_bytes())
    );
    let (code, _, err) = quadctl_within(&["sim", "--link", &link], Duration::from_secs(10));
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("--vx") && err.contains("not 9"), "{err}");
}

/// A state whose numbers overflow a result is refused on its own line (JSON
/// has no infinity: it would be written `null`), the next lines still answered.
#[test]
fn dynamics_refuses_a_line_whose_results_are_not_finite() {
    let mut q = vec![0.0; 19];
    q[3] = 1.0;
    let mut u = vec![0.0; 18];
    u[6] = 1e200;
    let overflow = serde_json::json!({"q": q, "u": u}).to_string();
    let input = [neutral_line(), overflow, neutral_line()].join("\n");
    let (code, out, err) = quadctl(&["dynamics", "default"], &input);
    assert_ne!(code, 0, "{out}");
    assert!(!out.contains("null"), "a hole in the answers: {out}");
    let lines: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON"))
        .collect();
    assert_eq!(lines.len(), 3);
    assert!(lines[0].get("M").is_some() && lines[2].get("M").is_some());
    let e = lines[1]["error"].as_str().expect("line 2 is refused");
    assert!(e.starts_with("line 2: ") && e.contains("not finite"), "{e}");
    assert!(
        err.contains("1 line(s)") && err.contains("line 2: "),
        "{err}"
    );
}

/// A run that falls says which rule, the value against its bound and when,
/// on stderr and in the summary, and ends there; one that stands says nothing.
#[test]
fn a_sim_that_falls_says_which_rule_and_when() {
    let (code, out, err) = quadctl_within(
        &["sim", "--stand", "0.2", "--duration", "0.5"],
        Duration::from_secs(60),
    );
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    assert!(
        v["stop"].is_null() && v["errors"] == serde_json::json!([]),
        "{v}"
    );
    assert_eq!(v["fell"], false);
    // The rule is the robot's: half its standing base height.
    let (_, info, _) = quadctl_within(&["inspect", "default", "--json"], Duration::from_secs(60));
    let info: serde_json::Value = serde_json::from_str(&info).expect("JSON");
    let standing = info["standing_height"].as_f64().expect("standing_height");
    let bound = v["fall_rule"]["min_base_height"]
        .as_f64()
        .expect("fall rule");
    assert!(
        (bound - 0.5 * standing).abs() < 1e-9,
        "{bound} vs {standing}"
    );
    // Each falls within a second of its push, each by its own rule: rolled
    // over by 300 N s sideways, pressed to the ground by 2500 N s.
    for (args, rule) in [
        (["--gait", "trot", "--push", "0.5:0,3000,0:0.1"], "tilt"),
        (
            ["--gait", "trot", "--push", "0.5:0,0,-5000:0.5"],
            "base_height",
        ),
    ] {
        let mut all = vec!["sim", "--stand", "0.2", "--duration", "3"];
        all.extend(args);
        let (code, out, err) = quadctl_within(&all, Duration::from_secs(120));
        assert_eq!(code, 1, "{all:?}: {err}");
        let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
        let stop = &v["stop"];
        assert_eq!(stop["rule"], rule, "{all:?}: {v}");
        let (value, bound) = (
            stop["value"].as_f64().expect("value"),
            stop["bound"].as_f64().expect("bound"),
        );
        match rule {
            "tilt" => assert!(value > bound && (bound - 0.8).abs() < 1e-6, "{stop}"),
            _ => assert!(value < bound && bound > 0.1, "{stop}"),
        }
        let time = stop["time"].as_f64().expect("time");
        assert!((0.2..3.2).contains(&time), "{stop}");
        let simulated = v["simulated_s"].as_f64().expect("simulated_s");
        assert!(
            simulated - time < 0.01,
            "the run went on after the fall: {v}"
        );
        assert_eq!(v["fell"], true);
        let message = stop["message"].as_str().expect("message");
        assert_eq!(v["errors"], serde_json::json!([message]));
        assert!(message.contains(&format!("at {time:.3} s")), "{message}");
        assert!(message.contains(&format!("{value:.4}")), "{message}");
        assert!(
            err.contains(message) && !err.contains("see the summary"),
            "{err}"
        );
        let words = if rule == "tilt" {
            "base tilt"
        } else {
            "base height"
        };
        assert!(message.contains(words), "{message}");
    }
}

/// The bridge's fall rule too: its summary's `stop` names the rule, the
/// estimated height against `--min-height`, and when.
#[test]
fn a_bridge_stop_says_which_rule_and_when() {
    let mut emulator = Command::new(env!("CARGO_BIN_EXE_quadctl"))
        .args(["emulate", "--pty"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("the emulator starts");
    let mut first = String::new();
    std::io::BufReader::new(emulator.stdout.take().expect("stdout"))
        .read_line(&mut first)
        .expect("the emulator's first line");
    let pty = first
        .trim()
        .strip_prefix("PTY ")
        .unwrap_or_else(|| panic!("{first}"))
        .to_string();
    let mut args = vec!["bridge", "--port", &pty];
    args.extend(bridge_runs::BELOW_THE_HEIGHT_BOUND);
    let result = quadctl_within(&args, Duration::from_secs(30));
    // Closing its stdin ends the emulator.
    drop(emulator.stdin.take());
    let _ = emulator.wait();
    let (code, out, err) = result;
    assert_eq!(code, 1, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("JSON");
    let stop = &v["stop"];
    assert_eq!(stop["rule"], "base_height", "{v}");
    assert_eq!(stop["bound"], 0.65, "{v}");
    assert!(stop["value"].as_f64().expect("value") < 0.65, "{v}");
    let time = stop["time"].as_f64().expect("time");
    assert!((0.0..5.0).contains(&time), "{v}");
    assert_eq!(v["exit"], stop["message"]);
    assert!(
        err.contains(&format!("at {time:.3} s: the estimated base height")),
        "{err}"
    );
}

/// The ids of the ranking `quadctl search` prints, in order.
fn ranking_ids(stdout: &str) -> Vec<String> {
    stdout
        .lines()
        .skip_while(|l| !l.starts_with("ranking"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

/// A search stopped by Ctrl-C keeps what finished; the same command resumes
/// it without simulating those again, and ends with the ranking of a search
/// that was never stopped. Another search's command refuses the file.
#[test]
fn a_search_stopped_by_a_signal_resumes_to_the_same_ranking() {
    let dir = std::env::temp_dir().join(format!("quadctl-search-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let out = dir.join("results.jsonl");
    let out_s = out.to_str().expect("utf-8 path");
    let _ = std::fs::remove_file(&out);
    let base = [
        "search",
        "--vx",
        "0.5",
        "--budget",
        "6",
        "--population",
        "3",
        "--quick",
        "--probes",
        "0",
        "--threads",
        "1",
        "--seed",
        "3",
    ];
    let with_out = |extra: &[&'static str]| {
        let mut v: Vec<&str> = base.to_vec();
        v.extend_from_slice(extra);
        v.extend_from_slice(&["--out", out_s]);
        v
    };
    let mut child = Command::new(env!("CARGO_BIN_EXE_quadctl"))
        .args(with_out(&[]))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("quadctl starts");
    // Not a terminal: one progress line per variant on stderr.
    let mut err = std::io::BufReader::new(child.stderr.take().expect("stderr"));
    let mut line = String::new();
    while err.read_line(&mut line).expect("stderr") > 0 && !line.contains("variants") {
        line.clear();
    }
    assert!(line.contains("1/6 variants"), "{line}");
    let rc = unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    assert_eq!(rc, 0);
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).expect("stderr");
    let stopped = child.wait_with_output().expect("quadctl ends");
    let stdout = String::from_utf8_lossy(&stopped.stdout);
    assert_eq!(stopped.status.code(), Some(0), "{stdout}{rest}");
    assert!(stdout.contains("stopped: "), "{stdout}");
    let kept = std::fs::read_to_string(&out)
        .expect("results")
        .lines()
        .count()
        - 1;
    assert!((1..6).contains(&kept), "{kept} results kept");

    let (code, resumed, err) = quadctl_within(&with_out(&[]), Duration::from_secs(300));
    assert_eq!(code, 0, "{err}");
    assert!(err.contains(&format!("{kept} variants done")), "{err}");
    assert!(
        resumed.contains(&format!("{} variants simulated", 6 - kept)),
        "{resumed}"
    );
    let text = std::fs::read_to_string(&out).expect("results");
    let mut ids: Vec<u64> = text
        .lines()
        .skip(1)
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).expect("a JSON line")["id"]
                .as_u64()
                .expect("id")
        })
        .collect();
    ids.sort();
    assert_eq!(ids, (0..6).collect::<Vec<_>>(), "every variant once");

    let (code, whole, err) = quadctl_within(&base, Duration::from_secs(300));
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        ranking_ids(&resumed),
        ranking_ids(&whole),
        "{resumed}\n{whole}"
    );
    assert_eq!(ranking_ids(&whole).len(), 6);

    // The same file for another command is refused, and left as it was.
    let mut other: Vec<&str> = with_out(&[]);
    other[2] = "0.4";
    let (code, _, err) = quadctl_within(&other, Duration::from_secs(60));
    assert_eq!(code, 1);
    assert!(err.contains("another search"), "{err}");
    assert_eq!(std::fs::read_to_string(&out).expect("results"), text);
    let _ = std::fs::remove_dir_all(&dir);
}
