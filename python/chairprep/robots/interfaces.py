"""The small interfaces between the preparation loop and the robots.

The loop (:func:`chairprep.prepare.prepare`) talks to hardware only through these protocols, so
the same code drives the simulated digital twin (:mod:`chairprep.robots.twin`, the default) and
real robots (:mod:`chairprep.robots.adapters`: a Franka through franky-control, a NAO through
NAOqi's ``qi``). They are deliberately at the level real drivers offer: joint trajectories and
a gripper for the arm, images for the camera, tag detections for the tracker, SE(2) walking and
a joint trajectory for the humanoid.

Units: metres, radians, seconds; world frame z up, the table top is z = 0.
"""

from __future__ import annotations

from typing import Protocol, Sequence, runtime_checkable

import numpy as np

__all__ = ["Arm", "WristCamera", "ObjectTracker", "Humanoid"]


@runtime_checkable
class Arm(Protocol):
    """A 7-joint arm with a parallel-jaw gripper (a Franka Panda)."""

    def joint_positions(self) -> np.ndarray:
        """(7,) measured joint angles, radians."""
        ...

    def follow(self, waypoints: np.ndarray, *, holding: bool = False) -> None:
        """Move through joint-space ``waypoints`` (n, 7), radians, from the current
        configuration (time-parametrised by the driver). ``holding`` says the gripper holds
        the object (drivers may slow down). Raises :class:`~chairprep.errors.RobotError` when
        the motion is refused or interrupted (a collision, a reflex)."""
        ...

    def move_until_contact(self, direction: np.ndarray, max_distance: float, force_threshold: float) -> float:
        """Move the gripper in a straight line along the world unit vector ``direction`` until
        the external force exceeds ``force_threshold`` newtons or ``max_distance`` metres are
        covered; returns the distance moved, metres. Used to put the object down."""
        ...

    def close_gripper(self, width: float, force: float = 40.0) -> bool:
        """Close on an object ``width`` metres wide with ``force`` newtons; True when the
        fingers stopped on something (a grasp), False when they closed on nothing."""
        ...

    def open_gripper(self) -> None:
        """Open the fingers fully (releases what they hold)."""
        ...


@runtime_checkable
class WristCamera(Protocol):
    """An RGB-D camera on the arm's hand (a RealSense D435)."""

    def capture(self):
        """One :class:`~chairprep.perception.camera.DepthFrame` from where the camera is now
        (its ``T_world_camera`` is the camera pose the arm reports)."""
        ...


@runtime_checkable
class ObjectTracker(Protocol):
    """Finds the fiducial tags on the object's handles in camera images."""

    def detect(self, frames: Sequence) -> tuple:
        """:class:`~chairprep.perception.tags.TagDetection` of every tag seen in ``frames``
        (``frame_index`` indexes ``frames``), world frame."""
        ...


@runtime_checkable
class Humanoid(Protocol):
    """A small humanoid that walks in SE(2) and places what it holds (a NAO with the bear)."""

    def se2(self) -> np.ndarray:
        """(3,) where it stands: ``(x, y, yaw)``, metres and radians, world frame."""
        ...

    def walk(self, poses: np.ndarray, *, final_step_start: int | None = None) -> None:
        """Walk through the SE(2) waypoints ``poses`` (n, 3). From ``final_step_start`` on they
        are the last short step to the stance, where the feet come close to the chair. Raises
        :class:`~chairprep.errors.RobotError` when it cannot (it fell, an obstacle)."""
        ...

    def place_bear(self, trajectory: np.ndarray, joint_names: Sequence[str], T_world_bear: np.ndarray) -> None:
        """Play the whole-body ``trajectory`` (n, len(joint_names)) radians, which ends with the
        bear held at ``T_world_bear`` (bear frame: origin at its seat, x facing forward), and
        let go of the bear."""
        ...
