"""SCM's time-stepped vehicle traverse (``run.model = "scm"``, ``simulation/scm_traverse.py``): a wheel of the vehicle
is the single-wheel rig's wheel, the body's balance, a towed wheel's zero torque, the rear wheel on the front's
pressed soil, the slope's share of the pull, resume, the run's files, and the input it refuses."""

import math
from pathlib import Path

import numpy as np
import pytest

from terrasim.errors import InputError
from terrasim.scene.scene import load_scene
from terrasim.simulation.scm_traverse import ScmTraverse, run_scm_traverse

SCM = ['run.model="scm"', 'terrain.soil="muro1997-loose-scm"', "terrain.length=1.2"]
# the pull and the wheels' horizontal forces on G's line: no load transfer but the torques'
NO_TRANSFER = ["vehicle.pull_height=0.0", "vehicle.cg_height=0.0"]


def _scene(name="muro1997-4wd", *overrides):
    return load_scene(name, [*SCM, *overrides])


def _steady(result, after: float):
    series = result.timeseries
    return series[series.distance_m > after].mean(numeric_only=True)


def test_a_vehicle_wheel_is_the_rigs_wheel_at_its_load(front_soil):
    """With no pull's load transfer and e = 0, the front wheel of the 4WD vehicle on level soil at slip 0.2 gives the
    single-wheel rig's drawbar pull, torque and sinkage at the same load within 3 % (the body's heave and pitch, the
    two wheels on one grid: the rig's wheel)."""
    from terrasim.analytic.scm import scm_soil_under_law
    from terrasim.simulation.scm_rig import ScmRig

    scene = _scene("muro1997-4wd", "terrain.slope=0.0", "vehicle.eccentricity=0.0", "drive.slip=0.2",
                   "run.distance=0.3", "terrain.cell_size=0.01", *NO_TRANSFER)
    traverse = ScmTraverse(scene)
    steady = _steady(run_scm_traverse(scene), 0.15)  # past the torques' load transfer settling
    load = steady.front_load_N / 2
    rig = ScmRig(scm_soil_under_law(scene.soils[0]), scene.vehicle.front_wheel, load=load, slips=(0.2,),
                 cell_size=0.01, speed=traverse.speed).run(duration=0.3 / traverse.speed).steady.iloc[0]
    assert steady.effort_front_N / 2 == pytest.approx(rig.drawbar_pull_N, rel=0.03)
    assert steady.torque_front_Nm / 2 == pytest.approx(rig.torque_Nm, rel=0.03)  # an axle of two wheels
    assert steady.sinkage_front_m == pytest.approx(rig.sinkage_m, rel=0.03)


def test_level_and_without_pull_the_front_axle_carries_w_half_less_e():
    """Muro's static split (docs/model.md §6.1): on level ground with the horizontal forces on G's line and little
    torque (zero slip), the axles carry W (1/2 - e) and W (1/2 + e), together W, within 2 %."""
    e = 1.0 / 6.0
    scene = _scene("muro1997-4wd", "terrain.slope=0.0", f"vehicle.eccentricity={e}", "drive.slip=0.0",
                   "run.distance=0.1", "terrain.cell_size=0.01", *NO_TRANSFER)
    steady = _steady(run_scm_traverse(scene), 0.05)
    weight = scene.vehicle.weight
    assert steady.front_load_N + steady.rear_load_N == pytest.approx(weight, rel=0.01)
    assert steady.front_load_N == pytest.approx(weight * (0.5 - e), rel=0.02)


def test_on_a_slope_the_loads_carry_w_cos_beta_and_the_pull_loses_w_sin_beta():
    """Driving up 8 degrees instead of level at the same slip: the axle loads sum to W cos beta (1 %), and the
    effective effort T = 2 sum F_x - W sin beta falls by W sin beta within 10 % (the wheels' own pull changes only
    with their normal loads, by the 1 - cos beta they lose)."""
    efforts = {}
    for degrees in (0.0, 8.0):
        scene = _scene("muro1997-4wd", f"terrain.slope={math.radians(degrees)}", "vehicle.eccentricity=0.0",
                       "drive.slip=0.2", "run.distance=0.1", "terrain.cell_size=0.01", *NO_TRANSFER)
        steady = _steady(run_scm_traverse(scene), 0.05)
        weight = scene.vehicle.weight
        beta = math.radians(degrees)
        assert steady.front_load_N + steady.rear_load_N == pytest.approx(weight * math.cos(beta), rel=0.01)
        efforts[degrees] = steady.effective_effort_N
    assert efforts[0.0] - efforts[8.0] == pytest.approx(weight * math.sin(math.radians(8.0)), rel=0.10)


