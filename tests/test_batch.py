"""Issue 37: the batched traverse. Worlds of a batch step together but each reaches the run it reaches alone (a
batch's launches reduce each world's window by itself); its coupled Newton steps reach the equilibrium the robust
solver of ``Traverse`` finds; a world that ends is masked and moves no other; the device shells (Warp's and
Taichi's kernels) give the host's numbers."""

from __future__ import annotations

import numpy as np
import pytest
from terrasim.kernels.registry import get_backend

from terrasim.errors import InputError
from terrasim.scene.scene import load_scene
from terrasim.simulation.batch import BatchTraverse, run_batch
from terrasim.simulation.traverse import run_traverse

from .conftest import float_tolerance, with_schedule

CELL = 0.0075  # m, R/20
SHORT = [f"terrain.cell_size={CELL}", "run.distance=0.3"]
ROUGH = 'terrain.roughness={kind="gaussian", rms=0.002, correlation_length=0.05}'  # the benchmark's rough worlds
# three worlds: different layouts, soils, slopes and terrains (a bump, a soft patch, rough ground)
WORLDS = {
    "muro1997-4wd": ['terrain.features=[{kind="bump", x=0.9, length=0.1, height=0.008}]'],
    "muro1997-rwd": ['terrain.patches=[{soil="soft-sand", x=[0.75, 1.1]}]', "terrain.slope=0.03"],
    "muro1997-fwb": [ROUGH, "terrain.seed=4"],
}
COLUMNS = ["effective_effort_N", "front_load_N", "rear_load_N", "sinkage_front_m", "sinkage_rear_m",
           "total_sinkage_m", "slip_front", "slip_rear", "inclination_rad"]


def _scene(name, extra=()):
    return load_scene(name, SHORT + ["terrain.length=2.9", "terrain.width=0.16"] + WORLDS[name] + list(extra))


def _compare(result, reference, rtol):
    assert result.status == reference.status and len(result.timeseries) == len(reference.timeseries)
    for column in COLUMNS:  # (the pitch's atol: 1e-8 m of axle height over the wheelbase, where it is ~0)
        np.testing.assert_allclose(result.timeseries[column], reference.timeseries[column], rtol=rtol,
                                   atol=2e-7 if column == "inclination_rad" else 1e-9, err_msg=column)
    rut = result.height_initial - result.final_state["height"]
    reference_rut = reference.height_initial - reference.final_state["height"]
    np.testing.assert_allclose(rut, reference_rut, rtol=0.0, atol=rtol * max(reference_rut.max(), 1e-3))


@pytest.fixture(scope="module")
def three_worlds():
    scenes = [_scene(name) for name in WORLDS]
    return scenes, run_batch(scenes, get_backend("warp"))


def test_each_world_of_a_batch_is_its_run_alone(backend):
    """A 3-world batch (4WD over a bump, RWD on a slope into soft sand, FWB on rough ground) gives each world the
    run it has as a batch of one, ``terrasim run``'s path, on each backend: bit for bit on the CPU (each world's
    window is reduced by itself, and its Newton steps are its own); on a GPU within 3e-5 relative, the rounding of
    the atomics' order in the contact sums (~1e-7) carried through T_D, a difference of forces ten times larger."""
    scenes = [_scene(name) for name in WORLDS]
    batch = run_batch(scenes, backend)
    for scene, result in zip(scenes, batch):
        (alone,) = run_batch([scene], backend)
        _compare(result, alone, rtol=0.0 if backend.device == "cpu" else 3e-5)


@pytest.mark.parametrize("k", range(3))
def test_the_batch_reaches_the_robust_solvers_equilibrium(three_worlds, k):
    """Every step of every world is the equilibrium ``Traverse`` (the robust root finders, step by step) finds on
    the same terrain: T_D, loads, sinkages, skids and the rut within 3e-5 relative (float32: the contact sums carry
    ~1e-7, T_D is a difference of forces ten times larger)."""
    scenes, batch = three_worlds
    reference = run_traverse(scenes[k], get_backend("warp"))
    _compare(batch[k], reference, rtol=3e-5)


