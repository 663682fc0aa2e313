"""Simulated fiducial-tag detection: where the wrist camera sees the tags on the object's handles.

The chairs of the paper carry grasp handles with a fiducial tag (AprilTag-like) on each; the
robot tracks the object's pose through them while it turns the object over between two scans.
Here :func:`detect_tags` plays the tag detector on the simulated scans: a tag is reported in a
view only where a real detector could see it, with its pose perturbed by seeded noise.

Frames
------
*Tag frame*: origin at the centre of the tag, on the bar's bottom face; z is the tag's outward
normal (the handle frame's z, see :class:`chairprep.objects.generate.Handle`), x and y along
its edges. ``T_world_tag`` maps tag coordinates to world coordinates, metres.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..errors import InputError
from .camera import DepthFrame, _frame_list, _number, _seed
from .scene import Scene

__all__ = ["TagDetection", "detect_tags", "tag_pose_in_object", "T_handle_tag"]

# A ray to the tag centre that hits something this much closer than the tag is occluded, metres:
# a few mm, well above the ray caster's float32 error at 1-2 m and below any occluder's thickness.
_OCCLUSION_TOLERANCE = 0.003


@dataclass(frozen=True, eq=False)
class TagDetection:
    """One tag seen in one depth frame.

    Attributes
    ----------
    tag_id : int
        The tag's id (that of its handle).
    T_world_tag : (4, 4) float64
        The detected tag pose (tag frame to world, metres), with the detector's noise. Read-only.
    frame_index : int
        Index of the frame (view) in which it was seen.

    Notes
    -----
    Instances compare by identity.
    """

    tag_id: int
    T_world_tag: np.ndarray
    frame_index: int

    def __post_init__(self) -> None:
        T = np.array(self.T_world_tag, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InputError(f"T_world_tag must be a finite (4, 4) transform, got shape {T.shape}")
        T.setflags(write=False)
        object.__setattr__(self, "T_world_tag", T)
        object.__setattr__(self, "tag_id", int(self.tag_id))
        object.__setattr__(self, "frame_index", int(self.frame_index))

    @property
    def position(self) -> np.ndarray:
        """(3,) float64: the detected tag centre in the world, metres."""
        return self.T_world_tag[:3, 3].copy()

    @property
    def normal(self) -> np.ndarray:
        """(3,) float64: the detected tag's outward normal (its z axis) in the world."""
        return self.T_world_tag[:3, 2].copy()


