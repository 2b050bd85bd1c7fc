//! Swing trajectories (docs/ALGORITHMS.md section 5) and the foothold QP (section 4).

use nalgebra::{Vector2, Vector3};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::plan::foothold::{
    optimize_footholds, optimize_footholds_projection, reach_polygon, FootholdError, FootholdInput,
    FootholdParams, FootholdPlan,
};
use quadcore::plan::swing::{SwingError, SwingPoint, SwingTrajectory};

#[path = "support/rng.rs"]
mod rng;
use rng::XorShift as Rng;

/// A vector with entries uniform in [-s, s).
fn vec3(rng: &mut Rng, s: f64) -> Vector3<f64> {
    Vector3::new(rng.next() * s, rng.next() * s, rng.next() * s)
}

// ---------------------------------------------------------------- swing

fn sample_swing() -> SwingTrajectory {
    SwingTrajectory::new(
        Vector3::new(0.35, 0.2, 0.01),
        2.0,
        Vector3::new(0.55, 0.25, -0.03),
        2.36,
        0.08,
    )
    .unwrap()
}

fn close(a: &SwingPoint, b: &SwingPoint, tol: f64) -> bool {
    (a.p - b.p).amax() < tol && (a.v - b.v).amax() < tol && (a.a - b.a).amax() < tol
}

#[test]
fn swing_boundary_conditions() {
    let s = sample_swing();
    let start = s.eval(2.0);
    let end = s.eval(2.36);
    assert!((start.p - Vector3::new(0.35, 0.2, 0.01)).amax() < 1e-12);
    assert!(start.v.amax() < 1e-12 && start.a.amax() < 1e-12);
    assert!((end.p - Vector3::new(0.55, 0.25, -0.03)).amax() < 1e-12);
    assert!(end.v.amax() < 1e-12 && end.a.amax() < 1e-12);
    // Just inside the interval too (the polynomials, not the clamping).
    let e = 1e-9;
    let (a, b) = (s.eval(2.0 + e), s.eval(2.36 - e));
    // (The jerk is about 1e3 m/s^3, so the acceleration 1 ns in is about 1e-6.)
    assert!((a.p - start.p).amax() < 1e-12 && a.v.amax() < 1e-12 && a.a.amax() < 1e-5);
    assert!((b.p - end.p).amax() < 1e-12 && b.v.amax() < 1e-12 && b.a.amax() < 1e-5);
    // Clamped outside.
    assert_eq!(s.eval(-5.0).p, start.p);
    assert_eq!(s.eval(10.0).p, end.p);
    assert_eq!(s.eval(10.0).v, Vector3::zeros());
}

#[test]
fn swing_apex_at_mid_swing_and_straight_horizontal_path() {
    let s = sample_swing();
    let apex = 0.01f64.max(-0.03) + 0.08;
    let mid = s.eval(2.18);
    assert!((mid.p.z - apex).abs() < 1e-12);
    assert!(mid.v.z.abs() < 1e-12);
    // Min-jerk horizontal: halfway along the line at mid-swing.
    assert!((mid.p.xy() - Vector2::new(0.45, 0.225)).norm() < 1e-12);
    for k in 0..=400 {
        let t = 2.0 + 0.36 * k as f64 / 400.0;
        let p = s.eval(t).p;
        assert!(p.z <= apex + 1e-12);
        // On the segment from p0 to p1 in the plane.
        let d = Vector2::new(0.2, 0.05);
        let rel = p.xy() - Vector2::new(0.35, 0.2);
        assert!((rel.x * d.y - rel.y * d.x).abs() < 1e-12);
    }
}

/// Central differences of position and velocity against velocity and
/// acceleration. The jerk may jump (apex, re-target), which costs the
/// acceleration difference O(h * jerk), hence the small step.
fn check_derivatives(s: &SwingTrajectory, from: f64, to: f64) {
    let h = 1e-7;
    for k in 1..200 {
        let t = from + (to - from) * k as f64 / 200.0;
        let (m, c, p) = (s.eval(t - h), s.eval(t), s.eval(t + h));
        let v_fd = (p.p - m.p) / (2.0 * h);
        let a_fd = (p.v - m.v) / (2.0 * h);
        assert!((v_fd - c.v).amax() < 1e-6, "v at {t}: {v_fd} vs {}", c.v);
        assert!((a_fd - c.a).amax() < 1e-4, "a at {t}: {a_fd} vs {}", c.a);
    }
}

