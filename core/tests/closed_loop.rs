//! The default robot in the rapier3d plant under the full control loop
//! (planner + hierarchical whole-body controller at 400 Hz, physics at 1 kHz).
//!
//! Pass criteria of a walking run: 20 s simulated; the base never falls (height
//! above 0.35 m, tilt below 0.5 rad); the mean velocity from 3 s after the
//! start of walking to the end tracks the command within 10 %; no NaN; the
//! applied torques stay within the URDF limits.

#[path = "support/erd.rs"]
mod erd;

use erd::erd_robot;
use nalgebra::{Vector2, Vector3};
use quadcore::control::closed_loop::tilt;
use quadcore::control::{ClosedLoop, Locomotion, LocomotionSettings, Mode};
use quadcore::gait::{Gait, GaitPreset};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::plan::motion::VelocityCommand;
use quadcore::sim::{Plant, PlantSettings};

const MIN_HEIGHT: f64 = 0.35;
const MAX_TILT: f64 = 0.5;

/// The default robot put down on `joints` `lift` above the ground, its loop
/// built for its standing pose (a start other than standing: the stand-up
/// tests; standing, [`ClosedLoop::standing`] does the same).
fn make_loop(gait: GaitPreset, joints: &[f64; 12], lift: f64) -> ClosedLoop {
    let robot = default_robot();
    if *joints == DEFAULT_STANDING_JOINTS && lift == quadcore::control::closed_loop::START_LIFT {
        return ClosedLoop::standing(&robot, joints, Gait::preset(gait), 0.0025).expect("the loop");
    }
    let mut plant = Plant::new(&robot, PlantSettings::default()).expect("plant");
    let q = robot.standing_configuration(joints, lift);
    plant.reset(&q, &[0.0; 18]).expect("reset");
    let settings = LocomotionSettings::for_robot(&robot, &DEFAULT_STANDING_JOINTS);
    let control = Locomotion::new(robot, Gait::preset(gait), settings);
    ClosedLoop::new(plant, control, 0.0025)
}

#[derive(Debug)]
struct Record {
    min_height: f64,
    max_tilt: f64,
    finite: bool,
    /// Control ticks at which something but a foot touched the ground.
    body_contacts: usize,
    samples: Vec<(f64, [f64; 3], f64)>,
}

impl Record {
    fn new() -> Self {
        Record {
            min_height: f64::INFINITY,
            max_tilt: 0.0,
            finite: true,
            body_contacts: 0,
            samples: Vec::new(),
        }
    }

    fn run(&mut self, sim: &mut ClosedLoop, until: f64, cmd: &VelocityCommand) {
        sim.run_until(until, cmd, |l, log| {
            self.body_contacts += usize::from(l.plant.body_on_ground());
            self.min_height = self.min_height.min(log.base_position[2]);
            let o = log.base_orientation;
            self.max_tilt = self
                .max_tilt
                .max(tilt(&[0.0, 0.0, 0.0, o[0], o[1], o[2], o[3]]));
            self.finite &= log
                .joint_torques
                .iter()
                .chain(&log.base_position)
                .all(|x| x.is_finite());
            let yaw = quadcore::math::heading_yaw(&[0.0, 0.0, 0.0, o[0], o[1], o[2], o[3]]);
            self.samples.push((log.time, log.base_position, yaw));
        })
        .expect("the control loop runs");
    }

