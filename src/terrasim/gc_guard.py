"""Keep Python's cyclic garbage collector on the calling thread while helper threads run.

The product needs it, not only the tests: ``run_studies`` (terrasim paper) and ``check_install`` (terrasim doctor) start
those threads, and a process calling them that holds Taichi ndarrays (a library user, as the test suite is) is exposed.

Taichi frees an ndarray's device memory in its ``__del__``. Automatic collection runs on whichever thread happens to
allocate, and on the GPU machine a ``concurrent.futures`` management thread (unpickling a study's result) collected
a cycle holding a CUDA ndarray from an earlier test: Taichi aborted the whole process. Code that waits on helper
threads therefore collects first, holds automatic collection off while they run, and collects again on its own
thread afterwards.
"""

from __future__ import annotations

import contextlib
import gc


@contextlib.contextmanager
def collections_on_this_thread():
    """Collect now, keep the collector off while the block runs, then collect again here."""
    gc.collect()
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
        gc.collect()
