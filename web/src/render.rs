//! wgpu renderer for the browser (wasm32 only): WebGPU when the browser has
//! it, WebGL2 otherwise. Draws the ground grid, the robot's mesh (uploaded
//! once per model, placed each frame by one pose per visual) and the
//! planner's overlays, all of which [`crate::scene`] builds.

use crate::scene::{
    as_bytes, GridLayout, LineVertex, PoseMatrix, RobotMesh, RobotVertex, VISUALS_PER_DRAW,
};
use glam::{Mat4, Vec3};
use wasm_bindgen::JsValue;
use web_sys::HtmlCanvasElement;
use wgpu::util::DeviceExt;

/// Background colour (display-referred sRGB values).
pub const BACKGROUND: [f32; 3] = [0.84, 0.87, 0.91];
/// Distance over which grid lines fade into the background, metres.
const GRID_FADE: f32 = 14.0;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Bytes of one draw's block of visual poses (the uniform `poses` in mesh.wgsl).
const POSE_BLOCK_BYTES: u64 = (VISUALS_PER_DRAW * std::mem::size_of::<PoseMatrix>()) as u64;

/// Which backend to ask for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BackendChoice {
    /// WebGPU when `navigator.gpu` gives an adapter, else WebGL2.
    Auto,
    /// WebGPU only (an error when unavailable).
    WebGpu,
    /// WebGL2 only.
    WebGl,
}

impl BackendChoice {
    pub fn parse(s: Option<&str>) -> Result<Self, String> {
        match s.map(|s| s.trim().to_ascii_lowercase()).as_deref() {
            None | Some("") | Some("auto") => Ok(Self::Auto),
            Some("webgpu") => Ok(Self::WebGpu),
            Some("webgl") | Some("webgl2") | Some("gl") => Ok(Self::WebGl),
            Some(other) => Err(format!(
                "unknown backend '{other}' (expected auto, webgpu or webgl)"
            )),
        }
    }
}

#[repr(C)]
#[derive(Clone, Copy)]
struct Globals {
    view_proj: [[f32; 4]; 4],
    light_dir: [f32; 4],
    eye: [f32; 4],
    background: [f32; 4],
}

pub struct Renderer {
    canvas: HtmlCanvasElement,
    surface: wgpu::Surface<'static>,
    device: wgpu::Device,
    queue: wgpu::Queue,
    config: wgpu::SurfaceConfiguration,
    depth_view: wgpu::TextureView,
    mesh_pipeline: wgpu::RenderPipeline,
    grid_pipeline: wgpu::RenderPipeline,
    overlay_pipeline: wgpu::RenderPipeline,
    overlay_buf: wgpu::Buffer,
    overlay_count: u32,
    globals_buf: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    mesh_buf: wgpu::Buffer,
    /// The vertex range of each draw of the robot; draw k is placed by the
    /// k-th block of poses.
    mesh_draws: Vec<std::ops::Range<u32>>,
    poses_layout: wgpu::BindGroupLayout,
    poses_buf: wgpu::Buffer,
    poses_bind_group: wgpu::BindGroup,
    grid_buf: wgpu::Buffer,
    grid_count: u32,
    grid_layout: GridLayout,
    /// The major cell the grid is built around, and its vertices (kept to
    /// rebuild without allocating when the view moves to another cell).
    grid_centre: [i32; 2],
    grid_vertices: Vec<LineVertex>,
    srgb_target: bool,
    backend: &'static str,
    max_dim: u32,
}

fn err(msg: impl std::fmt::Display) -> JsValue {
    js_sys::Error::new(&msg.to_string()).into()
}

fn has_navigator_gpu() -> bool {
    let Some(window) = web_sys::window() else {
        return false;
    };
    js_sys::Reflect::get(&window.navigator(), &JsValue::from_str("gpu"))
        .map(|g| !g.is_undefined() && !g.is_null())
        .unwrap_or(false)
}

fn instance(backends: wgpu::Backends) -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = backends;
    wgpu::Instance::new(desc)
}

/// A WebGPU instance and adapter, found without touching the canvas (a canvas
/// that once gave a "webgpu" context can no longer give a "webgl2" one).
async fn webgpu_adapter() -> Result<(wgpu::Instance, wgpu::Adapter), String> {
    if !has_navigator_gpu() {
        return Err("this browser has no navigator.gpu (WebGPU)".into());
    }
    let instance = instance(wgpu::Backends::BROWSER_WEBGPU);
    let adapter = instance
        .request_adapter(&wgpu::RequestAdapterOptions::default())
        .await
        .map_err(|e| format!("navigator.gpu gave no WebGPU adapter: {e}"))?;
    Ok((instance, adapter))
}

