"""Issue 9, property tests (hypothesis) over the documented input domain of the analytic wheel, the vehicle solver
and the grid kernels: every output finite or a flagged result with a reason; the same inputs give the same outputs;
the physics' sign and balance laws hold; grid and analytic agree within the stated tolerance where both apply.

The domain: soils whose constants lie within a factor of 4 of Table 1's (exponents within the ranges the paper's
plate tests give), loads of 0.1-6 kN per wheel, wheels of 0.1-0.8 m radius, slips in (-0.95, 0.95); vehicles of the
paper's layout with e in the stable range [-1/6, 1/6] on slopes 0-30 degrees. Example counts are bounded (``PROFILE``)
so the file runs in well under a minute on 2 cores.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from .conftest import hypothesis_profile

from terrasim.analytic import Wheel, WheelOptions, solve_towed_wheel, solve_wheel
from terrasim.scene import load_soil, load_vehicle
from terrasim.vehicle.equilibrium import VehicleSolver
from terrasim.vehicle.geometry import Layout
from terrasim.vehicle.wheel_model import AnalyticWheelModel

PROFILE = hypothesis_profile(150)
FLAGGED = {"ok", "sinkage-exceeds-radius", "rebound-exceeds-sinkage"}  # the analytic wheel's statuses (anything else is a defect)
VEHICLE_STATUSES = {"ok", "lift-off", "immobilised", "unstable", "no-equilibrium"}

factor = st.floats(0.25, 4.0)


@st.composite
def soils(draw):
    """A soil near one of Table 1's columns: moduli scaled by up to 4x, n in [0.3, 1.5] and the unloading
    exponent 0.15-0.7 of it (Table 1: 0.31 and 0.29), the unloading curve being the steeper one."""
    base = load_soil(draw(st.sampled_from(["front", "rear"])))
    n = draw(st.floats(0.3, 1.5))
    return base.replace(
        k_c=base.k_c * draw(factor), k_phi=base.k_phi * draw(factor), n=n,
        k_c_unload=base.k_c_unload * draw(factor), k_phi_unload=base.k_phi_unload * draw(factor),
        n_unload=n * draw(st.floats(0.15, 0.7)), cohesion=draw(st.sampled_from([0.0, 500.0, 3000.0])),
        friction=draw(st.floats(0.1, 1.2)), shear_rate=base.shear_rate * draw(factor),
        slip_sinkage_coefficient=base.slip_sinkage_coefficient * draw(st.floats(0.0, 2.0)),
    )


wheels = st.builds(Wheel, radius=st.floats(0.1, 0.8), width=st.floats(0.05, 0.6))
loads = st.floats(100.0, 6000.0)
slips = st.floats(-0.95, 0.95)
options = st.builds(WheelOptions, force_angle=st.sampled_from(["centroid", "entry", "resultant"]),
                    vertical_balance=st.sampled_from(["paper", "exact", "normal"]), slip_sinkage=st.booleans())

NUMBERS = ("sinkage", "sinkage_static", "recovery", "entry_angle", "exit_angle", "pressure_max", "torque",
           "compaction_resistance", "effective_force")


def _numbers(solution) -> np.ndarray:
    return np.array([np.asarray(getattr(solution, name), dtype=float).reshape(-1) for name in NUMBERS])


@PROFILE
@given(soil=soils(), wheel=wheels, load=loads, slip=slips, option=options)
def test_analytic_wheel_is_finite_or_flagged_and_balanced(soil, wheel, load, slip, option):
    solution = solve_wheel(soil, wheel, load, slip, option)
    status = str(np.asarray(solution.status).reshape(-1)[0])
    assert status in FLAGGED
    numbers = _numbers(solution)
    if status != "ok":
        assert np.all(np.isnan(numbers))  # a flagged point carries no numbers that could travel into a table
        return
    assert np.all(np.isfinite(numbers))
    sinkage = float(solution.sinkage)
    assert 0.0 < float(solution.sinkage_static) <= sinkage + 1e-15 < wheel.radius
    assert 0.0 <= float(solution.recovery) <= float(solution.sinkage_static)
    assert 0.0 <= float(solution.exit_angle) <= float(solution.entry_angle) <= math.pi / 2
    assert abs(float(solution.vertical_residual)) <= 1e-6 * load
    # Sign laws: a wheel at slip >= 0 needs a driving torque (Q >= 0); below the towed skid (where Q = 0) it brakes
    # (Q < 0), between the two it still drives (eqs 11-19: the shear's moment)
    torque = float(solution.torque)
    if slip >= 0.0:
        assert torque >= -1e-9 * load * wheel.radius
    else:
        towed = solve_towed_wheel(soil, wheel, load, option)
        if str(np.asarray(towed.status).reshape(-1)[0]) == "ok" and abs(slip - float(towed.slip)) > 1e-4:
            assert np.sign(torque) == np.sign(slip - float(towed.slip))
    again = solve_wheel(soil, wheel, load, slip, option)
    np.testing.assert_array_equal(numbers, _numbers(again))  # deterministic


@PROFILE
@given(soil=soils(), wheel=wheels, load=loads, more=st.floats(1.05, 2.0), slip=st.floats(0.0, 0.8))
def test_more_load_sinks_deeper(soil, wheel, load, more, slip):
    """A heavier load on the same wheel and soil never gives a shallower rut (the pressure-sinkage law is monotone)."""
    solution = solve_wheel(soil, wheel, np.array([load, load * more]), slip)
    if np.all(solution.status == "ok"):
        assert solution.sinkage_static[1] > solution.sinkage_static[0]
    # a soil that cannot carry the lighter load cannot carry the heavier one
    assert not (solution.status[0] == "sinkage-exceeds-radius" and solution.status[1] == "ok")


@hypothesis_profile(60)
@given(soil=soils(), wheel=wheels, load=loads)
def test_towed_wheel_has_no_torque(soil, wheel, load):
    """The towed wheel (pure rolling) is the skid where Q = 0: it skids, never slips, and its Q is ~0."""
    towed = solve_towed_wheel(soil, wheel, load)
    status = str(np.asarray(towed.status).reshape(-1)[0])
    assert status in FLAGGED | {"no-towed-equilibrium"}
    if status == "ok":
        assert -1.0 < float(towed.slip) <= 0.0
        assert abs(float(towed.torque)) <= 1e-6 * load * wheel.radius
    else:
        assert np.all(np.isnan(_numbers(towed)))


@pytest.fixture(scope="module")
def paper_vehicle_models():
    vehicle = load_vehicle("muro1997")
    return vehicle, AnalyticWheelModel(load_soil("front"), vehicle.front_wheel), AnalyticWheelModel(
        load_soil("rear"), vehicle.rear_wheel)


LAYOUTS = ["4WD", "RWD", "FWD", "4WB", "RWB", "FWB"]


@hypothesis_profile(120)
@given(layout=st.sampled_from(LAYOUTS), slope_deg=st.floats(0.0, 30.0), slip=st.floats(0.0, 0.9),
       eccentricity=st.floats(-1 / 6, 1 / 6), pull_height=st.floats(0.0, 0.5), soil=st.none() | soils())
def test_vehicle_is_in_equilibrium_or_says_why_not(paper_vehicle_models, layout, slope_deg, slip, eccentricity,
                                                     pull_height, soil):
    """The paper's vehicle on its soils (or on one soil of the domain under both axles)."""
    vehicle, front, rear = paper_vehicle_models
    if soil is not None:
        front, rear = AnalyticWheelModel(soil, vehicle.front_wheel), AnalyticWheelModel(soil, vehicle.rear_wheel)
    braking = layout.endswith("B")
    solver = VehicleSolver(vehicle, Layout(layout), front, rear)
    slope = math.radians(slope_deg) * (-1.0 if braking else 1.0)
    slip = -slip if braking else slip
    state = solver.solve(slope, slip, eccentricity, pull_height)
    status, reason = str(state.status[()]), str(state.reason[()])
    assert status in VEHICLE_STATUSES
    if status != "ok":
        assert reason  # a flagged state says why
        assert status != "immobilised" or reason.startswith(("front wheel", "rear wheel"))  # ... and which wheel
        assert math.isnan(float(state.effort))
        return
    numbers = np.array([state.front_load, state.rear_load, state.effort, state.total_sinkage, state.inclination],
                       dtype=float)
    assert np.all(np.isfinite(numbers))
    # eqs 8 / 25 / 32: the axle loads carry the weight's normal component; eq 9 / 26: moments balance
    np.testing.assert_allclose(float(state.front_load + state.rear_load), vehicle.weight * math.cos(slope), rtol=1e-9)
    assert float(state.front_load) > 0.0 and float(state.rear_load) > 0.0
    assert abs(float(state.moment_residual)) <= 1e-8
    # the rut of eq 2 is the sum of what each wheel leaves
    eq2 = state.sinkage_front - state.recovery_front + state.sinkage_rear - state.recovery_rear
    np.testing.assert_allclose(float(state.total_sinkage), float(eq2), rtol=1e-12)
    again = solver.solve(slope, slip, eccentricity, pull_height)
    assert float(again.effort) == float(state.effort) and float(again.front_load) == float(state.front_load)


