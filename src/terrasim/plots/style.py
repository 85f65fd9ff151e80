"""One look for every figure: headless Agg backend, a grid, readable sizes."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # off-screen: terrasim runs on headless machines and clusters

import matplotlib.pyplot as plt  # noqa: E402


def new_figure(rows: int = 1, columns: int = 1, *, size=(8, 5), sharex: bool = False, sharey: bool = False,
               squeeze: bool = True, height_ratios=None):
    """A figure and its axes, with the project's style applied."""
    figure, axes = plt.subplots(rows, columns, figsize=size, sharex=sharex, sharey=sharey, squeeze=squeeze,
                                constrained_layout=True, height_ratios=height_ratios)
    figure.get_layout_engine().set(rect=(0, 0, 1, 0.98))
    for axis in (axes.flat if hasattr(axes, "flat") else [axes]):
        axis.grid(True, color="0.9", lw=0.6)
    return figure, axes
