"""A vehicle's step on the grid, on the device: what each wheel reports from its reduced contact, eqs 1-9 / 20-32 of
the vehicle, and the Newton step that moves a world's unknowns towards its equilibrium.

The mirror of ``terrasim.analytic.wheel_outputs.quantities`` (``wheel_report``) and of
``terrasim.vehicle.equilibrium`` (``vehicle_balance``: eqs 1-9, 20-32), written against ``ops`` for a batch of
worlds whose solve never leaves the device (``terrasim.simulation.batch``); ``tests/test_vehicle_step.py`` ties them
to the host's.

A world's unknowns are the front axle load W_f, the two axle heights z_f, z_r and the travel ratios kappa_f, kappa_r
(a powered axle keeps the commanded one; a towed axle's is found with Q = 0). Its equations: each wheel's vertical
balance (docs/model.md §5.9), a towed wheel's Q = 0 (§5.11) and the moment balance eq 9 (26). ``newton_step``
takes the residuals at the world's present unknowns and at each unknown moved by a small step (one contact
evaluation each, all worlds in one launch), eliminates each wheel's own unknowns (a 2 x 2 system at most) and
solves the moment balance for W_f: a Newton step of the whole system, warm-started from the world's last step.
"""

import types

from terrasim.kernels import layout as L

# What ``wheel_report`` returns, one vector per wheel (SI; per wheel, not per axle).
REPORT_FIELDS = ("sinkage", "sinkage_static", "sinkage_slip", "recovery", "entry_angle", "exit_angle", "force_angle",
                 "driving_force", "compaction_resistance", "effective_force", "vertical_residual", "torque",
                 "whole_axle", "pressure_max", "normal_reaction")
REPORT_SINKAGE, REPORT_SINKAGE_STATIC, REPORT_SINKAGE_SLIP, REPORT_RECOVERY, REPORT_ENTRY, REPORT_EXIT, \
    REPORT_FORCE_ANGLE, REPORT_DRIVING_FORCE, REPORT_COMPACTION, REPORT_EFFECTIVE_FORCE, REPORT_RESIDUAL, \
    REPORT_TORQUE, REPORT_WHOLE_AXLE, REPORT_PRESSURE_MAX, REPORT_NORMAL_REACTION = range(len(REPORT_FIELDS))
REPORT_COUNT = len(REPORT_FIELDS)

# What ``vehicle_balance`` returns: the moment residual of eq 9 (26) [N m] and the vehicle's numbers at W_f.
BALANCE_FIELDS = ("moment_residual", "effort_front", "effort_rear", "effort", "inclination", "total_sinkage",
                  "rear_load")
BALANCE_MOMENT, BALANCE_EFFORT_FRONT, BALANCE_EFFORT_REAR, BALANCE_EFFORT, BALANCE_INCLINATION, \
    BALANCE_TOTAL_SINKAGE, BALANCE_REAR_LOAD = range(len(BALANCE_FIELDS))
BALANCE_COUNT = len(BALANCE_FIELDS)

# The unknowns of a world (``newton_step`` moves them).
UNKNOWN_FIELDS = ("front_load", "axle_front", "axle_rear", "kappa_front", "kappa_rear")
UNKNOWN_FRONT_LOAD, UNKNOWN_AXLE_FRONT, UNKNOWN_AXLE_REAR, UNKNOWN_KAPPA_FRONT, UNKNOWN_KAPPA_REAR = \
    range(len(UNKNOWN_FIELDS))
UNKNOWN_COUNT = len(UNKNOWN_FIELDS)


