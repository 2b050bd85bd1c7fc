//! Each leg's contact and swing while walking: the plan's contact schedule
//! corrected by what the feet feel (early and late touchdown, docs/ALGORITHMS.md
//! 5.4), a swing started at each liftoff and re-aimed at each new plan, and
//! the feet's references for the controller.

use nalgebra::{Matrix3, Vector3};

use super::{LocomotionSettings, Measurement};
use crate::model::Quadruped;
use crate::plan::motion::MotionPlan;
use crate::plan::swing::{SwingPoint, SwingTrajectory};

/// The legs' contact and swing state between ticks.
#[derive(Clone, Debug)]
pub(super) struct Legs {
    swings: [Option<SwingTrajectory>; 4],
    in_contact: [bool; 4],
    /// The foot touched down before its planned touchdown and stays down until
    /// the planned stance begins (see [`Legs::contacts`]).
    landed_early: [bool; 4],
}

impl Default for Legs {
    fn default() -> Self {
        Self {
            swings: [None, None, None, None],
            in_contact: [true; 4],
            landed_early: [false; 4],
        }
    }
}

impl Legs {
    /// A walk starts with no foot taken for landed early.
    pub fn start_walk(&mut self) {
        self.landed_early = [false; 4];
    }

    /// Standing: no swing goes on.
    pub fn stop(&mut self) {
        self.swings = [None, None, None, None];
    }

    /// A new plan, local time 0 at `t0`, installed at `now`: the swings in
    /// flight keep flying and only re-aim at its footholds.
    pub fn retarget(&mut self, plan: &MotionPlan, t0: f64, now: f64) {
        let t = now - t0;
        for leg in 0..4 {
            if plan.in_stance(leg, t) {
                continue;
            }
            if let Some(sw) = &mut self.swings[leg] {
                if let Some(k) = plan.touchdown_times[leg].iter().position(|&td| td > t) {
                    let target = plan.footholds[leg][k];
                    let td = t0 + plan.touchdown_times[leg][k];
                    let _ = sw.retarget(now, target, td.max(now + 0.02));
                }
            }
        }
    }

    /// The contact state at measurement `m`: the plan (local time 0 at `t0`),
    /// corrected by what the feet at `feet` feel. A liftoff starts a swing to
    /// the planned foothold; a touchdown ends it.
    pub fn contacts(
        &mut self,
        plan: &MotionPlan,
        t0: f64,
        m: &Measurement,
        feet: &[Vector3<f64>; 4],
        robot: &Quadruped,
        settings: &LocomotionSettings,
    ) -> [bool; 4] {
        let t = m.time - t0;
        let mut contacts = [false; 4];
        for leg in 0..4 {
            let planned = plan.in_stance(leg, t);
            // A foot within a centimetre of the ground counts as down (contact sensing flickers).
            let near_ground = feet[leg].z < robot.legs[leg].foot_radius + 0.01;
            let c = if planned {
                self.landed_early[leg] = false;
                // Late touchdown: a foot planned down that feels nothing and is still
                // in the air keeps searching downward.
                match (&mut self.swings[leg], m.contacts[leg] || near_ground) {
                    (Some(sw), false) if m.time < sw.touchdown_time() + 0.15 => {
                        let _ = sw.extend_downward(m.time, 0.3, settings.late_touchdown_depth);
                        false
                    }
                    _ => true,
                }
            } else if self.landed_early[leg] {
                // A foot that touched down early stays down until its planned
                // stance: taken for a liftoff, it would fly a second swing to the
                // same foothold and land after the planned touchdown (a short
                // flight at every pair switch of a fast trot).
                true
            } else {
                match &self.swings[leg] {
                    // Early touchdown: late in the swing, a felt contact is a contact.
                    Some(sw) if m.contacts[leg] => {
                        let progress = (m.time - sw.liftoff_time())
                            / (sw.touchdown_time() - sw.liftoff_time()).max(1e-6);
                        let early = progress > settings.early_touchdown_progress;
                        self.landed_early[leg] = early;
                        early
                    }
                    _ => false,
                }
            };
            if c {
                if let Some(sw) = &mut self.swings[leg] {
                    sw.touchdown_early(m.time);
                }
                self.swings[leg] = None;
            } else if self.swings[leg].is_none() && self.in_contact[leg] {
                // Liftoff: a new swing from where the foot is to the planned foothold.
                let k = plan.touchdown_times[leg]
                    .iter()
                    .position(|&td| td > t + 1e-6);
                if let Some(k) = k {
                    let td = t0 + plan.touchdown_times[leg][k];
                    if let Ok(sw) = SwingTrajectory::new(
                        feet[leg],
                        m.time,
                        plan.footholds[leg][k],
                        td.max(m.time + 0.02),
                        settings.planner.swing_apex,
                    )
                    .and_then(|s| s.with_touchdown_speed(settings.planner.swing_touchdown_speed))
                    {
                        self.swings[leg] = Some(sw);
                    }
                }
            }
            contacts[leg] = c;
        }
        self.in_contact = contacts;
        contacts
    }

    /// The feet's references at `time`: a swing foot its swing's point, kept
    /// within `reach` of its hip (0: no bound) for the base at `base` turned
    /// by `rotation`; a stance foot where it stands (`feet`), at rest.
    pub fn references(
        &self,
        time: f64,
        feet: &[Vector3<f64>; 4],
        base: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        robot: &Quadruped,
        reach: f64,
    ) -> [SwingPoint; 4] {
        std::array::from_fn(|leg| match &self.swings[leg] {
            Some(sw) => {
                let hip = base + rotation * robot.legs[leg].hip_in_base;
                within_reach(sw.eval(time), &hip, reach)
            }
            None => SwingPoint {
                p: feet[leg],
                v: Vector3::zeros(),
                a: Vector3::zeros(),
            },
        })
    }
}

/// The swing point `p` moved onto the sphere of radius `reach` about `hip`
/// where it lies outside, its outward velocity and acceleration removed: a
/// pitching base lifts a hip beyond the leg's reach of the ground (a bound's
/// front hips in the hind stance), and a target out of reach drives the knee
/// to its stop, where the straight leg's singular Jacobian flings the foot.
fn within_reach(p: SwingPoint, hip: &Vector3<f64>, reach: f64) -> SwingPoint {
    let d = p.p - hip;
    let n = d.norm();
    if !(reach > 0.0 && n > reach) {
        return p;
    }
    let u = d / n;
    let outward = |v: Vector3<f64>| v - u * v.dot(&u).max(0.0);
    SwingPoint {
        p: hip + u * reach,
        v: outward(p.v),
        a: outward(p.a),
    }
}
