"""``terrasim run`` with ``run.model = "particles"``: the paper's 4WD vehicle in the particle soil (MLS-MPM sand) on a
short traverse at a coarse lattice (2 cm, about 24 000 particles, Warp's CPU): the run's files as a grid run's, each
wheel carried by the sand under its axle's load, the load transfer of eq 9 under the drawbar pull (and its static
split on a slope), the rut the particles' surface shows, and what it refuses."""

import dataclasses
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
    summary = run_scene(SCENE, out, overrides=LEVEL, show_progress=False, render="image", report=True)
    return out, summary, pd.read_parquet(out / "timeseries.parquet")


def test_a_particle_run_writes_a_runs_files_and_renders(level_run):
    out, summary, series = level_run
    assert summary["complete"] and summary["particles"]["particles"] > 10_000
    cell = summary["particles"]["cell_size"]  # eq. B2 at both rims: every centre a clearance (0.25 h) outside
    assert all(depth <= -0.25 * cell * (1.0 - 1e-3) for depth in summary["particles"]["deepest_inside_rim_m"])
    for name in ("timeseries.csv", "frames.npz", "terrain_final.npz", "summary.json", "particles.png"):
        assert (out / name).stat().st_size > 0, name
    assert summary["rendered"] and all(len(paths) for paths in summary["rendered"].values())
    page = summary["report"].read_text(encoding="utf-8")
    assert "particle bin (length, width, depth)" in page and "lattice spacing" in page  # the bin it ran, not the grid
    frames = np.load(out / "frames.npz")
    final = np.load(out / "terrain_final.npz")
    assert frames["height_m"].shape[1:] == final["height_m"].shape == final["height_initial_m"].shape
    assert np.isfinite(series["effective_effort_N"]).all() and (series["status"] == "ok").all()
    # the drive's time: rows a window apart from the first, the travel V t
    assert series["distance_m"].iloc[-1] == pytest.approx(0.02, abs=0.005)
    assert np.diff(series["time_s"]).min() > 0.0 and series["time_s"].iloc[0] < 0.1
    # the track where render draws the wheels: the bin's middle on the scene's track line
    y = final["origin_m"][1] + (np.arange(final["height_m"].shape[0]) + 0.5) * float(final["cell_size_m"])
    track = json.loads((out / "summary.json").read_text())["track_y_m"]
    assert y.min() < track < y.max() and abs(0.5 * (y.min() + y.max()) - track) < 1e-9


def test_each_wheel_is_carried_by_the_sand_under_its_axle_load(level_run):
    """Free vertically, each wheel settles where the sand's vertical force equals its axle's load (force balance,
    within 5 % over the last rows)."""
    _, _, series = level_run
    last = series.iloc[-4:]
    for axle in ("front", "rear"):
        assert last[f"vertical_{axle}_N"].mean() == pytest.approx(last[f"{axle}_load_N"].mean(), rel=0.05)
        assert (series[f"sinkage_{axle}_m"] > 0.0).all()


def test_the_drawbar_pull_at_the_hitch_moves_load_to_the_rear_axle_by_eq_9(level_run):
    """On level ground with the axles level (theta ~ 0), eq 9 gives W_f = W (1/2 - e) - H T_D / D: each row's front
    load is that of the row before's pull, within 1 % of W."""
    _, _, series = level_run
    from terrasim.scene.scene import load_scene

    vehicle = load_scene(SCENE, LEVEL).vehicle
    assert (series["effective_effort_N"] > 0.0).all()
    expected = vehicle.weight * (0.5 - vehicle.eccentricity) - vehicle.pull_height * series["effective_effort_N"] \
        / vehicle.wheelbase
    assert np.abs(series["front_load_N"].iloc[1:].to_numpy() - expected.iloc[:-1].to_numpy()).max() \
        < 0.01 * vehicle.weight


def test_on_a_slope_the_static_front_load_loses_w_sin_beta_h_over_d():
    """Before any pull, eq 9 on a slope beta: W_f = W cos(beta) (1/2 - e) - W sin(beta) h_g / D."""
    from terrasim.scene.scene import load_scene
    from terrasim.simulation.particle_traverse import ParticleTraverse

    scene = load_scene(SCENE, LEVEL + ["terrain.slope=0.2"])
    vehicle, beta = scene.vehicle, 0.2
    expected = vehicle.weight * (np.cos(beta) * (0.5 - vehicle.eccentricity)
                                 - np.sin(beta) * vehicle.cg_height / vehicle.wheelbase)
    traverse = ParticleTraverse(scene)
    assert traverse.front_load == pytest.approx(expected, rel=1e-9)
    assert traverse.model.gravity[0] < 0.0  # climbing +x: gravity pulls back down the slope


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


