//! Foothold optimization (docs/ALGORITHMS.md section 4, QP [2-20]).
//!
//! Decision vector: the x, y of the next foothold of each foot (LF, RF, LH,
//! RH), 8 numbers, on flat ground at `terrain_height`. For conditioning the QP
//! is written in the offsets `xi_k = p_k - c_k` from each foot's polygon centre
//! `c_k` (a constant shift: the same problem, but the numbers stay of the order
//! of a step even far from the origin or with far-away references).
//!
//! Cost, per foot `k`, `sum_i w_i ||p_k - ref_i,k||^2` with
//!
//! - default foothold `d_k`: the hip's vertical projection at the foot's
//!   touchdown time `t_k = touchdown_in[k]`, with the base pose predicted
//!   from the command: the base moves at `v_ref` in its yaw frame while it
//!   yaws at `omega_ref` (the exact arc, so a turning robot's hips follow a
//!   circle), its height constant. Weight [`FootholdParams::w_default`].
//! - velocity tracking `d_k + R(yaw(t_k)) v_ref * stance_duration[k] / 2`:
//!   the neutral point, where the hip passes over the foot at mid-stance when
//!   the body moves at the command. Weight [`FootholdParams::w_velocity`].
//! - previous solution (smoothness) `previous[k]` when given. Weight
//!   [`FootholdParams::w_previous`].
//! - inverted-pendulum (capture-point) stabilization: the offset
//!   `k_ip (v_hip - v_ref_world) sqrt(h / 9.81)` is added to the default and
//!   to the velocity-tracking references (so the weighted target moves by the
//!   full offset when no previous solution pulls it back). `v_hip` is the
//!   measured horizontal base velocity and `v_ref_world` the command rotated
//!   into the world by the current yaw; the yaw-rate contribution
//!   `omega x r_hip` is left out of both (the input has no measured yaw rate).
//!   `h` is the hip height above the terrain.
//!
//! That is `Q = 2 blockdiag(W_k I_2)`, `c_k = -2 W_k (r_k - c_k)` with
//! `W_k = sum_i w_i` and `r_k = sum_i w_i ref_i,k / W_k` (the weighted
//! average, reported as the unconstrained target [`FootholdPlan::references`]).
//!
//! Reachability [2-22], over the whole stance: each foothold stays inside the
//! regular polygon of `n_p` vertices centred on the hip's projection at
//! touchdown (`c_k = d_k`), and inside the same polygon about the hip's
//! projection at the liftoff that ends the stance (predicted the same way,
//! `stance_duration[k]` later), each with circumradius `sqrt(l_max^2 - h^2)`
//! and one vertex on the base's heading at that instant. The hip moves on
//! (close to) a straight line between the two, and the polygon is convex, so
//! a foot inside both is within reach all through the stance. If `h >= l_max`
//! (or the hip is below the terrain) the radius is
//! [`FootholdParams::min_radius`] and [`FootholdPlan::height_warning`] is set.
//! Where the stance carries the hip farther than the two polygons can span
//! (they would not meet), both are grown alike until they do, by
//! `min_radius` more, and [`FootholdPlan::stride_warning`] is set: the foot
//! then goes about where the hip passes at mid-stance, the least reach either
//! end asks for.
//!
//! The cost is separable per foot and isotropic, so the optimum is the
//! Euclidean projection of each `r_k` onto its two polygons' intersection:
//! [`optimize_footholds_projection`] computes that exactly (the intersection
//! clipped as a polygon, then the nearest point of it), and the planner calls
//! it. [`optimize_footholds`] solves the same QP with `quadcore::qp`
//! (clarabel), the independent check the tests hold it to.

