"""Run a scene: the vehicle drives along the soil grid, the rear wheel in the rut the front wheel left.

Usage: terrasim run SCENE --out DIR [--set KEY=VALUE ...] [--backend warp|taichi|numpy] [--device cpu|cuda:0]
SCENE is a scene file or the name of a shipped one (muro1997-4wd, ...). DIR receives timeseries.parquet (and .csv),
terrain_final.npz, frames.npz and summary.json. Exit code 0 on success, 2 on invalid input (the message names the
field), 1 on a failure during the run.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from terrasim.progress import add_arguments as add_progress_arguments
from terrasim.errors import InputError, check_range, named_as

RUN_OPTIONS = {"render": "--render"}  # run_scene's argument -> the option that gives it

def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="scene .toml file, or the name of a shipped scene")
    parser.add_argument("--out", type=Path, default=None, help="output folder (required unless --check)")
    parser.add_argument("--check", action="store_true",
                        help="validate the scene (and backend, device) as a run would, write nothing, and exit")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a scene value, e.g. --set vehicle.eccentricity=-0.1 (repeatable)")
    parser.add_argument("--backend", default=None, choices=["numpy", "warp", "taichi"], help="kernel backend")
    parser.add_argument("--device", default=None, help="cpu, cuda or cuda:N")
    parser.add_argument("--max-steps", type=int, default=None, help="stop after this many steps (smoke runs)")
    add_progress_arguments(parser)
    parser.add_argument("--resume", action="store_true", help="continue an interrupted run from its checkpoint")
    parser.add_argument("--checkpoint-every", type=int, default=25,
                        help="steps between checkpoints (rows of a particle run)")
    parser.add_argument("--render", default=None, metavar="WHAT",
                        help="render after the run: image,profiles,video,mesh,view3d (or all) into DIR/render")
    parser.add_argument("--report", action="store_true", help="write DIR/report.html after the run (terrasim report)")


def run(args: argparse.Namespace) -> int:
    from terrasim import run_scene

    # the options first, for --check too: it answers what the run would
    max_steps = None if args.max_steps is None else int(check_range("--max-steps", args.max_steps, low=1))
    checkpoint_every = int(check_range("--checkpoint-every", args.checkpoint_every, low=1))
    if args.check:
        return _check(args)
    if args.out is None:
        raise InputError("--out", None, "an output folder (or --check to validate the scene only)")

    with named_as(RUN_OPTIONS):
        summary = run_scene(args.scene, args.out, overrides=args.overrides, backend_name=args.backend,
                            device=args.device, max_steps=max_steps, show_progress=not args.quiet, resume=args.resume,
                            checkpoint_every=checkpoint_every, render=args.render, report=args.report)
    results = summary["results"]
    print(f"wrote {args.out}: {summary['status']}{' (' + summary['reason'] + ')' if summary['reason'] else ''}; "
          f"{results.get('steps', 0)} steps, steady T = {_shown(results.get('steady_effective_effort_N'), 1, '.0f')} N, "
          f"rut {_shown(results.get('max_rut_depth_m'), 1e3, '.1f')} mm, {summary['timing']['seconds']:.1f} s")
    if results.get("steady_reached") is False:
        print(_before_steady_note(results))
    for kind, path in summary["rendered"].items():
        if kind != "video_stats":
            print(f"{kind}: {path}")
    if summary["report"]:
        print(f"report: {summary['report']}")
    return 0 if summary["complete"] else 1


def _before_steady_note(results: dict) -> str:
    """Where a run stopped short of its steady state, where that state begins, and what the steady values are then."""
    settled = results.get("steady_state_from_m")
    begins = f" (from {settled:.3f} m, the rear wheel in the front wheel's steady rut)" if settled is not None else ""
    return (f"note: the run ended at {results['distance_m']:.3f} m travelled, before its steady state{begins}: the "
            f"steady values above are the means from {results['steady_from_m']:.3f} m, start-up included")


def _shown(value, scale: float, spec: str) -> str:
    """A result for the one-line summary: 'none' where the run has none (a run stopped before its steady part)."""
    if value is None or not math.isfinite(float(value)):
        return "none"
    return format(scale * float(value), spec)


def _check(args: argparse.Namespace) -> int:
    from terrasim import prepare_run

    with named_as(RUN_OPTIONS):
        scene, backend = prepare_run(args.scene, args.overrides, args.backend, args.device, args.render)
    spec = scene.spec
    cells = scene.heights.size
    print(f"{scene.name}: valid; {spec.drive.layout} at slip {spec.drive.slip_at(0.0):+.3f}, "
          f"{spec.run.distance:g} m over {spec.terrain.length:g} x {spec.terrain.width:g} m in {cells} cells of "
          f"{1e3 * spec.terrain.cell_size:g} mm, on {backend.describe()}")
    return 0
