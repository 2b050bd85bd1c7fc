//! Per-call cost of the rigid-body algorithms. Prints one JSON line per robot
//! and algorithm: median and p99 in microseconds over batches of calls.
//!
//! `cargo bench -p quadcore --bench dynamics -- [NAME=URDF ...]` (the default robot always).

use std::hint::black_box;

use quadcore::model::default_robot::DEFAULT_ROBOT_URDF;
use quadcore::model::{aba, crba, rnea, Data, FootKinematics, Quadruped};

const BATCH: usize = 20;
const SAMPLES: usize = 2000;

#[path = "../tests/support/rng.rs"]
mod rng;
#[path = "support/timing.rs"]
mod timing;

/// Times `f` in batches (one clock read per batch) and returns per-call (median, p99) in us.
fn time<F: FnMut(usize)>(f: F) -> (f64, f64) {
    timing::time_batched(2000, SAMPLES, BATCH, f)
}

fn states(robot: &Quadruped, n: usize) -> Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let mut rng = rng::XorShift(12345);
    let mut next = move || rng.next();
    let (nq, nv) = (robot.model.nq(), robot.model.nv());
    (0..n)
        .map(|_| {
            let mut q: Vec<f64> = (0..nq).map(|_| next()).collect();
            let norm = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
            q[3..7].iter_mut().for_each(|x| *x /= norm);
            (
                q,
                (0..nv).map(|_| next()).collect(),
                (0..nv).map(|_| next()).collect(),
            )
        })
        .collect()
}

fn bench_robot(name: &str, robot: &Quadruped) {
    let model = &robot.model;
    let mut data = Data::new(model);
    let mut feet = FootKinematics::new(model);
    let st = states(robot, 64);
    let pick = |i: usize| &st[i % st.len()];
    bench(name, "rnea", |i| {
        let (q, u, du) = pick(i);
        black_box(rnea(model, &mut data, q, u, du));
    });
    bench(name, "crba", |i| {
        let (q, _, _) = pick(i);
        black_box(crba(model, &mut data, q));
    });
    bench(name, "aba", |i| {
        let (q, u, tau) = pick(i);
        black_box(aba(model, &mut data, q, u, tau));
    });
    bench(name, "feet", |i| {
        let (q, u, _) = pick(i);
        feet.update(robot, &mut data, q, u);
        black_box(&feet);
    });
}

/// Times `f` ([`time`]) and prints its JSON line.
fn bench<F: FnMut(usize)>(robot: &str, alg: &str, f: F) {
    let (median, p99) = time(f);
    println!(
        "{{\"robot\":\"{robot}\",\"algorithm\":\"{alg}\",\"median_us\":{median:.4},\"p99_us\":{p99:.4}}}"
    );
}

fn main() {
    let mut robots = vec![(
        "default".to_string(),
        Quadruped::from_urdf_str(DEFAULT_ROBOT_URDF).expect("default robot"),
    )];
    for arg in std::env::args().skip(1).filter(|a| a.contains('=')) {
        let (name, path) = arg.split_once('=').expect("NAME=URDF");
        let text = std::fs::read_to_string(path).expect("robot file readable");
        match Quadruped::from_urdf_str(&text) {
            Ok(r) => robots.push((name.to_string(), r)),
            Err(e) => eprintln!("skipping {name}: {e}"),
        }
    }
    for (name, robot) in &robots {
        bench_robot(name, robot);
    }
}
