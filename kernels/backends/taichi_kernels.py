"""Taichi's kernels, one cell loop each, from the physics' per-cell bodies compiled with a backend's ``ops``.

A reduction runs a thread per (world, window row, lane): lane t of a row takes its cells t, t + lanes, ...,
accumulates them in registers and writes its share to a slot of its own; a second pass of the same kernel folds the
slots in order (no atomics: the same solve gives the same bits). The passes are ``ti.func``s whose loop is the
kernel's outermost, so a kernel that calls several runs them as parallel tasks one after the other, queued by
Taichi's runtime in one call from Python. Read top to bottom: the fold (``finish_pass``), the stress evaluation and
the fused pass (``cell_kernels``: each the walk of the rows, ``row_shares``, with the soil update off or on, then the
fold), that walk itself, the soil update (``rut_kernel``: a thread a cell) and the on-device solve (``solve_kernel``).
"""

import types

import taichi as ti

from terrasim.kernels import layout as L

F1 = ti.types.ndarray(dtype=ti.f32, ndim=1)
F2 = ti.types.ndarray(dtype=ti.f32, ndim=2)
F3 = ti.types.ndarray(dtype=ti.f32, ndim=3)
I2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
I3 = ti.types.ndarray(dtype=ti.i32, ndim=3)
SUMS, COUNT = L.SUM_COUNT, L.CONTRIBUTION_COUNT
START = [0.0] * SUMS + [L.NO_SURFACE] * (COUNT - SUMS)  # a share before its first cell


@ti.func
def combine(acc: ti.template(), c):
    """Fold one cell's contribution into a share: sums add, maxima take the larger."""
    for q in ti.static(range(SUMS)):
        acc[q] += c[q]
    for q in ti.static(range(SUMS, COUNT)):
        acc[q] = ti.max(acc[q], c[q])


@ti.func
def finish_pass(partial_in: F3, sums_out: F2):
    """Fold the shares in slot order into ``sums_out`` (written over whatever it held)."""
    for w, q in ti.ndrange(sums_out.shape[0], COUNT):
        value = ti.select(q < SUMS, 0.0, L.NO_SURFACE)
        for slot in range(partial_in.shape[1]):
            if q < SUMS:
                value += partial_in[w, slot, q]
            else:
                value = ti.max(value, partial_in[w, slot, q])
        sums_out[w, q] = value


def cell_kernels(bodies) -> types.SimpleNamespace:
    """The kernels over ``bodies`` (``physics.wheel_contact`` compiled with a backend's ``ops``): ``contact``,
    ``rut``, ``fused``, and ``row_shares`` for the solve's kernel."""
    row_shares = _row_shares(bodies)

    @ti.kernel
    def contact_kernel(
        # Model
        cell_size: ti.f32, height_initial: F3, soil_index: I3, soil_table: F3,
        # State in
        height_in: F3, sinkage_max_in: F3, displaced_in: F3,
        # Control
        wheel: F2, window: I2, count_y: ti.i32, count_x: ti.i32, lanes: ti.i32,
        # Out
        partial_out: F3, sums_out: F2,
    ):
        # the stress evaluation: ``row_shares`` without the soil update, whose arrays' places the state in fills
        # (never read, never written), then the fold
        row_shares(False, cell_size, height_initial, soil_index, soil_table, height_in, sinkage_max_in, height_in,
                   height_in, displaced_in, wheel, window, count_y, count_x, lanes, height_in, height_in, height_in,
                   height_in, height_in, partial_out)
        finish_pass(partial_out, sums_out)

    @ti.kernel
    def fused_kernel(
        # Model
        cell_size: ti.f32, height_initial: F3, soil_index: I3, soil_table: F3,
        # State in
        height_in: F3, sinkage_max_in: F3, pressure_max_in: F3, recovery_in: F3, displaced_in: F3,
        # Control
        wheel: F2, window: I2, count_y: ti.i32, count_x: ti.i32, lanes: ti.i32,
        # State out
        height_out: F3, sinkage_max_out: F3, pressure_max_out: F3, recovery_out: F3, displaced_out: F3,
        # Out
        partial_out: F3, sums_out: F2,
    ):
        # the stress evaluation, its reduction and the soil update in one walk of the rows, then the fold
        row_shares(True, cell_size, height_initial, soil_index, soil_table, height_in, sinkage_max_in,
                   pressure_max_in, recovery_in, displaced_in, wheel, window, count_y, count_x, lanes, height_out,
                   sinkage_max_out, pressure_max_out, recovery_out, displaced_out, partial_out)
        finish_pass(partial_out, sums_out)

    return types.SimpleNamespace(contact=contact_kernel, rut=_rut_kernel(bodies), fused=fused_kernel,
                                 row_shares=row_shares)


