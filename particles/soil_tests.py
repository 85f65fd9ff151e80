"""Virtual soil tests on the particles: a drained compression test (triaxial or plane strain) that measures the
friction angle the particle soil shows, and the angle of repose of a collapsed column.

**Compression test.** A box of sand (width a along x and y, height H) stands in the corner of the bin's smooth floor
and its smooth x-low and y-low walls. Smooth rigid platens (box bodies) close it: on top, one that first carries the
confining pressure sigma_3 and then moves down at constant speed; at x high, one free along x under the force
sigma_3 times the face's current area; in a triaxial test another at y high, free along y; in plane strain the
sample fills the bin's width instead, between its frictionless y walls. Gravity is off (the stress is uniform). The
confinement is ramped in over ``ramp`` of the test, then the top platen compresses the sample to ``axial_strain``.
Both stresses are measured as a laboratory would, from the platens: each one's force is the momentum its nodes
exchange with the soil (``physics/transfer.py``), over the face's current area, and

    sin(phi_m) = (sigma_1 - sigma_3) / (sigma_1 + sigma_3 + 2 c cot(phi))                                (eq. T1)

is the friction angle mobilised; its mean over the last quarter of the compression is the test's result. (Loads on
the outermost particles instead of platens leave the half spacing between the face and their centres unloaded: the
sample's mean lateral stress came out 8 % = s / a under the applied one, and phi 3.6 degrees low.) The grid's
velocity damping keeps the loading quasi-static; its drag on the sample, rho zeta v H / 2 at the platen's speed v,
is stated in the result.

**Angle of repose.** A column of sand (width w, height H) stands against the bin's x-low wall (frictionless: a plane
of symmetry) between two frictionless y walls (plane strain), on a rough floor, and is released. The slope of the
deposit's free surface, fitted between a fifth and four fifths of its height, is the angle of repose; the prediction
is ``Cone.repose_angle``: atan(A), the slope at which a layer in simple shear along it stops flowing
(``material``'s docstring).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from terrasim.errors import InputError, check_range
from terrasim.particles import layout as L
from terrasim.particles.backends import get_particle_backend
from terrasim.particles.material import SandMaterial
from terrasim.particles.model import GRAVITY, Lattice, ParticleModel, RigidBody, seed_box, settled_surface
from terrasim.particles.simulation import ParticleRun

KINDS = ("triaxial", "plane_strain")
PLATEN_MASS = 1.0  # kg: heavy against a node (~1.5 g at h = 1 cm), light enough to follow the sample
BIG = 1.0  # m: a platen's half extent across the faces it does not touch


@dataclasses.dataclass
class CompressionResult:
    """Per chunk of steps of the compression: axial strain, sigma_1 and sigma_3 [Pa] (compression positive), phi_m
    [rad]; the test's friction angle (the mean over the last quarter); the damping's drag [Pa]."""

    kind: str
    axial_strain: np.ndarray
    sigma_1: np.ndarray
    sigma_3: np.ndarray
    mobilised: np.ndarray
    friction_angle: float
    damping_drag: float
    summary: dict


def compression_test(kind: str = "triaxial", material: SandMaterial | None = None, confinement: float = 10.0e3,
                     cell_size: float = 0.01, width: float = 0.06, height: float = 0.12, axial_strain: float = 0.04,
                     duration: float = 0.3, ramp: float = 0.25, damping: float | None = None,
                     squeeze_damping: float = 0.0,
                     backend: str = "warp", device: str = "cpu", seed: int = 0, chunk: int = 50) -> CompressionResult:
    """The drained compression test of the module's docstring: ``kind`` "triaxial" or "plane_strain"."""
    material = material or SandMaterial(young_modulus=2.0e6)
    if kind not in KINDS:
        raise InputError("kind", kind, "one of " + ", ".join(KINDS))
    check_range("confinement", confinement, low=0.0, low_open=True)
    check_range("axial_strain", axial_strain, low=0.0, high=0.3, low_open=True)
    check_range("ramp", ramp, low=0.0, high=0.9, low_open=True)
    h = cell_size
    plane = kind == "plane_strain"
    lattice = Lattice.around((width + 4.0 * h, width if plane else width + 4.0 * h, height + 4.0 * h), h)
    position = seed_box(lattice.inner_low, lattice.inner_low + np.array([width, width, height]), h, seed=seed)
    squeeze_time = (1.0 - ramp) * duration
    platen_speed = axial_strain * height / squeeze_time
    rate = 0.2 * math.pi * material.wave_speed / (2.0 * height) if damping is None else damping
    band = 0.5 * h  # the node on a platen's face is held (the face lies on a node plane at the start)
    top = RigidBody("box", (0.0, 0.0, height + BIG), (BIG, BIG, BIG), mass=PLATEN_MASS, free=(False, False, True),
                    band=band)
    side_x = RigidBody("box", (width + BIG, 0.0, 0.0), (BIG, BIG, BIG), mass=PLATEN_MASS, free=(True, False, False),
                       band=band)
    side_y = RigidBody("box", (0.0, width + BIG, 0.0), (BIG, BIG, BIG), mass=PLATEN_MASS, free=(False, True, False),
                       band=band)
    bodies = (top, side_x) if plane else (top, side_x, side_y)
    model = ParticleModel(lattice, material, gravity=(0.0, 0.0, 0.0), damping=rate, wall_friction=(0.0,) * 6,
                          bodies=bodies, speed_bound=20.0 * platen_speed + 0.1)
    run = ParticleRun(get_particle_backend(backend, device), model, position)

    ramp_steps = max(round(ramp * duration / model.dt), 1)
    squeeze_steps = max(round(squeeze_time / model.dt), 1)
    strains, sigma_1, sigma_3, mobilised = [], [], [], []
    done = 0
    while done < ramp_steps + squeeze_steps:
        sizes = _sizes(run.bodies(), width, plane)
        share = min((done + 1) / ramp_steps, 1.0)
        pressure = share * confinement
        if done < ramp_steps:
            run.set_body(0, load_z=-pressure * sizes[0] * sizes[1])
        elif done == ramp_steps:
            run.set_body(0, free_z=0.0, velocity_z=-platen_speed)
            run.set_damping(squeeze_damping)
        run.set_body(1, load_x=-pressure * sizes[1] * sizes[2])
        if not plane:
            run.set_body(2, load_y=-pressure * sizes[0] * sizes[2])
        count = min(chunk, (ramp_steps if done < ramp_steps else ramp_steps + squeeze_steps) - done)
        records = run.run(count)
        done += count
        if done > ramp_steps:
            sizes = _sizes(run.bodies(), width, plane)
            force = records[:, :, L.RECORD_FORCE_X:L.RECORD_FORCE_X + 3].mean(axis=0)  # the soil's on each platen
            s1 = force[0, 2] / (sizes[0] * sizes[1])
            s3 = force[1, 0] / (sizes[1] * sizes[2])  # the sample pushes the side platens outwards (+x, +y)
            if not plane:
                s3 = 0.5 * (s3 + force[2, 1] / (sizes[0] * sizes[2]))
            strains.append(1.0 - sizes[2] / height)
            sigma_1.append(s1)
            sigma_3.append(s3)
            mobilised.append(_mobilised(s1, s3, material))
    strains, sigma_1, sigma_3, mobilised = (np.array(v) for v in (strains, sigma_1, sigma_3, mobilised))
    last = strains >= strains[-1] - 0.25 * (strains[-1] - strains[0])
    drag = material.density * squeeze_damping * platen_speed * height / 2.0
    summary = {"particles": int(position.shape[0]), "steps": run.state.steps, "dt": model.dt,
               "platen_speed": platen_speed, "damping": rate, "cell_size": h, "sizes": list(_sizes(run.bodies(),
                                                                                                   width, plane))}
    return CompressionResult(kind, strains, sigma_1, sigma_3, mobilised, float(mobilised[last].mean()), drag, summary)


