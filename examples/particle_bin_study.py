"""The particle wheel's spread: ``terrasim particle-rig`` runs of one slip grouped by lattice and bin (seeds and whole
or half bins in one group), each run's last-half sinkage, drawbar pull and torque, the groups' means and ranges, and a
figure: each run's sinkage along its travel (left) and its last-half pull against its sinkage (right).

    python examples/particle_bin_study.py --runs DIR [DIR ...] [--slip 0.2] [--out DIR]

On examples/data/calibrated_particles/bin_study (docs/model.md §10.5) it shows the 5 mm wheel in the 0.3 m wide bins
settling into one of two states from 0.04-0.06 m of travel, whichever the bin's length and depth, the 0.2 m wide bins
(the frictionless side walls 0.05 m from the tyre) sinking it deeper, the 2.5 mm wheel within 5 % of the 5 mm wheels
of its bin, and the 1 cm wheel still sinking at the end of every run.
"""

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

from terrasim import io

MEANS = ("sinkage", "drawbar_pull", "torque")
# a lattice's cell [mm] -> its line, filled marker, marker edge (None: the bin's colour) and line width in the figure
LATTICE_STYLE = {2.5: ("-.", True, "k", 1.8), 5.0: ("-", True, None, 1.0), 10.0: (":", False, None, 1.0)}
OTHER_LATTICE = ("--", False, "k", 1.0)  # any other cell: dashed, open, black edge
LINE_NAMES = {"-.": "dash-dot", "-": "solid", ":": "dotted", "--": "dashed"}


def main(run_dirs: list[Path], slip: float, out: Path) -> Path:
    runs = [_run(folder, slip) for folder in run_dirs]
    out.mkdir(parents=True, exist_ok=True)
    table = pd.DataFrame([{key: value for key, value in run.items() if key != "drive"} for run in runs])
    io.write_csv(out / "runs.csv", table)
    print(table.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    groups = group_ranges(table)
    io.write_csv(out / "groups.csv", groups)
    print(groups.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    return _figure(out / "particle_bin_study.png", runs, slip)


def _run(folder: Path, slip: float) -> dict:
    """One run's settings (lattice, bin, half, seed, backend), its last-half means at ``slip`` and its drive rows;
    exit 2 naming the folder where it holds no such run."""
    paths = {name: folder / name for name in ("summary.json", "steady.csv", "particle_rig.csv")}
    if not all(path.is_file() for path in paths.values()):
        print(f"--runs {folder}: no summary.json, steady.csv and particle_rig.csv there (a terrasim particle-rig --out "
              "folder holds them)", file=sys.stderr)
        raise SystemExit(2)
    summary = json.loads(paths["summary.json"].read_text())
    steady, rows = pd.read_csv(paths["steady.csv"]), pd.read_csv(paths["particle_rig.csv"])
    chosen = steady[(steady["slip"] - slip).abs() < 1e-9]
    if chosen.empty:
        print(f"--slip {slip:g}: {folder} ran slips {sorted(set(steady['slip']))}", file=sys.stderr)
        raise SystemExit(2)
    rig = summary.get("rig")
    if not isinstance(rig, dict):
        print(f"--runs {folder}: its summary.json records no rig settings (made before 321a54b): the lattice and the "
              "bin are not known from it", file=sys.stderr)
        raise SystemExit(2)
    drive = rows[(rows["phase"] == "drive") & ((rows["slip"] - slip).abs() < 1e-9)]
    return {"run": folder.name, "backend": rig["backend"], "cell_mm": 1e3 * rig["cell_size"],
            "bin": "x".join(f"{v:g}" for v in rig["bin"]), "half": bool(rig.get("half", False)),
            "seed": int(rig.get("seed", 0)),  # folders from before --seed ran seed 0
            **{name: float(chosen[name].iloc[0]) for name in MEANS}, "drive": drive}


def group_ranges(table: pd.DataFrame) -> pd.DataFrame:
    """Per lattice and bin: the runs, and the mean, least and largest of each last-half mean."""
    rows = []
    for (cell, bin_size), group in table.groupby(["cell_mm", "bin"], sort=True):
        row = {"cell_mm": cell, "bin": bin_size, "runs": len(group)}
        for name in MEANS:
            row.update({f"{name}_mean": group[name].mean(), f"{name}_min": group[name].min(),
                        f"{name}_max": group[name].max()})
        rows.append(row)
    return pd.DataFrame(rows)


def _figure(path: Path, runs: list[dict], slip: float) -> Path:
    from terrasim.plots.style import new_figure

    fig, (along, scatter) = new_figure(1, 2, size=(12.5, 4.4))
    bins = sorted({run["bin"] for run in runs})
    markers = {bin_size: "osD^v<>pXh*P"[k % 12] for k, bin_size in enumerate(bins)}
    for run in runs:
        colour = f"C{bins.index(run['bin'])}"
        line, fill, edge, width = LATTICE_STYLE.get(run["cell_mm"], OTHER_LATTICE)
        along.plot(run["drive"]["travel"], 1e3 * run["drive"]["sinkage"], line, color=colour, lw=width)
        scatter.plot(1e3 * run["sinkage"], run["drawbar_pull"], markers[run["bin"]], color=colour,
                     mfc=colour if fill else "none", mec=edge or colour, ms=7)
    for bin_size in bins:
        scatter.plot([], [], markers[bin_size], color=f"C{bins.index(bin_size)}", label=f"bin {bin_size} m")
    for cell in sorted({run["cell_mm"] for run in runs}):
        line, fill, edge, _ = LATTICE_STYLE.get(cell, OTHER_LATTICE)
        scatter.plot([], [], "o", color="0.6", mfc="0.6" if fill else "none", mec=edge or "0.6",
                     label=f"{cell:g} mm ({LINE_NAMES[line]} lines)")
    along.set_xlabel("travel [m]")
    along.set_ylabel("sinkage [mm]")
    along.set_title("each run's sinkage along its travel", fontsize=9)
    scatter.set_xlabel("last-half sinkage [mm]")
    scatter.set_ylabel("last-half drawbar pull [N]")
    scatter.set_title("each run's last half (seeds, whole and half bins)", fontsize=9)
    scatter.legend(fontsize=7)
    fig.suptitle(f"the particle wheel at slip {slip:g}: {len(runs)} runs", fontsize=10)
    return io.save_figure(path, fig, dpi=120)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, nargs="+", required=True,
                        help="terrasim particle-rig output folders (summary.json, steady.csv, particle_rig.csv)")
    parser.add_argument("--slip", type=float, default=0.2, help="the slip whose rows are taken")
    parser.add_argument("--out", type=Path, default=Path("particle-bin-study"))
    options = parser.parse_args()
    print(main(options.runs, options.slip, options.out))
