"""Muro's terrain-wheel laws, pointwise, in NumPy: the single statement of each law in terrasim.

Every function here is elementwise over NumPy arrays (or scalars) and SI. The grid kernels (``terrasim.kernels``)
mirror these laws in a backend-neutral source, and ``tests/test_kernel_laws.py`` proves the two agree; the wheel
integrals (``analytic.contact``) and the vehicle build on these functions only.

References: T. Muro, J. Terramechanics 34(1) 37-55, 1997 (equation numbers below); Bekker's plate law; Janosi and
Hanamoto's shear curve as Muro writes it; ``docs/model.md`` §5 for the readings of the garbled equations.
"""

from __future__ import annotations

import numpy as np


def pressure_loading(sinkage, modulus, exponent):
    """Bekker's plate law on virgin soil: sigma = k z^n [Pa] (plate loading test of Table 1; docs/model.md §5.2).

    Args:
        sinkage: z, depth below the surface the soil had before this loading [m]; negative means no contact.
        modulus: k = k_c/b + k_phi [N m^-(n+2)].
        exponent: n [-].
    """
    return modulus * np.power(np.maximum(sinkage, 0.0), exponent)


def recovery(pressure_max, unloading_modulus, unloading_exponent):
    """Rebound u of the surface when the soil is unloaded from sigma_max to zero [m] (docs/model.md §5.3).

    The unloading curve sigma = k_u z'^n_u, z' measured from the rebounded surface, must meet the loading curve at
    the largest pressure carried: k_u u^n_u = sigma_max, hence u = (sigma_max / k_u)^(1/n_u).
    """
    return np.power(np.maximum(pressure_max, 0.0) / unloading_modulus, 1.0 / unloading_exponent)


def pressure_unloading(gap, unloading_modulus, unloading_exponent):
    """Unloading / reloading curve: sigma = k_u z'^n_u [Pa] (docs/model.md §5.3, §7.3).

    Args:
        gap: z', depth below the rebounded surface, z - (z_max - u) [m]; negative means no contact.
    """
    return unloading_modulus * np.power(np.maximum(gap, 0.0), unloading_exponent)


def pressure(sinkage, sinkage_max, modulus, exponent, unloading_modulus, unloading_exponent):
    """Normal pressure of a soil column with memory: loading, unloading and reloading [Pa].

    A column that has been pressed to z_max (and so carried sigma_max = k z_max^n) answers a new depth z
    - on the virgin curve sigma = k z^n where z >= z_max (loading past the memory),
    - on the unloading/reloading curve sigma = k_u (z - z_max + u)^n_u where z < z_max, with u = recovery(sigma_max),
      which is continuous with the virgin curve at z = z_max and zero above the rebounded surface z_max - u.

    Args:
        sinkage: z, depth below the undisturbed surface [m].
        sinkage_max: z_max, the deepest the column has been pressed so far [m] (0 for virgin soil).
    """
    pressure_memory = pressure_loading(sinkage_max, modulus, exponent)
    rebound = recovery(pressure_memory, unloading_modulus, unloading_exponent)
    reloading = pressure_unloading(sinkage - sinkage_max + rebound, unloading_modulus, unloading_exponent)
    return np.where(sinkage >= sinkage_max, pressure_loading(sinkage, modulus, exponent), reloading)


def pressure_integral(sinkage, sinkage_max, modulus, exponent, unloading_modulus, unloading_exponent):
    """The integral of ``pressure`` over depth, from above the column's rebounded surface to z [Pa m].

    The reloading branch integrates to k_u z'^(n_u+1) / (n_u+1) up to z_max, the virgin branch beyond it to eq 19's
    k (z^(n+1) - z_max^(n+1)) / (n+1) (``compaction_work``). The grid kernels average the pressure over each sample's
    stretch of rim with it (``mean_pressure``).
    """
    rebound = recovery(pressure_loading(sinkage_max, modulus, exponent), unloading_modulus, unloading_exponent)
    gap = np.minimum(sinkage, sinkage_max) - sinkage_max + rebound
    reloading = unloading_modulus * np.power(np.maximum(gap, 0.0), unloading_exponent + 1.0) / (unloading_exponent + 1.0)
    return reloading + compaction_work(sinkage, sinkage_max, modulus, exponent)


