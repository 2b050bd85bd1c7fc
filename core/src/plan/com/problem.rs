//! The CoM QP stated piece by piece: variables, costs, equality constraints,
//! linearized ZMP inequalities (TOWR style: each piece adds its own rows).

use nalgebra::{DMatrix, DVector, Vector2, Vector3};

use super::spline::{acceleration_cost, ddeta, deta, eta, ComSpline};
use super::zmp::{edge_constraint, edge_gradient};
use super::{ComOptions, ComSegment, ComState, PathReference};
use crate::qp::DenseQp;

/// Where each piece lives in the decision vector `xi = [alpha; eps_z; xi_ineq]`.
#[derive(Clone, Debug)]
pub struct Variables {
    /// Offset of each segment's 18 coefficients (x, y, z blocks of 6); `None` in flight.
    pub block: Vec<Option<usize>>,
    pub segment_start: Vec<f64>,
    pub eps_z: usize,
    /// Slack index of each softened sample.
    pub soft: Vec<usize>,
    pub n: usize,
}

/// One ZMP / path sample: segment, local time, horizon time, slack index if softened.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    pub segment: usize,
    pub t: f64,
    pub time: f64,
    pub slack: Option<usize>,
}

/// What an inequality row of the CoM QP bounds. A plan keeps the tags of
/// the rows active at its optimum, so that a re-plan starts its first QP
/// from the rows that held there (docs/ALGORITHMS.md 3.7).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RowKind {
    /// The CoM height at most the band above the reference [2-3].
    HeightBelowBand,
    /// The CoM height at least the band below the reference [2-3].
    HeightAboveBand,
    /// The feet push: `g0 + a_z >= 0`.
    Push,
    /// The band's half-width is not negative.
    BandNonNegative,
    /// The band's half-width within its bound.
    BandCap,
    /// A softened sample's slack is not negative.
    Slack,
    /// The ZMP on the inner side of the support edge `normal . p <= offset`
    /// [2-16].
    Zmp { normal: Vector2<f64>, offset: f64 },
}

/// An inequality row's kind and the instant it bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RowTag {
    /// Horizon time of the row's sample (s; 0 for the band's rows, which
    /// hold over the whole horizon).
    pub time: f64,
    /// Half the spacing of the samples around it (s): how far apart two
    /// plans' samples of one instant can lie.
    pub window: f64,
    pub kind: RowKind,
}

impl RowKind {
    /// Whether the row bounds one instant (not the whole horizon).
    fn timed(&self) -> bool {
        !matches!(self, RowKind::BandNonNegative | RowKind::BandCap)
    }

    /// Whether `other` bounds the same quantity: for a ZMP row the same
    /// edge, within 0.5 degrees and 10 cm (a swing foot's foothold moves
    /// between re-plans).
    fn same(&self, other: &RowKind) -> bool {
        match (self, other) {
            (
                RowKind::Zmp { normal, offset },
                RowKind::Zmp {
                    normal: n,
                    offset: o,
                },
            ) => normal.dot(n) >= 0.99996 && (offset - o).abs() <= 0.1,
            (a, b) => std::mem::discriminant(a) == std::mem::discriminant(b),
        }
    }
}

/// The rows among `tags` to start a re-plan's first QP from: each row for
/// which a row active in the plan before (`previous`, sorted by time, of a
/// plan `shift` seconds older) bounds the same quantity within the row's
/// window.
pub fn warm_rows(tags: &[RowTag], previous: &[RowTag], shift: f64) -> Vec<usize> {
    tags.iter()
        .enumerate()
        .filter(|(_, tag)| {
            if !tag.kind.timed() {
                return previous.iter().any(|p| tag.kind.same(&p.kind));
            }
            let from = previous.partition_point(|p| p.time - shift < tag.time - tag.window);
            previous[from..]
                .iter()
                .take_while(|p| p.time - shift <= tag.time + tag.window)
                .any(|p| tag.kind.same(&p.kind))
        })
        .map(|(i, _)| i)
        .collect()
}

