"""Figs 7-18 as drawn (the Matplotlib figures, not the PNGs): every computed value inside the axes, no label or legend
on a curve, a legend entry only for a line that is drawn, and lift-off shown apart from the data."""

from __future__ import annotations

import itertools

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.lines import Line2D

from terrasim.paper.figures import draw_figures
from terrasim.paper.run import paper_study
from terrasim.paper.studies import Resolution, run_studies


@pytest.fixture(scope="module")
def figures():
    drawn = draw_figures(run_studies(paper_study(), Resolution.quick(), workers=1))
    for figure in drawn.values():
        figure.canvas.draw()  # the layout settled: the pixel positions the PNG has
    yield drawn
    for figure in drawn.values():
        plt.close(figure)


def data_lines(axis):
    """Lines of computed values: drawn in data coordinates (not an axhline/axvline, nor marks placed in axes
    coordinates)."""
    return [line for line in axis.lines if line.get_transform() == axis.transData]


def finite_points(line):
    x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    keep = np.isfinite(x) & np.isfinite(y)
    return x[keep], y[keep]


def drawn_pixels(axis, line):
    """The pixels a data line covers inside its axes: its points, and its segments sampled every pixel."""
    x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    points = axis.transData.transform(np.column_stack([x, y]))
    samples = [points[np.all(np.isfinite(points), axis=1)]]
    if line.get_linestyle() not in ("None", "", " "):
        for start, end in itertools.pairwise(points):
            if np.all(np.isfinite(start)) and np.all(np.isfinite(end)):
                count = int(np.ceil(np.hypot(*(end - start)))) + 2
                samples.append(start + np.linspace(0.0, 1.0, count)[:, None] * (end - start))
    pixels = np.concatenate(samples)
    box = axis.get_window_extent()
    inside = (pixels[:, 0] >= box.x0) & (pixels[:, 0] <= box.x1) & (pixels[:, 1] >= box.y0) & (pixels[:, 1] <= box.y1)
    return pixels[inside]


def covered(box, axis, pad=1.0):
    """How many pixels of the axes' data lines fall in the window box ``box``."""
    count = 0
    for line in data_lines(axis):
        pixels = drawn_pixels(axis, line)
        count += int(np.sum((pixels[:, 0] > box.x0 - pad) & (pixels[:, 0] < box.x1 + pad)
                            & (pixels[:, 1] > box.y0 - pad) & (pixels[:, 1] < box.y1 + pad)))
    return count


def plot_axes(figure):
    """The axes that hold curves (not a strip of marks)."""
    return [axis for axis in figure.axes if any(len(finite_points(line)[0]) > 1 for line in data_lines(axis))]


NAMES = [f"fig{number:02d}.png" for number in range(7, 19)]


@pytest.mark.parametrize("name", NAMES)
def test_every_computed_value_lies_inside_the_axes(figures, name):
    """Fig 17's 4WD left the top below beta = pi/90 and Fig 7's RWD the bottom below -1.2 kN: the limits hold every
    finite value the figure draws."""
    for figure in [figures[name]]:
        for axis in figure.axes:
            (x_low, x_high), (y_low, y_high) = sorted(axis.get_xlim()), sorted(axis.get_ylim())
            for line in data_lines(axis):
                x, y = finite_points(line)
                assert np.all((x >= x_low - 1e-12) & (x <= x_high + 1e-12)), (name, line.get_label(), "x")
                assert np.all((y >= y_low - 1e-12) & (y <= y_high + 1e-12)), \
                    (name, line.get_label(), f"y in [{y.min():.3g}, {y.max():.3g}] outside [{y_low:.3g}, {y_high:.3g}]")


@pytest.mark.parametrize("name", NAMES)
def test_no_label_sits_on_a_curve(figures, name):
    """Fig 7's "-1/6" was written over the RWD curve; every text in a plot's axes covers none of its lines."""
    for figure in [figures[name]]:
        renderer = figure.canvas.get_renderer()
        for axis in plot_axes(figure):
            for text in axis.texts:
                if text.get_text().strip():
                    assert covered(text.get_window_extent(renderer), axis) == 0, (name, text.get_text())


@pytest.mark.parametrize("name", NAMES)
def test_a_legend_lists_only_drawn_lines_and_covers_none(figures, name):
    """Fig 18 listed 4WB and FWB, which lift off at every slope and draw nothing, in a legend a third of the figure
    wide: each entry names an artist with finite values inside the axes; no legend covers a curve or squeezes the
    plot below 70 % of the figure's width."""
    for figure in [figures[name]]:
        renderer = figure.canvas.get_renderer()
        legends = list(figure.legends) + [axis.get_legend() for axis in figure.axes if axis.get_legend()]
        assert legends, name
        artists = [artist for axis in figure.axes for artist in axis.get_children()]
        for legend in legends:
            for entry in legend.get_texts():
                label = entry.get_text()
                named = [artist for artist in artists if artist.get_label() == label]
                assert named, (name, label)
                drawn = [artist for artist in named if artist.get_visible()
                         and (not isinstance(artist, Line2D) or len(finite_points(artist)[0]))]
                assert drawn, (name, f"legend entry {label!r} has nothing drawn")
            box = legend.get_window_extent(renderer)
            for axis in plot_axes(figure):
                assert covered(box, axis) == 0, (name, "legend over a curve")
        for axis in plot_axes(figure):
            assert axis.get_position().width > 0.7, (name, f"plot {axis.get_position().width:.0%} of the width")


@pytest.mark.parametrize("name", NAMES)
def test_lift_off_is_marked_apart_from_the_data(figures, name):
    """Figs 12-16 drew lift-off crosses at -3.05 kN or 5.3 cm, where they read as values: a plot's axes hold only
    curves and full-length reference lines."""
    for figure in [figures[name]]:
        for axis in plot_axes(figure):
            for line in axis.lines:
                if line not in data_lines(axis):
                    assert line.get_marker() in ("None", "", None) and line.get_linestyle() not in ("None", ""), \
                        (name, f"marks {line.get_label()!r} in axes coordinates")


def test_lift_off_is_said_in_words_naming_each_layout(figures):
    """Where a layout has no equilibrium the figure says so, by name, in one text: "4WB, FWB: rear axle lifts off"."""
    for name, layouts in (("fig12.png", ("4WB", "FWB")), ("fig13.png", ("4WB", "FWB")), ("fig14.png", ("4WB", "FWB")),
                          ("fig18.png", ("4WB", "FWB")), ("fig07.png", ("RWD",))):
        words = [text.get_text() for text in figures[name].findobj(plt.Text)]
        for layout in layouts:
            assert any(layout in word and "lifts off" in word for word in words), (name, layout)


def test_fig18_says_the_paper_optimum_lifts_off_at_every_slope(figures):
    """At the paper's braking e_opt = -1/6 the rear axle of 4WB and FWB lifts off on every slope of Fig 18: the
    figure says so in words, and draws those layouts at our e_opt instead."""
    words = " ".join(text.get_text() for text in figures["fig18.png"].findobj(plt.Text))
    assert "every slope" in words and "rear axle lifts off" in words
    labels = [line.get_label() for axis in plot_axes(figures["fig18.png"]) for line in data_lines(axis)
              if len(finite_points(line)[0])]
    assert {label.split()[0] for label in labels} == {"4WB", "RWB", "FWB"}
