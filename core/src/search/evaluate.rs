//! Scoring one gait variant (docs/ALGORITHMS.md 11.3): the verdict first,
//! then the closed loop with sensor noise on the state estimate and a push,
//! then pushes of growing size at three phases of the cycle.
//!
//! Every number comes from the plant: the velocity reached, the joints'
//! mechanical work ([`ClosedLoop::joint_work`]), the ground forces where the
//! feet stand. The verdict only decides whether a variant is worth
//! simulating.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::space::{gait_from_value, gait_to_value};
use crate::assess::trial::world_yaw_rate;
use crate::assess::{gait_verdict, untracked_axis, verdict_in_brief, TrialSettings};
use crate::control::{ClosedLoop, LocomotionSettings};
use crate::estimate::{Estimator, EstimatorParams};
use crate::gait::{Gait, PolygonOptions, SupportPolygon};
use crate::math::heading_yaw;
use crate::model::Quadruped;
use crate::plan::motion::VelocityCommand;
use crate::sim::{NoiseSettings, PlantSettings};

const GRAVITY: f64 = 9.81;

/// How a variant is simulated and scored.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvaluationSettings {
    /// Standing before the walk (s).
    pub stand_s: f64,
    /// Walking at the command (s).
    pub walk_s: f64,
    /// The last part of the walk over which velocity, cost of transport and
    /// CoP margin are measured (s).
    pub measured_s: f64,
    /// Control rate (Hz).
    pub control_rate: f64,
    /// Per axis the reached velocity may miss the command by
    /// `relative_tolerance * |command| + absolute_tolerance` (m/s, rad/s).
    pub relative_tolerance: f64,
    pub absolute_tolerance: f64,
    /// The sensors read with the real robot's noise and the controller sees
    /// the state estimate (else the plant's true state).
    pub sensor_noise: bool,
    /// The walk's own push: the lateral velocity it gives the whole robot
    /// (m/s; the impulse is this times the mass), 0 for none.
    pub push_speed: f64,
    /// When in the walk it comes (s from the walk's start).
    pub push_at: f64,
    /// How long any push lasts (s).
    pub push_duration: f64,
    /// Push margin: the bisection's steps per phase (0: no margin measured).
    pub margin_probes: usize,
    /// The largest lateral velocity change the margin tries (m/s).
    pub margin_max_speed: f64,
    /// How long after a probe's push the robot must stay up (s).
    pub probe_s: f64,
    /// Only variants the verdict calls feasible are simulated.
    pub filter_by_verdict: bool,
}

impl Default for EvaluationSettings {
    fn default() -> Self {
        Self {
            stand_s: 1.0,
            walk_s: 9.0,
            measured_s: 4.0,
            control_rate: 400.0,
            // The agreement trials' tolerance: one rule for "walks the command".
            relative_tolerance: TrialSettings::default().relative_tolerance,
            absolute_tolerance: TrialSettings::default().absolute_tolerance,
            sensor_noise: true,
            push_speed: 0.2,
            push_at: 3.0,
            push_duration: 0.1,
            margin_probes: 4,
            margin_max_speed: 1.0,
            probe_s: 2.0,
            filter_by_verdict: true,
        }
    }
}

impl EvaluationSettings {
    /// Short walks and one margin probe: for tests and quick looks.
    pub fn quick() -> Self {
        Self {
            walk_s: 4.0,
            measured_s: 2.0,
            push_at: 1.0,
            margin_probes: 1,
            probe_s: 1.0,
            ..Self::default()
        }
    }

    pub fn validate(&self) -> Result<(), String> {
        let positive = |x: f64| x.is_finite() && x > 0.0;
        let ok = self.stand_s.is_finite()
            && self.stand_s >= 0.0
            && positive(self.walk_s)
            && positive(self.measured_s)
            && self.measured_s <= self.walk_s
            && positive(self.control_rate)
            && self.relative_tolerance.is_finite()
            && self.relative_tolerance >= 0.0
            && self.absolute_tolerance.is_finite()
            && self.absolute_tolerance >= 0.0
            && self.push_speed.is_finite()
            && self.push_speed >= 0.0
            && self.push_at.is_finite()
            && self.push_at >= 0.0
            && positive(self.push_duration)
            && self.margin_max_speed.is_finite()
            && self.margin_max_speed >= 0.0
            && positive(self.probe_s)
            && self.margin_probes <= 32;
        if ok {
            Ok(())
        } else {
            Err(format!("invalid evaluation settings: {self:?}"))
        }
    }

