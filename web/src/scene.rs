//! Platform-independent scene building: triangle meshes for the URDF
//! primitives, the robot's mesh and the poses that place it, the ground grid
//! and the orbit camera. Everything here compiles and is tested natively; the
//! wgpu renderer in `render.rs` only uploads what this module produces.

use glam::{Mat4, Vec3};
use quadcore::model::spatial::Pose;
use quadcore::model::{forward_kinematics, Data, Quadruped, Shape};

/// A robot vertex placed in the world: what `shaders/mesh.wgsl` computes
/// from a [`RobotVertex`] and its visual's pose, done on the CPU for bounds
/// and tests.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshVertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub color: [f32; 4],
}

/// One vertex of the lit mesh pipeline (matches `shaders/mesh.wgsl`), in the
/// frame of the visual it belongs to. The GPU places it with that visual's
/// pose, so a frame uploads one matrix per visual rather than every vertex
/// (9,540 of them, 380 kB, for the default robot).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotVertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub color: [f32; 4],
    /// Index of the visual's pose within its draw's block of poses.
    pub visual: u32,
}

impl RobotVertex {
    /// Size in bytes of one vertex in the vertex buffer.
    pub const SIZE: usize = std::mem::size_of::<RobotVertex>();
}

/// Visuals placed by one draw: 256 poses of 64 bytes fill the 16 KiB uniform
/// block every WebGL2 implementation offers. A robot with more visuals is
/// drawn in several draws.
pub const VISUALS_PER_DRAW: usize = 256;

/// A rigid pose as a column-major 4x4 matrix (WGSL's `mat4x4<f32>` layout).
pub type PoseMatrix = [[f32; 4]; 4];

/// The column-major matrix of `pose`.
pub fn pose_matrix(pose: &Pose) -> PoseMatrix {
    let r = &pose.rot;
    let t = &pose.trans;
    let col = |j: usize| [r[(0, j)] as f32, r[(1, j)] as f32, r[(2, j)] as f32, 0.0];
    [
        col(0),
        col(1),
        col(2),
        [t.x as f32, t.y as f32, t.z as f32, 1.0],
    ]
}

/// `m * (v, w)`: a point (`w` = 1) or a direction (`w` = 0) placed by `m`,
/// as the mesh shader does it.
pub fn place(m: &PoseMatrix, v: [f32; 3], w: f32) -> Vec3 {
    let c = |j: usize| Vec3::new(m[j][0], m[j][1], m[j][2]);
    c(0) * v[0] + c(1) * v[1] + c(2) * v[2] + c(3) * w
}

/// The robot's triangles, each vertex in its visual's frame, and the vertex
/// range of each draw ([`VISUALS_PER_DRAW`] visuals each, in order).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RobotMesh {
    pub vertices: Vec<RobotVertex>,
    pub draws: Vec<std::ops::Range<u32>>,
}

impl RobotMesh {
    /// The mesh of `visuals`, each shape meshed by [`shape_mesh`].
    pub fn new(visuals: &[quadcore::model::Geometry]) -> Self {
        let mut vertices = Vec::new();
        let mut draws = Vec::new();
        for chunk in visuals.chunks(VISUALS_PER_DRAW) {
            let start = vertices.len() as u32;
            for (i, g) in chunk.iter().enumerate() {
                vertices.extend(shape_mesh(&g.shape).iter().map(|v| RobotVertex {
                    position: v.position.to_array(),
                    normal: v.normal.to_array(),
                    color: g.color,
                    visual: i as u32,
                }));
            }
            draws.push(start..vertices.len() as u32);
        }
        Self { vertices, draws }
    }
}

/// One vertex of the grid line pipeline (matches `shaders/grid.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineVertex {
    pub position: [f32; 3],
    pub color: [f32; 4],
}

impl LineVertex {
    pub const SIZE: usize = std::mem::size_of::<LineVertex>();
}

/// Views a slice of plain `#[repr(C)]` vertices or matrices as bytes for upload.
pub fn as_bytes<T: Copy>(v: &[T]) -> &[u8] {
    // SAFETY: the types uploaded are `#[repr(C)]` aggregates of 4-byte f32 and
    // u32 fields with no padding, so every byte is initialised; the length
    // covers exactly the slice.
    unsafe { std::slice::from_raw_parts(v.as_ptr() as *const u8, std::mem::size_of_val(v)) }
}

/// A vertex in a primitive's local frame, before placement and colouring.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalVertex {
    pub position: Vec3,
    pub normal: Vec3,
}

fn lv(position: Vec3, normal: Vec3) -> LocalVertex {
    LocalVertex { position, normal }
}

/// Segments around the circumference of cylinders, capsules and spheres.
pub const ROUND_SEGMENTS: usize = 24;
/// Latitude rings of a sphere (a capsule uses half of them per cap).
pub const SPHERE_RINGS: usize = 12;

/// An axis-aligned box centred on the origin, as a non-indexed triangle list
/// (6 faces x 2 triangles x 3 vertices = 36).
pub fn box_mesh(size: [f64; 3]) -> Vec<LocalVertex> {
    let h = Vec3::new(size[0] as f32, size[1] as f32, size[2] as f32) * 0.5;
    let mut out = Vec::with_capacity(36);
    // Each face: normal axis n, and two tangents (u, v) with u x v = n.
    let faces = [
        (Vec3::X, Vec3::Y, Vec3::Z),
        (Vec3::NEG_X, Vec3::Z, Vec3::Y),
        (Vec3::Y, Vec3::Z, Vec3::X),
        (Vec3::NEG_Y, Vec3::X, Vec3::Z),
        (Vec3::Z, Vec3::X, Vec3::Y),
        (Vec3::NEG_Z, Vec3::Y, Vec3::X),
    ];
    for (n, u, v) in faces {
        let c = n * h;
        let du = u * h;
        let dv = v * h;
        let p = [c - du - dv, c + du - dv, c + du + dv, c - du + dv];
        for i in [0, 1, 2, 0, 2, 3] {
            out.push(lv(p[i], n));
        }
    }
    out
}

