"""``terrasim run``: a scene in, an output folder out, with progress; safe against interruption and concurrent use."""

from __future__ import annotations

import signal
from pathlib import Path

from terrasim import io
from terrasim.kernels.registry import get_backend
from terrasim.scene.scene import load_scene
from terrasim.simulation.outputs import write_run
from terrasim.simulation.traverse import run_traverse


def run_scene(scene_path, out: Path, *, overrides=None, backend_name=None, device=None, max_steps=None,
              show_progress: bool = True) -> dict:
    """Load (and validate) the scene, run its traverse, write the folder; returns the summary.

    All input errors surface before the output folder is touched. SIGTERM and Ctrl-C end the run cleanly with a
    complete, readable partial output whose summary says ``complete: false``; a SIGKILL leaves the previous files or
    none, never a half-written one (every file is written atomically).
    """
    overrides = list(overrides or [])
    if backend_name:
        overrides.append(f'run.backend="{backend_name}"')
    if device:
        overrides.append(f'run.device="{device}"')
    scene = load_scene(scene_path, overrides)
    backend = get_backend(scene.spec.run.backend, scene.spec.run.device)
    out = Path(out)
    stop = {"requested": False}

    def request_stop(signum, frame):
        stop["requested"] = True

    previous = signal.signal(signal.SIGTERM, request_stop)
    try:
        with io.OutputLock(out):
            io.remove_partials(out)
            result = _run_with_progress(scene, backend, stop, max_steps, show_progress)
            complete = result.status != "interrupted"
            return write_run(out, scene, backend, result, complete=complete)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _run_with_progress(scene, backend, stop, max_steps, show_progress):
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    with Progress(TextColumn(f"[bold]{scene.name}"), BarColumn(), TextColumn("step {task.completed}/{task.total}"),
                  TimeElapsedColumn(), TimeRemainingColumn(), disable=not show_progress) as progress:
        task = progress.add_task("run", total=None)

        def report(step, count):
            progress.update(task, completed=step + 1, total=count + 1)

        try:
            return run_traverse(scene, backend, progress=report, should_stop=lambda: stop["requested"],
                                max_steps=max_steps)
        except KeyboardInterrupt:
            stop["requested"] = True
            raise
