//! Platform-independent scene building: triangle meshes for the URDF
//! primitives, the ground grid, the robot's world-space geometry and the
//! orbit camera. Everything here compiles and is tested natively; the wgpu
//! renderer in `render.rs` only uploads what this module produces.

use glam::{Mat4, Vec3};
use quadcore::model::spatial::Pose;
use quadcore::model::{forward_kinematics, Data, Quadruped, Shape};

/// One vertex of the lit mesh pipeline (matches `shaders/mesh.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshVertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub color: [f32; 4],
}

impl MeshVertex {
    /// Size in bytes of one vertex in the vertex buffer.
    pub const SIZE: usize = std::mem::size_of::<MeshVertex>();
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

/// Views a slice of plain `#[repr(C)]` f32 vertices as bytes for upload.
pub fn as_bytes<T: Copy>(v: &[T]) -> &[u8] {
    // SAFETY: the vertex types are `#[repr(C)]` aggregates of f32 with no
    // padding, so every byte is initialised; the length covers exactly the slice.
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

/// Triangles for one URDF shape in its own frame. Meshes are not loaded: they
/// get a small placeholder cube so that the user sees where they would be.
pub fn shape_mesh(shape: &Shape) -> Vec<LocalVertex> {
    match shape {
        Shape::Box { size } => box_mesh(*size),
        Shape::Cylinder { radius, length } => cylinder_mesh(*radius, *length, ROUND_SEGMENTS),
        Shape::Capsule { radius, length } => capsule_mesh(*radius, *length, ROUND_SEGMENTS),
        Shape::Sphere { radius } => sphere_mesh(*radius, SPHERE_RINGS, ROUND_SEGMENTS),
        Shape::Mesh { .. } => box_mesh([0.04, 0.04, 0.04]),
    }
}

/// Appends `local` placed by the world pose `pose`, coloured `color`.
pub fn push_placed(out: &mut Vec<MeshVertex>, local: &[LocalVertex], pose: &Pose, color: [f32; 4]) {
    let r = pose.rot;
    let t = pose.trans;
    let rot = |v: Vec3| -> Vec3 {
        let (x, y, z) = (v.x as f64, v.y as f64, v.z as f64);
        Vec3::new(
            (r[(0, 0)] * x + r[(0, 1)] * y + r[(0, 2)] * z) as f32,
            (r[(1, 0)] * x + r[(1, 1)] * y + r[(1, 2)] * z) as f32,
            (r[(2, 0)] * x + r[(2, 1)] * y + r[(2, 2)] * z) as f32,
        )
    };
    let tv = Vec3::new(t.x as f32, t.y as f32, t.z as f32);
    out.extend(local.iter().map(|v| MeshVertex {
        position: (rot(v.position) + tv).to_array(),
        normal: rot(v.normal).normalize_or_zero().to_array(),
        color,
    }));
}

/// Ground grid at z = 0: lines every `spacing` metres over `[-half, half]^2`,
/// with darker major lines every `major` cells and red/green x/y axes.
///
/// Each line is split into pieces one cell long: long lines that reach behind
/// the camera get dropped by some rasterisers (SwiftShader, in both its WebGL
/// and WebGPU paths), short pieces are clipped correctly.
pub fn grid_lines(half: f32, spacing: f32, major: usize) -> Vec<LineVertex> {
    let n = (half / spacing).round() as i32;
    let minor = [0.66, 0.69, 0.74, 1.0];
    let majorc = [0.50, 0.53, 0.59, 1.0];
    let mut out = Vec::with_capacity(((2 * n + 1) * 2 * (2 * n) * 2) as usize);
    for i in -n..=n {
        let c = i as f32 * spacing;
        let is_major = major > 0 && i.rem_euclid(major as i32) == 0;
        let (cx, cy) = if i == 0 {
            ([0.80, 0.25, 0.25, 1.0], [0.25, 0.65, 0.30, 1.0])
        } else if is_major {
            (majorc, majorc)
        } else {
            (minor, minor)
        };
        for k in -n..n {
            let (a, b) = (k as f32 * spacing, (k + 1) as f32 * spacing);
            // Along x at y = c (the x axis when i == 0).
            out.push(LineVertex {
                position: [a, c, 0.0],
                color: cx,
            });
            out.push(LineVertex {
                position: [b, c, 0.0],
                color: cx,
            });
            // Along y at x = c (the y axis when i == 0).
            out.push(LineVertex {
                position: [c, a, 0.0],
                color: cy,
            });
            out.push(LineVertex {
                position: [c, b, 0.0],
                color: cy,
            });
        }
    }
    out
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

    /// Rotates by a mouse drag of `dx, dy` pixels.
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx * 0.008;
        self.pitch = (self.pitch + dy * 0.008).clamp(Self::MIN_PITCH, Self::MAX_PITCH);
    }

    /// Offset of the target for a drag of `dx, dy` pixels on a view `height`
    /// pixels tall: the ground point under the cursor follows it (in the xy plane).
    pub fn pan_offset(&self, dx: f32, dy: f32, height: f32) -> Vec3 {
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
    /// Primitive meshes of every visual, in visual order.
    local_meshes: Vec<Vec<LocalVertex>>,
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
        let local_meshes = robot
            .model
            .visuals
            .iter()
            .map(|g| shape_mesh(&g.shape))
            .collect();
        let data = Data::new(&robot.model);
        Self {
            robot,
            data,
            q,
            local_meshes,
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

    /// World-space triangles of every visual at the current configuration.
    pub fn build_vertices(&mut self, out: &mut Vec<MeshVertex>) {
        out.clear();
        forward_kinematics(&self.robot.model, &mut self.data, &self.q);
        for (g, local) in self.robot.model.visuals.iter().zip(&self.local_meshes) {
            let pose = self.data.x_world[g.body].compose(&g.placement);
            push_placed(out, local, &pose, g.color);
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
    fn grid_has_axes_and_lies_on_ground() {
        let g = grid_lines(5.0, 0.5, 2);
        // 21 lines each way, 20 pieces per line, 2 vertices per piece.
        assert_eq!(g.len(), 2 * 21 * 20 * 2);
        assert!(g.iter().all(|v| v.position[2] == 0.0));
        assert!(g
            .iter()
            .all(|v| v.position[0].abs() <= 5.0 && v.position[1].abs() <= 5.0));
        // Every piece is one cell long.
        for p in g.chunks(2) {
            let d = Vec3::from(p[1].position) - Vec3::from(p[0].position);
            assert!((d.length() - 0.5).abs() < 1e-5);
        }
        // The axes are coloured: red along x, green along y.
        assert!(g
            .iter()
            .any(|v| v.position[1] == 0.0 && v.color[0] > 0.7 && v.color[1] < 0.3));
        assert!(g
            .iter()
            .any(|v| v.position[0] == 0.0 && v.color[1] > 0.6 && v.color[0] < 0.3));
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
        let v = [MeshVertex {
            position: [1.0; 3],
            normal: [0.0; 3],
            color: [0.5; 4],
        }; 3];
        assert_eq!(as_bytes(&v).len(), 3 * MeshVertex::SIZE);
        assert_eq!(MeshVertex::SIZE, 40);
        assert_eq!(LineVertex::SIZE, 28);
    }
}
