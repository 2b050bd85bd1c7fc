//! The control loop and the physics plant stepped together: the controller at
//! its rate (default 400 Hz), the plant at its own (1 kHz), the last joint
//! command held between control ticks. Shared by the closed-loop tests,
//! `quadctl sim` and the page.

use nalgebra::Vector3;

use super::fall::{Fall, FallRule};
use super::locomotion::{
    JointCommand, Locomotion, LocomotionError, LocomotionSettings, Measurement,
};
use crate::estimate::{Estimator, EstimatorInput};
use crate::gait::Gait;
use crate::model::Quadruped;
use crate::plan::motion::VelocityCommand;
use crate::sim::{Plant, PlantSettings};

/// One control tick as logged.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TickLog {
    pub time: f64,
    pub base_position: [f64; 3],
    pub base_orientation: [f64; 4],
    pub base_linear_velocity: [f64; 3],
    pub base_angular_velocity: [f64; 3],
    pub joint_positions: [f64; 12],
    pub joint_torques: [f64; 12],
    pub contacts: [bool; 4],
}

#[derive(Clone)]
pub struct ClosedLoop {
    pub plant: Plant,
    pub control: Locomotion,
    pub control_period: f64,
    next_control: f64,
    command: JointCommand,
    /// The largest absolute torque applied to each joint so far.
    pub peak_torque: [f64; 12],
    /// Torques the plant had to clamp to the limits.
    pub clamped: u64,
    /// The joints' mechanical work so far (J): the sum over physics steps of
    /// `|tau_j qdot_j| dt`, the torque the plant applied (after its clamp)
    /// times the joint rate at the start of the step. Braking counts as
    /// work, as the motors spend energy on it: what a cost of transport
    /// charges.
    pub joint_work: f64,
    /// When set, the controller sees the estimator's state built from the plant's
    /// (noisy) sensors instead of the ground truth: the real robot's data path.
    pub estimator: Option<Estimator>,
    /// Largest estimation errors so far: base position (m) and velocity (m/s).
    pub estimate_error: (f64, f64),
    last_measurement: Option<f64>,
    /// Set once commanding stopped: the drives' damping gain (N m s / rad).
    damping: Option<f64>,
    /// When the robot counts as fallen: the controlled robot's own rule.
    pub fall_rule: FallRule,
}

pub use super::fall::tilt;

/// How high above the ground a loop made by [`ClosedLoop::standing`] starts
/// the robot's lowest foot (m): a little lets the plant settle onto its feet.
pub const START_LIFT: f64 = 0.005;

impl ClosedLoop {
    /// Base height below which the robot counts as fallen ([`FallRule`]).
    pub fn fall_height(&self) -> f64 {
        self.fall_rule.min_base_height
    }

    /// Whether the robot has fallen now, and why: [`FallRule::judge`] on
    /// the plant's true state, or its body on the ground (a robot pushed
    /// over can come to rest on its belly above the height bound: the
    /// default robot's base at 0.29 m, the bound 0.28 m). Walking touches
    /// the ground with the feet alone (the closed-loop suite holds every
    /// gait to it).
    pub fn fall(&self) -> Option<Fall> {
        self.fall_rule
            .judge(&self.plant.state().q)
            .or_else(|| self.plant.body_on_ground().then_some(Fall::BodyOnGround))
    }

    /// Whether the robot has fallen now.
    pub fn fallen(&self) -> bool {
        self.fall().is_some()
    }

    /// The robot standing on `joints` in a default plant ([`START_LIFT`] above
    /// the ground, at rest), controlled with its default settings to walk
    /// `gait`, ticking every `control_period`: the loop of the page, `quadctl
    /// sim` and the agreement trials.
    pub fn standing(
        robot: &Quadruped,
        joints: &[f64; 12],
        gait: Gait,
        control_period: f64,
    ) -> Result<ClosedLoop, String> {
        let settings = LocomotionSettings::for_robot(robot, joints);
        Self::standing_with(
            robot,
            joints,
            gait,
            control_period,
            PlantSettings::default(),
            settings,
        )
    }

