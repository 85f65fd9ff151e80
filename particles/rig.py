"""A single-wheel rig in the particles: ``run_particle_wheel`` settles a bin of sand, lowers the wheel onto it under
its load, drives it at the slip's omega and returns sinkage, drawbar pull and torque along the travel.

Phases (the model's step is the same throughout):
1. settle: the sand alone under gravity, its first mode damped critically (grid damping 2 omega_1, omega_1 =
   pi c / 2 D), for ``settle_time`` (default 12 D / c: about 8 time constants);
2. lower: the wheel at rest in x, its load ramped from 0 to W over the first half of ``lower_time``, then held; the
   damping stays on (the sinkage is quasi-static);
3. drive: no damping; V and omega (eq. R1) for the travel ``distance``.

Forces are the soil's on the wheel from the momentum its nodes exchange each step (``physics/transfer.py``):
drawbar pull F_x (forward positive), the driving torque -T_y (T the soil's moment about the axle), vertical force
F_z. Sinkage is the settled surface's height less the rim's lowest point. After every chunk of steps the run checks
the particles' speed against the CFL bound, the rim's clearance of the floor, and how deep the deepest particle centre
lies inside the wheel, below its nearest face (``summary["deepest_inside_rim"]``, negative: none inside). Each
output row is the mean over a ``window`` of time (stated in the table), steps weighted equally; ``steady`` is the
mean over the last half of the travel.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd

from terrasim.errors import InputError, TerrasimError, check_range
from terrasim.particles import layout as L
from terrasim.particles.backends import get_particle_backend
from terrasim.particles.keeper import RunKeeper
from terrasim.particles.material import SandMaterial
from terrasim.particles.model import GRAVITY, Lattice, ParticleModel, seed_box, settled_surface
from terrasim.particles.simulation import ParticleRun
from terrasim.particles.time_step import free_fall_speed
from terrasim.particles.wheel import ParticleWheel

WINDOW = 0.05  # s: the forces' averaging window
CHUNK = 200  # steps between host read-backs (the CFL check, progress)
RAMP_CHUNKS = 10  # the load's steps while the wheel is lowered


@dataclasses.dataclass
class ParticleWheelResult:
    """``table``: one row per window (phase, time [s], travel [m], sinkage [m], drawbar_pull [N], torque [N m],
    vertical_force [N], steps); ``steady``: the drive's last-half means; ``summary``: the run's numbers;
    ``particles``: positions and velocities at the end; ``rim``: the stresses along the rim over the same last half
    (``rim_stresses``); ``picture``: the slice's PNG where asked."""

    table: pd.DataFrame
    steady: dict
    summary: dict
    particles: dict
    rim: pd.DataFrame = None
    picture: object = None


@dataclasses.dataclass(frozen=True)
class ParticleWheelSetup:
    """What ``prepare_particle_wheel`` checked and built: the model, the bin, the phases' times."""

    wheel: ParticleWheel
    material: SandMaterial
    model: ParticleModel
    bin_size: tuple
    distance: float
    settle_time: float
    lower_time: float
    window: float
    margin: float
    half: bool = False

    @property
    def share(self) -> float:
        """The part of the wheel and the bin the lattice holds: 1, or 1/2 in a half bin (eq. B3 at the wheel's
        mid-plane); the exchanged forces are this share of the whole wheel's."""
        return 0.5 if self.half else 1.0

    @property
    def modelled_width(self) -> float:
        """The width of sand the lattice holds [m]: the bin's, or half of it."""
        return self.share * self.bin_size[1]


