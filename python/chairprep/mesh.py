"""Mesh intake: turn what a user gives into a validated, canonicalised rigid object.

This is the first stage of chairprep. :func:`load_mesh` accepts a file path, a
:class:`trimesh.Trimesh`, a :class:`trimesh.Scene` or a ``(vertices, faces)`` tuple and returns a
frozen :class:`Mesh`:

1. read the source (the caller's object is copied, never modified) and apply ``scale``;
2. validate it: finite vertices, triangles, a sensible size, a real volume and one object, with
   a :class:`~chairprep.errors.MeshError` that says what is wrong and what would be right;
3. clean it: merge duplicate vertices, drop zero-area and duplicate faces, decimate past
   ``max_faces``, make the winding consistent;
4. canonicalise it: rotate and translate it so that its oriented bounding box (OBB) is axis
   aligned and centred at the origin, as the reference implementation (Wu, Misra and Chirikjian,
   "Is That a Chair?", ICRA 2020) does with trimesh's ``apply_obb`` before imagination;
5. compute its mass properties at a density, exactly for closed meshes and from a voxel fill for
   open ones (the reference chairs and reconstructed scans are open).

Frames
------
*File frame*: the coordinates of the source after multiplying by ``scale``, so it is in metres
and has the source's axes and origin. *Canonical frame*: the OBB frame, with the OBB extents
ascending along x, y, z (x is the thinnest direction, z the longest) -- the order trimesh's
``oriented_bounds(ordered=True)`` gives and so the one the reference's ``apply_obb`` frame has.
``Mesh.T_canonical_from_file`` maps the one to the other, so every later result can be reported
in the user's frame.

Units are SI throughout: metres, kilograms, kg/m^3, kg m^2.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components
from scipy.spatial import ConvexHull, QhullError, cKDTree

from .errors import InputError, MeshError

__all__ = [
    "DEFAULT_DENSITY",
    "SUPPORTED_EXTENSIONS",
    "MassProperties",
    "Mesh",
    "load_mesh",
    "mass_properties",
]

#: Density of the reference chairs' URDF models (wood-like), kg/m^3.
DEFAULT_DENSITY = 600.0

#: File extensions :func:`load_mesh` reads (lower case, with the dot).
SUPPORTED_EXTENSIONS = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf")

# Voxels along the largest extent for the voxel mass estimate: 128 keeps a 1.6 m chair at
# 1.25 cm voxels (legs of 2-4 cm stay solid) and the whole estimate well under a second.
_VOXELS_PER_EXTENT = 128
# Parts closer than this fraction of the largest extent belong to the same object.
_LINK_FRACTION = 0.02
# An OBB thinner than this fraction of its largest extent is a flat (or linear) mesh.
_FLAT_FRACTION = 1e-6
# Open meshes: a voxel centre is inside when at least this many of the 6 axis rays cross the
# surface an odd number of times, so one hole per voxel (a box with a missing side) is tolerated.
_MIN_ODD_RAYS = 5
# Closed parts may overlap (legs pushed into a seat); past this fraction of the volume the exact
# integrals, which count an overlap twice, give way to a voxel fill of the union.
_OVERLAP_FRACTION = 1e-3
# Voxel-grid origin offset, in voxels. Irrational-looking fractions keep the voxel centres (the
# ray origins) off the vertices and edges of meshes with round coordinates (boxes at +-0.5 m), so
# no ray grazes an edge and counts a crossing twice.
_GRID_JITTER = np.array([0.2071067811865476, 0.3660254037844386, 0.1180339887498949])
# Work sizes for the vectorised loops: points or (cell, triangle) pairs per chunk.
_CHUNK = 2_000_000
# Hard caps on surface samples, so a pathological mesh slows down instead of exhausting memory.
_MAX_VOXEL_SAMPLES = 20_000_000
_MAX_LINK_SAMPLES_PER_PART = 400_000
# The OBB search loops over convex-hull face normals; past this many it runs on a subset of the
# hull's vertices (the box is then still fitted to every vertex, only its rotation is searched
# on fewer candidates).
_MAX_OBB_HULL_VERTICES = 600
_MAX_OBB_POINTS = 20_000


# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------


def _frozen_array(array: Any, dtype: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    out = np.array(array, dtype=dtype, order="C", copy=True)
    if shape is not None and out.shape != shape:
        raise InputError(f"expected an array of shape {shape}, got {out.shape}")
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class MassProperties:
    """Mass, centre of mass and inertia of a rigid body at a uniform density.

    Parameters
    ----------
    mass : float
        Mass in kg.
    center_of_mass : (3,) float64
        Centre of mass in metres, in the frame of the vertices it was computed from (for
        ``Mesh.mass_properties``: the canonical frame).
    inertia : (3, 3) float64
        Inertia tensor in kg m^2 about the centre of mass, along the axes of that same frame:
        ``I = sum m (|r|^2 E - r r^T)`` (so off-diagonal terms are ``-sum m x y``, the URDF
        convention).
    volume : float
        Volume in m^3.
    density : float
        Density in kg/m^3 that ``mass = density * volume`` used.
    method : str
        ``"exact"``: signed-volume surface integrals of a closed, consistently oriented mesh.
        ``"voxel"``: a voxel fill of an open mesh, or of closed parts that overlap (see
        :func:`mass_properties`).

    Notes
    -----
    Arrays are read-only copies. Instances compare by identity; compare fields explicitly.
    """

    mass: float
    center_of_mass: np.ndarray
    inertia: np.ndarray
    volume: float
    density: float
    method: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "volume", float(self.volume))
        object.__setattr__(self, "density", float(self.density))
        object.__setattr__(self, "method", str(self.method))
        object.__setattr__(self, "center_of_mass", _frozen_array(self.center_of_mass, np.float64, (3,)))
        object.__setattr__(self, "inertia", _frozen_array(self.inertia, np.float64, (3, 3)))

    def transformed(self, matrix: Any) -> MassProperties:
        """Express these mass properties in another frame.

        Parameters
        ----------
        matrix : (4, 4) float64
            Rigid transform ``T_new_from_old`` (rotation and translation in metres). For a
            :class:`Mesh`, ``mesh.mass_properties.transformed(mesh.T_file_from_canonical)`` gives
            them in the user's file frame.

        Returns
        -------
        MassProperties
            Same mass, volume, density and method; centre of mass ``R c + t``; inertia
            ``R I R^T`` (still about the centre of mass).

        Raises
        ------
        InputError
            If ``matrix`` is not a finite 4x4 rigid transform.
        """
        T = _check_rigid(matrix, "matrix")
        R, t = T[:3, :3], T[:3, 3]
        return MassProperties(
            mass=self.mass,
            center_of_mass=R @ self.center_of_mass + t,
            inertia=R @ self.inertia @ R.T,
            volume=self.volume,
            density=self.density,
            method=self.method,
        )

    def __repr__(self) -> str:
        com = np.array2string(self.center_of_mass, precision=4, suppress_small=True)
        return (
            f"MassProperties(mass={self.mass:.6g} kg, center_of_mass={com} m, "
            f"volume={self.volume:.6g} m^3, density={self.density:g} kg/m^3, method={self.method!r})"
        )


@dataclass(frozen=True, eq=False)
class Mesh:
    """A validated rigid object in its canonical (OBB) frame, ready for the physics engine.

    Build it with :func:`load_mesh`.

    Parameters
    ----------
    vertices : (n, 3) float64
        Vertex positions in metres, canonical frame: the oriented bounding box is axis aligned and
        centred at the origin, extents ascending along x, y, z. Read-only.
    faces : (m, 3) int64
        Triangles as indices into ``vertices``, counter-clockwise seen from outside for closed
        meshes. Read-only.
    T_canonical_from_file : (4, 4) float64
        Rigid transform (rotation with det +1, translation in metres):
        ``p_canonical = T_canonical_from_file @ [p_file, 1]``, where the file frame is the
        source's coordinates multiplied by ``scale`` (so metres, the source's axes and origin).
    mass_properties : MassProperties
        Mass properties in the canonical frame.
    watertight : bool
        Whether the surface is closed and consistently oriented: every edge is traversed
        equally often in both directions. Closed parts that touch along a shared face or edge
        (four faces on an edge) count as closed, open seams and holes do not.
    name : str
        The file stem, or ``"mesh"`` for in-memory input.
    digest : str
        SHA-256 hex digest of ``vertices`` as little-endian float64 bytes followed by ``faces``
        as little-endian int64 bytes. It identifies the geometry only (not density) and serves
        as a cache key.
    warnings : tuple of str
        What intake changed or approximated (faces removed, parts merged, decimation, voxel
        mass...), in the order it happened.

    Notes
    -----
    Instances compare by identity; compare ``digest`` to test for the same geometry.
    """

    vertices: np.ndarray
    faces: np.ndarray
    T_canonical_from_file: np.ndarray
    mass_properties: MassProperties
    watertight: bool
    name: str
    digest: str
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        vertices = _frozen_array(self.vertices, np.float64)
        faces = _frozen_array(self.faces, np.int64)
        if vertices.ndim != 2 or vertices.shape[1] != 3:
            raise InputError(f"Mesh.vertices must have shape (n, 3), got {vertices.shape}")
        if faces.ndim != 2 or faces.shape[1] != 3:
            raise InputError(f"Mesh.faces must have shape (m, 3), got {faces.shape}")
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "faces", faces)
        object.__setattr__(self, "T_canonical_from_file", _frozen_array(_check_rigid(
            self.T_canonical_from_file, "T_canonical_from_file"), np.float64))
        object.__setattr__(self, "watertight", bool(self.watertight))
        object.__setattr__(self, "warnings", tuple(str(w) for w in self.warnings))

    def to_trimesh(self) -> trimesh.Trimesh:
        """Return a new :class:`trimesh.Trimesh` of this mesh in the canonical frame.

        Returns
        -------
        trimesh.Trimesh
            Owns copies of ``vertices`` and ``faces``; changing it leaves this mesh untouched.
        """
        return trimesh.Trimesh(
            vertices=self.vertices.copy(), faces=self.faces.copy(), process=False, validate=False
        )

    @property
    def T_file_from_canonical(self) -> np.ndarray:
        """(4, 4) float64: the inverse of ``T_canonical_from_file``, ``p_file = T @ [p_canonical, 1]``."""
        T = self.T_canonical_from_file
        out = np.eye(4)
        out[:3, :3] = T[:3, :3].T
        out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
        return out

    @property
    def extents(self) -> np.ndarray:
        """(3,) float64: OBB extents in metres, which are the canonical axis-aligned extents (ascending)."""
        return np.ptp(self.vertices, axis=0)

    def __repr__(self) -> str:
        ext = np.array2string(self.extents, precision=4)
        return (
            f"Mesh(name={self.name!r}, vertices={len(self.vertices)}, faces={len(self.faces)}, "
            f"extents={ext} m, mass={self.mass_properties.mass:.4g} kg "
            f"({self.mass_properties.method}), watertight={self.watertight}, "
            f"digest={self.digest[:12]}...)"
        )


# --------------------------------------------------------------------------------------------
# Public functions
# --------------------------------------------------------------------------------------------


def load_mesh(
    source: Any,
    *,
    density: float = DEFAULT_DENSITY,
    scale: float = 1.0,
    max_faces: int = 200_000,
    min_extent: float = 0.01,
    max_extent: float = 10.0,
    name: str | None = None,
) -> Mesh:
    """Load, validate and canonicalise one rigid object.

    Parameters
    ----------
    source : str, os.PathLike, trimesh.Trimesh, trimesh.Scene or tuple
        A path to an OBJ, STL, PLY, OFF, GLB or GLTF file; a mesh; a scene (every geometry is
        placed by its scene-graph transform and all are merged); or ``(vertices, faces)`` with
        vertices ``(n, 3)`` real and faces ``(m, 3)`` integer indices. The caller's object is
        never modified.
    density : float, default 600.0
        Uniform density in kg/m^3 (600 is the density of the reference chairs' URDFs).
    scale : float, default 1.0
        Multiplies the source coordinates to give metres (0.001 for a file in millimetres).
    max_faces : int, default 200_000
        Meshes with more triangles are simplified to this many with quadric decimation.
    min_extent, max_extent : float, default 0.01, 10.0
        Accepted range, in metres, for the largest OBB extent after ``scale``.
    name : str, optional
        ``Mesh.name``; by default the file stem, or ``"mesh"`` for in-memory input.

    Returns
    -------
    Mesh
        The object in its canonical frame, with its mass properties at ``density``.

    Raises
    ------
    MeshError
        The file is missing, has an unsupported extension, cannot be read or holds no triangles;
        the arrays have the wrong shape or dtype or out-of-range indices; a vertex is NaN or
        infinite; nothing is left after removing degenerate faces, or the mesh is flat or a line;
        the size is outside ``[min_extent, max_extent]`` (the message suggests a ``scale``);
        the mesh holds several objects far apart.
    InputError
        An argument other than ``source`` is out of range (density, scale, max_faces, extents).

    Warns
    -----
    UserWarning
        When the mesh was decimated, and when it is not watertight so that its mass properties
        come from a voxel fill. Every such note is also in ``Mesh.warnings``.

    Notes
    -----
    Parts that touch or come within 2 % of the largest extent of each other (legs modelled
    separately from a seat) are merged into one rigid object; groups of parts farther apart than
    that raise :class:`MeshError`. Canonicalisation is deterministic: the same input gives
    bit-identical vertices, transform and digest. Axis signs are chosen so that the surface's
    area-weighted centroid lies on the positive side of the two most asymmetric axes, which
    makes the canonical frame independent of how the object was posed in the file unless the
    object is (nearly) symmetric.
    """
    density = _check_positive(density, "density")
    scale = _check_positive(scale, "scale")
    min_extent = _check_positive(min_extent, "min_extent")
    max_extent = _check_positive(max_extent, "max_extent")
    if min_extent >= max_extent:
        raise InputError(f"min_extent ({min_extent:g} m) must be smaller than max_extent ({max_extent:g} m)")
    if isinstance(max_faces, bool) or not isinstance(max_faces, (int, np.integer)) or max_faces < 4:
        raise InputError(f"max_faces must be an integer >= 4 (a tetrahedron), got {max_faces!r}")
    max_faces = int(max_faces)

    if name is not None and (not isinstance(name, str) or not name):
        raise InputError(f"name must be a non-empty string, got {name!r}")
    vertices, faces, default_name, notes = _read_source(source)
    name = default_name if name is None else name
    to_warn: list[str] = []
    _check_finite(vertices, "")
    # A new array: the caller's vertices are never scaled in place. Overflow is reported below.
    with np.errstate(over="ignore"):
        vertices = vertices * scale
    _check_finite(vertices, f"after multiplying by scale={scale:g}")

    mesh, clean_notes = _clean(vertices, faces)
    notes += clean_notes
    _check_not_flat(mesh.vertices)

    rotation, extents = _obb_rotation(mesh.vertices)
    _check_size(float(extents.max()), scale, min_extent, max_extent)
    notes += _check_single_object(mesh, float(extents.max()))

    if len(mesh.faces) > max_faces:
        mesh, note = _decimate(mesh, max_faces)
        notes.append(note)
        to_warn.append(note)
        rotation, extents = _obb_rotation(mesh.vertices)

    flipped = _fix_orientation(mesh)
    if flipped:
        notes.append(f"flipped {flipped} faces to make the winding consistent")

    T = _canonical_transform(mesh, rotation)
    canonical = T[:3, :3] @ mesh.vertices.T
    vertices_c = np.ascontiguousarray(canonical.T + T[:3, 3])
    faces_c = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    mesh_c = trimesh.Trimesh(vertices=vertices_c, faces=faces_c, process=False, validate=False)

    props, mass_notes = _mass_properties_of(mesh_c, density, canonical=True)
    notes += mass_notes
    to_warn += mass_notes

    digest = _digest(vertices_c, faces_c)
    result = Mesh(
        vertices=vertices_c,
        faces=faces_c,
        T_canonical_from_file=T,
        mass_properties=props,
        watertight=_is_closed(mesh_c),
        name=name,
        digest=digest,
        warnings=tuple(notes),
    )
    for message in to_warn:
        warnings.warn(f"{name}: {message}", UserWarning, stacklevel=2)
    return result


def mass_properties(vertices: Any, faces: Any, density: float = DEFAULT_DENSITY) -> MassProperties:
    """Mass, centre of mass and inertia of a triangle mesh at a uniform density.

    Parameters
    ----------
    vertices : (n, 3) array_like of real
        Vertex positions in metres, in any frame; the results are in that frame.
    faces : (m, 3) array_like of int
        Triangles as indices into ``vertices``.
    density : float, default 600.0
        Density in kg/m^3.

    Returns
    -------
    MassProperties
        ``method="exact"`` for a closed, consistently wound mesh (after merging duplicate
        vertices and fixing the winding; see ``Mesh.watertight``): the signed-volume surface
        integrals. Otherwise, and when closed parts overlap by more than 0.1 % of the volume
        (the integrals would count the overlap twice), ``method="voxel"``.

    Raises
    ------
    MeshError
        Bad arrays, non-finite vertices, or no face left after removing degenerate ones.
    InputError
        ``density`` is not a positive finite number.

    Warns
    -----
    UserWarning
        When the voxel method was used.

    Notes
    -----
    The voxel method lays a grid of cubes with ``largest extent / 128`` sides over the mesh,
    aligned with its oriented bounding box (so the answer does not depend on the frame the
    vertices are given in).
    A voxel is solid when its centre is inside the mesh, judged by rays along the six axis
    directions: inside when at least five of them cross the surface an odd number of times --
    counted for the whole mesh and for each connected part alone, so that overlapping closed
    parts and holes the size of a whole box side are handled. Voxels that the surface passes
    through but that border no inside voxel (open sheets: a backrest modelled as a single
    surface) are solid as well, so **thin-shell surfaces get a thickness of about one voxel**
    (1/128 of the largest extent). Mass, centre of mass and inertia are sums over the solid
    voxels, each a small cube that adds its own inertia ``m pitch^2 / 6`` about every axis.
    Solid regions come out within a few per cent (voxel-centre sampling is unbiased); holes
    that more than one axis ray from a voxel looks through (two missing sides of a box, a
    tube open at both ends) leave that region hollow. It takes about 0.2 s for the reference
    chairs.
    """
    density = _check_positive(density, "density")
    v, f = _check_arrays(vertices, faces, "mass_properties()")
    _check_finite(v, "")
    mesh, _ = _clean(v, f)
    _fix_orientation(mesh)
    props, notes = _mass_properties_of(mesh, density)
    for message in notes:
        warnings.warn(message, UserWarning, stacklevel=2)
    return props


# --------------------------------------------------------------------------------------------
# Reading and validating the source
# --------------------------------------------------------------------------------------------


def _check_positive(value: Any, what: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a positive number, got {value!r}") from None
    if isinstance(value, bool) or not np.isfinite(number) or number <= 0.0:
        raise InputError(f"{what} must be a positive finite number, got {value!r}")
    return number


def _check_rigid(matrix: Any, what: str) -> np.ndarray:
    T = np.asarray(matrix, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"{what} must be a finite (4, 4) homogeneous transform, got shape {T.shape}")
    R = T[:3, :3]
    if not (np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(R), 1.0, atol=1e-9)
            and np.allclose(T[3], [0.0, 0.0, 0.0, 1.0])):
        raise InputError(f"{what} must be a rigid transform (orthonormal rotation with det +1, last row 0 0 0 1)")
    return T


def _read_source(source: Any) -> tuple[np.ndarray, np.ndarray, str, list[str]]:
    """Return float64 vertices, int64 faces, a name and notes, always as new arrays."""
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        loaded = _load_file(path)
        vertices, faces, notes = _geometry_arrays(loaded, f"file {str(path)!r}")
        return vertices, faces, path.stem, notes
    if isinstance(source, (trimesh.Trimesh, trimesh.Scene)):
        vertices, faces, notes = _geometry_arrays(source, f"the {type(source).__name__}")
        return vertices, faces, "mesh", notes
    if isinstance(source, (tuple, list)):
        if len(source) != 2:
            raise MeshError(
                f"a tuple source must be (vertices, faces), got a {type(source).__name__} "
                f"of length {len(source)}"
            )
        vertices, faces = _check_arrays(source[0], source[1], "the (vertices, faces) tuple")
        return vertices, faces, "mesh", []
    raise MeshError(
        f"cannot read a mesh from a {type(source).__name__}: pass a file path (str or os.PathLike) to "
        f"one of {', '.join(SUPPORTED_EXTENSIONS)}, a trimesh.Trimesh, a trimesh.Scene, or a "
        "(vertices, faces) tuple of arrays"
    )


def _load_file(path: Path) -> Any:
    if not path.exists():
        raise MeshError(f"mesh file not found: {str(path)!r} does not exist")
    if not path.is_file():
        raise MeshError(f"mesh path {str(path)!r} is not a file")
    ext = path.suffix.lower()
    if ext not in SUPPORTED_EXTENSIONS:
        raise MeshError(
            f"unsupported mesh file extension {path.suffix!r} for {str(path)!r}: "
            f"use one of {', '.join(SUPPORTED_EXTENSIONS)}"
        )
    try:
        # process=False: intake does its own merging and cleaning, the same for every source.
        return trimesh.load(str(path), file_type=ext[1:], process=False)
    except MeshError:
        raise
    except Exception as exc:
        raise MeshError(
            f"could not read {str(path)!r} as {ext[1:].upper()}: {type(exc).__name__}: {exc}"
        ) from exc


def _geometry_arrays(obj: Any, what: str) -> tuple[np.ndarray, np.ndarray, list[str]]:
    notes: list[str] = []
    if isinstance(obj, trimesh.Scene):
        # dump() returns transformed copies of every instance; the scene itself is untouched.
        parts = obj.dump()
        meshes = [g for g in parts if isinstance(g, trimesh.Trimesh) and len(g.faces) > 0]
        skipped = len(parts) - len(meshes)
        if skipped:
            notes.append(f"ignored {skipped} scene geometries without triangles")
        if len(meshes) > 1:
            notes.append(f"merged {len(meshes)} scene geometries, each placed by its scene-graph transform")
    elif isinstance(obj, trimesh.Trimesh):
        meshes = [obj] if len(obj.faces) > 0 else []
    else:
        meshes = []
    if not meshes:
        kind = type(obj).__name__
        hint = " (it looks like a point cloud)" if isinstance(obj, trimesh.PointCloud) else ""
        raise MeshError(
            f"{what} contains no triangles{hint}: got a {kind}; chairprep needs a triangle mesh "
            "(an empty or unparsable file also ends up here)"
        )
    vertex_blocks, face_blocks, offset = [], [], 0
    for m in meshes:
        v, f = _check_arrays(m.vertices, m.faces, what)
        vertex_blocks.append(v)
        face_blocks.append(f + offset)
        offset += len(v)
    return np.concatenate(vertex_blocks), np.concatenate(face_blocks), notes


def _check_arrays(vertices: Any, faces: Any, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Validate shapes, dtypes and index ranges; return new float64 and int64 arrays."""
    try:
        v = np.asarray(vertices)
    except Exception as exc:  # ragged lists and the like
        raise MeshError(f"{what}: vertices could not be converted to an array: {exc}") from exc
    try:
        f = np.asarray(faces)
    except Exception as exc:
        raise MeshError(f"{what}: faces could not be converted to an array: {exc}") from exc
    if v.dtype.kind not in "fiu":
        raise MeshError(
            f"{what}: vertices must be real numbers (float or int), got dtype {v.dtype}; "
            "pass an (n, 3) float64 array of positions"
        )
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] == 0:
        raise MeshError(f"{what}: vertices must have shape (n, 3) with n >= 1, got shape {v.shape}")
    if f.dtype.kind not in "iu":
        raise MeshError(
            f"{what}: faces must be an integer array of vertex indices, got dtype {f.dtype}; "
            "use faces.astype(np.int64) if the values are whole numbers"
        )
    if f.ndim != 2 or f.shape[1] != 3:
        hint = " (quads or polygons: triangulate them first)" if f.ndim == 2 and f.shape[1] > 3 else ""
        raise MeshError(f"{what}: faces must have shape (m, 3) of triangle indices, got shape {f.shape}{hint}")
    if f.shape[0] == 0:
        raise MeshError(f"{what}: there are no faces; chairprep needs a triangle mesh, not a point cloud")
    lo, hi = int(f.min()), int(f.max())
    if lo < 0 or hi >= v.shape[0]:
        raise MeshError(
            f"{what}: face indices must lie in [0, {v.shape[0] - 1}] for {v.shape[0]} vertices, "
            f"got values from {lo} to {hi}"
        )
    return np.array(v, dtype=np.float64, copy=True), np.array(f, dtype=np.int64, copy=True)


