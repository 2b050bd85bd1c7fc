//! One planned horizon per gait preset (0.5 m/s forward from standing): the
//! point-mass planner and its CoM SQP, cold and warm-started from the
//! previous plan; then the body plan alone (its sparse QP and the legs'
//! inverse kinematics, docs/ALGORITHMS.md 10), which `plan_motion` adds where
//! `PlannerSettings::body` is set, of a horizon re-planned 50 ms into the
//! settled walk: by clarabel and by the sparse active-set method, cold and
//! warm-started from the plan before (the control loop's case). Prints one
//! JSON line per preset and mode: median and p99 in milliseconds.
//!
//! The whole re-plan is timed first with glibc's default heap (`"heap":
//! "default"`), then everything runs with freed memory kept, as `quadctl`
//! runs (`native/src/heap.rs`, `"heap": "kept"`).

#[path = "../../native/src/heap.rs"]
mod heap;

use std::time::Instant;

use nalgebra::Vector2;
use quadcore::gait::{Gait, GaitPreset};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::plan::com::QpBackend;
use quadcore::plan::motion::{plan_motion, PlanStart, PlannerSettings, VelocityCommand};
use quadcore::plan::srb::{plan_srb, SrbSettings};
use quadcore::plan::verdict::{settle, Settled, SETTLING_REPLAN_PERIOD};

/// Calls `f` `RUNS` times: the median and p99 of its wall time (ms) and
/// its last result.
fn timed<T>(mut f: impl FnMut() -> T) -> (f64, f64, T) {
    let mut times = Vec::with_capacity(RUNS);
    let mut last = None;
    for _ in 0..RUNS {
        let t = Instant::now();
        let r = f();
        times.push(t.elapsed().as_secs_f64() * 1e3);
        last = Some(r);
    }
    times.sort_by(f64::total_cmp);
    let median = times[RUNS / 2];
    let p99 = times[((RUNS - 1) as f64 * 0.99).round() as usize];
    (median, p99, last.expect("RUNS > 0"))
}

const RUNS: usize = 30;

/// Cycles of the settled walk the re-plan chain runs.
const CHAIN_CYCLES: f64 = 4.0;

/// The whole re-plan as the control loop makes it (point-mass CoM SQP and
/// body plan, both warm) 50 ms into the settled walk: what the real-time
/// budget asks. Prints its line; returns the walk and the plan.
fn time_replan(
    robot: &quadcore::model::quadruped::Quadruped,
    gait: &Gait,
    cmd: &VelocityCommand,
    settings: &PlannerSettings,
    heap: &str,
) -> Option<(Settled, quadcore::plan::motion::MotionPlan)> {
    let s = settle(robot, &DEFAULT_STANDING_JOINTS, gait, cmd, settings).ok()?;
    let (median, p99, replanned) = timed(|| {
        plan_motion(
            robot,
            gait,
            &s.start,
            cmd,
            settings,
            Some((&s.previous, s.shift)),
        )
    });
    let plan = replanned.ok()?;
    println!(
        "{{\"gait\":\"{}\",\"replan\":true,\"heap\":\"{heap}\",\"median_ms\":{median:.3},\"p99_ms\":{p99:.3}}}",
        gait.name
    );
    Some((s, plan))
}

