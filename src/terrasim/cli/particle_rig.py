"""A single-wheel rig in the particle soil (MLS-MPM sand, ``terrasim.particles``): the bin settled, the wheel lowered
under its load, then driven at constant speed and the slip's omega; sinkage, drawbar pull and torque along the
travel, one run per slip. A first look: on the CPU keep the cell coarse (2 cm) and the travel short.

Usage: terrasim particle-rig --slip 0.2 [--soil front --cohesion 10000 --young-modulus 1e7 --fit plane_strain]
       [--load 1470 --speed 0.0707 --rim-friction 0.434] [--cell-size 0.02 --bin 0.7,0.2,0.12 --distance 0.2]
       [--backend warp|taichi --device cpu|cuda:0] [--half] [--seed 0] --out DIR [--resume]
The sand takes the soil's friction angle (atan m_f) and, unless --cohesion is given, its cohesion m_c. Writes
DIR/particle_rig.csv (the means over each --window of time, every slip), DIR/steady.csv (the means over the last
half of the travel; each slip's rows written as it ends, so that --resume runs only the slips a folder lacks),
DIR/rim_stress.csv (the normal and shear stresses along the rim by angle over that half, every
slip; their resultants in summary.json), DIR/summary.json and DIR/slip_<i>.png (the particles of the wheel's
mid-plane at the end, coloured by speed; i the run's place in summary.json's runs). A running slip is saved every
--checkpoint-every seconds (DIR/checkpoint_slip<slip>.npz, gone when the slip ends): --resume goes on from it, a
run without --resume removes it. SIGTERM (a batch system's time limit, `timeout`) or Ctrl-C saves the running slip at
its chunk's end and stops (exit 128 + the signal: 143, 130; between slips it stops before the next); a second Ctrl-C
stops at once, unsaved (exit 1).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import signal
from pathlib import Path

from terrasim.progress import add_arguments as add_progress_arguments

# prepare_particle_wheel's argument -> the option that gives it
OPTIONS = {"cell_size": "--cell-size", "distance": "--distance", "window": "--window", "bin.length": "--bin (length)",
           "bin.width": "--bin (width)", "bin.depth": "--bin (depth)", "bin": "--bin", "wheel.load": "--load",
           "wheel.speed": "--speed", "wheel.slip": "--slip", "wheel.friction": "--rim-friction", "wheel.band": "--band",
           "material.young_modulus": "--young-modulus", "material.poisson_ratio": "--poisson-ratio",
           "material.cohesion": "--cohesion", "material.dilatancy_angle": "--dilatancy", "material.fit": "--fit",
           "material.density": "--density", "material.friction_angle": "--soil", "backend": "--backend",
           "device": "--device", "dt": "--cell-size"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--slip", default="0.2", help="comma-separated slips, in (-1, 1); one run each")
    parser.add_argument("--soil", default="front", help="shipped soil name or a soil .toml (its m_f and m_c)")
    parser.add_argument("--cohesion", type=float, default=None, help="the sand's cohesion [Pa] (default: m_c)")
    parser.add_argument("--young-modulus", type=float, default=1.0e7, help="[Pa]")
    parser.add_argument("--poisson-ratio", type=float, default=0.3)
    parser.add_argument("--density", type=float, default=1520.0, help="[kg/m^3] (Table 1's front soil)")
    parser.add_argument("--dilatancy", type=float, default=0.0, help="dilatancy angle [degrees]")
    parser.add_argument("--fit", default="plane_strain", choices=["plane_strain", "triaxial_compression"],
                        help="the stress path the Drucker-Prager cone matches Mohr-Coulomb's phi on")
    from terrasim import ParticleWheel

    parser.add_argument("--load", type=float, default=ParticleWheel.load, help="load on the wheel [N] (its weight)")
    parser.add_argument("--speed", type=float, default=ParticleWheel.speed,
                        help="travel speed [m/s] (Table 2's 7.07 cm/s)")
    parser.add_argument("--rim-friction", type=float, default=ParticleWheel.friction,
                        help="Coulomb coefficient soil-rim (the front soil's m_f)")
    parser.add_argument("--band", type=float, default=None,
                        help="grid nodes this far outside the rim are held to it [cells] (default "
                             f"{ParticleWheel.band}: docs/model.md 10.5 measures the choice)")
    parser.add_argument("--cell-size", type=float, default=0.02, help="lattice spacing [m]")
    parser.add_argument("--bin", default="0.7,0.2,0.12", help="bin length,width,depth [m]")
    parser.add_argument("--distance", type=float, default=0.2, help="travel [m]")
    parser.add_argument("--window", type=float, default=0.05, help="averaging window of the forces [s]")
    parser.add_argument("--half", action="store_true",
                        help="model the bin's half beside the wheel's mid-plane, a mirror plane there (eq. B3): half "
                             "the particles; the forces reported are the whole wheel's")
    parser.add_argument("--seed", type=int, default=0,
                        help="the particles' jitter in their cells (an integer >= 0): another seed, another packing of "
                             "the same sand, for the spread of a run")
    parser.add_argument("--resume", action="store_true",
                        help="keep the slips the --out folder holds already (of the same settings), run the others, "
                             "a slip cut off going on from its checkpoint")
    parser.add_argument("--checkpoint-every", type=float, default=300.0,
                        help="save a running slip every so many seconds of wall time [s] "
                             "(DIR/checkpoint_slip<slip>.npz, removed when the slip ends; 0: after every chunk)")
    add_run_arguments(parser)


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """Where a particle run runs and writes: --backend, --device, --out, and the progress options."""
    parser.add_argument("--backend", default="warp", help="warp or taichi")
    parser.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N")
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    add_progress_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from terrasim import ParticleWheel, SandMaterial, load_soil, prepare_particle_wheel, run_particle_wheel
    from terrasim.errors import InputError, check_range, named_as

    soil = load_soil(args.soil, field="--soil")
    slips = _numbers("--slip", args.slip, "comma-separated slips in (-1, 1), e.g. 0.1,0.2")
    bin_size = _numbers("--bin", args.bin, "length,width,depth [m], e.g. 0.7,0.2,0.12")
    if not slips:
        raise InputError("--slip", args.slip, "at least one slip")
    for slip in slips:
        check_range("--slip", slip, low=-1.0, high=1.0, low_open=True, high_open=True)
    check_range("--seed", args.seed, low=0, high=2**32 - 1)
    check_range("--checkpoint-every", args.checkpoint_every, low=0.0)
    check_range("--dilatancy", args.dilatancy, low=0.0, high=math.degrees(soil.friction_angle))  # (degrees here)
    with named_as(OPTIONS):
        material = SandMaterial(density=args.density, young_modulus=args.young_modulus,
                                poisson_ratio=args.poisson_ratio, friction_angle=soil.friction_angle,
                                cohesion=soil.cohesion if args.cohesion is None else args.cohesion,
                                dilatancy_angle=math.radians(args.dilatancy), fit=args.fit)
        contact = {} if args.band is None else {"band": args.band}
        wheels = [ParticleWheel(load=args.load, speed=args.speed, slip=slip, friction=args.rim_friction, **contact)
                  for slip in slips]
        setups = [prepare_particle_wheel(wheel, material, args.cell_size, bin_size, args.distance, window=args.window,
                                         backend=args.backend, device=args.device, half=args.half)
                  for wheel in wheels]  # every check before any work and before the folder exists

    from terrasim import RunKeeper, RunStopped
    from terrasim.progress import Progress
    from terrasim.stopping import stop_on_signals

    identity = {"soil": soil.name, "material": {"density": material.density, "young_modulus": material.young_modulus,
                                                "poisson_ratio": material.poisson_ratio,
                                                "friction_angle_deg": math.degrees(material.friction_angle),
                                                "cohesion": material.cohesion, "fit": material.fit,
                                                "dilatancy_deg": args.dilatancy},
                "wheel": {name: value for name, value in dataclasses.asdict(wheels[0]).items() if name != "slip"},
                "rig": {"cell_size": args.cell_size, "bin": list(bin_size), "distance": args.distance,
                        "window": args.window, "backend": args.backend, "half": args.half,
                        "seed": args.seed}}
    done = _resumed(args.out, identity) if args.resume else _nothing_run()
    todo = [k for k, wheel in enumerate(wheels)
            if not any(math.isclose(wheel.slip, row["slip"]) for row in done["steady"])]
    if args.resume and len(todo) < len(wheels):
        print(f"--resume: {len(wheels) - len(todo)} of the {len(wheels)} slips are in {args.out} already")
    stop = {}  # the signal that asked the run to stop
    keepers = {k: RunKeeper(_checkpoint(args.out, wheel.slip), args.checkpoint_every,
                            {**identity, "slip": wheel.slip}, resume=args.resume,
                            should_stop=lambda: "signal" in stop)
               for k, wheel in enumerate(wheels)}  # a slip cut off has one, of these settings (refused now if not)
    for k, keeper in keepers.items():
        if not (args.resume and k in todo):  # a slip done, or a plain run's: nothing goes on from it
            keeper.discard()
    args.out.mkdir(parents=True, exist_ok=True)
    tables, steady, summaries, rims = done["tables"], done["steady"], done["runs"], done["rims"]
    try:
        notice = "particle-rig: {name}: stopping at the chunk's end (saved there)"
        with stop_on_signals(stop, (signal.SIGTERM, signal.SIGINT), notice), \
                Progress("particle-rig", total=100 * max(len(todo), 1), units="%", show=not args.quiet,
                         transient=True) as shown:
            for position, k in enumerate(todo):
                wheel = wheels[k]
                if "signal" in stop:  # asked between slips: the next one is not begun
                    raise RunStopped(None, 0)
                shares = _phase_shares(setups[k])

                def report(phase, fraction, position=position, shares=shares):
                    start, end = shares[phase]
                    shown.update(round(100 * (position + start + fraction * (end - start))), detail=phase)

                keeper = keepers.pop(k)
                if keeper.resumed_at:
                    print(f"--resume: slip {wheel.slip:g} goes on from its checkpoint (step {keeper.resumed_at})")
                with named_as(OPTIONS):
                    result = run_particle_wheel(wheel, material, args.cell_size, bin_size, args.distance,
                                                window=args.window, backend=args.backend, device=args.device,
                                                picture=args.out / f"slip_{len(summaries)}.png", progress=report,
                                                half=args.half, seed=args.seed, keeper=keeper)
                tables.append(result.table.assign(slip=wheel.slip))
                steady.append({"slip": wheel.slip, **result.steady})
                rims.append(result.rim.assign(slip=wheel.slip))
                summaries.append(result.summary)
                _write(args.out, identity, tables, steady, rims, summaries)  # each slip kept as it ends
                keeper.discard()
    except RunStopped as stopped:  # the progress shown ends "stopped"
        where = (f"at step {stopped.steps} of slip {wheel.slip:g}, saved in {stopped.path}" if stopped.path
                 else f"before slip {wheel.slip:g} began (the slips before it are in {args.out})")
        print(f"particle-rig: stopped by {signal.Signals(stop['signal']).name} {where}; the same command with "
              "--resume goes on from there")
        return 128 + stop["signal"]
    if "signal" in stop:
        print(f"particle-rig: {signal.Signals(stop['signal']).name} came after the last chunk: the run is complete")
    _print(steady, summaries)
    return 0


def _checkpoint(out: Path, slip: float) -> Path:
    """A running slip's checkpoint file (the slip as Python writes it back: one name a float)."""
    return out / f"checkpoint_slip{float(slip)!r}.npz"


