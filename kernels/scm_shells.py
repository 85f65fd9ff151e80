"""SCM's node law (``physics/scm_node``) as Warp or Taichi kernels: a batch of single-wheel rigs
(``simulation.scm_rig``) stepping on the device, five launches a time step and no host round trip:

1. ``patch_rows`` (a thread a node row of a world's window) and ``patch`` (a thread a world): the span of the nodes
   the wheel's rays hit, Bekker's 1/b;
2. ``nodes`` (a thread a node of a world's window): S1-S5, the node's new state and its force and moment;
3. ``row_sums`` (a thread a node row) and ``body`` (a thread a world): the forces summed in order (the same bits every
   run), the wheel's vertical motion a semi-implicit Euler step, its row of the time series.

A world's window is the node columns within a radius and two cells of its axle (all worlds travel at one speed).
"""

import functools

import numpy as np

from terrasim.kernels.physics import scm_node as S

ROW_FIELDS = ("time_s", "x_m", "sinkage_m", "drawbar_pull_N", "vertical_force_N", "torque_Nm", "bekker_b_m")
# a world's wheel row (``wheel`` table): centre x, z, vertical speed, omega, 1/b, and the last step's sums
WHEEL_X, WHEEL_Z, WHEEL_VZ, WHEEL_OMEGA, WHEEL_ONE_OVER_B, WHEEL_FX, WHEEL_FZ, WHEEL_MY = range(8)
WHEEL_COUNT = 8
# the rig's constants (``rig`` table, one row): the soil under SCM's names, the wheel, the control
RIG_FIELDS = ("Kphi", "Kc", "n", "cohesion", "mu", "janosi", "elastic_K", "damping_R", "radius", "width", "speed",
              "load", "mass", "dt", "test_up", "test_down", "fixed_b", "cell_size")
RIG_KPHI, RIG_KC, RIG_N, RIG_COHESION, RIG_MU, RIG_JANOSI, RIG_K, RIG_R, RIG_RADIUS, RIG_WIDTH, RIG_SPEED, RIG_LOAD, \
    RIG_MASS, RIG_DT, RIG_TEST_UP, RIG_TEST_DOWN, RIG_FIXED_B, RIG_CELL = range(len(RIG_FIELDS))


