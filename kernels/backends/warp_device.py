"""Warp's device functions that hold no physics: the ``ops`` namespace the physics is compiled with (grids at flat
offsets, the soil table at fixed ones), integer steps without divisions, how a block walks a window, and the
warp-level reductions. The kernels that use them are in ``warp_kernels``; why each is as it is, measured, is in
``docs/performance.md``.
"""

import types

from terrasim.errors import BackendUnavailableError
from terrasim.kernels import layout as L
from terrasim.kernels.backends.base import math_ops
from terrasim.kernels.backends.polynomial_atan2 import make_atan2
from terrasim.kernels.schedule import WARP_LANES

try:
    import warp as wp
except ImportError as error:  # pragma: no cover - warp-lang is a required dependency
    raise BackendUnavailableError(f"backend 'warp' is not installed ({error}); pip install warp-lang") from error

wp.config.log_level = wp.LOG_WARNING  # no start-up banner or module-load lines in the user's output

F1 = wp.array(dtype=wp.float32)
F2 = wp.array2d(dtype=wp.float32)
F3 = wp.array3d(dtype=wp.float32)
I2 = wp.array2d(dtype=wp.int32)
I3 = wp.array3d(dtype=wp.int32)
Contribution = wp.types.vector(length=L.CONTRIBUTION_COUNT, dtype=wp.float32)
SUMS, COUNT = L.SUM_COUNT, L.CONTRIBUTION_COUNT

# How a block's threads walk a window (``cell_at``): the schedule's walk as the kernels' code for it
WALK_CODES = {"rows": 0, "columns": 1, "band": -1}
# A box no cell has entered (``box_with``): each of its four bounds grows by a minimum
BOX_EMPTY = 1 << 29


# --- integers without divisions (a GPU's integer division is a software routine of ~25 instructions) ---------------
@wp.func
def _real(index: int) -> float:
    return float(index)


@wp.func
def _floor_index(x: float) -> int:
    return int(wp.floor(x))


@wp.func
def _divide(n: int, d: int):
    """(n // d, n % d) for n >= 0 and d >= 1: the quotient of a float reciprocal, off by at most a few, then
    corrected exactly."""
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
    """(row, column) ``step`` cells on in a row-by-row walk of rows ``count_x`` long: a thread's next cell, a
    block's width on, by wrapping the column (once or twice a step for a window or a box) instead of dividing."""
    column = ii + step
    row = jj
    while column >= count_x:
        column -= count_x
        row += 1
    return row, column


@wp.func
def _world_row(w: int, count: int) -> int:
    """w % count, once per thread: 0 for an array all worlds share, w for one with a row a world, the division
    only for any other count (the branches are the block's: w is)."""
    row = w
    if count == 1:
        row = 0
    elif w >= count:
        quotient, remainder = _divide(w, count)
        row = remainder
    return row


# --- grids and tables at flat offsets (``_contiguous_grids`` checks what they assume) -----------------------------
# A grid's element (row, j, i) at row * (cells a row) + plane in unsigned 32 bits, ``plane`` the cell's offset in a
# row worked out once for all grids: Warp's own 3-D index takes ~10 integer instructions a load. The tape takes no
# gradient with respect to the grids, so none needs an adjoint.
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


# A soil table's entry (row, soil, column) with the constant stride SOIL_COLUMNS: a cell's constants load at fixed
# offsets from one address. The tape reads the table through ``_table_entry_indexed``, which has an adjoint.
@wp.func_native(f"return (a.data + (size_t)(((unsigned int)row * (unsigned int)a.shape[1] + (unsigned int)item) * "
                f"{L.SOIL_COLUMNS}u))[column];")
def _table_entry(a: wp.array3d(dtype=wp.float32), row: int, item: int, column: int) -> float:
    ...


@wp.func
def _table_entry_indexed(a: wp.array3d(dtype=wp.float32), row: int, item: int, column: int) -> float:
    return a[row, item, column]


OPS = types.SimpleNamespace(
    func=wp.func, branches=True, where=wp.where, real=_real, floor_index=_floor_index, world_row=_world_row,
    **math_ops(wp),
    load=_grid_load, load_index=_grid_load_index, store=_grid_store, table=_table_entry,
    atan2=make_atan2(wp.func, wp.where, wp.abs, wp.min, wp.max),  # (CUDA's atan2f divides in IEEE: see the module)
    vector_type=lambda count: wp.types.vector(length=count, dtype=wp.float32),
    index_vector_type=lambda count: wp.types.vector(length=count, dtype=wp.int32),
    array1d_f=F1, array2d_f=F2, array3d_f=F3, array2d_i=I2, array3d_i=I3,
)
# The tape's ops: the soil table through Warp's own indexing, whose adjoint the table's gradients need
OPS_TAPE = types.SimpleNamespace(**{**vars(OPS), "table": _table_entry_indexed})


