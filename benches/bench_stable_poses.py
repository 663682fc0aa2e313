"""Benchmark of stable-pose imagination: chairprep (rapier) vs the PyBullet protocol vs trimesh.

Run from the repository root, with chairprep installed (``pip install -e . --no-build-isolation``)::

    python benches/bench_stable_poses.py                       # everything, about 1 min on 2 cores
    python benches/bench_stable_poses.py --objects chair_0890 cuboid --repeats 5
    python benches/bench_stable_poses.py --skip-pybullet --json /tmp/bench.json

A benchmark, not a test: it prints its figures and a PASS/FAIL line per target, and exits 0
unless it crashes. The objects are the three reference chairs of ``../shared/data/calibration``
(skipped with a note when absent) and the four built-in example shapes of
:mod:`chairprep.objects`. Timings are wall-clock: on a shared machine, check the load average
printed in the heading and the CPU seconds of the "Work" table.

What each figure means
----------------------
faces, pieces
    Triangles of the loaded (cleaned, canonicalised) mesh; convex collision pieces the engine
    simulates (V-HACD for non-convex objects, the hull itself for convex ones).
decomposition first / disk / memory
    ``convex_pieces`` wall time: the first call (a real V-HACD run: by default the script points
    ``CHAIRPREP_CACHE_DIR`` at a fresh temporary folder, so it is never a cache hit; pass
    ``--user-cache`` to use the normal cache), a disk-cache hit (memory cache cleared) and a
    memory-cache hit, which is what every timed imagination pays.
chairprep s (best/median)
    ``StablePoseResult.seconds`` of ``imagine_stable_poses(mesh)`` with the package defaults
    (15 x 15 = 225 drops, all cores, decomposition cached): wall time of the drops only, best and
    median of ``--repeats`` calls. "call s" (Work table) is the median wall time of the whole
    Python call (cache lookup, drops, conversion); the < 0.5 s target is checked on it.
PyBullet s, ratio
    ``benches/pybullet_protocol.py`` (the paper authors' protocol: 240 Hz, 1200 steps per drop,
    15 x 15 orientations, random horizontal gravity) on the SAME convex pieces and the SAME mass
    properties (canonical frame): wall time of its drops only. ratio = PyBullet drop seconds /
    chairprep median drop seconds (like for like: neither includes setup).
trimesh s (ratio)
    ``trimesh.poses.compute_stable_poses(mesh.to_trimesh(), center_mass=COM, n_samples=1)``, and
    trimesh seconds / chairprep median drop seconds. NB trimesh is a quasi-static analysis of the
    convex hull's facets, not a drop simulation: a speed reference and, in the coset report, a
    witness of which poses are statically stable.
Work table
    Median call seconds and process CPU seconds (all threads) of chairprep; simulated seconds per
    drop (chairprep stops a drop when it has settled, at the latest after 10 s; PyBullet always
    simulates 1200 / 240 = 5 s); PyBullet CPU seconds; CPU ratio = PyBullet / chairprep CPU
    seconds, a per-core comparison that other load on the machine distorts less than wall time.
cosets chairprep / PyBullet / common
    Stable-pose cosets each engine finds, and how many pair up one to one. Two cosets match when
    ``chairprep.perceptible_difference(R1, R2) < 0.05`` rad and their centre-of-mass heights
    differ by less than 11 mm (the cosets' own 10 mm plus 1 mm for Bullet's collision margin,
    which rests every PyBullet pose about 1 mm higher); rotations are compared in the canonical
    frame. Each unmatched coset is listed with its probability and the evidence for its cause:
    the nearest coset of the other engine (a "split" is the same pose clustered into two cosets),
    whether trimesh calls it statically stable, how far inside the pieces' support polygon its COM
    projects (under 20 mm: marginal), whether chairprep finds it at PyBullet's friction
    (1.0 instead of chairprep's 0.8; restitution is effectively 0 in both, since Bullet multiplies
    the object's 0.1 by the plane's 0), whether the other engine's unsettled drops end in it,
    whether chairprep finds it with other perturbation seeds, and how rare it is. Unsettled drops
    of each engine are also located among the other engine's cosets.
memory
    A fresh child process imports chairprep, loads the largest chair and warms its decomposition,
    then runs one imagination. Reported: ``ru_maxrss`` before the call (peak of imports and
    loading) and after it; the RSS at the call's start; the peak RSS during the call (the kernel's
    peak counter is reset just before the call through ``/proc/self/clear_refs`` when allowed, so
    the loader's earlier peak does not hide it) and its increase over the start. The < 300 MB
    target is checked on the absolute peak RSS during the call.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

import chairprep
from bench_util import jsonable, load_average
from chairprep import objects
from chairprep.collision import clear_memory_cache, convex_pieces

HERE = Path(__file__).resolve().parent
CALIBRATION = HERE.parent.parent / "shared" / "data" / "calibration"
CHAIRS = ("chair_0890", "chair_0891", "chair_0892")
EXAMPLES = ("cuboid", "tetrahedron", "triangular_prism", "toy_chair")

TARGET_CHAIR_SECONDS = 0.5
TARGET_SPEEDUP = 30.0
TARGET_PEAK_MB = 300.0

# The paper's protocol: 1200 steps at 240 Hz per drop (always 5 simulated seconds) and friction
# 1.0 (object 1 x plane 1), where chairprep defaults to 0.8.
PYBULLET_STEPS = 1200
PYBULLET_HZ = 240.0
PYBULLET_FRICTION = 1.0

# Coset matching: chairprep's own coset tolerances (0.05 rad, 0.01 m) plus 1 mm, because Bullet's
# 1 mm collision margin rests every PyBullet pose that much higher.
MATCH_ANGLE = 0.05
MATCH_DZ = 0.011
# Support polygon of a pose: the pieces' vertices within this height of the lowest one. A COM
# projection less than MARGINAL_SUPPORT inside it is a marginal pose (tips under a small push).
SUPPORT_BAND = 0.003
MARGINAL_SUPPORT = 0.02
# A coset that at most this many drops land in is "rare": it sits at the edge of a landing basin,
# and which side of the edge a drop falls to depends on the perturbation, not on the engine.
RARE_COUNT = 3


# ------------------------------------------------------------------------------------- objects
def load_object(name: str):
    """The named object as a chairprep Mesh, or None when a reference chair is absent."""
    if name in CHAIRS:
        path = CALIBRATION / name / f"{name}.obj"
        if not path.is_file():
            return None
        with warnings.catch_warnings():
            # The calibration chairs are open meshes, so load_mesh warns that their mass comes
            # from a voxel fill: expected here, and it would drown the benchmark's output.
            warnings.simplefilter("ignore", UserWarning)
            return chairprep.load_mesh(path)
    return chairprep.load_mesh(objects.example(name), name=name)


def mesh_pieces(mesh):
    return convex_pieces(mesh.vertices, mesh.faces, mesh.digest)


# ------------------------------------------------------------------------------------- timings
def time_decomposition(mesh) -> dict:
    """First call, disk-cache hit and memory-cache hit of the convex decomposition."""
    t0 = time.perf_counter()
    first = mesh_pieces(mesh)
    t_first = time.perf_counter() - t0
    # Clearing the memory cache makes the next call read the disk cache; the other objects'
    # entries are on disk too, so nothing is lost but a reload.
    clear_memory_cache()
    t0 = time.perf_counter()
    mesh_pieces(mesh)
    t_disk = time.perf_counter() - t0
    t0 = time.perf_counter()
    mesh_pieces(mesh)
    t_memory = time.perf_counter() - t0
    return {"method": first.method, "n_pieces": len(first), "first_from_cache": first.from_cache,
            "first_s": t_first, "disk_s": t_disk, "memory_s": t_memory}


def time_imagination(mesh, repeats: int, **kwargs):
    """Best/median drop seconds, call wall time and process CPU time of ``repeats`` imaginations."""
    drops, calls, cpus, results = [], [], [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        res = chairprep.imagine_stable_poses(mesh, **kwargs)
        calls.append(time.perf_counter() - t0)
        # CPU seconds of all threads: the work done, which other load on a shared machine does
        # not inflate the way it inflates wall time.
        cpus.append(time.process_time() - c0)
        drops.append(res.seconds)
        results.append(res)
    # Same seed, same result: a repeat that differed would mean the repeats timed different work.
    signature = [tuple(p.count for p in r.poses) for r in results]
    timing = {
        "drop_best_s": min(drops),
        "drop_median_s": statistics.median(drops),
        "call_best_s": min(calls),
        "call_median_s": statistics.median(calls),
        "cpu_median_s": statistics.median(cpus),
        "drop_s": drops,
        "call_s": calls,
        "deterministic": all(s == signature[0] for s in signature),
    }
    return timing, results[-1]


def run_pybullet(mesh, pieces) -> dict:
    if str(HERE) not in sys.path:
        sys.path.insert(0, str(HERE))  # pybullet_protocol.py lives next to this script
    from pybullet_protocol import pybullet_stable_poses

    mp = mesh.mass_properties
    # Canonical frame on both sides: the pieces come from mesh.vertices and the mass properties
    # are the canonical mesh's, exactly what chairprep's engine receives.
    return pybullet_stable_poses(
        list(pieces.pieces), float(mp.mass), np.asarray(mp.center_of_mass), np.asarray(mp.inertia),
        steps=PYBULLET_STEPS, hz=PYBULLET_HZ, friction=PYBULLET_FRICTION,
    )


def run_trimesh(mesh) -> tuple[float, list[dict]]:
    import trimesh

    tm = mesh.to_trimesh()
    com = np.asarray(mesh.mass_properties.center_of_mass)
    t0 = time.perf_counter()
    transforms, probs = trimesh.poses.compute_stable_poses(tm, center_mass=com, n_samples=1)
    seconds = time.perf_counter() - t0
    poses = [{"R": T[:3, :3], "com_z": float((T[:3, :3] @ com + T[:3, 3])[2]), "count": None,
              "probability": float(pr)} for T, pr in zip(transforms, probs)]
    return seconds, poses


# -------------------------------------------------------------------------------------- cosets
def chairprep_cosets(mesh, result) -> list[dict]:
    """chairprep's cosets in the canonical frame (the engine's and PyBullet's frame).

    ``R_world_file = R_world_canon @ R_canon_file``, so ``R_world_canon = R_world_file @ R_canon_file.T``.
    """
    R_canon_file = mesh.T_canonical_from_file[:3, :3]
    return [{"R": p.rotation @ R_canon_file.T, "com_z": p.com_height, "count": p.count,
             "probability": p.probability} for p in result.poses]


def pybullet_cosets(res: dict) -> list[dict]:
    return [{"R": c["R"], "com_z": c["com_z"], "count": c["count"], "probability": c["probability"]}
            for c in res["cosets"]]


def chairprep_drop_details(mesh, pieces, params: dict) -> dict | None:
    """Per-drop figures the public result does not carry (simulated steps, final poses of the
    unsettled drops), from one engine call with the very parameters of a timed run (same seed,
    same result). Untimed diagnostics; None if the engine's interface has changed."""
    mp = mesh.mass_properties
    com = np.asarray(mp.center_of_mass, np.float64)
    try:
        raw = chairprep._engine.imagine_stable_poses(
            list(pieces.pieces), float(mp.mass), com, np.asarray(mp.inertia, np.float64), **params)
        steps = np.asarray(raw["drop_steps"], np.float64)
        R, t = np.asarray(raw["drop_rotation"]), np.asarray(raw["drop_translation"])
        settled = np.asarray(raw["drop_settled"], bool)
    except Exception as e:  # noqa: BLE001 - a diagnostic must not stop the benchmark
        print(f"  (chairprep per-drop diagnostics unavailable: {e!r})", flush=True)
        return None
    sim = steps * params["dt"]
    com_z = np.einsum("nij,j->ni", R, com)[:, 2] + t[:, 2]
    return {
        "sim_s_mean": float(sim.mean()),
        "sim_s_max": float(sim.max()),
        "n_at_cap": int((sim >= params["max_time"] - 1e-9).sum()),
        "unsettled": [{"R": R[k], "com_z": float(com_z[k])} for k in np.flatnonzero(~settled)],
    }


