"""Loading a scene: TOML, dotted overrides (``--set vehicle.eccentricity=-0.1``), validation, and resolution into
the SI objects a run needs (soils, vehicle, height and soil maps). Every check runs here, before any work starts.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np

from terrasim.analytic.soil import Soil
from terrasim.errors import InputError
from terrasim.scene.files import read_toml, tomllib, validate
from terrasim.scene.library import load_vehicle, scenes_folder
from terrasim.scene.roughness import check_roughness_under_wheel
from terrasim.scene.scene_schema import SceneFile
from terrasim.scene.world import World, build_world, check_world, resolve_soil
from terrasim.vehicle.geometry import Vehicle


@dataclasses.dataclass
class Scene:
    """A validated scene, resolved to SI objects."""

    spec: SceneFile
    source: str
    data: dict  # the raw (overridden) TOML, for the run's summary and its hash
    vehicle: Vehicle
    soils: list[Soil]  # soil types of the grid; index 0 is the terrain's soil (as given: see world.World)
    rear_soil: Soil
    heights: np.ndarray  # undeformed surface (ny, nx) [m]
    soil_index: np.ndarray  # (ny, nx) into ``soils``
    folder: Path = Path(".")  # where a relative height map file lies

    def world(self, seed: int | None = None) -> World:
        """This scene's terrain grids drawn with ``seed`` (None: ``terrain.seed``, the ones this scene holds): one
        world of a batch."""
        return build_world(self.spec.terrain, seed, self.folder)

    @property
    def name(self) -> str:
        return self.spec.scene.name

    def digest(self) -> str:
        """SHA-256 of the scene's content (after overrides): the same scene gives the same hash."""
        return hashlib.sha256(json.dumps(self.data, sort_keys=True, default=str).encode()).hexdigest()


def shipped_scenes() -> list[Path]:
    """The scene files that ship with terrasim."""
    return sorted(scenes_folder().glob("*.toml"))


def resolve_scene_path(name: str | Path) -> Path:
    """A path, or the name of a shipped scene (``muro1997-4wd``)."""
    path = Path(name)
    if path.is_file():
        return path
    shipped = scenes_folder() / f"{Path(name).stem}.toml"
    if shipped.is_file():
        return shipped
    names = ", ".join(p.stem for p in shipped_scenes())
    raise InputError("scene", str(name), f"an existing scene file or a shipped scene ({names})")


