"""An off-screen picture of the particles: a slice through the wheel's mid-plane, each particle coloured by its
speed, the rim drawn over it."""

from __future__ import annotations

import numpy as np

from terrasim import io
from terrasim.particles import layout as L


def draw_slice(path, position: np.ndarray, velocity: np.ndarray, wheel_row: np.ndarray, cell_size: float,
               title: str = ""):
    """Write the PNG at ``path``: particles with |y - y_wheel| < h, x along, z up, colour |v| [m/s]; the rim of
    ``wheel_row`` (a body's row, or a table of them: each cylinder's rim drawn)."""
    from matplotlib.patches import Circle

    from terrasim.plots.style import new_figure

    rows = np.atleast_2d(wheel_row)
    rows = rows[rows[:, L.BODY_SHAPE] == L.BODY_CYLINDER]
    centre = rows[0, L.BODY_CENTRE_X:L.BODY_CENTRE_X + 3]
    top = float((rows[:, L.BODY_CENTRE_X + 2] + rows[:, L.BODY_SIZE_X]).max())
    chosen = np.abs(position[:, 1] - centre[1]) < cell_size
    speed = np.sqrt((velocity[chosen].astype(float) ** 2).sum(axis=1))
    extent_x = float(position[:, 0].max() - position[:, 0].min())
    extent_z = float(max(position[:, 2].max(), top) - min(position[:, 2].min(), 0.0))
    figure, axis = new_figure(size=(10.0, max(2.5, 10.0 * extent_z / max(extent_x, 1e-9) + 1.0)))
    points = axis.scatter(position[chosen, 0], position[chosen, 2], c=speed, s=4.0, cmap="viridis",
                          vmin=0.0, vmax=max(float(np.quantile(speed, 0.99)) if speed.size else 0.0, 1e-6))
    for row in rows:
        x, z, radius = row[L.BODY_CENTRE_X], row[L.BODY_CENTRE_X + 2], row[L.BODY_SIZE_X]
        axis.add_patch(Circle((x, z), radius, fill=False, color="crimson", lw=1.5))
        axis.plot([x, x], [z, z - radius], color="crimson", lw=0.8)
    axis.set_axisbelow(True)
    axis.set_aspect("equal")
    axis.set_xlabel("x along travel [m]")
    axis.set_ylabel("z [m]")
    axis.set_title(title)
    figure.colorbar(points, ax=axis, label="particle speed |v| [m/s]", shrink=0.8)
    return io.save_figure(path, figure)
