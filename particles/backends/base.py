"""What a particle backend provides: the ``ops`` namespace the physics (``terrasim.particles.physics``) is compiled
with, allocation, and the launch shells of one step. The physics lives in ``physics/``; a backend only allocates,
launches and copies.

The ``ops`` contract (each backend binds these names):

- ``func``: decorator compiling a physics function (``wp.func``, ``ti.func``); ``namespace``: builds the namespaces
  the ``make_*`` functions return (``types.SimpleNamespace``);
- types: ``vec3_type`` and ``mat3_type`` (float32; ``Mat3`` built from its nine entries, row by row),
  ``vector_type(n)`` (a float32 vector of n: the step's and the sand's constants), ``float64`` (a scalar type);
- scalar math: ``where(cond, a, b)`` (also of vectors), ``min``, ``max``, ``abs``, ``sqrt``, ``exp``, ``log``,
  ``atan2(y, x)``, ``floor_int(x)`` (an int), ``real(i)`` (an int as float32), ``wide(x)`` / ``narrow(x)``
  (float32 <-> float64);
- vector and matrix math: ``dot``, ``length``, ``cross``, ``outer(a, b)`` (a b^T), ``transpose``; ``@`` multiplies
  matrices and vectors and ``+``, ``-``, ``*`` by a scalar work on both, natively. (No SVD: the libraries' differ in
  accuracy by 10x and more; ``physics/decomposition.py`` is the one both run.);
- atomics: ``atomic_add_vec3(grid, i, j, k, value)``, ``atomic_add_scalar(grid, i, j, k, value)`` (node (i, j, k) of
  a lattice array), ``atomic_add_table(table, row, column, value)`` and ``atomic_max_table`` (a float32 table);
- array annotations: ``particles_vec3``, ``particles_mat3``, ``particles_f`` (one entry a particle), ``grid_vec3``,
  ``grid_f`` (a lattice: nodes along x, y, z), ``table_f`` (float32, 2-D), ``table_d`` (float64, 2-D), ``records_d``
  (float64, 3-D).

Physics written against it keeps Taichi's rules: one ``return``, at the end; a variable assigned in a branch or a
loop is declared before it, with its type; ``+=`` on locals only; loops over ``range(...)`` (Taichi runs them as
loops, Warp unrolls the constant ones). Array entries are read and written by index ``a[i]``, ``a[i, j, k]``.
"""

from __future__ import annotations

import abc

import numpy as np

from terrasim.particles import layout as L


class ParticleBackend(abc.ABC):
    """A particle backend on one device: arrays and the launches of one MLS-MPM step."""

    name: str
    device: str
    physics: object  # make_physics(ops)

    # --- allocation -------------------------------------------------------------------------------------------
    @abc.abstractmethod
    def array(self, values: np.ndarray, kind: str):
        """A device array holding ``values``; ``kind`` is one of "vec3" (n, 3), "mat3" (n, 3, 3), "f" (any shape,
        float32), "d" (any shape, float64), "grid_vec3" (nx, ny, nz, 3)."""

    @abc.abstractmethod
    def to_numpy(self, array) -> np.ndarray:
        """A host copy (vec3 and mat3 arrays with their trailing 3 or 3 x 3)."""

    @abc.abstractmethod
    def assign(self, array, values: np.ndarray) -> None:
        """Overwrite a device array in place with host values of its shape."""

    @abc.abstractmethod
    def zero(self, array) -> None:
        """Set every entry to 0."""

    def synchronize(self) -> None:
        """Wait for queued work (a no-op on the CPU)."""

    def runtime(self) -> object:
        """What the arrays made now live in; arrays made under another runtime are gone (only Taichi's changes:
        a second ``ti.init`` frees every array of the first)."""
        return None

    # --- the launches of one step (physics/transfer.py's steps 1-4) ----------------------------------------------
    def clear_grid(self, grid) -> None:
        """Zero the nodes' momentum and mass before a scatter."""
        self.zero(grid.momentum)
        self.zero(grid.mass)

    @abc.abstractmethod
    def scatter(self, particles, step: np.ndarray, grid) -> None:
        """Step 1 for every particle (``particles``: a ``ParticleArrays``; ``grid``: a ``GridArrays``)."""

    @abc.abstractmethod
    def node(self, grid, step: np.ndarray, bodies) -> None:
        """Step 2 for every node: ``grid.momentum`` becomes the nodes' velocity."""

    @abc.abstractmethod
    def advance_bodies(self, record: int, time: float, step: np.ndarray, bodies) -> None:
        """Step 4 (one thread); ``record`` < 0 writes no record."""

    @abc.abstractmethod
    def gather(self, particles, step: np.ndarray, material: np.ndarray, grid, bodies) -> None:
        """Step 3 for every particle (the bodies' clearances guard their new positions)."""

    @abc.abstractmethod
    def inspect(self, particles, bodies) -> None:
        """The guards' reductions (``transfer.inspect``) for every particle into ``bodies.checks``, which the caller
        has filled with -inf."""

    @abc.abstractmethod
    def update_points(self, deformation, loose, dilation, material: np.ndarray, stress) -> None:
        """The constitutive update alone on arrays of trial F (in place: F, loose, dilation; stress written): the
        material-point tests of the return mapping."""

    def _constants(self, kind: str, values: np.ndarray):
        """The step's or the sand's constants (``kind`` "Step" or "Material") as the backend's kernel vector
        (``self._k.Step``), made again only when they change (a launch's arguments are built in Python each step)."""
        made_all = self.__dict__.setdefault("_made", {})
        key = values.tobytes()
        made = made_all.get(kind)
        if made is None or made[0] != key:
            made = made_all[kind] = (key, getattr(self._k, kind)(*values))
        return made[1]

    def describe(self) -> str:
        return f"{self.name} on {self.device} (float32)"


def check_layout_sizes(step: np.ndarray, material: np.ndarray) -> None:
    """The host vectors a launch passes have the layouts' lengths (a programming error otherwise)."""
    assert step.shape == (L.STEP_COUNT,) and material.shape == (L.MATERIAL_COUNT,)
