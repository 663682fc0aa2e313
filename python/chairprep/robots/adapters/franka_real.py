"""The :class:`~chairprep.robots.interfaces.Arm` on a real Franka through franky-control.

`franky <https://github.com/TimSchneider42/franky>`_ (PyPI ``franky-control``) plans jerk-limited
trajectories with Ruckig inside its 1 kHz control thread, so Python only sends waypoints. The
2.0.0 wheel bundles libfranka 0.21.2 (FR3 system versions); an older Panda (FER) needs the
project's release wheels built for its libfranka (0.9.2 for most Pandas), see its README.

Requirements on the control PC (franky's setup instructions): a PREEMPT_RT kernel, the user in a
``realtime`` group with rtprio 99 and memlock limits, a wired connection to the robot's FCI
address, brakes unlocked and FCI enabled in Desk. Without the real-time kernel motions abort with
``communication_constraints_violation``.

Frames: ``T_world_base`` places the robot's base frame ``O`` in the world (identity when the
world frame is the robot's base). franky reports the end effector pose ``O_T_EE`` of the hand
configured in Desk (the TCP between the fingertips for the Franka Hand).

Every call into franky is in :class:`_Franky` below, so adapting to another franky version (or
to panda-python) means editing that class only.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from ...errors import InputError, RobotError
from . import _require

__all__ = ["FrankyArm"]

_INSTALL_HINT = ("Install it with pip install 'chairprep[franka]' (franky-control). franky drives the arm at "
                 "1 kHz: the control PC needs a real-time (PREEMPT_RT) kernel and real-time permissions, see "
                 "https://github.com/TimSchneider42/franky#setup")

# Names of franky's exception classes (libfranka's, registered by pybind11, plus franky's own);
# none derives from another, so all are caught.
_FRANKY_ERRORS = ("Exception", "CommandException", "ControlException", "NetworkException", "ProtocolException",
                  "RealtimeException", "IncompatibleVersionException", "InvalidOperationException",
                  "ModelException", "InvalidMotionTypeException", "MotionReuseException",
                  "ReactionRecursionException", "GripperException")


def _positive(value: Any, what: str, hi: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (0.0 < float(value) <= hi):
        raise InputError(f"{what} must be a number in (0, {hi:g}], got {value!r}")
    return float(value)


def _rigid(value: Any, what: str) -> np.ndarray:
    from ...perception.camera import _rigid as check

    return check(value, what)


def _decimate(path: np.ndarray, max_step: float, tol: float = 0.005) -> np.ndarray:
    """The waypoints of ``path`` (n, 7), its first row excluded, that a driver stopping at every
    waypoint needs.

    Ramer-Douglas-Peucker in joint space: a waypoint is dropped when every waypoint it stands for
    lies within ``tol`` radians (in each joint) of the straight segment between the kept ones,
    so a densely interpolated polyline keeps only its corners. Each segment is then cut into
    equal parts of at most ``max_step`` radians in any joint (franky's time-synchronised profiles
    deviate a little from the straight segment between two waypoints; short segments keep that
    deviation small).
    """
    n = len(path)
    keep = np.zeros(n, dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, seg = path[i], path[j] - path[i]
        inner = path[i + 1:j]
        length2 = float(seg @ seg)
        t = np.zeros(len(inner)) if length2 < 1e-24 else np.clip((inner - a) @ seg / length2, 0.0, 1.0)
        deviation = np.max(np.abs(inner - (a + t[:, None] * seg)), axis=1)
        k = int(np.argmax(deviation))
        if deviation[k] > tol:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    corners = path[keep]
    out = []
    for a, b in zip(corners[:-1], corners[1:]):
        parts = max(1, int(math.ceil(float(np.max(np.abs(b - a))) / max_step - 1e-9)))
        out.extend(a + (b - a) * (k / parts) for k in range(1, parts))
        out.append(b.copy())
    return np.array(out)


class _Franky:
    """The franky calls of :class:`FrankyArm`, in one place."""

    def __init__(self, franky, host: str, dynamics_factor: float):
        self.m = franky
        self.errors = tuple(e for e in (getattr(franky, n, None) for n in _FRANKY_ERRORS)
                            if isinstance(e, type) and issubclass(e, BaseException)) + (RuntimeError,)
        self.robot = franky.Robot(host)
        self.robot.relative_dynamics_factor = dynamics_factor
        self.gripper = franky.Gripper(host)

    def recover(self) -> None:
        try:
            self.robot.recover_from_errors()
        except self.errors:
            pass

    def joint_positions(self) -> np.ndarray:
        return np.array(self.robot.current_joint_state.position, dtype=np.float64).reshape(7)

    def O_T_EE(self) -> np.ndarray:
        return np.array(self.robot.current_cartesian_state.pose.end_effector_pose.matrix, dtype=np.float64)

    def F_T_EE(self) -> np.ndarray:
        return np.array(self.robot.state.F_T_EE.matrix, dtype=np.float64)

    def external_force(self) -> np.ndarray:
        """(3,) the estimated external force on the end effector, base frame (O_F_ext_hat_K)."""
        return np.array(self.robot.state.O_F_ext_hat_K, dtype=np.float64).reshape(6)[:3]

    def follow(self, waypoints: np.ndarray, factor: float) -> None:
        f = self.m
        motion = f.JointWaypointMotion([f.JointWaypoint(q.tolist()) for q in waypoints],
                                       relative_dynamics_factor=factor)
        self.robot.move(motion)

    def move_until_force(self, t_ee: np.ndarray, d_base: np.ndarray, f0: np.ndarray, threshold: float,
                         factor: float) -> None:
        """A relative Cartesian move by ``t_ee`` (end effector frame) that stops when the change of
        the external force along ``d_base`` (base frame) since ``f0`` exceeds ``threshold``."""
        f = self.m
        M = np.eye(4)
        M[:3, 3] = t_ee
        motion = f.CartesianMotion(f.Affine(M), f.ReferenceType.Relative, relative_dynamics_factor=factor)
        along = ((f.Measure.FORCE_X - float(f0[0])) * float(d_base[0])
                 + (f.Measure.FORCE_Y - float(f0[1])) * float(d_base[1])
                 + (f.Measure.FORCE_Z - float(f0[2])) * float(d_base[2]))
        # Squared, so the sign convention of libfranka's force estimate does not matter.
        motion.add_reaction(f.Reaction(along * along > threshold * threshold, f.CartesianStopMotion()))
        self.robot.move(motion)

    def grasp(self, width: float, speed: float, force: float, tolerance: float) -> bool:
        return bool(self.gripper.grasp(width, speed, force, epsilon_inner=tolerance, epsilon_outer=tolerance))

    def open(self, speed: float) -> bool:
        return bool(self.gripper.open(speed))


class FrankyArm:
    """A Franka arm and its hand, driven by franky-control.

    Parameters
    ----------
    host : str
        The robot's FCI hostname or IP address (for example ``"172.16.0.2"``).
    dynamics_factor : float
        Fraction in (0, 1] of the robot's velocity, acceleration and jerk limits every motion may
        use (default 0.2). Start low on a new setup.
    T_world_base : (4, 4) array_like, optional
        Pose of the robot's base frame in the world; identity by default.
    holding_factor : float
        Further factor on the dynamics while the hand holds the object (default 0.5).
    contact_factor : float
        Factor on the dynamics of the straight move in :meth:`move_until_contact` (default 0.25:
        with the default ``dynamics_factor``, 5 % of the limits, so the force reaction stops the
        hand gently).
    max_joint_step : float
        Longest joint-space segment sent to franky, radians (default 0.25); see :meth:`follow`.
    gripper_speed : float
        Finger speed, m/s (default 0.05).
    grasp_tolerance : float
        A grasp succeeds when the fingers stop within this many metres of the expected width, on
        either side (default 0.01).

    Raises
    ------
    RobotError
        franky is not installed, or the robot or its gripper cannot be reached.
    InputError
        Bad parameters.

    Notes
    -----
    The arm validates and reports, but does not plan: waypoints come from
    :func:`chairprep.robots.franka.plan`. Its collision behaviour (reflex thresholds) is franky's
    default; a reflex stops the motion, is reported as a :class:`RobotError`, and the adapter
    calls franky's automatic error recovery so the next command can run.
    """

    def __init__(self, host: str, *, dynamics_factor: float = 0.2, T_world_base: Any = None,
                 holding_factor: float = 0.5, contact_factor: float = 0.25, max_joint_step: float = 0.25,
                 gripper_speed: float = 0.05, grasp_tolerance: float = 0.01):
        if not isinstance(host, str) or not host:
            raise InputError(f"host must be the robot's hostname or IP address, got {host!r}")
        self.host = host
        self.dynamics_factor = _positive(dynamics_factor, "dynamics_factor", 1.0)
        self.holding_factor = _positive(holding_factor, "holding_factor", 1.0)
        self.contact_factor = _positive(contact_factor, "contact_factor", 1.0)
        self.max_joint_step = _positive(max_joint_step, "max_joint_step", math.pi)
        self.gripper_speed = _positive(gripper_speed, "gripper_speed", 0.1)
        self.grasp_tolerance = _positive(grasp_tolerance, "grasp_tolerance", 0.08)
        self.T_world_base = np.eye(4) if T_world_base is None else _rigid(T_world_base, "T_world_base")
        franky = _require("franky", "FrankyArm", _INSTALL_HINT)
        try:
            self._d = _Franky(franky, host, self.dynamics_factor)
        except Exception as exc:  # franky's exceptions are not importable before franky is
            raise RobotError(f"cannot connect to the Franka at {host!r}: {type(exc).__name__}: {exc}. Check the "
                             "network, that FCI is enabled in Desk and that franky's libfranka matches the "
                             "robot's system version.") from exc

    def __repr__(self) -> str:
        return f"FrankyArm({self.host!r}, dynamics_factor={self.dynamics_factor:g})"

    def _call(self, what: str, fn, *args):
        try:
            return fn(*args)
        except self._d.errors as exc:
            self._d.recover()
            raise RobotError(f"the Franka could not {what}: {type(exc).__name__}: {exc}") from exc

    # -- state --------------------------------------------------------------------------------

    def joint_positions(self) -> np.ndarray:
        """(7,) measured joint angles, radians."""
        return self._call("report its joint positions", self._d.joint_positions)

    def ee_pose(self) -> np.ndarray:
        """(4, 4) measured end effector (TCP) pose in the world."""
        return self.T_world_base @ self._call("report its pose", self._d.O_T_EE)

    def flange_pose(self) -> np.ndarray:
        """(4, 4) measured flange pose in the world: the ``arm_pose_fn`` of a
        :class:`~chairprep.robots.adapters.realsense.RealSenseCamera` mounted on the flange."""
        T = self._call("report its pose", lambda: self._d.O_T_EE() @ np.linalg.inv(self._d.F_T_EE()))
        return self.T_world_base @ T

    # -- motion -------------------------------------------------------------------------------

    def follow(self, waypoints: Any, *, holding: bool = False) -> None:
        """Move through joint-space ``waypoints`` (n, 7) from the current configuration.

        franky stops at each waypoint it is sent, so a dense path is decimated first: waypoints
        within 5 mrad of the straight joint-space segment between their neighbours are dropped
        (corners and the end kept), and segments are cut to at most ``max_joint_step``.
        ``holding`` slows the motion by ``holding_factor``.

        Raises
        ------
        InputError
            ``waypoints`` is not (n, 7) finite.
        RobotError
            The path does not start at the current configuration (within 0.05 rad), or the
            robot refused or aborted the motion (a reflex, a limit violation).
        """
        path = np.array(waypoints, dtype=np.float64)
        if path.ndim != 2 or path.shape[1] != 7 or len(path) == 0 or not np.all(np.isfinite(path)):
            raise InputError(f"waypoints must be (n, 7) finite radians, got shape {path.shape}")
        q = self.joint_positions()
        if float(np.max(np.abs(path[0] - q))) > 0.05:
            raise RobotError("the path does not start at the arm's current configuration "
                             f"(largest joint difference {float(np.max(np.abs(path[0] - q))):.3f} rad)")
        targets = _decimate(np.vstack([q, path]), self.max_joint_step)
        factor = self.holding_factor if holding else 1.0
        self._call("follow the path", self._d.follow, targets, factor)

    def move_until_contact(self, direction: Any, max_distance: float, force_threshold: float) -> float:
        """Move the TCP straight along the world unit vector ``direction`` until the external
        force along it changes by more than ``force_threshold`` newtons (relative to the force
        measured before the move, so a held object's weight does not count) or ``max_distance``
        metres are covered; returns the distance moved along ``direction``, metres."""
        d = np.array(direction, dtype=np.float64)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or abs(float(np.linalg.norm(d)) - 1.0) > 1e-3:
            raise InputError(f"direction must be a unit 3-vector, got {direction!r}")
        d = d / np.linalg.norm(d)
        max_distance = _positive(max_distance, "max_distance", 0.5)
        force_threshold = _positive(force_threshold, "force_threshold", 100.0)
        d_base = self.T_world_base[:3, :3].T @ d
        T_before = self._call("report its pose", self._d.O_T_EE)
        f0 = self._call("report its external force", self._d.external_force)
        # A relative Cartesian target is expressed in the end effector frame.
        t_ee = T_before[:3, :3].T @ (d_base * max_distance)
        self._call("move until contact", self._d.move_until_force, t_ee, d_base, f0, force_threshold,
                   self.contact_factor)
        T_after = self._call("report its pose", self._d.O_T_EE)
        moved = float((T_after[:3, 3] - T_before[:3, 3]) @ d_base)
        return min(max(moved, 0.0), max_distance)

    # -- gripper ------------------------------------------------------------------------------

    def close_gripper(self, width: float, force: float = 40.0) -> bool:
        """Grasp an object ``width`` metres wide with ``force`` newtons; True when the fingers
        stopped within ``grasp_tolerance`` of that width, False when they closed on nothing (or
        on something of another width)."""
        if isinstance(width, bool) or not isinstance(width, numbers.Real) or not 0.0 <= float(width) <= 0.08:
            raise InputError(f"width must be in [0, 0.08] metres (the Franka Hand's stroke), got {width!r}")
        force = _positive(force, "force", 140.0)
        return self._call("grasp", self._d.grasp, float(width), self.gripper_speed, force, self.grasp_tolerance)

    def open_gripper(self) -> None:
        """Open the fingers fully."""
        if not self._call("open the gripper", self._d.open, self.gripper_speed):
            raise RobotError("the Franka gripper did not open (blocked fingers?)")
