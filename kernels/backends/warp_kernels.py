"""Warp's kernels, one cell loop each, compiled for a schedule (``cell_kernels``) from the physics' per-cell bodies.

Every cell kernel runs (worlds, blocks per world) blocks: block b of world w takes window cells [first, last) of its
share, its threads a block's width apart, and starts with ``preamble`` (its share, its world's rows and its wheel).
Read top to bottom: ``window_share`` (the walk of a share: stress evaluation, reduction and, where asked, soil
update), the stress evaluation (``contact_kernel``: that walk without the soil update) and the fused pass
(``fused_kernel``: with it), the soil update (``rut_kernel``; as the split fused pass's first launch,
``bounding_rut_kernel``, it also boxes the cells the guard lets through), the split's stress evaluation of the box
(``boxed_kernel``), the fold of the reductions' shares (``finish_kernel``), the solve's section round, and the tape's
kernels for the gradients.
"""

import functools
import types

import warp as wp

from terrasim.kernels import layout as L
from terrasim.kernels.backends.warp_device import (
    BOX_EMPTY,
    F1,
    F2,
    F3,
    I2,
    I3,
    OPS,
    OPS_TAPE,
    SUMS,
    _divide,
    _step_along_rows,
    box_with,
    cell_at,
    combine,
    merge_box,
    reduce_block,
    start,
    warps_per_block,
)
from terrasim.kernels.physics.laws import make_laws
from terrasim.kernels.physics.resultants import make_resultants
from terrasim.kernels.physics.section import make_section_round
from terrasim.kernels.physics.wheel_contact import make_wheel_contact
from terrasim.kernels.schedule import WarpSchedule

PRESSURE_MAX = L.CONTRIBUTION_FIELDS.index("pressure_max")


def kernel_options(schedule: WarpSchedule) -> dict:
    """The kernels' module options: CUDA's fast intrinsics (the CPU is never affected) and line info."""
    return {"fast_math": schedule.fast_math, "lineinfo": schedule.lineinfo}


@functools.cache
def warp_bodies(samples: int):
    """The per-cell bodies (``physics.wheel_contact``) compiled for Warp with ``samples`` sub-cells."""
    return make_wheel_contact(OPS, make_laws(OPS), samples)


@functools.cache
def cell_kernels(schedule: WarpSchedule, samples: int) -> types.SimpleNamespace:
    """The cell kernels for ``samples`` sub-cells under ``schedule``, built once: ``contact``, ``rut``, ``fused``,
    the split fused pass's ``bounding_rut`` and ``boxed``, and the fold of the reductions' shares, ``finish``."""
    options = kernel_options(schedule)
    return types.SimpleNamespace(
        contact=_contact_kernel(samples, options, schedule.max_registers_contact, schedule.walk_contact == "band"),
        rut=_rut_kernel(samples, options, schedule.max_registers_rut, bound=False),
        bounding_rut=_rut_kernel(samples, options, schedule.max_registers_rut, bound=True),
        fused=_fused_kernel(samples, options, schedule.max_registers_fused, schedule.walk_fused == "band"),
        boxed=_boxed_kernel(samples, options, schedule.max_registers_boxed),
        finish=_finish_kernel(schedule.fast_math, schedule.lineinfo))


