"""Functional-pose predictors: the paper's baselines (Table I) and the imagination itself.

Each predictor takes an object (anything :func:`chairprep.load_mesh` accepts, in its file frame)
and returns a :class:`Prediction`: the pose, file frame → world, in which the object ends up
resting on the table (the functional pose it proposes), and, for the methods that decide it,
whether the object is a chair. Poses are *settled* poses: every method proposes an orientation
and then drops the object from it in the physics engine (``imagine_stable_poses(drop_rotations=…)``),
as the paper does, so a proposal that cannot stand comes to rest somewhere else.

The methods (Meng et al., section V-A, Table I):

- ``icp_canonical``: register the object's surface samples to one canonical chair whose
  functional pose R_cano was imagined, by rigid ICP from principal-axis initialisations
  (:func:`trimesh.registration.mesh_other`); drop the object from R_cano·R_reg. Told that the
  object is a chair.
- ``obb_random``: drop with a random face of the object's oriented bounding box (OBB) facing down.
  Told that the object is a chair.
- ``obb_select``: cast a ray from the centre of each OBB face to the centre of the opposite face;
  discard faces whose ray never meets the object; of the others take the face whose ray travels
  farthest before it meets the object (the open side under a seat), and drop with it facing down.
  Told that the object is a chair.
- ``obb_stable_imagination``: the six OBB-face drops replace stable-pose imagination; sitting
  imagination then runs as usual, and decides whether the object is a chair.
- ``imagination``: the full method, :func:`chairprep.imagine` (stable-pose imagination, then
  sitting imagination).

- ``incomplete_imagination``: the object is put on the table as handed over (the physics engine
  settles it), scanned once by the simulated wrist camera (:mod:`chairprep.perception`),
  reconstructed from that one scan (the side on the table is missing), and imagination runs on
  that incomplete model; its functional pose, applied to the real object, is dropped and judged.
"""

from __future__ import annotations

import functools
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import trimesh

from .errors import InputError
from .imagination import StablePoseResult, imagine_stable_poses
from .mesh import Mesh, load_mesh
from .sitting import imagine

__all__ = ["Prediction", "Method", "METHODS", "predict", "obb_face_rotations", "obb_select_face",
           "icp_canonical", "obb_random", "obb_select", "obb_stable_imagination", "imagination"]

# Outward normals of the OBB faces in the canonical (OBB) frame of a Mesh: ±x, ±y, ±z.
OBB_FACE_NORMALS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)


@dataclass(frozen=True)
class Prediction:
    """What one method predicts for one object.

    Attributes
    ----------
    method : str
        A key of :data:`METHODS`.
    is_chair : bool or None
        The method's classification; None for methods told that the object is a chair.
    rotation : (3, 3) float64 or None
        The settled functional pose it proposes, file frame → world; None when it proposes none
        (a non-chair, or a drop that never settled).
    height : float or None
        Resting height of the file frame's origin in that pose, metres.
    seconds : float
        Wall time of the prediction.
    info : dict
        Method-specific details (chosen face, registration cost, N_s…), JSON-ready.
    """

    method: str
    is_chair: bool | None
    rotation: np.ndarray | None
    height: float | None
    seconds: float
    info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Method:
    """A row of Table I: its title, whether it classifies, the paper's success rate, its function."""

    name: str
    title: str
    classifies: bool
    paper_success: float | None
    predict: Callable[..., Prediction] | None


def _as_mesh(obj) -> Mesh:
    if isinstance(obj, Mesh):
        return obj
    return load_mesh(obj)


