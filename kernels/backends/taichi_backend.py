"""The Taichi backend: float32 ndarrays on ``cpu`` or ``cuda``. Taichi's runtime is process-global, so it is
initialised once, explicitly, with float32 to match Warp; asking for another device afterwards is an error."""


import types

import numpy as np

from terrasim.errors import BackendUnavailableError
from terrasim.kernels import layout as L
from terrasim.kernels.backends.base import POINTWISE_LAWS, Backend, LaunchArguments, reduction_start as _reduction_start

try:
    import taichi as ti
except ImportError as error:  # pragma: no cover - taichi is a required dependency on Python <= 3.12
    raise BackendUnavailableError(f"backend 'taichi' is not installed ({error}); pip install taichi "
                                  "(wheels exist for Python 3.8-3.12)") from error

_initialised_arch = None  # "cpu" or "cuda" once ti.init has run


def initialise(device: str) -> None:
    """ti.init once per process, float32, on ``cpu`` or ``cuda``."""
    global _initialised_arch
    arch = "cuda" if device.startswith("cuda") else "cpu"
    if _initialised_arch is not None:
        if _initialised_arch != arch:
            raise BackendUnavailableError(f"backend 'taichi' is already running on {_initialised_arch} in this process; "
                                          f"it cannot also run on {arch} (Taichi's runtime is process-global)")
        return
    if arch == "cuda":
        ti.init(arch=ti.cuda, default_fp=ti.f32, default_ip=ti.i32, offline_cache=True, log_level=ti.WARN)
        if ti.lang.impl.current_cfg().arch != ti.cuda:
            raise BackendUnavailableError("backend 'taichi' found no CUDA device here (it fell back to the CPU)")
    else:
        ti.init(arch=ti.cpu, default_fp=ti.f32, default_ip=ti.i32, offline_cache=True, log_level=ti.WARN)
    _initialised_arch = arch


@ti.func
def _real(index):
    return ti.cast(index, ti.f32)


OPS = types.SimpleNamespace(
    func=ti.func,
    where=ti.select,
    min=ti.min,
    max=ti.max,
    abs=ti.abs,
    sqrt=ti.sqrt,
    sin=ti.sin,
    cos=ti.cos,
    asin=ti.asin,
    acos=ti.acos,
    exp=ti.exp,
    pow=ti.pow,
    real=_real,
    vector_type=lambda count: ti.types.vector(count, ti.f32),
    array2d_f=ti.types.ndarray(dtype=ti.f32, ndim=2),
    array3d_f=ti.types.ndarray(dtype=ti.f32, ndim=3),
    array2d_i=ti.types.ndarray(dtype=ti.i32, ndim=2),
    array3d_i=ti.types.ndarray(dtype=ti.i32, ndim=3),
)

F3 = ti.types.ndarray(dtype=ti.f32, ndim=3)
I3 = ti.types.ndarray(dtype=ti.i32, ndim=3)
F2 = ti.types.ndarray(dtype=ti.f32, ndim=2)
I2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
F1 = ti.types.ndarray(dtype=ti.f32, ndim=1)


@ti.kernel
def _map1(law: ti.template(), a: F1, out: F1):
    for k in a:
        out[k] = law(a[k])


@ti.kernel
def _map2(law: ti.template(), a: F1, b: F1, out: F1):
    for k in a:
        out[k] = law(a[k], b[k])


@ti.kernel
def _map3(law: ti.template(), a: F1, b: F1, c: F1, out: F1):
    for k in a:
        out[k] = law(a[k], b[k], c[k])


@ti.kernel
def _map4(law: ti.template(), a: F1, b: F1, c: F1, d: F1, out: F1):
    for k in a:
        out[k] = law(a[k], b[k], c[k], d[k])


@ti.kernel
def _map5(law: ti.template(), a: F1, b: F1, c: F1, d: F1, e: F1, out: F1):
    for k in a:
        out[k] = law(a[k], b[k], c[k], d[k], e[k])


@ti.kernel
def _map6(law: ti.template(), a: F1, b: F1, c: F1, d: F1, e: F1, f: F1, out: F1):
    for k in a:
        out[k] = law(a[k], b[k], c[k], d[k], e[k], f[k])


