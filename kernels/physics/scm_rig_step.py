"""A time step of SCM single-wheel rigs on a device (``kernels/scm_shells.py``), written once against ``ops``: five
stages, each a procedure of one thread's index (a world, a world's node row, a world's node), reading and writing the
rigs' tables. The NumPy host rig (``simulation.scm_rig``) takes the same law (``scm_node``) over whole arrays.

Tables: ``rig`` (``RIG_FIELDS``, the soil under SCM's names, the wheel, the control), ``wheel`` (a row a world:
``WHEEL_*``), the node state (level, plastic sinkage, yield pressure, shear displacement: worlds x rows x columns),
``forces`` (a world's window, node by node), ``spans`` and ``sums`` (a world's node rows), ``rows`` (the time
series: steps x worlds x ``ROW_FIELDS``). A world's window is the node columns from two cells behind its rim
(``window_start``); the grid is long enough that a window never passes its end (``ScmRig`` sizes it).
"""

import types

from terrasim.kernels.physics import scm_node as S

ROW_FIELDS = ("time_s", "x_m", "sinkage_m", "drawbar_pull_N", "vertical_force_N", "torque_Nm", "bekker_b_m")
# WHEEL_STEP: the steps taken, the row the next one writes (on the device: a captured step replays as it is)
WHEEL_X, WHEEL_Z, WHEEL_VZ, WHEEL_OMEGA, WHEEL_ONE_OVER_B, WHEEL_FX, WHEEL_FZ, WHEEL_MY, WHEEL_STEP = range(9)
WHEEL_COUNT = 9
# the bin's slope: its initial level rises by slope_tan along x, its normal (normal_x, normal_z) in the x-z plane
RIG_FIELDS = ("Kphi", "Kc", "n", "cohesion", "mu", "janosi", "elastic_K", "damping_R", "radius", "width", "speed",
              "load", "mass", "dt", "test_up", "test_down", "fixed_b", "cell_size", "slope_tan", "normal_x", "normal_z")
RIG_KPHI, RIG_KC, RIG_N, RIG_COHESION, RIG_MU, RIG_JANOSI, RIG_K, RIG_R, RIG_RADIUS, RIG_WIDTH, RIG_SPEED, RIG_LOAD, \
    RIG_MASS, RIG_DT, RIG_TEST_UP, RIG_TEST_DOWN, RIG_FIXED_B, RIG_CELL, RIG_SLOPE_TAN, RIG_NORMAL_X, \
    RIG_NORMAL_Z = range(len(RIG_FIELDS))
FAR = 1e30  # [m] a span's start before any hit


