"""Progress of long work, always on stderr (stdout holds results: ``--json``, tables): rich's bar where stderr is a
terminal; where it is not (a pipe, a log file, CI) a plain line every few seconds and one at the end,

    rwd-soft-patch: 120/300 steps (40 %), 2.1 steps/s, 1 min 25 s left

also while nothing advances (a long chunk), so a log shows the work is alive; nothing with ``show=False``
(``--quiet``). The entry point sets the lines' interval (``configure``; the CLI's ``--progress-every``).
"""

from __future__ import annotations

import math
import sys
import threading
import time

DEFAULT_EVERY_S = 5.0
_settings = {"every_s": DEFAULT_EVERY_S}


def configure(every_s: float | None = None) -> None:
    """Seconds between plain progress lines (``None``: the default, 5 s)."""
    _settings["every_s"] = DEFAULT_EVERY_S if every_s is None else float(every_s)


def add_arguments(parser, quiet: bool = True) -> None:
    """A command's progress options: --quiet (unless it has its own) and --progress-every."""
    if quiet:
        parser.add_argument("--quiet", action="store_true", help="no progress (bar or lines)")
    parser.add_argument("--progress-every", type=float, default=None, metavar="SECONDS",
                        help=f"where stderr is not a terminal, a progress line every SECONDS (default "
                             f"{DEFAULT_EVERY_S:g})")


class Progress:
    """``with Progress("sweep", total=2048, units="scenarios") as progress: progress.advance(256)``.

    Args:
        label: what is progressing (a scene's name, ``sweep``).
        total: how many units in all (None: unknown; then no share or time left).
        units: what is counted, plural (``steps``, ``scenarios``).
        show: False draws nothing (``--quiet``).
        completed: units already done before (a resumed sweep): counted in the share, not in the rate.
        transient: the bar disappears when done (terminal only).
        stream: where to write (stderr); every_s: seconds between lines (``configure``'s).
    """

    def __init__(self, label: str, total: int | None = None, units: str = "steps", *, show: bool = True,
                 completed: int = 0, transient: bool = False, stream=None, every_s: float | None = None):
        self.label, self.total, self.units = label, total, units
        self.completed = self._first = int(completed)
        self.detail = ""
        self.stream = stream or sys.stderr
        self.every_s = _settings["every_s"] if every_s is None else float(every_s)
        self.mode = "off" if not show else "bar" if _is_terminal(self.stream) else "lines"
        self._transient = transient
        self._lock = threading.Lock()
        self._stop = threading.Event()

    # --- use ---------------------------------------------------------------------------------------------------
    def update(self, completed: int | None = None, total: int | None = None, detail: str | None = None) -> None:
        """Set the count (and the total, and a word on what was done last)."""
        with self._lock:
            if total is not None:
                self.total = int(total)
            if completed is not None:
                self.completed = int(completed)
            if detail is not None:
                self.detail = detail
            if self.mode == "bar":
                self._bar.update(self._task, completed=self.completed, total=self.total,
                                 description=self._description())
            elif self.mode == "lines" and time.monotonic() - self._printed >= self.every_s:
                self._line()

    def advance(self, amount: int = 1, detail: str | None = None) -> None:
        self.update(self.completed + int(amount), detail=detail)

    # --- context -----------------------------------------------------------------------------------------------
    def __enter__(self) -> Progress:
        self._started = self._printed = time.monotonic()
        if self.mode == "bar":
            from rich.console import Console
            from rich.progress import (BarColumn, Progress as Bar, TextColumn, TimeElapsedColumn,
                                       TimeRemainingColumn)

            self._bar = Bar(TextColumn("[bold]{task.description}"), BarColumn(),
                            TextColumn(f"{{task.completed}}/{{task.total}} {self.units}"), TimeElapsedColumn(),
                            TimeRemainingColumn(), console=Console(file=self.stream), transient=self._transient)
            self._bar.start()
            self._task = self._bar.add_task(self._description(), total=self.total, completed=self.completed)
        elif self.mode == "lines":
            self._ticker = threading.Thread(target=self._tick, name=f"progress {self.label}", daemon=True)
            self._ticker.start()
        return self

    def __exit__(self, kind, error, trace) -> None:
        self._stop.set()
        if self.mode == "bar":
            self._bar.stop()
        elif self.mode == "lines":
            self._ticker.join()
            with self._lock:
                self._line(final="done" if kind is None else "stopped")

    # --- lines -------------------------------------------------------------------------------------------------
    def _tick(self) -> None:
        """A line every ``every_s`` while nothing else prints one: the work is alive even while its count stands."""
        while not self._stop.wait(max(0.05, min(self.every_s, 1.0) / 4)):
            with self._lock:
                if self.mode == "lines" and time.monotonic() - self._printed >= self.every_s:
                    self._line()

    def _line(self, final: str = "") -> None:
        try:
            self.stream.write(self.text(final) + "\n")
            self.stream.flush()
        except (OSError, ValueError):  # a closed stream (the reader went away): progress is no reason to stop
            self.mode = "off"
        self._printed = time.monotonic()

    def text(self, final: str = "") -> str:
        """The plain line: count, share, rate, time left; at the end (``final``: done, stopped) the time taken."""
        elapsed = time.monotonic() - self._started
        done = self.completed - self._first
        count = f"{self.completed}/{self.total}" if self.total else f"{self.completed}"
        parts = [f"{count} {self.units}" + (f" ({100 * self.completed / self.total:.0f} %)" if self.total else "")]
        rate = done / elapsed if elapsed > 0 else 0.0
        if done > 0:
            parts.append(f"{rate:.3g} {self.units}/s")
        if final:
            parts.append(f"{final} {'in' if final == 'done' else 'after'} {duration(elapsed)}")
        elif done > 0 and self.total:
            parts.append(f"{duration(max(self.total - self.completed, 0) / rate)} left")
        else:
            parts.append(f"{duration(elapsed)} so far")
        return f"{self._description()}: " + ", ".join(parts)

    def _description(self) -> str:
        return f"{self.label} ({self.detail})" if self.detail else self.label


def duration(seconds: float) -> str:
    """``1 h 5 min``, ``1 min 25 s``, ``12 s``, ``0.4 s``."""
    if not math.isfinite(seconds):
        return "unknown"
    if seconds < 10:
        return f"{seconds:.1f} s"
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60} s"
    return f"{seconds // 3600} h {seconds % 3600 // 60} min"


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False
