"""A batch of vehicles stepping along their own terrains, world by world, on the device: the procedures between
the contact and soil-update launches of ``terrasim.simulation.batch``, written once against ``ops``.

Each world w owns a row of four small tables: its vehicle (``VEHICLE_FIELDS``, fixed), its motion (``MOTION_FIELDS``:
where its axles are, the step's slope and slip, its status), its unknowns (``vehicle_step.UNKNOWN_FIELDS``) and its
output row (``OUTPUT_FIELDS``). A step is:

1. ``place``: the slots of one contact launch, ``SLOT_COUNT`` a world (slot k of world w is row k N + w of the wheel
   and window tables): both wheels at the world's unknowns, each axle a little higher, and a towed wheel's travel
   ratio a little larger; a world that has ended lifts its wheels clear (they carry nothing and leave no rut).
2. the contact launch (all slots; a slot reads its world's terrain, row w of the state), then ``update``: the
   Newton step of ``vehicle_step`` from the slots' resultants, the unknowns moved in place.
   1 and 2 repeat a fixed number of times; then 1 and 2's contact once more, and
3. ``finish``: the wheels' and the vehicle's numbers at the unknowns (the output row), and the status: converged,
   not (the host solves that world again its robust way), immobilised, or at its last step;
4. ``place_ruts``: the slots of the soil update (front, rear a world), each over the stretch its exit point passed
   since its last write, and the soil update (in place: a wheel's window is clear of the other's);
5. ``advance``: the rear axle a step on, the front axle a wheelbase ahead at the new inclination.
"""

import types

from terrasim.kernels import layout as L
from terrasim.kernels.physics import vehicle_step as V

VEHICLE_FIELDS = ("weight", "wheelbase", "cg_height", "pull_offset", "eccentricity", "pull_height", "wheels",
                  "radius_front", "width_front", "radius_rear", "width_rear", "speed", "front_towed", "rear_towed",
                  "front_parallel_is_resistance", "inclination_from_axles", "slip_sinkage", "track_y", "start",
                  "step_length", "braking", "last_step", "stop_when_immobilised", "angle_code", "balance_code",
                  "corner_y_front", "offset_y_front", "corner_y_rear", "offset_y_rear")
VEHICLE_WEIGHT, VEHICLE_WHEELBASE, VEHICLE_CG_HEIGHT, VEHICLE_PULL_OFFSET, VEHICLE_ECCENTRICITY, VEHICLE_PULL_HEIGHT, \
    VEHICLE_WHEELS, VEHICLE_RADIUS_FRONT, VEHICLE_WIDTH_FRONT, VEHICLE_RADIUS_REAR, VEHICLE_WIDTH_REAR, VEHICLE_SPEED, \
    VEHICLE_FRONT_TOWED, VEHICLE_REAR_TOWED, VEHICLE_FRONT_PARALLEL, VEHICLE_INCLINATION_AXLES, VEHICLE_SLIP_SINKAGE, \
    VEHICLE_TRACK_Y, VEHICLE_START, VEHICLE_STEP_LENGTH, VEHICLE_BRAKING, VEHICLE_LAST_STEP, VEHICLE_STOP, \
    VEHICLE_ANGLE_CODE, VEHICLE_BALANCE_CODE, VEHICLE_CORNER_Y_FRONT, VEHICLE_OFFSET_Y_FRONT, VEHICLE_CORNER_Y_REAR, \
    VEHICLE_OFFSET_Y_REAR = range(len(VEHICLE_FIELDS))
VEHICLE_COUNT = len(VEHICLE_FIELDS)

MOTION_FIELDS = ("rear_x", "front_x", "elapsed", "inclination", "written_front", "written_rear", "exit_front",
                 "exit_rear", "status", "residual", "slip", "slope", "step", "moved", "trusted", "trust", "best")
MOTION_REAR_X, MOTION_FRONT_X, MOTION_ELAPSED, MOTION_INCLINATION, MOTION_WRITTEN_FRONT, MOTION_WRITTEN_REAR, \
    MOTION_EXIT_FRONT, MOTION_EXIT_REAR, MOTION_STATUS, MOTION_RESIDUAL, MOTION_SLIP, MOTION_SLOPE, \
    MOTION_STEP, MOTION_MOVED, MOTION_TRUSTED, MOTION_TRUST, MOTION_BEST = range(len(MOTION_FIELDS))
MOTION_COUNT = len(MOTION_FIELDS)

# A world's status (MOTION_STATUS): running, or why it stopped here (the host names the reason); held: solved this
# step while others take more Newton steps (its unknowns and row stay as they are, so no world moves another's)
STATUS_RUNNING, STATUS_UNCONVERGED, STATUS_CANNOT_CLIMB, STATUS_SLIDES, STATUS_LAST_STEP, STATUS_ENDED, \
    STATUS_HELD = range(7)

# The output row a world writes each step (``finish``): the columns of a traverse's time series.
OUTPUT_FIELDS = ("time_s", "distance_m", "rear_x_m", "front_x_m", "slope_rad", "slip", "front_load_N", "rear_load_N",
                 "inclination_rad", "sinkage_front_m", "sinkage_rear_m", "recovery_front_m", "recovery_rear_m",
                 "total_sinkage_m", "slip_front", "slip_rear", "torque_front_Nm", "torque_rear_Nm", "effort_front_N",
                 "effort_rear_N", "effective_effort_N", "axle_height_front_m", "axle_height_rear_m", "residual")
OUTPUT_COUNT = len(OUTPUT_FIELDS)

