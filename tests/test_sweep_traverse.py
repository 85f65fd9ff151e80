"""Issue 37: traverse sweeps. Every scenario a world with its own terrain, all the chunk's worlds one batched
traverse; the long tables, the final terrains, the mobility; a resumed sweep gives the uninterrupted one's tables;
bad scenarios and chunks too large for memory are refused before any work."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from terrasim.kernels.registry import get_backend

from terrasim.cli import main
from terrasim.scene.scene import load_scene
from terrasim.simulation.batch import run_batch_traverse

SMALL = ["--set", "terrain.cell_size=0.01", "--set", "run.distance=0.12", "--set",
         'sweep.axes={"terrain.slope"=[0.0, 0.2], "terrain.soil"=["muro1997-loose"], "terrain.seed"=[0, 1]}',
         "--quiet"]


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "traffic"
    assert main(["sweep", "sweep-trafficability", "--out", str(out), "--chunk-size", "5", *SMALL]) == 0
    return out


def test_a_traverse_sweep_writes_its_tables_terrains_and_mobility(swept):
    """12 worlds (3 layouts x 2 slopes x 2 rough terrains) in 3 chunks: a row per world and output, every world's
    time series with its scenario's columns, its final terrain, and the mobility of each (layout, slope): the share
    of its terrains crossed, which is 1 exactly where every world of it ended complete."""
    results = pd.read_parquet(swept / "results.parquet")
    series = pd.read_parquet(swept / "timeseries.parquet")
    assert results["scenario"].nunique() == 12 and set(results["output"]) >= {"mobile", "mean_effort"}
    assert {"scenario", "drive.layout", "terrain.slope", "terrain.seed", "effective_effort_N"} <= set(series.columns)
    assert series["scenario"].nunique() == 12
    with np.load(swept / "terrain_final.npz") as terrains:
        assert sorted(terrains.files) == sorted(f"scenario_{k}" for k in range(12))
    mobility = pd.read_parquet(swept / "mobility.parquet")
    mobile = results[results["output"] == "mobile"]
    for _, row in mobility.iterrows():
        worlds = mobile[(mobile["drive.layout"] == row["drive.layout"]) & (mobile["terrain.slope"] == row["terrain.slope"])]
        assert row["worlds"] == 2 and row["mobility"] == pytest.approx((worlds["status"] == "complete").mean())
    assert (swept / "frames" / "scenario-0.npz").is_file() and not (swept / "frames" / "scenario-1.npz").exists()


def test_each_world_of_the_sweep_is_its_own_run(swept):
    """A world of the sweep (the RWD on 0.2 rad, terrain 1) is the traverse ``terrasim run`` gives its scene."""
    series = pd.read_parquet(swept / "timeseries.parquet")
    world = series[(series["drive.layout"] == "RWD") & (series["terrain.slope"] == 0.2) & (series["terrain.seed"] == 1)]
    scene = load_scene("sweep-trafficability", [a for a in SMALL if a.startswith(("terrain.cell", "run."))] + [
        'drive.layout="RWD"', "vehicle.eccentricity=0.16666666666666666", "terrain.slope=0.2", 'terrain.soil="muro1997-loose"',
        "terrain.seed=1"])
    alone = run_batch_traverse(scene, get_backend("warp"))
    np.testing.assert_allclose(world["effective_effort_N"], alone.timeseries["effective_effort_N"], rtol=0, atol=0)


def test_a_resumed_traverse_sweep_gives_the_uninterrupted_tables(swept, tmp_path):
    """Stopped after its first chunk (as a kill would leave it), resumed, it writes the same results and series."""
    out = tmp_path / "resumed"
    from terrasim.sweep.run import run_sweep

    overrides = [a for a in SMALL[1::2] if "=" in a]
    run_sweep("sweep-trafficability", out, overrides=overrides, chunk_size=5, show_progress=False, max_chunks=1)
    assert not (out / "results.parquet").exists()
    assert main(["sweep", "sweep-trafficability", "--out", str(out), "--chunk-size", "5", "--resume", *SMALL]) == 0
    for name in ("results.parquet", "timeseries.parquet"):
        a, b = pd.read_parquet(swept / name), pd.read_parquet(out / name)
        columns = [c for c in a.columns if c not in ("seconds",)]
        pd.testing.assert_frame_equal(a[columns].reset_index(drop=True), b[columns].reset_index(drop=True))


def test_a_bad_scenario_or_a_chunk_beyond_memory_is_refused_before_any_work(tmp_path, capsys):
    out = tmp_path / "bad"
    code = main(["sweep", "sweep-trafficability", "--out", str(out), "--set", "terrain.cell_size=0.01", "--set",
                 'sweep.axes={"terrain.roughness.rms"=[0.001, 0.5]}', "--quiet"])
    message = capsys.readouterr().err
    assert code == 2 and "sweep scenario 1: terrain.roughness.rms" in message and not out.exists()
    code = main(["sweep", "sweep-trafficability", "--out", str(out), "--set", "terrain.cell_size=0.01", "--set",
                 "sweep.memory_limit_gb=0.001", "--quiet"])
    message = capsys.readouterr().err
    assert code == 2 and "sweep.chunk_size = 480" in message and "at most" in message and not out.exists()
    code = main(["sweep", "sweep-trafficability", "--out", str(out), "--set", "terrain.cell_size=0.01", "--set",
                 'drive.soil_mode="paper"', "--quiet"])  # a scene no batch takes (paper mode runs alone)
    message = capsys.readouterr().err
    assert code == 2 and "sweep scenario 0: drive.soil_mode = 'paper'" in message and not out.exists()


def test_render_and_report_take_any_world_of_the_sweep(swept, capsys):
    """``--world ID`` renders (and reports) one world of the sweep from its saved files; a world the sweep does not
    hold is refused naming ``--world`` and the range it holds."""
    assert main(["render", str(swept), "--world", "3", "--what", "image,profiles", "--quiet"]) == 0
    assert (swept / "render-world-3" / "rut_depth.png").is_file()
    assert main(["report", str(swept), "--world", "0"]) == 0 and (swept / "report-world-0.html").is_file()
    capsys.readouterr()
    assert main(["render", str(swept), "--world", "12", "--quiet"]) == 2
    assert "--world = 12: accepted a scenario of this sweep: 0 to 11" in capsys.readouterr().err


def test_a_traverse_sweep_of_one_chunk_reports_its_steps_while_it_runs(tmp_path, capsys):
    """All 12 worlds one chunk (one batch): piped, its progress lines count the worlds by the chunk's steps done,
    rising before the chunk ends, not only at its end."""
    import re

    arguments = [a for a in SMALL if a != "--quiet"]
    assert main(["sweep", "sweep-trafficability", "--out", str(tmp_path / "one"), "--chunk-size", "12",
                 "--progress-every", "0.01", *arguments]) == 0
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("sweep (chunk 1/1, step ")]
    counts = [int(re.match(r"sweep \(chunk 1/1, step \d+/\d+\): (\d+)/12 worlds", line).group(1)) for line in lines]
    assert len(counts) >= 3 and counts == sorted(counts) and 0 < counts[len(counts) // 2] < 12


def test_a_traverse_sweep_on_ray_gives_the_local_tables(swept, tmp_path):
    """The same 12 worlds in 3 chunks, each chunk a Ray task (a local cluster of 2 CPUs): the same results and time
    series, exactly, and every chunk's final terrains."""
    pytest.importorskip("ray", reason="Ray is a test extra; the GPU machine runs without it")
    from terrasim.sweep.ray_executor import connect

    connect(None, num_cpus=2)
    out = tmp_path / "ray"
    assert main(["sweep", "sweep-trafficability", "--out", str(out), "--chunk-size", "5", "--executor", "ray",
                 *SMALL]) == 0
    for name in ("results.parquet", "timeseries.parquet"):
        local, remote = (pd.read_parquet(folder / name) for folder in (swept, out))
        pd.testing.assert_frame_equal(local, remote)
    with np.load(swept / "terrain_final.npz") as local, np.load(out / "terrain_final.npz") as remote:
        assert sorted(local.files) == sorted(remote.files)
        assert all(np.array_equal(local[name], remote[name]) for name in local.files)
