"""Collision model of a rigid object: its convex pieces, cached by mesh digest.

A dynamic body in rapier needs convex pieces. Convex meshes are used as they are; other meshes
are decomposed once, by parry's V-HACD in the Rust engine (default) or by CoACD (optional
``coacd`` package), and the pieces are cached in memory and on disk, keyed by the mesh digest and
the decomposition parameters, so that repeated imagination of the same object skips the
decomposition. Mass properties never come from the pieces: see :mod:`chairprep.mesh`.
"""

from __future__ import annotations

import hashlib
import os
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from . import _engine
from .errors import InputError, MeshError

__all__ = ["ConvexPieces", "DecompositionMethod", "convex_pieces", "cache_dir", "clear_memory_cache"]

DecompositionMethod = Literal["auto", "vhacd", "coacd", "convex_hull"]

_MEMORY: dict[str, "ConvexPieces"] = {}
_LOCK = threading.Lock()


@dataclass(frozen=True)
class ConvexPieces:
    """Convex pieces of an object, in the frame of the mesh they came from (metres).

    Attributes
    ----------
    pieces : tuple of (vertices (k, 3) float64, faces (f, 3) int64)
    method : str
        ``"convex_hull"`` (the mesh is convex), ``"vhacd"`` or ``"coacd"``.
    from_cache : bool
        Whether this came from the memory or disk cache.
    """

    pieces: tuple[tuple[np.ndarray, np.ndarray], ...]
    method: str
    from_cache: bool = False

    def __len__(self) -> int:
        return len(self.pieces)


def cache_dir() -> Path | None:
    """Disk cache folder: ``$CHAIRPREP_CACHE_DIR``, else ``~/.cache/chairprep``; ``None`` if the
    variable is set to an empty string (disk cache off)."""
    env = os.environ.get("CHAIRPREP_CACHE_DIR")
    if env is not None:
        return Path(env) if env else None
    return Path.home() / ".cache" / "chairprep"


def clear_memory_cache() -> None:
    """Forget decompositions cached in this process (the disk cache stays)."""
    with _LOCK:
        _MEMORY.clear()


# Bumped whenever the decomposition itself changes, so that old disk entries are not reused
# (v2: parts whose exact hull is a flat sliver fall back to their voxel hull).
_ALGORITHM_VERSION = "v2"


def _key(digest: str, method: str, resolution: int, concavity: float, max_hulls: int) -> str:
    text = f"{digest}|{method}|{resolution}|{concavity:.6g}|{max_hulls}|{_ALGORITHM_VERSION}"
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _load_disk(path: Path) -> tuple[tuple[np.ndarray, np.ndarray], ...] | None:
    try:
        with np.load(path) as z:
            n = int(z["n"])
            return tuple((z[f"v{i}"].astype(np.float64), z[f"f{i}"].astype(np.int64)) for i in range(n))
    except (OSError, KeyError, ValueError):
        return None  # a corrupt or foreign file is just a cache miss


def _save_disk(path: Path, pieces) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {"n": np.array(len(pieces))}
        for i, (v, f) in enumerate(pieces):
            arrays[f"v{i}"] = v
            arrays[f"f{i}"] = f
        tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
        np.savez_compressed(tmp, **arrays)
        os.replace(tmp, path)  # atomic: concurrent processes never read a half-written file
    except OSError:
        pass  # a read-only home must not stop imagination


def _coacd(vertices: np.ndarray, faces: np.ndarray, concavity: float, max_hulls: int):
    try:
        import coacd
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise InputError("method='coacd' needs the optional package: pip install coacd") from e
    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int32)),
        threshold=max(concavity, 0.01),
        max_convex_hull=max_hulls,
        seed=0,
    )
    return tuple((np.asarray(v, np.float64), np.asarray(f, np.int64)) for v, f in parts)


def convex_pieces(
    vertices: np.ndarray,
    faces: np.ndarray,
    digest: str,
    *,
    method: DecompositionMethod = "auto",
    resolution: int = 64,
    concavity: float = 0.01,
    max_hulls: int = 64,
    is_convex: bool | None = None,
) -> ConvexPieces:
    """Convex pieces of a mesh, from the cache when possible.

    Parameters
    ----------
    vertices : (n, 3) float64, metres
    faces : (m, 3) int
    digest : str
        Content hash of the mesh (``Mesh.digest``); the cache key.
    method : {"auto", "vhacd", "coacd", "convex_hull"}
        ``"auto"`` uses the mesh itself when it is convex, else V-HACD.
    resolution, concavity, max_hulls
        Decomposition parameters (voxels along the longest axis; tolerated concavity as a
        fraction of the size; upper bound on the pieces).
    """
    if method not in ("auto", "vhacd", "coacd", "convex_hull"):
        raise InputError(f"unknown decomposition method {method!r}; use 'auto', 'vhacd', 'coacd' or 'convex_hull'")
    import trimesh

    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    tm = trimesh.Trimesh(vertices, faces, process=False)
    if is_convex is None:
        is_convex = bool(tm.is_convex)
    if method == "convex_hull" or (method == "auto" and is_convex):
        hull = tm.convex_hull
        piece = (np.asarray(hull.vertices, np.float64), np.asarray(hull.faces, np.int64))
        return ConvexPieces((piece,), "convex_hull")
    if method == "auto":
        method = "vhacd"

    key = _key(digest, method, resolution, concavity, max_hulls)
    with _LOCK:
        hit = _MEMORY.get(key)
    if hit is not None:
        return ConvexPieces(hit.pieces, hit.method, from_cache=True)
    folder = cache_dir()
    path = folder / "decompositions" / f"{key}.npz" if folder is not None else None
    pieces = _load_disk(path) if path is not None and path.exists() else None
    from_cache = pieces is not None
    if pieces is None:
        if method == "vhacd":
            pieces = tuple(
                _engine.decompose(vertices, faces, resolution=resolution, concavity=concavity, max_hulls=max_hulls)
            )
        else:
            pieces = _coacd(vertices, faces, concavity, max_hulls)
        if not pieces:
            raise MeshError("convex decomposition produced no piece")
        if path is not None:
            _save_disk(path, pieces)
    result = ConvexPieces(pieces, method)
    with _LOCK:
        _MEMORY[key] = result
    return ConvexPieces(pieces, method, from_cache=from_cache)