@functools.cache
def _shares(samples: int) -> types.SimpleNamespace:
    """What the cell kernels share: ``preamble`` (a thread's share of its world's window, its world's rows and its
    wheel) and ``window_share`` (the walk of a share: stress evaluation, reduction and, where asked, soil update)."""
    bodies = warp_bodies(samples)
    world_of, wheel_of, contact_columns, cell_column = bodies.world, bodies.wheel, bodies.contact_columns, bodies.column
    contribution, cell_leave_rut = bodies.contribution, bodies.leave_rut

    @wp.func
    def preamble(w: int, block: int, share: int, cells: int, height_initial: F3, soil_index: I3, soil_table: F3,
                 height_in: F3, height_out: F3, window: I2, wheel: F2):
        # block's cells [first, last) of the world's ``cells``, the world's rows of the broadcast arrays, its wheel
        first = block * share
        last = wp.min(first + share, cells)
        return first, last, world_of(w, height_initial, soil_index, soil_table, height_in, height_out, window), \
            wheel_of(w, wheel)

    @wp.func
    def window_share(
        update: bool,
        band: bool,
        w: int,
        block: int,
        lane: int,
        # Model
        cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3,
        # State in
        height_in: F3, sinkage_max_in: F3, pressure_max_in: F3, recovery_in: F3, displaced_in: F3,
        # Control
        wheel: F2, window: I2, count_y: int, count_x: int, cells_per_block: int, walk: int,
        # State out (written where ``update``)
        height_out: F3, sinkage_max_out: F3, pressure_max_out: F3, recovery_out: F3, displaced_out: F3,
        # Out
        partial_out: F3,
    ):
        # Block ``block``'s share of world w's window in the walk ``walk``: each cell's contribution reduced a warp at
        # a time into ``partial_out`` and, where ``update``, the state the wheel leaves in it (its column read once
        # for both). ``update`` and ``band`` are the kernel's constants: what they turn off compiles out.
        first, last, world, tyre = preamble(w, block, cells_per_block, count_y * count_x, height_initial, soil_index,
                                            soil_table, height_in, height_out, window, wheel)
        lo = int(0)
        hi = int(0)
        if band:  # the columns in contact [lo, hi), walked first
            lo, hi = contact_columns(world, tyre, cell_size, count_y, count_x, height_initial, soil_index, soil_table,
                                     height_in, sinkage_max_in, displaced_in)
        acc = start()
        k = first + lane
        while k < last:  # (a while loop: a range with a run-time step tests the step's sign every trip)
            jj, ii = cell_at(k, count_y, count_x, walk, lo, hi)
            column = cell_column(world, tyre, jj, ii, cell_size, height_initial, soil_index, soil_table, height_in,
                                 sinkage_max_in, displaced_in)
            # (the contribution first: the other order changed the sums' last bits on CUDA)
            acc = combine(acc, contribution(column, tyre, cell_size))
            if update:
                cell_leave_rut(column, world, tyre, jj, ii, cell_size, height_initial, pressure_max_in, recovery_in,
                               height_out, sinkage_max_out, pressure_max_out, recovery_out, displaced_out)
            k += wp.block_dim()
        reduce_block(acc, w, block, lane, partial_out)

    return types.SimpleNamespace(preamble=preamble, window_share=window_share)


def _contact_kernel(samples: int, options: dict, max_registers, band: bool):
    window_share = _shares(samples).window_share

    @wp.kernel(module="unique", enable_backward=False, module_options=options, cuda_max_registers=max_registers)
    def contact_kernel(
        # Model
        cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3,
        # State in
        height_in: F3, sinkage_max_in: F3, displaced_in: F3,
        # Control
        wheel: F2, window: I2, count_y: int, count_x: int, cells_per_block: int, walk: int,
        # Out
        partial_out: F3,
    ):
        # the stress evaluation: the fused pass's walk without the soil update, whose arrays' places the state in
        # fills (never read, never written)
        w, block, lane = wp.tid()
        window_share(False, band, w, block, lane, cell_size, height_initial, soil_index, soil_table, height_in,
                     sinkage_max_in, height_in, height_in, displaced_in, wheel, window, count_y, count_x,
                     cells_per_block, walk, height_in, height_in, height_in, height_in, height_in, partial_out)

    return contact_kernel


def _fused_kernel(samples: int, options: dict, max_registers, band: bool):
    window_share = _shares(samples).window_share

    @wp.kernel(module="unique", enable_backward=False, module_options=options, cuda_max_registers=max_registers)
    def fused_kernel(
        # Model
        cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3,
        # State in
        height_in: F3, sinkage_max_in: F3, pressure_max_in: F3, recovery_in: F3, displaced_in: F3,
        # Control
        wheel: F2, window: I2, count_y: int, count_x: int, cells_per_block: int, walk: int,
        # State out
        height_out: F3, sinkage_max_out: F3, pressure_max_out: F3, recovery_out: F3, displaced_out: F3,
        # Out
        partial_out: F3,
    ):
        # the stress evaluation, its reduction and the soil update in one walk of the window
        w, block, lane = wp.tid()
        window_share(True, band, w, block, lane, cell_size, height_initial, soil_index, soil_table, height_in,
                     sinkage_max_in, pressure_max_in, recovery_in, displaced_in, wheel, window, count_y, count_x,
                     cells_per_block, walk, height_out, sinkage_max_out, pressure_max_out, recovery_out,
                     displaced_out, partial_out)

    return fused_kernel


