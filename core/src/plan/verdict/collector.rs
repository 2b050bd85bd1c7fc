//! Failing samples gathered into one [`Reason`] per kind, leg and joint,
//! each keeping its worst instant, and the reach and torque checks that
//! both verdicts make of a stance leg.

use nalgebra::{Matrix3, Vector3};

use super::{Reason, ReasonKind, JOINT_NAMES, LEG_NAMES};
use crate::model::Quadruped;
use crate::plan::motion::MotionPlan;

/// Collects failing samples into one reason per (kind, leg, joint).
pub(super) struct Collector {
    cycle: f64,
    start_phase: f64,
    pub(super) open: Vec<(ReasonKind, Option<usize>, usize, Reason)>,
}

impl Collector {
    /// An empty collector dating its reasons in `plan`'s gait cycle.
    pub(super) fn new(plan: &MotionPlan) -> Self {
        Self {
            cycle: plan.gait.cycle,
            start_phase: plan.schedule.start_phase(),
            open: Vec::new(),
        }
    }

    fn phase(&self, t: f64) -> f64 {
        (self.start_phase + t / self.cycle).rem_euclid(1.0)
    }

    /// Records a failing instant; `message` is only built for the worst one.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn add(
        &mut self,
        kind: ReasonKind,
        leg: Option<usize>,
        sub: usize,
        t: f64,
        amount: f64,
        unit: &str,
        shortfall: Option<f64>,
        message: impl FnOnce() -> String,
    ) {
        let phase = self.phase(t);
        if let Some((_, _, _, r)) = self
            .open
            .iter_mut()
            .find(|(k, l, s, _)| *k == kind && *l == leg && *s == sub)
        {
            r.phase_to = phase;
            if let (Some(total), Some(more)) = (r.velocity_shortfall.as_mut(), shortfall) {
                *total += more;
            }
            if amount > r.amount {
                r.amount = amount;
                r.time = t;
                r.phase = phase;
                r.message = message();
            }
            return;
        }
        self.open.push((
            kind,
            leg,
            sub,
            Reason {
                kind,
                leg,
                time: t,
                phase,
                phase_from: phase,
                phase_to: phase,
                amount,
                unit: unit.into(),
                message: message(),
                velocity_shortfall: shortfall,
            },
        ));
    }
}

impl Collector {
    /// `leg` missing its foothold by `miss` (m) from the pose `from` says; at
    /// the first sample after a flight a landing reason, else a reach reason.
    pub(super) fn reach(
        &mut self,
        leg: usize,
        t: f64,
        miss: f64,
        landing: bool,
        from: impl FnOnce() -> String,
    ) {
        let kind = if landing {
            ReasonKind::Landing
        } else {
            ReasonKind::Reach
        };
        self.add(kind, Some(leg), 0, t, miss, "m", None, || {
            format!(
                "{} cannot reach its foothold from {}: {:.0} mm short",
                LEG_NAMES[leg],
                from(),
                1e3 * miss
            )
        });
    }

    /// `leg`'s joint torques `J^T f` against their URDF limits at `t`, each
    /// excess a torque reason with the push it costs (`dt_m`: the sample's
    /// seconds over the mass).
    pub(super) fn torque(
        &mut self,
        robot: &Quadruped,
        leg: usize,
        t: f64,
        jac: &Matrix3<f64>,
        f: &Vector3<f64>,
        dt_m: f64,
    ) {
        let tau = jac.transpose() * f;
        for (jn, &b) in robot.legs[leg].bodies.iter().enumerate() {
            let limit = robot.model.bodies[b].limits.effort;
            let excess = tau[jn].abs() - limit;
            if limit.is_finite() && excess > 1e-6 {
                // The push the joint cannot give: the force scaled down
                // until the torque is at its limit.
                let short = f.norm() * excess / tau[jn].abs() * dt_m;
                self.add(
                    ReasonKind::Torque,
                    Some(leg),
                    1 + jn,
                    t,
                    excess,
                    "N m",
                    Some(short),
                    || {
                        format!(
                            "{} {} needs {:.0} N m for a {:.0} N push, its limit is {:.0} N m",
                            LEG_NAMES[leg],
                            JOINT_NAMES[jn],
                            tau[jn].abs(),
                            f.norm(),
                            limit
                        )
                    },
                );
            }
        }
    }
}
