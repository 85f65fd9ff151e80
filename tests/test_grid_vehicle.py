"""The vehicle on the grid: paper mode reproduces the analytic vehicle; memory mode puts the rear wheel in the rut
the front wheel left, with the sinkage the reloading law gives there."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate

from terrasim.analytic import WheelOptions, laws
from terrasim.kernels.registry import get_backend
from terrasim.simulation.vehicle_models import grid_wheel_models
from terrasim.vehicle.equilibrium import VehicleSolver
from terrasim.vehicle.geometry import Layout
from terrasim.vehicle.studies import PAPER_OPTIMUM
from terrasim.vehicle.wheel_model import AnalyticWheelModel

CELL = 0.003  # m, R/50 (issue 4's parity resolution; at R/30 a light towed wheel's sinkage errs by up to 3 %)
CASES = [  # layout, slope, slips spanning the paper's range (4WB/FWB at e = -1/6 lift the rear axle off beyond -15 %)
    ("4WD", np.pi / 36, [0.05, 0.2, 0.4]),
    ("RWD", np.pi / 36, [0.05, 0.4]),
    ("FWD", np.pi / 36, [0.05, 0.4]),
    ("4WB", -np.pi / 36, [-0.05, -0.15]),
    ("RWB", -np.pi / 36, [-0.05, -0.4]),
    ("FWB", -np.pi / 36, [-0.05, -0.15]),
]


@pytest.fixture(scope="module")
def paper_models(paper_vehicle, front_soil, rear_soil):
    backend = get_backend("warp")
    return grid_wheel_models(backend, paper_vehicle, front_soil, rear_soil, CELL, "paper")


@pytest.mark.parametrize("layout, slope, slips", CASES, ids=[c[0] for c in CASES])
def test_paper_mode_reproduces_the_analytic_vehicle(paper_vehicle, front_soil, rear_soil, paper_models, layout,
                                                    slope, slips):
    """Issue 5: s_f, s_r, s, W_f, W_r within 2 % and T_D within 2 % or 0.5 % of W, for the six layouts at their e_opt
    (warp-cpu, 3 mm cells)."""
    lay = Layout(layout)
    e = PAPER_OPTIMUM[lay]
    analytic = VehicleSolver(paper_vehicle, lay, AnalyticWheelModel(front_soil, paper_vehicle.front_wheel),
                             AnalyticWheelModel(rear_soil, paper_vehicle.rear_wheel)).solve(slope, np.array(slips), e)
    grid = VehicleSolver(paper_vehicle, lay, *paper_models).solve(slope, np.array(slips), e)
    assert np.all(grid.ok), grid.reason
    for name in ("sinkage_front", "sinkage_rear", "total_sinkage", "front_load", "rear_load"):
        np.testing.assert_allclose(getattr(grid, name), getattr(analytic, name), rtol=0.02, err_msg=name)
    tolerance = np.maximum(0.02 * np.abs(analytic.effort), 0.005 * paper_vehicle.weight)
    assert np.all(np.abs(grid.effort - analytic.effort) <= tolerance), (grid.effort, analytic.effort)


def test_memory_mode_rear_wheel_sinks_as_the_reloading_law_says(paper_vehicle, front_soil):
    """Issue 5: in memory mode the rear wheel's load, at its solved axle height in the front wheel's rut, is what the
    analytic laws give for that rut (memory z_max = s0 of the front wheel, surface lowered by its slip sinkage and
    rebound), within 1 %. Normal stress only (vertical balance 'normal'), so the check is the pressure law itself."""
    options = WheelOptions(vertical_balance="normal")
    backend = get_backend("warp")
    # R/100: the rear wheel sinks only ~4 mm below the rut surface, a contact a few cells long at coarser grids.
    front, rear = grid_wheel_models(backend, paper_vehicle, front_soil, front_soil, 0.0015, "memory", options)
    load = 1470.0
    front_solution = front.solve(np.array([load]), np.array([0.2]))
    rear_solution = rear.solve(np.array([load]), np.array([0.2]), upstream=front_solution)
    rut = front.leave_rut(front_solution).to_numpy(backend)
    middle = tuple(n // 2 for n in rut["height"].shape[1:])
    memory = float(rut["sinkage_max"][(0, *middle)])
    reference = -float(rut["displaced"][(0, *middle)])  # the slip-sunk soil is gone: compaction counts from here
    np.testing.assert_allclose(memory, front_solution.sinkage_static[0], rtol=1e-4)
    radius, width = paper_vehicle.rear_wheel.radius, paper_vehicle.rear_wheel.width
    k, k_u = front_soil.loading_modulus(width), front_soil.unloading_modulus(width)
    axle = float(rear_solution.axle_height[0])
    bottom = reference - (axle - radius)

    def sigma_cos(angle):
        depth = reference - (axle - radius * np.cos(angle))
        memory_here = max(memory, bottom) if angle < 0 else memory
        return laws.pressure(depth, memory_here, k, front_soil.n, k_u, front_soil.n_unload) * np.cos(angle)

    carried = width * radius * integrate.quad(sigma_cos, -0.5, 0.9, points=[0.0], limit=400)[0]
    np.testing.assert_allclose(carried, load, rtol=0.01)
    # ... and it sinks less below the rut surface than the front wheel did below the original one.
    assert rear_solution.sinkage_static[0] < 0.5 * front_solution.sinkage_static[0]