    fn trial(&self) -> TrialSettings {
        TrialSettings {
            relative_tolerance: self.relative_tolerance,
            absolute_tolerance: self.absolute_tolerance,
            ..TrialSettings::default()
        }
    }
}

/// The objective of a variant the verdict ruled out (not simulated).
pub const OBJECTIVE_INFEASIBLE: f64 = 1000.0;
/// Objectives of simulated variants that do not walk start here; those
/// that fell add the share of the walk they missed, so the optimizer still
/// learns which of the failures came closer.
pub const OBJECTIVE_FELL: f64 = 200.0;
/// Objectives of variants that stayed up but missed the command start here.
pub const OBJECTIVE_UNTRACKED: f64 = 100.0;

/// A variant: a point of the search space and its gait.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Variant {
    /// The variant's number within its search (0, 1, 2, ... in proposal order).
    pub id: usize,
    pub generation: usize,
    /// Its point in the unit cube ([`super::SearchSpace::gait`]).
    pub z: Vec<f64>,
    #[serde(serialize_with = "gait_to_value", deserialize_with = "gait_from_value")]
    pub gait: Gait,
}

/// What the evaluation of one variant found; one line of a search's
/// results file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VariantResult {
    pub id: usize,
    pub generation: usize,
    /// The variant's gait file.
    #[serde(serialize_with = "gait_to_value", deserialize_with = "gait_from_value")]
    pub gait: Gait,
    /// The verdict said feasible, and the kinds of its reasons.
    pub feasible: bool,
    pub reasons: Vec<String>,
    /// Whether the closed loop ran (not when the verdict filtered it out).
    pub simulated: bool,
    /// No fall, no loop error, every axis of the command tracked.
    pub walks: bool,
    /// Time of the fall, from the start of the trial (s).
    pub fell_at: Option<f64>,
    /// Mean velocity over the measured window (heading frame m/s, rad/s).
    pub reached: [f64; 3],
    pub error: Option<String>,
    /// Joint work over weight times distance, over the measured window:
    /// `sum |tau qdot| dt / (m g d)`, `d` the planar path length.
    pub cost_of_transport: Option<f64>,
    /// Mean mechanical power of the joints over the measured window (W).
    pub mean_power: Option<f64>,
    /// The largest lateral impulse survived (N s), the least over the three
    /// phases, and each phase's.
    pub push_margin: Option<f64>,
    pub push_margins: Vec<f64>,
    /// Mean signed distance of the measured centre of pressure inside the
    /// support of the feet in contact (m, positive inside), over the
    /// measured window's stance instants.
    pub cop_margin: Option<f64>,
    /// What the optimizer minimizes: the cost of transport of a walking
    /// variant, else a penalty ([`OBJECTIVE_INFEASIBLE`], [`OBJECTIVE_FELL`],
    /// [`OBJECTIVE_UNTRACKED`]).
    pub objective: f64,
    /// Scored over several commands ([`evaluate_over`]): each command's own
    /// scores, in order, up to the first at which the variant does not walk
    /// (empty for one command).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub per_command: Vec<CommandScore>,
}

/// A variant's scores at one of several commands ([`evaluate_over`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CommandScore {
    pub command: [f64; 3],
    pub feasible: bool,
    pub walks: bool,
    pub fell_at: Option<f64>,
    pub reached: [f64; 3],
    pub cost_of_transport: Option<f64>,
    pub push_margin: Option<f64>,
    pub objective: f64,
}

