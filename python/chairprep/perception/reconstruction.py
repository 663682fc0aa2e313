"""Reconstruct the object on the table from depth frames: filter, fuse (TSDF), remove the table, cluster.

The steps are those of the paper's perception (Meng et al., "Prepare the Chair for the Bear!"):

1. **Filter each depth image**: drop pixels at depth discontinuities (their 3 x 3 neighbourhood
   of valid depths spans more than ``edge_ratio`` times the depth: mixed and flying pixels of a
   real sensor sit there) and beyond ``depth_max``.
2. **Find the table**: RANSAC plane fits on the fused, voxel-downsampled cloud of all views (a
   seeded numpy RANSAC: Open3D's ``segment_plane`` gives another plane every run, even with its
   seed set). A plane counts as the table only when its normal is within 10 degrees of world z
   and its height within ``table_tolerance`` of ``table_height`` -- otherwise it is a face of
   the object (a box top, or a box side that has more points than the visible table) and the
   search goes on without its inliers. The plane is refined by least squares on all raw points
   within 1 cm of it (about a million: on the default scans of a box and a chair the final
   plane is within 0.03 mm and 0.01 degree of the truth). Pixels on the table (closer to it
   than ``table_margin``) and below it are then dropped from every depth image -- except on a
   band of table around the object's footprint (5 cm, or 4 truncation distances): fused with
   the object, that band tells the volume where free space ends at the object's foot, so the
   object's sides reach down to the table instead of fraying out a centimetre above it
   (without it the lowest 1-2 cm of a box's sides, seen against dropped table pixels, are
   lost).
3. **Fuse** the filtered images into a truncated signed distance field with Open3D's
   :class:`open3d.t.geometry.VoxelBlockGrid`, voxel ``voxel_size``. Every view updates every
   allocated block, so each also carves the free space in front of what it sees, which erases
   what another view's noise put there.
4. **Extract** the zero level set as a triangle mesh (marching cubes) where at least
   ``min_views`` views observed it.
5. **Remove the table again** from the extracted surface: the plane is re-fitted by RANSAC to
   the fused table (smoother than any one view) in a band narrow enough to leave out the
   object's foot, and everything closer than ``table_margin`` to it, or below it, is cut.
6. **Cluster** (DBSCAN on a voxel-downsampled copy of the vertices) and keep the largest cluster,
   the object, with any cluster of at least 0.5 % of its size lying over its footprint (a part
   that an occlusion cut off, such as a leg whose top is hidden under the seat). Other clusters
   (noise specks, table fragments, something beside the object) are dropped.

What the result is, and how imagination uses it
-----------------------------------------------
The mesh is the surface the cameras saw, in the world frame (metres): an **open** surface. Its
bottom face is missing, because the table hides it; the lowest ``table_margin`` of its sides is
cut with the table; surfaces no camera saw (under a low seat, inside a narrow gap) are holes. The
imagination engine needs a solid: :func:`chairprep.load_mesh` (which
:func:`chairprep.imagine_stable_poses` and :func:`chairprep.imagine` call on any mesh) computes
the mass properties of a non-watertight mesh from a voxel fill -- a voxel is inside when at
least 5 of its 6 axis rays cross the surface an odd number of times, which tolerates one missing
side such as the open bottom -- and warns that it did so; collisions come from a convex
decomposition (V-HACD) of the surface, which closes it. So ``imagine_stable_poses(rec.mesh)``
works on the reconstruction as it is (tested on a reconstructed box). What it cannot know is the
shape of the hidden bottom (a box and a box open at the bottom look the same from above):
that is what active scanning -- turning the object over and scanning again -- adds later.

Several scans of the object in different poses (active scanning, :mod:`~chairprep.perception.active`)
are fused into one model by :func:`fuse_scans`, given the rigid motion between them.

Open3D is imported inside :func:`reconstruct` and :func:`fuse_scans`; it costs a few seconds at
import.
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import trimesh
from scipy import ndimage
from scipy.spatial import cKDTree

from ..errors import InputError, ReconstructionError
from .camera import DepthFrame, _frame_list, _number, _seed

__all__ = ["Reconstruction", "ReconstructionError", "reconstruct", "fuse_scans", "chamfer_distance"]

# A plane whose normal is within this angle of world z may be the table.
_TABLE_MAX_TILT = math.radians(10.0)
# RANSAC inlier distance for finding the table, metres (several sensor sigmas at 1 m, well below
# any object's height).
_PLANE_RANSAC_DISTANCE = 0.01
# RANSAC: random triples tried (in chunks, vectorised), and points each plane is scored on. With
# the table at a quarter of the points, 1000 triples miss it with probability 1e-7.
_RANSAC_ITERATIONS = 1000
_RANSAC_CHUNK = 100
_RANSAC_MAX_POINTS = 20_000
# Planes tried before giving up on finding the table.
_PLANE_MAX_TRIES = 6
# Voxel of the downsampled cloud the table is searched in, metres: even density over the views.
_PLANE_VOXEL = 0.01
# Default voxel size: the object's largest extent over this, clamped to the range below.
_VOXELS_PER_EXTENT = 100
_VOXEL_RANGE = (0.002, 0.01)
# Points this far above the table are the object, never table noise, metres (used only to size
# the default voxel).
_EXTENT_CLEARANCE = 0.02
# The table is kept for fusion this far (metres, at least 4 truncation distances) around the
# object's footprint.
_TABLE_BAND = 0.05
# Clusters of at least this fraction of the largest one's size, lying over its footprint, are
# parts of the object.
_MIN_PART_FRACTION = 0.005
# Open3D voxel blocks are this many voxels on a side.
_BLOCK_RESOLUTION = 8


@dataclass(frozen=True, eq=False)
class Reconstruction:
    """The object reconstructed by :func:`reconstruct`.

    Attributes
    ----------
    mesh : trimesh.Trimesh
        The object's surface in the world frame, metres: open at the bottom (see the module
        notes). A private copy is returned by :meth:`to_trimesh`.
    points : (n, 3) float64
        The object's surface points (the mesh's vertices), world frame, metres. Read-only.
    table_plane : (4,) float64
        The table plane ``a x + b y + c z + d = 0`` with ``(a, b, c)`` a unit normal pointing up
        (world frame, metres). Read-only.
    timings : dict of str to float
        Wall time of each step, seconds: ``filter``, ``table``, ``fuse``, ``extract``,
        ``segment`` and ``total``.
    params : dict
        Every parameter used (defaults resolved), and counts: ``n_frames``,
        ``n_pixels_fused`` (depth pixels left after filtering), ``table_inliers`` (raw points
        the table plane was fitted to), ``n_blocks`` (TSDF voxel blocks), ``n_clusters`` and
        ``n_clusters_kept`` (DBSCAN clusters above the table, and those kept as the object),
        ``cluster_fraction`` (fraction of the downsampled surface above the table that was
        kept).

    Notes
    -----
    Instances compare by identity.
    """

    mesh: trimesh.Trimesh = field(repr=False)
    points: np.ndarray = field(repr=False)
    table_plane: np.ndarray
    timings: dict
    params: dict

    def __post_init__(self) -> None:
        points = np.array(self.points, dtype=np.float64)
        points.setflags(write=False)
        plane = np.array(self.table_plane, dtype=np.float64)
        plane.setflags(write=False)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "table_plane", plane)

    def to_trimesh(self) -> trimesh.Trimesh:
        """A new copy of ``mesh``."""
        return self.mesh.copy()

    def __repr__(self) -> str:
        return (f"Reconstruction(vertices={len(self.mesh.vertices)}, faces={len(self.mesh.faces)}, "
                f"table_plane={np.array2string(self.table_plane, precision=4)}, "
                f"total={self.timings.get('total', float('nan')):.2f} s)")


# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------


def chamfer_distance(a_points: Any, b_points: Any) -> tuple[float, float]:
    """Symmetric Chamfer distance between two point sets.

    Parameters
    ----------
    a_points, b_points : (n, 3), (m, 3) array_like
        Points in the same frame, metres.

    Returns
    -------
    mean : float
        ``(mean_a min_b |a - b| + mean_b min_a |a - b|) / 2``, metres.
    p95 : float
        The larger of the two directed 95th percentiles of the nearest-neighbour distances,
        metres.

    Raises
    ------
    InputError
        Wrong shapes, an empty set or non-finite points.
    """
    a = _points(a_points, "a_points")
    b = _points(b_points, "b_points")
    d_ab = cKDTree(b).query(a)[0]
    d_ba = cKDTree(a).query(b)[0]
    mean = 0.5 * (float(d_ab.mean()) + float(d_ba.mean()))
    p95 = max(float(np.percentile(d_ab, 95)), float(np.percentile(d_ba, 95)))
    return mean, p95


def _points(value: Any, what: str) -> np.ndarray:
    try:
        p = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be an (n, 3) array of numbers") from None
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0:
        raise InputError(f"{what} must have shape (n, 3) with n >= 1, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError(f"{what} contains NaN or inf")
    return p


def _check_frames(frames: Any) -> list[DepthFrame]:
    frames = _frame_list(frames)
    if not frames:
        raise InputError("frames is empty: give at least one DepthFrame (see chairprep.perception.scan)")
    for i, f in enumerate(frames):
        T = np.asarray(f.T_world_camera)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InputError(f"frames[{i}].T_world_camera must be a finite (4, 4) pose")
        d = np.asarray(f.depth)
        if d.shape != f.intrinsics.shape:
            raise InputError(f"frames[{i}].depth has shape {d.shape}, its intrinsics say {f.intrinsics.shape}")
        if not np.all(np.isfinite(d)):
            raise InputError(f"frames[{i}].depth contains NaN or inf")
        if not np.any(d > 0):
            raise InputError(
                f"frames[{i}] has no valid depth pixel (all 0): its camera saw nothing; drop it or fix its pose")
    shape = frames[0].intrinsics.shape
    for i, f in enumerate(frames):
        if f.intrinsics.shape != shape:
            raise InputError(
                f"frames[{i}] is {f.intrinsics.shape[1]} x {f.intrinsics.shape[0]} pixels but frames[0] is "
                f"{shape[1]} x {shape[0]}: every frame must come from the same camera resolution")
    return frames


def _discontinuities(depth: np.ndarray, ratio: float) -> np.ndarray:
    """Valid pixels whose 3 x 3 neighbourhood of valid depths spans more than ``ratio * depth``."""
    valid = depth > 0
    highest = ndimage.maximum_filter(np.where(valid, depth, -np.inf), size=3, mode="nearest")
    lowest = ndimage.minimum_filter(np.where(valid, depth, np.inf), size=3, mode="nearest")
    edge = np.zeros_like(valid)
    edge[valid] = (highest[valid] - lowest[valid]) > ratio * depth[valid]
    return edge


def _world_points(frame: DepthFrame, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World points of the pixels with ``depth > 0`` and their (row, column) indices."""
    v, u = np.nonzero(depth > 0)
    p = frame.intrinsics.unproject(u, v, depth[v, u].astype(np.float64))
    T = np.asarray(frame.T_world_camera)
    return p @ T[:3, :3].T + T[:3, 3], np.stack([v, u], axis=1)


