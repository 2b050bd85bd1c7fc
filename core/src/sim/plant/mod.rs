//! The rapier world of one robot and its conversion to and from the model's
//! generalized coordinates.
//!
//! [`Plant::new`] (in `build`) turns the model into the world; the rest of
//! this module steps it and reads its state and sensors back.

mod build;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rapier3d_f64::math::{Matrix as GMat, Pose as GPose, Rotation as GQuat, Vector as GVec};
use rapier3d_f64::prelude::{
    ColliderHandle, Multibody, MultibodyIndex, PhysicsWorld, RigidBodyHandle,
};

use super::noise::NoiseRng;
use super::{PlantSettings, PlantState, Sensors, SimError, StepReport};
use crate::model::spatial::{Mat3, Vec3};

/// Number of actuated joints the plant drives.
const NJ: usize = 12;
/// Gap below which two shapes count as touching (m).
pub const TOUCH_DISTANCE: f64 = 0.001;
/// Largest base coordinate (m) [`Plant::reset`] accepts.
const MAX_POSITION: f64 = 1e4;
/// Largest velocity entry (m/s, rad/s) [`Plant::reset`] accepts.
const MAX_SPEED: f64 = 1e3;

#[inline]
fn gv(v: &Vec3) -> GVec {
    GVec::new(v.x, v.y, v.z)
}

#[inline]
fn nv(v: GVec) -> Vec3 {
    Vec3::new(v.x, v.y, v.z)
}

fn gmat(m: &Mat3) -> GMat {
    GMat::from_cols(
        GVec::new(m[(0, 0)], m[(1, 0)], m[(2, 0)]),
        GVec::new(m[(0, 1)], m[(1, 1)], m[(2, 1)]),
        GVec::new(m[(0, 2)], m[(1, 2)], m[(2, 2)]),
    )
}

fn gquat(m: &Mat3) -> GQuat {
    GQuat::from_mat3(&gmat(m)).normalize()
}

/// The simulated robot: a rapier multibody on flat ground.
pub struct Plant {
    settings: PlantSettings,
    world: PhysicsWorld,
    multibody: MultibodyIndex,
    /// Rigid body of each model body (index 0 = base).
    bodies: Vec<RigidBodyHandle>,
    /// Multibody link id of each model body.
    links: Vec<usize>,
    /// Index in rapier's generalized velocity of each joint (model order).
    dofs: [usize; NJ],
    parents: [usize; NJ],
    /// Joint axis in the child body frame.
    axes: [Vec3; NJ],
    effort: [f64; NJ],
    /// Base centre of mass in the base frame.
    base_com: Vec3,
    feet: [ColliderHandle; 4],
    /// The ground's collider.
    ground: ColliderHandle,
    time: f64,
    prev_base_velocity: Vec3,
    base_acceleration: Vec3,
    foot_forces: [Vector3<f64>; 4],
    push_force: Vec3,
    push_remaining: f64,
    applied: [f64; NJ],
    non_finite_count: u64,
    /// Set when a step left a non-finite state; steps are skipped until a reset.
    diverged: bool,
    rng: NoiseRng,
}

/// A copy that steps on exactly as the original would: rapier's world is
/// state (bodies, colliders, joints, contacts with their warm-start
/// impulses, islands, broad phase) plus solver workspaces, and only the
/// state is copied; the copy builds its own workspaces. What lets a search
/// try pushes on one walking state without walking up to it again.
impl Clone for Plant {
    fn clone(&self) -> Self {
        let w = &self.world;
        let world = PhysicsWorld {
            gravity: w.gravity,
            integration_parameters: w.integration_parameters,
            islands: w.islands.clone(),
            broad_phase: w.broad_phase.clone(),
            narrow_phase: w.narrow_phase.clone(),
            bodies: w.bodies.clone(),
            colliders: w.colliders.clone(),
            impulse_joints: w.impulse_joints.clone(),
            multibody_joints: w.multibody_joints.clone(),
            soft_bodies: w.soft_bodies.clone(),
            ccd_solver: w.ccd_solver.clone(),
            ..PhysicsWorld::default()
        };
        Self {
            settings: self.settings,
            world,
            multibody: self.multibody,
            bodies: self.bodies.clone(),
            links: self.links.clone(),
            dofs: self.dofs,
            parents: self.parents,
            axes: self.axes,
            effort: self.effort,
            base_com: self.base_com,
            feet: self.feet,
            ground: self.ground,
            time: self.time,
            prev_base_velocity: self.prev_base_velocity,
            base_acceleration: self.base_acceleration,
            foot_forces: self.foot_forces,
            push_force: self.push_force,
            push_remaining: self.push_remaining,
            applied: self.applied,
            non_finite_count: self.non_finite_count,
            diverged: self.diverged,
            rng: self.rng.clone(),
        }
    }
}

