"""The particle soil's static description (``ParticleModel``: lattice, sand, time step, walls, rigid bodies) and how
particles are seeded in it. What changes over a run lives in ``state.ParticleState``.

Frame: x along travel, y across, z up; the lattice's node (i, j, k) is at origin + (i, j, k) h. The bin's walls
are the ``wall_nodes`` outer nodes of each face; a wall's face is its innermost node, where the sand's surface lies.
(Sand seeded one node further in, from the first free node, takes only 3 % of its velocity from the wall nodes and
spreads half a cell into the wall before it is held: a settling column then lost its lateral stress, 0.04 of the
vertical against nu / (1 - nu) = 0.67.) The stencil of a particle at the face reaches one node beyond it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from terrasim.errors import InputError, check_range
from terrasim.particles import layout as L
from terrasim.particles.material import SandMaterial
from terrasim.particles.time_step import choose_time_step

WALL_NODES = 3
GRAVITY = 9.81  # m/s^2
SHAPES = {"cylinder": L.BODY_CYLINDER, "box": L.BODY_BOX}
# Device memory a particle and a node take in the arrays (position, velocity, C, F, stress, loose, dilation;
# momentum and mass) [bytes]
BYTES_PER_PARTICLE = 4 * (3 + 3 + 9 + 9 + 9 + 1 + 1)
BYTES_PER_NODE = 4 * (3 + 1)


@dataclasses.dataclass(frozen=True)
class Lattice:
    """A regular lattice of ``shape`` nodes (x, y, z) spaced ``cell_size``, node (0, 0, 0) at ``origin``."""

    cell_size: float
    shape: tuple
    origin: tuple = (0.0, 0.0, 0.0)
    wall_nodes: int = WALL_NODES

    def __post_init__(self):
        check_range("cell_size", self.cell_size, low=0.0, low_open=True)
        if len(self.shape) != 3 or min(self.shape) < 2 * self.wall_nodes:
            raise InputError("lattice.shape", tuple(self.shape),
                             f"three node counts of at least {2 * self.wall_nodes} (walls of {self.wall_nodes} and a "
                             "cell between their faces)")

    @classmethod
    def around(cls, size, cell_size: float, headroom: float = 0.0) -> Lattice:
        """The smallest lattice whose free nodes span a bin of ``size`` (x, y, z) [m] plus ``headroom`` above it."""
        check_range("cell_size", cell_size, low=0.0, low_open=True)
        cells = [math.ceil(round(extent / cell_size, 6)) for extent in (size[0], size[1], size[2] + headroom)]
        shape = tuple(int(c) + 2 * WALL_NODES - 1 for c in cells)
        origin = tuple(-(WALL_NODES - 1) * cell_size for _ in range(3))
        return cls(cell_size, shape, origin)

    @property
    def inner_low(self) -> np.ndarray:
        """The bin's faces at x, y, z low: the innermost wall node of each axis [m] (0 for ``around``)."""
        return np.asarray(self.origin) + (self.wall_nodes - 1) * self.cell_size

    @property
    def inner_high(self) -> np.ndarray:
        """The bin's faces at x, y, z high [m]."""
        return np.asarray(self.origin) + (np.asarray(self.shape) - self.wall_nodes) * self.cell_size


@dataclasses.dataclass(frozen=True)
class RigidBody:
    """A rigid body in the soil: a cylinder about y (size: radius, half width) or a box (size: half extents), its
    velocity prescribed on each axis or free under the exchanged force and ``load`` (its weight included)."""

    shape: str
    centre: tuple
    size: tuple
    velocity: tuple = (0.0, 0.0, 0.0)
    omega: float = 0.0  # rad/s about +y
    friction: float = 0.0
    mass: float = 1.0  # kg
    load: tuple = (0.0, 0.0, 0.0)  # N
    free: tuple = (False, False, False)
    contact: bool = True
    band: float = 0.0  # m
    spin_inertia: float | None = None  # kg m^2: omega free under the soil's moment about y (a towed wheel)
    clearance: float = 0.0  # m: particle centres are kept this far outside the surface (0: not guarded)

    def __post_init__(self):
        if self.shape not in SHAPES:
            raise InputError("body.shape", self.shape, "one of " + ", ".join(SHAPES))
        check_range("body.friction", self.friction, low=0.0)
        check_range("body.mass", self.mass, low=0.0, low_open=True)
        check_range("body.band", self.band, low=0.0)
        check_range("body.clearance", self.clearance, low=0.0)
        if self.spin_inertia is not None:
            check_range("body.spin_inertia", self.spin_inertia, low=0.0, low_open=True)

    def row(self) -> np.ndarray:
        """The body's row of the bodies table (``layout.BODY_FIELDS``)."""
        size = tuple(self.size) + (0.0,) * (3 - len(self.size))
        return np.array([SHAPES[self.shape], *self.centre, *size, *self.velocity, self.omega, self.friction,
                         self.mass, *self.load, *(1.0 if f else 0.0 for f in self.free),
                         1.0 if self.contact else 0.0, self.band, 0.0 if self.spin_inertia is None else 1.0,
                         self.spin_inertia or 0.0, self.clearance], dtype=np.float64)