def _sizes(bodies: np.ndarray, width: float, plane: bool):
    """The sample's current (x, y, z) sizes from its platens' faces (the walls' faces at 0)."""
    x = bodies[1, L.BODY_CENTRE_X] - bodies[1, L.BODY_SIZE_X]
    y = width if plane else bodies[2, L.BODY_CENTRE_X + 1] - bodies[2, L.BODY_SIZE_X + 1]
    z = bodies[0, L.BODY_CENTRE_X + 2] - bodies[0, L.BODY_SIZE_X + 2]
    return float(x), float(y), float(z)


def _mobilised(sigma_1: float, sigma_3: float, material: SandMaterial) -> float:
    """eq. T1 [rad]."""
    shift = 2.0 * material.cohesion / math.tan(material.friction_angle)
    return math.asin(max(min((sigma_1 - sigma_3) / (sigma_1 + sigma_3 + shift), 1.0), -1.0))


@dataclasses.dataclass
class ReposeResult:
    angle: float  # rad: the fitted slope
    predicted: float  # rad: Cone.repose_angle
    profile: np.ndarray  # (x, surface height) of the deposit
    fitted_range: tuple  # (x from, x to) of the fit
    summary: dict


def angle_of_repose(material: SandMaterial | None = None, cell_size: float = 0.005, column=(0.05, 0.1),
                    length: float = 0.3, layer_cells: int = 2, gate_speed: float = 0.1, duration: float = 2.0,
                    floor_friction: float = 1.0, backend: str = "warp", device: str = "cpu",
                    seed: int = 0) -> ReposeResult:
    """The release of the module's docstring: a column ``column`` = (width, height) [m] in a plane-strain bin of
    ``length`` and ``layer_cells`` cells across, its gate withdrawn at ``gate_speed``, run for ``duration`` [s]."""
    material = material or SandMaterial(young_modulus=1.0e5)
    h = cell_size
    width, height = column
    depth = layer_cells * h
    lattice = Lattice.around((length, depth, height), h, headroom=2.0 * h)
    gate = RigidBody("box", (width + BIG, 0.0, 0.0), (BIG, BIG, BIG), velocity=(gate_speed, 0.0, 0.0), band=0.5 * h)
    model = ParticleModel(lattice, material, gravity=(0.0, 0.0, -GRAVITY),
                          wall_friction=(0.0, 0.0, 0.0, 0.0, floor_friction, 0.0), bodies=(gate,),
                          speed_bound=2.0 * math.sqrt(2.0 * GRAVITY * height))
    position = seed_box(lattice.inner_low, lattice.inner_low + np.array([width, depth, height]), h, seed=seed)
    run = ParticleRun(get_particle_backend(backend, device), model, position)
    steps = round(duration / model.dt)
    for done in range(0, steps, 500):
        run.run(min(500, steps - done), record=False)
        run.check_speeds()
    end = run.positions().astype(float)
    profile = _surface(end, h)
    top = profile[:, 1].max()
    on_slope = (profile[:, 1] > 0.2 * top) & (profile[:, 1] < 0.8 * top)
    slope = np.polyfit(profile[on_slope, 0], profile[on_slope, 1], 1)[0]
    summary = {"particles": int(position.shape[0]), "steps": run.state.steps, "dt": model.dt,
               "fastest": run.fastest, "final_speed": float(np.abs(run.particles()["velocity"]).max()),
               "gate_at": float(run.bodies()[0, L.BODY_CENTRE_X] - BIG)}
    return ReposeResult(math.atan(-slope), material.cone().repose_angle(), profile,
                        (float(profile[on_slope, 0].min()), float(profile[on_slope, 0].max())), summary)


