"""What every kernel backend provides: the ``ops`` math namespace the physics is compiled with, allocation, and the
launch shells. Backends are thin: they index, launch and reduce; the physics lives in ``terrasim.kernels.physics``.

The ``ops`` contract (each backend binds these names):

- ``func``: decorator that compiles a physics function (identity for NumPy, ``wp.func``, ``ti.func``);
- grids: ``load(array, row, j, i, plane)``, ``load_index`` (of an int32 grid) and ``store(array, row, j, i, plane,
  value)``: cell (j, i) of a row of a (rows, cells in y, cells in x) grid, ``plane`` = j (cells in x) + i its offset
  in the row; a shell addresses it as it likes (NumPy and Taichi by index, Warp at the flat offset);
  ``table(array, row, item, column)``: an entry of the soil table (rows, soils, SOIL_COLUMNS), addressed the same
  way; the other small tables (wheel, window) are indexed directly;
- math: ``where(cond, a, b)``, ``min``, ``max``, ``abs``, ``sqrt``, ``sin``, ``cos``, ``asin``, ``acos``, ``atan2``,
  ``exp``, ``pow``, ``real(i)`` (an integer index as a float) and ``floor_index(x)`` (the integer below a float);
- types: ``vector_type(n)`` (a fixed-size float vector: its constructor builds the value), ``index_vector_type(n)``
  (the same of int32), and the array annotations
  ``array1d_f``, ``array2d_f``, ``array3d_f``, ``array2d_i``, ``array3d_i``.

- ``branches``: True where a physics function is compiled per thread (Warp, Taichi), so an ``if`` on a value skips
  the work of the side not taken; False for NumPy, which evaluates every cell at once.

Physics written against it must be branch-free (``ops.where``), have one ``return`` at the end (a Taichi rule), loop
only over small constant ranges, and use ``+=`` on locals only. The one exception: work that most cells do not need
may sit in ``if BRANCHES: if cond: ... else: <the same through ops.where>``, ``BRANCHES = ops.branches`` bound at
make time; both paths give the same bits, and the parity tests check the device shells against NumPy's.
"""

from __future__ import annotations

import abc
import dataclasses
import functools

import numpy as np

from terrasim.kernels import layout as L
from terrasim.kernels.physics.laws import make_laws
from terrasim.kernels.physics.resultants import make_resultants
from terrasim.kernels.physics.wheel_contact import make_wheel_contact

# The ops contract's math functions that Warp and Taichi name alike (``math_ops``; NumPy spells several otherwise).
MATH_NAMES = ("min", "max", "abs", "sqrt", "sin", "cos", "asin", "acos", "exp", "pow")


def math_ops(library) -> dict:
    """The ops contract's math functions of a library that names them ``MATH_NAMES`` (``wp``, ``ti``)."""
    return {name: getattr(library, name) for name in MATH_NAMES}


@dataclasses.dataclass(frozen=True)
class WheelBatch:
    """The control of a launch: what each world's wheel does and which window of the terrain it covers. The other two
    arguments of every launch are the terrain's ``TerrainModel`` (its fixed data) and a ``TerrainState`` (what the
    soil remembers)."""

    table: object  # (worlds, WHEEL_COLUMNS) backend float array, one row a world (``layout.WHEEL_FIELDS``)
    window: object  # (worlds, 2) backend int32 array: the grid cell (i, j) at each window's corner
    shape: tuple  # (worlds, cells in y, cells in x) of the windows
    samples: int  # sub-cells a cell samples the rim at along x

    @property
    def worlds(self) -> int:
        return int(self.shape[0])


