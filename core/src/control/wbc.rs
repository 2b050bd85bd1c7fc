//! Hierarchical whole-body controller (docs/ALGORITHMS.md section 6): decision
//! `[du; lambda]`, three priority levels, joint torques by [3-11].

use nalgebra::{Matrix3, SVector, Vector3};

use super::hierarchy::{HierarchyWorkspace, LevelBuffers};
use crate::model::config::base_rotation;
use crate::model::{
    center_of_mass, crba, nonlinear_effects, point_bias_acceleration, Data, FootKinematics,
    Quadruped,
};
use crate::plan::swing::SwingPoint;
use crate::qp::QpError;

/// PD gains of the motion tasks [3-8, 3-9].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WbcGains {
    pub kp_com: f64,
    pub kd_com: f64,
    pub kp_orientation: f64,
    pub kd_orientation: f64,
    pub kp_swing: f64,
    pub kd_swing: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WbcSettings {
    /// Friction coefficient of the pyramid [3-3..3-6]. The pyramid's corners reach
    /// `sqrt(2) mu`, so 0.55 keeps the whole pyramid inside a 0.8 friction cone.
    pub mu: f64,
    pub gains: WbcGains,
    /// Weight of `du` against `lambda` in the last level (makes the solution unique).
    pub du_weight: f64,
    /// Scale on the URDF torque limits [3-7].
    pub torque_limit_scale: f64,
    /// Weight of the vertical CoM row in level 2 against its other rows (CoM
    /// x, y, base orientation, swing feet: 1). Where the contacts cannot give
    /// every level-2 task (the gallop's single feet asked for a yaw moment),
    /// equal weights took the shortfall from the height as much as from the
    /// turn, and each re-plan started from the lower CoM: the turning gallop
    /// sank to the ground in seconds. From 1.5 it turns at 0.5 rad/s at its
    /// height; at 1.75 the bound started after a 0.5 s stand (the page's)
    /// sagged to 0.46 m, at 2 it fell, at 10 (nearly a priority of its own)
    /// the gallop bounced and fell.
    pub com_height_weight: f64,
    /// Joint position limits in level 1: a joint whose position, run on at its
    /// velocity for `joint_limit_lookahead` seconds, comes within
    /// `joint_limit_margin` (rad) of a URDF limit gets the row
    /// `q + u T + du T^2 / 2 <= limit` (T the lookahead). Without them the
    /// plant's limit stops took the swing legs (the 1.0 m/s trot's hind knee
    /// ran against its stop through the swing), with forces the controller
    /// knew nothing of, and the impacts rolled the base over. 0 turns them off.
    pub joint_limit_margin: f64,
    pub joint_limit_lookahead: f64,
    /// Which level each motion task's rows go in (docs/ALGORITHMS.md 6.2).
    pub priorities: TaskPriorities,
    /// The CoM task's feedback (its PD on the position and velocity errors)
    /// asks for at most this horizontal acceleration (m/s^2, the norm across
    /// the ground): what the feet's friction can give the whole body is
    /// `mu g`, 5.4 m/s^2, and the plan's own motion takes its share of it.
    /// Unbounded, the PD answered a 25 N s sideways push (0.5 m/s) with
    /// 10 m/s^2; level 1's torque limits gave what they could of it, a knee
    /// at its limit at the next touchdown, and the legs launched the base
    /// (the body-plan loop fell at one push time of 16; bounded at 4, at
    /// none, tilting at most 0.07 rad). NaN or not positive: no bound.
    pub com_feedback_limit: f64,
}

/// The level of each motion task: 2, below physics and limits (level 1),
/// or 3, where the contact forces and `du` are regularized and a task only
/// takes what the levels above leave free. Level 1 holds what must hold
/// (the dynamics, the contacts, the friction pyramids, the limits) and is
/// not a choice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TaskPriorities {
    pub com: u8,
    pub orientation: u8,
    pub swing: u8,
}

impl Default for TaskPriorities {
    /// Every motion task in level 2: the base and the swing feet traded by
    /// their weights ([`WbcSettings::com_height_weight`]), none above another.
    fn default() -> Self {
        Self {
            com: 2,
            orientation: 2,
            swing: 2,
        }
    }
}

