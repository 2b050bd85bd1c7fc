//! A primal-dual active-set method on the sparse KKT system of a
//! [`SparseQp`] (docs/ALGORITHMS.md 10.6), for a sequence of similar
//! problems: the working set a problem ends with starts the next one.
//!
//! Each iteration holds a working set `W` of the inequalities as equalities
//! and solves one quasidefinite system
//!
//! ```text
//! [ H + dI   A_eq^T   A_W^T ] [x  ]   [ -g   ]
//! [ A_eq     -eI      0     ] [y_e] = [ b_eq ]
//! [ A_W      0        -eI   ] [y_W]   [ b_W  ]
//! ```
//!
//! with clarabel's sparse LDL (QDLDL), refined against the unregularized
//! system. The rows outside `W` stay in the matrix with their entries zeroed
//! and `-1` on the diagonal (so their multipliers are exactly 0): the
//! sparsity pattern, and with it the ordering and the symbolic factor, is
//! the same for every working set, and a change of `W` is a numeric
//! refactorization. The next working set keeps the rows whose multipliers
//! are positive and adds the rows the solution violates (Hintermueller, Ito
//! and Kunisch's semismooth Newton step), adding only the clearly violated
//! ones; from a nearly right working set this ends in one to six
//! factorizations, where an interior-point method needs fifteen or more.
//! Where the set does not settle, clarabel solves the problem, so the
//! answer never depends on the method converging.

use clarabel::algebra::CscMatrix;
use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettingsBuilder};

use super::{solve_sparse, QpError, QpSettings, SparseQp};

/// How the active-set iterations run and when they stop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SparseActiveSetSettings {
    /// Factorizations before clarabel takes over.
    pub max_iterations: u32,
    /// Clarabel takes over once this many iterations in a row have moved
    /// no fewer rows than the fewest before them.
    pub patience: u32,
    /// Each iteration adds only the rows whose violation, relative to its
    /// size, is at least this share of the largest violation or negative
    /// multiplier: 0 is Hintermueller, Ito and Kunisch's full step.
    pub step_share: f64,
    /// A row outside `W` counts as violated beyond `tolerance (1 + |b| +
    /// sum |a x|)`; a row in `W` is dropped when its multiplier is below
    /// `-tolerance (1 + max |y_W|)`.
    pub tolerance: f64,
    /// `d` and `e` above, on the scaled problem (unit Hessian diagonal,
    /// rows of unit largest entry).
    pub regularization: f64,
    /// At most this many refining solves against the unregularized system
    /// after each factorization (they stop once the residual stalls).
    pub refinement_steps: u32,
}

impl Default for SparseActiveSetSettings {
    fn default() -> Self {
        Self {
            max_iterations: 20,
            patience: 4,
            step_share: 0.3,
            tolerance: 1e-11,
            regularization: 1e-10,
            refinement_steps: 4,
        }
    }
}

/// The solution and the working set it ended with.
#[derive(Clone, Debug, PartialEq)]
pub struct WarmSolution {
    pub x: Vec<f64>,
    /// Per inequality row: whether it ended in the working set (held as an
    /// equality); the next problem's warm start.
    pub active: Vec<bool>,
    /// Factorizations, or clarabel's iterations where it solved the problem.
    pub iterations: u32,
    /// The working set did not settle and clarabel solved the problem.
    pub fell_back: bool,
}

/// Rows of a sparse matrix, each sorted by column with repeats summed.
#[derive(Clone)]
struct Rows {
    start: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
}

