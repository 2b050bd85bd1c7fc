//! The live gait designer bound to one canvas.

use crate::designer::{Designer, GaitView, Segment};
use crate::render::{BackendChoice, Renderer};
use crate::resolution::{scaled_size, ResolutionGovernor, ResolutionMode};
use crate::scene::{LineVertex, OrbitCamera, PoseMatrix, RobotScene};
use crate::status::{Status, VerdictSeen, ViewFacts};
use quadcore::gait::share::share_url;
use quadcore::gait::{Gait, GaitPreset, ShareLink, StanceEdge};
use wasm_bindgen::prelude::*;
use web_sys::HtmlCanvasElement;

use super::{gait_err, js_err, now_ms, robot_of, to_js};

/// Screen width of an overlay line per metre of distance from the eye.
const LINE_WIDTH: f32 = 0.0032;

/// The live gait designer bound to one canvas: the closed-loop simulation,
/// the robot drawn from the plant's state and the planner's overlays.
#[wasm_bindgen]
pub struct GaitDesigner {
    renderer: Renderer,
    scene: RobotScene,
    camera: OrbitCamera,
    designer: Designer,
    /// Each visual's world pose, uploaded every frame.
    poses: Vec<PoseMatrix>,
    segments: Vec<Segment>,
    ribbons: Vec<LineVertex>,
    follow: bool,
    overlays: bool,
    /// Camera target relative to the robot when following.
    offset: glam::Vec3,
    /// The canvas's size in device pixels; the drawing buffer is this
    /// times the governor's scale.
    full_size: (u32, u32),
    resolution: ResolutionGovernor,
    /// The URDF text of the robot loaded from a file; `None` for the
    /// embedded default robot.
    urdf: Option<String>,
    /// The status's words and what they remember (the lag, the verdict).
    status: Status,
}

#[wasm_bindgen]
impl GaitDesigner {
    /// Creates the designer drawing into `canvas` (`await GaitDesigner.new(canvas)`).
    /// `backend`: "auto" (default: WebGPU if available, else WebGL2),
    /// "webgpu" (error without it) or "webgl".
    pub async fn new(
        canvas: HtmlCanvasElement,
        backend: Option<String>,
    ) -> Result<GaitDesigner, JsValue> {
        let choice = BackendChoice::parse(backend.as_deref()).map_err(js_err)?;
        let renderer = Renderer::new(canvas, choice).await?;
        let full_size = renderer.size();
        let designer =
            Designer::with_default_robot(Gait::preset(GaitPreset::Trot)).map_err(js_err)?;
        let scene = RobotScene::new(designer.robot().clone(), Some(&designer.joints()[..]));
        let mut d = GaitDesigner {
            renderer,
            scene,
            camera: OrbitCamera::default(),
            designer,
            poses: Vec::new(),
            segments: Vec::new(),
            ribbons: Vec::new(),
            follow: true,
            overlays: true,
            offset: glam::Vec3::ZERO,
            full_size,
            resolution: ResolutionGovernor::default(),
            urdf: None,
            status: Status::default(),
        };
        d.frame_robot();
        Ok(d)
    }

    /// "webgpu" or "webgl2".
    pub fn backend(&self) -> String {
        self.renderer.backend().to_string()
    }

    /// Advances the simulation by one frame of `wall_dt` seconds (times the
    /// speed factor, capped per frame and by a compute budget), and counts
    /// the frame for the resolution governor. Returns the simulated
    /// seconds advanced.
    pub fn advance(&mut self, wall_dt: f64) -> f64 {
        if self.resolution.frame(wall_dt) {
            self.fit_drawing_buffer();
        }
        self.designer.advance(wall_dt, &now_ms)
    }

    /// Runs `sim_seconds` of simulation at once, without a budget (tests, tools).
    pub fn run_for(&mut self, sim_seconds: f64) {
        self.designer.run_for(sim_seconds, &now_ms);
    }

