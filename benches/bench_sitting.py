"""Benchmark of sitting imagination: chairprep (rapier, Rust) vs the same drop protocol in PyBullet.

What is compared
----------------
``chairprep.imagine(mesh)`` with the package defaults runs stable-pose imagination, then one
sitting drop of the articulated agent per (stable pose, yaw orientation, drop position): 8 yaws
x 6 positions per stable pose (the in-between three only on poses where one of the authors' three
sat: ``prune=True``), all in the Rust engine on every core; once more with ``prune=False`` for the
gain of pruning. Its ``timings`` give the
wall-clock seconds of the decomposition (a cache hit here or not), the stable poses, the sitting
drops and the scoring.

The PyBullet side re-runs *the same drops* -- every row of ``Imagination.trials``, in the same
object pose (``object_rotation`` / ``object_position``, canonical mesh frame -> world), with the
same convex pieces (``chairprep.collision.convex_pieces``) as one static compound body, the same
agent scale and the same pelvis start ``[offset, 0, top + 0.15]`` (top = highest mesh vertex in
that pose) -- with the authors' PyBullet protocol (``../shared/data/README.md``, section
``agent/``): the reference URDF agent ``humanoid_reference.urdf`` loaded rotated +90 deg about x
(its y axis up) with ``globalScaling`` = the agent scale, reset to the pre-sitting configuration
C_pre (chest_rotz = pi/10, hip_rotz = pi/2 both sides, knees = -pi/4, others 0), motors off
(velocity control with zero force) except a weak position hold of chest_rotx at 0, lateral
friction 1.0 on the object and the agent (0.3 on chest and head), restitution 0, the
``pybullet_data`` ``plane.urdf`` ground, gravity -9.81 m/s^2, 500 steps at 240 Hz per drop
(2.08 simulated seconds), DIRECT mode.

Figures (one Markdown table per object, all wall-clock)
-------------------------------------------------------
* chairprep: number of stable poses and sitting drops; stable / sitting / scoring / total seconds
  (``Imagination.timings``); per-drop cost = sitting seconds x cores / drops (core-milliseconds
  per drop, since the engine keeps every core busy).
* PyBullet: the time of a seeded random subset of ``--max-drops`` drops (all of them when there
  are fewer), on 1 process and on a ``multiprocessing.Pool(2)`` (spawned workers, each with its
  own client, set up before the clock starts), then per-drop milliseconds and the extrapolation
  per-drop time x all drops. Setup (connecting, loading the URDFs) is not timed on either side
  of the PyBullet runs.
* ratio = PyBullet sitting total (extrapolated) / chairprep sitting seconds: against the
  2-process figure (the fair one, chairprep uses both cores) and against 1 process.
* ``--judge``: how many of the timed PyBullet drops end with the pelvis and both thighs touching
  the object (``getContactPoints``, i.e. within Bullet's 2 cm contact-breaking threshold, the
  distance chairprep's contact counts mirror) and how many with the pelvis, chest or head on the
  floor; beside them chairprep's own figures for the same drops (P_pelvis, P_lthigh, P_rthigh > 0;
  "fell to the floor" among ``reasons``; ``correct``). A rough check that both engines see
  comparable outcomes, not a SAM: PyBullet's outcome is read at step 500, chairprep's when its
  drop stopped (settled, fallen, or 2.5 s).

Run from the repository root (chairprep installed; PyBullet is the ``bench`` extra,
``pip install pybullet==3.2.7``)::

    python benches/bench_sitting.py                                   # kiddie chair + 3 reference chairs
    python benches/bench_sitting.py --objects example:kiddie_chair --max-drops 16
    python benches/bench_sitting.py --max-drops 200 --judge --json /tmp/bench_sitting.json

``--objects`` takes ``example:NAME`` (``chairprep.objects.example``), ``chair_0890`` / ``0891`` /
``0892`` (``../shared/data/calibration``, skipped with a note when absent) or a mesh path.

Caveats
-------
* The ratio is of the same drop *protocol* (same objects, poses, starts, agent scale, friction),
  not of identical dynamics. The engines differ: chairprep simulates at 60 Hz (4 solver iterations)
  for at most 2.5 s and stops a drop early once it has settled or the torso is on the floor;
  PyBullet always runs 500 steps at 240 Hz. PyBullet's ``globalScaling`` scales lengths (and
  inertias by s^2) but not masses, so its agent keeps the URDF's 64 kg at any scale, where
  chairprep scales masses by s^3; chairprep also holds chest_roty and uses its own stiffness for
  the chest hold; the strength of the authors' "weak" chest_rotx hold is not published (here:
  just enough torque to hold the chest's weight at a horizontal lever). *Deviation from the
  authors:* the URDF's joint damping is multiplied by s^2 (as ``globalScaling`` does to the
  inertias); with the URDF's own damping the explicit damping term is unstable for small agents
  (at s = 1/8, the scale of the kiddie chair, the agent flies off tens of metres within the 500
  steps, even dropped alone on the plane). Outcomes can therefore differ drop by drop;
  ``--judge`` shows by how much in aggregate.
* The PyBullet side is favoured: one client per process is reused for every drop (the agent is
  reset and the object moved, nothing is reloaded), and its setup is not timed, while
  chairprep's sitting seconds include building every drop's world.
* Only a subset of drops is timed on PyBullet by default; the per-drop time varies with the
  drop (contacts), so the extrapolation carries sampling error (a few per cent at 96 drops).
* Timings are wall-clock on a possibly shared machine: the load average is printed.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pybullet as p
import pybullet_data

import chairprep
from bench_util import jsonable, load_average
from chairprep.collision import convex_pieces
from chairprep.objects import example as example_object

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pybullet_protocol import _clean_hulls, _mat_to_quat, _write_obj, _write_urdf  # noqa: E402

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
AGENT_URDF = SHARED / "agent" / "humanoid_reference.urdf"
CALIBRATION = SHARED / "calibration"
CHAIRS = ("chair_0890", "chair_0891", "chair_0892")
DEFAULT_OBJECTS = ("example:kiddie_chair",) + CHAIRS
PLANE_URDF = os.path.join(pybullet_data.getDataPath(), "plane.urdf")

HZ = 240.0
STEPS = 500
GRAVITY = -9.81
DROP_HEIGHT = 0.15  # pelvis above the object's top at release, m (the authors' and chairprep's)
PROCESSES = 2
# C_pre, by joint name (all other joints 0)
C_PRE = {"chest_rotz": np.pi / 10, "right_hip_rotz": np.pi / 2, "left_hip_rotz": np.pi / 2,
         "right_knee": -np.pi / 4, "left_knee": -np.pi / 4}
LOW_FRICTION_LINKS = ("chest", "neck")  # chest and head: 0.3
OBJECT_FRICTION = 1.0
AGENT_FRICTION = 1.0
LOW_FRICTION = 0.3
TORSO_LINKS = ("root", "chest", "neck")  # pelvis, chest, head
# URDF link names of the judged links
PELVIS, LTHIGH, RTHIGH = "root", "left_hip", "right_hip"


# ------------------------------------------------------------------ PyBullet side
class PyBulletSitting:
    """One DIRECT client holding the ground, the object (static compound of the given convex
    hulls, canonical frame) and the scaled reference agent; ``drop`` re-runs one drop."""

    def __init__(self, hulls, agent_scale: float):
        self.cid = p.connect(p.DIRECT)
        cid = self.cid
        self._tmp = tempfile.TemporaryDirectory(prefix="chairprep_pb_sit_")
        p.setTimeStep(1.0 / HZ, physicsClientId=cid)
        p.setGravity(0.0, 0.0, GRAVITY, physicsClientId=cid)
        self.plane = p.loadURDF(PLANE_URDF, physicsClientId=cid)
        p.changeDynamics(self.plane, -1, restitution=0.0, physicsClientId=cid)
        # The object: one o-group per hull -> Bullet's URDF importer makes one compound of exactly
        # these convex hulls (see benches/pybullet_protocol.py); mass 0 and a fixed base: static.
        obj_path = os.path.join(self._tmp.name, "hulls.obj")
        urdf_path = os.path.join(self._tmp.name, "obj.urdf")
        _write_obj(obj_path, _clean_hulls(hulls))
        _write_urdf(urdf_path, "hulls.obj", 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                    OBJECT_FRICTION)
        self.obj = p.loadURDF(urdf_path, useFixedBase=True, physicsClientId=cid)
        p.changeDynamics(self.obj, -1, lateralFriction=OBJECT_FRICTION, restitution=0.0, physicsClientId=cid)

        self.base_quat = p.getQuaternionFromEuler([np.pi / 2, 0.0, 0.0])  # URDF y up -> world z up
        self.agent = p.loadURDF(str(AGENT_URDF), [0.0, 0.0, 2.0], self.base_quat,
                                globalScaling=float(agent_scale), physicsClientId=cid)
        n = p.getNumJoints(self.agent, physicsClientId=cid)
        self.link = {}
        self.revolute = []
        self.q_pre = []
        for j in range(n):
            info = p.getJointInfo(self.agent, j, physicsClientId=cid)
            jname, jtype, lname = info[1].decode(), info[2], info[12].decode()
            self.link[lname] = j  # link index = index of its parent joint
            if jtype == p.JOINT_REVOLUTE:
                self.revolute.append(j)
                self.q_pre.append(float(C_PRE.get(jname, 0.0)))
                # globalScaling scales the links' inertias by s^2 but not the joint damping; at the
                # URDF's damping the explicit damping term is unstable for small agents (measured:
                # at s = 1/8 the agent dropped alone on the plane flies off tens of metres). Scale
                # it by s^2 too, which keeps every joint's damping time constant I/c of the URDF.
                p.changeDynamics(self.agent, j, jointDamping=float(info[6]) * float(agent_scale) ** 2,
                                 physicsClientId=cid)
            if jname == "chest_rotx":
                self.chest_rotx = j
        self.all_joints = list(range(n))
        for lk in [-1] + self.all_joints:
            name = None if lk < 0 else p.getJointInfo(self.agent, lk, physicsClientId=cid)[12].decode()
            fr = LOW_FRICTION if name in LOW_FRICTION_LINKS else AGENT_FRICTION
            p.changeDynamics(self.agent, lk, lateralFriction=fr, restitution=0.0, physicsClientId=cid)
        # Weak chest_rotx hold: just the torque of the chest's weight at a horizontal lever.
        chest = self.link["chest"]
        chest_mass = p.getDynamicsInfo(self.agent, chest, physicsClientId=cid)[0]
        # lever: the chest's centre of mass from its joint (0.48 x scale in the URDF)
        lever = float(np.linalg.norm(p.getDynamicsInfo(self.agent, chest, physicsClientId=cid)[3]))
        self.chest_hold_force = float(chest_mass * -GRAVITY * lever)
        self._motors()

    def _motors(self) -> None:
        cid = self.cid
        p.setJointMotorControlArray(self.agent, self.revolute, p.VELOCITY_CONTROL,
                                    forces=[0.0] * len(self.revolute), physicsClientId=cid)
        p.setJointMotorControl2(self.agent, self.chest_rotx, p.POSITION_CONTROL, targetPosition=0.0,
                                force=self.chest_hold_force, physicsClientId=cid)

    def drop(self, R_obj, t_obj, pelvis_start, judge: bool = False):
        """One drop: object at (R_obj, t_obj), pelvis (agent base) at ``pelvis_start``.
        Returns None, or with ``judge`` a dict of contact flags at the end."""
        cid = self.cid
        # Reuse, don't reload: moving the static object and resetting the agent is much cheaper than
        # loading URDFs per drop (this favours PyBullet; chairprep builds a fresh world per drop).
        p.resetBasePositionAndOrientation(self.obj, [float(v) for v in t_obj], _mat_to_quat(R_obj),
                                          physicsClientId=cid)
        p.resetBasePositionAndOrientation(self.agent, [float(v) for v in pelvis_start], self.base_quat,
                                          physicsClientId=cid)
        p.resetBaseVelocity(self.agent, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=cid)
        for j, q in zip(self.revolute, self.q_pre):
            p.resetJointState(self.agent, j, q, 0.0, physicsClientId=cid)
        self._motors()
        step = p.stepSimulation
        for _ in range(STEPS):
            step(physicsClientId=cid)
        if not judge:
            return None

        def touching(other, link):
            return len(p.getContactPoints(self.agent, other, linkIndexA=self.link[link], physicsClientId=cid)) > 0

        return {
            "pelvis": touching(self.obj, PELVIS),
            "lthigh": touching(self.obj, LTHIGH),
            "rthigh": touching(self.obj, RTHIGH),
            "fell": any(touching(self.plane, lk) for lk in TORSO_LINKS),
        }

    def close(self) -> None:
        p.disconnect(self.cid)
        self._tmp.cleanup()


# worker process state (Pool initializer)
_WORKER: PyBulletSitting | None = None


def _worker_init(hulls, agent_scale: float) -> None:
    global _WORKER
    _WORKER = PyBulletSitting(hulls, agent_scale)


def _worker_ready(_) -> int:
    time.sleep(0.2)  # hold this worker so that the other one takes the second task
    return os.getpid()


def _worker_drop(args):
    R, t, start, judge = args
    return _WORKER.drop(R, t, start, judge)


# ------------------------------------------------------------------ objects
def load_object(name: str):
    """(display name, chairprep.Mesh) or (name, None) with a printed note when absent."""
    if name.startswith("example:"):
        ex = name.split(":", 1)[1]
        return name, chairprep.load_mesh(example_object(ex), name=ex)
    if name in CHAIRS:
        path = CALIBRATION / name / f"{name}.obj"
    else:
        path = Path(name)
    if not path.is_file():
        print(f"(skipped {name}: {path} not found)", flush=True)
        return name, None
    return name, chairprep.load_mesh(str(path))


def drop_specs(mesh, trials) -> list[tuple[np.ndarray, np.ndarray, list[float]]]:
    """(object rotation, object position, pelvis start) per drop of ``Imagination.trials``."""
    R_all = np.asarray(trials["object_rotation"], dtype=np.float64)
    t_all = np.asarray(trials["object_position"], dtype=np.float64)
    off = np.asarray(trials["offset"], dtype=np.float64)
    V = np.asarray(mesh.vertices, dtype=np.float64)
    out = []
    for R, t, o in zip(R_all, t_all, off):
        top = float((V @ R[2] + t[2]).max())  # highest vertex in the drop's world
        out.append((R, t, [float(o), 0.0, top + DROP_HEIGHT]))
    return out


# ------------------------------------------------------------------ one object
def bench_object(name: str, max_drops: int, seed: int, judge: bool) -> dict | None:
    name, mesh = load_object(name)
    if mesh is None:
        return None
    print(f"[{name}] chairprep.imagine ...", flush=True)
    im = chairprep.imagine(mesh)
    # The same imagination without pruning, for the gain of the two passes (same verdict).
    every = chairprep.imagine(mesh, prune=False)
    trials = im.trials
    n_drops = int(len(trials["offset"]))
    pieces = convex_pieces(mesh.vertices, mesh.faces, mesh.digest).pieces
    hulls = [(np.asarray(v), np.asarray(f)) for v, f in pieces]
    specs = drop_specs(mesh, trials)
    rng = np.random.default_rng(seed)
    k = min(max_drops, n_drops)
    subset = np.sort(rng.choice(n_drops, size=k, replace=False)) if k < n_drops else np.arange(n_drops)
    tasks = [(specs[i][0], specs[i][1], specs[i][2], judge) for i in subset]
    print(f"[{name}] {len(im.stable_poses)} stable poses, {n_drops} drops, chairprep sitting "
          f"{im.timings['sitting']:.2f} s; PyBullet: {k} drops on 1 process ...", flush=True)

    # --- 1 process
    sim = PyBulletSitting(hulls, im.agent_scale)
    try:
        t0 = time.perf_counter()
        c0 = time.process_time()
        outcomes = [sim.drop(*t) for t in tasks]
        pb1 = time.perf_counter() - t0
        pb1_cpu = time.process_time() - c0
        hold = sim.chest_hold_force
    finally:
        sim.close()

    # --- 2 processes, each with its own client, set up before the clock starts
    print(f"[{name}] PyBullet: {k} drops on {PROCESSES} processes ...", flush=True)
    ctx = mp.get_context("spawn")
    with ctx.Pool(PROCESSES, initializer=_worker_init, initargs=(hulls, im.agent_scale)) as pool:
        pids = set(pool.map(_worker_ready, range(PROCESSES), chunksize=1))
        t0 = time.perf_counter()
        outcomes2 = pool.map(_worker_drop, tasks, chunksize=1)
        pb2 = time.perf_counter() - t0

    cores = os.cpu_count() or 1
    row = {
        "object": name,
        "stable_poses": len(im.stable_poses),
        "drops": n_drops,
        "agent_scale": im.agent_scale,
        "agent_height": im.agent_height,
        "is_chair": im.is_chair,
        "timings": dict(im.timings),
        "every_drop": {"drops": int(len(every.trials["offset"])), "sitting_s": every.timings["sitting"],
                       "total_s": every.timings["total"],
                       "same_verdict": (every.is_chair, every.functional_index) == (im.is_chair, im.functional_index)},
        "chairprep_drop_ms": 1e3 * im.timings["sitting"] * cores / n_drops,
        "cores": cores,
        "pb_timed_drops": k,
        "pb_1proc_s": pb1,
        "pb_1proc_cpu_s": pb1_cpu,
        "pb_2proc_s": pb2,
        "pb_2proc_workers": len(pids),
        "pb_drop_ms": 1e3 * pb1 / k,
        "pb_drop_ms_2proc_wall": 1e3 * pb2 / k,
        "pb_1proc_all_s": pb1 / k * n_drops,
        "pb_2proc_all_s": pb2 / k * n_drops,
        "chest_hold_Nm": hold,
    }
    row["ratio_2proc"] = row["pb_2proc_all_s"] / im.timings["sitting"]
    row["ratio_1proc"] = row["pb_1proc_all_s"] / im.timings["sitting"]
    if judge:
        sat = [o["pelvis"] and o["lthigh"] and o["rthigh"] for o in outcomes]
        sat2 = [o["pelvis"] and o["lthigh"] and o["rthigh"] for o in outcomes2]
        pos = lambda key: np.asarray(trials[key])[subset] > 0  # noqa: E731
        cp_sat = pos("P_pelvis") & pos("P_lthigh") & pos("P_rthigh")
        row["judge"] = {
            "pb_sat": int(sum(sat)),
            "pb_sat_2proc_run": int(sum(sat2)),
            "pb_fell": int(sum(o["fell"] for o in outcomes)),
            "chairprep_sat": int(cp_sat.sum()),
            "chairprep_fell": int(_fell(trials)[subset].sum()),
            "chairprep_correct": int(np.asarray(trials["correct"])[subset].sum()),
            "both_sat": int(np.sum(np.asarray(sat) & cp_sat)),
            "pb_pelvis": int(sum(o["pelvis"] for o in outcomes)),
            "pb_both_thighs": int(sum(o["lthigh"] and o["rthigh"] for o in outcomes)),
            "chairprep_pelvis": int(pos("P_pelvis").sum()),
            "chairprep_both_thighs": int((pos("P_lthigh") & pos("P_rthigh")).sum()),
            "n": k,
        }
    return row


def _fell(trials) -> np.ndarray:
    """chairprep's per-drop "fell to the floor" flag (from ``reasons`` when there is no ``fell`` column)."""
    if "fell" in trials:
        return np.asarray(trials["fell"], dtype=bool)
    return np.array([any("fell" in r for r in reasons) for reasons in trials["reasons"]], dtype=bool)


