//! The base state estimator against analytic ground truth: the default robot's
//! base on a smooth path with roll/pitch/yaw and height oscillations, trotting
//! (stance feet fixed on flat ground, swing feet on arcs), joint angles from
//! per-leg Gauss-Newton IK and joint rates from the foot Jacobians. Sensors are
//! synthesized from the truth (IMU at the base origin), with seeded noise
//! where stated.

// Index loops read closer to the maths here.
#![allow(clippy::needless_range_loop)]

use std::sync::OnceLock;

use nalgebra::{DMatrix, Matrix3, UnitQuaternion, Vector3};
use quadcore::estimate::{EstimateError, Estimator, EstimatorInput, EstimatorParams, STATE_DIM};
use quadcore::model::default_robot::{default_robot, DEFAULT_STANDING_JOINTS};
use quadcore::model::{forward_kinematics, point_jacobian, point_position, Data, Quadruped};

// ---------------------------------------------------------------- allocation counter

#[path = "support/alloc_count.rs"]
mod alloc_count;
use alloc_count::count as count_allocations;
#[path = "support/rng.rs"]
mod rng;
use rng::XorShift;

// ---------------------------------------------------------------- ground truth

type V3 = Vector3<f64>;

const DT: f64 = 0.0025; // 400 Hz
const DURATION: f64 = 10.0;
const GAIT_PERIOD: f64 = 0.5;
const SWING_FRACTION: f64 = 0.4;
const SWING_HEIGHT: f64 = 0.08;
/// Gait phase offsets, LF RF LH RH (trot; all four feet down at t = 0).
const OFFSETS: [f64; 4] = [0.45, 0.95, 0.95, 0.45];

#[derive(Clone, Copy)]
struct Slip {
    leg: usize,
    t0: f64,
    duration: f64,
    delta: V3,
}

#[derive(Clone)]
struct Sample {
    q: [f64; 19],
    u: [f64; 18],
    acc: V3,
    contacts: [bool; 4],
}

struct Path {
    h0: f64,
    nominal: [V3; 4],
    radius: [f64; 4],
    slip: Option<Slip>,
}

impl Path {
    fn new(robot: &Quadruped, slip: Option<Slip>) -> Self {
        let model = &robot.model;
        let mut data = Data::new(model);
        let mut q = [0.0; 19];
        q[3] = 1.0;
        q[7..].copy_from_slice(&DEFAULT_STANDING_JOINTS);
        forward_kinematics(model, &mut data, &q);
        let nominal = std::array::from_fn(|k| {
            let l = &robot.legs[k];
            point_position(&data, l.foot_body, &l.foot_offset)
        });
        Self {
            h0: robot.standing_height(&DEFAULT_STANDING_JOINTS),
            nominal,
            radius: std::array::from_fn(|k| robot.legs[k].foot_radius),
            slip,
        }
    }

    fn base_position(&self, t: f64) -> V3 {
        V3::new(
            0.3 * t + 0.02 * (6.0 * t).sin(),
            0.02 * (2.0 * t).sin(),
            self.h0 + 0.01 * (4.0 * t).sin(),
        )
    }
    fn base_velocity(&self, t: f64) -> V3 {
        V3::new(
            0.3 + 0.12 * (6.0 * t).cos(),
            0.04 * (2.0 * t).cos(),
            0.04 * (4.0 * t).cos(),
        )
    }
    fn base_acceleration(&self, t: f64) -> V3 {
        V3::new(
            -0.72 * (6.0 * t).sin(),
            -0.08 * (2.0 * t).sin(),
            -0.16 * (4.0 * t).sin(),
        )
    }
    fn euler(t: f64) -> (f64, f64, f64) {
        (
            0.03 * (3.0 * t).sin(),
            0.04 * (2.5 * t + 0.5).sin(),
            0.1 * (0.5 * t).sin(),
        )
    }
    fn orientation(t: f64) -> UnitQuaternion<f64> {
        let (r, p, y) = Self::euler(t);
        UnitQuaternion::from_euler_angles(r, p, y)
    }
    /// Base-frame angular velocity (central difference of the analytic attitude).
    fn angular_velocity(t: f64) -> V3 {
        let h = 1e-5;
        (Self::orientation(t - h).inverse() * Self::orientation(t + h)).scaled_axis() / (2.0 * h)
    }

