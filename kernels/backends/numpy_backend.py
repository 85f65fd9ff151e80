"""The NumPy backend: the reference. The physics runs elementwise over whole index arrays, in float64."""

from __future__ import annotations

import types

import numpy as np

from terrasim.kernels import layout as L
from terrasim.kernels.backends.base import Backend, WheelBatch
from terrasim.kernels.schedule import NumpySchedule


def _vector_type(count: int):
    return lambda *components: components


def _grid_load(array, row, j, i, plane):
    return array[row, j, i]


def _grid_store(array, row, j, i, plane, value):
    array[row, j, i] = value


def _table_entry(table, row, item, column):
    return table[row, item, column]


OPS = types.SimpleNamespace(
    func=lambda function: function, where=np.where, real=lambda index: np.asarray(index, dtype=float),
    floor_index=lambda x: np.floor(x).astype(np.int64),
    branches=False,  # elementwise over whole arrays: the physics takes its ``ops.where`` paths
    load=_grid_load, load_index=_grid_load, store=_grid_store, table=_table_entry, world_row=lambda w, count: w % count,
    min=np.minimum, max=np.maximum, abs=np.abs, sqrt=np.sqrt, sin=np.sin, cos=np.cos, asin=np.arcsin, acos=np.arccos,
    atan2=np.arctan2, exp=np.exp, pow=np.power,
    vector_type=_vector_type, index_vector_type=_vector_type,
    array1d_f=object, array2d_f=object, array3d_f=object, array2d_i=object, array3d_i=object,
)


class NumpyBackend(Backend):
    name = "numpy"

    def __init__(self, device: str = "cpu", schedule: NumpySchedule | None = None):
        self.device = device
        self.schedule = NumpySchedule() if schedule is None else schedule
        self.dtype = np.float64
        self.ops = OPS

    def from_numpy(self, array, integer=False):
        return np.array(array, dtype=np.int32 if integer else self.dtype)

    def to_numpy(self, array):
        return np.array(array)

    def assign(self, array, values):
        array[...] = values

    def _indices(self, window_shape):
        return np.meshgrid(*(np.arange(n) for n in window_shape), indexing="ij")

    def contact(self, model, state, wheels: WheelBatch) -> np.ndarray:
        contact_at = self.bodies(wheels.samples).contact_at
        w, jj, ii = self._indices(wheels.shape)
        with np.errstate(invalid="ignore", divide="ignore"):
            parts = contact_at(w, jj, ii, model.cell_size, model.height_initial, model.soil_index, model.soil_table,
                               state.height, state.sinkage_max, state.displaced, wheels.table, wheels.window)
        parts = [np.broadcast_to(part, w.shape) for part in parts]
        sums = [part.sum(axis=(1, 2)) for part in parts[: L.SUM_COUNT]]
        maxima = [part.max(axis=(1, 2)) for part in parts[L.SUM_COUNT:]]
        return np.stack(sums + maxima, axis=-1).astype(float)

    def leave_rut(self, model, state_in, state_out, wheels: WheelBatch) -> None:
        bodies = self.bodies(wheels.samples)
        w, jj, ii = self._indices(wheels.shape)
        with np.errstate(invalid="ignore", divide="ignore"):
            world = bodies.world(w, model.height_initial, model.soil_index, model.soil_table, state_in.height,
                                 state_out.height, wheels.window)
            tyre = bodies.wheel(w, wheels.table)
            column = bodies.column(world, tyre, jj, ii, model.cell_size, model.height_initial, model.soil_index,
                                   model.soil_table, state_in.height, state_in.sinkage_max, state_in.displaced)
            bodies.leave_rut(column, world, tyre, jj, ii, model.cell_size, model.height_initial,
                             state_in.pressure_max, state_in.recovery, state_out.height, state_out.sinkage_max,
                             state_out.pressure_max, state_out.recovery, state_out.displaced)
