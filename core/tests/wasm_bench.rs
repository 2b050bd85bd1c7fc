//! Timings of the planner and the whole-body controller compiled to wasm32, run
//! by `make bench` under node (`--nocapture` prints them). Wall time from
//! `Date.now()` (milliseconds) over many calls. Native builds compile nothing here.
#![cfg(target_arch = "wasm32")]

use nalgebra::Vector3;
use quadcore::control::{MotionReference, WbcSettings, WholeBodyController};
use quadcore::gait::{Gait, GaitPreset};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::plan::motion::{plan_motion, PlannerSettings, VelocityCommand};
use wasm_bindgen::JsCast;
use wasm_bindgen_test::{console_log, wasm_bindgen_test};

#[path = "support/wbc_fixture.rs"]
mod wbc_fixture;
use wbc_fixture::{lifted_feet, standing_reference};

#[path = "support/planning.rs"]
mod planning;
use planning::{command, default_planning};

/// `performance.now()` (sub-millisecond where the engine allows; node does).
fn now_ms() -> f64 {
    let perf = js_sys::Reflect::get(&js_sys::global(), &"performance".into()).ok();
    let now = perf
        .as_ref()
        .and_then(|p| js_sys::Reflect::get(p, &"now".into()).ok())
        .and_then(|f| f.dyn_into::<js_sys::Function>().ok());
    match (perf, now) {
        (Some(p), Some(f)) => f
            .call0(&p)
            .ok()
            .and_then(|v| v.as_f64())
            .unwrap_or_else(js_sys::Date::now),
        _ => js_sys::Date::now(),
    }
}

/// Calls `f` 30 times: the median and p99 of its wall time (ms) and its
/// last result.
fn timed<T>(mut f: impl FnMut() -> T) -> (f64, f64, T) {
    const N: usize = 30;
    let mut times = Vec::with_capacity(N);
    let mut last = None;
    for _ in 0..N {
        let t0 = now_ms();
        let r = f();
        times.push(now_ms() - t0);
        last = Some(r);
    }
    times.sort_by(f64::total_cmp);
    let median = times[N / 2];
    let p99 = times[((N - 1) as f64 * 0.99).round() as usize];
    (median, p99, last.expect("N > 0"))
}

#[wasm_bindgen_test]
fn wasm_timings() {
    let (robot, start, settings) = default_planning();
    let cmd = command(0.5, 0.0, 0.0);
    // Warm-up: the engine compiles hot wasm functions in tiers.
    let mut clarabel = settings;
    clarabel.com.backend = quadcore::plan::com::QpBackend::Clarabel;
    let plan_trot = |s: &PlannerSettings| {
        plan_motion(
            &robot,
            &Gait::preset(GaitPreset::Trot),
            &start,
            &cmd,
            s,
            None,
        )
        .expect("plans")
    };
    for s in [&settings, &clarabel] {
        for _ in 0..10 {
            plan_trot(s);
        }
    }
    let t0 = js_sys::Date::now();
    for _ in 0..20 {
        plan_trot(&clarabel);
    }
    console_log!(
        "wasm-bench {{\"name\":\"plan_trot_clarabel\",\"mean_ms\":{:.3}}}",
        (js_sys::Date::now() - t0) / 20.0
    );
    // Every preset, cold (no warm start), per call: median and p99, SQP iterations.
    for preset in GaitPreset::ALL {
        let gait = Gait::preset(preset);
        let (median, p99, plan) =
            timed(|| plan_motion(&robot, &gait, &start, &cmd, &settings, None).expect("plans"));
        let iterations = plan.com.iterations;
        console_log!(
            "wasm-bench {{\"name\":\"plan_{}\",\"median_ms\":{median:.3},\"p99_ms\":{p99:.3},\"sqp_iterations\":{iterations}}}",
            preset.name()
        );
    }
    // Every preset re-planned as the control loop does: the walk settled,
    // planned again 50 ms after the plan before, warm from it.
    for preset in GaitPreset::ALL {
        let gait = Gait::preset(preset);
        let s = quadcore::plan::verdict::settle(
            &robot,
            &DEFAULT_STANDING_JOINTS,
            &gait,
            &cmd,
            &settings,
        )
        .expect("settles");
        let warm = Some((&s.previous, s.shift));
        let (median, p99, plan) =
            timed(|| plan_motion(&robot, &gait, &s.start, &cmd, &settings, warm).expect("plans"));
        assert!(plan.body.is_some());
        console_log!(
            "wasm-bench {{\"name\":\"replan_{}\",\"median_ms\":{median:.3},\"p99_ms\":{p99:.3}}}",
            preset.name()
        );
    }
    let q = robot.standing_configuration(&DEFAULT_STANDING_JOINTS, 0.0);
    let u = vec![0.0; 18];
    let mut wbc = WholeBodyController::new(&robot, WbcSettings::default());
    for (name, contacts) in [
        ("wbc_4_contacts", [true; 4]),
        ("wbc_3_contacts", [false, true, true, true]),
        ("wbc_2_contacts", [true, false, false, true]),
    ] {
        let reference = MotionReference {
            feet: lifted_feet(&start, 0.03, Vector3::zeros()),
            contacts,
            ..standing_reference(&start)
        };
        // Warm-up (tiered compilation), then timing.
        for _ in 0..200 {
            wbc.compute(&robot, &q, &u, &reference).expect("controls");
        }
        // Per call (performance.now: node gives microsecond resolution).
        let n = 2000;
        let mut times = Vec::with_capacity(n);
        for _ in 0..n {
            let t0 = now_ms();
            wbc.compute(&robot, &q, &u, &reference).expect("controls");
            times.push((now_ms() - t0) * 1e3);
        }
        times.sort_by(f64::total_cmp);
        let median = times[n / 2];
        let p99 = times[(n - 1) * 99 / 100];
        console_log!(
            "wasm-bench {{\"name\":\"{name}\",\"median_us\":{median:.1},\"p99_us\":{p99:.1}}}"
        );
    }
}

