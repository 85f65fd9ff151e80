"""``terrasim sweep``: plan (expand, check, estimate), execute (locally or on Ray), store, derive, plot.

Everything that can be wrong with a sweep (an unknown axis, an empty range, a scenario out of range, a sweep beyond
memory, a Ray cluster that does not answer) is found before the first scenario is solved.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import pandas as pd

from terrasim import io
from terrasim.errors import InputError, check_range, named_as
from terrasim.kernels.memory import check_fits
from terrasim.kernels.registry import check_device
from terrasim.scene.files import validate
from terrasim.scene.scene import load_scene
from terrasim.sweep import derive as derived_outputs
from terrasim.sweep.checks import check_values
from terrasim.sweep.evaluate import estimate_bytes, evaluate_chunk
from terrasim.sweep.spec import SweepSpec, chunks, digest, expand
from terrasim.sweep.store import SweepStore, now


@dataclasses.dataclass
class SweepPlan:
    scene: object
    spec: SweepSpec
    chunks: list
    scenario_count: int
    digest: str
    device: str
    overrides: list = dataclasses.field(default_factory=list)  # the --set overrides every scenario starts from


def plan(scene_path, overrides=None, *, device: str | None = None, chunk_size: int | None = None) -> SweepPlan:
    scene = load_scene(scene_path, overrides)
    if not scene.spec.sweep:
        raise InputError("sweep", "<missing>", "a [sweep] table in the scene (axes, models, outputs)")
    if scene.spec.run.model != "grid":  # a sweep solves its own [sweep] models; it would run the grid's silently
        raise InputError("run.model", scene.spec.run.model, "grid in a sweep (an SCM or particle traverse runs with "
                         "terrasim run)")
    spec = validate(SweepSpec, scene.spec.sweep, source=scene.source, prefix="sweep")
    if chunk_size is not None:
        chunk_size = int(check_range("--chunk-size", chunk_size, low=1, high=1_000_000))
        spec = spec.model_copy(update={"chunk_size": chunk_size})
    if spec.kind == "traverse":
        from terrasim.sweep import traverse

        work = traverse.plan(scene, spec, list(overrides or []))
        device = device or scene.spec.run.device
        return SweepPlan(scene, spec, work, sum(len(c.scenarios) for c in work), digest(spec, scene.digest()), device,
                         list(overrides or []))
    s = scene.spec
    defaults = {
        "layout": s.drive.layout, "eccentricity": scene.vehicle.eccentricity, "pull_height": scene.vehicle.pull_height,
        "slope": float(s.terrain.slope_at(0.0)), "slip": s.drive.slip_at(0.0),
        "load": scene.vehicle.weight / (2 * scene.vehicle.wheels_per_axle), "weight": scene.vehicle.weight,
        "cell_size": s.terrain.cell_size, "backend": s.run.backend, "soil_mode": s.drive.soil_mode,
        "samples": s.run.samples,
    }
    scenarios = expand(spec, defaults)
    check_values(spec, scene, scenarios)
    work = chunks(scenarios, spec.chunk_size)
    device = device or s.run.device
    plan = SweepPlan(scene, spec, work, len(scenarios), digest(spec, scene.digest()), device)
    _check_memory(plan)
    return plan


def _check_memory(plan: SweepPlan) -> None:
    if "grid" not in plan.spec.models:
        return
    peak = max(estimate_bytes(chunk, plan.scene.vehicle, plan.spec.kind) for chunk in plan.chunks)
    limit = plan.spec.memory_limit_gb * 2**30 if plan.spec.memory_limit_gb else None
    check_fits("sweep.chunk_size", plan.spec.chunk_size, peak, "a chunk (use smaller chunks)", limit)


def _backends(sweep: SweepPlan) -> list[str]:
    """The backends of the sweep's grid chunks."""
    if sweep.spec.kind == "traverse":
        return sorted({str(chunk.grid[4]) for chunk in sweep.chunks})
    return sorted({str(chunk.group["backend"]) for chunk in sweep.chunks}) if "grid" in sweep.spec.models else []


def _check_devices(sweep: SweepPlan, field: str, here: bool) -> None:
    """Each grid chunk's backend on the sweep's device, before the first chunk (where a device the machine lacks
    would only be a row of errors). On a Ray cluster at an address the devices are its machines': only the
    spelling is checked then."""
    with named_as({"device": field}):
        for backend in _backends(sweep):
            check_device(backend, sweep.device, here=here)


