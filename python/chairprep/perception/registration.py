"""Rigid registration of two scans of an object: coarse-to-fine point-to-plane ICP.

Active scanning (:mod:`~chairprep.perception.active`) turns the object over between two scans;
the tags on its handles (or the commanded rotation) give a first estimate of how it moved, and
:func:`register` refines that estimate on the two reconstructed clouds, so that every depth image
can be fused in one frame.

Frames: both clouds are in world coordinates (metres), of the first and the second scan; the
transform maps the source (first) cloud onto the target (second) one, ``p_target = T @ [p, 1]``.

Open3D is imported inside the functions that need it; it costs a few seconds at import.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..errors import InputError
from .camera import _rigid

__all__ = ["Registration", "register", "global_estimate", "default_voxel_sizes", "transform_error"]

# Default voxel sizes: the target's largest extent over these (coarse to fine), e.g. 3 cm, 1.1 cm
# and 4.5 mm for a 45 cm chair. The finest matches the TSDF voxel of the reconstruction (extent /
# 100), below which the clouds hold no more detail; the coarsest is a few times the error of a
# centroid-aligned initial guess, so that ICP can still pull it in.
_VOXEL_DIVISORS = (15.0, 40.0, 100.0)
# Correspondences farther apart than this many voxels of the current level are ignored: wide
# enough to capture the residual error of the previous level, narrow enough that surfaces seen in
# one scan only (the two faces of a 3 cm seat) do not pair up with the wrong side.
_CORRESPONDENCE_VOXELS = 2.0
# Normals from neighbours within this many voxels (at most _NORMAL_NN of them).
_NORMAL_RADIUS_VOXELS = 3.0
_NORMAL_NN = 30
# With oriented normals, pairs whose normals differ by more than this are not the same surface.
_MAX_NORMAL_ANGLE = math.radians(30.0)
# Global estimate: FPFH features at the middle level's voxel (extent / 40), described over 5
# voxels (a chair's leg or seat edge), RANSAC on 3-point samples whose edges agree within 10%.
_GLOBAL_VOXEL_DIVISOR = 40.0
_FEATURE_RADIUS_VOXELS = 5.0
_RANSAC_DISTANCE_VOXELS = 1.5
_RANSAC_ITERATIONS = 20_000
_RANSAC_BATCH = 500


@dataclass(frozen=True)
class Registration:
    """The result of :func:`register`.

    Attributes
    ----------
    transform : (4, 4) float64
        Rigid transform mapping source points onto the target, ``p_target = T @ [p_source, 1]``.
        Read-only.
    fitness : float
        Fraction of the (downsampled) source points of the finest level with a target point within
        the correspondence distance (and, with normals, facing the same way) after the last
        iteration, in [0, 1]: the overlap of the clouds.
    inlier_rmse : float
        RMS point-to-point distance of those correspondences, metres.
    voxel_sizes : tuple of float
        Voxel of each level, coarse to fine, metres.
    """

    transform: np.ndarray
    fitness: float
    inlier_rmse: float
    voxel_sizes: tuple

    def __post_init__(self) -> None:
        T = np.array(self.transform, dtype=np.float64)
        T.setflags(write=False)
        object.__setattr__(self, "transform", T)


def _cloud_array(value: Any, what: str) -> np.ndarray:
    try:
        p = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be an (n, 3) array of numbers") from None
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"{what} must have shape (n, 3), got {p.shape}")
    if len(p) < 10:
        raise InputError(f"{what} must hold at least 10 points to register, got {len(p)}")
    if not np.all(np.isfinite(p)):
        raise InputError(f"{what} contains NaN or inf")
    return p


def default_voxel_sizes(points: Any) -> tuple[float, ...]:
    """Coarse-to-fine voxel sizes for :func:`register`, scaled to the object.

    Parameters
    ----------
    points : (n, 3) array_like
        The target cloud, metres.

    Returns
    -------
    tuple of float
        Its largest bounding-box extent over 15, 40 and 100, metres (3 cm, 1.1 cm and 4.5 mm for
        a 45 cm chair).
    """
    p = _cloud_array(points, "points")
    extent = float(np.max(p.max(axis=0) - p.min(axis=0)))
    if extent <= 0:
        raise InputError("points must not all coincide")
    return tuple(extent / d for d in _VOXEL_DIVISORS)


def _normals_array(value: Any, n: int, what: str) -> np.ndarray:
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be an (n, 3) array of numbers") from None
    if a.shape != (n, 3):
        raise InputError(f"{what} must have one normal per point, shape ({n}, 3), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{what} contains NaN or inf")
    length = np.linalg.norm(a, axis=1)
    # A zero normal (a reconstruction's vertex whose faces cancel) stays zero: it has no direction.
    return a / np.where(length > 1e-12, length, 1.0)[:, None]


def _downsample(points: np.ndarray, normals: np.ndarray | None, voxel: float):
    """Open3D voxel downsampling (centroids; with normals, their normalised means)."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    if normals is not None:
        cloud.normals = o3d.utility.Vector3dVector(normals)
    cloud = cloud.voxel_down_sample(voxel)
    if normals is not None:
        n = np.asarray(cloud.normals)
        length = np.linalg.norm(n, axis=1, keepdims=True)
        # Normals that cancel out in a voxel (a thin wall's two sides) have no direction.
        ok = length[:, 0] > 0.5
        cloud = cloud.select_by_index(np.flatnonzero(ok).tolist())
        cloud.normals = o3d.utility.Vector3dVector(n[ok] / length[ok])
    return cloud