    /// Mean planar velocity in the heading frame (the frame of the command:
    /// each displacement turned by minus the yaw) and mean yaw rate between two times.
    fn mean_motion(&self, from: f64, to: f64) -> (Vector2<f64>, f64) {
        let a = self.samples.iter().find(|s| s.0 >= from).expect("samples");
        let b = self
            .samples
            .iter()
            .rev()
            .find(|s| s.0 <= to)
            .expect("samples");
        let dt = b.0 - a.0;
        let mut dyaw = 0.0;
        let mut moved = Vector2::zeros();
        let mut prev = a;
        for s in self.samples.iter().filter(|s| s.0 > a.0 && s.0 <= b.0) {
            let mut d = s.2 - prev.2;
            d = (d + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                - std::f64::consts::PI;
            dyaw += d;
            let step = Vector2::new(s.1[0] - prev.1[0], s.1[1] - prev.1[1]);
            let (sin, cos) = s.2.sin_cos();
            moved += Vector2::new(cos * step.x + sin * step.y, -sin * step.x + cos * step.y);
            prev = s;
        }
        (moved / dt, dyaw / dt)
    }
}

fn assert_upright(r: &Record, what: &str) {
    assert!(r.finite, "{what}: NaN");
    assert!(
        r.min_height > MIN_HEIGHT,
        "{what}: base fell to {:.3} m",
        r.min_height
    );
    assert!(
        r.max_tilt < MAX_TILT,
        "{what}: base tilted {:.3} rad",
        r.max_tilt
    );
    // The legs' bones and the base meet the ground too; walking uses the feet alone.
    assert_eq!(
        r.body_contacts, 0,
        "{what}: the base or a leg touched the ground at {} ticks",
        r.body_contacts
    );
}

fn assert_within_limits(sim: &ClosedLoop, what: &str) {
    for (j, p) in sim.peak_torque.iter().enumerate() {
        let limit = sim.control.robot.model.bodies[j + 1].limits.effort;
        assert!(
            *p <= limit + 1e-6,
            "{what}: joint {j} torque {p} over {limit}"
        );
    }
}

/// Plant settings with the sensor noise of the real robot's data path (seed `seed`).
fn noisy_plant(seed: u64) -> PlantSettings {
    PlantSettings {
        noise: quadcore::sim::NoiseSettings::real_robot(seed),
        ..PlantSettings::default()
    }
}

/// The closed loop with `gait` on the state estimator fed by the noisy
/// sensors of [`noisy_plant`], standing.
fn loop_on_the_estimate(gait: GaitPreset, seed: u64) -> ClosedLoop {
    use quadcore::estimate::{Estimator, EstimatorParams};
    let robot = default_robot();
    let settings = LocomotionSettings::for_robot(&robot, &DEFAULT_STANDING_JOINTS);
    let mut sim = ClosedLoop::standing_with(
        &robot,
        &DEFAULT_STANDING_JOINTS,
        Gait::preset(gait),
        0.0025,
        noisy_plant(seed),
        settings,
    )
    .expect("the loop");
    sim.use_estimator(Estimator::new(&robot, EstimatorParams::default()))
        .expect("estimator");
    sim
}

/// Straight ahead at `vx` (m/s).
fn forward(vx: f64) -> VelocityCommand {
    VelocityCommand {
        v: Vector2::new(vx, 0.0),
        omega_z: 0.0,
    }
}

/// Stands 1 s, then starts the walk: the record of the stand.
fn stand_then_walk(sim: &mut ClosedLoop) -> Record {
    let mut r = Record::new();
    r.run(sim, 1.0, &VelocityCommand::default());
    let m = sim.measurement();
    sim.control.walk(&m);
    r
}

/// Stands 1 s, walks 20 s with the command; returns the record and the loop.
fn walk(gait: GaitPreset, cmd: VelocityCommand) -> (Record, ClosedLoop) {
    let mut sim = make_loop(gait, &DEFAULT_STANDING_JOINTS, 0.005);
    let mut r = stand_then_walk(&mut sim);
    r.run(&mut sim, 21.0, &cmd);
    (r, sim)
}

fn check_walk(gait: GaitPreset, vx: f64, vy: f64, wz: f64) {
    check_walk_within(gait, vx, vy, wz, 0.1);
}

fn check_walk_within(gait: GaitPreset, vx: f64, vy: f64, wz: f64, tolerance: f64) {
    let cmd = VelocityCommand {
        v: Vector2::new(vx, vy),
        omega_z: wz,
    };
    let (r, sim) = walk(gait, cmd);
    let what = format!("{} ({vx}, {vy}, {wz})", gait.name());
    assert_upright(&r, &what);
    assert_within_limits(&sim, &what);
    let (v, w) = r.mean_motion(4.0, 21.0);
    let speed = cmd.v.norm();
    if speed > 0.0 {
        assert!(
            (v - cmd.v).norm() <= tolerance * speed,
            "{what}: mean velocity {v} vs {}",
            cmd.v
        );
    }
    if wz != 0.0 {
        assert!(
            (w - wz).abs() <= tolerance * wz.abs(),
            "{what}: yaw rate {w} vs {wz}"
        );
    }
    println!("{what}: mean velocity ({:.3}, {:.3}) m/s, yaw rate {w:.3} rad/s, min height {:.3} m, max tilt {:.3} rad", v.x, v.y, r.min_height, r.max_tilt);
}

/// One control tick at a time (the page's Step) keeps the schedule of a run
/// to a time: the same ticks at the same plant times, the same state. Each
/// call runs exactly one tick and leaves the plant where the next is due: 2 or
/// 3 of its 1 ms steps for a 2.5 ms period.
#[test]
fn one_tick_at_a_time_keeps_the_schedule_of_a_run() {
    let cmd = forward(0.3);
    let mut whole = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    let mut whole_ticks = Vec::new();
    whole
        .run_until(0.1, &cmd, |_, log| whole_ticks.push(log.time))
        .expect("run");
    let mut single = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    let mut single_ticks = Vec::new();
    let mut advances = Vec::new();
    while single.plant.time() < 0.1 - 1e-9 {
        let (t0, n0) = (single.plant.time(), single_ticks.len());
        single
            .run_one_tick(&cmd, |_, log| single_ticks.push(log.time))
            .expect("tick");
        assert_eq!(single_ticks.len(), n0 + 1, "one call, one tick");
        assert!(single.control_due(), "the next tick is due after a call");
        advances.push(single.plant.time() - t0);
    }
    assert_eq!(whole_ticks.len(), 40, "ticks in 0.1 s at 400 Hz");
    assert_eq!(single_ticks, whole_ticks);
    assert!(
        advances
            .iter()
            .all(|dt| (dt - 0.002).abs() < 1e-9 || (dt - 0.003).abs() < 1e-9),
        "plant advances per tick: {advances:?}"
    );
    let (a, b) = (whole.plant.state(), single.plant.state());
    assert_eq!(whole.plant.time(), single.plant.time());
    assert_eq!(a.q, b.q, "the same state after the same ticks");
}

/// Fallen means the base below half the CoM height or tilted beyond 0.8 rad,
/// whatever the robot's size; a standing robot is not fallen.
#[test]
fn fallen_is_low_or_tilted() {
    let mut sim = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    assert!(!sim.fallen(), "standing at {}", sim.plant.state().q[2]);
    let standing = sim.plant.state().q;
    let h = sim.fall_height();
    assert!(h > 0.1 && h < 0.8 * standing[2], "fall height {h}");
    let mut low = standing;
    low[2] = 0.9 * h;
    sim.plant.reset(&low, &[0.0; 18]).expect("reset");
    assert!(sim.fallen(), "base at {} below {h}", low[2]);
    let mut tilted = standing;
    let a: f64 = 0.85;
    (tilted[3], tilted[4]) = ((0.5 * a).cos(), (0.5 * a).sin());
    sim.plant.reset(&tilted, &[0.0; 18]).expect("reset");
    assert!(sim.fallen(), "tilted {a} rad");
    (tilted[3], tilted[4]) = ((0.5 * 0.7f64).cos(), (0.5 * 0.7f64).sin());
    sim.plant.reset(&tilted, &[0.0; 18]).expect("reset");
    assert!(!sim.fallen(), "tilted 0.7 rad");
}

/// Once commanding stops (the bridge's reaction to a fall) the drives only
/// damp, -kd qd at every tick, and the controller is not stepped: a standing
/// robot with no stiffness folds down and comes to rest.
#[test]
fn a_loop_that_stops_commanding_only_damps() {
    let mut sim = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    sim.run_until(0.5, &VelocityCommand::default(), |_, _| {})
        .expect("stand");
    assert!(sim.commanding());
    let kd = 1.0;
    sim.stop_commanding(kd);
    assert!(!sim.commanding());
    let last = sim.control.last.clone();
    let (mut ticks, mut worst) = (0, 0.0f64);
    sim.run_until(3.0, &forward(0.3), |l, log| {
        let u = l.plant.state().u;
        for j in 0..12 {
            worst = worst.max((log.joint_torques[j] + kd * u[6 + j]).abs());
        }
        ticks += 1;
    })
    .expect("damped");
    assert_eq!(ticks, 1000, "ticks keep their schedule (2.5 s at 400 Hz)");
    assert!(worst < 1e-9, "torque off -kd qd by {worst} N m");
    assert_eq!(
        format!("{:?}", sim.control.last),
        format!("{last:?}"),
        "the controller was stepped"
    );
    let s = sim.plant.state();
    assert!(sim.fallen(), "unheld, the base is still at {} m", s.q[2]);
    assert!(
        sim.plant.body_on_ground(),
        "folded down, nothing but the feet meets the ground"
    );
    let speed = s.u.iter().map(|v| v.abs()).fold(0.0, f64::max);
    assert!(
        speed < 0.05,
        "still moving at {speed} after 2.5 s of damping"
    );
}

/// A robot that starts standing facing anywhere (an IMU's yaw is arbitrary)
/// stands facing that way: the stand holds the yaw it finds at its first tick.
#[test]
fn stands_facing_the_way_it_starts() {
    let yaw0 = 1.0_f64;
    let mut sim = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    let mut q = sim.plant.state().q;
    q[3] = (0.5 * yaw0).cos();
    q[6] = (0.5 * yaw0).sin();
    sim.plant.reset(&q, &[0.0; 18]).expect("reset");
    let mut r = Record::new();
    r.run(&mut sim, 3.0, &VelocityCommand::default());
    assert_upright(&r, "standing at a yaw");
    let turned = r
        .samples
        .iter()
        .map(|s| (s.2 - yaw0).abs())
        .fold(0.0, f64::max);
    assert!(turned < 0.01, "the stand turned the base by {turned} rad");
}

#[test]
fn stands_up_from_a_crouch_and_stands_ten_seconds() {
    let crouch = [
        0.0, 1.3, -2.6, 0.0, 1.3, -2.6, 0.0, -1.3, 2.6, 0.0, -1.3, 2.6,
    ];
    let mut sim = make_loop(GaitPreset::Trot, &crouch, 0.0);
    let start_height = sim.plant.state().q[2];
    let m = sim.measurement();
    sim.control.stand_up(&m);
    let mut r = Record::new();
    r.run(&mut sim, 2.0, &VelocityCommand::default());
    assert_eq!(sim.control.mode(), Mode::Stand);
    r.run(&mut sim, 12.0, &VelocityCommand::default());
    let end = sim.plant.state();
    let standing = sim.control.robot.standing_height(&DEFAULT_STANDING_JOINTS);
    assert!(
        start_height < 0.7 * standing,
        "the crouch starts low: {start_height}"
    );
    assert!(
        (end.q[2] - standing).abs() < 0.05,
        "stands at {} (nominal {standing})",
        end.q[2]
    );
    assert!(r.max_tilt < 0.1 && r.finite);
    assert!(
        end.u[..3].iter().all(|v| v.abs() < 0.01),
        "still: {:?}",
        &end.u[..3]
    );
    assert_within_limits(&sim, "stand");
}

#[test]
fn trots_forward() {
    check_walk(GaitPreset::Trot, 0.5, 0.0, 0.0);
}

#[test]
fn trots_sideways() {
    check_walk(GaitPreset::Trot, 0.0, 0.3, 0.0);
}

#[test]
fn trots_turning() {
    check_walk(GaitPreset::Trot, 0.0, 0.0, 0.5);
}

#[test]
fn flying_trot() {
    check_walk(GaitPreset::FlyingTrot, 0.5, 0.0, 0.0);
}

#[test]
fn pronks() {
    check_walk(GaitPreset::Pronk, 0.3, 0.0, 0.0);
}

/// The static walk's plan slows the CoM inside the three-foot triangles (alone
/// it walks about 0.087 m/s for a 0.1 m/s command); the planner's velocity
/// reference, corrected by the integral of the cycle-averaged velocity error,
/// brings the average back to the command.
#[test]
fn static_walk() {
    check_walk(GaitPreset::StaticWalk, 0.1, 0.0, 0.0);
}

/// The static walk slower, faster and sideways, each within 10 %.
#[test]
fn static_walk_at_other_speeds() {
    check_walk(GaitPreset::StaticWalk, 0.05, 0.0, 0.0);
    check_walk(GaitPreset::StaticWalk, 0.15, 0.0, 0.0);
    check_walk(GaitPreset::StaticWalk, 0.0, 0.05, 0.0);
}

/// Whatever it is given, the loop walks at most its command limits (the
/// one set the page, the bridge and `quadctl` read): the command reference
/// ramps to the limits, not beyond.
#[test]
fn the_loop_holds_the_command_to_its_limits() {
    let mut sim = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    stand_then_walk(&mut sim);
    let limits = sim.control.settings.command_limits;
    let cmd = VelocityCommand {
        v: Vector2::new(5.0, -2.0),
        omega_z: 3.0,
    };
    let mut peak = [0.0f64; 3];
    // Long enough for the reference's ramp to reach the planar limits.
    let [vx, vy, _] = limits.as_array();
    let ramp = vx.hypot(vy) / sim.control.settings.max_command_acceleration;
    let until = sim.plant.time() + ramp + 0.3;
    sim.run_until(until, &cmd, |l, _| {
        let r = l.control.last.command_reference;
        for (p, x) in peak.iter_mut().zip([r.v.x, r.v.y, r.omega_z]) {
            *p = p.max(x.abs());
        }
    })
    .expect("the control loop runs");
    for (p, l) in peak.iter().zip(limits.as_array()) {
        assert!((p - l).abs() < 1e-9, "peak {p} against the limit {l}");
    }
}

/// A lateral push of 25 N s (500 N for 50 ms) during a 0.5 m/s trot is survived.
#[test]
fn survives_a_lateral_push_while_trotting() {
    let mut sim = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    let mut r = stand_then_walk(&mut sim);
    let cmd = forward(0.5);
    r.run(&mut sim, 4.0, &cmd);
    let y_before = sim.plant.state().q[1];
    sim.push(Vector3::new(0.0, 500.0, 0.0), 0.05);
    r.run(&mut sim, 4.3, &cmd);
    let y_after = sim.plant.state().q[1];
    assert!(
        y_after > y_before + 0.01,
        "the push moved the robot: {y_before} -> {y_after}"
    );
    r.run(&mut sim, 12.0, &cmd);
    assert_upright(&r, "push");
    assert_within_limits(&sim, "push");
}

/// The same push at 32 times 0.05 s apart (two strides of the 0.8 s trot),
/// each run on for 3 s after it: the robot stays up after at least 30. Where
/// in the stride a push comes decides it, and no grid of times is safe by
/// itself: the loop before the walk from standing (`Gait::first_liftoffs`)
/// survived all 16 times 0.1 s apart and fell at 2 of 64 times 6.25 ms off
/// them; now one of the 32 falls (3.4 s, as the fore foot that must catch the
/// push lands) and 2 of those 64. Before the CoM feedback was bounded
/// (`WbcSettings::com_feedback_limit`) the body-plan loop fell after the push
/// at 4.0 s: its PD asked for 10 m/s^2 sideways and a knee at its limit at
/// the next touchdown launched the base.
#[test]
fn survives_lateral_pushes_through_two_strides() {
    let mut fell = Vec::new();
    for k in 0..32 {
        let at = 3.0 + 0.05 * f64::from(k);
        let mut sim = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
        let mut r = stand_then_walk(&mut sim);
        let cmd = forward(0.5);
        r.run(&mut sim, at, &cmd);
        sim.push(Vector3::new(0.0, 500.0, 0.0), 0.05);
        r.run(&mut sim, at + 3.0, &cmd);
        let what = format!("push at {at:.2} s");
        assert!(r.finite, "{what}: NaN");
        assert_within_limits(&sim, &what);
        println!(
            "{what}: max tilt {:.3} rad, min height {:.3} m",
            r.max_tilt, r.min_height
        );
        if r.min_height <= MIN_HEIGHT || r.max_tilt >= MAX_TILT {
            fell.push(at);
        }
    }
    assert!(fell.len() <= 2, "fell after the pushes at {fell:?} s");
}

/// Friction-cone use of the planned contacts is reported and stays inside the cone.
#[test]
fn contact_forces_stay_in_the_friction_pyramid() {
    let mut sim = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    stand_then_walk(&mut sim);
    let cmd = forward(0.5);
    let mut worst: f64 = 0.0;
    let mut seen = 0;
    sim.run_until(5.0, &cmd, |l, _| {
        for k in 0..4 {
            if l.control.last.contacts[k] {
                worst = worst.max(l.control.last.friction_use[k]);
                seen += 1;
            }
        }
    })
    .expect("runs");
    println!("largest friction-cone use of a planned contact: {worst:.3}");
    assert!(seen > 1000 && worst <= 1.0 + 1e-6, "{worst}");
}

/// The real robot's data path in the plant: the controller sees only the state
/// estimator fed by noisy encoders and IMU, and still trots; the estimate stays
/// close to the ground truth.
#[test]
fn trots_on_the_state_estimate_with_sensor_noise() {
    let mut sim = loop_on_the_estimate(GaitPreset::Trot, 11);
    let mut r = stand_then_walk(&mut sim);
    let cmd = forward(0.5);
    r.run(&mut sim, 11.0, &cmd);
    assert_upright(&r, "trot on the estimate");
    assert_within_limits(&sim, "trot on the estimate");
    let (v, _) = r.mean_motion(4.0, 11.0);
    println!(
        "on the estimate: mean velocity ({:.3}, {:.3}) m/s, worst estimate error {:.3} m, {:.3} m/s",
        v.x, v.y, sim.estimate_error.0, sim.estimate_error.1
    );
    // The noisy loop walks rougher: velocity held to 15 %; position drift over 10 s below 10 cm.
    assert!((v - cmd.v).norm() <= 0.15 * 0.5, "mean velocity {v}");
    assert!(
        sim.estimate_error.0 < 0.1,
        "position error {}",
        sim.estimate_error.0
    );
}

/// A third-party URDF (ANYmal C from example-robot-data) stands and trots in the
/// plant with the same controller, from the generic bent-knee stance.
#[test]
fn anymal_c_stands_and_trots() {
    let text = std::fs::read_to_string(erd_robot("anymal_c_simple_description/urdf/anymal.urdf"))
        .expect("readable");
    let robot = quadcore::model::Quadruped::from_urdf_str(&text).expect("ANYmal C loads");
    let joints = robot.nominal_stance(0.85).expect("a standing pose");
    let mut sim = ClosedLoop::standing(&robot, &joints, Gait::preset(GaitPreset::Trot), 0.0025)
        .expect("the loop");
    let mut r = Record::new();
    r.run(&mut sim, 3.0, &VelocityCommand::default());
    let m = sim.measurement();
    sim.control.walk(&m);
    let cmd = forward(0.5);
    r.run(&mut sim, 23.0, &cmd);
    assert_upright(&r, "ANYmal C");
    assert_within_limits(&sim, "ANYmal C");
    let (v, _) = r.mean_motion(6.0, 23.0);
    println!(
        "ANYmal C trot: mean velocity ({:.3}, {:.3}) m/s, min height {:.3} m",
        v.x, v.y, r.min_height
    );
    assert!((v - cmd.v).norm() <= 0.1 * 0.5, "mean velocity {v}");
}

/// The stand-up goes to the loaded robot's own stance, not the default
/// robot's: ANYmal C, Go1 and Solo-12 from example-robot-data, each put down
/// with its hips and knees folded twice as far as its generic stance
/// (clamped into its limits), stand up with the loop built for that stance
/// and end within 0.08 rad of it (Solo-12, with 0.16 m legs, 0.05).
#[test]
fn third_party_robots_stand_up_to_their_own_stance() {
    for (name, path) in [
        ("ANYmal C", "anymal_c_simple_description/urdf/anymal.urdf"),
        ("Go1", "go1_description/urdf/go1.urdf"),
        ("Solo-12", "solo_description/robots/solo12.urdf"),
    ] {
        stands_up_to_its_own_stance(name, path);
    }
}

fn stands_up_to_its_own_stance(name: &str, path: &str) {
    let text = std::fs::read_to_string(erd_robot(path)).expect("readable");
    let robot = quadcore::model::Quadruped::from_urdf_str(&text).expect("the robot loads");
    let joints = robot.nominal_stance(0.85).expect("a standing pose");
    let folded: [f64; 12] = std::array::from_fn(|j| {
        let l = robot.model.bodies[j + 1].limits;
        let q = if j % 3 == 0 {
            joints[j]
        } else {
            2.0 * joints[j]
        };
        q.clamp(l.lower + 0.05, l.upper - 0.05)
    });
    let mut plant = Plant::new(&robot, PlantSettings::default()).expect("plant");
    let q = robot.standing_configuration(&folded, 0.0);
    plant.reset(&q, &[0.0; 18]).expect("reset");
    let start_height = q[2];
    let settings = LocomotionSettings::for_robot(&robot, &joints);
    let duration = settings.stand_up_duration;
    let control = Locomotion::new(robot, Gait::preset(GaitPreset::Trot), settings);
    let mut sim = ClosedLoop::new(plant, control, 0.0025);
    let m = sim.measurement();
    sim.control.stand_up(&m);
    let mut r = Record::new();
    r.run(&mut sim, duration + 0.01, &VelocityCommand::default());
    assert_eq!(sim.control.mode(), Mode::Stand);
    let error = |q: &[f64], target: &[f64; 12]| {
        q.iter()
            .zip(target)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let up = sim.plant.state();
    let at_end_of_stand_up = error(&up.q[7..], &joints);
    r.run(&mut sim, duration + 3.0, &VelocityCommand::default());
    let end = sim.plant.state();
    let standing = sim.control.robot.standing_height(&joints);
    let after_standing = error(&end.q[7..], &joints);
    let from_default = error(&end.q[7..], &DEFAULT_STANDING_JOINTS);
    println!(
        "{name} stand-up: from {start_height:.3} m to {:.3} m (stance {standing:.3} m); \
         joints {at_end_of_stand_up:.3} rad from its stance at the end of the stand-up, \
         {after_standing:.3} rad after 3 s standing ({from_default:.3} rad from the default robot's)",
        end.q[2]
    );
    assert!(
        start_height < 0.8 * standing,
        "{name} starts low: {start_height}"
    );
    assert!(
        at_end_of_stand_up < 0.15,
        "{name}: {at_end_of_stand_up} rad off"
    );
    assert!(after_standing < 0.08, "{name}: {after_standing} rad off");
    assert!(
        (end.q[2] - standing).abs() < 0.06 * standing,
        "{name} stands at {}",
        end.q[2]
    );
    assert!(
        r.max_tilt < 0.1 && r.finite,
        "{name}: tilt {} rad",
        r.max_tilt
    );
    assert_within_limits(&sim, &format!("{name} stand-up"));
}

/// Gait transitions on the fly: standing -> trot -> flying trot -> trot, 0.5 m/s.
#[test]
fn switches_between_trot_and_flying_trot() {
    let mut sim = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    let mut r = stand_then_walk(&mut sim);
    let cmd = forward(0.5);
    r.run(&mut sim, 7.0, &cmd);
    let m = sim.measurement();
    sim.control
        .set_gait(Gait::preset(GaitPreset::FlyingTrot), &m);
    r.run(&mut sim, 14.0, &cmd);
    let m = sim.measurement();
    sim.control.set_gait(Gait::preset(GaitPreset::Trot), &m);
    r.run(&mut sim, 21.0, &cmd);
    assert_upright(&r, "trot <-> flying trot");
    assert_within_limits(&sim, "trot <-> flying trot");
    for (from, to) in [(4.0, 7.0), (9.0, 14.0), (16.0, 21.0)] {
        let (v, _) = r.mean_motion(from, to);
        assert!(
            (v - cmd.v).norm() <= 0.1 * 0.5,
            "{from}-{to} s: mean velocity {v}"
        );
    }
}

/// The published trot (0.8 s cycle: 0.8 m strides, 0.4 m steps at this speed)
/// at 1.0 m/s from a standstill. The command reference accelerates at
/// 0.5 m/s^2 (`max_command_acceleration`), and a foot that lands early stays down
/// until its planned stance.
#[test]
fn trots_at_one_metre_per_second() {
    check_walk(GaitPreset::Trot, 1.0, 0.0, 0.0);
}

/// At 1.2 m/s the trot's 0.4 s stance carries each hip 0.48 m, about what the
/// legs reach at both ends of it: the footholds are held within reach of the
/// hip at liftoff as well as at touchdown (docs/ALGORITHMS.md 4.3). Placed
/// only for the touchdown, a quarter stance ahead of the hip, the hind feet
/// left the ground behind a straight knee and the trot fell 3.3 s in.
#[test]
fn trots_at_one_point_two_metres_per_second() {
    check_walk(GaitPreset::Trot, 1.2, 0.0, 0.0);
}

/// Gait transitions between diagonal and lateral pairs: standing -> trot ->
/// pace -> trot at 0.5 m/s. Each switch waits for its moment (within two
/// cycles of the gait walked), meanwhile the gait asked for is the requested
/// one; each gait then tracks the command within 10 % over its last 4 s.
#[test]
fn switches_between_trot_and_pace() {
    let mut sim = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    let mut r = stand_then_walk(&mut sim);
    let cmd = forward(0.5);
    r.run(&mut sim, 7.0, &cmd);
    for (preset, until) in [(GaitPreset::Pace, 14.0), (GaitPreset::Trot, 21.0)] {
        let m = sim.measurement();
        let walked = sim.control.gait.clone();
        sim.control.set_gait(Gait::preset(preset), &m);
        assert_eq!(sim.control.requested_gait().name, preset.name());
        assert_eq!(sim.control.gait.name, walked.name, "waits for its moment");
        let at = sim.control.gait_switch_time().expect("a switch is waiting");
        assert!(
            at >= m.time && at < m.time + 2.0 * walked.cycle,
            "{} -> {}: switch at {at} (asked at {})",
            walked.name,
            preset.name(),
            m.time
        );
        r.run(&mut sim, at + 0.1, &cmd);
        assert_eq!(sim.control.gait.name, preset.name());
        assert!(sim.control.gait_switch_time().is_none());
        r.run(&mut sim, until, &cmd);
    }
    assert_upright(&r, "trot <-> pace");
    assert_within_limits(&sim, "trot <-> pace");
    for (from, to) in [(4.0, 7.0), (10.0, 14.0), (17.0, 21.0)] {
        let (v, _) = r.mean_motion(from, to);
        println!(
            "trot <-> pace, {from}-{to} s: mean velocity ({:.3}, {:.3}) m/s",
            v.x, v.y
        );
        assert!(
            (v - cmd.v).norm() <= 0.1 * 0.5,
            "{from}-{to} s: mean velocity {v}"
        );
    }
    println!(
        "trot <-> pace: min height {:.3} m, max tilt {:.3} rad",
        r.min_height, r.max_tilt
    );
}

/// A gait asked for while walking waits for its moment but is not lost: asking
/// again for the same footfalls keeps that moment, and stopping before it
/// makes the gait take over at once.
#[test]
fn a_waiting_gait_survives_a_second_request_and_a_stop() {
    let mut sim = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    let mut r = stand_then_walk(&mut sim);
    let cmd = forward(0.3);
    r.run(&mut sim, 2.5, &cmd);
    let m = sim.measurement();
    sim.control.set_gait(Gait::preset(GaitPreset::Pace), &m);
    let at = sim.control.gait_switch_time().expect("waiting");
    r.run(&mut sim, 2.7, &cmd);
    let mut slower = Gait::preset(GaitPreset::Pace);
    slower.cycle = 1.0;
    let m = sim.measurement();
    sim.control.set_gait(slower, &m);
    assert_eq!(
        sim.control.gait_switch_time(),
        Some(at),
        "the moment stands"
    );
    assert_eq!(sim.control.requested_gait().cycle, 1.0);
    assert_eq!(sim.control.gait.name, "trot");
    sim.control.stand(&m);
    assert_eq!(sim.control.gait.name, "pace");
    assert_eq!(sim.control.gait.cycle, 1.0);
    assert!(sim.control.gait_switch_time().is_none());
    r.run(&mut sim, 4.0, &VelocityCommand::default());
    assert_upright(&r, "stop with a waiting gait");
}

/// 1.0 m/s with a quicker step too: a trot with a 0.5 s cycle.
#[test]
fn trots_at_one_metre_per_second_with_a_quicker_cycle() {
    let mut gait = Gait::preset(GaitPreset::Trot);
    gait.cycle = 0.5;
    let mut sim = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    let mut r = Record::new();
    r.run(&mut sim, 1.0, &VelocityCommand::default());
    let m = sim.measurement();
    sim.control.set_gait(gait, &m);
    sim.control.walk(&m);
    let cmd = forward(1.0);
    r.run(&mut sim, 21.0, &cmd);
    assert_upright(&r, "fast trot");
    assert_within_limits(&sim, "fast trot");
    let (v, _) = r.mean_motion(4.0, 21.0);
    println!(
        "trot 0.5 s cycle: mean velocity ({:.3}, {:.3}) m/s",
        v.x, v.y
    );
    assert!((v - cmd.v).norm() <= 0.1, "mean velocity {v}");
}

/// The pace (published 0.95 s stride, 0.4 swing fraction) from a standstill at
/// 0.5 m/s. The planner narrows the pace's stance to 0.6 of the nominal width
/// (the CoM sways between the two support lines; the nearer they are, the slower
/// the sway), halves the footholds' inverted-pendulum gain and feeds it the
/// cycle-averaged lateral velocity, and bounds the CoM's height deviation
/// (without the bound the SQP heaves the body to ease the line supports until
/// the legs stretch straight). Also walks at 0.3, 0.45 and 0.55 m/s.
#[test]
fn paces() {
    check_walk(GaitPreset::Pace, 0.5, 0.0, 0.0);
}

/// When each swing foot of a trot lands in the plant, against its planned touchdown.
#[derive(Debug, Default)]
struct Landings {
    /// First contact after mid-swing minus the planned touchdown (s), per swing.
    lateness: Vec<f64>,
    /// Swings whose foot was still on the ground at mid-swing.
    dragged: usize,
    /// Landed feet off the ground again for more than 5 ms before their planned liftoff.
    relifted: usize,
    /// Physics steps with fewer than two feet on the ground (the trot plans none).
    flight_steps: usize,
    steps: usize,
}

impl Landings {
    fn percentile(&self, p: f64) -> f64 {
        let mut v = self.lateness.clone();
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * p).round() as usize]
    }
}

