"""The benchmark tools' parsers: what they read from a profiler's output is what it reported.

``benchmarks/`` is a folder of the checkout, not of the installed package (CI tests the installed one), so the
tools are loaded from their files."""

from __future__ import annotations

import importlib.util
from pathlib import Path


def _tool(name: str):
    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"benchmark_tool_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_kernel_times_takes_each_kernels_last_launch():
    """``benchmarks.kernel_times`` reads ncu's CSV (one row a launch and metric, numbers with thousands separators):
    each kernel's last launch, its hash and suffix dropped, its instructions per 32 cells of the launch."""
    tool = _tool("kernel_times")
    METRICS, summarise = tool.METRICS, tool.summarise

    header = ["ID", "Process ID", "Process Name", "Host Name", "Kernel Name", "Context", "Stream", "Block Size",
              "Grid Size", "Device", "CC", "Section Name", "Metric Name", "Metric Unit", "Metric Value"]

    def row(launch, kernel, metric, value):
        return [str(launch), "1", "python3", "host", kernel, "1", "7", "(64, 1, 1)", "(8192, 1, 1)", "0", "9.0", "",
                metric, "", value]

    values = {0: ("1,000,000", "12,800", "40.5", "72"), 1: ("2,000,000", "25,600", "41.0", "72")}
    lines = [header]
    for launch, numbers in values.items():
        for metric, value in zip(METRICS, numbers):
            lines.append(row(launch, "bounding_rut_kernel_e36cbccc_cuda_kernel_forward", metric, value))
    for metric, value in zip(METRICS, ("500,000", "6,400", "20.0", "123")):
        lines.append(row(2, "WarpBackend__kernels__locals__boxed_kernel_66b6a713_cuda_kernel_forward", metric, value))
    text = [",".join(f'"{cell}"' for cell in line) for line in lines]
    table = summarise(text, cells=3200)
    assert set(table) == {"bounding_rut_kernel", "boxed_kernel"}
    assert table["bounding_rut_kernel"] == {"microseconds": 2000.0, "instructions per 32 cells": 256.0,
                                            "active warps %": 41.0, "registers": 72.0}
    assert table["boxed_kernel"]["microseconds"] == 500.0 and table["boxed_kernel"]["registers"] == 123.0


def test_run_meta_records_the_schedule_settings_and_backend_versions(monkeypatch):
    """A variant run (``--schedule fast_math=none``, ``TI_CPU_MAX_NUM_THREADS=1``...) is only comparable with its
    settings: results.json keeps them, and the installed backends' versions, beside the devices."""
    from importlib import metadata

    monkeypatch.setenv("TI_CPU_MAX_NUM_THREADS", "1")
    monkeypatch.setenv("UNRELATED_SETTING", "x")
    meta = _tool("__main__").run_meta([{"device": "warp cuda:0"}, {"device": "taichi cuda"}], "fast_math=none")
    assert meta["settings"] == {"schedule": "fast_math=none", "TI_CPU_MAX_NUM_THREADS": "1"}
    assert meta["devices"] == ["taichi cuda", "warp cuda:0"]
    assert meta["versions"]["warp-lang"] == metadata.version("warp-lang")


def test_schedule_option_reaches_each_backend_and_names_a_bad_field(capsys, monkeypatch):
    """``--schedule`` gives each backend the fields its schedule has (a field of one backend's leaves the other's
    defaults); a field none has, or a value out of range, stops the run before any suite, exit 2, naming it."""
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1]))  # the checkout's benchmarks package
    main = _tool("__main__")
    chosen = _tool("backends").schedules("lanes_fused=4,split_fused=never", ["warp", "taichi"], ["cuda:0"])
    assert chosen["warp", "cuda:0"].split_fused == "never" and chosen["taichi", "cuda:0"].lanes_fused == 4
    assert chosen["taichi", "cuda:0"].section_candidates == chosen["warp", "cuda:0"].section_candidates == 16
    assert main.main(["roofline", "--backends", "warp", "--schedule", "lanes=4"]) == 2
    assert "--schedule = 'lanes': accepted a field of WarpSchedule: block_dim_contact" in capsys.readouterr().err
    assert main.main(["roofline", "--backends", "warp", "--devices", "cuda:0", "--schedule",
                      "block_dim_split=48"]) == 2
    assert "block_dim_split = 48: accepted 1 (the CPU) or a whole number of warps" in capsys.readouterr().err


def test_summary_heads_each_folder_with_its_settings(tmp_path):
    import json

    folder = tmp_path / "libdevice"
    folder.mkdir()
    row = {"case": "soil update, 4096 worlds", "backend": "taichi", "seconds": 6.9e-4, "cells_per_second": 2.26e10}
    (folder / "results.json").write_text(json.dumps({"meta": {"settings": {"schedule": "fast_math=none"}},
                                                     "rows": [row]}))
    summary = _tool("summarise").lines(folder)
    assert summary[0] == "== libdevice schedule=fast_math=none"
    assert summary[1].startswith("soil update, 4096 worlds | taichi | 0.00069 | 2.26e+10")
