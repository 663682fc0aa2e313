"""The scanning scene: an object resting on a table, and the depth images a wrist camera takes of it.

:func:`place_on_table` lets the physics engine put the object down (it is dropped from a given
orientation and settles, as a real object put on a table does), :func:`scan` moves the simulated
camera of :mod:`~chairprep.perception.camera` around it.

The table is a box whose top face is the plane z = 0 of the world, centred at x = y = 0; world z
is up; metres, radians.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import trimesh

from ..errors import InputError, SimulationError
from ..poses import as_rotation
from .camera import (
    CameraIntrinsics,
    DepthFrame,
    DepthNoise,
    _rigid,
    _seed,
    render_depth,
    scan_viewpoints,
)

__all__ = ["DEFAULT_TABLE_SIZE", "Scene", "place_on_table", "scan", "default_viewpoints"]

#: Table size (x, y, thickness), metres: a 1.2 m x 0.8 m lab table top, 5 cm thick.
DEFAULT_TABLE_SIZE = (1.2, 0.8, 0.05)

# Default scan: cameras at this multiple of the object's largest extent from its centre, so the
# whole object and a band of table around it (for the table-plane fit) stay in the 55 x 43
# degree view; never closer than this (RealSense minimum range plus a margin).
_RADIUS_FACTOR = 2.0
_MIN_RADIUS = 0.4


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Scene:
    """An object resting on a table.

    Build it with :func:`place_on_table`.

    Attributes
    ----------
    object_mesh : trimesh.Trimesh
        The object in its file frame, metres (a private copy; use :meth:`object_world`).
    rotation : (3, 3) float64
        Rotation of the object's file frame into the world. Read-only.
    position : (3,) float64
        Where the file frame's origin is in the world, metres. Read-only.
    table_size : (3,) float64
        Table top extents along world x and y and its thickness, metres; the top face is
        z = 0, centred at x = y = 0. Read-only.

    Notes
    -----
    Instances compare by identity.
    """

    object_mesh: trimesh.Trimesh = field(repr=False)
    rotation: np.ndarray
    position: np.ndarray
    table_size: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_TABLE_SIZE))

    def __post_init__(self) -> None:
        if not isinstance(self.object_mesh, trimesh.Trimesh) or len(self.object_mesh.faces) == 0:
            raise InputError("object_mesh must be a trimesh.Trimesh with faces")
        object.__setattr__(self, "object_mesh", self.object_mesh.copy())
        R = as_rotation(self.rotation, "Scene.rotation")
        p = np.array(self.position, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InputError(f"Scene.position must be 3 finite metres, got shape {p.shape}")
        object.__setattr__(self, "rotation", _read_only(R))
        object.__setattr__(self, "position", _read_only(p))
        size = np.array(self.table_size, dtype=np.float64)
        if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
            raise InputError(f"table_size must be 3 positive finite metres (x, y, thickness), got {self.table_size!r}")
        object.__setattr__(self, "table_size", _read_only(size))

    @property
    def T_world_object(self) -> np.ndarray:
        """(4, 4) float64: the object pose, ``p_world = T @ [p_file, 1]``."""
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.rotation, self.position
        return T

    def object_world(self) -> trimesh.Trimesh:
        """A new mesh of the object in the world frame."""
        mesh = self.object_mesh.copy()
        mesh.apply_transform(self.T_world_object)
        return mesh

    def table_mesh(self) -> trimesh.Trimesh:
        """A new box mesh of the table, top face at z = 0, centred at x = y = 0."""
        x, y, t = self.table_size
        return trimesh.creation.box(extents=[x, y, t], transform=trimesh.transformations.translation_matrix(
            [0.0, 0.0, -t / 2.0]))

    def meshes_world(self) -> list[trimesh.Trimesh]:
        """``[table, object]`` in the world: geometry ids 0 and 1 of :func:`render_depth`."""
        return [self.table_mesh(), self.object_world()]

    def object_bounds(self) -> np.ndarray:
        """(2, 3) float64: the object's world axis-aligned bounding box (min, max), metres."""
        return self.object_world().bounds.copy()


