"""The Taichi backend: float32 ndarrays on ``cpu`` or ``cuda``. Taichi's runtime is process-global, so it is
initialised once, explicitly, with float32 to match Warp; asking for another device afterwards is an error.

Reductions go by rows: each (world, window row) is shared by a few threads, its lanes, lane t taking the row's
cells t, t + lanes, ...; each accumulates its share in registers and writes it to a slot of its own, folded in slot
order by a second pass of the same kernel (no atomics: the same solve gives the same bits). The CPU runs one lane
per row. Cells ``cell_may_touch`` rules out skip the stress evaluation. The on-device wheel solve (multisection) is
one kernel call for a GPU's few rounds, its passes queued by Taichi's runtime (Taichi has no graphs). On CUDA, pow and
sqrt are built from cheaper parts than libdevice's (``taichi_fast_math``), which Taichi calls whatever ``fast_math``
says.
"""


import functools
import types

import numpy as np

from terrasim.errors import BackendUnavailableError
from terrasim.kernels import layout as L
from terrasim.kernels.backends.base import Backend, WheelBatch, math_ops
from terrasim.kernels.backends.base import reduction_start as _reduction_start
from terrasim.kernels.backends.multisection import DeviceSolver
from terrasim.kernels.backends.polynomial_atan2 import make_atan2
from terrasim.kernels.backends.taichi_fast_math import fast_ops
from terrasim.kernels.backends.taichi_kernels import F1, F2, F3, I2, I3, cell_kernels, solve_kernel
from terrasim.kernels.physics.section import make_section_round
from terrasim.kernels.schedule import TaichiSchedule

try:
    import taichi as ti
except ImportError as error:  # pragma: no cover - taichi is a required dependency on Python <= 3.12
    raise BackendUnavailableError(f"backend 'taichi' is not installed ({error}); pip install taichi "
                                  "(wheels exist for Python 3.8-3.12)") from error

# A small problem is spread over the schedule's ``spread_threads``, a row's lanes taking at least ROW_PART_MIN cells
# each; a large batch runs ``lanes_contact`` lanes per row in the stress evaluation and ``lanes_fused`` in the fused
# pass. With one lane per row a warp's 32 threads read 32 rows (32 cache lines a load) but agree on which cells the
# rim presses (the band in contact runs across the rows); interleaved lanes read neighbouring cells of a row, and 8
# of them fill a 32-byte sector. The fused pass also stores 5 fields a cell, and its loads and stores are what the
# profile shows it waiting on (issue 8).
ROW_PART_MIN = 4
# A wheel solve of up to this many multisection rounds (a GPU's small batch: 7) is one kernel, its passes queued by
# Taichi's runtime; a longer one (bisection) launches a kernel per round, compiled once for any number of rounds.
UNROLLED_ROUNDS = 8

_initialised_arch = None  # "cpu" or "cuda" once ti.init has run


def initialise(device: str) -> None:
    """ti.init once per process, float32, on ``cpu`` or ``cuda``."""
    global _initialised_arch
    arch = "cuda" if device.startswith("cuda") else "cpu"
    if _initialised_arch is not None:
        if _initialised_arch != arch:
            raise BackendUnavailableError(f"backend 'taichi' is already running on {_initialised_arch} in this "
                                          f"process; it cannot also run on {arch} (Taichi's runtime is process-global)")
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


@ti.func
def _floor_index(x):
    return ti.cast(ti.floor(x), ti.i32)


@ti.func
def _world_row(w, count):
    # w % count, with the division only where it is needed: all worlds share one row (count 1), or each has its own
    # (w < count); a multisection candidate beyond the first reads its world's row
    row = 0
    if count > 1:
        row = w
        if w >= count:
            row = w % count
    return row


@ti.func
def _grid_load(array: ti.template(), row, j, i, plane):
    return array[row, j, i]


@ti.func
def _grid_store(array: ti.template(), row, j, i, plane, value):
    array[row, j, i] = value