@pytest.fixture(scope="module")
def grid_backend():
    from terrasim.kernels import get_backend

    return get_backend("warp")


@hypothesis_profile(40)
@given(load=st.floats(500.0, 3000.0), slip=st.floats(-0.4, 0.6), soil_name=st.sampled_from(["front", "rear"]))
def test_grid_wheel_agrees_with_analytic_within_its_tolerance(grid_backend, load, slip, soil_name):
    """The grid wheel (R/20) and the analytic wheel on the same soil, load and slip: sinkage within 4 %, torque within
    4 % or 1 % of W R (first-order convergence: the error at R/20 is ~2.5x the R/50 one, which is <= 0.9 %)."""
    from terrasim.kernels import flat_patch_wheel

    soil, wheel = load_soil(soil_name), load_vehicle("muro1997").front_wheel
    grid = flat_patch_wheel(grid_backend, soil, wheel, wheel.radius / 20)
    analytic = solve_wheel(soil, wheel, load, slip)
    solved = grid.solve(np.array([load]), np.array([slip]))
    assert str(analytic.status) == "ok" and str(solved.status[0]) == "ok"
    for name in ("sinkage", "torque", "effective_force"):
        assert np.isfinite(getattr(solved, name)[0])
    np.testing.assert_allclose(solved.sinkage[0], float(analytic.sinkage), rtol=0.04)
    assert abs(solved.torque[0] - float(analytic.torque)) <= max(0.04 * abs(float(analytic.torque)),
                                                                0.01 * load * wheel.radius)
    again = grid.solve(np.array([load]), np.array([slip]))
    assert again.torque[0] == solved.torque[0] and again.sinkage[0] == solved.sinkage[0]