def place_on_table(
    mesh: Any,
    rotation: Any = None,
    seed: int = 0,
    *,
    table_size: Sequence[float] = DEFAULT_TABLE_SIZE,
) -> Scene:
    """Put an object on the table as physics does: drop it and let it settle.

    The object is dropped once in the engine (:func:`chairprep.imagine_stable_poses` with
    ``drop_rotations=[rotation]``) from a small height and takes the resting pose it settles
    in; then it is slid (a planar motion, which changes nothing physical) so that the centre of
    its footprint, the world xy bounding box, is at x = y = 0.

    Parameters
    ----------
    mesh : trimesh.Trimesh, chairprep.Mesh, path or (vertices, faces)
        The object, metres, in its file frame (anything :func:`chairprep.load_mesh` reads).
        Not modified.
    rotation : (3, 3) array_like, optional
        Orientation of the file frame in the world at release; identity by default.
    seed : int
        Seed of the drop's small perturbation.
    table_size : (3,) float
        Table extents along x and y and thickness, metres (default 1.2 x 0.8 x 0.05).

    Returns
    -------
    Scene
        The settled object (its pose maps the file frame to the world) and the table.

    Raises
    ------
    InputError
        Bad mesh, rotation, seed or table size; the settled object's footprint does not fit on
        the table.
    SimulationError
        The drop did not settle.
    """
    from ..imagination import imagine_stable_poses
    from ..mesh import Mesh, load_mesh

    seed = _seed(seed)
    size = np.array(table_size, dtype=np.float64)
    if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
        raise InputError(f"table_size must be 3 positive finite metres (x, y, thickness), got {table_size!r}")
    R0 = np.eye(3) if rotation is None else rotation
    loaded = mesh if isinstance(mesh, Mesh) else load_mesh(mesh)
    # Physics runs on the cleaned, canonical mesh; its file-frame copy is what the scene shows.
    file_mesh = trimesh.Trimesh(
        vertices=loaded.vertices @ loaded.T_file_from_canonical[:3, :3].T + loaded.T_file_from_canonical[:3, 3],
        faces=loaded.faces.copy(), process=False, validate=False)
    result = imagine_stable_poses(loaded, drop_rotations=[R0], seed=seed, threads=1)
    coset = int(result.drop_cosets[0])
    if coset < 0:
        raise SimulationError(
            "the object did not come to rest on the table within the simulated time "
            f"({result.params['max_time']:g} s); try another rotation or seed")
    pose = result[coset]
    R, p = np.array(pose.rotation), np.array(pose.position)
    world = file_mesh.vertices @ R.T + p
    low, high = world.min(axis=0), world.max(axis=0)
    footprint = high[:2] - low[:2]
    if np.any(footprint > size[:2]):
        raise InputError(
            f"the object's footprint at rest, {footprint[0]:.3g} m x {footprint[1]:.3g} m, does not fit "
            f"on the {size[0]:.3g} m x {size[1]:.3g} m table; give a larger table_size")
    p = p - np.array([(low[0] + high[0]) / 2.0, (low[1] + high[1]) / 2.0, 0.0])
    return Scene(object_mesh=file_mesh, rotation=R, position=p, table_size=size)


def default_viewpoints(scene: Scene) -> list[np.ndarray]:
    """The default scan of :func:`scan`: :func:`scan_viewpoints` around the object's centre.

    The centre is that of the object's world bounding box; the radius is twice its largest
    extent (at least 0.4 m), so the object fills about half the view and table shows around it.
    Ten views: a ring of 6 at 20 degrees elevation and one of 4 at 45 degrees (see
    :func:`~chairprep.perception.camera.scan_viewpoints` for why).
    """
    if not isinstance(scene, Scene):
        raise InputError(f"scene must be a Scene, got {type(scene).__name__}")
    low, high = scene.object_bounds()
    radius = max(_RADIUS_FACTOR * float(np.max(high - low)), _MIN_RADIUS)
    return scan_viewpoints((low + high) / 2.0, radius)


def scan(
    scene: Scene,
    viewpoints: Sequence[Any] | None = None,
    intrinsics: CameraIntrinsics | None = None,
    noise: DepthNoise | None = None,
    seed: int = 0,
) -> list[DepthFrame]:
    """Take one depth image of the table and the object from each viewpoint.

    Parameters
    ----------
    scene : Scene
        What is on the table.
    viewpoints : sequence of (4, 4) array_like, optional
        Camera poses ``T_world_camera`` (OpenCV frame); default :func:`default_viewpoints`.
    intrinsics : CameraIntrinsics, optional
        Default: RealSense D435 at 640 x 480.
    noise : DepthNoise, optional
        Default ``DepthNoise()``; ``DepthNoise.none()`` for exact depth.
    seed : int
        Seed of the whole scan; view ``i`` uses a seed derived from ``(seed, i)``, so views
        are independent and the same seed gives the same images.

    Returns
    -------
    list of DepthFrame
        One per viewpoint, in order.

    Raises
    ------
    InputError
        Bad scene, viewpoints, intrinsics, noise or seed; a camera that sees nothing (every
        pixel of its depth image invalid: it looks away from the table, or everything is out
        of range).
    """
    if not isinstance(scene, Scene):
        raise InputError(f"scene must be a Scene, got {type(scene).__name__}")
    seed = _seed(seed)
    if viewpoints is None:
        viewpoints = default_viewpoints(scene)
    if isinstance(viewpoints, np.ndarray) and viewpoints.ndim == 2:
        raise InputError("viewpoints must be a list of (4, 4) poses; wrap a single pose in a list")
    try:
        viewpoints = list(viewpoints)
    except TypeError:
        raise InputError("viewpoints must be a list of (4, 4) camera poses") from None
    if not viewpoints:
        raise InputError("viewpoints must hold at least one camera pose")
    poses = [_rigid(T, f"viewpoints[{i}]") for i, T in enumerate(viewpoints)]
    meshes = scene.meshes_world()
    frames = []
    for i, T in enumerate(poses):
        view_seed = int(np.random.SeedSequence([seed, i]).generate_state(1, np.uint64)[0])
        frame = render_depth(meshes, intrinsics, T, noise, view_seed)
        if not np.any(frame.valid):
            eye = np.array2string(T[:3, 3], precision=3)
            axis = np.array2string(T[:3, 2], precision=3)
            raise InputError(
                f"camera {i} (at {eye} m, looking along {axis}) sees nothing: every pixel of its "
                "depth image is invalid; point it at the table")
        frames.append(frame)
    return frames

