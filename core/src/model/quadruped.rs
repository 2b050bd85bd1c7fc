//! Finds the quadruped in a kinematic tree by geometry, not by names: four
//! three-joint chains from the base, classified front/hind and left/right by
//! the hip positions in the base frame, reordered to LF, RF, LH, RH x HAA, HFE, KFE.

use nalgebra::DMatrix;

use super::data::Data;
use super::error::ModelError;
use super::kinematics::{
    forward_kinematics_velocity, point_bias_acceleration, point_jacobian, point_position,
};
use super::robot::{Model, Shape, BASE};
use super::spatial::{Pose, Vec3};
use super::urdf::model_from_urdf_str;

/// Canonical leg order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum LegId {
    LF,
    RF,
    LH,
    RH,
}

impl LegId {
    pub const ALL: [LegId; 4] = [LegId::LF, LegId::RF, LegId::LH, LegId::RH];

    pub fn name(self) -> &'static str {
        match self {
            LegId::LF => "LF",
            LegId::RF => "RF",
            LegId::LH => "LH",
            LegId::RH => "RH",
        }
    }

    pub fn is_front(self) -> bool {
        matches!(self, LegId::LF | LegId::RF)
    }

    pub fn is_left(self) -> bool {
        matches!(self, LegId::LF | LegId::LH)
    }
}

/// Canonical joint names within a leg.
pub const JOINT_ROLES: [&str; 3] = ["HAA", "HFE", "KFE"];

/// One leg: its three bodies (canonical order) and its foot contact point.
#[derive(Clone, Debug)]
pub struct Leg {
    pub id: LegId,
    /// Body indices of HAA, HFE, KFE in the reordered model (`1 + 3 leg + k`).
    pub bodies: [usize; 3],
    /// Body that carries the foot (the KFE body with everything fixed to it).
    pub foot_body: usize,
    /// Foot contact point in the foot body's frame.
    pub foot_offset: Vec3,
    /// Radius of the foot sphere (0 where the URDF has none).
    pub foot_radius: f64,
    /// Where the foot point came from: a collision sphere or a frame name.
    pub foot_source: String,
    /// HAA joint origin in the base frame.
    pub hip_in_base: Vec3,
}

/// A floating-base model known to be a quadruped, in canonical joint order.
#[derive(Clone, Debug)]
pub struct Quadruped {
    pub model: Model,
    pub legs: [Leg; 4],
}

impl Quadruped {
    /// Parses a URDF and identifies the quadruped in it.
    pub fn from_urdf_str(text: &str) -> Result<Self, ModelError> {
        Self::from_model(model_from_urdf_str(text)?)
    }

    /// Identifies the legs of a tree and reorders its joints canonically.
    pub fn from_model(model: Model) -> Result<Self, ModelError> {
        let chains = leg_chains(&model)?;
        // Hip positions in the base frame at q = 0.
        let hips: Vec<Vec3> = chains
            .iter()
            .map(|c| model.bodies[c[0]].placement.trans)
            .collect();
        let centre = hips.iter().fold(Vec3::zeros(), |a, h| a + h) / 4.0;
        let mut slot: [Option<usize>; 4] = [None; 4];
        for (k, h) in hips.iter().enumerate() {
            let d = h - centre;
            if d.x.abs() < 1e-6 || d.y.abs() < 1e-6 {
                return Err(ModelError::NotQuadruped(format!(
                    "the hip of the chain starting at joint '{}' is not clearly front or hind, left or right of the hips' centre (offset {:.4}, {:.4} m)",
                    model.bodies[chains[k][0]].joint_name, d.x, d.y
                )));
            }
            let id = match (d.x > 0.0, d.y > 0.0) {
                (true, true) => 0,
                (true, false) => 1,
                (false, true) => 2,
                (false, false) => 3,
            };
            if let Some(prev) = slot[id] {
                return Err(ModelError::NotQuadruped(format!(
                    "two legs (starting at joints '{}' and '{}') are both {}",
                    model.bodies[chains[prev][0]].joint_name,
                    model.bodies[chains[k][0]].joint_name,
                    LegId::ALL[id].name()
                )));
            }
            slot[id] = Some(k);
        }
        let mut order = vec![BASE];
        for s in slot.iter() {
            let k = s.expect("four distinct quadrants for four legs");
            order.extend_from_slice(&chains[k]);
        }
        let model = model.reordered(&order);
        let legs = LegId::ALL.map(|id| {
            let i = id as usize;
            let bodies = [1 + 3 * i, 2 + 3 * i, 3 + 3 * i];
            let foot_body = bodies[2];
            let (foot_offset, foot_radius, foot_source) = find_foot(&model, foot_body);
            Leg {
                id,
                bodies,
                foot_body,
                foot_offset,
                foot_radius,
                foot_source,
                hip_in_base: model.bodies[bodies[0]].placement.trans,
            }
        });
        Ok(Self { model, legs })
    }

