"""What the cameras have not seen: an envelope of where an object may be, from its depth images.

A reconstruction from one scan has no surface where the table and the object itself hid it (the
face it lies on, the space under an overhang), so an arm planning around that surface alone can
run into the part it never saw. Every depth pixel, though, says that the space along its ray in
front of the surface it measured is empty. :func:`unseen_space` carves a voxel grid over a box
with the rays of every image (space carving): what no ray passed through is *unseen*, and the
object lies somewhere inside it (its surface voxels are never carved, they are where the rays
stop). :meth:`UnseenSpace.mesh` is that set's closed boundary, a conservative model of the object
for collision checks.

World frame, metres, z up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import trimesh
from scipy import ndimage

from ..errors import InputError
from .camera import DepthFrame, _frame_list, _number

__all__ = ["UnseenSpace", "unseen_space"]

_MAX_VOXELS = 4_000_000
_CHUNK = 262_144  # voxel centres projected at once
_MAX_RADIUS_PX = 24  # a voxel's projected radius, pixels, at most (a box whose corner nears a camera)


@dataclass(frozen=True)
class UnseenSpace:
    """Voxels no depth ray passed through.

    Attributes
    ----------
    origin : (3,) float64
        World position of the corner of voxel (0, 0, 0), metres.
    voxel : float
        Edge length of the voxels, metres.
    unseen : (nx, ny, nz) bool
        True where no ray passed through the voxel (it may hold the object). Read-only.
    """

    origin: np.ndarray
    voxel: float
    unseen: np.ndarray

    @property
    def fraction(self) -> float:
        """Share of the box's voxels that are unseen, in [0, 1]."""
        return float(self.unseen.mean())

    def centres(self) -> np.ndarray:
        """(n, 3) world centres of the unseen voxels, metres."""
        return self.origin + (np.argwhere(self.unseen) + 0.5) * self.voxel

    def contains(self, points: Any) -> np.ndarray:
        """(n,) bool: which world points lie in an unseen voxel (outside the box: False)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        idx = np.floor((p - self.origin) / self.voxel).astype(np.int64)
        inside = np.all((idx >= 0) & (idx < self.unseen.shape), axis=1)
        out = np.zeros(len(p), dtype=bool)
        out[inside] = self.unseen[tuple(idx[inside].T)]
        return out

    def carved(self, boxes: Sequence[tuple[Any, Any, Any]]) -> UnseenSpace:
        """A copy in which the voxels whose centres lie in any of ``boxes`` count as seen:
        space known to be free without a ray, such as the room for the fingers that a handle
        of known shape leaves around itself. ``boxes``: ``(T_world_box, lo, hi)``, a box
        ``[lo, hi]`` in the frame ``T_world_box`` (4, 4), metres."""
        unseen = self.unseen.copy()
        idx = np.argwhere(unseen)
        centres = self.origin + (idx + 0.5) * self.voxel
        for T, lo, hi in boxes:
            T = np.asarray(T, dtype=np.float64)
            lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
            if T.shape != (4, 4) or lo.shape != (3,) or hi.shape != (3,):
                raise InputError("each box must be (T_world_box (4, 4), lo (3,), hi (3,))")
            local = (centres - T[:3, 3]) @ T[:3, :3]
            inside = np.all((local >= lo) & (local <= hi), axis=1)
            unseen[tuple(idx[inside].T)] = False
        unseen.setflags(write=False)
        return UnseenSpace(origin=self.origin, voxel=self.voxel, unseen=unseen)

    def mesh(self) -> trimesh.Trimesh:
        """The watertight boundary of the unseen voxels, world frame: one square (two triangles)
        per voxel face between an unseen voxel and a seen one or the outside of the box, normals
        outward. Where two unseen voxels meet only along an edge or at a corner, the seen ones
        between them count as unseen too (a conservative fill), so that the surface is a closed
        manifold and inside tests by ray parity hold. Empty when nothing is unseen."""
        occ = _well_composed(np.pad(self.unseen, 1))
        corners, quads = [], []
        # For each axis, the faces between cells i and i + 1 that differ; the quad's corners are
        # the four grid points of the face, ordered so that the normal points out of the unseen
        # cell.
        for axis in range(3):
            a, b = (axis + 1) % 3, (axis + 2) % 3
            lo = np.take(occ, range(occ.shape[axis] - 1), axis=axis)
            hi = np.take(occ, range(1, occ.shape[axis]), axis=axis)
            for sign, faces in ((1, lo & ~hi), (-1, hi & ~lo)):
                cells = np.argwhere(faces)  # index of the lower cell in padded coordinates
                if not len(cells):
                    continue
                base = cells.copy()
                base[:, axis] += 1          # the face's plane, in grid-point coordinates
                ea, eb = np.zeros(3, dtype=np.int64), np.zeros(3, dtype=np.int64)
                ea[a], eb[b] = 1, 1
                ring = [base, base + ea, base + ea + eb, base + eb]
                if sign < 0:
                    ring = ring[::-1]
                quads.append(np.stack(ring, axis=1))
        if not quads:
            return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), process=False)
        q = np.concatenate(quads)                                            # (m, 4, 3) grid points
        points, inverse = np.unique(q.reshape(-1, 3), axis=0, return_inverse=True)
        inverse = inverse.reshape(-1, 4)
        faces = np.concatenate([inverse[:, [0, 1, 2]], inverse[:, [0, 2, 3]]])
        vertices = self.origin + (points - 1) * self.voxel                   # undo the padding
        return trimesh.Trimesh(vertices, faces, process=False)


def _well_composed(occ: np.ndarray) -> np.ndarray:
    """``occ`` with the seen cells of every critical configuration filled: in a 2 x 2 square of
    cells, two diagonal cells of one kind and two of the other; in a 2 x 2 x 2 cube, two cells
    at opposite corners of one kind and six of the other. A set without them has a manifold
    boundary. Filling only adds cells, so the loop ends."""
    occ = occ.copy()
    corners = list(np.ndindex(2, 2, 2))

    def view(a: np.ndarray, c: tuple) -> np.ndarray:
        """The cell at corner offset ``c`` of every 2 x 2 x 2 cube of the grid."""
        return a[tuple(slice(k, n - 1 + k) for k, n in zip(c, a.shape))]

    for _ in range(64):
        cell = {c: view(occ, c) for c in corners}
        bad = {c: np.zeros_like(cell[c]) for c in corners}   # where the cube's corner c is filled
        for axis in range(3):
            u, v = [k for k in range(3) if k != axis]
            for side in (0, 1):
                face = [c for c in corners if c[axis] == side]
                d1 = [cell[c] for c in face if c[u] == c[v]]
                d2 = [cell[c] for c in face if c[u] != c[v]]
                crit = (d1[0] & d1[1] & ~d2[0] & ~d2[1]) | (d2[0] & d2[1] & ~d1[0] & ~d1[1])
                for c in face:
                    bad[c] |= crit
        count = sum(cell[c].astype(np.int8) for c in corners)
        for c in corners[:4]:   # the four corner-to-corner diagonals of the cube
            o = tuple(1 - k for k in c)
            crit = (cell[c] & cell[o] & (count == 2)) | (~cell[c] & ~cell[o] & (count == 6))
            for x in corners:
                bad[x] |= crit
        fill = np.zeros_like(occ)
        for c in corners:
            f = view(fill, c)
            f |= bad[c] & ~cell[c]
        if not fill.any():
            return occ
        occ |= fill
    return occ


def unseen_space(frames: Sequence[DepthFrame], lo: Any, hi: Any, voxel: float = 0.01, *,
                 margin: float | None = None) -> UnseenSpace:
    """Carve the box ``[lo, hi]`` with the rays of ``frames``.

    A voxel is *seen* (empty) when, in some image, its centre projects onto a pixel with a
    depth and lies in front of that depth by more than ``margin``: the ray to the measured
    surface passed through it. Pixels without a depth (too far, grazing, at an edge) carve
    nothing; voxels outside every image stay unseen. So the unseen voxels hold every surface
    the cameras saw, and everything they did not.

    Parameters
    ----------
    frames : sequence of DepthFrame
        The depth images, world frame (as scanned: the object where it was then).
    lo, hi : (3,) array_like
        Corners of the box, world, metres, ``lo < hi``.
    voxel : float
        Voxel edge, metres (default 1 cm).
    margin : float or None
        How far in front of the measured depth a voxel centre must be to count as seen,
        metres. Default: half the voxel's diagonal plus three standard deviations of the
        default :class:`~chairprep.perception.camera.DepthNoise` at that depth (1 mm +
        2.5 mm/m² · depth²), so that neither the voxel's own extent nor the noise carves
        into the surface.

    Raises
    ------
    InputError
        No frames, a degenerate box, or more than 4 million voxels.
    """
    frames = _frame_list(frames)
    if not frames:
        raise InputError("unseen_space needs at least one depth frame")
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    if lo.shape != (3,) or hi.shape != (3,) or not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        raise InputError("lo and hi must be finite (3,) points")
    if np.any(hi <= lo):
        raise InputError(f"the box must have lo < hi, got lo {lo.tolist()}, hi {hi.tolist()}")
    voxel = _number(voxel, "voxel", lo=0.0, lo_open=True)
    if margin is not None:
        margin = _number(margin, "margin", lo=0.0)
    shape = tuple(int(n) for n in np.maximum(1, np.ceil((hi - lo) / voxel)))
    if math.prod(shape) > _MAX_VOXELS:
        raise InputError(f"a {shape} grid of {voxel} m voxels is too big (at most {_MAX_VOXELS} voxels): "
                         "use larger voxels or a smaller box")
    seen = np.zeros(math.prod(shape), dtype=bool)
    half_diagonal = 0.5 * math.sqrt(3.0) * voxel
    corners = lo + np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)]) * (hi - lo)
    # A voxel is seen only if the rays of every pixel its projection may cover passed through
    # it: the nearest depth within its projected radius (0 where a pixel has none), else a
    # voxel across a silhouette is carved by the background behind the edge.
    nearest = []
    for frame in frames:
        T = frame.T_camera_world
        z_min = max(0.05, float((corners @ T[:3, :3].T + T[:3, 3])[:, 2].min()))
        r = min(_MAX_RADIUS_PX, math.ceil(half_diagonal * max(frame.intrinsics.fx, frame.intrinsics.fy) / z_min))
        nearest.append(ndimage.minimum_filter(frame.depth, size=2 * r + 1, mode="constant", cval=0.0))
    for start in range(0, len(seen), _CHUNK):
        idx = np.arange(start, min(start + _CHUNK, len(seen)))
        centres = lo + (np.stack(np.unravel_index(idx, shape), axis=1) + 0.5) * voxel
        s = np.zeros(len(idx), dtype=bool)
        for frame, depth in zip(frames, nearest):
            T = frame.T_camera_world
            pc = centres @ T[:3, :3].T + T[:3, 3]
            k = frame.intrinsics
            z = pc[:, 2]
            front = z > 1e-6
            u = np.full(len(z), -1, dtype=np.int64)
            v = np.full(len(z), -1, dtype=np.int64)
            u[front] = np.rint(k.fx * pc[front, 0] / z[front] + k.cx).astype(np.int64)
            v[front] = np.rint(k.fy * pc[front, 1] / z[front] + k.cy).astype(np.int64)
            ok = front & (u >= 0) & (u < k.width) & (v >= 0) & (v < k.height) & ~s
            d = np.zeros(len(z))
            d[ok] = depth[v[ok], u[ok]]
            ok &= d > 0
            m = half_diagonal + 3.0 * (0.001 + 0.0025 * d**2) if margin is None else margin
            s |= ok & (z < d - m)
        seen[idx] = s
    unseen = ~seen.reshape(shape)
    unseen.setflags(write=False)
    return UnseenSpace(origin=lo.copy(), voxel=voxel, unseen=unseen)
