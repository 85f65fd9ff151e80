"""Schedules are values (``terrasim.kernels.schedule``): a field out of range is an ``InputError`` naming the field,
its value and what is accepted, raised when the schedule is built or, for what only a device rules out, when a backend
is asked for it, before anything is built or compiled; ``--schedule field=value,...`` texts parse into them."""

from __future__ import annotations

import dataclasses

import pytest

from terrasim.errors import InputError
from terrasim.kernels import registry
from terrasim.kernels.schedule import (
    SCHEDULES,
    NumpySchedule,
    TaichiSchedule,
    WarpSchedule,
    field_docs,
    parse_schedule,
)


@pytest.mark.parametrize("kind, changes, message", [
    (WarpSchedule, {"block_dim_contact": 48}, (r"^block_dim_contact = 48: accepted 1 \(the CPU\) or a whole number of "
     r"warps: a multiple of 32 from 32 to 1024 \(CUDA\)$")),
    (WarpSchedule, {"block_dim_split": 16}, r"^block_dim_split = 16: accepted 1 \(the CPU\) or a whole number of "),
    (WarpSchedule, {"block_dim_rut": 2048}, r"^block_dim_rut = 2048: accepted 1 \(the CPU\) or a whole number"),
    (WarpSchedule, {"max_registers_rut": 16}, (r"^max_registers_rut = 16: accepted a whole number from 24 to 255, or "
     r"none \(the compiler's choice\)$")),
    (WarpSchedule, {"max_registers_fused": 256}, r"^max_registers_fused = 256: accepted a whole number from 24 to 255"),
    (WarpSchedule, {"block_dim_fused": 1024}, (r"^max_registers_fused = 128: accepted at most 64 with block_dim_fused "
     r"= 1024 \(a block's registers must fit an SM's 65536\)$")),
    (WarpSchedule, {"walk_fused": "zigzag"}, r"^walk_fused = 'zigzag': accepted one of rows, columns, band$"),
    (WarpSchedule, {"split_fused": "yes"}, r"^split_fused = 'yes': accepted one of auto, always, never$"),
    (WarpSchedule, {"cells_per_block_rut": 0}, r"^cells_per_block_rut = 0: accepted a whole number >= 1$"),
    (WarpSchedule, {"launch_cache": -1}, r"^launch_cache = -1: accepted a whole number >= 0$"),
    (WarpSchedule, {"fast_math": "yes"}, r"^fast_math = 'yes': accepted true or false$"),
    (WarpSchedule, {"section_candidates": 0}, r"^section_candidates = 0: accepted a whole number >= 1$"),
    (TaichiSchedule, {"fast_math": ("pow", "tan")}, (r"^fast_math = \('pow', 'tan'\): accepted a subset of pow, sin, "
     r"sqrt \(joined by \+\), or none$")),
    (TaichiSchedule, {"lanes_fused": 0}, r"^lanes_fused = 0: accepted a whole number >= 1$"),
    (TaichiSchedule, {"section_cells": 2.5}, r"^section_cells = 2.5: accepted a whole number >= 1$"),
])
def test_a_field_out_of_range_names_field_value_and_accepted_values(kind, changes, message):
    with pytest.raises(InputError, match=message):
        kind(**changes)


def test_a_device_refuses_block_sizes_it_cannot_run_before_a_backend_is_built(monkeypatch):
    """A CPU block is one thread (its reductions take no shuffles); a CUDA block whole warps: the other device's
    blocks are refused, by field, before the backend (and so any kernel) is built."""
    built = []
    monkeypatch.setattr(registry, "_cached", lambda *arguments: built.append(arguments))
    with pytest.raises(InputError, match=r"^block_dim_contact = 64: accepted 1 on the CPU \(a block there is one "):
        registry.get_backend("warp", "cpu", WarpSchedule.default_for("cuda:0"))
    with pytest.raises(InputError, match=r"^block_dim_contact = 1: accepted a whole number of warps on cuda:0: a "):
        WarpSchedule.default_for("cpu").check_device("cuda:0")
    with pytest.raises(InputError, match=r"^schedule = .*: accepted a WarpSchedule \(the warp backend's\)$"):
        registry.get_backend("warp", "cpu", TaichiSchedule.default_for("cpu"))
    with pytest.raises(InputError, match=r"^capture_graphs = True: accepted false on the CPU while launch_cache is 32"):
        registry.get_backend("warp", "cpu", dataclasses.replace(WarpSchedule.default_for("cpu"), capture_graphs=True))
    assert built == []
    registry.get_backend("warp", "cpu", WarpSchedule.default_for("cpu"))
    assert len(built) == 1


