//! [`Plant::new`]: the rapier world built from the model, its ground, its
//! bodies and joints as one multibody, and the feet, base shapes and leg
//! bones that meet the ground.

use nalgebra::Vector3;
use rapier3d_f64::math::{Pose as GPose, Rotation as GQuat, Vector as GVec};
use rapier3d_f64::prelude::{
    ColliderBuilder, Group, InteractionGroups, InteractionTestMode, MassProperties, PhysicsWorld,
    RevoluteJointBuilder, RigidBodyBuilder,
};

use super::{gquat, gv, Plant, NJ};
use crate::model::spatial::{Mat3, Vec3};
use crate::model::{forward_kinematics, Data, JointKind, Quadruped, Shape};
use crate::sim::noise::NoiseRng;
use crate::sim::{PlantSettings, SimError};

/// Smallest foot sphere radius (m) used where the model gives none.
const MIN_FOOT_RADIUS: f64 = 0.005;
/// Half extents of the ground box (m); its top face is z = 0.
const GROUND_HALF: [f64; 3] = [200.0, 200.0, 1.0];

impl Plant {
    /// Builds the plant for `robot` and puts it at rest with the base level
    /// 1 m above the ground and all joints at zero (clamped into their limits);
    /// call [`Plant::reset`] to start somewhere else.
    pub fn new(robot: &Quadruped, settings: PlantSettings) -> Result<Plant, SimError> {
        check_settings(&settings)?;
        let model = &robot.model;
        if model.n_joints() != NJ || model.bodies.len() != NJ + 1 {
            return Err(SimError::Model(format!(
                "the plant drives {NJ} joints, the model has {}",
                model.n_joints()
            )));
        }
        for b in &model.bodies[1..] {
            if b.kind != JointKind::Revolute {
                return Err(SimError::Model(format!(
                    "joint '{}' is {:?}; the plant supports revolute joints only",
                    b.joint_name, b.kind
                )));
            }
            if !b.axis.iter().all(|x| x.is_finite()) || b.axis.norm() <= 1e-9 {
                return Err(SimError::Model(format!(
                    "joint '{}' has no valid axis",
                    b.joint_name
                )));
            }
        }
        for b in &model.bodies {
            let m = b.inertia.m;
            if !(m > 0.0 && m.is_finite()) {
                return Err(SimError::Model(format!(
                    "body '{}' has mass {m}; every simulated body needs a positive mass",
                    b.name
                )));
            }
        }

        let mut world = PhysicsWorld::new();
        world.gravity = gv(&model.gravity);
        world.integration_parameters.dt = settings.dt;
        world.integration_parameters.num_solver_iterations = settings.solver_iterations;

        // Ground: a fixed box whose top face is z = 0, meeting only the feet.
        let ground_groups =
            InteractionGroups::new(Group::GROUP_1, Group::GROUP_2, InteractionTestMode::And);
        let foot_groups =
            InteractionGroups::new(Group::GROUP_2, Group::GROUP_1, InteractionTestMode::And);
        let ground = world
            .bodies
            .insert(RigidBodyBuilder::fixed().translation(GVec::new(0.0, 0.0, -GROUND_HALF[2])));
        let ground_collider =
            ColliderBuilder::cuboid(GROUND_HALF[0], GROUND_HALF[1], GROUND_HALF[2])
                .friction(settings.ground_friction)
                .restitution(settings.restitution)
                .collision_groups(ground_groups);
        let ground_shape =
            world
                .colliders
                .insert_with_parent(ground_collider, ground, &mut world.bodies);

        // Bodies at the initial configuration.
        let mut q0 = crate::model::config::neutral(model);
        q0[2] = 1.0;
        for (j, b) in model.bodies[1..].iter().enumerate() {
            let (lo, hi) = (b.limits.lower, b.limits.upper);
            q0[7 + j] = if lo <= hi { 0.0_f64.clamp(lo, hi) } else { 0.0 };
        }
        let mut data = Data::new(model);
        forward_kinematics(model, &mut data, q0.as_slice());
        let mut bodies = Vec::with_capacity(model.bodies.len());
        for (i, b) in model.bodies.iter().enumerate() {
            let x = &data.x_world[i];
            let mprops = mass_properties(
                &b.name,
                b.inertia.m,
                &b.inertia.com(),
                &b.inertia.inertia_about_com(),
            )?;
            let rb = RigidBodyBuilder::dynamic()
                .pose(GPose::from_parts(gv(&x.trans), gquat(&x.rot)))
                .additional_mass_properties(mprops)
                .can_sleep(false);
            bodies.push(world.bodies.insert(rb));
        }

        // Joints: frame 1 in the parent at the joint placement, frame 2 at the
        // child origin, both with x along the joint axis, so the joint's angle
        // is the model's joint position.
        let mut parents = [0usize; NJ];
        let mut axes = [Vec3::zeros(); NJ];
        let mut effort = [f64::INFINITY; NJ];
        for (j, b) in model.bodies[1..].iter().enumerate() {
            let i = j + 1;
            let axis = b.axis.normalize();
            let align = GQuat::from_rotation_arc(GVec::X, gv(&axis));
            let frame1 = GPose::from_parts(gv(&b.placement.trans), gquat(&b.placement.rot) * align);
            let frame2 = GPose::from_parts(GVec::ZERO, align);
            let mut builder = RevoluteJointBuilder::new(GVec::X).contacts_enabled(false);
            let (lo, hi) = (b.limits.lower, b.limits.upper);
            if lo.is_finite() && hi.is_finite() && lo <= hi {
                builder = builder.limits([lo, hi]);
            }
            let mut joint = builder.build();
            joint.data.local_frame1 = frame1;
            joint.data.local_frame2 = frame2;
            world
                .multibody_joints
                .insert(bodies[b.parent], bodies[i], joint, true)
                .ok_or_else(|| {
                    SimError::Model(format!(
                        "rapier refused the multibody joint '{}'",
                        b.joint_name
                    ))
                })?;
            parents[j] = b.parent;
            axes[j] = axis;
            let e = b.limits.effort;
            effort[j] = if e > 0.0 && e.is_finite() {
                e
            } else {
                f64::INFINITY
            };
        }

        let base_link = world
            .multibody_joints
            .rigid_body_link(bodies[0])
            .copied()
            .ok_or_else(|| SimError::Model("the base is not part of a multibody".into()))?;
        let mut links = Vec::with_capacity(bodies.len());
        for h in &bodies {
            let l = world
                .multibody_joints
                .rigid_body_link(*h)
                .copied()
                .ok_or_else(|| SimError::Model("a body is not part of the multibody".into()))?;
            if l.multibody != base_link.multibody {
                return Err(SimError::Model(
                    "the robot did not become one multibody".into(),
                ));
            }
            links.push(l.id);
        }
        let multibody = base_link.multibody;
        let mut dofs = [0usize; NJ];
        {
            let PhysicsWorld {
                bodies: rb_set,
                multibody_joints,
                ..
            } = &mut world;
            let mb = multibody_joints
                .get_multibody_mut(multibody)
                .ok_or_else(|| SimError::Model("multibody missing".into()))?;
            mb.set_self_contacts_enabled(false);
            // Makes the dynamic root a free joint (6 DoFs first).
            mb.forward_kinematics(rb_set, true);
            if mb.ndofs() != 6 + NJ {
                return Err(SimError::Model(format!(
                    "the multibody has {} degrees of freedom, expected {}",
                    mb.ndofs(),
                    6 + NJ
                )));
            }
            for j in 0..NJ {
                let link = mb
                    .link(links[j + 1])
                    .ok_or_else(|| SimError::Model("multibody link missing".into()))?;
                dofs[j] = link.assembly_id();
            }
            let damping = mb.damping_mut();
            damping.fill(0.0);
            for d in dofs {
                damping[d] = settings.joint_damping;
            }
        }

        // Feet: spheres at the foot points, massless, meeting only the ground.
        let mut feet = Vec::with_capacity(4);
        let foot_radii = robot.legs.each_ref().map(|leg| {
            if leg.foot_radius > 0.0 && leg.foot_radius.is_finite() {
                leg.foot_radius
            } else {
                MIN_FOOT_RADIUS
            }
        });
        for (leg, &r) in robot.legs.iter().zip(&foot_radii) {
            let c = ColliderBuilder::ball(r)
                .translation(gv(&leg.foot_offset))
                .density(0.0)
                .friction(settings.ground_friction)
                .restitution(settings.restitution)
                .collision_groups(foot_groups);
            feet.push(world.colliders.insert_with_parent(
                c,
                bodies[leg.foot_body],
                &mut world.bodies,
            ));
        }
        let feet = [feet[0], feet[1], feet[2], feet[3]];

        // The base's own collision shapes, massless and meeting only the
        // ground, so that a robot that falls lands on its body instead of
        // sinking through the floor. Walking never touches them; the legs'
        // own shapes are left out (bones stand in for them, below), since
        // theirs may reach into the foot and touch the ground in stance.
        let up_to_z = GQuat::from_rotation_x(std::f64::consts::FRAC_PI_2);
        let positive = |x: f64| x.is_finite() && x > 0.0;
        let length_ok = |x: f64| x.is_finite() && x >= 0.0;
        for g in model.collisions.iter().filter(|g| g.body == 0) {
            let at = |extra: GQuat| {
                GPose::from_parts(gv(&g.placement.trans), gquat(&g.placement.rot) * extra)
            };
            // A shape of no or unusable size is left out.
            let builder = match g.shape {
                Shape::Box { size } if size.iter().all(|&x| positive(x)) => {
                    ColliderBuilder::cuboid(0.5 * size[0], 0.5 * size[1], 0.5 * size[2])
                        .position(at(GQuat::IDENTITY))
                }
                Shape::Sphere { radius } if positive(radius) => {
                    ColliderBuilder::ball(radius).position(at(GQuat::IDENTITY))
                }
                // rapier's round shapes stand along y, URDF's along z.
                Shape::Cylinder { radius, length } if positive(radius) && length_ok(length) => {
                    ColliderBuilder::cylinder(0.5 * length, radius).position(at(up_to_z))
                }
                Shape::Capsule { radius, length } if positive(radius) && length_ok(length) => {
                    ColliderBuilder::capsule_y(0.5 * length, radius).position(at(up_to_z))
                }
                _ => continue,
            };
            world.colliders.insert_with_parent(
                builder
                    .density(0.0)
                    .friction(settings.ground_friction)
                    .restitution(settings.restitution)
                    .collision_groups(foot_groups),
                bodies[0],
                &mut world.bodies,
            );
        }

        // The legs' bones, as capsules as thick as the foot, massless and
        // meeting only the ground, so that a fallen robot lies on its legs
        // too: the thigh from the hip-flexion joint to the knee, the shank
        // from the knee to short of the foot. The shank's capsule ends the
        // two radii and a centimetre before the foot's centre, so that with
        // the foot on the ground it stays clear of it while the shank is
        // above horizontal: walking touches the ground with the feet alone.
        for (leg, &r) in robot.legs.iter().zip(&foot_radii) {
            let [_, thigh, shank] = leg.bodies;
            let knee = model.bodies[shank].placement.trans;
            let foot = leg.foot_offset;
            let cut = 2.0 * r + 0.01;
            let mut bones = vec![(thigh, Vec3::zeros(), knee)];
            if leg.foot_body == shank && foot.norm() > cut + r {
                bones.push((shank, Vec3::zeros(), foot * (1.0 - cut / foot.norm())));
            }
            for (body, a, b) in bones {
                if (b - a).norm() <= r {
                    continue;
                }
                let c = ColliderBuilder::capsule_from_endpoints(gv(&a), gv(&b), r)
                    .density(0.0)
                    .friction(settings.ground_friction)
                    .restitution(settings.restitution)
                    .collision_groups(foot_groups);
                world
                    .colliders
                    .insert_with_parent(c, bodies[body], &mut world.bodies);
            }
        }

        let base_com = model.bodies[0].inertia.com();
        let mut plant = Plant {
            settings,
            world,
            multibody,
            bodies,
            links,
            dofs,
            parents,
            axes,
            effort,
            base_com,
            feet,
            ground: ground_shape,
            time: 0.0,
            prev_base_velocity: Vec3::zeros(),
            base_acceleration: Vec3::zeros(),
            foot_forces: [Vector3::zeros(); 4],
            push_force: Vec3::zeros(),
            push_remaining: 0.0,
            applied: [0.0; NJ],
            non_finite_count: 0,
            diverged: false,
            rng: NoiseRng::new(settings.noise.seed),
        };
        let u0 = [0.0; 6 + NJ];
        plant.reset(q0.as_slice(), &u0)?;
        Ok(plant)
    }
}

