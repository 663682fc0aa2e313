"""Seeded generator of child-size chairs and look-alike non-chairs, with ground truth.

Every object is a closed triangle mesh in metres, world z up, standing upright on z = 0, with the
centre of its footprint (the axis-aligned xy bounding box) at x = y = 0. It is a concatenation
of closed, outward-oriented parts -- boxes, cylinders and surfaces of revolution -- that touch
face to face (or along an edge), so the whole is closed and its exact mass properties are the sum
of its parts'. Chairs face +x: a sitter looks along +x, the backrest is at -x.

Like the chairs of the paper this project reproduces (Meng et al., "Prepare the Chair for the
Bear!"), every chair has four grasp handles under its seat (:class:`Handle`): small bars that
hang from the seat's underside at the middle of its four sides, pointing radially outward, each
with a fiducial tag on its outer end face, by which perception finds and tracks it whichever way
the chair lies, and a parallel-jaw gripper picks the chair up to reorient it. Radial bars at mid-side leave room for the hand
between the legs and let it grasp across the bar from outside and below the seat, with the chair
upright as well as upside down.
They stay strictly inside the convex hull of the chair without them, so they change neither its
bounding boxes nor the faces it can rest on. The block chair, a solid cube under its seat, gets
four pockets cut into its bottom for them, open through its sides so that the tags look out
(see :func:`generate`). ``generate(..., handles=False)``
gives the bare chair.

All dimensions are drawn from ``numpy.random.default_rng([seed, crc32(kind)])`` within realistic
child-size ranges, so the same kind and seed give the same vertices, while different kinds with
the same seed get independent dimensions (not, say, the same seat height for every chair).
Handles have fixed sizes and are placed from those dimensions without drawing from the
generator, so they never change the dimensions of the chair they are added to.
"""

from __future__ import annotations

import numbers
import zlib
from dataclasses import dataclass

import numpy as np
import trimesh

from ..errors import InputError

__all__ = ["KINDS", "GeneratedObject", "Handle", "generate", "generate_set"]

# Polygon resolution of round parts: enough to look round, few enough faces to simulate fast.
_CYLINDER_SECTIONS = 20
_REVOLVE_SECTIONS = 40

# Grasp handles, metres. A 7 cm bar leaves room along it for a gripper's 2 cm wide fingers
# wherever the tag's detection puts them; 2 cm across is well within a Franka hand's stroke.
_HANDLE_SIZE = (0.07, 0.02, 0.02)  # along the bar, across it (the grasp width), its height
_TAG_SIZE = 0.016  # a 2 mm margin, so the tag's black border does not run off the bar's edges
# From a bar's outer end to the seat's edge (or a runner's inner face): the bar stays strictly
# inside the hull of the bare chair, and the hand reaching it from outside clears the edge.
_HANDLE_INSET = 0.01
_HANDLE_SIDE_GAP = 0.02  # beside a bar, on both sides across it: room for a finger
# Pockets of the block chair: the bar and its finger room, open below and, through the
# _POCKET_WALL (m) between the bar's end and the block's side, outward.
_POCKET_BELOW = 0.03
_POCKET_WALL = 0.02


