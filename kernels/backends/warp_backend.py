"""The NVIDIA Warp backend (the default): float32 arrays on ``cpu`` or ``cuda:N``; shells of a few lines each."""


import types

import numpy as np

from terrasim.errors import BackendUnavailableError
from terrasim.kernels import layout as L
from terrasim.kernels.backends.base import POINTWISE_LAWS, Backend, LaunchArguments, reduction_start as _reduction_start

try:
    import warp as wp
except ImportError as error:  # pragma: no cover - warp-lang is a required dependency
    raise BackendUnavailableError(f"backend 'warp' is not installed ({error}); pip install warp-lang") from error

wp.config.log_level = wp.LOG_WARNING  # no start-up banner or module-load lines in the user's output


@wp.func
def _real(index: int) -> float:
    return float(index)


OPS = types.SimpleNamespace(
    func=wp.func,
    where=wp.where,
    min=wp.min,
    max=wp.max,
    abs=wp.abs,
    sqrt=wp.sqrt,
    sin=wp.sin,
    cos=wp.cos,
    asin=wp.asin,
    acos=wp.acos,
    exp=wp.exp,
    pow=wp.pow,
    real=_real,
    vector_type=lambda count: wp.types.vector(length=count, dtype=wp.float32),
    array2d_f=wp.array2d(dtype=wp.float32),
    array3d_f=wp.array3d(dtype=wp.float32),
    array2d_i=wp.array2d(dtype=wp.int32),
    array3d_i=wp.array3d(dtype=wp.int32),
)

F3 = wp.array3d(dtype=wp.float32)
I3 = wp.array3d(dtype=wp.int32)
F2 = wp.array2d(dtype=wp.float32)
I2 = wp.array2d(dtype=wp.int32)


class WarpBackend(Backend):
    name = "warp"

    def __init__(self, device: str = "cpu"):
        wp.init()
        if device.startswith("cuda") and not wp.is_cuda_available():
            raise BackendUnavailableError(f"backend 'warp' has no CUDA device here (asked for {device!r}); "
                                          "devices: " + ", ".join(str(d) for d in wp.get_devices()))
        try:
            self._device = wp.get_device(device)
        except (RuntimeError, ValueError) as error:
            raise BackendUnavailableError(f"backend 'warp': no device {device!r} ({error})") from error
        self.device = str(self._device)
        self.dtype = np.float32
        self.ops = OPS
        self._kernels = {}

    def from_numpy(self, array, integer=False):
        return wp.array(np.ascontiguousarray(array, dtype=np.int32 if integer else np.float32), device=self._device)

    def to_numpy(self, array):
        return array.numpy()

    def assign(self, array, values):
        array.assign(np.ascontiguousarray(values, dtype=array.numpy().dtype if array.device.is_cpu else np.float32))

    def synchronize(self):
        wp.synchronize_device(self._device)

    def _build(self, samples: int):
        if samples in self._kernels:
            return self._kernels[samples]
        cell_contact, cell_leave_rut = self.bodies(samples)
        sums, count = L.SUM_COUNT, L.CONTRIBUTION_COUNT

        @wp.kernel(module="unique", enable_backward=False)
        def contact_kernel(cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                           sinkage_max: F3, displaced: F3, wheel: F2, window: I2, out: F2):
            w, jj, ii = wp.tid()
            c = cell_contact(w, jj, ii, cell_size, height_initial, soil_index, soil_table, height, sinkage_max,
                             displaced, wheel, window)
            for q in range(sums):
                wp.atomic_add(out, w, q, c[q])
            for q in range(sums, count):
                wp.atomic_max(out, w, q, c[q])

        @wp.kernel(module="unique", enable_backward=False)
        def rut_kernel(cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                       sinkage_max: F3, pressure_max: F3, recovery: F3, displaced: F3, wheel: F2, window: I2,
                       height_out: F3, sinkage_max_out: F3, pressure_max_out: F3, recovery_out: F3,
                       displaced_out: F3):
            w, jj, ii = wp.tid()
            cell_leave_rut(w, jj, ii, cell_size, height_initial, soil_index, soil_table, height, sinkage_max,
                           pressure_max, recovery, displaced, wheel, window, height_out, sinkage_max_out,
                           pressure_max_out, recovery_out, displaced_out)

        self._kernels[samples] = (contact_kernel, rut_kernel)
        return self._kernels[samples]

    def contact(self, arguments: LaunchArguments, samples: int) -> np.ndarray:
        contact_kernel, _ = self._build(samples)
        a = arguments
        out = self.from_numpy(_reduction_start(a.window_shape[0]))
        wp.launch(contact_kernel, dim=a.window_shape, device=self._device,
                  inputs=[float(a.cell_size), a.height_initial, a.soil_index, a.soil_table, a.height, a.sinkage_max,
                          a.displaced, a.wheel, a.window], outputs=[out])
        return out.numpy().astype(float)

    def leave_rut(self, arguments: LaunchArguments, out: LaunchArguments, samples: int) -> None:
        _, rut_kernel = self._build(samples)
        a = arguments
        wp.launch(rut_kernel, dim=a.window_shape, device=self._device,
                  inputs=[float(a.cell_size), a.height_initial, a.soil_index, a.soil_table, a.height, a.sinkage_max,
                          a.pressure_max, a.recovery, a.displaced, a.wheel, a.window],
                  outputs=[out.height, out.sinkage_max, out.pressure_max, out.recovery, out.displaced])

    def pointwise(self, law, *arrays):
        if len(arrays) != POINTWISE_LAWS[law]:
            raise ValueError(f"{law} takes {POINTWISE_LAWS[law]} arrays")
        inputs = [self.from_numpy(np.asarray(a, dtype=np.float32).reshape(-1)) for a in arrays]
        result = wp.map(getattr(self.laws, law), *inputs, device=self._device)
        return result.numpy().astype(float).reshape(np.shape(arrays[0]))
