"""Muro's laws for the grid kernels: the mirror of ``terrasim.analytic.laws``, one function per law.

``tests/test_kernel_laws.py`` evaluates each function on every backend against the analytic law it mirrors.
"""


import types

from terrasim.analytic.laws import MEAN_PRESSURE_MIN_SPAN


def make_laws(ops) -> types.SimpleNamespace:
    """The laws compiled for ``ops`` (a backend's math namespace)."""

    @ops.func
    def power(base: float, exponent: float) -> float:
        """max(base, 0)^exponent (0^0 = 1) without evaluating pow at 0: Warp's adjoint of pow(0, y) is a NaN
        (log 0 times 0), which would poison every gradient the tape takes through a cell out of contact."""
        # selects, not products with 0/1 flags: the same values, two instructions a power fewer on a GPU
        return ops.where(base > 0.0, ops.pow(ops.max(base, 1e-30), exponent), ops.where(exponent == 0.0, 1.0, 0.0))

    @ops.func
    def pressure_loading(sinkage: float, modulus: float, exponent: float) -> float:
        """Bekker: sigma = k z^n on virgin soil (analytic.laws.pressure_loading)."""
        return modulus * power(sinkage, exponent)

    @ops.func
    def recovery(pressure_max: float, unloading_modulus: float, unloading_exponent: float) -> float:
        """u = (sigma_max / k_u)^(1/n_u) (analytic.laws.recovery)."""
        return power(pressure_max / unloading_modulus, 1.0 / unloading_exponent)

    @ops.func
    def pressure_unloading(gap: float, unloading_modulus: float, unloading_exponent: float) -> float:
        """sigma = k_u z'^n_u from the rebounded surface (analytic.laws.pressure_unloading)."""
        return unloading_modulus * power(gap, unloading_exponent)

    @ops.func
    def excess_pressure(excess: float, sinkage_max: float, rebound: float, modulus: float, exponent: float,
                        unloading_modulus: float, unloading_exponent: float) -> float:
        """``pressure`` at z = z_max + e, given the memory's rebound u: one power, of the branch that applies
        (k (z_max + e)^n past the memory, k_u (e + u)^n_u on the reloading curve)."""
        virgin = excess >= 0.0
        base = ops.where(virgin, sinkage_max + excess, excess + rebound)
        return ops.where(virgin, modulus, unloading_modulus) * power(base, ops.where(virgin, exponent,
                                                                                      unloading_exponent))

    @ops.func
    def pressure(sinkage: float, sinkage_max: float, modulus: float, exponent: float, unloading_modulus: float,
                 unloading_exponent: float) -> float:
        """Loading past the memory, else the unloading/reloading curve anchored at it (analytic.laws.pressure)."""
        rebound = recovery(pressure_loading(sinkage_max, modulus, exponent), unloading_modulus, unloading_exponent)
        return excess_pressure(sinkage - sinkage_max, sinkage_max, rebound, modulus, exponent, unloading_modulus,
                               unloading_exponent)

    @ops.func
    def slippage_swept(swept: float, sine_entry: float, sine_angle: float, kappa: float, radius: float) -> float:
        """Eqs 10, 13 from their parts: the angle the rim swept from theta to the entry, theta_f - theta, and the
        sines of the two angles (a shell that has them, or the swept angle without either angle, saves the trig)."""
        return radius * (swept - kappa * (sine_entry - sine_angle))

    @ops.func
    def slippage(angle: float, entry_angle: float, kappa: float, radius: float) -> float:
        """j = R {(theta_f - theta) - kappa (sin theta_f - sin theta)}, eqs 10, 13 (analytic.laws.slippage)."""
        return slippage_swept(entry_angle - angle, ops.sin(entry_angle), ops.sin(angle), kappa, radius)

    @ops.func
    def peak_angle(kappa: float) -> float:
        """theta_p: cos theta_p = 1/kappa for a braked wheel; a large negative angle when kappa <= 1
        (analytic.laws.peak_angle returns -inf there; any angle below the contact has the same effect)."""
        return ops.where(kappa > 1.0, ops.acos(1.0 / ops.max(kappa, 1.0)), -10.0)

    @ops.func
    def shear_strength(pressure_normal: float, cohesion: float, friction: float) -> float:
        """tau_max = m_c + m_f sigma (analytic.laws.shear_strength)."""
        return cohesion + friction * pressure_normal

    @ops.func
    def reverse_onset_slippage(slippage_peak: float, shear_rate: float) -> float:
        """j_q = j_p - (1 - exp(-a j_p)) / a (analytic.laws.reverse_onset_slippage)."""
        return slippage_peak - (1.0 - ops.exp(-shear_rate * slippage_peak)) / shear_rate

    @ops.func
    def janosi_traction(slippage: float, strength: float, shear_rate: float) -> float:
        """tau_max (1 - exp(-a j)) (analytic.laws.janosi_traction)."""
        return strength * (1.0 - ops.exp(ops.min(-shear_rate * slippage, 0.0)))

    @ops.func
    def shear_stress(slippage_now: float, slippage_peak: float, strength: float, shear_rate: float) -> float:
        """Traction, untraction, reverse traction: eqs 11, 14-17 (analytic.laws.shear_stress)."""
        # exponents clipped at 0, where their branch is selected anyway: the unselected branch must not overflow
        # (float32 exp overflows at 88; 0 strength times inf would be a NaN)
        traction = janosi_traction(slippage_now, strength, shear_rate)
        onset = reverse_onset_slippage(slippage_peak, shear_rate)
        untraction = shear_rate * strength * (slippage_now - onset)
        reverse = -strength * (1.0 - ops.exp(ops.min(shear_rate * (slippage_now - onset), 0.0)))
        after_peak = ops.where(slippage_now > onset, untraction, reverse)
        return ops.where(slippage_now >= slippage_peak, traction, after_peak)

    @ops.func
    def scm_reverse_shear(slippage_now: float, slippage_peak: float, strength: float, shear_rate: float) -> float:
        """-tau_max (1 - exp(-a (2 j_p - j))) (analytic.laws.scm_reverse_shear)."""
        return -strength * (1.0 - ops.exp(ops.min(-shear_rate * (2.0 * slippage_peak - slippage_now), 0.0)))

    @ops.func
    def shear_stress_scm(slippage_now: float, slippage_peak: float, strength: float, shear_rate: float) -> float:
        """SCM: traction while sliding forward, then opposing the reversed sliding (analytic.laws.shear_stress_scm)."""
        return ops.where(slippage_now >= slippage_peak, janosi_traction(slippage_now, strength, shear_rate),
                         scm_reverse_shear(slippage_now, slippage_peak, strength, shear_rate))

    @ops.func
    def damped_pressure(pressure: float, damping: float, sinking_speed: float) -> float:
        """sigma + R v_n where the soil carries a pressure, never below 0 (analytic.laws.damped_pressure)."""
        return ops.where(pressure > 0.0, ops.max(pressure + damping * sinking_speed, 0.0), 0.0)

    @ops.func
    def slip_sinkage(pressure_max: float, slippage_max: float, coefficient: float, pressure_exponent: float,
                     slippage_exponent: float) -> float:
        """s_s = c0 sigma^c1 |j|^c2 (analytic.laws.slip_sinkage)."""
        return coefficient * power(pressure_max, pressure_exponent) * power(ops.abs(slippage_max), slippage_exponent)

    @ops.func
    def compaction_work(sinkage_to: float, sinkage_from: float, modulus: float, exponent: float) -> float:
        """int_{z_from}^{z_to} k z^n dz on virgin soil, eq 19 (analytic.laws.compaction_work)."""
        upper = power(sinkage_to, exponent + 1.0)
        lower = power(sinkage_from, exponent + 1.0)
        return modulus * ops.max(upper - lower, 0.0) / (exponent + 1.0)

    @ops.func
    def pressure_integral(sinkage: float, sinkage_max: float, modulus: float, exponent: float,
                          unloading_modulus: float, unloading_exponent: float) -> float:
        """int sigma dz up to z: reloading branch, then virgin branch (analytic.laws.pressure_integral)."""
        rebound = recovery(pressure_loading(sinkage_max, modulus, exponent), unloading_modulus, unloading_exponent)
        gap = ops.min(sinkage, sinkage_max) - sinkage_max + rebound
        reloading = unloading_modulus * power(gap, unloading_exponent + 1.0) / (unloading_exponent + 1.0)
        return reloading + compaction_work(sinkage, sinkage_max, modulus, exponent)

    @ops.func
    def virgin_series(pressure_yield: float, excess: float, sinkage_max: float, exponent: float) -> float:
        """Eq 19's work past the memory by its series, k z_max^n e (1 + n r/2 + n (n-1) r^2/6) with r = e/z_max
        (clipped to [0, 1e-2], where the series is used; analytic.laws.virgin_work)."""
        small = ops.min(ops.max(excess / ops.max(sinkage_max, 1e-30), 0.0), 1e-2)
        return pressure_yield * excess * (1.0 + 0.5 * exponent * small + exponent * (exponent - 1.0) * small * small
                                          / 6.0)

    @ops.func
    def virgin_work(sinkage_max: float, excess: float, modulus: float, exponent: float) -> float:
        """k int z^n dz from z_max to z_max + e, by its series where e << z_max (analytic.laws.virgin_work)."""
        e = ops.max(excess, 0.0)
        ratio = e / ops.max(sinkage_max, 1e-30)
        series = virgin_series(pressure_loading(sinkage_max, modulus, exponent), e, sinkage_max, exponent)
        direct = compaction_work(sinkage_max + e, sinkage_max, modulus, exponent)
        return ops.where(ratio < 1e-2, series, direct)

    @ops.func
    def rebound_work(rebound: float, unloading_modulus: float, unloading_exponent: float) -> float:
        """k_u u^(n_u+1) / (n_u+1): the reloading curve's integral from the rebounded surface to the memory."""
        return unloading_modulus * power(rebound, unloading_exponent + 1.0) / (unloading_exponent + 1.0)

    @ops.func
    def excess_integral(excess: float, sinkage_max: float, pressure_yield: float, rebound: float,
                        reloading_work: float, modulus: float, exponent: float, unloading_modulus: float,
                        unloading_exponent: float) -> float:
        """``pressure_integral`` at z = z_max + e, given the memory's yield pressure k z_max^n, rebound u and
        ``rebound_work``: one power, of the branch that applies. Past the memory, eq 19's work by its series where
        e << z_max, as ``virgin_work`` (k z_max^(n+1) is z_max times the yield pressure)."""
        virgin = excess >= 0.0
        base = ops.where(virgin, sinkage_max + excess, excess + rebound)
        value = power(base, ops.where(virgin, exponent, unloading_exponent) + 1.0)
        reloading = unloading_modulus * value / (unloading_exponent + 1.0)
        ratio = excess / ops.max(sinkage_max, 1e-30)
        series = virgin_series(pressure_yield, excess, sinkage_max, exponent)
        direct = ops.max(modulus * value - sinkage_max * pressure_yield, 0.0) / (exponent + 1.0)
        return ops.where(virgin, reloading_work + ops.where(ratio < 1e-2, series, direct), reloading)

    @ops.func
    def mean_pressure_at_memory(excess_a: float, excess_b: float, sinkage_max: float, pressure_yield: float,
                                rebound: float, reloading_work: float, modulus: float, exponent: float,
                                unloading_modulus: float, unloading_exponent: float) -> float:
        """``mean_pressure`` given the memory's yield pressure, rebound and ``rebound_work`` (a cell computes them
        once for all its samples): three powers."""
        span = excess_b - excess_a
        distance_a = ops.where(excess_a >= 0.0, sinkage_max + excess_a, excess_a + rebound)
        distance_b = ops.where(excess_b >= 0.0, sinkage_max + excess_b, excess_b + rebound)
        close = ops.where(ops.abs(span) <= MEAN_PRESSURE_MIN_SPAN * ops.max(ops.min(distance_a, distance_b), 0.0),
                          1.0, 0.0)
        integral_a = excess_integral(excess_a, sinkage_max, pressure_yield, rebound, reloading_work, modulus,
                                     exponent, unloading_modulus, unloading_exponent)
        integral_b = excess_integral(excess_b, sinkage_max, pressure_yield, rebound, reloading_work, modulus,
                                     exponent, unloading_modulus, unloading_exponent)
        mean = (integral_b - integral_a) / (close + (1.0 - close) * span)
        middle = excess_pressure(0.5 * (excess_a + excess_b), sinkage_max, rebound, modulus, exponent,
                                 unloading_modulus, unloading_exponent)
        return close * middle + (1.0 - close) * mean

    @ops.func
    def mean_pressure(excess_a: float, excess_b: float, sinkage_max: float, modulus: float, exponent: float,
                      unloading_modulus: float, unloading_exponent: float) -> float:
        """Mean pressure over a linear run between excess depths e = z - z_max (analytic.laws.mean_pressure)."""
        pressure_yield = pressure_loading(sinkage_max, modulus, exponent)
        rebound = recovery(pressure_yield, unloading_modulus, unloading_exponent)
        return mean_pressure_at_memory(excess_a, excess_b, sinkage_max, pressure_yield, rebound,
                                       rebound_work(rebound, unloading_modulus, unloading_exponent), modulus,
                                       exponent, unloading_modulus, unloading_exponent)

    return types.SimpleNamespace(
        pressure_loading=pressure_loading, recovery=recovery, pressure_unloading=pressure_unloading,
        pressure=pressure, slippage=slippage, slippage_swept=slippage_swept, peak_angle=peak_angle,
        shear_strength=shear_strength,
        reverse_onset_slippage=reverse_onset_slippage, shear_stress=shear_stress, slip_sinkage=slip_sinkage,
        shear_stress_scm=shear_stress_scm, janosi_traction=janosi_traction, scm_reverse_shear=scm_reverse_shear,
        damped_pressure=damped_pressure,
        compaction_work=compaction_work, pressure_integral=pressure_integral, mean_pressure=mean_pressure,
        virgin_work=virgin_work, virgin_series=virgin_series, excess_pressure=excess_pressure, rebound_work=rebound_work,
        excess_integral=excess_integral, mean_pressure_at_memory=mean_pressure_at_memory,
    )