impl Rows {
    /// From `(row, column, value)` entries in any order: bucketed by row
    /// (the problems add theirs row by row, a few entries each), each row's
    /// few entries then sorted by column.
    fn of(rows: usize, entries: &[(usize, usize, f64)]) -> Self {
        let mut start = vec![0usize; rows + 1];
        for &(r, _, _) in entries {
            start[r + 1] += 1;
        }
        for r in 0..rows {
            start[r + 1] += start[r];
        }
        let mut next = start.clone();
        let mut bucket = vec![(0usize, 0.0f64); entries.len()];
        for &(r, c, v) in entries {
            bucket[next[r]] = (c, v);
            next[r] += 1;
        }
        let (mut col, mut val) = (
            Vec::with_capacity(entries.len()),
            Vec::with_capacity(entries.len()),
        );
        let mut merged = Vec::with_capacity(rows + 1);
        merged.push(0);
        for r in 0..rows {
            let row = &mut bucket[start[r]..start[r + 1]];
            row.sort_unstable_by_key(|e| e.0);
            for &(c, v) in row.iter() {
                if col.len() > merged[r] && col.last() == Some(&c) {
                    if let Some(last) = val.last_mut() {
                        *last += v;
                    }
                } else {
                    col.push(c);
                    val.push(v);
                }
            }
            merged.push(col.len());
        }
        Self {
            start: merged,
            col,
            val,
        }
    }

    fn len(&self) -> usize {
        self.start.len() - 1
    }

    fn row(&self, r: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let span = self.start[r]..self.start[r + 1];
        self.col[span.clone()]
            .iter()
            .copied()
            .zip(self.val[span].iter().copied())
    }

    fn dot(&self, r: usize, x: &[f64]) -> f64 {
        self.row(r).map(|(c, v)| v * x[c]).sum()
    }

    fn abs_dot(&self, r: usize, x: &[f64]) -> f64 {
        self.row(r).map(|(c, v)| (v * x[c]).abs()).sum()
    }

    /// `a_r x - b_r` relative to the row's size at `x`.
    fn relative_slack(&self, b: &[f64], r: usize, x: &[f64]) -> f64 {
        (self.dot(r, x) - b[r]) / (1.0 + b[r].abs() + self.abs_dot(r, x))
    }

    /// Each column `c` times `scale[c]`, each row then divided by its
    /// largest entry (an empty row left as it is), with `b`.
    fn equilibrate(&mut self, scale: &[f64], b: &mut [f64]) {
        for (r, b) in b.iter_mut().enumerate().take(self.len()) {
            let span = self.start[r]..self.start[r + 1];
            let mut big = 0.0f64;
            for k in span.clone() {
                self.val[k] *= scale[self.col[k]];
                big = big.max(self.val[k].abs());
            }
            if big > 0.0 {
                let w = 1.0 / big;
                self.val[span].iter_mut().for_each(|v| *v *= w);
                *b *= w;
            }
        }
    }
}

/// The problem with its variables scaled to unit Hessian diagonal
/// (`x = S x~`) and its rows to unit largest entry: a horizon's QP mixes
/// states weighed in the 1e4s with forces weighed in the 1e-6s, and one
/// regularization for all of them would either not regularize the first or
/// swamp the second. Slacks are tested on the original rows.
struct Scaled {
    n: usize,
    /// `S`: `x = S x~`.
    scale: Vec<f64>,
    /// The Hessian's upper triangle, repeats summed, scaled.
    hessian: Vec<(usize, usize, f64)>,
    gradient: Vec<f64>,
    eq: Rows,
    b_eq: Vec<f64>,
    ineq: Rows,
    b_in: Vec<f64>,
    /// The inequalities as given, for the slack tests.
    ineq_original: Rows,
    b_in_original: Vec<f64>,
}

impl Scaled {
    fn of(p: &SparseQp) -> Self {
        let n = p.n;
        // The upper triangle by columns: as rows of the transpose.
        let by_column: Vec<(usize, usize, f64)> = p
            .hessian
            .iter()
            .map(|&(r, c, v)| if r > c { (r, c, v) } else { (c, r, v) })
            .collect();
        let columns = Rows::of(n, &by_column);
        let mut hessian: Vec<(usize, usize, f64)> = Vec::with_capacity(columns.col.len());
        for c in 0..n {
            hessian.extend(columns.row(c).map(|(r, v)| (r, c, v)));
        }
        let mut scale = vec![1.0; n];
        for &(r, c, v) in &hessian {
            if r == c && v > 0.0 {
                scale[r] = 1.0 / v.sqrt();
            }
        }
        for e in &mut hessian {
            e.2 *= scale[e.0] * scale[e.1];
        }
        let gradient = p.gradient.iter().zip(&scale).map(|(g, s)| g * s).collect();
        let (meq, min) = (p.b_eq.len(), p.b_in.len());
        let ineq_original = Rows::of(min, &p.a_in);
        let mut eq = Rows::of(meq, &p.a_eq);
        let mut ineq = ineq_original.clone();
        let mut b_eq = p.b_eq.clone();
        let mut b_in = p.b_in.clone();
        eq.equilibrate(&scale, &mut b_eq);
        ineq.equilibrate(&scale, &mut b_in);
        Self {
            n,
            scale,
            hessian,
            gradient,
            eq,
            b_eq,
            ineq,
            b_in,
            ineq_original,
            b_in_original: p.b_in.clone(),
        }
    }