def _read_only(value, shape, name) -> np.ndarray:
    array = np.array(value, dtype=np.float64)  # a copy: the caller's array stays writable
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise InputError(f"{name} must be a finite array of shape {shape}, got {np.shape(value)}")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Handle:
    """A grasp handle under a chair's seat: a box-shaped bar with a square fiducial tag.

    Frame of a handle: the origin is at the centre of the bar; z is the outward normal of the
    bar's bottom face, so it points down, away from the seat's underside (mesh -z when the chair
    is upright); x runs along the bar, which is radial: horizontal, pointing outward from the
    seat's centre, the bar's outer end a centimetre or two inside the seat's edge; y = z × x is
    the direction across the bar (tangential), in which a parallel-jaw gripper closes its
    fingers, approaching along -z or tilted outward about y. The tag is on the bar's outer end
    face, its normal along +x: visible from around the chair when it stands upright (a tag under
    the seat would face the table) as well as when it lies on its side or upside down. Metres.

    Attributes
    ----------
    pose : (4, 4) float64
        Homogeneous transform from the handle frame to the object's mesh frame. Read-only.
    size : (3,) float64
        Extents of the bar along its own x, y and z, metres. Read-only.
    tag_size : float
        Edge length of the square tag centred on the bar's outer end face (the face at
        x = +size[0] / 2 of the handle frame), metres; its edges are parallel to y and z.
    tag_id : int
        0..3, unique per chair, by the side of the seat whose middle the bar hangs under and
        along which its x axis points: 0 front (+x), 1 left (+y), 2 back (-x), 3 right (-y),
        counter-clockwise seen from above starting at the front.
    """

    pose: np.ndarray
    size: np.ndarray
    tag_size: float
    tag_id: int

    def __post_init__(self):
        object.__setattr__(self, "pose", _read_only(self.pose, (4, 4), "Handle.pose"))
        object.__setattr__(self, "size", _read_only(self.size, (3,), "Handle.size"))
        object.__setattr__(self, "tag_size", float(self.tag_size))
        object.__setattr__(self, "tag_id", int(self.tag_id))

    @property
    def tag_center(self) -> np.ndarray:
        """(3,) centre of the tag (the bar's outer end face) in the mesh frame, metres."""
        return self.pose[:3, :3] @ [self.size[0] / 2, 0.0, 0.0] + self.pose[:3, 3]

    @property
    def corners(self) -> np.ndarray:
        """(8, 3) corners of the bar in the mesh frame, metres."""
        signs = np.array([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)
        return (signs * self.size / 2) @ self.pose[:3, :3].T + self.pose[:3, 3]


@dataclass(frozen=True, eq=False)
class GeneratedObject:
    """One generated object and its ground truth.

    Attributes
    ----------
    name : str
        ``f"{kind}_s{seed}"``, e.g. ``"four_leg_chair_s3"``.
    kind, label : str
        The kind (a key of :data:`KINDS`) and its label, ``"chair"`` or ``"non_chair"``.
    mesh : trimesh.Trimesh
        Closed mesh in metres, z up, upright on z = 0, footprint centred at x = y = 0; a chair's
        includes the bars of its ``handles``.
    upright_rotation : (3, 3) float64
        Rotation from the mesh frame to the upright pose: the identity, as meshes are generated
        upright. Read-only.
    front : (3,) float64 or None
        Unit vector in the mesh frame along which a sitter faces (away from the back): +x for
        chairs, None for non-chairs. Read-only.
    seat_height : float or None
        Height of the top of the seat in metres, for chairs, stools and benches; else None.
    params : dict
        The sampled dimensions in metres (angles in degrees, counts as ints).
    handles : tuple of Handle
        The four grasp handles under a chair's seat, by ``tag_id``, when their geometry is part
        of ``mesh``; empty for non-chairs and for chairs generated with ``handles=False``.
    """

    name: str
    kind: str
    label: str
    mesh: trimesh.Trimesh
    upright_rotation: np.ndarray
    front: np.ndarray | None
    seat_height: float | None
    params: dict
    handles: tuple[Handle, ...] = ()


# --------------------------------------------------------------------------------------------
# Primitives: each returns one closed, outward-oriented solid
# --------------------------------------------------------------------------------------------


def _box(lo, hi) -> trimesh.Trimesh:
    """Axis-aligned box between corners ``lo`` and ``hi``."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    return trimesh.creation.box(extents=hi - lo,
                                transform=trimesh.transformations.translation_matrix((lo + hi) / 2))


def _cylinder(radius: float, z0: float, z1: float, x: float = 0.0, y: float = 0.0) -> trimesh.Trimesh:
    """Vertical cylinder from z0 to z1 with its axis at (x, y)."""
    return trimesh.creation.cylinder(
        radius=radius, height=z1 - z0, sections=_CYLINDER_SECTIONS,
        transform=trimesh.transformations.translation_matrix([x, y, (z0 + z1) / 2]))


def _shell(outer, inner) -> trimesh.Trimesh:
    """Open-top vessel of revolution about z, with a bottom.

    ``outer`` and ``inner`` are (r, z) polylines from the bottom centre to the rim; the profile
    outer -> rim -> reversed inner is a closed polygon counter-clockwise in the (r, z) plane, and
    its ends on the axis close the revolved surface, so the result is one watertight solid.
    """
    profile = np.vstack([outer, np.asarray(inner)[::-1]])
    mesh = trimesh.creation.revolve(profile, sections=_REVOLVE_SECTIONS)
    mesh.merge_vertices()  # the profile ends on the axis: one vertex per end, not a ring
    return mesh


def _slab_tilted(lo, hi, angle_deg: float) -> trimesh.Trimesh:
    """Box ``lo``-``hi`` leaned back (top towards -x) by ``angle_deg`` about its bottom rear edge.

    Leaning about the rear edge lifts the front of the bottom face off the seat, so the backrest
    touches the seat along that edge without overlapping it.
    """
    mesh = _box(lo, hi)
    pivot = [lo[0], 0.0, lo[2]]
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.radians(-angle_deg), [0, 1, 0], pivot))
    return mesh


# --------------------------------------------------------------------------------------------
# Shared assemblies
# --------------------------------------------------------------------------------------------


def _box_legs(dx: float, dy: float, leg: float, height: float) -> list[trimesh.Trimesh]:
    """Four square legs of side ``leg`` in the corners of a dx-by-dy rectangle, floor to ``height``."""
    # Flush with the corners, so the legs are exactly under the top's edges and never stick out.
    corners = [(x, y) for x in (-dx / 2, dx / 2 - leg) for y in (-dy / 2, dy / 2 - leg)]
    return [_box([x, y, 0.0], [x + leg, y + leg, height]) for x, y in corners]


def _slab_on_legs(dx: float, dy: float, leg: float, height: float, thickness: float) -> list[trimesh.Trimesh]:
    """A dx-by-dy slab whose top is at ``height``, on four square legs under its corners."""
    return _box_legs(dx, dy, leg, height - thickness) + [
        _box([-dx / 2, -dy / 2, height - thickness], [dx / 2, dy / 2, height])]


def _round_legs(radius: float, leg_radius: float, n: int, height: float, phase: float) -> list[trimesh.Trimesh]:
    """``n`` round legs on a circle of ``radius``, floor to ``height``."""
    angles = phase + 2 * np.pi * np.arange(n) / n
    return [_cylinder(leg_radius, 0.0, height, radius * np.cos(a), radius * np.sin(a)) for a in angles]


def _backrest(rng, x_rear: float, width: float, seat_height: float, max_slant: float):
    """A backrest slab standing on the seat at ``x_rear``; returns (mesh, params).

    ``back_height`` is the height of its top above the seat, so the slab is lengthened to make up
    for the lean.
    """
    back_height = rng.uniform(0.22, 0.35)
    thickness = rng.uniform(0.015, 0.03)
    slant = rng.uniform(0.0, max_slant)
    a = np.radians(slant)
    length = (back_height - thickness * np.sin(a)) / np.cos(a)
    mesh = _slab_tilted([x_rear, -width / 2, seat_height],
                        [x_rear + thickness, width / 2, seat_height + length], slant)
    return mesh, {"back_height": back_height, "back_thickness": thickness, "back_slant_deg": slant}


def _handle_pose(x: float, y: float, along, z_top: float) -> np.ndarray:
    """Pose of a handle whose bar hangs from an underside at height ``z_top``, centred under
    (x, y), running along the horizontal unit axis ``along`` (a mesh axis, so the bar is an
    axis-aligned box)."""
    ax = np.array([along[0], along[1], 0.0])
    az = np.array([0.0, 0.0, -1.0])
    T = np.eye(4)
    T[:3, :3] = np.column_stack([ax, np.cross(az, ax), az])
    T[:3, 3] = [x, y, z_top - _HANDLE_SIZE[2] / 2]
    return T


# Outward directions of the sides of a seat by tag_id: front, left, back, right. Exact axes
# (cos 90° is not 0 in floating point), so the bars stay axis-aligned boxes.
_SIDES = ((1, 0), (0, 1), (-1, 0), (0, -1))


def _side_handles(x_half: float, y_half: float, z_top: float) -> list[np.ndarray]:
    """Radial handles under the middle of the four sides of a seat centred at x = y = 0.

    The bars hang from an underside at height ``z_top``, on the seat's mid-lines, each pointing
    outward (front +x, left +y, back -x, right -y, by tag_id), with their outer ends at
    ``x_half`` (front and back) and ``y_half`` (left and right) from the centre.
    """
    reach = (x_half, y_half, x_half, y_half)
    return [_handle_pose((r - _HANDLE_SIZE[0] / 2) * c, (r - _HANDLE_SIZE[0] / 2) * s, (c, s), z_top)
            for (c, s), r in zip(_SIDES, reach)]


def _handle_footprint(T: np.ndarray, end_gap: float = 0.0, side_gap: float = 0.0):
    """Axis-aligned xy (lo, hi) of a handle's bar, grown by the gaps along and across it."""
    half = np.abs(T[:2, :2]) @ (np.array(_HANDLE_SIZE[:2]) / 2 + [end_gap, side_gap])
    return T[:2, 3] - half, T[:2, 3] + half


def _handle_bar(T: np.ndarray) -> trimesh.Trimesh:
    """The bar of a handle at pose ``T`` (from :func:`_handle_pose`)."""
    lo, hi = _handle_footprint(T)
    z = T[2, 3]
    return _box([lo[0], lo[1], z - _HANDLE_SIZE[2] / 2], [hi[0], hi[1], z + _HANDLE_SIZE[2] / 2])


def _block_with_pockets(lo, hi, pockets, depth: float) -> list[trimesh.Trimesh]:
    """Box ``lo``-``hi`` with rectangular pockets, xy (lo, hi) pairs, cut ``depth`` into its bottom.

    A box above the pockets' ceiling stands on a layer of boxes around them, all touching face
    to face; the pockets must lie inside the box and not overlap one another.
    """
    z0, ceiling = lo[2], lo[2] + depth
    parts = [_box([lo[0], lo[1], ceiling], hi)]
    xs = np.unique([lo[0], hi[0]] + [p[k][0] for p in pockets for k in (0, 1)])
    for x0, x1 in zip(xs[:-1], xs[1:]):
        # Across each strip between x edges, the layer is solid except under the pockets it crosses.
        holes = sorted((p[0][1], p[1][1]) for p in pockets if p[0][0] <= x0 and x1 <= p[1][0])
        edges = [lo[1]] + [y for hole in holes for y in hole] + [hi[1]]
        for y0, y1 in zip(edges[0::2], edges[1::2]):
            if y1 > y0:
                parts.append(_box([x0, y0, z0], [x1, y1, ceiling]))
    return parts


def _seat_dims(rng) -> dict:
    return {"seat_width": rng.uniform(0.26, 0.36), "seat_depth": rng.uniform(0.26, 0.36),
            "seat_height": rng.uniform(0.22, 0.32), "seat_thickness": rng.uniform(0.02, 0.04)}


# --------------------------------------------------------------------------------------------
# Chairs (front +x, back at -x)
# --------------------------------------------------------------------------------------------


# Each chair builder returns (parts, params, handle poses in the builder's frame); ``handles``
# says whether the handles will be added, so that a body can make room for them.


def _legged_handles(p: dict, handles: bool) -> list[np.ndarray]:
    """Handles under a rectangular seat on corner legs: radial, at the middle of each side,
    midway between two legs, their outer ends just inside the seat's edge."""
    if not handles:
        return []
    return _side_handles(p["seat_depth"] / 2 - _HANDLE_INSET, p["seat_width"] / 2 - _HANDLE_INSET,
                         p["seat_height"] - p["seat_thickness"])


def _four_leg_chair(rng, handles):
    p = _seat_dims(rng)
    p["leg"] = rng.uniform(0.025, 0.04)
    w, d, h, t = p["seat_width"], p["seat_depth"], p["seat_height"], p["seat_thickness"]
    back, bp = _backrest(rng, -d / 2, w, h, 15.0)
    p.update(bp)
    parts = _slab_on_legs(d, w, p["leg"], h, t) + [back]
    return parts, p, _legged_handles(p, handles)


def _block_chair(rng, handles):
    p = _seat_dims(rng)
    w, d, h = p["seat_width"], p["seat_depth"], p["seat_height"]
    del p["seat_thickness"]  # the seat is the top of a solid block
    p["back_height"] = rng.uniform(0.22, 0.35)
    p["back_thickness"] = rng.uniform(0.03, 0.06)
    # Like a kiddie cube chair, the back runs down to the floor behind the block.
    back = _box([-d / 2 - p["back_thickness"], -w / 2, 0.0], [-d / 2, w / 2, h + p["back_height"]])
    if not handles:
        return [_box([-d / 2, -w / 2, 0.0], [d / 2, w / 2, h]), back], p, []
    # Nothing under a solid block can be grasped, so the handles hang in pockets in its bottom,
    # with room for fingers beside (across) and below the bar. Fingers close across the bar, so
    # a pocket ends inward where its bar does; outward it opens through the block's side, so
    # that the tag on the bar's end looks out (closed there, the tags were hidden in every pose
    # and the robot never saw a handle). Notches at the middle of the bottom edges change
    # neither the block's hull nor the faces it rests on.
    depth = _POCKET_BELOW + _HANDLE_SIZE[2]
    poses = _side_handles(d / 2 - _POCKET_WALL, w / 2 - _POCKET_WALL, depth)
    pockets = []
    for T in poses:
        outward = T.copy()
        outward[:3, 3] += T[:3, 0] * _POCKET_WALL / 2  # grown by the wall at the outer end only
        pockets.append(_handle_footprint(outward, _POCKET_WALL / 2, _HANDLE_SIDE_GAP))
    return _block_with_pockets([-d / 2, -w / 2, 0.0], [d / 2, w / 2, h], pockets, depth) + [back], p, poses


def _sled_chair(rng, handles):
    p = _seat_dims(rng)
    w, d, h, t = p["seat_width"], p["seat_depth"], p["seat_height"], p["seat_thickness"]
    p["rail_width"] = rng.uniform(0.02, 0.035)
    p["rail_height"] = rng.uniform(0.015, 0.03)
    p["rail_overhang"] = rng.uniform(0.0, 0.04)
    p["upright"] = rng.uniform(0.02, 0.03)
    rw, rh, u = p["rail_width"], p["rail_height"], p["upright"]
    back, bp = _backrest(rng, -d / 2, w, h, 10.0)
    p.update(bp)
    half = d / 2 + p["rail_overhang"]
    parts = [_box([-d / 2, -w / 2, h - t], [d / 2, w / 2, h]), back]
    for sy in (-1, 1):
        y0, y1 = sorted((sy * w / 2, sy * (w / 2 - rw)))
        parts.append(_box([-half, y0, 0.0], [half, y1, rh]))
        # Uprights stand inside the rail's width, from its top to the seat's underside.
        for x0 in (-d / 2, d / 2 - u):
            parts.append(_box([x0, y0, rh], [x0 + u, y1, h - t]))
    poses = []
    if handles:
        # Midway between the uprights; the side bars end inboard of the runners (and of the
        # uprights on them), the front and back bars just inside the seat's edge.
        poses = _side_handles(d / 2 - _HANDLE_INSET, w / 2 - rw - _HANDLE_INSET, h - t)
    return parts, p, poses


def _armchair(rng, handles):
    p = _seat_dims(rng)
    p["arm_width"] = rng.uniform(0.03, 0.05)
    # Between the armrests, room for a child's hips (0.2-0.25 m at ages 3-6) with some to
    # spare: the seat is that much wider than the others' (their 0.26 m seats left 0.16 m).
    p["seat_width"] = rng.uniform(0.26, 0.32) + 2 * p["arm_width"]
    w, d, h, t = p["seat_width"], p["seat_depth"], p["seat_height"], p["seat_thickness"]
    p["leg"] = rng.uniform(0.025, 0.04)
    # An upright back, so the armrests end flush against its front face.
    back, bp = _backrest(rng, -d / 2, w, h, 0.0)
    p.update(bp)
    p["arm_height"] = rng.uniform(0.12, 0.18)  # top of the armrest above the seat
    p["arm_thickness"] = rng.uniform(0.015, 0.025)
    aw, at, top = p["arm_width"], p["arm_thickness"], h + p["arm_height"]
    x_back = -d / 2 + p["back_thickness"]
    parts = _slab_on_legs(d, w, p["leg"], h, t) + [back]
    for sy in (-1, 1):
        y0, y1 = sorted((sy * w / 2, sy * (w / 2 - aw)))
        parts.append(_box([x_back, y0, top - at], [d / 2, y1, top]))
        parts.append(_box([d / 2 - aw, y0, h], [d / 2, y1, top - at]))  # front post
    # The armrests and their posts stand on the seat: under it there are only the legs.
    return parts, p, _legged_handles(p, handles)


def _round_seat_chair(rng, handles):
    p = _seat_dims(rng)
    del p["seat_width"], p["seat_depth"]
    p["seat_diameter"] = rng.uniform(0.26, 0.36)
    p["leg_radius"] = rng.uniform(0.012, 0.02)
    r, h, t = p["seat_diameter"] / 2, p["seat_height"], p["seat_thickness"]
    # The back stands on the disk: its rear corners sit inside the polygon's inscribed circle.
    width = rng.uniform(0.55, 0.8) * 2 * r
    inscribed = r * np.cos(np.pi / _CYLINDER_SECTIONS)
    x_rear = -np.sqrt(inscribed**2 - (width / 2) ** 2)
    back, bp = _backrest(rng, x_rear, width, h, 10.0)
    p.update(bp, back_width=width)
    parts = _round_legs(0.75 * r, p["leg_radius"], 4, h - t, np.pi / 4)
    parts += [_cylinder(r, h - t, h), back]
    # Radial at 0°, 90°, 180° and 270°, midway between the legs (at 45° + k 90°), the outer ends
    # just inside the seat polygon's inscribed circle, so inside its edge whatever its phase.
    if not handles:
        return parts, p, []
    reach = inscribed - _HANDLE_INSET
    return parts, p, _side_handles(reach, reach, h - t)


# --------------------------------------------------------------------------------------------
# Non-chairs
# --------------------------------------------------------------------------------------------


def _stool(rng):
    p = {"seat_diameter": rng.uniform(0.24, 0.34), "seat_height": rng.uniform(0.22, 0.35),
         "seat_thickness": rng.uniform(0.02, 0.04), "legs": int(rng.integers(3, 5)),
         "leg_radius": rng.uniform(0.012, 0.02)}
    r, h, t = p["seat_diameter"] / 2, p["seat_height"], p["seat_thickness"]
    parts = _round_legs(0.75 * r, p["leg_radius"], p["legs"], h - t, 0.0) + [_cylinder(r, h - t, h)]
    return parts, p


def _bench(rng):
    p = {"seat_length": rng.uniform(0.6, 0.9), "seat_depth": rng.uniform(0.22, 0.32),
         "seat_height": rng.uniform(0.22, 0.32), "seat_thickness": rng.uniform(0.02, 0.04),
         "leg": rng.uniform(0.03, 0.05)}
    length, d, h, t = p["seat_length"], p["seat_depth"], p["seat_height"], p["seat_thickness"]
    parts = _slab_on_legs(length, d, p["leg"], h, t)
    return parts, p


def _table(rng):
    p = {"top_width": rng.uniform(0.5, 0.8), "top_depth": rng.uniform(0.4, 0.6),
         "top_height": rng.uniform(0.45, 0.6), "top_thickness": rng.uniform(0.02, 0.035),
         "leg": rng.uniform(0.03, 0.05)}
    w, d, h, t = p["top_width"], p["top_depth"], p["top_height"], p["top_thickness"]
    parts = _slab_on_legs(w, d, p["leg"], h, t)
    return parts, p


def _solid_box(rng):
    p = {"length": rng.uniform(0.2, 0.5), "width": rng.uniform(0.2, 0.5), "height": rng.uniform(0.15, 0.45)}
    return [_box([-p["length"] / 2, -p["width"] / 2, 0.0], [p["length"] / 2, p["width"] / 2, p["height"]])], p


def _crate(rng):
    p = {"length": rng.uniform(0.3, 0.5), "width": rng.uniform(0.25, 0.4), "height": rng.uniform(0.2, 0.35),
         "wall": rng.uniform(0.012, 0.018)}
    a, b, h, t = p["length"] / 2, p["width"] / 2, p["height"], p["wall"]
    # Bottom, then two long walls on it, then two end walls between them: slabs touch, never overlap.
    parts = [_box([-a, -b, 0.0], [a, b, t]),
             _box([-a, -b, t], [a, -b + t, h]), _box([-a, b - t, t], [a, b, h]),
             _box([-a, -b + t, t], [-a + t, b - t, h]), _box([a - t, -b + t, t], [a, b - t, h])]
    return parts, p


def _vessel_profile(r_bottom, r_top, height, wall, bottom, bulge, n=6):
    """Outer and inner (r, z) polylines of a vessel whose wall bows out by ``bulge`` at mid-height."""
    s = np.linspace(0.0, 1.0, n)
    r_out = r_bottom + (r_top - r_bottom) * s + bulge * np.sin(np.pi * s)
    outer = np.column_stack([np.r_[0.0, r_out], np.r_[0.0, height * s]])
    r_in = r_out - wall
    z_in = bottom + (height - bottom) * s
    inner = np.column_stack([np.r_[0.0, r_in], np.r_[bottom, z_in]])
    return outer, inner


def _bowl(rng):
    p = {"diameter": rng.uniform(0.12, 0.24), "height": rng.uniform(0.05, 0.1),
         "wall": rng.uniform(0.004, 0.008), "foot_fraction": rng.uniform(0.45, 0.6)}
    r = p["diameter"] / 2
    # A rounded wall that flares from a flat foot to the rim.
    outer, inner = _vessel_profile(p["foot_fraction"] * r, r, p["height"], p["wall"], p["wall"],
                                   0.15 * r * (1 - p["foot_fraction"]))
    return [_shell(outer, inner)], p


def _bucket(rng):
    p = {"top_diameter": rng.uniform(0.2, 0.3), "height": rng.uniform(0.2, 0.3),
         "taper": rng.uniform(0.75, 0.9), "wall": rng.uniform(0.003, 0.006)}
    r = p["top_diameter"] / 2
    outer, inner = _vessel_profile(p["taper"] * r, r, p["height"], p["wall"], p["wall"], 0.0, n=2)
    return [_shell(outer, inner)], p


def _cup(rng):
    p = {"diameter": rng.uniform(0.06, 0.09), "height": rng.uniform(0.07, 0.11),
         "taper": rng.uniform(0.8, 1.0), "wall": rng.uniform(0.0025, 0.004)}
    r = p["diameter"] / 2
    outer, inner = _vessel_profile(p["taper"] * r, r, p["height"], p["wall"], 2 * p["wall"], 0.0, n=2)
    return [_shell(outer, inner)], p


def _shelf(rng):
    p = {"width": rng.uniform(0.4, 0.8), "depth": rng.uniform(0.2, 0.3), "height": rng.uniform(0.5, 0.9),
         "panel": rng.uniform(0.012, 0.02), "boards": int(rng.integers(3, 5))}
    a, b, h, t = p["depth"] / 2, p["width"] / 2, p["height"], p["panel"]
    # The back spans the full width; sides stand in front of it; boards fit between the sides.
    parts = [_box([-a, -b, 0.0], [-a + t, b, h]),
             _box([-a + t, -b, 0.0], [a, -b + t, h]), _box([-a + t, b - t, 0.0], [a, b, h])]
    for z in np.linspace(0.0, h - t, p["boards"]):
        parts.append(_box([-a + t, -b + t, z], [a, b - t, z + t]))
    return parts, p


def _cubby(rng):
    p = {"width": rng.uniform(0.5, 0.8), "depth": rng.uniform(0.25, 0.35), "height": rng.uniform(0.5, 0.8),
         "panel": rng.uniform(0.012, 0.018)}
    a, b, h, t = p["depth"] / 2, p["width"] / 2, p["height"], p["panel"]
    mid = h / 2
    x0 = -a + t  # front face of the back panel
    parts = [_box([-a, -b, 0.0], [x0, b, h]),  # back
             _box([x0, -b, 0.0], [a, -b + t, h]), _box([x0, b - t, 0.0], [a, b, h]),  # sides
             _box([x0, -b + t, 0.0], [a, b - t, t]), _box([x0, -b + t, h - t], [a, b - t, h]),  # bottom, top
             _box([x0, -b + t, mid - t / 2], [a, b - t, mid + t / 2])]  # middle board
    # The divider comes in two pieces, above and below the middle board, to keep parts disjoint.
    for z0, z1 in ((t, mid - t / 2), (mid + t / 2, h - t)):
        parts.append(_box([x0, -t / 2, z0], [a, t / 2, z1]))
    return parts, p


def _bed(rng):
    p = {"length": rng.uniform(0.8, 1.2), "width": rng.uniform(0.45, 0.7),
         "mattress_top": rng.uniform(0.2, 0.3), "leg_height": rng.uniform(0.04, 0.07),
         "frame_thickness": rng.uniform(0.04, 0.07), "leg": rng.uniform(0.04, 0.06),
         "headboard_height": rng.uniform(0.15, 0.35), "headboard_thickness": rng.uniform(0.02, 0.04)}
    a, b, ht = p["length"] / 2, p["width"] / 2, p["headboard_thickness"]
    frame_top = p["leg_height"] + p["frame_thickness"]
    x0 = -a + ht  # the headboard (the bed's "back") closes the -x end
    parts = [_box([-a, -b, 0.0], [x0, b, p["mattress_top"] + p["headboard_height"]]),
             _box([x0, -b, p["leg_height"]], [a, b, frame_top]),
             _box([x0, -b, frame_top], [a, b, p["mattress_top"]])]
    parts += [leg.apply_translation([(x0 + a) / 2, 0.0, 0.0])
              for leg in _box_legs(a - x0, 2 * b, p["leg"], p["leg_height"])]
    return parts, p


_CHAIRS = {"four_leg_chair": _four_leg_chair, "block_chair": _block_chair, "sled_chair": _sled_chair,
           "armchair": _armchair, "round_seat_chair": _round_seat_chair}
_NON_CHAIRS = {"stool": _stool, "bench": _bench, "table": _table, "box": _solid_box, "crate": _crate,
               "bowl": _bowl, "bucket": _bucket, "cup": _cup, "shelf": _shelf, "cubby": _cubby, "bed": _bed}
_BUILDERS = {**_CHAIRS, **_NON_CHAIRS}
_SEATED = {"stool", "bench"} | set(_CHAIRS)

#: Kind name -> label, ``"chair"`` or ``"non_chair"``.
KINDS: dict[str, str] = {**{k: "chair" for k in _CHAIRS}, **{k: "non_chair" for k in _NON_CHAIRS}}


# --------------------------------------------------------------------------------------------
# Public functions
# --------------------------------------------------------------------------------------------


def _check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    if seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed}")
    return int(seed)


