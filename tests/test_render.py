"""Off-screen rendering from a saved run: images, videos, meshes, determinism, and errors on bad runs."""

from __future__ import annotations

import json
import re
import shutil

import cv2
import numpy as np
import pytest
import trimesh

from terrasim.cli import main
from terrasim.errors import InputError
from terrasim.render.job import render_run
from terrasim.simulation.outputs import read_run

SHORT = ["--set", "terrain.cell_size=0.0075", "--set", "run.distance=0.3", "--set", "run.frame_every=5",
         "--max-steps", "30", "--quiet"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("runs")
    for mode in ("memory", "paper"):
        assert main(["run", "muro1997-4wd", "--out", str(folder / mode), "--set", f'drive.soil_mode="{mode}"', *SHORT]) == 0
    return folder


@pytest.fixture(scope="module")
def rendered(runs):
    return render_run(runs / "memory", runs / "memory" / "render", progress=False)


def test_image_has_the_field_a_colour_bar_and_the_rut(runs, rendered):
    image = cv2.imread(rendered["image"])
    run = read_run(runs / "memory")
    ny, nx = run["terrain"]["height_m"].shape
    height, width = image.shape[:2]
    assert width > 3 * nx and height > 3 * ny  # the map at 3 px per cell, plus margins
    bar = image[60:200, width - 130:width - 100]  # the colour bar: a vertical ramp, not white
    assert (bar.std(axis=0).mean() > 20) and not np.all(bar == 255)
    # A rut cell and an untouched cell (beside the track) are drawn in different colours.
    rut = run["terrain"]["rut_depth_m"]
    j, i = np.unravel_index(np.argmax(rut), rut.shape)
    top = 44 + (max(3 * ny, 160) - 3 * ny) // 2
    pixel = lambda jj, ii: image[top + 3 * (ny - 1 - jj) + 1, 16 + 3 * ii + 1].astype(int)  # noqa: E731
    assert np.abs(pixel(j, i) - pixel(0, i)).sum() > 60


def test_video_decodes_with_every_frame(runs, rendered):
    run = read_run(runs / "memory")
    capture = cv2.VideoCapture(rendered["video"])
    count, size = 0, None
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        count, size = count + 1, frame.shape[:2]
    assert count == len(run["frames"]["time_s"]) == rendered["video_stats"]["frames"]
    assert size == (rendered["video_stats"]["height"], rendered["video_stats"]["width"])


def test_gif_and_side_by_side(runs, tmp_path):
    from PIL import Image

    written = render_run(runs / "memory", tmp_path, products=["video"], gif=True, compare=runs / "paper", progress=False)
    with Image.open(written["video"]) as gif:
        assert gif.n_frames == len(read_run(runs / "memory")["frames"]["time_s"])
        single = cv2.imread(render_run(runs / "memory", tmp_path / "one", products=["image"], progress=False)["image"])
        assert gif.size[1] >= 2 * single.shape[0] - 2  # two runs stacked


def test_mesh_loads_back_with_the_rut_at_its_lowest_vertex(runs, rendered):
    """PLY and OBJ in the simulator's frame (Z-up): x along the track, y across, z the surface height."""
    run = read_run(runs / "memory")
    height = run["terrain"]["height_m"]
    cell = float(run["terrain"]["cell_size_m"])
    for path in [p for p in rendered["mesh"] if "/terrain." in p and not p.endswith(".glb")]:
        mesh = trimesh.load(path, force="mesh", process=False)
        assert len(mesh.vertices) == height.size
        np.testing.assert_allclose(mesh.bounds[0, :2], [0.5 * cell, 0.5 * cell], atol=1e-6)
        np.testing.assert_allclose(mesh.bounds[1, :2], [(height.shape[1] - 0.5) * cell, (height.shape[0] - 0.5) * cell],
                                   atol=1e-6)
        lowest = mesh.vertices[np.argmin(mesh.vertices[:, 2])]
        j, i = np.unravel_index(np.argmin(height), height.shape)
        np.testing.assert_allclose(lowest, [(i + 0.5) * cell, (j + 0.5) * cell, height.min()], atol=1e-6)
    with_wheels = trimesh.load(next(p for p in rendered["mesh"] if p.endswith("terrain_and_wheels.ply")), force="mesh")
    assert len(with_wheels.vertices) > height.size  # the two cylinders are there


def test_the_glb_is_y_up_with_the_track_along_z_as_gltf_wants(runs, rendered):
    """glTF 2.0 is +Y up, +Z forward, right-handed, metres. The GLB's terrain spans the track's length along Z and
    its width along X, and only its relief along Y; the rut is its lowest point in Y; its triangles face +Y; the
    wheels stand on it, their tops a wheel's height above it in +Y, their axles across the track (along X) at their
    x along Z. (The Z-up file had the track's width along Y and the wheels' tops 0.13 m up.)"""
    run = read_run(runs / "memory")
    height = run["terrain"]["height_m"]
    cell = float(run["terrain"]["cell_size_m"])
    ny, nx = height.shape
    terrain = trimesh.load(next(p for p in rendered["mesh"] if p.endswith("/terrain.glb")), force="mesh", process=False)
    low, high = terrain.bounds
    np.testing.assert_allclose([low[1], high[1]], [height.min(), height.max()], atol=1e-6)  # Y: the relief alone
    np.testing.assert_allclose([low[2], high[2]], [0.5 * cell, (nx - 0.5) * cell], atol=1e-6)  # Z: along the track
    np.testing.assert_allclose([low[0], high[0]], [0.5 * cell, (ny - 0.5) * cell], atol=1e-6)  # X: across it
    j, i = np.unravel_index(np.argmin(height), height.shape)
    lowest = terrain.vertices[np.argmin(terrain.vertices[:, 1])]
    np.testing.assert_allclose(lowest, [(j + 0.5) * cell, height.min(), (i + 0.5) * cell], atol=1e-6)
    assert abs((j + 0.5) * cell - run["summary"]["track_y_m"]) < 0.05  # the rut: a dip in Y on the wheels' track
    assert height[0, i] - height.min() > 5e-3  # 5 mm and more below the untouched surface beside the track
    assert (terrain.face_normals[:, 1] > 0.0).all()  # a rotation, not a mirror: every triangle faces up

    vehicle, last = run["summary"]["vehicle"], run["timeseries"].iloc[-1]
    whole = trimesh.load(next(p for p in rendered["mesh"] if p.endswith("terrain_and_wheels.glb")), force="mesh",
                         process=False)
    wheels = whole.vertices[len(terrain.vertices):]
    for axle, wheel in (("front", "front_wheel"), ("rear", "rear_wheel")):
        radius, width = vehicle[f"{wheel}_radius_m"], vehicle[f"{wheel}_width_m"]
        rim = wheels[np.abs(wheels[:, 2] - last[f"{axle}_x_m"]) <= radius + 1e-6]
        np.testing.assert_allclose(np.ptp(rim, axis=0), [width, 2 * radius, 2 * radius], rtol=1e-3)
        np.testing.assert_allclose(rim[:, 0].mean(), run["summary"]["track_y_m"], atol=1e-6)  # on the track
        surface = float(np.interp(last[f"{axle}_x_m"], (np.arange(nx) + 0.5) * cell, height[ny // 2]))
        assert rim[:, 1].max() > surface + 1.5 * radius, axle  # upright: the top well above the soil in +Y
        assert surface - 0.2 * radius < rim[:, 1].min() < surface, axle  # its bottom sunk into it, a sinkage deep


def test_rendering_twice_gives_identical_images(runs, tmp_path):
    first = render_run(runs / "memory", tmp_path / "a", products=["image", "view3d"], progress=False)
    second = render_run(runs / "memory", tmp_path / "b", products=["image", "view3d"], progress=False)
    for key in ("image", "view3d"):
        assert open(first[key], "rb").read() == open(second[key], "rb").read()


def test_bad_run_folders_and_options_are_named(runs, tmp_path, capsys):
    with pytest.raises(InputError, match="existing folder"):
        render_run(tmp_path / "absent")
    broken = tmp_path / "broken"
    shutil.copytree(runs / "memory", broken)
    (broken / "frames.npz").unlink()
    with pytest.raises(InputError, match="missing: frames.npz"):
        render_run(broken)
    old = tmp_path / "old"
    shutil.copytree(runs / "memory", old)
    summary = json.loads((old / "summary.json").read_text())
    summary["format_version"] = 0
    (old / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(InputError, match="version 0"):
        render_run(old)
    assert main(["render", str(runs / "memory"), "--field", "colour", "--out", str(tmp_path / "x")]) == 2
    assert "rut_depth" in capsys.readouterr().err
    assert main(["render", str(runs / "memory"), "--colormap", "jet", "--out", str(tmp_path / "x")]) == 2
    assert "viridis" in capsys.readouterr().err


@pytest.mark.parametrize("damage", ["summary.json", "terrain_final.npz", "timeseries.parquet"])
def test_a_damaged_run_file_is_named_not_a_traceback(runs, tmp_path, damage):
    """Our writers are atomic, but a file truncated from outside is refused with its name (not a JSON, zip or Arrow
    traceback)."""
    damaged = tmp_path / "damaged"
    shutil.copytree(runs / "memory", damaged)
    data = (damaged / damage).read_bytes()
    (damaged / damage).write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match=f"{damage}.*cannot be read"):
        read_run(damaged)


@pytest.mark.parametrize("option, value", [("--fps", "-3"), ("--fps", "500"), ("--scale", "5000"), ("--scale", "0"),
                                           ("--vmin", "nan"), ("--vmax", "inf")])
def test_render_options_out_of_range_exit_2_naming_the_option(runs, tmp_path, capsys, option, value):
    # the limits of a scene's [render] table: fps in [1, 120], scale in [1, 20] pixels a cell, finite colour limits
    assert main(["render", str(runs / "memory"), option, value, "--what", "image", "--out", str(tmp_path / "x")]) == 2
    assert f"{option} = " in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_render_refuses_an_empty_colour_range_and_an_empty_product_list(runs, tmp_path, capsys):
    assert main(["render", str(runs / "memory"), "--vmin", "5", "--vmax", "1", "--out", str(tmp_path / "x")]) == 2
    assert "--vmax = 1.0: accepted a number above --vmin = 5" in capsys.readouterr().err
    assert main(["render", str(runs / "memory"), "--what", "", "--out", str(tmp_path / "x")]) == 2
    assert "--what = ''" in capsys.readouterr().err


def test_each_wheel_is_drawn_on_the_rut_it_leaves(runs):
    """The rim's lowest point is a whole sinkage below the surface it meets, so it rests on its rut (the rut's floor
    just behind the axle is a recovery u, ~0.03-0.1 mm, above it), not a slip sinkage (~5 mm) above it."""
    from terrasim.render.mesh import wheel_meshes

    run = read_run(runs / "memory")
    last = run["timeseries"].iloc[-1]
    cell = float(run["terrain"]["cell_size_m"])
    track = run["terrain"]["height_m"][run["terrain"]["height_m"].shape[0] // 2]
    for axle, wheel in zip(("front", "rear"), wheel_meshes(run)):
        behind = int((last[f"{axle}_x_m"] - 0.03) / cell)  # 3 cm behind the axle: its rut, written at the exit
        floor = track[behind]
        assert abs(wheel.bounds[0, 2] - (floor - last[f"recovery_{axle}_m"])) < 0.3e-3, axle


def test_the_3d_view_draws_the_nearest_surface_whatever_the_order():
    """The depth buffer: where a near triangle overlaps a far one the near one shows, whichever comes first; outside
    them the picture is white; a triangle's colour at its centroid is the mean of its corners' (interpolation)."""
    from terrasim.render.raster import rasterise

    far = np.array([[[2.0, 2.0], [60.0, 2.0], [2.0, 60.0]]])
    near = np.array([[[10.0, 10.0], [40.0, 10.0], [10.0, 40.0]]])
    red, blue = np.array([0.0, 0.0, 255.0]), np.array([255.0, 0.0, 0.0])
    for order in ((far, near), (near, far)):
        screen = np.concatenate(order)
        inverse_depth = np.array([[1.0] * 3 if tri is near else [0.5] * 3 for tri in order])
        colours = np.stack([np.tile(blue if tri is near else red, (3, 1)) for tri in order])
        image = rasterise(screen, inverse_depth, colours, 64, 64)
        assert image[15, 15].tolist() == [255, 0, 0]  # near (blue) over far
        assert image[50, 5].tolist() == [0, 0, 255]  # far alone
        assert image[62, 62].tolist() == [255, 255, 255]  # neither
    # a triangle nearer at one corner than the far one, farther at the others: they cross inside, each shows where
    # it is the nearer
    tilted = np.array([[1.0, 0.25, 0.25]])
    image = rasterise(np.concatenate([near, far]), np.concatenate([tilted, [[0.5] * 3]]),
                      np.stack([np.tile(blue, (3, 1)), np.tile(red, (3, 1))]), 64, 64)
    assert image[11, 11].tolist() == [255, 0, 0] and image[11, 38].tolist() == [0, 0, 255]
    corners = np.array([[[0.0, 0.0, 0.0], [90.0, 0.0, 0.0], [0.0, 0.0, 180.0]]])
    image = rasterise(np.array([[[0.0, 0.0], [60.0, 0.0], [0.0, 60.0]]]), np.ones((1, 3)), corners, 64, 64)
    np.testing.assert_allclose(image[20, 20].astype(float), [30.0, 0.0, 60.0], atol=5.0)  # the centroid (20, 20)


def test_the_3d_view_stretches_the_relief_so_the_rut_shows_without_burying_the_wheel():
    from terrasim.render.raster import auto_relief

    assert auto_relief(0.005, 0.15) == 4.0  # a 5 mm rut under a 15 cm wheel: stretched to the most, x4
    assert auto_relief(0.015, 0.15) == 2.5  # drawn at 37.5 mm, a quarter of the radius
    assert auto_relief(0.0406, 0.15) == 1.0  # deep already: as it is
    assert auto_relief(0.0, 0.15) == 1.0 and auto_relief(float("nan"), 0.15) == 1.0  # no rut


def test_the_3d_view_shows_both_wheels_the_rut_and_the_colour_bar(runs, tmp_path):
    """The wheels (grey) stand whole inside the picture with the rut beside them (the colour map's colours), and
    the colour bar sits at the right. (The whole strip is framed, so the wheels are a few per cent of the picture.)"""
    written = render_run(runs / "memory", tmp_path, products=["view3d"], progress=False)
    image = cv2.imread(written["view3d"])
    grey = (np.ptp(image.astype(int), axis=2) < 8) & (image[..., 0] > 60) & (image[..., 0] < 200)
    grey[:50] = False  # the title's anti-aliased letters
    rows, columns = np.nonzero(grey[:, : image.shape[1] - 200])  # the wheels (the colour bar's labels aside)
    assert grey.mean() > 0.02
    assert rows.min() > 0.08 * image.shape[0] and rows.max() < 0.95 * image.shape[0]
    assert columns.min() > 0.05 * image.shape[1] and columns.max() < 0.9 * image.shape[1]
    coloured = np.ptp(image.astype(int), axis=2) > 40
    assert coloured[:, : image.shape[1] - 200].mean() > 0.05  # the terrain, coloured by rut depth
    assert coloured[80:300, image.shape[1] - 120: image.shape[1] - 60].mean() > 0.1  # the colour bar


@pytest.mark.parametrize("low, high", [(-0.04, 40.6), (0.0, 40.59), (-3.2, 7.9), (0.0, 0.37), (-12.0, -1.5)])
def test_colour_bar_ticks_are_round_numbers_where_they_point(monkeypatch, low, high):
    """Ticks read 0, 10, 20 (not 10.1, 20.3), never "-0.0" (a range from -0.04 mm), evenly spaced by 1, 2, 2.5 or
    5 x 10^k, inside the range, each at its value's height on the bar."""
    from terrasim.render import image

    written, real = [], cv2.putText
    monkeypatch.setattr(cv2, "putText", lambda canvas, text, org, *rest, **options: (
        written.append((text, org)), real(canvas, text, org, *rest, **options))[1])
    top, height = 40, 200
    image.draw_colour_bar(np.full((300, 200, 3), 255, np.uint8), 10, top, height, low, high, cv2.COLORMAP_VIRIDIS, "mm")
    ticks = [(text, org) for text, org in written if text != "mm"]
    labels = [text for text, _ in ticks]
    assert not [text for text in labels if re.fullmatch(r"-0(\.0*)?", text)], labels
    values = np.array([float(text) for text in labels])
    assert len(values) >= 3, labels
    steps = np.diff(np.sort(values))
    step = steps[0]
    np.testing.assert_allclose(steps, step, rtol=1e-9, err_msg=str(labels))
    assert any(np.isclose(step / 10 ** np.floor(np.log10(step)), m) for m in (1.0, 2.0, 2.5, 5.0)), labels
    np.testing.assert_allclose(values / step, np.round(values / step), atol=1e-9, err_msg=str(labels))
    assert values.min() >= low - 1e-9 and values.max() <= high + 1e-9, labels
    for value, (_, org) in zip(values, ticks):
        assert abs(org[1] - 4 - (top + (1.0 - (value - low) / (high - low)) * (height - 1))) <= 1.0, (value, org)


def test_the_3d_view_frames_the_whole_terrain_strip(runs, tmp_path):
    """The strip ran off the bottom left with 30 % of the picture empty on the right: the terrain and wheels span
    most of the picture's width and height (title and colour bar aside) and touch none of its edges."""
    written = render_run(runs / "memory", tmp_path, products=["view3d"], progress=False)
    image = cv2.imread(written["view3d"])
    height, width = image.shape[:2]
    drawn = np.any(image < 245, axis=2)
    drawn[:50] = False  # the title
    drawn[:, width - 160:] = False  # the colour bar and its labels
    rows, columns = np.nonzero(drawn)
    assert rows.min() > 50 and rows.max() < height - 4, (rows.min(), rows.max())
    assert columns.min() > 4 and columns.max() < width - 164, (columns.min(), columns.max())
    assert np.ptp(columns) > 0.8 * (width - 160), np.ptp(columns)
    assert np.ptp(rows) > 0.7 * (height - 50), np.ptp(rows)


@pytest.mark.parametrize("mode", ["memory", "paper"])
def test_profiles_say_which_soil_mode_each_line_is(runs, mode):
    """The run's s (its soil mode) beside the analytic vehicle's, which is always the paper's mode (rear wheel on
    the compacted soil of Table 1): each legend entry says which."""
    import matplotlib.pyplot as plt

    from terrasim.render.views import profiles_figure

    figure = profiles_figure(read_run(runs / mode))
    try:
        labels = [text.get_text() for legend in figure.legends + [a.get_legend() for a in figure.axes if a.get_legend()]
                  for text in legend.get_texts()]
        run_line = [label for label in labels if "this run" in label]
        analytic = [label for label in labels if "analytic" in label]
        assert run_line and all(f"{mode} mode" in label for label in run_line), labels
        assert analytic and all("paper mode" in label and "compacted" in label for label in analytic), labels
    finally:
        plt.close(figure)
