"""The NVIDIA Warp backend (the default): float32 arrays on ``cpu`` or ``cuda:N``; shells of a few lines each.

Reductions are warp-level: each warp of a block reduces its share of a world's window by shuffles and writes one
value per warp, folded in a fixed order by a second launch (no atomics: the same solve gives the same bits). On the
CPU a block is one thread looping over its cells; on CUDA a small problem takes small shares, so that it still
spreads over the SMs. Cells ``cell_may_touch`` rules out skip the stress evaluation.
A wheel solve runs entirely on the device (``WarpDeviceSolver``, multisection), captured once as a CUDA graph.
"""

import collections
import functools
import math
import types

import numpy as np

from terrasim.errors import BackendUnavailableError
from terrasim.kernels import layout as L
from terrasim.kernels.backends.base import RESULTANT_FUNCTIONS, Backend, LaunchArguments
from terrasim.kernels.backends.multisection import DeviceSolver
from terrasim.kernels.backends.polynomial_atan2 import make_atan2
from terrasim.kernels.physics.laws import make_laws
from terrasim.kernels.physics.wheel_contact import make_wheel_contact
from terrasim.kernels.physics.section import make_section_round
from terrasim.kernels.schedule import WARP_LANES, WarpSchedule

try:
    import warp as wp
except ImportError as error:  # pragma: no cover - warp-lang is a required dependency
    raise BackendUnavailableError(f"backend 'warp' is not installed ({error}); pip install warp-lang") from error

wp.config.log_level = wp.LOG_WARNING  # no start-up banner or module-load lines in the user's output

# A small problem (one wheel: ~4000 cells) is spread to about this many blocks per SM, down to one cell per thread,
# instead of 2048 cells a block on two SMs; a large batch fills the GPU with whole blocks either way.
BLOCKS_PER_SM = 8
# How a block's threads walk a window (``cell_at``): the schedule's walk, as the kernels' code for it
WALK_CODES = {"rows": 0, "columns": 1, "band": -1}


def kernel_options(schedule: WarpSchedule) -> dict:
    """The cell kernels' module options under ``schedule``: CUDA's fast intrinsics (the CPU is never affected) and
    line info for a profiler's source view."""
    return {"fast_math": schedule.fast_math, "lineinfo": schedule.lineinfo, "default_grid_stride": True}


_INDEX = {name: L.CONTRIBUTION_FIELDS.index(name) for name in L.CONTRIBUTION_FIELDS}


@wp.func
def _real(index: int) -> float:
    return float(index)


@wp.func
def _divide(n: int, d: int):
    """(n // d, n % d) for n >= 0 and d >= 1, without an integer division (a software routine of about 25
    instructions on a GPU, per cell): the quotient of a float reciprocal, off by at most a few, then corrected
    exactly."""
    q = int(float(n) / float(d))
    r = n - q * d
    while r >= d:
        q += 1
        r -= d
    while r < 0:
        q -= 1
        r += d
    return q, r


@wp.func
def _step_along_rows(jj: int, ii: int, step: int, count_x: int):
    """(row, column) ``step`` cells on in a row-by-row walk of rows ``count_x`` long: a thread's next cell, a step
    of a block's threads on, without ``_divide`` (a wrap a row: one or two for a window, whose rows are about a
    block long; two or three for a box ~26 columns wide in blocks of 64)."""
    column = ii + step
    row = jj
    while column >= count_x:
        column -= count_x
        row += 1
    return row, column


@wp.func
def _world_row(w: int, count: int) -> int:
    # w % count once per thread (``world_of``): an array is either shared by all worlds (count 1: row 0) or holds a
    # row per world (w < count: row w), so the division (``_divide``) is only the fallback of any other count. The
    # branches are the block's (w is): five divisions a thread cost the soil update 30 of its 366 warp instructions
    # per 32 cells (Nsight Compute, H200, stop 30). (When it ran per cell, branching around a division, as Taichi's
    # ``_world_row`` does, it took the fused pass from 173 to 211 registers and 1.33e10 to 9.0e9 cells/s, H200.)
    row = w
    if count == 1:
        row = 0
    elif w >= count:
        quotient, remainder = _divide(w, count)
        row = remainder
    return row


# A warp's 32 lanes reduced by CUDA's warp intrinsics: five shuffle steps a float (a lane's total in lane 0, added
# in a fixed order, so the same bits every run), one REDUX an integer minimum (sm_80 on; shuffles before). They
# replace Warp's tile reductions, which stage a block's values through shared memory with barriers: the split soil
# update's box (four ``tile_min``) took 42 of its 408 warp instructions per 32 cells, the reductions' shares 14 of the
# boxed stress evaluation's 234 (Nsight Compute, H200, stop 30). Every lane of the warp must take part (the blocks
# are whole warps on CUDA: ``WarpSchedule.check_device``); on the CPU a block is one thread, its own total.
def _warp_steps(step: str) -> str:
    return "".join(f"    {step.format(offset=offset)}\n" for offset in (16, 8, 4, 2, 1))


@wp.func_native("#if defined(__CUDA_ARCH__)\n" + _warp_steps("value += __shfl_xor_sync(0xffffffffu, value, {offset});")
                + "#endif\nreturn value;")
def _warp_sum(value: float) -> float:
    ...


@wp.func_native("#if defined(__CUDA_ARCH__)\n"
                + _warp_steps("value = fmaxf(value, __shfl_xor_sync(0xffffffffu, value, {offset}));")
                + "#endif\nreturn value;")
def _warp_max(value: float) -> float:
    ...


@wp.func_native("#if defined(__CUDA_ARCH__) && __CUDA_ARCH__ >= 800\nreturn __reduce_min_sync(0xffffffffu, value);\n"
                "#elif defined(__CUDA_ARCH__)\n"
                + _warp_steps("value = min(value, __shfl_xor_sync(0xffffffffu, value, {offset}));")
                + "#endif\nreturn value;")
def _warp_min(value: int) -> int:
    ...