    /// Draws one frame: the robot at the plant's state and the overlays.
    pub fn render(&mut self) {
        let s = self.designer.sim.plant.state();
        self.scene.q.copy_from_slice(&s.q);
        self.scene.visual_poses(&mut self.poses);
        self.renderer.upload_poses(&self.poses);
        let base = self.scene.base_position();
        if self.follow {
            self.camera.target.x = base.x + self.offset.x;
            self.camera.target.y = base.y + self.offset.y;
        }
        let eye = self.camera.eye();
        let target = self.camera.target;
        self.renderer.centre_grid(target.x, target.y);
        if self.overlays {
            self.designer.overlay_segments(&mut self.segments);
        } else {
            self.segments.clear();
        }
        crate::scene::ribbons(&self.segments, eye, LINE_WIDTH, &mut self.ribbons);
        self.renderer.upload_overlay(&self.ribbons);
        let (w, h) = self.renderer.size();
        let vp = self.camera.view_projection(w as f32 / h.max(1) as f32);
        self.renderer.render(vp, eye);
    }

    /// Sets the canvas's size in device pixels (the drawing buffer is this
    /// times the render scale).
    pub fn resize(&mut self, width: u32, height: u32) {
        self.full_size = (width.max(1), height.max(1));
        self.fit_drawing_buffer();
    }

    /// "auto" (the default: lowered while frames come too slowly) or a
    /// fixed fraction of full resolution from 0.25 to 1. A bad value is
    /// refused and the current mode stays.
    pub fn set_resolution(&mut self, mode: &str) -> Result<(), JsValue> {
        let mode = ResolutionMode::parse(mode).map_err(js_err)?;
        self.resolution.set_mode(mode);
        self.fit_drawing_buffer();
        Ok(())
    }

    /// The resolution mode: "auto" or the fixed scale.
    pub fn resolution(&self) -> String {
        match self.resolution.mode() {
            ResolutionMode::Auto => "auto".into(),
            ResolutionMode::Fixed(s) => s.to_string(),
        }
    }

    /// The fraction of full resolution drawn now.
    pub fn render_scale(&self) -> f32 {
        self.resolution.scale()
    }

    /// Velocity command in the robot's yaw frame: forward and lateral (m/s), yaw rate (rad/s).
    pub fn set_command(&mut self, vx: f64, vy: f64, wz: f64) {
        self.designer.set_command(vx, vy, wz);
    }

    /// The loop's command limits `[forward m/s, lateral m/s, yaw rate
    /// rad/s]`: the sliders' and keys' ends (the core owns them).
    pub fn command_limits(&self) -> Vec<f64> {
        self.designer.command_limits().as_array().to_vec()
    }

    /// Uses the gait in `text` (a gait file) from now on, one change of
    /// the history. A bad gait is refused with the core's message and the
    /// current gait stays. Answers the gait panel's view (see `gait_view`).
    pub fn set_gait_json(&mut self, text: &str) -> Result<JsValue, JsValue> {
        self.designer
            .set_gait_json(text)
            .map_err(|e| js_err(format!("gait: {e}")))?;
        self.view(true)
    }

    /// Opens the gait in `text` (a gait file) with a history of its own:
    /// the gait kept from the last visit. Refused as `set_gait_json` is.
    pub fn open_gait_json(&mut self, text: &str) -> Result<JsValue, JsValue> {
        let gait = Gait::from_json(text).map_err(gait_err)?;
        self.designer.open_gait(gait).map_err(js_err)?;
        self.view(true)
    }

    /// The gait in use, as a gait file.
    pub fn gait_json(&self) -> String {
        self.designer.gait().to_json()
    }

    /// What the gait panel shows: `{ name, cycle_s, legs: { LF: {
    /// touchdown, liftoff }, ... }, preset, can_undo, can_redo, changed }`,
    /// `preset` the preset's name where the gait is one (name and all),
    /// else `undefined`; `changed` whether the call changed the gait.
    pub fn gait_view(&self) -> Result<JsValue, JsValue> {
        self.view(false)
    }

