"""A trafficability map from batched traverses: the paper's three drive layouts on slopes of loose sand, every
(layout, slope) a world of one batch stepping together; which vehicles climb, and their mean tractive effort T_D.

    python examples/trafficability_map.py [--out DIR] [--small] [--device cuda:0]
"""

import argparse
from pathlib import Path

import numpy as np

import terrasim

LAYOUTS = ("4wd", "rwd", "fwd")


def main(out: Path, small: bool = False, device: str = "cpu") -> Path:
    out.mkdir(parents=True, exist_ok=True)
    slopes_deg, effort, climbs, distance = trafficability(small, device)
    return _figure(out / "trafficability_map.png", slopes_deg, effort, climbs, distance)


def trafficability(small: bool = False, device: str = "cpu"):
    """The slopes [deg], each (layout, slope)'s mean T_D [N] and whether it climbed, and the distance [m]."""
    slopes_deg = np.array([0.0, 3.0, 6.0] if small else [0.0, 2.0, 4.0, 6.0, 8.0, 10.0])
    distance = 0.2 if small else 1.0
    worlds = [(layout, slope) for layout in LAYOUTS for slope in slopes_deg]
    scenes = [terrasim.load_scene(f"muro1997-{layout}", [f"run.distance={distance}",
                                                          f"terrain.slope={np.radians(slope)}",
                                                          "run.stop_when_immobilised=true", "run.frame_every=100000"])
              for layout, slope in worlds]
    results = terrasim.run_batch(scenes, terrasim.get_backend("warp", device), frames_for=())
    effort = np.full((len(LAYOUTS), len(slopes_deg)), np.nan)
    climbs = np.zeros_like(effort, dtype=bool)
    for (layout, slope), result in zip(worlds, results):
        row, column = LAYOUTS.index(layout), list(slopes_deg).index(slope)
        effort[row, column] = float(np.nanmean(result.timeseries["effective_effort_N"]))
        climbs[row, column] = result.status == "complete"
    return slopes_deg, effort, climbs, distance


def _figure(path: Path, slopes_deg, effort, climbs, distance) -> Path:
    from terrasim import io
    from terrasim.plots.style import new_figure

    fig, ax = new_figure(size=(7, 3.2))
    ax.grid(False)  # a heat map: its cells, not grid lines
    limit = np.nanmax(np.abs(effort))
    image = ax.imshow(effort, cmap="RdYlGn", vmin=-limit, vmax=limit, aspect="auto")
    for (row, column), value in np.ndenumerate(effort):
        ax.text(column, row, f"{value:.0f} N\n{'climbs' if climbs[row, column] else 'stuck'}", ha="center",
                va="center", fontsize=8)
    ax.set_xticks(range(len(slopes_deg)), [f"{s:g}" for s in slopes_deg])
    ax.set_yticks(range(len(LAYOUTS)), [layout.upper() for layout in LAYOUTS])
    ax.set_xlabel("slope (deg)")
    fig.colorbar(image, label="mean tractive effort T_D (N)")
    ax.set_title(f"the paper's vehicle on loose sand, {distance:g} m each (batched traverses)", fontsize=9)
    return io.save_figure(path, fig, dpi=110)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("example-output"))
    parser.add_argument("--small", action="store_true", help="three slopes, 0.2 m (the test suite's size)")
    parser.add_argument("--device", default="cpu", help="cpu or cuda:0")
    arguments = parser.parse_args()
    print("wrote", main(arguments.out, arguments.small, arguments.device))
