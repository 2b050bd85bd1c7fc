//! CoM motion optimization (docs/ALGORITHMS.md section 3): one quintic spline per
//! support segment, ballistic arcs through flight phases, ZMP constraints on
//! the support polygons, solved by SQP over convex QPs.
//!
//! Variables, costs and constraints are stated separately ([`problem`]); the
//! SQP loop ([`sqp`]) owns the solver plumbing through [`crate::qp`].

pub mod hermite;
pub mod problem;
pub mod spline;
pub mod sqp;
pub mod switch;
pub mod zmp;

use nalgebra::{Vector2, Vector3};

pub use spline::ComSpline;
pub use sqp::{plan_com, plan_com_warm};
pub use switch::switch_time;

/// One support segment of the horizon.
#[derive(Clone, Debug, PartialEq)]
pub struct ComSegment {
    pub duration: f64,
    /// Inward half-planes `normal . x + offset >= 0` of the support polygon in
    /// the ground plane [2-15]; empty for a flight phase.
    pub edges: Vec<(Vector2<f64>, f64)>,
    /// The CoM acceleration may jump at the junction to the next segment (line
    /// or point supports, polygons that do not overlap: docs/ALGORITHMS.md 2.4, 3.3).
    pub acceleration_may_jump: bool,
}

impl ComSegment {
    pub fn is_flight(&self) -> bool {
        self.edges.is_empty()
    }
}

/// CoM position, velocity and acceleration in the inertial frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ComState {
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    pub a: Vector3<f64>,
}

/// What the path regularizer `pi(t)` is built from [2-2].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathReference {
    /// Initial x, y of the path: the average of the footprint centres over the horizon.
    pub start: Vector2<f64>,
    /// Torso yaw at the start (rad).
    pub yaw: f64,
    /// Commanded planar velocity in the torso's yaw frame (m/s).
    pub v_ref: Vector2<f64>,
    /// Commanded yaw rate (rad/s).
    pub omega_z: f64,
    /// CoM height above the ground the path keeps (m).
    pub height: f64,
}

/// Which QP solver the SQP uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QpBackend {
    /// An active-set method warm-started from the previous QP: for the CoM
    /// SQP the dense Goldfarb-Idnani solver ([`crate::qp::active_set`]), for
    /// the body plan the sparse primal-dual one
    /// ([`crate::qp::sparse_active_set`]); each falls back to clarabel
    /// should it fail numerically or not settle.
    ActiveSet,
    /// clarabel's interior-point method only.
    Clarabel,
}

/// Weights and tolerances; the defaults follow the ANYmal figures (docs/ALGORITHMS.md 3.8).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ComOptions {
    /// ZMP and path samples per spline, plus its end point (at least).
    pub samples_per_segment: usize,
    /// Longest time between two samples of a spline (s): long segments get more.
    pub max_sample_spacing: f64,
    pub w_acceleration: f64,
    /// Weight of the vertical acceleration cost (the horizontal axes use `w_acceleration`).
    pub w_acceleration_vertical: f64,
    pub w_path_position: f64,
    pub w_path_velocity: f64,
    /// Linear and quadratic costs of the ZMP softening `xi_ineq`, per metre the
    /// polygon grows (ANYmal's 3 / 8 are in another scaling; these keep a 1 cm
    /// softening as dear as a visible change of the motion).
    pub lambda_lin: f64,
    pub lambda_quad: f64,
    /// Linear and quadratic costs of the height band slack `eps_z`, per metre [2-5].
    pub lambda_height_lin: f64,
    pub lambda_height_quad: f64,
    /// Hard bound on the height band `eps_z` (m); infinite leaves it to the cost alone.
    pub max_height_deviation: f64,
    /// Share of the horizon whose ZMP samples are softened (at least two samples).
    pub soft_fraction: f64,
    pub max_iterations: usize,
    /// SQP stops when no sample moves by more than this (m).
    pub step_tolerance: f64,
    /// After each QP the ZMP is checked on a grid eight times finer than the
    /// samples; where it leaves its polygon by more than `dense_tolerance` (m)
    /// the time becomes a new constraint sample, at most `max_refinements` rounds.
    pub dense_tolerance: f64,
    pub max_refinements: usize,
    /// Gravity magnitude (m/s^2).
    pub gravity: f64,
    pub backend: QpBackend,
}

