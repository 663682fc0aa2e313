"""The NAO humanoid: kinematics, SE(2) walking planning and the whole-body seating check.

In the simulated twin a NAO H25 (V5/V6, 0.574 m tall) stands on the table top (the plane z = 0),
holds a teddy bear in front of it with both hands, walks to a stance in front of the chair and puts
the bear on the seat, at the sitting position the imagination produced, facing the sitting
direction. This module answers the robot's side of that question:

- **kinematics** from the published dimensions (:data:`DIMENSIONS`, :data:`JOINT_LIMITS`):
  :class:`Nao` gives the arm forward kinematics, an analytic position IK of the 5-DOF arm that also
  turns the palm as requested as far as the arm allows, the torso pose for a symmetric sagittal leg
  posture with both feet flat, the centre of mass and a capsule collision model;
- **walking**: :func:`plan_walk` plans an SE(2) path for the disc :data:`FOOTPRINT_RADIUS` among
  convex obstacle polygons on the table (OMPL RRTConnect + path simplification; the straight line
  when it is free); :func:`plan_approach` walks to a pre-stance where the disc clears the chair and
  appends the short straight final step to the stance, along which only the feet must keep off
  the chair's footprint (:func:`feet_clearance`);
- **seating**: :func:`plan_seating` finds a stance in front of the chair (the feet 1 cm off its
  footprint) and a whole-body posture that puts the bear on the seat, and checks the placing
  motion from the carry posture.

Conventions: metres, radians, world z up, the table is z = 0. Poses are (4, 4) float64
transforms ``T_world_x``; SE(2) poses are ``(x, y, yaw)``, yaw about world z, 0 = facing +x. The
*base* of NAO is the point on the ground between its ankles; its x axis is the way NAO faces. The
*torso* frame is Aldebaran's: origin 85 mm above the hip joints, x forward, y to NAO's left.
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError, cKDTree

from ..errors import InputError, PlanningError

__all__ = [
    "DIMENSIONS",
    "ARM_JOINTS",
    "LEG_JOINTS",
    "WHOLE_BODY_JOINTS",
    "JOINT_LIMITS",
    "HEIGHT",
    "FOOTPRINT_RADIUS",
    "Capsule",
    "Nao",
    "WalkPath",
    "plan_walk",
    "path_is_valid",
    "plan_approach",
    "footprint_polygon",
    "feet_clearance",
    "FEET_MARGIN",
    "FINAL_STEP_MAX",
    "SeatingPlan",
    "plan_seating",
    "REASON_NOT_ABOVE_SEAT",
    "REASON_NO_CLEAR_STANCE",
    "REASON_CANNOT_REACH",
    "REASON_BALANCE",
    "REASON_BODY_COLLISION",
    "REASON_CARRY",
    "REASON_MOTION_REACH",
    "REASON_BEAR_COLLISION",
]

# ------------------------------------------------------------------------------------------------
# Published dimensions and limits (Aldebaran / SoftBank NAO H25 V5/V6 documentation, "Links" and
# "Joints" pages). The documentation gives millimetres and degrees; here metres and radians.

DIMENSIONS: dict[str, float] = {
    "NeckOffsetZ": 0.1265,
    "ShoulderOffsetY": 0.098,
    "ShoulderOffsetZ": 0.100,
    "ElbowOffsetY": 0.015,
    "UpperArmLength": 0.105,
    "LowerArmLength": 0.05595,
    "HandOffsetX": 0.05775,
    "HandOffsetZ": 0.01231,
    "HipOffsetZ": 0.085,
    "HipOffsetY": 0.050,
    "ThighLength": 0.100,
    "TibiaLength": 0.1029,
    "FootHeight": 0.04519,
}
"""NAO H25 V5/V6 link dimensions, metres. ``HandOffsetZ`` is listed for completeness but the hand
point of this module (:meth:`Nao.arm_fk`) lies on the forearm axis, HandOffsetX beyond the wrist:
it is where the palm closes on the bear, and keeping it on the wrist-yaw axis makes the position
IK independent of the wrist."""

ARM_JOINTS: dict[str, tuple[str, ...]] = {
    "L": ("LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll", "LWristYaw"),
    "R": ("RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll", "RWristYaw"),
}
"""The five arm joints of each side, in chain order (``q5`` of :meth:`Nao.arm_fk`)."""

LEG_JOINTS: tuple[str, ...] = ("HipPitch", "KneePitch", "AnklePitch")
"""The joints of the symmetric sagittal leg posture ``q_legs``: both legs take the same angles
(LHipPitch = RHipPitch, ...); hip yaw-pitch and the roll joints stay at 0."""

WHOLE_BODY_JOINTS: tuple[str, ...] = LEG_JOINTS + ARM_JOINTS["L"] + ARM_JOINTS["R"]
"""Column names of a whole-body configuration (:attr:`SeatingPlan.trajectory`)."""

JOINT_LIMITS: dict[str, tuple[float, float]] = {
    "LShoulderPitch": (-2.0857, 2.0857),   # -119.5 .. 119.5 deg
    "LShoulderRoll": (-0.3142, 1.3265),    # -18 .. 76
    "LElbowYaw": (-2.0857, 2.0857),        # -119.5 .. 119.5
    "LElbowRoll": (-1.5446, -0.0349),      # -88.5 .. -2
    "LWristYaw": (-1.8238, 1.8238),        # -104.5 .. 104.5
    "RShoulderPitch": (-2.0857, 2.0857),
    "RShoulderRoll": (-1.3265, 0.3142),    # -76 .. 18
    "RElbowYaw": (-2.0857, 2.0857),
    "RElbowRoll": (0.0349, 1.5446),        # 2 .. 88.5
    "RWristYaw": (-1.8238, 1.8238),
    # The symmetric leg joints take the intersection of the L and R ranges: L/RHipPitch
    # -88.00 .. 27.73 deg, LKneePitch -5.29 .. 121.04 (R -5.90 .. 121.47), LAnklePitch
    # -68.15 .. 52.86 (R -67.97 .. 53.40).
    "HipPitch": (-1.535889, 0.484090),
    "KneePitch": (-0.092346, 2.112528),
    "AnklePitch": (-1.186448, 0.922747),
}
"""Joint limits, radians, name -> (lower, upper)."""

HEIGHT = 0.574
"""NAO's standing height, metres (documentation: 574 mm)."""

# The sole of each foot in the frame of its ankle projected on the ground (x forward), metres:
# about 16 cm long and 9 cm wide, the ankle about a third of the way from the heel (the
# documented force sensors sit at x = +70 / -30 mm, y = +30 / -20 mm of the left foot).
_FOOT_X = (-0.055, 0.100)
_FOOT_Y_INNER, _FOOT_Y_OUTER = 0.038, 0.050

FOOTPRINT_RADIUS = 0.16
"""Radius of the disc NAO occupies on the table while walking with the bear, metres, about its base
point. The farthest sole corner is 0.141 m from the base point (soles 0.155 m long, 0.088 m wide,
ankles 0.10 m apart); the hands of the carry posture (:func:`plan_seating`: 0.15 m ahead of the
torso, beside a bear up to 0.09 m wide) lie within 0.16 m. A wider or deeper bear sticks out of the
disc at the front: pass a larger ``robot_radius`` to :func:`plan_walk` near obstacles then.

The disc is for travelling: NAO's toes are only 0.10 m ahead of its base point, so the stance at a
chair is reached by a final step along which only the feet count (:func:`plan_approach`)."""

FEET_MARGIN = 0.01
"""How far NAO's soles stay from the chair's footprint at the stance and during the final step,
metres (:func:`plan_seating`, :func:`plan_approach`)."""

FINAL_STEP_MAX = 0.30
"""The longest final step, metres: the pre-stance, where the walking disc clears the chair, is at
most this far behind the stance (:func:`plan_approach`)."""

_FINAL_STEP_RES = 0.005      # the final step is searched and checked at 5 mm

# Masses of the NAO H25 V5 segments (documentation "Masses" page, rounded), kg, for the static
# balance check. Each is placed at the middle of its link, which is within ~1 cm of the documented
# centres of mass and enough for a support-polygon test with a 1 cm margin.
_MASS = {
    "torso": 1.0496, "head": 0.6831, "shoulder": 0.0930, "upper_arm": 0.1578, "forearm": 0.1424,
    "hand": 0.1853, "hip": 0.2017, "thigh": 0.3898, "tibia": 0.2916, "foot": 0.2959,
}

_SY = {"L": 1.0, "R": -1.0}


# ------------------------------------------------------------------------------------------------
# Validation helpers