    /// (stance index n, phase in [0, 1)) of leg k at time t.
    fn phase(k: usize, t: f64) -> (i64, f64) {
        let x = t / GAIT_PERIOD + OFFSETS[k];
        let n = x.floor();
        (n as i64, x - n)
    }

    /// Where stance n of leg k puts the foot (before any slip): under the hip
    /// at mid-stance.
    fn foothold(&self, k: usize, n: i64) -> V3 {
        let t_td = (n as f64 - OFFSETS[k] + SWING_FRACTION) * GAIT_PERIOD;
        let t_mid = t_td + 0.5 * (1.0 - SWING_FRACTION) * GAIT_PERIOD;
        let (_, _, yaw) = Self::euler(t_mid);
        let b = self.base_position(t_mid);
        let off = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw) * self.nominal[k];
        V3::new(b.x + off.x, b.y + off.y, self.radius[k])
    }

    /// Slip offset of leg k during stance n at time t (t within that stance).
    fn slip_offset(&self, k: usize, n: i64, t: f64) -> V3 {
        match self.slip {
            Some(s) if s.leg == k && Self::phase(k, s.t0).0 == n && t > s.t0 => {
                let x = ((t - s.t0) / s.duration).min(1.0);
                s.delta * (0.5 - 0.5 * (std::f64::consts::PI * x).cos())
            }
            _ => V3::zeros(),
        }
    }

    fn stance_end(&self, k: usize, n: i64) -> V3 {
        let t_end = (n as f64 + 1.0 - OFFSETS[k]) * GAIT_PERIOD;
        self.foothold(k, n) + self.slip_offset(k, n, t_end)
    }

    fn foot(&self, k: usize, t: f64) -> (V3, bool) {
        let (n, ph) = Self::phase(k, t);
        if ph < SWING_FRACTION {
            let s = ph / SWING_FRACTION;
            let a = self.stance_end(k, n - 1);
            let b = self.foothold(k, n);
            let w = 0.5 - 0.5 * (std::f64::consts::PI * s).cos();
            let mut p = a + (b - a) * w;
            p.z = self.radius[k]
                + SWING_HEIGHT * (0.5 - 0.5 * (2.0 * std::f64::consts::PI * s).cos());
            (p, false)
        } else {
            (self.foothold(k, n) + self.slip_offset(k, n, t), true)
        }
    }
}

/// The whole trajectory at 400 Hz, t = 0 .. DURATION inclusive.
fn generate(slip: Option<Slip>) -> Vec<Sample> {
    let robot = default_robot();
    let model = &robot.model;
    let path = Path::new(&robot, slip);
    let mut data = Data::new(model);
    let mut jac = DMatrix::zeros(3, model.nv());
    let mut joints = DEFAULT_STANDING_JOINTS;
    let steps = (DURATION / DT).round() as usize;
    let mut out = Vec::with_capacity(steps + 1);
    for i in 0..=steps {
        let t = i as f64 * DT;
        let pb = path.base_position(t);
        let rot = Path::orientation(t);
        let mut q = [0.0; 19];
        q[0..3].copy_from_slice(pb.as_slice());
        q[3..7].copy_from_slice(&[rot.w, rot.i, rot.j, rot.k]);
        let mut contacts = [false; 4];
        let mut targets = [V3::zeros(); 4];
        for k in 0..4 {
            let (p, c) = path.foot(k, t);
            targets[k] = p;
            contacts[k] = c;
        }
        // Gauss-Newton IK, leg by leg (the legs are independent).
        for k in 0..4 {
            let leg = &robot.legs[k];
            for _ in 0..30 {
                q[7..].copy_from_slice(&joints);
                forward_kinematics(model, &mut data, &q);
                let e = targets[k] - point_position(&data, leg.foot_body, &leg.foot_offset);
                if e.norm() < 1e-13 {
                    break;
                }
                point_jacobian(model, &data, leg.foot_body, &leg.foot_offset, &mut jac);
                let j3: Matrix3<f64> = jac.fixed_view::<3, 3>(0, 6 + 3 * k).into_owned();
                let dq = j3.lu().solve(&e).expect("IK Jacobian is regular");
                for d in 0..3 {
                    joints[3 * k + d] += dq[d];
                }
            }
        }
        q[7..].copy_from_slice(&joints);
        forward_kinematics(model, &mut data, &q);
        for k in 0..4 {
            let leg = &robot.legs[k];
            let err = (targets[k] - point_position(&data, leg.foot_body, &leg.foot_offset)).norm();
            assert!(err < 1e-9, "IK failed for leg {k} at t = {t}: {err}");
        }
        // Joint rates: J_leg dq = v_foot - J_base u_base.
        let mut u = [0.0; 18];
        u[0..3].copy_from_slice(path.base_velocity(t).as_slice());
        u[3..6].copy_from_slice(Path::angular_velocity(t).as_slice());
        for k in 0..4 {
            let leg = &robot.legs[k];
            let h = 1e-6;
            let v_foot = (path.foot(k, t + h).0 - path.foot(k, t - h).0) / (2.0 * h);
            let v_foot = if contacts[k] && path.slip.is_none() {
                V3::zeros()
            } else {
                v_foot
            };
            point_jacobian(model, &data, leg.foot_body, &leg.foot_offset, &mut jac);
            let mut rhs = v_foot;
            for c in 0..6 {
                rhs -= jac.fixed_view::<3, 1>(0, c).into_owned() * u[c];
            }
            let j3: Matrix3<f64> = jac.fixed_view::<3, 3>(0, 6 + 3 * k).into_owned();
            let dq = j3.lu().solve(&rhs).expect("leg Jacobian is regular");
            for d in 0..3 {
                u[6 + 3 * k + d] = dq[d];
            }
        }
        // Warm start of the next IK: one step along the joint rates.
        for j in 0..12 {
            joints[j] += u[6 + j] * DT;
        }
        out.push(Sample {
            q,
            u,
            acc: path.base_acceleration(t),
            contacts,
        });
    }
    out
}

