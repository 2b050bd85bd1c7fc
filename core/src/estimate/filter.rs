//! The linear Kalman filter over leg odometry and the IMU (see the module docs).

use nalgebra::{Cholesky, Matrix3, SMatrix, SVector, Vector3};

use super::types::{
    state_foot, BaseEstimate, EstimateError, EstimatorInput, EstimatorParams, GRAVITY, STATE_DIM,
    STATE_POSITION as IP, STATE_VELOCITY as IV,
};
use crate::model::spatial::quat_to_matrix;
use crate::model::{forward_kinematics_velocity, point_position, point_velocity, Data, Quadruped};

type State = SVector<f64, STATE_DIM>;
type Cov = SMatrix<f64, STATE_DIM, STATE_DIM>;
type Vec3 = Vector3<f64>;

/// Base state estimator: build once with [`Estimator::new`], [`Estimator::reset`]
/// it at a known state, then call [`Estimator::update`] once per sensor sample.
#[derive(Clone, Debug)]
pub struct Estimator {
    robot: Quadruped,
    data: Data,
    params: EstimatorParams,
    x: State,
    p: Cov,
    estimate: BaseEstimate,
    /// World acceleration of the previous accepted update (trapezoid rule).
    prev_acc: Option<Vec3>,
    is_reset: bool,
    /// How long each foot has been in contact (0 while in the air), s.
    contact_age: [f64; 4],
}

/// Foot points relative to the base, in the base frame, and their velocities
/// from the joint rates alone (`J_leg dq`), base frame.
struct LegKinematics {
    pos: [Vec3; 4],
    vel: [Vec3; 4],
    /// Angular velocity of each foot body relative to the base, base frame.
    omega: [Vec3; 4],
}

impl Estimator {
    /// An estimator for `robot`; call [`Estimator::reset`] (or
    /// [`Estimator::reset_on_ground`]) before the first update. Invalid
    /// parameters are kept but make every reset fail with
    /// [`EstimateError::BadParams`].
    pub fn new(robot: &Quadruped, params: EstimatorParams) -> Self {
        Self {
            robot: robot.clone(),
            data: Data::new(&robot.model),
            params,
            x: State::zeros(),
            p: Cov::identity(),
            estimate: BaseEstimate::zero(),
            prev_acc: None,
            is_reset: false,
            contact_age: [0.0; 4],
        }
    }

    pub fn params(&self) -> &EstimatorParams {
        &self.params
    }

    /// Changes the tuning; takes effect at the next update (the state is kept).
    pub fn set_params(&mut self, params: EstimatorParams) -> Result<(), EstimateError> {
        if !params.valid() {
            return Err(EstimateError::BadParams);
        }
        self.params = params;
        Ok(())
    }

    pub fn robot(&self) -> &Quadruped {
        &self.robot
    }

    /// Whether a reset has succeeded (updates are refused before).
    pub fn is_reset(&self) -> bool {
        self.is_reset
    }

    /// The latest estimate.
    pub fn estimate(&self) -> &BaseEstimate {
        &self.estimate
    }

    /// The filter state `[p; v; f_LF; f_RF; f_LH; f_RH]` (all in I).
    pub fn state(&self) -> &SVector<f64, STATE_DIM> {
        &self.x
    }

    /// The filter covariance (18 x 18, same order as [`Estimator::state`]).
    pub fn covariance(&self) -> &SMatrix<f64, STATE_DIM, STATE_DIM> {
        &self.p
    }

    /// Starts the filter at a known base state; the feet are placed by forward
    /// kinematics at `joint_positions` (all taken as in contact).
    pub fn reset(
        &mut self,
        base_position: &Vector3<f64>,
        base_velocity: &Vector3<f64>,
        orientation: [f64; 4],
        joint_positions: &[f64; 12],
    ) -> Result<(), EstimateError> {
        if !self.params.valid() {
            return Err(EstimateError::BadParams);
        }
        let rot = unit_rotation(&orientation)?;
        if base_position
            .iter()
            .chain(base_velocity.iter())
            .any(|x| !x.is_finite())
        {
            return Err(EstimateError::NonFinite("reset base state"));
        }
        if joint_positions.iter().any(|x| !x.is_finite()) {
            return Err(EstimateError::NonFinite("joint_positions"));
        }
        let kin = self.leg_kinematics(joint_positions, &[0.0; 12]);
        let pr = &self.params;
        let vp = pr.initial_position_std.powi(2);
        let vv = pr.initial_velocity_std.powi(2);
        let vf = pr.initial_foot_std.powi(2) + pr.kinematics_noise.powi(2);
        self.x = State::zeros();
        self.x.fixed_rows_mut::<3>(IP).copy_from(base_position);
        self.x.fixed_rows_mut::<3>(IV).copy_from(base_velocity);
        self.p = Cov::zeros();
        for k in 0..4 {
            let f = base_position + rot.0 * kin.pos[k];
            self.x.fixed_rows_mut::<3>(state_foot(k)).copy_from(&f);
        }
        // A foot placed from the base inherits the base's position error.
        let blocks = [
            IP,
            state_foot(0),
            state_foot(1),
            state_foot(2),
            state_foot(3),
        ];
        for &i in &blocks {
            for &j in &blocks {
                for d in 0..3 {
                    self.p[(i + d, j + d)] = vp;
                }
            }
        }
        for k in 0..4 {
            for d in 0..3 {
                self.p[(state_foot(k) + d, state_foot(k) + d)] += vf;
            }
        }
        for d in 0..3 {
            self.p[(IV + d, IV + d)] = vv;
        }
        self.prev_acc = None;
        self.is_reset = true;
        // Reset with the feet on the ground: settled.
        self.contact_age = [f64::INFINITY; 4];
        self.estimate = BaseEstimate::zero();
        self.estimate.orientation = rot.1;
        self.estimate.contacts = [true; 4];
        self.fill_estimate();
        Ok(())
    }

