//! The live gait designer's model, platform independent (tested natively): the
//! closed loop (plant + locomotion controller) advanced under a per-frame
//! budget, the gait and command the page edits, and the planner's overlays as
//! world-space line geometry for the renderer.

#![allow(clippy::needless_range_loop)] // four legs indexing several per-leg arrays

use nalgebra::{Vector2, Vector3};
use quadcore::control::{ClosedLoop, CommandLimits, Mode};
use quadcore::gait::{Gait, GaitEditor, GaitPreset};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::model::Quadruped;
use quadcore::plan::motion::VelocityCommand;

/// Control period of the loop (400 Hz).
pub const CONTROL_PERIOD: f64 = 0.0025;
/// Simulated time standing before walking starts (s).
pub const STAND_BEFORE_WALK: f64 = 0.5;
/// The most simulated time one frame advances (s): the simulation keeps real
/// time down to 10 fps (a CPU rasterizer, a busy machine); past it the robot
/// slows down rather than jumping after a stall.
pub const MAX_SIM_PER_FRAME: f64 = 0.1;
/// The most wall time one frame spends simulating (ms); past it the frame
/// stops early and the real-time factor drops below the speed asked for.
pub const FRAME_COMPUTE_BUDGET_MS: f64 = 25.0;
/// A joint counts as at its torque limit from this fraction of the limit on.
pub const TORQUE_LIMIT_FRACTION: f64 = 0.98;
/// How long (simulated s) a joint is reported at its limit after it was last there.
pub const TORQUE_LIMIT_HOLD: f64 = 0.5;

/// Everything `state()` reports to the page.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct DesignerState {
    pub time: f64,
    pub base_position: [f64; 3],
    pub base_velocity: [f64; 3],
    pub yaw: f64,
    /// `stand_up`, `stand`, `walk`; `damping` once the robot fell (the drives
    /// only damp until a reset); `stopped` on an error.
    pub mode: String,
    pub contacts: [bool; 4],
    pub plan_slack: f64,
    pub plan_error: Option<String>,
    /// The loop stopped on an error (reset to go on).
    pub sim_error: Option<String>,
    /// The robot lies on the ground: base below `fall_height` (m) or tilted
    /// beyond `fall_tilt` (rad) (the rule `quadctl sim` reports by).
    pub fallen: bool,
    pub fall_height: f64,
    pub fall_tilt: f64,
    /// Something but a foot touches the ground: a knee, a shank, the base.
    pub body_on_ground: bool,
    pub paused: bool,
    pub speed: f64,
    /// Simulated seconds per wall second over the last frames.
    pub real_time_factor: f64,
    /// Wall time of the last control tick that re-planned, minus a plain tick (ms).
    pub plan_solve_ms: Option<f64>,
    /// Wall time of the last re-planning tick as a whole (planner + controller + physics, ms).
    pub plan_tick_ms: Option<f64>,
    /// Mean wall time of a control tick without re-planning (ms, with its physics steps).
    pub tick_ms: f64,
    pub command: [f64; 3],
    pub gait_name: String,
    pub cycle: f64,
    pub phase: f64,
    pub zmp_measured: Option<[f64; 2]>,
    pub zmp_planned: Option<[f64; 2]>,
    pub com_reference: [f64; 3],
    /// The plant's centre of mass (world).
    pub com_measured: [f64; 3],
    /// The active segment's nominal support polygon (x, y, counter-clockwise;
    /// two points for a line, one for a point, none in flight or without a plan).
    pub support_polygon: Vec<[f64; 2]>,
    /// Ground forces on the feet (world, N), from the plant.
    pub foot_forces: [[f64; 3]; 4],
    pub joint_torques: [f64; 12],
    pub torque_limits: [f64; 12],
    /// The joints (URDF names) at their torque limit within the last
    /// [`TORQUE_LIMIT_HOLD`] seconds: the legs cannot give more than this.
    pub torque_limited_joints: Vec<String>,
    /// Distance of the measured ZMP inside the active support polygon (m, negative outside).
    pub zmp_margin: Option<f64>,
    pub plans: u64,
}

/// What the gait panel shows of the gait being designed, after each edit.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct GaitView {
    pub name: String,
    pub cycle_s: f64,
    pub legs: LegsView,
    /// The preset the gait is, name and all (none: edited, renamed or loaded).
    pub preset: Option<&'static str>,
    pub can_undo: bool,
    pub can_redo: bool,
    /// Whether the call that answered this changed the gait (to keep it for
    /// the next visit).
    pub changed: bool,
}

/// Each leg's stance, named as in the gait file.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LegsView {
    #[serde(rename = "LF")]
    pub lf: PhasesView,
    #[serde(rename = "RF")]
    pub rf: PhasesView,
    #[serde(rename = "LH")]
    pub lh: PhasesView,
    #[serde(rename = "RH")]
    pub rh: PhasesView,
}

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PhasesView {
    pub touchdown: f64,
    pub liftoff: f64,
}

