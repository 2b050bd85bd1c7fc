//! The cross-entropy method over the unit cube (docs/ALGORITHMS.md 11.2):
//! a diagonal Gaussian proposes a generation, the best share of it (the
//! elite) gives the next mean and spread.
//!
//! Chosen over CMA-ES because the search space is small (at most 8 timings),
//! each sample costs seconds of simulation, and most of the signal is
//! pass/fail: the elite's mean moves the search toward what walks, and the
//! spread floor keeps it looking around. Everything is seeded: the same seed
//! and the same scores give the same proposals, which is what lets a
//! resumed or distributed search replay the generations it already ran.

use crate::sim::NoiseRng;

/// Settings of the method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CemSettings {
    /// Spread of the first generation, per unit-cube coordinate.
    pub initial_std: f64,
    /// The spread never shrinks below this: a search that has found one
    /// walking gait keeps trying neighbours.
    pub min_std: f64,
    /// Share of a generation that is its elite (at least two samples).
    pub elite_share: f64,
    /// How much of the new mean and spread comes from the elite (the rest
    /// is the old), so one lucky generation does not collapse the search.
    pub smoothing: f64,
}

impl Default for CemSettings {
    fn default() -> Self {
        Self {
            initial_std: 0.3,
            min_std: 0.05,
            elite_share: 0.25,
            smoothing: 0.7,
        }
    }
}

/// The method's state: a mean and spread per coordinate, and its generator.
#[derive(Clone, Debug)]
pub struct Cem {
    pub settings: CemSettings,
    mean: Vec<f64>,
    std: Vec<f64>,
    rng: NoiseRng,
}

impl Cem {
    /// Starts at `start` (clamped into the unit cube).
    pub fn new(start: &[f64], seed: u64, settings: CemSettings) -> Self {
        Self {
            settings,
            mean: start.iter().map(|x| x.clamp(0.0, 1.0)).collect(),
            std: vec![settings.initial_std; start.len()],
            rng: NoiseRng::new(seed),
        }
    }

    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    pub fn std(&self) -> &[f64] {
        &self.std
    }

    /// `n` points drawn from the current Gaussian, each coordinate clamped
    /// into [0, 1].
    pub fn ask(&mut self, n: usize) -> Vec<Vec<f64>> {
        (0..n)
            .map(|_| {
                self.mean
                    .iter()
                    .zip(&self.std)
                    .map(|(m, s)| (m + s * self.rng.gaussian()).clamp(0.0, 1.0))
                    .collect()
            })
            .collect()
    }

    /// Moves the Gaussian toward the elite of a generation: `scored` holds
    /// each point with its objective, lower better; a NaN objective counts
    /// as the worst. Ties keep the generation's order, so the update is a
    /// function of the scores alone.
    pub fn tell(&mut self, scored: &[(Vec<f64>, f64)]) {
        if scored.is_empty() {
            return;
        }
        let mut order: Vec<usize> = (0..scored.len()).collect();
        let key = |i: usize| {
            let o = scored[i].1;
            if o.is_nan() {
                f64::INFINITY
            } else {
                o
            }
        };
        order.sort_by(|&a, &b| key(a).total_cmp(&key(b)));
        let elite = ((scored.len() as f64 * self.settings.elite_share).round() as usize)
            .clamp(2.min(scored.len()), scored.len());
        let a = self.settings.smoothing.clamp(0.0, 1.0);
        for k in 0..self.mean.len() {
            let xs = order[..elite].iter().map(|&i| scored[i].0[k]);
            let mean = xs.clone().sum::<f64>() / elite as f64;
            let var = xs.map(|x| (x - mean).powi(2)).sum::<f64>() / elite as f64;
            self.mean[k] = a * mean + (1.0 - a) * self.mean[k];
            self.std[k] = (a * var.sqrt() + (1.0 - a) * self.std[k]).max(self.settings.min_std);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a smooth bowl the method finds the minimum from a far start: the
    /// mechanics (elite selection, mean update) point the right way.
    #[test]
    fn finds_the_bottom_of_a_bowl() {
        let target = [0.8, 0.2, 0.6];
        let f = |x: &[f64]| {
            x.iter()
                .zip(&target)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
        };
        let mut cem = Cem::new(&[0.1, 0.9, 0.1], 7, CemSettings::default());
        for _ in 0..30 {
            let xs = cem.ask(16);
            let scored: Vec<_> = xs
                .into_iter()
                .map(|x| {
                    let y = f(&x);
                    (x, y)
                })
                .collect();
            cem.tell(&scored);
        }
        let err = f(cem.mean());
        assert!(err < 1e-3, "mean {:?} off by {err}", cem.mean());
    }

    #[test]
    fn the_same_seed_and_scores_propose_the_same_points() {
        let run = || {
            let mut cem = Cem::new(&[0.5, 0.5], 3, CemSettings::default());
            let mut all = Vec::new();
            for _ in 0..3 {
                let xs = cem.ask(4);
                let scored: Vec<_> = xs.iter().map(|x| (x.clone(), x[0] - x[1])).collect();
                cem.tell(&scored);
                all.extend(xs);
            }
            all
        };
        assert_eq!(run(), run());
        let other = {
            let mut cem = Cem::new(&[0.5, 0.5], 4, CemSettings::default());
            cem.ask(4)
        };
        assert_ne!(run()[..4].to_vec(), other);
    }
}
