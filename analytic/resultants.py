"""Wheel-level relations between a wheel's contact resultants and its forces (eqs 5, 12, 18; docs/model.md §5.6-5.9),
and the contact's end angles (§5.1).

They do not care how the resultants were integrated: the analytic wheel feeds them tanh-sinh quadratures of the
stress distribution, the grid wheel (``terrasim.kernels``) sums over cells. One definition serves both (and
``terrasim.kernels.physics.resultants`` mirrors them on the device).
"""

from __future__ import annotations

import numpy as np


def entry_angle(sinkage, radius):
    """theta_f = arccos(1 - s0/R), where the rim meets the surface (docs/model.md §5.1) [rad].

    ``sinkage`` is s0, the static sinkage below the surface the wheel meets [m], clipped to [0, R]: none (or a
    negative one: nothing touches) gives 0; R or more gives pi/2 (past R is outside the model, flagged
    ``sinkage-exceeds-radius``, but a root find on uneven ground passes there); NaN stays NaN.
    """
    return np.arccos(1.0 - np.clip(sinkage, 0.0, radius) / radius)


def exit_angle(recovery, radius):
    """theta_r = arccos(1 - u/R), where the rim leaves the rebounded surface behind bottom dead centre
    (docs/model.md §5.1) [rad]; u the recovery [m]. The cosine is clipped to [-1, 1] (a rebound past 2R gives pi)."""
    return np.arccos(np.clip(1.0 - recovery / radius, -1.0, 1.0))


def force_angle(reading: str, normal_vertical, normal_moment, normal_horizontal, entry_angle):
    """theta_e, where the wheel's forces act (docs/model.md §5.8) [rad].

    ``centroid``: sin(theta_e) = int(sigma cos sin) / int(sigma cos), the centroid of the vertical normal pressure;
    ``entry``: theta_e = theta_f (the text read literally); ``resultant``: the direction of the normal-stress
    resultant, tan(theta_e) = int(sigma sin) / int(sigma cos).
    """
    normal_vertical = np.asarray(normal_vertical, dtype=float)
    if reading == "centroid":
        ratio = np.divide(normal_moment, normal_vertical, out=np.zeros_like(normal_vertical), where=normal_vertical > 0.0)
        return np.arcsin(np.clip(ratio, -1.0, 1.0))
    if reading == "entry":
        return np.asarray(entry_angle, dtype=float)
    return np.arctan2(normal_horizontal, normal_vertical)


def vertical_residual(reading: str, normal_vertical, shear_vertical, driving_force, angle, load):
    """Vertical balance that fixes the sinkage (docs/model.md §5.9): reaction minus load [N].

    ``paper``: B R int(sigma cos) = W - (Q/R) sin(theta_e); ``exact``: B R int(sigma cos + tau sin) = W;
    ``normal``: B R int(sigma cos) = W.
    """
    if reading == "paper":
        return normal_vertical - (load - driving_force * np.sin(angle))
    if reading == "exact":
        return normal_vertical + shear_vertical - load
    return normal_vertical - load


def effective_force(driving_force, angle, compaction_resistance):
    """T = (Q/R) cos(theta_e) - L: eq 5 for one wheel, without the slope term W tan(beta) of the vehicle [N]."""
    return driving_force * np.cos(angle) - compaction_resistance
