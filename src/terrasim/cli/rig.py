"""A single-wheel test rig on the soil grid: the wheel driven along a soil bin at constant speed and slip (each slip a
world of the same launches), its load carried by the soil, its rut left behind; steady sinkage, drawbar pull
(effective force) and torque. Muro's law (and ``--soil-law muro-rim-scm``, SCM's laws on Muro's rim) is the
quasi-static rig of ``simulation.wheel_rig``; ``--soil-law scm`` is Chrono SCM's own contact, time-stepped
(``simulation.scm_rig``: the wheel free vertically under its load, ``--time-step`` 1 ms; NumPy on the host, or
the backend's kernels with ``--device cuda``). ``--model particles`` drives the same wheel through the particle
soil instead (``terrasim particle-rig``, its outputs).

Usage: terrasim rig --soil front --load 1470 --slip 0,0.1,0.2,0.3 --cell-size 0.005 --distance 0.3 --out DIR
       [--soil-law scm|muro-rim-scm --elastic-K 5e8 --damping-R 3e4 --bekker-b fixed|patch] [--speed 0.0707]
       [--time-step 0.001] [--model grid|particles]
       [--backend warp --device cpu|cuda:0]
Writes DIR/rig.csv (every step and slip), DIR/steady.csv (the means over the last half of the travel),
DIR/summary.json (with the wall time per step) and DIR/rig.png (sinkage, pull and torque along the travel).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from terrasim.progress import Progress
from terrasim.progress import add_arguments as add_progress_arguments
from terrasim.cli.tables import SOLVED
from terrasim.cli.wheel import PAPER_SPEED, add_soil_law_arguments


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--soil", default="front", help="shipped soil name or a soil .toml")
    add_soil_law_arguments(parser)
    parser.add_argument("--load", type=float, default=1470.0, help="load on the wheel [N]")
    parser.add_argument("--slip", default="0,0.1,0.2,0.3", help="comma-separated slips (skids negative), in (-1, 1)")
    parser.add_argument("--radius", type=float, default=None, help="wheel radius [m] (default: Table 2's wheel)")
    parser.add_argument("--width", type=float, default=None, help="wheel width [m] (default: Table 2's wheel)")
    parser.add_argument("--model", default="grid", choices=["grid", "particles"],
                        help="the soil grid (Muro's law, or SCM's) or the particle soil (MLS-MPM sand, as terrasim "
                             "particle-rig runs it with its own defaults for the sand and the bin)")
    parser.add_argument("--cell-size", type=float, default=None,
                        help="grid cell size [m] (default 5 mm; particles: their lattice spacing, default 2 cm)")
    parser.add_argument("--distance", type=float, default=None, help="travel [m] (default 0.3; particles 0.2)")
    parser.add_argument("--step", type=float, default=None, help="travel per step [m] (default: one cell)")
    parser.add_argument("--speed", type=float, default=PAPER_SPEED, help="travel speed [m/s] (Table 2's 7.07 cm/s)")
    parser.add_argument("--time-step", type=float, default=None,
                        help="--soil-law scm: the time step [s] (default 1 ms, Chrono's demos'; below the "
                             "stable bound)")
    parser.add_argument("--backend", default="warp", choices=["numpy", "warp", "taichi"], help="kernel backend")
    parser.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N (--soil-law scm on the CPU: the host's "
                        "NumPy rig, whatever --backend)")
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    add_progress_arguments(parser)


# run_wheel_rig's argument -> the option that gives it
RIG_OPTIONS = {"load": "--load", "cell_size": "--cell-size", "terrain.cell_size": "--cell-size",
               "distance": "--distance", "step_length": "--step", "backend": "--backend", "device": "--device"}


def run(args: argparse.Namespace) -> int:
    from terrasim import WheelOptions, get_backend, io, load_soil, load_vehicle, run_wheel_rig, soil_under_law
    from terrasim.errors import InputError, check_range, named_as

    if args.model == "particles":
        return _run_particles(args)
    args.cell_size = GRID_CELL if args.cell_size is None else args.cell_size
    args.distance = GRID_DISTANCE if args.distance is None else args.distance

    given = load_soil(args.soil, field="--soil")
    if args.soil_law == "scm" or (args.soil_law == "auto" and given.law == "scm"):  # an SCM soil: SCM's own contact
        return _run_scm(args)
    if args.time_step is not None:
        raise InputError("--time-step", args.time_step, "only with --soil-law scm (the other rigs step in travel)")
    soil = soil_under_law(given, args.soil_law, args.elastic_K, args.damping_R)
    wheel = load_vehicle("muro1997").front_wheel
    wheel, slips = _wheel(args, wheel), _slips(args.slip)
    options = WheelOptions(speed=check_range("--speed", args.speed, low=0.0, high=100.0, low_open=True))
    with named_as(RIG_OPTIONS):
        backend = get_backend(args.backend, args.device)
    cell = check_range("--cell-size", args.cell_size, low=0.0, low_open=True)

    with named_as(RIG_OPTIONS), _progress(args.quiet) as progress:
        result = run_wheel_rig(backend, soil, wheel, args.load, slips, cell, distance=args.distance,
                               step_length=args.step, options=options, bekker_width=args.bekker_b, progress=progress)
    law = "muro-rim-scm" if soil.law == "scm" else soil.law  # SCM's laws here are those on Muro's rim
    args.out.mkdir(parents=True, exist_ok=True)
    io.write_csv(args.out / "rig.csv", result.table)
    io.write_csv(args.out / "steady.csv", result.steady)
    io.write_json(args.out / "summary.json", {
        "soil": soil.name, "law": law, "bekker_b": args.bekker_b, "load_N": args.load, "cell_size_m": cell,
        "distance_m": args.distance, "speed_m_s": options.speed, "backend": backend.describe(),
        "steps": result.steps, "seconds": result.seconds, "seconds_per_step": result.seconds_per_step,
        "steady": result.steady.to_dict(orient="records")})
    _figure(args.out / "rig.png", result, f"{soil.name} ({law}, b {args.bekker_b}), W {args.load:g} N, "
                                          f"grid {1e3 * cell:g} mm")
    _print(result, backend)
    failed = result.steady[result.steady["status"] != SOLVED]
    return 1 if len(failed) else 0


GRID_CELL, GRID_DISTANCE = 0.005, 0.3  # [m] the grid rig's defaults


def _run_particles(args: argparse.Namespace) -> int:
    """``--model particles``: the particle rig (``terrasim particle-rig``) with this command's soil, load, slips,
    speed, cell, travel, backend and device, the sand's and the bin's settings its own defaults."""
    from terrasim.cli import particle_rig
    from terrasim.errors import InputError

    grid_only = {"--soil-law": (args.soil_law, "auto"), "--elastic-K": (args.elastic_K, None),
                 "--damping-R": (args.damping_R, None), "--bekker-b": (args.bekker_b, "fixed"),
                 "--time-step": (args.time_step, None), "--step": (args.step, None), "--radius": (args.radius, None),
                 "--width": (args.width, None)}
    for option, (value, default) in grid_only.items():
        if value != default:
            raise InputError(option, value, "the grid rig's option: leave it out with --model particles (terrasim "
                             "particle-rig --help lists the particle soil's)")
    if args.backend == "numpy":
        raise InputError("--backend", "numpy", "warp or taichi with --model particles")
    parser = argparse.ArgumentParser()
    particle_rig.add_arguments(parser)
    particles = parser.parse_args(["--out", str(args.out)])
    particles.soil, particles.load, particles.slip, particles.speed = args.soil, args.load, args.slip, args.speed
    particles.backend, particles.device, particles.quiet = args.backend, args.device, args.quiet
    particles.cell_size = particles.cell_size if args.cell_size is None else args.cell_size
    particles.distance = particles.distance if args.distance is None else args.distance
    return particle_rig.run(particles)


def _wheel(args, wheel):
    import dataclasses

    from terrasim.errors import check_range

    if args.radius is not None:
        wheel = dataclasses.replace(wheel, radius=check_range("--radius", args.radius, low=0.0, low_open=True))
    if args.width is not None:
        wheel = dataclasses.replace(wheel, width=check_range("--width", args.width, low=0.0, low_open=True))
    return wheel


def _slips(text: str) -> np.ndarray:
    from terrasim.errors import InputError

    try:
        slips = np.array([float(part) for part in text.split(",") if part.strip()])
    except ValueError:
        raise InputError("--slip", text, "comma-separated numbers in (-1, 1), e.g. 0,0.1,0.2") from None
    if slips.size == 0:
        raise InputError("--slip", text, "at least one slip")
    return slips


SCM_OPTIONS = {"load": "--load", "cell_size": "--cell-size", "speed": "--speed", "time_step": "--time-step",
               "slip": "--slip", "duration": "--distance"}


def _run_scm(args: argparse.Namespace) -> int:
    """SCM's own contact in the time-stepped rig: the same files as the quasi-static rig's."""
    from terrasim import ScmRig, get_backend, io, load_soil, load_vehicle, scm_soil_under_law
    from terrasim.errors import InputError, check_range, named_as

    soil = scm_soil_under_law(load_soil(args.soil, field="--soil"), args.elastic_K, args.damping_R)
    wheel, slips = _wheel(args, load_vehicle("muro1997").front_wheel), _slips(args.slip)
    distance = check_range("--distance", args.distance, low=0.0, low_open=True)
    speed = check_range("--speed", args.speed, low=0.0, high=100.0, low_open=True)
    backend = None  # on the CPU the host's NumPy rig (faster there than a CPU backend's kernels)
    if args.device != "cpu" and args.backend == "numpy":
        raise InputError("--backend", "numpy", f"warp or taichi on {args.device} (NumPy's rig runs on the CPU)")
    if args.device != "cpu":
        with named_as(RIG_OPTIONS):
            backend = get_backend(args.backend, args.device)
    with named_as(SCM_OPTIONS):
        rig = ScmRig(soil, wheel, args.load, slips, args.cell_size, speed=speed, bekker_b=args.bekker_b,
                     backend=backend, **({} if args.time_step is None else {"time_step": args.time_step}))
        with _progress(args.quiet) as progress:
            result = rig.run(duration=distance / speed, progress=progress)
    args.out.mkdir(parents=True, exist_ok=True)
    io.write_csv(args.out / "rig.csv", result.timeseries)
    io.write_csv(args.out / "steady.csv", result.steady)
    io.write_json(args.out / "summary.json", {
        "soil": soil.name, "law": "scm", "contact": "SCM's own (time-stepped, docs/model.md §8.4)",
        "bekker_b": args.bekker_b, "load_N": args.load, "cell_size_m": args.cell_size, "distance_m": distance,
        "speed_m_s": speed, "time_step_s": rig.dt,
        "backend": "numpy (host)" if backend is None else backend.describe(), "steps": result.steps,
        "seconds_per_step": result.seconds_per_step, "steady": result.steady.to_dict(orient="records")})
    _scm_figure(args.out / "rig.png", result, f"{soil.name} (SCM's own contact, b {args.bekker_b}), W {args.load:g} "
                                              f"N, grid {1e3 * args.cell_size:g} mm, dt {1e3 * rig.dt:g} ms")
    _print_scm(result)
    return 0


def _print_scm(result) -> None:
    from terrasim.cli.tables import new_table, print_table

    table = new_table(f"steady state, SCM's own contact ({result.steps} steps of all slips, "
                      f"{1e3 * result.seconds_per_step:.2f} ms per step)",
                      ("slip [-]", "sinkage [mm]", "drawbar pull [N]", "torque [N m]", "vertical force [N]", "b [mm]"))
    for row in result.steady.itertuples():
        table.add_row(f"{row.slip:g}", f"{1e3 * row.sinkage_m:.3f}", f"{row.drawbar_pull_N:.1f}",
                      f"{row.torque_Nm:.2f}", f"{row.vertical_force_N:.1f}", f"{1e3 * row.bekker_b_m:.1f}")
    print_table(table)


def _scm_figure(path: Path, result, title: str) -> None:
    from terrasim import io
    from terrasim.plots.style import new_figure

    fig, axes = new_figure(1, 3, size=(13.0, 3.8))
    for k, (slip, rows) in enumerate(result.timeseries.groupby("slip")):
        for ax, (column, factor) in zip(axes, (("sinkage_m", 1e3), ("drawbar_pull_N", 1.0), ("torque_Nm", 1.0))):
            ax.plot(rows["time_s"], factor * rows[column], color=f"C{k}", lw=0.8, label=f"i = {slip:g}")
    for ax, label in zip(axes, ("sinkage (mm)", "drawbar pull (N)", "torque (N m)")):
        ax.set_xlabel("time (s)")
        ax.set_ylabel(label)
    axes[0].invert_yaxis()
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    io.save_figure(path, fig)


def _progress(quiet: bool):
    import contextlib

    @contextlib.contextmanager
    def steps():
        with Progress("rig", units="steps", show=not quiet, transient=True) as shown:
            yield lambda done, total: shown.update(done, total=total)

    return steps()


def _print(result, backend) -> None:
    from terrasim.cli.tables import new_table, print_table

    table = new_table(f"steady state ({result.steps} steps, {1e3 * result.seconds_per_step:.1f} ms per step, "
                      f"{backend.describe()})",
                      ("slip [-]", "sinkage [mm]", "pull T [N]", "torque Q [N m]", "b [mm]", "status"))
    for row in result.steady.itertuples():
        table.add_row(f"{row.slip:g}", f"{1e3 * row.sinkage_mean:.3f}", f"{row.effective_force_mean:.1f}",
                      f"{row.torque_mean:.2f}", f"{1e3 * row.bekker_width_m_mean:.1f}", row.status)
    print_table(table)


def _figure(path: Path, result, title: str) -> None:
    from terrasim import io
    from terrasim.plots.style import new_figure

    fig, axes = new_figure(1, 3, size=(13.0, 3.8))
    for k, (slip, rows) in enumerate(result.table.groupby("slip")):
        travel = 1e2 * (rows["x_m"] - rows["x_m"].min())
        for ax, (column, factor) in zip(axes, (("sinkage", 1e3), ("effective_force", 1.0), ("torque", 1.0))):
            ax.plot(travel, factor * rows[column], color=f"C{k}", label=f"i = {slip:g}")
    for ax, label in zip(axes, ("sinkage (mm)", "drawbar pull T (N)", "torque Q (N m)")):
        ax.set_xlabel("travel (cm)")
        ax.set_ylabel(label)
    axes[0].invert_yaxis()  # sinkage grows downwards, as in every other sinkage plot
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    io.save_figure(path, fig)