    /// The preset gait `name` (static_walk, trot, flying_trot, pace,
    /// bound, pronk, gallop), one change of the history.
    pub fn set_preset(&mut self, name: &str) -> Result<JsValue, JsValue> {
        let p = GaitPreset::from_name(name).map_err(gait_err)?;
        let changed = self.designer.edit(|e| e.set_preset(p)).map_err(gait_err)?;
        self.view(changed)
    }

    /// The preset gait `name` as a gait file (without using it).
    pub fn preset_json(&self, name: &str) -> Result<String, JsValue> {
        GaitPreset::from_name(name)
            .map(|p| Gait::preset(p).to_json())
            .map_err(js_err)
    }

    /// The cycle, in seconds.
    pub fn set_cycle(&mut self, seconds: f64) -> Result<JsValue, JsValue> {
        let changed = self
            .designer
            .edit(|e| e.set_cycle(seconds))
            .map_err(gait_err)?;
        self.view(changed)
    }

    /// Moves the `edge` ("touchdown" or "liftoff") of leg `leg` (0..3:
    /// LF RF LH RH) to `phase` of the cycle, on the designer's grid of
    /// hundredths. A refused edit changes nothing.
    pub fn move_edge(&mut self, leg: usize, edge: &str, phase: f64) -> Result<JsValue, JsValue> {
        let edge = StanceEdge::from_name(edge).ok_or_else(|| {
            js_err(format!(
                "a stance has a touchdown and a liftoff, not '{edge}'"
            ))
        })?;
        let changed = self
            .designer
            .edit(|e| e.move_edge(leg, edge, phase))
            .map_err(gait_err)?;
        self.view(changed)
    }

    /// Shifts leg `leg`'s stance by `by` of the cycle, its duty factor
    /// kept: during a gesture from where the gesture found it.
    pub fn shift_stance(&mut self, leg: usize, by: f64) -> Result<JsValue, JsValue> {
        let changed = self
            .designer
            .edit(|e| e.shift_stance(leg, by))
            .map_err(gait_err)?;
        self.view(changed)
    }

    /// A gesture (a drag) starts: its edits are one change of the history.
    pub fn begin_gesture(&mut self) {
        self.designer.edit(|e| e.begin_gesture());
    }

    /// The gesture ends.
    pub fn end_gesture(&mut self) -> Result<JsValue, JsValue> {
        let changed = self.designer.edit(|e| e.end_gesture());
        self.view(changed)
    }

    /// Goes back one change of the gait.
    pub fn undo(&mut self) -> Result<JsValue, JsValue> {
        let changed = self.designer.edit(|e| e.undo());
        self.view(changed)
    }

    /// Goes forward one change undone.
    pub fn redo(&mut self) -> Result<JsValue, JsValue> {
        let changed = self.designer.edit(|e| e.redo());
        self.view(changed)
    }

    /// Opens the share link `url`: its gait (if it has one) with a history
    /// of its own. Answers `{ gait, command }` as `read_share_link` does,
    /// `gait` true where the link had one. A broken link is refused whole
    /// with the reason, and nothing changes.
    pub fn open_share_link(&mut self, url: &str) -> Result<JsValue, JsValue> {
        let link = ShareLink::from_url(url).map_err(js_err)?;
        let had_gait = link.gait.is_some();
        if let Some(gait) = link.gait {
            self.designer.open_gait(gait).map_err(js_err)?;
        }
        #[derive(serde::Serialize)]
        struct Opened {
            gait: bool,
            command: [Option<f64>; 3],
        }
        to_js(&Opened {
            gait: had_gait,
            command: link.command,
        })
    }

    /// The share link of the gait at the command (vx, vy, wz) to the page
    /// at `page_url`, its own settings (backend=) kept.
    pub fn share_url(&self, page_url: &str, vx: f64, vy: f64, wz: f64) -> String {
        share_url(
            page_url,
            &crate::PAGE_SETTINGS,
            self.designer.gait(),
            [vx, vy, wz],
        )
    }

    pub fn pause(&mut self) {
        self.designer.pause();
    }

    pub fn resume(&mut self) {
        self.designer.resume();
    }

    pub fn paused(&self) -> bool {
        self.designer.paused()
    }

