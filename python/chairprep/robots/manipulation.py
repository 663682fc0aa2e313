"""Reorienting an object with the arm: grasps on its handles, pick-and-place, regrasp plans.

The paper's manipulation: the object carries handles (four under a chair's seat); the robot
grasps a reachable one, lifts the object, turns it toward the target stable pose, and puts it
down with a force-threshold descent. When no single grasp both picks the object where it lies
and puts it down in the target pose (the arm's reach and joint limits, the table), the object is
put down in intermediate stable poses and grasped again: a shortest path in the graph whose
nodes are the object's stable poses and whose edges are feasible pick-and-place moves.

Everything here works on the robot's *belief*: the object model (the complete reconstruction)
and its estimated pose, never the twin's ground truth.

Frames: ``T_world_object`` maps the model's frame (for a reconstruction, the world frame of the
first scan) to the world; grasps are TCP poses in the object frame (see
:mod:`chairprep.robots.franka` for the TCP convention: z approaches, fingers close along y).
Metres, radians, world z up, table top z = 0.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import trimesh

from ..errors import InputError, PlanningError, RobotError
from . import franka
from .workcell import DEFAULT_WORKCELL, Workcell

__all__ = [
    "HANDLE_SIZE",
    "Grasp",
    "PickPlace",
    "handle_grasps",
    "handles_from_tags",
    "resting_pose",
    "find_pick_place",
    "plan_regrasp",
    "execute_pick_place",
]

#: The handle the robot is built for: a bar 7 cm long, 2 cm across (the grasp width), 2 cm
#: high, hanging radially under a seat, with its tag on its outer end face
#: (:class:`chairprep.objects.generate.Handle`).
HANDLE_SIZE = (0.07, 0.02, 0.02)

# Approach tilts about the bar's across-axis y, in the plane of the bar and the tag normal:
# straight at the tag, or leaning outward or inward along the bar by up to 75 degrees. Handles
# hang radially under the middle of each side of a seat; once the chair stands upright the
# table blocks the straight approach from below, and only a steep approach from outside-below
# brings the wrist up and out (measured: none of the straight or 35-degree grasps of an upright
# chair is collision-free). The fingers always close across the bar.
_TILTS = np.radians([0.0, 30.0, -30.0, 45.0, -45.0, 60.0, -60.0, 75.0, -75.0])
_PREGRASP = 0.08  # m back along the approach before closing in
_BACK_OUT_LIMIT = 3  # after letting go, back out at most this many pre-grasp distances
_SECOND_LEG = 0.15  # m: longest second leg out (up or away) where the line back does not get clear
_LIFT = 0.06  # m straight up after the grasp, before turning the object
_PLACE_CLEARANCE = 0.02  # m above the target pose where the descent to contact starts
_DESCENT = 0.06  # m the force-threshold descent may cover
_CONTACT_FORCE = 5.0  # N: the descent stops at this external force
_FINGER_LINKS = (8, 9)  # the hand and fingers, which touch the object at the handle
_OBJECT_MARGIN = 0.02  # m between the arm and the object model (the table keeps 1 cm)


@dataclass(frozen=True)
class Grasp:
    """A parallel-jaw grasp of one handle.

    Attributes
    ----------
    handle_id : int
        The handle's (tag's) id.
    T_object_tcp : (4, 4) float64
        TCP pose in the object frame when grasping. Read-only.
    width : float
        Finger opening on the bar, metres.
    """

    handle_id: int
    T_object_tcp: np.ndarray
    width: float

    def __post_init__(self):
        T = np.array(self.T_object_tcp, dtype=np.float64)
        T.setflags(write=False)
        object.__setattr__(self, "T_object_tcp", T)


@dataclass(frozen=True, eq=False)
class PickPlace:
    """One feasible move: grasp, lift, turn, put down (configurations checked, paths not yet).

    Attributes
    ----------
    grasp : Grasp
    T_from, T_to : (4, 4) float64
        Object pose before (where it lies) and after (where it is put down).
    q_pregrasp, q_grasp, q_lift, q_preplace : (7,) float64
        Arm configurations: before closing in, at the grasp, lifted, and above the target pose
        (the object ``_PLACE_CLEARANCE`` above it), radians.
    """

    grasp: Grasp
    T_from: np.ndarray
    T_to: np.ndarray
    q_pregrasp: np.ndarray
    q_grasp: np.ndarray
    q_lift: np.ndarray
    q_preplace: np.ndarray
    to_node: int = -1


def _translation(v) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = v
    return T


def _rot_about(axis: np.ndarray, angle: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(np.asarray(axis, dtype=np.float64) * angle).as_matrix()


def handle_grasps(T_object_handle: dict[int, np.ndarray], *, handle_size: Sequence[float] = HANDLE_SIZE) -> list[Grasp]:
    """Candidate grasps of each handle.

    The fingers close across the bar (the handle's y), the TCP at the bar's centre; the
    approach runs against the tag normal (handle -z), tilted by 0, +-35 and +-60 degrees toward
    the bar's ends (about the handle's y), and each comes in two hand rolls 180 degrees apart.
    Ordered handle by handle, straight approaches first.

    Parameters
    ----------
    T_object_handle : dict of int to (4, 4) array_like
        Handle frames in the object frame (x along the bar, z the tag normal, away from the
        object), by tag id.
    handle_size : (3,) float
        Bar extents along its x, y, z, metres.
    """
    size = np.asarray(handle_size, dtype=np.float64)
    if size.shape != (3,) or not np.all(size > 0):
        raise InputError("handle_size must be 3 positive metres")
    out = []
    for hid in sorted(T_object_handle):
        H = np.asarray(T_object_handle[hid], dtype=np.float64)
        if H.shape != (4, 4) or not np.all(np.isfinite(H)):
            raise InputError(f"handle {hid}'s pose must be a finite (4, 4) transform")
        for tilt in _TILTS:
            for roll in (0.0, math.pi):
                # TCP in the handle frame: z = -handle z (toward the object), y = handle y.
                R = np.column_stack([[-1.0, 0, 0], [0, 1.0, 0], [0, 0, -1.0]])  # 180 deg about y
                R = _rot_about([0, 1.0, 0], tilt) @ R @ _rot_about([0, 0, 1.0], roll)
                T_h_tcp = np.eye(4)
                T_h_tcp[:3, :3] = R
                out.append(Grasp(handle_id=int(hid), T_object_tcp=H @ T_h_tcp, width=float(size[1])))
    return out


def handles_from_tags(detections: Sequence[Sequence[Any]], T_object_from_world: Sequence[np.ndarray], *,
                      handle_size: Sequence[float] = HANDLE_SIZE) -> dict[int, np.ndarray]:
    """Handle frames in the object frame from the tags seen in several scans.

    Parameters
    ----------
    detections : sequence of sequence of TagDetection
        Per scan, the tags seen (world frame of that scan).
    T_object_from_world : sequence of (4, 4)
        Per scan, the object-frame-from-world transform (the inverse of the object's pose in that
        scan): identity for the first scan of a reconstruction in its world frame.
    handle_size : (3,) float
        The bar's extents: the handle centre is half its length behind the tag on its end face.

    Returns
    -------
    dict of int to (4, 4) float64
        Per tag id seen at least once, the handle frame in the object frame (the mean over its
        detections).
    """
    from scipy.spatial.transform import Rotation

    if len(detections) != len(T_object_from_world):
        raise InputError("one object-from-world transform per scan is needed")
    from ..perception.tags import T_handle_tag

    by_id: dict[int, list[np.ndarray]] = {}
    back = np.linalg.inv(T_handle_tag(handle_size))
    for dets, T in zip(detections, T_object_from_world):
        T = np.asarray(T, dtype=np.float64)
        for d in dets:
            by_id.setdefault(int(d.tag_id), []).append(T @ np.asarray(d.T_world_tag) @ back)
    out = {}
    for hid, Ts in by_id.items():
        Ts = np.array(Ts)
        M = np.eye(4)
        M[:3, :3] = Rotation.from_matrix(Ts[:, :3, :3]).mean().as_matrix()
        M[:3, 3] = Ts[:, :3, 3].mean(axis=0)
        out[hid] = M
    return out


def resting_pose(vertices: np.ndarray, rotation: np.ndarray, xy: Sequence[float] = (0.0, 0.0),
                 yaw: float = 0.0) -> np.ndarray:
    """``T_world_object`` of an object resting with orientation ``Rz(yaw) @ rotation`` on the
    table, its lowest vertex on z = 0 and the centre of its footprint (world xy bounding box) at
    ``xy``."""
    R = _rot_about([0, 0, 1.0], yaw) @ np.asarray(rotation, dtype=np.float64)
    v = np.asarray(vertices) @ R.T
    low, high = v.min(axis=0), v.max(axis=0)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = [xy[0] - (low[0] + high[0]) / 2, xy[1] - (low[1] + high[1]) / 2, -low[2]]
    return T


def _scene(panda: franka.Panda, workcell: Workcell, obstacles: Sequence[trimesh.Trimesh]) -> franka.CollisionScene:
    # Around the object model the arm keeps a wider margin: a model from one scan misses what
    # the table hid (measured: arms planned 1 cm off an incomplete model hit the true chair).
    # A held model keeps that margin from the links too (measured: a sled chair's complete model
    # 2.1 cm short of the true chair where a carry took the upper arm 1 cm from the model).
    return franka.CollisionScene(panda, table_size=tuple(workcell.table_size), table_center=(0.0, 0.0),
                                 obstacles=list(obstacles), margin=_OBJECT_MARGIN if obstacles else 0.01,
                                 held_margin=_OBJECT_MARGIN)


def _moved(mesh: trimesh.Trimesh, T: np.ndarray) -> trimesh.Trimesh:
    out = mesh.copy()
    out.apply_transform(T)
    return out


def _placed(model: trimesh.Trimesh, envelope: trimesh.Trimesh | None, T: np.ndarray) -> list[trimesh.Trimesh]:
    """The obstacles of the object with its model frame at ``T``: its model, and its envelope
    where one is known."""
    return [_moved(model, T)] + ([] if envelope is None else [_moved(envelope, T)])


def _attachment(model: trimesh.Trimesh, envelope: trimesh.Trimesh | None, T_obj: np.ndarray, T_tcp: np.ndarray,
                seed: int) -> franka.Attachment:
    """The object held at ``T_tcp`` with its model frame at ``T_obj``; the links meet its
    envelope where one is known (an object seen from one side: :mod:`chairprep.perception.unseen`)."""
    return franka.Attachment.from_mesh(_moved(model, T_obj), T_tcp, seed=seed,
                                       envelope_world=None if envelope is None else _moved(envelope, T_obj))


class _Checker:
    """IK and collision checks of grasps on one object model, with the scenes cached per pose."""

    def __init__(self, panda: franka.Panda, model: trimesh.Trimesh, workcell: Workcell, seed: int,
                 envelope: trimesh.Trimesh | None = None):
        self.panda, self.model, self.workcell, self.seed = panda, model, workcell, seed
        self.envelope = envelope
        self._scenes: dict[bytes, franka.CollisionScene] = {}
        self._picks: dict[tuple, Any] = {}
        self._places: dict[tuple, Any] = {}
        self.free = _scene(panda, workcell, [])
        self.contact = franka.CollisionScene(panda, table_size=tuple(workcell.table_size), margin=0.0)

    @staticmethod
    def _key(T: np.ndarray, grasp: Grasp) -> tuple:
        return (np.round(T, 6).tobytes(), grasp.handle_id, np.round(grasp.T_object_tcp, 6).tobytes())

    def scene_with_object_at(self, T: np.ndarray) -> franka.CollisionScene:
        key = np.round(T, 6).tobytes()
        if key not in self._scenes:
            self._scenes[key] = _scene(self.panda, self.workcell, _placed(self.model, self.envelope, T))
        return self._scenes[key]

    def ik(self, T_tcp: np.ndarray, q_seed) -> np.ndarray | None:
        return self.panda.ik(T_tcp, q_seed, seed=self.seed)

    def pick(self, T_obj: np.ndarray, grasp: Grasp):
        """(q_pregrasp, q_grasp, q_lift) or None."""
        key = self._key(T_obj, grasp)
        if key not in self._picks:
            self._picks[key] = self._pick(T_obj, grasp)
        return self._picks[key]

    def forget_places(self) -> None:
        """Start a new search: picks and scenes stay cached, put-downs do not."""
        self._places.clear()

    def place(self, T_to: np.ndarray, grasp: Grasp, q_seed: np.ndarray):
        """q_preplace or None (the first seed asked for a target and grasp decides)."""
        key = self._key(T_to, grasp)
        if key not in self._places:
            self._places[key] = self._place(T_to, grasp, q_seed)
        return self._places[key]

    def _pick(self, T_obj: np.ndarray, grasp: Grasp):
        # The same straight lines execute_pick_place follows, from the same starts: what is
        # checked here is what runs.
        scene = self.scene_with_object_at(T_obj)
        T_grasp = T_obj @ grasp.T_object_tcp
        if T_grasp[2, 3] < 0.02:
            return None  # the handle is at the table: the fingers cannot get around it
        T_pre = T_grasp @ _translation([0, 0, -_PREGRASP])
        q_pre = self.ik(T_pre, franka.HOME)
        if q_pre is None or not scene.is_valid(q_pre):
            return None
        attached = _attachment(self.model, self.envelope, T_obj, T_grasp, self.seed)
        try:
            q_grasp = franka.cartesian_path(self.panda, scene, q_pre, T_grasp,
                                            ignore_links_for_obstacles=_FINGER_LINKS).waypoints[-1]
            q_lift = franka.cartesian_path(self.panda, self.free, q_grasp, _translation([0, 0, _LIFT]) @ T_grasp,
                                           attached=attached).waypoints[-1]
        except PlanningError:
            return None
        return q_pre, q_grasp, q_lift

    def _place(self, T_to: np.ndarray, grasp: Grasp, q_seed: np.ndarray):
        T_above = _translation([0, 0, _PLACE_CLEARANCE]) @ T_to
        T_tcp = T_above @ grasp.T_object_tcp
        q = self.ik(T_tcp, q_seed)
        if q is None:
            return None
        attached = _attachment(self.model, self.envelope, T_above, T_tcp, self.seed)
        if not self.free.is_valid(q, attached=attached):
            return None
        # The descent ends with the object on the table, so only the arm is checked on the way
        # down (as the twin checks it); then the hand backs out along the approach.
        T_down = T_to @ grasp.T_object_tcp
        try:
            q_down = franka.cartesian_path(self.panda, self.contact, q, T_down, steps=10).waypoints[-1]
            franka.cartesian_path(self.panda, self.scene_with_object_at(T_to), q_down,
                                  T_down @ _translation([0, 0, -_PREGRASP]), ignore_links_for_obstacles=_FINGER_LINKS)
        except PlanningError:
            return None
        return q


def find_pick_place(panda: franka.Panda, model: trimesh.Trimesh, T_from: np.ndarray,
                    targets: Sequence[np.ndarray], grasps: Sequence[Grasp], *,
                    workcell: Workcell = DEFAULT_WORKCELL, seed: int = 0, envelope: trimesh.Trimesh | None = None,
                    _checker: _Checker | None = None) -> PickPlace | None:
    """The first grasp that picks the object at ``T_from`` and puts it down at one of ``targets``.

    Checks inverse kinematics and collisions of the key configurations (pre-grasp, grasp,
    lifted, above the target), not the paths between them (:func:`execute_pick_place` plans
    those). Targets are tried in order for each grasp.

    ``envelope`` (model frame, like ``model``): a closed mesh around every place the object
    may occupy (an object seen from one side: :meth:`chairprep.perception.unseen.UnseenSpace.mesh`,
    with the room for the fingers at its handles carved out), an obstacle besides the model
    when the hand approaches and backs out, and what the links meet when the object is held;
    None: the model alone.

    Returns None when no grasp and target work.
    """
    check = _checker or _Checker(panda, model, workcell, seed, envelope)
    for grasp in grasps:
        picked = check.pick(T_from, grasp)
        if picked is None:
            continue
        for i, T_to in enumerate(targets):
            q_place = check.place(np.asarray(T_to), grasp, picked[2])
            if q_place is not None:
                return PickPlace(grasp=grasp, T_from=np.array(T_from), T_to=np.array(T_to), q_pregrasp=picked[0],
                                 q_grasp=picked[1], q_lift=picked[2], q_preplace=q_place, to_node=i)
    return None


def plan_regrasp(panda: franka.Panda, model: trimesh.Trimesh, T_now: np.ndarray, final_targets: Sequence[np.ndarray],
                 stable_rotations: Sequence[np.ndarray], grasps: Sequence[Grasp], *,
                 workcell: Workcell = DEFAULT_WORKCELL, yaws: int = 4, max_moves: int = 3,
                 max_intermediate_poses: int = 4, seed: int = 0, envelope: trimesh.Trimesh | None = None,
                 _checker: _Checker | None = None) -> list[PickPlace]:
    """The fewest pick-and-place moves that bring the object from ``T_now`` to a final target.

    A breadth-first search over put-down poses: the intermediate ones are the object's first
    ``max_intermediate_poses`` stable poses (``stable_rotations``, model frame to world, most
    probable first) turned to ``yaws`` headings at the workcell's object home; the last move must end at one of ``final_targets`` (tried in
    order). One move is one :func:`find_pick_place` (``envelope``: as there).

    Returns
    -------
    list of PickPlace
        The moves in order (empty when ``T_now`` already is the first final target).

    Raises
    ------
    PlanningError
        No sequence of at most ``max_moves`` moves exists (no reachable handle, or the target
        cannot be reached through the stable poses).
    """
    if not grasps:
        raise PlanningError("the object has no handle the robot has seen: there is nothing to grasp")
    # Searches for several targets from one pose share a checker: the picks where the object
    # lies and at the intermediate poses are the same for all of them. Put-downs are not shared:
    # their IK starts from the configuration of the search's own pick, and a put-down found
    # from another search's pick planned a back-out that ended in a self-collision.
    check = _checker or _Checker(panda, model, workcell, seed, envelope)
    check.forget_places()
    finals = [np.asarray(T) for T in final_targets]
    vertices = np.asarray(model.vertices)
    intermediates = [resting_pose(vertices, R, workcell.object_home, 2 * math.pi * k / yaws)
                     for R in list(stable_rotations)[:max_intermediate_poses] for k in range(yaws)]
    # BFS over poses; each level tries the final targets first, so the plan is shortest.
    frontier: deque[tuple[np.ndarray, list[PickPlace]]] = deque([(np.asarray(T_now), [])])
    seen_nodes: set[int] = set()
    while frontier:
        T, moves = frontier.popleft()
        move = find_pick_place(panda, model, T, finals, grasps, workcell=workcell, seed=seed, _checker=check)
        if move is not None:
            return moves + [move]
        if len(moves) + 1 >= max_moves:
            continue
        for i, T_mid in enumerate(intermediates):
            node = i // yaws
            if node in seen_nodes:
                continue
            step = find_pick_place(panda, model, T, [T_mid], grasps, workcell=workcell, seed=seed, _checker=check)
            if step is not None:
                seen_nodes.add(node)
                frontier.append((T_mid, moves + [step]))
    raise PlanningError(
        f"no sequence of up to {max_moves} pick-and-place moves brings the object into the target pose: "
        "no reachable handle where it lies, or no grasp puts it down there")


def _back_out(panda: franka.Panda, around: franka.CollisionScene, q_release: np.ndarray, handle_id: int,
              object_center=None):
    """The hand's way out after letting go at ``q_release``: straight back along the approach
    (the TCP's -z), one pre-grasp distance, longer (up to ``_BACK_OUT_LIMIT`` of them) while the
    hand is still within the margin of the object, shorter (3/4, 1/2) when the full line is not
    possible. Where no straight line out gets clear (an approach from under a seat ends beside a
    leg, or the line runs into a joint limit), a second straight leg from the end of the first
    pre-grasp distance: up, then horizontally away from ``object_center`` (world, metres), then
    both, ``_SECOND_LEG`` metres or half of it. A JointPath ending clear of ``around``, or
    PlanningError."""
    T_release = panda.fk(q_release)

    def line(k: float):
        return franka.cartesian_path(panda, around, q_release, T_release @ _translation([0, 0, -k * _PREGRASP]),
                                     steps=max(10, round(20 * k)), ignore_links_for_obstacles=_FINGER_LINKS)

    # Fingers that backed out along a steep approach can still be within the object margin (the
    # bar runs along the way out): then the hand goes on along the same line until they are not.
    # The descent stops where the object touches, not where it was planned to, so the line out
    # of the release may run into a joint limit before its end: then a shorter one will do if it
    # gets the hand clear.
    out = None
    for first in (1, 0.75, 0.5):
        try:
            out = line(first)
            break
        except PlanningError:
            continue
    first_out = out
    if out is None:
        raise PlanningError(f"the hand cannot back out from handle {handle_id}: the straight line out ends "
                            f"within {0.5 * _PREGRASP * 100:.0f} cm (a joint limit or the object)")
    if first == 1:
        for k in range(2, _BACK_OUT_LIMIT + 1):
            if around.is_valid(out.waypoints[-1]):
                break
            try:
                out = line(k)
            except PlanningError:
                break  # the longer line is blocked (the wrist folds into itself): no way out along it
    if around.is_valid(out.waypoints[-1]):
        return out
    leg = _second_leg(panda, around, first_out, object_center)
    if leg is None:
        raise PlanningError(f"the hand does not get clear of the object backing out {_BACK_OUT_LIMIT * _PREGRASP:.2f} m "
                            f"from handle {handle_id}, nor going up or away from it after "
                            f"{first * _PREGRASP * 100:.0f} cm")
    return franka.JointPath(np.vstack([first_out.waypoints, leg.waypoints[1:]]),
                            first_out.planning_time + leg.planning_time, "cartesian")


def _second_leg(panda: franka.Panda, around: franka.CollisionScene, out: franka.JointPath, object_center):
    """The first straight leg out of :func:`_back_out` that ends clear of ``around``, or None.
    The fingers may still touch the bar at the start, so they are left out of the obstacle check
    along the way (as on the line out); the end is checked with every link."""
    q0 = out.waypoints[-1]
    T0 = panda.fk(q0)
    up = np.array([0.0, 0.0, 1.0])
    directions = [up]
    if object_center is not None:
        away = T0[:3, 3] - np.asarray(object_center, dtype=np.float64)
        away[2] = 0.0
        if np.linalg.norm(away) > 1e-6:
            away /= np.linalg.norm(away)
            directions += [away, (away + up) / np.linalg.norm(away + up)]
    for d in directions:
        for length in (_SECOND_LEG / 2, _SECOND_LEG):
            try:
                leg = franka.cartesian_path(panda, around, q0, _translation(d * length) @ T0,
                                            steps=max(10, round(100 * length)),
                                            ignore_links_for_obstacles=_FINGER_LINKS)
            except PlanningError:
                continue
            if around.is_valid(leg.waypoints[-1]):
                return leg
    return None


def execute_pick_place(arm, panda: franka.Panda, model: trimesh.Trimesh, move: PickPlace, *,
                       workcell: Workcell = DEFAULT_WORKCELL, seed: int = 0, time_limit: float = 5.0,
                       payload_check=None, envelope: trimesh.Trimesh | None = None) -> dict:
    """Plan and run one pick-and-place on an :class:`~chairprep.robots.interfaces.Arm`.

    Approach (planned with OMPL around the object), close in and grasp (straight line), lift
    (straight up), carry and turn (planned with the object attached), descend until contact,
    open, back out (straight line), and return to the workcell's parking pose. ``envelope``:
    as in :func:`find_pick_place`.

    Returns
    -------
    dict
        ``paths`` (name to JointPath), ``descent`` (metres moved until contact), ``grasp``
        (handle id), timings.

    Raises
    ------
    PlanningError
        A path could not be planned.
    RobotError
        The arm failed (the gripper closed on nothing, the object is too heavy).
    """
    T_obj = move.T_from
    around = _scene(panda, workcell, _placed(model, envelope, T_obj))
    free = _scene(panda, workcell, [])
    T_grasp = T_obj @ move.grasp.T_object_tcp
    paths = {}
    q0 = arm.joint_positions()
    paths["approach"] = franka.plan(around, q0, move.q_pregrasp, time_limit=time_limit, seed=seed)
    arm.follow(paths["approach"].interpolate())
    arm.open_gripper()
    paths["close_in"] = franka.cartesian_path(panda, around, move.q_pregrasp, T_grasp,
                                              ignore_links_for_obstacles=_FINGER_LINKS)
    arm.follow(paths["close_in"].interpolate())
    if not arm.close_gripper(move.grasp.width):
        raise RobotError(f"the gripper closed on nothing at handle {move.grasp.handle_id}: the handle is not "
                         "where the tags said")
    if payload_check is not None:
        payload_check()
    attached = _attachment(model, envelope, T_obj, T_grasp, seed)
    paths["lift"] = franka.cartesian_path(panda, free, paths["close_in"].waypoints[-1],
                                          _translation([0, 0, _LIFT]) @ T_grasp, attached=attached)
    arm.follow(paths["lift"].interpolate(), holding=True)
    paths["carry"] = franka.plan(free, paths["lift"].waypoints[-1], move.q_preplace, attached=attached,
                                 time_limit=time_limit, seed=seed)
    arm.follow(paths["carry"].interpolate(), holding=True)
    descent = arm.move_until_contact(np.array([0.0, 0.0, -1.0]), _DESCENT, _CONTACT_FORCE)
    arm.open_gripper()
    q_release = arm.joint_positions()
    T_obj_after = move.T_to  # the robot's belief: it came to rest as commanded
    around_after = _scene(panda, workcell, _placed(model, envelope, T_obj_after))
    center = T_obj_after[:3, :3] @ model.bounds.mean(axis=0) + T_obj_after[:3, 3]
    paths["back_out"] = _back_out(panda, around_after, q_release, move.grasp.handle_id, object_center=center)
    arm.follow(paths["back_out"].interpolate())
    paths["home"] = franka.plan(around_after, paths["back_out"].waypoints[-1], workcell.arm_park,
                                time_limit=time_limit, seed=seed)
    arm.follow(paths["home"].interpolate())
    return {"paths": paths, "descent": float(descent), "handle": move.grasp.handle_id}
