"""A vehicle driving along the soil grid: the transient traverse behind ``terrasim run``.

Each step the rear axle advances by the step length (at the vehicle speed V = kappa R omega, with R omega the
peripheral speed of Table 2), the front axle one wheelbase ahead; the vehicle's quasi-static equilibrium (eqs 1-9,
20-32) is solved with both wheels on the grid as it is now; then each wheel writes its rut over the stretch its
exit point passed since its last write (``GridWheel.leave_rut``). So the rear wheel meets the rut the front wheel
left one wheelbase earlier (``memory`` mode), or, in ``paper`` mode, the rear (compacted) soil of Table 1 on a fresh
patch while still writing its rut into the grid. Terrain can change under the vehicle: the slope (a slope profile),
the surface (bumps, ditches, height maps: the axles stand on them, and in paper mode eq 1 takes their rise,
``terrain_rise``), and the soil (patches). ``Traverse`` steps it; ``run_traverse`` is the loop around it.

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
    # a particle run's end: positions, velocities, the bodies' table, its lattice spacing (``particles.png``)
    particles: dict | None = None


@dataclasses.dataclass
class TraverseState:
    """What a traverse carries from one step to the next: per world, arrays with a leading world dimension (one
    world for ``terrasim run``; the batched traverse holds many), the terrain's state on the backend."""

    step: int  # the next step to solve
    rear_x: np.ndarray  # (worlds,) rear axle along the terrain [m]
    front_x: np.ndarray  # (worlds,) front axle [m]
    inclination: np.ndarray  # (worlds,) theta_t of the last solve [rad]
    elapsed: np.ndarray  # (worlds,) time travelled [s]
    front_load_hint: np.ndarray  # (worlds,) the last solve's W_f, where the next one starts [N]; NaN before any
    rut_written: np.ndarray  # (worlds, 2) how far along x the front, rear wheel wrote their rut [m]; NaN before any
    terrain: TerrainState  # (worlds, ny, nx)

    @property
    def worlds(self) -> int:
        return int(self.rear_x.shape[0])


