"""Wheel-level relations on the device: the mirror of ``terrasim.analytic.resultants`` for a wheel solve that never
leaves the GPU (one bisection step per world reads its reduced contributions and moves its bracket).

``tests/test_kernel_laws.py::test_kernel_law_matches_analytic_law`` checks these (its ``entry_angle``,
``force_angle`` and ``vertical_residual`` cases) against the analytic relations on every backend.
"""

import types

from terrasim.kernels import layout as L

# Readings, as integers on the device (the order of ``terrasim.analytic.WheelOptions``' choices).
FORCE_ANGLE_CODES = {"centroid": 0, "entry": 1, "resultant": 2}
BALANCE_CODES = {"paper": 0, "exact": 1, "normal": 2}


def make_resultants(ops) -> types.SimpleNamespace:

    @ops.func
    def entry_angle(entry_surface: float, axle_height: float, radius: float) -> float:
        """theta_f = acos(1 - s0/R) (docs/model.md §5.1), s0 the sinkage below the surface met (0 where nothing
        touches), clipped to [0, R]: ``analytic.resultants.entry_angle`` of the host's ``grid_wheel.met_surface``."""
        touched = ops.where(entry_surface > 0.5 * L.NO_SURFACE, 1.0, 0.0)
        sinkage = touched * ops.min(ops.max(entry_surface - (axle_height - radius), 0.0), radius)
        return ops.acos(1.0 - sinkage / radius)

    @ops.func
    def force_angle(code: int, normal_vertical: float, normal_moment: float, normal_horizontal: float,
                    entry: float) -> float:
        """theta_e: centroid (0), entry (1) or resultant direction (2) (analytic.resultants.force_angle)."""
        ratio = ops.where(normal_vertical > 0.0, normal_moment / ops.max(normal_vertical, 1e-30), 0.0)
        centroid = ops.asin(ops.min(ops.max(ratio, -1.0), 1.0))
        resultant = ops.atan2(normal_horizontal, ops.max(normal_vertical, 1e-30))
        return ops.where(code == 0, centroid, ops.where(code == 1, entry, resultant))

    @ops.func
    def vertical_residual(code: int, normal_vertical: float, shear_vertical: float, driving_force: float,
                          angle: float, load: float) -> float:
        """paper (0), exact (1) or normal (2) vertical balance (analytic.resultants.vertical_residual)."""
        paper = normal_vertical - (load - driving_force * ops.sin(angle))
        exact = normal_vertical + shear_vertical - load
        normal = normal_vertical - load
        return ops.where(code == 0, paper, ops.where(code == 1, exact, normal))

    return types.SimpleNamespace(entry_angle=entry_angle, force_angle=force_angle, vertical_residual=vertical_residual)
