"""Fit tagged grasp handles to an arbitrary chair mesh, scaled to child size.

The generated chairs of :mod:`chairprep.objects.generate` carry four tagged grasp bars under
their seats; the robot needs them to reorient a chair. :func:`fit_handles` gives any chair mesh
(for example the reference chairs of ``shared/data/calibration``: adult-size polygon soups of
hundreds of open parts, in an arbitrary file orientation) the same four handles, found from the
mesh's geometry alone:

1. **Upright** -- the mesh is turned by the given upright rotation and put on z = 0 (its lowest
   vertex).
2. **Seat** -- vertical rays cast down on a grid over the chair list every surface they cross.
   The seat is the large, roughly horizontal surface between 15 % and 85 % of the height: the
   height band with the most near-horizontal surface (normals within about 37 degrees of
   vertical) gives the seeds, and the seat grows from them over neighbouring columns whose
   surface continues it with a slope under 45 degrees, so that a curved shell seat is followed
   while legs, crossbars, footrests and armrests (at other heights or not continuous with it)
   are not. The seat height is the median height of the seat's top surface.
3. **Front** -- a sitter faces away from the backrest: the front is the horizontal direction
   from the centroid of the chair's surface above 60 % of the way from the seat to the top
   (the back) to the seat's centroid, snapped to the nearer side of the seat's minimum-area
   bounding rectangle when within 25 degrees, so that the handles sit at the middle of the
   seat's sides.
4. **Scale** -- uniform, by default to an overall height of :data:`CHILD_HEIGHT` = 0.55 m, the
   middle of the generated child chairs' 0.45-0.64 m (the workcell takes objects up to 0.70 m).
   The rule needs nothing but the annotated upright pose; the seat height that results is
   reported (0.30, 0.34 and 0.24 m for the three reference chairs).
5. **Frame** -- the result is in the *chair frame* of the generated chairs: metres, z up,
   upright on z = 0, front along +x, the centre of the axis-aligned footprint at x = y = 0. The
   upright rotation of the returned mesh is therefore the identity.
6. **Handles** -- under the middle of each side of the seat (ids 0 front +x, 1 left +y, 2 back
   -x, 3 right -y), a radial, horizontal bar of the generated chairs' size (7 x 2 x 2 cm) with a
   1.6 cm tag on its outer end face, that end 1 cm inside the seat's edge. The seat's edge is
   where the seat region ends along the side's mid-line. The bar's top is put at a surface
   crossing of the vertical rays over it -- the highest one that leaves room below -- so that
   it touches the seat's underside (the first surface above it, seen from below, beneath the
   seat's top). A placement is accepted only if (a) at least 95 % of the bar lies under the
   seat, (b) the bar and 2 cm of finger room on both sides across it, from 8 mm under the bar's
   top down to 2 cm below the bar, are clear of every surface (legs, crossbars, frames; the
   rays' crossings first, then the distance to the mesh on a 4 mm lattice, which also catches
   the sides of legs), (c) the tag can be seen: a ray from its centre along its normal meets
   nothing for 1 m, and rays tilted 25 degrees down and to either side meet nothing for 10 cm,
   and (d) the bar lies strictly inside the convex hull of the bare chair, so that neither the
   bounding boxes nor the stable poses change. Where the underside rises above the bar's top
   (a curved or tilted seat: by up to 4 cm, the 90th percentile over the bar), a *mount* -- a
   box of the bar's footprint from its top up to the underside -- joins it to the seat. When
   the middle of the side fails, the bar is moved inward along the mid-line (as far as the
   seat's centre) and sideways (up to 4 cm), in 5 mm steps; the accepted spot minimises
   ``inward + |sideways| + 2 * mount height + 0.5 * depth below the seat's top``.

Limits: the bars are horizontal, like the generated chairs'. A seat whose underside curves
steeply down into a closed body (the reference chair_0892, a pod lounge chair on a pedestal, with
a bolster under its cushion) has no spot for one with finger room, and :func:`fit_handles` says so
(InputError naming the handle and the reasons, with counts) rather than fit something the arm
cannot grasp.

The bars (and mounts) are added to the mesh as extra closed box parts: the chair is a polygon
soup of many parts anyway, so no boolean union is made.
"""

