"""Figs 7-18 of Muro (1997), drawn like the paper's: the same axes and quantities, the layouts on one plot, the
paper's ranges widened (to round numbers) wherever a computed value passes them. Where a layout has no equilibrium
(an axle lifts off) a strip under the plot says where and why: a mark among the curves would read as a value.

Display units are the paper's (kN, cm, %, multiples of pi); the tables are SI.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from matplotlib.colors import to_rgba

from terrasim.plots.placement import LabelPlacer, limits_holding
from terrasim.plots.style import new_figure
from terrasim.vehicle.equilibrium import STATUS_OK
from terrasim.vehicle.geometry import STABLE_ECCENTRICITY

LINE = {"4WD": "-", "RWD": "--", "FWD": ":", "4WB": "-", "RWB": "--", "FWB": ":"}
COLOUR = {"4WD": "C0", "RWD": "C3", "FWD": "C2", "4WB": "C0", "RWB": "C3", "FWB": "C2"}
OURS_LINE = "-."  # a layout drawn at our e_opt where the paper's has no equilibrium
# words for a status where the table keeps no reason (the T_Dmax studies keep the status only)
STATUS_WORDS = {"lift-off": "an axle lifts off", "immobilised": "immobilised (no slip solves it)",
                "unstable": "e outside the stability range", "no-equilibrium": "no equilibrium found"}
# label spots (x, y in the anchor's coordinates, dx, dy in points, ha, va), in order of preference
EDGE_SPOTS = [(0.0, 3, 3, "left", "bottom"), (1.0, 3, -3, "left", "top"), (0.0, -3, 3, "right", "bottom"),
              (1.0, -3, -3, "right", "top"), (1.0, 0, 3, "center", "bottom")]  # the last above the frame: no data
POINT_SPOTS = [(4, 6, "left", "bottom"), (-4, 6, "right", "bottom"), (4, -6, "left", "top"), (-4, -6, "right", "top"),
               (0, 14, "center", "bottom"), (0, -14, "center", "top")]


@dataclasses.dataclass
class Series:
    """One curve in display units: NaN where it has no equilibrium, ``reasons`` saying why there ('' where solved)."""

    layout: str
    note: str  # what tells it from the layout's other curves ("e = -1/6"), '' if nothing
    x: np.ndarray
    y: np.ndarray
    reasons: np.ndarray
    line: str
    colour: str

    @property
    def label(self) -> str:
        return f"{self.layout} ({self.note})" if self.note else self.layout

    @property
    def failed(self) -> np.ndarray:
        return self.reasons != ""


def eccentricity_text(e: float) -> str:
    """e as the reader knows it: the stability bounds as -1/6 and +1/6, other values to three figures."""
    if np.isclose(abs(e), STABLE_ECCENTRICITY):
        return ("-" if e < 0 else "+") + "1/6"
    return f"{e:+.3g}"


def _series(table, layout, x_column, column, *, x_scale=1.0, scale=1e-3, note=None, line=None) -> Series:
    """``note``: None for 'e = ' and the rows' eccentricity (one per curve), '' for none."""
    rows = table[table["layout"] == layout].sort_values(x_column)
    ok = (rows["status"] == STATUS_OK).to_numpy()
    given = rows["reason"].fillna("").astype(str).to_numpy() if "reason" in rows else np.full(len(rows), "")
    fallback = np.array([STATUS_WORDS.get(status, status) for status in rows["status"].astype(str)], dtype=object)
    reasons = np.where(ok, "", np.where(given != "", given, fallback)).astype(str)
    if note is None:
        note = f"e = {eccentricity_text(float(rows['eccentricity'].iloc[0]))}" if len(rows) else ""
    return Series(layout, note, rows[x_column].to_numpy(float) * x_scale,
                  np.where(ok, rows[column].to_numpy(float) * scale, np.nan), reasons, line or LINE[layout],
                  COLOUR[layout])


