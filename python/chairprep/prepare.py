"""The whole task: an unseen object on the table ends as a chair with a bear on it, or "not a chair".

:func:`prepare` runs the paper's loop on robots behind :mod:`chairprep.robots.interfaces` (the
simulated digital twin by default):

1. **scan** -- the arm moves the wrist camera through the reachable scan viewpoints;
2. **reconstruct** -- TSDF fusion: the incomplete model;
3. **imagine stable poses** of the incomplete model and pick the one that shows the hidden part
   best (largest ``d_pcp``);
4. **turn** -- the arm grasps a handle (seen by the tag tracker) and puts the object down in that
   pose (through intermediate stable poses if one move cannot);
5. **rescan**, **register** (tags, then ICP) and **fuse**: the complete model;
6. **imagine** sitting on the complete model: chair or not, functional pose, sitting poses;
7. (chair) **accessibility** -- the best sitting pose NAO can reach with the bear, and a
   functional pose ``h·g_f`` (turned and shifted on the table) where NAO's walk also plans;
8. **reorient** -- the arm puts the chair into that pose;
9. **walk** and **seat** -- NAO walks to its stance and lets go of the bear at the sitting pose;
10. **judge** (twin) -- physics decides whether the bear stays seated, supported by the back.

Every stage's result, timing and success flag goes into the :class:`PrepareReport`. A stage
that cannot succeed ends the run with a specific outcome, never a traceback.

Frames: the *model frame* is the world frame of the first scan (the incomplete and complete
models are meshes in it); ``T_world_model`` is the robot's estimate of the object's pose. World
z up, table top z = 0, metres, radians.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np
import trimesh

from .errors import ChairprepError, InputError, PlanningError, RobotError
from .robots.workcell import DEFAULT_WORKCELL, Workcell

__all__ = ["PrepareReport", "Stage", "prepare", "arm_viewpoints", "OUTCOMES"]

#: Possible ``PrepareReport.outcome`` values.
OUTCOMES = {
    "seated": "the object is a chair; it was prepared and the bear sits on it",
    "not_a_chair": "imagination found no way to sit on the object",
    "not_seated": "the chair was prepared, but the bear did not stay seated",
    "not_accessible": "no sitting pose NAO can reach, in any pose the arm can put the chair in",
    "not_reoriented": "the arm could not put the chair into the accessible pose",
    "failed": "a stage could not run (see the message)",
}

# Scan viewpoints the arm tries: rings around the object at these distances from its centre and
# elevations; each view also in four rolls about its optical axis (any roll sees the same).
_VIEW_RADII = (0.55, 0.45)
# The lowest ring sees the tags on the handles' ends under a seat (from higher up the seat's
# edge hides them); the higher rings see the top and the seat.
_VIEW_ELEVATIONS = np.radians([15.0, 30.0, 50.0, 70.0])
_VIEWS_PER_RING = (4, 3, 2, 1)
# Each ring looks at the object's centre lowered to this fraction of its height: aimed at the
# centre, the low ring's image of a tall object (a 0.64 m cube chair) ended 18 cm above the table
# on its near side, and the model had no lower sides.
_VIEW_AIM = (0.5, 1.0, 1.0, 1.0)
_VIEW_AZIMUTHS = 12
_MIN_VIEWS = 6
_MAX_VIEWS = 10
# The overview: the camera this far (m) from a point 0.2 m above the object's home, on the arm's
# side at this elevation, for the first image and for the looks where the object ran off it
# (closer: those look steeply down, and the arm reaches them only from nearer).
_OVERVIEW_ELEVATION = math.radians(70.0)
_OVERVIEW_RADII = (0.8, 0.7)
_TABLE_CLEARANCE = 0.015  # m: overview points below this are the table
# m around the object's home where the object is looked for: the corners of the largest object
# the arm handles (0.70 m square) are 0.495 m out.
_HOME_RADIUS = 0.5
_EDGE_BAND = 0.03  # m inside the table's edges where object points may be
_SEEN_CELL = 0.01  # m: grid of the object points the scan keeps clear of
# m between the arm and what the scan has seen of the object (or the model of it): more than
# the sensor's noise and the 1 cm grid, for what no view has seen yet.
_SCAN_MARGIN = 0.03
_MAX_EXTENT = 0.70  # m: larger objects are beyond the arm (and not child-size: those are up to 0.65 m)
# Accessibility: planar rotations (steps) and shifts (m) of the functional pose that are tried.
_ACCESS_YAWS = 12
_ACCESS_SHIFTS = ((0.0, 0.0), (0.06, 0.0), (0.0, 0.06), (0.0, -0.06))
_ACCESS_MAX_TURN = math.radians(90.0)  # sitting directions tried: within this of facing NAO's side
_ACCESS_SITTING_POSES = 3  # the best-ranked sitting poses tried
_ENVELOPE_VOXEL = 0.01  # m, the unseen space around a first scan's model (_turn_envelope)
_ENVELOPE_GROW = 0.02  # m the hull of the model and its shadow is grown by
_ENVELOPE_HANDLE_ROOM = 0.15  # m: half the side of the cube around a seen handle left to the model
_MIN_TURN_DPCP = math.radians(60.0)  # a turn shows what the table hid: its up direction moves this far
_LOOK_VIEWS = 3  # views of the tags between two moves (the lowest ring's, which see under a seat)
_MAX_MOVES = 4  # pick-and-place moves of one turn or reorientation, re-planned after each look
# Triangles of the model the imagined sitter meets. The convex pieces of an open, noisy
# reconstruction bridge the gaps a person sits in (measured on a four-leg and a round-seat chair:
# 2 correct sittings in the best orientation on the pieces, 6 on the triangles, as on the true
# meshes; a stool stays at 1); the full 40-70k triangles take 40-60 s where 4000 take 12-19 s.
SITTING_FACES = 4000
_STANDING_ANGLE = math.radians(10.0)  # up directions this close: the object already stands functional


@dataclass
class Stage:
    """One stage of the run: its name, whether it succeeded, wall time (s) and details."""

    name: str
    ok: bool
    seconds: float
    details: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"name": self.name, "ok": self.ok, "seconds": round(self.seconds, 3), "details": _jsonable(self.details)}


@dataclass
class PrepareReport:
    """The result of :func:`prepare`.

    Attributes
    ----------
    outcome : str
        One of :data:`OUTCOMES`.
    message : str
        What happened, in a sentence.
    is_chair : bool or None
        The verdict of imagination (None if it did not run).
    prepared : bool
        The chair stands in a functional and accessible pose.
    seated : bool or None
        The bear stayed seated (twin: physics and the annotators' rules; None on real robots,
        where a person judges).
    stages : list of Stage
    T_world_model_final : (4, 4) or None
        The robot's estimate of the final object pose (model frame to world).
    truth : dict
        Twin only: the true poses and errors, for evaluation (nothing in the loop reads it).
    timings : dict
        Seconds per stage and ``total``.
    artifacts : dict
        The run's objects for figures and recordings (not in the JSON): ``frames_1``,
        ``frames_2`` (DepthFrame tuples), ``incomplete_model``, ``complete_model`` (trimesh, model
        frame), ``imagination``, ``access`` (the accessible pose, seating and walk plans),
        ``twin`` (the SimulatedTwin, with its event log).
    """

    outcome: str
    message: str
    is_chair: bool | None = None
    prepared: bool = False
    seated: bool | None = None
    stages: list = field(default_factory=list)
    T_world_model_final: np.ndarray | None = None
    truth: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    artifacts: dict = field(default_factory=dict, repr=False)

    def stage(self, name: str) -> Stage | None:
        return next((s for s in self.stages if s.name == name), None)

    def to_dict(self) -> dict:
        return {
            "outcome": self.outcome,
            "message": self.message,
            "is_chair": self.is_chair,
            "prepared": self.prepared,
            "seated": self.seated,
            "convention": "metres, radians, world z up, table top z = 0; poses are 4x4 model-frame-to-world "
                          "(model frame = world frame of the first scan)",
            "T_world_model_final": None if self.T_world_model_final is None else np.asarray(self.T_world_model_final).tolist(),
            "stages": [s.to_dict() for s in self.stages],
            "truth": _jsonable(self.truth),
            "timings": {k: round(v, 3) for k, v in self.timings.items()},
        }

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), **kw)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


class _Stop(Exception):
    """Ends the run with an outcome (not an error of the program)."""

    def __init__(self, outcome: str, message: str):
        super().__init__(message)
        self.outcome, self.message = outcome, message


# --------------------------------------------------------------------------------------------
# Scanning with the arm
# --------------------------------------------------------------------------------------------


def _object_pixels(frame, workcell: Workcell) -> tuple[np.ndarray, np.ndarray]:
    """World point of every pixel (h, w, 3) and the mask of those that may be the object: above
    the table, near the object's home, inside the table's edges.

    Grazing views of the far table edge are noisy by more than the table clearance, hence the
    radius around home and the band along the table's edges."""
    pixels = _pixel_points(frame)
    near = np.linalg.norm(pixels[..., :2] - np.asarray(workcell.object_home), axis=-1) < _HOME_RADIUS
    # Pixels across the table's edge mix the edge with what lies beyond: they are not the object.
    inside = np.all(np.abs(pixels[..., :2]) < np.asarray(workcell.table_size[:2]) / 2 - _EDGE_BAND, axis=-1)
    return pixels, frame.valid & near & inside & (pixels[..., 2] > _TABLE_CLEARANCE)


