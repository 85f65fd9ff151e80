"""The kernel-only forms (``kernels/physics/sampled_laws.py``) on every backend, each against the analytic law it is
a form of (or that law's integral, or its numerical average over a run of depth), within the backend's float
precision; and the split itself: ``physics/laws.py`` holds mirrors only, each with an analytic twin of the same
name and arguments, and the forms none.

Inputs are rounded to the backend's precision first (as in ``test_kernel_laws.py``); references are float64.
(No ``from __future__ import annotations`` here: Warp and Taichi read the wrappers' annotations as types.)"""

import ast
import functools
import inspect
import types
import zlib
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

from terrasim.analytic import laws as analytic
from . import pointwise as shells
from .conftest import float_tolerance

ROOT = Path(__file__).resolve().parents[1]
RNG = np.random.default_rng(36)
COUNT = 257


@pytest.fixture(autouse=True)
def _draws_of_this_test(request):
    """Each test draws the same samples whatever ran before it in its worker (under xdist the order varies)."""
    seed = zlib.crc32(request.node.name.encode())
    RNG.bit_generator.state = np.random.default_rng([36, seed]).bit_generator.state


def _uniform(low, high, count=COUNT):
    return RNG.uniform(low, high, count)


def _log_uniform(low, high, count=COUNT):
    return np.exp(RNG.uniform(np.log(low), np.log(high), count))


def _soil(count=COUNT):
    """k, n, k_u, n_u of Table 1's magnitude."""
    return _uniform(1e6, 2e6, count), _uniform(0.4, 0.7, count), _uniform(1e6, 3e6, count), _uniform(0.15, 0.4, count)


def _rounded(backend, *arrays):
    return tuple(np.asarray(a, dtype=float).astype(backend.dtype).astype(float) for a in arrays)


def _rebound(sinkage_max, modulus, exponent, unloading_modulus, unloading_exponent):
    return analytic.recovery(analytic.pressure_loading(sinkage_max, modulus, exponent), unloading_modulus,
                             unloading_exponent)


@functools.cache
def _cell_wrappers(backend):
    """The two forms of more arguments than a pointwise shell maps (9 and 10), given the soil only: the memory's
    yield pressure, rebound and reloading work come from the kernel's own laws, as ``cell_column`` has them."""
    ops, laws = backend.ops, backend.laws

    @ops.func
    def excess_integral_of_soil(excess: float, sinkage_max: float, modulus: float, exponent: float,
                                unloading_modulus: float, unloading_exponent: float) -> float:
        pressure_yield = laws.pressure_loading(sinkage_max, modulus, exponent)
        rebound = laws.recovery(pressure_yield, unloading_modulus, unloading_exponent)
        return laws.excess_integral(excess, sinkage_max, pressure_yield, rebound,
                                    laws.rebound_work(rebound, unloading_modulus, unloading_exponent), modulus,
                                    exponent, unloading_modulus, unloading_exponent)

    @ops.func
    def mean_pressure_at_memory_of_soil(excess_a: float, excess_b: float, sinkage_max: float, modulus: float,
                                        exponent: float, unloading_modulus: float, unloading_exponent: float) -> float:
        pressure_yield = laws.pressure_loading(sinkage_max, modulus, exponent)
        rebound = laws.recovery(pressure_yield, unloading_modulus, unloading_exponent)
        return laws.mean_pressure_at_memory(excess_a, excess_b, sinkage_max, pressure_yield, rebound,
                                            laws.rebound_work(rebound, unloading_modulus, unloading_exponent),
                                            modulus, exponent, unloading_modulus, unloading_exponent)

    return {"excess_integral_of_soil": excess_integral_of_soil,
            "mean_pressure_at_memory_of_soil": mean_pressure_at_memory_of_soil}


def _evaluate(backend, monkeypatch, name, *arrays):
    """``name`` (a form of ``backend.laws``, or a wrapper above) elementwise through the backend's pointwise shell
    (``tests/pointwise.py``), registered with it for this test only."""
    wrappers = _cell_wrappers(backend)
    if name in wrappers:
        monkeypatch.setattr(backend, "laws", types.SimpleNamespace(**vars(backend.laws), **wrappers))
    monkeypatch.setitem(shells.LAWS, name, len(arrays))
    return shells.pointwise(backend, name, *arrays)


def _assert_close(got, expected, tolerance):
    np.testing.assert_allclose(got, expected, rtol=tolerance, atol=tolerance * np.max(np.abs(expected)))


