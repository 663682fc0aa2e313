"""Convex decomposition for the collision model: parry's V-HACD (in the Rust engine) vs CoACD.

Run: ``python benches/bench_decomposition.py [--json OUT]`` (needs ``pip install coacd``).

For each reference chair (``../shared/data/calibration``, skipped when absent) and the built-in
toy chair it prints, per method:

- ``s``: decomposition wall time (uncached), seconds;
- ``pieces``: number of convex pieces;
- ``excess``: volume of the union of pieces over the mesh's filled volume, minus 1 (how much
  concave space the pieces fill in; 0 is perfect; union volume estimated by voxels);
- ``surf mm``: 95th percentile distance from points sampled on the pieces' surfaces to the mesh
  surface, millimetres (how far the collision surface strays from the real one);
- ``upright``: whether stable-pose imagination with those pieces finds the annotated pose;
- ``imagine s``: time of the 225 drops with those pieces.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

import numpy as np
import trimesh

import chairprep
from chairprep.collision import convex_pieces
from chairprep.objects import example

CALIBRATION = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "calibration"


def union_volume(pieces, lo, hi, n=96):
    """Voxel estimate of the volume of the union of convex pieces (points inside any hull)."""
    axes = [np.linspace(lo[i], hi[i], n) for i in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    inside = np.zeros(len(pts), bool)
    for v, f in pieces:
        hull = trimesh.Trimesh(v, f).convex_hull
        normals, offsets = hull.face_normals, np.einsum("ij,ij->i", hull.face_normals, hull.triangles[:, 0])
        inside |= np.all(pts @ normals.T <= offsets + 1e-9, axis=1)
    cell = np.prod((hi - lo) / (n - 1))
    return inside.sum() * cell


def surface_deviation(pieces, mesh: trimesh.Trimesh, n=4000, seed=0):
    rng = np.random.default_rng(seed)
    hulls = [trimesh.Trimesh(v, f) for v, f in pieces]
    union = trimesh.util.concatenate(hulls)
    pts, _ = trimesh.sample.sample_surface(union, n, seed=int(rng.integers(1 << 31)))
    _, dist, _ = trimesh.proximity.closest_point(mesh, pts)
    return float(np.percentile(dist, 95)) * 1000


def annotated(folder: Path, mesh_file: trimesh.Trimesh):
    rows = np.loadtxt(folder / f"{folder.name}_annotation.csv", delimiter=",")
    R = rows[1:4]
    return R, float(-(mesh_file.vertices @ R.T)[:, 2].min())


def objects():
    for folder in sorted(CALIBRATION.glob("chair_*")):
        path = folder / f"{folder.name}.obj"
        raw = trimesh.load(path, force="mesh")
        yield folder.name, path, annotated(folder, raw)
    yield "toy_chair", example("toy_chair"), (np.eye(3), 0.0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write figures to this file")
    ap.add_argument("--methods", nargs="+", default=["vhacd", "coacd"])
    args = ap.parse_args()
    if not CALIBRATION.exists():
        print(f"note: {CALIBRATION} absent, reference chairs skipped")
    rows = []
    for name, source, (R_ann, z_ann) in objects():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mesh = chairprep.load_mesh(source)
        tm = mesh.to_trimesh()
        filled = mesh.mass_properties.volume
        lo, hi = mesh.vertices.min(0) - 1e-3, mesh.vertices.max(0) + 1e-3
        for method in args.methods:
            chairprep.collision.clear_memory_cache()
            import os

            os.environ["CHAIRPREP_CACHE_DIR"] = ""  # measure real decompositions, not the cache
            t = time.perf_counter()
            pieces = convex_pieces(mesh.vertices, mesh.faces, mesh.digest, method=method)
            secs = time.perf_counter() - t
            excess = union_volume(pieces.pieces, lo, hi) / filled - 1
            dev = surface_deviation(pieces.pieces, tm)
            # Run imagination with these very pieces (memory cache now holds them).
            result = chairprep.imagine_stable_poses(mesh, decomposition=method)
            found = result.find(R_ann, z_ann) is not None
            rows.append(dict(object=name, method=method, seconds=secs, pieces=len(pieces), excess=excess,
                             surface_mm_p95=dev, upright_found=found, imagine_seconds=result.seconds,
                             cosets=len(result)))
            r = rows[-1]
            print(f"{name:<11} {method:<6} {secs:7.2f} s {len(pieces):4d} pieces excess {excess:6.2f} "
                  f"surf {dev:6.1f} mm upright {'yes' if found else 'NO '} imagine {result.seconds:.3f} s "
                  f"({len(result)} cosets)", flush=True)
    print("\n| object | method | s | pieces | excess volume | surface p95 mm | upright found | imagine s |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['object']} | {r['method']} | {r['seconds']:.2f} | {r['pieces']} | {r['excess']:.2f} | "
              f"{r['surface_mm_p95']:.1f} | {'yes' if r['upright_found'] else 'no'} | {r['imagine_seconds']:.3f} |")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
