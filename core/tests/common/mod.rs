//! Shared helpers of the core's integration tests.
#![allow(dead_code)]

use quadcore::model::default_robot::default_robot;
use quadcore::model::Quadruped;

#[path = "../support/rng.rs"]
mod rng;

/// Deterministic generator in [-1, 1) (xorshift), identical on every platform.
pub struct Rng(rng::XorShift);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(rng::XorShift(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1))
    }
    pub fn next(&mut self) -> f64 {
        self.0.next()
    }
    pub fn below(&mut self, n: usize) -> usize {
        (((self.next() + 1.0) * 0.5) * n as f64) as usize % n.max(1)
    }
    pub fn vec(&mut self, n: usize, scale: f64) -> Vec<f64> {
        (0..n).map(|_| scale * self.next()).collect()
    }
    /// A random configuration with a unit quaternion.
    pub fn config(&mut self, nq: usize) -> Vec<f64> {
        let mut q = self.vec(nq, 1.0);
        let n = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
        q[3..7].iter_mut().for_each(|x| *x /= n);
        q
    }
}

pub fn robot() -> Quadruped {
    default_robot()
}

pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// A minimal URDF: a base box and optional extra XML.
pub fn urdf_with(body: &str) -> String {
    format!(
        r#"<?xml version="1.0"?>
<robot name="t">
  <link name="base">
    <inertial><origin xyz="0 0 0"/><mass value="5"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.25"/></inertial>
  </link>
{body}
</robot>"#
    )
}
