"""Parity of every kernel law with the analytic law it mirrors, on every backend (float32 tolerance)."""

from __future__ import annotations

import numpy as np
import pytest

from terrasim.analytic import laws as analytic
from terrasim.analytic.laws import MEAN_PRESSURE_MIN_SPAN
from .conftest import float_tolerance
from .pointwise import LAWS, pointwise

RNG = np.random.default_rng(1997)
COUNT = 257


def _uniform(low, high):
    return RNG.uniform(low, high, COUNT)


# Inputs over each law's documented domain (SI): sinkages to 10 cm, moduli of Table 1 magnitude, ...
DOMAINS = {
    "pressure_loading": lambda: (_uniform(-0.01, 0.1), _uniform(1e5, 3e6), _uniform(0.2, 1.5)),
    "recovery": lambda: (_uniform(0.0, 5e5), _uniform(5e5, 5e6), _uniform(0.15, 1.0)),
    "pressure_unloading": lambda: (_uniform(-1e-4, 2e-4), _uniform(5e5, 5e6), _uniform(0.15, 1.0)),
    "pressure": lambda: (_uniform(0.0, 0.05), _uniform(0.0, 0.05), _uniform(1e6, 2e6), _uniform(0.4, 0.7),
                         _uniform(1e6, 3e6), _uniform(0.15, 0.4)),
    "slippage": lambda: (_uniform(-0.05, 0.5), _uniform(0.3, 0.6), _uniform(0.6, 1.6), _uniform(0.1, 0.5)),
    "peak_angle": lambda: (_uniform(0.6, 1.8),),
    "shear_strength": lambda: (_uniform(0.0, 5e5), _uniform(0.0, 5e3), _uniform(0.0, 1.0)),
    "reverse_onset_slippage": lambda: (_uniform(0.0, 0.02), _uniform(100.0, 400.0)),
    "shear_stress": lambda: (_uniform(-0.02, 0.02), _uniform(0.0, 0.02), _uniform(0.0, 2e5), _uniform(100.0, 400.0)),
    "shear_stress_scm": lambda: (_uniform(-0.02, 0.02), _uniform(0.0, 0.02), _uniform(0.0, 2e5),
                                 _uniform(50.0, 400.0)),
    "janosi_traction": lambda: (_uniform(-0.02, 0.02), _uniform(0.0, 2e5), _uniform(50.0, 400.0)),
    "scm_reverse_shear": lambda: (_uniform(-0.02, 0.02), _uniform(0.0, 0.02), _uniform(0.0, 2e5),
                                  _uniform(50.0, 400.0)),
    "damped_pressure": lambda: (_uniform(-1e4, 2e5), _uniform(0.0, 5e4), _uniform(-0.5, 0.5)),
    "slip_sinkage": lambda: (_uniform(0.0, 4e5), _uniform(-0.03, 0.03), _uniform(1e-5, 2e-4), _uniform(0.5, 1.0),
                             _uniform(1.0, 1.6)),
    "compaction_work": lambda: (_uniform(0.0, 0.05), _uniform(0.0, 0.02), _uniform(1e6, 2e6), _uniform(0.4, 0.7)),
    "pressure_integral": lambda: (_uniform(0.0, 0.05), _uniform(0.0, 0.05), _uniform(1e6, 2e6), _uniform(0.4, 0.7),
                                  _uniform(1e6, 3e6), _uniform(0.15, 0.4)),
    "mean_pressure": lambda: _spans(),
    "virgin_work": lambda: (_uniform(0.0, 0.05), np.exp(RNG.uniform(np.log(1e-9), np.log(0.02), COUNT)),
                            _uniform(1e6, 2e6), _uniform(0.4, 0.7)),
    # wheel-level relations: (entry surface, axle height, R); (code, N, M, H, theta_f); (code, N, V, Q/R, theta_e, W)
    "entry_angle": lambda: (_uniform(-0.03, 0.0), _uniform(0.10, 0.14), _uniform(0.15, 0.15)),
    "force_angle": lambda: (RNG.integers(0, 3, COUNT).astype(float), _uniform(500, 2000), _uniform(50, 400),
                            _uniform(50, 400), _uniform(0.2, 0.6)),
    "vertical_residual": lambda: (RNG.integers(0, 3, COUNT).astype(float), _uniform(500, 2000), _uniform(-100, 100),
                                  _uniform(-500, 500), _uniform(0.0, 0.3), _uniform(500, 2000)),
}


def _spans():
    """Runs of a sample in excess depth below the memory: mostly short (the midpoint branch) and long (the integral
    branch), many near the rebounded surface (a few micrometres above the memory) and across the memory."""
    memory = _uniform(0.0, 0.05)
    start = np.where(RNG.random(COUNT) < 0.5, _uniform(-5e-5, 5e-5), _uniform(-0.01, 0.02))
    span = RNG.choice([-1.0, 1.0], COUNT) * np.exp(RNG.uniform(np.log(1e-7), np.log(2e-2), COUNT))
    return (start, start + span, memory, _uniform(1e6, 2e6), _uniform(0.4, 0.7), _uniform(1e6, 3e6),
            _uniform(0.15, 0.4))


def _reference(law, arrays):
    from terrasim.analytic import resultants

    names = {0.0: "centroid", 1.0: "entry", 2.0: "resultant"}
    balances = {0.0: "paper", 1.0: "exact", 2.0: "normal"}
    if law == "entry_angle":
        surface, axle, radius = arrays
        return resultants.entry_angle(surface - (axle - radius), radius)
    if law == "force_angle":
        code, *rest = arrays
        return np.array([resultants.force_angle(names[c], *values) for c, *values in zip(code, *rest)], dtype=float)
    if law == "vertical_residual":
        code, *rest = arrays
        return np.array([resultants.vertical_residual(balances[c], *values) for c, *values in zip(code, *rest)])
    if law == "peak_angle":  # the kernel returns -10 rad for "no peak" where the analytic law says -inf
        return np.where(arrays[0] > 1.0, analytic.peak_angle(arrays[0]), -10.0)
    if law == "shear_stress":  # same order of arguments
        return analytic.shear_stress(*arrays)
    return getattr(analytic, law)(*arrays)