def _check_finite(vertices: np.ndarray, when: str) -> None:
    bad = ~np.all(np.isfinite(vertices), axis=1)
    if bad.any():
        first = int(np.argmax(bad))
        suffix = f" {when}" if when else ""
        raise MeshError(
            f"{int(bad.sum())} of {len(vertices)} vertices are NaN or infinite{suffix} "
            f"(first: index {first}, {vertices[first].tolist()}); every coordinate must be a finite number"
        )


# --------------------------------------------------------------------------------------------
# Cleaning and geometric checks
# --------------------------------------------------------------------------------------------


def _clean(vertices: np.ndarray, faces: np.ndarray) -> tuple[trimesh.Trimesh, list[str]]:
    """Merge duplicate vertices, drop degenerate and duplicate faces and unused vertices."""
    notes: list[str] = []
    # A fresh mesh with positions only: normals or UVs on the source would stop merging.
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False, validate=False)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    n0 = len(mesh.faces)
    keep = mesh.nondegenerate_faces()
    mesh.update_faces(keep)
    n_degenerate = n0 - len(mesh.faces)
    if len(mesh.faces):
        mesh.update_faces(_first_of_duplicates(mesh.faces))
    n_duplicate = n0 - n_degenerate - len(mesh.faces)
    if len(mesh.faces) == 0:
        raise MeshError(
            f"the mesh has no usable faces: all {n0} are zero-area or duplicates "
            f"({n_degenerate} zero-area, {n_duplicate} duplicate); it needs triangles that enclose a volume"
        )
    mesh.remove_unreferenced_vertices()
    if n_degenerate:
        notes.append(f"removed {n_degenerate} zero-area faces")
    if n_duplicate:
        notes.append(f"removed {n_duplicate} duplicate faces")
    return mesh, notes


