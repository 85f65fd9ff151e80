"""Top views of a per-cell field with OpenCV, off-screen: the field through a perceptually uniform colormap, a colour
bar with its unit, a scale bar in cm, the wheel footprints and the vehicle, and a title with the scene and time.

x (travel) runs left to right, y bottom to top. The colour range is passed in, so every frame of a run (and runs set
side by side) share one scale.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

FONT = cv2.FONT_HERSHEY_SIMPLEX
WHITE, BLACK, GREY = (255, 255, 255), (0, 0, 0), (128, 128, 128)
MARGIN_TOP, MARGIN_BOTTOM, MARGIN_LEFT, BAR_WIDTH, BAR_LABELS = 44, 56, 16, 22, 110


@dataclasses.dataclass(frozen=True)
class Footprint:
    """A wheel's contact on the terrain: x from ``back`` to ``front``, y centred at ``y`` over ``width`` [m]."""

    back: float
    front: float
    y: float
    width: float


def colourise(values: np.ndarray, vmin: float, vmax: float, cmap: int, scale: int) -> np.ndarray:
    """Values (ny, nx) -> BGR image (ny*scale, nx*scale), y upwards; NaN cells grey."""
    fraction = np.clip((values - vmin) / (vmax - vmin), 0.0, 1.0)
    image = cv2.applyColorMap(np.nan_to_num(255.0 * fraction).astype(np.uint8), cmap)
    image[~np.isfinite(values)] = GREY
    image = np.flipud(image)
    return cv2.resize(image, (values.shape[1] * scale, values.shape[0] * scale), interpolation=cv2.INTER_NEAREST)


def _nice(length: float) -> float:
    """A round length (1, 2 or 5 x 10^k) no longer than ``length``."""
    power = 10.0 ** np.floor(np.log10(length))
    for factor in (5.0, 2.0, 1.0):
        if factor * power <= length:
            return factor * power
    return power


def top_view(values: np.ndarray, *, cell_size: float, vmin: float, vmax: float, cmap: int, scale: int, title: str,
             unit: str, footprints=(), axles=()) -> np.ndarray:
    """One picture (BGR uint8). ``footprints``: ``Footprint`` rectangles; ``axles``: (x, y) points joined by a line
    (the vehicle's axle line)."""
    heat = colourise(values, vmin, vmax, cmap, scale)
    map_h, map_w = heat.shape[:2]
    bar_h = max(map_h, 160)
    height = MARGIN_TOP + bar_h + MARGIN_BOTTOM
    width = MARGIN_LEFT + map_w + 16 + BAR_WIDTH + BAR_LABELS
    canvas = np.full((height, width, 3), 255, np.uint8)
    top = MARGIN_TOP + (bar_h - map_h) // 2
    canvas[top:top + map_h, MARGIN_LEFT:MARGIN_LEFT + map_w] = heat
    pixels_per_metre = scale / cell_size

    def to_pixel(x, y):
        return (int(round(MARGIN_LEFT + x * pixels_per_metre)), int(round(top + map_h - y * pixels_per_metre)))

    for foot in footprints:
        cv2.rectangle(canvas, to_pixel(foot.back, foot.y + 0.5 * foot.width), to_pixel(foot.front, foot.y - 0.5 * foot.width),
                      WHITE, 1, cv2.LINE_AA)
    if len(axles) >= 2:
        cv2.line(canvas, to_pixel(*axles[0]), to_pixel(*axles[-1]), WHITE, 1, cv2.LINE_AA)
    for axle in axles:
        cv2.circle(canvas, to_pixel(*axle), max(2, scale), BLACK, -1, cv2.LINE_AA)
        cv2.circle(canvas, to_pixel(*axle), max(2, scale), WHITE, 1, cv2.LINE_AA)

    cv2.putText(canvas, title, (MARGIN_LEFT, 28), FONT, 0.55, BLACK, 1, cv2.LINE_AA)
    draw_colour_bar(canvas, MARGIN_LEFT + map_w + 16, MARGIN_TOP, bar_h, vmin, vmax, cmap, unit)
    _scale_bar(canvas, MARGIN_LEFT, MARGIN_TOP + bar_h + 22, pixels_per_metre, map_w)
    return canvas


