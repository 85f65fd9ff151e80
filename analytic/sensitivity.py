"""Sensitivities of the analytic wheel: d(output)/d(input) by central finite differences (the reference).

The analytic wheel is float64 and smooth in its inputs, so central differences with a relative step of 1e-6 are
accurate to ~1e-8 relative; the grid wheel's gradients (Warp's tape and the implicit-function theorem,
``terrasim.kernels.gradients``) are checked against them. Inputs are the operating point (``load``, ``slip``), the
wheel (``radius``, ``width``) and every soil constant (``Soil`` field names); outputs are ``WheelSolution`` fields.

Sensitivities are dicts ``{output: {input: array}}`` over the batch, SI (per unit of the input).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from terrasim.analytic.soil import Soil, Wheel
from terrasim.analytic.wheel import DEFAULT_OPTIONS, WheelOptions, solve_wheel
from terrasim.errors import InputError

SOIL_PARAMETERS = tuple(field.name for field in dataclasses.fields(Soil) if field.name not in ("name", "law"))
WHEEL_PARAMETERS = ("radius", "width")
OPERATING_PARAMETERS = ("load", "slip")
PARAMETERS = OPERATING_PARAMETERS + WHEEL_PARAMETERS + SOIL_PARAMETERS
OUTPUTS = ("sinkage", "sinkage_static", "recovery", "entry_angle", "exit_angle", "force_angle", "pressure_max",
           "torque", "driving_force", "compaction_resistance", "effective_force", "normal_reaction")
RELATIVE_STEP = 1e-6
# absolute floors of the step, for inputs that may be zero (SI: N, -, m, m, Pa, ...)
STEP_FLOOR = {"load": 1e-3, "slip": 1e-7, "cohesion": 1e-3, "slip_sinkage_coefficient": 1e-12}


def check_parameters(parameters, accepted=PARAMETERS, field="parameters") -> tuple[str, ...]:
    parameters = tuple(parameters)
    unknown = [name for name in parameters if name not in accepted]
    if unknown:
        raise InputError(field, unknown[0], "one of " + ", ".join(accepted))
    return parameters


def step_for(name: str, value) -> np.ndarray:
    return np.maximum(RELATIVE_STEP * np.abs(value), STEP_FLOOR.get(name, 1e-12))


def with_input(name: str, value, soil: Soil, wheel: Wheel, load, slip):
    """(soil, wheel, load, slip) with one input replaced (a scalar for soil and wheel inputs)."""
    if name == "load":
        return soil, wheel, value, slip
    if name == "slip":
        return soil, wheel, load, value
    if name in WHEEL_PARAMETERS:
        return soil, dataclasses.replace(wheel, **{name: float(value)}), load, slip
    return soil.replace(**{name: float(value)}), wheel, load, slip


def finite_difference(evaluate, name: str, value, soil, wheel, load, slip, outputs) -> dict[str, np.ndarray]:
    """Central differences of ``evaluate(soil, wheel, load, slip) -> solution`` in one input (one-sided where the
    backward step would leave the input's domain, e.g. a cohesion of 0)."""
    step = step_for(name, value)
    per_point = name in OPERATING_PARAMETERS
    if not per_point:  # soil and wheel constants are scalars: one step for the whole batch
        step = float(np.max(step))
    try:
        below = evaluate(*with_input(name, value - step, soil, wheel, load, slip))
        lower, span = value - step, 2.0 * step
    except InputError:
        below = evaluate(soil, wheel, load, slip)
        lower, span = value, step
    above = evaluate(*with_input(name, lower + span, soil, wheel, load, slip))
    return {out: (np.asarray(getattr(above, out)) - np.asarray(getattr(below, out))) / span for out in outputs}


def wheel_sensitivities(soil: Soil, wheel: Wheel, load, slip, parameters=PARAMETERS, outputs=OUTPUTS,
                        options: WheelOptions = DEFAULT_OPTIONS, towed: bool = False) -> dict:
    """d(output)/d(input) of the analytic wheel at each (load, slip) of the batch.

    With ``towed`` the slip is the towed skid (Q = 0) of each load: it moves with every input, and the
    sensitivities include that (``towed_sensitivities``); ``slip`` is then an output, not an input.
    """
    parameters = check_parameters(parameters)
    load, slip = np.broadcast_arrays(np.asarray(load, dtype=float), np.asarray(slip, dtype=float))
    evaluate = lambda s, w, q, i: solve_wheel(s, w, q, i, options)  # noqa: E731
    asked = tuple(outputs)
    needed = tuple(dict.fromkeys(asked + (("torque",) if towed else ())))
    inputs = tuple(dict.fromkeys(parameters + (("slip",) if towed else ())))
    values = {"load": load, "slip": slip, "radius": wheel.radius, "width": wheel.width,
              **{name: getattr(soil, name) for name in SOIL_PARAMETERS}}
    driven = {out: {} for out in needed}
    for name in inputs:
        for out, derivative in finite_difference(evaluate, name, values[name], soil, wheel, load, slip, needed).items():
            driven[out][name] = derivative
    if not towed:
        return {out: driven[out] for out in asked}
    return towed_sensitivities(driven, parameters, asked)


def towed_sensitivities(driven: dict, parameters, outputs) -> dict:
    """Sensitivities of a towed wheel from those of the driven one at its towed skid.

    The towed skid i_t solves Q(i_t; p) = 0, so di_t/dp = -(dQ/dp) / (dQ/di) (the implicit-function theorem) and
    every output moves by d(out)/di di_t/dp on top of its direct change. ``slip`` joins the outputs; ``load`` and the
    constants stay inputs (the towed wheel has no commanded slip).
    """
    torque = driven["torque"]
    slope = torque["slip"]
    skid = {name: -torque[name] / slope for name in parameters if name != "slip"}
    result = {out: {name: driven[out][name] + driven[out]["slip"] * skid[name] for name in skid}
              for out in outputs}
    result["slip"] = skid
    return result


__all__ = ["wheel_sensitivities", "towed_sensitivities", "PARAMETERS", "OUTPUTS", "SOIL_PARAMETERS"]
