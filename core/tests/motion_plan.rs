//! The whole planner over every preset and the commands.

use nalgebra::Vector2;
use quadcore::gait::{Gait, GaitPreset};
use quadcore::plan::com::zmp::outside_distance;
use quadcore::plan::motion::{
    oscillating_axes, plan_motion, MotionPlan, PlannerSettings, VelocityCommand,
};

#[path = "support/planning.rs"]
mod planning;
use planning::{command, default_planning};

fn commands() -> [(&'static str, VelocityCommand); 4] {
    [
        ("standstill", VelocityCommand::default()),
        ("forward 0.5", command(0.5, 0.0, 0.0)),
        ("lateral 0.3", command(0.0, 0.3, 0.0)),
        ("yaw 0.5", command(0.0, 0.0, 0.5)),
    ]
}

/// Largest distance of the ZMP outside each segment's nominal polygon, sampled
/// `factor` times denser than the constraints.
fn dense_zmp_violation(plan: &MotionPlan, factor: usize) -> f64 {
    let n = plan_samples() * factor;
    let mut worst: f64 = 0.0;
    for seg in plan.support.segments() {
        if seg.polygon.is_flight() {
            continue;
        }
        for j in 0..=n {
            let t = seg.start + seg.duration * (j as f64 / n as f64).clamp(1e-9, 1.0 - 1e-9);
            let (p, a) = (plan.com_position(t), plan.com_acceleration(t));
            for e in &seg.polygon.edges {
                worst = worst.max(outside_distance(&e.normal, e.offset, &p, &a, 9.81));
            }
        }
    }
    worst
}

fn plan_samples() -> usize {
    quadcore::plan::com::ComOptions::default().samples_per_segment
}

fn continuity(plan: &MotionPlan) -> (f64, f64) {
    let mut jp: f64 = 0.0;
    let mut jv: f64 = 0.0;
    for w in plan.com.splines.windows(2) {
        jp = jp.max((w[0].position(w[0].duration) - w[1].position(0.0)).amax());
        jv = jv.max((w[0].velocity(w[0].duration) - w[1].velocity(0.0)).amax());
    }
    (jp, jv)
}

/// Every planned foothold inside both polygons of its reach region [2-22].
fn reach_violation(plan: &MotionPlan, n_p: usize) -> f64 {
    let mut worst: f64 = 0.0;
    for leg in 0..4 {
        for (k, (p, region)) in plan.footholds[leg].iter().zip(&plan.reach[leg]).enumerate() {
            // A foot already down at the start stays where it stands.
            if k == 0 && plan.touchdown_times[leg][0] < 1e-9 {
                continue;
            }
            for poly in region.polygons(n_p) {
                for i in 0..poly.len() {
                    let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                    let e = (b - a).normalize();
                    let inward = Vector2::new(-e.y, e.x);
                    worst = worst.max(-(inward.dot(&(p.xy() - a))));
                }
            }
        }
    }
    worst
}

#[test]
fn every_preset_plans_for_every_command() {
    let (robot, start, settings) = default_planning();
    let mut report = Vec::new();
    for preset in GaitPreset::ALL {
        let gait = Gait::preset(preset);
        for (name, cmd) in commands() {
            let plan = plan_motion(&robot, &gait, &start, &cmd, &settings, None)
                .unwrap_or_else(|e| panic!("{} {name}: {e}", preset.name()));
            let what = format!("{} {name}", preset.name());
            // ZMP at 4x the constraint samples: inside the nominal polygons but for what
            // the plan reports (its slack; for the gaits on one end's feet, which grow
            // their polygons and pitch instead, see `quadcore::plan::tilt`, also the
            // growth it used), the dense tolerance (1 mm) and the coarser grid (1 mm).
            let v = dense_zmp_violation(&plan, 4);
            assert!(
                v <= plan.zmp_outside_support + 2e-3,
                "{what}: dense {v} vs reported {}",
                plan.zmp_outside_support
            );
            assert!(plan.zmp_outside_support >= plan.com.zmp_slack);
            if !oscillating_axes(&gait)[0] {
                assert_eq!(plan.zmp_outside_support, plan.com.zmp_slack, "{what}");
            }
            let (jp, jv) = continuity(&plan);
            assert!(jp < 1e-9 && jv < 1e-9, "{what}: junction jumps {jp} {jv}");
            for (k, seg) in plan.support.segments().iter().enumerate() {
                let spline = &plan.com.splines[k];
                assert_eq!(spline.ballistic, seg.polygon.is_flight(), "{what}");
                if spline.ballistic {
                    let a = spline.acceleration(0.5 * spline.duration);
                    assert!(
                        (a.z + 9.81).abs() < 1e-12 && a.x.abs() < 1e-12,
                        "{what}: flight not ballistic"
                    );
                }
            }
            let r = reach_violation(&plan, settings.footholds.n_p);
            assert!(r < 1e-6, "{what}: foothold outside reach by {r}");
            for k in 0..=40 {
                let t = plan.horizon() * k as f64 / 40.0;
                assert!(plan.com_position(t).iter().all(|x| x.is_finite()));
                for leg in 0..4 {
                    assert!(plan.foot(leg, t).p.iter().all(|x| x.is_finite()));
                }
            }
            report.push(format!(
                "{:12} {:12} iterations {:2}  zmp slack {:.4} m  dense {:.4} m  height slack {:.3} m",
                preset.name(), name, plan.com.iterations, plan.com.zmp_slack, v, plan.com.height_slack
            ));
        }
    }
    println!("{}", report.join("\n"));
}

#[test]
fn flying_gaits_really_fly() {
    let (robot, start, settings) = default_planning();
    for preset in [GaitPreset::Pronk, GaitPreset::FlyingTrot] {
        let plan = plan_motion(
            &robot,
            &Gait::preset(preset),
            &start,
            &commands()[1].1,
            &settings,
            None,
        )
        .expect("plan");
        let flights = plan.com.splines.iter().filter(|s| s.ballistic).count();
        assert!(flights >= 1, "{} has no flight", preset.name());
    }
}

#[test]
fn swing_feet_land_on_their_footholds() {
    let (robot, start, settings) = default_planning();
    let plan = plan_motion(
        &robot,
        &Gait::preset(GaitPreset::Trot),
        &start,
        &commands()[1].1,
        &settings,
        None,
    )
    .expect("plan");
    assert!(!plan.swings.is_empty());
    for s in &plan.swings {
        let td = s.trajectory.touchdown_time();
        let k = plan.touchdown_times[s.leg]
            .iter()
            .position(|&t| (t - td).abs() < 1e-9)
            .expect("touchdown");
        assert!((plan.foot(s.leg, td).p - plan.footholds[s.leg][k]).amax() < 1e-9);
        let mid = 0.5 * (s.trajectory.liftoff_time() + td);
        assert!(plan.foot(s.leg, mid).p.z > plan.footholds[s.leg][k].z + 0.05);
    }
    // Forward command: the first swing (RF) lands forward of where it stood; LF,
    // down at the start, stays put.
    assert!(
        plan.footholds[1][0].x > start.feet[1].x + 0.05,
        "{}",
        plan.footholds[1][0]
    );
    assert!((plan.footholds[0][0] - start.feet[0]).amax() < 1e-12);
}

/// A new plan from a perturbed measured state starts exactly there and joins the
/// old motion smoothly: within 3 cm and 0.3 m/s of it over the next 0.1 s.
#[test]
fn replanning_from_a_perturbed_state_joins_smoothly() {
    use quadcore::plan::com::ComState;
    let (robot, start, settings) = default_planning();
    let gait = Gait::preset(GaitPreset::Trot);
    let cmd = commands()[1].1;
    let first = plan_motion(&robot, &gait, &start, &cmd, &settings, None).expect("first plan");
    let t = 0.2;
    let mut next_start = start;
    next_start.phase = t / gait.cycle;
    next_start.com = ComState {
        p: first.com_position(t) + nalgebra::Vector3::new(0.01, -0.01, 0.0),
        v: first.com_velocity(t) + nalgebra::Vector3::new(0.05, 0.0, 0.0),
        a: first.com_acceleration(t),
    };
    for leg in 0..4 {
        next_start.feet[leg] = first.foot(leg, t).p;
    }
    let second = plan_motion(
        &robot,
        &gait,
        &next_start,
        &cmd,
        &settings,
        Some((&first, t)),
    )
    .expect("second plan");
    assert!((second.com_position(0.0) - next_start.com.p).amax() < 1e-9);
    assert!((second.com_velocity(0.0) - next_start.com.v).amax() < 1e-9);
    for k in 0..=10 {
        let dt = 0.01 * k as f64;
        let dp = (second.com_position(dt) - first.com_position(t + dt)).amax();
        let dv = (second.com_velocity(dt) - first.com_velocity(t + dt)).amax();
        assert!(dp < 0.03 && dv < 0.3, "at {dt}: {dp} m, {dv} m/s");
    }
}

/// Random hand-edited gaits and commands: never a panic, a plan or a clear error, never NaN.
#[test]
fn random_gaits_and_commands_never_panic() {
    use quadcore::gait::LegPhases;
    let (robot, start, settings) = default_planning();
    let mut seed = 77u64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut planned, mut refused) = (0, 0);
    for _ in 0..1000 {
        let mut gait = Gait::preset(GaitPreset::ALL[(next() * 7.0) as usize % 7]);
        match (next() * 4.0) as usize {
            0 => gait.cycle = next() * 2.5 - 0.2,
            1 => {
                let leg = (next() * 4.0) as usize % 4;
                gait.legs[leg] = LegPhases::new(next() * 1.2 - 0.1, next() * 1.2 - 0.1);
            }
            2 => gait.legs[(next() * 4.0) as usize % 4].liftoff = gait.legs[0].touchdown,
            _ => {
                for leg in 0..4 {
                    gait.legs[leg] = LegPhases::new(next(), next());
                }
            }
        }
        let cmd = VelocityCommand {
            v: Vector2::new(next() * 3.0 - 1.5, next() * 2.0 - 1.0),
            omega_z: next() * 3.0 - 1.5,
        };
        match plan_motion(&robot, &gait, &start, &cmd, &settings, None) {
            Ok(plan) => {
                planned += 1;
                for k in 0..=20 {
                    let t = plan.horizon() * k as f64 / 20.0;
                    assert!(
                        plan.com_position(t).iter().all(|x| x.is_finite()),
                        "NaN in a plan of {gait:?}"
                    );
                }
            }
            Err(e) => {
                refused += 1;
                assert!(!e.to_string().is_empty());
            }
        }
    }
    assert!(
        planned > 100 && refused > 10,
        "planned {planned}, refused {refused}"
    );
}

