"""The analytic wheel: one full slip curve (41 points) for driving and for braking, and the towed wheel."""

from __future__ import annotations

import numpy as np

from benchmarks.timing import median_time


def run(quick: bool = False) -> list[dict]:
    from terrasim.analytic import solve_towed_wheel, solve_wheel
    from terrasim.scene import load_soil, load_vehicle

    soil, wheel = load_soil("front"), load_vehicle().front_wheel
    slips = np.linspace(0.0, 0.4, 41)
    cases = {
        "driving curve, 41 slips": lambda: solve_wheel(soil, wheel, 1470.0, slips),
        "braking curve, 41 skids": lambda: solve_wheel(soil, wheel, 1470.0, -slips),
        "driving + braking curves": lambda: (solve_wheel(soil, wheel, 1470.0, slips), solve_wheel(soil, wheel, 1470.0, -slips)),
        "towed wheel, 1 load": lambda: solve_towed_wheel(soil, wheel, np.array([1470.0])),
    }
    rows = []
    for name, call in cases.items():
        seconds = median_time(call, repeats=3 if quick else 7)
        rows.append({"suite": "analytic", "case": name, "backend": "numpy", "device": "cpu", "seconds": seconds})
    return rows
