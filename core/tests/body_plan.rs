//! The single-rigid-body plan (docs/ALGORITHMS.md section 10) against
//! closed-form statics and ballistics, an independent integration of the
//! nonlinear rigid body, and its own constraints.

mod common;

use nalgebra::{Matrix3, Rotation3, SVector, Vector2, Vector3};
use quadcore::gait::{Gait, GaitPreset, LegPhases};
use quadcore::model::default_robot::DEFAULT_STANDING_JOINTS;
use quadcore::plan::motion::{plan_motion, PlanStart, PlannerSettings, VelocityCommand};
use quadcore::plan::srb::dynamics::{skew, transition};
use quadcore::plan::srb::model::SrbState;
use quadcore::plan::srb::{plan_steps, SrbModel, SrbPlan, SrbSettings, SrbStep};

fn setup() -> (
    quadcore::model::Quadruped,
    PlannerSettings,
    SrbModel,
    SrbSettings,
) {
    let robot = common::robot();
    let joints = DEFAULT_STANDING_JOINTS;
    let settings = PlannerSettings::for_robot(&robot, &joints);
    let (model, body) = settings.body.expect("a body model by default");
    (robot, settings, model, body)
}

fn body_plan_of(gait: &Gait, vx: f64) -> (SrbPlan, SrbModel, SrbSettings) {
    let (robot, settings, model, body) = setup();
    let mut start = PlanStart::standing(&robot, &DEFAULT_STANDING_JOINTS);
    start.com.v = Vector3::new(vx, 0.0, 0.0);
    start.base_velocity = start.com.v;
    let command = VelocityCommand {
        v: Vector2::new(vx, 0.0),
        omega_z: 0.0,
    };
    let plan = plan_motion(&robot, gait, &start, &command, &settings, None).expect("planned");
    (plan.body.expect("a body plan"), model, body)
}

/// Standing still on four feet: the forces hold the weight with no moment
/// about the CoM, and the body stays where it is.
#[test]
fn standing_forces_hold_the_weight() {
    let (robot, settings, model, body) = setup();
    let start = PlanStart::standing(&robot, &DEFAULT_STANDING_JOINTS);
    let x0 = SrbState {
        theta: Vector3::zeros(),
        p: start.com.p,
        omega: Vector3::zeros(),
        v: Vector3::zeros(),
    };
    let steps: Vec<SrbStep> = (0..20)
        .map(|_| SrbStep {
            duration: 0.025,
            stance: [true; 4],
            feet: start.feet,
            reference: x0,
            linearised_at: x0.p,
            lands: false,
            torque_per_force: model.torque_per_force,
        })
        .collect();
    let plan =
        plan_steps(&model, &body, settings.com_height, &steps, &x0, &None, &[]).expect("solved");
    for (k, f) in plan.forces.iter().enumerate() {
        let total: Vector3<f64> = f.iter().sum();
        let moment: Vector3<f64> = f
            .iter()
            .zip(&start.feet)
            .map(|(f, r)| (r - x0.p).cross(f))
            .sum();
        assert!(
            (total - Vector3::new(0.0, 0.0, model.weight())).norm() < 1e-3 * model.weight(),
            "step {k}: {total}"
        );
        assert!(
            moment.norm() < 1e-3 * model.weight() * 0.1,
            "step {k}: {moment}"
        );
    }
    for x in &plan.states {
        assert!((x.p - x0.p).norm() < 1e-4 && x.theta.norm() < 1e-4, "{x:?}");
    }
}