/// The base tilt a plan implies, and its body plan's: level wherever the
/// supports hold the ZMP (trot, pace, pronk, walk); for the bound from a
/// standstill the front pair's push pitches the nose up (negative pitch rate
/// change) and the hind pair's down, about a level mean.
#[test]
fn the_bound_plan_pitches_and_the_others_stay_level() {
    let (robot, start, settings) = default_planning();
    let cmd = command(0.5, 0.0, 0.0);
    for preset in [
        GaitPreset::Trot,
        GaitPreset::Pace,
        GaitPreset::Pronk,
        GaitPreset::StaticWalk,
    ] {
        let plan = plan_motion(&robot, &Gait::preset(preset), &start, &cmd, &settings, None)
            .expect("plans");
        assert!(plan.tilt.is_level(), "{}", preset.name());
        let (peak, _) = plan.body.as_ref().expect("a body plan").peak_tilt();
        assert!(
            peak < 0.05,
            "{}'s body plan tilts {peak} rad",
            preset.name()
        );
    }
    let plan = plan_motion(
        &robot,
        &Gait::preset(GaitPreset::Bound),
        &start,
        &cmd,
        &settings,
        None,
    )
    .expect("plans");
    assert!(!plan.tilt.is_level());
    // The plan says its ZMP leaves the front and hind lines (the base pitches for it).
    println!(
        "bound: ZMP up to {:.3} m outside the support",
        plan.zmp_outside_support
    );
    assert!(
        plan.zmp_outside_support > 0.05,
        "{}",
        plan.zmp_outside_support
    );
    assert!(plan.tilt.peak > 0.02 && plan.tilt.peak <= settings.tilt.max_angle + 1e-12);
    let (mut front, mut hind, mut mean, mut n) = (0.0, 0.0, 0.0, 0);
    let mut t = 0.0;
    while t < plan.horizon() {
        let p = plan.tilt.at(t);
        let stance: Vec<bool> = (0..4).map(|l| plan.in_stance(l, t)).collect();
        if stance == [true, true, false, false] {
            front += p.acceleration.y;
        } else if stance == [false, false, true, true] {
            hind += p.acceleration.y;
        } else if (0..4).all(|l| !plan.in_stance(l, t - 0.003) && !plan.in_stance(l, t + 0.003)) {
            // (a sample from a touchdown or liftoff: the reference is linear between samples)
            assert!(p.acceleration.norm() < 1e-9, "no moment in flight");
        }
        assert!(p.acceleration.x.abs() < 1e-6, "no roll in a straight bound");
        mean += p.angle.y;
        n += 1;
        t += 0.001;
    }
    assert!(front < 0.0 && hind > 0.0, "front {front}, hind {hind}");
    assert!(
        (mean / n as f64).abs() < 0.01,
        "mean pitch {}",
        mean / n as f64
    );
    check_bound_body_plan(&plan);
}

