"""A simulated wrist RGB-D camera: pinhole intrinsics, a depth-noise model, poses and ray casting.

The robot of the paper scans an unseen object on the table with an Intel RealSense camera on its
wrist. This module is that camera in simulation: :func:`render_depth` ray casts triangle meshes
(the table and the object) with Open3D's :class:`open3d.t.geometry.RaycastingScene` and degrades
the exact depth with a :class:`DepthNoise` model of a RealSense-like stereo sensor.

Frames and conventions
----------------------
*Camera frame* (OpenCV): x right, y down, z forward along the optical axis, metres.
*Pixels*: ``u`` is the column, ``v`` the row; pixel ``(u, v)`` (integers) has its centre at
``(u, v)``, so a point projects to ``u = fx X / Z + cx``, ``v = fy Y / Z + cy`` and the image
centre of a 640 x 480 image is at (319.5, 239.5). *Depth* is the z coordinate in the camera frame
(not the distance along the ray), metres, ``0`` where the pixel is invalid.
*Poses*: ``T_world_camera`` (4, 4) maps camera coordinates to world coordinates,
``p_world = T_world_camera @ [p_camera, 1]``; world z is up and the table top is z = 0.

Open3D is imported inside the functions that need it: it costs a few seconds at import.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..errors import InputError

__all__ = [
    "CameraIntrinsics",
    "DepthNoise",
    "DepthFrame",
    "look_at",
    "scan_viewpoints",
    "render_depth",
]

#: Colour (RGB, uint8) of each geometry in rendered colour images, by index in the list of meshes
#: given to :func:`render_depth` (cycled when there are more); the table first (light wood), the
#: object second (red). Misses are black.
DEFAULT_COLORS = ((190, 150, 100), (200, 50, 50), (60, 120, 200), (80, 170, 80), (200, 200, 60))

# A ray whose geometry id is this value missed everything (Open3D's INVALID_ID, 2^32 - 1).
_MISS_ID = 4294967295


# --------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------


def _number(value: Any, what: str, *, lo: float = -math.inf, hi: float = math.inf,
            lo_open: bool = False, allow_inf: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{what} must be a real number, got {value!r}")
    x = float(value)
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise InputError(f"{what} must be finite, got {value!r}")
    if x < lo or x > hi or (lo_open and x == lo):
        left = "(" if lo_open else "["
        raise InputError(f"{what} must be in {left}{lo:g}, {hi:g}], got {value!r}")
    return x


def _integer(value: Any, what: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not lo <= value <= hi:
        raise InputError(f"{what} must be an integer in [{lo}, {hi}], got {value!r}")
    return int(value)


def _seed(value: Any, what: str = "seed") -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise InputError(f"{what} must be a non-negative integer, got {value!r}")
    return int(value)


def _vector3(value: Any, what: str) -> np.ndarray:
    try:
        v = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be 3 numbers, got {value!r}") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise InputError(f"{what} must be 3 finite numbers, got shape {v.shape}")
    return v


def _rigid(value: Any, what: str) -> np.ndarray:
    """A validated float64 copy of a (4, 4) rigid transform."""
    try:
        T = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a (4, 4) array of numbers") from None
    if T.shape != (4, 4):
        raise InputError(f"{what} must have shape (4, 4), got {T.shape}")
    if not np.all(np.isfinite(T)):
        raise InputError(f"{what} contains NaN or inf")
    R = T[:3, :3]
    err = float(np.abs(R @ R.T - np.eye(3)).max())
    if err > 1e-6 or np.linalg.det(R) < 0 or not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0]):
        raise InputError(
            f"{what} must be a rigid transform: an orthonormal rotation with det +1 "
            f"(|R R^T - I| = {err:.2g}) and last row 0 0 0 1"
        )
    return T


def _frame_list(frames: Any) -> list:
    """``frames`` as a list of DepthFrame (possibly empty), or an InputError naming what is not."""
    if isinstance(frames, DepthFrame):
        raise InputError("frames must be a list of DepthFrame; wrap a single frame in a list")
    try:
        frames = list(frames)
    except TypeError:
        raise InputError(f"frames must be a list of DepthFrame, got {type(frames).__name__}") from None
    for i, f in enumerate(frames):
        if not isinstance(f, DepthFrame):
            raise InputError(f"frames[{i}] must be a DepthFrame, got {type(f).__name__}")
    return frames


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def _inverse(T: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


# --------------------------------------------------------------------------------------------
# Intrinsics
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of a depth camera, OpenCV convention (no lens distortion).

    The defaults are those of an Intel RealSense D435 streaming depth aligned to its colour
    camera at 640 x 480: focal lengths of about 615 px (a 55 x 43 degree field of view) and
    the principal point at (320, 240), half a pixel from the exact image centre (319.5, 239.5)
    (calibrated values of real units differ by a few pixels).

    Attributes
    ----------
    width, height : int
        Image size in pixels (columns, rows).
    fx, fy : float
        Focal lengths in pixels.
    cx, cy : float
        Principal point in pixels; pixel (u, v) has its centre at (u, v).
    """

    width: int = 640
    height: int = 480
    fx: float = 615.0
    fy: float = 615.0
    cx: float = 320.0
    cy: float = 240.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "width", _integer(self.width, "width", 1, 16384))
        object.__setattr__(self, "height", _integer(self.height, "height", 1, 16384))
        for name in ("fx", "fy"):
            object.__setattr__(self, name, _number(getattr(self, name), name, lo=0.0, lo_open=True))
        for name in ("cx", "cy"):
            object.__setattr__(self, name, _number(getattr(self, name), name))

    @classmethod
    def realsense_d435(cls) -> CameraIntrinsics:
        """The defaults: 640 x 480, fx = fy = 615 px, principal point (320, 240)."""
        return cls()

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)``: the shape of this camera's images."""
        return (self.height, self.width)

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 camera matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, points_cam: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Project points of the camera frame onto the image.

        Parameters
        ----------
        points_cam : (n, 3) or (3,) array_like
            Points in the camera frame, metres.

        Returns
        -------
        u, v, depth : (n,) float64 (scalars' arrays of shape () for a (3,) input)
            Column and row in pixels (not rounded, not clipped to the image), and the depth ``Z``
            in metres. Points with ``Z <= 0`` (behind the camera) get ``u = v = nan``.

        Raises
        ------
        InputError
            Wrong shape or non-finite coordinates.
        """
        try:
            p = np.array(points_cam, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError("points_cam must be an (n, 3) array of numbers") from None
        single = p.shape == (3,)
        if single:
            p = p[None]
        if p.ndim != 2 or p.shape[1] != 3:
            raise InputError(f"points_cam must have shape (n, 3) or (3,), got {np.shape(points_cam)}")
        if not np.all(np.isfinite(p)):
            raise InputError("points_cam contains NaN or inf")
        z = p[:, 2]
        front = z > 0
        safe = np.where(front, z, 1.0)
        u = np.where(front, self.fx * p[:, 0] / safe + self.cx, np.nan)
        v = np.where(front, self.fy * p[:, 1] / safe + self.cy, np.nan)
        if single:
            return u[0], v[0], z[0].copy()
        return u, v, z.copy()

    def unproject(self, u: Any, v: Any, depth: Any) -> np.ndarray:
        """Inverse of :meth:`project`: the camera-frame points at pixels ``(u, v)`` and ``depth``.

        Parameters
        ----------
        u, v, depth : array_like of the same shape
            Column, row (pixels) and depth ``Z`` (metres).

        Returns
        -------
        (..., 3) float64
            ``[(u - cx) Z / fx, (v - cy) Z / fy, Z]`` in the camera frame, metres.
        """
        try:
            u, v, z = (np.asarray(a, dtype=np.float64) for a in (u, v, depth))
        except (TypeError, ValueError):
            raise InputError("u, v and depth must be arrays of numbers") from None
        if not (u.shape == v.shape == z.shape):
            raise InputError(f"u, v and depth must have the same shape, got {u.shape}, {v.shape}, {z.shape}")
        return np.stack([(u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z], axis=-1)

    def backproject(self, depth_image: Any) -> np.ndarray:
        """Points of the camera frame seen by the valid pixels of a depth image.

        Parameters
        ----------
        depth_image : (height, width) array_like
            Depth ``Z`` in metres; ``0`` (or NaN, inf, negative) marks an invalid pixel.

        Returns
        -------
        (n, 3) float64
            One point per valid pixel, in row-major pixel order, in the camera frame, metres.
        """
        depth = np.asarray(depth_image, dtype=np.float64)
        if depth.shape != self.shape:
            raise InputError(f"depth_image must have shape {self.shape} (height, width), got {depth.shape}")
        valid = np.isfinite(depth) & (depth > 0)
        v, u = np.nonzero(valid)
        return self.unproject(u, v, depth[v, u])

    def ray_directions(self) -> np.ndarray:
        """(height, width, 3) float64: ``[(u - cx) / fx, (v - cy) / fy, 1]`` for every pixel.

        The camera-frame direction of each pixel's ray, scaled to unit z, so that the ray
        parameter of a hit is its depth.
        """
        u = np.arange(self.width, dtype=np.float64)
        v = np.arange(self.height, dtype=np.float64)
        uu, vv = np.meshgrid(u, v)
        return np.stack([(uu - self.cx) / self.fx, (vv - self.cy) / self.fy, np.ones_like(uu)], axis=-1)


# --------------------------------------------------------------------------------------------
# Noise
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DepthNoise:
    """A RealSense-like model of what a stereo depth camera reports instead of the exact depth.

    Applied in this order to an exact depth image (:meth:`apply`):

    1. **Grazing surfaces**: pixels whose ray meets the surface at an incidence angle (between
       the ray and the surface normal) above ``max_incidence`` are invalid -- stereo matching
       fails on strongly foreshortened texture.
    2. **Depth discontinuities**: pixels whose 3 x 3 neighbourhood of exact depths spans more
       than ``edge_threshold`` (an object edge in front of the table, or the image of the
       object's silhouette against nothing) are invalid with probability ``edge_dropout`` --
       the left and right images see different things there, so the matcher drops them.
    3. **Axial noise**: Gaussian, with standard deviation ``sigma(z) = sigma_a + sigma_b z^2``
       metres. For a stereo camera the depth error grows with the square of the depth,
       ``sigma_z = z^2 sigma_d / (f B)``: with a subpixel disparity error ``sigma_d = 0.05`` px
       (Intel quotes 0.05-0.1), the D435's baseline ``B = 50 mm`` and its depth imagers'
       ``f = 385`` px at 640 x 480, that is ``0.0026 z^2``, hence the default
       ``sigma_b = 0.0025 / m``; ``sigma_a = 1 mm`` is the floor at short range. (The images
       themselves use the colour camera's intrinsics, as depth aligned to colour does.)
    4. **Range**: noisy depths outside ``[min_depth, max_depth]`` are invalid (a D435 sees from
       about 0.15 m to a few metres).

    Invalid pixels are 0. Randomness comes only from ``numpy.random.default_rng(seed)``.

    Attributes
    ----------
    sigma_a : float
        Constant part of the axial standard deviation, metres (default 0.001).
    sigma_b : float
        Quadratic part, 1/metre (default 0.0025): ``sigma(1 m) = 3.5 mm``.
    max_incidence : float
        Largest valid incidence angle, radians in (0, pi/2] (default 75 degrees); pi/2 keeps
        every hit.
    edge_threshold : float
        Depth span over a 3 x 3 neighbourhood, metres, above which a pixel is at a
        discontinuity (default 0.02). A miss counts as infinitely far.
    edge_dropout : float
        Probability in [0, 1] that a discontinuity pixel is invalid (default 0.5).
    min_depth, max_depth : float
        Valid range of reported depths, metres (default 0.15 and 3.0); ``max_depth`` may be inf.
    """

    sigma_a: float = 0.001
    sigma_b: float = 0.0025
    max_incidence: float = math.radians(75.0)
    edge_threshold: float = 0.02
    edge_dropout: float = 0.5
    min_depth: float = 0.15
    max_depth: float = 3.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "sigma_a", _number(self.sigma_a, "sigma_a", lo=0.0))
        object.__setattr__(self, "sigma_b", _number(self.sigma_b, "sigma_b", lo=0.0))
        object.__setattr__(self, "max_incidence", _number(
            self.max_incidence, "max_incidence", lo=0.0, hi=math.pi / 2, lo_open=True))
        object.__setattr__(self, "edge_threshold", _number(
            self.edge_threshold, "edge_threshold", lo=0.0, lo_open=True, allow_inf=True))
        object.__setattr__(self, "edge_dropout", _number(self.edge_dropout, "edge_dropout", lo=0.0, hi=1.0))
        object.__setattr__(self, "min_depth", _number(self.min_depth, "min_depth", lo=0.0))
        object.__setattr__(self, "max_depth", _number(self.max_depth, "max_depth", lo=0.0, allow_inf=True))
        if self.max_depth <= self.min_depth:
            raise InputError(f"max_depth ({self.max_depth:g} m) must exceed min_depth ({self.min_depth:g} m)")

    @classmethod
    def none(cls) -> DepthNoise:
        """Exact depth: no noise, no invalid pixels except misses, unlimited range."""
        return cls(sigma_a=0.0, sigma_b=0.0, max_incidence=math.pi / 2, edge_threshold=math.inf,
                   edge_dropout=0.0, min_depth=0.0, max_depth=math.inf)

    def sigma(self, depth: Any) -> np.ndarray:
        """Axial standard deviation ``sigma_a + sigma_b z^2`` in metres at depth(s) ``z`` (metres)."""
        z = np.asarray(depth, dtype=np.float64)
        return self.sigma_a + self.sigma_b * z * z

    def apply(self, depth: Any, cos_incidence: Any = None, seed: int = 0) -> np.ndarray:
        """Degrade an exact depth image with this model.

        Parameters
        ----------
        depth : (h, w) array_like
            Exact depth, metres; ``0``, NaN or inf where nothing was hit.
        cos_incidence : (h, w) array_like, optional
            Cosine of the angle between each pixel's ray and the normal of the surface it hit;
            without it no pixel counts as grazing.
        seed : int
            Seed of ``numpy.random.default_rng``.

        Returns
        -------
        (h, w) float32
            Reported depth in metres, 0 where invalid. The input is not modified.
        """
        from scipy import ndimage

        rng = np.random.default_rng(_seed(seed))
        z = np.array(depth, dtype=np.float64)
        if z.ndim != 2:
            raise InputError(f"depth must be a 2-D image, got shape {z.shape}")
        hit = np.isfinite(z) & (z > 0)
        valid = hit.copy()
        if cos_incidence is not None:
            c = np.asarray(cos_incidence, dtype=np.float64)
            if c.shape != z.shape:
                raise InputError(f"cos_incidence must have the depth's shape {z.shape}, got {c.shape}")
            # cos is compared with a margin so that max_incidence = pi/2 keeps every hit.
            valid &= np.abs(c) >= math.cos(self.max_incidence) - 1e-12
        # Draw every random number whatever the settings, so that one setting does not shift the
        # stream another one sees.
        drop_draw = rng.random(z.shape)
        gauss = rng.standard_normal(z.shape)
        if self.edge_dropout > 0 and math.isfinite(self.edge_threshold):
            # A miss counts as infinitely far, so the object's silhouette against nothing is an
            # edge too; the span is only evaluated on hits, whose minimum is finite.
            far = np.where(hit, z, np.inf)
            highest = ndimage.maximum_filter(far, size=3, mode="nearest")
            lowest = ndimage.minimum_filter(far, size=3, mode="nearest")
            edge = hit.copy()
            edge[hit] = highest[hit] - lowest[hit] > self.edge_threshold
            valid &= ~(edge & (drop_draw < self.edge_dropout))
        noisy = np.where(valid, z, 0.0)
        noisy = noisy + np.where(valid, self.sigma(noisy) * gauss, 0.0)
        valid &= (noisy >= self.min_depth) & (noisy <= self.max_depth) & (noisy > 0)
        return np.where(valid, noisy, 0.0).astype(np.float32)


# --------------------------------------------------------------------------------------------
# Frames
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class DepthFrame:
    """One depth image (optionally with colour) and the camera that took it.

    Attributes
    ----------
    depth : (height, width) float32
        Depth ``Z`` in the camera frame, metres; 0 = invalid. Read-only.
    intrinsics : CameraIntrinsics
        The camera's pinhole model; ``depth.shape == intrinsics.shape``.
    T_world_camera : (4, 4) float64
        Pose of the camera (OpenCV frame) in the world, ``p_world = T @ [p_camera, 1]``. Read-only.
    rgb : (height, width, 3) uint8 or None
        Colour image registered to ``depth``, or None. Read-only.
    truth_geometry_id : (height, width) int16 or None
        Simulation ground truth, for tests and evaluation only (a real camera has no such
        thing, and nothing in the reconstruction reads it): for each pixel the index, in the
        list of meshes rendered, of the mesh its ray hit first, -1 for a miss. Independent of
        the depth's validity. Read-only.

    Notes
    -----
    Arrays are read-only copies. Instances compare by identity.
    """

    depth: np.ndarray
    intrinsics: CameraIntrinsics
    T_world_camera: np.ndarray
    rgb: np.ndarray | None = field(default=None, repr=False)
    truth_geometry_id: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.intrinsics, CameraIntrinsics):
            raise InputError(f"intrinsics must be a CameraIntrinsics, got {type(self.intrinsics).__name__}")
        shape = self.intrinsics.shape
        try:
            depth = np.array(self.depth, dtype=np.float32)
        except (TypeError, ValueError):
            raise InputError("depth must be an array of numbers") from None
        if depth.shape != shape:
            raise InputError(f"depth must have shape {shape} (the intrinsics' height, width), got {depth.shape}")
        if not np.all(np.isfinite(depth)) or np.any(depth < 0):
            raise InputError("depth must be finite and non-negative (0 marks invalid pixels)")
        object.__setattr__(self, "depth", _read_only(depth))
        object.__setattr__(self, "T_world_camera", _read_only(_rigid(self.T_world_camera, "T_world_camera")))
        if self.rgb is not None:
            rgb = np.array(self.rgb)
            if rgb.shape != shape + (3,) or rgb.dtype != np.uint8:
                raise InputError(f"rgb must be a uint8 array of shape {shape + (3,)}, got {rgb.dtype} {rgb.shape}")
            object.__setattr__(self, "rgb", _read_only(rgb))
        if self.truth_geometry_id is not None:
            ids = np.array(self.truth_geometry_id)
            if ids.shape != shape or not np.issubdtype(ids.dtype, np.integer):
                raise InputError(f"truth_geometry_id must be an integer array of shape {shape}")
            object.__setattr__(self, "truth_geometry_id", _read_only(ids.astype(np.int16)))

    @property
    def valid(self) -> np.ndarray:
        """(height, width) bool: pixels with a depth."""
        return self.depth > 0

    @property
    def T_camera_world(self) -> np.ndarray:
        """(4, 4) float64: the inverse of ``T_world_camera`` (the "extrinsic" matrix)."""
        return _inverse(self.T_world_camera)

    def points_camera(self) -> np.ndarray:
        """(n, 3) float64: the valid pixels' points in the camera frame, row-major, metres."""
        return self.intrinsics.backproject(self.depth)

    def points_world(self) -> np.ndarray:
        """(n, 3) float64: the valid pixels' points in the world frame, row-major, metres."""
        p = self.points_camera()
        T = self.T_world_camera
        return p @ T[:3, :3].T + T[:3, 3]


# --------------------------------------------------------------------------------------------
# Poses
# --------------------------------------------------------------------------------------------


def look_at(eye: Any, target: Any, up: Any = (0.0, 0.0, 1.0)) -> np.ndarray:
    """Pose of a camera at ``eye`` looking at ``target``, OpenCV camera frame.

    Parameters
    ----------
    eye, target : (3,) array_like
        Camera centre and the point on its optical axis, world frame, metres.
    up : (3,) array_like, default (0, 0, 1)
        World direction that should appear up in the image (the camera's -y lies in the plane
        of the optical axis and ``up``). When the optical axis is parallel to ``up`` (looking
        straight down), world +y is used instead, so a downward camera has x along world +x
        and y along world -y.

    Returns
    -------
    (4, 4) float64
        ``T_world_camera``: columns of the rotation are the camera's x (right), y (down) and
        z (forward, towards ``target``) axes in the world; the translation is ``eye``.

    Raises
    ------
    InputError
        Non-finite input, ``eye == target`` or a zero ``up``.
    """
    eye = _vector3(eye, "eye")
    target = _vector3(target, "target")
    up = _vector3(up, "up")
    forward = target - eye
    n = np.linalg.norm(forward)
    if n < 1e-12:
        raise InputError("eye and target must differ: a camera cannot look at its own centre")
    if np.linalg.norm(up) < 1e-12:
        raise InputError("up must be a non-zero vector")
    z = forward / n
    x = np.cross(z, up / np.linalg.norm(up))
    if np.linalg.norm(x) < 1e-9:
        # Looking along up: any horizontal-ish reference will do; world y unless up is along it.
        alternative = (0.0, 1.0, 0.0) if abs(up[1]) < 0.9 * np.linalg.norm(up) else (1.0, 0.0, 0.0)
        x = np.cross(z, alternative)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


#: Default rings of :func:`scan_viewpoints`: elevations (radians above the horizontal through the
#: centre) and cameras per ring.
DEFAULT_ELEVATIONS = (math.radians(20.0), math.radians(45.0))
DEFAULT_N_AZIMUTH = (6, 4)


def scan_viewpoints(
    center: Any = (0.0, 0.0, 0.0),
    radius: float = 1.0,
    elevations: Sequence[float] = DEFAULT_ELEVATIONS,
    n_azimuth: int | Sequence[int] = DEFAULT_N_AZIMUTH,
    *,
    azimuth_offset: float = math.radians(45.0),
    top: bool = False,
) -> list[np.ndarray]:
    """Camera poses on rings around and above an object, all looking at its centre.

    Like the paper's wrist camera, moved by the arm through predefined poses around and above
    the object. The default set is 10 views: a ring of 6 at 20 degrees elevation and a ring of
    4 at 45 degrees, the upper ring turned by 45 degrees. Why: a stereo camera loses surfaces
    seen at more than about 75 degrees incidence (see :class:`DepthNoise`), and the fusion keeps
    only surface seen by at least two views; 6 low views 60 degrees apart see every vertical
    face, whatever its azimuth, from two directions within 60 degrees of its normal, and the
    upper ring sees the tops and seats (a view from straight above adds little: it sees tops
    only, which the upper ring already sees twice). Measured at twice the object's size as
    radius: every point of a box's sides and top is seen twice, and of a four-legged chair's
    surface 73 % (the rest is under the seat or between the legs), against 41 % and 37 % for
    two rings of 4 at 25 and 55 degrees plus a top view.

    Parameters
    ----------
    center : (3,) array_like
        The point every camera looks at (the object's centre), world frame, metres.
    radius : float
        Distance from ``center`` to every camera, metres.
    elevations : sequence of float
        Elevation of each ring, radians in (-pi/2, pi/2), above the horizontal plane through
        ``center``.
    n_azimuth : int or sequence of int
        Cameras per ring, evenly spaced in azimuth: one count for every ring, or one per ring.
    azimuth_offset : float
        Azimuth of ring ``k``'s first camera is ``k * azimuth_offset`` radians (world x is 0,
        counter-clockwise seen from above), so rings can interleave.
    top : bool
        Add one camera straight above ``center`` (its image x along world +x).

    Returns
    -------
    list of (4, 4) float64
        ``T_world_camera`` of every view (OpenCV frame), ring by ring, the top view last.
    """
    center = _vector3(center, "center")
    radius = _number(radius, "radius", lo=0.0, lo_open=True)
    if isinstance(n_azimuth, numbers.Integral) and not isinstance(n_azimuth, bool):
        counts = None
    else:
        try:
            counts = [_integer(n, "n_azimuth", 0, 360) for n in n_azimuth]
        except TypeError:
            raise InputError(f"n_azimuth must be an integer or one integer per ring, got {n_azimuth!r}") from None
    azimuth_offset = _number(azimuth_offset, "azimuth_offset")
    if not isinstance(top, (bool, np.bool_)):
        raise InputError(f"top must be True or False, got {top!r}")
    try:
        elevations = [float(e) for e in elevations]
    except (TypeError, ValueError):
        raise InputError(f"elevations must be a sequence of numbers, got {elevations!r}") from None
    for e in elevations:
        if not (math.isfinite(e) and abs(e) < math.pi / 2):
            raise InputError(f"every elevation must be in (-pi/2, pi/2) radians, got {e!r}")
    if counts is None:
        counts = [_integer(n_azimuth, "n_azimuth", 0, 360)] * len(elevations)
    elif len(counts) != len(elevations):
        raise InputError(f"n_azimuth has {len(counts)} counts for {len(elevations)} elevations")
    poses = []
    for k, (elevation, n) in enumerate(zip(elevations, counts)):
        for i in range(n):
            azimuth = k * azimuth_offset + 2.0 * math.pi * i / n
            direction = np.array([math.cos(elevation) * math.cos(azimuth),
                                  math.cos(elevation) * math.sin(azimuth), math.sin(elevation)])
            poses.append(look_at(center + radius * direction, center))
    if top:
        poses.append(look_at(center + np.array([0.0, 0.0, radius]), center))
    if not poses:
        raise InputError("no viewpoint: give n_azimuth >= 1 with at least one elevation, or top=True")
    return poses


# --------------------------------------------------------------------------------------------
# Rendering
# --------------------------------------------------------------------------------------------


def _as_triangles(mesh: Any, index: int) -> tuple[np.ndarray, np.ndarray]:
    vertices = getattr(mesh, "vertices", None)
    faces = getattr(mesh, "faces", None)
    if vertices is None or faces is None:
        raise InputError(f"meshes_world[{index}] must be a trimesh.Trimesh, got {type(mesh).__name__}")
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise InputError(f"meshes_world[{index}] must have (n, 3) vertices and at least one (m, 3) face")
    if not np.all(np.isfinite(v)):
        raise InputError(f"meshes_world[{index}] has NaN or infinite vertices")
    if not np.issubdtype(f.dtype, np.integer) or f.min() < 0 or f.max() >= len(v):
        raise InputError(f"meshes_world[{index}] has face indices out of range")
    return v, f


def render_depth(
    meshes_world: Sequence[Any],
    intrinsics: CameraIntrinsics | None,
    T_world_camera: Any,
    noise: DepthNoise | None = None,
    seed: int = 0,
    *,
    colors: Sequence[Sequence[int]] | None = None,
) -> DepthFrame:
    """Render what a depth camera at ``T_world_camera`` reports for meshes in the world.

    One ray per pixel is cast through the pixel centre with Open3D's ray casting (Embree); the
    first hit gives the exact depth, the hit triangle's normal the incidence angle, then
    ``noise`` degrades it (:meth:`DepthNoise.apply`). The colour image shades each mesh's
    colour by the cosine of the incidence angle (a light at the camera), so the table and the
    object differ in colour, as they do to the robot; nothing is segmented in the depth.

    Parameters
    ----------
    meshes_world : sequence of trimesh.Trimesh
        Triangle meshes in the world frame, metres (e.g. ``[table, object]``). Not modified.
    intrinsics : CameraIntrinsics or None
        The camera; None for the default (RealSense D435 at 640 x 480).
    T_world_camera : (4, 4) array_like
        Camera pose, OpenCV camera frame (see :func:`look_at`).
    noise : DepthNoise, optional
        The sensor model; None for the default ``DepthNoise()``; ``DepthNoise.none()`` for exact
        depth.
    seed : int
        Seed of the noise; the same seed gives the same image.
    colors : sequence of (r, g, b), optional
        uint8 colour of each mesh; default :data:`DEFAULT_COLORS`.

    Returns
    -------
    DepthFrame
        With ``rgb`` and the ground truth ``truth_geometry_id`` (index into ``meshes_world``).

    Raises
    ------
    InputError
        No mesh, a mesh without faces or with non-finite vertices, a bad pose, noise or seed.
    """
    import open3d as o3d

    intrinsics = CameraIntrinsics() if intrinsics is None else intrinsics
    if not isinstance(intrinsics, CameraIntrinsics):
        raise InputError(f"intrinsics must be a CameraIntrinsics or None, got {type(intrinsics).__name__}")
    noise = DepthNoise() if noise is None else noise
    if not isinstance(noise, DepthNoise):
        raise InputError(f"noise must be a DepthNoise or None, got {type(noise).__name__}")
    seed = _seed(seed)
    T = _rigid(T_world_camera, "T_world_camera")
    if isinstance(meshes_world, (str, bytes)) or not isinstance(meshes_world, Sequence) or len(meshes_world) == 0:
        raise InputError("meshes_world must be a non-empty list of trimesh.Trimesh in the world frame")
    palette = DEFAULT_COLORS if colors is None else colors
    try:
        palette = np.array(palette, dtype=np.int64)
    except (TypeError, ValueError):
        raise InputError("colors must be a sequence of (r, g, b) triples") from None
    if palette.ndim != 2 or palette.shape[1] != 3 or len(palette) == 0 or palette.min() < 0 or palette.max() > 255:
        raise InputError("colors must be a non-empty sequence of (r, g, b) triples in [0, 255]")

    scene = o3d.t.geometry.RaycastingScene()
    ids = []
    for i, mesh in enumerate(meshes_world):
        v, f = _as_triangles(mesh, i)
        ids.append(scene.add_triangles(o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(f.astype(np.uint32))))
    # Rays through the pixel centres of the OpenCV convention (Open3D's create_rays_pinhole goes
    # through u + 0.5); directions have unit camera-z, so t_hit is the depth itself.
    d_cam = intrinsics.ray_directions()
    R, eye = T[:3, :3], T[:3, 3]
    d_world = d_cam @ R.T
    rays = np.concatenate([np.broadcast_to(eye, d_world.shape), d_world], axis=-1).astype(np.float32)
    hits = scene.cast_rays(o3d.core.Tensor(rays))
    t_hit = hits["t_hit"].numpy().astype(np.float64)
    geometry = hits["geometry_ids"].numpy().astype(np.int64)
    normals = hits["primitive_normals"].numpy().astype(np.float64)

    hit = np.isfinite(t_hit) & (geometry != _MISS_ID)
    exact = np.where(hit, t_hit, 0.0)
    norm = np.linalg.norm(normals, axis=-1) * np.linalg.norm(d_world, axis=-1)
    cos = np.abs(np.einsum("hwk,hwk->hw", normals, d_world)) / np.where(norm > 0, norm, 1.0)
    depth = noise.apply(exact, np.where(hit, cos, 1.0), seed)

    lookup = {int(g): k for k, g in enumerate(ids)}
    truth = np.full(intrinsics.shape, -1, dtype=np.int16)
    for g, k in lookup.items():
        truth[geometry == g] = k
    shade = 0.35 + 0.65 * np.clip(cos, 0.0, 1.0)
    base = palette[np.maximum(truth, 0) % len(palette)].astype(np.float64)
    rgb = np.where((truth >= 0)[..., None], base * shade[..., None], 0.0)
    rgb = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
    return DepthFrame(depth=depth, intrinsics=intrinsics, T_world_camera=T, rgb=rgb, truth_geometry_id=truth)
