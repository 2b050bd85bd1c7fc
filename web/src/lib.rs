//! Browser viewer of the quadruped: `quadcore` for the robot model and
//! kinematics, wgpu for drawing (WebGPU where the browser has it, WebGL2
//! otherwise), wasm-bindgen for the JavaScript API.
//!
//! [`scene`] (meshes, grid, camera, robot geometry) is platform independent
//! and tested natively; the renderer and the exported [`Viewer`] exist on
//! wasm32 only.

pub mod scene;

#[cfg(target_arch = "wasm32")]
mod render;

#[cfg(target_arch = "wasm32")]
pub use wasm::{default_robot_urdf, Viewer};

#[cfg(target_arch = "wasm32")]
mod wasm {
    use crate::render::{BackendChoice, Renderer};
    use crate::scene::{MeshVertex, OrbitCamera, RobotScene};
    use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
    use quadcore::model::Quadruped;
    use wasm_bindgen::prelude::*;
    use web_sys::HtmlCanvasElement;

    #[wasm_bindgen(start)]
    pub fn start() {
        console_error_panic_hook::set_once();
    }

    /// URDF text of the embedded default robot (a starting point for edits).
    #[wasm_bindgen]
    pub fn default_robot_urdf() -> String {
        quadcore::model::default_robot::DEFAULT_ROBOT_URDF.to_string()
    }

    fn js_err(msg: impl std::fmt::Display) -> JsValue {
        js_sys::Error::new(&msg.to_string()).into()
    }

    /// The robot viewer bound to one canvas.
    #[wasm_bindgen]
    pub struct Viewer {
        renderer: Renderer,
        scene: RobotScene,
        camera: OrbitCamera,
        vertices: Vec<MeshVertex>,
        dirty: bool,
    }

    #[wasm_bindgen]
    impl Viewer {
        /// Creates a viewer drawing into `canvas` (`await Viewer.new(canvas)`).
        /// `backend`: "auto" (default: WebGPU if available, else WebGL2),
        /// "webgpu" (error without it) or "webgl".
        pub async fn new(
            canvas: HtmlCanvasElement,
            backend: Option<String>,
        ) -> Result<Viewer, JsValue> {
            let choice = BackendChoice::parse(backend.as_deref()).map_err(js_err)?;
            let renderer = Renderer::new(canvas, choice).await?;
            let scene = RobotScene::new(default_robot(), Some(&DEFAULT_STANDING_JOINTS));
            let mut viewer = Viewer {
                renderer,
                scene,
                camera: OrbitCamera::default(),
                vertices: Vec::new(),
                dirty: true,
            };
            viewer.frame_robot();
            Ok(viewer)
        }

        /// "webgpu" or "webgl2".
        pub fn backend(&self) -> String {
            self.renderer.backend().to_string()
        }

        /// Draws one frame.
        pub fn render(&mut self) {
            if self.dirty {
                self.scene.build_vertices(&mut self.vertices);
                self.renderer.upload_mesh(&self.vertices);
                self.dirty = false;
            }
            let (w, h) = self.renderer.size();
            let base = self.scene.base_position();
            self.camera.target.x = base.x;
            self.camera.target.y = base.y;
            let vp = self.camera.view_projection(w as f32 / h.max(1) as f32);
            self.renderer.render(vp, self.camera.eye());
        }

        /// Sets the drawing-buffer size in device pixels.
        pub fn resize(&mut self, width: u32, height: u32) {
            self.renderer.resize(width, height);
        }

        /// Sets the joint positions (radians, canonical order LF, RF, LH, RH x HAA, HFE, KFE).
        pub fn set_joint_positions(&mut self, joints: &[f64]) -> Result<(), JsValue> {
            self.scene.set_joints(joints).map_err(js_err)?;
            self.dirty = true;
            Ok(())
        }

        /// Sets the base position (m) and orientation quaternion (w, x, y, z).
        #[allow(clippy::too_many_arguments)]
        pub fn set_base_pose(
            &mut self,
            x: f64,
            y: f64,
            z: f64,
            qw: f64,
            qx: f64,
            qy: f64,
            qz: f64,
        ) -> Result<(), JsValue> {
            self.scene
                .set_base_pose([x, y, z, qw, qx, qy, qz])
                .map_err(js_err)?;
            self.dirty = true;
            Ok(())
        }

        /// Orbits the camera by a drag of `dx, dy` pixels.
        pub fn orbit(&mut self, dx: f32, dy: f32) {
            self.camera.orbit(dx, dy);
        }

        /// Multiplies the camera distance by `factor` (> 1 zooms out).
        pub fn zoom(&mut self, factor: f32) {
            self.camera.zoom(factor);
        }

        /// Replaces the robot with one parsed from URDF text. On error the
        /// current robot stays and the error carries the model's message.
        pub fn load_urdf(&mut self, text: &str) -> Result<(), JsValue> {
            let robot = Quadruped::from_urdf_str(text).map_err(|e| js_err(format!("URDF: {e}")))?;
            self.scene = RobotScene::new(robot, None);
            self.dirty = true;
            self.frame_robot();
            Ok(())
        }

        pub fn robot_name(&self) -> String {
            self.scene.name().to_string()
        }

        /// Total mass in kg.
        pub fn mass(&self) -> f64 {
            self.scene.mass()
        }

        /// Joint names in the order `set_joint_positions` expects.
        pub fn joint_names(&self) -> Vec<String> {
            self.scene.robot.joint_names()
        }

        /// Number of triangles drawn for the robot.
        pub fn triangle_count(&mut self) -> u32 {
            if self.dirty {
                self.scene.build_vertices(&mut self.vertices);
            }
            (self.vertices.len() / 3) as u32
        }
    }

    impl Viewer {
        /// Points the camera at the robot and backs off to see all of it.
        fn frame_robot(&mut self) {
            self.scene.build_vertices(&mut self.vertices);
            let (lo, hi) = crate::scene::bounds(&self.vertices);
            let extent = (hi - lo).max_element().max(0.2);
            self.camera = OrbitCamera {
                target: glam::Vec3::new(0.0, 0.0, (0.5 * (lo.z + hi.z)).max(0.05)),
                distance: (2.3 * extent)
                    .clamp(OrbitCamera::MIN_DISTANCE, OrbitCamera::MAX_DISTANCE),
                ..OrbitCamera::default()
            };
            self.renderer.upload_mesh(&self.vertices);
            self.dirty = false;
        }
    }
}
