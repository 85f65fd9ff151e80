"""The batched traverse's per-world procedures (``physics/batch_step``) launched over a batch's worlds: in NumPy on
the host (``HostShells``: where the tables live in host memory, any CPU backend), or as one Warp or Taichi kernel each
on the device (``WarpShells``, ``TaichiShells``: a GPU step then never waits for the host inside its Newton steps).

Each shell has the procedures' names (``place``, ``update``, ``finish``, ``place_ruts``, ``advance``,
``conditions``, and bulldozing's ``keep_row``, ``bulldoze_column``, ``bulldoze_ahead``), called with the threads
first (the world count, or (worlds, rows) and (worlds, columns) for the two in ``GRIDS``) and then the procedure's
arguments after its indices (grouped Model, State in, In, Control, State out, Out; a table updated in place is
passed as its ``_in`` and its ``_out``); ``array`` and ``host`` move the tables in and out.
"""


import functools
import types

import numpy as np
from terrasim.kernels.physics import batch_step as B
from terrasim.kernels.physics.batch_bulldozing import make_batch_bulldozing
from terrasim.kernels.physics.laws import make_laws
from terrasim.kernels.physics.resultants import make_resultants

PROCEDURES = ("place", "update", "finish", "place_ruts", "advance", "conditions", "keep_row", "bulldoze_column",
              "bulldoze_ahead")
# the launch's threads: a world each, unless named here (a world's rows, a world's columns)
GRIDS = {"keep_row": "rows", "bulldoze_column": "columns"}


def _procedures(ops):
    return types.SimpleNamespace(**vars(B.make_batch_step(ops, make_laws(ops), make_resultants(ops))),
                                 **vars(make_batch_bulldozing(ops)))


class HostShells:
    """The procedures in NumPy over every world's index at once, on host tables (float64)."""

    device = False

    def __init__(self):
        from terrasim.kernels.backends.numpy_backend import OPS

        self.procedures = _procedures(OPS)

    def array(self, values: np.ndarray, integer: bool = False) -> np.ndarray:
        return np.array(values, dtype=np.int64 if integer else float)

    def host(self, array) -> np.ndarray:
        return array

    def __getattr__(self, name):
        if name not in PROCEDURES:
            raise AttributeError(name)
        procedure = getattr(self.procedures, name)

        def run(threads, *arguments):
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                if name in GRIDS:  # every (world, row or column) pair at once
                    procedure(*np.indices(threads).reshape(2, -1), *arguments)
                elif name == "bulldoze_ahead":  # its loops' bounds differ by world: one world at a time
                    for w in range(threads):
                        procedure(w, *arguments)
                else:
                    procedure(np.arange(threads), *arguments)

        return run


@functools.cache
def _warp_kernels(ops_key: int):
    """The procedures as Warp kernels, one a procedure, built once per ``ops``: the Newton step's and the step's
    own."""
    return types.SimpleNamespace(**vars(_warp_kernels_newton(ops_key)), **vars(_warp_kernels_motion(ops_key)),
                                 **vars(_warp_kernels_bulldozing(ops_key)))


@functools.cache
def _warp_kernels_newton(ops_key: int):
    """place, update, finish: the launches of a Newton step and of the step's finish."""
    import warp as wp

    p = _procedures(_WARP_OPS[ops_key])
    F2, I2, I3, F3 = wp.array2d(dtype=wp.float32), wp.array2d(dtype=wp.int32), wp.array3d(dtype=wp.int32), \
        wp.array3d(dtype=wp.float32)
    place, update, finish = p.place, p.update, p.finish

    @wp.kernel(module="unique", enable_backward=False)
    def place_kernel(
        # Model
        cell_size: float, vehicle: F2,
        # State in
        motion_in: F2, unknowns_in: F2,
        # Control
        worlds: int,
        # Out
        wheel_out: F2, window_out: I2,
    ):
        place(wp.tid(), cell_size, vehicle, motion_in, unknowns_in, worlds, wheel_out, window_out)

    @wp.kernel(module="unique", enable_backward=False)
    def update_kernel(
        # Model
        cell_size: float, vehicle: F2, soil_index: I3, soil_table: F3,
        # State in
        motion_in: F2, unknowns_in: F2, delta_in: F2,
        # In
        sums_in: F2,
        # Control
        worlds: int,
        # State out
        motion_out: F2, unknowns_out: F2, delta_out: F2,
    ):
        update(wp.tid(), cell_size, vehicle, soil_index, soil_table, motion_in, unknowns_in, delta_in, sums_in, worlds,
               motion_out, unknowns_out, delta_out)

    @wp.kernel(module="unique", enable_backward=False)
    def finish_kernel(
        # Model
        cell_size: float, vehicle: F2, soil_index: I3, soil_table: F3,
        # State in
        motion_in: F2, unknowns_in: F2,
        # In
        sums_in: F2, output_in: F2,
        # Control
        worlds: int,
        # State out
        motion_out: F2,
        # Out
        output_out: F2,
    ):
        finish(wp.tid(), cell_size, vehicle, soil_index, soil_table, motion_in, unknowns_in, sums_in, output_in, worlds,
               motion_out, output_out)

    return types.SimpleNamespace(place=place_kernel, update=update_kernel, finish=finish_kernel)


