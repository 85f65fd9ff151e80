"""Design optimisation with gradients: the best centre of gravity (and pull height, wheel width) for a layout.

Objective: T_Dmax, the largest effective driving effort over slip in [0, 0.40] (``vehicle.studies``), for a driving
layout; for a braking layout, the braking capacity -T_B-20 (the paper's Figs 12-14). By the envelope theorem the
gradient of T_Dmax in a design variable is the gradient of T_D at the slip of the maximum, which the vehicle's
sensitivities give (``terrasim.vehicle.sensitivity``: the implicit-function theorem over the wheels' own
sensitivities). SciPy's L-BFGS-B climbs it within bounds; every equilibrium solved is counted, so the cost can be set
beside the paper's grid search over e.
"""

from __future__ import annotations

import dataclasses
import math
import time
import typing

import numpy as np
from scipy.optimize import minimize

from terrasim.errors import InputError, check_range
from terrasim.vehicle import studies
from terrasim.vehicle.equilibrium import STATUS_OK, VehicleSolver
from terrasim.vehicle.geometry import ECCENTRICITY_RANGE, STABLE_ECCENTRICITY, Layout, Vehicle
from terrasim.vehicle.sensitivity import vehicle_sensitivities

WALL = 10.0  # the objective's penalty (relative) at a design without equilibrium
EDGE_TOLERANCE = 1e-3  # an optimum on the edge of the feasible designs is pinned to this share of the bounds

VARIABLES = {  # name -> (default bounds, what it is)
    "eccentricity": ((-STABLE_ECCENTRICITY, STABLE_ECCENTRICITY), "e, the centre of gravity's offset [-]"),
    "pull_height": ((0.0, 0.6), "H, the height of the drawbar pull [m]"),
    "width": ((0.05, 0.30), "B, the width of every wheel [m]"),
}
# where bounds may lie: the scene's limits (vehicle.eccentricity, vehicle.pull_height; a wheel of positive width)
DOMAINS = {"eccentricity": ECCENTRICITY_RANGE, "pull_height": (0.0, 10.0), "width": (1e-3, 10.0)}


class CountingSolver(VehicleSolver):
    """A ``VehicleSolver`` that counts the equilibria it solves (one per batch point)."""

    counter: dict = None

    def solve(self, slope, slip, eccentricity=None, pull_height=None, **kwargs):
        state = super().solve(slope, slip, eccentricity, pull_height, **kwargs)
        self.counter["equilibria"] += int(np.size(state.effort))
        return state


@dataclasses.dataclass
class Problem:
    """What to optimise: a vehicle and its wheel models (``models(vehicle) -> (front, rear)``), one layout on one
    slope [rad]; the design variables (eccentricity e [-], pull height H [m], wheel width B [m]) with their bounds;
    the values of the others. The objective: T_Dmax [N] (driving) or -T_B-20 [N] (braking)."""

    vehicle: Vehicle
    models: object
    layout: Layout
    slope: float
    variables: tuple
    bounds: dict
    fixed: dict  # eccentricity, pull_height (when not variables)
    VARIABLES: typing.ClassVar[dict] = VARIABLES  # name -> (default bounds, what it is [unit])
    counter: dict = dataclasses.field(default_factory=lambda: {"equilibria": 0, "gradients": 0})

    def __post_init__(self):
        for name in self.variables:
            if name not in VARIABLES:
                raise InputError("--over", name, "one of " + ", ".join(VARIABLES))
            low, high = self.bounds[name]
            for end in (low, high):
                check_range(f"--bounds {name}", end, low=DOMAINS[name][0], high=DOMAINS[name][1])
            if not low < high:
                raise InputError(f"--bounds {name}", f"{low}:{high}", "LOW:HIGH with LOW < HIGH")
        if self.layout.braking and self.slope > 0 or not self.layout.braking and self.slope < 0:
            raise InputError("terrain.slope", self.slope, "uphill (> 0) for a driving layout, downhill (< 0) for a "
                             "braking one")

    def check_grid_step(self, step: float) -> float:
        """The grid search's step in e: at most the bounds' span, at least a 10 000th of it (a search over e
        alone)."""
        if self.variables != ("eccentricity",):
            raise InputError("--compare-grid", self.variables, "a search over eccentricity alone")
        low, high = self.bounds["eccentricity"]
        span = max(high - low, 1e-12)
        return check_range("--compare-grid", step, low=span / 10_000, high=span)

    @classmethod
    def from_scene(cls, scene, over=("eccentricity",), bounds: dict | None = None, model: str = "analytic") -> Problem:
        """The problem of a loaded scene (its vehicle, layout and one slope): the design variables ``over`` (of
        ``VARIABLES``: eccentricity [-], pull_height [m], width [m]), their ``bounds`` (name -> (low, high), the
        defaults of ``VARIABLES`` where not given), the others at the scene's values; the wheels under Muro's
        analytic wheel (``model="analytic"``) or the grid wheel on the scene's cell (``"grid"``, Warp on
        ``run.device``)."""
        spec = scene.spec
        if spec.terrain.slope_profile is not None:
            raise InputError("terrain.slope_profile", "a profile", "one slope (terrain.slope or slope_deg) to "
                             "optimise on")
        variables = tuple(dict.fromkeys(over))
        chosen = {name: default for name, (default, _) in VARIABLES.items()}
        for name, interval in (bounds or {}).items():
            if name not in VARIABLES:
                raise InputError("--bounds", name, "one of " + ", ".join(VARIABLES))
            chosen[name] = tuple(float(end) for end in interval)
        vehicle = scene.vehicle
        fixed = {"eccentricity": vehicle.eccentricity, "pull_height": vehicle.pull_height}
        if "width" in variables:
            fixed["width"] = vehicle.front_wheel.width
        return cls(vehicle, wheel_models(scene, model), Layout(spec.drive.layout), float(spec.terrain.slope_at(0.0)),
                   variables, chosen, fixed)

    def design(self, x) -> dict:
        values = dict(self.fixed)
        values.update({name: float(v) for name, v in zip(self.variables, x)})
        return values

    def solver(self, values) -> VehicleSolver:
        vehicle = self.vehicle
        if "width" in values:
            width = values["width"]
            vehicle = dataclasses.replace(vehicle, front_wheel=dataclasses.replace(vehicle.front_wheel, width=width),
                                          rear_wheel=dataclasses.replace(vehicle.rear_wheel, width=width))
        front, rear = self.models(vehicle)
        solver = CountingSolver(vehicle, self.layout, front, rear)
        solver.counter = self.counter
        return solver

    def objective(self, values):
        """(objective [N], slip where it is taken, status) at one design."""
        solver = self.solver(values)
        study = studies.Study(solver.vehicle, solver.front_model, solver.rear_model)
        study.solver = lambda layout: solver  # noqa: E731 - reuse the counting solver
        e, h = values["eccentricity"], values["pull_height"]
        if self.layout.braking:
            state = solver.solve(self.slope, studies.BRAKING_SKID, e, h)
            return -float(state.effort), studies.BRAKING_SKID, str(state.status[()]), solver, state
        maximum, slip, status = studies.maximum_tractive_effort(study, self.layout, self.slope, e, h)
        state = solver.solve(self.slope, float(slip), e, h)
        return float(maximum), float(slip), str(status[()]), solver, state

    def gradient(self, values, solver, state) -> np.ndarray:
        self.counter["gradients"] += 1
        sens = vehicle_sensitivities(solver, state, self.variables, ("effort",))["effort"]
        sign = -1.0 if self.layout.braking else 1.0
        return np.array([sign * float(sens[name]) for name in self.variables])