def _fit_plane(points: np.ndarray) -> np.ndarray:
    """Least-squares plane (a, b, c, d) through points, unit normal with c >= 0."""
    centre = points.mean(axis=0)
    r = points - centre
    _, vectors = np.linalg.eigh(r.T @ r)
    n = vectors[:, 0]  # the direction of least spread
    if n[2] < 0:
        n = -n
    return np.array([n[0], n[1], n[2], -float(n @ centre)])


def _plane_height(plane: np.ndarray) -> float:
    """Height of the plane above the world origin (z where it crosses the z axis)."""
    return -plane[3] / plane[2]


def _ransac_plane(points: np.ndarray, threshold: float, rng: np.random.Generator) -> np.ndarray:
    """Indices of the inliers (within ``threshold`` metres) of the plane through 3 of ``points``
    that has the most inliers among ``_RANSAC_ITERATIONS`` random triples.

    Plain RANSAC in numpy rather than Open3D's ``segment_plane``, whose parallel sampling gives
    a different plane from run to run even with its seed set. Planes are scored on at most
    ``_RANSAC_MAX_POINTS`` of the points.
    """
    score = points
    if len(points) > _RANSAC_MAX_POINTS:
        score = points[np.sort(rng.choice(len(points), _RANSAC_MAX_POINTS, replace=False))]
    best_count, best = -1, None
    for _ in range(_RANSAC_ITERATIONS // _RANSAC_CHUNK):
        sample = score[rng.integers(0, len(score), size=(_RANSAC_CHUNK, 3))]
        normals = np.cross(sample[:, 1] - sample[:, 0], sample[:, 2] - sample[:, 0])
        length = np.linalg.norm(normals, axis=1)
        ok = length > 1e-12
        if not np.any(ok):
            continue
        normals = normals[ok] / length[ok, None]
        offsets = -np.einsum("ij,ij->i", normals, sample[ok, 0])
        counts = (np.abs(score @ normals.T + offsets) < threshold).sum(axis=0)
        k = int(np.argmax(counts))
        if counts[k] > best_count:
            best_count, best = int(counts[k]), np.r_[normals[k], offsets[k]]
    if best is None:
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(np.abs(points @ best[:3] + best[3]) < threshold)


def _find_table(points: np.ndarray, sparse: np.ndarray, table_height: float, tolerance: float,
                rng: np.random.Generator) -> tuple[np.ndarray, int]:
    """The table plane: RANSAC on ``sparse`` (downsampled) points until a plane is horizontal and
    near ``table_height``, then least squares on the full-resolution ``points`` near it."""
    remaining = sparse
    rejected = []
    for _ in range(_PLANE_MAX_TRIES):
        if len(remaining) < 3:
            break
        inliers = _ransac_plane(remaining, _PLANE_RANSAC_DISTANCE, rng)
        if len(inliers) < 3:
            break
        plane = _fit_plane(remaining[inliers])
        tilt = math.acos(min(1.0, abs(plane[2])))
        height = _plane_height(plane) if abs(plane[2]) > 1e-9 else math.nan
        if tilt <= _TABLE_MAX_TILT and abs(height - table_height) <= tolerance:
            # Refit on every raw point in the band around it, twice so that the band is centred
            # on the plane: noise is symmetric about the surface, so the fit is unbiased.
            for _ in range(2):
                near = np.abs(points @ plane[:3] + plane[3]) < _PLANE_RANSAC_DISTANCE
                plane = _fit_plane(points[near])
            return plane, int(near.sum())
        rejected.append(f"tilt {math.degrees(tilt):.0f} deg at height {height:.3f} m")
        keep = np.ones(len(remaining), dtype=bool)
        keep[inliers] = False
        remaining = remaining[keep]
    detail = "; ".join(rejected) if rejected else "no plane"
    raise ReconstructionError(
        f"no table plane found: looked for a plane within {math.degrees(_TABLE_MAX_TILT):.0f} deg of horizontal "
        f"and {tolerance:g} m of table_height={table_height:g} m, found {detail}. Do the views show the "
        "table around the object, and is table_height right?")


def _downsample(points: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """The centroid of the points in every occupied voxel, and for every point its voxel's index.

    Centroids, not one representative per voxel: a representative of a noisy surface is biased
    towards whichever view it came from, a centroid is not.
    """
    keys = np.floor(points / voxel).astype(np.int64)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    _, inverse, counts = np.unique(flat, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    centroids = np.stack([np.bincount(inverse, weights=points[:, k]) for k in range(3)], axis=1)
    return centroids / counts[:, None], inverse


# --------------------------------------------------------------------------------------------
# Pieces of the pipeline (also used by active scanning to fuse several scans)
# --------------------------------------------------------------------------------------------


def _filter_depths(frames: Sequence[DepthFrame], depth_max: float, edge_ratio: float) -> list[np.ndarray]:
    """Step 1: float64 copies of the depth images without pixels beyond ``depth_max`` metres or
    at depth discontinuities (``edge_ratio``, see :func:`reconstruct`)."""
    depths = []
    for f in frames:
        d = np.array(f.depth, dtype=np.float64)
        d[d > depth_max] = 0.0
        if math.isfinite(edge_ratio):
            d[_discontinuities(d, edge_ratio)] = 0.0
        depths.append(d)
    return depths


@dataclass(frozen=True, eq=False)
class _Table:
    """The table plane of one scan (its world frame) and the object's extent above it."""

    plane: np.ndarray  # (4,) a x + b y + c z + d = 0, unit normal up
    n_table: int  # raw points the plane was fitted to
    low: np.ndarray  # (3,) 0.5th percentile of the points clearly above the table (world)
    high: np.ndarray  # (3,) 99.5th percentile
    extent: float  # largest of the footprint's sides and the object's height, metres


def _table_and_footprint(views: list, table_height: float, table_tolerance: float,
                         rng: np.random.Generator) -> _Table:
    """Step 2, first half: the table plane from every view's world points (``(points, pixels)``
    pairs of :func:`_world_points`), and the object's footprint and size above it. Appends each
    view's heights above the plane to its pair (``views[i]`` becomes ``(points, pixels, h)``)."""
    import open3d as o3d

    everything = np.concatenate([p for p, _ in views])
    # Voxel centroids (Open3D averages) even out the density of near and far views.
    sparse = np.asarray(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(everything)).voxel_down_sample(
        _PLANE_VOXEL).points)
    plane, n_table = _find_table(everything, sparse, table_height, table_tolerance, rng)
    del everything
    views[:] = [(p, pix, p @ plane[:3] + plane[3]) for p, pix in views]
    high = np.concatenate([p[h > _EXTENT_CLEARANCE] for p, _, h in views])
    if len(high) < 10:
        raise ReconstructionError(
            f"nothing on the table: only {len(high)} depth points lie more than {_EXTENT_CLEARANCE:g} m above "
            "the table plane; do the cameras look at the object?")
    # The object's size and footprint from points clearly above the table (noise never reaches
    # that high; the percentiles ignore the odd stray point).
    lo_q, hi_q = np.percentile(high, [0.5, 99.5], axis=0)
    top = float(np.percentile(high @ plane[:3] + plane[3], 99.5))
    extent = float(max(hi_q[0] - lo_q[0], hi_q[1] - lo_q[1], top))
    return _Table(plane=plane, n_table=n_table, low=lo_q, high=hi_q, extent=extent)


def _drop_table_pixels(views: list, depths: list[np.ndarray], table: _Table, table_margin: float,
                       band: float | None) -> int:
    """Step 2, second half: zero, in ``depths`` (in place), the pixels closer than
    ``table_margin`` to the table or below it, except within ``band`` metres of the object's
    footprint (None: no exception, the whole table goes). ``views`` as left by
    :func:`_table_and_footprint`. Returns the number of pixels left to fuse."""
    n_fused = 0
    for (p, pix, h), d in zip(views, depths):
        drop = h < table_margin
        if band is not None:
            near_object = np.all((p[:, :2] >= table.low[:2] - band) & (p[:, :2] <= table.high[:2] + band), axis=1)
            drop &= ~near_object
        d[pix[drop, 0], pix[drop, 1]] = 0.0
        n_fused += int((~drop).sum())
    return n_fused


def _fuse(depths: list[np.ndarray], intrinsics: list, extrinsics: list, *, voxel_size: float,
          truncation: float, depth_max: float, min_views: int,
          timings: dict) -> tuple[np.ndarray, np.ndarray, int]:
    """Steps 3 and 4: fuse depth images into a TSDF and extract its zero level set.

    ``depths`` (metres, 0 = skip) were taken by cameras of ``intrinsics`` (CameraIntrinsics) at
    ``extrinsics`` (``T_camera_frame``, (4, 4)), where the frame is the one the surface comes out
    in. Returns the vertices (metres, that frame) and triangles, sorted so that the same input
    gives the same arrays, and the number of voxel blocks. Times go into ``timings["fuse"]``
    and ``timings["extract"]``.
    """
    import open3d as o3d

    t = time.perf_counter()
    trunc_multiplier = truncation / voxel_size
    device = o3d.core.Device("CPU:0")
    images, Ks, Es = [], [], []
    for d, intr, E in zip(depths, intrinsics, extrinsics):
        images.append(o3d.t.geometry.Image(o3d.core.Tensor(np.ascontiguousarray(d, dtype=np.float32))))
        K = intr.K
        # Open3D looks voxels up in pixel floor(u): half a pixel turns that into the nearest
        # pixel centre of the OpenCV convention used here.
        K[0, 2] += 0.5
        K[1, 2] += 0.5
        Ks.append(o3d.core.Tensor(K))
        Es.append(o3d.core.Tensor(np.asarray(E, dtype=np.float64)))
    probe = o3d.t.geometry.VoxelBlockGrid(
        attr_names=("tsdf", "weight"), attr_dtypes=(o3d.core.float32, o3d.core.float32),
        attr_channels=((1), (1)), voxel_size=voxel_size, block_resolution=_BLOCK_RESOLUTION,
        block_count=16, device=device)
    blocks = []
    for image, K, E in zip(images, Ks, Es):
        coords = probe.compute_unique_block_coordinates(image, K, E, 1.0, depth_max, trunc_multiplier)
        blocks.append(coords.numpy())
    union = np.unique(np.concatenate(blocks), axis=0).astype(np.int32)
    grid = o3d.t.geometry.VoxelBlockGrid(
        attr_names=("tsdf", "weight"), attr_dtypes=(o3d.core.float32, o3d.core.float32),
        attr_channels=((1), (1)), voxel_size=voxel_size, block_resolution=_BLOCK_RESOLUTION,
        block_count=int(len(union) * 1.25) + 64, device=device)
    union_tensor = o3d.core.Tensor(union)
    for image, K, E in zip(images, Ks, Es):
        # Every view updates every block, so each also carves free space in front of what it sees.
        grid.integrate(union_tensor, image, K, E, 1.0, depth_max, trunc_multiplier)
    timings["fuse"] = time.perf_counter() - t

    t = time.perf_counter()
    # Open3D keeps voxels whose weight (one per view) is strictly above the threshold.
    try:
        surface = grid.extract_triangle_mesh(weight_threshold=min_views - 0.5)
        vertices = surface.vertex.positions.numpy().astype(np.float64)
        triangles = surface.triangle.indices.numpy().astype(np.int64)
    except RuntimeError:  # Open3D raises instead of returning an empty mesh
        vertices, triangles = np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    # Marching cubes runs in parallel and lists vertices in a different order every run: sort
    # them (and the faces) so the same frames give the same arrays.
    order = np.lexsort(vertices.T[::-1])
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    vertices = vertices[order]
    triangles = rank[triangles]
    triangles = triangles[np.lexsort(triangles.T[::-1])]
    timings["extract"] = time.perf_counter() - t
    if len(triangles) == 0:
        raise ReconstructionError(
            f"the fused volume has no surface seen by at least min_views={min_views} views; "
            "scan from more viewpoints or lower min_views")
    return vertices, triangles, int(len(union))


def _refine_table(vertices: np.ndarray, plane: np.ndarray, table_margin: float,
                  rng: np.random.Generator) -> np.ndarray:
    """Step 5, first half: the table plane re-fitted to the fused surface near it, or ``plane``."""
    # The fused table is smoother than any one view: re-fit the plane to it (RANSAC in a band
    # narrow enough to leave out the object's foot), if it agrees with the first estimate.
    near = np.flatnonzero(np.abs(vertices @ plane[:3] + plane[3]) < 0.5 * table_margin)
    if len(near) >= 100:
        inliers = _ransac_plane(vertices[near], 0.25 * table_margin, rng)
        if len(inliers) >= 100:
            refined = _fit_plane(vertices[near[inliers]])
            if (math.acos(min(1.0, refined[2])) <= _TABLE_MAX_TILT
                    and abs(_plane_height(refined) - _plane_height(plane)) < 0.5 * table_margin):
                plane = refined
    return plane


def _object_cluster(vertices: np.ndarray, triangles: np.ndarray, keep: np.ndarray, voxel_size: float,
                    cluster_eps: float) -> tuple[trimesh.Trimesh, int, int, float]:
    """Step 6: the object's part of the surface, among the vertices flagged ``keep`` (above the
    table). Returns the mesh, the numbers of clusters found and kept, and the kept fraction of
    the downsampled vertices."""
    import open3d as o3d

    if keep.sum() < 10:
        raise ReconstructionError("nothing of the fused surface lies above the table")
    candidates = np.flatnonzero(keep)
    sparse, inverse = _downsample(vertices[candidates], 2.0 * voxel_size)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(sparse))
    labels = np.asarray(cloud.cluster_dbscan(eps=cluster_eps, min_points=4, print_progress=False))
    if labels.size == 0 or labels.max() < 0:
        raise ReconstructionError("DBSCAN found no cluster above the table")
    counts = np.bincount(labels[labels >= 0])
    best = int(np.argmax(counts))
    # The largest cluster is the object. A part that an occlusion cut off it (the top of a leg
    # hidden under a seat) is another cluster over the same footprint: keep such clusters too
    # unless they are specks. Clusters beside the footprint are something else.
    foot_low = sparse[labels == best, :2].min(axis=0) - cluster_eps
    foot_high = sparse[labels == best, :2].max(axis=0) + cluster_eps
    kept = [best]
    for k in range(len(counts)):
        if k == best or counts[k] < _MIN_PART_FRACTION * counts[best]:
            continue
        part = sparse[labels == k, :2]
        if np.all(part.min(axis=0) >= foot_low) and np.all(part.max(axis=0) <= foot_high):
            kept.append(k)
    keep = np.zeros(len(vertices), dtype=bool)
    keep[candidates[np.isin(labels[inverse], kept)]] = True
    faces = triangles[keep[triangles].all(axis=1)]
    if len(faces) == 0:
        raise ReconstructionError("the object's cluster has no complete triangle")
    used = np.unique(faces)
    remap = np.full(len(vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    mesh = trimesh.Trimesh(vertices=vertices[used], faces=remap[faces], process=True)
    return (mesh, int(labels.max() + 1), len(kept), float(counts[kept].sum() / max(len(labels), 1)))


# --------------------------------------------------------------------------------------------
# The pipeline
# --------------------------------------------------------------------------------------------


def reconstruct(
    frames: Sequence[DepthFrame],
    *,
    voxel_size: float | None = None,
    table_height: float = 0.0,
    table_tolerance: float = 0.05,
    table_margin: float = 0.006,
    edge_ratio: float = 0.03,
    depth_max: float | None = None,
    truncation: float | None = None,
    min_views: int = 1,
    cluster_eps: float | None = None,
    seed: int = 0,
) -> Reconstruction:
    """Reconstruct the object on the table from posed depth frames (see the module notes for the steps).

    Parameters
    ----------
    frames : sequence of DepthFrame
        Depth images with their camera poses in the world (e.g. from
        :func:`~chairprep.perception.scan`), all of one resolution.
    voxel_size : float, optional
        TSDF voxel edge, metres. Default: the largest extent of the points above the table
        divided by 100, clamped to [2 mm, 1 cm] (about 4.5 mm for a child-size chair): fine
        enough for 2 cm legs and 1.5 cm backrests, coarse enough that fusion takes a fraction
        of a second.
    table_height : float
        Expected height of the table top in the world, metres (default 0: the world's table).
        The plane is estimated from the data; this only tells the table from horizontal faces
        of the object.
    table_tolerance : float
        How far the estimated table may be from ``table_height``, metres (default 0.05).
    table_margin : float
        Points closer to the table than this are the table, metres (default 6 mm: about twice
        the sensor noise at 1 m, 3.5 mm, and several times that of the fused table; below any
        feature of a chair). The object's lowest ``table_margin`` is lost with it.
    edge_ratio : float
        A pixel is at a depth discontinuity and dropped when its valid 3 x 3 neighbours span more
        than this fraction of its depth (default 0.03: 3 cm at 1 m, above what a surface seen at
        75 degrees incidence spans plus noise).
    depth_max : float, optional
        Depths beyond this are dropped, metres; default the largest valid depth of the frames.
    truncation : float, optional
        TSDF truncation distance, metres; default ``max(2 voxels, 1 cm)``: two to three sensor
        sigmas at the scan's distances, so noisy samples still average, yet thinner than the
        1.5-2 cm walls and backrests of the objects, whose two sides would otherwise blur into
        each other (1.5-2 cm truncation measured 1.5 mm worse on a bucket's walls).
    min_views : int
        Surface is extracted only where at least this many views observed it (default 1).
        Free-space carving and clustering already remove single-view noise; 2 would also drop
        the surfaces only one view sees (the inside of a crate, the tops of legs under a seat),
        which measured worse on every generated object.
    cluster_eps : float, optional
        DBSCAN neighbourhood radius, metres; default 3 voxels of the downsampled cloud
        (``2 * voxel_size``), so parts of the object closer than about 1-3 cm stay one cluster.
    seed : int
        Seed of the RANSAC plane fits (``numpy.random.default_rng``); the same frames and seed
        give the same result.

    Returns
    -------
    Reconstruction

    Raises
    ------
    InputError
        No frames, a frame that is not a DepthFrame, an all-invalid depth image, frames of
        different resolutions, non-finite poses or depths, bad parameters.
    ReconstructionError
        No table plane was found, or nothing above it survived fusion and clustering.
    """
    import open3d as o3d

    t_start = time.perf_counter()
    frames = _check_frames(frames)
    table_height = _number(table_height, "table_height")
    table_tolerance = _number(table_tolerance, "table_tolerance", lo=0.0, lo_open=True)
    table_margin = _number(table_margin, "table_margin", lo=0.0)
    edge_ratio = _number(edge_ratio, "edge_ratio", lo=0.0, lo_open=True, allow_inf=True)
    if isinstance(min_views, bool) or not isinstance(min_views, numbers.Integral) or min_views < 1:
        raise InputError(f"min_views must be a positive integer, got {min_views!r}")
    min_views = int(min_views)
    seed = _seed(seed)
    if depth_max is None:
        depth_max = max(float(np.asarray(f.depth).max()) for f in frames) * 1.001
    depth_max = _number(depth_max, "depth_max", lo=0.0, lo_open=True)
    timings: dict[str, float] = {}

    # 1. Per-view filtering.
    t = time.perf_counter()
    depths = _filter_depths(frames, depth_max, edge_ratio)
    views = [_world_points(f, d) for f, d in zip(frames, depths)]
    timings["filter"] = time.perf_counter() - t

    # 2. The table plane, then drop the table and everything below it from every view -- except
    # the table right around the object: fused with it, it tells the volume where free space
    # ends at the object's foot, so the object's sides reach down to the table instead of
    # fraying out a centimetre above it. It is cut from the fused surface in step 5.
    t = time.perf_counter()
    rng = np.random.default_rng(seed)
    table = _table_and_footprint(views, table_height, table_tolerance, rng)
    plane, n_table = table.plane, table.n_table
    if voxel_size is None:
        voxel_size = float(np.clip(table.extent / _VOXELS_PER_EXTENT, *_VOXEL_RANGE))
    voxel_size = _number(voxel_size, "voxel_size", lo=1e-4, hi=0.1)
    if truncation is None:
        truncation = max(2.0 * voxel_size, 0.01)
    truncation = _number(truncation, "truncation", lo=voxel_size)
    if cluster_eps is None:
        cluster_eps = 3.0 * (2.0 * voxel_size)
    cluster_eps = _number(cluster_eps, "cluster_eps", lo=0.0, lo_open=True)
    band = max(_TABLE_BAND, 4.0 * truncation)
    n_fused = _drop_table_pixels(views, depths, table, table_margin, band)
    del views
    timings["table"] = time.perf_counter() - t

    # 3. TSDF fusion, 4. surface extraction.
    vertices, triangles, n_blocks = _fuse(
        depths, [f.intrinsics for f in frames], [np.asarray(f.T_camera_world) for f in frames],
        voxel_size=voxel_size, truncation=truncation, depth_max=depth_max, min_views=min_views,
        timings=timings)

    # 5. Table removal on the surface, 6. the largest cluster.
    t = time.perf_counter()
    plane = _refine_table(vertices, plane, table_margin, rng)
    keep = vertices @ plane[:3] + plane[3] >= table_margin
    mesh, n_clusters, n_kept, fraction = _object_cluster(vertices, triangles, keep, voxel_size, cluster_eps)
    timings["segment"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t_start

    params = dict(
        voxel_size=voxel_size, table_height=table_height, table_tolerance=table_tolerance,
        table_margin=table_margin, edge_ratio=edge_ratio, depth_max=depth_max, truncation=truncation,
        min_views=min_views, cluster_eps=cluster_eps, seed=seed,
        n_frames=len(frames), n_pixels_fused=n_fused, table_inliers=n_table,
        n_clusters=n_clusters, n_clusters_kept=n_kept, cluster_fraction=fraction,
        n_blocks=n_blocks,
    )
    return Reconstruction(mesh=mesh, points=mesh.vertices.copy(), table_plane=plane, timings=timings, params=params)


def _transform_plane(plane: np.ndarray, T: np.ndarray) -> np.ndarray:
    """The plane ``n . x + d = 0`` after the rigid motion ``x -> T x``."""
    n = T[:3, :3] @ plane[:3]
    return np.r_[n, plane[3] - n @ T[:3, 3]]


def fuse_scans(
    scans: Sequence[Sequence[DepthFrame]],
    transforms: Sequence[Any],
    *,
    reference: int = -1,
    voxel_size: float | None = None,
    table_height: float = 0.0,
    table_tolerance: float = 0.05,
    table_margin: float = 0.01,
    edge_ratio: float = 0.03,
    depth_max: float | None = None,
    truncation: float | None = None,
    min_views: int = 1,
    cluster_eps: float | None = None,
    seed: int = 0,
) -> Reconstruction:
    """Reconstruct an object from several scans, each of it in another pose on the table.

    Scan ``k`` is a list of frames posed in its own world frame, in which the table is where
    :func:`reconstruct` expects it (``table_height``) and the object rests in pose ``k``;
    ``transforms[k]`` maps that world frame into the common *fusion frame*, where the object
    is one rigid body. Every scan is filtered and its table found in its own world frame (the
    table is elsewhere relative to the object in each scan) and its table pixels are dropped;
    then every depth image is fused into one TSDF with camera poses
    ``transforms[k] @ T_world_camera``, and the surface is extracted and clustered as in
    :func:`reconstruct`.

    Tables: unlike :func:`reconstruct`, no band of table is fused around the object, and nothing
    is cut from the surface afterwards, because in the fusion frame one scan's table is a plane
    through space another scan sees as empty or as the object: the face a box rested on in one
    scan is its top in the other, and a cut at either table would remove it. What lay close to
    one scan's table is seen by another scan; so each scan's table pixels are dropped with a
    wider margin (default 1 cm, 3 sigma of the sensor noise at 1 m, so that no table noise
    survives as specks), and its lowest centimetre and frayed foot are left to the other scans.
    Surface below any scan's table (by more than ``table_margin``) is dropped.

    Parameters
    ----------
    scans : sequence of sequences of DepthFrame
        One or more scans (e.g. from :func:`~chairprep.perception.scan`), all frames of one
        resolution.
    transforms : sequence of (4, 4) array_like
        One rigid transform per scan, from its world frame to the fusion frame, metres.
    reference : int
        Index of the scan whose object size sets the default voxel size and whose table, in the
        fusion frame, is the result's ``table_plane`` (default -1, the last scan).
    table_margin : float
        Pixels of a scan closer than this to its table, or below it, are dropped, metres
        (default 0.01).
    voxel_size, table_height, table_tolerance, edge_ratio, depth_max, truncation, min_views, cluster_eps
        As for :func:`reconstruct`; the default ``depth_max`` comes from every frame.
    seed : int
        Seed of the RANSAC plane fits.

    Returns
    -------
    Reconstruction
        In the fusion frame. ``params`` holds the parameters, ``n_scans``, ``reference``,
        ``table_planes`` (every scan's table in the fusion frame) and the counts of
        :func:`reconstruct` (``table_inliers`` summed over the scans); ``timings`` the steps of
        :func:`reconstruct`.

    Raises
    ------
    InputError
        No scan, a scan without frames, transforms not one rigid (4, 4) per scan, a bad
        ``reference`` or parameter (and everything :func:`reconstruct` refuses).
    ReconstructionError
        As for :func:`reconstruct`, in any scan.
    """
    from .camera import _inverse, _rigid

    t_start = time.perf_counter()
    if isinstance(scans, (DepthFrame, str, bytes)):
        raise InputError("scans must be a list of scans, each a list of DepthFrame")
    try:
        scans = [s if isinstance(s, DepthFrame) else list(s) for s in scans]
    except TypeError:
        raise InputError("scans must be a list of scans, each a list of DepthFrame") from None
    if not scans:
        raise InputError("scans is empty: give at least one scan")
    for k, s in enumerate(scans):
        if isinstance(s, DepthFrame):
            raise InputError(f"scans[{k}] is a single DepthFrame: scans must be a list of lists of frames")
        if not s:
            raise InputError(f"scans[{k}] has no frame")
    frames = _check_frames([f for s in scans for f in s])
    if isinstance(transforms, np.ndarray) and transforms.ndim == 2:
        raise InputError("transforms must be one (4, 4) transform per scan; wrap a single one in a list")
    try:
        transforms = list(transforms)
    except TypeError:
        raise InputError("transforms must be a list of (4, 4) rigid transforms, one per scan") from None
    if len(transforms) != len(scans):
        raise InputError(f"got {len(transforms)} transforms for {len(scans)} scans: give one per scan")
    transforms = [_rigid(T, f"transforms[{k}]") for k, T in enumerate(transforms)]
    if isinstance(reference, bool) or not isinstance(reference, numbers.Integral) \
            or not -len(scans) <= reference < len(scans):
        raise InputError(f"reference must be a scan index in [{-len(scans)}, {len(scans) - 1}], got {reference!r}")
    reference = int(reference) % len(scans)
    table_height = _number(table_height, "table_height")
    table_tolerance = _number(table_tolerance, "table_tolerance", lo=0.0, lo_open=True)
    table_margin = _number(table_margin, "table_margin", lo=0.0)
    edge_ratio = _number(edge_ratio, "edge_ratio", lo=0.0, lo_open=True, allow_inf=True)
    if isinstance(min_views, bool) or not isinstance(min_views, numbers.Integral) or min_views < 1:
        raise InputError(f"min_views must be a positive integer, got {min_views!r}")
    min_views = int(min_views)
    seed = _seed(seed)
    if depth_max is None:
        depth_max = max(float(np.asarray(f.depth).max()) for f in frames) * 1.001
    depth_max = _number(depth_max, "depth_max", lo=0.0, lo_open=True)
    timings: dict[str, float] = {"filter": 0.0, "table": 0.0}

    # 1.-2. Per scan, in its own world frame: filter, find the table, drop it.
    rng = np.random.default_rng(seed)
    all_depths, all_intrinsics, all_extrinsics, planes = [], [], [], []
    n_fused = n_table = 0
    ref_extent = None
    for k, scan in enumerate(scans):
        t = time.perf_counter()
        depths = _filter_depths(scan, depth_max, edge_ratio)
        views = [_world_points(f, d) for f, d in zip(scan, depths)]
        timings["filter"] += time.perf_counter() - t
        t = time.perf_counter()
        table = _table_and_footprint(views, table_height, table_tolerance, rng)
        n_fused += _drop_table_pixels(views, depths, table, table_margin, None)
        del views
        n_table += table.n_table
        if k == reference:
            ref_extent = table.extent
        planes.append(_transform_plane(table.plane, transforms[k]))
        T_world_fusion = _inverse(transforms[k])
        for f, d in zip(scan, depths):
            all_depths.append(d)
            all_intrinsics.append(f.intrinsics)
            all_extrinsics.append(np.asarray(f.T_camera_world) @ T_world_fusion)
        timings["table"] += time.perf_counter() - t
    if voxel_size is None:
        voxel_size = float(np.clip(ref_extent / _VOXELS_PER_EXTENT, *_VOXEL_RANGE))
    voxel_size = _number(voxel_size, "voxel_size", lo=1e-4, hi=0.1)
    if truncation is None:
        truncation = max(2.0 * voxel_size, 0.01)
    truncation = _number(truncation, "truncation", lo=voxel_size)
    if cluster_eps is None:
        cluster_eps = 3.0 * (2.0 * voxel_size)
    cluster_eps = _number(cluster_eps, "cluster_eps", lo=0.0, lo_open=True)

    # 3.-4. One TSDF in the fusion frame.
    vertices, triangles, n_blocks = _fuse(
        all_depths, all_intrinsics, all_extrinsics, voxel_size=voxel_size, truncation=truncation,
        depth_max=depth_max, min_views=min_views, timings=timings)
    del all_depths

    # 5.-6. Nothing of the object is below a table; cluster.
    t = time.perf_counter()
    keep = np.ones(len(vertices), dtype=bool)
    for plane in planes:
        keep &= vertices @ plane[:3] + plane[3] >= -table_margin
    mesh, n_clusters, n_kept, fraction = _object_cluster(vertices, triangles, keep, voxel_size, cluster_eps)
    timings["segment"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t_start

    params = dict(
        voxel_size=voxel_size, table_height=table_height, table_tolerance=table_tolerance,
        table_margin=table_margin, edge_ratio=edge_ratio, depth_max=depth_max, truncation=truncation,
        min_views=min_views, cluster_eps=cluster_eps, seed=seed, n_scans=len(scans), reference=reference,
        table_planes=[p.tolist() for p in planes],
        n_frames=len(frames), n_pixels_fused=n_fused, table_inliers=n_table,
        n_clusters=n_clusters, n_clusters_kept=n_kept, cluster_fraction=fraction, n_blocks=n_blocks,
    )
    return Reconstruction(mesh=mesh, points=mesh.vertices.copy(), table_plane=planes[reference], timings=timings,
                          params=params)
