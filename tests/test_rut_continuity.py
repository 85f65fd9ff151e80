"""Issue 35: the rut a traverse leaves is continuous where a wheel's exit point jumps (a soil boundary changes the
rebound, so the exit angle, in one step), and the braked vehicle's rear wheel, meeting that rut, sinks continuously.

Each wheel writes its rut over the stretch its exit point passed since its last write. Before the fix a step wrote
``(exit - step, exit)``: where the exit point jumped forward (the front wheel's rebound drops ~30x entering softer
soil) a row of cells between two steps was never pressed, a ridge at the original height across the rut
(``rwd-soft-patch``, x = 0.9975 m). The rear wheel then met the ridge: its sinkage, measured from the highest
surface it touches, switched between ~0.5 mm and the whole rut depth from step to step (``fwb-descent``).
"""

from __future__ import annotations

import numpy as np
import pytest
from terrasim.kernels.grid_wheel import GridWheel
from terrasim.kernels.registry import get_backend

from terrasim.scene.scene import load_scene
from terrasim.simulation.batch import run_batch_traverse
from terrasim.simulation.traverse import run_traverse

CELL = 0.01  # m, R/15: a cheap traverse
PATCH = (0.75, 2.0)  # m: the braked front wheel enters the patch after 0.09 m, the rear after 0.59 m
# The patch's soil is Muro's loose soil (Table 1, front) with its unloading moduli doubled: the same rut depth, but
# a rebound 2**(1/n_r) = 54 times smaller, so the exit point of the 4WB's braked front wheel jumps forward by ~12 mm
# as it enters the patch (more than a cell), with no step in the rut for the rear wheel to meet.
STIFF_REBOUND = """name = "stiff-rebound"
description = "Muro 1997 loose soil with the unloading moduli doubled (a test soil)"
units = "paper"
[loading]
k_c = 85.9
k_phi = 9.85
n = 0.554
[unloading]
k_c = 360.0
k_phi = 98.6
n = 0.174
[shear]
m_c = 0.0
m_f = 0.434
a = 2.66
[slip_sinkage]
c0 = 3.58e-3
c1 = 0.773
c2 = 1.446
"""
OVERRIDES = [f"terrain.cell_size={CELL}", "terrain.length=1.9", "terrain.slope=-0.08726646259971647",
             "terrain.features=[]", "run.distance=0.95", "drive.slip=-0.10", 'drive.layout="4WB"']


@pytest.fixture(scope="module")
def braked_traverse(tmp_path_factory):
    """The traverse, with every stretch each wheel wrote its rut over (recorded around ``GridWheel.leave_rut``)."""
    soil = tmp_path_factory.mktemp("soil") / "stiff-rebound.toml"
    soil.write_text(STIFF_REBOUND)
    patches = f'terrain.patches=[{{soil="{soil}", x=[{PATCH[0]}, {PATCH[1]}]}}]'
    scene = load_scene("fwb-descent", OVERRIDES + [patches])
    calls = []
    leave_rut = GridWheel.leave_rut

    def recording(wheel, solution, **options):
        calls.append(tuple(map(float, options["passed"])))
        return leave_rut(wheel, solution, **options)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(GridWheel, "leave_rut", recording)
        result = run_traverse(scene, get_backend("warp"))
    written = {"front": calls[0::2], "rear": calls[1::2]}  # a step writes the front wheel's rut, then the rear's
    return scene, result, written


def test_each_wheel_writes_its_rut_without_gaps(braked_traverse):
    """Each wheel's stretches tile the track: each starts exactly where the one before ended (before the fix the
    front's left 4 mm gaps at the patch, where its exit angle changed between steps)."""
    _, result, written = braked_traverse
    assert result.status == "complete", result.reason
    for wheel, stretches in written.items():
        assert len(stretches) == len(result.timeseries) - 1, wheel
        starts, ends = np.array(stretches).T
        assert np.all(ends >= starts), wheel
        np.testing.assert_array_equal(starts[1:], ends[:-1], err_msg=wheel)


@pytest.fixture(scope="module")
def batched(braked_traverse):
    """The same traverse as ``terrasim run`` steps it (the batched traverse, a batch of one), with the classic
    run's written stretches (the two write the same stretches: the checks below hold for both)."""
    scene, _, written = braked_traverse
    return scene, run_batch_traverse(scene, get_backend("warp")), written


@pytest.fixture(params=["classic", "batched"])
def traverse_run(request, braked_traverse, batched):
    return braked_traverse if request.param == "classic" else batched


