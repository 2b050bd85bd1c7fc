//! The hot paths allocate nothing once `Data` exists: counted by a global
//! allocator that tallies the allocations of the measuring thread only.

#[path = "support/alloc_count.rs"]
mod alloc_count;
use alloc_count::count;
#[path = "support/wbc_fixture.rs"]
mod wbc_fixture;

/// The tally is global and the tests run on parallel threads: a sanity
/// allocation counted in one test must not land in another's window.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

#[test]
fn dynamics_and_kinematics_do_not_allocate() {
    let _serial = serial();
    use quadcore::model::default_robot::default_robot;
    use quadcore::model::{
        aba, center_of_mass, crba, nonlinear_effects, rnea, Data, FootKinematics,
    };
    let robot = default_robot();
    let model = &robot.model;
    let mut data = Data::new(model);
    let mut feet = FootKinematics::new(model);
    let mut q = vec![0.1; model.nq()];
    q[3] = 1.0;
    let n = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
    q[3..7].iter_mut().for_each(|x| *x /= n);
    let u = vec![0.3; model.nv()];
    let du = vec![-0.2; model.nv()];
    // Sanity: the counter does see allocations.
    assert!(count(|| drop(std::hint::black_box(vec![1u8; 16]))) >= 1);
    let n = count(|| {
        for _ in 0..10 {
            rnea(model, &mut data, &q, &u, &du);
            nonlinear_effects(model, &mut data, &q, &u);
            crba(model, &mut data, &q);
            aba(model, &mut data, &q, &u, &du);
            center_of_mass(model, &mut data, &q);
            feet.update(&robot, &mut data, &q, &u);
        }
    });
    assert_eq!(n, 0, "the hot paths allocated {n} times");
}

/// A whole-body controller tick allocates nothing after its first tick, for
/// every contact count (and every set of feet), also when the torque limits
/// bind and the hierarchy takes its slack-QP fallback.
#[test]
fn whole_body_controller_ticks_do_not_allocate() {
    let _serial = serial();
    use nalgebra::Vector3;
    use quadcore::control::{MotionReference, WbcSettings, WholeBodyController};
    let (robot, start, q) = wbc_fixture::standing_robot();
    let mut u = vec![0.0; 18];
    u[0] = 0.3;
    u[5] = 0.1;
    u[8] = -0.5;
    let reference = |contacts: [bool; 4]| MotionReference {
        com_position: start.com.p + Vector3::new(0.01, 0.0, 0.0),
        com_velocity: Vector3::new(0.3, 0.0, 0.0),
        com_acceleration: Vector3::new(0.0, 0.0, 0.5),
        feet: wbc_fixture::lifted_feet(&start, 0.05, Vector3::new(0.5, 0.0, 0.2)),
        contacts,
        ..wbc_fixture::standing_reference(&start)
    };
    let tight = WbcSettings {
        torque_limit_scale: 0.05,
        ..WbcSettings::default()
    };
    let mut fallback_seen = false;
    // Fast joints: the contact constraints need torques the tight limits do not give.
    let fast: Vec<f64> = (0..18)
        .map(|i| {
            if i < 6 {
                u[i]
            } else {
                6.0 * (i as f64 - 11.5).signum()
            }
        })
        .collect();
    for (settings, u) in [(WbcSettings::default(), &u), (tight, &fast)] {
        let u = &u[..];
        let mut wbc = WholeBodyController::new(&robot, settings);
        // Warm-up: the first tick.
        wbc.compute(&robot, &q, u, &reference([true; 4]))
            .expect("controls");
        for nc in 0..=4usize {
            for set in 0..16u32 {
                if set.count_ones() as usize != nc {
                    continue;
                }
                let contacts = std::array::from_fn(|k| set & (1 << k) != 0);
                let r = reference(contacts);
                let mut out = None;
                let n = count(|| {
                    for _ in 0..3 {
                        out = Some(wbc.compute(&robot, &q, u, &r));
                    }
                });
                let out = out.expect("ran").expect("controls");
                fallback_seen |= out.slacks.iter().any(|s| *s > 0.0);
                assert_eq!(n, 0, "{nc} contacts ({contacts:?}): {n} allocations");
            }
        }
    }
    assert!(
        fallback_seen,
        "the tight torque limits should need slack somewhere"
    );
}

/// One control tick as counted: its time, the allocations of `step`, and
/// whether it (re-)planned.
struct CountedTick {
    time: f64,
    allocations: usize,
    replanned: bool,
}