/// Trots 20 s from a standstill with the given cycle, one physics step at a
/// time, and times every landing from the plant's contact forces.
fn trot_landings(cycle: f64, vx: f64) -> Landings {
    let mut gait = Gait::preset(GaitPreset::Trot);
    gait.cycle = cycle;
    let mut sim = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    let mut r = Record::new();
    r.run(&mut sim, 1.0, &VelocityCommand::default());
    let m = sim.measurement();
    sim.control.set_gait(gait.clone(), &m);
    sim.control.walk(&m);
    // The gait clock's phase 0 (a walk tracking the body plan starts at its
    // entry phase).
    let start = m.time - sim.control.phase(m.time) * cycle;
    let cmd = VelocityCommand {
        v: Vector2::new(vx, 0.0),
        omega_z: 0.0,
    };
    let threshold = sim.plant.settings().contact_force_threshold;
    let mut out = Landings::default();
    // Per leg: the index of its next swing, and where it is in it.
    #[derive(Clone, Copy)]
    enum Stage {
        /// Before mid-swing.
        Lifting,
        /// After mid-swing, not yet down.
        Landing,
        /// Down, until the next planned liftoff.
        Landed,
        /// Lifted again after landing; waits for the next planned liftoff.
        Relifted,
    }
    // A walk from standing keeps each leg down until its first liftoff:
    // the first swing counted is the one that starts there.
    let first = gait.first_liftoffs(sim.control.phase(m.time));
    let mut legs: [(usize, Stage); 4] = std::array::from_fn(|leg| {
        let lift = m.time + first[leg] * cycle;
        let n = ((lift - start) / cycle - gait.legs[leg].liftoff - 1e-6).ceil();
        (n.max(0.0) as usize, Stage::Lifting)
    });
    // Physics steps each landed foot has been off the ground in a row.
    let mut air = [0usize; 4];
    let dt = sim.plant.dt();
    while sim.plant.time() < start + 20.0 {
        let until = sim.plant.time() + dt;
        r.run(&mut sim, until, &cmd);
        let t = sim.plant.time();
        let down = sim.plant.foot_forces().map(|f| f.z > threshold);
        out.steps += 1;
        if down.iter().filter(|&&d| d).count() < 2 {
            out.flight_steps += 1;
        }
        for (leg, (n, stage)) in legs.iter_mut().enumerate() {
            let phases = gait.legs[leg];
            let liftoff = start + (*n as f64 + phases.liftoff) * cycle;
            let mut touchdown = start + (*n as f64 + phases.touchdown) * cycle;
            while touchdown <= liftoff + 1e-9 {
                touchdown += cycle;
            }
            let next_liftoff = liftoff + cycle;
            match *stage {
                Stage::Lifting if t >= 0.5 * (liftoff + touchdown) => {
                    if down[leg] {
                        out.dragged += 1;
                        *n += 1;
                    } else {
                        *stage = Stage::Landing;
                    }
                }
                Stage::Landing if down[leg] => {
                    out.lateness.push(t - touchdown);
                    *stage = Stage::Landed;
                }
                Stage::Landed | Stage::Relifted if t >= next_liftoff - 1e-9 => {
                    *n += 1;
                    *stage = Stage::Lifting;
                }
                // Off the ground for more than two ticks (contacts flicker for a
                // physics step or two).
                Stage::Landed if t > touchdown && !down[leg] => {
                    air[leg] += 1;
                    if air[leg] > 5 {
                        out.relifted += 1;
                        *stage = Stage::Relifted;
                    }
                }
                Stage::Landed => air[leg] = 0,
                _ => {}
            }
        }
        if r.min_height <= MIN_HEIGHT || r.max_tilt >= MAX_TILT {
            break;
        }
    }
    assert_upright(&r, "trot landings");
    out
}

