//! CoM SQP on hand-built support sequences (polygons, lines, flights).

use nalgebra::{Vector2, Vector3};
use quadcore::plan::com::{plan_com, ComOptions, ComPlan, ComSegment, ComState, PathReference};

#[path = "support/rng.rs"]
mod rng;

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

/// The linearized ZMP rows are the exact first-order expansion of the nonlinear
/// constraint in the spline coefficients (checked against finite differences).
#[test]
fn zmp_rows_are_the_gradient_of_the_nonlinear_constraint() {
    use nalgebra::DVector;
    use quadcore::plan::com::problem::{layout, sample_state, zmp_rows, Linearization};
    use quadcore::plan::com::zmp::edge_constraint;
    let segs = vec![
        ComSegment {
            duration: 0.3,
            edges: square(),
            acceleration_may_jump: false,
        },
        ComSegment {
            duration: 0.25,
            edges: square(),
            acceleration_may_jump: false,
        },
    ];
    let opts = ComOptions::default();
    let (vars, samples) = layout(&segs, &opts, false);
    let mut rng = rng::XorShift(5);
    let mut next = || rng.next();
    let x0 = DVector::from_fn(vars.n, |_, _| next());
    let dir = DVector::from_fn(vars.n, |_, _| next());
    let (a, b) = zmp_rows(
        &segs,
        &vars,
        &samples,
        Linearization::Iterate(&x0),
        0.5,
        9.81,
    )
    .to_dense(vars.n);
    let eps = 1e-6;
    let mut row = 0;
    for smp in &samples {
        let blk = vars.block[smp.segment].expect("stance");
        for (d, r) in &segs[smp.segment].edges {
            let h = |x: &DVector<f64>| {
                let (p, acc) = sample_state(x, blk, smp.t);
                edge_constraint(d, *r, &p, &acc, 9.81)
            };
            let fd = (h(&(&x0 + &dir * eps)) - h(&(&x0 - &dir * eps))) / (2.0 * eps);
            let mut lin = -(a.row(row) * &dir)[0];
            if let Some(s) = smp.slack {
                lin += a[(row, s)] * dir[s]; // the slack column is not part of h
            }
            assert!(
                (fd - lin).abs() < 1e-5 * fd.abs().max(1.0),
                "row {row}: {fd} vs {lin}"
            );
            let at_x0 = -(a.row(row) * &x0)[0]
                + smp.slack.map(|s| a[(row, s)] * x0[s]).unwrap_or(0.0)
                + b[row];
            assert!((at_x0 - h(&x0)).abs() < 1e-9 * h(&x0).abs().max(1.0));
            row += 1;
        }
    }
}

#[test]
fn warm_start_from_the_previous_plan_converges_no_slower() {
    use quadcore::plan::com::plan_com_warm;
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
    let opts = ComOptions::default();
    let cold = plan_com(&segs, &standing(0.5), &reference(0.2), &opts).expect("cold");
    let warm = plan_com_warm(
        &segs,
        &standing(0.5),
        &reference(0.2),
        &opts,
        Some((&cold, 0.0)),
    )
    .expect("warm");
    assert!(
        warm.iterations <= cold.iterations,
        "{} vs {}",
        warm.iterations,
        cold.iterations
    );
    assert!((warm.position(0.6) - cold.position(0.6)).amax() < 1e-3);
}

#[test]
fn switching_finds_the_closest_point_of_the_new_plan() {
    use nalgebra::Matrix3;
    use quadcore::plan::com::switch_time;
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
    let target = plan.position(0.41);
    let t = switch_time(&plan, &target, 0.05, 0.6, &Matrix3::identity());
    assert!((t - 0.41).abs() < 1e-4, "{t}");
    // The search starts at the computation time: a point behind it is not chosen.
    let early = plan.position(0.02);
    let t = switch_time(&plan, &early, 0.1, 0.5, &Matrix3::identity());
    assert!((t - 0.1).abs() < 1e-6, "{t}");
}

/// The active set solves the QP in junction states (`plan::com::hermite`),
/// clarabel in the spline coefficients: the same plan, on a horizon that
/// starts and ends in flight, with polygons, lines whose accelerations may
/// jump and a flight between.
#[test]
fn junction_states_and_coefficients_give_the_same_plan() {
    use quadcore::plan::com::QpBackend;
    let lf = Vector2::new(0.3, 0.15);
    let rf = Vector2::new(0.3, -0.15);
    let lh = Vector2::new(-0.3, 0.15);
    let rh = Vector2::new(-0.3, -0.15);
    let seg = |duration: f64, edges: Vec<(Vector2<f64>, f64)>, jump: bool| ComSegment {
        duration,
        edges,
        acceleration_may_jump: jump,
    };
    let segs = vec![
        seg(0.05, vec![], true),
        seg(0.25, square(), false),
        seg(0.02, square(), true),
        seg(0.3, line(lf, rh, 0.0025), true),
        seg(0.3, line(rf, lh, 0.0025), true),
        seg(0.1, vec![], true),
        seg(0.3, square(), false),
        seg(0.08, vec![], true),
    ];
    let mut start = standing(0.5);
    start.v = Vector3::new(0.2, 0.05, 0.3);
    let plan = |backend| {
        let options = ComOptions {
            backend,
            ..ComOptions::default()
        };
        plan_com(&segs, &start, &reference(0.3), &options).expect("plan")
    };
    let (states, coefficients) = (plan(QpBackend::ActiveSet), plan(QpBackend::Clarabel));
    let horizon: f64 = segs.iter().map(|s| s.duration).sum();
    let (mut worst, mut worst_a): (f64, f64) = (0.0, 0.0);
    for i in 0..=400 {
        let t = horizon * i as f64 / 400.0;
        worst = worst.max((states.position(t) - coefficients.position(t)).amax());
        worst_a = worst_a.max((states.acceleration(t) - coefficients.acceleration(t)).amax());
    }
    assert!(worst < 1e-4, "the plans differ by {worst} m");
    assert!(
        worst_a < 1e-3,
        "the accelerations differ by {worst_a} m/s^2"
    );
    let (jp, jv) = continuity(&states);
    assert!(jp < 1e-9 && jv < 1e-9, "{jp} {jv}");
    // The start holds exactly, carried over the first flight.
    let tf = 0.05;
    let p = start.p + start.v * tf + Vector3::new(0.0, 0.0, -0.5 * 9.81 * tf * tf);
    assert!((states.position(tf) - p).amax() < 1e-9);
}

