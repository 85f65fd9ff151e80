"""Scene files and the shipped libraries of soils and vehicles: strict schemas, read once, converted to SI."""

from terrasim.scene.files import read_toml, validate
from terrasim.scene.library import load_soil, load_vehicle, soil_names, vehicle_names

__all__ = ["read_toml", "validate", "load_soil", "load_vehicle", "soil_names", "vehicle_names"]
