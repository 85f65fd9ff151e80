"""Solving one chunk of a sweep: every scenario of the chunk at once, as worlds of the same launches (grid) or one
vectorised call (analytic). A module-level function of plain data, so a Ray worker can run it."""

from __future__ import annotations

import os
import sys
import time
import traceback

import numpy as np
import pandas as pd

from terrasim.kernels.memory import NUMPY_BYTES_PER_SAMPLE
from terrasim.sweep.spec import Chunk

# The per-world arrays of a grid batch (wheel table, window, reduction) are tiny; a memory-mode chunk also holds one
# rutted patch per world (5 float32 state fields). NumPy's temporaries: terrasim.kernels.memory.
STATE_BYTES_PER_CELL = 5 * 4
WORLD_BYTES = 512  # wheel table, window, reduction and host copies of one world


def scene_objects(scene_data: dict, source: str, group: dict):
    """The soils and vehicle of a group: the scene's, with the group's soil constants (applied to the front and
    the rear soil alike) and vehicle weight."""
    from pathlib import Path

    from terrasim.scene.scene import resolve_scene

    scene = resolve_scene(scene_data, source, Path(source).parent)
    soil_changes = {key.split(".", 1)[1]: float(value) for key, value in group.items() if key.startswith("soil.")}
    front = scene.soils[0].replace(**soil_changes) if soil_changes else scene.soils[0]
    rear = scene.rear_soil.replace(**soil_changes) if soil_changes else scene.rear_soil
    vehicle = scene.vehicle.replace(weight=float(group["weight"]))
    return scene, front, rear, vehicle


def evaluate_chunk(scene_data: dict, source: str, kind: str, models: list, outputs: list, chunk: Chunk,
                   device: str = "cpu") -> pd.DataFrame:
    """Long rows (scenario x model x output) for one chunk; a failure is recorded per scenario, never raised."""
    started = time.perf_counter()
    rows = []
    for model in models:
        try:
            values, status, reason = _solve(scene_data, source, kind, model, chunk, outputs, device)
        except Exception as error:  # noqa: BLE001 - a failing chunk is a result, the sweep goes on
            count = len(chunk.scenarios)
            values = {name: np.full(count, np.nan) for name in outputs}
            status = np.full(count, "error", dtype=object)
            reason = np.full(count, f"{type(error).__name__}: {error}"[:300], dtype=object)
            # one line for the user (the reason column keeps it); the traceback only on request
            if os.environ.get("TERRASIM_DEBUG"):
                traceback.print_exc()
            else:
                print(f"terrasim sweep: chunk {chunk.index}, {model} model: {reason[0]}", file=sys.stderr)
        for k, scenario in enumerate(chunk.scenarios):
            base = dict(chunk.group)
            base.update(scenario)
            base.update({"model": model, "status": str(status[k]), "reason": str(reason[k])})
            for name in outputs:
                rows.append({**base, "output": name, "value": float(values[name][k])})
    table = pd.DataFrame(rows)
    table["chunk"] = chunk.index
    table["seconds"] = time.perf_counter() - started
    return table


def _solve(scene_data, source, kind, model, chunk: Chunk, outputs, device):
    scene, front_soil, rear_soil, vehicle = scene_objects(scene_data, source, chunk.group)
    batch = {axis: np.array([s[axis] for s in chunk.scenarios], dtype=float)
             for axis in ("eccentricity", "pull_height", "slope", "slip", "load")}
    group = chunk.group
    if kind == "wheel":
        wheel_model = _wheel_models(model, group, vehicle, front_soil, rear_soil, device, front_only=True)
        solution = wheel_model.solve(batch["load"], batch["slip"])
        values = {name: np.asarray(getattr(solution, name), dtype=float).reshape(-1) for name in outputs}
        return values, np.asarray(solution.status, dtype=object).reshape(-1), np.full(len(chunk.scenarios), "", object)
    from terrasim.vehicle.equilibrium import VehicleSolver
    from terrasim.vehicle.geometry import Layout

    front, rear = _wheel_models(model, group, vehicle, front_soil, rear_soil, device)
    state = VehicleSolver(vehicle, Layout.parse(group["layout"]), front, rear).solve(
        batch["slope"], batch["slip"], batch["eccentricity"], batch["pull_height"])
    values = {name: np.asarray(getattr(state, name), dtype=float).reshape(-1) for name in outputs}
    return values, np.asarray(state.status, dtype=object).reshape(-1), np.asarray(state.reason, dtype=object).reshape(-1)


def _wheel_models(model, group, vehicle, front_soil, rear_soil, device, front_only=False):
    if model == "analytic":
        from terrasim.vehicle.wheel_model import AnalyticWheelModel

        front = AnalyticWheelModel(front_soil, vehicle.front_wheel)
        return front if front_only else (front, AnalyticWheelModel(rear_soil, vehicle.rear_wheel))
    from terrasim.kernels.grid_wheel import flat_patch_wheel
    from terrasim.kernels.registry import get_backend
    from terrasim.simulation.vehicle_models import grid_wheel_models

    backend = get_backend(str(group["backend"]), device)
    cell, samples = float(group["cell_size"]), int(group["samples"])
    if front_only:
        return flat_patch_wheel(backend, front_soil, vehicle.front_wheel, cell, samples=samples)
    return grid_wheel_models(backend, vehicle, front_soil, rear_soil, cell, str(group["soil_mode"]), samples=samples)


def estimate_bytes(chunk: Chunk, vehicle, kind: str) -> float:
    """Memory a chunk needs at its peak (the grid model), for the check before a sweep starts."""
    group = chunk.group
    cell, samples = float(group["cell_size"]), int(group["samples"])
    radius, width = vehicle.front_wheel.radius, vehicle.front_wheel.width
    window = (2 * radius / cell + 3) * (width / cell + 3)
    patch = (2 * radius / cell + 12) * (width / cell + 12)
    worlds = len(chunk.scenarios)
    per_world = float(WORLD_BYTES)
    if str(group["backend"]) == "numpy":
        per_world += window * samples * NUMPY_BYTES_PER_SAMPLE
    if kind == "vehicle" and str(group["soil_mode"]) == "memory":
        per_world += 2 * patch * STATE_BYTES_PER_CELL
    return worlds * per_world