def _surface(position, cell_size) -> np.ndarray:
    """The deposit's free surface: per column of width h/2 along x, the highest particle plus a quarter cell (its
    volume's top at 8 a cell)."""
    bins = np.floor(position[:, 0] / (0.5 * cell_size)).astype(int)
    rows = []
    for b in np.unique(bins):
        rows.append(((b + 0.5) * 0.5 * cell_size, position[bins == b, 2].max() + 0.25 * cell_size))
    return np.array(rows)


@dataclasses.dataclass
class PlateResult:
    """A plate sinkage test: per chunk of steps the plate's sinkage z below the settled surface [m] and the mean
    pressure p under it [Pa]; the plate's width b [m]; the run's numbers."""

    width: float
    sinkage: np.ndarray
    pressure: np.ndarray
    summary: dict


def plate_sinkage_test(material: SandMaterial | None = None, plate_width: float = 0.1, cell_size: float = 0.01,
                       sinkage: float = 0.03, speed: float = 0.05, depth: float | None = None,
                       length: float | None = None, layer_cells: int = 2, backend: str = "warp", device: str = "cpu",
                       seed: int = 0, chunk: int = 50) -> PlateResult:
    """The bevameter's plate test on the particles: a rigid strip plate of width ``plate_width`` b [m] across the
    bin (its frictionless y walls ``layer_cells`` cells apart: plane strain, Bekker's plate with l >> b), half of it
    by symmetry against the bin's smooth x-low wall, pushed at ``speed`` [m/s] into the sand settled under gravity, to
    ``sinkage`` [m]. The pressure is the momentum the plate's nodes exchange with the soil over the half plate's
    area, the mean of each chunk of steps; the sinkage is the plate's face below the settled surface (the mean top
    particle's rise after settling, as the rig measures it). The bin: ``length`` (default b/2 + 2.5 b) by ``depth``
    (default 2 b) [m]."""
    material = material or SandMaterial()
    check_range("plate_width", plate_width, low=4.0 * cell_size, high=1.0)
    check_range("sinkage", sinkage, low=cell_size, high=0.5 * plate_width)
    check_range("speed", speed, low=0.0, high=1.0, low_open=True)
    h, half = cell_size, 0.5 * plate_width
    depth = 2.0 * plate_width if depth is None else check_range("depth", depth, low=sinkage + 4.0 * h)
    length = half + 2.5 * plate_width if length is None else check_range("length", length, low=half + 4.0 * h)
    width = layer_cells * h
    lattice = Lattice.around((length, width, depth), h, headroom=2.0 * h)
    low = lattice.inner_low
    position = seed_box(low, low + np.array([length, width, depth]), h, seed=seed)
    mode = math.pi * material.wave_speed / (2.0 * depth)  # the settling column's first mode [rad/s]
    parked = RigidBody("box", (low[0], 0.0, low[2] + depth + 2.0 * h + BIG), (half, BIG, BIG), contact=False)
    model = ParticleModel(lattice, material, gravity=(0.0, 0.0, -GRAVITY), damping=2.0 * mode,
                          wall_friction=(0.0, 0.0, 0.0, 0.0, 0.5, 0.0), bodies=(parked,),
                          speed_bound=max(20.0 * speed, math.sqrt(2.0 * GRAVITY * depth)))
    run = ParticleRun(get_particle_backend(backend, device), model, position)
    settle_steps = max(round(12.0 * depth / material.wave_speed / model.dt), 1)
    for done in range(0, settle_steps, CHUNK_STEPS):
        run.run(min(CHUNK_STEPS, settle_steps - done), record=False)
    surface = settled_surface(position, run.positions(), depth, h, 2)
    gap = 0.5 * h
    run.set_damping(0.0)
    run.set_body(0, centre_z=surface + gap + BIG, velocity_z=-speed, contact=1.0, band=0.5 * h)
    steps = max(round((sinkage + gap) / speed / model.dt), 1)
    sinkages, pressures = [], []
    for done in range(0, steps, chunk):
        records = run.run(min(chunk, steps - done))
        run.check_speeds()
        face = run.bodies()[0, L.BODY_CENTRE_X + 2] - BIG
        sinkages.append(surface - float(face))
        pressures.append(float(records[:, 0, L.RECORD_FORCE_X + 2].mean()) / (half * width))
    summary = {"particles": int(position.shape[0]), "steps": run.state.steps, "dt": model.dt, "surface": surface,
               "cell_size": h, "speed": speed, "bin": [length, width, depth], "fastest": run.fastest}
    sinkages, pressures = np.array(sinkages), np.array(pressures)
    pressing = sinkages > 0.0
    return PlateResult(plate_width, sinkages[pressing], pressures[pressing], summary)


