"""Sweep scaling: the same grid sweep on 1, 2, 4, ... workers of one host (Ray, one worker per GPU on CUDA, one per
CPU otherwise), and the local executor (batched, in-process) beside them: wall time, scenarios per second and
parallel efficiency (t_1 / (k t_k)). Each run is a fresh ``terrasim sweep`` process, so Ray starts clean.

The sweep is ``sweep-coarse`` widened: 3 driving layouts x 21 e x 3 slopes, grid (paper soil mode) beside the analytic
vehicle, chunks of 16 scenarios (``--quick``: 3 x 5 x 3)."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _gpu_count() -> int:
    try:
        output = subprocess.run(["nvidia-smi", "-L"], capture_output=True, text=True, timeout=20).stdout
    except (OSError, subprocess.SubprocessError):
        return 0
    return sum(1 for line in output.splitlines() if line.startswith("GPU "))


def _has_ray() -> bool:
    # found, not imported: the import alone costs about a second, and each run starts its own process anyway
    return importlib.util.find_spec("ray") is not None


def run(quick: bool = False, devices=("cpu", "cuda:0")) -> list[dict]:
    gpus = _gpu_count()
    count = 5 if quick else 21
    overrides = [f"sweep.axes.eccentricity.count={count}"]
    configurations = []
    for device in devices:
        if device.startswith("cuda") and gpus == 0:
            continue
        available = gpus if device.startswith("cuda") else (os.cpu_count() or 1)
        configurations.append((device, "local", None))
        if _has_ray():
            workers = 1
            while workers <= available:
                configurations.append((device, "ray", workers))
                workers *= 2
    rows, baseline = [], {}
    for device, executor, workers in configurations:
        with tempfile.TemporaryDirectory() as folder:
            out = Path(folder) / "sweep"
            command = [sys.executable, "-m", "terrasim", "sweep", "sweep-coarse", "--out", str(out), "--quiet",
                       "--device", device, "--executor", executor, *sum((["--set", o] for o in overrides), [])]
            if workers:
                command += ["--workers", str(workers)]
            started = time.perf_counter()
            done = subprocess.run(command, capture_output=True, text=True)
            seconds = time.perf_counter() - started
            if done.returncode != 0:
                rows.append({"suite": "sweep-scaling", "case": f"{executor} x{workers or ''}", "device": device,
                             "error": (done.stderr or done.stdout).strip().splitlines()[-1][:120]})
                continue
            manifest = json.loads((out / "manifest.json").read_text())
        scenarios = int(manifest["scenarios"])
        key = (device, executor)
        if workers == 1:
            baseline[key] = seconds
        efficiency = baseline[key] / (workers * seconds) if workers and key in baseline else None
        rows.append({"suite": "sweep-scaling", "case": f"{executor}" + (f", {workers} worker(s)" if workers else
                                                                        ", batched in-process"),
                     "device": device, "scenarios": scenarios, "wall [s]": seconds,
                     "scenarios/s": scenarios / seconds, "parallel efficiency": efficiency})
    return rows
