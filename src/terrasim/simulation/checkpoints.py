"""Checkpoints of a traverse: everything needed to continue it, in one atomically written file beside the outputs.

A run killed at any moment leaves the last complete checkpoint (or none); ``terrasim run --resume`` continues from
it and reaches the same final result as a run that was never stopped (the traverse is deterministic, and the solver
state carried between steps is in the checkpoint: the grid traverse's front axle load it starts from, the batch's
tables, SCM's body and nodes, the particle traverse's every particle and its drive's setup).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from terrasim import io
from terrasim.errors import InputError
from terrasim.simulation.batch import BatchCheckpoint
from terrasim.simulation.particle_traverse import ParticleCheckpoint
from terrasim.simulation.scm_traverse import ScmCheckpoint
from terrasim.simulation.traverse import Checkpoint

NAME = "checkpoint.npz"


def exists(folder) -> bool:
    return (Path(folder) / NAME).is_file()


def save(folder, digest: str, checkpoint: Checkpoint | BatchCheckpoint | ScmCheckpoint | ParticleCheckpoint) -> None:
    if isinstance(checkpoint, ParticleCheckpoint):
        _save_particles(folder, digest, checkpoint)
        return
    if isinstance(checkpoint, BatchCheckpoint):
        _save_batch(folder, digest, checkpoint)
        return
    if isinstance(checkpoint, ScmCheckpoint):
        _save_scm(folder, digest, checkpoint)
        return
    meta = {"digest": digest, "step": checkpoint.step, "rear_x": checkpoint.rear_x, "front_x": checkpoint.front_x,
            "inclination": checkpoint.inclination, "elapsed": checkpoint.elapsed,
            "front_load_hint": checkpoint.front_load_hint, "rows": checkpoint.rows, "volume": checkpoint.volume,
            "rut_written": checkpoint.rut_written, "frame_meta": [[t, r, f] for t, r, f, _ in checkpoint.frames]}
    frames = np.stack([h for *_, h in checkpoint.frames]) if checkpoint.frames else np.zeros((0, 1, 1))
    arrays = {f"state_{k}": v for k, v in checkpoint.state.items()}
    io.write_npz(Path(folder) / NAME, meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8), frames=frames,
                 **arrays)


def load(folder, digest: str) -> Checkpoint | None:
    path = Path(folder) / NAME
    if not path.is_file():
        return None
    return io.read_checked(path, lambda p: _read(p, folder, digest), "--resume", "a checkpoint of terrasim run")


def _read(path: Path, folder, digest: str) -> Checkpoint | BatchCheckpoint:
    with np.load(path) as data:
        meta = json.loads(bytes(data["meta"]).decode())
        if meta["digest"] != digest:
            raise InputError("--resume", str(folder), "a folder holding a run of the same scene and overrides")
        if meta.get("kind") == "batch":
            return _read_batch(data, meta, path)
        if meta.get("kind") == "scm":
            return _read_scm(data, meta)
        if meta.get("kind") == "particles":
            return _read_particles(data, meta, path)
        if "rut_written" not in meta:
            raise InputError("--resume", str(folder), "a checkpoint of this terrasim version (this one predates the "
                             f"continuous rut and cannot continue: delete {path} to start the run again)")
        frames = [(t, r, f, data["frames"][k]) for k, (t, r, f) in enumerate(meta["frame_meta"])]
        state = {k.removeprefix("state_"): data[k] for k in data.files if k.startswith("state_")}
    return Checkpoint(meta["step"], meta["rear_x"], meta["front_x"], meta["inclination"], meta["elapsed"],
                      meta["front_load_hint"], meta["rows"], frames, state, meta["volume"], meta["rut_written"])


def _save_batch(folder, digest: str, checkpoint: BatchCheckpoint) -> None:
    """A batch's checkpoint: its tables, terrains, recorded rows and frames as arrays, the rest in the JSON meta."""
    frames = [np.stack([h for *_, h in world]) if world else np.zeros((0, 1, 1)) for world in checkpoint.frames]
    meta = {"digest": digest, "kind": "batch", "step": checkpoint.step,
            "failed": [[k, w, status, reason] for (k, w), (status, reason) in checkpoint.failed.items()],
            "frame_meta": [[[t, r, f] for t, r, f, _ in world] for world in checkpoint.frames],
            "status": list(checkpoint.status), "reason": list(checkpoint.reason), "counters": list(checkpoint.counters)}
    arrays = {f"table_{k}": v for k, v in checkpoint.tables.items()}
    arrays.update({f"state_{k}": v for k, v in checkpoint.state.items()})
    arrays.update({f"frames_{w}": f for w, f in enumerate(frames)})
    io.write_npz(Path(folder) / NAME, meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8),
                 outputs=checkpoint.outputs, running=checkpoint.running, steps=checkpoint.steps, **arrays)


