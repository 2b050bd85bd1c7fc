//! Rigid-body algorithms against closed-form solutions.

mod common;

use common::{max_abs_diff, urdf_with};
use nalgebra::{Matrix3, Vector3};
use quadcore::model::spatial::quat_to_matrix;
use quadcore::model::{aba, crba, model_from_urdf_str, nonlinear_effects, rnea, Data};

const G: f64 = 9.81;

/// One free body with its centre of mass off the frame origin.
fn free_body() -> (quadcore::model::Model, f64, Vector3<f64>, Matrix3<f64>) {
    let text = r#"<robot name="b"><link name="base"><inertial>
        <origin xyz="0.1 -0.05 0.2" rpy="0 0 0"/><mass value="3.0"/>
        <inertia ixx="0.3" ixy="0.01" ixz="-0.02" iyy="0.2" iyz="0.03" izz="0.25"/>
        </inertial></link></robot>"#;
    let ic = Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.2, 0.03, -0.02, 0.03, 0.25);
    (
        model_from_urdf_str(text).expect("valid"),
        3.0,
        Vector3::new(0.1, -0.05, 0.2),
        ic,
    )
}

/// Newton-Euler of one rigid body written out by hand: the generalized force
/// (force in I, moment about the frame origin in B) for accelerations `du`.
fn newton_euler(
    m: f64,
    c: &Vector3<f64>,
    ic: &Matrix3<f64>,
    q: &[f64],
    u: &[f64],
    du: &[f64],
) -> Vec<f64> {
    let r = quat_to_matrix(q[3], q[4], q[5], q[6]);
    let w = Vector3::new(u[3], u[4], u[5]);
    let dw = Vector3::new(du[3], du[4], du[5]);
    let a_origin = Vector3::new(du[0], du[1], du[2]);
    // com acceleration in I: a_o + R (dw x c + w x (w x c))
    let a_com = a_origin + r * (dw.cross(c) + w.cross(&w.cross(c)));
    let force = (a_com - Vector3::new(0.0, 0.0, -G)) * m;
    let force_b = r.transpose() * force;
    let moment = c.cross(&force_b) + ic * dw + w.cross(&(ic * w));
    vec![force.x, force.y, force.z, moment.x, moment.y, moment.z]
}

/// `check` on 50 random states (`q`, `u`, `du`) of the free body, drawn
/// from `seed`.
fn for_random_motions(seed: u64, mut check: impl FnMut(&[f64], &[f64], &[f64])) {
    let mut rng = common::Rng::new(seed);
    for _ in 0..50 {
        let q = rng.config(7);
        let u = rng.vec(6, 2.0);
        let du = rng.vec(6, 3.0);
        check(&q, &u, &du);
    }
}

#[test]
fn free_body_inverse_dynamics_is_newton_euler() {
    let (model, m, c, ic) = free_body();
    let mut data = Data::new(&model);
    for_random_motions(7, |q, u, du| {
        let tau = rnea(&model, &mut data, q, u, du).to_vec();
        let expected = newton_euler(m, &c, &ic, q, u, du);
        assert!(
            max_abs_diff(&tau, &expected) < 1e-12,
            "{tau:?} vs {expected:?}"
        );
    });
}

#[test]
fn free_body_forward_dynamics_inverts_newton_euler() {
    let (model, m, c, ic) = free_body();
    let mut data = Data::new(&model);
    for_random_motions(8, |q, u, du| {
        let wrench = newton_euler(m, &c, &ic, q, u, du);
        let got = aba(&model, &mut data, q, u, &wrench).to_vec();
        assert!(max_abs_diff(&got, du) < 1e-10, "{got:?} vs {du:?}");
    });
}

#[test]
fn free_body_in_free_fall_accelerates_with_gravity() {
    let (model, _, _, _) = free_body();
    let mut data = Data::new(&model);
    let q = [0.0, 0.0, 1.0, 0.9, 0.1, -0.3, 0.2];
    let q = {
        let mut q = q;
        let n = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
        q[3..7].iter_mut().for_each(|x| *x /= n);
        q
    };
    let ddu = aba(&model, &mut data, &q, &[0.0; 6], &[0.0; 6]).to_vec();
    assert!(
        max_abs_diff(&ddu, &[0.0, 0.0, -G, 0.0, 0.0, 0.0]) < 1e-12,
        "{ddu:?}"
    );
}