impl TaskPriorities {
    /// The level's index (0-based) of a priority, or an error for one that is not 2 or 3.
    fn level(p: u8, task: &str) -> Result<usize, WbcError> {
        match p {
            2 | 3 => Ok(usize::from(p) - 1),
            _ => Err(WbcError::InvalidSettings(format!(
                "the {task} task's priority is {p}; it must be 2 or 3"
            ))),
        }
    }

    /// Per task (CoM, orientation, swing) its level index.
    fn levels(&self) -> Result<[usize; 3], WbcError> {
        Ok([
            Self::level(self.com, "CoM")?,
            Self::level(self.orientation, "orientation")?,
            Self::level(self.swing, "swing")?,
        ])
    }
}

impl Default for WbcSettings {
    fn default() -> Self {
        Self {
            mu: crate::plan::verdict::CONTACT_FRICTION,
            gains: WbcGains {
                kp_com: 100.0,
                kd_com: 20.0,
                kp_orientation: 150.0,
                kd_orientation: 25.0,
                kp_swing: 800.0,
                kd_swing: 60.0,
            },
            du_weight: 1e-3,
            torque_limit_scale: 1.0,
            com_height_weight: 1.5,
            joint_limit_margin: 0.2,
            joint_limit_lookahead: 0.05,
            priorities: TaskPriorities::default(),
            com_feedback_limit: 4.0,
        }
    }
}

/// What the controller tracks this tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionReference {
    pub com_position: Vector3<f64>,
    pub com_velocity: Vector3<f64>,
    pub com_acceleration: Vector3<f64>,
    /// Desired base orientation (base to world).
    pub base_orientation: Matrix3<f64>,
    /// Desired base angular velocity and acceleration in the world frame.
    pub base_angular_velocity: Vector3<f64>,
    pub base_angular_acceleration: Vector3<f64>,
    /// Desired foot motion (used for the feet not in contact).
    pub feet: [SwingPoint; 4],
    /// Feet in contact this tick.
    pub contacts: [bool; 4],
}

/// Number of velocity coordinates of a [`Quadruped`]: 6 base + 12 joints.
pub const NV: usize = 18;
/// Priority levels of the controller.
pub const LEVELS: usize = 3;

/// One tick's result (plain data, no heap).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WbcOutput {
    pub tau: [f64; 12],
    pub du: SVector<f64, NV>,
    /// Contact forces in the world frame (zero for feet not in contact).
    pub forces: [Vector3<f64>; 4],
    /// `max(|lambda_x|, |lambda_y|) / (mu lambda_n)` per contact foot: 1 is the
    /// edge of the friction pyramid the controller enforces.
    pub friction_use: [f64; 4],
    /// Inequality slack needed per level (0 when the limits could all be met).
    pub slacks: [f64; LEVELS],
    /// Null-space dimension left after each level.
    pub null_dims: [usize; LEVELS],
    /// Levels solved: [`LEVELS`], or fewer when a lower level was numerically
    /// infeasible and left out (the entries past it are 0).
    pub levels_solved: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub enum WbcError {
    InvalidState(String),
    InvalidSettings(String),
    Solver(QpError),
}

impl std::fmt::Display for WbcError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WbcError::InvalidState(m) => write!(f, "whole-body controller: invalid state: {m}"),
            WbcError::InvalidSettings(m) => {
                write!(f, "whole-body controller: invalid settings: {m}")
            }
            WbcError::Solver(e) => write!(f, "whole-body controller: {e}"),
        }
    }
}

impl std::error::Error for WbcError {}

/// The controller with its scratch buffers (sized once in [`Self::new`]: a tick
/// allocates nothing).
#[derive(Clone, Debug)]
pub struct WholeBodyController {
    pub settings: WbcSettings,
    data: Data,
    feet: FootKinematics,
    levels: [LevelBuffers; LEVELS],
    hierarchy: HierarchyWorkspace,
    last_contacts: [bool; 4],
    /// The joint-limit rows of the last tick: bit 2j upper, 2j+1 lower of joint j.
    last_limit_rows: u32,
}

/// Rotation vector of `r` (log map of SO(3)).
pub fn rotation_log(r: &Matrix3<f64>) -> Vector3<f64> {
    let rot = nalgebra::Rotation3::from_matrix_unchecked(*r);
    rot.scaled_axis()
}