def _row_shares(bodies):
    """The walk of a reduction's rows (a ``ti.func`` whose loop is its kernel's outermost)."""
    world_of, wheel_of, cell_column = bodies.world, bodies.wheel, bodies.column
    contribution, cell_leave_rut = bodies.contribution, bodies.leave_rut

    @ti.func
    def row_shares(
        update: ti.template(),
        # Model
        cell_size: ti.f32, height_initial: F3, soil_index: I3, soil_table: F3,
        # State in
        height_in: F3, sinkage_max_in: F3, pressure_max_in: F3, recovery_in: F3, displaced_in: F3,
        # Control
        wheel: F2, window: I2, count_y: ti.i32, count_x: ti.i32, lanes: ti.i32,
        # State out (written where ``update``)
        height_out: F3, sinkage_max_out: F3, pressure_max_out: F3, recovery_out: F3, displaced_out: F3,
        # Out
        partial_out: F3,
    ):
        # a thread per (world, window row, lane): the lane's cells of the row, interleaved, each cell's contribution
        # into the lane's slot and, where ``update`` (the kernel's constant), the state the wheel leaves in it (its
        # column read once for both)
        for w, jj, lane in ti.ndrange(partial_out.shape[0], count_y, lanes):
            world = world_of(w, height_initial, soil_index, soil_table, height_in, height_out, window)
            tyre = wheel_of(w, wheel)
            acc = ti.Vector(START, dt=ti.f32)
            for step in range((count_x - lane + lanes - 1) // lanes):  # Taichi's range takes no step
                ii = lane + step * lanes
                column = cell_column(world, tyre, jj, ii, cell_size, height_initial, soil_index, soil_table,
                                     height_in, sinkage_max_in, displaced_in)
                combine(acc, contribution(column, tyre, cell_size))
                if ti.static(update):
                    cell_leave_rut(column, world, tyre, jj, ii, cell_size, height_initial, pressure_max_in,
                                   recovery_in, height_out, sinkage_max_out, pressure_max_out, recovery_out,
                                   displaced_out)
            for q in ti.static(range(COUNT)):
                partial_out[w, jj * lanes + lane, q] = acc[q]

    return row_shares


def _rut_kernel(bodies):
    world_of, wheel_of, cell_column, cell_leave_rut = bodies.world, bodies.wheel, bodies.column, bodies.leave_rut

    @ti.kernel
    def rut_kernel(
        # Model
        cell_size: ti.f32, height_initial: F3, soil_index: I3, soil_table: F3,
        # State in
        height_in: F3, sinkage_max_in: F3, pressure_max_in: F3, recovery_in: F3, displaced_in: F3,
        # Control
        wheel: F2, window: I2, count_y: ti.i32, count_x: ti.i32,
        # State out
        height_out: F3, sinkage_max_out: F3, pressure_max_out: F3, recovery_out: F3, displaced_out: F3,
    ):
        # a thread a cell (a world a row of the wheel table), its world's rows looked up per cell (the fused pass's
        # row lanes ran slower here)
        for w, jj, ii in ti.ndrange(wheel.shape[0], count_y, count_x):
            world = world_of(w, height_initial, soil_index, soil_table, height_in, height_out, window)
            tyre = wheel_of(w, wheel)
            column = cell_column(world, tyre, jj, ii, cell_size, height_initial, soil_index, soil_table, height_in,
                                 sinkage_max_in, displaced_in)
            cell_leave_rut(column, world, tyre, jj, ii, cell_size, height_initial, pressure_max_in, recovery_in,
                           height_out, sinkage_max_out, pressure_max_out, recovery_out, displaced_out)

    return rut_kernel


def solve_kernel(row_shares, section_round, unrolled: int):
    """``unrolled`` rounds of the on-device solve (stress evaluation, fold, section round) and the final stress
    evaluation in one kernel, or (``unrolled`` 0) one round, ``last`` flagging the final one."""

    @ti.func
    def section_pass(sums_in: F2, angle_code: ti.i32, balance_code: ti.i32, last: ti.i32, wheel_out: F2,
                     bracket_out: F2):
        for w in range(bracket_out.shape[0]):
            section_round(w, sums_in, wheel_out, bracket_out, angle_code, balance_code, last)

    @ti.kernel
    def solve_kernel(
        # Model
        cell_size: ti.f32, height_initial: F3, soil_index: I3, soil_table: F3,
        # State in
        height_in: F3, sinkage_max_in: F3, displaced_in: F3,
        # Control
        window: I2, count_y: ti.i32, count_x: ti.i32, lanes: ti.i32, angle_code: ti.i32, balance_code: ti.i32,
        last: ti.i32,
        # Out
        wheel_out: F2, bracket_out: F2, partial_out: F3, sums_out: F2,
    ):
        # (``wheel_out``: the candidates' rows of the wheel table, which each section round moves)
        for r in ti.static(range(unrolled + 1 if unrolled else 1)):
            row_shares(False, cell_size, height_initial, soil_index, soil_table, height_in, sinkage_max_in,
                       height_in, height_in, displaced_in, wheel_out, window, count_y, count_x, lanes, height_in,
                       height_in, height_in, height_in, height_in, partial_out)
            finish_pass(partial_out, sums_out)
            if ti.static(not unrolled):
                section_pass(sums_out, angle_code, balance_code, last, wheel_out, bracket_out)
            elif ti.static(r < unrolled):
                section_pass(sums_out, angle_code, balance_code, ti.static(int(r == unrolled - 1)), wheel_out,
                             bracket_out)

    return solve_kernel
