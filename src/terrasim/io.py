"""Output files that are never half-written: write to a temporary file in the same folder, then rename.

A reader (or a resumed run) sees either the old complete file or the new complete file, whatever moment the
writer was killed at. ``os.replace`` is atomic on POSIX and Windows within one file system.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import tempfile
from pathlib import Path
from typing import Callable, Iterator


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``, on failure removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part" + path.suffix, dir=path.parent)
    os.close(handle)
    temporary = Path(temporary)
    try:
        yield temporary
        with open(temporary, "rb+") as stream:
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()


def write_atomic(path: str | Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(temporary_path)`` and move the result onto ``path`` atomically."""
    with atomic_path(path) as temporary:
        write(temporary)
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    return write_atomic(path, lambda temporary: temporary.write_text(text, encoding="utf-8"))


def write_json(path: str | Path, data: object) -> Path:
    """Strict JSON: a NaN or an infinity (no value: a quantity a failed or stopped solve does not have) is written as
    null, which every JSON reader takes (bare NaN / Infinity are not JSON)."""
    return write_text(path, json.dumps(_finite(data), indent=2, sort_keys=False, default=_json_default,
                                       allow_nan=False) + "\n")


def _finite(value):
    import math

    import numpy as np

    if isinstance(value, (np.generic, np.ndarray)):
        value = value.tolist()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(item) for item in value]
    return value


def write_csv(path: str | Path, frame) -> Path:
    """A pandas DataFrame as CSV (NaN written as an empty cell; the ``status`` column says why)."""
    return write_atomic(path, lambda temporary: frame.to_csv(temporary, index=False))


def write_parquet(path: str | Path, frame) -> Path:
    return write_atomic(path, lambda temporary: frame.to_parquet(temporary, index=False))


def save_figure(path: str | Path, figure, dpi: int = 150) -> Path:
    """A Matplotlib figure as PNG, then closed."""
    import matplotlib.pyplot as plt

    try:
        return write_atomic(path, lambda temporary: figure.savefig(temporary, dpi=dpi, format="png"))
    finally:
        plt.close(figure)


def _json_default(value):
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