# Slots of a contact launch, per world: the wheels at the unknowns, each axle raised by ``AXLE_STEP``, and the
# towed wheel's (the front's where neither is towed: a slot no equation reads) kappa raised by ``KAPPA_STEP``.
SLOT_FRONT, SLOT_REAR, SLOT_FRONT_AXLE, SLOT_REAR_AXLE, SLOT_TOWED = range(5)
SLOT_COUNT = 5
RUT_SLOTS = 2  # front, rear
AXLE_STEP = 2e-6  # [m]: the balances' derivatives by finite differences (a float32 axle height resolves ~1e-8 m)
KAPPA_STEP = 1e-4
LIFTED = 1e3  # [m]: an axle this high touches nothing
UNSEEN = 1e30  # the scaled residual before a step's first Newton step
# The Newton step's largest moves a round (a step of the traverse moves its unknowns far less)
MOST_AXLE_MOVE = 5e-3  # [m]
MOST_LOAD_MOVE = 0.05  # of the weight
MOST_KAPPA_MOVE = 0.05
KAPPA_LOWEST, KAPPA_HIGHEST = 1.0, 2.5  # a towed wheel's kappa: skid in [-0.6, 0], as the host's towed solve
LOAD_MARGIN = 1e-3  # of W cos(beta): an axle lighter than this has lifted off (the host says which)
# Converged: every residual within float32 resolution of its scale (load, load x radius, W x D), or the last Newton
# step no larger than the unknowns' resolution (a wheel on a rut's steep reloading branch, ~1e7 N/m, cannot close
# its balance better than its float32 axle height: 1e-8 m moves it by 0.1 N)
TOLERANCE = 2e-5
AXLE_RESOLUTION = 2e-7  # [m]
LOAD_RESOLUTION = 1e-5  # of the weight
KAPPA_RESOLUTION = 1e-5
WORSE_FLOOR = 10.0 * TOLERANCE  # a scaled residual below this never calls a step back