def test_a_towed_wheel_rolls_where_the_rigs_torque_changes_sign(front_soil):
    """RWD: the towed front wheel's spin (backward Euler on it) settles where the soil's moment on it vanishes: its
    slip lies between two slips at which the single-wheel rig, at the towed wheel's load, needs a braking and a
    driving torque (-3 % and +1 %); the same spin within 0.5 % whatever its inertia (0.05 and 5 kg m^2: the light
    wheel's bracket, dt R (1 + tan phi) 4 m g / I_w, is 100 times wider, its 2^-16 of it 0.2 % of the spin)."""
    from terrasim.analytic.scm import scm_soil_under_law
    from terrasim.simulation.scm_rig import ScmRig

    slips = {}
    for inertia in (0.05, 5.0):
        scene = _scene("muro1997-rwd", "terrain.slope=0.0", "vehicle.eccentricity=-0.1", "drive.slip=0.2",
                       "run.distance=0.1", "terrain.cell_size=0.01", f"scm.wheel_inertia={inertia}", *NO_TRANSFER)
        traverse = ScmTraverse(scene)
        steady = _steady(run_scm_traverse(scene), 0.05)
        slips[inertia] = steady.slip_front
    torque = ScmRig(scm_soil_under_law(scene.soils[0]), scene.vehicle.front_wheel, load=steady.front_load_N / 2,
                    slips=(-0.03, 0.01), cell_size=0.01, speed=traverse.speed).run(duration=1.0).steady
    braking, driving = torque.sort_values("slip").torque_Nm
    assert braking < 0.0 < driving
    assert -0.03 < slips[5.0] < 0.01
    assert 1.0 - slips[0.05] == pytest.approx(1.0 - slips[5.0], rel=5e-3)


def test_the_rear_wheel_meets_the_soil_the_front_pressed():
    """On one node grid the rear wheel runs in the front's rut, over nodes that remember their plastic sinkage and
    yield pressure (zero slip, e = 0, no pull's transfer: nearly equal loads): as a second pass on SCM's soil it
    sinks further than the first, but by less than the first sank (the nodes reload elastically to their yield
    pressure, then follow Bekker's curve from their total sinkage), and it rolls against less resistance (the
    compaction is done)."""
    scene = _scene("muro1997-4wd", "terrain.slope=0.0", "vehicle.eccentricity=0.0", "drive.slip=0.0",
                   "run.distance=0.7", "terrain.length=1.6", "terrain.cell_size=0.01", *NO_TRANSFER)
    steady = _steady(run_scm_traverse(scene), 0.6)  # the rear past the front's start-up rut
    assert steady.rear_load_N == pytest.approx(steady.front_load_N, rel=0.1)
    assert 0.1 * steady.sinkage_front_m < steady.sinkage_rear_m - steady.sinkage_front_m < steady.sinkage_front_m
    assert steady.effort_rear_N > steady.effort_front_N + 0.1 * abs(steady.effort_front_N)


def test_a_resumed_scm_run_is_the_run_never_stopped(tmp_path):
    """A checkpoint taken mid-run, written to its file and read back (``simulation.checkpoints``), resumed gives
    the time series and terrain of the uninterrupted run."""
    from terrasim.simulation import checkpoints

    scene = _scene("muro1997-4wd", "run.distance=0.06", "terrain.cell_size=0.01")
    whole = run_scm_traverse(scene)
    saved = []
    run_scm_traverse(scene, on_checkpoint=saved.append, checkpoint_every=2, should_stop=lambda: len(saved) >= 1)
    checkpoints.save(tmp_path, scene.digest(), saved[0])
    resumed = run_scm_traverse(scene, resume=checkpoints.load(tmp_path, scene.digest()))
    assert resumed.status == whole.status == "complete"
    np.testing.assert_array_equal(resumed.timeseries.effective_effort_N, whole.timeseries.effective_effort_N)
    np.testing.assert_array_equal(resumed.final_state["height"], whole.final_state["height"])


def test_an_scm_run_writes_a_runs_files_and_renders(tmp_path):
    """``terrasim run`` with run.model = scm: a complete run folder (on the scene's backend's device), the rut
    below the initial surface where the wheels passed, and ``render``'s rut image."""
    from terrasim.render.job import render_run
    from terrasim.simulation.run import run_scene

    out = tmp_path / "scm"
    summary = run_scene("muro1997-4wd", out, overrides=[*SCM, "run.distance=0.05", "terrain.cell_size=0.01"],
                        show_progress=False)
    assert summary["complete"] and summary["backend"]["name"] == "warp"  # the scene's: its device steps it
    with np.load(out / "terrain_final.npz") as data:
        assert data["rut_depth_m"].max() > 0.005 and data["rut_depth_m"].min() >= -1e-9
    assert Path(render_run(out, products="image")["image"]).is_file()