use nalgebra::{DMatrix, DVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::qp::{self, DenseQp, QpError, QpSettings};

/// Gravity magnitude, m/s^2.
pub const GRAVITY: f64 = 9.81;
/// Largest accepted absolute coordinate, velocity or time; beyond it the
/// input is absurd.
pub const MAX_MAGNITUDE: f64 = 1e6;

/// Weights and limits of the foothold QP.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FootholdParams {
    /// Weight of the default foothold (hip projection at touchdown).
    pub w_default: f64,
    /// Weight of the velocity-tracking foothold.
    pub w_velocity: f64,
    /// Weight of the previous solution. The re-solved plan converges to the
    /// other terms' weighted average, each solve moving the fraction
    /// `(w_def + w_vel) / (w_def + w_vel + w_prev)` of the way (here 1/2): a
    /// low-pass filter on the footholds, not a change of the fixed point.
    pub w_previous: f64,
    /// Inverted-pendulum gain (1 = capture point).
    pub k_ip: f64,
    /// Largest leg extension from the hip, m (the default robot reaches about
    /// 0.635 m from the HFE joint; 0.6 keeps a margin from the straight knee).
    pub l_max: f64,
    /// Vertices of the reachability polygon (3 to 64).
    pub n_p: usize,
    /// Circumradius used when the hip is too high (or below the terrain), m.
    pub min_radius: f64,
    /// QP solver tolerance. With 1e-8 (about 7 interior-point iterations)
    /// the QP footholds agree with the exact projection to about 3e-5 m in
    /// the worst case measured (targets just at an edge or a vertex, where
    /// interior-point iterates converge like the square root of the
    /// tolerance), constraint violation about 1e-9; 1e-9 gives about 1e-5 m
    /// for half an iteration more.
    pub qp_tolerance: f64,
}

impl Default for FootholdParams {
    fn default() -> Self {
        Self {
            w_default: 1.0,
            w_velocity: 1.0,
            w_previous: 2.0,
            k_ip: 1.0,
            l_max: 0.6,
            n_p: 8,
            min_radius: 0.01,
            qp_tolerance: 1e-8,
        }
    }
}

/// The state and command the footholds are planned from (world frame I,
/// z up; flat ground).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FootholdInput {
    pub base_position: Vector3<f64>,
    pub base_yaw: f64,
    /// Measured base linear velocity, world frame.
    pub base_velocity: Vector3<f64>,
    /// Commanded horizontal velocity in the yaw frame.
    pub v_ref: Vector2<f64>,
    /// Commanded yaw rate, rad/s.
    pub omega_ref: f64,
    /// HAA joint positions in the base frame (LF, RF, LH, RH).
    pub hips_in_base: [Vector3<f64>; 4],
    /// Time from now until each foot's next touchdown, s (>= 0).
    pub touchdown_in: [f64; 4],
    /// Duration of the stance that follows that touchdown, s (>= 0).
    pub stance_duration: [f64; 4],
    /// The previous plan's footholds, for the smoothness term. The caller
    /// passes `None` when the steps being planned are not the same ones.
    pub previous: Option<[Vector2<f64>; 4]>,
    pub terrain_height: f64,
}

/// The optimized footholds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FootholdPlan {
    pub footholds: [Vector2<f64>; 4],
    /// The unconstrained target of each foot (the weighted reference average).
    pub references: [Vector2<f64>; 4],
    /// The reachability constraint limits this foot (its target is outside
    /// the polygon).
    pub reach_active: [bool; 4],
    /// The hip is at or above `l_max` over the terrain, or below it: the
    /// polygon was shrunk to `min_radius`.
    pub height_warning: [bool; 4],
    /// The stance carries the hip farther than the legs reach at both of its
    /// ends: the polygons were grown until they meet (see [`FootholdPlan::radii`]).
    pub stride_warning: [bool; 4],
    /// Centres of the touchdown polygons (hip projections at touchdown).
    pub centers: [Vector2<f64>; 4],
    /// Centres of the liftoff polygons (hip projections at the stance's end).
    pub liftoff_centers: [Vector2<f64>; 4],
    /// Circumradius of both polygons of each foot.
    pub radii: [f64; 4],
    /// Base yaw at each touchdown (the touchdown polygon's orientation).
    pub touchdown_yaw: [f64; 4],
    /// Base yaw at each liftoff (the liftoff polygon's orientation).
    pub liftoff_yaw: [f64; 4],
    /// QP iterations (0 for the closed-form path).
    pub iterations: u32,
}

