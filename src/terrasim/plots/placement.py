"""Where things go on a plot, from its data: axis limits that hold every value, and labels set where they cover no
curve. Matplotlib's autoscaling does the first only without a preferred range, and has no free-space text placement."""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import MaxNLocator

MARGIN = 0.03  # of the span, between the outermost value and the frame, so a curve does not run on the frame
LABEL_PAD = 2.0  # pixels kept clear round a label


def limits_holding(values, preferred) -> tuple[float, float]:
    """``preferred`` (low, high), widened where the finite ``values`` pass it, to the next round tick (MaxNLocator's
    1, 2, 2.5, 5 x 10^k steps) beyond them plus a margin: the paper's range where the data fit it, never clipped."""
    low, high = float(min(preferred)), float(max(preferred))
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    if not values.size:
        return low, high
    margin = MARGIN * (max(high, values.max()) - min(low, values.min()))
    want_low = values.min() - margin if values.min() < low else low
    want_high = values.max() + margin if values.max() > high else high
    ticks = MaxNLocator(nbins=8, steps=[1, 2, 2.5, 5, 10]).tick_values(want_low, want_high)
    new_low = low if want_low == low else float(ticks[ticks <= want_low].max())
    new_high = high if want_high == high else float(ticks[ticks >= want_high].min())
    return new_low, new_high


def data_lines(axis):
    """The lines of values: drawn in data coordinates (not a reference line as axhline, which spans the axes)."""
    return [line for line in axis.lines if line.get_transform() == axis.transData and line.get_visible()]


def data_pixels(axis) -> np.ndarray:
    """(n, 2) window pixels the data lines cover inside the axes: their points and their segments every pixel."""
    samples = [np.empty((0, 2))]
    for line in data_lines(axis):
        points = axis.transData.transform(np.column_stack([np.asarray(line.get_xdata(), float),
                                                           np.asarray(line.get_ydata(), float)]))
        finite = np.all(np.isfinite(points), axis=1)
        samples.append(points[finite])
        if line.get_linestyle() not in ("None", "", " "):
            for start, end in zip(points[:-1][finite[:-1] & finite[1:]], points[1:][finite[:-1] & finite[1:]]):
                count = int(np.ceil(np.hypot(*(end - start)))) + 2
                samples.append(start + np.linspace(0.0, 1.0, count)[:, None] * (end - start))
    pixels = np.concatenate(samples)
    box = axis.get_window_extent()
    inside = (pixels[:, 0] >= box.x0) & (pixels[:, 0] <= box.x1) & (pixels[:, 1] >= box.y0) & (pixels[:, 1] <= box.y1)
    return pixels[inside]


def _count_in(pixels, box) -> int:
    return int(np.sum((pixels[:, 0] > box.x0) & (pixels[:, 0] < box.x1) & (pixels[:, 1] > box.y0)
                      & (pixels[:, 1] < box.y1)))


class LabelPlacer:
    """Puts labels on one axes, each at the first of its candidate spots that covers no curve and no earlier label
    (else at the one that covers least). Call once the figure is drawn, when pixels are final."""

    def __init__(self, axis):
        self.axis = axis
        self.renderer = axis.figure.canvas.get_renderer()
        self.pixels = data_pixels(axis)
        self.taken = []

    def place(self, text: str, spots, *, xycoords="data", **style):
        """``spots``: (x, y, dx, dy, ha, va), an anchor in ``xycoords`` and an offset from it in points, in order of
        preference. Returns the annotation."""
        best = None
        for x, y, dx, dy, ha, va in spots:
            label = self.axis.annotate(text, (x, y), xycoords=xycoords, xytext=(dx, dy), textcoords="offset points",
                                       ha=ha, va=va, annotation_clip=False, **style)
            box = label.get_window_extent(self.renderer).padded(LABEL_PAD)
            hits = _count_in(self.pixels, box) + sum(box.overlaps(other) for other in self.taken)
            if best is None or hits < best[0]:
                if best is not None:
                    best[1].remove()
                best = (hits, label, box)
            else:
                label.remove()
            if hits == 0:
                break
        self.taken.append(best[2])
        return best[1]