def test_a_robust_solve_decides_only_its_own_worlds_status():
    """Mid-step, world 1 left unconverged is solved the host's robust way (``Traverse``'s solver), and the finish
    that follows decides its status alone: world 0, settled earlier in the step, is held as it was, though evaluated
    again it would not be (its unknowns nudged, its last Newton step forgotten, as a GPU's atomics' rounding can
    make of a world at the tolerance: 1024 worlds on an H200 once ended with such a world and no reason)."""
    from terrasim.kernels.physics import batch_step as B
    from terrasim.kernels.physics import vehicle_step as V

    batch = BatchTraverse([_scene(name) for name in WORLDS], get_backend("warp"), frames_for=())
    for _ in range(3):
        batch.step()
    batch._solve(batch.iterations)
    motion, unknowns = batch._host("motion").copy(), batch._host("unknowns").copy()
    assert np.all(motion[:, B.MOTION_STATUS] == B.STATUS_RUNNING)
    unknowns[0, V.UNKNOWN_FRONT_LOAD] *= 1.05
    unknowns[1, V.UNKNOWN_FRONT_LOAD] *= 1.05
    motion[0, B.MOTION_MOVED] = 1e9
    motion[1, B.MOTION_STATUS] = B.STATUS_UNCONVERGED
    batch._set("unknowns", unknowns)
    batch._set("motion", motion)
    before = batch._host("output").copy()
    batch._solve_left(np.array([1]), motion)
    after, output = batch._host("motion"), batch._host("output")
    assert batch.fallbacks == 1 and np.all(after[:, B.MOTION_STATUS] == B.STATUS_RUNNING)
    assert output[1, B.OUTPUT_FIELDS.index("residual")] < 1e-2  # 1 solved again
    assert np.array_equal(output[0], before[0]) and np.array_equal(output[2], before[2])  # 0 and 2 held


def test_the_others_extra_newton_steps_leave_a_held_world_as_it_was():
    """Worlds that settled in a step's first Newton steps are held while another takes more: their unknowns, last
    steps, pitch, exit points (where their ruts end) and output row stay exactly as they were (their slots are
    lifted meanwhile; a finish once wrote a held world's pitch and exit points from those lifted wheels)."""
    from terrasim.kernels.physics import batch_step as B

    batch = BatchTraverse([_scene(name) for name in WORLDS], get_backend("warp"), frames_for=())
    for _ in range(3):
        batch.step()
    batch._solve(batch.iterations)
    names = ("motion", "unknowns", "delta", "output")
    before = {name: batch._host(name).copy() for name in names}
    motion = before["motion"].copy()
    motion[1, B.MOTION_STATUS] = B.STATUS_RUNNING
    chosen = np.array([False, True, False])
    batch._only(chosen, motion, lambda: (batch._iterate(2), batch._finish()))
    for name in names:
        after = batch._host(name)
        for w in (0, 2):
            assert np.array_equal(after[w], before[name][w]), (name, w)


def test_a_world_that_ends_moves_no_other():
    """A world driven onto a slope it cannot climb ends immobilised at its first step, masked; the two others run
    as they do without it, bit for bit."""
    scenes = [_scene("muro1997-4wd"), _scene("muro1997-rwd", ["terrain.slope=0.3", "run.stop_when_immobilised=true"]),
              _scene("muro1997-fwb")]
    results = run_batch(scenes, get_backend("warp"))
    assert results[1].status == "immobilised" and len(results[1].timeseries) == 1
    assert "cannot climb this slope" in results[1].reason
    alone = run_batch([scenes[0], scenes[2]], get_backend("warp"))
    for result, reference in zip((results[0], results[2]), alone):
        _compare(result, reference, rtol=0.0)


