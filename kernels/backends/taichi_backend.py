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
from terrasim.kernels.backends.base import Backend, LaunchArguments, math_ops
from terrasim.kernels.backends.base import reduction_start as _reduction_start
from terrasim.kernels.backends.multisection import DeviceSolver
from terrasim.kernels.backends.polynomial_atan2 import make_atan2
from terrasim.kernels.backends.taichi_fast_math import fast_ops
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
def _world_row(w, count):
    # w % count, with the division only where it is needed: all worlds share one row (count 1), or each has its own
    # (w < count); a multisection candidate beyond the first reads its world's row. The shells call it once per
    # thread (``world_of``); when it ran per cell, the branches made the stress evaluation and the soil update
    # 1.17-1.18x faster on an H200 than the modulo.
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


F3 = ti.types.ndarray(dtype=ti.f32, ndim=3)
I3 = ti.types.ndarray(dtype=ti.i32, ndim=3)
F2 = ti.types.ndarray(dtype=ti.f32, ndim=2)
I2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
F1 = ti.types.ndarray(dtype=ti.f32, ndim=1)


OPS = types.SimpleNamespace(
    func=ti.func, branches=True, where=ti.select, real=_real, world_row=_world_row, **math_ops(ti),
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


@ti.kernel
def _map7(law: ti.template(), a: F1, b: F1, c: F1, d: F1, e: F1, f: F1, g: F1, out: F1):
    for k in a:
        out[k] = law(a[k], b[k], c[k], d[k], e[k], f[k], g[k])


_MAPS = {1: _map1, 2: _map2, 3: _map3, 4: _map4, 5: _map5, 6: _map6, 7: _map7}


@ti.kernel
def _coded5(law: ti.template(), code: F1, a: F1, b: F1, c: F1, d: F1, out: F1):
    for k in a:
        out[k] = law(ti.cast(code[k], ti.i32), a[k], b[k], c[k], d[k])


@ti.kernel
def _coded6(law: ti.template(), code: F1, a: F1, b: F1, c: F1, d: F1, e: F1, out: F1):
    for k in a:
        out[k] = law(ti.cast(code[k], ti.i32), a[k], b[k], c[k], d[k], e[k])


_CODED_MAPS = {5: _coded5, 6: _coded6}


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
        """The shells for ``samples`` sub-cells, built once: contact and fused contact + rut (each folding its
        reduction's shares in the same call), rut, and the passes ``_solve_kernel`` strings together."""
        if samples in self._kernels:
            return self._kernels[samples]
        bodies = self.bodies(samples)
        world_of, wheel_of, cell_column = bodies.world, bodies.wheel, bodies.column
        contribution, cell_leave_rut = bodies.contribution, bodies.leave_rut
        sums, count = L.SUM_COUNT, L.CONTRIBUTION_COUNT
        start_values = [0.0] * sums + [L.NO_SURFACE] * (count - sums)

        @ti.func
        def combine(acc: ti.template(), c):
            """Fold one cell's contribution into a row's: sums add, maxima take the larger."""
            for q in ti.static(range(sums)):
                acc[q] += c[q]
            for q in ti.static(range(sums, count)):
                acc[q] = ti.max(acc[q], c[q])

        @ti.func
        def store_part(acc, w, slot, partial: F3):
            # the lane's share in a slot of its own: ``finish_pass`` folds the slots in a fixed order, so a solve
            # gives the same bits every time (float atomics would add in whatever order the threads finish)
            for q in ti.static(range(count)):
                partial[w, slot, q] = acc[q]

        # The passes are ti.funcs whose loop is the kernel's outermost: a kernel that calls several runs them as
        # parallel tasks one after the other, queued by Taichi's runtime in one call from Python (~70 us each).
        @ti.func
        def finish_pass(partial: F3, out: F2):
            """Fold the shares in slot order into ``out`` (written over whatever it held)."""
            for w, q in ti.ndrange(out.shape[0], count):
                value = ti.select(q < sums, 0.0, L.NO_SURFACE)
                for slot in range(partial.shape[1]):
                    if q < sums:
                        value += partial[w, slot, q]
                    else:
                        value = ti.max(value, partial[w, slot, q])
                out[w, q] = value

        @ti.func
        def contact_pass(cell_size: ti.f32, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                         sinkage_max: F3, displaced: F3, wheel: F2, window: I2, partial: F3, count_y: ti.i32,
                         count_x: ti.i32, lanes: ti.i32):
            # one thread per (world, window row, lane): the lane's cells of the row, interleaved
            for w, jj, lane in ti.ndrange(partial.shape[0], count_y, lanes):
                world = world_of(w, height_initial, soil_index, soil_table, height, height, window)
                tyre = wheel_of(w, wheel)
                acc = ti.Vector(start_values, dt=ti.f32)
                for step in range((count_x - lane + lanes - 1) // lanes):  # Taichi's range takes no step
                    ii = lane + step * lanes
                    column = cell_column(world, tyre, jj, ii, cell_size, height_initial, soil_index, soil_table,
                                         height, sinkage_max, displaced)
                    combine(acc, contribution(column, tyre, cell_size))
                store_part(acc, w, jj * lanes + lane, partial)

        @ti.kernel
        def contact_kernel(cell_size: ti.f32, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                           sinkage_max: F3, displaced: F3, wheel: F2, window: I2, partial: F3, count_y: ti.i32,
                           count_x: ti.i32, lanes: ti.i32, out: F2):
            contact_pass(cell_size, height_initial, soil_index, soil_table, height, sinkage_max, displaced, wheel,
                         window, partial, count_y, count_x, lanes)
            finish_pass(partial, out)

        @ti.kernel
        def rut_kernel(cell_size: ti.f32, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                       sinkage_max: F3, pressure_max: F3, recovery: F3, displaced: F3, wheel: F2, window: I2,
                       height_out: F3, sinkage_max_out: F3, pressure_max_out: F3, recovery_out: F3,
                       displaced_out: F3, worlds: ti.i32, count_y: ti.i32, count_x: ti.i32):
            # a thread per cell, its world's rows looked up per cell: given the fused pass's row lanes instead (the
            # lookups once per thread) it ran 0.70x as fast on an H100 (issue 8, stop 19)
            for w, jj, ii in ti.ndrange(worlds, count_y, count_x):
                world = world_of(w, height_initial, soil_index, soil_table, height, height_out, window)
                tyre = wheel_of(w, wheel)
                column = cell_column(world, tyre, jj, ii, cell_size, height_initial, soil_index, soil_table, height,
                                     sinkage_max, displaced)
                cell_leave_rut(column, world, tyre, jj, ii, cell_size, height_initial, pressure_max, recovery,
                               height_out, sinkage_max_out, pressure_max_out, recovery_out, displaced_out)

        @ti.kernel
        def fused_kernel(cell_size: ti.f32, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                         sinkage_max: F3, pressure_max: F3, recovery: F3, displaced: F3, wheel: F2, window: I2,
                         partial: F3, height_out: F3, sinkage_max_out: F3, pressure_max_out: F3, recovery_out: F3,
                         displaced_out: F3, count_y: ti.i32, count_x: ti.i32, lanes: ti.i32, out: F2):
            # Stress evaluation, reduction and soil update in one pass over the cells.
            for w, jj, lane in ti.ndrange(partial.shape[0], count_y, lanes):
                world = world_of(w, height_initial, soil_index, soil_table, height, height_out, window)
                tyre = wheel_of(w, wheel)
                acc = ti.Vector(start_values, dt=ti.f32)
                for step in range((count_x - lane + lanes - 1) // lanes):
                    ii = lane + step * lanes
                    # the column's loads and powers once, for the guard, the stress evaluation and the soil update
                    column = cell_column(world, tyre, jj, ii, cell_size, height_initial, soil_index, soil_table,
                                         height, sinkage_max, displaced)
                    combine(acc, contribution(column, tyre, cell_size))
                    cell_leave_rut(column, world, tyre, jj, ii, cell_size, height_initial, pressure_max, recovery,
                                   height_out, sinkage_max_out, pressure_max_out, recovery_out, displaced_out)
                store_part(acc, w, jj * lanes + lane, partial)
            finish_pass(partial, out)

        self._kernels[samples] = types.SimpleNamespace(contact=contact_kernel, rut=rut_kernel, fused=fused_kernel,
                                                       contact_pass=contact_pass, finish_pass=finish_pass)
        return self._kernels[samples]

    def solve(self, samples: int, candidates: int, rounds: int):
        """The multisection solve (``multisection``) as few kernel calls: ``rounds`` of (stress evaluation, fold,
        section round), then the stress evaluation at the answer. Up to UNROLLED_ROUNDS rounds (a GPU's many
        candidates) are one call; more (bisection) are one call per round. Returns a function of
        ``_solve_kernel``'s arguments less ``last``."""
        unrolled = rounds if rounds <= UNROLLED_ROUNDS else 0
        kernel = self._solve_kernel(samples, candidates, unrolled)
        contact = self.kernels(samples).contact

        def solve(*arguments):
            if unrolled:
                kernel(*arguments, 0)
                return
            for index in range(rounds):
                kernel(*arguments, int(index == rounds - 1))
            contact(*arguments[:14])  # the contact kernel's arguments, then ``out``

        return solve

    def _solve_kernel(self, samples: int, candidates: int, unrolled: int):
        """``unrolled`` rounds and the final stress evaluation in one kernel, or (0) one round, ``last`` flagging
        the final one; built once per (samples, K, unrolled)."""
        key = ("solve", samples, candidates, unrolled)
        if key in self._kernels:
            return self._kernels[key]
        passes = self.kernels(samples)
        contact_pass, finish_pass = passes.contact_pass, passes.finish_pass
        section_round = make_section_round(self.ops, self.resultants, candidates)

        @ti.func
        def section_pass(out: F2, wheel: F2, bracket: F2, angle_code: ti.i32, balance_code: ti.i32, last: ti.i32):
            for w in range(bracket.shape[0]):
                section_round(w, out, wheel, bracket, angle_code, balance_code, last)

        @ti.kernel
        def solve_kernel(cell_size: ti.f32, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                         sinkage_max: F3, displaced: F3, wheel: F2, window: I2, partial: F3, count_y: ti.i32,
                         count_x: ti.i32, lanes: ti.i32, out: F2, bracket: F2, angle_code: ti.i32,
                         balance_code: ti.i32, last: ti.i32):
            for r in ti.static(range(unrolled + 1 if unrolled else 1)):
                contact_pass(cell_size, height_initial, soil_index, soil_table, height, sinkage_max, displaced,
                             wheel, window, partial, count_y, count_x, lanes)
                finish_pass(partial, out)
                if ti.static(not unrolled):
                    section_pass(out, wheel, bracket, angle_code, balance_code, last)
                elif ti.static(r < unrolled):
                    section_pass(out, wheel, bracket, angle_code, balance_code, ti.static(int(r == unrolled - 1)))

        self._kernels[key] = solve_kernel
        return solve_kernel

    def _lanes(self, a: LaunchArguments, fewest: int) -> int:
        """Threads that share a window row: ``fewest`` (the schedule's ``lanes_*``), more where a small problem (one
        wheel: ~40 rows) would leave the GPU idle, up to about ``spread_threads`` threads in all while each lane
        keeps ROW_PART_MIN cells or more (0: no spreading)."""
        worlds, count_y, count_x = a.window_shape
        spread = self.schedule.spread_threads
        if not spread:
            return fewest
        most = max(-(-count_x // ROW_PART_MIN), 1)
        return max(min(max(-(-spread // (worlds * count_y)), fewest), most, count_x), 1)

    def _partial(self, a: LaunchArguments, lanes: int):
        """The slots of a reduction's shares: (worlds, rows x lanes, fields), kept per shape."""
        worlds, count_y, _ = a.window_shape
        shape = (worlds, count_y * lanes, L.CONTRIBUTION_COUNT)
        partial = self._partials.get(shape)
        if partial is None:
            partial = self._partials[shape] = ti.ndarray(dtype=ti.f32, shape=shape)
        return partial

    def launch_contact(self, a: LaunchArguments, samples: int, out) -> None:
        _, count_y, count_x = a.window_shape
        kernels, lanes = self.kernels(samples), self._lanes(a, self.schedule.lanes_contact)
        partial = self._partial(a, lanes)
        kernels.contact(float(a.cell_size), a.height_initial, a.soil_index, a.soil_table, a.height, a.sinkage_max,
                        a.displaced, a.wheel, a.window, partial, count_y, count_x, lanes, out)

    def contact(self, arguments: LaunchArguments, samples: int) -> np.ndarray:
        out = self.from_numpy(_reduction_start(arguments.window_shape[0]))
        self.launch_contact(arguments, samples, out)
        return out.to_numpy().astype(float)

    def leave_rut(self, arguments: LaunchArguments, out: LaunchArguments, samples: int) -> None:
        a = arguments
        worlds, count_y, count_x = a.window_shape
        self.kernels(samples).rut(float(a.cell_size), a.height_initial, a.soil_index, a.soil_table, a.height,
                                  a.sinkage_max, a.pressure_max, a.recovery, a.displaced, a.wheel, a.window,
                                  out.height, out.sinkage_max, out.pressure_max, out.recovery, out.displaced,
                                  worlds, count_y, count_x)

    def contact_and_leave_rut(self, arguments: LaunchArguments, out: LaunchArguments, samples: int) -> np.ndarray:
        sums = self.from_numpy(_reduction_start(arguments.window_shape[0]))
        self.launch_fused(arguments, out, samples, sums)
        return sums.to_numpy().astype(float)

    def launch_fused(self, a: LaunchArguments, out: LaunchArguments, samples: int, sums) -> None:
        _, count_y, count_x = a.window_shape
        kernels, lanes = self.kernels(samples), self._lanes(a, self.schedule.lanes_fused)
        partial = self._partial(a, lanes)
        kernels.fused(float(a.cell_size), a.height_initial, a.soil_index, a.soil_table, a.height, a.sinkage_max,
                      a.pressure_max, a.recovery, a.displaced, a.wheel, a.window, partial, out.height, out.sinkage_max,
                      out.pressure_max, out.recovery, out.displaced, count_y, count_x, lanes, sums)

    def pointwise(self, law, *arrays):
        arity = self.pointwise_arity(law, arrays)
        inputs = [self.from_numpy(np.asarray(a, dtype=np.float32).reshape(-1)) for a in arrays]
        out = self.zeros(inputs[0].shape)
        function = self.pointwise_function(law)
        if law in ("force_angle", "vertical_residual"):  # the reading code arrives as a float
            _CODED_MAPS[arity](function, *inputs, out)
        else:
            _MAPS[arity](function, *inputs, out)
        return out.to_numpy().astype(float).reshape(np.shape(arrays[0]))


class TaichiDeviceSolver(DeviceSolver):
    """The multisection solve (``multisection``) as few kernel calls (``TaichiBackend.solve``): Taichi has no graphs,
    but queues a kernel's passes itself, so a GPU's short solve costs the host one launch instead of three a round."""

    def _run(self, rounds: int, upload) -> None:
        backend, a = self.backend, self.arguments
        _, count_y, count_x = a.window_shape
        lanes = backend._lanes(a, backend.schedule.lanes_contact)
        backend.solve(self.samples, self.candidates, rounds)(
            float(a.cell_size), a.height_initial, a.soil_index, a.soil_table, a.height, a.sinkage_max, a.displaced,
            a.wheel, a.window, backend._partial(a, lanes), count_y, count_x, lanes, self.out, self.bracket,
            *self.codes)
