"""A time step of SCM's two-axle vehicles on a device (``kernels/scm_shells.py``), written once against ``ops``: the
vehicle's own stages around the wheels' shared ones (``scm_rig_step``), each a procedure of one thread's index.
World w's front wheel is wheel 2 w, its rear 2 w + 1, both on the world's node grid. The NumPy host traverse
(``simulation.scm_traverse``) takes the same body step (``scm_vehicle``) and node law over whole arrays.

A step: ``centres`` (a world: its wheels' centres, velocities and spins from the body); the wheels' patches; for a
towed wheel ``spin_rounds(C)`` rounds of ``spin_rows`` (a wheel's node row at C spins in its bracket, the
schedule's ``spin_candidates``) and ``spin_pick`` (the bracket narrowed to the first candidate past the root of
I_w (w - omega) / dt = M(w)); the nodes at the wheels' spins; their sums; ``body`` (a world: the body's step,
its sums for the time series' row, the row's mean every ``row_every`` steps).

Tables: ``vehicle`` (a row a world: ``VEHICLE_*``), ``body`` (a row a world: ``scm_vehicle.BODY_FIELDS`` then the
step count), ``sums`` (a row a world: ``STEP_VALUES`` summed over the row's steps so far), ``rows`` (rows x worlds x
``STEP_VALUES``: each row's means).
"""

import types

from terrasim.kernels.physics import scm_node as S
from terrasim.kernels.physics import scm_rig_step as R
from terrasim.kernels.physics import scm_vehicle as V

VEHICLE_FIELDS = ("mass", "pitch_inertia", "wheel_inertia", "gravity_x", "gravity_z", "front_along", "rear_along",
                  "up", "hitch_along", "hitch_up", "front_towed", "rear_towed", "dt", "speed", "row_every",
                  "spin_reach", "x_start")
VEHICLE_MASS, VEHICLE_PITCH_INERTIA, VEHICLE_WHEEL_INERTIA, VEHICLE_GX, VEHICLE_GZ, VEHICLE_FRONT_ALONG, \
    VEHICLE_REAR_ALONG, VEHICLE_UP, VEHICLE_HITCH_ALONG, VEHICLE_HITCH_UP, VEHICLE_FRONT_TOWED, VEHICLE_REAR_TOWED, \
    VEHICLE_DT, VEHICLE_SPEED, VEHICLE_ROW_EVERY, VEHICLE_SPIN_REACH, VEHICLE_X_START = range(len(VEHICLE_FIELDS))
BODY_STEP = len(V.BODY_FIELDS)  # the body table's step count, after the state
STEP_PULL = V.STEP_FIELDS.index("pull")  # a body step's pull, after its new state
BODY_COUNT = BODY_STEP + 1
# a step's values a row averages (the host traverse's too, in this order)
STEP_VALUES = ("front_fx", "front_fz", "front_my", "rear_fx", "rear_fz", "rear_my", "pull", "front_b", "rear_b",
               "front_x", "front_z", "rear_x", "rear_z", "pitch", "omega_front", "omega_rear")
SPIN_RESOLUTION_BITS = 16  # a towed wheel's spin to 2^-16 of its bracket, whatever the candidates a round


def spin_rounds(candidates: int) -> int:
    """Rounds of ``candidates`` spins (candidates + 1 intervals each) that narrow a bracket to 2^-16 of it."""
    rounds, intervals = 0, 1
    while intervals < 1 << SPIN_RESOLUTION_BITS:
        rounds, intervals = rounds + 1, intervals * (candidates + 1)
    return rounds