impl GaitView {
    pub fn of(editor: &GaitEditor, changed: bool) -> GaitView {
        let g = editor.gait();
        let p = |i: usize| PhasesView {
            touchdown: g.legs[i].touchdown,
            liftoff: g.legs[i].liftoff,
        };
        GaitView {
            name: g.name.clone(),
            cycle_s: g.cycle,
            legs: LegsView {
                lf: p(0),
                rf: p(1),
                lh: p(2),
                rh: p(3),
            },
            preset: editor.preset().map(GaitPreset::name),
            can_undo: editor.can_undo(),
            can_redo: editor.can_redo(),
            changed,
        }
    }
}

/// One coloured world-space segment of an overlay.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    pub a: [f32; 3],
    pub b: [f32; 3],
    pub color: [f32; 4],
    /// Width relative to a normal line (1.0).
    pub width: f32,
}

pub mod colors {
    pub const POLYGON: [f32; 4] = [0.35, 0.50, 0.85, 1.0];
    pub const POLYGON_ACTIVE: [f32; 4] = [0.05, 0.60, 0.25, 1.0];
    pub const COM_PATH: [f32; 4] = [0.75, 0.15, 0.70, 1.0];
    pub const ZMP_PLANNED: [f32; 4] = [0.85, 0.10, 0.10, 1.0];
    pub const ZMP_MEASURED: [f32; 4] = [0.95, 0.80, 0.05, 1.0];
    pub const FOOTHOLD: [f32; 4] = [0.10, 0.20, 0.45, 1.0];
    pub const SWING: [f32; 4] = [0.10, 0.65, 0.75, 1.0];
    pub const FORCE: [f32; 4] = [0.15, 0.15, 0.15, 1.0];
}

pub(crate) use quadcore::math::heading_yaw as yaw_of;

fn f3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

pub struct Designer {
    pub sim: ClosedLoop,
    /// The gait being designed and its undo history; the loop is given its gait.
    editor: GaitEditor,
    robot: Quadruped,
    joints: [f64; 12],
    pub command: VelocityCommand,
    paused: bool,
    speed: f64,
    walking: bool,
    plans: u64,
    plan_tick_ms: Option<f64>,
    tick_ms: f64,
    rtf: f64,
    /// Simulated time the wall clock is owed (s), carried between frames so
    /// that whole control ticks add up to real time (60 fps is 6.67 ticks).
    owed: f64,
    /// Per joint, the simulated time until which it counts as at its torque limit.
    torque_limited_until: [f64; 12],
    /// A joint was at its torque limit at the last control tick.
    at_torque_limit: bool,
    sim_error: Option<String>,
    /// Feet positions at the last `foot_positions` update (world).
    feet: [Vector3<f64>; 4],
    /// The plant's centre of mass at the same update.
    com: Vector3<f64>,
    /// Kinematics scratch for those updates.
    data: quadcore::model::Data,
}

impl Designer {
    /// A designer standing `robot` on flat ground, on `own_stance` (see
    /// [`Quadruped::standing_joints`]; `None`: the generic stance), with `gait`.
    pub fn new(
        robot: Quadruped,
        own_stance: Option<[f64; 12]>,
        gait: Gait,
    ) -> Result<Designer, String> {
        let editor = GaitEditor::new(gait.clone()).map_err(|e| e.to_string())?;
        let joints = robot.standing_joints(own_stance);
        let sim = ClosedLoop::standing(&robot, &joints, gait, CONTROL_PERIOD)?;
        let data = quadcore::model::Data::new(&robot.model);
        let mut d = Designer {
            sim,
            editor,
            robot,
            joints,
            command: VelocityCommand::default(),
            paused: false,
            speed: 1.0,
            walking: false,
            plans: 0,
            plan_tick_ms: None,
            tick_ms: 0.0,
            rtf: 0.0,
            owed: 0.0,
            torque_limited_until: [f64::NEG_INFINITY; 12],
            at_torque_limit: false,
            sim_error: None,
            feet: [Vector3::zeros(); 4],
            com: Vector3::zeros(),
            data,
        };
        d.update_feet();
        Ok(d)
    }

    /// The embedded default robot on its own stance.
    pub fn with_default_robot(gait: Gait) -> Result<Designer, String> {
        Self::new(default_robot(), Some(DEFAULT_STANDING_JOINTS), gait)
    }

    /// Replaces the robot, standing on `own_stance` (`None`: the generic
    /// stance), and restarts; on error nothing changes.
    pub fn set_robot(
        &mut self,
        robot: Quadruped,
        own_stance: Option<[f64; 12]>,
    ) -> Result<(), String> {
        let joints = robot.standing_joints(own_stance);
        let sim = ClosedLoop::standing(&robot, &joints, self.gait().clone(), CONTROL_PERIOD)?;
        self.data = quadcore::model::Data::new(&robot.model);
        self.robot = robot;
        self.joints = joints;
        self.install(sim);
        Ok(())
    }

