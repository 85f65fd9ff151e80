"""The particle soil on Taichi: float32 ndarrays on ``cpu`` or ``cuda``; ``ops`` and four launch shells.

Taichi's runtime is process-global: ``ti.init`` runs once, float32, unless a runtime is already there (the grid
kernels' Taichi backend may have started one), which is then used as it is if it runs on the same arch in float32.
P2G adds with ``ti.atomic_add``: on a GPU from its threads, in an order that varies from run to run; on the CPU in one
thread, in particle order (float atomics are compare-and-swap loops on x86: two threads took 10.7 ms a scatter of
8192 particles, against Warp's 1.2 ms in one), which also gives the same bits each run.
"""


import functools
import types

import numpy as np

from terrasim.errors import BackendUnavailableError
from terrasim.particles import layout as L
from terrasim.particles.backends.base import ParticleBackend
from terrasim.particles.physics import make_physics

try:
    import taichi as ti
except ImportError as error:  # pragma: no cover - taichi is a required dependency on Python <= 3.12
    raise BackendUnavailableError(f"backend 'taichi' is not installed ({error}); pip install taichi "
                                  "(wheels exist for Python 3.8-3.12)") from error

Vec3 = ti.types.vector(3, ti.f32)
Mat3 = ti.types.matrix(3, 3, ti.f32)


def initialise(device: str) -> None:
    """ti.init on ``cpu`` or ``cuda`` in float32, once; an error if a runtime of another arch or float type runs."""
    arch = ti.cuda if device.startswith("cuda") else ti.cpu
    runtime = ti.lang.impl.get_runtime()
    if runtime.prog is not None:
        config = ti.lang.impl.current_cfg()
        running = "cuda" if config.arch == ti.cuda else "cpu"
        if running != ("cuda" if arch == ti.cuda else "cpu") or runtime.default_fp != ti.f32:
            raise BackendUnavailableError(f"backend 'taichi' already runs on {running} in this process; it cannot "
                                          f"also run the particles on {device} (Taichi's runtime is process-global)")
        return
    ti.init(arch=arch, default_fp=ti.f32, default_ip=ti.i32, offline_cache=True, log_level=ti.WARN)
    if arch == ti.cuda and ti.lang.impl.current_cfg().arch != ti.cuda:
        raise BackendUnavailableError("backend 'taichi' found no CUDA device here (it fell back to the CPU)")


@ti.func
def _floor_int(x):
    return int(ti.floor(x))


@ti.func
def _real(i):
    return ti.cast(i, ti.f32)


@ti.func
def _wide(x):
    return ti.cast(x, ti.f64)


@ti.func
def _narrow(x):
    return ti.cast(x, ti.f32)


@ti.func
def _outer(a, b):
    return a.outer_product(b)


@ti.func
def _transpose(m):
    return m.transpose()


@ti.func
def _dot(a, b):
    return a.dot(b)


@ti.func
def _length(a):
    return a.norm()


@ti.func
def _cross(a, b):
    return a.cross(b)


@ti.func
def _atomic_add_3d(grid: ti.template(), i, j, k, value):
    ti.atomic_add(grid[i, j, k], value)


@ti.func
def _atomic_add_2d(table: ti.template(), row, column, value):
    ti.atomic_add(table[row, column], value)


@ti.func
def _atomic_max_2d(table: ti.template(), row, column, value):
    ti.atomic_max(table[row, column], value)


OPS = types.SimpleNamespace(
    func=ti.func,
    namespace=types.SimpleNamespace,
    vec3_type=Vec3,
    mat3_type=Mat3,
    vector_type=lambda count: ti.types.vector(count, ti.f32),
    float64=ti.f64,
    where=ti.select,
    min=ti.min,
    max=ti.max,
    abs=ti.abs,
    sqrt=ti.sqrt,
    exp=ti.exp,
    atan2=ti.atan2,
    log=ti.log,
    floor_int=_floor_int,
    real=_real,
    wide=_wide,
    narrow=_narrow,
    dot=_dot,
    length=_length,
    cross=_cross,
    outer=_outer,
    transpose=_transpose,
    atomic_add_vec3=_atomic_add_3d,
    atomic_add_scalar=_atomic_add_3d,
    atomic_add_table=_atomic_add_2d,
    atomic_max_table=_atomic_max_2d,
    particles_vec3=ti.types.ndarray(dtype=Vec3, ndim=1),
    particles_mat3=ti.types.ndarray(dtype=Mat3, ndim=1),
    particles_f=ti.types.ndarray(dtype=ti.f32, ndim=1),
    grid_vec3=ti.types.ndarray(dtype=Vec3, ndim=3),
    grid_f=ti.types.ndarray(dtype=ti.f32, ndim=3),
    table_f=ti.types.ndarray(dtype=ti.f32, ndim=2),
    table_d=ti.types.ndarray(dtype=ti.f64, ndim=2),
    records_d=ti.types.ndarray(dtype=ti.f64, ndim=3),
)


