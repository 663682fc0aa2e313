"""Seeded generator of child-size chairs and look-alike non-chairs, with ground truth.

Every object is a closed triangle mesh in metres, world z up, standing upright on z = 0, with the
centre of its footprint (the axis-aligned xy bounding box) at x = y = 0. It is a concatenation
of closed, outward-oriented parts -- boxes, cylinders and surfaces of revolution -- that touch
face to face (or along an edge), so the whole is closed and its exact mass properties are the sum
of its parts'. Chairs face +x: a sitter looks along +x, the backrest is at -x.

All dimensions are drawn from ``numpy.random.default_rng([seed, crc32(kind)])`` within realistic
child-size ranges, so the same kind and seed give the same vertices, while different kinds with
the same seed get independent dimensions (not, say, the same seat height for every chair).
"""

from __future__ import annotations

import numbers
import zlib
from dataclasses import dataclass

import numpy as np
import trimesh

from ..errors import InputError

__all__ = ["KINDS", "GeneratedObject", "generate", "generate_set"]

# Polygon resolution of round parts: enough to look round, few enough faces to simulate fast.
_CYLINDER_SECTIONS = 20
_REVOLVE_SECTIONS = 40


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
        Closed mesh in metres, z up, upright on z = 0, footprint centred at x = y = 0.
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
    """

    name: str
    kind: str
    label: str
    mesh: trimesh.Trimesh
    upright_rotation: np.ndarray
    front: np.ndarray | None
    seat_height: float | None
    params: dict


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


def _seat_dims(rng) -> dict:
    return {"seat_width": rng.uniform(0.26, 0.36), "seat_depth": rng.uniform(0.26, 0.36),
            "seat_height": rng.uniform(0.22, 0.32), "seat_thickness": rng.uniform(0.02, 0.04)}


# --------------------------------------------------------------------------------------------
# Chairs (front +x, back at -x)
# --------------------------------------------------------------------------------------------


def _four_leg_chair(rng):
    p = _seat_dims(rng)
    p["leg"] = rng.uniform(0.025, 0.04)
    w, d, h, t = p["seat_width"], p["seat_depth"], p["seat_height"], p["seat_thickness"]
    back, bp = _backrest(rng, -d / 2, w, h, 15.0)
    p.update(bp)
    parts = _slab_on_legs(d, w, p["leg"], h, t) + [back]
    return parts, p


def _block_chair(rng):
    p = _seat_dims(rng)
    w, d, h = p["seat_width"], p["seat_depth"], p["seat_height"]
    del p["seat_thickness"]  # the seat is the top of a solid block
    p["back_height"] = rng.uniform(0.22, 0.35)
    p["back_thickness"] = rng.uniform(0.03, 0.06)
    # Like a kiddie cube chair, the back runs down to the floor behind the block.
    parts = [_box([-d / 2, -w / 2, 0.0], [d / 2, w / 2, h]),
             _box([-d / 2 - p["back_thickness"], -w / 2, 0.0], [-d / 2, w / 2, h + p["back_height"]])]
    return parts, p


def _sled_chair(rng):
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
    return parts, p


def _armchair(rng):
    p = _seat_dims(rng)
    w, d, h, t = p["seat_width"], p["seat_depth"], p["seat_height"], p["seat_thickness"]
    p["leg"] = rng.uniform(0.025, 0.04)
    # An upright back, so the armrests end flush against its front face.
    back, bp = _backrest(rng, -d / 2, w, h, 0.0)
    p.update(bp)
    p["arm_height"] = rng.uniform(0.12, 0.18)  # top of the armrest above the seat
    p["arm_width"] = rng.uniform(0.03, 0.05)
    p["arm_thickness"] = rng.uniform(0.015, 0.025)
    aw, at, top = p["arm_width"], p["arm_thickness"], h + p["arm_height"]
    x_back = -d / 2 + p["back_thickness"]
    parts = _slab_on_legs(d, w, p["leg"], h, t) + [back]
    for sy in (-1, 1):
        y0, y1 = sorted((sy * w / 2, sy * (w / 2 - aw)))
        parts.append(_box([x_back, y0, top - at], [d / 2, y1, top]))
        parts.append(_box([d / 2 - aw, y0, h], [d / 2, y1, top - at]))  # front post
    return parts, p


def _round_seat_chair(rng):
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
    return parts, p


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


def generate(kind: str, seed: int = 0) -> GeneratedObject:
    """Generate one object of ``kind`` with dimensions drawn from a generator seeded by ``seed``.

    Parameters
    ----------
    kind : str
        A key of :data:`KINDS`.
    seed : int, default 0
        Non-negative integer; the same kind and seed give identical vertices.

    Returns
    -------
    GeneratedObject
        A closed mesh in metres, z up, upright on z = 0 with its footprint centred at
        x = y = 0, and its ground truth (label, front, seat height, sampled dimensions).

    Raises
    ------
    InputError (a ValueError)
        Unknown ``kind``, or ``seed`` not a non-negative integer.
    """
    if kind not in _BUILDERS:
        raise InputError(f"unknown object kind {kind!r}; choose one of {sorted(KINDS)}")
    seed = _check_seed(seed)
    # The kind joins the seed so that a set generated with one seed does not repeat the same
    # first draws (seat width, depth, height) in every kind; crc32 is stable across runs.
    rng = np.random.default_rng([seed, zlib.crc32(kind.encode())])
    parts, params = _BUILDERS[kind](rng)
    mesh = trimesh.util.concatenate(parts)
    # Parts are built about the origin; the back or a rail can shift the footprint off-centre.
    low, high = mesh.bounds
    mesh.apply_translation([-(low[0] + high[0]) / 2, -(low[1] + high[1]) / 2, -low[2]])
    params = {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in params.items()}
    chair = KINDS[kind] == "chair"
    front = np.array([1.0, 0.0, 0.0]) if chair else None
    rotation = np.eye(3)
    for array in (front, rotation):
        if array is not None:
            array.setflags(write=False)
    return GeneratedObject(
        name=f"{kind}_s{seed}", kind=kind, label=KINDS[kind], mesh=mesh, upright_rotation=rotation,
        front=front, seat_height=params["seat_height"] if kind in _SEATED else None, params=params)


def generate_set(kinds=None, per_kind: int = 1, seed: int = 0) -> list[GeneratedObject]:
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

    Returns
    -------
    list of GeneratedObject
        Grouped by kind, in the order of ``kinds``.
    """
    seed = _check_seed(seed)
    if isinstance(per_kind, bool) or not isinstance(per_kind, numbers.Integral) or per_kind < 0:
        raise InputError(f"per_kind must be a non-negative integer, got {per_kind!r}")
    kinds = list(KINDS) if kinds is None else ([kinds] if isinstance(kinds, str) else list(kinds))
    return [generate(kind, seed + i) for kind in kinds for i in range(int(per_kind))]
