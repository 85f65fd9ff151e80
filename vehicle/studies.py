"""The paper's studies (Figs 7-18) as functions that return tidy tables, over any pair of wheel models.

Each table has one row per solved state, a ``layout`` column, SI units in the column names and a ``status`` (with a
``reason``) for states that have no answer (an axle that lifts off, a wheel that sinks beyond its radius).
Maximum efforts are taken over the slip range the paper plots, 0 to 40 % (docs/model.md §6.8): on a coarse slip
grid, refined by a bracketed minimiser wherever the maximum falls inside the range.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
from scipy.optimize import elementwise

from terrasim.vehicle.equilibrium import STATUS_OK, VehicleSolver, VehicleState
from terrasim.vehicle.geometry import BRAKING_LAYOUTS, DRIVING_LAYOUTS, STABLE_ECCENTRICITY, Layout, Vehicle
from terrasim.vehicle.wheel_model import WheelModel

PAPER_SLOPE = np.pi / 36  # beta = pi/36 rad (5 deg) of Figs 7-16
PAPER_PULL_HEIGHT = 0.35  # H = 35 cm
BRAKING_SKID = -0.20  # T_B-20: the braking effort at skid -20 %
SLIP_RANGE = (0.0, 0.40)  # the slip range of the paper's figures
# The optima the paper reports (conclusions 3, 4); the figures at "e = e_opt" are drawn at these.
PAPER_OPTIMUM = {
    Layout.FOUR_WHEEL_DRIVE: -0.10,
    Layout.REAR_WHEEL_DRIVE: 1 / 6,
    Layout.FRONT_WHEEL_DRIVE: -1 / 6,
    Layout.FOUR_WHEEL_BRAKE: -1 / 6,
    Layout.REAR_WHEEL_BRAKE: 1 / 6,
    Layout.FRONT_WHEEL_BRAKE: -1 / 6,
}


@dataclasses.dataclass
class Study:
    """A vehicle, its wheel models and a solver per layout (built once, reused by every study)."""

    vehicle: Vehicle
    front_model: WheelModel
    rear_model: WheelModel

    def solver(self, layout: Layout) -> VehicleSolver:
        return VehicleSolver(self.vehicle, Layout(layout), self.front_model, self.rear_model)

    def solve(self, layout, slope, slip, eccentricity=None, pull_height=None) -> VehicleState:
        return self.solver(layout).solve(slope, slip, eccentricity, pull_height)


def eccentricity_for(layout: Layout, eccentricity=None) -> float:
    """The eccentricity to draw a layout at: a number, a per-layout dict (by Layout or its name), or the paper's."""
    if eccentricity is None:
        return PAPER_OPTIMUM[layout]
    if isinstance(eccentricity, dict):
        return float(eccentricity.get(layout.value, eccentricity.get(layout, PAPER_OPTIMUM[layout])))
    return float(eccentricity)


def state_table(state: VehicleState, effort_name: str) -> pd.DataFrame:
    """A ``VehicleState`` as tidy rows (SI in the column names)."""
    flat = lambda a: np.asarray(a).reshape(-1)  # noqa: E731
    columns = {
        "layout": [state.layout.value] * np.size(state.slope),
        "slope_rad": flat(state.slope),
        "slip": flat(state.slip),
        "eccentricity": flat(state.eccentricity),
        "pull_height_m": flat(state.pull_height),
        effort_name: flat(state.effort),
        "effort_front_N": flat(state.effort_front),
        "effort_rear_N": flat(state.effort_rear),
        "torque_front_Nm": flat(state.torque_front),
        "torque_rear_Nm": flat(state.torque_rear),
        "driving_force_front_N": flat(state.driving_force_front),
        "driving_force_rear_N": flat(state.driving_force_rear),
        "resistance_front_N": flat(state.resistance_front),
        "resistance_rear_N": flat(state.resistance_rear),
        "sinkage_front_m": flat(state.sinkage_front),
        "sinkage_rear_m": flat(state.sinkage_rear),
        "recovery_front_m": flat(state.recovery_front),
        "recovery_rear_m": flat(state.recovery_rear),
        "total_sinkage_m": flat(state.total_sinkage),
        "front_load_N": flat(state.front_load),
        "rear_load_N": flat(state.rear_load),
        "inclination_rad": flat(state.inclination),
        "slip_front": flat(state.slip_front),
        "slip_rear": flat(state.slip_rear),
        "moment_residual": flat(state.moment_residual),
        "status": [str(s) for s in flat(state.status)],
        "reason": [str(s) for s in flat(state.reason)],
        "verdict": [str(s) for s in flat(state.verdict)],
    }
    return pd.DataFrame(columns)


