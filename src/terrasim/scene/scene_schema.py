"""The schema of a scene file (``scenes/*.toml``): terrain, soils, vehicle, drive, run, outputs. SI throughout;
a key in other units says so (``slope_deg``). Unknown keys, wrong types, out-of-range or inconsistent values are
errors that name the field, before any work starts.

Each key's meaning is its ``description`` and its unit ``json_schema_extra["unit"]`` ("-" for a pure number):
``terrasim scene-keys`` and docs/scenes.md are generated from them (``terrasim.scene.keys``).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, model_validator

from terrasim.scene.schema import SoilFile, StrictModel, VehicleFile
from terrasim.vehicle.geometry import ECCENTRICITY_RANGE, Layout

LAYOUTS = tuple(layout.value for layout in Layout)
Pair = Annotated[list[float], Field(min_length=2, max_length=2)]  # TOML arrays are lists: [low, high], [x, value]


class SceneInfo(StrictModel):
    """The scene's name and what it shows."""

    name: str = Field(min_length=1, description="the scene's name, in reports and run summaries")
    description: str = Field(default="", description="one line on what the scene shows")


class Feature(StrictModel):
    """A shape added to the undeformed surface: a smooth bump (cosine), a ditch (negative bump), or a ramp."""

    kind: Literal["bump", "ditch", "ramp"] = Field(description="a cosine bump, a cosine ditch, or a linear ramp")
    x: float = Field(description="centre (bump, ditch) or start (ramp) along the terrain",
                     json_schema_extra={"unit": "m"})
    length: float = Field(gt=0.0, description="length along the terrain (a ramp rises over it, then stays)",
                          json_schema_extra={"unit": "m"})
    height: float = Field(gt=0.0, le=1.0, description="bump height, ditch depth or ramp rise",
                          json_schema_extra={"unit": "m"})


class HeightMap(StrictModel):
    """A height map file beside the scene: a PNG (grey levels 0..max scaled to [0, scale] m) or a .npy array [m],
    resampled to the grid (rows = y, columns = x)."""

    file: str = Field(min_length=1, description="a PNG or .npy file, relative to the scene file's folder")
    scale: float = Field(default=1.0, gt=0.0, le=10.0, description="the height of a full-white PNG pixel; a factor "
                         "on a .npy's heights", json_schema_extra={"unit": "m"})


class Roughness(StrictModel):
    """A random rough surface added to the undeformed surface (``terrasim.scene.roughness``): a Gaussian random field
    of a given RMS height and correlation length, its covariance Gaussian or exponential, or ISO 8608's road profile
    PSD of a road class. Drawn from the terrain's seed."""

    kind: Literal["gaussian", "exponential", "iso8608"] = Field(description="gaussian: covariance rms^2 exp(-(r/l)^2); "
                                                                "exponential: rms^2 exp(-r/l); iso8608: the PSD "
                                                                "G_d(n) = G_d(n0) (n/n0)^-2 of road_class")
    rms: float | None = Field(default=None, ge=0.0, le=1.0, description="the RMS height (gaussian, exponential), at "
                              "most the smaller wheel's radius", json_schema_extra={"unit": "m"})
    correlation_length: float | None = Field(default=None, gt=0.0, le=1000.0, description="l, the lag at which the "
                                             "height's autocorrelation falls to 1/e (gaussian, exponential): from 2 "
                                             "cells to the terrain's length", json_schema_extra={"unit": "m"})
    road_class: Literal["A", "B", "C", "D", "E", "F", "G", "H"] | None = Field(
        default=None, description="the ISO 8608 road class (iso8608): G_d(n0) = 16e-6 m^3 (A) to 262144e-6 m^3 (H) at "
        "n0 = 0.1 cycles/m, from one wave over the terrain's length to the grid's Nyquist frequency")


SoilConstant = Literal["k_c", "k_phi", "k_c_unload", "k_phi_unload", "cohesion", "friction", "shear_rate"]