/// The bound's body plan: its front pair's push pitches the nose up
/// (negative pitch acceleration) and its hind pair's down, with no moment in
/// flight and no roll in a straight bound.
fn check_bound_body_plan(plan: &MotionPlan) {
    let body = plan.body.as_ref().expect("a body plan");
    assert!(body.peak_tilt().0 > 0.05, "{:?}", body.peak_tilt());
    let (mut front, mut hind) = (0.0, 0.0);
    for k in 0..body.steps() {
        let t = 0.5 * (body.times[k] + body.times[k + 1]);
        let p = body.at(t);
        match body.stance[k] {
            [true, true, false, false] => front += p.angular_acceleration.y,
            [false, false, true, true] => hind += p.angular_acceleration.y,
            [false, false, false, false] => {
                assert!(p.angular_acceleration.norm() < 1e-9, "no moment in flight")
            }
            _ => {}
        }
        let roll = p.angular_acceleration.x.abs();
        assert!(roll < 0.05, "no roll in a straight bound: {roll} rad/s^2");
    }
    assert!(front < 0.0 && hind > 0.0, "front {front}, hind {hind}");
}

/// The largest distance (m) of the plan's ZMP from the one foot down, over the
/// single-foot segments of its horizon after the first (a standing start put
/// straight onto one foot is out of reach of any ZMP plan: the slack takes it;
/// the walk enters the gait through a lean instead).
fn zmp_off_single_foot(plan: &MotionPlan) -> f64 {
    let mut worst: f64 = 0.0;
    for seg in plan.support.segments().iter().filter(|s| s.start > 0.0) {
        let feet: Vec<Vector2<f64>> = seg.feet.iter().flatten().copied().collect();
        if feet.len() != 1 {
            continue;
        }
        for j in 1..100 {
            let t = seg.start + seg.duration * j as f64 / 100.0;
            if let Some(z) = plan.zmp(t) {
                worst = worst.max((z - feet[0]).norm());
            }
        }
    }
    worst
}