/// rapier mass properties from the model's mass, centre of mass and inertia
/// about the centre of mass (body frame), by the principal decomposition.
///
/// rapier's own `MassProperties::with_inertia_matrix` (parry3d 0.31) is not
/// used: for diag(0.0036, 0.003467, 0.003467) it returns a frame that swaps
/// two principal moments (it swaps eigenvector columns to fix the handedness).
/// Here the handedness is fixed by negating a column, and the result is
/// checked by reconstructing the matrix.
fn mass_properties(
    name: &str,
    m: f64,
    com: &Vec3,
    inertia: &Mat3,
) -> Result<MassProperties, SimError> {
    let sym = (inertia + inertia.transpose()) * 0.5;
    let eig = nalgebra::SymmetricEigen::new(sym);
    let mut frame = eig.eigenvectors;
    if frame.determinant() < 0.0 {
        let c = -frame.column(2);
        frame.set_column(2, &c);
    }
    let p = eig.eigenvalues;
    if !(p.iter().all(|x| *x > 0.0 && x.is_finite())) {
        return Err(SimError::Model(format!(
            "body '{name}' has a singular or invalid inertia (principal moments {:.3e}, {:.3e}, {:.3e})",
            p[0], p[1], p[2]
        )));
    }
    let mprops = MassProperties::with_principal_inertia_frame(
        gv(com),
        m,
        GVec::new(p[0], p[1], p[2]),
        gquat(&frame),
    );
    let rec = mprops.reconstruct_inertia_matrix();
    let scale = p.max();
    for r in 0..3 {
        for c in 0..3 {
            let err = (rec.col(c)[r] - sym[(r, c)]).abs();
            if err.is_nan() || err > 1e-9 * scale {
                return Err(SimError::Model(format!(
                    "body '{name}': the inertia could not be represented (error {err:.2e})"
                )));
            }
        }
    }
    Ok(mprops)
}

