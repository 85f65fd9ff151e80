"""Where a cell kernel's instructions go, from Nsight Compute's source counters (``gpu_session.sh source``).

Usage: ``python -m benchmarks.source_profile source.tgz [cells]`` (or a folder holding ``src_<kernel>_sass.csv``);
``cells`` is the launch's window cells, all worlds (default: ``kernel_probe``'s 4096 worlds of 103 x 37 cells).

Each SASS instruction's count of warp-level executions, divided by the launch's cells / 32, is how often a warp
runs it per 32 cells: about 1 for the per-cell work every cell does (the walk, the column, the guard, the soil
update), the fraction of warps in contact for the stress evaluation, about 1/16 for what a thread does once (its
world, wheel and band, the block reduction at 2048 cells a block of 128). The table sums the instructions by that
frequency, and the warps' stall reasons (sampled) over the whole kernel.
"""

from __future__ import annotations

import collections
import csv
import io
import sys
import tarfile
from pathlib import Path

PROBE_CELLS = 4096 * 103 * 37  # kernel_probe: 4096 worlds, the R/50 window of the shipped front wheel


def _tables(source: Path) -> dict[str, list[list[str]]]:
    """kernel name -> rows of its SASS source-counter CSV."""
    tables = {}
    if source.is_dir():
        for path in sorted(source.glob("src_*_sass.csv")):
            tables[path.name[4:-9]] = list(csv.reader(path.open()))
        return tables
    with tarfile.open(source) as archive:
        for member in archive.getmembers():
            name = Path(member.name).name
            if name.startswith("src_") and name.endswith("_sass.csv"):
                text = archive.extractfile(member).read().decode()
                tables[name[4:-9]] = list(csv.reader(io.StringIO(text)))
    return tables


def summarise(rows: list[list[str]], cells: int) -> dict:
    header = rows[1]
    executed, threads = header.index("Instructions Executed"), header.index("Thread Instructions Executed")
    stalls = [k for k, name in enumerate(header) if name.startswith("stall_") and "Not Issued" not in name]
    per_32 = cells / 32
    classes, static = collections.Counter(), collections.Counter()
    stall_samples = collections.Counter()
    total = thread_total = 0
    for row in rows[2:]:
        if len(row) <= threads or not row[executed].isdigit():
            continue
        count = int(row[executed])
        total += count
        thread_total += int(row[threads])
        frequency = round(count / per_32, 2)
        classes[frequency] += count / per_32
        static[frequency] += 1
        for k in stalls:
            stall_samples[header[k][6:]] += float(row[k] or 0)
    return {"warp instructions per 32 cells": total / per_32, "active threads a warp": thread_total / max(total, 1),
            "classes": [(f, static[f], v) for f, v in classes.most_common() if v >= 0.005 * total / per_32],
            "stalls": stall_samples}


def main(argv: list[str]) -> int:
    source = Path(argv[0])
    cells = int(argv[1]) if len(argv) > 1 else PROBE_CELLS
    for kernel, rows in _tables(source).items():
        result = summarise(rows, cells)
        print(f"== {kernel}: {result['warp instructions per 32 cells']:.0f} warp instructions per 32 cells, "
              f"{result['active threads a warp']:.1f} active threads a warp")
        print("  runs per 32 cells | SASS instructions | warp instructions per 32 cells | share")
        per_32 = result["warp instructions per 32 cells"]
        for frequency, count, value in result["classes"]:
            print(f"  {frequency:17.2f} | {count:17d} | {value:30.1f} | {value / per_32:6.1%}")
        samples = sum(result["stalls"].values()) or 1.0
        print("  stalls: " + ", ".join(f"{name} {value / samples:.0%}"
                                       for name, value in result["stalls"].most_common(6)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
