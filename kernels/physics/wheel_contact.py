"""Per-cell bodies of the grid wheel: a rigid cylinder over a soil grid, evaluated cell by cell.

Frame (``TerrainModel``): x forward along the slope, y to the left, z normal to the undeformed mean surface. A wheel
of radius R and width B has its axle at height z_a above the cell at (offset_x, offset_y) of its window. Over a point
at distance d = x - x_a ahead of the axle the rim's lowest point is at z_a - sqrt(R^2 - d^2) (exact, no ray casting),
at the central angle theta = asin(d / R) (positive towards travel, as in the analytic wheel).

``cell_contact`` returns one cell's contribution to its wheel's resultants (the sums and maxima of
``terrasim.kernels.layout``); the device shells reduce them per world through ``cell_contribution``, which skips
the cells ``cell_may_touch`` rules out (their contribution is ``no_contact()``). ``cell_leave_rut`` writes the state
a wheel in steady rolling leaves in the cell. Each cell samples the rim at ``samples`` points along x (composite
midpoint): the exit contact is only a few millimetres long, and one sample per cell resolves it poorly (see
``README``).

The steady-rolling assumption: every cell behind bottom dead centre was pressed to the depth the rim reaches at
bottom dead centre as the wheel rolled over it, so its memory is max(state memory, that depth); cells ahead keep the
memory the state holds (virgin soil, or the rut of a wheel that ran before).
"""


import types

from terrasim.kernels import layout as L