def effort_curves(study: Study, layouts, slope, slips, eccentricity=None, pull_height=PAPER_PULL_HEIGHT) -> pd.DataFrame:
    """Figs 8-11 (driving) and 13-16 (braking): every state quantity against slip, at each layout's eccentricity.

    Args:
        eccentricity: a number, a per-layout dict, or ``None`` for the paper's optimum of each layout.
    """
    tables = []
    for layout in map(Layout, layouts):
        e = eccentricity_for(layout, eccentricity)
        state = study.solve(layout, slope, np.asarray(slips, dtype=float), e, pull_height)
        name = "effective_braking_effort_N" if layout.braking else "effective_tractive_effort_N"
        tables.append(state_table(state, name))
    return pd.concat(tables, ignore_index=True)


def climb_verdict(maximum) -> np.ndarray:
    """``climbs`` where T_Dmax >= 0 (the vehicle climbs and can still pull), ``cannot-climb`` where even its best slip
    leaves T_Dmax < 0 (beyond beta_max), empty where no state solved."""
    maximum = np.asarray(maximum, dtype=float)
    return np.where(np.isnan(maximum), "", np.where(maximum >= 0.0, "climbs", "cannot-climb"))


def maximum_tractive_effort(study: Study, layout, slope, eccentricity, pull_height=PAPER_PULL_HEIGHT,
                            slip_grid=(0.1, 0.2, 0.3, 0.4)):
    """T_Dmax = max over slip in [0, 0.40] of T_D, and the slip where it occurs, for each broadcast point.

    Returns (T_Dmax [N], slip at the maximum, status): the maximum on ``slip_grid``, refined by a bracketed
    minimiser (SciPy's elementwise ``find_minimum``) where it falls between two grid slips. A point whose every
    slip state failed gets that status; otherwise the maximum over the states that solved.
    """
    slope, eccentricity, pull_height = (np.asarray(a, dtype=float) for a in np.broadcast_arrays(slope, eccentricity, pull_height))
    grid = np.asarray(slip_grid, dtype=float)
    solver = study.solver(layout)
    state = solver.solve(slope[..., None], grid, eccentricity[..., None], pull_height[..., None])
    effort = np.where(state.ok, state.effort, -np.inf)
    best = np.argmax(effort, axis=-1)
    maximum = np.take_along_axis(effort, best[..., None], -1)[..., 0]
    at_slip = grid[best]
    status = np.where(np.isfinite(maximum), STATUS_OK, state.status[..., 0])
    interior = (best > 0) & (best < grid.size - 1) & np.isfinite(maximum)
    if np.any(interior):
        def negative_effort(slip, beta, e, h):
            solved = solver.solve(beta, slip, e, h)
            return np.where(solved.ok, -solved.effort, np.inf)

        index = interior
        bracket = (grid[best[index] - 1], grid[best[index]], grid[best[index] + 1])
        found = elementwise.find_minimum(negative_effort, bracket, args=(slope[index], eccentricity[index], pull_height[index]),
                                         tolerances={"xatol": 1e-4})
        better = found.success & (-found.f_x > maximum[index])
        maximum[index] = np.where(better, -found.f_x, maximum[index])
        at_slip[index] = np.where(better, found.x, at_slip[index])
    maximum = np.where(np.isfinite(maximum), maximum, np.nan)
    return maximum, at_slip, status


def tdmax_vs_eccentricity(study: Study, eccentricities, slope=PAPER_SLOPE, pull_height=PAPER_PULL_HEIGHT,
                          layouts=DRIVING_LAYOUTS) -> pd.DataFrame:
    """Fig 7: T_Dmax against e for each driving layout."""
    rows = []
    e = np.asarray(eccentricities, dtype=float)
    for layout in map(Layout, layouts):
        maximum, slip, status = maximum_tractive_effort(study, layout, slope, e, pull_height)
        rows.append(pd.DataFrame({"layout": layout.value, "eccentricity": e, "slope_rad": slope,
                                  "pull_height_m": pull_height, "max_tractive_effort_N": maximum,
                                  "slip_at_max": slip, "status": status, "verdict": climb_verdict(maximum)}))
    return pd.concat(rows, ignore_index=True)


