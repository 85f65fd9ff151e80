"""SCM's rig step (``physics/scm_rig_step``) as Warp or Taichi kernels: a batch of single-wheel rigs
(``simulation.scm_rig``) stepping on the device, five launches a time step and no host round trip:

1. ``patch_row`` (a thread a node row of a world's window) and ``patch`` (a thread a world): the span of the nodes
   the wheel's rays hit, Bekker's 1/b;
2. ``node`` (a thread a node of a world's window): S0-S5, the node's new state and its force and moment;
3. ``row_sum`` (a thread a node row) and ``body`` (a thread a world): the forces summed in order (the same bits every
   run), the wheel's vertical motion a semi-implicit Euler step, its row of the time series.
"""

import functools

import numpy as np

from terrasim.kernels.backends.base import Graphs
from terrasim.kernels.physics import scm_rig_step as R

ROW_FIELDS, RIG_FIELDS, WHEEL_COUNT = R.ROW_FIELDS, R.RIG_FIELDS, R.WHEEL_COUNT
WHEEL_X, WHEEL_Z, WHEEL_OMEGA = R.WHEEL_X, R.WHEEL_Z, R.WHEEL_OMEGA


def _ndarrays(ti) -> tuple:
    """Taichi's 1-, 2- and 3-D float32 ndarray types."""
    return tuple(ti.types.ndarray(dtype=ti.f32, ndim=n) for n in (1, 2, 3))


def _stage_functions(ops_key: int) -> tuple:
    """The five stages compiled for the backend's ``ops``."""
    p = R.make_scm_rig_step(_OPS[ops_key])
    return p.patch_row, p.patch, p.node, p.row_sum, p.body


@functools.cache
def warp_rig_kernels(ops_key: int):
    """The five stages as Warp kernels, compiled once per ``ops``."""
    import warp as wp

    patch_row, patch, node, row_sum, body = _stage_functions(ops_key)
    F1, F2, F3 = wp.array(dtype=wp.float32), wp.array2d(dtype=wp.float32), wp.array3d(dtype=wp.float32)

    @wp.kernel(module="unique", enable_backward=False)
    def patch_rows_kernel(
        # Model
        rig: F1, ys: F1,
        # State in
        level_in: F3, wheel_in: F2,
        # Control
        window: int,
        # Out
        spans_out: F3,
    ):
        w, j = wp.tid()
        patch_row(w, j, rig, ys, level_in, wheel_in, window, spans_out)

    @wp.kernel(module="unique", enable_backward=False)
    def patch_kernel(
        # Model
        rig: F1, ys: F1,
        # In
        spans_in: F3,
        # State out
        wheel_out: F2,
    ):
        patch(wp.tid(), rig, ys, spans_in, wheel_out)

    @wp.kernel(module="unique", enable_backward=False)
    def nodes_kernel(
        # Model
        rig: F1, ys: F1,
        # State in
        level_in: F3, plastic_in: F3, yield_in: F3, shear_in: F3, wheel_in: F2,
        # Control
        window: int,
        # State out (the same arrays: a thread a node, in place)
        level_out: F3, plastic_out: F3, yield_out: F3, shear_out: F3,
        # Out
        force_out: F3,
    ):
        w, j, k = wp.tid()
        node(w, j, k, rig, ys, level_in, plastic_in, yield_in, shear_in, wheel_in, window, level_out, plastic_out,
             yield_out, shear_out, force_out)

    @wp.kernel(module="unique", enable_backward=False)
    def row_sums_kernel(
        # In
        force_in: F3,
        # Control
        window: int,
        # Out
        sums_out: F3,
    ):
        w, j = wp.tid()
        row_sum(w, j, force_in, window, sums_out)

    @wp.kernel(module="unique", enable_backward=False)
    def body_kernel(
        # Model
        rig: F1,
        # State in
        wheel_in: F2,
        # In
        sums_in: F3,
        # State out (the same array: a thread a world, in place)
        wheel_out: F2,
        # Out
        rows_out: F3,
    ):
        body(wp.tid(), rig, wheel_in, sums_in, wheel_out, rows_out)

    return patch_rows_kernel, patch_kernel, nodes_kernel, row_sums_kernel, body_kernel


