"""Evaluate functional-pose prediction and chair classification on a dataset (the paper's Table I).

Protocol (Meng et al., section V-A): every object of a :mod:`chairprep.datasets` dataset is
handed over ``trials`` times, each time rotated by a seeded random rotation Q (uniform on SO(3)),
as a robot would meet it lying anywhere. Each method (:data:`chairprep.baselines.METHODS`)
predicts on the rotated mesh; its predicted pose R_pred (rotated frame → world) becomes R_pred·Q
in the object's own file frame and is judged by the authors' criterion against the dataset's
upright pose (:func:`chairprep.poses.functional_pose_correct`: heights within 1 cm, relative
rotation about the vertical only).

- On a chair, a trial succeeds when the method's pose is correct and, for the methods that
  classify, the object is also classified as a chair.
- On a non-chair only the methods that classify run; a trial is right when the object is not
  classified as a chair.

Trials are independent jobs, run in parallel worker processes (``executor="process"``), in this
process (``"serial"``), or on a Ray cluster (``"ray"``, the optional ``ray`` extra, for datasets
too big for one machine). The same dataset, methods, trials and seed give the same report,
whatever the executor and the number of workers.
"""

from __future__ import annotations

import json
import os
import time
import warnings
import zlib
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from .baselines import METHODS, predict
from .datasets import Dataset, load
from .errors import InputError

__all__ = ["TrialResult", "EvaluationReport", "evaluate", "trial_rotation", "DEFAULT_METHODS", "EXECUTORS"]

#: The methods run by default: every one with a predictor.
DEFAULT_METHODS = tuple(name for name, m in METHODS.items() if m.predict is not None)
EXECUTORS = ("process", "serial", "ray")


def trial_rotation(seed: int, name: str, trial: int) -> np.ndarray:
    """The seeded random initial rotation of trial ``trial`` of object ``name`` (uniform on SO(3)).

    It depends on the object's name, not its position in the dataset, so adding objects does not
    change the others' trials."""
    rng = np.random.default_rng([int(seed), zlib.crc32(name.encode()), int(trial)])
    return Rotation.random(random_state=rng).as_matrix()


def _method_seed(seed: int, name: str, trial: int) -> int:
    """The seed a method gets on one trial: like the trial's rotation, per object and trial, so
    that a random method (OBB Random) does not draw the same face for every object."""
    return int(np.random.default_rng([int(seed), zlib.crc32(name.encode()), int(trial), 1]).integers(2**31))


@dataclass(frozen=True)
class TrialResult:
    """One method on one trial of one object.

    ``rotation``/``height``: the predicted functional pose in the object's *file* frame (the
    trial's Q undone), world z up, metres; None when the method proposed none. ``success``: the
    trial is right (see the module docstring). ``error``: the message when the method raised.
    """

    object: str
    label: str
    method: str
    trial: int
    is_chair: bool | None
    pose_correct: bool | None
    success: bool
    seconds: float
    rotation: list | None = None
    height: float | None = None
    error: str | None = None
    info: dict = field(default_factory=dict)


def _run_trial(job: dict) -> dict:
    """One job, in whatever process runs it: load, rotate, predict, undo the rotation, judge.
    The job carries its DatasetObject (picklable), so a worker never re-reads the manifest."""
    obj = job["object"]
    Q = trial_rotation(job["seed"], obj.name, job["trial"])
    base = obj.load_mesh()
    mesh = trimesh.Trimesh(base.vertices @ Q.T, base.faces, process=False)
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            # Intake notes on real scans (not watertight: voxel mass) are expected here.
            warnings.simplefilter("ignore", UserWarning)
            p = predict(job["method"], mesh, seed=_method_seed(job["seed"], obj.name, job["trial"]),
                        threads=job["threads"], **job["method_kwargs"])
    except Exception as e:  # a method failing on one object must not sink the evaluation
        return asdict(TrialResult(obj.name, obj.label, job["method"], job["trial"], None, None, False,
                                  time.perf_counter() - t0, error=f"{type(e).__name__}: {e}"))
    R = None if p.rotation is None else p.rotation @ Q
    pose_ok = None
    if obj.upright_rotation is not None:
        pose_ok = bool(R is not None and obj.functional_pose_correct(R, p.height))
    if obj.is_chair:
        success = bool(pose_ok) and p.is_chair is not False
    else:
        success = p.is_chair is False
    return asdict(TrialResult(obj.name, obj.label, job["method"], job["trial"], p.is_chair, pose_ok, success,
                              p.seconds, None if R is None else R.tolist(), p.height, None, p.info))


