"""The grid wheels a vehicle stands on, in the two soil modes of a scene.

- ``paper``: the rear wheel sees the rear (compacted) constants of Table 1 on a fresh patch, as the paper assumes
  (reading R1: the rut surface loaded as new soil), so the grid vehicle reproduces the analytic one.
- ``memory``: the rear wheel runs in the rut the front wheel left in the same grid: its compaction memory, recovery
  and slip sinkage; the soil is the front (loose) soil throughout.
"""

from __future__ import annotations

from terrasim.analytic import DEFAULT_OPTIONS, Soil, WheelOptions
from terrasim.errors import InputError
from terrasim.kernels.grid_wheel import DEFAULT_SAMPLES, GridWheel, flat_patch_wheel
from terrasim.vehicle.geometry import Vehicle

SOIL_MODES = ("paper", "memory")


def grid_wheel_models(backend, vehicle: Vehicle, front_soil: Soil, rear_soil: Soil, cell_size: float,
                      mode: str = "paper", options: WheelOptions = DEFAULT_OPTIONS, samples: int = DEFAULT_SAMPLES):
    """(front, rear) wheel models on the grid for ``terrasim.vehicle.equilibrium.VehicleSolver``."""
    if mode not in SOIL_MODES:
        raise InputError("drive.soil_mode", mode, "paper or memory")
    front = flat_patch_wheel(backend, front_soil, vehicle.front_wheel, cell_size, options, samples)
    if mode == "paper":
        rear = flat_patch_wheel(backend, rear_soil, vehicle.rear_wheel, cell_size, options, samples)
    else:
        rear = GridWheel(front.model, front.state, vehicle.rear_wheel, front.position, options, samples,
                         use_upstream=True)
    return front, rear
