//! The verdict of a point-mass plan (one with no body plan).

use nalgebra::{Matrix3, Vector3};

use super::collector::Collector;
use super::force_split::ForceSplit;
use super::{stance_names, Judge, ReasonKind, Verdict, LEG_NAMES};
use crate::plan::motion::MotionPlan;
use crate::plan::srb::first_touchdown_from;
use crate::plan::stance::StanceKinematics;

impl Judge<'_> {
    /// The point-mass plan alone (where it has no body plan): its forces must
    /// pass through the CoM, so its ZMP must stay in the support.
    pub(super) fn point_mass(&self, plan: &MotionPlan) -> Verdict {
        let model = &self.robot.model;
        let mass = model.total_mass();
        let g0 = self.settings.com.gravity;
        let weight = mass * g0;
        let mut c = Collector::new(plan);
        let mut kin = StanceKinematics::new(self.robot, self.joints);
        let mut split = ForceSplit::new();
        let lever = self.settings.com_height.max(0.05);
        let yaw_at = |t: f64| plan.start.base_yaw + plan.command.omega_z * t;
        let n = self.vs.samples_per_segment.max(2);
        let segments = plan.support.segments();
        let soft_until = self.settings.com.soft_fraction * plan.horizon();
        for (k, seg) in segments.iter().enumerate() {
            let after_flight = k > 0 && segments[k - 1].polygon.is_flight();
            if seg.polygon.is_flight() {
                continue;
            }
            // Seconds per sample over the mass: a shortfall (N) times this is
            // the CoM velocity it costs (the end samples count half).
            for j in 0..=n {
                let w = if j == 0 || j == n { 0.5 } else { 1.0 };
                let dt_m = w * seg.duration / n as f64 / mass;
                let t = seg.start + seg.duration * (j as f64 / n as f64).clamp(1e-6, 1.0 - 1e-6);
                let p = plan.com_position(t);
                let a = plan.com_acceleration(t);
                let force = mass * (a + Vector3::new(0.0, 0.0, g0));
                if force.z < -self.vs.force_tolerance * weight {
                    c.add(ReasonKind::Unilateral, None, 0, t, -force.z, "N", Some(-force.z * dt_m), || {
                        format!(
                            "the CoM falls faster than gravity ({:.2} m/s^2 down): the feet would pull {:.0} N on the ground",
                            -a.z,
                            -force.z
                        )
                    });
                }
                let fz = force.z.max(0.0);
                let over = force.x.abs().max(force.y.abs()) - self.vs.mu * fz;
                if over > self.vs.force_tolerance * weight {
                    c.add(ReasonKind::Friction, None, 0, t, over, "N", Some(over * dt_m), || {
                        format!(
                            "the CoM's horizontal acceleration ({:.2} m/s^2) needs a friction coefficient of {:.2}, the pyramids allow {:.2}",
                            a.xy().norm(),
                            force.x.abs().max(force.y.abs()) / fz.max(1e-9),
                            self.vs.mu
                        )
                    });
                }
                let out = plan
                    .zmp(t)
                    .map_or(0.0, |z| -seg.polygon.signed_distance(&z));
                // The planner softens the ZMP at the start of its horizon, where
                // the measured state may already be outside the support: a plan
                // claims the support only after that (the start is a note).
                let softened = t < soft_until;
                if out > self.vs.support_tolerance {
                    let sub = usize::from(softened);
                    c.add(ReasonKind::Support, None, sub, t, out, "m", softened.then_some(0.0), || {
                        format!(
                            "the ZMP is {:.0} mm outside the support of {}: the forces would turn the body, and the plan has no angular motion",
                            1e3 * out,
                            stance_names(&seg.stance)
                        )
                    });
                }
                // The forces of the feet down, and what they cost the self.joints.
                let legs: Vec<usize> = (0..4).filter(|&l| seg.stance[l]).collect();
                let feet: Vec<Vector3<f64>> = legs
                    .iter()
                    .map(|&l| {
                        let f = plan.foot(l, t).p;
                        Vector3::new(f.x, f.y, 0.0)
                    })
                    .collect();
                kin.place_base(&p, yaw_at(t));
                let mut jacobians = Vec::with_capacity(legs.len());
                for &l in &legs {
                    let target = plan.foot(l, t).p;
                    let (miss, jac) = kin.solve_leg(l, &target);
                    jacobians.push(jac);
                    if miss > self.vs.reach_tolerance {
                        c.reach(l, t, miss, after_flight && j == 0, || {
                            format!("the planned base (CoM at {:.3} m)", p.z)
                        });
                    }
                }
                let torque_rows: Vec<Matrix3<f64>> = legs
                    .iter()
                    .zip(&jacobians)
                    .map(|(&l, jac)| kin.torque_per_force(l, jac))
                    .collect();
                let forces =
                    split.split(&feet, &torque_rows, &p, &force, self.vs.mu, lever, weight);
                for (i, &l) in legs.iter().enumerate() {
                    c.torque(self.robot, l, t, &jacobians[i], &forces[i], dt_m);
                }
            }
        }
        // A horizon that ends in flight: the arc goes on to the next touchdown,
        // where the legs must reach the ground.
        if let Some(last) = segments.last().filter(|s| s.polygon.is_flight()) {
            let end = last.start + last.duration;
            let next = first_touchdown_from(plan, end);
            if next.is_finite() {
                let dt = next - end;
                let (p0, v0) = (plan.com_position(end), plan.com_velocity(end));
                let p = p0 + v0 * dt + Vector3::new(0.0, 0.0, -0.5 * g0 * dt * dt);
                kin.place_base(&p, yaw_at(next));
                for (l, times) in plan.touchdown_times.iter().enumerate() {
                    let Some(&td) = times.last() else {
                        continue;
                    };
                    if (td - next).abs() > 1e-6 {
                        continue;
                    }
                    let Some(target) = plan.footholds[l].last().copied() else {
                        continue;
                    };
                    let (miss, _) = kin.solve_leg(l, &target);
                    if miss > self.vs.reach_tolerance {
                        c.add(ReasonKind::Landing, Some(l), 0, next, miss, "m", None, || {
                            format!(
                                "the flight at the end of the horizon lands with the CoM at {:.3} m, where {} misses its foothold by {:.0} mm",
                                p.z,
                                LEG_NAMES[l],
                                1e3 * miss
                            )
                        });
                    }
                }
            }
        }
        self.finish(plan, c, Vec::new())
    }
}