    fn install(&mut self, sim: ClosedLoop) {
        self.sim = sim;
        self.walking = false;
        self.plan_tick_ms = None;
        self.sim_error = None;
        self.owed = 0.0;
        self.torque_limited_until = [f64::NEG_INFINITY; 12];
        self.at_torque_limit = false;
        self.update_feet();
    }

    /// Restarts the simulation from standing, keeping robot, gait and command.
    pub fn reset(&mut self) -> Result<(), String> {
        let sim = ClosedLoop::standing(
            &self.robot,
            &self.joints,
            self.gait().clone(),
            CONTROL_PERIOD,
        )?;
        self.install(sim);
        Ok(())
    }

    pub fn robot(&self) -> &Quadruped {
        &self.robot
    }

    pub fn joints(&self) -> &[f64; 12] {
        &self.joints
    }

    /// The gait being designed: the one asked for last (walking, the loop
    /// may still wait for its moment to take it: see `Locomotion::set_gait`).
    pub fn gait(&self) -> &Gait {
        self.editor.gait()
    }

    /// The gait being designed, with its history.
    pub fn editor(&self) -> &GaitEditor {
        &self.editor
    }

    /// Edits the gait by `f` (an edit, an undo, a gesture's start or end),
    /// then gives the loop the gait if it changed: standing at once, walking
    /// at the next moment the two gaits' contacts agree, within a cycle.
    pub fn edit<T>(&mut self, f: impl FnOnce(&mut GaitEditor) -> T) -> T {
        let out = f(&mut self.editor);
        if self.sim.control.requested_gait() != self.editor.gait() {
            let m = self.sim.measurement();
            self.sim.control.set_gait(self.editor.gait().clone(), &m);
        }
        out
    }

    /// Uses `gait` from now on, one change of the history; an invalid gait
    /// is refused with its message and the current one stays.
    pub fn set_gait(&mut self, gait: Gait) -> Result<(), String> {
        self.edit(|e| e.set(gait))
            .map(|_| ())
            .map_err(|e| e.to_string())
    }

    pub fn set_gait_json(&mut self, text: &str) -> Result<(), String> {
        let gait = Gait::from_json(text).map_err(|e| e.to_string())?;
        self.set_gait(gait)
    }

    /// Opens `gait`: used from now on, with a history of its own (a gait
    /// that the page starts with is no change to undo).
    pub fn open_gait(&mut self, gait: Gait) -> Result<(), String> {
        self.edit(|e| e.open(gait)).map_err(|e| e.to_string())
    }

    pub fn set_preset(&mut self, name: &str) -> Result<(), String> {
        let p = GaitPreset::from_name(name).map_err(|e| e.to_string())?;
        self.set_gait(Gait::preset(p))
    }

    /// Held to the loop's limits; a non-finite axis is zero.
    pub fn set_command(&mut self, vx: f64, vy: f64, wz: f64) {
        let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
        self.command = self
            .sim
            .control
            .settings
            .command_limits
            .clamp(&VelocityCommand {
                v: Vector2::new(finite(vx), finite(vy)),
                omega_z: finite(wz),
            });
    }

    /// The command limits the page's sliders and keys end at.
    pub fn command_limits(&self) -> CommandLimits {
        self.sim.control.settings.command_limits
    }

    pub fn pause(&mut self) {
        self.paused = true;
    }

    pub fn resume(&mut self) {
        self.paused = false;
    }

    pub fn paused(&self) -> bool {
        self.paused
    }

    /// Slow motion: the factor of simulated to wall time asked for (0.05..1).
    pub fn set_speed(&mut self, factor: f64) {
        if factor.is_finite() {
            self.speed = factor.clamp(0.05, 1.0);
        }
    }

    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// A push on the base (world frame, N) for `duration` s.
    pub fn push(&mut self, fx: f64, fy: f64, duration: f64) {
        if fx.is_finite() && fy.is_finite() && duration.is_finite() {
            self.sim
                .push(Vector3::new(fx, fy, 0.0), duration.clamp(0.0, 1.0));
        }
    }

    pub fn time(&self) -> f64 {
        self.sim.plant.time()
    }

    /// Whether a joint was at its torque limit at the last control tick (the
    /// rule by which the status names the joints at their limit).
    pub fn at_torque_limit(&self) -> bool {
        self.at_torque_limit
    }

