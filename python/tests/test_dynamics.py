"""The package's dynamics against Pinocchio, at random states, in the core's
conventions (pinref converts Pinocchio's free flyer: quaternion x y z w and
base-frame linear velocity)."""
import numpy as np
import pinocchio as pin
import pytest

import pinref
import quadcore

TOL = 1e-9


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, (a.shape, b.shape)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-12))


@pytest.mark.parametrize("name", ["default", "anymal_c", "go1"])
def test_dynamics_match_pinocchio(name, urdf_paths):
    path = urdf_paths[name]
    robot = quadcore.Robot.load(path)
    ref = pinref.Reference(path, robot.info())
    assert robot.total_mass == pytest.approx(sum(i.mass for i in ref.model.inertias), rel=1e-12)
    rng = np.random.default_rng(18)
    worst = {}
    for _ in range(20):
        q, u, du = ref.random_state(rng)
        r = ref.evaluate(q, u, du)
        ours = {
            "M": robot.mass_matrix(q),
            "h": robot.nonlinear_effects(q, u),
            "tau": robot.rnea(q, u, du),
            "com": robot.center_of_mass(q),
            "Jcom": robot.com_jacobian(q),
        }
        # ABA with a base wrench too: Pinocchio's generalized forces are
        # A^-T ours (the base force in the base frame), its accelerations
        # A du + c.
        tau = rng.normal(size=robot.nv) * 10.0
        qp, v, A, c = ref.to_pin(q, u)
        ddv = pin.aba(ref.model, ref.data, qp, v, np.linalg.solve(A.T, tau))
        ours["ddu"] = robot.aba(q, u, tau)
        r["ddu"] = np.linalg.solve(A, ddv - c)
        feet = robot.feet(q, u)
        ours["foot p"] = feet["position"]
        ours["foot J"] = feet["jacobian"]
        ours["foot dJu"] = feet["bias"]
        r["foot p"] = np.array([f["p"] for f in r["feet"]])
        r["foot J"] = np.array([f["J"] for f in r["feet"]])
        r["foot dJu"] = np.array([f["dJu"] for f in r["feet"]])
        for key, value in ours.items():
            worst[key] = max(worst.get(key, 0.0), rel(value, r[key]))
        # Every link's placement against Pinocchio's frame of that name.
        pin.framesForwardKinematics(ref.model, ref.data, qp)
        for link, pose in robot.frame_placements(q).items():
            fid = ref.model.getFrameId(link, pin.FrameType.BODY)
            assert fid < len(ref.model.frames), link
            worst["links"] = max(worst.get("links", 0.0), rel(pose, ref.data.oMf[fid].homogeneous))
    bad = {k: v for k, v in worst.items() if not v <= TOL}
    assert not bad, f"{name}: {worst}"


def test_the_dynamics_dict_agrees_with_the_single_calls(default_robot):
    rng = np.random.default_rng(3)
    q = default_robot.standing_configuration()
    q[7:] += rng.normal(scale=0.2, size=12)
    u, du = rng.normal(size=18), rng.normal(size=18)
    d = default_robot.dynamics(q, u, du)
    np.testing.assert_array_equal(d["M"], default_robot.mass_matrix(q))
    np.testing.assert_array_equal(d["tau"], default_robot.rnea(q, u, du))
    tau = d["tau"].copy()
    tau[:6] = 0.0
    np.testing.assert_array_equal(d["ddu"], default_robot.aba(q, u, tau))
    # M ddu + h = tau on the joints, and the base gets no wrench.
    np.testing.assert_allclose(d["M"] @ d["ddu"] + d["h"], tau, atol=1e-9)
    assert [f["leg"] for f in d["feet"]] == ["LF", "RF", "LH", "RH"]


def test_lists_and_unnormalized_quaternions_are_taken(default_robot):
    q = default_robot.standing_configuration()
    scaled = q.copy()
    scaled[3:7] *= 3.0
    np.testing.assert_allclose(default_robot.mass_matrix(list(scaled)), default_robot.mass_matrix(q), rtol=1e-14)


@pytest.mark.parametrize(
    "q, u, message",
    [
        ([0.0] * 18, [0.0] * 18, "q has 18 numbers"),
        ([0, 0, 0.5, 0, 0, 0, 0] + [0.0] * 12, [0.0] * 18, "quaternion"),
        ([0, 0, np.nan, 1, 0, 0, 0] + [0.0] * 12, [0.0] * 18, "q[2] is not finite"),
        ([0, 0, 0.5, 1, 0, 0, 0] + [0.0] * 12, [0.0] * 17 + [np.inf], "u[17] is not finite"),
        ([0, 0, 0.5, 1, 0, 0, 0] + [0.0] * 12, [1e300] * 18, "not finite"),
    ],
)
def test_bad_states_raise_value_error(default_robot, q, u, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        default_robot.rnea(q, u, [0.0] * 18)


def test_robot_loading(urdf_paths):
    with open(urdf_paths["go1"]) as f:
        text = f.read()
    go1 = quadcore.Robot.from_urdf(text)
    assert not go1.is_default and go1.nq == 19 and len(go1.joint_names) == 12
    # A third-party robot stands on the generic stance, not the default robot's angles.
    assert not np.allclose(go1.standing_joints, quadcore.DEFAULT_STANDING_JOINTS)
    default = quadcore.Robot.default()
    np.testing.assert_array_equal(default.standing_joints, quadcore.DEFAULT_STANDING_JOINTS)
    assert default.urdf == quadcore.DEFAULT_ROBOT_URDF
    q = default.standing_configuration()
    assert q[2] == pytest.approx(default.standing_height) and q[3] == 1.0
    # Each foot's lowest point is on the ground when standing.
    feet = default.feet(q)["position"]
    radius = default.info()["legs"][0]["foot"]["radius"]
    np.testing.assert_allclose(feet[:, 2] - radius, 0.0, atol=1e-9)
    with pytest.raises(ValueError, match="cannot read robot file"):
        quadcore.Robot.load("/nonexistent.urdf")
    with pytest.raises(ValueError, match="URDF"):
        quadcore.Robot.from_urdf("<robot name='x'><link name='a'/>")
    broken = text.replace('<joint name="FL_hip_joint"', '<joint name="FL_hip_joint" type="bogus"', 1)
    with pytest.raises(ValueError):
        quadcore.Robot.from_urdf(broken)
    with pytest.raises(ValueError, match="standing_joints"):
        quadcore.Robot.from_urdf(text, standing_joints=[0.0] * 11)


def test_a_robot_pickles(default_robot):
    import pickle

    copy = pickle.loads(pickle.dumps(default_robot))
    q = default_robot.standing_configuration()
    np.testing.assert_array_equal(copy.mass_matrix(q), default_robot.mass_matrix(q))
    assert copy.is_default