def register(
    source_points: Any,
    target_points: Any,
    initial: Any = None,
    *,
    source_normals: Any = None,
    target_normals: Any = None,
    voxel_sizes: Sequence[float] | None = None,
    max_iterations: int | Sequence[int] = 30,
    max_normal_angle: float = _MAX_NORMAL_ANGLE,
    robust: bool = True,
) -> Registration:
    """Align ``source_points`` to ``target_points`` by point-to-plane ICP, coarse to fine.

    At each level (voxel sizes decreasing) both clouds are voxel-downsampled and ICP runs from
    the previous level's result, pairing every source point with its nearest target point at
    most 2 voxels away and minimising the distances along the target normals (Gauss-Newton
    steps of point-to-plane ICP). Coarse levels pull in a rough initial guess; fine ones give
    the precision. Points seen in only one of two scans find no partner
    within the correspondence distance and are ignored, which is what makes partial overlap
    (two scans of an object in two poses) work.

    - Without normals, the target's are estimated at each level from its neighbours (within
      3 voxels, Open3D) and every nearest pair counts.
    - With the outward normals of both clouds (``source_normals`` and ``target_normals``, e.g.
      the vertex normals of two reconstructed meshes), pairs whose normals differ by more than
      ``max_normal_angle`` are rejected at every iteration, and the target's own normals are
      used. Two scans of an object turned over each see surfaces the other does not: the
      underside of a seat in one, its top in the other, 3 cm apart and facing opposite ways.
      Nearest neighbours pair them, and plain ICP drags the estimate by the seat's thickness
      (measured: 17 mm on an overturned armchair, 1.5 mm with the test); facing surfaces never
      pass it.

    Parameters
    ----------
    source_points, target_points : (n, 3), (m, 3) array_like
        The two clouds, metres, at least 10 points each. Not modified.
    initial : (4, 4) array_like, optional
        Initial rigid transform of the source onto the target; identity by default.
    source_normals, target_normals : (n, 3), (m, 3) array_like, optional
        Outward normals of the clouds (consistently oriented; normalised here; a zero normal
        has no direction), both or neither.
    voxel_sizes : sequence of float, optional
        Voxel of each level, metres, coarse to fine (each in (0, 1]); default
        :func:`default_voxel_sizes` of the target.
    max_iterations : int or sequence of int
        ICP iterations per level (one value for every level, or one per level), default 30.
    max_normal_angle : float
        Largest angle between the normals of a pair, radians in (0, pi] (default 30 degrees:
        several times the normals' noise and the rotation error of a first estimate), when
        normals are given.
    robust : bool
        Weight residuals with Tukey's biweight, its scale the level's voxel size (default):
        pairs whose point-to-plane distance exceeds a voxel get no weight. False: plain least
        squares.

    Returns
    -------
    Registration
        The transform, and the fitness and inlier RMSE of the finest level.

    Raises
    ------
    InputError
        Bad clouds, normals, initial transform, voxel sizes or iteration counts; a level at
        which a cloud is too sparse or no point pairs up (the initial guess is too far).

    Notes
    -----
    The loop is Open3D's point-to-plane ICP (downsampling and normals by Open3D, pairs by
    ``scipy``), but the steps are solved in numpy: Open3D sums over threads, and its results
    differ from run to run in the last bits. Here the same clouds give the same transform.

    Along a direction in which no surface seen in both clouds constrains the motion, ICP has
    nothing to go by and the estimate stays near the initial one, but artefacts of the two
    reconstructions (rounded edges, cuts at the table) can still move it: a box turned upside
    down shares only its vertical sides between the two scans, and its height drifted by up to 4 mm
    in runs measured.
    """
    import open3d as o3d

    source = _cloud_array(source_points, "source_points")
    target = _cloud_array(target_points, "target_points")
    if (source_normals is None) != (target_normals is None):
        raise InputError("give both source_normals and target_normals, or neither")
    oriented = source_normals is not None
    if oriented:
        source_n = _normals_array(source_normals, len(source), "source_normals")
        target_n = _normals_array(target_normals, len(target), "target_normals")
    T = np.eye(4) if initial is None else _rigid(initial, "initial")
    if voxel_sizes is None:
        voxels = default_voxel_sizes(target)
    else:
        if isinstance(voxel_sizes, (str, bytes)):
            raise InputError("voxel_sizes must be a sequence of metres")
        try:
            voxels = tuple(float(v) for v in voxel_sizes)
        except (TypeError, ValueError):
            raise InputError(f"voxel_sizes must be a sequence of metres, got {voxel_sizes!r}") from None
        if not voxels or not all(math.isfinite(v) and 0 < v <= 1.0 for v in voxels):
            raise InputError(f"voxel_sizes must be one or more sizes in (0, 1] metres, got {voxel_sizes!r}")
    if isinstance(max_iterations, numbers.Integral) and not isinstance(max_iterations, bool):
        iterations = [int(max_iterations)] * len(voxels)
    else:
        try:
            iterations = [i for i in max_iterations]
        except TypeError:
            raise InputError(f"max_iterations must be an integer or one per level, got {max_iterations!r}") from None
        if len(iterations) != len(voxels):
            raise InputError(f"max_iterations has {len(iterations)} counts for {len(voxels)} voxel sizes")
    for i in iterations:
        if isinstance(i, bool) or not isinstance(i, numbers.Integral) or not 1 <= i <= 10_000:
            raise InputError(f"max_iterations must be integers in [1, 10000], got {max_iterations!r}")
    iterations = [int(i) for i in iterations]
    if isinstance(max_normal_angle, bool) or not isinstance(max_normal_angle, numbers.Real) or not (
            0.0 < max_normal_angle <= math.pi):
        raise InputError(f"max_normal_angle must be in (0, pi] radians, got {max_normal_angle!r}")
    if not isinstance(robust, (bool, np.bool_)):
        raise InputError(f"robust must be True or False, got {robust!r}")

    fitness, rmse = 0.0, 0.0
    for level, (voxel, n_iter) in enumerate(zip(voxels, iterations)):
        src = _downsample(source, source_n if oriented else None, voxel)
        tgt = _downsample(target, target_n if oriented else None, voxel)
        if len(src.points) < 10 or len(tgt.points) < 10:
            raise InputError(
                f"at voxel size {voxel:.3g} m (level {level}) a cloud has fewer than 10 points: "
                "give finer voxel_sizes")
        distance = _CORRESPONDENCE_VOXELS * voxel
        if not oriented:
            tgt.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(
                radius=_NORMAL_RADIUS_VOXELS * voxel, max_nn=_NORMAL_NN))
        T, fitness, rmse = _icp(np.asarray(src.points), np.asarray(src.normals) if oriented else None,
                                np.asarray(tgt.points), np.asarray(tgt.normals), T, distance,
                                math.cos(max_normal_angle), voxel if robust else None, n_iter)
        if fitness == 0.0:
            raise InputError(
                f"ICP found no point pairs within {distance:.3g} m at level {level}: the initial guess is "
                "too far from the truth for these voxel sizes")
    # Re-orthonormalise: the composed linearised updates drift from a rotation by ~1e-12.
    u, _, vt = np.linalg.svd(T[:3, :3])
    T[:3, :3] = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    return Registration(transform=T, fitness=fitness, inlier_rmse=rmse, voxel_sizes=voxels)


