"""Strict, typed schemas of the data files: soils (Table 1) and vehicles (Table 2).

Files say which units they are written in (``units = "paper"`` or ``"SI"``); these models validate the numbers as
written, then convert them to the SI dataclasses the physics reads (``Soil``, ``Vehicle``), through
``terrasim.units`` only. Unknown keys, wrong types and out-of-range values are errors that name the field.

Each key's meaning is its ``description``; its unit ``json_schema_extra["unit"]`` is "paper | SI" where the
file's ``units`` decide it ("-" for a pure number). docs/scenes.md is generated from them.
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

    k_c: float = Field(ge=0.0, description="k_c, the cohesive modulus", json_schema_extra={
        "unit": "N cm^-(n+1) | N m^-(n+1)"})
    k_phi: float = Field(ge=0.0, description="k_phi, the frictional modulus", json_schema_extra={
        "unit": "N cm^-(n+2) | N m^-(n+2)"})
    n: float = Field(gt=0.0, le=2.0, description="n, the sinkage exponent", json_schema_extra={"unit": "-"})


class ShearCurve(StrictModel):
    """tau = (m_c + m_f sigma)(1 - exp(-a j)). Paper: m_c in kPa, a in cm^-1; SI: Pa, m^-1."""

    m_c: float = Field(ge=0.0, description="m_c, the cohesive term of the shear strength",
                       json_schema_extra={"unit": "kPa | Pa"})
    m_f: float = Field(ge=0.0, le=5.0, description="m_f, the frictional term (tan phi)",
                       json_schema_extra={"unit": "-"})
    a: float = Field(gt=0.0, description="a, the rate constant of the shear curve (1/K)",
                     json_schema_extra={"unit": "cm^-1 | m^-1"})


class SlipSinkageCurve(StrictModel):
    """s_s = c0 p^c1 j^c2. Paper: s_s and j in cm, p in kPa; SI: m and Pa. k0, n0 are kept as data only."""

    k0: float | None = Field(default=None, ge=0.0, description="k0, the traction plate's static sinkage modulus "
                             "(data only)", json_schema_extra={"unit": "N cm^-(n0+2) | N m^-(n0+2)"})
    n0: float | None = Field(default=None, gt=0.0, description="n0, its exponent (data only)",
                             json_schema_extra={"unit": "-"})
    c0: float = Field(ge=0.0, description="c0 of s_s = c0 p^c1 j^c2", json_schema_extra={
        "unit": "cm^(1-c2) kPa^-c1 | m^(1-c2) Pa^-c1"})
    c1: float = Field(ge=0.0, le=5.0, description="c1, the pressure exponent", json_schema_extra={"unit": "-"})
    c2: float = Field(ge=0.0, le=5.0, description="c2, the slippage exponent", json_schema_extra={"unit": "-"})


class UnresolvedValues(StrictModel):
    """Printed values whose meaning is not known; carried as data, used by no equation."""

    values: list[float] = Field(default_factory=list, description="values printed without a known meaning")


class ScmParameters(StrictModel):
    """Chrono SCM's soil parameters under SCM's names, SI (``terrasim.analytic.scm``): Bekker Kphi [Pa/m^n],
    Kc [Pa/m^(n-1)], n; Mohr cohesion [Pa] and friction angle [deg]; Janosi J [m]; elastic K [Pa/m] (> Kphi);
    damping R [Pa s/m]."""

    Bekker_Kphi: float = Field(ge=0.0, description="Bekker's frictional modulus", json_schema_extra={"unit": "Pa/m^n"})
    Bekker_Kc: float = Field(ge=0.0, description="Bekker's cohesive modulus", json_schema_extra={"unit": "Pa/m^(n-1)"})
    Bekker_n: float = Field(gt=0.0, le=2.0, description="Bekker's sinkage exponent", json_schema_extra={"unit": "-"})
    Mohr_cohesion: float = Field(ge=0.0, description="Mohr-Coulomb cohesion", json_schema_extra={"unit": "Pa"})
    Mohr_friction: float = Field(gt=0.0, lt=90.0, description="Mohr-Coulomb friction angle",
                                 json_schema_extra={"unit": "deg"})
    Janosi_shear: float = Field(gt=0.0, description="Janosi-Hanamoto shear deformation modulus",
                                json_schema_extra={"unit": "m"})
    elastic_K: float = Field(gt=0.0, description="elastic unloading stiffness, above Bekker_Kphi",
                             json_schema_extra={"unit": "Pa/m"})
    damping_R: float = Field(default=0.0, ge=0.0, description="viscous damping of the normal stress",
                             json_schema_extra={"unit": "Pa s/m"})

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

    name: str = Field(min_length=1, description="the soil's name, in reports")
    aliases: list[str] = Field(default_factory=list, description="other names it is found by (front, rear)")
    description: str = Field(default="", description="one line on the soil")
    source: str = Field(default="", description="where its constants come from")
    units: UnitSystem = Field(description="the units its numbers are written in: paper (N, cm, kPa) or SI")
    law: Literal["muro", "scm"] = Field(default="muro", description="Muro's constants (loading, unloading, shear, "
                                        "slip_sinkage) or Chrono SCM's (scm, SI)")
    loading: PressureCurve | None = Field(default=None, description="plate loading test, p = (k_c / b + k_phi) z^n "
                                          "(Muro: required)")
    unloading: PressureCurve | None = Field(default=None, description="plate unloading and reloading test, the same "
                                            "form from the rebounded surface (Muro: required)")
    shear: ShearCurve | None = Field(default=None, description="plate traction test, tau = (m_c + m_f sigma)(1 - "
                                     "exp(-a j)) (Muro: required)")
    slip_sinkage: SlipSinkageCurve | None = Field(default=None, description="plate slip-sinkage test, s_s = c0 p^c1 "
                                                  "j^c2 (unset: no slip sinkage)")
    scm: ScmParameters | None = Field(default=None, description="SCM's constants, law = scm only")
    unresolved: UnresolvedValues | None = Field(default=None, description="printed values no equation uses")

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

    radius: float = Field(gt=0.0, description="the wheel's radius R", json_schema_extra={"unit": "cm | m"})
    width: float = Field(gt=0.0, description="the wheel's width B", json_schema_extra={"unit": "cm | m"})


class VehicleFile(StrictModel):
    """A vehicle of the vehicle library (``scenes/vehicles/*.toml``) or an inline ``[vehicle]`` table.

    Paper units: weight in kN, lengths in cm, speed in cm/s. SI: N, m, m/s. ``eccentricity`` is dimensionless.
    """

    name: str = Field(min_length=1, description="the vehicle's name, in reports")
    description: str = Field(default="", description="one line on the vehicle")
    source: str = Field(default="", description="where its dimensions come from")
    units: UnitSystem = Field(description="the units its numbers are written in: paper (kN, cm, cm/s) or SI")
    weight: float = Field(gt=0.0, description="W, the vehicle's weight", json_schema_extra={"unit": "kN | N"})
    wheelbase: float = Field(gt=0.0, description="D, between the axles", json_schema_extra={"unit": "cm | m"})
    wheels_per_axle: int = Field(ge=1, le=8, description="wheels on each axle, all alike (the model is planar)",
                                 json_schema_extra={"unit": "-"})
    eccentricity: float = Field(ge=ECCENTRICITY_RANGE[0], le=ECCENTRICITY_RANGE[1], description="e, the centre of "
                                "gravity's offset behind the wheelbase's middle, a fraction of D",
                                json_schema_extra={"unit": "-"})
    cg_height: float = Field(ge=0.0, description="h_g, the centre of gravity's height above the axles' line",
                             json_schema_extra={"unit": "cm | m"})
    pull_offset: float = Field(description="L, where the drawbar pull acts, behind the vehicle's middle",
                               json_schema_extra={"unit": "cm | m"})
    pull_height: float = Field(ge=0.0, description="H, the drawbar pull's height above the axles' line",
                               json_schema_extra={"unit": "cm | m"})
    speed: float = Field(gt=0.0, description="the wheels' peripheral speed R omega", json_schema_extra={
        "unit": "cm/s | m/s"})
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