def support_margin(pieces, center_of_mass, R) -> float | None:
    """How far (m) the COM's projection lies inside the support polygon of the pieces in
    orientation ``R`` (negative: outside), or None for a support of fewer than 3 points."""
    from scipy.spatial import ConvexHull, QhullError

    V = np.vstack([v for v, _ in pieces]) @ np.asarray(R).T
    low = V[V[:, 2] < V[:, 2].min() + SUPPORT_BAND][:, :2]
    c = (np.asarray(R) @ np.asarray(center_of_mass))[:2]
    try:
        hull = ConvexHull(low)
    except (QhullError, ValueError):
        return None
    return float(min(-(eq[:2] @ c + eq[2]) for eq in hull.equations))


def _drops(n: int) -> str:
    return f"{n} drop" if n == 1 else f"{n} drops"


def distance(a: dict, b: dict) -> tuple[float, float]:
    return chairprep.perceptible_difference(a["R"], b["R"]), abs(a["com_z"] - b["com_z"])


def within(a: dict, b: dict, scale: float = 1.0) -> bool:
    angle, dz = distance(a, b)
    return angle < scale * MATCH_ANGLE and dz < scale * MATCH_DZ


def match(a: list[dict], b: list[dict]) -> tuple[list[tuple[int, int]], list[int], list[int]]:
    """One-to-one matching, closest pairs first (a greedy cluster's founder can sit near a
    boundary, so first-come matching could pair the wrong cosets)."""
    pairs = sorted((distance(x, y), i, j) for i, x in enumerate(a) for j, y in enumerate(b) if within(x, y))
    used_a, used_b, matched = set(), set(), []
    for _, i, j in pairs:
        if i not in used_a and j not in used_b:
            matched.append((i, j))
            used_a.add(i)
            used_b.add(j)
    only_a = [i for i in range(len(a)) if i not in used_a]
    only_b = [j for j in range(len(b)) if j not in used_b]
    return sorted(matched), only_a, only_b