@functools.cache
def _warp_kernels_motion(ops_key: int):
    """place_ruts, advance, conditions: the soil update's slots and the move to the next step."""
    import warp as wp

    p = _procedures(_WARP_OPS[ops_key])
    F2, I2 = wp.array2d(dtype=wp.float32), wp.array2d(dtype=wp.int32)
    place_ruts, advance, conditions = p.place_ruts, p.advance, p.conditions

    @wp.kernel(module="unique", enable_backward=False)
    def place_ruts_kernel(
        # Model
        cell_size: float, vehicle: F2,
        # State in
        motion_in: F2, unknowns_in: F2,
        # Control
        worlds: int,
        # State out
        motion_out: F2,
        # Out
        wheel_out: F2, window_out: I2,
    ):
        place_ruts(wp.tid(), cell_size, vehicle, motion_in, unknowns_in, worlds, motion_out, wheel_out, window_out)

    @wp.kernel(module="unique", enable_backward=False)
    def advance_kernel(
        # Model
        cell_size: float, vehicle: F2, slips: F2, slopes: F2,
        # State in
        motion_in: F2,
        # Control
        worlds: int,
        # State out
        motion_out: F2,
    ):
        advance(wp.tid(), cell_size, vehicle, slips, slopes, motion_in, worlds, motion_out)

    @wp.kernel(module="unique", enable_backward=False)
    def conditions_kernel(
        # Model
        cell_size: float, vehicle: F2, slips: F2, slopes: F2,
        # State in
        motion_in: F2,
        # Control
        worlds: int,
        # State out
        motion_out: F2,
    ):
        conditions(wp.tid(), cell_size, vehicle, slips, slopes, motion_in, worlds, motion_out)

    return types.SimpleNamespace(place_ruts=place_ruts_kernel, advance=advance_kernel,
                                 conditions=conditions_kernel)


@functools.cache
def _warp_kernels_bulldozing(ops_key: int):
    """keep_row, bulldoze_column, bulldoze_ahead: the heights kept before the ruts, the berms, what goes ahead."""
    import warp as wp

    p = _procedures(_WARP_OPS[ops_key])
    F2, F3 = wp.array2d(dtype=wp.float32), wp.array3d(dtype=wp.float32)
    keep_row, bulldoze_column, bulldoze_ahead = p.keep_row, p.bulldoze_column, p.bulldoze_ahead

    @wp.kernel(module="unique", enable_backward=False)
    def keep_row_kernel(
        # State in
        height_in: F3,
        # Control
        count_x: int,
        # Out
        kept_out: F3,
    ):
        w, j = wp.tid()
        keep_row(w, j, height_in, count_x, kept_out)

    @wp.kernel(module="unique", enable_backward=False)
    def bulldoze_column_kernel(
        # Model
        cell_size: float, vehicle: F2, bulldoze: F2,
        # State in
        kept_in: F3, height_in: F3, displaced_in: F3,
        # Control
        count_y: int,
        # State out
        height_out: F3, displaced_out: F3,
        # Out
        shares_out: F3,
    ):
        w, i = wp.tid()
        bulldoze_column(w, i, cell_size, vehicle, bulldoze, kept_in, height_in, displaced_in, count_y, height_out,
                        displaced_out, shares_out)

    @wp.kernel(module="unique", enable_backward=False)
    def bulldoze_ahead_kernel(
        # Model
        cell_size: float, vehicle: F2, bulldoze: F2,
        # State in
        motion_in: F2, ledger_in: F2, height_in: F3, displaced_in: F3,
        # In
        shares_in: F3,
        # Control
        count_y: int, count_x: int,
        # State out
        ledger_out: F2, height_out: F3, displaced_out: F3,
    ):
        bulldoze_ahead(wp.tid(), cell_size, vehicle, bulldoze, motion_in, ledger_in, height_in, displaced_in,
                       shares_in, count_y, count_x, ledger_out, height_out, displaced_out)

    return types.SimpleNamespace(keep_row=keep_row_kernel, bulldoze_column=bulldoze_column_kernel,
                                 bulldoze_ahead=bulldoze_ahead_kernel)


