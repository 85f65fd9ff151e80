"""Run a sweep of a scene: every combination of its [sweep] axes, batched into launches, written resumably.

Usage: terrasim sweep SCENE --out DIR [--executor local|ray] [--ray-address ADDR] [--resume] [--set KEY=VALUE ...]
       terrasim sweep --plot DIR
DIR receives results.parquet (one row per scenario x model x output, every axis a column, and status), the derived
tables (tdmax, e_opt, beta_max .parquet) and manifest.json. A killed sweep continues with --resume.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from terrasim.progress import add_arguments as add_progress_arguments


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", nargs="?", help="scene .toml with a [sweep] table, or a shipped scene's name")
    parser.add_argument("--out", type=Path, help="output folder")
    parser.add_argument("--executor", default="local", choices=["local", "ray"])
    parser.add_argument("--ray-address", default=None, help="address of a running Ray cluster (default: start one)")
    parser.add_argument("--workers", type=int, default=None,
                        help="--executor ray without an address: the local cluster's CPU workers (GPUs on CUDA)")
    parser.add_argument("--resume", action="store_true", help="continue a sweep in DIR, computing only what is missing")
    parser.add_argument("--device", default=None, help="cpu, cuda or cuda:N (default: the scene's)")
    parser.add_argument("--chunk-size", type=int, default=None, help="scenarios per batched chunk (default: the spec's)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--plot", type=Path, default=None, metavar="DIR", help="draw the standard plots of a finished sweep")
    add_progress_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from terrasim.errors import InputError, check_range

    if args.plot:
        from terrasim import plot_sweep

        for path in plot_sweep(args.plot):
            print(f"plot: {path}")
        return 0
    if not args.scene or not args.out:
        raise InputError("terrasim sweep", "SCENE --out DIR", "a scene and an output folder (or --plot DIR)")
    from terrasim import run_sweep

    manifest = run_sweep(args.scene, args.out, overrides=args.overrides, executor=args.executor, resume=args.resume,
                         ray_address=args.ray_address, device=args.device, chunk_size=args.chunk_size,
                         show_progress=not args.quiet,
                         workers=None if args.workers is None else int(check_range("--workers", args.workers, low=1)))
    statuses = manifest.get("status", {})
    print(f"wrote {args.out}: {manifest['scenarios']} scenarios in {manifest['chunks_total']} chunks; "
          f"status {statuses}")
    if statuses.get("error"):  # solved rows that failed: the sweep ran, but not all of it is a result
        print(f"terrasim sweep: failed: {statuses['error']} scenario rows have status 'error'; their 'reason' column "
              "in results.parquet says why", file=sys.stderr)
        return 1
    return 0 if manifest.get("complete") else 1
