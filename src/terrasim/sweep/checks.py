"""Every value a sweep's axes and points give, checked before the first scenario is solved, by the rules of the
scene field it stands for: a sweep refuses what ``terrasim run`` would refuse, naming the axis, the value and the
accepted range (a bad value found while the chunks run would only be a row of errors, after the work)."""

from __future__ import annotations

from terrasim.errors import InputError, check_range
from terrasim.scene.files import check_field
from terrasim.scene.scene_schema import DriveSpec, RunSpec, TerrainSpec, VehicleSpec
from terrasim.vehicle.geometry import Layout

# axis -> the scene field whose rules its values obey: its table, model and name (the sweep's units are the scene's: SI)
AXIS_FIELDS = {
    "eccentricity": ("vehicle", VehicleSpec, "eccentricity"), "pull_height": ("vehicle", VehicleSpec, "pull_height"),
    "weight": ("vehicle", VehicleSpec, "weight"), "slope": ("terrain", TerrainSpec, "slope"),
    "cell_size": ("terrain", TerrainSpec, "cell_size"), "backend": ("run", RunSpec, "backend"),
    "samples": ("run", RunSpec, "samples"), "soil_mode": ("drive", DriveSpec, "soil_mode"),
    "layout": ("drive", DriveSpec, "layout"),
}


def _canonical(axis: str, value, field: str):
    """The spelling the sweep's solvers accept too: a layout and a backend name in any case ("4wd", "NumPy")."""
    if axis == "layout":
        return Layout.parse(value, field).value
    if axis == "backend" and isinstance(value, str):
        return value.lower()
    return value


def check_values(spec, scene, scenarios: list[dict]) -> None:
    """Raise ``InputError`` for the first value out of its range, naming ``sweep.axes.AXIS`` (or ``sweep.points``)."""
    from terrasim.kernels.grid_wheel import check_cell_size

    given = set(spec.axes) | {key for point in spec.points for key in point}
    for axis in sorted(given):
        field = f"sweep.axes.{axis}" if axis in spec.axes else f"sweep.points.{axis}"
        for value in _distinct(scenario[axis] for scenario in scenarios):
            if axis in AXIS_FIELDS:
                table, model, name = AXIS_FIELDS[axis]
                try:
                    check_field(field, _canonical(axis, value, field), model, name, f"the scene's {table}.{name}")
                except InputError as error:  # named with the value as given, before its canonical spelling
                    raise InputError(field, value, error.accepted) from None
            elif axis == "load":
                check_range(field, value, low=0.0, low_open=True)
            elif axis.startswith("soil."):
                _check_soil(field, axis.split(".", 1)[1], value, scene)
    if "grid" in spec.models:  # the grid wheel's own limit, for both axles' wheels
        radius = min(scene.vehicle.front_wheel.radius, scene.vehicle.rear_wheel.radius)
        field = "sweep.axes.cell_size" if "cell_size" in spec.axes else \
            "sweep.points.cell_size" if "cell_size" in given else "terrain.cell_size"
        for value in _distinct(scenario["cell_size"] for scenario in scenarios):
            check_cell_size(field, value, radius)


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