    /// One control tick, and the physics steps up to the next one (2 or 3 of
    /// the plant's 1 ms steps for the 2.5 ms period). `now_ms` is a wall clock
    /// in milliseconds, for the timings reported.
    pub fn tick(&mut self, now_ms: &dyn Fn() -> f64) -> bool {
        if self.sim_error.is_some() {
            return false;
        }
        if !self.walking && self.time() >= STAND_BEFORE_WALK - 1e-9 {
            let m = self.sim.measurement();
            self.sim.control.walk(&m);
            self.walking = true;
        }
        let mut replanned = false;
        let t0 = now_ms();
        let limited = &mut self.torque_limited_until;
        let mut at_limit = false;
        let r = self.sim.run_one_tick(&self.command, |l, log| {
            replanned |= l.control.last.replanned;
            let limits = l.plant.effort_limits();
            for (j, until) in limited.iter_mut().enumerate() {
                if log.joint_torques[j].abs() >= TORQUE_LIMIT_FRACTION * limits[j] {
                    *until = log.time + TORQUE_LIMIT_HOLD;
                    at_limit = true;
                }
            }
        });
        self.at_torque_limit = at_limit;
        let dt_ms = (now_ms() - t0).max(0.0);
        if let Err(e) = r {
            self.sim_error = Some(e.to_string());
            return false;
        }
        // What the bridge does when the robot falls: stop commanding, and the
        // robot's drives damp with the safe state's gain (the landing rule,
        // docs/PROTOCOL.md 5.5). The page shows the same outcome as the robot.
        if self.sim.commanding() && self.sim.fallen() {
            let kd = self.robot.safe_damping();
            self.sim.stop_commanding(kd);
        }
        if replanned {
            self.plans += 1;
            self.plan_tick_ms = Some(dt_ms);
        } else {
            self.tick_ms = if self.tick_ms == 0.0 {
                dt_ms
            } else {
                0.95 * self.tick_ms + 0.05 * dt_ms
            };
        }
        true
    }

    /// Simulated seconds `dt` forward without a wall-clock budget (tests, tools).
    pub fn run_for(&mut self, dt: f64, now_ms: &dyn Fn() -> f64) {
        let until = self.time() + dt.clamp(0.0, 60.0);
        while self.time() < until - 1e-9 && self.tick(now_ms) {}
        self.update_feet();
    }

    /// Advances by a frame of `wall_dt` seconds: `wall_dt x speed` of simulated
    /// time in whole control ticks, the remainder carried to the next frame; at
    /// most [`MAX_SIM_PER_FRAME`] and at most [`FRAME_COMPUTE_BUDGET_MS`] of
    /// computing, and what those cut off is dropped (the robot slows down
    /// rather than racing to catch up). Returns the simulated time advanced.
    pub fn advance(&mut self, wall_dt: f64, now_ms: &dyn Fn() -> f64) -> f64 {
        let wall_dt = if wall_dt.is_finite() {
            wall_dt.clamp(0.0, 1.0)
        } else {
            0.0
        };
        if self.paused || self.sim_error.is_some() || wall_dt <= 0.0 {
            self.owed = 0.0;
            self.rtf = if self.paused || self.sim_error.is_some() {
                0.0
            } else {
                self.rtf
            };
            return 0.0;
        }
        self.owed = (self.owed + wall_dt * self.speed).min(MAX_SIM_PER_FRAME);
        let start = self.time();
        let t0 = now_ms();
        while self.owed >= 0.5 * CONTROL_PERIOD {
            let before = self.time();
            let ok = self.tick(now_ms);
            self.owed -= self.time() - before;
            if !ok || now_ms() - t0 > FRAME_COMPUTE_BUDGET_MS {
                self.owed = self.owed.min(0.0);
                break;
            }
        }
        self.update_feet();
        let done = self.time() - start;
        let inst = done / wall_dt;
        self.rtf = if self.rtf == 0.0 {
            inst
        } else {
            0.9 * self.rtf + 0.1 * inst
        };
        done
    }

    fn update_feet(&mut self) {
        use quadcore::model::{center_of_mass, forward_kinematics, quadruped::foot_pose};
        let s = self.sim.plant.state();
        forward_kinematics(&self.robot.model, &mut self.data, &s.q);
        for (k, leg) in self.robot.legs.iter().enumerate() {
            self.feet[k] = foot_pose(&self.data, leg).trans;
        }
        self.com = center_of_mass(&self.robot.model, &mut self.data, &s.q);
    }

    /// World positions of the feet (foot sphere centres) at the last frame.
    pub fn feet(&self) -> &[Vector3<f64>; 4] {
        &self.feet
    }

    /// Measured ZMP: the centre of pressure of the plant's foot forces.
    pub fn measured_zmp(&self) -> Option<Vector2<f64>> {
        let f = self.sim.plant.foot_forces();
        let fz: f64 = f.iter().map(|f| f.z.max(0.0)).sum();
        if fz < 1.0 {
            return None;
        }
        let mut p = Vector2::zeros();
        for k in 0..4 {
            p += f[k].z.max(0.0) * self.feet[k].xy();
        }
        Some(p / fz)
    }

    /// Time since the current plan's start, when there is one.
    fn plan_time(&self) -> Option<f64> {
        self.sim
            .control
            .timed_plan()
            .map(|(_, t0)| self.time() - t0)
    }