def _rotation_taking(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector ``a`` to unit vector ``b`` (π about a
    perpendicular axis when they are opposite)."""
    v, c = np.cross(a, b), float(np.dot(a, b))
    if c < -1 + 1e-12:
        axis = np.cross(a, [1.0, 0, 0]) if abs(a[0]) < 0.9 else np.cross(a, [0, 1.0, 0])
        axis /= np.linalg.norm(axis)
        return 2 * np.outer(axis, axis) - np.eye(3)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K / (1 + c)


def obb_face_rotations(mesh) -> np.ndarray:
    """(6, 3, 3): for each OBB face (+x, −x, +y, −y, +z, −z of the OBB frame), a rotation, file
    frame → world, that turns that face to face straight down (yaw arbitrary)."""
    mesh = _as_mesh(mesh)
    R_cf = mesh.T_canonical_from_file[:3, :3]
    down = np.array([0.0, 0.0, -1.0])
    return np.array([_rotation_taking(n, down) @ R_cf for n in OBB_FACE_NORMALS])


def obb_select_face(mesh) -> tuple[int | None, np.ndarray]:
    """OBB Select's choice: the index into the six OBB faces (see :func:`obb_face_rotations`)
    whose centre-to-opposite-centre ray travels farthest before meeting the object, ignoring
    rays that never meet it; and each face's free length in metres (NaN for a ray that never
    meets the object). Index None when every ray is free."""
    mesh = _as_mesh(mesh)
    half = mesh.extents / 2
    centre = (mesh.vertices.min(axis=0) + mesh.vertices.max(axis=0)) / 2
    # A ray starting exactly on the face can miss a surface lying in it; start a hair outside.
    eps = 1e-6 * max(float(mesh.extents.max()), 1e-3)
    origins = centre + OBB_FACE_NORMALS * (half + eps)
    directions = -OBB_FACE_NORMALS
    tm = mesh.to_trimesh()
    locations, ray_index, _ = tm.ray.intersects_location(origins, directions, multiple_hits=True)
    free = np.full(6, np.nan)
    for k in range(6):
        hits = locations[ray_index == k]
        if len(hits):
            free[k] = max(float(np.linalg.norm(hits - origins[k], axis=1).min()) - eps, 0.0)
    if np.isnan(free).all():
        return None, free
    return int(np.nanargmax(free)), free


def _settle(mesh: Mesh, rotations: np.ndarray, seed: int, threads: int) -> StablePoseResult:
    return imagine_stable_poses(mesh, drop_rotations=rotations, seed=seed, threads=threads)


def _settled_prediction(method: str, mesh: Mesh, rotation: np.ndarray, seed: int, threads: int,
                        t0: float, info: dict) -> Prediction:
    result = _settle(mesh, rotation[None], seed, threads)
    c = int(result.drop_cosets[0])
    if c < 0:
        return Prediction(method, None, None, None, time.perf_counter() - t0, {**info, "settled": False})
    pose = result[c]
    return Prediction(method, None, pose.rotation, pose.height, time.perf_counter() - t0,
                      {**info, "settled": True})


def obb_random(obj, *, seed: int = 0, threads: int = 0) -> Prediction:
    """OBB Random: a face of the OBB drawn with ``numpy.random.default_rng(seed)`` faces down."""
    t0 = time.perf_counter()
    mesh = _as_mesh(obj)
    face = int(np.random.default_rng(seed).integers(6))
    return _settled_prediction("obb_random", mesh, obb_face_rotations(mesh)[face], seed, threads, t0,
                               {"face": face})


def obb_select(obj, *, seed: int = 0, threads: int = 0) -> Prediction:
    """OBB Select: the face of :func:`obb_select_face` faces down (a random face when every
    ray is free, which a chair's OBB never gives)."""
    t0 = time.perf_counter()
    mesh = _as_mesh(obj)
    face, free = obb_select_face(mesh)
    info = {"free_lengths": [None if np.isnan(f) else float(f) for f in free]}
    if face is None:
        face = int(np.random.default_rng(seed).integers(6))
        info["every_ray_free"] = True
    info["face"] = face
    return _settled_prediction("obb_select", mesh, obb_face_rotations(mesh)[face], seed, threads, t0, info)


@functools.lru_cache(maxsize=4)
def _canonical_chair(kind: str, seed: int, threads: int) -> tuple[trimesh.Trimesh, np.ndarray]:
    """The canonical chair and its imagined functional rotation (file frame → world)."""
    from .objects.generate import generate

    chair = generate(kind, seed).mesh
    im = imagine(chair, seed=seed, threads=threads)
    if im.functional_pose is None:  # pragma: no cover - the generator's chairs are chairs
        raise InputError(f"the canonical chair {kind} (seed {seed}) was not imagined as a chair")
    return chair, im.functional_pose.rotation


def _proper_rotation(M: np.ndarray) -> np.ndarray:
    """The rotation nearest the linear part of a transform (polar decomposition)."""
    U, _, Vt = np.linalg.svd(M[:3, :3])
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vt
    return R


def _register_to(unseen: trimesh.Trimesh, chair: trimesh.Trimesh, samples: int, seed: int):
    """ICP of ``unseen``'s surface samples onto ``chair`` from 24 starts -- every proper rotation
    taking one set of principal axes of inertia onto the other, centroids matched -- keeping
    the result with the smallest two-sided mean surface distance.

    trimesh's ``mesh_other`` tries fewer starts and picks by a one-sided cost on few samples,
    which a chair fools: measured, it returned alignments 130-180 degrees off (3.6 cm mean
    error) with a cost of 4e-6 m^2. Returns ``(matrix, mean distance in m)``."""
    import itertools

    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    a = unseen.sample(samples, seed=rng)
    b = chair.sample(samples, seed=rng)
    # Dense samples stand in for the surfaces (KD-tree queries, not mesh proximity: 24 starts).
    dense_a, dense_b = unseen.sample(8 * samples, seed=rng), chair.sample(8 * samples, seed=rng)
    tree_a, tree_b = cKDTree(dense_a), cKDTree(dense_b)
    Va, Vb = unseen.principal_inertia_vectors.T, chair.principal_inertia_vectors.T  # columns = axes
    ca, cb = unseen.center_mass, chair.center_mass
    best = None
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            P = np.zeros((3, 3))
            P[list(perm), range(3)] = signs
            R0 = Vb @ P.T @ Va.T
            if np.linalg.det(R0) < 0:
                continue
            T0 = np.eye(4)
            T0[:3, :3], T0[:3, 3] = R0, cb - R0 @ ca
            M, _, _ = trimesh.registration.icp(a, dense_b, initial=T0, threshold=1e-7, max_iterations=40,
                                               reflection=False, scale=False)
            there = tree_b.query(a @ M[:3, :3].T + M[:3, 3])[0].mean()
            Mi = np.linalg.inv(M)
            back = tree_a.query(b @ Mi[:3, :3].T + Mi[:3, 3])[0].mean()
            cost = 0.5 * (there + back)
            if best is None or cost < best[1]:
                best = (M, float(cost))
    return best


def icp_canonical(obj, *, seed: int = 0, threads: int = 0, canonical: str = "four_leg_chair",
                  samples: int = 500) -> Prediction:
    """ICP Canonical: register to the canonical chair (``generate(canonical, 0)``, whose
    functional pose is imagined once per process), drop from R_cano·R_reg."""
    t0 = time.perf_counter()
    mesh = _as_mesh(obj)
    chair, R_cano = _canonical_chair(canonical, 0, threads)
    # The unseen object in its file frame, as the points a robot would register.
    T_fc = mesh.T_file_from_canonical
    unseen = trimesh.Trimesh(mesh.vertices @ T_fc[:3, :3].T + T_fc[:3, 3], mesh.faces, process=False)
    M, cost = _register_to(unseen, chair, samples, seed)
    R_reg = _proper_rotation(M)  # orthonormalised: ICP's accumulated transform drifts slightly
    return _settled_prediction("icp_canonical", mesh, R_cano @ R_reg, seed, threads, t0,
                               {"registration_cost": float(cost), "canonical": canonical})


def obb_stable_imagination(obj, *, seed: int = 0, threads: int = 0, **imagine_kwargs) -> Prediction:
    """OBB Stable + Imagination: sitting imagination over the poses the six OBB-face drops settle in."""
    t0 = time.perf_counter()
    mesh = _as_mesh(obj)
    stable = _settle(mesh, obb_face_rotations(mesh), seed, threads)
    im = imagine(mesh, seed=seed, stable_poses=stable, threads=threads, **imagine_kwargs)
    return _from_imagination("obb_stable_imagination", im, t0)


def imagination(obj, *, seed: int = 0, threads: int = 0, **imagine_kwargs) -> Prediction:
    """The full method: :func:`chairprep.imagine`."""
    t0 = time.perf_counter()
    im = imagine(_as_mesh(obj), seed=seed, threads=threads, **imagine_kwargs)
    return _from_imagination("imagination", im, t0)


def incomplete_imagination(obj, *, seed: int = 0, threads: int = 0, **imagine_kwargs) -> Prediction:
    """Incomplete Object Model + Imagination: imagination on a single-scan reconstruction."""
    from .perception import place_on_table, reconstruct, scan
    from .perception.active import _without_specks

    t0 = time.perf_counter()
    mesh = _as_mesh(obj)
    T_fc = mesh.T_file_from_canonical
    as_given = trimesh.Trimesh(mesh.vertices @ T_fc[:3, :3].T + T_fc[:3, 3], mesh.faces, process=False)
    scene = place_on_table(as_given, np.eye(3), seed=seed)
    model = reconstruct(scan(scene, seed=seed), seed=seed)
    # Noise specks would read as separate objects at intake; the model is the large part.
    surface, _ = _without_specks(model.mesh)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # an open scan: voxel mass, by design
        im = imagine(load_mesh(surface, name="incomplete_model"), seed=seed, threads=threads, **imagine_kwargs)
    info = {"correct_sittings": [int(n) for n in im.correct_sittings], "functional_index": im.functional_index,
            "n_stable_poses": len(im.stable_poses), "model_vertices": len(model.mesh.vertices),
            "timings": dict(im.timings)}
    if not im.is_chair:
        return Prediction("incomplete_imagination", False, None, None, time.perf_counter() - t0, info)
    # The model is in the scan's world frame, where the object's file frame sits at the scene's
    # pose: the object's own proposal is R_model · R_scene; drop the real object from it.
    proposal = im.functional_pose.rotation @ scene.rotation
    p = _settled_prediction("incomplete_imagination", mesh, proposal, seed, threads, t0, info)
    return Prediction(p.method, True, p.rotation, p.height, p.seconds, p.info)


def _from_imagination(method: str, im, t0: float) -> Prediction:
    f = im.functional_pose if im.is_chair else None
    info = {"correct_sittings": [int(n) for n in im.correct_sittings], "functional_index": im.functional_index,
            "n_stable_poses": len(im.stable_poses), "timings": dict(im.timings)}
    return Prediction(method, bool(im.is_chair), None if f is None else f.rotation,
                      None if f is None else f.height, time.perf_counter() - t0, info)


METHODS: dict[str, Method] = {
    m.name: m
    for m in [
        Method("icp_canonical", "ICP Canonical", False, 0.233, icp_canonical),
        Method("obb_random", "OBB Random", False, 0.133, obb_random),
        Method("obb_select", "OBB Select", False, 0.267, obb_select),
        Method("obb_stable_imagination", "OBB Stable + Imagination", True, 0.767, obb_stable_imagination),
        Method("incomplete_imagination", "Incomplete Object Model + Imagination", True, 0.800,
               incomplete_imagination),
        Method("imagination", "Stable poses + Imagination (ours)", True, 1.0, imagination),
    ]
}


def predict(method: str, obj, *, seed: int = 0, threads: int = 0, **kwargs: Any) -> Prediction:
    """Run the predictor ``method`` (a key of :data:`METHODS`) on ``obj``."""
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; choose one of {sorted(METHODS)}")
    m = METHODS[method]
    if m.predict is None:
        raise InputError(f"method {method!r} ({m.title}) needs the perception module, not built yet")
    return m.predict(obj, seed=seed, threads=threads, **kwargs)
