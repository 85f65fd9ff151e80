"""Nsight Compute's duration and instruction count of each cell kernel, from ``ncu --csv --metrics ...`` output
(``gpu_session.sh kernel-times``): the steadiest comparison of two trees or settings on one GPU.

ncu runs each kernel alone at locked clocks with its caches flushed, so its durations are not the wall times of the
roofline, but they move by well under 1 % between runs where wall times moved by about 5 % on one H100 (stop 30).

Usage: ``python -m benchmarks.kernel_times NCU.csv [cells]``: per kernel (its last launch), microseconds, warp
instructions per 32 cells, active warps (% of the SM's peak) and registers a thread; ``cells`` is the launch's window
cells, all worlds (default: ``kernel_probe``'s 4096 worlds of 103 x 37 cells).
"""

from __future__ import annotations

import csv
import sys

METRICS = ("gpu__time_duration.sum", "smsp__inst_executed.sum", "sm__warps_active.avg.pct_of_peak_sustained_active",
           "launch__registers_per_thread")


def _number(text: str) -> float:
    return float(text.replace(",", ""))


def _kernel(name: str) -> str:
    """Warp's kernel name without its hash and suffix: ``rut_kernel_e2eb8b5e_cuda_kernel_forward`` is ``rut_kernel``."""
    return name.split("_cuda_kernel")[0].rsplit("_", 1)[0].split("__locals__")[-1]


def summarise(lines, cells: int) -> dict[str, dict[str, float]]:
    """kernel -> its last launch's metrics, from ncu's CSV rows (one row a launch and metric)."""
    rows = [row for row in csv.reader(lines) if len(row) > 10]
    if not rows:
        return {}
    header = rows[0]
    kernel, metric, value = header.index("Kernel Name"), header.index("Metric Name"), header.index("Metric Value")
    last: dict[str, dict[str, float]] = {}
    for row in rows[1:]:
        if row[metric] in METRICS:
            last.setdefault(_kernel(row[kernel]), {})[row[metric]] = _number(row[value])
    return {name: {"microseconds": m.get(METRICS[0], float("nan")) / 1e3,
                   "instructions per 32 cells": m.get(METRICS[1], float("nan")) / (cells / 32),
                   "active warps %": m.get(METRICS[2], float("nan")), "registers": m.get(METRICS[3], float("nan"))}
            for name, m in last.items()}


def main(argv: list[str]) -> int:
    from benchmarks.source_profile import PROBE_CELLS

    cells = int(argv[1]) if len(argv) > 1 else PROBE_CELLS
    with open(argv[0], newline="") as handle:
        table = summarise(handle, cells)
    if not table:
        print(f"no kernel rows in {argv[0]} (did ncu run? see its log)")
        return 1
    for name, m in table.items():
        print(f"  {name:22s} {m['microseconds']:8.1f} us | {m['instructions per 32 cells']:6.1f} instructions per 32 "
              f"cells | warps {m['active warps %']:5.1f} % | {m['registers']:.0f} registers")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
