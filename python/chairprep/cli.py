"""The ``chairprep`` command line."""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from pathlib import Path

import numpy as np

__all__ = ["main"]

EXAMPLE_PREFIX = "example:"


def _load(spec: str, density: float, scale: float):
    from . import load_mesh
    from .objects import example

    if spec.startswith(EXAMPLE_PREFIX):
        return load_mesh(example(spec[len(EXAMPLE_PREFIX):]), density=density, scale=scale, name=spec[len(EXAMPLE_PREFIX):])
    return load_mesh(spec, density=density, scale=scale)


@contextlib.contextmanager
def _progress_bar(quiet: bool, unit: str, desc: str):
    """A ``progress(done, total)`` callback drawing a tqdm bar on stderr (a no-op when quiet)."""
    if quiet:
        yield lambda done, total: None
        return
    from tqdm import tqdm

    bar = tqdm(total=0, unit=unit, desc=desc, file=sys.stderr, leave=False)

    def progress(done: int, total: int) -> None:
        bar.total, bar.n = total, done
        bar.refresh()

    try:
        yield progress
    finally:
        bar.close()


def _cmd_stable_poses(args) -> int:
    from . import imagine_stable_poses

    mesh = _load(args.mesh, args.density, args.scale)
    result = imagine_stable_poses(
        mesh, n_pitch=args.n_pitch, n_roll=args.n_roll, seed=args.seed,
        decomposition=args.decomposition, threads=args.threads,
    )
    print(f"{mesh.name}: {len(result)} stable poses from {result.n_settled}/{result.n_drops} settled drops "
          f"in {result.seconds:.3f} s ({result.n_pieces} convex pieces, {result.decomposition})")
    print(f"{'#':>3} {'prob':>6} {'count':>5} {'height m':>9} {'com z m':>8} {'pitch°':>8} {'roll°':>8}")
    def tidy(x: float, digits: int) -> float:
        return round(x, digits) + 0.0  # no "-0.0000" for a height of -1e-6

    for i, p in enumerate(result):
        print(f"{i:>3} {p.probability:6.3f} {p.count:5d} {tidy(p.height, 4):9.4f} {tidy(p.com_height, 4):8.4f} "
              f"{tidy(np.degrees(p.pitch), 2):8.2f} {tidy(np.degrees(p.roll), 2):8.2f}")
    if args.json:
        Path(args.json).write_text(result.to_json(indent=2))
        print(f"wrote {args.json}")
    return 0


def _cmd_imagine(args) -> int:
    from . import imagine

    mesh = _load(args.mesh, args.density, args.scale)
    with _progress_bar(args.quiet, "drop", "sitting drops") as progress:
        im = imagine(mesh, seed=args.seed, n_yaw=args.n_yaw, n_positions=args.n_positions,
                     collider=args.collider, collider_faces=args.collider_faces, threads=args.threads,
                     prune=not args.no_prune, progress=progress)
    t = im.timings
    print(f"{mesh.name}: {'a chair' if im.is_chair else 'not a chair'} "
          f"({len(im.stable_poses)} stable poses, {len(im.trials['J'])} sitting drops, agent {im.agent_height:.2f} m; "
          f"stable {t['stable']:.2f} s, sitting {t['sitting']:.2f} s, total {t['total']:.2f} s)")
    print(f"{'#':>3} {'prob':>6} {'N_s':>4}  N per object yaw (0, 45, ... deg)")
    for i, (p, ns, per) in enumerate(zip(im.stable_poses, im.correct_sittings, im.correct_per_orientation)):
        mark = "  <- functional pose" if i == im.functional_index else ""
        if im.pruned[i]:
            mark = "  (pruned: no drop at the authors' 3 positions sat)"
        print(f"{i:>3} {p.probability:6.3f} {int(ns):4d}  {' '.join(str(int(k)) for k in per)}{mark}")
    if im.sitting_poses:
        print("sitting poses (world, object in the functional pose):")
        for s in im.sitting_poses:
            x, y, z = s.position
            print(f"  at ({x:.3f}, {y:.3f}, {z:.3f}) m facing {np.degrees(s.yaw):7.1f} deg  "
                  f"N={s.correct_sittings} mean SS={s.mean_score:.2f}")
    if args.json:
        Path(args.json).write_text(im.to_json(indent=2))
        print(f"wrote {args.json}")
    if args.figure:
        from .figures import imagination_figure

        imagination_figure(im, args.figure)
        print(f"wrote {args.figure}")
    return 0


