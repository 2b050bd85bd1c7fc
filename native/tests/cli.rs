//! `quadctl` as a user runs it: real process, real stdin and stdout.

use std::io::Write;
use std::process::{Command, Stdio};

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
/// bound's point-mass plan leaves its support (exit 3, the reason in JSON and
/// in words, the plan still printed).
#[test]
fn plan_says_its_verdict_first() {
    let (code, out, err) = quadctl(&["plan", "--gait", "trot", "--vx", "0.5", "--json"], "");
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    assert_eq!(v["verdict"]["feasible"], true, "{}", v["verdict"]);
    assert_eq!(v["verdict"]["reasons"].as_array().map(|r| r.len()), Some(0));
    let (code, out, err) = quadctl(&["plan", "--gait", "bound", "--vx", "0.5", "--json"], "");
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
    let (code, text, _) = quadctl(&["plan", "--gait", "bound", "--vx", "0.5"], "");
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