#[test]
fn swing_derivatives_match_finite_differences() {
    let s = sample_swing();
    check_derivatives(&s, 2.0, 2.36);
}

#[test]
fn retarget_is_continuous_and_ends_at_rest() {
    let mut rng = Rng(0x5eed_1234);
    for _ in 0..200 {
        let mut s = sample_swing();
        let t_now = 2.0 + 0.36 * (0.5 + 0.49 * rng.next());
        let target = Vector3::new(0.55, 0.25, -0.03) + vec3(&mut rng, 0.1);
        let new_t1 = t_now + 0.02 + 0.2 * (0.5 + 0.5 * rng.next());
        let before = s.eval(t_now);
        s.retarget(t_now, target, new_t1).unwrap();
        let after = s.eval(t_now);
        assert!(close(&before, &after, 1e-9), "{before:?} vs {after:?}");
        // Continuity across t_now from both sides (no jump just after).
        let just = s.eval(t_now + 1e-9);
        assert!((just.p - before.p - before.v * 1e-9).amax() < 1e-12);
        assert!((just.v - before.v).amax() < 1e-6);
        let end = s.eval(new_t1);
        assert!((end.p - target).amax() < 1e-12);
        // The polynomials themselves just before the (clamped) end.
        let near = s.eval(new_t1 - 1e-12);
        assert!((near.p - target).amax() < 1e-11, "{near:?} {target}");
        assert!(near.v.amax() < 1e-9 && near.a.amax() < 1e-5, "{near:?}");
        assert_eq!(s.target(), target);
        assert_eq!(s.touchdown_time(), new_t1);
        check_derivatives(&s, t_now + 1e-5, new_t1);
        // A second re-target keeps continuity too.
        let t2 = t_now + 0.5 * (new_t1 - t_now);
        let b2 = s.eval(t2);
        s.retarget(t2, target + Vector3::new(0.02, -0.01, 0.0), new_t1)
            .unwrap();
        assert!(close(&b2, &s.eval(t2), 1e-9));
    }
}

#[test]
fn retarget_while_rising_still_reaches_the_new_apex() {
    let mut s = sample_swing();
    let target = Vector3::new(0.6, 0.3, 0.05);
    s.retarget(2.05, target, 2.4).unwrap();
    let apex = 0.05 + 0.08;
    assert!((s.apex_time() - 2.2).abs() < 1e-12);
    let at = s.eval(2.2);
    assert!((at.p.z - apex).abs() < 1e-12 && at.v.z.abs() < 1e-12);
    // The past is unchanged.
    let fresh = sample_swing();
    assert!(close(&fresh.eval(2.03), &s.eval(2.03), 1e-15));
}

#[test]
fn early_and_late_touchdown() {
    let mut s = sample_swing();
    let pc = s.touchdown_early(2.3);
    assert!(s.is_finished(2.3) && !s.is_finished(2.29));
    assert_eq!(s.eval(2.5).p, pc);
    assert_eq!(s.eval(2.5).v, Vector3::zeros());
    assert_eq!(
        s.retarget(2.31, Vector3::zeros(), 2.5),
        Err(SwingError::Finished)
    );

    let mut late = sample_swing();
    late.extend_downward(2.36, 0.1, 0.05).unwrap();
    assert!(!late.is_finished(2.5));
    let below = late.eval(2.8);
    assert!(below.p.z < -0.03 - 0.03 && below.v.z < 0.0);
    assert!((late.eval(20.0).p.z - (-0.03 - 0.05)).abs() < 1e-12);
    check_derivatives(&late, 2.3, 3.2);
    let pc = late.touchdown_early(2.8);
    assert!((pc - below.p).amax() < 1e-15);
}