_WARP_OPS = {}


class WarpShells:
    """The procedures as Warp kernels over the worlds, on the backend's device (float32 tables)."""

    device = True

    def __init__(self, backend):
        import warp as wp

        key = id(backend.ops)
        _WARP_OPS.setdefault(key, backend.ops)
        self.backend, self.kernels, self._wp = backend, _warp_kernels(key), wp

    def array(self, values: np.ndarray, integer: bool = False):
        return self.backend.from_numpy(values, integer=integer)

    def host(self, array) -> np.ndarray:
        return self.backend.to_numpy(array).astype(float)

    def __getattr__(self, name):
        if name not in PROCEDURES:
            raise AttributeError(name)
        kernel = getattr(self.kernels, name)
        device = self.backend._device

        def run(threads, *arguments):
            self._wp.launch(kernel, dim=threads, inputs=list(arguments), device=device)

        return run


@functools.cache
def _taichi_kernels(ops_key: int):
    """The procedures as Taichi kernels, one a procedure, built once per ``ops``: the Newton step's and the step's
    own."""
    return types.SimpleNamespace(**vars(_taichi_kernels_newton(ops_key)), **vars(_taichi_kernels_motion(ops_key)),
                                 **vars(_taichi_kernels_bulldozing(ops_key)))


@functools.cache
def _taichi_kernels_newton(ops_key: int):
    """place, update, finish: the launches of a Newton step and of the step's finish."""
    import taichi as ti

    p = _procedures(_TAICHI_OPS[ops_key])
    F2, I2 = ti.types.ndarray(dtype=ti.f32, ndim=2), ti.types.ndarray(dtype=ti.i32, ndim=2)
    I3, F3 = ti.types.ndarray(dtype=ti.i32, ndim=3), ti.types.ndarray(dtype=ti.f32, ndim=3)
    place, update, finish = p.place, p.update, p.finish

    @ti.kernel
    def place_kernel(
        # Model
        cell_size: ti.f32, vehicle: F2,
        # State in
        motion_in: F2, unknowns_in: F2,
        # Control
        worlds: ti.i32,
        # Out
        wheel_out: F2, window_out: I2,
    ):
        for w in range(worlds):
            place(w, cell_size, vehicle, motion_in, unknowns_in, worlds, wheel_out, window_out)

    @ti.kernel
    def update_kernel(
        # Model
        cell_size: ti.f32, vehicle: F2, soil_index: I3, soil_table: F3,
        # State in
        motion_in: F2, unknowns_in: F2, delta_in: F2,
        # In
        sums_in: F2,
        # Control
        worlds: ti.i32,
        # State out
        motion_out: F2, unknowns_out: F2, delta_out: F2,
    ):
        for w in range(worlds):
            update(w, cell_size, vehicle, soil_index, soil_table, motion_in, unknowns_in, delta_in, sums_in, worlds,
                   motion_out, unknowns_out, delta_out)

    @ti.kernel
    def finish_kernel(
        # Model
        cell_size: ti.f32, vehicle: F2, soil_index: I3, soil_table: F3,
        # State in
        motion_in: F2, unknowns_in: F2,
        # In
        sums_in: F2, output_in: F2,
        # Control
        worlds: ti.i32,
        # State out
        motion_out: F2,
        # Out
        output_out: F2,
    ):
        for w in range(worlds):
            finish(w, cell_size, vehicle, soil_index, soil_table, motion_in, unknowns_in, sums_in, output_in, worlds,
                   motion_out, output_out)

    return types.SimpleNamespace(place=place_kernel, update=update_kernel, finish=finish_kernel)