def wheel_models(scene, model: str = "analytic"):
    """``models(vehicle) -> (front, rear)`` of a scene's soils: Muro's analytic wheel, or the grid wheel."""
    if model == "analytic":
        from terrasim.vehicle.wheel_model import AnalyticWheelModel

        return lambda vehicle: (AnalyticWheelModel(scene.soils[0], vehicle.front_wheel),
                                AnalyticWheelModel(scene.rear_soil, vehicle.rear_wheel))
    if model != "grid":
        raise InputError("--model", model, "analytic or grid")
    from terrasim.errors import named_as
    from terrasim.kernels.registry import get_backend
    from terrasim.simulation.vehicle_models import grid_wheel_models

    with named_as({"device": "run.device"}):
        backend = get_backend("warp", scene.spec.run.device)
    cell, samples = scene.spec.terrain.cell_size, scene.spec.run.samples
    return lambda vehicle: grid_wheel_models(backend, vehicle, scene.soils[0], scene.rear_soil, cell, "paper",
                                             samples=samples)


def optimise(problem: Problem, start=None, tolerance: float = 1e-7, max_iterations: int = 50, progress=None) -> dict:
    """Maximise the objective over the design variables (L-BFGS-B on variables scaled to [0, 1]);
    ``progress(designs)`` after each design evaluated."""
    low = np.array([problem.bounds[name][0] for name in problem.variables])
    high = np.array([problem.bounds[name][1] for name in problem.variables])
    span = high - low
    x0 = 0.5 * (low + high) if start is None else np.asarray(start, dtype=float)
    history = []
    started = time.perf_counter()

    last = {}

    def negative(u):
        values = problem.design(low + u * span)
        value, slip, status, solver, state = problem.objective(values)
        evaluated[0] += 1
        if progress:
            progress(evaluated[0])
        if status != STATUS_OK or not np.isfinite(value):
            # A design without equilibrium (an axle lifting off): a wall the line search backs away from, worse
            # than anything seen; the search stays among designs that stand.
            if not last:
                raise _Infeasible(values, status, str(state.reason[()]))
            infeasible.append({**values, "status": status, "reason": str(state.reason[()])})
            return -last["value"] + WALL * (1.0 + abs(last["value"])), -last["gradient"]
        gradient = problem.gradient(values, solver, state) * span
        last.update(value=value, gradient=gradient)
        history.append({**values, "objective_N": value, "slip_at_objective": slip,
                        "equilibria_so_far": problem.counter["equilibria"]})
        return -value, -gradient

    infeasible = []
    evaluated = [0]

    try:
        found = minimize(negative, (x0 - low) / span, jac=True, method="L-BFGS-B", bounds=[(0.0, 1.0)] * len(low),
                         options={"ftol": tolerance, "gtol": 1e-9, "maxiter": max_iterations})
        converged, message = bool(found.success), str(found.message)
        best = problem.design(low + found.x * span)
    except _Infeasible as error:
        converged, message, best = False, f"no equilibrium at {error.values}: {error.status} ({error.reason})", \
            error.values
    best_seen = max(history, key=lambda row: row["objective_N"]) if history else {}
    if history and not converged and infeasible:
        # The line search ran into the wall: the optimum may lie on the edge of the designs that stand (the braked
        # 4WB's best e is where its rear axle would lift off). Pin the edge down by bisection between the best
        # design and the nearest one without equilibrium; converged there if the objective still rises towards it.
        best_seen, edge = _bisect_edge(problem, best_seen, infeasible, low, span, negative)
        if edge is not None:
            converged, message = True, edge
    if history and converged:
        best = {name: best_seen[name] for name in best}
    last = best_seen
    objective = last.get("objective_N", float("nan"))
    return {
        "converged": converged, "message": message, "design": best,
        # the best design's objective <= 0: no design within the bounds climbs the slope (T_Dmax) or holds on it at
        # -20 % skid (-T_B-20); the optimiser still found the least bad one
        "verdict": verdict(problem.layout.braking, objective),
        "objective_N": objective, "slip_at_objective": last.get("slip_at_objective"),
        "objective": "-T_B-20" if problem.layout.braking else "T_Dmax",
        "iterations": len(history), "equilibria": problem.counter["equilibria"],
        "gradients": problem.counter["gradients"], "seconds": time.perf_counter() - started, "history": history,
        "infeasible_designs": infeasible,
    }


