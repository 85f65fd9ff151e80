"""The rigid wheel in the particles: a cylinder about y (the grid's wheel: R = 0.15 m, B = 0.10 m, Table 2) at a
constant forward speed V and the angular speed the slip sets,

    omega = V / (R (1 - i))          (i > 0 driven, i < 0 braked; slip i = 1 - V / (omega R))           (eq. R1)

its vertical motion free under its load: a rigid body of mass W / g with W = the load (its weight), integrated in
time from the force the soil's nodes exchange with it (``physics/transfer.py``). Its contact is the grid boundary
rule (``physics/boundary.py``, Coulomb with the soil-wheel friction ``friction``) on the nodes inside the rim and
within ``band`` cells outside it; the wheel's ``clearance`` (0.25 h, a particle's half spacing at 8 a cell) keeps the
particle centres out, moving a centre that comes closer out along the rim's normal (eq. B2, ``physics/transfer.py``),
so a particle's volume ends at the rim. The band sets where the sand stops: the wider it is, the farther out the
sand's edge sits, and the wheel rides as one larger than R by a fraction of a cell. The band is 0.35 h: the one of
0.25, 0.35, 0.5 and 0.7 h whose sinkage changed least between the 2 cm and 1 cm lattices (one H100, slip 0.2, bin
0.6 x 0.3 x 0.15 m, 0.1 m of travel: 9.67 and 9.70 mm; 0.5 h: 6.75 and 8.10; 0.7 h: 2.93 and 6.04; at 0.25 h the
clearance alone holds the sand and the sinkage fell from 17.0 to 12.2 mm); docs/model.md §10.5 has the table.
"""

from __future__ import annotations

import dataclasses
import math

from terrasim.errors import InputError, check_range
from terrasim.particles.model import GRAVITY, RigidBody

PAPER_SPEED = 0.0707  # m/s, Table 2's 7.07 cm/s
# The soil-wheel friction: the front soil's own m_f = tan(phi) = 0.434, so the rim never slides before the soil next
# to it shears (a rough rim, as the grid's Janosi shear on the rim assumes)
RIM_FRICTION = 0.434


@dataclasses.dataclass(frozen=True)
class ParticleWheel:
    """The rigid wheel in the particles: radius and width [m], its load [N] (its weight: free vertically under it),
    forward speed [m/s] and slip [-] (omega from them, eq. R1), the soil-rim Coulomb friction [-], the band of
    grid nodes outside the rim held to its motion [cells] and the clearance particle centres keep from it [cells]."""

    radius: float = 0.15  # m
    width: float = 0.10  # m
    load: float = 1470.0  # N, W / 4 of the paper's 5.88 kN vehicle
    speed: float = PAPER_SPEED  # m/s
    slip: float = 0.2
    friction: float = RIM_FRICTION
    band: float = 0.35  # cells: nodes this far outside the rim are held too (docs/model.md §10.5)
    clearance: float = 0.25  # cells: a particle's half spacing at 8 a cell, so its volume's edge stays at the rim

    def __post_init__(self):
        check_range("wheel.radius", self.radius, low=0.0, low_open=True)
        check_range("wheel.width", self.width, low=0.0, low_open=True)
        check_range("wheel.load", self.load, low=0.0, low_open=True)
        check_range("wheel.speed", self.speed, low=0.0, high=10.0, low_open=True)
        check_range("wheel.slip", self.slip, high=1.0, high_open=True)  # i -> -inf: a locked wheel (omega -> 0)
        check_range("wheel.friction", self.friction, low=0.0)
        check_range("wheel.clearance", self.clearance, low=0.0)
        check_range("wheel.band", self.band, low=self.clearance)  # the nodes must reach the particles' clearance

    @property
    def omega(self) -> float:
        """eq. R1 [rad/s]."""
        return self.speed / (self.radius * (1.0 - self.slip))

    @property
    def mass(self) -> float:
        """W / g: the load is the wheel's weight [kg]."""
        return self.load / GRAVITY

    @property
    def rim_speed(self) -> float:
        """The fastest a rim point moves over the ground, |V| + omega R (the CFL limit's v_max) [m/s]."""
        return abs(self.speed) + abs(self.omega) * self.radius

    def body(self, centre, cell_size: float, rolling: bool, load_share: float = 1.0,
             contact: bool = True, spin_inertia: float | None = None) -> RigidBody:
        """The wheel as a rigid body at ``centre`` on a lattice of ``cell_size``: at V and omega where ``rolling``,
        else at rest in x; its load ``load_share`` of W (a ramp), free vertically; its spin free under the soil's
        moment where ``spin_inertia`` [kg m^2] is given (a towed wheel, from omega)."""
        speed, omega = (self.speed, self.omega) if rolling else (0.0, 0.0)
        return RigidBody("cylinder", tuple(centre), (self.radius, 0.5 * self.width, 0.0), velocity=(speed, 0.0, 0.0),
                         omega=omega, friction=self.friction, mass=self.mass,
                         load=(0.0, 0.0, -load_share * self.load), free=(False, False, True), contact=contact,
                         band=self.band * cell_size, spin_inertia=spin_inertia,
                         clearance=self.clearance * cell_size if contact else 0.0)

    def check_bin(self, bin_size, distance: float, margin: float) -> None:
        """An ``InputError`` where the bin cannot hold the wheel's travel: shorter than the footprint's 2R plus the
        travel plus a margin at each end, narrower than B plus a margin each side, or shallower than R / 2."""
        length, width, depth = bin_size
        need = 2.0 * self.radius + distance + 2.0 * margin
        if length < need - 1e-9:  # (sums of decimals: 0.3 + 0.1 + 0.08 > 0.48)
            raise InputError("bin.length", length, f">= {need:g} m (2 R + travel {distance:g} m + 2 x {margin:g} m)")
        if width < self.width + 2.0 * margin - 1e-9:
            raise InputError("bin.width", width, f">= {self.width + 2.0 * margin:g} m (B + 2 x {margin:g} m)")
        if depth < 0.5 * self.radius - 1e-9:
            raise InputError("bin.depth", depth, f">= {0.5 * self.radius:g} m (R / 2)")

    def check_stiffness(self, material) -> None:
        """An ``InputError`` on the Young's modulus where the rim's elastic sinkage alone, 0.88 W (1 - nu^2) / (E B)
        (Boussinesq's rigid square footing of side B), exceeds R / 10: the sinkage would be mostly elastic."""
        nu = material.poisson_ratio
        lowest = 0.88 * self.load * (1.0 - nu * nu) / (self.width * 0.1 * self.radius)
        if material.young_modulus < lowest:
            raise InputError("material.young_modulus", material.young_modulus,
                             f">= {lowest:.3g} Pa for this wheel: below it the elastic sinkage alone exceeds R / 10 = "
                             f"{0.1 * self.radius * 100:g} cm (the sinkage would be mostly elastic)")


def slip_of(speed: float, omega: float, radius: float) -> float:
    """eq. R1 inverted: i = 1 - V / (omega R)."""
    return 1.0 - speed / (omega * radius) if omega != 0.0 else -math.inf