def make_wheel_contact(ops, laws, samples: int = 2):
    """The bodies compiled for ``ops``; ``samples`` sub-cells per cell along x."""
    Contribution = ops.vector_type(L.CONTRIBUTION_COUNT)
    inverse_samples = 1.0 / float(samples)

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
    def loading_modulus(soil_table: ops.array3d_f, wt: int, sid: int, bekker_width: float) -> float:
        """k = k_c / b + k_phi (analytic.soil.Soil.loading_modulus), b the width or SCM's patch 2A/P."""
        return soil_table[wt, sid, L.SOIL_K_C] / bekker_width + soil_table[wt, sid, L.SOIL_K_PHI]

    @ops.func
    def unloading_modulus_of(soil_table: ops.array3d_f, wt: int, sid: int, bekker_width: float) -> float:
        """k_u = k_c_unload / b + k_phi_unload (analytic.soil.Soil.unloading_modulus)."""
        return soil_table[wt, sid, L.SOIL_K_C_UNLOAD] / bekker_width + soil_table[wt, sid, L.SOIL_K_PHI_UNLOAD]

    @ops.func
    def rim_rise(ahead: float, radius: float) -> float:
        """R - sqrt(R^2 - x^2): how far the rim at x ahead of bottom dead centre stands above its lowest point,
        written without the cancellation (the rebound behind the wheel is micrometres deep)."""
        return ahead * ahead / (radius + ops.sqrt(ops.max(radius * radius - ahead * ahead, 1e-30)))

    @ops.func
    def no_contact() -> Contribution:
        """The contribution of a cell the rim does not press: ``cell_contact``'s value there."""
        return Contribution(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, L.NO_SURFACE)

    @ops.func
    def cell_may_touch(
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
    ) -> float:
        """1 where the rim may press the cell somewhere along it, else 0 (same arguments as ``cell_contact``).

        Where it is 0 no sample reaches either memory's rebounded surface (the rim's deepest point over the cell is
        above both), so ``cell_contact`` returns ``no_contact()`` exactly; the device shells test it first and skip
        the stress evaluation there: about three quarters of a wheel's window lie ahead of the entry or behind the
        exit. Cheap: two of the cell's six powers, none of its per-sample work."""
        count_y = height_initial.shape[1]
        count_x = height_initial.shape[2]
        i_raw = window[w, 0] + ii
        j_raw = window[w, 1] + jj
        i = ops.min(ops.max(i_raw, 0), count_x - 1)
        j = ops.min(ops.max(j_raw, 0), count_y - 1)
        in_grid = ops.where(i == i_raw, 1.0, 0.0) * ops.where(j == j_raw, 1.0, 0.0)
        ws = ops.world_row(w, height_in.shape[0])
        sid = soil_index[ops.world_row(w, soil_index.shape[0]), j, i]
        wt = ops.world_row(w, soil_table.shape[0])
        radius = wheel[w, L.WHEEL_RADIUS]
        modulus = loading_modulus(soil_table, wt, sid, wheel[w, L.WHEEL_BEKKER_WIDTH])
        unloading_modulus = unloading_modulus_of(soil_table, wt, sid, wheel[w, L.WHEEL_BEKKER_WIDTH])
        cover = in_grid * lateral_cover(jj, cell_size, wheel[w, L.WHEEL_OFFSET_Y], 0.5 * wheel[w, L.WHEEL_WIDTH])
        centre_ahead = (ops.real(ii) + 0.5) * cell_size - wheel[w, L.WHEEL_OFFSET_X]
        nearest = ops.min(ops.max(centre_ahead - 0.5 * cell_size, 0.0), centre_ahead + 0.5 * cell_size)
        rise = rim_rise(nearest, radius)
        reference = height_initial[ops.world_row(w, height_initial.shape[0]), j, i] - displaced_in[ws, j, i]
        memory = sinkage_max_in[ws, j, i]
        bottom_depth = reference - (wheel[w, L.WHEEL_AXLE_HEIGHT] - radius)
        reach = bottom_depth - rise  # the deepest the rim gets over the cell, below the reference
        memory_rear = ops.max(memory, bottom_depth)
        exponent = soil_table[wt, sid, L.SOIL_N]
        unloading_exponent = soil_table[wt, sid, L.SOIL_N_UNLOAD]
        rebound_front = laws.recovery(laws.pressure_loading(memory, modulus, exponent), unloading_modulus,
                                      unloading_exponent)
        rebound_rear = laws.recovery(laws.pressure_loading(memory_rear, modulus, exponent), unloading_modulus,
                                     unloading_exponent)
        margin = 1e-6 * radius  # far above the rounding of the depths (~1e-9 m), far below a rebound
        # a sample's stretch ahead of bottom dead centre meets the column's memory, the stretch behind it the bottom
        # depth's: each part exists only where the cell reaches that side
        ahead_part = ops.where(centre_ahead + 0.5 * cell_size > -margin, 1.0, 0.0)
        behind_part = ops.where(centre_ahead - 0.5 * cell_size < margin, 1.0, 0.0)
        front = ahead_part * ops.where(reach - memory + rebound_front > -margin, 1.0, 0.0)
        rear = behind_part * ops.where(reach - memory_rear + rebound_rear > -margin, 1.0, 0.0)
        return ops.where(cover > 0.0, 1.0, 0.0) * ops.where(ops.abs(nearest) < radius, 1.0, 0.0) * ops.max(front, rear)

    @ops.func
    def cell_contact(
        w: int,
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
        # Wheel:
        wheel: ops.array2d_f,
        window: ops.array2d_i,
    ) -> Contribution:
        count_y = height_initial.shape[1]
        count_x = height_initial.shape[2]
        i_raw = window[w, 0] + ii
        j_raw = window[w, 1] + jj
        i = ops.min(ops.max(i_raw, 0), count_x - 1)
        j = ops.min(ops.max(j_raw, 0), count_y - 1)
        in_grid = ops.where(i == i_raw, 1.0, 0.0) * ops.where(j == j_raw, 1.0, 0.0)
        wm = ops.world_row(w, height_initial.shape[0])
        ws = ops.world_row(w, height_in.shape[0])
        sid = soil_index[ops.world_row(w, soil_index.shape[0]), j, i]
        wt = ops.world_row(w, soil_table.shape[0])

        radius = wheel[w, L.WHEEL_RADIUS]
        width = wheel[w, L.WHEEL_WIDTH]
        axle = wheel[w, L.WHEEL_AXLE_HEIGHT]
        kappa = wheel[w, L.WHEEL_KAPPA]
        modulus = loading_modulus(soil_table, wt, sid, wheel[w, L.WHEEL_BEKKER_WIDTH])
        exponent = soil_table[wt, sid, L.SOIL_N]
        unloading_modulus = unloading_modulus_of(soil_table, wt, sid, wheel[w, L.WHEEL_BEKKER_WIDTH])
        unloading_exponent = soil_table[wt, sid, L.SOIL_N_UNLOAD]
        law = soil_table[wt, sid, L.SOIL_LAW]
        damping = soil_table[wt, sid, L.SOIL_DAMPING]
        speed = wheel[w, L.WHEEL_SPEED]
        cohesion = soil_table[wt, sid, L.SOIL_COHESION]
        friction = soil_table[wt, sid, L.SOIL_FRICTION]
        shear_rate = soil_table[wt, sid, L.SOIL_SHEAR_RATE]

        cover = in_grid * lateral_cover(jj, cell_size, wheel[w, L.WHEEL_OFFSET_Y], 0.5 * width)
        centre_ahead = (ops.real(ii) + 0.5) * cell_size - wheel[w, L.WHEEL_OFFSET_X]
        reference = height_initial[wm, j, i] - displaced_in[ws, j, i]  # the column's surface before compaction
        memory = sinkage_max_in[ws, j, i]
        surface = height_in[ws, j, i]
        bottom_depth = reference - (axle - radius)  # depth the rim reaches at bottom dead centre
        # The rim meets this column's present surface at the entry angle; the slippage counts from there (eq 10).
        entry = ops.acos(ops.min(ops.max((axle - surface) / radius, -1.0), 1.0))
        peak = ops.min(laws.peak_angle(kappa), entry)
        slippage_peak = ops.where(kappa > 1.0, laws.slippage(ops.max(peak, 0.0), entry, kappa, radius), 0.0)
        sample_area = cell_size * cell_size * inverse_samples * cover
        # The two memories a sample's stretch of rim meets, with their yield pressure, rebound and reloading work,
        # once per cell: ahead of bottom dead centre the column's own, behind it the bottom depth (steady rolling).
        memory_rear = ops.max(memory, bottom_depth)
        yield_front = laws.pressure_loading(memory, modulus, exponent)
        yield_rear = laws.pressure_loading(memory_rear, modulus, exponent)
        rebound_front = laws.recovery(yield_front, unloading_modulus, unloading_exponent)
        rebound_rear = laws.recovery(yield_rear, unloading_modulus, unloading_exponent)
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
        half_sample = 0.5 * inverse_samples * cell_size
        for s in range(samples):
            ahead = centre_ahead + ((ops.real(s) + 0.5) * inverse_samples - 0.5) * cell_size
            under = ops.where(ops.abs(ahead) < radius, 1.0, 0.0)
            sine = ops.min(ops.max(ahead / radius, -1.0), 1.0)
            angle = ops.asin(sine)
            cosine = ops.max(ops.sqrt(ops.max(1.0 - sine * sine, 0.0)), 1e-6)
            # The pressure is the mean over the sample's stretch of rim, not the value at its middle: the balance
            # then varies continuously as the entry or the exit passes a sample, where the pressure rises from zero
            # almost vertically. The stretch is split at bottom dead centre, where the depth peaks and the memory
            # changes (behind it every column was pressed to the bottom depth: steady rolling); on each part the
            # depth runs monotonically between its ends and mean_pressure treats it as linear.
            behind, before = ahead - half_sample, ahead + half_sample
            middle = ops.min(ops.max(behind, 0.0), before)
            # depths below each part's memory, from the rim's rise above bottom dead centre
            rise_behind = rim_rise(behind, radius)
            rise_middle = rim_rise(middle, radius)
            rise_before = rim_rise(before, radius)
            rear_part = laws.mean_pressure_at_memory(
                bottom_depth - memory_rear - rise_behind, bottom_depth - memory_rear - rise_middle, memory_rear,
                yield_rear, rebound_rear, work_rear, modulus, exponent, unloading_modulus, unloading_exponent)
            front_part = laws.mean_pressure_at_memory(
                bottom_depth - memory - rise_middle, bottom_depth - memory - rise_before, memory, yield_front,
                rebound_front, work_front, modulus, exponent, unloading_modulus, unloading_exponent)
            sigma_static = under * ((middle - behind) * rear_part + (before - middle) * front_part) / (before - behind)
            tangent = sine / cosine
            # SCM's damping (eq S3): the rim sinks into this column at V tan(theta); 0 for a Muro soil
            sigma = laws.damped_pressure(sigma_static, damping, speed * tangent)
            touching = ops.where(sigma > 0.0, 1.0, 0.0)
            slip_now = laws.slippage(angle, entry, kappa, radius)
            slip_peak = ops.where(angle >= peak, slip_now, slippage_peak)
            strength = laws.shear_strength(sigma, cohesion, friction)
            tau_muro = laws.shear_stress(slip_now, slip_peak, strength, shear_rate)
            # SCM's stress turns at once where the sliding reverses (a braked wheel's peak angle): each part of the
            # sample's stretch takes its own side's law, so the torque varies continuously as the peak moves
            # across a sample (Muro's untraction branch is continuous there already)
            ahead_of_peak = ops.where(kappa > 1.0, ops.min(ops.max(
                (before - radius * ops.sin(peak)) / (before - behind), 0.0), 1.0), 1.0)
            tau_scm = ahead_of_peak * laws.janosi_traction(slip_now, strength, shear_rate) + (
                1.0 - ahead_of_peak) * laws.scm_reverse_shear(slip_now, slippage_peak, strength, shear_rate)
            tau = touching * ops.where(law > 0.5, tau_scm, tau_muro)
            normal_vertical += sigma * sample_area
            normal_moment += sigma * sine * sample_area
            normal_horizontal += sigma * tangent * sample_area
            compaction += ops.where(angle >= 0.0, sigma * tangent * sample_area, 0.0)
            torque += tau * radius * sample_area / cosine
            shear_vertical += tau * tangent * sample_area
            contact_area += touching * sample_area
            # the largest static pressure: the soil's memory (the damping adds to the stress, not to the yield)
            pressure_max = ops.max(pressure_max, sigma_static * ops.where(cover > 0.0, 1.0, 0.0))
            slippage_max = ops.max(slippage_max, touching * ops.where(cover > 0.0, ops.abs(slip_now), 0.0))
            entry_surface = ops.max(entry_surface, ops.where(sigma * cover > 0.0, surface, L.NO_SURFACE))

        return Contribution(normal_vertical, normal_moment, normal_horizontal, compaction, torque, shear_vertical,
                            contact_area, pressure_max, slippage_max, entry_surface)

    @ops.func
    def cell_contribution(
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
        """What the device shells reduce: ``cell_contact`` where ``cell_may_touch`` lets the cell through, else
        ``no_contact()`` (its value there). It branches, the skip being the point, so it is for the Warp and Taichi
        shells only; NumPy evaluates ``cell_contact`` on every cell."""
        c = no_contact()
        if cell_may_touch(w, jj, ii, cell_size, height_initial, soil_index, soil_table, height_in, sinkage_max_in,
                          displaced_in, wheel, window) > 0.0:
            c = cell_contact(w, jj, ii, cell_size, height_initial, soil_index, soil_table, height_in, sinkage_max_in,
                             displaced_in, wheel, window)
        return c

    @ops.func
    def cell_leave_rut(
        w: int,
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
        pressure_max_in: ops.array3d_f,
        recovery_in: ops.array3d_f,
        displaced_in: ops.array3d_f,
        # Wheel:
        wheel: ops.array2d_f,
        window: ops.array2d_i,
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
        count_y = height_initial.shape[1]
        count_x = height_initial.shape[2]
        i_raw = window[w, 0] + ii
        j_raw = window[w, 1] + jj
        i = ops.min(ops.max(i_raw, 0), count_x - 1)
        j = ops.min(ops.max(j_raw, 0), count_y - 1)
        wm = ops.world_row(w, height_initial.shape[0])
        ws = ops.world_row(w, height_in.shape[0])
        sid = soil_index[ops.world_row(w, soil_index.shape[0]), j, i]
        wt = ops.world_row(w, soil_table.shape[0])
        radius = wheel[w, L.WHEEL_RADIUS]
        width = wheel[w, L.WHEEL_WIDTH]
        axle = wheel[w, L.WHEEL_AXLE_HEIGHT]
        kappa = wheel[w, L.WHEEL_KAPPA]
        modulus = loading_modulus(soil_table, wt, sid, wheel[w, L.WHEEL_BEKKER_WIDTH])
        exponent = soil_table[wt, sid, L.SOIL_N]
        unloading_modulus = unloading_modulus_of(soil_table, wt, sid, wheel[w, L.WHEEL_BEKKER_WIDTH])
        unloading_exponent = soil_table[wt, sid, L.SOIL_N_UNLOAD]

        # Every cell the wheel overlaps at all is pressed, as ``cell_contact`` counts it in contact: a partly covered
        # edge cell left unrutted would stand as a ledge at the rut's edge.
        cover = lateral_cover(jj, cell_size, wheel[w, L.WHEEL_OFFSET_Y], 0.5 * width)
        along = (ops.real(ii) + 0.5) * cell_size
        in_track = ops.where(i == i_raw, 1.0, 0.0) * ops.where(j == j_raw, 1.0, 0.0) * ops.where(cover > 0.0, 1.0, 0.0) \
            * ops.where(along >= wheel[w, L.WHEEL_RUT_FROM], 1.0, 0.0) * ops.where(along < wheel[w, L.WHEEL_RUT_TO], 1.0, 0.0)
        reference = height_initial[wm, j, i] - displaced_in[ws, j, i]
        memory = sinkage_max_in[ws, j, i]
        surface = height_in[ws, j, i]
        bottom_depth = reference - (axle - radius)
        sigma = laws.pressure(bottom_depth, memory, modulus, exponent, unloading_modulus, unloading_exponent)
        pressed = in_track * ops.where(sigma > 0.0, 1.0, 0.0)
        memory_new = ops.max(memory, bottom_depth)
        rebound = laws.recovery(laws.pressure_loading(memory_new, modulus, exponent), unloading_modulus,
                                unloading_exponent)
        # Slip sinkage from this column's largest |j|: at the exit, or at the braking peak (analytic wheel, SS1).
        entry = ops.acos(ops.min(ops.max((axle - surface) / radius, -1.0), 1.0))
        exit_angle = ops.acos(ops.min(ops.max(1.0 - rebound / radius, -1.0), 1.0))
        peak = ops.min(laws.peak_angle(kappa), entry)
        slippage_peak = ops.where(kappa > 1.0, laws.slippage(ops.max(peak, 0.0), entry, kappa, radius), 0.0)
        slippage_most = ops.max(ops.abs(laws.slippage(-exit_angle, entry, kappa, radius)), slippage_peak)
        slip_sinkage = laws.slip_sinkage(sigma, slippage_most, soil_table[wt, sid, L.SOIL_C0],
                                         soil_table[wt, sid, L.SOIL_C1], soil_table[wt, sid, L.SOIL_C2])
        slip_total = displaced_in[ws, j, i] + pressed * wheel[w, L.WHEEL_SLIP_SINKAGE] * slip_sinkage
        new_height = height_initial[wm, j, i] - slip_total - memory_new + rebound
        # Worlds write their own state, or one shared terrain when their windows tile it (many wheels, one ground).
        wo = ops.world_row(w, height_out.shape[0])
        height_out[wo, j, i] = ops.where(pressed > 0.0, new_height, surface)
        sinkage_max_out[wo, j, i] = ops.where(pressed > 0.0, memory_new, memory)
        pressure_max_out[wo, j, i] = ops.where(pressed > 0.0, ops.max(pressure_max_in[ws, j, i], sigma),
                                               pressure_max_in[ws, j, i])
        recovery_out[wo, j, i] = ops.where(pressed > 0.0, rebound, recovery_in[ws, j, i])
        displaced_out[wo, j, i] = slip_total
        return 0

    return types.SimpleNamespace(contact=cell_contact, contribution=cell_contribution, leave_rut=cell_leave_rut,
                                 may_touch=cell_may_touch, no_contact=no_contact)