def _rut_kernel(samples: int, options: dict, max_registers, bound: bool):
    bodies, preamble = warp_bodies(samples), _shares(samples).preamble
    cell_loads, column_of, cell_leave_rut, may_touch = bodies.loads, bodies.column_of, bodies.leave_rut, \
        bodies.may_touch

    # (named apart, so that a profiler's kernel filter tells the two launches apart)
    @wp.kernel(module="unique", enable_backward=False, module_options=options, cuda_max_registers=max_registers,
               name="bounding_rut_kernel" if bound else "rut_kernel")
    def rut_kernel(
        # Model
        cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3,
        # State in
        height_in: F3, sinkage_max_in: F3, pressure_max_in: F3, recovery_in: F3, displaced_in: F3,
        # Control
        wheel: F2, window: I2, count_y: int, count_x: int, cells_per_block: int,
        # State out
        height_out: F3, sinkage_max_out: F3, pressure_max_out: F3, recovery_out: F3, displaced_out: F3,
        # Out
        boxes_out: I2,
    ):
        # the state the wheel leaves in each cell; where ``bound``, world w's box grown over the cells the guard lets
        # through (the split fused pass's first launch), else ``boxes_out`` is not touched
        w, block, lane = wp.tid()
        first, last, world, tyre = preamble(w, block, cells_per_block, count_y * count_x, height_initial, soil_index,
                                            soil_table, height_in, height_out, window, wheel)
        box = wp.vec4i(BOX_EMPTY, BOX_EMPTY, BOX_EMPTY, BOX_EMPTY)
        # row by row, the next cell's loads issued before this cell's work and stores, above which a load may not be
        # moved (a cell past the window's last row reads the clamped cell: ``cell_index``)
        stride = wp.block_dim()
        k = first + lane
        jj, ii = _divide(k, count_x)
        loads, sid = cell_loads(world, jj, ii, height_initial, soil_index, height_in, sinkage_max_in, displaced_in)
        while k < last:
            jj_next, ii_next = _step_along_rows(jj, ii, stride, count_x)
            loads_next, sid_next = cell_loads(world, jj_next, ii_next, height_initial, soil_index, height_in,
                                              sinkage_max_in, displaced_in)
            column = column_of(world, tyre, jj, ii, loads, sid, cell_size, height_initial, soil_table)
            cell_leave_rut(column, world, tyre, jj, ii, cell_size, height_initial, pressure_max_in, recovery_in,
                           height_out, sinkage_max_out, pressure_max_out, recovery_out, displaced_out)
            if bound:
                if may_touch(column, tyre, cell_size) > 0.0:
                    box = box_with(box, jj, ii)
            jj, ii, loads, sid = jj_next, ii_next, loads_next, sid_next
            k += stride
        if bound:
            merge_box(box, w, lane, boxes_out)

    return rut_kernel


def _boxed_kernel(samples: int, options: dict, max_registers):
    bodies, preamble = warp_bodies(samples), _shares(samples).preamble
    cell_column, contribution, no_contact = bodies.column, bodies.contribution, bodies.no_contact

    @wp.kernel(module="unique", enable_backward=False, module_options=options, cuda_max_registers=max_registers)
    def boxed_kernel(
        # Model
        cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3,
        # State in
        height_in: F3, sinkage_max_in: F3, displaced_in: F3,
        # In
        boxes_in: I2,
        # Control
        wheel: F2, window: I2,
        # Out
        partial_out: F3,
    ):
        # the split's stress evaluation of the cells in world w's box, row by row, shared evenly among the world's
        # blocks (the box is known on the device only)
        w, block, lane = wp.tid()
        first_x = boxes_in[w, 0]
        first_y = boxes_in[w, 2]
        width = wp.max(1 - boxes_in[w, 1] - first_x, 0)  # (an empty box: BOX_EMPTY both ways, no cell)
        cells = width * wp.max(1 - boxes_in[w, 3] - first_y, 0)
        blocks = partial_out.shape[1] // warps_per_block()  # (its slots are a warp's)
        first, last, world, tyre = preamble(w, block, (cells + blocks - 1) // blocks, cells, height_initial,
                                            soil_index, soil_table, height_in, height_in, window, wheel)
        # what the cells outside the box add (a pressure and slippage of 0 to the maxima, as in the one pass)
        acc = combine(start(), no_contact())
        stride = wp.block_dim()
        k = first + lane
        row, rest = _divide(k, wp.max(width, 1))
        while k < last:
            column = cell_column(world, tyre, first_y + row, first_x + rest, cell_size, height_initial, soil_index,
                                 soil_table, height_in, sinkage_max_in, displaced_in)
            acc = combine(acc, contribution(column, tyre, cell_size))
            row, rest = _step_along_rows(row, rest, stride, width)
            k += stride
        reduce_block(acc, w, block, lane, partial_out)

    return boxed_kernel


