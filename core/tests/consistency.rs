//! The algorithms against each other and against finite differences.

mod common;

use common::{max_abs_diff, Rng};
use nalgebra::DVector;
use quadcore::model::config::integrate;
use quadcore::model::{
    aba, center_of_mass, crba, nonlinear_effects, rnea, Data, FootKinematics, Model, Quadruped,
};

fn random_state(rng: &mut Rng, model: &Model) -> (Vec<f64>, Vec<f64>) {
    (rng.config(model.nq()), rng.vec(model.nv(), 1.5))
}

/// `check(robot, data, rng, q, u)` on `n` random states of the default
/// robot drawn from `seed` (the check may draw more from `rng`).
fn for_random_states(
    seed: u64,
    n: usize,
    mut check: impl FnMut(&Quadruped, &mut Data, &mut Rng, &[f64], &[f64]),
) {
    let robot = common::robot();
    let mut data = Data::new(&robot.model);
    let mut rng = Rng::new(seed);
    for _ in 0..n {
        let (q, u) = random_state(&mut rng, &robot.model);
        check(&robot, &mut data, &mut rng, &q, &u);
    }
}

#[test]
fn rnea_is_linear_in_du_with_slope_crba() {
    for_random_states(1, 10, |robot, data, rng, q, u| {
        let model = &robot.model;
        let m = crba(model, data, q).clone();
        let h = nonlinear_effects(model, data, q, u).to_vec();
        let du = rng.vec(model.nv(), 2.0);
        let tau = rnea(model, data, q, u, &du).to_vec();
        let predicted = m * DVector::from_column_slice(&du) + DVector::from_column_slice(&h);
        assert!(max_abs_diff(&tau, predicted.as_slice()) < 1e-10);
    });
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let robot = common::robot();
    let model = &robot.model;
    let mut data = Data::new(model);
    let mut rng = Rng::new(2);
    for _ in 0..10 {
        let q = rng.config(model.nq());
        let m = crba(model, &mut data, &q).clone();
        assert!((&m - m.transpose()).amax() < 1e-14);
        assert!(m.clone().cholesky().is_some(), "M not positive definite");
        assert!((m[(0, 0)] - model.total_mass()).abs() < 1e-12);
    }
}

#[test]
fn aba_inverts_rnea() {
    for_random_states(3, 20, |robot, data, rng, q, u| {
        let model = &robot.model;
        let du = rng.vec(model.nv(), 3.0);
        let tau = rnea(model, data, q, u, &du).to_vec();
        let back = aba(model, data, q, u, &tau).to_vec();
        assert!(
            max_abs_diff(&back, &du) < 1e-9,
            "{}",
            max_abs_diff(&back, &du)
        );
    });
}

/// `q(t) = q (+) u t` is exact for constant `u`, so central differences along
/// it give `J u` (first derivative) and `dJ u` (second derivative).
#[test]
fn foot_jacobians_and_bias_match_finite_differences() {
    let robot = common::robot();
    let model = &robot.model;
    let mut data = Data::new(model);
    let mut feet = FootKinematics::new(model);
    let mut probe = FootKinematics::new(model);
    let mut rng = Rng::new(4);
    let eps = 1e-5;
    for _ in 0..10 {
        let (q, u) = random_state(&mut rng, model);
        feet.update(&robot, &mut data, &q, &u);
        let mut qp = vec![0.0; model.nq()];
        let mut qm = vec![0.0; model.nq()];
        integrate(&q, &u, eps, &mut qp);
        integrate(&q, &u, -eps, &mut qm);
        let mut pos_p = [nalgebra::Vector3::zeros(); 4];
        let mut ju_p: Vec<DVector<f64>> = Vec::new();
        probe.update(&robot, &mut data, &qp, &u);
        for (k, p) in pos_p.iter_mut().enumerate() {
            *p = probe.position[k];
            ju_p.push(&probe.jacobian[k] * DVector::from_column_slice(&u));
        }
        probe.update(&robot, &mut data, &qm, &u);
        for k in 0..4 {
            let v_fd = (pos_p[k] - probe.position[k]) / (2.0 * eps);
            let v = &feet.jacobian[k] * DVector::from_column_slice(&u);
            assert!((v_fd - &v).amax() < 1e-8, "J u: {v_fd} vs {v}");
            let ju_m = &probe.jacobian[k] * DVector::from_column_slice(&u);
            let a_fd = (&ju_p[k] - ju_m) / (2.0 * eps);
            let bias = DVector::from_column_slice(feet.bias[k].as_slice());
            assert!(
                (&a_fd - bias).amax() < 1e-7,
                "dJ u: {a_fd} vs {}",
                feet.bias[k]
            );
            let a_fd2 = (pos_p[k] - 2.0 * feet.position[k] + probe.position[k]) / (eps * eps);
            assert!(
                (a_fd2 - feet.bias[k]).amax() < 1e-3,
                "second difference {a_fd2}"
            );
        }
    }
}

