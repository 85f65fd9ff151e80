"""The two-axle vehicle in the particle soil (MLS-MPM sand, ``terrasim.particles``): ``terrasim run`` with
``run.model = "particles"``.

One wheel track of the scene's vehicle in a bin of sand cut to its travel: the front and rear wheels are rigid
cylinders (``particles/wheel.py``) one wheelbase apart on one track, so the rear meets the sand the front has pressed,
sheared and pushed aside. A powered (or braked) axle runs at the drive's slip (R omega the vehicle's peripheral
speed, G at V = kappa R omega, eqs 3, 4); a towed axle's wheel (RWD, FWD, RWB, FWB) turns freely under the soil's
moment (``particles.wheel_inertia``), its slip what it takes; each wheel free vertically under its share of its
axle's load. The axle loads follow the
wheels' measured forces row by row: W_f from the moment balance about the rear axle (eq 9, ``axle_moment``) with the
row's efforts and the inclination the axles' heights give, W_r = W cos(beta) - W_f (eq 8); quasi-static load transfer,
the chassis' pitch dynamics left out. A slope tilts gravity in the bin's frame (x up the slope).

Phases as the single-wheel rig's (``particles/rig.py``): the sand settles (damped), both wheels are lowered under
their static loads (ramped, damped), then driven for ``run.distance``; each row of the time series is the mean of a
``particles.window`` of time. The rut surface is the top of the particles in each lattice column (frames through the
drive, the final one), so ``render`` and ``report`` draw the run as a grid run's; ``particles.png`` is the particles
of the track's mid-plane at the end, coloured by speed.

    result = run_particle_traverse(scene)          # a TraverseResult
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pandas as pd

from terrasim import io
from terrasim.analytic import laws
from terrasim.errors import InputError, TerrasimError, check_range, named_as
from terrasim.kernels.memory import device_memory_of, physical_memory
from terrasim.particles import layout as L
from terrasim.particles.backends import get_particle_backend
from terrasim.particles.material import SandMaterial
from terrasim.particles.model import GRAVITY, Lattice, ParticleModel, per_axis, seed_box, settled_surface
from terrasim.particles.rig import advance, body_fields, check_chunk, ramp_loads
from terrasim.particles.simulation import ParticleRun
from terrasim.particles.time_step import free_fall_speed
from terrasim.particles.wheel import ParticleWheel
from terrasim.scene.scene import Scene
from terrasim.simulation.bulldozing import VolumeLedger
from terrasim.simulation.outputs import settled_distance
from terrasim.simulation.scm_traverse import check_plane_terrain
from terrasim.simulation.traverse import TraverseResult, immobilised_reason
from terrasim.vehicle.equilibrium import axle_moment, effort_verdict
from terrasim.vehicle.geometry import Layout

LOWER_TIME = 0.2  # s: both wheels' loads ramped over its first half, then held (the rig's)
FRONT, REAR = 0, 1  # the bodies' rows
# the particles' own names -> the scene's fields
SCENE_FIELDS = {"material.young_modulus": "particles.young_modulus",
                "material.poisson_ratio": "particles.poisson_ratio", "material.density": "particles.density",
                "material.cohesion": "particles.cohesion",
                "material.fit": "particles.fit", "material.friction_angle": "terrain.soil",
                "wheel.friction": "particles.rim_friction", "wheel.slip": "drive.slip", "wheel.speed": "vehicle.speed",
                "backend": "particles.backend", "device": "run.device", "particles": "particles.cell_size"}


@dataclasses.dataclass
class ParticleCheckpoint:
    """A particle traverse after ``step`` rows of its drive: the run's ``snapshot`` (``ParticleRun.snapshot``), the
    rows and frames so far, and what the drive's setup computed (the initial surface, the settled surface's height,
    the drive's start, the front axle's load for the next row, each rim's deepest centre), its wall ``seconds``."""

    step: int
    snapshot: dict
    rows: list
    frames: list  # (time, rear_x, front_x, height)
    height_initial: np.ndarray
    surface_z: float
    drive_start: float
    front_load: float
    inside: np.ndarray
    seconds: float
    plan: dict  # what fixes the run's steps (``ParticleTraverse.plan``): a resume must share it


