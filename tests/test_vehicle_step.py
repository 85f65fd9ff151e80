"""The device mirror of a vehicle's step (``kernels/physics/vehicle_step.py``): a wheel's reported numbers equal
``analytic.wheel_outputs.quantities`` on the same contact resultants, and eqs 1-9 (26) equal
``vehicle.equilibrium``'s on the same wheel reports, in float64 (NumPy's ops); the Newton step's elimination is the
linear algebra it claims."""

from __future__ import annotations

import types

import numpy as np
import pytest
from terrasim.analytic import WheelOptions, wheel_outputs
from terrasim.kernels.backends.numpy_backend import OPS
from terrasim.kernels.physics import vehicle_step as V
from terrasim.kernels.physics.laws import make_laws
from terrasim.kernels.physics.resultants import BALANCE_CODES, FORCE_ANGLE_CODES, make_resultants
from terrasim.vehicle.equilibrium import VehicleSolver, _Evaluation
from terrasim.vehicle.geometry import Layout

from terrasim.scene import load_soil, load_vehicle

RNG = np.random.default_rng(36)
COUNT = 64
STEP = V.make_vehicle_step(OPS, make_laws(OPS), make_resultants(OPS))
RADIUS, WIDTH = 0.15, 0.10


def _contact(count=COUNT):
    """Contact resultants of a loaded wheel (one wheel of the paper's vehicle on Table 1's soil magnitudes)."""
    normal = RNG.uniform(800.0, 2500.0, count)
    return types.SimpleNamespace(
        normal_vertical=normal, normal_moment=normal * RNG.uniform(0.05, 0.3, count),
        normal_horizontal=normal * RNG.uniform(0.1, 0.5, count), torque=RNG.uniform(-50.0, 150.0, count),
        shear_vertical=RNG.uniform(-100.0, 100.0, count), compaction=RNG.uniform(50.0, 400.0, count),
        pressure_max=RNG.uniform(1e5, 4e5, count))


@pytest.mark.parametrize("slip", [0.2, 0.0, -0.2])
@pytest.mark.parametrize("angle, balance", [("centroid", "paper"), ("entry", "exact"), ("resultant", "normal")])
def test_wheel_report_is_the_analytic_wheel_outputs(slip, angle, balance):
    """Every reported number (s, s0, s_s, u, theta_f, theta_r, theta_e, Q/R, L, T, the vertical residual, Q) of the
    device's ``wheel_report`` equals ``wheel_outputs.quantities`` at the same s0 and resultants, driving, towed and
    braking, for each force-angle and balance reading (1e-12 relative: the same arithmetic in float64)."""
    soil = load_soil("front")
    options = WheelOptions(force_angle=angle, vertical_balance=balance)
    c = _contact()
    sinkage_static = RNG.uniform(0.001, 0.06, COUNT)
    axle = RNG.uniform(-0.03, 0.02, COUNT)
    surface = axle - RADIUS + sinkage_static
    load = RNG.uniform(800.0, 2500.0, COUNT)
    kappa = 1.0 - slip if slip >= 0 else 1.0 / (1.0 + slip)
    report = STEP.wheel_report(c.normal_vertical, c.normal_moment, c.normal_horizontal, c.compaction, c.torque,
                               c.shear_vertical, c.pressure_max, surface, axle, kappa, RADIUS, load,
                               soil.unloading_modulus(WIDTH), soil.n_unload, soil.slip_sinkage_coefficient,
                               soil.slip_sinkage_pressure_exponent, soil.slip_sinkage_slippage_exponent, 1.0,
                               FORCE_ANGLE_CODES[angle], BALANCE_CODES[balance])
    expected = wheel_outputs.quantities(
        sinkage_static, c, compaction_resistance=c.compaction, pressure_max=c.pressure_max, slip=np.full(COUNT, slip),
        load=load, soil=soil, radius=RADIUS, bekker_width=WIDTH, options=options)
    pairs = {"sinkage": V.REPORT_SINKAGE, "sinkage_static": V.REPORT_SINKAGE_STATIC,
             "sinkage_slip": V.REPORT_SINKAGE_SLIP, "recovery": V.REPORT_RECOVERY, "entry_angle": V.REPORT_ENTRY,
             "exit_angle": V.REPORT_EXIT, "force_angle": V.REPORT_FORCE_ANGLE, "driving_force": V.REPORT_DRIVING_FORCE,
             "compaction_resistance": V.REPORT_COMPACTION, "effective_force": V.REPORT_EFFECTIVE_FORCE,
             "vertical_residual": V.REPORT_RESIDUAL, "torque": V.REPORT_TORQUE}
    for name, index in pairs.items():
        np.testing.assert_allclose(report[index], expected[name], rtol=1e-12, atol=1e-12, err_msg=name)
    np.testing.assert_allclose(report[V.REPORT_WHOLE_AXLE], axle - expected["sinkage_slip"], rtol=1e-12)


