"""A fixed tanh-sinh (double-exponential) rule for the contact integrals.

Why a fixed rule rather than ``scipy.integrate.quad``: the wheel's equilibrium is a root find whose residual is a
contact integral, evaluated for whole arrays of slips, loads and vehicles at once. A fixed rule keeps that residual a
smooth, deterministic, vectorised function of the sinkage (an adaptive rule would make it jitter), and tanh-sinh
converges exponentially even though the Bekker pressure has an unbounded derivative at the entry and exit points
(z^n with n < 1). With 39 nodes a segment the rule matches ``quad`` to ~1e-10 on these integrands, including the sharp
(a R ~ 40) onset of reverse traction
(``tests/test_analytic_quadrature.py`` checks it).

Nodes are given as fractions of the segment measured from its left and from its right end, each computed without
cancellation, so the integrand near an endpoint can use the exact distance to it.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Rule:
    """Nodes and weights on the unit interval [0, 1].

    Attributes:
        from_left: x, distance of each node from 0.
        from_right: 1 - x, distance of each node from 1 (accurate where x is close to 1).
        weight: quadrature weights; sum(weight * f(x)) approximates the integral of f over [0, 1].
    """

    from_left: np.ndarray
    from_right: np.ndarray
    weight: np.ndarray


def tanh_sinh_rule(step: float = 1.0 / 6.0, half_width: float = 3.2) -> Rule:
    """Tanh-sinh rule x = (1 + tanh(pi/2 sinh t)) / 2 sampled at t = k * step, |t| <= half_width."""
    count = int(round(half_width / step))
    t = step * np.arange(-count, count + 1, dtype=float)
    u = 0.5 * np.pi * np.sinh(t)
    from_left = 1.0 / (np.exp(-2.0 * u) + 1.0)
    from_right = 1.0 / (np.exp(2.0 * u) + 1.0)
    weight = 0.25 * step * np.pi * np.cosh(t) / np.cosh(u) ** 2
    return Rule(from_left=from_left, from_right=from_right, weight=weight)


DEFAULT_RULE = tanh_sinh_rule()