def prepare_particle_wheel(wheel: ParticleWheel | None = None, material: SandMaterial | None = None,
                           cell_size: float = 0.02, bin_size=(0.7, 0.2, 0.12), distance: float = 0.2,
                           particles_per_axis=2, settle_time: float | None = None, lower_time: float = 0.2,
                           window: float = WINDOW, backend: str | None = None,
                           device: str = "cpu", half: bool = False) -> ParticleWheelSetup:
    """Every check of a wheel run (an ``InputError`` naming the field, before any work; the particle ``backend``
    on ``device`` too, where given) and its model: the lattice's ``cell_size`` [m], the bin's ``bin_size`` (length,
    width, depth [m]), the travel ``distance`` [m], the settling and lowering times and the force ``window`` [s];
    ``half``: the bin's half on one side of the wheel's mid-plane, a mirror plane there (eq. B3): half the particles
    for the same wheel, whose forces are twice the half's."""
    if backend is not None:
        get_particle_backend(backend, device)
    wheel = wheel or ParticleWheel()
    material = material or SandMaterial()
    check_range("cell_size", cell_size, low=0.0, high=wheel.radius / 4.0, low_open=True)
    check_range("distance", distance, low=0.0, low_open=True)
    check_range("lower_time", lower_time, low=0.0, low_open=True)
    check_range("window", window, low=0.0, low_open=True)
    if len(bin_size) != 3:
        raise InputError("bin", tuple(bin_size), "three sizes: length, width, depth [m]")
    margin = 2.0 * cell_size
    wheel.check_bin(bin_size, distance, margin)
    if half and abs(bin_size[1] / (2.0 * cell_size) - round(bin_size[1] / (2.0 * cell_size))) > 1e-6:
        raise InputError("bin.width", float(bin_size[1]), f"a whole number of cells each side of the wheel's mid-plane "
                         f"in a half bin: a multiple of 2 h = {2.0 * cell_size:g} m (the lattice's wall would stand "
                         "off the sand)")
    wheel.check_stiffness(material)
    length, width, depth = (float(v) for v in bin_size)
    headroom = 0.5 * wheel.radius
    lattice = Lattice.around((length, (0.5 if half else 1.0) * width, depth), cell_size, headroom=headroom)
    speed_bound = max(2.0 * wheel.rim_speed, free_fall_speed(GRAVITY, depth + headroom))
    mode = math.pi * material.wave_speed / (2.0 * depth)  # the settling column's first mode [rad/s]
    model = ParticleModel(lattice, material, particles_per_axis, damping=2.0 * mode, bodies=(wheel.body(
        (0.0, 0.0 if half else 0.5 * width, depth + 2.0 * wheel.radius), cell_size, rolling=False, load_share=0.0,
        contact=False),), speed_bound=speed_bound, mirror_y_low=half)
    settle_time = 12.0 * depth / material.wave_speed if settle_time is None else check_range(
        "settle_time", settle_time, low=0.0, low_open=True)
    return ParticleWheelSetup(wheel, material, model, (length, width, depth), distance, settle_time, lower_time,
                              window, margin, half)


