//! `Locomotion` with the planner outside the tick (as `quadctl bridge` runs it
//! on a planner thread): ticks only pose jobs, solved plans come back late,
//! stale ones are refused, and the robot still trots in the plant.

use nalgebra::Vector2;
use quadcore::control::closed_loop::tilt;
use quadcore::control::{JointCommand, Locomotion, LocomotionSettings, Measurement, PlanJob};
use quadcore::gait::{Gait, GaitPreset};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::model::Quadruped;
use quadcore::plan::motion::VelocityCommand;
use quadcore::sim::{Plant, PlantSettings};

fn measure(plant: &mut Plant) -> Measurement {
    let s = plant.state();
    Measurement {
        time: s.time,
        q: s.q,
        u: s.u,
        contacts: plant.sensors().foot_contacts,
    }
}

/// The default robot standing in the plant, its loop set to trot with external planning.
fn standing_trotter() -> (Quadruped, Plant, Locomotion) {
    let robot = default_robot();
    let mut plant = Plant::new(&robot, PlantSettings::default()).expect("plant");
    let q = robot.standing_configuration(&DEFAULT_STANDING_JOINTS, 0.005);
    plant.reset(&q, &[0.0; 18]).expect("reset");
    let mut loco = Locomotion::new(
        robot.clone(),
        Gait::preset(GaitPreset::Trot),
        LocomotionSettings::for_robot(&robot, &DEFAULT_STANDING_JOINTS),
    );
    loco.set_external_planning(true);
    (robot, plant, loco)
}

#[test]
fn plans_solved_off_the_tick_arrive_late_and_the_robot_trots() {
    let (robot, mut plant, mut loco) = standing_trotter();
    let cmd = VelocityCommand {
        v: Vector2::new(0.5, 0.0),
        omega_z: 0.0,
    };
    let period = 0.0025;
    // A job is solved this many ticks after it was posed (a planner thread
    // that needs 5 ms), and the result handed back then.
    const LAG_TICKS: usize = 2;
    let mut in_flight: Vec<(usize, PlanJob)> = Vec::new();
    let (mut jobs, mut accepted, mut inline_replans) = (0, 0, 0);
    let mut command: Option<JointCommand> = None;
    let (mut walk_x0, mut worst_tilt, mut min_height) = (0.0, 0.0f64, f64::INFINITY);
    let mut tick = 0usize;
    let mut next_tick = 0.0;
    let mut stale_id = None;
    while plant.time() < 12.0 {
        if plant.time() >= next_tick - 1e-12 {
            next_tick += period;
            let m = measure(&mut plant);
            if tick == 400 {
                loco.walk(&m);
                walk_x0 = m.q[0];
                // A job posed before the walk started would be refused.
                stale_id = in_flight.first().map(|(_, j)| j.id);
            }
            let mut k = 0;
            while k < in_flight.len() {
                if in_flight[k].0 + LAG_TICKS <= tick {
                    let (_, job) = in_flight.remove(k);
                    let plan = job.solve(&robot);
                    assert!(plan.is_ok(), "{:?}", plan.err());
                    accepted += loco.accept_plan(job.id, plan) as usize;
                } else {
                    k += 1;
                }
            }
            let c = loco.step(&m, &cmd).expect("tick");
            // Only the first plan after `walk` is solved in the tick.
            inline_replans += loco.last.replanned as usize;
            if let Some(job) = loco.take_plan_job() {
                assert!((job.time - m.time).abs() < 1e-12);
                jobs += 1;
                in_flight.push((tick, job));
            }
            command = Some(c);
            tick += 1;
        }
        let s = plant.state();
        let tau = command
            .as_ref()
            .map(|c| c.torque(&s.q[7..19], &s.u[6..18]))
            .unwrap_or([0.0; 12]);
        assert!(plant.step(&tau).state_finite);
        if tick > 400 {
            let s = plant.state();
            worst_tilt = worst_tilt.max(tilt(&s.q));
            min_height = min_height.min(s.q[2]);
        }
    }
    let walked = plant.state().q[0] - walk_x0;
    println!(
        "jobs {jobs}, accepted {accepted}, inline {inline_replans}, walked {walked:.2} m in 11 s, tilt {worst_tilt:.3}, min height {min_height:.3}"
    );
    assert_eq!(stale_id, None, "no job is posed while standing");
    assert_eq!(inline_replans, 1, "only the first plan is solved inline");
    // One job per 50 ms re-plan period plus the solve lag, over 11 s of walking.
    assert!((180..=240).contains(&jobs), "{jobs} jobs");
    assert!(accepted + 1 >= jobs, "{accepted} of {jobs} accepted");
    assert!(
        worst_tilt < 0.3 && min_height > 0.4,
        "fell: tilt {worst_tilt}, height {min_height}"
    );
    // Mean speed over the walk (the first second is the start-up) within 10 %.
    let v = walked / 11.0;
    assert!((v - 0.5).abs() < 0.1 * 0.5 + 0.05, "mean velocity {v}");
}

#[test]
fn a_plan_posed_before_a_gait_change_is_refused() {
    let (robot, mut plant, mut loco) = standing_trotter();
    let cmd = VelocityCommand::default();
    let m = measure(&mut plant);
    loco.walk(&m);
    // Tick until a job is posed (the plan is 50 ms old).
    let mut job = None;
    for _ in 0..40 {
        let tau = loco.step(&measure(&mut plant), &cmd).expect("tick").tau;
        for _ in 0..3 {
            plant.step(&tau);
        }
        if let Some(j) = loco.take_plan_job() {
            job = Some(j);
            break;
        }
    }
    let job = job.expect("a job within 40 ticks");
    assert!(loco.take_plan_job().is_none(), "a job is handed out once");
    let plan = job.solve(&robot);
    loco.set_gait(Gait::preset(GaitPreset::FlyingTrot), &measure(&mut plant));
    assert!(
        !loco.accept_plan(job.id, plan.clone()),
        "a stale plan was taken"
    );
    // An unknown id is refused too.
    assert!(!loco.accept_plan(job.id + 100, plan));
}