fn main() {
    let robot = default_robot();
    let start = PlanStart::standing(&robot, &DEFAULT_STANDING_JOINTS);
    let cmd = VelocityCommand {
        v: Vector2::new(0.5, 0.0),
        omega_z: 0.0,
    };
    {
        let settings = PlannerSettings::for_robot(&robot, &DEFAULT_STANDING_JOINTS);
        for preset in GaitPreset::ALL {
            time_replan(&robot, &Gait::preset(preset), &cmd, &settings, "default");
        }
    }
    heap::keep_freed_memory();
    for backend in [QpBackend::Clarabel, QpBackend::ActiveSet] {
        let mut settings = PlannerSettings::for_robot(&robot, &DEFAULT_STANDING_JOINTS);
        settings.com.backend = backend;
        settings.body = None;
        for preset in GaitPreset::ALL {
            let gait = Gait::preset(preset);
            let Ok(first) = plan_motion(&robot, &gait, &start, &cmd, &settings, None) else {
                println!("{{\"gait\":\"{}\",\"error\":true}}", preset.name());
                continue;
            };
            for warm in [false, true] {
                let w = if warm { Some((&first, 0.0)) } else { None };
                let (median, p99, plan) = timed(|| {
                    plan_motion(&robot, &gait, &start, &cmd, &settings, w)
                        .expect("plans once, plans again")
                });
                let iterations = plan.com.iterations;
                println!(
                    "{{\"gait\":\"{}\",\"backend\":\"{backend:?}\",\"start\":\"{}\",\"median_ms\":{median:.3},\"p99_ms\":{p99:.3},\"sqp_iterations\":{iterations},\"variables\":{},\"equalities\":{},\"inequalities\":{}}}",
                    preset.name(),
                    if warm { "warm" } else { "cold" },
                    first.com.n_variables,
                    first.com.n_equalities,
                    first.com.n_inequalities
                );
            }
        }
    }
    let settings = PlannerSettings::for_robot(&robot, &DEFAULT_STANDING_JOINTS);
    let (model, body) = settings.body.expect("a body model by default");
    for preset in GaitPreset::ALL {
        let gait = Gait::preset(preset);
        // The control loop's case: the walk settled, re-planned 50 ms after
        // the plan before, whose working set starts the active-set method;
        // its plan is the one the body plans below are timed on.
        let Some((s, plan)) = time_replan(&robot, &gait, &cmd, &settings, "kept") else {
            continue;
        };
        assert!(plan.body.is_some());
        for backend in [QpBackend::Clarabel, QpBackend::ActiveSet] {
            let body = SrbSettings { backend, ..body };
            for warm in [false, true] {
                let previous = s
                    .previous
                    .body
                    .as_ref()
                    .filter(|_| warm)
                    .map(|b| (b, s.shift));
                let (median, p99, b) = timed(|| {
                    plan_srb(&robot, &model, &body, settings.com_height, &plan, previous)
                        .expect("a body plan")
                });
                let (steps, iterations) = (b.steps(), b.iterations);
                println!(
                    "{{\"gait\":\"{}\",\"body_plan\":true,\"backend\":\"{backend:?}\",\"start\":\"{}\",\"median_ms\":{median:.3},\"p99_ms\":{p99:.3},\"steps\":{steps},\"iterations\":{iterations}}}",
                    preset.name(),
                    if warm { "warm" } else { "cold" },
                );
            }
        }
    }
    // The walk the control loop plans: a chain of re-plans, each warm from
    // the one before, over CHAIN_CYCLES cycles of the settled walk. One
    // re-plan above is one working set; along the chain the body plan's
    // active set now and then does not settle and clarabel solves it,
    // which is what the real-time budget's worst case is made of.
    for preset in GaitPreset::ALL {
        let gait = Gait::preset(preset);
        let Ok(mut s) = settle(&robot, &DEFAULT_STANDING_JOINTS, &gait, &cmd, &settings) else {
            continue;
        };
        let replans = (CHAIN_CYCLES * gait.cycle / SETTLING_REPLAN_PERIOD).ceil() as usize;
        let mut times = Vec::with_capacity(replans);
        let (mut fallbacks, mut iterations) = (0usize, 0u64);
        for _ in 0..replans {
            let t = Instant::now();
            let Ok(next) = s.replan(&robot, &gait, &cmd, &settings) else {
                break;
            };
            times.push(t.elapsed().as_secs_f64() * 1e3);
            s = next;
            if let Some(b) = &s.previous.body {
                fallbacks += usize::from(b.fell_back);
                iterations += u64::from(b.iterations);
            }
        }
        if times.is_empty() {
            continue;
        }
        let n = times.len();
        times.sort_by(f64::total_cmp);
        let at = |q: f64| times[((n - 1) as f64 * q).round() as usize];
        println!(
            "{{\"gait\":\"{}\",\"replan_chain\":true,\"replans\":{n},\"median_ms\":{:.3},\"p90_ms\":{:.3},\"max_ms\":{:.3},\"body_fallbacks\":{fallbacks},\"body_iterations_mean\":{:.1}}}",
            preset.name(),
            at(0.5),
            at(0.9),
            times[n - 1],
            iterations as f64 / n as f64
        );
    }
}