def test_every_law_has_a_domain():
    assert set(DOMAINS) == set(LAWS)


@pytest.mark.parametrize("law", sorted(LAWS))
def test_kernel_law_matches_analytic_law(backend, law):
    """Same inputs (rounded to the backend's precision first), same outputs within float32 tolerance.

    Tolerance: 2e-5 relative for float32 (a few ulps through exp/pow), plus an absolute floor of 2e-5 of the
    output's scale, since a law that subtracts near-equal terms (slippage, j_q) loses relative precision."""
    arrays = tuple(a.astype(backend.dtype).astype(float) for a in DOMAINS[law]())
    expected = _reference(law, arrays)
    got = pointwise(backend, law, *arrays)
    tolerance = float_tolerance(backend)
    if law == "mean_pressure" and fast_pow(backend):
        tolerance += FAST_POW_ERROR / MEAN_PRESSURE_MIN_SPAN
    np.testing.assert_allclose(got, expected, rtol=tolerance, atol=tolerance * np.max(np.abs(expected)))


# CUDA's fast pow, exp2(y log2 x), errs by up to ~2 + 1.2 |y log2 x| ulps: ~2e-6 relative for the laws' powers.
# mean_pressure divides a difference of two integrals by a span down to MEAN_PRESSURE_MIN_SPAN of their distance,
# which multiplies that error by up to 1 / MEAN_PRESSURE_MIN_SPAN (1.3e-4 measured, taichi-cuda on an H200).
FAST_POW_ERROR = 2e-6


def fast_pow(backend) -> bool:
    """Whether the backend's schedule computes pow by CUDA's fast intrinsics (Warp's fast_math, Taichi's "pow")."""
    fast = getattr(backend.schedule, "fast_math", False)
    return backend.device.startswith("cuda") and (fast is True or (not isinstance(fast, bool) and "pow" in fast))


def test_mean_pressure_is_the_average_of_the_pressure_law():
    """mean_pressure over a linear run of depth equals the average of ``pressure`` over it (adaptive quadrature),
    across the memory and the rebounded surface, short runs included (where it takes the midpoint value)."""
    from scipy.integrate import quad

    constants = (1.2e6, 0.55, 2.0e6, 0.17)  # k, n, k_u, n_u of Table 1's magnitude
    for memory in (0.0, 0.02):
        for start, end in ((0.0, 0.01), (0.015, 0.025), (0.0195, 0.0201), (0.0100, 0.0100001), (0.03, 0.02),
                           (-0.005, 0.004)):
            mean = analytic.mean_pressure(start - memory, end - memory, memory, *constants)
            rebound = analytic.recovery(analytic.pressure_loading(memory, *constants[:2]), *constants[2:])
            low, high = min(start, end), max(start, end)
            kinks = [z for z in (memory, memory - rebound) if low < z < high]  # where the law's slope jumps
            average = quad(lambda z: analytic.pressure(z, memory, *constants), low, high, points=kinks or None,
                           limit=200, epsabs=0.0, epsrel=1e-10)[0] / (high - low)
            np.testing.assert_allclose(mean, average, rtol=1e-6, err_msg=f"run {start}..{end}, memory {memory}")


def test_swept_angle_is_the_sum_of_the_two_angles_to_float32_resolution(backend):
    """``swept_angle`` (the soil update's theta_f + theta_r) from float32 cosines and sines, on every backend (NumPy
    with float32 inputs; Warp and Taichi through their polynomial atan2): the sum for any two angles in [0, pi], past
    pi too, and no worse at shallow contact, where acos of the sum's cosine lost 1e-4 of a small angle: within 2
    float32 ulps of pi plus 4 of the sum, and 4 of the sum below 0.02 rad."""
    if np.dtype(backend.dtype) == np.float64:  # NumPy's body on float32 arrays: the same float32 arithmetic
        swept_angle = backend.bodies(2).swept_angle
    else:
        def swept_angle(*arrays):
            return pointwise(backend, "swept_angle", *arrays).astype(np.float32)
    small = np.geomspace(1e-6, 1e-2, 40)
    angles = np.concatenate([[0.0], small, np.linspace(0.02, np.pi, 60)])
    a, b = (x.ravel() for x in np.meshgrid(angles, angles))
    # the versine route the soil update takes: v = 1 - cos (here 2 sin^2(x/2), exact), sin = sqrt(v (2 - v)), float32
    fall, rise = ((2.0 * np.sin(0.5 * x) ** 2).astype(np.float32) for x in (a, b))
    sines = [np.sqrt(v * (np.float32(2.0) - v)) for v in (fall, rise)]
    got = swept_angle(np.float32(1.0) - fall, sines[0], np.float32(1.0) - rise, sines[1])
    assert got.dtype == np.float32
    ulp = np.finfo(np.float32).eps
    # (both angles pi at once, the sum 2 pi, comes out 0: a rim buried to its top with a rebound of its diameter)
    reachable = a + b < 2.0 * np.pi - 1e-6
    error = np.abs(got - (a + b))[reachable]
    assert np.all(error <= 2 * ulp * np.pi + 4 * ulp * (a + b)[reachable])
    small = (a + b)[reachable] < 0.02
    assert np.all(error[small] <= 4 * ulp * (a + b)[reachable][small])  # relative, at shallow contact