    pub fn state(&self) -> DesignerState {
        let s = self.sim.plant.state();
        let c = &self.sim.control;
        let last = &c.last;
        let mode = if self.sim_error.is_some() {
            "stopped"
        } else if !self.sim.commanding() {
            "damping"
        } else {
            match c.mode() {
                Mode::StandUp => "stand_up",
                Mode::Stand => "stand",
                Mode::Walk => "walk",
            }
        };
        let zmp_measured = self.measured_zmp();
        let active = match (c.plan(), self.plan_time()) {
            (Some(p), Some(t)) => p.support.segment_at(t),
            _ => None,
        };
        let zmp_margin = match (active, zmp_measured) {
            (Some(seg), Some(z)) => {
                let d = seg.polygon.signed_distance(&z);
                d.is_finite().then_some(d)
            }
            _ => None,
        };
        let support_polygon = active
            .map(|seg| seg.polygon.vertices.iter().map(|v| [v.x, v.y]).collect())
            .unwrap_or_default();
        let f = self.sim.plant.foot_forces();
        DesignerState {
            time: s.time,
            base_position: [s.q[0], s.q[1], s.q[2]],
            base_velocity: [s.u[0], s.u[1], s.u[2]],
            yaw: yaw_of(&s.q),
            mode: mode.into(),
            contacts: last.contacts,
            plan_slack: last.plan_slack,
            plan_error: last.plan_error.clone(),
            sim_error: self.sim_error.clone(),
            fallen: self.sim.fallen(),
            fall_height: self.sim.fall_height(),
            fall_tilt: self.sim.fall_rule.max_tilt,
            body_on_ground: self.sim.plant.body_on_ground(),
            paused: self.paused,
            speed: self.speed,
            real_time_factor: self.rtf,
            plan_solve_ms: self.plan_tick_ms.map(|t| (t - self.tick_ms).max(0.0)),
            plan_tick_ms: self.plan_tick_ms,
            tick_ms: self.tick_ms,
            command: [self.command.v.x, self.command.v.y, self.command.omega_z],
            gait_name: c.gait.name.clone(),
            cycle: c.gait.cycle,
            phase: c.phase(s.time),
            zmp_measured: zmp_measured.map(|z| [z.x, z.y]),
            zmp_planned: last.zmp_reference.map(|z| [z.x, z.y]),
            com_reference: [
                last.com_reference.x,
                last.com_reference.y,
                last.com_reference.z,
            ],
            com_measured: [self.com.x, self.com.y, self.com.z],
            support_polygon,
            foot_forces: std::array::from_fn(|k| [f[k].x, f[k].y, f[k].z]),
            joint_torques: *self.sim.plant.applied_torques(),
            torque_limits: *self.sim.plant.effort_limits(),
            torque_limited_joints: self
                .robot
                .joint_names()
                .into_iter()
                .zip(&self.torque_limited_until)
                .filter(|(_, until)| self.time() < **until)
                .map(|(name, _)| name)
                .collect(),
            zmp_margin,
            plans: self.plans,
        }
    }

