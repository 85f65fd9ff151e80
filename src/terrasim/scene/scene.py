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
from terrasim.scene.library import load_vehicle, scenes_folder, soil_file
from terrasim.scene.scene_schema import SceneFile, TerrainSpec
from terrasim.scene.schema import SoilFile
from terrasim.vehicle.geometry import Vehicle


@dataclasses.dataclass
class Scene:
    """A validated scene, resolved to SI objects."""

    spec: SceneFile
    source: str
    data: dict  # the raw (overridden) TOML, for the run's summary and its hash
    vehicle: Vehicle
    soils: list[Soil]  # soil types of the grid; index 0 is the terrain's soil
    rear_soil: Soil
    heights: np.ndarray  # undeformed surface (ny, nx) [m]
    soil_index: np.ndarray  # (ny, nx) into ``soils``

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


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """A copy of ``data`` with each ``KEY=VALUE`` applied (tables created as needed)."""
    data = json.loads(json.dumps(data, default=str))
    for text in overrides or []:
        keys, value = parse_override(text)
        node = data
        for depth, key in enumerate(keys[:-1]):
            node = node.setdefault(key, {})
            if not isinstance(node, dict):
                raise InputError("--set", text, f"a key inside a table ({'.'.join(keys[: depth + 1])} is a value)")
        node[keys[-1]] = value
    return data


def load_scene(path: str | Path, overrides: list[str] | None = None) -> Scene:
    """Read, override, validate and resolve a scene; any problem is an ``InputError`` naming the field."""
    path = resolve_scene_path(path)
    return resolve_scene(apply_overrides(read_toml(path), overrides or []), str(path), path.parent)


def resolve_scene(data: dict, source: str, folder: Path) -> Scene:
    """Validate and resolve scene data (a parsed TOML with its overrides applied); ``folder`` anchors relative
    paths (height maps). A Ray worker rebuilds a scene this way from the data it was sent."""
    path = Path(source)
    spec = validate(SceneFile, data, source=source)
    vehicle = _vehicle(spec)
    front_soil = _soil(spec.terrain.soil, "terrain.soil")
    soils = [front_soil]
    soil_names = {front_soil.name: 0}
    count_x, count_y = _cells(spec.terrain)
    soil_index = np.zeros((count_y, count_x), dtype=np.int32)
    for number, patch in enumerate(spec.terrain.patches):
        soil = _soil(patch.soil, f"terrain.patches[{number}].soil")
        index = soil_names.setdefault(soil.name, len(soils))
        if index == len(soils):
            soils.append(soil)
        soil_index[_patch_mask(spec.terrain, patch, count_x, count_y)] = index
    heights = _heights(spec.terrain, Path(folder), count_x, count_y)
    scene = Scene(spec=spec, source=str(path), data=data, vehicle=vehicle, soils=soils,
                  rear_soil=_soil(spec.drive.rear_soil, "drive.rear_soil"), heights=heights, soil_index=soil_index)
    _check_fits(scene)
    return scene


def _cells(terrain: TerrainSpec) -> tuple[int, int]:
    return int(round(terrain.length / terrain.cell_size)), int(round(terrain.width / terrain.cell_size))


def _soil(value, field: str) -> Soil:
    if isinstance(value, SoilFile):
        return value.to_soil()
    return soil_file(value, field).to_soil()


def _vehicle(spec: SceneFile) -> Vehicle:
    v = spec.vehicle
    vehicle = v.inline.to_vehicle() if v.inline is not None else load_vehicle(v.name, "vehicle.name")
    changes = {name: getattr(v, name) for name in ("eccentricity", "pull_height", "cg_height", "weight", "speed")
               if getattr(v, name) is not None}
    return vehicle.replace(**changes) if changes else vehicle


def _patch_mask(terrain: TerrainSpec, patch, count_x: int, count_y: int) -> np.ndarray:
    x = (np.arange(count_x) + 0.5) * terrain.cell_size
    y = (np.arange(count_y) + 0.5) * terrain.cell_size
    in_x = (x >= patch.x[0]) & (x < patch.x[1])
    in_y = np.ones(count_y, bool) if patch.y is None else (y >= patch.y[0]) & (y < patch.y[1])
    return in_y[:, None] & in_x[None, :]