def _first_of_duplicates(faces: np.ndarray) -> np.ndarray:
    """Mask keeping the first of faces with the same corners in the same cyclic order.

    Faces with the same corners in the opposite order are kept: where two closed parts touch
    along a face they are the two sides of that face, and removing either would open a part.
    """
    faces = np.asarray(faces, dtype=np.int64)
    # Roll every face so that its smallest index comes first; the cyclic order is kept.
    start = np.argmin(faces, axis=1)
    rows = np.arange(len(faces))[:, None]
    rolled = faces[rows, (start[:, None] + np.arange(3)) % 3]
    _, first = np.unique(rolled, axis=0, return_index=True)
    keep = np.zeros(len(faces), dtype=bool)
    keep[first] = True
    return keep


def _check_not_flat(vertices: np.ndarray) -> None:
    centred = vertices - vertices.mean(axis=0)
    # Principal axes: the thinnest direction of the point set, whatever its pose.
    _, axes = np.linalg.eigh(centred.T @ centred)
    spans = np.ptp(centred @ axes, axis=0)  # ascending variance, so roughly ascending span
    spans = np.sort(spans)
    largest = spans[2]
    if largest == 0.0:
        raise MeshError("all vertices are at the same point; the mesh has no size")
    if spans[1] <= _FLAT_FRACTION * largest:
        raise MeshError(
            f"all vertices lie on a line ({largest:.4g} m long): a mesh must enclose a volume "
            "to be simulated as a rigid body"
        )
    if spans[0] <= _FLAT_FRACTION * largest:
        raise MeshError(
            f"all vertices lie in one plane (thickness {spans[0]:.3g} m across {largest:.4g} m), "
            "so the oriented bounding box has zero volume: a flat surface cannot be simulated "
            "as a rigid body; give it a thickness (extrude or solidify it) or load the whole object"
        )


