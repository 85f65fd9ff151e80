"""Gradients of the grid wheel: Warp's tape through the contact kernel, the implicit-function theorem through the
wheel's vertical balance.

A solved grid wheel sits at the axle height h where its vertical balance F(s(h, p), h, p) = 0, with s the reduced
resultants of the contact kernel and p the inputs (load, slip, R, B, the soil constants). Its outputs are
O = H(s, h, p), ``grid_wheel.wheel_quantities``. Then

    ds/dp, ds/dh    from the tape (``WarpBackend.contact_jacobian``: one reverse pass per resultant),
    dH/ds, dH/dp    by central differences of ``wheel_quantities`` (host, float64, a few arithmetic lines),
    dh/dp = -(dF/dp) / (dF/dh)      (total derivatives at fixed h, then the balance's slope in h),
    dO/dp = dO/dp|h + dO/dh dh/dp.

No iteration of the root finder is differentiated. A towed wheel adds the skid's own balance Q = 0
(``terrasim.analytic.sensitivity.towed_sensitivities``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from terrasim.analytic import laws as analytic_laws
from terrasim.analytic.sensitivity import (
    OPERATING_PARAMETERS,
    PARAMETERS,
    SOIL_PARAMETERS,
    check_parameters,
    step_for,
    towed_sensitivities,
)
from terrasim.errors import InputError
from terrasim.kernels import layout as L
from terrasim.kernels.grid_wheel import QUANTITIES, GridWheelSolution, wheel_quantities

OUTPUTS = tuple(name for name in QUANTITIES if name != "vertical_residual")
# resultants the tape differentiates: the sums, then the largest pressure (the other maxima are surfaces and
# slippages the host does not use, or uses in closed form)
DIFFERENTIATED = L.SUM_FIELDS + ("pressure_max",)
_KERNEL_COLUMN = {"radius": L.WHEEL_RADIUS, "width": L.WHEEL_WIDTH}


def grid_wheel_sensitivities(solution: GridWheelSolution, parameters=PARAMETERS, outputs=OUTPUTS,
                             towed: bool = False) -> dict:
    """``{output: {input: d(output)/d(input)}}`` per world of a solved grid wheel (SI).

    ``solution`` is what ``GridWheel.solve`` (or ``solve_towed`` with ``towed=True``) returned; points that did not
    solve give NaN. Needs the Warp backend (the tape); a wheel in another wheel's rut is not differentiated (its
    terrain depends on the wheel ahead).
    """
    grid = solution.grid_wheel
    parameters = check_parameters(parameters)
    backend = grid.backend
    if not hasattr(backend, "contact_jacobian"):
        raise InputError("backend", backend.name, "warp (gradients use Warp's tape)")
    if grid.bekker_width != "fixed":
        raise InputError("bekker_b", grid.bekker_width, "fixed: with SCM's patch b the modulus depends on the solution")
    if getattr(grid, "use_upstream", False):
        raise InputError("soil_mode", "memory", "paper: gradients of a wheel in the rut of another are not taken")
    inputs = tuple(dict.fromkeys(parameters + (("slip",) if towed else ())))
    asked = tuple(outputs)
    needed = tuple(dict.fromkeys(asked + ("vertical_residual",) + (("torque",) if towed else ())))

    slip = np.asarray(solution.slip, dtype=float).reshape(-1)
    load = np.asarray(solution.load, dtype=float).reshape(-1)
    axle = np.asarray(solution.axle_height, dtype=float).reshape(-1)
    good = np.isfinite(axle)
    axle = np.where(good, axle, grid.wheel.radius)
    kappa = analytic_laws.travel_ratio(slip)
    state = grid.state
    sums = grid.resultants(axle, kappa, state)
    kernel = _kernel_derivatives(grid, axle, kappa, sums, state)  # {input or "axle": (worlds, DIFFERENTIATED)}
    host = _host_derivatives(grid, sums, axle, slip, load, inputs, needed)  # {output: {input, fields..., "axle"}}

    def total_at_fixed_axle(out, name):
        value = host[out].get(name, 0.0) + sum(host[out][field] * kernel[name][:, k]
                                               for k, field in enumerate(DIFFERENTIATED) if name in kernel)
        return np.asarray(value, dtype=float)

    along_axle = {out: host[out]["axle"] + sum(host[out][field] * kernel["axle"][:, k]
                                                for k, field in enumerate(DIFFERENTIATED)) for out in needed}
    balance_slope = along_axle["vertical_residual"]
    driven = {out: {} for out in needed}
    for name in inputs:
        axle_moves = -total_at_fixed_axle("vertical_residual", name) / balance_slope  # implicit-function theorem
        for out in needed:
            driven[out][name] = np.where(good, total_at_fixed_axle(out, name) + along_axle[out] * axle_moves, np.nan)
    if towed:
        return towed_sensitivities(driven, parameters, asked)
    return {out: driven[out] for out in asked}


def _kernel_derivatives(grid, axle, kappa, sums, state) -> dict:
    """d(resultant)/d(input) from the tape, for the inputs that reach the kernel (and the axle height)."""
    wheels = grid._wheels(grid._wheel_table(axle, kappa, axle.size))
    wheel_grads, soil_grads = grid.backend.contact_jacobian(grid.model, state, wheels,
                                                            sums[:, L.CONTRIBUTION_FIELDS.index("pressure_max")])
    soil_row = grid.model.soil_index_at(*grid.position)
    derivatives = {"axle": wheel_grads[:, :, L.WHEEL_AXLE_HEIGHT],
                   "slip": wheel_grads[:, :, L.WHEEL_KAPPA] * _travel_ratio_slope(kappa)[:, None]}
    for name, column in _KERNEL_COLUMN.items():
        derivatives[name] = wheel_grads[:, :, column]
    # with a fixed Bekker b the width is also the b of k_c / b + k_phi (its own column of the wheel table)
    derivatives["width"] = derivatives["width"] + wheel_grads[:, :, L.WHEEL_BEKKER_WIDTH]
    for name in SOIL_PARAMETERS:
        derivatives[name] = soil_grads[:, :, soil_row, L.SOIL_FIELDS.index(name)]
    derivatives["load"] = np.zeros_like(derivatives["axle"])
    return derivatives


def _travel_ratio_slope(kappa):
    """d kappa / d slip at each point: -1 when driving (kappa = 1 - i), -kappa^2 when braking (kappa = 1/(1+i))."""
    return np.where(kappa <= 1.0, -1.0, -kappa * kappa)


def _host_derivatives(grid, sums, axle, slip, load, inputs, outputs) -> dict:
    """Central differences of ``wheel_quantities`` in each resultant, the axle height and each input."""
    soil, wheel, options = grid.soil, grid.wheel, grid.options
    base = dict(sums=sums, axle=axle, slip=slip, load=load, soil=soil, wheel=wheel)

    def evaluate(changes):
        args = {**base, **changes}
        return wheel_quantities(args["sums"], args["axle"], args["slip"], args["load"], args["soil"], args["wheel"],
                                options)

    derivatives = {out: {} for out in outputs}

    def record(key, above, below, span):
        for out in outputs:
            derivatives[out][key] = (above[out] - below[out]) / span

    for k, field in enumerate(DIFFERENTIATED):
        column = L.CONTRIBUTION_FIELDS.index(field)
        step = np.maximum(1e-6 * np.abs(sums[:, column]), 1e-9)
        shifted = [sums.copy(), sums.copy()]
        shifted[0][:, column] += step
        shifted[1][:, column] -= step
        record(field, evaluate({"sums": shifted[0]}), evaluate({"sums": shifted[1]}), 2.0 * step)
    step = 1e-9
    record("axle", evaluate({"axle": axle + step}), evaluate({"axle": axle - step}), 2.0 * step)
    for name in inputs:
        if name in OPERATING_PARAMETERS:
            value = base[name]
            step = step_for(name, value)
            record(name, evaluate({name: value + step}), evaluate({name: value - step}), 2.0 * step)
            continue
        owner = "wheel" if name in _KERNEL_COLUMN else "soil"
        value = getattr(base[owner], name)
        step = float(step_for(name, value))
        changed = lambda v: (dataclasses.replace(wheel, **{name: v}) if owner == "wheel"  # noqa: E731
                             else soil.replace(**{name: v}))
        try:
            below, span = changed(value - step), 2.0 * step
        except InputError:  # at the edge of the domain (a cohesion of 0): one-sided
            below, span = base[owner], step
        above = changed((value - step if span == 2.0 * step else value) + span)
        record(name, evaluate({owner: above}), evaluate({owner: below}), span)
    return derivatives


__all__ = ["grid_wheel_sensitivities", "OUTPUTS", "DIFFERENTIATED"]
