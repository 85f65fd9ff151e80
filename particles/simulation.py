"""``ParticleRun``: a model, a backend and a state, stepped in chunks; the bodies' records and the particles read back
between chunks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from terrasim.errors import BackendUnavailableError, TerrasimError
from terrasim.particles import layout as L
from terrasim.particles.physics.transfer import BLOWN_UP
from terrasim.particles.state import new_state

PARTICLE_ARRAYS = ("position", "velocity", "affine", "deformation", "stress", "loose", "dilation")
# what ``ParticleRun.snapshot`` holds: the particle arrays, the bodies' table and rims' sums, the step, counters
SNAPSHOT = tuple(f"particles.{name}" for name in PARTICLE_ARRAYS) + ("bodies.table", "bodies.rim_sum", "step", "steps",
                                                                    "rim_steps", "fastest")


@dataclasses.dataclass(frozen=True)
class Inspection:
    """The guards a run checks between chunks: the particles' largest speed [m/s] and, per body, how deep the
    deepest particle centre lies inside it [m] (a cylinder's: among the centres within its width, negative where
    none is inside: the nearest one's distance outside; -inf for a box)."""

    fastest: float
    deepest: np.ndarray


class ParticleRun:
    """Steps a ``ParticleModel``'s particles on ``backend``, from ``position`` (n, 3), at rest unless ``velocity``."""

    def __init__(self, backend, model, position: np.ndarray, velocity: np.ndarray | None = None):
        self.backend, self.model = backend, model
        self._runtime = backend.runtime()
        self.state = new_state(backend, model, position, velocity)
        self._step = model.step_vector()
        self._material = np.asarray(model.material.constants(), dtype=np.float64)
        self._capacity = 1
        self.fastest = 0.0  # the largest particle speed seen at a chunk's end [m/s]
        self.rim_steps = 0  # recorded steps in the rims' sums since ``reset_rims``

    @property
    def time(self) -> float:
        return self.state.steps * self.model.dt

    def run(self, steps: int, record: bool = True) -> np.ndarray:
        """Take ``steps`` steps; the bodies' records of each (steps, bodies, ``layout.RECORD_FIELDS``), host
        float64 (empty where ``record`` is False)."""
        backend, state, dt = self.backend, self.state, self.model.dt
        if backend.runtime() is not self._runtime:  # say so, not Taichi's "argument not found"
            raise BackendUnavailableError(f"{backend.name}'s runtime was restarted after this run's arrays were made "
                                          "(the grid kernels' Taichi backend calls ti.init when it starts): start it "
                                          "before the particles, or run them on warp")
        if record and steps > self._capacity:
            self._capacity = steps
            table_rows = self.model.body_table().shape[0]
            state.bodies.records = backend.array(np.zeros((steps, table_rows, L.RECORD_COUNT)), "d")
        for n in range(steps):
            backend.clear_grid(state.grid)
            backend.scatter(state.particles, self._step, state.grid)
            backend.node(state.grid, self._step, state.bodies)
            backend.advance_bodies(n if record else -1, (state.steps + 1) * dt, self._step, state.bodies)
            backend.gather(state.particles, self._step, self._material, state.grid, state.bodies)
            state.steps += 1
        self.rim_steps += steps if record else 0
        if not record:
            return np.zeros((0, self.model.body_table().shape[0], L.RECORD_COUNT))
        return self.backend.to_numpy(state.bodies.records)[:steps].copy()

    def rim_forces(self) -> np.ndarray:
        """Each body's rim forces by angle, summed over the recorded steps since ``reset_rims`` and divided by
        their count: (bodies, ``layout.RIM_BINS``, 2: normal, shear) [N], the mean force on each bin's arc."""
        sums = self.backend.to_numpy(self.state.bodies.rim_sum).reshape(-1, L.RIM_BINS, 2)
        return sums / max(self.rim_steps, 1)

    def reset_rims(self) -> None:
        """Start the rims' sums again (a window's start)."""
        self.backend.zero(self.state.bodies.rim_sum)
        self.rim_steps = 0

    def particles(self) -> dict:
        """Host copies of the particle arrays (position, velocity, affine, deformation, stress, loose, dilation)."""
        p = self.state.particles
        return {name: self.backend.to_numpy(getattr(p, name)) for name in PARTICLE_ARRAYS}

    def snapshot(self) -> dict:
        """Host copies of what the run goes on from (``SNAPSHOT``: the particle arrays, the bodies' table, the rims'
        sums, the step's vector) and its counters: ``restore`` takes it back. The lattice's arrays, the exchange, the
        records and the guards' reductions are each step's or chunk's scratch."""
        state = self.state
        saved = {f"particles.{name}": value for name, value in self.particles().items()}
        saved.update({"bodies.table": self.bodies(), "bodies.rim_sum": self.backend.to_numpy(state.bodies.rim_sum),
                      "step": self._step.copy(), "steps": np.int64(state.steps), "rim_steps": np.int64(self.rim_steps),
                      "fastest": np.float64(self.fastest)})
        return saved

    def restore(self, saved: dict) -> None:
        """The run as ``snapshot`` saved it (of this model and particle count)."""
        state = self.state
        for name in PARTICLE_ARRAYS:
            self.backend.assign(getattr(state.particles, name), saved[f"particles.{name}"])
        self.backend.assign(state.bodies.table, saved["bodies.table"])
        self.backend.assign(state.bodies.rim_sum, saved["bodies.rim_sum"])
        self._step = np.array(saved["step"], dtype=self._step.dtype)
        state.steps, self.rim_steps = int(saved["steps"]), int(saved["rim_steps"])
        self.fastest = float(saved["fastest"])

    def positions(self) -> np.ndarray:
        """A host copy of the particles' positions (n, 3) [m]: the one array the checks between chunks read."""
        return self.backend.to_numpy(self.state.particles.position)

    def grid_mass(self) -> np.ndarray:
        """The nodes' mass of the last step's scatter (nx, ny, nz) [kg]."""
        return self.backend.to_numpy(self.state.grid.mass)

    def bodies(self) -> np.ndarray:
        """The bodies' table now (bodies, ``layout.BODY_FIELDS``), float64."""
        return self.backend.to_numpy(self.state.bodies.table)

    def set_body(self, index: int, **fields) -> None:
        """Change fields of body ``index`` (``layout.BODY_FIELDS`` names: ``load_z=-1470.0``, ``velocity_x=0.1``)."""
        table = self.bodies()
        for name, value in fields.items():
            table[index, L.BODY_FIELDS.index(name)] = value
        self.backend.assign(self.state.bodies.table, table)

    def set_damping(self, rate: float) -> None:
        """The grid's velocity damping rate from the next step on [1/s] (0: none)."""
        self._step[L.STEP_DAMPING] = float(rate)

    def inspect(self) -> Inspection:
        """The guards now, reduced on the device (``transfer.inspect``): a few numbers come back, not the particles."""
        checks = self.state.bodies.checks
        self.backend.assign(checks, np.full((1 + self.model.body_table().shape[0], 1), -np.inf))
        self.backend.inspect(self.state.particles, self.state.bodies)
        values = self.backend.to_numpy(checks)[:, 0].astype(np.float64)
        return Inspection(float(np.sqrt(max(values[0], 0.0))), values[1:])

    def check_speeds(self, inspection: Inspection | None = None) -> float:
        """The particles' largest speed now (``inspection``'s where given); a ``TerrasimError`` where it is above
        the model's ``speed_bound`` (the CFL limit it chose the step with no longer holds)."""
        speed = (inspection or self.inspect()).fastest
        if speed >= math.sqrt(0.5 * BLOWN_UP):  # (the flag is float32's 1e30, which rounds either way)
            raise TerrasimError(f"a particle's velocity became NaN or infinite by t = {self.time:.4g} s (the run blew "
                                "up: a time step above its limit, or a force the sand cannot take)")
        self.fastest = max(self.fastest, speed)
        if self.model.speed_bound > 0.0 and speed > self.model.speed_bound:
            raise TerrasimError(f"a particle moved at {speed:.3g} m/s, above the {self.model.speed_bound:.3g} m/s "
                                "the time step's CFL limit assumed (raise speed_bound)")
        return speed
