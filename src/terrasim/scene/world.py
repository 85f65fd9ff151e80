"""One world's terrain grids from a scene's terrain spec and a seed: the undeformed surface (features, a height map,
a random rough surface) and the soil map (the terrain's soil, patches, a random soil variation).

``build_world(terrain, seed, folder)`` is a pure function of its arguments (and of the height map file, where the
spec names one): a batch of worlds calls it once a world with the world's seed (``build_worlds`` stacks them);
``Scene`` calls it once, with the scene's ``terrain.seed``. The roughness and the soil variation draw from two independent streams of the seed
(``numpy.random.SeedSequence(seed).spawn(2)``), so changing one leaves the other's field as it was.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from terrasim.analytic.soil import Soil
from terrasim.errors import InputError
from terrasim.scene.height_maps import read_height_map
from terrasim.scene.library import soil_file
from terrasim.scene.roughness import check_roughness, rough_surface
from terrasim.scene.scene_schema import TerrainSpec
from terrasim.scene.schema import SoilFile
from terrasim.scene.soil_fields import check_soil_variation, soil_classes, varied_soils


class World(NamedTuple):
    """One world's grids: ``heights, soil_index, soils = build_world(...)``."""

    heights: np.ndarray  # (ny, nx) undeformed surface [m], in the slope's frame
    soil_index: np.ndarray  # (ny, nx) int32, a row of ``soils``
    soils: list[Soil]  # 0: the terrain's soil as given (the nominal one, where a variation is on)


def cell_counts(terrain: TerrainSpec) -> tuple[int, int]:
    """(nx, ny), the grid's cells along and across the terrain."""
    return round(terrain.length / terrain.cell_size), round(terrain.width / terrain.cell_size)


def check_world(terrain: TerrainSpec) -> None:
    """The random parts' ranges that depend on the grid (a correlation length of 2 cells to the terrain's length)."""
    if terrain.roughness is not None:
        check_roughness(terrain.roughness, cell_size=terrain.cell_size, length=terrain.length)
    if terrain.soil_variation is not None:
        check_soil_variation(terrain.soil_variation, cell_size=terrain.cell_size, length=terrain.length)


def build_world(terrain: TerrainSpec, seed: int | None = None, folder: Path | str = ".") -> World:
    """The grids of one world of ``terrain`` drawn with ``seed`` (None: ``terrain.seed``); ``folder`` anchors a
    relative height map file. Soils: the terrain's, then each patch's (as named once), then, with a soil
    variation, each of those soils' classes in turn (soil s's class c at ``len(nominal) + s * classes + c``)."""
    seed = terrain.seed if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError("seed", seed, "an integer >= 0 (a world's seed)")
    check_world(terrain)
    count_x, count_y = cell_counts(terrain)
    soils, soil_index = _soil_map(terrain, count_x, count_y)
    variation = terrain.soil_variation
    varied = [] if variation is None else [each for soil in soils for each in varied_soils(soil, variation)]
    heights = _surface(terrain, Path(folder), count_x, count_y)
    roughness_stream, soil_stream = np.random.SeedSequence(int(seed)).spawn(2)
    if terrain.roughness is not None:
        heights += rough_surface(terrain.roughness, (count_y, count_x), terrain.cell_size,
                                 np.random.default_rng(roughness_stream))
    if variation is not None:
        classes = soil_classes(variation, (count_y, count_x), terrain.cell_size, np.random.default_rng(soil_stream))
        soil_index = len(soils) + soil_index * variation.classes + classes
    return World(heights, soil_index.astype(np.int32), soils + varied)


def build_worlds(terrain: TerrainSpec, seeds, folder: Path | str = ".") -> World:
    """The worlds of ``seeds`` stacked: heights and soil index (worlds, ny, nx), and the soils they share (a soil
    variation's classes depend on the spec, not the seed), as a batch's ``build_terrain`` takes them."""
    worlds = [build_world(terrain, seed, folder) for seed in seeds]
    if not worlds:
        raise InputError("seeds", list(seeds), "at least one seed")
    return World(np.stack([w.heights for w in worlds]), np.stack([w.soil_index for w in worlds]), worlds[0].soils)


def resolve_soil(value: str | SoilFile, field: str) -> Soil:
    """A soil key's value (a library name, a soil file's path or an inline table) as the physics' ``Soil``."""
    if isinstance(value, SoilFile):
        return value.to_soil()
    return soil_file(value, field).to_soil()


def _soil_map(terrain: TerrainSpec, count_x: int, count_y: int) -> tuple[list[Soil], np.ndarray]:
    """The terrain's soil and its patches': each soil once (by name), and each cell's index into them."""
    soils = [resolve_soil(terrain.soil, "terrain.soil")]
    indices = {soils[0].name: 0}
    soil_index = np.zeros((count_y, count_x), dtype=np.int32)
    for number, patch in enumerate(terrain.patches):
        soil = resolve_soil(patch.soil, f"terrain.patches[{number}].soil")
        index = indices.setdefault(soil.name, len(soils))
        if index == len(soils):
            soils.append(soil)
        soil_index[_patch_mask(terrain, patch, count_x, count_y)] = index
    return soils, soil_index


def _patch_mask(terrain: TerrainSpec, patch, count_x: int, count_y: int) -> np.ndarray:
    x = (np.arange(count_x) + 0.5) * terrain.cell_size
    y = (np.arange(count_y) + 0.5) * terrain.cell_size
    in_x = (x >= patch.x[0]) & (x < patch.x[1])
    in_y = np.ones(count_y, bool) if patch.y is None else (y >= patch.y[0]) & (y < patch.y[1])
    return in_y[:, None] & in_x[None, :]


def _surface(terrain: TerrainSpec, folder: Path, count_x: int, count_y: int) -> np.ndarray:
    """The features' profile along x, the same across, plus the height map."""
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
        heights = heights + read_height_map(terrain.height_map, folder, count_x, count_y)
    return heights
