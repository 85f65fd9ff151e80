"""What a wheel reports, from its static sinkage and its contact resultants: written once for the analytic wheel
(``analytic.wheel``, tanh-sinh integrals) and the grid wheel (``terrasim.kernels.grid_wheel``, sums over cells).

``quantities`` turns s0 and the resultants into the reported numbers (entry and exit angles, force angle, Q/R, T,
slip sinkage, the vertical residual) and flags the points that lie outside the model; ``balance`` is the part a root
find on the sinkage needs (theta_e, Q/R and the vertical residual). Equations: docs/model.md §5.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from terrasim.analytic import laws, resultants

STATUS_OK = "ok"
STATUS_TOO_SOFT = "sinkage-exceeds-radius"
# The unloading curve meets the loading curve at sigma_m; for most soils it lies far above it, but at high enough
# pressure a soft unloading curve (small n_u) rebounds more than the soil sank: the rut would stand above the surface.
# That is outside the soil model, so the point is flagged rather than clamped.
STATUS_REBOUND_EXCEEDS_SINKAGE = "rebound-exceeds-sinkage"

# The numbers a wheel solution reports, in the order of ``WheelSolution``'s fields.
QUANTITIES = ("sinkage", "sinkage_static", "sinkage_slip", "recovery", "entry_angle", "exit_angle", "force_angle",
              "pressure_max", "torque", "driving_force", "compaction_resistance", "effective_force", "normal_reaction",
              "vertical_residual")


class Balance(NamedTuple):
    """Where a contact's forces act and how far it is from carrying its load."""

    force_angle: np.ndarray  # theta_e [rad]
    driving_force: np.ndarray  # Q/R [N]
    vertical_residual: np.ndarray  # reaction minus load [N]


def balance(integrals, entry_angle, load, radius, options) -> Balance:
    """The force angle (docs/model.md §5.8, ``resultants.force_angle``), the driving force Q/R (eqs 12, 18) and the
    vertical residual (§5.9) of a contact.

    ``integrals`` carries the five resultants of ``analytic.contact.ContactIntegrals``; ``options`` the readings
    (``analytic.wheel.WheelOptions``).
    """
    angle = resultants.force_angle(options.force_angle, integrals.normal_vertical, integrals.normal_moment,
                                   integrals.normal_horizontal, entry_angle)
    driving_force = integrals.torque / radius
    residual = resultants.vertical_residual(options.vertical_balance, integrals.normal_vertical,
                                            integrals.shear_vertical, driving_force, angle, load)
    return Balance(angle, driving_force, residual)


def quantities(sinkage_static, integrals, *, compaction_resistance, pressure_max, slip, load, soil, radius,
               bekker_width, options, status=None) -> dict:
    """Every reported quantity of a wheel at static sinkage s0, from its contact resultants (SI).

    Args:
        sinkage_static: s0 below the surface the wheel meets [m].
        integrals: the contact's normal_vertical, normal_horizontal, normal_moment, torque and shear_vertical
            (``analytic.contact.ContactIntegrals``).
        compaction_resistance: L [N] (eq 19 for the analytic wheel, the front normal stress's horizontal resultant
            for the grid: docs/model.md §5.7, §7.5).
        pressure_max: sigma_m, the largest normal stress [Pa].
        slip: signed slip (driving >= 0, braking <= 0); load: W [N]; soil: the soil's constants; radius: R [m].
        bekker_width: Bekker's b of the unloading modulus k_u = k_cr / b + k_phir [m] (the wheel width, or SCM's
            patch b).
        options: the readings (``analytic.wheel.WheelOptions``).
        status: the solve's status per point. Given, the points outside the model are flagged
            (``flag_outside_model``) and every number of a point not ``ok`` is NaN. None: the numbers as computed,
            no flags and no NaN (a pure function of its inputs, which ``terrasim.kernels.gradients`` differentiates).

    Returns:
        ``{name: array}`` for each name of ``QUANTITIES``, and ``"status"`` when ``status`` was given.
    """
    kappa = laws.travel_ratio(slip)
    entry = resultants.entry_angle(sinkage_static, radius)  # theta_f, docs/model.md §5.1
    recovery = laws.recovery(pressure_max, soil.unloading_modulus(bekker_width), soil.n_unload)  # u, §5.3
    exit_angle = resultants.exit_angle(recovery, radius)  # theta_r, §5.1
    angle, driving_force, residual = balance(integrals, entry, load, radius, options)
    sinkage_slip = np.zeros_like(np.asarray(sinkage_static, dtype=float))
    if options.slip_sinkage:
        # eq SS1 (§5.10): |j|max in closed form, the larger of |j| at the exit and, braking, j at the peak theta_p
        # (eq 13; theta_p clipped to the entry). The grid's sampled maximum would undershoot it by up to a quarter cell.
        exit_slippage = laws.slippage(-exit_angle, entry, kappa, radius)
        braking = kappa > 1.0
        peak = np.where(braking, np.minimum(laws.peak_angle(kappa), entry), 0.0)
        peak_slippage = np.where(braking, laws.slippage(peak, entry, kappa, radius), 0.0)
        slippage_max = np.maximum(np.abs(exit_slippage), peak_slippage)
        sinkage_slip = laws.slip_sinkage(pressure_max, slippage_max, soil.slip_sinkage_coefficient,
                                         soil.slip_sinkage_pressure_exponent, soil.slip_sinkage_slippage_exponent)
    values = {
        "sinkage": sinkage_static + sinkage_slip,  # s = s0 + s_s, §5.10
        "sinkage_static": sinkage_static, "sinkage_slip": sinkage_slip, "recovery": recovery,
        "entry_angle": entry, "exit_angle": exit_angle, "force_angle": angle, "pressure_max": pressure_max,
        "torque": integrals.torque, "driving_force": driving_force, "compaction_resistance": compaction_resistance,
        "effective_force": resultants.effective_force(driving_force, angle, compaction_resistance),  # eq 5
        "normal_reaction": integrals.normal_vertical, "vertical_residual": residual,
    }
    if status is None:
        return values
    status = flag_outside_model(status, sinkage_static, values["sinkage"], recovery, radius)
    good = status == STATUS_OK
    reported = {name: np.where(good, values[name], np.nan) for name in QUANTITIES}
    reported["status"] = status
    return reported


def flag_outside_model(status, sinkage_static, sinkage, recovery, radius) -> np.ndarray:
    """Flag solved points that lie outside the model (docs/model.md §5.12).

    The slip sinkage can carry a wheel that the soil held statically past its radius (large skids), and the rebound
    can exceed the sinkage (see ``STATUS_REBOUND_EXCEEDS_SINKAGE``; the contact arc of eqs 10-19 is drawn at s0, so
    theta_r <= theta_f needs u <= s0). Both are flagged, never reported as numbers.
    """
    status = np.where((status == STATUS_OK) & (sinkage >= radius), STATUS_TOO_SOFT, status)
    status = np.where((status == STATUS_OK) & (recovery > sinkage_static), STATUS_REBOUND_EXCEEDS_SINKAGE, status)
    return np.asarray(status, dtype=object)


__all__ = ["QUANTITIES", "STATUS_OK", "STATUS_REBOUND_EXCEEDS_SINKAGE", "STATUS_TOO_SOFT", "Balance", "balance",
           "flag_outside_model", "quantities"]
