"""The ``chairprep`` command line."""

from __future__ import annotations

import argparse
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


def _cmd_examples(args) -> int:
    from .objects import EXAMPLES

    for name, fn in EXAMPLES.items():
        print(f"example:{name:<18} {(fn.__doc__ or '').strip().splitlines()[0]}")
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

    ex = sub.add_parser("examples", help="list the built-in example objects")
    ex.set_defaults(func=_cmd_examples)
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
