"""The :class:`~chairprep.robots.interfaces.Humanoid` on a real NAO through NAOqi's ``qi``.

``qi`` (PyPI, libqi's Python 3 bindings; wheels for Linux x86_64 and macOS arm64) connects to
NAOqi on the robot (``tcp://<nao>:9559``; port 9503/9561 on some NAOqi 2.9 setups) and calls its
services; this adapter uses ``ALMotion`` only:

- ``getRobotPosition(True)`` -- NAO's odometry ``(x, y, theta)`` in its odometry frame (where it
  booted, drifting a few centimetres per metre walked);
- ``moveTo(x, y, theta)`` -- walk to a target given in the robot frame; returns False when the
  walk was stopped (a fall, the foot bumpers, a collision);
- ``angleInterpolation(names, angles, times, True)`` -- a whole-body joint trajectory;
- ``openHand(name)``.

World frame
-----------
The loop plans in the world frame (table top z = 0). NAO knows only its odometry, so
:class:`NaoHumanoid` needs ``T_world_odom``, the pose of the odometry frame in the world, as an
SE(2) ``(x, y, yaw)``; the default (identity) is right only if NAO booted exactly at the world
origin facing +x. **A real setup must calibrate it** each time NAO's odometry is reset: stand NAO
at a known world pose (for example marked on the floor, or measured with the wrist camera seeing a
tag on NAO's head) and call :meth:`NaoHumanoid.calibrate`. Or pass ``localisation``, a callable
returning NAO's world ``(x, y, yaw)`` from an external system (motion capture, a tag tracker),
which then replaces odometry entirely.

Joint names
-----------
``place_bear`` takes NAOqi joint names (``HeadYaw``, ``LShoulderPitch``, ``RKneePitch``, ...).
A name without its side prefix (``HipPitch``, ``ShoulderRoll``, ...) is a symmetric pair: it drives
both ``L<name>`` and ``R<name>``, with the same angle for pitch joints, ``HipYawPitch`` (one motor
on NAO) and the hands, and the mirrored angle (``R = -L``) for roll and yaw joints, whose axes NAO
mirrors between its sides; the value given is the left side's.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, Callable, Sequence

import numpy as np

from ...errors import InputError, RobotError
from . import _require

__all__ = ["NaoHumanoid", "NAOQI_JOINTS", "expand_joint_names"]

_INSTALL_HINT = ("Install it with pip install 'chairprep[nao]' (the qi package: libqi's Python bindings, "
                 "wheels for Linux x86_64 and macOS arm64).")

_SIDED = ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll", "WristYaw", "Hand",
          "HipYawPitch", "HipRoll", "HipPitch", "KneePitch", "AnklePitch", "AnkleRoll")

#: NAOqi's joint names of NAO (H25: 25 joints plus the two hands' open/close "joints").
NAOQI_JOINTS = ("HeadYaw", "HeadPitch") + tuple(side + j for side in "LR" for j in _SIDED)

# Unprefixed names whose right joint has the same sign as the left one; the others are mirrored.
_SAME_SIGN = {"HipYawPitch", "Hand"}


def _same_sign(name: str) -> bool:
    return name.endswith("Pitch") or name in _SAME_SIGN


def expand_joint_names(joint_names: Sequence[str]) -> tuple[list[str], list[int], list[float]]:
    """NAOqi names for ``joint_names``, with each one's source column and sign.

    Returns ``(names, columns, signs)``: joint ``names[k]`` takes ``signs[k] * trajectory[:, columns[k]]``.
    See the module notes for symmetric (unprefixed) names.

    Raises
    ------
    InputError
        An unknown name, or a joint named twice.
    """
    names, columns, signs = [], [], []
    for i, name in enumerate(joint_names):
        if not isinstance(name, str):
            raise InputError(f"joint_names[{i}] must be a string, got {name!r}")
        if name in NAOQI_JOINTS:
            names.append(name)
            columns.append(i)
            signs.append(1.0)
        elif name in _SIDED:
            names += ["L" + name, "R" + name]
            columns += [i, i]
            signs += [1.0, 1.0 if _same_sign(name) else -1.0]
        else:
            raise InputError(f"unknown NAO joint {name!r}: use NAOqi names ({', '.join(NAOQI_JOINTS)}) or a "
                             f"side-less pair ({', '.join(_SIDED)})")
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise InputError(f"joints named more than once (directly or through a symmetric pair): {dup}")
    return names, columns, signs


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _se2(value: Any, what: str) -> np.ndarray:
    """(3,) ``(x, y, yaw)`` from a (3,) vector or a (3, 3) homogeneous SE(2) matrix."""
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be (x, y, yaw) or a (3, 3) SE(2) matrix") from None
    if not np.all(np.isfinite(a)):
        raise InputError(f"{what} contains NaN or inf")
    if a.shape == (3,):
        return np.array([a[0], a[1], _wrap(a[2])])
    if a.shape == (3, 3):
        R = a[:2, :2]
        if np.abs(R @ R.T - np.eye(2)).max() > 1e-6 or np.linalg.det(R) < 0 or not np.allclose(a[2], [0, 0, 1]):
            raise InputError(f"{what} must be a rigid SE(2) transform")
        return np.array([a[0, 2], a[1, 2], math.atan2(a[1, 0], a[0, 0])])
    raise InputError(f"{what} must be (x, y, yaw) or a (3, 3) SE(2) matrix, got shape {a.shape}")


def _compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """SE(2) ``a * b``."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return np.array([a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], _wrap(a[2] + b[2])])


