"""Stable-pose imagination: every way an object can come to rest on a flat table.

The object is dropped in the Rust engine (rapier) from a grid of orientations ``R_ZYX(0, β, γ)``
(β, γ each on a regular grid over [0, 2π)), each drop in its own small world, all drops in
parallel with the GIL released. Resting poses are grouped into cosets of planar motions and
reported in the frame of the mesh *as the user gave it*.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import trimesh

from . import _engine
from .collision import DecompositionMethod, convex_pieces
from .errors import InputError
from .mesh import Mesh, load_mesh
from .poses import as_rotation, perceptible_difference, pose_matrix, rzyx, zyx_angles

__all__ = ["StablePose", "StablePoseResult", "imagine_stable_poses", "merge_rolling", "with_observed_pose"]


@dataclass(frozen=True)
class StablePose:
    """One stable pose (one coset of planar motions) of an object on the plane z = 0.

    Attributes
    ----------
    rotation : (3, 3) float64
        Maps the mesh's file frame to the world, for one drop that ended in this coset.
    position : (3,) float64
        Where the file frame's origin lands, metres.
    representative_rotation : (3, 3) float64
        The yaw-free representative ``R_ZYX(0, pitch, roll)`` of the coset.
    pitch, roll : float
        Its Euler angles, radians.
    height : float
        Resting height of the file frame's origin, metres (the z of ``position``).
    com_height : float
        Resting height of the centre of mass, metres.
    count : int
        Number of settled drops that ended in this coset.
    probability : float
        ``count`` over the settled drops: an empirical landing probability on the drop grid.
    uniform_probability : float
        Landing probability for a uniformly random release orientation: drops weighted by
        ``|cos β|``, the uniform (Haar) measure of rotations in ZYX angles.
    """

    rotation: np.ndarray
    position: np.ndarray
    representative_rotation: np.ndarray
    pitch: float
    roll: float
    height: float
    com_height: float
    count: int
    probability: float
    uniform_probability: float

    @property
    def transform(self) -> np.ndarray:
        """(4, 4) world-from-file homogeneous matrix of ``(rotation, position)``."""
        return pose_matrix(self.rotation, self.position)

    @property
    def representative_position(self) -> np.ndarray:
        """``[0, 0, height]``: the representative's origin, on the world z axis."""
        return np.array([0.0, 0.0, self.height])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: rotation as a list of rows (file frame → world), metres, radians."""
        return {
            "rotation": self.rotation.tolist(),
            "position": self.position.tolist(),
            "representative_rotation": self.representative_rotation.tolist(),
            "pitch": self.pitch,
            "roll": self.roll,
            "height": self.height,
            "com_height": self.com_height,
            "count": self.count,
            "probability": self.probability,
            "uniform_probability": self.uniform_probability,
        }


@dataclass(frozen=True)
class StablePoseResult:
    """The result of :func:`imagine_stable_poses`.

    Attributes
    ----------
    poses : tuple of StablePose
        Most probable first.
    n_drops, n_settled, n_failed : int
        Drops run; drops that met the settle criterion; drops that diverged.
    drop_rotations : (n_drops, 3, 3) float64
        Final rotation (file frame → world) of every drop, row-major over (pitch, roll).
    drop_cosets : (n_drops,) int64
        Index into ``poses`` of each drop, -1 for unsettled or failed drops.
    seconds : float
        Wall time of the drops (decomposition excluded), seconds.
    decomposition : str
        How the convex pieces were made, and ``n_pieces`` of them.
    params : dict
        Every parameter of the run, for reproducibility.
    """

    poses: tuple[StablePose, ...]
    n_drops: int
    n_settled: int
    n_failed: int
    drop_rotations: np.ndarray = field(repr=False)
    drop_cosets: np.ndarray = field(repr=False)
    seconds: float
    decomposition: str
    n_pieces: int
    mesh_name: str
    params: dict

    def __len__(self) -> int:
        return len(self.poses)

    def __iter__(self):
        return iter(self.poses)

    def __getitem__(self, i: int) -> StablePose:
        return self.poses[i]

    def find(self, rotation, height: float, *, max_angle: float = 0.05, max_height: float = 0.01) -> int | None:
        """Index of the coset equivalent to the pose ``(rotation, height of the file origin)``, or None."""
        for i, p in enumerate(self.poses):
            if perceptible_difference(p.rotation, rotation) < max_angle and abs(p.height - height) < max_height:
                return i
        return None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the convention of ``shared/data/calibration`` annotations)."""
        return {
            "mesh": self.mesh_name,
            "convention": "rotation maps the mesh file frame to the world (rows); position is the "
            "file origin in metres; world z up; plane z = 0",
            "n_drops": self.n_drops,
            "n_settled": self.n_settled,
            "n_failed": self.n_failed,
            "seconds": self.seconds,
            "decomposition": self.decomposition,
            "n_pieces": self.n_pieces,
            "params": self.params,
            "stable_poses": [p.to_dict() for p in self.poses],
        }

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), **kw)