impl Plant {
    pub fn settings(&self) -> &PlantSettings {
        &self.settings
    }

    /// Simulated time since the last reset (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Physics time step (s).
    pub fn dt(&self) -> f64 {
        self.settings.dt
    }

    /// Effort limits used to clamp torques (infinite where the URDF gives none).
    pub fn effort_limits(&self) -> &[f64; NJ] {
        &self.effort
    }

    /// Torques applied in the last step, after clamping and NaN removal.
    pub fn applied_torques(&self) -> &[f64; NJ] {
        &self.applied
    }

    /// True when a step left a non-finite state: further steps do nothing until
    /// [`Plant::reset`].
    pub fn diverged(&self) -> bool {
        self.diverged
    }

    /// Non-finite torques met since the plant was built.
    pub fn non_finite_torque_count(&self) -> u64 {
        self.non_finite_count
    }

    /// Puts the robot at generalized position `q` (19) with velocity `u` (18),
    /// resets time, pushes and the IMU's acceleration memory, and reseeds the
    /// noise generator. The quaternion is normalized; joints outside their
    /// limits are accepted (the limit constraints push them back). Wrong
    /// lengths, non-finite numbers, a zero quaternion, base coordinates beyond
    /// 1e4 m or velocity entries beyond 1e3 are errors and change nothing.
    pub fn reset(&mut self, q: &[f64], u: &[f64]) -> Result<(), SimError> {
        if q.len() != 7 + NJ {
            return Err(SimError::State(format!(
                "q has {} numbers, the plant needs {}",
                q.len(),
                7 + NJ
            )));
        }
        if u.len() != 6 + NJ {
            return Err(SimError::State(format!(
                "u has {} numbers, the plant needs {}",
                u.len(),
                6 + NJ
            )));
        }
        if let Some(i) = q.iter().position(|x| !x.is_finite()) {
            return Err(SimError::State(format!("q[{i}] is not finite")));
        }
        if let Some(i) = u.iter().position(|x| !x.is_finite()) {
            return Err(SimError::State(format!("u[{i}] is not finite")));
        }
        if let Some(i) = q[..3].iter().position(|x| x.abs() > MAX_POSITION) {
            return Err(SimError::State(format!(
                "q[{i}] = {} is farther than {MAX_POSITION} m from the origin",
                q[i]
            )));
        }
        if let Some(i) = u.iter().position(|x| x.abs() > MAX_SPEED) {
            return Err(SimError::State(format!(
                "|u[{i}]| = {} exceeds {MAX_SPEED}",
                u[i].abs()
            )));
        }
        let qn = (q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6]).sqrt();
        if qn < 1e-9 {
            return Err(SimError::State("the base quaternion is zero".into()));
        }
        let rot = GQuat::from_xyzw(q[4] / qn, q[5] / qn, q[6] / qn, q[3] / qn);
        let pos = GVec::new(q[0], q[1], q[2]);

        let PhysicsWorld {
            bodies: rb_set,
            multibody_joints,
            ..
        } = &mut self.world;
        for h in &self.bodies {
            if let Some(rb) = rb_set.get_mut(*h) {
                rb.reset_forces(false);
                rb.reset_torques(false);
            }
        }
        if let Some(base) = rb_set.get_mut(self.bodies[0]) {
            base.set_position(GPose::from_parts(pos, rot), true);
        }
        let mb = multibody_joints
            .get_multibody_mut(self.multibody)
            .ok_or_else(|| SimError::Model("multibody missing".into()))?;
        let mut disp = [0.0; 6 + NJ];
        for j in 0..NJ {
            let cur = joint_angle(mb, self.links[j + 1]);
            disp[self.dofs[j]] = q[7 + j] - cur;
        }
        mb.apply_displacements(&disp[..mb.ndofs()]);
        mb.forward_kinematics(rb_set, true);
        mb.update_rigid_bodies(rb_set, true);

        // Velocities: rapier's free root moves with the velocity of the base's
        // centre of mass and the angular velocity in I.
        let w_world = rot * GVec::new(u[3], u[4], u[5]);
        let v_origin = GVec::new(u[0], u[1], u[2]);
        let v_com = v_origin + w_world.cross(rot * gv(&self.base_com));
        {
            let mut gv_mut = mb.generalized_velocity_mut();
            for k in 0..3 {
                gv_mut[k] = v_com[k];
                gv_mut[3 + k] = w_world[k];
            }
            for j in 0..NJ {
                gv_mut[self.dofs[j]] = u[6 + j];
            }
        }
        if let Some(rb) = rb_set.get_mut(self.bodies[0]) {
            rb.set_linvel(v_com, true);
            rb.set_angvel(w_world, true);
        }