@dataclass(frozen=True)
class EvaluationReport:
    """Every trial's result, and the summary in the layout of the paper's Table I."""

    dataset: str
    n_objects: int
    methods: tuple[str, ...]
    trials: int
    seed: int
    results: tuple[TrialResult, ...]
    seconds: float
    executor: str
    workers: int

    def _of(self, method: str, label: str | None = None) -> list[TrialResult]:
        return [r for r in self.results if r.method == method and (label is None or r.label == label)]

    def summary(self) -> list[dict[str, Any]]:
        """Per method: functional-pose success on chairs, classification accuracy on chairs and
        non-chairs (None for methods told it is a chair), trial counts, mean seconds per trial."""
        rows = []
        for name in self.methods:
            m = METHODS[name]
            chairs, others = self._of(name, "chair"), self._of(name, "non_chair")
            rate = lambda rs, f: (sum(f(r) for r in rs) / len(rs)) if rs else None  # noqa: E731
            every = self._of(name)
            rows.append({
                "method": name,
                "title": m.title,
                "functional_pose_success": rate(chairs, lambda r: r.success),
                "chairs_classified": rate(chairs, lambda r: r.is_chair is True) if m.classifies else None,
                "non_chairs_classified": rate(others, lambda r: r.success) if m.classifies else None,
                "chair_trials": len(chairs),
                "non_chair_trials": len(others),
                "errors": sum(r.error is not None for r in every),
                "mean_seconds": float(np.mean([r.seconds for r in every])) if every else None,
                "paper_success": m.paper_success,
            })
        return rows

    def per_object(self) -> list[dict[str, Any]]:
        """Per object and method: successes over trials and the mean seconds."""
        keys = sorted({(r.object, r.label, r.method) for r in self.results},
                      key=lambda k: (k[1] != "chair", k[0], self.methods.index(k[2])))
        rows = []
        for obj, label, method in keys:
            rs = [r for r in self.results if r.object == obj and r.method == method]
            rows.append({"object": obj, "label": label, "method": method, "trials": len(rs),
                         "successes": sum(r.success for r in rs),
                         "errors": sum(r.error is not None for r in rs),
                         "mean_seconds": float(np.mean([r.seconds for r in rs]))})
        return rows

    def markdown(self, per_object: bool = True) -> str:
        """The summary as a Markdown table in the layout of Table I, then per-object rows."""
        pct = lambda x: "n/a" if x is None else f"{100 * x:.1f}%"  # noqa: E731
        lines = [
            f"Dataset `{self.dataset}`: {self.n_objects} objects, {self.trials} "
            f"trials each, seed {self.seed}; {self.seconds:.0f} s on {self.workers} {self.executor} worker(s).",
            "",
            "| Method | Functional pose (chairs) | Chairs classified | Non-chairs classified | s / trial | Paper |",
            "|---|---|---|---|---|---|",
        ]
        for row in self.summary():
            told = "told: chair" if not METHODS[row["method"]].classifies else None
            lines.append(
                f"| {row['title']} | {pct(row['functional_pose_success'])} ({row['chair_trials']}) "
                f"| {told or pct(row['chairs_classified'])} "
                f"| {'not run' if told else pct(row['non_chairs_classified'])} ({row['non_chair_trials']}) "
                f"| {'' if row['mean_seconds'] is None else format(row['mean_seconds'], '.2f')} "
                f"| {pct(row['paper_success'])} |")
        missing = [m for name, m in METHODS.items() if m.predict is None]
        for m in missing:
            lines.append(f"| {m.title} | not built (perception) | | | | {pct(m.paper_success)} |")
        if per_object:
            lines += ["", "| Object | Label | Method | Right / trials | s / trial |", "|---|---|---|---|---|"]
            for r in self.per_object():
                err = f", {r['errors']} errors" if r["errors"] else ""
                lines.append(f"| {r['object']} | {r['label']} | {METHODS[r['method']].title} "
                             f"| {r['successes']} / {r['trials']}{err} | {r['mean_seconds']:.2f} |")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        return {"dataset": self.dataset, "n_objects": self.n_objects, "methods": list(self.methods), "trials": self.trials, "seed": self.seed,
                "seconds": self.seconds, "executor": self.executor, "workers": self.workers,
                "summary": self.summary(), "per_object": self.per_object(),
                "results": [asdict(r) for r in self.results]}

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), default=_json_default, **kw)


def _json_default(x):
    """numpy scalars and arrays in method ``info`` dicts, as JSON numbers and lists."""
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"{type(x).__name__} is not JSON serialisable")


def _jobs(dataset: Dataset, methods: Sequence[str], trials: int, seed: int, threads: int,
          method_kwargs: dict) -> list[dict]:
    jobs = []
    for obj in dataset:
        for k in range(trials):
            for name in methods:
                if not obj.is_chair and not METHODS[name].classifies:
                    continue  # told that it is a chair: nothing to predict on a non-chair
                jobs.append({"object": obj, "trial": k, "method": name,
                             "seed": seed, "threads": threads, "method_kwargs": method_kwargs.get(name, {})})
    return jobs