from __future__ import annotations

import math
import numbers
import warnings
from collections import deque
from typing import Any

import numpy as np
import trimesh

from ..errors import InputError
from .generate import _HANDLE_INSET, _HANDLE_SIDE_GAP as _SIDE_GAP, _HANDLE_SIZE, _SIDES, _TAG_SIZE, Handle
from .generate import _box, _handle_bar, _handle_pose

__all__ = ["CHILD_HEIGHT", "fit_handles"]

#: Overall height (m) that :func:`fit_handles` scales a chair to by default: the middle of the
#: generated child chairs' 0.45-0.64 m.
CHILD_HEIGHT = 0.55

_BELOW_GAP = 0.02  # clear room below the bar (the fingers' approach)
# The finger room starts this far below the bar's top: an underside that drops by a few mm beside
# the bar (a tilted or curved seat) leaves the fingers room enough.
_ROOM_TOP = 0.008
_MAX_MOUNT = 0.04  # the underside may rise this far above a bar's top (a mount fills the gap), metres
_GRID = 0.0025  # ray grid of the placement, metres (in the chair frame)
_COARSE_CELLS = 120  # ray grid of the first seat search: cells along the larger footprint side
_CLEAR = 0.0035  # a sample of the free boxes this close to a surface is blocked, metres
_CLEAR_STEP = 0.004  # spacing of those samples (any surface through a box passes within _CLEAR)
_TAG_RAY = 1.0  # the tag's normal must be free this far, metres
_TAG_CONE = math.radians(25.0)
_TAG_CONE_RAY = 0.10
_SNAP = math.radians(25.0)


# --------------------------------------------------------------------------------------------
# Ray casting
# --------------------------------------------------------------------------------------------