/// The swing feet land when the plan says, within two control ticks (5 ms:
/// a contact is seen at the next tick, and the stance must start there): the
/// median and the 90th percentile of (first contact - planned touchdown) for
/// the trot at 0.5 and 1.0 m/s, and for the 0.5 s cycle at 1.0 m/s. A foot
/// that lands is not lifted again before its planned liftoff, and the feet
/// never leave fewer than two on the ground for more than one tick per pair
/// switch on average (the trot plans no flight). Before the landing fix, the
/// 0.5 s cycle lifted every early-landed foot again and landed it 10-20 ms
/// after the plan, with ~19 ms of unplanned flight per pair switch.
#[test]
fn trot_swing_feet_land_on_time() {
    for (cycle, vx) in [(0.8, 0.5), (0.8, 1.0), (0.5, 1.0)] {
        let l = trot_landings(cycle, vx);
        let (median, p90) = (l.percentile(0.5), l.percentile(0.9));
        let switches = (20.0 / (0.5 * cycle)) as usize;
        println!(
            "trot {cycle} s at {vx} m/s: {} landings, lateness median {:.1} ms, p90 {:.1} ms, range {:.1}..{:.1} ms; {} dragged, {} lifted again; {} ms with < 2 feet down over {switches} pair switches",
            l.lateness.len(),
            median * 1e3,
            p90 * 1e3,
            l.percentile(0.0) * 1e3,
            l.percentile(1.0) * 1e3,
            l.dragged,
            l.relifted,
            l.flight_steps
        );
        let what = format!("trot {cycle} s at {vx} m/s");
        let bound = 0.005;
        assert!(
            l.lateness.len() + l.dragged >= 4 * switches / 2 - 4,
            "{what}: {l:?}"
        );
        assert!(median.abs() <= bound, "{what}: median lateness {median}");
        assert!(p90 <= bound, "{what}: 90th percentile lateness {p90}");
        assert_eq!(l.dragged, 0, "{what}: feet on the ground at mid-swing");
        assert_eq!(l.relifted, 0, "{what}: landed feet lifted again");
        let flight = l.flight_steps as f64 * 0.001;
        assert!(
            flight <= 0.0025 * switches as f64,
            "{what}: {flight} s with fewer than two feet down"
        );
    }
}

