"""The run's time series against distance travelled: tractive efforts, sinkages and axle loads, one panel each, with
the start of the steady part and the analytic vehicle's values for comparison."""

from __future__ import annotations

import numpy as np

# (column, label, scale to the plotted unit) per panel
PANELS = (
    ("tractive effort (N)", (("effective_effort_N", "effective T_D", 1.0), ("effort_front_N", "front wheel", 1.0),
                             ("effort_rear_N", "rear wheel", 1.0)), "effective_effort_N", 1.0),
    ("sinkage (mm)", (("sinkage_front_m", "front wheel", 1e3), ("sinkage_rear_m", "rear wheel", 1e3),
                      ("total_sinkage_m", "total s (eq 2)", 1e3)), "total_sinkage_m", 1e3),
    ("axle load (N)", (("front_load_N", "front axle", 1.0), ("rear_load_N", "rear axle", 1.0)), None, 1.0),
)


def timeseries_figure(run: dict):
    from terrasim.plots.style import new_figure

    series, summary = run["timeseries"], run["summary"]
    distance = series["distance_m"].to_numpy()
    figure, axes = new_figure(len(PANELS), 1, size=(10, 8.5), sharex=True)
    steady_from = summary["results"].get("steady_from_m")
    analytic = summary.get("analytic", {})
    for axis, (label, lines, reference, scale) in zip(axes, PANELS):
        for colour, (column, name, factor) in enumerate(lines):
            if column in series:
                axis.plot(distance, factor * series[column].to_numpy(dtype=float), color=f"C{colour}", label=name)
        value = analytic.get(reference) if reference else None
        if value is not None and np.isfinite(value):
            axis.axhline(scale * value, color="0.3", ls=":", label=f"analytic vehicle ({scale * value:.4g})")
        if steady_from is not None:
            axis.axvline(steady_from, color="0.5", ls="--", lw=0.8, label="steady part from here")
        axis.set_ylabel(label)
        axis.legend(fontsize=8, loc="best")
    axes[-1].set_xlabel("distance travelled (m)")
    figure.suptitle(f"{summary['scene']['name']}: time series ({summary['layout']}, {summary['soil_mode']} mode)")
    return figure