@pytest.mark.parametrize("layout", ["4WD", "RWD", "FWB"])
@pytest.mark.parametrize("inclination_from", ["sinkages", "axles"])
def test_vehicle_balance_is_the_host_vehicle(layout, inclination_from):
    """Eqs 1-9 (26: RWD's towed front) of ``vehicle_balance`` equal ``vehicle.equilibrium``'s ``_Evaluation`` on the
    same two wheel reports, W_f, slope, e, H and terrain rise: the moment residual, T_f, T_r, T, theta_t and eq 2's
    s (1e-12 relative), with the pitch from eq 1 or from the axles."""
    vehicle = load_vehicle("muro1997")
    solver = VehicleSolver(vehicle, Layout(layout), None, None, inclination_from=inclination_from)
    wheels = vehicle.wheels_per_axle
    reports = []
    for _ in range(2):
        sinkage_static = RNG.uniform(0.005, 0.05, COUNT)
        slip_sinkage = RNG.uniform(0.0, 0.01, COUNT)
        axle = RNG.uniform(0.1, 0.15, COUNT)
        reports.append(types.SimpleNamespace(
            sinkage=sinkage_static + slip_sinkage, sinkage_static=sinkage_static, sinkage_slip=slip_sinkage,
            recovery=RNG.uniform(0.0, 1e-3, COUNT), effective_force=RNG.uniform(-300.0, 400.0, COUNT),
            compaction_resistance=RNG.uniform(50.0, 400.0, COUNT), axle_height=axle, status=np.full(COUNT, "ok")))
    front, rear = reports
    slope = RNG.uniform(-0.2, 0.2, COUNT)
    front_load = RNG.uniform(1000.0, 4500.0, COUNT)
    eccentricity, pull_height = RNG.uniform(-0.3, 0.3, COUNT), RNG.uniform(0.0, 0.6, COUNT)
    rise = RNG.uniform(-0.01, 0.01, COUNT)
    host = _Evaluation(solver, front_load, slope, None, eccentricity, pull_height, rise, wheels=(front, rear))
    as_report = lambda r: tuple(
        getattr(r, name) if name != "whole_axle" else r.axle_height - r.sinkage_slip for name in (
            "sinkage", "sinkage_static", "sinkage_slip", "recovery", "sinkage", "sinkage", "sinkage", "sinkage",
            "compaction_resistance", "effective_force", "sinkage", "sinkage", "whole_axle", "sinkage", "sinkage"))
    device = STEP.vehicle_balance(as_report(front), as_report(rear), front_load, slope, eccentricity, pull_height,
                                  rise, vehicle.weight, vehicle.wheelbase, vehicle.cg_height, vehicle.pull_offset,
                                  float(wheels), vehicle.front_wheel.radius, vehicle.rear_wheel.radius,
                                  1.0 if layout[0] == "R" else 0.0, 1.0 if inclination_from == "axles" else 0.0)
    for index, expected in ((V.BALANCE_MOMENT, host.moment_residual), (V.BALANCE_EFFORT_FRONT, host.effort_front),
                            (V.BALANCE_EFFORT_REAR, host.effort_rear), (V.BALANCE_EFFORT, host.effort),
                            (V.BALANCE_INCLINATION, host.inclination), (V.BALANCE_TOTAL_SINKAGE, host.total_sinkage),
                            (V.BALANCE_REAR_LOAD, host.rear_load)):
        np.testing.assert_allclose(device[index], expected, rtol=1e-12, atol=1e-9, err_msg=V.BALANCE_FIELDS[index])


def test_the_newton_step_solves_the_linearised_system():
    """``wheel_step`` and ``load_step`` eliminate each wheel's own unknowns and solve the moment balance: the step
    they give zeroes the linearised residuals of all five equations (a towed front, a powered rear)."""
    residual_front, gap_front, residual_rear, moment = 3.0, -0.7, -2.0, 40.0
    d = {"rf_zf": -4e4, "gf_zf": 900.0, "rf_kf": 150.0, "gf_kf": -2e3, "rr_zr": -6e4, "m_w": 0.5, "m_zf": 1e3,
         "m_zr": -2e3, "m_kf": 30.0}
    front = STEP.wheel_step(residual_front, gap_front, d["rf_zf"], d["gf_zf"], d["rf_kf"], d["gf_kf"], -0.5, 1.0)
    rear = STEP.wheel_step(residual_rear, 0.0, d["rr_zr"], 0.0, 0.0, 1.0, 0.5, 0.0)
    load = STEP.load_step(moment, d["m_w"], d["m_zf"], d["m_zr"], d["m_kf"], 0.0, front, rear)
    dzf, dkf = front[0] + front[1] * load, front[2] + front[3] * load
    dzr, dkr = rear[0] + rear[1] * load, rear[2] + rear[3] * load
    assert front[4] == rear[4] == 1.0 and dkr == 0.0
    np.testing.assert_allclose(residual_front + d["rf_zf"] * dzf + d["rf_kf"] * dkf - 0.5 * load, 0.0, atol=1e-9)
    np.testing.assert_allclose(gap_front + d["gf_zf"] * dzf + d["gf_kf"] * dkf, 0.0, atol=1e-9)
    np.testing.assert_allclose(residual_rear + d["rr_zr"] * dzr + 0.5 * load, 0.0, atol=1e-9)
    np.testing.assert_allclose(moment + d["m_w"] * load + d["m_zf"] * dzf + d["m_zr"] * dzr + d["m_kf"] * dkf, 0.0,
                               atol=1e-9)