class SoilVariation(StrictModel):
    """Soil constants multiplied, cell by cell, by a lognormal random field of mean 1 (``terrasim.scene.soil_fields``),
    quantised into equally likely classes (soils of the grid's soil table). Drawn from the terrain's seed."""

    constants: Annotated[list[SoilConstant], Field(min_length=1)] = Field(
        description="the soil constants multiplied, all by the same field (SI names, as the sweep's soil axes)")
    cov: float = Field(gt=0.0, le=1.0, description="the multiplier's coefficient of variation (its standard deviation; "
                       "its mean is 1)", json_schema_extra={"unit": "-"})
    correlation_length: float = Field(gt=0.0, le=1000.0, description="the correlation length of the multiplier's "
                                      "logarithm (Gaussian covariance): from 2 cells to the terrain's length",
                                      json_schema_extra={"unit": "m"})
    classes: int = Field(default=16, ge=2, le=64, description="the equally likely classes the field is quantised "
                         "into, each a soil of the grid", json_schema_extra={"unit": "-"})


class SoilPatch(StrictModel):
    """A region of another soil: x (and y) intervals in metres from the terrain's corner."""

    soil: str | SoilFile = Field(description="the patch's soil: a soil name or an inline soil table")
    x: Pair = Field(description="[low, high] along the terrain, from its start: the cells whose centres lie from low "
                    "(included) to high (excluded)", json_schema_extra={"unit": "m"})
    y: Pair | None = Field(default=None, description="[low, high] across the terrain, from its edge, the same way "
                           "(unset: all across)", json_schema_extra={"unit": "m"})

    @model_validator(mode="after")
    def _ordered(self):
        for name, interval in (("x", self.x), ("y", self.y)):
            if interval is not None and not interval[0] < interval[1]:
                raise ValueError(f"an interval [low, high] with low < high for {name} (got {list(interval)})")
        return self


class TerrainSpec(StrictModel):
    """The soil grid. x runs along the slope (travel), y across; one wheel track wide (the axle's two wheels are
    taken as equal: the vehicle model is planar)."""

    length: float = Field(gt=0.0, le=1000.0, description="length along the slope (the direction of travel); it "
                          "holds the vehicle (wheelbase + 2 R) and its run", json_schema_extra={"unit": "m"})
    width: float = Field(gt=0.0, le=100.0, description="width across the slope, at least a wheel's width",
                         json_schema_extra={"unit": "m"})
    cell_size: float = Field(gt=0.0, le=1.0, description="grid cell edge: at most R/5 of the smaller wheel, >= 2 "
                             "cells across, <= 2e8 cells", json_schema_extra={"unit": "m"})
    slope: float | None = Field(default=None, gt=-math.pi / 2, lt=math.pi / 2, description="inclination, uphill > 0 "
                                "(one of slope, slope_deg, slope_profile; none: level)",
                                json_schema_extra={"unit": "rad"})
    slope_deg: float | None = Field(default=None, gt=-90.0, lt=90.0, description="the inclination in degrees, "
                                    "instead of slope", json_schema_extra={"unit": "deg"})
    slope_profile: list[Pair] | None = Field(default=None, description="[[x, slope], ...]: the slope [rad] against "
                                             "x [m], linear between >= 2 points of increasing x, |slope| < pi/2",
                                             json_schema_extra={"unit": "m, rad"})
    features: list[Feature] = Field(default_factory=list, description="shapes added to the undeformed surface")
    height_map: HeightMap | None = Field(default=None, description="a height map added to the undeformed surface")
    soil: str | SoilFile = Field(default="muro1997-loose", description="the terrain's soil: a soil name "
                                 "(scenes/soils/*.toml, or an alias such as front) or an inline soil table")
    patches: list[SoilPatch] = Field(default_factory=list, description="regions of another soil")
    roughness: Roughness | None = Field(default=None, description="a random rough surface added to the undeformed "
                                        "surface")
    soil_variation: SoilVariation | None = Field(default=None, description="a random variation of soil constants over "
                                                 "the terrain, on the terrain's soil and the patches'")
    seed: int = Field(default=0, ge=0, description="the seed of the terrain's random parts: the roughness and the soil "
                      "variation draw from independent streams of it", json_schema_extra={"unit": "-"})

    @model_validator(mode="after")
    def _one_slope(self):
        given = [name for name in ("slope", "slope_deg", "slope_profile") if getattr(self, name) is not None]
        if len(given) > 1:
            raise ValueError(f"one of slope, slope_deg, slope_profile (got {', '.join(given)})")
        if self.slope_profile is not None:
            xs = [x for x, _ in self.slope_profile]
            if len(xs) < 2 or any(b <= a for a, b in zip(xs, xs[1:])):
                raise ValueError("a slope_profile of >= 2 points with increasing x")
            if any(abs(beta) >= math.pi / 2 for _, beta in self.slope_profile):
                raise ValueError("slope_profile slopes in (-pi/2, pi/2) rad")
        if self.cell_size * 2 > min(self.length, self.width):
            raise ValueError(f"a cell_size that leaves at least 2 cells across the terrain ({self.cell_size} m leaves "
                             "fewer)")
        if self.length / self.cell_size * self.width / self.cell_size > 2e8:
            raise ValueError("at most 2e8 cells (this terrain has more: use a larger cell_size or a smaller terrain)")
        return self

    def slope_at(self, x):
        """The terrain's inclination at distance x along it [rad]."""
        import numpy as np

        if self.slope_profile is not None:
            xs, betas = zip(*self.slope_profile)
            return np.interp(x, xs, betas)
        if self.slope_deg is not None:
            return math.radians(self.slope_deg) + 0.0 * np.asarray(x)
        return (self.slope or 0.0) + 0.0 * np.asarray(x)


