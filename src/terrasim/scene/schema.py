"""Strict, typed schemas of the data files: soils (Table 1) and vehicles (Table 2).

Files say which units they are written in (``units = "paper"`` or ``"SI"``); these models validate the numbers as
written, then convert them to the SI dataclasses the physics reads (``Soil``, ``Vehicle``), through
``terrasim.units`` only. Unknown keys, wrong types and out-of-range values are errors that name the field.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from terrasim import units
from terrasim.analytic.soil import Soil, Wheel
from terrasim.vehicle.geometry import ECCENTRICITY_RANGE, Vehicle

UnitSystem = Literal["paper", "SI"]


class StrictModel(BaseModel):
    """Base of every file schema: no unknown keys, no type coercion, no inf/nan, immutable."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)


class PressureCurve(StrictModel):
    """p = (k_c / b + k_phi) z^n. Paper units: k_c in N cm^-(n+1), k_phi in N cm^-(n+2); SI: N m^-(n+1), N m^-(n+2)."""

    k_c: float = Field(ge=0.0)
    k_phi: float = Field(ge=0.0)
    n: float = Field(gt=0.0, le=2.0)


class ShearCurve(StrictModel):
    """tau = (m_c + m_f sigma)(1 - exp(-a j)). Paper: m_c in kPa, a in cm^-1; SI: Pa, m^-1."""

    m_c: float = Field(ge=0.0)
    m_f: float = Field(ge=0.0, le=5.0)
    a: float = Field(gt=0.0)


class SlipSinkageCurve(StrictModel):
    """s_s = c0 p^c1 j^c2. Paper: s_s and j in cm, p in kPa; SI: m and Pa. k0, n0 are kept as data only."""

    k0: float | None = Field(default=None, ge=0.0)
    n0: float | None = Field(default=None, gt=0.0)
    c0: float = Field(ge=0.0)
    c1: float = Field(ge=0.0, le=5.0)
    c2: float = Field(ge=0.0, le=5.0)


class UnresolvedValues(StrictModel):
    """Printed values whose meaning is not known; carried as data, used by no equation."""

    values: list[float] = Field(default_factory=list)


class ScmParameters(StrictModel):
    """Chrono SCM's soil parameters under SCM's names, SI (``terrasim.analytic.scm``): Bekker Kphi [Pa/m^n],
    Kc [Pa/m^(n-1)], n; Mohr cohesion [Pa] and friction angle [deg]; Janosi J [m]; elastic K [Pa/m] (> Kphi);
    damping R [Pa s/m]."""

    Bekker_Kphi: float = Field(ge=0.0)
    Bekker_Kc: float = Field(ge=0.0)
    Bekker_n: float = Field(gt=0.0, le=2.0)
    Mohr_cohesion: float = Field(ge=0.0)
    Mohr_friction: float = Field(gt=0.0, lt=90.0)
    Janosi_shear: float = Field(gt=0.0)
    elastic_K: float = Field(gt=0.0)
    damping_R: float = Field(default=0.0, ge=0.0)

    @model_validator(mode="after")
    def _elastic_above_plastic(self):
        if self.elastic_K <= self.Bekker_Kphi:
            raise ValueError(f"elastic_K > Bekker_Kphi = {self.Bekker_Kphi:g} Pa/m (SCM's elastic range lies above the "
                             f"plastic one; elastic_K = {self.elastic_K:g})")
        return self