#[test]
fn a_replan_starts_from_the_rows_that_held_and_ends_where_a_cold_one_does() {
    use quadcore::plan::com::plan_com_warm;
    use quadcore::plan::com::problem::RowKind;
    use quadcore::plan::com::zmp::edge_constraint;
    let (lf, rf) = (Vector2::new(0.3, 0.15), Vector2::new(0.3, -0.15));
    let (lh, rh) = (Vector2::new(-0.3, 0.15), Vector2::new(-0.3, -0.15));
    let segs: Vec<ComSegment> = [line(lf, rh, 0.0025), line(rf, lh, 0.0025)]
        .iter()
        .cycle()
        .take(3)
        .map(|edges| ComSegment {
            duration: 0.4,
            edges: edges.clone(),
            acceleration_may_jump: true,
        })
        .collect();
    let opts = ComOptions::default();
    let cold = plan_com(&segs, &standing(0.5), &reference(0.3), &opts).expect("cold");
    // The tags name the rows that hold: each active ZMP row past the
    // softened start has the ZMP on its edge (a tag one row off would name
    // an edge of a sample the ZMP is inside of).
    let zmp: Vec<_> = cold
        .active_rows
        .iter()
        .filter_map(|r| match r.kind {
            RowKind::Zmp { normal, offset } if r.time > 0.1 => Some((r.time, normal, offset)),
            _ => None,
        })
        .collect();
    assert!(zmp.len() >= 4, "{} active ZMP rows", zmp.len());
    for (t, d, r) in zmp {
        // At a segment's end the acceleration may jump: the row is the end
        // sample's of one segment or the first of the next.
        let h = [t - 1e-9, t + 1e-9]
            .map(|t| edge_constraint(&d, r, &cold.position(t), &cold.acceleration(t), 9.81).abs());
        let h = h[0].min(h[1]);
        assert!(h < 1e-3, "the row at {t} s is {h} off its edge");
    }
    assert!(cold.active_rows.windows(2).all(|w| w[0].time <= w[1].time));
    // Started from those rows or from none, a re-plan finds the same plan.
    let mut bare = cold.clone();
    bare.active_rows.clear();
    let replan = |from: &ComPlan| {
        plan_com_warm(
            &segs,
            &standing(0.5),
            &reference(0.3),
            &opts,
            Some((from, 0.0)),
        )
        .expect("re-plan")
    };
    let (warm, unwarmed) = (replan(&cold), replan(&bare));
    for t in [0.1, 0.35, 0.6, 0.95, 1.15] {
        let d = (warm.position(t) - unwarmed.position(t)).amax();
        assert!(d < 1e-7, "{d} m apart at {t} s");
    }
}

#[test]
fn a_replan_matches_rows_by_kind_edge_and_shifted_time() {
    use quadcore::plan::com::problem::{warm_rows, RowKind, RowTag};
    let edge = |x: f64, offset: f64| RowKind::Zmp {
        normal: Vector2::new(x, (1.0 - x * x).sqrt()),
        offset,
    };
    let tag = |time: f64, kind: RowKind| RowTag {
        time,
        window: 0.01,
        kind,
    };
    // Active in the plan before, 0.05 s older.
    let previous = [
        tag(0.0, RowKind::BandCap),
        tag(0.10, edge(1.0, 0.2)),
        tag(0.20, RowKind::HeightBelowBand),
    ];
    let rows = [
        tag(0.05, edge(1.0, 0.2)),  // the same edge at the same instant
        tag(0.05, edge(1.0, 0.25)), // a foothold moved 5 cm: within 10
        tag(0.08, edge(1.0, 0.2)),  // 0.03 s off
        tag(0.05, edge(0.0, 0.2)),  // another edge
        tag(0.15, RowKind::HeightBelowBand),
        tag(0.15, RowKind::HeightAboveBand),
        tag(0.20, RowKind::HeightBelowBand), // unshifted: 0.05 s off
        tag(0.0, RowKind::BandCap),          // the whole horizon's
        tag(0.0, RowKind::BandNonNegative),
    ];
    assert_eq!(warm_rows(&rows, &previous, 0.05), vec![0, 1, 4, 7]);
    assert!(warm_rows(&rows, &[], 0.05).is_empty());
}