fn truth() -> &'static [Sample] {
    static TRUTH: OnceLock<Vec<Sample>> = OnceLock::new();
    TRUTH.get_or_init(|| generate(None))
}

// ---------------------------------------------------------------- sensors and runs

/// Seeded Gaussian noise (xorshift + Box-Muller).
struct Noise(XorShift);
impl Noise {
    /// Uniform in (0, 1): never 0, whose logarithm the Gaussian takes.
    fn uniform(&mut self) -> f64 {
        ((self.0.step() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    }
}

#[derive(Clone, Copy)]
struct SensorNoise {
    gyro: f64,
    accel: f64,
    encoder: f64,
    joint_velocity: f64,
    /// White noise on the IMU's attitude estimate, rad per axis.
    attitude: f64,
}
const NO_NOISE: SensorNoise = SensorNoise {
    gyro: 0.0,
    accel: 0.0,
    encoder: 0.0,
    joint_velocity: 0.0,
    attitude: 0.0,
};
const REALISTIC: SensorNoise = SensorNoise {
    gyro: 0.01,
    accel: 0.1,
    encoder: 1e-3,
    joint_velocity: 0.05,
    attitude: 0.0,
};

fn sensors(s: &Sample, noise: SensorNoise, rng: &mut Noise) -> EstimatorInput {
    let mut input = EstimatorInput::from_generalized(DT, &s.q, &s.u, &s.acc, s.contacts);
    for i in 0..3 {
        input.imu_angular_velocity[i] += noise.gyro * rng.gauss();
        input.imu_linear_acceleration[i] += noise.accel * rng.gauss();
    }
    for j in 0..12 {
        input.joint_positions[j] += noise.encoder * rng.gauss();
        input.joint_velocities[j] += noise.joint_velocity * rng.gauss();
    }
    if noise.attitude > 0.0 {
        let [w, x, y, z] = input.imu_orientation;
        let e = V3::new(rng.gauss(), rng.gauss(), rng.gauss()) * noise.attitude;
        let r = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z))
            * UnitQuaternion::from_scaled_axis(e);
        input.imu_orientation = [r.w, r.i, r.j, r.k];
    }
    input
}

struct RunStats {
    vel_rms: f64,
    vel_max: f64,
    pos_final: f64,
    pos_max: f64,
    height_max: f64,
    spd_ok: bool,
    slips_flagged: usize,
    vel_max_after: f64,
}

fn run(samples: &[Sample], noise: SensorNoise, seed: u64, check_spd: bool, after: f64) -> RunStats {
    run_with(samples, point_feet(), noise, seed, check_spd, after)
}

