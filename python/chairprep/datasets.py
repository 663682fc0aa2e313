"""Evaluation datasets: a documented folder format for objects with ground-truth upright poses.

A dataset is a folder of mesh files and a ``manifest.json`` that says, for every object, whether
it is a chair and how it stands upright. :func:`load` reads and validates one;
:func:`write` writes one from objects in memory, :func:`write_generated` from the seeded generator
of :mod:`chairprep.objects.generate`.
Users evaluate the imagination on their own objects by writing such a folder by hand.

Conventions
-----------
Units are metres. World z is up and the table is the plane z = 0. A mesh's *file frame* is the
frame of the coordinates in its file; nothing about its orientation or origin is assumed.

The upright pose
    ``rotation`` R (3 x 3, row-major lists) maps vectors of the mesh file frame to the world such
    that the object stands upright -- in its functional pose, for a chair on its legs with the
    seat up -- on the table. ``height`` is the height in metres above the table of the mesh
    file's own origin in that pose: the world pose of the file frame is ``(R, [x, y, height])``
    for any x, y. When ``height`` is omitted it is computed by the *lowest-vertex rule*,
    ``height = -min_v (R v)_z`` over the mesh vertices v (the object resting on its lowest
    point). This is the reference point that :func:`chairprep.imagine_stable_poses` reports as
    ``StablePose.height``, so an imagined pose ``(p.rotation, p.height)`` can be checked directly
    with :meth:`DatasetObject.functional_pose_correct`.

Layout 1: a folder with ``manifest.json``
-----------------------------------------
::

    my_dataset/
        manifest.json
        meshes/four_leg_chair_s0.obj
        meshes/box_s0.obj
        annotations/chair_0890_annotation.csv     (optional, see "annotation" below)

``manifest.json`` (UTF-8 JSON; every path in it is relative to the dataset folder, uses ``/``,
and may not be absolute or contain ``..``)::

    {
      "format": "chairprep-dataset",          // required, exactly this string
      "version": 1,                           // required, the integer 1
      "name": "my_dataset",                   // optional, defaults to the folder's name
      "description": "...",                   // optional, free text
      "metadata": {...},                      // optional, any JSON object
      "objects": [                            // required, a list (may be empty)
        {
          "name": "four_leg_chair_s0",        // required, unique non-empty string
          "mesh": "meshes/four_leg_chair_s0.obj",  // required: OBJ, STL, PLY, OFF, GLB or GLTF, metres
          "label": "chair",                   // required, "chair" or "non_chair"
          "upright": {                        // the upright pose (see above):
            "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],   // required in "upright"
            "height": 0.0                     // optional, metres; lowest-vertex rule if absent
          },
          // ... or, instead of "upright", the authors' per-object annotation CSV:
          // "annotation": "annotations/four_leg_chair_s0_annotation.csv",
          "kind": "four_leg_chair",           // optional string or null
          "handles": [                        // optional list, in the mesh file frame
            {"rotation": [[...], [...], [...]],   // required, 3 x 3 rotation
             "position": [x, y, z],               // required, metres
             "size": [sx, sy, sz],                // required, metres, positive
             "tag_size": 0.04,                    // optional, metres, positive, or null
             "tag_id": 3}                         // optional non-negative integer or null
          ],
          "metadata": {...}                   // optional, any JSON object
        }
      ]
    }

Every chair needs an upright pose (``"upright"`` or ``"annotation"``, not both); for a non-chair
it is optional (a box has an upright pose, a ball has none). Unknown keys are errors, so that a
misspelt ``"uprigth"`` does not silently drop a ground truth.

The annotation CSV is the format of the reference chairs of Wu, Misra and Chirikjian (ICRA 2020,
``shared/data/README.md``): four rows of three comma-separated numbers. Rows 2-4 are the rotation
R, row-major. Row 1 is a position of which only z is meaningful, and it is the height of the
*centre of mass* of the authors' URDF model, not of the mesh origin; it is therefore not used as
the height (it is kept as ``metadata["annotated_com_height"]``) and the height comes from the
lowest-vertex rule.

Layout 2: a folder of annotated chairs, no manifest
---------------------------------------------------
A folder laid out like the reference chairs, ``shared/data/calibration/``::

    calibration/
        chair_0890/chair_0890.obj
        chair_0890/chair_0890_annotation.csv
        chair_0890/chair_0890_vhacd.obj     (ignored, as is any other file)
        chair_0890/chair_0890.urdf          (ignored)
        chair_0891/...

Every subfolder ``NAME/`` (except hidden ones, starting with ``.`` or ``_``) must hold
``NAME.obj`` and ``NAME_annotation.csv``; each becomes a chair named ``NAME`` whose upright pose
is read from the CSV as above. The dataset's name is the folder's name.

Errors
------
:func:`load` validates everything up front and raises :class:`chairprep.errors.InputError` with
a message naming the object and field at fault: a missing folder, missing or malformed JSON, a
wrong ``format`` or unsupported ``version``, missing or unknown keys, duplicate names, an unknown
label, a missing mesh file or one with an unsupported extension, a path escaping the dataset
folder, a rotation that is not a proper 3 x 3 rotation, a NaN or infinite number, a chair without
an upright pose, a malformed annotation CSV.
"""

