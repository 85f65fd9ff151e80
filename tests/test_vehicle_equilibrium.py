"""The vehicle solver: closed-form statics through the wheel-model protocol, force and moment balance, towed axles,
lift-off, and bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from terrasim.errors import InputError
from terrasim.vehicle.equilibrium import VehicleSolver
from terrasim.vehicle.geometry import Layout
from terrasim.vehicle.wheel_model import AnalyticWheelModel


@dataclasses.dataclass
class _Flat:
    """A wheel that does not sink and whose effective force is a fixed fraction of its load: eq 9 then has a closed
    form, so the solver can be checked independently of the soil."""

    wheel: object
    traction: float
    sinkage: float = 0.0  # a fixed sinkage and recovery [m] (0: the rigid ground), whatever the load
    recovery: float = 0.0

    def _result(self, load, slip, torque_scale):
        load = np.asarray(load, dtype=float)
        zeros = np.zeros_like(load)
        return _Result(
            load=load, slip=np.broadcast_to(slip, load.shape).astype(float), sinkage=zeros + self.sinkage,
            recovery=zeros + self.recovery,
            torque=torque_scale * load, driving_force=torque_scale * load / self.wheel.radius,
            force_angle=zeros, compaction_resistance=zeros, effective_force=self.traction * load * (torque_scale != 0),
            entry_angle=zeros, status=np.full(load.shape, "ok", dtype=object))

    def solve(self, load, slip, upstream=None):
        return self._result(load, slip, 1.0)

    def solve_towed(self, load, upstream=None):
        return self._result(load, -0.05, 0.0)


@dataclasses.dataclass
class _Result:
    load: np.ndarray
    slip: np.ndarray
    sinkage: np.ndarray
    recovery: np.ndarray
    torque: np.ndarray
    driving_force: np.ndarray
    force_angle: np.ndarray
    compaction_resistance: np.ndarray
    effective_force: np.ndarray
    entry_angle: np.ndarray
    status: np.ndarray


@pytest.mark.parametrize("layout", ["4WD", "RWD", "FWD"])
def test_closed_form_statics_with_a_rigid_ground_wheel(paper_vehicle, layout):
    """No sinkage (theta_t = 0): eq 9 gives W_f = W cos(b)(1/2 - e) - (H T_D + W sin(b) h_g)/D; T_D = sum of axle
    forces - W sin(b). Solver and closed form agree to 1e-10 of W."""
    v = paper_vehicle
    model = _Flat(v.front_wheel, traction=0.3)
    slope, e, height = 0.1, -0.05, 0.35
    state = VehicleSolver(v, Layout(layout), model, model).solve(slope, 0.2, e, height)
    assert state.status == "ok"
    w = v.weight
    powered_load = {"4WD": w * np.cos(slope), "RWD": state.rear_load, "FWD": state.front_load}[layout]
    effort = 0.3 * powered_load - w * np.sin(slope)
    np.testing.assert_allclose(state.effort, effort, rtol=1e-10, atol=1e-10 * w)
    front = w * np.cos(slope) * (0.5 - e) - (height * effort + w * np.sin(slope) * v.cg_height) / v.wheelbase
    np.testing.assert_allclose(state.front_load, front, rtol=1e-10, atol=1e-10 * w)
    np.testing.assert_allclose(state.front_load + state.rear_load, w * np.cos(slope), rtol=1e-12)


@pytest.mark.parametrize("layout", ["4WD", "RWD", "FWD"])
def test_pitched_statics_on_level_ground_are_the_rigid_body_moment_balance(paper_vehicle, layout):
    """Wheels that sink s and recover u pitch the body by sin(theta) = (s - u) / D (eq 1). On level ground the
    moment of eq 9 about the rear axle is then a rigid body's, written here from the geometry alone (slope frame, x
    forward, z up; the body rotated by theta): the front axle's normal load W_f and thrust F_f at (D cos, D sin); the
    weight at G, (a, h_g) in the body (a = D (1/2 - e)); the drawbar pull -T at F, (D/2 - L, H) in the body. This
    holds the sin(theta) terms (the front thrust's, the centre of gravity's and the pull's) that the rigid-ground
    closed form above cannot see."""
    v = paper_vehicle
    traction, sinkage, recovery = 0.3, 0.06, 0.01
    model = _Flat(v.front_wheel, traction=traction, sinkage=sinkage, recovery=recovery)
    e, height = -0.05, 0.35
    state = VehicleSolver(v, Layout(layout), model, model).solve(0.0, 0.2, e, height)
    assert state.status == "ok"
    w, d = v.weight, v.wheelbase
    theta = np.arcsin((sinkage - recovery) / d)
    np.testing.assert_allclose(state.inclination, theta, rtol=1e-12)
    c, s = np.cos(theta), np.sin(theta)
    weight_arm = d * (0.5 - e) * c - v.cg_height * s  # G's x: the weight's lever about the rear axle
    pull_arm = (0.5 * d - v.pull_offset) * s + height * c  # F's z: the pull's lever
    # W_f D c - F_f D s - W weight_arm + T pull_arm = 0, with F_f and T linear in W_f (the rear load is W - W_f)
    front_thrust = traction if layout != "RWD" else 0.0  # F_f = front_thrust W_f
    pull_per_front = {"4WD": 0.0, "RWD": -traction, "FWD": traction}[layout]  # T = pull_0 + pull_per_front W_f
    pull_0 = {"4WD": traction * w, "RWD": traction * w, "FWD": 0.0}[layout]
    front = (w * weight_arm - pull_0 * pull_arm) / (d * c - front_thrust * d * s + pull_per_front * pull_arm)
    np.testing.assert_allclose(state.front_load, front, rtol=1e-10, atol=1e-10 * w)
    np.testing.assert_allclose(state.effort, pull_0 + pull_per_front * front, rtol=1e-10, atol=1e-10 * w)


@pytest.fixture(scope="module")
def analytic_models(paper_vehicle, front_soil, rear_soil):
    return AnalyticWheelModel(front_soil, paper_vehicle.front_wheel), AnalyticWheelModel(rear_soil, paper_vehicle.rear_wheel)


@pytest.mark.parametrize("layout, slope, e", [("4WD", np.pi / 36, -0.1), ("RWD", np.pi / 36, 1 / 6),
                                             ("FWD", np.pi / 36, -1 / 6), ("RWB", -np.pi / 36, 1 / 6),
                                             ("4WB", -np.pi / 36, 0.1), ("FWB", -np.pi / 36, 0.1)])
def test_every_balance_holds_in_solved_states(paper_vehicle, analytic_models, layout, slope, e):
    """The moment of eq 9/26 < 1e-8 W D at the solved front load; the wheels solved afresh at the state's loads and
    slips (a towed axle at its own pure-rolling skid) give its axle efforts by eqs 5 and 6, T_f = 2 F_f - W_f tan
    beta (1e-9 of W), its sinkages and eq 2's total; each wheel's own vertical balance < 1e-8 W; and a towed axle
    carries no torque (|Q| < 1e-6 of W R). (The axle loads' sum and T_D = T_f + T_r hold by construction.)"""
    v = paper_vehicle
    lay = Layout(layout)
    slips = np.linspace(0.0, 0.4, 5) * (-1 if lay.braking else 1)
    state = VehicleSolver(v, lay, *analytic_models).solve(slope, slips, e)
    assert np.all(state.ok), state.reason
    assert np.max(np.abs(state.moment_residual)) < 1e-8
    front_model, rear_model = analytic_models
    wheels = {}
    for axle, model, load, slip in (("front", front_model, state.front_load, state.slip_front),
                                    ("rear", rear_model, state.rear_load, state.slip_rear)):
        wheel = wheels[axle] = model.solve(load / v.wheels_per_axle, slip)
        assert np.max(np.abs(wheel.vertical_residual)) < 1e-8 * v.weight
        np.testing.assert_allclose(getattr(state, f"effort_{axle}"),
                                   v.wheels_per_axle * wheel.effective_force - load * np.tan(slope), atol=1e-9 * v.weight)
        np.testing.assert_allclose(getattr(state, f"sinkage_{axle}"), wheel.sinkage, rtol=1e-9)
    eq_2 = wheels["front"].sinkage - wheels["front"].recovery + wheels["rear"].sinkage - wheels["rear"].recovery
    np.testing.assert_allclose(state.total_sinkage, eq_2, rtol=1e-9)
    towed_torque = state.torque_rear if lay.value[0] == "F" else state.torque_front if lay.value[0] == "R" else 0.0
    assert np.max(np.abs(towed_torque)) < 1e-6 * v.weight * v.front_wheel.radius


def test_hard_braking_with_g_forward_lifts_the_rear_axle(paper_vehicle, analytic_models):
    """docs/model.md §6.6: at e = -1/6 on beta = -pi/36, eq 9 unloads the rear axle completely once |T_B| > 2.5 kN."""
    state = VehicleSolver(paper_vehicle, Layout("4WB"), *analytic_models).solve(-np.pi / 36, [-0.1, -0.3], -1 / 6)
    assert list(state.status) == ["ok", "lift-off"]
    assert "rear axle" in state.reason[1]
    assert np.isnan(state.effort[1]) and np.isfinite(state.effort[0])
    # docs/model.md §6.6: W_f = 4110 N + 0.7 |T_B| (eq 9 with the pitch theta left out), below W cos(beta) = 5858 N
    # while the rear axle carries load. The solved front load follows it to within the pitch's share (theta ~ 0.01-
    # 0.02 rad here: measured 0.2-0.8 % of W), at three skids up to the edge of lift-off.
    state = VehicleSolver(paper_vehicle, Layout("4WB"), *analytic_models).solve(-np.pi / 36, [-0.05, -0.1, -0.15],
                                                                                -1 / 6)
    assert np.all(state.ok)
    bound = 4110.0 + 0.7 * np.abs(state.effort)
    np.testing.assert_allclose(state.front_load, bound, atol=0.01 * paper_vehicle.weight)
    assert np.all(state.front_load < paper_vehicle.weight * np.cos(np.pi / 36))


def test_towed_axle_runs_at_its_pure_rolling_skid(paper_vehicle, analytic_models):
    """RWD: the front axle skids slightly (-3 .. -7 %), the rear runs at the commanded slip."""
    state = VehicleSolver(paper_vehicle, Layout("RWD"), *analytic_models).solve(np.pi / 36, 0.2, 1 / 6)
    assert -0.07 < state.slip_front < -0.02
    assert state.slip_rear == pytest.approx(0.2)


@pytest.mark.parametrize("field, kwargs", [
    ("eccentricity", dict(slope=0.05, slip=0.1, eccentricity=0.45)),
    ("slip", dict(slope=0.05, slip=-0.1)),
    ("slope", dict(slope=2.0, slip=0.1)),
    ("pull_height", dict(slope=0.05, slip=0.1, pull_height=-0.1)),
])
def test_bad_vehicle_input_names_the_field(paper_vehicle, analytic_models, field, kwargs):
    with pytest.raises(InputError, match=field):
        VehicleSolver(paper_vehicle, Layout("4WD"), *analytic_models).solve(**kwargs)


def test_unstable_eccentricity_is_flagged_when_stability_is_required(paper_vehicle, analytic_models):
    solver = VehicleSolver(paper_vehicle, Layout("4WD"), *analytic_models)
    state = solver.solve(np.pi / 36, 0.2, [0.1, 0.25], require_stable=True)
    assert list(state.status) == ["ok", "unstable"]
    assert "stability" in state.reason[1]


def test_unknown_layout_lists_the_valid_ones():
    with pytest.raises(InputError, match="4WD, RWD, FWD, 4WB, RWB, FWB"):
        Layout.parse("AWD")
