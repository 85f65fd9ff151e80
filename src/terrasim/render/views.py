"""Pictures of a saved run: the final top view, one per frame, side-by-side frames of two runs, and the profiles."""

from __future__ import annotations

import numpy as np

from terrasim.analytic.resultants import entry_angle
from terrasim.render import fields
from terrasim.render.image import Footprint, top_view

# what the rear wheel rolls on in each soil mode (simulation/traverse.py)
SOIL_MODES = {"memory": "rear wheel in the front wheel's rut",
              "paper": "rear wheel on a fresh patch of Table 1's compacted soil"}


def _wheel_footprints(run: dict, rear_x: float, front_x: float, time: float):
    """Contact footprints of both wheels at a moment: from the recorded sinkages (entry) and the wheel sizes."""
    summary, series = run["summary"], run["timeseries"]
    vehicle = summary["vehicle"]
    row = series.iloc[int(np.argmin(np.abs(series["time_s"].to_numpy() - time)))]
    y = summary["track_y_m"]
    feet = []
    for x, radius, width, sinkage in ((front_x, vehicle["front_wheel_radius_m"], vehicle["front_wheel_width_m"],
                                       row["sinkage_front_m"]), (rear_x, vehicle["rear_wheel_radius_m"],
                                                                 vehicle["rear_wheel_width_m"], row["sinkage_rear_m"])):
        entry = float(entry_angle(float(sinkage), radius)) if np.isfinite(sinkage) else 0.0
        feet.append(Footprint(back=x - 0.02 * radius, front=x + radius * np.sin(entry), y=y, width=width))
    return feet, [(rear_x, y), (front_x, y)]


def final_image(run: dict, name: str, colour: str, *, scale: int, vmin=None, vmax=None) -> np.ndarray:
    spec = fields.field(name)
    low, high = fields.colour_range(run, name, vmin, vmax)
    frames = run["frames"]
    feet, axles = _wheel_footprints(run, float(frames["rear_x_m"][-1]), float(frames["front_x_m"][-1]),
                                    float(frames["time_s"][-1]))
    summary = run["summary"]
    title = f"{summary['scene']['name']}  {summary['layout']}  t = {frames['time_s'][-1]:.1f} s  {spec.name} ({spec.unit})"
    return top_view(fields.final_values(run, name), cell_size=float(run["terrain"]["cell_size_m"]), vmin=low,
                    vmax=high, cmap=fields.colormap(colour), scale=scale, title=title, unit=spec.unit,
                    footprints=feet, axles=axles)


def frame_image(run: dict, index: int, name: str, colour: str, *, scale: int, low: float, high: float,
                label: str = "") -> np.ndarray:
    spec = fields.field(name)
    frames = run["frames"]
    time = float(frames["time_s"][index])
    feet, axles = _wheel_footprints(run, float(frames["rear_x_m"][index]), float(frames["front_x_m"][index]), time)
    summary = run["summary"]
    title = f"{label or summary['scene']['name']}  {summary['layout']}  t = {time:.2f} s  {spec.name} ({spec.unit})"
    return top_view(fields.frame_values(run, name, index), cell_size=float(frames["cell_size_m"]), vmin=low, vmax=high,
                    cmap=fields.colormap(colour), scale=scale, title=title, unit=spec.unit, footprints=feet, axles=axles)


def profiles_figure(run: dict):
    """Longitudinal (along the track centre) and cross-section (behind the rear wheel) profiles of the final rut,
    with eq 2's s from the run and from the analytic vehicle."""
    from terrasim.plots.style import new_figure

    terrain, summary = run["terrain"], run["summary"]
    rut = 1e3 * terrain["rut_depth_m"]
    cell = float(terrain["cell_size_m"])
    x = (np.arange(rut.shape[1]) + 0.5) * cell
    y = (np.arange(rut.shape[0]) + 0.5) * cell
    row = int(np.clip(round(summary["track_y_m"] / cell - 0.5), 0, rut.shape[0] - 1))
    series = run["timeseries"]
    rear_start, rear_end = float(series["rear_x_m"].iloc[0]), float(series["rear_x_m"].iloc[-1])
    cut_x = rear_start + 0.8 * (rear_end - rear_start)  # late in the rear's travel: past the start-up (its spike)
    column = int(np.clip(round(cut_x / cell - 0.5), 0, rut.shape[1] - 1))
    figure, axes = new_figure(2, 1, size=(10, 8))
    axes[0].plot(x, rut[row], color="C0", label="rut depth on the track centre (top)")
    axes[1].plot(y, rut[:, column], color="C0", label=f"rut depth across the track at x = {cut_x:.2f} m (bottom)")
    axes[0].axvspan(rear_start, rear_end, color="0.9", label="rear axle travel")  # before the legend: it is listed
    steady = summary["results"].get("steady_total_sinkage_m")
    analytic = summary.get("analytic", {}).get("total_sinkage_m")
    mode = summary["soil_mode"]
    for axis in axes:
        if steady is not None:
            note = ", run ended before steady state" if summary["results"].get("steady_reached") is False else ""
            axis.axhline(1e3 * steady, color="C1", ls="--", label=f"s of eq 2, this run ({mode} mode: "
                         f"{SOIL_MODES.get(mode, mode)}): {1e3 * steady:.1f} mm{note}")
        if analytic is not None:  # outputs.analytic_reference: always the paper's soils, whatever the run's mode
            axis.axhline(1e3 * analytic, color="C3", ls=":", label=f"s of eq 2, analytic vehicle (paper mode: "
                         f"{SOIL_MODES['paper']}): {1e3 * analytic:.1f} mm")
        axis.invert_yaxis()
        axis.set_ylabel("rut depth (mm)")
    axes[0].set_xlabel("x along the terrain (m)")
    axes[1].set_xlabel("y across the terrain (m)")
    entries = {}  # one legend for both panels, under them, off the profiles: the profiles first
    for axis in axes:
        entries.update(zip(*reversed(axis.get_legend_handles_labels())))
    entries = dict(sorted(entries.items(), key=lambda entry: not entry[0].startswith("rut depth")))
    figure.legend(list(entries.values()), list(entries), loc="outside lower center", fontsize=8, frameon=False)
    figure.suptitle(f"{summary['scene']['name']}: rut profiles of a {mode}-mode run")
    return figure