def verdict(braking: bool, objective: float) -> str:
    """What the best objective means for the vehicle: 'mobile', 'cannot climb' or 'cannot hold'."""
    if not math.isfinite(objective):
        return "no equilibrium"
    if objective > 0.0:
        return "mobile"
    return "cannot hold" if braking else "cannot climb"


def grid_search(problem: Problem, step: float = 0.01) -> dict:
    """The paper study's way: the objective [N] on a grid of e [-] (the only variable) of ``step`` [-], the best grid
    point."""
    step = problem.check_grid_step(step)
    before = problem.counter["equilibria"]
    low, high = problem.bounds["eccentricity"]
    grid = np.unique(np.concatenate([np.round(np.arange(low, high + 1e-12, step), 10), [low, high]]))
    solver = problem.solver(problem.fixed)
    study = studies.Study(solver.vehicle, solver.front_model, solver.rear_model)
    study.solver = lambda layout: solver  # noqa: E731
    h = problem.fixed["pull_height"]
    if problem.layout.braking:
        values = -np.asarray(solver.solve(problem.slope, studies.BRAKING_SKID, grid, h).effort, dtype=float)
    else:
        values, _, _ = studies.maximum_tractive_effort(study, problem.layout, problem.slope, grid, h)
    best = int(np.nanargmax(values))
    return {"eccentricity": float(grid[best]), "objective_N": float(values[best]), "step": step,
            "points": int(grid.size), "equilibria": problem.counter["equilibria"] - before,
            "table": {"eccentricity": grid.tolist(), "objective_N": np.asarray(values).tolist()}}


def _bisect_edge(problem, best, infeasible, low, span, evaluate, steps: int = 14):
    """(best design, message) after bisecting towards the nearest design without equilibrium; message None if the
    objective does not rise towards it (then the wall is not where the optimum is)."""
    scaled = lambda row: (np.array([row[n] for n in problem.variables]) - low) / span  # noqa: E731
    inside = scaled(best)
    nearest = min(infeasible, key=lambda row: float(np.max(np.abs(scaled(row) - inside))))
    outside = scaled(nearest)
    _, gradient = evaluate(inside)
    if float(np.dot(-gradient, outside - inside)) <= 0.0:
        return best, None
    for _ in range(steps):
        middle = 0.5 * (inside + outside)
        values = problem.design(low + middle * span)
        value, _, status, _, _ = problem.objective(values)
        if status == STATUS_OK and np.isfinite(value):
            inside = middle
        else:
            outside, nearest = middle, {**values, "status": status, "reason": nearest["reason"]}
    values = problem.design(low + inside * span)
    value, slip, _, _, _ = problem.objective(values)
    best = {**values, "objective_N": value, "slip_at_objective": slip}
    gap = float(np.max(np.abs(outside - inside)))
    return best, (f"on the edge of the designs with an equilibrium (pinned to {gap:.1e} of the bounds' span): "
                  f"beyond it {nearest['status']} ({nearest['reason']})")


class _Infeasible(Exception):
    def __init__(self, values, status, reason):
        super().__init__(status)
        self.values, self.status, self.reason = values, status, reason


__all__ = ["Problem", "optimise", "grid_search", "VARIABLES"]
