"""Muro's laws for the grid kernels: the mirror of ``terrasim.analytic.laws``, one function per law, each of the
same name and arguments as its analytic twin.

They are built on the kernel-only forms of ``sampled_laws.py`` (the laws given what a cell computes once), which
``make_laws`` returns in the same namespace: the shells and ``wheel_contact`` take one ``laws``.
``tests/test_kernel_laws.py`` evaluates each mirror on every backend against the analytic law it mirrors.
"""


import types

from terrasim.kernels.physics.sampled_laws import make_sampled_laws


def make_laws(ops) -> types.SimpleNamespace:
    """The laws compiled for ``ops`` (a backend's math namespace), and the kernel-only forms they are built on."""
    forms = make_sampled_laws(ops)
    power, excess_pressure, slippage_swept = forms.power, forms.excess_pressure, forms.slippage_swept
    virgin_series, rebound_work = forms.virgin_series, forms.rebound_work
    mean_pressure_at_memory = forms.mean_pressure_at_memory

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
    def pressure(sinkage: float, sinkage_max: float, modulus: float, exponent: float, unloading_modulus: float,
                 unloading_exponent: float) -> float:
        """Loading past the memory, else the unloading/reloading curve anchored at it (analytic.laws.pressure)."""
        rebound = recovery(pressure_loading(sinkage_max, modulus, exponent), unloading_modulus, unloading_exponent)
        return excess_pressure(sinkage - sinkage_max, sinkage_max, rebound, modulus, exponent, unloading_modulus,
                               unloading_exponent)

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
    def virgin_work(sinkage_max: float, excess: float, modulus: float, exponent: float) -> float:
        """k int z^n dz from z_max to z_max + e, by its series where e << z_max (analytic.laws.virgin_work)."""
        e = ops.max(excess, 0.0)
        ratio = e / ops.max(sinkage_max, 1e-30)
        series = virgin_series(pressure_loading(sinkage_max, modulus, exponent), e, sinkage_max, exponent)
        direct = compaction_work(sinkage_max + e, sinkage_max, modulus, exponent)
        return ops.where(ratio < 1e-2, series, direct)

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
        **vars(forms),
        pressure_loading=pressure_loading, recovery=recovery, pressure_unloading=pressure_unloading,
        pressure=pressure, slippage=slippage, peak_angle=peak_angle, shear_strength=shear_strength,
        reverse_onset_slippage=reverse_onset_slippage, shear_stress=shear_stress, slip_sinkage=slip_sinkage,
        shear_stress_scm=shear_stress_scm, janosi_traction=janosi_traction, scm_reverse_shear=scm_reverse_shear,
        damped_pressure=damped_pressure,
        compaction_work=compaction_work, pressure_integral=pressure_integral, mean_pressure=mean_pressure,
        virgin_work=virgin_work,
    )