/// A cylinder along local z, centred on the origin (URDF convention), with
/// smooth sides and flat caps: `12 * segments` vertices.
pub fn cylinder_mesh(radius: f64, length: f64, segments: usize) -> Vec<LocalVertex> {
    let r = radius as f32;
    let hz = length as f32 * 0.5;
    let ring = |k: usize| {
        let a = k as f32 / segments as f32 * std::f32::consts::TAU;
        Vec3::new(a.cos(), a.sin(), 0.0)
    };
    let mut out = Vec::with_capacity(12 * segments);
    for k in 0..segments {
        let (d0, d1) = (ring(k), ring(k + 1));
        let (b0, b1) = (d0 * r - Vec3::Z * hz, d1 * r - Vec3::Z * hz);
        let (t0, t1) = (d0 * r + Vec3::Z * hz, d1 * r + Vec3::Z * hz);
        // Side (two triangles, counter-clockwise seen from outside).
        out.extend([lv(b0, d0), lv(b1, d1), lv(t1, d1)]);
        out.extend([lv(b0, d0), lv(t1, d1), lv(t0, d0)]);
        // Caps.
        out.extend([lv(Vec3::Z * hz, Vec3::Z), lv(t0, Vec3::Z), lv(t1, Vec3::Z)]);
        out.extend([
            lv(-Vec3::Z * hz, Vec3::NEG_Z),
            lv(b1, Vec3::NEG_Z),
            lv(b0, Vec3::NEG_Z),
        ]);
    }
    out
}

/// Part of a UV sphere between polar angles `theta0..theta1` (0 = +z pole),
/// shifted by `offset` along z. Quads touching a pole still emit two triangles
/// (one degenerate), so the count is `6 * rings * segments`.
fn sphere_band(
    radius: f32,
    offset: f32,
    theta0: f32,
    theta1: f32,
    rings: usize,
    segments: usize,
    out: &mut Vec<LocalVertex>,
) {
    let dir = |i: usize, k: usize| {
        let t = theta0 + (theta1 - theta0) * i as f32 / rings as f32;
        let a = k as f32 / segments as f32 * std::f32::consts::TAU;
        Vec3::new(t.sin() * a.cos(), t.sin() * a.sin(), t.cos())
    };
    let v = |i: usize, k: usize| {
        let d = dir(i, k);
        lv(d * radius + Vec3::Z * offset, d)
    };
    for i in 0..rings {
        for k in 0..segments {
            let (a, b, c, d) = (v(i, k), v(i + 1, k), v(i + 1, k + 1), v(i, k + 1));
            out.extend([a, b, c, a, c, d]);
        }
    }
}

/// A UV sphere centred on the origin: `6 * rings * segments` vertices.
pub fn sphere_mesh(radius: f64, rings: usize, segments: usize) -> Vec<LocalVertex> {
    let mut out = Vec::with_capacity(6 * rings * segments);
    sphere_band(
        radius as f32,
        0.0,
        0.0,
        std::f32::consts::PI,
        rings,
        segments,
        &mut out,
    );
    out
}

/// A capsule along local z: a cylinder of `length` with hemispherical caps.
pub fn capsule_mesh(radius: f64, length: f64, segments: usize) -> Vec<LocalVertex> {
    let half_rings = SPHERE_RINGS / 2;
    let r = radius as f32;
    let hz = length as f32 * 0.5;
    let mut out: Vec<LocalVertex> = cylinder_mesh(radius, length, segments)
        .into_iter()
        .filter(|v| v.normal.z.abs() < 0.5) // keep the side, drop the flat caps
        .collect();
    let half_pi = std::f32::consts::FRAC_PI_2;
    sphere_band(r, hz, 0.0, half_pi, half_rings, segments, &mut out);
    sphere_band(
        r,
        -hz,
        half_pi,
        std::f32::consts::PI,
        half_rings,
        segments,
        &mut out,
    );
    out
}

/// What the view draws of a robot, one entry per drawn piece: its visuals,
/// except that a body's mesh visuals, whose files a URDF does not carry, are
/// stood in for by
/// the body's primitive collision shapes in the visual's colour, or where it has
/// none (Solo-12, Go2), by a capsule to each child joint and to the foot, the
/// base by a box over its hips.
pub fn drawn_geometry(robot: &Quadruped) -> Vec<quadcore::model::Geometry> {
    let model = &robot.model;
    let mut out = Vec::with_capacity(model.visuals.len());
    let mut stood_in = vec![false; model.bodies.len()];
    for g in &model.visuals {
        if !matches!(g.shape, Shape::Mesh { .. }) {
            out.push(g.clone());
        } else if !std::mem::replace(&mut stood_in[g.body], true) {
            stand_ins(robot, g, &mut out);
        }
    }
    out
}