/// Outcome of [`trot_with_latency`].
#[derive(Debug)]
struct LatencyRun {
    min_height: f64,
    max_tilt: f64,
    velocity: Vector2<f64>,
    finite: bool,
    within_limits: bool,
    stalls: usize,
}

/// The bridge's timing in the plant, deterministically: the controller runs on
/// the state estimate from noisy sensors (noise seed `seed`), each joint
/// command reaches the drives `delay` physics steps (ms) after its
/// measurement, and at a tick with probability `1 / stall_every` (from a
/// seeded generator) the loop stalls for `stall` ms: no sample, no new command,
/// the drives keep the last one. Stands 1 s, trots 20 s at `vx`.
fn trot_with_latency(
    seed: u64,
    vx: f64,
    delay: usize,
    stall_every: u64,
    stall: usize,
    track_body_plan: bool,
) -> LatencyRun {
    use quadcore::control::JointCommand;
    use quadcore::estimate::{Estimator, EstimatorParams};
    let robot = default_robot();
    let mut loop_settings = LocomotionSettings::for_robot(&robot, &DEFAULT_STANDING_JOINTS);
    if !track_body_plan {
        loop_settings = loop_settings.point_mass();
    }
    let mut sim = ClosedLoop::standing_with(
        &robot,
        &DEFAULT_STANDING_JOINTS,
        Gait::preset(GaitPreset::Trot),
        0.0025,
        noisy_plant(seed),
        loop_settings,
    )
    .expect("the loop");
    sim.use_estimator(Estimator::new(&robot, EstimatorParams::default()))
        .expect("estimator");
    let cmd = forward(vx);
    let limits: Vec<f64> = (0..12)
        .map(|j| robot.model.bodies[j + 1].limits.effort)
        .collect();
    let mut rng = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    let mut out = LatencyRun {
        min_height: f64::INFINITY,
        max_tilt: 0.0,
        velocity: Vector2::zeros(),
        finite: true,
        within_limits: true,
        stalls: 0,
    };
    let (walk_at, end) = (1.0, 21.0);
    let mut walking = false;
    let mut pending: std::collections::VecDeque<(usize, JointCommand)> = Default::default();
    let mut applied: Option<JointCommand> = None;
    let mut stalled_until = 0;
    let mut from: Option<(f64, [f64; 2])> = None;
    let steps = (end * 1000.0) as usize;
    // Ticks at 400 Hz on the 1 kHz physics steps (2 and 3 ms apart).
    let mut next_tick_us = 0;
    for step in 0..steps {
        let tick = step * 1000 >= next_tick_us;
        if tick {
            next_tick_us += 2500;
        }
        if tick && step >= stalled_until {
            if walking && next() % stall_every == 0 {
                stalled_until = step + stall;
                out.stalls += 1;
            } else {
                let m = sim.measurement();
                if !walking && m.time >= walk_at - 1e-9 {
                    sim.control.walk(&m);
                    walking = true;
                }
                let v = if walking {
                    cmd
                } else {
                    VelocityCommand::default()
                };
                let c = sim.control.step(&m, &v).expect("the control loop runs");
                pending.push_back((step + delay, c));
            }
        }
        while pending.front().is_some_and(|(at, _)| *at <= step) {
            applied = pending.pop_front().map(|(_, c)| c);
        }
        let s = sim.plant.state();
        let tau = match &applied {
            Some(c) => c.torque(&s.q[7..19], &s.u[6..18]),
            None => [0.0; 12],
        };
        out.within_limits &= tau.iter().zip(&limits).all(|(t, l)| t.abs() <= l + 1e-6);
        let report = sim.plant.step(&tau);
        let s = sim.plant.state();
        out.finite &= report.state_finite && tau.iter().all(|t| t.is_finite());
        if walking {
            out.min_height = out.min_height.min(s.q[2]);
            out.max_tilt = out.max_tilt.max(tilt(&s.q));
            if from.is_none() && s.time >= walk_at + 3.0 {
                from = Some((s.time, [s.q[0], s.q[1]]));
            }
        }
        if !out.finite || out.min_height <= MIN_HEIGHT || out.max_tilt >= MAX_TILT {
            return out;
        }
    }
    let s = sim.plant.state();
    if let Some((t0, p0)) = from {
        out.velocity = Vector2::new(s.q[0] - p0[0], s.q[1] - p0[1]) / (s.time - t0);
    }
    out
}

