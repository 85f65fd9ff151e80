"""The particle soil on NVIDIA Warp: float32 arrays on ``cpu`` or ``cuda:N``; ``ops`` and four launch shells.

P2G adds with ``wp.atomic_add`` (on the CPU Warp runs a launch's threads in order, so a CPU run gives the same bits
each time; on a GPU the order of the adds, and so the float32 rounding of the sums, varies from run to run).
"""


import functools
import types

import numpy as np

from terrasim.errors import BackendUnavailableError
from terrasim.particles import layout as L
from terrasim.particles.backends.base import ParticleBackend
from terrasim.particles.physics import make_physics

try:
    import warp as wp
except ImportError as error:  # pragma: no cover - warp-lang is a required dependency
    raise BackendUnavailableError(f"backend 'warp' is not installed ({error}); pip install warp-lang") from error

wp.config.log_level = wp.LOG_WARNING
wp.config.quiet = True


@wp.func
def _floor_int(x: float) -> int:
    return int(wp.floor(x))


@wp.func
def _real(i: int) -> float:
    return float(i)


@wp.func
def _wide(x: float) -> wp.float64:
    return wp.float64(x)


@wp.func
def _narrow(x: wp.float64) -> float:
    return wp.float32(x)


@wp.func
def _atomic_add_vec3(grid: wp.array3d(dtype=wp.vec3), i: int, j: int, k: int, value: wp.vec3):
    wp.atomic_add(grid, i, j, k, value)


@wp.func
def _atomic_add_scalar(grid: wp.array3d(dtype=float), i: int, j: int, k: int, value: float):
    wp.atomic_add(grid, i, j, k, value)


@wp.func
def _atomic_add_table(table: wp.array2d(dtype=float), row: int, column: int, value: float):
    wp.atomic_add(table, row, column, value)


@wp.func
def _atomic_max_table(table: wp.array2d(dtype=float), row: int, column: int, value: float):
    wp.atomic_max(table, row, column, value)


OPS = types.SimpleNamespace(
    func=wp.func,
    namespace=types.SimpleNamespace,
    vec3_type=wp.vec3,
    mat3_type=wp.mat33,
    vector_type=lambda count: wp.types.vector(length=count, dtype=wp.float32),
    float64=wp.float64,
    where=wp.where,
    min=wp.min,
    max=wp.max,
    abs=wp.abs,
    sqrt=wp.sqrt,
    exp=wp.exp,
    atan2=wp.atan2,
    log=wp.log,
    floor_int=_floor_int,
    real=_real,
    wide=_wide,
    narrow=_narrow,
    dot=wp.dot,
    length=wp.length,
    cross=wp.cross,
    outer=wp.outer,
    transpose=wp.transpose,
    atomic_add_vec3=_atomic_add_vec3,
    atomic_add_scalar=_atomic_add_scalar,
    atomic_add_table=_atomic_add_table,
    atomic_max_table=_atomic_max_table,
    particles_vec3=wp.array(dtype=wp.vec3),
    particles_mat3=wp.array(dtype=wp.mat33),
    particles_f=wp.array(dtype=wp.float32),
    grid_vec3=wp.array3d(dtype=wp.vec3),
    grid_f=wp.array3d(dtype=wp.float32),
    table_f=wp.array2d(dtype=wp.float32),
    table_d=wp.array2d(dtype=wp.float64),
    records_d=wp.array3d(dtype=wp.float64),
)

_DTYPES = {"vec3": wp.vec3, "mat3": wp.mat33, "f": wp.float32, "d": wp.float64, "grid_vec3": wp.vec3}


