"""The simulated digital twin: the product's default robots.

One world -- the workcell's table, the true object, a Panda with its wrist camera, a NAO with
the bear -- behind the interfaces of :mod:`chairprep.robots.interfaces`, so the preparation loop
cannot tell it from hardware. What the twin simulates and how:

- **The object** rests where physics put it: released objects are dropped in the engine from
  the orientation they were let go in and settle (:func:`chairprep.perception.place_on_table`),
  then keep the footprint centre they were released at (a planar shift, physics-neutral on a
  flat table). A grasped object moves rigidly with the hand.
- **The arm** follows joint paths exactly; each one is checked against the *true* object and
  table (a real arm would hit them), and a collision stops it with a
  :class:`~chairprep.errors.RobotError`, as a Franka reflex does. The gripper holds the object
  when it closes within 1.5 cm and 25 degrees of a handle's grasp; lifting more than the Panda's
  3 kg payload trips it. The force-threshold descent stops where the held object's lowest point
  touches the table.
- **The camera** renders depth images of the table and the object (the arm itself is not
  rendered: the wrist camera looks away from it).
- **The tracker** is the simulated fiducial detector (:func:`chairprep.perception.tags.detect_tags`):
  tags are seen only where visible, with pose noise.
- **NAO** walks SE(2) paths, which are re-checked against the true chair and arm footprints, and
  lets go of the bear where its seating trajectory ends; the bear's fall is simulated in the
  engine (:func:`chairprep.robots.bear.simulate_seating`) and judged like the paper's annotators
  did (:meth:`SimulatedTwin.judge_bear`).

Seeds: every random draw (drop perturbations, depth noise, tag noise) comes from the twin's seed
and a counter, so a run is reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..errors import InputError, PlanningError, RobotError
from . import franka
from .workcell import DEFAULT_WORKCELL, Workcell

__all__ = ["SimulatedTwin", "TwinRobots"]

# Gripper: it holds a handle when the TCP is this close to the handle's centre and its finger
# axis this close to the bar's across-axis (a parallel gripper self-centres within that).
_GRASP_POSITION_TOLERANCE = 0.015
_GRASP_ANGLE_TOLERANCE = math.radians(25.0)
_GRASP_LEAN_LIMIT = math.radians(55.0)
# Every k-th configuration of a followed path is checked against the true world (paths come
# interpolated at 0.02 rad, so this is a check every 0.04 rad).
_CHECK_EVERY = 2
_FINGER_LINKS = (8, 9)  # the hand and fingers (franka's sphere link indices)


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


@dataclass
class _Event:
    time: float
    kind: str
    data: dict


class _TwinArm:
    def __init__(self, twin: "SimulatedTwin"):
        self._t = twin

    def joint_positions(self) -> np.ndarray:
        return self._t.q.copy()

    def follow(self, waypoints: np.ndarray, *, holding: bool = False) -> None:
        t = self._t
        path = np.asarray(waypoints, dtype=np.float64)
        if path.ndim != 2 or path.shape[1] != 7 or len(path) == 0 or not np.all(np.isfinite(path)):
            raise InputError(f"waypoints must be (n, 7) finite radians, got shape {path.shape}")
        if np.max(np.abs(path[0] - t.q)) > 0.05:
            raise RobotError("the path does not start at the arm's current configuration")
        if t.held is not None and not t._payload_ok():
            raise RobotError(
                f"the object weighs {t.object_mass:.2f} kg, more than the Panda's {franka.PAYLOAD:g} kg payload: "
                "the arm stopped (a payload reflex) when lifting it")
        scene = t._true_scene()
        # Closing in on a handle and backing out of it, the hand and fingers touch the object;
        # so they do leaving from under an object that settled onto them when let go.
        allowed = _FINGER_LINKS if t._near_handle(path[0]) or t._near_handle(path[-1]) else ()
        if t.resting_on_hand is not None and np.abs(path[0] - t.resting_on_hand[0]).max() < 1e-9:
            allowed = t.resting_on_hand[1]
        t.resting_on_hand = None
        for i in list(range(0, len(path), _CHECK_EVERY)) + [len(path) - 1]:
            q = path[i]
            attached = t._held_attachment(q) if t.held is not None else None
            if not scene.is_valid(q, attached=attached, ignore_links_for_obstacles=allowed):
                raise RobotError(f"the arm collided (waypoint {i} of {len(path)}): the motion was stopped")
        t.q = path[-1].copy()
        t._log("arm", {"path": path.copy(), "holding": t.held is not None})

    def move_until_contact(self, direction: np.ndarray, max_distance: float, force_threshold: float) -> float:
        t = self._t
        d = np.asarray(direction, dtype=np.float64)
        if d.shape != (3,) or not np.isclose(np.linalg.norm(d), 1.0, atol=1e-6):
            raise InputError("direction must be a unit 3-vector")
        if not (max_distance > 0 and force_threshold > 0):
            raise InputError("max_distance and force_threshold must be positive")
        if d[2] > -0.99:
            raise InputError("the twin's descent supports straight down only")
        # Where the held object (or the fingers, holding nothing) first touches the table.
        if t.held is not None:
            low = float(t._held_world_vertices(t.q)[:, 2].min())
        else:
            low = float(t.panda.fk(t.q)[2, 3])
        # A few newtons of contact force press a stiff object about a millimetre in.
        distance = min(max(low, 0.0), float(max_distance))
        T = t.panda.fk(t.q)
        T_goal = T.copy()
        T_goal[:3, 3] += d * distance
        # The held object ends touching the table, so only the arm is checked on the way down.
        free = franka.CollisionScene(t.panda, table_size=tuple(t.workcell.table_size), margin=0.0)
        try:
            path = franka.cartesian_path(t.panda, free, t.q, T_goal, steps=10)
        except PlanningError as exc:
            raise RobotError(f"the descent could not be followed: {exc}") from None
        t.q = np.array(path.waypoints[-1])
        t._log("descent", {"distance": distance})
        return distance

    def close_gripper(self, width: float, force: float = 40.0) -> bool:
        t = self._t
        t.gripper_closed = True
        T_tcp = t.panda.fk(t.q)
        for h in t.handles:
            H = t.scene.T_world_object @ np.asarray(h.pose)
            if np.linalg.norm(T_tcp[:3, 3] - H[:3, 3]) > _GRASP_POSITION_TOLERANCE:
                continue
            # Fingers close along the TCP's y: across the bar (nearly perpendicular to its axis x),
            # and not onto the bar's edges (within 55 degrees of its across-axis y).
            y = T_tcp[:3, 1]
            if abs(float(y @ H[:3, 0])) > math.sin(_GRASP_ANGLE_TOLERANCE) \
                    or abs(float(y @ H[:3, 1])) < math.cos(_GRASP_LEAN_LIMIT):
                continue
            t.held = np.linalg.inv(T_tcp) @ t.scene.T_world_object
            t._log("grasp", {"handle": int(h.tag_id)})
            return True
        t._log("grasp", {"handle": None})
        return False

    def open_gripper(self) -> None:
        t = self._t
        t.gripper_closed = False
        if t.held is not None:
            t._release()


class _TwinCamera:
    def __init__(self, twin: "SimulatedTwin"):
        self._t = twin

    def capture(self):
        from ..perception.camera import render_depth

        t = self._t
        T = t.panda.camera_pose(t.q)
        frame = render_depth(t.scene.meshes_world(), None, T, t.noise, t._next_seed())
        t._log("capture", {"T_world_camera": T})
        return frame


class _TwinTracker:
    def __init__(self, twin: "SimulatedTwin"):
        self._t = twin

    def detect(self, frames: Sequence) -> tuple:
        from ..perception.tags import detect_tags

        t = self._t
        return detect_tags(t.scene, list(frames), t.handles, seed=t._next_seed())


class _TwinNao:
    def __init__(self, twin: "SimulatedTwin"):
        self._t = twin

    def se2(self) -> np.ndarray:
        return self._t.nao_se2.copy()

    def walk(self, poses: np.ndarray, *, final_step_start: int | None = None) -> None:
        from . import nao

        t = self._t
        p = np.asarray(poses, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0 or not np.all(np.isfinite(p)):
            raise InputError(f"poses must be (n, 3) SE(2) waypoints, got shape {p.shape}")
        if np.linalg.norm(p[0, :2] - t.nao_se2[:2]) > 0.02:
            raise RobotError("the walk does not start where NAO stands")
        # The true chair: NAO's disc keeps clear of it while travelling, its feet on the last step.
        chair = nao.footprint_polygon(t.scene.object_world())
        if not nao.path_is_valid(p, [t.workcell.arm_footprint()], t.workcell.walk_bounds, nao.FOOTPRINT_RADIUS,
                                 final_step_start=final_step_start, chair_polygon=chair, feet_margin=0.0):
            raise RobotError("NAO bumped into the chair, the arm or walked off the table: the walk was stopped")
        t.nao_se2 = p[-1].copy()
        t._log("walk", {"poses": p.copy()})

    def place_bear(self, trajectory: np.ndarray, joint_names: Sequence[str], T_world_bear: np.ndarray) -> None:
        from . import bear as bear_mod

        t = self._t
        T = np.asarray(T_world_bear, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InputError("T_world_bear must be a finite (4, 4) pose")
        t.bear_outcome = bear_mod.simulate_seating(t.scene.object_mesh, t.scene.T_world_object, t.bear, T,
                                                   seed=t._next_seed())
        t.bear_release = _ro(T)
        t._log("bear", {"T_world_bear": T.copy(), "trajectory": np.asarray(trajectory).copy()})


@dataclass
class TwinRobots:
    """The robots the preparation loop drives: ``arm``, ``camera``, ``tracker``, ``humanoid``."""

    arm: Any
    camera: Any
    tracker: Any
    humanoid: Any


class SimulatedTwin:
    """The digital twin of the workcell with one object on the table.

    Parameters
    ----------
    mesh : trimesh.Trimesh, chairprep.Mesh, path or (vertices, faces)
        The true object, metres, file frame. Not modified.
    handles : sequence of Handle
        Its tagged handles, poses in the mesh file frame (``generate(...).handles``); empty for
        an object without handles (the arm then has nothing to grasp).
    rotation : (3, 3) array_like, optional
        Orientation (file frame to world) in which it is first put on the table; identity by
        default. Physics decides where it comes to rest.
    workcell : Workcell
        Layout of the table, the arm and NAO's start.
    density : float
        The density of the object's material for its weight, kg/m^3 (default 950,
        polypropylene; the imagination's density does not matter for the arm, the weight does).
    wall : float or None
        Children's furniture is moulded with hollow walls, so the weight is
        ``density * min(volume, area * wall)``, metres (default 1.5 mm: about 2 kg for a 0.64 m
        cube chair, as moulded ones weigh). None: a solid object, ``density * volume``.
    noise : DepthNoise, optional
        The camera's depth noise; default ``DepthNoise()``.
    bear : TeddyBear, optional
        The bear NAO carries; default the 0.25 m reference bear (a bear is chosen before anyone
        knows the object, as in the paper).
    seed : int
        Seed of every random draw of the twin.
    """

    def __init__(self, mesh: Any, *, handles: Sequence[Any] = (), rotation: Any = None,
                 workcell: Workcell = DEFAULT_WORKCELL, density: float = 950.0, wall: float | None = 0.0015,
                 noise: Any = None,
                 bear: Any = None, seed: int = 0):
        from ..mesh import Mesh, load_mesh
        from ..perception.camera import DepthNoise, _seed
        from ..perception.scene import place_on_table
        from ..perception.tags import _check_handles

        if not isinstance(workcell, Workcell):
            raise InputError(f"workcell must be a Workcell, got {type(workcell).__name__}")
        if not (isinstance(density, (int, float)) and math.isfinite(density) and 10.0 <= density <= 20000.0):
            raise InputError(f"density must be in [10, 20000] kg/m^3, got {density!r}")
        if wall is not None and not (isinstance(wall, (int, float)) and math.isfinite(wall) and 1e-4 <= wall <= 0.1):
            raise InputError(f"wall must be None or a thickness in [0.0001, 0.1] m, got {wall!r}")
        if noise is not None and not isinstance(noise, DepthNoise):
            raise InputError(f"noise must be a DepthNoise or None, got {type(noise).__name__}")
        self.seed = _seed(seed)
        self._counter = 0
        self.workcell = workcell
        self.loaded = mesh if isinstance(mesh, Mesh) else load_mesh(mesh)
        self.handles = tuple(_check_handles(handles))
        volume = float(self.loaded.mass_properties.volume)
        if wall is not None:
            volume = min(volume, float(self.loaded.to_trimesh().area) * float(wall))
        self.object_mass = volume * float(density)
        self.noise = noise
        self.events: list[_Event] = []
        self._place = place_on_table
        scene = place_on_table(self.loaded, rotation, self._next_seed(), table_size=tuple(workcell.table_size))
        self.scene = self._shifted(scene, workcell.object_home)
        self.initial_scene = self.scene
        self.panda = franka.Panda(workcell.arm_base)
        self.q = np.array(workcell.arm_park, dtype=np.float64)
        self.held: np.ndarray | None = None  # T_tcp_file while grasped
        # When a released object settled onto the hand: the arm's configuration and the links
        # under the object (with the hand and fingers), until the arm next moves.
        self.resting_on_hand: tuple[np.ndarray, tuple[int, ...]] | None = None
        self.gripper_closed = False
        self.nao_se2 = np.array(workcell.nao_start, dtype=np.float64)
        if bear is None:
            from .bear import TeddyBear

            bear = TeddyBear()
        self.bear = bear
        self.bear_outcome = None
        self.bear_release = None
        self._log("place", {"T_world_object": self.scene.T_world_object})

    # -- the interfaces -------------------------------------------------------------------------

    def robots(self) -> TwinRobots:
        """The twin's arm, camera, tracker and humanoid, for :func:`chairprep.prepare.prepare`."""
        return TwinRobots(arm=_TwinArm(self), camera=_TwinCamera(self), tracker=_TwinTracker(self),
                          humanoid=_TwinNao(self))

    # -- ground truth (evaluation only: the loop never reads these) ------------------------------

    @property
    def T_world_object(self) -> np.ndarray:
        """(4, 4) the true object pose (file frame to world)."""
        return self.scene.T_world_object

    def walk_obstacles(self) -> list[np.ndarray]:
        """True xy obstacles of NAO's walk: the object's footprint and the arm's."""
        from . import nao

        return [nao.footprint_polygon(self.scene.object_world()), self.workcell.arm_footprint()]

    def judge_bear(self, sitting_yaw: float):
        """The annotators' verdict on the bear NAO let go of
        (:func:`chairprep.robots.bear.judge_seating`), or None when no bear was placed."""
        from . import bear as bear_mod

        if self.bear_outcome is None:
            return None
        return bear_mod.judge_seating(self.bear_outcome, self.scene.object_mesh, self.scene.T_world_object,
                                      sitting_yaw)

    # -- internals -------------------------------------------------------------------------------

    def _next_seed(self) -> int:
        self._counter += 1
        return int(np.random.SeedSequence([self.seed, self._counter]).generate_state(1, np.uint32)[0])

    def _log(self, kind: str, data: dict) -> None:
        self.events.append(_Event(time=float(len(self.events)), kind=kind, data=data))

    def _shifted(self, scene, xy):
        from ..perception.scene import Scene

        low, high = scene.object_bounds()
        shift = np.array([xy[0] - (low[0] + high[0]) / 2, xy[1] - (low[1] + high[1]) / 2, 0.0])
        return Scene(object_mesh=scene.object_mesh, rotation=scene.rotation, position=scene.position + shift,
                     table_size=scene.table_size)

    def _true_scene(self) -> franka.CollisionScene:
        obstacles = [] if self.held is not None else [self.scene.object_world()]
        return franka.CollisionScene(self.panda, table_size=tuple(self.workcell.table_size), obstacles=obstacles,
                                     margin=0.0)

    def _near_handle(self, q: np.ndarray) -> bool:
        """Whether the TCP at ``q`` is within a pre-grasp distance of a handle."""
        p = self.panda.fk(q)[:3, 3]
        for h in self.handles:
            H = self.scene.T_world_object @ np.asarray(h.pose)
            if np.linalg.norm(p - H[:3, 3]) < 0.12:
                return True
        return False

    def _held_world_vertices(self, q: np.ndarray) -> np.ndarray:
        T = self.panda.fk(q) @ self.held
        return np.asarray(self.scene.object_mesh.vertices) @ T[:3, :3].T + T[:3, 3]

    def _held_attachment(self, q: np.ndarray):
        T_world_tcp = self.panda.fk(q)
        world = self.scene.object_mesh.copy()
        world.apply_transform(T_world_tcp @ self.held)
        return franka.Attachment.from_mesh(world, T_world_tcp, seed=0)

    def _payload_ok(self) -> bool:
        return self.object_mass <= franka.PAYLOAD

    def _release(self) -> None:
        T = self.panda.fk(self.q) @ self.held
        world = self._held_world_vertices(self.q)
        low, high = world.min(axis=0), world.max(axis=0)
        self.held = None
        settled = self._place(self.loaded, T[:3, :3], self._next_seed(), table_size=tuple(self.workcell.table_size))
        self.scene = self._shifted(settled, ((low[0] + high[0]) / 2, (low[1] + high[1]) / 2))
        # The settling does not see the hand: an object that tips as it is let go comes to rest
        # where the open hand still is. A real one would lean on the hand and drop into that
        # pose as the hand slides out from under it, so the way out of there is not a collision.
        hand = franka.CollisionScene(self.panda, table_center=(1e3, 1e3),   # the object alone, no table
                                     obstacles=[self.scene.object_world()], margin=0.0)
        links = range(len(franka.LINK_NAMES))
        under = tuple(k for k in links
                      if not hand.is_valid(self.q, ignore_links_for_obstacles=[j for j in links if j != k]))
        if under:
            self.resting_on_hand = (self.q.copy(), tuple(sorted(set(under) | set(_FINGER_LINKS))))
        self._log("release", {"T_world_object": self.scene.T_world_object, "released_at": T,
                              "resting_on": [franka.LINK_NAMES[k] for k in under]})
