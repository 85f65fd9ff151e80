"""Video rendering speed: frames per second encoding the rut video of a 2 m traverse on a 5 mm grid.

Renders the run folder in TERRASIM_BENCH_RUN if set, else runs ``muro1997-4wd`` (2 m, 5 mm, one frame per step)
once into a temporary folder first (about a minute on one CPU core)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def run(quick: bool = False) -> list[dict]:
    from terrasim.render.job import render_run
    from terrasim.simulation.run import run_scene

    folder = os.environ.get("TERRASIM_BENCH_RUN")
    if folder is None:
        folder = Path(tempfile.gettempdir()) / ("terrasim-bench-2m" + ("-quick" if quick else ""))
        if not (folder / "summary.json").exists():
            overrides = ["run.frame_every=1"] + (["run.distance=0.3"] if quick else [])
            run_scene("muro1997-4wd", folder, overrides=overrides, show_progress=False)
    rows = []
    for suffix in ("mp4", "gif"):
        stats = render_run(folder, Path(folder) / f"bench-{suffix}", products=["video"], gif=suffix == "gif",
                           progress=False)["video_stats"]
        rows.append({"suite": "render", "case": f"rut video ({suffix}), {stats['frames']} frames of "
                     f"{stats['width']}x{stats['height']} px", "backend": "opencv" if suffix == "mp4" else "pillow",
                     "device": "cpu", "seconds": stats["seconds"], "frames_per_second": stats["fps_rendered"]})
    return rows
