"""The closed loop in the plant through the package."""
import numpy as np
import pytest

import quadcore

SERIES = {
    "time": (),
    "base_position": (3,),
    "base_orientation": (4,),
    "base_linear_velocity": (3,),
    "base_angular_velocity": (3,),
    "joint_positions": (12,),
    "joint_torques": (12,),
    "contacts": (4,),
    "contact_forces": (4, 3),
    "ground_forces": (4, 3),
}


@pytest.fixture(scope="module")
def trot():
    return quadcore.simulate("trot", 0.5, duration=4.0, stand=0.5)


def test_the_log_is_consistent(trot):
    n = len(trot["time"])
    # 400 Hz over 4.5 s.
    assert abs(n - 1800) <= 2
    for key, shape in SERIES.items():
        assert trot[key].shape == (n, *shape), key
    assert trot["contacts"].dtype == bool
    assert np.all(np.diff(trot["time"]) > 0)
    assert np.allclose(np.linalg.norm(trot["base_orientation"], axis=1), 1.0)
    assert trot["fell"] is False and trot["stop"] is None
    assert trot["walk_start"] == pytest.approx(0.5, abs=0.003)
    # Torques within the default robot's 80 N m.
    assert np.abs(trot["joint_torques"]).max() <= 80.0 + 1e-9
    assert trot["peak_torque"].shape == (12,)


def test_a_trot_moves_forward_as_commanded(trot):
    t, p, v = trot["time"], trot["base_position"], trot["base_linear_velocity"]
    assert np.all(p[:, 2] > 0.4)
    # After two seconds of walking, the mean velocity is the command's.
    late = t >= trot["walk_start"] + 2.0
    assert v[late, 0].mean() == pytest.approx(0.5, abs=0.05)
    assert abs(v[late, 1].mean()) < 0.05
    # The trot alternates its diagonal pairs: LF with RH, RF with LH.
    c = trot["contacts"][late]
    assert np.mean(c[:, 0] == c[:, 3]) > 0.9 and np.mean(c[:, 1] == c[:, 2]) > 0.9
    assert np.mean(c[:, 0] != c[:, 1]) > 0.6


def test_standing_still_stays_put():
    s = quadcore.simulate("trot", duration=0.0, stand=1.0)
    assert s["walk_start"] is None
    p = s["base_position"]
    assert np.abs(p[:, :2]).max() < 0.01 and p[-1, 2] > 0.5


def test_a_hard_push_is_a_fall_and_the_run_stops_there():
    s = quadcore.simulate("trot", 0.0, duration=3.0, stand=0.5, push=(0.5, (0.0, 3000.0, 0.0), 0.2))
    assert s["fell"] is True
    assert s["stop"]["rule"] in {"height", "tilt", "body_contact"}
    assert s["time"][-1] < 3.5 and s["stop"]["time"] == pytest.approx(s["time"][-1], abs=0.01)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"duration": -1.0}, "duration"),
        ({"duration": float("nan")}, "duration"),
        ({"rate": 10.0}, "rate"),
        ({"duration": 0.0, "stand": 0.0}, "nothing to simulate"),
        ({"push": (0.1, (0.0, float("inf"), 0.0), 0.1)}, "push"),
        ({"push": (0.1, (0.0, 1.0), 0.1)}, "push"),
    ],
)
def test_bad_arguments_raise_value_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        quadcore.simulate("trot", 0.5, **kwargs)
