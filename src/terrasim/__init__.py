"""terrasim: wheels on deformable soil, after T. Muro (J. Terramechanics 34(1), 1997). SI units throughout (m, N,
N m, Pa, s; angles in radians; slip as a fraction, skid negative).

The public API (what ``__all__`` names; everything else is internal and may change):

Scenes, soils, vehicles
    load_scene(path, overrides)   a scene file (or a shipped scene's name) with ``key=value`` overrides -> Scene
    load_soil(name)               a shipped soil (``front``, ``soft-sand``, ``scm-default`` ...) or a soil file -> Soil
    load_vehicle(name)            a shipped vehicle (``muro1997``) or a vehicle file -> Vehicle
    Soil                          Muro's soil constants (loading, unloading, shear, slip sinkage), SI
    ScmSoil                       Chrono SCM's eight parameters under Chrono's names, SI (friction in degrees)
    Wheel                         a rigid wheel: radius and width [m]
    WheelOptions                  the analytic wheel's settings (speed [m/s], quadrature, ...)
Solving a wheel and a vehicle
    solve_wheel(soil, wheel, load, slip)          Muro's driven or braked wheel: sinkage, T, Q ... (arrays)
    solve_towed_wheel(soil, wheel, load)          the towed wheel (Q = 0): its skid and resistance
    VehicleSolver                                 the two-axle vehicle's equilibrium on a slope (eqs 1-9)
    Layout                                        4WD, RWD, FWD, 4WB, RWB, FWB
    get_backend(name, device)                     a grid kernel backend: "warp" (default), "taichi", "numpy"
Running
    run_traverse(scene, backend)                  one traverse of a scene -> TraverseResult (time series, terrain)
    run_batch(scenes, backend)                    many worlds' traverses stepping together -> [TraverseResult]
    ScmRig                                        the time-stepped single-wheel rig under SCM's own contact
    run_sweep(scene_path, out)                    a sweep spec's scenarios, resumable, into a folder
    read_results(folder)                          a sweep's results table (pandas)
    write_report(folder)                          a run or sweep folder's self-contained HTML report
Fitting and designing
    read_curves(path), identify(curves, start)    a soil fitted to measured wheel curves
    Problem, optimise(problem)                    a design (eccentricity, pull height ...) optimised
Errors
    InputError                    bad input: names the field, the value and the accepted range

Importing this package imports neither Warp nor Taichi; the kernel backends load them when first asked for.
Python use: ``docs`` and ``examples/`` show a first session.
"""

import importlib

__version__ = "0.1.0"

# name -> the module that defines it (loaded on first use: ``import terrasim`` stays light)
_PUBLIC = {
    "load_scene": "terrasim.scene.scene", "load_soil": "terrasim.scene.library",
    "load_vehicle": "terrasim.scene.library", "Soil": "terrasim.analytic.soil", "ScmSoil": "terrasim.analytic.scm",
    "Wheel": "terrasim.analytic.wheel", "WheelOptions": "terrasim.analytic.wheel",
    "solve_wheel": "terrasim.analytic.wheel", "solve_towed_wheel": "terrasim.analytic.wheel",
    "VehicleSolver": "terrasim.vehicle.equilibrium", "Layout": "terrasim.vehicle.geometry",
    "get_backend": "terrasim.kernels.registry", "run_traverse": "terrasim.simulation.traverse",
    "run_batch": "terrasim.simulation.batch", "ScmRig": "terrasim.simulation.scm_rig",
    "run_sweep": "terrasim.sweep.run", "read_results": "terrasim.sweep.run", "write_report": "terrasim.report",
    "read_curves": "terrasim.design.identify", "identify": "terrasim.design.identify",
    "Problem": "terrasim.design.optimise", "optimise": "terrasim.design.optimise", "InputError": "terrasim.errors",
}
__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name not in _PUBLIC:
        raise AttributeError(f"module 'terrasim' has no attribute {name!r}")
    value = getattr(importlib.import_module(_PUBLIC[name]), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
