"""The standard plots of a finished sweep: T_Dmax over eccentricity x slope per layout (a heat map when both were
swept), grid beside analytic."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from terrasim import io
from terrasim.errors import InputError


def plot_sweep(folder) -> list[Path]:
    from terrasim.plots.style import new_figure

    folder = Path(folder)
    path = folder / "tdmax.parquet"
    if not path.is_file():
        raise InputError("--plot", str(folder), "a finished vehicle sweep with derived = [\"tdmax\", ...]")
    table = pd.read_parquet(path)
    written = []
    models = list(dict.fromkeys(table["model"]))
    for layout, rows in table.groupby("layout", sort=False):
        figure, axes = new_figure(1, len(models), size=(6 * len(models), 4.8), squeeze=False)
        for axis, model in zip(axes[0], models):
            part = rows[rows["model"] == model]
            if {"eccentricity", "slope"} <= set(part.columns) and part["eccentricity"].nunique() > 1 \
                    and part["slope"].nunique() > 1:
                grid = part.pivot_table(index="slope", columns="eccentricity", values="max_tractive_effort_N")
                image = axis.pcolormesh(grid.columns, grid.index / np.pi, grid.to_numpy() / 1e3, cmap="viridis",
                                        shading="nearest")
                axis.contour(grid.columns, grid.index / np.pi, grid.to_numpy(), levels=[0.0], colors="white")
                figure.colorbar(image, ax=axis, label="T_Dmax (kN)")
                axis.set_xlabel("eccentricity e")
                axis.set_ylabel("slope beta / pi")
            else:
                x = "eccentricity" if "eccentricity" in part and part["eccentricity"].nunique() > 1 else "slope"
                part = part.sort_values(x)
                axis.plot(part[x], part["max_tractive_effort_N"] / 1e3, "o-")
                axis.set_xlabel(x)
                axis.set_ylabel("T_Dmax (kN)")
            axis.set_title(f"{layout}, {model}")
        target = folder / f"tdmax_{layout}.png"
        io.save_figure(target, figure)
        written.append(target)
    return written