def make_batch_step(ops, laws, resultants) -> types.SimpleNamespace:
    """The procedures compiled for ``ops``."""
    step = V.make_vehicle_step(ops, laws, resultants)
    wheel_report, vehicle_balance = step.wheel_report, step.vehicle_balance
    Report = step.Report
    Output = ops.vector_type(OUTPUT_COUNT)

    @ops.func
    def travel_ratio(slip: float) -> float:
        """kappa = V / (R omega) from the signed slip (eqs 3, 4: analytic.laws.travel_ratio)."""
        return ops.where(slip >= 0.0, 1.0 - slip, 1.0 / (1.0 + ops.min(slip, 0.0)))

    @ops.func
    def signed_slip(kappa: float) -> float:
        """The signed slip of a travel ratio: 1 - kappa driving, 1/kappa - 1 braking."""
        return ops.where(kappa <= 1.0, 1.0 - kappa, 1.0 / kappa - 1.0)

    @ops.func
    def axle_soil(w: int, x: float, y: float, cell_size: float, soil_index: ops.array3d_i, soil_table: ops.array3d_f,
                  column: int) -> float:
        """A soil constant (``layout.SOIL_FIELDS`` column) of the cell under an axle of world w."""
        i = ops.min(ops.max(ops.floor_index(x / cell_size), 0), soil_index.shape[2] - 1)
        j = ops.min(ops.max(ops.floor_index(y / cell_size), 0), soil_index.shape[1] - 1)
        sid = ops.load_index(soil_index, ops.world_row(w, soil_index.shape[0]), j, i, j * soil_index.shape[2] + i)
        return ops.table(soil_table, ops.world_row(w, soil_table.shape[0]), sid, column)

    @ops.func
    def slot_row(s: int, w: int, x: float, axle: float, radius: float, width: float, kappa: float, slip_sinkage: float,
                 rut_from: float, rut_to: float, speed: float, corner_y: float, offset_y: float, cell_size: float,
                 wheel_out: ops.array2d_f, window_out: ops.array2d_i):
        """Row s of the wheel and window tables: a wheel of world w with its axle at x [m] (the window's corner a
        cell behind its footprint, as ``GridWheel._window``; across, the window's corner row and the wheel's offset
        from it, which the host works out in float64 once: a wheel's edge on a cell boundary stays on it);
        ``rut_from``/``rut_to`` absolute [m]."""
        i0 = ops.max(ops.floor_index((x - radius) / cell_size) - 1, 0)
        j0 = ops.floor_index(corner_y + 0.5)
        corner_x = ops.real(i0) * cell_size
        window_out[s, 0] = i0
        window_out[s, 1] = j0
        wheel_out[s, L.WHEEL_OFFSET_X] = x - corner_x
        wheel_out[s, L.WHEEL_OFFSET_Y] = offset_y
        wheel_out[s, L.WHEEL_AXLE_HEIGHT] = axle
        wheel_out[s, L.WHEEL_RADIUS] = radius
        wheel_out[s, L.WHEEL_WIDTH] = width
        wheel_out[s, L.WHEEL_KAPPA] = kappa
        wheel_out[s, L.WHEEL_SLIP_SINKAGE] = slip_sinkage
        wheel_out[s, L.WHEEL_RUT_FROM] = rut_from - corner_x
        wheel_out[s, L.WHEEL_RUT_TO] = rut_to - corner_x
        wheel_out[s, L.WHEEL_BEKKER_WIDTH] = width
        wheel_out[s, L.WHEEL_SPEED] = speed
        return 0

    @ops.func
    def place(w: int, cell_size: float, vehicle: ops.array2d_f, motion_in: ops.array2d_f, unknowns_in: ops.array2d_f,
              worlds: int, wheel_out: ops.array2d_f, window_out: ops.array2d_i):
        """The contact slots of world w (``SLOT_*``)."""
        running = ops.where(motion_in[w, MOTION_STATUS] == float(STATUS_RUNNING), 1.0, 0.0)
        lift = (1.0 - running) * LIFTED
        front_x = motion_in[w, MOTION_FRONT_X]
        rear_x = motion_in[w, MOTION_REAR_X]
        speed = vehicle[w, VEHICLE_SPEED]
        slip_sinkage = vehicle[w, VEHICLE_SLIP_SINKAGE]
        radius_front = vehicle[w, VEHICLE_RADIUS_FRONT]
        width_front = vehicle[w, VEHICLE_WIDTH_FRONT]
        radius_rear = vehicle[w, VEHICLE_RADIUS_REAR]
        width_rear = vehicle[w, VEHICLE_WIDTH_REAR]
        axle_front = unknowns_in[w, V.UNKNOWN_AXLE_FRONT] + lift
        axle_rear = unknowns_in[w, V.UNKNOWN_AXLE_REAR] + lift
        kappa_front = unknowns_in[w, V.UNKNOWN_KAPPA_FRONT]
        kappa_rear = unknowns_in[w, V.UNKNOWN_KAPPA_REAR]
        rear_towed = ops.where(vehicle[w, VEHICLE_REAR_TOWED] > 0.5, 1.0, 0.0)
        no = -1e9  # a contact slot writes no rut: its stretch is empty
        front_y, front_offset = vehicle[w, VEHICLE_CORNER_Y_FRONT], vehicle[w, VEHICLE_OFFSET_Y_FRONT]
        rear_y, rear_offset = vehicle[w, VEHICLE_CORNER_Y_REAR], vehicle[w, VEHICLE_OFFSET_Y_REAR]
        slot_row(SLOT_FRONT * worlds + w, w, front_x, axle_front, radius_front, width_front, kappa_front,
                 slip_sinkage, no, no, speed, front_y, front_offset, cell_size, wheel_out, window_out)
        slot_row(SLOT_REAR * worlds + w, w, rear_x, axle_rear, radius_rear, width_rear, kappa_rear, slip_sinkage,
                 no, no, speed, rear_y, rear_offset, cell_size, wheel_out, window_out)
        slot_row(SLOT_FRONT_AXLE * worlds + w, w, front_x, axle_front + AXLE_STEP, radius_front, width_front,
                 kappa_front, slip_sinkage, no, no, speed, front_y, front_offset, cell_size, wheel_out, window_out)
        slot_row(SLOT_REAR_AXLE * worlds + w, w, rear_x, axle_rear + AXLE_STEP, radius_rear, width_rear, kappa_rear,
                 slip_sinkage, no, no, speed, rear_y, rear_offset, cell_size, wheel_out, window_out)
        # the towed wheel's kappa raised (the rear where the rear is towed, else the front)
        towed_rear = rear_towed > 0.5
        slot_row(SLOT_TOWED * worlds + w, w, ops.where(towed_rear, rear_x, front_x),
                 ops.where(towed_rear, axle_rear, axle_front), ops.where(towed_rear, radius_rear, radius_front),
                 ops.where(towed_rear, width_rear, width_front),
                 ops.where(towed_rear, kappa_rear, kappa_front) + KAPPA_STEP, slip_sinkage, no, no, speed,
                 ops.where(towed_rear, rear_y, front_y), ops.where(towed_rear, rear_offset, front_offset), cell_size,
                 wheel_out, window_out)
        return 0

    @ops.func
    def report_at(sums_in: ops.array2d_f, s: int, axle: float, kappa: float, radius: float, load: float,
                  unloading_modulus: float, unloading_exponent: float, c0: float, c1: float, c2: float,
                  slip_sinkage: float, angle_code: int, balance_code: int):
        """``wheel_report`` of slot s's reduced contact."""
        return wheel_report(sums_in[s, 0], sums_in[s, 1], sums_in[s, 2], sums_in[s, 3], sums_in[s, 4],
                            sums_in[s, 5], sums_in[s, 7], sums_in[s, 9], axle, kappa, radius, load, unloading_modulus, unloading_exponent, c0, c1, c2,
                            slip_sinkage, angle_code, balance_code)

    @ops.func
    def wheel_soil(w: int, x: float, y: float, width: float, cell_size: float, soil_index: ops.array3d_i,
                   soil_table: ops.array3d_f):
        """(k_u at the wheel's width, n_u, c0, c1, c2) of the soil under an axle."""
        unloading = axle_soil(w, x, y, cell_size, soil_index, soil_table, L.SOIL_K_C_UNLOAD) / width + axle_soil(
            w, x, y, cell_size, soil_index, soil_table, L.SOIL_K_PHI_UNLOAD)
        return (unloading, axle_soil(w, x, y, cell_size, soil_index, soil_table, L.SOIL_N_UNLOAD),
                axle_soil(w, x, y, cell_size, soil_index, soil_table, L.SOIL_C0),
                axle_soil(w, x, y, cell_size, soil_index, soil_table, L.SOIL_C1),
                axle_soil(w, x, y, cell_size, soil_index, soil_table, L.SOIL_C2))

    @ops.func
    def balance_of(front: Report, rear: Report, front_load: float, w: int, vehicle: ops.array2d_f,
                   motion_in: ops.array2d_f):
        """``vehicle_balance`` of world w at W_f."""
        return vehicle_balance(front, rear, front_load, motion_in[w, MOTION_SLOPE], vehicle[w, VEHICLE_ECCENTRICITY],
                               vehicle[w, VEHICLE_PULL_HEIGHT], 0.0, vehicle[w, VEHICLE_WEIGHT],
                               vehicle[w, VEHICLE_WHEELBASE], vehicle[w, VEHICLE_CG_HEIGHT],
                               vehicle[w, VEHICLE_PULL_OFFSET], vehicle[w, VEHICLE_WHEELS],
                               vehicle[w, VEHICLE_RADIUS_FRONT], vehicle[w, VEHICLE_RADIUS_REAR],
                               vehicle[w, VEHICLE_FRONT_PARALLEL], vehicle[w, VEHICLE_INCLINATION_AXLES])

    @ops.func
    def world_constants(w: int, vehicle: ops.array2d_f):
        """World w's wheels an axle, weight [N], radii [m], slip-sinkage switch, the angle and balance codes and
        the track's y [m]."""
        angle_code = ops.floor_index(vehicle[w, VEHICLE_ANGLE_CODE] + 0.5)
        balance_code = ops.floor_index(vehicle[w, VEHICLE_BALANCE_CODE] + 0.5)
        return vehicle[w, VEHICLE_WHEELS], vehicle[w, VEHICLE_WEIGHT], vehicle[w, VEHICLE_RADIUS_FRONT], \
            vehicle[w, VEHICLE_RADIUS_REAR], vehicle[w, VEHICLE_SLIP_SINKAGE], angle_code, balance_code, \
            vehicle[w, VEHICLE_TRACK_Y]

    @ops.func
    def unknowns_of(w: int, unknowns_in: ops.array2d_f):
        """World w's unknowns: front axle load [N], axle heights [m], travel ratios."""
        return unknowns_in[w, V.UNKNOWN_FRONT_LOAD], unknowns_in[w, V.UNKNOWN_AXLE_FRONT], \
            unknowns_in[w, V.UNKNOWN_AXLE_REAR], unknowns_in[w, V.UNKNOWN_KAPPA_FRONT], \
            unknowns_in[w, V.UNKNOWN_KAPPA_REAR]

    @ops.func
    def wheel_loads(w: int, vehicle: ops.array2d_f, motion_in: ops.array2d_f, front_load: float):
        """W cos(beta) [N] and each front and rear wheel's load [N] at a front axle load."""
        wheels = vehicle[w, VEHICLE_WHEELS]
        axle_total = vehicle[w, VEHICLE_WEIGHT] * ops.cos(motion_in[w, MOTION_SLOPE])
        return axle_total, front_load / wheels, (axle_total - front_load) / wheels

    @ops.func
    def update(w: int, cell_size: float, vehicle: ops.array2d_f, soil_index: ops.array3d_i, soil_table: ops.array3d_f,
               motion_in: ops.array2d_f, unknowns_in: ops.array2d_f, delta_in: ops.array2d_f, sums_in: ops.array2d_f,
               worlds: int, motion_out: ops.array2d_f, unknowns_out: ops.array2d_f, delta_out: ops.array2d_f):
        """One Newton step of world w's unknowns from the slots' resultants (``vehicle_step``), or, where the last
        step left the scaled residual larger than it found it (MOTION_RESIDUAL: a rim astride a ditch's edge, where
        the balance steps), half of that step back (a backtracking line search over the rounds). ``delta`` holds
        each world's last step."""
        running = ops.where(motion_in[w, MOTION_STATUS] == float(STATUS_RUNNING), 1.0, 0.0)
        front_towed = vehicle[w, VEHICLE_FRONT_TOWED]
        rear_towed = vehicle[w, VEHICLE_REAR_TOWED]
        wheels, weight, radius_front, radius_rear, slip_sinkage, angle_code, balance_code, y = world_constants(
            w, vehicle)
        front_load, axle_front, axle_rear, kappa_front, kappa_rear = unknowns_of(w, unknowns_in)
        axle_total, load_front, load_rear = wheel_loads(w, vehicle, motion_in, front_load)
        fu, fn, fc0, fc1, fc2 = wheel_soil(w, motion_in[w, MOTION_FRONT_X], y, vehicle[w, VEHICLE_WIDTH_FRONT], cell_size,
                                           soil_index, soil_table)
        ru, rn, rc0, rc1, rc2 = wheel_soil(w, motion_in[w, MOTION_REAR_X], y, vehicle[w, VEHICLE_WIDTH_REAR], cell_size,
                                           soil_index, soil_table)
        f0 = report_at(sums_in, SLOT_FRONT * worlds + w, axle_front, kappa_front, radius_front, load_front, fu, fn, fc0,
                       fc1, fc2, slip_sinkage, angle_code, balance_code)
        r0 = report_at(sums_in, SLOT_REAR * worlds + w, axle_rear, kappa_rear, radius_rear, load_rear, ru, rn, rc0, rc1,
                       rc2, slip_sinkage, angle_code, balance_code)
        f1 = report_at(sums_in, SLOT_FRONT_AXLE * worlds + w, axle_front + AXLE_STEP, kappa_front, radius_front,
                       load_front, fu, fn, fc0, fc1, fc2, slip_sinkage, angle_code, balance_code)
        r1 = report_at(sums_in, SLOT_REAR_AXLE * worlds + w, axle_rear + AXLE_STEP, kappa_rear, radius_rear, load_rear,
                       ru, rn, rc0, rc1, rc2, slip_sinkage, angle_code, balance_code)
        towed_front = report_at(sums_in, SLOT_TOWED * worlds + w, axle_front, kappa_front + KAPPA_STEP, radius_front,
                                load_front, fu, fn, fc0, fc1, fc2, slip_sinkage, angle_code, balance_code)
        towed_rear = report_at(sums_in, SLOT_TOWED * worlds + w, axle_rear, kappa_rear + KAPPA_STEP, radius_rear,
                               load_rear, ru, rn, rc0, rc1, rc2, slip_sinkage, angle_code, balance_code)
        base = balance_of(f0, r0, front_load, w, vehicle, motion_in)
        moment = base[V.BALANCE_MOMENT]
        d_moment_load = balance_of(f0, r0, front_load + 1.0, w, vehicle, motion_in)[V.BALANCE_MOMENT] - moment
        d_moment_front_axle = (balance_of(f1, r0, front_load, w, vehicle, motion_in)[V.BALANCE_MOMENT] - moment) \
            / AXLE_STEP
        d_moment_rear_axle = (balance_of(f0, r1, front_load, w, vehicle, motion_in)[V.BALANCE_MOMENT] - moment) \
            / AXLE_STEP
        d_moment_front_kappa = front_towed * (balance_of(towed_front, r0, front_load, w, vehicle,
                                                         motion_in)[V.BALANCE_MOMENT] - moment) / KAPPA_STEP
        d_moment_rear_kappa = rear_towed * (balance_of(f0, towed_rear, front_load, w, vehicle,
                                                       motion_in)[V.BALANCE_MOMENT] - moment) / KAPPA_STEP
        R, Q = V.REPORT_RESIDUAL, V.REPORT_TORQUE
        front = step.wheel_step(f0[R], front_towed * f0[Q], (f1[R] - f0[R]) / AXLE_STEP, (f1[Q] - f0[Q]) / AXLE_STEP,
                                (towed_front[R] - f0[R]) / KAPPA_STEP, (towed_front[Q] - f0[Q]) / KAPPA_STEP,
                                -1.0 / wheels, front_towed)
        rear = step.wheel_step(r0[R], rear_towed * r0[Q], (r1[R] - r0[R]) / AXLE_STEP, (r1[Q] - r0[Q]) / AXLE_STEP,
                               (towed_rear[R] - r0[R]) / KAPPA_STEP, (towed_rear[Q] - r0[Q]) / KAPPA_STEP,
                               1.0 / wheels, rear_towed)
        newton_load = step.load_step(moment, d_moment_load, d_moment_front_axle, d_moment_rear_axle,
                                     d_moment_front_kappa, d_moment_rear_kappa, front, rear)
        solvable = front[4] * rear[4]
        now = scaled_residual(f0, r0, moment, load_front, load_rear, front_towed, rear_towed, radius_front,
                              radius_rear, weight, vehicle[w, VEHICLE_WHEELBASE]) + (1.0 - solvable) * 1e9
        before = motion_in[w, MOTION_RESIDUAL]
        # A damped Newton step: where the last step left the residual no smaller (a rim whose entry angle crosses a
        # braked wheel's peak angle on rough ground: the shear law turns, and full steps go back and forth), the
        # step is halved, round after round; where it shrank, the damping eases again.
        # A cycle across a kink (a rear wheel at the depth of the rut it runs in, where its stiffness jumps)
        # alternates a better and a worse iterate: a step that turns the axles back to no better than the step's
        # best is no progress either.
        best = motion_in[w, MOTION_BEST]
        turns = ops.where(delta_in[w, 1] * (front[0] + front[1] * newton_load) + delta_in[w, 2] * (
            rear[0] + rear[1] * newton_load) < 0.0, 1.0, 0.0)
        stalled = ops.max(ops.where(now >= before, 1.0, 0.0), turns * ops.where(now >= best, 1.0, 0.0)) \
            * ops.where(now > WORSE_FLOOR, 1.0, 0.0)
        trust = ops.where(stalled > 0.5, 0.5 * motion_in[w, MOTION_TRUST], ops.min(2.0 * motion_in[w, MOTION_TRUST],
                                                                                   1.0))
        limit = MOST_LOAD_MOVE * weight
        load_move = ops.min(ops.max(trust * newton_load, -limit), limit)
        # (selected, not multiplied: a singular world's NaN step must not reach its unknowns)
        move = ops.where(running * solvable > 0.5, 1.0, 0.0) * ops.where(ops.abs(load_move) < 1e30, 1.0, 0.0)
        margin = LOAD_MARGIN * axle_total
        new_load = ops.where(move > 0.5, ops.min(ops.max(front_load + load_move, margin), axle_total - margin),
                             front_load)
        front_axle_move = ops.where(move > 0.5, ops.min(ops.max(trust * (front[0] + front[1] * newton_load),
                                                                -MOST_AXLE_MOVE), MOST_AXLE_MOVE), 0.0)
        rear_axle_move = ops.where(move > 0.5, ops.min(ops.max(trust * (rear[0] + rear[1] * newton_load),
                                                               -MOST_AXLE_MOVE), MOST_AXLE_MOVE), 0.0)
        new_kappa_front = ops.where(front_towed * move > 0.5, ops.min(ops.max(kappa_front + ops.min(ops.max(
            trust * (front[2] + front[3] * newton_load), -MOST_KAPPA_MOVE), MOST_KAPPA_MOVE), KAPPA_LOWEST),
            KAPPA_HIGHEST), kappa_front)
        new_kappa_rear = ops.where(rear_towed * move > 0.5, ops.min(ops.max(kappa_rear + ops.min(ops.max(
            trust * (rear[2] + rear[3] * newton_load), -MOST_KAPPA_MOVE), MOST_KAPPA_MOVE), KAPPA_LOWEST),
            KAPPA_HIGHEST), kappa_rear)
        # the last step made it worse (twice, and beyond float32's noise): half of it back
        back = running * ops.where(now > ops.max(2.0 * before, WORSE_FLOOR), 1.0, 0.0)
        step_load = ops.where(back > 0.5, -0.5 * delta_in[w, 0], new_load - front_load)
        step_front = ops.where(back > 0.5, -0.5 * delta_in[w, 1], front_axle_move)
        step_rear = ops.where(back > 0.5, -0.5 * delta_in[w, 2], rear_axle_move)
        step_kappa_front = ops.where(back > 0.5, -0.5 * delta_in[w, 3], new_kappa_front - kappa_front)
        step_kappa_rear = ops.where(back > 0.5, -0.5 * delta_in[w, 4], new_kappa_rear - kappa_rear)
        unknowns_out[w, V.UNKNOWN_FRONT_LOAD] = front_load + step_load
        unknowns_out[w, V.UNKNOWN_AXLE_FRONT] = axle_front + step_front
        unknowns_out[w, V.UNKNOWN_AXLE_REAR] = axle_rear + step_rear
        unknowns_out[w, V.UNKNOWN_KAPPA_FRONT] = kappa_front + step_kappa_front
        unknowns_out[w, V.UNKNOWN_KAPPA_REAR] = kappa_rear + step_kappa_rear
        # the step a move back takes is the rest of the one it halves: the next move back halves that
        delta_out[w, 0] = ops.where(running > 0.5, ops.where(back > 0.5, 0.5 * delta_in[w, 0], step_load),
                                   delta_in[w, 0])
        delta_out[w, 1] = ops.where(running > 0.5, ops.where(back > 0.5, 0.5 * delta_in[w, 1], step_front),
                                   delta_in[w, 1])
        delta_out[w, 2] = ops.where(running > 0.5, ops.where(back > 0.5, 0.5 * delta_in[w, 2], step_rear),
                                   delta_in[w, 2])
        delta_out[w, 3] = ops.where(running > 0.5, ops.where(back > 0.5, 0.5 * delta_in[w, 3], step_kappa_front),
                                   delta_in[w, 3])
        delta_out[w, 4] = ops.where(running > 0.5, ops.where(back > 0.5, 0.5 * delta_in[w, 4], step_kappa_rear),
                                   delta_in[w, 4])
        motion_out[w, MOTION_RESIDUAL] = ops.where(running > 0.5, ops.where(back > 0.5, before, now),
                                                   motion_in[w, MOTION_RESIDUAL])  # a held world's kept
        motion_out[w, MOTION_BEST] = ops.where(running > 0.5, ops.min(now, best), best)
        # the step's size over the unknowns' resolutions (``finish``: at most 1 is converged)
        moved = ops.max(ops.abs(step_load) / (LOAD_RESOLUTION * weight),
                        ops.max(ops.abs(step_front), ops.abs(step_rear)) / AXLE_RESOLUTION)
        moved = ops.max(moved, ops.max(ops.abs(step_kappa_front), ops.abs(step_kappa_rear)) / KAPPA_RESOLUTION)
        # (the undamped step's: a step the damping made small has not converged)
        motion_out[w, MOTION_MOVED] = ops.where(running > 0.5, ops.where(move > 0.5, moved / trust, 1e9),
                                                motion_in[w, MOTION_MOVED])
        motion_out[w, MOTION_TRUST] = ops.where(running > 0.5, trust, motion_in[w, MOTION_TRUST])
        return 0

    @ops.func
    def scaled_residual(front: Report, rear: Report, moment: float, load_front: float, load_rear: float, front_towed: float,
                        rear_towed: float, radius_front: float, radius_rear: float, weight: float,
                        wheelbase: float) -> float:
        """The largest residual of a world's equations, each over its scale (a load, load x radius, W x D)."""
        R, Q = V.REPORT_RESIDUAL, V.REPORT_TORQUE
        worst = ops.max(ops.abs(front[R]) / ops.max(load_front, 1e-9), ops.abs(rear[R]) / ops.max(load_rear, 1e-9))
        worst = ops.max(worst, front_towed * ops.abs(front[Q]) / ops.max(load_front * radius_front, 1e-9))
        worst = ops.max(worst, rear_towed * ops.abs(rear[Q]) / ops.max(load_rear * radius_rear, 1e-9))
        return ops.max(worst, ops.abs(moment) / (weight * wheelbase))

    @ops.func
    def finish(w: int, cell_size: float, vehicle: ops.array2d_f, soil_index: ops.array3d_i, soil_table: ops.array3d_f,
               motion_in: ops.array2d_f, unknowns_in: ops.array2d_f, sums_in: ops.array2d_f, output_in: ops.array2d_f,
               worlds: int, motion_out: ops.array2d_f, output_out: ops.array2d_f):
        """World w's output row at its unknowns (the base slots of the last contact launch), its exit points, and
        its status: unconverged (the host solves it again), immobilised, at its last step, or running on."""
        running = ops.where(motion_in[w, MOTION_STATUS] == float(STATUS_RUNNING), 1.0, 0.0)
        wheels, weight, radius_front, radius_rear, slip_sinkage, angle_code, balance_code, y = world_constants(
            w, vehicle)
        front_x = motion_in[w, MOTION_FRONT_X]
        rear_x = motion_in[w, MOTION_REAR_X]
        front_load, axle_front, axle_rear, kappa_front, kappa_rear = unknowns_of(w, unknowns_in)
        axle_total, load_front, load_rear = wheel_loads(w, vehicle, motion_in, front_load)
        fu, fn, fc0, fc1, fc2 = wheel_soil(w, front_x, y, vehicle[w, VEHICLE_WIDTH_FRONT], cell_size, soil_index,
                                           soil_table)
        ru, rn, rc0, rc1, rc2 = wheel_soil(w, rear_x, y, vehicle[w, VEHICLE_WIDTH_REAR], cell_size, soil_index,
                                           soil_table)
        front = report_at(sums_in, SLOT_FRONT * worlds + w, axle_front, kappa_front, radius_front, load_front, fu, fn,
                          fc0, fc1, fc2, slip_sinkage, angle_code, balance_code)
        rear = report_at(sums_in, SLOT_REAR * worlds + w, axle_rear, kappa_rear, radius_rear, load_rear, ru, rn, rc0,
                         rc1, rc2, slip_sinkage, angle_code, balance_code)
        vehicle_now = balance_of(front, rear, front_load, w, vehicle, motion_in)
        residual = scaled_residual(front, rear, vehicle_now[V.BALANCE_MOMENT], load_front, load_rear,
                                   vehicle[w, VEHICLE_FRONT_TOWED], vehicle[w, VEHICLE_REAR_TOWED], radius_front,
                                   radius_rear, weight, vehicle[w, VEHICLE_WHEELBASE])
        # outside the model (a wheel sunk past its radius, a rebound past its sinkage) or a load at its bound:
        # the host's solve says which
        outside = ops.where(front[V.REPORT_SINKAGE] >= radius_front, 1.0, 0.0) + ops.where(
            rear[V.REPORT_SINKAGE] >= radius_rear, 1.0, 0.0) + ops.where(
            front[V.REPORT_RECOVERY] > front[V.REPORT_SINKAGE_STATIC], 1.0, 0.0) + ops.where(
            rear[V.REPORT_RECOVERY] > rear[V.REPORT_SINKAGE_STATIC], 1.0, 0.0)
        margin = 1.01 * LOAD_MARGIN * axle_total
        at_bound = ops.where(front_load <= margin, 1.0, 0.0) + ops.where(front_load >= axle_total - margin, 1.0, 0.0)
        settled = ops.where(residual <= TOLERANCE, 1.0, 0.0) + ops.where(motion_in[w, MOTION_MOVED] <= 1.0, 1.0, 0.0)
        # a world the host solved its robust way this step is trusted (the reference solver's answer stands)
        unconverged = (ops.where(settled > 0.0, 0.0, 1.0) + outside + at_bound) * (1.0 - motion_in[w, MOTION_TRUSTED])
        effort = vehicle_now[V.BALANCE_EFFORT]
        braking = vehicle[w, VEHICLE_BRAKING]
        stuck = vehicle[w, VEHICLE_STOP] * ops.where(braking > 0.5, ops.where(effort > 0.0, 1.0, 0.0),
                                                     ops.where(effort < 0.0, 1.0, 0.0))
        last = ops.where(motion_in[w, MOTION_STEP] >= vehicle[w, VEHICLE_LAST_STEP], 1.0, 0.0)
        status = ops.where(unconverged > 0.0, float(STATUS_UNCONVERGED), ops.where(
            stuck > 0.0, ops.where(braking > 0.5, float(STATUS_SLIDES), float(STATUS_CANNOT_CLIMB)),
            ops.where(last > 0.0, float(STATUS_LAST_STEP), float(STATUS_RUNNING))))
        motion_out[w, MOTION_STATUS] = ops.where(running > 0.5, status, motion_in[w, MOTION_STATUS])
        # (MOTION_RESIDUAL is the Newton steps' own: a block of more steps goes on judging its last one; a held
        # world's slots are lifted, so only a running world's pitch and exit points are its own)
        motion_out[w, MOTION_INCLINATION] = ops.where(running > 0.5, vehicle_now[V.BALANCE_INCLINATION],
                                                      motion_in[w, MOTION_INCLINATION])
        motion_out[w, MOTION_EXIT_FRONT] = ops.where(running > 0.5, front_x - radius_front * ops.sin(
            front[V.REPORT_EXIT]), motion_in[w, MOTION_EXIT_FRONT])
        motion_out[w, MOTION_EXIT_REAR] = ops.where(running > 0.5, rear_x - radius_rear * ops.sin(
            rear[V.REPORT_EXIT]), motion_in[w, MOTION_EXIT_REAR])
        row = Output(motion_in[w, MOTION_ELAPSED], rear_x - vehicle[w, VEHICLE_START], rear_x, front_x, motion_in[w, MOTION_SLOPE],
               motion_in[w, MOTION_SLIP], front_load, vehicle_now[V.BALANCE_REAR_LOAD], vehicle_now[V.BALANCE_INCLINATION],
               front[V.REPORT_SINKAGE], rear[V.REPORT_SINKAGE], front[V.REPORT_RECOVERY], rear[V.REPORT_RECOVERY],
               vehicle_now[V.BALANCE_TOTAL_SINKAGE], signed_slip(kappa_front), signed_slip(kappa_rear),
               wheels * front[V.REPORT_TORQUE], wheels * rear[V.REPORT_TORQUE], vehicle_now[V.BALANCE_EFFORT_FRONT],
               vehicle_now[V.BALANCE_EFFORT_REAR], effort, axle_front, axle_rear, residual)
        for q in range(OUTPUT_COUNT):  # an ended world keeps its last row
            output_out[w, q] = ops.where(running > 0.5, row[q], output_in[w, q])
        return 0

    @ops.func
    def place_ruts(w: int, cell_size: float, vehicle: ops.array2d_f, motion_in: ops.array2d_f,
                   unknowns_in: ops.array2d_f, worlds: int, motion_out: ops.array2d_f, wheel_out: ops.array2d_f,
                   window_out: ops.array2d_i):
        """The soil update's slots of world w (front: row w, rear: row N + w), each over the stretch its exit point
        passed since its last write (none at the first step, where the stretches start); the written ends move."""
        first = ops.where(motion_in[w, MOTION_STEP] < 0.5, 1.0, 0.0)
        writes = ops.where(motion_in[w, MOTION_STATUS] == float(STATUS_UNCONVERGED), 0.0, 1.0) * (1.0 - first)
        lift = (1.0 - writes) * LIFTED
        speed = vehicle[w, VEHICLE_SPEED]
        slip_sinkage = vehicle[w, VEHICLE_SLIP_SINKAGE]
        exit_front = motion_in[w, MOTION_EXIT_FRONT]
        exit_rear = motion_in[w, MOTION_EXIT_REAR]
        written_front = ops.where(first > 0.5, exit_front, motion_in[w, MOTION_WRITTEN_FRONT])
        written_rear = ops.where(first > 0.5, exit_rear, motion_in[w, MOTION_WRITTEN_REAR])
        to_front = ops.where(writes > 0.5, ops.max(written_front, exit_front), written_front)
        to_rear = ops.where(writes > 0.5, ops.max(written_rear, exit_rear), written_rear)
        slot_row(w, w, motion_in[w, MOTION_FRONT_X], unknowns_in[w, V.UNKNOWN_AXLE_FRONT] + lift,
                 vehicle[w, VEHICLE_RADIUS_FRONT], vehicle[w, VEHICLE_WIDTH_FRONT], unknowns_in[w, V.UNKNOWN_KAPPA_FRONT],
                 slip_sinkage, written_front, to_front, speed, vehicle[w, VEHICLE_CORNER_Y_FRONT],
                 vehicle[w, VEHICLE_OFFSET_Y_FRONT], cell_size, wheel_out, window_out)
        slot_row(worlds + w, w, motion_in[w, MOTION_REAR_X], unknowns_in[w, V.UNKNOWN_AXLE_REAR] + lift,
                 vehicle[w, VEHICLE_RADIUS_REAR], vehicle[w, VEHICLE_WIDTH_REAR], unknowns_in[w, V.UNKNOWN_KAPPA_REAR],
                 slip_sinkage, written_rear, to_rear, speed, vehicle[w, VEHICLE_CORNER_Y_REAR],
                 vehicle[w, VEHICLE_OFFSET_Y_REAR], cell_size, wheel_out, window_out)
        motion_out[w, MOTION_WRITTEN_FRONT] = to_front
        motion_out[w, MOTION_WRITTEN_REAR] = to_rear
        return 0

    @ops.func
    def advance(w: int, cell_size: float, vehicle: ops.array2d_f, slips: ops.array2d_f, slopes: ops.array2d_f,
                motion_in: ops.array2d_f, worlds: int, motion_out: ops.array2d_f):
        """World w a step on, if it runs: the rear axle by the step length at V = kappa R omega, the front axle a
        wheelbase ahead at the inclination just solved; then the new step's slip and slope."""
        running = ops.where(motion_in[w, MOTION_STATUS] == float(STATUS_RUNNING), 1.0, 0.0)
        step_length = vehicle[w, VEHICLE_STEP_LENGTH]
        kappa = travel_ratio(motion_in[w, MOTION_SLIP])
        step = motion_in[w, MOTION_STEP] + running
        rear_x = vehicle[w, VEHICLE_START] + step * step_length  # (a sum of steps would gather float32's errors)
        front_x = ops.where(running > 0.5, rear_x + vehicle[w, VEHICLE_WHEELBASE] * ops.cos(
            motion_in[w, MOTION_INCLINATION]), motion_in[w, MOTION_FRONT_X])
        motion_out[w, MOTION_ELAPSED] = motion_in[w, MOTION_ELAPSED] + running * step_length / (kappa * vehicle[
            w, VEHICLE_SPEED])
        motion_out[w, MOTION_REAR_X] = rear_x
        motion_out[w, MOTION_FRONT_X] = front_x
        motion_out[w, MOTION_STEP] = step
        motion_out[w, MOTION_RESIDUAL] = ops.where(running > 0.5, UNSEEN, motion_in[w, MOTION_RESIDUAL])
        motion_out[w, MOTION_BEST] = ops.where(running > 0.5, UNSEEN, motion_in[w, MOTION_BEST])
        motion_out[w, MOTION_TRUST] = ops.where(running > 0.5, 1.0, motion_in[w, MOTION_TRUST])
        conditions(w, cell_size, vehicle, slips, slopes, motion_out, worlds, motion_out)  # at the new position
        return 0

    @ops.func
    def conditions(w: int, cell_size: float, vehicle: ops.array2d_f, slips: ops.array2d_f, slopes: ops.array2d_f,
                   motion_in: ops.array2d_f, worlds: int, motion_out: ops.array2d_f):
        """World w's slip at its step (its schedule, a row of ``slips``) and slope under its mid-point (its slope
        profile at the cell centres, a row of ``slopes``, linearly between them)."""
        step = ops.floor_index(motion_in[w, MOTION_STEP] + 0.5)
        motion_out[w, MOTION_SLIP] = slips[ops.world_row(w, slips.shape[0]), ops.min(step, slips.shape[1] - 1)]
        middle = 0.5 * (motion_in[w, MOTION_REAR_X] + motion_in[w, MOTION_FRONT_X]) / cell_size - 0.5
        i = ops.min(ops.max(ops.floor_index(middle), 0), slopes.shape[1] - 2)
        share = ops.min(ops.max(middle - ops.real(i), 0.0), 1.0)
        row = ops.world_row(w, slopes.shape[0])
        motion_out[w, MOTION_SLOPE] = (1.0 - share) * slopes[row, i] + share * slopes[row, i + 1]
        return 0

    return types.SimpleNamespace(place=place, update=update, finish=finish, place_ruts=place_ruts, advance=advance,
                                 conditions=conditions, report_at=report_at, wheel_soil=wheel_soil,
                                 balance_of=balance_of, scaled_residual=scaled_residual, travel_ratio=travel_ratio,
                                 signed_slip=signed_slip, slot_row=slot_row, step=step)
