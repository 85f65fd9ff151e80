"""The standard plots of a finished sweep, drawn from its results.parquet (what every sweep writes, whatever its
``derived`` list asked for), grid beside analytic:

- a vehicle sweep of driving layouts with the ``effort`` output: T_Dmax (``derive.tdmax``: the best effort over
  the sweep's slips; T_D at its one slip if it swept one) against eccentricity and slope, per layout
  (``tdmax_<layout>.png``; a heat map when both were swept);
- any other sweep (a wheel sweep, braking layouts, no effort output): each output against the most-swept axis
  (``outputs.png``).

Each other swept axis (pull height, a soil constant, ...) gets its own row of panels or its own line, so no
combination is averaged away.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pandas as pd

from terrasim import io
from terrasim.errors import InputError
from terrasim.sweep import derive
from terrasim.sweep.spec import AXES, BATCH_AXES, VEHICLE_OUTPUT_UNITS, WHEEL_OUTPUT_UNITS

AXIS_LABELS = {"eccentricity": "eccentricity e", "slope": "slope beta / pi", "slip": "slip", "load": "load W (N)",
               "pull_height": "pull height H (m)"}
AXIS_UNITS = {"slope": "rad", "load": "N", "pull_height": "m", "weight": "N", "cell_size": "m"}  # SI, as swept
MODEL_STYLES = {"grid": {"ls": "-", "marker": "o"}, "analytic": {"ls": "--", "marker": "s"}}


def read_sweep(folder) -> pd.DataFrame:
    path = Path(folder) / "results.parquet"
    if not path.is_file():
        raise InputError("--plot", str(folder), "a finished sweep's folder (results.parquet is missing: run the sweep "
                         "to its end, or --resume it)")
    return io.read_checked(path, pd.read_parquet, "--plot", "a sweep's results (Parquet)")


def plot_sweep(folder) -> list[Path]:
    """A finished sweep's standard plots, into its folder; returns their paths. A traverse sweep: its mobility map
    (the share of worlds that finish, per layout, slope and soil) and its distribution of T_D [N]; a steady sweep:
    T_Dmax [N] and the slip of it against its axes, or each output against its axes."""
    folder = Path(folder)
    results = read_sweep(folder)
    if "mobile" in set(results["output"]):  # a traverse sweep
        from terrasim.sweep.traverse_plots import plot_traverse_sweep

        return plot_traverse_sweep(folder, results)
    best = derive.tdmax(results) if "effort" in set(results["output"]) else pd.DataFrame()
    if best.empty:
        return [_plot_outputs(folder, results)]
    return _plot_tdmax(folder, best, results)


def _varied(table: pd.DataFrame, exclude=()) -> list[str]:
    """The sweep's axes that take more than one value in ``table`` (the model aside)."""
    return [c for c in table.columns if c in AXES and c not in exclude and table[c].nunique(dropna=False) > 1]


