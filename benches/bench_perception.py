"""Benchmark of active perception: incomplete vs complete models, and the functional pose found on each.

What is measured
----------------
For every object and every seeded initial orientation, :func:`chairprep.perception.active.
active_reconstruction` runs on the digital twin (scan the object as it lies, imagine the
incomplete model's stable poses, turn the object into the most different one, scan again,
register the scans -- tags, else the commanded motion, then ICP -- and fuse them). Then:

* **Geometry** of the incomplete model (``initial.points``: the first scan's reconstruction) and
  of the complete model (``complete.points``), both in world frame 1, against the truth: the true
  object as it rested in scan 1 (``scenes[0].object_world()``), sampled on its exterior surface
  (:func:`~chairprep.perception.active.exterior_surface_samples`, 50 000 draws; faces inside the
  solid, where parts meet, are dropped). Chamfer distance mean / p95 (mm,
  :func:`~chairprep.perception.chamfer_distance`, as ``chairprep reconstruct`` reports it);
  F-score at tau = 5 mm (precision = fraction of model points within tau of the truth samples,
  recall = fraction of truth samples within tau of the model, F = 2PR / (P + R)); coverage
  (:func:`~chairprep.perception.active.coverage` at 5 mm -- the same figure as the recall).
* **Registration error** of the estimated motion between the scans against the true one
  (``registration_error()``: mm of the incomplete model's centroid, degrees), and whether the
  first estimate came from the tags or the commanded motion.
* **Time** of every stage (``timings``: place, scan, reconstruct, stable poses, tags,
  registration, fusion) and the total; target < 15 s per object.
* **Functional pose**: :func:`chairprep.imagine` on (a) the incomplete model and (b) the complete
  model, both as ``chairprep prepare`` imagines on them (the sitter meets their decimated
  triangles, ``collider_faces=SITTING_FACES``, and the pose they were seen in is kept
  as a stable pose), and (c) the true mesh as placed in scan 1, with ``imagine``'s defaults. All three have world frame 1 as their file frame, so each functional pose is
  judged against the annotation transported into world frame 1: ``R_ann_w1 = R_ann R_scene1^T``
  (``R_ann`` = identity for the generated chairs, which are generated upright; rows 1:4 of
  ``NAME_annotation.csv`` for the reference chairs), ``z_ann_w1 = -min_v (R_ann_w1 v)_z`` over
  the true mesh's world-1 vertices. A pose is *correct* when ``is_chair`` and
  :func:`chairprep.functional_pose_correct` (the authors' criterion: 1 cm in height, rotation
  about the vertical only). Model heights can be a few mm off (the table cuts the bottom of the
  incomplete model, the fusion smooths edges), so the rotation-only verdict (height ignored) and
  the height error are reported too.

Objects: ``generate(kind, 0)`` for the 5 chair kinds of ``chairprep.objects.generate.KINDS``
(with their tagged handles), and the reference chairs ``chair_0890`` / ``0891`` / ``0892`` of
``../shared/data/calibration`` when present. The reference chairs are adult-size (0.8-1.2 m);
the system scans a tabletop object with a wrist camera that a Panda at the table's edge moves,
so by default they are scaled to child size as the robot benchmark does
(:func:`chairprep.objects.fit_handles`: 0.55 m tall, four tagged handles under the seat; a chair
with no room for handles is scaled alone and registered without tags). ``--full-size`` runs
them at their own size, without handles, on a table 2.5 times their size. Each object is given
in its own frame; initial orientations are ``Rotation.random(random_state=k)`` for
k = 1..``--poses``.

Run from the repository root (chairprep installed)::

    python benches/bench_perception.py                                # 8 objects x 2 poses
    python benches/bench_perception.py --objects four_leg_chair --poses 1
    python benches/bench_perception.py --poses 3 --json /tmp/bench_perception.json

Prints a Markdown table per (object, pose) as it goes, then a summary table with the machine's
load average before and after (timings on a loaded machine are pessimistic).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import traceback
import warnings
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_util import jsonable, load_average  # noqa: E402

import chairprep  # noqa: E402
from chairprep.errors import InputError  # noqa: E402
from chairprep.objects import CHILD_HEIGHT, fit_handles  # noqa: E402
from chairprep.objects.generate import KINDS, generate  # noqa: E402
from chairprep.perception import chamfer_distance  # noqa: E402
from chairprep.perception.active import (  # noqa: E402
    _without_specks,
    active_reconstruction,
    coverage,
    exterior_surface_samples,
)
from chairprep.prepare import SITTING_FACES  # noqa: E402
from chairprep.poses import functional_pose_correct  # noqa: E402

CALIBRATION = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "calibration"
REFERENCE_CHAIRS = ("chair_0890", "chair_0891", "chair_0892")
TAU = 0.005  # F-score threshold, metres
TARGET_SECONDS = 15.0  # active reconstruction, per object
STAGES = ("place_1", "scan_1", "reconstruct_1", "stable_poses", "place_2", "scan_2", "reconstruct_2",
          "tags", "registration", "fusion")
MODELS = ("incomplete", "complete", "ground_truth")


# --------------------------------------------------------------------------------------------
# Objects
# --------------------------------------------------------------------------------------------


def objects(names: list[str] | None, full_size: bool = False) -> list[dict]:
    """The benchmark's objects: ``name``, ``mesh`` (file frame), ``handles``, ``R_ann`` (file frame
    to upright), ``source``."""
    out = []
    for kind, label in KINDS.items():
        if label != "chair" or (names and kind not in names):
            continue
        g = generate(kind, 0)
        out.append({"name": kind, "mesh": g.mesh, "handles": g.handles, "R_ann": np.array(g.upright_rotation),
                    "source": f"generate({kind!r}, 0)"})
    for chair in REFERENCE_CHAIRS:
        if names and chair not in names:
            continue
        folder = CALIBRATION / chair
        if not folder.is_dir():
            print(f"{chair}: not found in {CALIBRATION}, skipped", flush=True)
            continue
        original = trimesh.load(folder / f"{chair}.obj", force="mesh")
        mesh = trimesh.Trimesh(original.vertices, original.faces, process=False)
        R_ann = np.loadtxt(folder / f"{chair}_annotation.csv", delimiter=",")[1:4]
        if not full_size:
            # Child size, with handles: the chair as the robot meets it (see the module notes).
            try:
                mesh, handles = fit_handles(mesh, R_ann)
            except InputError as e:
                print(f"{chair}: no handles fitted ({e}); scaled to child size without them", flush=True)
                scale = CHILD_HEIGHT / float(np.ptp((np.asarray(mesh.vertices) @ R_ann.T)[:, 2]))
                mesh = trimesh.Trimesh(np.asarray(mesh.vertices) @ R_ann.T * scale, mesh.faces, process=False)
                handles = ()
            out.append({"name": chair, "mesh": mesh, "handles": tuple(handles), "R_ann": np.eye(3),
                        "source": f"{folder}, scaled to {CHILD_HEIGHT} m tall"})
        else:
            out.append({"name": chair, "mesh": mesh, "handles": (), "R_ann": R_ann, "source": str(folder)})
    if names:
        unknown = sorted(set(names) - {o["name"] for o in out} - set(REFERENCE_CHAIRS))
        if unknown:
            raise SystemExit(f"unknown objects {unknown}; choose among "
                             f"{[k for k, v in KINDS.items() if v == 'chair'] + list(REFERENCE_CHAIRS)}")
    return out


# --------------------------------------------------------------------------------------------
# Metrics
# --------------------------------------------------------------------------------------------


def geometry(points: np.ndarray, truth: np.ndarray) -> dict:
    """Chamfer (as ``chairprep reconstruct``), F-score at TAU and coverage of a model against truth samples."""
    mean, p95 = chamfer_distance(points, truth)
    precision = float(np.mean(cKDTree(truth).query(points, distance_upper_bound=TAU)[0] <= TAU))
    recall = float(np.mean(cKDTree(points).query(truth, distance_upper_bound=TAU)[0] <= TAU))
    f = 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)
    return {"chamfer_mean_mm": mean * 1000, "chamfer_p95_mm": p95 * 1000, "precision": precision,
            "recall": recall, "f_score": f, "coverage": coverage(points, truth, TAU), "n_points": int(len(points))}


def functional(surface: trimesh.Trimesh, name: str, R_ann: np.ndarray, z_ann: float, seed: int,
               threads: int, reconstructed: bool) -> dict:
    """``chairprep.imagine`` on ``surface`` (file frame = world frame 1), judged against the annotation.

    A reconstruction goes to imagination as ``chairprep prepare`` sends it: its decimated
    triangles as the sitter's collider (``collider_faces=SITTING_FACES``), and the
    pose it was seen resting in (the identity: world frame 1) kept as a stable pose. The true
    mesh goes as a user's mesh does: ``imagine`` with its defaults."""
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # open models: voxel mass, by design
            if reconstructed:
                im = chairprep.imagine(chairprep.load_mesh(surface, name=name), seed=seed, threads=threads,
                                       collider="mesh", collider_faces=SITTING_FACES, observed_rotation=np.eye(3))
            else:
                im = chairprep.imagine(chairprep.load_mesh(surface, name=name), seed=seed, threads=threads)
    except Exception as e:  # noqa: BLE001 -- a failed imagination is a failed prediction here
        return {"error": f"{type(e).__name__}: {e}", "is_chair": False, "correct": False,
                "rotation_correct": False, "height_error_mm": None, "seconds": time.perf_counter() - t0}
    row = {"is_chair": bool(im.is_chair), "n_stable_poses": len(im.stable_poses),
           "correct_sittings": [int(n) for n in im.correct_sittings], "functional_index": im.functional_index,
           "seconds": time.perf_counter() - t0}
    f = im.functional_pose
    if f is None:
        return {**row, "correct": False, "rotation_correct": False, "height_error_mm": None}
    row.update(height_mm=float(f.height) * 1000, z_ann_mm=z_ann * 1000,
               height_error_mm=(float(f.height) - z_ann) * 1000,
               pose_correct=bool(functional_pose_correct(f.rotation, f.height, R_ann, z_ann)),
               pose_rotation_correct=bool(functional_pose_correct(f.rotation, f.height, R_ann, z_ann,
                                                                  max_height=float("inf"))))
    row["correct"] = row["is_chair"] and row["pose_correct"]
    row["rotation_correct"] = row["is_chair"] and row["pose_rotation_correct"]
    return row


