"""The memory-bandwidth roofline of the grid kernels, per backend and device, measured side by side in one run.

For each backend (numpy, warp, taichi) on each device present: the device's copy bandwidth (a large array copied,
2 x its bytes moved), then the stress evaluation (contact kernel: stresses + reduction), the soil update (rut kernel),
the fused stress + soil update, and the wheel solve, at three sizes: one wheel on its window, 4096 worlds, and a dense
8192 x 8192 terrain tiled with wheel windows (one shared terrain; 1024 x 1024 on the CPU). Wall time per call is the
median of repeats after warm-up, with device synchronisation. Bytes per cell are counted from the arrays each kernel
touches: the contact kernel reads 5 float32 fields per cell (initial height, soil index, height, memory, displaced);
the rut and fused kernels read 7 and write 5. The kernel rows roll the wheel driven (travel ratio 0.8); at 4096 worlds
the stress evaluation and the fused pass run braked too (1.25), where the reverse-traction laws apply.
"""
# (no "from __future__ import annotations" here: Taichi reads the copy kernel's annotations as objects)

import numpy as np

from benchmarks.timing import median_time

BYTES = {"contact": 5 * 4, "rut": 12 * 4, "fused": 12 * 4}
KAPPA_DRIVEN, KAPPA_BRAKED = 0.8, 1.25  # travel ratios of the kernel rows: 20 % slip driven, -20 % skid braked
SINKAGE = 0.017  # m, the kernel rows' axle height below R: the wheel presses a band about a quarter of its window
CELLS_PER_RADIUS = 50  # the kernel rows' cell size is R / 50


def sizes(gpu: bool, quick: bool) -> tuple[int, int]:
    """(worlds of the batched rows, cells along a side of the dense terrain) on a GPU or a CPU."""
    return (4096 if gpu and not quick else 1024), (8192 if gpu else (512 if quick else 1024))


def _copy_bandwidth(backend, megabytes: int) -> float:
    """Bytes per second of a device-to-device copy (read + write)."""
    count = megabytes * 2**20 // 4
    if backend.name == "warp":
        import warp as wp

        source = wp.zeros(count, dtype=wp.float32, device=backend._device)
        target = wp.zeros_like(source)
        seconds = median_time(lambda: wp.copy(target, source), repeats=10, sync=backend.synchronize)
    elif backend.name == "taichi":
        import taichi as ti

        source, target = ti.ndarray(ti.f32, shape=count), ti.ndarray(ti.f32, shape=count)

        @ti.kernel
        def copy(a: ti.types.ndarray(), b: ti.types.ndarray()):
            for k in a:
                b[k] = a[k]

        seconds = median_time(lambda: copy(source, target), repeats=10, sync=backend.synchronize)
    else:
        source = np.zeros(count, np.float32)
        target = np.empty_like(source)
        seconds = median_time(lambda: np.copyto(target, source), repeats=10)
    return 2 * 4 * count / seconds


def _tiled_terrain(backend, soil, wheel, cell, cells: int):
    """A cells x cells terrain holding as many wheel windows as fit, side by side: one world per window."""
    from terrasim.kernels.grid_wheel import GridWheel
    from terrasim.kernels.terrain import build_terrain

    model, state = build_terrain(backend, length=cells * cell, width=cells * cell, cell_size=cell, soils=[soil])
    probe = GridWheel(model, state, wheel, position=(wheel.radius + 2 * cell, 0.5 * wheel.width + 2 * cell))
    ny, nx = probe.window_cells
    across, along = cells // ny, cells // nx
    return model, state, probe, (across, along)


def _wheels_for_tiles(wheel_model, axle, kappa, tiles):
    """A wheel batch of one world per tile: window origins stepping across the terrain."""
    from terrasim.kernels import layout as L
    from terrasim.kernels.backends.base import WheelBatch

    across, along = tiles
    ny, nx = wheel_model.window_cells
    worlds = across * along
    origins = np.array([[i * nx, j * ny] for j in range(across) for i in range(along)], dtype=np.int32)
    table = wheel_model._wheel_table(np.full(worlds, axle), np.full(worlds, kappa), worlds)
    table[:, L.WHEEL_OFFSET_X] = wheel_model.position[0] - (wheel_model.model.origin[0] + wheel_model.window[0] *
                                                            wheel_model.model.cell_size)
    backend = wheel_model.backend
    return WheelBatch(table=backend.from_numpy(table), window=backend.from_numpy(origins, integer=True),
                      shape=(worlds, ny, nx), samples=wheel_model.samples)