/// Scores `variant` at each of `commands` ([`evaluate_variant`] at each, in
/// order, stopping at the first it does not walk: it no longer walks the
/// whole range). A variant walks when it walks every command; its cost of
/// transport, mean power, CoP margin and objective are the means over the
/// commands, its push margins the least at each phase. One that fails has
/// the failing command's objective, its reasons, fall and error. With one
/// command, [`evaluate_variant`]'s result itself.
pub fn evaluate_over(
    robot: &Quadruped,
    joints: &[f64; 12],
    variant: &Variant,
    commands: &[[f64; 3]],
    seed: u64,
    settings: &EvaluationSettings,
) -> VariantResult {
    let Some((first, rest)) = commands.split_first() else {
        let mut r = evaluate_variant(robot, joints, variant, [0.0; 3], seed, settings);
        r.error = Some("no command to score the variant at".into());
        r.walks = false;
        return r;
    };
    let mut all = vec![evaluate_variant(
        robot, joints, variant, *first, seed, settings,
    )];
    if rest.is_empty() {
        return all.swap_remove(0);
    }
    for c in rest {
        if !all.last().is_some_and(|r| r.walks) {
            break;
        }
        all.push(evaluate_variant(robot, joints, variant, *c, seed, settings));
    }
    let mean = |f: &dyn Fn(&VariantResult) -> Option<f64>| {
        let v: Option<Vec<f64>> = all.iter().map(f).collect();
        v.map(|v| v.iter().sum::<f64>() / v.len() as f64)
    };
    let last = &all[all.len() - 1];
    let walks = all.len() == commands.len() && all.iter().all(|r| r.walks);
    let mut r = VariantResult {
        walks,
        feasible: all.iter().all(|r| r.feasible),
        simulated: all.iter().any(|r| r.simulated),
        reasons: last.reasons.clone(),
        fell_at: last.fell_at,
        error: last.error.clone(),
        reached: last.reached,
        cost_of_transport: mean(&|r| r.cost_of_transport),
        mean_power: mean(&|r| r.mean_power),
        cop_margin: mean(&|r| r.cop_margin),
        push_margin: None,
        push_margins: Vec::new(),
        objective: if walks {
            all.iter().map(|r| r.objective).sum::<f64>() / all.len() as f64
        } else {
            last.objective
        },
        per_command: Vec::new(),
        ..all[0].clone()
    };
    if walks {
        r.push_margins = (0..3)
            .map(|k| {
                all.iter()
                    .filter_map(|x| x.push_margins.get(k).copied())
                    .fold(f64::INFINITY, f64::min)
            })
            .filter(|m| m.is_finite())
            .collect();
        r.push_margin = all
            .iter()
            .map(|x| x.push_margin)
            .collect::<Option<Vec<f64>>>()
            .and_then(|v| v.into_iter().reduce(f64::min));
    }
    r.per_command = all
        .iter()
        .zip(commands)
        .map(|(x, c)| CommandScore {
            command: *c,
            feasible: x.feasible,
            walks: x.walks,
            fell_at: x.fell_at,
            reached: x.reached,
            cost_of_transport: x.cost_of_transport,
            push_margin: x.push_margin,
            objective: x.objective,
        })
        .collect();
    r
}

/// Simulates and scores `variant` for `robot` standing on `joints`, at
/// `command` (forward, lateral m/s, yaw rate rad/s). Deterministic: the same
/// arguments give the same result on any thread, process or machine of the
/// same build. The sensor noise is seeded with `seed`, the same for every
/// variant of a search, so that variants are compared on the same noise.
pub fn evaluate_variant(
    robot: &Quadruped,
    joints: &[f64; 12],
    variant: &Variant,
    command: [f64; 3],
    seed: u64,
    settings: &EvaluationSettings,
) -> VariantResult {
    let gait = &variant.gait;
    let mut r = VariantResult {
        id: variant.id,
        generation: variant.generation,
        gait: gait.clone(),
        feasible: false,
        reasons: Vec::new(),
        simulated: false,
        walks: false,
        fell_at: None,
        reached: [0.0; 3],
        error: None,
        cost_of_transport: None,
        mean_power: None,
        push_margin: None,
        push_margins: Vec::new(),
        cop_margin: None,
        objective: OBJECTIVE_INFEASIBLE,
        per_command: Vec::new(),
    };
    if let Err(e) = settings.validate() {
        r.error = Some(e);
        return r;
    }
    if command.iter().any(|x| !x.is_finite()) {
        r.error = Some(format!("the command is not finite: {command:?}"));
        return r;
    }
    let verdict = gait_verdict(
        robot,
        joints,
        gait,
        command,
        LocomotionSettings::TRACKS_BODY_PLAN,
    );
    (r.feasible, r.reasons) = verdict_in_brief(verdict);
    if settings.filter_by_verdict && !r.feasible {
        return r;
    }
    r.simulated = true;
    let mut sim = match noisy_loop(robot, joints, gait, seed, settings) {
        Ok(sim) => sim,
        Err(e) => {
            r.error = Some(e);
            r.objective = OBJECTIVE_FELL + 200.0;
            return r;
        }
    };
    let walk = walk_trial(&mut sim, robot, command, settings);
    r.fell_at = walk.fell_at;
    r.reached = walk.reached;
    r.error = walk.error.clone();
    r.cop_margin = walk.cop_margin;
    r.mean_power = walk.mean_power;
    r.cost_of_transport = walk.cost_of_transport;
    let untracked = untracked_axis(walk.reached, command, &settings.trial());
    r.walks =
        walk.error.is_none() && walk.fell_at.is_none() && walk.measured && untracked.is_none();
    r.objective = if r.walks {
        // A walk at zero speed has no cost of transport: its power, as if
        // it went at 1 m/s.
        r.cost_of_transport.unwrap_or_else(|| {
            walk.mean_power.unwrap_or(0.0) / (robot.model.total_mass() * GRAVITY)
        })
    } else if let Some(t) = walk.fell_at {
        let walked = (t - settings.stand_s).max(0.0) / settings.walk_s;
        OBJECTIVE_FELL + 100.0 * (1.0 - walked.clamp(0.0, 1.0))
    } else if walk.error.is_some() {
        OBJECTIVE_FELL + 100.0
    } else {
        let miss: f64 = (0..3).map(|i| (walk.reached[i] - command[i]).abs()).sum();
        OBJECTIVE_UNTRACKED + (10.0 * miss).min(99.0)
    };
    if r.walks && settings.margin_probes > 0 {
        r.push_margins = push_margins(&mut sim, robot, command, settings);
        r.push_margin = r.push_margins.iter().copied().reduce(f64::min);
    }
    r
}