impl WholeBodyController {
    pub fn new(robot: &Quadruped, settings: WbcSettings) -> Self {
        let n = NV + 12;
        // Inequalities: friction pyramids, torque limits, joint position limits.
        let (eq1, in1, task2) = (6 + 12, 16 + 2 * (NV - 6) + (NV - 6), 6 + 12);
        // Room for every motion task in either level (TaskPriorities).
        Self {
            settings,
            data: Data::new(&robot.model),
            feet: FootKinematics::new(&robot.model),
            levels: [
                LevelBuffers::with_capacity(n, eq1, 0, in1),
                LevelBuffers::with_capacity(n, 0, task2, 0),
                LevelBuffers::with_capacity(n, 0, n + task2, 0),
            ],
            hierarchy: HierarchyWorkspace::new(n, eq1, n + task2, in1),
            last_contacts: [false; 4],
            last_limit_rows: 0,
        }
    }

    /// Which joint-limit rows this tick has (see `WbcSettings::joint_limit_margin`).
    fn limit_rows(&self, model: &crate::model::Model, q: &[f64], u: &[f64]) -> u32 {
        let (margin, t) = (
            self.settings.joint_limit_margin,
            self.settings.joint_limit_lookahead,
        );
        if !(margin > 0.0 && t > 0.0) {
            return 0;
        }
        let mut rows = 0;
        for jn in 0..(NV - 6) {
            let l = &model.bodies[jn + 1].limits;
            if !(l.lower.is_finite() && l.upper.is_finite() && l.upper > l.lower) {
                continue;
            }
            let ahead = q[7 + jn] + u[6 + jn] * t;
            if l.upper - ahead < margin {
                rows |= 1 << (2 * jn);
            }
            if ahead - l.lower < margin {
                rows |= 1 << (2 * jn + 1);
            }
        }
        rows
    }