def braking_effort_vs_eccentricity(study: Study, eccentricities, slope=-PAPER_SLOPE, skid=BRAKING_SKID,
                                   pull_height=PAPER_PULL_HEIGHT, layouts=BRAKING_LAYOUTS) -> pd.DataFrame:
    """Fig 12: T_B-20 (T_B at skid -20 %) against e for each braking layout."""
    rows = []
    e = np.asarray(eccentricities, dtype=float)
    for layout in map(Layout, layouts):
        state = study.solve(layout, slope, skid, e, pull_height)
        table = state_table(state, "effective_braking_effort_N")
        rows.append(table)
    return pd.concat(rows, ignore_index=True)


def optimum_eccentricity(table: pd.DataFrame, effort_column: str, *, minimise: bool = False,
                         limit: float = STABLE_ECCENTRICITY) -> dict[str, float]:
    """e_opt of each layout: the e within the stability range [-1/6, 1/6] with the largest effort (or the most
    negative, for braking). Returns NaN for a layout with no solved state in the range."""
    optimum = {}
    for layout, rows in table.groupby("layout", sort=False):
        rows = rows[(rows["eccentricity"].abs() <= limit + 1e-9) & rows[effort_column].notna()]
        if rows.empty:
            optimum[layout] = float("nan")
            continue
        index = rows[effort_column].idxmin() if minimise else rows[effort_column].idxmax()
        optimum[layout] = float(rows.loc[index, "eccentricity"])
    return optimum


def tdmax_vs_slope(study: Study, slopes, eccentricity: dict | None = None, pull_height=PAPER_PULL_HEIGHT,
                   layouts=DRIVING_LAYOUTS) -> pd.DataFrame:
    """Fig 17: T_Dmax against the slope angle at each layout's e_opt."""
    rows = []
    beta = np.asarray(slopes, dtype=float)
    for layout in map(Layout, layouts):
        e = eccentricity_for(layout, eccentricity)
        maximum, slip, status = maximum_tractive_effort(study, layout, beta, e, pull_height)
        rows.append(pd.DataFrame({"layout": layout.value, "slope_rad": beta, "eccentricity": e,
                                  "pull_height_m": pull_height, "max_tractive_effort_N": maximum,
                                  "slip_at_max": slip, "status": status, "verdict": climb_verdict(maximum)}))
    return pd.concat(rows, ignore_index=True)


def maximum_slope(study: Study, layout, eccentricity, pull_height=PAPER_PULL_HEIGHT, bracket=(0.0, np.pi / 6)):
    """beta_max: the slope at which T_Dmax falls to zero (Fig 17), by a bracketing root find on beta.

    Returns NaN if T_Dmax is already negative on level ground, or still positive at the top of the bracket.
    """
    def tdmax(beta):
        return maximum_tractive_effort(study, layout, beta, eccentricity, pull_height)[0]

    low, high = bracket
    at_low, at_high = tdmax(np.array([low]))[0], tdmax(np.array([high]))[0]
    if not (np.isfinite(at_low) and np.isfinite(at_high) and at_low > 0.0 > at_high):
        return float("nan")
    root = elementwise.find_root(tdmax, (np.array([low]), np.array([high])), tolerances={"xatol": 1e-6})
    return float(root.x[0]) if root.success[0] else float("nan")


def braking_effort_vs_slope(study: Study, slopes, eccentricity: dict | None = None, skid=BRAKING_SKID,
                            pull_height=PAPER_PULL_HEIGHT, layouts=BRAKING_LAYOUTS) -> pd.DataFrame:
    """Fig 18: T_B-20 against the slope angle (beta < 0, downhill) at each layout's e_opt."""
    rows = []
    beta = np.asarray(slopes, dtype=float)
    for layout in map(Layout, layouts):
        e = eccentricity_for(layout, eccentricity)
        state = study.solve(layout, beta, skid, e, pull_height)
        rows.append(state_table(state, "effective_braking_effort_N"))
    return pd.concat(rows, ignore_index=True)


def pull_height_effect(study: Study, pull_heights, eccentricity: dict | None = None, slope=PAPER_SLOPE,
                       layouts=DRIVING_LAYOUTS) -> pd.DataFrame:
    """T_Dmax against the application height H (0 to 60 cm) at e_opt: the paper calls the effect insensitive."""
    rows = []
    height = np.asarray(pull_heights, dtype=float)
    for layout in map(Layout, layouts):
        e = eccentricity_for(layout, eccentricity)
        maximum, slip, status = maximum_tractive_effort(study, layout, slope, e, height)
        rows.append(pd.DataFrame({"layout": layout.value, "pull_height_m": height, "eccentricity": e,
                                  "slope_rad": slope, "max_tractive_effort_N": maximum, "slip_at_max": slip,
                                  "status": status, "verdict": climb_verdict(maximum)}))
    return pd.concat(rows, ignore_index=True)
