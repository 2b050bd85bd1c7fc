//! The page's API as the browser runs it: the designer (the closed loop the
//! `GaitDesigner` class wraps, without the GPU) compiled to wasm32, in node and
//! in headless Chromium. `make test` checks how many of these ran.
#![cfg(target_arch = "wasm32")]

use quadcore::gait::{Gait, GaitPreset};
use wasm_bindgen_test::wasm_bindgen_test;
use web::designer::Designer;

fn now_ms() -> f64 {
    js_sys::Date::now()
}

#[wasm_bindgen_test]
fn a_bad_gait_is_refused_and_the_gait_stays() {
    let mut d = Designer::with_default_robot(Gait::preset(GaitPreset::Trot)).expect("designer");
    let before = d.gait().to_json();
    assert!(d.set_gait_json("{\"format\": \"quadcore-gait\"").is_err());
    let mut bad = Gait::preset(GaitPreset::Trot);
    bad.legs[0].liftoff = bad.legs[0].touchdown;
    assert!(d.set_gait(bad).is_err());
    assert_eq!(d.gait().to_json(), before);
}

#[wasm_bindgen_test]
fn presets_and_the_gait_file_round_trip() {
    let mut d = Designer::with_default_robot(Gait::preset(GaitPreset::Trot)).expect("designer");
    for preset in GaitPreset::ALL {
        d.set_preset(preset.name()).expect("preset");
        assert_eq!(d.gait().name, preset.name());
        let text = d.gait().to_json();
        d.set_gait_json(&text).expect("round trip");
        assert_eq!(d.gait().to_json(), text);
    }
    assert!(d.set_preset("moonwalk").is_err());
}

#[wasm_bindgen_test]
fn the_robot_walks_forward_and_its_state_crosses_to_javascript() {
    let mut d = Designer::with_default_robot(Gait::preset(GaitPreset::Trot)).expect("designer");
    d.set_command(0.3, 0.0, 0.0);
    d.run_for(3.0, &now_ms);
    let s = d.state();
    assert!(s.sim_error.is_none(), "{:?}", s.sim_error);
    assert!(s.base_position[0] > 0.3, "x {}", s.base_position[0]);
    assert!(s.base_position[2] > 0.35);
    let js = serde_wasm_bindgen::to_value(&s).expect("state to JS");
    let x = js_sys::Reflect::get(&js, &"base_position".into()).expect("field");
    let x = js_sys::Array::from(&x).get(0).as_f64().expect("number");
    assert!((x - s.base_position[0]).abs() < 1e-12);
}

#[wasm_bindgen_test]
fn standing_still_stays_put_and_reset_restarts() {
    let mut d = Designer::with_default_robot(Gait::preset(GaitPreset::Trot)).expect("designer");
    d.run_for(2.0, &now_ms);
    let s = d.state();
    assert!(
        s.base_position[0].abs() < 0.05 && s.base_position[1].abs() < 0.05,
        "{:?}",
        s.base_position
    );
    d.reset().expect("reset");
    assert!(d.time() < 1e-9);
}

/// The speed check's entry point, as its worker calls it: a trot walked at
/// 0.4 m/s, its result read as JavaScript sees it; a broken URDF refused.
#[wasm_bindgen_test]
fn a_speed_trial_crosses_to_javascript() {
    let gait = Gait::preset(GaitPreset::Trot).to_json();
    let js = web::speed_trial(None, &gait, 0.4, 0.0, 0.0, 2.0).expect("trial");
    let field = |name: &str| js_sys::Reflect::get(&js, &name.into()).expect("field");
    assert_eq!(field("walks").as_bool(), Some(true));
    let command = js_sys::Array::from(&field("command"));
    assert_eq!(command.get(0).as_f64(), Some(0.4));
    let reached = js_sys::Array::from(&field("reached"))
        .get(0)
        .as_f64()
        .expect("number");
    assert!((reached - 0.4).abs() < 0.1, "reached {reached}");
    assert!(field("fell_at").is_undefined() || field("fell_at").is_null());
    assert!(web::speed_trial(Some("<robot".into()), &gait, 0.4, 0.0, 0.0, 2.0).is_err());
    assert!(web::speed_trial(None, "{", 0.4, 0.0, 0.0, 2.0).is_err());
}