# A body that touches nothing: the kernels loop over a table of at least one row.
NO_BODY = RigidBody("box", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), contact=False)


@dataclasses.dataclass(frozen=True)
class ParticleModel:
    """Everything a run holds fixed. ``dt`` None takes the limit (``time_step``); one above it is an error."""

    lattice: Lattice
    material: SandMaterial = dataclasses.field(default_factory=SandMaterial)
    particles_per_axis: int | tuple = 2  # particles per cell along each axis, or along x, y, z (2: 8 a cell)
    gravity: tuple = (0.0, 0.0, -GRAVITY)
    damping: float = 0.0  # 1/s
    wall_friction: tuple = (0.0, 0.0, 0.0, 0.0, 0.5, 0.5)  # x low, x high, y low, y high, z low (floor), z high
    bodies: tuple = ()
    speed_bound: float = 1.0  # m/s: the fastest a particle is expected to move (CFL, time_step)
    dt: float | None = None
    mirror_y_low: bool = False  # the y-low face a mirror plane (eq. B3), not a wall: a half bin by symmetry

    def __post_init__(self):
        counts = per_axis(self.particles_per_axis)
        if len(counts) != 3 or not all(isinstance(c, int) and 1 <= c <= 4 for c in counts):
            raise InputError("particles_per_axis", self.particles_per_axis,
                             "an integer in [1, 4], or three (along x, y, z)")
        check_range("damping", self.damping, low=0.0)
        check_range("speed_bound", self.speed_bound, low=0.0)
        if len(self.wall_friction) != 6 or min(self.wall_friction) < 0.0:
            raise InputError("wall_friction", self.wall_friction, "six coefficients >= 0")
        object.__setattr__(self, "dt", choose_time_step(self.material, self.lattice.cell_size, self.speed_bound,
                                                        self.dt))

    @property
    def particle_volume(self) -> float:
        """V0: a particle's share of the volume it was seeded in [m^3]."""
        return self.lattice.cell_size ** 3 / self.particles_per_cell

    @property
    def particles_per_cell(self) -> int:
        return int(np.prod(per_axis(self.particles_per_axis)))

    @property
    def particle_mass(self) -> float:
        return self.material.density * self.particle_volume

    def step_vector(self) -> np.ndarray:
        """The step's constants (``layout.STEP_FIELDS``)."""
        lattice = self.lattice
        return np.array([self.dt, lattice.cell_size, *lattice.origin, *self.gravity, self.particle_mass,
                         self.particle_volume, self.damping, float(lattice.wall_nodes), *self.wall_friction,
                         float(self.mirror_y_low)], dtype=np.float64)

    def body_table(self) -> np.ndarray:
        return np.stack([body.row() for body in (self.bodies or (NO_BODY,))])

    def check_fits(self, count: int, memory: float | None) -> None:
        """An ``InputError`` on the particle count where the arrays would take more than 80 % of ``memory`` [bytes]
        (None: no check), before anything is allocated."""
        nodes = int(np.prod(self.lattice.shape)) * BYTES_PER_NODE
        if memory is not None and count * BYTES_PER_PARTICLE + nodes > 0.8 * memory:
            room = max(int((0.8 * memory - nodes) // BYTES_PER_PARTICLE), 0)
            raise InputError("particles", count, f"at most {room} on this device (80 % of its "
                             f"{memory / 2**30:.1f} GiB; {BYTES_PER_PARTICLE} B a particle)")


def per_axis(count) -> tuple:
    """Particles per cell along x, y, z from one count for all three or a triple."""
    return (count,) * 3 if isinstance(count, int) else tuple(count)


def seed_box(low, high, cell_size: float, count=2, jitter: float = 0.5, seed: int = 0) -> np.ndarray:
    """Particle positions filling the box [low, high): a lattice of spacing h / count along each axis (``count``
    one number or three), each particle moved within its own sub-cell by up to ``jitter`` of the spacing (uniform,
    from ``seed``: the same seed gives the same particles). float32, (n, 3)."""
    low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    spacing = cell_size / np.asarray(per_axis(count), dtype=np.float64)
    counts = np.maximum(np.round((high - low) / spacing).astype(int), 0)
    axes = [low[a] + (np.arange(counts[a]) + 0.5) * spacing[a] for a in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    rng = np.random.default_rng(seed)
    grid += (rng.random(grid.shape) - 0.5) * jitter * spacing
    return grid.astype(np.float32)


def settled_surface(seeded: np.ndarray, settled: np.ndarray, depth: float, cell_size: float,
                    particles_per_axis) -> float:
    """The settled sand's surface [m]: the seeded depth (``Lattice.around`` puts the bin's floor at z = 0) plus the
    mean settlement of the top particle layer (its seeded centres within a particle spacing of the top)."""
    top = seeded[:, 2] > depth - cell_size / per_axis(particles_per_axis)[2]
    return depth + float((settled[top, 2] - seeded[top, 2]).mean())