def test_no_cell_row_of_the_track_is_left_unpressed(traverse_run):
    """Every cell row of the rut carried a wheel: no ridge at the original height stands across it. Checked on the
    front wheel's rut before the rear wheel reaches it (a frame with the rear wheel short of the patch), whose
    rut is deeper than 25 mm everywhere, and on the final rut (``pressure_max`` > 0 from the front wheel's first
    exit to the rear wheel's last)."""
    _, result, written = traverse_run
    x = (np.arange(result.height_initial.shape[1]) + 0.5) * result.cell_size
    centre = result.height_initial.shape[0] // 2
    frame = np.flatnonzero(result.frames_rear_x < PATCH[0] - 0.2)[-1]
    front_rut = (result.height_initial - result.frames_height[frame])[centre]
    ahead_of_rear = (x > written["front"][0][0] + CELL) & (x < result.frames_front_x[frame] - 0.05)
    assert ahead_of_rear.sum() > 20 and np.any(x[ahead_of_rear] > PATCH[0] + 0.1)
    assert front_rut[ahead_of_rear].min() > 0.025
    track = (x > written["front"][0][0] + CELL) & (x < written["rear"][-1][1] - CELL)
    assert np.all(result.final_state["pressure_max"][centre, track] > 0.0)


def test_the_rear_wheel_sinks_continuously_and_leaves_the_rut_of_eq_2(traverse_run):
    """The braked rear wheel, once in the front wheel's rut, sinks a few mm into it, never by the rut's depth, and
    its sinkage moves by less than 3 mm a step (a ridge made it read the whole rut depth, ~31 mm, and back: its
    sinkage counts from the highest surface it touches; the 2 mm it moves here is the rut's step where the front
    wheel sank deeper on the patch)."""
    _, result, _ = traverse_run
    series = result.timeseries
    in_rut = series[series["rear_x_m"] > series["front_x_m"].iloc[0] + 0.05]  # past the ledge where the rut starts
    assert len(in_rut) > 20
    sinkage = in_rut["sinkage_rear_m"].to_numpy()
    assert np.all(sinkage < 0.25 * in_rut["total_sinkage_m"].to_numpy())
    assert np.abs(np.diff(sinkage)).max() < 3e-3


def test_the_rut_left_is_what_each_wheel_recorded_as_it_passed(braked_traverse):
    """Eq 2 along the track: the rut a cell is left with is the front wheel's s_f - u_f of the step its exit point
    passed the cell plus the rear wheel's s_r - u_r of the step the rear's did, within 1 % (the front's rut under
    the rear was laid a wheelbase of travel earlier, so this is eq 2 with each wheel at its own step; in steady
    state it is the summary's s_f - u_f + s_r - u_r). Cells the rear wheel left while its contact straddled a step
    of the rut are not held to it: its sinkage counts from the step's top there."""
    _, result, written = braked_traverse
    series = result.timeseries
    rut = result.height_initial - result.final_state["height"]
    x = (np.arange(rut.shape[1]) + 0.5) * result.cell_size
    left_by = {wheel: np.full(x.shape, -1) for wheel in written}
    for wheel, stretches in written.items():
        for step, (start, end) in enumerate(stretches, start=1):  # the rut is written from step 1 on
            left_by[wheel][(x >= start) & (x < end)] = step
    both = (left_by["front"] > 0) & (left_by["rear"] > 0)
    both &= x > series["front_x_m"].iloc[0] + 0.05  # past the ledge where the front's rut starts
    # not where the rear wheel straddled a step of the rut (its sinkage counts from the step's top there)
    moving = np.abs(np.diff(series["sinkage_rear_m"].to_numpy(), prepend=np.nan)) > 5e-4
    both &= ~moving[np.maximum(left_by["rear"], 0)]
    assert both.sum() > 20
    front = (series["sinkage_front_m"] - series["recovery_front_m"]).to_numpy()[left_by["front"][both]]
    rear = (series["sinkage_rear_m"] - series["recovery_rear_m"]).to_numpy()[left_by["rear"][both]]
    np.testing.assert_allclose(rut[rut.shape[0] // 2, both], front + rear, rtol=0.01)


def test_the_vehicle_pitches_to_where_its_axles_stand(traverse_run):
    """While the rear wheel still runs on virgin ground (not yet in the front wheel's rut), both axles stand their
    whole sinkage below one flat surface, so sin(theta_t) = (s_r - s_f) / D. Eq 1, which has the rear wheel in the
    rut the front leaves now, would pitch the vehicle by (s_r - u_f) / D instead: 60 mrad off here."""
    scene, result, _ = traverse_run
    series = result.timeseries
    virgin = series[series["rear_x_m"] < series["front_x_m"].iloc[0] - scene.vehicle.rear_wheel.radius - 0.02]
    assert len(virgin) > 20
    expected = np.arcsin((virgin["sinkage_rear_m"] - virgin["sinkage_front_m"]) / scene.vehicle.wheelbase)
    np.testing.assert_allclose(virgin["inclination_rad"], expected, atol=1e-6)