/// One foothold's reach region [2-22]: the polygon about the hip at
/// touchdown and the one about the hip at the liftoff that ends its stance,
/// of one circumradius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReachRegion {
    pub touchdown_center: Vector2<f64>,
    pub touchdown_yaw: f64,
    pub liftoff_center: Vector2<f64>,
    pub liftoff_yaw: f64,
    pub radius: f64,
    /// The stance carries the hip farther than the legs' reach spans from
    /// both of its ends: the polygons were grown until they meet
    /// ([`FootholdPlan::stride_warning`]).
    pub stretched: bool,
}

impl ReachRegion {
    /// The two polygons' vertices (counter-clockwise): touchdown, liftoff.
    pub fn polygons(&self, n_p: usize) -> [Vec<Vector2<f64>>; 2] {
        [
            reach_polygon(self.touchdown_center, self.radius, self.touchdown_yaw, n_p),
            reach_polygon(self.liftoff_center, self.radius, self.liftoff_yaw, n_p),
        ]
    }
}

impl FootholdPlan {
    /// Foot `k`'s reach region.
    pub fn region(&self, k: usize) -> ReachRegion {
        ReachRegion {
            touchdown_center: self.centers[k],
            touchdown_yaw: self.touchdown_yaw[k],
            liftoff_center: self.liftoff_centers[k],
            liftoff_yaw: self.liftoff_yaw[k],
            radius: self.radii[k],
            stretched: self.stride_warning[k],
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum FootholdError {
    NonFinite(&'static str),
    /// An absurd or negative number, or bad parameters.
    OutOfRange(&'static str),
    Qp(QpError),
}

error_display!(FootholdError {
    FootholdError::NonFinite(w) => "non-finite foothold input: {w}";
    FootholdError::OutOfRange(w) => "foothold input out of range: {w}";
    FootholdError::Qp(e) => "foothold QP: {e}";
});

impl From<QpError> for FootholdError {
    fn from(e: QpError) -> Self {
        FootholdError::Qp(e)
    }
}

fn rot(yaw: f64, v: Vector2<f64>) -> Vector2<f64> {
    Turn::of(yaw).apply(&v)
}

/// Base displacement over `t` in the initial yaw frame when moving at `v`
/// (yaw frame) while yawing at `omega`: `int_0^t R(omega s) v ds`.
fn arc_displacement(v: Vector2<f64>, omega: f64, t: f64) -> Vector2<f64> {
    let th = omega * t;
    // a = sin(th) / omega, b = (1 - cos(th)) / omega, with series near 0.
    let (a, b) = if th.abs() < 1e-4 {
        let th2 = th * th;
        (t * (1.0 - th2 / 6.0), 0.5 * th * t * (1.0 - th2 / 12.0))
    } else {
        (th.sin() / omega, (1.0 - th.cos()) / omega)
    };
    Vector2::new(a * v.x - b * v.y, b * v.x + a * v.y)
}

/// Vertices (counter-clockwise) of the regular `n_p`-gon of circumradius
/// `radius` centred on `center`, one vertex at angle `yaw`.
pub fn reach_polygon(center: Vector2<f64>, radius: f64, yaw: f64, n_p: usize) -> Vec<Vector2<f64>> {
    (0..n_p)
        .map(|j| {
            let a = yaw + std::f64::consts::TAU * j as f64 / n_p as f64;
            center + radius * Vector2::new(a.cos(), a.sin())
        })
        .collect()
}

fn apothem(radius: f64, n_p: usize) -> f64 {
    radius * (std::f64::consts::PI / n_p as f64).cos()
}

/// Most sides of a reach polygon (`FootholdParams::n_p`).
const MAX_SIDES: usize = 64;

/// A rotation by a yaw, its sine and cosine taken once.
#[derive(Clone, Copy, Debug, Default)]
struct Turn {
    cos: f64,
    sin: f64,
}

impl Turn {
    fn of(yaw: f64) -> Self {
        let (sin, cos) = yaw.sin_cos();
        Self { cos, sin }
    }

    fn apply(&self, v: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(
            self.cos * v.x - self.sin * v.y,
            self.sin * v.x + self.cos * v.y,
        )
    }
}

/// The regular `n_p`-gon at yaw 0: its vertices at unit circumradius (one on
/// the x axis, counter-clockwise) and its edges' outward unit normals, so
/// that `n_j . (p - center) <= apothem` for `p` inside. Computed once per
/// solve; a polygon at a yaw is these turned.
struct Shape {
    n_p: usize,
    vertices: [Vector2<f64>; MAX_SIDES],
    normals: [Vector2<f64>; MAX_SIDES],
}

impl Shape {
    fn new(n_p: usize) -> Self {
        let n_p = n_p.min(MAX_SIDES);
        let mut s = Self {
            n_p,
            vertices: [Vector2::zeros(); MAX_SIDES],
            normals: [Vector2::zeros(); MAX_SIDES],
        };
        // Each vertex the last turned by a side's angle, each normal its
        // vertex turned by half of it (rounding grows by 1e-16 a side).
        let side = Turn::of(std::f64::consts::TAU / n_p as f64);
        let half = Turn::of(std::f64::consts::PI / n_p as f64);
        let mut v = Vector2::new(1.0, 0.0);
        for j in 0..n_p {
            s.vertices[j] = v;
            s.normals[j] = half.apply(&v);
            v = side.apply(&v);
        }
        s
    }

    /// The outward normals of the polygon turned by `turn`.
    fn normals(&self, turn: Turn) -> impl Iterator<Item = Vector2<f64>> + '_ {
        self.normals[..self.n_p].iter().map(move |n| turn.apply(n))
    }
}

/// Everything the QP and the closed form share: per foot the two polygons and
/// the weighted target.
struct Setup {
    shape: Shape,
    centers: [Vector2<f64>; 4],
    liftoff_centers: [Vector2<f64>; 4],
    radii: [f64; 4],
    yaw_td: [f64; 4],
    yaw_lo: [f64; 4],
    turn_td: [Turn; 4],
    turn_lo: [Turn; 4],
    targets: [Vector2<f64>; 4],
    total_weight: f64,
    height_warning: [bool; 4],
    stride_warning: [bool; 4],
}

impl Setup {
    /// Foot `k`'s polygons as half-planes `n . xi <= b` in the offsets `xi`
    /// from its touchdown centre: the touchdown polygon's `n_p`, then the
    /// liftoff polygon's.
    fn half_planes(&self, k: usize) -> impl Iterator<Item = (Vector2<f64>, f64)> + '_ {
        self.touchdown_half_planes(k)
            .chain(self.liftoff_half_planes(k))
    }

    fn touchdown_half_planes(&self, k: usize) -> impl Iterator<Item = (Vector2<f64>, f64)> + '_ {
        let a = apothem(self.radii[k], self.shape.n_p);
        self.shape.normals(self.turn_td[k]).map(move |n| (n, a))
    }

    fn liftoff_half_planes(&self, k: usize) -> impl Iterator<Item = (Vector2<f64>, f64)> + '_ {
        let a = apothem(self.radii[k], self.shape.n_p);
        let d = self.liftoff_centers[k] - self.centers[k];
        self.shape
            .normals(self.turn_lo[k])
            .map(move |n| (n, n.dot(&d) + a))
    }
}

/// The circumradius at which two polygons of circumradius `radius`, centred
/// `d` apart (the second's minus the first's) and turned to `yaw_a` and
/// `yaw_b`, both contain their centres' midpoint: the smallest growth that
/// makes them meet when the polygons are alike (`radius` itself where they
/// already do).
fn meeting_radius(radius: f64, d: Vector2<f64>, a: Turn, b: Turn, shape: &Shape) -> f64 {
    let half = 0.5 * d;
    let reach_a = shape.normals(a).map(|n| n.dot(&half)).fold(0.0, f64::max);
    let reach_b = shape.normals(b).map(|n| -n.dot(&half)).fold(0.0, f64::max);
    // An apothem of reach_a.max(reach_b) puts the midpoint on an edge.
    let needed = reach_a.max(reach_b) / (std::f64::consts::PI / shape.n_p as f64).cos();
    radius.max(needed)
}

fn check_params(p: &FootholdParams) -> Result<(), FootholdError> {
    let nums = [
        p.w_default,
        p.w_velocity,
        p.w_previous,
        p.k_ip,
        p.l_max,
        p.min_radius,
        p.qp_tolerance,
    ];
    if nums.iter().any(|v| !v.is_finite()) {
        return Err(FootholdError::NonFinite("parameters"));
    }
    let ok = p.w_default >= 0.0
        && p.w_velocity >= 0.0
        && p.w_previous >= 0.0
        && p.w_default + p.w_velocity > 0.0
        && p.k_ip.abs() <= 100.0
        && p.l_max > 0.0
        && p.l_max <= 100.0
        && p.min_radius > 0.0
        && p.min_radius <= p.l_max
        && (3..=64).contains(&p.n_p)
        && p.qp_tolerance > 0.0
        && p.qp_tolerance < 1e-2;
    if !ok {
        return Err(FootholdError::OutOfRange("parameters"));
    }
    Ok(())
}

fn check_input(i: &FootholdInput) -> Result<(), FootholdError> {
    let mut all: Vec<(f64, &'static str)> = Vec::with_capacity(40);
    all.extend(i.base_position.iter().map(|v| (*v, "base position")));
    all.push((i.base_yaw, "base yaw"));
    all.extend(i.base_velocity.iter().map(|v| (*v, "base velocity")));
    all.extend(i.v_ref.iter().map(|v| (*v, "velocity command")));
    all.push((i.omega_ref, "yaw-rate command"));
    for h in &i.hips_in_base {
        all.extend(h.iter().map(|v| (*v, "hip position")));
    }
    all.extend(i.touchdown_in.iter().map(|v| (*v, "touchdown time")));
    all.extend(i.stance_duration.iter().map(|v| (*v, "stance duration")));
    if let Some(prev) = &i.previous {
        for p in prev {
            all.extend(p.iter().map(|v| (*v, "previous foothold")));
        }
    }
    all.push((i.terrain_height, "terrain height"));
    for (v, what) in all {
        if !v.is_finite() {
            return Err(FootholdError::NonFinite(what));
        }
        if v.abs() > MAX_MAGNITUDE {
            return Err(FootholdError::OutOfRange(what));
        }
    }
    if i.touchdown_in.iter().any(|t| *t < 0.0) {
        return Err(FootholdError::OutOfRange("touchdown time (negative)"));
    }
    if i.stance_duration.iter().any(|t| *t < 0.0) {
        return Err(FootholdError::OutOfRange("stance duration (negative)"));
    }
    Ok(())
}

fn setup(input: &FootholdInput, params: &FootholdParams) -> Result<Setup, FootholdError> {
    check_params(params)?;
    check_input(input)?;
    let base_xy = input.base_position.xy();
    let v_meas = input.base_velocity.xy();
    let v_ref_world = rot(input.base_yaw, input.v_ref);
    let mut s = Setup {
        shape: Shape::new(params.n_p),
        turn_td: [Turn::default(); 4],
        turn_lo: [Turn::default(); 4],
        centers: [Vector2::zeros(); 4],
        liftoff_centers: [Vector2::zeros(); 4],
        radii: [0.0; 4],
        yaw_td: [0.0; 4],
        yaw_lo: [0.0; 4],
        targets: [Vector2::zeros(); 4],
        total_weight: 0.0,
        height_warning: [false; 4],
        stride_warning: [false; 4],
    };
    let prev_w = if input.previous.is_some() {
        params.w_previous
    } else {
        0.0
    };
    s.total_weight = params.w_default + params.w_velocity + prev_w;
    // The hip's projection `t` from now, and the base's yaw then.
    let hip_at = |hip: Vector2<f64>, t: f64| {
        let yaw = input.base_yaw + input.omega_ref * t;
        let base = base_xy
            + rot(
                input.base_yaw,
                arc_displacement(input.v_ref, input.omega_ref, t),
            );
        (base + rot(yaw, hip), yaw)
    };
    for k in 0..4 {
        let hip = input.hips_in_base[k];
        let t = input.touchdown_in[k];
        let (default, yaw_td) = hip_at(hip.xy(), t);
        let (liftoff, yaw_lo) = hip_at(hip.xy(), t + input.stance_duration[k]);
        // Hip height above the terrain: the base keeps its height and stays
        // level (yaw only), so the hip's z offset carries over.
        let h = input.base_position.z + hip.z - input.terrain_height;
        let (radius, warn) = if h > 0.0 && h < params.l_max {
            (
                (params.l_max * params.l_max - h * h)
                    .sqrt()
                    .max(params.min_radius),
                false,
            )
        } else {
            (params.min_radius, true)
        };
        let (turn_td, turn_lo) = (Turn::of(yaw_td), Turn::of(yaw_lo));
        let ip = params.k_ip * (v_meas - v_ref_world) * (h.max(0.0) / GRAVITY).sqrt();
        let velocity = default + turn_td.apply(&input.v_ref) * (0.5 * input.stance_duration[k]);
        let mut sum = params.w_default * (default + ip) + params.w_velocity * (velocity + ip);
        if let Some(prev) = &input.previous {
            sum += prev_w * prev[k];
        }
        let meeting = meeting_radius(radius, liftoff - default, turn_td, turn_lo, &s.shape);
        s.turn_td[k] = turn_td;
        s.turn_lo[k] = turn_lo;
        s.centers[k] = default;
        s.liftoff_centers[k] = liftoff;
        s.stride_warning[k] = meeting > radius;
        s.radii[k] = if meeting > radius {
            meeting + params.min_radius
        } else {
            radius
        };
        s.yaw_td[k] = yaw_td;
        s.yaw_lo[k] = yaw_lo;
        s.targets[k] = sum / s.total_weight;
        s.height_warning[k] = warn;
    }
    Ok(s)
}

/// The foothold QP [2-20] as a [`DenseQp`] in the offsets from the touchdown
/// polygons' centres (8 variables, `8 n_p` inequalities: each foot's
/// touchdown and liftoff polygons). Also returns the centres (add them to the
/// solution to get world footholds).
pub fn foothold_qp(
    input: &FootholdInput,
    params: &FootholdParams,
) -> Result<(DenseQp, [Vector2<f64>; 4]), FootholdError> {
    let s = setup(input, params)?;
    Ok((build_qp(&s, params), s.centers))
}

fn build_qp(s: &Setup, params: &FootholdParams) -> DenseQp {
    let n_p = params.n_p;
    let mut qp = DenseQp::new(8);
    qp.a_in = DMatrix::zeros(8 * n_p, 8);
    qp.b_in = DVector::zeros(8 * n_p);
    for k in 0..4 {
        let w = s.total_weight;
        let r = s.targets[k] - s.centers[k];
        for d in 0..2 {
            qp.hessian[(2 * k + d, 2 * k + d)] = 2.0 * w;
            qp.gradient[2 * k + d] = -2.0 * w * r[d];
        }
        for (j, (n, b)) in s.half_planes(k).enumerate() {
            let row = 2 * k * n_p + j;
            qp.a_in[(row, 2 * k)] = n.x;
            qp.a_in[(row, 2 * k + 1)] = n.y;
            qp.b_in[row] = b;
        }
    }
    qp
}

fn plan_from(s: &Setup, offsets: [Vector2<f64>; 4], iterations: u32) -> FootholdPlan {
    FootholdPlan {
        footholds: std::array::from_fn(|k| s.centers[k] + offsets[k]),
        references: s.targets,
        reach_active: std::array::from_fn(|k| {
            let xi = s.targets[k] - s.centers[k];
            s.half_planes(k).any(|(n, b)| n.dot(&xi) > b)
        }),
        height_warning: s.height_warning,
        stride_warning: s.stride_warning,
        centers: s.centers,
        liftoff_centers: s.liftoff_centers,
        radii: s.radii,
        touchdown_yaw: s.yaw_td,
        liftoff_yaw: s.yaw_lo,
        iterations,
    }
}

/// Solves the foothold QP with `quadcore::qp` (clarabel).
pub fn optimize_footholds(
    input: &FootholdInput,
    params: &FootholdParams,
) -> Result<FootholdPlan, FootholdError> {
    let s = setup(input, params)?;
    let qp = build_qp(&s, params);
    let settings = QpSettings {
        tolerance: params.qp_tolerance,
        ..QpSettings::default()
    };
    let sol = qp::solve(&qp, &settings)?;
    let mut offsets = [Vector2::zeros(); 4];
    for (k, o) in offsets.iter_mut().enumerate() {
        *o = Vector2::new(sol.x[2 * k], sol.x[2 * k + 1]);
    }
    Ok(plan_from(&s, offsets, sol.iterations))
}

/// Most vertices a clipped polygon can have: two polygons of at most 64.
const MAX_CLIPPED: usize = 128;

/// A convex polygon on the stack (counter-clockwise vertices).
struct Clipped {
    vertices: [Vector2<f64>; MAX_CLIPPED],
    len: usize,
}

impl Clipped {
    fn new() -> Self {
        Self {
            vertices: [Vector2::zeros(); MAX_CLIPPED],
            len: 0,
        }
    }

    fn push(&mut self, v: Vector2<f64>) {
        if self.len < MAX_CLIPPED {
            self.vertices[self.len] = v;
            self.len += 1;
        }
    }

    fn as_slice(&self) -> &[Vector2<f64>] {
        &self.vertices[..self.len]
    }
}

/// The part of the convex polygon `from` with `n . p <= b` (one
/// Sutherland-Hodgman pass), into `to`.
fn clip(from: &Clipped, n: Vector2<f64>, b: f64, to: &mut Clipped) {
    to.len = 0;
    let v = from.as_slice();
    for j in 0..v.len() {
        let (p, q) = (v[j], v[(j + 1) % v.len()]);
        let (dp, dq) = (n.dot(&p) - b, n.dot(&q) - b);
        if dp <= 0.0 {
            to.push(p);
        }
        if (dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0) {
            to.push(p + (q - p) * (dp / (dp - dq)));
        }
    }
}

/// The nearest point of the convex polygon `v` (counter-clockwise) to `x`:
/// `x` itself where it is inside, else the nearest point of an edge.
fn nearest_in_polygon(x: Vector2<f64>, v: &[Vector2<f64>]) -> Vector2<f64> {
    let edge = |j: usize| (v[j], v[(j + 1) % v.len()]);
    let inside = (0..v.len()).all(|j| {
        let (a, b) = edge(j);
        let e = b - a;
        e.x * (x - a).y - e.y * (x - a).x >= 0.0
    });
    if inside || v.is_empty() {
        return x;
    }
    let mut best = v[0];
    let mut best_d = f64::INFINITY;
    for j in 0..v.len() {
        let (a, b) = edge(j);
        let e = b - a;
        let e2 = e.norm_squared();
        let u = if e2 > 0.0 {
            ((x - a).dot(&e) / e2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = a + e * u;
        let d = (x - q).norm_squared();
        if d < best_d {
            best_d = d;
            best = q;
        }
    }
    best
}

/// Euclidean projection of foot `k`'s target offset onto its two polygons'
/// intersection: the touchdown polygon clipped by the liftoff polygon's
/// edges, then the nearest point of what is left. The radii are such that
/// the intersection holds at least the centres' midpoint (`meeting_radius`).
fn project_onto_reach(s: &Setup, k: usize) -> Vector2<f64> {
    let xi = s.targets[k] - s.centers[k];
    if s.half_planes(k).all(|(n, b)| n.dot(&xi) <= b) {
        return xi;
    }
    let mut region = Clipped::new();
    for v in &s.shape.vertices[..s.shape.n_p] {
        region.push(s.radii[k] * s.turn_td[k].apply(v));
    }
    let mut scratch = Clipped::new();
    for (n, b) in s.liftoff_half_planes(k) {
        clip(&region, n, b, &mut scratch);
        std::mem::swap(&mut region, &mut scratch);
    }
    if region.len == 0 {
        // Only rounding can empty it (the midpoint is inside by the radius'
        // margin); the midpoint is then the answer.
        return 0.5 * (s.liftoff_centers[k] - s.centers[k]);
    }
    nearest_in_polygon(xi, region.as_slice())
}

/// The same optimum in closed form: each foot's weighted target projected
/// onto its reachability region (exact for this separable isotropic cost).
pub fn optimize_footholds_projection(
    input: &FootholdInput,
    params: &FootholdParams,
) -> Result<FootholdPlan, FootholdError> {
    let s = setup(input, params)?;
    let offsets = std::array::from_fn(|k| project_onto_reach(&s, k));
    Ok(plan_from(&s, offsets, 0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arc_displacement_series_matches_closed_form() {
        let v = Vector2::new(0.7, -0.3);
        for &(om, t) in &[(1e-5, 0.5), (2e-4, 0.5), (1.0, 0.3)] {
            let exact = {
                let th: f64 = om * t;
                let (a, b) = (th.sin() / om, (1.0 - th.cos()) / om);
                Vector2::new(a * v.x - b * v.y, b * v.x + a * v.y)
            };
            assert!((arc_displacement(v, om, t) - exact).norm() < 1e-12);
        }
        // Straight line when not turning.
        assert!((arc_displacement(v, 0.0, 2.0) - 2.0 * v).norm() < 1e-15);
    }

    #[test]
    fn projection_onto_polygon_is_nearest_point() {
        let (r, yaw, n) = (0.3, 0.2, 8);
        let poly = reach_polygon(Vector2::zeros(), r, yaw, n);
        let x = Vector2::new(2.0, 0.5);
        let p = nearest_in_polygon(x, &poly);
        for v in &poly {
            assert!((x - p).dot(&(v - p)) <= 1e-12);
        }
        let inside = Vector2::new(0.05, -0.1);
        assert_eq!(nearest_in_polygon(inside, &poly), inside);
    }

    #[test]
    fn clipping_keeps_the_side_of_the_line_and_adds_the_crossings() {
        let mut square = Clipped::new();
        for v in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
            square.push(Vector2::new(v.0, v.1));
        }
        let mut half = Clipped::new();
        // x <= 0.25.
        clip(&square, Vector2::new(1.0, 0.0), 0.25, &mut half);
        let v = half.as_slice();
        assert_eq!(v.len(), 4);
        assert!(v.iter().all(|p| p.x <= 0.25 + 1e-15));
        let area: f64 = (0..v.len())
            .map(|j| {
                let (a, b) = (v[j], v[(j + 1) % v.len()]);
                0.5 * (a.x * b.y - a.y * b.x)
            })
            .sum();
        assert!((area - 0.25).abs() < 1e-15, "{area}");
        // A line missing the square leaves nothing.
        clip(&square, Vector2::new(1.0, 0.0), -0.5, &mut half);
        assert_eq!(half.len, 0);
    }

    #[test]
    fn polygons_grown_to_meet_hold_the_midpoint() {
        for &(d, yaw_a, yaw_b) in &[
            (Vector2::new(0.9, 0.0), 0.0, 0.0),
            (Vector2::new(0.5, 0.4), 0.3, 0.6),
            (Vector2::new(-0.7, 0.1), 1.0, 0.8),
        ] {
            let n = 8;
            let shape = Shape::new(n);
            let (ta, tb) = (Turn::of(yaw_a), Turn::of(yaw_b));
            let r = meeting_radius(0.2, d, ta, tb, &shape);
            assert!(r > 0.2);
            let a = apothem(r, n);
            let m = 0.5 * d;
            // The normals straight from their angles, not from the shape.
            let normals = |yaw: f64| {
                (0..n).map(move |j| {
                    let t = yaw + std::f64::consts::PI * (2 * j + 1) as f64 / n as f64;
                    Vector2::new(t.cos(), t.sin())
                })
            };
            let worst_a = normals(yaw_a).map(|v| v.dot(&m)).fold(f64::MIN, f64::max);
            let worst_b = normals(yaw_b)
                .map(|v| v.dot(&(m - d)))
                .fold(f64::MIN, f64::max);
            // The midpoint on the boundary of one and inside the other.
            assert!((worst_a.max(worst_b) - a).abs() < 1e-12);
        }
        // Polygons that already meet keep their radius.
        assert_eq!(
            meeting_radius(
                0.3,
                Vector2::new(0.2, 0.0),
                Turn::of(0.0),
                Turn::of(0.0),
                &Shape::new(8)
            ),
            0.3
        );
    }
}
