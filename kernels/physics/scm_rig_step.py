"""A time step of SCM's wheels on a device (``kernels/scm_shells.py``), written once against ``ops``: stages, each a
procedure of one thread's index (a wheel, a wheel's node row, a node of its window), reading and writing the
tables. A single-wheel rig's world holds one wheel; a vehicle's world (``scm_vehicle_step``) two on one node grid,
wheel q of world q // wheels. The NumPy host rig (``simulation.scm_rig``) and traverse take the same law
(``scm_node``) over whole arrays.

Tables: ``rig`` (``RIG_FIELDS``: the soil under SCM's names, the grid, the rig's own wheel and control), ``wheel`` (a
row a wheel: ``WHEEL_*``), the node state (level, plastic sinkage, yield pressure, shear displacement: worlds x
rows x columns), ``forces`` (a wheel's window, node by node), ``spans`` and ``sums`` (a wheel's node rows), ``rows``
(the rig's time series: steps x worlds x ``ROW_FIELDS``). A wheel's window is the node columns from two cells
behind its rim (``window_start``); the grid is long enough that a window never passes its end.
"""

import math
import types

from terrasim.kernels.physics import scm_node as S

ROW_FIELDS = ("time_s", "x_m", "sinkage_m", "drawbar_pull_N", "vertical_force_N", "torque_Nm", "bekker_b_m")
# WHEEL_STEP: the steps taken, the row the next one writes (on the device: a captured step replays as it is);
# WHEEL_LOW, _HIGH, _SPIN0: a towed wheel's spin bracket and its spin at the step's start (``scm_vehicle_step``)
WHEEL_FIELDS = ("x", "z", "vx", "vz", "omega", "one_over_b", "fx", "fz", "my", "step", "radius", "width", "low",
                "high", "spin0")
WHEEL_X, WHEEL_Z, WHEEL_VX, WHEEL_VZ, WHEEL_OMEGA, WHEEL_ONE_OVER_B, WHEEL_FX, WHEEL_FZ, WHEEL_MY, WHEEL_STEP, \
    WHEEL_RADIUS, WHEEL_WIDTH, WHEEL_LOW, WHEEL_HIGH, WHEEL_SPIN0 = range(len(WHEEL_FIELDS))
WHEEL_COUNT = len(WHEEL_FIELDS)
# the bin's slope: its initial level rises by slope_tan along x, its normal (normal_x, normal_z) in the x-z plane;
# x0: the first node column's x (a rig's bin: 0; a traverse's grid: half a cell)
RIG_FIELDS = ("Kphi", "Kc", "n", "cohesion", "mu", "janosi", "elastic_K", "damping_R", "radius", "width", "speed",
              "load", "mass", "dt", "test_up", "test_down", "fixed_b", "cell_size", "slope_tan", "normal_x", "normal_z",
              "x0")
RIG_KPHI, RIG_KC, RIG_N, RIG_COHESION, RIG_MU, RIG_JANOSI, RIG_K, RIG_R, RIG_RADIUS, RIG_WIDTH, RIG_SPEED, RIG_LOAD, \
    RIG_MASS, RIG_DT, RIG_TEST_UP, RIG_TEST_DOWN, RIG_FIXED_B, RIG_CELL, RIG_SLOPE_TAN, RIG_NORMAL_X, \
    RIG_NORMAL_Z, RIG_X0 = range(len(RIG_FIELDS))
FORCE_COUNT = 3  # a node's F_x, F_z, M_y
FAR = 1e30  # [m] a span's start before any hit


def window_columns(radius: float, cell_size: float) -> int:
    """A wheel's window on the device: the node columns from two cells behind its rim to three ahead of it."""
    return 2 * math.ceil(radius / cell_size) + 5


