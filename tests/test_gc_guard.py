"""Helper threads never run the cyclic collector: Taichi aborts the process when one frees a device ndarray
(seen on the GPU machine during the paper studies). ``collections_on_this_thread`` collects on entry, holds the
collector off inside and collects on exit, on the calling thread."""

from __future__ import annotations

import gc
import threading
import weakref

from terrasim.gc_guard import collections_on_this_thread


class _Node:
    def __init__(self):
        self.partner = self  # a reference cycle: only the cyclic collector frees it


def _cycle():
    node = _Node()
    return weakref.ref(node)


def test_cycles_are_collected_on_the_calling_thread_only():
    collected_on = []
    gc.callbacks.append(lambda phase, info: phase == "stop" and collected_on.append(threading.get_ident()))
    try:
        before = _cycle()
        with collections_on_this_thread():
            assert before() is None  # collected on entry
            assert not gc.isenabled()
            inside = _cycle()
            collected_on.clear()
            worker = threading.Thread(target=lambda: [_Node() for _ in range(200_000)])  # allocations enough
            worker.start()  # to trigger an automatic collection many times over, were the collector on
            worker.join()
            assert collected_on == [] and inside() is not None
        assert gc.isenabled()
        assert inside() is None  # collected on exit ...
        assert set(collected_on) == {threading.get_ident()}  # ... here
    finally:
        gc.callbacks.pop()
