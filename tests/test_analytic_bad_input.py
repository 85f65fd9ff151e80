"""Bad input to the analytic wheel: a clear error naming the value, or a result that says what went wrong."""

from __future__ import annotations

import numpy as np
import pytest

from terrasim.analytic import solve_towed_wheel, solve_wheel
from terrasim.errors import InputError


@pytest.mark.parametrize("load", [-1.0, 0.0, np.nan, np.inf])
def test_non_positive_load_is_rejected(front_soil, paper_wheel, load):
    with pytest.raises(InputError, match="load"):
        solve_wheel(front_soil, paper_wheel, load, 0.1)


@pytest.mark.parametrize("slip", [1.0, 1.5, -1.0, -2.0])
def test_slip_outside_its_range_is_rejected(front_soil, paper_wheel, slip):
    with pytest.raises(InputError, match=r"slip .*\[0, 1\).*\(-1, 0\]"):
        solve_wheel(front_soil, paper_wheel, 1470.0, slip)


def test_load_beyond_the_radius_is_a_status_not_a_nan_surprise(front_soil, paper_wheel):
    """A load the soil cannot carry within R: status says so, numbers are NaN only there, the rest are solved."""
    solution = solve_wheel(front_soil, paper_wheel, np.array([1470.0, 1e6]), 0.1)
    assert list(solution.status) == ["ok", "sinkage-exceeds-radius"]
    assert np.isfinite(solution.sinkage[0]) and np.isnan(solution.sinkage[1])
    towed = solve_towed_wheel(front_soil, paper_wheel, np.array([1e6]))
    assert towed.status[0] == "sinkage-exceeds-radius"