/// In a flight every force is zero and the CoM follows the parabola of its
/// take-off, `z(t) = z0 + vz t - g t^2 / 2`, exactly.
#[test]
fn flights_are_ballistic_and_land_in_the_band() {
    let pronk = Gait::preset(GaitPreset::Pronk);
    let (plan, model, _) = body_plan_of(&pronk, 0.3);
    let flight: Vec<usize> = (0..plan.steps())
        .filter(|&k| plan.stance[k].iter().all(|&s| !s))
        .collect();
    assert!(!flight.is_empty(), "the pronk has flights");
    for &k in &flight {
        assert!(plan.forces[k].iter().all(|f| f.norm() == 0.0));
    }
    let k0 = flight[0];
    let (t0, x0) = (plan.times[k0], plan.states[k0]);
    let mut k = k0;
    while k < plan.steps() && plan.stance[k].iter().all(|&s| !s) {
        let t = 0.5 * (plan.times[k] + plan.times[k + 1]);
        let dt = t - t0;
        let z = x0.p.z + x0.v.z * dt - 0.5 * model.gravity * dt * dt;
        let x = x0.p.x + x0.v.x * dt;
        let at = plan.at(t).state;
        assert!(
            (at.p.z - z).abs() < 1e-9 && (at.p.x - x).abs() < 1e-9,
            "t {t}"
        );
        assert!((at.omega - x0.omega).norm() < 1e-9, "no torque in the air");
        k += 1;
    }
    assert!(
        plan.landing_miss < 1e-3,
        "lands in its band: {}",
        plan.landing_miss
    );
}

/// A gait whose flight no stance can launch (all four legs up for 1.35 s
/// after a 0.15 s stance: a take-off at `g t_f / 2 = 6.6 m/s` needs 660 N a
/// foot for 0.15 s, where the legs hold 405 N) misses its landing band.
#[test]
fn an_impossible_flight_misses_its_landing() {
    let gait = Gait::new("long flight", 1.5, [LegPhases::new(0.0, 0.1); 4]).expect("valid");
    let (plan, _, _) = body_plan_of(&gait, 0.2);
    assert!(plan.landing_miss > 0.05, "{}", plan.landing_miss);
}

