//! Third-party quadrupeds (PyPI's example-robot-data) in the page's designer,
//! natively: each loaded as a person loads a URDF, with no stance of its own,
//! stands on the generic bent-knee stance and trots forward without falling,
//! and the view draws all of it although its visuals are mesh files.
//! (The page stood them on the default robot's angles once: Go1 and A1, whose
//! hind knees cannot bend that way, fell.)
#![cfg(not(target_arch = "wasm32"))]

#[path = "../../core/tests/support/erd.rs"]
mod erd;

use erd::erd_robot;
use quadcore::gait::{Gait, GaitPreset};
use quadcore::model::Quadruped;
use quadcore::model::Shape;
use web::designer::Designer;
use web::scene::{drawn_geometry, RobotScene};

const ROBOTS: [&str; 7] = [
    "go1_description/urdf/go1.urdf",
    "a1_description/urdf/a1.urdf",
    "go2_description/urdf/go2.urdf",
    "anymal_c_simple_description/urdf/anymal.urdf",
    "anymal_b_simple_description/robots/anymal.urdf",
    "solo_description/robots/solo12.urdf",
    "hyq_description/robots/hyq_no_sensors.urdf",
];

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
        let (mut min_z, mut body_contacts) = (f64::INFINITY, 0);
        for _ in 0..300 {
            d.run_for(0.01, &now);
            min_z = min_z.min(d.sim.plant.state().q[2]);
            body_contacts += usize::from(d.sim.plant.body_on_ground());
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
            "{rel}: standing {z0:.3} m, lowest {min_z:.3} m, walked {dx:.3} m in 3 s at 0.2 m/s, a leg or the base on the ground at {body_contacts} of 300 samples{}",
            error
                .as_deref()
                .map(|e| format!(", stopped: {e}"))
                .unwrap_or_default()
        );
        // The legs' bones meet the ground too: walking touches it with the feet alone.
        if error.is_some() || min_z < 0.8 * z0 || dx < 0.3 || body_contacts > 0 {
            failures.push(rel);
        }
    }
    assert!(
        failures.is_empty(),
        "fell, stopped, did not walk or touched the ground with more than the feet: {failures:?}"
    );
}

/// Mesh visuals (files a URDF does not carry) are drawn as the body's primitive
/// collision shapes, or as bones to the child joints and the feet: no mesh is
/// left, every body that had a visual has a piece, and the drawn robot, standing,
/// reaches from its feet on the ground up to its base. The stand-in cubes at
/// the meshes' origins, before, stopped at the knees on a Solo-12.
#[test]
fn third_party_robots_are_drawn_down_to_their_feet() {
    for rel in ROBOTS {
        let text = std::fs::read_to_string(erd_robot(rel)).expect("readable");
        let robot = Quadruped::from_urdf_str(&text).expect("loads");
        let drawn = drawn_geometry(&robot);
        assert!(
            drawn.iter().all(|g| !matches!(g.shape, Shape::Mesh { .. })),
            "{rel}: a mesh is left"
        );
        for v in &robot.model.visuals {
            assert!(
                drawn.iter().any(|g| g.body == v.body),
                "{rel}: body {} had a visual and has no piece",
                v.body
            );
        }
        let joints = robot.standing_joints(None);
        let mut scene = RobotScene::new(robot, Some(&joints[..]));
        let mut vertices = Vec::new();
        scene.build_vertices(&mut vertices);
        let (lo, hi) = web::scene::bounds(&vertices);
        let base = scene.base_position().z;
        println!(
            "{rel}: {} pieces, drawn from z {:.3} to {:.3} m, base at {base:.3} m",
            drawn.len(),
            lo.z,
            hi.z
        );
        assert!(
            lo.z.abs() < 0.04,
            "{rel}: the drawn robot stops at {:.3} m above the ground",
            lo.z
        );
        assert!(
            hi.z > base,
            "{rel}: the drawn robot is below its base ({:.3} m)",
            hi.z
        );
    }
}