def test_a_towed_front_wheel_turns_freely_lagging_its_rolling_speed_and_resists(tmp_path):
    """RWD: the towed front wheel spins under the soil's moment alone, so its mean moment over a row is ~0 (against
    the driven rear's); pushed through the sand it turns slower than it rolls (a skid, i < 0) and its axle resists
    (T_f < 0) while the rear pulls (T_r > 0)."""
    run_scene("muro1997-rwd", tmp_path, overrides=LEVEL[:2] + ["run.distance=0.012", "particles.cohesion=14850"],
              show_progress=False)
    series = pd.read_parquet(tmp_path / "timeseries.parquet")
    last = series.iloc[-3:]
    assert np.abs(last["torque_front_Nm"]).max() < 0.02 * last["torque_rear_Nm"].mean()
    assert (-0.5 < last["slip_front"]).all() and (last["slip_front"] < 0.0).all()
    assert (last["effort_front_N"] < 0.0).all()
    assert (last["effort_rear_N"] > 0.0).all()


@pytest.mark.parametrize("override, field", [
    ("particles.wheel_inertia=0", "particles.wheel_inertia"),
    ("particles.cell_size=0.05", "particles.cell_size"),
    ("terrain.roughness={kind=\"gaussian\", rms=0.005, correlation_length=0.1}", "terrain.roughness"),
    ("bulldozing.enabled=true", "bulldozing.enabled"),
    ("particles.bin_width=0.1", "particles.bin_width"),
    ("particles.young_modulus=1e5", "particles.young_modulus"),
    ("particles.cell_size=0.0002", "particles.cell_size"),  # billions of particles: more than the machine holds
])
def test_what_the_particle_traverse_cannot_take_is_refused_naming_the_field(override, field):
    with pytest.raises(InputError) as error:
        prepare_run(SCENE, LEVEL + [override])
    assert error.value.field == field


def test_a_braked_run_at_a_deep_skid_is_taken():
    prepare_run("muro1997-4wb", LEVEL + ["drive.slip=-0.6"])  # the rig's own slip convention: 1 - 1/(1 + i) = -1.5


def test_a_run_cut_off_resumes_from_its_checkpoint_to_the_uncut_run(level_run, tmp_path, monkeypatch):
    """A particle run interrupted mid-drive (in its third row) leaves its checkpoint (every particle's state, the
    rows and frames: every 2 rows here); a plain run does not overwrite the unfinished one; ``--resume`` goes on from
    it (here to the fourth row, ``max_steps``) and writes the uncut run's rows, exactly (Warp on the CPU), and removes
    the checkpoint."""
    from terrasim.simulation import checkpoints
    from terrasim.simulation.particle_traverse import ParticleTraverse

    out, _, series = level_run
    folder, row_of = tmp_path / "cut", ParticleTraverse._row

    def cut(self, row, records):
        if row == 2:
            raise KeyboardInterrupt
        return row_of(self, row, records)

    monkeypatch.setattr(ParticleTraverse, "_row", cut)
    with pytest.raises(KeyboardInterrupt):
        run_scene(SCENE, folder, overrides=LEVEL, show_progress=False, checkpoint_every=2)
    monkeypatch.setattr(ParticleTraverse, "_row", row_of)
    assert checkpoints.exists(folder)
    with pytest.raises(InputError, match="--resume"):
        run_scene(SCENE, folder, overrides=LEVEL, show_progress=False)
    monkeypatch.setattr(ParticleTraverse, "_set_down", lambda *_: pytest.fail("a resumed run settles again"))
    summary = run_scene(SCENE, folder, overrides=LEVEL, show_progress=False, resume=True, checkpoint_every=2,
                        max_steps=4)
    assert summary["complete"] and not checkpoints.exists(folder)
    resumed = pd.read_parquet(folder / "timeseries.parquet")
    assert len(resumed) == 4
    pd.testing.assert_frame_equal(resumed, series.iloc[:4])
    uncut, again = np.load(out / "frames.npz"), np.load(folder / "frames.npz")
    assert len(again["time_s"]) == 2  # the settled sand's (carried by the checkpoint: no settling here) and the end's
    np.testing.assert_array_equal(again["height_m"][0], uncut["height_m"][0])


def test_a_checkpoint_of_other_steps_is_refused_naming_what_differs():
    """A checkpoint whose plan (particle count, time step, steps a row, bin, bodies, backend, device) is not this
    run's, written by another version of the same scene, is an ``InputError`` on --resume naming the field, as is
    one holding more rows than ``--max-steps`` asks for."""
    from terrasim.simulation.particle_traverse import ParticleCheckpoint, ParticleTraverse

    scene, _ = prepare_run(SCENE, LEVEL)
    traverse = ParticleTraverse(scene, max_steps=3)
    plan = traverse.plan(1000)
    saved = ParticleCheckpoint(2, {}, [], [], np.zeros((1, 1)), 0.1, 0.3, 1000.0, np.zeros(2), 1.0,
                               dict(plan, dt=2.0 * plan["dt"]))
    with pytest.raises(InputError, match="it holds dt = ") as error:
        traverse._check_resume(saved, 1000)
    assert error.value.field == "--resume"
    with pytest.raises(InputError, match=">= 4, the rows its checkpoint holds") as error:
        traverse._check_resume(dataclasses.replace(saved, step=4, plan=plan), 1000)
    assert error.value.field == "--max-steps"