fn run_with(
    samples: &[Sample],
    params: EstimatorParams,
    noise: SensorNoise,
    seed: u64,
    check_spd: bool,
    after: f64,
) -> RunStats {
    let robot = default_robot();
    let mut est = Estimator::new(&robot, params);
    let s0 = &samples[0];
    let mut j0 = [0.0; 12];
    j0.copy_from_slice(&s0.q[7..]);
    est.reset(
        &V3::new(s0.q[0], s0.q[1], s0.q[2]),
        &V3::new(s0.u[0], s0.u[1], s0.u[2]),
        [s0.q[3], s0.q[4], s0.q[5], s0.q[6]],
        &j0,
    )
    .unwrap();
    let mut rng = Noise(XorShift(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1));
    let mut st = RunStats {
        vel_rms: 0.0,
        vel_max: 0.0,
        pos_final: 0.0,
        pos_max: 0.0,
        height_max: 0.0,
        spd_ok: true,
        slips_flagged: 0,
        vel_max_after: 0.0,
    };
    let mut sum2 = 0.0;
    for (i, s) in samples.iter().enumerate().skip(1) {
        let input = sensors(s, noise, &mut rng);
        let e = est.update(&input).expect("valid input is accepted");
        let ev = (e.velocity - V3::new(s.u[0], s.u[1], s.u[2])).norm();
        let ep = e.position - V3::new(s.q[0], s.q[1], s.q[2]);
        sum2 += ev * ev;
        st.vel_max = st.vel_max.max(ev);
        if i as f64 * DT > after {
            st.vel_max_after = st.vel_max_after.max(ev);
        }
        st.pos_max = st.pos_max.max(ep.norm());
        st.height_max = st.height_max.max(ep.z.abs());
        st.pos_final = ep.norm();
        st.slips_flagged += e.slipping.iter().filter(|&&x| x).count();
        if check_spd && i % 10 == 0 {
            let p = est.covariance();
            let asym = (p - p.transpose()).abs().max();
            let spd = p.cholesky().is_some();
            if asym > 1e-9 * p.abs().max() || !spd {
                st.spd_ok = false;
            }
        }
    }
    st.vel_rms = (sum2 / (samples.len() - 1) as f64).sqrt();
    st
}

fn report(name: &str, s: &RunStats) {
    println!(
        "{{\"run\":\"{name}\",\"vel_rms\":{:.5},\"vel_max\":{:.5},\"vel_max_after\":{:.5},\"pos_final\":{:.5},\"pos_max\":{:.5},\"height_max\":{:.5},\"slip_flags\":{}}}",
        s.vel_rms, s.vel_max, s.vel_max_after, s.pos_final, s.pos_max, s.height_max, s.slips_flagged
    );
}

// ---------------------------------------------------------------- tests

#[test]
fn synthetic_truth_is_consistent() {
    let t = truth();
    assert_eq!(t.len(), 4001);
    // All four feet down at t = 0, two at a time in swing later (trot).
    assert_eq!(t[0].contacts, [true; 4]);
    let swing2 = t
        .iter()
        .filter(|s| s.contacts.iter().filter(|&&c| !c).count() == 2)
        .count();
    assert!(swing2 > 1000);
    // The IMU helper: specific force R^T (a - g) has +g along the vertical.
    let s = &t[100];
    let input = EstimatorInput::from_generalized(DT, &s.q, &s.u, &s.acc, s.contacts);
    let r =
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(s.q[3], s.q[4], s.q[5], s.q[6]));
    let back = r * input.imu_linear_acceleration - V3::new(0.0, 0.0, 9.81);
    assert!((back - s.acc).norm() < 1e-12);
}

#[test]
fn noiseless_tracks_truth() {
    let st = run(truth(), NO_NOISE, 1, false, 0.0);
    report("noiseless", &st);
    assert!(st.vel_max < 1e-2, "velocity error max {}", st.vel_max);
    assert!(st.pos_final < 1e-2, "position drift {}", st.pos_final);
    assert!(st.pos_max < 1e-2, "position error max {}", st.pos_max);
    assert_eq!(st.slips_flagged, 0);
}

