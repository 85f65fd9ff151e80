"""Kernel-only forms of Muro's laws: the pieces the per-cell bodies evaluate, and ``laws.py``'s mirrors are built on.

Each takes what a cell computes once for all its samples (the memory's yield pressure k z_max^n, its rebound u and
reloading work; the sines of the rim's angles) and depths as excess e = z - z_max below the memory, which keeps the
rebound's micrometres that float32 depths from the surface would round away; ``power`` is the pow they all take.
None is a law of its own, so ``terrasim.analytic.laws`` has no twin of them: each equals an analytic law, its
integral or its mean over a sample's stretch, and ``tests/test_sampled_laws.py`` checks each against that on every
backend. ``make_laws`` hands them to the shells in the laws' namespace.
"""


import types

from terrasim.analytic.laws import MEAN_PRESSURE_MIN_SPAN


def make_sampled_laws(ops) -> types.SimpleNamespace:
    """The kernel-only forms compiled for ``ops`` (a backend's math namespace)."""

    @ops.func
    def power(base: float, exponent: float) -> float:
        """max(base, 0)^exponent (0^0 = 1) without evaluating pow at 0: Warp's adjoint of pow(0, y) is a NaN
        (log 0 times 0), which would poison every gradient the tape takes through a cell out of contact."""
        # selects, not products with 0/1 flags: the same values, two instructions a power fewer on a GPU
        return ops.where(base > 0.0, ops.pow(ops.max(base, 1e-30), exponent), ops.where(exponent == 0.0, 1.0, 0.0))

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
    def slippage_swept(swept: float, sine_entry: float, sine_angle: float, kappa: float, radius: float) -> float:
        """Eqs 10, 13 from their parts: the angle the rim swept from theta to the entry, theta_f - theta, and the
        sines of the two angles (a shell that has them, or the swept angle without either angle, saves the trig)."""
        return radius * (swept - kappa * (sine_entry - sine_angle))

    @ops.func
    def virgin_series(pressure_yield: float, excess: float, sinkage_max: float, exponent: float) -> float:
        """Eq 19's work past the memory by its series, k z_max^n e (1 + n r/2 + n (n-1) r^2/6) with r = e/z_max
        (clipped to [0, 1e-2], where the series is used; analytic.laws.virgin_work)."""
        small = ops.min(ops.max(excess / ops.max(sinkage_max, 1e-30), 0.0), 1e-2)
        return pressure_yield * excess * (1.0 + 0.5 * exponent * small + exponent * (exponent - 1.0) * small * small
                                          / 6.0)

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

    return types.SimpleNamespace(
        power=power, excess_pressure=excess_pressure, slippage_swept=slippage_swept, virgin_series=virgin_series,
        rebound_work=rebound_work, excess_integral=excess_integral, mean_pressure_at_memory=mean_pressure_at_memory,
    )
