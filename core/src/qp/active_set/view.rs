//! The borrowed form of a problem the solver reads, and its input checks.

use crate::qp::{DenseQp, QpError};

/// A QP in borrowed, packed column-major slices (leading dimension = rows), so a
/// caller can keep its problem in reused buffers of any capacity:
/// `min 1/2 x^T H x + g^T x  s.t.  A_eq x = b_eq,  A_in x <= b_in`.
#[derive(Clone, Copy, Debug)]
pub struct QpView<'a> {
    pub n: usize,
    pub m_eq: usize,
    pub m_in: usize,
    /// `n x n`.
    pub hessian: &'a [f64],
    pub gradient: &'a [f64],
    /// `m_eq x n`.
    pub a_eq: &'a [f64],
    pub b_eq: &'a [f64],
    /// `m_in x n`.
    pub a_in: &'a [f64],
    pub b_in: &'a [f64],
}

impl<'a> QpView<'a> {
    /// The view of a [`DenseQp`] (its matrices are packed column-major already).
    pub fn of(p: &'a DenseQp) -> Result<Self, QpError> {
        p.check_shapes()?;
        Ok(Self {
            n: p.n(),
            m_eq: p.b_eq.len(),
            m_in: p.b_in.len(),
            hessian: p.hessian.as_slice(),
            gradient: p.gradient.as_slice(),
            a_eq: p.a_eq.as_slice(),
            b_eq: p.b_eq.as_slice(),
            a_in: p.a_in.as_slice(),
            b_in: p.b_in.as_slice(),
        })
    }
}

pub(super) fn check(p: &QpView<'_>) -> Result<(), QpError> {
    let (n, meq, min) = (p.n, p.m_eq, p.m_in);
    let shapes_ok = p.hessian.len() == n * n
        && p.gradient.len() == n
        && p.a_eq.len() == meq * n
        && p.b_eq.len() == meq
        && p.a_in.len() == min * n
        && p.b_in.len() == min;
    if !shapes_ok {
        return Err(QpError::InvalidInput("dimensions do not match".into()));
    }
    // v * 0 is NaN exactly for non-finite v: a vectorizable test (independent lanes).
    let finite = |s: &[f64]| {
        let mut acc = [0.0f64; 8];
        let chunks = s.chunks_exact(8);
        let tail = chunks.remainder().iter().fold(0.0, |a, v| a + v * 0.0);
        for c in chunks {
            for (a, v) in acc.iter_mut().zip(c) {
                *a += v * 0.0;
            }
        }
        acc.iter().sum::<f64>() + tail == 0.0
    };
    if !(finite(p.hessian)
        && finite(p.gradient)
        && finite(p.a_eq)
        && finite(p.b_eq)
        && finite(p.a_in)
        && finite(p.b_in))
    {
        return Err(QpError::InvalidInput(
            "non-finite number in the problem".into(),
        ));
    }
    Ok(())
}