class VehicleSpec(StrictModel):
    """A vehicle of the library by name, with any dimension overridden (SI)."""

    name: str = Field(default="muro1997", description="a vehicle of the library (scenes/vehicles/*.toml)")
    eccentricity: float | None = Field(default=None, ge=ECCENTRICITY_RANGE[0], le=ECCENTRICITY_RANGE[1],
                                       description="e, the centre of gravity's offset behind the wheelbase's middle, "
                                       "a fraction of the wheelbase (unset: the vehicle's)",
                                       json_schema_extra={"unit": "-"})
    pull_height: float | None = Field(default=None, ge=0.0, le=10.0, description="H, the drawbar pull's height "
                                      "(unset: the vehicle's)", json_schema_extra={"unit": "m"})
    cg_height: float | None = Field(default=None, ge=0.0, le=10.0, description="h_g, the centre of gravity's height "
                                    "(unset: the vehicle's)", json_schema_extra={"unit": "m"})
    weight: float | None = Field(default=None, gt=0.0, description="W, the vehicle's weight (unset: the vehicle's)",
                                 json_schema_extra={"unit": "N"})
    speed: float | None = Field(default=None, gt=0.0, le=10.0, description="peripheral speed R omega of the wheels "
                                "(unset: the vehicle's)", json_schema_extra={"unit": "m/s"})
    inline: VehicleFile | None = Field(default=None, description="a whole vehicle table instead of a library name")


class ScheduleStep(StrictModel):
    """A slip from a distance travelled on."""

    x: float = Field(description="from this distance travelled by the rear axle on", json_schema_extra={"unit": "m"})
    slip: float = Field(gt=-1.0, lt=1.0, description="the slip (a skid < 0 when braking) from x on",
                        json_schema_extra={"unit": "-"})


class DriveSpec(StrictModel):
    """Layout and control: a constant slip (skid), or a schedule of slips against distance."""

    layout: Literal["4WD", "RWD", "FWD", "4WB", "RWB", "FWB"] = Field(
        description="which axles drive (D) or brake (B): four-wheel, rear or front")
    slip: float | None = Field(default=None, gt=-1.0, lt=1.0, description="the constant slip: in [0, 1) driving, a "
                               "skid in (-1, 0] braking (one of slip and schedule)", json_schema_extra={"unit": "-"})
    schedule: list[ScheduleStep] | None = Field(default=None, description="slips against distance, instead of slip "
                                                "(the first step's slip until its x)")
    soil_mode: Literal["paper", "memory"] = Field(default="memory", description="memory: the rear wheel meets the rut "
                                                  "the front wheel left; paper: it meets rear_soil, as in the paper")
    rear_soil: str | SoilFile = Field(default="muro1997-compacted", description="the rear wheel's soil in paper mode: "
                                      "a soil name or an inline soil table")

    @model_validator(mode="after")
    def _control(self):
        if (self.slip is None) == (self.schedule is None):
            raise ValueError("exactly one of slip and schedule")
        braking = self.layout.endswith("B")
        slips = [self.slip] if self.slip is not None else [step.slip for step in self.schedule]
        if braking and any(s > 0.0 for s in slips):
            raise ValueError(f"skids in (-1, 0] for {self.layout}, a braking layout (got {slips})")
        if not braking and any(s < 0.0 for s in slips):
            raise ValueError(f"slips in [0, 1) for {self.layout}, a driving layout (got {slips})")
        return self

    def slip_at(self, distance: float) -> float:
        if self.slip is not None:
            return self.slip
        current = self.schedule[0].slip
        for step in self.schedule:
            if distance >= step.x:
                current = step.slip
        return current


