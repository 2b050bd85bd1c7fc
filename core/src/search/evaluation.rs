//! The evaluation of one variant as a resumable computation
//! ([`VariantEvaluation`]): the verdict, the walk tick by tick, the push
//! probes tick by tick, for each command in turn. [`evaluate_variant`] and
//! [`evaluate_over`] run it to its end at once; the page's Web Worker runs it
//! a slice at a time, pausing between slices so that the live view keeps
//! its frame rate (docs/ALGORITHMS.md 11.3).

use nalgebra::{Vector2, Vector3};

use super::evaluate::{
    CommandScore, EvaluationSettings, Variant, VariantResult, OBJECTIVE_FELL, OBJECTIVE_INFEASIBLE,
    OBJECTIVE_UNTRACKED,
};
use crate::assess::trial::world_yaw_rate;
use crate::assess::{gait_verdict, untracked_axis, verdict_in_brief};
use crate::control::{ClosedLoop, LocomotionSettings};
use crate::estimate::{Estimator, EstimatorParams};
use crate::gait::{Gait, PolygonOptions, SupportPolygon};
use crate::math::heading_yaw;
use crate::model::Quadruped;
use crate::plan::motion::VelocityCommand;
use crate::sim::{NoiseSettings, PlantSettings};

const GRAVITY: f64 = 9.81;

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
    VariantEvaluation::new(robot, joints, variant, &[command], seed, settings).finish()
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
    VariantEvaluation::new(robot, joints, variant, commands, seed, settings).finish()
}

/// One variant's evaluation under way. [`Self::advance`] runs it for a
/// number of control ticks at most and says when it is done; the result is
/// the same however it is sliced.
pub struct VariantEvaluation {
    robot: Quadruped,
    joints: [f64; 12],
    variant: Variant,
    commands: Vec<[f64; 3]>,
    seed: u64,
    settings: EvaluationSettings,
    /// The results of the commands done.
    done: Vec<VariantResult>,
    /// The command under way (an index into `commands`) and its result so far.
    result: VariantResult,
    stage: Stage,
}

enum Stage {
    /// The verdict on the command under way is next.
    Verdict,
    Walk(Box<Walk>),
    Margins(Box<Margins>),
    /// Every command is done (or the walk stopped at one).
    Finished(Box<VariantResult>),
}

impl VariantEvaluation {
    pub fn new(
        robot: &Quadruped,
        joints: &[f64; 12],
        variant: &Variant,
        commands: &[[f64; 3]],
        seed: u64,
        settings: &EvaluationSettings,
    ) -> Self {
        let mut e = Self {
            robot: robot.clone(),
            joints: *joints,
            variant: variant.clone(),
            commands: commands.to_vec(),
            seed,
            settings: *settings,
            done: Vec::new(),
            result: blank(variant),
            stage: Stage::Verdict,
        };
        let refused = if let Err(m) = settings.validate() {
            Some(m)
        } else if commands.is_empty() {
            Some("no command to score the variant at".to_string())
        } else {
            commands
                .iter()
                .find(|c| c.iter().any(|x| !x.is_finite()))
                .map(|c| format!("the command is not finite: {c:?}"))
        };
        if let Some(m) = refused {
            let mut r = blank(variant);
            r.error = Some(m);
            e.stage = Stage::Finished(Box::new(r));
        }
        e
    }

    /// Runs at most `max_ticks` control ticks (the verdict, a step of its
    /// own, counts as none); the result once the evaluation is done.
    pub fn advance(&mut self, max_ticks: usize) -> Option<VariantResult> {
        let mut ticks = 0;
        loop {
            if let Stage::Finished(r) = &self.stage {
                return Some((**r).clone());
            }
            if ticks >= max_ticks {
                return None;
            }
            let stage = std::mem::replace(&mut self.stage, Stage::Verdict);
            self.stage = match stage {
                Stage::Verdict => self.verdict(),
                Stage::Walk(mut w) => {
                    ticks += 1;
                    match w.tick() {
                        None => Stage::Walk(w),
                        Some(findings) => self.walked(w, findings),
                    }
                }
                Stage::Margins(mut m) => {
                    ticks += 1;
                    match m.tick(&self.settings) {
                        None => Stage::Margins(m),
                        Some(margins) => {
                            self.result.push_margin = margins.iter().copied().reduce(f64::min);
                            self.result.push_margins = margins;
                            self.command_done()
                        }
                    }
                }
                finished @ Stage::Finished(_) => finished,
            };
        }
    }