def _relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """SE(2) ``a^-1 * b``: pose ``b`` in the frame of ``a``."""
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy, _wrap(b[2] - a[2])])


def _positive(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not float(value) > 0 \
            or not math.isfinite(float(value)):
        raise InputError(f"{what} must be a positive number, got {value!r}")
    return float(value)


class NaoHumanoid:
    """A NAO driven through NAOqi's ALMotion.

    Parameters
    ----------
    url : str
        NAOqi's address, ``tcp://<host>:<port>`` (default ``tcp://nao.local:9559``).
    localisation : callable () -> (3,), optional
        NAO's world pose ``(x, y, yaw)`` from an external system; replaces odometry (and
        ``T_world_odom``) when given.
    T_world_odom : (3,) or (3, 3) array_like, optional
        Pose of NAO's odometry frame in the world, ``(x, y, yaw)`` or a homogeneous SE(2)
        matrix; identity by default. Calibrate it (see the module notes and :meth:`calibrate`).
    min_step, min_turn : float
        Waypoints of :meth:`walk` closer than ``min_step`` metres and ``min_turn`` radians to the
        previous target are skipped (defaults 0.1 m and 0.35 rad): each ``moveTo`` starts and stops
        walking, so a densely interpolated path is walked in steps of about this size.
    max_start_offset : float
        :meth:`walk` refuses a path that starts farther than this from where NAO is, metres
        (default 0.3: an uncalibrated ``T_world_odom``).
    joint_speed : float
        Speed of the fastest joint in :meth:`place_bear`, rad/s (default 0.5); sets the
        trajectory's timing.
    retreat : float
        How far NAO steps back after letting go of the bear, metres (default 0.1; 0 for none).
    max_reach : float
        :meth:`place_bear` refuses a bear pose farther (horizontally) than this from NAO, metres
        (default 0.6).

    Raises
    ------
    RobotError
        qi is not installed, or NAOqi cannot be reached.
    """

    def __init__(self, url: str = "tcp://nao.local:9559", *, localisation: Callable[[], Any] | None = None,
                 T_world_odom: Any = None, min_step: float = 0.1, min_turn: float = 0.35,
                 max_start_offset: float = 0.3, joint_speed: float = 0.5, retreat: float = 0.1,
                 max_reach: float = 0.6):
        if not isinstance(url, str) or not url:
            raise InputError(f"url must be NAOqi's address such as 'tcp://nao.local:9559', got {url!r}")
        if localisation is not None and not callable(localisation):
            raise InputError("localisation must be a callable returning NAO's world (x, y, yaw)")
        self.url = url
        self.localisation = localisation
        self.T_world_odom = np.zeros(3) if T_world_odom is None else _se2(T_world_odom, "T_world_odom")
        self.min_step = _positive(min_step, "min_step")
        self.min_turn = _positive(min_turn, "min_turn")
        self.max_start_offset = _positive(max_start_offset, "max_start_offset")
        self.joint_speed = _positive(joint_speed, "joint_speed")
        if isinstance(retreat, bool) or not isinstance(retreat, numbers.Real) or not 0.0 <= float(retreat) <= 0.5:
            raise InputError(f"retreat must be in [0, 0.5] metres, got {retreat!r}")
        self.retreat = float(retreat)
        self.max_reach = _positive(max_reach, "max_reach")
        qi = _require("qi", "NaoHumanoid", _INSTALL_HINT)
        try:
            self._session = qi.Session()
            self._session.connect(url)
            self._motion = self._session.service("ALMotion")
        except Exception as exc:  # qi raises RuntimeError for every remote failure
            raise RobotError(f"cannot connect to NAOqi at {url!r}: {exc}") from exc

    def __repr__(self) -> str:
        return f"NaoHumanoid({self.url!r})"

    def _call(self, what: str, method: str, *args):
        try:
            return getattr(self._motion, method)(*args)
        except Exception as exc:  # qi raises RuntimeError for every remote failure
            raise RobotError(f"NAO could not {what}: ALMotion.{method} failed: {exc}") from exc

    def close(self) -> None:
        """Close the NAOqi session."""
        close = getattr(self._session, "close", None)
        if callable(close):
            close()

    # -- where NAO is --------------------------------------------------------------------------

    def odometry(self) -> np.ndarray:
        """(3,) NAO's odometry ``(x, y, theta)`` in its odometry frame (``getRobotPosition(True)``)."""
        p = np.array(self._call("report its position", "getRobotPosition", True), dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise RobotError(f"ALMotion.getRobotPosition returned {p!r}, not (x, y, theta)")
        return p

    def se2(self) -> np.ndarray:
        """(3,) where NAO stands: ``(x, y, yaw)``, world frame."""
        if self.localisation is not None:
            return _se2(self.localisation(), "localisation()")
        return _compose(self.T_world_odom, self.odometry())

    def calibrate(self, world_se2: Any) -> np.ndarray:
        """Set ``T_world_odom`` so that NAO's current odometry pose is ``world_se2`` (its known
        world pose, ``(x, y, yaw)``); returns the new ``T_world_odom``."""
        world = _se2(world_se2, "world_se2")
        odom = self.odometry()
        # T_world_odom * odom = world  =>  T_world_odom = world * odom^-1.
        self.T_world_odom = _compose(world, _relative(odom, np.zeros(3)))
        return self.T_world_odom.copy()

    # -- walking -------------------------------------------------------------------------------

    def _move_to(self, step: np.ndarray) -> None:
        ok = self._call("walk", "moveTo", float(step[0]), float(step[1]), float(step[2]))
        if ok is False:
            raise RobotError(f"NAO's walk was stopped (moveTo({step[0]:.3f}, {step[1]:.3f}, {step[2]:.3f}) "
                             "returned False: a fall, an obstacle or the bumpers)")

    def _wake(self) -> None:
        if not self._call("report whether it is awake", "robotIsWakeUp"):
            self._call("wake up", "wakeUp")

    def walk(self, poses: Any, *, final_step_start: int | None = None) -> None:
        """Walk through the world SE(2) waypoints ``poses`` (n, 3).

        ``final_step_start`` (the index where the last short step to the stance begins) changes
        nothing here: NAOqi walks every step the same way; it matters to planners and the twin.

        Each kept waypoint (see ``min_step``) becomes one ``moveTo`` to the waypoint expressed in
        the robot frame at the moment the step starts, from the live pose (:meth:`se2`), so
        odometry errors of one step are corrected by the next.

        Raises
        ------
        InputError
            ``poses`` is not (n, 3) finite.
        RobotError
            The path does not start near NAO, or a ``moveTo`` failed.
        """
        p = np.array(poses, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0 or not np.all(np.isfinite(p)):
            raise InputError(f"poses must be (n, 3) SE(2) waypoints, got shape {p.shape}")
        here = self.se2()
        offset = float(np.linalg.norm(p[0, :2] - here[:2]))
        if offset > self.max_start_offset:
            raise RobotError(f"the walk starts {offset:.2f} m from where NAO is ({here[0]:.2f}, {here[1]:.2f}): "
                             "is T_world_odom calibrated?")
        targets, last = [], here
        for i, q in enumerate(p):
            d = _relative(last, q)
            if i == len(p) - 1 or math.hypot(d[0], d[1]) >= self.min_step or abs(d[2]) >= self.min_turn:
                targets.append(q)
                last = q
        self._wake()
        self._call("get ready to walk", "moveInit")
        for q in targets:
            step = _relative(self.se2(), q)
            if math.hypot(step[0], step[1]) < 1e-3 and abs(step[2]) < 1e-3:
                continue
            self._move_to(step)

    # -- seating the bear ----------------------------------------------------------------------

    def place_bear(self, trajectory: Any, joint_names: Sequence[str], T_world_bear: Any) -> None:
        """Play the whole-body ``trajectory`` (n, len(joint_names)) radians with
        ``angleInterpolation``, open both hands, and step back ``retreat`` metres.

        Timing: each segment lasts its largest joint change divided by ``joint_speed`` (at least
        0.05 s), the first one from the joints' current angles.

        Raises
        ------
        InputError
            Bad trajectory, names (see :func:`expand_joint_names`) or pose.
        RobotError
            The bear pose is out of NAO's reach (``max_reach``), or NAOqi failed.
        """
        names, columns, signs = expand_joint_names(list(joint_names))
        traj = np.array(trajectory, dtype=np.float64)
        if traj.ndim != 2 or len(traj) == 0 or traj.shape[1] != len(joint_names) or not np.all(np.isfinite(traj)):
            raise InputError(f"trajectory must be (n, {len(joint_names)}) finite radians, got shape {traj.shape}")
        T = np.array(T_world_bear, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InputError("T_world_bear must be a finite (4, 4) pose")
        here = self.se2()
        reach = float(np.linalg.norm(T[:2, 3] - here[:2]))
        if reach > self.max_reach:
            raise RobotError(f"the bear's pose is {reach:.2f} m from NAO, beyond its reach ({self.max_reach:g} m): "
                             "NAO is not at its stance, or T_world_odom is not calibrated")
        angles = traj[:, columns] * np.array(signs)
        current = np.array(self._call("report its joint angles", "getAngles", names, True), dtype=np.float64)
        if current.shape != (len(names),):
            raise RobotError(f"ALMotion.getAngles returned {len(current)} angles for {len(names)} joints")
        previous = np.vstack([current[None], angles[:-1]])
        durations = np.maximum(np.max(np.abs(angles - previous), axis=1) / self.joint_speed, 0.05)
        times = np.cumsum(durations).tolist()
        self._wake()
        self._call("play the seating trajectory", "angleInterpolation", names,
                   [angles[:, k].tolist() for k in range(len(names))], [list(times) for _ in names], True)
        for hand in ("LHand", "RHand"):
            self._call("open its hand", "openHand", hand)
        if self.retreat > 0:
            self._move_to(np.array([-self.retreat, 0.0, 0.0]))
