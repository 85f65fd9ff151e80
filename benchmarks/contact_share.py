"""Contact share: what the cells the rim presses cost each cell kernel. The roofline's 4096 worlds (1024 on the CPU
or with ``--quick``), each kernel timed with the wheel pressing (the roofline's 17 mm sinkage) and lifted 5 mm clear
of the soil, where the guard turns every cell away and only the walk, the column and the soil update run.

It tells whether splitting the fused pass by the contact band could pay: ``fused, lifted`` beside ``soil update,
lifted`` is what the cells out of contact cost under the fused pass's registers against the soil update's own."""

from __future__ import annotations

import numpy as np

from benchmarks.roofline import CELLS_PER_RADIUS, KAPPA_DRIVEN, SINKAGE, _contact, sizes
from benchmarks.timing import median_time

CLEARANCE_LIFTED = 0.005  # m, the rim's lowest point above the flat surface: no cell in contact


def run(quick: bool = False, names=("warp", "taichi"), devices=("cpu", "cuda:0"), schedule=None) -> list[dict]:
    from benchmarks.backends import backends as _backends
    from terrasim.kernels.backends.base import reduction_start
    from terrasim.kernels.grid_wheel import flat_patch_wheel
    from terrasim.kernels.terrain import state_for_worlds
    from terrasim.scene import load_soil, load_vehicle

    soil, wheel = load_soil("front"), load_vehicle().front_wheel
    rows = []
    for backend in _backends([n for n in names if n != "numpy"], devices, schedule):
        gpu = str(backend.device).startswith("cuda")
        worlds, _ = sizes(gpu, quick)
        device_name = backend.device_name() if hasattr(backend, "device_name") else backend.device
        probe = flat_patch_wheel(backend, soil, wheel, wheel.radius / CELLS_PER_RADIUS)
        out_state = state_for_worlds(backend, probe.state, worlds)
        sums = backend.from_numpy(reduction_start(worlds))
        times = {}
        for pose, axle in (("pressing", wheel.radius - SINKAGE), ("lifted", wheel.radius + CLEARANCE_LIFTED)):
            table = probe._wheel_table(np.full(worlds, axle), np.full(worlds, KAPPA_DRIVEN), worlds)
            model, state, wheels = probe.model, probe.state, probe._wheels(table)
            launches = {"stress evaluation + reduction": lambda: _contact(backend, model, state, wheels, sums),
                        "soil update": lambda: backend.leave_rut(model, state, out_state, wheels)}
            if hasattr(backend, "launch_fused"):
                launches["fused"] = lambda: backend.launch_fused(model, state, out_state, wheels, sums)
            cells = worlds * wheels.shape[1] * wheels.shape[2]
            for kernel, call in launches.items():
                seconds = median_time(call, repeats=20 if gpu and not quick else 3, sync=backend.synchronize)
                times[kernel, pose] = seconds
                rows.append({"suite": "contact-share", "case": f"{kernel}, {worlds} worlds, wheel {pose}",
                             "backend": backend.name, "device": device_name, "cells": cells, "seconds": seconds,
                             "cells_per_second": cells / seconds})
        for kernel in dict.fromkeys(k for k, _ in times):
            rows.append({"suite": "contact-share", "case": f"{kernel}: share of its time the pressed cells take",
                         "backend": backend.name, "device": device_name,
                         "ratio": 1.0 - times[kernel, "lifted"] / times[kernel, "pressing"]})
        if ("fused", "lifted") in times:
            rows.append({"suite": "contact-share", "case": "fused / soil update, wheel lifted (cells out of contact)",
                         "backend": backend.name, "device": device_name,
                         "ratio": times["fused", "lifted"] / times["soil update", "lifted"]})
    return rows

