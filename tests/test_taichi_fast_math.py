"""Taichi's CUDA shell replaces libdevice's pow, sqrt and sin (``kernels/backends/taichi_fast_math.py``): each must
stay within a few float32 roundings of the float64 value over the domain the physics gives it. Run on the device Taichi
was started on (the CPU in CI, the GPU where taichi-cuda is selected, where rsqrt is CUDA's approximate instruction)."""

import numpy as np
import pytest

FLOAT32_EPSILON = float(np.finfo(np.float32).eps)  # 1.19e-7


def _taichi(backend):
    if backend.name != "taichi":
        pytest.skip("Taichi's own functions")
    from terrasim.kernels.backends import taichi_fast_math

    return taichi_fast_math


def _apply(backend, function, *arguments):
    """``function`` of float32 ``arguments``, element by element, in a Taichi kernel on the backend's device."""
    import taichi as ti

    inputs = [backend.from_numpy(np.asarray(a, dtype=np.float32)) for a in arguments]
    out = backend.from_numpy(np.zeros(len(arguments[0]), dtype=np.float32))
    array = ti.types.ndarray(dtype=ti.f32, ndim=1)
    if len(inputs) == 1:
        @ti.kernel
        def unary(a: array, result: array):
            for i in a:
                result[i] = function(a[i])

        unary(*inputs, out)
    else:
        @ti.kernel
        def binary(a: array, b: array, result: array):
            for i in a:
                result[i] = function(a[i], b[i])

        binary(*inputs, out)
    backend.synchronize()
    return out.to_numpy().astype(float)


def test_fast_pow_is_float32_accurate_over_the_bases_and_exponents_of_the_soil_laws(backend):
    fast = _taichi(backend)
    rng = np.random.default_rng(34)
    # laws.power's bases: max(sinkage, 1e-30) (0 to 10 cm), pressure / modulus ratios, pressures (to 10 MPa); its
    # exponents n, 1/n_u
    base = np.concatenate([10.0 ** rng.uniform(-30, 7, 4000), rng.uniform(1e-4, 0.2, 4000)]).astype(np.float32)
    exponent = rng.uniform(0.1, 7.0, base.size).astype(np.float32)
    exact = np.power(base.astype(float), exponent.astype(float))
    kept = exact < 1e30  # within float32's range
    base, exponent, exact = base[kept], exponent[kept], exact[kept]
    result = _apply(backend, fast.FAST_FUNCTIONS["pow"], base, exponent)
    # exp(y log x) carries the rounding of y log x into the result: a relative error of eps per unit of |y log x|
    bound = 4 * FLOAT32_EPSILON * (2.0 + np.abs(exponent * np.log(base.astype(float))))
    tiny = exact < 1e-37  # the float32 result is then 0 or subnormal: compare absolutely
    assert np.all(np.abs(result - exact)[tiny] < 1e-37)
    assert np.all((np.abs(result - exact) / np.where(tiny, 1.0, exact))[~tiny] <= bound[~tiny])


def test_fast_sqrt_is_float32_accurate_keeps_zero_and_maps_a_negative_rounding_error_to_zero(backend):
    fast = _taichi(backend)
    value = np.concatenate([10.0 ** np.linspace(-30, 6, 3000), [0.0, -1e-12, -3.0]]).astype(np.float32)
    result = _apply(backend, fast.FAST_FUNCTIONS["sqrt"], value)
    exact = np.sqrt(np.maximum(value.astype(float), 0.0))
    positive = value > 0
    assert np.all(np.abs(result - exact)[positive] <= 3 * FLOAT32_EPSILON * exact[positive])
    assert np.all(result[~positive] == 0.0)


def test_fast_sine_is_float32_accurate_over_several_turns(backend):
    fast = _taichi(backend)
    angle = np.linspace(-20.0, 20.0, 40001).astype(np.float32)  # the rim's angles lie in (-pi, pi)
    result = _apply(backend, fast.FAST_FUNCTIONS["sin"], angle)
    exact = np.sin(angle.astype(float))
    # absolute: one rounding of a turn's worth of angle (the input's own) plus the series' 6e-8
    assert np.max(np.abs(result - exact)) <= 4 * FLOAT32_EPSILON * (1.0 + np.abs(angle).max() / np.pi)
    near = np.abs(angle) < np.pi
    assert np.max(np.abs(result - exact)[near]) <= 2 * FLOAT32_EPSILON


def test_cuda_shell_takes_the_fast_functions_and_the_cpu_shell_llvm_math(backend):
    # the laws, bodies, resultants and solve rounds are all built from backend.ops (Backend.laws and the rest)
    fast = _taichi(backend)
    from terrasim.kernels.backends import taichi_backend

    if backend.device == "cuda":
        chosen = backend.schedule.fast_math
        for name, function in fast.FAST_FUNCTIONS.items():
            assert (getattr(backend.ops, name) is function) == (name in chosen)
    else:
        assert backend.ops is taichi_backend.OPS
