"""Sweeps: the same numbers locally, on Ray, batched or one scenario at a time; resume after SIGKILL; the paper's
studies on the grid; bad specs refused before any work."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from terrasim.cli import main
from terrasim.errors import InputError
from terrasim.sweep.run import plan, read_results, run_sweep

COARSE = ["terrain.cell_size=0.015"]  # R/10: the test sweep's grid
KEY = ["scenario", "model", "output"]


def _values(folder) -> pd.DataFrame:
    return read_results(folder).sort_values(KEY).reset_index(drop=True)


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep") / "local"
    manifest = run_sweep("sweep-coarse", folder, overrides=COARSE, show_progress=False)
    assert manifest["complete"] and manifest["scenarios"] == 45
    return folder


def test_sweep_table_is_tidy(local):
    """One row per scenario x model x output, every axis a column, a status; grid and analytic side by side."""
    table = _values(local)
    assert not table.duplicated(KEY).any()
    assert set(table["model"]) == {"grid", "analytic"}
    assert {"layout", "eccentricity", "slope", "slip", "status", "value"} <= set(table.columns)
    assert len(table) == 45 * 2 * 6
    # the grid twin of each analytic value at R/10 (measured: T_D within 24 N, loads 0.9 %, sinkages 2.5 %): T_D
    # within 2 % or 0.5 % of W (as test_grid_vehicle), so the two agree on climbs / cannot climb wherever
    # |T_D| > 0.5 % of W; the axle loads within 2 %, the sinkages within 4 % (R/10 is the coarse end)
    weight = 5880.0
    for output, tolerance in (("effort", None), ("front_load", 0.02), ("rear_load", 0.02), ("sinkage_front", 0.04),
                              ("sinkage_rear", 0.04), ("total_sinkage", 0.04)):
        pair = table[table["output"] == output].pivot_table(index="scenario", columns="model", values="value")
        allowed = (np.maximum(0.02 * pair["analytic"].abs(), 0.005 * weight) if tolerance is None
                   else tolerance * pair["analytic"].abs())
        assert (np.abs(pair["grid"] - pair["analytic"]) <= allowed).all(), output


def test_one_launch_per_scenario_gives_the_batched_numbers(local, tmp_path):
    """Batching is only a launch size: chunks of one scenario give the same values to float32 tolerance (1e-5 of
    each output's scale: the roots converge to 1e-7 of W from different brackets, and T_D is a small difference of
    forces near W)."""
    single = tmp_path / "single"
    run_sweep("sweep-coarse", single, overrides=COARSE + ["sweep.axes.layout=['RWD']"], chunk_size=1,
              show_progress=False)
    batched = _values(local)
    one = _values(single)
    merged = one.merge(batched, on=["layout", "eccentricity", "slope", "model", "output"], suffixes=("_one", "_batch"))
    assert len(merged) == len(one) == 15 * 2 * 6
    scale = merged.groupby("output")["value_batch"].transform(lambda v: v.abs().max())
    assert (np.abs(merged["value_one"] - merged["value_batch"]) <= 1e-5 * scale).all()


def test_ray_executor_gives_the_local_numbers(local, tmp_path):
    """Chunks as Ray tasks (a local cluster of 2 CPUs) give exactly the local numbers."""
    pytest.importorskip("ray", reason="Ray is a test extra; the GPU machine runs without it")
    from terrasim.sweep.ray_executor import connect

    connect(None, num_cpus=2)
    folder = tmp_path / "ray"
    run_sweep("sweep-coarse", folder, overrides=COARSE, executor="ray", show_progress=False)
    a, b = _values(local), _values(folder)
    pd.testing.assert_frame_equal(a[KEY + ["value", "status"]], b[KEY + ["value", "status"]])


@pytest.mark.parametrize("chunks_done", [0, 1, 2], ids=["before-any-chunk", "after-one-chunk", "after-two-chunks"])
def test_killed_sweep_resumes_to_the_same_table(local, tmp_path, chunks_done):
    """Issue 9: SIGKILL at three points (the manifest written but no chunk; one of three chunks; two); --resume
    computes only the missing chunks; the table equals the uninterrupted one, with no duplicates."""
    folder = tmp_path / "killed"
    command = [sys.executable, "-m", "terrasim", "sweep", "sweep-coarse", "--out", str(folder), "--quiet",
               *sum((["--set", o] for o in COARSE), [])]
    process = subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    parts = folder / "parts"
    deadline = time.time() + 120

    def reached():
        if chunks_done == 0:
            return (folder / "manifest.json").exists()
        return len(list(parts.glob("chunk-*.parquet"))) >= chunks_done

    while time.time() < deadline and process.poll() is None and not reached():
        time.sleep(0.005)
    assert process.poll() is None, "the sweep ended before it could be killed"
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    finished_before = len(list(parts.glob("chunk-*.parquet")))
    assert chunks_done <= finished_before < 3 and not (folder / "results.parquet").exists()
    manifest = run_sweep("sweep-coarse", folder, overrides=COARSE, resume=True, show_progress=False)
    assert manifest["complete"]
    assert not [p for p in folder.rglob("*") if ".part" in p.name]  # no half-written file survives
    resumed = _values(folder)
    assert not resumed.duplicated(KEY).any()
    reference = _values(local)
    pd.testing.assert_frame_equal(reference[KEY + ["value", "status"]], resumed[KEY + ["value", "status"]])


def test_paper_studies_run_as_grid_sweeps_and_agree_with_analytic(tmp_path):
    """The e_opt and beta_max studies as sweeps on the grid (paper mode, R/20, thinned axes): e_opt equal to the
    analytic one on the same e grid (within one step, 1/15), beta_max within 5 % of the analytic one from the same
    slopes, and the analytic one within 5 % of the analytic module's precise values (slope grid pi/72)."""
    overrides = ["terrain.cell_size=0.0075", "sweep.axes.slip=[0.3, 0.4]"]
    run_sweep("sweep-paper-eopt", tmp_path / "eopt", overrides=overrides + [
        "sweep.axes.eccentricity={start=-0.1666666666666667, stop=0.1666666666666667, count=6}"], show_progress=False)
    e_opt = pd.read_parquet(tmp_path / "eopt" / "e_opt.parquet").pivot_table(index="layout", columns="model",
                                                                              values="e_opt")
    assert (np.abs(e_opt["grid"] - e_opt["analytic"]) <= 1 / 15 + 1e-9).all()
    assert e_opt.loc["RWD", "grid"] == pytest.approx(1 / 6) and e_opt.loc["FWD", "grid"] == pytest.approx(-1 / 6)
    run_sweep("sweep-paper-betamax", tmp_path / "beta", overrides=overrides + [
        "sweep.axes.slope={start=0.0, stop=0.2617993877991494, count=7}"], show_progress=False)
    beta = pd.read_parquet(tmp_path / "beta" / "beta_max.parquet").pivot_table(index="layout", columns="model",
                                                                                values="beta_max")
    np.testing.assert_allclose(beta["grid"], beta["analytic"], rtol=0.05)
    # the analytic module's beta_max by a root find on beta (vehicle.studies.maximum_slope, 1e-6 rad), at the
    # sweep's eccentricities (the paper's optima)
    from terrasim.paper.run import paper_study
    from terrasim.vehicle import studies
    from terrasim.vehicle.geometry import Layout

    precise = [studies.maximum_slope(paper_study(), Layout(layout), studies.PAPER_OPTIMUM[Layout(layout)])
               for layout in ("4WD", "RWD", "FWD")]
    np.testing.assert_allclose(beta.loc[["4WD", "RWD", "FWD"], "analytic"], precise, rtol=0.05)
    assert main(["sweep", "--plot", str(tmp_path / "beta")]) == 0
    assert (tmp_path / "beta" / "tdmax_4WD.png").exists()