CHUNK_STEPS = 500  # settling steps between host read-backs


@dataclasses.dataclass
class BekkerFit:
    """Bekker's p = (k_c / b + k_phi) z^n fitted to plate tests: k_c [N m^-(n+1)], k_phi [N m^-(n+2)], n [-], each
    with its standard error, and the fit's rms residual in log p."""

    k_c: float
    k_phi: float
    n: float
    k_c_error: float
    k_phi_error: float
    n_error: float
    rms_log_residual: float


def fit_bekker(plates, least_sinkage: float = 0.0) -> BekkerFit:
    """Bekker's law fitted to plate tests of two or more widths (``PlateResult``s, or objects with ``width``,
    ``sinkage`` and ``pressure``): log p = log k_b + n log z by linear least squares, one k_b a plate and one n,
    then k_b = k_c / b + k_phi by least squares over 1 / b, the errors carried through both. Points below
    ``least_sinkage`` [m] or with p <= 0 are left out."""
    plates = list(plates)
    widths = sorted({float(plate.width) for plate in plates})
    if len(widths) < 2:
        raise InputError("plates", widths, "plate tests of at least two widths (k_c and k_phi part by 1 / b)")
    rows, values = [], []
    for plate in plates:
        keep = (np.asarray(plate.sinkage) > least_sinkage) & (np.asarray(plate.pressure) > 0.0)
        for z, p in zip(np.asarray(plate.sinkage)[keep], np.asarray(plate.pressure)[keep]):
            row = np.zeros(len(widths) + 1)
            row[widths.index(float(plate.width))], row[-1] = 1.0, math.log(z)
            rows.append(row)
            values.append(math.log(p))
    design, values = np.array(rows), np.array(values)
    if len(values) <= design.shape[1] or np.linalg.matrix_rank(design) < design.shape[1]:
        raise InputError("plates", len(values), f"more than {design.shape[1]} points with p > 0, spread in z on "
                         "every plate")
    solution, *_ = np.linalg.lstsq(design, values, rcond=None)
    residual = values - design @ solution
    variance = float(residual @ residual) / max(len(values) - design.shape[1], 1)
    covariance = variance * np.linalg.inv(design.T @ design)
    k_b = np.exp(solution[:-1])
    k_b_covariance = covariance[:-1, :-1] * np.outer(k_b, k_b)  # d k_b = k_b d log k_b
    inverse = np.column_stack([1.0 / np.array(widths), np.ones(len(widths))])  # k_b = k_c / b + k_phi
    mapping = np.linalg.pinv(inverse)
    k_c, k_phi = mapping @ k_b
    errors = np.sqrt(np.diag(mapping @ k_b_covariance @ mapping.T))
    return BekkerFit(float(k_c), float(k_phi), float(solution[-1]), float(errors[0]), float(errors[1]),
                     float(math.sqrt(covariance[-1, -1])), float(math.sqrt(np.mean(residual ** 2))))


def strip_bearing_capacity(material: SandMaterial, width: float, sinkage: float = 0.0) -> float:
    """The bearing capacity of a rough strip footing of ``width`` b [m] at depth ``sinkage`` z [m] on a
    Mohr-Coulomb soil (c, phi, unit weight gamma = rho g) [Pa]: q = c N_c + gamma z N_q + gamma b N_gamma / 2, with
    Prandtl's N_q = exp(pi tan phi) tan^2(pi/4 + phi/2), N_c = (N_q - 1) cot phi and Brinch Hansen's
    N_gamma = 1.5 (N_q - 1) tan phi (eqs. T2-T4; an associated flow rule: a non-associated soil carries less)."""
    tan_phi = math.tan(material.friction_angle)
    n_q = math.exp(math.pi * tan_phi) * math.tan(0.25 * math.pi + 0.5 * material.friction_angle) ** 2  # eq. T2
    n_c = (n_q - 1.0) / tan_phi  # eq. T3
    n_gamma = 1.5 * (n_q - 1.0) * tan_phi  # eq. T4
    unit_weight = material.density * GRAVITY
    return material.cohesion * n_c + unit_weight * sinkage * n_q + 0.5 * unit_weight * width * n_gamma