/// A pendulum on a floating base: point-like bob of mass m at distance l, small inertia.
fn pendulum(base_mass: f64) -> quadcore::model::Model {
    let inertia = base_mass * 0.1;
    let text = format!(
        r#"<robot name="p">
  <link name="base"><inertial><origin xyz="0 0 0"/><mass value="{base_mass}"/>
    <inertia ixx="{inertia}" ixy="0" ixz="0" iyy="{inertia}" iyz="0" izz="{inertia}"/></inertial></link>
  <joint name="swing" type="revolute"><parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="10"/></joint>
  <link name="arm"><inertial><origin xyz="0 0 -0.8"/><mass value="2.0"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/></inertial></link>
</robot>"#
    );
    model_from_urdf_str(&text).expect("valid pendulum")
}

#[test]
fn pendulum_joint_row_matches_closed_form() {
    let (m, l, iyy) = (2.0, 0.8, 0.02);
    let model = pendulum(5.0);
    let mut data = Data::new(&model);
    for &(qj, dq, ddq) in &[(0.3, 0.0, 0.0), (-1.1, 2.0, 0.5), (2.5, -1.5, -3.0)] {
        let q = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, qj];
        let u = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, dq];
        let du = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, ddq];
        let tau = rnea(&model, &mut data, &q, &u, &du).to_vec();
        // (I + m l^2) ddq + m g l sin q = tau
        let expected = (iyy + m * l * l) * ddq + m * G * l * qj.sin();
        assert!(
            (tau[6] - expected).abs() < 1e-12,
            "{} vs {expected}",
            tau[6]
        );
        // The base must push on the bob: m (a_com - g), a_com = ddq dp/dq + dq^2 d2p/dq2.
        let (s, c) = qj.sin_cos();
        let a_com = Vector3::new(
            -l * c * ddq + l * s * dq * dq,
            0.0,
            l * s * ddq + l * c * dq * dq,
        );
        let f = (a_com - Vector3::new(0.0, 0.0, -G)) * m + Vector3::new(0.0, 0.0, 5.0 * G);
        assert!(
            max_abs_diff(&tau[0..3], f.as_slice()) < 1e-12,
            "{:?} vs {f:?}",
            &tau[0..3]
        );
        let mm = crba(&model, &mut data, &q);
        assert!((mm[(6, 6)] - (iyy + m * l * l)).abs() < 1e-12);
    }
}

#[test]
fn pendulum_on_heavy_base_swings_like_fixed_pendulum() {
    let (m, l, iyy) = (2.0, 0.8, 0.02);
    let model = pendulum(1e9);
    let mut data = Data::new(&model);
    for &(qj, dq, tj) in &[(0.3, 0.0, 0.0), (-1.1, 2.0, 1.5), (2.5, -1.5, -4.0)] {
        let q = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, qj];
        let u = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, dq];
        let mut tau = [0.0; 7];
        tau[6] = tj;
        // Hold the base up against gravity so it stays (nearly) inertial.
        tau[2] = (1e9 + m) * G;
        let ddu = aba(&model, &mut data, &q, &u, &tau).to_vec();
        let expected = (tj - m * G * l * qj.sin()) / (iyy + m * l * l);
        assert!(
            (ddu[6] - expected).abs() < 1e-6 * expected.abs().max(1.0),
            "{} vs {expected}",
            ddu[6]
        );
    }
}

#[test]
fn nonlinear_effects_of_a_body_at_rest_are_its_weight() {
    let model = model_from_urdf_str(&urdf_with("")).expect("valid");
    let mut data = Data::new(&model);
    let h = nonlinear_effects(
        &model,
        &mut data,
        &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        &[0.0; 6],
    )
    .to_vec();
    assert!(
        max_abs_diff(&h, &[0.0, 0.0, 5.0 * G, 0.0, 0.0, 0.0]) < 1e-12,
        "{h:?}"
    );
}
