//! The force plan as one sparse QP (docs/ALGORITHMS.md 10.3): its variables,
//! its costs and its constraints, each a piece of its own; the solver is
//! called in one place ([`solve`]).

use nalgebra::{Matrix3, SVector, Vector3};

use super::dynamics::transition;
use super::model::{SrbModel, SrbState, STATE};
use crate::qp::sparse_active_set::{solve_sparse_warm, tight_rows, SparseActiveSetSettings};
use crate::qp::{solve_sparse, QpError, QpSettings, SparseQp};

/// One step of the horizon: the forces are held over it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SrbStep {
    pub duration: f64,
    pub stance: [bool; 4],
    /// Contact points of the stance feet (world, m).
    pub feet: [Vector3<f64>; 4],
    /// The state wanted at the step's end.
    pub reference: SrbState,
    /// The lever arms are taken about this CoM position (the reference at the step's middle).
    pub linearised_at: Vector3<f64>,
    /// The step starts with a touchdown after a flight: the state at its
    /// start is a landing, held to the landing band.
    pub lands: bool,
    /// Per leg, `diag(1 / limit) J^T` at the step's stance (world frame):
    /// the leg's Jacobian where the foot is on its foothold and the base at
    /// the reference (see [`super::model::SrbModel::torque_per_force`]).
    pub torque_per_force: [Matrix3<f64>; 4],
}

/// Weights of the tracking cost, per second of horizon, in the state's own
/// units (rad, m, rad/s, m/s); forces are weighed relative to the weight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SrbWeights {
    pub theta: [f64; 3],
    pub position: [f64; 3],
    pub omega: [f64; 3],
    pub velocity: [f64; 3],
    /// On `(f / (m g))^2` per foot and axis.
    pub force: f64,
    /// On `((f_0 - f_prev) / (m g))^2` per foot and axis: the first step's
    /// forces against those of the plan being tracked ([`add_continuity`]).
    pub force_continuity: f64,
    /// On `((f_k - f_{k-1}) / (m g))^2` per foot and axis, between the steps
    /// of one stance: the forces, and with them the body's accelerations,
    /// change smoothly, so a measured start's noise is not answered with jumps.
    pub force_rate: f64,
    /// The last state's weight, relative to one second of the running cost.
    pub terminal: f64,
    /// On the landing band's slack (1/m^2).
    pub landing: f64,
}

impl Default for SrbWeights {
    fn default() -> Self {
        Self {
            theta: [20.0, 20.0, 20.0],
            position: [20.0, 20.0, 200.0],
            omega: [0.5, 0.5, 0.5],
            velocity: [5.0, 5.0, 2.0],
            force: 1e-3,
            force_rate: 1e-2,
            force_continuity: 1.0,
            terminal: 1.0,
            landing: 1e5,
        }
    }
}

/// Where the variables sit in the QP's vector.
struct Layout {
    steps: usize,
    /// First index of each step's forces; `force[k][leg]` is `None` in swing.
    force: Vec<[Option<usize>; 4]>,
    /// The landing slack of each landing step.
    slack: Vec<(usize, usize)>,
    n: usize,
    /// Per inequality row, in the order added: its step and its bit in that
    /// step's row mask ([`row_bit`]).
    rows: Vec<(usize, u8)>,
}

/// A row's bit in its step's mask of active rows: per leg ten (the
/// pyramid's four faces, then each joint's torque row up and down), then
/// the landing's three rows. The masks carry a plan's active set to the
/// next re-plan by time ([`super::SrbPlan::active_rows`]).
fn row_bit(leg: usize, row: usize) -> u8 {
    (10 * leg + row) as u8
}

/// The landing rows' first bit.
const LANDING_BIT: u8 = 40;