# --- how a block's threads walk a window -----------------------------------------------------------------------------
@wp.func
def cell_at(k: int, count_y: int, count_x: int, walk: int, lo: int, hi: int):
    """(row jj, column ii) of a window's k-th cell in the walk ``walk`` (``WALK_CODES``): row by row, column by
    column, or the band walk: the columns [lo, hi) in contact (``contact_columns``) row by row, then those before
    them, then those after, so that a warp's lanes agree on whether their cells are in contact."""
    jj = int(0)
    ii = int(0)
    if walk < 0:
        # the part k lies in: its first cell, width and first column (selects: a warp's lanes agree but at a part's
        # end)
        band = (hi - lo) * count_y
        after = band + lo * count_y
        start = wp.where(k < band, 0, wp.where(k < after, band, after))
        width = wp.where(k < band, hi - lo, wp.where(k < after, lo, count_x - hi))
        row, rest = _divide(k - start, width)
        jj = row
        ii = wp.where(k < band, lo, wp.where(k < after, 0, hi)) + rest
    elif walk == 1:
        column, row = _divide(k, count_y)
        jj = row
        ii = column
    else:
        row, column = _divide(k, count_x)
        jj = row
        ii = column
    return jj, ii


# --- warp-level reductions ------------------------------------------------------------------------------------------
# A warp's 32 lanes by CUDA's warp intrinsics, in a fixed order (the same bits every run): five shuffles a float, one
# REDUX an integer minimum (sm_80 on). Every lane of the warp takes part (CUDA blocks are whole warps); on the CPU a
# block is one thread, its own total.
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
def warps_per_block() -> int:
    """A block's warps, each with a reduction slot of its own (one on the CPU, whose blocks are one thread); the
    host sizes the slots the same way (``WarpBackend._reduced_launch``)."""
    return wp.max(wp.block_dim() // WARP_LANES, 1)


@wp.func
def start() -> Contribution:
    """A share before its first cell: sums 0, maxima ``NO_SURFACE``."""
    acc = Contribution()
    for q in range(SUMS, COUNT):
        acc[q] = L.NO_SURFACE
    return acc


@wp.func
def combine(acc: Contribution, c: Contribution) -> Contribution:
    """A cell's contribution folded into a share: sums add, maxima take the larger."""
    for q in range(SUMS):
        acc[q] = acc[q] + c[q]
    for q in range(SUMS, COUNT):
        acc[q] = wp.max(acc[q], c[q])
    return acc


@wp.func
def reduce_block(acc: Contribution, w: int, block: int, lane: int, partial: F3):
    """Each warp's share, written by its first lane to a slot of its own; the fold adds the slots in a fixed order
    (float atomics would add in whatever order the blocks finish)."""
    total = Contribution()
    for q in range(SUMS):
        total[q] = _warp_sum(acc[q])
    for q in range(SUMS, COUNT):
        total[q] = _warp_max(acc[q])
    if lane % WARP_LANES == 0:
        slot = block * warps_per_block() + lane // WARP_LANES
        for q in range(COUNT):
            partial[w, slot, q] = total[q]


@wp.func
def box_with(box: wp.vec4i, jj: int, ii: int) -> wp.vec4i:
    """A box of window cells as (first column, -last column, first row, -last row) grown to hold (jj, ii): all four
    bounds grow by a minimum, so a world's blocks merge theirs by atomic minima, in any order."""
    return wp.vec4i(wp.min(box[0], ii), wp.min(box[1], -ii), wp.min(box[2], jj), wp.min(box[3], -jj))


@wp.func
def merge_box(box: wp.vec4i, w: int, lane: int, boxes: I2):
    """The warp's box merged into world w's by its first lane, one atomic minimum a bound, where any of its cells
    entered it (most warps of a window lie clear of the contact)."""
    least = wp.vec4i(_warp_min(box[0]), _warp_min(box[1]), _warp_min(box[2]), _warp_min(box[3]))
    if lane % WARP_LANES == 0:
        if least[0] < BOX_EMPTY:
            for q in range(4):
                wp.atomic_min(boxes, w, q, least[q])