def make_scm_rig_step(ops) -> types.SimpleNamespace:
    """The stages compiled for ``ops``."""
    law = S.make_scm_nodes(ops)
    ray_hit, node_contact, patch_one_over_b = law.ray_hit, law.node_contact, law.patch_one_over_b

    @ops.func
    def window_start(centre_x: float, radius: float, cell_size: float, x0: float) -> int:
        return ops.max(ops.floor_index((centre_x - radius - x0) / cell_size) - 2, 0)

    @ops.func
    def window_column(q: int, k: int, rig: ops.array1d_f, wheel_in: ops.array2d_f, columns: int) -> int:
        """The node column of wheel q's window's k-th."""
        i0 = window_start(wheel_in[q, WHEEL_X], wheel_in[q, WHEEL_RADIUS], rig[RIG_CELL], rig[RIG_X0])
        return ops.min(i0 + k, columns - 1)

    @ops.func
    def patch_row(q: int, j: int, wheels: int, rig: ops.array1d_f, ys: ops.array1d_f, level_in: ops.array3d_f,
                  wheel_in: ops.array2d_f, window: int, spans_out: ops.array3d_f):
        """Row j of wheel q's window: the span [x_low, x_high] of the nodes its rays hit, and whether any."""
        w = q // wheels
        x_low = float(FAR)
        x_high = float(-FAR)
        hits = float(0.0)
        for k in range(window):
            i = window_column(q, k, rig, wheel_in, level_in.shape[2])
            x = rig[RIG_X0] + ops.real(i) * rig[RIG_CELL]
            hit, bottom = ray_hit(x, ys[j], level_in[w, j, i], wheel_in[q, WHEEL_X], 0.0, wheel_in[q, WHEEL_Z],
                                  wheel_in[q, WHEEL_RADIUS], wheel_in[q, WHEEL_WIDTH], rig[RIG_TEST_UP],
                                  rig[RIG_TEST_DOWN])
            x_low = ops.where(hit > 0.5, ops.min(x_low, x), x_low)
            x_high = ops.where(hit > 0.5, ops.max(x_high, x), x_high)
            hits = ops.max(hits, hit)
        spans_out[q, j, 0] = x_low
        spans_out[q, j, 1] = x_high
        spans_out[q, j, 2] = hits
        return 0

    @ops.func
    def patch(q: int, rig: ops.array1d_f, ys: ops.array1d_f, spans_in: ops.array3d_f, wheel_out: ops.array2d_f):
        """Wheel q's 1/b: its width's, or the patch rule over its rows' spans (S5)."""
        x_low = float(FAR)
        x_high = float(-FAR)
        y_low = float(FAR)
        y_high = float(-FAR)
        for j in range(spans_in.shape[1]):
            hit = spans_in[q, j, 2]
            x_low = ops.where(hit > 0.5, ops.min(x_low, spans_in[q, j, 0]), x_low)
            x_high = ops.where(hit > 0.5, ops.max(x_high, spans_in[q, j, 1]), x_high)
            y_low = ops.where(hit > 0.5, ops.min(y_low, ys[j]), y_low)
            y_high = ops.where(hit > 0.5, ops.max(y_high, ys[j]), y_high)
        wheel_out[q, WHEEL_ONE_OVER_B] = ops.where(rig[RIG_FIXED_B] > 0.5, 1.0 / wheel_out[q, WHEEL_WIDTH],
                                                   patch_one_over_b(x_low, x_high, y_low, y_high))
        return 0

    @ops.func
    def node_at(q: int, j: int, i: int, wheels: int, rig: ops.array1d_f, ys: ops.array1d_f, level_in: ops.array3d_f,
                plastic_in: ops.array3d_f, yield_in: ops.array3d_f, shear_in: ops.array3d_f, wheel_in: ops.array2d_f,
                omega: float):
        """Node (j, i) under wheel q spinning at omega: S0-S5 (``scm_node.node_contact``'s vector)."""
        w = q // wheels
        x = rig[RIG_X0] + ops.real(i) * rig[RIG_CELL]
        hit, bottom = ray_hit(x, ys[j], level_in[w, j, i], wheel_in[q, WHEEL_X], 0.0, wheel_in[q, WHEEL_Z],
                              wheel_in[q, WHEEL_RADIUS], wheel_in[q, WHEEL_WIDTH], rig[RIG_TEST_UP],
                              rig[RIG_TEST_DOWN])
        return node_contact(x, rig[RIG_CELL], x * rig[RIG_SLOPE_TAN], rig[RIG_NORMAL_X], rig[RIG_NORMAL_Z],
                            rig[RIG_KPHI], rig[RIG_KC], rig[RIG_N], rig[RIG_COHESION], rig[RIG_MU], rig[RIG_JANOSI],
                            rig[RIG_K], rig[RIG_R], wheel_in[q, WHEEL_X], wheel_in[q, WHEEL_Z], wheel_in[q, WHEEL_VX],
                            wheel_in[q, WHEEL_VZ], omega, wheel_in[q, WHEEL_ONE_OVER_B], rig[RIG_DT], hit, bottom,
                            level_in[w, j, i], plastic_in[w, j, i], yield_in[w, j, i], shear_in[w, j, i])

    @ops.func
    def node(q: int, j: int, k: int, wheels: int, rig: ops.array1d_f, ys: ops.array1d_f, level_in: ops.array3d_f,
             plastic_in: ops.array3d_f, yield_in: ops.array3d_f, shear_in: ops.array3d_f, wheel_in: ops.array2d_f,
             window: int, level_out: ops.array3d_f, plastic_out: ops.array3d_f, yield_out: ops.array3d_f,
             shear_out: ops.array3d_f, force_out: ops.array3d_f):
        """Node k of row j of wheel q's window: S0-S5 at the wheel's spin, its new state and its force and moment on
        the wheel."""
        w = q // wheels
        i = window_column(q, k, rig, wheel_in, level_in.shape[2])
        result = node_at(q, j, i, wheels, rig, ys, level_in, plastic_in, yield_in, shear_in, wheel_in,
                         wheel_in[q, WHEEL_OMEGA])
        level_out[w, j, i] = result[S.NODE_LEVEL]
        plastic_out[w, j, i] = result[S.NODE_SINKAGE_PLASTIC]
        yield_out[w, j, i] = result[S.NODE_SIGMA_YIELD]
        shear_out[w, j, i] = result[S.NODE_SHEAR]
        n = j * window + k
        force_out[q, n, 0] = result[S.NODE_FORCE_X]
        force_out[q, n, 1] = result[S.NODE_FORCE_Z]
        force_out[q, n, 2] = result[S.NODE_MOMENT_Y]
        return 0

    @ops.func
    def row_sum(q: int, j: int, force_in: ops.array3d_f, window: int, sums_out: ops.array3d_f):
        """Row j of wheel q: its nodes' forces and moments summed in order (the same bits every run)."""
        fx = float(0.0)
        fz = float(0.0)
        my = float(0.0)
        for k in range(window):
            fx += force_in[q, j * window + k, 0]
            fz += force_in[q, j * window + k, 1]
            my += force_in[q, j * window + k, 2]
        sums_out[q, j, 0] = fx
        sums_out[q, j, 1] = fz
        sums_out[q, j, 2] = my
        return 0

    @ops.func
    def wheel_sum(q: int, sums_in: ops.array3d_f, wheel_out: ops.array2d_f):
        """Wheel q: its rows' sums in order, its F_x, F_z and M_y."""
        fx = float(0.0)
        fz = float(0.0)
        my = float(0.0)
        for j in range(sums_in.shape[1]):
            fx += sums_in[q, j, 0]
            fz += sums_in[q, j, 1]
            my += sums_in[q, j, 2]
        wheel_out[q, WHEEL_FX] = fx
        wheel_out[q, WHEEL_FZ] = fz
        wheel_out[q, WHEEL_MY] = my
        return 0

    @ops.func
    def body(w: int, rig: ops.array1d_f, wheel_in: ops.array2d_f, wheel_out: ops.array2d_f,
             rows_out: ops.array3d_f):
        """Rig w's wheel (its world's one): a semi-implicit Euler step of its vertical motion under its load (a body
        of mass W / g) and its soil force (``wheel_sum``), V dt forward; its row of the time series (the row of its
        step count, then one more; float32 counts every step to 2^24)."""
        fx = wheel_in[w, WHEEL_FX]
        fz = wheel_in[w, WHEEL_FZ]
        my = wheel_in[w, WHEEL_MY]
        dt = rig[RIG_DT]
        vz = wheel_in[w, WHEEL_VZ] + dt * (fz - rig[RIG_LOAD]) / rig[RIG_MASS]
        z = wheel_in[w, WHEEL_Z] + dt * vz
        x = wheel_in[w, WHEEL_X] + dt * rig[RIG_SPEED]
        one_over_b = wheel_in[w, WHEEL_ONE_OVER_B]
        step = ops.floor_index(wheel_in[w, WHEEL_STEP] + 0.5)
        wheel_out[w, WHEEL_STEP] = wheel_in[w, WHEEL_STEP] + 1.0
        wheel_out[w, WHEEL_VZ] = vz
        wheel_out[w, WHEEL_Z] = z
        wheel_out[w, WHEEL_X] = x
        rows_out[step, w, 0] = ops.real(step + 1) * dt
        rows_out[step, w, 1] = x
        # the sinkage along the bin's normal: R less the centre's distance from the initial surface
        rows_out[step, w, 2] = rig[RIG_RADIUS] - (z - x * rig[RIG_SLOPE_TAN]) * rig[RIG_NORMAL_Z]
        rows_out[step, w, 3] = fx
        rows_out[step, w, 4] = fz
        rows_out[step, w, 5] = -my
        rows_out[step, w, 6] = 1.0 / ops.max(one_over_b, 1e-12)
        return 0

    return types.SimpleNamespace(patch_row=patch_row, patch=patch, node=node, node_at=node_at, row_sum=row_sum,
                                 wheel_sum=wheel_sum, body=body, window_start=window_start,
                                 window_column=window_column)


__all__ = ["make_scm_rig_step", "window_columns", "ROW_FIELDS", "RIG_FIELDS", "WHEEL_FIELDS", "WHEEL_COUNT",
           "FORCE_COUNT"]
