"""Benchmark of ``chairprep evaluate``: the paper's Table I on generated objects and the reference chairs.

    python benches/bench_evaluate.py [--trials 5] [--per-chair-kind 4] [--per-non-chair-kind 2]
                                     [--workers N] [--methods ...] [--out DIR]

1. Writes a generated dataset (by default 4 objects of each of the 5 chair kinds and 2 of each of
   the 11 non-chair kinds: 20 chairs and 22 non-chairs) and evaluates every method on it with
   ``--trials`` seeded orientations per object, in worker processes.
2. Evaluates the same methods on the reference chairs of ``../shared/data/calibration`` (when
   present), read directly as a dataset folder.

Prints each Table I (Markdown) with the wall time, the machine's load average, and writes the
JSON reports to ``--out``.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_util import load_average  # noqa: E402

from chairprep import datasets, evaluation  # noqa: E402

CALIBRATION = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "calibration"


def run(name: str, dataset, args) -> None:
    from tqdm import tqdm

    bar = tqdm(total=0, unit="trial", desc=name, file=sys.stderr, leave=False)

    def progress(done: int, total: int) -> None:
        bar.total, bar.n = total, done
        bar.refresh()

    load_before = load_average()
    report = evaluation.evaluate(dataset, methods=args.methods, trials=args.trials, seed=args.seed,
                                 workers=args.workers, progress=progress)
    bar.close()
    print(f"\n## {name}  (load average before {load_before}, after {load_average()})\n")
    print(report.markdown())
    out = args.out / f"{name}.json"
    out.write_text(report.to_json(indent=1))
    print(f"\n{len(report.results)} trials in {report.seconds:.0f} s; wrote {out}", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--per-chair-kind", type=int, default=4)
    ap.add_argument("--per-non-chair-kind", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--methods", nargs="+", default=list(evaluation.DEFAULT_METHODS))
    ap.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "chairprep-bench-evaluate")
    ap.add_argument("--skip-generated", action="store_true")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    if not args.skip_generated:
        folder = Path(tempfile.mkdtemp(prefix="chairprep-generated-"))
        ds = datasets.write_generated(folder, per_kind={"chair": args.per_chair_kind,
                                                        "non_chair": args.per_non_chair_kind}, seed=args.seed)
        print(f"generated {len(ds)} objects ({len(ds.chairs)} chairs, {len(ds.non_chairs)} non-chairs) in {folder}")
        run("generated", ds, args)
    if CALIBRATION.is_dir():
        run("reference_chairs", datasets.load(CALIBRATION), args)
    else:
        print(f"reference chairs not found in {CALIBRATION}: skipped")
    return 0


if __name__ == "__main__":
    t0 = time.perf_counter()
    code = main()
    print(f"total {time.perf_counter() - t0:.0f} s")
    raise SystemExit(code)
