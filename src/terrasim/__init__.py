"""terrasim: wheels on deformable soil, after T. Muro (J. Terramechanics 34(1), 1997). SI units throughout (m, N,
N m, Pa, s; angles in radians; slip as a fraction, skid negative).

The public API (what ``__all__`` names; everything else is internal and may change):

Scenes, soils, vehicles
    load_scene(path, overrides)   a scene file (or a shipped scene's name) with ``key=value`` overrides -> Scene
    load_soil(name)               a shipped soil (``front``, ``soft-sand``, ``scm-default`` ...) or a soil file -> Soil
    load_vehicle(name)            a shipped vehicle (``muro1997``) or a vehicle file -> Vehicle
    Soil                          Muro's soil constants (loading, unloading, shear, slip sinkage), SI
    ScmSoil                       Chrono SCM's eight parameters under Chrono's names, SI (friction in degrees)
    soil_under_law(soil, law)     a soil under Muro's law or SCM's laws on Muro's rim (K, R where given)
    scm_soil_under_law(soil)      a soil's parameters for SCM's own contact (the time-stepped rig)
    scene_keys()                  every scene key: its table, type, default, range and meaning
A wheel and a vehicle
    Wheel                         a rigid wheel: radius and width [m]
    WheelOptions                  the analytic wheel's settings (speed [m/s], quadrature, ...)
    solve_wheel(soil, wheel, load, slip)          Muro's driven or braked wheel: sinkage, T, Q ... (arrays)
    solve_towed_wheel(soil, wheel, load)          the towed wheel (Q = 0): its skid and resistance
    wheel_curves(soil, wheel, load, slips, skids) a wheel's curves over slip and skid (a table), the towed point too
    write_wheel_outputs(out, table, ...)          those curves' files and figures
    flat_patch_wheel(backend, soil, wheel, cell)  the grid wheel on a fresh flat patch (the analytic wheel's twin)
    VehicleSolver                                 the two-axle vehicle's equilibrium on a slope (eqs 1-9)
    Layout                                        4WD, RWD, FWD, 4WB, RWB, FWB
    get_backend(name, device)                     a grid kernel backend: "warp" (default), "taichi", "numpy"
Running
    run_scene(scene, out)                         a scene's traverse into a folder (resumable; render, report)
    prepare_run(scene)                            every check a run makes, before it starts -> (Scene, backend)
    run_traverse(scene, backend)                  one traverse of a scene -> TraverseResult (time series, terrain)
    run_batch(scenes, backend)                    many worlds' traverses stepping together -> [TraverseResult]
    run_wheel_rig(backend, soil, wheel, ...)      the quasi-static single-wheel rig on the grid (Muro's law)
    ScmRig                                        the time-stepped single-wheel rig under SCM's own contact
    run_sweep(scene_path, out)                    a sweep spec's scenarios, resumable, into a folder
    read_results(folder), plot_sweep(folder)      a sweep's results table (pandas), its standard plots
    render_run(folder)                            a run's pictures: image, profiles, rut video, mesh, 3-D view
    write_report(folder)                          a run or sweep folder's self-contained HTML report
    run_paper(out)                                the paper's studies, Figs 7-18 and its claims checked
Particles (MPM sand)
    SandMaterial                  Drucker-Prager sand: density, stiffness, friction, cohesion, dilatancy
    ParticleWheel                 the rigid wheel in the particles: load, speed, slip, rim friction
    prepare_particle_wheel(...)   every check of a particle wheel run, and its model
    run_particle_wheel(...)       a particle wheel run: sinkage, drawbar pull and torque
    RunKeeper                     a particle wheel run's checkpoint: saved as it goes, resumed from
    RunStopped                    a kept run stopped on request (should_stop), saved at its chunk's end
    plate_sinkage_test(...)       the bevameter's plate pushed into the particle sand: pressure against sinkage
    fit_bekker(plates)            Bekker's k_c, k_phi, n (and their errors) from plates of two or more widths
    calibrate_grid_soil(...)      the grid soil the particle sand stands for (plates, compression test)
    calibrate_sand_to_soil(...)   the particle sand that stands for a grid soil (its plates' pressure matched)
Fitting and designing
    read_curves(path), identify(curves, start)    a soil fitted to measured wheel curves; soil_toml(soil) its file
    Problem, optimise(problem)                    a design (eccentricity, pull height, width) optimised
    grid_search(problem, step)                    the paper's way: the objective on a grid of e
The installation
    check_install()                               what ``terrasim doctor`` reports (versions, devices, self-check)
    show_start_up_output(True)                    let Warp's and Taichi's start-up output through
Errors
    InputError                    bad input: names the field, the value and the accepted range

Public modules beside these names: ``terrasim.errors`` (InputError, check_range, named_as), ``terrasim.io``
(atomic writes of tables, JSON, text and figures), ``terrasim.progress`` (Progress, the progress line),
``terrasim.stopping`` (stop_on_signals: SIGTERM or Ctrl-C asks a long run to stop at its next safe point),
``terrasim.plots.style`` (new_figure, the figures' style) and ``terrasim.render.fields`` (the fields and
colormaps a render takes). Importing this package imports neither Warp nor Taichi; the kernel backends load them
when first asked for. Python use: ``docs`` and ``examples/`` show a first session.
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
    "Problem": "terrasim.design.optimise", "optimise": "terrasim.design.optimise",
    "grid_search": "terrasim.design.optimise", "soil_toml": "terrasim.design.identify",
    "soil_under_law": "terrasim.analytic.scm", "scm_soil_under_law": "terrasim.analytic.scm",
    "scene_keys": "terrasim.scene.keys", "wheel_curves": "terrasim.curves",
    "write_wheel_outputs": "terrasim.curves", "flat_patch_wheel": "terrasim.kernels.grid_wheel",
    "run_scene": "terrasim.simulation.run", "prepare_run": "terrasim.simulation.run",
    "run_wheel_rig": "terrasim.simulation.wheel_rig", "plot_sweep": "terrasim.sweep.plot",
    "render_run": "terrasim.render.job", "run_paper": "terrasim.paper.run",
    "SandMaterial": "terrasim.particles.material", "ParticleWheel": "terrasim.particles.wheel",
    "prepare_particle_wheel": "terrasim.particles.rig", "run_particle_wheel": "terrasim.particles.rig",
    "RunKeeper": "terrasim.particles.keeper", "RunStopped": "terrasim.particles.keeper",
    "plate_sinkage_test": "terrasim.particles.soil_tests", "fit_bekker": "terrasim.particles.soil_tests",
    "calibrate_grid_soil": "terrasim.particles.calibration",
    "calibrate_sand_to_soil": "terrasim.particles.calibration",
    "check_install": "terrasim.diagnostics", "show_start_up_output": "terrasim.kernels.start_up_output", "InputError": "terrasim.errors",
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
