"""A long particle rig run's checkpoint: the run saved at a chunk's end every ``every`` seconds of wall time (one
.npz, written atomically, uncompressed), and a run started from such a file fast-forwarded to it, so that a run cut
off (a time limit, a lost machine) goes on from its last save and ends as the uncut run would (the steps are
deterministic on one backend and device up to the atomic adds' order; the lattice's arrays are each step's scratch).

The run is replayed in its own order: its phases' host actions (the body set down, the load ramped, the damping
off) are taken again and their chunks of steps skipped up to the saved step, where the saved state replaces the
run's; values a phase computed from the particles (the settled surface) come from the file. A file is taken only
for the run that wrote it: the caller's settings (``identity``) and the run's own plan (its time step, particle
count, phases, chunk, backend and device: ``start``) must both match. A run asked to stop (``should_stop``: a
signal, a time limit) is saved at its chunk's end and ends with ``RunStopped``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from terrasim import io
from terrasim.errors import InputError
from terrasim.particles.simulation import SNAPSHOT


class RunStopped(Exception):
    """A run asked to stop, saved at the end of its chunk: ``path`` (None: a keeper without a file, nothing
    saved) goes on with ``resume``; ``steps``: the step it was saved at."""

    def __init__(self, path: Path | None, steps: int):
        self.path, self.steps = path, steps
        saved = f"saved at step {steps} in {path}" if path is not None else f"at step {steps}, not saved"
        super().__init__(f"the run stopped on request, {saved}")


class RunKeeper:
    """The records of one run by chunk (``records``: (phase, records) pairs, in order), its computed values, and
    where asked its checkpoint: ``path`` (None: kept in memory only), saved every ``every`` s of wall time;
    ``identity`` (JSON-able: the run's settings) must match a file's to resume from it; ``resume`` takes ``path``
    where it exists (its settings checked now, its arrays read when the run starts); ``should_stop()``, asked at
    each chunk's end, true: the run is saved there and ``RunStopped`` raised."""

    def __init__(self, path: Path | None = None, every: float = 300.0, identity: dict | None = None,
                 resume: bool = False, should_stop=None):
        self.path, self.every = (Path(path) if path is not None else None), float(every)
        self.should_stop = should_stop or (lambda: False)
        self.identity = json.loads(json.dumps(identity or {}))
        self.records: list[tuple[str, np.ndarray]] = []
        self.values: dict[str, float] = {}
        self.elapsed_before = 0.0  # wall seconds the saved part of the run took
        self.plan: dict | None = None
        self._meta = None  # the file's, where the run resumes from it
        self._saved = None  # its arrays, from ``start`` to the restore
        if resume and self.path is not None and self.path.is_file():
            self._meta = io.read_checked(self.path, self._read_meta, "--resume", "a particle rig checkpoint")
        self._started = self._last = time.perf_counter()

    @property
    def resumed_at(self) -> int:
        """The saved step the run fast-forwards to (0: none)."""
        return int(self._meta["steps"]) if self._meta is not None else 0

    @property
    def elapsed(self) -> float:
        """The run's wall time [s], its saved part included."""
        return self.elapsed_before + time.perf_counter() - self._started

    def start(self, plan: dict) -> None:
        """The run begins (its wall clock, the time to the next save); ``plan``: what fixes its steps (JSON-able),
        which a file resumed from must share (an ``InputError`` on --resume naming what differs). A keeper serves
        one run."""
        if self.plan is not None:
            raise ValueError("a RunKeeper serves one run: make another for the next")
        self.plan = json.loads(json.dumps(plan))
        if self._meta is not None:
            _refuse_other(self.path, "run", self._meta["plan"], self.plan)
            self._saved = io.read_checked(self.path, self._read_arrays, "--resume", "a particle rig checkpoint")
        self._started = self._last = time.perf_counter()

    def skips(self, run, count: int, deepest: np.ndarray | None) -> bool:
        """True where the next ``count`` steps end at or before the saved step: the run's counter moves on, no step
        is taken. The chunk that ends at the saved step puts the saved state in the run's place (``deepest`` too,
        in place) there, before the host's next action, as the save was taken."""
        if self._saved is None:
            return False
        target = self.resumed_at
        if run.state.steps + count > target:
            raise InputError("--resume", str(self.path), f"a checkpoint saved between this run's chunks (it was "
                             f"saved at step {target}, the run's chunk goes from {run.state.steps} to "
                             f"{run.state.steps + count}): delete it to start the run again")
        run.state.steps += count
        if run.state.steps == target:
            run.restore(self._saved["run"])
            if deepest is not None:
                deepest[:] = self._saved["deepest"]
            self._saved = None
        return True

    def finish(self) -> None:
        """The run's steps are done: an ``InputError`` where it never reached the saved step."""
        if self._saved is not None:
            raise InputError("--resume", str(self.path), f"a checkpoint this run reaches (saved at step "
                             f"{self.resumed_at}: delete it to start the run again)")

    def value(self, name: str, compute) -> float:
        """``compute()``'s value, computed once a run (a resumed run takes the saved one)."""
        if name not in self.values:
            self.values[name] = float(compute())
        return self.values[name]

    def add(self, run, phase: str | None, records: np.ndarray, deepest: np.ndarray | None) -> None:
        """A chunk's end: its records kept under ``phase`` (None: not recorded); the run saved where ``every`` has
        passed since the last save, or where the run is asked to stop (then ``RunStopped``)."""
        if phase is not None:
            self.records.append((phase, records))
        stop = self.should_stop()
        if self.path is not None and (stop or time.perf_counter() - self._last >= self.every):
            self.save(run, deepest)
        if stop:
            raise RunStopped(self.path, int(run.state.steps))

    def save(self, run, deepest: np.ndarray | None) -> None:
        meta = {"identity": self.identity, "plan": self.plan, "values": self.values, "steps": int(run.state.steps),
                "phases": [phase for phase, _ in self.records], "lengths": [len(part) for _, part in self.records],
                "elapsed": self.elapsed}
        parts = [part for _, part in self.records]
        stacked = np.concatenate(parts) if parts else np.zeros((0, 1, 1))
        saved = {f"run.{name}": value for name, value in run.snapshot().items()}
        io.write_npz(self.path, compress=False, meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8),
                     records=stacked, deepest=np.asarray(deepest if deepest is not None else [], dtype=np.float64),
                     **saved)
        self._last = time.perf_counter()

    def discard(self) -> None:
        """The run is complete (or is not to be resumed): its checkpoint goes."""
        if self.path is not None:
            self.path.unlink(missing_ok=True)

    def _read_meta(self, path: Path) -> dict:
        with np.load(path) as data:
            meta = json.loads(bytes(data["meta"]).decode())
            missing = [name for name in ("records", "deepest", *(f"run.{key}" for key in SNAPSHOT))
                       if name not in data.files]
        if missing:
            raise InputError("--resume", str(path), f"a particle rig checkpoint of this terrasim version (it lacks "
                             f"{missing[0]}): delete it to start the run again")
        _refuse_other(path, "settings", meta["identity"], self.identity)
        return meta

    def _read_arrays(self, path: Path) -> dict:
        meta = self._meta
        with np.load(path) as data:
            run = {key: data[f"run.{key}"] for key in SNAPSHOT}
            records, deepest = data["records"], data["deepest"]
        bounds = np.cumsum([0] + meta["lengths"])
        self.records = [(phase, records[low:high]) for phase, low, high in zip(meta["phases"], bounds, bounds[1:])]
        self.values, self.elapsed_before = dict(meta["values"]), float(meta["elapsed"])
        return {"run": run, "deepest": deepest}


def _refuse_other(path: Path, what: str, held: dict, wanted: dict) -> None:
    """An ``InputError`` on --resume where a checkpoint's ``held`` settings or plan differ from this run's, naming
    the first few that do (``material.cohesion``)."""
    differs = sorted(io.differing_settings(held, wanted, both_ways=True), key=lambda difference: difference[0])
    if differs:
        shown = ", ".join(f"{name} = {old!r} there, {new!r} here" for name, old, new in differs[:3])
        raise InputError("--resume", str(path), f"a checkpoint of this run's {what} (it differs in {shown}; delete "
                         "it to start the run again)")