/// The closed loop the page runs, in wasm: trot at 0.5 m/s for 6 s after 1 s
/// standing, timed per part (physics steps, control ticks incl. re-plans), and
/// given as the cost of one 60 fps frame of simulated time (1/60 s) and as the
/// real-time factor. The page's frame budget is 16.7 ms for this plus drawing.
#[wasm_bindgen_test]
fn wasm_closed_loop() {
    use quadcore::control::{ClosedLoop, Locomotion, LocomotionSettings};
    use quadcore::sim::{Plant, PlantSettings};
    let robot = default_robot();
    let mut plant = Plant::new(&robot, PlantSettings::default()).expect("plant");
    let q = robot.standing_configuration(&DEFAULT_STANDING_JOINTS, 0.005);
    plant.reset(&q, &[0.0; 18]).expect("reset");
    let settings = LocomotionSettings::for_robot(&robot, &DEFAULT_STANDING_JOINTS);
    let control = Locomotion::new(robot, Gait::preset(GaitPreset::Trot), settings);
    let mut sim = ClosedLoop::new(plant, control, 0.0025);
    // Standing first (same code path as walking for the physics).
    sim.run_until(1.0, &VelocityCommand::default(), |_, _| {})
        .expect("stands");
    let m = sim.measurement();
    sim.control.walk(&m);
    let cmd = command(0.5, 0.0, 0.0);
    let (mut physics_ms, mut control_ms) = (0.0, 0.0);
    let mut ticks = Vec::new();
    let wall0 = now_ms();
    let end = sim.plant.time() + 6.0;
    while sim.plant.time() < end {
        if sim.control_due() {
            let t0 = now_ms();
            sim.control_tick(&cmd).expect("controls");
            let dt = now_ms() - t0;
            control_ms += dt;
            ticks.push(dt * 1e3);
        }
        let t0 = now_ms();
        sim.physics_step().expect("the plant steps");
        physics_ms += now_ms() - t0;
    }
    let wall = now_ms() - wall0;
    let z = sim.plant.state().q[2];
    assert!(
        z > 0.35,
        "the trot fell in the wasm bench (base at {z:.3} m)"
    );
    ticks.sort_by(f64::total_cmp);
    let per_frame = |ms: f64| ms / 6.0 / 60.0;
    console_log!(
        "wasm-bench {{\"name\":\"closed_loop_trot\",\"real_time_factor\":{:.2},\"per_frame_ms\":{:.2},\"physics_per_frame_ms\":{:.2},\"control_per_frame_ms\":{:.2},\"control_tick_median_us\":{:.1},\"control_tick_p99_us\":{:.1}}}",
        6000.0 / wall,
        per_frame(wall),
        per_frame(physics_ms),
        per_frame(control_ms),
        ticks[ticks.len() / 2],
        ticks[(ticks.len() - 1) * 99 / 100]
    );
}