def make_scm_rig_step(ops) -> types.SimpleNamespace:
    """The five stages compiled for ``ops``."""
    law = S.make_scm_nodes(ops)
    ray_hit, node_contact, patch_one_over_b = law.ray_hit, law.node_contact, law.patch_one_over_b

    @ops.func
    def window_start(centre_x: float, radius: float, cell_size: float) -> int:
        return ops.max(ops.floor_index((centre_x - radius) / cell_size) - 2, 0)

    @ops.func
    def patch_row(w: int, j: int, rig: ops.array1d_f, ys: ops.array1d_f, level_in: ops.array3d_f,
                  wheel_in: ops.array2d_f, window: int, spans_out: ops.array3d_f):
        """Row j of world w's window: the span [x_low, x_high] of the nodes its rays hit, and whether any."""
        cell = rig[RIG_CELL]
        i0 = window_start(wheel_in[w, WHEEL_X], rig[RIG_RADIUS], cell)
        x_low = float(FAR)
        x_high = float(-FAR)
        hits = float(0.0)
        for k in range(window):
            i = ops.min(i0 + k, level_in.shape[2] - 1)
            x = ops.real(i) * cell
            hit, bottom = ray_hit(x, ys[j], level_in[w, j, i], wheel_in[w, WHEEL_X], 0.0, wheel_in[w, WHEEL_Z],
                                  rig[RIG_RADIUS], rig[RIG_WIDTH], rig[RIG_TEST_UP], rig[RIG_TEST_DOWN])
            x_low = ops.where(hit > 0.5, ops.min(x_low, x), x_low)
            x_high = ops.where(hit > 0.5, ops.max(x_high, x), x_high)
            hits = ops.max(hits, hit)
        spans_out[w, j, 0] = x_low
        spans_out[w, j, 1] = x_high
        spans_out[w, j, 2] = hits
        return 0

    @ops.func
    def patch(w: int, rig: ops.array1d_f, ys: ops.array1d_f, spans_in: ops.array3d_f, wheel_out: ops.array2d_f):
        """World w's 1/b: the wheel width's, or the patch rule over its rows' spans (S5)."""
        x_low = float(FAR)
        x_high = float(-FAR)
        y_low = float(FAR)
        y_high = float(-FAR)
        for j in range(spans_in.shape[1]):
            hit = spans_in[w, j, 2]
            x_low = ops.where(hit > 0.5, ops.min(x_low, spans_in[w, j, 0]), x_low)
            x_high = ops.where(hit > 0.5, ops.max(x_high, spans_in[w, j, 1]), x_high)
            y_low = ops.where(hit > 0.5, ops.min(y_low, ys[j]), y_low)
            y_high = ops.where(hit > 0.5, ops.max(y_high, ys[j]), y_high)
        wheel_out[w, WHEEL_ONE_OVER_B] = ops.where(rig[RIG_FIXED_B] > 0.5, 1.0 / rig[RIG_WIDTH],
                                                   patch_one_over_b(x_low, x_high, y_low, y_high))
        return 0

    @ops.func
    def node(w: int, j: int, k: int, rig: ops.array1d_f, ys: ops.array1d_f, level_in: ops.array3d_f,
             plastic_in: ops.array3d_f, yield_in: ops.array3d_f, shear_in: ops.array3d_f, wheel_in: ops.array2d_f,
             window: int, level_out: ops.array3d_f, plastic_out: ops.array3d_f, yield_out: ops.array3d_f,
             shear_out: ops.array3d_f, force_out: ops.array3d_f):
        """Node k of row j of world w's window: S0-S5, its new state and its force and moment on the wheel."""
        cell = rig[RIG_CELL]
        i = ops.min(window_start(wheel_in[w, WHEEL_X], rig[RIG_RADIUS], cell) + k, level_in.shape[2] - 1)
        x = ops.real(i) * cell
        hit, bottom = ray_hit(x, ys[j], level_in[w, j, i], wheel_in[w, WHEEL_X], 0.0, wheel_in[w, WHEEL_Z],
                              rig[RIG_RADIUS], rig[RIG_WIDTH], rig[RIG_TEST_UP], rig[RIG_TEST_DOWN])
        result = node_contact(x, cell, x * rig[RIG_SLOPE_TAN], rig[RIG_NORMAL_X], rig[RIG_NORMAL_Z], rig[RIG_KPHI],
                              rig[RIG_KC], rig[RIG_N], rig[RIG_COHESION], rig[RIG_MU], rig[RIG_JANOSI], rig[RIG_K],
                              rig[RIG_R], wheel_in[w, WHEEL_X], wheel_in[w, WHEEL_Z],
                              rig[RIG_SPEED], wheel_in[w, WHEEL_VZ], wheel_in[w, WHEEL_OMEGA],
                              wheel_in[w, WHEEL_ONE_OVER_B], rig[RIG_DT], hit, bottom, level_in[w, j, i],
                              plastic_in[w, j, i], yield_in[w, j, i], shear_in[w, j, i])
        level_out[w, j, i] = result[S.NODE_LEVEL]
        plastic_out[w, j, i] = result[S.NODE_SINKAGE_PLASTIC]
        yield_out[w, j, i] = result[S.NODE_SIGMA_YIELD]
        shear_out[w, j, i] = result[S.NODE_SHEAR]
        q = j * window + k
        force_out[w, q, 0] = result[S.NODE_FORCE_X]
        force_out[w, q, 1] = result[S.NODE_FORCE_Z]
        force_out[w, q, 2] = result[S.NODE_MOMENT_Y]
        return 0

    @ops.func
    def row_sum(w: int, j: int, force_in: ops.array3d_f, window: int, sums_out: ops.array3d_f):
        """Row j of world w: its nodes' forces and moments summed in order (the same bits every run)."""
        fx = float(0.0)
        fz = float(0.0)
        my = float(0.0)
        for k in range(window):
            fx += force_in[w, j * window + k, 0]
            fz += force_in[w, j * window + k, 1]
            my += force_in[w, j * window + k, 2]
        sums_out[w, j, 0] = fx
        sums_out[w, j, 1] = fz
        sums_out[w, j, 2] = my
        return 0

    @ops.func
    def body(w: int, rig: ops.array1d_f, wheel_in: ops.array2d_f, sums_in: ops.array3d_f,
             wheel_out: ops.array2d_f, rows_out: ops.array3d_f):
        """World w's wheel: the rows' sums in order, a semi-implicit Euler step of its vertical motion under its load
        (a body of mass W / g), V dt forward; its row of the time series (the row of its step count, then one
        more; float32 counts every step to 2^24)."""
        fx = float(0.0)
        fz = float(0.0)
        my = float(0.0)
        for j in range(sums_in.shape[1]):
            fx += sums_in[w, j, 0]
            fz += sums_in[w, j, 1]
            my += sums_in[w, j, 2]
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
        wheel_out[w, WHEEL_FX] = fx
        wheel_out[w, WHEEL_FZ] = fz
        wheel_out[w, WHEEL_MY] = my
        rows_out[step, w, 0] = ops.real(step + 1) * dt
        rows_out[step, w, 1] = x
        # the sinkage along the bin's normal: R less the centre's distance from the initial surface
        rows_out[step, w, 2] = rig[RIG_RADIUS] - (z - x * rig[RIG_SLOPE_TAN]) * rig[RIG_NORMAL_Z]
        rows_out[step, w, 3] = fx
        rows_out[step, w, 4] = fz
        rows_out[step, w, 5] = -my
        rows_out[step, w, 6] = 1.0 / ops.max(one_over_b, 1e-12)
        return 0

    return types.SimpleNamespace(patch_row=patch_row, patch=patch, node=node, row_sum=row_sum, body=body,
                                 window_start=window_start)


__all__ = ["make_scm_rig_step", "ROW_FIELDS", "RIG_FIELDS", "WHEEL_COUNT"]
