"""The particle wheel along its travel: sinkage, drawbar pull and torque of ``terrasim particle-rig`` runs (their
particle_rig.csv rows, one slip) against the distance driven, one line a run, and a table of each run's means over
two windows of travel: where a run is steady, and whether lattices agree on the same window.

    python examples/particle_rig_travel.py --runs DIR [DIR ...] [--slip 0.2] [--windows 0.03-0.07,0.2-0.35]
                                           [--out DIR]

On the runs of docs/model.md §10.5 (examples/data/calibrated_particles: 2 cm, 1 cm and 5 mm at slip 0.2) it shows the
coarse lattices digging in after about 0.08 m of travel, where the 5 mm lattice does not.
"""

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

from terrasim import io

PANELS = (("sinkage", "sinkage [mm]", 1e3), ("drawbar_pull", "drawbar pull [N]", 1.0), ("torque", "torque [N m]", 1.0))


def main(run_dirs: list[Path], slip: float, windows: list[tuple[float, float]], out: Path) -> Path:
    runs = [_drive(folder, slip) for folder in run_dirs]
    out.mkdir(parents=True, exist_ok=True)
    table = window_means(runs, windows)
    io.write_csv(out / "windows.csv", table)
    print(table.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    return _figure(out / "particle_rig_travel.png", runs, slip, windows)


def _drive(folder: Path, slip: float) -> dict:
    """A run's drive rows at ``slip`` and its label; exit 2 naming the folder where it holds none."""
    rows_path, summary_path = folder / "particle_rig.csv", folder / "summary.json"
    if not rows_path.is_file() or not summary_path.is_file():
        print(f"--runs {folder}: no particle_rig.csv and summary.json there (a terrasim particle-rig --out folder "
              "holds both)", file=sys.stderr)
        raise SystemExit(2)
    rows = pd.read_csv(rows_path)
    drive = rows[(rows["phase"] == "drive") & ((rows["slip"] - slip).abs() < 1e-9)]
    if drive.empty:
        print(f"--slip {slip:g}: {folder} ran slips {sorted(set(rows['slip']))}", file=sys.stderr)
        raise SystemExit(2)
    first = json.loads(summary_path.read_text())["runs"][0]
    return {"label": f"{folder.name} ({first['backend']}, {1e3 * first['cell_size']:g} mm)", "drive": drive}


def window_means(runs: list[dict], windows: list[tuple[float, float]]) -> pd.DataFrame:
    """Each run's mean sinkage [m], drawbar pull [N] and torque [N m] over each window of travel [m] it reached."""
    rows = []
    for run in runs:
        drive = run["drive"]
        for low, high in windows:
            inside = drive[(drive["travel"] >= low) & (drive["travel"] < high)]
            if len(inside):
                rows.append({"run": run["label"], "from_m": low, "to_m": high, "rows": len(inside),
                             **{name: inside[name].mean() for name, _, _ in PANELS}})
    return pd.DataFrame(rows)


def _figure(path: Path, runs: list[dict], slip: float, windows) -> Path:
    from terrasim.plots.style import new_figure

    fig, axes = new_figure(1, 3, size=(13.0, 3.9))
    for ax, (name, label, scale) in zip(axes, PANELS):
        for low, high in windows:
            ax.axvspan(low, high, color="0.9", lw=0)
        for k, run in enumerate(runs):
            ax.plot(run["drive"]["travel"], scale * run["drive"][name], "-", color=f"C{k}", lw=1.2,
                    label=run["label"])
        ax.set_xlabel("travel [m]")
        ax.set_ylabel(label)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"the particle wheel along its travel at slip {slip:g} (shaded: the windows of the table)",
                 fontsize=10)
    return io.save_figure(path, fig, dpi=120)


def _windows(text: str) -> list[tuple[float, float]]:
    try:
        windows = [tuple(float(v) for v in part.split("-")) for part in text.split(",")]
    except ValueError:
        windows = []
    if not windows or any(len(w) != 2 or not 0.0 <= w[0] < w[1] for w in windows):
        print(f"--windows {text!r}: accepted comma-separated FROM-TO travels [m], 0 <= FROM < TO, e.g. 0.03-0.07",
              file=sys.stderr)
        raise SystemExit(2)
    return windows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, nargs="+", required=True,
                        help="terrasim particle-rig output folders (particle_rig.csv, summary.json)")
    parser.add_argument("--slip", type=float, default=0.2, help="the slip whose rows are drawn")
    parser.add_argument("--windows", default="0.03-0.07,0.2-0.35", help="travel windows of the table [m]")
    parser.add_argument("--out", type=Path, default=Path("particle-rig-travel"))
    options = parser.parse_args()
    print(main(options.runs, options.slip, _windows(options.windows), options.out))
