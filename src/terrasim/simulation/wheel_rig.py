"""A single-wheel test rig on the soil grid: the wheel driven along a flat soil bin at constant speed and slip, its
load carried by the soil (the vertical balance solved each step), its rut written behind it as it goes.

This is the single-wheel experiment every terramechanics code can run (a soil bin, a carriage, a load cell), so the
same test can be set up in Chrono's SCM and here. Each commanded slip is one world of the same launches: the slips
run side by side. Each step the wheel advances ``step_length``; the soil under it is whatever earlier steps left
(compaction memory, rebound, the rut behind it); the shear displacement of each column counts from where the rim met
it (eq 10; at constant slip this is what the column accumulated while in contact). The steady state is the mean over
the last half of the travel, once the wheel has left the first contact length behind.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pandas as pd

from terrasim.analytic import DEFAULT_OPTIONS, Soil, Wheel, WheelOptions
from terrasim.analytic.wheel import STATUS_OK
from terrasim.errors import check_range
from terrasim.kernels.grid_wheel import GridWheel, check_cell_size
from terrasim.kernels.terrain import build_terrain

REPORTED = ("sinkage", "effective_force", "torque", "compaction_resistance", "recovery", "entry_angle")
MARGIN_CELLS = 6


@dataclasses.dataclass
class RigResult:
    """Per step and world: ``table`` (time, x, slip, the wheel's quantities, status); ``steady``: one row per slip,
    the means over the last half of the travel; the wall time."""

    table: pd.DataFrame
    steady: pd.DataFrame
    seconds: float
    steps: int
    final_height: np.ndarray  # (worlds, ny, nx) [m]

    @property
    def seconds_per_step(self) -> float:
        return self.seconds / max(self.steps, 1)


def run_wheel_rig(backend, soil: Soil, wheel: Wheel, load: float, slips, cell_size: float, *,
                  distance: float = 0.3, step_length: float | None = None, options: WheelOptions = DEFAULT_OPTIONS,
                  bekker_width: str = "fixed", samples: int = 2, progress=None) -> RigResult:
    """Drive ``wheel`` under ``load`` [N] at each of ``slips`` [-] (one world each) over ``distance`` [m] of fresh
    ``soil`` on cells of ``cell_size`` [m], ``step_length`` [m] a step (one cell by default): its time series and
    steady sinkage [m], effective force [N] and torque [N m]."""
    load = check_range("load", load, low=0.0, low_open=True)
    check_cell_size("cell_size", cell_size, wheel.radius)
    distance = check_range("distance", distance, low=2.0 * cell_size, high=100.0)
    step_length = cell_size if step_length is None else check_range("step_length", step_length, low=0.1 * cell_size,
                                                                      high=wheel.radius)
    slips = np.atleast_1d(np.asarray(slips, dtype=float))
    margin = MARGIN_CELLS * cell_size
    start = margin + wheel.radius
    model, state = build_terrain(backend, length=start + distance + wheel.radius + margin,
                                 width=wheel.width + 2.0 * margin, cell_size=cell_size, soils=[soil])
    track = 0.5 * model.width
    loads = np.full(slips.shape, load)
    count = int(np.floor(distance / step_length)) + 1
    rows = []
    started = time.perf_counter()
    for step in range(count):
        x = start + step * step_length
        rig = GridWheel(model, state, wheel, (x, track), options, samples, bekker_width=bekker_width)
        solution = rig.solve(loads, slips)
        elapsed = step * step_length / options.speed if options.speed > 0 else float("nan")
        for k, slip in enumerate(slips):
            rows.append({"step": step, "time_s": elapsed, "x_m": x, "slip": float(slip),
                         **{f"{name}": float(np.asarray(getattr(solution, name))[k]) for name in REPORTED},
                         "bekker_width_m": float(np.asarray(solution.bekker_width)[k]),
                         "status": str(np.asarray(solution.status)[k])})
        if not np.all(solution.status == STATUS_OK):
            break
        # the rut where the exit point (a little behind bottom dead centre) passed in this step
        exits = x - wheel.radius * np.sin(np.asarray(solution.exit_angle, dtype=float))
        state = rig.leave_rut(solution, passed=(exits - step_length, exits), state=state)  # per world
        if progress:
            progress(step + 1, count)
    seconds = time.perf_counter() - started
    table = pd.DataFrame(rows)
    return RigResult(table=table, steady=steady_state(table, distance), seconds=seconds,
                     steps=int(table["step"].max()) + 1, final_height=backend.to_numpy(state.height))


def steady_state(table: pd.DataFrame, distance: float) -> pd.DataFrame:
    """Means (and spreads) over the last half of the travel, per slip; NaN where a slip did not get there."""
    start = table["x_m"].min()
    late = table[(table["x_m"] - start >= 0.5 * distance) & (table["status"] == STATUS_OK)]
    summary = late.groupby("slip")[list(REPORTED) + ["bekker_width_m"]].agg(["mean", "std"])
    summary.columns = [f"{name}_{stat}" for name, stat in summary.columns]
    statuses = table.groupby("slip")["status"].agg(
        lambda s: STATUS_OK if (s == STATUS_OK).all() else s[s != STATUS_OK].iloc[0])
    return summary.reindex(statuses.index).assign(status=statuses).reset_index()


__all__ = ["run_wheel_rig", "RigResult", "steady_state"]