class _Rays:
    """Open3D ray caster of one triangle soup (faces used on both sides)."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        import open3d as o3d

        self._o3d = o3d
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(o3d.core.Tensor(np.asarray(vertices, dtype=np.float32)),
                                 o3d.core.Tensor(np.asarray(faces, dtype=np.uint32)))
        tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        length = np.linalg.norm(n, axis=1)
        self.abs_nz = np.abs(n[:, 2]) / np.where(length > 0, length, 1.0)

    def first_hit(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        rays = np.hstack([origins, directions]).astype(np.float32)
        return self.scene.cast_rays(self._o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64)

    def distance(self, points: np.ndarray) -> np.ndarray:
        q = self._o3d.core.Tensor(np.asarray(points, dtype=np.float32))
        return self.scene.compute_distance(q).numpy().astype(np.float64)

    def columns(self, xs: np.ndarray, ys: np.ndarray, z_from: float) -> "_Columns":
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        rays = np.zeros((X.size, 6), dtype=np.float32)
        rays[:, 0], rays[:, 1], rays[:, 2], rays[:, 5] = X.ravel(), Y.ravel(), z_from, -1.0
        r = self.scene.list_intersections(self._o3d.core.Tensor(rays))
        split = r["ray_splits"].numpy().astype(np.int64)
        z = z_from - r["t_hit"].numpy().astype(np.float64)
        nz = self.abs_nz[r["primitive_ids"].numpy().astype(np.int64)]
        return _Columns(xs, ys, split, z, nz)


class _Columns:
    """Every surface crossing of vertical rays on an (nx, ny) grid: heights and |normal z|."""

    def __init__(self, xs, ys, split, z, nz):
        self.xs, self.ys = xs, ys
        self.shape = (len(xs), len(ys))
        self.split, self.z, self.nz = split, z, nz

    def hits(self, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
        k = i * self.shape[1] + j
        s = slice(self.split[k], self.split[k + 1])
        return self.z[s], self.nz[s]


# --------------------------------------------------------------------------------------------
# Seat, front, scale
# --------------------------------------------------------------------------------------------


def _find_seat(cols: _Columns, height: float, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Seat cells (bool grid) and the seat top's height in them (NaN elsewhere)."""
    from scipy import ndimage

    z, nz = cols.z, cols.nz
    w = 0.02 * height
    keep = (nz > 0.8) & (z > 0.15 * height) & (z < 0.85 * height)
    if not keep.any():
        raise InputError("no seat found: the upright chair has no horizontal surface between 15 % and 85 % "
                         "of its height (is upright_rotation right?)")
    hist, edges = np.histogram(z[keep], bins=np.arange(0.15 * height, 0.85 * height + w, w))
    z_peak = edges[int(np.argmax(np.convolve(hist, [1, 2, 1], "same")))] + w / 2
    nx, ny = cols.shape
    top = np.full(cols.shape, np.nan)
    for i in range(nx):
        for j in range(ny):
            hz, hn = cols.hits(i, j)
            ok = (hn > 0.8) & (np.abs(hz - z_peak) < 1.5 * w)
            if ok.any():
                top[i, j] = hz[ok].max()  # the seat's top, not its bottom face
    seeds = np.isfinite(top)
    labels, n = ndimage.label(seeds)
    seat = labels == (int(np.argmax(np.bincount(labels.ravel())[1:])) + 1)
    top[~seat] = np.nan
    # Grow over the continuing surface: slope under 45 degrees, within 15 % of the height.
    step = cell + 0.002 * height
    queue = deque(zip(*np.nonzero(seat)))
    while queue:
        i, j = queue.popleft()
        for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if 0 <= a < nx and 0 <= b < ny and not seat[a, b]:
                hz, hn = cols.hits(a, b)
                ok = (hn > 0.7) & (np.abs(hz - top[i, j]) < step) & (np.abs(hz - z_peak) < 0.15 * height)
                if ok.any():
                    seat[a, b] = True
                    top[a, b] = hz[ok][np.argmin(np.abs(hz[ok] - top[i, j]))]
                    queue.append((a, b))
    # Close pinholes (columns between hits, seams of the soup) where a surface continues the seat.
    filled = ndimage.binary_fill_holes(ndimage.binary_closing(seat, np.ones((3, 3), dtype=bool))) & ~seat
    if filled.any():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN windows away from the seat
            near = ndimage.generic_filter(np.where(seat, top, np.nan), np.nanmean, size=3, mode="constant",
                                          cval=np.nan)
        for i, j in zip(*np.nonzero(filled)):
            hz, _ = cols.hits(i, j)
            if len(hz) and np.isfinite(near[i, j]):
                k = int(np.argmin(np.abs(hz - near[i, j])))
                if abs(hz[k] - near[i, j]) < 2 * step:
                    seat[i, j], top[i, j] = True, hz[k]
    # The top of the seat's layer: a thick seat's upper face, reached from the grown surface by
    # gaps under 4 % of the height (an armrest or a backrest is further up).
    for i, j in zip(*np.nonzero(seat)):
        hz, hn = cols.hits(i, j)
        up = np.sort(hz[hz > top[i, j]])
        z = top[i, j]
        for h in up:
            if h - z > 0.04 * height:
                break
            z = h
        if z > top[i, j]:
            cand = hz[(hz > top[i, j]) & (hz <= z + 1e-9) & (hn > 0.7)]
            if len(cand):
                top[i, j] = cand.max()
    cell_area = cell * cell
    # A seat is at least 10 cm x 10 cm at child scale: ~3 % of the squared height of a chair.
    if seat.sum() * cell_area < 0.03 * height**2:
        raise InputError(f"no seat found: the largest horizontal surface is only {seat.sum() * cell_area:.3g} "
                         f"square units for a {height:.3g} tall object")
    return seat, top


def _grid(lo, hi, cell):
    return np.arange(lo[0] + cell / 2, hi[0], cell), np.arange(lo[1] + cell / 2, hi[1], cell)