/// Half the gap from each sample to its nearest neighbour in the same
/// segment (s), for samples in order of segment and time.
pub fn sample_windows(samples: &[Sample]) -> Vec<f64> {
    (0..samples.len())
        .map(|i| {
            let gap = |j: Option<usize>| {
                j.and_then(|j| samples.get(j))
                    .filter(|o| o.segment == samples[i].segment)
                    .map_or(f64::INFINITY, |o| (o.time - samples[i].time).abs())
            };
            let nearest = gap(i.checked_sub(1)).min(gap(Some(i + 1)));
            if nearest.is_finite() {
                0.5 * nearest
            } else {
                0.0
            }
        })
        .collect()
}

/// The tags of [`zmp_rows`]' rows for `samples`, each sample's window from
/// `windows` (0 past its end: the refinement samples, appended out of order).
pub fn zmp_row_tags(
    segments: &[ComSegment],
    samples: &[Sample],
    windows: &[f64],
    tags: &mut Vec<RowTag>,
) {
    for (i, smp) in samples.iter().enumerate() {
        for (d, off) in &segments[smp.segment].edges {
            tags.push(RowTag {
                time: smp.time,
                window: windows.get(i).copied().unwrap_or(0.0),
                kind: RowKind::Zmp {
                    normal: *d,
                    offset: *off,
                },
            });
        }
    }
}

pub fn layout(
    segments: &[ComSegment],
    options: &ComOptions,
    all_soft: bool,
) -> (Variables, Vec<Sample>) {
    let mut block = Vec::with_capacity(segments.len());
    let mut segment_start = Vec::with_capacity(segments.len());
    let mut n = 0;
    let mut t0 = 0.0;
    for s in segments {
        segment_start.push(t0);
        t0 += s.duration;
        if s.is_flight() {
            block.push(None);
        } else {
            block.push(Some(n));
            n += 18;
        }
    }
    let horizon = t0;
    let eps_z = n;
    n += 1;
    let mut samples = Vec::new();
    for (k, s) in segments.iter().enumerate() {
        if s.is_flight() {
            continue;
        }
        let by_spacing = if options.max_sample_spacing > 0.0 {
            (s.duration / options.max_sample_spacing).ceil() as usize
        } else {
            0
        };
        let ns = options.samples_per_segment.max(1).max(by_spacing.min(200));
        for j in 0..=ns {
            let t = s.duration * j as f64 / ns as f64;
            samples.push(Sample {
                segment: k,
                t,
                time: segment_start[k] + t,
                slack: None,
            });
        }
    }
    let n_soft = if all_soft {
        samples.len()
    } else {
        let by_time = samples
            .iter()
            .filter(|s| s.time < options.soft_fraction * horizon)
            .count();
        by_time.max(2).min(samples.len())
    };
    let mut soft = Vec::with_capacity(n_soft);
    for s in samples.iter_mut().take(n_soft) {
        s.slack = Some(n);
        soft.push(n);
        n += 1;
    }
    (
        Variables {
            block,
            segment_start,
            eps_z,
            soft,
            n,
        },
        samples,
    )
}

/// A row over one segment's coefficients: `basis . alpha_axis`.
fn put(row: &mut [f64], block: usize, axis: usize, basis: &[f64; 6], scale: f64) {
    for i in 0..6 {
        row[block + 6 * axis + i] += scale * basis[i];
    }
}

