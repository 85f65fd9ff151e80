"""The soil grid: ``TerrainModel`` (static) and ``TerrainState`` (evolving), each with a leading world dimension.

Frame: x forward along the slope (the direction of travel), y to the left, z normal to the undeformed mean surface
(a slope is a tilted frame, not a tilted grid). Cell (j, i) spans x in [x0 + i dx, x0 + (i+1) dx], likewise in y.

Model arrays have 1 or ``world_count`` worlds (a shared terrain, or one per world for sweeps); state arrays likewise,
so many wheels can read one fresh terrain without copies. Kernels index them ``world % shape[0]``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from terrasim.analytic.soil import Soil
from terrasim.errors import InputError, check_range
from terrasim.kernels import layout as L
from terrasim.kernels.memory import TERRAIN_BYTES_PER_CELL, check_fits, check_fits_device

STATE_FIELDS = ("height", "sinkage_max", "pressure_max", "recovery", "displaced")


@dataclasses.dataclass(frozen=True)
class TerrainModel:
    """What does not change during a run.

    Attributes:
        backend: the kernel backend its arrays live on.
        cell_size: dx = dy [m].
        cell_count_x, cell_count_y: cells along x (travel) and y.
        origin: (x0, y0), position of the corner of cell (0, 0) [m].
        height_initial: undeformed surface height, (1 or worlds, ny, nx) [m].
        soil_index: soil type of each cell, an index into ``soils``, (1 or worlds, ny, nx).
        soil_table: the soils' constants, (1 or worlds, soil count, SOIL_COLUMNS), SI.
        soils: the ``Soil`` of each soil type.
        slope: inclination of the frame's x axis to the horizontal [rad] (for the vehicle; kernels work in the frame).
    """

    backend: object
    cell_size: float
    cell_count_x: int
    cell_count_y: int
    origin: tuple[float, float]
    height_initial: object
    soil_index: object
    soil_table: object
    soils: tuple[Soil, ...]
    slope: float = 0.0

    @property
    def length(self) -> float:
        return self.cell_count_x * self.cell_size

    @property
    def width(self) -> float:
        return self.cell_count_y * self.cell_size

    def cell_centres_x(self) -> np.ndarray:
        return self.origin[0] + (np.arange(self.cell_count_x) + 0.5) * self.cell_size

    def cell_centres_y(self) -> np.ndarray:
        return self.origin[1] + (np.arange(self.cell_count_y) + 0.5) * self.cell_size

    def soil_index_at(self, x: float, y: float) -> int:
        """The soil type under a point (world 0)."""
        i = int(np.clip(np.floor((x - self.origin[0]) / self.cell_size), 0, self.cell_count_x - 1))
        j = int(np.clip(np.floor((y - self.origin[1]) / self.cell_size), 0, self.cell_count_y - 1))
        return int(self.backend.to_numpy(self.soil_index)[0, j, i])


@dataclasses.dataclass
class TerrainState:
    """What the wheels change, per cell; all (1 or worlds, ny, nx).

    Attributes:
        height: present surface height [m] (the rut is height_initial - height).
        sinkage_max: z_max, the deepest the column has been pressed below its reference surface: the compaction
            memory that unloading and reloading follow [m].
        pressure_max: the largest normal pressure the column has carried [Pa].
        recovery: u, the rebound of the surface after the last unloading [m].
        displaced: thickness of soil moved away from the column [m]: slip sinkage, and bulldozing (negative where
            soil was deposited, on a berm). The column's reference surface is height_initial - displaced; its
            compaction memory counts from there.
    """

    height: object
    sinkage_max: object
    pressure_max: object
    recovery: object
    displaced: object

    def arrays(self) -> dict:
        return {name: getattr(self, name) for name in STATE_FIELDS}

    def to_numpy(self, backend) -> dict[str, np.ndarray]:
        return {name: backend.to_numpy(value) for name, value in self.arrays().items()}

    @property
    def worlds(self) -> int:
        return int(self.height.shape[0])


def build_terrain(
    backend,
    *,
    length: float,
    width: float,
    cell_size: float,
    soils: list[Soil] | tuple[Soil, ...],
    soil_index: np.ndarray | None = None,
    height: np.ndarray | None = None,
    origin: tuple[float, float] = (0.0, 0.0),
    slope: float = 0.0,
) -> tuple[TerrainModel, TerrainState]:
    """A terrain of ``length`` x ``width`` metres: flat (or ``height`` (ny, nx) or (worlds, ny, nx)), one soil or a
    soil map (``soil_index`` into ``soils``), and its fresh state (no memory, nothing displaced)."""
    if not soils:
        raise InputError("terrain.soils", soils, "at least one soil")
    worlds = np.shape(height)[0] if height is not None and np.ndim(height) == 3 else 1
    count_x, count_y = check_terrain_fits(backend, length=length, width=width, cell_size=cell_size, worlds=worlds)
    heights = np.zeros((1, count_y, count_x)) if height is None else _as_grid(height, count_y, count_x, "terrain.height")
    if not np.all(np.isfinite(heights)):
        raise InputError("terrain.height", "non-finite values", "finite heights in metres")
    index = np.zeros((1, count_y, count_x), dtype=np.int32) if soil_index is None else \
        _as_grid(soil_index, count_y, count_x, "terrain.soil_map").astype(np.int32)
    if index.min() < 0 or index.max() >= len(soils):
        raise InputError("terrain.soil_map", f"indices {index.min()}..{index.max()}", f"indices 0..{len(soils) - 1}")
    table = np.stack([L.soil_row(soil) for soil in soils])[None, ...]
    model = TerrainModel(
        backend=backend, cell_size=float(cell_size), cell_count_x=count_x, cell_count_y=count_y,
        origin=(float(origin[0]), float(origin[1])), height_initial=backend.from_numpy(heights),
        soil_index=backend.from_numpy(index, integer=True), soil_table=backend.from_numpy(table),
        soils=tuple(soils), slope=float(slope),
    )
    return model, fresh_state(model, heights)


def check_terrain_fits(backend, *, length: float, width: float, cell_size: float, worlds: int = 1) -> tuple[int, int]:
    """The cell counts (x, y) of a ``length`` x ``width`` m terrain of ``cell_size`` cells, checked to fit the host's
    memory and (``worlds`` of it) the GPU's where ``backend`` has one, before anything is allocated: an
    ``InputError`` on ``terrain.cell_size`` otherwise. ``build_terrain`` runs it, and so does a run's preparation."""
    check_range("terrain.cell_size", cell_size, low=0.0, low_open=True)
    check_range("terrain.length", length, low=cell_size)
    check_range("terrain.width", width, low=cell_size)
    count_x, count_y = int(round(length / cell_size)), int(round(width / cell_size))
    check_fits("terrain.cell_size", cell_size, float(count_x) * count_y * TERRAIN_BYTES_PER_CELL,
               f"a {length:g} x {width:g} m terrain ({count_x} x {count_y} cells)")
    check_fits_device(backend, "terrain.cell_size", cell_size, worlds * float(count_x) * count_y,
                      f"a {length:g} x {width:g} m terrain ({count_x} x {count_y} cells, {worlds} "
                      f"world{'s' if worlds != 1 else ''})")
    return count_x, count_y