@ti.func
def _table_entry(table: ti.template(), row, item, column):
    return table[row, item, column]


OPS = types.SimpleNamespace(
    func=ti.func, branches=True, where=ti.select, real=_real, floor_index=_floor_index, world_row=_world_row,
    **math_ops(ti),
    load=_grid_load, load_index=_grid_load, store=_grid_store, table=_table_entry,
    atan2=make_atan2(ti.func, ti.select, ti.abs, ti.min, ti.max),  # (as Warp's: see the module)
    vector_type=lambda count: ti.types.vector(count, ti.f32),
    index_vector_type=lambda count: ti.types.vector(count, ti.i32),
    array1d_f=F1, array2d_f=F2, array3d_f=F3, array2d_i=I2, array3d_i=I3,
)


@functools.cache
def cuda_ops(fast_names: frozenset[str]) -> types.SimpleNamespace:
    """The CUDA shell's ``ops``: cheaper pow, sqrt, ... in place of libdevice's for ``fast_names``
    (``taichi_fast_math``). The CPU keeps ``OPS``, LLVM's own math."""
    return types.SimpleNamespace(**{**vars(OPS), **fast_ops(fast_names)})


class TaichiBackend(Backend):
    name = "taichi"

    def __init__(self, device: str = "cpu", schedule: TaichiSchedule | None = None):
        self.schedule = TaichiSchedule.default_for(device) if schedule is None else schedule
        self.schedule.check_device(device)
        initialise(device)
        self.device = "cuda" if device.startswith("cuda") else "cpu"
        self.dtype = np.float32
        self.ops = cuda_ops(frozenset(self.schedule.fast_math)) if self.device == "cuda" else OPS
        self._kernels = {}
        self._partials = {}  # shape -> the slots of a reduction's shares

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

    @property
    def device_solver(self):
        return TaichiDeviceSolver

    def device_name(self) -> str:
        return "taichi " + self.device

    def device_memory(self) -> float | None:
        from terrasim.kernels.memory import cuda_memory

        return cuda_memory(0) if self.device == "cuda" else None  # Taichi runs on the first visible GPU

    def kernels(self, samples: int):
        """The cell kernels for ``samples`` sub-cells (``taichi_kernels.cell_kernels``), built once."""
        if samples not in self._kernels:
            self._kernels[samples] = cell_kernels(self.bodies(samples))
        return self._kernels[samples]

    def _solve_kernel(self, samples: int, candidates: int, unrolled: int):
        """``taichi_kernels.solve_kernel`` for (samples, K, unrolled), built once."""
        key = ("solve", samples, candidates, unrolled)
        if key not in self._kernels:
            self._kernels[key] = solve_kernel(self.kernels(samples).row_shares,
                                              make_section_round(self.ops, self.resultants, candidates), unrolled)
        return self._kernels[key]

    def _lanes(self, wheels: WheelBatch, fewest: int) -> int:
        """Threads that share a window row: ``fewest`` (the schedule's ``lanes_*``), more where a small problem (one
        wheel: ~40 rows) would leave the GPU idle, up to about ``spread_threads`` threads in all while each lane
        keeps ROW_PART_MIN cells or more (0: no spreading)."""
        worlds, count_y, count_x = wheels.shape
        spread = self.schedule.spread_threads
        if not spread:
            return fewest
        most = max(-(-count_x // ROW_PART_MIN), 1)
        return max(min(max(-(-spread // (worlds * count_y)), fewest), most, count_x), 1)

    def _walk(self, wheels: WheelBatch, fewest: int) -> list:
        """A row reduction's control after the wheel table and window: the window's size, its lanes, and the slots of
        its shares, (worlds, rows x lanes, fields), kept per shape."""
        worlds, count_y, count_x = wheels.shape
        lanes = self._lanes(wheels, fewest)
        shape = (worlds, count_y * lanes, L.CONTRIBUTION_COUNT)
        if shape not in self._partials:
            self._partials[shape] = ti.ndarray(dtype=ti.f32, shape=shape)
        return [count_y, count_x, lanes, self._partials[shape]]

    # --- the launches: (model, state, wheels) -------------------------------------------------------------------
    def launch_contact(self, model, state, wheels: WheelBatch, sums_out) -> None:
        """The stress evaluation of every window cell, its resultants folded into the device array ``sums_out``."""
        *control, partial = self._walk(wheels, self.schedule.lanes_contact)
        self.kernels(wheels.samples).contact(*_model(model), *_state(state), wheels.table, wheels.window, *control,
                                             partial, sums_out)

    def contact(self, model, state, wheels: WheelBatch) -> np.ndarray:
        sums = self.from_numpy(_reduction_start(wheels.worlds))
        self.launch_contact(model, state, wheels, sums)
        return sums.to_numpy().astype(float)

    def leave_rut(self, model, state_in, state_out, wheels: WheelBatch) -> None:
        self.kernels(wheels.samples).rut(*_model(model), *_state(state_in, rut=True), wheels.table, wheels.window,
                                         *wheels.shape[1:], *_state(state_out, rut=True))

    def contact_and_leave_rut(self, model, state_in, state_out, wheels: WheelBatch) -> np.ndarray:
        sums = self.from_numpy(_reduction_start(wheels.worlds))
        self.launch_fused(model, state_in, state_out, wheels, sums)
        return sums.to_numpy().astype(float)

    def launch_fused(self, model, state_in, state_out, wheels: WheelBatch, sums_out) -> None:
        """The stress evaluation and the soil update in one pass."""
        *control, partial = self._walk(wheels, self.schedule.lanes_fused)
        self.kernels(wheels.samples).fused(*_model(model), *_state(state_in, rut=True), wheels.table, wheels.window,
                                           *control, *_state(state_out, rut=True), partial, sums_out)

    def solve(self, model, state, wheels: WheelBatch, bracket, codes, candidates: int, rounds: int, sums_out):
        """The multisection solve (``multisection``) as few kernel calls: ``rounds`` of (stress evaluation, fold,
        section round), then the stress evaluation at the answer. Up to UNROLLED_ROUNDS rounds (a GPU's many
        candidates) are one call; more (bisection) are one call per round."""
        unrolled = rounds if rounds <= UNROLLED_ROUNDS else 0
        kernel = self._solve_kernel(wheels.samples, candidates, unrolled)
        *control, partial = self._walk(wheels, self.schedule.lanes_contact)
        head = [*_model(model), *_state(state), wheels.window, *control, *codes]
        if unrolled:  # (its rounds know which is the last)
            kernel(*head, 0, wheels.table, bracket, partial, sums_out)
            return
        for index in range(rounds):
            kernel(*head, int(index == rounds - 1), wheels.table, bracket, partial, sums_out)
        self.launch_contact(model, state, wheels, sums_out)


def _model(model) -> list:
    """A ``TerrainModel`` as the cell kernels take it: its cell size, initial height, soil index and soil table."""
    return [float(model.cell_size), model.height_initial, model.soil_index, model.soil_table]


def _state(state, rut: bool = False) -> list:
    """A ``TerrainState``'s grids as the cell kernels take them: all five for the soil update (``rut``), else the
    three the stress evaluation reads."""
    if rut:
        return [state.height, state.sinkage_max, state.pressure_max, state.recovery, state.displaced]
    return [state.height, state.sinkage_max, state.displaced]


class TaichiDeviceSolver(DeviceSolver):
    """The multisection solve (``multisection``) as few kernel calls (``TaichiBackend.solve``): Taichi has no graphs,
    but queues a kernel's passes itself, so a GPU's short solve costs the host one launch instead of three a round."""

    def _run(self, rounds: int) -> None:
        self.backend.solve(self.model, self.state, self.wheels, self.bracket, self.codes, self.candidates, rounds,
                           self.out)