_MAPS = {1: _map1, 2: _map2, 3: _map3, 4: _map4, 5: _map5, 6: _map6}


class TaichiBackend(Backend):
    name = "taichi"

    def __init__(self, device: str = "cpu"):
        initialise(device)
        self.device = "cuda" if device.startswith("cuda") else "cpu"
        self.dtype = np.float32
        self.ops = OPS
        self._kernels = {}

    def from_numpy(self, array, integer=False):
        array = np.ascontiguousarray(array, dtype=np.int32 if integer else np.float32)
        result = ti.ndarray(dtype=ti.i32 if integer else ti.f32, shape=array.shape)
        result.from_numpy(array)
        return result

    def to_numpy(self, array):
        return array.to_numpy()

    def assign(self, array, values):
        array.from_numpy(np.ascontiguousarray(values, dtype=np.float32))

    def synchronize(self):
        ti.sync()

    def _build(self, samples: int):
        if samples in self._kernels:
            return self._kernels[samples]
        cell_contact, cell_leave_rut = self.bodies(samples)
        sums, count = L.SUM_COUNT, L.CONTRIBUTION_COUNT

        @ti.kernel
        def contact_kernel(cell_size: ti.f32, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                           sinkage_max: F3, displaced: F3, wheel: F2, window: I2, out: F2, count_y: ti.i32,
                           count_x: ti.i32):
            for w, jj, ii in ti.ndrange(out.shape[0], count_y, count_x):
                c = cell_contact(w, jj, ii, cell_size, height_initial, soil_index, soil_table, height, sinkage_max,
                                 displaced, wheel, window)
                for q in ti.static(range(sums)):
                    out[w, q] += c[q]
                for q in ti.static(range(sums, count)):
                    ti.atomic_max(out[w, q], c[q])

        @ti.kernel
        def rut_kernel(cell_size: ti.f32, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                       sinkage_max: F3, pressure_max: F3, recovery: F3, displaced: F3, wheel: F2, window: I2,
                       height_out: F3, sinkage_max_out: F3, pressure_max_out: F3, recovery_out: F3,
                       displaced_out: F3, worlds: ti.i32, count_y: ti.i32, count_x: ti.i32):
            for w, jj, ii in ti.ndrange(worlds, count_y, count_x):
                cell_leave_rut(w, jj, ii, cell_size, height_initial, soil_index, soil_table, height, sinkage_max,
                               pressure_max, recovery, displaced, wheel, window, height_out, sinkage_max_out,
                               pressure_max_out, recovery_out, displaced_out)

        self._kernels[samples] = (contact_kernel, rut_kernel)
        return self._kernels[samples]

    def contact(self, arguments: LaunchArguments, samples: int) -> np.ndarray:
        contact_kernel, _ = self._build(samples)
        a = arguments
        worlds, count_y, count_x = a.window_shape
        out = self.from_numpy(_reduction_start(worlds))
        contact_kernel(float(a.cell_size), a.height_initial, a.soil_index, a.soil_table, a.height, a.sinkage_max,
                       a.displaced, a.wheel, a.window, out, count_y, count_x)
        return out.to_numpy().astype(float)

    def leave_rut(self, arguments: LaunchArguments, out: LaunchArguments, samples: int) -> None:
        _, rut_kernel = self._build(samples)
        a = arguments
        worlds, count_y, count_x = a.window_shape
        rut_kernel(float(a.cell_size), a.height_initial, a.soil_index, a.soil_table, a.height, a.sinkage_max,
                   a.pressure_max, a.recovery, a.displaced, a.wheel, a.window, out.height, out.sinkage_max,
                   out.pressure_max, out.recovery, out.displaced, worlds, count_y, count_x)

    def pointwise(self, law, *arrays):
        arity = POINTWISE_LAWS[law]
        if len(arrays) != arity:
            raise ValueError(f"{law} takes {arity} arrays")
        inputs = [self.from_numpy(np.asarray(a, dtype=np.float32).reshape(-1)) for a in arrays]
        out = self.zeros(inputs[0].shape)
        _MAPS[arity](getattr(self.laws, law), *inputs, out)
        return out.to_numpy().astype(float).reshape(np.shape(arrays[0]))