class BulldozingSpec(StrictModel):
    """Soil the wheel displaces, put on berms beside (and ahead of) the rut. Off by default."""

    enabled: bool = Field(default=False, description="put the displaced soil on berms")
    compaction_fraction: float = Field(default=0.7, ge=0.0, le=1.0, description="the share of the rut's volume that "
                                       "is compaction (the rest is displaced)", json_schema_extra={"unit": "-"})
    berm_width: float = Field(default=0.02, gt=0.0, le=1.0, description="each berm's width, either side of the track",
                              json_schema_extra={"unit": "m"})
    ahead_fraction: float = Field(default=0.0, ge=0.0, le=1.0, description="the share of the displaced soil pushed "
                                  "ahead of the wheel", json_schema_extra={"unit": "-"})


class RunSpec(StrictModel):
    """The traverse: where it starts, how far, step length, frames, backend."""

    start: float | None = Field(default=None, ge=0.0, description="the rear axle's start along the terrain (unset: "
                                "its radius and two cells from the start)", json_schema_extra={"unit": "m"})
    distance: float = Field(gt=0.0, le=1000.0, description="distance travelled by the rear axle; the front wheel "
                            "stays on the terrain", json_schema_extra={"unit": "m"})
    step_length: float | None = Field(default=None, gt=0.0, le=1.0, description="travel per step, >= a fifth of a "
                                      "cell (unset: one cell)", json_schema_extra={"unit": "m"})
    frame_every: int = Field(default=10, ge=1, le=100000, description="a saved surface frame every this many steps",
                             json_schema_extra={"unit": "steps"})
    backend: Literal["numpy", "warp", "taichi"] = Field(default="warp", description="the grid kernels' backend")
    device: str = Field(default="cpu", description="cpu, cuda or cuda:N")
    samples: int = Field(default=4, ge=1, le=16, description="sub-cells per cell along x, against aliasing "
                         "(kernels/README.md)", json_schema_extra={"unit": "-"})
    model: Literal["grid", "scm", "particles"] = Field(
        default="grid", description="grid: the quasi-static traverse on the soil grid (Muro's law; an SCM soil's laws "
        "on Muro's rim); scm: Chrono SCM's own contact, the vehicle time-stepped on its nodes (the [scm] table); "
        "particles: the wheels in the particle soil, MLS-MPM sand (the [particles] table)")
    # Off: keep driving at the commanded slip and record the verdict each step (the paper's operating points)
    stop_when_immobilised: bool = Field(default=True, description="stop when the vehicle cannot climb (T_D < 0) or "
                                        "its brakes cannot hold it (T_B > 0); false: record T_D < 0 as a push needed")


class ScmSpec(StrictModel):
    """SCM's time-stepped traverse (``run.model = "scm"``): its step, its patch rule, the bodies' inertias, and K, R
    for a Muro soil (an SCM soil keeps its own unless given)."""

    time_step: float = Field(default=1e-3, gt=0.0, le=0.01, description="the time step (Chrono's SCM demos' 1 ms); "
                             "below the heave and pitch stability limit, checked", json_schema_extra={"unit": "s"})
    bekker_b: Literal["patch", "fixed"] = Field(default="patch", description="Bekker's b: each wheel's patch "
                                                "(Chrono's 2 A / P of the nodes its rays hit) or its width")
    wheel_inertia: float = Field(default=1.0, gt=0.0, le=1000.0, description="a towed wheel's spin inertia",
                                 json_schema_extra={"unit": "kg m^2"})
    pitch_inertia: float | None = Field(default=None, gt=0.0, description="the body's pitch inertia about G, one "
                                        "track's (unset: its mass at the axles, m (D/2)^2)",
                                        json_schema_extra={"unit": "kg m^2"})
    elastic_K: float | None = Field(default=None, gt=0.0, description="SCM's elastic stiffness (unset: the soil's, "
                                    "5e8 for a Muro soil)", json_schema_extra={"unit": "Pa/m"})
    damping_R: float | None = Field(default=None, ge=0.0, description="SCM's damping (unset: the soil's, 3e4 for a "
                                    "Muro soil)", json_schema_extra={"unit": "Pa s/m"})