# Below this span of depth, relative to the run's distance from the nearest point where the law rises from zero
# (the surface z = 0, the rebounded surface z' = 0), mean_pressure takes the midpoint value: the difference of
# integrals would lose float32 precision there, and the midpoint value is exact to ~(span/distance)^2 / 24.
MEAN_PRESSURE_MIN_SPAN = 1e-2


def virgin_work(sinkage_max, excess, modulus, exponent):
    """Eq 19's work k int z^n dz from the memory z_max down to z_max + e (0 for e <= 0) [J/m^2].

    For e << z_max the difference of eq 19's two powers cancels (in float32 entirely below e/z_max ~ 1e-6); there
    the integral's series, k z_max^n e (1 + n r/2 + n (n-1) r^2/6) with r = e/z_max, exact to ~r^3 (1e-7 at 1e-2).
    """
    excess = np.maximum(excess, 0.0)
    ratio = excess / np.maximum(sinkage_max, 1e-30)
    small = np.minimum(ratio, 1e-2)
    series = modulus * np.power(sinkage_max, exponent) * excess * (
        1.0 + 0.5 * exponent * small + exponent * (exponent - 1.0) * small * small / 6.0)
    direct = compaction_work(sinkage_max + excess, sinkage_max, modulus, exponent)
    return np.where(ratio < 1e-2, series, direct)


def mean_pressure(excess_a, excess_b, sinkage_max, modulus, exponent, unloading_modulus, unloading_exponent):
    """Mean pressure over a stretch of rim along which the depth runs linearly between two ends [Pa].

    The ends are given as their excess depth e = z - z_max below the column's memory (negative above it): the
    reloading region behind a wheel is only a rebound u deep (tens of micrometres for Table 1's soils), and depths
    measured from the surface would lose it to float32 rounding in the kernels.

    Exact for the linear run: (P(z_b) - P(z_a)) / (z_b - z_a) with P = ``pressure_integral``. A point value would
    make the contact force jump as a sample point crosses the exit of the contact, where the unloading curve
    (sigma ~ z'^0.17 for Table 1's soils) rises from zero almost vertically; the mean is continuous there. A run far
    from those points (span below ``MEAN_PRESSURE_MIN_SPAN`` of the distance) takes the midpoint value.
    """
    rebound = recovery(pressure_loading(sinkage_max, modulus, exponent), unloading_modulus, unloading_exponent)
    span = excess_b - excess_a
    # each end's distance from where its branch of the law rises from zero (negative: out of contact)
    distance = lambda e: np.where(e >= 0.0, sinkage_max + e, e + rebound)  # noqa: E731
    scale = np.minimum(distance(excess_a), distance(excess_b))
    close = np.abs(span) <= MEAN_PRESSURE_MIN_SPAN * np.maximum(scale, 0.0)  # (a run of no length included)

    def integral(e):  # pressure_integral in excess depth: reloading up to the memory, then the virgin curve
        reloading = unloading_modulus * np.power(np.maximum(np.minimum(e, 0.0) + rebound, 0.0),
                                                 unloading_exponent + 1.0) / (unloading_exponent + 1.0)
        return reloading + virgin_work(sinkage_max, e, modulus, exponent)

    mean = (integral(excess_b) - integral(excess_a)) / np.where(close, 1.0, span)
    middle_excess = 0.5 * (excess_a + excess_b)
    middle = np.where(middle_excess >= 0.0, pressure_loading(sinkage_max + middle_excess, modulus, exponent),
                      pressure_unloading(middle_excess + rebound, unloading_modulus, unloading_exponent))
    return np.where(close, middle, mean)


