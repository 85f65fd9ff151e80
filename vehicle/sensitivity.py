"""Sensitivities of the vehicle's equilibrium: d(T_D, W_f, s, ...)/d(e, H, beta, slip, wheel and soil constants).

The equilibrium is the root W_f of the moment balance M(W_f; theta) = 0 (eq 9 / 26), M built by eqs 1-8 from two
wheel solutions. With the wheels' own sensitivities (``WheelModel.sensitivities``: finite differences for the
analytic wheel, Warp's tape for the grid wheel) and the partial derivatives of eqs 1-9 in the wheels' fields (central
differences of that algebra, float64), the implicit-function theorem gives

    dW_f/dtheta = -(dM/dtheta) / (dM/dW_f),   dO/dtheta = dO/dtheta|W_f + dO/dW_f dW_f/dtheta,

where a wheel's load moves with W_f (front +1/N_w, rear -1/N_w) and, for beta, the rear load with W cos(beta).
No iteration of the root finder is differentiated.

Parameters: ``slope``, ``slip``, ``eccentricity``, ``pull_height``; a wheel or soil constant by name (``width``,
``k_c``, ...) changes both wheels (both soils); ``front.k_c`` or ``rear.width`` one of them.
"""

from __future__ import annotations

import types

import numpy as np

from terrasim.analytic.sensitivity import PARAMETERS as WHEEL_PARAMETERS
from terrasim.errors import InputError
from terrasim.vehicle.equilibrium import STATUS_OK, WHEEL_STATUS_OK, VehicleSolver, VehicleState, _Evaluation

VEHICLE_PARAMETERS = ("slope", "slip", "eccentricity", "pull_height")
OUTPUTS = ("effort", "front_load", "rear_load", "total_sinkage", "inclination", "effort_front", "effort_rear")
WHEEL_FIELDS = ("sinkage", "recovery", "effective_force", "compaction_resistance")  # what eqs 1-9 read
_CONSTANTS = tuple(name for name in WHEEL_PARAMETERS if name not in ("load", "slip"))
ALGEBRA_STEP = 1e-7  # relative; eqs 1-9 are smooth float64 arithmetic


def parameter_names() -> tuple[str, ...]:
    return VEHICLE_PARAMETERS + _CONSTANTS + tuple(f"{end}.{name}" for end in ("front", "rear") for name in _CONSTANTS)