    /// Runs to the end.
    pub fn finish(mut self) -> VariantResult {
        loop {
            if let Some(r) = self.advance(usize::MAX) {
                return r;
            }
        }
    }

    fn command(&self) -> [f64; 3] {
        self.commands[self.done.len()]
    }

    fn verdict(&mut self) -> Stage {
        let command = self.command();
        let verdict = gait_verdict(
            &self.robot,
            &self.joints,
            &self.variant.gait,
            command,
            LocomotionSettings::TRACKS_BODY_PLAN,
        );
        let r = &mut self.result;
        (r.feasible, r.reasons) = verdict_in_brief(verdict);
        if self.settings.filter_by_verdict && !r.feasible {
            return self.command_done();
        }
        r.simulated = true;
        match noisy_loop(
            &self.robot,
            &self.joints,
            &self.variant.gait,
            self.seed,
            &self.settings,
        ) {
            Ok(sim) => Stage::Walk(Box::new(Walk::new(
                sim,
                &self.robot,
                command,
                &self.settings,
            ))),
            Err(e) => {
                r.error = Some(e);
                r.objective = OBJECTIVE_FELL + 200.0;
                self.command_done()
            }
        }
    }

    /// Scores the walk that ended; the push margins next where it walked.
    fn walked(&mut self, w: Box<Walk>, f: WalkFindings) -> Stage {
        let command = self.command();
        let s = &self.settings;
        let r = &mut self.result;
        r.fell_at = f.fell_at;
        r.reached = f.reached;
        r.error = f.error.clone();
        r.cop_margin = f.cop_margin;
        r.mean_power = f.mean_power;
        r.cost_of_transport = f.cost_of_transport;
        let untracked = untracked_axis(f.reached, command, &s.trial());
        r.walks = f.error.is_none() && f.fell_at.is_none() && f.measured && untracked.is_none();
        r.objective = if r.walks {
            // A walk at zero speed has no cost of transport: its power, as if
            // it went at 1 m/s.
            r.cost_of_transport
                .unwrap_or_else(|| f.mean_power.unwrap_or(0.0) / w.weight)
        } else if let Some(t) = f.fell_at {
            let walked = (t - s.stand_s).max(0.0) / s.walk_s;
            OBJECTIVE_FELL + 100.0 * (1.0 - walked.clamp(0.0, 1.0))
        } else if f.error.is_some() {
            OBJECTIVE_FELL + 100.0
        } else {
            let miss: f64 = (0..3).map(|i| (f.reached[i] - command[i]).abs()).sum();
            OBJECTIVE_UNTRACKED + (10.0 * miss).min(99.0)
        };
        if r.walks && s.margin_probes > 0 {
            Stage::Margins(Box::new(Margins::new(w.sim, w.cmd, w.mass)))
        } else {
            self.command_done()
        }
    }

    /// The command under way is scored: the next one, or the end.
    fn command_done(&mut self) -> Stage {
        let r = std::mem::replace(&mut self.result, blank(&self.variant));
        let walks = r.walks;
        self.done.push(r);
        if walks && self.done.len() < self.commands.len() {
            return Stage::Verdict;
        }
        Stage::Finished(Box::new(combine(
            std::mem::take(&mut self.done),
            &self.commands,
        )))
    }
}

/// A result with nothing found yet: infeasible until the verdict says.
fn blank(variant: &Variant) -> VariantResult {
    VariantResult {
        id: variant.id,
        generation: variant.generation,
        gait: variant.gait.clone(),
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
    }
}

