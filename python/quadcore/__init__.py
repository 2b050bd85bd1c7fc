"""quadcore from Python: the project's Rust locomotion core, compiled.

- ``Robot``: a quadruped from a URDF (``Robot.default()``, ``Robot.from_urdf``,
  ``Robot.load``), its stance, and its dynamics on numpy arrays (CRBA, RNEA, ABA,
  nonlinear effects, centre of mass, feet, link placements).
- ``gait``, ``gait_presets``: gaits as gait-file dicts.
- ``plan`` / ``verdict``: a gait planned at a velocity command and judged.
- ``simulate``: the closed loop (planner, whole-body controller, physics plant),
  its log as numpy arrays.
- ``search``: a whole gait search on this machine; ``Search``, ``Variant`` and
  ``evaluate_variant`` are its pieces, which ``quadcore.ray_search`` drives over
  a Ray cluster; ``quadcore.results`` reads and writes its results file.

Conventions are the core's: ``q`` (19) = base position, quaternion (w, x, y, z),
12 joints in the order LF, RF, LH, RH x HAA, HFE, KFE; ``u`` (18) = base linear
velocity in the world frame, angular velocity in the base frame, 12 joint rates.
Bad input raises ``ValueError`` with the core's message.
"""

from ._quadcore import (
    DEFAULT_ROBOT_URDF,
    DEFAULT_STANDING_JOINTS,
    Robot,
    Search,
    Variant,
    evaluate_variant,
    evaluation_settings,
    gait,
    gait_presets,
    plan,
    simulate,
    verdict,
)
from ._local import search

__all__ = [
    "DEFAULT_ROBOT_URDF",
    "DEFAULT_STANDING_JOINTS",
    "Robot",
    "Search",
    "Variant",
    "evaluate_variant",
    "evaluation_settings",
    "gait",
    "gait_presets",
    "plan",
    "search",
    "simulate",
    "verdict",
]
