"""Chrono SCM's soil law (the Soil Contact Model of Project Chrono), stated under SCM's own parameter names, and how it
maps onto the laws Muro's wheel already evaluates.

SCM, per soil column (node) under a contact, SI (docs/model.md §8):

- S1 elastic trial:  sigma_e = K (z - z_p), z the sinkage below the undeformed surface, z_p the plastic sinkage;
- S2 plastic yield:  where sigma_e exceeds the yield pressure sigma_y (the largest pressure the column has carried),
  sigma = (Kc / b + Kphi) z^n (Bekker), and then sigma_y = sigma, z_p = z - sigma / K; unilateral: sigma >= 0;
- S3 damping:        sigma += R v_n, v_n the speed of the body into the soil (never a pull);
- S4 shear:          tau = (c + sigma tan phi)(1 - exp(-j / J)), j the shear displacement accumulated while in
  contact, tau opposing the sliding;
- S5 Bekker's b:     the wheel width (``fixed``, as in Muro's model) or, as SCM does, from the contact patch:
  b = 2 A / P, area over half perimeter of the patch's convex hull (``patch``).

S1-S2 are Muro's loading / unloading-reloading structure with an elastic unloading curve: the unloading law
sigma = k_u z'^n_u from the rebounded surface with k_u = K, n_u = 1 (k_c_unload = 0: K does not depend on b) is
K (z - z_max + sigma_y / K) = K (z - z_p). So an SCM soil is a ``Soil`` with those unloading constants, no slip
sinkage, ``law = "scm"`` (which selects the shear of S4, ``laws.shear_stress_scm``) and ``damping = R``; every
kernel evaluates it with the same code as Muro's. In steady rolling the displacement a column accumulates from the
entry is Muro's slippage j(theta) (eq 10), and v_n = V tan(theta).

Presets: SCM's documented default (Chrono's SCM demos: Kphi 2e6, Kc 0, n 1.1, c 0, phi 30 deg, J 0.01 m, K 2e8,
R 3e4), and its "soft" and "hard" soils (the same demos), shipped as ``scenes/soils/scm-*.toml``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from terrasim.analytic import laws
from terrasim.analytic.soil import Soil
from terrasim.errors import InputError, check_range

BEKKER_WIDTHS = ("fixed", "patch")
DEFAULT_ELASTIC_K = 5e8  # Pa/m, for a Muro soil taken under SCM (the stiffness the SCM issue's comparison uses)
DEFAULT_DAMPING_R = 3e4  # Pa s/m, SCM's documented damping


@dataclasses.dataclass(frozen=True)
class ScmSoil:
    """SCM's eight soil parameters, under SCM's names, SI (friction angle in degrees, as SCM takes it)."""

    name: str
    Bekker_Kphi: float  # [Pa/m^n]
    Bekker_Kc: float  # [Pa/m^(n-1)]
    Bekker_n: float  # [-]
    Mohr_cohesion: float  # [Pa]
    Mohr_friction: float  # [deg]
    Janosi_shear: float  # J [m]
    elastic_K: float  # [Pa/m]
    damping_R: float = 0.0  # [Pa s/m]

    def __post_init__(self):
        field = f"soil[{self.name}]"
        check_range(f"{field}.Bekker_Kphi", self.Bekker_Kphi, low=0.0)
        check_range(f"{field}.Bekker_Kc", self.Bekker_Kc, low=0.0)
        check_range(f"{field}.Bekker_n", self.Bekker_n, low=0.0, high=2.0, low_open=True)
        check_range(f"{field}.Mohr_cohesion", self.Mohr_cohesion, low=0.0)
        check_range(f"{field}.Mohr_friction", self.Mohr_friction, low=0.0, high=90.0, low_open=True, high_open=True)
        check_range(f"{field}.Janosi_shear", self.Janosi_shear, low=0.0, low_open=True)
        check_range(f"{field}.damping_R", self.damping_R, low=0.0)
        check_range(f"{field}.elastic_K", self.elastic_K, low=0.0, low_open=True)
        if self.elastic_K <= self.Bekker_Kphi:  # SCM's own requirement: elastic stiffer than the plastic modulus
            raise InputError(f"{field}.elastic_K", self.elastic_K, f"> Bekker_Kphi = {self.Bekker_Kphi:g} Pa/m")

    def to_soil(self) -> Soil:
        """The ``Soil`` the wheels and kernels evaluate (S1-S5 mapped as in the module docstring)."""
        return Soil(name=self.name, k_c=self.Bekker_Kc, k_phi=self.Bekker_Kphi, n=self.Bekker_n,
                    k_c_unload=0.0, k_phi_unload=self.elastic_K, n_unload=1.0,
                    cohesion=self.Mohr_cohesion, friction=math.tan(math.radians(self.Mohr_friction)),
                    shear_rate=1.0 / self.Janosi_shear, slip_sinkage_coefficient=0.0, law="scm",
                    damping=self.damping_R)

    @classmethod
    def from_muro(cls, soil: Soil, elastic_K: float, damping_R: float = 0.0, name: str | None = None) -> "ScmSoil":
        """A Muro soil's loading and shear constants under SCM (its unloading curve and slip sinkage replaced by
        SCM's elastic K and damping R): Kc = k_c, Kphi = k_phi, n, c = m_c, phi = atan(m_f), J = 1/a."""
        return cls(name=name or f"{soil.name}-scm", Bekker_Kphi=soil.k_phi, Bekker_Kc=soil.k_c, Bekker_n=soil.n,
                   Mohr_cohesion=soil.cohesion, Mohr_friction=math.degrees(math.atan(soil.friction)),
                   Janosi_shear=1.0 / soil.shear_rate, elastic_K=elastic_K, damping_R=damping_R)