from __future__ import annotations

import json
import numbers
import operator
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from types import SimpleNamespace
from typing import Iterator, Mapping

import numpy as np
import trimesh

from .errors import InputError
from .mesh import SUPPORTED_EXTENSIONS
from .poses import as_rotation
from .poses import functional_pose_correct as _functional_pose_correct

__all__ = ["FORMAT", "VERSION", "LABELS", "Handle", "DatasetObject", "Dataset", "load", "write", "write_generated",
           "read_annotation_csv"]

#: The ``"format"`` value of a manifest.
FORMAT = "chairprep-dataset"
#: The manifest version this module reads and writes.
VERSION = 1
#: The accepted labels.
LABELS = ("chair", "non_chair")

MANIFEST = "manifest.json"
_TOP_KEYS = {"format", "version", "name", "description", "metadata", "objects"}
_OBJECT_KEYS = {"name", "mesh", "label", "upright", "annotation", "kind", "handles", "metadata"}
_UPRIGHT_KEYS = {"rotation", "height"}
_HANDLE_KEYS = {"rotation", "position", "size", "tag_size", "tag_id"}


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=np.float64)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Handle:
    """A grasp handle on an object, in the mesh file frame.

    The handle frame follows :class:`chairprep.objects.generate.Handle` for generated chairs
    (origin at the bar's centre, x along the bar, z the outward normal of the tag face).

    Attributes
    ----------
    rotation : (3, 3) float64
        Orientation of the handle's frame in the mesh file frame. Read-only.
    position : (3,) float64
        Origin of the handle's frame in the mesh file frame, metres. Read-only.
    size : (3,) float64
        Extents of the handle along its frame's axes, metres. Read-only.
    tag_size : float or None
        Edge length of the fiducial tag on the handle, metres.
    tag_id : int or None
        The tag's id.
    """

    rotation: np.ndarray
    position: np.ndarray
    size: np.ndarray
    tag_size: float | None = None
    tag_id: int | None = None

    @property
    def pose(self) -> np.ndarray:
        """The (4, 4) homogeneous pose of the handle frame in the mesh file frame."""
        T = np.eye(4)
        T[:3, :3] = self.rotation
        T[:3, 3] = self.position
        return T