    /// Joint torques that track `reference` at the measured state `(q, u)`.
    pub fn compute(
        &mut self,
        robot: &Quadruped,
        q: &[f64],
        u: &[f64],
        reference: &MotionReference,
    ) -> Result<WbcOutput, WbcError> {
        let model = &robot.model;
        crate::model::config::check_state(model, q, Some(u))
            .map_err(|e| WbcError::InvalidState(e.to_string()))?;
        let nv = model.nv();
        if nv != NV {
            return Err(WbcError::InvalidState(format!(
                "the controller needs {NV} velocities, the model has {nv}"
            )));
        }
        let nj = nv - 6;
        let mut contacts = [0usize; 4];
        let mut swing = [0usize; 4];
        let (mut nc, mut ns) = (0, 0);
        for k in 0..4 {
            if reference.contacts[k] {
                contacts[nc] = k;
                nc += 1;
            } else {
                swing[ns] = k;
                ns += 1;
            }
        }
        let contacts = &contacts[..nc];
        let swing = &swing[..ns];
        let limit_rows = self.limit_rows(model, q, u);
        if reference.contacts != self.last_contacts || limit_rows != self.last_limit_rows {
            // Other feet or other limit rows: the last working sets say nothing.
            self.hierarchy.forget_warm_start();
            self.last_contacts = reference.contacts;
            self.last_limit_rows = limit_rows;
        }
        let nl = limit_rows.count_ones() as usize;
        let n = nv + 3 * nc;
        crba(model, &mut self.data, q);
        nonlinear_effects(model, &mut self.data, q, u);
        let com = center_of_mass(model, &mut self.data, q);
        // Also leaves the body twists and bias accelerations of (q, u) in `data`.
        self.feet.update(robot, &mut self.data, q, u);
        let data = &self.data;
        let m = &data.mass_matrix;
        let h = data.nle.as_slice();
        let jcom = &data.com_jacobian;
        let feet = &self.feet;
        // CoM bias: mass-weighted velocity-product accelerations of the body centres of mass.
        let mut com_bias = Vector3::zeros();
        for (i, b) in model.bodies.iter().enumerate() {
            com_bias += point_bias_acceleration(data, i, &b.inertia.com()) * b.inertia.m;
        }
        com_bias /= model.total_mass();
        let mut com_vel = Vector3::zeros();
        for (c, uc) in u.iter().enumerate() {
            com_vel += jcom.fixed_view::<3, 1>(0, c) * *uc;
        }
        let rot = base_rotation(q);
        let omega_b = Vector3::new(u[3], u[4], u[5]);
        let t = TickTerms {
            nv,
            n,
            m,
            h,
            jcom,
            com,
            com_vel,
            com_bias,
            rot,
            omega_b,
            feet,
            contacts,
            swing,
        };
        // Level 1: what must hold; the motion tasks in the levels their
        // priorities name, each level's rows in the order CoM, orientation,
        // swing; the last level ends with the regularization.
        let [com_level, orientation_level, swing_level] = self.settings.priorities.levels()?;
        let sizes = [
            (com_level, 3),
            (orientation_level, 3),
            (swing_level, 3 * ns),
        ];
        let rows =
            |level: usize| -> usize { sizes.iter().filter(|s| s.0 == level).map(|s| s.1).sum() };
        let offset = |task: usize| -> usize {
            sizes[..task]
                .iter()
                .filter(|s| s.0 == sizes[task].0)
                .map(|s| s.1)
                .sum()
        };
        let last = LEVELS - 1;
        let g = self.settings.gains;
        self.levels[0].reset(n, 6 + 3 * nc, 0, 4 * nc + 2 * nj + nl);
        add_dynamics(
            &mut self.levels[0],
            &t,
            model,
            &self.settings,
            q,
            u,
            limit_rows,
        );
        self.levels[1].reset(n, 0, rows(1), 0);
        self.levels[last].reset(n, 0, rows(last) + n, 0);
        let com_weights = (
            self.settings.com_height_weight,
            self.settings.com_feedback_limit,
        );
        add_com_task(
            &mut self.levels[com_level],
            offset(0),
            &t,
            reference,
            &g,
            com_weights,
        );
        add_orientation_task(
            &mut self.levels[orientation_level],
            offset(1),
            &t,
            reference,
            &g,
        );
        add_swing_tasks(
            &mut self.levels[swing_level],
            offset(2),
            &t,
            reference,
            &g,
            u,
        );
        add_regularization(
            &mut self.levels[last],
            rows(last),
            &t,
            self.settings.du_weight,
        );
        let mu = self.settings.mu;

        self.hierarchy
            .solve(&self.levels, n, 1e-9)
            .map_err(WbcError::Solver)?;
        let x = self.hierarchy.x();
        let du = SVector::<f64, NV>::from_column_slice(&x[..NV]);
        let mut forces = [Vector3::zeros(); 4];
        let mut friction_use = [0.0; 4];
        for (c, &leg) in contacts.iter().enumerate() {
            let f = Vector3::new(x[nv + 3 * c], x[nv + 3 * c + 1], x[nv + 3 * c + 2]);
            forces[leg] = f;
            friction_use[leg] = if f.z > 1e-9 {
                f.x.abs().max(f.y.abs()) / (mu * f.z)
            } else {
                0.0
            };
        }
        // Joint torques [3-11]: tau = M_j du - J_s,j^T lambda + h_j.
        let mut tau = [0.0; 12];
        for (jn, t) in tau.iter_mut().enumerate().take(nj.min(12)) {
            let row = 6 + jn;
            // M symmetric: row `row` of M is its column.
            let mut v = m.column(row).dot(&du) + h[row];
            for (c, &leg) in contacts.iter().enumerate() {
                for k in 0..3 {
                    v -= feet.jacobian[leg][(k, row)] * x[nv + 3 * c + k];
                }
            }
            *t = v;
        }
        let mut slacks = [0.0; LEVELS];
        let mut null_dims = [0; LEVELS];
        let solved = self.hierarchy.null_dims().len().min(LEVELS);
        slacks[..solved].copy_from_slice(&self.hierarchy.slacks()[..solved]);
        null_dims[..solved].copy_from_slice(&self.hierarchy.null_dims()[..solved]);
        Ok(WbcOutput {
            tau,
            du,
            forces,
            friction_use,
            slacks,
            null_dims,
            levels_solved: solved,
        })
    }
}

