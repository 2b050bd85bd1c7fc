//! Physics plant step time for the default robot standing under PD control
//! (kp 200, kd 5 to the standing joints), after settling. Prints JSON lines:
//! median and p99 of single steps in microseconds, and the real-time factor
//! (dt / median step time), for 1 and 4 substeps.
//!
//! `cargo bench -p quadcore --bench sim`

use std::time::Instant;

use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::sim::{Plant, PlantSettings};

const SETTLE: usize = 1000;
const SAMPLES: usize = 5000;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

fn pd_step(plant: &mut Plant) {
    let s = plant.state();
    let mut tau = [0.0; 12];
    for j in 0..12 {
        tau[j] = 200.0 * (DEFAULT_STANDING_JOINTS[j] - s.q[7 + j]) - 5.0 * s.u[6 + j];
    }
    plant.step(&tau);
}

fn bench(substeps: usize) {
    let robot = default_robot();
    let settings = PlantSettings {
        solver_iterations: substeps,
        ..PlantSettings::default()
    };
    let mut plant = Plant::new(&robot, settings).expect("default robot builds");
    let q = robot.standing_configuration(&DEFAULT_STANDING_JOINTS, 0.01);
    plant.reset(&q, &[0.0; 18]).expect("valid state");
    for _ in 0..SETTLE {
        pd_step(&mut plant);
    }
    let mut samples = Vec::with_capacity(SAMPLES);
    for _ in 0..SAMPLES {
        let t = Instant::now();
        pd_step(&mut plant);
        samples.push(t.elapsed().as_secs_f64() * 1e6);
    }
    samples.sort_by(f64::total_cmp);
    let median = percentile(&samples, 0.5);
    let p99 = percentile(&samples, 0.99);
    let dt_us = plant.dt() * 1e6;
    println!(
        "{{\"bench\":\"sim_step\",\"robot\":\"default\",\"substeps\":{substeps},\"dt_s\":{},\"median_us\":{median:.2},\"p99_us\":{p99:.2},\"real_time_factor\":{:.1},\"samples\":{SAMPLES},\"final_height_m\":{:.4}}}",
        plant.dt(),
        dt_us / median,
        plant.state().q[2]
    );
}

fn main() {
    bench(1);
    bench(4);
}