    /// Starts the filter from one sensor sample with the robot at rest on the
    /// ground: base at x = y = 0, zero velocity, orientation from the IMU, the
    /// height such that the stance feet (all feet if none is in contact) touch
    /// the ground plane on average (`ground_height`, 0 when the
    /// pseudo-measurement is off).
    pub fn reset_on_ground(&mut self, input: &EstimatorInput) -> Result<(), EstimateError> {
        let rot = unit_rotation(&input.imu_orientation)?;
        if input.joint_positions.iter().any(|x| !x.is_finite()) {
            return Err(EstimateError::NonFinite("joint_positions"));
        }
        let kin = self.leg_kinematics(&input.joint_positions, &[0.0; 12]);
        let any = input.contacts.iter().any(|&c| c);
        let ground = self.params.ground_height.unwrap_or(0.0);
        let (mut sum, mut n) = (0.0, 0.0);
        for k in 0..4 {
            if input.contacts[k] || !any {
                let z = (rot.0 * kin.pos[k]).z - self.robot.legs[k].foot_radius;
                sum += z;
                n += 1.0;
            }
        }
        let height = ground - sum / n;
        self.reset(
            &Vector3::new(0.0, 0.0, height),
            &Vector3::zeros(),
            input.imu_orientation,
            &input.joint_positions,
        )
    }

    /// One filter step with the sensors of `input` (see the module docs).
    /// On error the estimate is left as it was and the rejection is counted.
    pub fn update(&mut self, input: &EstimatorInput) -> Result<&BaseEstimate, EstimateError> {
        match self.step(input) {
            Ok(()) => {
                self.estimate.last_rejected = false;
                Ok(&self.estimate)
            }
            Err(e) => {
                self.estimate.last_rejected = true;
                self.estimate.rejected_updates += 1;
                Err(e)
            }
        }
    }

