"""Recorded launches: Warp's launches replayed (``LAUNCH_CACHE``) against packed anew each time (0), side by side in
one run, alternating, three rounds each (the median of the rounds' medians): one wheel's solve, stress evaluation
and fused pass, and the fused pass at the roofline's 4096 worlds (1024 on the CPU or with ``--quick``). Packed is a
plain ``wp.launch`` (``LAUNCH_CACHE`` 0), as before the cache. On CUDA a solve's rounds are one captured graph either
way, so its row compares only the launches around them (two residuals' stress evaluation and fold)."""

from __future__ import annotations

import statistics

import numpy as np

from benchmarks.roofline import CELLS_PER_RADIUS, KAPPA_DRIVEN, SINKAGE, sizes
from benchmarks.timing import median_time

ROUNDS = 3


def run(quick: bool = False, devices=("cpu", "cuda:0")) -> list[dict]:
    from benchmarks.grid_kernels import _backends
    from terrasim.kernels.backends import warp_backend
    from terrasim.kernels.backends.base import reduction_start
    from terrasim.kernels.grid_wheel import flat_patch_wheel
    from terrasim.kernels.terrain import state_for_worlds
    from terrasim.scene import load_soil, load_vehicle

    soil, wheel = load_soil("front"), load_vehicle().front_wheel
    cell = wheel.radius / CELLS_PER_RADIUS
    kept = warp_backend.LAUNCH_CACHE
    rows = []
    for backend in _backends(("warp",), devices):
        gpu = str(backend.device).startswith("cuda")
        repeats = 20 if gpu else 3
        probe = flat_patch_wheel(backend, soil, wheel, cell)
        solver = flat_patch_wheel(backend, soil, wheel, cell)
        solver.device_solve = backend.device_solver is not None
        many = sizes(gpu, quick)[0]
        calls = {"one wheel solve": lambda: solver.solve(np.full(1, 1470.0), np.full(1, 0.2))}
        for label, worlds in (("one wheel", 1), (f"{many} worlds", many)):
            table = probe._wheel_table(np.full(worlds, wheel.radius - SINKAGE), np.full(worlds, KAPPA_DRIVEN), worlds)
            a = probe._arguments(probe.state, table)
            out = a.with_state(state_for_worlds(backend, probe.state, worlds))
            sums = backend.from_numpy(reduction_start(worlds))
            calls[f"fused pass, {label}"] = lambda a=a, out=out, sums=sums: backend.launch_fused(a, out, 2, sums)
            if worlds == 1:
                calls["stress evaluation, one wheel (result to the host)"] = lambda a=a: backend.contact(a, 2)
        times = {(case, way): [] for case in calls for way in ("replayed", "packed")}
        try:
            for _ in range(ROUNDS):
                for way, keep in (("replayed", kept or 32), ("packed", 0)):
                    warp_backend.LAUNCH_CACHE = keep
                    backend._launches.clear()
                    for case, call in calls.items():
                        times[(case, way)].append(median_time(call, repeats=repeats, sync=backend.synchronize))
        finally:
            warp_backend.LAUNCH_CACHE = kept
        for case in calls:
            replayed, packed = (statistics.median(times[(case, way)]) for way in ("replayed", "packed"))
            rows.append({"suite": "recorded-launches", "case": case, "backend": backend.name,
                         "device": backend.device_name(), "seconds": replayed, "packed_seconds": packed,
                         "ratio": packed / replayed})
    return rows