/// The pieces drawn for the mesh visual `mesh` (the first of its body), in
/// its colour: see [`drawn_geometry`].
fn stand_ins(
    robot: &Quadruped,
    mesh: &quadcore::model::Geometry,
    out: &mut Vec<quadcore::model::Geometry>,
) {
    use quadcore::model::spatial::{Mat3, Vec3 as V3};
    use quadcore::model::Geometry;
    let model = &robot.model;
    let b = mesh.body;
    let piece = |placement: Pose, shape: Shape| Geometry {
        placement,
        shape,
        ..mesh.clone()
    };
    let before = out.len();
    out.extend(
        model
            .collisions
            .iter()
            .filter(|g| g.body == b && !matches!(g.shape, Shape::Mesh { .. }))
            .map(|g| piece(g.placement, g.shape.clone())),
    );
    if out.len() > before {
        return;
    }
    // Where the body ends: its children's joints, and the foot it carries
    // (true: a foot, which the bone's round end should touch, not pass).
    let ends: Vec<(V3, bool)> = (1..model.bodies.len())
        .filter(|&c| model.bodies[c].parent == b)
        .map(|c| (model.bodies[c].placement.trans, false))
        .chain(
            robot
                .legs
                .iter()
                .filter(|l| l.foot_body == b)
                .map(|l| (l.foot_offset, true)),
        )
        .filter(|(p, _)| p.norm() > 1e-3)
        .collect();
    let reach = ends.iter().map(|(p, _)| p.norm()).fold(0.0, f64::max);
    let radius = (0.12 * reach).clamp(0.012, 0.04);
    if b == 0 && ends.len() >= 2 {
        let (mut lo, mut hi) = (ends[0].0, ends[0].0);
        for (p, _) in &ends {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let size = hi - lo;
        let thick = (0.3 * size.x.min(size.y)).max(0.05);
        out.push(piece(
            Pose::new(Mat3::identity(), 0.5 * (lo + hi)),
            Shape::Box {
                size: [size.x.max(0.05), size.y.max(0.05), size.z.max(thick)],
            },
        ));
    } else if ends.is_empty() {
        out.push(piece(Pose::IDENTITY, Shape::Sphere { radius }));
    } else {
        for (end, foot) in ends {
            let p = if foot && end.norm() > 2.0 * radius {
                end - radius * end.normalize()
            } else {
                end
            };
            // The capsule's axis (z) turned onto the bone; a bone straight
            // down turns z by half a turn about x.
            let rot = nalgebra::Rotation3::rotation_between(&V3::z(), &p.normalize())
                .map(|r| *r.matrix())
                .unwrap_or_else(|| Mat3::from_diagonal(&V3::new(1.0, -1.0, -1.0)));
            out.push(piece(
                Pose::new(rot, 0.5 * p),
                Shape::Capsule {
                    radius,
                    length: p.norm(),
                },
            ));
        }
    }
}

/// Triangles for one URDF shape in its own frame. Meshes are not loaded
/// ([`drawn_geometry`] stands in for them): one given here gets a small
/// placeholder cube, so that it is seen where it would be.
pub fn shape_mesh(shape: &Shape) -> Vec<LocalVertex> {
    match shape {
        Shape::Box { size } => box_mesh(*size),
        Shape::Cylinder { radius, length } => cylinder_mesh(*radius, *length, ROUND_SEGMENTS),
        Shape::Capsule { radius, length } => capsule_mesh(*radius, *length, ROUND_SEGMENTS),
        Shape::Sphere { radius } => sphere_mesh(*radius, SPHERE_RINGS, ROUND_SEGMENTS),
        Shape::Mesh { .. } => box_mesh([0.04, 0.04, 0.04]),
    }
}

/// The ground grid's extent, which moves with the view: dense minor lines
/// near the view's centre, major lines out to where they have faded.
///
/// Drawn as lines rather than as a ground plane shaded per pixel: a CPU
/// rasteriser (SwiftShader: headless Chromium, machines without a GPU) pays
/// per pixel, and a shaded plane would cover half a million pixels of a
/// 960x640 view where the lines cover a few tens of thousands. (The number
/// of pieces hardly matters: a tenth of these cost the same, within noise.)
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridLayout {
    /// Distance between minor lines, metres.
    pub spacing: f32,
    /// Minor cells per major cell.
    pub per_major: i32,
    /// Half-width of the minor lines' square, in major cells.
    pub minor_half: i32,
    /// Half-width of the major lines' square, in major cells.
    pub major_half: i32,
}

impl Default for GridLayout {
    /// 0.25 m cells within 4 m of the centre, 1 m cells out to 14 m (where
    /// the renderer's distance fade has reached the background).
    fn default() -> Self {
        Self {
            spacing: 0.25,
            per_major: 4,
            minor_half: 4,
            major_half: 14,
        }
    }
}

impl GridLayout {
    /// Length of a major cell, metres.
    pub fn major_spacing(&self) -> f32 {
        self.spacing * self.per_major as f32
    }

    /// The major cell under a world point: the grid's centre for a view of it.
    pub fn cell_of(&self, x: f32, y: f32) -> [i32; 2] {
        let m = self.major_spacing();
        let cell = |v: f32| {
            let c = (v / m).round();
            // A non-finite or absurd target keeps the grid at the origin.
            if c.is_finite() && c.abs() < 1e6 {
                c as i32
            } else {
                0
            }
        };
        [cell(x), cell(y)]
    }

    /// Vertices (two per piece) of the grid, wherever its centre.
    pub fn vertex_count(&self) -> usize {
        let n_major = 2 * self.major_half + 1;
        let n_minor = 2 * self.minor_half * (self.per_major - 1);
        let pieces = n_major * 2 * self.major_half + n_minor * 2 * self.minor_half;
        (2 * 2 * pieces) as usize
    }

    /// The grid at z = 0 around major cell `centre`, into `out` (cleared):
    /// darker major lines, the world's x and y axes red and green.
    ///
    /// Each line is split into pieces one major cell long: long lines that
    /// reach behind the camera get dropped by some rasterisers (SwiftShader,
    /// in both its WebGL and WebGPU paths), short pieces are clipped correctly.
    pub fn lines(&self, centre: [i32; 2], out: &mut Vec<LineVertex>) {
        const MINOR: [f32; 4] = [0.66, 0.69, 0.74, 1.0];
        const MAJOR: [f32; 4] = [0.50, 0.53, 0.59, 1.0];
        const X_AXIS: [f32; 4] = [0.80, 0.25, 0.25, 1.0];
        const Y_AXIS: [f32; 4] = [0.25, 0.65, 0.30, 1.0];
        out.clear();
        out.reserve(self.vertex_count());
        let pm = self.per_major;
        let (s, m) = (self.spacing, self.major_spacing());
        // Lines along `axis` (0: along x, 1: along y) at minor index `i` of the
        // other coordinate, relative to the centre, spanning +-`half` majors.
        let line = |axis: usize, i: i32, half: i32, out: &mut Vec<LineVertex>| {
            let world = centre[1 - axis] * pm + i;
            let color = if world == 0 {
                [X_AXIS, Y_AXIS][axis]
            } else if world.rem_euclid(pm) == 0 {
                MAJOR
            } else {
                MINOR
            };
            let across = world as f32 * s;
            for k in -half..half {
                for along in [
                    (centre[axis] + k) as f32 * m,
                    (centre[axis] + k + 1) as f32 * m,
                ] {
                    let mut p = [0.0; 3];
                    p[axis] = along;
                    p[1 - axis] = across;
                    out.push(LineVertex { position: p, color });
                }
            }
        };
        for axis in 0..2 {
            for j in -self.major_half..=self.major_half {
                line(axis, j * pm, self.major_half, out);
            }
            for i in -self.minor_half * pm..=self.minor_half * pm {
                if i.rem_euclid(pm) != 0 {
                    line(axis, i, self.minor_half, out);
                }
            }
        }
    }
}

/// Turns world-space segments into camera-facing ribbons (two triangles each,
/// for the flat-coloured overlay pipeline). `width` is the world width of a
/// segment of relative width 1 at distance 1 from the eye, so lines keep about
/// the same width on screen at every zoom.
pub fn ribbons(
    segments: &[crate::designer::Segment],
    eye: Vec3,
    width: f32,
    out: &mut Vec<LineVertex>,
) {
    out.clear();
    out.reserve(segments.len() * 6);
    for s in segments {
        let (a, b) = (Vec3::from(s.a), Vec3::from(s.b));
        let d = b - a;
        if d.length_squared() < 1e-12 {
            continue;
        }
        let mid = 0.5 * (a + b);
        let to_eye = eye - mid;
        let mut side = d.cross(to_eye).normalize_or_zero();
        if side == Vec3::ZERO {
            side = d.any_orthonormal_vector();
        }
        let w = 0.5 * width * s.width * to_eye.length().max(0.05);
        let o = side * w;
        let v = |p: Vec3| LineVertex {
            position: p.to_array(),
            color: s.color,
        };
        out.extend([v(a - o), v(a + o), v(b + o), v(a - o), v(b + o), v(b - o)]);
    }
}

/// Axis-aligned bounds of `vertices` (both zero when empty).
pub fn bounds(vertices: &[MeshVertex]) -> (Vec3, Vec3) {
    if vertices.is_empty() {
        return (Vec3::ZERO, Vec3::ZERO);
    }
    vertices.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(lo, hi), v| {
            let p = Vec3::from(v.position);
            (lo.min(p), hi.max(p))
        },
    )
}