@functools.cache
def _kernels():
    """The four shells and the material-point shell, compiled once a process."""
    physics = make_physics(OPS)
    transfer, constitutive = physics.transfer, physics.constitutive
    Step = OPS.vector_type(L.STEP_COUNT)
    Material = OPS.vector_type(L.MATERIAL_COUNT)
    o = OPS

    @wp.kernel(module="unique", enable_backward=False)
    def scatter(position: o.particles_vec3, velocity: o.particles_vec3, affine: o.particles_mat3,
                stress: o.particles_mat3, step: Step, grid_momentum: o.grid_vec3, grid_mass: o.grid_f):
        p = wp.tid()
        transfer.scatter(p, position, velocity, affine, stress, step, grid_momentum, grid_mass)

    @wp.kernel(module="unique", enable_backward=False)
    def node(grid_momentum: o.grid_vec3, grid_mass: o.grid_f, step: Step, bodies: o.table_d, exchange: o.table_f,
             rim: o.table_f):
        i, j, k = wp.tid()
        grid_momentum[i, j, k] = transfer.node(i, j, k, grid_momentum, grid_mass, step, bodies, exchange, rim)

    @wp.kernel(module="unique", enable_backward=False)
    def advance(record: int, time: wp.float64, step: Step, bodies: o.table_d, exchange: o.table_f,
                records: o.records_d, rim: o.table_f, rim_sum: o.table_d):
        transfer.advance_bodies(record, time, step, bodies, exchange, records, rim, rim_sum)

    @wp.kernel(module="unique", enable_backward=False)
    def gather(position: o.particles_vec3, velocity: o.particles_vec3, affine: o.particles_mat3,
               deformation: o.particles_mat3, stress: o.particles_mat3, loose: o.particles_f,
               dilation: o.particles_f, step: Step, material: Material, grid_velocity: o.grid_vec3,
               bodies: o.table_d):
        p = wp.tid()
        transfer.gather(p, position, velocity, affine, deformation, stress, loose, dilation, step, material,
                        grid_velocity, bodies)

    @wp.kernel(module="unique", enable_backward=False)
    def inspect(position: o.particles_vec3, velocity: o.particles_vec3, bodies: o.table_d, checks: o.table_f):
        transfer.inspect(wp.tid(), position, velocity, bodies, checks)

    @wp.kernel(module="unique", enable_backward=False)
    def update_points(deformation: o.particles_mat3, loose: o.particles_f, dilation: o.particles_f,
                      material: Material, stress: o.particles_mat3):
        p = wp.tid()
        elastic, loose_after, dilation_after, tau = constitutive.update(deformation[p], loose[p], dilation[p],
                                                                        material)
        deformation[p] = elastic
        loose[p] = loose_after
        dilation[p] = dilation_after
        stress[p] = tau

    return types.SimpleNamespace(scatter=scatter, node=node, advance=advance, gather=gather, inspect=inspect,
                                 update_points=update_points, Step=Step, Material=Material, physics=physics)


class WarpParticles(ParticleBackend):
    name = "warp"

    def __init__(self, device: str = "cpu"):
        wp.init()
        self.device = device
        self._wp_device = wp.get_device(device)
        self._k = _kernels()
        self.physics = self._k.physics

    def array(self, values, kind):
        values = np.ascontiguousarray(values, dtype=np.float64 if kind == "d" else np.float32)
        if kind == "grid_vec3":
            return wp.array(values.reshape(values.shape[:3] + (3,)), dtype=wp.vec3, device=self._wp_device)
        return wp.array(values, dtype=_DTYPES[kind], device=self._wp_device)

    def to_numpy(self, array):
        return array.numpy().copy()  # on the CPU ``numpy()`` is a view of the array, which later launches change

    def assign(self, array, values):
        array.assign(np.ascontiguousarray(values, dtype=np.float64 if array.dtype == wp.float64 else np.float32))

    def zero(self, array):
        array.zero_()

    def synchronize(self):
        wp.synchronize_device(self._wp_device)

    def _launch(self, kernel, dim, inputs):
        wp.launch(kernel, dim=dim, inputs=inputs, device=self._wp_device)

    def scatter(self, particles, step, grid):
        self._launch(self._k.scatter, particles.count,
                     [particles.position, particles.velocity, particles.affine, particles.stress,
                      self._constants("Step", step), grid.momentum, grid.mass])

    def node(self, grid, step, bodies):
        self._launch(self._k.node, grid.shape, [grid.momentum, grid.mass, self._constants("Step", step), bodies.table,
                                                 bodies.exchange, bodies.rim])

    def advance_bodies(self, record, time, step, bodies):
        self._launch(self._k.advance, 1, [int(record), wp.float64(time), self._constants("Step", step), bodies.table,
                                          bodies.exchange, bodies.records, bodies.rim, bodies.rim_sum])

    def gather(self, particles, step, material, grid, bodies):
        self._launch(self._k.gather, particles.count,
                     [particles.position, particles.velocity, particles.affine, particles.deformation,
                      particles.stress, particles.loose, particles.dilation, self._constants("Step", step),
                      self._constants("Material", material), grid.momentum, bodies.table])

    def inspect(self, particles, bodies):
        self._launch(self._k.inspect, particles.count, [particles.position, particles.velocity, bodies.table,
                                                         bodies.checks])

    def update_points(self, deformation, loose, dilation, material, stress):
        self._launch(self._k.update_points, deformation.shape[0],
                     [deformation, loose, dilation, self._constants("Material", material), stress])
