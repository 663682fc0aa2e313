"""Sitting imagination and chair classification: ``chairprep.imagine``.

The whole imagination of the paper on one object: its stable poses (:mod:`chairprep.imagination`),
then, in each stable pose and each of ``n_yaw`` yaw orientations, the articulated agent dropped in
its pre-sitting configuration at ``n_positions`` points along world +x, each drop judged by the
sitting affordance model (SAM). The stable pose with the most correct sittings N_s is the
candidate functional pose; the object is a chair iff its best orientation has more than
``n_min`` correct sittings. All drops run in the Rust engine in parallel with the GIL released.

Frames: world z up, metres, radians. Poses map the mesh's file frame (the frame of the mesh as the
user gave it) to the world, with the object resting on the plane z = 0, the convention of
``chairprep stable-poses``. Sitting poses are in the world with the object in its reported
functional pose.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _engine
from .collision import DecompositionMethod, convex_pieces
from .errors import InputError
from .imagination import StablePose, StablePoseResult, _positive, imagine_stable_poses, with_observed_pose
from .imagination import merge_rolling as _merge_rolling
from .mesh import Mesh, load_mesh

__all__ = ["Imagination", "SittingPose", "imagine", "DEFAULT_SAM", "DEFAULT_N_MIN", "JOINT_NAMES", "LINK_NAMES"]

#: SAM thresholds in force by default (calibrated for this engine; see ``benches/calibrate_sitting.py``).
DEFAULT_SAM: Mapping[str, float] = dict(_engine.default_sam_thresholds())
#: A chair needs more than this many correct sittings in one orientation (calibrated).
DEFAULT_N_MIN = 2

#: Joint order of ``Imagination.trials["joint_angles"]`` (the authors' PyBullet order).
JOINT_NAMES = (
    "chest_rotx", "chest_roty", "chest_rotz", "neck_rotx", "neck_rotz",
    "left_shoulder_rotz", "left_shoulder_roty", "left_shoulder_rotx",
    "right_shoulder_rotz", "right_shoulder_roty", "right_shoulder_rotx",
    "right_hip_rotx", "right_hip_rotz", "right_knee", "left_hip_rotx", "left_hip_rotz", "left_knee",
)
#: Link order of ``Imagination.trials["link_segments"]``.
LINK_NAMES = (
    "pelvis", "chest", "head", "left_upper_arm", "right_upper_arm",
    "right_thigh", "right_shank", "left_thigh", "left_shank",
)


@dataclass(frozen=True)
class SittingPose:
    """Where and how the agent sits, for one yaw orientation of the functional pose.

    Attributes
    ----------
    position : (3,) float64
        SS-weighted mean pelvis position over the correct sittings, world frame, metres, with the
        object in ``Imagination.functional_pose``.
    yaw : float
        Sitting direction: the heading the sitter faces, radians about world z (0 = +x).
    direction : (3,) float64
        The same as a horizontal unit vector, world frame.
    object_yaw : float
        The object's yaw in the imagination run that produced this pose, radians (for reference:
        all orientations are the same functional pose turned about z).
    correct_sittings : int
        N of this orientation.
    mean_score : float
        Mean sitting score SS over its correct sittings.
    """

    position: np.ndarray
    yaw: float
    direction: np.ndarray
    object_yaw: float
    correct_sittings: int
    mean_score: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "position": self.position.tolist(),
            "yaw": self.yaw,
            "direction": self.direction.tolist(),
            "object_yaw": self.object_yaw,
            "correct_sittings": self.correct_sittings,
            "mean_score": self.mean_score,
        }


@dataclass(frozen=True)
class Imagination:
    """The result of :func:`imagine`.

    Attributes
    ----------
    is_chair : bool
        The verdict: the functional pose's best orientation has more than ``n_min`` correct sittings.
    functional_pose : StablePose or None
        The stable pose with the most correct sittings (file frame → world), None if no drop sat.
    functional_index : int or None
        Its index in ``stable_poses``.
    stable_poses : StablePoseResult
        The stable poses imagined (most probable first).
    correct_sittings : (n_poses,) int64
        N_s per stable pose.
    correct_per_orientation : (n_poses, n_yaw) int64
        N per stable pose and object yaw ``2πk / n_yaw``.
    pruned : (n_poses,) bool
        Stable poses whose odd drop positions were not run: none of their first-pass drops sat,
        under the thresholds of the run that pruned (``imagine(prune=True)``; kept by
        :meth:`rejudge`); their counts are of the first pass.
    sitting_poses : tuple of SittingPose
        For each orientation of the functional pose with N > 0, ranked by N, then mean SS.
    trials : dict of numpy arrays
        Every drop that ran, one row each: ``stable_pose``, ``orientation``, ``position_index``, ``yaw``,
        ``offset`` (m), the SAM scores ``J``, ``L``, ``C``, ``P_upper``, ``P_pelvis``, ``P_lthigh``,
        ``P_rthigh``, ``S``, ``H_t``, ``H_p`` (m), ``SS``, flags ``settled``, ``fell``, ``failed``,
        ``correct``, ``reasons`` (list of failed criteria), ``steps``, ``joint_angles`` (n, 17; order
        :data:`JOINT_NAMES`), ``pelvis_position`` / ``pelvis_rotation`` and ``link_segments`` (n, 9, 7:
        two capsule-axis end points and the radius per link, :data:`LINK_NAMES`), all in the engine's
        object frame (the mesh's canonical frame), and the object's pose in that drop's world,
        ``object_rotation`` / ``object_position``.
    agent_height : float
        Standing height of the agent used, metres.
    agent_scale : float
        Its scale relative to the reference URDF agent.
    timings : dict
        Wall-clock seconds: ``decomposition``, ``stable``, ``sitting``, ``scoring``, ``total``.
    params : dict
        Every parameter of the run.
    """

    is_chair: bool
    functional_pose: StablePose | None
    functional_index: int | None
    stable_poses: StablePoseResult
    correct_sittings: np.ndarray
    correct_per_orientation: np.ndarray
    pruned: np.ndarray
    sitting_poses: tuple[SittingPose, ...]
    trials: dict = field(repr=False)
    agent_height: float
    agent_scale: float
    timings: dict
    params: dict
    mesh: Mesh = field(repr=False)
    _run: Any = field(repr=False, compare=False, default=None)

    def rejudge(self, *, sam: Mapping[str, float] | None = None, n_min: int | None = None) -> Imagination:
        """The same drops judged again with other SAM thresholds or N_min, without simulating.

        ``sam`` overrides thresholds by name on top of :data:`DEFAULT_SAM` (not on top of this
        run's); the scores J, L, C, S, H_t, H_p and SS are unchanged, only the verdicts change.
        Only the drops that ran are judged: for threshold studies, imagine with ``prune=False``.
        """
        sam_checked = _check_sam(sam)
        n_min = DEFAULT_N_MIN if n_min is None else _positive("n_min", n_min, 0, 1000, integer=True)
        t0 = time.perf_counter()
        run = self._run.rejudge(n_min=n_min, sam=sam_checked)
        timings = {k: self.timings[k] for k in ("decomposition", "stable", "sitting")}
        return _assemble(run, self.mesh, self.stable_poses, {**self.params, "n_min": n_min},
                         {**DEFAULT_SAM, **(sam_checked or {})}, self.params["seed"], self.params["collider"],
                         t0, timings)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready report (the keys documented in the README)."""
        f = self.functional_pose
        return {
            "mesh": self.stable_poses.mesh_name,
            "convention": "rotation maps the mesh file frame to the world (rows); positions in metres; "
            "world z up; plane z = 0; sitting poses in the world with the object in functional_pose",
            "is_chair": self.is_chair,
            "functional_pose": None if f is None else {"rotation": f.rotation.tolist(), "position": f.position.tolist()},
            "functional_index": self.functional_index,
            "stable_poses": [
                {
                    "rotation": p.rotation.tolist(),
                    "position": p.position.tolist(),
                    "probability": p.probability,
                    "correct_sittings": int(n),
                    "correct_per_orientation": [int(k) for k in per],
                    "pruned": bool(pr),
                }
                for p, n, per, pr in zip(self.stable_poses, self.correct_sittings, self.correct_per_orientation,
                                         self.pruned)
            ],
            "sitting_poses": [s.to_dict() for s in self.sitting_poses],
            "agent": {"height": self.agent_height, "scale": self.agent_scale},
            "n_drops": int(len(self.trials["J"])),
            "timings": self.timings,
            "params": self.params,
        }

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), **kw)