def vehicle_sensitivities(solver: VehicleSolver, state: VehicleState, parameters, outputs=OUTPUTS) -> dict:
    """``{output: {parameter: array}}`` at each point of a solved ``state`` (NaN where it did not solve)."""
    parameters = tuple(parameters)
    accepted = parameter_names()
    for name in parameters:
        if name not in accepted:
            raise InputError("parameters", name, "one of " + ", ".join(accepted))
    vehicle, layout = solver.vehicle, solver.layout
    per_axle = vehicle.wheels_per_axle
    flat = lambda a: np.asarray(a, dtype=float).reshape(-1)  # noqa: E731
    ok = np.asarray(state.status, dtype=object).reshape(-1) == STATUS_OK
    slope, slip = flat(state.slope), flat(state.slip)
    eccentricity, pull_height = flat(state.eccentricity), flat(state.pull_height)
    front_load = np.where(ok, flat(state.front_load), 0.5 * vehicle.weight)
    front, rear = state.wheel_front, state.wheel_rear
    rise = np.zeros_like(slope)  # the state of a plane (the traverse's terrain rise is not a parameter)

    constants = [name for name in parameters if name not in VEHICLE_PARAMETERS]
    front_constants = sorted({n.split(".")[-1] for n in constants if not n.startswith("rear.")})
    rear_constants = sorted({n.split(".")[-1] for n in constants if not n.startswith("front.")})
    front_inputs = ["load"] + (["slip"] if layout.front_powered else []) + front_constants
    rear_inputs = ["load"] + (["slip"] if layout.rear_powered else []) + rear_constants
    front_sens = solver.front_model.sensitivities(front, front_inputs, WHEEL_FIELDS, towed=not layout.front_powered)
    rear_sens = solver.rear_model.sensitivities(rear, rear_inputs, WHEEL_FIELDS, towed=not layout.rear_powered)

    # partial derivatives of eqs 1-9 in every input of the algebra, the wheels' fields held as numbers
    base = {"front_load": front_load, "slope": slope, "eccentricity": eccentricity, "pull_height": pull_height,
            **{f"front.{f}": flat(getattr(front, f)) for f in WHEEL_FIELDS},
            **{f"rear.{f}": flat(getattr(rear, f)) for f in WHEEL_FIELDS}}
    quantities = ("moment",) + tuple(name for name in outputs if name != "front_load")

    def algebra(values):
        wheels = tuple(types.SimpleNamespace(**{f: values[f"{end}.{f}"] for f in WHEEL_FIELDS},
                                             status=np.full(slope.shape, WHEEL_STATUS_OK, dtype=object))
                       for end in ("front", "rear"))
        ev = _Evaluation(solver, values["front_load"], values["slope"], slip, values["eccentricity"],
                         values["pull_height"], rise, wheels=wheels)
        table = {"moment": ev.moment_residual, "effort": ev.effort, "rear_load": ev.rear_load,
                 "total_sinkage": ev.total_sinkage, "inclination": ev.inclination, "effort_front": ev.effort_front,
                 "effort_rear": ev.effort_rear}
        return {q: table[q] for q in quantities}

    partial = {}
    for key, value in base.items():
        step = np.maximum(ALGEBRA_STEP * np.abs(value), 1e-9)
        above, below = algebra({**base, key: value + step}), algebra({**base, key: value - step})
        partial[key] = {q: (above[q] - below[q]) / (2.0 * step) for q in quantities}

    def through_wheels(quantity, front_change, rear_change):
        """d(quantity) from changes of the wheels' fields (dicts field -> array)."""
        total = 0.0
        for field in WHEEL_FIELDS:
            total = total + partial[f"front.{field}"][quantity] * front_change.get(field, 0.0)
            total = total + partial[f"rear.{field}"][quantity] * rear_change.get(field, 0.0)
        return total

    def wheel_change(sens, name):
        return {field: sens[field][name] for field in WHEEL_FIELDS if name in sens[field]}

    front_per_load = wheel_change(front_sens, "load")
    rear_per_load = wheel_change(rear_sens, "load")
    scale = lambda change, factor: {k: v * factor for k, v in change.items()}  # noqa: E731

    def along_front_load(quantity):  # d/dW_f with the wheels re-solved at their new loads
        return partial["front_load"][quantity] + through_wheels(
            quantity, scale(front_per_load, 1.0 / per_axle), scale(rear_per_load, -1.0 / per_axle))

    def direct(quantity, name):  # d/dtheta at fixed W_f
        if name == "slope":
            rear_shift = -vehicle.weight * np.sin(slope) / per_axle  # the rear load W cos(beta) - W_f
            return partial["slope"][quantity] + through_wheels(quantity, {}, scale(rear_per_load, rear_shift))
        if name in ("eccentricity", "pull_height"):
            return partial[name][quantity]
        if name == "slip":
            return through_wheels(quantity, wheel_change(front_sens, "slip") if layout.front_powered else {},
                                  wheel_change(rear_sens, "slip") if layout.rear_powered else {})
        constant = name.split(".")[-1]
        front_part = {} if name.startswith("rear.") else wheel_change(front_sens, constant)
        rear_part = {} if name.startswith("front.") else wheel_change(rear_sens, constant)
        return through_wheels(quantity, front_part, rear_part)

    moment_slope = along_front_load("moment")
    result = {out: {} for out in outputs}
    for name in parameters:
        load_moves = -direct("moment", name) / moment_slope  # implicit-function theorem on eq 9
        for out in outputs:
            if out == "front_load":
                value = load_moves
            else:
                value = direct(out, name) + along_front_load(out) * load_moves
            result[out][name] = np.where(ok, value, np.nan).reshape(np.shape(state.slope))
    return result


__all__ = ["vehicle_sensitivities", "parameter_names", "VEHICLE_PARAMETERS", "OUTPUTS"]