fn depth_view(device: &wgpu::Device, width: u32, height: u32) -> wgpu::TextureView {
    device
        .create_texture(&wgpu::TextureDescriptor {
            label: Some("depth"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        })
        .create_view(&wgpu::TextureViewDescriptor::default())
}

/// A uniform buffer of `blocks` blocks of visual poses, and its bind group
/// (one block seen at a time, at a dynamic offset).
fn pose_blocks(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    blocks: u64,
) -> (wgpu::Buffer, wgpu::BindGroup) {
    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("poses"),
        size: blocks * POSE_BLOCK_BYTES,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("poses"),
        layout,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                buffer: &buffer,
                offset: 0,
                size: wgpu::BufferSize::new(POSE_BLOCK_BYTES),
            }),
        }],
    });
    (buffer, bind_group)
}

/// The layout of one uniform buffer at binding 0, seen by `visibility`;
/// with a `block` size, bound at a dynamic offset one block at a time.
fn uniform_layout(
    device: &wgpu::Device,
    label: &str,
    visibility: wgpu::ShaderStages,
    block: Option<wgpu::BufferSize>,
) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: block.is_some(),
                min_binding_size: block,
            },
            count: None,
        }],
    })
}

/// A vertex buffer of `size` bytes that writes can fill.
fn vertex_buffer(device: &wgpu::Device, label: &str, size: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// Writes `bytes` to the start of `buffer`, first replacing it by one of the
/// next power-of-two size when they do not fit.
fn write_vertices(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    buffer: &mut wgpu::Buffer,
    label: &str,
    bytes: &[u8],
) {
    if bytes.len() as u64 > buffer.size() {
        *buffer = vertex_buffer(device, label, (bytes.len() as u64).next_power_of_two());
    }
    if !bytes.is_empty() {
        queue.write_buffer(buffer, 0, bytes);
    }
}

#[allow(clippy::too_many_arguments)]
fn pipeline(
    device: &wgpu::Device,
    layout: &wgpu::PipelineLayout,
    label: &str,
    source: &str,
    attributes: &[wgpu::VertexAttribute],
    stride: usize,
    topology: wgpu::PrimitiveTopology,
    cull_mode: Option<wgpu::Face>,
    format: wgpu::TextureFormat,
    depth_test: bool,
) -> wgpu::RenderPipeline {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: stride as wgpu::BufferAddress,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes,
            })],
        },
        primitive: wgpu::PrimitiveState {
            topology,
            cull_mode,
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(depth_test),
            depth_compare: Some(if depth_test {
                wgpu::CompareFunction::LessEqual
            } else {
                wgpu::CompareFunction::Always
            }),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs_main"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

impl Renderer {
    pub async fn new(canvas: HtmlCanvasElement, choice: BackendChoice) -> Result<Self, JsValue> {
        let width = canvas.width().max(1);
        let height = canvas.height().max(1);

        // WebGPU first (unless WebGL is asked for), then WebGL2.
        let webgpu = match choice {
            BackendChoice::WebGl => None,
            BackendChoice::WebGpu => Some(webgpu_adapter().await.map_err(err)?),
            BackendChoice::Auto => match webgpu_adapter().await {
                Ok(x) => Some(x),
                Err(e) => {
                    web_sys::console::info_1(&format!("quadcore: {e}; using WebGL2").into());
                    None
                }
            },
        };
        let (surface, adapter, backend) = match webgpu {
            Some((instance, adapter)) => {
                let surface = instance
                    .create_surface(wgpu::SurfaceTarget::Canvas(canvas.clone()))
                    .map_err(|e| err(format!("WebGPU surface: {e}")))?;
                (surface, adapter, "webgpu")
            }
            None => {
                let instance = instance(wgpu::Backends::GL);
                let surface = instance
                    .create_surface(wgpu::SurfaceTarget::Canvas(canvas.clone()))
                    .map_err(|e| err(format!("WebGL2 surface: {e}")))?;
                let adapter = instance
                    .request_adapter(&wgpu::RequestAdapterOptions {
                        compatible_surface: Some(&surface),
                        ..Default::default()
                    })
                    .await
                    .map_err(|e| err(format!("no WebGL2 adapter: {e}")))?;
                (surface, adapter, "webgl2")
            }
        };

        let required_limits = if backend == "webgl2" {
            wgpu::Limits::downlevel_webgl2_defaults().using_resolution(adapter.limits())
        } else {
            wgpu::Limits::default().using_resolution(adapter.limits())
        };
        let max_dim = required_limits.max_texture_dimension_2d;
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("quadcore"),
                required_features: wgpu::Features::empty(),
                required_limits,
                experimental_features: wgpu::ExperimentalFeatures::disabled(),
                memory_hints: wgpu::MemoryHints::Performance,
                trace: wgpu::Trace::Off,
            })
            .await
            .map_err(|e| err(format!("{backend} device: {e}")))?;

        // One colour format on every backend: prefer a non-sRGB (display-
        // referred) one; with an sRGB one the shaders linearise their output.
        let caps = surface.get_capabilities(&adapter);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| !f.is_srgb())
            .or_else(|| caps.formats.first().copied())
            .ok_or_else(|| err("the surface supports no colour format"))?;
        let alpha_mode = if caps.alpha_modes.contains(&wgpu::CompositeAlphaMode::Opaque) {
            wgpu::CompositeAlphaMode::Opaque
        } else {
            caps.alpha_modes
                .first()
                .copied()
                .unwrap_or(wgpu::CompositeAlphaMode::Auto)
        };
        let (width, height) = (width.min(max_dim), height.min(max_dim));
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            color_space: wgpu::SurfaceColorSpace::Auto,
            width,
            height,
            present_mode: wgpu::PresentMode::Fifo,
            desired_maximum_frame_latency: 2,
            alpha_mode,
            view_formats: vec![],
        };
        surface.configure(&device, &config);

        let globals_buf = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bgl = uniform_layout(
            &device,
            "globals",
            wgpu::ShaderStages::VERTEX_FRAGMENT,
            None,
        );
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("globals"),
            layout: &bgl,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: globals_buf.as_entire_binding(),
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("scene"),
            bind_group_layouts: &[Some(&bgl)],
            immediate_size: 0,
        });
        // The robot's visual poses: one block per draw, chosen by a dynamic offset.
        let poses_layout = uniform_layout(
            &device,
            "poses",
            wgpu::ShaderStages::VERTEX,
            wgpu::BufferSize::new(POSE_BLOCK_BYTES),
        );
        let (poses_buf, poses_bind_group) = pose_blocks(&device, &poses_layout, 1);
        let mesh_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("robot"),
            bind_group_layouts: &[Some(&bgl), Some(&poses_layout)],
            immediate_size: 0,
        });
        let mesh_pipeline = pipeline(
            &device,
            &mesh_layout,
            "mesh",
            include_str!("../../shaders/mesh.wgsl"),
            &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4, 3 => Uint32],
            RobotVertex::SIZE,
            wgpu::PrimitiveTopology::TriangleList,
            // The robot's primitives are closed and wound outwards (tested in
            // scene.rs): their back faces are hidden, and skipping them halves
            // the pixels a CPU rasteriser shades.
            Some(wgpu::Face::Back),
            format,
            true,
        );
        // The grid's lines and the overlays' camera-facing ribbons: both
        // flat-coloured line vertices; the overlays drawn over the scene
        // (no depth test).
        let line_pipeline = |label, topology, depth_test| {
            pipeline(
                &device,
                &layout,
                label,
                include_str!("../../shaders/grid.wgsl"),
                &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x4],
                LineVertex::SIZE,
                topology,
                None,
                format,
                depth_test,
            )
        };
        let grid_pipeline = line_pipeline("grid", wgpu::PrimitiveTopology::LineList, true);
        let overlay_pipeline =
            line_pipeline("overlay", wgpu::PrimitiveTopology::TriangleList, false);
        let overlay_buf = vertex_buffer(&device, "overlay", (LineVertex::SIZE * 8192) as u64);

        let grid_layout = GridLayout::default();
        let grid_centre = [0, 0];
        let mut grid = Vec::new();
        grid_layout.lines(grid_centre, &mut grid);
        let grid_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("grid"),
            contents: as_bytes(&grid),
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        });
        let mesh_buf = vertex_buffer(&device, "robot", (RobotVertex::SIZE * 4096) as u64);
        let depth_view = depth_view(&device, width, height);

        Ok(Self {
            canvas,
            surface,
            device,
            queue,
            config,
            depth_view,
            mesh_pipeline,
            grid_pipeline,
            overlay_pipeline,
            overlay_buf,
            overlay_count: 0,
            globals_buf,
            bind_group,
            mesh_buf,
            mesh_draws: Vec::new(),
            poses_layout,
            poses_buf,
            poses_bind_group,
            grid_buf,
            grid_count: grid.len() as u32,
            grid_layout,
            grid_centre,
            grid_vertices: grid,
            srgb_target: format.is_srgb(),
            backend,
            max_dim,
        })
    }

    /// "webgpu" or "webgl2".
    pub fn backend(&self) -> &'static str {
        self.backend
    }

    pub fn size(&self) -> (u32, u32) {
        (self.config.width, self.config.height)
    }

    /// The canvas's height in CSS pixels (the drawing buffer's before layout).
    pub fn css_height(&self) -> f32 {
        match self.canvas.client_height() {
            h if h > 0 => h as f32,
            _ => self.config.height as f32,
        }
    }

    /// Resizes the canvas drawing buffer and the swap chain (pixels).
    pub fn resize(&mut self, width: u32, height: u32) {
        let (w, h) = (width.clamp(1, self.max_dim), height.clamp(1, self.max_dim));
        if (w, h) == (self.config.width, self.config.height) {
            return;
        }
        self.canvas.set_width(w);
        self.canvas.set_height(h);
        self.config.width = w;
        self.config.height = h;
        self.surface.configure(&self.device, &self.config);
        self.depth_view = depth_view(&self.device, w, h);
    }

    /// Replaces the robot's mesh (a new model); its poses come each frame
    /// from [`Self::upload_poses`].
    pub fn upload_robot(&mut self, mesh: &RobotMesh) {
        let bytes = as_bytes(&mesh.vertices);
        write_vertices(
            &self.device,
            &self.queue,
            &mut self.mesh_buf,
            "robot",
            bytes,
        );
        let blocks = mesh.draws.len().max(1) as u64;
        if blocks * POSE_BLOCK_BYTES > self.poses_buf.size() {
            (self.poses_buf, self.poses_bind_group) =
                pose_blocks(&self.device, &self.poses_layout, blocks);
        }
        self.mesh_draws.clone_from(&mesh.draws);
    }

    /// The world pose of every visual, in visual order, for the next frame.
    pub fn upload_poses(&mut self, poses: &[PoseMatrix]) {
        let room = (self.poses_buf.size() / POSE_BLOCK_BYTES) as usize * VISUALS_PER_DRAW;
        let poses = &poses[..poses.len().min(room)];
        if !poses.is_empty() {
            self.queue.write_buffer(&self.poses_buf, 0, as_bytes(poses));
        }
    }

    /// Replaces the overlay triangles (flat colour, drawn over the scene).
    pub fn upload_overlay(&mut self, vertices: &[LineVertex]) {
        let bytes = as_bytes(vertices);
        write_vertices(
            &self.device,
            &self.queue,
            &mut self.overlay_buf,
            "overlay",
            bytes,
        );
        self.overlay_count = vertices.len() as u32;
    }

    /// Keeps the ground grid around the world point `(x, y)` (the view's
    /// target): rebuilt only when that point moves to another major cell.
    pub fn centre_grid(&mut self, x: f32, y: f32) {
        let centre = self.grid_layout.cell_of(x, y);
        if centre == self.grid_centre {
            return;
        }
        self.grid_centre = centre;
        self.grid_layout.lines(centre, &mut self.grid_vertices);
        self.queue
            .write_buffer(&self.grid_buf, 0, as_bytes(&self.grid_vertices));
    }

    /// Draws one frame with the given camera.
    pub fn render(&mut self, view_proj: Mat4, eye: Vec3) {
        let light = Vec3::new(0.45, 0.75, 0.95).normalize();
        let srgb = if self.srgb_target { 1.0 } else { 0.0 };
        let globals = Globals {
            view_proj: view_proj.to_cols_array_2d(),
            light_dir: [light.x, light.y, light.z, 0.0],
            eye: [eye.x, eye.y, eye.z, srgb],
            background: [BACKGROUND[0], BACKGROUND[1], BACKGROUND[2], GRID_FADE],
        };
        self.queue
            .write_buffer(&self.globals_buf, 0, as_bytes(&[globals]));

        let frame = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.surface.configure(&self.device, &self.config);
                return;
            }
            _ => return,
        };
        let view = frame
            .texture
            .create_view(&wgpu::TextureViewDescriptor::default());
        let bg = BACKGROUND.map(|c| {
            if self.srgb_target {
                (c as f64).powf(2.2)
            } else {
                c as f64
            }
        });
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("frame"),
            });
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("scene"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: bg[0],
                            g: bg[1],
                            b: bg[2],
                            a: 1.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.depth_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.bind_group, &[]);
            pass.set_pipeline(&self.grid_pipeline);
            pass.set_vertex_buffer(0, self.grid_buf.slice(..));
            pass.draw(0..self.grid_count, 0..1);
            if !self.mesh_draws.is_empty() {
                pass.set_pipeline(&self.mesh_pipeline);
                pass.set_vertex_buffer(0, self.mesh_buf.slice(..));
                for (k, draw) in self.mesh_draws.iter().enumerate() {
                    let offset = k as u32 * POSE_BLOCK_BYTES as u32;
                    pass.set_bind_group(1, &self.poses_bind_group, &[offset]);
                    pass.draw(draw.clone(), 0..1);
                }
            }
            if self.overlay_count > 0 {
                pass.set_pipeline(&self.overlay_pipeline);
                pass.set_vertex_buffer(0, self.overlay_buf.slice(..));
                pass.draw(0..self.overlay_count, 0..1);
            }
        }
        self.queue.submit([encoder.finish()]);
        self.queue.present(frame);
    }
}
