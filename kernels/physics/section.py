"""One round of the on-device wheel solve (``terrasim.kernels.backends.multisection``), written once for every backend.

World w's K candidate axle heights sit at rows k W + w of the wheel table and of the reduced contributions, from the
deep end of its bracket up. The round reads each candidate's vertical balance (``resultants``), moves the bracket to
the first pair of neighbours between which the balance changes sign (the soil carries more than the load below the
root, less above it) in the bracket table (``layout.BRACKET_FIELDS``) and spreads the next candidates evenly inside
it (or puts all at its middle after the last round); the next stress evaluation overwrites the reductions. With
K = 1 it is a bisection step.
"""

from terrasim.kernels import layout as L


def make_section_round(ops, resultants, candidates: int):
    """The round compiled for ``ops`` with ``candidates`` (K) heights per world."""
    spacing = 1.0 / (candidates + 1.0)  # candidate k at (k + 1) spacings above the bracket's deep end
    field = {name: L.CONTRIBUTION_FIELDS.index(name) for name in L.CONTRIBUTION_FIELDS}
    vertical, moment, horizontal = field["normal_vertical"], field["normal_moment"], field["normal_horizontal"]
    torque, shear_vertical, entry_surface = field["torque"], field["shear_vertical"], field["entry_surface"]

    @ops.func
    def balance(v: int, out: ops.array2d_f, wheel: ops.array2d_f, load: float, angle_code: int,
                balance_code: int) -> float:
        """The vertical residual of candidate row v: > 0 where the soil carries more than the load."""
        axle = wheel[v, L.WHEEL_AXLE_HEIGHT]
        radius = wheel[v, L.WHEEL_RADIUS]
        entry = resultants.entry_angle(out[v, entry_surface], axle, radius)
        angle = resultants.force_angle(angle_code, out[v, vertical], out[v, moment], out[v, horizontal], entry)
        return resultants.vertical_residual(balance_code, out[v, vertical], out[v, shear_vertical],
                                            out[v, torque] / radius, angle, load)

    @ops.func
    def section_round(w: int, out: ops.array2d_f, wheel: ops.array2d_f, bracket: ops.array2d_f, angle_code: int,
                      balance_code: int, last: int) -> int:
        worlds = bracket.shape[0]
        load = bracket[w, L.BRACKET_LOAD]
        new_low = bracket[w, L.BRACKET_LOW]
        new_high = bracket[w, L.BRACKET_HIGH]
        # 1 once a candidate that does not carry the load was met; a variable, not a literal: Warp rejects a
        # literal reassigned in a loop it does not unroll (more than 16 candidates)
        found = ops.real(0)
        for k in range(candidates):
            v = k * worlds + w
            axle = wheel[v, L.WHEEL_AXLE_HEIGHT]
            carries = ops.where(balance(v, out, wheel, load, angle_code, balance_code) > 0.0, 1.0, 0.0)
            new_low = ops.where((1.0 - found) * carries > 0.5, axle, new_low)
            new_high = ops.where((1.0 - found) * (1.0 - carries) > 0.5, axle, new_high)
            found = ops.max(found, 1.0 - carries)
        bracket[w, L.BRACKET_LOW] = new_low
        bracket[w, L.BRACKET_HIGH] = new_high
        for k in range(candidates):
            v = k * worlds + w
            spread = new_low + (new_high - new_low) * ((ops.real(k) + 1.0) * spacing)
            wheel[v, L.WHEEL_AXLE_HEIGHT] = ops.where(last != 0, 0.5 * (new_low + new_high), spread)
        return 0

    return section_round