/// The results of the commands tried, one result ([`evaluate_over`]).
fn combine(mut all: Vec<VariantResult>, commands: &[[f64; 3]]) -> VariantResult {
    if commands.len() == 1 {
        return all.swap_remove(0);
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

/// A force of `magnitude` N along the base heading's left.
fn lateral(sim: &ClosedLoop, magnitude: f64) -> Vector3<f64> {
    let q = sim.plant.state().q;
    let (sy, cy) = heading_yaw(&q).sin_cos();
    Vector3::new(-sy, cy, 0.0) * magnitude
}

/// The walk: standing, then the command with the trial's push, measured
/// over its last seconds.
struct Walk {
    sim: ClosedLoop,
    mass: f64,
    weight: f64,
    velocity: VelocityCommand,
    /// Zero while standing, then the command.
    cmd: VelocityCommand,
    walk_from: f64,
    end: f64,
    measure_from: f64,
    push_at: f64,
    push_speed: f64,
    push_duration: f64,
    walking: bool,
    pushed: bool,
    vel_sum: [f64; 3],
    samples: usize,
    path: f64,
    cop_sum: f64,
    cop_n: usize,
    /// The joints' work and the time when the measured window began.
    window_start: Option<(f64, f64)>,
    last_time: Option<f64>,
}

impl Walk {
    fn new(sim: ClosedLoop, robot: &Quadruped, command: [f64; 3], s: &EvaluationSettings) -> Self {
        let mass = robot.model.total_mass();
        let walk_from = s.stand_s;
        let end = walk_from + s.walk_s;
        Self {
            sim,
            mass,
            weight: mass * GRAVITY,
            velocity: VelocityCommand {
                v: Vector2::new(command[0], command[1]),
                omega_z: command[2],
            },
            cmd: VelocityCommand::default(),
            walk_from,
            end,
            measure_from: end - s.measured_s,
            push_at: walk_from + s.push_at,
            push_speed: s.push_speed,
            push_duration: s.push_duration,
            walking: false,
            pushed: s.push_speed <= 0.0,
            vel_sum: [0.0; 3],
            samples: 0,
            path: 0.0,
            cop_sum: 0.0,
            cop_n: 0,
            window_start: None,
            last_time: None,
        }
    }

    /// One control tick; the findings once the walk has ended (its time,
    /// a fall or a loop error).
    fn tick(&mut self) -> Option<WalkFindings> {
        let sim = &mut self.sim;
        if sim.plant.time() >= self.end - 1e-9 {
            return Some(self.findings(None, None));
        }
        let now = sim.plant.time();
        if !self.walking && now >= self.walk_from - 1e-9 {
            let m = sim.measurement();
            sim.control.walk(&m);
            self.walking = true;
            self.cmd = self.velocity;
        }
        if self.walking && !self.pushed && now >= self.push_at - 1e-9 {
            let force = lateral(sim, self.mass * self.push_speed / self.push_duration);
            sim.push(force, self.push_duration);
            self.pushed = true;
        }
        if let Err(e) = sim.run_one_tick(&self.cmd, |_, _| {}) {
            return Some(self.findings(None, Some(e.to_string())));
        }
        if sim.fallen() {
            let t = sim.plant.time();
            return Some(self.findings(Some(t), None));
        }
        let t = sim.plant.time();
        if self.walking && t >= self.measure_from - 1e-9 {
            let state = sim.plant.state();
            let v = heading_velocity(&state.q, &state.u);
            if self.window_start.is_none() {
                self.window_start = Some((sim.joint_work, t));
            }
            if let Some(prev) = self.last_time {
                self.path += state.u[0].hypot(state.u[1]) * (t - prev);
            }
            self.last_time = Some(t);
            for (a, b) in self.vel_sum.iter_mut().zip(v) {
                *a += b;
            }
            self.samples += 1;
            if let Some(d) = cop_margin(sim, self.weight) {
                self.cop_sum += d;
                self.cop_n += 1;
            }
        }
        None
    }

    fn findings(&self, fell_at: Option<f64>, error: Option<String>) -> WalkFindings {
        let mut f = WalkFindings {
            fell_at,
            error,
            measured: false,
            reached: [0.0; 3],
            cost_of_transport: None,
            mean_power: None,
            cop_margin: None,
        };
        if self.samples == 0 || f.error.is_some() || f.fell_at.is_some() {
            return f;
        }
        f.measured = true;
        f.reached = self.vel_sum.map(|x| x / self.samples as f64);
        if let Some((w0, t0)) = self.window_start {
            let (work, time) = (self.sim.joint_work - w0, self.sim.plant.time() - t0);
            if time > 0.0 {
                f.mean_power = Some(work / time);
            }
            // Under 5 cm of path the ratio is noise.
            if self.path > 0.05 {
                f.cost_of_transport = Some(work / (self.weight * self.path));
            }
        }
        f.cop_margin = (self.cop_n > 0).then(|| self.cop_sum / self.cop_n as f64);
        f
    }
}

/// The push margins: walking on from where the trial ended, at three
/// phases of the next cycle, the largest lateral impulse the robot
/// survives, bisected on copies of the walking loop.
struct Margins {
    sim: ClosedLoop,
    cmd: VelocityCommand,
    mass: f64,
    start: f64,
    /// The phase under way (0, 1, 2: 0, T/3, 2T/3 after `start`).
    phase: usize,
    /// The bisection's bracket and its step at this phase.
    lo: f64,
    hi: Option<f64>,
    step: usize,
    /// A probe under way: the pushed copy, until when it must stand, its push.
    probe: Option<(Box<ClosedLoop>, f64, f64)>,
    margins: Vec<f64>,
}

impl Margins {
    fn new(sim: ClosedLoop, cmd: VelocityCommand, mass: f64) -> Self {
        let start = sim.plant.time();
        Self {
            sim,
            cmd,
            mass,
            start,
            phase: 0,
            lo: 0.0,
            hi: None,
            step: 0,
            probe: None,
            margins: Vec::with_capacity(3),
        }
    }

    /// One control tick (of the walk or of a probe); the margins (N s) once
    /// the three phases are done.
    fn tick(&mut self, s: &EvaluationSettings) -> Option<Vec<f64>> {
        let hi = *self.hi.get_or_insert(s.margin_max_speed);
        if let Some((probe, until, dv)) = self.probe.as_mut() {
            let up = probe.run_one_tick(&self.cmd, |_, _| {}).is_ok() && !probe.fallen();
            if up && probe.plant.time() < *until - 1e-9 {
                return None;
            }
            let dv = *dv;
            self.probe = None;
            if up {
                self.lo = dv;
            } else {
                self.hi = Some(dv);
            }
            self.step += 1;
            if self.step < s.margin_probes {
                return None;
            }
            self.margins.push(self.lo * self.mass);
            (self.phase, self.lo, self.hi, self.step) = (self.phase + 1, 0.0, None, 0);
            return (self.phase == 3).then(|| self.margins.clone());
        }
        let cycle = self.sim.control.gait.cycle;
        let at = self.start + cycle * self.phase as f64 / 3.0;
        if self.sim.plant.time() < at - 1e-9 {
            if self.sim.run_one_tick(&self.cmd, |_, _| {}).is_err() || self.sim.fallen() {
                // The walk itself ended: no margin at this phase or after.
                self.margins.resize(3, 0.0);
                return Some(self.margins.clone());
            }
            return None;
        }
        let dv = 0.5 * (self.lo + hi);
        let mut probe = Box::new(self.sim.clone());
        let force = lateral(&probe, self.mass * dv / s.push_duration);
        probe.push(force, s.push_duration);
        let until = probe.plant.time() + s.push_duration + s.probe_s;
        self.probe = Some((probe, until, dv));
        None
    }
}
