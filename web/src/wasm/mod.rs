//! The JavaScript API (wasm32 only): the page's free functions here, the
//! speed check, the gait search and the live designer in their modules.

mod designer_js;
mod search_js;
mod speed_check_js;

pub use designer_js::GaitDesigner;
pub use search_js::{GaitSearchJs, SearchEvaluationJs};
pub use speed_check_js::SpeedCheckJs;

use quadcore::gait::share::{decode_gait, encode_gait};
use quadcore::gait::{Gait, GaitError, GaitPreset, ShareLink};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::model::Quadruped;
use wasm_bindgen::prelude::*;

#[wasm_bindgen(start)]
pub fn start() {
    console_error_panic_hook::set_once();
}

/// URDF text of the embedded default robot (a starting point for edits).
#[wasm_bindgen]
pub fn default_robot_urdf() -> String {
    quadcore::model::default_robot::DEFAULT_ROBOT_URDF.to_string()
}

/// Names of the gait presets, in the core's order.
#[wasm_bindgen]
pub fn gait_presets() -> Vec<String> {
    GaitPreset::ALL
        .iter()
        .map(|p| p.name().to_string())
        .collect()
}

/// One speed trial (see [`crate::speed_check`]), without a view: the robot
/// of `urdf` (none: the embedded default robot on its own stance) walks
/// `gait_json` at the command for `walk_s` seconds. The page's speed
/// check calls it in a Web Worker, one speed after another.
#[wasm_bindgen]
pub fn speed_trial(
    urdf: Option<String>,
    gait_json: &str,
    vx: f64,
    vy: f64,
    wz: f64,
    walk_s: f64,
) -> Result<JsValue, JsValue> {
    let (robot, stance, gait) = robot_and_gait(urdf.as_deref(), gait_json)?;
    let trial = crate::speed_check::speed_trial(robot, stance, gait, [vx, vy, wz], walk_s)
        .map_err(js_err)?;
    serde_wasm_bindgen::to_value(&trial).map_err(js_err)
}

/// The `gait` parameter of a share link for the gait file `gait_json`.
#[wasm_bindgen]
pub fn encode_share_gait(gait_json: &str) -> Result<String, JsValue> {
    let gait = Gait::from_json(gait_json).map_err(js_err)?;
    Ok(encode_gait(&gait))
}

/// The gait file of a share link's `gait` parameter (refused with the
/// reason when it holds no valid gait).
#[wasm_bindgen]
pub fn decode_share_gait(param: &str) -> Result<String, JsValue> {
    decode_gait(param).map(|g| g.to_json()).map_err(js_err)
}

/// What a share link holds, used or not: `{ gait, command }`, the gait
/// as a gait file (`undefined` where the link has none), the command as
/// `[vx, vy, wz]` (`undefined` for each the link does not set). A broken
/// link is refused whole, with the reason.
#[wasm_bindgen]
pub fn read_share_link(url: &str) -> Result<JsValue, JsValue> {
    let link = if url.contains('?') {
        ShareLink::from_url(url).map_err(js_err)?
    } else {
        ShareLink::from_query("").map_err(js_err)?
    };
    #[derive(serde::Serialize)]
    struct Said {
        gait: Option<String>,
        command: [Option<f64>; 3],
    }
    to_js(&Said {
        gait: link.gait.map(|g| g.to_json()),
        command: link.command,
    })
}

/// The planner's verdict on `gait_json` at the command (vx, vy, wz) for
/// the robot of `urdf` (none: the embedded default robot on its own
/// stance): `{ feasible, summary, reasons, notes }`, each reason with its
/// kind, leg (0..3: LF RF LH RH, or null), the phases of the cycle where
/// it applies and its amount (docs/ALGORITHMS.md 8). The page asks it in
/// a Web Worker whenever the gait, the robot or the command changes.
#[wasm_bindgen]
pub fn plan_verdict(
    urdf: Option<String>,
    gait_json: &str,
    vx: f64,
    vy: f64,
    wz: f64,
) -> Result<JsValue, JsValue> {
    let (robot, stance, gait) = robot_and_gait(urdf.as_deref(), gait_json)?;
    let joints = robot.standing_joints(stance);
    let verdict = quadcore::assess::gait_verdict(
        &robot,
        &joints,
        &gait,
        [vx, vy, wz],
        quadcore::control::LocomotionSettings::TRACKS_BODY_PLAN,
    )
    .map_err(js_err)?;
    #[derive(serde::Serialize)]
    struct Said<'a> {
        summary: String,
        #[serde(flatten)]
        verdict: &'a quadcore::plan::verdict::Verdict,
    }
    let said = Said {
        summary: verdict.summary(),
        verdict: &verdict,
    };
    // Flattened, the struct is a map: plain JS objects, not `Map`s.
    serde::Serialize::serialize(&said, &serde_wasm_bindgen::Serializer::json_compatible())
        .map_err(js_err)
}

/// The robot of a URDF text on the generic stance, or (none) the
/// embedded default robot on its own.
fn robot_of(urdf: Option<&str>) -> Result<(Quadruped, Option<[f64; 12]>), JsValue> {
    Ok(match urdf {
        None => (default_robot(), Some(DEFAULT_STANDING_JOINTS)),
        Some(text) => (
            Quadruped::from_urdf_str(text).map_err(|e| js_err(format!("URDF: {e}")))?,
            None,
        ),
    })
}

/// [`robot_of`] and the gait of the gait file `gait_json`: what a trial and
/// a verdict are asked of.
fn robot_and_gait(
    urdf: Option<&str>,
    gait_json: &str,
) -> Result<(Quadruped, Option<[f64; 12]>, Gait), JsValue> {
    let (robot, stance) = robot_of(urdf)?;
    let gait = Gait::from_json(gait_json).map_err(js_err)?;
    Ok((robot, stance, gait))
}

fn js_err(msg: impl std::fmt::Display) -> JsValue {
    js_sys::Error::new(&msg.to_string()).into()
}

/// A plain JavaScript object (structs and maps as objects, not `Map`s).
fn to_js<T: serde::Serialize + ?Sized>(value: &T) -> Result<JsValue, JsValue> {
    value
        .serialize(&serde_wasm_bindgen::Serializer::json_compatible())
        .map_err(js_err)
}

fn gait_err(e: GaitError) -> JsValue {
    js_err(format!("gait: {e}"))
}

fn now_ms() -> f64 {
    thread_local! {
        static PERF: Option<web_sys::Performance> =
            web_sys::window().and_then(|w| w.performance());
    }
    PERF.with(|p| {
        p.as_ref()
            .map(|p| p.now())
            .unwrap_or_else(js_sys::Date::now)
    })
}
