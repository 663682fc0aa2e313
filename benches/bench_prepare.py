"""Benchmark of the whole task: the paper's robot protocol on the twin (``chairprep trials``).

What is measured
----------------
:func:`chairprep.trials.run_trials` on a generated dataset (``datasets.write_generated``: the chair
kinds with their tagged handles and the non-chair kinds, ``--per-kind`` of each): every chair in
``--poses-per-chair`` functionally unique random initial poses, every non-chair in
``--poses-per-non-chair``; each trial is one :func:`chairprep.prepare.prepare` run (scan,
reconstruct, imagine, turn, rescan, fuse, imagine, accessibility, reorient, walk, seat, judge).
Printed: the Table II-style summary (classification over all trials, preparation and seating
over the chair trials) next to the paper's numbers, every trial's outcome, and the mean time of
every stage -- where the time goes. Targets: 100 % classification, 100 % preparation, seating at
least 96.7 %, one trial under 60 s on 2 cores.

With ``--calibration DIR`` the reference chairs of ``../shared/data/calibration`` (adult-size,
0.8-1.3 m, no handles) are added, made into child-size chairs the workcell can take:
:func:`chairprep.objects.fit_handles` scales each uniformly to 0.55 m tall in its annotated
upright pose, turns it to face +x and fits four tagged grasp bars under its seat like the
generated chairs'. They are written to a temporary dataset folder (the ``manifest.json`` format of
:mod:`chairprep.datasets`: upright rotation the identity, the handles in the mesh frame) and run
like the generated chairs, ``--poses-per-chair`` seeded poses each. A chair whose handles cannot
be fitted (the message says why) appears as one failed trial, counted as not classified and not
prepared.

Run from the repository root (chairprep installed)::

    python benches/bench_prepare.py                          # 5 chair kinds x 2 poses + 4 non-chairs x 1
    python benches/bench_prepare.py --poses-per-chair 5 --poses-per-non-chair 2 --json /tmp/trials.json
    python benches/bench_prepare.py --kinds four_leg_chair stool --poses-per-chair 1
    python benches/bench_prepare.py --kinds four_leg_chair --calibration ../shared/data/calibration
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

DEFAULT_NON_CHAIRS = ("stool", "box", "bucket", "table")


def write_calibration_set(src, dst: Path):
    """Child-size copies of the calibration chairs with fitted handles, as a dataset folder.

    Returns ``(dataset or None, failures)``: the dataset loaded back (None if no chair could be
    fitted) and a list of ``(name, message)`` for the chairs whose handles could not be fitted.
    """
    from types import SimpleNamespace

    from chairprep import datasets
    from chairprep.errors import InputError
    from chairprep.objects import fit_handles

    objects, failures = [], []
    for obj in datasets.load(src):
        try:
            mesh, handles = fit_handles(obj.load_mesh(), obj.upright_rotation)
        except InputError as exc:
            failures.append((obj.name, f"handles could not be fitted: {exc}"))
            continue
        fit = mesh.metadata["fit_handles"]
        # fit_handles returns the chair in its upright chair frame: the upright rotation is I.
        objects.append(SimpleNamespace(
            name=obj.name, mesh=mesh, label="chair", kind="calibration", upright_rotation=np.eye(3),
            handles=handles,
            metadata={"source": str(obj.mesh_path), "scale": fit["scale"], "seat_height": fit["seat_height"],
                      "height": fit["height"], "mount_gaps": fit["mount_gaps"],
                      "T_chair_from_file": np.asarray(fit["T_chair_from_file"]).tolist()}))
    if not objects:
        return None, failures
    return datasets.write(dst, objects, name="calibration_child_size", overwrite=True,
                          description=f"{src}: scaled to child size, handles fitted by chairprep.objects.fit_handles"
                          ), failures


def main(argv=None) -> int:
    from chairprep import datasets
    from chairprep.objects.generate import KINDS
    from chairprep.trials import Trial, TrialsReport, run_trials

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kinds", nargs="+", help="object kinds (default: every chair kind and %s)" % ", ".join(DEFAULT_NON_CHAIRS))
    ap.add_argument("--per-kind", type=int, default=1)
    ap.add_argument("--poses-per-chair", type=int, default=2)
    ap.add_argument("--poses-per-non-chair", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--calibration", metavar="DIR", help="also the reference chairs (calibration folder layout)")
    ap.add_argument("--json", metavar="OUT")
    args = ap.parse_args(argv)

    kinds = args.kinds or [k for k, label in KINDS.items() if label == "chair"] + list(DEFAULT_NON_CHAIRS)
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        ds = datasets.write_generated(Path(tmp) / "set", kinds=kinds, per_kind=args.per_kind, seed=args.seed)

        def progress(done, total, name):
            print(f"[{done}/{total}] {name} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
        report = run_trials(ds, poses_per_chair=args.poses_per_chair, poses_per_non_chair=args.poses_per_non_chair,
                            seed=args.seed, progress=progress)
        trials = list(report.trials)
        if args.calibration:
            cal_set, failures = write_calibration_set(args.calibration, Path(tmp) / "calibration")
            if cal_set is not None:
                cal = run_trials(cal_set, poses_per_chair=args.poses_per_chair, seed=args.seed, progress=progress)
                trials += cal.trials
            for name, message in failures:
                trials.append(Trial(name=name, label="chair", pose_index=0, initial_rotation=np.eye(3), outcome="failed",
                                    is_chair=None, prepared=False, seated=None, message=message, seconds=0.0))
    report = TrialsReport(trials=trials)
    print(report.markdown())
    stage_times = defaultdict(list)
    for t in report.trials:
        for k, v in t.timings.items():
            stage_times[k].append(v)
    print("\n| Stage | mean s | max s | trials |\n|---|---|---|---|")
    for k, v in stage_times.items():
        print(f"| {k} | {np.mean(v):.2f} | {np.max(v):.2f} | {len(v)} |")
    outcomes = defaultdict(int)
    for t in report.trials:
        outcomes[t.outcome] += 1
    print("\noutcomes: " + ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items())))
    print(f"\nwall time {time.perf_counter() - t0:.0f} s; load average before {load0[0]:.2f}, after {os.getloadavg()[0]:.2f}")
    for t in report.trials:
        if t.outcome not in ("seated", "not_a_chair"):
            print(f"  {t.name} pose {t.pose_index}: {t.outcome}: {t.message}")
    if args.json:
        Path(args.json).write_text(report.to_json(indent=2))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