class OutputLock:
    """An exclusive lock on an output folder: two runs writing to the same folder at once are refused, not interleaved.

    The lock file names its run's process and carries an advisory lock (``flock``) that the kernel drops when that
    process ends, however it ends: so a lock a killed run left is taken over, and a live run's lock is never taken
    for a stale one. The file appears whole: it is written and locked under a private name, then linked into place,
    so no other run can see it empty or unlocked (the fault a pid written after an O_EXCL create had)."""

    def __init__(self, folder: str | Path):
        self.path = Path(folder) / ".terrasim.lock"
        self._handle: int | None = None

    def __enter__(self) -> "OutputLock":
        from terrasim.errors import TerrasimError

        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(5):  # each retry follows another run's lock appearing or vanishing under us
            self._handle = self._create() if not self.path.exists() else self._take_over()
            if self._handle is not None:
                return self
        raise TerrasimError(f"could not lock {self.path}: other runs keep taking and releasing it")

    def __exit__(self, *exc) -> None:
        self.path.unlink(missing_ok=True)  # before the close: no other run can lock this file after it is released
        os.close(self._handle)
        self._handle = None

    def _create(self) -> int | None:
        """A new lock file, locked and holding our pid; None if another run's lock appeared first."""
        # a name of its own (not the pid: two hosts or containers may share the folder and a pid), removed by
        # remove_partials if the run is killed before it unlinks it
        handle, private = tempfile.mkstemp(prefix=f"{self.path.name}.", suffix=".part", dir=self.path.parent)
        private = Path(private)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            os.write(handle, str(os.getpid()).encode())
            os.link(private, self.path)
        except (FileExistsError, FileNotFoundError):  # lost the race to another run (or a cleaner took `private`)
            os.close(handle)
            handle = None
        finally:
            private.unlink(missing_ok=True)
        return handle

    def _take_over(self) -> int | None:
        """The existing lock file, if its run has ended; None if it vanished meanwhile. A live owner is an error."""
        from terrasim.errors import TerrasimError

        try:
            handle = os.open(self.path, os.O_RDWR)
        except FileNotFoundError:
            return None
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(handle, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(handle)
            raise TerrasimError(f"{self.path.parent} is in use by another terrasim run (process {owner}); "
                                "wait for it or choose another --out") from None
        try:
            still_there = os.stat(self.path).st_ino == os.fstat(handle).st_ino
        except FileNotFoundError:
            still_there = False
        if not still_there:  # its owner released and unlinked it between our open and our lock
            os.close(handle)
            return None
        os.ftruncate(handle, 0)
        os.pwrite(handle, str(os.getpid()).encode(), 0)
        return handle


# the files that say what wrote a folder
FOLDER_MARKERS = {"run": ("terrain_final.npz", "checkpoint.npz"), "sweep": ("manifest.json",)}


def check_folder_kind(folder: str | Path, kind: str) -> None:
    """Refuse to write a ``kind`` ("run" or "sweep") into a folder another kind of job wrote: mixed, neither could be
    read back or resumed."""
    from terrasim.errors import InputError

    for other, markers in FOLDER_MARKERS.items():
        found = [name for name in markers if (Path(folder) / name).is_file()] if other != kind else []
        if found:
            raise InputError("--out", str(folder), f"a folder for a {kind}, not one holding a terrasim {other} "
                             f"({found[0]}); choose another --out")


def read_checked(path: str | Path, reader: Callable, field: str, what: str):
    """``reader(path)``; a file that cannot be parsed (truncated, overwritten, of another kind) is an ``InputError``
    on ``field`` that names the file and what it should hold. Our writers are atomic, so this is damage from outside."""
    import zipfile
    import zlib

    from terrasim.errors import InputError

    try:
        return reader(path)
    except InputError:
        raise
    except (ValueError, KeyError, EOFError, OSError, zipfile.BadZipFile, zlib.error) as error:  # ArrowInvalid: a ValueError
        raise InputError(field, str(path), f"{what}; it cannot be read ({type(error).__name__}: {error}). "
                         "Delete it to recompute") from None


def differing_settings(held: dict, wanted: dict, defaults: dict | None = None,
                       both_ways: bool = False) -> list[tuple[str, object, object]]:
    """The settings of ``wanted`` (nested dicts, named ``key.name``; JSON's values: tuples as lists) that ``held``
    (what a folder or checkpoint recorded) does not share, in ``wanted``'s order, as (name, held's, wanted's); a
    name ``held`` lacks takes ``defaults``' value (settings recorded only from a later version on), else None.
    ``both_ways``: the names only ``held`` has count too (wanted's value None), after the others."""
    held, wanted, defaults = _flat(held), _flat(json.loads(json.dumps(wanted))), defaults or {}
    differs = [(name, held.get(name, defaults.get(name)), value) for name, value in wanted.items()
               if held.get(name, defaults.get(name)) != value]
    return differs + ([(name, value, None) for name, value in held.items() if name not in wanted] if both_ways else [])


def _flat(tree: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            flat.update(_flat(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def read_json(path: str | Path, field: str, what: str):
    """A JSON file, by ``read_checked``."""
    return read_checked(path, lambda p: json.loads(Path(p).read_text()), field, what)


def remove_partials(folder: str | Path) -> None:
    """Delete temporary files a killed writer left (``.name.*.part*``)."""
    for leftover in Path(folder).glob(".*.part*"):
        leftover.unlink(missing_ok=True)


def write_npz(path: str | Path, compress: bool = True, **arrays) -> Path:
    """``arrays`` as one .npz, atomically; ``compress`` False for state that compresses little (float32 particles)
    and is written often."""
    import numpy as np

    save = np.savez_compressed if compress else np.savez
    return write_atomic(path, lambda temporary: save(open(temporary, "wb"), **arrays))
