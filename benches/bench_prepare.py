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

With ``--calibration DIR`` the reference chairs of ``../shared/data/calibration`` are added; they
are adult-size (0.8-1 m) and have no handles, so the workcell refuses them as too big for the
arm: a clear result, counted as not classified and not prepared.

Run from the repository root (chairprep installed)::

    python benches/bench_prepare.py                          # 5 chair kinds x 2 poses + 4 non-chairs x 1
    python benches/bench_prepare.py --poses-per-chair 5 --poses-per-non-chair 2 --json /tmp/trials.json
    python benches/bench_prepare.py --kinds four_leg_chair stool --poses-per-chair 1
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


def main(argv=None) -> int:
    from chairprep import datasets
    from chairprep.objects.generate import KINDS
    from chairprep.trials import TrialsReport, run_trials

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
            cal = run_trials(args.calibration, poses_per_chair=1, seed=args.seed, progress=progress)
            trials += cal.trials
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
