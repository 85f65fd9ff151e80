"""Fit soil constants to measured wheel curves by least squares with gradients.

Usage: terrasim identify CURVES.csv --out DIR [--soil front] [--fit k_c,k_phi,n,friction,shear_rate]
       [--load 1470] [--radius 0.15] [--width 0.10] [--model analytic|grid] [--max-evaluations 200] [--skip-bad-rows]
CURVES.csv: SI columns slip and at least one of effective_force [N], sinkage [m], torque [N m]; optional load [N],
width and radius [m] per row (else the options). An empty measured cell means "not measured at that slip"; a value
that is not a finite number in its range (nan, inf, a slip of 1.5) is refused, naming its line in the file, its
column and the value, unless --skip-bad-rows leaves such rows out (and says how many). --soil gives the starting
values and the constants not fitted.
Writes DIR/identify.json (fitted constants, relative uncertainty, correlations, what the data cannot resolve),
DIR/fitted_soil.toml (a soil file scenes can use), DIR/fit.csv and DIR/fit.png (measured against fitted curves and
the residuals). Exit code 1 when the fit does not converge (the last iterate and the reason are written and printed).
Try it: terrasim identify scenes/curves/muro1997-front-synthetic.csv --out results/identify
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from terrasim.errors import TerrasimError, shown
from terrasim.progress import Progress
from terrasim.progress import add_arguments as add_progress_arguments


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("curves", type=Path, help="CSV of measured operating points (SI)")
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    parser.add_argument("--soil", default="front", help="starting soil: a shipped soil name or a soil .toml")
    parser.add_argument("--fit", default="k_c,k_phi,n,friction,shear_rate", help="comma-separated soil constants")
    parser.add_argument("--load", type=float, default=None, help="load per wheel [N] for rows without a load column")
    parser.add_argument("--radius", type=float, default=None, help="wheel radius [m] (default: Table 2's wheel)")
    parser.add_argument("--width", type=float, default=None, help="wheel width [m] (default: Table 2's wheel)")
    parser.add_argument("--model", default="analytic", choices=["analytic", "grid"],
                        help="analytic wheel (finite-difference sensitivities) or grid wheel (Warp tape, R/25)")
    parser.add_argument("--max-evaluations", type=int, default=200, help="the fit's budget of model evaluations")
    parser.add_argument("--skip-bad-rows", action="store_true",
                        help="leave out rows with a value that is not a finite number in its range (nan, inf, a slip "
                             "of 1.5), and say how many, instead of refusing the file")
    add_progress_arguments(parser)


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from terrasim import io
    from terrasim import identify, load_soil, load_vehicle, read_curves, soil_toml
    from terrasim.errors import check_range

    start = load_soil(args.soil, field="--soil")
    wheel = load_vehicle("muro1997").front_wheel
    if args.radius is not None:
        wheel = dataclasses.replace(wheel, radius=check_range("--radius", args.radius, low=0.0, low_open=True))
    if args.width is not None:
        wheel = dataclasses.replace(wheel, width=check_range("--width", args.width, low=0.0, low_open=True))
    load = None if args.load is None else check_range("--load", args.load, low=0.0, low_open=True)
    curves = read_curves(args.curves, load, wheel, skip_bad_rows=args.skip_bad_rows)
    if curves.skipped:
        print(_skipped_text(curves.skipped), file=sys.stderr)
    parameters = tuple(name.strip() for name in args.fit.split(",") if name.strip())
    model = args.model
    max_evaluations = int(check_range("--max-evaluations", args.max_evaluations, low=1))
    with Progress("identify", units="model evaluations", show=not args.quiet) as counted:
        report = identify(curves, start, parameters, model, max_evaluations=max_evaluations, progress=counted.update)
    fitted = dataclasses.replace(report["soil"], name=f"{start.name}-fitted")
    args.out.mkdir(parents=True, exist_ok=True)
    io.write_csv(args.out / "fit.csv", report["predictions"])
    summary = {key: value for key, value in report.items() if key not in ("predictions", "soil", "start")}
    summary.update(curves=str(args.curves), start_soil=start.name,
                   fitted_soil={name: getattr(fitted, name) for name in parameters},
                   skipped_rows=[{"row": where, "value": shown(value), "accepted": accepted}
                                 for where, value, accepted in curves.skipped])
    io.write_json(args.out / "identify.json", summary)
    io.write_text(args.out / "fitted_soil.toml",
                  soil_toml(fitted, f"fitted by terrasim identify to {args.curves.name} ({args.model} wheel)"))
    _figure(args.out / "fit.png", report, curves)
    _print(report, start)
    if not report["converged"]:
        raise TerrasimError(f"the fit did not converge: {report['reason']}; last iterate "
                            f"{ {k: round(v, 6) for k, v in report['values'].items()} }")
    return 0


def _skipped_text(skipped, listed: int = 5) -> str:
    """The rows --skip-bad-rows left out: how many, and the first few as a refusal would have named them."""
    named = [f"{where} = {shown(value)} (accepted {accepted})" for where, value, accepted in skipped[:listed]]
    more = f"; and {len(skipped) - listed} more" if len(skipped) > listed else ""
    return (f"terrasim identify: skipped {len(skipped)} row{'s' if len(skipped) != 1 else ''} with a bad value "
            f"(--skip-bad-rows): " + "; ".join(named) + more)


def _print(report: dict, start) -> None:
    from rich.console import Console

    from terrasim.cli.tables import new_table, print_table, soil_units

    table = new_table(f"identify ({report['model']} wheel): rms residual {report['rms_residual']:.3g} of the "
                      f"curves' rms, {report['evaluations']} evaluations + {report['jacobians']} Jacobians",
                      ("constant", "unit (SI)", "start [unit]", "fitted [unit]", "relative std [%]", "identifiable"))
    units = soil_units()
    for name in report["parameters"]:
        std = report["relative_std"][name]
        table.add_row(name, units.get(name, "SI"), f"{getattr(start, name):.5g}", f"{report['values'][name]:.5g}",
                      "-" if not np.isfinite(std) else f"{100 * std:.2f}",
                      "yes" if report["identifiable"][name] else "[yellow]no")
    console = Console()
    print_table(table, console)
    for note in report["notes"]:
        console.print(f"[yellow]note: {note}")
    console.print(("[green]converged: " if report["converged"] else "[red]not converged: ") + report["reason"])


def _figure(path: Path, report: dict, curves) -> None:
    from terrasim import io
    from terrasim.plots.style import new_figure

    measured = curves.measured
    fig, axes = new_figure(2, len(measured), size=(4.2 * len(measured), 6.0), squeeze=False)
    table = report["predictions"]
    units = {"effective_force": ("T [N]", 1.0), "sinkage": ("s [mm]", 1e3), "torque": ("Q [N m]", 1.0)}
    groups = table.groupby(["load", "width", "radius"], sort=True)
    for column, name in enumerate(measured):
        label, factor = units[name]
        top, bottom = axes[0, column], axes[1, column]
        for k, ((load, width, radius), rows) in enumerate(groups):
            rows = rows.sort_values("slip")
            tag = f"W {load:.0f} N, B {1e3 * width:.0f} mm"
            top.plot(rows["slip"], factor * rows[f"{name}_measured"], "o", ms=3, color=f"C{k}", label=tag)
            top.plot(rows["slip"], factor * rows[f"{name}_fitted"], "-", color=f"C{k}")
            bottom.plot(rows["slip"], factor * (rows[f"{name}_measured"] - rows[f"{name}_fitted"]), "o", ms=3,
                        color=f"C{k}")
        top.set_ylabel(label)
        top.set_title(f"{name}: measured (dots), fitted (lines)", fontsize=9)
        bottom.axhline(0.0, color="0.5", lw=0.8)
        bottom.set_xlabel("slip")
        bottom.set_ylabel("residual " + label)
        top.legend(fontsize=7)
    io.save_figure(path, fig)