class Backend(abc.ABC):
    """A kernel backend on one device."""

    name: str
    device: str
    dtype: np.dtype  # floating type of every float array
    ops: object
    schedule: object  # how its kernels are laid out on the device (``terrasim.kernels.schedule``)

    @functools.cached_property
    def laws(self):
        return make_laws(self.ops)

    @functools.cached_property
    def resultants(self):
        return make_resultants(self.ops)

    # An on-device wheel solve: None where the backend has none (NumPy: the host root finder is the reference).
    device_solver = None

    def bodies(self, samples: int):
        """The per-cell bodies (``world``, ``wheel``, ``column``, ``contact``, ``contact_at``, ``contribution``,
        ``leave_rut``, ``may_touch``, ``no_contact``; see ``wheel_contact``) compiled for this backend with
        ``samples`` sub-cells, built once each."""
        cache = self.__dict__.setdefault("_bodies", {})
        if samples not in cache:
            cache[samples] = make_wheel_contact(self.ops, self.laws, samples)
        return cache[samples]

    # --- allocation ---------------------------------------------------------------------------------------------
    @abc.abstractmethod
    def from_numpy(self, array: np.ndarray, integer: bool = False):
        """A backend array holding a copy of ``array`` (as float ``dtype``, or int32)."""

    @abc.abstractmethod
    def to_numpy(self, array) -> np.ndarray:
        """A host copy."""

    def zeros(self, shape, integer: bool = False):
        return self.from_numpy(np.zeros(shape, dtype=np.int32 if integer else self.dtype), integer)

    def assign(self, array, values: np.ndarray) -> None:
        """Overwrite a backend array in place with host ``values`` of the same shape."""
        raise NotImplementedError

    def copy(self, array, integer: bool = False):
        return self.from_numpy(self.to_numpy(array), integer)

    def world_copy(self, array, w: int, integer: bool = False):
        """World w's slice of a batch's (worlds, ...) array, as a one-world (1, ...) array of its own."""
        return self.from_numpy(self.to_numpy(array)[w][None], integer)

    def synchronize(self) -> None:
        """Wait for queued work (a no-op on CPU backends)."""

    def capture(self, launches):
        """``launches()`` (a callable that only queues kernels, on arrays it keeps) recorded as a graph for
        ``replay``, where the backend can (Warp on a GPU); None where it cannot. Capturing runs nothing: the caller
        runs ``launches()`` once before (the kernels' compile, the allocations a capture cannot make)."""
        return None

    def replay(self, graph) -> None:
        """Queue a graph that ``capture`` recorded."""
        raise NotImplementedError(f"{type(self).__name__} captures no graphs")

    # --- launches: (model, state, wheels), the soil update's state out beside its state in -----------------------
    @abc.abstractmethod
    def contact(self, model, state, wheels: WheelBatch) -> np.ndarray:
        """Per-world resultants (worlds, CONTRIBUTION_COUNT), host float64: the sums then the maxima of each window
        cell's ``cell_contact`` with the wheel of ``wheels`` over ``model`` in ``state``."""

    @abc.abstractmethod
    def leave_rut(self, model, state_in, state_out, wheels: WheelBatch) -> None:
        """Write into ``state_out`` the state each window's wheel leaves in ``state_in`` (``cell_leave_rut``)."""

    def contact_and_leave_rut(self, model, state_in, state_out, wheels: WheelBatch) -> np.ndarray:
        """Both in one pass where the backend fuses them (Warp, Taichi); here, one after the other."""
        sums = self.contact(model, state_in, wheels)
        self.leave_rut(model, state_in, state_out, wheels)
        return sums

    def device_memory(self) -> float | None:
        """The memory of the GPU the arrays live on [bytes]; None where they live in the host's (checked against
        its physical memory)."""
        return None

    def describe(self) -> str:
        return f"{self.name} on {self.device} ({np.dtype(self.dtype).name})"


class Graphs:
    """Fixed launch sequences by key, on arrays their caller keeps: each runs plainly its first time (the kernels'
    compile, the allocations a capture cannot make), is then captured on ``backend`` (``Backend.capture``, which
    runs nothing) and replayed every later time; plainly each time where the backend captures none or the caller
    says not to (``capture=False``)."""

    def __init__(self, backend):
        self.backend, self.graphs = backend, {}  # key -> its graph (None: the backend captured none)

    def launch(self, key, launches, capture: bool = True) -> None:
        if key in self.graphs:
            graph = self.graphs[key]
            self.backend.replay(graph) if graph is not None else launches()
            return
        launches()
        if capture:
            self.graphs[key] = self.backend.capture(launches)

    def clear(self) -> None:
        """Forget every graph (they hold the arrays they were captured on)."""
        self.graphs.clear()


def reduction_start(worlds: int) -> np.ndarray:
    """Initial values of a contact reduction: zero for the sums, ``NO_SURFACE`` for the maxima (a maximum can be
    negative: the entry surface of a wheel in a rut)."""
    start = np.zeros((worlds, L.CONTRIBUTION_COUNT))
    start[:, L.SUM_COUNT:] = L.NO_SURFACE
    return start