    /// One control tick (400 Hz: the plant advances 2 or 3 of its 1 ms
    /// steps, 2.5 ms on average), also while paused.
    pub fn step(&mut self) {
        self.designer.tick(&now_ms);
    }

    /// Restarts from standing with the same robot, gait and command.
    pub fn reset(&mut self) -> Result<(), JsValue> {
        self.designer.reset().map_err(js_err)
    }

    /// Slow motion: simulated seconds per wall second (0.05..1).
    pub fn set_speed(&mut self, factor: f64) {
        self.designer.set_speed(factor);
    }

    /// Pushes the base with a horizontal world-frame force (N) for `duration` s (default 0.1).
    pub fn push(&mut self, fx: f64, fy: f64, duration: Option<f64>) {
        self.designer.push(fx, fy, duration.unwrap_or(0.1));
    }

    /// The plan verdict's worker answered: its verdict (`plan_verdict`'s
    /// object), or `error` where it has none. The status says it.
    pub fn set_plan_verdict(
        &mut self,
        verdict: JsValue,
        error: Option<String>,
    ) -> Result<(), JsValue> {
        let seen = match error {
            Some(e) => Some(Err(e)),
            None if verdict.is_null() || verdict.is_undefined() => None,
            None => Some(Ok(serde_wasm_bindgen::from_value::<VerdictSeen>(verdict)
                .map_err(|e| {
                js_err(format!("not a plan verdict: {e}"))
            })?)),
        };
        self.status.set_verdict(seen);
        Ok(())
    }

    /// The status in words, `[{ tone, text }]` (`tone` "plain", "warn" or
    /// "bad"), at `fps` frames per second; `judging`: a change of the
    /// gait, the robot or the command waits for its verdict.
    pub fn status(&mut self, fps: f64, judging: bool) -> Result<JsValue, JsValue> {
        let view = ViewFacts {
            fps,
            render_scale: self.resolution.scale(),
            auto_resolution: self.resolution.mode() == ResolutionMode::Auto,
        };
        let lines = self
            .status
            .lines(&self.designer.state(), view, judging, now_ms());
        to_js(&lines)
    }

    /// Everything the panels show, as a plain object.
    pub fn state(&self) -> Result<JsValue, JsValue> {
        serde_wasm_bindgen::to_value(&self.designer.state()).map_err(js_err)
    }

    /// Base position [x, y, z] in metres.
    pub fn robot_position(&self) -> Vec<f64> {
        let s = self.designer.sim.plant.state();
        vec![s.q[0], s.q[1], s.q[2]]
    }

    /// Simulated time in seconds.
    pub fn sim_time(&self) -> f64 {
        self.designer.time()
    }

    /// Whether the camera follows the robot.
    pub fn set_follow(&mut self, on: bool) {
        if on && !self.follow {
            let base = self.scene.base_position();
            self.offset = self.camera.target - base;
            self.offset.z = 0.0;
        }
        self.follow = on;
    }

    pub fn follow(&self) -> bool {
        self.follow
    }

    /// Shows or hides the planner's overlays.
    pub fn set_overlays(&mut self, on: bool) {
        self.overlays = on;
    }

    /// Number of overlay segments drawn in the last frame.
    pub fn overlay_segment_count(&self) -> u32 {
        self.segments.len() as u32
    }