/// The share link as the page reads and writes it through the wasm module:
/// the core's codec, its broken links refused with the reason.
#[wasm_bindgen_test]
fn a_share_link_crosses_to_javascript() {
    use quadcore::gait::share::share_url;
    let mut gait = Gait::preset(GaitPreset::Pace);
    gait.name = "my pace".into();
    gait.cycle = 0.73;
    let url = share_url(
        "http://127.0.0.1/index.html?backend=webgl",
        &web::PAGE_SETTINGS,
        &gait,
        [0.3, -0.05, 0.1],
    );
    assert!(url.contains("?backend=webgl&gait="), "{url}");
    let js = web::read_share_link(&url).expect("link");
    let field = |name: &str| js_sys::Reflect::get(&js, &name.into()).expect("field");
    assert_eq!(field("gait").as_string(), Some(gait.to_json()));
    let command = js_sys::Array::from(&field("command"));
    assert_eq!(command.get(1).as_f64(), Some(-0.05));
    // A link that sets only the command: no gait, and the axes it leaves out.
    let js = web::read_share_link("http://h/?vx=0.2").expect("link");
    let gait_field = js_sys::Reflect::get(&js, &"gait".into()).expect("field");
    assert!(gait_field.is_null() || gait_field.is_undefined());
    let command =
        js_sys::Array::from(&js_sys::Reflect::get(&js, &"command".into()).expect("field"));
    assert_eq!(command.get(0).as_f64(), Some(0.2));
    assert!(command.get(1).is_null() || command.get(1).is_undefined());
    let param = web::encode_share_gait(&gait.to_json()).expect("encode");
    assert_eq!(
        web::decode_share_gait(&param).expect("decode"),
        gait.to_json()
    );
    for bad in [
        "http://h/?gait=@@",
        "http://h/?gait=eyJ9&vx=1",
        "http://h/?vx=fast",
    ] {
        let e = web::read_share_link(bad).expect_err(bad);
        let message = js_sys::Error::from(e)
            .message()
            .as_string()
            .unwrap_or_default();
        assert!(!message.is_empty(), "{bad}");
    }
    assert!(web::encode_share_gait("{").is_err() && web::decode_share_gait("!").is_err());
}

/// What an edit answers the page (the timeline's view of the gait) as
/// JavaScript reads it: legs by name, the preset matched, undo offered.
#[wasm_bindgen_test]
fn the_gait_view_crosses_to_javascript_as_the_timeline_reads_it() {
    use quadcore::gait::StanceEdge;
    use serde::Serialize;
    use web::designer::GaitView;
    let mut d = Designer::with_default_robot(Gait::preset(GaitPreset::Trot)).expect("designer");
    let js = |d: &Designer| {
        GaitView::of(d.editor(), true)
            .serialize(&serde_wasm_bindgen::Serializer::json_compatible())
            .expect("view to JS")
    };
    let get = |v: &wasm_bindgen::JsValue, path: &[&str]| {
        path.iter().fold(v.clone(), |v, k| {
            js_sys::Reflect::get(&v, &(*k).into()).expect("field")
        })
    };
    let view = js(&d);
    assert_eq!(get(&view, &["preset"]).as_string().as_deref(), Some("trot"));
    assert_eq!(get(&view, &["can_undo"]).as_bool(), Some(false));
    d.edit(|e| e.move_edge(0, StanceEdge::Liftoff, 0.614))
        .expect("edit");
    let view = js(&d);
    assert_eq!(get(&view, &["legs", "LF", "liftoff"]).as_f64(), Some(0.61));
    assert_eq!(get(&view, &["cycle_s"]).as_f64(), Some(0.8));
    assert!(get(&view, &["preset"]).is_null());
    assert_eq!(get(&view, &["can_undo"]).as_bool(), Some(true));
    assert!(d.edit(|e| e.undo()));
    assert_eq!(
        d.sim.control.requested_gait(),
        &Gait::preset(GaitPreset::Trot)
    );
}

