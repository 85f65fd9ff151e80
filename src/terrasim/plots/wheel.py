"""Figures of one wheel: stress distributions around the rim and the curves against slip.

Plots show the paper's display units (kPa, kN, cm, degrees, per cent) converted from the SI results here, at the
edge, so they read beside the paper's figures.
"""

from __future__ import annotations

import numpy as np

from terrasim.analytic.wheel import STATUS_OK
from terrasim.plots.style import new_figure

DISTRIBUTION_SLIPS = {"driving": (0.0, 0.1, 0.2, 0.4), "braking": (-0.1, -0.2, -0.4)}


def _nearest(values, targets):
    values = np.asarray(values)
    picked = []
    for target in targets:
        index = int(np.argmin(np.abs(values - target)))
        if abs(values[index] - target) < 0.011 and index not in picked:
            picked.append(index)
    return picked


def stress_distribution_figure(solutions: dict, title: str):
    """sigma(theta) and tau(theta) for several driving slips, braking skids and the towed wheel."""
    figure, axes = new_figure(2, 2, size=(11, 7.5), sharex=True)
    towed = solutions.get("towed")
    for column, mode in enumerate(("driving", "braking")):
        solution = solutions.get(mode)
        curves = []
        if solution is not None:
            curves += [(solution, i, f"{mode[0]} {100 * solution.slip.flat[i]:+.0f} %")
                       for i in _nearest(solution.slip.reshape(-1), DISTRIBUTION_SLIPS[mode])]
        if towed is not None:
            curves.append((towed, 0, f"towed ({100 * towed.slip.flat[0]:+.1f} %)"))
        # the same slip keeps its colour in both rows; the towed wheel is black (dashed) in both columns
        for number, (solution, index, label) in enumerate(curves):
            stress = solution.distribution()
            angle = np.degrees(stress.angle.reshape(-1, stress.angle.shape[-1])[index])
            pressure = stress.pressure.reshape(-1, stress.angle.shape[-1])[index] / 1e3
            shear = stress.shear.reshape(-1, stress.angle.shape[-1])[index] / 1e3
            towed_curve = label.startswith("towed")
            style, colour = ("--", "k") if towed_curve else ("-", f"C{number}")
            axes[0, column].plot(angle, pressure, style, color=colour, label=label)
            axes[1, column].plot(angle, shear, style, color=colour, label=label)
        axes[0, column].set_title(f"{mode}")
        axes[0, column].set_ylabel("normal stress sigma (kPa)")
        axes[1, column].set_ylabel("shear stress tau (kPa)")
        axes[1, column].set_xlabel("central angle theta (deg), + towards travel")
        axes[1, column].axhline(0.0, color="0.6", lw=0.8)
        axes[0, column].legend(fontsize=8)
    figure.suptitle(title)
    return figure


def wheel_curves_figure(table, title: str):
    """Effective force T, torque Q and sinkage s against signed slip (driving > 0, braking < 0), towed marked."""
    figure, axes = new_figure(3, 1, size=(8, 10), sharex=True)
    towed = table[table["mode"] == "towed"]
    # one colour a mode in every panel (driving C0, braking C3); the line style tells the quantity
    for mode, marker, colour in (("driving", "o", "C0"), ("braking", "s", "C3")):
        rows = table[(table["mode"] == mode) & (table["status"] == STATUS_OK)]
        slip = 100 * rows["slip"]
        axes[0].plot(slip, rows["effective_force_N"] / 1e3, marker + "-", ms=3, color=colour, label=f"{mode}: T")
        axes[0].plot(slip, rows["driving_force_N"] / 1e3, marker + ":", ms=2, color=colour, label=f"{mode}: Q/R")
        axes[1].plot(slip, rows["torque_Nm"], marker + "-", ms=3, color=colour, label=mode)
        axes[2].plot(slip, 100 * rows["sinkage_m"], marker + "-", ms=3, color=colour, label=f"{mode}: s = s0 + s_s")
        axes[2].plot(slip, 100 * rows["sinkage_static_m"], marker + ":", ms=2, color=colour,
                     label=f"{mode}: static s0")
    for _, row in towed.iterrows():
        if row["status"] == STATUS_OK:
            axes[0].plot(100 * row["slip"], row["effective_force_N"] / 1e3, "k*", ms=10, label="towed")
            axes[1].plot(100 * row["slip"], row["torque_Nm"], "k*", ms=10, label="towed (Q = 0)")
            axes[2].plot(100 * row["slip"], 100 * row["sinkage_m"], "k*", ms=10, label="towed")
    axes[0].set_ylabel("force per wheel (kN)")
    axes[1].set_ylabel("torque Q (N m)")
    axes[2].set_ylabel("sinkage (cm)")
    axes[2].invert_yaxis()  # sinkage downwards, as the paper draws it
    axes[2].set_xlabel("slip i (%)  (braking skid < 0)")
    for axis in axes:
        axis.axhline(0.0, color="0.6", lw=0.8)
        axis.axvline(0.0, color="0.6", lw=0.8)
        axis.legend(fontsize=8)
    figure.suptitle(title)
    return figure