# ------------------------------------------------------------------ report
def table(r: dict) -> str:
    t = r["timings"]
    k, n = r["pb_timed_drops"], r["drops"]
    ext = "" if k == n else f" (extrapolated from {k})"
    lines = [
        f"### {r['object']}  (agent scale {r['agent_scale']:.3f}, height {r['agent_height']:.2f} m, "
        f"chair: {r['is_chair']})",
        "",
        "| figure | value |",
        "|---|---:|",
        f"| stable poses | {r['stable_poses']} |",
        f"| sitting drops | {n} |",
        f"| chairprep decomposition s | {t['decomposition']:.3f} |",
        f"| chairprep stable s | {t['stable']:.3f} |",
        f"| chairprep sitting s | {t['sitting']:.3f} |",
        f"| chairprep scoring s | {t['scoring']:.3f} |",
        f"| chairprep total s | {t['total']:.3f} |",
        f"| chairprep without pruning (prune=False): drops, sitting s, total s, same verdict | "
        f"{r['every_drop']['drops']}, {r['every_drop']['sitting_s']:.3f}, {r['every_drop']['total_s']:.3f}, "
        f"{r['every_drop']['same_verdict']} |",
        f"| PyBullet drops timed | {k} of {n} |",
        f"| PyBullet per-drop ms (1 process) | {r['pb_drop_ms']:.1f} |",
        f"| PyBullet timed s, 1 process | {r['pb_1proc_s']:.2f} |",
        f"| PyBullet timed s, {PROCESSES} processes | {r['pb_2proc_s']:.2f} |",
        f"| PyBullet sitting total s, 1 process{ext} | {r['pb_1proc_all_s']:.2f} |",
        f"| PyBullet sitting total s, {PROCESSES} processes{ext} | {r['pb_2proc_all_s']:.2f} |",
        f"| **ratio PyBullet {PROCESSES}-process / chairprep sitting** | **{r['ratio_2proc']:.1f}x** |",
        f"| ratio PyBullet 1-process / chairprep sitting | {r['ratio_1proc']:.1f}x |",
        f"| per-drop ms: chairprep (sitting s x {r['cores']} cores / drops) vs PyBullet (1 process) | "
        f"{r['chairprep_drop_ms']:.1f} vs {r['pb_drop_ms']:.1f} |",
    ]
    if "judge" in r:
        j = r["judge"]
        lines += [
            f"| judge, {j['n']} drops: pelvis + both thighs on the object, PyBullet / chairprep / both | "
            f"{j['pb_sat']} / {j['chairprep_sat']} / {j['both_sat']} |",
            f"| judge: pelvis on the object, PyBullet / chairprep | {j['pb_pelvis']} / {j['chairprep_pelvis']} |",
            f"| judge: both thighs on the object, PyBullet / chairprep | "
            f"{j['pb_both_thighs']} / {j['chairprep_both_thighs']} |",
            f"| judge: torso on the floor, PyBullet / chairprep fell | {j['pb_fell']} / {j['chairprep_fell']} |",
            f"| judge: chairprep SAM-correct among them | {j['chairprep_correct']} |",
        ]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", nargs="+", default=list(DEFAULT_OBJECTS), metavar="OBJ",
                    help="example:NAME, chair_0890/0891/0892, or a mesh path (default: kiddie chair + 3 chairs)")
    ap.add_argument("--max-drops", type=int, default=96, metavar="N",
                    help="PyBullet drops timed per object, a seeded random subset (default 96)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the subset (default 0)")
    ap.add_argument("--judge", action="store_true",
                    help="count PyBullet drops ending with pelvis and both thighs on the object")
    ap.add_argument("--json", metavar="OUT", help="write every figure to this JSON file")
    args = ap.parse_args(argv)
    if args.max_drops < 1:
        ap.error("--max-drops must be >= 1")
    if not AGENT_URDF.is_file():
        print(f"reference agent {AGENT_URDF} not found: nothing to compare against")
        return 0

    load_start = load_average()
    rows = [r for r in (bench_object(o, args.max_drops, args.seed, args.judge) for o in args.objects)
            if r is not None]
    env = (f"chairprep {chairprep.__version__}, PyBullet API {p.getAPIVersion()}, Python "
           f"{platform.python_version()}, {os.cpu_count()} cores, {platform.machine()}; PyBullet {STEPS} "
           f"steps at {HZ:.0f} Hz per drop, DIRECT; 1-min load average {load_start:.2f} at start, "
           f"{load_average():.2f} at end")
    print(f"\n## Sitting imagination benchmark: chairprep vs PyBullet\n\n{env}\n")
    for r in rows:
        print(table(r) + "\n")
    if args.json:
        Path(args.json).write_text(json.dumps(jsonable({"environment": env, "objects": rows}), indent=1))
        print(f"figures written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