def _write(out: Path, identity: dict, tables, steady, rims, summaries) -> None:
    """The folder's files for the slips run so far (each written atomically, summary.json last)."""
    import pandas as pd

    from terrasim import io

    io.write_csv(out / "particle_rig.csv", pd.concat(tables, ignore_index=True))
    io.write_csv(out / "steady.csv", pd.DataFrame(steady))
    io.write_csv(out / "rim_stress.csv", pd.concat(rims, ignore_index=True))
    io.write_json(out / "summary.json", {**identity, "runs": summaries})


def _nothing_run() -> dict:
    """A folder's runs where it holds none: no tables, steady rows, rim tables or run summaries."""
    return {"tables": [], "steady": [], "rims": [], "runs": []}


# settings recorded from a later commit on, and what a folder without them ran with
LATER_SETTINGS = {"rig.half": False, "rig.seed": 0}


def _resumed(out: Path, identity: dict) -> dict:
    """What ``out`` holds of this run (its tables, steady rows, rim tables and run summaries: the slips summary.json
    lists, a slip cut off before it was written there dropped), for --resume: nothing where it holds no run; an
    ``InputError`` on --resume where its run had other settings (naming the first)."""
    import json

    import pandas as pd

    from terrasim import io
    from terrasim.errors import InputError

    names = ("summary.json", "particle_rig.csv", "steady.csv", "rim_stress.csv")
    if not (out / "summary.json").is_file():
        return _nothing_run()
    missing = [name for name in names if not (out / name).is_file()]
    if missing:
        raise InputError("--resume", str(out), f"a particle-rig folder with {', '.join(names)} (no {missing[0]})")
    held = io.read_checked(out / "summary.json", lambda path: json.loads(path.read_text()), "--resume",
                           "a particle-rig summary")
    if not isinstance(held, dict) or not isinstance(held.get("runs"), list):
        raise InputError("--resume", str(out), "a particle-rig folder (its summary.json lists the runs)")
    if not isinstance(held.get("rig"), dict):
        raise InputError("--resume", str(out), "a folder that records its rig settings (this one was made before "
                                               "321a54b): run it again without --resume, or into a new folder")
    differs = io.differing_settings(held, identity, LATER_SETTINGS)
    if differs:
        label, old, new = differs[0]
        raise InputError("--resume", str(out), f"a folder of this run's settings: it holds {label} = {old!r}, "
                                               f"this run asks {new!r}")
    read = lambda name: io.read_checked(out / name, pd.read_csv, "--resume", "a particle-rig table")  # noqa: E731
    slips = [float(run["slip"]) for run in held["runs"]]  # summary.json is written last: its runs are complete
    kept = lambda frame: frame[[any(math.isclose(s, slip) for slip in slips) for s in frame["slip"]]]  # noqa: E731
    table, rim, steady = (kept(read(name)) for name in ("particle_rig.csv", "rim_stress.csv", "steady.csv"))
    return {"tables": [table], "rims": [rim], "steady": steady.to_dict("records"), "runs": list(held["runs"])}