@functools.cache
def warp_rig_kernels(ops_key: int):
    """The three kernels, compiled once per ``ops``."""
    import warp as wp

    law = S.make_scm_nodes(_WARP_OPS[ops_key])
    ray_hit, node_contact, patch_one_over_b = law.ray_hit, law.node_contact, law.patch_one_over_b
    F1, F2, F3 = wp.array(dtype=wp.float32), wp.array2d(dtype=wp.float32), wp.array3d(dtype=wp.float32)

    @wp.func
    def window_start(centre_x: float, radius: float, cell_size: float) -> int:
        return wp.max(int(wp.floor((centre_x - radius) / cell_size)) - 2, 0)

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
        cell, radius = rig[RIG_CELL], rig[RIG_RADIUS]
        i0 = window_start(wheel_in[w, WHEEL_X], radius, cell)
        x_low, x_high, hits = float(1e30), float(-1e30), float(0.0)
        for k in range(window):
            i = wp.min(i0 + k, level_in.shape[2] - 1)
            x = float(i) * cell
            hit, bottom = ray_hit(x, ys[j], level_in[w, j, i], wheel_in[w, WHEEL_X], 0.0, wheel_in[w, WHEEL_Z],
                                  radius, rig[RIG_WIDTH], rig[RIG_TEST_UP], rig[RIG_TEST_DOWN])
            if hit > 0.5:
                x_low = wp.min(x_low, x)
                x_high = wp.max(x_high, x)
                hits = 1.0
        spans_out[w, j, 0] = x_low
        spans_out[w, j, 1] = x_high
        spans_out[w, j, 2] = hits

    @wp.kernel(module="unique", enable_backward=False)
    def patch_kernel(
        # Model
        rig: F1, ys: F1,
        # In
        spans_in: F3,
        # State out
        wheel_out: F2,
    ):
        w = wp.tid()
        x_low, x_high, y_low, y_high = float(1e30), float(-1e30), float(1e30), float(-1e30)
        for j in range(spans_in.shape[1]):
            if spans_in[w, j, 2] > 0.5:
                x_low = wp.min(x_low, spans_in[w, j, 0])
                x_high = wp.max(x_high, spans_in[w, j, 1])
                y_low = wp.min(y_low, ys[j])
                y_high = wp.max(y_high, ys[j])
        wheel_out[w, WHEEL_ONE_OVER_B] = wp.where(rig[RIG_FIXED_B] > 0.5, 1.0 / rig[RIG_WIDTH],
                                                  patch_one_over_b(x_low, x_high, y_low, y_high))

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
        cell, radius = rig[RIG_CELL], rig[RIG_RADIUS]
        i = window_start(wheel_in[w, WHEEL_X], radius, cell) + k
        if i >= level_in.shape[2]:
            force_out[w, j * window + k, 0] = 0.0
            force_out[w, j * window + k, 1] = 0.0
            force_out[w, j * window + k, 2] = 0.0
            return
        x = float(i) * cell
        hit, bottom = ray_hit(x, ys[j], level_in[w, j, i], wheel_in[w, WHEEL_X], 0.0, wheel_in[w, WHEEL_Z], radius,
                              rig[RIG_WIDTH], rig[RIG_TEST_UP], rig[RIG_TEST_DOWN])
        node = node_contact(x, cell, 0.0, rig[RIG_KPHI], rig[RIG_KC], rig[RIG_N], rig[RIG_COHESION], rig[RIG_MU],
                            rig[RIG_JANOSI], rig[RIG_K], rig[RIG_R], wheel_in[w, WHEEL_X], wheel_in[w, WHEEL_Z],
                            rig[RIG_SPEED], wheel_in[w, WHEEL_VZ], wheel_in[w, WHEEL_OMEGA],
                            wheel_in[w, WHEEL_ONE_OVER_B], rig[RIG_DT], hit, bottom,
                            level_in[w, j, i], plastic_in[w, j, i], yield_in[w, j, i], shear_in[w, j, i])
        level_out[w, j, i] = node[S.NODE_LEVEL]
        plastic_out[w, j, i] = node[S.NODE_SINKAGE_PLASTIC]
        yield_out[w, j, i] = node[S.NODE_SIGMA_YIELD]
        shear_out[w, j, i] = node[S.NODE_SHEAR]
        force_out[w, j * window + k, 0] = node[S.NODE_FORCE_X]
        force_out[w, j * window + k, 1] = node[S.NODE_FORCE_Z]
        force_out[w, j * window + k, 2] = node[S.NODE_MOMENT_Y]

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
        fx, fz, my = float(0.0), float(0.0), float(0.0)
        for k in range(window):  # in order: the same sums every run
            fx += force_in[w, j * window + k, 0]
            fz += force_in[w, j * window + k, 1]
            my += force_in[w, j * window + k, 2]
        sums_out[w, j, 0] = fx
        sums_out[w, j, 1] = fz
        sums_out[w, j, 2] = my

    @wp.kernel(module="unique", enable_backward=False)
    def body_kernel(
        # Model
        rig: F1,
        # State in
        wheel_in: F2,
        # In
        sums_in: F3,
        # Control
        step: int,
        # State out (the same array: a thread a world, in place)
        wheel_out: F2,
        # Out
        rows_out: F3,
    ):
        w = wp.tid()
        fx, fz, my = float(0.0), float(0.0), float(0.0)
        for j in range(sums_in.shape[1]):  # the rows' sums, in order
            fx += sums_in[w, j, 0]
            fz += sums_in[w, j, 1]
            my += sums_in[w, j, 2]
        dt, radius = rig[RIG_DT], rig[RIG_RADIUS]
        vz = wheel_in[w, WHEEL_VZ] + dt * (fz - rig[RIG_LOAD]) / rig[RIG_MASS]  # semi-implicit Euler
        z = wheel_in[w, WHEEL_Z] + dt * vz
        x = wheel_in[w, WHEEL_X] + dt * rig[RIG_SPEED]
        wheel_out[w, WHEEL_VZ] = vz
        wheel_out[w, WHEEL_Z] = z
        wheel_out[w, WHEEL_X] = x
        wheel_out[w, WHEEL_FX] = fx
        wheel_out[w, WHEEL_FZ] = fz
        wheel_out[w, WHEEL_MY] = my
        rows_out[step, w, 0] = float(step + 1) * dt
        rows_out[step, w, 1] = x
        rows_out[step, w, 2] = radius - z
        rows_out[step, w, 3] = fx
        rows_out[step, w, 4] = fz
        rows_out[step, w, 5] = -my
        rows_out[step, w, 6] = 1.0 / wp.max(wheel_in[w, WHEEL_ONE_OVER_B], 1e-12)

    return patch_rows_kernel, patch_kernel, nodes_kernel, row_sums_kernel, body_kernel