    /// The planner's overlays and the contact forces as coloured segments.
    pub fn overlay_segments(&self, out: &mut Vec<Segment>) {
        out.clear();
        let z_ground = 0.004f32;
        let seg = |out: &mut Vec<Segment>, a: [f32; 3], b: [f32; 3], color, width| {
            out.push(Segment { a, b, color, width });
        };
        let ground = |p: Vector2<f64>, z: f32| [p.x as f32, p.y as f32, z];
        if let (Some(plan), Some(t)) = (self.sim.control.plan(), self.plan_time()) {
            let horizon = plan.horizon();
            // Support polygons of the segments still ahead; the active one highlighted.
            for s in plan.support.segments() {
                if s.start + s.duration < t {
                    continue;
                }
                let active = s.start <= t && t < s.start + s.duration;
                let v = &s.polygon.vertices;
                if v.len() < 2 {
                    continue;
                }
                let (color, width, z) = if active {
                    (colors::POLYGON_ACTIVE, 2.2, z_ground + 0.002)
                } else {
                    (colors::POLYGON, 0.8, z_ground)
                };
                let n = if v.len() == 2 { 1 } else { v.len() };
                for k in 0..n {
                    seg(
                        out,
                        ground(v[k], z),
                        ground(v[(k + 1) % v.len()], z),
                        color,
                        width,
                    );
                }
            }
            // Planned CoM path over the rest of the horizon, and its ground shadow.
            let steps = 80;
            let dt = (horizon - t).max(0.0) / steps as f64;
            if dt > 0.0 {
                let mut prev = plan.com_position(t);
                let mut prev_zmp = plan.zmp(t);
                for i in 1..=steps {
                    let s = t + dt * i as f64;
                    let p = plan.com_position(s);
                    seg(out, f3(&prev), f3(&p), colors::COM_PATH, 1.4);
                    let mut sa = prev;
                    let mut sb = p;
                    sa.z = 0.0;
                    sb.z = 0.0;
                    seg(
                        out,
                        [sa.x as f32, sa.y as f32, z_ground],
                        [sb.x as f32, sb.y as f32, z_ground],
                        [0.85, 0.60, 0.85, 1.0],
                        0.7,
                    );
                    let z = plan.zmp(s);
                    if let (Some(a), Some(b)) = (prev_zmp, z) {
                        seg(
                            out,
                            ground(a, z_ground + 0.001),
                            ground(b, z_ground + 0.001),
                            colors::ZMP_PLANNED,
                            1.2,
                        );
                    }
                    prev = p;
                    prev_zmp = z;
                }
            }
            // Footholds: small squares.
            for leg in 0..4 {
                for p in &plan.footholds[leg] {
                    let c = [p.x as f32, p.y as f32, z_ground + 0.003];
                    let r = 0.018f32;
                    let corners = [
                        [c[0] - r, c[1] - r, c[2]],
                        [c[0] + r, c[1] - r, c[2]],
                        [c[0] + r, c[1] + r, c[2]],
                        [c[0] - r, c[1] + r, c[2]],
                    ];
                    for k in 0..4 {
                        seg(out, corners[k], corners[(k + 1) % 4], colors::FOOTHOLD, 1.3);
                    }
                }
            }
            // Swing paths still to fly.
            for sw in &plan.swings {
                let (t0, t1) = (sw.trajectory.liftoff_time(), sw.trajectory.touchdown_time());
                if t1 < t || t1 <= t0 {
                    continue;
                }
                let n = 16;
                let mut prev = sw.trajectory.eval(t0).p;
                for i in 1..=n {
                    let p = sw.trajectory.eval(t0 + (t1 - t0) * i as f64 / n as f64).p;
                    seg(out, f3(&prev), f3(&p), colors::SWING, 1.1);
                    prev = p;
                }
            }
        }
        // Planned ZMP now (a cross) and the measured one (a diamond).
        let cross = |out: &mut Vec<Segment>, c: Vector2<f64>, r: f32, color, diamond: bool| {
            let (x, y, z) = (c.x as f32, c.y as f32, z_ground + 0.004);
            if diamond {
                let p = [[x + r, y, z], [x, y + r, z], [x - r, y, z], [x, y - r, z]];
                for k in 0..4 {
                    out.push(Segment {
                        a: p[k],
                        b: p[(k + 1) % 4],
                        color,
                        width: 2.0,
                    });
                }
            } else {
                out.push(Segment {
                    a: [x - r, y - r, z],
                    b: [x + r, y + r, z],
                    color,
                    width: 2.0,
                });
                out.push(Segment {
                    a: [x - r, y + r, z],
                    b: [x + r, y - r, z],
                    color,
                    width: 2.0,
                });
            }
        };
        if let Some(z) = self.sim.control.last.zmp_reference {
            if self.sim.control.plan().is_some() {
                cross(out, z, 0.025, colors::ZMP_PLANNED, false);
            }
        }
        if let Some(z) = self.measured_zmp() {
            cross(out, z, 0.03, colors::ZMP_MEASURED, true);
        }
        // Contact forces from the plant: arrows of 1 mm per N from the foot.
        let forces = self.sim.plant.foot_forces();
        for k in 0..4 {
            let f = forces[k];
            if f.norm() < 2.0 {
                continue;
            }
            let mut a = self.feet[k];
            a.z -= self.robot.legs[k].foot_radius;
            let b = a + f * 0.001;
            seg(out, f3(&a), f3(&b), colors::FORCE, 1.6);
            // Arrow head: two short strokes back from the tip.
            let d = (b - a).normalize();
            let side = if d.z.abs() < 0.9 {
                d.cross(&Vector3::z()).normalize()
            } else {
                d.cross(&Vector3::x()).normalize()
            };
            let h = 0.025;
            for s in [1.0, -1.0] {
                let p = b - d * h + side * (s * 0.5 * h);
                seg(out, f3(&b), f3(&p), colors::FORCE, 1.6);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clock() -> impl Fn() -> f64 {
        let t0 = std::time::Instant::now();
        move || t0.elapsed().as_secs_f64() * 1e3
    }

    #[test]
    fn bad_gait_is_refused_and_the_gait_stays() {
        let mut d = Designer::with_default_robot(Gait::preset(GaitPreset::Trot)).unwrap();
        let before = d.gait().to_json();
        assert!(d.set_gait_json("{").is_err());
        let mut bad = Gait::preset(GaitPreset::Trot);
        bad.cycle = -1.0;
        let e = d.set_gait(bad).unwrap_err();
        assert!(e.contains("cycle"), "{e}");
        assert_eq!(d.gait().to_json(), before);
        d.set_preset("pace").unwrap();
        assert_eq!(d.gait().name, "pace");
        assert!(d.set_preset("moonwalk").is_err());
        assert_eq!(d.gait().name, "pace");
        // The gait file round trip is exact.
        let text = d.gait().to_json();
        d.set_gait_json(&text).unwrap();
        assert_eq!(d.gait().to_json(), text);
    }

    /// Every edit, undo and redo reaches the loop; a drag is one change.
    #[test]
    fn edits_and_their_undo_reach_the_loop() {
        use quadcore::gait::StanceEdge;
        let mut d = Designer::with_default_robot(Gait::preset(GaitPreset::Trot)).unwrap();
        let requested = |d: &Designer| d.sim.control.requested_gait().clone();
        d.edit(|e| e.begin_gesture());
        for k in 1..=5 {
            d.edit(|e| e.move_edge(0, StanceEdge::Liftoff, 0.5 + 0.02 * k as f64))
                .unwrap();
            assert_eq!(requested(&d), *d.gait(), "each move is walked at once");
        }
        assert!(d.edit(|e| e.end_gesture()));
        assert_eq!(d.gait().legs[0].liftoff, 0.6);
        let view = GaitView::of(d.editor(), true);
        assert_eq!(
            (view.preset, view.can_undo, view.can_redo),
            (None, true, false)
        );
        assert!(d.edit(|e| e.undo()));
        assert_eq!(requested(&d), Gait::preset(GaitPreset::Trot));
        assert_eq!(GaitView::of(d.editor(), true).preset, Some("trot"));
        assert!(d.edit(|e| e.redo()));
        assert_eq!(requested(&d).legs[0].liftoff, 0.6);
        // A gait opened has no history; a reset keeps the gait.
        d.open_gait(Gait::preset(GaitPreset::Bound)).unwrap();
        assert!(!d.editor().can_undo());
        d.reset().unwrap();
        assert_eq!(requested(&d).name, "bound");
    }

    /// The page reacts to a fall as the bridge does: it stops commanding and
    /// the drives damp; a reset commands again.
    #[test]
    fn a_fall_stops_commanding_until_a_reset() {
        let now = clock();
        let mut d = Designer::with_default_robot(Gait::preset(GaitPreset::Trot)).unwrap();
        d.run_for(1.0, &now);
        assert!(d.sim.commanding() && !d.state().fallen);
        d.push(0.0, 3000.0, 0.1);
        let mut first_damping = None;
        while d.time() < 3.0 {
            d.tick(&now);
            if first_damping.is_none() && d.state().mode == "damping" {
                first_damping = Some(d.time());
                assert!(d.state().fallen, "damping before the fall");
            }
        }
        let s = d.state();
        assert!(
            s.fallen && s.mode == "damping",
            "{} at {:?}",
            s.mode,
            s.base_position
        );
        assert!(first_damping.is_some_and(|t| t < 2.0), "{first_damping:?}");
        d.reset().unwrap();
        assert!(d.sim.commanding(), "a reset commands again");
        d.run_for(1.0, &now);
        let s = d.state();
        assert!(
            !s.fallen && s.mode != "damping",
            "{} at {:?}",
            s.mode,
            s.base_position
        );
    }

    #[test]
    fn walks_forward_with_overlays_and_budgeted_frames() {
        let now = clock();
        let mut d = Designer::with_default_robot(Gait::preset(GaitPreset::Trot)).unwrap();
        d.set_command(0.3, 0.0, 0.0);
        // A frame never simulates more than its cap.
        let done = d.advance(0.5, &now);
        assert!(done <= MAX_SIM_PER_FRAME + CONTROL_PERIOD, "{done}");
        d.run_for(3.0, &now);
        let s = d.state();
        assert_eq!(s.mode, "walk");
        assert!(s.sim_error.is_none(), "{:?}", s.sim_error);
        assert!(s.base_position[0] > 0.3, "x {}", s.base_position[0]);
        assert!(s.base_position[2] > 0.35);
        assert!(s.plans > 10);
        assert!(s.plan_tick_ms.is_some());
        let mut segs = Vec::new();
        d.overlay_segments(&mut segs);
        let has = |c: [f32; 4]| segs.iter().any(|s| s.color == c);
        assert!(has(colors::POLYGON_ACTIVE));
        assert!(has(colors::COM_PATH));
        assert!(has(colors::FOOTHOLD));
        assert!(has(colors::FORCE));
        assert!(segs
            .iter()
            .all(|s| s.a.iter().chain(&s.b).all(|x| x.is_finite())));
        // Paused: time stands still; reset: back to the start.
        d.pause();
        let t = d.time();
        assert_eq!(d.advance(0.016, &now), 0.0);
        assert_eq!(d.time(), t);
        d.reset().unwrap();
        assert!(d.time() < 1e-9);
        assert!(d.state().base_position[0].abs() < 1e-9);
    }

    #[test]
    fn frames_keep_real_time_down_to_ten_fps_within_the_compute_budget() {
        let mut d = Designer::with_default_robot(Gait::preset(GaitPreset::Trot)).unwrap();
        d.set_command(0.3, 0.0, 0.0);
        // A clock that stands still: the compute budget is never reached, so
        // only the per-frame cap limits a frame.
        let frozen = || 0.0;
        for wall in [1.0 / 60.0, 0.1] {
            let done = d.advance(wall, &frozen);
            assert!(
                (done - wall).abs() <= CONTROL_PERIOD,
                "{wall} s frame ran {done} s"
            );
        }
        // Whole ticks add up to real time: a second at 60 fps is a second.
        let t = d.time();
        for _ in 0..60 {
            d.advance(1.0 / 60.0, &frozen);
        }
        let ran = d.time() - t;
        assert!((ran - 1.0).abs() <= 0.5 * CONTROL_PERIOD + 1e-9, "{ran}");
        let after_stall = d.advance(0.8, &frozen);
        assert!(
            (after_stall - MAX_SIM_PER_FRAME).abs() <= CONTROL_PERIOD,
            "{after_stall}"
        );
        // A clock that jumps past the budget at every reading: the frame stops
        // after its first tick instead of taking the tab down with it.
        let t = std::cell::Cell::new(0.0);
        let racing = || {
            t.set(t.get() + 2.0 * FRAME_COMPUTE_BUDGET_MS);
            t.get()
        };
        let done = d.advance(0.1, &racing);
        assert!(done > 0.0 && done <= 2.0 * CONTROL_PERIOD, "{done}");
        assert!(d.state().sim_error.is_none());
    }

    /// What the page's end-to-end test asks of each preset, natively and in
    /// seconds: from a reset (the page's 0.5 s stand), at 0.3 m/s, the robot
    /// advances and stays up. (The bound fell here and in the page with the
    /// controller's height row weighed 2, while the closed-loop tests, which
    /// stand 1 s, passed.)
    #[test]
    fn every_preset_walks_from_a_reset() {
        let frozen = || 0.0;
        for preset in quadcore::gait::GaitPreset::ALL {
            let mut d = Designer::with_default_robot(Gait::preset(GaitPreset::Trot)).unwrap();
            d.set_preset(preset.name()).unwrap();
            d.reset().unwrap();
            d.set_command(0.3, 0.0, 0.0);
            d.run_for(1.0, &frozen);
            let x0 = d.state().base_position[0];
            let mut lowest = f64::INFINITY;
            for _ in 0..100 {
                d.run_for(0.02, &frozen);
                lowest = lowest.min(d.state().base_position[2]);
            }
            let s = d.state();
            let dx = s.base_position[0] - x0;
            let what = preset.name();
            assert!(s.sim_error.is_none(), "{what}: {:?}", s.sim_error);
            assert!(lowest > 0.35, "{what}: the base sank to {lowest:.3} m");
            assert!(dx > 0.15, "{what}: advanced {dx:.3} m in 2 s at 0.3 m/s");
        }
    }

    /// The page says which joints run at their torque limit: none standing;
    /// with the trot slowed to a 1.2 s cycle and pushed to 1.2 m/s, a stride
    /// beyond the legs' reach, where it falls 2.5 s into the walk, the
    /// first joints to saturate are named well before the fall (the loop's
    /// fall rule, `fallen`), and not every joint at once. (Against the base
    /// leaving a 0.5-0.6 m band instead: since the walk from standing the
    /// base first leaves it upward, launched by a saturated knee, 0.16 s
    /// after the first warning, which comes 0.47 s before the fall.)
    #[test]
    fn reports_the_joints_at_their_torque_limit_before_a_fall() {
        let frozen = || 0.0;
        let mut slow_cycle = Gait::preset(GaitPreset::Trot);
        slow_cycle.cycle = 1.2;
        let mut d = Designer::with_default_robot(slow_cycle).unwrap();
        d.run_for(1.0, &frozen);
        let standing = d.state().torque_limited_joints;
        assert!(standing.is_empty(), "standing: {standing:?}");
        d.set_command(1.2, 0.0, 0.0);
        let mut first: Option<(f64, Vec<String>)> = None;
        let mut fell_at = None;
        while d.time() < 8.0 && fell_at.is_none() {
            d.run_for(0.01, &frozen);
            let s = d.state();
            if first.is_none() && !s.torque_limited_joints.is_empty() {
                first = Some((s.time, s.torque_limited_joints));
            }
            if s.fallen {
                fell_at = Some(s.time);
            }
        }
        let (warned_at, joints) = first.expect("some joint reaches its torque limit");
        let fell_at = fell_at.expect("the 1.2 s trot falls at 1.2 m/s");
        println!("at the torque limit at {warned_at:.2} s: {joints:?}; fallen at {fell_at:.2} s");
        assert!(
            warned_at + 0.2 < fell_at,
            "warned at {warned_at}, fell at {fell_at}"
        );
        assert!(joints.len() < 12, "{joints:?}");
    }
}
