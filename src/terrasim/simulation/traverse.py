"""A vehicle driving along the soil grid: the transient traverse behind ``terrasim run``.

Each step the rear axle advances by the step length (at the vehicle speed V = kappa R omega, with R omega the
peripheral speed of Table 2), the front axle one wheelbase ahead; the vehicle's quasi-static equilibrium (eqs 1-9,
20-32) is solved with both wheels on the grid as it is now; then each wheel writes its rut over the stretch its
bottom dead centre passed in this step (``GridWheel.leave_rut``). So the rear wheel meets the rut the front wheel
left one wheelbase earlier (``memory`` mode), or, in ``paper`` mode, the rear (compacted) soil of Table 1 on a fresh
patch while still writing its rut into the grid. Terrain can change under the vehicle: the slope (a slope profile),
the surface (bumps, ditches, height maps: they pitch the vehicle through ``terrain_rise``), and the soil (patches).

The axle's two wheels are taken as equal: the grid holds one wheel track and each wheel carries half the axle load.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pandas as pd

from terrasim.analytic import WheelOptions, laws
from terrasim.kernels.grid_wheel import GridWheel, flat_patch_wheel
from terrasim.kernels.terrain import TerrainState, build_terrain
from terrasim.scene.scene import Scene, default_start
from terrasim.simulation import bulldozing
from terrasim.vehicle.equilibrium import STATUS_OK, VehicleSolver
from terrasim.vehicle.geometry import Layout

FORMAT_VERSION = 1
LEVEL = 1e-6  # |slope| [rad] below which the ground is called level in messages


@dataclasses.dataclass
class Checkpoint:
    """Everything a traverse needs to continue from ``step`` exactly as if it had not stopped (host data)."""

    step: int
    rear_x: float
    front_x: float
    inclination: float
    elapsed: float
    front_load_hint: float | None
    rows: list
    frames: list  # (time, rear x, front x, height (ny, nx))
    state: dict  # state arrays (ny, nx)
    volume: dict
    rut_written: dict  # {"front": x, "rear": x}: how far along x each wheel has written its rut [m]


@dataclasses.dataclass
class TraverseResult:
    """Everything a traverse produces (host arrays, SI)."""

    timeseries: pd.DataFrame
    frames_height: np.ndarray  # (frames, ny, nx) [m]
    frames_time: np.ndarray  # [s]
    frames_rear_x: np.ndarray  # [m]
    frames_front_x: np.ndarray  # [m]
    final_state: dict  # state arrays (ny, nx)
    height_initial: np.ndarray
    soil_index: np.ndarray
    cell_size: float
    origin: tuple
    status: str  # complete, immobilised, lift-off, ..., or interrupted
    reason: str
    volume: dict
    seconds: float
    steps_per_second: float


def run_traverse(scene: Scene, backend, *, progress=None, should_stop=None, max_steps: int | None = None,
                 resume: Checkpoint | None = None, on_checkpoint=None, checkpoint_every: int = 25) -> TraverseResult:
    """Drive the scene's vehicle along its terrain. ``progress(step, count)`` after each step; ``should_stop()``
    ends the run early (status ``interrupted``); ``max_steps`` shortens it (smoke tests). ``on_checkpoint(c)``
    receives a ``Checkpoint`` every ``checkpoint_every`` steps; ``resume`` continues from one, to the same result."""
    spec, vehicle = scene.spec, scene.vehicle
    terrain = spec.terrain
    cell = terrain.cell_size
    layout = Layout(spec.drive.layout)
    options = WheelOptions()
    model, state = build_terrain(backend, length=terrain.length, width=terrain.width, cell_size=cell,
                                 soils=scene.soils, soil_index=scene.soil_index, height=scene.heights)
    track_y = 0.5 * terrain.width
    step_length = spec.run.step_length or cell
    full_count = int(np.ceil(spec.run.distance / step_length - 1e-9))
    count = full_count if max_steps is None else min(full_count, max_steps)
    paper_rear = None
    # memory mode: both wheels on this grid, the pitch from where their axles stand; paper mode's rear wheel stands
    # on a patch of its own, so eq 1 (and the undeformed ground's rise) pitch the vehicle
    inclination_from = "axles" if spec.drive.soil_mode == "memory" else "sinkages"
    if spec.drive.soil_mode == "paper":
        paper_rear = flat_patch_wheel(backend, scene.rear_soil, vehicle.rear_wheel, cell, options, spec.run.samples)
    centre_heights = scene.heights[scene.heights.shape[0] // 2]
    x_cells = (np.arange(model.cell_count_x) + 0.5) * cell
    surface_at = lambda x: float(np.interp(x, x_cells, centre_heights))  # noqa: E731 - undeformed, on the track

    start = default_start(scene)
    rows, frames = [], []
    rear_x, front_x = start, start + vehicle.wheelbase
    inclination, elapsed, status, reason = 0.0, 0.0, "complete", ""
    volume = bulldozing.VolumeLedger()
    started = time.perf_counter()
    front_load_hint = None
    rut_written = None  # set at step 0: each wheel's exit point, where its rut starts
    first = 0
    if resume is not None:
        first, rear_x, front_x, inclination, elapsed = resume.step, resume.rear_x, resume.front_x, resume.inclination, \
            resume.elapsed
        front_load_hint, rows, frames = resume.front_load_hint, list(resume.rows), list(resume.frames)
        state = TerrainState(**{name: backend.from_numpy(value[None]) for name, value in resume.state.items()})
        volume = bulldozing.VolumeLedger(**resume.volume)
        rut_written = dict(resume.rut_written)
    for step in range(first, count + 1):
        travelled = rear_x - start
        slip = spec.drive.slip_at(travelled)
        slope = float(terrain.slope_at(0.5 * (rear_x + front_x)))
        front = GridWheel(model, state, vehicle.front_wheel, (front_x, track_y), options, spec.run.samples)
        rear = paper_rear or GridWheel(model, state, vehicle.rear_wheel, (rear_x, track_y), options, spec.run.samples)
        solver = VehicleSolver(vehicle, layout, front, rear, inclination_from=inclination_from)
        solved = solver.solve(slope, slip, terrain_rise=surface_at(front_x) - surface_at(rear_x),
                              front_load_hint=front_load_hint)
        row = _row(step, elapsed, travelled, rear_x, front_x, slope, solved)
        rows.append(row)
        if solved.status[()] != STATUS_OK:
            status, reason = str(solved.status[()]), str(solved.reason[()])
            frames.append((elapsed, rear_x, front_x, backend.to_numpy(state.height)[0].copy()))  # where it stopped
            break
        front_load_hint = float(solved.front_load)
        verdict = str(solved.verdict[()])
        if verdict in ("cannot-climb", "slides") and spec.run.stop_when_immobilised:
            status, reason = "immobilised", _immobilised_reason(verdict, slope)
        # Each wheel writes its rut where its exit point (theta = -theta_r, a few mm behind bottom dead centre)
        # passed since its last write: cells still in the exit contact keep carrying the wheel, as in steady
        # rolling. The stretch starts where the last one ended, so no cell is skipped when the exit point jumps
        # (an exit angle that changes with the soil, a front axle that moves with the inclination).
        front_exit = front_x - vehicle.front_wheel.radius * np.sin(float(solved.wheel_front.exit_angle[0]))
        rear_exit = rear_x - vehicle.rear_wheel.radius * np.sin(float(solved.wheel_rear.exit_angle[0]))
        if rut_written is None:
            rut_written = {"front": front_exit, "rear": rear_exit}
        front_passed, rear_passed = _passed(rut_written, "front", front_exit), _passed(rut_written, "rear", rear_exit)
        if step > 0:
            previous = state
            state = front.leave_rut(solved.wheel_front, passed=front_passed, state=state)
            rear_solution = solved.wheel_rear
            if paper_rear is not None:  # the rear wheel's rut, at its sinkage below the grid's present surface
                rear_real = GridWheel(model, state, vehicle.rear_wheel, (rear_x, track_y), options, spec.run.samples)
                surface = rear_real.surface_ahead(state)
                rear_solution = dataclasses.replace(
                    rear_solution, axle_height=surface + vehicle.rear_wheel.radius - rear_solution.sinkage_static)
                rear = rear_real
            state = rear.leave_rut(rear_solution, passed=rear_passed, state=state)
            if spec.bulldozing.enabled:
                state = bulldozing.redistribute(backend, model, previous, state, spec.bulldozing, track_y,
                                                max(vehicle.front_wheel.width, vehicle.rear_wheel.width),
                                                front_x + vehicle.front_wheel.radius, volume)
        if step % spec.run.frame_every == 0 or status != "complete" or step == count:
            frames.append((elapsed, rear_x, front_x, backend.to_numpy(state.height)[0].copy()))
        if progress:
            progress(step, count)
        if status != "complete":
            break
        if should_stop and should_stop():
            status, reason = "interrupted", "stopped before the end of the run"
            break
        inclination = float(solved.inclination)
        speed = float(laws.travel_ratio(slip)) * vehicle.speed  # V = kappa R omega
        elapsed += step_length / speed
        rear_x += step_length
        front_x = rear_x + vehicle.wheelbase * np.cos(inclination)
        if on_checkpoint and (step + 1) % checkpoint_every == 0 and step < count:
            on_checkpoint(Checkpoint(step + 1, rear_x, front_x, inclination, elapsed, front_load_hint, list(rows),
                                     list(frames), {k: v[0] for k, v in state.to_numpy(backend).items()},
                                     dataclasses.asdict(volume), dict(rut_written)))
    seconds = time.perf_counter() - started
    if status == "complete" and count < full_count:
        status, reason = "max-steps", f"stopped at max_steps = {count}: {count} of {full_count} steps run"
    final = {name: value[0] for name, value in state.to_numpy(backend).items()}
    volume.close(scene.heights, final["height"], cell)
    times, rears, fronts, heights = zip(*frames)
    return TraverseResult(
        timeseries=pd.DataFrame(rows), frames_height=np.stack(heights), frames_time=np.array(times),
        frames_rear_x=np.array(rears), frames_front_x=np.array(fronts), final_state=final,
        height_initial=scene.heights, soil_index=scene.soil_index, cell_size=cell, origin=(0.0, 0.0),
        status=status, reason=reason, volume=volume.summary(), seconds=seconds,
        steps_per_second=len(rows) / seconds if seconds > 0 else float("nan"),
    )


def _immobilised_reason(verdict: str, slope: float) -> str:
    """Why a vehicle is immobilised, in the words of where it is (a slope up or down, or level ground)."""
    if verdict == "slides":
        return "T_B > 0: the brakes cannot hold the vehicle on this slope"
    where = "climb this slope" if slope > LEVEL else "pull on level ground" if slope >= -LEVEL else "pull down this slope"
    return f"T_D < 0: the vehicle cannot {where} at the commanded slip (its resistance exceeds its thrust)"


def _passed(written: dict, wheel: str, exit_x: float) -> tuple[float, float]:
    """The stretch along x [m] a wheel's exit point passed since its last write, and the new written end. An exit
    point that moved back (a growing exit angle) writes nothing and leaves the end where it was."""
    start = written[wheel]
    written[wheel] = max(start, exit_x)
    return start, written[wheel]


def _row(step, elapsed, travelled, rear_x, front_x, slope, solved) -> dict:
    value = lambda name: float(np.asarray(getattr(solved, name)))  # noqa: E731
    return {
        "step": step, "time_s": elapsed, "distance_m": travelled, "rear_x_m": rear_x, "front_x_m": front_x,
        "slope_rad": slope, "slip": value("slip"), "front_load_N": value("front_load"), "rear_load_N": value("rear_load"),
        "inclination_rad": value("inclination"), "sinkage_front_m": value("sinkage_front"),
        "sinkage_rear_m": value("sinkage_rear"), "recovery_front_m": value("recovery_front"),
        "recovery_rear_m": value("recovery_rear"), "total_sinkage_m": value("total_sinkage"),
        "slip_front": value("slip_front"), "slip_rear": value("slip_rear"),
        "torque_front_Nm": value("torque_front"), "torque_rear_Nm": value("torque_rear"),
        "effort_front_N": value("effort_front"), "effort_rear_N": value("effort_rear"),
        "effective_effort_N": value("effort"), "status": str(solved.status[()]), "reason": str(solved.reason[()]),
        "verdict": str(solved.verdict[()]),
        "axle_height_front_m": _axle(solved.wheel_front), "axle_height_rear_m": _axle(solved.wheel_rear),
    }


def _axle(solution) -> float:
    """The grid axle height of a wheel solution [m] (NaN for a model without one): the static balance's, its rim s0
    below the surface it meets. Eq 1's axle (a whole sinkage s = s0 + s_s below) lies a slip sinkage lower; the
    renders draw the wheels there (``terrasim.render.mesh.drawn_axle_heights``)."""
    axle = getattr(solution, "axle_height", None)
    return float(np.asarray(axle).reshape(-1)[0]) if axle is not None else float("nan")


__all__ = ["run_traverse", "TraverseResult", "Checkpoint", "FORMAT_VERSION", "TerrainState"]
