"""Calibrate the sitting affordance model's thresholds for this engine.

The paper's thresholds were tuned for PyBullet's contacts; this script tunes them for rapier. It
imagines every calibration object once (stable poses + all sitting drops, default physics), then
re-judges the same drops (``Imagination.rejudge``, no new simulation) over a grid of thresholds and
N_min, and picks the setting that gets the most objects right:

- a chair is right when it is classified as a chair, its functional pose is correct (reference
  chairs: the authors' criterion against the annotation, see ``shared/data/README.md``; generated
  chairs: upright, a rotation about the vertical only) and its best sitting direction faces away
  from the back within 45°;
- a non-chair is right when it is not classified as a chair.

Ties are broken by the margin: the smallest, over the chairs, of N_s(functional) − N_s(best other
pose), plus the smallest, over non-chairs, of N_min − N_max.

Objects: the reference chairs of ``../shared/data/calibration`` (when present) from ``--orientations``
seeded random initial orientations each, and ``--per-kind`` generated objects of every kind of
:mod:`chairprep.objects.generate`.

    python benches/calibrate_sitting.py [--orientations 2] [--per-kind 1] [--json OUT]
    python benches/calibrate_sitting.py --orientations 5 --per-kind 2 --vary height_min_frac=0.22,0.24

It prints the per-object results at the paper's thresholds and at the best ones found; the defaults
in ``rust/sam.rs`` (``SamParams::default``) and ``chairprep.sitting.DEFAULT_N_MIN`` are its output.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
import warnings
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

import chairprep
import chairprep.poses
import chairprep.sitting
from chairprep.objects.generate import KINDS, generate

CALIBRATION = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "calibration"

PAPER = {"j_max": 2.0, "l_max": 0.5, "c_min": 4.0, "s_max": 2.0, "ss_min": 0.0}
GRID = {
    "j_max": [2.0, 3.0, 4.0, 5.0],
    "l_max": [0.5, 0.8, 1.2, 1.6, 2.0],
    "c_min": [4.0, 8.0],
    "s_max": [1.0, 2.0],
    "ss_min": [0.0],
    "height_min_frac": [0.15, 0.2, 0.22, 0.24, 0.25, 0.3],
}
N_MINS = [0, 1, 2]


def objects(orientations: int, per_kind: int):
    """(name, mesh, label, check) with check(imagination) -> functional pose and direction right."""
    out = []
    for folder in sorted(CALIBRATION.glob("chair_*")) if CALIBRATION.is_dir() else []:
        original = trimesh.load(folder / f"{folder.name}.obj", force="mesh")
        rows = np.loadtxt(folder / f"{folder.name}_annotation.csv", delimiter=",")
        for k in range(orientations):
            Q = Rotation.random(random_state=k).as_matrix() if k else np.eye(3)
            mesh = trimesh.Trimesh(original.vertices @ Q.T, original.faces, process=False)
            R_ann = rows[1:4] @ Q.T
            z_ann = float(-(mesh.vertices @ R_ann.T)[:, 2].min())

            def check(im, R_ann=R_ann, z_ann=z_ann):
                f = im.functional_pose
                return f is not None and chairprep.poses.functional_pose_correct(f.rotation, f.height, R_ann, z_ann)

            out.append((f"{folder.name}/q{k}", mesh, "chair", check))
    for kind, label in KINDS.items():
        for seed in range(per_kind):
            g = generate(kind, seed)
            # Seed 0 as generated (upright), later seeds handed over in a random orientation Q.
            Q = Rotation.random(random_state=seed).as_matrix() if seed else np.eye(3)
            mesh = trimesh.Trimesh(g.mesh.vertices @ Q.T, g.mesh.faces, process=False)
            upright = g.upright_rotation @ Q.T
            front = None if g.front is None else Q @ g.front

            def check(im, upright=upright, front=front):
                f = im.functional_pose
                if f is None or (f.rotation @ upright.T)[2, 2] < 0.99:
                    return False
                if front is None or not im.sitting_poses:
                    return front is None
                front_world = f.rotation @ front
                d = im.sitting_poses[0].direction
                return bool(np.dot(front_world[:2], d[:2]) / max(np.linalg.norm(front_world[:2]), 1e-9) > np.cos(np.pi / 4))

            out.append((g.name, mesh, label, check))
    return out


def judge(runs, sam, n_min):
    right, margins, rows = 0, [], []
    for name, label, check, im in runs:
        r = im.rejudge(sam=sam, n_min=n_min)
        ns = np.asarray(r.correct_sittings)
        if label == "chair":
            ok = r.is_chair and check(r)
            f = r.functional_index
            margin = int(ns[f] - np.max(np.delete(ns, f), initial=0)) if f is not None else -int(ns.max(initial=0))
        else:
            ok = not r.is_chair
            margin = n_min - int(np.asarray(r.correct_per_orientation).max(initial=0))
        right += ok
        margins.append(margin)
        rows.append((name, label, ok, r.is_chair, r.functional_index, ns.tolist(), margin))
    return right, min(margins), rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--orientations", type=int, default=2, help="initial orientations per reference chair")
    ap.add_argument("--per-kind", type=int, default=1, help="generated objects per kind")
    ap.add_argument("--json", type=Path, help="write the results here")
    # Physics options default to chairprep.imagine's own defaults (not passed unless given).
    ap.add_argument("--substeps", type=int, help="solver substeps of the sitting drops")
    ap.add_argument("--n-positions", type=int, help="drop positions per orientation")
    ap.add_argument("--position-step", type=float, help="their spacing / smallest OBB extent")
    ap.add_argument("--max-time", type=float, help="simulated seconds per drop")
    ap.add_argument("--only", nargs="+", help="objects whose name starts with one of these")
    ap.add_argument("--vary", nargs="+", default=(), metavar="NAME=V1,V2",
                    help="also report the code's defaults with one threshold set to each value")
    args = ap.parse_args(argv)
    variations = []
    for spec in args.vary:
        name, _, values = spec.partition("=")
        if name not in chairprep.sitting.DEFAULT_SAM or not values:
            ap.error(f"--vary wants NAME=V1,V2 with NAME one of {sorted(chairprep.sitting.DEFAULT_SAM)}")
        variations += [(name, float(v)) for v in values.split(",")]
    physics = {k: v for k, v in dict(substeps=args.substeps, n_positions=args.n_positions,
                                     position_step=args.position_step, max_time=args.max_time).items()
               if v is not None}

    runs = []
    t0 = time.perf_counter()
    for name, mesh, label, check in objects(args.orientations, args.per_kind):
        if args.only and not any(name.startswith(o) for o in args.only):
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            # Every drop on every pose: the grid re-judges them all (pruning would hide drops).
            im = chairprep.imagine(mesh, prune=False, **physics)
        runs.append((name, label, check, im))
        print(f"imagined {name:28s} {label:9s} {im.timings['total']:6.1f} s  N_s {list(im.correct_sittings)}", flush=True)
    print(f"{len(runs)} objects in {time.perf_counter() - t0:.0f} s")

    def report(title, sam, n_min):
        right, margin, rows = judge(runs, sam, n_min)
        print(f"\n{title}: {right}/{len(runs)} right, margin {margin}; n_min {n_min}, {sam}")
        for name, label, ok, is_chair, f, ns, m in rows:
            print(f"  {'ok ' if ok else 'BAD'} {name:28s} {label:9s} chair={is_chair!s:5s} functional={f} N_s={ns} margin={m}")
        return right, margin

    report("paper thresholds", PAPER, 3)
    report("defaults in the code", dict(chairprep.sitting.DEFAULT_SAM), chairprep.sitting.DEFAULT_N_MIN)
    for name, value in variations:
        report(f"defaults with {name} = {value:g}", {**chairprep.sitting.DEFAULT_SAM, name: value},
               chairprep.sitting.DEFAULT_N_MIN)
    best = None
    for values in itertools.product(*GRID.values()):
        sam = dict(zip(GRID, values))
        for n_min in N_MINS:
            right, margin, _ = judge(runs, sam, n_min)
            key = (right, margin)
            if best is None or key > best[0]:
                best = (key, sam, n_min)
    (right, margin), sam, n_min = best
    report("best", sam, n_min)
    if args.json:
        args.json.write_text(json.dumps({"best": {"sam": sam, "n_min": int(n_min), "right": int(right),
                                                  "of": len(runs), "margin": int(margin)},
                                         "physics": physics}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