@dataclass(frozen=True, eq=False)
class DatasetObject:
    """One object of a :class:`Dataset`.

    Attributes
    ----------
    name : str
        Unique within the dataset.
    label : str
        ``"chair"`` or ``"non_chair"``.
    mesh_path : pathlib.Path
        Absolute path of the mesh file (metres).
    upright_rotation : (3, 3) float64 or None
        Rotation from the mesh file frame to the world in which the object stands upright on the
        table z = 0. Always present for chairs. Read-only.
    upright_height : float or None
        Height (m) above the table of the mesh file's origin in the upright pose; from the
        manifest, or else by the lowest-vertex rule ``-min_v (R v)_z``. None iff there is no
        upright pose.
    kind : str or None
        A free-form kind (for generated objects, a key of ``chairprep.objects.generate.KINDS``).
    handles : tuple of Handle
        Handles in the mesh file frame (may be empty).
    metadata : dict
        Free-form; for annotation-CSV objects it holds ``annotation`` (the CSV path) and
        ``annotated_com_height`` (row 1's z).
    """

    name: str
    label: str
    mesh_path: Path
    upright_rotation: np.ndarray | None = None
    upright_height: float | None = None
    kind: str | None = None
    handles: tuple = ()
    metadata: dict = field(default_factory=dict)

    @property
    def is_chair(self) -> bool:
        return self.label == "chair"

    @property
    def upright_pose(self) -> np.ndarray | None:
        """The (4, 4) world pose ``(R, [0, 0, height])`` of the mesh file frame when upright, or None."""
        if self.upright_rotation is None:
            return None
        T = np.eye(4)
        T[:3, :3] = self.upright_rotation
        T[2, 3] = self.upright_height
        return T

    def load_mesh(self, **kwargs) -> trimesh.Trimesh:
        """The mesh file as a :class:`trimesh.Trimesh`, via ``trimesh.load(path, force="mesh")``.

        ``process=False`` by default, so the vertices are exactly those of the file, in file
        order; keyword arguments are passed on to :func:`trimesh.load` (``process=True`` merges
        duplicate vertices, which moves none of them). For chairprep's own validated,
        canonicalised mesh use ``chairprep.load_mesh(obj.mesh_path)``.
        """
        return _read_mesh(self.mesh_path, self.name, **kwargs)

    def functional_pose_correct(self, R_pred, z_pred: float, **kwargs) -> bool:
        """Whether a predicted upright pose matches the annotated one (the authors' criterion).

        ``R_pred`` maps the mesh file frame to the world and ``z_pred`` is the height of the mesh
        file's origin (e.g. ``StablePose.rotation`` and ``StablePose.height``); see
        :func:`chairprep.poses.functional_pose_correct` for the criterion and its keyword
        arguments. Raises InputError for an object without an upright pose.
        """
        if self.upright_rotation is None:
            raise InputError(f"object {self.name!r} has no upright pose to compare with")
        return _functional_pose_correct(R_pred, z_pred, self.upright_rotation, self.upright_height, **kwargs)


@dataclass(frozen=True, eq=False)
class Dataset:
    """A loaded dataset: its folder, name and objects, in manifest (or folder-name) order.

    ``len(ds)``, ``iter(ds)``, ``ds[i]`` and ``ds["name"]`` work as expected. ``description``
    and ``metadata`` are the manifest's (empty for a folder without one).
    """

    root: Path
    name: str
    objects: tuple[DatasetObject, ...]
    description: str = ""
    metadata: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.objects)

    def __iter__(self) -> Iterator[DatasetObject]:
        return iter(self.objects)

    def __getitem__(self, key) -> DatasetObject:
        if isinstance(key, str):
            for obj in self.objects:
                if obj.name == key:
                    return obj
            raise KeyError(f"no object named {key!r} in dataset {self.name!r}")
        try:
            index = operator.index(key)
        except TypeError:
            raise TypeError(f"dataset index must be an int or an object name, got {type(key).__name__}") from None
        return self.objects[index]

    @property
    def names(self) -> list[str]:
        return [obj.name for obj in self.objects]

    @property
    def chairs(self) -> tuple[DatasetObject, ...]:
        return tuple(obj for obj in self.objects if obj.label == "chair")

    @property
    def non_chairs(self) -> tuple[DatasetObject, ...]:
        return tuple(obj for obj in self.objects if obj.label == "non_chair")

    def __repr__(self) -> str:
        return (f"Dataset(name={self.name!r}, root={str(self.root)!r}, {len(self)} objects: "
                f"{len(self.chairs)} chairs, {len(self.non_chairs)} non-chairs)")


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------