def _seen_points(pixels: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(n, 3) world points of what one depth image shows of the object (``pixels`` and ``mask``
    of :func:`_object_pixels`), on a 1 cm grid, without isolated specks (fewer than 3 points in
    a cell): specks of noise would stretch a convex hull."""
    points = pixels[mask]
    if len(points) == 0:
        return points.reshape(0, 3)
    cells, inverse, counts = np.unique(np.floor(points / _SEEN_CELL).astype(np.int64), axis=0,
                                       return_inverse=True, return_counts=True)
    sums = np.zeros((len(cells), 3))
    np.add.at(sums, inverse.ravel(), points)
    keep = counts >= 3
    return sums[keep] / counts[keep, None]


def _runs_off(pixels: np.ndarray, mask: np.ndarray) -> list[np.ndarray]:
    """Where the object runs off the image (``pixels`` and ``mask`` of :func:`_object_pixels`):
    for each image border that at least 20 of its pixels touch (within 4 pixels), their mean
    world point."""
    h, w = mask.shape
    out = []
    bands = [(slice(0, 4), slice(None)), (slice(h - 4, h), slice(None)), (slice(None), slice(0, 4)),
             (slice(None), slice(w - 4, w))]
    for rows, cols in bands:
        m = mask[rows, cols]
        if m.sum() >= 20:
            out.append(pixels[rows, cols][m].mean(axis=0))
    return out


def _hull(points: np.ndarray, shadows: bool) -> trimesh.Trimesh:
    if shadows:
        low = points.copy()
        low[:, 2] = 0.0
        points = np.vstack([points, low])
    return trimesh.convex.convex_hull(points)


class _Surroundings:
    """What the arm keeps clear of while it scans an object it does not know yet: ``obstacles``
    (meshes, world) and the convex hull of the object points seen so far and of their shadows
    on the table (what was seen and everything under it, hidden by it: possibly the object),
    ``margin`` away. Every image adds its points (:func:`_seen_points`).

    Where a grown hull takes in the arm's own configuration (it got there without touching
    anything: the shadow of a table top takes in the arm's shoulder beside it), a move out is
    planned around the hull without shadows, and failing that around the hull it got there by
    (never around nothing)."""

    def __init__(self, panda, workcell: Workcell, obstacles: list, points, margin: float):
        self.panda, self.workcell, self.obstacles, self.margin = panda, workcell, list(obstacles), margin
        self.points = None
        self.fallbacks = 0
        self._scenes: list = []
        self.scene = self._scene(None, True)
        if points is not None:
            self.add(points)

    def _scene(self, points, shadows: bool):
        from .robots import franka

        hull = [_hull(points, shadows)] if points is not None and len(points) >= 4 else []
        return franka.CollisionScene(self.panda, table_size=tuple(self.workcell.table_size),
                                     obstacles=self.obstacles + hull, margin=self.margin)

    def add(self, points: np.ndarray) -> None:
        if len(points) == 0:
            return
        previous = self.points
        self.points = points if self.points is None else np.unique(np.vstack([self.points, points]).round(3), axis=0)
        _check_extent(self.points)
        self._scenes = [self.scene] if previous is not None else []
        self.scene = self._scene(self.points, True)

    def plan(self, q_now: np.ndarray, q_goal: np.ndarray, seed: int):
        from .robots import franka

        def scenes():
            yield self.scene
            if self.points is not None:
                yield self._scene(self.points, False)  # built only when the arm is in the shadows
            yield from self._scenes

        for k, scene in enumerate(scenes()):
            if scene.is_valid(q_now):
                self.fallbacks += k > 0
                return franka.plan(scene, q_now, q_goal, seed=seed)
        return franka.plan(self.scene, q_now, q_goal, seed=seed)  # raises: says what the start touches


def _overview(d: dict, robots, panda, workcell: Workcell, seed: int):
    """Depth images from high above the arm's side of the object's home: one looking at home,
    then one more wherever the object runs off that image (a table top wider than the view, a
    chair lying along the table toward the arm). Returns (frames, _Surroundings of what they
    show)."""
    from .perception.camera import look_at
    from .robots import franka

    home = np.array([workcell.object_home[0], workcell.object_home[1], 0.2])
    around = _Surroundings(panda, workcell, [], None, _SCAN_MARGIN)
    frames, targets, missed = [], [home], 0
    while targets:
        target = targets.pop(0)
        radius = _OVERVIEW_RADII[0 if not frames else 1]
        eye = home + radius * np.array([-math.cos(_OVERVIEW_ELEVATION), 0.0, math.sin(_OVERVIEW_ELEVATION)])
        q = panda.ik_camera(look_at(eye, target), franka.HOME, seed=seed)
        if q is None or not around.scene.is_valid(q):
            if not frames:
                raise _Stop("failed", "the arm cannot reach its overview pose above the object's place")
            missed += 1
            continue
        if not _move_or_retreat(robots.arm, around.plan(robots.arm.joint_positions(), q, seed)):
            if not frames:
                raise _Stop("failed", "the arm was stopped on its way to the overview pose above the object")
            missed += 1
            continue
        frames.append(robots.camera.capture())
        pixels, mask = _object_pixels(frames[-1], workcell)
        around.add(_seen_points(pixels, mask))
        if len(frames) == 1:
            targets = _runs_off(pixels, mask)
    points = around.points
    d.update(images=len(frames), missed_looks=missed, points=0 if points is None else len(points))
    if points is None or len(points) < 20:
        raise _Stop("failed", "the camera sees nothing on the table: there is no object to prepare")
    d["object_box"] = [points.min(axis=0).tolist(), points.max(axis=0).tolist()]
    return frames, around


def _check_extent(points: np.ndarray) -> None:
    # The sides of the smallest rectangle around the footprint, not of the world-aligned box: a
    # chair lying diagonally is no bigger than one lying straight.
    if len(points) >= 3:
        _, sides = trimesh.bounds.oriented_bounds_2D(points[:, :2])
    else:
        sides = np.ptp(points[:, :2], axis=0)
    extent = float(max(np.max(sides), points[:, 2].max()))
    if extent > _MAX_EXTENT:
        raise _Stop("failed", f"the object is too big for the arm: it is {extent:.2f} m across, the workcell "
                              f"handles objects up to {_MAX_EXTENT:.2f} m (child-size furniture)")


def _pixel_points(frame) -> np.ndarray:
    """(h, w, 3) world point of each pixel (NaN where the depth is invalid), metres."""
    out = np.full(frame.depth.shape + (3,), np.nan)
    v, u = np.nonzero(frame.valid)
    cam = frame.intrinsics.unproject(u, v, frame.depth[v, u])
    T = np.asarray(frame.T_world_camera)
    out[v, u] = cam @ T[:3, :3].T + T[:3, 3]
    return out


def arm_viewpoints(panda, scene, center: Sequence[float], *, seed: int = 0, max_views: int = _MAX_VIEWS):
    """Scan viewpoints around ``center`` that the arm reaches without collision.

    Candidates are rings at 0.55 m and 0.45 m from the centre (the lowest ring from the centre
    lowered to half its height, so that its images reach the table), at 15, 30, 50 and 70
    degrees elevation, 12 azimuths each, every view in four rolls about its optical axis; a view is kept
    when :meth:`Panda.ik_camera` solves it and the configuration is valid in ``scene``. At most
    one view per ring position is kept (the first radius and roll that works), then 4, 3, 2 and 1
    views per ring from the lowest up (spread over azimuth; a ring short of views passes its
    share up), at most ``max_views``.

    Returns
    -------
    list of (T_world_camera (4, 4), q (7,))
        In scanning order (by elevation, then azimuth), so consecutive views are close.
    """
    from .perception.camera import scan_viewpoints
    from .robots import franka

    found = []
    for el, aim in zip(_VIEW_ELEVATIONS, _VIEW_AIM):
        aimed = (center[0], center[1], center[2] * aim)
        for k in range(_VIEW_AZIMUTHS):
            az = 2 * math.pi * k / _VIEW_AZIMUTHS
            for r in _VIEW_RADII:
                T = scan_viewpoints(aimed, r, [el], [1], azimuth_offset=0.0)[0]
                # scan_viewpoints puts ring k's first camera at azimuth 0; turn it to az.
                Rz = np.eye(4)
                Rz[:2, :2] = [[math.cos(az), -math.sin(az)], [math.sin(az), math.cos(az)]]
                c = np.eye(4)
                c[:3, 3] = aimed
                T = c @ Rz @ np.linalg.inv(c) @ T
                q = None
                # Out of reach for the wrist whatever the roll: skip the IK (most candidates on
                # the far side are; a failing IK costs all its restarts).
                wrist = T[:3, 3] - np.asarray(panda.base)[:3, 3] - [0.0, 0.0, 0.333]
                if np.linalg.norm(wrist) > franka.REACH - 0.05:
                    continue
                for roll in (0.0, math.pi / 2, -math.pi / 2, math.pi):
                    Rr = np.eye(4)
                    Rr[:2, :2] = [[math.cos(roll), -math.sin(roll)], [math.sin(roll), math.cos(roll)]]
                    T_view = T @ Rr
                    q = panda.ik_camera(T_view, franka.HOME, seed=seed, restarts=4)
                    if q is not None and scene.is_valid(q):
                        found.append((float(el), az, T_view, q))
                        break
                    q = None
                if q is not None:
                    break
    # Spread over azimuth within each ring, most from the low rings; rings short of views leave
    # their share to the others.
    rings = [[v for v in found if v[0] == float(el)] for el in _VIEW_ELEVATIONS]
    quota = list(_VIEWS_PER_RING)
    for k, ring in enumerate(rings):
        spare = quota[k] - len(ring)
        if spare > 0 and k + 1 < len(quota):
            quota[k] -= spare
            quota[k + 1] += spare
    chosen = []
    for ring, n in zip(rings, quota):
        if ring and n > 0:
            idx = np.unique(np.round(np.linspace(0, len(ring) - 1, min(n, len(ring)))).astype(int))
            chosen += [ring[i] for i in idx]
    chosen = chosen[:max_views]
    return [(T, q) for _, _, T, q in chosen]


def _move_or_retreat(arm, path) -> bool:
    """Follow a scanning path; when the arm is stopped on the way (a Franka's collision reflex:
    it touched what no image had shown yet), retrace to where it started and say False.

    Scanning moves slowly through space next to an object it does not know yet; a touch there is
    an expected event a real cell recovers from, and the view is given up, not the run."""
    waypoints = path.interpolate()
    try:
        arm.follow(waypoints)
        return True
    except RobotError:
        q = arm.joint_positions()
        k = int(np.argmin(np.abs(waypoints - q).max(axis=1)))
        if np.abs(waypoints[k] - q).max() > 0.05:
            raise  # stopped off its path: nothing known to retrace
        if k > 0:
            arm.follow(waypoints[:k + 1][::-1])
        return False


def _scan(robots, panda, workcell: Workcell, around: _Surroundings, center, seed: int, details: dict, *,
          max_views: int = _MAX_VIEWS, min_views: int = _MIN_VIEWS) -> list:
    """Move the wrist camera through the arm's scan viewpoints and capture a depth image at each,
    keeping clear of ``around``, which every image grows: a view from one side shows what the
    first look missed (a chair's far legs, a part hidden under an overhang) before the arm moves
    round to it. A viewpoint that the grown hull now blocks is skipped, and so is one whose
    motion the arm's collision reflex stopped (:func:`_move_or_retreat`)."""
    views = arm_viewpoints(panda, around.scene, center, seed=seed, max_views=max_views)
    details["views"] = len(views)
    if len(views) < min_views:
        raise _Stop("failed", f"the arm reaches only {len(views)} scan viewpoints around the object "
                              f"(at least {min_views} are needed): it is too far from the arm")
    frames, plan_time, skipped, stopped = [], 0.0, 0, 0
    for _, q_view in views:
        if not around.scene.is_valid(q_view):
            skipped += 1
            continue
        t = time.perf_counter()
        path = around.plan(robots.arm.joint_positions(), q_view, seed)
        plan_time += time.perf_counter() - t
        if not _move_or_retreat(robots.arm, path):
            stopped += 1
            continue
        frames.append(robots.camera.capture())
        around.add(_seen_points(*_object_pixels(frames[-1], workcell)))
    t = time.perf_counter()
    home = around.plan(robots.arm.joint_positions(), np.asarray(workcell.arm_park, dtype=np.float64), seed)
    plan_time += time.perf_counter() - t
    robots.arm.follow(home.interpolate())
    details.update(planning_seconds=plan_time, skipped_views=skipped, stopped_views=stopped,
                   fallback_moves=around.fallbacks)
    if around.points is not None:
        details["object_box"] = [around.points.min(axis=0).tolist(), around.points.max(axis=0).tolist()]
    if len(frames) < min_views:
        raise _Stop("failed", f"the arm reached only {len(frames)} scan viewpoints clear of the object "
                              f"(at least {min_views} are needed)")
    return frames


# --------------------------------------------------------------------------------------------
# The loop
# --------------------------------------------------------------------------------------------


def prepare(
    mesh: Any = None,
    *,
    handles: Sequence[Any] = (),
    rotation: Any = None,
    seed: int = 0,
    workcell: Workcell = DEFAULT_WORKCELL,
    robots: Any = None,
    bear: Any = None,
    imagine_kwargs: dict | None = None,
    progress: Callable[[str], None] | None = None,
) -> PrepareReport:
    """Prepare an unseen object for the bear: scan, imagine, reorient, walk, seat, judge.

    Parameters
    ----------
    mesh : trimesh.Trimesh, chairprep.Mesh, path or (vertices, faces), optional
        The true object for the simulated twin (metres, file frame; not modified). The loop never
        reads it: only the twin does. Leave it out when ``robots`` are real.
    handles : sequence of Handle
        The object's tagged handles, poses in the mesh file frame (twin only; real handles are
        where they are).
    rotation : (3, 3) array_like, optional
        Twin only: orientation (file frame to world) in which the object is first put on the
        table; physics decides where it rests. Identity by default.
    seed : int
        Seed of the twin and of every planner and imagination.
    workcell : Workcell
        Where the table, the arm and NAO are.
    robots : object with ``arm``, ``camera``, ``tracker``, ``humanoid``, optional
        Real robots (:mod:`chairprep.robots.adapters`); by default a
        :class:`~chairprep.robots.twin.SimulatedTwin` of ``mesh``.
    bear : TeddyBear, optional
        The bear NAO carries (its size matters to the seating plan); the twin's by default.
    imagine_kwargs : dict, optional
        Options of :func:`chairprep.imagine` on the complete model.
    progress : callable(str), optional
        Called with each stage's name as it starts.

    Returns
    -------
    PrepareReport

    Raises
    ------
    InputError
        Bad arguments (a mesh that cannot be loaded, a bad rotation, both or neither of ``mesh``
        and ``robots``). Everything after the start ends in the report's outcome instead.
    """
    from .robots.twin import SimulatedTwin

    if (mesh is None) == (robots is None):
        raise InputError("give the object's mesh (to run on the simulated twin) or real robots, not both")
    if not isinstance(workcell, Workcell):
        raise InputError(f"workcell must be a Workcell, got {type(workcell).__name__}")
    if imagine_kwargs is not None and not isinstance(imagine_kwargs, dict):
        raise InputError("imagine_kwargs must be a dict of chairprep.imagine options")
    if robots is None:
        # What the user gave is checked before anything runs: these raise, the stages report.
        from .mesh import Mesh, load_mesh
        from .poses import as_rotation

        if rotation is not None:
            rotation = as_rotation(rotation, "rotation")
        if not isinstance(mesh, Mesh):
            mesh = load_mesh(mesh)
    else:
        for name in ("arm", "camera", "tracker", "humanoid"):
            if not hasattr(robots, name):
                raise InputError(f"robots must have an {name!r} (see chairprep.robots.interfaces)")
    t_start = time.perf_counter()
    twin = None
    stages: list[Stage] = []
    report = PrepareReport(outcome="failed", message="", stages=stages)
    current = {"stage": None}

    def run(name: str, fn, *args, **kwargs):
        if progress is not None:
            progress(name)
        current["stage"] = name
        details: dict = {}
        t = time.perf_counter()
        try:
            out = fn(details, *args, **kwargs)
        except _Stop:
            stages.append(Stage(name, False, time.perf_counter() - t, details))
            raise
        except (ChairprepError, ValueError, RuntimeError) as exc:
            stages.append(Stage(name, False, time.perf_counter() - t, {**details, "error": str(exc)}))
            raise _Stop("failed", f"{name}: {exc}") from exc
        stages.append(Stage(name, True, time.perf_counter() - t, details))
        return out

    try:
        if robots is None:
            def place(d):
                tw = SimulatedTwin(mesh, handles=handles, rotation=rotation, workcell=workcell, seed=seed,
                                   bear=bear)
                d["T_world_object_true"] = tw.T_world_object.copy()
                d["object_mass"] = tw.object_mass
                return tw
            twin = run("place", place)
            robots = twin.robots()
            bear = twin.bear
        elif bear is None:
            from .robots.bear import TeddyBear

            bear = TeddyBear()
        report.artifacts["twin"] = twin
        _loop(run, robots, workcell, bear, seed, imagine_kwargs or {}, report, twin)
    except _Stop as stop:
        report.outcome, report.message = stop.outcome, stop.message
    report.timings = {s.name: s.seconds for s in stages}
    report.timings["total"] = time.perf_counter() - t_start
    if twin is not None:
        report.truth.setdefault("T_world_object_final", twin.T_world_object.copy())
    return report


def _loop(run, robots, workcell: Workcell, bear, seed: int, imagine_kwargs: dict, report: PrepareReport, twin) -> None:
    from . import sitting
    from .perception.active import _without_specks, complete_model, next_view_pose, tag_transform
    from .poses import perceptible_difference
    from .perception.reconstruction import reconstruct
    from .robots import franka, manipulation

    panda = franka.Panda(workcell.arm_base)

    # 0. A first look from above: where the object is and how big, so the scan can keep clear of it.
    overview, around = run("overview", lambda d: _overview(d, robots, panda, workcell, seed))
    seen = around.points
    center = tuple((seen.min(axis=0) + seen.max(axis=0)) / 2 * [1, 1, 0] + [0, 0, seen[:, 2].max() / 2])

    # 1-2. Scan and reconstruct the object as it lies: the incomplete model (model frame = world 1).
    frames1 = overview + run("scan_1", lambda d: _scan(robots, panda, workcell, around, center, seed, d))
    initial = run("reconstruct_1", lambda d: _reconstruct(d, reconstruct, frames1, seed))
    detections1 = robots.tracker.detect(frames1)
    report.artifacts.update(frames_1=tuple(frames1), incomplete_model=initial.mesh)

    # 3. Which pose shows what the table hid.
    def stable_stage(d):
        stable, index, d_pcp, warns, _ = next_view_pose(initial, seed=seed)
        d.update(n_stable_poses=len(stable), next_pose=index, d_pcp=d_pcp)
        return stable, index
    stable1, index1 = run("imagine_stable_poses", stable_stage)

    # 4. Turn it there with the arm.
    handles1 = manipulation.handles_from_tags([detections1], [np.eye(4)])
    # Without the specks of fused noise that clustering kept (load_mesh would take them for
    # other objects), as imagination on it saw it.
    model1, _ = _without_specks(initial.mesh)

    def turn(d):
        d["handles_seen"] = sorted(handles1)
        grasps = manipulation.handle_grasps(handles1)
        # The pose that shows most of what the table hid, however many moves it takes; should the
        # arm not get it there, any other that turns the hidden side at least partly toward the
        # cameras, the most revealing first.
        d_pcp = [perceptible_difference(np.eye(3), p.rotation) for p in stable1]
        others = sorted((i for i in range(len(stable1)) if i != index1 and d_pcp[i] >= _MIN_TURN_DPCP),
                        key=lambda i: -d_pcp[i])
        rotations = [p.rotation for p in stable1]

        def plan_turn(envelope_used):
            checker = manipulation._Checker(panda, model1, workcell, seed, envelope_used)
            for attempt, poses in enumerate(([index1], others)):
                targets = [manipulation.resting_pose(model1.vertices, np.asarray(stable1[i].rotation),
                                                     workcell.object_home, 2 * math.pi * k / 8)
                           for i in poses for k in range(8)]

                def plan_from(T, targets=targets):
                    return manipulation.plan_regrasp(panda, model1, T, targets, rotations, grasps, workcell=workcell,
                                                     seed=seed, envelope=envelope_used, _checker=checker)
                try:
                    return plan_from(np.eye(4)), plan_from, poses
                except PlanningError:
                    if attempt == 1 or not others:
                        raise

        # What the first scan did not see may be object: the moves are planned around its
        # envelope first, and around the model alone only where that leaves no plan.
        envelope = _turn_envelope(frames1, model1, handles1)
        d["envelope_voxels"] = 0 if envelope is None else int(envelope.metadata["voxels"])
        candidates = ([envelope] if envelope is not None else []) + [None]
        for k, envelope_used in enumerate(candidates):
            try:
                moves, plan_from, poses = plan_turn(envelope_used)
                break
            except PlanningError:
                if k == len(candidates) - 1:
                    raise
        d["planned_around_envelope"] = envelope_used is not None
        d["moves"] = len(moves)
        if moves:
            d["target_pose"] = poses[moves[-1].to_node // 8]
        return _run_moves(robots, panda, model1, moves, plan_from, detections1, workcell, seed, d,
                          envelope=envelope_used)
    try:
        T_commanded = run("turn", turn)
        turned = True
    except _Stop as stop:
        # Without a turn there is no second view: imagination goes on with the incomplete model,
        # as the paper's "Incomplete Object Model + Imagination" baseline does.
        if _is_robot_failure(stop):
            raise
        report.stages[-1].details["fallback"] = "imagination on the incomplete model"
        T_commanded, turned = None, False

    # 5. Rescan, register, fuse: the complete model.
    if turned:
        frames2 = run("scan_2", lambda d: _scan_model(robots, panda, workcell, model1, T_commanded, seed, d))
        second = run("reconstruct_2", lambda d: _reconstruct(d, reconstruct, frames2, seed))

        def fuse(d):
            detections2 = robots.tracker.detect(frames2)
            guess = tag_transform(detections1, detections2)
            d["guess"] = "tags" if guess is not None else "commanded"
            if guess is None:
                guess = T_commanded
            registration, complete = complete_model(initial, second, frames1, frames2, guess, seed=seed,
                                                    global_search=d["guess"] == "commanded")
            if complete.params["registration_start"] == "global":
                d["guess"] = "global"
            T = np.asarray(registration.transform)
            d["fitness"] = float(registration.fitness)
            handles = manipulation.handles_from_tags([detections1, detections2], [np.eye(4), np.linalg.inv(T)])
            d["handles_seen"] = sorted(handles)
            return complete.mesh, T, handles
        model, T_world_model, handles = run("register_and_fuse", fuse)
        report.artifacts.update(frames_2=tuple(frames2), complete_model=model)
        if twin is not None:
            report.truth["T_world_model_error"] = _pose_error(T_world_model, twin.T_world_object @ np.linalg.inv(
                twin.initial_scene.T_world_object))
    else:
        model, T_world_model, handles = model1, np.eye(4), handles1

    # 6. Imagine sitting on the model.
    def imagine_stage(d):
        with warnings.catch_warnings(record=True) as caught:
            # A reconstruction is open where no camera saw; load_mesh says so and fills it with
            # voxels. Expected: recorded in the report, not re-issued.
            warnings.simplefilter("always")
            # The object rests as it was last seen: that pose is stable, whatever the model
            # (open where no camera looked) does in simulation.
            options = {"collider": "mesh", "collider_faces": SITTING_FACES, **imagine_kwargs}
            if options["collider"] != "mesh":
                options.pop("collider_faces")
            result = sitting.imagine(model, seed=seed, observed_rotation=T_world_model[:3, :3], **options)
        d["load_warnings"] = [str(w.message) for w in caught]
        d.update(is_chair=result.is_chair, functional_index=result.functional_index,
                 n_sitting_poses=len(result.sitting_poses),
                 correct_sittings=result.correct_sittings.tolist(), timings=result.timings)
        return result
    imagination = run("imagine", imagine_stage)
    report.artifacts["imagination"] = imagination
    report.is_chair = bool(imagination.is_chair)
    if not imagination.is_chair:
        raise _Stop("not_a_chair", "this is not a chair: imagination found no stable pose a person can sit on")

    # 7. Accessibility: a sitting pose NAO reaches, in a functional pose the arm can make.
    def access(d):
        return _accessible_pose(d, imagination, model, T_world_model, handles, panda, workcell, bear,
                                robots.humanoid.se2(), seed)
    plan = run("accessibility", access)
    report.artifacts["access"] = plan

    # 8. Reorient the chair into it.
    def reorient(d):
        d["moves"] = len(plan["moves"])
        grasps = manipulation.handle_grasps(handles)
        rotations = [p.rotation for p in imagination.stable_poses]

        def plan_from(T):
            return manipulation.plan_regrasp(panda, model, T, [plan["T_world_model"]], rotations, grasps,
                                             workcell=workcell, seed=seed)
        _run_moves(robots, panda, model, plan["moves"], plan_from, detections1, workcell, seed, d)
    try:
        run("reorient", reorient)
    except _Stop as stop:
        raise _Stop("not_reoriented", stop.message) from None
    report.prepared = True
    report.T_world_model_final = plan["T_world_model"]
    if twin is not None:
        report.truth["final_pose_error"] = _pose_error(
            plan["T_world_model"], twin.T_world_object @ np.linalg.inv(twin.initial_scene.T_world_object))

    # 9. Walk and seat.
    walk = plan["walk"]
    run("walk", lambda d: robots.humanoid.walk(np.asarray(walk.poses), final_step_start=walk.final_step_start))
    seating = plan["seating"]
    run("seat", lambda d: robots.humanoid.place_bear(seating.trajectory, seating.joint_names, seating.T_world_bear))

    # 10. Judge (the twin's annotators).
    if twin is None:
        report.outcome, report.message = "seated", "the bear was placed; judge its seating on the real robot"
        report.seated = None
        return

    def judge(d):
        verdict = twin.judge_bear(plan["sitting_yaw"])
        d.update(seated=verdict.seated, reasons=list(verdict.reasons), metrics=verdict.metrics)
        return verdict
    verdict = run("judge", judge)
    report.seated = bool(verdict.seated)
    if verdict.seated:
        report.outcome, report.message = "seated", "the chair was prepared and the bear sits on it"
    else:
        report.outcome = "not_seated"
        report.message = "the chair was prepared, but the bear did not stay seated: " + "; ".join(verdict.reasons)


def _turn_envelope(frames, model: trimesh.Trimesh, handles: dict) -> trimesh.Trimesh | None:
    """Where an object seen in ``frames`` (one scan, world) may be although its model has no
    surface there: the voxels no depth ray passed through (:func:`chairprep.perception.unseen.unseen_space`)
    inside the hull of the model and its shadow on the table grown by :data:`_ENVELOPE_GROW`,
    without the ones in a cube of half-side :data:`_ENVELOPE_HANDLE_ROOM` round each seen handle
    (``handles``: id to handle frame, model frame), where the hand must reach in on the model
    alone. A closed mesh in the model frame (= world of the scan), or None when nothing is left.

    Measured (chair_0890 on its side): the true chair's surface lies wholly inside the grown
    hull; the forearm planned around the model alone met the chair's back 13 cm from the
    model's nearest surface, inside this envelope."""
    from scipy.spatial import ConvexHull, QhullError

    from .perception.unseen import UnseenSpace, unseen_space

    points = np.asarray(model.vertices, dtype=np.float64)
    if len(points) < 4:
        return None
    shadows = points * [1.0, 1.0, 0.0]
    try:
        hull = ConvexHull(np.vstack([points, shadows]))
    except QhullError:
        return None
    lo = points.min(axis=0) - _ENVELOPE_GROW - _ENVELOPE_VOXEL
    hi = points.max(axis=0) + _ENVELOPE_GROW + _ENVELOPE_VOXEL
    lo[2] = _ENVELOPE_VOXEL / 2  # the table top is the table's, not the object's
    U = unseen_space(frames, lo, hi, _ENVELOPE_VOXEL)
    centres = U.origin + (np.indices(U.unseen.shape).reshape(3, -1).T + 0.5) * U.voxel
    inside = np.all(centres @ hull.equations[:, :3].T + hull.equations[:, 3] <= _ENVELOPE_GROW, axis=1)
    unseen = U.unseen & inside.reshape(U.unseen.shape)
    room = np.full(3, _ENVELOPE_HANDLE_ROOM)
    U = UnseenSpace(origin=U.origin, voxel=U.voxel, unseen=unseen).carved(
        [(np.asarray(T), -room, room) for T in handles.values()])
    if not U.unseen.any():
        return None
    mesh = U.mesh()
    mesh.metadata["voxels"] = int(U.unseen.sum())
    return mesh


def _scan_model(robots, panda, workcell: Workcell, model: trimesh.Trimesh, T: np.ndarray, seed: int, details: dict,
                *, margin: float = _SCAN_MARGIN, **kwargs) -> list:
    """:func:`_scan` of an object whose model is believed to be at ``T`` (world): around the
    moved model's centre, keeping ``margin`` (m) clear of it."""
    from .robots.manipulation import _moved

    moved = _moved(model, T)
    around = _Surroundings(panda, workcell, [moved], None, margin)
    return _scan(robots, panda, workcell, around, tuple(np.asarray(moved.bounds).mean(axis=0)), seed, details,
                 **kwargs)


def _run_moves(robots, panda, model: trimesh.Trimesh, moves: list, plan_from, detections_ref, workcell: Workcell,
               seed: int, d: dict, envelope: trimesh.Trimesh | None = None) -> np.ndarray:
    """Run pick-and-place moves of ``model`` (frame: world of the first scan); returns the pose
    the last one commanded.

    After a put-down that another move follows, the arm looks at the object's tags again and
    re-plans the rest (``plan_from(T_world_model)``) from where the object came to rest: physics
    settles an object put down in an intermediate pose a little away from the commanded pose,
    and a grasp planned on the commanded pose closes on nothing. ``envelope``: as in
    :func:`chairprep.robots.manipulation.execute_pick_place` (model frame)."""
    from .perception.active import tag_transform
    from .robots import manipulation

    done, T = 0, np.eye(4) if not moves else moves[0].T_from
    while moves:
        move = moves[0]
        q_start = robots.arm.joint_positions()
        try:
            info = manipulation.execute_pick_place(robots.arm, panda, model, move, workcell=workcell, seed=seed,
                                                   envelope=envelope)
        except PlanningError as exc:
            if np.abs(robots.arm.joint_positions() - q_start).max() < 1e-6:
                raise  # nothing moved: no plan, and the run may go on without this move
            # Halfway through a move the arm stands next to the object, maybe with it in hand:
            # nothing after this can start from there.
            raise RobotError(f"the arm stopped halfway through a pick-and-place: {exc}") from exc
        d.setdefault("grasped_handles", []).append(info["handle"])
        d.setdefault("descents", []).append(info["descent"])
        done += 1
        T = move.T_to
        if len(moves) == 1:
            break
        # Where no view keeps the scan's margin from the model (measured: a chair put down 3 mm
        # inside it round the arm's shoulder), the look keeps the margin the arm put it down
        # with; failing that, the rest is planned from the commanded pose, as when no tag is seen.
        frames = []
        for margin in (_SCAN_MARGIN, manipulation._OBJECT_MARGIN):
            try:
                frames = _scan_model(robots, panda, workcell, model, T, seed, {}, max_views=_LOOK_VIEWS, min_views=1,
                                     margin=margin)
                break
            except _Stop:
                continue
        seen = tag_transform(detections_ref, robots.tracker.detect(frames)) if frames else None
        d.setdefault("looks", []).append(None if seen is None else _pose_error(seen, T))
        if seen is not None:
            T = seen
        if done >= _MAX_MOVES:
            raise PlanningError(f"the object is not in its target pose after {done} moves")
        moves = plan_from(T)
    return T


def _is_robot_failure(stop: _Stop) -> bool:
    """Whether a failed turn was the robot failing (stop everything) rather than having no plan."""
    return isinstance(stop.__cause__, RobotError)


def _reconstruct(d: dict, reconstruct, frames, seed: int):
    rec = reconstruct(frames, seed=seed)
    d.update(vertices=len(rec.mesh.vertices), faces=len(rec.mesh.faces))
    return rec


def _pose_error(T_est: np.ndarray, T_true: np.ndarray) -> dict:
    R = np.asarray(T_est)[:3, :3] @ np.asarray(T_true)[:3, :3].T
    angle = math.acos(max(-1.0, min(1.0, (np.trace(R) - 1) / 2)))
    return {"translation": float(np.linalg.norm(np.asarray(T_est)[:3, 3] - np.asarray(T_true)[:3, 3])),
            "rotation": angle}


def _rz(angle: float) -> np.ndarray:
    T = np.eye(4)
    T[:2, :2] = [[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]]
    return T


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _accessible_pose(d: dict, imagination, model: trimesh.Trimesh, T_world_model: np.ndarray, handles: dict,
                     panda, workcell: Workcell, bear, nao_start: np.ndarray, seed: int) -> dict:
    """The paper's accessibility search (Sec. V): sitting poses best first; for each, where the
    chair stands if it already stands in the functional pose (no move), then planar turns and
    shifts ``h`` of the functional pose, those facing NAO's side first; the first where NAO's
    seating motion plans, its walk plans and the arm can put the chair there."""
    from .robots import manipulation, nao
    from .robots.bear import bear_release_pose

    f = imagination.functional_pose
    T_f = np.eye(4)
    T_f[:3, :3], T_f[:3, 3] = np.asarray(f.rotation), np.asarray(f.position)
    grasps = manipulation.handle_grasps(handles)
    T_now = np.asarray(T_world_model, dtype=np.float64)
    up_f, up_now = T_f[:3, :3].T @ [0.0, 0.0, 1.0], T_now[:3, :3].T @ [0.0, 0.0, 1.0]
    # Already standing in the functional pose: where it is comes first, and needs no grasp (a
    # cube chair standing on its handles' pockets offers none).
    standing = math.acos(float(np.clip(up_f @ up_now, -1.0, 1.0))) < _STANDING_ANGLE
    if not grasps and not standing:
        raise _Stop("not_reoriented", "no handle of the chair was seen: the arm has nothing to grasp")
    stable_rotations = [p.rotation for p in imagination.stable_poses]
    toward_nao = math.atan2(nao_start[1] - workcell.object_home[1], nao_start[0] - workcell.object_home[0])
    tried, reasons = 0, {}
    checker = manipulation._Checker(panda, model, workcell, seed)  # one model, one start: shared
    # Its sides at 45 % of its height first; higher on its sides and by its head where an
    # armchair's armrests meet the hands and arms there.
    grips = bear.grips()

    def why(reason: str) -> None:
        reasons[reason] = reasons.get(reason, 0) + 1

    for rank, sp in enumerate(imagination.sitting_poses[:_ACCESS_SITTING_POSES]):
        candidates = []  # (T_final, psi, shift)
        if standing:
            H = T_now @ np.linalg.inv(T_f)
            candidates.append((T_now, math.atan2(H[1, 0], H[0, 0]), None))
        if grasps:
            yaws = [2 * math.pi * k / _ACCESS_YAWS for k in range(_ACCESS_YAWS)]
            # The sitting direction after turning by psi is sp.yaw + psi; facing NAO's side
            # first, and only within 90 degrees of it: NAO walks from its side and cannot pass
            # the chair.
            yaws = [psi for psi in yaws if abs(_wrap(sp.yaw + psi - toward_nao)) <= _ACCESS_MAX_TURN + 1e-9]
            yaws.sort(key=lambda psi: abs(_wrap(sp.yaw + psi - toward_nao)))
            for psi in yaws:
                for shift in _ACCESS_SHIFTS:
                    xy = (workcell.object_home[0] + shift[0], workcell.object_home[1] + shift[1])
                    candidates.append((manipulation.resting_pose(model.vertices, T_f[:3, :3], xy, psi), psi, shift))
        for T_final, psi, shift in candidates:
            H = T_final @ np.linalg.inv(T_f)  # the planar motion h
            p_sit = H[:3, :3] @ np.asarray(sp.position) + H[:3, 3]
            yaw_sit = _wrap(sp.yaw + psi)
            if abs(_wrap(yaw_sit - toward_nao)) > _ACCESS_MAX_TURN + 1e-9:
                why("the chair faces away from NAO's side where it stands")
                continue
            chair = model.copy()
            chair.apply_transform(T_final)
            tried += 1
            try:
                T_bear = bear_release_pose(chair, p_sit, yaw_sit, bear)
            except InputError as exc:
                why(str(exc))
                continue
            seating = nao.plan_seating(T_bear[:3, 3], yaw_sit, chair, bear.size,
                                       obstacles=[workcell.arm_footprint()], bounds=workcell.walk_bounds, seed=seed,
                                       grips=grips)
            if not seating.feasible:
                why(seating.reason)
                continue
            try:
                walk = nao.plan_approach(nao_start, seating.stance, nao.footprint_polygon(chair),
                                         [workcell.arm_footprint()], workcell.walk_bounds, seed=seed)
            except PlanningError as exc:
                why(f"walk: {exc}")
                continue
            if shift is None:
                moves = []
            else:
                try:
                    moves = manipulation.plan_regrasp(panda, model, T_world_model, [T_final], stable_rotations,
                                                      grasps, workcell=workcell, seed=seed, _checker=checker)
                except PlanningError as exc:
                    why(f"arm: {exc}")
                    continue
            d.update(sitting_rank=rank, yaw=psi, shift=None if shift is None else list(shift), tried=tried,
                     moves=len(moves), stance=np.asarray(seating.stance).tolist(), walk_length=float(walk.length),
                     sitting_position=p_sit.tolist(), sitting_yaw=yaw_sit)
            return {"T_world_model": T_final, "seating": seating, "walk": walk, "moves": moves,
                    "sitting_position": p_sit, "sitting_yaw": yaw_sit}
    d.update(tried=tried, reasons=reasons)
    top = max(reasons, key=reasons.get) if reasons else "no sitting pose"
    unmovable = "" if grasps else " (only where it stands: no handle of it was seen, so the arm cannot turn it)"
    raise _Stop("not_accessible", f"no functional pose is accessible: tried {tried} poses{unmovable}; "
                                  f"most often: {top}")