    fn unscaled(&self, x: &[f64]) -> Vec<f64> {
        x.iter().zip(&self.scale).map(|(x, s)| x * s).collect()
    }
}

/// The KKT matrix (upper triangle, compressed columns) and where each
/// inequality row's entries and diagonal sit in its values.
struct Kkt {
    matrix: CscMatrix<f64>,
    /// Per inequality: its entries' value positions; its diagonal follows them.
    inequality_span: Vec<(usize, usize)>,
    eps: f64,
}

impl Kkt {
    fn build(p: &Scaled, active: &[bool], eps: f64) -> Self {
        let n = p.n;
        let (meq, min) = (p.b_eq.len(), p.b_in.len());
        let dim = n + meq + min;
        let capacity = p.hessian.len() + n + p.eq.col.len() + p.ineq.col.len() + meq + min;
        let mut colptr = Vec::with_capacity(dim + 1);
        let mut rowval = Vec::with_capacity(capacity);
        let mut nzval = Vec::with_capacity(capacity);
        colptr.push(0);
        let mut k = 0;
        for c in 0..n {
            let mut diagonal = false;
            while k < p.hessian.len() && p.hessian[k].1 == c {
                let (r, _, v) = p.hessian[k];
                rowval.push(r);
                nzval.push(if r == c { v + eps } else { v });
                diagonal |= r == c;
                k += 1;
            }
            if !diagonal {
                rowval.push(c);
                nzval.push(eps);
            }
            colptr.push(rowval.len());
        }
        for r in 0..meq {
            for (c, v) in p.eq.row(r) {
                rowval.push(c);
                nzval.push(v);
            }
            rowval.push(n + r);
            nzval.push(-eps);
            colptr.push(rowval.len());
        }
        let mut inequality_span = Vec::with_capacity(min);
        for (i, &on) in active.iter().enumerate() {
            let from = rowval.len();
            for (c, v) in p.ineq.row(i) {
                rowval.push(c);
                nzval.push(if on { v } else { 0.0 });
            }
            inequality_span.push((from, rowval.len()));
            rowval.push(n + meq + i);
            nzval.push(if on { -eps } else { -1.0 });
            colptr.push(rowval.len());
        }
        Self {
            matrix: CscMatrix::new(dim, dim, colptr, rowval, nzval),
            inequality_span,
            eps,
        }
    }