/// The model's terms at one tick's state, which every task is built from.
struct TickTerms<'a> {
    nv: usize,
    /// Variables: `du` (nv) and the contact forces (3 per contact foot).
    n: usize,
    m: &'a nalgebra::DMatrix<f64>,
    h: &'a [f64],
    jcom: &'a nalgebra::DMatrix<f64>,
    com: Vector3<f64>,
    com_vel: Vector3<f64>,
    com_bias: Vector3<f64>,
    rot: Matrix3<f64>,
    omega_b: Vector3<f64>,
    feet: &'a FootKinematics,
    contacts: &'a [usize],
    swing: &'a [usize],
}

/// Level 1: the floating-base equations of motion [3-1], no contact motion
/// [3-2], friction pyramids [3-3..3-6], torque limits [3-7], and
/// (docs/ALGORITHMS.md 6.3) the position limits of the joints near one.
/// Row-major rows of length n; `l` reset to its sizes.
fn add_dynamics(
    l1: &mut LevelBuffers,
    t: &TickTerms<'_>,
    model: &crate::model::Model,
    settings: &WbcSettings,
    q: &[f64],
    u: &[f64],
    limit_rows: u32,
) {
    let (n, nv, m, h, feet, contacts) = (t.n, t.nv, t.m, t.h, t.feet, t.contacts);
    let (nc, nj) = (contacts.len(), nv - 6);
    for r in 0..6 {
        let row = &mut l1.a_eq[r * n..(r + 1) * n];
        // M is symmetric: row r is column r.
        row[..nv].copy_from_slice(m.column(r).as_slice());
        for (c, &leg) in contacts.iter().enumerate() {
            let j = &feet.jacobian[leg];
            // -J_fb^T lambda
            for k in 0..3 {
                row[nv + 3 * c + k] = -j[(k, r)];
            }
        }
        l1.b_eq[r] = -h[r];
    }
    for (c, &leg) in contacts.iter().enumerate() {
        let j = &feet.jacobian[leg];
        for k in 0..3 {
            let r = 6 + 3 * c + k;
            let row = &mut l1.a_eq[r * n..(r + 1) * n];
            for (col, v) in row[..nv].iter_mut().enumerate() {
                *v = j[(k, col)];
            }
            l1.b_eq[r] = -feet.bias[leg][k];
        }
    }
    let mu = settings.mu;
    for c in 0..nc {
        let o = nv + 3 * c;
        let rows = [(0usize, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)];
        for (i, (axis, sign)) in rows.iter().enumerate() {
            // sign * lambda_t - mu lambda_n <= 0
            let row = &mut l1.d[(4 * c + i) * n..(4 * c + i + 1) * n];
            row[o + axis] = *sign;
            row[o + 2] = -mu;
        }
    }
    for jn in 0..nj {
        let row = 6 + jn;
        let limit = model.bodies[jn + 1].limits.effort * settings.torque_limit_scale;
        let limit = if limit.is_finite() && limit > 0.0 {
            limit
        } else {
            1e6
        };
        let r0 = 4 * nc + 2 * jn;
        let (upper, lower) = l1.d[r0 * n..(r0 + 2) * n].split_at_mut(n);
        for (col, mv) in m.column(row).iter().enumerate() {
            upper[col] = *mv;
            lower[col] = -*mv;
        }
        for (c, &leg) in contacts.iter().enumerate() {
            for k in 0..3 {
                let v = -feet.jacobian[leg][(k, row)];
                upper[nv + 3 * c + k] = v;
                lower[nv + 3 * c + k] = -v;
            }
        }
        l1.f[r0] = limit - h[row];
        l1.f[r0 + 1] = limit + h[row];
    }
    // Joint position limits: +-du_j <= 2 (room left after u T) / T^2.
    let lookahead = settings.joint_limit_lookahead;
    let mut r = 4 * nc + 2 * nj;
    for jn in 0..nj {
        for side in 0..2 {
            if limit_rows & (1 << (2 * jn + side)) == 0 {
                continue;
            }
            let l = &model.bodies[jn + 1].limits;
            let (qj, uj) = (q[7 + jn], u[6 + jn]);
            let (sign, room) = if side == 0 {
                (1.0, l.upper - qj - uj * lookahead)
            } else {
                (-1.0, qj + uj * lookahead - l.lower)
            };
            l1.d[r * n + 6 + jn] = sign;
            l1.f[r] = 2.0 * room / (lookahead * lookahead);
            r += 1;
        }
    }
}

