"""The sweep spec (a ``[sweep]`` table in a scene file) and its expansion into scenarios and chunks.

Axes are named; each is a list or a range (``{start, stop, step}`` or ``{start, stop, count}``). Scenarios are the
cartesian product of the axes, optionally times an explicit list of ``points`` (each point a table of axis values,
e.g. a layout with its own eccentricity). Scenarios that differ only in *batch* axes (eccentricity, pull height,
slope, slip, load) share a *group* and are solved together, as worlds of the same launches; the other axes (layout,
soil constants, vehicle weight, cell size, backend, soil mode) make separate groups. Each group is cut into chunks of
``chunk_size`` scenarios: the unit of work, of checkpointing and of a Ray task.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from terrasim.analytic.soil import Soil
from terrasim.errors import InputError, check_range
from terrasim.scene.schema import StrictModel
from terrasim.vehicle.geometry import Layout

BATCH_AXES = ("eccentricity", "pull_height", "slope", "slip", "load")
GROUP_AXES = ("layout", "weight", "cell_size", "backend", "soil_mode", "samples")
SOIL_AXES = tuple(f"soil.{f.name}" for f in dataclasses.fields(Soil) if f.name != "name")
AXES = BATCH_AXES + GROUP_AXES + SOIL_AXES
# each output's SI unit (the value column holds SI; "-" dimensionless), for plots and tables
VEHICLE_OUTPUT_UNITS = {
    "effort": "N", "effort_front": "N", "effort_rear": "N", "front_load": "N", "rear_load": "N", "sinkage_front": "m",
    "sinkage_rear": "m", "total_sinkage": "m", "inclination": "rad", "slip_front": "-", "slip_rear": "-",
    "torque_front": "N m", "torque_rear": "N m"}
WHEEL_OUTPUT_UNITS = {
    "sinkage": "m", "sinkage_static": "m", "entry_angle": "rad", "torque": "N m", "driving_force": "N",
    "compaction_resistance": "N", "effective_force": "N", "recovery": "m"}
# a traverse's outputs, per world: T_D's mean over the run and over its steady part, the distance it went, the
# deepest rut, whether it went the whole way (1) or stopped (0)
TRAVERSE_OUTPUT_UNITS = {"mean_effort": "N", "steady_effort": "N", "distance": "m", "max_rut_depth": "m",
                         "mobile": "-"}
TRAVERSE_OUTPUTS = tuple(TRAVERSE_OUTPUT_UNITS)
VEHICLE_OUTPUTS = tuple(VEHICLE_OUTPUT_UNITS)
WHEEL_OUTPUTS = tuple(WHEEL_OUTPUT_UNITS)
DERIVED = ("tdmax", "e_opt", "beta_max")
MAX_AXIS_VALUES = 100_000


class Range(StrictModel):
    """An axis's values as a range: start to stop (included) by step, or count values evenly spaced."""

    start: float = Field(description="the first value", json_schema_extra={"unit": "the axis's"})
    stop: float = Field(description="the last value (reached, or not passed, by step)",
                        json_schema_extra={"unit": "the axis's"})
    step: float | None = Field(default=None, description="the spacing, leading from start to stop (one of step and "
                               "count)", json_schema_extra={"unit": "the axis's"})
    count: int | None = Field(default=None, ge=1, le=MAX_AXIS_VALUES, description="how many values, evenly spaced "
                              "(one of step and count)", json_schema_extra={"unit": "-"})

    @model_validator(mode="after")
    def _one(self):
        if (self.step is None) == (self.count is None):
            raise ValueError("a range with exactly one of step and count")
        if self.step is not None and (self.step == 0 or (self.stop - self.start) * self.step < 0):
            raise ValueError(f"a non-zero step that leads from {self.start} to {self.stop} (not {self.step})")
        if self.step is not None and (self.stop - self.start) / self.step + 1 > MAX_AXIS_VALUES:
            raise ValueError(f"at most {MAX_AXIS_VALUES} values, count's limit too (step {self.step} from {self.start} "
                             f"to {self.stop} gives more than {MAX_AXIS_VALUES} values)")
        return self

    def values(self) -> list[float]:
        if self.count is not None:
            return [float(v) for v in np.linspace(self.start, self.stop, self.count)]
        count = int(math.floor((self.stop - self.start) / self.step + 1e-9)) + 1
        return [float(np.round(self.start + k * self.step, 12)) for k in range(count)]


AxisValues = list[float] | list[str] | Range


