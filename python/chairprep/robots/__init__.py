"""The robots of the task and the whole preparation loop's hardware side.

- :mod:`~chairprep.robots.franka` -- the Franka Panda arm: kinematics, IK, collision model,
  motion planning (OMPL).
- :mod:`~chairprep.robots.nao` -- the NAO humanoid: kinematics, SE(2) walking planning, the
  whole-body seating check.
- :mod:`~chairprep.robots.bear` -- the teddy bear and the physics judge of its seating.
- :mod:`~chairprep.robots.manipulation` -- grasps on the object's handles, pick-and-place into a
  stable pose, regrasp plans through intermediate stable poses.
- :mod:`~chairprep.robots.interfaces` -- the small protocols a real arm, camera, humanoid and
  object tracker implement; :mod:`~chairprep.robots.twin` implements them on the simulated
  digital twin (the default), :mod:`~chairprep.robots.adapters` on real hardware (optional
  extras, imported lazily).

Submodules are imported on first use, so ``import chairprep`` does not load OMPL or open3d.
"""

from __future__ import annotations

import importlib

__all__ = ["franka", "nao", "bear", "manipulation", "interfaces", "twin", "workcell", "adapters"]


def __getattr__(name: str):
    if name in __all__:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
