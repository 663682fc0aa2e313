"""The paper's real-robot protocol, on the twin: every object in several random initial poses.

The paper (Sec. VI) ran 45 trials on 12 unseen objects: each chair in five functionally unique
random initial poses, each non-chair in a few, and counted correct classifications, chairs
prepared into a functional and accessible pose, and bears seated. :func:`run_trials` does the same
with :func:`chairprep.prepare.prepare` on a dataset (:mod:`chairprep.datasets`) and
:class:`TrialsReport` prints the table next to the paper's numbers.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from .errors import InputError

__all__ = ["PAPER", "Trial", "TrialsReport", "initial_poses", "run_trials"]

#: The paper's results (Table II): classification over 45 trials, preparation and seating over
#: the 30 chair trials.
PAPER = {"classification": 100.0, "preparation": 100.0, "seating": 96.7}

# Two resting poses are functionally the same when the object's up direction, seen from the
# object, differs by less than this (a planar motion apart).
_UNIQUE_ANGLE = math.radians(10.0)


@dataclass
class Trial:
    """One run of :func:`chairprep.prepare.prepare`: the object, its initial pose and the report."""

    name: str
    label: str
    pose_index: int
    initial_rotation: np.ndarray
    outcome: str
    is_chair: bool | None
    prepared: bool
    seated: bool | None
    message: str
    seconds: float
    timings: dict = field(default_factory=dict)

    @property
    def classified(self) -> bool:
        return self.is_chair is not None and self.is_chair == (self.label == "chair")

    def to_dict(self) -> dict:
        return {"name": self.name, "label": self.label, "pose_index": self.pose_index,
                "initial_rotation": np.asarray(self.initial_rotation).tolist(), "outcome": self.outcome,
                "is_chair": self.is_chair, "classified": self.classified, "prepared": self.prepared,
                "seated": self.seated, "message": self.message, "seconds": round(self.seconds, 2),
                "timings": {k: round(v, 3) for k, v in self.timings.items()}}


@dataclass
class TrialsReport:
    """All trials, with the paper's summary measures."""

    trials: list

    def summary(self) -> dict:
        chairs = [t for t in self.trials if t.label == "chair"]
        n = len(self.trials)

        def pct(k, m):
            return 100.0 * k / m if m else float("nan")
        return {
            "trials": n,
            "chair_trials": len(chairs),
            "classification": pct(sum(t.classified for t in self.trials), n),
            "preparation": pct(sum(t.prepared for t in chairs), len(chairs)),
            "seating": pct(sum(bool(t.seated) for t in chairs), len(chairs)),
            "mean_seconds": float(np.mean([t.seconds for t in self.trials])) if n else float("nan"),
            "max_seconds": float(np.max([t.seconds for t in self.trials])) if n else float("nan"),
        }

    def markdown(self) -> str:
        s = self.summary()

        def pct(x: float) -> str:
            return f"{x:.1f}%" if math.isfinite(x) else "n/a"  # no chair trials: no rate
        lines = ["| Measure | chairprep (twin) | Paper (real robots) |", "|---|---|---|",
                 f"| Classification ({s['trials']} trials) | {pct(s['classification'])} | {PAPER['classification']:.1f}% |",
                 f"| Preparation ({s['chair_trials']} chair trials) | {pct(s['preparation'])} | {PAPER['preparation']:.1f}% |",
                 f"| Seating ({s['chair_trials']} chair trials) | {pct(s['seating'])} | {PAPER['seating']:.1f}% |",
                 "", f"Time per trial: mean {s['mean_seconds']:.1f} s, max {s['max_seconds']:.1f} s.", "",
                 "| Object | Label | Pose | Outcome | Classified | Prepared | Seated | Time (s) |",
                 "|---|---|---|---|---|---|---|---|"]
        for t in self.trials:
            lines.append(f"| {t.name} | {t.label} | {t.pose_index} | {t.outcome} | {'yes' if t.classified else 'no'} | "
                         f"{'yes' if t.prepared else 'no'} | {'yes' if t.seated else 'no'} | {t.seconds:.1f} |")
        return "\n".join(lines)

    def to_json(self, **kw) -> str:
        s = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in self.summary().items()}
        return json.dumps({"summary": s, "paper": PAPER, "trials": [t.to_dict() for t in self.trials]}, **kw)