def _read_mesh(path: Path, name: str, **kwargs) -> trimesh.Trimesh:
    kwargs.setdefault("process", False)
    try:
        mesh = trimesh.load(str(path), force="mesh", **kwargs)
    except Exception as exc:
        raise InputError(f"object {name!r}: could not read mesh {str(path)!r}: {type(exc).__name__}: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError(f"object {name!r}: mesh {str(path)!r} holds no triangles")
    return mesh


def _lowest_vertex_height(mesh: trimesh.Trimesh, R: np.ndarray, name: str) -> float:
    """``-min_v (R v)_z`` over the vertices the faces use."""
    v = np.asarray(mesh.vertices, dtype=np.float64)[np.unique(mesh.faces)]
    if not np.isfinite(v).all():
        raise InputError(f"object {name!r}: mesh has NaN or infinite vertices")
    return float(-(v @ R[2]).min()) + 0.0


def _is_number(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _check_keys(d: dict, allowed: set, required: tuple, what: str) -> None:
    missing = [k for k in required if k not in d]
    if missing:
        raise InputError(f"{what}: missing key{'s' if len(missing) > 1 else ''} {', '.join(map(repr, missing))}")
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise InputError(f"{what}: unknown key{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))} "
                         f"(allowed: {', '.join(sorted(allowed))})")


def _finite_float(x, what: str) -> float:
    if not _is_number(x):
        raise InputError(f"{what} must be a number, got {x!r}")
    x = float(x)
    if not np.isfinite(x):
        raise InputError(f"{what} must be finite, got {x}")
    return x


def _vector(x, what: str, positive: bool = False) -> np.ndarray:
    if not isinstance(x, (list, tuple)) or len(x) != 3 or not all(_is_number(c) for c in x):
        raise InputError(f"{what} must be a list of 3 numbers, got {x!r}")
    v = np.array(x, dtype=np.float64)
    if not np.isfinite(v).all():
        raise InputError(f"{what} contains NaN or inf: {x!r}")
    if positive and (v <= 0).any():
        raise InputError(f"{what} must be positive, got {x!r}")
    return _frozen(v)


def _rotation(x, what: str) -> np.ndarray:
    if not (isinstance(x, (list, tuple)) and len(x) == 3
            and all(isinstance(r, (list, tuple)) and len(r) == 3 and all(_is_number(c) for c in r) for r in x)):
        raise InputError(f"{what} must be a 3 x 3 list of lists of numbers, got {x!r}")
    return _frozen(as_rotation(x, what))


def _relative_path(root: Path, rel, what: str) -> Path:
    """``root / rel`` for a relative path that stays inside ``root``."""
    if not isinstance(rel, str) or not rel.strip():
        raise InputError(f"{what} must be a non-empty path string, got {rel!r}")
    pure = PurePosixPath(rel.replace("\\", "/"))
    if pure.is_absolute() or os.path.isabs(rel) or (pure.parts and pure.parts[0].endswith(":")):
        raise InputError(f"{what} must be relative to the dataset folder, got absolute path {rel!r}")
    if ".." in pure.parts:
        raise InputError(f"{what} must stay inside the dataset folder, got {rel!r} (contains '..')")
    return root.joinpath(*pure.parts)


def _mesh_file(root: Path, rel, name: str) -> Path:
    path = _relative_path(root, rel, f"object {name!r}: mesh")
    if not path.is_file():
        raise InputError(f"object {name!r}: mesh file {rel!r} not found in {str(root)!r}"
                         if not path.exists() else f"object {name!r}: mesh {rel!r} is not a file")
    if path.suffix.lower() not in SUPPORTED_EXTENSIONS:
        raise InputError(f"object {name!r}: mesh {rel!r} has an unsupported extension; "
                         f"use one of {', '.join(SUPPORTED_EXTENSIONS)}")
    return path


def read_annotation_csv(path: Path, name: str = "?") -> tuple[np.ndarray, float]:
    """The rotation R (rows 2-4) and the centre-of-mass height (row 1, z) of an annotation CSV."""
    if not path.is_file():
        raise InputError(f"object {name!r}: annotation file {str(path)!r} not found")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # np.loadtxt warns, not raises, on an empty file
            rows = np.loadtxt(path, delimiter=",", dtype=np.float64, ndmin=2)
    except (ValueError, UserWarning, UnicodeDecodeError) as exc:
        raise InputError(f"object {name!r}: annotation {str(path)!r} is not a CSV of numbers: {exc}") from exc
    if rows.shape != (4, 3):
        raise InputError(f"object {name!r}: annotation {str(path)!r} must have 4 rows of 3 numbers "
                         f"(position, then the rotation's rows), got shape {rows.shape}")
    if not np.isfinite(rows).all():
        raise InputError(f"object {name!r}: annotation {str(path)!r} contains NaN or inf")
    return _frozen(as_rotation(rows[1:4], f"object {name!r}: annotation rotation")), float(rows[0, 2])


def _parse_handle(h, what: str) -> Handle:
    if not isinstance(h, dict):
        raise InputError(f"{what} must be a JSON object, got {type(h).__name__}")
    _check_keys(h, _HANDLE_KEYS, ("rotation", "position", "size"), what)
    tag_size = h.get("tag_size")
    if tag_size is not None:
        tag_size = _finite_float(tag_size, f"{what}.tag_size")
        if tag_size <= 0:
            raise InputError(f"{what}.tag_size must be positive metres, got {tag_size}")
    tag_id = h.get("tag_id")
    if tag_id is not None and (isinstance(tag_id, bool) or not isinstance(tag_id, int) or tag_id < 0):
        raise InputError(f"{what}.tag_id must be a non-negative integer or null, got {tag_id!r}")
    return Handle(rotation=_rotation(h["rotation"], f"{what}.rotation"),
                  position=_vector(h["position"], f"{what}.position"),
                  size=_vector(h["size"], f"{what}.size", positive=True),
                  tag_size=tag_size, tag_id=tag_id)


def _parse_object(root: Path, entry, index: int) -> DatasetObject:
    if not isinstance(entry, dict):
        raise InputError(f"objects[{index}] must be a JSON object, got {type(entry).__name__}")
    name = entry.get("name")
    if "name" in entry and (not isinstance(name, str) or not name.strip()):
        raise InputError(f"objects[{index}].name must be a non-empty string, got {name!r}")
    what = f"object {name!r}" if isinstance(name, str) else f"objects[{index}]"
    _check_keys(entry, _OBJECT_KEYS, ("name", "mesh", "label"), what)

    label = entry["label"]
    if label not in LABELS:
        raise InputError(f"{what}: unknown label {label!r}; use 'chair' or 'non_chair'")
    mesh_path = _mesh_file(root, entry["mesh"], name)

    kind = entry.get("kind")
    if kind is not None and (not isinstance(kind, str) or not kind):
        raise InputError(f"{what}: kind must be a non-empty string or null, got {kind!r}")
    metadata = entry.get("metadata", {})
    if metadata is None:
        metadata = {}
    if not isinstance(metadata, dict):
        raise InputError(f"{what}: metadata must be a JSON object, got {type(metadata).__name__}")
    metadata = dict(metadata)
    handles = entry.get("handles", [])
    if handles is None:
        handles = []
    if not isinstance(handles, list):
        raise InputError(f"{what}: handles must be a list, got {type(handles).__name__}")
    handles = tuple(_parse_handle(h, f"{what}: handles[{i}]") for i, h in enumerate(handles))

    upright, annotation = entry.get("upright"), entry.get("annotation")
    if upright is not None and annotation is not None:
        raise InputError(f"{what}: give either 'upright' or 'annotation', not both")
    R = height = None
    if upright is not None:
        if not isinstance(upright, dict):
            raise InputError(f"{what}: upright must be a JSON object with 'rotation' and optional 'height'")
        _check_keys(upright, _UPRIGHT_KEYS, ("rotation",), f"{what}: upright")
        R = _rotation(upright["rotation"], f"{what}: upright.rotation")
        if upright.get("height") is not None:
            height = _finite_float(upright["height"], f"{what}: upright.height")
    elif annotation is not None:
        csv = _relative_path(root, annotation, f"{what}: annotation")
        R, com_height = read_annotation_csv(csv, name)
        metadata.setdefault("annotation", str(annotation))
        metadata.setdefault("annotated_com_height", com_height)
    elif label == "chair":
        raise InputError(f"{what}: a chair needs an upright pose: add 'upright' (rotation, height) or 'annotation'")
    if R is not None and height is None:
        height = _lowest_vertex_height(_read_mesh(mesh_path, name), R, name)
    return DatasetObject(name=name, label=label, mesh_path=mesh_path, upright_rotation=R, upright_height=height,
                         kind=kind, handles=handles, metadata=metadata)


def _load_manifest(root: Path) -> Dataset:
    path = root / MANIFEST
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise InputError(f"{str(path)!r} is not UTF-8 text: {exc}") from exc
    except json.JSONDecodeError as exc:
        raise InputError(f"{str(path)!r} is not valid JSON: {exc}") from exc
    if not isinstance(data, dict):
        raise InputError(f"{str(path)!r} must hold a JSON object, got {type(data).__name__}")
    _check_keys(data, _TOP_KEYS, ("format", "version", "objects"), f"manifest {str(path)!r}")
    if data["format"] != FORMAT:
        raise InputError(f"manifest {str(path)!r}: format must be {FORMAT!r}, got {data['format']!r}")
    version = data["version"]
    if isinstance(version, bool) or version != VERSION:
        raise InputError(f"manifest {str(path)!r}: unsupported version {version!r}; this chairprep reads version {VERSION}")
    name = data.get("name", root.name)
    if not isinstance(name, str) or not name:
        raise InputError(f"manifest {str(path)!r}: name must be a non-empty string, got {name!r}")
    description = data.get("description") or ""
    if not isinstance(description, str):
        raise InputError(f"manifest {str(path)!r}: description must be a string, got {description!r}")
    metadata = data.get("metadata") or {}
    if not isinstance(metadata, dict):
        raise InputError(f"manifest {str(path)!r}: metadata must be a JSON object, got {metadata!r}")
    entries = data["objects"]
    if not isinstance(entries, list):
        raise InputError(f"manifest {str(path)!r}: objects must be a list, got {type(entries).__name__}")
    objects, seen = [], set()
    for i, entry in enumerate(entries):
        # Duplicates first, so the message names the duplicate rather than a later problem.
        if isinstance(entry, dict) and isinstance(entry.get("name"), str):
            if entry["name"] in seen:
                raise InputError(f"object {entry['name']!r}: duplicate name (objects[{i}])")
            seen.add(entry["name"])
        objects.append(_parse_object(root, entry, i))
    return Dataset(root=root, name=name, objects=tuple(objects), description=description, metadata=dict(metadata))


def _load_annotated_folders(root: Path) -> Dataset:
    folders = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith((".", "_")))
    if not folders:
        raise InputError(f"{str(root)!r} has no {MANIFEST} and no NAME/ subfolders with NAME.obj and "
                         "NAME_annotation.csv (see chairprep.datasets for the format)")
    objects = []
    for folder in folders:
        name = folder.name
        mesh, csv = folder / f"{name}.obj", folder / f"{name}_annotation.csv"
        for path in (mesh, csv):
            if not path.is_file():
                raise InputError(f"object {name!r}: {str(path)!r} not found (a dataset folder without "
                                 f"{MANIFEST} needs NAME/NAME.obj and NAME/NAME_annotation.csv in every subfolder)")
        R, com_height = read_annotation_csv(csv, name)
        height = _lowest_vertex_height(_read_mesh(mesh, name), R, name)
        objects.append(DatasetObject(
            name=name, label="chair", mesh_path=mesh, upright_rotation=R, upright_height=height,
            metadata={"annotation": f"{name}/{csv.name}", "annotated_com_height": com_height}))
    return Dataset(root=root, name=root.name, objects=tuple(objects))


def load(path) -> Dataset:
    """Read and validate a dataset folder (see the module docstring for the two layouts).

    Parameters
    ----------
    path : str or os.PathLike
        A folder with ``manifest.json``, or a folder of ``NAME/NAME.obj`` +
        ``NAME/NAME_annotation.csv`` subfolders.

    Returns
    -------
    Dataset
        With absolute paths; heights missing from the manifest are filled in by the
        lowest-vertex rule (this reads those meshes).

    Raises
    ------
    InputError (a ValueError)
        Anything wrong with the folder, the manifest, a mesh path or an annotation; the message
        names the object and field.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"dataset path must be a str or path, got {type(path).__name__}")
    root = Path(path).expanduser()
    if not root.exists():
        raise InputError(f"dataset folder {str(root)!r} does not exist")
    if not root.is_dir():
        raise InputError(f"dataset path {str(root)!r} is not a folder")
    root = root.resolve()
    if (root / MANIFEST).is_file():
        return _load_manifest(root)
    return _load_annotated_folders(root)


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, numbers.Integral):
        return int(x)
    if isinstance(x, numbers.Real):
        return float(x) + 0.0  # no -0.0
    return x


def _dumps(x, indent: str = "") -> str:
    """JSON with lists of numbers on one line (rotation rows, vectors), everything else indented."""
    inner = indent + "  "
    if isinstance(x, dict):
        if not x:
            return "{}"
        items = [f"{inner}{json.dumps(k)}: {_dumps(v, inner)}" for k, v in x.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(x, list):
        if all(not isinstance(v, (dict, list)) for v in x):
            return "[" + ", ".join(json.dumps(v, allow_nan=False) for v in x) + "]"
        if all(isinstance(v, list) and all(not isinstance(c, (dict, list)) for c in v) for v in x):
            return "[" + ", ".join(_dumps(v) for v in x) + "]"  # a matrix: one line
        return "[\n" + ",\n".join(inner + _dumps(v, inner) for v in x) + "\n" + indent + "]"
    return json.dumps(x, allow_nan=False)


def _handle_entries(handles) -> list[dict]:
    """Manifest entries of handles (anything with ``pose``, ``size`` and optionally ``tag_size``
    and ``tag_id``, like :class:`chairprep.objects.generate.Handle`)."""
    return [{"rotation": np.asarray(h.pose, dtype=np.float64)[:3, :3].tolist(),
             "position": np.asarray(h.pose, dtype=np.float64)[:3, 3].tolist(),
             "size": np.asarray(h.size, dtype=np.float64).tolist(),
             "tag_size": None if getattr(h, "tag_size", None) is None else float(h.tag_size),
             "tag_id": None if getattr(h, "tag_id", None) is None else int(h.tag_id)}
            for h in handles]


def _write_obj(path: Path, mesh: trimesh.Trimesh) -> None:
    """Vertices with repr() digits, so that reading them back gives bit-identical float64s."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64) + 1
    lines = ["# chairprep dataset mesh: metres, mesh file frame\n"]
    lines += [f"v {x!r} {y!r} {z!r}\n" for x, y, z in v.tolist()]
    lines += [f"f {a} {b} {c}\n" for a, b, c in f.tolist()]
    path.write_text("".join(lines), encoding="ascii")


def write_generated(path, kinds=None, per_kind=1, seed: int = 0, overwrite: bool = False) -> Dataset:
    """Write a dataset of generated chairs and non-chairs, and load it back.

    Objects come from :func:`chairprep.objects.generate.generate_set` (``kinds``, ``per_kind``,
    ``seed`` as there). Meshes go to ``meshes/NAME.obj`` (exact float64 coordinates); the
    manifest records for every object its label, kind, upright pose (the generator's
    ``upright_rotation``, and the height of the file origin by the lowest-vertex rule: 0 for
    meshes generated on z = 0), handles if the generator provides them, and as metadata the
    sampled ``params``, ``seat_height`` and ``front``.

    Parameters
    ----------
    path : str or os.PathLike
        The dataset folder; created if missing. It must be empty unless ``overwrite``.
    per_kind : int or mapping, default 1
        Objects per kind; or a mapping from a kind or a label (``"chair"``, ``"non_chair"``) to
        a count, e.g. ``{"chair": 4, "non_chair": 2}`` for a set half chairs (a kind's own
        entry wins over its label's; kinds in neither get 0).
    overwrite : bool, default False
        Write into a non-empty folder, replacing ``manifest.json`` and same-named mesh files
        (other files are left alone).

    Returns
    -------
    Dataset
        ``load(path)``.
    """
    from .objects.generate import generate_set

    root = _writable_folder(path, overwrite)
    kinds = None if kinds is None else ([kinds] if isinstance(kinds, str) else list(kinds))
    if isinstance(per_kind, Mapping):
        from .objects.generate import KINDS

        unknown = sorted(set(per_kind) - set(KINDS) - set(LABELS))
        if unknown:
            raise InputError(f"per_kind keys must be kinds or labels {LABELS}, got {unknown}")
        objects = [o for kind in (kinds or list(KINDS))
                   for o in generate_set([kind], per_kind=per_kind.get(kind, per_kind.get(KINDS.get(kind), 0)),
                                         seed=seed)]
    else:
        objects = generate_set(kinds, per_kind=per_kind, seed=seed)
    names = [obj.name for obj in objects]
    _check_unique(names, "kinds lists a kind more than once: ")
    entries = [SimpleNamespace(name=o.name, mesh=o.mesh, label=o.label, upright_rotation=o.upright_rotation,
                               kind=o.kind, handles=getattr(o, "handles", None) or (),
                               metadata={"params": o.params, "seat_height": o.seat_height, "front": o.front})
               for o in objects]
    return _write(root, entries, root.resolve().name,
                  f"generated by chairprep.objects.generate.generate_set(kinds={kinds!r}, per_kind={per_kind!r}, "
                  f"seed={seed!r})")


def write(path, objects, *, name: str | None = None, description: str = "", overwrite: bool = False) -> Dataset:
    """Write objects as a dataset folder, and load it back.

    Meshes go to ``meshes/NAME.obj`` (exact float64 coordinates); the manifest records each
    object's label, upright pose (its ``upright_rotation``, and the height of the file origin by
    the lowest-vertex rule), kind, handles and metadata.

    Parameters
    ----------
    path : str or os.PathLike
        The dataset folder; created if missing. It must be empty unless ``overwrite``.
    objects : iterable
        Each with the attributes ``name`` (unique), ``mesh`` (trimesh.Trimesh, metres, file
        frame), ``label`` (``"chair"`` or ``"non_chair"``) and ``upright_rotation`` ((3, 3), file
        frame to the upright world); optionally ``kind`` (str), ``handles`` (each with ``pose``
        (4, 4) and ``size`` (3,), metres, file frame; ``tag_size``, ``tag_id``) and ``metadata``
        (a JSON-able mapping). The generator's objects have them; so can a
        :class:`types.SimpleNamespace`.
    name, description : str
        The dataset's name (default: the folder's) and free text.
    overwrite : bool, default False
        Write into a non-empty folder, replacing ``manifest.json`` and same-named mesh files.

    Returns
    -------
    Dataset
        ``load(path)``.
    """
    root = _writable_folder(path, overwrite)
    objects = list(objects)
    names = [getattr(o, "name", None) for o in objects]
    for n in names:
        # The name is a file name in meshes/: nothing that leaves the folder or that load refuses.
        if not isinstance(n, str) or not n.strip() or n != n.strip() or any(c in n for c in '/\\') or n in (".", ".."):
            raise InputError(f"every object needs a name usable as a file name (no /, \\, surrounding spaces, "
                             f"'.' or '..'), got {n!r}")
    _check_unique(names)
    for o in objects:
        if getattr(o, "label", None) not in LABELS:
            raise InputError(f"object {o.name!r}: label must be one of {LABELS}, got {getattr(o, 'label', None)!r}")
        mesh = getattr(o, "mesh", None)
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise InputError(f"object {o.name!r}: mesh must be a trimesh.Trimesh with faces")
        kind = getattr(o, "kind", None)
        if kind is not None and not (isinstance(kind, str) and kind.strip()):
            raise InputError(f"object {o.name!r}: kind must be a non-empty str or None, got {kind!r}")
        metadata = getattr(o, "metadata", None)
        if metadata is not None and not isinstance(metadata, Mapping):
            raise InputError(f"object {o.name!r}: metadata must be a mapping, got {type(metadata).__name__}")
    return _write(root, objects, name if name is not None else root.resolve().name, str(description))


def _check_unique(names: list[str], why: str = "") -> None:
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise InputError(f"{why}duplicate object names {', '.join(repeated)}")


def _writable_folder(path, overwrite: bool) -> Path:
    """``path`` as a folder to write a dataset into: a new one, an empty one, or with ``overwrite``."""
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"dataset path must be a str or path, got {type(path).__name__}")
    root = Path(path).expanduser()
    if root.exists() and not root.is_dir():
        raise InputError(f"dataset path {str(root)!r} exists and is not a folder")
    if root.is_dir() and any(root.iterdir()) and not overwrite:
        raise InputError(f"dataset folder {str(root)!r} is not empty; pass overwrite=True to write into it")
    return root