/// The gallop's single-foot supports are grown by their own setting, less than
/// the end pairs': the ZMP stays near the one foot (a point support, a polygon
/// of `point_sides` sides and circumradius `point_radius`), where with the end
/// pairs' growth it would sit far beside it. The bound has no single-foot
/// support: its plan does not depend on the setting.
#[test]
fn single_foot_supports_keep_the_zmp_near_the_foot() {
    let (robot, start, settings) = default_planning();
    let wide = PlannerSettings {
        single_foot_support_growth: settings.end_support_growth,
        ..settings
    };
    let cmd = command(0.5, 0.0, 0.0);
    let gallop = Gait::preset(GaitPreset::Gallop);
    let near = plan_motion(&robot, &gallop, &start, &cmd, &settings, None).expect("plans");
    let far = plan_motion(&robot, &gallop, &start, &cmd, &wide, None).expect("plans");
    let (d_near, d_far) = (zmp_off_single_foot(&near), zmp_off_single_foot(&far));
    println!("gallop: ZMP up to {d_near:.3} m from the one foot ({d_far:.3} m with the end pairs' growth)");
    // The grown polygon's corners: its edges move out by the growth.
    let p = &settings.polygon;
    let half_angle = std::f64::consts::PI / p.point_sides as f64;
    let corner = p.point_radius + settings.single_foot_support_growth / half_angle.cos();
    // (between the constraint samples the ZMP may pass a little beyond)
    assert!(
        d_near > 0.0 && d_near <= corner + 0.01,
        "{d_near} vs {corner}"
    );
    assert!(d_far > corner + 0.1, "{d_far} vs {corner}");
    let bound_gait = Gait::preset(GaitPreset::Bound);
    let a = plan_motion(&robot, &bound_gait, &start, &cmd, &settings, None).expect("plans");
    let b = plan_motion(&robot, &bound_gait, &start, &cmd, &wide, None).expect("plans");
    assert_eq!(a.com, b.com, "the bound's plan");
}