/// The loop of `quadctl sim`, on the state estimate of noisy sensors where
/// the settings ask for noise.
fn noisy_loop(
    robot: &Quadruped,
    joints: &[f64; 12],
    gait: &Gait,
    seed: u64,
    settings: &EvaluationSettings,
) -> Result<ClosedLoop, String> {
    let plant = if settings.sensor_noise {
        PlantSettings {
            noise: NoiseSettings::real_robot(seed),
            ..PlantSettings::default()
        }
    } else {
        PlantSettings::default()
    };
    let mut sim = ClosedLoop::standing_with(
        robot,
        joints,
        gait.clone(),
        1.0 / settings.control_rate,
        plant,
        LocomotionSettings::for_robot(robot, joints),
    )?;
    if settings.sensor_noise {
        sim.use_estimator(Estimator::new(robot, EstimatorParams::default()))
            .map_err(|e| format!("the state estimator refused the start: {e}"))?;
    }
    Ok(sim)
}

struct WalkFindings {
    fell_at: Option<f64>,
    error: Option<String>,
    /// The measured window was reached.
    measured: bool,
    reached: [f64; 3],
    cost_of_transport: Option<f64>,
    mean_power: Option<f64>,
    cop_margin: Option<f64>,
}

/// The velocity in the heading frame (forward, lateral) and the world yaw
/// rate of a true plant state.
fn heading_velocity(q: &[f64], u: &[f64]) -> [f64; 3] {
    let (sy, cy) = heading_yaw(q).sin_cos();
    let (vx, vy) = (u[0], u[1]);
    [
        cy * vx + sy * vy,
        -sy * vx + cy * vy,
        world_yaw_rate(q, [u[3], u[4], u[5]]),
    ]
}

/// The signed distance of the measured centre of pressure inside the
/// support of the feet that carry weight, or `None` when they carry less
/// than a fifth of it (a flight, a touchdown).
fn cop_margin(sim: &ClosedLoop, weight: f64) -> Option<f64> {
    let forces = sim.plant.foot_forces();
    let centers = sim.plant.foot_centers();
    let total: f64 = forces.iter().map(|f| f.z.max(0.0)).sum();
    if total < 0.2 * weight {
        return None;
    }
    let mut cop = Vector2::zeros();
    let mut feet = [Vector2::zeros(); 4];
    let mut n = 0;
    for (f, c) in forces.iter().zip(&centers) {
        // A foot touching with under 1 % of the weight is not a support.
        if f.z > 0.01 * weight {
            cop += f.z * c.xy();
            feet[n] = c.xy();
            n += 1;
        }
    }
    cop /= total;
    let options = PolygonOptions {
        margin: 0.0,
        ..PolygonOptions::default()
    };
    let d = SupportPolygon::from_feet(&feet[..n], &options).signed_distance(&cop);
    d.is_finite().then_some(d)
}