/// Path regularizer `pi(t)` and its rate: a quintic Hermite arc from the start
/// with the commanded velocity to [2-2]'s end point, zero end accelerations.
pub fn path_reference(r: &PathReference, horizon: f64, t: f64) -> (Vector3<f64>, Vector3<f64>) {
    let rot = |a: f64, v: &Vector2<f64>| {
        let (s, c) = a.sin_cos();
        Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
    };
    let v0 = rot(r.yaw, &r.v_ref);
    let v1 = rot(r.yaw + horizon * r.omega_z, &r.v_ref);
    let p1 = r.start + v1 * horizon;
    let big_t = horizon.max(1e-6);
    let s = (t / big_t).clamp(0.0, 1.0);
    let (s2, s3) = (s * s, s * s * s);
    let (s4, s5) = (s3 * s, s3 * s2);
    let h0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
    let h1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
    let h4 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5;
    let h5 = 1.0 - h0;
    let d0 = -30.0 * s2 + 60.0 * s3 - 30.0 * s4;
    let d1 = 1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4;
    let d4 = -12.0 * s2 + 28.0 * s3 - 15.0 * s4;
    let d5 = -d0;
    let p = r.start * h0 + v0 * (h1 * big_t) + v1 * (h4 * big_t) + p1 * h5;
    let v = (r.start * d0 + v0 * (d1 * big_t) + v1 * (d4 * big_t) + p1 * d5) / big_t;
    (
        Vector3::new(p.x, p.y, r.height),
        Vector3::new(v.x, v.y, 0.0),
    )
}

