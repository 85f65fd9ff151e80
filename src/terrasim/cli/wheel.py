"""One rigid wheel on a shipped soil: driving and braking curves, the towed wheel, and the stress distributions.

Usage: terrasim wheel --soil front --load 1470 --slip 0:0.4:0.01 --skid -0.4:0:0.01 --out results/wheel
       [--model grid --cell-size 0.005] [--soil-law muro-rim-scm --elastic-K 5e8 --damping-R 3e4 --bekker-b fixed|patch]
Writes DIR/wheel.csv (one row per operating point, SI), DIR/wheel_curves.png and DIR/stress_distribution.png.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from terrasim import Wheel, WheelOptions, load_soil, load_vehicle, soil_under_law, wheel_curves, write_wheel_outputs
from terrasim.cli.tables import SOLVED
from terrasim.errors import InputError, check_range, named_as

PAPER_SPEED = WheelOptions().speed  # Table 2's 7.07 cm/s, the options' default


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--soil", default="front", help="shipped soil name (front, rear, muro1997-loose, ...) or a soil .toml")
    parser.add_argument("--load", type=float, default=1470.0, help="load per wheel, normal to the terrain [N]")
    parser.add_argument("--slip", default="0:0.4:0.01", help="driving slips START:STOP:STEP in [0, 1)")
    parser.add_argument("--skid", default="-0.4:0:0.01", help="braking skids START:STOP:STEP in (-1, 0]")
    parser.add_argument("--radius", type=float, default=None, help="wheel radius [m] (default: Table 2 front wheel)")
    parser.add_argument("--width", type=float, default=None, help="wheel width [m] (default: Table 2 front wheel)")
    parser.add_argument("--force-angle", default="centroid", choices=["centroid", "entry", "resultant"],
                        help="where the wheel force acts in eq 5 (docs/model.md §5.8)")
    parser.add_argument("--vertical-balance", default="paper", choices=["paper", "exact", "normal"],
                        help="vertical balance that fixes the sinkage (docs/model.md §5.9)")
    parser.add_argument("--no-slip-sinkage", action="store_true",
                        help="report the static sinkage only (docs/model.md §5.10)")
    parser.add_argument("--model", default="analytic", choices=["analytic", "grid"],
                        help="the analytic wheel, or the wheel evaluated cell by cell on a soil grid")
    parser.add_argument("--backend", default="warp", choices=["numpy", "warp", "taichi"], help="grid kernel backend")
    parser.add_argument("--device", default="cpu", help="grid device: cpu, cuda or cuda:N")
    parser.add_argument("--cell-size", type=float, default=None, help="grid cell size [m] (default R/50)")
    add_soil_law_arguments(parser)
    parser.add_argument("--speed", type=float, default=PAPER_SPEED, help="travel speed [m/s] (SCM damping reads it)")
    parser.add_argument("--out", required=True, type=Path, help="output folder")


def add_soil_law_arguments(parser: argparse.ArgumentParser) -> None:
    """--soil-law, --elastic-K, --damping-R, --bekker-b (shared by ``terrasim wheel`` and ``terrasim rig``)."""
    parser.add_argument("--soil-law", default="auto", choices=["auto", "muro", "scm", "muro-rim-scm"],
                        help="the soil's own law (auto); scm: Chrono SCM's own contact, time-stepped (terrasim rig; "
                             "docs/model.md §8.4); muro-rim-scm: SCM's pressure and shear laws on Muro's rim, a steady "
                             "wheel (§8.1-8.3); a Muro soil's constants under SCM with --elastic-K and --damping-R")
    parser.add_argument("--elastic-K", type=float, default=None,
                        help="SCM elastic stiffness K [Pa/m] (default: the soil's, or 5e8 for a Muro soil)")
    parser.add_argument("--damping-R", type=float, default=None,
                        help="SCM damping R [Pa s/m] (default: the soil's, or 3e4 for a Muro soil)")
    parser.add_argument("--bekker-b", default="fixed", choices=["fixed", "patch"],
                        help="Bekker's b: the wheel width, or SCM's contact patch 2A/P (grid only)")


def run(args: argparse.Namespace) -> int:
    soil = soil_under_law(load_soil(args.soil, field="--soil"), args.soil_law, args.elastic_K, args.damping_R)
    if args.bekker_b == "patch" and args.model != "grid":
        raise InputError("--bekker-b", "patch", "fixed with --model analytic (the patch b is a grid feature)")
    default_wheel = load_vehicle("muro1997").front_wheel
    wheel = Wheel(
        radius=default_wheel.radius if args.radius is None else check_range("--radius", args.radius, low=0.0, low_open=True),
        width=default_wheel.width if args.width is None else check_range("--width", args.width, low=0.0, low_open=True),
    )
    load = check_range("--load", args.load, low=0.0, low_open=True)
    slips = parse_range(args.slip, "--slip", sign=+1)
    skids = parse_range(args.skid, "--skid", sign=-1)
    options = WheelOptions(
        force_angle=args.force_angle, vertical_balance=args.vertical_balance, slip_sinkage=not args.no_slip_sinkage,
        speed=check_range("--speed", args.speed, low=0.0, high=100.0))
    grid = None
    title = f"{soil.name}, W = {load:.0f} N, R = {wheel.radius:g} m, B = {wheel.width:g} m"
    if args.model == "grid":
        from terrasim import flat_patch_wheel, get_backend

        with named_as({"backend": "--backend", "device": "--device"}):
            backend = get_backend(args.backend, args.device)
        cell_size = wheel.radius / 50 if args.cell_size is None else check_range(
            "--cell-size", args.cell_size, low=0.0, low_open=True)
        with named_as({"terrain.cell_size": "--cell-size"}):  # the patch's (R/5, the memory it takes)
            grid = flat_patch_wheel(backend, soil, wheel, cell_size, options, bekker_width=args.bekker_b)
        title += f", grid {1e3 * cell_size:.2f} mm, {backend.describe()}" + (", patch b" if args.bekker_b == "patch"
                                                                             else "")
    table, solutions = wheel_curves(soil, wheel, load, slips, skids, options, wheel_model=grid)
    write_wheel_outputs(args.out, table, solutions if grid is None else {}, title)
    towed = table[table["mode"] == "towed"].iloc[0]
    pictures = "wheel_curves.png" + (", stress_distribution.png" if grid is None else "")
    # a towed solve that failed has no skid to give: its slip column holds no solution, so say so, not "0.00 %"
    towed_text = (f"towed skid {100 * towed['slip']:.2f} % (ok)" if towed["status"] == SOLVED
                  else f"towed wheel not solved ({towed['status']})")
    print(f"wrote {args.out}/wheel.csv ({len(table)} rows), {pictures}; {towed_text}")
    if not (table["status"] == SOLVED).any():  # curves without a single point are no result (some failed points are)
        statuses = ", ".join(f"{k} {v}" for k, v in table["status"].value_counts().items())
        print(f"terrasim wheel: failed: no point solved ({statuses}); see the status column", file=sys.stderr)
        return 1
    return 0


MAX_POINTS = 10_000  # points of one curve: a step finer than a curve needs, not a hang


def parse_range(text: str, field: str, *, sign: int) -> np.ndarray:
    """``START:STOP:STEP`` (STOP included) or a single number, as an array; sign +1 for slips, -1 for skids."""
    try:
        parts = [float(part) for part in str(text).split(":")]
    except ValueError:
        raise InputError(field, text, "START:STOP:STEP or a single number") from None
    if not all(np.isfinite(parts)):
        raise InputError(field, text, "finite numbers: START:STOP:STEP or a single number")
    if len(parts) == 1:
        values = np.array(parts)
    elif len(parts) == 3:
        start, stop, step = parts
        if step == 0.0 or (stop - start) * step < 0.0:
            raise InputError(field, text, "a STEP that is non-zero and points from START to STOP")
        if (stop - start) / step + 1 > MAX_POINTS:
            raise InputError(field, text, f"a STEP that gives at most {MAX_POINTS} points")
        count = int(round((stop - start) / step)) + 1
        values = start + step * np.arange(count)
    else:
        raise InputError(field, text, "START:STOP:STEP or a single number")
    if sign > 0 and np.any((values < 0.0) | (values >= 1.0)):
        raise InputError(field, text, "driving slips in [0, 1)")
    if sign < 0 and np.any((values > 0.0) | (values <= -1.0)):
        raise InputError(field, text, "braking skids in (-1, 0]")
    return np.round(values, 12)
