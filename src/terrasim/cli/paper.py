"""The whole of Muro (1997) regenerated: Figs 7-18, the study tables, and report.md checking every claim.

Usage: terrasim paper --out results/paper [--quick] [--workers N]
Writes DIR/fig07.png ... fig18.png, DIR/claims.csv, DIR/report.md, one CSV per study, and DIR/wheel/.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from terrasim.progress import add_arguments as add_progress_arguments
from terrasim import WheelOptions


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    parser.add_argument("--quick", action="store_true", help="coarse grids (a smoke run, not the paper's resolution)")
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: CPU count, at most 4)")
    parser.add_argument("--force-angle", default="centroid", choices=["centroid", "entry", "resultant"],
                        help="where the wheel force acts in eq 5 (docs/model.md §5.8)")
    parser.add_argument("--vertical-balance", default="paper", choices=["paper", "exact", "normal"],
                        help="vertical balance that fixes the sinkage (docs/model.md §5.9)")
    parser.add_argument("--no-slip-sinkage", action="store_true", help="no slip sinkage (docs/model.md §5.10)")
    add_progress_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from terrasim import run_paper
    from terrasim.errors import check_range

    workers = None if args.workers is None else int(check_range("--workers", args.workers, low=1, high=64))
    options = WheelOptions(force_angle=args.force_angle, vertical_balance=args.vertical_balance,
                           slip_sinkage=not args.no_slip_sinkage)
    _, claims, seconds = run_paper(args.out, resolution="quick" if args.quick else "paper", workers=workers,
                                   options=options, show_progress=not args.quiet)
    print(f"wrote {args.out}: fig07..fig18.png, report.md, claims.csv; {int(claims['passed'].sum())}/{len(claims)} "
          f"claims reproduce; {seconds:.1f} s")
    return 0
