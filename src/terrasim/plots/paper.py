"""Figs 7-18 of Muro (1997), drawn like the paper's: same axes, same ranges, the three layouts on one plot.

Display units are the paper's (kN, cm, %, multiples of pi); the tables are SI.
"""

from __future__ import annotations

import numpy as np

from terrasim.plots.style import new_figure
from terrasim.vehicle.equilibrium import STATUS_OK

LINE = {"4WD": "-", "RWD": "--", "FWD": ":", "4WB": "-", "RWB": "--", "FWB": ":"}
COLOUR = {"4WD": "C0", "RWD": "C3", "FWD": "C2", "4WB": "C0", "RWB": "C3", "FWB": "C2"}


def _layouts(table):
    return list(dict.fromkeys(table["layout"]))


def _stability_marks(axis):
    for e in (-1 / 6, 1 / 6):
        axis.axvline(e, color="0.5", lw=0.8, ls="-.")
    axis.text(-1 / 6, axis.get_ylim()[0], " -1/6", va="bottom", fontsize=8)
    axis.text(1 / 6, axis.get_ylim()[0], " 1/6", va="bottom", fontsize=8)


def _failed_marks(axis, rows, x_column):
    """Where a layout has no equilibrium (e.g. an axle lifts off): crosses in a strip along the foot of the axes,
    one row per layout (4WD/4WB lowest), not at a value of 0, which would read as data."""
    failed = rows[rows["status"] != STATUS_OK]
    if not failed.empty:
        layout = rows["layout"].iloc[0]
        height = 0.03 + 0.04 * ("4RF".index(layout[0]))  # axes fraction
        axis.plot(failed[x_column], np.full(len(failed), height), "x", color=COLOUR[layout], ms=5, clip_on=False,
                  transform=axis.get_xaxis_transform(), label=f"{layout}: {failed['status'].iloc[0]} (x, at the foot)")


def _legend(axis):
    """The legend inside the axes where it is short; beside them where it is long (it hid curves of Fig 18)."""
    _, labels = axis.get_legend_handles_labels()
    if len(labels) > 6:
        axis.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    else:
        axis.legend(fontsize=8)


def _caption(figure, text):
    figure.suptitle(text, fontsize=10)


def effort_vs_eccentricity(table, column, title, ylabel, ylim):
    """Fig 7 (T_Dmax) or Fig 12 (T_B-20) against e in [-0.3, 0.3], stability marks at +-1/6."""
    figure, axis = new_figure(size=(7, 5))
    for layout in _layouts(table):
        rows = table[table["layout"] == layout]
        axis.plot(rows["eccentricity"], rows[column] / 1e3, LINE[layout], color=COLOUR[layout], label=layout)
        _failed_marks(axis, rows, "eccentricity")
    axis.set_xlim(-0.3, 0.3)
    axis.set_ylim(*ylim)
    axis.axhline(0.0, color="0.3", lw=0.8)
    axis.set_xlabel("eccentricity e")
    axis.set_ylabel(ylabel)
    _stability_marks(axis)
    _legend(axis)
    _caption(figure, title)
    return figure


def quantity_vs_slip(table, column, title, ylabel, *, scale, braking, ylim=None, downward=False):
    """Figs 8-11 (against slip 0..40 %) and 13-16 (against skid -40..0 %)."""
    figure, axis = new_figure(size=(7, 5))
    for layout in _layouts(table):
        rows = table[(table["layout"] == layout) & (table["status"] == STATUS_OK)]
        axis.plot(100 * rows["slip"], rows[column] * scale, LINE[layout], color=COLOUR[layout],
                  label=f"{layout} (e = {rows['eccentricity'].iloc[0]:+.3g})" if len(rows) else layout)
        _failed_marks(axis, table[table["layout"] == layout].assign(slip=lambda t: 100 * t["slip"]), "slip")
    axis.set_xlim(-40, 0) if braking else axis.set_xlim(0, 40)
    if ylim:
        axis.set_ylim(*ylim)
    if downward:
        axis.invert_yaxis()  # the paper draws sinkage growing downwards
    axis.axhline(0.0, color="0.3", lw=0.8)
    axis.set_xlabel("skid i (%)" if braking else "slip ratio i (%)")
    axis.set_ylabel(ylabel)
    _legend(axis)
    _caption(figure, title)
    return figure


def effort_vs_slope(table, column, title, ylabel, *, braking, ylim, beta_max=None):
    """Fig 17 (T_Dmax against beta in [0, pi/12]) and Fig 18 (T_B-20 against beta in [-pi/12, 0])."""
    figure, axis = new_figure(size=(7, 5))
    for layout in _layouts(table):
        rows = table[table["layout"] == layout]
        axis.plot(rows["slope_rad"], rows[column] / 1e3, LINE[layout], color=COLOUR[layout], label=layout)
        _failed_marks(axis, rows, "slope_rad")
        if beta_max and np.isfinite(beta_max.get(layout, np.nan)):
            axis.plot(beta_max[layout], 0.0, "o", color=COLOUR[layout], ms=5)
            axis.annotate(f"{beta_max[layout] / np.pi:.3f}pi", (beta_max[layout], 0.0), textcoords="offset points",
                          xytext=(3, 6), fontsize=8, color=COLOUR[layout])
    ticks = np.array([-3, -2, -1, 0]) if braking else np.array([0, 1, 2, 3])
    names = {-3: "-pi/12", -2: "-pi/18", -1: "-pi/36", 0: "0", 1: "pi/36", 2: "pi/18", 3: "pi/12"}
    axis.set_xticks(ticks * np.pi / 36, [names[int(t)] for t in ticks])
    axis.set_xlim(ticks.min() * np.pi / 36, ticks.max() * np.pi / 36)
    axis.set_ylim(*ylim)
    axis.axhline(0.0, color="0.3", lw=0.8)
    axis.set_xlabel("slope angle beta (rad)")
    axis.set_ylabel(ylabel)
    _legend(axis)
    _caption(figure, title)
    return figure