def global_estimate(
    source_points: Any,
    target_points: Any,
    *,
    source_normals: Any = None,
    target_normals: Any = None,
    voxel_size: float | None = None,
    seed: int = 0,
) -> tuple[np.ndarray, float]:
    """A first estimate of the rigid motion between two clouds that needs no initial guess.

    For when nothing tells how the object moved: no tag was seen in both scans, and it did not
    come to rest in the pose it was put down in (a shell chair rolled 25 degrees further, and
    ICP from the commanded pose then converged 10 cm off). Both clouds are voxel-downsampled,
    described by Open3D's FPFH features, and RANSAC over their mutual nearest-neighbour matches
    keeps the transform that agrees with the most matches (seeded and batched in numpy: Open3D's
    own ``registration_ransac_based_on_feature_matching`` is not repeatable across runs, its
    threads race). Refine the result with :func:`register`.

    Parameters
    ----------
    source_points, target_points : (n, 3), (m, 3) array_like
        The two clouds, metres (world frames of the two scans). Not modified.
    source_normals, target_normals : array_like, optional
        Their outward normals (both or neither); estimated from neighbours when not given.
    voxel_size : float, optional
        Downsampling voxel, metres; default the target's largest extent / 40.
    seed : int
        Seed of RANSAC: the same clouds and seed give the same estimate.

    Returns
    -------
    transform : (4, 4) float64
        ``p_target = T @ [p_source, 1]``.
    fitness : float
        Fraction of the downsampled source points the estimate maps within 1.5 voxels of a
        target point, in [0, 1].

    Raises
    ------
    InputError
        Bad clouds, normals, voxel size or seed; a cloud with fewer than 10 points after
        downsampling; fewer than 3 feature matches.
    """
    import open3d as o3d

    source = _cloud_array(source_points, "source_points")
    target = _cloud_array(target_points, "target_points")
    if (source_normals is None) != (target_normals is None):
        raise InputError("give both source_normals and target_normals, or neither")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= seed < 2**31:
        raise InputError(f"seed must be an integer in [0, 2**31), got {seed!r}")
    if voxel_size is None:
        voxel = float(np.max(np.ptp(target, axis=0))) / _GLOBAL_VOXEL_DIVISOR
    else:
        voxel = float(voxel_size) if isinstance(voxel_size, numbers.Real) and not isinstance(voxel_size, bool) else -1.0
        if not (math.isfinite(voxel) and 0 < voxel <= 1.0):
            raise InputError(f"voxel_size must be in (0, 1] metres, got {voxel_size!r}")
    clouds = []
    for points, normals, what in ((source, source_normals, "source_normals"),
                                  (target, target_normals, "target_normals")):
        cloud = _downsample(points, None if normals is None else _normals_array(normals, len(points), what), voxel)
        if len(cloud.points) < 10:
            raise InputError(f"at voxel size {voxel:.3g} m a cloud has fewer than 10 points")
        if normals is None:
            cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(
                radius=_NORMAL_RADIUS_VOXELS * voxel, max_nn=_NORMAL_NN))
        feature = o3d.pipelines.registration.compute_fpfh_feature(
            cloud, o3d.geometry.KDTreeSearchParamHybrid(radius=_FEATURE_RADIUS_VOXELS * voxel, max_nn=100))
        clouds.append((cloud, feature))
    (src, f_src), (tgt, f_tgt) = clouds
    T, fitness = _ransac(np.asarray(src.points), np.asarray(f_src.data).T, np.asarray(tgt.points),
                         np.asarray(f_tgt.data).T, _RANSAC_DISTANCE_VOXELS * voxel, int(seed))
    return T, fitness


