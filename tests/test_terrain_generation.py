"""Generated terrains (``terrasim.scene.roughness``, ``soil_fields``, ``world``): the fields' statistics against the
requested ones over several seeds, determinism, the scene's use of ``build_world``, bad input (exit 2 naming the key,
before any work) and a short traverse over a rough terrain.

Statistical tolerances: at 512 x 512 cells and a correlation length of 5 cells (about 100 correlation lengths each
way) one seed's RMS scatters by about 0.5 % and the fitted correlation length by about 3 %; the tolerances below are
several times those, and far below the factor sqrt(2) or 2 a one-sided/two-sided or radius/diameter slip gives.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import signal, stats
from scipy.optimize import curve_fit

from terrasim.cli import main
from terrasim.errors import InputError
from terrasim.scene.roughness import gaussian_field, iso8608_field
from terrasim.scene.scene import load_scene
from terrasim.scene.scene_schema import SoilVariation, TerrainSpec
from terrasim.scene.soil_fields import varied_soils
from terrasim.scene.world import build_world, build_worlds
from terrasim.simulation.outputs import read_run

SEEDS = range(8)
CELL = 0.01  # m
RMS = 0.01  # m
LENGTH = 0.05  # m: 5 cells
COVARIANCES = {"gaussian": lambda r, variance, length: variance * np.exp(-((r / length) ** 2)),
               "exponential": lambda r, variance, length: variance * np.exp(-r / length)}
# ISO 8608's G_d(n0) [m^3] at n0 = 0.1 cycles/m, the classes' geometric means, as the standard tabulates them
ISO_C, ISO_F, N0 = 256e-6, 16384e-6, 0.1


def _field(kind: str, seed: int) -> np.ndarray:
    return gaussian_field(RMS, LENGTH, (512, 512), CELL, np.random.default_rng(seed), covariance=kind)


def _autocovariance(field: np.ndarray) -> np.ndarray:
    """The autocovariance along the last axis at lags 0, 1, ... cells (about zero: the field's mean is zero), from
    the rows' zero-padded FFT (no wrap-around), each lag over the pairs it has."""
    count = field.shape[1]
    power = np.abs(np.fft.rfft(field, 2 * count, axis=1)) ** 2
    return np.fft.irfft(power, axis=1)[:, :count].mean(axis=0) / (count - np.arange(count))


def _terrain(**changes) -> TerrainSpec:
    data = {"length": 2.0, "width": 0.5, "cell_size": 0.01, "soil": "muro1997-loose",
            "roughness": {"kind": "gaussian", "rms": 0.004, "correlation_length": 0.05},
            "soil_variation": {"constants": ["k_phi"], "cov": 0.3, "correlation_length": 0.05}}
    data.update(changes)
    return TerrainSpec.model_validate({k: v for k, v in data.items() if v is not None})


@pytest.mark.parametrize("kind", ["gaussian", "exponential"])
def test_a_field_has_the_requested_rms_over_8_seeds(kind):
    rms = np.array([np.sqrt(np.mean(_field(kind, seed) ** 2)) for seed in SEEDS])
    assert np.all(np.abs(rms / RMS - 1.0) < 0.05), rms
    assert abs(np.sqrt(np.mean(rms ** 2)) / RMS - 1.0) < 0.02


@pytest.mark.parametrize("kind", ["gaussian", "exponential"])
def test_the_fitted_correlation_length_and_covariance_are_the_requested_ones(kind):
    """The empirical autocovariance (along x and across y, pooled over 8 seeds) fitted by the requested covariance
    gives the requested length and variance; the other covariance fits it ten times worse or more."""
    pooled = np.mean([_autocovariance(f) for seed in SEEDS for f in (_field(kind, seed), _field(kind, seed).T)], 0)
    lags = np.arange(pooled.size) * CELL
    near = lags <= 3 * LENGTH
    residual = {}
    for form, model in COVARIANCES.items():
        (variance, length), _ = curve_fit(model, lags[near], pooled[near], p0=(RMS ** 2, LENGTH))
        residual[form] = np.sqrt(np.mean((model(lags[near], variance, length) - pooled[near]) ** 2)) / variance
        if form == kind:
            assert abs(length / LENGTH - 1.0) < 0.05, length
            assert abs(np.sqrt(variance) / RMS - 1.0) < 0.03
    other = next(form for form in COVARIANCES if form != kind)
    assert residual[kind] < 0.1 * residual[other], residual


def test_the_correlation_length_is_kept_at_its_smallest_2_cells():
    """At 2 cells the exponential's spectrum runs far past the grid's Nyquist frequency: the covariance at the
    grid's lags stays the target's all the same (circulant embedding folds the aliases in)."""
    fields = [gaussian_field(1.0, 2 * CELL, (256, 256), CELL, np.random.default_rng(s), covariance="exponential")
              for s in SEEDS]
    pooled = np.mean([_autocovariance(f) for f in fields], 0)
    lags = np.arange(pooled.size) * CELL
    (variance, length), _ = curve_fit(COVARIANCES["exponential"], lags[:7], pooled[:7], p0=(1.0, 2 * CELL))
    assert abs(length / (2 * CELL) - 1.0) < 0.05 and abs(variance - 1.0) < 0.03


@pytest.mark.parametrize("road_class, level", [("C", ISO_C), ("F", ISO_F)])
def test_an_iso8608_profile_has_the_slope_minus_2_and_the_class_level(road_class, level):
    """Welch's PSD of the rows (one-sided, m^3), pooled over 8 seeds, fitted by a power law from 4 waves a segment
    to a quarter of the Nyquist frequency: the exponent is -2 within 10 %, and the level at 10 cycles/m is
    G_d(n0) (n / n0)^-2 within 10 %."""
    psds = []
    for seed in SEEDS:
        rows = iso8608_field(road_class, (128, 1024), CELL, np.random.default_rng(seed))
        frequency, psd = signal.welch(rows, fs=1.0 / CELL, nperseg=256, axis=1)
        psds.append(psd.mean(axis=0))
    band = (frequency >= 4.0 / (256 * CELL)) & (frequency <= 0.25 / CELL)
    slope, intercept = np.polyfit(np.log(frequency[band]), np.log(np.mean(psds, 0)[band]), 1)
    assert abs(slope / -2.0 - 1.0) < 0.10, slope
    assert abs(np.exp(intercept + slope * np.log(10.0)) / (level * (10.0 / N0) ** -2) - 1.0) < 0.10


def test_an_iso8608_field_is_isotropic_its_columns_have_the_rows_psd():
    """Across the terrain the field varies as an isotropic surface (eq. R5): on a square terrain, Welch's PSD of the
    columns has the rows' slope and level within 10 % (a spread uniform over n_y would make the columns white)."""
    rows, columns = [], []
    for seed in SEEDS:
        field = iso8608_field("C", (512, 512), CELL, np.random.default_rng(seed))
        frequency, psd = signal.welch(field, fs=1.0 / CELL, nperseg=128, axis=1)
        rows.append(psd.mean(axis=0))
        columns.append(signal.welch(field, fs=1.0 / CELL, nperseg=128, axis=0)[1].mean(axis=1))
    band = (frequency >= 4.0 / (128 * CELL)) & (frequency <= 0.25 / CELL)
    (row_slope, row_level), (column_slope, column_level) = (
        np.polyfit(np.log(frequency[band]), np.log(np.mean(psds, 0)[band]), 1) for psds in (rows, columns))
    assert abs(column_slope / row_slope - 1.0) < 0.10, (row_slope, column_slope)
    at_10 = np.exp(column_level + column_slope * np.log(10.0)) / np.exp(row_level + row_slope * np.log(10.0))
    assert abs(at_10 - 1.0) < 0.10, at_10


def test_an_iso8608_field_has_the_rms_of_its_band():
    """sigma^2 = G_d(n0) n0^2 (1 / n_low - 1 / n_high), n_low = 1 / L, n_high = 1 / (2 dx), over 8 seeds on a
    terrain wide across (many independent long waves: one seed's mean square scatters by about 9 %, 8 seeds' by
    about 3 %)."""
    length = 256 * CELL
    expected = ISO_C * N0 ** 2 * (length - 2 * CELL)
    squares = [np.mean(iso8608_field("C", (1024, 256), CELL, np.random.default_rng(seed)) ** 2) for seed in SEEDS]
    assert abs(np.mean(squares) / expected - 1.0) < 0.10, np.mean(squares) / expected


def test_the_same_seed_gives_the_same_world_and_another_seed_another():
    terrain = _terrain()
    first, again, other = build_world(terrain, 3), build_world(terrain, 3), build_world(terrain, 4)
    np.testing.assert_array_equal(first.heights, again.heights)
    np.testing.assert_array_equal(first.soil_index, again.soil_index)
    assert [s.name for s in first.soils] == [s.name for s in again.soils]
    assert abs(np.corrcoef(first.heights.ravel(), other.heights.ravel())[0, 1]) < 0.1
    assert np.mean(first.soil_index != other.soil_index) > 0.5
    assert [s.name for s in first.soils] == [s.name for s in other.soils]  # the classes come from the spec only


def test_a_batch_of_worlds_stacks_each_seeds_world_over_one_soil_table():
    terrain = _terrain()
    batch = build_worlds(terrain, [3, 4, 9])
    assert batch.heights.shape == batch.soil_index.shape == (3, 50, 200)
    for number, seed in enumerate([3, 4, 9]):
        world = build_world(terrain, seed)
        np.testing.assert_array_equal(batch.heights[number], world.heights)
        np.testing.assert_array_equal(batch.soil_index[number], world.soil_index)
        assert world.soils == batch.soils
    with pytest.raises(InputError, match="seeds"):
        build_worlds(terrain, [])
    with pytest.raises(InputError, match="seed = -1: accepted an integer >= 0"):
        build_worlds(terrain, [3, -1])


def test_the_roughness_and_the_soil_variation_draw_from_independent_streams():
    base = build_world(_terrain(), 3)
    other_soil = build_world(_terrain(soil_variation={"constants": ["friction"], "cov": 0.1,
                                                      "correlation_length": 0.2}), 3)
    other_roughness = build_world(_terrain(roughness={"kind": "exponential", "rms": 0.002,
                                                      "correlation_length": 0.1}), 3)
    np.testing.assert_array_equal(base.heights, other_soil.heights)
    np.testing.assert_array_equal(base.soil_index, other_roughness.soil_index)


def test_the_scene_holds_the_world_of_its_seed_on_top_of_its_features():
    rough = ['terrain.roughness={kind="iso8608", road_class="D"}', "terrain.seed=5"]
    bump = ['terrain.features=[{kind="bump", x=1.5, length=0.3, height=0.01}]']
    scene = load_scene("muro1997-4wd", rough + bump)
    np.testing.assert_array_equal(scene.heights, build_world(scene.spec.terrain, 5, scene.folder).heights)
    np.testing.assert_array_equal(scene.world().heights, scene.heights)
    assert not np.array_equal(scene.world(6).heights, scene.heights)
    # the roughness lies on the bump: rough + bump - bump alone = rough alone
    difference = scene.heights - load_scene("muro1997-4wd", bump).heights
    np.testing.assert_allclose(difference, load_scene("muro1997-4wd", rough).heights, atol=1e-15)
    assert 0.5 < np.std(difference) / np.sqrt(1024e-6 * N0 ** 2 * (2.9 - 0.01)) < 2.0


@pytest.mark.parametrize("cov, classes", [(0.3, 16), (1.0, 64)])
def test_the_soil_variation_has_its_mean_cov_and_equally_likely_classes(cov, classes):
    """The k_phi of each cell's soil over the nominal one, on 1024 x 1024 cells of a correlation length of 5 cells: mean
    1 within 0.05 cov (its standard error is about 0.01 cov), the requested coefficient of variation within 8 %
    (quantising costs 2 % at (0.3, 16), 4 % at (1.0, 64); the scatter is about 1 %), each class on 1/N of the cells
    within 15 %; friction left as it was; a patch's cells carry the patch soil's classes."""
    variation = {"constants": ["k_phi"], "cov": cov, "correlation_length": 0.05, "classes": classes}
    terrain = _terrain(length=10.24, width=10.24, roughness=None, soil_variation=variation,
                       patches=[{"soil": "soft-sand", "x": [0.0, 0.5]}])
    heights, soil_index, soils = build_world(terrain, 11)
    loose, sand = soils[0], soils[1]
    cells = soil_index[:, 60:]  # beyond the patch
    multiplier = np.array([s.k_phi / loose.k_phi for s in soils])[cells]
    assert abs(multiplier.mean() - 1.0) < 0.05 * cov, multiplier.mean()
    assert abs(multiplier.std() / cov - 1.0) < 0.08, multiplier.std()
    counts = np.bincount(cells.ravel() - 2, minlength=classes)[:classes]
    assert np.all(np.abs(counts / cells.size * classes - 1.0) < 0.15), counts
    assert {soils[i].friction for i in np.unique(soil_index)} == {loose.friction, sand.friction}
    patch = {soils[i].name.split(" ")[0] for i in np.unique(soil_index[:, :40])}
    assert patch == {sand.name} and np.all(heights == 0.0)


def test_the_roughness_and_the_soil_variation_are_independent():
    """Of the same correlation length, on the same grid: were they drawn from one stream, the soil class would be a
    monotone function of the height."""
    heights, soil_index, _ = build_world(_terrain(length=5.12, width=5.12), 2)
    assert abs(stats.spearmanr(heights.ravel(), soil_index.ravel()).statistic) < 0.05


def test_a_class_that_leaves_the_soils_range_is_refused_naming_cov():
    soil = load_scene("muro1997-4wd").soils[0].replace(friction=2.0)
    with pytest.raises(InputError) as caught:
        varied_soils(soil, SoilVariation(constants=["friction"], cov=1.0, correlation_length=0.1, classes=64))
    assert caught.value.field == "terrain.soil_variation.cov" and "friction" in str(caught.value)


# what each bad height map file holds (None: no file at all)
HEIGHT_MAPS = {"missing.png": None, "text.png": "not an image", "empty.npy": np.zeros((0, 4)),
               "complex.npy": np.ones((4, 4), complex), "line.npy": np.ones(4), "nan.npy": np.full((4, 4), np.nan),
               "tall.npy": np.full((4, 4), 1e300)}


@pytest.mark.parametrize("name", HEIGHT_MAPS)
def test_a_height_map_file_that_is_missing_or_malformed_exits_2_naming_the_field_and_the_file(tmp_path, capsys, name):
    content = HEIGHT_MAPS[name]
    if isinstance(content, str):
        (tmp_path / name).write_text(content)
    elif content is not None:
        np.save(tmp_path / name, content)
    out = tmp_path / "out"
    setting = f'terrain.height_map={{file="{tmp_path / name}"}}'
    assert main(["run", "muro1997-4wd", "--out", str(out), "--quiet", "--set", setting]) == 2
    error = capsys.readouterr().err
    assert "terrain.height_map.file" in error and name in error and "Traceback" not in error
    assert not out.exists()


ROUGH = 'terrain.roughness={kind="gaussian", rms=0.003, correlation_length=%s}'


@pytest.mark.parametrize("settings, words", [
    ([ROUGH % "0.005"], "terrain.roughness.correlation_length = 0.005: accepted [0.01, 2.9] m: from 2 cells"),
    ([ROUGH % "3.5"], "terrain.roughness.correlation_length = 3.5: accepted [0.01, 2.9] m"),
    (['terrain.roughness={kind="gaussian", rms=-0.001, correlation_length=0.1}'],
     "terrain.roughness.rms = -0.001: accepted >= 0"),
    (['terrain.roughness={kind="exponential", rms=0.2, correlation_length=0.1}'],
     "terrain.roughness.rms = 0.2: accepted [0, 0.15] m: at most the smaller wheel's radius"),
    (['terrain.roughness={kind="gaussian", correlation_length=0.1}'],
     "terrain.roughness.rms = '<missing>': accepted a value for kind = 'gaussian'"),
    (['terrain.roughness={kind="iso8608", road_class="C", correlation_length=0.1}'],
     "terrain.roughness.correlation_length = 0.1: accepted unset for kind = 'iso8608'"),
    (['terrain.roughness={kind="iso8608", road_class="I"}'], "terrain.roughness.road_class = 'I': accepted one of"),
    (["terrain.length=20", 'terrain.roughness={kind="iso8608", road_class="H"}'],
     ("terrain.roughness.road_class = 'H': accepted a class whose RMS height over this terrain is at most the "
      "wheel radius 0.15 m (class H: 0.229 m)")),
    (['terrain.soil_variation={constants=["k_phi"], cov=0.3, correlation_length=0.004}'],
     "terrain.soil_variation.correlation_length = 0.004: accepted [0.01, 2.9] m"),
    (['terrain.soil_variation={constants=["m_f"], cov=0.3, correlation_length=0.1}'],
     "terrain.soil_variation.constants.0 = 'm_f': accepted one of 'k_c', 'k_phi'"),
    (['terrain.soil_variation={constants=["k_phi"], cov=0.0, correlation_length=0.1}'],
     "terrain.soil_variation.cov = 0.0: accepted > 0"),
    (["terrain.seed=-1"], "terrain.seed = -1: accepted >= 0"),
])
def test_a_bad_random_terrain_exits_2_naming_the_key_before_any_work(tmp_path, capsys, settings, words):
    out = tmp_path / "out"
    arguments = [item for setting in settings for item in ("--set", setting)]
    assert main(["run", "muro1997-4wd", "--out", str(out), "--quiet", *arguments]) == 2
    assert words in capsys.readouterr().err
    assert not out.exists()


def test_a_short_traverse_over_a_rough_varied_terrain_runs(tmp_path, capsys):
    settings = ['terrain.roughness={kind="gaussian", rms=0.003, correlation_length=0.1}', "terrain.seed=7",
                'terrain.soil_variation={constants=["k_phi", "k_phi_unload"], cov=0.3, correlation_length=0.2}']
    out = tmp_path / "rough"
    arguments = [item for setting in settings for item in ("--set", setting)]
    assert main(["run", "muro1997-4wd", "--out", str(out), "--max-steps", "5", "--quiet", *arguments]) == 0
    assert "wrote" in capsys.readouterr().out
    run = read_run(out)
    series = run["timeseries"]
    assert len(series) == 6 and (series["status"] == "ok").all()
    assert np.all(np.isfinite(series[["front_load_N", "sinkage_front_m", "effective_effort_N"]].to_numpy()))
    scene = load_scene("muro1997-4wd", settings)
    np.testing.assert_allclose(run["terrain"]["height_initial_m"], scene.heights, atol=1e-6)  # float32 on the grid
    assert abs(np.std(scene.heights) / 0.003 - 1.0) < 0.3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scene"]["content"]["terrain"]["seed"] == 7