def _read_batch(data, meta, path: Path) -> BatchCheckpoint:
    from terrasim.kernels.physics import batch_step as B

    if data["table_motion"].shape[-1] != B.MOTION_COUNT:
        raise InputError("--resume", str(path.parent), "a checkpoint of this terrasim version (this one predates the "
                         f"batch's present tables and cannot continue: delete {path} to start again)")
    frames = [[(t, r, f, data[f"frames_{w}"][k]) for k, (t, r, f) in enumerate(world)]
              for w, world in enumerate(meta["frame_meta"])]
    tables = {k.removeprefix("table_"): data[k] for k in data.files if k.startswith("table_")}
    state = {k.removeprefix("state_"): data[k] for k in data.files if k.startswith("state_")}
    failed = {(k, w): (status, reason) for k, w, status, reason in meta["failed"]}
    return BatchCheckpoint(meta["step"], tables, state, data["outputs"], data["running"], data["steps"], failed,
                           frames, np.array(meta["status"], dtype=object), np.array(meta["reason"], dtype=object),
                           tuple(meta["counters"]))


def _save_scm(folder, digest: str, checkpoint: ScmCheckpoint) -> None:
    """SCM's time-stepped traverse: its body and nodes, rows and frames."""
    frames = np.stack([h for *_, h in checkpoint.frames]) if checkpoint.frames else np.zeros((0, 1, 1))
    meta = {"digest": digest, "kind": "scm", "step": checkpoint.step, "rows": checkpoint.rows,
            "seconds": checkpoint.seconds, "frame_meta": [[t, r, f] for t, r, f, _ in checkpoint.frames]}
    arrays = {f"state_{k}": v for k, v in checkpoint.state.items()}
    io.write_npz(Path(folder) / NAME, meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8), frames=frames,
                 body=checkpoint.body_state, **arrays)


def _read_scm(data, meta) -> ScmCheckpoint:
    frames = [(t, r, f, data["frames"][k]) for k, (t, r, f) in enumerate(meta["frame_meta"])]
    state = {k.removeprefix("state_"): data[k] for k in data.files if k.startswith("state_")}
    return ScmCheckpoint(meta["step"], data["body"], state, meta["rows"], frames, meta["seconds"])


def _save_particles(folder, digest: str, checkpoint: ParticleCheckpoint) -> None:
    """The particle traverse's: every particle's state (uncompressed: float32 compresses little), rows and frames."""
    frames = np.stack([h for *_, h in checkpoint.frames])
    meta = {"digest": digest, "kind": "particles", "step": checkpoint.step, "rows": checkpoint.rows,
            "seconds": checkpoint.seconds, "frame_meta": [[t, r, f] for t, r, f, _ in checkpoint.frames],
            "surface_z": checkpoint.surface_z, "drive_start": checkpoint.drive_start,
            "front_load": checkpoint.front_load, "plan": checkpoint.plan}
    arrays = {f"run_{k}": v for k, v in checkpoint.snapshot.items()}
    io.write_npz(Path(folder) / NAME, compress=False, meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8),
                 frames=frames, height_initial=checkpoint.height_initial, inside=checkpoint.inside, **arrays)


def _read_particles(data, meta, path: Path) -> ParticleCheckpoint:
    from terrasim.particles.simulation import SNAPSHOT

    missing = [key for key in SNAPSHOT if f"run_{key}" not in data.files]
    if missing:
        raise InputError("--resume", str(path.parent), "a checkpoint of this terrasim version (this one lacks "
                         f"{missing[0]}: delete {path} to start the run again)")
    heights = data["frames"]
    frames = [(t, r, f, heights[k]) for k, (t, r, f) in enumerate(meta["frame_meta"])]
    return ParticleCheckpoint(meta["step"], {key: data[f"run_{key}"] for key in SNAPSHOT}, meta["rows"], frames,
                              data["height_initial"], meta["surface_z"], meta["drive_start"], meta["front_load"],
                              data["inside"], meta["seconds"], meta.get("plan", {}))


def written_summary(folder) -> dict | None:
    """The summary a run (complete or stopped) left in ``folder``, if any."""
    path = Path(folder) / "summary.json"
    if not path.is_file():
        return None
    summary = io.read_json(path, "--resume", "a run's summary (JSON)")
    return summary if isinstance(summary, dict) else None


def remove(folder) -> None:
    (Path(folder) / NAME).unlink(missing_ok=True)