def _cmd_examples(args) -> int:
    from .objects import EXAMPLES

    for name, fn in EXAMPLES.items():
        print(f"example:{name:<18} {(fn.__doc__ or '').strip().splitlines()[0]}")
    return 0


def _cmd_dataset_generate(args) -> int:
    from .datasets import write_generated

    per_kind = args.per_kind
    if args.per_chair_kind is not None or args.per_non_chair_kind is not None:
        per_kind = {"chair": per_kind if args.per_chair_kind is None else args.per_chair_kind,
                    "non_chair": per_kind if args.per_non_chair_kind is None else args.per_non_chair_kind}
    try:
        ds = write_generated(args.out, kinds=args.kinds, per_kind=per_kind, seed=args.seed,
                             overwrite=args.overwrite)
    except OSError as e:
        print(f"chairprep: error: cannot write {args.out}: {e}", file=sys.stderr)
        return 1
    print(f"wrote {len(ds)} objects ({len(ds.chairs)} chairs, {len(ds.non_chairs)} non-chairs) to {ds.root}")
    return 0


def _cmd_dataset_show(args) -> int:
    from .datasets import load

    try:
        ds = load(args.path)
    except OSError as e:
        print(f"chairprep: error: cannot read {args.path}: {e}", file=sys.stderr)
        return 1
    print(f"{ds.name}: {len(ds)} objects ({len(ds.chairs)} chairs, {len(ds.non_chairs)} non-chairs) in {ds.root}")
    rows = [(o.name, o.label, o.kind or "-", "-" if o.upright_height is None else f"{o.upright_height:.4f}",
             str(o.mesh_path.relative_to(ds.root)) if o.mesh_path.is_relative_to(ds.root) else str(o.mesh_path))
            for o in ds]
    header = ("name", "label", "kind", "height m", "mesh")
    widths = [max([len(header[i])] + [len(r[i]) for r in rows]) for i in range(4)]
    for r in [header, *rows]:
        print("  ".join(c.ljust(w) if i != 3 else c.rjust(w) for i, (c, w) in enumerate(zip(r[:4], widths)))
              + "  " + r[4])
    return 0


def _cmd_evaluate(args) -> int:
    from .evaluation import evaluate

    with _progress_bar(args.quiet, "trial", "evaluating") as progress:
        report = evaluate(args.dataset, methods=args.methods, trials=args.trials, seed=args.seed,
                          executor=args.executor, workers=args.workers, ray_address=args.ray_address,
                          progress=progress)
    print(report.markdown(per_object=not args.summary_only))
    _write_table_outputs(report, args)
    return 0


def _write_table_outputs(report, args) -> None:
    """``--json`` and ``--markdown`` of a report with ``to_json`` and ``markdown`` (evaluate, trials)."""
    if args.json:
        Path(args.json).write_text(report.to_json(indent=2))
        print(f"wrote {args.json}")
    if args.markdown:
        Path(args.markdown).write_text(report.markdown() + "\n")
        print(f"wrote {args.markdown}")


def _parse_rotation(args):
    """The first pose's rotation from --rotation (9 numbers, row-major) or --pitch/--roll (degrees)."""
    from .errors import InputError
    from .poses import as_rotation, rzyx

    if args.rotation is not None:
        if args.roll is not None:
            raise InputError("give either --rotation or --pitch/--roll, not both")
        try:
            values = [float(x) for x in args.rotation.replace(",", " ").split()]
        except ValueError:
            raise InputError(
                f"--rotation must be 9 numbers (row-major, file frame -> world), got {args.rotation!r}") from None
        if len(values) != 9:
            raise InputError(f"--rotation must be 9 numbers (row-major, file frame -> world), got {len(values)}")
        return as_rotation(np.reshape(values, (3, 3)), "--rotation")
    if args.pitch is None and args.roll is None:
        return None
    return rzyx(0.0, np.radians(args.pitch or 0.0), np.radians(args.roll or 0.0))


