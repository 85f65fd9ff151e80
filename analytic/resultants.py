"""Wheel-level relations between a wheel's contact resultants and its forces (eqs 5, 12, 18; docs/model.md §5.6-5.9).

They do not care how the resultants were integrated: the analytic wheel feeds them tanh-sinh quadratures of the
stress distribution, the grid wheel (``terrasim.kernels``) sums over cells. One definition serves both.
"""

from __future__ import annotations

import numpy as np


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