def run_particle_wheel(wheel: ParticleWheel | None = None, material: SandMaterial | None = None,
                       cell_size: float = 0.02, bin_size=(0.7, 0.2, 0.12), distance: float = 0.2,
                       particles_per_axis=2, settle_time: float | None = None, lower_time: float = 0.2,
                       window: float = WINDOW, backend: str = "warp", device: str = "cpu", seed: int = 0,
                       picture=None, contact: bool = True, progress=None, half: bool = False,
                       keeper: RunKeeper | None = None) -> ParticleWheelResult:
    """Sinkage, drawbar pull and torque of ``wheel`` driven over a bin of ``material`` (``bin_size`` = length,
    width, depth [m]; the wheel starts a margin of two cells and R from the x-low wall). ``picture``: a PNG path
    for the slice through the wheel's mid-plane at the end. ``contact`` False lets the wheel pass through the sand
    (the test of the boundary). ``progress(phase, fraction)`` is called between chunks. ``half``: the bin's half
    beside the wheel's mid-plane, a mirror plane there (eq. B3); the forces, torque and rim stresses reported are
    the whole wheel's (twice the half's). ``keeper``: where the run is saved as it goes and resumed from
    (``RunKeeper``; default: in memory only)."""
    setup = prepare_particle_wheel(wheel, material, cell_size, bin_size, distance, particles_per_axis, settle_time,
                                   lower_time, window, half=half)
    wheel, material, model = setup.wheel, setup.material, setup.model
    length, width, depth = setup.bin_size
    settle_time, margin, lattice = setup.settle_time, setup.margin, model.lattice
    speed_bound = model.speed_bound
    position = seed_box(lattice.inner_low, lattice.inner_low + np.array([length, setup.modelled_width, depth]),
                        cell_size, particles_per_axis, seed=seed)
    part = dataclasses.replace(wheel, load=setup.share * wheel.load)  # the share of the wheel the lattice holds
    centre_y = lattice.inner_low[1] + (0.0 if half else 0.5 * width)  # a half bin's mirror plane: its y-low face
    run = ParticleRun(get_particle_backend(backend, device), model, position)
    keeper = keeper or RunKeeper()
    keeper.start({"backend": run.backend.name, "device": run.backend.device, "particles": int(position.shape[0]),
                  "dt": model.dt, "settle_time": settle_time, "lower_time": lower_time, "distance": distance,
                  "speed": wheel.speed, "chunk": CHUNK, "ramp_chunks": RAMP_CHUNKS, "seed": seed,
                  "half": half})  # what fixes the steps
    report = progress or (lambda phase, fraction: None)

    # 1. settle
    advance(run, settle_time, lambda fraction: report("settle", fraction), keeper=keeper)
    surface = keeper.value("surface", lambda: settled_surface(position, run.positions(), depth, cell_size,
                                                               particles_per_axis))

    # 2. lower: load ramped over half the time, then held
    start_x = margin + wheel.radius
    run.set_body(0, **body_fields(part.body((start_x, centre_y, surface + wheel.radius), cell_size, rolling=False,
                                            load_share=0.0, contact=contact)))
    deepest = np.full(1, -np.inf)  # the wheel's (body 0)
    kept = {"record": True, "deepest": deepest, "keeper": keeper}
    ramp_loads(run, [part.load], 0.5 * lower_time, lambda share: report("lower", 0.5 * share), phase="lower", **kept)
    advance(run, 0.5 * lower_time, lambda fraction: report("lower", 0.5 + 0.5 * fraction), phase="lower", **kept)

    # 3. drive, in halves: the rim's stresses are summed over the second
    run.set_damping(0.0)
    run.set_body(0, velocity_x=wheel.speed, omega=wheel.omega)
    drive_steps = max(round(distance / wheel.speed / model.dt), 1)
    first = drive_steps // 2
    if first:
        advance(run, first * model.dt, lambda fraction: report("drive", 0.5 * fraction), phase="drive", **kept)
    run.reset_rims()
    advance(run, (drive_steps - first) * model.dt, lambda fraction: report("drive", 0.5 + 0.5 * fraction),
            phase="drive", **kept)
    keeper.finish()
    rim = rim_stresses(run.rim_forces()[0] / setup.share, wheel)
    records, wall = keeper.records, keeper.elapsed
    end = run.particles()

    table = _windows(records, window, surface, wheel, start_x, model.dt, 1.0 / setup.share)
    drive = table[table["phase"] == "drive"]
    last_half = drive[drive["travel"] >= 0.5 * distance]
    steady = {name: float(last_half[name].mean()) for name in ("sinkage", "drawbar_pull", "torque",
                                                               "vertical_force")}
    summary = {"backend": backend, "device": device, "particles": int(position.shape[0]), "cell_size": cell_size,
               "particles_per_cell": model.particles_per_cell, "lattice": list(lattice.shape), "dt": model.dt,
               "steps": run.state.steps, "wall_time_s": wall,
               "particle_steps_per_s": position.shape[0] * run.state.steps / wall, "surface": surface,
               "window_s": window, "fastest_particle": run.fastest, "speed_bound": speed_bound,
               "omega": wheel.omega, "slip": wheel.slip, "load": wheel.load,
               "deepest_inside_rim": float(deepest[0]), "rim": rim_resultants(rim, wheel), "half": half,
               "seed": seed}
    path = None
    if picture is not None:
        from terrasim.particles.picture import draw_slice

        path = draw_slice(picture, end["position"], end["velocity"], run.bodies()[0], cell_size,
                          title=f"slip {wheel.slip:g}, t = {run.time:.2f} s, slice |y - y_wheel| < h")
    return ParticleWheelResult(table, steady, summary, {"position": end["position"], "velocity": end["velocity"],
                                                        "initial": position, "wheel": run.bodies()[0]}, rim, path)


