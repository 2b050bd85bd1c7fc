//! Per-call cost of the small planners: the foothold QP (docs/ALGORITHMS.md section 4) and the
//! swing trajectory (section 5). Prints one JSON line per case: median and
//! p99 in microseconds over batches of calls.
//!
//! `cargo bench -p quadcore --bench plan_small`
//!
//! Cases: `foothold_qp` (the whole `optimize_footholds`, clarabel),
//! `foothold_qp_build` (our side: references, polygons, the `DenseQp`),
//! `foothold_qp_setup` (build plus clarabel's setup, equilibration,
//! factorization and initial point: the solver capped at 0 iterations),
//! `foothold_projection` (the closed-form fast path), `swing_eval`,
//! `swing_retarget`, `swing_new`.

use std::hint::black_box;

use nalgebra::{Vector2, Vector3};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::plan::foothold::{
    foothold_qp, optimize_footholds, optimize_footholds_projection, FootholdInput, FootholdParams,
};
use quadcore::plan::swing::SwingTrajectory;
use quadcore::qp::{self, QpSettings};

const SAMPLES: usize = 3000;

#[path = "support/timing.rs"]
mod timing;

/// Times `f` in batches of `batch` calls (one clock read per batch) and
/// returns per-call (median, p99) in us.
fn time<F: FnMut(usize)>(batch: usize, f: F) -> (f64, f64) {
    timing::time_batched((2000 / batch).max(50), SAMPLES, batch, f)
}

fn report(name: &str, (median, p99): (f64, f64), extra: &str) {
    println!("{{\"name\":\"{name}\",\"median_us\":{median:.3},\"p99_us\":{p99:.3}{extra}}}");
}

#[path = "../tests/support/rng.rs"]
mod rng;
use rng::XorShift as Rng;

/// Trotting-like inputs around the default robot; about a quarter of them
/// command so fast that some reachability constraints are active.
fn inputs(n: usize) -> Vec<FootholdInput> {
    let robot = default_robot();
    let height = robot.standing_height(&DEFAULT_STANDING_JOINTS);
    let hips = std::array::from_fn(|k| robot.legs[k].hip_in_base);
    let mut rng = Rng(4242);
    (0..n)
        .map(|i| {
            let fast = if i % 4 == 0 { 4.0 } else { 1.0 };
            let v_ref = Vector2::new(rng.next() * fast, 0.3 * rng.next() * fast);
            let base_yaw = 3.0 * rng.next();
            let base = Vector3::new(5.0 * rng.next(), 5.0 * rng.next(), height);
            let next = |r: &mut Rng| 0.2 + 0.2 * r.next();
            let prev = std::array::from_fn(|k: usize| {
                base.xy() + hips[k].xy() + Vector2::new(0.05 * rng.next(), 0.05 * rng.next())
            });
            FootholdInput {
                base_position: base,
                base_yaw,
                base_velocity: Vector3::new(rng.next(), 0.3 * rng.next(), 0.0),
                v_ref,
                omega_ref: 0.5 * rng.next(),
                hips_in_base: hips,
                touchdown_in: [next(&mut rng), 0.05, 0.05, next(&mut rng)],
                stance_duration: [0.4; 4],
                previous: if i % 2 == 0 { Some(prev) } else { None },
                terrain_height: 0.0,
            }
        })
        .collect()
}

fn main() {
    let params = FootholdParams::default();
    let inputs = inputs(256);
    let n = inputs.len();

    let (mut iters, mut active) = (0u64, 0usize);
    for inp in &inputs {
        let plan = optimize_footholds(inp, &params).expect("bench input solves");
        iters += u64::from(plan.iterations);
        active += plan.reach_active.iter().filter(|a| **a).count();
    }
    let extra = format!(
        ",\"mean_iterations\":{:.2},\"active_feet_fraction\":{:.3}",
        iters as f64 / n as f64,
        active as f64 / (4 * n) as f64
    );

    let r = time(1, |i| {
        black_box(optimize_footholds(black_box(&inputs[i % n]), &params).ok());
    });
    report("foothold_qp", r, &extra);

    let r = time(10, |i| {
        black_box(foothold_qp(black_box(&inputs[i % n]), &params).ok());
    });
    report("foothold_qp_build", r, "");

    let zero_iter = QpSettings {
        tolerance: params.qp_tolerance,
        max_iterations: 0,
        ..QpSettings::default()
    };
    let r = time(1, |i| {
        if let Ok((qp, _)) = foothold_qp(black_box(&inputs[i % n]), &params) {
            black_box(qp::solve(&qp, &zero_iter).ok());
        }
    });
    report("foothold_qp_setup", r, "");

    let r = time(20, |i| {
        black_box(optimize_footholds_projection(black_box(&inputs[i % n]), &params).ok());
    });
    report("foothold_projection", r, "");

    let swing = SwingTrajectory::new(
        Vector3::new(0.35, 0.2, 0.0),
        0.0,
        Vector3::new(0.5, 0.22, 0.0),
        0.4,
        0.08,
    )
    .expect("valid swing");
    let r = time(200, |i| {
        black_box(black_box(&swing).eval(black_box((i % 1000) as f64 * 4e-4)));
    });
    report("swing_eval", r, "");

    let mut retargeted = swing.clone();
    retargeted
        .retarget(0.1, Vector3::new(0.55, 0.25, 0.02), 0.42)
        .expect("valid retarget");
    retargeted
        .retarget(0.25, Vector3::new(0.56, 0.24, 0.02), 0.42)
        .expect("valid retarget");
    let r = time(200, |i| {
        black_box(black_box(&retargeted).eval(black_box((i % 1000) as f64 * 4e-4)));
    });
    report("swing_eval_after_2_retargets", r, "");

    let r = time(50, |i| {
        let mut s = swing.clone();
        let t = 0.05 + (i % 100) as f64 * 3e-3;
        black_box(s.retarget(t, Vector3::new(0.55, 0.25, 0.02), 0.42).ok());
        black_box(s);
    });
    report("swing_clone_and_retarget", r, "");

    let r = time(50, |i| {
        let dx = (i % 100) as f64 * 1e-3;
        black_box(
            SwingTrajectory::new(
                Vector3::new(0.35, 0.2, 0.0),
                0.0,
                black_box(Vector3::new(0.5 + dx, 0.22, 0.0)),
                0.4,
                0.08,
            )
            .ok(),
        );
    });
    report("swing_new", r, "");
}