def _cmd_reconstruct(args) -> int:
    from .perception import chamfer_distance
    from .perception.active import active_reconstruction, coverage, exterior_surface_samples

    rotation = _parse_rotation(args)
    handles = ()
    if args.mesh.startswith(EXAMPLE_PREFIX):
        from .objects import example

        name = args.mesh[len(EXAMPLE_PREFIX):]
        mesh = example(name)
        if name == "kiddie_chair":  # the generated chair: its handles carry tags
            from .objects.generate import generate

            handles = generate("four_leg_chair", 0).handles
    else:
        if not Path(args.mesh).is_file():
            raise FileNotFoundError(f"no such mesh file: {args.mesh}")
        mesh = args.mesh
    result = active_reconstruction(mesh, rotation, handles=handles, seed=args.seed)
    pose = result.stable_poses[result.next_pose_index]
    n_tags = [len({d.tag_id for d in dets}) for dets in result.detections]
    print(f"{args.mesh}: scanned {len(result.frames[0])} + {len(result.frames[1])} views")
    print(f"next pose: #{result.next_pose_index} of {len(result.stable_poses)} imagined on the incomplete model "
          f"(probability {pose.probability:.2f}, pitch {np.degrees(pose.pitch):.1f} deg, "
          f"roll {np.degrees(pose.roll):.1f} deg), "
          f"d_pcp = {result.d_pcp:.3f} rad ({np.degrees(result.d_pcp):.1f} deg)")
    t_err, r_err = result.registration_error()
    print(f"motion: first estimate from {result.guess_source} "
          f"(tags seen: {n_tags[0]} in scan 1, {n_tags[1]} in scan 2), "
          f"ICP fitness {result.registration.fitness:.2f}, RMSE {result.registration.inlier_rmse * 1000:.2f} mm")
    tag = result.tag_error()
    if tag is not None:
        print(f"  tags alone: {tag[0] * 1000:.2f} mm, {np.degrees(tag[1]):.3f} deg")
    print(f"  registration error against the truth: {t_err * 1000:.2f} mm, {np.degrees(r_err):.3f} deg")
    truth = exterior_surface_samples(result.scenes[0].object_world(), 50_000, seed=args.seed)
    metrics = {}
    for name, rec in (("incomplete", result.initial), ("complete", result.complete)):
        mean, p95 = chamfer_distance(rec.points, truth)
        cov = coverage(rec.points, truth)
        metrics[name] = {"chamfer_mean_m": mean, "chamfer_p95_m": p95, "coverage_5mm": cov,
                         "n_vertices": int(len(rec.mesh.vertices)), "n_faces": int(len(rec.mesh.faces))}
        print(f"{name:>10} model: Chamfer to the truth {mean * 1000:.2f} mm mean, {p95 * 1000:.2f} mm p95; "
              f"covers {cov * 100:.1f} % of the true surface (5 mm)")
    print("timings: " + ", ".join(f"{k} {v:.2f} s" for k, v in result.timings.items()))
    if args.out:
        result.complete.mesh.export(args.out)
        print(f"wrote {args.out} (complete model, world frame of the first scan, metres)")
    if args.figure:
        from .figures_perception import active_scan_figure

        active_scan_figure(result, args.figure)
        print(f"wrote {args.figure}")
    if args.json:
        import json

        summary = {
            "mesh": args.mesh, "seed": args.seed,
            "convention": "metres, radians; models and T matrices in world coordinates; T maps the first "
                          "scan's world to the second's for points fixed on the object",
            "next_pose_index": result.next_pose_index, "d_pcp": result.d_pcp,
            "next_pose": pose.to_dict(), "guess_source": result.guess_source,
            "T_second_from_first": result.T_second_from_first.tolist(), "T_true": result.T_true.tolist(),
            "tag_estimate": None if result.tag_estimate is None else result.tag_estimate.tolist(),
            "registration_error": {"translation_m": t_err, "rotation_rad": r_err},
            "registration": {"fitness": result.registration.fitness, "inlier_rmse_m": result.registration.inlier_rmse},
            "models": metrics, "timings": result.timings,
        }
        Path(args.json).write_text(json.dumps(summary, indent=2))
        print(f"wrote {args.json}")
    return 0


