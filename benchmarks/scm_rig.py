"""The paper's wheel (R 0.15 m, B 0.10 m, 1470 N, 0.0707 m/s) on Table 1's front soil under Chrono SCM's law
(K = 5e8 Pa/m, R = 3e4 Pa s/m) in the single-wheel rig: steady sinkage, drawbar pull and torque at 10, 5 and 2.5 mm
grids and slips 0, 0.1, 0.2, 0.3, with fixed b and patch b, beside the analytic SCM wheel (fixed b); and the wall
time per rig step (the four slips are worlds of one launch); then the time-stepped rig of SCM's own contact
(``terrasim.simulation.scm_rig``, NumPy on the host): ms per 1 ms step of one wheel at each grid, and its steady
values over 6 s of travel; and on each Warp or Taichi device: ms per step of one wheel, and wheel-steps per second
of 4096 rigs at 2.5 mm on a GPU (16 on the CPU); then SCM's vehicle traverse: ms per step of one vehicle, and
vehicle-steps per second of a batch. Prints a table of physics and timing."""

from __future__ import annotations

import numpy as np

SLIPS = (0.0, 0.1, 0.2, 0.3)


def run(quick: bool = False, names=("warp",), devices=("cpu",)) -> list[dict]:
    from terrasim.analytic import WheelOptions, solve_wheel
    from terrasim.analytic.scm import ScmSoil
    from terrasim.kernels.registry import get_backend
    from terrasim.scene import load_soil, load_vehicle
    from terrasim.simulation.wheel_rig import run_wheel_rig

    soil = ScmSoil.from_muro(load_soil("front"), 5e8, 3e4).to_soil()
    wheel = load_vehicle().front_wheel
    options = WheelOptions(speed=0.0707)
    analytic = solve_wheel(soil, wheel, np.full(len(SLIPS), 1470.0), np.array(SLIPS), options)
    rows = [{"suite": "scm-rig", "case": "analytic, fixed b", "backend": "analytic", "device": "cpu",
             **{f"i={i:g} s [mm] / T [N] / Q [N m]": f"{1e3 * s:.3f} / {t:.1f} / {q:.2f}"
                for i, s, t, q in zip(SLIPS, analytic.sinkage, analytic.effective_force, analytic.torque)}}]
    cells = (0.01, 0.005) if quick else (0.01, 0.005, 0.0025)
    for name in names:
        for device in devices:
            backend = get_backend(name, device)
            for cell in cells:
                for mode in ("fixed", "patch"):
                    distance = max(0.12, 24 * cell) if not quick else 0.08
                    result = run_wheel_rig(backend, soil, wheel, 1470.0, SLIPS, cell, distance=distance,
                                           options=options, bekker_width=mode)
                    steady = result.steady.set_index("slip")
                    rows.append({"suite": "scm-rig", "case": f"grid {1e3 * cell:g} mm, {mode} b", "backend": name,
                                 "device": device, **{
                                     f"i={i:g} s [mm] / T [N] / Q [N m]":
                                         f"{1e3 * steady.loc[i, 'sinkage_mean']:.3f} / "
                                         f"{steady.loc[i, 'effective_force_mean']:.1f} / "
                                         f"{steady.loc[i, 'torque_mean']:.2f}" for i in SLIPS},
                                 "b at i=0.2 [mm]": 1e3 * float(steady.loc[0.2, "bekker_width_m_mean"]),
                                 "steps": result.steps, "ms per step": 1e3 * result.seconds_per_step})
    rows += _time_stepped(cells, quick)
    for name in names:
        for device in devices if name != "numpy" else ():
            rows += _time_stepped_on(get_backend(name, device), cells, quick)
    rows += _vehicle_traverse([None] + [get_backend(name, device) for name in names if name != "numpy"
                                        for device in devices], quick)
    return rows


def _vehicle_traverse(backends, quick: bool) -> list[dict]:
    """SCM's time-stepped vehicle traverse (``simulation.scm_traverse``, the paper's 4WD and RWD vehicle at slip 0.2
    on Table 1's front soil under SCM): ms per 1 ms step of one vehicle at 10 and 5 mm on the host (NumPy) and on
    each device, after an untimed run that compiles; and vehicle-steps per second of a batch of vehicles at 5 mm
    (16 on a CPU, 4096 on a GPU)."""
    import time

    from terrasim.scene.scene import load_scene
    from terrasim.simulation.scm_traverse import ScmTraverse, run_scm_traverse

    rows = []
    for backend in backends:
        name, device = ("numpy", "cpu") if backend is None else (backend.name, backend.device)
        for layout in ("4WD", "RWD"):
            for cell in (0.01, 0.005):
                scene = load_scene("muro1997-4wd", ['run.model="scm"', "terrain.soil=muro1997-loose-scm",
                                                    f'drive.layout="{layout}"', "drive.slip=0.2",
                                                    f"terrain.cell_size={cell}", "run.distance=0.02",
                                                    "terrain.length=1.0"])
                if backend is not None:
                    run_scm_traverse(scene, backend, max_steps=2)
                result = run_scm_traverse(scene, backend)
                steps = ScmTraverse(scene).full_count
                rows.append({"suite": "scm-rig", "case": f"SCM vehicle traverse, {layout}, {1e3 * cell:g} mm",
                             "backend": name, "device": device, "steps": steps,
                             "ms per step": 1e3 * result.seconds / steps})
            if backend is None:
                continue
            worlds = 16 if device == "cpu" or quick else 4096
            batch = ScmTraverse(scene, backend=backend).device_batch(worlds)
            batch.advance(50, 50)  # compiles and captures
            backend.synchronize()
            started = time.perf_counter()
            batch.advance(200, 50)
            backend.synchronize()
            seconds = time.perf_counter() - started
            rows.append({"suite": "scm-rig", "case": f"SCM vehicle traverse, {layout}, {worlds} vehicles, 5 mm",
                         "backend": name, "device": device, "steps": 200, "ms per step": 1e3 * seconds / 200,
                         "vehicle-steps per s": worlds * 200 / seconds})
    return rows