#[test]
fn realistic_noise_within_bounds_and_covariance_spd() {
    for seed in [7u64, 8] {
        let st = run(truth(), REALISTIC, seed, true, 0.0);
        report(&format!("noisy_seed{seed}"), &st);
        assert!(st.vel_rms < 0.05, "velocity RMS {}", st.vel_rms);
        assert!(st.pos_final < 0.05, "position drift {}", st.pos_final);
        assert!(st.pos_max < 0.05, "position error max {}", st.pos_max);
        assert!(st.spd_ok, "covariance lost symmetry or definiteness");
    }
}

#[test]
fn attitude_noise_degrades_gracefully() {
    // The IMU's attitude estimate with 0.3 degree white noise per axis on top
    // of the realistic sensor noise.
    let noise = SensorNoise {
        attitude: 0.005,
        ..REALISTIC
    };
    let st = run(truth(), noise, 11, true, 0.0);
    report("noisy_attitude_0.005rad", &st);
    assert!(st.vel_rms < 0.06, "velocity RMS {}", st.vel_rms);
    assert!(st.pos_max < 0.05, "position error max {}", st.pos_max);
    assert!(st.spd_ok);
}

#[test]
fn recovers_from_a_wrong_initial_state() {
    // Reset 0.5 m/s and 3 cm off; the legs pull the velocity back within
    // 0.1 s, the height within 0.5 s (horizontal position is unobservable: its
    // offset stays).
    let t = truth();
    let robot = default_robot();
    let mut est = Estimator::new(&robot, point_feet());
    let s0 = &t[0];
    let mut j0 = [0.0; 12];
    j0.copy_from_slice(&s0.q[7..]);
    est.reset(
        &(V3::new(s0.q[0], s0.q[1], s0.q[2]) + V3::new(0.03, 0.0, 0.03)),
        &(V3::new(s0.u[0], s0.u[1], s0.u[2]) + V3::new(-0.4, 0.3, 0.0)),
        [s0.q[3], s0.q[4], s0.q[5], s0.q[6]],
        &j0,
    )
    .unwrap();
    let mut rng = Noise(XorShift(5));
    for (i, s) in t.iter().enumerate().skip(1).take(400) {
        let e = est.update(&sensors(s, REALISTIC, &mut rng)).unwrap();
        let ev = (e.velocity - V3::new(s.u[0], s.u[1], s.u[2])).norm();
        let ez = (e.position.z - s.q[2]).abs();
        if i >= 40 {
            assert!(ev < 0.1, "velocity error {ev} at step {i}");
        }
        if i >= 200 {
            assert!(ez < 0.01, "height error {ez} at step {i}");
        }
    }
}

#[test]
fn slipping_foot_does_not_diverge() {
    // LF is in stance from t = 2.05 s to 2.35 s; it slides 5 cm forward and
    // sideways over 50 ms at t = 2.1 s and stays there until liftoff.
    let slip = Slip {
        leg: 0,
        t0: 2.1,
        duration: 0.05,
        delta: V3::new(0.04, 0.03, 0.0),
    };
    let (n, ph) = Path::phase(0, slip.t0);
    assert!(
        ph > SWING_FRACTION + 0.05 && ph < 0.8,
        "slip not in stance: n {n}, phase {ph}"
    );
    let samples = generate(Some(slip));
    for noise in [NO_NOISE, REALISTIC] {
        let st = run(&samples, noise, 3, true, 2.5);
        report(
            if noise.gyro == 0.0 {
                "slip_noiseless"
            } else {
                "slip_noisy"
            },
            &st,
        );
        assert!(st.slips_flagged > 0, "the slip was not detected");
        assert!(st.pos_max < 0.03, "position error max {}", st.pos_max);
        assert!(st.vel_max < 0.3, "velocity error max {}", st.vel_max);
        assert!(
            st.vel_max_after < 0.15,
            "velocity error after the slip {}",
            st.vel_max_after
        );
        assert!(st.spd_ok);
    }
    // For comparison: without the gate the slipping foot drags the base along.
    let ungated = EstimatorParams {
        velocity_gate: f64::INFINITY,
        ..point_feet()
    };
    let st = run_with(&samples, ungated, NO_NOISE, 3, true, 2.5);
    report("slip_noiseless_no_gate", &st);
    assert!(
        st.pos_max < 0.05,
        "position error max without the gate {}",
        st.pos_max
    );
}

