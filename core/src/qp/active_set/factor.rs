//! The Hessian's factor `J0 = L^-T` that every solve starts from: a Cholesky
//! `H = L L^T`, regularized to `H + rho I` when `H` is only semi-definite
//! (see the parent module's doc), and the triangular inverse.

use nalgebra::DMatrix;

use super::ActiveSetSettings;
use crate::math::axpy;
use crate::qp::QpError;

/// Relative Cholesky pivot below which `H` is treated as semi-definite.
const PIVOT_TOLERANCE: f64 = 1e-12;

/// `J0 = L^-T` for `H = L L^T` (or `H + rho I = L L^T`), reusable across solves with
/// the same Hessian (the whole-body controller's levels, for example).
#[derive(Clone, Debug)]
pub struct HessianFactor {
    pub(super) n: usize,
    /// `L^-T`, column-major with stride `n` (upper triangular).
    pub(super) j0: Vec<f64>,
    /// Cholesky scratch.
    l: Vec<f64>,
    /// Substitution scratch.
    y: Vec<f64>,
    pub(super) rho: f64,
}

impl HessianFactor {
    /// An empty factor with room for `n` variables (factor it with [`Self::factor`]).
    pub fn new(n: usize) -> Self {
        Self {
            n: 0,
            j0: vec![0.0; n * n],
            l: vec![0.0; n * n],
            y: vec![0.0; n],
            rho: 0.0,
        }
    }

    /// Factors `hessian` (see the module doc for the regularization).
    pub fn from_hessian(
        hessian: &DMatrix<f64>,
        settings: &ActiveSetSettings,
    ) -> Result<Self, QpError> {
        let mut f = Self::new(hessian.nrows());
        f.factor(hessian, settings)?;
        Ok(f)
    }

    /// Refactors in place (allocation free when the size fits).
    pub fn factor(
        &mut self,
        hessian: &DMatrix<f64>,
        settings: &ActiveSetSettings,
    ) -> Result<(), QpError> {
        let n = hessian.nrows();
        if hessian.ncols() != n {
            return Err(QpError::InvalidInput("the Hessian is not square".into()));
        }
        self.factor_slice(hessian.as_slice(), n, settings)
    }

    /// [`Self::factor`] of an `n x n` Hessian packed column-major in `hessian`.
    pub fn factor_slice(
        &mut self,
        hessian: &[f64],
        n: usize,
        settings: &ActiveSetSettings,
    ) -> Result<(), QpError> {
        if hessian.len() != n * n {
            return Err(QpError::InvalidInput("the Hessian is not square".into()));
        }
        if !hessian.iter().all(|v| v.is_finite()) {
            return Err(QpError::InvalidInput(
                "non-finite number in the Hessian".into(),
            ));
        }
        self.factor_finite(hessian, n, settings)
    }

    /// [`Self::factor_slice`] of a Hessian known to be finite and `n x n`.
    pub(super) fn factor_finite(
        &mut self,
        hessian: &[f64],
        n: usize,
        settings: &ActiveSetSettings,
    ) -> Result<(), QpError> {
        self.reserve(n);
        self.n = n;
        let max_diag = (0..n).fold(0.0f64, |m, i| m.max(hessian[i + i * n].abs()));
        let scale = 1.0 + max_diag;
        let pivot_min = PIVOT_TOLERANCE * scale;
        self.rho = 0.0;
        if !cholesky(hessian, n, 0.0, pivot_min, &mut self.l[..n * n]) {
            self.rho = settings.regularization * scale;
            if self.rho.is_nan()
                || self.rho <= 0.0
                || !cholesky(hessian, n, self.rho, 0.0, &mut self.l[..n * n])
            {
                self.n = 0;
                return Err(QpError::InvalidInput(
                    "the Hessian is not positive semi-definite".into(),
                ));
            }
        }
        inverse_transpose(&self.l[..n * n], n, &mut self.j0[..n * n], &mut self.y);
        Ok(())
    }

    pub(super) fn reserve(&mut self, n: usize) {
        if self.j0.len() < n * n || self.y.len() < n {
            self.j0.resize(n * n, 0.0);
            self.l.resize(n * n, 0.0);
            self.y.resize(n, 0.0);
        }
    }

    /// Number of variables of the factored Hessian (0 before any factorization).
    pub fn n(&self) -> usize {
        self.n
    }

    /// The Tikhonov term added to the diagonal (0 for a positive definite `H`).
    pub fn regularization(&self) -> f64 {
        self.rho
    }
}

/// Lower Cholesky factor of `(H + H^T)/2 + rho I` into `l` (column-major, stride n).
fn cholesky(h: &[f64], n: usize, rho: f64, pivot_min: f64, l: &mut [f64]) -> bool {
    for c in 0..n {
        for r in c..n {
            l[r + c * n] = 0.5 * (h[r + c * n] + h[c + r * n]);
        }
        l[c + c * n] += rho;
    }
    for j in 0..n {
        let (left, right) = l.split_at_mut(j * n);
        let colj = &mut right[j..n];
        for k in 0..j {
            let colk = &left[k * n + j..k * n + n];
            let ljk = colk[0];
            if ljk != 0.0 {
                for (a, b) in colj.iter_mut().zip(colk) {
                    *a -= ljk * b;
                }
            }
        }
        let d = colj[0];
        if d.is_nan() || d <= pivot_min {
            return false;
        }
        let s = d.sqrt();
        colj[0] = s;
        let inv = 1.0 / s;
        for v in &mut colj[1..] {
            *v *= inv;
        }
    }
    true
}

/// `j = L^-T` (upper triangular, column-major) from the lower factor `l`. Column
/// `i` of `L^-T` is row `i` of `L^-1`, which row-oriented forward substitution
/// builds from the columns before it: `(e_i - sum_{k<i} L_ik col_k) / L_ii`
/// (contiguous axpys and writes; `y` holds the reciprocal diagonal).
fn inverse_transpose(l: &[f64], n: usize, j: &mut [f64], y: &mut [f64]) {
    for (i, yi) in y[..n].iter_mut().enumerate() {
        *yi = 1.0 / l[i + i * n];
    }
    for i in 0..n {
        let (prev, cur) = j.split_at_mut(i * n);
        let col = &mut cur[..n];
        col.fill(0.0);
        let inv = y[i];
        col[i] = inv;
        for k in 0..i {
            let lik = l[i + k * n];
            if lik != 0.0 {
                axpy(-lik * inv, &prev[k * n..k * n + k + 1], &mut col[..k + 1]);
            }
        }
    }
}