def test_the_smallest_shipped_sweep_plots_without_derived_tables(local, tmp_path, capsys):
    """sweep-coarse derives nothing (no tdmax.parquet): --plot draws T_D (its one slip) over e x slope per layout from
    results.parquet, which every sweep writes; a folder without it is refused, naming --plot."""
    import cv2

    assert not (local / "tdmax.parquet").exists()
    assert main(["sweep", "--plot", str(local)]) == 0
    printed = capsys.readouterr().out
    for layout in ("4WD", "RWD", "FWD"):
        assert f"plot: {local / f'tdmax_{layout}.png'}" in printed
        image = cv2.imread(str(local / f"tdmax_{layout}.png"))
        assert image.shape[1] > 1500 and len(np.unique(image.reshape(-1, 3), axis=0)) > 200  # two colour maps
    assert main(["sweep", "--plot", str(tmp_path)]) == 2
    assert "--plot" in (error := capsys.readouterr().err) and "results.parquet is missing" in error


def test_a_wheel_sweep_plots_its_outputs_against_the_slip(tmp_path, capsys):
    """A wheel sweep has no T_D: --plot draws each output against its most-swept axis (the slip here)."""
    folder = tmp_path / "wheel"
    run_sweep("sweep-coarse", folder, overrides=COARSE + ["sweep.kind='wheel'", "sweep.models=['analytic']",
                                                          "sweep.outputs=['sinkage', 'torque']",
                                                          "sweep.axes={slip=[0.0, 0.1, 0.2], load=[1000.0, 1470.0]}"],
              show_progress=False)
    assert main(["sweep", "--plot", str(folder)]) == 0
    assert f"plot: {folder / 'outputs.png'}" in capsys.readouterr().out
    import cv2

    pixels = cv2.imread(str(folder / "outputs.png"))[..., ::-1].reshape(-1, 3).astype(int)
    for colour in ((31, 119, 180), (255, 127, 14)):  # a line for each load (Matplotlib's C0 and C1)
        assert (np.abs(pixels - colour).sum(axis=1) < 30).sum() > 500, colour