def nearest(x: dict, others: list[dict]) -> tuple[int, float, float] | None:
    """The coset of ``others`` closest to ``x`` in units of the tolerances: (index, Δφ, Δz)."""
    if not others:
        return None
    scored = []
    for j, o in enumerate(others):
        angle, dz = distance(x, o)
        scored.append((max(angle / MATCH_ANGLE, dz / MATCH_DZ), j, angle, dz))
    _, j, angle, dz = min(scored)
    return j, angle, dz


def attribute_unsettled(drops: list[dict], cosets: list[dict]) -> dict[str, int]:
    """Where the other engine's cosets put one engine's unsettled drops: "#k" inside coset k's
    tolerance, "near #k" within four tolerances (still rocking or creeping around it), else
    "elsewhere" (still tumbling)."""
    out: dict[str, int] = {}
    for d in drops:
        near = nearest(d, cosets)
        if near is not None and within(d, cosets[near[0]]):
            key = f"#{near[0]}"
        elif near is not None and within(d, cosets[near[0]], 4.0):
            key = f"near #{near[0]}"
        else:
            key = "elsewhere"
        out[key] = out.get(key, 0) + 1
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def explain(x: dict, own: str, other: str, others: list[dict], paired: dict[int, int], ev: dict) -> list[str]:
    """Evidence for why coset ``x`` of engine ``own`` has no partner among ``others``.

    ``paired`` maps each paired coset of ``other`` to its partner in ``own``. ``ev``: ``static``
    (trimesh's quasi-static poses), ``mu1`` (chairprep's cosets at PyBullet's friction), ``seeds``
    ({seed: chairprep's cosets}), ``unsettled`` ({engine: its unsettled drops or None}), ``pieces``
    and ``com`` (canonical frame), ``n_drops``.
    """
    notes = []
    near = nearest(x, others)
    split = False
    if near is not None:
        j, angle, dz = near
        if angle < MATCH_ANGLE and dz < MATCH_DZ:
            # Within tolerance of a coset that is already paired: the same pose, which one
            # engine's greedy clustering split in two because its landing spread is wide.
            split = True
            notes.append(f"split, not a different pose: within tolerance of {other} #{j} (Δφ {angle:.3f} rad, "
                         f"Δz {1e3 * dz:.1f} mm), which is paired with {own} #{paired.get(j, '?')}; the "
                         f"landing spread straddles {own}'s greedy-clustering boundary")
        elif angle < 2 * MATCH_ANGLE and dz < 2 * MATCH_DZ:
            notes.append(f"tolerance boundary: {other} #{j} is at Δφ {angle:.3f} rad, Δz {1e3 * dz:.1f} mm")
        else:
            notes.append(f"no nearby {other} coset (nearest #{j}: Δφ {angle:.3f} rad, Δz {1e3 * dz:.1f} mm)")
    if not split:
        hit = [s for s in ev["static"] if within(x, s)]
        notes.append(f"a statically stable facet pose of the mesh hull (trimesh P {hit[0]['probability']:.3f})"
                     if hit else "not a static facet pose of the mesh hull (rests on the pieces only, or marginal)")
        margin = support_margin(ev["pieces"], ev["com"], x["R"])
        if margin is not None:
            notes.append(f"{'MARGINAL: ' if margin < MARGINAL_SUPPORT else ''}COM projection {1e3 * margin:.0f} mm "
                         f"inside the pieces' support polygon")
        hit = [m for m in ev["mu1"] if within(x, m)]
        if own == "PyBullet":
            notes.append(f"friction: chairprep with friction 1.0 finds it ({_drops(hit[0]['count'])})" if hit
                         else "not the friction coefficient: chairprep with friction 1.0 does not find it either")
        else:
            notes.append(f"not the friction coefficient: chairprep with friction 1.0 also finds it "
                         f"({_drops(hit[0]['count'])})" if hit
                         else "friction-dependent: gone when chairprep uses PyBullet's friction 1.0")
        unsettled = ev["unsettled"].get(other)
        k = sum(1 for d in unsettled or () if within(x, d))
        if k:
            notes.append(f"settle criterion: {k} of {other}'s drops end in this pose but are still moving when "
                         f"{other} stops watching, so {other} counts them as unsettled")
        if ev["seeds"]:
            found = {s: next((c["count"] for c in cs if within(x, c)), 0) for s, cs in ev["seeds"].items()}
            n_found = sum(1 for v in found.values() if v)
            per_seed = ", ".join(f"{s}: {v}" for s, v in found.items())
            notes.append(f"perturbation: chairprep finds it with {n_found} of {len(found)} other seeds "
                         f"(drops per seed {per_seed})")
    if x["count"] is not None and x["count"] <= RARE_COUNT:
        notes.append(f"rare: {x['count']}/{ev['n_drops']} drops, a landing-basin edge (chairprep perturbs with "
                     f"0.05 g sideways for 0.3 s; PyBullet with random 0-0.5 m/s² towards +x and +y every step)")
    return notes


