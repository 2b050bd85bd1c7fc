"""Shared fixtures: the robots, and the reference checks' Pinocchio helpers
(tests/reference/pinref.py and robots.py, reused rather than repeated)."""
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tests", "reference"))

import quadcore  # noqa: E402
import robots  # noqa: E402  (tests/reference/robots.py)


@pytest.fixture(scope="session")
def default_robot():
    return quadcore.Robot.default()


@pytest.fixture(scope="session")
def urdf_paths():
    """The default robot's URDF file and example-robot-data's, by name."""
    return robots.all_robots()
