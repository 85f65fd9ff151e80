"""The shipped libraries of named soils and vehicles (``scenes/soils``, ``scenes/vehicles``), read as package data."""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path

from terrasim.analytic.soil import Soil
from terrasim.errors import InputError
from terrasim.scene.files import read_toml, validate
from terrasim.scene.schema import SoilFile, VehicleFile
from terrasim.vehicle.geometry import Vehicle


def scenes_folder() -> Path:
    """The folder of shipped scenes (installed as package data of ``terrasim.scenes``)."""
    return Path(str(resources.files("terrasim.scenes")))


@functools.cache
def _soil_files() -> dict[str, SoilFile]:
    library = {}
    for path in sorted((scenes_folder() / "soils").glob("*.toml")):
        spec = validate(SoilFile, read_toml(path), source=str(path))
        for name in (spec.name, *spec.aliases):
            library[name] = spec
    return library


@functools.cache
def _vehicle_files() -> dict[str, VehicleFile]:
    library = {}
    for path in sorted((scenes_folder() / "vehicles").glob("*.toml")):
        spec = validate(VehicleFile, read_toml(path), source=str(path))
        library[spec.name] = spec
    return library


def soil_names() -> list[str]:
    """Names (and aliases) of the shipped soils."""
    return sorted(_soil_files())


def vehicle_names() -> list[str]:
    return sorted(_vehicle_files())


def soil_file(name: str, field: str = "soil") -> SoilFile:
    """The validated file of a named soil, or a path to a soil TOML file."""
    if name in _soil_files():
        return _soil_files()[name]
    if str(name).endswith(".toml"):
        return validate(SoilFile, read_toml(name, field), source=str(name))
    raise InputError(field, name, "a shipped soil (" + ", ".join(soil_names()) + ") or a path to a soil .toml file")


def load_soil(name: str, field: str = "soil") -> Soil:
    """A named soil of the library (or a soil file), in SI."""
    return soil_file(name, field).to_soil()


def load_vehicle(name: str = "muro1997", field: str = "vehicle") -> Vehicle:
    """A named vehicle of the library (or a vehicle file), in SI."""
    if name in _vehicle_files():
        return _vehicle_files()[name].to_vehicle()
    if str(name).endswith(".toml"):
        return validate(VehicleFile, read_toml(name, field), source=str(name)).to_vehicle()
    raise InputError(field, name, "a shipped vehicle (" + ", ".join(vehicle_names()) + ") or a path to a .toml file")
