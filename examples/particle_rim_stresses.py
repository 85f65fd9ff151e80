"""The stresses along the particle wheel's rim against Muro's wheel on the soil the sand was calibrated to: the
normal stress sigma(theta) and shear stress tau(theta) of ``terrasim particle-rig`` runs (their rim_stress.csv, the
mean over the last half of the travel) beside the analytic wheel's (eqs 10-11 on Table 1's soil, at the same load and
slip), and each model's drawbar pull split as the rim carries it: the thrust (the shear's forward part, the integral
of tau cos(theta) R B) less the resistance (the pressure's backward part, of sigma sin(theta) R B).

    python examples/particle_rim_stresses.py --runs DIR [DIR ...] [--soil front] [--out DIR]

theta is measured from the bottom, forward (the travel's side) positive.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

import terrasim
from terrasim import io


def main(run_dirs: list[Path], soil_name: str, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    runs = [_run(folder) for folder in run_dirs]
    soil = terrasim.load_soil(soil_name)
    rows = []
    for run in runs:
        for slip, rim in run["rim"].groupby("slip"):
            muro = muro_rim(soil, run["wheel"], run["load"], float(slip))
            rows.append({"run": run["label"], "slip": float(slip), **_split("particles", rim, run["wheel"]),
                         **_split("Muro", muro, run["wheel"])})
    table = pd.DataFrame(rows)
    io.write_csv(out / "rim_split.csv", table)
    print(table.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    return _figure(out / "particle_rim_stresses.png", runs, soil, soil_name)


def _run(folder: Path) -> dict:
    missing = [name for name in ("summary.json", "rim_stress.csv") if not (folder / name).is_file()]
    if missing:
        print(f"--runs {folder}: no {' or '.join(missing)} there (a terrasim particle-rig --out folder holds both)",
              file=sys.stderr)
        raise SystemExit(2)
    summary = json.loads((folder / "summary.json").read_text())
    first = summary["runs"][0]
    rim = pd.read_csv(folder / "rim_stress.csv")
    return {"label": f"{folder.name} ({first['backend']}, {1e3 * first['cell_size']:g} mm)",
            "wheel": summary["wheel"], "load": first["load"], "cell_size": first["cell_size"],
            "rim": rim, "shown": _merged(rim, summary["wheel"]["radius"], first["cell_size"])}


def _merged(rim: pd.DataFrame, radius: float, cell: float) -> pd.DataFrame:
    """For the figure: the rim's bins merged in runs of k so that each arc spans 1.5 cells or more (a bin narrower
    than the lattice alternates between catching a node plane and not); the stresses are the merged arcs' means.
    The integrals take the bins as they are."""
    parts = []
    for slip, one in rim.groupby("slip"):
        arc = radius * float(one["angle"].iloc[1] - one["angle"].iloc[0])
        k = max(1, int(np.ceil(1.5 * cell / arc)))
        group = np.arange(len(one)) // k
        parts.append(one.groupby(group).mean().assign(slip=slip))
    return pd.concat(parts, ignore_index=True)


def muro_rim(soil, wheel: dict, load: float, slip: float) -> pd.DataFrame:
    """Muro's sigma(theta), tau(theta) at ``load`` and ``slip`` (the analytic wheel of the run's radius and width)."""
    solution = terrasim.solve_wheel(soil, terrasim.Wheel(radius=wheel["radius"], width=wheel["width"]), load, slip)
    if not bool(np.all(solution.ok)):
        raise SystemExit(f"Muro's wheel has no equilibrium at slip {slip:g}: {solution.status}")
    stresses = solution.distribution(721)
    return pd.DataFrame({"angle": np.ravel(stresses.angle), "normal_stress": np.ravel(stresses.pressure),
                         "shear_stress": np.ravel(stresses.shear)})


def _split(prefix: str, rim: pd.DataFrame, wheel: dict) -> dict:
    """The rim's thrust, resistance and their difference, the pull [N], and its torque [N m]: the integrals over
    theta (the trapezoid rule on the curve's own angles; the particle bins' midpoints are equally spaced)."""
    theta = rim["angle"].to_numpy()
    sigma, tau = rim["normal_stress"].to_numpy(), rim["shear_stress"].to_numpy()
    scale = wheel["radius"] * wheel["width"]
    thrust = scale * np.trapezoid(tau * np.cos(theta), theta)
    resistance = scale * np.trapezoid(sigma * np.sin(theta), theta)
    return {f"{prefix} thrust [N]": thrust, f"{prefix} resistance [N]": resistance,
            f"{prefix} pull [N]": thrust - resistance,
            f"{prefix} torque [N m]": wheel["radius"] * scale * np.trapezoid(tau, theta),
            f"{prefix} mean tau/sigma": float(np.trapezoid(tau, theta) / max(np.trapezoid(sigma, theta), 1e-9))}


def _figure(path: Path, runs: list[dict], soil, soil_name: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    slips = sorted({float(s) for run in runs for s in run["rim"]["slip"]})
    fig, axes = plt.subplots(1, len(slips), figsize=(3.6 * len(slips), 4.6), sharey=True, squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, slip in zip(axes[0], slips):
        run0 = runs[0]
        muro = muro_rim(soil, run0["wheel"], run0["load"], slip)
        ax.plot(np.degrees(muro["angle"]), muro["normal_stress"] / 1e3, color="black", label="Muro sigma")
        ax.plot(np.degrees(muro["angle"]), muro["shear_stress"] / 1e3, color="black", ls="--", label="Muro tau")
        for k, run in enumerate(runs):
            rim = run["shown"][np.isclose(run["shown"]["slip"], slip)]
            if rim.empty:
                continue
            colour = colours[(k + 1) % len(colours)]
            ax.plot(np.degrees(rim["angle"]), rim["normal_stress"] / 1e3, color=colour, marker=".",
                    label=f"{run['label']} sigma")
            ax.plot(np.degrees(rim["angle"]), rim["shear_stress"] / 1e3, color=colour, ls="--", marker=".",
                    label=f"{run['label']} tau")
        ax.set_xlim(-40.0, 60.0)
        ax.axvline(0.0, color="grey", lw=0.5)
        ax.set_title(f"slip {slip:g}")
        ax.set_xlabel("theta from the bottom, forward + [deg]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("stress on the rim [kPa]")
    handles = {}
    for ax in axes[0]:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, handle)
    fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=min(len(handles), 4), fontsize=8)
    fig.suptitle(f"the rim's stresses: the particle wheel (last half of its travel)\nand Muro's on the {soil_name} "
                 f"soil, {runs[0]['load']:g} N, R {runs[0]['wheel']['radius']:g} m", fontsize=10)
    fig.tight_layout(rect=(0.0, 0.05 + 0.035 * ((len(handles) - 1) // 4), 1.0, 1.0))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path}")
    return path


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, nargs="+", required=True, help="terrasim particle-rig --out folders")
    parser.add_argument("--soil", default="front", help="the grid soil the sand stands for (default front)")
    parser.add_argument("--out", type=Path, default=Path("out/particle_rim_stresses"))
    arguments = parser.parse_args()
    main(arguments.runs, arguments.soil, arguments.out)