@functools.cache
def taichi_rig_kernels(ops_key: int):
    """The five kernels in Taichi (the same stages as Warp's), built once per ``ops``."""
    import taichi as ti

    law = S.make_scm_nodes(_TAICHI_OPS[ops_key])
    ray_hit, node_contact, patch_one_over_b = law.ray_hit, law.node_contact, law.patch_one_over_b
    F1, F2 = ti.types.ndarray(dtype=ti.f32, ndim=1), ti.types.ndarray(dtype=ti.f32, ndim=2)
    F3 = ti.types.ndarray(dtype=ti.f32, ndim=3)

    @ti.func
    def window_start(centre_x, radius, cell_size):
        return ti.max(ti.cast(ti.floor((centre_x - radius) / cell_size), ti.i32) - 2, 0)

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
            cell, radius = rig[RIG_CELL], rig[RIG_RADIUS]
            i0 = window_start(wheel_in[w, WHEEL_X], radius, cell)
            x_low, x_high, hits = 1e30, -1e30, 0.0
            for k in range(window):
                i = ti.min(i0 + k, level_in.shape[2] - 1)
                x = ti.cast(i, ti.f32) * cell
                hit, bottom = ray_hit(x, ys[j], level_in[w, j, i], wheel_in[w, WHEEL_X], 0.0,
                                      wheel_in[w, WHEEL_Z], radius, rig[RIG_WIDTH], rig[RIG_TEST_UP],
                                      rig[RIG_TEST_DOWN])
                if hit > 0.5:
                    x_low = ti.min(x_low, x)
                    x_high = ti.max(x_high, x)
                    hits = 1.0
            spans_out[w, j, 0] = x_low
            spans_out[w, j, 1] = x_high
            spans_out[w, j, 2] = hits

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
            x_low, x_high, y_low, y_high = 1e30, -1e30, 1e30, -1e30
            for j in range(spans_in.shape[1]):
                if spans_in[w, j, 2] > 0.5:
                    x_low = ti.min(x_low, spans_in[w, j, 0])
                    x_high = ti.max(x_high, spans_in[w, j, 1])
                    y_low = ti.min(y_low, ys[j])
                    y_high = ti.max(y_high, ys[j])
            wheel_out[w, WHEEL_ONE_OVER_B] = ti.select(rig[RIG_FIXED_B] > 0.5, 1.0 / rig[RIG_WIDTH],
                                                       patch_one_over_b(x_low, x_high, y_low, y_high))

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
            cell, radius = rig[RIG_CELL], rig[RIG_RADIUS]
            i = window_start(wheel_in[w, WHEEL_X], radius, cell) + k
            q = j * window + k
            force_out[w, q, 0] = 0.0
            force_out[w, q, 1] = 0.0
            force_out[w, q, 2] = 0.0
            if i < level_in.shape[2]:
                x = ti.cast(i, ti.f32) * cell
                hit, bottom = ray_hit(x, ys[j], level_in[w, j, i], wheel_in[w, WHEEL_X], 0.0, wheel_in[w, WHEEL_Z],
                                      radius, rig[RIG_WIDTH], rig[RIG_TEST_UP], rig[RIG_TEST_DOWN])
                node = node_contact(x, cell, 0.0, rig[RIG_KPHI], rig[RIG_KC], rig[RIG_N], rig[RIG_COHESION],
                                    rig[RIG_MU], rig[RIG_JANOSI], rig[RIG_K], rig[RIG_R], wheel_in[w, WHEEL_X],
                                    wheel_in[w, WHEEL_Z], rig[RIG_SPEED], wheel_in[w, WHEEL_VZ],
                                    wheel_in[w, WHEEL_OMEGA], wheel_in[w, WHEEL_ONE_OVER_B], rig[RIG_DT], hit,
                                    bottom, level_in[w, j, i], plastic_in[w, j, i], yield_in[w, j, i],
                                    shear_in[w, j, i])
                level_out[w, j, i] = node[S.NODE_LEVEL]
                plastic_out[w, j, i] = node[S.NODE_SINKAGE_PLASTIC]
                yield_out[w, j, i] = node[S.NODE_SIGMA_YIELD]
                shear_out[w, j, i] = node[S.NODE_SHEAR]
                force_out[w, q, 0] = node[S.NODE_FORCE_X]
                force_out[w, q, 1] = node[S.NODE_FORCE_Z]
                force_out[w, q, 2] = node[S.NODE_MOMENT_Y]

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
            fx, fz, my = 0.0, 0.0, 0.0
            for k in range(window):  # in order: the same sums every run
                fx += force_in[w, j * window + k, 0]
                fz += force_in[w, j * window + k, 1]
                my += force_in[w, j * window + k, 2]
            sums_out[w, j, 0] = fx
            sums_out[w, j, 1] = fz
            sums_out[w, j, 2] = my

    @ti.kernel
    def body_kernel(
        # Model
        rig: F1,
        # State in
        wheel_in: F2,
        # In
        sums_in: F3,
        # Control
        step: ti.i32,
        # State out (the same array: a thread a world, in place)
        wheel_out: F2,
        # Out
        rows_out: F3,
    ):
        for w in range(sums_in.shape[0]):
            fx, fz, my = 0.0, 0.0, 0.0
            for j in range(sums_in.shape[1]):  # the rows' sums, in order
                fx += sums_in[w, j, 0]
                fz += sums_in[w, j, 1]
                my += sums_in[w, j, 2]
            dt, radius = rig[RIG_DT], rig[RIG_RADIUS]
            vz = wheel_in[w, WHEEL_VZ] + dt * (fz - rig[RIG_LOAD]) / rig[RIG_MASS]  # semi-implicit Euler
            z = wheel_in[w, WHEEL_Z] + dt * vz
            x = wheel_in[w, WHEEL_X] + dt * rig[RIG_SPEED]
            wheel_out[w, WHEEL_VZ] = vz
            wheel_out[w, WHEEL_Z] = z
            wheel_out[w, WHEEL_X] = x
            wheel_out[w, WHEEL_FX] = fx
            wheel_out[w, WHEEL_FZ] = fz
            wheel_out[w, WHEEL_MY] = my
            rows_out[step, w, 0] = ti.cast(step + 1, ti.f32) * dt
            rows_out[step, w, 1] = x
            rows_out[step, w, 2] = radius - z
            rows_out[step, w, 3] = fx
            rows_out[step, w, 4] = fz
            rows_out[step, w, 5] = -my
            rows_out[step, w, 6] = 1.0 / ti.max(wheel_in[w, WHEEL_ONE_OVER_B], 1e-12)

    return patch_rows_kernel, patch_kernel, nodes_kernel, row_sums_kernel, body_kernel


