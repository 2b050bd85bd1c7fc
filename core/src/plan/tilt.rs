//! The base roll and pitch a CoM plan implies (docs/ALGORITHMS.md 9.2).
//!
//! The CoM planner's ZMP model [2-12..2-14] neglects the rate of angular
//! momentum. Where the support cannot hold the ZMP the plan needs (a line at
//! one end of the body, as in the bound, or a single foot, as in the gallop),
//! the plan's ZMP leaves the support: softened [docs/ALGORITHMS.md 3.5], or on purpose (for those
//! gaits the planner grows the polygons, see
//! `PlannerSettings::end_support_growth`). The contact force the plan asks
//! for, `F = m (ddp - g)` [2-14], then acts at the point `c` of the support
//! nearest to that ZMP, not on the line through the CoM, and turns the body:
//!
//! `dL/dt = (c - p) x F`, `alpha = I^-1 dL/dt`
//!
//! (`I` the robot's locked inertia about its CoM). A level-base task asks the
//! whole-body controller for the impossible there: it either misses the CoM
//! task or the base rotates anyway (on a front pair it would rather let the
//! body drop than pitch it). [`TiltPlan`] integrates `alpha` over the horizon
//! instead, as the periodic motion of zero mean (the horizon's net angular
//! impulse is taken out in proportion to the normal force, so the rate returns
//! to its start, and the angle oscillates about level), scaled down where its
//! peak would exceed a bound. The controller follows it with
//! [`tilt_acceleration`]: its feed-forward plus a PD from the measured tilt
//! whose moment stays within what the contacts can add (the PD of a level
//! base asks a front pair for a nose-down moment it cannot give).

use nalgebra::{Matrix3, Vector2, Vector3};

use super::com::ComPlan;
use crate::gait::SupportSequence;

/// One sample: roll and pitch about the world x and y axes (rad), their
/// rates (rad/s) and accelerations (rad/s^2).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TiltPoint {
    pub angle: Vector2<f64>,
    pub rate: Vector2<f64>,
    pub acceleration: Vector2<f64>,
}

/// The sampled tilt reference of one horizon (periodic in the horizon).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TiltPlan {
    /// Sample spacing (s); 0 for a level plan.
    dt: f64,
    samples: Vec<TiltPoint>,
    /// Largest tilt angle of the reference (rad), after the bound.
    pub peak: f64,
    /// The bound's scale on the unbounded profile (1 where it was within the bound).
    pub scale: f64,
}

/// What the tilt reference is computed from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TiltModel {
    pub mass: f64,
    /// Locked (composite) rotational inertia about the CoM, base frame.
    pub inertia: Matrix3<f64>,
    /// Largest tilt angle the reference may reach (rad).
    pub max_angle: f64,
    /// Sample spacing (s).
    pub dt: f64,
    /// Stiffness and damping (1/s^2, 1/s) of [`tilt_acceleration`]'s PD.
    pub kp: f64,
    pub kd: f64,
    /// The PD's moment is at most this times the normal force (m): a contact
    /// turns the body only as far as friction lets it push sideways of the
    /// plan's force (`h mu`, 0.28 m for the default robot, is all of it).
    pub authority: f64,
}

