"""Recorded launches: Warp's launches replayed (the schedule's ``launch_cache``) against packed anew each time (0),
side by side in one run, alternating, three rounds each (the median of the rounds' medians): one wheel's solve,
stress evaluation and fused pass, and the fused pass at the roofline's 4096 worlds (1024 on the CPU or with
``--quick``). Packed is a plain ``wp.launch`` (``launch_cache`` 0), as before the cache. On CUDA a solve's rounds are
one captured graph either way, so its row compares only the launches around them (two residuals' stress evaluation
and fold)."""

from __future__ import annotations

import statistics

import numpy as np

from benchmarks.roofline import CELLS_PER_RADIUS, KAPPA_DRIVEN, SINKAGE, sizes
from benchmarks.timing import median_time

ROUNDS = 3


def run(quick: bool = False, devices=("cpu", "cuda:0"), schedule=None) -> list[dict]:
    import dataclasses

    from benchmarks.backends import backends as _backends
    from terrasim.kernels.backends.base import reduction_start
    from terrasim.kernels.registry import get_backend
    from terrasim.kernels.grid_wheel import flat_patch_wheel
    from terrasim.kernels.terrain import state_for_worlds
    from terrasim.scene import load_soil, load_vehicle

    soil, wheel = load_soil("front"), load_vehicle().front_wheel
    cell = wheel.radius / CELLS_PER_RADIUS
    rows = []
    for replaying in _backends(("warp",), devices, schedule):
        gpu = str(replaying.device).startswith("cuda")
        repeats = 20 if gpu else 3
        many = sizes(gpu, quick)[0]
        kept = replaying.schedule.launch_cache or 32
        ways = {way: get_backend("warp", replaying.device, dataclasses.replace(replaying.schedule, launch_cache=keep))
                for way, keep in (("replayed", kept), ("packed", 0))}
        calls = {way: {} for way in ways}
        for way, backend in ways.items():  # each way's own wheels, on its own backend
            probe = flat_patch_wheel(backend, soil, wheel, cell)
            solver = flat_patch_wheel(backend, soil, wheel, cell)
            solver.device_solve = backend.device_solver is not None
            calls[way]["one wheel solve"] = lambda solver=solver: solver.solve(np.full(1, 1470.0), np.full(1, 0.2))
            for label, worlds in (("one wheel", 1), (f"{many} worlds", many)):
                table = probe._wheel_table(np.full(worlds, wheel.radius - SINKAGE), np.full(worlds, KAPPA_DRIVEN),
                                           worlds)
                args = (probe.model, probe.state, state_for_worlds(backend, probe.state, worlds), probe._wheels(table),
                        backend.from_numpy(reduction_start(worlds)))
                calls[way][f"fused pass, {label}"] = lambda args=args, backend=backend: backend.launch_fused(*args)
                if worlds == 1:
                    calls[way]["stress evaluation, one wheel (result to the host)"] = \
                        lambda args=args, backend=backend: backend.contact(args[0], args[1], args[3])
        times = {(case, way): [] for way in ways for case in calls[way]}
        for _ in range(ROUNDS):
            for way, backend in ways.items():
                backend._launches.clear()
                for case, call in calls[way].items():
                    times[(case, way)].append(median_time(call, repeats=repeats, sync=backend.synchronize))
        backend = replaying
        for case in calls["replayed"]:
            replayed, packed = (statistics.median(times[(case, way)]) for way in ("replayed", "packed"))
            rows.append({"suite": "recorded-launches", "case": case, "backend": backend.name,
                         "device": backend.device_name(), "seconds": replayed, "packed_seconds": packed,
                         "ratio": packed / replayed})
    return rows
