"""Active scanning guided by stable poses: turn the object over and scan what the table hid.

An object on a table always hides the part that touches it: an overturned chair hides its seat.
The paper (Meng et al., "Prepare the Chair for the Bear!", Sec. IV) completes the model actively:

1. scan the object as it lies and reconstruct it: an *incomplete* model;
2. imagine the incomplete model's stable poses (:func:`chairprep.imagine_stable_poses`);
3. pick the stable pose that differs most, perceptibly, from the current one
   (:func:`next_best_pose`: the largest ``d_pcp``), so that what faced the table faces up;
4. move the object into a pose of that coset and scan again;
5. estimate how the object moved between the two scans from the tags on its handles (tracked
   by the wrist camera), refine by ICP between the two reconstructions;
6. fuse every depth image of both scans in one frame: the *complete* model.

:func:`active_reconstruction` runs all of it on the digital twin. The robot's grasp-and-turn
is the physics engine: the object is dropped in the chosen orientation and settles
(:func:`~chairprep.perception.place_on_table`), as the real object does when the gripper lets go.

Frames
------
*World frame k* (k = 1, 2): the world of scan k, z up, table top at z = 0, metres; the object
rests in ``scenes[k - 1]``'s pose. The incomplete model is in world frame 1, so its "file frame"
is world frame 1 and its stable poses' rotations map world-1 coordinates to a resting pose. The
object's motion between the scans is ``T_second_from_first``: ``p_world2 = T @ [p_world1, 1]``
for a point fixed on the object. The complete model is given in world frame 1 -- the object as
it rested initially -- so it lies where the incomplete one does and can be compared with it.
"""

from __future__ import annotations

import math
import numbers
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import trimesh

from ..errors import InputError
from ..poses import as_rotation, perceptible_difference
from .camera import DepthNoise, _inverse, _seed
from .reconstruction import Reconstruction, _transform_plane, fuse_scans, reconstruct
from .registration import Registration, default_voxel_sizes, global_estimate, register, transform_error
from .scene import DEFAULT_TABLE_SIZE, place_on_table, scan
from .tags import TagDetection, _check_handles, detect_tags

__all__ = [
    "ActiveReconstruction",
    "active_reconstruction",
    "next_view_pose",
    "complete_model",
    "next_best_pose",
    "tag_transform",
    "exterior_surface_samples",
    "coverage",
]

# Stable poses whose d_pcp from the current pose is within this of the largest are ties (the
# coset tolerance of stable-pose imagination, radians): perceptibly the same, so the more
# probable one, which the robot is likelier to get the object to rest in, is chosen.
_TIE_TOLERANCE = 0.05


# --------------------------------------------------------------------------------------------
# Next best pose
# --------------------------------------------------------------------------------------------


def next_best_pose(stable_poses: Any, current_rotation: Any = None, *,
                   tolerance: float = _TIE_TOLERANCE) -> tuple[int, float]:
    """The stable pose that differs most, perceptibly, from the object's current pose.

    ``d_pcp(R_current, R_i) = arccos(n_z^T R_i R_current^T n_z)`` is the angle between the
    world's vertical as seen from the object in the two poses: the pose with the largest one turns
    what faced the table (and was hidden) towards the cameras; pi is an upside-down flip.

    Parameters
    ----------
    stable_poses : StablePoseResult or sequence of StablePose
        Candidate poses (anything with a (3, 3) ``rotation`` from the object's frame to the
        world and a ``probability``).
    current_rotation : (3, 3) array_like, optional
        The object's current orientation, same object frame to the world; identity by default
        (a reconstruction is in the world frame of its scan, so its current pose is the
        identity).
    tolerance : float
        Poses whose ``d_pcp`` is within this of the largest tie, radians (default 0.05, the
        coset tolerance of :func:`chairprep.imagine_stable_poses`); among ties the more probable
        wins (then the earlier).

    Returns
    -------
    index : int
        Index of the chosen pose in ``stable_poses``.
    d_pcp : float
        Its perceptible difference from the current pose, radians in [0, pi].

    Raises
    ------
    InputError
        No candidate, a candidate without a valid rotation or probability, a bad current
        rotation or tolerance.
    """
    R0 = np.eye(3) if current_rotation is None else as_rotation(current_rotation, "current_rotation")
    if isinstance(tolerance, bool) or not isinstance(tolerance, numbers.Real) \
            or not (math.isfinite(tolerance) and 0.0 <= tolerance < math.pi):
        raise InputError(f"tolerance must be in [0, pi) radians, got {tolerance!r}")
    try:
        poses = list(stable_poses)
    except TypeError:
        raise InputError(
            f"stable_poses must be a StablePoseResult or a sequence of StablePose, got {type(stable_poses).__name__}"
        ) from None
    if not poses:
        raise InputError("stable_poses is empty: there is no pose to move the object into")
    d = np.empty(len(poses))
    p = np.empty(len(poses))
    for i, pose in enumerate(poses):
        if not hasattr(pose, "rotation"):
            raise InputError(f"stable_poses[{i}] has no rotation (give StablePose objects)")
        d[i] = perceptible_difference(R0, as_rotation(pose.rotation, f"stable_poses[{i}].rotation"))
        prob = getattr(pose, "probability", 0.0)
        if isinstance(prob, bool) or not isinstance(prob, numbers.Real) or not math.isfinite(prob):
            raise InputError(f"stable_poses[{i}].probability must be a finite number, got {prob!r}")
        p[i] = float(prob)
    ties = np.flatnonzero(d >= d.max() - tolerance)
    best = int(ties[np.argmax(p[ties])])  # argmax: the first of equally probable ties
    return best, float(d[best])