def _check_sam(sam: Mapping[str, float] | None) -> dict[str, float] | None:
    if sam is None:
        return None
    if not isinstance(sam, Mapping):
        raise InputError(f"sam must be a mapping of threshold names to numbers, got {type(sam).__name__}")
    unknown = sorted(set(sam) - set(DEFAULT_SAM))
    if unknown:
        raise InputError(f"unknown SAM thresholds {unknown}; known: {sorted(DEFAULT_SAM)}")
    return {k: _positive(k, v, -1e9, 1e9) for k, v in sam.items()}


def imagine(
    mesh,
    *,
    seed: int = 0,
    stable_poses: StablePoseResult | None = None,
    n_yaw: int = 8,
    n_positions: int = 6,
    position_step: float = 0.05,
    drop_height: float = 0.15,
    n_min: int | None = None,
    sam: Mapping[str, float] | None = None,
    agent_scale: float | None = None,
    collider: str = "pieces",
    collider_faces: int | None = None,
    max_time: float = 2.5,
    substeps: int = 4,
    decomposition: DecompositionMethod = "auto",
    density: float = 600.0,
    threads: int = 0,
    prune: bool = True,
    progress: Callable[[int, int], None] | None = None,
    merge_rolling: bool = True,
    observed_rotation: Any = None,
    **stable_pose_kwargs: Any,
) -> Imagination:
    """Imagine how a person could sit on an object: is it a chair, which pose is upright, where to sit.

    Parameters
    ----------
    mesh : Mesh, trimesh.Trimesh, path, or (vertices, faces)
        The object, metres (see :func:`~chairprep.load_mesh`).
    seed : int
        Seed of stable-pose imagination (the sitting drops themselves are deterministic).
    stable_poses : StablePoseResult, optional
        Stable poses of this same mesh to use instead of imagining them (e.g. from another
        method); by default :func:`~chairprep.imagine_stable_poses` runs with ``seed`` and
        ``stable_pose_kwargs``.
    n_yaw : int
        Object yaw orientations per stable pose (the paper: 8, steps of π/4).
    n_positions : int
        Agent drop positions per orientation along world +x.
    position_step : float
        Their spacing as a fraction of the object's smallest OBB extent.
    drop_height : float
        Pelvis height above the object's top at release, metres.
    n_min : int, optional
        A chair needs more than ``n_min`` correct sittings in one orientation
        (default :data:`DEFAULT_N_MIN`).
    sam : mapping, optional
        SAM thresholds to override by name (see :data:`DEFAULT_SAM`: ``j_max``, ``l_max``, ``c_min``,
        ``c_min_loose``, ``s_strict``, ``s_max``, ``ss_min``, ``height_min_frac``,
        ``height_max_frac``, ``delta_h_frac``, ``require_settled``).
    agent_scale : float, optional
        Agent scale relative to the reference URDF; by default the authors' rule on the middle
        OBB extent, ``clamp(0.22 + 0.4 (m − 0.6), 1/8, 0.36)`` (0.78–2.25 m tall).
    collider : {"pieces", "mesh"}
        The object as the agent meets it: its convex pieces (the stable-pose collision model,
        default, and much faster) or its triangle mesh.
    collider_faces : int, optional
        With ``collider="mesh"``: the triangles the agent meets are the mesh's, quadric-decimated
        to at most this many; stable poses, mass and convex pieces still come from the whole
        mesh (decimating the whole model first can break a thin leg and lose the upright pose:
        measured on a child-size reference chair, 4 stable poses instead of 6). Default: all
        triangles.
    max_time, substeps : float, int
        Simulated seconds per drop (judged then, or earlier once settled) and solver substeps.
    decomposition, density
        As for :func:`~chairprep.imagine_stable_poses`.
    threads : int
        Worker threads, 0 for all cores.
    prune : bool
        Drop in two passes (default): first at the even position indices (the authors' three
        positions, 0.1 of the smallest extent apart) on every stable pose, then at the others
        only on the poses where one of those drops sat correctly. Measured on 35 objects (the
        reference chairs, two of every generated kind): the same functional pose, counts and
        verdict as every drop on every pose, in 0.57 of the simulation. False runs them all
        (for threshold studies with :meth:`Imagination.rejudge`).
    progress : callable, optional
        Called as ``progress(done, total)`` with the number of finished sitting drops, from the
        calling thread, about ten times a second; ``total`` shrinks once the first pass has
        pruned stable poses.
    merge_rolling : bool
        Imagine sitting once per rolling family of stable poses
        (:func:`~chairprep.imagination.merge_rolling`: the facets of a lying bucket are one pose),
        so ``stable_poses`` holds the merged poses. A lying bucket then costs one pose of drops,
        not forty.
    observed_rotation : (3, 3) array_like, optional
        An orientation (file frame to world) the object was seen resting in: kept as a stable
        pose even where the model tips over from it (:func:`~chairprep.imagination.with_observed_pose`;
        a model from one scan lacks what the table hid).
    **stable_pose_kwargs
        Passed to :func:`~chairprep.imagine_stable_poses` (``n_pitch``, ``n_roll``, ``friction``…).

    Returns
    -------
    Imagination
    """
    t_start = time.perf_counter()
    if not isinstance(mesh, Mesh):
        mesh = load_mesh(mesh, density=density)
    if collider not in ("pieces", "mesh"):
        raise InputError(f"collider must be 'pieces' or 'mesh', got {collider!r}")
    if collider_faces is not None:
        collider_faces = _positive("collider_faces", collider_faces, 100, 10**7, integer=True)
    if progress is not None and not callable(progress):
        raise InputError("progress must be callable as progress(done, total)")
    n_min = DEFAULT_N_MIN if n_min is None else _positive("n_min", n_min, 0, 1000, integer=True)
    sam = _check_sam(sam)
    params = dict(
        n_yaw=_positive("n_yaw", n_yaw, 1, 64, integer=True),
        n_positions=_positive("n_positions", n_positions, 1, 32, integer=True),
        position_step=_positive("position_step", position_step, 0, 1),
        drop_height=_positive("drop_height", drop_height, 1e-3, 5),
        n_min=n_min,
        agent_scale=None if agent_scale is None else _positive("agent_scale", agent_scale, 0.02, 1.9),
        max_time=_positive("max_time", max_time, 0.1, 60),
        substeps=_positive("substeps", substeps, 1, 64, integer=True),
        threads=_positive("threads", threads, 0, 1024, integer=True),
    )
    if not isinstance(prune, (bool, np.bool_)):
        raise InputError(f"prune must be True or False, got {prune!r}")
    params["prune"] = bool(prune)
    params["collider_faces"] = collider_faces
    sam_used = {**DEFAULT_SAM, **(sam or {})}

    t0 = time.perf_counter()
    pieces = convex_pieces(mesh.vertices, mesh.faces, mesh.digest, method=decomposition)
    t_decomp = time.perf_counter() - t0
    if stable_poses is None:
        stable_poses = imagine_stable_poses(
            mesh, seed=seed, decomposition=decomposition, threads=params["threads"], **stable_pose_kwargs
        )
    elif not isinstance(stable_poses, StablePoseResult):
        raise InputError(f"stable_poses must be a StablePoseResult, got {type(stable_poses).__name__}")
    elif stable_pose_kwargs:
        raise InputError(f"stable-pose options {sorted(stable_pose_kwargs)} given with precomputed stable_poses")
    if len(stable_poses) == 0:
        raise InputError("no stable pose to imagine sitting in (every drop failed to settle)")
    if observed_rotation is not None:
        stable_poses, _ = with_observed_pose(stable_poses, mesh, observed_rotation)
    if not isinstance(merge_rolling, bool):
        raise InputError(f"merge_rolling must be True or False, got {merge_rolling!r}")
    params["merge_rolling"] = merge_rolling
    if merge_rolling:
        stable_poses = _merge_rolling(stable_poses, mesh)
    t_stable = stable_poses.seconds

    # The engine works in the canonical frame: g_world_canonical = g_world_file ∘ T_file_canonical.
    T_fc = mesh.T_file_from_canonical
    R_eng = np.array([p.rotation @ T_fc[:3, :3] for p in stable_poses])
    p_eng = np.array([p.rotation @ T_fc[:3, 3] + p.position for p in stable_poses])
    mp = mesh.mass_properties
    t0 = time.perf_counter()
    run = _engine.imagine_sitting(
        list(pieces.pieces), float(mp.mass), np.asarray(mp.center_of_mass, np.float64),
        np.asarray(mp.inertia, np.float64), R_eng, p_eng,
        mesh=_collider_triangles(mesh, collider_faces) if collider == "mesh" else None,
        n_yaw=params["n_yaw"], n_positions=params["n_positions"], position_step=params["position_step"],
        drop_height=params["drop_height"], n_min=n_min, agent_scale=params["agent_scale"],
        max_time=params["max_time"], substeps=params["substeps"], sam=sam, threads=params["threads"],
        prune=params["prune"], progress=progress,
    )
    t_sitting = time.perf_counter() - t0

    return _assemble(run, mesh, stable_poses, params, sam_used, int(seed), collider, t_start,
                     {"decomposition": t_decomp, "stable": t_stable, "sitting": t_sitting})