/// The nonlinear rigid body (rotation matrix, gyroscopic term) integrated
/// with RK4 from small rates agrees with one step of the linear map.
#[test]
fn one_step_matches_the_nonlinear_rigid_body() {
    let (_, _, model, _) = setup();
    let yaw = 0.4;
    let levers = [
        Vector3::new(0.35, 0.2, -0.5),
        Vector3::new(0.33, -0.22, -0.5),
        Vector3::new(-0.3, 0.2, -0.52),
        Vector3::new(-0.34, -0.2, -0.49),
    ];
    let f = [
        Vector3::new(10.0, -5.0, 150.0),
        Vector3::new(-4.0, 6.0, 120.0),
        Vector3::new(3.0, 2.0, 110.0),
        Vector3::new(-2.0, -3.0, 130.0),
    ];
    let x0 = SrbState {
        theta: Vector3::new(0.0, 0.0, yaw),
        p: Vector3::new(0.1, 0.0, 0.5),
        omega: Vector3::new(0.02, -0.03, 0.05),
        v: Vector3::new(0.5, 0.1, 0.0),
    };
    let h = 0.02;
    let tr = transition(&model, yaw, &levers, h);
    let u = SVector::<f64, 12>::from_fn(|i, _| f[i / 3][i % 3]);
    let linear = SrbState::from_vector(&tr.apply(&x0.to_vector(), &u));
    // RK4 of (R, p, w, v) with the world-frame inertia turning with R; the
    // lever arms are held (the feet move with the CoM over one short step).
    let i_b = model.inertia;
    let g = Vector3::new(0.0, 0.0, -model.gravity);
    let total: Vector3<f64> = f.iter().sum();
    let moment: Vector3<f64> = levers.iter().zip(&f).map(|(r, f)| r.cross(f)).sum();
    type S = (Matrix3<f64>, Vector3<f64>, Vector3<f64>, Vector3<f64>);
    let deriv = |s: &S| -> S {
        let (r, _, w, v) = s;
        let iw = r * i_b * r.transpose();
        let dw = iw.try_inverse().unwrap() * (moment - w.cross(&(iw * w)));
        (skew(w) * r, *v, dw, total / model.mass + g)
    };
    let add = |s: &S, d: &S, k: f64| -> S {
        (s.0 + d.0 * k, s.1 + d.1 * k, s.2 + d.2 * k, s.3 + d.3 * k)
    };
    let mut s: S = (
        *Rotation3::from_axis_angle(&Vector3::z_axis(), yaw).matrix(),
        x0.p,
        x0.omega,
        x0.v,
    );
    let n = 200;
    let dt = h / n as f64;
    for _ in 0..n {
        let k1 = deriv(&s);
        let k2 = deriv(&add(&s, &k1, dt / 2.0));
        let k3 = deriv(&add(&s, &k2, dt / 2.0));
        let k4 = deriv(&add(&s, &k3, dt));
        s = (
            s.0 + (k1.0 + k2.0 * 2.0 + k3.0 * 2.0 + k4.0) * (dt / 6.0),
            s.1 + (k1.1 + k2.1 * 2.0 + k3.1 * 2.0 + k4.1) * (dt / 6.0),
            s.2 + (k1.2 + k2.2 * 2.0 + k3.2 * 2.0 + k4.2) * (dt / 6.0),
            s.3 + (k1.3 + k2.3 * 2.0 + k3.3 * 2.0 + k4.3) * (dt / 6.0),
        );
    }
    let r = Rotation3::from_matrix(&s.0);
    let (roll, pitch, yaw1) = r.euler_angles();
    // Translation is exact; the rotation differs by the neglected gyroscopic
    // term and the small-angle map, second order in the rates.
    assert!((linear.p - s.1).norm() < 1e-9 && (linear.v - s.3).norm() < 1e-9);
    let dw = (linear.omega - s.2).norm();
    let rate_change = (s.2 - x0.omega).norm();
    assert!(
        rate_change > 0.05,
        "the forces turn the body: {rate_change}"
    );
    assert!(dw < 0.02 * rate_change, "{dw} of {rate_change}");
    let dtheta = (linear.theta - Vector3::new(roll, pitch, yaw1)).norm();
    assert!(dtheta < 1e-4, "{dtheta}");
}

/// Every preset's plan: swing feet push nothing, stance forces stay in their
/// pyramids and within the joints' share of their limits, and the states are
/// the model's own rollout of the forces.
#[test]
fn plans_obey_their_model_and_their_limits() {
    for p in GaitPreset::ALL {
        let gait = Gait::preset(p);
        let (plan, model, body) = body_plan_of(&gait, 0.5);
        for k in 0..plan.steps() {
            for leg in 0..4 {
                let f = plan.forces[k][leg];
                if !plan.stance[k][leg] {
                    assert_eq!(f.norm(), 0.0);
                    continue;
                }
                let slack = 1e-6 * model.weight();
                assert!(
                    f.x.abs().max(f.y.abs()) <= model.mu * f.z + slack,
                    "{p:?} {k} {leg} {f}"
                );
                let tau = plan.torque_per_force[k][leg] * f;
                assert!(
                    tau.amax() <= body.torque_share + 1e-6,
                    "{p:?} {k} {leg} {tau}"
                );
            }
        }
        // The interpolation at the step ends meets the next state (the model, exactly).
        for k in 0..plan.steps() {
            let end = plan.at(plan.times[k + 1] - 1e-12).state.to_vector();
            let next = plan.states[k + 1].to_vector();
            let err = (end - next).amax();
            assert!(err < 1e-6, "{p:?} step {k}: {err}");
        }
        assert_eq!(plan.states.len(), plan.steps() + 1);
    }
}

