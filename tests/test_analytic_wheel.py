"""Verification of the analytic Muro wheel: force balance, limiting cases, the shear laws' bounds and continuity.

Each test states its tolerance and why. The references are closed forms, SciPy's adaptive quadrature (independent of
our fixed tanh-sinh rule) and the paper's qualitative claims for a single wheel.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate

from terrasim.analytic import WheelOptions, solve_towed_wheel, solve_wheel
from terrasim.analytic import contact, laws

from .conftest import PAPER_WHEEL_LOAD

SLIPS = np.array([0.0, 0.05, 0.1, 0.2, 0.3, 0.4])
SKIDS = np.array([-0.02, -0.05, -0.1, -0.2, -0.3, -0.4])


def _quad(function, low, high, breaks=()):
    """Adaptive quadrature to 1e-12, split at the laws' branch points."""
    points = sorted({low, high, *[b for b in breaks if low < b < high]})
    return sum(integrate.quad(function, a, b, epsabs=0.0, epsrel=1e-12, limit=400)[0] for a, b in zip(points, points[1:]))


@pytest.mark.parametrize("slip", np.concatenate([SLIPS, SKIDS]))
def test_vertical_balance_holds_against_independent_quadrature(front_soil, paper_wheel, slip):
    """Re-integrate sigma cos(theta) with scipy.quad at the solved sinkage: W - (Q/R) sin(theta_e) within 1e-6 of W.

    Tolerance 1e-6 relative: the root is converged to machine precision, and our quadrature agrees with quad to
    ~1e-10, so anything above 1e-6 would be a wrong integrand or a wrong root.
    """
    solution = solve_wheel(front_soil, paper_wheel, PAPER_WHEEL_LOAD, slip)
    assert solution.status == "ok"
    state = contact.contact_state(solution.sinkage_static, laws.travel_ratio(slip), front_soil, paper_wheel)

    def stress(angle):
        return contact.stresses_at(np.array([[angle]])[0], state, front_soil, paper_wheel)

    breaks = (0.0, float(state.peak_angle), float(state.reverse_angle))
    low, high = -float(state.exit_angle), float(state.entry_angle)
    scale = paper_wheel.width * paper_wheel.radius
    vertical = scale * _quad(lambda a: stress(a).pressure[0] * np.cos(a), low, high, breaks)
    torque = scale * paper_wheel.radius * _quad(lambda a: stress(a).shear[0], low, high, breaks)
    np.testing.assert_allclose(torque, solution.torque, rtol=1e-8, atol=1e-9)
    expected = PAPER_WHEEL_LOAD - solution.driving_force * np.sin(solution.force_angle)
    np.testing.assert_allclose(vertical, expected, rtol=1e-6)


@pytest.mark.parametrize("balance", ["exact", "normal"])
def test_alternative_vertical_balances_hold(front_soil, paper_wheel, balance):
    """The other readings of the vertical balance (docs/model.md §5.9) are solved to the same 1e-6 of W."""
    options = WheelOptions(vertical_balance=balance)
    solution = solve_wheel(front_soil, paper_wheel, PAPER_WHEEL_LOAD, np.concatenate([SLIPS, SKIDS]), options)
    assert np.all(solution.ok)
    assert np.max(np.abs(solution.vertical_residual)) < 1e-6 * PAPER_WHEEL_LOAD


def test_towed_wheel_has_no_torque(front_soil, paper_wheel):
    """At the towed skid |Q| < 1e-6 of the driven torque scale (Q at 40 % slip), the paper's pure rolling state."""
    driven = solve_wheel(front_soil, paper_wheel, PAPER_WHEEL_LOAD, 0.4)
    towed = solve_towed_wheel(front_soil, paper_wheel, np.array([PAPER_WHEEL_LOAD]))
    assert towed.status[0] == "ok"
    assert abs(towed.torque[0]) < 1e-6 * abs(driven.torque)
    # docs/model.md §5.11: the towed skid at 1.47 kN per wheel is about -5.5 %, inside the three-state regime.
    assert -0.08 < towed.slip[0] < -0.03
    assert 1.0 + towed.slip[0] > np.cos(towed.entry_angle[0])


def test_towed_skid_grows_with_load(front_soil, paper_wheel):
    """A heavier towed wheel sinks deeper and needs more skid to cancel its torque (docs/model.md §5.11)."""
    towed = solve_towed_wheel(front_soil, paper_wheel, np.array([1000.0, 1470.0, 2000.0]))
    assert np.all(np.diff(towed.slip) < 0.0)


