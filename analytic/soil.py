"""Terrain-wheel system constants (Table 1 of Muro 1997) and the rigid wheel's geometry, in SI.

These frozen dataclasses are what the physics reads. Scene files (any units) are converted into them once, by
``terrasim.scene``; nothing downstream sees the paper's units. Each field is validated on construction, so a soil
that the laws cannot evaluate (n <= 0, a negative friction coefficient, ...) never reaches a solver.
"""

from __future__ import annotations

import dataclasses
import math

from terrasim.errors import InputError, check_range


LAWS = ("muro", "scm")  # soil laws; the index is the kernels' code for it (layout.SOIL_LAW)


@dataclasses.dataclass(frozen=True)
class Soil:
    """Constants of Muro's terrain-wheel system, SI.

    Loading (plate loading test, Bekker): p = (k_c / b + k_phi) z^n.
    Unloading and reloading (plate unloading/reloading test, same form, measured from the rebounded surface):
    p = (k_c_unload / b + k_phi_unload) z'^n_unload.
    Shear (plate traction test, Janosi-Hanamoto in Muro's notation): tau = (cohesion + friction sigma)(1 - exp(-a j)).
    Slip sinkage (plate slip-sinkage test): s_s = c0 p^c1 j^c2.

    Attributes:
        name: soil name, for reports.
        k_c: cohesive modulus of the loading curve [N m^-(n+1)].
        k_phi: frictional modulus of the loading curve [N m^-(n+2)].
        n: sinkage exponent of the loading curve [-].
        k_c_unload: cohesive modulus of the unloading/reloading curve [N m^-(n_unload+1)].
        k_phi_unload: frictional modulus of the unloading/reloading curve [N m^-(n_unload+2)].
        n_unload: exponent of the unloading/reloading curve [-].
        cohesion: m_c, the cohesive term of the shear strength [Pa].
        friction: m_f, the frictional term of the shear strength (tan phi) [-].
        shear_rate: a, the Janosi-Hanamoto rate constant, 1/K [1/m].
        slip_sinkage_coefficient: c0 of s_s = c0 p^c1 j^c2 with s, j in m and p in Pa [m^(1-c2) Pa^-c1].
        slip_sinkage_pressure_exponent: c1 [-].
        slip_sinkage_slippage_exponent: c2 [-].
        law: ``"muro"`` (Muro's shear states) or ``"scm"`` (Chrono SCM's: the shear opposes the sliding, eq S4 of
            ``terrasim.analytic.scm``); an SCM soil is a Muro soil with k_phi_unload = K, n_unload = 1, k_c_unload = 0
            (elastic unloading) and no slip sinkage, made by ``ScmSoil.to_soil``.
        damping: R, SCM's viscous term: sigma += R v_n, v_n the rim's speed into the soil [Pa s/m]; 0 for Muro.
    """

    name: str
    k_c: float
    k_phi: float
    n: float
    k_c_unload: float
    k_phi_unload: float
    n_unload: float
    cohesion: float
    friction: float
    shear_rate: float
    slip_sinkage_coefficient: float = 0.0
    slip_sinkage_pressure_exponent: float = 1.0
    slip_sinkage_slippage_exponent: float = 1.0
    law: str = "muro"
    damping: float = 0.0

    def __post_init__(self):
        field = f"soil[{self.name}]"
        if self.law not in LAWS:
            raise InputError(f"{field}.law", self.law, "one of " + ", ".join(LAWS))
        check_range(f"{field}.damping", self.damping, low=0.0)
        check_range(f"{field}.k_c", self.k_c, low=0.0)
        check_range(f"{field}.k_phi", self.k_phi, low=0.0)
        check_range(f"{field}.n", self.n, low=0.0, high=2.0, low_open=True)
        check_range(f"{field}.k_c_unload", self.k_c_unload, low=0.0)
        check_range(f"{field}.k_phi_unload", self.k_phi_unload, low=0.0)
        check_range(f"{field}.n_unload", self.n_unload, low=0.0, high=2.0, low_open=True)
        check_range(f"{field}.cohesion", self.cohesion, low=0.0)
        check_range(f"{field}.friction", self.friction, low=0.0, high=5.0)
        check_range(f"{field}.shear_rate", self.shear_rate, low=0.0, low_open=True)
        check_range(f"{field}.slip_sinkage_coefficient", self.slip_sinkage_coefficient, low=0.0)
        check_range(f"{field}.slip_sinkage_pressure_exponent", self.slip_sinkage_pressure_exponent, low=0.0)
        check_range(f"{field}.slip_sinkage_slippage_exponent", self.slip_sinkage_slippage_exponent, low=0.0)
        if self.k_c == 0.0 and self.k_phi == 0.0:
            check_range(f"{field}.k_phi", self.k_phi, low=0.0, low_open=True)
        if self.k_c_unload == 0.0 and self.k_phi_unload == 0.0:
            check_range(f"{field}.k_phi_unload", self.k_phi_unload, low=0.0, low_open=True)

    def replace(self, **changes) -> "Soil":
        """A copy with some constants changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def loading_modulus(self, width: float) -> float:
        """k = k_c / b + k_phi of the loading curve for a contact of width b [N m^-(n+2)]."""
        return self.k_c / width + self.k_phi

    def unloading_modulus(self, width: float) -> float:
        """k_u = k_c_unload / b + k_phi_unload of the unloading/reloading curve [N m^-(n_unload+2)]."""
        return self.k_c_unload / width + self.k_phi_unload

    @property
    def shear_deformation_modulus(self) -> float:
        """K = 1/a, the Janosi-Hanamoto shear deformation modulus [m]."""
        return 1.0 / self.shear_rate

    @property
    def friction_angle(self) -> float:
        """phi = atan(m_f) [rad]."""
        return math.atan(self.friction)


@dataclasses.dataclass(frozen=True)
class Wheel:
    """A rigid wheel (Table 2: R = 15 cm, B = 10 cm).

    Attributes:
        radius: R [m].
        width: B [m]; also Bekker's b, as in Muro's model.
    """

    radius: float
    width: float

    def __post_init__(self):
        check_range("wheel.radius", self.radius, low=0.0, high=10.0, low_open=True)
        check_range("wheel.width", self.width, low=0.0, high=10.0, low_open=True)
