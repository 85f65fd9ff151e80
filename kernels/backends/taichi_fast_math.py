"""Cheaper math for Taichi's CUDA shell. Taichi compiles sqrt, exp, sin and its other unary functions on CUDA to calls
of libdevice's accurate functions (``__nv_sqrtf``, ``__nv_expf``, ``__nv_sinf``...) whatever ``fast_math`` says, and
its pow runs as slowly; Warp's fast math takes CUDA's intrinsics (``__powf``: two special-function instructions). So
the CUDA shell builds the costly ones from cheaper parts, each within a few float32 roundings of the float64 value
where the physics uses it (``tests/test_taichi_fast_math.py``; what they gained: ``docs/performance.md``):

- ``pow``: exp(y log x). ``sampled_laws.power`` takes pow of max(base, 1e-30) only, so the base is always positive.
- ``sqrt``: x rsqrt(x), rsqrt being libdevice's one approximate instruction; 0 stays 0 and a negative rounding
  error gives 0 (libdevice: NaN). Below 1e-30 (m^2, where the rim's arguments are about R^2) it gives x 1e15, within
  1e-15 of the root.
- ``sin`` (opt-in: it ran slower than the default in wall time): whole turns off, folded into [-pi/2, pi/2] by
  sin(pi - x) = sin(x), then the odd Taylor series to x^11 (within 6e-8 there): no reduction for huge angles, which
  the rim never has.

The schedule's ``fast_math`` names the ones taken (``TaichiSchedule``: by default pow and sqrt; none for libdevice
throughout). Measured in ``docs/performance.md``.
"""

import math

import taichi as ti

from terrasim.kernels.schedule import TAICHI_FAST_FUNCTIONS

_PI, _HALF_PI, _TURN, _INVERSE_TURN = math.pi, 0.5 * math.pi, 2.0 * math.pi, 0.5 / math.pi
# -1/3!, 1/5!, ... -1/11!: sin x = x + x^3 (S3 + x^2 (S5 + ...))
_S3, _S5, _S7, _S9, _S11 = ((-1.0) ** k / math.factorial(2 * k + 1) for k in range(1, 6))


def fast_ops(names) -> dict:
    """The ``ops`` entries for ``names``."""
    return {name: FAST_FUNCTIONS[name] for name in names}


@ti.func
def _pow(base, exponent):
    return ti.exp(exponent * ti.log(base))


@ti.func
def _sqrt(value):
    clipped = ti.max(value, 0.0)
    return clipped * ti.rsqrt(ti.max(clipped, 1e-30))


@ti.func
def _sine(angle):
    x = angle - ti.floor(angle * _INVERSE_TURN + 0.5) * _TURN
    x = ti.select(x > _HALF_PI, _PI - x, ti.select(x < -_HALF_PI, -_PI - x, x))
    square = x * x
    return x + x * square * ((((_S11 * square + _S9) * square + _S7) * square + _S5) * square + _S3)


FAST_FUNCTIONS = {"pow": _pow, "sqrt": _sqrt, "sin": _sine}
assert set(FAST_FUNCTIONS) == set(TAICHI_FAST_FUNCTIONS), "the schedule validates fast_math against these names"
