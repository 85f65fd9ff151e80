"""The report page of one run folder: the scene, the summary, the time series, the rut image, the profiles, the 3-D
view and the rut video, drawn by terrasim.render (into a scratch folder, so the run folder is left as it was)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from terrasim import __version__, io
from terrasim.report import html
from terrasim.report.quantities import summary_label
from terrasim.simulation.outputs import read_run

# summary.json's steady values beside the analytic vehicle's same quantity
ANALYTIC_TWINS = {"steady_effective_effort_N": "effective_effort_N", "steady_sinkage_front_m": "sinkage_front_m",
                  "steady_sinkage_rear_m": "sinkage_rear_m", "steady_total_sinkage_m": "total_sinkage_m"}
MAX_FRAME_PICTURES = 48  # without a video: this many frames, evenly spaced, keep the page small


def run_page(folder: str | Path) -> str:
    """The page's HTML; a missing or unreadable file or another format version is an ``InputError`` (before any
    drawing)."""
    from terrasim.render.job import render_run

    run = read_run(folder)
    summary = run["summary"]
    with tempfile.TemporaryDirectory(prefix="terrasim-report-") as scratch:
        drawn = render_run(folder, Path(scratch), products=["image", "profiles", "view3d"], progress=False)
        series_png = Path(scratch) / "timeseries.png"
        from terrasim.report.timeseries import timeseries_figure

        io.save_figure(series_png, timeseries_figure(run))
        sections = [
            _status(summary),
            html.section("Scene", *_scene(summary, run)),
            html.section("Summary", *_summary(summary)),
            html.section("Time series", html.png(series_png, "time series against distance")),
            html.section("Rut", html.png(Path(drawn["image"]), "final rut, top view", "final field, top view"),
                         html.png(Path(drawn["profiles"]), "rut profiles")),
            html.section("3-D view", html.png(Path(drawn["view3d"]), "3-D view of the rutted terrain")),
            html.section("Rut video", _video(folder, run, Path(scratch))),
            html.section("Provenance", _provenance(folder, summary)),
        ]
    name = summary["scene"]["name"]
    description = summary["scene"]["content"].get("scene", {}).get("description", "")
    return html.page(f"terrasim run: {name}", description, sections)


def _status(summary: dict) -> str:
    reason = f" ({summary['reason']})" if summary.get("reason") else ""
    partial = "" if summary.get("complete") else "; the run was interrupted: what it wrote up to then is shown"
    ok = summary.get("complete") and summary.get("status") == "complete"
    return html.paragraph(f"status: {summary['status']}{reason}{partial}", "status-ok" if ok else "status-bad")


def _scene(summary: dict, run: dict) -> list[str]:
    content, vehicle, analytic = summary["scene"]["content"], summary["vehicle"], summary.get("analytic", {})
    terrain, drive = content.get("terrain", {}), content.get("run", {})
    soil = terrain.get("soil")
    rows = [
        ["layout", summary["layout"], ""], ["soil mode", summary["soil_mode"], ""],
        ["soil", soil if isinstance(soil, str) else (soil or {}).get("name", "inline table"), ""],
        ["slope at the start", analytic.get("slope_rad"), "rad"], ["slip at the start", analytic.get("slip"), "-"],
        ["eccentricity e", vehicle["eccentricity"], "-"], ["pull height H", vehicle["pull_height_m"], "m"],
        ["weight W", vehicle["weight_N"], "N"], ["wheelbase D", vehicle["wheelbase_m"], "m"],
        ["front wheel radius", vehicle["front_wheel_radius_m"], "m"],
        ["front wheel width", vehicle["front_wheel_width_m"], "m"],
        ["rear wheel radius", vehicle["rear_wheel_radius_m"], "m"],
        ["rear wheel width", vehicle["rear_wheel_width_m"], "m"],
        ["terrain length", terrain.get("length"), "m"], ["terrain width", terrain.get("width"), "m"],
        ["cell size", terrain.get("cell_size"), "m"], ["distance to travel", drive.get("distance"), "m"],
        ["frames saved", len(run["frames"]["time_s"]), ""],
        ["backend", f"{summary['backend']['name']} on {summary['backend']['device']}", ""],
    ]
    particles = summary.get("particles")
    if particles:  # a particle run's own bin and lattice, beside the scene's terrain it did not use
        rows += [["particle bin (length, width, depth)", ", ".join(f"{v:g}" for v in particles["bin_m"]), "m"],
                 ["lattice spacing", particles["cell_size"], "m"], ["particles", particles["particles"], ""],
                 ["particle-steps per second", particles["particle_steps_per_s"], "1/s"]]
        inside = [v for v in particles.get("deepest_inside_rim_m") or () if v is not None]
        if inside:  # eq. B2's guard: negative, every centre stayed outside the rims
            rows.append(["deepest particle centre inside a rim (negative: outside)", max(inside), "m"])
    return [html.table(["parameter", "value", "unit"], rows),
            html.collapsible(f"the scene as run ({Path(summary['scene']['source']).name}, with any --set applied)",
                             html.preformatted(_toml(content)))]


def _toml(content: dict) -> str:
    import tomli_w

    return tomli_w.dumps(content)


def _summary(summary: dict) -> list[str]:
    results, analytic = summary.get("results", {}), summary.get("analytic", {})
    parts = []
    if results:
        rows = [[summary_label(key), value, analytic.get(ANALYTIC_TWINS[key]) if key in ANALYTIC_TWINS else None]
                for key, value in results.items()]
        parts.append(html.table(["quantity", "this run", "analytic vehicle"], rows))
        if results.get("steady_reached") is False:
            parts.append(html.notice("The run ended before its steady state: the steady values include the "
                                     "start-up."))
    else:
        parts.append(html.notice("The run has no steady values: no step was solved in its steady part."))
    other = [[f"volume: {summary_label(key)}", value] for key, value in summary.get("volume", {}).items()]
    other += [[f"timing: {summary_label(key)}", value] for key, value in summary.get("timing", {}).items()]
    parts.append(html.table(["quantity", "value"], other))
    return parts


def _video(folder, run: dict, scratch: Path) -> str:
    """The rut video in a <video> element; where no H.264 encoder is installed, its frames as pictures and a
    one-line notice instead (never a video element that cannot play)."""
    from terrasim.render.job import render_run
    from terrasim.render.video import VideoEncoderUnavailable
    from terrasim.scene.scene_schema import RenderSpec

    settings = RenderSpec(**run["summary"]["scene"]["content"].get("render", {}))
    count = len(run["frames"]["time_s"])
    try:
        written = render_run(folder, scratch / "video", products=["video"], progress=False)
    except VideoEncoderUnavailable as error:
        return html.notice(f"No video: {error}; the {count} frames are shown as pictures below.") + _frames(
            run, settings)
    stats = written["video_stats"]
    return html.video(Path(written["video"]), f"{stats['frames']} frames at {settings.fps} fps "
                      f"({stats['frames'] / settings.fps:.2f} s), {stats['width']} x {stats['height']} px, H.264")


def _frames(run: dict, settings) -> str:
    import cv2

    from terrasim.render import fields
    from terrasim.render.video import frames_of

    name = settings.field if fields.field(settings.field).in_frames else "rut_depth"
    times = run["frames"]["time_s"]
    chosen = set(np.linspace(0, len(times) - 1, min(len(times), MAX_FRAME_PICTURES)).round().astype(int).tolist())
    pictures = []
    for index, frame in enumerate(frames_of([run], name, settings.colormap, settings.scale, settings.vmin,
                                            settings.vmax)):
        if index in chosen:
            pictures.append(html.png(cv2.imencode(".png", frame)[1].tobytes(), f"frame {index}",
                                     f"frame {index + 1} of {len(times)}, t = {times[index]:.2f} s"))
    return "".join(pictures)


def _provenance(folder, summary: dict) -> str:
    versions = ", ".join(f"{name} {value}" for name, value in summary.get("versions", {}).items() if value)
    machine = summary.get("machine", {}).get("platform", "")
    return html.paragraph(f"run folder {Path(folder).resolve()}, scene hash {summary['scene']['hash'][:12]}; "
                          f"written with {versions} on {machine}; this page by terrasim {__version__}.")