fn started() -> (Estimator, EstimatorInput) {
    let t = truth();
    let robot = default_robot();
    let mut est = Estimator::new(&robot, point_feet());
    let first = EstimatorInput::from_generalized(DT, &t[0].q, &t[0].u, &t[0].acc, t[0].contacts);
    est.reset_on_ground(&first).unwrap();
    let mut last = first;
    for s in &t[1..40] {
        last = EstimatorInput::from_generalized(DT, &s.q, &s.u, &s.acc, s.contacts);
        est.update(&last).unwrap();
    }
    (est, last)
}

#[test]
fn bad_input_is_rejected_and_the_estimate_kept() {
    let (mut est, good) = started();
    let before = *est.estimate();
    let x_before = *est.state();
    let p_before = *est.covariance();
    let mut cases: Vec<(EstimatorInput, EstimateError)> = Vec::new();
    let mut i = good;
    i.dt = f64::NAN;
    cases.push((i, EstimateError::BadTimeStep));
    let mut i = good;
    i.dt = 0.0;
    cases.push((i, EstimateError::BadTimeStep));
    let mut i = good;
    i.dt = 1.0;
    cases.push((i, EstimateError::BadTimeStep));
    let mut i = good;
    i.imu_orientation[2] = f64::NAN;
    cases.push((i, EstimateError::NonFinite("imu_orientation")));
    let mut i = good;
    i.imu_orientation = [0.0; 4];
    cases.push((i, EstimateError::ZeroQuaternion));
    let mut i = good;
    i.imu_angular_velocity.y = f64::INFINITY;
    cases.push((i, EstimateError::NonFinite("imu_angular_velocity")));
    let mut i = good;
    i.imu_linear_acceleration.z = f64::NAN;
    cases.push((i, EstimateError::NonFinite("imu_linear_acceleration")));
    let mut i = good;
    i.joint_positions[5] = f64::NAN;
    cases.push((i, EstimateError::NonFinite("joint_positions")));
    let mut i = good;
    i.joint_velocities[11] = f64::NEG_INFINITY;
    cases.push((i, EstimateError::NonFinite("joint_velocities")));
    for (n, (input, want)) in cases.iter().enumerate() {
        assert_eq!(est.update(input).unwrap_err(), *want);
        let e = est.estimate();
        assert!(e.last_rejected);
        assert_eq!(e.rejected_updates, before.rejected_updates + n as u64 + 1);
        assert_eq!(e.position, before.position);
        assert_eq!(e.velocity, before.velocity);
        assert_eq!(e.orientation, before.orientation);
        assert_eq!(e.foot_positions, before.foot_positions);
        assert_eq!(e.updates, before.updates);
        assert_eq!(*est.state(), x_before);
        assert_eq!(*est.covariance(), p_before);
    }
    // A good sample afterwards is accepted and clears the flag.
    let e = est.update(&good).unwrap();
    assert!(!e.last_rejected);
    assert_eq!(e.updates, before.updates + 1);
}

#[test]
fn reset_and_params_are_checked() {
    let robot = default_robot();
    let mut est = Estimator::new(&robot, point_feet());
    let input = EstimatorInput {
        dt: DT,
        joint_positions: DEFAULT_STANDING_JOINTS,
        ..EstimatorInput::default()
    };
    assert_eq!(est.update(&input).unwrap_err(), EstimateError::NotReset);
    assert_eq!(
        est.reset(
            &V3::new(f64::NAN, 0.0, 0.0),
            &V3::zeros(),
            [1.0, 0.0, 0.0, 0.0],
            &DEFAULT_STANDING_JOINTS
        ),
        Err(EstimateError::NonFinite("reset base state"))
    );
    assert!(!est.is_reset());
    let bad = EstimatorParams {
        velocity_noise: -1.0,
        ..point_feet()
    };
    assert_eq!(est.set_params(bad), Err(EstimateError::BadParams));
    // Standing still on flat ground: reset_on_ground puts the feet on it and
    // a second of updates keeps everything in place.
    est.reset_on_ground(&input).unwrap();
    let h = robot.standing_height(&DEFAULT_STANDING_JOINTS);
    assert!((est.estimate().position.z - h).abs() < 1e-12);
    for _ in 0..400 {
        est.update(&input).unwrap();
    }
    let e = est.estimate();
    assert!((e.position - V3::new(0.0, 0.0, h)).norm() < 1e-9);
    assert!(e.velocity.norm() < 1e-9);
    for k in 0..4 {
        assert!((e.foot_positions[k].z - robot.legs[k].foot_radius).abs() < 1e-9);
    }
}

