"""The transient traverse: in steady state it reproduces the equilibrium solve and eq 2's rut; bulldozing conserves
volume; a run can be stopped cleanly."""

from __future__ import annotations

import numpy as np
import pytest

from terrasim.kernels.registry import get_backend
from terrasim.scene.scene import load_scene
from terrasim.simulation.traverse import run_traverse
from terrasim.simulation.vehicle_models import grid_wheel_models
from terrasim.vehicle.equilibrium import VehicleSolver
from terrasim.vehicle.geometry import Layout

CELL = 0.0075  # m, R/20: a short, cheap traverse
SAMPLES = 8  # sub-cells per cell: a traverse advancing whole cells locks onto one phase of the ~3 mm exit contact,
# whose aliasing with 2 samples at R/20 moves T_D by ~5 %; with 8 it is ~0.3 % (kernels/README.md)
# The rear wheel enters the front's rut after one wheelbase (0.5 m). Until then it sinks in virgin soil, the
# vehicle pitches and shares its load otherwise, and the front leaves a shallower rut (21.3 mm, not 22.0): the rear
# meets that rut first, then the step where the front's changed (0.85-1.0 m travelled, T_D -10 % .. +8 %), and
# runs in the front's steady rut from ~1.02 m on (T_D constant to 1e-6). So the run goes 1.25 m.
OVERRIDES = [f"terrain.cell_size={CELL}", "terrain.length=2.3", "run.distance=1.25", f"run.samples={SAMPLES}"]
STEADY_FROM = 1.05  # m travelled


@pytest.fixture(scope="module")
def traverse():
    scene = load_scene("muro1997-4wd", OVERRIDES)
    return scene, run_traverse(scene, get_backend("warp"))


def test_traverse_settles_to_the_equilibrium_solve(traverse):
    """Issue 5: once the rear wheel runs in the front wheel's rut, T_D settles to the memory-mode equilibrium of the
    same vehicle, grid and slip within 2 % (once the rear runs in the front's steady rut, ``STEADY_FROM``)."""
    scene, result = traverse
    series = result.timeseries
    steady = series[series["distance_m"] > STEADY_FROM]
    assert len(steady) > 10 and (steady["status"] == "ok").all()
    assert np.ptp(steady["effective_effort_N"]) < 0.02 * abs(steady["effective_effort_N"].mean())  # settled
    vehicle = scene.vehicle
    front, rear = grid_wheel_models(get_backend("warp"), vehicle, scene.soils[0], scene.soils[0], CELL, "memory",
                                    samples=SAMPLES)
    equilibrium = VehicleSolver(vehicle, Layout("4WD"), front, rear).solve(scene.spec.terrain.slope, scene.spec.drive.slip)
    assert equilibrium.ok
    np.testing.assert_allclose(steady["effective_effort_N"].mean(), equilibrium.effort, rtol=0.02)
    np.testing.assert_allclose(steady["front_load_N"].mean(), equilibrium.front_load, rtol=0.02)


def test_rut_behind_the_rear_wheel_is_eq_2(traverse):
    """Issue 5: in steady state the rut the front wheel leaves is s_f - u_f, and the rut behind the rear wheel is
    s = s_f - u_f + s_r - u_r of eq 2, from the sinkages and recoveries each step recorded. Measured: 3e-5 and 4e-5
    relative; held to 1e-3 (a rut of s_r + u_r, or without the rear's slip sinkage, misses by 0.5 % and 10 %)."""
    scene, result = traverse
    series = result.timeseries
    steady = series[series["distance_m"] > STEADY_FROM]
    rut = result.height_initial - result.final_state["height"]
    x = (np.arange(rut.shape[1]) + 0.5) * result.cell_size
    centre = rut.shape[0] // 2
    for axle, term in (("front", steady["sinkage_front_m"] - steady["recovery_front_m"]),
                       ("rear", steady["sinkage_front_m"] - steady["recovery_front_m"] + steady["sinkage_rear_m"]
                        - steady["recovery_rear_m"])):
        # the columns whose exit the axle passed while steady (the front's are not yet under the rear)
        passed = (x > steady[f"{axle}_x_m"].iloc[0] - 0.02) & (x < steady[f"{axle}_x_m"].iloc[-1] - 0.05)
        assert passed.sum() >= 10
        np.testing.assert_allclose(rut[centre, passed], term.mean(), rtol=1e-3, err_msg=axle)


def test_bulldozing_conserves_volume():
    """With bulldozing on, the soil that is not compacted reappears on the berms: deposited = displaced (1e-6
    relative: the heights are float32), and the net volume change of the terrain is minus the compacted share."""
    scene = load_scene("muro1997-4wd", OVERRIDES + ["bulldozing.enabled=true", "bulldozing.compaction_fraction=0.6",
                                                   "bulldozing.ahead_fraction=0.2", "run.distance=0.1"])
    result = run_traverse(scene, get_backend("warp"))
    volume = result.volume
    assert volume["bulldozing"] and volume["displaced_volume_m3"] > 0.0
    assert abs(volume["balance_error_m3"]) < 1e-6 * volume["displaced_volume_m3"]
    np.testing.assert_allclose(volume["displaced_volume_m3"], 0.4 * volume["rut_volume_m3"], rtol=1e-6)
    assert volume["volume_above_initial_m3"] > 0.0  # berms stand above the original surface