def _check_size(largest: float, scale: float, min_extent: float, max_extent: float) -> None:
    if min_extent <= largest <= max_extent:
        return
    if largest > max_extent:
        message = f"the largest extent is {largest:.4g} m, above max_extent={max_extent:g} m."
        options = []
        for factor, unit in ((0.01, "centimetres"), (0.001, "millimetres")):
            size = largest * factor
            if min_extent <= size <= max_extent:
                # A chair-sized result (0.3-3 m) is the more likely reading of the file's units.
                plausible = 0.3 <= size <= 3.0
                text = f"in {unit}, pass scale={scale * factor:g} (largest extent {size:.4g} m)"
                options.append((not plausible, text))
        if options:
            options.sort(key=lambda o: o[0])
            message += " If the file is " + "; if it is ".join(text for _, text in options) + "."
        else:
            message += f" Pass a scale that converts the file's units to metres (currently scale={scale:g})."
        raise MeshError(message)
    needed = 1.0 / largest
    raise MeshError(
        f"the largest extent is {largest:.4g} m, below min_extent={min_extent:g} m. If the file is not "
        f"in metres pass a scale that converts it (scale={scale * needed:.3g} would make it 1 m); "
        "if the object really is this small, lower min_extent"
    )


def _face_labels(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Part label of every face: faces sharing a vertex, directly or through others, are one part."""
    faces = np.asarray(faces, dtype=np.int64)
    edges = faces[:, [0, 1, 1, 2]].reshape(-1, 2)
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n_vertices, n_vertices))
    vertex_labels = connected_components(graph, directed=False)[1]
    # Renumber in order of first appearance so that labels do not depend on unused vertices.
    _, first, inverse = np.unique(vertex_labels[faces[:, 0]], return_index=True, return_inverse=True)
    rank = np.argsort(np.argsort(first))
    return rank[inverse.ravel()]


def _face_components(mesh: trimesh.Trimesh, by_edges: bool = False) -> list[np.ndarray]:
    """Face indices of each part, ordered by first face.

    By default parts are joined through shared vertices (see :func:`_face_labels`), which is
    what a user calls a separate part. With ``by_edges`` they are joined only through edges
    shared by exactly two faces, the finer split the voxel fill wants: it tells the sides of two
    boxes stacked on a shared face apart, and each such open side is still filled by the
    five-of-six ray rule.
    """
    if by_edges:
        n = len(mesh.faces)
        adjacency = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
        graph = coo_matrix((np.ones(len(adjacency)), (adjacency[:, 0], adjacency[:, 1])), shape=(n, n))
        labels = connected_components(graph, directed=False)[1]
    else:
        labels = _face_labels(mesh.faces, len(mesh.vertices))
    order = np.argsort(labels, kind="stable")
    bounds = np.flatnonzero(np.diff(labels[order])) + 1
    return np.split(order, bounds)


def _unbalanced_faces(faces: np.ndarray) -> np.ndarray:
    """Mask of faces with an edge not traversed equally often in both directions.

    A surface without such faces is closed and consistently oriented -- the condition for the
    divergence theorem, so for exact volume integrals. Unlike trimesh's ``is_watertight`` it
    accepts edges shared by four faces, as where two closed parts touch along an edge or face.
    """
    faces = np.asarray(faces, dtype=np.int64)
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    forward = directed[:, 0] < directed[:, 1]
    undirected = np.sort(directed, axis=1)
    _, inverse = np.unique(undirected, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    balance = np.bincount(inverse, weights=np.where(forward, 1.0, -1.0))
    return np.any((balance[inverse] != 0.0).reshape(-1, 3), axis=1)


def _is_closed(mesh: trimesh.Trimesh) -> bool:
    return not bool(_unbalanced_faces(mesh.faces).any())


def _object_groups(mesh: trimesh.Trimesh, largest: float) -> tuple[list[np.ndarray], np.ndarray, float]:
    """The mesh's parts (face indices), the group each belongs to (parts closer than the link
    threshold, 2% of ``largest``, form one object) and that threshold, metres."""
    parts = _face_components(mesh)
    threshold = _LINK_FRACTION * largest
    if len(parts) == 1:
        return parts, np.zeros(1, dtype=np.int64), threshold
    # Sample spacing a quarter of the threshold: a sampled distance overestimates the surface
    # distance by well under the threshold, so parts that touch are always linked.
    spacing = threshold / 4.0
    vertices, faces = mesh.vertices, mesh.faces
    lows = np.array([vertices[faces[p]].reshape(-1, 3).min(axis=0) for p in parts])
    highs = np.array([vertices[faces[p]].reshape(-1, 3).max(axis=0) for p in parts])
    pairs = _aabb_pairs(lows, highs, threshold)

    samples: dict[int, np.ndarray] = {}
    trees: dict[int, cKDTree] = {}

    def points_of(i: int) -> np.ndarray:
        if i not in samples:
            samples[i] = _surface_samples(vertices, faces[parts[i]], spacing, _MAX_LINK_SAMPLES_PER_PART)
        return samples[i]

    links = []
    for i, j in pairs:
        a, b = (i, j) if len(points_of(i)) >= len(points_of(j)) else (j, i)
        if a not in trees:
            trees[a] = cKDTree(points_of(a))
        distances, _ = trees[a].query(points_of(b), k=1, distance_upper_bound=threshold)
        if np.isfinite(distances).any():
            links.append((i, j))

    n = len(parts)
    if links:
        rows, cols = np.array(links).T
        graph = coo_matrix((np.ones(len(links)), (rows, cols)), shape=(n, n))
    else:
        graph = coo_matrix((n, n))
    return parts, connected_components(graph, directed=False)[1], threshold


def _check_single_object(mesh: trimesh.Trimesh, largest: float) -> list[str]:
    parts, labels, threshold = _object_groups(mesh, largest)
    n, n_groups = len(parts), int(labels.max()) + 1
    if n == 1:
        return []
    if n_groups == 1:
        return [f"merged {n} touching parts into one rigid object"]
    vertices, faces = mesh.vertices, mesh.faces
    groups = []
    for g in range(n_groups):
        members = np.nonzero(labels == g)[0]
        face_idx = np.concatenate([parts[k] for k in members])
        pts = vertices[faces[face_idx]].reshape(-1, 3)
        centre = (pts.min(axis=0) + pts.max(axis=0)) / 2.0
        groups.append((len(face_idx), centre))
    groups.sort(key=lambda item: -item[0])
    listed = ", ".join(
        f"{count} faces around ({c[0]:.3g}, {c[1]:.3g}, {c[2]:.3g}) m" for count, c in groups[:5]
    )
    more = f" and {len(groups) - 5} more" if len(groups) > 5 else ""
    raise MeshError(
        f"the mesh holds {n_groups} separate objects (groups of parts farther than {threshold:.3g} m, "
        f"2% of the {largest:.3g} m largest extent, from each other): {listed}{more}. "
        "chairprep treats one mesh as one rigid object: load each object on its own, or remove the stray parts"
    )


def _aabb_pairs(lows: np.ndarray, highs: np.ndarray, gap: float) -> list[tuple[int, int]]:
    """Index pairs (i < j) of boxes whose distance is at most ``gap``."""
    n = len(lows)
    pairs: list[tuple[int, int]] = []
    if n > 2000:
        # An r-tree keeps thousands of scan fragments from turning into an n^2 table.
        tree = trimesh.util.bounds_tree(np.hstack([lows - gap / 2, highs + gap / 2]))
        for i in range(n):
            box = np.hstack([lows[i] - gap / 2, highs[i] + gap / 2])
            pairs.extend((i, j) for j in sorted(tree.intersection(box.tolist())) if j > i)
        return pairs
    for i in range(n - 1):
        separation = np.maximum(lows[i + 1:] - highs[i], lows[i] - highs[i + 1:])
        distance = np.linalg.norm(np.maximum(separation, 0.0), axis=1)
        pairs.extend((i, i + 1 + int(k)) for k in np.nonzero(distance <= gap)[0])
    return pairs


def _decimate(mesh: trimesh.Trimesh, max_faces: int) -> tuple[trimesh.Trimesh, str]:
    n0 = len(mesh.faces)
    target = max_faces
    simplified = mesh
    for _ in range(4):
        simplified = mesh.simplify_quadric_decimation(face_count=target)
        simplified, _notes = _clean(np.asarray(simplified.vertices), np.asarray(simplified.faces))
        if len(simplified.faces) <= max_faces:
            break
        # The decimator treats the count as a target, not a bound: aim lower and retry.
        target = max(4, target - (len(simplified.faces) - max_faces) - max_faces // 100)
    if len(simplified.faces) > max_faces:
        raise MeshError(f"could not simplify the mesh from {n0} to at most {max_faces} faces")
    return simplified, (
        f"simplified from {n0} to {len(simplified.faces)} faces with quadric decimation "
        f"(max_faces={max_faces})"
    )


def _fix_orientation(mesh: trimesh.Trimesh) -> int:
    """Make the winding consistent within every part and outward on closed parts, in place.

    Returns the number of faces flipped. (``trimesh.repair.fix_normals`` does the same with a
    Python loop per face, which takes seconds on the meshes ``max_faces`` allows.)
    """
    faces = np.array(mesh.faces, dtype=np.int64)
    n = len(faces)
    flip = np.zeros(n, dtype=bool)
    adjacency = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    if len(adjacency):
        shared = np.asarray(mesh.face_adjacency_edges, dtype=np.int64).reshape(-1, 2)

        def runs_forward(face_index: np.ndarray) -> np.ndarray:
            corners = faces[face_index]
            ia = np.argmax(corners == shared[:, :1], axis=1)
            ib = np.argmax(corners == shared[:, 1:], axis=1)
            return (ib - ia) % 3 == 1

        # Two faces agree when they run along their shared edge in opposite directions.
        disagree = runs_forward(adjacency[:, 0]) == runs_forward(adjacency[:, 1])
        graph = coo_matrix(
            (np.ones(len(adjacency)), (adjacency[:, 0], adjacency[:, 1])), shape=(n, n)
        )
        _, labels = connected_components(graph, directed=False)
        roots = np.unique(labels, return_index=True)[1]
        # A virtual root joined to one face of every part lets one BFS cover the whole mesh;
        # data holds parity + 1 so that "agree" is not dropped as a sparse zero.
        rows = np.concatenate([adjacency[:, 0], adjacency[:, 1], np.full(len(roots), n)])
        cols = np.concatenate([adjacency[:, 1], adjacency[:, 0], roots])
        data = np.concatenate([disagree + 1.0, disagree + 1.0, np.ones(len(roots))])
        tree = coo_matrix((data, (rows, cols)), shape=(n + 1, n + 1)).tocsr()
        tree.sum_duplicates()
        order, predecessors = breadth_first_order(tree, n, directed=True, return_predecessors=True)
        order = order[1:]
        parents = predecessors[order]
        parity = (np.asarray(tree[parents, order]).ravel() - 1.0) > 0.5
        state_list = [False] * (n + 1)
        for node, parent, odd in zip(order.tolist(), parents.tolist(), parity.tolist()):
            state_list[node] = state_list[parent] ^ odd
        flip = np.array(state_list[:n], dtype=bool)
        faces[flip] = faces[flip][:, ::-1]

    # Closed parts with negative signed volume are inside out: turn them over.
    labels = _face_labels(faces, len(mesh.vertices))
    n_parts = int(labels.max()) + 1
    open_part = np.bincount(labels, weights=_unbalanced_faces(faces), minlength=n_parts) > 0
    tri = mesh.vertices[faces]
    tri = tri - tri.reshape(-1, 3).mean(axis=0)  # centred, so the volume sum does not cancel badly
    signed = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6.0
    volume = np.bincount(labels, weights=signed, minlength=n_parts)
    inverted = (~open_part & (volume < 0.0))[labels]
    faces[inverted] = faces[inverted][:, ::-1]
    flip ^= inverted

    if flip.any():
        mesh.faces = faces
    return int(np.count_nonzero(flip))


# --------------------------------------------------------------------------------------------
# Canonical frame
# --------------------------------------------------------------------------------------------


def _obb_rotation(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation R (det +1) whose rows are the OBB axes, and the OBB extents along them."""
    points = vertices
    try:
        candidates = points
        if len(candidates) > _MAX_OBB_POINTS:
            # Qhull takes seconds on 10^5 hull points (a fine scan of a round object); the
            # rotation found from a strided subset is as good, and the box is fitted to all.
            candidates = candidates[:: int(np.ceil(len(candidates) / _MAX_OBB_POINTS))]
        hull_vertices = candidates[ConvexHull(candidates).vertices]
        if len(hull_vertices) > _MAX_OBB_HULL_VERTICES:
            # The search costs (hull faces)^2; an evenly strided subset of the hull's vertices
            # finds nearly the same rotation in a fraction of the time.
            stride = int(np.ceil(len(hull_vertices) / _MAX_OBB_HULL_VERTICES))
            order = np.lexsort(hull_vertices.T[::-1])
            hull_vertices = hull_vertices[order[::stride]]
        with np.errstate(all="ignore"):
            to_origin, _ = trimesh.bounds.oriented_bounds(hull_vertices, angle_digits=2, ordered=False)
        R = np.asarray(to_origin[:3, :3], dtype=np.float64)
        if not np.all(np.isfinite(R)):
            raise ValueError("non-finite OBB rotation")
    except (QhullError, ValueError, np.linalg.LinAlgError):
        # Qhull fails on nearly flat input; principal axes are a valid, if looser, box.
        centred = points - points.mean(axis=0)
        _, axes = np.linalg.eigh(centred.T @ centred)
        R = axes.T.copy()
    # Re-orthonormalise: the product of trimesh's rotations drifts by ~1e-16 per step.
    u, _, vt = np.linalg.svd(R)
    R = u @ vt
    if np.linalg.det(R) < 0:
        R[2] *= -1.0
    extents = np.ptp(points @ R.T, axis=0)
    return R, extents


