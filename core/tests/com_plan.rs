//! CoM SQP on hand-built support sequences (polygons, lines, flights).

use nalgebra::{Vector2, Vector3};
use quadcore::plan::com::{plan_com, ComOptions, ComPlan, ComSegment, ComState, PathReference};

/// Inward half-planes of a convex CCW polygon.
fn edges(vertices: &[Vector2<f64>]) -> Vec<(Vector2<f64>, f64)> {
    let n = vertices.len();
    (0..n)
        .map(|i| {
            let a = vertices[i];
            let b = vertices[(i + 1) % n];
            let e = (b - a).normalize();
            let d = Vector2::new(-e.y, e.x);
            (d, -d.dot(&a))
        })
        .collect()
}

/// A thin rectangle around the segment a-b (a two-foot support).
fn line(a: Vector2<f64>, b: Vector2<f64>, half: f64) -> Vec<(Vector2<f64>, f64)> {
    let e = (b - a).normalize();
    let nrm = Vector2::new(-e.y, e.x) * half;
    let (a, b) = (a - e * half, b + e * half);
    edges(&[a - nrm, b - nrm, b + nrm, a + nrm])
}

fn square() -> Vec<(Vector2<f64>, f64)> {
    edges(&[
        Vector2::new(0.3, -0.2),
        Vector2::new(0.3, 0.2),
        Vector2::new(-0.3, 0.2),
        Vector2::new(-0.3, -0.2),
    ])
}

fn standing(height: f64) -> ComState {
    ComState {
        p: Vector3::new(0.0, 0.0, height),
        v: Vector3::zeros(),
        a: Vector3::zeros(),
    }
}

fn reference(v: f64) -> PathReference {
    PathReference {
        start: Vector2::zeros(),
        yaw: 0.0,
        v_ref: Vector2::new(v, 0.0),
        omega_z: 0.0,
        height: 0.5,
    }
}

fn worst_zmp_violation(plan: &ComPlan, segments: &[ComSegment], n: usize) -> f64 {
    let mut worst: f64 = 0.0;
    for (k, s) in plan.splines.iter().enumerate() {
        if s.ballistic {
            continue;
        }
        for j in 0..=n {
            let t = s.duration * j as f64 / n as f64;
            let z = quadcore::plan::com::zmp::zmp(&s.position(t), &s.acceleration(t), 9.81)
                .expect("contact");
            for (d, r) in &segments[k].edges {
                worst = worst.max(-(d.dot(&z) + r));
            }
        }
    }
    worst
}

fn continuity(plan: &ComPlan) -> (f64, f64) {
    let mut jp: f64 = 0.0;
    let mut jv: f64 = 0.0;
    for w in plan.splines.windows(2) {
        jp = jp.max((w[0].position(w[0].duration) - w[1].position(0.0)).amax());
        jv = jv.max((w[0].velocity(w[0].duration) - w[1].velocity(0.0)).amax());
    }
    (jp, jv)
}

#[test]
fn standing_on_four_feet_moves_forward_inside_the_polygon() {
    let segs = vec![ComSegment {
        duration: 0.8,
        edges: square(),
        acceleration_may_jump: false,
    }];
    let plan = plan_com(
        &segs,
        &standing(0.5),
        &reference(0.3),
        &ComOptions::default(),
    )
    .expect("plan");
    assert!(worst_zmp_violation(&plan, &segs, 48) <= plan.zmp_slack + 1e-6);
    assert!(plan.position(0.8).x > 0.05, "{}", plan.position(0.8));
    assert!((plan.position(0.0) - Vector3::new(0.0, 0.0, 0.5)).amax() < 1e-9);
}

#[test]
fn trot_line_supports_keep_the_zmp_on_the_diagonals() {
    let lf = Vector2::new(0.3, 0.15);
    let rf = Vector2::new(0.3, -0.15);
    let lh = Vector2::new(-0.3, 0.15);
    let rh = Vector2::new(-0.3, -0.15);
    let segs = vec![
        ComSegment {
            duration: 0.4,
            edges: line(lf, rh, 0.0025),
            acceleration_may_jump: true,
        },
        ComSegment {
            duration: 0.4,
            edges: line(rf, lh, 0.0025),
            acceleration_may_jump: true,
        },
        ComSegment {
            duration: 0.4,
            edges: line(lf, rh, 0.0025),
            acceleration_may_jump: true,
        },
    ];
    let plan = plan_com(
        &segs,
        &standing(0.5),
        &reference(0.0),
        &ComOptions::default(),
    )
    .expect("plan");
    // 4x the constraint samples; between samples the ZMP may stray by a hair.
    let v = worst_zmp_violation(&plan, &segs, 24);
    assert!(
        v <= plan.zmp_slack + 1e-3,
        "dense violation {v} vs slack {}",
        plan.zmp_slack
    );
    assert!(!plan.fully_softened);
    let (jp, jv) = continuity(&plan);
    assert!(jp < 1e-9 && jv < 1e-9, "{jp} {jv}");
}

#[test]
fn pronk_flight_is_ballistic() {
    let segs = vec![
        ComSegment {
            duration: 0.3,
            edges: square(),
            acceleration_may_jump: false,
        },
        ComSegment {
            duration: 0.2,
            edges: vec![],
            acceleration_may_jump: true,
        },
        ComSegment {
            duration: 0.3,
            edges: square(),
            acceleration_may_jump: false,
        },
    ];
    let plan = plan_com(
        &segs,
        &standing(0.5),
        &reference(0.2),
        &ComOptions::default(),
    )
    .expect("plan");
    assert!(plan.splines[1].ballistic);
    // The CoM rises into the flight and stays near the reference height.
    assert!(plan.position(0.4).z > 0.52, "{}", plan.position(0.4));
    assert!(plan.height_slack < 0.1, "{}", plan.height_slack);
    // The height band holds on the stance samples (flight is ballistic, outside the band).
    let stance_times = (0..=6).chain(10..=16).map(|i| 0.05 * i as f64);
    for t in stance_times {
        let dz = (plan.position(t).z - 0.5).abs();
        assert!(
            dz <= plan.height_slack + 1e-6,
            "t {t}: {dz} vs {}",
            plan.height_slack
        );
    }
    let a = plan.acceleration(0.4);
    assert!((a - Vector3::new(0.0, 0.0, -9.81)).amax() < 1e-9, "{a}");
    let (jp, jv) = continuity(&plan);
    assert!(jp < 1e-9 && jv < 1e-9, "{jp} {jv}");
    // Liftoff and touchdown accelerations equal gravity (zero contact force).
    assert!((plan.splines[0].acceleration(0.3) - Vector3::new(0.0, 0.0, -9.81)).amax() < 1e-6);
    assert!((plan.splines[2].acceleration(0.0) - Vector3::new(0.0, 0.0, -9.81)).amax() < 1e-6);
}
