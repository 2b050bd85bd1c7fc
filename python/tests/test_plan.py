"""Gaits, plans and their verdicts through the package."""
import json

import numpy as np
import pytest

import quadcore

REASON_FIELDS = {"kind", "leg", "time", "phase", "phase_from", "phase_to", "amount", "unit", "message", "velocity_shortfall"}


def test_presets_and_gait_files_round_trip(tmp_path):
    assert set(quadcore.gait_presets()) >= {"trot", "pace", "bound", "gallop", "static_walk"}
    trot = quadcore.gait("trot")
    assert trot["format"] == "quadcore-gait" and trot["cycle_s"] == 0.8
    assert trot["legs"]["RF"] == {"touchdown": 0.5, "liftoff": 0.0}
    edited = dict(trot, name="slow trot", cycle_s=1.0)
    assert quadcore.gait(edited)["cycle_s"] == 1.0
    assert quadcore.gait(json.dumps(edited))["name"] == "slow trot"
    path = tmp_path / "g.json"
    path.write_text(json.dumps(edited))
    assert quadcore.gait(path) == quadcore.gait(str(path)) == quadcore.gait(edited)


def test_a_feasible_plan_and_its_verdict():
    p = quadcore.plan("trot", 0.3)
    v = p["verdict"]
    assert v["feasible"] is True and v["reasons"] == [] and v["summary"].startswith("feasible")
    assert p["gait"] == quadcore.gait("trot")
    assert p["command"] == [0.3, 0.0, 0.0]
    assert p["horizon"] > 0 and p["segments"]
    assert all(s["duration"] > 0 for s in p["segments"])
    # Segments tile the horizon.
    assert sum(s["duration"] for s in p["segments"]) == pytest.approx(p["horizon"])
    com = p["com"]
    assert com["position"].shape == (len(com["time"]), 3)
    # Moving forward at about the command over the horizon.
    dx = com["position"][-1, 0] - com["position"][0, 0]
    assert 0.15 < dx / (com["time"][-1] - com["time"][0]) < 0.45
    body = p["body"]
    assert body["forces"].shape == (body["steps"], 4, 3)
    # The feet carry the weight on average.
    mass = quadcore.Robot.default().total_mass
    assert body["forces"][:, :, 2].sum(axis=1).mean() == pytest.approx(mass * 9.81, rel=0.15)
    assert quadcore.verdict("trot", 0.3) == v


def test_an_infeasible_gait_says_why():
    # The pronk with a short stance: its landings cannot be carried (the
    # page's end-to-end test drags the pronk to this duty factor).
    pronk = quadcore.gait("pronk")
    for leg in pronk["legs"].values():
        leg["liftoff"] = 0.2
    v = quadcore.verdict(pronk, 0.3)
    assert v["feasible"] is False and v["reasons"]
    assert set(v["kinds"]) <= {"unilateral", "friction", "support", "torque", "reach", "landing", "timing"}
    for r in v["reasons"]:
        assert set(r) == REASON_FIELDS
        assert r["leg"] in (None, "LF", "RF", "LH", "RH")
        assert 0.0 <= r["phase"] < 1.0 and r["message"]
    assert v["summary"].startswith("infeasible")


@pytest.mark.parametrize(
    "gait, message",
    [
        ("hop", "neither a gait preset"),
        ('{"format": "quadcore-gait", "version": 2}', "version"),
        ({"format": "quadcore-gait", "version": 1, "name": "x", "cycle_s": 0.8, "legs": {}}, "missing leg LF"),
        (dict(quadcore.gait("trot"), cycle_s=-1.0), "cycle"),
        ({"format": "quadcore-gait", "version": 1, "name": "x", "cycle_s": float("nan"), "legs": {}}, "finite"),
        ("{not json", "not valid JSON"),
        (3, "a gait is a preset name"),
    ],
)
def test_bad_gaits_raise_value_error(gait, message):
    with pytest.raises(ValueError, match=message):
        quadcore.plan(gait, 0.3)


def test_bad_commands_raise_value_error():
    with pytest.raises(ValueError, match=r"vx must be in \[-1.5, 1.5\] m/s"):
        quadcore.plan("trot", 2.0)
    with pytest.raises(ValueError, match="wz"):
        quadcore.verdict("trot", 0.0, 0.0, float("nan"))


def test_another_robot_plans_on_its_own_stance(urdf_paths):
    go1 = quadcore.Robot.load(urdf_paths["go1"])
    p = quadcore.plan("trot", 0.2, robot=go1)
    assert p["com"]["position"][0, 2] < 0.4  # a Go1 stands lower than the default robot
    assert isinstance(p["verdict"]["feasible"], bool)
    assert np.isfinite(p["zmp_outside_support"])