def make_vehicle_step(ops, laws, resultants) -> types.SimpleNamespace:
    """The step's functions compiled for ``ops`` (``laws``: ``make_laws(ops)``, ``resultants``:
    ``make_resultants(ops)``)."""
    Report = ops.vector_type(REPORT_COUNT)
    Balance = ops.vector_type(BALANCE_COUNT)
    Unknowns = ops.vector_type(UNKNOWN_COUNT)
    Move = ops.vector_type(5)  # a wheel's (axle, axle per dW, kappa, kappa per dW, solvable): ``wheel_step``

    @ops.func
    def wheel_report(normal_vertical: float, normal_moment: float, normal_horizontal: float, compaction: float,
                     torque: float, shear_vertical: float, pressure_max: float, entry_surface: float, axle: float,
                     kappa: float, radius: float, load: float, unloading_modulus: float, unloading_exponent: float,
                     slip_coefficient: float, slip_pressure_exponent: float, slip_slippage_exponent: float,
                     slip_sinkage_on: float, angle_code: int, balance_code: int) -> Report:
        """A wheel's reported numbers at axle height ``axle`` [m] from its reduced contact (the sums and maxima of
        ``layout.CONTRIBUTION_FIELDS``): analytic.wheel_outputs.quantities on the grid (docs/model.md §5)."""
        # s0 below the surface the wheel meets (the highest it touches; none touched: 0), theta_f (§5.1)
        touched = ops.where(entry_surface > 0.5 * L.NO_SURFACE, 1.0, 0.0)
        sinkage_static = touched * (entry_surface - (axle - radius))
        entry = resultants.entry_angle(entry_surface, axle, radius)
        recovery = laws.recovery(pressure_max, unloading_modulus, unloading_exponent)  # u (§5.3)
        exit_angle = ops.acos(ops.min(ops.max(1.0 - recovery / radius, -1.0), 1.0))  # theta_r (§5.1)
        angle = resultants.force_angle(angle_code, normal_vertical, normal_moment, normal_horizontal, entry)
        driving_force = torque / radius  # Q / R (eqs 12, 18)
        residual = resultants.vertical_residual(balance_code, normal_vertical, shear_vertical, driving_force, angle,
                                                load)
        # eq SS1 (§5.10): |j|max, the larger of |j| at the exit and, braking, j at the peak theta_p (eq 13)
        exit_slippage = laws.slippage(-exit_angle, entry, kappa, radius)
        braking = ops.where(kappa > 1.0, 1.0, 0.0)
        peak = braking * ops.min(ops.max(laws.peak_angle(kappa), 0.0), entry)
        peak_slippage = braking * laws.slippage(peak, entry, kappa, radius)
        slippage_max = ops.max(ops.abs(exit_slippage), peak_slippage)
        sinkage_slip = slip_sinkage_on * laws.slip_sinkage(pressure_max, slippage_max, slip_coefficient,
                                                           slip_pressure_exponent, slip_slippage_exponent)
        effective = driving_force * ops.cos(angle) - compaction  # eq 5 without the slope term
        return Report(sinkage_static + sinkage_slip, sinkage_static, sinkage_slip, recovery, entry, exit_angle, angle,
                      driving_force, compaction, effective, residual, torque, axle - sinkage_slip, pressure_max,
                      normal_vertical)

    @ops.func
    def vehicle_balance(front: Report, rear: Report, front_load: float, slope: float, eccentricity: float,
                        pull_height: float, terrain_rise: float, weight: float, wheelbase: float, cg_height: float,
                        pull_offset: float, wheels: float, radius_front: float, radius_rear: float,
                        front_parallel_is_resistance: float, inclination_from_axles: float) -> Balance:
        """Eqs 1-9 (20-32) at front axle load W_f [N] from the two wheels' reports (vehicle.equilibrium's
        ``_Evaluation``): the moment residual of eq 9 (26) [N m] and the efforts. ``front_parallel_is_resistance``
        is 1 for eq 26 (RWD/RWB: the towed front's -L_f in the moment), 0 for eq 9; ``inclination_from_axles`` 1
        pitches the vehicle to where its two axles stand on the grid, 0 takes eq 1."""
        rear_load = weight * ops.cos(slope) - front_load  # eqs 8, 25, 32
        axles = (front[REPORT_WHOLE_AXLE] - rear[REPORT_WHOLE_AXLE]) / wheelbase
        eq_1 = (radius_front - front[REPORT_RECOVERY] + rear[REPORT_SINKAGE] - radius_rear + terrain_rise) / wheelbase
        rise = ops.where(inclination_from_axles > 0.5, axles, eq_1)
        theta = ops.asin(ops.min(ops.max(rise, -1.0), 1.0))
        total_sinkage = front[REPORT_SINKAGE] - front[REPORT_RECOVERY] + rear[REPORT_SINKAGE] - rear[REPORT_RECOVERY]
        tangent = ops.sin(slope) / ops.cos(slope)
        effort_front = wheels * front[REPORT_EFFECTIVE_FORCE] - front_load * tangent  # eqs 5, 22, 29
        effort_rear = wheels * rear[REPORT_EFFECTIVE_FORCE] - rear_load * tangent  # eqs 6, 23, 30
        effort = effort_front + effort_rear  # eqs 7, 24, 31
        parallel_front = ops.where(front_parallel_is_resistance > 0.5, -wheels * front[REPORT_COMPACTION],
                                   effort_front)
        cos_theta = ops.cos(theta)
        sin_theta = ops.sin(theta)
        lever = 0.5 * wheelbase - (eccentricity * wheelbase + cg_height * sin_theta / cos_theta)
        moment = (front_load * wheelbase * cos_theta - parallel_front * wheelbase * sin_theta
                  - weight * ops.cos(slope) * lever * cos_theta + pull_height * effort * cos_theta
                  - (pull_offset - 0.5 * wheelbase) * effort * sin_theta
                  + weight * ops.sin(slope) * (cg_height / cos_theta + lever * sin_theta))  # eq 9 / eq 26
        return Balance(moment, effort_front, effort_rear, effort, theta, total_sinkage, rear_load)

    @ops.func
    def wheel_step(residual: float, gap: float, d_residual_axle: float, d_gap_axle: float, d_residual_kappa: float,
                   d_gap_kappa: float, d_residual_load: float, towed: float) -> Move:
        """One wheel's own unknowns eliminated: its axle height and travel ratio move by (a + b dW, c + e dW) for a
        change dW of the front axle load, from its vertical residual, its gap (Q for a towed wheel, else 0: kappa
        is the commanded one) and their derivatives. Returns (a, b, c, e, 1 where the system was solvable)."""
        powered_axle = -residual / d_residual_axle
        powered_rate = -d_residual_load / d_residual_axle
        determinant = d_residual_axle * d_gap_kappa - d_residual_kappa * d_gap_axle
        safe = ops.where(ops.abs(determinant) > 0.0, determinant, 1.0)
        towed_axle = -(d_gap_kappa * residual - d_residual_kappa * gap) / safe
        towed_rate = -(d_gap_kappa * d_residual_load) / safe
        towed_kappa = -(d_residual_axle * gap - d_gap_axle * residual) / safe
        towed_kappa_rate = (d_gap_axle * d_residual_load) / safe
        is_towed = towed > 0.5
        solvable = ops.where(is_towed, ops.where(ops.abs(determinant) > 0.0, 1.0, 0.0),
                             ops.where(d_residual_axle < 0.0, 1.0, 0.0))  # (the reaction falls as the axle rises)
        return Move(ops.where(is_towed, towed_axle, powered_axle), ops.where(is_towed, towed_rate, powered_rate),
                        ops.where(is_towed, towed_kappa, 0.0), ops.where(is_towed, towed_kappa_rate, 0.0), solvable)

    @ops.func
    def load_step(moment: float, d_moment_load: float, d_moment_front_axle: float, d_moment_rear_axle: float,
                  d_moment_front_kappa: float, d_moment_rear_kappa: float, front: Move, rear: Move) -> float:
        """dW_f of the Newton step: the moment balance with each wheel's unknowns eliminated (``wheel_step``)."""
        constant = moment + d_moment_front_axle * front[0] + d_moment_rear_axle * rear[0] \
            + d_moment_front_kappa * front[2] + d_moment_rear_kappa * rear[2]
        rate = d_moment_load + d_moment_front_axle * front[1] + d_moment_rear_axle * rear[1] \
            + d_moment_front_kappa * front[3] + d_moment_rear_kappa * rear[3]
        return -constant / ops.where(ops.abs(rate) > 0.0, rate, 1.0)

    return types.SimpleNamespace(wheel_report=wheel_report, vehicle_balance=vehicle_balance, wheel_step=wheel_step,
                                 load_step=load_step, Report=Report, Balance=Balance, Unknowns=Unknowns, Move=Move)