@functools.cache
def taichi_rig_kernels(ops_key: int):
    """The five stages as Taichi kernels, built once per ``ops``."""
    import taichi as ti

    (patch_row, patch, node, row_sum, body), (F1, F2, F3) = _stage_functions(ops_key), _ndarrays(ti)

    @ti.kernel
    def patch_rows_kernel(
        # Model
        rig: F1, ys: F1,
        # State in
        level_in: F3, wheel_in: F2,
        # Control
        window: ti.i32,
        # Out
        spans_out: F3,
    ):
        for w, j in ti.ndrange(level_in.shape[0], level_in.shape[1]):
            patch_row(w, j, rig, ys, level_in, wheel_in, window, spans_out)

    @ti.kernel
    def patch_kernel(
        # Model
        rig: F1, ys: F1,
        # In
        spans_in: F3,
        # State out
        wheel_out: F2,
    ):
        for w in range(spans_in.shape[0]):
            patch(w, rig, ys, spans_in, wheel_out)

    @ti.kernel
    def nodes_kernel(
        # Model
        rig: F1, ys: F1,
        # State in
        level_in: F3, plastic_in: F3, yield_in: F3, shear_in: F3, wheel_in: F2,
        # Control
        window: ti.i32,
        # State out (the same arrays: a thread a node, in place)
        level_out: F3, plastic_out: F3, yield_out: F3, shear_out: F3,
        # Out
        force_out: F3,
    ):
        for w, j, k in ti.ndrange(level_in.shape[0], level_in.shape[1], window):
            node(w, j, k, rig, ys, level_in, plastic_in, yield_in, shear_in, wheel_in, window, level_out,
                 plastic_out, yield_out, shear_out, force_out)

    @ti.kernel
    def row_sums_kernel(
        # In
        force_in: F3,
        # Control
        window: ti.i32,
        # Out
        sums_out: F3,
    ):
        for w, j in ti.ndrange(sums_out.shape[0], sums_out.shape[1]):
            row_sum(w, j, force_in, window, sums_out)

    @ti.kernel
    def body_kernel(
        # Model
        rig: F1,
        # State in
        wheel_in: F2,
        # In
        sums_in: F3,
        # State out (the same array: a thread a world, in place)
        wheel_out: F2,
        # Out
        rows_out: F3,
    ):
        for w in range(sums_in.shape[0]):
            body(w, rig, wheel_in, sums_in, wheel_out, rows_out)

    return patch_rows_kernel, patch_kernel, nodes_kernel, row_sums_kernel, body_kernel


_OPS = {}
BLOCK_STEPS = 50  # time steps a captured graph holds (a replay a block; progress between blocks)


def _stages(backend):
    """The five stages as calls ``stage(dim, *arguments)`` on ``backend`` (Warp: launches; Taichi: kernel calls)."""
    key = (backend.name, id(backend.ops))
    _OPS.setdefault(key, backend.ops)
    if backend.name == "warp":
        import warp as wp

        return [lambda dim, *arguments, kernel=kernel: wp.launch(kernel, dim=dim, inputs=list(arguments),
                                                               device=backend.device)
                for kernel in warp_rig_kernels(key)]
    return [lambda dim, *arguments, kernel=kernel: kernel(*arguments) for kernel in taichi_rig_kernels(key)]


def run_device_rig(backend, rig_values: np.ndarray, ys: np.ndarray, shape: tuple[int, int, int], window: int,
                   wheel: np.ndarray, steps: int, progress=None, level: np.ndarray | None = None) -> np.ndarray:
    """``steps`` time steps of the worlds' rigs on ``backend``'s device (Warp or Taichi): the rows (steps, worlds,
    ``ROW_FIELDS``)."""
    patch_rows, patch, nodes, row_sums, body = _stages(backend)
    rig, ys_device, wheel_device = (backend.from_numpy(np.asarray(values, dtype=float))
                                    for values in (rig_values, ys, wheel))
    # level (the initial terrain's, or level), plastic sinkage, yield pressure, shear displacement
    state = [backend.zeros(shape) if level is None else backend.from_numpy(level), *(backend.zeros(shape)
                                                                                    for _ in range(3))]
    worlds, rows_count = shape[0], shape[1]
    forces = backend.zeros((worlds, rows_count * window, 3))
    spans, sums = backend.zeros((worlds, rows_count, 3)), backend.zeros((worlds, rows_count, 3))
    rows = backend.zeros((steps, worlds, len(ROW_FIELDS)))
    def one_step():
        patch_rows((worlds, rows_count), rig, ys_device, state[0], wheel_device, window, spans)
        patch(worlds, rig, ys_device, spans, wheel_device)
        nodes((worlds, rows_count, window), rig, ys_device, *state, wheel_device, window, *state, forces)
        row_sums((worlds, rows_count), forces, window, sums)
        body(worlds, rig, wheel_device, sums, wheel_device, rows)

    def block():
        for _ in range(every):
            one_step()

    every = max(min(steps // 100, BLOCK_STEPS), 1)
    graphs = Graphs(backend)
    for k in range(steps // every):  # blocks of ``every`` steps: the first launched, the others its captured graph
        graphs.launch("block", block)
        if progress is not None:
            progress((k + 1) * every, steps)
    for _ in range(steps % every):
        one_step()
    return backend.to_numpy(rows)


__all__ = ["run_device_rig", "ROW_FIELDS", "RIG_FIELDS", "WHEEL_COUNT"]