/// A re-plan moves a swinging foot's foothold no further than the leg can
/// follow in the time left, `a_max T^2 / 5.77` from where the last plan put
/// it, whatever the body does meanwhile; with no bound the same re-plan moves
/// it further (the bound is what holds it). The bound is what the default
/// robot's legs give a foot, a few hundred m/s^2.
#[test]
fn a_late_reaim_stays_within_what_the_swing_can_follow() {
    use quadcore::model::default_robot::DEFAULT_STANDING_JOINTS;
    use quadcore::plan::com::ComState;
    use quadcore::plan::motion::foot_acceleration_limit;
    let (robot, start, settings) = default_planning();
    let a_max = foot_acceleration_limit(&robot, &DEFAULT_STANDING_JOINTS);
    assert!((100.0..1000.0).contains(&a_max), "{a_max}");
    assert_eq!(settings.swing_retarget_acceleration, a_max);
    let gait = Gait::preset(GaitPreset::Trot);
    let cmd = commands()[1].1;
    let first = plan_motion(&robot, &gait, &start, &cmd, &settings, None).expect("first plan");
    // 40 ms before the first pair's touchdown, pushed sideways at 0.5 m/s.
    let t = 0.36;
    let mut next = start;
    next.phase = t / gait.cycle;
    next.com = ComState {
        p: first.com_position(t),
        v: first.com_velocity(t) + nalgebra::Vector3::new(0.0, 0.5, 0.0),
        a: first.com_acceleration(t),
    };
    next.base_velocity = next.com.v;
    for leg in 0..4 {
        next.feet[leg] = first.foot(leg, t).p;
    }
    let replan = |s: &PlannerSettings| {
        plan_motion(&robot, &gait, &next, &cmd, s, Some((&first, t))).expect("re-plan")
    };
    let bounded = replan(&settings);
    let free = replan(&PlannerSettings {
        swing_retarget_acceleration: f64::INFINITY,
        ..settings
    });
    let mut checked = 0;
    for leg in 0..4 {
        if bounded.in_stance(leg, 0.0) {
            continue;
        }
        let td = bounded.touchdown_times[leg][0];
        let j = first.touchdown_times[leg]
            .iter()
            .position(|&x| (x - t - td).abs() < 0.02)
            .expect("the same touchdown");
        let old = first.footholds[leg][j].xy();
        let reach = a_max * td * td / (10.0 * 3f64.sqrt() / 3.0);
        let moved = (bounded.footholds[leg][0].xy() - old).norm();
        let unbounded = (free.footholds[leg][0].xy() - old).norm();
        println!("leg {leg}: {td:.3} s to touchdown, moved {moved:.4} m of {unbounded:.4} m, bound {reach:.4} m");
        assert!(moved <= reach + 1e-9, "leg {leg}: {moved} > {reach}");
        assert!(
            unbounded > reach + 1e-3,
            "leg {leg}: the push moves it {unbounded}"
        );
        checked += 1;
    }
    assert_eq!(checked, 2, "the trot's pair in the air");
}
