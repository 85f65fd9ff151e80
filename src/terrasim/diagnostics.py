"""Self-checks behind ``terrasim doctor``: what is installed, which backends and devices work, and whether the physics
they compute is the physics terrasim ships, so a user can tell a broken install from a physics question.

Each backend and device is checked in its own child process (``python -m terrasim.diagnostics BACKEND DEVICE``): a
driver that crashes takes down only its check, and Taichi's process-global runtime can be checked on CPU and CUDA.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from importlib import metadata

from terrasim.gc_guard import collections_on_this_thread

# distribution name -> what it is for (the versions table)
PACKAGES = {
    "terrasim": "this package", "numpy": "arrays", "scipy": "analytic root finders", "pydantic": "scene validation",
    "pandas": "tables", "pyarrow": "Parquet", "warp-lang": "Warp kernels (default)", "taichi": "Taichi kernels",
    "opencv-python-headless": "videos, images", "trimesh": "meshes", "matplotlib": "figures", "rich": "progress",
    "ray": "distributed sweeps (optional)",
}
DISTRIBUTION = {"numpy": "numpy", "warp": "warp-lang", "taichi": "taichi"}  # backend -> the package it needs
LOAD = 1470.0  # N: the paper's load per wheel
SLIP = 0.2
CELL_FRACTION = 20  # cell size R/20: coarse enough for a quick check, fine enough to be within TOLERANCE
TOLERANCE = 0.05  # grid vs analytic at R/20 (first-order convergence: ~2 % measured; kernels/README.md)
CHILD_TIMEOUT_S = 300.0  # the first run on a machine compiles kernels (then cached)


def versions() -> dict[str, str | None]:
    """Installed versions (None: not installed), without importing anything heavy."""
    found = {"python": sys.version.split()[0]}
    for name in PACKAGES:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = None
    return found


def cuda_devices() -> list[str]:
    """Names of the CUDA devices Warp sees ([] without a driver or GPU)."""
    from terrasim.kernels.registry import cuda_device_count

    try:
        count = cuda_device_count()  # Warp started quietly: its banner and driver notice would break --json
        import warp as wp

        return [wp.get_device(f"cuda:{k}").name for k in range(count or 0)]
    except Exception:  # noqa: BLE001 - any failure here means: no usable CUDA device
        return []


def analytic_check() -> dict:
    """The analytic wheel at the paper's load, driving and braking: solved, finite, in vertical balance."""
    import numpy as np

    from terrasim.analytic import solve_towed_wheel, solve_wheel
    from terrasim.analytic.wheel import STATUS_OK
    from terrasim.scene import load_soil, load_vehicle

    started = time.perf_counter()
    soil, wheel = load_soil("front"), load_vehicle("muro1997").front_wheel
    solution = solve_wheel(soil, wheel, LOAD, np.array([SLIP, -SLIP]))
    towed = solve_towed_wheel(soil, wheel, LOAD)
    problems = []
    if not (np.all(solution.status == STATUS_OK) and np.all(towed.status == STATUS_OK)):
        problems.append(f"status {list(solution.status)} towed {towed.status}")
    numbers = np.array([solution.sinkage, solution.torque, solution.effective_force]).ravel()
    if not np.all(np.isfinite(numbers)):
        problems.append("non-finite result")
    if np.nanmax(np.abs(solution.vertical_residual)) > 1e-6 * LOAD:
        problems.append(f"vertical residual {np.nanmax(np.abs(solution.vertical_residual)):.3g} N")
    if not (solution.torque[0] > 0 > solution.torque[1]):
        problems.append("driving torque not > 0 or braking torque not < 0")
    return {"check": "analytic wheel", "ok": not problems, "problems": problems,
            "sinkage_m": float(solution.sinkage[0]), "torque_Nm": float(solution.torque[0]),
            "towed_skid": float(np.asarray(towed.slip).reshape(-1)[0]), "seconds": time.perf_counter() - started}