GENERATED_PREFIX = "generated:"


def _object_spec(spec: str):
    """``(mesh, handles)`` of ``example:NAME``, ``generated:KIND[:SEED]`` or a mesh file (no handles)."""
    from .errors import InputError
    from .objects import example
    from .objects.generate import KINDS, generate

    if spec.startswith(GENERATED_PREFIX):
        kind, _, seed = spec[len(GENERATED_PREFIX):].partition(":")
        if kind not in KINDS:
            raise InputError(f"unknown generated kind {kind!r}; choose one of {sorted(KINDS)}")
        try:
            seed_value = int(seed) if seed else 0
        except ValueError:
            raise InputError(f"the seed of {spec!r} must be an integer") from None
        obj = generate(kind, seed_value)
        return obj.mesh, obj.handles
    if spec.startswith(EXAMPLE_PREFIX):
        name = spec[len(EXAMPLE_PREFIX):]
        if name == "kiddie_chair":  # the generated chair: its handles carry tags
            obj = generate("four_leg_chair", 0)
            return obj.mesh, obj.handles
        return example(name), ()
    if not Path(spec).is_file():
        raise FileNotFoundError(f"no such mesh file: {spec}")
    return spec, ()


def _print_prepare(report, quiet: bool) -> None:
    for st in report.stages:
        flag = "ok " if st.ok else "NO "
        extra = ""
        if "error" in st.details:
            extra = f"  ({st.details['error']})"
        print(f"  {flag} {st.name:<22} {st.seconds:6.2f} s{extra}")
    print(f"outcome: {report.outcome} -- {report.message} (total {report.timings.get('total', 0.0):.1f} s)")