def _positive(name: str, value, lo: float = 0.0, hi: float = np.inf, integer: bool = False):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{name} must be a number, got {type(value).__name__}")
    if integer and int(value) != value:
        raise InputError(f"{name} must be an integer, got {value}")
    if not (np.isfinite(value) and lo <= value <= hi):
        raise InputError(f"{name} must be in [{lo}, {hi}], got {value}")
    return int(value) if integer else float(value)


def imagine_stable_poses(
    mesh,
    *,
    n_pitch: int = 15,
    n_roll: int = 15,
    seed: int = 0,
    density: float = 600.0,
    decomposition: DecompositionMethod = "auto",
    friction: float = 0.8,
    restitution: float = 0.0,
    drop_clearance: float = 0.02,
    perturbation: float = 0.05,
    angular_damping: float = 0.0,
    dt: float = 1.0 / 60.0,
    substeps: int = 4,
    max_time: float = 10.0,
    max_angle: float = 0.05,
    max_height: float = 0.01,
    threads: int = 0,
    drop_rotations=None,
) -> StablePoseResult:
    """Imagine every stable pose of an object on a table by dropping it in physics simulation.

    Parameters
    ----------
    mesh : Mesh, trimesh.Trimesh, path, or (vertices, faces)
        The object, metres. Anything but a :class:`~chairprep.mesh.Mesh` goes through
        :func:`~chairprep.mesh.load_mesh` (validation, canonicalisation, mass at ``density``).
    n_pitch, n_roll : int
        Grid sizes of the drop orientations ``R_ZYX(0, β, γ)`` over [0, 2π) (the paper: 15 × 15).
    seed : int
        Seed of the small per-drop perturbation (a brief horizontal gravity); same seed, same result.
    density : float
        kg/m³, used only when ``mesh`` is not already a Mesh.
    decomposition : {"auto", "vhacd", "coacd", "convex_hull"}
        How the convex collision pieces are made (cached by mesh digest).
    friction, restitution : float
        Contact coefficients of object and plane.
    drop_clearance : float
        Gap under the object's lowest point at release, metres.
    perturbation : float
        Horizontal gravity during the first 0.3 s, fraction of g.
    angular_damping : float
        Angular velocity damping of the object, 1/s (rolling resistance; 0 = none).
    dt, substeps : float, int
        Physics step (seconds) and solver substeps per step.
    max_time : float
        Simulated-time cap per drop, seconds.
    max_angle, max_height : float
        Coset tolerances Δφ_es (radians) and Δz_es (metres).
    threads : int
        Worker threads, 0 for all cores.
    drop_rotations : (n, 3, 3) array_like, optional
        Drop the object from these orientations (rotations of the mesh's file frame into the
        world) instead of the ``n_pitch`` × ``n_roll`` grid, e.g. to see where a proposed
        orientation comes to rest. ``result.drop_cosets[i]`` is the pose drop ``i`` settled in.

    Returns
    -------
    StablePoseResult
        Stable poses in the mesh's own file frame, most probable first.
    """
    if not isinstance(mesh, Mesh):
        mesh = load_mesh(mesh, density=density)
    n_pitch = _positive("n_pitch", n_pitch, 1, 360, integer=True)
    n_roll = _positive("n_roll", n_roll, 1, 360, integer=True)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0 or seed >= 2**64:
        raise InputError(f"seed must be an integer in [0, 2**64), got {seed!r}")
    params = dict(
        n_pitch=n_pitch,
        n_roll=n_roll,
        seed=int(seed),
        dt=_positive("dt", dt, 1e-5, 0.05),
        substeps=_positive("substeps", substeps, 1, 64, integer=True),
        friction=_positive("friction", friction, 0, 10),
        restitution=_positive("restitution", restitution, 0, 1),
        drop_clearance=_positive("drop_clearance", drop_clearance, 0, 10),
        perturbation=_positive("perturbation", perturbation, 0, 0.5),
        angular_damping=_positive("angular_damping", angular_damping, 0, 100),
        max_time=_positive("max_time", max_time, 0.5, 120),
        max_angle=_positive("max_angle", max_angle, 1e-6, np.pi - 1e-6),
        max_height=_positive("max_height", max_height, 1e-6, 10),
        threads=_positive("threads", threads, 0, 1024, integer=True),
    )

    engine_rotations = None
    if drop_rotations is not None:
        try:
            R = np.array(drop_rotations, dtype=np.float64, copy=True)
        except (TypeError, ValueError) as e:
            raise InputError("drop_rotations must be an (n, 3, 3) array of numbers") from e
        if R.ndim == 2:
            R = R[None]
        if R.ndim != 3 or R.shape[1:] != (3, 3) or len(R) == 0:
            raise InputError(f"drop_rotations must have shape (n, 3, 3) with n >= 1, got {np.shape(drop_rotations)}")
        if len(R) > 100_000:
            raise InputError(f"at most 100000 drop_rotations, got {len(R)}")
        R = np.array([as_rotation(r, f"drop_rotations[{i}]") for i, r in enumerate(R)])
        # The engine drops the canonical frame: R_world_canonical = R_world_file R_file_canonical.
        engine_rotations = R @ mesh.T_file_from_canonical[:3, :3]

    pieces = convex_pieces(mesh.vertices, mesh.faces, mesh.digest, method=decomposition)
    mp = mesh.mass_properties
    t0 = time.perf_counter()
    raw = _engine.imagine_stable_poses(
        list(pieces.pieces), float(mp.mass), np.asarray(mp.center_of_mass, np.float64),
        np.asarray(mp.inertia, np.float64), drop_rotations=engine_rotations, **params,
    )
    seconds = time.perf_counter() - t0

    # Engine poses are of the canonical frame; g_world_file = g_world_canonical ∘ T_canonical_file.
    T = mesh.T_canonical_from_file
    Rc, tc = T[:3, :3], T[:3, 3]
    poses = []
    for R_wc, p_wc, com_h, count, prob, uprob in zip(
        raw["rotation"], raw["translation"], raw["com_height"], raw["count"], raw["probability"],
        raw["uniform_probability"],
    ):
        R = R_wc @ Rc
        p = R_wc @ tc + p_wc
        _, pitch, roll = zyx_angles(R)
        poses.append(
            StablePose(
                rotation=R,
                position=p,
                representative_rotation=rzyx(0.0, pitch, roll),
                pitch=pitch,
                roll=roll,
                height=float(p[2]),
                com_height=float(com_h),
                count=int(count),
                probability=float(prob),
                uniform_probability=float(uprob),
            )
        )
    drop_rotations = np.einsum("nij,jk->nik", raw["drop_rotation"], Rc)
    return StablePoseResult(
        poses=tuple(poses),
        n_drops=int(len(raw["drop_settled"])),
        n_settled=int(raw["drop_settled"].sum()),
        n_failed=int(raw["drop_failed"].sum()),
        drop_rotations=drop_rotations,
        drop_cosets=raw["drop_coset"],
        seconds=seconds,
        decomposition=pieces.method,
        n_pieces=len(pieces),
        mesh_name=mesh.name,
        params=params,
    )