@functools.cache
def _taichi_kernels_motion(ops_key: int):
    """place_ruts, advance, conditions: the soil update's slots and the move to the next step."""
    import taichi as ti

    p = _procedures(_TAICHI_OPS[ops_key])
    F2, I2 = ti.types.ndarray(dtype=ti.f32, ndim=2), ti.types.ndarray(dtype=ti.i32, ndim=2)
    place_ruts, advance, conditions = p.place_ruts, p.advance, p.conditions

    @ti.kernel
    def place_ruts_kernel(
        # Model
        cell_size: ti.f32, vehicle: F2,
        # State in
        motion_in: F2, unknowns_in: F2,
        # Control
        worlds: ti.i32,
        # State out
        motion_out: F2,
        # Out
        wheel_out: F2, window_out: I2,
    ):
        for w in range(worlds):
            place_ruts(w, cell_size, vehicle, motion_in, unknowns_in, worlds, motion_out, wheel_out, window_out)

    @ti.kernel
    def advance_kernel(
        # Model
        cell_size: ti.f32, vehicle: F2, slips: F2, slopes: F2,
        # State in
        motion_in: F2,
        # Control
        worlds: ti.i32,
        # State out
        motion_out: F2,
    ):
        for w in range(worlds):
            advance(w, cell_size, vehicle, slips, slopes, motion_in, worlds, motion_out)

    @ti.kernel
    def conditions_kernel(
        # Model
        cell_size: ti.f32, vehicle: F2, slips: F2, slopes: F2,
        # State in
        motion_in: F2,
        # Control
        worlds: ti.i32,
        # State out
        motion_out: F2,
    ):
        for w in range(worlds):
            conditions(w, cell_size, vehicle, slips, slopes, motion_in, worlds, motion_out)

    return types.SimpleNamespace(place_ruts=place_ruts_kernel, advance=advance_kernel,
                                 conditions=conditions_kernel)


@functools.cache
def _taichi_kernels_bulldozing(ops_key: int):
    """keep_row, bulldoze_column, bulldoze_ahead: the heights kept before the ruts, the berms, what goes ahead."""
    import taichi as ti

    p = _procedures(_TAICHI_OPS[ops_key])
    F2, F3 = ti.types.ndarray(dtype=ti.f32, ndim=2), ti.types.ndarray(dtype=ti.f32, ndim=3)
    keep_row, bulldoze_column, bulldoze_ahead = p.keep_row, p.bulldoze_column, p.bulldoze_ahead

    @ti.kernel
    def keep_row_kernel(
        # State in
        height_in: F3,
        # Control
        count_x: ti.i32,
        # Out
        kept_out: F3,
    ):
        for w, j in ti.ndrange(height_in.shape[0], height_in.shape[1]):
            keep_row(w, j, height_in, count_x, kept_out)

    @ti.kernel
    def bulldoze_column_kernel(
        # Model
        cell_size: ti.f32, vehicle: F2, bulldoze: F2,
        # State in
        kept_in: F3, height_in: F3, displaced_in: F3,
        # Control
        count_y: ti.i32,
        # State out
        height_out: F3, displaced_out: F3,
        # Out
        shares_out: F3,
    ):
        for w, i in ti.ndrange(kept_in.shape[0], kept_in.shape[2]):
            bulldoze_column(w, i, cell_size, vehicle, bulldoze, kept_in, height_in, displaced_in, count_y,
                            height_out, displaced_out, shares_out)

    @ti.kernel
    def bulldoze_ahead_kernel(
        # Model
        cell_size: ti.f32, vehicle: F2, bulldoze: F2,
        # State in
        motion_in: F2, ledger_in: F2, height_in: F3, displaced_in: F3,
        # In
        shares_in: F3,
        # Control
        count_y: ti.i32, count_x: ti.i32,
        # State out
        ledger_out: F2, height_out: F3, displaced_out: F3,
    ):
        for w in range(shares_in.shape[0]):
            bulldoze_ahead(w, cell_size, vehicle, bulldoze, motion_in, ledger_in, height_in, displaced_in,
                           shares_in, count_y, count_x, ledger_out, height_out, displaced_out)

    return types.SimpleNamespace(keep_row=keep_row_kernel, bulldoze_column=bulldoze_column_kernel,
                                 bulldoze_ahead=bulldoze_ahead_kernel)


_TAICHI_OPS = {}


class TaichiShells:
    """The procedures as Taichi kernels over the worlds, on Taichi's device (float32 tables)."""

    device = True

    def __init__(self, backend):
        key = id(backend.ops)
        _TAICHI_OPS.setdefault(key, backend.ops)
        self.backend, self.kernels = backend, _taichi_kernels(key)

    def array(self, values: np.ndarray, integer: bool = False):
        return self.backend.from_numpy(values, integer=integer)

    def host(self, array) -> np.ndarray:
        return self.backend.to_numpy(array).astype(float)

    def __getattr__(self, name):
        if name not in PROCEDURES:
            raise AttributeError(name)
        kernel = getattr(self.kernels, name)

        def run(worlds: int, *arguments):
            kernel(*arguments)

        return run


def shells_for(backend, on_device: bool | None = None):
    """The shells of ``backend``: its own kernels (Warp's, Taichi's, on any device) unless ``on_device`` is
    False; NumPy's on the host."""
    if on_device is False or backend.name == "numpy":
        return HostShells()
    return WarpShells(backend) if backend.name == "warp" else TaichiShells(backend)


__all__ = ["HostShells", "TaichiShells", "WarpShells", "shells_for"]