_WARP_OPS, _TAICHI_OPS = {}, {}


def _stages(backend):
    """The five stages as calls ``stage(dim, *arguments)`` on ``backend`` (Warp: launches; Taichi: kernel calls)."""
    key = id(backend.ops)
    if backend.name == "warp":
        import warp as wp

        _WARP_OPS.setdefault(key, backend.ops)
        kernels = warp_rig_kernels(key)
        return [lambda dim, *arguments, kernel=kernel: wp.launch(kernel, dim=dim, inputs=list(arguments),
                                                               device=backend.device) for kernel in kernels]
    _TAICHI_OPS.setdefault(key, backend.ops)
    return [lambda dim, *arguments, kernel=kernel: kernel(*arguments) for kernel in taichi_rig_kernels(key)]


def run_device_rig(backend, rig_values: np.ndarray, ys: np.ndarray, shape: tuple[int, int, int], window: int,
                   wheel: np.ndarray, steps: int, progress=None) -> np.ndarray:
    """``steps`` time steps of the worlds' rigs on ``backend``'s device (Warp or Taichi): the rows (steps, worlds,
    ``ROW_FIELDS``)."""
    patch_rows, patch, nodes, row_sums, body = _stages(backend)
    rig, ys_device, wheel_device = (backend.from_numpy(np.asarray(values, dtype=float))
                                    for values in (rig_values, ys, wheel))
    state = [backend.zeros(shape) for _ in range(4)]  # level, plastic sinkage, yield pressure, shear displacement
    worlds, rows_count = shape[0], shape[1]
    forces = backend.zeros((worlds, rows_count * window, 3))
    spans, sums = backend.zeros((worlds, rows_count, 3)), backend.zeros((worlds, rows_count, 3))
    rows = backend.zeros((steps, worlds, len(ROW_FIELDS)))
    every = max(steps // 100, 1)
    for step in range(steps):
        patch_rows((worlds, rows_count), rig, ys_device, state[0], wheel_device, window, spans)
        patch(worlds, rig, ys_device, spans, wheel_device)
        nodes((worlds, rows_count, window), rig, ys_device, *state, wheel_device, window, *state, forces)
        row_sums((worlds, rows_count), forces, window, sums)
        body(worlds, rig, wheel_device, sums, step, wheel_device, rows)
        if progress is not None and (step + 1) % every == 0:
            progress(step + 1, steps)
    return backend.to_numpy(rows)


__all__ = ["run_device_rig", "ROW_FIELDS", "RIG_FIELDS", "WHEEL_COUNT"]