    /// Orbits the camera by a drag of `dx, dy` pixels.
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.camera.orbit(dx, dy);
    }

    /// Pans the camera by a drag of `dx, dy` pixels.
    pub fn pan(&mut self, dx: f32, dy: f32) {
        // Drags come in CSS pixels: the canvas's CSS height, whatever its
        // pixel ratio and render scale.
        let h = self.renderer.css_height();
        let o = self.camera.pan_offset(dx, dy, h);
        self.camera.target += o;
        self.offset += o;
    }

    /// Multiplies the camera distance by `factor` (> 1 zooms out).
    pub fn zoom(&mut self, factor: f32) {
        self.camera.zoom(factor);
    }

    /// Points the camera at the robot from the front left and backs off to
    /// see all of it (the view a loaded robot starts with).
    pub fn reset_view(&mut self) {
        let mut vertices = Vec::new();
        self.scene.build_vertices(&mut vertices);
        let (lo, hi) = crate::scene::bounds(&vertices);
        let extent = (hi - lo).max_element().max(0.2);
        let base = self.scene.base_position();
        self.camera = OrbitCamera {
            target: glam::Vec3::new(base.x, base.y, (0.5 * (lo.z + hi.z)).max(0.05)),
            distance: (2.3 * extent).clamp(OrbitCamera::MIN_DISTANCE, OrbitCamera::MAX_DISTANCE),
            ..OrbitCamera::default()
        };
        self.offset = glam::Vec3::ZERO;
    }

    /// The camera: yaw and pitch (rad) of the eye about its target, distance
    /// (m), the target (world, m) as the last frame drew it, and whether it
    /// follows the robot.
    pub fn camera(&self) -> Result<JsValue, JsValue> {
        #[derive(serde::Serialize)]
        struct CameraView {
            yaw: f32,
            pitch: f32,
            distance: f32,
            target: [f32; 3],
            follow: bool,
        }
        let c = &self.camera;
        let view = CameraView {
            yaw: c.yaw,
            pitch: c.pitch,
            distance: c.distance,
            target: c.target.to_array(),
            follow: self.follow,
        };
        serde_wasm_bindgen::to_value(&view).map_err(js_err)
    }

    /// Replaces the robot with one parsed from URDF text and restarts the
    /// simulation. On error the current robot stays and the error carries
    /// the model's message.
    pub fn load_urdf(&mut self, text: &str) -> Result<(), JsValue> {
        self.use_urdf(Some(text))
    }

    /// The URDF text of the robot in use when it came from a file
    /// (`undefined` for the embedded default robot).
    pub fn robot_urdf(&self) -> Option<String> {
        self.urdf.clone()
    }

    /// Back to the embedded default robot, on its own stance.
    pub fn load_default_robot(&mut self) -> Result<(), JsValue> {
        self.use_urdf(None)
    }

    /// Sets the joint positions shown (radians, canonical order LF, RF, LH,
    /// RH x HAA, HFE, KFE); the next frame shows the plant's state again.
    pub fn set_joint_positions(&mut self, joints: &[f64]) -> Result<(), JsValue> {
        self.scene.set_joints(joints).map_err(js_err)
    }

    pub fn robot_name(&self) -> String {
        self.scene.name().to_string()
    }

    /// Total mass in kg.
    pub fn mass(&self) -> f64 {
        self.scene.mass()
    }

    /// Joint names in the canonical order.
    pub fn joint_names(&self) -> Vec<String> {
        self.scene.robot.joint_names()
    }

    /// Number of triangles drawn for the robot.
    pub fn triangle_count(&self) -> u32 {
        (self.scene.mesh.vertices.len() / 3) as u32
    }
}

impl GaitDesigner {
    fn view(&self, changed: bool) -> Result<JsValue, JsValue> {
        to_js(&GaitView::of(self.designer.editor(), changed))
    }

    /// Uses the robot of `urdf` (see [`robot_of`]) and restarts; on error
    /// nothing changes.
    fn use_urdf(&mut self, urdf: Option<&str>) -> Result<(), JsValue> {
        let (robot, stance) = robot_of(urdf)?;
        let what = if urdf.is_some() { "URDF: " } else { "" };
        self.designer
            .set_robot(robot.clone(), stance)
            .map_err(|e| js_err(format!("{what}{e}")))?;
        self.scene = RobotScene::new(robot, Some(&self.designer.joints()[..]));
        self.frame_robot();
        self.urdf = urdf.map(str::to_string);
        Ok(())
    }

    fn fit_drawing_buffer(&mut self) {
        let (w, h) = scaled_size(self.full_size, self.resolution.scale());
        self.renderer.resize(w, h);
    }

    /// Uploads a newly loaded robot's mesh and frames it.
    fn frame_robot(&mut self) {
        self.renderer.upload_robot(&self.scene.mesh);
        self.reset_view();
    }
}
