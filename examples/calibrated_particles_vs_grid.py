"""The calibrated particle wheel against the grid wheel: the steady sinkage, drawbar pull and torque of one or more
``terrasim particle-rig`` runs (folders with steady.csv and summary.json, a run on a GPU for instance) beside the
grid's single-wheel rig on the soil the sand was calibrated to (``terrasim calibrate --particles front``), run here
at the same load on a curve of slips; the differences against issue 39's bounds (sinkage within 20 %, drawbar pull
within 0.05 W, torque within 15 %) in a table and a figure, the bounds drawn as a band about the grid's curve.

    python examples/calibrated_particles_vs_grid.py --particles DIR [DIR ...] [--soil front] [--out DIR]

The runs of docs/model.md §10.3 (Warp on an H100, Taichi on an H200; 1 cm and 5 mm cells) are in
examples/data/calibrated_particles.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

import terrasim
from terrasim import io

BOUNDS = {"sinkage": 0.20, "drawbar_pull": 0.05, "torque": 0.15}  # relative, of W, relative
GRID_CELL = 0.005  # m
GRID_DISTANCE = 0.3  # m


def main(particle_dirs: list[Path], soil_name: str, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    runs = [_particle_run(folder) for folder in particle_dirs]
    loads = {run["load"] for run in runs}
    if len(loads) != 1:
        print(f"--particles: the runs carry different loads {sorted(loads)} N: compare one load at a time",
              file=sys.stderr)
        raise SystemExit(2)
    load = loads.pop()
    slips = sorted({float(s) for run in runs for s in run["steady"]["slip"]})
    curve = np.union1d(np.round(np.linspace(-0.3, 0.45, 16), 3), slips)
    grid = grid_rig(terrasim.load_soil(soil_name), load, curve)
    table = compare(runs, grid, load)
    io.write_csv(out / "comparison.csv", table)
    print(table.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    return _figure(out / "calibrated_particles_vs_grid.png", runs, grid, load, soil_name)


def _particle_run(folder: Path) -> dict:
    missing = [name for name in ("summary.json", "steady.csv") if not (folder / name).is_file()]
    if missing:
        print(f"--particles {folder}: no {' or '.join(missing)} there (a terrasim particle-rig --out folder holds "
              "both)", file=sys.stderr)
        raise SystemExit(2)
    summary = json.loads((folder / "summary.json").read_text())
    first = summary["runs"][0]
    return {"label": f"{first['backend']} {first['device']}, {1e3 * first['cell_size']:g} mm",
            "cell_size": first["cell_size"], "load": first["load"], "cohesion": summary["material"]["cohesion"],
            "steady": pd.read_csv(folder / "steady.csv")}


def grid_rig(soil, load: float, slips) -> pd.DataFrame:
    """The grid wheel's steady sinkage [m], drawbar pull [N] and torque [N m] at ``slips``."""
    wheel = terrasim.load_vehicle().front_wheel
    rig = terrasim.run_wheel_rig(terrasim.get_backend("warp", "cpu"), soil, wheel, load, np.asarray(slips),
                                 GRID_CELL, distance=GRID_DISTANCE)
    steady = rig.steady.sort_values("slip")
    return pd.DataFrame({"slip": steady["slip"].to_numpy(), "sinkage": steady["sinkage_mean"].to_numpy(),
                         "drawbar_pull": steady["effective_force_mean"].to_numpy(),
                         "torque": steady["torque_mean"].to_numpy()})


def compare(runs: list[dict], grid: pd.DataFrame, load: float) -> pd.DataFrame:
    """Each particle point against the grid at its slip: the relative differences (pull's of W) and the bounds."""
    at = grid.set_index("slip")
    rows = []
    for run in runs:
        for _, point in run["steady"].iterrows():
            g = at.loc[float(point["slip"])]
            sinkage = point["sinkage"] / g["sinkage"] - 1.0
            pull = (point["drawbar_pull"] - g["drawbar_pull"]) / load
            torque = point["torque"] / g["torque"] - 1.0
            rows.append({"run": run["label"], "slip": point["slip"],
                         "sinkage_mm": 1e3 * point["sinkage"], "grid_sinkage_mm": 1e3 * g["sinkage"],
                         "sinkage_diff": sinkage, "pull_N": point["drawbar_pull"],
                         "grid_pull_N": g["drawbar_pull"], "pull_diff_W": pull, "torque_Nm": point["torque"],
                         "grid_torque_Nm": g["torque"], "torque_diff": torque,
                         "within": ",".join(name for name, value in (("sinkage", sinkage), ("drawbar_pull", pull),
                                                                    ("torque", torque))
                                            if abs(value) <= BOUNDS[name]) or "none"})
    return pd.DataFrame(rows)


def _figure(path: Path, runs: list[dict], grid: pd.DataFrame, load: float, soil_name: str) -> Path:
    from terrasim.plots.style import new_figure

    fig, axes = new_figure(1, 3, size=(13.0, 3.9))
    panels = (("sinkage", "sinkage [mm]", 1e3), ("drawbar_pull", "drawbar pull [N]", 1.0),
              ("torque", "torque [N m]", 1.0))
    for ax, (name, label, scale) in zip(axes, panels):
        values = scale * grid[name].to_numpy()
        band = scale * BOUNDS[name] * load if name == "drawbar_pull" else BOUNDS[name] * np.abs(values)
        ax.fill_between(grid["slip"], values - band, values + band, color="C0", alpha=0.15, lw=0,
                        label="the bound about the grid")
        ax.plot(grid["slip"], values, "-", color="C0", label=f"grid wheel, {soil_name} (Muro's law)")
        for k, run in enumerate(runs):
            steady = run["steady"].sort_values("slip")
            ax.plot(steady["slip"], scale * steady[name], ["o", "s", "^", "D", "v"][k % 5], color=f"C{k + 1}",
                    mfc="none" if k % 2 else None, label=f"particles, {run['label']}")
        ax.axvline(0.0, color="0.6", lw=0.6)
        ax.set_xlabel("slip (skid < 0) [-]")
        ax.set_ylabel(label)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"the paper's wheel at {load:g} N: the MPM sand calibrated to {soil_name}'s plates "
                 f"(c {runs[0]['cohesion'] / 1e3:.3g} kPa) against the grid wheel", fontsize=10)
    return io.save_figure(path, fig, dpi=120)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=Path, nargs="+", required=True,
                        help="terrasim particle-rig output folders (steady.csv, summary.json)")
    parser.add_argument("--soil", default="front", help="the grid's soil: the one the sand was calibrated to")
    parser.add_argument("--out", type=Path, default=Path("calibrated-particles-vs-grid"))
    options = parser.parse_args()
    print(main(options.particles, options.soil, options.out))
