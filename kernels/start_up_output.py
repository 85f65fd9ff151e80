"""What the backends' libraries print while they start, hidden unless asked for.

Warp's native library writes "Warp CUDA warning: Could not find or load the NVIDIA CUDA driver ..." to the process's
stderr with ``fprintf`` when it initialises on a machine without a driver (``warp/native/cuda_util.cpp``; no Warp
setting covers it, ``warp.config.log_level`` only governs its Python logging). Taichi prints its banner
("[Taichi] version ...") with ``print`` when it is imported, unless ``ENABLE_TAICHI_HEADER_PRINT`` is false
(``taichi/_lib/utils.py``: the entry point sets that), and "[Taichi] Starting on arch=..." on every ``ti.init``
(``taichi/lang/misc.py``, unconditionally). So a backend starts inside ``quiet_start``: its output, Python's and
the native library's alike (file descriptors 1 and 2), is kept aside and dropped, or written out if the start fails,
so that nothing a failure says is lost. The entry point decides whether it is shown (``show_start_up_output(True)``); nothing here
reads the environment.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import tempfile

_shown = {"start_up_output": False}


def show_start_up_output(start_up_output: bool) -> None:
    """Let Warp's and Taichi's start-up output through (``True``: to debug an install) or hide it (the default:
    a backend's start prints nothing unless it fails)."""
    _shown["start_up_output"] = bool(start_up_output)


@contextlib.contextmanager
def quiet_start():
    """Run a library's start-up with its output kept aside: dropped when the start succeeds, written to stderr when
    it raises."""
    if _shown["start_up_output"]:
        yield
        return
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    try:
        saved = {fd: os.dup(fd) for fd in (1, 2)}
    except OSError:  # no such descriptor (a detached process): nothing native can reach the user either
        saved = {}
    text = io.StringIO()
    with tempfile.TemporaryFile() as native:
        try:
            with contextlib.redirect_stdout(text), contextlib.redirect_stderr(text):
                for fd in saved:
                    os.dup2(native.fileno(), fd)
                try:
                    yield
                finally:
                    _restore(saved)
        except BaseException:
            native.seek(0)
            sys.stderr.write(native.read().decode(errors="replace") + text.getvalue())
            raise


def _restore(saved: dict) -> None:
    for fd, copy in list(saved.items()):
        os.dup2(copy, fd)
        os.close(copy)
        del saved[fd]