MAPPED_LAW = "muro-rim-scm"  # SCM's pressure and shear laws on Muro's rim (S1-S5 mapped above): a steady wheel
SOIL_LAWS = ("auto", "muro", "scm", MAPPED_LAW)


def soil_under_law(soil: Soil, law: str, elastic_K=None, damping_R=None) -> Soil:
    """A soil under the law asked for, as the steady wheel evaluates it: ``"auto"`` its own; ``"muro-rim-scm"`` a
    Muro soil converted (``ScmSoil.from_muro``, K 5e8 Pa/m and R 3e4 Pa s/m unless given), an SCM soil with K or R
    replaced where given; ``"muro"`` only for a Muro soil (an SCM soil has no Muro unloading curve or slip
    sinkage). ``"scm"``, SCM's own contact, is time-stepped: ``scm_soil_under_law`` and the rig."""
    if law not in SOIL_LAWS:
        raise InputError("--soil-law", law, "one of " + ", ".join(SOIL_LAWS))
    if law == "scm":
        raise InputError("--soil-law", law, f"{MAPPED_LAW} for a steady wheel (SCM's pressure and shear laws on "
                                            "Muro's rim); SCM's own contact is time-stepped: terrasim rig "
                                            "--soil-law scm")
    if law == "muro" and soil.law != "muro":
        raise InputError("--soil-law", law, f"{MAPPED_LAW} or auto for the SCM soil {soil.name} (it has no Muro "
                                            "constants)")
    if law == MAPPED_LAW and soil.law == "muro":
        return ScmSoil.from_muro(soil, DEFAULT_ELASTIC_K if elastic_K is None else elastic_K,
                                 DEFAULT_DAMPING_R if damping_R is None else damping_R).to_soil()
    if soil.law == "scm" and (elastic_K is not None or damping_R is not None):
        # the loading and shear constants read back under SCM's names (from_muro's mapping), K and R replaced
        return ScmSoil.from_muro(soil, soil.k_phi_unload if elastic_K is None else elastic_K,
                                 soil.damping if damping_R is None else damping_R, name=soil.name).to_soil()
    return soil


def scm_soil_under_law(soil: Soil, elastic_K=None, damping_R=None) -> ScmSoil:
    """A soil's parameters under SCM's names for SCM's own contact (``terrasim rig --soil-law scm``): a Muro soil's
    loading and shear constants with K 5e8 Pa/m and R 3e4 Pa s/m unless given; an SCM soil's own, K or R replaced
    where given."""
    if soil.law == "muro":
        return ScmSoil.from_muro(soil, DEFAULT_ELASTIC_K if elastic_K is None else elastic_K,
                                 DEFAULT_DAMPING_R if damping_R is None else damping_R)
    return ScmSoil.from_muro(soil, soil.k_phi_unload if elastic_K is None else elastic_K,
                             soil.damping if damping_R is None else damping_R, name=soil.name)


def check_bekker_width(mode: str, field: str = "bekker_b") -> str:
    if mode not in BEKKER_WIDTHS:
        raise InputError(field, mode, "one of " + ", ".join(BEKKER_WIDTHS))
    return mode


def rectangle_bekker_width(length, width):
    """S5 for a rectangular patch: 2 A / P = 2 l B / (2 (l + B)) [m]; 0 for an empty patch."""
    length, width = np.maximum(np.asarray(length, dtype=float), 0.0), np.asarray(width, dtype=float)
    total = length + width
    return np.divide(length * width, total, out=np.zeros(np.broadcast(length, width).shape), where=total > 0)


def hull_bekker_width(points) -> float:
    """S5 for any patch: 2 A / P of the convex hull of its points ((n, 2) array, m) [m]."""
    from scipy.spatial import ConvexHull, QhullError

    points = np.asarray(points, dtype=float).reshape(-1, 2)
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):  # fewer than three points, or all on a line: no area
        return 0.0
    return 2.0 * hull.volume / hull.area  # in 2-D, scipy's volume is the area and area the perimeter


def plate_path(soil: Soil, width: float, sinkages) -> tuple[np.ndarray, np.ndarray]:
    """A plate of width b pressed along a sinkage history z_k: the pressure and the plastic sinkage after each step
    (S1-S2 by the mapped laws; the closed form the kernels are tested against)."""
    modulus, unloading = soil.loading_modulus(width), soil.unloading_modulus(width)
    memory = 0.0
    pressures, plastic = [], []
    for z in np.asarray(sinkages, dtype=float):
        pressures.append(float(laws.pressure(z, memory, modulus, soil.n, unloading, soil.n_unload)))
        memory = max(memory, float(z))
        yield_pressure = float(laws.pressure_loading(memory, modulus, soil.n))
        plastic.append(memory - float(laws.recovery(yield_pressure, unloading, soil.n_unload)))
    return np.array(pressures), np.array(plastic)


PRESETS = {  # SCM's documented soils (Chrono's SCM demos), SI
    "scm-default": ScmSoil("scm-default", 2e6, 0.0, 1.1, 0.0, 30.0, 0.01, 2e8, 3e4),
    "scm-soft": ScmSoil("scm-soft", 0.2e6, 0.0, 1.1, 0.0, 30.0, 0.01, 4e7, 3e4),
    "scm-hard": ScmSoil("scm-hard", 5301e3, 102e3, 0.793, 1.3e3, 31.1, 2e-2, 4e8, 3e4),
}

__all__ = ["ScmSoil", "soil_under_law", "scm_soil_under_law", "MAPPED_LAW", "SOIL_LAWS",
           "PRESETS", "BEKKER_WIDTHS", "check_bekker_width", "rectangle_bekker_width",
           "hull_bekker_width", "plate_path"]