def _front_and_seat(vertices, faces):
    """In the upright frame (z up, on z = 0): the unit front (2,), the seat height, the height."""
    from scipy import ndimage

    height = float(vertices[:, 2].max())
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    cell = float(max(hi[:2] - lo[:2])) / _COARSE_CELLS
    xs, ys = _grid(lo, hi, cell)
    rays = _Rays(vertices, faces)
    seat, top = _find_seat(rays.columns(xs, ys, height + 1.0), height, cell)
    seat_height = float(np.nanmedian(top))
    core = ndimage.binary_opening(seat, np.ones((5, 5), dtype=bool))  # without leg tops and slivers
    if core.sum() < 10:
        core = seat
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    pts = np.column_stack([X[core], Y[core]])
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    samples, _ = trimesh.sample.sample_surface(mesh, 20000, seed=0)
    back = samples[samples[:, 2] > seat_height + 0.6 * (height - seat_height)]
    seat_centre = pts.mean(axis=0)
    if len(back) < 20:
        raise InputError("cannot tell the chair's front: there is no backrest above the seat")
    b = back[:, :2].mean(axis=0) - seat_centre
    size = float(np.sqrt(len(pts)) * cell)
    if np.linalg.norm(b) < 0.05 * size:
        raise InputError("cannot tell the chair's front: what stands above the seat is centred over it, "
                         "not a backrest at one side")
    front = -b / np.linalg.norm(b)
    T2, _ = trimesh.bounds.oriented_bounds_2D(pts)
    axes = np.vstack([T2[:2, :2], -T2[:2, :2]])  # rows: the rectangle's side normals
    k = int(np.argmax(axes @ front))
    if math.acos(min(1.0, float(axes[k] @ front))) < _SNAP:
        front = axes[k] / np.linalg.norm(axes[k])
    # Exact axes stay exact (a generated chair facing +x keeps its handles axis-aligned).
    front = np.where(np.abs(front) < 1e-9, 0.0, front)
    front = front / np.linalg.norm(front)
    return front, seat_height, height


# --------------------------------------------------------------------------------------------
# Placement
# --------------------------------------------------------------------------------------------


