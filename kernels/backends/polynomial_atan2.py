"""atan2 for the float32 device backends: a polynomial whose one division is the fast reciprocal.

The soil update takes one atan2 a cell (``wheel_contact.swept_angle``: the angle swept from the exit to the entry).
CUDA's ``atan2f`` divides in IEEE round-to-nearest even under fast math (a checked division with a slow path, then
the polynomial and the quadrant fix-ups): about 65 SASS instructions (sm_90, ``python -m benchmarks ptx``), a sixth
of the soil update's every-cell path. This one takes the octant's ratio by the division the backend compiles (fast
math: a reciprocal and a product), a degree-7 polynomial in its square and the same fix-ups.

The coefficients are a weighted least-squares fit of (atan(a) - a) / a^3 over a in [0, 1] (our own, refitted
until the relative error was level): evaluated in float32 by Horner's rule, atan(a) is within 1e-7 of itself
relative, about one float32 ulp; ``tests/test_kernel_laws.py`` checks it on every backend through ``swept_angle``,
whose sums over [0, 2 pi) take it through all four quadrants.
"""

import math

# (atan(a) - a) / a^3 = sum c_k (a^2)^k, k = 0..7, for a in [0, 1]
ATAN_COEFFICIENTS = (-0.33333152532577515, 0.19993790984153748, -0.14211396872997284, 0.10667802393436432,
                     -0.07556594908237457, 0.04326694831252098, -0.01640263944864273, 0.002929372014477849)


def make_atan2(func, where, absolute, minimum, maximum):
    """atan2(y, x) in (-pi, pi], compiled by ``func`` from the backend's math (its ``where``, ``abs``, ``min`` and
    ``max``); atan2(0, 0) is 0, and a negative zero y counts as positive (pi, not -pi, for x < 0)."""
    c0, c1, c2, c3, c4, c5, c6, c7 = ATAN_COEFFICIENTS
    half_pi, pi = 0.5 * math.pi, math.pi

    @func
    def polynomial_atan2(y: float, x: float) -> float:
        along, across = absolute(x), absolute(y)
        larger = maximum(along, across)
        ratio = minimum(along, across) / maximum(larger, 1e-37)  # the octant's ratio in [0, 1] (0 at the origin)
        square = ratio * ratio
        series = ((((((c7 * square + c6) * square + c5) * square + c4) * square + c3) * square + c2) * square
                  + c1) * square + c0
        angle = ratio + ratio * square * series
        angle = where(across > along, half_pi - angle, angle)
        angle = where(x < 0.0, pi - angle, angle)
        return where(y < 0.0, -angle, angle)

    return polynomial_atan2
