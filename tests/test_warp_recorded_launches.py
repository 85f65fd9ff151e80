"""Warp replays recorded launches (``launch_cache``, ``WarpBackend._launch``) instead of packing a cell kernel's
arguments again: a replay must be the launch it stands for. It reads its arrays' memory as that memory is when it
runs, a launch whose arguments differ in any array or number is recorded apart, and a kept launch keeps no array
alive."""

from __future__ import annotations

import dataclasses
import gc
import weakref

import numpy as np
import pytest

from terrasim.kernels import layout as L
from terrasim.kernels.grid_wheel import flat_patch_wheel
from terrasim.kernels.terrain import state_for_worlds

from .conftest import with_schedule
from .test_contact_guard import _batch


def test_warp_replays_only_the_launch_it_recorded(backend, front_soil, paper_wheel):
    if backend.name != "warp":
        pytest.skip("only Warp's shells record launches")
    packing = with_schedule(backend, launch_cache=0)  # each launch packed anew
    probe, state, wheels = _batch(front_soil, paper_wheel, backend, True)
    model, worlds = probe.model, wheels.worlds
    first = backend.contact(model, state, wheels)
    assert backend._launches  # recorded, to be replayed
    # the wheel table changed in place (as a root finder's rounds do): the replay reads the new table
    table = backend.to_numpy(wheels.table).copy()
    table[:, L.WHEEL_AXLE_HEIGHT] -= 0.01  # 10 mm deeper: more load
    backend.assign(wheels.table, table)
    replayed = backend.contact(model, state, wheels)
    assert np.all(replayed[:, L.CONTRIBUTION_FIELDS.index("contact_area")] >
                  first[:, L.CONTRIBUTION_FIELDS.index("contact_area")])
    assert np.array_equal(replayed, packing.contact(model, state, wheels))
    assert not packing._launches
    # another cell size (a number) and other state arrays (memory) are launches of their own; so is the fused pass
    # into a second state, whose rut and sums are those of packed launches
    coarse = dataclasses.replace(model, cell_size=model.cell_size * 1.5)
    assert not np.array_equal(backend.contact(coarse, state, wheels), replayed)
    out = state_for_worlds(backend, state, worlds)
    sums = backend.contact_and_leave_rut(model, state, out, wheels)
    for _ in range(2):  # the second time from the recorded launches
        again = state_for_worlds(backend, state, worlds)
        assert np.array_equal(backend.contact_and_leave_rut(model, state, again, wheels), sums)
        assert np.array_equal(backend.to_numpy(again.height), backend.to_numpy(out.height))
    # the kept launches hold no array alive (a sweep's states would pile up), and the cache at most launch_cache
    state_gone = weakref.ref(again.height)
    del again
    gc.collect()
    assert state_gone() is None
    few = with_schedule(backend, launch_cache=3)
    for scale in (1.1, 1.2, 1.3, 1.4):
        few.contact(dataclasses.replace(model, cell_size=model.cell_size * scale), state, wheels)
    assert len(few._launches) == 3


def test_launch_keys_tell_apart_what_a_launch_packs():
    """Two views of one memory with other shapes, two numbers of one value but another type, 0.0 and -0.0 (Python's
    and NumPy's): keys apart; the same array twice: one key; a vector: no key."""
    import warp as wp

    from terrasim.kernels.backends.warp_backend import _arguments_key

    memory = wp.zeros(12, dtype=wp.float32, device="cpu")
    assert _arguments_key([memory]) == _arguments_key([memory])
    assert _arguments_key([memory]) != _arguments_key([memory.reshape((3, 4))])
    assert _arguments_key([memory.reshape((3, 4))]) != _arguments_key([memory.reshape((4, 3))])
    assert _arguments_key([1]) != _arguments_key([1.0])
    assert _arguments_key([0.0]) != _arguments_key([-0.0])
    assert _arguments_key([np.float32(0.0)]) != _arguments_key([np.float32(-0.0)])
    assert _arguments_key([wp.vec3(1.0, 2.0, 3.0)]) is None  # a kind the key does not stand for: never kept


def test_warp_launches_of_no_thread_are_skipped(backend, front_soil, paper_wheel):
    """An empty batch launches no thread (Warp records no launch for it): no resultant, no error."""
    if backend.name != "warp":
        pytest.skip("only Warp's shells record launches")
    probe = flat_patch_wheel(backend, front_soil, paper_wheel, paper_wheel.radius / 20)
    assert probe.resultants(np.array([]), np.array([])).shape == (0, L.CONTRIBUTION_COUNT)


@pytest.mark.parametrize("worlds", [0, 1, 7, 4096])
def test_warp_block_shares_cover_each_window_on_a_gpu(worlds):
    """The GPU's shares of a window (an H100's 132 SMs, blocks of 64, a 103 x 37 window) cover it exactly once and
    give each thread a cell at least; an empty batch gets a share too (its launch has no thread), not a division by
    zero worlds (which an empty batch raised on CUDA only, H100, stop 34)."""
    warp_backend = pytest.importorskip("terrasim.kernels.backends.warp_backend")
    cells, block_dim, most = 103 * 37, 64, 2048
    cells_per_block, blocks = warp_backend.block_shares(worlds, cells, block_dim, most, sm_count=132)
    assert block_dim <= cells_per_block <= most
    assert (blocks - 1) * cells_per_block < cells <= blocks * cells_per_block
    if worlds >= 1:  # enough blocks for the SMs while a share can still shrink
        assert worlds * blocks >= min(warp_backend.BLOCKS_PER_SM * 132, worlds * -(-cells // block_dim))
    assert warp_backend.block_shares(worlds, cells, block_dim, most, sm_count=None) == (most, -(-cells // most))


@pytest.mark.parametrize("device_solve", [True, False], ids=["multisection", "host-root-finder"])
def test_warp_repeated_solve_only_replays(backend, front_soil, paper_wheel, monkeypatch, device_solve):
    """A second solve of the same wheel records no launch anew: every array a solve's launches take is kept between
    calls (an array allocated per call would get a new address, miss its recorded key, and be packed and recorded
    again, evicting others from the cache), and the solve's launches fit in ``launch_cache``."""
    if backend.name != "warp":
        pytest.skip("only Warp's shells record launches")
    import warp as wp

    recorded = []
    for name in ("launch", "launch_tiled"):
        original = getattr(wp, name)

        def counting(*args, _original=original, **kwargs):
            if kwargs.get("record_cmd"):
                recorded.append(args[0])
            return _original(*args, **kwargs)

        monkeypatch.setattr(wp, name, counting)
    wheel = flat_patch_wheel(backend, front_soil, paper_wheel, paper_wheel.radius / 20)
    wheel.device_solve = device_solve and backend.device_solver is not None
    first = wheel.solve(np.full(1, 1470.0), np.full(1, 0.2))
    assert recorded, "the first solve records its launches"
    recorded.clear()
    again = wheel.solve(np.full(1, 1470.0), np.full(1, 0.2))
    assert recorded == [], f"{len(recorded)} launches recorded anew by a repeated solve"
    assert np.array_equal(again.axle_height, first.axle_height)
