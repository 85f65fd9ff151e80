"""Fused split: Warp's fused pass as one launch and split by the contact guard (``split_fused``), side by side in one
run, with the soil update alone and the device's copy bandwidth: the roofline's 4096 worlds (1024 on the CPU or with
``--quick``) driven and braked, and its dense terrain (``roofline.sizes``). The two ways alternate, three rounds
each, so that a clock or thermal drift during the run falls on both; each round is the median of its repeats, and the
row keeps the median of the rounds. Each way's row gives its host time too (its launches queued, the device's work
not waited for)."""

from __future__ import annotations

import statistics
import time

import numpy as np

from benchmarks.roofline import (BYTES, CELLS_PER_RADIUS, KAPPA_BRAKED, KAPPA_DRIVEN, SINKAGE, _wheels_for_tiles,
                                 _copy_bandwidth, _tiled_terrain, sizes)
from benchmarks.timing import median_time

ROUNDS = 3


def run(quick: bool = False, devices=("cpu", "cuda:0"), schedule=None) -> list[dict]:
    import dataclasses

    from benchmarks.backends import backends as _backends
    from terrasim.kernels.registry import get_backend
    from terrasim.kernels.backends.base import reduction_start
    from terrasim.kernels.grid_wheel import flat_patch_wheel
    from terrasim.kernels.terrain import state_for_worlds
    from terrasim.scene import load_soil, load_vehicle

    soil, wheel = load_soil("front"), load_vehicle().front_wheel
    cell = wheel.radius / CELLS_PER_RADIUS
    axle = wheel.radius - SINKAGE
    rows = []
    for backend in _backends(("warp",), devices, schedule):
        gpu = str(backend.device).startswith("cuda")
        bandwidth = _copy_bandwidth(backend, 1024 if gpu else 256)
        device_name = backend.device_name()
        rows.append({"suite": "fused-split", "case": "device copy", "backend": backend.name, "device": device_name,
                     "GB_per_s": bandwidth / 1e9})
        worlds, dense = sizes(gpu, quick)
        repeats = 20 if gpu else 3
        probe = flat_patch_wheel(backend, soil, wheel, cell)
        cases = []
        for kappa, name in ((KAPPA_DRIVEN, "driven"), (KAPPA_BRAKED, "braked")):
            wheels = probe._wheels(probe._wheel_table(np.full(worlds, axle), np.full(worlds, kappa), worlds))
            cases.append((f"{worlds} worlds, {name}", probe.model, probe.state, wheels,
                           state_for_worlds(backend, probe.state, worlds)))
        model, state, tiled, tiles = _tiled_terrain(backend, soil, wheel, cell, dense)
        wheels = _wheels_for_tiles(tiled, axle, KAPPA_DRIVEN, tiles)
        cases.append((f"dense {dense} x {dense} terrain ({wheels.worlds} windows)", model, state, wheels,
                      state_for_worlds(backend, state, 1)))
        for label, model, state, wheels, out in cases:
            cells = wheels.shape[0] * wheels.shape[1] * wheels.shape[2]
            sums = backend.from_numpy(reduction_start(wheels.worlds))
            ways = {way: get_backend("warp", backend.device, dataclasses.replace(backend.schedule, split_fused=split))
                    for way, split in (("fused, one pass", "never"), ("fused, split", "always"))}
            times = {way: [] for way in ["soil update", *ways]}
            host = {way: [] for way in ways}
            for _ in range(ROUNDS):
                for way, by in ways.items():
                    fused = lambda: by.launch_fused(model, state, out, wheels, sums)  # noqa: E731
                    times[way].append(median_time(fused, repeats=repeats, sync=backend.synchronize))
                    host[way].append(_host_time(fused, backend, repeats))
                times["soil update"].append(median_time(lambda: backend.leave_rut(model, state, out, wheels),
                                                        repeats=repeats, sync=backend.synchronize))
            for way, samples in times.items():
                seconds = statistics.median(samples)
                moved = BYTES["rut" if way == "soil update" else "fused"]
                rows.append({"suite": "fused-split", "case": f"{way}, {label}", "backend": backend.name,
                             "device": device_name, "cells": cells, "seconds": seconds,
                             "cells_per_second": cells / seconds, "bytes_per_cell": moved,
                             "fraction_of_copy": moved * cells / seconds / bandwidth,
                             "host_seconds": statistics.median(host[way]) if way in host else None,
                             "rounds_ms": " ".join(f"{1e3 * s:.3f}" for s in samples)})
            rows.append({"suite": "fused-split", "case": f"split / one pass (speed), {label}", "backend": backend.name,
                         "device": device_name,
                         "ratio": statistics.median(times["fused, one pass"])
                         / statistics.median(times["fused, split"])})
    return rows


def _host_time(call, backend, repeats: int) -> float:
    """The median host time of ``call()`` alone (its launches queued, the device synchronised outside the clock)."""
    samples = []
    for _ in range(repeats):
        backend.synchronize()
        begin = time.perf_counter()
        call()
        samples.append(time.perf_counter() - begin)
    backend.synchronize()
    return statistics.median(samples)
