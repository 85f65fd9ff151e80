"""Traverse sweeps (``kind = "traverse"``): every scenario a vehicle on its own terrain, traversing it, all the worlds
of a chunk as one batched traverse (``terrasim.simulation.batch``).

The axes are scene keys, as ``--set`` takes them (``drive.layout``, ``terrain.slope``, ``terrain.soil``,
``terrain.seed`` for another rough terrain and soil field, ``vehicle.eccentricity``, ...): a scenario is the scene
with its axes' values set, checked as ``terrasim run --check`` checks a scene, every scenario before any work.
Scenarios on one grid (cell size, length, width, samples, backend) share chunks of ``chunk_size`` worlds; each
grid its own. A chunk writes, atomically: ``parts/chunk-K.parquet`` (per scenario: its status, reason and outputs,
as every sweep's long table), ``series/chunk-K.parquet`` (every world's time series, with its scenario's columns),
``terrain/chunk-K.npz`` (each world's final height, ``scenario_<id>``) and, for the scenarios ``frames_for`` names,
``frames/scenario-<id>.npz``; a running chunk checkpoints every ``checkpoint_every`` steps, and a resumed sweep goes
on from there to the tables an uninterrupted one writes. At the end: ``results.parquet``, ``timeseries.parquet``,
``terrain_final.npz`` and ``mobility.parquet`` (per scenario with its seed axis folded: the share of terrains
crossed).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import shutil
import time
from pathlib import Path

import numpy as np
import pandas as pd

from terrasim import io
from terrasim.errors import InputError
from terrasim.kernels.memory import check_fits
from terrasim.scene.scene import load_scene
from terrasim.sweep.spec import Range, SweepSpec

SEED_AXIS = "terrain.seed"
# per world: the terrain's model and state grids (2 + 5 float32), its tables and slots, the host's copy of a
# time-series row a step (24 float32) and of its final terrain
BYTES_PER_CELL = 7 * 4 + 5 * 4
WORLD_BYTES = 4096


@dataclasses.dataclass(frozen=True)
class TraverseChunk:
    """A unit of work: scenarios of one grid, as plain data (their overrides)."""

    index: int
    grid: tuple  # (cell size, length, width, samples, backend)
    scenarios: list  # [{"scenario": id, axis: value, ...}]

    @property
    def key(self) -> str:
        return f"{self.index:06d}"


def expand(spec: SweepSpec) -> list[dict]:
    """Every scenario: the axes' values (their cartesian product, times the explicit points), with an id."""
    names = list(spec.axes)
    values = [spec.axes[n].values() if isinstance(spec.axes[n], Range) else list(spec.axes[n]) for n in names]
    scenarios = []
    for point in spec.points or [{}]:
        for combination in itertools.product(*values):
            scenarios.append({**point, **dict(zip(names, combination))})
    return [{"scenario": number, **scenario} for number, scenario in enumerate(scenarios)]


def overrides_of(scenario: dict) -> list[str]:
    """The ``--set`` overrides of a scenario's axis values."""
    return [f"{key}={_shown(value)}" for key, value in scenario.items() if key != "scenario"]


def _shown(value) -> str:
    """A value as TOML writes it (a range's whole numbers as integers: a seed, a count)."""
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return repr(value)


def plan(scene, spec: SweepSpec, base_overrides: list[str]) -> list[TraverseChunk]:
    """The chunks of a traverse sweep, each scenario's scene checked, as a world of a batch too (an error names the
    scenario, its key and value) and each chunk's memory checked before any work."""
    from terrasim.simulation.batch import check_world

    groups = {}
    for scenario in expand(spec):
        try:
            world = load_scene(scene.source, [*base_overrides, *overrides_of(scenario)])
            check_world(world)
        except InputError as error:
            raise InputError(f"sweep scenario {scenario['scenario']}: {error.field}", error.value,
                             error.accepted) from None
        terrain, run = world.spec.terrain, world.spec.run
        grid = (terrain.cell_size, terrain.length, terrain.width, run.samples, run.backend)
        groups.setdefault(grid, []).append((scenario, world))
    chunks = []
    for grid, members in groups.items():
        for start in range(0, len(members), spec.chunk_size):
            chunks.append(TraverseChunk(len(chunks), grid, [s for s, _ in members[start:start + spec.chunk_size]]))
        _check_memory(spec, grid, members[0][1])
    return chunks