def _run_prepare(mesh, handles, rotation, args) -> int:
    from .prepare import prepare

    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=14, desc="prepare", file=sys.stderr, leave=False, bar_format="{desc}: {n_fmt} stages {elapsed}")

    def progress(name: str) -> None:
        if bar is not None:
            bar.set_description(name)
            bar.update(1)

    try:
        report = prepare(mesh, handles=handles, rotation=rotation, seed=args.seed, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    _print_prepare(report, args.quiet)
    if args.json:
        Path(args.json).write_text(report.to_json(indent=2))
        print(f"wrote {args.json}")
    if getattr(args, "figure", None):
        from .figures_prepare import prepare_figure

        prepare_figure(report, args.figure)
        print(f"wrote {args.figure}")
    if getattr(args, "record", None):
        from .recording import record

        record(report, args.record)
        print(f"wrote {args.record} (open it with: rerun {args.record})")
    return 0 if report.outcome in ("seated", "not_a_chair") else 3


def _cmd_prepare(args) -> int:
    mesh, handles = _object_spec(args.mesh)
    if args.random_pose:
        from scipy.spatial.transform import Rotation

        rotation = Rotation.random(random_state=np.random.default_rng(args.seed)).as_matrix()
    else:
        rotation = _parse_rotation(args)
    return _run_prepare(mesh, handles, rotation, args)


def _cmd_demo(args) -> int:
    from .objects.generate import generate

    obj = generate("four_leg_chair", 0)
    # Lying on its side: turned 90 degrees about its front axis.
    rotation = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    print("demo: a child-size four-leg chair lying on its side; the robot makes it ready for the bear")
    return _run_prepare(obj.mesh, obj.handles, rotation, args)


def _cmd_trials(args) -> int:
    from .trials import run_trials

    with _progress_bar(args.quiet, "trial", "trials") as bar:
        report = run_trials(args.dataset, poses_per_chair=args.poses_per_chair,
                            poses_per_non_chair=args.poses_per_non_chair, seed=args.seed,
                            names=args.objects, progress=lambda done, total, name: bar(done, total))
    print(report.markdown())
    _write_table_outputs(report, args)
    return 0


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="chairprep",
        description="Robot imagination of sitting affordance: imagine how an unseen object rests and is sat on.",
    )
    parser.add_argument("--version", action="version", version=f"chairprep {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    sp = sub.add_parser("stable-poses", help="imagine every stable pose of a mesh on a table",
                        description="Drop the object in physics simulation from a grid of orientations and "
                                    "list the distinct resting poses (rotation: mesh file frame → world, rows; "
                                    "position of the file origin in metres; world z up; table at z = 0).")
    sp.add_argument("mesh", help="mesh file (OBJ, STL, PLY, OFF, GLB/GLTF; metres) or example:NAME")
    sp.add_argument("--json", metavar="OUT", help="write the result as JSON to OUT")
    sp.add_argument("--n-pitch", type=int, default=15, help="pitch grid size over [0, 2π) (default 15)")
    sp.add_argument("--n-roll", type=int, default=15, help="roll grid size over [0, 2π) (default 15)")
    sp.add_argument("--seed", type=int, default=0, help="perturbation seed (default 0)")
    sp.add_argument("--density", type=float, default=600.0, help="kg/m³ (default 600)")
    sp.add_argument("--scale", type=float, default=1.0, help="multiply the mesh's coordinates (e.g. 0.001 for mm)")
    sp.add_argument("--decomposition", default="auto", choices=["auto", "vhacd", "coacd", "convex_hull"],
                    help="convex pieces for the collision model (default auto)")
    sp.add_argument("--threads", type=int, default=0, help="worker threads, 0 = all cores")
    sp.set_defaults(func=_cmd_stable_poses)

    im = sub.add_parser("imagine", help="imagine sitting on an object: is it a chair, which pose is upright",
                        description="Stable-pose imagination, then sitting imagination in every stable pose: "
                                    "the verdict (chair or not), the functional pose and the sitting poses. "
                                    "Poses as in stable-poses; sitting poses in the world with the object in "
                                    "its functional pose.")
    im.add_argument("mesh", help="mesh file (metres) or example:NAME")
    im.add_argument("--json", metavar="OUT", help="write the report as JSON to OUT")
    im.add_argument("--figure", metavar="OUT.png", help="draw every stable pose with its best sitting")
    im.add_argument("--seed", type=int, default=0, help="stable-pose seed (default 0)")
    im.add_argument("--n-yaw", type=int, default=8, help="object yaw orientations per stable pose (default 8)")
    im.add_argument("--n-positions", type=int, default=6, help="agent drop positions per orientation (default 6)")
    im.add_argument("--no-prune", action="store_true",
                    help="drop at every position on every stable pose (default: the odd positions only on "
                         "poses where a drop at the even ones sat)")
    im.add_argument("--collider", default="pieces", choices=["pieces", "mesh"],
                    help="the object as the agent meets it: convex pieces (default) or triangle mesh")
    im.add_argument("--collider-faces", type=int, default=None, metavar="N",
                    help="with --collider mesh: decimate the triangles the agent meets to at most N "
                         "(stable poses still use the whole mesh)")
    im.add_argument("--density", type=float, default=600.0, help="kg/m³ (default 600)")
    im.add_argument("--scale", type=float, default=1.0, help="multiply the mesh's coordinates")
    im.add_argument("--threads", type=int, default=0, help="worker threads, 0 = all cores")
    im.add_argument("--quiet", action="store_true", help="no progress bar")
    im.set_defaults(func=_cmd_imagine)

    ex = sub.add_parser("examples", help="list the built-in example objects")
    ex.set_defaults(func=_cmd_examples)

    from .objects.generate import KINDS

    ds = sub.add_parser("dataset", help="write or inspect an evaluation dataset folder",
                        description="Evaluation datasets: a folder of meshes and a manifest.json with each "
                                    "object's label (chair or non_chair) and upright pose; see "
                                    "chairprep.datasets for the format.")
    ds.set_defaults(func=lambda args: (ds.print_help(), 2)[1])
    ds_sub = ds.add_subparsers(dest="dataset_command", metavar="ACTION")
    gen = ds_sub.add_parser("generate", help="write a dataset of generated chairs and non-chairs",
                            description="Generate objects with the seeded generator, write their meshes (OBJ) "
                                        "and a manifest with their ground truth to OUT.")
    gen.add_argument("out", metavar="OUT", help="dataset folder to write (created; must be empty unless --overwrite)")
    gen.add_argument("--kinds", nargs="+", metavar="KIND", choices=list(KINDS),
                     help=f"kinds to generate (default all): {', '.join(KINDS)}")
    gen.add_argument("--per-kind", type=int, default=1, help="objects per kind, seeds S, S+1, ... (default 1)")
    gen.add_argument("--per-chair-kind", type=int, metavar="N", help="objects per chair kind (default --per-kind)")
    gen.add_argument("--per-non-chair-kind", type=int, metavar="N",
                     help="objects per non-chair kind (default --per-kind)")
    gen.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    gen.add_argument("--overwrite", action="store_true", help="write into a non-empty folder")
    gen.set_defaults(func=_cmd_dataset_generate)
    show = ds_sub.add_parser("show", help="validate a dataset folder and list its objects",
                             description="Load a dataset folder (manifest.json, or NAME/NAME.obj + "
                                         "NAME/NAME_annotation.csv subfolders) and list its objects; "
                                         "height is the upright height of the mesh origin.")
    show.add_argument("path", metavar="PATH", help="dataset folder")
    show.set_defaults(func=_cmd_dataset_show)

    from .baselines import METHODS
    from .evaluation import DEFAULT_METHODS, EXECUTORS

    ev = sub.add_parser("evaluate", help="evaluate functional-pose prediction and classification (Table I)",
                        description="Hand every object of a dataset over in --trials seeded random orientations "
                                    "to each method, judge the functional pose by the authors' criterion and the "
                                    "classification by the label, and print the paper's Table I for this data, "
                                    "then per-object rows.")
    ev.add_argument("dataset", metavar="DATASET", help="dataset folder (see `chairprep dataset`)")
    ev.add_argument("--trials", type=int, default=5, help="random initial orientations per object (default 5)")
    ev.add_argument("--methods", nargs="+", metavar="METHOD", default=list(DEFAULT_METHODS),
                    choices=[m for m in METHODS if METHODS[m].predict is not None],
                    help=f"methods to run (default all): {', '.join(DEFAULT_METHODS)}")
    ev.add_argument("--seed", type=int, default=0, help="seed of the orientations and methods (default 0)")
    ev.add_argument("--executor", default="process", choices=list(EXECUTORS),
                    help="worker processes (default), this process, or a Ray cluster")
    ev.add_argument("--workers", type=int, help="worker processes or local Ray CPUs (default: CPU count)")
    ev.add_argument("--ray-address", metavar="ADDR", help="Ray cluster to join (default: start a local one)")
    ev.add_argument("--json", metavar="OUT", help="write every trial and the summary as JSON to OUT")
    ev.add_argument("--markdown", metavar="OUT.md", help="write the tables as Markdown to OUT.md")
    ev.add_argument("--summary-only", action="store_true", help="print the summary table only")
    ev.add_argument("--quiet", action="store_true", help="no progress bar")
    ev.set_defaults(func=_cmd_evaluate)

    rc = sub.add_parser("reconstruct", help="scan an object, turn it over, scan again: the complete model",
                        description="Simulate active scanning: the object is put on the table in the given "
                                    "orientation and scanned by the simulated depth camera; stable poses are "
                                    "imagined on the incomplete model; the object is turned into the most "
                                    "different one and scanned again; the motion is estimated from the tags on "
                                    "the handles (example:kiddie_chair) or the commanded pose, refined by ICP, "
                                    "and both scans are fused. Prints the next pose, d_pcp, the registration "
                                    "error and the models' Chamfer distance to the truth.")
    rc.add_argument("mesh", help="mesh file (metres) or example:NAME")
    orientation = rc.add_mutually_exclusive_group()
    orientation.add_argument("--rotation", metavar="R",
                             help="initial rotation, 9 numbers row-major (file frame -> world), "
                                  "e.g. '1,0,0,0,-1,0,0,0,-1'")
    orientation.add_argument("--pitch", type=float, metavar="P", help="initial pitch in degrees (R = Ry(P) Rx(roll))")
    rc.add_argument("--roll", type=float, metavar="R", help="initial roll in degrees (with --pitch, not --rotation)")
    rc.add_argument("--seed", type=int, default=0, help="seed of the drops, scans, tags and imagination (default 0)")
    rc.add_argument("--out", metavar="MODEL.ply",
                    help="write the complete model (PLY, OBJ, STL; first scan's world frame)")
    rc.add_argument("--figure", metavar="OUT.png", help="draw depth images of both scans and both models")
    rc.add_argument("--json", metavar="OUT", help="write the summary as JSON to OUT")
    rc.set_defaults(func=_cmd_reconstruct)

    def prepare_options(p):
        p.add_argument("--seed", type=int, default=0, help="seed of the twin, the planners and imagination (default 0)")
        p.add_argument("--json", metavar="OUT", help="write the report of every stage as JSON to OUT")
        p.add_argument("--figure", metavar="OUT.png", help="draw the key moments (scans, models, plans, the bear)")
        p.add_argument("--record", metavar="RUN.rrd", help="write a rerun recording of the run (needs chairprep[record])")
        p.add_argument("--quiet", action="store_true", help="no progress display")

    pr = sub.add_parser("prepare", help="the whole task on the simulated twin: scan, imagine, reorient, seat the bear",
                        description="Put the object on the table in the given (or a random) orientation and run the "
                                    "whole loop on the simulated twin: scan with the wrist camera, reconstruct, "
                                    "imagine stable poses, turn the object to show its hidden part, rescan, "
                                    "register and fuse, imagine sitting, classify, find a functional and "
                                    "accessible pose, reorient the chair with the arm, walk NAO over and seat the "
                                    "bear, and judge the seating. Exit status 0 when the bear is seated or the "
                                    "object is correctly not a chair, 3 otherwise.")
    pr.add_argument("mesh", help="generated:KIND[:SEED] (tagged handles), example:NAME, or a mesh file (metres; "
                                 "without handles the arm cannot grasp it)")
    pose = pr.add_mutually_exclusive_group()
    pose.add_argument("--rotation", metavar="R", help="initial rotation, 9 numbers row-major (file frame -> world)")
    pose.add_argument("--pitch", type=float, metavar="P", help="initial pitch in degrees (R = Ry(P) Rx(roll))")
    pose.add_argument("--random-pose", action="store_true", help="a random initial orientation (from --seed)")
    pr.add_argument("--roll", type=float, metavar="R", help="initial roll in degrees (with --pitch)")
    prepare_options(pr)
    pr.set_defaults(func=_cmd_prepare)

    de = sub.add_parser("demo", help="the whole task on a built-in chair lying on its side",
                        description="chairprep prepare on generated:four_leg_chair:0 lying on its side.")
    prepare_options(de)
    de.set_defaults(func=_cmd_demo)

    tr = sub.add_parser("trials", help="the paper's robot protocol on a dataset: classification, preparation, seating",
                        description="Run chairprep prepare on every object of a dataset in several functionally "
                                    "unique random initial poses (5 per chair, 2 per non-chair by default) and print "
                                    "classification, preparation and seating success next to the paper's numbers.")
    tr.add_argument("dataset", help="dataset folder (chairprep dataset generate, or the calibration layout)")
    tr.add_argument("--poses-per-chair", type=int, default=5, metavar="K")
    tr.add_argument("--poses-per-non-chair", type=int, default=2, metavar="K")
    tr.add_argument("--objects", nargs="+", metavar="NAME", help="only these objects")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--json", metavar="OUT", help="write every trial as JSON")
    tr.add_argument("--markdown", metavar="OUT.md", help="write the table as Markdown")
    tr.add_argument("--quiet", action="store_true", help="no progress bar")
    tr.set_defaults(func=_cmd_trials)
    return parser


def main(argv: list[str] | None = None) -> int:
    from .errors import ChairprepError

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            return args.func(args)
    except (ChairprepError, FileNotFoundError, KeyError) as e:
        print(f"chairprep: error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