def _combinations(table: pd.DataFrame, columns: list[str]):
    """(label, rows) for each combination of ``columns``' values; one unlabelled group when there are none."""
    if not columns:
        yield "", table
        return
    for key, rows in table.groupby(columns, sort=True, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        yield ", ".join(f"{name} {value:g} {AXIS_UNITS.get(name, '')}".rstrip() if isinstance(value, float)
                        else f"{name} {value}" for name, value in zip(columns, key)), rows


def _plot_tdmax(folder: Path, best: pd.DataFrame, results: pd.DataFrame) -> list[Path]:
    from matplotlib.colors import Normalize

    from terrasim.plots.style import new_figure

    slips = sorted(results.loc[results["output"] == "effort", "slip"].unique())
    quantity = "T_Dmax" if len(slips) > 1 else f"T_D at slip {slips[0]:g}"
    models = list(dict.fromkeys(best["model"]))
    written = []
    for layout, rows in best.groupby("layout", sort=False):
        swept = [name for name in ("eccentricity", "slope") if name in rows and rows[name].nunique() > 1]
        heat = len(swept) == 2
        others = _varied(rows, exclude=("layout", *swept))
        # a heat map per combination of the other swept axes (a row of panels each); else lines in one row
        x = None if heat else (swept or sorted(others, key=lambda name: -rows[name].nunique()) or ["slope"])[0]
        groups = list(_combinations(rows, others)) if heat else [("", rows)]
        figure, axes = new_figure(len(groups), len(models), size=(6 * len(models), 4.8 * len(groups)), squeeze=False)
        values = rows["max_tractive_effort_N"] / 1e3
        norm = Normalize(float(values.min()), float(values.max()))  # one colour scale: the models compare by eye
        for (label, part), row_axes in zip(groups, axes):
            for axis, model in zip(row_axes, models):
                mine = part[part["model"] == model]
                if heat:
                    _heat_map(figure, axis, mine, norm, quantity)
                else:
                    _lines(axis, mine, x, quantity)
                axis.set_title(f"{layout}, {model}" + (f", {label}" if label else ""))
        target = folder / f"tdmax_{layout}.png"
        io.save_figure(target, figure)
        written.append(target)
    return written


def _lines(axis, part: pd.DataFrame, x: str, quantity: str) -> None:
    for label, lines in _combinations(part, _varied(part, exclude=("layout", x))):
        lines = lines.sort_values(x)
        axis.plot(lines[x] / (np.pi if x == "slope" else 1.0), lines["max_tractive_effort_N"] / 1e3, "o-",
                  label=label or None)
    axis.axhline(0.0, color="0.5", lw=0.8)
    axis.set_xlabel(AXIS_LABELS.get(x, x))
    axis.set_ylabel(f"{quantity} (kN)")
    if axis.get_legend_handles_labels()[1]:
        axis.legend(fontsize=7)


def _heat_map(figure, axis, part: pd.DataFrame, norm, quantity: str) -> None:
    grid = part.pivot_table(index="slope", columns="eccentricity", values="max_tractive_effort_N", aggfunc="first")
    kilonewtons = grid.to_numpy() / 1e3
    image = axis.pcolormesh(grid.columns, grid.index / np.pi, kilonewtons, cmap="viridis", norm=norm,
                            shading="nearest")
    axis.grid(False)  # the style's grid would hatch the cells
    if np.nanmin(kilonewtons) < 0.0 < np.nanmax(kilonewtons):  # where the vehicle stops climbing
        axis.contour(grid.columns, grid.index / np.pi, kilonewtons, levels=[0.0], colors="white")
    if kilonewtons.size <= 80:  # a small sweep: each cell's value, readable on either end of the colour map
        for (j, beta), (i, e) in itertools.product(enumerate(grid.index), enumerate(grid.columns)):
            value = kilonewtons[j, i]
            if np.isfinite(value):
                axis.text(e, beta / np.pi, f"{value:.2f}", ha="center", va="center", fontsize=7,
                          color="black" if norm(value) > 0.5 else "white")
    figure.colorbar(image, ax=axis, label=f"{quantity} (kN); white line: 0")
    axis.set_xlabel(AXIS_LABELS["eccentricity"])
    axis.set_ylabel(AXIS_LABELS["slope"])


def _plot_outputs(folder: Path, results: pd.DataFrame) -> Path:
    from terrasim.plots.style import new_figure

    units = {**VEHICLE_OUTPUT_UNITS, **WHEEL_OUTPUT_UNITS}
    outputs = list(dict.fromkeys(results["output"]))
    scenarios = results.drop_duplicates(["scenario", "model"])
    varied = _varied(scenarios)
    # along x the batch axis with the most values (slip in a wheel sweep), else any axis swept
    candidates = [a for a in varied if a in BATCH_AXES] or varied or ["slip"]
    x = max(candidates, key=lambda name: scenarios[name].nunique())
    columns = min(3, len(outputs))
    rows = -(-len(outputs) // columns)
    figure, axes = new_figure(rows, columns, size=(5.0 * columns, 3.8 * rows), squeeze=False)
    for axis, output in itertools.zip_longest(axes.flat, outputs):
        if output is None:
            axis.set_visible(False)
            continue
        part = results[results["output"] == output]
        unit = units.get(output, "-")
        factor, unit = (1e3, "mm") if unit == "m" else (1.0, unit)
        for model, rows_of_model in part.groupby("model", sort=False):
            others = _combinations(rows_of_model, _varied(rows_of_model, exclude=(x,)))
            for colour, (label, lines) in enumerate(others):  # a colour per combination, a line style per model
                lines = lines.sort_values(x)
                axis.plot(lines[x] / (np.pi if x == "slope" else 1.0), factor * lines["value"], color=f"C{colour}",
                          ms=3, **MODEL_STYLES.get(model, {}), label=f"{model}" + (f", {label}" if label else ""))
        axis.set_xlabel(AXIS_LABELS.get(x, x))
        axis.set_ylabel(f"{output} ({unit})")
        axis.legend(fontsize=7)
    target = folder / "outputs.png"
    io.save_figure(target, figure)
    return target