impl Default for ComOptions {
    fn default() -> Self {
        Self {
            samples_per_segment: 6,
            max_sample_spacing: 0.04,
            w_acceleration: 4.0,
            w_acceleration_vertical: 4.0,
            w_path_position: 50.0,
            w_path_velocity: 100.0,
            lambda_lin: 300.0,
            lambda_quad: 3e4,
            lambda_height_lin: 300.0,
            lambda_height_quad: 3e4,
            max_height_deviation: f64::INFINITY,
            soft_fraction: 0.04,
            max_iterations: 8,
            step_tolerance: 1e-4,
            dense_tolerance: 1e-3,
            max_refinements: 3,
            gravity: 9.81,
            backend: QpBackend::ActiveSet,
        }
    }
}

/// The optimized CoM motion over the horizon.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ComPlan {
    pub splines: Vec<ComSpline>,
    pub gravity: f64,
    pub iterations: usize,
    /// Largest ZMP softening used at the samples, as a distance outside the
    /// polygon (m; where the normal force is below a tenth of the weight the
    /// distance is measured as if it were a tenth, see [`zmp::outside_distance`]).
    pub zmp_slack: f64,
    /// Height band slack `eps_z` (m).
    pub height_slack: f64,
    /// Every sample had to be softened (the strict problem was infeasible).
    pub fully_softened: bool,
    pub n_variables: usize,
    pub n_equalities: usize,
    pub n_inequalities: usize,
    /// The inequality rows active at the optimum, by time: the start of the
    /// next re-plan's working set (not part of the plan's JSON).
    #[serde(skip)]
    pub active_rows: Vec<problem::RowTag>,
}

impl ComPlan {
    pub fn duration(&self) -> f64 {
        self.splines
            .last()
            .map(|s| s.start + s.duration)
            .unwrap_or(0.0)
    }

    /// Segment index and local time at horizon time `t` (clamped to the horizon).
    pub fn locate(&self, t: f64) -> (usize, f64) {
        let n = self.splines.len();
        for (k, s) in self.splines.iter().enumerate() {
            if t < s.start + s.duration || k + 1 == n {
                return (k, (t - s.start).clamp(0.0, s.duration));
            }
        }
        (0, 0.0)
    }

    pub fn position(&self, t: f64) -> Vector3<f64> {
        let (k, tl) = self.locate(t);
        self.splines[k].position(tl)
    }

    pub fn velocity(&self, t: f64) -> Vector3<f64> {
        let (k, tl) = self.locate(t);
        self.splines[k].velocity(tl)
    }

    pub fn acceleration(&self, t: f64) -> Vector3<f64> {
        let (k, tl) = self.locate(t);
        self.splines[k].acceleration(tl)
    }

    /// Position, velocity and acceleration at horizon time `t`.
    pub fn state(&self, t: f64) -> ComState {
        ComState {
            p: self.position(t),
            v: self.velocity(t),
            a: self.acceleration(t),
        }
    }

    /// The ZMP [2-12] at horizon time `t`; `None` in flight (no contact force).
    pub fn zmp(&self, t: f64) -> Option<Vector2<f64>> {
        let (k, tl) = self.locate(t);
        if self.splines[k].ballistic {
            return None;
        }
        let s = &self.splines[k];
        zmp::zmp(&s.position(tl), &s.acceleration(tl), self.gravity)
    }
}

/// Why a CoM plan could not be made.
#[derive(Clone, Debug, PartialEq)]
pub enum ComPlanError {
    /// Durations, state or weights that make no sense (NaN, non-positive durations).
    InvalidInput(String),
    /// The QP failed even with every ZMP sample softened.
    Solver(String),
}

error_display!(ComPlanError {
    ComPlanError::InvalidInput(m) => "invalid CoM planning input: {m}";
    ComPlanError::Solver(m) => "the CoM motion could not be optimized: {m}";
});