def _support_heights(points: np.ndarray, com: np.ndarray, ups: np.ndarray) -> np.ndarray:
    """Height of the centre of mass above the table for each object-frame up vector in ``ups``:
    ``max_v (c − v)·u`` over the hull points v (the object resting on its lowest point)."""
    return ((com - points) @ ups.T).max(axis=0)


def with_observed_pose(result: StablePoseResult, mesh, rotation, *,
                       tolerance: float = np.radians(10.0)) -> tuple[StablePoseResult, int]:
    """Make sure a pose the object was *seen* resting in is among its stable poses.

    An object at rest on the table is in a stable pose, whatever a model of it says: a model
    from one scan lacks what the table hid (the lower sides of a cube chair seen from one side)
    and may tip over in simulation from the very pose the real object stands in. When no pose of
    ``result`` has the world's vertical within ``tolerance`` of the observed one (seen from the
    object), the observed pose is appended, resting on z = 0, with no drops (count and
    probabilities 0).

    Parameters
    ----------
    result : StablePoseResult
        Stable poses of ``mesh``.
    mesh : Mesh or anything :func:`~chairprep.load_mesh` accepts
        The same object.
    rotation : (3, 3) array_like
        The observed orientation, file frame to world.
    tolerance : float
        Radians.

    Returns
    -------
    (StablePoseResult, int)
        The poses (``result`` itself when one matches) and the index of the observed one.
    """
    if not isinstance(result, StablePoseResult):
        raise InputError(f"result must be a StablePoseResult, got {type(result).__name__}")
    R = as_rotation(rotation, "rotation")
    tolerance = _positive("tolerance", tolerance, 0.0, np.pi)
    if not isinstance(mesh, Mesh):
        mesh = load_mesh(mesh)
    angles = [perceptible_difference(R, p.rotation) for p in result]
    if angles and min(angles) <= tolerance:
        return result, int(np.argmin(angles))
    T = mesh.T_file_from_canonical
    points = (np.asarray(mesh.vertices) @ T[:3, :3].T + T[:3, 3]) @ R.T
    com = R @ (T[:3, :3] @ mesh.mass_properties.center_of_mass + T[:3, 3])
    lift = -float(points[:, 2].min())
    _, pitch, roll = zyx_angles(R)
    observed = StablePose(rotation=R, position=np.array([0.0, 0.0, lift]), representative_rotation=rzyx(0.0, pitch, roll),
                          pitch=pitch, roll=roll, height=lift, com_height=float(com[2]) + lift, count=0,
                          probability=0.0, uniform_probability=0.0)
    return replace(result, poses=tuple(result.poses) + (observed,),
                   params={**result.params, "observed_pose": len(result.poses)}), len(result.poses)