/// Robust to the bridge's latency: on the state estimate, with every command
/// applied 4 ms late and 5 ms stalls (about one every 0.25 s), the trot walks
/// 20 s at 0.5 m/s within 10 % for three noise and stall seeds. (Before the
/// landing fixes of `trot_swing_feet_land_on_time`, 13 of 16 seeds with this
/// delay and stall rate fell within 10 s in a scratch harness of this loop.)
#[test]
fn trots_on_the_estimate_with_command_latency_and_stalls() {
    check_latency_runs(0.5, &[3, 7, 12], true);
}

/// The same at 1.0 m/s, on seeds that fell before the controller's
/// joint-limit rows (`WbcSettings::joint_limit_margin`): 4 of 16 seeds with
/// this latency fell, 7 of 16 on the estimate without latency; the hind knee
/// ran against its stop through the swing and the impacts rolled the base
/// over. With the rows 16 of 16 walk, with and without the latency.
#[test]
fn trots_fast_on_the_estimate_with_command_latency_and_stalls() {
    check_latency_runs(1.0, &[6, 7, 12], true);
}

/// The same on three of the seven noise seeds (of 0-19) that fell at about
/// 5 s when each body plan started from the measured CoM velocity: the
/// plan's first forces answered a noisy, late velocity error and the base
/// bounced off its stance feet. Started from the tracked plan's velocity and
/// the measured deviation's slow offset, 2 of the 20 fall (seeds 10 and 16).
/// The point-mass loop (`LocomotionSettings::point_mass`) walks them too.
#[test]
fn trots_fast_with_latency_on_seeds_that_fell() {
    check_latency_runs(1.0, &[4, 7, 12], true);
    check_latency_runs(1.0, &[4], false);
}

