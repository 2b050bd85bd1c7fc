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
