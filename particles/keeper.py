"""A long particle rig run's checkpoint: the run saved at a chunk's end every ``every`` seconds of wall time (one
.npz, written atomically, uncompressed), and a run started from such a file fast-forwarded to it, so that a run cut
off (a time limit, a lost machine) goes on from its last save and ends as the uncut run would (the steps are
deterministic on one backend and device up to the atomic adds' order; the lattice's arrays are each step's scratch).

The run is replayed in its own order: its phases' host actions (the body set down, the load ramped, the damping
off) are taken again and their chunks of steps skipped up to the saved step, where the saved state replaces the
run's; values a phase computed from the particles (the settled surface) come from the file.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from terrasim import io
from terrasim.errors import InputError, TerrasimError


class RunKeeper:
    """The records of a run by chunk (``records``: (phase, records) pairs, in order), its computed values, and
    where asked its checkpoint: ``path`` (None: kept in memory only), saved every ``every`` s of wall time;
    ``identity`` (JSON-able: the run's settings) must match a file's to resume from it; ``resume`` reads ``path``
    where it exists."""

    def __init__(self, path: Path | None = None, every: float = 300.0, identity: dict | None = None,
                 resume: bool = False):
        self.path, self.every = (Path(path) if path is not None else None), float(every)
        self.identity = json.loads(json.dumps(identity or {}))
        self.records: list[tuple[str, np.ndarray]] = []
        self.values: dict[str, float] = {}
        self.elapsed_before = 0.0  # wall seconds the saved part of the run took
        self._saved = None
        if resume and self.path is not None and self.path.is_file():
            self._saved = io.read_checked(self.path, self._read, "--resume", "a particle rig checkpoint")
        self.start()

    def start(self) -> None:
        """The run's wall clock starts (and the time to the next save)."""
        self._started = self._last = time.perf_counter()

    @property
    def resumed_at(self) -> int:
        """The saved step the run fast-forwards to (0: none)."""
        return int(self._saved["run"]["steps"]) if self._saved is not None else 0

    @property
    def elapsed(self) -> float:
        """The run's wall time [s], its saved part included."""
        return self.elapsed_before + time.perf_counter() - self._started

    def skips(self, run, count: int, deepest: np.ndarray | None) -> bool:
        """True where the next ``count`` steps end at or before the saved step: the run's counter moves on, no step
        is taken. The chunk that ends at the saved step puts the saved state in the run's place (``deepest`` too,
        in place) there, before the host's next action, as the save was taken."""
        if self._saved is None:
            return False
        target = self.resumed_at
        if run.state.steps + count > target:
            raise TerrasimError(f"the checkpoint {self.path} was saved at step {target}, inside one of this run's "
                                f"chunks (at {run.state.steps} + {count}): delete it to start the run again")
        run.state.steps += count
        if run.state.steps == target:
            run.restore(self._saved["run"])
            if deepest is not None:
                deepest[:] = self._saved["deepest"]
            self._saved = None
        return True

    def value(self, name: str, compute) -> float:
        """``compute()``'s value, computed once a run (a resumed run takes the saved one)."""
        if name not in self.values:
            self.values[name] = float(compute())
        return self.values[name]

    def add(self, run, phase: str | None, records: np.ndarray, deepest: np.ndarray | None) -> None:
        """A chunk's end: its records kept under ``phase`` (None: not recorded); the run saved where ``every`` has
        passed since the last save."""
        if phase is not None:
            self.records.append((phase, records))
        if self.path is not None and time.perf_counter() - self._last >= self.every:
            self.save(run, deepest)

    def save(self, run, deepest: np.ndarray | None) -> None:
        phases = [phase for phase, _ in self.records]
        meta = {"identity": self.identity, "values": self.values, "phases": phases,
                "lengths": [len(part) for _, part in self.records], "elapsed": self.elapsed,
                "particles": int(run.state.particles.count)}
        parts = [part for _, part in self.records]
        stacked = np.concatenate(parts) if parts else np.zeros((0, 1, 1))
        saved = {f"run.{name}": value for name, value in run.snapshot().items()}
        io.write_npz(self.path, compress=False, meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8),
                     records=stacked, deepest=np.asarray(deepest if deepest is not None else [], dtype=np.float64),
                     **saved)
        self._last = time.perf_counter()

    def discard(self) -> None:
        """The run is complete: its checkpoint goes."""
        if self.path is not None:
            self.path.unlink(missing_ok=True)

    def _read(self, path: Path) -> dict:
        with np.load(path) as data:
            meta = json.loads(bytes(data["meta"]).decode())
            if meta["identity"] != self.identity:
                differs = sorted(key for key in set(meta["identity"]) | set(self.identity)
                                 if meta["identity"].get(key) != self.identity.get(key))
                raise InputError("--resume", str(path), f"a checkpoint of this run's settings (it differs in "
                                 f"{', '.join(differs)}; delete it to start the run again)")
            run = {name[len("run."):]: data[name] for name in data.files if name.startswith("run.")}
            records, deepest = data["records"], data["deepest"]
        if int(run["particles.position"].shape[0]) != meta["particles"]:
            raise InputError("--resume", str(path), "a checkpoint whose particle arrays are whole")
        bounds = np.cumsum([0] + meta["lengths"])
        self.records = [(phase, records[low:high]) for phase, low, high in zip(meta["phases"], bounds, bounds[1:])]
        self.values, self.elapsed_before = dict(meta["values"]), float(meta["elapsed"])
        return {"run": run, "deepest": deepest}