class ParticleTraverse:
    """The scene's vehicle in the particle soil; ``run()`` gives a ``TraverseResult``.

    Supported scenes (else an ``InputError`` naming the field): one soil on a level or constant-slope terrain (its
    friction angle atan m_f the sand's), memory mode, a constant slip, no bulldozing (the particles bulldoze
    themselves)."""

    def __init__(self, scene: Scene, *, max_steps: int | None = None):
        with named_as(SCENE_FIELDS):
            self._build(scene, max_steps)

    def _build(self, scene: Scene, max_steps: int | None) -> None:
        self.scene = scene
        spec, vehicle, options = scene.spec, scene.vehicle, scene.spec.particles
        check_plane_terrain(scene, "particles")
        self.layout = Layout(spec.drive.layout)
        self.towed = (not self.layout.front_powered, not self.layout.rear_powered)
        self.wheel_inertia = float(options.wheel_inertia)
        self.cell = check_range("particles.cell_size", options.cell_size, low=0.0, low_open=True,
                                high=0.25 * min(vehicle.front_wheel.radius, vehicle.rear_wheel.radius))
        soil = scene.soils[0]
        cohesion = soil.cohesion if options.cohesion is None else options.cohesion
        self.material = SandMaterial(density=options.density, young_modulus=options.young_modulus,
                                     poisson_ratio=options.poisson_ratio, friction_angle=soil.friction_angle,
                                     cohesion=cohesion, fit=options.fit)
        self.slope = float(spec.terrain.slope_at(0.0))
        self.per_axle = vehicle.wheels_per_axle
        self.weight_normal = vehicle.weight * math.cos(self.slope)
        self.slip = float(spec.drive.slip)
        self.speed = float(laws.travel_ratio(self.slip)) * vehicle.speed  # V of G, eqs 3, 4
        self.window, self.distance = float(options.window), float(spec.run.distance)
        # the rig's wheel takes i = 1 - V / (R omega) for both signs; omega = the peripheral speed over R
        rig_slip = 1.0 - self.speed / vehicle.speed
        self.front_load = self._front_load(0.0, 0.0, 0.0)  # before any pull: eq 9 with T_D = 0 on the slope
        # a towed wheel starts rolling without slip, then turns under the soil's moment
        self.wheels = [ParticleWheel(radius=w.radius, width=w.width, load=load / self.per_axle, speed=self.speed,
                                     slip=0.0 if towed else rig_slip, friction=options.rim_friction)
                       for w, load, towed in ((vehicle.front_wheel, self.front_load, self.towed[FRONT]),
                                              (vehicle.rear_wheel, self.weight_normal - self.front_load,
                                               self.towed[REAR]))]
        margin = 2.0 * self.cell
        front, rear = vehicle.front_wheel, vehicle.rear_wheel
        # whole cells: the bin's walls on lattice nodes, its columns the lattice's
        whole = lambda size: self.cell * math.ceil(size / self.cell - 1e-9)  # noqa: E731
        width = check_range("particles.bin_width", options.bin_width, low=max(front.width, rear.width) + 2.0 * margin)
        check_range("particles.bin_depth", options.bin_depth, low=0.5 * max(front.radius, rear.radius))
        for wheel in self.wheels:
            wheel.check_stiffness(self.material)
        headroom = 0.5 * max(front.radius, rear.radius)
        speed_bound = max(2.0 * max(w.rim_speed for w in self.wheels),
                          free_fall_speed(GRAVITY, options.bin_depth + headroom))
        gravity = (-GRAVITY * math.sin(self.slope), 0.0, -GRAVITY * math.cos(self.slope))  # x up the slope
        probe = Lattice.around((1.0, 1.0, 1.0), self.cell, headroom=headroom)
        dt = ParticleModel(probe, self.material, options.particles_per_axis, speed_bound=speed_bound).dt
        self.steps_per_row = max(int(round(self.window / dt)), 1)
        row_travel = self.speed * self.steps_per_row * dt
        self.full_rows = int(math.ceil(self.distance / row_travel - 1e-9))
        self.row_count = self.full_rows if max_steps is None else min(self.full_rows, int(max_steps))
        travel = self.full_rows * row_travel  # the rows may pass the distance by one row's travel
        length = whole(margin + rear.radius + vehicle.wheelbase + travel + 1.5 * front.radius + margin)
        self.bin_size = (length, whole(width), whole(options.bin_depth))
        lattice = Lattice.around(self.bin_size, self.cell, headroom=headroom)
        mode = math.pi * self.material.wave_speed / (2.0 * self.bin_size[2])  # the column's first mode [rad/s]
        parked = lambda w: w.body((0.0, 0.5 * self.bin_size[1], self.bin_size[2] + 2.0 * w.radius), self.cell,  # noqa: E731
                                  rolling=False, load_share=0.0, contact=False)
        self.model = ParticleModel(lattice, self.material, options.particles_per_axis, gravity=gravity,
                                   damping=2.0 * mode, bodies=tuple(parked(w) for w in self.wheels),
                                   speed_bound=speed_bound, dt=dt)
        self.settle_time = 12.0 * self.bin_size[2] / self.material.wave_speed
        self.rear_start = lattice.inner_low[0] + margin + rear.radius
        self.backend = get_particle_backend(options.backend, spec.run.device)
        spacing = np.array(self.bin_size) / (self.cell / np.array(per_axis(options.particles_per_axis), dtype=float))
        count = int(np.prod(np.round(spacing)))  # what seed_box will make, checked before it is made
        self.model.check_fits(count, _memory(self.backend.device))

    def _front_load(self, pull_front: float, effort: float, theta: float) -> float:
        """W_f: the root of eq 9 (linear in W_f) at the front axle's n F_x ``pull_front``, the total effort T_D and
        the inclination ``theta``; the front's effort is n F_x - W_f tan(beta) (eq 5)."""
        vehicle, tan_beta = self.scene.vehicle, math.tan(self.slope)
        moment = lambda w_f: axle_moment(vehicle, w_f, pull_front - w_f * tan_beta, effort, theta,  # noqa: E731
                                         self.slope, vehicle.eccentricity, vehicle.pull_height)
        at_zero, at_one = moment(0.0), moment(1.0)
        return float(-at_zero / (at_one - at_zero))

    # the surface -----------------------------------------------------------------------------------------------------
    def _columns(self) -> tuple[int, int]:
        return int(round(self.bin_size[1] / self.cell)), int(round(self.bin_size[0] / self.cell))

    def surface(self, position: np.ndarray) -> np.ndarray:
        """The top of the sand over each lattice column of the bin (ny, nx) [m above the floor]: the highest particle
        centre in it, plus half a particle's spacing (its own volume's top)."""
        low = self.model.lattice.inner_low
        ny, nx = self._columns()
        i = np.clip(((position[:, 0] - low[0]) / self.cell).astype(int), 0, nx - 1)
        j = np.clip(((position[:, 1] - low[1]) / self.cell).astype(int), 0, ny - 1)
        top = np.full((ny, nx), 0.0)
        np.maximum.at(top, (j, i), position[:, 2].astype(float) - low[2])
        return top + 0.5 * self.cell / per_axis(self.model.particles_per_axis)[2]

    # the run ---------------------------------------------------------------------------------------------------------
    def run(self, progress=None, should_stop=None, resume: ParticleCheckpoint | None = None, on_checkpoint=None,
            checkpoint_every: int = 25) -> TraverseResult:
        """The traverse (``progress(row, rows)`` after each row, ``should_stop()`` before each); from ``resume``,
        where given, on from its row; ``on_checkpoint(ParticleCheckpoint)`` every ``checkpoint_every`` rows."""
        started = time.perf_counter() - (resume.seconds if resume is not None else 0.0)
        report = progress or (lambda row, rows: None)
        stop = should_stop or (lambda: False)
        options, low = self.scene.spec.particles, self.model.lattice.inner_low
        position = seed_box(low, low + np.array(self.bin_size), self.cell, options.particles_per_axis)
        run = ParticleRun(self.backend, self.model, position)
        if resume is None:
            height_initial = self._set_down(run, position)
            rows, frames = [], [(0.0, self.rear_start, self.rear_start + self.scene.vehicle.wheelbase,
                                 height_initial)]
            inside = np.full(len(self.wheels), -np.inf)  # each rim's deepest particle centre inside it [m]
        else:
            self._check_resume(resume, int(position.shape[0]))
            run.restore(resume.snapshot)
            height_initial, self.surface_z = resume.height_initial, resume.surface_z
            self.drive_start, self.front_load = resume.drive_start, resume.front_load
            rows, frames, inside = list(resume.rows), list(resume.frames), np.array(resume.inside, dtype=float)
        status, reason = "complete", ""
        frame_every = self.scene.spec.run.frame_every
        for row in range(len(rows), self.row_count):
            if stop():
                status, reason = "interrupted", "stopped on request"
                break
            try:
                records = run.run(self.steps_per_row)
                check_chunk(run, inside)
            except TerrasimError as error:  # the physics ended it: the rows so far are kept
                status, reason = "failed", str(error)
                break
            values = self._row(row, records)
            rows.append(values)
            report(row, self.row_count)
            status, reason = self._transfer_load(run, values)
            last = status != "complete" or row + 1 == self.row_count
            if (row + 1) % frame_every == 0 or last:
                frames.append((values["time_s"], values["rear_x_m"], values["front_x_m"],
                               self.surface(run.positions())))
            if status != "complete":
                break
            if on_checkpoint is not None and not last and (row + 1) % checkpoint_every == 0:
                on_checkpoint(ParticleCheckpoint(row + 1, run.snapshot(), list(rows), list(frames), height_initial,
                                                 self.surface_z, self.drive_start, self.front_load, inside.copy(),
                                                 time.perf_counter() - started, self.plan(int(position.shape[0]))))
        return self._result(run, position, rows, frames, height_initial, inside, status, reason, started)

    def plan(self, particles: int) -> dict:
        """What fixes the run's steps and arrays (a checkpoint's must match to be resumed): the particle count, the
        time step, the steps a row, the bin, the bodies, the backend and its device."""
        return {"particles": particles, "dt": self.model.dt, "steps_per_row": self.steps_per_row,
                "bin": [float(v) for v in self.bin_size], "bodies": len(self.wheels), "backend": self.backend.name,
                "device": self.backend.device}

    def _check_resume(self, resume: ParticleCheckpoint, particles: int) -> None:
        """An ``InputError`` where ``resume`` is not a checkpoint this run can go on from."""
        differs = io.differing_settings(resume.plan, self.plan(particles))
        if differs:
            key, held, here = differs[0]
            raise InputError("--resume", key, f"a checkpoint of this run's steps (it holds {key} = {held!r}, this run "
                             f"has {here!r}: written by another terrasim version; delete the folder's checkpoint.npz "
                             "to start again)")
        if resume.step > self.row_count:
            raise InputError("--max-steps", self.row_count, f">= {resume.step}, the rows its checkpoint holds")

    def _set_down(self, run: ParticleRun, position: np.ndarray):
        """The sand settled, both wheels lowered onto it under their static loads and set driving; the settled
        sand's surface over each column."""
        options = self.scene.spec.particles
        low = self.model.lattice.inner_low
        advance(run, self.settle_time)
        settled = run.positions()
        height_initial = self.surface(settled)
        # the rig's surface (``Lattice.around`` puts the bin's floor at z = 0)
        self.surface_z = surface = settled_surface(position, settled, self.bin_size[2], self.cell,
                                                   options.particles_per_axis)
        y = low[1] + 0.5 * self.bin_size[1]
        xs = (self.rear_start + self.scene.vehicle.wheelbase, self.rear_start)
        for k, (wheel, x) in enumerate(zip(self.wheels, xs)):
            inertia = self.wheel_inertia / self.per_axle if self.towed[k] else None  # one wheel's of the axle's
            run.set_body(k, **body_fields(wheel.body((x, y, surface + wheel.radius), self.cell, rolling=False,
                                                 load_share=0.0, spin_inertia=inertia)))
        ramp_loads(run, [wheel.load for wheel in self.wheels], 0.5 * LOWER_TIME)
        advance(run, 0.5 * LOWER_TIME)
        run.set_damping(0.0)
        for k, wheel in enumerate(self.wheels):
            run.set_body(k, velocity_x=wheel.speed, omega=wheel.omega)
        self.drive_start = run.time
        return height_initial

    def _result(self, run, position, rows, frames, height_initial, inside, status, reason, started):
        """The traverse's result from its rows and frames, the particles at the end."""
        low = self.model.lattice.inner_low
        if status == "complete" and self.row_count < self.full_rows:
            status, reason = "max-steps", f"stopped after {self.row_count} rows (max steps)"
        end = run.particles()
        final = self.surface(end["position"])
        deepest = np.maximum.reduce([height_initial - f[3] for f in frames])
        volume = VolumeLedger()
        volume.close(height_initial, final, self.cell)
        seconds = time.perf_counter() - started
        times, rears, fronts, heights = zip(*frames)
        # the columns' y from the scene's track (its terrain's middle), as render and report place the wheels
        origin_y = 0.5 * self.scene.spec.terrain.width - 0.5 * self.bin_size[1]
        return TraverseResult(
            timeseries=pd.DataFrame(rows), frames_height=np.stack(heights), frames_time=np.array(times),
            frames_rear_x=np.array(rears), frames_front_x=np.array(fronts),
            final_state=dict(height=final, sinkage_max=np.maximum(deepest, 0.0),
                             pressure_max=np.full_like(final, np.nan), recovery=np.full_like(final, np.nan),
                             displaced=np.maximum(final - height_initial, 0.0)),
            height_initial=height_initial, soil_index=np.zeros(final.shape, dtype=np.int32), cell_size=self.cell,
            origin=(float(low[0]), origin_y), status=status, reason=reason, volume=volume.summary(),
            seconds=seconds, steps_per_second=len(rows) / seconds if seconds > 0 else 0.0,
            particles={"position": end["position"], "velocity": end["velocity"], "bodies": run.bodies(),
                       "cell_size": self.cell, "particles": int(position.shape[0]),
                       "particle_steps_per_s": position.shape[0] * run.state.steps / seconds,
                       "backend": self.backend.name, "device": self.backend.device,
                       "bin_m": list(self.bin_size),
                       "deepest_inside_rim_m": [float(v) if np.isfinite(v) else None for v in inside]})

    def _row(self, row: int, records: np.ndarray) -> dict:
        """A row of the time series from the window's records (steps, bodies, ``RECORD_FIELDS``)."""
        vehicle, n = self.scene.vehicle, self.per_axle
        mean = records.mean(axis=0)
        fx, fz = mean[:, L.RECORD_FORCE_X], mean[:, L.RECORD_FORCE_X + 2]
        torque = -n * mean[:, L.RECORD_TORQUE_X + 1]  # an axle's, as the grid's
        x, z = mean[:, L.RECORD_CENTRE_X], mean[:, L.RECORD_CENTRE_X + 2]
        radii = [w.radius for w in self.wheels]
        sinkage = [self.surface_z - (z[k] - radii[k]) for k in (FRONT, REAR)]
        theta = math.asin(max(-1.0, min(1.0, (z[FRONT] - z[REAR]) / vehicle.wheelbase)))
        front_load, rear_load = self.front_load, self.weight_normal - self.front_load
        tan_beta = math.tan(self.slope)
        effort_front, effort_rear = n * fx[FRONT] - front_load * tan_beta, n * fx[REAR] - rear_load * tan_beta  # 5, 6
        effort = effort_front + effort_rear  # eq 7
        verdict = str(effort_verdict(effort, self.layout.braking))
        travelled = float(x[REAR] - self.rear_start)
        omega = mean[:, L.RECORD_OMEGA]
        slips = [float(laws.slip_of_speeds(self.speed, omega[k] * radii[k])) if self.towed[k] else self.slip
                 for k in (FRONT, REAR)]
        return {
            "step": row, "time_s": float(records[-1, 0, L.RECORD_TIME]) - self.drive_start, "distance_m": travelled,
            "rear_x_m": float(x[REAR]), "front_x_m": float(x[FRONT]), "slope_rad": self.slope, "slip": self.slip,
            "front_load_N": front_load, "rear_load_N": rear_load, "inclination_rad": theta,
            "sinkage_front_m": sinkage[FRONT], "sinkage_rear_m": sinkage[REAR], "recovery_front_m": np.nan,
            "recovery_rear_m": np.nan, "total_sinkage_m": sinkage[REAR], "slip_front": slips[FRONT],
            "slip_rear": slips[REAR], "torque_front_Nm": float(torque[FRONT]), "torque_rear_Nm": float(torque[REAR]),
            "effort_front_N": effort_front, "effort_rear_N": effort_rear, "effective_effort_N": effort,
            "pull_N": float(n * fx.sum()), "vertical_front_N": float(n * fz[FRONT]),
            "vertical_rear_N": float(n * fz[REAR]), "status": "ok", "reason": "", "verdict": verdict,
            "axle_height_front_m": float(z[FRONT] - self.surface_z), "axle_height_rear_m": float(z[REAR] -
                                                                                                self.surface_z)}

    def _transfer_load(self, run: ParticleRun, row: dict) -> tuple[str, str]:
        """W_f for the next row (eq 9 at the row's forces), and how the run goes on: ``complete`` (it does),
        ``lift-off`` (an axle would carry nothing) or ``immobilised`` (T_D < 0, or T_B > 0 braking, once the rear
        runs in the front's steady rut, where the scene stops then)."""
        n, tan_beta = self.per_axle, math.tan(self.slope)
        pull_front = row["effort_front_N"] + row["front_load_N"] * tan_beta  # n F_x of the front wheels
        front_load = self._front_load(pull_front, row["effective_effort_N"], row["inclination_rad"])
        if not 0.0 < front_load < self.weight_normal:
            axle = "front" if front_load <= 0.0 else "rear"
            return "lift-off", (f"the {axle} axle lifts off (eq 9 gives W_f = {front_load:.0f} N of "
                                f"{self.weight_normal:.0f})")
        steady = row["distance_m"] >= settled_distance(self.scene)
        if self.scene.spec.run.stop_when_immobilised and steady and row["verdict"] in ("cannot-climb", "slides"):
            return "immobilised", immobilised_reason(row["verdict"], self.slope)
        self.front_load = front_load
        for k, load in ((FRONT, front_load), (REAR, self.weight_normal - front_load)):
            run.set_body(k, load_z=-load / n)
        return "complete", ""


def _memory(device: str) -> float:
    """The memory a run's particles may take: the GPU's on CUDA (where it is known), else the host's."""
    memory = device_memory_of(device)
    return physical_memory() if memory is None else memory


def run_particle_traverse(scene: Scene, backend=None, *, progress=None, should_stop=None,
                          max_steps: int | None = None, resume: ParticleCheckpoint | None = None, on_checkpoint=None,
                          checkpoint_every: int = 25) -> TraverseResult:
    """``run_traverse``'s contract for the particle soil (``backend``: the grid's, unused; the particles run on
    ``particles.backend`` at ``run.device``): ``progress(row, rows)``, ``should_stop()``, ``max_steps`` rows,
    ``on_checkpoint(ParticleCheckpoint)`` every ``checkpoint_every`` rows (every particle's state: ~140 bytes a
    particle), ``resume`` from one."""
    return ParticleTraverse(scene, max_steps=max_steps).run(progress=progress, should_stop=should_stop, resume=resume,
                                                            on_checkpoint=on_checkpoint,
                                                            checkpoint_every=checkpoint_every)


__all__ = ["ParticleCheckpoint", "ParticleTraverse", "run_particle_traverse"]