/// Stands, walks with the trial's push, and measures the window; the loop
/// is left where the walk ended.
fn walk_trial(
    sim: &mut ClosedLoop,
    robot: &Quadruped,
    command: [f64; 3],
    s: &EvaluationSettings,
) -> WalkFindings {
    let mass = robot.model.total_mass();
    let weight = mass * GRAVITY;
    let velocity = VelocityCommand {
        v: Vector2::new(command[0], command[1]),
        omega_z: command[2],
    };
    let walk_from = s.stand_s;
    let end = walk_from + s.walk_s;
    let measure_from = end - s.measured_s;
    let mut f = WalkFindings {
        fell_at: None,
        error: None,
        measured: false,
        reached: [0.0; 3],
        cost_of_transport: None,
        mean_power: None,
        cop_margin: None,
    };
    let (mut walking, mut pushed) = (false, s.push_speed <= 0.0);
    let mut cmd = VelocityCommand::default();
    let (mut vel_sum, mut samples) = ([0.0; 3], 0usize);
    let (mut path, mut cop_sum, mut cop_n) = (0.0, 0.0, 0usize);
    let mut window_start: Option<(f64, f64)> = None;
    let mut last_time = None;
    while sim.plant.time() < end - 1e-9 {
        let now = sim.plant.time();
        if !walking && now >= walk_from - 1e-9 {
            let m = sim.measurement();
            sim.control.walk(&m);
            walking = true;
            cmd = velocity;
        }
        if walking && !pushed && now >= walk_from + s.push_at - 1e-9 {
            sim.push(
                lateral(sim, mass * s.push_speed / s.push_duration),
                s.push_duration,
            );
            pushed = true;
        }
        if let Err(e) = sim.run_one_tick(&cmd, |_, _| {}) {
            f.error = Some(e.to_string());
            break;
        }
        if sim.fallen() {
            f.fell_at = Some(sim.plant.time());
            break;
        }
        let t = sim.plant.time();
        if walking && t >= measure_from - 1e-9 {
            let state = sim.plant.state();
            let v = heading_velocity(&state.q, &state.u);
            if window_start.is_none() {
                window_start = Some((sim.joint_work, t));
            }
            if let Some(prev) = last_time {
                path += state.u[0].hypot(state.u[1]) * (t - prev);
            }
            last_time = Some(t);
            for (a, b) in vel_sum.iter_mut().zip(v) {
                *a += b;
            }
            samples += 1;
            if let Some(d) = cop_margin(sim, weight) {
                cop_sum += d;
                cop_n += 1;
            }
        }
    }
    if samples > 0 && f.error.is_none() && f.fell_at.is_none() {
        f.measured = true;
        f.reached = vel_sum.map(|x| x / samples as f64);
        if let Some((w0, t0)) = window_start {
            let (work, time) = (sim.joint_work - w0, sim.plant.time() - t0);
            if time > 0.0 {
                f.mean_power = Some(work / time);
            }
            // Under 5 cm of path the ratio is noise.
            if path > 0.05 {
                f.cost_of_transport = Some(work / (weight * path));
            }
        }
        f.cop_margin = (cop_n > 0).then(|| cop_sum / cop_n as f64);
    }
    f
}

/// A force of `magnitude` N along the base heading's left.
fn lateral(sim: &ClosedLoop, magnitude: f64) -> Vector3<f64> {
    let q = sim.plant.state().q;
    let (sy, cy) = heading_yaw(&q).sin_cos();
    Vector3::new(-sy, cy, 0.0) * magnitude
}

/// Walks on from where the trial ended, and at three phases of the next
/// cycle bisects the largest lateral impulse the robot survives (N s).
fn push_margins(
    sim: &mut ClosedLoop,
    robot: &Quadruped,
    command: [f64; 3],
    s: &EvaluationSettings,
) -> Vec<f64> {
    let mass = robot.model.total_mass();
    let cmd = VelocityCommand {
        v: Vector2::new(command[0], command[1]),
        omega_z: command[2],
    };
    let cycle = sim.control.gait.cycle;
    let start = sim.plant.time();
    let mut margins = Vec::with_capacity(3);
    for k in 0..3 {
        let at = start + cycle * k as f64 / 3.0;
        while sim.plant.time() < at - 1e-9 {
            if sim.run_one_tick(&cmd, |_, _| {}).is_err() || sim.fallen() {
                // The walk itself ended: no margin at this phase or after.
                margins.resize(3, 0.0);
                return margins;
            }
        }
        let survives = |dv: f64| {
            let mut probe = sim.clone();
            probe.push(
                lateral(&probe, mass * dv / s.push_duration),
                s.push_duration,
            );
            let until = probe.plant.time() + s.push_duration + s.probe_s;
            while probe.plant.time() < until - 1e-9 {
                if probe.run_one_tick(&cmd, |_, _| {}).is_err() || probe.fallen() {
                    return false;
                }
            }
            true
        };
        let (mut lo, mut hi) = (0.0, s.margin_max_speed);
        for _ in 0..s.margin_probes {
            let mid = 0.5 * (lo + hi);
            if survives(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        margins.push(lo * mass);
    }
    margins
}
