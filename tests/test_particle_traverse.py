"""``terrasim run`` with ``run.model = "particles"``: the paper's 4WD vehicle in the particle soil (MLS-MPM sand) on a
short traverse at a coarse lattice (2 cm, about 24 000 particles, Warp's CPU): the run's files as a grid run's, each
wheel carried by the sand under its axle's load, the load transfer of eq 9 under the drawbar pull, the rut the
particles' surface shows, and what it refuses."""

import json

import numpy as np
import pandas as pd
import pytest

from terrasim.errors import InputError
from terrasim.simulation.run import prepare_run, run_scene

SCENE = "muro1997-4wd"
LEVEL = ["run.model=\"particles\"", "terrain.slope=0.0", "run.distance=0.02", "particles.cohesion=14850"]


@pytest.fixture(scope="module")
def level_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("particle_run")
    summary = run_scene(SCENE, out, overrides=LEVEL, show_progress=False, render="image")
    return out, summary, pd.read_parquet(out / "timeseries.parquet")


def test_a_particle_run_writes_a_runs_files_and_renders(level_run):
    out, summary, series = level_run
    assert summary["complete"] and summary["particles"]["particles"] > 10_000
    for name in ("timeseries.csv", "frames.npz", "terrain_final.npz", "summary.json", "particles.png"):
        assert (out / name).stat().st_size > 0, name
    assert summary["rendered"] and all(len(paths) for paths in summary["rendered"].values())
    frames = np.load(out / "frames.npz")
    final = np.load(out / "terrain_final.npz")
    assert frames["height_m"].shape[1:] == final["height_m"].shape == final["height_initial_m"].shape
    assert np.isfinite(series["effective_effort_N"]).all() and (series["status"] == "ok").all()
    assert json.loads((out / "summary.json").read_text())["particles"]["cell_size"] == pytest.approx(0.02)


def test_each_wheel_is_carried_by_the_sand_under_its_axle_load(level_run):
    """Free vertically, each wheel settles where the sand's vertical force equals its axle's load (force balance,
    within 10 % over the last rows: the wheels still sink); the loads share W cos(beta) (eq 8)."""
    _, _, series = level_run
    from terrasim.scene.scene import load_scene

    weight = load_scene(SCENE, LEVEL).vehicle.weight
    assert np.allclose(series["front_load_N"] + series["rear_load_N"], weight)
    last = series.iloc[-4:]
    for axle in ("front", "rear"):
        assert last[f"vertical_{axle}_N"].mean() == pytest.approx(last[f"{axle}_load_N"].mean(), rel=0.10)
        assert (series[f"sinkage_{axle}_m"] > 0.0).all()


def test_the_drawbar_pull_at_the_hitch_unloads_the_front_axle(level_run):
    """Eq 9: with T_D > 0 pulled at H = 0.35 m the front axle carries less than its static W (1/2 - e)."""
    _, _, series = level_run
    from terrasim.scene.scene import load_scene

    vehicle = load_scene(SCENE, LEVEL).vehicle
    static = vehicle.weight * (0.5 - vehicle.eccentricity)
    assert series["front_load_N"].iloc[0] == pytest.approx(static)
    last = series.iloc[-4:]
    assert (last["effective_effort_N"] > 0.0).all()
    assert (last["front_load_N"] < 0.95 * static).all()


def test_the_particles_surface_shows_the_front_wheels_rut_and_nothing_ahead(level_run):
    out, _, series = level_run
    final = np.load(out / "terrain_final.npz")
    rut, cell = final["rut_depth_m"], float(final["cell_size_m"])
    x = float(final["origin_m"][0]) + (np.arange(rut.shape[1]) + 0.5) * cell
    middle = rut[rut.shape[0] // 2]
    front = series["front_x_m"]
    under = (x > front.iloc[0] - 0.05) & (x < front.iloc[-1])
    ahead = x > front.iloc[-1] + 0.15 + 3 * cell  # R and three cells beyond the front wheel
    assert middle[under].max() > 0.003  # the front wheel's rut (its sinkage ~6 mm)
    assert np.abs(middle[ahead]).max() < 0.5 * cell  # the sand ahead untouched (a particle layer)


@pytest.mark.parametrize("override, field", [
    ("drive.layout=\"RWD\"", "drive.layout"),
    ("particles.cell_size=0.05", "particles.cell_size"),
    ("terrain.roughness={kind=\"gaussian\", rms=0.005, correlation_length=0.1}", "terrain.roughness"),
    ("bulldozing.enabled=true", "bulldozing.enabled"),
    ("particles.bin_width=0.1", "particles.bin_width"),
])
def test_what_the_particle_traverse_cannot_take_is_refused_naming_the_field(override, field):
    with pytest.raises(InputError) as error:
        prepare_run(SCENE, LEVEL + [override])
    assert error.value.field == field
