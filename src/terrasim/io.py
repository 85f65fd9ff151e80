"""Output files that are never half-written: write to a temporary file in the same folder, then rename.

A reader (or a resumed run) sees either the old complete file or the new complete file, whatever moment the
writer was killed at. ``os.replace`` is atomic on POSIX and Windows within one file system.
"""

from __future__ import annotations

import contextlib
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
    return write_text(path, json.dumps(data, indent=2, sort_keys=False, default=_json_default) + "\n")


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
    """An exclusive lock on an output folder (a ``.lock`` file created with O_EXCL): two runs writing to the same
    folder at once are refused, not interleaved. A lock left by a killed run names its process; it is taken over
    when that process no longer exists."""

    def __init__(self, folder: str | Path):
        self.path = Path(folder) / ".terrasim.lock"

    def __enter__(self) -> "OutputLock":
        from terrasim.errors import TerrasimError

        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(2):
            try:
                handle = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                owner = _lock_owner(self.path)
                if owner is not None and _process_alive(owner):
                    raise TerrasimError(f"{self.path.parent} is in use by another terrasim run (process {owner}); "
                                        "wait for it or choose another --out") from None
                self.path.unlink(missing_ok=True)  # stale: its process is gone
                continue
            with os.fdopen(handle, "w") as stream:
                stream.write(str(os.getpid()))
            return self
        raise TerrasimError(f"could not lock {self.path}")

    def __exit__(self, *exc) -> None:
        self.path.unlink(missing_ok=True)


def _lock_owner(path: Path) -> int | None:
    try:
        return int(path.read_text().strip() or "0") or None
    except (OSError, ValueError):
        return None


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_partials(folder: str | Path) -> None:
    """Delete temporary files a killed writer left (``.name.*.part*``)."""
    for leftover in Path(folder).glob(".*.part*"):
        leftover.unlink(missing_ok=True)


def write_npz(path: str | Path, **arrays) -> Path:
    import numpy as np

    return write_atomic(path, lambda temporary: np.savez_compressed(open(temporary, "wb"), **arrays))