@hypothesis_profile(60)
@given(soil=soils(), load=loads, slip=slips)
def test_grid_wheel_is_finite_or_flagged(backend, soil, load, slip):
    """Any soil of the domain on the grid (R/10), on every backend: a solved point is finite and balanced, else
    flagged like the analytic wheel (and where the analytic wheel solves with a margin, so does the grid). This is
    the test that found float32 exp overflowing (to a NaN torque) in the branch of the shear law not taken."""
    from terrasim.kernels import flat_patch_wheel

    wheel = load_vehicle("muro1997").front_wheel
    solved = flat_patch_wheel(backend, soil, wheel, wheel.radius / 10).solve(np.array([load]), np.array([slip]))
    status = str(solved.status[0])
    assert status in FLAGGED | {"contact-unresolved"}
    numbers = np.array([solved.sinkage, solved.torque, solved.effective_force, solved.recovery]).ravel()
    if status != "ok":
        assert np.all(np.isnan(numbers))
        analytic = solve_wheel(soil, wheel, load, slip)
        event(f"grid {status}, analytic {analytic.status}")
        if status != "contact-unresolved":  # (a balance that jumps at this resolution: flagged, with advice)
            assert str(analytic.status) != "ok" or float(analytic.sinkage) > 0.8 * wheel.radius or (
                float(analytic.recovery) > 0.8 * float(analytic.sinkage_static))
        return
    assert np.all(np.isfinite(numbers))
    from terrasim.kernels.grid_wheel import BALANCE_TOLERANCE

    assert abs(float(solved.vertical_residual[0])) <= BALANCE_TOLERANCE * load