def run_sweep(scene_path, out: Path, *, overrides=None, executor: str = "local", resume: bool = False,
              ray_address: str | None = None, device: str | None = None, chunk_size: int | None = None,
              show_progress: bool = True, max_chunks: int | None = None, workers: int | None = None) -> dict:
    """Run (or resume) a sweep into ``out``; returns the manifest."""
    if executor not in ("local", "ray"):
        raise InputError("--executor", executor, "local or ray")
    sweep = plan(scene_path, overrides, device=device, chunk_size=chunk_size)
    _check_devices(sweep, "--device" if device else "run.device", here=executor == "local" or not ray_address)
    # Ray (installed, and its cluster answering) before the folder is touched: a retry then finds it as it was
    ray = _connect_ray(ray_address, workers, sweep.device) if executor == "ray" else None
    store = SweepStore(out)
    with io.OutputLock(out):
        scene = {"name": sweep.scene.name, "source": sweep.scene.source, "hash": sweep.scene.digest(),
                 "hash_without_sweep": _hash_without_sweep(sweep.scene)}
        spec = sweep.spec.model_dump(mode="json")
        manifest = store.prepare(sweep.digest, resume, scene, spec,
                                 "--chunk-size" if chunk_size is not None else "sweep.chunk_size")
        manifest.update({
            "digest": sweep.digest, "scene": scene, "spec": spec, "scenarios": sweep.scenario_count,
            "chunks_total": len(sweep.chunks), "executor": executor, "device": sweep.device,
            "backends": _backends(sweep), "overrides": list(overrides or []),
        })
        manifest.setdefault("started", now())
        manifest.setdefault("chunks", {})
        done = store.done()
        pending = [chunk for chunk in sweep.chunks if chunk.key not in done]
        if max_chunks is not None:
            pending = pending[:max_chunks]
        store.write_manifest(manifest)
        arguments = (sweep.scene.data, sweep.scene.source, sweep.spec.kind, list(sweep.spec.models),
                     list(sweep.spec.output_names()))

        def finished(chunk, table, seconds):
            store.write_part(chunk.key, table)
            statuses = table.drop_duplicates(["scenario", "model"])["status"].value_counts().to_dict()
            manifest["chunks"][chunk.key] = {"scenarios": len(chunk.scenarios), "seconds": seconds,
                                             "status": {k: int(v) for k, v in statuses.items()}}
            store.write_manifest(manifest)

        if sweep.spec.kind == "traverse":
            from terrasim.sweep import traverse

            traverse.run(sweep, store, manifest, sweep.overrides, show_progress, finished,
                         {chunk.key for chunk in pending}, ray)
        else:
            execute = _execute_ray if executor == "ray" else _execute_local
            execute(pending, arguments, sweep.device, finished, show_progress, ray,
                    total=sum(len(c.scenarios) for c in sweep.chunks), already=sum(
                        len(c.scenarios) for c in sweep.chunks if c.key in done))
        complete = store.done() >= {chunk.key for chunk in sweep.chunks}
        if complete:
            _finish(store, sweep, manifest)
        manifest["complete"] = complete
        store.write_manifest(manifest)
    return manifest


def _hash_without_sweep(scene) -> str:
    """The scene's hash without its [sweep] table (whose changes the spec names one by one)."""
    import hashlib
    import json

    data = {key: value for key, value in scene.data.items() if key != "sweep"}
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()


def _finish(store: SweepStore, sweep: SweepPlan, manifest: dict) -> None:
    results = store.collect().sort_values(["scenario", "model", "output"], kind="stable").reset_index(drop=True)
    io.write_parquet(store.folder / "results.parquet", results)
    if sweep.spec.kind == "traverse":
        from terrasim.sweep import traverse

        traverse.finish(store.folder, results)
    for name, table in derived_outputs.derive(results, sweep.spec.derived).items():
        if not table.empty:
            io.write_parquet(store.folder / f"{name}.parquet", table)
    per_scenario = results.drop_duplicates(["scenario", "model"])
    manifest["status"] = {k: int(v) for k, v in per_scenario["status"].value_counts().to_dict().items()}
    manifest["finished"] = now()


def _progress(show, total, already):
    from terrasim.progress import Progress

    return Progress("sweep", total=total, units="scenarios", show=show, completed=already)


def _connect_ray(address, workers, device):
    """Ray at ``address``, or a local cluster of ``workers`` CPUs (GPUs on CUDA)."""
    from terrasim.sweep.ray_executor import connect

    gpu = device.startswith("cuda")
    return connect(address, num_cpus=None if gpu else workers, num_gpus=workers if gpu else None)


def _execute_local(pending, arguments, device, finished, show, ray, total, already):
    with _progress(show, total, already) as progress:
        for chunk in pending:
            started = time.perf_counter()
            table = evaluate_chunk(*arguments, chunk, device)
            finished(chunk, table, time.perf_counter() - started)
            progress.advance(len(chunk.scenarios))


def _execute_ray(pending, arguments, device, finished, show, ray, total, already):
    """Chunks as Ray tasks on the connected ``ray``, each declaring what it needs (one GPU on CUDA, else one CPU);
    Ray schedules them."""
    from terrasim.sweep.ray_executor import as_completed, submit

    with _progress(show, total, already) as progress:
        for chunk, (table, seconds) in as_completed(ray, submit(ray, pending, arguments, device)):
            finished(chunk, table, seconds)
            progress.advance(len(chunk.scenarios))


def read_results(folder) -> pd.DataFrame:
    """A finished sweep's results table: one row per scenario x model x output, every axis a column, and status."""
    path = Path(folder) / "results.parquet"
    if not path.is_file():
        raise InputError("sweep folder", str(folder), "a finished sweep (results.parquet is missing; --resume it)")
    return pd.read_parquet(path)
