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
import os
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

try:
    import warp as wp
except ImportError as error:  # pragma: no cover - warp-lang is a required dependency
    raise BackendUnavailableError(f"backend 'warp' is not installed ({error}); pip install warp-lang") from error

wp.config.log_level = wp.LOG_WARNING  # no start-up banner or module-load lines in the user's output

# The most window cells one block reduces (16 per thread at 128 threads), and its threads: each thread works out its
# world, wheel and band once and takes part in one warp reduction, so fewer, longer shares spend less on those
# (TERRASIM_WARP_CELLS_PER_BLOCK / _BLOCK_DIM set them, to time).
CELLS_PER_BLOCK = int(os.environ.get("TERRASIM_WARP_CELLS_PER_BLOCK", 2048))
# The soil update reduces nothing, so its share is only a matter of scheduling: on an H100 (one call, 77ff2c1),
# against 2048 cells, shares of 1024 ran it 1.06x as fast at 4096 worlds (1.09x dense), 512 1.13x (1.16x), 256 and
# 128 less (1.06x, 0.84x); the two reductions lost with shorter shares (cdc6a5f, 1024: stress evaluation 0.84x, fused
# pass 0.94x). Nsight Compute (stop 30, beside 512 in one call each) timed the split's soil update at 1024 cells 1.03x
# on an H200, but at 1024 and 2048 cells 0.94x and 0.83x on an H100. Any share gives the same bits.
# TERRASIM_WARP_CELLS_PER_BLOCK_RUT sets it.
CELLS_PER_BLOCK_RUT = int(os.environ.get("TERRASIM_WARP_CELLS_PER_BLOCK_RUT", 512))
# The split fused pass's stress evaluation walks a box of about a quarter of a window: its share is the window's, so
# 4096 is one block a world of the benchmarks' 103 x 37 windows. Nsight Compute (H100, stop 30) timed that launch at
# 162 against 174 us with 2048. TERRASIM_WARP_CELLS_PER_BLOCK_BOXED sets it.
CELLS_PER_BLOCK_BOXED = int(os.environ.get("TERRASIM_WARP_CELLS_PER_BLOCK_BOXED", 4096))
BLOCK_DIM = int(os.environ.get("TERRASIM_WARP_BLOCK_DIM", 128))
# Threads a block per launch: the stress evaluation ("contact", also the wheel solve's), the soil update ("rut"), the
# fused pass ("fused") and the split fused pass's two launches ("split"). Blocks of 64 against 128, each timed beside
# the other in one call (H200, stop 29): the stress evaluation 1.05x at 4096 worlds, 4096 wheel solves 1.07x, the
# split fused pass 1.18x dense and 1.04x at 4096 worlds (32: 1.08x there, 0.97x dense); all of a launch at 64 made
# the soil update 0.95x and the one fused pass 0.89x (H100). TERRASIM_WARP_BLOCK_DIM_<NAME> sets one.
BLOCK_DIMS = {name: int(os.environ.get(f"TERRASIM_WARP_BLOCK_DIM_{name.upper()}", default))
              for name, default in (("contact", 64), ("rut", BLOCK_DIM), ("fused", BLOCK_DIM), ("split", 64))}
# A small problem (one wheel: ~4000 cells) is spread to about this many blocks per SM, down to one cell per thread,
# instead of 2048 cells a block on two SMs; a large batch fills the GPU with whole blocks either way.
BLOCKS_PER_SM = 8
# CUDA's fast intrinsics (__powf, __expf, __sinf, approximate division and sqrt: a few ulp) in the cell kernels
# (Taichi's ``fast_math`` does not reach libdevice's functions: see ``taichi_fast_math``); TERRASIM_WARP_FAST_MATH=0
# turns them off (the CPU is never affected).
FAST_MATH = os.environ.get("TERRASIM_WARP_FAST_MATH", "1") != "0"
# TERRASIM_WARP_LINEINFO=1 compiles the cell kernels with line info, for a profiler's source view (``gpu_session.sh
# source``): the same machine code, each instruction tagged with its line of the generated CUDA.
# TERRASIM_WARP_GRID_STRIDE=0 compiles them as Warp's lean launches, without the grid-stride loop around a thread's
# body: ptxas (sm_90, ``python -m benchmarks ptx``) then gives 0.77x and 0.80x the instructions of the stress
# evaluation and the fused pass, but more registers and spills (the fused pass 48 bytes against 8), and on an H100
# (one call, 6eb9fb9) it ran slower everywhere: the fused pass 0.80x at 4096 worlds (0.717 against 0.571 ms), the soil
# update 0.88x, one wheel solve 0.59x (0.875 against 0.518 ms). So it stays off.
KERNEL_OPTIONS = {"fast_math": FAST_MATH, "lineinfo": os.environ.get("TERRASIM_WARP_LINEINFO", "0") == "1",
                  "default_grid_stride": os.environ.get("TERRASIM_WARP_GRID_STRIDE", "1") != "0"}