/// Costs and equality constraints: everything but the ZMP rows, which
/// change per SQP iteration; with the tag of each inequality row.
#[allow(clippy::too_many_arguments)]
pub fn base_problem(
    segments: &[ComSegment],
    vars: &Variables,
    samples: &[Sample],
    initial: &ComState,
    reference: &PathReference,
    options: &ComOptions,
) -> (DenseQp, Vec<RowTag>) {
    let n = vars.n;
    let mut qp = DenseQp::new(n);
    let g = Vector3::new(0.0, 0.0, -options.gravity);
    let horizon: f64 = segments.iter().map(|s| s.duration).sum();
    // Acceleration cost [2-1]: Hessian 2 w Q_k per axis.
    for (k, s) in segments.iter().enumerate() {
        if let Some(b) = vars.block[k] {
            let q = acceleration_cost(s.duration) * 2.0;
            for ax in 0..3 {
                let w = if ax == 2 {
                    options.w_acceleration_vertical
                } else {
                    options.w_acceleration
                };
                let o = b + 6 * ax;
                let mut view = qp.hessian.view_mut((o, o), (6, 6));
                view += q * w;
            }
        }
    }
    // Path regularizer on x, y; height band |z - pi_z| <= eps_z [2-3..2-5].
    let mut band_rows: Vec<(Vec<f64>, f64)> = Vec::new();
    let mut tags = Vec::new();
    let windows = sample_windows(samples);
    let tag = |i: usize, kind: RowKind| RowTag {
        time: samples[i].time,
        window: windows[i],
        kind,
    };
    for (i, smp) in samples.iter().enumerate() {
        let b = vars.block[smp.segment].unwrap_or(0);
        let (pi, dpi) = path_reference(reference, horizon, smp.time);
        let (e, de) = (eta(smp.t), deta(smp.t));
        for ax in 0..2 {
            for (basis, target, w) in [
                (&e, pi[ax], options.w_path_position),
                (&de, dpi[ax], options.w_path_velocity),
            ] {
                let o = b + 6 * ax;
                for i in 0..6 {
                    qp.gradient[o + i] -= 2.0 * w * target * basis[i];
                    for j in 0..6 {
                        qp.hessian[(o + i, o + j)] += 2.0 * w * basis[i] * basis[j];
                    }
                }
            }
        }
        let mut up = vec![0.0; n];
        put(&mut up, b, 2, &e, 1.0);
        up[vars.eps_z] = -1.0;
        let mut down = vec![0.0; n];
        put(&mut down, b, 2, &e, -1.0);
        down[vars.eps_z] = -1.0;
        band_rows.push((up, pi.z));
        band_rows.push((down, -pi.z));
        tags.push(tag(i, RowKind::HeightBelowBand));
        tags.push(tag(i, RowKind::HeightAboveBand));
        // Unilateral contact: the feet can push, not pull (g0 + a_z >= 0); the
        // softened start may need to, when the measured state asks for it.
        if smp.slack.is_none() {
            let mut push = vec![0.0; n];
            put(&mut push, b, 2, &ddeta(smp.t), -1.0);
            band_rows.push((push, options.gravity));
            tags.push(tag(i, RowKind::Push));
        }
    }
    let mut eps_row = vec![0.0; n];
    eps_row[vars.eps_z] = -1.0;
    band_rows.push((eps_row, 0.0));
    let untimed = |kind: RowKind| RowTag {
        time: 0.0,
        window: 0.0,
        kind,
    };
    tags.push(untimed(RowKind::BandNonNegative));
    if options.max_height_deviation.is_finite() {
        let mut cap = vec![0.0; n];
        cap[vars.eps_z] = 1.0;
        band_rows.push((cap, options.max_height_deviation.max(0.0)));
        tags.push(untimed(RowKind::BandCap));
    }
    qp.hessian[(vars.eps_z, vars.eps_z)] += 2.0 * options.lambda_height_quad;
    qp.gradient[vars.eps_z] += options.lambda_height_lin;
    for &s in &vars.soft {
        qp.hessian[(s, s)] += 2.0 * options.lambda_quad;
        qp.gradient[s] += options.lambda_lin;
        let mut row = vec![0.0; n];
        row[s] = -1.0;
        band_rows.push((row, 0.0));
        let owner = samples.iter().position(|m| m.slack == Some(s)).unwrap_or(0);
        tags.push(tag(owner, RowKind::Slack));
    }
    // A little Tikhonov regularization makes the Hessian strictly positive definite:
    // the active-set solver then factors it once instead of iterating proximal
    // refinements on a semi-definite one (trot horizon 7 ms -> 0.5 ms).
    for i in 0..n {
        qp.hessian[(i, i)] += 1e-6;
    }
    qp.a_in = DMatrix::from_fn(band_rows.len(), n, |r, c| band_rows[r].0[c]);
    qp.b_in = DVector::from_iterator(band_rows.len(), band_rows.iter().map(|r| r.1));

    // Equalities: initial state, junctions, ballistic flights [2-6..2-11].
    let mut eq: Vec<(Vec<f64>, f64)> = Vec::new();
    let mut add = |terms: &[(usize, usize, [f64; 6], f64)], rhs: f64| {
        let mut row = vec![0.0; n];
        for (b, ax, basis, scale) in terms {
            put(&mut row, *b, *ax, basis, *scale);
        }
        eq.push((row, rhs));
    };
    if let Some((j, [p0, v0, a0])) = first_stance_start(segments, vars, initial, options.gravity) {
        let b = vars.block[j].unwrap_or(0);
        for ax in 0..3 {
            add(&[(b, ax, eta(0.0), 1.0)], p0[ax]);
            add(&[(b, ax, deta(0.0), 1.0)], v0[ax]);
            add(&[(b, ax, ddeta(0.0), 1.0)], a0[ax]);
        }
    }
    let stance: Vec<usize> = (0..segments.len())
        .filter(|&k| vars.block[k].is_some())
        .collect();
    for w in stance.windows(2) {
        let (i, j) = (w[0], w[1]);
        let (bi, bj) = (vars.block[i].unwrap_or(0), vars.block[j].unwrap_or(0));
        let dt = segments[i].duration;
        let tf: f64 = segments[i + 1..j].iter().map(|s| s.duration).sum();
        for ax in 0..3 {
            if j == i + 1 {
                add(&[(bi, ax, eta(dt), 1.0), (bj, ax, eta(0.0), -1.0)], 0.0);
                add(&[(bi, ax, deta(dt), 1.0), (bj, ax, deta(0.0), -1.0)], 0.0);
                if !segments[i].acceleration_may_jump {
                    add(&[(bi, ax, ddeta(dt), 1.0), (bj, ax, ddeta(0.0), -1.0)], 0.0);
                }
            } else {
                // Flight of duration tf between stance i and j.
                add(&[(bi, ax, ddeta(dt), 1.0)], g[ax]);
                add(&[(bj, ax, ddeta(0.0), 1.0)], g[ax]);
                add(
                    &[(bj, ax, deta(0.0), 1.0), (bi, ax, deta(dt), -1.0)],
                    g[ax] * tf,
                );
                add(
                    &[
                        (bj, ax, eta(0.0), 1.0),
                        (bi, ax, eta(dt), -1.0),
                        (bi, ax, deta(dt), -tf),
                    ],
                    0.5 * g[ax] * tf * tf,
                );
            }
        }
    }
    if let Some(&last) = stance.last() {
        if last + 1 < segments.len() {
            let b = vars.block[last].unwrap_or(0);
            for ax in 0..3 {
                add(&[(b, ax, ddeta(segments[last].duration), 1.0)], g[ax]);
            }
        }
    }
    qp.a_eq = DMatrix::from_fn(eq.len(), n, |r, c| eq[r].0[c]);
    qp.b_eq = DVector::from_iterator(eq.len(), eq.iter().map(|r| r.1));
    (qp, tags)
}

