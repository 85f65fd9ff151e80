"""Muro's rigid wheel on sand, analytically: the ground truth every other part of terrasim is checked against.

NumPy and SciPy only; this package never imports ``terrasim.kernels``. See ``README.md`` beside this file for the
readings of the paper it implements.
"""

from terrasim.analytic.soil import Soil, Wheel
from terrasim.analytic.wheel import (
    DEFAULT_OPTIONS,
    WheelOptions,
    WheelSolution,
    solve_towed_wheel,
    solve_wheel,
)

__all__ = ["Soil", "Wheel", "WheelOptions", "WheelSolution", "DEFAULT_OPTIONS", "solve_wheel", "solve_towed_wheel"]
