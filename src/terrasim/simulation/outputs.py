"""The output folder of ``terrasim run``: its files, their format version, and reading them back.

``timeseries.parquet`` (and ``.csv``): one row per step. ``terrain_final.npz``: the final terrain (``height_m``,
``rut_depth_m``, the state fields, ``cell_size_m``, ``origin_m``). ``frames.npz``: the surface height per saved frame
with ``time_s``. ``summary.json``: status, key results, volume balance, timings, backend, versions, the scene. Every
file is written atomically; ``summary.json`` last, so a folder with a summary is complete (or says it is not).
"""

from __future__ import annotations

import platform
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from terrasim import __version__, io
from terrasim.errors import InputError
from terrasim.simulation.traverse import FORMAT_VERSION, TraverseResult
from terrasim.vehicle.equilibrium import STATUS_OK

RUN_FILES = ("timeseries.parquet", "timeseries.csv", "terrain_final.npz", "frames.npz", "summary.json")


def write_run(folder: Path, scene, backend, result: TraverseResult, *, complete: bool) -> dict:
    """Write every file of a run; returns the summary."""
    folder = Path(folder)
    io.write_parquet(folder / "timeseries.parquet", result.timeseries)
    io.write_csv(folder / "timeseries.csv", result.timeseries)
    final = result.final_state
    io.write_npz(folder / "terrain_final.npz", format_version=FORMAT_VERSION, height_m=final["height"],
                 height_initial_m=result.height_initial, rut_depth_m=result.height_initial - final["height"],
                 sinkage_max_m=final["sinkage_max"], pressure_max_Pa=final["pressure_max"],
                 recovery_m=final["recovery"], displaced_m=final["displaced"], soil_index=result.soil_index,
                 cell_size_m=result.cell_size, origin_m=np.array(result.origin))
    io.write_npz(folder / "frames.npz", format_version=FORMAT_VERSION, height_m=result.frames_height,
                 height_initial_m=result.height_initial, time_s=result.frames_time, rear_x_m=result.frames_rear_x,
                 front_x_m=result.frames_front_x, cell_size_m=result.cell_size, origin_m=np.array(result.origin))
    summary = summarise(scene, backend, result, complete=complete)
    if result.particles is not None:
        from terrasim.particles.picture import draw_slice

        end = result.particles
        draw_slice(folder / "particles.png", end["position"], end["velocity"], end["bodies"], end["cell_size"],
                   title=f"{scene.name}: the particles of the track's mid-plane at the end ({result.status})")
        summary["particles"] = {k: end[k] for k in ("particles", "particle_steps_per_s", "cell_size", "bin_m",
                                                          "deepest_inside_rim_m")}
        summary["backend"] = {"name": end["backend"], "device": end["device"]}  # the particles', not the grid's
    io.write_json(folder / "summary.json", summary)
    return summary


def settled_distance(scene) -> float:
    """The distance travelled [m] from which a run of ``scene`` can be in steady state (``steady_start``): 2 D + R in
    memory mode, 0 in paper mode."""
    vehicle = scene.vehicle
    return 2.0 * vehicle.wheelbase + vehicle.rear_wheel.radius if scene.spec.drive.soil_mode == "memory" else 0.0


