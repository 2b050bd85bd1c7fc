//! What the gait alone decides, whatever the plan: whether its stances can
//! launch its flights at the legs' torque limits, and whether its swings
//! last long enough to be executed.

use super::{Reason, ReasonKind, LEG_NAMES};
use crate::gait::Gait;
use crate::model::Quadruped;

/// Vertical push each leg can hold at the joints' effort limits, standing on
/// `joints` (N): the largest `f` with every `|J^T (0, 0, f)|` within the limit.
pub fn max_vertical_push(robot: &Quadruped, joints: &[f64; 12]) -> [f64; 4] {
    crate::plan::srb::model::torque_per_force(robot, joints).map(|t| {
        t.column(2)
            .iter()
            .map(|per_newton| 1.0 / per_newton.abs())
            .fold(f64::INFINITY, f64::min)
    })
}

/// The gait's flights, and whether the stances between them can launch them
/// at the legs' torque limits (docs/ALGORITHMS.md 8.3): over a stance of
/// duration `T_s` the vertical velocity can change by at most
/// `(sum of the pushes of the legs down) / m * dt - g T_s`, and it must turn
/// the previous flight's landing `-g t_prev / 2` into this one's take-off
/// `g t_f / 2` (flights of a periodic gait land as high as they took off).
pub(super) fn launch_reasons(
    gait: &Gait,
    pushes: &[f64; 4],
    mass: f64,
    g0: f64,
    min_segment: f64,
    out: &mut Vec<Reason>,
) {
    let (all, n) = gait.stance_intervals();
    // (start phase, length in phases, total push of the legs down) per
    // interval; those shorter than the schedule resolves are merged away.
    let intervals: Vec<(f64, f64, f64)> = all[..n]
        .iter()
        .map(|i| {
            let push = (0..4).filter(|&l| i.stance[l]).map(|l| pushes[l]).sum();
            (i.start, i.length, push)
        })
        .filter(|i| i.1 * gait.cycle >= min_segment)
        .collect();
    let flights: Vec<usize> = (0..intervals.len())
        .filter(|&k| intervals[k].2 == 0.0)
        .collect();
    if flights.is_empty() {
        return;
    }
    for (n, &f) in flights.iter().enumerate() {
        let prev = flights[(n + flights.len() - 1) % flights.len()];
        // The stance intervals between the previous flight and this one.
        let mut k = (prev + 1) % intervals.len();
        let (mut stance_t, mut impulse) = (0.0, 0.0);
        while k != f {
            let dt = intervals[k].1 * gait.cycle;
            stance_t += dt;
            impulse += intervals[k].2 * dt;
            k = (k + 1) % intervals.len();
        }
        let t_f = intervals[f].1 * gait.cycle;
        let t_prev = intervals[prev].1 * gait.cycle;
        let needed = 0.5 * g0 * t_f;
        let possible = impulse / mass - g0 * stance_t - 0.5 * g0 * t_prev;
        if possible + 1e-9 < needed {
            let phase = intervals[f].0;
            out.push(Reason {
                kind: ReasonKind::Landing,
                leg: None,
                time: 0.0,
                phase,
                phase_from: phase,
                phase_to: (phase + intervals[f].1).rem_euclid(1.0),
                amount: needed - possible,
                unit: "m/s".into(),
                message: format!(
                    "the {:.2} s flight at {:.2} of the cycle needs a take-off at {:.2} m/s upward; the {:.2} s of stance before it, pushing at the legs' torque limits, launch at most {:.2} m/s",
                    t_f, phase, needed, stance_t, possible
                ),
                velocity_shortfall: None,
            });
        }
    }
}

/// Timing that cannot be executed: a swing shorter than the planner resolves
/// (the foot would have to lift and land within it); and, as notes, stances
/// that short (planned as a leg that stays in the air).
pub(super) fn timing_reasons(
    gait: &Gait,
    min_segment: f64,
    out: &mut Vec<Reason>,
    notes: &mut Vec<String>,
) {
    for (l, name) in LEG_NAMES.iter().enumerate() {
        let stance = gait.stance_fraction(l);
        let swing = 1.0 - stance;
        let phases = gait.legs[l];
        if swing > 1e-12 && swing * gait.cycle < min_segment {
            let phase = phases.liftoff.rem_euclid(1.0);
            out.push(Reason {
                kind: ReasonKind::Timing,
                leg: Some(l),
                time: 0.0,
                phase,
                phase_from: phase,
                phase_to: phases.touchdown.rem_euclid(1.0),
                amount: min_segment - swing * gait.cycle,
                unit: "s".into(),
                message: format!(
                    "{name}'s swing lasts {:.1} ms ({:.3} of the cycle): a foot cannot lift and land in less than the {:.0} ms the planner resolves",
                    1e3 * swing * gait.cycle,
                    swing,
                    1e3 * min_segment
                ),
                velocity_shortfall: None,
            });
        }
        if stance * gait.cycle < min_segment {
            notes.push(format!(
                "{name}'s stance lasts {:.1} ms ({:.3} of the cycle), shorter than the {:.0} ms the planner resolves: it is planned as a leg that stays in the air",
                1e3 * stance * gait.cycle,
                stance,
                1e3 * min_segment
            ));
        }
    }
}