    /// Joint names in canonical order.
    pub fn joint_names(&self) -> Vec<String> {
        self.model.bodies[1..]
            .iter()
            .map(|b| b.joint_name.clone())
            .collect()
    }

    /// The robot standing level on flat ground, base at x = y = 0 and yaw 0,
    /// joint angles `joints`, the lowest foot `clearance` above the ground
    /// (a little lets a plant settle onto its feet).
    pub fn standing_configuration(&self, joints: &[f64; 12], clearance: f64) -> [f64; 19] {
        let mut q = [0.0; 19];
        q[2] = self.standing_height(joints) + clearance;
        q[3] = 1.0;
        q[7..].copy_from_slice(joints);
        q
    }

    /// Height of the base origin above flat ground when the robot stands on its
    /// feet at configuration `joints` with the base level.
    pub fn standing_height(&self, joints: &[f64]) -> f64 {
        let mut q = super::config::neutral(&self.model);
        q.as_mut_slice()[7..].copy_from_slice(joints);
        let mut data = Data::new(&self.model);
        super::kinematics::forward_kinematics(&self.model, &mut data, q.as_slice());
        self.legs
            .iter()
            .map(|l| -(point_position(&data, l.foot_body, &l.foot_offset).z - l.foot_radius))
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

impl Quadruped {
    /// The longest thigh or shank of its legs (m): the hip-to-knee distance
    /// and the knee-to-foot one, at the URDF's placements. What the safe
    /// state's landing damping scales with (`protocol::timing::landing_damping`).
    pub fn longest_leg_segment(&self) -> f64 {
        self.legs
            .iter()
            .flat_map(|leg| {
                let knee = &self.model.bodies[leg.bodies[2]];
                let thigh = knee.placement.trans.norm();
                // The foot body is the KFE body with what is fixed to it.
                let shank = if leg.foot_body == leg.bodies[2] {
                    leg.foot_offset.norm()
                } else {
                    0.0
                };
                [thigh, shank]
            })
            .fold(0.0, f64::max)
    }

    /// The safe state's damping gain for this robot (N m s/rad): the landing
    /// rule at the protocol's landing speed; the protocol's default gain for a
    /// robot the rule has no number for (no mass, no leg length).
    pub fn safe_damping(&self) -> f64 {
        use crate::protocol::timing;
        timing::landing_damping(
            self.model.total_mass() as f32,
            self.longest_leg_segment() as f32,
            timing::MAX_LANDING_SPEED,
        )
        .unwrap_or(timing::DAMPING_KD) as f64
    }

    /// The joint positions it stands on, one choice for the page, the simulator
    /// and the bridge: `own` (a robot's own stance, as the embedded default
    /// robot's) when given, else the generic bent-knee stance at 85 % of the
    /// legs' depth ([`Self::nominal_stance`]), else zero joints clamped to their
    /// limits. A stance written for one robot is no stance for another: a
    /// Go1 stood on the default robot's angles (its hind knees beyond its
    /// limits, so clamped straight) falls.
    pub fn standing_joints(&self, own: Option<[f64; 12]>) -> [f64; 12] {
        if let Some(j) = own {
            return j;
        }
        self.nominal_stance(0.85).unwrap_or_else(|| {
            std::array::from_fn(|j| match self.model.bodies.get(j + 1).map(|b| b.limits) {
                Some(l) if l.lower <= l.upper => 0f64.clamp(l.lower, l.upper),
                _ => 0.0,
            })
        })
    }

    /// A standing pose for any quadruped: each foot straight below where it is at
    /// zero joints, lowered to `fraction` of that depth (e.g. 0.85), solved per leg
    /// by damped Gauss-Newton on the foot Jacobian from a bent-knee seed; the knee
    /// bends the way the joint limits allow (front knees back, hind knees forward
    /// first, the other way if the limits refuse). `None` if a leg cannot reach.
    pub fn nominal_stance(&self, fraction: f64) -> Option<[f64; 12]> {
        let model = &self.model;
        let mut data = Data::new(model);
        let mut q = super::config::neutral(model);
        super::kinematics::forward_kinematics(model, &mut data, q.as_slice());
        let targets: Vec<Vec3> = self
            .legs
            .iter()
            .map(|l| {
                let p = point_position(&data, l.foot_body, &l.foot_offset);
                let hip = l.hip_in_base;
                Vec3::new(p.x, p.y, hip.z + (p.z - hip.z) * fraction)
            })
            .collect();
        let mut out = [0.0; 12];
        let mut jac = DMatrix::zeros(3, model.nv());
        for (k, leg) in self.legs.iter().enumerate() {
            let sign = if leg.id.is_front() { 1.0 } else { -1.0 };
            let mut solved = None;
            for flip in [1.0, -1.0] {
                let seed = [0.0, 0.5 * sign * flip, -(sign * flip)];
                for (i, &b) in leg.bodies.iter().enumerate() {
                    q[7 + b - 1] = seed[i];
                }
                let ik = LegIk {
                    iterations: 100,
                    tolerance: 1e-10,
                    damping: 1e-6,
                    within_limits: false,
                };
                let miss =
                    self.solve_leg(k, &targets[k], &ik, &mut data, q.as_mut_slice(), &mut jac);
                let within = leg.bodies.iter().all(|&b| {
                    let l = &model.bodies[b].limits;
                    let x = q[7 + b - 1];
                    x >= l.lower - 1e-9 && x <= l.upper + 1e-9
                });
                if miss < 1e-6 && within {
                    solved = Some(std::array::from_fn::<f64, 3, _>(|i| {
                        q[7 + leg.bodies[i] - 1]
                    }));
                    break;
                }
            }
            let sol = solved?;
            out[3 * k..3 * k + 3].copy_from_slice(&sol);
        }
        Some(out)
    }
}

/// How [`Quadruped::solve_leg`] iterates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegIk {
    pub iterations: usize,
    /// Stop once the foot is this close to its target (m).
    pub tolerance: f64,
    /// Added to `J J^T` before it is inverted: near a stretched leg the step
    /// stays bounded instead of blowing up.
    pub damping: f64,
    /// Keep each joint within its URDF position limits at every step.
    pub within_limits: bool,
}

impl Quadruped {
    /// Moves leg `leg`'s three joints in the configuration `q` (base
    /// included, which stays) by damped Gauss-Newton on the foot's 3 x 3
    /// Jacobian until the foot is at `target` (inertial frame), at most 0.3 rad
    /// per joint and step. Returns the distance left; `data` then holds the
    /// kinematics of the base and this leg (the other bodies' are left as
    /// they were) and `jac` (3 x nv) the foot Jacobian at the final `q`.
    pub fn solve_leg(
        &self,
        leg: usize,
        target: &Vec3,
        ik: &LegIk,
        data: &mut Data,
        q: &mut [f64],
        jac: &mut DMatrix<f64>,
    ) -> f64 {
        let model = &self.model;
        let l = &self.legs[leg];
        let cols = l.bodies.map(|b| model.dof_of(b));
        for step in 0..=ik.iterations {
            super::kinematics::forward_kinematics_to(model, data, q, l.foot_body);
            let e = target - point_position(data, l.foot_body, &l.foot_offset);
            point_jacobian(model, data, l.foot_body, &l.foot_offset, jac);
            if e.norm() < ik.tolerance || step == ik.iterations {
                return e.norm();
            }
            let j = nalgebra::Matrix3::from_fn(|r, c| jac[(r, cols[c])]);
            let jt = j.transpose();
            let damped = j * jt + nalgebra::Matrix3::identity() * ik.damping;
            let Some(inv) = damped.try_inverse() else {
                return e.norm();
            };
            let dq = jt * (inv * e);
            for (i, &b) in l.bodies.iter().enumerate() {
                let x = &mut q[7 + b - 1];
                *x += dq[i].clamp(-0.3, 0.3);
                if ik.within_limits {
                    let lim = &model.bodies[b].limits;
                    *x = x.clamp(lim.lower, lim.upper);
                }
            }
        }
        f64::INFINITY
    }
}

/// The four chains of three actuated joints hanging from the base.
fn leg_chains(model: &Model) -> Result<Vec<Vec<usize>>, ModelError> {
    let mut chains = Vec::new();
    let mut problems = Vec::new();
    for root in model.children(BASE) {
        let mut chain = vec![root];
        let mut cur = root;
        loop {
            let kids: Vec<usize> = model.children(cur).collect();
            match kids.as_slice() {
                [] => break,
                [k] => {
                    chain.push(*k);
                    cur = *k;
                }
                _ => {
                    problems.push(format!(
                        "the chain from joint '{}' branches at joint '{}'",
                        model.bodies[root].joint_name, model.bodies[cur].joint_name
                    ));
                    break;
                }
            }
        }
        chains.push(chain);
    }
    let lengths: Vec<String> = chains
        .iter()
        .map(|c| format!("{} ({} joints)", model.bodies[c[0]].joint_name, c.len()))
        .collect();
    if chains.len() != 4 || chains.iter().any(|c| c.len() != 3) || !problems.is_empty() {
        let mut msg = format!(
            "a quadruped needs four legs of three actuated joints each hanging from the base '{}'; found {} chain(s) from the base{}{}, {} actuated joints in all",
            model.bodies[BASE].name,
            chains.len(),
            if lengths.is_empty() { "" } else { ": " },
            lengths.join(", "),
            model.n_joints()
        );
        if !problems.is_empty() {
            msg.push_str("; ");
            msg.push_str(&problems.join("; "));
        }
        return Err(ModelError::NotQuadruped(msg));
    }
    Ok(chains)
}

/// The foot point: centre of the collision sphere farthest from the knee,
/// else the frame fixed to the foot body farthest from it, else the body origin.
fn find_foot(model: &Model, body: usize) -> (Vec3, f64, String) {
    let sphere = model
        .collisions
        .iter()
        .filter(|g| g.body == body)
        .filter_map(|g| match g.shape {
            Shape::Sphere { radius } => Some((g.placement.trans, radius, g.link.clone())),
            _ => None,
        })
        .max_by(|a, b| a.0.norm().total_cmp(&b.0.norm()));
    if let Some((p, r, link)) = sphere {
        return (p, r, format!("collision sphere of link '{link}'"));
    }
    let frame = model
        .frames
        .iter()
        .filter(|f| f.body == body)
        .max_by(|a, b| {
            a.placement
                .trans
                .norm()
                .total_cmp(&b.placement.trans.norm())
        });
    match frame {
        Some(f) => (f.placement.trans, 0.0, format!("frame '{}'", f.name)),
        None => (Vec3::zeros(), 0.0, "body origin".into()),
    }
}

/// Foot positions, Jacobians and biases of the four feet, preallocated.
#[derive(Clone, Debug)]
pub struct FootKinematics {
    pub position: [Vec3; 4],
    /// 3 x nv translational Jacobians in I.
    pub jacobian: [DMatrix<f64>; 4],
    /// `dJ u` in I.
    pub bias: [Vec3; 4],
}

impl FootKinematics {
    pub fn new(model: &Model) -> Self {
        let nv = model.nv();
        Self {
            position: [Vec3::zeros(); 4],
            jacobian: std::array::from_fn(|_| DMatrix::zeros(3, nv)),
            bias: [Vec3::zeros(); 4],
        }
    }

    /// Evaluates all four feet at `(q, u)`.
    pub fn update(&mut self, robot: &Quadruped, data: &mut Data, q: &[f64], u: &[f64]) {
        forward_kinematics_velocity(&robot.model, data, q, u);
        for (k, leg) in robot.legs.iter().enumerate() {
            self.position[k] = point_position(data, leg.foot_body, &leg.foot_offset);
            point_jacobian(
                &robot.model,
                data,
                leg.foot_body,
                &leg.foot_offset,
                &mut self.jacobian[k],
            );
            self.bias[k] = point_bias_acceleration(data, leg.foot_body, &leg.foot_offset);
        }
    }
}

/// Pose of the foot point in the inertial frame (orientation of the foot body).
pub fn foot_pose(data: &Data, leg: &Leg) -> Pose {
    let xw = data.x_world[leg.foot_body];
    Pose::new(xw.rot, xw.transform_point(&leg.foot_offset))
}