def _draw(series, *, title, xlabel, ylabel, x_name, xlim, ylim, downward=False):
    """The curves, the limits holding them, the legend under the figure (never on a curve) and, when a series has
    no equilibrium somewhere, a strip under the plot saying where and why. Returns (figure, plot axes)."""
    rows = _strip_rows(series)
    if rows:
        figure, (axis, strip) = new_figure(2, 1, size=(7, 5.3 + 0.22 * len(rows)), sharex=True,
                                           height_ratios=[4.6, 0.45 + 0.3 * len(rows)])
    else:
        (figure, axis), strip = new_figure(size=(7, 5)), None
    for one in series:
        if np.isfinite(one.y).any():  # a curve with no value is said in the strip, not listed in the legend
            axis.plot(one.x, one.y, one.line, color=one.colour, label=one.label)
    axis.set_xlim(*limits_holding(np.concatenate([one.x for one in series]), xlim))
    low, high = limits_holding(np.concatenate([one.y for one in series]), ylim)
    axis.set_ylim(*((high, low) if downward else (low, high)))  # the paper draws sinkage growing downwards
    axis.axhline(0.0, color="0.3", lw=0.8)
    axis.set_ylabel(ylabel)
    (strip if strip is not None else axis).set_xlabel(xlabel)
    if strip is not None:
        _no_equilibrium_strip(strip, rows, x_name, axis.get_xlim())
    figure.suptitle(title, fontsize=10)
    handles, labels = axis.get_legend_handles_labels()
    if labels:
        figure.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 3), fontsize=8,
                      frameon=False)
    return figure, axis


def _strip_rows(series):
    """(label, series) a row of the strip: series failing at the same points for the same reasons share one
    ("4WB, FWB (e = -1/6)")."""
    rows = []
    for one in series:
        if not one.failed.any():
            continue
        for row in rows:
            twin = row[1][0]
            if (twin.note == one.note and np.array_equal(twin.x, one.x)
                    and np.array_equal(twin.reasons, one.reasons)):
                row[1].append(one)
                break
        else:
            rows.append(("", [one]))
    return [(", ".join(s.layout for s in group) + (f" ({group[0].note})" if group[0].note else ""), group[0])
            for _, group in rows]


def _runs(reasons):
    """(first, last, reason) of each run of equal, non-empty reasons."""
    runs, start = [], None
    for index, reason in enumerate(list(reasons) + [""]):
        if start is not None and reason != reasons[start]:
            runs.append((start, index - 1, reasons[start]))
            start = None
        if start is None and reason != "":
            start = index
    return runs


def _no_equilibrium_strip(strip, rows, x_name, xlim):
    """One row a series: a hatched bar over each stretch where it has no equilibrium, the series and the reason
    written in the bar (or beside it, where it is narrow)."""
    strip.grid(False)
    strip.grid(True, axis="x", color="0.9", lw=0.6)
    strip.set_ylim(len(rows) - 0.5, -0.5)
    strip.set_yticks([])
    strip.set_title("no equilibrium, so no value above:", fontsize=8, loc="left")
    low, high = xlim
    for row, (label, one) in enumerate(rows):
        x, reasons = one.x, one.reasons
        edges = np.concatenate([[low], 0.5 * (x[1:] + x[:-1]), [high]])  # each point's share of the axis
        for first, last, reason in _runs(reasons):
            left, right = edges[first], edges[last + 1]
            strip.broken_barh([(left, right - left)], (row - 0.34, 0.68), facecolors=to_rgba("0.5", 0.12),
                              edgecolor="0.45", hatch="///", lw=0.8)
            words = f"{label}: {reason}" + (f" at every {x_name}" if first == 0 and last == len(x) - 1 else "")
            box = {"facecolor": "white", "edgecolor": "none", "pad": 1.0, "alpha": 0.9}
            if right - left > 0.55 * (high - low):
                strip.text(0.5 * (left + right), row, words, ha="center", va="center", fontsize=8, bbox=box)
            elif left - low > high - right:
                strip.text(left, row, words + " ", ha="right", va="center", fontsize=8)
            else:
                strip.text(right, row, " " + words, ha="left", va="center", fontsize=8)


