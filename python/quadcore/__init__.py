"""quadcore from Python: the project's Rust locomotion core, compiled.

- ``Robot``: a quadruped from a URDF (``Robot.default()``, ``Robot.from_urdf``,
  ``Robot.load``), its stance, and its dynamics on numpy arrays (CRBA, RNEA, ABA,
  nonlinear effects, centre of mass, feet, link placements).
- ``plan`` / ``verdict``: a gait planned at a velocity command and judged.
- ``simulate``: the closed loop (planner, whole-body controller, physics plant),
  its log as numpy arrays.
- ``search`` and ``Search`` / ``evaluate_variant``: the gait search, on this machine
  or driven over a Ray cluster (``quadcore.ray_search``).

Conventions are the core's: ``q`` (19) = base position, quaternion (w, x, y, z),
12 joints in the order LF, RF, LH, RH x HAA, HFE, KFE; ``u`` (18) = base linear
velocity in the world frame, angular velocity in the base frame, 12 joint rates.
"""

from ._quadcore import *  # noqa: F401,F403
from ._quadcore import __all__ as _native_all

__all__ = list(_native_all)
