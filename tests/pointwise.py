"""Pointwise shells for the parity tests: one kernel law, wheel-level relation or per-cell body of a backend,
evaluated elementwise on host arrays. They are built here from the backends' public compiled functions
(``backend.laws``, ``backend.resultants``, ``backend.bodies(samples)``): the product ships no shell of its own."""

# (no "from __future__ import annotations": Taichi reads its kernels' annotations as objects)
import functools

import numpy as np

# Laws with a pointwise shell: name -> number of arguments.
LAWS = {
    "pressure_loading": 3,
    "recovery": 3,
    "pressure_unloading": 3,
    "pressure": 6,
    "slippage": 4,
    "peak_angle": 1,
    "shear_strength": 3,
    "reverse_onset_slippage": 2,
    "shear_stress": 4,
    "shear_stress_scm": 4,
    "janosi_traction": 3,
    "scm_reverse_shear": 4,
    "damped_pressure": 3,
    "slip_sinkage": 5,
    "compaction_work": 4,
    "pressure_integral": 6,
    "mean_pressure": 7,
    "virgin_work": 4,
    # wheel-level relations (physics/resultants.py); their integer reading codes travel as floats here
    "entry_angle": 3,
    "force_angle": 5,
    "vertical_residual": 6,
}
RESULTANTS = ("entry_angle", "force_angle", "vertical_residual")
CODED = ("force_angle", "vertical_residual")  # their first argument a reading code
# Per-cell bodies (physics/wheel_contact.py) with a pointwise shell, for the tests of their arithmetic.
BODIES = {"swept_angle": 4}


def compiled(backend, name: str):
    """The backend's compiled function ``name``: a law, a wheel-level relation or a per-cell body."""
    if name in RESULTANTS:
        return getattr(backend.resultants, name)
    if name in BODIES:
        return getattr(backend.bodies(2), name)
    return getattr(backend.laws, name)


def pointwise(backend, name: str, *arrays) -> np.ndarray:
    """``name`` of ``backend`` applied elementwise to host ``arrays`` (float64 out, the shape of the first)."""
    arity = {**LAWS, **BODIES}[name]
    if len(arrays) != arity:
        raise ValueError(f"{name} takes {arity} arrays")
    function = compiled(backend, name)
    if backend.name == "numpy":
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.asarray(function(*[np.asarray(a) for a in arrays]), dtype=float)
    inputs = [backend.from_numpy(np.asarray(a, dtype=np.float32).reshape(-1)) for a in arrays]
    if backend.name == "warp":
        result = _warp(backend, name, function, inputs)
    else:
        result = backend.zeros(inputs[0].shape)
        _taichi_maps()[arity, name in CODED](function, *inputs, result)
    return backend.to_numpy(result).astype(float).reshape(np.shape(arrays[0]))


def _warp(backend, name, function, inputs):
    import warp as wp

    if name not in RESULTANTS:
        return wp.map(function, *inputs, device=backend._device)
    out = wp.zeros(inputs[0].shape, dtype=wp.float32, device=backend._device)
    wp.launch(_warp_relation(name, function), dim=inputs[0].shape, inputs=inputs, outputs=[out],
              device=backend._device)
    return out


@functools.cache
def _warp_relation(name: str, function):
    """A kernel of one wheel-level relation (its reading code cast from float to int)."""
    import warp as wp

    F1 = wp.array(dtype=wp.float32)

    if name == "entry_angle":
        @wp.kernel(module="unique", enable_backward=False)
        def entry_kernel(a: F1, b: F1, c: F1, out: F1):
            k = wp.tid()
            out[k] = function(a[k], b[k], c[k])

        return entry_kernel
    if name == "force_angle":
        @wp.kernel(module="unique", enable_backward=False)
        def angle_kernel(code: F1, a: F1, b: F1, c: F1, d: F1, out: F1):
            k = wp.tid()
            out[k] = function(int(code[k]), a[k], b[k], c[k], d[k])

        return angle_kernel

    @wp.kernel(module="unique", enable_backward=False)
    def balance_kernel(code: F1, a: F1, b: F1, c: F1, d: F1, e: F1, out: F1):
        k = wp.tid()
        out[k] = function(int(code[k]), a[k], b[k], c[k], d[k], e[k])

    return balance_kernel


@functools.cache
def _taichi_maps() -> dict:
    """(arity, coded) -> a Taichi kernel mapping a function of ``arity`` arrays over them (the first a reading code,
    cast to int, where ``coded``)."""
    import taichi as ti

    F1 = ti.types.ndarray(dtype=ti.f32, ndim=1)

    @ti.kernel
    def map1(law: ti.template(), a: F1, out: F1):
        for k in a:
            out[k] = law(a[k])

    @ti.kernel
    def map2(law: ti.template(), a: F1, b: F1, out: F1):
        for k in a:
            out[k] = law(a[k], b[k])

    @ti.kernel
    def map3(law: ti.template(), a: F1, b: F1, c: F1, out: F1):
        for k in a:
            out[k] = law(a[k], b[k], c[k])

    @ti.kernel
    def map4(law: ti.template(), a: F1, b: F1, c: F1, d: F1, out: F1):
        for k in a:
            out[k] = law(a[k], b[k], c[k], d[k])

    @ti.kernel
    def map5(law: ti.template(), a: F1, b: F1, c: F1, d: F1, e: F1, out: F1):
        for k in a:
            out[k] = law(a[k], b[k], c[k], d[k], e[k])

    @ti.kernel
    def map6(law: ti.template(), a: F1, b: F1, c: F1, d: F1, e: F1, f: F1, out: F1):
        for k in a:
            out[k] = law(a[k], b[k], c[k], d[k], e[k], f[k])

    @ti.kernel
    def map7(law: ti.template(), a: F1, b: F1, c: F1, d: F1, e: F1, f: F1, g: F1, out: F1):
        for k in a:
            out[k] = law(a[k], b[k], c[k], d[k], e[k], f[k], g[k])

    @ti.kernel
    def coded5(law: ti.template(), code: F1, a: F1, b: F1, c: F1, d: F1, out: F1):
        for k in a:
            out[k] = law(ti.cast(code[k], ti.i32), a[k], b[k], c[k], d[k])

    @ti.kernel
    def coded6(law: ti.template(), code: F1, a: F1, b: F1, c: F1, d: F1, e: F1, out: F1):
        for k in a:
            out[k] = law(ti.cast(code[k], ti.i32), a[k], b[k], c[k], d[k], e[k])

    return {(1, False): map1, (2, False): map2, (3, False): map3, (4, False): map4, (5, False): map5,
            (6, False): map6, (7, False): map7, (5, True): coded5, (6, True): coded6}