/// The CoM task [3-8] in rows `r0..r0 + 3`: the CoM's acceleration the
/// reference's plus its PD, the PD's horizontal part at most
/// `feedback_limit` (m/s^2), the vertical row weighed `height_weight`.
fn add_com_task(
    l2: &mut LevelBuffers,
    r0: usize,
    t: &TickTerms<'_>,
    reference: &MotionReference,
    g: &WbcGains,
    (height_weight, feedback_limit): (f64, f64),
) {
    let n = t.n;
    for k in 0..3 {
        let row = &mut l2.a_task[(r0 + k) * n..(r0 + k + 1) * n];
        for (col, v) in row[..t.nv].iter_mut().enumerate() {
            *v = t.jcom[(k, col)];
        }
    }
    let mut feedback = (reference.com_velocity - t.com_vel) * g.kd_com
        + (reference.com_position - t.com) * g.kp_com;
    let across = feedback.xy().norm();
    if feedback_limit > 0.0 && across > feedback_limit {
        let k = feedback_limit / across;
        feedback.x *= k;
        feedback.y *= k;
    }
    let com_acc = reference.com_acceleration + feedback - t.com_bias;
    l2.b_task[r0..r0 + 3].copy_from_slice(com_acc.as_slice());
    for v in &mut l2.a_task[(r0 + 2) * n..(r0 + 3) * n] {
        *v *= height_weight;
    }
    l2.b_task[r0 + 2] *= height_weight;
}

/// The base orientation task [3-9] in rows `r0..r0 + 3`: the base's angular
/// acceleration (base frame) the reference's plus its PD on the rotation error.
fn add_orientation_task(
    l2: &mut LevelBuffers,
    r0: usize,
    t: &TickTerms<'_>,
    reference: &MotionReference,
    g: &WbcGains,
) {
    let n = t.n;
    for k in 0..3 {
        l2.a_task[(r0 + k) * n + 3 + k] = 1.0;
    }
    let rt = t.rot.transpose();
    let err = rotation_log(&(rt * reference.base_orientation));
    let omega_d_b = rt * reference.base_angular_velocity;
    let ang_acc = rt * reference.base_angular_acceleration
        + err * g.kp_orientation
        + (omega_d_b - t.omega_b) * g.kd_orientation;
    l2.b_task[r0..r0 + 3].copy_from_slice(ang_acc.as_slice());
}

/// One swing foot's task per swing leg, from row `r0` on, three rows each:
/// the foot's acceleration its reference's plus its PD.
fn add_swing_tasks(
    l2: &mut LevelBuffers,
    r0: usize,
    t: &TickTerms<'_>,
    reference: &MotionReference,
    g: &WbcGains,
    u: &[f64],
) {
    let (n, feet) = (t.n, t.feet);
    for (s, &leg) in t.swing.iter().enumerate() {
        let j = &feet.jacobian[leg];
        let mut vel = Vector3::zeros();
        for k in 0..3 {
            let r = r0 + 3 * s + k;
            let row = &mut l2.a_task[r * n..(r + 1) * n];
            let mut acc = 0.0;
            for (col, v) in row[..t.nv].iter_mut().enumerate() {
                *v = j[(k, col)];
                acc += *v * u[col];
            }
            vel[k] = acc;
        }
        let d = &reference.feet[leg];
        let acc = d.a + (d.v - vel) * g.kd_swing + (d.p - feet.position[leg]) * g.kp_swing
            - feet.bias[leg];
        l2.b_task[r0 + 3 * s..r0 + 3 + 3 * s].copy_from_slice(acc.as_slice());
    }
}

/// The last level: contact-force minimization [3-10], a little `du` for
/// uniqueness (weight `du_weight` against the forces').
fn add_regularization(l3: &mut LevelBuffers, r0: usize, t: &TickTerms<'_>, du_weight: f64) {
    let w = du_weight.sqrt();
    for i in 0..t.n {
        l3.a_task[(r0 + i) * t.n + i] = if i < t.nv { w } else { 1.0 };
    }
}