# How a block's threads walk a window on CUDA (``cell_at``): in strips of ``strip`` window columns, each strip row by
# row (strips as long as the window: the row walk; strips of 1: the column walk), or (-1) the band walk: the columns
# in contact first (``contact_columns``), then the rest, each part row by row. The cells in contact are a band across
# the window (~1/4 of its length): a warp whose 32 lanes run along x straddles its edges and runs the stress
# evaluation for all lanes (52 % of the warps at R/50, for 24 % of the cells); lanes down a column agree (26 %) but
# load from up to 32 cache lines, and the column walk slowed the fused pass (its soil update stores 5 fields a cell)
# 1.4-1.7x on an H100 (stop 17). The band walk keeps both: its rows of the band are whole sectors, and only the warps
# at a part's end mix cells in and out of contact. 0 means whole rows. TERRASIM_WARP_STRIP_CONTACT / _FUSED override
# them (``gpu_session.sh walks`` compares).
STRIP_CONTACT = int(os.environ.get("TERRASIM_WARP_STRIP_CONTACT", 1))
STRIP_FUSED = int(os.environ.get("TERRASIM_WARP_STRIP_FUSED", -1))
# Registers a thread may use in the stress evaluation, the fused pass and the soil update (CUDA's __maxnreg__): 128 for
# the two reductions and the split fused pass's boxed launch, so 16 warps fit an SM (4 blocks of 128 threads, 8 of 64;
# ptxas's own choice sways between 124 and 158 as the code around the cell loop changes; the fused pass spills 52 bytes
# at 128 since its reduction shuffles (8 before, stop 30), ``python -m benchmarks ptx``: the cap made it 1.06x faster on
# an H100; 96 and 80 spill 148 and 296 bytes and ran it 0.87x and 0.72x), and 72 for the soil update: 7 blocks an SM for
# the split fused pass's first launch, which took 76 uncapped and spilled 40 bytes at 64 (its box and guard; 80 uncapped
# and 8 bytes spilled at 72 since stop 30's warp minima); the plain soil update takes 72 too since its world rows branch
# (64 before: ``_world_row``). TERRASIM_WARP_MAX_REGISTERS_CONTACT / _FUSED / _BOXED / _RUT set them, 0 leaves them to
# the compiler (which took 96 for the stress evaluation at ca6ca6a: time both).
MAX_REGISTERS_CONTACT = int(os.environ.get("TERRASIM_WARP_MAX_REGISTERS_CONTACT", 128)) or None
MAX_REGISTERS_FUSED = int(os.environ.get("TERRASIM_WARP_MAX_REGISTERS_FUSED", 128)) or None
MAX_REGISTERS_BOXED = int(os.environ.get("TERRASIM_WARP_MAX_REGISTERS_BOXED", 128)) or None
MAX_REGISTERS_RUT = int(os.environ.get("TERRASIM_WARP_MAX_REGISTERS_RUT", 72)) or None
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
# are whole warps on CUDA: ``_check_block_dims``); on the CPU a block is one thread, its own total.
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