def effort_vs_eccentricity(table, column, title, ylabel, ylim):
    """Fig 7 (T_Dmax) or Fig 12 (T_B-20) against e in [-0.3, 0.3], stability marks at +-1/6."""
    series = [_series(table, layout, "eccentricity", column, note="") for layout in dict.fromkeys(table["layout"])]
    figure, axis = _draw(series, title=title, xlabel="eccentricity e", ylabel=ylabel, x_name="e", xlim=(-0.3, 0.3),
                         ylim=ylim)
    for e in (-STABLE_ECCENTRICITY, STABLE_ECCENTRICITY):
        axis.axvline(e, color="0.5", lw=0.8, ls="-.")
    figure.canvas.draw()  # the layout final: the labels are placed in pixels
    placer = LabelPlacer(axis)
    for e in (-STABLE_ECCENTRICITY, STABLE_ECCENTRICITY):
        placer.place(f"e = {eccentricity_text(e)}", [(e, y, dx, dy, ha, va) for y, dx, dy, ha, va in EDGE_SPOTS],
                     xycoords=axis.get_xaxis_transform(), fontsize=8, color="0.3")
    return figure


def quantity_vs_slip(table, column, title, ylabel, *, scale, braking, ylim=None, downward=False):
    """Figs 8-11 (against slip 0..40 %) and 13-16 (against skid -40..0 %)."""
    series = [_series(table, layout, "slip", column, x_scale=100.0, scale=scale)
              for layout in dict.fromkeys(table["layout"])]
    figure, _ = _draw(series, title=title, xlabel="skid i (%)" if braking else "slip ratio i (%)", ylabel=ylabel,
                      x_name="skid" if braking else "slip", xlim=(-40, 0) if braking else (0, 40),
                      ylim=ylim or (0.0, 0.0), downward=downward)
    return figure


def effort_vs_slope(table, column, title, ylabel, *, braking, ylim, beta_max=None, ours=None):
    """Fig 17 (T_Dmax against beta in [0, pi/12]) and Fig 18 (T_B-20 against beta in [-pi/12, 0]). ``beta_max``:
    layout -> the slope where T_Dmax = 0, dotted and labelled; ``ours``: the same study at our e_opt, drawn
    dash-dot for each layout that has no equilibrium somewhere at the paper's."""
    series = [_series(table, layout, "slope_rad", column) for layout in dict.fromkeys(table["layout"])]
    for one in list(series) if ours is not None else []:
        if one.failed.any():
            series.append(_series(ours, one.layout, "slope_rad", column, line=OURS_LINE))
            series[-1].note += ", our e_opt"
    ticks = np.array([-3, -2, -1, 0]) if braking else np.array([0, 1, 2, 3])
    figure, axis = _draw(series, title=title, xlabel="slope angle beta (rad)", ylabel=ylabel, x_name="slope",
                         xlim=(ticks.min() * np.pi / 36, ticks.max() * np.pi / 36), ylim=ylim)
    names = {-3: "-pi/12", -2: "-pi/18", -1: "-pi/36", 0: "0", 1: "pi/36", 2: "pi/18", 3: "pi/12"}
    axis.set_xticks(ticks * np.pi / 36, [names[int(t)] for t in ticks])
    marked = {layout: value for layout, value in (beta_max or {}).items() if np.isfinite(value)}
    for layout, value in marked.items():
        axis.plot(value, 0.0, "o", color=COLOUR[layout], ms=5)
    figure.canvas.draw()
    placer = LabelPlacer(axis)
    for layout, value in marked.items():
        placer.place(f"{value / np.pi:.3f}pi", [(value, 0.0, dx, dy, ha, va) for dx, dy, ha, va in POINT_SPOTS],
                     fontsize=8, color=COLOUR[layout])
    return figure