def run_one(obj: dict, pose_seed: int, args) -> dict:
    rotation = Rotation.random(random_state=pose_seed).as_matrix()
    row: dict = {"object": obj["name"], "pose_seed": pose_seed, "seed": args.seed, "n_handles": len(obj["handles"])}
    t0 = time.perf_counter()
    try:
        # Adult-size reference chairs lying on a side need a bigger table than the lab default.
        size = float(np.ptp(np.asarray(obj["mesh"].vertices), axis=0).max())
        table = (max(1.2, 2.5 * size), max(0.8, 2.5 * size), 0.05)
        result = active_reconstruction(obj["mesh"], rotation, handles=obj["handles"], seed=args.seed,
                                       table_size=table)
    except Exception as e:  # noqa: BLE001 -- recorded, the benchmark goes on
        row["error"] = f"{type(e).__name__}: {e}"
        row["traceback"] = traceback.format_exc()
        row["seconds"] = time.perf_counter() - t0
        return row
    scene1 = result.scenes[0]
    truth_mesh = scene1.object_world()  # the true object in world frame 1
    truth = exterior_surface_samples(truth_mesh, 50_000, seed=args.seed)
    t_err, r_err = result.registration_error()
    row.update(timings=dict(result.timings), total_s=float(result.timings["total"]),
               guess_source=result.guess_source, d_pcp_deg=float(np.degrees(result.d_pcp)),
               registration_error_mm=t_err * 1000, registration_error_deg=float(np.degrees(r_err)),
               icp_fitness=float(result.registration.fitness), n_truth_samples=int(len(truth)))
    row["geometry"] = {"incomplete": geometry(np.asarray(result.initial.points), truth),
                       "complete": geometry(np.asarray(result.complete.points), truth)}

    # The annotation in world frame 1: upright rotation from world-1 coordinates, and the height
    # of world 1's origin in that pose (lowest true vertex on the table).
    R_ann_w1 = np.asarray(obj["R_ann"]) @ np.asarray(scene1.rotation).T
    z_ann_w1 = float(-(np.asarray(truth_mesh.vertices) @ R_ann_w1.T)[:, 2].min())
    row["annotation_world1"] = {"R_ann": R_ann_w1, "z_ann_m": z_ann_w1}
    incomplete_surface, n_specks = _without_specks(result.initial.mesh)
    row["incomplete_speck_faces_dropped"] = n_specks
    surfaces = {"incomplete": incomplete_surface, "complete": result.complete.mesh, "ground_truth": truth_mesh}
    row["functional"] = {m: functional(s, f"{obj['name']}_{m}", R_ann_w1, z_ann_w1, args.seed, args.threads,
                                       reconstructed=m != "ground_truth")
                         for m, s in surfaces.items()}
    row["seconds"] = time.perf_counter() - t0
    return row