class ParticleSpec(StrictModel):
    """The particle soil's traverse (``run.model = "particles"``): the lattice, the sand (its friction angle the
    soil's, atan m_f), the bin's cross-section, the rim's friction and the rows' time window."""

    cell_size: float = Field(default=0.02, gt=0.0, le=0.1, description="the lattice spacing h, at most R / 4 (2 cm: "
                             "a first look on a CPU; 5 mm on a GPU)", json_schema_extra={"unit": "m"})
    particles_per_axis: int = Field(default=2, ge=1, le=4, description="particles a cell along each axis (2: 8 a "
                                    "cell)", json_schema_extra={"unit": "-"})
    cohesion: float | None = Field(default=None, ge=0.0, description="the sand's cohesion (unset: the soil's m_c; "
                                   "terrasim calibrate --particles gives the one that bears Table 1's plates)",
                                   json_schema_extra={"unit": "Pa"})
    young_modulus: float = Field(default=1.0e7, gt=0.0, description="the sand's Young's modulus",
                                 json_schema_extra={"unit": "Pa"})
    poisson_ratio: float = Field(default=0.3, ge=0.0, lt=0.5, description="the sand's Poisson's ratio",
                                 json_schema_extra={"unit": "-"})
    density: float = Field(default=1520.0, gt=0.0, description="the sand's density (Table 1's front soil)",
                           json_schema_extra={"unit": "kg/m^3"})
    fit: Literal["plane_strain", "triaxial_compression"] = Field(
        default="plane_strain", description="the stress path the Drucker-Prager cone matches Mohr-Coulomb's phi on")
    rim_friction: float = Field(default=0.434, ge=0.0, description="Coulomb coefficient soil-rim (the front soil's "
                                "m_f: a rough rim)", json_schema_extra={"unit": "-"})
    bin_width: float = Field(default=0.2, gt=0.0, description="the bin's width across the track",
                             json_schema_extra={"unit": "m"})
    bin_depth: float = Field(default=0.12, gt=0.0, description="the sand's depth", json_schema_extra={"unit": "m"})
    window: float = Field(default=0.05, gt=0.0, le=1.0, description="a row of the time series: the wheels' forces "
                          "averaged over this time", json_schema_extra={"unit": "s"})
    wheel_inertia: float = Field(default=1.0, gt=0.0, le=1000.0, description="a towed axle's spin inertia (its "
                                 "wheels', shared between them)", json_schema_extra={"unit": "kg m^2"})
    backend: Literal["warp", "taichi"] = Field(default="warp", description="the particle kernels' backend (on "
                                               "run.device)")


class RenderSpec(StrictModel):
    """Rendering defaults for ``terrasim render`` and ``terrasim run --render``."""

    field: str = Field(default="rut_depth", description="the field drawn: rut_depth, height, sinkage_max, "
                       "pressure_max, recovery or displaced (terrasim render --field)")
    colormap: str = Field(default="viridis", description="viridis, magma, inferno, plasma or cividis")
    vmin: float | None = Field(default=None, description="the colour range's low end, in the field's display unit "
                               "(mm, kPa; unset: the run's)", json_schema_extra={"unit": "mm | kPa"})
    vmax: float | None = Field(default=None, description="the colour range's high end, above vmin (unset: the run's)",
                               json_schema_extra={"unit": "mm | kPa"})
    fps: int = Field(default=12, ge=1, le=120, description="the video's frame rate",
                     json_schema_extra={"unit": "1/s"})
    scale: int = Field(default=3, ge=1, le=20, description="pixels a cell in images and videos",
                       json_schema_extra={"unit": "px"})


class SceneFile(StrictModel):
    """A scene file: its tables."""

    scene: SceneInfo
    terrain: TerrainSpec
    vehicle: VehicleSpec = Field(default_factory=VehicleSpec)
    drive: DriveSpec
    run: RunSpec
    bulldozing: BulldozingSpec = Field(default_factory=BulldozingSpec)
    scm: ScmSpec = Field(default_factory=ScmSpec)
    particles: ParticleSpec = Field(default_factory=ParticleSpec)
    render: RenderSpec = Field(default_factory=RenderSpec)
    sweep: dict | None = Field(default=None, description="read by terrasim sweep, with its own schema "
                               "(terrasim.sweep.spec.SweepSpec)")

    @model_validator(mode="after")
    def _run_fits(self):
        if self.run.step_length is not None and self.run.step_length < 0.2 * self.terrain.cell_size:
            raise ValueError(f"a run.step_length of at least a fifth of a cell ({self.run.step_length} m is less)")
        return self