#[test]
fn bad_swing_inputs_are_errors() {
    let p = Vector3::new(0.1, 0.2, 0.0);
    let nan = Vector3::new(f64::NAN, 0.0, 0.0);
    assert!(matches!(
        SwingTrajectory::new(nan, 0.0, p, 1.0, 0.1),
        Err(SwingError::NonFinite(_))
    ));
    assert!(matches!(
        SwingTrajectory::new(p, 0.0, p, f64::INFINITY, 0.1),
        Err(SwingError::NonFinite(_))
    ));
    assert!(matches!(
        SwingTrajectory::new(p, 0.0, p, 0.0005, 0.1),
        Err(SwingError::TooShort { .. })
    ));
    assert!(matches!(
        SwingTrajectory::new(p, 1.0, p, 0.5, 0.1),
        Err(SwingError::TooShort { .. })
    ));
    assert!(matches!(
        SwingTrajectory::new(p, 0.0, p, 1.0, -0.1),
        Err(SwingError::OutOfRange(_))
    ));
    assert!(matches!(
        SwingTrajectory::new(p, 0.0, p * 1e9, 1.0, 0.1),
        Err(SwingError::OutOfRange(_))
    ));
    let mut s = SwingTrajectory::new(p, 0.0, p, 1.0, 0.1).unwrap();
    let copy = s.clone();
    assert!(s.retarget(0.5, nan, 1.0).is_err());
    assert!(s.retarget(f64::NAN, p, 1.0).is_err());
    assert!(matches!(
        s.retarget(0.5, p, 0.5),
        Err(SwingError::TooShort { .. })
    ));
    assert_eq!(s.retarget(1.0, p, 2.0), Err(SwingError::Finished));
    assert!(s.extend_downward(1.0, f64::NAN, 0.1).is_err());
    assert!(s.extend_downward(1.0, -1.0, 0.1).is_err());
    // Failed calls leave the trajectory as it was.
    for k in 0..=10 {
        let t = k as f64 / 10.0;
        assert_eq!(s.eval(t), copy.eval(t));
    }
}

#[test]
fn random_swings_never_panic() {
    let mut rng = Rng(99);
    for _ in 0..1000 {
        let scale = 10f64.powf(3.0 * rng.next());
        let t0 = rng.next() * 100.0;
        let t1 = t0 + rng.next() * scale;
        let r = SwingTrajectory::new(
            vec3(&mut rng, scale),
            t0,
            vec3(&mut rng, scale),
            t1,
            rng.next(),
        );
        if let Ok(mut s) = r {
            let t = t0 + (t1 - t0) * rng.next();
            let pt = s.eval(t);
            assert!(pt.p.iter().all(|x| x.is_finite()));
            let _ = s.retarget(t, vec3(&mut rng, scale), t1 + rng.next() * scale);
            let _ = s.extend_downward(t, rng.next(), rng.next());
            let _ = s.eval(t + rng.next());
            s.touchdown_early(t + rng.next());
        }
    }
}

// ---------------------------------------------------------------- footholds

fn robot_input() -> FootholdInput {
    let robot = default_robot();
    let height = robot.standing_height(&DEFAULT_STANDING_JOINTS);
    FootholdInput {
        base_position: Vector3::new(1.0, -2.0, height),
        base_yaw: 0.3,
        base_velocity: Vector3::zeros(),
        v_ref: Vector2::zeros(),
        omega_ref: 0.0,
        hips_in_base: std::array::from_fn(|k| robot.legs[k].hip_in_base),
        touchdown_in: [0.2, 0.0, 0.0, 0.2],
        stance_duration: [0.4; 4],
        previous: None,
        terrain_height: 0.0,
    }
}