def initial_poses(mesh: Any, n: int, seed: int = 0, *, max_draws: int = 60) -> list[np.ndarray]:
    """Up to ``n`` functionally unique random initial orientations of an object.

    Random rotations (uniform on SO(3), seeded) are dropped on the table
    (:func:`chairprep.perception.place_on_table`); one is kept when the pose it settles in is
    not a planar motion of one already kept (its up direction, seen from the object, differs by
    more than 10 degrees). An object with fewer stable poses than ``n`` gets fewer.

    Returns
    -------
    list of (3, 3) float64
        Release rotations, file frame to world.
    """
    from scipy.spatial.transform import Rotation

    from .mesh import Mesh, load_mesh
    from .perception.scene import place_on_table
    from .robots.workcell import DEFAULT_WORKCELL

    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InputError(f"n must be a positive integer, got {n!r}")
    loaded = mesh if isinstance(mesh, Mesh) else load_mesh(mesh)
    rng = np.random.default_rng(seed)
    kept, ups = [], []
    for i in range(max_draws):
        R = Rotation.random(random_state=rng).as_matrix()
        scene = place_on_table(loaded, R, seed + i, table_size=tuple(DEFAULT_WORKCELL.table_size))
        up = scene.rotation.T @ [0.0, 0.0, 1.0]
        if all(math.acos(max(-1.0, min(1.0, float(up @ u)))) > _UNIQUE_ANGLE for u in ups):
            kept.append(R)
            ups.append(up)
            if len(kept) == n:
                break
    return kept


def run_trials(dataset: Any, *, poses_per_chair: int = 5, poses_per_non_chair: int = 2, seed: int = 0,
               names: Sequence[str] | None = None,
               progress: Callable[[int, int, str], None] | None = None) -> TrialsReport:
    """Run the paper's protocol on a dataset (see the module notes).

    Parameters
    ----------
    dataset : chairprep.datasets.Dataset or path
        Objects with labels and (for chairs) tagged handles.
    poses_per_chair, poses_per_non_chair : int
        Functionally unique initial poses per object (the paper: 5 per chair).
    seed : int
        Seed of the initial poses and of every run.
    names : sequence of str, optional
        Only these objects.
    progress : callable(done, total, name), optional

    Returns
    -------
    TrialsReport
    """
    from . import datasets
    from .mesh import load_mesh
    from .prepare import prepare

    if not isinstance(dataset, datasets.Dataset):
        dataset = datasets.load(dataset)
    objects = [o for o in dataset.objects if names is None or o.name in set(names)]
    if names is not None and len(objects) != len(set(names)):
        missing = sorted(set(names) - {o.name for o in objects})
        raise InputError(f"no such objects in the dataset: {missing}")
    jobs = []
    for k, obj in enumerate(objects):
        n = poses_per_chair if obj.label == "chair" else poses_per_non_chair
        mesh = load_mesh(obj.mesh_path, name=obj.name)
        for i, R in enumerate(initial_poses(mesh, n, seed=seed + 1000 * k)):
            jobs.append((obj, mesh, i, R))
    trials = []
    for j, (obj, mesh, i, R) in enumerate(jobs):
        if progress is not None:
            progress(j, len(jobs), obj.name)
        t = time.perf_counter()
        report = prepare(mesh, handles=obj.handles, rotation=R, seed=seed + j)
        trials.append(Trial(name=obj.name, label=obj.label, pose_index=i, initial_rotation=R,
                            outcome=report.outcome, is_chair=report.is_chair, prepared=report.prepared,
                            seated=report.seated, message=report.message, seconds=time.perf_counter() - t,
                            timings=report.timings))
    if progress is not None:
        progress(len(jobs), len(jobs), "")
    return TrialsReport(trials=trials)
