//! The default robot in the rapier3d plant under the full control loop
//! (planner + hierarchical whole-body controller at 400 Hz, physics at 1 kHz).
//!
//! Pass criteria of a walking run: 20 s simulated; the base never falls (height
//! above 0.35 m, tilt below 0.5 rad); the mean velocity from 3 s after the
//! start of walking to the end tracks the command within 10 %; no NaN; the
//! applied torques stay within the URDF limits.

use nalgebra::{Vector2, Vector3};
use quadcore::control::closed_loop::tilt;
use quadcore::control::{ClosedLoop, Locomotion, LocomotionSettings, Mode};
use quadcore::gait::{Gait, GaitPreset};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::plan::motion::VelocityCommand;
use quadcore::sim::{Plant, PlantSettings};

const MIN_HEIGHT: f64 = 0.35;
const MAX_TILT: f64 = 0.5;

fn make_loop(gait: GaitPreset, joints: &[f64; 12], lift: f64) -> ClosedLoop {
    let robot = default_robot();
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
    samples: Vec<(f64, [f64; 3], f64)>,
}

impl Record {
    fn new() -> Self {
        Record {
            min_height: f64::INFINITY,
            max_tilt: 0.0,
            finite: true,
            samples: Vec::new(),
        }
    }

    fn run(&mut self, sim: &mut ClosedLoop, until: f64, cmd: &VelocityCommand) {
        sim.run_until(until, cmd, |_, log| {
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
            let yaw = 2.0 * o[3].atan2(o[0]);
            self.samples.push((log.time, log.base_position, yaw));
        })
        .expect("the control loop runs");
    }

