"""The fixed tanh-sinh rule against SciPy's adaptive quadrature on the contact integrands."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate

from terrasim.analytic import contact, laws


@pytest.mark.parametrize("sinkage", [0.002, 0.017, 0.05])
@pytest.mark.parametrize("slip", [0.0, 0.3, -0.05, -0.3])
def test_tanh_sinh_matches_adaptive_quadrature(front_soil, paper_wheel, sinkage, slip):
    """Vertical resultant and torque agree with scipy.quad (epsrel 1e-12) within 1e-9 relative."""
    state = contact.contact_state(np.array(sinkage), laws.travel_ratio(slip), front_soil, paper_wheel)
    totals = contact.integrate(state, front_soil, paper_wheel)
    stress = lambda a: contact.stresses_at(np.array([[a]])[0], state, front_soil, paper_wheel)  # noqa: E731
    points = sorted({-float(state.exit_angle), 0.0, float(np.clip(state.peak_angle, 0, state.entry_angle)),
                     float(state.reverse_angle), float(state.entry_angle)})
    points = [p for p in points if -state.exit_angle <= p <= state.entry_angle]
    quad = lambda f: sum(integrate.quad(f, a, b, epsabs=0, epsrel=1e-12, limit=400)[0]  # noqa: E731
                         for a, b in zip(points, points[1:]))
    scale = paper_wheel.width * paper_wheel.radius
    vertical = scale * quad(lambda a: stress(a).pressure[0] * np.cos(a))
    torque = scale * paper_wheel.radius * quad(lambda a: stress(a).shear[0])
    np.testing.assert_allclose(totals.normal_vertical, vertical, rtol=1e-9)
    np.testing.assert_allclose(totals.torque, torque, rtol=1e-9, atol=1e-9 * abs(vertical) * paper_wheel.radius)
