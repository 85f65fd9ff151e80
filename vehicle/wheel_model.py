"""The wheel-model protocol the vehicle solver stands on, and its analytic implementation.

A wheel model answers, for arrays of loads (per wheel, normal to the terrain) and signed slips, with a
``WheelSolution``-like object (``sinkage``, ``recovery``, ``torque``, ``driving_force``, ``force_angle``,
``compaction_resistance``, ``effective_force``, ``entry_angle``, ``slip``, ``status``). The vehicle never looks
inside: the analytic wheel reproduces the paper; the grid wheel (``terrasim.kernels``) plugs in the same way and can
use ``upstream`` (the front wheel's result) to run the rear wheel in the front wheel's rut.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from terrasim.analytic import DEFAULT_OPTIONS, Soil, Wheel, WheelOptions, solve_towed_wheel, solve_wheel


class WheelModel(Protocol):
    """What the vehicle solver needs of a wheel."""

    wheel: Wheel

    def solve(self, load: np.ndarray, slip: np.ndarray, upstream=None):
        """The wheel at each (load [N], signed slip); ``upstream`` is the wheel that ran ahead in the same track."""

    def solve_towed(self, load: np.ndarray, upstream=None):
        """The towed wheel (Q = 0) at each load [N]."""

    def sensitivities(self, solution, parameters, outputs, towed: bool = False) -> dict:
        """``{output: {parameter: d(output)/d(parameter)}}`` at a solution (optional: only for gradients)."""


class AnalyticWheelModel:
    """Muro's analytic wheel on one soil. The rear wheel gets the rear (compacted) soil of Table 1 and loads the rut
    surface as fresh soil (reading R1 of docs/model.md §6.7), so ``upstream`` is not needed."""

    def __init__(self, soil: Soil, wheel: Wheel, options: WheelOptions = DEFAULT_OPTIONS):
        self.soil, self.wheel, self.options = soil, wheel, options

    def solve(self, load, slip, upstream=None):
        return solve_wheel(self.soil, self.wheel, load, slip, self.options)

    def solve_towed(self, load, upstream=None):
        return solve_towed_wheel(self.soil, self.wheel, load, self.options)

    def sensitivities(self, solution, parameters, outputs, towed: bool = False) -> dict:
        """d(output)/d(parameter) at a solution of this model (``terrasim.analytic.sensitivity``)."""
        from terrasim.analytic.sensitivity import wheel_sensitivities

        return wheel_sensitivities(self.soil, self.wheel, solution.load, solution.slip, parameters, outputs,
                                   self.options, towed=towed)

    def __repr__(self) -> str:
        return f"AnalyticWheelModel({self.soil.name}, R={self.wheel.radius:g} m, B={self.wheel.width:g} m)"
