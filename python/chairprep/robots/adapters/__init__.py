"""Adapters that implement :mod:`chairprep.robots.interfaces` on real hardware.

- :class:`~chairprep.robots.adapters.franka_real.FrankyArm` -- a Franka Panda / FR3 arm and its
  hand through `franky-control <https://github.com/TimSchneider42/franky>`_
  (``pip install 'chairprep[franka]'``; needs a real-time kernel on the control PC);
- :class:`~chairprep.robots.adapters.nao_real.NaoHumanoid` -- a NAO through NAOqi's ``qi``
  Python bindings (``pip install 'chairprep[nao]'``);
- :class:`~chairprep.robots.adapters.realsense.RealSenseCamera` -- an Intel RealSense RGB-D camera
  on the arm's hand through ``pyrealsense2``, and
  :class:`~chairprep.robots.adapters.realsense.AprilTagTracker` -- AprilTag (tag36h11) detection
  in its colour images through ``pupil-apriltags`` (``pip install 'chairprep[realsense]'``);
- :class:`RealRobots` -- the four of them together, for ``chairprep.prepare.prepare(robots=...)``.

Nothing here imports a driver when the package is imported: each class is loaded on first
attribute access, and each driver inside the class's constructor, which raises
:class:`~chairprep.errors.RobotError` with the install command when the driver is missing.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

from ...errors import InputError, RobotError

__all__ = ["FrankyArm", "NaoHumanoid", "RealSenseCamera", "AprilTagTracker", "RealRobots"]

_LAZY = {
    "FrankyArm": "franka_real",
    "NaoHumanoid": "nao_real",
    "RealSenseCamera": "realsense",
    "AprilTagTracker": "realsense",
}


def __getattr__(name: str):
    if name in _LAZY:
        module = importlib.import_module(f".{_LAZY[name]}", __name__)
        return getattr(module, name)
    if name in ("franka_real", "nao_real", "realsense"):
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(__all__) | {"franka_real", "nao_real", "realsense"})


def _require(module: str, what: str, hint: str):
    """Import the optional driver ``module`` or raise a RobotError saying how to install it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise RobotError(f"{what} needs the {module!r} Python package, which cannot be imported ({exc}). "
                         f"{hint}") from None


@dataclass
class RealRobots:
    """The robots :func:`chairprep.prepare.prepare` drives, on real hardware.

    Attributes
    ----------
    arm : Arm
        For example a :class:`FrankyArm`.
    camera : WristCamera
        For example a :class:`RealSenseCamera` on the arm's hand.
    tracker : ObjectTracker
        For example an :class:`AprilTagTracker`.
    humanoid : Humanoid
        For example a :class:`NaoHumanoid`.

    Each is checked against its protocol (:mod:`chairprep.robots.interfaces`) at construction.
    """

    arm: Any
    camera: Any
    tracker: Any
    humanoid: Any

    def __post_init__(self) -> None:
        from ..interfaces import Arm, Humanoid, ObjectTracker, WristCamera

        for name, protocol in (("arm", Arm), ("camera", WristCamera), ("tracker", ObjectTracker),
                               ("humanoid", Humanoid)):
            value = getattr(self, name)
            if not isinstance(value, protocol):
                raise InputError(f"{name} must implement chairprep.robots.interfaces.{protocol.__name__}, "
                                 f"got {type(value).__name__}")

    def close(self) -> None:
        """Close every robot that has a ``close()`` method (connections, camera streams)."""
        for value in (self.camera, self.tracker, self.humanoid, self.arm):
            close = getattr(value, "close", None)
            if callable(close):
                close()
