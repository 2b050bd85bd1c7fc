//! Per-call cost of the state estimator's update. Prints one JSON line per
//! scenario: median and p99 in microseconds, each call timed on its own.
//!
//! `cargo bench -p quadcore --bench estimate`

use std::hint::black_box;
use std::time::Instant;

use nalgebra::Vector3;
use quadcore::estimate::{Estimator, EstimatorInput, EstimatorParams};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};

const DT: f64 = 0.0025;
const WARMUP: usize = 2000;
const SAMPLES: usize = 20000;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// A plausible sensor stream: joints oscillating about the standing pose,
/// a small attitude wobble, trotting contacts (or all feet down).
fn inputs(n: usize, trot: bool) -> Vec<EstimatorInput> {
    (0..n)
        .map(|i| {
            let t = i as f64 * DT;
            let (r, p, y) = (0.03 * (3.0 * t).sin(), 0.04 * (2.5 * t).sin(), 0.1 * t);
            let q = nalgebra::UnitQuaternion::from_euler_angles(r, p, y);
            let mut joints = DEFAULT_STANDING_JOINTS;
            let mut rates = [0.0; 12];
            for (j, (x, v)) in joints.iter_mut().zip(rates.iter_mut()).enumerate() {
                let w = 6.0 + j as f64 * 0.3;
                *x += 0.05 * (w * t).sin();
                *v = 0.05 * w * (w * t).cos();
            }
            let phase = (t / 0.5).fract() < 0.5;
            let contacts = if trot {
                [phase, !phase, !phase, phase]
            } else {
                [true; 4]
            };
            EstimatorInput {
                dt: DT,
                imu_orientation: [q.w, q.i, q.j, q.k],
                imu_angular_velocity: Vector3::new(0.09 * (3.0 * t).cos(), 0.1, 0.1),
                imu_linear_acceleration: q.inverse()
                    * Vector3::new(0.5 * (6.0 * t).sin(), 0.0, 9.81),
                joint_positions: joints,
                joint_velocities: rates,
                contacts,
            }
        })
        .collect()
}

fn bench(name: &str, trot: bool) {
    let robot = default_robot();
    let mut est = Estimator::new(&robot, EstimatorParams::default());
    let stream = inputs(WARMUP + SAMPLES, trot);
    est.reset_on_ground(&stream[0]).expect("valid first sample");
    for input in &stream[..WARMUP] {
        black_box(est.update(black_box(input)).is_ok());
    }
    let mut times = Vec::with_capacity(SAMPLES);
    let mut rejected = 0usize;
    for input in &stream[WARMUP..] {
        let t = Instant::now();
        let ok = est.update(black_box(input)).is_ok();
        times.push(t.elapsed().as_secs_f64() * 1e6);
        rejected += usize::from(!black_box(ok));
    }
    times.sort_by(f64::total_cmp);
    println!(
        "{{\"bench\":\"estimate_update\",\"scenario\":\"{name}\",\"calls\":{SAMPLES},\"median_us\":{:.3},\"p99_us\":{:.3},\"max_us\":{:.3},\"rejected\":{rejected}}}",
        percentile(&times, 0.5),
        percentile(&times, 0.99),
        times[times.len() - 1]
    );
}

fn main() {
    bench("four_feet_down", false);
    bench("trot", true);
}