#[test]
fn q_and_u_follow_the_project_conventions() {
    let (est, last) = started();
    let e = *est.estimate();
    let q = est.q(&last.joint_positions);
    let u = est.u(&last.joint_velocities);
    assert_eq!(&q[0..3], e.position.as_slice());
    assert_eq!(&q[3..7], &e.orientation);
    assert_eq!(&q[7..], &last.joint_positions);
    assert_eq!(&u[0..3], e.velocity.as_slice());
    assert_eq!(&u[3..6], last.imu_angular_velocity.as_slice());
    assert_eq!(&u[6..], &last.joint_velocities);
    let s = &truth()[39];
    for i in 0..19 {
        assert!((q[i] - s.q[i]).abs() < 1e-3, "q[{i}]");
    }
    for i in 0..18 {
        assert!((u[i] - s.u[i]).abs() < 1e-2, "u[{i}]");
    }
    assert_eq!(est.state().len(), STATE_DIM);
}

#[test]
fn update_does_not_allocate() {
    let t = truth();
    let robot = default_robot();
    let mut est = Estimator::new(&robot, point_feet());
    let inputs: Vec<EstimatorInput> = t[..400]
        .iter()
        .map(|s| EstimatorInput::from_generalized(DT, &s.q, &s.u, &s.acc, s.contacts))
        .collect();
    let mut bad = inputs[5];
    bad.joint_positions[0] = f64::NAN;
    est.reset_on_ground(&inputs[0]).unwrap();
    assert!(count_allocations(|| drop(std::hint::black_box(vec![1u8; 16]))) >= 1);
    let n = count_allocations(|| {
        for input in &inputs[1..] {
            std::hint::black_box(est.update(input).is_ok());
            std::hint::black_box(est.update(&bad).is_err());
            std::hint::black_box(est.q(&input.joint_positions));
            std::hint::black_box(est.u(&input.joint_velocities));
        }
    });
    assert_eq!(n, 0, "update allocated {n} times");
    assert_eq!(est.estimate().updates, 399);
    assert_eq!(est.estimate().rejected_updates, 399);
}

/// The synthetic truth holds each stance foot's contact point fixed (point feet):
/// no rolling correction.
fn point_feet() -> EstimatorParams {
    EstimatorParams {
        foot_rolling: false,
        ..EstimatorParams::default()
    }
}

/// At touchdown the foot is still moving (the end of the swing, the impact):
/// its first contact samples must not be read as a fixed foot, or the base
/// velocity jumps by the foot's speed. The robot is at rest in the air, then
/// lands with its knees still flexing at 4 rad/s for two samples.
#[test]
fn a_foot_moving_at_touchdown_does_not_throw_the_velocity() {
    let robot = default_robot();
    let at_rest = EstimatorInput {
        dt: DT,
        joint_positions: DEFAULT_STANDING_JOINTS,
        ..EstimatorInput::default()
    };
    let landing = |params: EstimatorParams| {
        let mut est = Estimator::new(&robot, params);
        est.reset_on_ground(&at_rest).unwrap();
        let airborne = EstimatorInput {
            contacts: [false; 4],
            ..at_rest
        };
        for _ in 0..20 {
            est.update(&airborne).unwrap();
        }
        let mut impact = at_rest;
        for (j, v) in impact.joint_velocities.iter_mut().enumerate() {
            if j % 3 == 2 {
                *v = 4.0;
            }
        }
        let mut worst: f64 = 0.0;
        for k in 0..12 {
            let input = if k < 2 { impact } else { at_rest };
            est.update(&input).unwrap();
            worst = worst.max(est.estimate().velocity.norm());
        }
        worst
    };
    let settled = landing(EstimatorParams::default());
    let at_once = landing(EstimatorParams {
        contact_settle: 0.0,
        ..EstimatorParams::default()
    });
    println!("largest base speed after the landing: {settled:.4} m/s (settle 10 ms), {at_once:.4} m/s (no settle)");
    assert!(settled < 0.02, "{settled}");
    // The same landing read at once moves the estimate: the check above can fail.
    assert!(at_once > 10.0 * settled.max(0.01), "{at_once}");
}
