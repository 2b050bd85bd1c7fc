//! Random dense QPs, the same for the active-set solver's tests and the QP
//! benchmark (included with `#[path]` beside `rng.rs`).
#![allow(dead_code)]

use nalgebra::{DMatrix, DVector};
use quadcore::qp::DenseQp;

use super::rng::SplitMix64;

/// Matrices and vectors with entries uniform in [-1, 1).
pub trait RandomMatrices {
    fn matrix(&mut self, r: usize, c: usize) -> DMatrix<f64>;
    fn vector(&mut self, n: usize) -> DVector<f64>;
}

impl RandomMatrices for SplitMix64 {
    fn matrix(&mut self, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| self.sym())
    }

    fn vector(&mut self, n: usize) -> DVector<f64> {
        DVector::from_fn(n, |_, _| self.sym())
    }
}

/// A random feasible QP in `n` variables: the Hessian `hessian(M)` of a
/// random `n x n` matrix `M`, a feasible point `x0` that meets the
/// equalities, and inequalities `b_in = a_in x0 + margin` with a third of
/// the margins zero (active at `x0`).
pub fn feasible_qp(
    rng: &mut SplitMix64,
    n: usize,
    m_eq: usize,
    m_in: usize,
    hessian: impl FnOnce(DMatrix<f64>) -> DMatrix<f64>,
) -> DenseQp {
    let m = rng.matrix(n, n);
    let mut qp = DenseQp::new(n);
    qp.hessian = hessian(m);
    qp.gradient = rng.vector(n) * 3.0;
    let x0 = rng.vector(n);
    qp.a_eq = rng.matrix(m_eq, n);
    qp.b_eq = &qp.a_eq * &x0;
    qp.a_in = rng.matrix(m_in, n);
    let margins = DVector::from_fn(m_in, |_, _| {
        if rng.uniform() < 0.33 {
            0.0
        } else {
            rng.uniform()
        }
    });
    qp.b_in = &qp.a_in * &x0 + margins;
    qp
}