def _check_handles(handles) -> bool:
    if not isinstance(handles, (bool, np.bool_)):
        raise InputError(f"handles must be True or False, got {handles!r}")
    return bool(handles)


def generate(kind: str, seed: int = 0, handles: bool = True) -> GeneratedObject:
    """Generate one object of ``kind`` with dimensions drawn from a generator seeded by ``seed``.

    Parameters
    ----------
    kind : str
        A key of :data:`KINDS`.
    seed : int, default 0
        Non-negative integer; the same kind and seed give identical vertices.
    handles : bool, default True
        Give a chair its four grasp handles (see :class:`Handle`): bars 7 cm long, 2 cm
        across and 2 cm high, each with a 1.6 cm tag, that hang from the seat's underside
        at the middle of its front, left, back and right sides (at 0°, 90°, 180° and 270°
        under a round seat), touching it face to face, radial, their outer ends 1 cm inside
        the seat's edge (the sled chair's side bars 1 cm inboard of its runners), with 2 cm
        of finger room on both sides across them and nothing below their tags. The block
        chair is solid under its seat, so it gets a pocket 5 cm deep cut into its bottom for
        each handle, 6 cm wide, from the bar's inner end out through the block's side (the
        bar's end 2 cm inside it), so that the tag looks out; the bar hangs from the pocket's
        ceiling, and the block's convex hull is unchanged. The handles lie strictly inside the
        convex hull of the chair without them.
        With False, the mesh is that of the bare chair and ``GeneratedObject.handles`` is
        empty. No effect on non-chairs. The sampled dimensions (``params``) are the same
        either way.

    Returns
    -------
    GeneratedObject
        A closed mesh in metres, z up, upright on z = 0 with its footprint centred at
        x = y = 0, and its ground truth (label, front, seat height, sampled dimensions,
        handles).

    Raises
    ------
    InputError (a ValueError)
        Unknown ``kind``, ``seed`` not a non-negative integer, or ``handles`` not a bool.
    """
    if kind not in _BUILDERS:
        raise InputError(f"unknown object kind {kind!r}; choose one of {sorted(KINDS)}")
    seed = _check_seed(seed)
    handles = _check_handles(handles)
    # The kind joins the seed so that a set generated with one seed does not repeat the same
    # first draws (seat width, depth, height) in every kind; crc32 is stable across runs.
    rng = np.random.default_rng([seed, zlib.crc32(kind.encode())])
    if kind in _CHAIRS:
        parts, params, poses = _CHAIRS[kind](rng, handles)
        parts = parts + [_handle_bar(T) for T in poses]
    else:
        (parts, params), poses = _NON_CHAIRS[kind](rng), []
    mesh = trimesh.util.concatenate(parts)
    # Parts are built about the origin; the back or a rail can shift the footprint off-centre.
    # Handles lie inside the hull of the rest, so they do not move the bounds.
    low, high = mesh.bounds
    shift = np.array([-(low[0] + high[0]) / 2, -(low[1] + high[1]) / 2, -low[2]])
    mesh.apply_translation(shift)
    handle_list = []
    for tag_id, T in enumerate(poses):
        T = T.copy()
        T[:3, 3] += shift
        handle_list.append(Handle(pose=T, size=_HANDLE_SIZE, tag_size=_TAG_SIZE, tag_id=tag_id))
    params = {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in params.items()}
    chair = KINDS[kind] == "chair"
    front = np.array([1.0, 0.0, 0.0]) if chair else None
    rotation = np.eye(3)
    for array in (front, rotation):
        if array is not None:
            array.setflags(write=False)
    return GeneratedObject(
        name=f"{kind}_s{seed}", kind=kind, label=KINDS[kind], mesh=mesh, upright_rotation=rotation,
        front=front, seat_height=params["seat_height"] if kind in _SEATED else None, params=params,
        handles=tuple(handle_list))


def generate_set(kinds=None, per_kind: int = 1, seed: int = 0, handles: bool = True) -> list[GeneratedObject]:
    """Generate ``per_kind`` objects of each kind, deterministically.

    Object ``i`` of every kind uses seed ``seed + i``. Meshes are in metres, z up, upright on
    z = 0 (see :func:`generate`).

    Parameters
    ----------
    kinds : iterable of str, optional
        Kinds to generate, in this order; all of :data:`KINDS` by default.
    per_kind : int, default 1
        Number of objects per kind (non-negative).
    seed : int, default 0
        First seed, a non-negative integer.
    handles : bool, default True
        Whether chairs get their grasp handles (see :func:`generate`).

    Returns
    -------
    list of GeneratedObject
        Grouped by kind, in the order of ``kinds``.
    """
    seed = _check_seed(seed)
    handles = _check_handles(handles)
    if isinstance(per_kind, bool) or not isinstance(per_kind, numbers.Integral) or per_kind < 0:
        raise InputError(f"per_kind must be a non-negative integer, got {per_kind!r}")
    kinds = list(KINDS) if kinds is None else ([kinds] if isinstance(kinds, str) else list(kinds))
    return [generate(kind, seed + i, handles) for kind in kinds for i in range(int(per_kind))]