def rim_bin_area(wheel: ParticleWheel) -> float:
    """The rim's area in one of its ``RIM_BINS`` bins of angle, R d(theta) B [m^2]."""
    return wheel.radius * (2.0 * math.pi / L.RIM_BINS) * wheel.width


def rim_stresses(forces: np.ndarray, wheel: ParticleWheel) -> pd.DataFrame:
    """The mean stresses along the rim from its bins' mean forces (``RIM_BINS``, 2: normal, shear) [N]: each bin's
    force over its arc's area R d(theta) B; theta [rad] the bin's middle, from the bottom, forward positive."""
    step = 2.0 * math.pi / L.RIM_BINS
    area = rim_bin_area(wheel)
    return pd.DataFrame({"angle": -math.pi + step * (np.arange(L.RIM_BINS) + 0.5),
                         "normal_stress": forces[:, L.RIM_NORMAL] / area,
                         "shear_stress": forces[:, L.RIM_SHEAR] / area})


def rim_resultants(rim: pd.DataFrame, wheel: ParticleWheel) -> dict:
    """What the rim's stresses add up to [N, N m], as the grid's wheel splits its forces: the shear's forward part
    (the thrust, the integral of tau cos(theta)), the normal stress's backward part (the integral of sigma
    sin(theta), the rolling resistance), their difference (the drawbar pull the rim face carries), the vertical
    force (sigma cos(theta) + tau sin(theta)) and the torque (R times the shear's integral)."""
    area = rim_bin_area(wheel)
    sigma, tau, theta = (rim[name].to_numpy() for name in ("normal_stress", "shear_stress", "angle"))
    thrust = float((tau * np.cos(theta)).sum() * area)
    resistance = float((sigma * np.sin(theta)).sum() * area)
    return {"thrust": thrust, "normal_resistance": resistance, "drawbar_pull": thrust - resistance,
            "vertical_force": float((sigma * np.cos(theta) + tau * np.sin(theta)).sum() * area),
            "torque": float(wheel.radius * tau.sum() * area)}


def body_fields(body) -> dict:
    """A ``RigidBody`` as ``ParticleRun.set_body``'s fields."""
    row = body.row()
    return {name: float(row[index]) for index, name in enumerate(L.BODY_FIELDS)}


def advance(run: ParticleRun, duration: float, report=None, record: bool = False,
            deepest: np.ndarray | None = None, keeper: RunKeeper | None = None, phase: str | None = None):
    """Run for ``duration`` in chunks, each followed by ``check_chunk`` (the CFL bound, the wheels' clearance of the
    floor, and in ``deepest`` how deep the deepest particle centre came inside each body, below its nearest face);
    ``report(fraction)`` after each; the records where asked: returned, or with a ``keeper`` kept there under
    ``phase`` (and the chunks it saved skipped, the run saved as it goes)."""
    if keeper is not None and record and phase is None:
        raise ValueError("a keeper keeps recorded steps under a phase: name it")
    steps = max(round(duration / run.model.dt), 1)
    done, parts = 0, []
    while done < steps:
        count = min(CHUNK, steps - done)
        done += count
        if keeper is None or not keeper.skips(run, count, deepest):
            part = run.run(count, record=record)
            check_chunk(run, deepest)
            if keeper is not None:
                keeper.add(run, phase if record else None, part, deepest)
            elif record:
                parts.append(part)
        if report is not None:
            report(done / steps)

    return np.concatenate(parts) if parts else np.zeros((0, 1, L.RECORD_COUNT))


