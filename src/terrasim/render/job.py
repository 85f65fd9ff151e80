"""``terrasim render``: pictures, profiles, videos and meshes from a saved run folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from terrasim import io
from terrasim.errors import InputError, check_range
from terrasim.render import fields
from terrasim.render.image import write_png
from terrasim.scene.files import check_field
from terrasim.scene.scene_schema import RenderSpec
from terrasim.simulation.outputs import read_run

PRODUCTS = ("image", "profiles", "video", "mesh", "view3d")


def parse_products(text: str, option: str = "--render") -> list[str]:
    chosen = [item.strip() for item in str(text).split(",") if item.strip()]
    if "all" in chosen:
        return list(PRODUCTS)
    unknown = [item for item in chosen if item not in PRODUCTS]
    if unknown or not chosen:
        raise InputError(option, text, "a comma-separated list of " + ", ".join(PRODUCTS) + " (or all)")
    return chosen


def render_run(folder, out=None, *, products=PRODUCTS, field: str | None = None, colormap: str | None = None,
               vmin=None, vmax=None, fps: int | None = None, scale: int | None = None, gif: bool = False,
               compare=None, progress: bool = True, world: int | None = None) -> dict:
    """Render a run folder (or, with ``world``, that world of a traverse sweep's folder) into ``out`` (default:
    FOLDER/render, or FOLDER/render-world-ID): ``products`` of image, profiles, video, mesh, view3d (a list, or
    comma-separated text; ``all``), the rut ``field`` under ``colormap`` in display units from ``vmin`` to
    ``vmax``, ``fps`` frames a second, ``scale`` pixels a cell, a GIF, a second run to ``compare`` side by side.
    Returns what was written (kind -> path)."""
    if world is not None:
        from terrasim.sweep.traverse import world_folder

        folder, out = world_folder(folder, world), out or Path(folder) / f"render-world-{world}"
    if isinstance(products, str):
        products = parse_products(products, "products")
    run = read_run(folder)
    defaults = run["summary"]["scene"]["content"].get("render", {})
    field = field or defaults.get("field", "rut_depth")
    colormap = colormap or defaults.get("colormap", "viridis")
    fields.field(field), fields.colormap(colormap)  # validate before any work
    # the rules of the scene's [render] table, for the options too
    scale = check_field("--scale", defaults.get("scale", 3) if scale is None else scale, RenderSpec, "scale",
                        "the scene's render.scale (pixels a cell)")
    fps = check_field("--fps", defaults.get("fps", 12) if fps is None else fps, RenderSpec, "fps",
                      "the scene's render.fps")
    vmin = defaults.get("vmin") if vmin is None else check_range("--vmin", vmin)
    vmax = defaults.get("vmax") if vmax is None else check_range("--vmax", vmax)
    if vmin is not None and vmax is not None and not vmax > vmin:
        raise InputError("--vmax", vmax, f"a number above --vmin = {vmin:g}")
    out = Path(out) if out else Path(folder) / "render"
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    from terrasim.render import views

    if "image" in products:
        write_png(out / f"{field}.png", views.final_image(run, field, colormap, scale=scale, vmin=vmin, vmax=vmax))
        written["image"] = str(out / f"{field}.png")
    if "profiles" in products:
        io.save_figure(out / "profiles.png", views.profiles_figure(run))
        written["profiles"] = str(out / "profiles.png")
    if "video" in products:
        from terrasim.render.video import write_video

        runs, labels = [run], None
        if compare:
            runs.append(read_run(compare))
            labels = [run["summary"]["scene"]["name"] + f" ({run['summary']['soil_mode']})",
                      runs[1]["summary"]["scene"]["name"] + f" ({runs[1]['summary']['soil_mode']})"]
        name = ("compare_" if compare else "") + f"{field if fields.field(field).in_frames else 'rut_depth'}"
        path = out / f"{name}.{'gif' if gif else 'mp4'}"
        written["video"] = str(path)
        written["video_stats"] = write_video(path, runs, field if fields.field(field).in_frames else "rut_depth",
                                             colormap, scale=scale, fps=fps, vmin=vmin, vmax=vmax, labels=labels,
                                             progress=progress)
    if "mesh" in products or "view3d" in products:
        from terrasim.render.mesh import terrain_mesh, wheel_meshes, write_meshes

        if "mesh" in products:
            written["mesh"] = [str(p) for p in write_meshes(out, run, colormap)]
        if "view3d" in products:
            from terrasim.render.raster import auto_relief, render

            low, high = fields.colour_range(run, "rut_depth", vmin, vmax)
            vehicle = run["summary"]["vehicle"]
            relief = auto_relief(float(np.nanmax(run["terrain"]["rut_depth_m"])),
                                 min(vehicle["front_wheel_radius_m"], vehicle["rear_wheel_radius_m"]))
            picture = render(terrain_mesh(run, colormap, low, high), wheel_meshes(run), relief=relief,
                             title=f"{run['summary']['scene']['name']}: rut depth, relief x{relief:g}",
                             colour_bar=(low, high, fields.colormap(colormap), fields.field("rut_depth").unit))
            write_png(out / "view3d.png", picture)
            written["view3d"] = str(out / "view3d.png")
    return written
