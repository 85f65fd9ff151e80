"""A design study: the wheel width B and the centre of gravity's offset e that give the paper's vehicle the largest
tractive effort T_Dmax on a loose sandy slope, per drive layout. The landscape of T_Dmax over (e, B) on a grid,
and the gradient optimiser's path to its best design (``terrasim.optimise``, L-BFGS-B on the vehicle's
sensitivities) over it.

    python examples/design_study.py [--out DIR] [--small] [--slope-deg 10]
"""

import argparse
from pathlib import Path

import numpy as np

import terrasim

LAYOUTS = ("4wd", "rwd", "fwd")


def main(out: Path, small: bool = False, slope_deg: float = 10.0) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    studies = [design_study(layout, slope_deg, small) for layout in (LAYOUTS[:1] if small else LAYOUTS)]
    return _figure(out / "design_study.png", studies, slope_deg)


def design_study(layout: str, slope_deg: float = 10.0, small: bool = False) -> dict:
    """T_Dmax [N] over a grid of e [-] and B [m] (NaN where the vehicle has no equilibrium), and the optimiser's
    result (its best design, T_Dmax there, its iterates) for one layout on one slope."""
    scene = terrasim.load_scene(f"muro1997-{layout}", [f"terrain.slope={float(np.radians(slope_deg))}"])
    problem = terrasim.Problem.from_scene(scene, over=("eccentricity", "width"))
    count = 4 if small else 9
    eccentricities = np.linspace(*problem.bounds["eccentricity"], count)
    widths = np.linspace(*problem.bounds["width"], count)
    landscape = np.full((count, count), np.nan)
    for i, width in enumerate(widths):
        for j, eccentricity in enumerate(eccentricities):
            value, _, status, _, _ = problem.objective(problem.design([eccentricity, width]))
            landscape[i, j] = value if status == "ok" else np.nan
    best = terrasim.optimise(problem, max_iterations=20 if small else 50)
    return {"layout": layout, "eccentricity": eccentricities, "width": widths, "T_Dmax": landscape,
            "optimum": best}


def _figure(path: Path, studies, slope_deg: float) -> Path:
    from terrasim import io
    from terrasim.plots.style import new_figure

    fig, axes = new_figure(1, len(studies), size=(4.6 * len(studies), 4.0), squeeze=False, sharey=True)
    for ax, study in zip(axes[0], studies):
        levels = np.linspace(np.nanmin(study["T_Dmax"]), np.nanmax(study["T_Dmax"]), 12)
        shading = ax.contourf(study["eccentricity"], 1e3 * study["width"], study["T_Dmax"], levels=levels,
                              cmap="viridis")
        fig.colorbar(shading, ax=ax, label="T_Dmax [N]")
        best = study["optimum"]
        path_e = [row["eccentricity"] for row in best["history"]]
        path_b = [1e3 * row["width"] for row in best["history"]]
        ax.plot(path_e, path_b, "o-", color="white", ms=3, lw=1, label="optimiser iterates")
        ax.plot([best["design"]["eccentricity"]], [1e3 * best["design"]["width"]], "*", color="C3", ms=14,
                label=f"best: e {best['design']['eccentricity']:+.3f}, B {1e3 * best['design']['width']:.0f} mm, "
                      f"{best['objective_N']:.0f} N")
        ax.set_title(f"{study['layout'].upper()} on {slope_deg:g} deg of loose sand: {best['verdict']}")
        ax.set_xlabel("eccentricity e [-] (> 0: centre of gravity to the rear)")
        ax.legend(loc="lower left", fontsize=7)
    axes[0][0].set_ylabel("wheel width B [mm]")
    return io.save_figure(path, fig, dpi=120)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("design-study"))
    parser.add_argument("--small", action="store_true", help="one layout on a 4 x 4 grid (the test suite's size)")
    parser.add_argument("--slope-deg", type=float, default=10.0, help="the slope [deg]")
    options = parser.parse_args()
    print(main(options.out, options.small, options.slope_deg))