def _check_memory(spec: SweepSpec, grid: tuple, scene) -> None:
    cells = scene.heights.size
    steps = int(np.ceil(scene.spec.run.distance / (scene.spec.run.step_length or grid[0])))
    per_world = cells * BYTES_PER_CELL + WORLD_BYTES + steps * 24 * 4
    limit = spec.memory_limit_gb * 2**30 if spec.memory_limit_gb else None
    worlds = spec.chunk_size
    try:
        check_fits("sweep.chunk_size", worlds, worlds * per_world, f"a chunk of {worlds} worlds", limit)
    except InputError as error:
        from terrasim.kernels.memory import MEMORY_SHARE, physical_memory

        fit = max(int((limit or MEMORY_SHARE * physical_memory()) // per_world), 0)
        raise InputError("sweep.chunk_size", worlds, f"at most {fit} worlds of this grid ({cells} cells each) in "
                         f"this memory ({error.accepted})") from None


def evaluate_chunk(source: str, base_overrides: list[str], chunk: TraverseChunk, spec: SweepSpec, device: str,
                   checkpoint=None, on_checkpoint=None, progress=None):
    """The chunk's worlds as one batched traverse: (per-scenario table, time series, final terrains, frames)."""
    from terrasim.kernels.registry import get_backend
    from terrasim.simulation.batch import run_batch
    from terrasim.simulation.outputs import summarise_results

    scenes = [load_scene(source, [*base_overrides, *overrides_of(s)]) for s in chunk.scenarios]
    framed = [k for k, s in enumerate(chunk.scenarios) if s["scenario"] in set(spec.frames_for)]
    backend = get_backend(chunk.grid[4], device)
    results = run_batch(scenes, backend, frames_for=framed, resume=checkpoint, on_checkpoint=on_checkpoint,
                        checkpoint_every=spec.checkpoint_every, progress=progress)
    rows, series, terrains, frames = [], [], {}, {}
    for scenario, scene, result in zip(chunk.scenarios, scenes, results):
        values = _outputs(scene, result, summarise_results)
        base = {**scenario, "model": "grid", "status": result.status, "reason": result.reason}
        rows += [{**base, "output": name, "value": values[name]} for name in spec.output_names()]
        table = result.timeseries.copy()
        for key, value in reversed(list(scenario.items())):
            table.insert(0, key, value)
        series.append(table)
        terrains[f"scenario_{scenario['scenario']}"] = result.final_state["height"]
        if scenario["scenario"] in set(spec.frames_for):
            frames[scenario["scenario"]] = result
    return pd.DataFrame(rows), pd.concat(series, ignore_index=True), terrains, frames


def _outputs(scene, result, summarise_results) -> dict:
    series = result.timeseries
    ok = series[series["status"] == "ok"] if len(series) else series
    summary = summarise_results(scene, result) if len(ok) else {}
    rut = result.height_initial - result.final_state["height"]
    return {"mean_effort": float(ok["effective_effort_N"].mean()) if len(ok) else np.nan,
            "steady_effort": float(summary.get("steady_effective_effort_N", np.nan)),
            "distance": float(series["distance_m"].iloc[-1]) if len(series) else 0.0,
            "max_rut_depth": float(np.max(rut)), "mobile": 1.0 if result.status == "complete" else 0.0}


def run(sweep, store, manifest: dict, base_overrides: list[str], show_progress: bool, finished, pending,
        ray=None) -> None:
    """The ``pending`` chunks (keys) of ``sweep`` (a ``SweepPlan`` of kind traverse): here, each resumed from its
    checkpoint; or, given ``ray``, each a Ray task (a chunk is resumed whole: a cluster's workers may not share this
    folder)."""
    from terrasim.progress import Progress
    from terrasim.simulation import checkpoints

    done = {chunk.key for chunk in sweep.chunks} - set(pending)
    total = sum(len(c.scenarios) for c in sweep.chunks)
    with Progress("sweep", total=total, units="worlds", show=show_progress,
                  completed=sum(len(c.scenarios) for c in sweep.chunks if c.key in done)) as progress:
        if ray is not None:
            _run_on_ray(ray, sweep, store, base_overrides, finished, [c for c in sweep.chunks if c.key not in done],
                        progress)
            done = {chunk.key for chunk in sweep.chunks}  # every chunk written: nothing left for the loop below
        for number, chunk in enumerate(sweep.chunks, start=1):
            if chunk.key in done:
                continue
            before = progress.completed

            def stepped(step, count, chunk=chunk, before=before, number=number):
                # a chunk's worlds step together: its share of them done as its steps are
                progress.update(before + len(chunk.scenarios) * (step + 1) // (count + 1),
                                detail=f"chunk {number}/{len(sweep.chunks)}, step {step + 1}/{count + 1}")

            folder = store.folder / "running" / chunk.key
            folder.mkdir(parents=True, exist_ok=True)
            digest = f"{sweep.digest}:{chunk.key}"
            saved = checkpoints.load(folder, digest)
            started = time.perf_counter()
            table, series, terrains, frames = evaluate_chunk(
                sweep.scene.source, base_overrides, chunk, sweep.spec, sweep.device, checkpoint=saved,
                on_checkpoint=lambda c, folder=folder, digest=digest: checkpoints.save(folder, digest, c),
                progress=stepped)
            write_chunk(store.folder, chunk.key, series, terrains, frames)
            finished(chunk, table, time.perf_counter() - started)
            checkpoints.remove(folder)
            folder.rmdir()
            progress.update(before + len(chunk.scenarios), detail=f"chunk {number}/{len(sweep.chunks)} written")
    if (store.folder / "running").is_dir() and not any((store.folder / "running").iterdir()):
        (store.folder / "running").rmdir()


def _run_on_ray(ray, sweep, store, base_overrides, finished, chunks, progress) -> None:
    """Each chunk a Ray task on its own device (``ray_executor.traverse_task``), written here as it comes back."""
    from terrasim.sweep.ray_executor import as_completed, submit, traverse_task

    futures = submit(ray, chunks, (sweep.scene.source, base_overrides, sweep.spec), sweep.device, traverse_task)
    for chunk, ((table, series, terrains, frames), seconds) in as_completed(ray, futures):
        write_chunk(store.folder, chunk.key, series, terrains, frames)
        finished(chunk, table, seconds)
        stale = store.folder / "running" / chunk.key  # an earlier local run's checkpoint of this chunk
        if stale.is_dir():
            shutil.rmtree(stale)
        progress.advance(len(chunk.scenarios), detail=f"chunk {chunk.key} written")


def write_chunk(folder: Path, key: str, series: pd.DataFrame, terrains: dict, frames: dict) -> None:
    """A chunk's time series, final terrains and kept frames (before its part, which marks it done)."""
    from terrasim.simulation.outputs import FORMAT_VERSION

    io.write_parquet(folder / "series" / f"chunk-{key}.parquet", series)
    io.write_npz(folder / "terrain" / f"chunk-{key}.npz", **terrains)
    for scenario, result in frames.items():
        io.write_npz(folder / "frames" / f"scenario-{scenario}.npz", format_version=FORMAT_VERSION,
                     height_m=result.frames_height, height_initial_m=result.height_initial,
                     time_s=result.frames_time, rear_x_m=result.frames_rear_x, front_x_m=result.frames_front_x,
                     cell_size_m=result.cell_size, origin_m=np.array(result.origin))


def finish(folder: Path, results: pd.DataFrame) -> None:
    """The sweep's whole tables: the time series, the final terrains and the mobility (the share of seeds, rough
    terrains and soil fields, on which each scenario went the whole way)."""
    parts = sorted((folder / "series").glob("chunk-*.parquet"))
    io.write_parquet(folder / "timeseries.parquet", pd.concat([pd.read_parquet(p) for p in parts],
                                                              ignore_index=True))
    terrains = {}
    for path in sorted((folder / "terrain").glob("chunk-*.npz")):
        with np.load(path) as data:
            terrains.update({name: data[name] for name in data.files})
    io.write_npz(folder / "terrain_final.npz", **terrains)
    mobility = mobility_table(results)
    if not mobility.empty:
        io.write_parquet(folder / "mobility.parquet", mobility)


def mobility_table(results: pd.DataFrame) -> pd.DataFrame:
    """Per combination of the axes other than the seed: how many terrains it crossed of how many, and its mean
    T_D over those it crossed."""
    mobile = results[results["output"] == "mobile"]
    if mobile.empty:
        return pd.DataFrame()
    axes = [c for c in mobile.columns if c not in ("scenario", "model", "status", "reason", "output", "value",
                                                   "chunk", "seconds", SEED_AXIS)]
    if not axes:  # the seed the only axis: one share over all worlds
        return pd.DataFrame({"worlds": [len(mobile)], "mobility": [float(mobile["value"].mean())]})
    grouped = mobile.groupby(axes, dropna=False)["value"]
    return pd.DataFrame({"worlds": grouped.size(), "mobility": grouped.mean()}).reset_index()


def export_world(folder: Path, world: int, out: Path) -> Path:
    """World ``world`` of a finished traverse sweep in ``folder`` as a run folder of its own (``terrasim run``'s
    files), for ``render`` and ``report``: its time series, final terrain and, where the sweep kept them, its
    frames (else its start and end). ``InputError`` naming ``--world`` for a world the sweep does not hold."""
    from terrasim.kernels.registry import get_backend
    from terrasim.simulation.outputs import write_run
    from terrasim.simulation.traverse import TraverseResult

    folder = Path(folder)
    results = pd.read_parquet(folder / "results.parquet")
    ids = sorted(int(k) for k in results["scenario"].unique())
    if world not in ids:
        raise InputError("--world", world, f"a scenario of this sweep: {ids[0]} to {ids[-1]}")
    manifest = json.loads((folder / "manifest.json").read_text())
    row = results[results["scenario"] == world].iloc[0]
    spec = SweepSpec.model_validate(manifest["spec"])
    scenario = {"scenario": world, **{axis: _plain(row[axis]) for axis in expand_axes(spec) if axis in row}}
    scene = load_scene(manifest["scene"]["source"], [*manifest.get("overrides", []), *overrides_of(scenario)])
    series = pd.read_parquet(folder / "timeseries.parquet")
    series = series[series["scenario"] == world].drop(columns=[c for c in scenario if c in series.columns])
    with np.load(folder / "terrain_final.npz") as terrains:
        final = terrains[f"scenario_{world}"]
    frames_path = folder / "frames" / f"scenario-{world}.npz"
    if frames_path.is_file():
        with np.load(frames_path) as frames:
            heights, times, rears, fronts = (frames["height_m"], frames["time_s"], frames["rear_x_m"],
                                             frames["front_x_m"])
    else:  # kept only its final terrain: a start and an end
        heights = np.stack([scene.heights, final])
        times = np.array([0.0, float(series["time_s"].iloc[-1])])
        rears = np.array([float(series["rear_x_m"].iloc[0]), float(series["rear_x_m"].iloc[-1])])
        fronts = np.array([float(series["front_x_m"].iloc[0]), float(series["front_x_m"].iloc[-1])])
    state = {"height": final, **{name: np.zeros_like(final) for name in ("sinkage_max", "pressure_max", "recovery",
                                                                         "displaced")}}
    result = TraverseResult(timeseries=series.reset_index(drop=True), frames_height=heights, frames_time=times,
                            frames_rear_x=rears, frames_front_x=fronts, final_state=state,
                            height_initial=scene.heights, soil_index=scene.soil_index,
                            cell_size=scene.spec.terrain.cell_size, origin=(0.0, 0.0), status=str(row["status"]),
                            reason=str(row["reason"]), volume={}, seconds=0.0, steps_per_second=float("nan"))
    backend = get_backend(scene.spec.run.backend, "cpu")
    write_run(Path(out), scene, backend, result, complete=True)
    return Path(out)


def expand_axes(spec: SweepSpec) -> list[str]:
    return list(spec.axes) + [key for point in spec.points for key in point]


def _plain(value):
    return value.item() if hasattr(value, "item") else value


def world_folder(folder: Path, world: int) -> Path:
    """``export_world`` into ``FOLDER/worlds/<id>`` (once; a later call finds it there)."""
    folder = Path(folder)
    if not (folder / "manifest.json").is_file() or not (folder / "timeseries.parquet").is_file():
        raise InputError("--world", world, f"a world of a finished traverse sweep ({folder} holds none)")
    out = folder / "worlds" / str(world)
    if not (out / "summary.json").is_file():
        export_world(folder, world, out)
    return out