fn rot(yaw: f64, v: Vector2<f64>) -> Vector2<f64> {
    let (s, c) = yaw.sin_cos();
    Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// The robot commanded `vx` forward and moving exactly at the command (no
/// inverted-pendulum offset).
fn moving_at(vx: f64) -> FootholdInput {
    let mut input = robot_input();
    input.v_ref = Vector2::new(vx, 0.0);
    let vw = rot(input.base_yaw, input.v_ref);
    input.base_velocity = Vector3::new(vw.x, vw.y, 0.0);
    input
}

/// The reach polygon's circumradius by the right triangle of leg and hip
/// height.
fn reach_radius(input: &FootholdInput, params: &FootholdParams) -> f64 {
    let h = input.base_position.z + input.hips_in_base[0].z - input.terrain_height;
    (params.l_max.powi(2) - h * h).sqrt()
}

/// Foot k's two polygons (touchdown, liftoff) from `reach_polygon`.
fn polygons(plan: &FootholdPlan, k: usize, n_p: usize) -> [Vec<Vector2<f64>>; 2] {
    [
        reach_polygon(plan.centers[k], plan.radii[k], plan.touchdown_yaw[k], n_p),
        reach_polygon(
            plan.liftoff_centers[k],
            plan.radii[k],
            plan.liftoff_yaw[k],
            n_p,
        ),
    ]
}

/// `p` inside the counter-clockwise polygon `v`, to `tol`.
fn in_polygon(p: Vector2<f64>, v: &[Vector2<f64>], tol: f64) -> bool {
    (0..v.len()).all(|j| {
        let (a, b) = (v[j], v[(j + 1) % v.len()]);
        let e = b - a;
        // Counter-clockwise: inside is on the left of every edge.
        (e.x * (p - a).y - e.y * (p - a).x) / e.norm() >= -tol
    })
}

/// Foot k's foothold inside both of its polygons, to `tol`.
fn inside(plan: &FootholdPlan, k: usize, n_p: usize, tol: f64) -> bool {
    polygons(plan, k, n_p)
        .iter()
        .all(|v| in_polygon(plan.footholds[k], v, tol))
}

/// The vertices of the two polygons' intersection, found by brute force:
/// every vertex of either inside the other, and every crossing of two edges
/// inside both (independent of the planner's clipping).
fn intersection_vertices(plan: &FootholdPlan, k: usize, n_p: usize) -> Vec<Vector2<f64>> {
    let polys = polygons(plan, k, n_p);
    let edges: Vec<(Vector2<f64>, Vector2<f64>)> = polys
        .iter()
        .flat_map(|v| (0..v.len()).map(move |j| (v[j], v[(j + 1) % v.len()])))
        .collect();
    let mut out = Vec::new();
    let in_both = |p: Vector2<f64>| polys.iter().all(|v| in_polygon(p, v, 1e-9));
    for v in polys.iter().flatten() {
        if in_both(*v) {
            out.push(*v);
        }
    }
    for (i, (a, b)) in edges.iter().enumerate() {
        for (c, d) in &edges[i + 1..] {
            let (e, f) = (b - a, d - c);
            let den = e.x * f.y - e.y * f.x;
            if den.abs() < 1e-12 {
                continue;
            }
            let t = ((c - a).x * f.y - (c - a).y * f.x) / den;
            let u = ((c - a).x * e.y - (c - a).y * e.x) / den;
            if (-1e-12..=1.0 + 1e-12).contains(&t) && (-1e-12..=1.0 + 1e-12).contains(&u) {
                let p = a + e * t;
                if in_both(p) {
                    out.push(p);
                }
            }
        }
    }
    out
}

/// The projection optimality condition: `p` in the intersection and
/// `(r - p) . (v - p) <= 0` for every vertex `v` of it (independent of the
/// solver).
fn is_projection(plan: &FootholdPlan, k: usize, n_p: usize, tol: f64) -> bool {
    let (p, r) = (plan.footholds[k], plan.references[k]);
    inside(plan, k, n_p, tol)
        && intersection_vertices(plan, k, n_p)
            .iter()
            .all(|v| (r - p).dot(&(v - p)) <= tol * (1.0 + (r - p).norm()))
}

#[test]
fn standstill_footholds_are_the_hip_projections() {
    let input = robot_input();
    let params = FootholdParams::default();
    let plan = optimize_footholds(&input, &params).unwrap();
    for k in 0..4 {
        let hip = input.base_position.xy() + rot(input.base_yaw, input.hips_in_base[k].xy());
        assert!((plan.footholds[k] - hip).norm() < 1e-6, "foot {k}");
        assert!((plan.references[k] - hip).norm() < 1e-12);
        assert!(!plan.reach_active[k] && !plan.height_warning[k]);
    }
    assert!(plan.iterations > 0);
}

#[test]
fn forward_command_moves_footholds_by_the_weighted_average() {
    let input = moving_at(0.5);
    let vw = rot(input.base_yaw, input.v_ref);
    let params = FootholdParams::default();
    let plan = optimize_footholds(&input, &params).unwrap();
    let proj = optimize_footholds_projection(&input, &params).unwrap();
    for k in 0..4 {
        let t = input.touchdown_in[k];
        let ts = input.stance_duration[k];
        let hip = input.base_position.xy() + rot(input.base_yaw, input.hips_in_base[k].xy());
        // Default: hip projection after moving v t; velocity tracking: half a
        // stance further; equal weights: the average.
        let default = hip + vw * t;
        let velocity = default + vw * ts / 2.0;
        let expected = (1.0 * default + 1.0 * velocity) / 2.0;
        assert!((plan.references[k] - expected).norm() < 1e-12);
        assert!((plan.footholds[k] - expected).norm() < 1e-6, "foot {k}");
        assert!((proj.footholds[k] - expected).norm() < 1e-12);
        assert!(!plan.reach_active[k]);
    }
}

#[test]
fn inverted_pendulum_offset_and_previous_solution() {
    let mut input = robot_input();
    input.base_yaw = 0.0;
    input.base_velocity = Vector3::new(0.3, -0.1, 0.0);
    let params = FootholdParams::default();
    let plan = optimize_footholds(&input, &params).unwrap();
    let h = input.base_position.z + input.hips_in_base[0].z - input.terrain_height;
    let offset = params.k_ip * Vector2::new(0.3, -0.1) * (h / 9.81).sqrt();
    let hip = input.base_position.xy() + input.hips_in_base[0].xy();
    assert!((plan.references[0] - (hip + offset)).norm() < 1e-12);

    // The previous solution pulls with weight w_previous.
    let prev = [hip + Vector2::new(0.1, 0.0); 4];
    input.previous = Some(prev);
    let plan = optimize_footholds(&input, &params).unwrap();
    let w = params.w_default + params.w_velocity;
    let expected = (w * (hip + offset) + params.w_previous * prev[0]) / (w + params.w_previous);
    assert!((plan.references[0] - expected).norm() < 1e-12);
    assert!((plan.footholds[0] - expected).norm() < 1e-6);
}

#[test]
fn turning_command_predicts_the_rotated_hip() {
    let mut input = robot_input();
    input.omega_ref = 1.0;
    input.v_ref = Vector2::new(0.4, 0.1);
    input.base_velocity = {
        let vw = rot(input.base_yaw, input.v_ref);
        Vector3::new(vw.x, vw.y, 0.0)
    };
    let params = FootholdParams {
        w_velocity: 0.0,
        ..FootholdParams::default()
    };
    let plan = optimize_footholds_projection(&input, &params).unwrap();
    // Integrate the commanded motion numerically.
    let k = 0;
    let t = input.touchdown_in[k];
    let steps = 100_000;
    let dt = t / steps as f64;
    let mut p = input.base_position.xy();
    let mut yaw = input.base_yaw;
    for _ in 0..steps {
        let mid = yaw + 0.5 * dt * input.omega_ref;
        p += rot(mid, input.v_ref) * dt;
        yaw += input.omega_ref * dt;
    }
    let expected = p + rot(yaw, input.hips_in_base[k].xy());
    assert!((plan.references[k] - expected).norm() < 1e-9);
    assert!((plan.touchdown_yaw[k] - yaw).abs() < 1e-9);
}

#[test]
fn reachability_holds_for_far_references() {
    let mut input = robot_input();
    // Far by the inverted pendulum's offset, standing still: the touchdown
    // and liftoff polygons are one.
    input.base_velocity = Vector3::new(30.0, -12.0, 0.0);
    input.touchdown_in = [0.3, 0.1, 0.1, 0.3];
    let params = FootholdParams::default();
    let plan = optimize_footholds(&input, &params).unwrap();
    let proj = optimize_footholds_projection(&input, &params).unwrap();
    for k in 0..4 {
        assert!(plan.reach_active[k], "foot {k}");
        assert!(inside(&plan, k, params.n_p, 1e-6), "foot {k}");
        assert!(is_projection(&plan, k, params.n_p, 1e-6), "foot {k}");
        assert!((plan.footholds[k] - proj.footholds[k]).norm() < 1e-4);
        // On the boundary: at least the apothem away from the centre.
        let d = (plan.footholds[k] - plan.centers[k]).norm();
        let apothem = plan.radii[k] * (std::f64::consts::PI / 8.0).cos();
        assert!(d >= apothem - 1e-6 && d <= plan.radii[k] + 1e-6);
        assert!((plan.liftoff_centers[k] - plan.centers[k]).norm() < 1e-12);
        assert!(!plan.stride_warning[k]);
    }
    // Radius from the right triangle.
    assert!((plan.radii[0] - reach_radius(&input, &params)).abs() < 1e-12);
}

#[test]
fn hip_too_high_gives_a_tiny_polygon_and_a_warning() {
    let mut input = robot_input();
    input.base_position.z = 2.0;
    input.base_velocity = Vector3::new(1.0, 0.0, 0.0);
    let params = FootholdParams::default();
    let plan = optimize_footholds(&input, &params).unwrap();
    for k in 0..4 {
        assert!(plan.height_warning[k]);
        assert_eq!(plan.radii[k], params.min_radius);
        assert!(inside(&plan, k, params.n_p, 1e-6));
    }
    // Moving, the two tiny polygons do not meet: grown until they do.
    input.v_ref = Vector2::new(1.0, 0.0);
    let plan = optimize_footholds(&input, &params).unwrap();
    for k in 0..4 {
        assert!(plan.height_warning[k] && plan.stride_warning[k]);
        assert!(inside(&plan, k, params.n_p, 1e-6));
    }
}

/// Foot `k`'s closed-form foothold inside both polygons and their
/// intersection's nearest point to the target, and clarabel's QP within its
/// interior-point accuracy of it.
fn assert_exact_projection(plan: &FootholdPlan, proj: &FootholdPlan, k: usize, n_p: usize) {
    assert!(inside(proj, k, n_p, 1e-12), "foot {k}");
    assert!(is_projection(proj, k, n_p, 1e-9), "foot {k}");
    assert!((plan.footholds[k] - proj.footholds[k]).norm() < 1e-4);
}

/// The hip's projection when the foot lifts off, from the same prediction as
/// the planner's (straight, not turning).
fn hip_at_liftoff(input: &FootholdInput, k: usize) -> Vector2<f64> {
    let t = input.touchdown_in[k] + input.stance_duration[k];
    input.base_position.xy() + rot(input.base_yaw, input.v_ref * t + input.hips_in_base[k].xy())
}

#[test]
fn a_long_stance_keeps_the_foot_within_reach_of_the_hip_at_liftoff() {
    let input = moving_at(1.0);
    let params = FootholdParams::default();
    let plan = optimize_footholds(&input, &params).unwrap();
    let proj = optimize_footholds_projection(&input, &params).unwrap();
    let r = reach_radius(&input, &params);
    for k in 0..4 {
        // The weighted target (a quarter stance ahead of the hip at
        // touchdown) would leave the foot 0.3 m behind the hip at liftoff,
        // beyond the 0.23 m the legs reach: the liftoff polygon holds it.
        let hip_lo = hip_at_liftoff(&input, k);
        assert!((plan.liftoff_centers[k] - hip_lo).norm() < 1e-12);
        assert!((plan.references[k] - hip_lo).norm() > r + 0.05);
        assert!(plan.reach_active[k] && !plan.stride_warning[k], "foot {k}");
        assert!((plan.radii[k] - r).abs() < 1e-12);
        assert_exact_projection(&plan, &proj, k, params.n_p);
        // On the liftoff polygon's edge, nearer the liftoff hip than the
        // circumradius.
        let d = (proj.footholds[k] - hip_lo).norm();
        assert!(d <= r + 1e-12 && d >= r * (std::f64::consts::PI / 8.0).cos() - 1e-9);
    }
}

#[test]
fn a_stride_beyond_reach_puts_the_foot_where_the_hip_passes_at_mid_stance() {
    let input = moving_at(1.6);
    let params = FootholdParams::default();
    let plan = optimize_footholds(&input, &params).unwrap();
    let proj = optimize_footholds_projection(&input, &params).unwrap();
    let r = reach_radius(&input, &params);
    for k in 0..4 {
        // 0.64 m of stance against 2 x 0.23 m of reach.
        assert!(plan.stride_warning[k], "foot {k}");
        let mid = 0.5 * (plan.centers[k] + plan.liftoff_centers[k]);
        // The polygons meet at the midpoint (vertex to vertex along the
        // heading) and are grown by min_radius more.
        assert!((plan.radii[k] - (0.32 + params.min_radius)).abs() < 1e-12);
        assert!(plan.radii[k] > r);
        assert!((proj.footholds[k] - mid).norm() <= 2.0 * params.min_radius);
        assert_exact_projection(&plan, &proj, k, params.n_p);
    }
}

#[test]
fn qp_agrees_with_projection_on_random_inputs() {
    let mut rng = Rng(2024);
    let params = FootholdParams::default();
    for _ in 0..300 {
        let mut input = robot_input();
        input.base_position += vec3(&mut rng, 5.0).component_mul(&Vector3::new(1.0, 1.0, 0.0));
        input.base_position.z += 0.1 * rng.next();
        input.base_yaw = 3.0 * rng.next();
        input.base_velocity = vec3(&mut rng, 2.0);
        input.v_ref = vec3(&mut rng, 3.0).xy();
        input.omega_ref = 1.5 * rng.next();
        input.touchdown_in = std::array::from_fn(|_| 0.3 * (1.0 + rng.next()));
        input.stance_duration = std::array::from_fn(|_| 0.3 * (1.0 + rng.next()));
        if rng.next() > 0.0 {
            input.previous = Some(std::array::from_fn(|_| vec3(&mut rng, 5.0).xy()));
        }
        let plan = optimize_footholds(&input, &params).unwrap();
        let proj = optimize_footholds_projection(&input, &params).unwrap();
        assert_eq!(plan.reach_active, proj.reach_active);
        for k in 0..4 {
            assert!(inside(&plan, k, params.n_p, 1e-6));
            assert!(is_projection(&proj, k, params.n_p, 1e-9));
            // Interior-point accuracy: where the target sits near an edge
            // or a vertex (weak complementarity) the position converges like
            // the square root of the tolerance, about 3e-5 m at worst for
            // the default 1e-8; the cost agrees far more tightly.
            assert!(
                (plan.footholds[k] - proj.footholds[k]).norm() < 1e-4,
                "{:?} vs {:?}",
                plan.footholds[k],
                proj.footholds[k]
            );
        }
        let cost = |p: &FootholdPlan| {
            (0..4)
                .map(|k| (p.footholds[k] - p.references[k]).norm_squared())
                .sum::<f64>()
        };
        let (c_qp, c_proj) = (cost(&plan), cost(&proj));
        // (The QP may sit outside by its feasibility tolerance, so either way.)
        assert!(
            (c_qp - c_proj).abs() <= 1e-6 * (1.0 + c_proj),
            "{c_qp} vs {c_proj}"
        );
    }
}

#[test]
fn bad_foothold_inputs_are_errors() {
    let params = FootholdParams::default();
    let mut input = robot_input();
    input.v_ref.x = f64::NAN;
    assert!(matches!(
        optimize_footholds(&input, &params),
        Err(FootholdError::NonFinite(_))
    ));
    let mut input = robot_input();
    input.hips_in_base[2].y = f64::INFINITY;
    assert!(matches!(
        optimize_footholds(&input, &params),
        Err(FootholdError::NonFinite(_))
    ));
    let mut input = robot_input();
    input.previous = Some([Vector2::new(f64::NAN, 0.0); 4]);
    assert!(optimize_footholds(&input, &params).is_err());
    let mut input = robot_input();
    input.touchdown_in[1] = -0.1;
    assert!(matches!(
        optimize_footholds(&input, &params),
        Err(FootholdError::OutOfRange(_))
    ));
    let mut input = robot_input();
    input.base_position.x = 1e12;
    assert!(optimize_footholds(&input, &params).is_err());
    let input = robot_input();
    for bad in [
        FootholdParams { n_p: 2, ..params },
        FootholdParams {
            l_max: -1.0,
            ..params
        },
        FootholdParams {
            w_default: 0.0,
            w_velocity: 0.0,
            ..params
        },
        FootholdParams {
            k_ip: f64::NAN,
            ..params
        },
    ] {
        assert!(optimize_footholds(&input, &bad).is_err());
        assert!(optimize_footholds_projection(&input, &bad).is_err());
    }
}

#[test]
fn random_foothold_inputs_never_panic() {
    let mut rng = Rng(7);
    let params = FootholdParams::default();
    let mut solved = 0;
    for _ in 0..1000 {
        let scale = 10f64.powf(2.0 * rng.next());
        let input = FootholdInput {
            base_position: vec3(&mut rng, scale),
            base_yaw: 10.0 * rng.next(),
            base_velocity: vec3(&mut rng, scale),
            v_ref: vec3(&mut rng, scale).xy(),
            omega_ref: scale * rng.next(),
            hips_in_base: std::array::from_fn(|_| vec3(&mut rng, 0.5)),
            touchdown_in: std::array::from_fn(|_| rng.next().abs() * scale),
            stance_duration: std::array::from_fn(|_| rng.next().abs() * scale),
            previous: if rng.next() > 0.0 {
                Some(std::array::from_fn(|_| vec3(&mut rng, scale).xy()))
            } else {
                None
            },
            terrain_height: rng.next(),
        };
        if let Ok(plan) = optimize_footholds(&input, &params) {
            solved += 1;
            for k in 0..4 {
                assert!(plan.footholds[k].iter().all(|v| v.is_finite()));
                assert!(inside(&plan, k, params.n_p, 1e-6));
            }
        }
    }
    // Bounded inputs all solve.
    assert_eq!(solved, 1000);
}
