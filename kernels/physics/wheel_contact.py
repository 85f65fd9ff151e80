"""Per-cell bodies of the grid wheel: a rigid cylinder over a soil grid, evaluated cell by cell.

Frame (``TerrainModel``): x forward along the slope, y to the left, z normal to the undeformed mean surface. A wheel
of radius R and width B has its axle at height z_a above the cell at (offset_x, offset_y) of its window. Over a point
at distance d = x - x_a ahead of the axle the rim's lowest point is at z_a - sqrt(R^2 - d^2) (exact, no ray casting),
at the central angle theta = asin(d / R) (positive towards travel, as in the analytic wheel).

A shell works out ``world_of`` (world w's rows of the broadcast arrays, its window's corner) and ``wheel_of`` (its
row of the wheel table) once per thread, and ``cell_column`` (a cell's state, soil constants and the powers of its
two memories) once per cell. From the column, ``cell_contact`` returns one cell's contribution to its wheel's
resultants (the sums and maxima of ``terrasim.kernels.layout``); the device shells reduce them per world through
``cell_contribution``, which skips the cells ``cell_may_touch`` rules out (their contribution is ``no_contact()``).
``cell_leave_rut`` writes the state a wheel in steady rolling leaves in the cell. ``contact_at`` is the whole chain for
one cell from the arrays (NumPy, Warp's tape). Each cell samples the rim at ``samples`` points along x (composite
midpoint): the exit contact is only a few millimetres long, and one sample per cell resolves it poorly (see
``README``).

The steady-rolling assumption (docs/model.md §7.4): every cell behind bottom dead centre was pressed to the depth
the rim reaches at bottom dead centre as the wheel rolled over it, so its memory is max(state memory, that depth);
cells ahead keep the memory the state holds (virgin soil, or the rut of a wheel that ran before).
"""


import math
import types

from terrasim.kernels import layout as L