def _collider_triangles(mesh: Mesh, max_faces: int | None) -> tuple[np.ndarray, np.ndarray]:
    """The mesh's triangles (canonical frame) for the sitter to meet, decimated to ``max_faces``."""
    if max_faces is None or len(mesh.faces) <= max_faces:
        return mesh.vertices, mesh.faces.astype(np.int64)
    import trimesh

    whole = trimesh.Trimesh(np.array(mesh.vertices, np.float64), np.array(mesh.faces, np.int64), process=False)
    fewer = whole.simplify_quadric_decimation(face_count=int(max_faces))
    return np.asarray(fewer.vertices, np.float64), np.asarray(fewer.faces, np.int64)


def _assemble(run, mesh: Mesh, stable_poses: StablePoseResult, params: dict, sam_used: dict, seed: int,
              collider: str, t_start: float, timings: dict) -> Imagination:
    """The engine's sitting run as an :class:`Imagination` in the file frame and the world."""
    T_fc = mesh.T_file_from_canonical
    t0 = time.perf_counter()
    summary = run.summary()
    trials = run.trials()
    functional = int(summary["functional"])
    functional_index = functional if functional >= 0 else None
    sitting_poses: list[SittingPose] = []
    if functional_index is not None:
        g = stable_poses[functional_index]
        for k in range(params["n_yaw"]):
            n = int(summary["n_correct"][functional_index, k])
            if n == 0:
                continue
            # Canonical frame → file frame → world with the object in the functional pose.
            pos_file = T_fc[:3, :3] @ summary["position"][functional_index, k] + T_fc[:3, 3]
            dir_file = T_fc[:3, :3] @ summary["direction"][functional_index, k]
            position = g.rotation @ pos_file + g.position
            direction = g.rotation @ dir_file
            direction = np.array([direction[0], direction[1], 0.0])
            norm = np.linalg.norm(direction)
            direction = direction / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
            sitting_poses.append(
                SittingPose(
                    position=position,
                    yaw=float(np.arctan2(direction[1], direction[0])),
                    direction=direction,
                    object_yaw=float(2 * np.pi * k / params["n_yaw"]),
                    correct_sittings=n,
                    mean_score=float(summary["mean_score"][functional_index, k]),
                )
            )
        sitting_poses.sort(key=lambda s: (-s.correct_sittings, -s.mean_score))
    t_scoring = time.perf_counter() - t0

    return Imagination(
        is_chair=bool(summary["is_chair"]),
        functional_pose=None if functional_index is None else stable_poses[functional_index],
        functional_index=functional_index,
        stable_poses=stable_poses,
        correct_sittings=summary["n_total"],
        correct_per_orientation=summary["n_correct"],
        pruned=np.array(run.pruned, dtype=bool),
        sitting_poses=tuple(sitting_poses),
        trials=trials,
        agent_height=float(run.agent_height),
        agent_scale=float(run.agent_scale),
        timings={**timings, "scoring": t_scoring, "total": time.perf_counter() - t_start},
        params={**params, "seed": seed, "collider": collider, "sam": sam_used,
                "stable_poses": stable_poses.params},
        mesh=mesh,
        _run=run,
    )