def ramp_loads(run: ParticleRun, loads, duration: float, report=None, record: bool = False,
               deepest: np.ndarray | None = None, chunks: int = RAMP_CHUNKS, keeper: RunKeeper | None = None,
               phase: str | None = None):
    """Raise body k's load to ``loads[k]`` [N] in ``chunks`` equal steps over ``duration`` [s], each step's time run
    as ``advance`` runs it (its checks, ``deepest``, ``keeper``); ``report(share)`` after each step; the records
    where asked (returned where there is no keeper)."""
    parts = []
    for chunk in range(chunks):
        share = (chunk + 1) / chunks
        for k, load in enumerate(loads):
            run.set_body(k, load_z=-load * share)
        parts.append(advance(run, duration / chunks, record=record, deepest=deepest, keeper=keeper, phase=phase))
        if report is not None:
            report(share)
    return np.concatenate(parts)


def check_chunk(run: ParticleRun, deepest: np.ndarray | None = None) -> None:
    """The checks after a chunk of steps: the guards reduced on the device (``ParticleRun.inspect``), the CFL bound
    on their speed and the wheels' clearance of the floor (a ``TerrasimError`` where either fails); each body's
    deepest particle centre inside it kept in ``deepest`` (one a body, in place) before the floor is checked."""
    seen = run.inspect()
    run.check_speeds(seen)
    if deepest is not None:
        np.maximum(deepest, seen.deepest, out=deepest)
    check_floor(run)


def check_floor(run: ParticleRun) -> None:
    """A ``TerrasimError`` once a wheel's rim comes within two cells of the bin's floor: the sand has not carried the
    load (for a cohesionless sand the wheel's bearing capacity, ~ gamma z N_q + gamma B N_gamma / 2, is ~13 kPa at
    23.5 degrees against the ~120 kPa 1470 N on a 10 cm rim needs), and what follows is the floor's, not the soil's."""
    floor = run.model.lattice.inner_low[2] + 2.0 * run.model.lattice.cell_size
    for body in run.bodies():
        rim = body[L.BODY_CENTRE_X + 2] - body[L.BODY_SIZE_X]
        if body[L.BODY_CONTACT] > 0.5 and rim < floor:
            raise TerrasimError(f"the wheel sank to the bin's floor (rim at {rim:.3f} m) at t = {run.time:.3f} s: the "
                                "sand does not carry its load; give it cohesion, a lighter load or a deeper bin")


def _windows(records, window: float, surface: float, wheel: ParticleWheel, start_x: float, dt: float,
             whole: float = 1.0):
    """Per-window means of the wheel's records (body 0), each phase on its own; the forces and torque times
    ``whole`` (2 in a half bin: the whole wheel's)."""
    rows = []
    for phase in ("lower", "drive"):
        parts = [r[:, 0, :] for name, r in records if name == phase and len(r)]
        if not parts:
            continue
        data = np.concatenate(parts)
        t = data[:, L.RECORD_TIME]
        bins = np.floor((t - t[0] + 0.5 * dt) / window).astype(int)
        for b in np.unique(bins):
            chosen = data[bins == b]
            rows.append({
                "phase": phase, "time": float(chosen[:, L.RECORD_TIME].mean()),
                "travel": float(chosen[:, L.RECORD_CENTRE_X].mean() - start_x),
                "sinkage": float(surface - (chosen[:, L.RECORD_CENTRE_X + 2].mean() - wheel.radius)),
                "drawbar_pull": whole * float(chosen[:, L.RECORD_FORCE_X].mean()),
                "torque": -whole * float(chosen[:, L.RECORD_TORQUE_X + 1].mean()),
                "vertical_force": whole * float(chosen[:, L.RECORD_FORCE_X + 2].mean()),
                "steps": len(chosen)})
    if not rows:
        raise InputError("distance", 0.0, "a travel of at least one step")
    return pd.DataFrame(rows)