impl Layout {
    /// States `x_1..x_N` first, then the stance forces, then the slacks.
    fn of(steps: &[SrbStep]) -> Self {
        let mut n = STATE * steps.len();
        let force = steps
            .iter()
            .map(|s| {
                std::array::from_fn(|leg| {
                    s.stance[leg].then(|| {
                        n += 3;
                        n - 3
                    })
                })
            })
            .collect();
        let slack = steps
            .iter()
            .enumerate()
            .filter(|(k, s)| s.lands && *k > 0)
            .map(|(k, _)| {
                n += 1;
                (k, n - 1)
            })
            .collect();
        Self {
            steps: steps.len(),
            force,
            slack,
            n,
            rows: Vec::new(),
        }
    }

    /// Index of state `x_k` (k = 1..=N).
    fn state(&self, k: usize) -> usize {
        STATE * (k - 1)
    }

    /// The KKT system's elimination order, step by step in time: step
    /// `k`'s contact rows, its forces, the state it reaches (and a
    /// landing's slack and rows there), then its dynamics rows. Each
    /// elimination then touches only the next step's unknowns, as a Riccati
    /// recursion does, and the factor grows linearly with the horizon: for
    /// the static walk's 36 steps 20 thousand nonzeros, against 18 thousand
    /// by minimum degree (which costs more to find than a factorization)
    /// and 28 thousand with the dynamics rows before the state.
    fn elimination_order(&self) -> Vec<u32> {
        let key = |k: usize, part: u32| 4 * k as u32 + part;
        let mut order = vec![0u32; self.n + STATE * self.steps + self.rows.len()];
        for k in 0..self.steps {
            for j in 0..STATE {
                order[self.state(k + 1) + j] = key(k, 2);
                order[self.n + STATE * k + j] = key(k, 3);
            }
            for i in self.force[k].iter().flatten() {
                for a in 0..3 {
                    order[i + a] = key(k, 1);
                }
            }
        }
        for &(k, s) in &self.slack {
            order[s] = key(k - 1, 2);
        }
        for (r, &(k, bit)) in self.rows.iter().enumerate() {
            order[self.n + STATE * self.steps + r] = key(k, if bit >= LANDING_BIT { 2 } else { 0 });
        }
        order
    }
}

/// The whole cost is scaled by this: in the weights' own units a plan's
/// cost is of order 1e-4, within the interior-point solver's absolute
/// tolerance, which then left the standing forces 3 N (0.7 % of the weight)
/// off their equilibrium. The solution does not depend on the scale.
const COST_SCALE: f64 = 1e4;

/// Costs: the state's distance to the reference after each step [10-5], the
/// forces' size, the landing slack.
fn add_costs(qp: &mut SparseQp, l: &Layout, steps: &[SrbStep], model: &SrbModel, w: &SrbWeights) {
    let x_weights: [f64; STATE] = std::array::from_fn(|j| match j / 3 {
        0 => w.theta[j % 3],
        1 => w.position[j % 3],
        2 => w.omega[j % 3],
        _ => w.velocity[j % 3],
    });
    for (k, step) in steps.iter().enumerate() {
        let reference = step.reference.to_vector();
        let scale = step.duration + if k + 1 == l.steps { w.terminal } else { 0.0 };
        let x = l.state(k + 1);
        for (j, &wj) in x_weights.iter().enumerate() {
            qp.least_squares(&[(x + j, 1.0)], reference[j], COST_SCALE * 2.0 * wj * scale);
        }
        let wf = COST_SCALE * 2.0 * w.force * step.duration / (model.weight() * model.weight());
        for i in l.force[k].iter().flatten() {
            for a in 0..3 {
                qp.least_squares(&[(i + a, 1.0)], 0.0, wf);
            }
        }
    }
    let wr = COST_SCALE * 2.0 * w.force_rate / (model.weight() * model.weight());
    for k in 1..l.steps {
        for leg in 0..4 {
            if let (Some(a), Some(b)) = (l.force[k - 1][leg], l.force[k][leg]) {
                for c in 0..3 {
                    qp.least_squares(&[(b + c, 1.0), (a + c, -1.0)], 0.0, wr);
                }
            }
        }
    }
    for &(_, s) in &l.slack {
        qp.least_squares(&[(s, 1.0)], 0.0, COST_SCALE * 2.0 * w.landing);
    }
}