def parse_override(text: str) -> tuple[list[str], object]:
    """``a.b.c=value`` -> (["a", "b", "c"], value); the value is read as a TOML value, else as a string."""
    key, separator, raw = str(text).partition("=")
    try:  # TOML's own reading of the key: dotted, with quoted parts kept whole (sweep.axes."soil.n")
        tree = tomllib.loads(f"{key.strip()} = 0") if separator and key.strip() else None
    except tomllib.TOMLDecodeError:
        tree = None
    keys = []
    while isinstance(tree, dict) and tree:
        (name, tree), = tree.items()
        keys.append(name)
    if not keys or not all(keys):
        raise InputError("--set", text, "KEY=VALUE with a dotted key, e.g. vehicle.eccentricity=-0.1")
    try:
        value = tomllib.loads(f"value = {raw.strip()}")["value"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return keys, value


def apply_overrides(data: dict, overrides) -> dict:
    """A copy of ``data`` with each ``KEY=VALUE`` applied (tables created as needed): text as ``--set`` takes it, or
    a dict of dotted keys to Python values (NumPy's scalars and arrays taken as numbers and lists)."""
    data = json.loads(json.dumps(data, default=str))
    for text, keys, value in _overrides(overrides):
        node = data
        for depth, key in enumerate(keys[:-1]):
            node = node.setdefault(key, {})
            if not isinstance(node, dict):
                raise InputError("--set", text, f"a key inside a table ({'.'.join(keys[: depth + 1])} is a value)")
        node[keys[-1]] = value
    return data


def _overrides(overrides):
    """(text, keys, value) of each override: ``KEY=VALUE`` text parsed as TOML, or a dict's items as they are."""
    if isinstance(overrides, dict):
        for key, value in overrides.items():
            keys, _ = parse_override(f"{key}=0")
            value = value.tolist() if hasattr(value, "tolist") else value  # NumPy: float(64), arrays -> lists
            yield f"{key}={value!r}", keys, value
        return
    for text in overrides or []:
        yield (text, *parse_override(text))


def load_scene(path: str | Path, overrides: list[str] | dict | None = None) -> Scene:
    """Read, override, validate and resolve a scene; any problem is an ``InputError`` naming the field.
    ``overrides``: ``KEY=VALUE`` texts as ``terrasim run --set`` takes them (``["terrain.slope_deg=5"]``), or a dict
    of dotted keys to values (``{"terrain.slope": np.radians(5)}``)."""
    path = resolve_scene_path(path)
    return resolve_scene(apply_overrides(read_toml(path), overrides or []), str(path), path.parent)


def resolve_scene(data: dict, source: str, folder: Path) -> Scene:
    """Validate and resolve scene data (a parsed TOML with its overrides applied); ``folder`` anchors relative
    paths (height maps). A Ray worker rebuilds a scene this way from the data it was sent."""
    path = Path(source)
    spec = validate(SceneFile, data, source=source)
    vehicle = _vehicle(spec)
    rear_soil = resolve_soil(spec.drive.rear_soil, "drive.rear_soil")
    _check_fits(spec, vehicle)
    world = build_world(spec.terrain, spec.terrain.seed, folder)
    return Scene(spec=spec, source=str(path), data=data, vehicle=vehicle, soils=world.soils, rear_soil=rear_soil,
                 heights=world.heights, soil_index=world.soil_index, folder=Path(folder))


def _vehicle(spec: SceneFile) -> Vehicle:
    v = spec.vehicle
    vehicle = v.inline.to_vehicle() if v.inline is not None else load_vehicle(v.name, "vehicle.name")
    changes = {name: getattr(v, name) for name in ("eccentricity", "pull_height", "cg_height", "weight", "speed")
               if getattr(v, name) is not None}
    return vehicle.replace(**changes) if changes else vehicle


def _check_fits(spec: SceneFile, vehicle: Vehicle) -> None:
    """The vehicle and its run fit on the terrain, and its wheels on the roughness (before any work starts)."""
    terrain, run = spec.terrain, spec.run
    radius = max(vehicle.front_wheel.radius, vehicle.rear_wheel.radius)
    footprint = vehicle.wheelbase + 2.0 * radius
    if footprint > terrain.length:
        raise InputError("terrain.length", terrain.length, f">= the vehicle's length {footprint:g} m (wheelbase + 2 R)")
    if max(vehicle.front_wheel.width, vehicle.rear_wheel.width) > terrain.width:
        raise InputError("terrain.width", terrain.width, f">= the wheel width {vehicle.front_wheel.width:g} m")
    from terrasim.kernels.grid_wheel import check_cell_size

    smaller = min(vehicle.front_wheel.radius, vehicle.rear_wheel.radius)
    # R/5 of the smaller wheel: each wheel's grid model checks its own too, later
    check_cell_size("terrain.cell_size", terrain.cell_size, smaller)
    check_world(terrain)
    if terrain.roughness is not None:
        check_roughness_under_wheel(terrain.roughness, cell_size=terrain.cell_size, length=terrain.length,
                                    radius=smaller)
    start = _start(spec, vehicle)
    end = start + run.distance + vehicle.wheelbase + radius
    if end > terrain.length + 1e-9:
        raise InputError("run.distance", run.distance, f"<= {terrain.length - start - vehicle.wheelbase - radius:g} m "
                         f"(the front wheel must stay on the {terrain.length:g} m terrain)")


def default_start(scene: Scene) -> float:
    """Where the rear axle starts: as given, or one radius plus two cells from the terrain's start."""
    return _start(scene.spec, scene.vehicle)


def _start(spec: SceneFile, vehicle: Vehicle) -> float:
    if spec.run.start is not None:
        return spec.run.start
    return vehicle.rear_wheel.radius + 2.0 * spec.terrain.cell_size