def _canonical_transform(mesh: trimesh.Trimesh, rotation: np.ndarray) -> np.ndarray:
    """The 4x4 T_canonical_from_file: OBB axes ordered by ascending extent, signs fixed, centred."""
    vertices = mesh.vertices
    R = rotation.copy()
    extents = np.ptp(vertices @ R.T, axis=0)
    # Stable sort: equal extents keep the OBB's own order, so ties resolve the same every time.
    R = R[np.argsort(extents, kind="stable")]
    extents = np.ptp(vertices @ R.T, axis=0)

    # Signs: put the surface's area-weighted centroid on the positive side of the two most
    # asymmetric axes (third moment where the centroid is central), the third axis follows from
    # det = +1. This makes the frame independent of the object's pose in the file.
    local = vertices @ R.T
    centre = (local.min(axis=0) + local.max(axis=0)) / 2.0
    tri = local[mesh.faces] - centre
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1) / 2.0
    centroid = tri.mean(axis=1)
    total = area.sum()
    scale = np.where(extents > 0, extents, 1.0)
    first = (area @ centroid) / total / scale
    third = (area @ (centroid / scale) ** 3) / total
    stat = np.where(np.abs(first) > 1e-6, first, third)
    rank = np.argsort(-np.abs(stat), kind="stable")
    signs = np.ones(3)
    for axis in rank[:2]:
        signs[axis] = -1.0 if stat[axis] < 0 else 1.0
    signs[rank[2]] = np.sign(np.linalg.det(R)) * signs[rank[0]] * signs[rank[1]]
    R = signs[:, None] * R

    local = vertices @ R.T
    centre = (local.min(axis=0) + local.max(axis=0)) / 2.0
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = -centre
    return T