@pytest.mark.parametrize("slip", np.concatenate([SLIPS, SKIDS, [-0.0543]]))
def test_shear_never_exceeds_mohr_coulomb_limit(front_soil, paper_wheel, slip):
    """|tau| <= m_c + m_f sigma at every angle (to 1e-9 relative rounding)."""
    stress = solve_wheel(front_soil, paper_wheel, PAPER_WHEEL_LOAD, slip).distribution(2001)
    limit = laws.shear_strength(stress.pressure, front_soil.cohesion, front_soil.friction)
    assert np.all(np.abs(stress.shear) <= limit * (1.0 + 1e-9) + 1e-9)


@pytest.mark.parametrize("slip", [0.2, -0.03, -0.0543, -0.1, -0.4])
def test_stresses_are_continuous_at_every_branch_point(front_soil, paper_wheel, slip):
    """sigma and tau agree on both sides of theta = 0, theta_p and theta_q to 1e-5 of sigma_m.

    A step of 1e-9 rad either side: the laws are continuous there by construction (continuity fixes u and j_q), so a
    jump would be a branch error. 1e-5 allows for the steep exit law (n_u = 0.174) over 2e-9 rad.
    """
    solution = solve_wheel(front_soil, paper_wheel, PAPER_WHEEL_LOAD, slip)
    state = contact.contact_state(solution.sinkage_static, laws.travel_ratio(slip), front_soil, paper_wheel)
    points = [0.0]
    if slip < 0:
        points += [float(state.peak_angle), float(state.reverse_angle)]
    scale = float(state.pressure_max)
    for point in points:
        if not (-state.exit_angle + 1e-6 < point < state.entry_angle - 1e-6):  # inner branch points only
            continue
        pair = contact.stresses_at(np.array([point - 1e-9, point + 1e-9]), state, front_soil, paper_wheel)
        assert abs(pair.pressure[1] - pair.pressure[0]) < 1e-5 * scale, point
        assert abs(pair.shear[1] - pair.shear[0]) < 1e-5 * scale, point


def test_three_shear_states_of_the_towed_wheel(front_soil, paper_wheel):
    """Conclusion 2: in pure rolling j has a positive peak and tau changes sign (traction, untraction, reverse)."""
    towed = solve_towed_wheel(front_soil, paper_wheel, np.array([PAPER_WHEEL_LOAD]))
    stress = towed.distribution(2001)
    assert stress.slippage.max() > 0.0
    assert stress.shear.max() > 0.0 and stress.shear.min() < 0.0


def test_sinkage_and_effective_force_rise_with_slip_up_to_the_peak(front_soil, paper_wheel):
    """Driving: T rises with slip up to its peak, and so does the reported sinkage (slip sinkage, Figs 9-11)."""
    slips = np.linspace(0.0, 0.4, 41)
    solution = solve_wheel(front_soil, paper_wheel, PAPER_WHEEL_LOAD, slips)
    peak = int(np.argmax(solution.effective_force))
    assert peak > 0
    assert np.all(np.diff(solution.effective_force[: peak + 1]) > 0.0)
    assert np.all(np.diff(solution.sinkage[: peak + 1]) > 0.0)


def test_braking_effort_is_negative_and_grows_with_skid(front_soil, paper_wheel):
    """Braking beyond the towed skid: Q < 0, T < 0 and |T| grows monotonically with |skid| (Fig 13)."""
    towed = solve_towed_wheel(front_soil, paper_wheel, np.array([PAPER_WHEEL_LOAD])).slip[0]
    skids = np.linspace(-0.4, towed - 0.01, 30)
    solution = solve_wheel(front_soil, paper_wheel, PAPER_WHEEL_LOAD, skids)
    assert np.all(solution.torque < 0.0)
    assert np.all(solution.effective_force < 0.0)
    assert np.all(np.diff(solution.effective_force) > 0.0)  # skids ascend towards the towed skid: |T| shrinks


def test_no_shear_strength_no_torque(front_soil, paper_wheel):
    """With m_c = m_f = 0 no shear develops: Q = 0 at every slip and skid, the towed wheel at zero skid."""
    frictionless = front_soil.replace(cohesion=0.0, friction=0.0)
    solution = solve_wheel(frictionless, paper_wheel, PAPER_WHEEL_LOAD, np.concatenate([SLIPS, SKIDS]))
    assert np.all(solution.torque == 0.0)
    np.testing.assert_allclose(solution.effective_force, -solution.compaction_resistance)
    assert solve_towed_wheel(frictionless, paper_wheel, np.array([PAPER_WHEEL_LOAD])).slip[0] == 0.0