@wp.func
def _warps_per_block() -> int:
    """A block's warps, each with a reduction slot of its own (one on the CPU, whose blocks are one thread); the
    host's twin sizes the partials in ``_tiled_launch``."""
    return wp.max(wp.block_dim() // WARP_LANES, 1)


@wp.func
def _warp_slot(block: int, lane: int) -> int:
    """The reduction slot of the warp that ``lane`` of ``block`` belongs to: a block's warps each write their own."""
    return block * _warps_per_block() + lane // WARP_LANES


# A grid array's element (row, j, i) at its flat offset, in unsigned 32 bits: the row's start (row times the cells of
# a row, the same for all of a thread's cells: hoisted, one register a grid) plus the cell's offset in the row
# (``cell_index``'s ``plane``, worked out once for all the grids), widened once as the address is formed. Warp's
# general 3-D index widens and multiplies every index by a 64-bit stride and wraps negative ones, about ten integer
# instructions a load, a fifth of the soil update's; 64-bit row starts cost a register pair a grid (fused pass: 167
# registers against 128). The grids are contiguous (``TerrainModel`` / ``TerrainState`` allocate them) and the row
# and the cell are clamped to them; ``_contiguous_grids`` checks both, and the 2**32-cell limit. The tape sees no
# adjoint here: no gradient is taken with respect to the grids, only the wheel and soil tables
# (``contact_jacobian``), which keep Warp's own indexing.
_GRID_OFFSET = "(unsigned int)row * (unsigned int)(a.shape[1] * a.shape[2]) + (unsigned int)plane"


@wp.func_native(f"return a.data[{_GRID_OFFSET}];")
def _grid_load(a: wp.array3d(dtype=wp.float32), row: int, j: int, i: int, plane: int) -> float:
    ...


@wp.func_native(f"return a.data[{_GRID_OFFSET}];")
def _grid_load_index(a: wp.array3d(dtype=wp.int32), row: int, j: int, i: int, plane: int) -> int:
    ...


@wp.func_native(f"a.data[{_GRID_OFFSET}] = value;")
def _grid_store(a: wp.array3d(dtype=wp.float32), row: int, j: int, i: int, plane: int, value: float):
    ...


# A soil table's entry (row, soil, column) at its flat offset, the column's stride the constant SOIL_COLUMNS: a
# cell's constants then load at fixed offsets from one address, not each through its own 64-bit index arithmetic
# (about two instructions a constant, fourteen a cell). The table is contiguous, (rows, soils, SOIL_COLUMNS)
# (``_contiguous_grids`` checks it) and its indices lie in it (``make_terrain`` checks the soil map). The tape
# reads it through ``_table_entry_indexed``, which has an adjoint (``contact_jacobian`` differentiates the table).
@wp.func_native(f"return (a.data + (size_t)(((unsigned int)row * (unsigned int)a.shape[1] + (unsigned int)item) * "
                f"{L.SOIL_COLUMNS}u))[column];")
def _table_entry(a: wp.array3d(dtype=wp.float32), row: int, item: int, column: int) -> float:
    ...


@wp.func
def _table_entry_indexed(a: wp.array3d(dtype=wp.float32), row: int, item: int, column: int) -> float:
    return a[row, item, column]


@wp.func
def cell_at(k: int, count_y: int, count_x: int, strip: int, lo: int, hi: int):
    """(row jj, column ii) of a window's k-th cell when a block's threads walk the window (``walk_*``): in
    strips of ``strip`` columns, each strip row by row (1: the column walk; the window's length: the row walk), or
    (strip < 0) the band walk: the columns [lo, hi) in contact (``contact_columns``) row by row, then those before
    them, then those after."""
    jj = int(0)
    ii = int(0)
    if strip < 0:
        # the part k lies in: its first cell, width and first column (selects: the lanes of a warp agree but at a
        # part's end)
        band = (hi - lo) * count_y
        after = band + lo * count_y
        start = wp.where(k < band, 0, wp.where(k < after, band, after))
        width = wp.where(k < band, hi - lo, wp.where(k < after, lo, count_x - hi))
        row, rest = _divide(k - start, width)
        jj = row
        ii = wp.where(k < band, lo, wp.where(k < after, 0, hi)) + rest
    elif strip == 1:  # the column walk
        column, row = _divide(k, count_y)
        jj = row
        ii = column
    elif strip < count_x:
        s, r = _divide(k, strip * count_y)
        strips_full = count_x // strip  # the thread's (the compiler hoists it)
        width = wp.where(s < strips_full, strip, count_x - strips_full * strip)
        row, rest = _divide(r, width)
        jj = row
        ii = s * strip + rest
    else:  # the row walk
        row, column = _divide(k, count_x)
        jj = row
        ii = column
    return jj, ii


# The soil update issues the next cell's grid loads before this cell's work and stores; the fused pass does not.
PREFETCH_RUT, PREFETCH_FUSED = True, False


def block_shares(worlds: int, cells: int, block_dim: int, most: int, sm_count: int | None) -> tuple[int, int]:
    """(window cells per block, blocks per world) for ``worlds`` windows of ``cells`` cells: up to ``most`` cells a
    block of ``block_dim`` threads, fewer (down to one per thread) where the worlds alone would leave a GPU of
    ``sm_count`` SMs idle. On the CPU (``sm_count`` None) a block is one thread: the largest share. An empty batch
    (no world) gets the GPU's share of one world: its launch has no thread and is skipped."""
    cells_per_block = most
    if sm_count is not None:
        blocks_per_world = -(-BLOCKS_PER_SM * sm_count // max(worlds, 1))
        cells_per_block = min(max(-(-cells // blocks_per_world), block_dim), most)
    return cells_per_block, -(-cells // cells_per_block)


# A box no cell has entered (``_boxes_for``): each of its four bounds grows by a min (see ``box_with``).
BOX_EMPTY = 1 << 29

OPS = types.SimpleNamespace(
    func=wp.func,
    branches=True,
    load=_grid_load,
    load_index=_grid_load_index,
    store=_grid_store,
    table=_table_entry,
    where=wp.where,
    min=wp.min,
    max=wp.max,
    abs=wp.abs,
    sqrt=wp.sqrt,
    sin=wp.sin,
    cos=wp.cos,
    asin=wp.asin,
    acos=wp.acos,
    atan2=make_atan2(wp.func, wp.where, wp.abs, wp.min, wp.max),  # (CUDA's atan2f divides in IEEE: see the module)
    exp=wp.exp,
    pow=wp.pow,
    real=_real,
    world_row=_world_row,
    vector_type=lambda count: wp.types.vector(length=count, dtype=wp.float32),
    index_vector_type=lambda count: wp.types.vector(length=count, dtype=wp.int32),
    array1d_f=wp.array(dtype=wp.float32),
    array2d_f=wp.array2d(dtype=wp.float32),
    array3d_f=wp.array3d(dtype=wp.float32),
    array2d_i=wp.array2d(dtype=wp.int32),
    array3d_i=wp.array3d(dtype=wp.int32),
)

# The tape's ops: the soil table through Warp's own indexing, whose adjoint the table's gradients need
OPS_TAPE = types.SimpleNamespace(**{**vars(OPS), "table": _table_entry_indexed})

F1 = wp.array(dtype=wp.float32)
F3 = wp.array3d(dtype=wp.float32)
I3 = wp.array3d(dtype=wp.int32)
F2 = wp.array2d(dtype=wp.float32)
I2 = wp.array2d(dtype=wp.int32)


class WarpBackend(Backend):
    name = "warp"

    def __init__(self, device: str = "cpu", schedule: WarpSchedule | None = None):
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
        self._launches = collections.OrderedDict()  # recorded launches, the latest last (``_launch``)
        self._partials = {}  # (worlds, slots) -> the per-warp shares of a reduction
        self._sums = {}  # worlds -> the resultants of a call waited on at once (``_sums_for``)
        self.schedule = WarpSchedule.default_for(self.device) if schedule is None else schedule
        self.schedule.check_device(self.device)
        self._boxes = {}  # worlds -> the split fused pass's boxes (``_boxes_for``)

    @property
    def device_solver(self):
        return WarpDeviceSolver

    def device_name(self) -> str:
        return self._device.name

    def device_memory(self) -> float | None:
        return float(self._device.total_memory) if self._device.is_cuda else None

    def from_numpy(self, array, integer=False):
        return wp.array(np.ascontiguousarray(array, dtype=np.int32 if integer else np.float32), device=self._device)

    def to_numpy(self, array):
        return array.numpy()

    def assign(self, array, values):
        array.assign(np.ascontiguousarray(values, dtype=np.int32 if array.dtype == wp.int32 else np.float32))

    def synchronize(self):
        wp.synchronize_device(self._device)

    def kernels(self, samples: int):
        """The shells for ``samples`` sub-cells under this backend's schedule (``cell_kernels``)."""
        return cell_kernels(self.schedule, samples)

    def section_kernel(self, candidates: int):
        """One multisection round per world (``physics/section.py``), built once per candidate count."""
        key = ("section", candidates)
        if key not in self._kernels:
            section_round = make_section_round(self.ops, self.resultants, candidates)

            @wp.kernel(module="unique", enable_backward=False, module_options=kernel_options(self.schedule))
            def section_kernel(out: F2, wheel: F2, bracket: F2, angle_code: int, balance_code: int, last: int):
                section_round(wp.tid(), out, wheel, bracket, angle_code, balance_code, last)

            self._kernels[key] = section_kernel
        return self._kernels[key]

    def _blocks(self, a: LaunchArguments, block_dim: int, most: int) -> tuple[int, int]:
        """``block_shares`` of this launch's windows on this device."""
        worlds, count_y, count_x = a.window_shape
        sm_count = self._device.sm_count if self._device.is_cuda else None
        return block_shares(worlds, count_y * count_x, block_dim, most, sm_count)

    def _tiled_launch(self, kernels, kernel, a: LaunchArguments, inputs: list, sums, outputs: list,
                      walk: str, threads: str, most: int | None = None, boxes=None) -> None:
        """A block-reduced launch over each world's window, (worlds, blocks per world) blocks of
        ``block_dim_<threads>`` threads sharing at most ``most`` cells (``cells_per_block``), each warp's share into a
        slot of its own
        (block-major, warp-minor), then folded into ``sums`` in slot order, the fold emptying ``boxes`` where given.
        ``walk`` names the kernel's walk (``walk_<walk>``)."""
        worlds, count_y, count_x = a.window_shape
        strip = WALK_CODES[getattr(self.schedule, f"walk_{walk}")]
        strip = count_x if strip == 0 else strip
        block_dim = getattr(self.schedule, f"block_dim_{threads}")
        cells_per_block, blocks = self._blocks(a, block_dim, most or self.schedule.cells_per_block)
        slots = blocks * max(block_dim // WARP_LANES, 1)  # a slot a warp (``reduce_block``, ``_warps_per_block``)
        partial = self._partials.get((worlds, slots))
        if partial is None:  # kept: a captured graph reuses it, and allocation cannot happen inside a capture
            partial = self._partials[(worlds, slots)] = wp.zeros((worlds, slots, L.CONTRIBUTION_COUNT),
                                                                 dtype=wp.float32, device=self._device)
        self._launch(kernel, (worlds, blocks), inputs + [count_y, count_x, cells_per_block, strip, partial] + outputs,
                     block_dim=block_dim)
        self._finish(kernels, partial, sums, boxes)

    def _finish(self, kernels, partial, sums, boxes=None) -> None:
        """The fold of the reductions' shares into ``sums``; it empties ``boxes`` too, where given."""
        empty = boxes is not None
        self._launch(kernels.finish, (partial.shape[0], L.CONTRIBUTION_COUNT),
                     [partial, sums, boxes if empty else self._boxes_for(1), int(empty)])

    def _launch(self, kernel, dim: tuple, arguments: list, *, block_dim: int | None = None) -> None:
        """``wp.launch`` of ``kernel`` (``wp.launch_tiled`` where ``block_dim`` is given) on the device's stream,
        replayed from a recorded launch where one of the same kernel, shape and arguments was recorded
        (the schedule's ``launch_cache``; 0: a plain launch each time)."""
        options = {"dim": dim, "inputs": arguments, "device": self._device}
        launcher = wp.launch if block_dim is None else functools.partial(wp.launch_tiled, block_dim=block_dim)
        kept = self.schedule.launch_cache
        arguments_key = _arguments_key(arguments) if kept else None
        if arguments_key is None:  # nothing kept, or an argument the key cannot stand for
            launcher(kernel, **options)
            return
        key = (kernel, dim, block_dim, arguments_key)
        launch = self._launches.get(key)
        if launch is None:
            launch = launcher(kernel, **options, record_cmd=True)
            # (None: a launch of no thread, which Warp skips; a deterministic-mode launch needs its arguments)
            if type(launch) is not wp.Launch:
                if launch is not None:
                    launch.launch()
                return
            # Kept without its arguments (a plain launch keeps them only for Warp's APIC capture, and takes None):
            # the key is all that the launch packed, so it stands for any arrays of that key, and holds none alive.
            launch.fwd_args = None
            self._launches[key] = launch
            while len(self._launches) > kept:  # the least recently used first
                self._launches.popitem(last=False)
        else:
            self._launches.move_to_end(key)
        launch.launch()

    def _state_inputs(self, a: LaunchArguments, *, rut: bool):
        grids = [a.height_initial, a.soil_index, a.height, a.sinkage_max, a.displaced]
        _contiguous_grids(grids + ([a.pressure_max, a.recovery] if rut else []) + [a.soil_table])
        if a.soil_table.shape[2] != L.SOIL_COLUMNS:  # _table_entry's stride
            raise ValueError(f"a soil table of shape {a.soil_table.shape}; the cell kernels take (rows, soils, "
                             f"{L.SOIL_COLUMNS})")
        head = [float(a.cell_size), a.height_initial, a.soil_index, a.soil_table, a.height, a.sinkage_max]
        return head + ([a.pressure_max, a.recovery] if rut else []) + [a.displaced, a.wheel, a.window]

    def launch_contact(self, a: LaunchArguments, samples: int, out) -> None:
        kernels = self.kernels(samples)
        self._tiled_launch(kernels, kernels.contact, a, self._state_inputs(a, rut=False), out, [], "contact",
                           "contact")

    def contact(self, arguments: LaunchArguments, samples: int) -> np.ndarray:
        out = self._sums_for(arguments.window_shape[0])
        self.launch_contact(arguments, samples, out)
        return out.numpy().astype(float)

    def _sums_for(self, worlds: int):
        """The worlds' resultants for a call that copies them to the host at once (``contact``), kept between calls
        as the partials, so the fold's launch repeats and replays. Never initialised: the fold (``finish_kernel``)
        writes every entry, its start values (``reduction_start``) included, so there is nothing to upload."""
        if worlds not in self._sums:
            self._sums[worlds] = wp.empty((worlds, L.CONTRIBUTION_COUNT), dtype=wp.float32, device=self._device)
        return self._sums[worlds]

    def leave_rut(self, arguments: LaunchArguments, out: LaunchArguments, samples: int) -> None:
        self._launch_rut(self.kernels(samples).rut, arguments, out, self._boxes_for(1), "rut")

    def _launch_rut(self, kernel, a: LaunchArguments, out: LaunchArguments, boxes, threads: str) -> None:
        worlds, count_y, count_x = a.window_shape
        block_dim = getattr(self.schedule, f"block_dim_{threads}")
        cells_per_block, blocks = self._blocks(a, block_dim, self.schedule.cells_per_block_rut)
        self._launch(kernel, (worlds, blocks), self._state_inputs(a, rut=True) + _state_outputs(out) + [
            count_y, count_x, cells_per_block, boxes], block_dim=block_dim)

    def _boxes_for(self, worlds: int):
        """The split fused pass's boxes, one row of four bounds a world (``box_with``), kept between launches as
        the partials, and empty (``BOX_EMPTY``) between passes: each split pass empties them after its last read.
        The plain soil update takes one it never touches."""
        if worlds not in self._boxes:
            boxes = self._boxes[worlds] = wp.empty((worlds, 4), dtype=wp.int32, device=self._device)
            boxes.fill_(BOX_EMPTY)
        return self._boxes[worlds]

    def contact_and_leave_rut(self, arguments: LaunchArguments, out: LaunchArguments, samples: int) -> np.ndarray:
        sums = self._sums_for(arguments.window_shape[0])
        self.launch_fused(arguments, out, samples, sums)
        return sums.numpy().astype(float)

    def launch_fused(self, a: LaunchArguments, out: LaunchArguments, samples: int, sums) -> None:
        kernels = self.kernels(samples)
        if _writes_what_it_reads(a, out):
            # An update in place: the stress evaluation first, then the soil update, which reads only the cell it
            # writes. (The fused pass's band walk reads the axle's column once per thread, which another block may
            # have written by then, and the split's second launch would read the state the first one wrote.)
            self.launch_contact(a, samples, sums)
            self.leave_rut(a, out, samples)
        elif self.schedule.splits(math.prod(a.window_shape)):
            self._launch_split(kernels, a, out, sums)
        else:
            self._tiled_launch(kernels, kernels.fused, a, self._state_inputs(a, rut=True), sums, _state_outputs(out),
                               "fused", "fused")

    def _launch_split(self, kernels, a: LaunchArguments, out: LaunchArguments, sums) -> None:
        """The split fused pass (``split_fused``): the soil update, which bounds each world's boxes, then the stress
        evaluation of the boxes' cells, then the fold, which empties the boxes behind the launches (ahead of them the
        device would sit idle for the next launch's host latency; a pass cut short leaves a box too large, never too
        small, as the bounds grow by minima, so it stays correct)."""
        boxes = self._boxes_for(a.window_shape[0])
        self._launch_rut(kernels.bounding_rut, a, out, boxes, "split")
        self._tiled_launch(kernels, kernels.boxed, a, self._state_inputs(a, rut=False), sums, [boxes], "fused",
                           "split", self.schedule.cells_per_block_boxed, boxes)

    # --- gradients (Warp's tape) ---------------------------------------------------------------------------------
    def _gradient_kernels(self, samples: int):
        key = ("gradient", samples)
        if key not in self._kernels:
            cell_contact = make_wheel_contact(OPS_TAPE, make_laws(OPS_TAPE), samples).contact_at
            sums, top = L.SUM_COUNT, _INDEX["pressure_max"]

            @wp.func
            def at_top(value: float, top_value: float) -> float:
                # 1 for a cell that carries the window's largest pressure (to float32 rounding), else 0
                return wp.where(top_value > 0.0, wp.where(value >= top_value * (1.0 - 1e-6), 1.0, 0.0), 0.0)

            @wp.kernel(module="unique", enable_backward=False)
            def tie_kernel(cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                           sinkage_max: F3, displaced: F3, wheel: F2, window: I2, count_x: int, top_value: F1,
                           ties: F1):
                w, k = wp.tid()
                c = cell_contact(w, k // count_x, k % count_x, cell_size, height_initial, soil_index, soil_table,
                                 height, sinkage_max, displaced, wheel, window)
                wp.atomic_add(ties, w, at_top(c[top], top_value[w]))

            @wp.kernel(module="unique")
            def gradient_kernel(cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                                sinkage_max: F3, displaced: F3, wheel: F2, window: I2, count_x: int, top_value: F1,
                                ties: F1, out: F2):
                # One thread per cell, plain atomic sums: differentiable by the tape. The largest pressure enters
                # as the mean of the cells that carry it, so its adjoint flows to them (the max itself has none).
                w, k = wp.tid()
                c = cell_contact(w, k // count_x, k % count_x, cell_size, height_initial, soil_index, soil_table,
                                 height, sinkage_max, displaced, wheel, window)
                for q in range(sums):
                    wp.atomic_add(out, w, q, c[q])
                wp.atomic_add(out, w, sums, at_top(c[top], top_value[w]) * c[top] / wp.max(ties[w], 1.0))

            self._kernels[key] = (tie_kernel, gradient_kernel)
        return self._kernels[key]

    def contact_jacobian(self, a: LaunchArguments, samples: int, pressure_max: np.ndarray):
        """d(resultant)/d(wheel table column) and d(resultant)/d(soil constant) per world, by the tape.

        Resultants: the sums of ``layout.SUM_FIELDS`` and then the largest pressure (``pressure_max``, the forward
        pass's maxima). Returns (wheel (worlds, SUM_COUNT + 1, WHEEL_COLUMNS), soil (worlds, SUM_COUNT + 1, soils,
        SOIL_COLUMNS)), float64.
        """
        tie_kernel, gradient_kernel = self._gradient_kernels(samples)
        worlds, ny, nx = a.window_shape
        fields = L.SUM_COUNT + 1
        device = self._device
        wheel = wp.array(a.wheel.numpy(), dtype=wp.float32, device=device, requires_grad=True)
        table = a.soil_table.numpy()
        soil = wp.array(np.ascontiguousarray(np.broadcast_to(table, (worlds, *table.shape[1:]))), dtype=wp.float32,
                        device=device, requires_grad=True)  # one copy per world: per-world gradients
        top = self.from_numpy(np.asarray(pressure_max, dtype=np.float32))
        ties = wp.zeros(worlds, dtype=wp.float32, device=device)
        head = [float(a.cell_size), a.height_initial, a.soil_index]
        tail = [a.height, a.sinkage_max, a.displaced]
        wp.launch(tie_kernel, dim=(worlds, ny * nx), device=device,
                  inputs=head + [soil] + tail + [wheel, a.window, nx, top], outputs=[ties])
        out = wp.zeros((worlds, fields), dtype=wp.float32, device=device, requires_grad=True)
        tape = wp.Tape()
        with tape:
            wp.launch(gradient_kernel, dim=(worlds, ny * nx), device=device,
                      inputs=head + [soil] + tail + [wheel, a.window, nx, top, ties], outputs=[out])
        wheel_grads = np.zeros((worlds, fields, L.WHEEL_COLUMNS))
        soil_grads = np.zeros((worlds, fields, *table.shape[1:]))
        for q in range(fields):
            seed = np.zeros((worlds, fields), dtype=np.float32)
            seed[:, q] = 1.0
            tape.backward(grads={out: wp.array(seed, device=device)})
            wheel_grads[:, q] = wheel.grad.numpy()
            soil_grads[:, q] = soil.grad.numpy()
            tape.zero()
        return wheel_grads, soil_grads

    def pointwise(self, law, *arrays):
        self.pointwise_arity(law, arrays)
        if law in RESULTANT_FUNCTIONS:
            return _resultant_map(self, law, arrays)
        inputs = [self.from_numpy(np.asarray(a, dtype=np.float32).reshape(-1)) for a in arrays]
        result = wp.map(self.pointwise_function(law), *inputs, device=self._device)
        return result.numpy().astype(float).reshape(np.shape(arrays[0]))


def _arguments_key(arguments: list) -> tuple | None:
    """What a launch packs of its arguments: an array's memory, shape, strides, type and gradient; a number's type and
    value (a float's bits, so 0.0 and -0.0 differ). Equal keys pack equal parameters, whichever array objects hold that
    memory now. None where an argument is of another kind (a struct, a vector), which the key does not stand for."""
    key = []
    for value in arguments:
        if isinstance(value, wp.array):
            key.append((value.ptr, value.shape, value.strides, value.dtype,
                        value.grad.ptr if value.grad is not None else None))
        elif isinstance(value, (float, np.floating)):
            key.append((type(value), float(value).hex()))
        elif isinstance(value, (int, np.integer)):
            key.append((type(value), int(value)))
        else:
            return None
    return tuple(key)


def _contiguous_grids(arrays) -> None:
    """The cell kernels address the grids at flat 32-bit offsets (``_grid_load``): each must be contiguous and hold
    fewer than 2**32 cells."""
    for array in arrays:
        if not array.is_contiguous:
            raise ValueError(f"a grid array of shape {array.shape} is not contiguous; the Warp cell kernels need "
                             "contiguous grids (copy it with .contiguous())")
        if array.size >= 2**32:
            raise ValueError(f"a grid array of shape {array.shape} holds {array.size} cells; the Warp cell kernels "
                             f"take fewer than 2**32 (split the worlds into batches)")


def _writes_what_it_reads(a: LaunchArguments, out: LaunchArguments) -> bool:
    """Whether the soil update of ``a`` would write into memory it reads (an update in place, or views that overlap):
    the grids' byte ranges, compared."""
    read = (a.height_initial, a.soil_index, a.height, a.sinkage_max, a.pressure_max, a.recovery, a.displaced)
    written = (out.height, out.sinkage_max, out.pressure_max, out.recovery, out.displaced)
    return any(w.ptr < r.ptr + r.capacity and r.ptr < w.ptr + w.capacity for w in written for r in read)


def _state_outputs(out: LaunchArguments) -> list:
    """The soil update's output grids, checked as its inputs are."""
    grids = [out.height, out.sinkage_max, out.pressure_max, out.recovery, out.displaced]
    _contiguous_grids(grids)
    return grids


def _resultant_map(backend: WarpBackend, law: str, arrays):
    """The wheel-level relations elementwise (their reading codes arrive as floats, cast to int here)."""
    key = ("resultants", law)
    if key not in backend._kernels:
        functions = backend.resultants

        @wp.kernel(module="unique", enable_backward=False)
        def entry_kernel(a: F1, b: F1, c: F1, out: F1):
            k = wp.tid()
            out[k] = functions.entry_angle(a[k], b[k], c[k])

        @wp.kernel(module="unique", enable_backward=False)
        def angle_kernel(code: F1, a: F1, b: F1, c: F1, d: F1, out: F1):
            k = wp.tid()
            out[k] = functions.force_angle(int(code[k]), a[k], b[k], c[k], d[k])

        @wp.kernel(module="unique", enable_backward=False)
        def balance_kernel(code: F1, a: F1, b: F1, c: F1, d: F1, e: F1, out: F1):
            k = wp.tid()
            out[k] = functions.vertical_residual(int(code[k]), a[k], b[k], c[k], d[k], e[k])

        backend._kernels[("resultants", "entry_angle")] = entry_kernel
        backend._kernels[("resultants", "force_angle")] = angle_kernel
        backend._kernels[("resultants", "vertical_residual")] = balance_kernel
    inputs = [backend.from_numpy(np.asarray(a, dtype=np.float32).reshape(-1)) for a in arrays]
    out = wp.zeros(inputs[0].shape, dtype=wp.float32, device=backend._device)
    wp.launch(backend._kernels[key], dim=inputs[0].shape, inputs=inputs, outputs=[out], device=backend._device)
    return out.numpy().astype(float).reshape(np.shape(arrays[0]))


@functools.cache
def warp_bodies(samples: int):
    """The per-cell bodies compiled for Warp with ``samples`` sub-cells, built once."""
    return make_wheel_contact(OPS, make_laws(OPS), samples)


@functools.cache
def cell_kernels(schedule: WarpSchedule, samples: int):
    """The shells for ``samples`` sub-cells under ``schedule``, built once: contact, rut, fused contact + rut, the
    split fused pass's two launches (``bounding_rut``, ``boxed``) and the fold of the reductions' shares
    (``finish``)."""
    # a walk's kernel holds only its own work: the band walk's estimate is compiled in where it is the walk
    band_contact, band_fused = schedule.walk_contact == "band", schedule.walk_fused == "band"
    prefetch_rut, prefetch_fused = PREFETCH_RUT, PREFETCH_FUSED
    options = kernel_options(schedule)
    bodies = warp_bodies(samples)
    world_of, wheel_of, cell_column = bodies.world, bodies.wheel, bodies.column
    cell_loads, column_of = bodies.loads, bodies.column_of
    contact_columns = bodies.contact_columns
    contribution, cell_leave_rut = bodies.contribution, bodies.leave_rut
    may_touch, no_contact = bodies.may_touch, bodies.no_contact
    Column = OPS.vector_type(L.COLUMN_COUNT)
    sums, count = L.SUM_COUNT, L.CONTRIBUTION_COUNT
    Contribution = OPS.vector_type(count)
    World, WheelRow = OPS.index_vector_type(L.WORLD_COUNT), OPS.vector_type(L.WHEEL_COLUMNS)

    @wp.func
    def reduce_block(acc: Contribution, w: int, block: int, lane: int, partial: F3):
        # each warp's share (``_warp_sum``, ``_warp_max``), written by its first lane to a slot of its own:
        # ``finish_kernel`` folds the slots in a fixed order, so a solve gives the same bits every time (float
        # atomics would add in whatever order the blocks finish)
        total = Contribution()
        for q in range(sums):
            total[q] = _warp_sum(acc[q])
        for q in range(sums, count):
            total[q] = _warp_max(acc[q])
        if lane % WARP_LANES == 0:
            slot = _warp_slot(block, lane)
            for q in range(count):
                partial[w, slot, q] = total[q]

    @wp.kernel(module="unique", enable_backward=False, module_options=options)
    def finish_kernel(partial: F3, out: F2, boxes: I2, empty_boxes: int):
        # the world's resultants, written over whatever ``out`` held; where ``empty_boxes``, the split pass's
        # boxes emptied after their last read (``_boxes_for``)
        w, q = wp.tid()
        if empty_boxes != 0 and q < 4:
            boxes[w, q] = BOX_EMPTY
        value = wp.where(q < sums, 0.0, L.NO_SURFACE)
        for slot in range(partial.shape[1]):
            if q < sums:
                value = value + partial[w, slot, q]
            else:
                value = wp.max(value, partial[w, slot, q])
        out[w, q] = value

    @wp.func
    def walk_columns(band: bool, world: World, tyre: WheelRow, cell_size: float, count_y: int, count_x: int,
                     height_initial: F3, soil_index: I3, soil_table: F3, height: F3, sinkage_max: F3,
                     displaced: F3):
        # the band walk's columns (``contact_columns``) where the kernel walks the band, else (0, 0); ``band`` is
        # the kernel's constant, so the other walks' kernels compile the estimate out
        lo = int(0)
        hi = int(0)
        if band:
            lo, hi = contact_columns(world, tyre, cell_size, count_y, count_x, height_initial, soil_index,
                                     soil_table, height, sinkage_max, displaced)
        return lo, hi

    @wp.func
    def fused_cell(acc: Contribution, column: Column, world: World, tyre: WheelRow, jj: int, ii: int,
                   cell_size: float, height_initial: F3, pressure_max: F3, recovery: F3, height_out: F3,
                   sinkage_max_out: F3, pressure_max_out: F3, recovery_out: F3,
                   displaced_out: F3) -> Contribution:
        # one cell of the fused pass, for both of its loops: its contribution folded into ``acc``, then its soil
        # update (the other order, the soil update first, measured 0.99x on an H100 and changed the sums' last
        # bits on CUDA: the compiler contracts the shared products into FMAs differently)
        acc = combine(acc, contribution(column, tyre, cell_size))
        cell_leave_rut(column, world, tyre, jj, ii, cell_size, height_initial, pressure_max, recovery,
                       height_out, sinkage_max_out, pressure_max_out, recovery_out, displaced_out)
        return acc

    @wp.func
    def start() -> Contribution:
        acc = Contribution()
        for q in range(sums, count):
            acc[q] = L.NO_SURFACE
        return acc

    @wp.func
    def combine(acc: Contribution, c: Contribution) -> Contribution:
        for q in range(sums):
            acc[q] = acc[q] + c[q]
        for q in range(sums, count):
            acc[q] = wp.max(acc[q], c[q])
        return acc

    @wp.kernel(module="unique", enable_backward=False, module_options=options,
               cuda_max_registers=schedule.max_registers_contact)
    def contact_kernel(cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                       sinkage_max: F3, displaced: F3, wheel: F2, window: I2, count_y: int, count_x: int,
                       cells_per_block: int, strip: int, partial: F3):
        w, block, lane = wp.tid()
        first = block * cells_per_block
        last = wp.min(first + cells_per_block, count_y * count_x)
        world = world_of(w, height_initial, soil_index, soil_table, height, height, window)
        tyre = wheel_of(w, wheel)
        lo, hi = walk_columns(band_contact, world, tyre, cell_size, count_y, count_x, height_initial, soil_index,
                              soil_table, height, sinkage_max, displaced)
        acc = start()
        k = first + lane
        while k < last:  # (a while loop: see the soil update's)
            jj, ii = cell_at(k, count_y, count_x, strip, lo, hi)
            column = cell_column(world, tyre, jj, ii, cell_size, height_initial, soil_index, soil_table, height,
                                 sinkage_max, displaced)
            acc = combine(acc, contribution(column, tyre, cell_size))
            k += wp.block_dim()
        reduce_block(acc, w, block, lane, partial)

    @wp.func
    def box_with(box: wp.vec4i, jj: int, ii: int) -> wp.vec4i:
        # a box of window cells as (first column, -last column, first row, -last row): all four bounds grow by
        # a min, so the blocks of a world merge theirs by atomic minima, in any order
        return wp.vec4i(wp.min(box[0], ii), wp.min(box[1], -ii), wp.min(box[2], jj), wp.min(box[3], -jj))

    @wp.func
    def merge_box(box: wp.vec4i, w: int, lane: int, boxes: I2):
        # the warp's box (``_warp_min`` a bound), merged into world w's by its first lane, one atomic minimum a
        # bound, where any of its cells entered it (most warps of a window lie clear of the contact)
        least = wp.vec4i(_warp_min(box[0]), _warp_min(box[1]), _warp_min(box[2]), _warp_min(box[3]))
        if lane % WARP_LANES == 0:
            if least[0] < BOX_EMPTY:
                for q in range(4):
                    wp.atomic_min(boxes, w, q, least[q])

    def rut_kernel_for(bound: bool):
        # the soil update; where ``bound``, it also grows world w's row of ``boxes`` (``box_with``) over the
        # cells ``cell_may_touch`` lets through (the split fused pass's first launch), else ``boxes`` is not
        # touched
        # (named apart, so a profiler's kernel filter tells the two launches apart)
        @wp.kernel(module="unique", enable_backward=False, module_options=options,
                   cuda_max_registers=schedule.max_registers_rut, name="bounding_rut_kernel" if bound else "rut_kernel")
        def rut_kernel(cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                       sinkage_max: F3, pressure_max: F3, recovery: F3, displaced: F3, wheel: F2, window: I2,
                       height_out: F3, sinkage_max_out: F3, pressure_max_out: F3, recovery_out: F3,
                       displaced_out: F3, count_y: int, count_x: int, cells_per_block: int, boxes: I2):
            # blocks as the fused pass's (consecutive threads on consecutive cells along x, a thread on several
            # cells of one world): the launch splits the thread index, in 64 bits, once per thread, not per cell
            w, block, lane = wp.tid()
            first = block * cells_per_block
            last = wp.min(first + cells_per_block, count_y * count_x)
            world = world_of(w, height_initial, soil_index, soil_table, height, height_out, window)
            tyre = wheel_of(w, wheel)
            box = wp.vec4i(BOX_EMPTY, BOX_EMPTY, BOX_EMPTY, BOX_EMPTY)
            # A thread's cells, a block's width apart, by ``_step_along_rows``; a while loop, not a range, whose
            # run-time step Warp tests for its sign at every trip. (A cell past the window's last row, the
            # prefetch's after a thread's last, reads the grids at the clamped cell: ``cell_index``.)
            stride = wp.block_dim()
            k = first + lane
            jj, ii = _divide(k, count_x)
            if prefetch_rut:  # the next cell's loads before this one's work (PREFETCH_RUT)
                loads, sid = cell_loads(world, jj, ii, height_initial, soil_index, height, sinkage_max, displaced)
                while k < last:
                    jj_next, ii_next = _step_along_rows(jj, ii, stride, count_x)
                    loads_next, sid_next = cell_loads(world, jj_next, ii_next, height_initial, soil_index, height,
                                                      sinkage_max, displaced)
                    column = column_of(world, tyre, jj, ii, loads, sid, cell_size, height_initial, soil_table)
                    cell_leave_rut(column, world, tyre, jj, ii, cell_size, height_initial, pressure_max, recovery,
                                   height_out, sinkage_max_out, pressure_max_out, recovery_out, displaced_out)
                    if bound:
                        if may_touch(column, tyre, cell_size) > 0.0:
                            box = box_with(box, jj, ii)
                    jj, ii, loads, sid = jj_next, ii_next, loads_next, sid_next
                    k += stride
            else:
                while k < last:
                    column = cell_column(world, tyre, jj, ii, cell_size, height_initial, soil_index, soil_table,
                                         height, sinkage_max, displaced)
                    cell_leave_rut(column, world, tyre, jj, ii, cell_size, height_initial, pressure_max, recovery,
                                   height_out, sinkage_max_out, pressure_max_out, recovery_out, displaced_out)
                    if bound:
                        if may_touch(column, tyre, cell_size) > 0.0:
                            box = box_with(box, jj, ii)
                    jj, ii = _step_along_rows(jj, ii, stride, count_x)
                    k += stride
            if bound:
                merge_box(box, w, lane, boxes)

        return rut_kernel

    rut_kernel, bounding_rut_kernel = rut_kernel_for(False), rut_kernel_for(True)

    @wp.kernel(module="unique", enable_backward=False, module_options=options,
               cuda_max_registers=schedule.max_registers_boxed)
    def boxed_kernel(cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                     sinkage_max: F3, displaced: F3, wheel: F2, window: I2, count_y: int, count_x: int,
                     cells_per_block: int, strip: int, partial: F3, boxes: I2):
        # The split fused pass's second launch: the stress evaluation and reduction of the cells in world w's
        # box, row by row, shared evenly among the world's blocks (the box is known on the device only; the
        # launch's shape, ``cells_per_block`` and ``strip`` are the window's, and only the block count is read)
        w, block, lane = wp.tid()
        first_x = boxes[w, 0]
        first_y = boxes[w, 2]
        width = wp.max(1 - boxes[w, 1] - first_x, 0)  # (an empty box: BOX_EMPTY both ways, no cell)
        cells = width * wp.max(1 - boxes[w, 3] - first_y, 0)
        blocks = partial.shape[1] // _warps_per_block()  # (its slots are a warp's)
        share = (cells + blocks - 1) // blocks
        first = block * share
        last = wp.min(first + share, cells)
        world = world_of(w, height_initial, soil_index, soil_table, height, height, window)
        tyre = wheel_of(w, wheel)
        # what the cells outside the box add (a pressure and slippage of 0 to the maxima, as in the one pass)
        acc = combine(start(), no_contact())
        stride = wp.block_dim()
        k = first + lane
        row, rest = _divide(k, wp.max(width, 1))
        while k < last:  # (as the soil update's walk)
            column = cell_column(world, tyre, first_y + row, first_x + rest, cell_size, height_initial,
                                 soil_index, soil_table, height, sinkage_max, displaced)
            acc = combine(acc, contribution(column, tyre, cell_size))
            row, rest = _step_along_rows(row, rest, stride, width)
            k += stride
        reduce_block(acc, w, block, lane, partial)

    @wp.kernel(module="unique", enable_backward=False, module_options=options,
               cuda_max_registers=schedule.max_registers_fused)
    def fused_kernel(cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3, height: F3,
                     sinkage_max: F3, pressure_max: F3, recovery: F3, displaced: F3, wheel: F2, window: I2,
                     count_y: int, count_x: int, cells_per_block: int, strip: int, partial: F3,
                     height_out: F3, sinkage_max_out: F3, pressure_max_out: F3, recovery_out: F3,
                     displaced_out: F3):
        # Stress evaluation, reduction and soil update in one pass over the cells.
        w, block, lane = wp.tid()
        first = block * cells_per_block
        last = wp.min(first + cells_per_block, count_y * count_x)
        world = world_of(w, height_initial, soil_index, soil_table, height, height_out, window)
        tyre = wheel_of(w, wheel)
        lo, hi = walk_columns(band_fused, world, tyre, cell_size, count_y, count_x, height_initial, soil_index,
                              soil_table, height, sinkage_max, displaced)
        acc = start()
        if prefetch_fused:  # the next cell's loads before this one's work (PREFETCH_FUSED)
            jj, ii = cell_at(wp.min(first + lane, last - 1), count_y, count_x, strip, lo, hi)
            loads, sid = cell_loads(world, jj, ii, height_initial, soil_index, height, sinkage_max, displaced)
            k = first + lane
            while k < last:  # (a while loop: see the soil update's)
                jj_next, ii_next = cell_at(wp.min(k + wp.block_dim(), last - 1), count_y, count_x, strip, lo, hi)
                loads_next, sid_next = cell_loads(world, jj_next, ii_next, height_initial, soil_index, height,
                                                  sinkage_max, displaced)
                # the column's powers once, for the guard, the stress evaluation and the soil update
                column = column_of(world, tyre, jj, ii, loads, sid, cell_size, height_initial, soil_table)
                acc = fused_cell(acc, column, world, tyre, jj, ii, cell_size, height_initial, pressure_max,
                                 recovery, height_out, sinkage_max_out, pressure_max_out, recovery_out,
                                 displaced_out)
                jj, ii, loads, sid = jj_next, ii_next, loads_next, sid_next
                k += wp.block_dim()
        else:
            k = first + lane
            while k < last:
                jj, ii = cell_at(k, count_y, count_x, strip, lo, hi)
                column = cell_column(world, tyre, jj, ii, cell_size, height_initial, soil_index, soil_table,
                                     height, sinkage_max, displaced)
                acc = fused_cell(acc, column, world, tyre, jj, ii, cell_size, height_initial, pressure_max,
                                 recovery, height_out, sinkage_max_out, pressure_max_out, recovery_out,
                                 displaced_out)
                k += wp.block_dim()
        reduce_block(acc, w, block, lane, partial)

    return types.SimpleNamespace(contact=contact_kernel, rut=rut_kernel, fused=fused_kernel,
                                 bounding_rut=bounding_rut_kernel, boxed=boxed_kernel, finish=finish_kernel)


class WarpDeviceSolver(DeviceSolver):
    """The multisection solve (``multisection``) with its rounds captured once as a CUDA graph (a plain launch loop
    on the CPU)."""

    def _launch_section(self, last: int) -> None:
        wp.launch(self.backend.section_kernel(self.candidates), dim=self.worlds, device=self.backend._device,
                  inputs=[self.out, self.arguments.wheel, self.bracket, *self.codes, last])

    def _run(self, rounds: int, upload) -> None:
        device = self.backend._device
        if not device.is_cuda:
            self._round_launches(rounds)
            return
        graphs = self.__dict__.setdefault("graphs", {})
        if rounds not in graphs:
            self._round_launches(rounds)  # loads the modules and allocates the reductions (capture cannot)
            upload()
            wp.capture_begin(device)
            try:
                self._round_launches(rounds)
            finally:
                graphs[rounds] = wp.capture_end(device)
        wp.capture_launch(graphs[rounds])
