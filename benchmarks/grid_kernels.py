"""Grid kernels: cell evaluations per second of the contact kernel (stress evaluation + reduction), one wheel solve,
and the soil update, for each backend on the devices present.

A "cell evaluation" is one soil cell under one wheel's window evaluated at all its sub-samples (2 by default).
"""

from __future__ import annotations

import numpy as np

from benchmarks.roofline import CELLS_PER_RADIUS, KAPPA_DRIVEN, SINKAGE
from benchmarks.backends import backends as _backends
from benchmarks.timing import median_time

BYTES_PER_CELL_CONTACT = 4 * 6  # reads: height_initial, soil_index, height, sinkage_max, sinkage_slip (+ table hits)


def run(quick: bool = False, names=("numpy", "warp", "taichi"), devices=("cpu", "cuda:0"), schedule=None) -> list[dict]:
    from terrasim.kernels.grid_wheel import flat_patch_wheel
    from terrasim.scene import load_soil, load_vehicle

    soil, wheel = load_soil("front"), load_vehicle().front_wheel
    rows = []
    world_counts = (1, 16) if quick else (1, 64, 1024)
    for backend in _backends(names, devices, schedule):
        patch = flat_patch_wheel(backend, soil, wheel, wheel.radius / CELLS_PER_RADIUS)
        cells_per_world = patch.window_cells[0] * patch.window_cells[1]
        for worlds in world_counts:
            if backend.name == "numpy" and worlds > 64:
                continue
            heights = np.full(worlds, wheel.radius - SINKAGE)
            kappas = np.full(worlds, KAPPA_DRIVEN)
            seconds = median_time(lambda: patch.resultants(heights, kappas), repeats=3 if quick else 7,
                                  sync=backend.synchronize)
            cells = worlds * cells_per_world
            rows.append({"suite": "grid", "case": f"contact, {worlds} world(s) x {cells_per_world} cells",
                         "backend": backend.name, "device": backend.device, "seconds": seconds,
                         "cells_per_second": cells / seconds})
        loads, slips = np.full(16, 1470.0), np.linspace(0.0, 0.4, 16)
        seconds = median_time(lambda: patch.solve(loads, slips), repeats=2 if quick else 5, sync=backend.synchronize)
        rows.append({"suite": "grid", "case": "wheel solve, 16 slips at R/50", "backend": backend.name,
                     "device": backend.device, "seconds": seconds, "solves_per_second": 16 / seconds})
    return rows