def _finite_array(x: Any, shape: tuple, name: str) -> np.ndarray:
    try:
        a = np.array(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InputError(f"{name} must be an array of numbers of shape {shape}") from e
    if a.shape != shape:
        raise InputError(f"{name} must have shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise InputError(f"{name} contains NaN or inf")
    return a


def _finite_float(x: Any, name: str) -> float:
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise InputError(f"{name} must be a real number, got {x!r}")
    v = float(x)
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {v}")
    return v


def _positive_float(x: Any, name: str) -> float:
    v = _finite_float(x, name)
    if v <= 0:
        raise InputError(f"{name} must be > 0, got {v}")
    return v


def _nonnegative_float(x: Any, name: str) -> float:
    v = _finite_float(x, name)
    if v < 0:
        raise InputError(f"{name} must be >= 0, got {v}")
    return v


def _side(side: Any) -> str:
    if side not in ("L", "R"):
        raise InputError(f"side must be 'L' or 'R', got {side!r}")
    return side


def _transform(T: Any, name: str) -> np.ndarray:
    T = _finite_array(T, (4, 4), name)
    R = T[:3, :3]
    if np.abs(R @ R.T - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0 or np.abs(T[3] - [0, 0, 0, 1]).max() > 1e-9:
        raise InputError(f"{name} is not a rigid transform")
    return T


def _se2(x: Any, name: str) -> np.ndarray:
    return _finite_array(x, (3,), name)


def _seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def _wrap(a):
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


def _limits_of(names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    lim = np.array([JOINT_LIMITS[n] for n in names])
    return lim[:, 0], lim[:, 1]


# ------------------------------------------------------------------------------------------------
# Rotations, vectorised over leading axes


def _rot(a, i: int, j: int) -> np.ndarray:
    """Rotation matrices (..., 3, 3) by the angles ``a`` in the (i, j) plane (filled in place:
    numpy's stacking costs more than the trigonometry for the small arrays used here)."""
    a = np.asarray(a, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    k = 3 - i - j
    R[..., k, k] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def _rx(a):
    return _rot(a, 1, 2)


def _ry(a):
    return _rot(a, 2, 0)


def _rz(a):
    return _rot(a, 0, 1)


def _se2_matrix(base: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = _rz(base[2])
    T[:2, 3] = base[:2]
    return T


# ------------------------------------------------------------------------------------------------
# Kinematics


@dataclass(frozen=True)
class Capsule:
    """A body part as a capsule: the points within ``radius`` of the segment ``p0``-``p1``.

    Attributes
    ----------
    name : str
        e.g. ``"torso_L"``, ``"head"`` (a sphere: ``p0 == p1``), ``"upper_arm_L"``,
        ``"forearm_R"``, ``"hand_L"``, ``"thigh_R"``, ``"tibia_L"``, ``"foot_R"``.
    p0, p1 : (3,) float64
        Segment ends, world frame, metres.
    radius : float
        Metres.
    """

    name: str
    p0: np.ndarray
    p1: np.ndarray
    radius: float


# Capsule radii, metres, from NAO's outer shell (torso 0.10 deep and ~0.16 wide, head 0.12 across).
_R_TORSO, _R_HEAD, _R_UPPER, _R_FORE, _R_HAND, _R_THIGH, _R_TIBIA, _R_FOOT = (
    0.05, 0.06, 0.03, 0.025, 0.025, 0.035, 0.035, 0.025)


class Nao:
    """Kinematics of NAO H25 from its published dimensions (:data:`DIMENSIONS`).

    The arm chain (left; the right arm mirrors y and its roll limits) in the torso frame is
    ``Trans(0, 98, 100 mm) Ry(ShoulderPitch) Rz(ShoulderRoll) Trans(105, 15, 0 mm) Rx(ElbowYaw)
    Rz(ElbowRoll) Trans(55.95 mm, 0, 0) Rx(WristYaw) Trans(57.75 mm, 0, 0)``: with every joint at
    0 the arm points straight forward, the palm facing down (the hand frame's -z). The legs take a
    symmetric sagittal posture ``q_legs = (HipPitch, KneePitch, AnklePitch)`` with both soles flat
    on the ground at the base pose; the hip joints are 50 mm either side of the base point.
    """

    def __init__(self) -> None:
        d = DIMENSIONS
        self.dims = dict(d)
        self.shoulder = np.array([0.0, d["ShoulderOffsetY"], d["ShoulderOffsetZ"]])
        self.upper = np.array([d["UpperArmLength"], d["ElbowOffsetY"], 0.0])
        self.lower = d["LowerArmLength"]
        self.hand_x = d["HandOffsetX"]
        self.thigh = d["ThighLength"]
        self.tibia = d["TibiaLength"]
        self.foot_h = d["FootHeight"]
        self.hip_z = d["HipOffsetZ"]
        self.hip_y = d["HipOffsetY"]
        self.neck_z = d["NeckOffsetZ"]
        # The swivel (elbow yaw) grid of the analytic IK: 2.5 deg apart, limits included.
        lo, hi = JOINT_LIMITS["LElbowYaw"]
        self._ey_grid = np.linspace(lo, hi, 97)
        # The reachable shell of the hand point about the shoulder, for quick pruning.
        er_lo, er_hi = JOINT_LIMITS["LElbowRoll"]
        er = np.linspace(er_lo, er_hi, 200)
        ey = self._ey_grid[:, None]
        u1, e, L2 = self.upper[0], self.upper[1], self.lower + self.hand_x
        r2 = u1 ** 2 + e ** 2 + L2 ** 2 + 2 * u1 * L2 * np.cos(er) + 2 * e * L2 * np.sin(er) * np.cos(ey)
        self.reach_min = float(np.sqrt(r2.min()))
        self.reach_max = float(np.sqrt(r2.max()))

    # -- arms ------------------------------------------------------------------------------------

    def _arm_points(self, side: str, q: np.ndarray):
        """Shoulder, elbow, wrist, hand points and hand rotation in the torso frame, vectorised
        over the leading axes of ``q (..., 5)``."""
        sy = _SY[side]
        S = self.shoulder * [1.0, sy, 1.0]
        R1 = _ry(q[..., 0]) @ _rz(q[..., 1])
        elbow = S + R1 @ (self.upper * [1.0, sy, 1.0])
        R2 = R1 @ _rx(q[..., 2]) @ _rz(q[..., 3])
        wrist = elbow + R2[..., :, 0] * self.lower
        hand = wrist + R2[..., :, 0] * self.hand_x
        R_hand = R2 @ _rx(q[..., 4])
        return np.broadcast_to(S, elbow.shape), elbow, wrist, hand, R_hand

    def arm_fk(self, side: str, q5: Any, T_world_torso: Any = None, *, check_limits: bool = True) -> np.ndarray:
        """Pose of a hand.

        Parameters
        ----------
        side : ``"L"`` or ``"R"``
        q5 : (5,) array_like
            ``ARM_JOINTS[side]`` angles, radians.
        T_world_torso : (4, 4) array_like, optional
            The torso frame in the world; identity (the hand in the torso frame) if omitted.
        check_limits : bool
            Raise :class:`InputError` when an angle is outside :data:`JOINT_LIMITS` (default).

        Returns
        -------
        (4, 4) float64
            ``T_world_hand``: origin at the hand point (HandOffsetX beyond the wrist on the forearm
            axis), x along the forearm, -z the palm normal.
        """
        side = _side(side)
        q = _finite_array(q5, (5,), "q5")
        T = np.eye(4) if T_world_torso is None else _transform(T_world_torso, "T_world_torso")
        if check_limits:
            self._check_limits(ARM_JOINTS[side], q)
        _, _, _, hand, R = self._arm_points(side, q)
        H = np.eye(4)
        H[:3, :3] = R
        H[:3, 3] = hand
        return T @ H

    def _check_limits(self, names: Sequence[str], q: np.ndarray, tol: float = 1e-9) -> None:
        lo, hi = _limits_of(names)
        bad = (q < lo - tol) | (q > hi + tol)
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(f"{names[i]} = {q[i]:.4f} rad is outside its limits [{lo[i]:.4f}, {hi[i]:.4f}]")

    def within_limits(self, names: Sequence[str], q: Any, tol: float = 1e-9) -> bool:
        """Whether the angles ``q`` of the joints ``names`` are within :data:`JOINT_LIMITS`."""
        q = np.asarray(q, dtype=np.float64)
        for n in names:
            if n not in JOINT_LIMITS:
                raise InputError(f"unknown joint {n!r}")
        if q.shape != (len(names),) or not np.isfinite(q).all():
            raise InputError(f"q must be {len(names)} finite numbers")
        lo, hi = _limits_of(names)
        return bool(((q >= lo - tol) & (q <= hi + tol)).all())

    def _swivel_candidates(self, side: str, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The arm's solutions for shoulder-to-hand vectors ``d (n, 3)`` (torso frame, on the
        reachable shell) over the swivel grid: ``q (n, K, 5)`` (wrist yaw 0) and ``ok (n, K)``,
        where the elbow and shoulder angles exist and the first four joints are within their
        limits. K = 4 per grid yaw: two elbow rolls, two shoulder rolls."""
        n = len(d)
        sy = _SY[side]
        u1, e, L2 = self.upper[0], sy * self.upper[1], self.lower + self.hand_x
        ey = self._ey_grid
        # |elbow offset + forearm|^2 = |d|^2 fixes the elbow roll for each elbow yaw (the swivel).
        A = 2 * u1 * L2
        B = 2 * e * L2 * np.cos(ey)                                           # (m,)
        C = np.einsum("ij,ij->i", d, d) - u1 ** 2 - e ** 2 - L2 ** 2          # (n,)
        ratio = C[:, None] / np.hypot(A, B)[None]                             # (n, m)
        ok_e = np.abs(ratio) <= 1.0
        gam = np.arctan2(B, A)
        ac = np.arccos(np.clip(ratio, -1.0, 1.0))
        er = _wrap(np.stack([gam + ac, gam - ac], -1))                        # (n, m, 2)
        eyb = np.broadcast_to(ey[None, :, None], er.shape)
        ser = np.sin(er)
        vx = u1 + L2 * np.cos(er)
        vy = e + L2 * ser * np.cos(eyb)
        vz = L2 * ser * np.sin(eyb)
        # Shoulder roll brings the arm's y to the target's (pitch about y keeps it), then pitch
        # turns the x-z part onto the target.
        s = d[:, 1, None, None] / np.maximum(np.hypot(vx, vy), 1e-12)
        ok_s = np.abs(s) <= 1.0
        asn = np.arcsin(np.clip(s, -1.0, 1.0))
        delta = np.arctan2(vy, vx)
        sr = _wrap(np.stack([asn - delta, np.pi - asn - delta], -1))          # (n, m, 2, 2)
        wx = vx[..., None] * np.cos(sr) - vy[..., None] * np.sin(sr)
        sp = _wrap(np.arctan2(np.broadcast_to(vz[..., None], sr.shape), wx)
                   - np.arctan2(d[:, 2], d[:, 0])[:, None, None, None])
        K = sr[0].size
        q4 = np.stack([sp, sr, np.broadcast_to(eyb[..., None], sr.shape), np.broadcast_to(er[..., None], sr.shape),
                       np.zeros_like(sp)], -1).reshape(n, K, 5)
        ok = np.broadcast_to(ok_e[:, :, None, None] & ok_s[..., None], sr.shape).reshape(n, K)
        lo, hi = _limits_of(ARM_JOINTS[side])
        ok = ok & ((q4[..., :4] >= lo[:4]) & (q4[..., :4] <= hi[:4])).all(axis=2)
        return q4, ok

    def _onto_reach(self, side: str, P: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
        """Shoulder-to-target vectors ``(n, 3)`` of hand targets ``P (n, 3)`` (torso frame), and
        whether each can be solved. A target just outside the reachable shell is moved onto it
        (the solution is accepted later if the hand ends within ``tol`` of the target); one
        further than ``tol`` outside, or at the shoulder itself, cannot be solved."""
        d = P - self.shoulder * [1.0, _SY[side], 1.0]
        r = np.linalg.norm(d, axis=1)
        r_c = np.clip(r, self.reach_min + 1e-9, self.reach_max - 1e-9)
        valid = (r >= 1e-9) & (np.abs(r_c - r) <= tol)
        return d * (r_c / np.maximum(r, 1e-300))[:, None], valid

    def _ik_torso(self, side: str, p: np.ndarray, palm: np.ndarray | None, q_ref: np.ndarray | None,
                  ref_weight: float, tol: float) -> np.ndarray | None:
        d, valid = self._onto_reach(side, p[None], tol)
        if not valid[0]:
            return None
        q4, ok = self._swivel_candidates(side, d)
        q4, ok = q4[0], ok[0]
        lo, hi = _limits_of(ARM_JOINTS[side])
        if not ok.any():
            return None
        q4 = q4[ok]
        R0 = _ry(q4[:, 0]) @ _rz(q4[:, 1]) @ _rx(q4[:, 2]) @ _rz(q4[:, 3])
        if palm is not None:
            # Palm normal -z_hand = sin(wy) R0[:, 1] - cos(wy) R0[:, 2]: best wrist yaw in closed
            # form, then the best of it clipped and the two limits.
            a = R0[:, :, 1] @ palm
            b = -(R0[:, :, 2] @ palm)
            wy_opt = np.arctan2(a, b)
            cand = np.stack([np.clip(wy_opt, lo[4], hi[4]), np.full_like(a, lo[4]), np.full_like(a, hi[4])], -1)
            f = a[:, None] * np.sin(cand) + b[:, None] * np.cos(cand)
            k = np.argmax(f, axis=1)
            q4[:, 4] = cand[np.arange(len(cand)), k]
            cost = np.arccos(np.clip(f[np.arange(len(f)), k], -1.0, 1.0))
        else:
            q4[:, 4] = 0.0 if q_ref is None else np.clip(q_ref[4], lo[4], hi[4])
            cost = np.zeros(len(q4))
        if q_ref is not None:
            cost = cost + ref_weight * np.linalg.norm(q4 - q_ref, axis=1)
        for i in np.argsort(cost, kind="stable")[:4]:
            hand = self._arm_points(side, q4[i])[3]
            if np.linalg.norm(hand - p) <= tol:
                return q4[i].copy()
        return None

    def _ik_batch(self, side: str, P: np.ndarray, palm: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_ik_torso` without ``q_ref`` for many targets at once: hand points ``P (n, 3)``
        and palm normals ``palm (n, 3)`` in the torso frame. Returns ``(q (n, 5), ok (n,))``;
        the same solutions as the one-target version (same swivel grid, same ranking), so that
        screening many stance-posture candidates at once does not change which one is chosen."""
        n = len(P)
        q_out = np.zeros((n, 5))
        ok_out = np.zeros(n, dtype=bool)
        if n == 0:
            return q_out, ok_out
        d, valid = self._onto_reach(side, P, tol)
        q4, ok = self._swivel_candidates(side, d)
        ok &= valid[:, None]
        K = q4.shape[1]
        lo, hi = _limits_of(ARM_JOINTS[side])
        ri, ci = np.nonzero(ok)
        if len(ri) == 0:
            return q_out, ok_out
        qs = q4[ri, ci]
        # Columns y and z of Ry(q0) Rz(q1) Rx(q2) Rz(q3), written out: the stacked matrix
        # products would cost more than the rest of the solve.
        ca, sa, cb, sb, cc, sc, cd, sd = (f(qs[:, i]) for i in range(4) for f in (np.cos, np.sin))
        col = []
        for wx_, wy_, wz_ in ((-sd, cd * cc, cd * sc), (0.0 * cc, -sc, cc)):
            ux, uy = cb * wx_ - sb * wy_, sb * wx_ + cb * wy_
            col.append(np.stack([ca * ux + sa * wz_, uy, -sa * ux + ca * wz_], -1))
        pl = palm[ri]
        a = np.einsum("ij,ij->i", col[0], pl)
        b = -np.einsum("ij,ij->i", col[1], pl)
        cand = np.stack([np.clip(np.arctan2(a, b), lo[4], hi[4]), np.full_like(a, lo[4]), np.full_like(a, hi[4])], -1)
        f = a[:, None] * np.sin(cand) + b[:, None] * np.cos(cand)
        k = np.argmax(f, axis=1)
        rows = np.arange(len(k))
        qs[:, 4] = cand[rows, k]
        cost = np.full((n, K), np.inf)
        cost[ri, ci] = np.arccos(np.clip(f[rows, k], -1.0, 1.0))
        q4[ri, ci] = qs
        # The four best by palm cost (ties by grid order, as the stable sort of _ik_torso), the
        # first whose hand lands within tol.
        top = np.argsort(cost, axis=1, kind="stable")[:, :4]
        qt = np.take_along_axis(q4, top[..., None], axis=1)                   # (n, 4, 5)
        hand = self._arm_points(side, qt)[3]
        good = np.isfinite(np.take_along_axis(cost, top, axis=1)) & (np.linalg.norm(hand - P[:, None], axis=2) <= tol)
        first = np.argmax(good, axis=1)
        ok_out = good.any(axis=1)
        q_out = qt[np.arange(n), first]
        return q_out, ok_out

    def arm_ik(self, side: str, target: Any, T_world_torso: Any = None, *, palm_normal: Any = None,
               q_ref: Any = None, tol: float = 0.01) -> np.ndarray | None:
        """Joint angles that put a hand point at ``target``, within the joint limits.

        The hand position fixes four of the five joints up to the swivel of the elbow about the
        shoulder-hand line (sampled every 2.5 deg of ElbowYaw); of those solutions the one whose
        palm normal is closest to ``palm_normal`` is returned, the wrist yaw solved in closed form.

        Parameters
        ----------
        side : ``"L"`` or ``"R"``
        target : (3,) array_like
            Hand point, world frame (torso frame if ``T_world_torso`` is omitted), metres.
        T_world_torso : (4, 4) array_like, optional
        palm_normal : (3,) array_like, optional
            Wanted palm direction (the hand frame's -z), same frame as ``target``; e.g. toward
            the other hand to hold an object by its sides. Any orientation if omitted.
        q_ref : (5,) array_like, optional
            Prefer solutions near these angles (continuity along a motion).
        tol : float
            Accept a hand point this far from an out-of-reach target, metres (default 1 cm).

        Returns
        -------
        (5,) float64 or None
            ``ARM_JOINTS[side]`` angles, radians; ``None`` when the target is out of reach.
        """
        side = _side(side)
        p = _finite_array(target, (3,), "target")
        T = np.eye(4) if T_world_torso is None else _transform(T_world_torso, "T_world_torso")
        tol = _positive_float(tol, "tol")
        p_t = T[:3, :3].T @ (p - T[:3, 3])
        palm = None
        if palm_normal is not None:
            n = _finite_array(palm_normal, (3,), "palm_normal")
            if np.linalg.norm(n) < 1e-9:
                raise InputError("palm_normal must not be zero")
            palm = T[:3, :3].T @ (n / np.linalg.norm(n))
        ref = None if q_ref is None else _finite_array(q_ref, (5,), "q_ref")
        return self._ik_torso(side, p_t, palm, ref, 0.3 if palm is not None else 1.0, tol)

    # -- legs ------------------------------------------------------------------------------------

    def leg_posture(self, crouch: Any, lean: Any, hip_shift: Any = 0.0):
        """Leg angles of a whole-body posture given by its crouch and torso lean.

        Vectorised: ``crouch`` and ``lean`` broadcast against each other.

        Parameters
        ----------
        crouch : float or array
            How far the hip joints are lowered from the straight-legged stance, metres (>= 0).
        lean : float or array
            Torso pitch in the world, radians, positive leaning forward.
        hip_shift : float or array
            The hip joints this far ahead of the ankles, metres (0: hips above the ankles).

        Returns
        -------
        (..., 3) float64
            ``q_legs = (HipPitch, KneePitch, AnklePitch)``, radians, soles flat; not checked
            against the limits (see :meth:`within_limits`). NaN where the leg cannot reach.
        """
        c, l, h = np.broadcast_arrays(np.asarray(crouch, float), np.asarray(lean, float), np.asarray(hip_shift, float))
        a, b = self.thigh, self.tibia
        dz = a + b - c
        L = np.hypot(dz, h)
        knee = np.arccos(np.clip((L ** 2 - a ** 2 - b ** 2) / (2 * a * b), -1.0, 1.0))
        knee = np.where((c < 0) | (L > a + b + 1e-9), np.nan, knee)
        # World pitch of the tibia (about +y; positive puts the knee ahead of the ankle) and of the
        # thigh; a flat sole makes the ankle undo the tibia's pitch.
        psi_s = np.arctan2(h, dz) + np.arctan2(a * np.sin(knee), b + a * np.cos(knee))
        psi_t = psi_s - knee
        return np.stack([psi_t - l, knee, -psi_s], -1)

    def _leg_chain(self, base: np.ndarray, q_legs: np.ndarray):
        """Ankle, knee and hip points of both legs (world, (2, 3) each, L then R) and the torso
        transform, for soles flat at ``base``."""
        hp, kp, ap = q_legs
        psi_s = -ap
        psi_t = psi_s - kp
        lean = psi_t - hp
        Tb = _se2_matrix(base)
        Rb = Tb[:3, :3]
        ank = np.array([[0.0, self.hip_y, self.foot_h], [0.0, -self.hip_y, self.foot_h]])
        knee = ank + np.array([self.tibia * math.sin(psi_s), 0.0, self.tibia * math.cos(psi_s)])
        hip = knee + np.array([self.thigh * math.sin(psi_t), 0.0, self.thigh * math.cos(psi_t)])
        R_t = _ry(lean)
        torso = hip.mean(axis=0) + R_t @ [0.0, 0.0, self.hip_z]
        T = np.eye(4)
        T[:3, :3] = Rb @ R_t
        T[:3, 3] = Rb @ torso + Tb[:3, 3]
        w = lambda P: P @ Rb.T + Tb[:3, 3]  # noqa: E731
        return w(ank), w(knee), w(hip), T

    def torso_pose(self, base_se2: Any, q_legs: Any, *, check_limits: bool = True) -> np.ndarray:
        """The torso frame in the world for a symmetric leg posture with both soles flat.

        Parameters
        ----------
        base_se2 : (3,) array_like
            ``(x, y, yaw)`` of the base: the ground point between the ankles, metres, radians.
        q_legs : (3,) array_like
            ``(HipPitch, KneePitch, AnklePitch)`` of both legs, radians (see
            :meth:`leg_posture`). The soles are flat, so the torso pitches by
            ``-(HipPitch + KneePitch + AnklePitch)``.
        check_limits : bool
            Raise :class:`InputError` when an angle is outside :data:`JOINT_LIMITS` (default).

        Returns
        -------
        (4, 4) float64
            ``T_world_torso``. All zeros: 333.09 mm above the base (foot height + tibia + thigh +
            hip offset), level.
        """
        base = _se2(base_se2, "base_se2")
        q = _finite_array(q_legs, (3,), "q_legs")
        if check_limits:
            self._check_limits(LEG_JOINTS, q)
        return self._leg_chain(base, q)[3]

    # -- whole body ------------------------------------------------------------------------------

    def _body(self, base: np.ndarray, q_legs: np.ndarray, qL: np.ndarray, qR: np.ndarray):
        ank, knee, hip, T = self._leg_chain(base, q_legs)
        R, o = T[:3, :3], T[:3, 3]
        arms = {}
        for side, q in (("L", qL), ("R", qR)):
            pts = self._arm_points(side, q)[:4]
            arms[side] = [P @ R.T + o for P in pts]
        return ank, knee, hip, T, arms

    def collision_capsules(self, base_se2: Any, q_legs: Any, q_left: Any, q_right: Any) -> tuple[Capsule, ...]:
        """NAO's body as capsules in the world.

        Parameters
        ----------
        base_se2 : (3,) array_like
        q_legs : (3,) array_like
            Symmetric leg posture (:data:`LEG_JOINTS`), radians.
        q_left, q_right : (5,) array_like
            ``ARM_JOINTS["L"]``, ``ARM_JOINTS["R"]``, radians.

        Returns
        -------
        tuple of Capsule
            ``torso_L``/``torso_R`` (two upright capsules side by side, 0.10 m deep, 0.16 m wide,
            hip joints to neck), ``head`` (sphere, its top 0.574 m up when standing straight),
            per side ``upper_arm``, ``forearm``, ``hand`` (wrist to 3 cm beyond the hand
            point), ``thigh``, ``tibia`` and ``foot`` (along the sole).
        """
        base = _se2(base_se2, "base_se2")
        ql = _finite_array(q_legs, (3,), "q_legs")
        qL = _finite_array(q_left, (5,), "q_left")
        qR = _finite_array(q_right, (5,), "q_right")
        return self._capsules(base, ql, qL, qR)

    def _capsules(self, base, q_legs, qL, qR) -> tuple[Capsule, ...]:
        ank, knee, hip, T, arms = self._body(base, q_legs, qL, qR)
        R, o = T[:3, :3], T[:3, 3]
        out = []
        for name, y in (("torso_L", 0.03), ("torso_R", -0.03)):
            out.append(Capsule(name, R @ [0.0, y, -0.06] + o, R @ [0.0, y, 0.08] + o, _R_TORSO))
        head = R @ [0.0, 0.0, self.neck_z + 0.055] + o
        out.append(Capsule("head", head, head.copy(), _R_HEAD))
        Rb = _rz(base[2])
        for i, side in enumerate(("L", "R")):
            S, E, W, H = arms[side]
            beyond = H + (H - W) / np.linalg.norm(H - W) * 0.03
            out += [Capsule(f"upper_arm_{side}", S, E, _R_UPPER), Capsule(f"forearm_{side}", E, W, _R_FORE),
                    Capsule(f"hand_{side}", W, beyond, _R_HAND), Capsule(f"thigh_{side}", hip[i], knee[i], _R_THIGH),
                    Capsule(f"tibia_{side}", knee[i], ank[i], _R_TIBIA)]
            sy = _SY[side]
            yc = sy * (_FOOT_Y_OUTER - _FOOT_Y_INNER) / 2
            heel = ank[i] + Rb @ [_FOOT_X[0] + _R_FOOT, yc, 0.0]
            toe = ank[i] + Rb @ [_FOOT_X[1] - _R_FOOT, yc, 0.0]
            heel[2] = toe[2] = _R_FOOT
            out.append(Capsule(f"foot_{side}", heel, toe, _R_FOOT))
        return tuple(out)

    def feet_polygons(self, base_se2: Any) -> tuple[np.ndarray, np.ndarray]:
        """The two soles on the ground, (4, 2) xy rectangles (left, right), world, counter-clockwise."""
        base = _se2(base_se2, "base_se2")
        return self._feet(base)

    def _feet(self, base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Rb = _rz(base[2])[:2, :2]
        out = []
        for side in ("L", "R"):
            sy = _SY[side]
            ys = sorted([sy * (self.hip_y + _FOOT_Y_OUTER), sy * (self.hip_y - _FOOT_Y_INNER)])
            rect = np.array([[_FOOT_X[0], ys[0]], [_FOOT_X[1], ys[0]], [_FOOT_X[1], ys[1]], [_FOOT_X[0], ys[1]]])
            out.append(rect @ Rb.T + base[:2])
        return out[0], out[1]

    def center_of_mass(self, base_se2: Any, q_legs: Any, q_left: Any, q_right: Any) -> np.ndarray:
        """Approximate centre of mass of NAO (without any load), world, metres: the documented
        segment masses placed at the middle of their links."""
        base = _se2(base_se2, "base_se2")
        return self._com(base, _finite_array(q_legs, (3,), "q_legs"), _finite_array(q_left, (5,), "q_left"),
                         _finite_array(q_right, (5,), "q_right"))

    def _com(self, base, q_legs, qL, qR) -> np.ndarray:
        ank, knee, hip, T, arms = self._body(base, q_legs, qL, qR)
        acc = self._trunk_moment(T[:3, :3], T[:3, 3], ank, knee, hip)
        for side in "LR":
            acc = acc + _arm_moment(*arms[side])
        return acc / _TOTAL_MASS

    def _trunk_moment(self, R, o, ank, knee, hip) -> np.ndarray:
        """Mass times centre of mass of the torso, head and legs (the torso at rotation ``R``,
        origin ``o``; joint points of the legs), in their frame."""
        m = _MASS
        acc = m["torso"] * (R @ [0.0, 0.0, 0.043] + o) + m["head"] * (R @ [0.0, 0.0, self.neck_z + 0.05] + o)
        for i in range(2):
            foot = ank[i].copy()
            foot[2] = 0.02
            acc = acc + m["hip"] * hip[i] + m["thigh"] * (hip[i] + knee[i]) / 2 + m["tibia"] * (knee[i] + ank[i]) / 2 \
                + m["foot"] * foot
        return acc

    @property
    def support_polygon(self) -> np.ndarray:
        """The convex hull of both soles, base frame (x forward), metres: where the centre of
        mass must stay."""
        if not hasattr(self, "_support"):
            self._support = _convex_hull_2d(np.vstack(self._feet(np.zeros(3))))
        return self._support

    def _balanced(self, base, q_legs, qL, qR, margin: float = 0.01) -> bool:
        com = self._com(base, q_legs, qL, qR)[:2]
        # The support polygon is fixed in the base frame: the CoM goes there instead.
        c, s = math.cos(base[2]), math.sin(base[2])
        d = com - base[:2]
        local = np.array([[c * d[0] + s * d[1], -s * d[0] + c * d[1]]])
        return _signed_distance_convex(local, self.support_polygon)[0] <= -margin


def _arm_moment(S, E, W, H) -> np.ndarray:
    """Mass times centre of mass of an arm from its shoulder, elbow, wrist and hand points
    (arrays of shape (..., 3)): the shoulder, and each link at its middle."""
    m = _MASS
    return m["shoulder"] * S + m["upper_arm"] * (S + E) / 2 + m["forearm"] * (E + W) / 2 + m["hand"] * (W + H) / 2


_ARM_MASS = sum(_MASS[k] for k in ("shoulder", "upper_arm", "forearm", "hand"))
_TOTAL_MASS = _MASS["torso"] + _MASS["head"] + 2 * (_ARM_MASS + sum(_MASS[k] for k in ("hip", "thigh", "tibia", "foot")))

NAO = Nao()
"""A shared :class:`Nao` (it holds no state besides constants)."""


# ------------------------------------------------------------------------------------------------
# Planar geometry


def _convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of xy points; collinear or repeated points give the
    segment (or point) they span."""
    pts = np.unique(np.asarray(points, dtype=np.float64), axis=0)
    if len(pts) >= 3:
        try:
            return pts[ConvexHull(pts).vertices]
        except QhullError:
            pass
    if len(pts) == 1:
        return pts
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c)
    t = (pts - c) @ vt[0]
    return pts[[int(np.argmin(t)), int(np.argmax(t))]]


def _signed_distance_convex(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Exact signed distance of xy points to a convex polygon (counter-clockwise vertices, or a
    segment/point), negative inside, metres."""
    v0 = poly
    v1 = np.roll(poly, -1, axis=0)
    e = v1 - v0                                               # (k, 2)
    rel = points[:, None, :] - v0[None]                       # (n, k, 2)
    ee = (e * e).sum(-1)
    t = np.clip((rel * e).sum(-1) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
    dist = np.linalg.norm(rel - t[..., None] * e, axis=-1).min(axis=1)
    if len(poly) >= 3:
        cross = e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0]
        inside = (cross >= 0).all(axis=1)
        dist = np.where(inside, -dist, dist)
    return dist


def _feet_clearance(bases: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance from NAO's two soles (:meth:`Nao.feet_polygons`) to a convex polygon, for each
    base pose of ``bases (n, 3)``, metres: exact when they are apart, minus the penetration depth
    (the smallest separating-axis overlap) when a sole overlaps the polygon.

    A convex polygon ``k >= 3`` (counter-clockwise), a segment or a point."""
    bases = np.asarray(bases, dtype=np.float64).reshape(-1, 3)
    n = len(bases)
    c, s = np.cos(bases[:, 2]), np.sin(bases[:, 2])
    # Sole rectangles in the base frame: x in [x0, x1], y in [y0, y1] per foot (L, R).
    x0, x1 = _FOOT_X
    yin, yout = NAO.hip_y - _FOOT_Y_INNER, NAO.hip_y + _FOOT_Y_OUTER
    ylo = np.array([yin, -yout])
    yhi = np.array([yout, -yin])
    # The polygon in each base frame, (n, k, 2).
    rel = poly[None, :, :] - bases[:, None, :2]
    lx = c[:, None] * rel[..., 0] + s[:, None] * rel[..., 1]
    ly = -s[:, None] * rel[..., 0] + c[:, None] * rel[..., 1]
    # Polygon vertices to each sole (axis-aligned in the base frame), (n, 2, k).
    dx = np.maximum(np.maximum(x0 - lx, lx - x1), 0.0)[:, None, :]
    dy = np.maximum(np.maximum(ylo[None, :, None] - ly[:, None, :], ly[:, None, :] - yhi[None, :, None]), 0.0)
    d_poly = np.hypot(np.broadcast_to(dx, dy.shape), dy).min(axis=2)                   # (n, 2)
    # Sole corners to the polygon.
    cx = np.array([x0, x1, x1, x0])
    corners_l = np.stack([np.broadcast_to(cx, (2, 4)), np.stack([[ylo[0], ylo[0], yhi[0], yhi[0]],
                                                                  [ylo[1], ylo[1], yhi[1], yhi[1]]])], -1)  # (2, 4, 2)
    wx = c[:, None, None] * corners_l[None, ..., 0] - s[:, None, None] * corners_l[None, ..., 1] + bases[:, 0, None, None]
    wy = s[:, None, None] * corners_l[None, ..., 0] + c[:, None, None] * corners_l[None, ..., 1] + bases[:, 1, None, None]
    corners = np.stack([wx, wy], -1)                                                   # (n, 2, 4, 2)
    d_feet = _signed_distance_convex(corners.reshape(-1, 2), poly).reshape(n, 2, 4).min(axis=2)
    dist = np.minimum(d_poly, np.maximum(d_feet, 0.0))
    # Separating axes: the sole's two axes and the polygon's edge normals.
    ov = np.minimum(x1, lx.max(axis=1)) - np.maximum(x0, lx.min(axis=1))             # (n,)
    ov = np.broadcast_to(ov[:, None], (n, 2))
    ov = np.minimum(ov, np.minimum(yhi[None], ly.max(axis=1)[:, None]) - np.maximum(ylo[None], ly.min(axis=1)[:, None]))
    if len(poly) >= 2:
        e = np.roll(poly, -1, axis=0) - poly
        ln = np.linalg.norm(e, axis=1)
        keep = ln > 1e-12
        if keep.any():
            nrm = np.stack([e[keep, 1], -e[keep, 0]], -1) / ln[keep, None]            # (m, 2)
            pp = poly @ nrm.T                                                          # (k, m)
            pf = corners @ nrm.T                                                       # (n, 2, 4, m)
            ov_p = np.minimum(pp.max(axis=0), pf.max(axis=2)) - np.maximum(pp.min(axis=0), pf.min(axis=2))
            ov = np.minimum(ov, ov_p.min(axis=2))
    return np.where(ov > 0, -ov, dist).min(axis=1)


def feet_clearance(base_se2: Any, polygon: Any) -> float:
    """Distance from NAO's soles at ``base_se2`` to a convex xy polygon (e.g. a chair's
    :func:`footprint_polygon`), metres; negative (minus the penetration depth) when a sole
    overlaps it. A non-convex polygon is replaced by its convex hull."""
    base = _se2(base_se2, "base_se2")
    poly = _as_obstacles([polygon])[0]
    return float(_feet_clearance(base[None], poly)[0])


def _same_polygon(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> bool:
    """Whether two normalised polygons (:func:`_convex_hull_2d` output) are the same."""
    return a.shape == b.shape and bool(np.abs(a - b).max() <= tol)


def _polygons_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two convex polygons (counter-clockwise, >= 3 vertices) overlap (separating axes)."""
    for P in (a, b):
        e = np.roll(P, -1, axis=0) - P
        normals = np.stack([e[:, 1], -e[:, 0]], -1)
        pa, pb = a @ normals.T, b @ normals.T
        if ((pa.max(0) < pb.min(0)) | (pb.max(0) < pa.min(0))).any():
            return False
    return True


def _as_obstacles(obstacles: Any) -> list[np.ndarray]:
    if obstacles is None:
        return []
    if isinstance(obstacles, np.ndarray) and obstacles.ndim == 2:
        raise InputError("obstacles must be a sequence of (k, 2) polygons, not a single array; wrap it in a list")
    try:
        items = list(obstacles)
    except TypeError as e:
        raise InputError("obstacles must be a sequence of (k, 2) arrays") from e
    out = []
    for i, ob in enumerate(items):
        try:
            a = np.array(ob, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise InputError(f"obstacle {i} must be a (k, 2) array of numbers") from e
        if a.ndim != 2 or a.shape[1] != 2 or len(a) < 1:
            raise InputError(f"obstacle {i} must have shape (k, 2), got {a.shape}")
        if not np.isfinite(a).all():
            raise InputError(f"obstacle {i} contains NaN or inf")
        # Non-convex input is replaced by its hull: conservative.
        out.append(_convex_hull_2d(a))
    return out


def _as_bounds(bounds: Any) -> np.ndarray:
    b = _finite_array(bounds, (2, 2), "bounds")
    if not (b[1] > b[0]).all():
        raise InputError(f"bounds must be ((xmin, ymin), (xmax, ymax)) with max > min, got {b.tolist()}")
    return b


def _disc_violations(xy: np.ndarray, obstacles: list[np.ndarray], bounds: np.ndarray | None,
                     radius: float) -> tuple[np.ndarray, np.ndarray]:
    """For discs at ``xy (n, 2)``: whether each leaves the bounds, and the index of the first
    obstacle it intersects (-1: none)."""
    out_b = np.zeros(len(xy), dtype=bool)
    if bounds is not None:
        out_b = ((xy - radius < bounds[0]) | (xy + radius > bounds[1])).any(axis=1)
    first = np.full(len(xy), -1)
    for i in range(len(obstacles) - 1, -1, -1):
        hit = _signed_distance_convex(xy, obstacles[i]) < radius
        first = np.where(hit, i, first)
    return out_b, first


class _DiscChecker:
    """Pure-Python twin of :func:`_disc_valid` for one disc at a time: OMPL calls it ~10^4 times
    per plan, and numpy's per-call overhead would dominate."""

    def __init__(self, obstacles: list[np.ndarray], bounds: np.ndarray | None, radius: float) -> None:
        self.r = float(radius)
        self.bounds = None if bounds is None else [float(v) for v in bounds.ravel()]
        self.polys = []
        for P in obstacles:
            lo, hi = P.min(axis=0) - radius, P.max(axis=0) + radius
            edges = []
            for (x0, y0), (x1, y1) in zip(P, np.roll(P, -1, axis=0)):
                ex, ey = float(x1 - x0), float(y1 - y0)
                ee = ex * ex + ey * ey
                edges.append((float(x0), float(y0), ex, ey, 1.0 / ee if ee > 0 else 0.0))
            self.polys.append((float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]), edges, len(P) >= 3))

    def __call__(self, x: float, y: float) -> bool:
        r = self.r
        if self.bounds is not None:
            xmin, ymin, xmax, ymax = self.bounds
            if x - r < xmin or y - r < ymin or x + r > xmax or y + r > ymax:
                return False
        r2 = r * r
        for bx0, by0, bx1, by1, edges, area in self.polys:
            if x < bx0 or x > bx1 or y < by0 or y > by1:
                continue
            inside = area
            for x0, y0, ex, ey, inv in edges:
                rx, ry = x - x0, y - y0
                if ex * ry - ey * rx < 0:
                    inside = False
                t = (rx * ex + ry * ey) * inv
                t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
                dx, dy = rx - t * ex, ry - t * ey
                if dx * dx + dy * dy < r2:
                    return False
            if inside:
                return False
        return True


def _disc_valid(xy: np.ndarray, obstacles, bounds, radius) -> np.ndarray:
    out_b, first = _disc_violations(xy, obstacles, bounds, radius)
    return ~out_b & (first < 0)


# ------------------------------------------------------------------------------------------------
# Walking


@dataclass(frozen=True)
class WalkPath:
    """A walking path of NAO's base in SE(2).

    Attributes
    ----------
    poses : (n, 3) float64, read-only
        Waypoints ``(x, y, yaw)``, world, metres and radians; the first is the start and the last
        the goal, exactly as given. Between waypoints the base moves on a straight line and turns
        the short way (NAO walks omnidirectionally).
    length : float
        Length of the xy polyline, metres.
    planning_time : float
        Seconds spent in :func:`plan_walk`.
    planner : str
        ``"straight"`` (the straight line was free) or ``"RRTConnect"``; :func:`plan_approach`
        appends ``"+final step"``.
    final_step_start : int or None
        Index into :attr:`poses` of the *pre-stance* where the final step begins
        (:func:`plan_approach`): the poses from it on are the short straight step to the stance,
        along which only NAO's feet must stay off the chair's footprint (the walking disc may
        overlap it); before it the whole disc is clear. None: no final step, the disc is clear
        everywhere (:func:`plan_walk`).
    """

    poses: np.ndarray
    length: float
    planning_time: float
    planner: str = "RRTConnect"
    final_step_start: int | None = None

    def interpolate(self, max_step: float = 0.02) -> np.ndarray:
        """Dense poses along the path, (m, 3): at most ``max_step`` metres apart in xy and 0.1 rad
        in yaw, every waypoint included."""
        return _interpolate_se2(self.poses, _positive_float(max_step, "max_step"))

    def final_step_index(self, max_step: float = 0.02) -> int | None:
        """Index into ``interpolate(max_step)`` of the pre-stance (:attr:`final_step_start`), to
        pass as ``final_step_start`` to :func:`path_is_valid` with the dense poses; None without a
        final step."""
        step = _positive_float(max_step, "max_step")
        if self.final_step_start is None:
            return None
        return int(_interpolate_se2(self.poses, step, return_index=True)[1][self.final_step_start])


def _interpolate_se2(poses: np.ndarray, max_step: float, max_turn: float = 0.1, return_index: bool = False):
    """Dense poses along the waypoints; with ``return_index`` also the index of each waypoint in
    the dense poses."""
    out = [poses[:1]]
    index = [0]
    for a, b in zip(poses[:-1], poses[1:]):
        dxy = float(np.linalg.norm(b[:2] - a[:2]))
        dyaw = float(_wrap(b[2] - a[2]))
        n = max(1, math.ceil(dxy / max_step - 1e-9), math.ceil(abs(dyaw) / max_turn - 1e-9))
        t = np.arange(1, n + 1)[:, None] / n
        seg = np.empty((n, 3))
        seg[:, :2] = a[:2] + t * (b[:2] - a[:2])
        seg[:, 2] = a[2] + t[:, 0] * dyaw
        seg[-1] = b
        out.append(seg)
        index.append(index[-1] + n)
    dense = np.vstack(out)
    return (dense, np.array(index)) if return_index else dense


def _as_poses(poses: Any) -> np.ndarray:
    try:
        p = np.array(poses, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InputError("poses must be an (n, 3) array of numbers") from e
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 1:
        raise InputError(f"poses must have shape (n, 3), got {p.shape}")
    if not np.isfinite(p).all():
        raise InputError("poses contain NaN or inf")
    return p


def path_is_valid(poses: Any, obstacles: Any, bounds: Any, robot_radius: float = FOOTPRINT_RADIUS,
                  max_step: float = 0.01, *, final_step_start: int | None = None, chair_polygon: Any = None,
                  feet_margin: float = FEET_MARGIN) -> bool:
    """Re-check a walking path densely.

    Parameters
    ----------
    poses : (n, 3) array_like
        ``(x, y, yaw)`` waypoints, world.
    obstacles : sequence of (k, 2) array_like
        Convex xy polygons, world, metres.
    bounds : ((xmin, ymin), (xmax, ymax)) or None
        The walkable area; None: unbounded.
    robot_radius : float
        Metres.
    max_step : float
        The polyline is checked at points at most this far apart, metres (default 1 cm).
    final_step_start : int, optional
        Index into ``poses`` where the final step to the stance begins
        (:attr:`WalkPath.final_step_start`; for dense poses :meth:`WalkPath.final_step_index`).
        Only used together with ``chair_polygon``.
    chair_polygon : (k, 2) array_like, optional
        The footprint of the chair the final step approaches. It is an obstacle of the disc on
        the whole path up to ``poses[final_step_start]`` (whether or not it is also listed in
        ``obstacles``); from that pose on, NAO's soles (:meth:`Nao.feet_polygons`) must stay
        ``feet_margin`` clear of it instead, the disc only of the other obstacles (an obstacle
        equal to ``chair_polygon`` is skipped) and inside the bounds. Without
        ``final_step_start`` the chair polygon is an ordinary obstacle everywhere.
    feet_margin : float
        Metres (default :data:`FEET_MARGIN`, 1 cm; >= 0).

    Returns
    -------
    bool
        Whether the disc stays inside the bounds and clear of every obstacle at every point (the
        final step excepted as described).
    """
    p = _as_poses(poses)
    obs = _as_obstacles(obstacles)
    b = None if bounds is None else _as_bounds(bounds)
    r = _positive_float(robot_radius, "robot_radius")
    step = _positive_float(max_step, "max_step")
    chair = None if chair_polygon is None else _as_obstacles([chair_polygon])[0]
    margin = _nonnegative_float(feet_margin, "feet_margin")
    k = None
    if final_step_start is not None:
        if (isinstance(final_step_start, bool) or not isinstance(final_step_start, numbers.Integral)
                or not 0 <= final_step_start < len(p)):
            raise InputError(f"final_step_start must be an index into the {len(p)} poses, got {final_step_start!r}")
        k = int(final_step_start)
    if chair is None:
        dense = _interpolate_se2(p, step, max_turn=np.inf)
        return bool(_disc_valid(dense[:, :2], obs, b, r).all())
    others = [o for o in obs if not _same_polygon(o, chair)]
    dense, index = _interpolate_se2(p, step, max_turn=np.inf, return_index=True)
    split = len(dense) - 1 if k is None else int(index[k])
    head, tail = dense[:split + 1], dense[split:]
    if not _disc_valid(head[:, :2], others + [chair], b, r).all():
        return False
    if k is None:
        return True
    return bool(_disc_valid(tail[:, :2], others, b, r).all() and (_feet_clearance(tail, chair) >= margin).all())


def _explain_invalid(what: str, pose: np.ndarray, obstacles, bounds, radius) -> str | None:
    out_b, first = _disc_violations(pose[None, :2], obstacles, bounds, radius)
    if out_b[0]:
        return (f"the {what} ({pose[0]:.3f}, {pose[1]:.3f}) is out of bounds: the robot disc of radius "
                f"{radius:.3f} m leaves the walkable area {bounds.tolist()}")
    if first[0] >= 0:
        d = _signed_distance_convex(pose[None, :2], obstacles[first[0]])[0]
        where = "inside it" if d <= 0 else f"{d:.3f} m from it"
        return (f"the {what} ({pose[0]:.3f}, {pose[1]:.3f}) is in collision with obstacle {int(first[0])}: the robot "
                f"(a disc of radius {radius:.3f} m) is centred {where}")
    return None


def plan_walk(start: Any, goal: Any, obstacles: Any, bounds: Any, *, robot_radius: float = FOOTPRINT_RADIUS,
              time_limit: float = 1.0, seed: int = 0) -> WalkPath:
    """Plan NAO's walk on the table top from ``start`` to ``goal``.

    NAO walks omnidirectionally (it can side-step and turn on the spot), so its base is planned
    in plain SE(2), not a Reeds-Shepp space; the robot is the disc ``robot_radius`` about its base
    point, so only xy matters for collisions and the yaw is interpolated the short way. When the
    straight segment is free it is returned without planning; otherwise OMPL's RRTConnect plans
    (motions checked every ~5 mm) and the path is simplified (shortcutting and smoothing) and
    re-checked at 1 cm steps.

    Parameters
    ----------
    start, goal : (3,) array_like
        ``(x, y, yaw)``, world, metres and radians.
    obstacles : sequence of (k, 2) array_like
        Convex xy polygons, world (e.g. :func:`footprint_polygon` of objects on the table); a
        non-convex one is replaced by its convex hull.
    bounds : ((xmin, ymin), (xmax, ymax))
        The walkable area (the table top); the whole disc must stay inside.
    robot_radius : float
        Metres (default :data:`FOOTPRINT_RADIUS`).
    time_limit : float
        Seconds for the planner.
    seed : int
        Seeds OMPL's random numbers (``ompl.util.RNG.setSeed(seed + 1)``: OMPL refuses 0): the
        same seed gives the same path as long as the planner finishes within the time limit.

    Returns
    -------
    WalkPath
        Waypoint headings turn steadily from the start's to the goal's (the short way), in
        proportion to the distance walked: the disc is yaw-free, so OMPL's sampled headings
        mean nothing.

    Raises
    ------
    InputError
        Malformed arguments.
    PlanningError
        The start or the goal is out of bounds or in collision (the message names the obstacle),
        or no path was found within ``time_limit``.
    """
    t0 = time.perf_counter()
    s = _se2(start, "start")
    g = _se2(goal, "goal")
    obs = _as_obstacles(obstacles)
    b = _as_bounds(bounds)
    r = _positive_float(robot_radius, "robot_radius")
    tl = _positive_float(time_limit, "time_limit")
    seed = _seed(seed)
    for what, pose in (("start", s), ("goal", g)):
        why = _explain_invalid(what, pose, obs, b, r)
        if why is not None:
            raise PlanningError(f"cannot plan the walk: {why}")

    straight = np.stack([s, g])
    if _disc_valid(_interpolate_se2(straight, 0.005, max_turn=np.inf)[:, :2], obs, b, r).all():
        return WalkPath(_readonly(straight), float(np.linalg.norm(g[:2] - s[:2])), time.perf_counter() - t0,
                        "straight")

    raw, simplified = _ompl_rrtconnect(s, g, obs, b, r, tl, seed)
    for poses in (simplified, raw):
        if poses is None:
            continue
        poses = poses.copy()
        # The disc does not care about yaw, so OMPL's sampled headings are arbitrary: turn
        # steadily from the start's heading to the goal's instead, in proportion to the distance.
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1))])
        frac = arc / arc[-1] if arc[-1] > 0 else np.linspace(0.0, 1.0, len(poses))
        poses[:, 2] = _wrap(s[2] + frac * _wrap(g[2] - s[2]))
        poses[0], poses[-1] = s, g
        if path_is_valid(poses, obs, b, r, max_step=0.01):
            length = float(np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1).sum())
            return WalkPath(_readonly(poses), length, time.perf_counter() - t0, "RRTConnect")
    raise PlanningError(f"cannot plan the walk: no collision-free path from ({s[0]:.3f}, {s[1]:.3f}) to "
                        f"({g[0]:.3f}, {g[1]:.3f}) found in {tl:.2f} s (RRTConnect, {len(obs)} obstacles)")


def _final_steps(stances: np.ndarray, chair: np.ndarray, others: list[np.ndarray], bounds: np.ndarray | None,
                 radius: float, margin: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The final step to each stance of ``stances (n, 3)``: backing off along -heading in 5 mm
    steps, the nearest pre-stance where the disc clears the chair polygon and the other obstacles
    inside the bounds, within :data:`FINAL_STEP_MAX`; the step must keep the soles ``margin``
    from the chair polygon and the disc clear of the other obstacles and inside the bounds.

    Returns ``(back_off (n,), status (n,), first_bad (n,))``: the step length (metres; nan
    when there is none), status 0 = valid, 1 = no pre-stance within reach, 2 = the soles come
    within the margin of the chair on the way, 3 = the disc leaves the bounds or meets another
    obstacle on the way; ``first_bad`` the back-off distance of the first failing point."""
    n = len(stances)
    steps = np.arange(0.0, FINAL_STEP_MAX + 1e-9, _FINAL_STEP_RES)
    m = len(steps)
    back_off = np.full(n, np.nan)
    status = np.ones(n, dtype=int)
    first_bad = np.full(n, np.nan)
    heading = np.column_stack([np.cos(stances[:, 2]), np.sin(stances[:, 2])])
    # The disc at the stance itself.
    free_others0 = _disc_valid(stances[:, :2], others, bounds, radius)
    free0 = free_others0 & (_signed_distance_convex(stances[:, :2], chair) >= radius)
    back_off[free0] = 0.0
    status[free0] = 0
    need = np.flatnonzero(~free0)
    if len(need) == 0:
        return back_off, status, first_bad
    pts = stances[need, None, :2] - steps[None, :, None] * heading[need, None, :]           # (q, m, 2)
    flat = pts.reshape(-1, 2)
    free_others = _disc_valid(flat, others, bounds, radius).reshape(len(need), m)
    free = free_others & (_signed_distance_convex(flat, chair) >= radius).reshape(len(need), m)
    has = free.any(axis=1)
    first = np.where(has, np.argmax(free, axis=1), -1)
    on_step = np.arange(m)[None, :] <= first[:, None]
    qi, si = np.nonzero(on_step)
    feet_bad = np.zeros_like(on_step)
    if len(qi):
        poses = np.column_stack([pts[qi, si], stances[need[qi], 2]])
        feet_bad[qi, si] = _feet_clearance(poses, chair) < margin
    bad_disc = on_step & ~free_others
    st = np.where(feet_bad.any(axis=1), 2, np.where(bad_disc.any(axis=1), 3, 0))
    st[~has] = 1
    status[need] = st
    bad = feet_bad | bad_disc
    first_bad[need] = np.where(bad.any(axis=1), steps[np.argmax(bad, axis=1)], np.nan)
    back_off[need] = np.where(has, steps[np.maximum(first, 0)], np.nan)
    return back_off, status, first_bad


def plan_approach(start: Any, stance: Any, chair_polygon: Any, obstacles: Any, bounds: Any, *,
                  robot_radius: float = FOOTPRINT_RADIUS, time_limit: float = 1.0, seed: int = 0,
                  feet_margin: float = FEET_MARGIN) -> WalkPath:
    """Plan NAO's walk from ``start`` to a stance close to the chair (:attr:`SeatingPlan.stance`).

    The walking disc (``robot_radius``) is for travelling: at the stance it usually overlaps the
    chair's footprint, since NAO's toes are only 0.10 m ahead of its base point. As a person
    does, NAO walks to a *pre-stance* and takes a short straight final step to the stance:

    1. Back off from the stance along -heading (away from the chair it faces) in 5 mm steps to
       the nearest pre-stance, same heading, where the disc is clear of ``chair_polygon`` and the
       ``obstacles`` and inside ``bounds`` (at most :data:`FINAL_STEP_MAX` behind the stance).
    2. :func:`plan_walk` from ``start`` to the pre-stance, the chair polygon among the obstacles.
    3. Append the final step to the stance: along it the soles (:meth:`Nao.feet_polygons`) must
       stay ``feet_margin`` off the chair polygon, the disc clear of the other obstacles and
       inside the bounds (checked every 5 mm).

    When the disc is already clear at the stance, this is just :func:`plan_walk` to it.

    Parameters
    ----------
    start, stance : (3,) array_like
        ``(x, y, yaw)``, world, metres and radians.
    chair_polygon : (k, 2) array_like
        The chair's footprint (:func:`footprint_polygon` of the chair mesh that
        :func:`plan_seating` used), world; its convex hull is used.
    obstacles : sequence of (k, 2) array_like
        The other obstacles (an entry equal to ``chair_polygon`` is ignored: the chair is handled
        as above).
    bounds : ((xmin, ymin), (xmax, ymax))
    robot_radius, time_limit, seed
        As for :func:`plan_walk`.
    feet_margin : float
        Metres (default :data:`FEET_MARGIN`).

    Returns
    -------
    WalkPath
        ``poses[-1]`` is ``stance`` exactly; with a final step, ``poses[final_step_start]`` is the
        pre-stance, ``planner`` is e.g. ``"RRTConnect+final step"`` and ``length`` includes the
        step. Check it with ``path_is_valid(poses, obstacles, bounds, robot_radius,
        final_step_start=path.final_step_start, chair_polygon=chair_polygon)``.

    Raises
    ------
    InputError
        Malformed arguments.
    PlanningError
        The stance is out of bounds or its disc meets another obstacle, its soles are within
        ``feet_margin`` of the chair, no pre-stance within :data:`FINAL_STEP_MAX`, the final step
        is blocked, or the walk to the pre-stance fails (:func:`plan_walk`'s reasons).
    """
    t0 = time.perf_counter()
    s = _se2(start, "start")
    g = _se2(stance, "stance")
    chair = _as_obstacles([chair_polygon])[0]
    obs = _as_obstacles(obstacles)
    b = _as_bounds(bounds)
    r = _positive_float(robot_radius, "robot_radius")
    _positive_float(time_limit, "time_limit")
    _seed(seed)
    margin = _nonnegative_float(feet_margin, "feet_margin")
    others = [o for o in obs if not _same_polygon(o, chair)]
    why = _explain_invalid("stance", g, others, b, r)
    if why is not None:
        raise PlanningError(f"cannot plan the approach: {why}")
    fc = float(_feet_clearance(g[None], chair)[0])
    if fc < margin:
        where = (f"overlap the chair's footprint by {-fc:.3f} m" if fc < 0 else
                 f"are {fc:.3f} m from the chair's footprint, less than the {margin:.3f} m margin")
        raise PlanningError(f"cannot plan the approach: at the stance ({g[0]:.3f}, {g[1]:.3f}) NAO's feet {where}")
    back, status, first_bad = _final_steps(g[None], chair, others, b, r, margin)
    if status[0] == 1:
        raise PlanningError(f"cannot plan the approach: backing off up to {FINAL_STEP_MAX:.2f} m from the stance "
                            f"({g[0]:.3f}, {g[1]:.3f}), the walking disc (radius {r:.3f} m) never clears the chair, "
                            "the obstacles and the bounds: there is no pre-stance for the final step")
    if status[0] == 2:
        raise PlanningError(f"cannot plan the approach: the final step of {back[0]:.3f} m to the stance would bring "
                            f"NAO's feet within {margin:.3f} m of the chair's footprint ({first_bad[0]:.3f} m "
                            "behind the stance)")
    if status[0] == 3:
        raise PlanningError(f"cannot plan the approach: the final step of {back[0]:.3f} m to the stance is blocked "
                            f"by an obstacle or the bounds ({first_bad[0]:.3f} m behind the stance)")
    d = float(back[0])
    if d <= 0.0:
        walk = plan_walk(s, g, others + [chair], b, robot_radius=r, time_limit=time_limit, seed=seed)
        return WalkPath(walk.poses, walk.length, time.perf_counter() - t0, walk.planner)
    pre = g.copy()
    pre[:2] -= d * np.array([math.cos(g[2]), math.sin(g[2])])
    try:
        walk = plan_walk(s, pre, others + [chair], b, robot_radius=r, time_limit=time_limit, seed=seed)
    except PlanningError as exc:
        raise PlanningError(f"cannot plan the approach: walking to the pre-stance ({pre[0]:.3f}, {pre[1]:.3f}), "
                            f"{d:.3f} m behind the stance, failed: {exc}") from exc
    poses = np.vstack([walk.poses, g[None]])
    k = len(walk.poses) - 1
    # The re-check a walk's executor makes (1 cm steps, not the 5 mm grid of the search).
    if not path_is_valid(poses, others, b, r, max_step=0.01, final_step_start=k, chair_polygon=chair,
                         feet_margin=margin):
        raise PlanningError(f"cannot plan the approach: the final step of {d:.3f} m to the stance "
                            f"({g[0]:.3f}, {g[1]:.3f}) fails the path check between its 5 mm samples")
    return WalkPath(_readonly(poses), walk.length + d, time.perf_counter() - t0, walk.planner + "+final step",
                    final_step_start=k)


def _ompl_rrtconnect(s, g, obs, b, r, time_limit, seed):
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_WARN)
    try:
        # Every RNG OMPL creates from here on (samplers of this planner, the simplifier) is
        # seeded from this seed, so each call is reproducible whatever ran before; OMPL still
        # logs that "random number generation already started", which is about RNGs created
        # earlier, none of which this plan uses.
        ou.setLogLevel(ou.LOG_NONE)
        ou.RNG.setSeed(seed % (2 ** 32 - 1) + 1)
        ou.setLogLevel(ou.LOG_WARN)
        space = ob.SE2StateSpace()
        rb = ob.RealVectorBounds(2)
        for i in range(2):
            rb.setLow(i, float(b[0, i]))
            rb.setHigh(i, float(b[1, i]))
        space.setBounds(rb)
        ss = og.SimpleSetup(space)

        check = _DiscChecker(obs, b, r)

        def valid(state) -> bool:
            return check(state.getX(), state.getY())

        # nanobind: a plain callable is the validity checker.
        ss.setStateValidityChecker(valid)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(min(0.5, 0.005 / space.getMaximumExtent()))
        start = space.allocState()
        goal = space.allocState()
        for st, p in ((start, s), (goal, g)):
            st.setX(float(p[0]))
            st.setY(float(p[1]))
            # OMPL's SO(2) bounds are [-pi, pi): +pi itself is "out of bounds".
            st.setYaw(float(_wrap(p[2])))
        ss.setStartAndGoalStates(start, goal)
        ss.setPlanner(og.RRTConnect(si))
        ss.solve(float(time_limit))
        if not ss.haveExactSolutionPath():
            return None, None

        def states(path) -> np.ndarray:
            return np.array([[path.getState(i).getX(), path.getState(i).getY(), path.getState(i).getYaw()]
                             for i in range(path.getStateCount())])

        raw = states(ss.getSolutionPath())
        ss.simplifySolution(max(0.05, min(0.5, time_limit)))
        simplified = states(ss.getSolutionPath())
        return raw, simplified
    finally:
        ou.setLogLevel(level)


def footprint_polygon(mesh_world: Any, margin: float = 0.0) -> np.ndarray:
    """The xy footprint of an object: the convex hull of its vertices projected on the table.

    Parameters
    ----------
    mesh_world : trimesh.Trimesh
        The object in the world frame.
    margin : float
        Grow the hull by this much, metres (>= 0); the grown polygon encloses the exact offset
        (the hull's Minkowski sum with a disc of radius ``margin``).

    Returns
    -------
    (k, 2) float64
        Counter-clockwise vertices, world, metres.
    """
    if not isinstance(mesh_world, trimesh.Trimesh) or len(mesh_world.vertices) == 0:
        raise InputError("mesh_world must be a trimesh.Trimesh with vertices")
    v = np.asarray(mesh_world.vertices, dtype=np.float64)
    if not np.isfinite(v).all():
        raise InputError("mesh_world has NaN or inf vertices")
    m = _finite_float(margin, "margin")
    if m < 0:
        raise InputError(f"margin must be >= 0, got {m}")
    pts = v[:, :2]
    if m > 0:
        # A 16-gon circumscribing the disc, so that the grown hull contains the true offset.
        k = 16
        a = np.arange(k) * 2 * np.pi / k
        ring = np.stack([np.cos(a), np.sin(a)], -1) * (m / math.cos(math.pi / k))
        pts = (_convex_hull_2d(pts)[:, None, :] + ring[None]).reshape(-1, 2)
    return _convex_hull_2d(pts)


# ------------------------------------------------------------------------------------------------
# Seating

REASON_NOT_ABOVE_SEAT = "sitting position is not above the chair's seat"
REASON_NO_CLEAR_STANCE = "no stance in front of the chair is clear of obstacles"
REASON_CANNOT_REACH = "the hands cannot reach the bear at the seat within the joint limits"
REASON_BALANCE = "NAO would lose its balance reaching the seat"
REASON_BODY_COLLISION = "NAO's body would collide with the chair"
REASON_CARRY = "NAO cannot hold the bear above the seat's height in the carry posture"
REASON_MOTION_REACH = "the hands cannot follow the bear from the carry posture to the seat within the joint limits"
REASON_BEAR_COLLISION = "the bear would collide with the chair on its way to the seat"

_SEAT_CLEARANCE = 0.01       # the bear's lowest release: 1 cm above the seat top
# Release heights of the bear's bottom above the seat top, metres, tried in this order. Letting
# go a little higher lifts the hands and arms over an armchair's armrests; 3 cm at most, so that
# the drop stays within what the seating judge counts as settling (bear.judge_seating: moved
# < 5 cm from the release).
_RELEASE_HEIGHTS = (0.01, 0.03)
_HAND_GAP = 0.01             # hand points 1 cm outside the bear's sides
# Grip heights of the default grip, fractions of the bear's height. The hand capsules (radius
# 2.5 cm, axis 1 cm outside the box) press 0.9 cm into the sides of the teddy bear of bear.py at
# 45 % (its arms, its widest part); above, its shoulders, neck and head are narrower than its box,
# so grips there must come from its shape (TeddyBear.grips, passed as ``grips``).
_GRIP_HEIGHTS = (0.45,)
# Stance-posture candidates tried, best first. Over 99 feasible seatings of generated chairs in
# 12 poses each, the one that worked was at most the 73rd; the rest only repeats failures.
_MAX_CANDIDATES = 600
_SCREEN_CHUNK = 96           # candidates screened at once (vectorised), in order
_MAX_MOTIONS = 6             # placing motions checked per grip and release height
_DESCENT = 0.02              # the last 2 cm of the bear's way down: contact of its bottom allowed
_SEAT_ZONE = 0.04            # ...within 4 cm above the seat top (an uneven or sloping seat)
_PATH_STEP = 0.01            # the bear's path is checked every centimetre
_CARRY_FORWARD = (0.15, 0.16, 0.17, 0.14, 0.18)   # bear origin ahead of the torso, metres
_CARRY_HAND_Z = 0.06         # carry: hands 6 cm above the torso origin (chest, 4 cm below shoulders)
_CARRY_LIFT = np.arange(0.0, 0.161, 0.02)  # ...or raised this much to carry the bear over the chair
_CARRY_SLACK = 0.02          # carry: hands at least 2 cm inside the arms' reach
# How the body goes from the carry to the place posture while the bear moves, tried in order:
# in proportion to the bear's way to the release point, or by the time it is above it.
_POSTURE_BLENDS = ("way", "entry")
# Small corrections of the bear's pose at the seat that centre it between armrests and square it
# to them (the imagined sitting pose is a human's, off by up to ~15 deg and a few cm): yaw (deg)
# and sideways (m) offsets, and forward shifts away from the back (m).
_FIT_YAWS = tuple(float(a) for a in np.arange(-16.0, 16.1, 2.0))
_FIT_SIDE = tuple(float(a) for a in np.round(np.arange(-0.05, 0.0501, 0.005), 3))
_FIT_FORWARD = (0.0, 0.01, 0.02, 0.03)
_FIT_MARGIN = 0.009  # just under the 1 cm bear_release_pose leaves behind the bear: no shift off a back
_FIT_MIN_ROOM = 0.003  # m of room all round the bear's box that a fit must leave
_RAY_ABOVE = 0.05            # seat ray starts this far above the sitting position


@dataclass(frozen=True)
class SeatingPlan:
    """Whether and how NAO can put the bear on the seat.

    Attributes
    ----------
    feasible : bool
    reason : str
        ``""`` when feasible; otherwise one of the ``REASON_*`` constants, possibly followed by
        details in parentheses.
    stance : (3,) float64 or None
        ``(x, y, yaw)`` of NAO's base (the ground point between its feet) where it places the bear,
        world; NAO faces the chair (yaw = sitting yaw + pi). Its soles are :data:`FEET_MARGIN`
        clear of the chair's footprint; its walking disc may overlap it: walk there with
        :func:`plan_approach`.
    pre_stance : (3,) float64 or None
        Where the final step to the stance begins (same heading, behind it): the nearest pose
        whose walking disc is clear of the chair's footprint, the ``obstacles`` and the bounds, as
        :func:`plan_approach` finds it for the same obstacles; equal to :attr:`stance` when no
        step is needed.
    T_world_bear : (4, 4) float64 or None
        Where NAO lets go of the bear: origin at its bottom centre, 1 or 3 cm above the seat
        top (:attr:`posture` ``["release_height"]``), x the way it faces, z up; at the sitting
        position's xy facing the sitting yaw, or squared up between armrests (up to 16 deg, 5 cm
        sideways, 3 cm forward; see :func:`plan_seating`). Set whenever the seat was found,
        even if the plan is infeasible (then 1 cm above the seat).
    trajectory : (n, 13) float64 or None
        Whole-body configurations from the carry posture to the bear on the seat, columns
        :attr:`joint_names`, radians; the base stays at :attr:`stance`.
    joint_names : tuple of str
        :data:`WHOLE_BODY_JOINTS`.
    min_clearance : float
        Smallest distance from NAO's body (hands excluded, they touch the bear) to the chair over
        the motion, metres (conservative by up to ~6 mm below 2 cm; above 2 cm a lower bound that
        may be up to ~1.2 cm lower still); ``nan`` without a motion.
    bear_positions : (n, 3) float64 or None
        The bear's origin at each configuration of :attr:`trajectory`, world.
    posture : dict
        ``{"crouch": m, "lean": rad, "hip_shift": m}`` of the place posture (see
        :meth:`Nao.leg_posture`), ``"grip"``: the right hand's point ``[x, y, z]`` in the bear
        frame, metres, and ``"release_height"``: the bear's bottom above the seat top when let
        go, metres; empty when infeasible.
    planning_time : float
        Seconds.
    """

    feasible: bool
    reason: str
    stance: np.ndarray | None = None
    pre_stance: np.ndarray | None = None
    T_world_bear: np.ndarray | None = None
    trajectory: np.ndarray | None = None
    joint_names: tuple[str, ...] = WHOLE_BODY_JOINTS
    min_clearance: float = float("nan")
    bear_positions: np.ndarray | None = None
    posture: dict = field(default_factory=dict)
    planning_time: float = 0.0


def _surface_samples(tri: np.ndarray, spacing: float) -> np.ndarray:
    """Centroids of the triangles of a longest-edge bisection of ``tri (n, 3, 3)`` down to edges
    of at most ``spacing``: every surface point lies within ``0.58 spacing`` of one."""
    done = []
    while len(tri):
        e = np.stack([np.linalg.norm(tri[:, (i + 1) % 3] - tri[:, i], axis=1) for i in range(3)], 1)
        longest = e.argmax(axis=1)
        small = e.max(axis=1) <= spacing
        done.append(tri[small].mean(axis=1))
        big = tri[~small]
        k = longest[~small]
        # Rotate each triangle so that its longest edge runs from vertex 0 to vertex 1.
        rows = np.arange(len(big))[:, None]
        big = big[rows, (k[:, None] + np.arange(3)) % 3]
        mid = (big[:, 0] + big[:, 1]) / 2
        tri = np.concatenate([np.stack([big[:, 0], mid, big[:, 2]], 1), np.stack([mid, big[:, 1], big[:, 2]], 1)])
    return np.vstack(done) if done else np.zeros((0, 3))


class _ChairModel:
    """The frame-free part of :class:`_Chair`, in the frame of the mesh it was built from: surface
    samples in k-d trees (fine and coarse) and the mesh for ray casting."""

    SPACING = 0.005
    COARSE_SPACING = 0.02
    MAX_SAMPLES = 1_500_000

    def __init__(self, mesh: trimesh.Trimesh) -> None:
        self.mesh = trimesh.Trimesh(vertices=np.array(mesh.vertices, dtype=np.float64),
                                    faces=np.array(mesh.faces, dtype=np.int64), process=False)
        self.faces_key = hash(self.mesh.faces.tobytes())
        tri = np.asarray(self.mesh.triangles, dtype=np.float64)
        spacing = self.SPACING
        # Bisection roughly produces 4 area / spacing^2 triangles: grow the spacing (and with it
        # the error bound) for very large surfaces rather than run out of memory.
        while 4.0 * self.mesh.area / spacing ** 2 > self.MAX_SAMPLES:
            spacing *= 1.25
        self.spacing = spacing
        coarse_spacing = max(self.COARSE_SPACING, spacing)
        self.coarse = np.vstack([_surface_samples(tri, coarse_spacing), self.mesh.vertices])
        self.coarse_error = 0.58 * coarse_spacing
        self.coarse_tree = cKDTree(self.coarse)
        # The fine samples include the coarse ones, so a fine distance never exceeds the coarse.
        self.samples = np.vstack([_surface_samples(tri, spacing), self.coarse])
        self.sample_error = 0.58 * spacing
        self.tree = cKDTree(self.samples)
        self.lo, self.hi = self.mesh.bounds

    def rigid_transform_to(self, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray | None:
        """The rigid transform ``T`` (4, 4) with ``vertices = T @ own vertices`` (same faces), or None."""
        V0 = self.mesh.vertices
        if vertices.shape != V0.shape or faces.shape != self.mesh.faces.shape:
            return None
        if hash(np.ascontiguousarray(faces, dtype=np.int64).tobytes()) != self.faces_key:
            return None
        c0, c1 = V0.mean(axis=0), vertices.mean(axis=0)
        H = (V0 - c0).T @ (vertices - c1)
        U, _, Vt = np.linalg.svd(H)
        D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0])
        R = Vt.T @ D @ U.T
        t = c1 - R @ c0
        scale = max(1.0, float(np.abs(vertices).max()))
        if np.abs(V0 @ R.T + t - vertices).max() > 1e-9 * scale:
            return None
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, t
        return T

    GRID_SPACING = 0.01
    GRID_MARGIN = 0.12
    GRID_RANGE = 0.09

    def distance_grid(self) -> tuple[np.ndarray, float, np.ndarray]:
        """``(origin (3,), spacing, d (nx, ny, nz))``: the fine-sample distance at the nodes of a
        1 cm grid over the mesh's box grown by 12 cm (``inf`` beyond 9 cm), model frame, built on
        first use. A point's own distance is at least its nearest node's minus half a cell
        diagonal, which clears most of a whole-body screening without a k-d tree query."""
        if getattr(self, "_grid", None) is None:
            g, m = self.GRID_SPACING, self.GRID_MARGIN
            origin = self.lo - m
            n = np.ceil((self.hi + m - origin) / g).astype(int) + 1
            axes = [origin[i] + g * np.arange(n[i]) for i in range(3)]
            nodes = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
            d, _ = self.tree.query(nodes, k=1, distance_upper_bound=self.GRID_RANGE)
            self._grid = (origin, g, d.reshape(tuple(n)))
        return self._grid


_CHAIR_MODELS: list[_ChairModel] = []   # most recent first
_CHAIR_MODELS_MAX = 4


def _chair_model(mesh: trimesh.Trimesh) -> tuple[_ChairModel, np.ndarray]:
    """A :class:`_ChairModel` of ``mesh`` and the transform from its frame to the mesh's: the
    accessibility search asks about the same chair in many poses, and the surface sampling costs
    more than the rest of a seating check."""
    V = np.asarray(mesh.vertices, dtype=np.float64)
    F = np.asarray(mesh.faces)
    for k, model in enumerate(_CHAIR_MODELS):
        T = model.rigid_transform_to(V, F)
        if T is not None:
            _CHAIR_MODELS.insert(0, _CHAIR_MODELS.pop(k))
            return model, T
    model = _ChairModel(mesh)
    _CHAIR_MODELS.insert(0, model)
    del _CHAIR_MODELS[_CHAIR_MODELS_MAX:]
    return model, np.eye(4)


class _Chair:
    """The chair for collision queries: surface samples in a k-d tree, so that a query costs the
    same for a 100-face box chair and a 100 000-face scan.

    The surface is split by longest-edge bisection until no edge is longer than ``spacing``; the
    samples are the small triangles' centroids (plus the mesh vertices), so every surface point
    lies within ``0.58 spacing`` of a sample (two thirds of the longest median). A coarse sampling
    (2 cm) prunes the queries. The samples live in the frame of the first mesh of the same chair
    seen (:func:`_chair_model`); queries are moved into it.
    """

    def __init__(self, mesh: trimesh.Trimesh) -> None:
        self.model, T = _chair_model(mesh)
        self.R, self.t = T[:3, :3].copy(), T[:3, 3].copy()     # model frame -> world
        self.sample_error = self.model.sample_error
        self.footprint = footprint_polygon(mesh)

    def _local(self, P: np.ndarray) -> np.ndarray:
        return (P - self.t) @ self.R

    def seat_top(self, xy: np.ndarray, z_from: float) -> float | None:
        """Height of the first upward-facing surface straight below ``(xy, z_from)``."""
        m = self.model.mesh
        origin = self._local(np.array([[xy[0], xy[1], z_from]]))
        direction = (np.array([[0.0, 0.0, -1.0]])) @ self.R
        locs, _, tri = m.ray.intersects_location(origin, direction, multiple_hits=True)
        if len(locs) == 0:
            return None
        z = locs @ self.R[2] + self.t[2]
        k = int(np.argmax(z))
        # Winding of a scanned or generated mesh is not trusted: any near-horizontal face will do.
        if abs(self.R[2] @ m.face_normals[tri[k]]) < 0.5:
            return None
        return float(z[k])

    def capsule_clearance(self, capsules: Sequence[Capsule], skip: tuple[str, ...] = (),
                          horizon: float = 0.10, exact_below: float = 0.02) -> tuple[float, str]:
        """Smallest conservative clearance of the capsules to the chair, metres, and its part.

        Exact up to the sampling (surface samples within ``sample_error`` of every surface point,
        axis samples 5 mm apart), which can only lower it, when it is below ``exact_below``;
        beyond, it may be reported lower by up to the coarse sampling error (~1.2 cm), and
        clearances beyond ``horizon`` are reported as lower bounds. Whether it is negative does
        not depend on the coarse pruning."""
        model = self.model
        step = 0.005
        err = model.sample_error + step / 2
        kept = [c for c in capsules if not c.name.startswith(skip)]
        if not kept:
            return float("inf"), ""
        radii = [(c.name, c.radius) for c in kept]
        P0 = np.array([c.p0 for c in kept])
        D = np.array([c.p1 for c in kept]) - P0
        n = np.maximum(2, np.ceil(np.linalg.norm(D, axis=1) / step).astype(int) + 1)
        who = np.repeat(np.arange(len(kept)), n)
        start = np.cumsum(n) - n
        t = (np.arange(len(who)) - start[who]) / (n[who] - 1)
        pts = self._local(P0[who] + t[:, None] * D[who])
        r = np.array([x[1] for x in radii])[who]
        H = horizon + err
        # Far from the chair's box the box distance is a valid lower bound and cheaper.
        gap = np.linalg.norm(np.maximum(0.0, np.maximum(model.lo - pts, pts - model.hi)), axis=1)
        clear = gap - err - r
        near = np.flatnonzero(gap < horizon)
        if len(near):
            # Coarse distances bound the fine one: d_fine <= d_coarse (the coarse samples are
            # fine samples too) and d_fine >= d_true >= d_coarse - coarse error.
            dc, _ = model.coarse_tree.query(pts[near], k=1, distance_upper_bound=H + model.coarse_error)
            rn = r[near]
            lb = np.minimum(dc - model.coarse_error, H) - err - rn
            ub = np.minimum(dc, H) - err - rn
            U = min(float(ub.min()), float(clear[gap >= horizon].min()) if (gap >= horizon).any() else np.inf)
            clear[near] = lb
            # Only points that could hold the minimum, and only when it matters, are refined.
            ref = near[(lb <= U) & (lb < exact_below)]
            if len(ref):
                bound = min(H, exact_below + err + float(r[ref].max()))
                df, _ = model.tree.query(pts[ref], k=1, distance_upper_bound=bound)
                clear[ref] = np.maximum(clear[ref], np.minimum(df, bound) - err - r[ref])
        k = int(np.argmin(clear))
        return float(clear[k]), radii[who[k]][0]

    def capsules_hit(self, P0: np.ndarray, P1: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Whether each of ``n`` bodies of ``k`` capsules touches the chair.

        ``P0, P1 (n, k, 3)`` are the capsules' segment ends (world, metres), ``radii (k,)``.
        Returns ``(hit (n,), part (n,))``: the same verdict as ``capsule_clearance(...)[0] < 0``
        (axis samples 5 mm apart, a point touches when its fine-sample distance is below its
        radius plus the sampling error) and the index of the capsule with the smallest clearance
        (-1: none touches; for a sure hit, judged on the distance grid, the deepest part there).
        """
        model = self.model
        n, k = P0.shape[:2]
        hit = np.zeros(n, dtype=bool)
        part = np.full(n, -1)
        if n == 0 or k == 0:
            return hit, part
        step = 0.005
        err = model.sample_error + step / 2
        D = P1 - P0
        m = np.maximum(2, np.ceil(np.linalg.norm(D, axis=2).max(axis=0) / step).astype(int) + 1)   # (k,)
        who = np.repeat(np.arange(k), m)
        t = (np.arange(len(who)) - (np.cumsum(m) - m)[who]) / (m[who] - 1)
        pts = self._local(P0[:, who] + t[None, :, None] * D[:, who])                               # (n, q, 3)
        need = (err + np.asarray(radii, dtype=np.float64))[who]                                    # (q,)
        origin, g, grid = model.distance_grid()
        idx = np.rint((pts - origin) / g).astype(int)
        inside = ((idx >= 0) & (idx < np.array(grid.shape))).all(axis=2)
        idx = np.where(inside[..., None], idx, 0)
        node = np.where(inside, grid[idx[..., 0], idx[..., 1], idx[..., 2]], np.inf)
        half_diag = g * math.sqrt(3) / 2
        # A point's distance is within half a cell diagonal of its node's: a node that far
        # inside the capsule's reach settles a hit, one that far outside a miss; only the rest
        # are asked of the k-d tree, and only on bodies not already settled.
        sure = node + half_diag < need[None]
        settled = sure.any(axis=1)
        ci, qi = np.nonzero((node - half_diag < need[None]) & ~sure & ~settled[:, None])
        d, _ = model.tree.query(pts[ci, qi], k=1, distance_upper_bound=float(need.max())) if len(ci) else (
            np.zeros(0), None)
        sc, sq = np.nonzero(sure)
        ci = np.concatenate([ci, sc])
        qi = np.concatenate([qi, sq])
        clear = np.concatenate([d - need[qi[:len(d)]], node[sc, sq] - need[sq]])
        touch = clear < 0
        if not touch.any():
            return hit, part
        ci, qi, clear = ci[touch], qi[touch], clear[touch]
        order = np.lexsort((clear, ci))
        first = order[np.r_[True, ci[order][1:] != ci[order][:-1]]]
        hit[ci[first]] = True
        part[ci[first]] = who[qi[first]]
        return hit, part

    def box_hits(self, T_world_box: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
        """Whether chair surface samples lie inside the box ``[lo, hi]`` of frame ``T_world_box``
        (a surface crossing the box leaves samples inside unless the box is thinner than the
        sample spacing there)."""
        model = self.model
        R = self.R.T @ T_world_box[:3, :3]
        o = self._local(T_world_box[:3, 3])
        # Every fine sample is within the coarse error of a coarse sample: none of those in the
        # box grown by it, no fine sample in the box.
        for samples, tree, grow in ((model.coarse, model.coarse_tree, model.coarse_error),
                                    (model.samples, model.tree, 0.0)):
            l, h = lo - grow, hi + grow
            centre = R @ ((l + h) / 2) + o
            idx = tree.query_ball_point(centre, float(np.linalg.norm(h - l) / 2) + 1e-9)
            if not idx:
                return False
            local = (samples[idx] - o) @ R
            if not ((local >= l) & (local <= h)).all(axis=1).any():
                return False
        return True


def _as_chair(mesh: Any) -> trimesh.Trimesh:
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError("chair_mesh must be a trimesh.Trimesh with faces (world frame)")
    if not np.isfinite(np.asarray(mesh.vertices)).all():
        raise InputError("chair_mesh has NaN or inf vertices")
    return mesh


def _infeasible(reason: str, t0: float, **kw) -> SeatingPlan:
    return SeatingPlan(False, reason, planning_time=time.perf_counter() - t0, **kw)


def plan_seating(sitting_position: Any, sitting_yaw: Any, chair_mesh: Any, bear_size: Any, *,
                 obstacles: Any = (), bounds: Any = None, seed: int = 0, grips: Any = None) -> SeatingPlan:
    """Check whether NAO can put the bear on the seat, and plan the stance, posture and motion.

    1. **Target.** A ray straight down from 5 cm above ``sitting_position`` finds the seat top (the
       first near-horizontal surface of the chair below); the bear's bottom centre goes 1 cm above
       it at the sitting position's xy, the bear facing ``sitting_yaw``. Its bounding box (the
       bottom 4 cm above the seat top excepted: contact with an uneven seat is allowed) must be
       clear of the chair there; if it is not, the smallest correction that clears it is taken:
       turned by up to 16 deg, shifted sideways by up to 5 cm and forward by up to 3 cm (a person
       squares a toy up between armrests the same way).
    2. **Grip and release.** NAO holds the bear between its palms, facing each other: by
       default at its sides, hand points at bear-frame ``(0, +-(width/2 + 1 cm), g height)`` with
       ``g = 0.45``, or at the ``grips`` given; it lets go with the
       bear's bottom 1 or 3 cm above the seat top. The combinations are tried lowest release
       first, grips in the order given; higher ones keep the hands and arms over an armchair's
       armrests.
    3. **Stance.** NAO stands in front of the bear along its facing direction, facing it (yaw =
       bear yaw + pi), 1 cm steps of distance and lateral offsets of 0, +-2, +-4 cm. NAO reaches
       the stance by a short straight final step (:func:`plan_approach`), so only its real feet
       and body matter near the chair: the soles (:meth:`Nao.feet_polygons`) must be
       :data:`FEET_MARGIN` (1 cm) clear of the chair's footprint (:func:`footprint_polygon` of
       ``chair_mesh``), the body clear of the chair itself (4. and 5.); the walking disc
       (:data:`FOOTPRINT_RADIUS`) must stay inside ``bounds`` and clear of the other
       ``obstacles``. There must also be a final step: backing off along -heading, a pre-stance
       within :data:`FINAL_STEP_MAX` whose disc clears the chair's footprint and the obstacles
       inside the bounds, and on the way the soles 1 cm off the footprint and the disc clear of
       the obstacles (:attr:`SeatingPlan.pre_stance`).
    4. **Posture.** Crouch 0-8 cm, torso lean 0-50 deg and hips 0-4 cm behind the ankles (soles
       flat, legs within limits; :meth:`Nao.leg_posture`), arms by IK. Candidates go from the
       most upright (then least crouched, least shifted, least offset sideways, hands closest to
       their targets), the best 600 of them are tried: the hands must reach within 1 cm, the
       centre of mass (:meth:`Nao.center_of_mass`, the bear's weight neglected) stay 1 cm inside
       the support polygon of the soles, and the whole body, hands included, be clear of the
       chair.
    5. **Motion.** In the carry posture (standing straight, the bear 0.14-0.18 m ahead of the
       torso, hands at chest height or raised up to 16 cm) the bear's box must be clear of the
       chair at the stance and all along the final step, and the body clear of the chair at the
       stance. From there the bear moves on a straight line to the lowest point above its
       release point (at least 2 cm up) that the line reaches clear of the chair, and then
       straight down, checked every centimetre, while the posture is interpolated to the place
       posture:
       at every step the arms must reach (IK near the previous step), the body must be clear of
       the chair and balanced, and the bear's box clear of the chair (its bottom 4 cm above the
       seat top excepted during the last 2 cm of the descent).

    Parameters
    ----------
    sitting_position : (3,) array_like
        From the sitting imagination, world, metres: a point above the seat.
    sitting_yaw : float
        The heading a sitter faces, radians, 0 = +x.
    chair_mesh : trimesh.Trimesh
        The chair in the world frame (upright on the table).
    bear_size : (3,) array_like
        ``(depth, width, height)`` of the bear's bounding box in its frame (x in
        ``[-depth/2, depth/2]``, y in ``[-width/2, width/2]``, z in ``[0, height]``), metres.
    obstacles : sequence of (k, 2) array_like
        Convex xy polygons on the table, world (as for :func:`plan_walk`).
    bounds : ((xmin, ymin), (xmax, ymax)) or None
        The walkable area; None: unbounded.
    seed : int
        Accepted for symmetry with the planners; the search is a deterministic grid.
    grips : sequence of (x, y, z), optional
        Where NAO may hold the bear, tried in order: its hand points at ``(x, -y, z)`` (left
        hand) and ``(x, y, z)`` (right hand), bear frame, metres, ``y > 0`` (e.g.
        :meth:`chairprep.robots.bear.TeddyBear.grips`, which adds grips higher on its sides and
        at its head). Default: the sides of the bounding box at 45 % of its height.

    Returns
    -------
    SeatingPlan
        Infeasibility is a result, not an exception: see :attr:`SeatingPlan.reason`.
    """
    t0 = time.perf_counter()
    sp = _finite_array(sitting_position, (3,), "sitting_position")
    yaw = _finite_float(sitting_yaw, "sitting_yaw")
    mesh = _as_chair(chair_mesh)
    size = _finite_array(bear_size, (3,), "bear_size")
    if (size <= 0).any():
        raise InputError(f"bear_size must be positive, got {size.tolist()}")
    obs = _as_obstacles(obstacles)
    b = None if bounds is None else _as_bounds(bounds)
    _seed(seed)
    depth, width, height = size
    if grips is None:
        grip_points = [np.array([0.0, width / 2 + _HAND_GAP, g * height]) for g in _GRIP_HEIGHTS]
    else:
        try:
            grip_points = [np.array(g, dtype=np.float64) for g in grips]
        except (TypeError, ValueError) as e:
            raise InputError("grips must be a sequence of (x, y, z) hand points") from e
        if not grip_points or any(g.shape != (3,) or not np.isfinite(g).all() or g[1] <= 0 for g in grip_points):
            raise InputError("grips must be a non-empty sequence of finite (x, y, z) hand points with y > 0")

    chair = _Chair(mesh)
    top = chair.seat_top(sp[:2], sp[2] + _RAY_ABOVE)
    if top is None or top < 0.02:
        return _infeasible(REASON_NOT_ABOVE_SEAT, t0)
    T_seat = np.eye(4)
    T_seat[:3, :3] = _rz(yaw)
    T_seat[:3, 3] = [sp[0], sp[1], top + _SEAT_CLEARANCE]
    fitted = _fit_bear(chair, T_seat, size)
    if fitted is None:
        return _infeasible(REASON_BEAR_COLLISION + " (at the seat: its box meets the chair even turned by up to "
                           f"{max(_FIT_YAWS):.0f} deg, shifted sideways by up to {max(_FIT_SIDE) * 100:.0f} cm "
                           f"and forward by up to {max(_FIT_FORWARD) * 100:.0f} cm)", t0,
                           T_world_bear=_readonly(T_seat))
    T_bear, top = fitted
    yaw_b = math.atan2(T_bear[1, 0], T_bear[0, 0])
    fwd = np.array([math.cos(yaw_b), math.sin(yaw_b)])
    left = np.array([-fwd[1], fwd[0]])
    yaw_nao = float(_wrap(yaw_b + math.pi))
    palms_bear = {"L": np.array([0.0, 1.0, 0.0]), "R": np.array([0.0, -1.0, 0.0])}

    # --- stances -------------------------------------------------------------------------------
    dists = np.round(np.arange(depth / 2 + 0.05, 0.60, 0.01), 4)
    laterals = np.array([0.0, 0.02, -0.02, 0.04, -0.04])
    Dg, Lg = np.meshgrid(dists, laterals, indexing="ij")
    Dg, Lg = Dg.ravel(), Lg.ravel()
    xy = T_bear[:2, 3] + Dg[:, None] * fwd + Lg[:, None] * left
    cand = np.column_stack([xy, np.full(len(xy), yaw_nao)])
    fp = chair.footprint
    # The walking disc is for travelling: the stance is reached by a short straight final step
    # (plan_approach), so here only the soles must keep off the chair's footprint (and the body
    # off the chair itself, below); the disc must still be clear of the other obstacles and
    # inside the bounds, and a pre-stance must exist from which the final step is clear.
    disc_ok = _disc_valid(xy, obs, b, FOOTPRINT_RADIUS)
    feet_ok = _feet_clearance(cand, fp) >= FEET_MARGIN
    ok = disc_ok & feet_ok
    back = np.full(len(xy), np.nan)
    status = np.zeros(len(xy), dtype=int)
    if ok.any():
        back[ok], status[ok], _ = _final_steps(cand[ok], fp, obs, b, FOOTPRINT_RADIUS, FEET_MARGIN)
        ok &= status == 0
    if not ok.any():
        if b is not None and _disc_violations(xy, [], b, FOOTPRINT_RADIUS)[0].all():
            detail = "every stance within 0.6 m of the bear leaves the walkable bounds"
        elif not (disc_ok & feet_ok).any():
            detail = ("the obstacles, the bounds or, for NAO's feet, the chair's footprint block every stance "
                      "within 0.6 m of the bear")
        else:
            detail = ("no final step reaches a stance within 0.6 m of the bear: backing off, NAO's walking disc "
                      "does not clear the chair, the obstacles and the bounds")
        return _infeasible(REASON_NO_CLEAR_STANCE + f" ({detail})", t0, T_world_bear=_readonly(T_bear))
    stances = cand[ok]
    back_s = back[ok]
    dist_s = Dg[ok]
    nearest = f"the nearest clear stance is {dist_s.min():.2f} m from the bear"
    lat_s = Lg[ok]

    # --- grips, release heights, postures, motion ---------------------------------------------
    table = _posture_table()
    # Whether the body without its arms (trunk, head, legs) touches the chair, per stance and
    # posture: the same for every grip. -2 unknown, -1 clear, else the index of the part.
    trunk = np.full((len(stances), len(table.Q)), -2)
    best = (-1, "")
    for lift in _RELEASE_HEIGHTS:
        T_rel = T_bear.copy()
        T_rel[2, 3] = top + lift
        for g in grip_points:
            # NAO faces the bear, so its left hand holds the bear's -y side.
            hands_bear = {"L": g * [1.0, -1.0, 1.0], "R": g.copy()}
            out = _try_grip(stances, back_s, dist_s, lat_s, T_rel, top, hands_bear, palms_bear, size, chair, table,
                            trunk, yaw_nao)
            if isinstance(out, tuple) and len(out) == 2:
                if out[0] > best[0]:
                    best = out
                continue
            i, j, traj, bear_pos, min_clear = out
            base = stances[i]
            pre = base.copy()
            pre[:2] -= back_s[i] * np.array([math.cos(base[2]), math.sin(base[2])])
            return SeatingPlan(True, "", stance=_readonly(base), pre_stance=_readonly(pre),
                               T_world_bear=_readonly(T_rel), trajectory=_readonly(traj),
                               min_clearance=float(min_clear), bear_positions=_readonly(bear_pos),
                               posture={"crouch": float(table.C[j]), "lean": float(table.P[j]),
                                        "hip_shift": float(table.H[j]), "grip": g.tolist(),
                                        "release_height": float(lift)},
                               planning_time=time.perf_counter() - t0)
    stage, detail = best
    if stage >= 3:
        reason = detail
    elif stage == 2:
        reason = REASON_BODY_COLLISION + f" (its {detail} at every stance that reaches the seat)"
    elif stage == 1:
        reason = REASON_BALANCE + f" (its centre of mass would leave its feet; {nearest})"
    else:
        reason = REASON_CANNOT_REACH + f" ({nearest})"
    return _infeasible(reason, t0, T_world_bear=_readonly(T_bear))


def _try_grip(stances, back_s, dist_s, lat_s, T_rel, top, hands_bear, palms_bear, size, chair, table, trunk,
              yaw_nao):
    """One grip and release height of :func:`plan_seating`: the first stance and posture, in
    order of preference, whose place posture and placing motion pass. Returns ``(i, j,
    trajectory, bear positions, min clearance)`` or ``(stage, detail)``: stage 0 nothing
    reaches, 1 reached but unbalanced, 2 balanced but touching the chair (detail: the part met
    most often), 3 a motion failed (detail: its reason)."""
    targets, palms = _bear_hand_targets(T_rel, hands_bear, palms_bear)
    Rn = _rz(yaw_nao)
    reach = np.ones((len(stances), len(table.Q)), dtype=bool)
    shortfall = np.zeros(reach.shape)
    for s in "LR":
        tgt_b = (targets[s] - np.column_stack([stances[:, :2], np.zeros(len(stances))])) @ Rn   # (ns, 3)
        dist = np.linalg.norm(tgt_b[:, None, :] - table.shoulders[s][None], axis=2)
        reach &= (dist >= NAO.reach_min - 0.01) & (dist <= NAO.reach_max + 0.01)
        shortfall += np.maximum(0.0, dist - NAO.reach_max) + np.maximum(0.0, NAO.reach_min - dist)
    if not reach.any():
        return 0, ""
    si, pj = np.nonzero(reach)
    # Prefer upright postures, then little crouch, no side offset and hands right on target
    # (radians of lean per metre: a 5 mm miss weighs like 3 degrees of lean).
    cost = (table.P[pj] + 3.0 * table.C[pj] + 2.0 * np.abs(table.H[pj]) + 2.0 * np.abs(lat_s[si])
            + 10.0 * shortfall[si, pj])
    order = np.lexsort((dist_s[si], cost))[:_MAX_CANDIDATES]
    stage, parts, motion_reason, attempts = 0, {}, "", 0
    carry_cache: dict[int, Any] = {}
    c, s_ = math.cos(yaw_nao), math.sin(yaw_nao)
    Rb = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    # Screened a chunk at a time, in order: a feasible seating is usually among the first.
    for c0 in range(0, len(order), _SCREEN_CHUNK):
        I, J = si[order[c0:c0 + _SCREEN_CHUNK]], pj[order[c0:c0 + _SCREEN_CHUNK]]
        base = stances[I]
        R_t = Rb @ table.T_tb[J, :3, :3]                                              # (n, 3, 3)
        o_t = table.T_tb[J, :3, 3] @ Rb.T + np.column_stack([base[:, :2], np.zeros(len(I))])
        q, ok = {}, np.ones(len(I), dtype=bool)
        for s in "LR":
            p_t = np.einsum("nji,nj->ni", R_t, targets[s] - o_t)
            palm_t = np.einsum("nji,j->ni", R_t, palms[s])
            q[s], ok_s = NAO._ik_batch(s, p_t, palm_t, 0.01)
            ok &= ok_s
        if not ok.any():
            continue
        stage = max(stage, 1)
        ok[ok] = _balanced_batch(table, J[ok], q["L"][ok], q["R"][ok])
        if not ok.any():
            continue
        stage = max(stage, 2)
        k = np.flatnonzero(ok)
        unknown = k[trunk[I[k], J[k]] == -2]
        if len(unknown):
            P0, P1 = _to_world(table.trunk[J[unknown]], base[unknown], Rb)
            hit, part = chair.capsules_hit(P0, P1, table.trunk_radii)
            trunk[I[unknown], J[unknown]] = np.where(hit, part, -1)
        tpart = trunk[I[k], J[k]]
        for p in tpart[tpart >= 0]:
            parts[table.trunk_names[p]] = parts.get(table.trunk_names[p], 0) + 1
        k = k[tpart < 0]
        if len(k) == 0:
            continue
        P0, P1 = _arm_capsules(q["L"][k], q["R"][k], R_t[k], o_t[k])
        hit, part = chair.capsules_hit(P0, P1, _ARM_RADII)
        for p in part[hit]:
            parts[_ARM_NAMES[p]] = parts.get(_ARM_NAMES[p], 0) + 1
        for n in k[~hit]:
            stage = 3
            i, j = int(I[n]), int(J[n])
            if i not in carry_cache:
                carry_cache[i] = _carry(stances[i], back_s[i], T_rel, hands_bear, palms_bear, size, chair)
            carry = carry_cache[i]
            motion = carry if isinstance(carry, str) else _motion(
                stances[i], carry, (table.C[j], table.P[j], table.H[j]), T_rel, top, hands_bear, palms_bear, size,
                chair)
            if isinstance(motion, str):
                motion_reason = motion
                attempts += 1
                if attempts >= _MAX_MOTIONS:
                    return 3, motion_reason
                continue
            return (i, j) + tuple(motion)
    if stage >= 3:
        return 3, motion_reason
    if stage == 2:
        return 2, max(parts, key=parts.get) if parts else ""
    return stage, ""


def _fit_bear(chair: _Chair, T_seat: np.ndarray, size: np.ndarray):
    """The bear's pose at the seat, ``(T_world_bear, seat top)``: ``T_seat`` or a correction of
    it (turns ``_FIT_YAWS``, sideways ``_FIT_SIDE`` and forward ``_FIT_FORWARD`` shifts) that
    leaves no chair surface sample in its box above the seat zone (:meth:`_Chair.box_hits`'
    test, for every correction at once) that leaves ``_FIT_MIN_ROOM`` (3 mm) around the box, the
    least shifted forward, then the one with the most room (up to 9 mm), then the least
    correction (4 deg weighing like 1 cm); None when none is clear. The seat top is looked up again under a shifted bear."""
    top0 = T_seat[2, 3] - _SEAT_CLEARANCE
    half = np.array([size[0] / 2, size[1] / 2])
    z_lo, z_hi = top0 + _SEAT_ZONE, top0 + _SEAT_CLEARANCE + size[2]
    model = chair.model
    o = T_seat[:3, 3]
    reach = float(np.hypot(*half)) + max(_FIT_SIDE) + max(_FIT_FORWARD) + 0.01
    idx = model.tree.query_ball_point(chair._local(o), reach)
    pts = model.samples[idx] @ chair.R.T + chair.t
    pts = pts[(pts[:, 2] > z_lo) & (pts[:, 2] < z_hi)]
    yaw0 = math.atan2(T_seat[1, 0], T_seat[0, 0])
    side = np.array(_FIT_SIDE)
    fwd = np.array(_FIT_FORWARD)
    options = []
    for dyaw in _FIT_YAWS:
        a = yaw0 + math.radians(dyaw)
        c, s = math.cos(a), math.sin(a)
        rel = pts[:, :2] - o[:2]
        lx, ly = rel @ [c, s], rel @ [-s, c]
        near = (np.abs(lx) < half[0] + max(_FIT_FORWARD) + _FIT_MARGIN) & \
            (np.abs(ly) < half[1] + max(_FIT_SIDE) + _FIT_MARGIN)
        lx, ly = lx[near], ly[near]
        # How far the nearest sample is outside the box for each shift (the larger of its x and
        # y distances to the box's sides; <= 0 inside), capped where it no longer matters.
        margin = np.full((len(fwd), len(side)), _FIT_MARGIN)
        for k in range(0, len(lx), 4096):
            ex = np.abs(lx[k:k + 4096, None] - fwd[None]) - half[0]                   # (m, F)
            ey = np.abs(ly[k:k + 4096, None] - side[None]) - half[1]                  # (m, S)
            margin = np.minimum(margin, np.maximum(ex[:, :, None], ey[:, None, :]).min(axis=0))
        for fi, si in zip(*np.nonzero(margin > 0)):
            cost = abs(dyaw) / 4.0 + abs(side[si]) / 0.01 + fwd[fi] / 0.01
            options.append((-margin[fi, si], cost, a, side[si], fwd[fi]))
    # Some room all round; then no further off the back than needed (room sought first pushed
    # bears off slanted backs, whose tops come nearer than the 1 cm left behind them, and a bear
    # 4 cm in front of a back does not lean on it); then the most room (up to 9 mm), then the
    # least correction.
    options.sort(key=lambda t: (-t[0] < _FIT_MIN_ROOM, t[4], t[0], t[1]))
    for _, _, a, sd, fw in options:
        T = T_seat.copy()
        T[:3, :3] = _rz(a)
        T[:2, 3] += fw * np.array([math.cos(a), math.sin(a)]) + sd * np.array([-math.sin(a), math.cos(a)])
        top = top0
        if sd or fw:
            top = chair.seat_top(T[:2, 3], top0 + _RAY_ABOVE)
            if top is None:
                continue
            T[2, 3] = top + _SEAT_CLEARANCE
            # Where the seat is higher or lower the box moves with it: checked again there.
            if abs(top - top0) > 0.005 and chair.box_hits(T, *_box_lo_hi(size, _SEAT_ZONE - _SEAT_CLEARANCE)):
                continue
        return T, top
    return None


class _PostureTable:
    """The place postures of :func:`plan_seating` (crouch ``C``, lean ``P``, hip shift ``H``, leg
    angles ``Q`` within the limits) with everything about them that does not depend on the arms,
    in the base frame: the torso ``T_tb``, the shoulders, the trunk and leg capsules and their
    share of the centre of mass."""

    def __init__(self) -> None:
        crouches = np.arange(0.0, 0.081, 0.01)
        leans = np.deg2rad(np.arange(0.0, 50.1, 2.5))
        # Hips behind the ankles balance a forward lean, as a person reaching over a table does.
        shifts = np.array(_HIP_SHIFTS)
        C, P, H = (a.ravel() for a in np.meshgrid(crouches, leans, shifts, indexing="ij"))
        Q = NAO.leg_posture(C, P, H)
        lo, hi = _limits_of(LEG_JOINTS)
        okp = np.isfinite(Q).all(axis=1) & ((Q >= lo) & (Q <= hi)).all(axis=1)
        self.C, self.P, self.H, self.Q = C[okp], P[okp], H[okp], Q[okp]
        zero = np.zeros(3)
        zarm = np.zeros(5)
        self.T_tb = np.stack([NAO._leg_chain(zero, q)[3] for q in self.Q])
        self.shoulders = {s: self.T_tb[:, :3, :3] @ (NAO.shoulder * [1, _SY[s], 1]) + self.T_tb[:, :3, 3] for s in "LR"}
        caps = [[c for c in NAO._capsules(zero, q, zarm, zarm) if not c.name.startswith(_ARM_PARTS)] for q in self.Q]
        self.trunk_names = tuple(c.name for c in caps[0])
        self.trunk_radii = np.array([c.radius for c in caps[0]])
        self.trunk = np.stack([[np.stack([c.p0, c.p1]) for c in cs] for cs in caps])   # (np, k, 2, 3)
        # Mass times centre of mass of everything but the arms, base frame.
        self.com_trunk = np.array([NAO._trunk_moment(T[:3, :3], T[:3, 3], *NAO._leg_chain(zero, q)[:3])
                                   for q, T in zip(self.Q, self.T_tb)])
        for a in (self.C, self.P, self.H, self.Q, self.T_tb, self.trunk, self.com_trunk, *self.shoulders.values()):
            a.setflags(write=False)


_HIP_SHIFTS = (0.0, -0.02, -0.04)
_ARM_PARTS = ("upper_arm", "forearm", "hand")
_ARM_NAMES = tuple(f"{p}_{s}" for s in "LR" for p in _ARM_PARTS)
_ARM_RADII = np.array([_R_UPPER, _R_FORE, _R_HAND] * 2)
_POSTURES: _PostureTable | None = None


def _posture_table() -> _PostureTable:
    """The :class:`_PostureTable`, computed once."""
    global _POSTURES
    if _POSTURES is None:
        _POSTURES = _PostureTable()
    return _POSTURES


def _to_world(caps_base: np.ndarray, base: np.ndarray, Rb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Capsule ends ``(n, k, 2, 3)`` in the base frames of ``base (n, 3)`` (all with the rotation
    ``Rb``) to the world: ``(P0, P1)``, (n, k, 3) each."""
    W = caps_base @ Rb.T
    W[..., :2] += base[:, None, None, :2]
    return W[:, :, 0], W[:, :, 1]


def _arm_capsules(qL, qR, R_t, o_t):
    """Upper arm, forearm and hand capsules of both arms (order ``_ARM_NAMES``), world, for
    arm angles ``(n, 5)`` and torso poses ``R_t (n, 3, 3)``, ``o_t (n, 3)``: as
    :meth:`Nao._capsules`."""
    P0, P1 = [], []
    for side, q in (("L", qL), ("R", qR)):
        S, E, W, H = (np.einsum("nij,nj->ni", R_t, X) + o_t for X in NAO._arm_points(side, q)[:4])
        beyond = H + (H - W) / np.linalg.norm(H - W, axis=1, keepdims=True) * 0.03
        P0 += [S, E, W]
        P1 += [E, W, beyond]
    return np.stack(P0, 1), np.stack(P1, 1)


def _balanced_batch(table: _PostureTable, J: np.ndarray, qL: np.ndarray, qR: np.ndarray,
                    margin: float = 0.01) -> np.ndarray:
    """:meth:`Nao._balanced` for postures ``J`` and arm angles ``(n, 5)``, in the base frame."""
    R, o = table.T_tb[J, :3, :3], table.T_tb[J, :3, 3]
    acc = table.com_trunk[J].copy()
    for side, q in (("L", qL), ("R", qR)):
        # Arm points are in the torso frame: the arm's moment turns with it, its mass moves with o.
        acc += np.einsum("nij,nj->ni", R, _arm_moment(*NAO._arm_points(side, q)[:4])) + _ARM_MASS * o
    return _signed_distance_convex(acc[:, :2] / _TOTAL_MASS, NAO.support_polygon) <= -margin


def _bear_hand_targets(T_b, hands_bear, palms_bear):
    return ({s: T_b[:3, :3] @ hands_bear[s] + T_b[:3, 3] for s in "LR"},
            {s: T_b[:3, :3] @ palms_bear[s] for s in "LR"})


def _box_lo_hi(size, bottom: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    return np.array([-size[0] / 2, -size[1] / 2, bottom]), np.array([size[0] / 2, size[1] / 2, size[2]])


def _carry(base, back_off, T_rel, hands_bear, palms_bear, size, chair):
    """The carry posture at ``base``: legs straight, the bear ahead of the torso at chest height,
    or raised (``_CARRY_LIFT``) until its box clears the chair both there and all along the
    final step of ``back_off`` metres, and the body is clear of the chair. Returns
    ``(T_bear_carry, qL, qR)`` or a reason."""
    q0 = np.zeros(3)
    T_t = NAO._leg_chain(base, q0)[3]
    lo, hi = _box_lo_hi(size)
    z_chest = T_t[2, 3] + _CARRY_HAND_Z - hands_bear["L"][2]
    z0 = max(z_chest, T_rel[2, 3] + _DESCENT)
    heading = T_t[:2, 0] / np.linalg.norm(T_t[:2, 0])
    options = [(z0 + dz, f) for dz in _CARRY_LIFT for f in _CARRY_FORWARD]
    # Both arms' IK for every option at once; the options are then checked in order.
    poses = []
    for z, f in options:
        T_c = T_rel.copy()
        T_c[:2, 3] = T_t[:2, 3] + f * heading
        T_c[2, 3] = z
        poses.append(T_c)
    q, ok = {}, np.ones(len(poses), dtype=bool)
    Rt = T_t[:3, :3]
    for s in "LR":
        tg = np.array([Rt.T @ (T_c[:3, :3] @ hands_bear[s] + T_c[:3, 3] - T_t[:3, 3]) for T_c in poses])
        pl = np.array([Rt.T @ (T_c[:3, :3] @ palms_bear[s]) for T_c in poses])
        q[s], ok_s = NAO._ik_batch(s, tg, pl, 0.005)
        # An arm stretched to its limit in the carry could not follow the bear anywhere.
        ok &= ok_s & (np.linalg.norm(tg - NAO.shoulder * [1.0, _SY[s], 1.0], axis=1) <= NAO.reach_max - _CARRY_SLACK)
    steps = np.arange(0.0, back_off + 1e-9, 0.02)
    if len(steps) == 0 or steps[-1] < back_off - 1e-9:
        steps = np.append(steps, back_off)
    for n in np.flatnonzero(ok):
        T_c = poses[n]
        sweep_ok = True
        for d in steps:
            T_s = T_c.copy()
            T_s[:2, 3] -= d * heading
            if chair.box_hits(T_s, lo, hi):
                sweep_ok = False
                break
        if not sweep_ok:
            continue
        clear, _ = chair.capsule_clearance(NAO._capsules(base, q0, q["L"][n], q["R"][n]), exact_below=0.0)
        if clear < 0:
            continue
        return T_c, q["L"][n], q["R"][n]
    return REASON_CARRY


def _motion(base, carry, place_posture, T_rel, top, hands_bear, palms_bear, size, chair):
    """Check the placing motion: the bear on a straight line from the carry pose to the lowest
    point above its release point (at least 2 cm up) from which that line is clear of the chair,
    then straight down, 1 cm steps; returns (trajectory (n, 13), bear positions (n, 3) world,
    min clearance m) or a reason."""
    T_c, qL, qR = carry
    p0 = T_c[:3, 3]
    p2 = T_rel[:3, 3]
    lo, hi = _box_lo_hi(size)

    def path(z_entry):
        p1 = np.array([p2[0], p2[1], z_entry])
        n1 = max(1, math.ceil(np.linalg.norm(p1 - p0) / _PATH_STEP - 1e-9))
        n2 = max(2, math.ceil((p1[2] - p2[2]) / _PATH_STEP - 1e-9))
        return n1, np.vstack([p0 + (p1 - p0) * np.linspace(0.0, 1.0, n1 + 1)[:, None],
                              p1 + (p2 - p1) * np.linspace(0.0, 1.0, n2 + 1)[1:, None]])

    # Straight toward the lowest point above the release from which the bear can go straight
    # down (it enters between armrests from above): the less it is lifted, the less the arms,
    # leaning over the seat, must reach up.
    for z_entry in np.arange(p2[2] + _DESCENT, p0[2] + 1e-9, _PATH_STEP).tolist() + [p0[2]]:
        z_entry = max(z_entry, p2[2] + _DESCENT)
        n1, pts = path(z_entry)
        T_b = T_rel.copy()
        clear = True
        for p in pts[1:n1 + 1]:
            T_b[:3, 3] = p
            if chair.box_hits(T_b, lo, hi):
                clear = False
                break
        if clear:
            break
    # The body takes the place posture in proportion to the way the bear has come, or, if the
    # hands cannot follow like that (the torso still too upright near the end of a long
    # reach), by the time the bear is above its release point and then holds it on the way down.
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    first = None
    for blend in _POSTURE_BLENDS:
        end = arc[-1] if blend == "way" else arc[n1]
        u = np.minimum(1.0, arc / end) if end > 0 else np.ones(len(pts))
        out = _follow(base, pts, u, place_posture, qL, qR, T_rel, top, hands_bear, palms_bear, size, chair,
                      n1 + 1 if clear else 0)
        if not isinstance(out, str) or end <= 0 or out.startswith(REASON_BEAR_COLLISION):
            return out  # the bear's path is the same either way
        first = first or out
    return first


def _follow(base, pts, u, place_posture, qL, qR, T_rel, top, hands_bear, palms_bear, size, chair, box_from=0):
    """The bear along ``pts`` with the body ``u`` (0 carry .. 1 place posture) of the way to
    the place posture at each point: the trajectory or the reason it fails (:func:`_motion`).
    The bear's box is checked from point ``box_from`` on (before it, found clear already)."""
    lo, hi = _box_lo_hi(size)
    p2 = T_rel[:3, 3]
    crouch, lean, shift = place_posture
    legs = NAO.leg_posture(u * crouch, u * lean, u * shift)
    traj, min_clear = [], np.inf
    q = {"L": qL, "R": qR}
    jump = 0.6   # rad per step: more means the IK changed branch, not a motion
    for k, (p, ql) in enumerate(zip(pts, legs)):
        if not NAO.within_limits(LEG_JOINTS, ql):
            return REASON_MOTION_REACH
        T_t = NAO._leg_chain(base, ql)[3]
        T_b = T_rel.copy()
        T_b[:3, 3] = p
        targets, palms = _bear_hand_targets(T_b, hands_bear, palms_bear)
        for s in "LR":
            qs = NAO._ik_torso(s, T_t[:3, :3].T @ (targets[s] - T_t[:3, 3]), T_t[:3, :3].T @ palms[s], q[s], 1.0, 0.01)
            if qs is None:
                return REASON_MOTION_REACH + f" (step {k} of {len(pts) - 1})"
            if np.abs(qs - q[s]).max() > jump:
                return REASON_MOTION_REACH + f" (the {s} arm would switch configuration at step {k})"
            q[s] = qs
        if not NAO._balanced(base, ql, q["L"], q["R"]):
            return REASON_BALANCE + " (during the placing motion)"
        clear, part = chair.capsule_clearance(NAO._capsules(base, ql, q["L"], q["R"]))
        if clear < 0:
            return REASON_BODY_COLLISION + f" (its {part} during the placing motion)"
        min_clear = min(min_clear, clear)
        # In the last 2 cm of the descent the bear may touch the seat: its box is checked above
        # the seat zone only.
        lo[2] = max(0.0, top + _SEAT_ZONE - p[2]) if p[2] < p2[2] + _DESCENT + 1e-9 else 0.0
        if k >= box_from and chair.box_hits(T_b, lo, hi):
            return REASON_BEAR_COLLISION + f" (step {k} of {len(pts) - 1})"
        traj.append(np.concatenate([ql, q["L"], q["R"]]))
    return np.array(traj), pts, min_clear