def compare_cosets(cp: list[dict], pb: list[dict], ev: dict, unsettled_cp: list[dict] | None,
                   unsettled_pb: list[dict]) -> dict:
    ev = dict(ev, unsettled={"chairprep": unsettled_cp, "PyBullet": unsettled_pb})
    matched, only_cp, only_pb = match(cp, pb)
    cp_of_pb = {j: i for i, j in matched}
    pb_of_cp = {i: j for i, j in matched}
    return {
        "matched": [{"chairprep": i, "pybullet": j, "angle": distance(cp[i], pb[j])[0],
                     "dz": distance(cp[i], pb[j])[1]} for i, j in matched],
        "only_chairprep": [{"index": i, "coset": cp[i],
                            "notes": explain(cp[i], "chairprep", "PyBullet", pb, cp_of_pb, ev)} for i in only_cp],
        "only_pybullet": [{"index": j, "coset": pb[j],
                           "notes": explain(pb[j], "PyBullet", "chairprep", cp, pb_of_cp, ev)} for j in only_pb],
        "friction_1": {"n_cosets": len(ev["mu1"]), "n_common_with_pybullet": len(match(ev["mu1"], pb)[0])},
        # Unsettled drops are in no coset of their own engine; the other engine's cosets say where they were.
        "unsettled_chairprep_at_pybullet": None if unsettled_cp is None else attribute_unsettled(unsettled_cp, pb),
        "unsettled_pybullet_at_chairprep": attribute_unsettled(unsettled_pb, cp),
    }