/// Orbit camera around a target point, z up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCamera {
    pub target: Vec3,
    /// Azimuth from +x towards +y, radians.
    pub yaw: f32,
    /// Elevation above the xy plane, radians.
    pub pitch: f32,
    pub distance: f32,
    /// Vertical field of view, radians.
    pub fov_y: f32,
    pub near: f32,
    pub far: f32,
}

impl Default for OrbitCamera {
    /// Front-left-above view of a robot whose front is +x and left is +y.
    fn default() -> Self {
        Self {
            target: Vec3::new(0.0, 0.0, 0.35),
            yaw: 40f32.to_radians(),
            pitch: 22f32.to_radians(),
            distance: 2.4,
            fov_y: 45f32.to_radians(),
            near: 0.02,
            far: 100.0,
        }
    }
}

impl OrbitCamera {
    pub const MIN_PITCH: f32 = -0.2;
    pub const MAX_PITCH: f32 = 1.5;
    pub const MIN_DISTANCE: f32 = 0.3;
    pub const MAX_DISTANCE: f32 = 30.0;

    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * Vec3::new(cp * cy, cp * sy, sp)
    }

    pub fn view(&self) -> Mat4 {
        glam::camera::rh::view::look_at_mat4(self.eye(), self.target, Vec3::Z)
    }

    /// Perspective projection with depth in `[0, 1]` (wgpu convention).
    pub fn projection(&self, aspect: f32) -> Mat4 {
        glam::camera::rh::proj::directx::perspective(
            self.fov_y,
            aspect.max(1e-3),
            self.near,
            self.far,
        )
    }

    pub fn view_projection(&self, aspect: f32) -> Mat4 {
        self.projection(aspect) * self.view()
    }

    /// Rotates by a mouse drag of `dx, dy` pixels (a non-finite drag is ignored:
    /// one NaN would lose the view for good).
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        if !(dx.is_finite() && dy.is_finite()) {
            return;
        }
        self.yaw -= dx * 0.008;
        self.pitch = (self.pitch + dy * 0.008).clamp(Self::MIN_PITCH, Self::MAX_PITCH);
    }

    /// Offset of the target for a drag of `dx, dy` pixels on a view `height`
    /// pixels tall: the ground point under the cursor follows it (in the xy plane).
    pub fn pan_offset(&self, dx: f32, dy: f32, height: f32) -> Vec3 {
        if !(dx.is_finite() && dy.is_finite() && height.is_finite()) {
            return Vec3::ZERO;
        }
        let (sy, cy) = self.yaw.sin_cos();
        // Screen right and screen up projected on the ground.
        let right = Vec3::new(-sy, cy, 0.0);
        let forward = Vec3::new(-cy, -sy, 0.0);
        let metres_per_px = 2.0 * self.distance * (0.5 * self.fov_y).tan() / height.max(1.0);
        (-dx * right + dy * forward) * metres_per_px
    }

    /// Multiplies the distance by `factor` (> 1 moves away).
    pub fn zoom(&mut self, factor: f32) {
        if factor.is_finite() && factor > 0.0 {
            self.distance = (self.distance * factor).clamp(Self::MIN_DISTANCE, Self::MAX_DISTANCE);
        }
    }
}