def merge_rolling(result: StablePoseResult, mesh, *, tolerance: float | None = None,
                  samples: int = 24) -> StablePoseResult:
    """Merge stable poses that are one pose the object can roll through (a lying cylinder's facets).

    Two poses belong to one *rolling family* when the object rolls from one to the other about
    the axis horizontal in both, without its centre of mass rising or sinking by more than
    ``tolerance`` on the way: a neutral equilibrium. A polygonal bucket on its side has a stable
    pose per facet, a few tenths of a millimetre deep; they are one resting state for a person
    (and for sitting imagination, which need not try each). Poses of a cube, 90° apart, are not
    merged: the cube rises onto an edge between them.

    Parameters
    ----------
    result : StablePoseResult
        Stable poses of ``mesh``.
    mesh : Mesh or anything :func:`~chairprep.load_mesh` accepts
        The same object (its convex hull and centre of mass are used).
    tolerance : float, optional
        Metres; default 0.5% of the object's largest OBB extent.
    samples : int
        Points checked along each roll.

    Returns
    -------
    StablePoseResult
        One pose per family, the most probable member, with the family's counts and
        probabilities summed; ``drop_cosets`` renumbered; ``params["merged_rolling"]`` lists the
        original indices merged into each pose. The input is returned unchanged when nothing merges.
    """
    if not isinstance(result, StablePoseResult):
        raise InputError(f"result must be a StablePoseResult, got {type(result).__name__}")
    if not isinstance(mesh, Mesh):
        mesh = load_mesh(mesh)
    samples = _positive("samples", samples, 2, 1000, integer=True)
    if tolerance is None:
        tolerance = 0.005 * float(mesh.extents.max())
    tolerance = _positive("tolerance", tolerance, 0.0, 1.0)
    n = len(result)
    if n < 2:
        return result
    # Object-frame geometry in the file frame (the frame of the poses' rotations).
    T = mesh.T_file_from_canonical
    hull = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).convex_hull.vertices
    points = hull @ T[:3, :3].T + T[:3, 3]
    com = T[:3, :3] @ mesh.mass_properties.center_of_mass + T[:3, 3]
    ups = np.array([p.rotation.T @ [0.0, 0.0, 1.0] for p in result])  # world up in the object frame
    h0 = _support_heights(points, com, ups)

    parent = list(range(n))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    t = np.linspace(0.0, 1.0, samples)
    for i in range(n):
        for j in range(i + 1, n):
            if abs(h0[i] - h0[j]) > tolerance or root(i) == root(j):
                continue
            angle = float(np.arccos(np.clip(ups[i] @ ups[j], -1.0, 1.0)))
            if angle < 1e-9 or angle > np.pi - 1e-6:
                continue  # the same up (a yaw apart: not rolling) or opposite (no unique axis)
            axis = np.cross(ups[i], ups[j])
            axis /= np.linalg.norm(axis)
            # Rodrigues: ups[i] turned about the axis through t·angle (ups[i] ⊥ axis).
            path = (np.outer(np.cos(t * angle), ups[i]) + np.outer(np.sin(t * angle), np.cross(axis, ups[i])))
            if np.abs(_support_heights(points, com, path) - h0[i]).max() <= tolerance:
                parent[root(j)] = root(i)
    families: dict[int, list[int]] = {}
    for i in range(n):
        families.setdefault(root(i), []).append(i)
    if len(families) == n:
        return result
    # Poses are sorted by probability, so a family's first member is its most probable.
    groups = sorted(families.values(), key=lambda g: -sum(result[k].probability for k in g))
    poses, new_index = [], np.full(n, -1, dtype=np.int64)
    for g_i, members in enumerate(groups):
        rep = result[members[0]]
        poses.append(replace(
            rep,
            count=sum(result[k].count for k in members),
            probability=sum(result[k].probability for k in members),
            uniform_probability=sum(result[k].uniform_probability for k in members),
        ))
        new_index[members] = g_i
    cosets = np.where(result.drop_cosets >= 0, new_index[np.maximum(result.drop_cosets, 0)], -1)
    return replace(result, poses=tuple(poses), drop_cosets=cosets,
                   params={**result.params, "merged_rolling": [list(map(int, g)) for g in groups],
                           "rolling_tolerance": tolerance})