def tag_pose_in_object(handle: Any) -> np.ndarray:
    """(4, 4) float64: the pose of a handle's tag in the object's mesh frame.

    The tag is on the bar's outer end face (the face at x = +size[0] / 2 of the handle frame,
    facing away from the seat's centre), where cameras around the object see it whichever way
    the chair lies: tag z (its outward normal) = handle x, tag x = handle y, tag y = handle z.

    Parameters
    ----------
    handle : chairprep.objects.generate.Handle
        Or anything with a (4, 4) ``pose`` (handle to mesh frame) and a (3,) ``size`` (metres).
    """
    try:
        pose = np.array(handle.pose, dtype=np.float64)
        size = np.array(handle.size, dtype=np.float64)
    except (AttributeError, TypeError, ValueError):
        raise InputError(
            f"a handle must have a (4, 4) pose and a (3,) size (see chairprep.objects.generate.Handle), "
            f"got {type(handle).__name__}") from None
    if pose.shape != (4, 4) or size.shape != (3,) or not (np.all(np.isfinite(pose)) and np.all(np.isfinite(size))):
        raise InputError("a handle's pose must be a finite (4, 4) transform and its size 3 finite metres")
    R = pose[:3, :3]
    if np.abs(R @ R.T - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
        raise InputError("a handle's pose must be a rigid transform")
    return pose @ T_handle_tag(size)


def T_handle_tag(size: Any) -> np.ndarray:
    """(4, 4) float64: the tag's pose in the handle frame of a bar of extents ``size`` (metres):
    centred on its outer end face, its normal along the bar (see :func:`tag_pose_in_object`)."""
    T = np.eye(4)
    T[:3, :3] = [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    T[0, 3] = float(np.asarray(size, dtype=np.float64)[0]) / 2.0
    return T


def _check_handles(handles: Any) -> list:
    if handles is None:
        return []
    try:
        handles = list(handles)
    except TypeError:
        raise InputError(f"handles must be a sequence of Handle, got {type(handles).__name__}") from None
    ids = []
    for i, h in enumerate(handles):
        tag_id = getattr(h, "tag_id", None)
        if isinstance(tag_id, bool) or not isinstance(tag_id, numbers.Integral):
            raise InputError(f"handles[{i}] must have an integer tag_id, got {tag_id!r}")
        ids.append(int(tag_id))
    if len(set(ids)) != len(ids):
        raise InputError(f"handles must have distinct tag ids, got {ids}")
    return handles


def _small_rotation(rotvec: np.ndarray) -> np.ndarray:
    """Rodrigues: the rotation of a rotation vector (radians)."""
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-15:
        return np.eye(3)
    k = rotvec / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * K @ K


def detect_tags(
    scene: Scene,
    frames: Sequence[DepthFrame],
    handles: Sequence[Any],
    *,
    position_noise: float = 0.002,
    angle_noise: float = math.radians(1.0),
    max_view_angle: float = math.radians(60.0),
    seed: int = 0,
) -> tuple[TagDetection, ...]:
    """Detect the handles' tags in each frame of a scan, as a fiducial detector would.

    A tag is detected in a frame when all of these hold:

    - its centre projects inside the image (and lies in front of the camera);
    - it is not occluded: the ray from the camera centre to the tag centre, cast against the
      scene's exact geometry (table and object, as the depth renderer sees them), first hits
      something within 3 mm of the tag centre. The tag lies on the bar's bottom face, so an
      unoccluded ray ends on the tag itself;
    - it faces the camera: the angle between the tag's outward normal and the direction from the
      tag to the camera is at most ``max_view_angle`` (detectors lose strongly foreshortened tags).

    The detected pose is the true tag pose -- the scene's object pose times the tag's pose on the
    object (:func:`tag_pose_in_object`) -- perturbed on the right, in the tag frame, by a rotation
    whose rotation vector has independent Gaussian components of standard deviation
    ``angle_noise`` and a translation with independent Gaussian components of standard deviation
    ``position_noise``.

    Parameters
    ----------
    scene : Scene
        The object on the table (its true pose); from :func:`~chairprep.perception.place_on_table`.
    frames : sequence of DepthFrame
        The scan: only each frame's camera pose and intrinsics are used.
    handles : sequence of Handle
        The object's handles (:attr:`chairprep.objects.generate.GeneratedObject.handles`), poses
        in the object's mesh frame (the frame of ``scene.object_mesh``); distinct tag ids. Empty
        (or None) for an object without tags: nothing is detected.
    position_noise : float
        Standard deviation of each coordinate of the detected tag centre, metres (default 2 mm).
    angle_noise : float
        Standard deviation of each component of the orientation error's rotation vector, radians
        (default 1 degree).
    max_view_angle : float
        Largest angle between tag normal and view direction, radians in (0, pi] (default 60 deg).
    seed : int
        Seed of the noise. Detection ``(frame i, tag k)`` draws from a generator seeded by
        ``(seed, i, tag_id)``, so its noise does not depend on which other tags are seen.

    Returns
    -------
    tuple of TagDetection
        Sorted by frame index, then tag id.

    Raises
    ------
    InputError
        Bad scene, frames, handles or parameters.
    """
    import open3d as o3d

    if not isinstance(scene, Scene):
        raise InputError(f"scene must be a Scene, got {type(scene).__name__}")
    frames = _frame_list(frames)
    handles = _check_handles(handles)
    position_noise = _number(position_noise, "position_noise", lo=0.0, hi=1.0)
    angle_noise = _number(angle_noise, "angle_noise", lo=0.0, hi=math.pi)
    max_view_angle = _number(max_view_angle, "max_view_angle", lo=0.0, hi=math.pi, lo_open=True)
    seed = _seed(seed)
    if not handles or not frames:
        return ()

    T_world_object = scene.T_world_object
    tags = [(int(h.tag_id), T_world_object @ tag_pose_in_object(h)) for h in handles]
    rays = o3d.t.geometry.RaycastingScene()
    for mesh in scene.meshes_world():
        rays.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
                           o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)))
    cos_limit = math.cos(max_view_angle)
    detections = []
    for i, f in enumerate(frames):
        T_wc = np.asarray(f.T_world_camera)
        eye = T_wc[:3, 3]
        K = f.intrinsics
        for tag_id, T_wt in tags:
            centre, normal = T_wt[:3, 3], T_wt[:3, 2]
            u, v, z = K.project(T_wc[:3, :3].T @ (centre - eye))
            # Pixel centres run from 0 to width - 1; a centre within half a pixel of them is in the image.
            if not (z > 0 and -0.5 <= u <= K.width - 0.5 and -0.5 <= v <= K.height - 0.5):
                continue
            offset = eye - centre
            distance = float(np.linalg.norm(offset))
            if distance <= 0 or float(normal @ offset) / distance < cos_limit:
                continue
            ray = np.concatenate([eye, -offset / distance])[None].astype(np.float32)
            t_hit = float(rays.cast_rays(o3d.core.Tensor(ray))["t_hit"].numpy()[0])
            if not (math.isfinite(t_hit) and t_hit > distance - _OCCLUSION_TOLERANCE):
                continue
            rng = np.random.default_rng([seed, i, tag_id])
            noise = np.eye(4)
            # Both draws always happen, so one noise level does not shift the other's stream.
            noise[:3, :3] = _small_rotation(angle_noise * rng.standard_normal(3))
            translation = position_noise * rng.standard_normal(3)
            T = T_wt @ noise
            # The position noise is isotropic, so drawing it in the world frame is the same.
            T[:3, 3] = centre + translation
            detections.append(TagDetection(tag_id=tag_id, T_world_tag=T, frame_index=i))
    detections.sort(key=lambda d: (d.frame_index, d.tag_id))
    return tuple(detections)