/// The robot being shown and its configuration.
pub struct RobotScene {
    pub robot: Quadruped,
    data: Data,
    /// Generalized position: base xyz, quaternion (w, x, y, z), joints.
    pub q: Vec<f64>,
    /// What is drawn ([`drawn_geometry`]), one pose each.
    pub drawn: Vec<quadcore::model::Geometry>,
    /// The triangles of every drawn piece, in its own frame.
    pub mesh: RobotMesh,
}

impl RobotScene {
    /// Builds the scene standing on flat ground at `joints` (the zero joint
    /// configuration clamped to the joint limits when `None` or of the wrong length).
    pub fn new(robot: Quadruped, joints: Option<&[f64]>) -> Self {
        let n = robot.model.n_joints();
        let joints: Vec<f64> = match joints {
            Some(j) if j.len() == n => j.to_vec(),
            _ => robot.model.bodies[1..]
                .iter()
                .map(|b| {
                    let (lo, hi) = (b.limits.lower, b.limits.upper);
                    if lo <= hi {
                        0f64.clamp(lo, hi)
                    } else {
                        0.0
                    }
                })
                .collect(),
        };
        let height = robot.standing_height(&joints);
        let height = if height.is_finite() { height } else { 0.5 };
        let mut q = vec![0.0, 0.0, height, 1.0, 0.0, 0.0, 0.0];
        q.extend_from_slice(&joints);
        let drawn = drawn_geometry(&robot);
        let mesh = RobotMesh::new(&drawn);
        let data = Data::new(&robot.model);
        Self {
            robot,
            data,
            q,
            drawn,
            mesh,
        }
    }

    pub fn name(&self) -> &str {
        &self.robot.model.name
    }

    pub fn mass(&self) -> f64 {
        self.robot.model.total_mass()
    }

    pub fn n_joints(&self) -> usize {
        self.robot.model.n_joints()
    }

    /// Sets the joint positions (canonical order). Errors on a wrong length.
    pub fn set_joints(&mut self, joints: &[f64]) -> Result<(), String> {
        let n = self.n_joints();
        if joints.len() != n {
            return Err(format!(
                "expected {n} joint positions, got {}",
                joints.len()
            ));
        }
        if joints.iter().any(|x| !x.is_finite()) {
            return Err("joint positions must be finite".into());
        }
        self.q[7..].copy_from_slice(joints);
        Ok(())
    }

    /// Sets the base position and orientation (quaternion w, x, y, z; normalised here).
    pub fn set_base_pose(&mut self, pose: [f64; 7]) -> Result<(), String> {
        if pose.iter().any(|x| !x.is_finite()) {
            return Err("base pose must be finite".into());
        }
        let n =
            (pose[3] * pose[3] + pose[4] * pose[4] + pose[5] * pose[5] + pose[6] * pose[6]).sqrt();
        if n < 1e-9 {
            return Err("base quaternion must be non-zero".into());
        }
        self.q[..3].copy_from_slice(&pose[..3]);
        for (qk, pk) in self.q[3..7].iter_mut().zip(&pose[3..7]) {
            *qk = pk / n;
        }
        Ok(())
    }

    /// The world pose of every drawn piece ([`Self::drawn`]) at the current
    /// configuration, into `out` (cleared; no allocation once it has grown to
    /// the piece count).
    pub fn visual_poses(&mut self, out: &mut Vec<PoseMatrix>) {
        out.clear();
        forward_kinematics(&self.robot.model, &mut self.data, &self.q);
        out.extend(
            self.drawn
                .iter()
                .map(|g| pose_matrix(&self.data.x_world[g.body].compose(&g.placement))),
        );
    }

    /// World-space triangles of every drawn piece at the current
    /// configuration (the mesh placed by [`Self::visual_poses`] on the CPU).
    pub fn build_vertices(&mut self, out: &mut Vec<MeshVertex>) {
        let mut poses = Vec::new();
        self.visual_poses(&mut poses);
        out.clear();
        for (k, draw) in self.mesh.draws.iter().enumerate() {
            let block = &poses[k * VISUALS_PER_DRAW..];
            out.extend(
                self.mesh.vertices[draw.start as usize..draw.end as usize]
                    .iter()
                    .map(|v| {
                        let m = &block[v.visual as usize];
                        MeshVertex {
                            position: place(m, v.position, 1.0).to_array(),
                            normal: place(m, v.normal, 0.0).normalize_or_zero().to_array(),
                            color: v.color,
                        }
                    }),
            );
        }
    }