def _time_stepped(cells, quick: bool) -> list[dict]:
    from terrasim.analytic.scm import ScmSoil
    from terrasim.scene import load_soil, load_vehicle
    from terrasim.simulation.scm_rig import ScmRig

    soil, wheel = ScmSoil.from_muro(load_soil("front"), 5e8, 3e4), load_vehicle().front_wheel
    rows = []
    for cell in cells:
        for mode in ("patch", "fixed"):
            one = ScmRig(soil, wheel, 1470.0, (0.2,), cell, bekker_b=mode).run(duration=0.5)
            steady = ScmRig(soil, wheel, 1470.0, SLIPS, cell, bekker_b=mode).run(
                duration=1.0 if quick else 6.0).steady.set_index("slip")
            rows.append({"suite": "scm-rig", "case": f"time-stepped SCM, {1e3 * cell:g} mm, {mode} b",
                         "backend": "numpy", "device": "cpu", **{
                             f"i={i:g} s [mm] / T [N] / Q [N m]": f"{1e3 * steady.loc[i, 'sinkage_m']:.3f} / "
                             f"{steady.loc[i, 'drawbar_pull_N']:.1f} / {steady.loc[i, 'torque_Nm']:.2f}"
                             for i in SLIPS},
                         "b at i=0.2 [mm]": 1e3 * float(steady.loc[0.2, "bekker_b_m"]), "steps": one.steps,
                         "ms per step": 1e3 * one.seconds_per_step})
    return rows


def _time_stepped_on(backend, cells, quick: bool) -> list[dict]:
    """SCM's own contact stepping on a Warp or Taichi device (``kernels/scm_shells.py``), after an untimed
    compile."""
    from terrasim.analytic.scm import ScmSoil
    from terrasim.scene import load_soil, load_vehicle
    from terrasim.simulation.scm_rig import ScmRig

    soil, wheel = ScmSoil.from_muro(load_soil("front"), 5e8, 3e4), load_vehicle().front_wheel
    for mode in ("patch", "fixed"):
        ScmRig(soil, wheel, 1470.0, (0.2,), 0.01, bekker_b=mode, backend=backend).run(duration=0.01)
    rows, device = [], backend.device
    for cell in cells:
        for mode in ("patch", "fixed"):
            one = ScmRig(soil, wheel, 1470.0, (0.2,), cell, bekker_b=mode, backend=backend).run(duration=0.5)
            rows.append({"suite": "scm-rig", "case": f"time-stepped SCM, one wheel, {1e3 * cell:g} mm, {mode} b",
                         "backend": backend.name, "device": device, "steps": one.steps,
                         "ms per step": 1e3 * one.seconds_per_step})
    if backend.name == "warp" and device.startswith("cuda"):  # beside the default: each step launched, no graph
        import dataclasses

        from terrasim.kernels.registry import get_backend

        plain = get_backend("warp", device, dataclasses.replace(backend.schedule, capture_graphs=False))
        ScmRig(soil, wheel, 1470.0, (0.2,), 0.01, backend=plain).run(duration=0.01)
        for cell in cells:
            one = ScmRig(soil, wheel, 1470.0, (0.2,), cell, backend=plain).run(duration=0.5)
            default = next(row for row in rows if row["case"].endswith(f"{1e3 * cell:g} mm, patch b"))
            rows.append({"suite": "scm-rig", "case": f"time-stepped SCM, one wheel, {1e3 * cell:g} mm, patch b: "
                         "no captured graphs", "backend": "warp", "device": device, "steps": one.steps,
                         "ms per step": 1e3 * one.seconds_per_step,
                         "x default": default["ms per step"] / (1e3 * one.seconds_per_step)})
    rigs = 16 if device == "cpu" or quick else 4096
    slips = np.resize(np.array(SLIPS), rigs)
    for mode in ("patch", "fixed"):
        batch = ScmRig(soil, wheel, 1470.0, slips, 0.0025, bekker_b=mode, backend=backend).run(duration=0.5)
        rows.append({"suite": "scm-rig", "case": f"time-stepped SCM, {rigs} rigs, 2.5 mm, {mode} b",
                     "backend": backend.name, "device": device, "steps": batch.steps,
                     "ms per step": 1e3 * batch.seconds_per_step,
                     "wheel-steps per s": rigs / batch.seconds_per_step})
    return rows
