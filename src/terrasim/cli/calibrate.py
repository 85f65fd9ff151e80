"""A grid soil from the particle soil: the particle sand's virtual plate sinkage tests (two or more plate widths,
fitted by Bekker's law: k_c, k_phi, n) and plane-strain compression test (the friction angle it shows), the rest of
the starting soil kept.

Usage: terrasim calibrate --particles SOIL --out DIR [--cohesion 5000] [--young-modulus 1e7] [--density 1520]
       [--plates 0.08,0.16] [--cell-size 0.02] [--sinkage 0.04] [--speed 0.2] [--backend warp --device cpu]
The sand takes SOIL's friction angle (atan m_f) and, unless --cohesion is given, its cohesion m_c. Writes
DIR/fitted_soil.toml (a soil file scenes and terrasim wheel read), DIR/calibration.json (the fit, its errors, what
was kept), DIR/plates.csv (every plate's pressure against sinkage) and DIR/calibration.png (the plates' points with
the fitted law). The defaults are a first look on a CPU (2 cm cells, about 5 s a test); on a GPU refine the cell
(a plate at least 4 cells wide, pushed at most half its width).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from terrasim.cli.particle_rig import add_run_arguments

OPTIONS = {"plate_width": "--plates", "cell_size": "--cell-size", "sinkage": "--sinkage", "speed": "--speed",
           "material.young_modulus": "--young-modulus", "material.cohesion": "--cohesion",
           "material.density": "--density", "backend": "--backend", "device": "--device", "plates": "--plates"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--particles", required=True, metavar="SOIL",
                        help="the soil the particle sand takes its strength from (shipped name or .toml)")
    parser.add_argument("--cohesion", type=float, default=None, help="the sand's cohesion [Pa] (default: m_c)")
    parser.add_argument("--young-modulus", type=float, default=1.0e7, help="[Pa]")
    parser.add_argument("--density", type=float, default=1520.0, help="[kg/m^3]")
    parser.add_argument("--plates", default="0.08,0.16",
                        help="the plates' widths b [m], comma-separated (two or more, each at least 4 cells)")
    parser.add_argument("--cell-size", type=float, default=0.02, help="lattice spacing [m]")
    parser.add_argument("--sinkage", type=float, default=0.04,
                        help="how far each plate is pushed [m] (at most half the narrowest plate)")
    parser.add_argument("--speed", type=float, default=0.2, help="the plates' speed [m/s]")
    add_run_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from terrasim import SandMaterial, calibrate_grid_soil, io, load_soil, soil_toml
    from terrasim.errors import InputError, check_range, named_as
    from terrasim.progress import Progress

    start = load_soil(args.particles, field="--particles")
    try:
        widths = [float(part) for part in args.plates.split(",") if part.strip()]
    except ValueError:
        raise InputError("--plates", args.plates, "comma-separated widths [m], e.g. 0.05,0.1") from None
    if len(set(widths)) < 2:
        raise InputError("--plates", args.plates, "two or more different widths (k_c and k_phi part by 1 / b)")
    for width in widths:  # every check before any work (the tests check their own sizes again)
        check_range("--plates", width, low=4.0 * args.cell_size, high=1.0)
    check_range("--sinkage", args.sinkage, low=args.cell_size, high=0.5 * min(widths))
    with named_as(OPTIONS):
        material = SandMaterial(density=args.density, young_modulus=args.young_modulus,
                                friction_angle=math.atan(start.friction),
                                cohesion=start.cohesion if args.cohesion is None else args.cohesion)
        with Progress("calibrate", total=len(widths) + 1, units="tests", show=not args.quiet) as shown:
            result = calibrate_grid_soil(start, material, widths, args.cell_size, args.sinkage, args.speed,
                                         args.backend, args.device, progress=lambda done, total: shown.update(done))
    args.out.mkdir(parents=True, exist_ok=True)
    fit = result.fit
    _write_tables(args.out, result, start, material)
    if result.soil is None:
        from terrasim.errors import TerrasimError

        raise TerrasimError(f"no grid soil written: {result.notes[-1]} (the plates' points: {args.out}/plates.csv, "
                            f"{args.out}/calibration.png)")
    io.write_text(args.out / "fitted_soil.toml", soil_toml(result.soil, (
        f"fitted by terrasim calibrate to the particle sand of {start.name} (E {args.young_modulus:g} Pa, c "
        f"{material.cohesion:g} Pa): k_c, k_phi, n from plates {args.plates} m, m_f from a plane-strain compression "
        f"test; unloading, shear rate and slip sinkage kept from {start.name}")))
    print(f"wrote {args.out}/fitted_soil.toml: k_c {result.soil.k_c:.4g} +- {fit.k_c_error:.2g} N m^-(n+1), k_phi "
          f"{result.soil.k_phi:.4g} +- {fit.k_phi_error:.2g} N m^-(n+2), n {fit.n:.3f} +- {fit.n_error:.2g}, "
          f"phi {math.degrees(result.friction_angle):.2f} deg (the sand's {math.degrees(material.friction_angle):.2f})")
    for note in result.notes:
        print(f"note: {note}")
    return 0


def _write_tables(out: Path, result, start, material) -> None:
    """calibration.json, plates.csv and calibration.png: written whether or not a soil came of the fit."""
    import pandas as pd

    from terrasim import io

    fit = result.fit
    io.write_json(out / "calibration.json", {
        "soil": start.name, "material": {"density": material.density, "young_modulus": material.young_modulus,
                                         "cohesion": material.cohesion,
                                         "friction_angle_deg": math.degrees(material.friction_angle)},
        "fit": vars(fit), "friction_angle_deg": math.degrees(result.friction_angle), "kept": list(result.kept),
        "notes": result.notes, "fitted": vars(result.soil) if result.soil else None,
        "cell_size_m": result.plates[0].summary["cell_size"]})
    io.write_csv(out / "plates.csv", pd.concat([pd.DataFrame({"width_m": plate.width, "sinkage_m": plate.sinkage,
                                                              "pressure_Pa": plate.pressure})
                                                for plate in result.plates], ignore_index=True))
    _figure(out / "calibration.png", result)


def _figure(path: Path, result) -> None:
    import numpy as np

    from terrasim import io
    from terrasim.plots.style import new_figure

    fig, ax = new_figure(1, 1, size=(6.4, 4.0))
    fit = result.fit
    for k, plate in enumerate(result.plates):
        ax.plot(1e3 * plate.sinkage, 1e-3 * plate.pressure, "o", ms=3, color=f"C{k}",
                label=f"plate b {plate.width:g} m")
        z = np.linspace(max(plate.sinkage.min(), 1e-4), plate.sinkage.max(), 50)
        ax.plot(1e3 * z, 1e-3 * (fit.k_c / plate.width + fit.k_phi) * z ** fit.n, "-", color=f"C{k}")
    ax.set_xlabel("sinkage z [mm]")
    ax.set_ylabel("pressure p [kPa]")
    ax.set_title(f"particle plate tests and Bekker's fit: n {fit.n:.2f}")
    ax.legend()
    io.save_figure(path, fig)
