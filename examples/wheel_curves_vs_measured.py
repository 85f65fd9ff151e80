"""The paper's wheel on Table 1's front soil beside a measured curve, and the soil fitted to that curve.

The "measured" curve here is a stand-in: the analytic wheel on a softer sand (k_phi 20 % lower, shear rate a 30 %
lower) with 2 % noise, written to a CSV as a bevameter or single-wheel tester would give it. Replace
``measured.csv`` with your own (columns: slip, load [N], width [m], radius [m], and any of sinkage [m],
effective_force [N], torque [N m]).

    python examples/wheel_curves_vs_measured.py [--out DIR] [--small]
"""

import argparse
import dataclasses
from pathlib import Path

import numpy as np

import terrasim


def main(out: Path, small: bool = False) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    paper_soil = terrasim.load_soil("front")
    wheel = terrasim.load_vehicle().front_wheel
    slips = np.linspace(0.02, 0.4, 8 if small else 20)

    from terrasim.design.identify import synthetic_curves  # the stand-in measurement

    softer = dataclasses.replace(paper_soil, k_phi=0.8 * paper_soil.k_phi, shear_rate=0.7 * paper_soil.shear_rate)
    synthetic_curves(softer, slips=np.round(slips[::2], 3), noise=0.02).to_csv(out / "measured.csv", index=False)

    curves = terrasim.read_curves(out / "measured.csv")
    fit = terrasim.identify(curves, paper_soil, parameters=("k_phi", "shear_rate"),
                            max_evaluations=20 if small else 200)
    fitted = fit["soil"]

    paper = terrasim.solve_wheel(paper_soil, wheel, 1470.0, slips)
    model = terrasim.solve_wheel(fitted, wheel, 1470.0, slips)
    return _figure(out / "wheel_curves_vs_measured.png", slips, paper, model, curves.table, fit)


def _figure(path: Path, slips, paper, model, measured, fit) -> Path:
    from terrasim import io
    from terrasim.plots.style import new_figure

    fig, axes = new_figure(1, 2, size=(10, 3.8))
    for ax, name, label, scale in ((axes[0], "effective_force", "drawbar pull T (N)", 1.0),
                                   (axes[1], "sinkage", "sinkage (mm)", 1e3)):
        ax.plot(slips, scale * getattr(paper, name), label="Table 1's front soil (the paper)")
        ax.plot(slips, scale * getattr(model, name), "--", label="fitted to the measurement")
        ax.plot(measured["slip"], scale * measured[name].astype(float), "o", label="measured")
        ax.set_xlabel("slip i")
        ax.set_ylabel(label)
    axes[0].legend(fontsize=8)
    text = ", ".join(f"{name} {getattr(fit['soil'], name):.4g} (start {getattr(fit['start'], name):.4g})"
                     for name in fit["parameters"])
    fig.suptitle(f"R 0.15 m, B 0.10 m, W 1470 N; fitted: {text}", fontsize=9)
    return io.save_figure(path, fig, dpi=110)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("example-output"))
    parser.add_argument("--small", action="store_true", help="fewer slips and fit evaluations (the test suite's)")
    arguments = parser.parse_args()
    print("wrote", main(arguments.out, arguments.small))