fn check_latency_runs(vx: f64, seeds: &[u64], track_body_plan: bool) {
    for &seed in seeds {
        let r = trot_with_latency(seed, vx, 4, 100, 5, track_body_plan);
        println!(
            "seed {seed}: mean velocity ({:.3}, {:.3}) m/s, min height {:.3} m, max tilt {:.3} rad, {} stalls",
            r.velocity.x, r.velocity.y, r.min_height, r.max_tilt, r.stalls
        );
        let what = format!("latency, {vx} m/s, seed {seed}");
        assert!(r.finite, "{what}: NaN");
        assert!(
            r.min_height > MIN_HEIGHT,
            "{what}: base fell to {:.3} m",
            r.min_height
        );
        assert!(
            r.max_tilt < MAX_TILT,
            "{what}: base tilted {:.3} rad",
            r.max_tilt
        );
        assert!(r.within_limits, "{what}: a torque over its limit");
        assert!(r.stalls > 10, "{what}: only {} stalls", r.stalls);
        assert!(
            (r.velocity - Vector2::new(vx, 0.0)).norm() <= 0.1 * vx,
            "{what}: mean velocity {}",
            r.velocity
        );
    }
}

/// The bound (published 0.4 s stride, 0.6 swing fraction: two flights) at
/// 0.3 to 1 m/s from a standstill. The base pitches as the body plan's
/// forces turn it (docs/ALGORITHMS.md 10), the walk starts at the gait's
/// entry phase, the command ramps at every gait's 0.5 m/s^2 and swing
/// references stay within the legs' reach of the hips.
#[test]
fn bounds() {
    for vx in [0.3, 0.5, 0.6, 0.7, 1.0] {
        check_walk(GaitPreset::Bound, vx, 0.0, 0.0);
    }
}