def test_power_is_the_power_of_the_positive_part(backend, monkeypatch):
    """max(b, 0)^e as the analytic laws write it (NumPy's power: 0^0 = 1, 0^e = 0), negative bases and zeros
    included."""
    count = COUNT
    bases = np.concatenate([_uniform(-0.01, 0.1, count), np.zeros(8), -_log_uniform(1e-9, 1.0, 8)])
    exponents = np.concatenate([_uniform(0.0, 1.6, count), [0.0, 0.17, 0.5, 1.0, 1.6, 0.0, 2.0, 0.3],
                                _uniform(0.0, 1.6, 8)])
    bases, exponents = _rounded(backend, bases, exponents)
    got = _evaluate(backend, monkeypatch, "power", bases, exponents)
    _assert_close(got, np.power(np.maximum(bases, 0.0), exponents), float_tolerance(backend))


def test_power_leaves_warps_tape_finite_out_of_contact(backend):
    """Why ``power`` exists: Warp's adjoint of pow at a base of 0 is a NaN or inf; ``power``'s is 0 there (a cell
    out of contact adds nothing to a gradient), and d/db = e b^(e-1), d/de = b^e ln b where b > 0."""
    if backend.name != "warp":
        pytest.skip("Warp's tape")
    import warp as wp

    power = backend.laws.power

    @wp.kernel
    def evaluate(bases: wp.array(dtype=float), exponents: wp.array(dtype=float), out: wp.array(dtype=float)):
        k = wp.tid()
        out[k] = power(bases[k], exponents[k])

    b = np.array([0.0, 0.0, 0.0, -0.01, 0.01, 0.02, 0.05], dtype=np.float32)
    e = np.array([0.17, 0.5, 1.3, 0.7, 0.5, 1.3, 0.17], dtype=np.float32)
    bases, exponents = (wp.array(a, dtype=float, device=backend.device, requires_grad=True) for a in (b, e))
    out = wp.zeros(len(b), dtype=float, device=backend.device, requires_grad=True)
    tape = wp.Tape()
    with tape:
        wp.launch(evaluate, dim=len(b), inputs=[bases, exponents], outputs=[out], device=backend.device)
    tape.backward(grads={out: wp.ones(len(b), dtype=float, device=backend.device)})
    d_base, d_exponent = bases.grad.numpy(), exponents.grad.numpy()
    b64, e64 = b.astype(float), e.astype(float)
    inside = b64 > 0.0
    expected_base = np.where(inside, e64 * np.power(np.where(inside, b64, 1.0), e64 - 1.0), 0.0)
    expected_exponent = np.where(inside, np.power(np.where(inside, b64, 1.0), e64) * np.log(np.where(inside, b64, 1.0)),
                                 0.0)
    assert np.all(np.isfinite(d_base)) and np.all(np.isfinite(d_exponent)), (d_base, d_exponent)
    np.testing.assert_allclose(d_base, expected_base, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(d_exponent, expected_exponent, rtol=1e-5, atol=1e-6)


def _excess_depths(sinkage_max, rebound, count=COUNT):
    """Excess depths e = z - z_max: a third near the rebounded surface e = -u (above and below it), a third near
    the memory e = 0, a third anywhere from 1 cm above to 2 cm below it."""
    sign = RNG.choice([-1.0, 1.0], count)
    near_surface = -rebound + rebound * sign * _log_uniform(1e-3, 1.0, count)
    near_memory = sign * _log_uniform(1e-9, 1e-3, count) * np.maximum(sinkage_max, 1e-3)
    anywhere = _uniform(-0.01, 0.02, count)
    pick = np.arange(count) % 3
    return np.where(pick == 0, near_surface, np.where(pick == 1, near_memory, anywhere))


def _excess_of(backend, sinkage_max, wanted):
    """Excess depths near ``wanted`` that are exact differences z - z_max of depths in the backend's precision, as
    the kernels' are (so the float64 reference, which takes z, meets the same e: z_max + e - z_max is e)."""
    (depth,) = _rounded(backend, sinkage_max + wanted)
    (excess,) = _rounded(backend, depth - sinkage_max)
    return excess


def test_excess_pressure_is_the_pressure_law(backend, monkeypatch):
    """``excess_pressure`` (e, z_max, u, k, n, k_u, n_u) is ``analytic.laws.pressure`` at z = z_max + e: on the
    reloading curve near the rebounded surface, across the memory, and past it (virgin soil, z_max = 0, included).
    Points nearer the rebounded surface than 1e-3 u are left out: there the float32 rounding of u itself (an input
    here) decides on which side of the surface a point lies."""
    sinkage_max = np.where(np.arange(COUNT) % 8 == 0, 0.0, _uniform(1e-3, 0.05))
    soil = _soil()
    sinkage_max, *soil = _rounded(backend, sinkage_max, *soil)
    rebound = _rebound(sinkage_max, *soil)
    excess = _excess_of(backend, sinkage_max, _excess_depths(sinkage_max, rebound))
    keep = np.abs(excess + rebound) >= 1e-3 * rebound
    assert keep.sum() > 0.9 * COUNT
    sinkage_max, excess, rebound, soil = sinkage_max[keep], excess[keep], rebound[keep], [c[keep] for c in soil]
    (rebound_given,) = _rounded(backend, rebound)
    got = _evaluate(backend, monkeypatch, "excess_pressure", excess, sinkage_max, rebound_given, *soil)
    _assert_close(got, analytic.pressure(sinkage_max + excess, sinkage_max, *soil), float_tolerance(backend))


def test_slippage_swept_is_the_slippage_law(backend, monkeypatch):
    """``slippage_swept`` (theta_f - theta, sin theta_f, sin theta, kappa, R) is eqs 10, 13's slippage of the two
    angles (``analytic.laws.slippage``), driven and braked, ahead of bottom dead centre and behind it."""
    entry = _uniform(0.1, 0.7)
    angle = entry - _uniform(0.0, 1.0) * (entry + 0.3)
    kappa, radius = _uniform(0.6, 1.6), _uniform(0.1, 0.5)
    inputs = _rounded(backend, entry - angle, np.sin(entry), np.sin(angle), kappa, radius)
    got = _evaluate(backend, monkeypatch, "slippage_swept", *inputs)
    _assert_close(got, analytic.slippage(angle, entry, kappa, radius), float_tolerance(backend))


# the series' first neglected term, n (n-1) (n-2) r^3 / 24, relative: below 1.6e-8 at r = 1e-2 for n in [0.4, 0.7]
SERIES_TRUNCATION = 2e-8


def test_virgin_series_is_eq19s_work_just_past_the_memory(backend, monkeypatch):
    """``virgin_series`` (k z_max^n, e, z_max, n), where ``virgin_work`` takes it (e/z_max below 1e-2), is eq 19's
    k int_{z_max}^{z_max+e} z^n dz, here in closed form without cancellation: k z_max^(n+1) expm1((n+1)
    log1p(e/z_max)) / (n+1); within float precision or the series' truncation, whichever is larger."""
    sinkage_max, ratio = _uniform(1e-3, 0.05), _log_uniform(1e-9, 1e-2)
    modulus, exponent, _, _ = _soil()
    sinkage_max, modulus, exponent = _rounded(backend, sinkage_max, modulus, exponent)
    excess, pressure_yield = _rounded(backend, ratio * sinkage_max, modulus * sinkage_max**exponent)
    got = _evaluate(backend, monkeypatch, "virgin_series", pressure_yield, excess, sinkage_max, exponent)
    exact = modulus * sinkage_max ** (exponent + 1.0) * np.expm1((exponent + 1.0) * np.log1p(excess / sinkage_max)) \
        / (exponent + 1.0)
    np.testing.assert_allclose(got, exact, rtol=max(float_tolerance(backend), SERIES_TRUNCATION))


def test_rebound_work_is_the_pressure_integral_up_to_the_memory(backend, monkeypatch):
    """``rebound_work`` (u, k_u, n_u) of a memory z_max is ``analytic.laws.pressure_integral`` at z = z_max: the
    reloading curve's integral from the rebounded surface to the memory."""
    sinkage_max = _uniform(0.0, 0.05)
    soil = _soil()
    sinkage_max, *soil = _rounded(backend, sinkage_max, *soil)
    (rebound,) = _rounded(backend, _rebound(sinkage_max, *soil))
    got = _evaluate(backend, monkeypatch, "rebound_work", rebound, soil[2], soil[3])
    _assert_close(got, analytic.pressure_integral(sinkage_max, sinkage_max, *soil), float_tolerance(backend))


def test_excess_integral_is_the_pressure_integral(backend, monkeypatch):
    """``excess_integral`` at e, with the memory's yield pressure, rebound and reloading work as a cell has them,
    is ``analytic.laws.pressure_integral`` at z = z_max + e, on both branches and across the series' switch."""
    sinkage_max = np.where(np.arange(COUNT) % 8 == 0, 0.0, _uniform(1e-3, 0.05))
    soil = _soil()
    sinkage_max, *soil = _rounded(backend, sinkage_max, *soil)
    excess = _excess_of(backend, sinkage_max, _excess_depths(sinkage_max, _rebound(sinkage_max, *soil)))
    got = _evaluate(backend, monkeypatch, "excess_integral_of_soil", excess, sinkage_max, *soil)
    _assert_close(got, analytic.pressure_integral(sinkage_max + excess, sinkage_max, *soil),
                  max(float_tolerance(backend), SERIES_TRUNCATION))


# the midpoint value of a run below MEAN_PRESSURE_MIN_SPAN of its distance errs by ~(span/distance)^2 / 24 relative
MIDPOINT_TRUNCATION = 1e-6


def test_mean_pressure_at_memory_is_the_average_of_the_pressure_law(backend, monkeypatch):
    """``mean_pressure_at_memory`` over a linear run of depth between excess depths e_a and e_b equals the average
    of ``analytic.laws.pressure`` over it by adaptive quadrature: runs across the memory and the rebounded surface,
    short ones (the midpoint branch) and long ones, either way round, within float32 (or, in float64, the midpoint
    branch's own error)."""
    count = 48
    sinkage_max = _uniform(1e-3, 0.05, count)
    soil = _soil(count)
    sinkage_max, *soil = _rounded(backend, sinkage_max, *soil)
    rebound = _rebound(sinkage_max, *soil)
    start = _excess_depths(sinkage_max, rebound, count)
    span = RNG.choice([-1.0, 1.0], count) * _log_uniform(1e-7, 2e-2, count)
    excess_a, excess_b = (_excess_of(backend, sinkage_max, wanted) for wanted in (start, start + span))
    got = _evaluate(backend, monkeypatch, "mean_pressure_at_memory_of_soil", excess_a, excess_b, sinkage_max, *soil)
    average = np.empty(count)
    for k in range(count):
        low, high = sorted((excess_a[k], excess_b[k]))
        kinks = [e for e in (0.0, -rebound[k]) if low < e < high]  # where the law's slope jumps

        def law(e, memory=sinkage_max[k], constants=tuple(c[k] for c in soil)):
            return analytic.pressure(memory + e, memory, *constants)

        average[k] = law(0.5 * (low + high)) if high == low else quad(
            law, low, high, points=kinks or None, limit=200, epsabs=0.0, epsrel=1e-10)[0] / (high - low)
    _assert_close(got, average, max(float_tolerance(backend), MIDPOINT_TRUNCATION))


CHECKED_FORMS = {"power", "excess_pressure", "slippage_swept", "virgin_series", "rebound_work", "excess_integral",
                 "mean_pressure_at_memory"}


def _functions_made_by(path: Path, maker: str) -> dict[str, list[str]]:
    """The functions ``maker`` of ``path`` defines, with their argument names (read from the source)."""
    tree = ast.parse(path.read_text())
    made = next(node for node in tree.body if isinstance(node, ast.FunctionDef) and node.name == maker)
    return {node.name: [a.arg for a in node.args.args] for node in made.body if isinstance(node, ast.FunctionDef)}


def test_every_kernel_only_form_is_checked_here():
    from terrasim.kernels.physics.sampled_laws import make_sampled_laws

    assert set(_functions_made_by(ROOT / "kernels" / "physics" / "sampled_laws.py", "make_sampled_laws")) \
        == CHECKED_FORMS
    assert set(vars(make_sampled_laws(types.SimpleNamespace(func=lambda f: f)))) == CHECKED_FORMS


def test_laws_holds_mirrors_only_and_the_forms_none():
    """What ``physics/laws.py``'s docstring says: each function it defines has an analytic twin of the same name
    and argument names; each kernel-only form has none (one that has a twin belongs in laws.py)."""
    mirrors = _functions_made_by(ROOT / "kernels" / "physics" / "laws.py", "make_laws")
    twins = {name: list(inspect.signature(function).parameters)
             for name, function in inspect.getmembers(analytic, inspect.isfunction)}
    assert {name: arguments for name, arguments in mirrors.items() if twins.get(name) != arguments} == {}
    assert CHECKED_FORMS & set(twins) == set()


def test_make_laws_hands_the_shells_the_forms_and_the_mirrors():
    """One namespace for the shells and ``wheel_contact``: every form and every mirror, the forms the very ones
    the mirrors are built on."""
    from terrasim.kernels.backends.numpy_backend import OPS
    from terrasim.kernels.physics.laws import make_laws

    laws = make_laws(OPS)
    mirrors = set(_functions_made_by(ROOT / "kernels" / "physics" / "laws.py", "make_laws"))
    assert set(vars(laws)) == mirrors | CHECKED_FORMS
    assert mirrors >= set(shells.LAWS) - set(shells.RESULTANTS)
