"""Muro's laws against their closed forms, worked by hand here (the kernels' laws are held to these by
test_kernel_laws.py): the travel ratio of eqs 3/4 and 20/21, and the three shear states of eqs 11 and 14-17."""

from __future__ import annotations

import math

import numpy as np
import pytest

from terrasim.analytic import laws

STRENGTH = 1000.0  # tau_max [Pa]
RATE = 50.0  # a [1/m]
PEAK = 0.02  # j_p [m]: a j_p = 1
ONSET = PEAK - (1.0 - math.exp(-1.0)) / RATE  # j_q = j_p - (1 - exp(-a j_p)) / a = 7.3576e-3 m


@pytest.mark.parametrize("slip, kappa", [(0.0, 1.0), (0.2, 0.8), (0.5, 0.5), (-0.2, 1.25), (-0.5, 2.0)])
def test_travel_ratio_is_one_minus_slip_driving_and_one_over_one_plus_skid_braking(slip, kappa):
    # kappa = V / (R omega): driving i = 1 - kappa (eq 3), braking i_b = 1 / kappa - 1 (eq 20)
    assert float(laws.travel_ratio(slip)) == pytest.approx(kappa, rel=1e-15)


def test_reverse_onset_is_where_the_untraction_line_crosses_zero():
    assert float(laws.reverse_onset_slippage(PEAK, RATE)) == pytest.approx(7.357588823428847e-3, rel=1e-12)


@pytest.mark.parametrize("slippage, expected, state", [
    (0.03, STRENGTH * (1.0 - math.exp(-1.5)), "traction, eq 11 (j >= j_p)"),
    (PEAK, STRENGTH * (1.0 - math.exp(-1.0)), "traction at the peak"),
    (0.01, RATE * STRENGTH * (0.01 - ONSET), "untraction, eq 15 (j_q < j < j_p): 132.1 Pa"),
    (0.0, -STRENGTH * (1.0 - math.exp(RATE * (0.0 - ONSET))), "reverse traction, eq 16 (j <= j_q): -307.8 Pa"),
    (-0.05, -STRENGTH * (1.0 - math.exp(RATE * (-0.05 - ONSET))), "reverse traction, deep"),
])
def test_the_three_shear_states_have_their_closed_forms(slippage, expected, state):
    value = float(laws.shear_stress(slippage, PEAK, STRENGTH, RATE))
    assert value == pytest.approx(expected, rel=1e-12), state


def test_the_shear_law_and_its_slope_are_continuous_where_the_states_meet():
    """At j_p the untraction line meets the traction curve (in value); at j_q it meets the reverse curve in value
    and slope, the reverse curve's initial stiffness a tau_max (the reading U1 of docs/model.md §5.5)."""
    step = 1e-9
    for joint in (PEAK, ONSET):
        below = laws.shear_stress(np.array([joint - 2 * step, joint - step]), PEAK, STRENGTH, RATE)
        above = laws.shear_stress(np.array([joint + step, joint + 2 * step]), PEAK, STRENGTH, RATE)
        slope_below, slope_above = (below[1] - below[0]) / step, (above[1] - above[0]) / step
        assert abs(above[0] - below[1]) < 2.2 * STRENGTH * RATE * step  # no jump: at most the steepest slope's rise
        if joint == ONSET:  # the untraction line's slope on both sides of the onset
            assert slope_below == pytest.approx(RATE * STRENGTH, rel=1e-4)
            assert slope_above == pytest.approx(RATE * STRENGTH, rel=1e-4)
    assert float(laws.shear_stress(ONSET, PEAK, STRENGTH, RATE)) == pytest.approx(0.0, abs=1e-9)


def test_eq_17_a_skid_beyond_the_entry_is_the_reverse_state_from_zero():
    """Skid below cos theta_f - 1: the slippage is negative from the entry on, j_p = j_q = 0, reverse traction."""
    slippage = np.array([-0.001, -0.01, -0.1])
    expected = -STRENGTH * (1.0 - np.exp(RATE * slippage))
    np.testing.assert_allclose(laws.shear_stress(slippage, 0.0, STRENGTH, RATE), expected, rtol=1e-12)


def test_the_slip_of_a_wheels_speeds_inverts_the_travel_ratio():
    """eqs 3, 4 both ways: V = kappa(i) R omega gives back i, driving and braking, and a wheel rolling at V = R omega
    has none."""
    slips = np.array([-0.9, -0.5, -0.2, -1e-6, 0.0, 1e-6, 0.1, 0.4, 0.9])
    assert np.allclose(laws.slip_of_speeds(laws.travel_ratio(slips) * 0.47, 0.47), slips, rtol=1e-12, atol=1e-15)
    assert float(laws.slip_of_speeds(0.0707, 0.0707)) == 0.0
