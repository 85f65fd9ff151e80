"""Write one self-contained HTML page of a run or sweep folder: scene, summary, time series, rut image, profiles,
3-D view and the rut video (a run); the results table and plots (a sweep). Pictures and video are inside the file.

Usage: terrasim report FOLDER [--out FILE.html]   (default FOLDER/report.html)
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("folder", type=Path, help="a folder written by terrasim run or terrasim sweep")
    # dest out_file: this --out is a file, not the folder every other command's --out is (cli._check_out)
    parser.add_argument("--out", dest="out_file", type=Path, default=None, metavar="FILE",
                        help="the page to write (default FOLDER/report.html)")
    parser.add_argument("--world", type=int, default=None, help="a traverse sweep's world (its scenario id): its run's "
                        "page")


def run(args: argparse.Namespace) -> int:
    from terrasim import write_report

    print(f"report: {write_report(args.folder, args.out_file, world=args.world)}")
    return 0