def test_steepening_slope_stops_the_4wd():
    """The 4WD on a slope that steepens from 0 to 0.35 rad stops, immobilised, once T_D < 0 (beyond beta_max)."""
    scene = load_scene("4wd-steepening-slope", ["terrain.cell_size=0.0075", "run.step_length=0.05"])
    result = run_traverse(scene, get_backend("warp"))
    assert result.status == "immobilised" and "cannot climb" in result.reason
    last = result.timeseries.iloc[-1]
    assert last["effective_effort_N"] < 0.0 < result.timeseries.iloc[0]["effective_effort_N"]
    assert 0.15 < last["slope_rad"] < 0.3  # the analytic beta_max of this 4WD is 0.2 rad


def test_a_stop_request_ends_the_run_incomplete():
    scene = load_scene("muro1997-4wd", OVERRIDES)
    calls = {"n": 0}

    def stop():
        calls["n"] += 1
        return calls["n"] >= 3

    result = run_traverse(scene, get_backend("warp"), should_stop=stop)
    assert result.status == "interrupted" and len(result.timeseries) == 3


def test_the_summary_reports_the_steady_state_only_past_the_start_up(traverse):
    """The run summary's steady_* values are means from 2 D + R travelled (the rear wheel's entry in the front's
    steady rut), where T_D no longer moves; a run that ends before that says so (steady_reached false)."""
    from terrasim.simulation.outputs import steady_start

    scene, result = traverse
    solved = result.timeseries[result.timeseries["status"] == "ok"]
    start, reached = steady_start(scene, solved)
    vehicle = scene.vehicle
    assert reached and start == pytest.approx(2 * vehicle.wheelbase + vehicle.rear_wheel.radius)
    steady = solved[solved["distance_m"] >= start]
    assert np.ptp(steady["effective_effort_N"]) < 1e-3 * abs(steady["effective_effort_N"].mean())
    start_short, reached_short = steady_start(scene, solved[solved["distance_m"] < 0.85])
    assert not reached_short and start_short == pytest.approx(solved["distance_m"].iloc[len(solved[solved["distance_m"] < 0.85]) // 2])


def test_a_vehicle_that_cannot_pull_on_level_ground_is_not_said_to_fail_a_slope(tmp_path, capsys):
    """Issue 35: T_D < 0 on level ground reads "cannot pull on level ground", not "cannot climb this slope" (the
    RWD at zero slip: its towed front wheel's resistance exceeds the rear wheel's thrust)."""
    from terrasim.cli import main

    code = main(["run", "muro1997-rwd", "--out", str(tmp_path / "run"), "--quiet", "--set", "terrain.slope=0",
                 "--set", "drive.slip=0.0", "--set", "run.stop_when_immobilised=true"])
    printed = capsys.readouterr().out
    assert code == 0 and "immobilised" in printed
    assert "cannot pull on level ground" in printed and "slope" not in printed.split("(")[1]


def test_a_run_cut_short_by_max_steps_says_so(tmp_path, capsys):
    """Issue 35: a ``--max-steps`` run is not reported "complete": its status is ``max-steps`` and the line says how
    many of the scene's steps it ran."""
    from terrasim.cli import main
    from terrasim.io import read_json

    code = main(["run", "muro1997-4wd", "--out", str(tmp_path / "run"), "--quiet", "--max-steps", "3"])
    printed = capsys.readouterr().out
    summary = read_json(tmp_path / "run" / "summary.json", "summary", "JSON")
    assert code == 0 and summary["status"] == "max-steps" and summary["complete"]
    assert "max-steps" in printed and "3 of 400 steps" in printed and ": complete" not in printed


def test_a_traverse_stepped_checkpointed_and_resumed_gives_the_uninterrupted_rows():
    """``Traverse`` steps the run; its checkpoint after 6 steps, resumed in a new ``Traverse``, reaches the rows,
    frames and final terrain of the run that never stopped, bit for bit (the state it carries is all there is)."""
    from terrasim.simulation.traverse import Traverse

    scene = load_scene("muro1997-4wd", OVERRIDES + ["run.distance=0.09", "run.frame_every=4"])
    backend = get_backend("warp")
    whole = run_traverse(scene, backend)
    first = Traverse(scene, backend)
    for _ in range(6):
        first.step()
    assert not first.done and first.state.worlds == 1 and first.state.terrain.worlds == 1
    resumed = Traverse.resume(scene, backend, first.checkpoint())
    while not resumed.done:
        resumed.step()
    result = resumed.result()
    assert result.status == whole.status == "complete" and len(result.timeseries) == len(whole.timeseries) == 13
    np.testing.assert_array_equal(result.timeseries.select_dtypes("number").to_numpy(),
                                  whole.timeseries.select_dtypes("number").to_numpy())
    np.testing.assert_array_equal(result.frames_height, whole.frames_height)
    np.testing.assert_array_equal(result.final_state["height"], whole.final_state["height"])