@pytest.mark.parametrize("override, field", [
    ("scm.time_step=0.009", "scm.time_step"),
    ("drive.soil_mode=\"paper\"", "drive.soil_mode"),
    ("bulldozing.enabled=true", "bulldozing.enabled"),
    ("scene=4wd-steepening-slope", "terrain.slope_profile"),
    ("vehicle.inline={name='short', units='SI', weight=5880, wheelbase=0.27, wheels_per_axle=2, eccentricity=0.0, "
     "cg_height=0.2, pull_offset=0.5, pull_height=0.35, speed=0.0707, front_wheel={radius=0.15, width=0.1}, "
     "rear_wheel={radius=0.075, width=0.1}}", "vehicle.wheelbase"),  # the wheels' device windows would overlap
    ("vehicle.cg_height=0.0", None),  # accepted
])
def test_what_scms_traverse_cannot_take_is_refused_naming_the_field(override, field):
    """(Table 1's Muro soil, converted to SCM's parameters with K 5e8 and R 3e4.)"""
    name, overrides = "muro1997-4wd", [override]
    if override.startswith("scene="):
        name, overrides = override.removeprefix("scene="), []
    scene = load_scene(name, ['run.model="scm"', *overrides])
    if field is None:
        ScmTraverse(scene)
        return
    with pytest.raises(InputError) as error:
        ScmTraverse(scene)
    assert error.value.field == field


@pytest.mark.parametrize("layout, slip, forces, lengths", [("4WD", 0.2, 1e-4, 1e-5), ("RWD", 0.2, 3e-3, 1e-4),
                                                            ("FWB", -0.1, 3e-3, 1e-4)])
def test_the_device_traverse_gives_the_hosts_numbers(backend, layout, slip, forces, lengths):
    """Warp and Taichi step the same traverse on their device (float32) as the host (float64): every row's axle
    loads and efforts within ``forces`` of W, the sinkages and the final terrain within ``lengths`` [m]. Both
    wheels driven or braked, float32's rounding: measured 1e-5 W and 3e-7 m (4WD). With a towed wheel (its spin by
    the schedule's candidates on the device, bisection on the host, both to 2^-16 of the bracket; a spin that sits
    on a step of the soil's moment takes either side by a rounding): measured 1.4e-3 W and 5e-5 m."""
    if backend.name == "numpy":
        pytest.skip("the host traverse is NumPy's")
    scene = _scene("muro1997-4wd", f'drive.layout="{layout}"', f"drive.slip={slip}", "run.distance=0.05",
                   "terrain.cell_size=0.01", "scm.wheel_inertia=0.2")
    host, device = (run_scm_traverse(scene, b) for b in (None, backend))
    assert device.status == host.status and len(device.timeseries) == len(host.timeseries)
    weight = scene.vehicle.weight
    for column in ("front_load_N", "rear_load_N", "effort_front_N", "effort_rear_N", "effective_effort_N"):
        np.testing.assert_allclose(device.timeseries[column], host.timeseries[column], atol=forces * weight,
                                   err_msg=column)
    for column in ("sinkage_front_m", "sinkage_rear_m"):
        np.testing.assert_allclose(device.timeseries[column], host.timeseries[column], atol=lengths, err_msg=column)
    np.testing.assert_allclose(device.final_state["height"], host.final_state["height"], atol=lengths)


def test_a_resumed_device_traverse_is_the_run_never_stopped():
    """On a device (Warp's CPU) a checkpoint mid-run resumed gives the uninterrupted run's rows and terrain."""
    from terrasim.kernels.registry import get_backend

    backend = get_backend("warp", "cpu")
    scene = _scene("muro1997-4wd", "run.distance=0.04", "terrain.cell_size=0.01")
    whole = run_scm_traverse(scene, backend)
    saved = []
    run_scm_traverse(scene, backend, on_checkpoint=saved.append, checkpoint_every=2,
                     should_stop=lambda: len(saved) >= 1)
    resumed = run_scm_traverse(scene, backend, resume=saved[0])
    np.testing.assert_array_equal(resumed.timeseries.effective_effort_N, whole.timeseries.effective_effort_N)
    np.testing.assert_array_equal(resumed.final_state["height"], whole.final_state["height"])