    /// The same in a plant with `plant` settings (noise, randomized
    /// physics) and a loop with `settings`: the one constructor behind the
    /// page, `quadctl sim`, the agreement trials and the closed-loop tests.
    pub fn standing_with(
        robot: &Quadruped,
        joints: &[f64; 12],
        gait: Gait,
        control_period: f64,
        plant: PlantSettings,
        settings: LocomotionSettings,
    ) -> Result<ClosedLoop, String> {
        let mut plant = Plant::new(robot, plant)
            .map_err(|e| format!("the physics plant refused the robot: {e}"))?;
        let height = robot.standing_height(joints);
        if !height.is_finite() || height <= 0.0 {
            return Err(format!(
                "the robot cannot stand: standing height {height} m"
            ));
        }
        let q = robot.standing_configuration(joints, START_LIFT);
        plant
            .reset(&q, &[0.0; 18])
            .map_err(|e| format!("the physics plant refused the start pose: {e}"))?;
        let control = Locomotion::new(robot.clone(), gait, settings);
        Ok(ClosedLoop::new(plant, control, control_period))
    }

    pub fn new(plant: Plant, control: Locomotion, control_period: f64) -> Self {
        let fall_rule = FallRule::for_robot(&control.robot, &control.settings.nominal_joints);
        Self {
            fall_rule,
            plant,
            control,
            control_period,
            next_control: 0.0,
            command: JointCommand {
                tau: [0.0; 12],
                q: [0.0; 12],
                qd: [0.0; 12],
                kp: [0.0; 12],
                kd: [0.0; 12],
            },
            peak_torque: [0.0; 12],
            clamped: 0,
            joint_work: 0.0,
            estimator: None,
            estimate_error: (0.0, 0.0),
            last_measurement: None,
            damping: None,
        }
    }

    /// Closes the loop on the state estimator, started at the plant's true state.
    pub fn use_estimator(
        &mut self,
        mut estimator: Estimator,
    ) -> Result<(), crate::estimate::EstimateError> {
        let s = self.plant.state();
        let joints: [f64; 12] = std::array::from_fn(|j| s.q[7 + j]);
        estimator.reset(
            &Vector3::new(s.q[0], s.q[1], s.q[2]),
            &Vector3::new(s.u[0], s.u[1], s.u[2]),
            [s.q[3], s.q[4], s.q[5], s.q[6]],
            &joints,
        )?;
        self.estimator = Some(estimator);
        Ok(())
    }

    pub fn measurement(&mut self) -> Measurement {
        let truth = self.plant.state();
        let sensors = self.plant.sensors();
        let contacts = sensors.foot_contacts;
        // The time since the last sample: ticks land on physics steps, so at
        // 400 Hz over 1 ms steps they alternate 2 and 3 ms.
        let dt = match self.last_measurement {
            Some(t) if truth.time > t => truth.time - t,
            _ => self.control_period,
        };
        self.last_measurement = Some(truth.time);
        if let Some(est) = self.estimator.as_mut() {
            let input = EstimatorInput {
                dt,
                imu_orientation: sensors.imu_orientation,
                imu_angular_velocity: Vector3::from(sensors.imu_angular_velocity),
                imu_linear_acceleration: Vector3::from(sensors.imu_linear_acceleration),
                joint_positions: sensors.joint_positions,
                joint_velocities: sensors.joint_velocities,
                contacts,
            };
            // A rejected sample keeps the last estimate (the filter says so in its counters).
            let _ = est.update(&input);
            let q = est.q(&sensors.joint_positions);
            let u = est.u(&sensors.joint_velocities);
            let ep = (0..3)
                .map(|i| (q[i] - truth.q[i]).abs())
                .fold(0.0, f64::max);
            let ev = (0..3)
                .map(|i| (u[i] - truth.u[i]).abs())
                .fold(0.0, f64::max);
            self.estimate_error.0 = self.estimate_error.0.max(ep);
            self.estimate_error.1 = self.estimate_error.1.max(ev);
            return Measurement {
                time: truth.time,
                q,
                u,
                contacts,
            };
        }
        Measurement {
            time: truth.time,
            q: truth.q,
            u: truth.u,
            contacts,
        }
    }

    /// Runs until the plant time reaches `until`; calls `on_tick` after every control tick.
    pub fn run_until<F: FnMut(&ClosedLoop, &TickLog)>(
        &mut self,
        until: f64,
        velocity: &VelocityCommand,
        mut on_tick: F,
    ) -> Result<(), LocomotionError> {
        while self.plant.time() < until - 1e-12 {
            if self.control_due() {
                self.logged_control_tick(velocity, &mut on_tick)?;
            }
            self.physics_step()?;
        }
        Ok(())
    }