def draw_colour_bar(canvas, left, top, height, vmin, vmax, cmap, unit):
    """A vertical colour bar of ``cmap`` from ``vmin`` (bottom) to ``vmax``, round ticks and ``unit`` over it."""
    ramp = np.linspace(255, 0, height).astype(np.uint8)[:, None]
    bar = cv2.applyColorMap(np.repeat(ramp, BAR_WIDTH, axis=1), cmap)
    canvas[top:top + height, left:left + BAR_WIDTH] = bar
    cv2.rectangle(canvas, (left, top), (left + BAR_WIDTH - 1, top + height - 1), BLACK, 1)
    for value, label in colour_bar_ticks(vmin, vmax):
        y = int(round(top + (1.0 - (value - vmin) / (vmax - vmin)) * (height - 1)))
        cv2.line(canvas, (left + BAR_WIDTH, y), (left + BAR_WIDTH + 4, y), BLACK, 1)
        cv2.putText(canvas, label, (left + BAR_WIDTH + 7, y + 4), FONT, 0.4, BLACK, 1, cv2.LINE_AA)
    cv2.putText(canvas, unit, (left, top - 8), FONT, 0.45, BLACK, 1, cv2.LINE_AA)


def colour_bar_ticks(vmin: float, vmax: float) -> list[tuple[float, str]]:
    """(value, label) of round ticks inside [vmin, vmax]: Matplotlib's MaxNLocator (1, 2, 2.5 or 5 x 10^k apart),
    one precision for all (0.0, 2.5, 5.0), and zero written without a sign (a range from -0.04 mm gave "-0.0")."""
    from matplotlib.ticker import MaxNLocator

    slack = 1e-9 * (vmax - vmin)
    for bins in range(5, 11):  # more bins only where a narrow range holds fewer than three ticks
        ticks = MaxNLocator(nbins=bins, steps=[1, 2, 2.5, 5, 10]).tick_values(vmin, vmax)
        ticks = ticks[(ticks >= vmin - slack) & (ticks <= vmax + slack)]
        if len(ticks) >= 3:
            break
    if len(ticks) < 2:  # a range too narrow for two round numbers: its ends
        return [(float(value), f"{value:.3g}") for value in (vmin, vmax)]
    step = float(np.min(np.diff(ticks)))
    decimals = next(d for d in range(10) if abs(step * 10**d - round(step * 10**d)) < 1e-6 * step * 10**d)
    labels = [f"{value:.{decimals}f}" for value in ticks]
    return [(float(value), f"{0.0:.{decimals}f}" if float(label) == 0.0 else label)
            for value, label in zip(ticks, labels)]


def _scale_bar(canvas, left, y, pixels_per_metre, map_width):
    length = _nice(0.25 * map_width / pixels_per_metre)
    pixels = int(round(length * pixels_per_metre))
    cv2.rectangle(canvas, (left, y - 4), (left + pixels, y + 4), BLACK, -1)
    label = f"{100 * length:g} cm"
    cv2.putText(canvas, label, (left + pixels + 8, y + 5), FONT, 0.45, BLACK, 1, cv2.LINE_AA)


def even(image: np.ndarray) -> np.ndarray:
    """Pad to even width and height (video codecs prefer them)."""
    h, w = image.shape[:2]
    return cv2.copyMakeBorder(image, 0, h % 2, 0, w % 2, cv2.BORDER_CONSTANT, value=WHITE)


def write_png(path, image: np.ndarray) -> None:
    from terrasim import io

    io.write_atomic(path, lambda temporary: _imwrite(temporary, image))


def _imwrite(temporary, image):
    ok, data = cv2.imencode(".png", image)
    if not ok:
        raise RuntimeError("PNG encoding failed")
    temporary.write_bytes(data.tobytes())
