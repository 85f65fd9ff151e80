"""Every value a sweep's axes and points give, checked before the first scenario is solved, by the rules of the
scene field it stands for: a sweep refuses what ``terrasim run`` would refuse, naming the axis, the value and the
accepted range (a bad value found while the chunks run would only be a row of errors, after the work)."""

from __future__ import annotations

from typing import Annotated

from pydantic import ConfigDict, TypeAdapter, ValidationError

from terrasim.errors import InputError, check_range
from terrasim.scene.files import accepted_text
from terrasim.scene.scene_schema import DriveSpec, RunSpec, TerrainSpec, VehicleSpec
from terrasim.vehicle.geometry import Layout

# axis -> the scene field whose rules its values obey (the sweep's units are the scene's: SI)
AXIS_FIELDS = {
    "eccentricity": (VehicleSpec, "eccentricity"), "pull_height": (VehicleSpec, "pull_height"),
    "weight": (VehicleSpec, "weight"), "slope": (TerrainSpec, "slope"), "cell_size": (TerrainSpec, "cell_size"),
    "backend": (RunSpec, "backend"), "samples": (RunSpec, "samples"), "soil_mode": (DriveSpec, "soil_mode"),
    "layout": (DriveSpec, "layout"),
}
# a TOML array of numbers reaches the sweep as floats: 2.0 is the integer 2 here, 2.5 is not
_LENIENT = ConfigDict(allow_inf_nan=False)


def _adapter(model, name: str) -> TypeAdapter:
    field = model.model_fields[name]
    annotation = field.annotation
    if getattr(annotation, "__args__", None) and type(None) in annotation.__args__:  # `float | None`: the float
        annotation = next(a for a in annotation.__args__ if a is not type(None))
    # (the tuple form, not Annotated[a, *m]: that needs Python 3.11)
    return TypeAdapter(Annotated[(annotation, *field.metadata)] if field.metadata else annotation, config=_LENIENT)


def _canonical(axis: str, value, field: str):
    """The spelling the sweep's solvers accept too: a layout and a backend name in any case ("4wd", "NumPy")."""
    if axis == "layout":
        return Layout.parse(value, field).value
    if axis == "backend" and isinstance(value, str):
        return value.lower()
    return value


_ADAPTERS = {axis: _adapter(model, name) for axis, (model, name) in AXIS_FIELDS.items()}


def check_values(spec, scene, scenarios: list[dict]) -> None:
    """Raise ``InputError`` for the first value out of its range, naming ``sweep.axes.AXIS`` (or ``sweep.points``)."""
    from terrasim.kernels.grid_wheel import MAX_CELL_FRACTION

    given = set(spec.axes) | {key for point in spec.points for key in point}
    for axis in sorted(given):
        field = f"sweep.axes.{axis}" if axis in spec.axes else f"sweep.points.{axis}"
        for value in _distinct(scenario[axis] for scenario in scenarios):
            if axis in _ADAPTERS:
                try:
                    _ADAPTERS[axis].validate_python(_canonical(axis, value, field))
                except ValidationError as error:
                    model, name = AXIS_FIELDS[axis]
                    raise InputError(field, value, f"{accepted_text(error.errors()[0])}, as the scene's "
                                     f"{_section(model)}.{name}") from None
            elif axis == "load":
                check_range(field, value, low=0.0, low_open=True)
            elif axis.startswith("soil."):
                _check_soil(field, axis.split(".", 1)[1], value, scene)
    if "grid" in spec.models:  # the grid wheel's own limit, for both axles' wheels
        radius = min(scene.vehicle.front_wheel.radius, scene.vehicle.rear_wheel.radius)
        field = "sweep.axes.cell_size" if "cell_size" in spec.axes else \
            "sweep.points.cell_size" if "cell_size" in given else "terrain.cell_size"
        for value in _distinct(scenario["cell_size"] for scenario in scenarios):
            check_range(field, value, low=0.0, high=MAX_CELL_FRACTION * radius, low_open=True)


def _check_soil(field: str, name: str, value, scene) -> None:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(field, value, "a number (a soil constant, SI)") from None
    for soil in (scene.soils[0], scene.rear_soil):
        try:
            soil.replace(**{name: number})
        except InputError as error:
            raise InputError(field, value, f"{error.accepted} (as the soil's {error.field})") from None


def _distinct(values) -> list:
    seen, out = set(), []
    for value in values:
        key = (type(value).__name__, repr(value))
        if key not in seen:
            seen.add(key)
            out.append(value)
    return out


def _section(model) -> str:
    return {VehicleSpec: "vehicle", TerrainSpec: "terrain", RunSpec: "run", DriveSpec: "drive"}[model]
