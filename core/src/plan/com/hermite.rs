//! The CoM QP in junction states (docs/ALGORITHMS.md 3.6): each stance
//! segment's quintic per axis is fixed by its position, velocity and
//! acceleration at both ends (a quintic Hermite arc), so consecutive stance
//! segments that share their junction state meet by construction. The QP is
//! stated in spline coefficients `alpha` (`problem.rs`) and solved in the
//! states `beta`, with `alpha = T beta + offset` (the offset the start
//! state, which is not a variable): the junction equalities [2-6] and the
//! initial-state rows become `0 = 0` and are dropped, and the variables
//! shrink from 18 per stance segment to 9 per junction (plus an
//! acceleration of its own on each side of a junction where it may jump).

use nalgebra::{DMatrix, DVector, Matrix6, Vector3};

use super::problem::{SparseRows, Variables};
use super::spline::{ddeta, deta, eta};
use super::ComSegment;
use crate::qp::DenseQp;

/// A transformed entry below this share of the magnitudes that made it is
/// rounding (the exact value is 0: a junction row, or a basis function at
/// the other end of its arc) and is stored as 0, so that sparse rows stay
/// sparse and the dropped rows are exactly the vanishing ones.
const ROUNDING: f64 = 1e-10;

/// One boundary value of an arc: a variable, or a value the start fixes.
#[derive(Clone, Copy)]
enum End {
    Var(usize),
    Fixed(f64),
}

/// `alpha = T beta + offset`, `T` sparse by rows: each coefficient is a
/// combination of the six boundary values of its segment and axis (the
/// first stance segment's start values are the fixed start state, in
/// `offset`); the variables outside the splines (the height band's
/// `eps_z`, the slacks) map to themselves.
#[derive(Clone, Debug)]
pub struct HermiteMap {
    /// Per alpha index, its `(beta index, weight)` terms.
    rows: Vec<Vec<(usize, f64)>>,
    /// `alpha = T beta + offset`: the share of the start state, which the
    /// initial conditions fix, so it is not a variable (a variable, only
    /// its equalities would pin the heights' common level, which no cost
    /// holds, and the Hessian would be singular but for its regularization).
    offset: Vec<f64>,
    /// Number of junction-state variables (`beta`).
    pub n: usize,
}

/// The 6 x 6 map from `[p0, v0, a0, p1, v1, a1]` to the coefficients
/// `[a5 .. a0]` of the quintic over `[0, duration]` that has them.
fn hermite_inverse(duration: f64) -> Option<Matrix6<f64>> {
    let rows = [
        eta(0.0),
        deta(0.0),
        ddeta(0.0),
        eta(duration),
        deta(duration),
        ddeta(duration),
    ];
    let b = Matrix6::from_fn(|r, c| rows[r][c]);
    b.try_inverse()
}

impl HermiteMap {
    /// The map for `segments` laid out as `vars`, the first stance segment
    /// starting in `start` (its position, velocity and acceleration, as
    /// [`super::problem::first_stance_start`] gives them), and `qp` (over
    /// alpha) in its states ([`Self::reduce`]). `None` where a stance
    /// segment's duration gives no quintic (not positive or not finite).
    pub fn reduced(
        segments: &[ComSegment],
        vars: &Variables,
        start: Option<(usize, [Vector3<f64>; 3])>,
        qp: &DenseQp,
    ) -> Option<(Self, DenseQp)> {
        let mut map = Self::new(segments, vars, start)?;
        let reduced = map.reduce(qp);
        Some((map, reduced))
    }