def test_the_device_shells_give_the_hosts_numbers(backend):
    """The per-world procedures as the backend's kernels (Warp's, Taichi's; on the CPU here) give the host's NumPy
    run within float32 (the tables are float32 on the device)."""
    if backend.name == "numpy":
        pytest.skip("NumPy's procedures are the host's")
    scene = _scene("muro1997-rwd", ["run.distance=0.1"])
    (host,) = run_batch([scene], backend, on_device=False)
    (device,) = run_batch([scene], backend, on_device=True)
    _compare(device, host, rtol=max(float_tolerance(backend) * 100, 1e-4))


def test_a_step_replayed_from_captured_graphs_is_the_step_launched(backend):
    """Warp's captured graphs (the Newton steps, the extra blocks of the worlds not yet converged, the ruts and a
    world's bulldozing; replayed
    from their second use on: Warp's CPU capture, which takes no recorded launches, or a CUDA graph) give the
    plainly launched batch's numbers: exactly on the CPU, within float32 on a GPU (its atomics' order may differ).
    One Newton step a traverse step, so that every step takes extra blocks."""
    if backend.name != "warp":
        pytest.skip("only Warp captures graphs")
    cpu = not backend.device.startswith("cuda")
    cache = {"launch_cache": 0} if cpu else {}
    scenes = [_scene("muro1997-fwb", ["bulldozing.enabled=true", "bulldozing.ahead_fraction=0.2"]),
              _scene("muro1997-4wd")]  # the ruts' graph with bulldozing's launches in it
    batches = [BatchTraverse(scenes, with_schedule(backend, capture_graphs=graphs, **cache), iterations=1)
               for graphs in (False, True)]
    for batch in batches:
        while not batch.done:
            batch.step()
    plain, captured = batches
    assert set(captured._graphs.graphs) == {("newton", 25), ("newton", 1), ("newton", 2), "ruts"}
    assert all(graph is not None for graph in captured._graphs.graphs.values())
    assert captured.rounds > 2 * len(plain.records.outputs) and (not cpu or captured.rounds == plain.rounds)
    for result, reference in zip(captured.results(), plain.results()):
        _compare(result, reference, rtol=0.0 if cpu else max(float_tolerance(backend) * 100, 1e-4))


def test_worlds_of_another_grid_are_refused_naming_the_world():
    scenes = [_scene("muro1997-4wd"), _scene("muro1997-rwd", ["terrain.cell_size=0.01"])]
    with pytest.raises(InputError, match=r"world 1: terrain .* another batch"):
        BatchTraverse(scenes, get_backend("warp"))


def test_a_towed_rear_wheel_at_its_ruts_depth_converges_on_the_device():
    """FWB on rough ground (2 mm RMS, 5 cm long, seed 29): at step 195 the towed rear wheel's root sits where it
    reaches the depth of the front's rut, and its stiffness jumps. Full Newton steps cycled across that kink (scaled
    residual 0.2 <-> 0.33, a quarter millimetre either side) until the host's robust solve took over; a step that
    turns the axles back to no better than the step's best now halves the damping, and the device converges."""
    from terrasim.kernels.physics import batch_step as B

    scene = load_scene("muro1997-fwb", ["run.distance=2.0", "terrain.cell_size=0.005", "run.frame_every=100000",
                                        ROUGH, "terrain.seed=29"])
    batch = BatchTraverse([scene], get_backend("warp"), frames_for=(), max_steps=200)
    while not batch.done:
        batch.step()
    residuals = np.stack(batch.records.outputs)[:, 0, B.OUTPUT_FIELDS.index("residual")]
    assert batch.fallbacks == 0 and len(residuals) > 195
    assert residuals.max() < 10 * B.TOLERANCE  # every step solved (the moved criterion allows float32's floor)