/// The point-mass loop's bound: its command reference stays at rest while the
/// base leans on four feet, then rises at `max_command_acceleration`, not
/// faster.
#[test]
fn the_point_mass_bound_ramps_its_command_from_the_end_of_the_lean() {
    let robot = default_robot();
    let settings = LocomotionSettings::for_robot(&robot, &DEFAULT_STANDING_JOINTS).point_mass();
    let mut sim = ClosedLoop::standing_with(
        &robot,
        &DEFAULT_STANDING_JOINTS,
        Gait::preset(GaitPreset::Bound),
        0.0025,
        PlantSettings::default(),
        settings,
    )
    .expect("the loop");
    stand_then_walk(&mut sim);
    let lean_end = sim.plant.time() + sim.control.settings.entry_lean_duration;
    let a = sim.control.settings.max_command_acceleration;
    assert!(a > 0.0 && a.is_finite());
    let cmd = forward(1.0);
    let mut refs = Vec::new();
    sim.run_until(lean_end + 1.0 / a + 0.5, &cmd, |l, log| {
        refs.push((log.time, l.control.last.command_reference.v.x));
    })
    .expect("the control loop runs");
    for &(t, v) in refs.iter().filter(|(t, _)| *t < lean_end - 0.01) {
        assert!(v < 0.01, "reference {v} m/s at {t:.3} s, while leaning");
    }
    for w in refs.windows(2) {
        let (dt, dv) = (w[1].0 - w[0].0, w[1].1 - w[0].1);
        assert!(dv <= a * dt + 1e-9, "reference rose {dv} m/s in {dt} s");
    }
    let last = refs.last().expect("ticks").1;
    assert!((last - 1.0).abs() < 1e-9, "reference {last} m/s at the end");
}

/// The bound on the state estimator fed by noisy encoders and IMU, at 0.7 m/s.
#[test]
fn bounds_on_the_state_estimate_with_sensor_noise() {
    let mut sim = loop_on_the_estimate(GaitPreset::Bound, 11);
    let mut r = stand_then_walk(&mut sim);
    let cmd = forward(0.7);
    r.run(&mut sim, 21.0, &cmd);
    assert_upright(&r, "bound on the estimate");
    assert_within_limits(&sim, "bound on the estimate");
    let (v, _) = r.mean_motion(4.0, 21.0);
    println!(
        "bound on the estimate: mean velocity ({:.3}, {:.3}) m/s, min height {:.3} m, max tilt {:.3} rad",
        v.x, v.y, r.min_height, r.max_tilt
    );
    assert!((v - cmd.v).norm() <= 0.1 * 0.7, "mean velocity {v}");
}

/// The rotary gallop (0.4 s cycle, duty 0.38, LH, RH, RF, LF with 0.1 cycle
/// between the feet of a pair, two short flights: see `Gait::preset`) at 0.3
/// to 1 m/s from a standstill, the body turning as the body plan's forces
/// turn it. At 0.3 m/s its sideways drift is the test: with the velocity
/// correction held to 0.3 of the speed it drifted 0.048 m/s
/// (`LocomotionSettings::velocity_correction_limit`).
#[test]
fn gallops() {
    check_walk(GaitPreset::Gallop, 0.3, 0.0, 0.0);
    check_walk(GaitPreset::Gallop, 0.5, 0.0, 0.0);
    check_walk(GaitPreset::Gallop, 1.0, 0.0, 0.0);
}

/// The gallop turns, at 0.5 m/s and 0.5 rad/s, at its height: with the
/// whole-body controller's rows weighed equally it sank to the ground within
/// 10 strides (`WbcSettings::com_height_weight`).
#[test]
fn gallops_turning() {
    check_walk(GaitPreset::Gallop, 0.5, 0.0, 0.5);
}

/// Tracking the body plan (the default loop, one model and one set of
/// settings for every gait: no tilt reference, no entry lean), every preset
/// walks 20 s within 10 % at 0.5 m/s. The walk starts on four feet at the
/// gait's entry phase, each leg down until its first liftoff. Before the
/// plan started from the measured velocity's slow offset and the velocity
/// correction was bounded by the speed, the bound ran at 0.61 m/s and the
/// gallop drifted 0.16 m/s sideways.
#[test]
fn every_preset_walks_within_five_centimetres_a_second() {
    let robot = default_robot();
    for preset in GaitPreset::ALL {
        let settings = LocomotionSettings::for_robot(&robot, &DEFAULT_STANDING_JOINTS);
        let mut sim = ClosedLoop::standing_with(
            &robot,
            &DEFAULT_STANDING_JOINTS,
            Gait::preset(preset),
            0.0025,
            PlantSettings::default(),
            settings,
        )
        .expect("the loop");
        let mut r = stand_then_walk(&mut sim);
        let cmd = forward(0.5);
        let mut first = None;
        sim.run_until(sim.plant.time() + 0.01, &cmd, |l, _| {
            first.get_or_insert(l.control.last.contacts);
        })
        .expect("the control loop runs");
        assert_eq!(
            first,
            Some([true; 4]),
            "{}: the walk starts on four feet",
            preset.name()
        );
        r.run(&mut sim, 21.0, &cmd);
        let what = format!("{} tracking the body plan", preset.name());
        println!(
            "{what}: max tilt {:.3} rad, min height {:.3} m",
            r.max_tilt, r.min_height
        );
        assert_upright(&r, &what);
        assert_within_limits(&sim, &what);
        let (v, _) = r.mean_motion(4.0, 21.0);
        println!(
            "{what}: mean velocity ({:.3}, {:.3}) m/s, min height {:.3} m, max tilt {:.3} rad",
            v.x, v.y, r.min_height, r.max_tilt
        );
        assert!((v - cmd.v).norm() <= 0.05, "{what}: mean velocity {v}");
    }
}

/// A walk commanded nothing stays where it is: its drift is corrected as a
/// moving walk's is (the correction's limit taken of at least
/// `LocomotionSettings::velocity_correction_min_speed`). A pronk drawn with
/// uneven duties (the agreement cases' pronk~63) drifted 0.07 m/s backward
/// in place, the flying trot 0.08 on ANYmal C, before the floor.
#[test]
fn walks_in_place_without_drifting() {
    use quadcore::gait::LegPhases;
    let pronk = Gait::new(
        "pronk~63",
        0.61,
        [
            LegPhases::new(0.06, 0.735),
            LegPhases::new(0.025, 0.601),
            LegPhases::new(0.961, 0.507),
            LegPhases::new(0.022, 0.541),
        ],
    )
    .expect("a gait");
    for gait in [pronk, Gait::preset(GaitPreset::FlyingTrot)] {
        let robot = default_robot();
        let mut sim = ClosedLoop::standing(&robot, &DEFAULT_STANDING_JOINTS, gait.clone(), 0.0025)
            .expect("the loop");
        let mut r = stand_then_walk(&mut sim);
        r.run(&mut sim, 21.0, &VelocityCommand::default());
        assert_upright(&r, &gait.name);
        let (v, w) = r.mean_motion(11.0, 21.0);
        println!(
            "{} in place: mean velocity ({:.3}, {:.3}) m/s, yaw rate {w:.3} rad/s",
            gait.name, v.x, v.y
        );
        assert!(v.norm() < 0.03, "{} drifts at {v} m/s in place", gait.name);
    }
}
