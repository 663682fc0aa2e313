"""The exception tree of chairprep.

Every error chairprep raises on purpose derives from :class:`ChairprepError`. Errors about what the
user passed in also derive from :class:`ValueError`, so ``except ValueError`` keeps working for code
that does not know chairprep.
"""

from __future__ import annotations

__all__ = ["ChairprepError", "InputError", "MeshError", "SimulationError", "ReconstructionError", "PlanningError",
           "RobotError"]


class ChairprepError(Exception):
    """Base class of every error chairprep raises on purpose."""


class InputError(ChairprepError, ValueError):
    """An argument has the wrong shape, type, range or contains NaN/inf."""


class MeshError(InputError):
    """A mesh cannot be used: empty, degenerate, non-finite, absurd size, or several far-apart parts."""


class SimulationError(ChairprepError, RuntimeError):
    """The physics engine could not produce a result (for example every drop diverged)."""


class ReconstructionError(ChairprepError, RuntimeError):
    """The depth images were valid, but no object could be reconstructed from them."""


class PlanningError(ChairprepError, RuntimeError):
    """A motion could not be planned: no inverse-kinematics solution, or the planner found no
    collision-free path in its time limit."""


class RobotError(ChairprepError, RuntimeError):
    """A robot (simulated twin or real hardware) could not do what it was asked: an optional
    driver is missing, the hardware refused a command, or the task is beyond the robot (an
    object too heavy for the arm, no reachable handle)."""
