"""Timing: the median of repeats after warm-up, with an optional device synchronisation before each clock read."""

from __future__ import annotations

import statistics
import time
from typing import Callable


def median_time(call: Callable[[], object], *, repeats: int = 5, warmup: int = 1, sync: Callable[[], None] | None = None,
                min_seconds: float = 0.0) -> float:
    """Median wall time of ``call()`` in seconds over ``repeats`` runs (more if shorter than ``min_seconds`` total)."""
    for _ in range(warmup):
        call()
    if sync:
        sync()
    samples = []
    started = time.perf_counter()
    while len(samples) < repeats or (time.perf_counter() - started) < min_seconds:
        begin = time.perf_counter()
        call()
        if sync:
            sync()
        samples.append(time.perf_counter() - begin)
        if len(samples) > 10_000:
            break
    return statistics.median(samples)
