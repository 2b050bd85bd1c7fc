//! Null spaces by a Householder QR with column pivoting (rank revealing),
//! in place in column-major buffers, and the one-shot [`null_space`].

use nalgebra::DMatrix;

use crate::math::{axpy, dot};

/// Columns `lo..hi` holding every nonzero of `row` (empty for a zero row).
#[inline]
pub(super) fn nonzero_span(row: &[f64]) -> (usize, usize) {
    let lo = row.iter().position(|v| *v != 0.0).unwrap_or(row.len());
    let hi = row.iter().rposition(|v| *v != 0.0).map_or(lo, |i| i + 1);
    (lo, hi)
}

/// Householder QR with column pivoting of the `rows x cols` column-major `a` in
/// place (LAPACK layout: `R` on and above the diagonal, the reflector vectors
/// below it with an implicit leading 1, factors in `tau`, column order in
/// `perm`). Stops at the first pivot with norm at most `tol * |R_00|`; returns
/// the rank.
pub(super) fn pivoted_qr(
    a: &mut [f64],
    rows: usize,
    cols: usize,
    tau: &mut [f64],
    perm: &mut [usize],
    norms: &mut [f64],
    tol: f64,
) -> usize {
    for (c, p) in perm[..cols].iter_mut().enumerate() {
        *p = c;
    }
    let steps = rows.min(cols);
    let mut r00 = 0.0;
    // Squared norms of the remaining parts of the columns, downdated after each
    // step and recomputed where cancellation has eaten their accuracy.
    for c in 0..cols {
        let col = &a[c * rows..(c + 1) * rows];
        norms[c] = dot(col, col);
    }
    for j in 0..steps {
        let mut best = j;
        let mut best_norm = -1.0;
        for (c, &nc) in norms.iter().enumerate().take(cols).skip(j) {
            if nc > best_norm {
                best_norm = nc;
                best = c;
            }
        }
        // The pivot's norm exactly (the downdated value only chose it).
        let col = &a[best * rows + j..(best + 1) * rows];
        let exact = dot(col, col);
        norms[best] = exact;
        best_norm = exact;
        let norm = best_norm.max(0.0).sqrt();
        if j == 0 {
            r00 = norm;
        }
        if norm <= tol * r00 || norm == 0.0 {
            return j;
        }
        if best != j {
            for i in 0..rows {
                a.swap(i + j * rows, i + best * rows);
            }
            perm.swap(j, best);
            norms.swap(j, best);
        }
        let (left, right) = a.split_at_mut((j + 1) * rows);
        let col = &mut left[j * rows + j..];
        let alpha = col[0];
        let beta = if alpha >= 0.0 { -norm } else { norm };
        let v0 = alpha - beta;
        let inv = 1.0 / v0;
        for v in &mut col[1..] {
            *v *= inv;
        }
        tau[j] = (beta - alpha) / beta;
        col[0] = beta;
        let v = &col[1..];
        let t = tau[j];
        for c in j + 1..cols {
            let cc = &mut right[(c - j - 1) * rows + j..(c - j) * rows];
            let w = cc[0] + dot(v, &cc[1..]);
            if w != 0.0 {
                cc[0] -= t * w;
                axpy(-t * w, v, &mut cc[1..]);
            }
            // Row j leaves the remaining part.
            let left = norms[c] - cc[0] * cc[0];
            norms[c] = if left > 1e-8 * norms[c] {
                left
            } else {
                dot(&cc[1..], &cc[1..])
            };
        }
    }
    steps
}

/// `y <- H_j y` for the reflector stored in column `col` (below row j) of a QR.
#[inline]
pub(super) fn apply_reflector(col: &[f64], j: usize, tau: f64, y: &mut [f64]) {
    let v = &col[j + 1..];
    let w = y[j] + dot(v, &y[j + 1..]);
    if w != 0.0 {
        y[j] -= tau * w;
        axpy(-tau * w, v, &mut y[j + 1..]);
    }
}

/// `Q[:, rank..]` (`rows x (rows - rank)`, column-major) of a QR from [`pivoted_qr`].
pub(super) fn null_basis(a: &[f64], rows: usize, rank: usize, tau: &[f64], out: &mut [f64]) {
    let kn = rows - rank;
    out[..rows * kn].fill(0.0);
    for c in 0..kn {
        let y = &mut out[c * rows..(c + 1) * rows];
        y[rank + c] = 1.0;
        // Q e = H_0 ... H_{rank-1} e; H_j touches rows j.. only.
        for j in (0..rank).rev() {
            apply_reflector(&a[j * rows..(j + 1) * rows], j, tau[j], y);
        }
    }
}

/// Orthonormal basis of the null space of `a` (rows x k), by a Householder QR
/// with column pivoting of `a^T` (rank: pivots above `tol * |R_00|`).
pub fn null_space(a: &DMatrix<f64>, tol: f64) -> DMatrix<f64> {
    let (r, k) = a.shape();
    if r == 0 {
        return DMatrix::identity(k, k);
    }
    let mut at = a.transpose();
    let mut tau = vec![0.0; r.max(k)];
    let mut perm = vec![0; r.max(k)];
    let mut norms = vec![0.0; r.max(k)];
    let rank = pivoted_qr(
        at.as_mut_slice(),
        k,
        r,
        &mut tau,
        &mut perm,
        &mut norms,
        tol,
    );
    let mut z = DMatrix::zeros(k, k - rank);
    null_basis(at.as_slice(), k, rank, &tau, z.as_mut_slice());
    z
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn null_space_is_orthonormal_and_annihilated() {
        let a = DMatrix::from_row_slice(2, 4, &[1.0, 2.0, 0.0, -1.0, 0.0, 1.0, 1.0, 3.0]);
        let z = null_space(&a, 1e-9);
        assert_eq!(z.ncols(), 2);
        assert!((&a * &z).amax() < 1e-12);
        assert!((z.transpose() * &z - DMatrix::identity(2, 2)).amax() < 1e-12);
        // A rank-deficient task (a repeated row) removes only one dimension.
        let b = DMatrix::from_row_slice(2, 3, &[1.0, 1.0, 0.0, 2.0, 2.0, 0.0]);
        let zb = null_space(&b, 1e-9);
        assert_eq!(zb.ncols(), 2);
        assert!((&b * &zb).amax() < 1e-12);
        // A zero first row (the case an unpivoted QR gets wrong) and a wide matrix.
        let c = DMatrix::from_row_slice(2, 3, &[0.0, 0.0, 0.0, 0.0, 0.0, 2.0]);
        let zc = null_space(&c, 1e-9);
        assert_eq!(zc.ncols(), 2);
        assert!((&c * &zc).amax() < 1e-12);
        assert!((zc.transpose() * &zc - DMatrix::identity(2, 2)).amax() < 1e-12);
        let zero = DMatrix::<f64>::zeros(2, 3);
        assert_eq!(null_space(&zero, 1e-9).ncols(), 3);
        let full = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
        assert_eq!(null_space(&full, 1e-9).ncols(), 0);
    }
}
