"""What changes over a particle run, as a backend's arrays: the particles, the lattice's scratch arrays and the rigid
bodies' table (``ParticleState``), and the run that steps them (``ParticleRun``)."""

from __future__ import annotations

import dataclasses

import numpy as np

from terrasim.particles import layout as L


@dataclasses.dataclass
class ParticleArrays:
    """Per particle: position, velocity, affine velocity C, elastic F, Kirchhoff stress, the volume gained out of
    contact (``loose``) and the plastic log-volume of dilatancy."""

    count: int
    position: object
    velocity: object
    affine: object
    deformation: object
    stress: object
    loose: object
    dilation: object


@dataclasses.dataclass
class GridArrays:
    """Per node: momentum (then velocity, after the grid update) and mass."""

    shape: tuple
    momentum: object
    mass: object


@dataclasses.dataclass
class BodyArrays:
    """The bodies' table (float64, ``layout.BODY_FIELDS``), the force and moment each got this step, the records
    of a chunk of steps (steps, bodies, ``layout.RECORD_FIELDS``), the guards' reductions (1 + bodies, 1:
    the largest speed squared, then each body's deepest particle centre inside it), and a cylinder's rim forces by
    angle (bodies, 2 ``layout.RIM_BINS``: this step's, float32, and their sum over the recorded steps, float64)."""

    table: object
    exchange: object
    records: object
    checks: object
    rim: object
    rim_sum: object


@dataclasses.dataclass
class ParticleState:
    particles: ParticleArrays
    grid: GridArrays
    bodies: BodyArrays
    steps: int = 0  # steps taken


def new_state(backend, model, position: np.ndarray, velocity: np.ndarray | None = None,
              records: int = 1) -> ParticleState:
    """A state of particles at ``position`` (n, 3), at rest unless ``velocity`` is given, stress-free (F = I)."""
    count = position.shape[0]
    zeros3 = np.zeros((count, 3), dtype=np.float32)
    identity = np.broadcast_to(np.eye(3, dtype=np.float32), (count, 3, 3))
    particles = ParticleArrays(
        count, backend.array(position, "vec3"), backend.array(zeros3 if velocity is None else velocity, "vec3"),
        backend.array(np.zeros((count, 3, 3)), "mat3"), backend.array(identity, "mat3"),
        backend.array(np.zeros((count, 3, 3)), "mat3"), backend.array(np.zeros(count), "f"),
        backend.array(np.zeros(count), "f"))
    shape = tuple(int(n) for n in model.lattice.shape)
    grid = GridArrays(shape, backend.array(np.zeros(shape + (3,)), "grid_vec3"), backend.array(np.zeros(shape), "f"))
    table = model.body_table()
    bodies = BodyArrays(backend.array(table, "d"), backend.array(np.zeros((table.shape[0], L.EXCHANGE_COUNT)), "f"),
                        backend.array(np.zeros((max(records, 1), table.shape[0], L.RECORD_COUNT)), "d"),
                        backend.array(np.zeros((1 + table.shape[0], 1)), "f"),
                        backend.array(np.zeros((table.shape[0], 2 * L.RIM_BINS)), "f"),
                        backend.array(np.zeros((table.shape[0], 2 * L.RIM_BINS)), "d"))
    return ParticleState(particles, grid, bodies)
