"""``terrasim run``: a scene in, an output folder out, with progress; safe against interruption and concurrent use."""

from __future__ import annotations

import signal
from pathlib import Path

from terrasim import io
from terrasim.errors import InputError, named_as
from terrasim.kernels.grid_wheel import check_window_fits
from terrasim.kernels.registry import get_backend
from terrasim.kernels.terrain import check_terrain_fits
from terrasim.scene.scene import load_scene
from terrasim.simulation import checkpoints
from terrasim.simulation.outputs import write_run
from terrasim.simulation.batch import batchable, run_batch_traverse
from terrasim.simulation.particle_traverse import ParticleTraverse, run_particle_traverse
from terrasim.simulation.scm_traverse import ScmCheckpoint, ScmTraverse, run_scm_traverse
from terrasim.simulation.traverse import run_traverse
from terrasim.stopping import stop_on_signals


def prepare_run(scene_path, overrides=None, backend_name=None, device=None, render=None):
    """Everything a run checks before it starts, for the run and for ``terrasim run --check`` alike: the scene
    (validated, overrides applied, terrain built from its height map and patches), its backend on its device, that
    the run's grids fit in memory (the host's, and the GPU's on CUDA), and the pictures to ``render`` after it.
    Returns (scene, backend); raises ``InputError`` naming the field; after it returns, a run fails only by the
    physics or the machine."""
    if render:
        from terrasim.render.job import parse_products

        parse_products(render, "render")
    overrides = list(overrides or [])
    if backend_name:
        overrides.append(f'run.backend="{backend_name}"')
    if device:
        overrides.append(f'run.device="{device}"')
    scene = load_scene(scene_path, overrides)
    # the registry's error names the option the user typed, or the scene's field
    with named_as({"backend": "--backend" if backend_name else "run.backend",
                   "device": "--device" if device else "run.device"}):
        backend = get_backend(scene.spec.run.backend, scene.spec.run.device)
    if scene.spec.run.model == "scm":
        ScmTraverse(scene)  # its own checks (the terrain it takes, the time step's stability), before any work
    elif scene.spec.run.model == "particles":
        ParticleTraverse(scene)  # its checks: the terrain, the layout, the lattice, the bin, the device's memory
    else:
        _check_memory(scene, backend)
    return scene, backend


def _check_memory(scene, backend) -> None:
    """The memory checks the traverse's grids make when they are built (``build_terrain``, ``GridWheel``), made here
    first, before the output folder or a progress bar exists."""
    terrain, samples = scene.spec.terrain, scene.spec.run.samples
    check_terrain_fits(backend, length=terrain.length, width=terrain.width, cell_size=terrain.cell_size)
    for wheel in (scene.vehicle.front_wheel, scene.vehicle.rear_wheel):
        check_window_fits(backend, wheel, terrain.cell_size, samples)


def run_scene(scene_path, out: Path, *, overrides=None, backend_name=None, device=None, max_steps=None,
              show_progress: bool = True, resume: bool = False, checkpoint_every: int = 25, render=None,
              report: bool = False) -> dict:
    """Load (and validate) the scene (a file or a shipped scene's name, with ``key=value`` ``overrides``), run its
    traverse on ``backend_name`` / ``device`` (default: the scene's), write the folder ``out``; after a complete
    run, ``render`` its pictures (``render_run``'s products, e.g. ``"image,video"``) and write its ``report``.
    Returns the summary (with ``rendered`` and ``report``, the paths written).

    All input errors surface before the output folder is touched. SIGTERM and Ctrl-C end the run cleanly with a
    complete, readable partial output whose summary says ``complete: false``; a SIGKILL leaves the previous files or
    none, never a half-written one (every file is written atomically). A checkpoint is written every
    ``checkpoint_every`` steps; ``resume`` continues from it to the result an uninterrupted run gives.
    """
    scene, backend = prepare_run(scene_path, overrides, backend_name, device, render)
    out = Path(out)
    stop = {}  # "signal": what asked the run to stop
    with stop_on_signals(stop):
        with io.OutputLock(out):
            io.check_folder_kind(out, "run")
            io.remove_partials(out)
            saved = checkpoints.load(out, scene.digest()) if resume else None
            # without a checkpoint, what a resume finds is the summary a run left (read once)
            written = checkpoints.written_summary(out) if resume and saved is None else None
            if written and written.get("scene", {}).get("hash") != scene.digest():
                owner = written.get("scene", {}).get("name")
                raise InputError("--resume", str(out), "a folder holding a run of the same scene and overrides (this "
                                 f"one holds {owner + chr(39) + 's run' if owner else 'another job'}; without "
                                 "--resume a run overwrites it)")
            if written and written.get("complete"):
                return _pictures(written, out, render, report, show_progress)  # finished: nothing left to run
            if not resume and checkpoints.exists(out):
                raise InputError("--out", str(out), "a folder without an unfinished run, or --resume to continue it")
            save = lambda checkpoint: checkpoints.save(out, scene.digest(), checkpoint)  # noqa: E731
            result = _run_with_progress(scene, backend, stop, max_steps, show_progress, saved, save, checkpoint_every)
            complete = result.status != "interrupted"
            summary = write_run(out, scene, backend, result, complete=complete)
            if complete:
                checkpoints.remove(out)
    return _pictures(summary, out, render, report, show_progress)


def _pictures(summary: dict, out: Path, render, report: bool, show_progress: bool) -> dict:
    """A complete run's pictures and page, their paths in its summary (``rendered``, ``report``)."""
    summary = dict(summary, rendered={}, report=None)
    if render and summary["complete"]:
        from terrasim.render.job import render_run

        summary["rendered"] = render_run(out, products=render, progress=show_progress)
    if report and summary["complete"]:
        from terrasim.report import write_report

        summary["report"] = write_report(out)
    return summary


def _run_with_progress(scene, backend, stop, max_steps, show_progress, resume=None, save=None, every=25):
    from terrasim.progress import Progress

    done = 0 if resume is None else len(resume.rows) if isinstance(resume, ScmCheckpoint) else resume.step
    with Progress(scene.name, units="steps", show=show_progress, completed=done) as progress:

        def report(step, count):
            progress.update(step + 1, total=count + 1)

        # the batched traverse (a batch of one) where the scene allows it (paper mode steps the classic way), and
        # the engine that wrote a checkpoint resumes it (a single traverse's, from before bulldozing was batched)
        from terrasim.simulation.checkpoints import Checkpoint

        single = isinstance(resume, Checkpoint) or not batchable(scene)
        engine = {"scm": run_scm_traverse, "particles": run_particle_traverse}.get(
            scene.spec.run.model, run_traverse if single else run_batch_traverse)
        try:
            return engine(scene, backend, progress=report, should_stop=lambda: "signal" in stop,
                          max_steps=max_steps, resume=resume, on_checkpoint=save, checkpoint_every=every)
        except KeyboardInterrupt:
            stop.setdefault("signal", signal.SIGINT)
            raise