/// The sparse active-set method against clarabel on every preset's body
/// plan re-planned 50 ms into the settled walk from the plan before (warm,
/// the control loop's case): the two solve the same QP, so the plans agree
/// to the interior-point method's accuracy. Without a plan before (cold)
/// the default backend is clarabel itself.
#[test]
fn active_set_and_clarabel_give_the_same_body_plan() {
    use quadcore::plan::com::QpBackend;
    use quadcore::plan::srb::plan_srb;
    use quadcore::plan::verdict::settle;
    let (robot, settings, model, body) = setup();
    let clarabel = SrbSettings {
        backend: QpBackend::Clarabel,
        ..body
    };
    assert_eq!(body.backend, QpBackend::ActiveSet, "the default");
    let command = VelocityCommand {
        v: Vector2::new(0.5, 0.0),
        omega_z: 0.0,
    };
    let weight = model.weight();
    for preset in GaitPreset::ALL {
        let gait = Gait::preset(preset);
        let s =
            settle(&robot, &DEFAULT_STANDING_JOINTS, &gait, &command, &settings).expect("settles");
        let plan = plan_motion(
            &robot,
            &gait,
            &s.start,
            &command,
            &settings,
            Some((&s.previous, s.shift)),
        )
        .expect("planned");
        let previous = s.previous.body.as_ref().map(|b| (b, s.shift));
        for (mode, prev) in [("cold", None), ("warm", previous)] {
            let a = plan_srb(&robot, &model, &body, settings.com_height, &plan, prev)
                .expect("active set");
            let c = plan_srb(&robot, &model, &clarabel, settings.com_height, &plan, prev)
                .expect("clarabel");
            assert_eq!(a.steps(), c.steps());
            // The forces are weighed lightly (their cost is 1e-3 of the
            // weight squared): a diagonal pair's squeeze along its diagonal
            // moves nothing and costs almost nothing, and clarabel's
            // tolerance left the trot's feet 57 N apart from the optimum.
            // The costs say which plan is the optimum: never the active
            // set's above clarabel's.
            if mode == "cold" {
                assert_eq!(a.cost, c.cost, "{preset:?}: the first plan is clarabel's");
                assert_eq!(a.iterations, c.iterations);
            }
            let gap = (a.cost - c.cost) / c.cost.abs().max(1.0);
            assert!(
                gap < 1e-8,
                "{preset:?} {mode}: the active set's cost {} above clarabel's {}",
                a.cost,
                c.cost
            );
            assert!(
                gap > -1e-4,
                "{preset:?} {mode}: clarabel's cost {} far above {}",
                c.cost,
                a.cost
            );
            let mut worst_leg = 0.0f64;
            for k in 0..a.steps() {
                // What the dynamics fix, the net force, agrees closely; how
                // it is split between the feet is what the light force cost
                // leaves loose.
                let net = |f: &[Vector3<f64>; 4]| f.iter().sum::<Vector3<f64>>();
                let off = (net(&a.forces[k]) - net(&c.forces[k])).norm();
                assert!(
                    off < 2e-3 * weight,
                    "{preset:?} {mode} step {k}: net force {off} N apart"
                );
                for leg in 0..4 {
                    worst_leg = worst_leg.max((a.forces[k][leg] - c.forces[k][leg]).norm());
                }
                let (xa, xc) = (a.states[k + 1], c.states[k + 1]);
                assert!((xa.p - xc.p).norm() < 1e-4, "{preset:?} {mode} step {k}");
                assert!(
                    (xa.theta - xc.theta).norm() < 1e-4,
                    "{preset:?} {mode} step {k}"
                );
            }
            eprintln!("{preset:?} {mode}: cost gap {gap:e}, feet up to {worst_leg:.2} N apart, {} factorizations", a.iterations);
            // Re-planned from the plan before, every preset's working set
            // settles (the gallop's took partial steps to).
            assert!(
                mode == "cold" || !a.fell_back,
                "{preset:?}: fell back to clarabel"
            );
            let rows: u32 = a.active_rows.iter().map(|m| m.count_ones()).sum();
            assert!(
                preset == GaitPreset::Trot || rows > 0 || mode == "cold",
                "{preset:?}: rows held"
            );
        }
    }
}