# --------------------------------------------------------------------------------------------
# Motion from tags
# --------------------------------------------------------------------------------------------


def _mean_rotation(rotations: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(rotations).mean().as_matrix()


def _tag_poses(detections: Sequence[TagDetection]) -> dict[int, np.ndarray]:
    """Per tag id, the mean of its detected poses over the frames that saw it."""
    by_id: dict[int, list[np.ndarray]] = {}
    for det in detections:
        by_id.setdefault(det.tag_id, []).append(np.asarray(det.T_world_tag))
    out = {}
    for tag_id, Ts in by_id.items():
        Ts = np.array(Ts)
        T = np.eye(4)
        T[:3, :3] = _mean_rotation(Ts[:, :3, :3])
        T[:3, 3] = Ts[:, :3, 3].mean(axis=0)
        out[tag_id] = T
    return out


def tag_transform(first: Sequence[TagDetection], second: Sequence[TagDetection]) -> np.ndarray | None:
    """The object's motion between two scans from the tags seen in both.

    Each tag's pose is averaged over the frames of a scan that saw it; for every tag id seen in
    both scans, ``T_k = T_world2_tag · inv(T_world1_tag)``; the result's rotation is the mean
    of the ``T_k``'s rotations (chordal mean) and its translation the mean of
    ``p2_k - R p1_k``, the translation that best maps the tag centres of scan 1 onto those of
    scan 2 under that rotation.

    Parameters
    ----------
    first, second : sequence of TagDetection
        Detections of the two scans (:func:`~chairprep.perception.tags.detect_tags`), world
        frames 1 and 2.

    Returns
    -------
    (4, 4) float64 or None
        ``T_second_from_first`` (world 1 to world 2, metres), or None when no tag id is seen in
        both scans.
    """
    for what, dets in (("first", first), ("second", second)):
        for d in dets:
            if not isinstance(d, TagDetection):
                raise InputError(f"{what} must hold TagDetection objects, got {type(d).__name__}")
    a, b = _tag_poses(first), _tag_poses(second)
    common = sorted(set(a) & set(b))
    if not common:
        return None
    R = _mean_rotation(np.array([b[k][:3, :3] @ a[k][:3, :3].T for k in common]))
    t = np.mean([b[k][:3, 3] - R @ a[k][:3, 3] for k in common], axis=0)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


# --------------------------------------------------------------------------------------------
# The pipeline
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ActiveReconstruction:
    """The result of :func:`active_reconstruction` (see the module notes for the frames).

    Attributes
    ----------
    initial : Reconstruction
        The first scan's reconstruction, world frame 1: the incomplete model.
    complete : Reconstruction
        Every depth image of both scans fused
        (:func:`~chairprep.perception.reconstruction.fuse_scans`), then expressed in world frame
        1 (the object as it rested initially; compare it with ``initial`` directly), without
        specks (connected pieces of less than 5 % of its faces). What touched the table in one
        scan comes from the other; only what both tables hid (or no camera saw) is missing.
        ``table_plane`` is the first scan's table (that of world frame 1),
        ``params["table_planes"]`` both tables in world frame 1.
    second : Reconstruction
        The second scan's own reconstruction, world frame 2.
    scenes : (Scene, Scene)
        The two scenes: the object's true poses in the two scans (ground truth).
    frames : (tuple of DepthFrame, tuple of DepthFrame)
        Both scans, in world frames 1 and 2.
    stable_poses : StablePoseResult
        Stable poses imagined on the incomplete model (its file frame is world frame 1).
    next_pose_index : int
        Index of the chosen pose in ``stable_poses`` (:func:`next_best_pose`).
    d_pcp : float
        Its perceptible difference from the initial pose, radians.
    drop_rotation : (3, 3) float64
        Orientation (true mesh file frame to world) in which the object was released for the
        second scan: the chosen pose's rotation times the first scene's rotation.
    T_second_from_first : (4, 4) float64
        The estimated motion of the object, world 1 to world 2 (tags or commanded rotation, then
        ICP), the transform the scans were fused with.
    T_true : (4, 4) float64
        The true motion, ``scenes[1].T_world_object @ inv(scenes[0].T_world_object)``
        (evaluation only; nothing in the pipeline reads it).
    tag_estimate : (4, 4) float64 or None
        The motion from the tags alone (:func:`tag_transform`), None when no tag was seen in
        both scans.
    initial_guess : (4, 4) float64
        Where the ICP that won started: ``tag_estimate``, or else the commanded motion or the
        global estimate (see :func:`active_reconstruction`).
    guess_source : str
        ``"tags"``, ``"commanded"`` or ``"global"``.
    registration : Registration
        The ICP result (its transform is ``T_second_from_first``).
    detections : (tuple of TagDetection, tuple of TagDetection)
        Tags seen in each scan.
    timings : dict of str to float
        Wall time of every step, seconds: ``place_1``, ``scan_1``, ``reconstruct_1``,
        ``stable_poses``, ``place_2``, ``scan_2``, ``reconstruct_2``, ``tags``,
        ``registration``, ``fusion`` and ``total``.
    params : dict
        The seed and the seeds derived from it, the stable-pose options, ``load_warnings``
        (warnings raised while imagining on the incomplete model: load_mesh's note that it is
        open, expected and not re-issued), the number of handles, and the speck faces dropped
        from the incomplete model before imagination.

    Notes
    -----
    Arrays are read-only. Instances compare by identity.
    """

    initial: Reconstruction
    complete: Reconstruction
    second: Reconstruction
    scenes: tuple
    frames: tuple
    stable_poses: Any = field(repr=False)
    next_pose_index: int
    d_pcp: float
    drop_rotation: np.ndarray
    T_second_from_first: np.ndarray
    T_true: np.ndarray
    tag_estimate: np.ndarray | None
    initial_guess: np.ndarray
    guess_source: str
    registration: Registration
    detections: tuple = field(repr=False)
    timings: dict = field(repr=False)
    params: dict = field(repr=False)

    def __post_init__(self) -> None:
        for name in ("drop_rotation", "T_second_from_first", "T_true", "tag_estimate", "initial_guess"):
            value = getattr(self, name)
            if value is not None:
                array = np.array(value, dtype=np.float64)
                array.setflags(write=False)
                object.__setattr__(self, name, array)

    def registration_error(self) -> tuple[float, float]:
        """``(translation m, rotation rad)`` of ``T_second_from_first`` against ``T_true``: the
        displacement of the incomplete model's centroid and the rotation angle
        (:func:`~chairprep.perception.registration.transform_error`)."""
        return transform_error(self.T_second_from_first, self.T_true, self.initial.points)

    def tag_error(self) -> tuple[float, float] | None:
        """As :meth:`registration_error`, for ``tag_estimate``; None without one."""
        if self.tag_estimate is None:
            return None
        return transform_error(self.tag_estimate, self.T_true, self.initial.points)


# Connected pieces of a reconstructed surface with less than this fraction of its faces are
# specks (a few triangles of fused noise that DBSCAN kept with the object, or a thin part seen
# apart from the rest, like an armrest 1 cm off the reconstructed seat, measured 3.5 % of the
# faces): dropped before the surface goes to imagination, whose load_mesh refuses meshes of
# several far-apart objects.
_SPECK_FRACTION = 0.05
# Without tags, ICP from the global estimate replaces ICP from the commanded motion only when its
# fitness is this much (relative) higher: a symmetric object fits both ways about equally, and
# then the commanded motion, right up to the symmetry, is kept.
_GLOBAL_MARGIN = 0.2
# ...and only when it is less than this far from the commanded motion: an object settles a little
# away from where it was put down (a shell chair rolled 25 degrees on), it does not turn over; a
# symmetric object fits as well (or better: a box's scans paired 20 % more points) turned by its
# symmetry, 90 or 180 degrees.
_GLOBAL_MAX_TURN = math.radians(60.0)


def _without_specks(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, int]:
    """A copy of ``mesh`` without its specks, and the number of faces dropped.

    Specks are parts of less than 5% of the faces; then, of what is left, only the largest
    group of parts that :func:`~chairprep.load_mesh` takes for one object (parts within 2% of
    the largest extent of each other) is kept: a piece seen apart from the rest (a leg whose
    joint to the seat no camera saw) would otherwise make the model two objects."""
    from ..mesh import _obb_rotation, _object_groups

    if len(mesh.faces) == 0:
        return mesh.copy(), 0
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(mesh.faces))
    sizes = np.bincount(labels)
    # A reconstruction broken into many small parts has no part above the fraction: its
    # largest part is then the object, not a speck.
    keep = sizes[labels] >= min(_SPECK_FRACTION * len(mesh.faces), sizes.max())
    out = mesh.copy() if keep.all() else mesh.submesh([np.flatnonzero(keep)], append=True)
    parts, groups, _ = _object_groups(out, float(_obb_rotation(out.vertices)[1].max()))
    if groups.max() > 0:
        faces_per_group = np.bincount(groups, weights=[len(p) for p in parts])
        largest = np.concatenate([p for p, g in zip(parts, groups) if g == np.argmax(faces_per_group)])
        out = out.submesh([np.sort(largest)], append=True)
    return out, len(mesh.faces) - len(out.faces)