def _phase_shares(setup) -> dict:
    """Each phase's (start, end) share of one run's bar, by its simulated time (the steps are of one length)."""
    times = {"settle": setup.settle_time, "lower": setup.lower_time, "drive": setup.distance / setup.wheel.speed}
    total, start, shares = sum(times.values()), 0.0, {}
    for phase, seconds in times.items():
        shares[phase] = (start, start + seconds / total)
        start += seconds / total
    return shares


def _numbers(option: str, text: str, accepted: str) -> list[float]:
    from terrasim.errors import InputError

    try:
        return [float(item) for item in text.split(",") if item.strip()]
    except ValueError:
        raise InputError(option, text, accepted) from None


def _print(steady, summaries) -> None:
    from terrasim.cli.tables import new_table, print_table

    first = summaries[0]
    table = new_table(f"particle wheel, last half of the travel ({first['particles']} particles, h "
                      f"{1e3 * first['cell_size']:g} mm, {first['backend']} on {first['device']}, "
                      f"{first['particle_steps_per_s']:.3g} particle-steps/s)",
                      ("slip [-]", "sinkage [mm]", "pull [N]", "torque [N m]", "vertical [N]"))
    for row in steady:
        table.add_row(f"{row['slip']:g}", f"{1e3 * row['sinkage']:.1f}", f"{row['drawbar_pull']:.1f}",
                      f"{row['torque']:.2f}", f"{row['vertical_force']:.0f}")
    print_table(table)