def _box_samples(lo, hi, step) -> np.ndarray:
    axes = [np.linspace(a, b, max(2, int(math.ceil((b - a) / step)) + 1)) for a, b in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _footprint(centre, along, half_len, half_wid):
    """Axis-aligned xy (lo, hi) of a rectangle centred at ``centre`` along an axis direction."""
    half = np.abs(along) * half_len + np.abs(along[::-1]) * half_wid
    return centre - half, centre + half


def _count(reasons: dict, why: str) -> None:
    reasons[why] = reasons.get(why, 0) + 1


def _padded_hits(cols: _Columns) -> np.ndarray:
    """(nx, ny, k) heights of every column's hits, NaN-padded."""
    counts = np.diff(cols.split)
    k = max(1, int(counts.max()) if len(counts) else 1)
    out = np.full((len(counts), k), np.nan)
    rows = np.repeat(np.arange(len(counts)), counts)
    out[rows, np.arange(len(cols.z)) - np.repeat(cols.split[:-1], counts)] = cols.z
    return out.reshape(cols.shape + (k,))


def _place(rays: _Rays, cols: _Columns, seat: np.ndarray, top: np.ndarray, hull_eq: np.ndarray):
    """For each tag id: the bar's pose, its mount box (lo, hi) or None, and the mount's height.

    A bar's top is put at the height of a surface crossing in one of the columns over it (where
    it touches); it must have every other crossing over it at most ``_MAX_MOUNT`` higher (the
    mount), under the seat's top, and nothing in the columns of its finger room from there down.
    Cheap column tests first, then the costly ones (distances, hull, tag rays) in order of cost:
    near the middle of the side, a low mount, high under the seat.
    """
    xs, ys = cols.xs, cols.ys
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    Z = _padded_hits(cols)
    sx, sy = X[seat], Y[seat]
    centre = np.array([(sx.min() + sx.max()) / 2, (sy.min() + sy.max()) / 2])
    L, W, Hb = _HANDLE_SIZE
    rel = np.column_stack([sx, sy]) - centre
    seat_top = float(np.nanmedian(top[seat]))

    def cells_in(lo, hi):
        i0, i1 = np.searchsorted(xs, lo[0] - 1e-9), np.searchsorted(xs, hi[0] + 1e-9)
        j0, j1 = np.searchsorted(ys, lo[1] - 1e-9), np.searchsorted(ys, hi[1] + 1e-9)
        return slice(i0, i1), slice(j0, j1)

    results = []
    for tag_id, (c, s) in enumerate(_SIDES):
        along, lateral = np.array([c, s]), np.array([-s, c])
        on_line = np.abs(rel @ lateral) < 0.01
        if not on_line.any():
            raise InputError(f"cannot fit handle {tag_id}: the seat does not reach its side's mid-line")
        edge = float((rel[on_line] @ along).max())
        candidates, reasons = [], {}
        for i in range(int((edge - _HANDLE_INSET - L) / 0.005) + 1):
            for j in range(-8, 9):
                inward, side = 0.005 * i, 0.005 * j
                mid = centre + along * (edge - _HANDLE_INSET - inward - L / 2) + lateral * side
                lo, hi = _footprint(mid, along, L / 2, W / 2)
                si, sj = cells_in(lo, hi)
                if seat[si, sj].size == 0 or seat[si, sj].mean() < 0.95:
                    _count(reasons, "the bar would stick out from under the seat")
                    continue
                col = Z[si, sj].reshape(-1, Z.shape[2])
                tops = top[si, sj].ravel()
                flo, fhi = _footprint(mid, along, L / 2, W / 2 + _SIDE_GAP)
                room = Z[cells_in(flo, fhi)].reshape(-1, Z.shape[2])
                heights = np.unique(np.round(col[np.isfinite(col)], 4))
                heights = heights[(heights < np.nanmin(tops) + 1e-6) & (heights > 0.3 * seat_top)][::-1]
                for z_top in heights:
                    above = np.where(col >= z_top - 1e-4, col, np.inf).min(axis=1)
                    # A mount fills the gap up to the underside; a few columns through seams or
                    # holes of the soup (that see the seat's top) do not make it taller.
                    mount = float(np.percentile(above, 90) - z_top) if np.isfinite(above).mean() > 0.9 else np.inf
                    if not np.isfinite(mount) or mount > _MAX_MOUNT:
                        _count(reasons, "the underside is not flat enough over the bar")
                        continue
                    if np.any(above[np.isfinite(above)] > np.where(np.isfinite(tops), tops, np.inf)[np.isfinite(above)] + 1e-6):
                        _count(reasons, "the bar would not be under the seat")
                        continue
                    if np.any((room > z_top - Hb - _BELOW_GAP - _CLEAR) & (room < z_top - _ROOM_TOP + _CLEAR)):
                        _count(reasons, "other parts (legs, frame, the seat's rim) in the bar's finger room")
                        continue
                    cost = inward + abs(side) + 2.0 * mount + 0.5 * (seat_top - z_top)
                    candidates.append((cost, mid, lo, hi, float(z_top), float(z_top + mount), inward, side))
                    break  # the highest free spot in these columns
        candidates.sort(key=lambda t: t[0])
        found = None
        for cost, mid, lo, hi, z_top, u_max, inward, side in candidates:
            # (b) the bar and its finger room clear of every surface (the sides of legs, too)
            flo, fhi = _footprint(mid, along, L / 2, W / 2 + _SIDE_GAP)
            pts = _box_samples([flo[0], flo[1], z_top - Hb - _BELOW_GAP], [fhi[0], fhi[1], z_top - _ROOM_TOP], _CLEAR_STEP)
            if (rays.distance(pts) < _CLEAR).any():
                _count(reasons, "other parts (legs, frame, the seat's rim) in the bar's finger room")
                continue
            # (d) inside the bare chair's convex hull, bar and mount
            corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (z_top - Hb, u_max)])
            if (corners @ hull_eq[:, :3].T + hull_eq[:, 3]).max() > -1e-4:
                _count(reasons, "the bar would stick out of the chair's convex hull")
                continue
            # (c) the tag can be seen
            T = _handle_pose(mid[0], mid[1], along, z_top)
            n = T[:3, 0]
            tag = T[:3, 3] + n * (L / 2 + 0.001)
            down = np.array([0.0, 0.0, -1.0])
            across = np.cross(down, n)
            dirs = [n] + [math.cos(_TAG_CONE) * n + math.sin(_TAG_CONE) * e for e in (down, across, -across)]
            t = rays.first_hit(np.repeat(tag[None], 4, axis=0), np.array(dirs))
            if not (t[0] > _TAG_RAY and (t[1:] > _TAG_CONE_RAY).all()):
                _count(reasons, "the tag would be hidden behind other parts")
                continue
            mount = ([lo[0], lo[1], z_top], [hi[0], hi[1], u_max + 0.0005]) if u_max - z_top > 0.0005 else None
            found = (T, mount, u_max - z_top, inward, side, dict(reasons))
            break
        if found is None:
            tried = "; ".join(f"{n} {why}" for why, n in sorted(reasons.items(), key=lambda kv: -kv[1]))
            raise InputError(f"cannot fit handle {tag_id} ({('front', 'left', 'back', 'right')[tag_id]}): "
                             + (f"of the spots tried, {tried}" if tried else "the seat is too small for a 7 cm bar"))
        results.append(found)
    return results