/// The dynamics [10-4]: `x_{k+1} = A_k x_k + B_k u_k + c_k`, `x_0` given.
fn add_dynamics(
    qp: &mut SparseQp,
    l: &Layout,
    steps: &[SrbStep],
    model: &SrbModel,
    x0: &SVector<f64, STATE>,
) {
    let mut row = Vec::with_capacity(STATE + 12 + 1);
    for (k, step) in steps.iter().enumerate() {
        let levers = std::array::from_fn(|i| step.feet[i] - step.linearised_at);
        let tr = transition(model, step.reference.theta.z, &levers, step.duration);
        let next = l.state(k + 1);
        for r in 0..STATE {
            row.clear();
            row.push((next + r, 1.0));
            let mut b = tr.c[r];
            if k == 0 {
                b += (tr.a.row(r) * x0)[0];
            } else {
                let prev = l.state(k);
                for c in 0..STATE {
                    let v = tr.a[(r, c)];
                    if v != 0.0 {
                        row.push((prev + c, -v));
                    }
                }
            }
            for (leg, i) in l.force[k].iter().enumerate() {
                if let Some(i) = i {
                    for a in 0..3 {
                        let v = tr.b[(r, 3 * leg + a)];
                        if v != 0.0 {
                            row.push((i + a, -v));
                        }
                    }
                }
            }
            qp.equality(&row, b);
        }
    }
}

/// Each stance force inside its friction pyramid (flat ground; the pyramid
/// implies `f_z >= 0`) and within the joints' share of their torque limits at
/// the step's stance [10-6]: `|T f| <= share` row by row.
fn add_contact_constraints(
    qp: &mut SparseQp,
    l: &mut Layout,
    steps: &[SrbStep],
    model: &SrbModel,
    torque_share: f64,
) {
    let mu = model.mu;
    for (k, step) in steps.iter().enumerate() {
        for leg in 0..4 {
            let Some(i) = l.force[k][leg] else { continue };
            for a in 0..2 {
                qp.inequality(&[(i + a, 1.0), (i + 2, -mu)], 0.0);
                qp.inequality(&[(i + a, -1.0), (i + 2, -mu)], 0.0);
                l.rows.push((k, row_bit(leg, 2 * a)));
                l.rows.push((k, row_bit(leg, 2 * a + 1)));
            }
            let t = step.torque_per_force[leg];
            for r in 0..3 {
                let row = t.row(r);
                if row.norm() < 1e-12 {
                    continue;
                }
                let up = [(i, row[0]), (i + 1, row[1]), (i + 2, row[2])];
                let down = up.map(|(c, v)| (c, -v));
                qp.inequality(&up, torque_share);
                qp.inequality(&down, torque_share);
                l.rows.push((k, row_bit(leg, 4 + 2 * r)));
                l.rows.push((k, row_bit(leg, 5 + 2 * r)));
            }
        }
    }
}

/// A landing's CoM height within `band` (m, world), up to its slack [10-7].
fn add_landing_constraints(qp: &mut SparseQp, l: &mut Layout, band: (f64, f64)) {
    for j in 0..l.slack.len() {
        let (k, s) = l.slack[j];
        let z = l.state(k) + super::model::POSITION + 2;
        qp.inequality(&[(z, -1.0), (s, -1.0)], -band.0);
        qp.inequality(&[(z, 1.0), (s, -1.0)], band.1);
        qp.inequality(&[(s, -1.0)], 0.0);
        // The landing's rows belong to the step that ends at it.
        for b in 0..3 {
            l.rows.push((k - 1, LANDING_BIT + b));
        }
    }
}