def _heights(terrain: TerrainSpec, folder: Path, count_x: int, count_y: int) -> np.ndarray:
    x = (np.arange(count_x) + 0.5) * terrain.cell_size
    profile = np.zeros(count_x)
    for feature in terrain.features:
        if feature.kind == "ramp":
            profile += feature.height * np.clip((x - feature.x) / feature.length, 0.0, 1.0)
        else:
            shape = 0.5 * (1.0 + np.cos(np.clip(2.0 * (x - feature.x) / feature.length, -1.0, 1.0) * np.pi))
            profile += (1.0 if feature.kind == "bump" else -1.0) * feature.height * shape
    heights = np.tile(profile, (count_y, 1))
    if terrain.height_map is not None:
        heights = heights + _read_height_map(terrain.height_map, folder, count_x, count_y)
    return heights


def _read_height_map(height_map, folder: Path, count_x: int, count_y: int) -> np.ndarray:
    """A PNG or .npy height map resampled to the grid; a file that does not load is an error naming it."""
    import cv2

    path = (folder / height_map.file) if not Path(height_map.file).is_absolute() else Path(height_map.file)
    if not path.is_file():
        raise InputError("terrain.height_map.file", height_map.file, f"an existing file (looked for {path})")
    if path.suffix.lower() == ".npy":
        try:
            values = np.load(path, allow_pickle=False)
        except (ValueError, OSError) as error:
            raise InputError("terrain.height_map.file", height_map.file, f"a NumPy .npy array ({error})") from None
        if values.ndim != 2 or not np.issubdtype(values.dtype, np.number) or not np.all(np.isfinite(values)):
            raise InputError("terrain.height_map.file", height_map.file, "a 2-D array of finite heights in metres")
        values = values.astype(float) * height_map.scale
    else:
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise InputError("terrain.height_map.file", height_map.file, "a readable image (PNG) or a .npy array")
        if image.ndim == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        full = 65535.0 if image.dtype == np.uint16 else 255.0
        values = image.astype(float) / full * height_map.scale
    return cv2.resize(values, (count_x, count_y), interpolation=cv2.INTER_LINEAR)


def _check_fits(scene: Scene) -> None:
    """The vehicle and its run fit on the terrain (before any work starts)."""
    terrain, run, vehicle = scene.spec.terrain, scene.spec.run, scene.vehicle
    radius = max(vehicle.front_wheel.radius, vehicle.rear_wheel.radius)
    footprint = vehicle.wheelbase + 2.0 * radius
    if footprint > terrain.length:
        raise InputError("terrain.length", terrain.length, f">= the vehicle's length {footprint:g} m (wheelbase + 2 R)")
    if max(vehicle.front_wheel.width, vehicle.rear_wheel.width) > terrain.width:
        raise InputError("terrain.width", terrain.width, f">= the wheel width {vehicle.front_wheel.width:g} m")
    from terrasim.kernels.grid_wheel import check_cell_size

    # R/5 of the smaller wheel: each wheel's grid model checks its own too, later
    check_cell_size("terrain.cell_size", terrain.cell_size, min(vehicle.front_wheel.radius, vehicle.rear_wheel.radius))
    start = default_start(scene)
    end = start + run.distance + vehicle.wheelbase + radius
    if end > terrain.length + 1e-9:
        raise InputError("run.distance", run.distance, f"<= {terrain.length - start - vehicle.wheelbase - radius:g} m "
                         f"(the front wheel must stay on the {terrain.length:g} m terrain)")


def default_start(scene: Scene) -> float:
    """Where the rear axle starts: as given, or one radius plus two cells from the terrain's start."""
    if scene.spec.run.start is not None:
        return scene.spec.run.start
    return scene.vehicle.rear_wheel.radius + 2.0 * scene.spec.terrain.cell_size
