"""Built-in example objects: closed triangle meshes in metres, z up, resting on z = 0.

These are the built-in data of the quick start and of the tests with analytic answers. Each is
built from primitives whose stable poses are known: a cuboid with three distinct edges (6 stable
poses), a regular tetrahedron (4), a triangular prism (5), and a child-size four-leg chair with
a back, made of touching, non-overlapping boxes (so its exact mass properties are the sum of
its parts'). ``kiddie_chair``, ``kiddie_stool`` and ``storage_box`` come from the seeded generator
of :mod:`chairprep.objects.generate`, which makes many more kinds of chairs and non-chairs.
:func:`fit_handles` (:mod:`chairprep.objects.handles`) turns any chair mesh into a child-size chair
with the generated chairs' tagged grasp handles.
"""

from __future__ import annotations

import numpy as np
import trimesh

from .handles import CHILD_HEIGHT, fit_handles

__all__ = ["example", "EXAMPLES", "cuboid", "tetrahedron", "triangular_prism", "toy_chair", "kiddie_chair",
           "kiddie_stool", "storage_box", "fit_handles", "CHILD_HEIGHT"]


def cuboid(extents=(0.3, 0.2, 0.1)) -> trimesh.Trimesh:
    """An axis-aligned box centred at the origin with the given edge lengths, metres."""
    return trimesh.creation.box(extents=np.asarray(extents, dtype=np.float64))


def tetrahedron(edge: float = 0.2) -> trimesh.Trimesh:
    """A regular tetrahedron of the given edge length (metres), centroid at the origin."""
    v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=np.float64)
    v *= edge / (2 * np.sqrt(2))
    faces = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    mesh = trimesh.Trimesh(v, faces, process=True)
    mesh.fix_normals()
    return mesh


def triangular_prism(side: float = 0.2, length: float = 0.35) -> trimesh.Trimesh:
    """A prism over an equilateral triangle (side, metres) extruded along x by ``length``."""
    a = side
    tri = np.array([[0.0, -a / 2], [0.0, a / 2], [a * np.sqrt(3) / 2, 0.0]])
    tri -= tri.mean(axis=0)
    v = np.array([[x, y, z] for x in (-length / 2, length / 2) for (y, z) in tri])
    hull = trimesh.Trimesh(v, process=True).convex_hull
    return hull


def toy_chair(seat: float = 0.3, seat_height: float = 0.28, back_height: float = 0.3,
              leg: float = 0.03, slab: float = 0.03) -> trimesh.Trimesh:
    """A child-size chair: four legs, a seat slab and a backrest, standing upright on z = 0.

    The seat's front faces +x. Parts touch but do not overlap, so the concatenated mesh is
    closed and its signed-volume mass properties are exact.
    """
    parts = []
    h = seat_height - slab
    for sx in (-1, 1):
        for sy in (-1, 1):
            c = [sx * (seat - leg) / 2, sy * (seat - leg) / 2, h / 2]
            parts.append(trimesh.creation.box(extents=[leg, leg, h], transform=trimesh.transformations.translation_matrix(c)))
    parts.append(trimesh.creation.box(extents=[seat, seat, slab],
                                      transform=trimesh.transformations.translation_matrix([0, 0, h + slab / 2])))
    parts.append(trimesh.creation.box(
        extents=[slab, seat, back_height],
        transform=trimesh.transformations.translation_matrix([-(seat - slab) / 2, 0, seat_height + back_height / 2])))
    return trimesh.util.concatenate(parts)


def kiddie_chair() -> trimesh.Trimesh:
    """A generated child-size four-leg chair with a back (``generate("four_leg_chair", 0)``), seat front +x."""
    from .generate import generate

    return generate("four_leg_chair", 0).mesh


def kiddie_stool() -> trimesh.Trimesh:
    """A generated child-size stool without a back (``generate("stool", 0)``): not a chair."""
    from .generate import generate

    return generate("stool", 0).mesh


def storage_box() -> trimesh.Trimesh:
    """A generated solid box (``generate("box", 0)``): not a chair."""
    from .generate import generate

    return generate("box", 0).mesh


EXAMPLES = {
    "cuboid": cuboid,
    "tetrahedron": tetrahedron,
    "triangular_prism": triangular_prism,
    "toy_chair": toy_chair,
    "kiddie_chair": kiddie_chair,
    "kiddie_stool": kiddie_stool,
    "storage_box": storage_box,
}


def example(name: str) -> trimesh.Trimesh:
    """A fresh copy of a named example mesh (see ``EXAMPLES`` for the names)."""
    try:
        return EXAMPLES[name]()
    except KeyError:
        raise KeyError(f"unknown example {name!r}; choose one of {sorted(EXAMPLES)}") from None
