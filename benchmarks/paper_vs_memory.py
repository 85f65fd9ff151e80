"""The 4WD at beta = pi/36 on the grid in ``paper`` and ``memory`` soil modes: T_D against slip, T_Dmax, sinkages and
e_opt (the e grid -1/6..1/6 in steps of 1/30), beside the analytic vehicle. Prints a table (not a timing)."""

from __future__ import annotations

import numpy as np


def run(quick: bool = False, cell_size: float = 0.005) -> list[dict]:
    from terrasim.kernels.registry import get_backend
    from terrasim.scene import load_soil, load_vehicle
    from terrasim.simulation.vehicle_models import grid_wheel_models
    from terrasim.vehicle.equilibrium import VehicleSolver
    from terrasim.vehicle.geometry import Layout
    from terrasim.vehicle.wheel_model import AnalyticWheelModel

    vehicle, front, rear = load_vehicle(), load_soil("front"), load_soil("rear")
    backend = get_backend("warp")
    slips = np.array([0.1, 0.2, 0.3, 0.4])
    eccentricities = np.linspace(-1 / 6, 1 / 6, 6 if quick else 11)
    models = {"analytic": (AnalyticWheelModel(front, vehicle.front_wheel), AnalyticWheelModel(rear, vehicle.rear_wheel))}
    for mode in ("paper", "memory"):
        models[mode] = grid_wheel_models(backend, vehicle, front, rear, cell_size, mode, samples=4)
    rows = []
    for name, (front_model, rear_model) in models.items():
        solver = VehicleSolver(vehicle, Layout("4WD"), front_model, rear_model)
        at_paper_e = solver.solve(np.pi / 36, slips, -0.10)
        sweep = solver.solve(np.pi / 36, slips[None, :], eccentricities[:, None])
        tdmax = np.nanmax(sweep.effort, axis=1)
        best = int(np.nanargmax(tdmax))
        rows.append({"suite": "paper-vs-memory", "case": name, "T_D(i=0.1..0.4) at e=-0.10 [N]":
                     " ".join(f"{v:.0f}" for v in at_paper_e.effort), "T_Dmax at e=-0.10 [N]": float(np.nanmax(at_paper_e.effort)),
                     "s_f at 0.2 [mm]": 1e3 * float(at_paper_e.sinkage_front[1]),
                     "s_r at 0.2 [mm]": 1e3 * float(at_paper_e.sinkage_rear[1]),
                     "s at 0.2 [mm]": 1e3 * float(at_paper_e.total_sinkage[1]),
                     "e_opt": float(eccentricities[best]), "T_Dmax at e_opt [N]": float(tdmax[best])})
    return rows