def grid_check(backend_name: str, device: str) -> dict:
    """One grid wheel (R/20) at the paper's load and slip 0.2 on ``backend_name``/``device``, against the analytic
    wheel: sinkage and torque within ``TOLERANCE``."""
    import numpy as np

    from terrasim.analytic import solve_wheel
    from terrasim.analytic.wheel import STATUS_OK
    from terrasim.kernels import flat_patch_wheel, get_backend
    from terrasim.scene import load_soil, load_vehicle

    result = {"check": f"grid wheel {backend_name} {device}", "backend": backend_name, "device": device}
    started = time.perf_counter()
    try:
        backend = get_backend(backend_name, device)
        result["describe"] = backend.describe()
        soil, wheel = load_soil("front"), load_vehicle("muro1997").front_wheel
        grid = flat_patch_wheel(backend, soil, wheel, wheel.radius / CELL_FRACTION)
        first = grid.solve(np.array([LOAD]), np.array([SLIP]))  # includes kernel compilation / loading
        compiled = time.perf_counter()
        solved = grid.solve(np.array([LOAD]), np.array([SLIP]))
        result["solve_seconds"] = time.perf_counter() - compiled
        analytic = solve_wheel(soil, wheel, LOAD, SLIP)
        sinkage_error = float(solved.sinkage[0] / analytic.sinkage - 1.0)
        torque_error = float(solved.torque[0] / analytic.torque - 1.0)
        problems = []
        if str(solved.status[0]) != STATUS_OK:
            problems.append(f"status {solved.status[0]}")
        if not (abs(sinkage_error) <= TOLERANCE and abs(torque_error) <= TOLERANCE):
            problems.append(f"grid vs analytic: sinkage {100 * sinkage_error:+.1f} %, torque {100 * torque_error:+.1f} %"
                            f" (accepted within {100 * TOLERANCE:.0f} %)")
        if float(first.torque[0]) != float(solved.torque[0]):
            problems.append("the same solve twice gave different torques")
        result.update(ok=not problems, problems=problems, sinkage_error=sinkage_error, torque_error=torque_error)
    except Exception as error:  # noqa: BLE001 - the doctor reports any failure instead of raising it
        result.update(ok=False, problems=[f"{type(error).__name__}: {error}"])
    result["seconds"] = time.perf_counter() - started
    return result


def _child(backend_name: str, device: str) -> dict:
    """Run ``grid_check`` in a fresh process; a crash or hang becomes a failed check."""
    command = [sys.executable, "-m", "terrasim.diagnostics", backend_name, device]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=CHILD_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return {"check": f"grid wheel {backend_name} {device}", "backend": backend_name, "device": device,
                "ok": False, "problems": [f"no answer in {CHILD_TIMEOUT_S:.0f} s"]}
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if done.returncode == 0 and lines:
        return json.loads(lines[-1])
    tail = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
    return {"check": f"grid wheel {backend_name} {device}", "backend": backend_name, "device": device, "ok": False,
            "problems": [f"the check process exited with code {done.returncode}: {tail}"]}


def check_install(backends=("numpy", "warp", "taichi")) -> dict:
    """Everything ``terrasim doctor`` reports: the packages' versions and what each is for, the CUDA devices, and
    the self-check (the analytic wheel, then each backend's grid wheel on each device against it, in a child
    process each); ``ok`` when every check passed."""
    started = time.perf_counter()
    found = versions()
    gpus = cuda_devices()
    targets = [(name, "cpu") for name in backends]
    targets += [(name, f"cuda:{k}") for name in backends if name != "numpy" for k in range(len(gpus))]
    installed = [(name, device) for name, device in targets if name == "numpy" or found.get(DISTRIBUTION[name])]
    with collections_on_this_thread(), ThreadPoolExecutor(max_workers=max(1, len(installed))) as pool:
        grid = list(pool.map(lambda target: _child(*target), installed))
    grid += [{"check": f"grid wheel {name} {device}", "backend": name, "device": device, "ok": True, "skipped": True,
              "problems": [f"{DISTRIBUTION[name]} is not installed"]} for name, device in targets
             if (name, device) not in installed]
    analytic = analytic_check()
    return {"versions": found, "purposes": dict(PACKAGES), "cuda_devices": gpus,
            "self_check": {"load_N": LOAD, "slip": SLIP, "cell_fraction": CELL_FRACTION}, "analytic": analytic, "grid": grid,
            "ok": analytic["ok"] and all(check["ok"] for check in grid), "seconds": time.perf_counter() - started}


if __name__ == "__main__":  # the child process of one grid check
    print(json.dumps(grid_check(sys.argv[1], sys.argv[2])))