fn check_settings(s: &PlantSettings) -> Result<(), SimError> {
    let bad = |name: &str, v: f64| SimError::Settings(format!("{name} = {v} is out of range"));
    if !(s.dt > 0.0 && s.dt <= 0.1) {
        return Err(bad("dt", s.dt));
    }
    if s.solver_iterations == 0 || s.solver_iterations > 1000 {
        return Err(SimError::Settings(format!(
            "solver_iterations = {} must be in 1..=1000",
            s.solver_iterations
        )));
    }
    for (name, v) in [
        ("ground_friction", s.ground_friction),
        ("restitution", s.restitution),
        ("joint_damping", s.joint_damping),
        ("contact_force_threshold", s.contact_force_threshold),
        ("noise.encoder_position_std", s.noise.encoder_position_std),
        ("noise.encoder_velocity_std", s.noise.encoder_velocity_std),
        ("noise.gyro_std", s.noise.gyro_std),
        ("noise.accel_std", s.noise.accel_std),
        ("noise.orientation_std", s.noise.orientation_std),
    ] {
        if !(v >= 0.0 && v.is_finite()) {
            return Err(bad(name, v));
        }
    }
    if s.restitution > 1.0 {
        return Err(bad("restitution", s.restitution));
    }
    Ok(())
}