# --------------------------------------------------------------------------------------------
# Printing
# --------------------------------------------------------------------------------------------


def _yn(v) -> str:
    return "yes" if v else "no"


def _f(v, fmt=".2f") -> str:
    return "–" if v is None else format(v, fmt)


def print_row(row: dict) -> None:
    print(f"\n### {row['object']}, pose {row['pose_seed']}\n")
    if "error" in row:
        print(f"active reconstruction failed after {row['seconds']:.1f} s: {row['error']}\n", flush=True)
        return
    print(f"registration: first estimate from {row['guess_source']}, ICP fitness {row['icp_fitness']:.2f}, "
          f"error {row['registration_error_mm']:.2f} mm, {row['registration_error_deg']:.3f} deg; "
          f"d_pcp {row['d_pcp_deg']:.1f} deg\n")
    print("| model | Chamfer mean (mm) | p95 (mm) | P@5mm | R@5mm | F@5mm | coverage | is chair (N_s) "
          "| pose correct | rotation only | pose alone | height err (mm) | imagine (s) |")
    print("|---|---:|---:|---:|---:|---:|---:|---|---|---|---|---:|---:|")
    for m in MODELS:
        g = row["geometry"].get(m)
        fu = row["functional"][m]
        geo = ("| – " * 6) if g is None else (
            f"| {g['chamfer_mean_mm']:.2f} | {g['chamfer_p95_mm']:.2f} | {g['precision']:.3f} | {g['recall']:.3f} "
            f"| {g['f_score']:.3f} | {g['coverage'] * 100:.1f} % ")
        if "error" in fu:
            verdict = f"error: {fu['error']}"
        else:
            n_s = max(fu["correct_sittings"], default=0)
            verdict = f"{_yn(fu['is_chair'])} ({n_s})"
        # "pose alone": the functional pose judged by the full criterion whatever the chair verdict.
        print(f"| {m} {geo}| {verdict} | {_yn(fu['correct'])} | {_yn(fu['rotation_correct'])} "
              f"| {_yn(fu.get('pose_correct'))} | {_f(fu.get('height_error_mm'), '+.1f')} | {fu['seconds']:.1f} |")
    t = row["timings"]
    print("\ntimings: " + ", ".join(f"{k} {t[k]:.2f}" for k in STAGES if k in t)
          + f"; **total {row['total_s']:.2f} s**", flush=True)