def _kabsch(P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Rigid transforms (k, 4, 4) best mapping point sets P (k, n, 3) onto Q (k, n, 3)."""
    cp, cq = P.mean(axis=1, keepdims=True), Q.mean(axis=1, keepdims=True)
    H = np.einsum("kni,knj->kij", P - cp, Q - cq)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(np.einsum("kji,klj->kil", Vt, U)))
    D = np.zeros_like(H)
    D[:, 0, 0], D[:, 1, 1], D[:, 2, 2] = 1.0, 1.0, d
    R = np.einsum("kji,kjl,kml->kim", Vt, D, U)
    T = np.zeros((len(P), 4, 4))
    T[:, :3, :3], T[:, 3, 3] = R, 1.0
    T[:, :3, 3] = cq[:, 0] - np.einsum("kij,kj->ki", R, cp[:, 0])
    return T


def _ransac(source: np.ndarray, f_source: np.ndarray, target: np.ndarray, f_target: np.ndarray,
            distance: float, seed: int) -> tuple[np.ndarray, float]:
    """RANSAC over mutual nearest-neighbour feature matches, in batches, seeded.

    Open3D's own RANSAC runs its hypotheses in parallel threads and keeps whichever thread's best
    it meets last, so the same clouds and seed can give different estimates; this one is the
    same every time. Hypotheses are 3 matches whose pairwise distances agree within 10 %; a
    hypothesis scores the matches it maps within ``distance``; the best is refitted on its
    inliers. Returns the transform and the fraction of source points it maps within
    ``distance`` of a target point."""
    from scipy.spatial import cKDTree

    forward = cKDTree(f_target).query(f_source)[1]
    backward = cKDTree(f_source).query(f_target)[1]
    mutual = np.flatnonzero(backward[forward] == np.arange(len(source)))
    if len(mutual) < 3:
        raise InputError("the clouds' features match in fewer than 3 points: nothing to estimate the motion from")
    P, Q = source[mutual], target[forward[mutual]]
    rng = np.random.default_rng(seed)
    best, best_count = np.eye(4), -1
    for _ in range(_RANSAC_ITERATIONS // _RANSAC_BATCH):
        pick = rng.integers(0, len(P), size=(_RANSAC_BATCH, 3))
        p, q = P[pick], Q[pick]
        edges_p = np.linalg.norm(p - np.roll(p, 1, axis=1), axis=2)
        edges_q = np.linalg.norm(q - np.roll(q, 1, axis=1), axis=2)
        ok = np.all((edges_p > 0.9 * edges_q) & (edges_q > 0.9 * edges_p) & (edges_p > distance), axis=1)
        if not ok.any():
            continue
        T = _kabsch(p[ok], q[ok])
        moved = np.einsum("kij,nj->kni", T[:, :3, :3], P) + T[:, None, :3, 3]
        counts = (np.linalg.norm(moved - Q[None], axis=2) < distance).sum(axis=1)
        k = int(np.argmax(counts))
        if counts[k] > best_count:
            best, best_count = T[k], int(counts[k])
    if best_count >= 3:
        inliers = np.linalg.norm(P @ best[:3, :3].T + best[:3, 3] - Q, axis=1) < distance
        best = _kabsch(P[inliers][None], Q[inliers][None])[0]
    d, _ = cKDTree(target).query(source @ best[:3, :3].T + best[:3, 3])
    return best, float(np.mean(d < distance))


def _icp(S: np.ndarray, SN: np.ndarray | None, Q: np.ndarray, QN: np.ndarray, T: np.ndarray, distance: float,
         min_cos: float, tukey: float | None, max_iterations: int) -> tuple[np.ndarray, float, float]:
    """Point-to-plane ICP of ``S`` onto ``Q`` (normals ``QN``) from ``T``: nearest neighbours
    within ``distance``, whose normals agree (cosine above ``min_cos``) when the source has
    normals ``SN``; residuals weighted by Tukey's biweight of scale ``tukey`` (None: least
    squares). Returns the transform, the fitness and the inlier RMSE.

    The Gauss-Newton step is solved here in numpy rather than by Open3D's
    ``TransformationEstimationPointToPlane``, whose threaded sums differ in the last bits from
    run to run; the physics downstream turns those bits into another complete model and other
    sittings (measured: the demo's correct sittings 4, 6 or 7 in three runs of one input)."""
    from scipy.spatial import cKDTree

    tree = cKDTree(Q)

    def pairs(T):
        P = S @ T[:3, :3].T + T[:3, 3]
        d, j = tree.query(P, distance_upper_bound=distance)
        ok = np.isfinite(d)
        j = np.where(ok, j, 0)
        if SN is not None:
            ok &= np.einsum("ij,ij->i", SN @ T[:3, :3].T, QN[j]) >= min_cos
        return P, d, j, ok

    for _ in range(max_iterations):
        P, d, j, ok = pairs(T)
        if not ok.any():
            break
        p, q, n = P[ok], Q[j[ok]], QN[j[ok]]
        r = np.einsum("ij,ij->i", p - q, n)
        w = np.ones_like(r) if tukey is None else np.square(1.0 - np.square(np.minimum(np.abs(r) / tukey, 1.0)))
        J = np.hstack([np.cross(p, n), n])
        Jw = (J * w[:, None]).T
        try:
            x = np.linalg.solve(Jw @ J, -Jw @ r)
        except np.linalg.LinAlgError:
            break
        step = _small_motion(x)
        T = step @ T
        # Converged once a step moves nothing by more than a micrometre (or a microradian).
        if np.linalg.norm(x[3:]) < 1e-6 and np.linalg.norm(x[:3]) < 1e-6:
            break
    _, d, _, ok = pairs(T)
    if not ok.any():
        return T, 0.0, 0.0
    return T, float(ok.mean()), float(np.sqrt(np.mean(d[ok] ** 2)))


def _small_motion(x: np.ndarray) -> np.ndarray:
    """The rigid transform of a Gauss-Newton step ``x = (rx, ry, rz, tx, ty, tz)``: rotations
    about the world axes (radians, applied x, then y, then z), then the translation (metres)."""
    cx, cy, cz = np.cos(x[:3])
    sx, sy, sz = np.sin(x[:3])
    T = np.eye(4)
    T[:3, :3] = (np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
                 @ np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
                 @ np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]]))
    T[:3, 3] = x[3:]
    return T