def _digest(vertices: np.ndarray, faces: np.ndarray) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(faces, dtype="<i8").tobytes())
    return h.hexdigest()


# --------------------------------------------------------------------------------------------
# Mass properties
# --------------------------------------------------------------------------------------------


def _mass_properties_of(
    mesh: trimesh.Trimesh, density: float, canonical: bool = False
) -> tuple[MassProperties, list[str]]:
    """Exact integrals for a closed mesh, voxel fill otherwise; returns (properties, notes).

    ``canonical`` says the mesh is already in its OBB frame, so the voxel grid needs no rotation.
    """
    if _is_closed(mesh):
        with np.errstate(all="ignore"):
            exact = trimesh.triangles.mass_properties(mesh.triangles, density=density)
        volume = float(exact.volume)
        if np.isfinite(volume) and volume > 0.0 and np.all(np.isfinite(exact.inertia)):
            overlap = _closed_part_overlap(mesh)
            if overlap <= _OVERLAP_FRACTION * volume:
                return MassProperties(
                    mass=density * volume,
                    center_of_mass=np.asarray(exact.center_mass, dtype=np.float64),
                    inertia=np.asarray(exact.inertia, dtype=np.float64),
                    volume=volume,
                    density=density,
                    method="exact",
                ), []
            props, pitch, count = _voxel_mass_properties(mesh, density, canonical)
            return props, [
                f"closed parts overlap by about {overlap:.3g} m^3, which exact integrals would count "
                f"twice: mass properties come from a voxel fill of their union (pitch {pitch:.3g} m, "
                f"{count} voxels)"
            ]
        reason = "is closed but encloses no positive volume"
    else:
        reason = "is not watertight"
    props, pitch, count = _voxel_mass_properties(mesh, density, canonical)
    return props, [
        f"mesh {reason}: mass properties come from a voxel fill (pitch {pitch:.3g} m, "
        f"{count} voxels); thin open surfaces count as about one voxel thick"
    ]