        self.time = 0.0;
        self.prev_base_velocity = Vec3::new(u[0], u[1], u[2]);
        self.base_acceleration = Vec3::zeros();
        self.foot_forces = [Vector3::zeros(); 4];
        self.push_force = Vec3::zeros();
        self.push_remaining = 0.0;
        self.applied = [0.0; NJ];
        self.rng = NoiseRng::new(self.settings.noise.seed);
        self.diverged = false;
        Ok(())
    }

    /// Applies `force_world` (N, in I) at the base's centre of mass for
    /// `duration` seconds from the next step on (rounded to whole steps),
    /// replacing any push in progress. A non-finite force or duration is an
    /// error and changes nothing.
    pub fn push(&mut self, force_world: Vector3<f64>, duration: f64) -> Result<(), SimError> {
        if !force_world.iter().all(|x| x.is_finite()) || !duration.is_finite() {
            return Err(SimError::State(
                "push force and duration must be finite".into(),
            ));
        }
        self.push_force = force_world;
        self.push_remaining = duration.max(0.0);
        Ok(())
    }

    /// Advances the plant by one time step with joint torques `tau`
    /// (canonical order, N m). Non-finite torques are applied as 0 and counted;
    /// torques beyond the effort limit are clamped to it.
    pub fn step(&mut self, tau: &[f64; NJ]) -> StepReport {
        let mut report = StepReport::default();
        for (j, t) in tau.iter().enumerate() {
            let mut t = *t;
            if !t.is_finite() {
                t = 0.0;
                report.non_finite_torques += 1;
            }
            let lim = self.effort[j];
            if t.abs() > lim {
                t = t.clamp(-lim, lim);
                report.clamped_torques += 1;
            }
            self.applied[j] = t;
        }
        self.non_finite_count += report.non_finite_torques as u64;
        if self.diverged {
            // Never hand rapier a non-finite world; time stands still too.
            return report;
        }

        let rb_set = &mut self.world.bodies;
        for h in &self.bodies {
            if let Some(rb) = rb_set.get_mut(*h) {
                rb.reset_forces(false);
                rb.reset_torques(false);
            }
        }
        for j in 0..NJ {
            let t = self.applied[j];
            if t == 0.0 {
                continue;
            }
            let child = self.bodies[j + 1];
            let parent = self.bodies[self.parents[j]];
            let axis_world = match rb_set.get(child) {
                Some(rb) => rb.position().rotation * gv(&self.axes[j]),
                None => continue,
            };
            if let Some(rb) = rb_set.get_mut(child) {
                rb.add_torque(axis_world * t, false);
            }
            if let Some(rb) = rb_set.get_mut(parent) {
                rb.add_torque(axis_world * -t, false);
            }
        }
        let dt = self.settings.dt;
        if self.push_remaining > 0.5 * dt {
            if let Some(rb) = rb_set.get_mut(self.bodies[0]) {
                rb.add_force(gv(&self.push_force), false);
            }
            self.push_remaining -= dt;
        }

        self.world.step();
        self.time += dt;

        let state = self.state();
        let v = Vec3::new(state.u[0], state.u[1], state.u[2]);
        self.base_acceleration = (v - self.prev_base_velocity) / dt;
        self.prev_base_velocity = v;
        self.update_foot_forces();
        report.state_finite = state.is_finite();
        self.diverged = !report.state_finite;
        report
    }

    fn update_foot_forces(&mut self) {
        let dt = self.settings.dt;
        for (k, foot) in self.feet.iter().enumerate() {
            let mut f = GVec::ZERO;
            for pair in self.world.narrow_phase.contact_pairs_with(*foot) {
                // Impulses are those applied to collider 1's body.
                let sign = if pair.collider1 == *foot { 1.0 } else { -1.0 };
                for m in pair.solver_manifolds() {
                    for pt in &m.points {
                        let on1 =
                            m.data.normal * -pt.data.impulse + pt.data.warmstart_tangent_world;
                        f += on1 * sign;
                    }
                }
            }
            self.foot_forces[k] = nv(f / dt);
        }
    }

    /// Whether anything but a foot touches the ground after the last step
    /// (within [`TOUCH_DISTANCE`]): the base or a leg's bone, a robot that is
    /// down or a knee that hit. The solver's own contacts include predicted
    /// ones, centimetres apart, so the distance decides.
    pub fn body_on_ground(&self) -> bool {
        self.world
            .narrow_phase
            .contact_pairs_with(self.ground)
            .filter(|pair| {
                let other = if pair.collider1 == self.ground {
                    pair.collider2
                } else {
                    pair.collider1
                };
                !self.feet.contains(&other)
            })
            .flat_map(|pair| pair.manifolds())
            .flat_map(|m| &m.points)
            .any(|p| p.dist <= TOUCH_DISTANCE)
    }

    /// Ground-truth state in the model's conventions.
    pub fn state(&self) -> PlantState {
        let mut out = PlantState {
            q: [0.0; 7 + NJ],
            u: [0.0; 6 + NJ],
            time: self.time,
        };
        let Some(base) = self.world.bodies.get(self.bodies[0]) else {
            return out;
        };
        let pose = base.position();
        let rot = pose.rotation;
        out.q[0] = pose.translation.x;
        out.q[1] = pose.translation.y;
        out.q[2] = pose.translation.z;
        out.q[3] = rot.w;
        out.q[4] = rot.x;
        out.q[5] = rot.y;
        out.q[6] = rot.z;
        let Some(mb) = self.world.multibody_joints.get_multibody(self.multibody) else {
            return out;
        };
        let vel = mb.generalized_velocity();
        let v_com = GVec::new(vel[0], vel[1], vel[2]);
        let w_world = GVec::new(vel[3], vel[4], vel[5]);
        let v_origin = v_com - w_world.cross(rot * gv(&self.base_com));
        let w_body = rot.inverse() * w_world;
        for k in 0..3 {
            out.u[k] = v_origin[k];
            out.u[3 + k] = w_body[k];
        }
        for j in 0..NJ {
            out.q[7 + j] = joint_angle(mb, self.links[j + 1]);
            out.u[6 + j] = vel[self.dofs[j]];
        }
        out
    }

    /// Centre of each foot's contact sphere in I (m), LF, RF, LH, RH: where
    /// the ground forces of [`Self::foot_forces`] act, one foot radius above
    /// the ground in stance.
    pub fn foot_centers(&self) -> [Vector3<f64>; 4] {
        self.feet.map(|h| {
            self.world
                .colliders
                .get(h)
                .map_or(Vector3::repeat(f64::NAN), |c| {
                    let t = c.position().translation;
                    Vector3::new(t.x, t.y, t.z)
                })
        })
    }

    /// Ground force on each foot in I (N) from the last step, normal and friction.
    pub fn foot_forces(&self) -> &[Vector3<f64>; 4] {
        &self.foot_forces
    }

    /// Sensor readings, with the configured noise (advances the noise generator).
    pub fn sensors(&mut self) -> Sensors {
        let s = self.state();
        let n = self.settings.noise;
        let mut joint_positions = [0.0; NJ];
        let mut joint_velocities = [0.0; NJ];
        for j in 0..NJ {
            joint_positions[j] = s.q[7 + j] + self.rng.normal(n.encoder_position_std);
            joint_velocities[j] = s.u[6 + j] + self.rng.normal(n.encoder_velocity_std);
        }
        let rot = UnitQuaternion::from_quaternion(Quaternion::new(s.q[3], s.q[4], s.q[5], s.q[6]));
        let rot_noisy = if n.orientation_std > 0.0 {
            let e = Vec3::new(
                self.rng.normal(n.orientation_std),
                self.rng.normal(n.orientation_std),
                self.rng.normal(n.orientation_std),
            );
            rot * UnitQuaternion::from_scaled_axis(e)
        } else {
            rot
        };
        let mut gyro = [0.0; 3];
        for (k, g) in gyro.iter_mut().enumerate() {
            *g = s.u[3 + k] + self.rng.normal(n.gyro_std);
        }
        let gravity = self.world.gravity;
        let specific = rot.inverse() * (self.base_acceleration - nv(gravity));
        let mut accel = [0.0; 3];
        for (k, a) in accel.iter_mut().enumerate() {
            *a = specific[k] + self.rng.normal(n.accel_std);
        }
        let threshold = self.settings.contact_force_threshold;
        let foot_contacts = self.foot_forces.map(|f| f.z > threshold);
        Sensors {
            joint_positions,
            joint_velocities,
            imu_orientation: [rot_noisy.w, rot_noisy.i, rot_noisy.j, rot_noisy.k],
            imu_angular_velocity: gyro,
            imu_linear_acceleration: accel,
            foot_contacts,
            foot_forces: self.foot_forces,
            time: self.time,
        }
    }
}

/// Angle of the revolute joint that moves multibody link `link`.
fn joint_angle(mb: &Multibody, link: usize) -> f64 {
    mb.link(link).map_or(0.0, |l| l.joint().coords()[3])
}
