"""The plots of a traverse sweep: the mobility map (the share of rough terrains each scenario crossed, over slope and
soil, a panel per layout: ``mobility.png``) and the distribution of T_D over the worlds (its mean over each run,
a histogram per layout: ``effort_distribution.png``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from terrasim import io

LAYOUT = "drive.layout"
SLOPE = "terrain.slope"
SOIL = "terrain.soil"


def plot_traverse_sweep(folder: Path, results: pd.DataFrame) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    drawn = []
    mobility_path = folder / "mobility.parquet"
    if mobility_path.is_file():
        mobility = pd.read_parquet(mobility_path)
        if SLOPE in mobility.columns:
            drawn.append(_mobility_map(folder, mobility))
    effort = results[(results["output"] == "mean_effort") & np.isfinite(results["value"])]
    if len(effort):
        drawn.append(_effort_distribution(folder, effort))
    return drawn


def _layouts(table: pd.DataFrame) -> list:
    return sorted(table[LAYOUT].unique()) if LAYOUT in table.columns else [None]


def _mobility_map(folder: Path, mobility: pd.DataFrame) -> Path:
    import matplotlib.pyplot as plt

    layouts = _layouts(mobility)
    soils = sorted(mobility[SOIL].unique()) if SOIL in mobility.columns else [None]
    slopes = np.sort(mobility[SLOPE].unique())
    figure, axes = plt.subplots(1, len(layouts), figsize=(4.2 * len(layouts), 3.2), squeeze=False,
                                constrained_layout=True)
    for axis, layout in zip(axes[0], layouts):
        part = mobility if layout is None else mobility[mobility[LAYOUT] == layout]
        grid = np.full((len(soils), len(slopes)), np.nan)
        for (k, soil), (m, slope) in ((a, b) for a in enumerate(soils) for b in enumerate(slopes)):
            rows = part[(part[SLOPE] == slope) & ((part[SOIL] == soil) if soil is not None else True)]
            if len(rows):
                grid[k, m] = float(rows["mobility"].mean())
        image = axis.imshow(grid, vmin=0.0, vmax=1.0, cmap="RdYlGn", aspect="auto", origin="lower")
        for k in range(len(soils)):
            for m in range(len(slopes)):
                if np.isfinite(grid[k, m]):
                    axis.text(m, k, f"{100 * grid[k, m]:.0f} %", ha="center", va="center", fontsize=8)
        axis.set_xticks(range(len(slopes)), [f"{np.degrees(s):.1f}" for s in slopes])
        axis.set_yticks(range(len(soils)), [str(s) for s in soils])
        axis.set_xlabel("slope (deg)")
        axis.set_title(f"{layout}: terrains crossed" if layout else "terrains crossed")
    figure.colorbar(image, ax=axes[0].tolist(), label="mobility (share of rough terrains crossed)")
    path = folder / "mobility.png"
    io.save_figure(path, figure, dpi=120)
    plt.close(figure)
    return path


def _effort_distribution(folder: Path, effort: pd.DataFrame) -> Path:
    import matplotlib.pyplot as plt

    layouts = _layouts(effort)
    figure, axis = plt.subplots(figsize=(6.4, 3.6), constrained_layout=True)
    values = [effort[effort[LAYOUT] == layout]["value"].to_numpy() if layout else effort["value"].to_numpy()
              for layout in layouts]
    bins = np.histogram_bin_edges(np.concatenate(values), bins=min(40, max(8, len(effort) // 10)))
    for layout, value in zip(layouts, values):
        axis.hist(value, bins=bins, alpha=0.6, label=f"{layout} ({len(value)} worlds, mean {value.mean():.0f} N)"
                  if layout else f"{len(value)} worlds, mean {value.mean():.0f} N")
    low, high = bins[0], bins[-1]
    if low <= 0.0 <= high or abs(min(abs(low), abs(high))) < 0.1 * (high - low):
        axis.axvline(0.0, color="k", lw=0.8)  # where 0 is in view: climbing or not
    axis.set_xlabel("T_D, mean over each run (N)")
    axis.set_ylabel("worlds")
    axis.set_title("tractive effort over the worlds")
    axis.legend(fontsize=8)
    path = folder / "effort_distribution.png"
    io.save_figure(path, figure, dpi=120)
    plt.close(figure)
    return path
