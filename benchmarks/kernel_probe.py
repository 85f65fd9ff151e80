"""One launch of each cell kernel (stress + reduction, soil update, fused) on one device, for a profiler to watch:
``ncu -k regex:kernel python -m benchmarks.kernel_probe warp cuda:0 4096 [SCHEDULE]`` (``gpu_session.sh profile``;
SCHEDULE: ``field=value,...`` of the backend's schedule)."""

import sys

import numpy as np

from benchmarks.roofline import CELLS_PER_RADIUS, KAPPA_DRIVEN, SINKAGE


def main(backend_name: str = "warp", device: str = "cuda:0", worlds: int = 4096, schedule: str = "") -> None:
    from benchmarks.backends import schedules
    from terrasim.kernels.backends.base import reduction_start
    from terrasim.kernels.grid_wheel import flat_patch_wheel
    from terrasim.kernels.registry import get_backend
    from terrasim.kernels.terrain import state_for_worlds
    from terrasim.scene import load_soil, load_vehicle

    backend = get_backend(backend_name, device, schedules(schedule, [backend_name], [device])[backend_name, device])
    soil, wheel = load_soil("front"), load_vehicle().front_wheel
    probe = flat_patch_wheel(backend, soil, wheel, wheel.radius / CELLS_PER_RADIUS)  # the roofline's rows
    table = probe._wheel_table(np.full(worlds, wheel.radius - SINKAGE), np.full(worlds, KAPPA_DRIVEN), worlds)
    model, state, wheels = probe.model, probe.state, probe._wheels(table)
    out = state_for_worlds(backend, state, worlds)
    sums = backend.from_numpy(reduction_start(worlds))
    for _ in range(2):  # the first compiles and loads
        backend.launch_contact(model, state, wheels, sums)
        backend.leave_rut(model, state, out, wheels)
        backend.launch_fused(model, state, out, wheels, sums)
        backend.synchronize()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), *sys.argv[4:5])