def make_wheel_contact(ops, laws, samples: int = 2):
    """The bodies compiled for ``ops``; ``samples`` sub-cells per cell along x."""
    Contribution = ops.vector_type(L.CONTRIBUTION_COUNT)
    Column = ops.vector_type(L.COLUMN_COUNT)
    Loads = ops.vector_type(L.LOAD_COUNT)
    WheelRow = ops.vector_type(L.WHEEL_COLUMNS)
    World = ops.index_vector_type(L.WORLD_COUNT)
    assert L.WHEEL_COLUMNS == 11, "wheel_of lists the wheel table's columns one by one"
    inverse_samples = 1.0 / float(samples)
    full_turn = 2.0 * math.pi
    BRANCHES = ops.branches  # per-thread shells skip the work of the side not taken (the ``ops`` contract)

    @ops.func
    def edge_share(t: float) -> float:
        """clamp(t, 0, 1), with the derivative at t = 1 kept and at t = 0 dropped: where a wheel's edge lies on a
        cell boundary (B a whole number of cells) exactly one of the two cells carries d(cover)/dB, not none."""
        return ops.where(t > 1.0, 1.0, ops.where(t > 0.0, t, 0.0))

    @ops.func
    def lateral_cover(jj: int, cell_size: float, wheel_offset_y: float, half_width: float) -> float:
        """Fraction of cell column jj's width under a wheel (mid-plane at wheel_offset_y, half-width half_width).
        The edges are taken in cell units, once per wheel, so both cells beside an edge see the same number (the
        subtraction of a cell index is exact) and the tape's derivative is consistent with the area."""
        upper = edge_share((wheel_offset_y + half_width) / cell_size - ops.real(jj))
        lower = edge_share(ops.real(jj) + 1.0 - (wheel_offset_y - half_width) / cell_size)
        return ops.max(upper + lower - 1.0, 0.0)

    @ops.func
    def rim_rise(ahead: float, radius: float) -> float:
        """R - sqrt(R^2 - x^2): how far the rim at x ahead of bottom dead centre stands above its lowest point,
        written without the cancellation (the rebound behind the wheel is micrometres deep)."""
        return ahead * ahead / (radius + ops.sqrt(ops.max(radius * radius - ahead * ahead, 1e-30)))

    @ops.func
    def astride_pressure(astride: float, excess_a: float, excess_b: float, sinkage_max: float, pressure_yield: float,
                         rebound: float, reloading_work: float, modulus: float, exponent: float,
                         unloading_modulus: float, unloading_exponent: float) -> float:
        """``mean_pressure_at_memory`` where ``astride`` is 1 (the one sample a row of cells holds whose stretch
        spans bottom dead centre: its part ahead of it), else 0. The device shells branch: three powers a sample
        saved on every other."""
        value = 0.0
        if BRANCHES:
            if astride > 0.0:
                value = laws.mean_pressure_at_memory(excess_a, excess_b, sinkage_max, pressure_yield, rebound,
                                                     reloading_work, modulus, exponent, unloading_modulus,
                                                     unloading_exponent)
        else:
            value = astride * laws.mean_pressure_at_memory(excess_a, excess_b, sinkage_max, pressure_yield, rebound,
                                                           reloading_work, modulus, exponent, unloading_modulus,
                                                           unloading_exponent)
        return value

    @ops.func
    def scm_braked_shear(slip_now: float, slippage_peak: float, ahead_of_peak: float, strength: float,
                         shear_rate: float) -> float:
        """SCM's stress of a braked wheel's sample, ``ahead_of_peak`` of whose stretch lies ahead of the peak
        angle: Janosi's traction there, the reversed sliding's behind it (analytic.laws.shear_stress_scm)."""
        return ahead_of_peak * laws.janosi_traction(slip_now, strength, shear_rate) + (
            1.0 - ahead_of_peak) * laws.scm_reverse_shear(slip_now, slippage_peak, strength, shear_rate)

    @ops.func
    def braked_shear(slip_now: float, angle: float, peak: float, slippage_peak: float, behind: float, before: float,
                     radius: float, strength: float, shear_rate: float, law: float) -> float:
        """A braked wheel's (kappa > 1) shear stress at a sample: Muro's traction, untraction and reverse traction
        about the peak angle (eqs 11, 14-17), or SCM's, which turns at once where the sliding reverses: each part
        of the sample's stretch, [behind, before] along x, takes its own side's law, so the torque varies
        continuously as the peak moves across a sample (Muro's untraction branch is continuous there already)."""
        ahead_of_peak = ops.min(ops.max((before - radius * ops.sin(peak)) / (before - behind), 0.0), 1.0)
        slip_peak = ops.where(angle >= peak, slip_now, slippage_peak)
        value = 0.0
        if BRANCHES:  # the law is the soil's: the lanes of a warp agree but where two soils meet
            if law > 0.5:
                value = scm_braked_shear(slip_now, slippage_peak, ahead_of_peak, strength, shear_rate)
            else:
                value = laws.shear_stress(slip_now, slip_peak, strength, shear_rate)
        else:
            value = ops.where(law > 0.5, scm_braked_shear(slip_now, slippage_peak, ahead_of_peak, strength, shear_rate),
                              laws.shear_stress(slip_now, slip_peak, strength, shear_rate))
        return value

    @ops.func
    def sample_shear(slip_now: float, angle: float, peak: float, slippage_peak: float, behind: float, before: float,
                     radius: float, strength: float, shear_rate: float, law: float, kappa: float) -> float:
        """The shear stress at a sample. Where kappa <= 1 (driven or towed) the soil slides forward all along the
        contact, and both laws are Janosi's traction (eq 11): the braked laws give exactly that there, and the
        device shells skip them (kappa is the wheel's: every lane of a thread block agrees)."""
        traction = laws.janosi_traction(slip_now, strength, shear_rate)
        value = traction
        if BRANCHES:
            if kappa > 1.0:
                value = braked_shear(slip_now, angle, peak, slippage_peak, behind, before, radius, strength,
                                     shear_rate, law)
        else:
            value = ops.where(kappa > 1.0, braked_shear(slip_now, angle, peak, slippage_peak, behind, before, radius,
                                                        strength, shear_rate, law), traction)
        return value

    @ops.func
    def swept_angle(cos_a: float, sin_a: float, cos_b: float, sin_b: float) -> float:
        """a + b for two angles in [0, pi], from their cosines and sines: one atan2 of the sum's sine and cosine
        (the angle-sum identity), not an inverse function for each angle. atan2, not acos of the cosine: acos is
        ill-conditioned at small sums (a rim that barely touches), where it lost ~1e-5 m of slippage in float32."""
        angle = ops.atan2(sin_a * cos_b + cos_a * sin_b, cos_a * cos_b - sin_a * sin_b)
        return ops.where(angle < 0.0, angle + full_turn, angle)

    @ops.func
    def peak_slippage(kappa: float, cos_entry: float, radius: float) -> float:
        """j at a braked wheel's peak angle (eq 13), or at the entry where the peak lies ahead of it, from the cosine
        of the entry angle."""
        entry = ops.acos(cos_entry)
        peak = ops.min(laws.peak_angle(kappa), entry)
        return laws.slippage(ops.max(peak, 0.0), entry, kappa, radius)

    @ops.func
    def braked_peak_slippage(kappa: float, cos_entry: float, radius: float) -> float:
        """``peak_slippage`` for a braked wheel (kappa > 1), else 0: a driven or towed wheel's slippage peaks at the
        exit. The device shells skip its acos for those (kappa is the wheel's: a thread block's lanes agree)."""
        value = 0.0
        if BRANCHES:
            if kappa > 1.0:
                value = peak_slippage(kappa, cos_entry, radius)
        else:
            value = ops.where(kappa > 1.0, peak_slippage(kappa, cos_entry, radius), 0.0)
        return value

    @ops.func
    def no_contact() -> Contribution:
        """The contribution of a cell the rim does not press: ``cell_contact``'s value there."""
        return Contribution(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, L.NO_SURFACE)

    # --- what a thread works out once for its world -------------------------------------------------------------
    @ops.func
    def world_of(w: int, height_initial: ops.array3d_f, soil_index: ops.array3d_i, soil_table: ops.array3d_f,
                 height_in: ops.array3d_f, height_out: ops.array3d_f, window: ops.array2d_i) -> World:
        """World w's rows of the broadcast arrays (``layout.WORLD_FIELDS``) and its window's corner cell. A
        thread's cells are all of one world, so the shells call it once per thread: the divisions of the modulos
        and the window's loads then stay out of the cell loop, which the compiler cannot hoist them from (the soil
        update's stores may alias any array)."""
        return World(ops.world_row(w, height_initial.shape[0]), ops.world_row(w, soil_index.shape[0]),
                     ops.world_row(w, soil_table.shape[0]), ops.world_row(w, height_in.shape[0]),
                     ops.world_row(w, height_out.shape[0]), window[w, 0], window[w, 1])

    @ops.func
    def wheel_of(w: int, wheel: ops.array2d_f) -> WheelRow:
        """World w's row of the wheel table (``layout.WHEEL_FIELDS``), loaded once per thread as ``world_of``."""
        return WheelRow(wheel[w, 0], wheel[w, 1], wheel[w, 2], wheel[w, 3], wheel[w, 4], wheel[w, 5], wheel[w, 6],
                        wheel[w, 7], wheel[w, 8], wheel[w, 9], wheel[w, 10])

    # --- what a cell reads once, for the contact guard, the stress evaluation and the soil update ------------------
    @ops.func
    def cell_index(world: World, jj: int, ii: int, height_initial: ops.array3d_f):
        """The grid cell (i along x, j along y) under window cell (jj, ii), clamped to the grid, its offset in a
        row of any grid (j times the cells along x, plus i: the same for every grid, worked out once), and 1.0 where
        the window cell lies on the grid (0.0 where it hangs over an edge: it carries nothing)."""
        i_raw = world[L.WORLD_CORNER_X] + ii
        j_raw = world[L.WORLD_CORNER_Y] + jj
        i = ops.min(ops.max(i_raw, 0), height_initial.shape[2] - 1)
        j = ops.min(ops.max(j_raw, 0), height_initial.shape[1] - 1)
        return i, j, j * height_initial.shape[2] + i, ops.where(i == i_raw, 1.0, 0.0) * ops.where(j == j_raw, 1.0, 0.0)

    @ops.func
    def centre_ahead_of(ii: int, tyre: WheelRow, cell_size: float) -> float:
        """How far the centre of window column ii lies ahead of the wheel's bottom dead centre, along x."""
        return (ops.real(ii) + 0.5) * cell_size - tyre[L.WHEEL_OFFSET_X]

    @ops.func
    def cell_loads(world: World, jj: int, ii: int, height_initial: ops.array3d_f, soil_index: ops.array3d_i,
                   height_in: ops.array3d_f, sinkage_max_in: ops.array3d_f, displaced_in: ops.array3d_f):
        """What window cell (jj, ii)'s column reads from the grids, and nothing else: its float loads
        (``layout.LOAD_FIELDS``) and its soil id. A shell that issues the next cell's loads before this cell's work
        (Warp's fused pass) hides their latency."""
        i, j, plane, _ = cell_index(world, jj, ii, height_initial)
        ws = world[L.WORLD_STATE]
        loads = Loads(ops.load(height_initial, world[L.WORLD_MODEL], j, i, plane),
                      ops.load(displaced_in, ws, j, i, plane), ops.load(sinkage_max_in, ws, j, i, plane),
                      ops.load(height_in, ws, j, i, plane))
        return loads, ops.load_index(soil_index, world[L.WORLD_SOIL_INDEX], j, i, plane)

    @ops.func
    def column_of(world: World, tyre: WheelRow, jj: int, ii: int, loads: Loads, sid: int, cell_size: float,
                  height_initial: ops.array3d_f, soil_table: ops.array3d_f) -> Column:
        """Window cell (jj, ii)'s column (``layout.COLUMN_FIELDS``) from its ``cell_loads`` (its float loads and soil
        id ``sid``): its state, its soil's constants, where it lies under the wheel, and the yield pressure and
        rebound of the two memories the rim meets over it: ahead of bottom dead centre the column's own, behind it
        the bottom depth's (steady rolling)."""
        i, j, plane, in_grid = cell_index(world, jj, ii, height_initial)
        wt = world[L.WORLD_SOIL_TABLE]
        bekker_width = tyre[L.WHEEL_BEKKER_WIDTH]
        # k = k_c / b + k_phi and k_u = k_c_unload / b + k_phi_unload (analytic.soil.Soil.loading_modulus,
        # unloading_modulus), b the width or SCM's patch 2A/P
        modulus = ops.table(soil_table, wt, sid, L.SOIL_K_C) / bekker_width \
            + ops.table(soil_table, wt, sid, L.SOIL_K_PHI)
        unloading_modulus = ops.table(soil_table, wt, sid, L.SOIL_K_C_UNLOAD) / bekker_width \
            + ops.table(soil_table, wt, sid, L.SOIL_K_PHI_UNLOAD)
        exponent = ops.table(soil_table, wt, sid, L.SOIL_N)
        unloading_exponent = ops.table(soil_table, wt, sid, L.SOIL_N_UNLOAD)
        ground = loads[L.LOAD_GROUND]
        displaced = loads[L.LOAD_DISPLACED]
        reference = ground - displaced  # the column's surface before compaction
        memory = loads[L.LOAD_MEMORY]
        bottom_depth = reference - (tyre[L.WHEEL_AXLE_HEIGHT] - tyre[L.WHEEL_RADIUS])  # at bottom dead centre
        memory_rear = ops.max(memory, bottom_depth)
        yield_front = laws.pressure_loading(memory, modulus, exponent)
        yield_rear = laws.pressure_loading(memory_rear, modulus, exponent)
        return Column(
            ground, displaced, reference, memory, loads[L.LOAD_SURFACE],
            in_grid * lateral_cover(jj, cell_size, tyre[L.WHEEL_OFFSET_Y], 0.5 * tyre[L.WHEEL_WIDTH]),
            centre_ahead_of(ii, tyre, cell_size), bottom_depth, memory_rear,
            modulus, exponent, unloading_modulus, unloading_exponent, yield_front, yield_rear,
            laws.recovery(yield_front, unloading_modulus, unloading_exponent),
            laws.recovery(yield_rear, unloading_modulus, unloading_exponent),
            ops.table(soil_table, wt, sid, L.SOIL_COHESION), ops.table(soil_table, wt, sid, L.SOIL_FRICTION),
            ops.table(soil_table, wt, sid, L.SOIL_SHEAR_RATE), ops.table(soil_table, wt, sid, L.SOIL_LAW),
            ops.table(soil_table, wt, sid, L.SOIL_DAMPING), ops.table(soil_table, wt, sid, L.SOIL_C0),
            ops.table(soil_table, wt, sid, L.SOIL_C1), ops.table(soil_table, wt, sid, L.SOIL_C2))

    @ops.func
    def cell_column(
        world: World,
        tyre: WheelRow,
        jj: int,
        ii: int,
        # Model:
        cell_size: float,
        height_initial: ops.array3d_f,
        soil_index: ops.array3d_i,
        soil_table: ops.array3d_f,
        # State in:
        height_in: ops.array3d_f,
        sinkage_max_in: ops.array3d_f,
        displaced_in: ops.array3d_f,
    ) -> Column:
        """Window cell (jj, ii)'s column: ``column_of`` its ``cell_loads``."""
        loads, sid = cell_loads(world, jj, ii, height_initial, soil_index, height_in, sinkage_max_in, displaced_in)
        return column_of(world, tyre, jj, ii, loads, sid, cell_size, height_initial, soil_table)

    # --- the order a shell walks a window in (once per thread) ----------------------------------------------------
    @ops.func
    def contact_columns(world: World, tyre: WheelRow, cell_size: float, count_y: int, count_x: int,
                        height_initial: ops.array3d_f, soil_index: ops.array3d_i, soil_table: ops.array3d_f,
                        height_in: ops.array3d_f, sinkage_max_in: ops.array3d_f, displaced_in: ops.array3d_f):
        """The window columns [lo, hi) the rim presses, estimated once per thread from the column under the axle:
        from the exit, where the rim has risen by the rebound behind bottom dead centre, to the entry, where it meets
        the surface ahead, with a cell's margin each side. Only the order in which a shell walks the cells uses it
        (the band first, so the lanes of a warp agree on ``cell_may_touch``): every cell is still walked and
        guarded, and a poor estimate costs time, never a result."""
        radius = tyre[L.WHEEL_RADIUS]
        axle_ii = ops.min(ops.max(int(tyre[L.WHEEL_OFFSET_X] / cell_size), 0), count_x - 1)
        axle_jj = ops.min(ops.max(int(tyre[L.WHEEL_OFFSET_Y] / cell_size), 0), count_y - 1)
        column = cell_column(world, tyre, axle_jj, axle_ii, cell_size, height_initial, soil_index, soil_table,
                             height_in, sinkage_max_in, displaced_in)
        clearance = tyre[L.WHEEL_AXLE_HEIGHT] - column[L.COLUMN_SURFACE]  # the axle above the surface
        # (an axle below the surface: the whole front half of the rim is in the soil)
        ahead = ops.where(clearance > 0.0, ops.sqrt(ops.max(radius * radius - clearance * clearance, 0.0)), radius)
        # behind, the rim leaves the rebounded surface where it has risen by u + (bottom depth - memory)
        rise = ops.min(ops.max(column[L.COLUMN_REBOUND_REAR] + column[L.COLUMN_BOTTOM_DEPTH]
                               - column[L.COLUMN_MEMORY_REAR], 0.0), radius)
        behind = ops.sqrt(rise * (2.0 * radius - rise))
        lo = ops.min(ops.max(int((tyre[L.WHEEL_OFFSET_X] - behind) / cell_size) - 1, 0), count_x)
        hi = ops.min(ops.max(int((tyre[L.WHEEL_OFFSET_X] + ahead) / cell_size) + 2, lo), count_x)
        return lo, hi

    # --- the contact guard and the stress evaluation --------------------------------------------------------------
    @ops.func
    def cell_may_touch(column: Column, tyre: WheelRow, cell_size: float) -> float:
        """1 where the rim may press the cell somewhere along it, else 0.

        Where it is 0 no sample reaches either memory's rebounded surface (the rim's deepest point over the cell is
        above both), so ``cell_contact`` returns ``no_contact()`` exactly; the device shells test it first and skip
        the stress evaluation there: about three quarters of a wheel's window lie ahead of the entry or behind the
        exit. Cheap: no power beyond the column's, none of the per-sample work."""
        radius = tyre[L.WHEEL_RADIUS]
        centre_ahead = column[L.COLUMN_CENTRE_AHEAD]
        nearest = ops.min(ops.max(centre_ahead - 0.5 * cell_size, 0.0), centre_ahead + 0.5 * cell_size)
        reach = column[L.COLUMN_BOTTOM_DEPTH] - rim_rise(nearest, radius)  # the rim's deepest over the cell
        margin = 1e-6 * radius  # far above the rounding of the depths (~1e-9 m), far below a rebound
        # a sample's stretch ahead of bottom dead centre meets the column's memory, the stretch behind it the bottom
        # depth's: each part exists only where the cell reaches that side
        ahead_part = ops.where(centre_ahead + 0.5 * cell_size > -margin, 1.0, 0.0)
        behind_part = ops.where(centre_ahead - 0.5 * cell_size < margin, 1.0, 0.0)
        front = ahead_part * ops.where(
            reach - column[L.COLUMN_MEMORY] + column[L.COLUMN_REBOUND_FRONT] > -margin, 1.0, 0.0)
        rear = behind_part * ops.where(
            reach - column[L.COLUMN_MEMORY_REAR] + column[L.COLUMN_REBOUND_REAR] > -margin, 1.0, 0.0)
        return ops.where(column[L.COLUMN_COVER] > 0.0, 1.0, 0.0) * ops.where(ops.abs(nearest) < radius, 1.0, 0.0) \
            * ops.max(front, rear)

    @ops.func
    def along_cell(centre_ahead: float, fraction: float, cell_size: float) -> float:
        """How far the point ``fraction`` of the way along a cell (0 its rear end, 1 its front end) lies ahead of
        bottom dead centre: the samples' ends and middles."""
        return centre_ahead + (fraction - 0.5) * cell_size

    @ops.func
    def cell_contact(column: Column, tyre: WheelRow, cell_size: float) -> Contribution:
        """One cell's contribution to its wheel's resultants (``layout.CONTRIBUTION_FIELDS``)."""
        radius = tyre[L.WHEEL_RADIUS]
        axle = tyre[L.WHEEL_AXLE_HEIGHT]
        kappa = tyre[L.WHEEL_KAPPA]
        speed = tyre[L.WHEEL_SPEED]
        modulus = column[L.COLUMN_MODULUS]
        exponent = column[L.COLUMN_EXPONENT]
        unloading_modulus = column[L.COLUMN_UNLOADING_MODULUS]
        unloading_exponent = column[L.COLUMN_UNLOADING_EXPONENT]
        law = column[L.COLUMN_LAW]
        damping = column[L.COLUMN_DAMPING]
        cohesion = column[L.COLUMN_COHESION]
        friction = column[L.COLUMN_FRICTION]
        shear_rate = column[L.COLUMN_SHEAR_RATE]
        cover = column[L.COLUMN_COVER]
        centre_ahead = column[L.COLUMN_CENTRE_AHEAD]
        memory = column[L.COLUMN_MEMORY]
        surface = column[L.COLUMN_SURFACE]
        bottom_depth = column[L.COLUMN_BOTTOM_DEPTH]
        memory_rear = column[L.COLUMN_MEMORY_REAR]
        yield_front = column[L.COLUMN_YIELD_FRONT]
        yield_rear = column[L.COLUMN_YIELD_REAR]
        rebound_front = column[L.COLUMN_REBOUND_FRONT]
        rebound_rear = column[L.COLUMN_REBOUND_REAR]

        # The rim meets this column's present surface at the entry angle; the slippage counts from there (eq 10).
        cos_entry = ops.min(ops.max((axle - surface) / radius, -1.0), 1.0)
        entry = ops.acos(cos_entry)
        sin_entry = ops.sin(entry)
        peak = ops.min(laws.peak_angle(kappa), entry)
        slippage_peak = braked_peak_slippage(kappa, cos_entry, radius)
        sample_area = cell_size * cell_size * inverse_samples * cover
        # the reloading work of the two memories (their yield pressure and rebound are the column's)
        work_front = laws.rebound_work(rebound_front, unloading_modulus, unloading_exponent)
        work_rear = laws.rebound_work(rebound_rear, unloading_modulus, unloading_exponent)

        normal_vertical = 0.0
        normal_moment = 0.0
        normal_horizontal = 0.0
        compaction = 0.0
        torque = 0.0
        shear_vertical = 0.0
        contact_area = 0.0
        pressure_max = 0.0
        slippage_max = 0.0
        entry_surface = L.NO_SURFACE
        # the rim's rise above its lowest point at the first sample's rear end; a sample's front end is the next
        # one's rear end, so a cell takes samples + 1 rises (a square root and a division each), not two a sample
        rise_behind = rim_rise(along_cell(centre_ahead, 0.0, cell_size), radius)
        for s in range(samples):
            # the sample's ends along x, its middle, the rim's rise over its front end, and its angle
            behind = along_cell(centre_ahead, ops.real(s) * inverse_samples, cell_size)
            before = along_cell(centre_ahead, (ops.real(s) + 1.0) * inverse_samples, cell_size)
            ahead = along_cell(centre_ahead, (ops.real(s) + 0.5) * inverse_samples, cell_size)
            rise_before = rim_rise(before, radius)
            sine = ops.min(ops.max(ahead / radius, -1.0), 1.0)
            angle = ops.asin(sine)
            secant = 1.0 / ops.max(ops.sqrt(ops.max(1.0 - sine * sine, 0.0)), 1e-6)
            tangent = sine * secant
            under = ops.where(ops.abs(ahead) < radius, 1.0, 0.0)
            # The pressure is the mean over the sample's stretch of rim, not the value at its middle: the balance
            # then varies continuously as the entry or the exit passes a sample, where the pressure rises from zero
            # almost vertically. The stretch is split at bottom dead centre, where the depth peaks and the memory
            # changes (behind it every column was pressed to the bottom depth: steady rolling); on each part the
            # depth runs monotonically between its ends and mean_pressure treats it as linear.
            middle = ops.min(ops.max(behind, 0.0), before)
            # depths below each part's memory, from the rim's rise above bottom dead centre: the middle is one of
            # the ends, or bottom dead centre itself, where the rim has not risen (rim_rise(0) is exactly 0)
            rise_middle = ops.where(behind >= 0.0, rise_behind, ops.where(before <= 0.0, rise_before, 0.0))
            # The part from the sample's rear end meets the bottom depth's memory, unless the whole sample lies
            # ahead of bottom dead centre; only a sample astride it has a second part, ahead, on the column's own.
            whole_ahead = behind >= 0.0
            first_end = ops.where(whole_ahead, before, middle)
            first_memory = ops.where(whole_ahead, memory, memory_rear)
            first_part = laws.mean_pressure_at_memory(
                bottom_depth - first_memory - rise_behind,
                bottom_depth - first_memory - ops.where(whole_ahead, rise_before, rise_middle), first_memory,
                ops.where(whole_ahead, yield_front, yield_rear), ops.where(whole_ahead, rebound_front, rebound_rear),
                ops.where(whole_ahead, work_front, work_rear), modulus, exponent, unloading_modulus,
                unloading_exponent)
            astride = ops.where(behind < 0.0, 1.0, 0.0) * ops.where(before > 0.0, 1.0, 0.0)
            second_part = astride_pressure(astride, bottom_depth - memory - rise_middle,
                                           bottom_depth - memory - rise_before, memory, yield_front, rebound_front,
                                           work_front, modulus, exponent, unloading_modulus, unloading_exponent)
            sigma_static = under * ((first_end - behind) * first_part + astride * (before - middle) * second_part) \
                / (before - behind)
            # SCM's damping (eq S3): the rim sinks into this column at V tan(theta); 0 for a Muro soil
            sigma = laws.damped_pressure(sigma_static, damping, speed * tangent)
            touching = ops.where(sigma > 0.0, 1.0, 0.0)
            slip_now = laws.slippage_swept(entry - angle, sin_entry, sine, kappa, radius)  # (sin theta is ``sine``)
            strength = laws.shear_strength(sigma, cohesion, friction)
            tau = touching * sample_shear(slip_now, angle, peak, slippage_peak, behind, before, radius, strength,
                                          shear_rate, law, kappa)
            normal_vertical += sigma * sample_area
            normal_moment += sigma * sine * sample_area
            normal_horizontal += sigma * tangent * sample_area
            compaction += ops.where(angle >= 0.0, sigma * tangent * sample_area, 0.0)
            torque += tau * radius * sample_area * secant
            shear_vertical += tau * tangent * sample_area
            contact_area += touching * sample_area
            # the largest static pressure: the soil's memory (the damping adds to the stress, not to the yield)
            pressure_max = ops.max(pressure_max, sigma_static * ops.where(cover > 0.0, 1.0, 0.0))
            slippage_max = ops.max(slippage_max, touching * ops.where(cover > 0.0, ops.abs(slip_now), 0.0))
            entry_surface = ops.max(entry_surface, ops.where(sigma * cover > 0.0, surface, L.NO_SURFACE))
            rise_behind = rise_before  # the next sample's rear end

        return Contribution(normal_vertical, normal_moment, normal_horizontal, compaction, torque, shear_vertical,
                            contact_area, pressure_max, slippage_max, entry_surface)

    @ops.func
    def cell_contribution(column: Column, tyre: WheelRow, cell_size: float) -> Contribution:
        """What the device shells reduce: ``cell_contact`` where ``cell_may_touch`` lets the cell through, else
        ``no_contact()`` (its value there). It branches, the skip being the point, so it is for the Warp and Taichi
        shells only; NumPy evaluates ``cell_contact`` on every cell."""
        c = no_contact()
        if cell_may_touch(column, tyre, cell_size) > 0.0:
            c = cell_contact(column, tyre, cell_size)
        return c

    @ops.func
    def contact_at(
        w: int,
        jj: int,
        ii: int,
        cell_size: float,
        height_initial: ops.array3d_f,
        soil_index: ops.array3d_i,
        soil_table: ops.array3d_f,
        height_in: ops.array3d_f,
        sinkage_max_in: ops.array3d_f,
        displaced_in: ops.array3d_f,
        wheel: ops.array2d_f,
        window: ops.array2d_i,
    ) -> Contribution:
        """``cell_contact`` of world w's window cell (jj, ii) from the arrays alone: for NumPy and Warp's tape, which
        take a cell at a time; the device shells' loops call ``world_of`` and ``wheel_of`` once per thread."""
        tyre = wheel_of(w, wheel)
        return cell_contact(cell_column(world_of(w, height_initial, soil_index, soil_table, height_in, height_in,
                                                 window), tyre, jj, ii, cell_size, height_initial, soil_index,
                                        soil_table, height_in, sinkage_max_in, displaced_in), tyre, cell_size)

    # --- the soil update ------------------------------------------------------------------------------------------
    @ops.func
    def bottom_pressure(column: Column) -> float:
        """The pressure at the bottom depth (analytic.laws.pressure, as ``laws.excess_pressure``): past the column's
        memory the loading curve's, which the column holds already as the rear memory's yield pressure; short of it
        the reloading curve's, from the memory's rebound. The device shells compute the reloading power only where
        it applies (the lanes of a warp agree but at a rut's edge)."""
        excess = column[L.COLUMN_BOTTOM_DEPTH] - column[L.COLUMN_MEMORY]
        gap = excess + column[L.COLUMN_REBOUND_FRONT]
        value = column[L.COLUMN_YIELD_REAR]
        if BRANCHES:
            if excess < 0.0:
                value = laws.pressure_unloading(gap, column[L.COLUMN_UNLOADING_MODULUS],
                                                column[L.COLUMN_UNLOADING_EXPONENT])
        else:
            value = ops.where(excess >= 0.0, value, laws.pressure_unloading(gap, column[L.COLUMN_UNLOADING_MODULUS],
                                                                            column[L.COLUMN_UNLOADING_EXPONENT]))
        return value

    @ops.func
    def exit_slip_sinkage(column: Column, tyre: WheelRow, sigma: float) -> float:
        """The slip sinkage c0 sigma^c1 |j|max^c2 a wheel in steady rolling leaves in a column that bears ``sigma``
        at bottom dead centre (analytic wheel, SS1); the wheel table's slip-sinkage switch applies after."""
        radius = tyre[L.WHEEL_RADIUS]
        axle = tyre[L.WHEEL_AXLE_HEIGHT]
        kappa = tyre[L.WHEEL_KAPPA]
        surface = column[L.COLUMN_SURFACE]
        rebound = column[L.COLUMN_REBOUND_REAR]
        # Slip sinkage from this column's largest |j|: at the exit, or at the braking peak (analytic wheel, SS1). At
        # the exit, theta = -theta_r where the rim has risen by the rebound, eq 10 needs the angle swept from there
        # to the entry, theta_f + theta_r, and the two sines: one atan2 for the sum (``swept_angle``), not an acos
        # each. Both angles come from their versines, 1 - cos: at the entry the column's surface above the rim's
        # lowest point, at the exit the rebound, in radii; sin = sqrt(v (2 - v)) has no cancellation at shallow
        # contact, where 1 - cos^2 would lose most of its digits in float32.
        fall = ops.min(ops.max((surface - (axle - radius)) / radius, 0.0), 2.0)  # 1 - cos theta_f
        rise = ops.min(ops.max(rebound / radius, 0.0), 2.0)  # 1 - cos theta_r
        sin_entry = ops.sqrt(fall * (2.0 - fall))
        sin_exit = ops.sqrt(rise * (2.0 - rise))
        slippage_exit = laws.slippage_swept(swept_angle(1.0 - fall, sin_entry, 1.0 - rise, sin_exit), sin_entry,
                                            -sin_exit, kappa, radius)
        slippage_most = ops.max(ops.abs(slippage_exit), braked_peak_slippage(kappa, 1.0 - fall, radius))
        return laws.slip_sinkage(sigma, slippage_most, column[L.COLUMN_SLIP_COEFFICIENT],
                                 column[L.COLUMN_SLIP_PRESSURE_EXPONENT], column[L.COLUMN_SLIP_SLIPPAGE_EXPONENT])

    @ops.func
    def cell_leave_rut(
        column: Column,
        world: World,
        tyre: WheelRow,
        jj: int,
        ii: int,
        cell_size: float,
        height_initial: ops.array3d_f,
        # State in (what the column does not hold):
        pressure_max_in: ops.array3d_f,
        recovery_in: ops.array3d_f,
        # State out:
        height_out: ops.array3d_f,
        sinkage_max_out: ops.array3d_f,
        pressure_max_out: ops.array3d_f,
        recovery_out: ops.array3d_f,
        displaced_out: ops.array3d_f,
    ) -> int:
        """Write what a wheel in steady rolling leaves in a cell of its track that bottom dead centre passed over
        (along x in [rut_from, rut_to)): the memory of the bottom-dead-centre depth, the largest pressure, the
        recovery (rebound) and the slip sinkage (a rut of depth s - u). Other cells are copied unchanged."""
        i, j, plane, _ = cell_index(world, jj, ii, height_initial)  # (the column's cover holds the on-grid test)
        ws = world[L.WORLD_STATE]
        memory = column[L.COLUMN_MEMORY]
        surface = column[L.COLUMN_SURFACE]

        # Every cell the wheel overlaps at all is pressed, as ``cell_contact`` counts it in contact: a partly covered
        # edge cell left unrutted would stand as a ledge at the rut's edge.
        along = (ops.real(ii) + 0.5) * cell_size
        in_track = ops.where(column[L.COLUMN_COVER] > 0.0, 1.0, 0.0) \
            * ops.where(along >= tyre[L.WHEEL_RUT_FROM], 1.0, 0.0) * ops.where(along < tyre[L.WHEEL_RUT_TO], 1.0, 0.0)
        sigma = bottom_pressure(column)
        pressed = in_track * ops.where(sigma > 0.0, 1.0, 0.0)
        memory_new = column[L.COLUMN_MEMORY_REAR]  # max(memory, bottom depth)
        rebound = column[L.COLUMN_REBOUND_REAR]
        # the slip sinkage only where the cell is pressed and the wheel sinks by slip (the device shells skip its
        # trigonometry and powers elsewhere: the rows beside the track, a step's cells outside [rut_from, rut_to))
        slip_sinkage = 0.0
        if BRANCHES:
            if pressed * tyre[L.WHEEL_SLIP_SINKAGE] > 0.0:
                slip_sinkage = exit_slip_sinkage(column, tyre, sigma)
        else:
            slip_sinkage = exit_slip_sinkage(column, tyre, sigma)
        slip_total = column[L.COLUMN_DISPLACED] + pressed * tyre[L.WHEEL_SLIP_SINKAGE] * slip_sinkage
        new_height = column[L.COLUMN_GROUND] - slip_total - memory_new + rebound
        # Worlds write their own state, or one shared terrain when their windows tile it (many wheels, one ground).
        wo = world[L.WORLD_OUT]
        pressure_max_before = ops.load(pressure_max_in, ws, j, i, plane)
        ops.store(height_out, wo, j, i, plane, ops.where(pressed > 0.0, new_height, surface))
        ops.store(sinkage_max_out, wo, j, i, plane, ops.where(pressed > 0.0, memory_new, memory))
        ops.store(pressure_max_out, wo, j, i, plane, ops.where(pressed > 0.0, ops.max(pressure_max_before, sigma),
                                                               pressure_max_before))
        ops.store(recovery_out, wo, j, i, plane,
                  ops.where(pressed > 0.0, rebound, ops.load(recovery_in, ws, j, i, plane)))
        ops.store(displaced_out, wo, j, i, plane, slip_total)
        return 0

    return types.SimpleNamespace(world=world_of, wheel=wheel_of, contact_columns=contact_columns, column=cell_column,
                                 loads=cell_loads, column_of=column_of, swept_angle=swept_angle,
                                 contact=cell_contact, contact_at=contact_at,
                                 contribution=cell_contribution, leave_rut=cell_leave_rut, may_touch=cell_may_touch,
                                 no_contact=no_contact)