def test_backends_are_cached_by_schedule():
    """One backend per (name, device, schedule): the default schedule is the device's, asked for or not; another
    schedule is another backend, with its own kernels."""
    default = registry.get_backend("warp", "cpu")
    assert registry.get_backend("warp", "cpu", WarpSchedule.default_for("cpu")) is default
    assert default.schedule == WarpSchedule.default_for("cpu")
    other = registry.get_backend("warp", "cpu", dataclasses.replace(default.schedule, walk_fused="band"))
    assert other is not default and other.schedule.walk_fused == "band"
    assert registry.get_backend("numpy").schedule == NumpySchedule()


def test_warp_kernels_are_cached_by_schedule():
    """Warp's cell kernels are built once a (schedule, samples): an equal schedule finds them, another register cap
    or walk builds its own (nothing compiles until a launch)."""
    from terrasim.kernels.backends.warp_kernels import cell_kernels

    cuda = WarpSchedule.default_for("cuda:0")
    kernels = cell_kernels(cuda, 2)
    assert cell_kernels(dataclasses.replace(cuda), 2) is kernels
    capped = cell_kernels(dataclasses.replace(cuda, max_registers_fused=96), 2)
    assert capped is not kernels and capped.fused is not kernels.fused
    assert cell_kernels(cuda, 3) is not kernels


def test_schedule_text_parses_into_the_devices_defaults():
    schedule = parse_schedule("block_dim_contact=128, split_fused=never,max_registers_rut=none", "warp", "cuda:0")
    assert schedule == dataclasses.replace(WarpSchedule.default_for("cuda:0"), block_dim_contact=128,
                                           split_fused="never", max_registers_rut=None)
    assert parse_schedule("fast_math=sqrt+pow", "taichi", "cuda").fast_math == ("pow", "sqrt")
    assert parse_schedule("fast_math=none,lanes_fused=4", "taichi", "cuda") == dataclasses.replace(
        TaichiSchedule.default_for("cuda"), fast_math=(), lanes_fused=4)
    assert parse_schedule("fast_math=off", "warp", "cpu").fast_math is False
    assert parse_schedule("", "warp", "cpu") == WarpSchedule.default_for("cpu")


@pytest.mark.parametrize("text, message", [
    ("block_dims=64", r"^--schedule = 'block_dims': accepted a field of WarpSchedule: block_dim_contact, "),
    ("block_dim_contact", r"^--schedule = 'block_dim_contact': accepted field=value, comma-separated$"),
    ("block_dim_contact=many", r"^block_dim_contact = 'many': accepted a whole number$"),
    ("block_dim_contact=96,lineinfo=maybe", r"^lineinfo = 'maybe': accepted true or false$"),
    ("block_dim_contact=100", r"^block_dim_contact = 100: accepted 1 \(the CPU\) or a whole number of warps"),
])
def test_schedule_text_errors_name_the_field(text, message):
    with pytest.raises(InputError, match=message):
        parse_schedule(text, "warp", "cuda:0")


def test_every_schedule_field_says_what_it_controls():
    """Each field has its one-line docstring (what it controls, its unit), as ``--help`` lists them."""
    for kind in SCHEDULES.values():
        docs = field_docs(kind)
        assert list(docs) == [field.name for field in dataclasses.fields(kind)], kind.__name__
        assert all(doc and "\n" not in doc for doc in docs.values()), kind.__name__