def run(quick: bool = False, names=("numpy", "warp", "taichi"), devices=("cpu", "cuda:0"), schedule=None) -> list[dict]:
    from benchmarks.backends import backends as _backends
    from terrasim.kernels.backends.base import reduction_start
    from terrasim.kernels.grid_wheel import flat_patch_wheel
    from terrasim.kernels.terrain import state_for_worlds
    from terrasim.scene import load_soil, load_vehicle

    soil, wheel = load_soil("front"), load_vehicle().front_wheel
    cell = wheel.radius / CELLS_PER_RADIUS
    axle, kappa = wheel.radius - SINKAGE, KAPPA_DRIVEN
    rows = []
    for backend in _backends(names, devices, schedule):
        gpu = str(backend.device).startswith("cuda")
        bandwidth = _copy_bandwidth(backend, 1024 if gpu else 256)
        device_name = backend.device_name() if hasattr(backend, "device_name") else backend.device
        rows.append({"suite": "roofline", "case": "device copy", "backend": backend.name, "device": device_name,
                     "GB_per_s": bandwidth / 1e9})
        many, dense = sizes(gpu, quick)
        problems = [("one wheel", 1, None), (f"{many} worlds", many, None)]
        if backend.name != "numpy" or quick:
            problems.append((f"dense {dense} x {dense} terrain", None, dense))
        for label, worlds, terrain_cells in problems:
            if backend.name == "numpy" and (worlds or 0) > 64:
                continue
            if terrain_cells:
                model, state, probe, tiles = _tiled_terrain(backend, soil, wheel, cell, terrain_cells)
                wheels = _wheels_for_tiles(probe, axle, kappa, tiles)
                out_state = state_for_worlds(backend, state, 1)
                label = f"{label} ({wheels.worlds} windows)"
            else:
                probe = flat_patch_wheel(backend, soil, wheel, cell)
                model, state = probe.model, probe.state
                wheels = probe._wheels(probe._wheel_table(np.full(worlds, axle), np.full(worlds, kappa), worlds))
                out_state = state_for_worlds(backend, state, worlds)
            cells = wheels.shape[0] * wheels.shape[1] * wheels.shape[2]
            sums = backend.from_numpy(reduction_start(wheels.worlds))
            launches = {
                "stress evaluation + reduction": ("contact", lambda: _contact(backend, model, state, wheels, sums)),
                "soil update": ("rut", lambda: backend.leave_rut(model, state, out_state, wheels)),
            }
            if hasattr(backend, "launch_fused"):
                launches["fused stress + reduction + soil update"] = (
                    "fused", lambda: backend.launch_fused(model, state, out_state, wheels, sums))
            if worlds is not None and worlds > 1:
                # the same worlds braked: the reverse-traction laws run (a driven wheel's contact skips them)
                braked = probe._wheels(probe._wheel_table(np.full(worlds, axle), np.full(worlds, KAPPA_BRAKED),
                                                          worlds))
                launches[f"stress evaluation + reduction, braked (kappa {KAPPA_BRAKED:g})"] = (
                    "contact", lambda: _contact(backend, model, state, braked, sums))
                if hasattr(backend, "launch_fused"):
                    launches[f"fused stress + reduction + soil update, braked (kappa {KAPPA_BRAKED:g})"] = (
                        "fused", lambda: backend.launch_fused(model, state, out_state, braked, sums))
            for case, (kind, call) in launches.items():
                seconds = median_time(call, repeats=3 if quick or not gpu else 20, sync=backend.synchronize)
                achieved = BYTES[kind] * cells / seconds
                rows.append({"suite": "roofline", "case": f"{case}, {label}", "backend": backend.name,
                             "device": device_name, "cells": cells, "seconds": seconds,
                             "cells_per_second": cells / seconds,
                             "bytes_per_cell": BYTES[kind], "GB_per_s": achieved / 1e9,
                             "fraction_of_copy": achieved / bandwidth})
            if worlds is not None:
                rows.append(_solve_row(backend, device_name, soil, wheel, cell, worlds, label, quick, gpu))
            if worlds == 1:  # the single solve: a footprint of at least 100 x 50 cells (B / 50 across)
                rows.append(_solve_row(backend, device_name, soil, wheel, wheel.width / 50, 1, "one wheel", quick, gpu))
    return rows


def _solve_row(backend, device_name, soil, wheel, cell, worlds, label, quick, gpu) -> dict:
    """The wall time of one batched wheel solve of ``worlds`` slips (median of repeats, synchronised)."""
    from terrasim.kernels.grid_wheel import flat_patch_wheel

    solver_wheel = flat_patch_wheel(backend, soil, wheel, cell)
    solver_wheel.device_solve = backend.device_solver is not None
    loads, slips = np.full(worlds, 1470.0), np.linspace(-0.3, 0.4, worlds)
    seconds = median_time(lambda: solver_wheel.solve(loads, slips), repeats=3 if quick or not gpu else 10,
                          sync=backend.synchronize)
    method = "device multisection" if solver_wheel.device_solve else "host root finder"
    rows_y, rows_x = solver_wheel.window_cells
    return {"suite": "roofline", "case": f"wheel solve ({method}), {label}, {rows_x} x {rows_y} cell window",
            "backend": backend.name, "device": device_name, "cells": worlds * rows_y * rows_x, "seconds": seconds,
            "solves_per_second": worlds / seconds}


def _contact(backend, model, state, wheels, sums):
    if hasattr(backend, "launch_contact"):
        backend.launch_contact(model, state, wheels, sums)
    else:
        backend.contact(model, state, wheels)
