"""The single-wheel job behind ``terrasim wheel`` (and the wheel of ``terrasim paper``): driving and braking curves
and the towed wheel, as a table, and the files that hold them (``write_wheel_outputs``).

The table has one row per operating point with the stable columns of the ``wheel.csv`` interface, SI units in the
column names. The same table comes out of the analytic wheel and (with ``model="grid"``) the grid wheel, so the two
can be compared line by line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from terrasim import io
from terrasim.analytic import DEFAULT_OPTIONS, Soil, Wheel, WheelOptions, WheelSolution, solve_towed_wheel, solve_wheel
from terrasim.errors import InputError

# The stable interface of wheel.csv; further columns follow these.
WHEEL_COLUMNS = [
    "mode",
    "slip",
    "sinkage_m",
    "entry_angle_rad",
    "exit_angle_rad",
    "torque_Nm",
    "driving_force_N",
    "compaction_resistance_N",
    "effective_force_N",
    "status",
]
EXTRA_COLUMNS = [
    "load_N",
    "sinkage_static_m",
    "sinkage_slip_m",
    "recovery_m",
    "force_angle_rad",
    "pressure_max_Pa",
    "normal_reaction_N",
    "vertical_residual_N",
]


def solution_table(solution: WheelSolution, mode: str) -> pd.DataFrame:
    """A ``WheelSolution`` as rows of the wheel.csv interface."""
    size = np.size(solution.slip)
    flat = lambda a: np.broadcast_to(a, np.shape(solution.slip)).reshape(-1)  # noqa: E731
    return pd.DataFrame(
        {
            "mode": [mode] * size,
            "slip": flat(solution.slip),
            "sinkage_m": flat(solution.sinkage),
            "entry_angle_rad": flat(solution.entry_angle),
            "exit_angle_rad": flat(solution.exit_angle),
            "torque_Nm": flat(solution.torque),
            "driving_force_N": flat(solution.driving_force),
            "compaction_resistance_N": flat(solution.compaction_resistance),
            "effective_force_N": flat(solution.effective_force),
            "status": [str(s) for s in flat(solution.status)],
            "load_N": flat(solution.load),
            "sinkage_static_m": flat(solution.sinkage_static),
            "sinkage_slip_m": flat(solution.sinkage_slip),
            "recovery_m": flat(solution.recovery),
            "force_angle_rad": flat(solution.force_angle),
            "pressure_max_Pa": flat(solution.pressure_max),
            "normal_reaction_N": flat(solution.normal_reaction),
            "vertical_residual_N": flat(solution.vertical_residual),
        }
    )


def wheel_curves(
    soil: Soil,
    wheel: Wheel,
    load: float,
    slips: np.ndarray,
    skids: np.ndarray,
    options: WheelOptions = DEFAULT_OPTIONS,
    wheel_model=None,
) -> tuple[pd.DataFrame, dict[str, WheelSolution]]:
    """Driving at ``slips``, braking at ``skids`` and the towed wheel, for one wheel of load ``load`` [N].

    ``wheel_model``, if given, is any object with ``solve(load, slip)`` and ``solve_towed(load)`` returning
    ``WheelSolution``-like results (the grid wheel); by default the analytic wheel is used.
    """
    if wheel_model is None:
        solve = lambda w, s: solve_wheel(soil, wheel, w, s, options)  # noqa: E731
        solve_towed = lambda w: solve_towed_wheel(soil, wheel, w, options)  # noqa: E731
    else:
        solve, solve_towed = wheel_model.solve, wheel_model.solve_towed
    solutions = {}
    if np.size(slips):
        solutions["driving"] = solve(load, np.asarray(slips, dtype=float))
    if np.size(skids):
        solutions["braking"] = solve(load, np.asarray(skids, dtype=float))
    solutions["towed"] = solve_towed(np.array([load], dtype=float))
    table = pd.concat([solution_table(s, mode) for mode, s in solutions.items()], ignore_index=True)
    return table[WHEEL_COLUMNS + EXTRA_COLUMNS], solutions


def write_wheel_outputs(folder: Path, table: pd.DataFrame, solutions, title: str) -> None:
    """``folder``/wheel.csv, wheel_curves.png and (where there are ``solutions``) stress_distribution.png."""
    from terrasim.plots.wheel import stress_distribution_figure, wheel_curves_figure  # matplotlib: only when drawing

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    io.write_csv(folder / "wheel.csv", table)
    io.save_figure(folder / "wheel_curves.png", wheel_curves_figure(table, title))
    if solutions:
        io.save_figure(folder / "stress_distribution.png", stress_distribution_figure(solutions, title))