@functools.cache
def _kernels(serial_scatter: bool):
    """The four shells and the material-point shell, compiled (lazily, by Taichi) once a process."""
    physics = make_physics(OPS)
    transfer, constitutive = physics.transfer, physics.constitutive
    Step = OPS.vector_type(L.STEP_COUNT)
    Material = OPS.vector_type(L.MATERIAL_COUNT)
    o = OPS

    @ti.kernel
    def scatter(position: o.particles_vec3, velocity: o.particles_vec3, affine: o.particles_mat3,
                stress: o.particles_mat3, step: Step, grid_momentum: o.grid_vec3, grid_mass: o.grid_f):
        ti.loop_config(serialize=serial_scatter)
        for p in range(position.shape[0]):
            transfer.scatter(p, position, velocity, affine, stress, step, grid_momentum, grid_mass)

    @ti.kernel
    def node(grid_momentum: o.grid_vec3, grid_mass: o.grid_f, step: Step, bodies: o.table_d, exchange: o.table_f,
             rim: o.table_f):
        for i, j, k in ti.ndrange(grid_mass.shape[0], grid_mass.shape[1], grid_mass.shape[2]):
            grid_momentum[i, j, k] = transfer.node(i, j, k, grid_momentum, grid_mass, step, bodies, exchange, rim)

    @ti.kernel
    def advance(record: ti.i32, time: ti.f64, step: Step, bodies: o.table_d, exchange: o.table_f,
                records: o.records_d, rim: o.table_f, rim_sum: o.table_d):
        ti.loop_config(serialize=True)
        for _ in range(1):
            transfer.advance_bodies(record, time, step, bodies, exchange, records, rim, rim_sum)

    @ti.kernel
    def gather(position: o.particles_vec3, velocity: o.particles_vec3, affine: o.particles_mat3,
               deformation: o.particles_mat3, stress: o.particles_mat3, loose: o.particles_f,
               dilation: o.particles_f, step: Step, material: Material, grid_velocity: o.grid_vec3,
               bodies: o.table_d):
        for p in range(position.shape[0]):
            transfer.gather(p, position, velocity, affine, deformation, stress, loose, dilation, step, material,
                            grid_velocity, bodies)

    @ti.kernel
    def clear(grid_momentum: o.grid_vec3, grid_mass: o.grid_f):
        for i, j, k in ti.ndrange(grid_mass.shape[0], grid_mass.shape[1], grid_mass.shape[2]):
            grid_momentum[i, j, k] = Vec3(0.0, 0.0, 0.0)
            grid_mass[i, j, k] = 0.0

    @ti.kernel
    def inspect(position: o.particles_vec3, velocity: o.particles_vec3, bodies: o.table_d, checks: o.table_f):
        for p in range(position.shape[0]):
            transfer.inspect(p, position, velocity, bodies, checks)

    @ti.kernel
    def update_points(deformation: o.particles_mat3, loose: o.particles_f, dilation: o.particles_f,
                      material: Material, stress: o.particles_mat3):
        for p in range(deformation.shape[0]):
            elastic, loose_after, dilation_after, tau = constitutive.update(deformation[p], loose[p], dilation[p],
                                                                            material)
            deformation[p] = elastic
            loose[p] = loose_after
            dilation[p] = dilation_after
            stress[p] = tau

    return types.SimpleNamespace(scatter=scatter, node=node, advance=advance, gather=gather, clear=clear,
                                 inspect=inspect, update_points=update_points, Step=Step, Material=Material,
                                 physics=physics)


class TaichiParticles(ParticleBackend):
    name = "taichi"

    def __init__(self, device: str = "cpu"):
        initialise(device)
        self.device = device
        self._k = _kernels(serial_scatter=not device.startswith("cuda"))
        self.physics = self._k.physics

    def array(self, values, kind):
        values = np.ascontiguousarray(values, dtype=np.float64 if kind == "d" else np.float32)
        if kind == "vec3":
            array = ti.ndarray(dtype=Vec3, shape=values.shape[:1])
        elif kind == "grid_vec3":
            array = ti.ndarray(dtype=Vec3, shape=values.shape[:3])
        elif kind == "mat3":
            array = ti.ndarray(dtype=Mat3, shape=values.shape[:1])
        else:
            array = ti.ndarray(dtype=ti.f64 if kind == "d" else ti.f32, shape=values.shape)
        array.from_numpy(values)
        return array

    def to_numpy(self, array):
        return array.to_numpy()

    def assign(self, array, values):
        array.from_numpy(np.ascontiguousarray(values, dtype=np.float64 if array.dtype == ti.f64 else np.float32))

    def zero(self, array):
        array.fill(0)

    def clear_grid(self, grid):
        self._k.clear(grid.momentum, grid.mass)

    def synchronize(self):
        ti.sync()

    def runtime(self):
        return ti.lang.impl.get_runtime().prog

    def scatter(self, particles, step, grid):
        self._k.scatter(particles.position, particles.velocity, particles.affine, particles.stress,
                        self._constants("Step", step), grid.momentum, grid.mass)

    def node(self, grid, step, bodies):
        self._k.node(grid.momentum, grid.mass, self._constants("Step", step), bodies.table, bodies.exchange,
                     bodies.rim)

    def advance_bodies(self, record, time, step, bodies):
        self._k.advance(int(record), float(time), self._constants("Step", step), bodies.table, bodies.exchange,
                        bodies.records, bodies.rim, bodies.rim_sum)

    def gather(self, particles, step, material, grid, bodies):
        self._k.gather(particles.position, particles.velocity, particles.affine, particles.deformation,
                       particles.stress, particles.loose, particles.dilation, self._constants("Step", step),
                       self._constants("Material", material), grid.momentum, bodies.table)

    def inspect(self, particles, bodies):
        self._k.inspect(particles.position, particles.velocity, bodies.table, bodies.checks)

    def update_points(self, deformation, loose, dilation, material, stress):
        self._k.update_points(deformation, loose, dilation, self._constants("Material", material), stress)