    /// The values of inequality `i`'s column for `on` (in `W`) or not.
    fn set_row(
        &self,
        p: &Scaled,
        i: usize,
        on: bool,
        indices: &mut Vec<usize>,
        values: &mut Vec<f64>,
    ) {
        let (from, to) = self.inequality_span[i];
        for (k, (_, v)) in (from..to).zip(p.ineq.row(i)) {
            indices.push(k);
            values.push(if on { v } else { 0.0 });
        }
        indices.push(to);
        values.push(if on { -self.eps } else { -1.0 });
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// `rhs - K z` for the unregularized KKT system of working set `active`.
fn residual(p: &Scaled, active: &[bool], z: &[f64], r: &mut [f64]) {
    let n = p.n;
    let meq = p.b_eq.len();
    let (x, y) = z.split_at(n);
    r[..n]
        .iter_mut()
        .zip(&p.gradient)
        .for_each(|(r, g)| *r = -g);
    for &(i, j, v) in &p.hessian {
        r[i] -= v * x[j];
        if i != j {
            r[j] -= v * x[i];
        }
    }
    for row in 0..meq {
        let yr = y[row];
        for (c, v) in p.eq.row(row) {
            r[c] -= v * yr;
        }
        r[n + row] = p.b_eq[row] - p.eq.dot(row, x);
    }
    for (i, &on) in active.iter().enumerate() {
        let yi = y[meq + i];
        if on {
            for (c, v) in p.ineq.row(i) {
                r[c] -= v * yi;
            }
            r[n + meq + i] = p.b_in[i] - p.ineq.dot(i, x);
        } else {
            r[n + meq + i] = yi;
        }
    }
}

/// How closely the rows held as equalities must hold at the end, relative
/// to their size: far above the refined solve's error, far below a
/// regularized compromise between rows that contradict each other.
const CONSISTENT: f64 = 1e-6;

/// The inequality rows of `problem` that `x` (an interior-point solution)
/// meets to within 1e-6 of their size: the working set to start the next
/// problem of a sequence from.
pub fn tight_rows(problem: &SparseQp, x: &[f64]) -> Vec<bool> {
    tight(
        &Rows::of(problem.b_in.len(), &problem.a_in),
        &problem.b_in,
        x,
    )
}

/// [`tight_rows`] of rows already gathered.
fn tight(rows: &Rows, b: &[f64], x: &[f64]) -> Vec<bool> {
    (0..rows.len())
        .map(|i| rows.relative_slack(b, i, x) > -1e-6)
        .collect()
}

/// Solves `problem` from the working set `warm` (one flag per inequality
/// row; shorter or empty: the missing rows start outside it). `order`
/// gives the elimination order of the KKT system: a key per variable, then
/// per equality row, then per inequality row, eliminated by increasing key
/// (ties in that order). A horizon's stages in time order make the factor a
/// Riccati recursion's; empty: an approximate minimum degree ordering.
pub fn solve_sparse_warm(
    problem: &SparseQp,
    warm: &[bool],
    order: &[u32],
    settings: &SparseActiveSetSettings,
) -> Result<WarmSolution, QpError> {
    problem.check()?;
    let dim = problem.n + problem.b_eq.len() + problem.b_in.len();
    if !order.is_empty() && order.len() != dim {
        return Err(QpError::InvalidInput(format!(
            "{} ordering keys for a KKT system of {dim}",
            order.len()
        )));
    }
    let min = problem.b_in.len();
    let mut active: Vec<bool> = (0..min)
        .map(|i| warm.get(i).copied().unwrap_or(false))
        .collect();
    let scaled = Scaled::of(problem);
    if let Some((x, iterations)) = active_set_iterations(&scaled, &mut active, order, settings) {
        return Ok(WarmSolution {
            x,
            active,
            iterations,
            fell_back: false,
        });
    }
    let sol = solve_sparse(problem, &QpSettings::default())?;
    let x: Vec<f64> = sol.x.iter().copied().collect();
    let active = tight(&scaled.ineq_original, &problem.b_in, &x);
    Ok(WarmSolution {
        x,
        active,
        iterations: sol.iterations,
        fell_back: true,
    })
}

/// The indices sorted by their keys, ties in index order (bucketed: the
/// keys are a horizon's few stages): the permutation QDLDL eliminates in.
fn permutation_of(order: &[u32]) -> Vec<usize> {
    let keys = order.iter().copied().max().map_or(0, |k| k as usize + 1);
    let mut start = vec![0usize; keys + 1];
    for &k in order {
        start[k as usize + 1] += 1;
    }
    for k in 0..keys {
        start[k + 1] += start[k];
    }
    let mut perm = vec![0usize; order.len()];
    for (i, &k) in order.iter().enumerate() {
        perm[start[k as usize]] = i;
        start[k as usize] += 1;
    }
    perm
}

/// The iterations from `active`; `None` where they do not settle within
/// the settings' count or the factorization fails.
fn active_set_iterations(
    p: &Scaled,
    active: &mut [bool],
    order: &[u32],
    s: &SparseActiveSetSettings,
) -> Option<(Vec<f64>, u32)> {
    let n = p.n;
    let (meq, min) = (p.b_eq.len(), p.b_in.len());
    let dim = n + meq + min;
    let kkt = Kkt::build(p, active, s.regularization);
    let signs: Vec<i8> = (0..dim).map(|i| if i < n { 1 } else { -1 }).collect();
    let mut builder = QDLDLSettingsBuilder::default();
    builder.Dsigns(signs);
    if !order.is_empty() {
        builder.perm(permutation_of(order));
    }
    let opts = builder.build().ok()?;
    let mut ldl = QDLDLFactorisation::new(&kkt.matrix, Some(opts)).ok()?;
    let (mut z, mut r) = (vec![0.0; dim], vec![0.0; dim]);
    let (mut indices, mut values) = (Vec::new(), Vec::new());
    let (mut add, mut drop) = (Vec::new(), Vec::new());
    let (b_eq, b_in) = (&p.b_eq, &p.b_in);
    let mut fewest = (usize::MAX, 0);
    for iteration in 1..=s.max_iterations {
        // Solve from zero (the residual of z = 0 is the right-hand side),
        // then refine until the residual is at rounding level or stalls:
        // rows held as equalities that are nearly dependent (a pyramid's
        // four faces at a zero force) leave the regularized solve's first
        // answer off by the regularization times their multipliers.
        z.iter_mut().for_each(|v| *v = 0.0);
        residual(p, active, &z, &mut r);
        let size = max_abs(&r);
        let mut last = size;
        for _ in 0..=s.refinement_steps {
            ldl.solve(&mut r);
            z.iter_mut().zip(&r).for_each(|(zi, ri)| *zi += ri);
            residual(p, active, &z, &mut r);
            let now = max_abs(&r);
            if now <= 1e-13 * (1.0 + size) || now > 0.5 * last {
                break;
            }
            last = now;
        }
        if z.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let (xs, y) = z.split_at(n);
        let x = p.unscaled(xs);
        let y_in = &y[meq..];
        let y_scale = 1.0
            + (0..min)
                .filter(|&i| active[i])
                .fold(0.0f64, |m, i| m.max(y_in[i].abs()));
        add.clear();
        drop.clear();
        for i in 0..min {
            if active[i] {
                let excess = -y_in[i] / y_scale;
                if excess > s.tolerance {
                    drop.push((i, excess));
                }
            } else {
                let excess = p.ineq_original.relative_slack(&p.b_in_original, i, &x);
                if excess > s.tolerance {
                    add.push((i, excess));
                }
            }
        }
        if add.is_empty() && drop.is_empty() {
            // A working set whose rows cannot all hold (the problem is
            // infeasible) still factors, regularized, to a compromise that
            // meets none of them: clarabel then says why.
            let consistent = (0..meq).all(|r| p.eq.relative_slack(b_eq, r, xs).abs() <= CONSISTENT)
                && (0..min)
                    .all(|i| !active[i] || p.ineq.relative_slack(b_in, i, xs).abs() <= CONSISTENT);
            return consistent.then_some((x, iteration));
        }
        // The method converges where it starts near the answer; far from
        // it, it can swap the same rows in and out for ever. Once the
        // number of rows it moves has not reached a new low for `patience`
        // iterations, clarabel is cheaper.
        let moves = add.len() + drop.len();
        if moves < fewest.0 {
            fewest = (moves, iteration);
        } else if iteration - fewest.1 >= s.patience {
            return None;
        }
        // Only the clearly violated rows join: a full step swaps the rows
        // that are barely wrong back and forth (the gallop's single feet
        // never settled that way; 17 of the tests' 80 random starts fell
        // back to clarabel, 9 with this). Every row with a negative
        // multiplier leaves: held back too, the pace took 5 factorizations
        // instead of 3 and the gallop 15 instead of 10.
        let big = add
            .iter()
            .chain(drop.iter())
            .fold(0.0f64, |m, e| m.max(e.1));
        add.retain(|e| e.1 >= s.step_share * big);
        indices.clear();
        values.clear();
        for &(i, _) in add.iter().chain(drop.iter()) {
            active[i] = !active[i];
            kkt.set_row(p, i, active[i], &mut indices, &mut values);
        }
        ldl.update_values(&indices, &values);
        ldl.refactor().ok()?;
    }
    None
}