def steady_start(scene, solved) -> tuple[float, bool]:
    """The distance travelled [m] from which a run is in steady state, and whether it got there.

    In memory mode the rear wheel runs in the front wheel's rut after one wheelbase D, but until then the front leaves
    a start-up rut (the rear still sinks in virgin soil, the vehicle pitches and shares its load otherwise): the rear
    runs in the front's steady rut only after 2 D, and its entry reaches it a radius later (tests/test_traverse.py:
    T_D constant from 2 D + 0.02 m). In paper mode each wheel meets its own soil from the start. Never before the
    run's second half, whose mean is what a short run reports."""
    if not len(solved):
        return 0.0, False
    settled = settled_distance(scene)
    last = float(solved["distance_m"].iloc[-1])
    half = float(solved["distance_m"].iloc[len(solved) // 2]) if len(solved) > 4 else float(solved["distance_m"].iloc[0])
    if settled <= last:
        return max(settled, half), True
    return half, False


def summarise_results(scene, result: TraverseResult) -> dict:
    """A run's key results: its steady part's means, how far it went, its deepest rut ({} where it solved no
    step)."""
    series = result.timeseries
    solved = series[series["status"] == STATUS_OK] if len(series) else series
    steady_from, reached = steady_start(scene, solved)
    steady = solved[solved["distance_m"] >= steady_from] if len(solved) else solved
    key = {}
    if len(steady):
        key = {
            "steady_from_m": steady_from,
            # False: the run ended before the rear wheel ran in the front wheel's steady rut; the steady_* values
            # are then its second half's, start-up included
            "steady_reached": reached,
            "steady_state_from_m": settled_distance(scene),  # where the steady state begins (reached or not)
            "steps": int(len(series)),
            "distance_m": float(series["distance_m"].iloc[-1]),
            "time_s": float(series["time_s"].iloc[-1]),
            "steady_effective_effort_N": float(steady["effective_effort_N"].mean()),
            "steady_sinkage_front_m": float(steady["sinkage_front_m"].mean()),
            "steady_sinkage_rear_m": float(steady["sinkage_rear_m"].mean()),
            "steady_total_sinkage_m": float(steady["total_sinkage_m"].mean()),
            "steady_front_load_N": float(steady["front_load_N"].mean()),
            "max_rut_depth_m": float(np.max(result.height_initial - result.final_state["height"])),
        }
    return key


def summarise(scene, backend, result: TraverseResult, *, complete: bool) -> dict:
    key = summarise_results(scene, result)
    vehicle = scene.vehicle
    import importlib.metadata as metadata

    versions = {"terrasim": __version__, "python": sys.version.split()[0], "numpy": np.__version__}
    for package in ("warp-lang", "taichi", "scipy", "pandas"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return {
        "format_version": FORMAT_VERSION,
        "complete": bool(complete),
        "status": result.status,
        "reason": result.reason,
        "scene": {"name": scene.name, "source": scene.source, "hash": scene.digest(), "content": scene.data},
        "layout": scene.spec.drive.layout,
        "soil_mode": scene.spec.drive.soil_mode,
        "vehicle": {"eccentricity": vehicle.eccentricity, "pull_height_m": vehicle.pull_height,
                    "weight_N": vehicle.weight, "wheelbase_m": vehicle.wheelbase,
                    "front_wheel_radius_m": vehicle.front_wheel.radius, "front_wheel_width_m": vehicle.front_wheel.width,
                    "rear_wheel_radius_m": vehicle.rear_wheel.radius, "rear_wheel_width_m": vehicle.rear_wheel.width},
        "track_y_m": 0.5 * scene.spec.terrain.width,
        "analytic": analytic_reference(scene),
        "results": key,
        "volume": result.volume,
        "timing": {"seconds": result.seconds, "steps_per_second": result.steps_per_second},
        "backend": {"name": backend.name, "device": backend.device},
        "versions": versions,
        "machine": {"platform": platform.platform(), "processor": platform.processor()},
    }


def analytic_reference(scene) -> dict:
    """The analytic vehicle (paper's readings, rear soil of Table 1) at the scene's first operating point: the eq 2
    rut and T_D that images and profiles draw for comparison, so rendering needs no solver."""
    from terrasim.vehicle.equilibrium import VehicleSolver
    from terrasim.vehicle.geometry import Layout
    from terrasim.vehicle.wheel_model import AnalyticWheelModel

    vehicle, spec = scene.vehicle, scene.spec
    slope = float(spec.terrain.slope_at(0.0))
    slip = spec.drive.slip_at(0.0)
    state = VehicleSolver(vehicle, Layout(spec.drive.layout), AnalyticWheelModel(scene.soils[0], vehicle.front_wheel),
                          AnalyticWheelModel(scene.rear_soil, vehicle.rear_wheel)).solve(slope, slip)
    value = lambda name: float(getattr(state, name)) if state.ok else None  # noqa: E731
    return {"slope_rad": slope, "slip": slip, "status": str(state.status[()]), "total_sinkage_m": value("total_sinkage"),
            "sinkage_front_m": value("sinkage_front"), "sinkage_rear_m": value("sinkage_rear"),
            "effective_effort_N": value("effort")}


def read_run(folder: str | Path) -> dict:
    """Read a run folder back; a missing file, an incomplete run or an unknown format version is an error that
    says which."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError("run folder", str(folder), "an existing folder written by terrasim run")
    missing = [name for name in RUN_FILES if not (folder / name).is_file()]
    if missing:
        raise InputError("run folder", str(folder), f"a complete run; missing: {', '.join(missing)}")
    summary = io.read_json(folder / "summary.json", "run folder", "a run's summary (JSON)")
    version = summary.get("format_version") if isinstance(summary, dict) else None
    if version != FORMAT_VERSION:
        raise InputError("run folder", str(folder), f"format version {FORMAT_VERSION} (this folder is version {version})")
    return {"summary": summary,
            "timeseries": io.read_checked(folder / "timeseries.parquet", pd.read_parquet, "run folder",
                                          "the run's time series (Parquet)"),
            "terrain": io.read_checked(folder / "terrain_final.npz", _arrays, "run folder", "the final terrain (.npz)"),
            "frames": io.read_checked(folder / "frames.npz", _arrays, "run folder", "the run's frames (.npz)")}


def _arrays(path: Path) -> dict:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}