def print_summary(rows: list[dict], load_before: float, load_after: float, wall: float) -> dict:
    ok = [r for r in rows if "error" not in r]
    n = len(ok)
    print(f"\n## Summary: {len(rows)} runs ({len(rows) - n} failed), "
          f"load average before {load_before:.2f}, after {load_after:.2f}, wall {wall:.0f} s\n")
    summary: dict = {"runs": len(rows), "failed": len(rows) - n, "load_before": load_before,
                     "load_after": load_after, "wall_s": wall}
    if not n:
        return summary
    print("| model | Chamfer mean (mm) | Chamfer p95 (mm) | F@5mm | coverage | is chair | functional pose correct "
          "| rotation only |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for m in MODELS:
        geo = [r["geometry"][m] for r in ok if m in r["geometry"]]
        fu = [r["functional"][m] for r in ok]
        chairs = sum(f["is_chair"] for f in fu)
        correct = sum(f["correct"] for f in fu)
        rot = sum(f["rotation_correct"] for f in fu)
        s = {"is_chair": chairs, "correct": correct, "rotation_correct": rot, "n": n}
        if geo:
            s.update({k: float(np.mean([g[k] for g in geo])) for k in ("chamfer_mean_mm", "chamfer_p95_mm",
                                                                       "f_score", "coverage")})
            geo_txt = (f"| {s['chamfer_mean_mm']:.2f} | {s['chamfer_p95_mm']:.2f} | {s['f_score']:.3f} "
                       f"| {s['coverage'] * 100:.1f} % ")
        else:
            geo_txt = "| – " * 4
        summary[m] = s
        print(f"| {m} {geo_txt}| {chairs}/{n} | {correct}/{n} ({100 * correct / n:.0f} %) "
              f"| {rot}/{n} ({100 * rot / n:.0f} %) |")
    totals = np.array([r["total_s"] for r in ok])
    reg_mm = np.array([r["registration_error_mm"] for r in ok])
    reg_deg = np.array([r["registration_error_deg"] for r in ok])
    met = bool(totals.max() < TARGET_SECONDS)
    summary.update(total_mean_s=float(totals.mean()), total_max_s=float(totals.max()), target_met=met,
                   registration_error_mm_mean=float(reg_mm.mean()), registration_error_mm_max=float(reg_mm.max()),
                   registration_error_deg_mean=float(reg_deg.mean()), registration_error_deg_max=float(reg_deg.max()),
                   stage_mean_s={k: float(np.mean([r["timings"].get(k, 0.0) for r in ok])) for k in STAGES})
    print(f"\nregistration error: mean {reg_mm.mean():.2f} mm / {reg_deg.mean():.3f} deg, "
          f"max {reg_mm.max():.2f} mm / {reg_deg.max():.3f} deg")
    print("mean stage times: " + ", ".join(f"{k} {v:.2f}" for k, v in summary["stage_mean_s"].items()) + " s")
    print(f"active reconstruction: mean {totals.mean():.2f} s, max {totals.max():.2f} s per object "
          f"(target < {TARGET_SECONDS:.0f} s: {'target met' if met else 'missed'})", flush=True)
    return summary


def main(argv=None) -> int:
    doc = __doc__ or ""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0], epilog="See the module docstring for details.")
    ap.add_argument("--objects", nargs="+", default=None,
                    help="names to run (chair kinds of KINDS, chair_0890 / 0891 / 0892); default all")
    ap.add_argument("--poses", type=int, default=2, help="random initial orientations per object (seeds 1..N)")
    ap.add_argument("--seed", type=int, default=0, help="seed of active_reconstruction and imagination")
    ap.add_argument("--threads", type=int, default=0, help="threads of chairprep.imagine (0: all cores)")
    ap.add_argument("--json", type=Path, default=None, help="write every row and the summary here")
    ap.add_argument("--full-size", action="store_true",
                    help="reference chairs at their own (adult) size, without handles, on a larger table")
    args = ap.parse_args(argv)
    if args.poses < 1:
        ap.error("--poses must be at least 1")

    t0 = time.perf_counter()
    load_before = load_average()
    objs = objects(args.objects, args.full_size)
    print(f"# Active perception benchmark: {len(objs)} objects x {args.poses} poses "
          f"(load average {load_before:.2f})", flush=True)
    rows = []
    for obj in objs:
        for k in range(1, args.poses + 1):
            row = run_one(obj, k, args)
            rows.append(row)
            print_row(row)
    summary = print_summary(rows, load_before, load_average(), time.perf_counter() - t0)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(jsonable({"args": {k: str(v) if isinstance(v, Path) else v
                                                           for k, v in vars(args).items()},
                                                  "tau_m": TAU, "rows": rows, "summary": summary}), indent=1))
        print(f"wrote {args.json}")
    return 1 if any("error" in r for r in rows) else 0


if __name__ == "__main__":
    t_start = time.perf_counter()
    code = main()
    print(f"total {time.perf_counter() - t_start:.0f} s")
    raise SystemExit(code)
