//! Switching to a new plan [2-19]: continue it from the time whose CoM is closest
//! to the measured one, searched from the solver's computation time on.

use nalgebra::{Matrix3, Vector3};

use super::ComPlan;

/// `t* = argmin_{t >= t_c} ||p(t) - p_meas||_W^2` over `[t_c, t_c + window]`
/// (clamped to the plan): a dense scan, then golden-section refinement of the
/// best bracket, so a non-convex distance still finds its global minimum on the grid.
pub fn switch_time(
    plan: &ComPlan,
    p_measured: &Vector3<f64>,
    t_compute: f64,
    window: f64,
    weight: &Matrix3<f64>,
) -> f64 {
    let end = plan.duration();
    let lo = t_compute.clamp(0.0, end);
    let hi = (t_compute + window.max(0.0)).clamp(lo, end);
    let cost = |t: f64| {
        let e = plan.position(t) - p_measured;
        e.dot(&(weight * e))
    };
    if hi - lo < 1e-9 {
        return lo;
    }
    let n = 64;
    let h = (hi - lo) / n as f64;
    let (mut best, mut best_cost) = (lo, cost(lo));
    for i in 1..=n {
        let t = lo + h * i as f64;
        let c = cost(t);
        if c < best_cost {
            best = t;
            best_cost = c;
        }
    }
    let (mut a, mut b) = ((best - h).max(lo), (best + h).min(hi));
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = b - phi * (b - a);
    let mut x2 = a + phi * (b - a);
    let (mut f1, mut f2) = (cost(x1), cost(x2));
    for _ in 0..40 {
        if f1 < f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - phi * (b - a);
            f1 = cost(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + phi * (b - a);
            f2 = cost(x2);
        }
    }
    let t = 0.5 * (a + b);
    if cost(t) <= best_cost {
        t
    } else {
        best
    }
}