def test_a_failing_scenario_is_recorded_and_the_sweep_goes_on(tmp_path):
    manifest = run_sweep("sweep-coarse", tmp_path / "braking", show_progress=False, overrides=COARSE + [
        "sweep.axes.layout=['4WB']", "sweep.axes.slope=[-0.0872664626]", "drive.layout='4WB'", "drive.slip=-0.3",
        "sweep.models=['analytic']"])
    table = read_results(tmp_path / "braking").drop_duplicates("scenario")
    assert manifest["complete"] and {"ok", "lift-off"} <= set(table["status"])
    assert (table.loc[table["status"] == "lift-off", "reason"].str.contains("rear axle")).all()


@pytest.mark.parametrize("override, field", [
    ("sweep.axes.stiffness=[1.0]", "stiffness"),
    ("sweep.axes.eccentricity=[]", "empty"),
    ("sweep.axes.slip=[1.5]", "slip"),
    ("sweep.memory_limit_gb=1e-9", "sweep.chunk_size"),
    ("sweep.outputs=['thrust']", "thrust"),
    ("run.model='scm'", "run.model"),
])
def test_bad_sweeps_fail_before_any_work(tmp_path, capsys, override, field):
    out = tmp_path / "bad"
    assert main(["sweep", "sweep-coarse", "--out", str(out), "--set", override, "--set", COARSE[0]]) == 2
    assert field in capsys.readouterr().err
    assert not out.exists()


def test_an_unanswering_ray_address_fails_before_any_work(tmp_path, capsys):
    pytest.importorskip("ray", reason="Ray is a test extra; the GPU machine runs without it")
    out = tmp_path / "ray"
    assert main(["sweep", "sweep-coarse", "--out", str(out), "--executor", "ray", "--ray-address", "127.0.0.1:9"]) == 2
    assert "ray-address" in capsys.readouterr().err
    assert not (out / "parts").exists()


def test_planning_counts_scenarios_and_groups():
    sweep = plan("sweep-coarse", COARSE)
    assert sweep.scenario_count == 45 and len(sweep.chunks) == 3 * 1  # one group per layout, 15 <= chunk_size 16
    with pytest.raises(InputError):
        plan("muro1997-4wd")  # no [sweep] table


def test_ray_tasks_declare_one_gpu_each_on_cuda():
    """Issue 11: on CUDA every chunk is a Ray task that asks for one GPU (Ray then runs one per GPU of the host, each
    seeing its own as cuda:0); on CPU one CPU each. Checked on what the executor hands Ray, with a stand-in for it."""
    from terrasim.sweep.ray_executor import submit

    class FakeRay:
        def __init__(self):
            self.declared = []

        def remote(self, **resources):
            self.declared.append(resources)

            def wrap(function):  # a reference per call: (which call, the device the task is told to use)
                calls = iter(range(1000))
                return type("Remote", (), {"remote": staticmethod(lambda *args: (next(calls), args[-1]))})

            return wrap

        def put(self, value):
            return value

    for device, expected, inside in (("cuda:1", {"num_gpus": 1, "num_cpus": 0}, "cuda:0"),
                                     ("cpu", {"num_gpus": 0, "num_cpus": 1}, "cpu")):
        fake = FakeRay()
        futures = submit(fake, ["chunk-a", "chunk-b"], ("arguments",), device)
        assert {k: fake.declared[0][k] for k in expected} == expected
        assert sorted(futures.values()) == ["chunk-a", "chunk-b"]
        assert all(device_inside == inside for _, device_inside in futures)