WARP_LANES = 32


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
    """(row jj, column ii) of a window's k-th cell when a block's threads walk the window (see STRIP_CONTACT): in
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


# Whether the soil update and the fused pass issue the next cell's grid loads before this cell's work and stores
# (``cell_loads``, then ``column_of``): the compiler may not move a load above a store (it cannot tell the output
# arrays from the inputs), so each cell's loads would wait out the memory's latency before its work could start.
# Cells are distinct, so the order changes no result. The next cell's values stay live through this cell's work:
# five registers and two indices, which the fused pass, at its cap of 128, spills (120 bytes, ``python -m benchmarks
# ptx``). On for the soil update; off for the fused pass, which it made 0.96x as fast at 4096 worlds (whose inputs
# come from L2) and 1.07x as fast on the dense terrain (inputs from DRAM): H100, one call, c2e0a2c.
# TERRASIM_WARP_PREFETCH_RUT / _FUSED = 0 / 1 set each.
PREFETCH_RUT = os.environ.get("TERRASIM_WARP_PREFETCH_RUT", "1") != "0"
PREFETCH_FUSED = os.environ.get("TERRASIM_WARP_PREFETCH_FUSED", "0") != "0"

# Whether the fused pass runs as two launches split by the contact guard (``launch_fused``): the soil update of every
# cell at the soil update's own registers (``python -m benchmarks ptx``), which also bounds, per world, the window
# cells ``cell_may_touch`` lets through by a box of rows and columns; then the stress evaluation and reduction of the
# box's cells only (a wheel's contact is a band ~1/4 of its window long). The box holds every cell the first
# launch's guard passed; the second launch guards each cell again, so a cell the two launches' roundings judged
# differently lies within rounding of the guard's margins, where it carries no load to float32 precision. The sums
# are the one pass's to float32 rounding (the box's cells are added in another order), the rut is the soil update's.
# It takes the every-cell path out from under the stress evaluation's 128 registers (16 warps an SM): with no cell in
# contact the one pass took 1.53x the soil update's time (``python -m benchmarks contact-share``, stop 22). An earlier
# split that marked the cells one byte each and walked the whole window again ran 0.84x the one pass at 4096 worlds
# (H100, stop 23). Timed on an H100 (``python -m benchmarks fused-split --devices cuda:0``, one call, 6eb9fb9), this
# split ran 1.10x the one pass on the dense 8192 x 8192 terrain but 0.97x at 4096 worlds, both launches in blocks of
# 128 threads. In blocks of 64 (``BLOCK_DIMS["split"]``) it ran 1.18x the one pass dense and 1.04x at 4096 worlds
# (H200, one call, stop 29: 3.00e10 against 2.54e10 and 2.87e10 cells/s), but 0.64x on one wheel's 3811 cells, where
# two launches and the boxes' reset cost more than they save. The worlds in chunks, each chunk's stress evaluation on
# a second stream beside the next chunk's soil update, did not pay (H200, one call, stop 31, against one chunk at 4096
# worlds: 2 chunks 0.97x; 4 and 8 chunks 0.92x and 0.83x with that stream at high priority, 0.96x and 0.96x
# without). So by default ("auto") it runs on CUDA where the pass walks more than ``SPLIT_FUSED_MIN_CELLS`` window
# cells (2**20; between 3811 and 1.6e7 the crossover was not timed), and never on the CPU, where a block is one thread
# (0.77-0.95x across stops). TERRASIM_WARP_SPLIT_FUSED = auto / 0 / 1 and TERRASIM_WARP_SPLIT_FUSED_MIN_CELLS set
# them.
SPLIT_FUSED_SETTINGS = {"auto": "auto", "0": False, "1": True}
SPLIT_FUSED_MIN_CELLS = int(os.environ.get("TERRASIM_WARP_SPLIT_FUSED_MIN_CELLS", 1 << 20))


def _split_fused_setting(value: str):
    if value not in SPLIT_FUSED_SETTINGS:
        raise ValueError(f"TERRASIM_WARP_SPLIT_FUSED={value!r}; accepted: " + ", ".join(SPLIT_FUSED_SETTINGS))
    return SPLIT_FUSED_SETTINGS[value]


SPLIT_FUSED = _split_fused_setting(os.environ.get("TERRASIM_WARP_SPLIT_FUSED", "auto"))


def splits_fused_pass(setting, is_cuda: bool, cells: int) -> bool:
    """Whether a fused pass over ``cells`` window cells (all worlds') runs split (see SPLIT_FUSED): ``setting`` True
    or False decides; "auto" splits on CUDA only, and only a pass large enough for its second launch to pay."""
    if setting == "auto":
        return is_cuda and cells > SPLIT_FUSED_MIN_CELLS
    return bool(setting)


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


# Recorded launches kept for replay (``_launch``): packing a cell kernel's ~20 arguments took about 45 us of host
# time a launch on the GPU machine, replaying a recorded one takes a few: the split fused pass's host time fell from
# 196 us (four launches, H100, stop 30) to 46 us (three, H200, stop 31; ``python -m benchmarks fused-split``). A call
# waited on at once (a root finder's round, a benchmark's) pays its first launch's host time in full. A root finder's
# rounds repeat their launches (``GridWheel._arguments`` keeps its tables), so they replay. The kept launches hold
# no array (``_launch``). TERRASIM_WARP_LAUNCH_CACHE sets how many are kept (0: none, each launch packed anew by a
# plain ``wp.launch``, as before stop 31).
LAUNCH_CACHE = int(os.environ.get("TERRASIM_WARP_LAUNCH_CACHE", 32))

# A box no cell has entered (``_boxes_for``): each of its four bounds grows by a min (see ``box_with``).
BOX_EMPTY = 1 << 29

# Whether the physics' ``if BRANCHES:`` work (the ops contract) compiles as branches or as its ``ops.where`` twin:
# the branches skip work (the second part of a sample astride bottom dead centre, the braked shear laws of a driven
# wheel) but hold more values live: uncapped, the fused pass took 144-149 registers with them (3 blocks an SM) and
# was about 11 % slower. Under the 128-register caps below they win or tie (H100, one call: stress evaluation 1.06x,
# fused pass 1.00x, 4096 solves 1.09x against the ``where`` side). TERRASIM_WARP_BRANCHES=0 / 1 overrides.
BRANCHES = os.environ.get("TERRASIM_WARP_BRANCHES", "1") != "0"

OPS = types.SimpleNamespace(
    func=wp.func,
    branches=BRANCHES,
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
        self._launches = collections.OrderedDict()  # recorded launches, the latest last (``_launch``)
        self._partials = {}  # (worlds, slots) -> the per-warp shares of a reduction
        self._sums = {}  # worlds -> the resultants of a call waited on at once (``_sums_for``)
        self.block_dims = _check_block_dims(BLOCK_DIMS) if self._device.is_cuda else dict.fromkeys(BLOCK_DIMS, 1)
        # the CPU's one thread per block walks along x (its cache lines); CUDA takes STRIP_CONTACT and STRIP_FUSED
        self.strips = {"contact": STRIP_CONTACT, "fused": STRIP_FUSED} if self._device.is_cuda else \
            {"contact": 0, "fused": 0}
        self.prefetch = {"rut": PREFETCH_RUT, "fused": PREFETCH_FUSED}  # (see PREFETCH_RUT)
        self.split_fused = SPLIT_FUSED  # "auto", True or False (see SPLIT_FUSED, ``splits_fused_pass``)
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
        """The shells for ``samples`` sub-cells, built once: contact, rut, fused contact + rut, the split fused
        pass's two launches (``bounding_rut``, ``boxed``) and the fold of the reductions' shares (``finish``)."""
        # a walk's kernel holds only its own work: the band walk's estimate is compiled in where it is the walk
        band_contact, band_fused = self.strips["contact"] < 0, self.strips["fused"] < 0
        prefetch_rut, prefetch_fused = self.prefetch["rut"], self.prefetch["fused"]
        key = (samples, band_contact, band_fused, prefetch_rut, prefetch_fused)
        if key in self._kernels:
            return self._kernels[key]
        bodies = self.bodies(samples)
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

        @wp.kernel(module="unique", enable_backward=False, module_options=KERNEL_OPTIONS)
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

        @wp.kernel(module="unique", enable_backward=False, module_options=KERNEL_OPTIONS,
                   cuda_max_registers=MAX_REGISTERS_CONTACT)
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
            @wp.kernel(module="unique", enable_backward=False, module_options=KERNEL_OPTIONS,
                       cuda_max_registers=MAX_REGISTERS_RUT, name="bounding_rut_kernel" if bound else "rut_kernel")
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

        @wp.kernel(module="unique", enable_backward=False, module_options=KERNEL_OPTIONS,
                   cuda_max_registers=MAX_REGISTERS_BOXED)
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

        @wp.kernel(module="unique", enable_backward=False, module_options=KERNEL_OPTIONS,
                   cuda_max_registers=MAX_REGISTERS_FUSED)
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

        self._kernels[key] = types.SimpleNamespace(contact=contact_kernel, rut=rut_kernel, fused=fused_kernel,
                                                   bounding_rut=bounding_rut_kernel, boxed=boxed_kernel,
                                                   finish=finish_kernel)
        return self._kernels[key]

    def section_kernel(self, candidates: int):
        """One multisection round per world (``physics/section.py``), built once per candidate count."""
        key = ("section", candidates)
        if key not in self._kernels:
            section_round = make_section_round(self.ops, self.resultants, candidates)

            @wp.kernel(module="unique", enable_backward=False, module_options=KERNEL_OPTIONS)
            def section_kernel(out: F2, wheel: F2, bracket: F2, angle_code: int, balance_code: int, last: int):
                section_round(wp.tid(), out, wheel, bracket, angle_code, balance_code, last)

            self._kernels[key] = section_kernel
        return self._kernels[key]

    def _blocks(self, a: LaunchArguments, block_dim: int, most: int = CELLS_PER_BLOCK) -> tuple[int, int]:
        """``block_shares`` of this launch's windows on this device."""
        worlds, count_y, count_x = a.window_shape
        sm_count = self._device.sm_count if self._device.is_cuda else None
        return block_shares(worlds, count_y * count_x, block_dim, most, sm_count)

    def _tiled_launch(self, kernels, kernel, a: LaunchArguments, inputs: list, sums, outputs: list,
                      walk: str, threads: str, most: int = CELLS_PER_BLOCK, boxes=None) -> None:
        """A block-reduced launch over each world's window, (worlds, blocks per world) blocks of
        ``self.block_dims[threads]`` threads sharing at most ``most`` cells, each warp's share into a slot of its own
        (block-major, warp-minor), then folded into ``sums`` in slot order, the fold emptying ``boxes`` where given.
        ``walk`` names the kernel's strip width in ``self.strips``."""
        worlds, count_y, count_x = a.window_shape
        strip = self.strips[walk]
        strip = count_x if strip == 0 else (-1 if strip < 0 else min(strip, count_x))
        block_dim = self.block_dims[threads]
        cells_per_block, blocks = self._blocks(a, block_dim, most)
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
        (LAUNCH_CACHE; 0: a plain launch each time)."""
        options = {"dim": dim, "inputs": arguments, "device": self._device}
        launcher = wp.launch if block_dim is None else functools.partial(wp.launch_tiled, block_dim=block_dim)
        arguments_key = _arguments_key(arguments) if LAUNCH_CACHE else None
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
            while len(self._launches) > LAUNCH_CACHE:  # the least recently used first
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
        block_dim = self.block_dims[threads]
        cells_per_block, blocks = self._blocks(a, block_dim, CELLS_PER_BLOCK_RUT)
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
        elif splits_fused_pass(self.split_fused, self._device.is_cuda, math.prod(a.window_shape)):  # SPLIT_FUSED
            self._launch_split(kernels, a, out, sums)
        else:
            self._tiled_launch(kernels, kernels.fused, a, self._state_inputs(a, rut=True), sums, _state_outputs(out),
                               "fused", "fused")

    def _launch_split(self, kernels, a: LaunchArguments, out: LaunchArguments, sums) -> None:
        """The split fused pass (SPLIT_FUSED): the soil update, which bounds each world's boxes, then the stress
        evaluation of the boxes' cells, then the fold, which empties the boxes behind the launches (ahead of them the
        device would sit idle for the next launch's host latency; a pass cut short leaves a box too large, never too
        small, as the bounds grow by minima, so it stays correct)."""
        boxes = self._boxes_for(a.window_shape[0])
        self._launch_rut(kernels.bounding_rut, a, out, boxes, "split")
        self._tiled_launch(kernels, kernels.boxed, a, self._state_inputs(a, rut=False), sums, [boxes], "fused",
                           "split", CELLS_PER_BLOCK_BOXED, boxes)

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


def _check_block_dims(block_dims: dict) -> dict:
    """The block sizes of the CUDA launches: whole warps, as the warp reductions need (``_warp_sum``)."""
    for name, threads in block_dims.items():
        if threads < WARP_LANES or threads % WARP_LANES or threads > 1024:
            raise ValueError(f"TERRASIM_WARP_BLOCK_DIM_{name.upper()}={threads} (or TERRASIM_WARP_BLOCK_DIM, its "
                             f"default): CUDA blocks of the Warp cell kernels take a multiple of {WARP_LANES} "
                             f"threads, {WARP_LANES} to 1024")
    return dict(block_dims)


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
