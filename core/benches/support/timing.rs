//! The benchmarks' clock (included with `#[path]`): calls timed in batches,
//! one clock read per batch, reported as per-call percentiles.
#![allow(dead_code)]

use std::time::Instant;

/// The `p` quantile (0..1) of `sorted`, the nearest sample.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

/// Calls `f(i)` `warmup` times, then times `samples` batches of `batch`
/// calls (`i` counting on); returns the per-call (median, p99) in us.
pub fn time_batched<F: FnMut(usize)>(
    warmup: usize,
    samples: usize,
    batch: usize,
    mut f: F,
) -> (f64, f64) {
    for i in 0..warmup {
        f(i);
    }
    let mut per_call = Vec::with_capacity(samples);
    for s in 0..samples {
        let t = Instant::now();
        for k in 0..batch {
            f(s * batch + k);
        }
        per_call.push(t.elapsed().as_secs_f64() * 1e6 / batch as f64);
    }
    per_call.sort_by(f64::total_cmp);
    (percentile(&per_call, 0.5), percentile(&per_call, 0.99))
}