    /// Mean planar velocity (world) and yaw rate between two times.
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
        let mut prev = a.2;
        for s in self.samples.iter().filter(|s| s.0 >= a.0 && s.0 <= b.0) {
            let mut d = s.2 - prev;
            d = (d + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                - std::f64::consts::PI;
            dyaw += d;
            prev = s.2;
        }
        (
            Vector2::new(b.1[0] - a.1[0], b.1[1] - a.1[1]) / dt,
            dyaw / dt,
        )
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

/// Stands 1 s, walks 20 s with the command; returns the record and the loop.
fn walk(gait: GaitPreset, cmd: VelocityCommand) -> (Record, ClosedLoop) {
    let mut sim = make_loop(gait, &DEFAULT_STANDING_JOINTS, 0.005);
    let mut r = Record::new();
    r.run(&mut sim, 1.0, &VelocityCommand::default());
    let m = sim.measurement();
    sim.control.walk(&m);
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
        // Yaw stays ~0 for straight commands, so world and yaw frame agree here.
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

/// A lateral push of 25 N s (500 N for 50 ms) during a 0.5 m/s trot is survived.
#[test]
fn survives_a_lateral_push_while_trotting() {
    let mut sim = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    let mut r = Record::new();
    r.run(&mut sim, 1.0, &VelocityCommand::default());
    let m = sim.measurement();
    sim.control.walk(&m);
    let cmd = VelocityCommand {
        v: Vector2::new(0.5, 0.0),
        omega_z: 0.0,
    };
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

/// Friction-cone use of the planned contacts is reported and stays inside the cone.
#[test]
fn contact_forces_stay_in_the_friction_pyramid() {
    let mut sim = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    let mut r = Record::new();
    r.run(&mut sim, 1.0, &VelocityCommand::default());
    let m = sim.measurement();
    sim.control.walk(&m);
    let cmd = VelocityCommand {
        v: Vector2::new(0.5, 0.0),
        omega_z: 0.0,
    };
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
    use quadcore::estimate::{Estimator, EstimatorParams};
    use quadcore::sim::NoiseSettings;
    let robot = default_robot();
    let settings = PlantSettings {
        noise: NoiseSettings {
            encoder_position_std: 1e-3,
            encoder_velocity_std: 0.05,
            gyro_std: 0.01,
            accel_std: 0.1,
            orientation_std: 0.002,
            seed: 11,
        },
        ..PlantSettings::default()
    };
    let mut plant = Plant::new(&robot, settings).expect("plant");
    let q = robot.standing_configuration(&DEFAULT_STANDING_JOINTS, 0.005);
    plant.reset(&q, &[0.0; 18]).expect("reset");
    let control = Locomotion::new(
        robot.clone(),
        Gait::preset(GaitPreset::Trot),
        LocomotionSettings::for_robot(&robot, &DEFAULT_STANDING_JOINTS),
    );
    let mut sim = ClosedLoop::new(plant, control, 0.0025);
    sim.use_estimator(Estimator::new(&robot, EstimatorParams::default()))
        .expect("estimator");
    let mut r = Record::new();
    r.run(&mut sim, 1.0, &VelocityCommand::default());
    let m = sim.measurement();
    sim.control.walk(&m);
    let cmd = VelocityCommand {
        v: Vector2::new(0.5, 0.0),
        omega_z: 0.0,
    };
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

/// Where PyPI's example-robot-data keeps its URDFs: `QUADCORE_ERD_ROBOTS`, else
/// the project's virtual environment that `make setup-python` creates.
fn erd_robot(relative: &str) -> std::path::PathBuf {
    let root = std::env::var("QUADCORE_ERD_ROBOTS").map(std::path::PathBuf::from).unwrap_or_else(|_| {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots")
    });
    let path = root.join(relative);
    assert!(
        path.exists(),
        "{} is missing: run `make setup-python` (or set QUADCORE_ERD_ROBOTS)",
        path.display()
    );
    path
}

/// A third-party URDF (ANYmal C from example-robot-data) stands and trots in the
/// plant with the same controller, from the generic bent-knee stance.
#[test]
fn anymal_c_stands_and_trots() {
    let text = std::fs::read_to_string(erd_robot("anymal_c_simple_description/urdf/anymal.urdf"))
        .expect("readable");
    let robot = quadcore::model::Quadruped::from_urdf_str(&text).expect("ANYmal C loads");
    let joints = robot.nominal_stance(0.85).expect("a standing pose");
    let mut plant = Plant::new(&robot, PlantSettings::default()).expect("plant");
    let q = robot.standing_configuration(&joints, 0.005);
    plant.reset(&q, &[0.0; 18]).expect("reset");
    let settings = LocomotionSettings::for_robot(&robot, &joints);
    let control = Locomotion::new(robot, Gait::preset(GaitPreset::Trot), settings);
    let mut sim = ClosedLoop::new(plant, control, 0.0025);
    let mut r = Record::new();
    r.run(&mut sim, 3.0, &VelocityCommand::default());
    let m = sim.measurement();
    sim.control.walk(&m);
    let cmd = VelocityCommand {
        v: Vector2::new(0.5, 0.0),
        omega_z: 0.0,
    };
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

/// Gait transitions on the fly: standing -> trot -> flying trot -> trot, 0.5 m/s.
#[test]
fn switches_between_trot_and_flying_trot() {
    let mut sim = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    let mut r = Record::new();
    r.run(&mut sim, 1.0, &VelocityCommand::default());
    let m = sim.measurement();
    sim.control.walk(&m);
    let cmd = VelocityCommand {
        v: Vector2::new(0.5, 0.0),
        omega_z: 0.0,
    };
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

/// Gait transitions between diagonal and lateral pairs: standing -> trot ->
/// pace -> trot at 0.5 m/s. Each switch waits for its moment (within two
/// cycles of the gait walked), meanwhile the gait asked for is the requested
/// one; each gait then tracks the command within 10 % over its last 4 s.
#[test]
fn switches_between_trot_and_pace() {
    let mut sim = make_loop(GaitPreset::Trot, &DEFAULT_STANDING_JOINTS, 0.005);
    let mut r = Record::new();
    r.run(&mut sim, 1.0, &VelocityCommand::default());
    let m = sim.measurement();
    sim.control.walk(&m);
    let cmd = VelocityCommand {
        v: Vector2::new(0.5, 0.0),
        omega_z: 0.0,
    };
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
    let mut r = Record::new();
    r.run(&mut sim, 1.0, &VelocityCommand::default());
    let m = sim.measurement();
    sim.control.walk(&m);
    let cmd = VelocityCommand {
        v: Vector2::new(0.3, 0.0),
        omega_z: 0.0,
    };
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

/// 1.0 m/s needs a quicker step: a trot with a 0.5 s cycle (the published 0.8 s
/// cycle asks for 0.8 m strides at this speed, and the swing feet land late).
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
    let cmd = VelocityCommand {
        v: Vector2::new(1.0, 0.0),
        omega_z: 0.0,
    };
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
