"""Find the best design of a scene's vehicle by gradients: e (and optionally H, the wheel width) for the largest
T_Dmax (driving layouts) or braking capacity -T_B-20 (braking layouts) on the scene's slope.

Usage: terrasim optimise SCENE --out DIR [--over eccentricity] [--over pull_height] [--over width]
       [--bounds eccentricity=-0.1667:0.1667] [--model analytic|grid] [--compare-grid 0.01] [--max-iterations 50]
The wheels are the analytic wheel (default) or the grid wheel at the scene's cell size (Warp, gradients by the
tape), both in the paper's soil mode: the front soil of the scene, the rear soil of drive.rear_soil. Writes
DIR/optimise.json (the design, the objective, iterations, equilibria solved, the grid search beside it),
DIR/history.csv and DIR/optimise.png. Exit code 1 when the optimiser does not converge (the last iterate and the
reason are written and printed).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from terrasim.errors import InputError, TerrasimError
from terrasim.progress import Progress
from terrasim.progress import add_arguments as add_progress_arguments


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="scene .toml file or the name of a shipped scene")
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a scene value (repeatable)")
    parser.add_argument("--over", action="append", default=None, choices=["eccentricity", "pull_height", "width"],
                        help="a design variable (repeatable; default eccentricity)")
    parser.add_argument("--bounds", action="append", default=[], metavar="NAME=LOW:HIGH",
                        help="bounds of a variable (defaults: e in [-1/6, 1/6], H in [0, 0.6] m, B in [0.05, 0.3] m)")
    parser.add_argument("--model", default="analytic", choices=["analytic", "grid"], help="wheel model")
    parser.add_argument("--compare-grid", type=float, default=None, metavar="STEP",
                        help="also run the paper study's grid search over e with this step, and compare")
    parser.add_argument("--max-iterations", type=int, default=50, help="the optimiser's budget of iterations")
    add_progress_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from terrasim import Problem, grid_search, io, load_scene, optimise
    from terrasim.errors import check_range

    scene = load_scene(args.scene, args.overrides)
    bounds = {}
    for text in args.bounds:
        name, _, interval = text.partition("=")
        low, _, high = interval.partition(":")
        try:
            bounds[name] = (float(low), float(high))
        except ValueError:
            raise InputError("--bounds", text, "NAME=LOW:HIGH with numbers, e.g. eccentricity=-0.1667:0.1667") from None
    problem = Problem.from_scene(scene, args.over or ["eccentricity"], bounds, args.model)
    variables, vehicle, slope = problem.variables, problem.vehicle, problem.slope
    if args.compare_grid is not None:  # before the search, not after it
        problem.check_grid_step(args.compare_grid)
    max_iterations = int(check_range("--max-iterations", args.max_iterations, low=1))
    with Progress("optimise", units="designs", show=not args.quiet) as counted:
        result = optimise(problem, max_iterations=max_iterations, progress=counted.update)
    if args.compare_grid is not None:
        grid = Problem(vehicle, problem.models, problem.layout, slope, variables, problem.bounds, dict(problem.fixed))
        result["grid_search"] = grid_search(grid, float(args.compare_grid))
    result.update(scene=scene.name, layout=scene.spec.drive.layout, slope_rad=slope, model=args.model,
                  bounds={name: list(problem.bounds[name]) for name in variables})
    args.out.mkdir(parents=True, exist_ok=True)
    io.write_json(args.out / "optimise.json", result)
    import pandas as pd

    io.write_csv(args.out / "history.csv", pd.DataFrame(result["history"]))
    _figure(args.out / "optimise.png", result, variables)
    _report(result, variables)
    if not result["converged"]:
        raise TerrasimError(f"the optimiser did not converge: {result['message']}; last design {result['design']}")
    return 0


def _report(result: dict, variables) -> None:
    from rich.console import Console

    from terrasim.cli.tables import new_table, print_table, symbol_and_unit
    from terrasim import Problem

    symbols = [symbol_and_unit(Problem.VARIABLES[name][1]) for name in variables]  # e [-], H [m], B [m]
    table = new_table(f"optimise {result['objective']}: {result['layout']} on {result['slope_rad']:.4f} rad "
                      f"({result['model']} wheels)",
                      ("method", *(f"{symbol} [{unit}]" for symbol, unit in symbols), result["objective"] + " [N]",
                       "equilibria solved [-]", "note"))
    design = result["design"]
    table.add_row("gradient (L-BFGS-B)", *(f"{design[v]:.4f}" for v in variables), f"{result['objective_N']:.2f}",
                  str(result["equilibria"]), "converged" if result["converged"] else "NOT converged (see json)")
    grid = result.get("grid_search")
    if grid:
        table.add_row(f"grid search, step {grid['step']:g}", f"{grid['eccentricity']:.4f}",
                      f"{grid['objective_N']:.2f}", str(grid["equilibria"]), f"{grid['points']} values of e")
    print_table(table)
    if result["verdict"] == "no equilibrium":
        Console(stderr=True).print("[bold]verdict: no equilibrium[/]: no design the search tried stands on this "
                                   f"slope ({result['message']})")
    elif result["verdict"] != "mobile":
        what = "holds at -20 % skid" if result["verdict"] == "cannot hold" else "climbs"
        Console(stderr=True).print(f"[bold]verdict: {result['verdict']}[/]: no design within the bounds {what} on "
                                   f"this slope; the design above is the least bad ({result['objective']} = "
                                   f"{result['objective_N']:.1f} N)")


def _figure(path: Path, result: dict, variables) -> None:
    from terrasim import io
    from terrasim.plots.style import new_figure

    fig, ax = new_figure(1, 1, size=(6.4, 4.0))
    history = result["history"]
    grid = result.get("grid_search")
    name = variables[0]
    if grid and name == "eccentricity":
        ax.plot(grid["table"]["eccentricity"], grid["table"]["objective_N"], "-", color="0.6", label="grid search")
    if history:
        xs = [row[name] for row in history]
        ys = [row["objective_N"] for row in history]
        ax.plot(xs, ys, "o", color="C1", ms=4, label="optimiser iterates")
        ax.plot([result["design"][name]], [result["objective_N"]], "*", color="C3", ms=12, label="optimum")
    ax.set_xlabel(name)
    ax.set_ylabel(result["objective"] + " [N]")
    ax.set_title(f"{result['layout']}, slope {np.degrees(result['slope_rad']):.1f} deg")
    ax.legend()
    io.save_figure(path, fig)
