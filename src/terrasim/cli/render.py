"""Render a saved run: rut image, profiles, rut video (MP4 or GIF), terrain meshes, a 3-D view. Off-screen, from the
files ``terrasim run`` wrote; no simulator and no GPU needed.

Usage: terrasim render RUN_FOLDER [--what image,profiles,video,mesh,view3d] [--field rut_depth] [--colormap viridis]
       [--vmin V --vmax V] [--fps N] [--scale PX] [--gif] [--compare OTHER_RUN_FOLDER] [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from terrasim.progress import add_arguments as add_progress_arguments
from terrasim.render.fields import COLORMAPS, FIELDS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_folder", type=Path, help="a folder written by terrasim run (or a traverse sweep's, with "
                        "--world)")
    parser.add_argument("--world", type=int, default=None, help="a traverse sweep's world (its scenario id)")
    parser.add_argument("--what", default="image,profiles,video,mesh,view3d", help="what to render (comma-separated)")
    parser.add_argument("--field", default=None, help="field: " + ", ".join(FIELDS))
    parser.add_argument("--colormap", default=None, help="colormap: " + ", ".join(COLORMAPS))
    parser.add_argument("--vmin", type=float, default=None, help="colour range low, display units (default: the run's)")
    parser.add_argument("--vmax", type=float, default=None, help="colour range high")
    parser.add_argument("--fps", type=int, default=None, help="video frame rate")
    parser.add_argument("--scale", type=int, default=None, help="pixels per cell")
    parser.add_argument("--gif", action="store_true", help="a GIF instead of an MP4")
    parser.add_argument("--compare", type=Path, default=None, help="a second run, side by side in the video")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default RUN_FOLDER/render)")
    add_progress_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from terrasim import render_run
    from terrasim.errors import named_as

    with named_as({"products": "--what"}):
        written = render_run(args.run_folder, args.out, products=args.what, field=args.field,
                             colormap=args.colormap, vmin=args.vmin, vmax=args.vmax, fps=args.fps, scale=args.scale,
                             gif=args.gif, compare=args.compare, progress=not args.quiet, world=args.world)
    for kind, path in written.items():
        if kind != "video_stats":
            print(f"{kind}: {path}")
    return 0