@functools.cache
def _finish_kernel(fast_math: bool, lineinfo: bool):
    @wp.kernel(module="unique", enable_backward=False, module_options={"fast_math": fast_math, "lineinfo": lineinfo})
    def finish_kernel(
        # In
        partial_in: F3,
        # Control
        empty_boxes: int,
        # Out
        sums_out: F2, boxes_out: I2,
    ):
        # the world's resultants from its shares in slot order, written over whatever ``sums_out`` held; where
        # ``empty_boxes``, the split pass's boxes emptied after their last read
        w, q = wp.tid()
        if empty_boxes != 0 and q < 4:
            boxes_out[w, q] = BOX_EMPTY
        value = wp.where(q < SUMS, 0.0, L.NO_SURFACE)
        for slot in range(partial_in.shape[1]):
            if q < SUMS:
                value = value + partial_in[w, slot, q]
            else:
                value = wp.max(value, partial_in[w, slot, q])
        sums_out[w, q] = value

    return finish_kernel


@functools.cache
def section_kernel(schedule: WarpSchedule, candidates: int):
    """One multisection round per world (``physics/section.py``) with ``candidates`` heights a world."""
    section_round = make_section_round(OPS, make_resultants(OPS), candidates)

    @wp.kernel(module="unique", enable_backward=False, module_options=kernel_options(schedule))
    def section_kernel(
        # In
        sums_in: F2,
        # Control
        angle_code: int, balance_code: int, last: int,
        # Out
        wheel_out: F2, bracket_out: F2,
    ):
        # world w's bracket moved to the first sign change among its candidates, and its next candidates spread in it
        section_round(wp.tid(), sums_in, wheel_out, bracket_out, angle_code, balance_code, last)

    return section_kernel


@functools.cache
def gradient_kernels(samples: int):
    """(ties, gradient): a thread a cell, plain atomic sums, for Warp's tape (``WarpBackend.contact_jacobian``).
    The largest pressure enters as the mean of the cells that carry it (``ties`` counts them), so its adjoint flows
    to them: the maximum itself has none."""
    cell_contact = make_wheel_contact(OPS_TAPE, make_laws(OPS_TAPE), samples).contact_at

    @wp.func
    def at_top(value: float, top: float) -> float:
        # 1 for a cell that carries the window's largest pressure (to float32 rounding), else 0
        return wp.where(top > 0.0, wp.where(value >= top * (1.0 - 1e-6), 1.0, 0.0), 0.0)

    @wp.kernel(module="unique", enable_backward=False)
    def tie_kernel(
        # Model
        cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3,
        # State in
        height_in: F3, sinkage_max_in: F3, displaced_in: F3,
        # In
        top_in: F1,
        # Control
        wheel: F2, window: I2, count_x: int,
        # Out
        ties_out: F1,
    ):
        w, k = wp.tid()
        c = cell_contact(w, k // count_x, k % count_x, cell_size, height_initial, soil_index, soil_table, height_in,
                         sinkage_max_in, displaced_in, wheel, window)
        wp.atomic_add(ties_out, w, at_top(c[PRESSURE_MAX], top_in[w]))

    @wp.kernel(module="unique")
    def gradient_kernel(
        # Model
        cell_size: float, height_initial: F3, soil_index: I3, soil_table: F3,
        # State in
        height_in: F3, sinkage_max_in: F3, displaced_in: F3,
        # In
        top_in: F1, ties_in: F1,
        # Control
        wheel: F2, window: I2, count_x: int,
        # Out
        sums_out: F2,
    ):
        w, k = wp.tid()
        c = cell_contact(w, k // count_x, k % count_x, cell_size, height_initial, soil_index, soil_table, height_in,
                         sinkage_max_in, displaced_in, wheel, window)
        for q in range(SUMS):
            wp.atomic_add(sums_out, w, q, c[q])
        top = c[PRESSURE_MAX]
        wp.atomic_add(sums_out, w, SUMS, at_top(top, top_in[w]) * top / wp.max(ties_in[w], 1.0))

    return tie_kernel, gradient_kernel


__all__ = ["cell_kernels", "section_kernel", "gradient_kernels", "kernel_options", "warp_bodies"]