# --------------------------------------------------------------------------------------------
# Public function
# --------------------------------------------------------------------------------------------


def _as_mesh(mesh: Any) -> trimesh.Trimesh:
    """The mesh as read by :func:`chairprep.load_mesh` (new arrays, shapes and indices checked),
    finite and not degenerate, without its cleaning: handles are fitted to the faces given."""
    from ..mesh import _check_finite, _read_source

    v, f, _, _ = _read_source(mesh)
    _check_finite(v, "")
    if float(np.ptp(v[np.unique(f)], axis=0).max()) <= 0:
        raise InputError("mesh is degenerate (all vertices coincide)")
    return trimesh.Trimesh(v, f, process=False)


def fit_handles(mesh: Any, upright_rotation: Any, *, scale: float | None = None) -> tuple[trimesh.Trimesh, list[Handle]]:
    """Scale a chair to child size and fit four tagged grasp handles under its seat.

    See the module notes for the method: the seat is found by ray casting in the upright pose,
    the front is the side away from the backrest, and the bars hang from the seat's underside at
    the middle of its four sides, like those of the generated chairs.

    Parameters
    ----------
    mesh : trimesh.Trimesh, trimesh.Scene, path or (vertices, faces)
        The chair, in its file frame (any orientation); any polygon soup (open parts, many
        pieces). Not modified.
    upright_rotation : (3, 3) array_like
        Rotation from the mesh's file frame to a world in which the chair stands upright on its
        legs, seat up (e.g. ``chairprep.datasets.DatasetObject.upright_rotation``). Its yaw does
        not matter.
    scale : float, optional
        Uniform factor from file units to metres. By default the chair is scaled to
        :data:`CHILD_HEIGHT` (0.55 m) tall upright; pass ``1.0`` to keep a chair that is already
        in metres at its size.

    Returns
    -------
    mesh : trimesh.Trimesh
        The scaled chair plus its bars (and mounts, see the module notes), in the *chair frame*
        of the generated chairs: metres, z up, standing upright on z = 0, facing +x, the centre
        of its axis-aligned footprint at x = y = 0 (so its upright rotation is the identity).
        ``mesh.metadata["fit_handles"]`` holds ``scale``, ``seat_height`` (m, of the seat top in
        the chair frame), ``height`` (m), ``T_chair_from_file`` (the (4, 4) similarity:
        ``p_chair = T @ [p_file, 1]``, rotation times ``scale``), ``front_in_file`` (unit vector
        along which a sitter faces, file frame), ``bare_faces`` (the number of faces of the
        chair without its handles: they come first), and by tag id ``mount_gaps`` (m: the
        height of the mount joining the bar to the underside, 0 where that is flat), ``moved``
        (m: how far the bar was moved inward and sideways from the middle of its side) and
        ``rejected`` (why the spots tried before were refused, with counts).
    handles : list of Handle
        The four handles by ``tag_id`` (0 front, 1 left, 2 back, 3 right), poses in the
        returned mesh's frame (metres).

    Raises
    ------
    InputError (a ValueError)
        A mesh that is empty, degenerate or not finite; a rotation that is not a rotation; a
        scale that is not a positive finite number; no seat found; no backrest to tell the front
        by; or no room for one of the handles (the message names it and why).
    """
    from scipy.spatial import ConvexHull, QhullError

    from ..poses import as_rotation

    bare = _as_mesh(mesh)
    R = as_rotation(upright_rotation, "upright_rotation")
    if scale is not None:
        if isinstance(scale, bool) or not isinstance(scale, numbers.Real) or not math.isfinite(scale) or scale <= 0:
            raise InputError(f"scale must be a positive finite number or None, got {scale!r}")
        scale = float(scale)
    faces = np.asarray(bare.faces)
    v_up = np.asarray(bare.vertices) @ R.T
    v_up[:, 2] -= v_up[np.unique(faces), 2].min()
    front, seat_height, height = _front_and_seat(v_up, faces)
    if scale is None:
        scale = CHILD_HEIGHT / height
    yaw = math.atan2(front[1], front[0])
    Rz = np.array([[math.cos(yaw), math.sin(yaw), 0.0], [-math.sin(yaw), math.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    Rz[np.abs(Rz) < 1e-12] = 0.0
    M = scale * (Rz @ R)
    v = np.asarray(bare.vertices) @ M.T
    used = v[np.unique(faces)]
    lo, hi = used.min(axis=0), used.max(axis=0)
    shift = np.array([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    v += shift
    lo, hi = lo + shift, hi + shift
    try:
        hull = ConvexHull(v[np.unique(faces)])
    except QhullError as exc:
        raise InputError(f"the chair is flat: no convex hull ({exc})") from exc

    # The seat again, finely, in the chair frame (metres).
    rays = _Rays(v, faces)
    xs, ys = _grid(lo, hi, _GRID)
    cols = rays.columns(xs, ys, hi[2] + 1.0)
    seat, top = _find_seat(cols, float(hi[2]), _GRID)
    placed = _place(rays, cols, seat, top, hull.equations)

    parts = [trimesh.Trimesh(v, faces, process=False)]
    handles = []
    for tag_id, (T, mount, *_) in enumerate(placed):
        parts.append(_handle_bar(T))
        if mount is not None:
            parts.append(_box(*mount))
        handles.append(Handle(pose=T, size=_HANDLE_SIZE, tag_size=_TAG_SIZE, tag_id=tag_id))
    out = trimesh.util.concatenate(parts)
    T_cf = np.eye(4)
    T_cf[:3, :3] = M
    T_cf[:3, 3] = shift
    front_file = R.T @ np.array([front[0], front[1], 0.0])
    out.metadata["fit_handles"] = {
        "scale": scale, "seat_height": float(np.nanmedian(top)), "height": float(hi[2]),
        "T_chair_from_file": T_cf, "front_in_file": front_file, "bare_faces": int(len(faces)),
        "mount_gaps": [float(p[2]) for p in placed],
        "moved": [(round(float(p[3]), 4), round(float(p[4]), 4)) for p in placed],
        "rejected": [p[5] for p in placed],
    }
    return out, handles
