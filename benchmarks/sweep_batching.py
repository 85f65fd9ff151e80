"""Batching: grid wheel solves per second when B scenarios are solved as worlds of the same launches, against a
Python loop that solves them one at a time; on every backend and device present.

The wheel is the paper's (R 0.15 m, B 0.10 m) at R/50 (a footprint window of about 100 x 40 cells, 2 samples per
cell); each scenario has its own load and slip."""

from __future__ import annotations

import time

import numpy as np

from benchmarks.backends import backends as _backends
from benchmarks.roofline import CELLS_PER_RADIUS


def run(quick: bool = False, names=("warp", "taichi"), devices=("cpu", "cuda:0"), sizes=None) -> list[dict]:
    from terrasim.kernels.grid_wheel import flat_patch_wheel
    from terrasim.scene import load_soil, load_vehicle

    soil, wheel = load_soil("front"), load_vehicle().front_wheel
    rows = []
    for backend in _backends(names, devices):
        cpu = backend.device == "cpu"
        batch_sizes = sizes or ((1, 16) if quick else ((1, 16, 256) if cpu else (1, 16, 256, 4096)))
        patch = flat_patch_wheel(backend, soil, wheel, wheel.radius / CELLS_PER_RADIUS)
        rng = np.random.default_rng(7)
        patch.solve(np.array([1470.0]), np.array([0.1]))  # compile and warm up
        loop_count = 8 if cpu else 32
        loads, slips = rng.uniform(1000, 2000, loop_count), rng.uniform(-0.3, 0.4, loop_count)
        started = time.perf_counter()
        for load, slip in zip(loads, slips):
            patch.solve(np.array([load]), np.array([slip]))
        backend.synchronize()
        loop_rate = loop_count / (time.perf_counter() - started)
        rows.append({"suite": "sweep", "case": "python loop, 1 scenario per call", "backend": backend.name,
                     "device": backend.device, "batch": 1, "solves_per_second": loop_rate, "speedup_vs_loop": 1.0})
        for size in batch_sizes:
            loads, slips = rng.uniform(1000, 2000, size), rng.uniform(-0.3, 0.4, size)
            repeats = 3 if size <= 256 else 1
            timings = []
            for _ in range(repeats):
                patch._last_axle = None  # every batch starts cold, as a new sweep chunk does
                started = time.perf_counter()
                solution = patch.solve(loads, slips)
                backend.synchronize()
                timings.append(time.perf_counter() - started)
            seconds = float(np.median(timings))
            rows.append({"suite": "sweep", "case": f"batched, {size} scenarios per call", "backend": backend.name,
                         "device": backend.device, "batch": size, "seconds": seconds,
                         "solves_per_second": size / seconds, "speedup_vs_loop": size / seconds / loop_rate,
                         "ok": int(np.sum(solution.status == "ok"))})
    return rows
