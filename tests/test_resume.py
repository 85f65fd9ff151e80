"""Issue 9, nothing lost: ``terrasim run`` killed with SIGKILL at three different points resumes (``--resume``) to
exactly the result of a run that was never stopped, and a killed run leaves only complete files."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from terrasim.errors import InputError
from terrasim.simulation import checkpoints
from terrasim.simulation.outputs import RUN_FILES, read_run
from terrasim.simulation.run import run_scene

SCENE = "muro1997-4wd"
# R/10 cells and a 0.5 m drive: 35 steps of ~70 ms on 2 CPU cores, long enough to kill the run at chosen steps
OVERRIDES = ["terrain.cell_size=0.015", "terrain.length=1.4", "run.distance=0.5", "run.samples=2"]
EVERY = 3  # steps between checkpoints


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reference")
    run_scene(SCENE, folder, overrides=OVERRIDES, backend_name="warp", show_progress=False)
    return read_run(folder)


def _checkpoint_step(folder) -> int:
    """The step of the checkpoint in ``folder`` (-1 for none). Safe while the run writes: files are renamed in."""
    try:
        with np.load(folder / checkpoints.NAME) as data:
            return json.loads(bytes(data["meta"]).decode())["step"]
    except (OSError, KeyError, ValueError):
        return -1


def _kill_at(folder, checkpoint_step: int) -> int:
    """Start ``terrasim run`` and SIGKILL it once its checkpoint reaches ``checkpoint_step`` (0: as soon as it holds
    the output lock, before any checkpoint). Returns the checkpoint step it left."""
    command = [sys.executable, "-m", "terrasim", "run", SCENE, "--out", str(folder), "--quiet", "--backend", "warp",
               "--checkpoint-every", str(EVERY), *sum((["--set", o] for o in OVERRIDES), [])]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    lock = folder / ".terrasim.lock"
    while time.time() < deadline and process.poll() is None:
        if (checkpoint_step == 0 and lock.exists()) or (checkpoint_step > 0 and _checkpoint_step(folder) >= checkpoint_step):
            break
        time.sleep(0.005)
    assert process.poll() is None, "the run ended before it could be killed"
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    return _checkpoint_step(folder)


@pytest.mark.parametrize("kill_at", [0, EVERY, 6 * EVERY], ids=["before-checkpoint", "first-checkpoint", "mid-run"])
def test_a_killed_run_resumes_to_the_uninterrupted_result(reference, tmp_path, kill_at):
    folder = tmp_path / "killed"
    left = _kill_at(folder, kill_at)
    assert left >= kill_at or kill_at == 0
    # A killed run leaves no result files yet (they are written at the end); a half-written temporary file, if the
    # kill came mid-write, carries the .part suffix and is removed by the next run.
    assert not any((folder / name).exists() for name in RUN_FILES)
    if left >= 0:  # a plain run refuses to overwrite the unfinished one
        with pytest.raises(InputError, match="--resume"):
            run_scene(SCENE, folder, overrides=OVERRIDES, backend_name="warp", show_progress=False)

    summary = run_scene(SCENE, folder, overrides=OVERRIDES, backend_name="warp", show_progress=False, resume=True,
                        checkpoint_every=EVERY)
    assert summary["complete"] and not checkpoints.exists(folder)
    assert not [p for p in folder.iterdir() if ".part" in p.name]
    resumed = read_run(folder)
    timing = ["status", "reason", "verdict"]
    pd.testing.assert_frame_equal(reference["timeseries"].drop(columns=timing), resumed["timeseries"].drop(columns=timing))
    assert (reference["timeseries"][timing] == resumed["timeseries"][timing]).all().all()
    for name in ("height_m", "sinkage_max_m", "pressure_max_Pa", "recovery_m", "displaced_m"):
        np.testing.assert_array_equal(reference["terrain"][name], resumed["terrain"][name], err_msg=name)
    np.testing.assert_array_equal(reference["frames"]["height_m"], resumed["frames"]["height_m"])
    np.testing.assert_array_equal(reference["frames"]["time_s"], resumed["frames"]["time_s"])
    assert reference["summary"]["results"] == resumed["summary"]["results"]
    assert reference["summary"]["volume"] == resumed["summary"]["volume"]


def test_resuming_a_finished_run_changes_nothing(reference, tmp_path):
    folder = tmp_path / "done"
    run_scene(SCENE, folder, overrides=OVERRIDES, backend_name="warp", show_progress=False)
    before = {name: (folder / name).stat().st_mtime_ns for name in RUN_FILES}
    summary = run_scene(SCENE, folder, overrides=OVERRIDES, backend_name="warp", show_progress=False, resume=True)
    assert summary["complete"]
    assert before == {name: (folder / name).stat().st_mtime_ns for name in RUN_FILES}


def test_resume_refuses_a_checkpoint_of_another_scene(tmp_path):
    folder = tmp_path / "other"
    _kill_at(folder, EVERY)
    with pytest.raises(InputError, match="same scene"):
        run_scene(SCENE, folder, overrides=OVERRIDES + ["drive.slip=0.3"], backend_name="warp", show_progress=False,
                  resume=True)


def test_two_runs_into_one_folder_are_refused(tmp_path):
    """While a run holds its output folder, a second run (or sweep) into it is refused, not interleaved; a lock left
    by a killed run is taken over."""
    from terrasim.errors import TerrasimError
    from terrasim.sweep.run import run_sweep

    folder = tmp_path / "busy"
    command = [sys.executable, "-m", "terrasim", "run", SCENE, "--out", str(folder), "--quiet", "--backend", "warp",
               *sum((["--set", o] for o in OVERRIDES), [])]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not (folder / ".terrasim.lock").exists():
            time.sleep(0.005)
        with pytest.raises(TerrasimError, match="in use by another terrasim run"):
            run_scene(SCENE, folder, overrides=OVERRIDES, backend_name="warp", show_progress=False)
        with pytest.raises(TerrasimError, match="in use by another terrasim run"):
            run_sweep("sweep-coarse", folder, show_progress=False)
    finally:
        process.kill()
        process.wait()
    # the killed run's lock names a process that is gone: the next run takes the folder over
    summary = run_scene(SCENE, folder, overrides=OVERRIDES, backend_name="warp", show_progress=False, resume=True)
    assert summary["complete"] and not (folder / ".terrasim.lock").exists()


def test_every_output_file_is_written_through_the_atomic_helpers():
    """A guard on the code: outside terrasim/io.py nothing writes a file directly (only into the temporary path that
    io.write_atomic / io.atomic_path hands out, which is renamed into place when complete)."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    writer = re.compile(r"(?<!io)\.write_text\(|\.write_bytes\(|open\([^)]*[\"'][wa]b?[\"']|\.to_parquet\(|"
                        r"\.to_csv\(|savefig\(|np\.save[z]?\(|cv2\.imwrite\(|VideoWriter\(|images\[0\]\.save\(")
    offenders = []
    for folder in ("src/terrasim", "analytic", "vehicle", "kernels", "benchmarks"):
        for path in (root / folder).rglob("*.py"):
            if path.relative_to(root).as_posix() == "src/terrasim/io.py":
                continue
            for number, line in enumerate(path.read_text().splitlines(), 1):
                if writer.search(line) and "temporary" not in line:
                    offenders.append(f"{path.relative_to(root)}:{number}: {line.strip()}")
    assert not offenders, "\n".join(offenders)


def test_the_output_lock_is_refused_while_held_and_taken_over_once_released(tmp_path):
    """The lock is the kernel's (flock), not the pid in the file: a held lock is refused even before, or without, a
    readable pid (the race the pid-only lock lost under CI); a lock file nobody holds is taken over, whatever pid it
    names, the live one of this test's process included."""
    from terrasim.errors import TerrasimError
    from terrasim.io import OutputLock

    lock_file = tmp_path / ".terrasim.lock"
    with OutputLock(tmp_path):
        assert lock_file.read_text() == str(os.getpid())
        lock_file.write_text("")  # what a reader saw between the old lock's create and its write
        with pytest.raises(TerrasimError, match="in use by another terrasim run"):
            with OutputLock(tmp_path):
                pass
    assert not lock_file.exists()
    for left_behind in ("", str(os.getpid()), "not a pid"):
        lock_file.write_text(left_behind)
        with OutputLock(tmp_path):
            assert lock_file.read_text() == str(os.getpid())
        assert not lock_file.exists()
    assert not list(tmp_path.iterdir())  # no private file left either


def test_a_single_traverses_checkpoint_resumes_on_the_engine_that_wrote_it(tmp_path):
    """A bulldozing run checkpointed by the single traverse (as runs were before bulldozing was batched) resumes on
    the single traverse, to the result of a single traverse never stopped, not on the batch (which cannot read it)."""
    from terrasim.kernels.registry import get_backend
    from terrasim.scene.scene import load_scene
    from terrasim.simulation.traverse import run_traverse

    overrides = OVERRIDES + ["bulldozing.enabled=true"]
    scene, backend = load_scene(SCENE, overrides), get_backend("warp")
    saved = []
    run_traverse(scene, backend, max_steps=7, on_checkpoint=saved.append, checkpoint_every=EVERY)
    checkpoints.save(tmp_path, scene.digest(), saved[-1])
    summary = run_scene(SCENE, tmp_path, overrides=overrides, backend_name="warp", show_progress=False, resume=True)
    alone = run_traverse(scene, backend)
    assert summary["complete"]
    resumed = read_run(tmp_path)["timeseries"]
    np.testing.assert_allclose(resumed["effective_effort_N"], alone.timeseries["effective_effort_N"], rtol=0, atol=0)