def _closed_part_overlap(mesh: trimesh.Trimesh) -> float:
    """Volume (m^3, voxel estimate) inside two or more closed parts; 0 when parts cannot overlap."""
    parts = _face_components(mesh, by_edges=True)
    if len(parts) < 2:
        return 0.0
    tri = mesh.triangles
    lows = np.array([tri[p].reshape(-1, 3).min(axis=0) for p in parts])
    highs = np.array([tri[p].reshape(-1, 3).max(axis=0) for p in parts])
    # Only parts whose boxes overlap with positive volume can share interior; boxes that merely
    # touch (parts stacked on a shared face) cannot.
    candidates = set()
    for i, j in _aabb_pairs(lows, highs, 0.0):
        if np.all(np.minimum(highs[i], highs[j]) > np.maximum(lows[i], lows[j])):
            candidates.update((i, j))
    if not candidates:
        return 0.0
    grid = _Grid.around(tri)
    count = np.zeros(grid.dims, dtype=np.uint16)
    for k in sorted(candidates):
        p = parts[k]
        lo, hi = grid.sub_box(tri[p])
        inside = _odd_ray_count(tri[p], grid, lo, hi) >= 6
        count[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] += inside
    return float(np.count_nonzero(count >= 2)) * grid.pitch**3


class _Grid:
    """A regular voxel grid: voxel (i, j, k) is centred at ``origin + ((i, j, k) + 0.5) * pitch``."""

    def __init__(self, origin: np.ndarray, pitch: float, dims: np.ndarray) -> None:
        self.origin = origin
        self.pitch = pitch
        self.dims = dims

    @classmethod
    def around(cls, triangles: np.ndarray) -> _Grid:
        points = triangles.reshape(-1, 3)
        low, high = points.min(axis=0), points.max(axis=0)
        pitch = float((high - low).max()) / _VOXELS_PER_EXTENT
        origin = low - (2.0 - _GRID_JITTER) * pitch
        dims = np.floor((high - origin) / pitch).astype(np.int64) + 3
        return cls(origin, pitch, dims)

    def sub_box(self, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        points = triangles.reshape(-1, 3)
        lo = np.floor((points.min(axis=0) - self.origin) / self.pitch).astype(np.int64)
        hi = np.floor((points.max(axis=0) - self.origin) / self.pitch).astype(np.int64) + 1
        return np.maximum(lo, 0), np.minimum(hi, self.dims)


def _voxel_mass_properties(
    mesh: trimesh.Trimesh, density: float, canonical: bool
) -> tuple[MassProperties, float, int]:
    if not canonical:
        # The six-ray rule tolerates a hole that one axis ray looks through; a box side is such
        # a hole only when the box is aligned with the grid, so fill in the OBB frame.
        R, _ = _obb_rotation(mesh.vertices)
        local = trimesh.Trimesh(mesh.vertices @ R.T, mesh.faces, process=False, validate=False)
        props, pitch, count = _voxel_mass_properties(local, density, canonical=True)
        return MassProperties(
            mass=props.mass,
            center_of_mass=R.T @ props.center_of_mass,
            inertia=R.T @ props.inertia @ R,
            volume=props.volume,
            density=props.density,
            method=props.method,
        ), pitch, count
    tri = mesh.triangles
    grid = _Grid.around(tri)
    p = grid.pitch
    full = (np.zeros(3, dtype=np.int64), grid.dims)

    inside = _odd_ray_count(tri, grid, *full) >= _MIN_ODD_RAYS
    parts = _face_components(mesh, by_edges=True)
    if len(parts) > 1:
        # Rays through a point inside one part may also cross another, open part and lose their
        # parity; each part judged on its own keeps overlapping and stacked parts solid.
        for part in parts:
            lo, hi = grid.sub_box(tri[part])
            if np.any(hi - lo < 1):
                continue
            sub = _odd_ray_count(tri[part], grid, lo, hi) >= _MIN_ODD_RAYS
            inside[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] |= sub

    surface = np.zeros(grid.dims, dtype=bool)
    for points in _surface_sample_chunks(mesh.vertices, mesh.faces, p / 2.0, _MAX_VOXEL_SAMPLES):
        idx = np.floor((points - grid.origin) / p).astype(np.int64)
        idx = np.clip(idx, 0, grid.dims - 1)
        surface[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    # Surface voxels next to inside ones bound a solid and are already judged by their centre;
    # the rest are open sheets, given one voxel of thickness.
    near = ndimage.binary_dilation(inside, structure=np.ones((3, 3, 3), dtype=bool))
    solid = inside | (surface & ~near)

    idx = np.argwhere(solid)
    count = len(idx)
    if count == 0:  # cannot happen for a mesh with faces, but never divide by zero
        raise MeshError("the voxel fill of the mesh is empty; it is too small or too thin to have mass")
    centres = grid.origin + (idx + 0.5) * p
    voxel_mass = density * p**3
    com = centres.mean(axis=0)
    r = centres - com
    second = r.T @ r  # sum of r r^T over voxels, m^2
    inertia = voxel_mass * (np.trace(second) * np.eye(3) - second)
    inertia += np.eye(3) * (count * voxel_mass * p**2 / 6.0)
    volume = count * p**3
    props = MassProperties(
        mass=density * volume,
        center_of_mass=com,
        inertia=(inertia + inertia.T) / 2.0,
        volume=volume,
        density=density,
        method="voxel",
    )
    return props, p, count


def _odd_ray_count(triangles: np.ndarray, grid: _Grid, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """For each voxel of the sub-grid [lo, hi), how many of its 6 axis rays cross the triangles
    an odd number of times. Returns a uint8 array of shape hi - lo."""
    sub = (hi - lo).astype(np.int64)
    odd = np.zeros(tuple(sub), dtype=np.uint8)
    # Coordinates in voxel units, voxel centre k at coordinate k.
    g = (triangles - (grid.origin + lo * grid.pitch)) / grid.pitch - 0.5
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        n_u, n_v, n_a = int(sub[u]), int(sub[v]), int(sub[axis])
        au, bu, cu = g[:, 0, u], g[:, 1, u], g[:, 2, u]
        av, bv, cv = g[:, 0, v], g[:, 1, v], g[:, 2, v]
        ad, bd, cd = g[:, 0, axis], g[:, 1, axis], g[:, 2, axis]
        det = (bu - au) * (cv - av) - (bv - av) * (cu - au)
        umin = np.maximum(np.ceil(np.minimum(np.minimum(au, bu), cu)), 0).astype(np.int64)
        umax = np.minimum(np.floor(np.maximum(np.maximum(au, bu), cu)), n_u - 1).astype(np.int64)
        vmin = np.maximum(np.ceil(np.minimum(np.minimum(av, bv), cv)), 0).astype(np.int64)
        vmax = np.minimum(np.floor(np.maximum(np.maximum(av, bv), cv)), n_v - 1).astype(np.int64)
        cu_n = np.maximum(umax - umin + 1, 0)
        cv_n = np.maximum(vmax - vmin + 1, 0)
        # Triangles seen edge-on along the ray have no crossing that is not a graze.
        cells = np.where(np.abs(det) > 1e-12, cu_n * cv_n, 0)
        histogram = np.zeros(n_u * n_v * (n_a + 1), dtype=np.int64)
        for chunk in _chunks_by_weight(cells):
            f = chunk[cells[chunk] > 0]
            if len(f) == 0:
                continue
            counts = cells[f]
            rep = np.repeat(f, counts)
            offset = np.arange(len(rep)) - np.repeat(np.cumsum(counts) - counts, counts)
            width = cv_n[rep]
            iu = umin[rep] + offset // width
            iv = vmin[rep] + offset % width
            d = det[rep]
            l1 = ((bu[rep] - iu) * (cv[rep] - iv) - (bv[rep] - iv) * (cu[rep] - iu)) / d
            l2 = ((cu[rep] - iu) * (av[rep] - iv) - (cv[rep] - iv) * (au[rep] - iu)) / d
            l3 = 1.0 - l1 - l2
            hit = (l1 >= 0.0) & (l2 >= 0.0) & (l3 >= 0.0)
            rep, iu, iv = rep[hit], iu[hit], iv[hit]
            depth = l1[hit] * ad[rep] + l2[hit] * bd[rep] + l3[hit] * cd[rep]
            # The crossing lies below the centres of voxels m, m+1, ... of its column.
            m = np.clip(np.floor(depth).astype(np.int64) + 1, 0, n_a)
            histogram += np.bincount((iu * n_v + iv) * (n_a + 1) + m, minlength=histogram.size)
        histogram = histogram.reshape(n_u, n_v, n_a + 1)
        below = np.cumsum(histogram, axis=2)[:, :, :n_a]
        above = histogram.sum(axis=2, keepdims=True) - below
        parity = (below & 1).astype(np.uint8) + (above & 1).astype(np.uint8)
        odd += parity.transpose(np.argsort([u, v, axis]))
    return odd


def _chunks_by_weight(weights: np.ndarray, budget: int = _CHUNK) -> list[np.ndarray]:
    """Split indices 0..n-1 into consecutive runs whose weights sum to about ``budget``."""
    if len(weights) == 0:
        return []
    cumulative = np.cumsum(weights)
    bins = cumulative // max(budget, 1)
    edges = np.flatnonzero(np.diff(bins)) + 1
    return np.split(np.arange(len(weights)), edges)


def _expanded_runs(counts: np.ndarray):
    """For chunks of items with ``counts[k]`` samples each: ``(rep, local)`` arrays, one entry per
    sample, the item index and the sample's index within its item (0-based)."""
    for chunk in _chunks_by_weight(counts):
        c = counts[chunk]
        keep = c > 0
        chunk, c = chunk[keep], c[keep]
        if len(chunk) == 0:
            continue
        rep = np.repeat(chunk, c)
        yield rep, np.arange(len(rep)) - np.repeat(np.cumsum(c) - c, c)


def _surface_samples(vertices: np.ndarray, faces: np.ndarray, spacing: float, budget: int) -> np.ndarray:
    return np.concatenate(list(_surface_sample_chunks(vertices, faces, spacing, budget)))


def _surface_sample_chunks(vertices: np.ndarray, faces: np.ndarray, spacing: float, budget: int):
    """Yield arrays of points on the triangles, no farther than about ``spacing`` apart.

    Vertices, points along every edge, and a grid inside every triangle taller than ``spacing``.
    Deterministic. If more than ``budget`` points would be needed the spacing is widened.
    """
    faces = np.asarray(faces)
    used = np.unique(faces)
    edges = np.unique(np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
    tri = vertices[faces]
    lengths = np.linalg.norm(tri[:, [1, 2, 0]] - tri, axis=2)  # edge k runs from vertex k to k+1
    longest = np.argmax(lengths, axis=1)
    rows = np.arange(len(tri))
    origin = tri[rows, (longest + 2) % 3]  # the vertex opposite the longest edge
    e1 = tri[rows, longest] - origin
    e2 = tri[rows, (longest + 1) % 3] - origin
    area2 = np.linalg.norm(np.cross(e1, e2), axis=1)
    height = area2 / np.maximum(lengths.max(axis=1), 1e-300)
    edge_len = np.linalg.norm(vertices[edges[:, 1]] - vertices[edges[:, 0]], axis=1)
    len1, len2 = np.linalg.norm(e1, axis=1), np.linalg.norm(e2, axis=1)

    def counts(s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        n_edge = np.ceil(edge_len / s).astype(np.int64)
        tall = height > s
        n1 = np.where(tall, np.ceil(len1 / s), 1).astype(np.int64)
        n2 = np.where(tall, np.ceil(len2 / s), 1).astype(np.int64)
        return n_edge, n1, n2, (n1 - 1) * (n2 - 1)

    s = spacing
    n_edge, n1, n2, n_inner = counts(s)
    total = len(used) + int((n_edge - 1).sum()) + int(n_inner.sum())
    if total > budget:
        s = spacing * float(np.sqrt(total / budget)) * 1.01
        n_edge, n1, n2, n_inner = counts(s)

    yield vertices[used]
    for rep, local in _expanded_runs(n_edge - 1):
        t = ((local + 1) / n_edge[rep])[:, None]
        a, b = vertices[edges[rep, 0]], vertices[edges[rep, 1]]
        yield a + t * (b - a)
    for rep, local in _expanded_runs(n_inner):
        width = n2[rep] - 1
        i = local // width + 1
        j = local % width + 1
        a = i / n1[rep]
        b = j / n2[rep]
        inner = a + b < 1.0
        rep, a, b = rep[inner], a[inner], b[inner]
        yield origin[rep] + a[:, None] * e1[rep] + b[:, None] * e2[rep]