def travel_ratio(slip):
    """kappa = V / (R omega) from the signed slip (eqs 3, 4, 20, 21, 27, 28).

    Driving slip i = 1 - V/(R omega) >= 0 gives kappa = 1 - i; braking skid i_b = R omega / V - 1 <= 0 gives
    kappa = 1 / (1 + i_b). Both definitions give kappa = 1 at zero slip, so one signed slip covers driving,
    braking and the towed wheel.
    """
    slip = np.asarray(slip, dtype=float)
    return np.where(slip >= 0.0, 1.0 - slip, 1.0 / (1.0 + np.minimum(slip, 0.0)))


def slip_of_speeds(speed, peripheral):
    """The signed slip of a wheel whose centre moves at V = ``speed`` and whose rim at R omega = ``peripheral``
    (eqs 3, 4; ``travel_ratio``'s inverse): driving i = 1 - V / (R omega) where V <= R omega, else the skid
    i_b = R omega / V - 1."""
    speed, peripheral = np.asarray(speed, dtype=float), np.asarray(peripheral, dtype=float)
    driving = speed <= peripheral
    return np.where(driving, 1.0 - speed / np.where(driving, peripheral, 1.0),
                    peripheral / np.where(driving, 1.0, speed) - 1.0)


def slippage(angle, entry_angle, kappa, radius):
    """Slippage j(theta) of the rim against the soil (eqs 10 and 13) [m].

    j = R {(theta_f - theta) - kappa (sin theta_f - sin theta)}; eq 10 is kappa = 1 - i_d, eq 13 kappa = 1/(1 + i_b).
    """
    return radius * ((entry_angle - angle) - kappa * (np.sin(entry_angle) - np.sin(angle)))


def peak_angle(kappa):
    """theta_p where a braked wheel's slippage peaks: dj/dtheta = 0 <=> cos theta_p = 1/kappa = 1 + i_b (eq 13).

    Returns -inf where kappa <= 1 (driving, zero slip): the slippage then rises all the way to the exit and the
    whole contact is in traction.
    """
    kappa = np.asarray(kappa, dtype=float)
    inverse = 1.0 / np.maximum(kappa, 1.0)
    return np.where(kappa > 1.0, np.arccos(inverse), -np.inf)


def shear_strength(pressure_normal, cohesion, friction):
    """Mohr-Coulomb limit tau_max = m_c + m_f sigma [Pa] (eqs 11, 14-17)."""
    return cohesion + friction * pressure_normal


def reverse_onset_slippage(slippage_peak, shear_rate):
    """j_q, the slippage at which the untraction branch reaches zero stress (eqs 15, 16; docs/model.md §5.5 U1).

    Unloading from (j_p, tau_p) runs at the initial stiffness of the Janosi-Hanamoto curve, a tau_max, so it reaches
    tau = 0 at j_q = j_p - tau_p / (a tau_max) = j_p - (1 - exp(-a j_p)) / a.
    """
    return slippage_peak - (1.0 - np.exp(-shear_rate * slippage_peak)) / shear_rate


def janosi_traction(slippage, strength, shear_rate):
    """Janosi-Hanamoto: tau = tau_max (1 - exp(-a j)) (eq 11; SCM's eq S4 with J = 1/a) [Pa]."""
    return strength * (1.0 - np.exp(np.minimum(-shear_rate * slippage, 0.0)))


def shear_stress(slippage_now, slippage_peak, strength, shear_rate):
    """Shear stress in Muro's three states (eqs 11, 14, 15, 16, 17) [Pa].

    - traction (eq 11 driving, eq 14 braking), while the slippage is still rising, j >= j_p:
      tau = tau_max (1 - exp(-a j));
    - untraction (eq 15), after the peak while j_q < j < j_p: linear unloading at the initial stiffness of the
      Janosi-Hanamoto curve, tau = a tau_max (j - j_q) (reading U1 of docs/model.md §5.5, with the stiffness of the
      current normal stress so that |tau| < tau_max holds by construction);
    - reciprocal reverse traction (eq 16), j <= j_q: tau = -tau_max (1 - exp(a (j - j_q))).
    Eq 17 (skid below cos theta_f - 1, slippage negative from the entry) is the case j_p = 0, j_q = 0.

    Args:
        slippage_now: j [m].
        slippage_peak: j_p, the largest slippage reached so far (>= 0; equal to j while it is rising) [m].
        strength: tau_max = m_c + m_f sigma at this point [Pa].
        shear_rate: a [1/m].
    """
    # Each exponent is clipped at 0, where its branch is selected anyway: np.where evaluates every branch, and an
    # unselected one must not overflow (0 strength times inf is a NaN; float32 kernels overflow already at 88).
    traction = janosi_traction(slippage_now, strength, shear_rate)
    onset = reverse_onset_slippage(slippage_peak, shear_rate)
    untraction = shear_rate * strength * (slippage_now - onset)
    reverse = -strength * (1.0 - np.exp(np.minimum(shear_rate * (slippage_now - onset), 0.0)))
    after_peak = np.where(slippage_now > onset, untraction, reverse)
    return np.where(slippage_now >= slippage_peak, traction, after_peak)


