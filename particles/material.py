"""The sand: Hencky elasticity and a non-associated Drucker-Prager cone fitted to Mohr-Coulomb's friction angle.

Stress is compressive-negative (Kirchhoff tau = J sigma); p = -tr(tau) / 3 is the pressure, J2 = |dev tau|^2 / 2.
The cone is sqrt(J2) = A p + B (Drucker and Prager 1952), equivalently, in the form the return mapping uses (Klar et
al. 2016, "Drucker-Prager elastoplasticity for sand animation", eq. 27 with cohesion),

    |dev tau| + alpha tr(tau) <= k,    alpha = sqrt(2) A / 3,    k = sqrt(2) B.                         (eq. C1)

A cone is round; Mohr-Coulomb's hexagon is not, so a cone can match the friction angle phi on one stress path only.

**Triaxial compression** (sigma_2 = sigma_3, the cone through the hexagon's outer corners; Klar's choice):
sqrt(J2) = (sigma_1 - sigma_3) / sqrt(3), p = (sigma_1 + 2 sigma_3) / 3, and Mohr-Coulomb's
(sigma_1 - sigma_3) = (sigma_1 + sigma_3) sin(phi) + 2 c cos(phi) give

    A = 6 sin(phi) / (sqrt(3) (3 - sin(phi))).                                                            (eq. C2)

**Plane strain** (no strain along y, the state under a wide wheel): at the limit state the elastic strain rates
vanish, so the plastic flow has no y part. With the flow potential sqrt(J2) - A_psi p that fixes the intermediate
stress: s_2 = 2 A_psi sqrt(J2) / 3. Writing sigma_2 = c_m + delta (c_m, r the centre and radius of Mohr's circle
of sigma_1, sigma_3): J2 = r^2 + delta^2 / 3, delta = A_psi sqrt(J2), p = c_m + delta / 3, hence
r = sqrt(1 - A_psi^2 / 3) / (1 - A A_psi / 3) (A c_m + B). Matching r = c_m sin(phi) + c cos(phi), and the
dilatancy angle psi by the plastic volume per unit shear (-d eps_v / d gamma = sin(psi), the same path):

    A_psi = sin(psi) / sqrt(1 + sin^2(psi) / 3),
    A = sin(phi) sqrt(1 + sin^2(psi) / 3) / (1 + sin(phi) sin(psi) / 3).                                  (eq. C3)

(psi = 0: A = sin(phi); psi = phi: A = 3 sin(phi) / sqrt(9 + 3 sin^2(phi)), the textbook associated fit.) In
triaxial compression A_psi follows eq. C2 with psi for phi. Either way the cone's apex is Mohr-Coulomb's,
p = -c cot(phi), so B = A c cot(phi).

**How far apart.** At phi = 23.46 degrees (the front soil's m_f = tan(phi) = 0.434) eq. C2 gives A = 0.530 and eq.
C3 A = 0.398 (psi = 0) or 0.388 (psi = phi): at a given pressure the plane-strain cone carries 25 % (psi = 0) to 27 %
(psi = phi) less shear than the triaxial one, i.e. the triaxial cone is 33-37 % stronger. Put the other way, the
triaxial cone under a wheel (plane strain) behaves as phi = asin(0.530) = 32.0 degrees (psi = 0), not 23.5.

**The default is plane strain**: the wheel shears the soil in its x-z plane over most of its width, and the grid
model's friction (m_f of Muro's plate traction test, a plane shear) is a plane-strain number. The triaxial fit is
there for soils whose phi comes from triaxial tests (``fit = "triaxial_compression"``).

**Dilatancy** psi adds plastic volume until the plastic log-volume reaches ``dilation_limit``; from there the flow is
isochoric (a critical state: the same cone, A_psi = 0, so the plane-strain strength drops to sin(phi_cv) = A).
"""

from __future__ import annotations

import dataclasses
import math

from terrasim.errors import InputError, check_range

FITS = ("plane_strain", "triaxial_compression")
FRONT_SOIL_FRICTION = math.atan(0.434)  # Table 1 front soil: m_f = tan(phi) = 0.434, phi = 23.46 degrees


def triaxial_slope(angle: float) -> float:
    """A of a cone through the compressive meridian of Mohr-Coulomb's hexagon at ``angle`` (eq. C2)."""
    s = math.sin(angle)
    return 6.0 * s / (math.sqrt(3.0) * (3.0 - s))


def plane_strain_slopes(friction_angle: float, dilatancy_angle: float) -> tuple[float, float]:
    """(A, A_psi) of the cone and flow potential that give Mohr-Coulomb's phi and psi in plane strain (eq. C3)."""
    sp, sd = math.sin(friction_angle), math.sin(dilatancy_angle)
    root = math.sqrt(1.0 + sd * sd / 3.0)
    return sp * root / (1.0 + sp * sd / 3.0), sd / root