def _commanded_motion(points: np.ndarray, pose: Any) -> np.ndarray:
    """The motion the robot commanded: into the stable pose ``pose`` of the model whose points
    (world frame 1) are ``points``, put down with its footprint centred at x = y = 0.

    The pose's rotation and resting height come from imagination on the model; the footprint is
    centred as :func:`~chairprep.perception.place_on_table` centres the object's. The model's
    footprint differs from the object's by what the first scan missed, a few millimetres.
    """
    R, p = np.array(pose.rotation), np.array(pose.position)
    moved = points @ R.T + p
    low, high = moved.min(axis=0), moved.max(axis=0)
    return _rigid_transform_of(R, p - np.r_[(low[:2] + high[:2]) / 2.0, 0.0])


def _derived_seed(seed: int, *path: int) -> int:
    return int(np.random.SeedSequence([seed, *path]).generate_state(1, np.uint32)[0])


def _rigid_transform_of(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def next_view_pose(initial: Reconstruction, *, seed: int = 0, **stable_pose_kwargs):
    """Steps 2 of :func:`active_reconstruction`: imagine the incomplete model's stable poses and
    choose the one that shows what the table hid.

    Returns ``(stable_poses, index, d_pcp, load_warnings, speck_faces_dropped)``: the
    :class:`~chairprep.imagination.StablePoseResult` of the model without its specks (its file
    frame is the scan's world frame), the index :func:`next_best_pose` chose from the identity,
    its d_pcp (radians), what load_mesh warned about the open model (recorded, not re-issued),
    and how many speck faces were dropped.
    """
    from ..imagination import imagine_stable_poses

    with warnings.catch_warnings(record=True) as caught:
        # The incomplete model is open (the table hid its bottom): load_mesh says so and fills
        # it with voxels. Expected; recorded rather than re-issued.
        warnings.simplefilter("always")
        for_imagination, n_specks = _without_specks(initial.mesh)
        stable = imagine_stable_poses(for_imagination, seed=seed, **stable_pose_kwargs)
    index, d_pcp = next_best_pose(stable, np.eye(3))
    return stable, index, d_pcp, [str(w.message) for w in caught], n_specks


def complete_model(initial: Reconstruction, second: Reconstruction, frames1: Sequence, frames2: Sequence,
                   guess: np.ndarray, *, seed: int = 0, timings: dict | None = None,
                   global_search: bool = False) -> tuple[Registration, Reconstruction]:
    """Steps 5 and 6 of :func:`active_reconstruction`: refine the object's motion between the
    scans by ICP from ``guess`` (world 1 to world 2), fuse both scans and express the complete
    model in world frame 1 without specks. Returns ``(registration, complete)``; ``timings``
    (optional) receives ``registration`` and ``fusion`` seconds.

    ``global_search``: ``guess`` is only the commanded motion (no tags seen in both scans), which
    is wrong when the object did not rest where it was put down; ICP also runs from
    :func:`~chairprep.perception.registration.global_estimate`, and the result whose fitness is
    higher by more than ``_GLOBAL_MARGIN`` (20%), and that is within 60 degrees of ``guess``,
    wins; ``complete.params["registration_start"]``
    says which ICP start won, ``"guess"`` or ``"global"``."""
    timings = {} if timings is None else timings
    # Both first estimates are within a few millimetres and a degree or so (measured: 1-4 mm),
    # so the coarsest default level (3 cm voxels for a chair) is skipped: there, surfaces seen
    # in one scan only pair with others a voxel or two away. The reconstructions' outward vertex
    # normals keep the underside of a seat (seen in one scan) from pairing with its top (seen in
    # the other).
    t = time.perf_counter()
    voxels = default_voxel_sizes(second.points)[1:]
    normals = dict(source_normals=initial.mesh.vertex_normals, target_normals=second.mesh.vertex_normals)
    start = "guess"
    registration = register(initial.points, second.points, guess, voxel_sizes=voxels, **normals)
    if global_search:
        T_global, _ = global_estimate(initial.points, second.points, seed=seed, **normals)
        try:
            other = register(initial.points, second.points, T_global, voxel_sizes=voxels, **normals)
        except InputError:  # no pairs at all from there: the global estimate was wrong
            other = None
        if (other is not None and other.fitness > registration.fitness * (1.0 + _GLOBAL_MARGIN)
                and transform_error(other.transform, guess)[1] < _GLOBAL_MAX_TURN):
            registration, start, guess = other, "global", T_global
    timings["registration"] = time.perf_counter() - t
    T = np.array(registration.transform)
    t = time.perf_counter()
    fused = fuse_scans([frames1, frames2], [T, np.eye(4)], reference=1, seed=seed)
    timings["fusion"] = time.perf_counter() - t
    T_first_from_second = _inverse(T)
    model, n_specks_complete = _without_specks(fused.mesh)
    model.apply_transform(T_first_from_second)
    complete = Reconstruction(
        mesh=model, points=model.vertices.copy(), table_plane=initial.table_plane,
        timings=fused.timings, params={**fused.params, "frame": "world frame of the first scan",
                                       "table_planes": [_transform_plane(np.asarray(p), T_first_from_second).tolist()
                                                        for p in fused.params["table_planes"]],
                                       "speck_faces_dropped": n_specks_complete,
                                       "registration_start": start, "initial_guess": np.asarray(guess).tolist()})
    return registration, complete


def active_reconstruction(
    mesh: Any,
    rotation: Any = None,
    *,
    handles: Sequence[Any] = (),
    seed: int = 0,
    viewpoints: Sequence[Any] | None = None,
    noise: DepthNoise | None = None,
    stable_pose_kwargs: dict | None = None,
    table_size: Sequence[float] = DEFAULT_TABLE_SIZE,
) -> ActiveReconstruction:
    """Scan an object, turn it into the most different stable pose, scan again, and fuse both scans.

    Steps (see the module notes for the frames):

    1. :func:`~chairprep.perception.place_on_table` ``(mesh, rotation)``, :func:`scan`,
       :func:`reconstruct`: the incomplete model, world frame 1.
    2. :func:`chairprep.imagine_stable_poses` on the incomplete model without its specks
       (connected pieces of less than 5 % of its faces, which :func:`chairprep.load_mesh`
       would take for other objects), on the paper's 15 x 15 drop grid unless
       ``stable_pose_kwargs`` says otherwise (the drops take a fraction of a second; loading
       the open model, which :func:`chairprep.load_mesh` fills with voxels, and its convex
       decomposition take about a second), and :func:`next_best_pose` from the identity (the
       incomplete model's own pose). What load_mesh warns about the open model is recorded
       in ``params["load_warnings"]``, not re-issued.
    3. The twin moves the object into the chosen coset: the chosen pose's rotation ``R_s`` maps
       world-1 coordinates to the resting pose, so the true mesh is released at
       ``R_s @ scenes[0].rotation`` and settles (:func:`place_on_table`); scan and reconstruct
       again, world frame 2.
    4. The motion's first estimate: from the tags seen in both scans
       (:func:`~chairprep.perception.tags.detect_tags`, :func:`tag_transform`); when no tag is
       seen in both -- the tags under a chair's seat face the table once it stands upright --
       the commanded motion: the chosen pose (rotation ``R_s``, resting position from
       imagination on the incomplete model) with the model's footprint centred at x = y = 0, where
       :func:`place_on_table` puts the object (the incomplete model's footprint is the object's
       but for what the first scan missed: a few millimetres off).
    5. :func:`~chairprep.perception.registration.register` the incomplete model's points to the
       second reconstruction's from that estimate, with their outward vertex normals (pairs
       facing different ways are rejected: a seat's underside, seen in one scan only, never
       pairs with its top) and on the two finer default voxel sizes: ``T_second_from_first``.
       Without tags the object may have settled in another coset than imagined (the
       incomplete model misled imagination, or it rolled on): then the commanded estimate is
       wrong, so ICP also runs from a guess-free
       :func:`~chairprep.perception.registration.global_estimate` (FPFH features, RANSAC), and
       the result that fits at least 20 % more of the points wins (``guess_source ==
       "global"``) if it is within 60 degrees of the commanded motion (a symmetric object fits
       turned by its symmetry too: a box's scans paired 20 % more points turned by 180
       degrees). Measured on a shell chair that rolled 25 degrees past the commanded pose: 10 cm
       / 27 degrees off from the commanded estimate, 6 mm / 0.4 degrees from the global one.
    6. :func:`~chairprep.perception.reconstruction.fuse_scans` of both scans in world frame 2
       (scan-1 cameras at ``T @ T_world1_camera``; each scan's table removed in its own world
       frame), then the model is moved to world frame 1 by ``inv(T)``, and specks (pieces of
       less than 5 % of its faces) are dropped, so that it can go to imagination as it is.

    Parameters
    ----------
    mesh : trimesh.Trimesh, chairprep.Mesh, path or (vertices, faces)
        The true object in its file frame, metres (what :func:`chairprep.load_mesh` reads). Not
        modified.
    rotation : (3, 3) array_like, optional
        Orientation (file frame to world) in which the object is first put on the table;
        identity by default.
    handles : sequence of Handle
        The object's handles with their tags, poses in the mesh's file frame
        (``generate(...).handles``); empty (default) for an object without tags.
    seed : int
        Seed of everything: the drops, the scans' noise, the tag detector, imagination, RANSAC.
    viewpoints : sequence of (4, 4) array_like, optional
        Camera poses of both scans (world frames 1 and 2); default
        :func:`~chairprep.perception.scene.default_viewpoints` around the object in each scan.
    noise : DepthNoise, optional
        Depth noise of both scans; default ``DepthNoise()``.
    stable_pose_kwargs : dict, optional
        Options of :func:`chairprep.imagine_stable_poses` on the incomplete model (e.g.
        ``{"n_pitch": 12, "n_roll": 12}``); not ``drop_rotations`` or ``seed``.
    table_size : (3,) float
        Table (x, y, thickness) in metres, as for :func:`place_on_table` (an adult-size chair
        lying on its side needs more than the default 1.2 m × 0.8 m).

    Returns
    -------
    ActiveReconstruction

    Raises
    ------
    InputError
        Bad mesh, rotation, handles, seed, viewpoints, noise or options.
    SimulationError
        A drop did not settle, or no stable pose could be imagined on the incomplete model.
    ReconstructionError
        A scan could not be reconstructed.
    """
    from ..mesh import Mesh, load_mesh

    t_start = time.perf_counter()
    seed = _seed(seed)
    R0 = np.eye(3) if rotation is None else as_rotation(rotation, "rotation")
    handles = tuple(_check_handles(handles))
    if noise is not None and not isinstance(noise, DepthNoise):
        raise InputError(f"noise must be a DepthNoise or None, got {type(noise).__name__}")
    if stable_pose_kwargs is None:
        stable_pose_kwargs = {}
    if not isinstance(stable_pose_kwargs, dict):
        raise InputError(f"stable_pose_kwargs must be a dict of imagine_stable_poses options, "
                         f"got {type(stable_pose_kwargs).__name__}")
    for key in ("drop_rotations", "seed"):
        if key in stable_pose_kwargs:
            raise InputError(f"stable_pose_kwargs must not set {key!r}: the grid search needs the grid, "
                             "and the seed comes from seed")
    options = dict(stable_pose_kwargs)
    if viewpoints is not None:
        if isinstance(viewpoints, np.ndarray) and viewpoints.ndim == 2:
            raise InputError("viewpoints must be a list of (4, 4) poses; wrap a single pose in a list")
        try:
            viewpoints = list(viewpoints)  # used twice: a generator would be empty the second time
        except TypeError:
            raise InputError("viewpoints must be a list of (4, 4) camera poses") from None
    loaded = mesh if isinstance(mesh, Mesh) else load_mesh(mesh)
    timings: dict[str, float] = {}
    seeds = {"scan_1": _derived_seed(seed, 1), "scan_2": _derived_seed(seed, 2),
             "tags_1": _derived_seed(seed, 3), "tags_2": _derived_seed(seed, 4)}

    def timed(name, fn, *args, **kwargs):
        t = time.perf_counter()
        out = fn(*args, **kwargs)
        timings[name] = time.perf_counter() - t
        return out

    # 1. The object as it lies: the incomplete model.
    scene1 = timed("place_1", place_on_table, loaded, R0, seed, table_size=table_size)
    frames1 = tuple(timed("scan_1", scan, scene1, viewpoints, None, noise, seeds["scan_1"]))
    initial = timed("reconstruct_1", reconstruct, frames1, seed=seed)

    # 2. Its stable poses, and the one most different from the current pose.
    t = time.perf_counter()
    stable, index, d_pcp, load_warnings, n_specks = next_view_pose(initial, seed=seed, **options)
    timings["stable_poses"] = time.perf_counter() - t

    # 3. Turn the object into that coset (release it in the chosen orientation), scan again.
    R_s = np.array(stable[index].rotation)
    drop_rotation = R_s @ scene1.rotation
    scene2 = timed("place_2", place_on_table, loaded, drop_rotation, seed, table_size=table_size)
    frames2 = tuple(timed("scan_2", scan, scene2, viewpoints, None, noise, seeds["scan_2"]))
    second = timed("reconstruct_2", reconstruct, frames2, seed=seed)

    # 4. First estimate of the motion.
    t = time.perf_counter()
    detections = (detect_tags(scene1, frames1, handles, seed=seeds["tags_1"]),
                  detect_tags(scene2, frames2, handles, seed=seeds["tags_2"]))
    tag_estimate = tag_transform(*detections)
    if tag_estimate is not None:
        guess, source = tag_estimate, "tags"
    else:
        guess, source = _commanded_motion(initial.points, stable[index]), "commanded"
    timings["tags"] = time.perf_counter() - t

    # 5-6. ICP refinement, then fusion of both scans.
    registration, complete = complete_model(initial, second, frames1, frames2, guess, seed=seed, timings=timings,
                                            global_search=source == "commanded")
    if complete.params["registration_start"] == "global":
        source, guess = "global", np.array(complete.params["initial_guess"])
    T = np.array(registration.transform)
    T_true = scene2.T_world_object @ _inverse(scene1.T_world_object)
    timings["total"] = time.perf_counter() - t_start
    return ActiveReconstruction(
        initial=initial, complete=complete, second=second, scenes=(scene1, scene2), frames=(frames1, frames2),
        stable_poses=stable, next_pose_index=index, d_pcp=d_pcp, drop_rotation=drop_rotation,
        T_second_from_first=T, T_true=T_true, tag_estimate=tag_estimate, initial_guess=guess,
        guess_source=source, registration=registration, detections=detections, timings=timings,
        params={"seed": seed, "derived_seeds": seeds, "stable_pose_options": options,
                "load_warnings": load_warnings, "n_handles": len(handles),
                "initial_speck_faces_dropped": n_specks})


# --------------------------------------------------------------------------------------------
# Evaluation
# --------------------------------------------------------------------------------------------


def exterior_surface_samples(mesh: Any, n: int = 50_000, *, seed: int = 0, n_directions: int = 26) -> np.ndarray:
    """Points sampled uniformly on a mesh's surface, without those inside the solid.

    A mesh made of closed parts that touch face to face (the generated chairs: legs under a
    seat, handles on its underside) has faces inside the solid where parts meet; no camera can
    see them. A sample is kept when a ray from just outside it (0.5 mm along the face normal)
    escapes to infinity in at least one of ``n_directions`` fixed directions of its outward half
    space; a sample on an internal face starts inside the neighbouring part and never escapes.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Outward-oriented surface, metres. Not modified.
    n : int
        Samples drawn (area-weighted) before the internal ones are dropped.
    seed : int
        Seed of the sampling.
    n_directions : int
        Escape directions tried (seeded, spread over the sphere).

    Returns
    -------
    (m, 3) float64
        The exterior samples, ``m <= n``, in the mesh's frame.
    """
    import open3d as o3d

    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError("mesh must be a trimesh.Trimesh with faces")
    for what, value, lo in (("n", n, 1), ("n_directions", n_directions, 1)):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not lo <= value <= 10_000_000:
            raise InputError(f"{what} must be a positive integer, got {value!r}")
    seed = _seed(seed)
    points, faces = trimesh.sample.sample_surface(mesh, int(n), seed=seed)
    normals = np.asarray(mesh.face_normals)[faces]
    rays = o3d.t.geometry.RaycastingScene()
    rays.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
                       o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)))
    directions = np.random.default_rng([seed, 1]).standard_normal((int(n_directions), 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    start = points + 5e-4 * normals
    exterior = np.zeros(len(points), dtype=bool)
    for d in directions:
        # Only rays into the outward half space: the other half meets the sample's own face.
        ahead = normals @ d
        dirs = np.where(ahead[:, None] > 0, d, -d)
        cast = np.concatenate([start, dirs], axis=1).astype(np.float32)
        t_hit = rays.cast_rays(o3d.core.Tensor(cast))["t_hit"].numpy()
        exterior |= ~np.isfinite(t_hit) & (np.abs(ahead) > 1e-3)
    return points[exterior]


def coverage(model_points: Any, truth_points: Any, tolerance: float = 0.005) -> float:
    """Fraction of the true surface a model covers.

    Parameters
    ----------
    model_points : (n, 3) array_like
        The model (e.g. a reconstruction's vertices, which lie at most about half a voxel
        apart), metres.
    truth_points : (m, 3) array_like
        Samples of the true surface in the same frame, e.g. :func:`exterior_surface_samples`.
    tolerance : float
        A true sample is covered when a model point lies within this distance, metres
        (default 5 mm: the sensor noise plus half a 4.5 mm voxel).

    Returns
    -------
    float
        Covered fraction of ``truth_points``, in [0, 1].
    """
    from scipy.spatial import cKDTree

    from .reconstruction import _points

    model = _points(model_points, "model_points")
    truth = _points(truth_points, "truth_points")
    if isinstance(tolerance, bool) or not isinstance(tolerance, numbers.Real) or not (
            math.isfinite(tolerance) and tolerance > 0):
        raise InputError(f"tolerance must be a positive number of metres, got {tolerance!r}")
    distance = cKDTree(model).query(truth, distance_upper_bound=float(tolerance))[0]
    return float(np.mean(distance <= tolerance))
