//! The verdict of a plan with a single-rigid-body plan of the body.

use nalgebra::{UnitQuaternion, Vector3};

use super::collector::Collector;
use super::{stance_names, Judge, ReasonKind, Verdict, JOINT_NAMES, LEG_NAMES};
use crate::control::fall::{Fall, FallRule};
use crate::plan::motion::MotionPlan;
use crate::plan::srb::SrbPlan;
use crate::plan::stance::StanceKinematics;

/// Samples per body-plan step (its steps are at most 30 ms).
const BODY_SAMPLES_PER_STEP: usize = 4;

impl Judge<'_> {
    /// The body plan (docs/ALGORITHMS.md 10, 8.7): its forces are in their
    /// pyramids and its rotation is what their moments give by construction, so
    /// what is judged is what the model leaves out or only bounds: the torques
    /// through the leg Jacobians at the planned (tilted) pose, the feet's reach
    /// from it, the landings, and whether the planned body falls by the closed
    /// loop's own rule (too low or too tilted): the support then cannot carry it.
    pub(super) fn rigid_body(&self, plan: &MotionPlan, body: &SrbPlan) -> Verdict {
        let model = &self.robot.model;
        let mass = model.total_mass();
        let weight = mass * self.settings.com.gravity;
        let mut c = Collector::new(plan);
        let mut notes = Vec::new();
        let mut kin = StanceKinematics::new(self.robot, self.joints);
        let band = self
            .settings
            .body
            .as_ref()
            .map(|(_, b)| {
                (
                    self.settings.com_height - b.landing_below,
                    self.settings.com_height + b.landing_above,
                )
            })
            .unwrap_or((0.0, f64::INFINITY));
        // The closed loop's fall rule judges the base; the planned body's base
        // rides where it stands above the CoM.
        let rule = FallRule::for_robot(self.robot, self.joints);
        let base_above_com = self.robot.standing_height(self.joints) - self.settings.com_height;
        let share = self
            .settings
            .body
            .as_ref()
            .map_or(1.0, |(_, b)| b.torque_share);
        // Per leg and joint: the worst instant where the planned force holds the
        // joint at the plan's share of its limit (what stops the body holding up).
        let mut saturated: Vec<(usize, usize, f64, f64)> = Vec::new();
        for k in 0..body.steps() {
            let stance = body.stance[k];
            if stance.iter().all(|&s| !s) {
                continue;
            }
            let lands = k > 0 && body.stance[k - 1].iter().all(|&s| !s);
            let (t0, t1) = (body.times[k], body.times[k + 1]);
            let dt_m = (t1 - t0) / BODY_SAMPLES_PER_STEP as f64 / mass;
            for j in 0..BODY_SAMPLES_PER_STEP {
                let t = t0 + (t1 - t0) * (j as f64 + 0.5) / BODY_SAMPLES_PER_STEP as f64;
                let x = body.at(t).state;
                // The closed loop's fall rule, applied to the planned body.
                let tilt = x.theta.xy().norm();
                if let Some(fall) = rule.judge_pose(x.p.z + base_above_com, tilt) {
                    let (amount, unit) = match fall {
                        Fall::Low { height, bound } => (bound - height, "m"),
                        Fall::Tilted { tilt, bound } => (tilt - bound, "rad"),
                        Fall::NotFinite | Fall::BodyOnGround => (f64::INFINITY, "m"),
                    };
                    c.add(ReasonKind::Support, None, 0, t, amount, unit, None, || {
                        format!(
                            "on {} the planned body falls: CoM at {:.3} m, tilted {:.2} rad: {fall}",
                            stance_names(&stance),
                            x.p.z,
                            tilt,
                        )
                    });
                }
                let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), x.theta.z)
                    * UnitQuaternion::from_scaled_axis(Vector3::new(x.theta.x, x.theta.y, 0.0));
                kin.place_base_turned(&x.p, &rot);
                for l in (0..4).filter(|&l| stance[l]) {
                    let target = body.feet[k][l];
                    let f = body.forces[k][l];
                    let over = f.x.abs().max(f.y.abs()) - self.vs.mu * f.z;
                    if over > self.vs.force_tolerance * weight {
                        c.add(ReasonKind::Friction, Some(l), 0, t, over, "N", Some(over * dt_m), || {
                            format!(
                                "{}'s planned force needs a friction coefficient of {:.2}, the pyramids allow {:.2}",
                                LEG_NAMES[l],
                                f.x.abs().max(f.y.abs()) / f.z.max(1e-9),
                                self.vs.mu
                            )
                        });
                    }
                    // Joints the plan holds at its share of their limits (its own rows).
                    let held = body.torque_per_force[k][l] * f;
                    for jn in 0..3 {
                        let b = self.robot.legs[l].bodies[jn];
                        let limit = model.bodies[b].limits.effort;
                        if limit.is_finite()
                            && held[jn].abs() >= 0.98 * share
                            && !saturated.iter().any(|s| s.0 == l && s.1 == jn)
                        {
                            saturated.push((l, jn, t, limit));
                        }
                    }
                    let (miss, jac) = kin.solve_leg(l, &target);
                    if miss > self.vs.reach_tolerance {
                        c.reach(l, t, miss, lands && j == 0, || {
                            format!(
                                "the planned body (CoM at {:.3} m, roll {:.2}, pitch {:.2} rad)",
                                x.p.z, x.theta.x, x.theta.y
                            )
                        });
                        continue;
                    }
                    c.torque(self.robot, l, t, &jac, &f, dt_m);
                }
            }
            if lands {
                let z = body.states[k].p.z;
                let miss = (band.0 - z).max(z - band.1);
                if miss > self.vs.reach_tolerance {
                    c.add(ReasonKind::Landing, None, 0, t0, miss, "m", None, || {
                        format!(
                            "the flight lands with the CoM at {:.3} m, outside the {:.3} to {:.3} m the legs reach and can brake from",
                            z, band.0, band.1
                        )
                    });
                }
            }
        }
        // A body that falls falls for want of force: the self.joints that held the
        // plan's share of their limits are why.
        if c.open
            .iter()
            .any(|(k, _, s, _)| *k == ReasonKind::Support && *s == 0)
        {
            for &(l, jn, t, limit) in &saturated {
                let held = share * limit;
                c.add(ReasonKind::Torque, Some(l), 1 + jn, t, held, "N m", None, || {
                    format!(
                        "{} {} holds {:.0} N m, the plan's {:.0} % of its {:.0} N m limit, and the body still falls: the joint is too weak for this motion",
                        LEG_NAMES[l],
                        JOINT_NAMES[jn],
                        held,
                        100.0 * share,
                        limit
                    )
                });
            }
        }
        if plan.zmp_outside_support > self.vs.support_tolerance {
            notes.push(format!(
                "the point-mass plan's ZMP leaves the support by {:.0} mm; the body plan carries the moment by turning the body (at most {:.2} rad)",
                1e3 * plan.zmp_outside_support,
                body.peak_tilt().0
            ));
        }
        self.finish(plan, c, notes)
    }
}
