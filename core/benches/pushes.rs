//! How often the 0.5 m/s trot falls after the closed-loop suite's sideways
//! push (500 N for 50 ms, 25 N s), over 64 moments spread evenly through two
//! strides (6.25 ms off the suite's own grid): where in a stride a push comes
//! decides it, so survival is a share, not a yes (docs/ALGORITHMS.md 4.5).
//! Prints one JSON line: the moments tried, those after which the base fell
//! (below 0.35 m or tilted 0.5 rad within 3 s), and the wall time.
//!
//! `cargo bench -p quadcore --bench pushes`

use std::time::Instant;

use nalgebra::{Vector2, Vector3};
use quadcore::control::closed_loop::{tilt, ClosedLoop};
use quadcore::gait::{Gait, GaitPreset};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::plan::motion::VelocityCommand;

const MOMENTS: usize = 64;

/// Walks from standing, pushes at `at` and runs 3 s more: whether it fell.
fn falls_after_push_at(at: f64) -> bool {
    let robot = default_robot();
    let Ok(mut sim) = ClosedLoop::standing(
        &robot,
        &DEFAULT_STANDING_JOINTS,
        Gait::preset(GaitPreset::Trot),
        0.0025,
    ) else {
        return true;
    };
    if sim
        .run_until(1.0, &VelocityCommand::default(), |_, _| {})
        .is_err()
    {
        return true;
    }
    let m = sim.measurement();
    sim.control.walk(&m);
    let cmd = VelocityCommand {
        v: Vector2::new(0.5, 0.0),
        omega_z: 0.0,
    };
    if sim.run_until(at, &cmd, |_, _| {}).is_err() {
        return true;
    }
    sim.push(Vector3::new(0.0, 500.0, 0.0), 0.05);
    let mut fell = false;
    let ran = sim.run_until(at + 3.0, &cmd, |_, log| {
        let o = log.base_orientation;
        let q = [0.0, 0.0, 0.0, o[0], o[1], o[2], o[3]];
        fell |= log.base_position[2] <= 0.35 || tilt(&q) >= 0.5;
    });
    fell || ran.is_err()
}

fn main() {
    let start = Instant::now();
    let moments: Vec<f64> = (0..MOMENTS)
        .map(|k| 3.0 + 1.6 * k as f64 / MOMENTS as f64 + 0.00625)
        .collect();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let chunk = MOMENTS.div_ceil(threads);
    let mut fell: Vec<f64> = std::thread::scope(|s| {
        let jobs: Vec<_> = moments
            .chunks(chunk)
            .map(|c| {
                s.spawn(move || {
                    c.iter()
                        .copied()
                        .filter(|&t| falls_after_push_at(t))
                        .collect::<Vec<f64>>()
                })
            })
            .collect();
        jobs.into_iter()
            .flat_map(|j| j.join().unwrap_or_default())
            .collect()
    });
    fell.sort_by(f64::total_cmp);
    println!(
        "{}",
        serde_json::json!({
            "bench": "pushes",
            "moments": MOMENTS,
            "fell": fell.len(),
            "fell_at_s": fell,
            "wall_s": start.elapsed().as_secs_f64(),
        })
    );
}