def _run_process(jobs: list[dict], workers: int, done: Callable[[dict], None]) -> None:
    # spawn: the engine's worker threads do not survive a fork.
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
        futures = [pool.submit(_run_trial, j) for j in jobs]
        for f in as_completed(futures):
            done(f.result())


def _run_ray(jobs: list[dict], workers: int, done: Callable[[dict], None], address: str | None) -> None:
    try:
        import ray
    except ImportError as e:
        raise InputError("executor 'ray' needs Ray: pip install 'chairprep[ray]'") from e
    if not ray.is_initialized():
        # Keep Ray's current handling of GPU visibility (and its warning about changing it) out.
        os.environ.setdefault("RAY_ACCEL_ENV_VAR_OVERRIDE_ON_ZERO", "0")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            ray.init(address=address, num_cpus=None if address else workers, include_dashboard=False,
                     log_to_driver=False, configure_logging=False)
    remote = ray.remote(num_cpus=1)(_run_trial)
    pending = [remote.remote(j) for j in jobs]
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        for r in ready:
            done(ray.get(r))


def evaluate(
    dataset,
    *,
    methods: Iterable[str] | None = None,
    trials: int = 5,
    seed: int = 0,
    executor: str = "process",
    workers: int | None = None,
    ray_address: str | None = None,
    method_kwargs: dict[str, dict] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> EvaluationReport:
    """Evaluate ``methods`` on every object of ``dataset``, ``trials`` seeded orientations each.

    Parameters
    ----------
    dataset : Dataset or path
        A :class:`chairprep.datasets.Dataset` or a folder :func:`chairprep.datasets.load` reads.
    methods : iterable of str, optional
        Keys of :data:`chairprep.baselines.METHODS`; by default :data:`DEFAULT_METHODS`.
    trials : int
        Random initial orientations per object (the paper: 5).
    seed : int
        Seed of the orientations (:func:`trial_rotation`) and of the methods.
    executor : {"process", "serial", "ray"}
        Where the jobs run: a pool of ``workers`` processes, this process, or Ray (a local
        instance with ``workers`` CPUs, or the cluster at ``ray_address``).
    workers : int, optional
        Worker processes (default: CPU count). Each job then simulates on one thread, which
        keeps every core busy without the jobs competing for threads; serial runs use all cores.
    method_kwargs : dict, optional
        Extra keyword arguments per method name, e.g. ``{"imagination": {"n_positions": 4}}``.
    progress : callable, optional
        Called as ``progress(done, total)`` after every finished job.

    Returns
    -------
    EvaluationReport
    """
    if not isinstance(dataset, Dataset):
        dataset = load(dataset)
    methods = tuple(DEFAULT_METHODS if methods is None else ([methods] if isinstance(methods, str) else methods))
    if not methods:
        raise InputError("no method to evaluate")
    for name in methods:
        if name not in METHODS:
            raise InputError(f"unknown method {name!r}; choose from {sorted(METHODS)}")
        if METHODS[name].predict is None:
            raise InputError(f"method {name!r} ({METHODS[name].title}) needs the perception module, not built yet")
    if len(set(methods)) != len(methods):
        raise InputError(f"methods repeat: {list(methods)}")
    if isinstance(trials, bool) or not isinstance(trials, (int, np.integer)) or not 1 <= trials <= 1000:
        raise InputError(f"trials must be an integer in [1, 1000], got {trials!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    if executor not in EXECUTORS:
        raise InputError(f"executor must be one of {EXECUTORS}, got {executor!r}")
    cpus = os.cpu_count() or 1
    if workers is None:
        workers = cpus
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or not 1 <= workers <= 4096:
        raise InputError(f"workers must be a positive integer, got {workers!r}")
    method_kwargs = dict(method_kwargs or {})
    unknown = sorted(set(method_kwargs) - set(methods))
    if unknown:
        raise InputError(f"method_kwargs for methods not evaluated: {unknown}")
    if len(dataset) == 0:
        raise InputError(f"dataset {dataset.name!r} has no objects")

    serial = executor == "serial"
    jobs = _jobs(dataset, methods, int(trials), int(seed), 0 if serial else 1, method_kwargs)
    results: list[dict] = []

    def done(r: dict) -> None:
        results.append(r)
        if progress is not None:
            progress(len(results), len(jobs))

    t0 = time.perf_counter()
    if serial:
        for j in jobs:
            done(_run_trial(j))
    elif executor == "process":
        _run_process(jobs, int(workers), done)
    else:
        _run_ray(jobs, int(workers), done, ray_address)
    order = {(j["object"].name, j["trial"], j["method"]): i for i, j in enumerate(jobs)}
    results.sort(key=lambda r: order[(r["object"], r["trial"], r["method"])])
    return EvaluationReport(
        dataset=dataset.name, n_objects=len(dataset), methods=methods, trials=int(trials), seed=int(seed),
        results=tuple(TrialResult(**r) for r in results), seconds=time.perf_counter() - t0,
        executor=executor, workers=1 if serial else int(workers))