/// The first step's forces held near `previous` (the tracked plan's, where
/// a foot was down in it): a re-plan continues the
/// forces it takes over instead of jumping.
fn add_continuity(
    qp: &mut SparseQp,
    l: &Layout,
    model: &SrbModel,
    w: &SrbWeights,
    previous: &Option<[Vector3<f64>; 4]>,
) {
    let (Some(prev), Some(first)) = (previous, l.force.first()) else {
        return;
    };
    let wr = COST_SCALE * 2.0 * w.force_continuity / (model.weight() * model.weight());
    for (leg, i) in first.iter().enumerate() {
        if let Some(i) = i {
            if prev[leg].norm() > 0.0 {
                for (c, &f) in prev[leg].iter().enumerate() {
                    qp.least_squares(&[(i + c, 1.0)], f, wr);
                }
            }
        }
    }
}

/// What the QP returns: the states after each step, the forces of each step,
/// the largest landing slack (m).
pub struct Solved {
    pub states: Vec<SrbState>,
    pub forces: Vec<[Vector3<f64>; 4]>,
    pub landing_miss: f64,
    pub iterations: u32,
    /// Per step, the mask of its rows that ended active ([`row_bit`]).
    pub active_rows: Vec<u64>,
    /// The QP's objective at the solution (scaled by its `COST_SCALE`).
    pub cost: f64,
    /// The active set did not settle and clarabel solved the QP.
    pub fell_back: bool,
}

/// Plans the forces over `steps` from `x0`. With `warm`, a mask per step of
/// the rows expected active ([`row_bit`]; shorter: none), the sparse
/// active-set method solves the QP from there; without, clarabel, whose
/// tight rows are the plan's active rows for the next plan to start from.
#[allow(clippy::too_many_arguments)]
pub fn solve(
    model: &SrbModel,
    weights: &SrbWeights,
    landing_band: (f64, f64),
    torque_share: f64,
    steps: &[SrbStep],
    x0: &SrbState,
    previous: &Option<[Vector3<f64>; 4]>,
    warm: Option<&[u64]>,
) -> Result<Solved, QpError> {
    let mut l = Layout::of(steps);
    let mut qp = SparseQp::new(l.n);
    add_costs(&mut qp, &l, steps, model, weights);
    add_continuity(&mut qp, &l, model, weights, previous);
    add_dynamics(&mut qp, &l, steps, model, &x0.to_vector());
    add_contact_constraints(&mut qp, &mut l, steps, model, torque_share);
    add_landing_constraints(&mut qp, &mut l, landing_band);
    let (x, iterations, active, fell_back) = match warm {
        Some(warm) => {
            let start: Vec<bool> = l
                .rows
                .iter()
                .map(|&(k, bit)| warm.get(k).is_some_and(|m| m & (1 << bit) != 0))
                .collect();
            let order = l.elimination_order();
            let sol = solve_sparse_warm(&qp, &start, &order, &SparseActiveSetSettings::default())?;
            (sol.x, sol.iterations, sol.active, sol.fell_back)
        }
        None => {
            let sol = solve_sparse(&qp, &QpSettings::default())?;
            let x: Vec<f64> = sol.x.iter().copied().collect();
            let tight = tight_rows(&qp, &x);
            (x, sol.iterations, tight, false)
        }
    };
    let mut active_rows = vec![0u64; l.steps];
    for (&(k, bit), _) in l.rows.iter().zip(&active).filter(|(_, &a)| a) {
        active_rows[k] |= 1 << bit;
    }
    let x = &x;
    let states = (1..=l.steps)
        .map(|k| {
            let i = l.state(k);
            SrbState::from_vector(&SVector::from_fn(|j, _| x[i + j]))
        })
        .collect();
    let forces = l
        .force
        .iter()
        .map(|f| {
            std::array::from_fn(|leg| match f[leg] {
                Some(i) => Vector3::new(x[i], x[i + 1], x[i + 2]),
                None => Vector3::zeros(),
            })
        })
        .collect();
    let landing_miss = l.slack.iter().map(|&(_, s)| x[s]).fold(0.0, f64::max);
    Ok(Solved {
        states,
        forces,
        landing_miss,
        iterations,
        active_rows,
        cost: qp.objective(x),
        fell_back,
    })
}