class SoilFile(StrictModel):
    """A soil of the soil library (``scenes/soils/*.toml``) or an inline ``[soil]`` table of a scene: Muro's
    constants (``[loading]``, ``[unloading]``, ``[shear]``, ``[slip_sinkage]``), or ``law = "scm"`` and an ``[scm]``
    table under Chrono SCM's names (SI)."""

    name: str = Field(min_length=1)
    aliases: list[str] = Field(default_factory=list)
    description: str = ""
    source: str = ""
    units: UnitSystem
    law: Literal["muro", "scm"] = "muro"
    loading: PressureCurve | None = None
    unloading: PressureCurve | None = None
    shear: ShearCurve | None = None
    slip_sinkage: SlipSinkageCurve | None = None
    scm: ScmParameters | None = None
    unresolved: UnresolvedValues | None = None

    @model_validator(mode="after")
    def _tables_of_the_law(self):
        if self.law == "scm":
            if self.scm is None:
                raise ValueError("an [scm] table for law = 'scm' (Bekker_Kphi, Bekker_Kc, Bekker_n, Mohr_cohesion, "
                                 "Mohr_friction, Janosi_shear, elastic_K, damping_R)")
            if self.units != "SI":
                raise ValueError("units = 'SI' for an SCM soil (as SCM takes them)")
            extra = [name for name in ("loading", "unloading", "shear", "slip_sinkage") if getattr(self, name)]
            if extra:
                raise ValueError(f"no [{extra[0]}] table in an SCM soil (its constants are in [scm])")
        else:
            missing = [name for name in ("loading", "unloading", "shear") if getattr(self, name) is None]
            if missing:
                raise ValueError(f"a [{missing[0]}] table for a Muro soil (or law = 'scm' and an [scm] table)")
            if self.scm is not None:
                raise ValueError("law = 'scm' with an [scm] table")
        return self

    def to_soil(self) -> Soil:
        """The SI ``Soil`` the physics reads."""
        if self.law == "scm":
            from terrasim.analytic.scm import ScmSoil

            return ScmSoil(name=self.name, **self.scm.model_dump()).to_soil()
        loading, unloading, shear = self.loading, self.unloading, self.shear
        slip = self.slip_sinkage or SlipSinkageCurve(c0=0.0, c1=1.0, c2=1.0)
        if self.units == "paper":
            return Soil(
                name=self.name,
                k_c=units.modulus_to_si(loading.k_c, loading.n + 1.0),
                k_phi=units.modulus_to_si(loading.k_phi, loading.n + 2.0),
                n=loading.n,
                k_c_unload=units.modulus_to_si(unloading.k_c, unloading.n + 1.0),
                k_phi_unload=units.modulus_to_si(unloading.k_phi, unloading.n + 2.0),
                n_unload=unloading.n,
                cohesion=units.kpa_to_pa(shear.m_c),
                friction=shear.m_f,
                shear_rate=units.per_cm_to_per_m(shear.a),
                slip_sinkage_coefficient=units.slip_sinkage_coefficient_to_si(slip.c0, slip.c1, slip.c2),
                slip_sinkage_pressure_exponent=slip.c1,
                slip_sinkage_slippage_exponent=slip.c2,
            )
        return Soil(
            name=self.name,
            k_c=loading.k_c,
            k_phi=loading.k_phi,
            n=loading.n,
            k_c_unload=unloading.k_c,
            k_phi_unload=unloading.k_phi,
            n_unload=unloading.n,
            cohesion=shear.m_c,
            friction=shear.m_f,
            shear_rate=shear.a,
            slip_sinkage_coefficient=slip.c0,
            slip_sinkage_pressure_exponent=slip.c1,
            slip_sinkage_slippage_exponent=slip.c2,
        )


class WheelDimensions(StrictModel):
    """Radius and width. Paper: cm; SI: m."""

    radius: float = Field(gt=0.0)
    width: float = Field(gt=0.0)


class VehicleFile(StrictModel):
    """A vehicle of the vehicle library (``scenes/vehicles/*.toml``) or an inline ``[vehicle]`` table.

    Paper units: weight in kN, lengths in cm, speed in cm/s. SI: N, m, m/s. ``eccentricity`` is dimensionless.
    """

    name: str = Field(min_length=1)
    description: str = ""
    source: str = ""
    units: UnitSystem
    weight: float = Field(gt=0.0)
    wheelbase: float = Field(gt=0.0)
    wheels_per_axle: int = Field(ge=1, le=8)
    eccentricity: float = Field(ge=ECCENTRICITY_RANGE[0], le=ECCENTRICITY_RANGE[1])
    cg_height: float = Field(ge=0.0)
    pull_offset: float
    pull_height: float = Field(ge=0.0)
    speed: float = Field(gt=0.0)
    front_wheel: WheelDimensions
    rear_wheel: WheelDimensions

    def to_vehicle(self) -> Vehicle:
        """The SI ``Vehicle`` the physics reads."""
        length = units.cm_to_m if self.units == "paper" else float
        force = units.kn_to_n if self.units == "paper" else float
        wheel = lambda w: Wheel(radius=length(w.radius), width=length(w.width))  # noqa: E731
        return Vehicle(
            name=self.name,
            weight=force(self.weight),
            wheelbase=length(self.wheelbase),
            wheels_per_axle=self.wheels_per_axle,
            eccentricity=self.eccentricity,
            cg_height=length(self.cg_height),
            pull_offset=length(self.pull_offset),
            pull_height=length(self.pull_height),
            speed=length(self.speed),
            front_wheel=wheel(self.front_wheel),
            rear_wheel=wheel(self.rear_wheel),
        )