#[test]
fn a_legs_kinematics_alone_are_those_of_the_whole_robot() {
    use quadcore::model::kinematics::{forward_kinematics, forward_kinematics_to, point_jacobian};
    let robot = common::robot();
    let model = &robot.model;
    let (mut whole, mut one) = (Data::new(model), Data::new(model));
    let mut rng = Rng::new(9);
    let (mut jw, mut jo) = (
        nalgebra::DMatrix::zeros(3, model.nv()),
        nalgebra::DMatrix::zeros(3, model.nv()),
    );
    for _ in 0..10 {
        let (q, _) = random_state(&mut rng, model);
        forward_kinematics(model, &mut whole, &q);
        for leg in &robot.legs {
            // From another configuration's poses: each the leg needs is redone.
            let (stale, _) = random_state(&mut rng, model);
            forward_kinematics(model, &mut one, &stale);
            forward_kinematics_to(model, &mut one, &q, leg.foot_body);
            point_jacobian(model, &whole, leg.foot_body, &leg.foot_offset, &mut jw);
            point_jacobian(model, &one, leg.foot_body, &leg.foot_offset, &mut jo);
            assert_eq!(jw, jo);
            assert_eq!(
                whole.x_world[leg.foot_body].trans,
                one.x_world[leg.foot_body].trans
            );
        }
    }
}

#[test]
fn com_jacobian_matches_finite_differences() {
    let eps = 1e-6;
    for_random_states(5, 10, |robot, data, _, q, u| {
        let model = &robot.model;
        center_of_mass(model, data, q);
        let v = &data.com_jacobian * DVector::from_column_slice(u);
        let mut qp = vec![0.0; model.nq()];
        let mut qm = vec![0.0; model.nq()];
        integrate(q, u, eps, &mut qp);
        integrate(q, u, -eps, &mut qm);
        let cp = center_of_mass(model, data, &qp);
        let cm = center_of_mass(model, data, &qm);
        assert!(((cp - cm) / (2.0 * eps) - v).amax() < 1e-8);
    });
}

/// Kinetic plus potential energy of the default robot.
fn energy(model: &Model, data: &mut Data, q: &[f64], u: &[f64]) -> f64 {
    let m = crba(model, data, q).clone();
    let uv = DVector::from_column_slice(u);
    let kinetic = 0.5 * uv.dot(&(m * &uv));
    let com = center_of_mass(model, data, q);
    kinetic - model.total_mass() * model.gravity.dot(&com)
}

/// Classical RK4 on the state (q, u) with `q` advanced on its manifold.
fn rk4_step(model: &Model, data: &mut Data, q: &mut Vec<f64>, u: &mut [f64], dt: f64) {
    let zero = vec![0.0; model.nv()];
    let nv = model.nv();
    let mut qs = vec![0.0; model.nq()];
    let k1a = aba(model, data, q, u, &zero).to_vec();
    let k1u = u.to_vec();
    let u2: Vec<f64> = (0..nv).map(|i| u[i] + 0.5 * dt * k1a[i]).collect();
    integrate(q, &k1u, 0.5 * dt, &mut qs);
    let k2a = aba(model, data, &qs, &u2, &zero).to_vec();
    let u3: Vec<f64> = (0..nv).map(|i| u[i] + 0.5 * dt * k2a[i]).collect();
    integrate(q, &u2, 0.5 * dt, &mut qs);
    let k3a = aba(model, data, &qs, &u3, &zero).to_vec();
    let u4: Vec<f64> = (0..nv).map(|i| u[i] + dt * k3a[i]).collect();
    integrate(q, &u3, dt, &mut qs);
    let k4a = aba(model, data, &qs, &u4, &zero).to_vec();
    let mean_u: Vec<f64> = (0..nv)
        .map(|i| (k1u[i] + 2.0 * u2[i] + 2.0 * u3[i] + u4[i]) / 6.0)
        .collect();
    let mut qn = vec![0.0; model.nq()];
    integrate(q, &mean_u, dt, &mut qn);
    *q = qn;
    for i in 0..nv {
        u[i] += dt / 6.0 * (k1a[i] + 2.0 * k2a[i] + 2.0 * k3a[i] + k4a[i]);
    }
}

fn energy_drift(dt: f64, duration: f64) -> f64 {
    let robot = common::robot();
    let model = &robot.model;
    let mut data = Data::new(model);
    let mut rng = Rng::new(6);
    let (mut q, mut u) = random_state(&mut rng, model);
    let e0 = energy(model, &mut data, &q, &u);
    let steps = (duration / dt).round() as usize;
    let mut worst: f64 = 0.0;
    for _ in 0..steps {
        rk4_step(model, &mut data, &mut q, &mut u, dt);
        worst = worst.max((energy(model, &mut data, &q, &u) - e0).abs());
    }
    worst / e0.abs()
}

/// With no torques and no contacts the robot is a conservative system: ABA
/// integrated accurately must keep its energy, better the smaller the step.
#[test]
fn aba_conserves_energy_of_a_free_robot() {
    let coarse = energy_drift(2e-3, 0.5);
    let fine = energy_drift(1e-3, 0.5);
    assert!(fine < 1e-6, "relative energy drift {fine:e} at dt = 1 ms");
    assert!(
        fine < coarse / 3.0,
        "drift does not shrink with the step: {coarse:e} -> {fine:e}"
    );
}