def fresh_state(model: TerrainModel, heights: np.ndarray | None = None) -> TerrainState:
    """Undisturbed soil: the surface at its initial height, no memory, nothing displaced."""
    backend = model.backend
    heights = backend.to_numpy(model.height_initial) if heights is None else heights
    zeros = np.zeros_like(heights)
    return TerrainState(height=backend.from_numpy(heights), sinkage_max=backend.from_numpy(zeros),
                        pressure_max=backend.from_numpy(zeros), recovery=backend.from_numpy(zeros),
                        displaced=backend.from_numpy(zeros))


def state_for_worlds(backend, state: TerrainState, worlds: int) -> TerrainState:
    """A writable copy of ``state`` with ``worlds`` worlds (a shared state is repeated)."""
    cells = float(np.prod(state.height.shape[1:]))
    check_fits_device(backend, "worlds", worlds, worlds * cells, f"{worlds} worlds of {cells:.0f} cells")
    arrays = {}
    for name, value in state.arrays().items():
        host = backend.to_numpy(value)
        if host.shape[0] == 1 and worlds > 1:
            host = np.repeat(host, worlds, axis=0)
        elif host.shape[0] != worlds:
            raise InputError("worlds", worlds, f"1 or {host.shape[0]} (the state's world count)")
        arrays[name] = backend.from_numpy(host)
    return TerrainState(**arrays)


def _as_grid(values, count_y: int, count_x: int, field: str) -> np.ndarray:
    values = np.asarray(values)
    if values.ndim == 2:
        values = values[None, ...]
    if values.ndim != 3 or values.shape[1:] != (count_y, count_x):
        raise InputError(field, f"shape {np.shape(values)}", f"(ny, nx) = ({count_y}, {count_x}) or (worlds, ny, nx)")
    return values.astype(float)