/// The first stance segment and the state it starts in (position,
/// velocity, acceleration): the start state, carried ballistically over a
/// flight the horizon starts in (docs/ALGORITHMS.md 3.3).
pub fn first_stance_start(
    segments: &[ComSegment],
    vars: &Variables,
    initial: &ComState,
    gravity: f64,
) -> Option<(usize, [Vector3<f64>; 3])> {
    let j = vars.block.iter().position(|b| b.is_some())?;
    let g = Vector3::new(0.0, 0.0, -gravity);
    let tf: f64 = segments[..j].iter().map(|s| s.duration).sum();
    Some(if j == 0 {
        (j, [initial.p, initial.v, initial.a])
    } else {
        (
            j,
            [
                initial.p + initial.v * tf + g * (0.5 * tf * tf),
                initial.v + g * tf,
                g,
            ],
        )
    })
}

/// CoM position and acceleration of segment `seg` at local time `t` for the coefficients `x`.
pub fn sample_state(x: &DVector<f64>, block: usize, t: f64) -> (Vector3<f64>, Vector3<f64>) {
    let (e, dde) = (eta(t), ddeta(t));
    let mut p = Vector3::zeros();
    let mut a = Vector3::zeros();
    for ax in 0..3 {
        for i in 0..6 {
            let c = x[block + 6 * ax + i];
            p[ax] += e[i] * c;
            a[ax] += dde[i] * c;
        }
    }
    (p, a)
}

/// Where the ZMP constraints are linearized.
pub enum Linearization<'a> {
    /// The linear-inverted-pendulum form: height at the reference, no vertical acceleration.
    InvertedPendulum,
    /// The current SQP iterate.
    Iterate(&'a DVector<f64>),
    /// A previous plan shifted by the given time (warm start).
    Plan(&'a super::ComPlan, f64),
}

/// Constraint rows `a x <= b` (or `= b`) by their nonzeros: each row's
/// `(column, value)` entries in increasing column order.
#[derive(Clone, Debug, Default)]
pub struct SparseRows {
    /// Where each row's entries start in `entries` (one more than rows).
    start: Vec<usize>,
    entries: Vec<(usize, f64)>,
    pub b: Vec<f64>,
}

impl SparseRows {
    /// The rows of a dense `a` and their right-hand sides `b`.
    pub fn of_dense(a: &DMatrix<f64>, b: &DVector<f64>) -> Self {
        let mut rows = Self {
            start: Vec::with_capacity(a.nrows() + 1),
            entries: Vec::new(),
            b: b.iter().copied().collect(),
        };
        rows.start.push(0);
        for r in 0..a.nrows() {
            rows.entries.extend(
                a.row(r)
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| **v != 0.0)
                    .map(|(c, v)| (c, *v)),
            );
            rows.start.push(rows.entries.len());
        }
        rows
    }

    pub fn len(&self) -> usize {
        self.b.len()
    }

    pub fn is_empty(&self) -> bool {
        self.b.is_empty()
    }

    /// Row `r`'s nonzeros.
    pub fn row(&self, r: usize) -> &[(usize, f64)] {
        &self.entries[self.start[r]..self.start[r + 1]]
    }

    /// The rows as a dense matrix of `n` columns.
    pub fn to_dense(&self, n: usize) -> (DMatrix<f64>, DVector<f64>) {
        let mut a = DMatrix::zeros(self.len(), n);
        for r in 0..self.len() {
            for &(c, v) in self.row(r) {
                a[(r, c)] = v;
            }
        }
        (a, DVector::from_column_slice(&self.b))
    }
}

