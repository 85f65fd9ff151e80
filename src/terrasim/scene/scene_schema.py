"""The schema of a scene file (``scenes/*.toml``): terrain, soils, vehicle, drive, run, outputs. SI throughout;
a key in other units says so (``slope_deg``). Unknown keys, wrong types, out-of-range or inconsistent values are
errors that name the field, before any work starts.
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
    name: str = Field(min_length=1)
    description: str = ""


class Feature(StrictModel):
    """A shape added to the undeformed surface: a smooth bump (cosine), a ditch (negative bump), or a ramp."""

    kind: Literal["bump", "ditch", "ramp"]
    x: float  # centre (bump, ditch) or start (ramp) along the terrain [m]
    length: float = Field(gt=0.0)  # [m]
    height: float = Field(gt=0.0, le=1.0)  # bump height, ditch depth, ramp rise [m]


class HeightMap(StrictModel):
    """A height map file beside the scene: a PNG (grey levels 0..max scaled to [0, scale] m) or a .npy array [m],
    resampled to the grid (rows = y, columns = x)."""

    file: str = Field(min_length=1)
    scale: float = Field(default=1.0, gt=0.0, le=10.0)  # [m] for a full-white PNG pixel; multiplies a .npy


class SoilPatch(StrictModel):
    """A region of another soil: x (and y) intervals in metres from the terrain's corner."""

    soil: str | SoilFile
    x: Pair
    y: Pair | None = None

    @model_validator(mode="after")
    def _ordered(self):
        for name, interval in (("x", self.x), ("y", self.y)):
            if interval is not None and not interval[0] < interval[1]:
                raise ValueError(f"an interval [low, high] with low < high for {name} (got {list(interval)})")
        return self


class TerrainSpec(StrictModel):
    """The soil grid. x runs along the slope (travel), y across; one wheel track wide (the axle's two wheels are
    taken as equal: the vehicle model is planar)."""

    length: float = Field(gt=0.0, le=1000.0)  # [m]
    width: float = Field(gt=0.0, le=100.0)  # [m]
    cell_size: float = Field(gt=0.0, le=1.0)  # [m]
    slope: float | None = Field(default=None, gt=-math.pi / 2, lt=math.pi / 2)  # [rad], uphill positive
    slope_deg: float | None = Field(default=None, gt=-90.0, lt=90.0)  # the same in degrees
    slope_profile: list[Pair] | None = None  # [[x [m], slope [rad]], ...], linear between points
    features: list[Feature] = Field(default_factory=list)
    height_map: HeightMap | None = None
    soil: str | SoilFile = "muro1997-loose"
    patches: list[SoilPatch] = Field(default_factory=list)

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

    name: str = "muro1997"
    eccentricity: float | None = Field(default=None, ge=ECCENTRICITY_RANGE[0], le=ECCENTRICITY_RANGE[1])
    pull_height: float | None = Field(default=None, ge=0.0, le=10.0)  # H [m]
    cg_height: float | None = Field(default=None, ge=0.0, le=10.0)  # h_g [m]
    weight: float | None = Field(default=None, gt=0.0)  # W [N]
    speed: float | None = Field(default=None, gt=0.0, le=10.0)  # peripheral speed R omega [m/s]
    inline: VehicleFile | None = None  # a whole vehicle table instead of a library name


class ScheduleStep(StrictModel):
    x: float  # from this distance travelled [m]
    slip: float = Field(gt=-1.0, lt=1.0)


class DriveSpec(StrictModel):
    """Layout and control: a constant slip (skid), or a schedule of slips against distance."""

    layout: Literal["4WD", "RWD", "FWD", "4WB", "RWB", "FWB"]
    slip: float | None = Field(default=None, gt=-1.0, lt=1.0)
    schedule: list[ScheduleStep] | None = None
    soil_mode: Literal["paper", "memory"] = "memory"
    rear_soil: str | SoilFile = "muro1997-compacted"  # the rear wheel's soil in paper mode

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

    enabled: bool = False
    compaction_fraction: float = Field(default=0.7, ge=0.0, le=1.0)  # share of the rut volume that is compaction
    berm_width: float = Field(default=0.02, gt=0.0, le=1.0)  # each side of the track [m]
    ahead_fraction: float = Field(default=0.0, ge=0.0, le=1.0)  # share of the displaced soil pushed ahead


class RunSpec(StrictModel):
    """The traverse: where it starts, how far, step length, frames, backend."""

    start: float | None = Field(default=None, ge=0.0)  # rear axle start along the terrain [m] (default: R + margin)
    distance: float = Field(gt=0.0, le=1000.0)  # distance travelled by the rear axle [m]
    step_length: float | None = Field(default=None, gt=0.0, le=1.0)  # travel per step [m] (default: cell size)
    frame_every: int = Field(default=10, ge=1, le=100000)  # a surface frame every this many steps
    backend: Literal["numpy", "warp", "taichi"] = "warp"
    device: str = "cpu"
    samples: int = Field(default=4, ge=1, le=16)  # sub-cells per cell along x (kernels/README.md: aliasing)
    # Stop when the vehicle cannot climb (T_D < 0) or its brakes cannot hold it (T_B > 0). Off: keep driving at the
    # commanded slip and record the verdict each step (the paper's operating points, where T_D < 0 means a push).
    stop_when_immobilised: bool = True


class RenderSpec(StrictModel):
    """Rendering defaults for ``terrasim render`` and ``terrasim run --render`` (issue 6 reads these)."""

    field: str = "rut_depth"
    colormap: str = "viridis"
    vmin: float | None = None
    vmax: float | None = None
    fps: int = Field(default=12, ge=1, le=120)
    scale: int = Field(default=3, ge=1, le=20)  # pixels per cell


class SceneFile(StrictModel):
    scene: SceneInfo
    terrain: TerrainSpec
    vehicle: VehicleSpec = Field(default_factory=VehicleSpec)
    drive: DriveSpec
    run: RunSpec
    bulldozing: BulldozingSpec = Field(default_factory=BulldozingSpec)
    render: RenderSpec = Field(default_factory=RenderSpec)
    sweep: dict | None = None  # read by ``terrasim sweep`` (its own schema)

    @model_validator(mode="after")
    def _run_fits(self):
        if self.run.step_length is not None and self.run.step_length < 0.2 * self.terrain.cell_size:
            raise ValueError(f"a run.step_length of at least a fifth of a cell ({self.run.step_length} m is less)")
        return self