def _write(root: Path, objects: list, name: str, description: str) -> Dataset:
    """Meshes and manifest of ``objects`` into ``root``; the dataset loaded back. Every entry is
    made (and so checked) before anything is written: a bad object leaves no folder behind."""
    entries = []
    for obj in objects:
        R = as_rotation(obj.upright_rotation, f"object {obj.name!r}: upright_rotation")
        height = _lowest_vertex_height(obj.mesh, R, obj.name)
        entry = {"name": obj.name, "mesh": f"meshes/{obj.name}.obj", "label": obj.label,
                 "upright": {"rotation": R.tolist(), "height": 0.0 if abs(height) < 1e-12 else height},
                 "kind": getattr(obj, "kind", None)}
        handles = list(getattr(obj, "handles", None) or ())
        if handles:
            try:
                entry["handles"] = _handle_entries(handles)
            except (AttributeError, TypeError, ValueError, IndexError) as exc:
                raise InputError(f"object {obj.name!r}: handles need a (4, 4) pose and a (3,) size: {exc}") from None
        metadata = getattr(obj, "metadata", None)
        if metadata:
            entry["metadata"] = dict(metadata)
        entries.append(_jsonable(entry))
    manifest = {"format": FORMAT, "version": VERSION, "name": name, "description": description, "objects": entries}
    try:
        text = _dumps(manifest) + "\n"
    except (TypeError, ValueError) as exc:
        raise InputError(f"the manifest cannot be JSON (metadata must hold numbers, strings, lists and "
                         f"mappings, no NaN): {exc}") from None
    (root / "meshes").mkdir(parents=True, exist_ok=True)
    for obj, entry in zip(objects, entries):
        _write_obj(root / entry["mesh"], obj.mesh)
    (root / MANIFEST).write_text(text, encoding="utf-8")
    return load(root)
