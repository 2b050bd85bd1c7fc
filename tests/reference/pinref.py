"""Pinocchio as the reference, converted to the project's conventions.

Project: q = [r (3), quaternion w x y z (4), joints in canonical LF RF LH RH x HAA HFE KFE order],
u = [base linear velocity in I (3), angular velocity in B (3), joint rates].
Pinocchio free-flyer: q = [r, quaternion x y z w, joints in URDF tree order],
v = [base linear velocity in B, angular velocity in B, joint rates].
With v_pin = A u (A = blockdiag(R^T, I3, P)) and a_pin = A du + c, c = [-w x v_B; 0; 0]:
M = A^T M_pin A, h = A^T rnea_pin(q, v, c), tau = A^T rnea_pin(q, v, a_pin).
"""
import json
import subprocess

import numpy as np
import pinocchio as pin


def inspect(quadctl, urdf):
    out = subprocess.run([quadctl, "inspect", urdf, "--json"], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


class Reference:
    def __init__(self, urdf, info):
        self.model = pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())
        self.info = info
        names = info["joint_names"]
        self.nj = len(names)
        self.q_idx = []
        self.v_idx = []
        for n in names:
            jid = self.model.getJointId(n)
            if jid >= self.model.njoints:
                raise RuntimeError(f"Pinocchio has no joint {n}")
            self.q_idx.append(self.model.joints[jid].idx_q)
            self.v_idx.append(self.model.joints[jid].idx_v)
        # Foot frames: the contact point the project chose, on the same link.
        self.foot_frames = []
        for leg in info["legs"]:
            link = leg["foot"]["body_link"]
            fid = self.model.getFrameId(link)
            f = self.model.frames[fid]
            placement = f.placement * pin.SE3(np.eye(3), np.array(leg["foot"]["offset"]))
            name = f"foot_{leg['leg']}"
            new = pin.Frame(name, f.parentJoint, fid, placement, pin.FrameType.OP_FRAME)
            self.foot_frames.append(self.model.addFrame(new))
        self.data = self.model.createData()

    def random_state(self, rng):
        q = np.zeros(7 + self.nj)
        q[:3] = rng.uniform(-1, 1, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        k = 0
        for leg in self.info["legs"]:
            for j in leg["joints"]:
                lo, hi = j["lower"], j["upper"]
                lo = -np.pi if lo is None else max(lo, -np.pi)
                hi = np.pi if hi is None else min(hi, np.pi)
                if hi <= lo:
                    lo, hi = -np.pi, np.pi
                q[7 + k] = rng.uniform(lo, hi)
                k += 1
        u = rng.normal(size=6 + self.nj)
        du = rng.normal(size=6 + self.nj)
        return q, u, du

    def to_pin(self, q, u):
        m = self.model
        qp = np.zeros(m.nq)
        qp[:3] = q[:3]
        w, x, y, z = q[3:7]
        qp[3:7] = [x, y, z, w]
        R = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
        A = np.zeros((m.nv, 6 + self.nj))
        A[:3, :3] = R.T
        A[3:6, 3:6] = np.eye(3)
        for k in range(self.nj):
            qp[self.q_idx[k]] = q[7 + k]
            A[self.v_idx[k], 6 + k] = 1.0
        v = A @ u
        c = np.zeros(m.nv)
        c[:3] = -np.cross(v[3:6], v[:3])
        return qp, v, A, c

    def evaluate(self, q, u, du):
        m, d = self.model, self.data
        qp, v, A, c = self.to_pin(q, u)
        a = A @ du + c
        M = pin.crba(m, d, qp).copy()
        M = np.triu(M) + np.triu(M, 1).T
        M = A.T @ M @ A
        h = A.T @ pin.rnea(m, d, qp, v, c)
        tau = A.T @ pin.rnea(m, d, qp, v, a)
        tau_joint = tau.copy()
        tau_joint[:6] = 0.0
        ddv = pin.aba(m, d, qp, v, np.linalg.solve(A.T, tau_joint))
        ddu = np.linalg.solve(A, ddv - c)
        com = pin.centerOfMass(m, d, qp).copy()
        jcom = pin.jacobianCenterOfMass(m, d, qp) @ A
        pin.forwardKinematics(m, d, qp, v, c)
        pin.updateFramePlacements(m, d)
        pin.computeJointJacobians(m, d, qp)
        feet = []
        for fid in self.foot_frames:
            p = d.oMf[fid].translation.copy()
            J = pin.getFrameJacobian(m, d, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3] @ A
            dJu = pin.getFrameClassicalAcceleration(m, d, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).linear.copy()
            feet.append({"p": p, "J": J, "dJu": dJu})
        return {"M": M, "h": h, "tau": tau, "ddu": ddu, "com": com, "Jcom": jcom, "feet": feet}


def run_quadctl(quadctl, urdf, states):
    lines = "".join(json.dumps({"q": list(q), "u": list(u), "du": list(du)}) + "\n" for q, u, du in states)
    out = subprocess.run([quadctl, "dynamics", urdf], input=lines, check=True, capture_output=True, text=True)
    return [json.loads(l) for l in out.stdout.splitlines()]
