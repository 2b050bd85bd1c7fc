//! Third-party quadrupeds (PyPI's example-robot-data) in the page's designer,
//! natively: each loaded as a person loads a URDF, with no stance of its own,
//! stands on the generic bent-knee stance and trots forward without falling.
//! (The page stood them on the default robot's angles once: Go1 and A1, whose
//! hind knees cannot bend that way, fell.)
#![cfg(not(target_arch = "wasm32"))]

use quadcore::gait::{Gait, GaitPreset};
use quadcore::model::Quadruped;
use web::designer::Designer;

const ROBOTS: [&str; 7] = [
    "go1_description/urdf/go1.urdf",
    "a1_description/urdf/a1.urdf",
    "go2_description/urdf/go2.urdf",
    "anymal_c_simple_description/urdf/anymal.urdf",
    "anymal_b_simple_description/robots/anymal.urdf",
    "solo_description/robots/solo12.urdf",
    "hyq_description/robots/hyq_no_sensors.urdf",
];

/// Where example-robot-data keeps its URDFs: `QUADCORE_ERD_ROBOTS`, else the
/// project's virtual environment that `make setup-python` creates.
fn erd_robot(relative: &str) -> std::path::PathBuf {
    let root = std::env::var("QUADCORE_ERD_ROBOTS")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| {
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(
                "../.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots",
            )
        });
    let path = root.join(relative);
    assert!(
        path.exists(),
        "{} is missing: run `make setup-python` (or set QUADCORE_ERD_ROBOTS)",
        path.display()
    );
    path
}

fn clock() -> impl Fn() -> f64 {
    let t0 = std::time::Instant::now();
    move || t0.elapsed().as_secs_f64() * 1e3
}

#[test]
fn third_party_robots_stand_and_trot_in_the_designer() {
    let now = clock();
    let mut failures = Vec::new();
    for rel in ROBOTS {
        let text = std::fs::read_to_string(erd_robot(rel)).expect("readable");
        let robot = Quadruped::from_urdf_str(&text).expect("loads");
        let mut d = Designer::with_default_robot(Gait::preset(GaitPreset::Trot)).expect("designer");
        d.set_robot(robot, None)
            .expect("a robot the designer takes");
        d.run_for(1.5, &now);
        let z0 = d.sim.plant.state().q[2];
        let x0 = d.sim.plant.state().q[0];
        d.set_command(0.2, 0.0, 0.0);
        let mut min_z = f64::INFINITY;
        for _ in 0..30 {
            d.run_for(0.1, &now);
            min_z = min_z.min(d.sim.plant.state().q[2]);
        }
        let dx = d.sim.plant.state().q[0] - x0;
        let state = d.state();
        assert!(
            !state.fallen && state.fall_height < 0.8 * z0,
            "{rel}: standing at {z0:.3} m is reported fallen (below {:.3} m)",
            state.fall_height
        );
        let error = state.sim_error;
        println!(
            "{rel}: standing {z0:.3} m, lowest {min_z:.3} m, walked {dx:.3} m in 3 s at 0.2 m/s{}",
            error
                .as_deref()
                .map(|e| format!(", stopped: {e}"))
                .unwrap_or_default()
        );
        if error.is_some() || min_z < 0.8 * z0 || dx < 0.3 {
            failures.push(rel);
        }
    }
    assert!(
        failures.is_empty(),
        "fell, stopped or did not walk: {failures:?}"
    );
}