    fn step(&mut self, input: &EstimatorInput) -> Result<(), EstimateError> {
        if !self.is_reset {
            return Err(EstimateError::NotReset);
        }
        input.check(self.params.max_dt)?;
        let (rot, quat) = unit_rotation(&input.imu_orientation)?;
        let pr = self.params;
        let dt = input.dt;
        let omega = input.imu_angular_velocity;
        let kin = self.leg_kinematics(&input.joint_positions, &input.joint_velocities);
        let (x0, p0) = (self.x, self.p);

        // Prediction.
        let acc_now = rot * input.imu_linear_acceleration + Vec3::new(0.0, 0.0, -GRAVITY);
        let acc = match self.prev_acc {
            Some(a) => 0.5 * (a + acc_now),
            None => acc_now,
        };
        let v = self.x.fixed_rows::<3>(IV).into_owned();
        let dp = v * dt + 0.5 * dt * dt * acc;
        {
            let mut pos = self.x.fixed_rows_mut::<3>(IP);
            pos += dp;
        }
        {
            let mut vel = self.x.fixed_rows_mut::<3>(IV);
            vel += acc * dt;
        }
        self.predict_covariance(dt, &input.contacts);

        // Leg velocity measurements of the settled stance feet and their gate,
        // against the prediction.
        let ages: [f64; 4] = std::array::from_fn(|k| {
            if input.contacts[k] {
                self.contact_age[k] + dt
            } else {
                0.0
            }
        });
        let settled: [bool; 4] =
            std::array::from_fn(|k| input.contacts[k] && ages[k] > pr.contact_settle);
        let mut z_vel = [Vec3::zeros(); 4];
        let mut pass = [false; 4];
        let s_inv = (self.p.fixed_view::<3, 3>(IV, IV)
            + Matrix3::identity() * pr.velocity_noise.powi(2))
        .try_inverse();
        let v_pred = self.x.fixed_rows::<3>(IV).into_owned();
        for k in 0..4 {
            if !settled[k] {
                continue;
            }
            // A sphere foot rolls: its centre moves over the ground at
            // omega_foot x (r e_z), about r / leg length of the body speed.
            let radius = if pr.foot_rolling {
                self.robot.legs[k].foot_radius
            } else {
                0.0
            };
            let rolling = (rot * (omega + kin.omega[k])).cross(&Vec3::new(0.0, 0.0, radius));
            z_vel[k] = rolling - rot * (kin.vel[k] + omega.cross(&kin.pos[k]));
            let y = z_vel[k] - v_pred;
            pass[k] = match &s_inv {
                Some(si) => y.dot(&(si * y)) <= pr.velocity_gate,
                None => true,
            };
        }
        let stance = settled.iter().filter(|&&c| c).count();
        if stance > 0 && !pass.iter().any(|&p| p) {
            pass = settled;
        }
        let mut slipping = [false; 4];
        for k in 0..4 {
            slipping[k] = settled[k] && !pass[k];
            if slipping[k] {
                let extra = (pr.foot_noise_swing.powi(2) - pr.foot_noise_stance.powi(2)) * dt;
                for d in 0..3 {
                    let i = state_foot(k) + d;
                    self.p[(i, i)] += extra.max(0.0);
                }
            }
        }

        // Relative foot positions (every foot).
        let r_kin = pr.kinematics_noise.powi(2);
        for k in 0..4 {
            let z = rot * kin.pos[k];
            let pred = self.x.fixed_rows::<3>(state_foot(k)) - self.x.fixed_rows::<3>(IP);
            self.update_rows(state_foot(k), Some(IP), &(z - pred), r_kin)?;
        }

        // Flat ground under the stance feet.
        if let Some(ground) = pr.ground_height {
            let r_h = pr.foot_height_noise.powi(2);
            for (k, &slip) in slipping.iter().enumerate() {
                if !input.contacts[k] || slip {
                    continue;
                }
                let i = state_foot(k) + 2;
                let y = ground + self.robot.legs[k].foot_radius - self.x[i];
                self.update_rows(i, None, &SVector::<f64, 1>::new(y), r_h)?;
            }
        }

        // Base velocity from the stance legs that passed the gate.
        let r_vel = pr.velocity_noise.powi(2);
        for k in 0..4 {
            if !pass[k] || !input.contacts[k] {
                continue;
            }
            let y = z_vel[k] - self.x.fixed_rows::<3>(IV);
            self.update_rows(IV, None, &y, r_vel)?;
        }

        // Keep P symmetric; undo the step on any numerical trouble.
        self.p = 0.5 * (self.p + self.p.transpose());
        let finite = self.x.iter().all(|v| v.is_finite()) && self.p.iter().all(|v| v.is_finite());
        let positive = (0..STATE_DIM).all(|i| self.p[(i, i)] > 0.0);
        if !finite || !positive {
            self.x = x0;
            self.p = p0;
            return Err(EstimateError::Numerical);
        }

        self.prev_acc = Some(acc_now);
        self.contact_age = ages;
        let e = &mut self.estimate;
        e.orientation = quat;
        e.angular_velocity = omega;
        e.contacts = input.contacts;
        e.slipping = slipping;
        e.time += dt;
        e.updates += 1;
        self.fill_estimate();
        Ok(())
    }

    /// `P = F P F^T + Q` with `F = [I dt I 0; 0 I 0; 0 0 I]`, written out by blocks.
    fn predict_covariance(&mut self, dt: f64, contacts: &[bool; 4]) {
        let pr = &self.params;
        // Rows: P[p,:] += dt P[v,:]; then columns: P[:,p] += dt P[:,v].
        for j in 0..STATE_DIM {
            for d in 0..3 {
                let add = dt * self.p[(IV + d, j)];
                self.p[(IP + d, j)] += add;
            }
        }
        for i in 0..STATE_DIM {
            for d in 0..3 {
                let add = dt * self.p[(i, IV + d)];
                self.p[(i, IP + d)] += add;
            }
        }
        let qa = pr.accel_noise.powi(2);
        let qpp = qa * dt * dt * dt / 3.0 + pr.position_noise.powi(2) * dt;
        let qpv = qa * dt * dt / 2.0;
        let qvv = qa * dt;
        for d in 0..3 {
            self.p[(IP + d, IP + d)] += qpp;
            self.p[(IP + d, IV + d)] += qpv;
            self.p[(IV + d, IP + d)] += qpv;
            self.p[(IV + d, IV + d)] += qvv;
        }
        for (k, &c) in contacts.iter().enumerate() {
            let s = if c {
                pr.foot_noise_stance
            } else {
                pr.foot_noise_swing
            };
            for d in 0..3 {
                let i = state_foot(k) + d;
                self.p[(i, i)] += s * s * dt;
            }
        }
    }

