"""Pose conventions and the coset maths of stable-pose imagination.

A pose is ``g = (R, p)``: ``R`` (3, 3) maps vectors of the object's frame to the world and ``p`` (3,)
is where the object frame's origin lands, metres; world z is up and the table is z = 0. Euler
angles are ``R = R_ZYX(yaw, pitch, roll) = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.

Planar motions ``H = {(Rz(a), [x, y, 0])}`` change neither stability nor what a camera above sees;
two poses are *functionally and perceptibly equivalent* iff ``g2 = h g1`` for some ``h`` in ``H``,
in practice iff ``d_pcp(R1, R2) < max_angle`` and ``|z1 - z2| < max_height``.
"""

from __future__ import annotations

from typing import Union

import numpy as np

from . import _engine
from .errors import InputError

__all__ = [
    "rzyx",
    "zyx_angles",
    "yaw_free",
    "perceptible_difference",
    "equivalent",
    "functional_pose_correct",
    "as_rotation",
    "as_pose",
    "pose_matrix",
]

PoseLike = Union[np.ndarray, tuple]


def as_rotation(R, name: str = "R", tol: float = 1e-6) -> np.ndarray:
    """Validate a rotation matrix: shape (3, 3), finite, orthonormal, det +1. Returns a float64 copy."""
    try:
        R = np.array(R, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InputError(f"{name} must be a (3, 3) array of numbers") from e
    if R.shape != (3, 3):
        raise InputError(f"{name} must have shape (3, 3), got {R.shape}")
    if not np.isfinite(R).all():
        raise InputError(f"{name} contains NaN or inf")
    err = np.abs(R @ R.T - np.eye(3)).max()
    if err > tol or np.linalg.det(R) < 0:
        raise InputError(f"{name} is not a rotation matrix (|R Rᵀ - I| = {err:.2g}, det = {np.linalg.det(R):.3g})")
    return R


def as_pose(g: PoseLike, name: str = "g") -> tuple[np.ndarray, np.ndarray]:
    """A pose as ``(R, p)`` from a (4, 4) homogeneous matrix or an ``(R, p)`` pair."""
    if isinstance(g, tuple) and len(g) == 2:
        R = as_rotation(g[0], f"{name} rotation")
        p = np.array(g[1], dtype=np.float64)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise InputError(f"{name} position must be 3 finite numbers, got shape {p.shape}")
        return R, p
    T = np.asarray(g, dtype=np.float64)
    if T.shape != (4, 4):
        raise InputError(f"{name} must be a (4, 4) matrix or an (R, p) pair, got shape {T.shape}")
    if not np.allclose(T[3], [0, 0, 0, 1]):
        raise InputError(f"{name} last row must be [0, 0, 0, 1]")
    p = T[:3, 3].copy()
    if not np.isfinite(p).all():
        raise InputError(f"{name} position contains NaN or inf")
    return as_rotation(T[:3, :3], f"{name} rotation"), p


def pose_matrix(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The (4, 4) homogeneous matrix of ``(R, p)``."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def rzyx(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """``Rz(yaw) @ Ry(pitch) @ Rx(roll)``, angles in radians."""
    for name, a in (("yaw", yaw), ("pitch", pitch), ("roll", roll)):
        if isinstance(a, bool) or not isinstance(a, (int, float, np.integer, np.floating)) or not np.isfinite(a):
            raise InputError(f"{name} must be a finite number of radians, got {a!r}")
    cz, sz = np.cos(yaw), np.sin(yaw)
    cy, sy = np.cos(pitch), np.sin(pitch)
    cx, sx = np.cos(roll), np.sin(roll)
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1.0]])
    Ry = np.array([[cy, 0, sy], [0, 1.0, 0], [-sy, 0, cy]])
    Rx = np.array([[1.0, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return Rz @ Ry @ Rx


def zyx_angles(R) -> tuple[float, float, float]:
    """``(yaw, pitch, roll)`` of a rotation, radians, pitch in [-π/2, π/2] (yaw 0 at gimbal lock)."""
    return _engine.zyx_angles(as_rotation(R))


def yaw_free(R) -> np.ndarray:
    """The coset representative ``R_ZYX(0, pitch, roll)`` of ``{Rz(a) @ R}``."""
    _, pitch, roll = zyx_angles(R)
    return rzyx(0.0, pitch, roll)


def perceptible_difference(R1, R2) -> float:
    """``d_pcp(R1, R2) = arccos(n_zᵀ R2 R1ᵀ n_z)`` in radians, ``n_z = [0, 0, 1]``.

    How far the world's vertical, seen from the object, differs between two orientations: 0 for
    poses that differ by a turn about the vertical, π for an upside-down flip. Invariant under
    planar rotations ``Rz`` applied on the left of either rotation.
    """
    return float(_engine.perceptible_difference(as_rotation(R1, "R1"), as_rotation(R2, "R2")))


def equivalent(g1: PoseLike, g2: PoseLike, *, max_angle: float = 0.05, max_height: float = 0.01) -> bool:
    """Whether ``g2 = h g1`` for a planar motion ``h`` (within the tolerances).

    Parameters
    ----------
    g1, g2 : (4, 4) array or (R (3, 3), p (3,)) pair
        Poses of the same object frame in the world, metres.
    max_angle : float
        Δφ_es, radians (default 0.05).
    max_height : float
        Δz_es, metres (default 0.01): the heights compared are those of the object frame origin.
    """
    if not (np.isfinite(max_angle) and 0 < max_angle < np.pi):
        raise InputError(f"max_angle must be in (0, π) radians, got {max_angle}")
    if not (np.isfinite(max_height) and max_height > 0):
        raise InputError(f"max_height must be positive metres, got {max_height}")
    R1, p1 = as_pose(g1, "g1")
    R2, p2 = as_pose(g2, "g2")
    return perceptible_difference(R1, R2) < max_angle and abs(p1[2] - p2[2]) < max_height


def functional_pose_correct(R_pred, z_pred: float, R_ann, z_ann: float, *, max_height: float = 0.01,
                            min_axis_z: float = 0.99, max_angle: float = 0.01) -> bool:
    """The authors' test of a predicted upright pose against an annotated one.

    Correct iff ``|z_pred − z_ann| < max_height`` (heights of the same reference point, metres)
    and ``R_ann R_predᵀ`` is a rotation about the vertical only: its axis has
    ``|z| > min_axis_z``, or its angle is below ``max_angle`` radians (``shared/data/README.md``;
    the paper's Δv_es = 0.99 and Δz_es = 0.01 m).
    """
    from scipy.spatial.transform import Rotation

    rel = Rotation.from_matrix(as_rotation(R_ann, "R_ann") @ as_rotation(R_pred, "R_pred").T).as_rotvec()
    angle = float(np.linalg.norm(rel))
    if abs(float(z_pred) - float(z_ann)) >= max_height:
        return False
    return angle < max_angle or abs(rel[2]) / angle > min_axis_z
