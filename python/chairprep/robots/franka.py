"""The Franka Emika Panda arm of the digital twin: kinematics, inverse kinematics, a sphere
collision model, and collision-free joint-space motion planning with OMPL.

Units are metres and radians; the world frame has z up and the table top is the plane z = 0.
A pose ``T_world_x`` is a (4, 4) float64 homogeneous transform taking coordinates in frame x to
world coordinates.

Frames
------
- link0 (the base) is placed in the world by :class:`Panda` ``base``; links 1..7 and the flange
  follow Franka's modified (Craig) Denavit-Hartenberg parameters, so they coincide with the
  ``panda_link1`` .. ``panda_link8`` frames of ``franka_description``.
- The Franka Hand is mounted on the flange turned -pi/4 about z; its TCP lies 0.1034 m beyond
  the flange on the hand's z axis. TCP axes: z is the approach direction (out of the fingers),
  y is the direction along which the fingers close, x = y cross z.
- The wrist camera (an RGB-D camera such as a RealSense D435 on a hand bracket) uses the OpenCV
  optical frame: z along the optical axis (parallel to the TCP's approach axis), x right, y
  down in the image. It sits 6.5 cm off the TCP axis along TCP x and 6 cm behind the TCP, so the
  fingers appear at the bottom of its images.

OMPL and open3d are imported on first use: :class:`Panda` alone loads neither.
"""

from __future__ import annotations

import itertools
import math
import numbers
import time
from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np
import trimesh

from ..errors import InputError, PlanningError

__all__ = [
    "JOINT_LOWER", "JOINT_UPPER", "HOME", "PAYLOAD", "REACH", "T_FLANGE_TCP", "T_TCP_CAMERA",
    "GRIPPER_MAX_OPENING", "LINK_NAMES", "Panda", "CollisionScene", "Attachment", "JointPath",
    "plan", "path_is_valid", "cartesian_path",
]