    /// Runs exactly one control tick: steps the plant to it when it is not due
    /// yet, ticks, then steps on until the next one is due. Where the plant's
    /// step does not divide the control period (1 ms and 2.5 ms) the plant
    /// advances by whole steps, 2 or 3 ms, and the ticks keep their period on
    /// average. The same schedule as [`Self::run_until`], cut at ticks.
    pub fn run_one_tick<F: FnMut(&ClosedLoop, &TickLog)>(
        &mut self,
        velocity: &VelocityCommand,
        mut on_tick: F,
    ) -> Result<(), LocomotionError> {
        while !self.control_due() {
            self.physics_step()?;
        }
        self.logged_control_tick(velocity, &mut on_tick)?;
        while !self.control_due() {
            self.physics_step()?;
        }
        Ok(())
    }

    fn logged_control_tick<F: FnMut(&ClosedLoop, &TickLog)>(
        &mut self,
        velocity: &VelocityCommand,
        on_tick: &mut F,
    ) -> Result<(), LocomotionError> {
        let m = self.control_tick(velocity)?;
        let torques = self.command.torque(&m.q[7..19], &m.u[6..18]);
        let log = TickLog {
            time: m.time,
            base_position: [m.q[0], m.q[1], m.q[2]],
            base_orientation: [m.q[3], m.q[4], m.q[5], m.q[6]],
            base_linear_velocity: [m.u[0], m.u[1], m.u[2]],
            base_angular_velocity: [m.u[3], m.u[4], m.u[5]],
            joint_positions: std::array::from_fn(|j| m.q[7 + j]),
            joint_torques: torques,
            contacts: self.control.last.contacts,
        };
        on_tick(self, &log);
        Ok(())
    }

    /// Whether the controller's next tick is due at the plant's time.
    pub fn control_due(&self) -> bool {
        self.plant.time() >= self.next_control - 1e-12
    }

    /// Stops commanding, as the bridge does when the robot falls (it sends a
    /// Disable, and the robot's drives damp): from now on the drives hold no
    /// stiffness and no feed-forward, only `kd` toward zero joint velocity,
    /// and the controller is no longer stepped. Ticks keep their schedule
    /// (the estimator still runs); a new loop commands again.
    pub fn stop_commanding(&mut self, kd: f64) {
        let kd = if kd.is_finite() { kd.max(0.0) } else { 0.0 };
        let q = self.plant.state().q;
        self.command = JointCommand {
            tau: [0.0; 12],
            q: std::array::from_fn(|j| q[7 + j]),
            qd: [0.0; 12],
            kp: [0.0; 12],
            kd: [kd; 12],
        };
        self.damping = Some(kd);
    }

    /// Whether the controller commands the drives (see [`Self::stop_commanding`]).
    pub fn commanding(&self) -> bool {
        self.damping.is_none()
    }

    /// One control tick: samples the plant (through the estimator where one is
    /// set), steps the controller and holds its command for the drives until
    /// the next tick. Returns the measurement the controller saw.
    pub fn control_tick(
        &mut self,
        velocity: &VelocityCommand,
    ) -> Result<Measurement, LocomotionError> {
        let m = self.measurement();
        if self.damping.is_none() {
            self.command = self.control.step(&m, velocity)?;
        }
        self.next_control += self.control_period;
        Ok(m)
    }

    /// One physics step under the held command: the drives apply its PD on
    /// their own measurement, every physics step.
    pub fn physics_step(&mut self) -> Result<(), LocomotionError> {
        let s = self.plant.state();
        let tau = self.command.torque(&s.q[7..19], &s.u[6..18]);
        for (p, t) in self.peak_torque.iter_mut().zip(&tau) {
            *p = p.max(t.abs());
        }
        let report = self.plant.step(&tau);
        let applied = self.plant.applied_torques();
        self.joint_work += (0..12)
            .map(|j| (applied[j] * s.u[6 + j]).abs())
            .sum::<f64>()
            * self.plant.dt();
        self.clamped += report.clamped_torques as u64;
        if !report.state_finite {
            return Err(LocomotionError::InvalidMeasurement(
                "the plant diverged".into(),
            ));
        }
        Ok(())
    }

    /// External push on the base (world frame, N) for `duration` s.
    pub fn push(&mut self, force: Vector3<f64>, duration: f64) {
        let _ = self.plant.push(force, duration);
    }
}