/// The speed check reads a trial as its worker posts it (`speed_trial`'s
/// object) and says what it found.
#[wasm_bindgen_test]
fn a_speed_check_reads_the_workers_trials() {
    let mut check = web::SpeedCheckJs::new("forward", 0.5, 0.0, 0.1, 0.0, "trot").expect("check");
    let commands = js_sys::Array::from(&check.commands().expect("commands"));
    assert_eq!(commands.length(), 2);
    let first = js_sys::Array::from(&commands.get(0));
    assert_eq!(
        (first.get(0).as_f64(), first.get(1).as_f64()),
        (Some(0.25), Some(0.1))
    );
    let trial = web::speed_check::SpeedTrial {
        robot: "quadcore_dog".into(),
        command: [0.25, 0.1, 0.0],
        walk_start: 0.5,
        walked_s: 4.0,
        reached: [0.24, 0.1, 0.0],
        fell_at: None,
        error: None,
        max_plan_slack: 0.0,
        plan_error: None,
        body_contact_at: None,
        torque_limited_share: 0.0,
        untracked: None,
        walks: true,
    };
    // As `speed_trial` hands it to JavaScript.
    let js = serde_wasm_bindgen::to_value(&trial).expect("trial to JS");
    check.record(js).expect("record");
    assert!(check
        .record(wasm_bindgen::JsValue::from_str("a trial"))
        .is_err());
    check.finish();
    let report = check.report().expect("report");
    let field = |v: &wasm_bindgen::JsValue, name: &str| {
        js_sys::Reflect::get(v, &name.into()).expect("field")
    };
    assert_eq!(
        field(&report, "summary").as_string().as_deref(),
        Some("Walks every speed checked, up to 0.25 m/s forward.")
    );
    let line = js_sys::Array::from(&field(&report, "lines")).get(0);
    assert_eq!(field(&line, "level").as_string().as_deref(), Some("good"));
    assert_eq!(
        field(&line, "text").as_string().as_deref(),
        Some("0.25 m/s: walks, reaching 0.24 m/s")
    );
    assert!(web::SpeedCheckJs::new("up", 1.0, 0.0, 0.0, 0.0, "trot").is_err());
}

/// The status reads the verdict as its worker posts it (`plan_verdict`'s
/// object) and says it in words.
#[wasm_bindgen_test]
fn the_status_reads_the_plan_verdict_of_the_worker() {
    use web::status::{Status, Tone, VerdictSeen};
    let mut pronk = Gait::preset(GaitPreset::Pronk);
    for leg in &mut pronk.legs {
        leg.liftoff = 0.2;
    }
    let js = web::plan_verdict(None, &pronk.to_json(), 0.0, 0.0, 0.0).expect("verdict");
    let seen: VerdictSeen =
        serde_wasm_bindgen::from_value(js).expect("the verdict as the status reads it");
    assert!(!seen.feasible && !seen.reasons.is_empty());
    let mut status = Status::default();
    status.set_verdict(Some(Ok(seen)));
    let line = status.verdict_line(false).expect("line");
    assert_eq!(line.tone, Tone::Bad);
    assert!(
        line.text.starts_with("Plan verdict: infeasible (") && line.text.contains("landing"),
        "{}",
        line.text
    );
    assert!(
        serde_wasm_bindgen::from_value::<VerdictSeen>(wasm_bindgen::JsValue::from_str("no"))
            .is_err()
    );
}