/// Linearized ZMP rows [2-16, 2-17] in `A x <= b` form: `-grad h . x - g0 xi <= h(x0) - grad h . x0`,
/// by their nonzeros (each row touches one segment's 18 coefficients and
/// its sample's slack). Without an iterate the first QP uses the
/// linear-inverted-pendulum form (height fixed at the reference, vertical
/// acceleration zero).
pub fn zmp_rows(
    segments: &[ComSegment],
    vars: &Variables,
    samples: &[Sample],
    linearize_at: Linearization,
    height: f64,
    g0: f64,
) -> SparseRows {
    let rows: usize = samples
        .iter()
        .map(|s| segments[s.segment].edges.len())
        .sum();
    let mut out = SparseRows {
        start: Vec::with_capacity(rows + 1),
        entries: Vec::with_capacity(19 * rows),
        b: Vec::with_capacity(rows),
    };
    out.start.push(0);
    for smp in samples {
        let blk = vars.block[smp.segment].unwrap_or(0);
        let (e, dde) = (eta(smp.t), ddeta(smp.t));
        for (d, off) in &segments[smp.segment].edges {
            let point = match &linearize_at {
                Linearization::Iterate(x) => Some(sample_state(x, blk, smp.t)),
                Linearization::Plan(plan, shift) => Some((
                    plan.position(smp.time + shift),
                    plan.acceleration(smp.time + shift),
                )),
                Linearization::InvertedPendulum => None,
            };
            let (gp, ga, rhs) = match point {
                Some((p, acc)) => {
                    let (gp, ga) = edge_gradient(d, *off, &p, &acc, g0);
                    let h = edge_constraint(d, *off, &p, &acc, g0);
                    (gp, ga, h - gp.dot(&p) - ga.dot(&acc))
                }
                None => (
                    Vector3::new(g0 * d.x, g0 * d.y, 0.0),
                    Vector3::new(-height * d.x, -height * d.y, 0.0),
                    g0 * off,
                ),
            };
            // h ~ gp . p + ga . a + rhs >= -xi  <=>  -(gp . p + ga . a) - xi <= rhs
            for ax in 0..3 {
                for i in 0..6 {
                    let v = -(gp[ax] * e[i] + ga[ax] * dde[i]);
                    if v != 0.0 {
                        out.entries.push((blk + 6 * ax + i, v));
                    }
                }
            }
            // Slack in metres of polygon growth: h is (g0 + a_z) times the
            // edge distance. The slacks' columns follow every block's.
            if let Some(s) = smp.slack {
                out.entries.push((s, -g0));
            }
            out.b.push(rhs);
            out.start.push(out.entries.len());
        }
    }
    out
}

/// Splines of the whole horizon from a solution (ballistic arcs filled in).
pub fn splines_from(
    segments: &[ComSegment],
    vars: &Variables,
    x: &DVector<f64>,
    initial: &ComState,
    g0: f64,
) -> Vec<ComSpline> {
    let g = Vector3::new(0.0, 0.0, -g0);
    let mut out: Vec<ComSpline> = Vec::with_capacity(segments.len());
    for (k, s) in segments.iter().enumerate() {
        let start = vars.segment_start[k];
        match vars.block[k] {
            Some(b) => {
                let mut coeffs = [[0.0; 6]; 3];
                for (ax, c) in coeffs.iter_mut().enumerate() {
                    for (i, v) in c.iter_mut().enumerate() {
                        *v = x[b + 6 * ax + i];
                    }
                }
                out.push(ComSpline {
                    start,
                    duration: s.duration,
                    coeffs,
                    ballistic: false,
                });
            }
            None => {
                let (p0, v0) = match out.last() {
                    Some(prev) => (prev.position(prev.duration), prev.velocity(prev.duration)),
                    None => (initial.p, initial.v),
                };
                out.push(ComSpline::ballistic(start, s.duration, p0, v0, g));
            }
        }
    }
    out
}