/// The point of the convex hull of `points` nearest to `q` (`q` itself inside).
pub fn nearest_in_hull(points: &[Vector2<f64>], q: &Vector2<f64>) -> Option<Vector2<f64>> {
    let first = *points.first()?;
    // Inside a triangle of the points is inside the hull.
    let n = points.len();
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let (a, b, c) = (points[i], points[j], points[k]);
                let cross = |u: Vector2<f64>, v: Vector2<f64>| u.x * v.y - u.y * v.x;
                let d1 = cross(b - a, q - a);
                let d2 = cross(c - b, q - b);
                let d3 = cross(a - c, q - c);
                let neg = d1 < 0.0 || d2 < 0.0 || d3 < 0.0;
                let pos = d1 > 0.0 || d2 > 0.0 || d3 > 0.0;
                if !(neg && pos) && cross(b - a, c - a).abs() > 1e-12 {
                    return Some(*q);
                }
            }
        }
    }
    // Otherwise the nearest point on a segment between two points (or a point).
    let mut best = first;
    let mut best_d = (first - q).norm_squared();
    for i in 0..n {
        for j in i..n {
            let (a, b) = (points[i], points[j]);
            let ab = b - a;
            let l2 = ab.norm_squared();
            let s = if l2 > 1e-18 {
                ((q - a).dot(&ab) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let p = a + ab * s;
            let d = (p - q).norm_squared();
            if d < best_d {
                best = p;
                best_d = d;
            }
        }
    }
    Some(best)
}

impl TiltPlan {
    /// A level base throughout.
    pub fn level() -> Self {
        Self {
            dt: 0.0,
            samples: Vec::new(),
            peak: 0.0,
            scale: 1.0,
        }
    }

    /// The tilt the plan `com` over the supports `support` implies (see the
    /// module docs); `yaw` turns the base-frame inertia into the world.
    pub fn from_plan(
        com: &ComPlan,
        support: &SupportSequence,
        yaw: f64,
        model: &TiltModel,
    ) -> Self {
        let horizon = com.duration().min(support.horizon());
        let ok = model.mass.is_finite()
            && model.mass > 0.0
            && model.dt.is_finite()
            && model.dt > 0.0
            && horizon.is_finite()
            && horizon > model.dt
            && model.inertia.iter().all(|x| x.is_finite());
        let rz = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
        let inertia = rz.matrix() * model.inertia * rz.matrix().transpose();
        let inverse = inertia.try_inverse();
        let (true, Some(inverse)) = (ok, inverse) else {
            return Self::level();
        };
        let n = ((horizon / model.dt).round() as usize).clamp(2, 4096);
        let dt = horizon / n as f64;
        let gravity = Vector3::new(0.0, 0.0, -com.gravity);
        let mut feet: [Vector2<f64>; 4] = [Vector2::zeros(); 4];
        // Per midpoint sample: the angular acceleration of the plan's contact
        // force and that force's normal component.
        let forced: Vec<(Vector2<f64>, f64)> = (0..n)
            .map(|i| {
                let t = (i as f64 + 0.5) * dt;
                let (Some(segment), Some(zmp)) = (support.segment_at(t), com.zmp(t)) else {
                    return (Vector2::zeros(), 0.0);
                };
                let mut count = 0;
                for p in segment.feet.iter().flatten() {
                    feet[count] = *p;
                    count += 1;
                }
                let Some(c) = nearest_in_hull(&feet[..count], &zmp) else {
                    return (Vector2::zeros(), 0.0);
                };
                let p = com.position(t);
                let force = (com.acceleration(t) - gravity) * model.mass;
                let moment = (Vector3::new(c.x, c.y, 0.0) - p).cross(&force);
                let alpha = inverse * moment;
                if alpha.iter().all(|x| x.is_finite()) && force.z > 0.0 {
                    (alpha.xy(), force.z)
                } else {
                    (Vector2::zeros(), 0.0)
                }
            })
            .collect();
        let support_weight: f64 = forced.iter().map(|(_, w)| w * dt).sum();
        if support_weight <= 1e-9 {
            return Self::level();
        }
        // The periodic motion: the horizon's net angular impulse is taken out
        // in proportion to the normal force (a moment only a contact can
        // give, as a shift of the centre of pressure would), so the rate
        // returns to its start; rate and angle have zero mean.
        let impulse = forced
            .iter()
            .fold(Vector2::zeros(), |a, (al, _)| a + al * dt);
        let mut periodic: Vec<TiltPoint> = forced
            .iter()
            .map(|(al, w)| TiltPoint {
                acceleration: al - impulse * (w / support_weight),
                ..TiltPoint::default()
            })
            .collect();
        integrate(&mut periodic, dt, Vector2::zeros(), Vector2::zeros());
        let mean_rate = mean(&periodic, |p| p.rate);
        for s in periodic.iter_mut() {
            s.rate -= mean_rate;
        }
        integrate_angle(&mut periodic, dt, Vector2::zeros());
        let mean_angle = mean(&periodic, |p| p.angle);
        let mut peak: f64 = 0.0;
        for s in periodic.iter_mut() {
            s.angle -= mean_angle;
            peak = peak.max(s.angle.norm());
        }
        let max_angle = model.max_angle.max(0.0);
        let scale = if peak > max_angle && peak > 0.0 {
            max_angle / peak
        } else {
            1.0
        };
        for s in periodic.iter_mut() {
            s.angle *= scale;
            s.rate *= scale;
            s.acceleration *= scale;
        }
        Self {
            dt,
            samples: periodic,
            peak: peak * scale,
            scale,
        }
    }

    /// The reference at horizon time `t`, read periodically past the horizon
    /// (linear between samples; level for a level plan or a non-finite `t`).
    pub fn at(&self, t: f64) -> TiltPoint {
        let n = self.samples.len();
        if n == 0 || !t.is_finite() || self.dt <= 0.0 {
            return TiltPoint::default();
        }
        let period = self.dt * n as f64;
        // Samples sit at mid-steps.
        let x = ((t - 0.5 * self.dt).rem_euclid(period)) / self.dt;
        let i = (x.floor() as usize).min(n - 1);
        let s = (x - i as f64).clamp(0.0, 1.0);
        let (a, b) = (&self.samples[i], &self.samples[(i + 1) % n]);
        TiltPoint {
            angle: a.angle + (b.angle - a.angle) * s,
            rate: a.rate + (b.rate - a.rate) * s,
            acceleration: a.acceleration + (b.acceleration - a.acceleration) * s,
        }
    }

    /// The sample of largest tilt angle in the plan's first `within` seconds:
    /// its time and angle (`None` for a level plan). In the periodic motion its
    /// rate is near zero there: the one instant a base at rest, leaned to that
    /// angle, joins the motion.
    pub fn extreme(&self, within: f64) -> Option<(f64, Vector2<f64>)> {
        if self.is_level() || !within.is_finite() {
            return None;
        }
        self.samples
            .iter()
            .enumerate()
            .map(|(i, s)| ((i as f64 + 0.5) * self.dt, s.angle))
            .filter(|(t, _)| *t < within)
            .max_by(|a, b| a.1.norm().total_cmp(&b.1.norm()))
    }

    /// Whether the plan tilts the base at all.
    pub fn is_level(&self) -> bool {
        self.samples.is_empty() || self.peak == 0.0
    }
}

/// The angular acceleration (world x, y) that follows the periodic tilt
/// `reference` from the measured `angle` and `rate`: its feed-forward plus a
/// PD correction bounded by what a moment of `model.authority` times the
/// normal force `normal_force` gives (a contact turns the body only as far as
/// friction lets it push sideways of the plan's force; in flight nothing).
pub fn tilt_acceleration(
    reference: &TiltPoint,
    angle: &Vector2<f64>,
    rate: &Vector2<f64>,
    normal_force: f64,
    yaw: f64,
    model: &TiltModel,
) -> Vector2<f64> {
    let rz = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
    let inertia = rz.matrix() * model.inertia * rz.matrix().transpose();
    let Some(inverse) = inertia.try_inverse() else {
        return reference.acceleration;
    };
    let reach = Vector2::new(inverse[(0, 0)].abs(), inverse[(1, 1)].abs())
        * (model.authority.max(0.0) * normal_force.max(0.0));
    let pd = (reference.angle - angle) * model.kp + (reference.rate - rate) * model.kd;
    let fb = Vector2::new(pd.x.clamp(-reach.x, reach.x), pd.y.clamp(-reach.y, reach.y));
    let a = reference.acceleration + fb;
    if a.iter().all(|x| x.is_finite()) {
        a
    } else {
        Vector2::zeros()
    }
}

fn mean(s: &[TiltPoint], f: impl Fn(&TiltPoint) -> Vector2<f64>) -> Vector2<f64> {
    s.iter().fold(Vector2::zeros(), |a, p| a + f(p)) / s.len().max(1) as f64
}

/// Rate and angle at the midpoint samples from their accelerations, starting
/// at `rate0`, `angle0` at time 0.
fn integrate(s: &mut [TiltPoint], dt: f64, rate0: Vector2<f64>, angle0: Vector2<f64>) {
    let mut rate = rate0;
    for p in s.iter_mut() {
        p.rate = rate + p.acceleration * (0.5 * dt);
        rate += p.acceleration * dt;
    }
    integrate_angle(s, dt, angle0);
}

/// Angles at the midpoint samples from their rates (the rate is linear
/// within a step, so the half step is its own rate less a quarter of the change).
fn integrate_angle(s: &mut [TiltPoint], dt: f64, angle0: Vector2<f64>) {
    let mut angle = angle0;
    for p in s.iter_mut() {
        let rate_start = p.rate - p.acceleration * (0.5 * dt);
        p.angle = angle + rate_start * (0.5 * dt) + p.acceleration * (0.125 * dt * dt);
        angle += p.rate * dt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_point_of_a_hull() {
        let line = [Vector2::new(0.4, 0.2), Vector2::new(0.4, -0.2)];
        let q = Vector2::new(0.0, 0.1);
        assert!((nearest_in_hull(&line, &q).unwrap() - Vector2::new(0.4, 0.1)).norm() < 1e-12);
        let q = Vector2::new(0.0, 0.5);
        assert!((nearest_in_hull(&line, &q).unwrap() - line[0]).norm() < 1e-12);
        let square = [
            Vector2::new(1.0, 1.0),
            Vector2::new(-1.0, 1.0),
            Vector2::new(-1.0, -1.0),
            Vector2::new(1.0, -1.0),
        ];
        let inside = Vector2::new(0.3, -0.2);
        assert_eq!(nearest_in_hull(&square, &inside), Some(inside));
        let out = Vector2::new(2.0, 0.5);
        assert!((nearest_in_hull(&square, &out).unwrap() - Vector2::new(1.0, 0.5)).norm() < 1e-12);
        assert_eq!(nearest_in_hull(&[], &out), None);
    }

    #[test]
    fn the_correction_is_bounded_by_the_normal_force() {
        let model = TiltModel {
            mass: 50.0,
            inertia: Matrix3::from_diagonal(&Vector3::new(1.5, 3.0, 3.5)),
            max_angle: 0.3,
            dt: 0.0025,
            kp: 144.0,
            kd: 24.0,
            authority: 0.1,
        };
        let reference = TiltPoint {
            angle: Vector2::zeros(),
            rate: Vector2::zeros(),
            acceleration: Vector2::new(0.0, -20.0),
        };
        let far = Vector2::new(0.0, -1.0);
        // In flight only the feed-forward (zero there in a plan) is left.
        let a = tilt_acceleration(&reference, &far, &Vector2::zeros(), 0.0, 0.0, &model);
        assert_eq!(a, reference.acceleration);
        // In stance the PD adds at most authority * normal / I.
        let a = tilt_acceleration(&reference, &far, &Vector2::zeros(), 600.0, 0.0, &model);
        assert!((a.y - (-20.0 + 0.1 * 600.0 / 3.0)).abs() < 1e-9, "{a}");
        // A small error is within the bound: the plain PD.
        let near = Vector2::new(0.0, -0.01);
        let a = tilt_acceleration(&reference, &near, &Vector2::zeros(), 600.0, 0.0, &model);
        assert!((a.y - (-20.0 + 1.44)).abs() < 1e-9, "{a}");
        let bad = Vector2::new(f64::NAN, 0.0);
        let a = tilt_acceleration(&reference, &bad, &Vector2::zeros(), 600.0, 0.0, &model);
        assert!(a.iter().all(|x| x.is_finite()));
    }
}