def test_every_step_of_a_rough_braked_run_is_an_equilibrium():
    """4WB and FWB on rough ground: every row the batch keeps is solved, its scaled residual within a few times the
    tolerance (float32's floor on a rut's steep reloading branch). Where the damping had collapsed, a Newton step
    made tiny by it once read as converged: rows at scaled residuals up to 0.7 were kept."""
    from terrasim.kernels.physics import batch_step as B

    scenes = [load_scene(f"muro1997-{layout}", ["run.distance=1.0", "terrain.cell_size=0.005",
                                                "run.frame_every=100000", ROUGH, f"terrain.seed={seed}"])
              for layout, seed in (("fwb", 5), ("4wb", 45))]
    batch = BatchTraverse(scenes, get_backend("warp"), frames_for=())
    while not batch.done:
        batch.step()
    outputs, running = np.stack(batch.records.outputs), np.stack(batch.records.running)
    residuals = outputs[:, :, B.OUTPUT_FIELDS.index("residual")][running]
    assert residuals.max() < 10 * B.TOLERANCE


def test_a_bulldozing_world_of_a_batch_is_its_host_traverse(backend):
    """Bulldozing on the device (``physics/batch_bulldozing``): a world that puts 30 % of its rut on berms, a fifth
    of that ahead of the front wheel, beside one that does not, in one batch. The bulldozing world's run is the host
    traverse's (``Traverse`` with ``simulation/bulldozing.py``): the same terrain within float32 and the same volume
    ledger; the volume is conserved (what was displaced is deposited; what left the ruts is compaction plus
    deposits), and the berms stand above the initial surface beside the track. The other world is its run alone."""
    from terrasim.simulation.traverse import run_traverse

    bulldozing = ["bulldozing.enabled=true", "bulldozing.ahead_fraction=0.2"]
    scenes = [_scene("muro1997-4wd", [*bulldozing, "run.distance=0.15"]), _scene("muro1997-rwd", ["run.distance=0.15"])]
    dozed, plain = run_batch(scenes, backend)
    host = run_traverse(scenes[0], backend)
    tolerance = max(float_tolerance(backend) * 100, 1e-4)
    _compare(dozed, host, rtol=tolerance)
    ledger, reference = dozed.volume, host.volume
    for name in ("rut_volume_m3", "displaced_volume_m3", "deposited_volume_m3"):
        assert ledger[name] == pytest.approx(reference[name], rel=tolerance), name
    assert ledger["deposited_volume_m3"] == pytest.approx(ledger["displaced_volume_m3"], rel=1e-6)
    assert ledger["displaced_volume_m3"] == pytest.approx(0.3 * ledger["rut_volume_m3"], rel=1e-6)
    raised = dozed.final_state["height"] - dozed.height_initial
    assert raised.max() > 0.0 and raised.min() < 0.0  # berms and ruts
    (alone,) = run_batch([scenes[1]], backend)
    _compare(plain, alone, rtol=0.0)
    assert plain.volume["bulldozing"] is False and "rut_volume_m3" not in plain.volume


def test_an_older_batch_checkpoint_without_a_ledger_resumes_a_batch_that_does_not_bulldoze():
    """A checkpoint written before bulldozing was batched holds no volume ledger: a batch without bulldozing goes on
    from it (its ledger is zeros, exactly), one that bulldozes refuses it naming --resume."""
    scenes = [_scene("muro1997-4wd")]
    batch = BatchTraverse(scenes, get_backend("warp"))
    for _ in range(3):
        batch.step()
    checkpoint = batch.checkpoint()
    del checkpoint.tables["ledger"]
    resumed = BatchTraverse(scenes, get_backend("warp"))
    resumed.restore(checkpoint)
    assert np.array_equal(resumed._host("ledger"), np.zeros((1, 3)))
    dozing = BatchTraverse([_scene("muro1997-4wd", ["bulldozing.enabled=true"])], get_backend("warp"))
    with pytest.raises(InputError, match="^--resume"):
        dozing.restore(checkpoint)