def _ro(value) -> np.ndarray:
    array = np.array(value, dtype=np.float64)
    array.setflags(write=False)
    return array


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _pose(R, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


# ------------------------------------------------------------------------------------------
# Constants (Franka's "Robot and interface specifications" for the Panda)
# ------------------------------------------------------------------------------------------

JOINT_LOWER = _ro([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
JOINT_UPPER = _ro([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
HOME = _ro([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])
PAYLOAD = 3.0
REACH = 0.855
GRIPPER_MAX_OPENING = 0.08

_DH_A = np.array([0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088])
_DH_D = np.array([0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0])
_DH_ALPHA = np.array([0.0, -math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2, math.pi / 2])
_D_FLANGE = 0.107
_TCP_OFFSET = 0.1034

_T_FLANGE_HAND = _pose(_rot_z(-math.pi / 4), [0.0, 0.0, 0.0])
T_FLANGE_TCP = _ro(_pose(_rot_z(-math.pi / 4), [0.0, 0.0, _TCP_OFFSET]))
# Camera x = TCP y, camera y = -TCP x: the fingers (towards -x of the camera) are at the image's
# bottom, as with a camera on the back of a hand bracket.
T_TCP_CAMERA = _ro(_pose(_rot_z(math.pi / 2), [0.065, 0.0, -0.06]))

LINK_NAMES = ("link0", "link1", "link2", "link3", "link4", "link5", "link6", "link7", "hand", "fingers")
_N_LINKS = len(LINK_NAMES)
_HAND, _FINGERS = 8, 9

# Joint limits stay this far inside for IK results, so that a solution is strictly inside.
_IK_LIMIT_MARGIN = 1e-3
# Upper bound of the distance from joint 2's axis point to the TCP (triangle inequality over
# the links): targets beyond it are rejected without iterating.
_MAX_SHOULDER_TO_TCP = (math.hypot(0.316, 0.0825) + math.hypot(0.384, 0.0825)
                        + math.hypot(0.088, _D_FLANGE + _TCP_OFFSET))

# Largest joint change (any joint, radians) between two configurations checked along a motion.
_MOTION_STEP = 0.01
# Finer re-check of planned paths before they are returned.
_VERIFY_STEP = 0.004
_MAX_JOINT_JUMP = 0.3


# ------------------------------------------------------------------------------------------
# Collision geometry
# ------------------------------------------------------------------------------------------

def _capsule(frame: int, link: int, p1, p2, radius: float, n: int):
    """n spheres covering the capsule p1-p2 of ``radius``: spaced s apart, each of radius
    sqrt(r^2 + (s/2)^2) so that the capsule's surface between two centres stays inside."""
    p1, p2 = np.asarray(p1, float), np.asarray(p2, float)
    if n == 1:
        return [(frame, link, (p1 + p2) / 2, radius + np.linalg.norm(p2 - p1) / 2)]
    s = np.linalg.norm(p2 - p1) / (n - 1)
    r = math.hypot(radius, s / 2)
    return [(frame, link, p1 + (p2 - p1) * i / (n - 1), r) for i in range(n)]


# Frame indices: 0 base (link0), 1..7 links, 8 flange, 9 hand (TCP orientation, origin at the
# flange). Capsules follow franka_description's collision capsules (link frames, radii without
# its 3 cm self-collision padding); the hand, the fingers' sweep and the camera are boxes
# covered by spheres.
_SPHERE_TABLE = (
    # link0: the base column, and the connector housing behind it
    _capsule(0, 0, (0, 0, 0.03), (0, 0, 0.14), 0.06, 3)
    + _capsule(0, 0, (-0.09, 0, 0.06), (-0.06, 0, 0.06), 0.06, 1)
    # link1: above the base column (which belongs to link0) up to the shoulder
    + _capsule(1, 1, (0, 0, -0.19), (0, 0, -0.05), 0.06, 3)
    + _capsule(2, 2, (0, 0, -0.06), (0, 0, 0.06), 0.06, 3)
    + _capsule(3, 3, (0, 0, -0.22), (0, 0, -0.07), 0.06, 3)
    + _capsule(4, 4, (0, 0, -0.06), (0, 0, 0.06), 0.06, 3)
    + _capsule(5, 5, (0, 0, -0.31), (0, 0, -0.21), 0.06, 2)
    + _capsule(5, 5, (0, 0.08, -0.20), (0, 0.08, -0.06), 0.035, 4)
    + _capsule(6, 6, (0, 0, -0.07), (0, 0, 0.01), 0.05, 3)
    + _capsule(7, 7, (0, 0, -0.06), (0, 0, 0.08), 0.04, 3)
    # hand body: about 0.2 m along y, 0.06 m along x, from the flange to 0.058 m below it
    + _capsule(9, _HAND, (0, -0.08, 0.03), (0, 0.08, 0.03), 0.043, 5)
    # the wrist camera (a 90 x 25 x 25 mm body along TCP y)
    + _capsule(9, _HAND, (0.065, -0.025, _TCP_OFFSET - 0.06), (0.065, 0.025, _TCP_OFFSET - 0.06), 0.018, 2)
    # fingers: 2 x 2 cm bodies from z = 0.058 to 0.113, anywhere between closed and fully
    # open, i.e. the box |x| < 0.01, |y| < 0.06 (so a handle between them touches them)
    + _capsule(9, _FINGERS, (0, -0.04, 0.0855), (0, 0.04, 0.0855), 0.0293, 3)
)
_SPHERE_FRAME = np.array([s[0] for s in _SPHERE_TABLE], dtype=np.intp)
_SPHERE_LINK = np.array([s[1] for s in _SPHERE_TABLE], dtype=np.intp)
_SPHERE_LOCAL = np.array([np.append(s[2], 1.0) for s in _SPHERE_TABLE])  # homogeneous
_SPHERE_RADIUS = np.array([s[3] for s in _SPHERE_TABLE])
_SPHERE_LINK.setflags(write=False)
_SPHERE_RADIUS.setflags(write=False)


def _link_pair_allowed(a: int, b: int) -> bool:
    """Whether two links are checked against each other: not the same or adjacent links, not
    the hand against link6 and link7 (it is mounted on them), and not link1 against link3:
    their capsules overlap around the shoulder (link2) in most configurations, while the real
    links cannot meet within joint 2's limits."""
    a, b = min(a, b), max(a, b)
    return b - a >= 2 and (a, b) not in {(6, _HAND), (7, _HAND), (1, 3)}


_SELF_I, _SELF_J = (np.array(x, dtype=np.intp) for x in zip(*[
    (i, j) for i in range(len(_SPHERE_TABLE)) for j in range(i + 1, len(_SPHERE_TABLE))
    if _link_pair_allowed(_SPHERE_LINK[i], _SPHERE_LINK[j])]))
_SELF_RSUM = _SPHERE_RADIUS[_SELF_I] + _SPHERE_RADIUS[_SELF_J]


# ------------------------------------------------------------------------------------------
# Validation helpers
# ------------------------------------------------------------------------------------------

def _array(value, name: str) -> np.ndarray:
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numeric, got {type(value).__name__}") from exc
    return array


def _as_q(value, name: str = "q") -> np.ndarray:
    q = _array(value, name)
    if q.shape != (7,):
        raise InputError(f"{name} must be 7 joint angles (shape (7,)), got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise InputError(f"{name} contains NaN or inf: {q}")
    return q


def _as_qs(value, name: str) -> np.ndarray:
    q = _array(value, name)
    if q.ndim != 2 or q.shape[1] != 7 or q.shape[0] < 1:
        raise InputError(f"{name} must be (n, 7) joint angles with n >= 1, got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise InputError(f"{name} contains NaN or inf")
    return q


def _as_pose(value, name: str) -> np.ndarray:
    T = _array(value, name)
    if T.shape != (4, 4):
        raise InputError(f"{name} must be a (4, 4) homogeneous transform, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise InputError(f"{name} contains NaN or inf")
    if np.max(np.abs(T[3] - [0.0, 0.0, 0.0, 1.0])) > 1e-9:
        raise InputError(f"{name}'s last row must be [0, 0, 0, 1], got {T[3]}")
    R = T[:3, :3]
    if np.max(np.abs(R.T @ R - np.eye(3))) > 1e-6 or np.linalg.det(R) < 0:
        raise InputError(f"{name}'s upper-left 3 x 3 block is not a rotation matrix")
    return T


def _positive(value, name: str, *, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise InputError(f"{name} must be a finite number, got {value!r}")
    if value < 0 or (value == 0 and not allow_zero):
        raise InputError(f"{name} must be {'non-negative' if allow_zero else 'positive'}, got {value!r}")
    return float(value)


def _integer(value, name: str, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < lo:
        raise InputError(f"{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


def _links(value, name: str = "ignore_links_for_obstacles") -> np.ndarray:
    """Boolean mask over the links from an iterable of link indices."""
    mask = np.zeros(_N_LINKS, dtype=bool)
    try:
        items = list(value)
    except TypeError as exc:
        raise InputError(f"{name} must be an iterable of link indices 0..9") from exc
    for item in items:
        if isinstance(item, bool) or not isinstance(item, numbers.Integral) or not 0 <= item < _N_LINKS:
            raise InputError(f"{name} must hold link indices 0..9 (0..7 links, 8 hand, 9 fingers), got {item!r}")
        mask[int(item)] = True
    return mask


def _inv(T: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def _log_so3(R: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle) of R, robust near 0 and pi."""
    cos = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    angle = math.acos(cos)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-6:
        return w / 2.0
    if angle < math.pi - 1e-4:
        return w * (angle / (2.0 * math.sin(angle)))
    # Near pi the antisymmetric part vanishes; the axis is the dominant column of R + I.
    B = (R + np.eye(3)) / 2.0
    k = int(np.argmax(np.diag(B)))
    axis = B[:, k] / math.sqrt(max(B[k, k], 1e-12))
    axis /= np.linalg.norm(axis)
    if np.dot(axis, w) < 0:
        axis = -axis
    return axis * angle


def _exp_so3(w: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.eye(3)
    k = w / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def _dh_local(Q: np.ndarray) -> np.ndarray:
    """(N, 7, 4, 4) modified-DH transforms from frame i-1 to frame i for each configuration."""
    c, s = np.cos(Q), np.sin(Q)
    ca, sa = np.cos(_DH_ALPHA), np.sin(_DH_ALPHA)
    L = np.zeros(Q.shape + (4, 4))
    L[..., 0, 0], L[..., 0, 1], L[..., 0, 3] = c, -s, _DH_A
    L[..., 1, 0], L[..., 1, 1], L[..., 1, 2], L[..., 1, 3] = s * ca, c * ca, -sa, -sa * _DH_D
    L[..., 2, 0], L[..., 2, 1], L[..., 2, 2], L[..., 2, 3] = s * sa, c * sa, ca, ca * _DH_D
    L[..., 3, 3] = 1.0
    return L


_T_FLANGE = _pose(np.eye(3), [0.0, 0.0, _D_FLANGE])


def _segment(q0: np.ndarray, q1: np.ndarray, step: float) -> np.ndarray:
    """Configurations from q0 to q1 (both included), no joint moving more than ``step``."""
    n = max(1, int(math.ceil(float(np.max(np.abs(q1 - q0))) / step)))
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    return q0 + t * (q1 - q0)


def _densify(waypoints: np.ndarray, step: float) -> np.ndarray:
    parts = [waypoints[:1]]
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        parts.append(_segment(a, b, step)[1:])
    return np.concatenate(parts)


# ------------------------------------------------------------------------------------------
# The arm
# ------------------------------------------------------------------------------------------

class Panda:
    """Kinematics and collision geometry of a Franka Emika Panda with the Franka Hand.

    Parameters
    ----------
    base : (4, 4) array_like, optional
        ``T_world_link0``: the world pose of the base (link0), metres. Default identity: the
        base stands on the table top at the world origin.

    Attributes
    ----------
    base : (4, 4) float64, read-only
        World pose of link0.
    link_of_sphere : (n,) int, read-only
        For each row of :meth:`spheres`, the link it belongs to: 0..7 links, 8 hand (with the
        wrist camera), 9 fingers.
    """

    link_of_sphere = _SPHERE_LINK

    def __init__(self, base: Any = None) -> None:
        base = np.eye(4) if base is None else _as_pose(base, "base")
        self.base = _ro(base)

    def __repr__(self) -> str:
        return f"Panda(base at {np.round(self.base[:3, 3], 4).tolist()} m)"

    # -- kinematics -----------------------------------------------------------------------

    def _frames(self, Q: np.ndarray) -> np.ndarray:
        """(N, 10, 4, 4) world frames: base, links 1..7, flange, hand (see module doc)."""
        L = _dh_local(Q)
        F = np.empty(Q.shape[:1] + (10, 4, 4))
        F[:, 0] = self.base
        for i in range(7):
            F[:, i + 1] = F[:, i] @ L[:, i]
        F[:, 8] = F[:, 7] @ _T_FLANGE
        F[:, 9] = F[:, 8] @ _T_FLANGE_HAND
        return F

    def fk(self, q) -> np.ndarray:
        """World pose of the TCP.

        Parameters
        ----------
        q : (7,) array_like
            Joint angles, radians (not checked against the joint limits).

        Returns
        -------
        (4, 4) float64
            ``T_world_tcp``.
        """
        q = _as_q(q)
        return self._frames(q[None])[0, 8] @ T_FLANGE_TCP

    def link_frames(self, q) -> np.ndarray:
        """(8, 4, 4) world poses of links 1..7 and of the flange (link8) at joint angles q (7,),
        radians."""
        q = _as_q(q)
        return self._frames(q[None])[0, 1:9].copy()

    def camera_pose(self, q) -> np.ndarray:
        """World pose of the wrist camera's optical frame (OpenCV), ``fk(q) @ T_TCP_CAMERA``."""
        return self.fk(q) @ T_TCP_CAMERA

    @staticmethod
    def _jacobian_from(F: np.ndarray, p_tcp: np.ndarray) -> np.ndarray:
        # Joint i turns about z of frame i (modified DH): frames 1..7 of the stack.
        z = F[1:8, :3, 2]
        return np.vstack([np.cross(z, p_tcp - F[1:8, :3, 3]).T, z.T])

    def jacobian(self, q) -> np.ndarray:
        """Geometric Jacobian of the TCP in the world frame.

        Parameters
        ----------
        q : (7,) array_like
            Joint angles, radians.

        Returns
        -------
        (6, 7) float64
            Rows 0..2 map joint velocities (rad/s) to the TCP origin's linear velocity (m/s),
            rows 3..5 to its angular velocity (rad/s), both in world coordinates.
        """
        q = _as_q(q)
        F = self._frames(q[None])[0]
        return self._jacobian_from(F, (F[8] @ T_FLANGE_TCP)[:3, 3])

    # -- inverse kinematics ---------------------------------------------------------------

    def ik(self, T_world_tcp, q_seed=None, *, seed: int = 0, restarts: int = 16,
           tol_position: float = 1e-4, tol_rotation: float = 1e-3) -> np.ndarray | None:
        """Joint angles that put the TCP at a world pose, or None.

        Damped least squares (Levenberg-Marquardt) on the 6-D pose error, with the joints
        clamped inside their limits, joints held at a limit dropped from a step that would push
        them further, and a null-space pull towards ``q_seed``. The first attempt starts at
        ``q_seed``; the first half of the restarts start at ``q_seed`` plus Gaussian noise of
        growing spread (0.3 rad, 0.6 rad, ...; clipped to the limits), the rest anywhere in the
        joint box, all drawn from ``np.random.default_rng(seed)``, so solutions near
        ``q_seed`` are found first. The first solution found is returned; the same inputs
        give the same result.

        Parameters
        ----------
        T_world_tcp : (4, 4) array_like
            Target TCP pose in the world.
        q_seed : (7,) array_like, optional
            Preferred configuration, radians (default :data:`HOME`); clipped into the limits.
        seed : int
            Seed of the restarts.
        restarts : int
            Random restarts after the attempt from ``q_seed``.
        tol_position, tol_rotation : float
            Accepted TCP position error (m) and rotation error (rad).

        Returns
        -------
        (7,) float64 or None
            Joint angles strictly inside the limits (by 1e-3 rad), or None when no restart
            converged (or the target is farther than the arm can reach).
        """
        T = _as_pose(T_world_tcp, "T_world_tcp")
        q_ref = HOME.copy() if q_seed is None else _as_q(q_seed, "q_seed")
        seed = _integer(seed, "seed", 0)
        restarts = _integer(restarts, "restarts", 0)
        tol_p = _positive(tol_position, "tol_position")
        tol_r = _positive(tol_rotation, "tol_rotation")
        lo, hi = JOINT_LOWER + _IK_LIMIT_MARGIN, JOINT_UPPER - _IK_LIMIT_MARGIN
        q_ref = np.clip(q_ref, lo, hi)
        # Work in the base frame: the base transform then drops out of every iteration.
        target = _inv(self.base) @ T
        if np.linalg.norm(target[:3, 3] - [0.0, 0.0, _DH_D[0]]) > _MAX_SHOULDER_TO_TCP + 1e-6:
            return None
        rng = np.random.default_rng(seed)
        start = q_ref
        for k in range(restarts + 1):
            # Restarts near q_seed first, then anywhere in the joint box.
            if 0 < k <= restarts // 2:
                start = np.clip(q_ref + rng.normal(0.0, 0.3 * k, 7), lo, hi)
            elif k > 0:
                start = rng.uniform(lo, hi)
            q = _solve_ik(target, start, q_ref, lo, hi, tol_p, tol_r)
            if q is not None:
                return q
        return None

    def ik_camera(self, T_world_camera, q_seed=None, **kw) -> np.ndarray | None:
        """:meth:`ik` for a world pose of the wrist camera's optical frame (same keywords)."""
        T = _as_pose(T_world_camera, "T_world_camera")
        return self.ik(T @ _inv(np.asarray(T_TCP_CAMERA)), q_seed, **kw)

    # -- collision geometry ---------------------------------------------------------------

    def _spheres_from(self, F: np.ndarray) -> np.ndarray:
        """(N, n, 4) world spheres from a (N, 10, 4, 4) frame stack."""
        centres = np.einsum("nkij,kj->nki", F[:, _SPHERE_FRAME, :3, :], _SPHERE_LOCAL)
        radii = np.broadcast_to(_SPHERE_RADIUS, centres.shape[:2])[..., None]
        return np.concatenate([centres, radii], axis=-1)

    def spheres(self, q) -> np.ndarray:
        """Conservative sphere model of the arm, the hand (with its camera) and the fingers.

        The finger spheres cover the fingers at every opening, so they also fill the gap
        between them: a grasped handle touches them (see ``ignore_links_for_obstacles`` of
        :meth:`CollisionScene.is_valid`), while the hand's body stays more than 2 cm from the
        TCP.

        Parameters
        ----------
        q : (7,) array_like
            Joint angles, radians.

        Returns
        -------
        (n, 4) float64
            World centre x, y, z and radius of each sphere, metres; row i belongs to link
            ``Panda.link_of_sphere[i]``.
        """
        q = _as_q(q)
        return self._spheres_from(self._frames(q[None]))[0]

    @staticmethod
    def _self_colliding(S: np.ndarray) -> np.ndarray:
        """(N, P) bool: which allowed sphere pairs overlap, for (N, n, 4) spheres."""
        # Squared distances from the Gram matrix: one batched product instead of P differences.
        C = S[..., :3]
        G = C @ C.transpose(0, 2, 1)
        sq = np.einsum("nai,nai->na", C, C)
        return sq[:, _SELF_I] + sq[:, _SELF_J] - 2.0 * G[:, _SELF_I, _SELF_J] < _SELF_RSUM ** 2

    def self_collision(self, q) -> bool:
        """Whether two links at least two apart in the chain (not counting the hand against
        link6 and link7, which it is mounted on) overlap, in the sphere model.

        Parameters
        ----------
        q : (7,) array_like
            Joint angles, radians.
        """
        q = _as_q(q)
        return bool(self._self_colliding(self._spheres_from(self._frames(q[None]))).any())


def _solve_ik(target, start, q_ref, lo, hi, tol_p, tol_r, max_iter: int = 100):
    """One Levenberg-Marquardt descent in the base frame; the solution or None."""
    R_t, p_t = target[:3, :3], target[:3, 3]
    q = start.copy()
    best, stalled = math.inf, 0
    eye6 = np.eye(6)
    F = np.empty((8, 4, 4))
    F[0] = np.eye(4)
    tcp = _T_FLANGE @ T_FLANGE_TCP
    for _ in range(max_iter):
        L = _dh_local(q)
        for i in range(7):
            np.matmul(F[i], L[i], out=F[i + 1])
        T = F[7] @ tcp
        e = np.concatenate([p_t - T[:3, 3], _log_so3(R_t @ T[:3, :3].T)])
        err_p, err_r = math.sqrt(e[:3] @ e[:3]), math.sqrt(e[3:] @ e[3:])
        if err_p < tol_p and err_r < tol_r:
            return q
        # Descents that stop improving are caught at a joint limit or a local minimum.
        err = err_p + 0.1 * err_r
        if err < 0.99 * best:
            best, stalled = err, 0
        else:
            stalled += 1
            if stalled >= 6:
                return None
        z, r = F[1:8, :3, 2], T[:3, 3] - F[1:8, :3, 3]
        J = np.empty((6, 7))
        J[:3] = (z[:, [1, 2, 0]] * r[:, [2, 0, 1]] - z[:, [2, 0, 1]] * r[:, [1, 2, 0]]).T
        J[3:] = z.T
        # Damping grows with the error (Sugihara's rule), so far from the target steps are
        # short and near it they become Gauss-Newton steps.
        lam = 0.1 * float(e @ e) + 1e-6
        pull = 0.05 * (q_ref - q)
        for _pass in range(2):
            # dq = J+ e + (I - J+ J) pull, with J+ = J^T (J J^T + lam I)^-1
            x = np.linalg.solve(J @ J.T + lam * eye6, np.column_stack([e, J @ pull]))
            dq = J.T @ (x[:, 0] - x[:, 1]) + pull
            pushing = ((q <= lo + 1e-12) & (dq < 0)) | ((q >= hi - 1e-12) & (dq > 0))
            if not pushing.any():
                break
            J[:, pushing] = 0.0
        step = float(np.max(np.abs(dq)))
        if step > 0.5:
            dq *= 0.5 / step
        q = np.clip(q + dq, lo, hi)
    return None


# ------------------------------------------------------------------------------------------
# Collision scene
# ------------------------------------------------------------------------------------------

def _sample_surface(mesh: trimesh.Trimesh, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    tri = mesh.triangles
    area = mesh.area_faces
    face = rng.choice(len(tri), size=n, p=area / area.sum())
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    a, b, c = tri[face, 0], tri[face, 1], tri[face, 2]
    return a + u[:, None] * (b - a) + v[:, None] * (c - a)


def _check_mesh(mesh, name: str) -> trimesh.Trimesh:
    if not isinstance(mesh, trimesh.Trimesh):
        raise InputError(f"{name} must be a trimesh.Trimesh, got {type(mesh).__name__}")
    if len(mesh.faces) == 0 or not np.all(np.isfinite(mesh.vertices)):
        raise InputError(f"{name} must have faces and finite vertices")
    return mesh


@dataclass(eq=False)
class Attachment:
    """An object held in the gripper, which moves with the TCP.

    Attributes
    ----------
    mesh : trimesh.Trimesh
        The object's surface in the TCP frame, metres, or a closed envelope of where it may
        be (of an object seen from one side only, :func:`from_mesh`'s ``envelope_world``).
        Checked exactly against the spheres of links 0..5.
    points : (m, 3) float64, read-only
        Points on its surface in the TCP frame, checked against the table and the obstacles
        (so an obstacle's corner could slip between two points: sample densely enough).
    """

    mesh: trimesh.Trimesh
    points: np.ndarray

    def __post_init__(self) -> None:
        _check_mesh(self.mesh, "Attachment.mesh")
        points = _array(self.points, "Attachment.points")
        if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0 or not np.all(np.isfinite(points)):
            raise InputError(f"Attachment.points must be finite (m, 3) with m >= 1, got shape {points.shape}")
        points.setflags(write=False)
        self.points = points

    @classmethod
    def from_mesh(cls, mesh_world, T_world_tcp, n_points: int = 300, seed: int = 0, *,
                  envelope_world=None) -> Attachment:
        """The object ``mesh_world`` (world frame, as it is when grasped) held by a TCP at
        ``T_world_tcp``.

        ``points`` are ``n_points`` area-uniform surface samples (``np.random.default_rng(seed)``)
        plus the vertices of the object's convex hull, where it first touches a plane such as
        the table. ``envelope_world``, a closed mesh (world frame) around every place the
        object may occupy (:meth:`chairprep.perception.unseen.UnseenSpace.mesh`), replaces the
        surface in the checks against the arm's links: a model reconstructed from one side
        has no surface on the other, and the links would pass through it unseen. The points
        stay on the model's surface, so the table and the put-down see the model.
        """
        _check_mesh(mesh_world, "mesh_world")
        T = _as_pose(T_world_tcp, "T_world_tcp")
        n_points = _integer(n_points, "n_points", 1)
        seed = _integer(seed, "seed", 0)
        mesh = mesh_world.copy()
        mesh.apply_transform(_inv(T))
        points = _sample_surface(mesh, n_points, seed)
        try:
            hull = mesh.convex_hull.vertices
        except Exception:  # qhull refuses flat meshes; their vertices are the extreme points
            hull = mesh.vertices
        if envelope_world is not None:
            _check_mesh(envelope_world, "envelope_world")
            mesh = envelope_world.copy()
            mesh.apply_transform(_inv(T))
        return cls(mesh=mesh, points=np.vstack([points, hull]))


class _MeshQuery:
    """Distances from points to a set of meshes (open3d ray-casting scene), with an AABB
    pre-filter so that points far from every mesh cost nothing, and inside tests for the
    closed meshes.

    The inside test runs on each closed body (connected component) of a closed mesh on its
    own, and a point is inside where its winding number is positive: the bodies containing it,
    counted +1 for an outward-facing body and -1 for an inverted one (a cavity). Open3d's
    ray-parity occupancy on the whole of a mesh of several touching bodies (a chair's seat with
    handle bars against its underside) called points inside that lie outside even the mesh's
    bounding box, and the twin stopped an arm for a collision with nothing (measured: a link-1
    sphere 15 cm from a held chair)."""

    def __init__(self, meshes) -> None:
        import open3d as o3d

        self._o3d = o3d
        self.scene = o3d.t.geometry.RaycastingScene()
        self._bodies: list[tuple[Any, int, np.ndarray, np.ndarray]] = []  # (scene, ±1, lo, hi) per closed body
        boxes = []
        for mesh in meshes:
            self.scene.add_triangles(*self._tensors(mesh))
            if mesh.is_watertight:
                for body in mesh.split(only_watertight=False):
                    scene = o3d.t.geometry.RaycastingScene()
                    scene.add_triangles(*self._tensors(body))
                    sign = 1 if body.volume > 0 else -1
                    self._bodies.append((scene, sign, *np.asarray(body.bounds, dtype=np.float64)))
            boxes.append(mesh.bounds)
        self.boxes = np.array(boxes).reshape(-1, 2, 3)

    def _tensors(self, mesh) -> tuple[Any, Any]:
        core = self._o3d.core
        return (core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
                core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)))

    def hits(self, points: np.ndarray, clearance: np.ndarray) -> np.ndarray:
        """Which points are closer than ``clearance`` to a mesh surface or inside a closed
        mesh; ``points`` (..., 3), ``clearance`` broadcastable to points.shape[:-1]."""
        shape = points.shape[:-1]
        pts = points.reshape(-1, 3)
        clr = np.broadcast_to(clearance, shape).reshape(-1)
        near = np.zeros(len(pts), dtype=bool)
        for lo, hi in self.boxes:
            near |= np.all((pts > lo - clr[:, None]) & (pts < hi + clr[:, None]), axis=1)
        out = np.zeros(len(pts), dtype=bool)
        idx = np.flatnonzero(near)
        if len(idx):
            P = pts[idx]
            hit = self.scene.compute_distance(self._o3d.core.Tensor(P.astype(np.float32))).numpy() < clr[idx]
            winding = np.zeros(len(P), dtype=np.int64)
            for scene, sign, lo, hi in self._bodies:
                # Only points inside this body's box can be inside it.
                cand = np.flatnonzero(~hit & np.all((P > lo) & (P < hi), axis=1))
                if len(cand):
                    tensor = self._o3d.core.Tensor(P[cand].astype(np.float32))
                    winding[cand] += sign * (scene.compute_occupancy(tensor).numpy() > 0.5)
            out[idx] = hit | (winding > 0)
        return out.reshape(shape)

    def closest_geometry(self, point: np.ndarray) -> int:
        tensor = self._o3d.core.Tensor(point.reshape(1, 3).astype(np.float32))
        return int(self.scene.compute_closest_points(tensor)["geometry_ids"].numpy()[0])


def _box_distance(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.linalg.norm(points - np.clip(points, lo, hi), axis=-1)


_VALID, _LIMITS, _SELF, _TABLE, _OBSTACLE, _HELD_TABLE, _HELD_OBSTACLE, _HELD_ARM = range(8)
# Links whose spheres are checked against a held object: not the hand and fingers, which hold
# it, nor links 6 and 7 right behind the hand, against which a held object may rest.
_HELD_VS_LINKS = np.isin(_SPHERE_LINK, [0, 1, 2, 3, 4, 5])


class CollisionScene:
    """The arm's world: its own links, the table, and obstacles.

    Parameters
    ----------
    panda : Panda
        The arm (its base pose places it in the world).
    table_size : (3,) float
        Table extent along world x and y, and its thickness, metres. The top face is z = 0.
    table_center : (2,) float
        World xy of the table's centre, metres.
    obstacles : sequence of trimesh.Trimesh
        Obstacle surfaces in the world frame (e.g. the object on the table). Closed meshes also
        count their inside as occupied.
    margin : float
        Clearance every sphere (and held-object point) must keep from the table and the
        obstacles, metres.
    held_margin : float, optional
        Clearance a held object must keep from the arm's links 0-5, metres; default ``margin``.
        A held object that is a reconstruction needs more than the table: its surface is off
        the true one by up to a few centimetres where the cameras saw it worst.

    Notes
    -----
    Link0 (bolted to the table) is exempt from the table; every other sphere must keep
    ``margin`` from the table box (above the footprint that is ``z - r > margin``).
    Self-collision uses the spheres as they are, without the margin. The scene holds open3d
    ray-casting scenes, so it cannot be pickled: build one per process.
    """

    def __init__(self, panda: Panda, *, table_size=(1.6, 0.8, 0.05), table_center=(0.0, 0.0),
                 obstacles: Iterable[trimesh.Trimesh] = (), margin: float = 0.01,
                 held_margin: float | None = None) -> None:
        if not isinstance(panda, Panda):
            raise InputError(f"panda must be a Panda, got {type(panda).__name__}")
        size = _array(table_size, "table_size")
        if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
            raise InputError(f"table_size must be 3 positive metres (x, y, thickness), got {table_size!r}")
        centre = _array(table_center, "table_center")
        if centre.shape != (2,) or not np.all(np.isfinite(centre)):
            raise InputError(f"table_center must be a finite (x, y), got {table_center!r}")
        self.panda = panda
        self.margin = _positive(margin, "margin", allow_zero=True)
        self.held_margin = self.margin if held_margin is None else _positive(held_margin, "held_margin",
                                                                             allow_zero=True)
        self.table_size = _ro(size)
        self.table_center = _ro(centre)
        self._table_lo = np.array([centre[0] - size[0] / 2, centre[1] - size[1] / 2, -size[2]])
        self._table_hi = np.array([centre[0] + size[0] / 2, centre[1] + size[1] / 2, 0.0])
        self.obstacles = tuple(_check_mesh(m, f"obstacles[{i}]") for i, m in enumerate(obstacles))
        self._obstacles = _MeshQuery(self.obstacles) if self.obstacles else None
        self._held_cache: tuple[Attachment, _MeshQuery] | None = None

    def __repr__(self) -> str:
        return (f"CollisionScene(table {self.table_size.tolist()} at {self.table_center.tolist()}, "
                f"{len(self.obstacles)} obstacles, margin {self.margin})")

    def _held_query(self, attached: Attachment) -> _MeshQuery:
        if self._held_cache is None or self._held_cache[0] is not attached:
            self._held_cache = (attached, _MeshQuery([attached.mesh]))
        return self._held_cache[1]

    def _check(self, Q: np.ndarray, attached, ignore: np.ndarray, explain: bool = False,
               held_floor: float = math.inf):
        """(N,) status codes of configurations Q (N, 7), and with ``explain`` a sentence
        saying why Q[0] is invalid (None when it is valid).

        Held-object points within the margin of the table are tolerated at or above world
        height ``held_floor`` (lifting an object off the table). The checks run cheapest
        first, each only on the configurations still valid.
        """
        code = np.full(len(Q), _VALID)
        why = None
        out = (Q < JOINT_LOWER) | (Q > JOINT_UPPER)
        code[out.any(axis=1)] = _LIMITS
        if explain and out[0].any():
            j = int(np.flatnonzero(out[0])[0])
            why = (f"outside the joint limits (joint {j + 1} = {Q[0, j]:.4f} rad, limits "
                   f"[{JOINT_LOWER[j]}, {JOINT_UPPER[j]}])")
        idx = np.flatnonzero(code == _VALID)
        F = self.panda._frames(Q[idx])
        S = self.panda._spheres_from(F)
        pts = None

        def fail(hit: np.ndarray, value: int, describe) -> None:
            """Mark the configurations with any True in their row of ``hit`` and drop them."""
            nonlocal idx, F, S, pts, why
            rows = hit.any(axis=1)
            if explain and why is None and idx[0] == 0 and rows[0]:
                why = describe(int(np.flatnonzero(hit[0])[0]))
            code[idx[rows]] = value
            idx, F, S = idx[~rows], F[~rows], S[~rows]
            pts = None if pts is None else pts[~rows]

        if len(idx):
            pairs = Panda._self_colliding(S)
            fail(pairs, _SELF, lambda k: f"self-collision ({LINK_NAMES[_SPHERE_LINK[_SELF_I[k]]]} "
                                         f"against {LINK_NAMES[_SPHERE_LINK[_SELF_J[k]]]})")
        if len(idx):
            table = _box_distance(S[..., :3], self._table_lo, self._table_hi) < S[..., 3] + self.margin
            table[:, _SPHERE_LINK == 0] = False
            fail(table, _TABLE, lambda k: f"collision with the table ({LINK_NAMES[_SPHERE_LINK[k]]})")
        if len(idx) and self._obstacles is not None:
            active = ~ignore[_SPHERE_LINK]
            hit = np.zeros(S.shape[:2], dtype=bool)
            hit[:, active] = self._obstacles.hits(S[:, active, :3], S[:, active, 3] + self.margin)
            fail(hit, _OBSTACLE, lambda k: f"collision with obstacle "
                 f"{self._obstacles.closest_geometry(S[0, k, :3])} ({LINK_NAMES[_SPHERE_LINK[k]]})")
        if len(idx) and attached is not None:
            T_tcp = F[:, 8] @ T_FLANGE_TCP
            pts = np.einsum("nij,mj->nmi", T_tcp[:, :3, :3], attached.points) + T_tcp[:, None, :3, 3]
            on_table = ((_box_distance(pts, self._table_lo, self._table_hi) < self.margin)
                        & (pts[..., 2] < held_floor))
            fail(on_table, _HELD_TABLE, lambda k: "the held object collides with the table")
        if len(idx) and attached is not None and self._obstacles is not None:
            hit = self._obstacles.hits(pts, np.asarray(self.margin))
            fail(hit, _HELD_OBSTACLE, lambda k: "the held object collides with obstacle "
                 f"{self._obstacles.closest_geometry(pts[0, k])}")
        if len(idx) and attached is not None:
            T_tcp = F[:, 8] @ T_FLANGE_TCP
            arm = S[:, _HELD_VS_LINKS]
            # Sphere centres into the TCP frame, where the held mesh lives.
            local = np.einsum("nji,nmj->nmi", T_tcp[:, :3, :3], arm[..., :3] - T_tcp[:, None, :3, 3])
            hit = self._held_query(attached).hits(local, arm[..., 3] + self.held_margin)
            fail(hit, _HELD_ARM, lambda k: "the held object collides with "
                 f"{LINK_NAMES[_SPHERE_LINK[_HELD_VS_LINKS][k]]}")
        return code, why

    def _valid(self, Q: np.ndarray, attached, ignore: np.ndarray) -> np.ndarray:
        return self._check(Q, attached, ignore)[0] == _VALID

    def _options(self, attached, ignore_links_for_obstacles):
        if attached is not None and not isinstance(attached, Attachment):
            raise InputError(f"attached must be an Attachment or None, got {type(attached).__name__}")
        return attached, _links(ignore_links_for_obstacles)

    def is_valid(self, q, *, attached: Attachment | None = None, ignore_links_for_obstacles=()) -> bool:
        """Whether configuration q is inside the joint limits and collision-free.

        Parameters
        ----------
        q : (7,) array_like
            Joint angles, radians.
        attached : Attachment, optional
            A held object: checked against the table, the obstacles and links 0..5 (not the
            hand, fingers or wrist, which hold it).
        ignore_links_for_obstacles : iterable of int
            Links (0..7, 8 hand, 9 fingers) allowed to touch the obstacles, e.g. ``(9,)`` for
            the fingers closing on a handle. They still may not touch the table or the arm.
        """
        q = _as_q(q)
        attached, ignore = self._options(attached, ignore_links_for_obstacles)
        return bool(self._valid(q[None], attached, ignore)[0])

    def invalid_reason(self, q, *, attached: Attachment | None = None,
                       ignore_links_for_obstacles=()) -> str | None:
        """Why q is not valid (the first failed check, as a sentence), or None when it is
        valid; arguments as :meth:`is_valid`."""
        q = _as_q(q)
        attached, ignore = self._options(attached, ignore_links_for_obstacles)
        code, why = self._check(q[None], attached, ignore, explain=True)
        return None if code[0] == _VALID else why

    def _path_valid(self, waypoints: np.ndarray, attached, ignore, step: float) -> bool:
        dense = _densify(waypoints, step)
        # Coarse-to-fine: a collision usually shows up in the every-8th subset already.
        order = np.concatenate([np.arange(0, len(dense), 8), np.delete(np.arange(len(dense)), np.s_[::8])])
        for chunk in np.array_split(order, max(1, len(order) // 256)):
            if not self._valid(dense[chunk], attached, ignore).all():
                return False
        return True


# ------------------------------------------------------------------------------------------
# Paths and planning
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class JointPath:
    """A joint-space path through waypoints, moved along straight segments.

    Attributes
    ----------
    waypoints : (n, 7) float64, read-only
        Configurations, radians; the first is the start and the last the goal, exactly.
    planning_time : float
        Wall time spent planning, seconds.
    planner : str
        What produced it: an OMPL planner's name, ``"straight"`` (the direct segment was free)
        or ``"cartesian"``.
    """

    waypoints: np.ndarray
    planning_time: float = 0.0
    planner: str = ""

    def __post_init__(self) -> None:
        w = _as_qs(self.waypoints, "waypoints").copy()
        w.setflags(write=False)
        object.__setattr__(self, "waypoints", w)
        object.__setattr__(self, "planning_time", _positive(self.planning_time, "planning_time", allow_zero=True))
        if not isinstance(self.planner, str):
            raise InputError(f"planner must be a string, got {self.planner!r}")

    def length(self) -> float:
        """Sum of the joint-space (Euclidean) lengths of the segments, radians."""
        return float(np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1).sum())

    def interpolate(self, max_step: float = 0.02) -> np.ndarray:
        """(m, 7) configurations along the path, including every waypoint, with no joint
        moving more than ``max_step`` radians between consecutive rows."""
        return _densify(self.waypoints, _positive(max_step, "max_step"))


def _path_waypoints(path_or_waypoints) -> np.ndarray:
    if isinstance(path_or_waypoints, JointPath):
        return np.array(path_or_waypoints.waypoints)
    return _as_qs(path_or_waypoints, "waypoints")


def _check_scene(scene) -> CollisionScene:
    if not isinstance(scene, CollisionScene):
        raise InputError(f"scene must be a CollisionScene, got {type(scene).__name__}")
    return scene


def path_is_valid(scene: CollisionScene, path_or_waypoints, *, attached: Attachment | None = None,
                  max_step: float = 0.01, ignore_links_for_obstacles=()) -> bool:
    """Whether every configuration along the path is valid, checked no more than ``max_step``
    radians apart (largest joint change).

    Parameters
    ----------
    scene : CollisionScene
    path_or_waypoints : JointPath or (n, 7) array_like
        Waypoints in radians, joined by straight joint-space segments.
    attached, ignore_links_for_obstacles
        As :meth:`CollisionScene.is_valid`.
    max_step : float
        Check resolution, radians.
    """
    scene = _check_scene(scene)
    waypoints = _path_waypoints(path_or_waypoints)
    attached, ignore = scene._options(attached, ignore_links_for_obstacles)
    return scene._path_valid(waypoints, attached, ignore, _positive(max_step, "max_step"))


# OMPL's geometric planners that work here (FMT and BFMT ignore the time limit).
_PLANNERS = ("RRTConnect", "RRT", "RRTstar", "InformedRRTstar", "PRM", "PRMstar", "KPIECE1",
             "BKPIECE1", "LBKPIECE1", "BITstar", "AORRTC")


def plan(scene: CollisionScene, q_start, q_goal, *, attached: Attachment | None = None,
         ignore_links_for_obstacles=(), planner: str = "RRTConnect", time_limit: float = 2.0,
         seed: int = 0, simplify: bool = True) -> JointPath:
    """A collision-free joint-space path from ``q_start`` to ``q_goal``.

    When the straight segment is free it is returned (``planner="straight"``). Otherwise OMPL
    plans in the 7-D joint box, checking states with ``scene`` and motions every 0.01 rad (any
    joint), simplifies the path (shortcuts and B-spline smoothing, run to convergence), and the
    result is re-checked every 0.004 rad; a path that fails the re-check is planned again
    while time remains.

    Determinism: OMPL's random generators draw their seeds from one process-wide generator,
    which is re-seeded from ``seed`` at every call (OMPL logs an error about re-seeding after
    sampling has started, which is silenced: re-seeding works). So the same inputs and seed
    give the same path, in the same or another process, as long as plans run one at a time.
    Not so for planners whose result depends on time: optimising ones (``RRTstar``,
    ``BITstar``, ...) improve until ``time_limit``, and ``PRM`` grows its roadmap in a
    thread.

    Parameters
    ----------
    scene : CollisionScene
    q_start, q_goal : (7,) array_like
        Joint angles, radians.
    attached, ignore_links_for_obstacles
        As :meth:`CollisionScene.is_valid`, along the whole path.
    planner : str
        An OMPL geometric planner: ``RRTConnect`` (default), ``RRT``, ``RRTstar``,
        ``InformedRRTstar``, ``PRM``, ``PRMstar``, ``KPIECE1``, ``BKPIECE1``, ``LBKPIECE1``,
        ``BITstar`` or ``AORRTC``.
    time_limit : float
        Seconds for OMPL (the endpoint and straight-segment checks and the simplification
        come on top). A path found but rejected by the fine re-check is searched for again
        (next seed) up to twice past the limit, each search with the whole limit, so that a
        slower machine does not get fewer tries.
    seed : int
        Seed of OMPL's sampling.
    simplify : bool
        Shortcut and smooth the raw path.

    Returns
    -------
    JointPath

    Raises
    ------
    PlanningError
        The start or goal is invalid (the message says which and why), or no path was found
        within ``time_limit``.
    """
    t0 = time.perf_counter()
    scene = _check_scene(scene)
    q_start, q_goal = _as_q(q_start, "q_start"), _as_q(q_goal, "q_goal")
    attached, ignore = scene._options(attached, ignore_links_for_obstacles)
    if planner not in _PLANNERS:
        raise InputError(f"planner must be one of {', '.join(_PLANNERS)}, got {planner!r}")
    time_limit = _positive(time_limit, "time_limit")
    seed = _integer(seed, "seed", 0)
    for name, q in (("start", q_start), ("goal", q_goal)):
        code, why = scene._check(q[None], attached, ignore, explain=True)
        if code[0] != _VALID:
            raise PlanningError(f"the {name} configuration is invalid: {why}")
    if scene._path_valid(np.stack([q_start, q_goal]), attached, ignore, _MOTION_STEP):
        return JointPath(np.stack([q_start, q_goal]), time.perf_counter() - t0, "straight")

    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    level = ou.getLogLevel()
    t_ompl = time.perf_counter()
    rejected = 0
    try:
        for attempt in itertools.count():
            remaining = time_limit - (time.perf_counter() - t_ompl)
            if attempt > 0 and remaining <= 0:
                # A planner that found a path the fine re-check rejected gets its retries
                # whatever the clock says, each with the whole time limit: on a slower machine
                # the first search and its smoothing can use up the limit, and the plan (seeded,
                # smoothed to convergence) must not depend on the machine's speed.
                if rejected == 0 or rejected > _RETRIES_AFTER_REJECTION:
                    break
                remaining = time_limit
            ou.setLogLevel(ou.LOG_NONE)
            # Re-seeding is allowed but logged as an error once sampling has started.
            ou.RNG.setSeed(((seed * 1_000_003 + attempt) % 2_147_483_646) + 1)
            ou.setLogLevel(ou.LOG_WARN)
            waypoints = _ompl_solve(ob, og, scene, q_start, q_goal, attached, ignore, planner,
                                    max(remaining, 1e-3), simplify)
            if waypoints is None:
                break
            waypoints[0], waypoints[-1] = q_start, q_goal
            if scene._path_valid(waypoints, attached, ignore, _VERIFY_STEP):
                return JointPath(waypoints, time.perf_counter() - t0, planner)
            rejected += 1
    finally:
        ou.setLogLevel(level)
    note = f" ({rejected} path(s) found failed the fine re-check)" if rejected else ""
    raise PlanningError(f"no collision-free path from start to goal found by {planner} in "
                        f"{time_limit:g} s{note}")


class _Validator:
    """State and motion checks of one planning problem, on numpy arrays."""

    def __init__(self, scene, attached, ignore) -> None:
        self.scene, self.attached, self.ignore = scene, attached, ignore

    def state(self, s) -> bool:
        q = np.array([s[i] for i in range(7)])
        return bool(self.scene._valid(q[None], self.attached, self.ignore)[0])

    def motion(self, a, b) -> bool:
        qa = np.array([a[i] for i in range(7)])
        qb = np.array([b[i] for i in range(7)])
        return self.scene._path_valid(np.stack([qa, qb]), self.attached, self.ignore, _MOTION_STEP)


_MV_CLASS = None


def _motion_validator_class(ob):
    """An OMPL motion validator checking a whole segment in one batched numpy call, much
    faster than OMPL's one Python call per interpolated state."""
    global _MV_CLASS
    if _MV_CLASS is None:
        class MotionValidator(ob.MotionValidator):
            def __init__(self, si, check):
                super().__init__(si)
                self.check = check

            def checkMotion(self, a, b, *_):
                return self.check.motion(a, b)

        _MV_CLASS = MotionValidator
    return _MV_CLASS


# Searches after a found path failed the fine re-check, allowed beyond the time limit.
_RETRIES_AFTER_REJECTION = 2


def _ompl_solve(ob, og, scene, q_start, q_goal, attached, ignore, planner, time_limit, simplify):
    """One OMPL run; (n, 7) waypoints or None."""
    space = ob.RealVectorStateSpace(7)
    bounds = ob.RealVectorBounds(7)
    for i in range(7):
        bounds.setLow(i, float(JOINT_LOWER[i]))
        bounds.setHigh(i, float(JOINT_UPPER[i]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    si = setup.getSpaceInformation()
    check = _Validator(scene, attached, ignore)
    setup.setStateValidityChecker(check.state)

    # Kept referenced until the end: OMPL calls back into it.
    motion_validator = _motion_validator_class(ob)(si, check)
    si.setMotionValidator(motion_validator)
    start, goal = space.allocState(), space.allocState()
    for i in range(7):
        start[i], goal[i] = float(q_start[i]), float(q_goal[i])
    setup.setStartAndGoalStates(start, goal)
    setup.setPlanner(getattr(og, planner)(si))
    setup.solve(time_limit)
    if not setup.haveExactSolutionPath():
        return None
    path = setup.getSolutionPath()
    if simplify:
        og.PathSimplifier(si).simplifyMax(path)
    return np.array([[s[i] for i in range(7)] for s in path.getStates()])


def cartesian_path(panda: Panda, scene: CollisionScene, q_start, T_goal, *, steps: int = 20,
                   attached: Attachment | None = None, ignore_links_for_obstacles=()) -> JointPath:
    """Move the TCP along a straight line (rotation by slerp) from ``fk(q_start)`` to ``T_goal``.

    ``steps`` evenly spaced poses are tracked by IK seeded from the previous configuration;
    every configuration and every joint-space segment between them is checked in ``scene``.
    So that an ``attached`` object resting on the table can be lifted, it may stay within
    the scene's margin of the table as long as none of its points gets lower than at the
    start.

    Parameters
    ----------
    panda : Panda
    scene : CollisionScene
    q_start : (7,) array_like
        Start configuration, radians.
    T_goal : (4, 4) array_like
        Final world TCP pose.
    steps : int
        Poses along the line (the last is ``T_goal``).
    attached, ignore_links_for_obstacles
        As :meth:`CollisionScene.is_valid`.

    Returns
    -------
    JointPath
        ``steps + 1`` waypoints, ``planner="cartesian"``.

    Raises
    ------
    PlanningError
        The start is invalid, a pose has no IK solution near the previous configuration (a
        joint would jump more than 0.3 rad), or the motion collides.
    """
    t0 = time.perf_counter()
    if not isinstance(panda, Panda):
        raise InputError(f"panda must be a Panda, got {type(panda).__name__}")
    scene = _check_scene(scene)
    q = _as_q(q_start, "q_start")
    T_goal = _as_pose(T_goal, "T_goal")
    steps = _integer(steps, "steps", 1)
    attached, ignore = scene._options(attached, ignore_links_for_obstacles)
    T0 = panda.fk(q)
    floor = math.inf
    if attached is not None:
        floor = float(np.min(attached.points @ T0[2, :3] + T0[2, 3])) - 1e-9

    def check(Q, explain=False):
        return scene._check(Q, attached, ignore, explain=explain, held_floor=floor)

    code, why = check(q[None], explain=True)
    if code[0] != _VALID:
        raise PlanningError(f"cartesian path: the start configuration is invalid: {why}")
    w = _log_so3(T0[:3, :3].T @ T_goal[:3, :3])
    waypoints = [q]
    for k in range(1, steps + 1):
        s = k / steps
        T = _pose(T0[:3, :3] @ _exp_so3(s * w), (1 - s) * T0[:3, 3] + s * T_goal[:3, 3])
        q_next = panda.ik(T, q, restarts=0)
        where = f"step {k}/{steps} ({100 * s:.0f}% along)"
        if q_next is None:
            raise PlanningError(f"cartesian path: no IK solution near the previous configuration at {where}")
        jump = float(np.max(np.abs(q_next - q)))
        if jump > _MAX_JOINT_JUMP:
            raise PlanningError(f"cartesian path: joints would jump {jump:.2f} rad at {where}")
        segment = _segment(q, q_next, _MOTION_STEP)
        code, _ = check(segment)
        if np.any(code != _VALID):
            _, why = check(segment[np.flatnonzero(code != _VALID)[:1]], explain=True)
            raise PlanningError(f"cartesian path: the motion is blocked at {where}: {why}")
        waypoints.append(q_next)
        q = q_next
    return JointPath(np.array(waypoints), time.perf_counter() - t0, "cartesian")