def transform_error(T_estimate: Any, T_true: Any, points: Any = None) -> tuple[float, float]:
    """How far an estimated rigid transform is from the true one.

    Parameters
    ----------
    T_estimate, T_true : (4, 4) array_like
        Rigid transforms of the same motion, ``p' = T @ [p, 1]``, metres.
    points : (n, 3) array_like, optional
        The object's points before the motion: the translation error is measured at their
        centroid. Default: at the origin of the frame.

    Returns
    -------
    translation : float
        Distance between where the two transforms put that centroid, metres. (Measured at the
        object, not at an arbitrary origin, which a rotation error would move by its distance
        from the axis.)
    rotation : float
        Angle of ``R_estimate R_true^T``, radians in [0, pi].
    """
    A = _rigid(T_estimate, "T_estimate")
    B = _rigid(T_true, "T_true")
    if points is None:
        c = np.zeros(3)
    else:
        p = np.array(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0 or not np.all(np.isfinite(p)):
            raise InputError(f"points must be a non-empty, finite (n, 3) array, got shape {p.shape}")
        c = p.mean(axis=0)
    d = (A[:3, :3] - B[:3, :3]) @ c + (A[:3, 3] - B[:3, 3])
    cos = (np.trace(A[:3, :3] @ B[:3, :3].T) - 1.0) / 2.0
    return float(np.linalg.norm(d)), float(math.acos(min(1.0, max(-1.0, cos))))