    /// World position of the base origin.
    pub fn base_position(&self) -> Vec3 {
        Vec3::new(self.q[0] as f32, self.q[1] as f32, self.q[2] as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};

    fn assert_unit_normals(v: &[LocalVertex]) {
        for x in v {
            assert!(
                (x.normal.length() - 1.0).abs() < 1e-5,
                "normal {:?}",
                x.normal
            );
        }
    }

    #[test]
    fn box_has_36_vertices_with_outward_unit_normals() {
        let m = box_mesh([1.0, 2.0, 3.0]);
        assert_eq!(m.len(), 36);
        assert_unit_normals(&m);
        for v in &m {
            // Each vertex lies on the face its normal points out of.
            let half = Vec3::new(0.5, 1.0, 1.5);
            assert!((v.position.dot(v.normal) - half.dot(v.normal.abs())).abs() < 1e-6);
        }
        // Triangles wind counter-clockwise seen from outside.
        for t in m.chunks(3) {
            let n = (t[1].position - t[0].position).cross(t[2].position - t[0].position);
            assert!(n.dot(t[0].normal) > 0.0);
        }
    }

    #[test]
    fn cylinder_counts_normals_and_extent() {
        let m = cylinder_mesh(0.1, 0.5, 16);
        assert_eq!(m.len(), 12 * 16);
        assert_unit_normals(&m);
        for v in &m {
            assert!(v.position.z.abs() <= 0.25 + 1e-6);
            assert!(v.position.truncate().length() <= 0.1 + 1e-6);
        }
        for t in m.chunks(3) {
            let n = (t[1].position - t[0].position).cross(t[2].position - t[0].position);
            assert!(n.dot(t[0].normal + t[1].normal + t[2].normal) > 0.0);
        }
    }

    #[test]
    fn sphere_and_capsule_counts_and_normals() {
        let s = sphere_mesh(0.2, 8, 10);
        assert_eq!(s.len(), 6 * 8 * 10);
        assert_unit_normals(&s);
        for v in &s {
            assert!((v.position.length() - 0.2).abs() < 1e-5);
            assert!((v.position / 0.2 - v.normal).length() < 1e-4);
        }
        let c = capsule_mesh(0.05, 0.3, 12);
        assert_eq!(c.len(), 6 * 12 + 2 * 6 * (SPHERE_RINGS / 2) * 12);
        assert_unit_normals(&c);
        let top = c.iter().map(|v| v.position.z).fold(f32::MIN, f32::max);
        assert!((top - 0.2).abs() < 1e-5);
    }

    #[test]
    fn camera_maps_target_to_screen_centre() {
        let cam = OrbitCamera::default();
        for aspect in [0.5, 1.0, 16.0 / 9.0] {
            let p = cam.view_projection(aspect).project_point3(cam.target);
            assert!(p.x.abs() < 1e-5 && p.y.abs() < 1e-5, "{p:?}");
            assert!(p.z > 0.0 && p.z < 1.0, "depth {p:?}");
        }
        // The eye is front-left-above the target, and up stays up on screen.
        let e = cam.eye() - cam.target;
        assert!(e.x > 0.0 && e.y > 0.0 && e.z > 0.0);
        let up = cam
            .view_projection(1.0)
            .project_point3(cam.target + Vec3::Z * 0.1);
        assert!(up.y > 0.0);
    }

    #[test]
    fn camera_orbit_and_zoom_are_clamped() {
        let mut cam = OrbitCamera::default();
        cam.orbit(0.0, 1e6);
        assert_eq!(cam.pitch, OrbitCamera::MAX_PITCH);
        cam.zoom(1e-9);
        assert_eq!(cam.distance, OrbitCamera::MIN_DISTANCE);
        cam.zoom(f32::NAN);
        assert_eq!(cam.distance, OrbitCamera::MIN_DISTANCE);
        cam.zoom(1e9);
        assert_eq!(cam.distance, OrbitCamera::MAX_DISTANCE);
    }

    #[test]
    fn a_robot_of_primitives_is_drawn_as_its_visuals() {
        let robot = default_robot();
        let drawn = drawn_geometry(&robot);
        assert_eq!(drawn.len(), robot.model.visuals.len());
        for (d, v) in drawn.iter().zip(&robot.model.visuals) {
            assert_eq!((d.body, &d.shape, d.color), (v.body, &v.shape, v.color));
        }
    }

    #[test]
    fn a_non_finite_drag_leaves_the_camera_as_it_was() {
        let mut cam = OrbitCamera::default();
        cam.orbit(30.0, -10.0);
        let before = (cam.yaw, cam.pitch, cam.distance, cam.target);
        for (dx, dy) in [
            (f32::NAN, 0.0),
            (0.0, f32::INFINITY),
            (f32::NEG_INFINITY, 1.0),
        ] {
            cam.orbit(dx, dy);
            assert_eq!(cam.pan_offset(dx, dy, 640.0), Vec3::ZERO);
        }
        assert_eq!(cam.pan_offset(1.0, 1.0, f32::NAN), Vec3::ZERO);
        assert_eq!((cam.yaw, cam.pitch, cam.distance, cam.target), before);
        assert!(cam.view_projection(1.5).is_finite());
    }

    #[test]
    fn pan_moves_the_target_with_the_drag() {
        let cam = OrbitCamera::default();
        let o = cam.pan_offset(100.0, 0.0, 640.0);
        assert!(o.z == 0.0 && o.length() > 0.0);
        // Dragging right moves the target to the left on screen: towards -screen-x.
        let vp = cam.view_projection(1.5);
        let p = vp.project_point3(cam.target + o);
        assert!(p.x < 0.0, "{p:?}");
        let up = cam.pan_offset(0.0, 100.0, 640.0);
        let q = vp.project_point3(cam.target + up);
        assert!(q.y > 0.0, "{q:?}");
    }

    #[test]
    fn grid_surrounds_its_centre_with_axes_at_the_world_origin() {
        let layout = GridLayout {
            spacing: 0.5,
            per_major: 2,
            minor_half: 1,
            major_half: 3,
        };
        let mut g = Vec::new();
        for centre in [[0, 0], [2, -1], [-7, 5]] {
            layout.lines(centre, &mut g);
            assert_eq!(g.len(), layout.vertex_count());
            // 7 major lines each way of 6 pieces, 2 minor lines each way of 2 pieces.
            assert_eq!(g.len(), 2 * 2 * (7 * 6 + 2 * 2));
            let (cx, cy) = (centre[0] as f32, centre[1] as f32);
            assert!(g.iter().all(|v| v.position[2] == 0.0));
            assert!(g.iter().all(|v| {
                (v.position[0] - cx).abs() <= 3.0 + 1e-6 && (v.position[1] - cy).abs() <= 3.0 + 1e-6
            }));
            for p in g.chunks(2) {
                let d = Vec3::from(p[1].position) - Vec3::from(p[0].position);
                // Every piece is one major cell long, along x or y.
                assert!((d.length() - 1.0).abs() < 1e-5, "{d:?}");
                assert!(d.x == 0.0 || d.y == 0.0);
                // Minor lines (off the 1 m lattice) stay within a cell of the centre.
                let across = if d.x == 0.0 {
                    p[0].position[0]
                } else {
                    p[0].position[1]
                };
                if (across - across.round()).abs() > 1e-6 {
                    let c = if d.x == 0.0 { cx } else { cy };
                    assert!((across - c).abs() <= 1.0 + 1e-6, "{across} {c}");
                    let along = if d.x == 0.0 {
                        p[0].position[1] - cy
                    } else {
                        p[0].position[0] - cx
                    };
                    assert!(along.abs() <= 1.0 + 1e-6);
                }
            }
            // The world's axes are red along x, green along y, where in range.
            let red_x = g
                .iter()
                .any(|v| v.position[1] == 0.0 && v.color[0] > 0.7 && v.color[1] < 0.3);
            let green_y = g
                .iter()
                .any(|v| v.position[0] == 0.0 && v.color[1] > 0.6 && v.color[0] < 0.3);
            assert_eq!(red_x, cy.abs() <= 3.0, "{centre:?}");
            assert_eq!(green_y, cx.abs() <= 3.0, "{centre:?}");
            // Nothing but the axes is coloured.
            assert!(g.iter().all(|v| {
                let axis = (v.color[0] - v.color[1]).abs() > 0.3;
                !axis || v.position[0] == 0.0 || v.position[1] == 0.0
            }));
        }
    }

    #[test]
    fn grid_centre_is_the_major_cell_under_a_point() {
        let layout = GridLayout::default();
        assert_eq!(layout.major_spacing(), 1.0);
        assert_eq!(layout.cell_of(0.4, -0.6), [0, -1]);
        assert_eq!(layout.cell_of(12.6, 3.49), [13, 3]);
        assert_eq!(layout.cell_of(f32::NAN, f32::INFINITY), [0, 0]);
        // The default grid is far smaller than the old fixed one (12 960 pieces).
        assert!(layout.vertex_count() / 2 < 2500);
    }

    /// The renderer culls back faces: every triangle must wind counter-
    /// clockwise seen from the side its normals point to.
    fn assert_wound_outwards(tris: &[[Vec3; 4]]) {
        let mut checked = 0;
        for [a, b, c, n] in tris {
            let face = (*b - *a).cross(*c - *a);
            if face.length() < 1e-9 {
                continue; // the degenerate triangles at a sphere's poles
            }
            assert!(
                face.normalize().dot(n.normalize()) > 0.2,
                "{a:?} {b:?} {c:?} normal {n:?}"
            );
            checked += 1;
        }
        assert!(checked > 0);
    }

    #[test]
    fn primitives_and_the_placed_robot_wind_outwards() {
        let local = |v: &[LocalVertex]| -> Vec<[Vec3; 4]> {
            v.chunks(3)
                .map(|t| {
                    let n = t[0].normal + t[1].normal + t[2].normal;
                    [t[0].position, t[1].position, t[2].position, n]
                })
                .collect()
        };
        assert_wound_outwards(&local(&box_mesh([0.3, 0.2, 0.1])));
        assert_wound_outwards(&local(&cylinder_mesh(0.05, 0.2, 16)));
        assert_wound_outwards(&local(&sphere_mesh(0.05, 8, 12)));
        assert_wound_outwards(&local(&capsule_mesh(0.05, 0.2, 12)));
        // And after placement by the robot's kinematics (rotations keep the winding).
        let mut scene = RobotScene::new(default_robot(), Some(&DEFAULT_STANDING_JOINTS));
        let s = 0.2f64.sqrt();
        scene.q[3..7].copy_from_slice(&[2.0 * s, s, 0.0, 0.0]); // roll about x
        let mut v = Vec::new();
        scene.build_vertices(&mut v);
        let placed: Vec<[Vec3; 4]> = v
            .chunks(3)
            .map(|t| {
                let p = |i: usize| Vec3::from(t[i].position);
                let n = Vec3::from(t[0].normal) + Vec3::from(t[1].normal) + Vec3::from(t[2].normal);
                [p(0), p(1), p(2), n]
            })
            .collect();
        assert_wound_outwards(&placed);
    }

    #[test]
    fn default_robot_stands_on_the_ground() {
        let mut scene = RobotScene::new(default_robot(), Some(&DEFAULT_STANDING_JOINTS));
        assert_eq!(scene.q.len(), scene.robot.model.nq());
        assert_eq!(&scene.q[7..], &DEFAULT_STANDING_JOINTS[..]);
        let mut v = Vec::new();
        scene.build_vertices(&mut v);
        assert!(v.len() > 100);
        let (lo, hi) = bounds(&v);
        let (zmin, zmax) = (lo.z, hi.z);
        // About a metre long, front/hind symmetric-ish around the base.
        assert!(hi.x - lo.x > 0.5 && hi.x - lo.x < 1.5, "{lo:?} {hi:?}");
        // Feet touch the ground (within a centimetre), the body is well above it.
        assert!(zmin.abs() < 0.01, "lowest point {zmin}");
        assert!(zmax > 0.3, "highest point {zmax}");
        assert!(v
            .iter()
            .all(|x| (Vec3::from(x.normal).length() - 1.0).abs() < 1e-4));
        // The orange leg colour is present.
        assert!(v
            .iter()
            .any(|x| x.color[0] > 0.9 && x.color[1] < 0.5 && x.color[2] < 0.2));
    }

    #[test]
    fn setters_validate() {
        let mut scene = RobotScene::new(default_robot(), Some(&DEFAULT_STANDING_JOINTS));
        assert!(scene.set_joints(&[0.0; 3]).is_err());
        assert!(scene.set_joints(&[0.0; 12]).is_ok());
        assert!(scene
            .set_base_pose([0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
            .is_err());
        scene
            .set_base_pose([1.0, 2.0, 0.5, 2.0, 0.0, 0.0, 0.0])
            .unwrap();
        assert_eq!(&scene.q[..7], &[1.0, 2.0, 0.5, 1.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn ribbons_face_the_camera() {
        use crate::designer::Segment;
        let segs = [
            Segment {
                a: [0.0, 0.0, 0.0],
                b: [1.0, 0.0, 0.0],
                color: [1.0; 4],
                width: 1.0,
            },
            Segment {
                a: [0.0, 0.0, 0.0],
                b: [0.0, 0.0, 0.0],
                color: [1.0; 4],
                width: 1.0,
            },
        ];
        let eye = Vec3::new(0.5, 0.0, 2.0);
        let mut out = Vec::new();
        ribbons(&segs, eye, 0.01, &mut out);
        // The zero-length segment is dropped; the other is two triangles.
        assert_eq!(out.len(), 6);
        for t in out.chunks(3) {
            let (p0, p1, p2) = (
                Vec3::from(t[0].position),
                Vec3::from(t[1].position),
                Vec3::from(t[2].position),
            );
            let n = (p1 - p0).cross(p2 - p0).normalize();
            assert!(n.dot((eye - p0).normalize()).abs() > 0.9, "{n:?}");
        }
        // Width: 0.01 per metre of distance (2 m here, 2 cm).
        let w = (Vec3::from(out[0].position) - Vec3::from(out[1].position)).length();
        assert!((w - 0.02).abs() < 2e-3, "{w}");
    }

    #[test]
    fn as_bytes_covers_all_vertices() {
        let v = [RobotVertex {
            position: [1.0; 3],
            normal: [0.0; 3],
            color: [0.5; 4],
            visual: 7,
        }; 3];
        let bytes = as_bytes(&v);
        assert_eq!(bytes.len(), 3 * RobotVertex::SIZE);
        // The layout the mesh pipeline declares: 3 + 3 + 4 floats, then the index.
        assert_eq!(RobotVertex::SIZE, 44);
        assert_eq!(&bytes[40..44], &7u32.to_ne_bytes());
        assert_eq!(&bytes[44 + 12..44 + 16], &0f32.to_ne_bytes());
        assert_eq!(LineVertex::SIZE, 28);
        assert_eq!(as_bytes(&[pose_matrix(&Pose::IDENTITY)]).len(), 64);
    }

    /// The pose matrices place a visual's vertices where the model's own pose
    /// arithmetic puts them (`Pose::transform_point`, rotation for normals).
    #[test]
    fn visual_poses_place_the_mesh_as_the_kinematics_does() {
        let mut scene = RobotScene::new(default_robot(), Some(&DEFAULT_STANDING_JOINTS));
        let s = 0.2f64.sqrt();
        scene.q[..7].copy_from_slice(&[0.3, -0.2, 0.5, 2.0 * s, s, 0.0, 0.0]);
        scene.q[8] += 0.4;
        let mut poses = Vec::new();
        scene.visual_poses(&mut poses);
        let model = &scene.robot.model;
        assert_eq!(poses.len(), model.visuals.len());
        let mut data = Data::new(model);
        forward_kinematics(model, &mut data, &scene.q);
        let mut worst = 0.0f64;
        let mut k = 0;
        for (i, g) in model.visuals.iter().enumerate() {
            let pose = data.x_world[g.body].compose(&g.placement);
            for local in shape_mesh(&g.shape) {
                let v = scene.mesh.vertices[k];
                k += 1;
                assert_eq!(v.visual as usize, i);
                let p = local.position;
                let want = pose.transform_point(&quadcore::model::spatial::Vec3::new(
                    p.x as f64, p.y as f64, p.z as f64,
                ));
                let got = place(&poses[i], v.position, 1.0);
                worst =
                    worst.max((got.as_dvec3() - glam::DVec3::new(want.x, want.y, want.z)).length());
                let n = local.normal;
                let n_want = pose.rot
                    * quadcore::model::spatial::Vec3::new(n.x as f64, n.y as f64, n.z as f64);
                let n_got = place(&poses[i], v.normal, 0.0);
                worst = worst.max(
                    (n_got.as_dvec3() - glam::DVec3::new(n_want.x, n_want.y, n_want.z)).length(),
                );
            }
        }
        assert_eq!(k, scene.mesh.vertices.len());
        assert!(worst < 1e-5, "placement off by {worst}");
    }

    #[test]
    fn a_robot_with_many_visuals_is_drawn_in_blocks_of_poses() {
        let mut robot = default_robot();
        let n0 = robot.model.visuals.len();
        let extra = robot.model.visuals[0].clone();
        // 600 visuals: three draws of 256, 256 and 88 poses.
        robot.model.visuals.resize(600, extra);
        let scene = RobotScene::new(robot, Some(&DEFAULT_STANDING_JOINTS));
        let mesh = &scene.mesh;
        assert_eq!(mesh.draws.len(), 3);
        assert_eq!(mesh.draws[0].start, 0);
        assert_eq!(mesh.draws[2].end as usize, mesh.vertices.len());
        for w in mesh.draws.windows(2) {
            assert_eq!(w[0].end, w[1].start);
        }
        for (k, draw) in mesh.draws.iter().enumerate() {
            let vs = &mesh.vertices[draw.start as usize..draw.end as usize];
            assert_eq!(vs[0].visual, 0);
            let last = (600 - k * VISUALS_PER_DRAW).min(VISUALS_PER_DRAW) - 1;
            assert_eq!(vs.last().unwrap().visual as usize, last, "draw {k}");
        }
        // Placed on the CPU the same way, every block lands on its own poses:
        // the copies of the base's first visual all coincide with it.
        let mut scene = scene;
        let mut v = Vec::new();
        scene.build_vertices(&mut v);
        let first = shape_mesh(&scene.robot.model.visuals[0].shape).len();
        let copy = |i: usize| {
            let per = first;
            let before: usize = scene.robot.model.visuals[..i]
                .iter()
                .map(|g| shape_mesh(&g.shape).len())
                .sum();
            &v[before..before + per]
        };
        assert!(n0 < 300);
        assert_eq!(copy(0), copy(599));
        assert_eq!(copy(0), copy(300));
    }
}