def make_scm_vehicle_step(ops) -> types.SimpleNamespace:
    """The vehicle's stages compiled for ``ops``."""
    shared = R.make_scm_rig_step(ops)
    node_at, window_column = shared.node_at, shared.window_column
    body_model = V.make_scm_vehicle(ops)
    wheel_centre, body_step = body_model.wheel_centre, body_model.body_step

    @ops.func
    def towed_of(q: int, vehicle: ops.array2d_f) -> float:
        w = q // 2
        return ops.where(q - 2 * w == 0, vehicle[w, VEHICLE_FRONT_TOWED], vehicle[w, VEHICLE_REAR_TOWED])

    @ops.func
    def centres(w: int, vehicle: ops.array2d_f, body_in: ops.array2d_f, wheel_out: ops.array2d_f):
        """World w's wheels: centre, velocity and spin from the body, a towed wheel's spin bracket."""
        for a in range(2):
            q = 2 * w + a
            along = ops.where(a == 0, vehicle[w, VEHICLE_FRONT_ALONG], vehicle[w, VEHICLE_REAR_ALONG])
            centre = wheel_centre(body_in[w, V.BODY_X], body_in[w, V.BODY_Z], body_in[w, V.BODY_PITCH],
                                  body_in[w, V.BODY_VZ], body_in[w, V.BODY_PITCH_RATE], vehicle[w, VEHICLE_SPEED],
                                  along, vehicle[w, VEHICLE_UP])
            omega = ops.where(a == 0, body_in[w, V.BODY_OMEGA_FRONT], body_in[w, V.BODY_OMEGA_REAR])
            wheel_out[q, R.WHEEL_X] = centre[0]
            wheel_out[q, R.WHEEL_Z] = centre[1]
            wheel_out[q, R.WHEEL_VX] = centre[2]
            wheel_out[q, R.WHEEL_VZ] = centre[3]
            wheel_out[q, R.WHEEL_OMEGA] = omega
            wheel_out[q, R.WHEEL_SPIN0] = omega
            wheel_out[q, R.WHEEL_LOW] = omega - vehicle[w, VEHICLE_SPIN_REACH]
            wheel_out[q, R.WHEEL_HIGH] = omega + vehicle[w, VEHICLE_SPIN_REACH]
        return 0

    @ops.func
    def candidate(q: int, c: int, count: int, wheel_in: ops.array2d_f) -> float:
        """The c-th of a round's ``count`` spins, evenly inside wheel q's bracket."""
        low = wheel_in[q, R.WHEEL_LOW]
        return low + (wheel_in[q, R.WHEEL_HIGH] - low) * ops.real(c + 1) / ops.real(count + 1)

    @ops.func
    def spin_rows(q: int, c: int, j: int, vehicle: ops.array2d_f, rig: ops.array1d_f, ys: ops.array1d_f,
                  level_in: ops.array3d_f, plastic_in: ops.array3d_f, yield_in: ops.array3d_f,
                  shear_in: ops.array3d_f, wheel_in: ops.array2d_f, window: int, moments_out: ops.array3d_f):
        """Row j's moment on towed wheel q at its c-th spin (its nodes untouched); a driven wheel's rows loop over
        no node."""
        moment = float(0.0)
        spin = candidate(q, c, moments_out.shape[1], wheel_in)
        for k in range(window * ops.floor_index(towed_of(q, vehicle) + 0.5)):
            i = window_column(q, k, rig, wheel_in, level_in.shape[2])
            moment += node_at(q, j, i, 2, rig, ys, level_in, plastic_in, yield_in, shear_in, wheel_in,
                              spin)[S.NODE_MOMENT_Y]
        moments_out[q, c, j] = moment
        return 0

    @ops.func
    def spin_pick(q: int, vehicle: ops.array2d_f, moments_in: ops.array3d_f, wheel_out: ops.array2d_f):
        """Towed wheel q's bracket narrowed to the interval where I_w (w - omega) / dt - M(w) (rising in w) turns
        positive, its spin the bracket's middle; a driven wheel's kept."""
        w = q // 2
        towed = towed_of(q, vehicle)
        inertia_rate = vehicle[w, VEHICLE_WHEEL_INERTIA] / vehicle[w, VEHICLE_DT]
        spin0 = wheel_out[q, R.WHEEL_SPIN0]
        low = wheel_out[q, R.WHEEL_LOW]
        high = wheel_out[q, R.WHEEL_HIGH]
        found = float(0.0)
        for c in range(moments_in.shape[1]):
            spin = candidate(q, c, moments_in.shape[1], wheel_out)
            moment = float(0.0)
            for j in range(moments_in.shape[2]):
                moment += moments_in[q, c, j]
            above = ops.where(inertia_rate * (spin - spin0) > moment, 1.0, 0.0) * (1.0 - found)
            high = ops.where(above > 0.5, spin, high)
            found = ops.max(found, above)
            low = ops.where(found < 0.5, spin, low)
        wheel_out[q, R.WHEEL_LOW] = low
        wheel_out[q, R.WHEEL_HIGH] = high
        wheel_out[q, R.WHEEL_OMEGA] = ops.where(towed > 0.5, 0.5 * (low + high), wheel_out[q, R.WHEEL_OMEGA])
        return 0

    @ops.func
    def add_to_row(w: int, k: int, value: float, ends: float, row: int, every: int, sums_in: ops.array2d_f,
                   sums_out: ops.array2d_f, rows_out: ops.array3d_f):
        """A step's value k added to world w's row sum; at the row's end its mean written, the sum cleared."""
        total = sums_in[w, k] + value
        written = ops.max(row - 1, 0)
        rows_out[written, w, k] = ops.where(ends > 0.5, total / ops.real(every), rows_out[written, w, k])
        sums_out[w, k] = total * (1.0 - ends)
        return 0

    @ops.func
    def body(w: int, vehicle: ops.array2d_f, wheel_in: ops.array2d_f, body_in: ops.array2d_f,
             sums_in: ops.array2d_f, body_out: ops.array2d_f, sums_out: ops.array2d_f, rows_out: ops.array3d_f):
        """World w's body: the step of ``scm_vehicle.body_step`` under its wheels' soil forces (a towed wheel's
        moment the one its spin took, I_w (w - omega) / dt), the step's values added to its row's sums, the row's
        means written every ``row_every`` steps (its sums then cleared)."""
        f = 2 * w
        r = 2 * w + 1
        inertia_rate = vehicle[w, VEHICLE_WHEEL_INERTIA] / vehicle[w, VEHICLE_DT]
        front_towed = vehicle[w, VEHICLE_FRONT_TOWED]
        rear_towed = vehicle[w, VEHICLE_REAR_TOWED]
        front_my = ops.where(front_towed > 0.5, inertia_rate * (wheel_in[f, R.WHEEL_OMEGA]
                                                               - wheel_in[f, R.WHEEL_SPIN0]), wheel_in[f, R.WHEEL_MY])
        rear_my = ops.where(rear_towed > 0.5, inertia_rate * (wheel_in[r, R.WHEEL_OMEGA]
                                                             - wheel_in[r, R.WHEEL_SPIN0]), wheel_in[r, R.WHEEL_MY])
        step = ops.floor_index(body_in[w, BODY_STEP] + 0.5) + 1
        new = body_step(vehicle[w, VEHICLE_MASS], vehicle[w, VEHICLE_PITCH_INERTIA], vehicle[w, VEHICLE_WHEEL_INERTIA],
                        vehicle[w, VEHICLE_GX], vehicle[w, VEHICLE_GZ], vehicle[w, VEHICLE_FRONT_ALONG],
                        vehicle[w, VEHICLE_UP], vehicle[w, VEHICLE_REAR_ALONG], vehicle[w, VEHICLE_UP],
                        vehicle[w, VEHICLE_HITCH_ALONG], vehicle[w, VEHICLE_HITCH_UP], front_towed, rear_towed,
                        vehicle[w, VEHICLE_DT], vehicle[w, VEHICLE_SPEED], vehicle[w, VEHICLE_X_START],
                        ops.real(step), body_in[w, V.BODY_Z], body_in[w, V.BODY_PITCH], body_in[w, V.BODY_VZ],
                        body_in[w, V.BODY_PITCH_RATE], body_in[w, V.BODY_OMEGA_FRONT],
                        body_in[w, V.BODY_OMEGA_REAR], wheel_in[f, R.WHEEL_FX], wheel_in[f, R.WHEEL_FZ], front_my,
                        wheel_in[r, R.WHEEL_FX], wheel_in[r, R.WHEEL_FZ], rear_my)
        every = ops.floor_index(vehicle[w, VEHICLE_ROW_EVERY] + 0.5)
        row = step // every
        ends = ops.where(step - row * every == 0, 1.0, 0.0)
        # the step's values, in STEP_VALUES' order
        add_to_row(w, 0, wheel_in[f, R.WHEEL_FX], ends, row, every, sums_in, sums_out, rows_out)
        add_to_row(w, 1, wheel_in[f, R.WHEEL_FZ], ends, row, every, sums_in, sums_out, rows_out)
        add_to_row(w, 2, front_my, ends, row, every, sums_in, sums_out, rows_out)
        add_to_row(w, 3, wheel_in[r, R.WHEEL_FX], ends, row, every, sums_in, sums_out, rows_out)
        add_to_row(w, 4, wheel_in[r, R.WHEEL_FZ], ends, row, every, sums_in, sums_out, rows_out)
        add_to_row(w, 5, rear_my, ends, row, every, sums_in, sums_out, rows_out)
        add_to_row(w, 6, new[STEP_PULL], ends, row, every, sums_in, sums_out, rows_out)
        add_to_row(w, 7, 1.0 / ops.max(wheel_in[f, R.WHEEL_ONE_OVER_B], 1e-12), ends, row, every, sums_in, sums_out,
                   rows_out)
        add_to_row(w, 8, 1.0 / ops.max(wheel_in[r, R.WHEEL_ONE_OVER_B], 1e-12), ends, row, every, sums_in, sums_out,
                   rows_out)
        add_to_row(w, 9, wheel_in[f, R.WHEEL_X], ends, row, every, sums_in, sums_out, rows_out)
        add_to_row(w, 10, wheel_in[f, R.WHEEL_Z], ends, row, every, sums_in, sums_out, rows_out)
        add_to_row(w, 11, wheel_in[r, R.WHEEL_X], ends, row, every, sums_in, sums_out, rows_out)
        add_to_row(w, 12, wheel_in[r, R.WHEEL_Z], ends, row, every, sums_in, sums_out, rows_out)
        add_to_row(w, 13, body_in[w, V.BODY_PITCH], ends, row, every, sums_in, sums_out, rows_out)
        add_to_row(w, 14, wheel_in[f, R.WHEEL_OMEGA], ends, row, every, sums_in, sums_out, rows_out)
        add_to_row(w, 15, wheel_in[r, R.WHEEL_OMEGA], ends, row, every, sums_in, sums_out, rows_out)
        # the new state last: body_out may be body_in (a thread a world, in place)
        body_out[w, V.BODY_X] = new[V.BODY_X]
        body_out[w, V.BODY_Z] = new[V.BODY_Z]
        body_out[w, V.BODY_PITCH] = new[V.BODY_PITCH]
        body_out[w, V.BODY_VZ] = new[V.BODY_VZ]
        body_out[w, V.BODY_PITCH_RATE] = new[V.BODY_PITCH_RATE]
        body_out[w, V.BODY_OMEGA_FRONT] = new[V.BODY_OMEGA_FRONT]
        body_out[w, V.BODY_OMEGA_REAR] = new[V.BODY_OMEGA_REAR]
        body_out[w, BODY_STEP] = ops.real(step)
        return 0

    return types.SimpleNamespace(centres=centres, spin_rows=spin_rows, spin_pick=spin_pick, body=body,
                                 shared=shared)


__all__ = ["make_scm_vehicle_step", "VEHICLE_FIELDS", "STEP_VALUES", "BODY_COUNT", "spin_rounds"]