/// Walks `preset` at 0.3 m/s in the plant for 3 s from the standing pose and
/// counts the allocations of every control tick. With `external`, the planner
/// is off the tick (as the bridge runs it): each posed job is solved and handed
/// back outside the count. Returns the ticks and the number of jobs.
fn counted_walk(preset: quadcore::gait::GaitPreset, external: bool) -> (Vec<CountedTick>, usize) {
    use nalgebra::Vector2;
    use quadcore::control::{ClosedLoop, Locomotion, LocomotionSettings};
    use quadcore::gait::Gait;
    use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
    use quadcore::plan::motion::VelocityCommand;
    use quadcore::sim::{Plant, PlantSettings};
    let robot = default_robot();
    let mut plant = Plant::new(&robot, PlantSettings::default()).expect("plant");
    let q = robot.standing_configuration(&DEFAULT_STANDING_JOINTS, 0.005);
    plant.reset(&q, &[0.0; 18]).expect("reset");
    let settings = LocomotionSettings::for_robot(&robot, &DEFAULT_STANDING_JOINTS);
    let mut control = Locomotion::new(robot.clone(), Gait::preset(preset), settings);
    control.set_external_planning(external);
    let period = 0.0025;
    let mut sim = ClosedLoop::new(plant, control, period);
    let m = sim.measurement();
    sim.control.walk(&m);
    let cmd = VelocityCommand {
        v: Vector2::new(0.3, 0.0),
        omega_z: 0.0,
    };
    let mut jobs = 0;
    let mut ticks = Vec::new();
    while sim.plant.time() < 3.0 {
        if sim.control_due() {
            let mut out = None;
            let allocations = count(|| out = Some(sim.control_tick(&cmd)));
            let m = out.expect("ran").expect("controls");
            ticks.push(CountedTick {
                time: m.time,
                allocations,
                replanned: sim.control.last.replanned,
            });
            if let Some(job) = sim.control.take_plan_job() {
                jobs += 1;
                let plan = job.solve(&robot);
                sim.control.accept_plan(job.id, plan);
            }
        }
        sim.physics_step().expect("the plant steps");
    }
    let z = sim.plant.state().q[2];
    assert!(z > 0.35, "{}: fell to {z:.3} m", preset.name());
    (ticks, jobs)
}

/// How many ticks of `ticks` allocated without (re-)planning, and the first
/// few of them as "time: count".
fn allocating_plain_ticks(ticks: &[CountedTick]) -> (usize, Vec<String>) {
    let bad: Vec<&CountedTick> = ticks
        .iter()
        .filter(|t| !t.replanned && t.allocations > 0)
        .collect();
    let first = bad
        .iter()
        .take(5)
        .map(|t| format!("{:.4} s: {}", t.time, t.allocations))
        .collect();
    (bad.len(), first)
}

/// The control loop's ticks that do not re-plan allocate nothing, walking every
/// preset in the plant (swing starts and landings, early and late touchdowns,
/// the bound's and gallop's tilt tracking and reach limit included): only a
/// re-plan (the planner builds its problem) may allocate. 3 s of each gait.
#[test]
fn control_ticks_between_replans_do_not_allocate() {
    let _serial = serial();
    for preset in quadcore::gait::GaitPreset::ALL {
        let (ticks, _) = counted_walk(preset, false);
        let replans = ticks.iter().filter(|t| t.replanned).count();
        assert!(
            ticks.len() > 1000 && replans > 20,
            "{}: {} ticks, {replans} re-plans",
            preset.name(),
            ticks.len()
        );
        let (n, first) = allocating_plain_ticks(&ticks);
        assert_eq!(
            n,
            0,
            "{}: {n} ticks allocated, first {first:?}",
            preset.name()
        );
    }
}

/// With the planner off the tick (the bridge's set-up: `set_external_planning`),
/// no tick allocates but the first (and the bound's entry), which plan inline
/// with nothing to track before; also those that pose a planning job.
#[test]
fn ticks_with_external_planning_do_not_allocate() {
    let _serial = serial();
    use quadcore::gait::GaitPreset;
    for preset in [GaitPreset::Trot, GaitPreset::Bound] {
        let (ticks, jobs) = counted_walk(preset, true);
        assert!(
            ticks.len() > 1000 && jobs > 20,
            "{}: {} ticks, {jobs} jobs",
            preset.name(),
            ticks.len()
        );
        assert!(ticks.iter().filter(|t| t.replanned).count() <= 2);
        let (n, first) = allocating_plain_ticks(&ticks);
        assert_eq!(
            n,
            0,
            "{}: {n} ticks allocated, first {first:?}",
            preset.name()
        );
    }
}
