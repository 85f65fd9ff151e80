"""The wheel's reported quantities are written once (``analytic.wheel_outputs``) and its entry angle once
(``analytic.resultants.entry_angle``): their limiting cases, and that the analytic and the grid wheel both report
through them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from terrasim.analytic import WheelOptions, resultants, solve_wheel, wheel_outputs
from terrasim.analytic.contact import ContactIntegrals
from terrasim.kernels import flat_patch_wheel, get_backend

from .conftest import PAPER_WHEEL_LOAD

RADIUS = 0.15


def test_entry_angle_at_its_limits():
    """theta_f = arccos(1 - s0/R): 0 without sinkage, pi/2 at s0 = R; a negative sinkage (nothing touches) gives 0,
    one past R stays at pi/2, NaN stays NaN."""
    sinkage = np.array([0.0, RADIUS, -0.01, 1.5 * RADIUS, 3.0 * RADIUS, np.nan])
    angle = resultants.entry_angle(sinkage, RADIUS)
    assert angle[0] == 0.0 and angle[2] == 0.0
    assert angle[1] == pytest.approx(math.pi / 2, abs=1e-15)
    assert angle[3] == angle[1] and angle[4] == angle[1]
    assert np.isnan(angle[5])


def test_entry_angle_puts_the_rim_on_the_surface():
    """Between the limits the rim at theta_f lies at the surface met: R (1 - cos theta_f) = s0 (docs/model.md §5.1),
    and the angle grows with the sinkage."""
    sinkage = np.linspace(1e-4, RADIUS, 50)
    angle = resultants.entry_angle(sinkage, RADIUS)
    np.testing.assert_allclose(RADIUS * (1.0 - np.cos(angle)), sinkage, rtol=1e-12)
    assert np.all(np.diff(angle) > 0.0)


def test_exit_angle_at_its_limits():
    """theta_r = arccos(1 - u/R): 0 without rebound, pi/2 at u = R."""
    angle = resultants.exit_angle(np.array([0.0, RADIUS]), RADIUS)
    assert angle[0] == 0.0 and angle[1] == pytest.approx(math.pi / 2, abs=1e-15)


def _integrals(count, value=0.0):
    return ContactIntegrals(*(np.full(count, value) for _ in range(5)))


def test_a_wheel_that_touches_nothing_carries_nothing(front_soil, paper_wheel):
    """Zero sinkage and no stress: theta_f = theta_r = 0, no slip sinkage, T = -L, and the balance is short by
    the whole load under every reading (docs/model.md §5.9)."""
    load = np.array([1000.0, 2000.0])
    for balance in ("paper", "exact", "normal"):
        values = wheel_outputs.quantities(
            np.zeros(2), _integrals(2), compaction_resistance=np.zeros(2), pressure_max=np.zeros(2),
            slip=np.array([0.2, -0.2]), load=load, soil=front_soil, radius=paper_wheel.radius,
            bekker_width=paper_wheel.width, options=WheelOptions(vertical_balance=balance))
        assert set(values) == set(wheel_outputs.QUANTITIES)  # no status asked, none given
        for name in ("entry_angle", "exit_angle", "recovery", "sinkage_slip", "sinkage", "torque", "effective_force"):
            np.testing.assert_array_equal(values[name], 0.0, err_msg=name)
        np.testing.assert_array_equal(values["vertical_residual"], -load)


def test_points_outside_the_model_are_flagged_and_masked(front_soil, paper_wheel):
    """With the solve's status given: a sinkage reaching R is ``sinkage-exceeds-radius``, a rebound past the sinkage
    ``rebound-exceeds-sinkage``, a point the solve failed keeps its status; all three report NaN, the good one its
    numbers. Without a status the same numbers come back unmasked (what the gradients differentiate)."""
    radius = paper_wheel.radius
    k_u = front_soil.unloading_modulus(paper_wheel.width)
    rebound_of = lambda pressure: (pressure / k_u) ** (1.0 / front_soil.n_unload)  # noqa: E731 - docs/model.md §5.3
    sinkage = np.array([0.02, radius, 1e-8, 0.02])
    pressure = np.array([1e5, 1e5, 1e5, 1e5])
    assert 1e-8 < rebound_of(1e5) < 0.02  # the third point rebounds past its sinkage only
    arguments = dict(compaction_resistance=np.full(4, 10.0), pressure_max=pressure, slip=np.full(4, 0.1),
                     load=np.full(4, 1000.0), soil=front_soil, radius=radius, bekker_width=paper_wheel.width,
                     options=WheelOptions())
    status = np.array(["ok", "ok", "ok", "no-convergence"], dtype=object)
    reported = wheel_outputs.quantities(sinkage, _integrals(4, 500.0), status=status, **arguments)
    assert list(reported["status"]) == ["ok", "sinkage-exceeds-radius", "rebound-exceeds-sinkage", "no-convergence"]
    for name in wheel_outputs.QUANTITIES:
        assert np.isfinite(reported[name][0]) and np.all(np.isnan(reported[name][1:])), name
    plain = wheel_outputs.quantities(sinkage, _integrals(4, 500.0), **arguments)
    assert "status" not in plain
    for name in wheel_outputs.QUANTITIES:
        assert np.all(np.isfinite(plain[name])), name
        assert plain[name][0] == reported[name][0], name


SLIPS = np.array([0.2, -0.2])
LOADS = np.full(SLIPS.shape, PAPER_WHEEL_LOAD)
WHEELS = {  # each wheel's solve of the same two points (the grid at R/10: coarse, it need not match the analytic)
    "analytic": lambda soil, wheel: solve_wheel(soil, wheel, LOADS, SLIPS),
    "grid": lambda soil, wheel: flat_patch_wheel(get_backend("numpy"), soil, wheel, wheel.radius / 10).solve(LOADS,
                                                                                                             SLIPS),
}


@pytest.mark.parametrize("model", sorted(WHEELS))
def test_both_wheels_report_through_the_one_function(monkeypatch, front_soil, paper_wheel, model):
    """A change to ``wheel_outputs.quantities`` (here 1 N more effective force) reaches the analytic and the grid
    wheel alike, and nothing else they report moves."""
    before = WHEELS[model](front_soil, paper_wheel)
    assert np.all(before.status == "ok")
    original = wheel_outputs.quantities

    def one_newton_more(*args, **kwargs):
        values = original(*args, **kwargs)
        return {**values, "effective_force": values["effective_force"] + 1.0}

    monkeypatch.setattr(wheel_outputs, "quantities", one_newton_more)
    after = WHEELS[model](front_soil, paper_wheel)
    np.testing.assert_allclose(after.effective_force - before.effective_force, 1.0, rtol=1e-9)
    np.testing.assert_array_equal(after.sinkage, before.sinkage)
    np.testing.assert_array_equal(after.torque, before.torque)


@pytest.mark.parametrize("model", sorted(WHEELS))
def test_both_wheels_report_the_one_entry_angle(monkeypatch, front_soil, paper_wheel, model):
    """The theta_f each wheel reports is one that ``resultants.entry_angle`` returned during its solve: marked by a
    shift of 1e-7 rad, it shows in the report (an angle worked out anywhere else would lack it)."""
    original = resultants.entry_angle
    returned = []

    def marked(sinkage, radius):
        returned.append(original(sinkage, radius) + 1e-7)
        return returned[-1]

    monkeypatch.setattr(resultants, "entry_angle", marked)
    solution = WHEELS[model](front_soil, paper_wheel)
    assert np.all(solution.status == "ok") and np.all(solution.entry_angle > 0.0)
    assert any(np.array_equal(solution.entry_angle, angle) for angle in returned)