@dataclasses.dataclass(frozen=True)
class Cone:
    """A fitted cone and flow potential: sqrt(J2) = slope p + intercept, flow sqrt(J2) - flow_slope p."""

    slope: float
    intercept: float  # [Pa]
    flow_slope: float

    @property
    def alpha(self) -> float:
        """The cone's slope in the form |dev tau| + alpha tr(tau) <= k (eq. C1)."""
        return math.sqrt(2.0) * self.slope / 3.0

    @property
    def apex(self) -> float:
        """k of eq. C1 [Pa]."""
        return math.sqrt(2.0) * self.intercept

    @property
    def flow_alpha(self) -> float:
        """alpha_psi: the flow's volumetric part, d eps_p = dgamma (dev tau / |dev tau| + alpha_psi I) (eq. C1's
        form of the flow potential)."""
        return math.sqrt(2.0) * self.flow_slope / 3.0

    def triaxial_friction(self) -> float:
        """The friction angle this cone shows in triaxial compression (eq. C2 inverted) [rad]."""
        m = math.sqrt(3.0) * self.slope  # q = M p, q = sqrt(3 J2)
        return math.asin(3.0 * m / (6.0 + m))

    def plane_strain_friction(self) -> float:
        """The friction angle this cone shows at a plane-strain limit state with its flow (eq. C3's r) [rad]."""
        a, f = self.slope, self.flow_slope
        return math.asin(min(a * math.sqrt(1.0 - f * f / 3.0) / (1.0 - a * f / 3.0), 1.0))

    def repose_angle(self) -> float:
        """The angle at which a cohesionless slope stops flowing [rad]. A flowing layer is in simple shear along the
        slope; at critical state (isochoric flow, dev tau parallel to the strain rate) its normal stresses are
        equal, so sqrt(J2) = tau and p = sigma_n, and the cone gives tau / sigma_n = A = tan(beta)."""
        return math.atan(self.slope)


@dataclasses.dataclass(frozen=True)
class SandMaterial:
    """A dry sand: Hencky elasticity (E [Pa], nu [-]) and the Drucker-Prager cone of Mohr-Coulomb's (phi [rad],
    c [Pa], psi [rad]), its density [kg/m^3].

    Defaults: Table 1's front soil (density 1.52 Mg/m^3, m_f = tan(phi) = 0.434, m_c = 0), psi = 0, and an elastic
    modulus of a loose sand (10 MPa)."""

    density: float = 1520.0  # kg/m^3
    young_modulus: float = 1.0e7  # Pa
    poisson_ratio: float = 0.3
    friction_angle: float = FRONT_SOIL_FRICTION  # rad
    cohesion: float = 0.0  # Pa
    dilatancy_angle: float = 0.0  # rad
    dilation_limit: float = 0.05  # plastic log-volume the dilatancy may add
    fit: str = "plane_strain"

    def __post_init__(self):
        check_range("material.density", self.density, low=0.0, low_open=True)
        check_range("material.young_modulus", self.young_modulus, low=0.0, low_open=True)
        check_range("material.poisson_ratio", self.poisson_ratio, low=0.0, high=0.5, high_open=True)
        if not (isinstance(self.friction_angle, (int, float)) and 0.0 < self.friction_angle < 0.5 * math.pi):
            raise InputError("material.friction_angle", self.friction_angle,
                             "a number in (0, 1.5708) rad (0-90 degrees, open)")
        check_range("material.cohesion", self.cohesion, low=0.0)
        check_range("material.dilatancy_angle", self.dilatancy_angle, low=0.0, high=self.friction_angle)
        check_range("material.dilation_limit", self.dilation_limit, low=0.0)
        if self.fit not in FITS:
            raise InputError("material.fit", self.fit, "one of " + ", ".join(FITS))

    @property
    def shear_modulus(self) -> float:
        """mu = E / (2 (1 + nu)) [Pa]."""
        return self.young_modulus / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def lame(self) -> float:
        """lambda = E nu / ((1 + nu) (1 - 2 nu)) [Pa]."""
        nu = self.poisson_ratio
        return self.young_modulus * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))

    @property
    def constrained_modulus(self) -> float:
        """M = lambda + 2 mu, the modulus of uniaxial strain (an oedometer, a column settling in a bin) [Pa]."""
        return self.lame + 2.0 * self.shear_modulus

    @property
    def wave_speed(self) -> float:
        """The P-wave speed sqrt(M / rho), the fastest signal in the sand [m/s]."""
        return math.sqrt(self.constrained_modulus / self.density)

    def cone(self) -> Cone:
        """The cone and flow potential of this sand's fit (eq. C2 or C3), apex at p = -c cot(phi)."""
        if self.fit == "triaxial_compression":
            slope, flow = triaxial_slope(self.friction_angle), triaxial_slope(self.dilatancy_angle)
        else:
            slope, flow = plane_strain_slopes(self.friction_angle, self.dilatancy_angle)
        return Cone(slope, slope * self.cohesion / math.tan(self.friction_angle), flow)

    def constants(self) -> tuple:
        """The row the kernels read (``layout.MATERIAL_FIELDS``)."""
        cone = self.cone()
        return (self.shear_modulus, self.lame, cone.alpha, cone.apex, cone.flow_alpha, self.dilation_limit)