class Traverse:
    """The scene's vehicle driving along its terrain, a step at a time.

    ``step()`` solves the vehicle's equilibrium where it stands (both wheels on the grid as it is now), lets each
    wheel leave its rut, records the step's row (and a frame every ``run.frame_every`` steps) and advances the rear
    axle by the step length; ``done`` once the run has ended (its distance, ``max_steps``, an immobilised vehicle
    or an equilibrium that does not exist). ``checkpoint()`` holds everything needed to go on, and
    ``Traverse.resume(scene, backend, checkpoint)`` goes on to the result an uninterrupted run gives.
    """

    def __init__(self, scene: Scene, backend, *, max_steps: int | None = None):
        spec, vehicle = scene.spec, scene.vehicle
        terrain = spec.terrain
        self.scene, self.backend = scene, backend
        self.options = WheelOptions()
        self.layout = Layout(spec.drive.layout)
        self.model, terrain_state = build_terrain(backend, length=terrain.length, width=terrain.width,
                                                  cell_size=terrain.cell_size, soils=scene.soils,
                                                  soil_index=scene.soil_index, height=scene.heights)
        self.track_y = 0.5 * terrain.width
        self.step_length = spec.run.step_length or terrain.cell_size
        self.full_count = int(np.ceil(spec.run.distance / self.step_length - 1e-9))
        self.count = self.full_count if max_steps is None else min(self.full_count, max_steps)
        # memory mode: both wheels on this grid, the pitch from where their axles stand; paper mode's rear wheel
        # stands on a patch of its own, so eq 1 (and the undeformed ground's rise) pitch the vehicle
        self.inclination_from = "axles" if spec.drive.soil_mode == "memory" else "sinkages"
        self.paper_rear = None
        if spec.drive.soil_mode == "paper":
            self.paper_rear = flat_patch_wheel(backend, scene.rear_soil, vehicle.rear_wheel, terrain.cell_size,
                                               self.options, spec.run.samples)
        self._centre_heights = scene.heights[scene.heights.shape[0] // 2]
        self._x_cells = (np.arange(self.model.cell_count_x) + 0.5) * terrain.cell_size
        self.start = default_start(scene)
        one = lambda value: np.array([value], dtype=float)
        self.state = TraverseState(step=0, rear_x=one(self.start), front_x=one(self.start + vehicle.wheelbase),
                                   inclination=one(0.0), elapsed=one(0.0), front_load_hint=one(np.nan),
                                   rut_written=np.full((1, 2), np.nan), terrain=terrain_state)
        self.rows, self.frames = [], []  # frames: (time, rear x, front x, height (ny, nx))
        self.volume = bulldozing.VolumeLedger()
        self.status, self.reason = None, ""  # None while running
        self._started = time.perf_counter()

    @classmethod
    def resume(cls, scene: Scene, backend, checkpoint: Checkpoint, *, max_steps: int | None = None) -> Traverse:
        """The traverse at ``checkpoint``, to go on from there."""
        traverse = cls(scene, backend, max_steps=max_steps)
        one = lambda value: np.array([np.nan if value is None else value], dtype=float)
        rut = checkpoint.rut_written
        traverse.state = TraverseState(
            step=checkpoint.step, rear_x=one(checkpoint.rear_x), front_x=one(checkpoint.front_x),
            inclination=one(checkpoint.inclination), elapsed=one(checkpoint.elapsed),
            front_load_hint=one(checkpoint.front_load_hint), rut_written=np.array([[rut["front"], rut["rear"]]]),
            terrain=TerrainState(**{name: backend.from_numpy(value[None]) for name, value in checkpoint.state.items()}))
        traverse.rows, traverse.frames = list(checkpoint.rows), list(checkpoint.frames)
        traverse.volume = bulldozing.VolumeLedger(**checkpoint.volume)
        return traverse

    @property
    def done(self) -> bool:
        return self.status is not None

    def checkpoint(self) -> Checkpoint:
        """Everything needed to go on from here (host data; one world)."""
        state = self.state
        hint = float(state.front_load_hint[0])
        return Checkpoint(state.step, float(state.rear_x[0]), float(state.front_x[0]), float(state.inclination[0]),
                          float(state.elapsed[0]), None if np.isnan(hint) else hint, list(self.rows),
                          list(self.frames), {k: v[0] for k, v in state.terrain.to_numpy(self.backend).items()},
                          dataclasses.asdict(self.volume),
                          {"front": float(state.rut_written[0, 0]), "rear": float(state.rut_written[0, 1])})

    def stop(self, status: str, reason: str) -> None:
        """End the run here (``interrupted``: stopped from outside)."""
        self.status, self.reason = status, reason

    def step(self) -> dict:
        """Solve, leave the ruts, record and advance one step; returns the step's row."""
        state = self.state
        step, rear_x, front_x = state.step, float(state.rear_x[0]), float(state.front_x[0])
        front, rear, solved, slip, slope = self._solve(rear_x, front_x)
        row = _row(step, float(state.elapsed[0]), rear_x - self.start, rear_x, front_x, slope, solved)
        self.rows.append(row)
        if solved.status[()] != STATUS_OK:
            self.stop(str(solved.status[()]), str(solved.reason[()]))
            self._frame()  # where it stopped
            return row
        state.front_load_hint[0] = float(solved.front_load)
        verdict = str(solved.verdict[()])
        if verdict in ("cannot-climb", "slides") and self.scene.spec.run.stop_when_immobilised:
            self.stop("immobilised", immobilised_reason(verdict, slope))
        self._leave_ruts(front, rear, solved, step, rear_x, front_x)
        if step % self.scene.spec.run.frame_every == 0 or self.done or step == self.count:
            self._frame()
        if self.done:
            return row
        if step == self.count:
            self.stop("complete" if self.count == self.full_count else "max-steps",
                      "" if self.count == self.full_count else
                      f"stopped at max_steps = {self.count}: {self.count} of {self.full_count} steps run")
            return row
        self._advance(float(solved.inclination), slip)
        return row

    def _solve(self, rear_x: float, front_x: float):
        """The vehicle's equilibrium with its axles at rear_x, front_x on the terrain as it is now."""
        spec, vehicle = self.scene.spec, self.scene.vehicle
        model, terrain, samples = self.model, self.state.terrain, spec.run.samples
        slip = spec.drive.slip_at(rear_x - self.start)
        slope = float(spec.terrain.slope_at(0.5 * (rear_x + front_x)))
        front = GridWheel(model, terrain, vehicle.front_wheel, (front_x, self.track_y), self.options, samples)
        rear = self.paper_rear or GridWheel(model, terrain, vehicle.rear_wheel, (rear_x, self.track_y), self.options,
                                            samples)
        solver = VehicleSolver(vehicle, self.layout, front, rear, inclination_from=self.inclination_from)
        hint = float(self.state.front_load_hint[0])
        solved = solver.solve(slope, slip, terrain_rise=self._surface_at(front_x) - self._surface_at(rear_x),
                              front_load_hint=None if np.isnan(hint) else hint)
        return front, rear, solved, slip, slope

    def _surface_at(self, x: float) -> float:
        """The undeformed surface on the track's centre line at x [m]."""
        return float(np.interp(x, self._x_cells, self._centre_heights))

    def _leave_ruts(self, front, rear, solved, step: int, rear_x: float, front_x: float) -> None:
        """Each wheel writes its rut where its exit point (theta = -theta_r, a few mm behind bottom dead centre)
        passed since its last write: cells still in the exit contact keep carrying the wheel, as in steady rolling.
        The stretch starts where the last one ended, so no cell is skipped when the exit point jumps (an exit angle
        that changes with the soil, a front axle that moves with the inclination)."""
        state, vehicle, spec = self.state, self.scene.vehicle, self.scene.spec
        exits = (front_x - vehicle.front_wheel.radius * np.sin(float(solved.wheel_front.exit_angle[0])),
                 rear_x - vehicle.rear_wheel.radius * np.sin(float(solved.wheel_rear.exit_angle[0])))
        written = state.rut_written[0]
        if np.isnan(written).any():  # the first step: each rut starts at its wheel's exit point
            written[:] = exits
        front_passed, rear_passed = (_passed(written, wheel, exit_x) for wheel, exit_x in enumerate(exits))
        if step == 0:
            return
        previous = terrain = state.terrain
        terrain = front.leave_rut(solved.wheel_front, passed=front_passed, state=terrain)
        rear_solution = solved.wheel_rear
        if self.paper_rear is not None:  # the rear wheel's rut, at its sinkage below the grid's present surface
            rear = GridWheel(self.model, terrain, vehicle.rear_wheel, (rear_x, self.track_y), self.options,
                             spec.run.samples)
            rear_solution = dataclasses.replace(rear_solution, axle_height=rear.surface_ahead(terrain)
                                                + vehicle.rear_wheel.radius - rear_solution.sinkage_static)
        terrain = rear.leave_rut(rear_solution, passed=rear_passed, state=terrain)
        if spec.bulldozing.enabled:
            terrain = bulldozing.redistribute(self.backend, self.model, previous, terrain, spec.bulldozing,
                                              self.track_y, max(vehicle.front_wheel.width, vehicle.rear_wheel.width),
                                              front_x + vehicle.front_wheel.radius, self.volume)
        state.terrain = terrain

    def _frame(self) -> None:
        state = self.state
        self.frames.append((float(state.elapsed[0]), float(state.rear_x[0]), float(state.front_x[0]),
                            self.backend.to_numpy(state.terrain.height)[0].copy()))

    def _advance(self, inclination: float, slip: float) -> None:
        """The rear axle a step on, at the vehicle's speed V = kappa R omega; the front axle a wheelbase ahead."""
        state, vehicle = self.state, self.scene.vehicle
        state.inclination[0] = inclination
        state.elapsed[0] += self.step_length / (float(laws.travel_ratio(slip)) * vehicle.speed)
        state.rear_x[0] += self.step_length
        state.front_x[0] = state.rear_x[0] + vehicle.wheelbase * np.cos(inclination)
        state.step += 1

    def result(self) -> TraverseResult:
        """Everything the run produced (host arrays)."""
        seconds = time.perf_counter() - self._started
        final = {name: value[0] for name, value in self.state.terrain.to_numpy(self.backend).items()}
        self.volume.close(self.scene.heights, final["height"], self.model.cell_size)
        times, rears, fronts, heights = zip(*self.frames)
        return TraverseResult(
            timeseries=pd.DataFrame(self.rows), frames_height=np.stack(heights), frames_time=np.array(times),
            frames_rear_x=np.array(rears), frames_front_x=np.array(fronts), final_state=final,
            height_initial=self.scene.heights, soil_index=self.scene.soil_index, cell_size=self.model.cell_size,
            origin=(0.0, 0.0), status=self.status or "interrupted", reason=self.reason, volume=self.volume.summary(),
            seconds=seconds, steps_per_second=len(self.rows) / seconds if seconds > 0 else float("nan"))


def run_traverse(scene: Scene, backend, *, progress=None, should_stop=None, max_steps: int | None = None,
                 resume: Checkpoint | None = None, on_checkpoint=None, checkpoint_every: int = 25) -> TraverseResult:
    """Drive the scene's vehicle along its terrain: the time series (SI: s, m, N, N m, rad per its columns' names)
    and the terrain it leaves [m]. ``progress(step, count)`` after each step; ``should_stop()``
    ends the run early (status ``interrupted``); ``max_steps`` shortens it (smoke tests). ``on_checkpoint(c)``
    receives a ``Checkpoint`` every ``checkpoint_every`` steps; ``resume`` continues from one, to the same result."""
    traverse = Traverse(scene, backend, max_steps=max_steps) if resume is None else \
        Traverse.resume(scene, backend, resume, max_steps=max_steps)
    while not traverse.done:
        step = traverse.state.step
        traverse.step()
        if progress:
            progress(step, traverse.count)
        if traverse.done:
            break
        if should_stop and should_stop():
            traverse.stop("interrupted", "stopped before the end of the run")
            break
        if on_checkpoint and traverse.state.step % checkpoint_every == 0:
            on_checkpoint(traverse.checkpoint())
    return traverse.result()


def immobilised_reason(verdict: str, slope: float) -> str:
    """Why a vehicle is immobilised, in the words of where it is (a slope up or down, or level ground)."""
    if verdict == "slides":
        return "T_B > 0: the brakes cannot hold the vehicle on this slope"
    where = "climb this slope" if slope > LEVEL else "pull on level ground" if slope >= -LEVEL else "pull down this slope"
    return f"T_D < 0: the vehicle cannot {where} at the commanded slip (its resistance exceeds its thrust)"


def _passed(written: np.ndarray, wheel: int, exit_x: float) -> tuple[float, float]:
    """The stretch along x [m] a wheel's exit point passed since its last write (``written[wheel]``, which moves to
    its new end). An exit point that moved back (a growing exit angle) writes nothing."""
    start = float(written[wheel])
    written[wheel] = max(start, exit_x)
    return start, float(written[wheel])


def _row(step, elapsed, travelled, rear_x, front_x, slope, solved) -> dict:
    value = lambda name: float(np.asarray(getattr(solved, name)))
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


__all__ = ["FORMAT_VERSION", "Checkpoint", "TerrainState", "Traverse", "TraverseResult", "TraverseState", "run_traverse"]