def test_compaction_resistance_is_bekkers_closed_form(front_soil, paper_wheel):
    """L = B k s0^(n+1)/(n+1) (eq 19), and it equals the horizontal resultant of the front normal stress."""
    solution = solve_wheel(front_soil, paper_wheel, PAPER_WHEEL_LOAD, 0.1)
    k = front_soil.loading_modulus(paper_wheel.width)
    expected = paper_wheel.width * k * solution.sinkage_static ** (front_soil.n + 1) / (front_soil.n + 1)
    np.testing.assert_allclose(solution.compaction_resistance, expected, rtol=1e-12)
    state = contact.contact_state(solution.sinkage_static, laws.travel_ratio(0.1), front_soil, paper_wheel)
    horizontal = paper_wheel.width * paper_wheel.radius * _quad(
        lambda a: contact.stresses_at(np.array([[a]])[0], state, front_soil, paper_wheel).pressure[0] * np.sin(a),
        0.0, float(state.entry_angle))
    np.testing.assert_allclose(horizontal, expected, rtol=1e-9)


def test_static_sinkage_matches_bekker_rigid_wheel_limit(front_soil):
    """A large wheel on stiff-rebound soil: W = B k s^n sqrt(2 R s) B(1/2, n+1)/2 (Bekker, small angles, front only).

    With the rebound suppressed (a huge unloading modulus) the contact is the front part alone, and z = s - x^2/(2R)
    gives the closed form; its small-angle error is O(s/R) ~ 1e-3, hence rtol 3e-3.
    """
    from scipy.special import beta

    from terrasim.analytic import Wheel

    big = Wheel(radius=5.0, width=0.1)
    soil = front_soil.replace(friction=0.0, k_c_unload=0.0, k_phi_unload=1e15, n_unload=1.0)
    options = WheelOptions(vertical_balance="normal", slip_sinkage=False)
    solution = solve_wheel(soil, big, 1470.0, 0.0, options)
    s, n = solution.sinkage_static, soil.n
    closed_form = big.width * soil.loading_modulus(big.width) * s**n * np.sqrt(2 * big.radius * s) * beta(0.5, n + 1) / 2
    assert solution.exit_angle < 1e-4
    np.testing.assert_allclose(closed_form, 1470.0, rtol=3e-3)


def test_recovery_restores_continuity_at_bottom_dead_centre(front_soil, paper_wheel):
    """u is the rebound that makes the unloading curve meet sigma_m: k_u u^n_u = k s0^n (docs/model.md §5.3)."""
    solution = solve_wheel(front_soil, paper_wheel, PAPER_WHEEL_LOAD, 0.2)
    k_u = front_soil.unloading_modulus(paper_wheel.width)
    np.testing.assert_allclose(k_u * solution.recovery ** front_soil.n_unload, solution.pressure_max, rtol=1e-10)
    assert 0.0 < solution.recovery < 1e-4  # tens of micrometres: the steep unloading curve of dry sand


def test_vectorised_call_equals_pointwise_calls(front_soil, paper_wheel):
    """One call over a slip array gives the same numbers as one call per slip (to 1e-12)."""
    slips = np.concatenate([SLIPS, SKIDS])
    batch = solve_wheel(front_soil, paper_wheel, PAPER_WHEEL_LOAD, slips)
    for index, slip in enumerate(slips):
        single = solve_wheel(front_soil, paper_wheel, PAPER_WHEEL_LOAD, slip)
        np.testing.assert_allclose(single.torque, batch.torque[index], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(single.sinkage, batch.sinkage[index], rtol=1e-12)


def test_entry_angle_option_changes_only_the_force_angle(front_soil, paper_wheel):
    """The literal reading theta_e = theta_f (docs/model.md §5.8) gives a smaller effective force than the centroid."""
    centroid = solve_wheel(front_soil, paper_wheel, PAPER_WHEEL_LOAD, 0.2)
    entry = solve_wheel(front_soil, paper_wheel, PAPER_WHEEL_LOAD, 0.2, WheelOptions(force_angle="entry"))
    np.testing.assert_allclose(entry.force_angle, entry.entry_angle)
    assert entry.effective_force < centroid.effective_force
