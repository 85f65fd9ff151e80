"""The particle sand and the grid soil, calibrated one to the other by the particles' virtual soil tests.

Forward: a grid soil from the particle sand: its plate sinkage tests (two or more plate widths, fitted by Bekker's
law: k_c, k_phi, n) and plane-strain compression test (the friction angle it shows), the rest of the starting soil
kept. Inverse (the default for the paper's soils, Table 1's muro1997-loose and -compacted, without --cohesion): the
particle sand whose plates bear SOIL's Bekker pressure at --at (2 cm) within 20 %, its friction SOIL's m_f (checked
by the compression test), its cohesion found (``calibrate_sand_to_soil``); writes DIR/sand.json (the sand for
``terrasim rig --model particles --cohesion C``), DIR/calibration.json, DIR/plates.csv and DIR/calibration.png.

Usage: terrasim calibrate --particles SOIL --out DIR [--direction auto|forward|inverse] [--cohesion 5000]
       [--young-modulus 1e7] [--density 1520] [--plates 0.08,0.16] [--cell-size 0.02] [--sinkage 0.04] [--at 0.02]
       [--speed 0.2] [--backend warp --device cpu]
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

PAPER_SOILS = ("muro1997-loose", "muro1997-compacted")  # Table 1's: calibrated inverse by default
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
    parser.add_argument("--direction", choices=("auto", "forward", "inverse"), default="auto",
                        help="forward: the grid soil of the sand; inverse: the sand of the soil; auto: inverse for the "
                             "paper's soils without --cohesion, forward otherwise")
    parser.add_argument("--at", type=float, default=0.02,
                        help="inverse: the sinkage the plates' pressures are matched at [m] (within --sinkage)")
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
    inverse = args.direction == "inverse" or (args.direction == "auto" and start.name in PAPER_SOILS
                                              and args.cohesion is None)
    if inverse:
        if args.cohesion is not None:
            raise InputError("--cohesion", args.cohesion, "none with --direction inverse (the cohesion is what it "
                             "finds)")
        check_range("--at", args.at, low=args.cell_size, high=args.sinkage)
        return _inverse(args, start, widths)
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


def _inverse(args: argparse.Namespace, start, widths) -> int:
    """The particle sand of ``start``: its files, and how close its plates came (printed, and in
    calibration.json)."""
    from terrasim import calibrate_sand_to_soil, io
    from terrasim.errors import named_as
    from terrasim.progress import Progress

    with named_as(OPTIONS), Progress("calibrate", total=6, units="tries", show=not args.quiet) as shown:
        result = calibrate_sand_to_soil(start, widths, args.cell_size, args.at, args.sinkage, args.speed,
                                        args.young_modulus, args.density, backend=args.backend, device=args.device,
                                        progress=lambda done, total: shown.update(done, total=total))
    args.out.mkdir(parents=True, exist_ok=True)
    sand = result.material
    sand_table = {"density": sand.density, "young_modulus": sand.young_modulus, "cohesion": sand.cohesion,
                  "friction_angle_deg": math.degrees(sand.friction_angle), "poisson_ratio": sand.poisson_ratio,
                  "dilatancy_angle_deg": math.degrees(sand.dilatancy_angle), "fit": sand.fit}
    io.write_json(args.out / "sand.json", sand_table)
    io.write_json(args.out / "calibration.json", {
        "direction": "inverse", "soil": start.name, "sand": sand_table, "matched_at_m": args.at,
        "plates": [{"width_m": b, "pressure_Pa": p, "target_Pa": t, "ratio": r}
                   for b, (p, t, r) in result.pressures.items()],
        "tried": [{"cohesion_Pa": c, "mean_log_ratio": f} for c, f in result.tried],
        "compression_friction_angle_deg": math.degrees(result.friction_angle), "within": result.within,
        "tolerance": result.tolerance, "notes": result.notes, "cell_size_m": args.cell_size})
    _write_plates(args.out / "plates.csv", result.plates)
    _figure(args.out / "calibration.png", result.plates, lambda b, z: start.loading_modulus(b) * z ** start.n,
            f"particle sand of c {sand.cohesion / 1e3:.1f} kPa "
            f"against {start.name}'s Bekker law", matched_at=args.at)
    for b, (p, t, r) in result.pressures.items():
        print(f"plate b {b:g} m at {1e3 * args.at:g} mm: {p / 1e3:.1f} kPa, {start.name}'s {t / 1e3:.1f} kPa "
              f"({100 * (r - 1):+.0f} %)")
    friction, tested = math.degrees(sand.friction_angle), math.degrees(result.friction_angle)
    verdict = "every plate within" if result.within else "NOT every plate within"
    print(f"wrote {args.out}/sand.json: cohesion {sand.cohesion:.4g} Pa, friction {friction:.2f} deg (compression "
          f"test: {tested:.2f}), E {sand.young_modulus:g} Pa; {verdict} {100 * result.tolerance:g} %")
    for note in result.notes:
        print(f"note: {note}")
    return 0  # the best sand found is written either way; calibration.json's "within" says how close


def _write_tables(out: Path, result, start, material) -> None:
    """calibration.json, plates.csv and calibration.png: written whether or not a soil came of the fit."""
    from terrasim import io

    fit = result.fit
    io.write_json(out / "calibration.json", {
        "soil": start.name, "material": {"density": material.density, "young_modulus": material.young_modulus,
                                         "cohesion": material.cohesion,
                                         "friction_angle_deg": math.degrees(material.friction_angle)},
        "fit": vars(fit), "friction_angle_deg": math.degrees(result.friction_angle), "kept": list(result.kept),
        "notes": result.notes, "fitted": vars(result.soil) if result.soil else None,
        "cell_size_m": result.plates[0].summary["cell_size"]})
    _write_plates(out / "plates.csv", result.plates)
    _figure(out / "calibration.png", result.plates, lambda b, z: (fit.k_c / b + fit.k_phi) * z ** fit.n,
            f"particle plate tests and Bekker's fit: n {fit.n:.2f}")


def _write_plates(path: Path, plates) -> None:
    """plates.csv: every plate's pressure against sinkage."""
    import pandas as pd

    from terrasim import io

    io.write_csv(path, pd.concat([pd.DataFrame({"width_m": plate.width, "sinkage_m": plate.sinkage,
                                                "pressure_Pa": plate.pressure}) for plate in plates],
                                 ignore_index=True))


def _figure(path: Path, plates, law, title: str, matched_at: float | None = None) -> None:
    """Each plate's pressure against sinkage (points) beside Bekker's curve ``law(b, z)`` for its width (lines)."""
    import numpy as np

    from terrasim import io
    from terrasim.plots.style import new_figure

    fig, ax = new_figure(1, 1, size=(6.4, 4.0))
    for k, plate in enumerate(plates):
        ax.plot(1e3 * plate.sinkage, 1e-3 * plate.pressure, "o", ms=3, color=f"C{k}",
                label=f"plate b {plate.width:g} m")
        z = np.linspace(max(plate.sinkage.min(), 1e-4), plate.sinkage.max(), 50)
        ax.plot(1e3 * z, 1e-3 * law(plate.width, z), "-", color=f"C{k}")
    if matched_at is not None:
        ax.axvline(1e3 * matched_at, color="0.5", lw=0.8, ls=":", label=f"matched at {1e3 * matched_at:g} mm")
    ax.set_xlabel("sinkage z [mm]")
    ax.set_ylabel("pressure p [kPa]")
    ax.set_title(title, fontsize=9)
    ax.legend()
    io.save_figure(path, fig)