    /// The map before its states are scaled ([`Self::reduce`] scales them).
    fn new(
        segments: &[ComSegment],
        vars: &Variables,
        start: Option<(usize, [Vector3<f64>; 3])>,
    ) -> Option<Self> {
        let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); vars.n];
        let mut offset = vec![0.0; vars.n];
        let mut n = 0;
        // The state (p, v, a per axis: 9 indices) the previous stance
        // segment ended in, and whether the next one may share its
        // acceleration.
        let mut carried: Option<([usize; 9], bool)> = None;
        for (k, s) in segments.iter().enumerate() {
            let Some(block) = vars.block[k] else {
                carried = None;
                continue;
            };
            let inverse = hermite_inverse(s.duration).filter(|_| s.duration > 0.0)?;
            let fresh = |n: &mut usize| {
                *n += 1;
                *n - 1
            };
            // Per axis (p, v, a): a variable, or (the start) a fixed value.
            let fixed = start.filter(|(j, _)| *j == k).map(|(_, s)| s);
            let first: [End; 9] = match (fixed, carried) {
                (Some(state), _) => std::array::from_fn(|i| End::Fixed(state[i % 3][i / 3])),
                (None, Some((state, share_acceleration))) => std::array::from_fn(|i| {
                    if i % 3 == 2 && !share_acceleration {
                        End::Var(fresh(&mut n))
                    } else {
                        End::Var(state[i])
                    }
                }),
                (None, None) => std::array::from_fn(|_| End::Var(fresh(&mut n))),
            };
            let end: [usize; 9] = std::array::from_fn(|_| fresh(&mut n));
            for axis in 0..3 {
                let ends = [
                    first[3 * axis],
                    first[3 * axis + 1],
                    first[3 * axis + 2],
                    End::Var(end[3 * axis]),
                    End::Var(end[3 * axis + 1]),
                    End::Var(end[3 * axis + 2]),
                ];
                for i in 0..6 {
                    let a = block + 6 * axis + i;
                    for (j, e) in ends.iter().enumerate() {
                        let w = inverse[(i, j)];
                        if w == 0.0 {
                            continue;
                        }
                        match *e {
                            End::Var(b) => rows[a].push((b, w)),
                            End::Fixed(value) => offset[a] += w * value,
                        }
                    }
                }
            }
            let next_is_stance = segments.get(k + 1).is_some_and(|s| !s.is_flight());
            carried = next_is_stance.then_some((end, !s.acceleration_may_jump));
        }
        // Everything past the splines maps to itself, after the states.
        let spline_end = vars.eps_z;
        for (i, row) in rows.iter_mut().enumerate().skip(spline_end) {
            *row = vec![(n + i - spline_end, 1.0)];
        }
        n += vars.n - spline_end;
        Some(Self { rows, offset, n })
    }

    /// `alpha = T beta + offset`.
    pub fn coefficients(&self, beta: &[f64]) -> DVector<f64> {
        DVector::from_iterator(
            self.rows.len(),
            self.rows
                .iter()
                .zip(&self.offset)
                .map(|(r, o)| o + r.iter().map(|&(j, w)| w * beta[j]).sum::<f64>()),
        )
    }

    /// `a . offset` and the magnitude it is made of, for the row `a`.
    fn offset_of(&self, a: &[(usize, f64)]) -> (f64, f64) {
        a.iter()
            .filter(|&&(c, _)| self.offset[c] != 0.0)
            .fold((0.0, 0.0), |(s, m), &(c, v)| {
                let v = v * self.offset[c];
                (s + v, m + v.abs())
            })
    }

    /// The row `a` (over alpha, its nonzeros) as a row over beta, `a T`,
    /// into `out` (zero on entry, and zero again but for the entries it
    /// names in `touched`), its rounding-level entries zeroed.
    fn row_into(
        &self,
        a: &[(usize, f64)],
        out: &mut [f64],
        size: &mut [f64],
        touched: &mut Vec<usize>,
    ) {
        touched.clear();
        for &(c, v) in a {
            for &(j, w) in &self.rows[c] {
                if size[j] == 0.0 {
                    touched.push(j);
                }
                out[j] += v * w;
                size[j] += (v * w).abs();
            }
        }
        for &j in touched.iter() {
            if out[j].abs() <= ROUNDING * size[j] {
                out[j] = 0.0;
            }
            size[j] = 0.0;
        }
    }

    /// The equality rows `a x = b` (over alpha) over beta, without the rows
    /// that vanish (every entry rounding and a zero right-hand side: the
    /// junctions the states share, the start they fix).
    fn equalities(&self, a: &SparseRows) -> (DMatrix<f64>, DVector<f64>) {
        let mut kept: Vec<(Vec<f64>, f64)> = Vec::with_capacity(a.len());
        let (mut out, mut size) = (vec![0.0; self.n], vec![0.0; self.n]);
        let mut touched = Vec::new();
        for r in 0..a.len() {
            self.row_into(a.row(r), &mut out, &mut size, &mut touched);
            let (shift, magnitude) = self.offset_of(a.row(r));
            let rhs = a.b[r] - shift;
            let vanishes = rhs.abs() <= ROUNDING * (a.b[r].abs() + magnitude)
                && touched.iter().all(|&j| out[j] == 0.0);
            if !vanishes {
                kept.push((out.clone(), rhs));
            }
            for &j in &touched {
                out[j] = 0.0;
            }
        }
        (
            DMatrix::from_fn(kept.len(), self.n, |r, c| kept[r].0[c]),
            DVector::from_iterator(kept.len(), kept.iter().map(|k| k.1)),
        )
    }

    /// The inequality rows `a x <= b` (over alpha) over beta, into rows
    /// `from..` of `out` and `out_b`, which must have room for them (their
    /// other rows are left as they are): every row kept, in order, so the
    /// working sets' indices hold.
    pub fn inequalities_into(
        &self,
        a: &SparseRows,
        from: usize,
        out: &mut DMatrix<f64>,
        out_b: &mut DVector<f64>,
    ) {
        let (mut row, mut size) = (vec![0.0; self.n], vec![0.0; self.n]);
        let mut touched = Vec::new();
        out.rows_mut(from, a.len()).fill(0.0);
        for r in 0..a.len() {
            self.row_into(a.row(r), &mut row, &mut size, &mut touched);
            for &j in &touched {
                out[(from + r, j)] = row[j];
                row[j] = 0.0;
            }
            out_b[from + r] = a.b[r] - self.offset_of(a.row(r)).0;
        }
    }

    /// The cost and equalities of `qp` (over alpha) over beta: `T^T H T`,
    /// `T^T g`, and `A_eq T` without the vanishing rows; `T`'s columns are
    /// scaled here so that `T^T H T` has a unit diagonal (`beta` are the
    /// junction states in those units from then on). The inequalities are
    /// left empty ([`Self::inequalities_into`] fills them per linearization).
    fn reduce(&mut self, qp: &DenseQp) -> DenseQp {
        let na = self.rows.len();
        // H T, then T^T (H T).
        // H is block diagonal but for a few couplings: its columns' nonzeros.
        let mut ht = DMatrix::<f64>::zeros(na, self.n);
        let mut column: Vec<(usize, f64)> = Vec::with_capacity(na);
        for (i, row) in self.rows.iter().enumerate() {
            column.clear();
            column.extend(
                qp.hessian
                    .column(i)
                    .iter()
                    .enumerate()
                    .filter(|(_, h)| **h != 0.0)
                    .map(|(r, h)| (r, *h)),
            );
            for &(j, w) in row {
                for &(r, h) in &column {
                    ht[(r, j)] += h * w;
                }
            }
        }
        let mut hessian = DMatrix::<f64>::zeros(self.n, self.n);
        for c in 0..self.n {
            for (i, &v) in ht.column(c).iter().enumerate() {
                if v == 0.0 {
                    continue;
                }
                for &(j, w) in &self.rows[i] {
                    hessian[(j, c)] += w * v;
                }
            }
        }
        // Symmetric to rounding; made exactly so for the Cholesky factor.
        let mut hessian = (&hessian + hessian.transpose()) * 0.5;
        // Each state scaled to a unit diagonal: a 20 ms arc ties its two
        // ends' positions with a stiffness of order 1/T^5 against the other
        // states' few hundred, and the Cholesky factor's pivot test, relative
        // to the largest diagonal, took the unscaled Hessian for a
        // semi-definite one.
        let scale: Vec<f64> = (0..self.n)
            .map(|j| {
                let d = hessian[(j, j)];
                if d > 0.0 && d.is_finite() {
                    1.0 / d.sqrt()
                } else {
                    1.0
                }
            })
            .collect();
        for c in 0..self.n {
            for r in 0..self.n {
                hessian[(r, c)] *= scale[r] * scale[c];
            }
        }
        for row in &mut self.rows {
            for (j, w) in row.iter_mut() {
                *w *= scale[*j];
            }
        }
        // T^T (g + H offset).
        let shifted = &qp.gradient + &qp.hessian * DVector::from_column_slice(&self.offset);
        let mut gradient = DVector::zeros(self.n);
        for (i, row) in self.rows.iter().enumerate() {
            for &(j, w) in row {
                gradient[j] += w * shifted[i];
            }
        }
        let (a_eq, b_eq) = self.equalities(&SparseRows::of_dense(&qp.a_eq, &qp.b_eq));
        DenseQp {
            hessian,
            gradient,
            a_eq,
            b_eq,
            a_in: DMatrix::zeros(0, self.n),
            b_in: DVector::zeros(0),
        }
    }
}