def scm_reverse_shear(slippage_now, slippage_peak, strength, shear_rate):
    """SCM after the sliding reversed at j_p: opposing it, on the displacement accumulated along the path,
    j_p + (j_p - j): tau = -tau_max (1 - exp(-a (2 j_p - j))) [Pa]."""
    path = 2.0 * slippage_peak - slippage_now
    return -strength * (1.0 - np.exp(np.minimum(-shear_rate * path, 0.0)))


def shear_stress_scm(slippage_now, slippage_peak, strength, shear_rate):
    """Shear stress of Chrono's SCM (Janosi-Hanamoto on the accumulated shear displacement, opposing the sliding;
    ``terrasim.analytic.scm`` eq S4) [Pa].

    While the rim slides forward over the soil (j rising, j >= j_p) it is Muro's traction (``janosi_traction``).
    Once the sliding reverses (a braked wheel behind its peak angle) the stress turns to oppose the new sliding
    direction at once (``scm_reverse_shear``); Muro's untraction branch unloads gradually instead (eq 15).
    Same arguments as ``shear_stress``.
    """
    return np.where(slippage_now >= slippage_peak, janosi_traction(slippage_now, strength, shear_rate),
                    scm_reverse_shear(slippage_now, slippage_peak, strength, shear_rate))


def shear_stress_for(law: str):
    """The shear law of a soil law (``Soil.law``)."""
    return shear_stress_scm if law == "scm" else shear_stress


def damped_pressure(pressure, damping, sinking_speed):
    """SCM's viscous term: sigma + R v_n, unilateral (never a pull), where the soil already carries a pressure
    (``terrasim.analytic.scm`` eq S3) [Pa]. v_n: the rim's speed into the soil, V tan(theta) in steady rolling."""
    return np.where(pressure > 0.0, np.maximum(pressure + damping * sinking_speed, 0.0), 0.0)


def slip_sinkage(pressure_max, slippage_max, coefficient, pressure_exponent, slippage_exponent):
    """Sinkage added by slippage, s_s = c0 sigma_max^c1 |j|max^c2 [m] (slip-sinkage test; docs/model.md §5.10 SS1).

    Args:
        pressure_max: the largest normal pressure under the wheel [Pa].
        slippage_max: the largest |j| the soil underwent [m].
        coefficient: c0 in SI [m^(1-c2) Pa^-c1].
    """
    return (
        coefficient
        * np.power(np.maximum(pressure_max, 0.0), pressure_exponent)
        * np.power(np.abs(slippage_max), slippage_exponent)
    )


def compaction_work(sinkage_to, sinkage_from, modulus, exponent):
    """Work per unit area of pressing virgin soil from z_from to z_to: integral of k z^n dz [J/m^2] (eq 19).

    Muro's compaction (land locomotion) resistance of a wheel of width b is b times this from 0 to its sinkage:
    work done per unit distance travelled.
    """
    upper = np.power(np.maximum(sinkage_to, 0.0), exponent + 1.0)
    lower = np.power(np.maximum(sinkage_from, 0.0), exponent + 1.0)
    return modulus * np.maximum(upper - lower, 0.0) / (exponent + 1.0)
