//! Browser gait designer for the quadruped: `quadcore`'s closed loop (physics
//! plant + planner + whole-body controller) running in the tab, wgpu for
//! drawing (WebGPU where the browser has it, WebGL2 otherwise), wasm-bindgen
//! for the JavaScript API.
//!
//! [`scene`] (meshes, grid, camera, robot geometry, ribbons), [`designer`]
//! (the simulation under a frame budget, the gait being designed with the
//! core's editor and history, and the planner's overlays), [`speed_check`]
//! (trials and their verdicts) and [`status`] (the status's words) are
//! platform independent and tested natively; the renderer and the exported
//! `GaitDesigner` exist on wasm32 only. The page decides nothing of its own:
//! its edits are typed calls here, answered with what it shows.

pub mod designer;
pub mod resolution;
pub mod scene;
pub mod speed_check;
pub mod status;

#[cfg(target_arch = "wasm32")]
mod render;

/// The page's own settings that its share link keeps (the graphics backend).
pub const PAGE_SETTINGS: [&str; 1] = ["backend"];

#[cfg(target_arch = "wasm32")]
pub use wasm::{
    decode_share_gait, default_robot_urdf, encode_share_gait, gait_presets, plan_verdict,
    read_share_link, speed_trial, GaitDesigner, GaitSearchJs, SearchEvaluationJs, SpeedCheckJs,
};

#[cfg(target_arch = "wasm32")]
mod wasm;