    /// Kalman update of a measurement whose row `d` (of `M`) reads state
    /// `plus + d` minus state `minus + d` (if any): every measurement of this
    /// filter has that form, so `P H^T` is a difference of columns of `P`.
    /// `y` is the innovation, `r` the isotropic noise variance.
    fn update_rows<const M: usize>(
        &mut self,
        plus: usize,
        minus: Option<usize>,
        y: &SVector<f64, M>,
        r: f64,
    ) -> Result<(), EstimateError> {
        let mut pht = SMatrix::<f64, STATE_DIM, M>::zeros();
        for d in 0..M {
            let mut col = self.p.column(plus + d).into_owned();
            if let Some(m) = minus {
                col -= self.p.column(m + d);
            }
            pht.set_column(d, &col);
        }
        let mut s = SMatrix::<f64, M, M>::identity() * r;
        for d in 0..M {
            let mut row = pht.row(plus + d).into_owned();
            if let Some(m) = minus {
                row -= pht.row(m + d);
            }
            for e in 0..M {
                s[(d, e)] += row[e];
            }
        }
        let chol = Cholesky::new(s).ok_or(EstimateError::Numerical)?;
        // K^T = S^-1 H P.
        let kt: SMatrix<f64, M, STATE_DIM> = chol.solve(&pht.transpose());
        self.x += kt.transpose() * y;
        self.p -= pht * kt;
        Ok(())
    }

    fn fill_estimate(&mut self) {
        let e = &mut self.estimate;
        e.position = self.x.fixed_rows::<3>(IP).into_owned();
        e.velocity = self.x.fixed_rows::<3>(IV).into_owned();
        let sd = |i: usize, p: &Cov| {
            Vec3::new(p[(i, i)], p[(i + 1, i + 1)], p[(i + 2, i + 2)]).map(f64::sqrt)
        };
        e.position_std = sd(IP, &self.p);
        e.velocity_std = sd(IV, &self.p);
        for k in 0..4 {
            e.foot_positions[k] = self.x.fixed_rows::<3>(state_foot(k)).into_owned();
            e.foot_std[k] = sd(state_foot(k), &self.p);
        }
    }

    fn leg_kinematics(&mut self, joints: &[f64; 12], rates: &[f64; 12]) -> LegKinematics {
        let mut q = [0.0; 19];
        q[3] = 1.0;
        q[7..].copy_from_slice(joints);
        let mut u = [0.0; 18];
        u[6..].copy_from_slice(rates);
        forward_kinematics_velocity(&self.robot.model, &mut self.data, &q, &u);
        let mut out = LegKinematics {
            pos: [Vec3::zeros(); 4],
            vel: [Vec3::zeros(); 4],
            omega: [Vec3::zeros(); 4],
        };
        for (k, leg) in self.robot.legs.iter().enumerate() {
            out.pos[k] = point_position(&self.data, leg.foot_body, &leg.foot_offset);
            out.vel[k] = point_velocity(&self.data, leg.foot_body, &leg.foot_offset);
            out.omega[k] = self.data.x_world[leg.foot_body].rot * self.data.v[leg.foot_body].w;
        }
        out
    }

    /// The generalized position (19) for the controller: estimated base
    /// position, the orientation, and `joints` (usually the latest encoders).
    pub fn q(&self, joints: &[f64; 12]) -> [f64; 19] {
        let e = &self.estimate;
        let mut q = [0.0; 19];
        q[0..3].copy_from_slice(e.position.as_slice());
        q[3..7].copy_from_slice(&e.orientation);
        q[7..].copy_from_slice(joints);
        q
    }

    /// The generalized velocity (18): estimated base velocity in I, the base
    /// angular velocity in the base frame, and `joint_velocities`.
    pub fn u(&self, joint_velocities: &[f64; 12]) -> [f64; 18] {
        let e = &self.estimate;
        let mut u = [0.0; 18];
        u[0..3].copy_from_slice(e.velocity.as_slice());
        u[3..6].copy_from_slice(e.angular_velocity.as_slice());
        u[6..].copy_from_slice(joint_velocities);
        u
    }
}

/// Rotation matrix and normalized (w, x, y, z) of a possibly unnormalized quaternion.
fn unit_rotation(q: &[f64; 4]) -> Result<(Matrix3<f64>, [f64; 4]), EstimateError> {
    if q.iter().any(|x| !x.is_finite()) {
        return Err(EstimateError::NonFinite("orientation"));
    }
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    if n <= 1e-6 {
        return Err(EstimateError::ZeroQuaternion);
    }
    let u = [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
    Ok((quat_to_matrix(u[0], u[1], u[2], u[3]), u))
}
