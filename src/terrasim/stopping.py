"""A long run asked to stop by a signal (a batch system's time limit, `timeout`, Ctrl-C): the signal only marks the
request, and the run stops at its next safe point (a step's or a chunk's end), its work saved there."""

from __future__ import annotations

import contextlib
import os
import signal


@contextlib.contextmanager
def stop_on_signals(stop: dict, signums=(signal.SIGTERM,), notice: str | None = None):
    """While the block runs, each of ``signums`` sets ``stop["signal"]`` (the first one's number) for the run to
    read; ``notice`` (``{name}``: the signal's) is written to stderr as it comes; a second SIGINT raises
    KeyboardInterrupt at once. A signal the caller ignores (SIGINT for a job started with ``&`` by a script) stays
    ignored; the handlers before are put back after."""

    def request(signum, frame):
        if "signal" in stop and signum == signal.SIGINT:
            raise KeyboardInterrupt
        stop.setdefault("signal", signum)
        if notice:  # os.write, not print: a signal that lands inside a write to the same stream must not write into it
            os.write(2, (notice.format(name=signal.Signals(signum).name)
                         + (", Ctrl-C again: at once, unsaved" if signum == signal.SIGINT else "") + "\n").encode())

    previous = {signum: signal.signal(signum, request) for signum in signums
                if signal.getsignal(signum) is not signal.SIG_IGN}
    try:
        yield stop
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