# -------------------------------------------------------------------------------------- memory
def _rusage_mb(ru_maxrss: int) -> float:
    # ru_maxrss is in kilobytes on Linux and in bytes on macOS.
    return ru_maxrss / (1024.0 * 1024.0) if sys.platform == "darwin" else ru_maxrss / 1024.0


def _proc_status_mb(field: str) -> float | None:
    """``VmRSS`` (current) or ``VmHWM`` (peak) of this process from /proc, MB; None elsewhere."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def memory_child(name: str) -> None:
    """Child process of :func:`measure_memory`: prints one JSON line of figures."""
    mesh = load_object(name)
    mesh_pieces(mesh)  # warm: the parent's CHAIRPREP_CACHE_DIR already holds the pieces
    before = _rusage_mb(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    rss_at_call = _proc_status_mb("VmRSS")
    try:
        # "5" resets the kernel's peak-RSS counter VmHWM (Linux >= 4.0), so VmHWM after the call
        # is the call's own peak even when loading the mesh (voxel mass fill) peaked higher.
        # Whether ru_maxrss follows the reset depends on the kernel (it also folds in peaks saved
        # when threads exit), so it is reported, as asked, but the call's peak comes from VmHWM.
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        reset = _proc_status_mb("VmHWM") is not None
    except OSError:
        reset = False
    res = chairprep.imagine_stable_poses(mesh)
    after = _rusage_mb(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    if reset and rss_at_call is not None:
        call_peak, base = _proc_status_mb("VmHWM"), rss_at_call
    else:
        # No resettable counter: the peak after the call bounds the call's peak from above, and
        # its excess over the earlier peak bounds what the call added from below.
        call_peak, base = after, before
    print(json.dumps({
        "object": name,
        "faces": int(len(mesh.faces)),
        "n_pieces": res.n_pieces,
        "peak_reset": reset,
        "ru_maxrss_before_mb": before,
        "ru_maxrss_after_mb": after,
        "rss_at_call_mb": rss_at_call,
        "call_peak_rss_mb": call_peak,
        "call_increase_mb": call_peak - base,
        "process_peak_rss_mb": max(before, after, call_peak),
        "seconds": res.seconds,
    }))


def measure_memory(name: str) -> dict | None:
    """Run :func:`memory_child` in a fresh interpreter; None (with its error printed) if it fails."""
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--memory-child", name],
                         capture_output=True, text=True, env=os.environ.copy())
    lines = out.stdout.strip().splitlines()
    if out.returncode != 0 or not lines:
        # A failed measurement must not throw away the minutes of figures gathered before it.
        print(f"[memory] child process failed (exit {out.returncode}):\n{out.stderr.strip()[-2000:]}", flush=True)
        return None
    return json.loads(lines[-1])


# ----------------------------------------------------------------------------------- benchmark
def bench_object(name: str, repeats: int, skip_pybullet: bool, extra_seeds: int) -> dict | None:
    """Every figure of one object; None if it is absent."""
    print(f"[{name}] loading ...", flush=True)
    t0 = time.perf_counter()
    mesh = load_object(name)
    if mesh is None:
        print(f"[{name}] not found under {CALIBRATION}: skipped", flush=True)
        return None
    row = {"object": name, "chair": name in CHAIRS, "faces": int(len(mesh.faces)),
           "load_s": time.perf_counter() - t0, "mass_method": mesh.mass_properties.method}
    row["decomposition"] = time_decomposition(mesh)
    pieces = mesh_pieces(mesh)
    row["n_pieces"] = len(pieces)

    timing, result = time_imagination(mesh, repeats)
    details = chairprep_drop_details(mesh, pieces, result.params)
    row["chairprep"] = dict(timing, n_drops=result.n_drops, n_settled=result.n_settled, n_failed=result.n_failed)
    if details:
        row["chairprep"].update({k: v for k, v in details.items() if k != "unsettled"})
    cp = chairprep_cosets(mesh, result)
    print(f"[{name}] chairprep {timing['drop_median_s']:.3f} s (median drops), {len(cp)} cosets", flush=True)

    row["trimesh_s"], static = run_trimesh(mesh)
    row["trimesh_ratio"] = row["trimesh_s"] / timing["drop_median_s"]
    row["cosets"] = {"chairprep": cp, "trimesh": static}
    if skip_pybullet:
        return row

    print(f"[{name}] PyBullet protocol (225 drops x {PYBULLET_STEPS} steps) ...", flush=True)
    c0 = time.process_time()
    res = run_pybullet(mesh, pieces)
    pb_cpu = time.process_time() - c0
    pb = pybullet_cosets(res)
    row["pybullet"] = {"seconds": res["seconds"], "cpu_s": pb_cpu, "n_drops": res["n_drops"],
                       "n_settled": res["n_settled"], "n_raised": res["n_raised"],
                       "sim_s_per_drop": PYBULLET_STEPS / PYBULLET_HZ}
    row["ratio"] = res["seconds"] / timing["drop_median_s"]
    row["cpu_ratio"] = pb_cpu / timing["cpu_median_s"]
    row["cosets"]["pybullet"] = pb
    print(f"[{name}] PyBullet {res['seconds']:.1f} s, {len(pb)} cosets, ratio {row['ratio']:.0f}x", flush=True)

    # Evidence for the causes of differences: the same drops at PyBullet's friction (is it the
    # coefficient?) and, when there is a difference to explain, with other perturbation seeds (is
    # it which way a drop near a basin edge happens to tip?).
    mu1 = chairprep_cosets(mesh, chairprep.imagine_stable_poses(mesh, friction=PYBULLET_FRICTION))
    _, only_cp, only_pb = match(cp, pb)
    seeds = {}
    if only_cp or only_pb:
        seeds = {s: chairprep_cosets(mesh, chairprep.imagine_stable_poses(mesh, seed=s))
                 for s in range(1, extra_seeds + 1)}
    row["cosets"]["chairprep_friction_1"] = mu1
    ev = {"static": static, "mu1": mu1, "seeds": seeds, "n_drops": result.n_drops, "pieces": pieces.pieces,
          "com": mesh.mass_properties.center_of_mass}
    unsettled_pb = [{"R": R, "com_z": z} for (R, _, ok), z in zip(res["per_drop"], res["_com_z"]) if not ok]
    row["comparison"] = compare_cosets(cp, pb, ev, details["unsettled"] if details else None, unsettled_pb)
    return row


# -------------------------------------------------------------------------------------- report
def _row(cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _table(head: list[str], rows: list[list]) -> str:
    return "\n".join([_row(head), _row(["---"] * len(head))] + [_row(r) for r in rows])


def main_table(rows: list[dict]) -> str:
    head = ["object", "faces", "pieces", "chairprep s (best/median)", "PyBullet s", "ratio", "trimesh s (ratio)",
            "cosets chairprep / PyBullet / common"]
    body = []
    for r in rows:
        c, n_cp = r["chairprep"], len(r["cosets"]["chairprep"])
        if "pybullet" in r:
            pb_cells = [f"{r['pybullet']['seconds']:.2f}", f"{r['ratio']:.0f}×"]
            cosets = f"{n_cp} / {len(r['cosets']['pybullet'])} / {len(r['comparison']['matched'])}"
        else:
            pb_cells, cosets = ["skipped", "–"], f"{n_cp} / – / –"
        body.append([r["object"], r["faces"], r["n_pieces"], f"{c['drop_best_s']:.3f} / {c['drop_median_s']:.3f}",
                     *pb_cells, f"{r['trimesh_s']:.3f} ({r['trimesh_ratio']:.2f}×)", cosets])
    return _table(head, body)


def work_table(rows: list[dict]) -> str:
    head = ["object", "chairprep call s (median)", "chairprep CPU s", "chairprep sim s/drop mean (max; drops at cap)",
            "PyBullet CPU s", "PyBullet sim s/drop", "CPU ratio"]
    body = []
    for r in rows:
        c, pb = r["chairprep"], r.get("pybullet")
        sim = f"{c['sim_s_mean']:.2f} ({c['sim_s_max']:.2f}; {c['n_at_cap']})" if "sim_s_mean" in c else "n/a"
        pb_cells = ([f"{pb['cpu_s']:.2f}", f"{pb['sim_s_per_drop']:.2f}", f"{r['cpu_ratio']:.0f}×"] if pb
                    else ["–", "–", "–"])
        body.append([r["object"], f"{c['call_median_s']:.3f}", f"{c['cpu_median_s']:.3f}", sim, *pb_cells])
    return _table(head, body)


def decomposition_table(rows: list[dict]) -> str:
    head = ["object", "method", "pieces", "first call s", "disk cache s", "memory cache s"]
    body = []
    for r in rows:
        d = r["decomposition"]
        first = f"{d['first_s']:.3f}" + (" (was cached)" if d["first_from_cache"] else "")
        body.append([r["object"], d["method"], d["n_pieces"], first, f"{d['disk_s']:.4f}", f"{d['memory_s']:.4f}"])
    return _table(head, body)


def _fmt_coset(x: dict) -> str:
    count = "" if x["count"] is None else f"count {x['count']}, "
    up = x["R"].T @ np.array([0.0, 0.0, 1.0])  # world up in the object's canonical axes: which side is up
    return (f"{count}P {x['probability']:.3f}, COM z {x['com_z']:.3f} m, "
            f"up(obj) [{up[0]:+.2f} {up[1]:+.2f} {up[2]:+.2f}]")


def coset_report(rows: list[dict]) -> str:
    out = []
    for r in rows:
        if "comparison" not in r:
            continue
        cmp, cp, pb = r["comparison"], r["cosets"]["chairprep"], r["cosets"]["pybullet"]
        out.append(f"### {r['object']} (settled: chairprep {r['chairprep']['n_settled']}/{r['chairprep']['n_drops']}, "
                   f"PyBullet {r['pybullet']['n_settled']}/{r['pybullet']['n_drops']}; chairprep at friction 1.0: "
                   f"{cmp['friction_1']['n_cosets']} cosets, {cmp['friction_1']['n_common_with_pybullet']} common "
                   f"with PyBullet)")
        for m in cmp["matched"]:
            i, j = m["chairprep"], m["pybullet"]
            out.append(f"- both: chairprep #{i} P {cp[i]['probability']:.3f} | "
                       f"PyBullet #{j} P {pb[j]['probability']:.3f} | Δφ {m['angle']:.3f} rad, "
                       f"Δz {1e3 * m['dz']:.1f} mm | {_fmt_coset(cp[i])}")
        for side, key in (("only chairprep", "only_chairprep"), ("only PyBullet", "only_pybullet")):
            for d in cmp[key]:
                out.append(f"- {side}: #{d['index']} {_fmt_coset(d['coset'])}")
                out.extend(f"    - {n}" for n in d["notes"])
        if not cmp["only_chairprep"] and not cmp["only_pybullet"]:
            out.append("- same cosets")
        for who, other, key in (("chairprep", "PyBullet", "unsettled_chairprep_at_pybullet"),
                                ("PyBullet", "chairprep", "unsettled_pybullet_at_chairprep")):
            if cmp[key]:
                where = ", ".join(f"{n} elsewhere" if k == "elsewhere" else f"{n} at {other} {k}"
                                  for k, n in cmp[key].items())
                out.append(f"- {who}'s unsettled drops, located by {other}'s cosets: {where}")
        out.append("")
    return "\n".join(out)


def targets(rows: list[dict], memory: dict | None) -> list[str]:
    def verdict(ok: bool) -> str:
        return "PASS" if ok else "FAIL"

    chairs = [r for r in rows if r["chair"]]
    lines = [] if chairs else ["n/a   no reference chair present: chair targets not checked"]
    for r in chairs:
        c = r["chairprep"]
        lines.append(f"{verdict(c['call_median_s'] < TARGET_CHAIR_SECONDS)}  {r['object']}: 225-drop imagination "
                     f"{c['call_median_s']:.3f} s (median full call; drops {c['drop_median_s']:.3f} s) "
                     f"< {TARGET_CHAIR_SECONDS} s")
    for r in chairs:
        if "ratio" in r:
            lines.append(f"{verdict(r['ratio'] >= TARGET_SPEEDUP)}  {r['object']}: {r['ratio']:.0f}× faster than "
                         f"the PyBullet protocol in the same run (≥ {TARGET_SPEEDUP:.0f}×; CPU ratio "
                         f"{r['cpu_ratio']:.0f}×)")
        else:
            lines.append(f"n/a   {r['object']}: speed-up vs PyBullet (skipped)")
    for r in chairs:
        if "comparison" in r:
            cmp = r["comparison"]
            n = len(cmp["only_chairprep"]) + len(cmp["only_pybullet"])
            lines.append(f"{verdict(n == 0)}  {r['object']}: same stable-pose cosets as PyBullet "
                         f"({len(cmp['matched'])} common, {len(cmp['only_chairprep'])} only chairprep, "
                         f"{len(cmp['only_pybullet'])} only PyBullet)")
    if memory is not None:
        lines.append(f"{verdict(memory['call_peak_rss_mb'] < TARGET_PEAK_MB)}  memory: peak RSS "
                     f"{memory['call_peak_rss_mb']:.0f} MB during one imagination of {memory['object']} "
                     f"(+{memory['call_increase_mb']:.0f} MB over the {(memory['rss_at_call_mb'] or 0):.0f} MB at "
                     f"the call's start) < {TARGET_PEAK_MB:.0f} MB")
    return lines


def memory_report(m: dict) -> str:
    return (f"Memory, one imagination of {m['object']} ({m['faces']} faces, {m['n_pieces']} pieces) in a fresh "
            f"process:\n"
            f"  ru_maxrss before the call {m['ru_maxrss_before_mb']:.1f} MB (imports + load + cached "
            f"decomposition), after {m['ru_maxrss_after_mb']:.1f} MB\n"
            f"  RSS at the call's start {(m['rss_at_call_mb'] or 0):.1f} MB; peak RSS during the call "
            f"{m['call_peak_rss_mb']:.1f} MB (peak counter reset before the call: {m['peak_reset']}), increase "
            f"{m['call_increase_mb']:.1f} MB; process peak {m['process_peak_rss_mb']:.1f} MB")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", nargs="+", choices=CHAIRS + EXAMPLES, default=list(CHAIRS + EXAMPLES),
                    help="objects to run (default: all)")
    ap.add_argument("--skip-pybullet", action="store_true", help="no PyBullet protocol (no ratio, no coset comparison)")
    ap.add_argument("--skip-memory", action="store_true", help="no memory measurement")
    ap.add_argument("--repeats", type=int, default=3, metavar="N", help="timed imaginations per object (default 3)")
    ap.add_argument("--seeds", type=int, default=4, metavar="K",
                    help="extra chairprep seeds run to explain coset differences (default 4)")
    ap.add_argument("--json", metavar="OUT", help="write every figure to this JSON file")
    ap.add_argument("--user-cache", action="store_true",
                    help="use the normal decomposition cache (the 'first call' may then be a cache hit)")
    ap.add_argument("--memory-child", metavar="OBJECT", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.memory_child:
        memory_child(args.memory_child)
        return 0
    if args.repeats < 1 or args.seeds < 0:
        ap.error("--repeats must be >= 1 and --seeds >= 0")

    # The machine may be shared: the load average tells how much the timings were disturbed.
    load_start = load_average()
    tmp = None
    if not args.user_cache:
        # A private, empty disk cache: the first decomposition is a real V-HACD run, and the
        # memory child inherits it (through the environment) already warm.
        tmp = tempfile.TemporaryDirectory(prefix="chairprep_bench_cache_")
        os.environ["CHAIRPREP_CACHE_DIR"] = tmp.name
    try:
        rows = [r for r in (bench_object(n, args.repeats, args.skip_pybullet, args.seeds) for n in args.objects)
                if r is not None]
        memory = None
        if not args.skip_memory and rows:
            largest = max([r for r in rows if r["chair"]] or rows, key=lambda r: r["faces"])["object"]
            print(f"[memory] one imagination of {largest} in a fresh process ...", flush=True)
            memory = measure_memory(largest)
    finally:
        if tmp is not None:
            tmp.cleanup()

    # Others may rebuild the engine between runs: its build time identifies what was measured.
    built = time.strftime("%Y-%m-%d %H:%M", time.localtime(Path(chairprep._engine.__file__).stat().st_mtime))
    env = (f"chairprep {chairprep.__version__} (engine built {built}), Python {platform.python_version()}, "
           f"{os.cpu_count()} cores, {platform.machine()}, {args.repeats} repeats, 1-min load average "
           f"{load_start:.2f} at start, {load_average():.2f} at end")
    target_lines = targets(rows, memory)
    print(f"\n## Stable-pose imagination benchmark\n\n{env}\n")
    print(main_table(rows))
    print("\nWork per object:\n")
    print(work_table(rows))
    print("\nDecomposition (untimed in the imagination figures):\n")
    print(decomposition_table(rows))
    print("\nTargets:\n")
    print("\n".join(target_lines))
    if memory is not None:
        print("\n" + memory_report(memory))
    report = coset_report(rows)
    if report:
        print(f"\n## Cosets, chairprep vs PyBullet\n\nMatch: Δφ < {MATCH_ANGLE} rad and |Δ COM z| < "
              f"{1e3 * MATCH_DZ:.0f} mm, canonical frame; up(obj) = world up in the object's canonical axes.\n")
        print(report)
    if args.json:
        figures = {"environment": env, "objects": rows, "memory": memory, "targets": target_lines,
                   "match_tolerance": {"angle_rad": MATCH_ANGLE, "com_dz_m": MATCH_DZ}}
        Path(args.json).write_text(json.dumps(jsonable(figures), indent=1))
        print(f"figures written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