class SweepSpec(StrictModel):
    """The ``[sweep]`` table of a scene file, read by ``terrasim sweep``: the axes swept (every combination a
    scenario, the rest of the scene as it is), the models solved and the outputs recorded."""

    kind: Literal["vehicle", "wheel", "traverse"] = Field(
        default="vehicle", description="the vehicle's equilibrium on a slope, one wheel (the front) at a load and "
        "slip, or the vehicle's traverse of its own terrain (axes: scene keys, as --set takes them)")
    models: list[Literal["grid", "analytic"]] = Field(default_factory=lambda: ["grid", "analytic"], min_length=1,
                                                      description="the wheel models solved, side by side")
    axes: dict[str, AxisValues] = Field(default_factory=dict, description="the swept axes: every combination of "
                                        "their values is a scenario", json_schema_extra={
                                            "key": "axis", "keys": list(AXES),  # the entries' names (docs)
                                            "entry": "an axis's values: an array, or a range table (start, stop, "
                                                     "step or count)"})
    points: list[dict[str, float | str]] = Field(default_factory=list, description="explicit points, each a table "
                                                 "of axis values (e.g. a layout with its own eccentricity), each "
                                                 "swept over the axes")
    outputs: list[str] | None = Field(default=None, description="the quantities recorded (unset: all of the "
                                      "kind's): vehicle " + ", ".join(VEHICLE_OUTPUTS) + "; wheel "
                                      + ", ".join(WHEEL_OUTPUTS))
    derived: list[Literal["tdmax", "e_opt", "beta_max"]] = Field(default_factory=list, description="tables derived "
                                                                 "when the sweep ends (vehicle sweeps)")
    chunk_size: int = Field(default=256, ge=1, le=1_000_000, description="scenarios solved together in one chunk "
                            "(the unit of work, of resuming and of a Ray task)", json_schema_extra={"unit": "-"})
    memory_limit_gb: float | None = Field(default=None, gt=0.0, description="refuse a sweep whose chunk is "
                                          "estimated above this (unset: a share of the machine's memory)",
                                          json_schema_extra={"unit": "GiB"})
    frames_for: list[int] = Field(default_factory=list, description="traverse sweeps: the scenarios whose surface "
                                  "frames are kept (for their rut videos; the others keep only their final terrain)")
    checkpoint_every: int = Field(default=50, ge=1, le=1_000_000, description="traverse sweeps: steps between a "
                                  "chunk's checkpoints (a killed sweep resumes from the last)",
                                  json_schema_extra={"unit": "steps"})

    @model_validator(mode="after")
    def _names(self):
        named = set(self.axes) | {key for point in self.points for key in point}
        unknown = sorted(named - set(AXES)) if self.kind != "traverse" else []  # (a traverse's: scene keys)
        if unknown:
            raise ValueError(f"axes among {', '.join(AXES)} (unknown sweep axis {unknown[0]!r})")
        for name, values in self.axes.items():
            if not isinstance(values, Range) and len(values) == 0:
                raise ValueError(f"at least one value on each axis (axis {name!r} is empty)")
            if isinstance(values, Range) and not values.values():
                raise ValueError(f"at least one value on each axis (the range of axis {name!r} holds none)")
        allowed = {"vehicle": VEHICLE_OUTPUTS, "wheel": WHEEL_OUTPUTS, "traverse": TRAVERSE_OUTPUTS}[self.kind]
        for output in self.outputs or []:
            if output not in allowed:
                raise ValueError(f"outputs of a {self.kind} sweep among {', '.join(allowed)} (unknown output "
                                 f"{output!r})")
        if self.kind != "vehicle" and self.derived:
            raise ValueError("a vehicle sweep for derived outputs (tdmax, e_opt, beta_max)")
        return self

    def output_names(self) -> tuple[str, ...]:
        return tuple(self.outputs) if self.outputs else {"vehicle": VEHICLE_OUTPUTS, "wheel": WHEEL_OUTPUTS,
                                                          "traverse": TRAVERSE_OUTPUTS}[self.kind]


@dataclasses.dataclass(frozen=True)
class Chunk:
    """A unit of work: scenarios of one group (all its group values equal), as plain data (it travels to Ray)."""

    index: int
    group: dict  # group axis values, soil overrides included
    scenarios: list[dict]  # batch axis values + scenario id

    @property
    def key(self) -> str:
        return f"{self.index:06d}"


def expand(spec: SweepSpec, defaults: dict) -> list[dict]:
    """Every scenario: a dict of every axis value (defaults filled in from the scene), plus a ``scenario`` id."""
    names = list(spec.axes)
    values = [spec.axes[n].values() if isinstance(spec.axes[n], Range) else list(spec.axes[n]) for n in names]
    points = spec.points or [{}]
    scenarios = []
    for point in points:
        for combination in itertools.product(*values):
            scenario = dict(defaults)
            scenario.update(point)
            scenario.update(dict(zip(names, combination)))
            scenarios.append(scenario)
    for number, scenario in enumerate(scenarios):
        scenario["scenario"] = number
        _validate_scenario(scenario, number)
    return scenarios


def _validate_scenario(scenario: dict, number: int) -> None:
    Layout.parse(scenario["layout"], f"sweep scenario {number}: layout")
    braking = Layout.parse(scenario["layout"]).braking
    field = f"sweep scenario {number}: slip"
    slip = check_range(field, scenario["slip"])  # a number first, then the layout's interval
    if (braking and not -1.0 < slip <= 0.0) or (not braking and not 0.0 <= slip < 1.0):
        raise InputError(field, slip,
                         f"{'a skid in (-1, 0]' if braking else 'a slip in [0, 1)'} for {scenario['layout']}")


def chunks(scenarios: list[dict], chunk_size: int) -> list[Chunk]:
    """Group scenarios by their group axes (order of first appearance), then cut each group into chunks."""
    groups: dict[str, list[dict]] = {}
    for scenario in scenarios:
        group = {k: v for k, v in scenario.items() if k in GROUP_AXES or k.startswith("soil.")}
        groups.setdefault(json.dumps(group, sort_keys=True), []).append(scenario)
    out = []
    for key, members in groups.items():
        group = json.loads(key)
        for start in range(0, len(members), chunk_size):
            batch = [{k: v for k, v in s.items() if k in BATCH_AXES or k == "scenario"} for s in members[start:start + chunk_size]]
            out.append(Chunk(index=len(out), group=group, scenarios=batch))
    return out


def digest(spec: SweepSpec, scene_hash: str) -> str:
    """Identity of a sweep: the scene and its spec. A resume only continues a sweep with the same digest."""
    return hashlib.sha256((scene_hash + spec.model_dump_json()).encode()).hexdigest()
