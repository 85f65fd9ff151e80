"""Instruction census of Warp's CUDA cell kernels, without a GPU: each kernel is compiled to PTX for sm_90 (H100 /
H200) by NVRTC, which the warp-lang wheel carries, and the instructions of its entry are counted by class.

The cell kernels are compute-bound on the GPU (Nsight Compute: 68-82 % of the SM's issue slots, DRAM <= 12 %), so
instructions per cell are what a change must cut. PTX is one step before the machine code (SASS): a 64-bit integer
division is one PTX instruction but a software routine of many SASS instructions, a fast-math ``div.approx`` about
two. Counts are per kernel body (the straight-line code a thread runs per cell or per loop trip), not per launch.
"""

from __future__ import annotations

import collections
import re
import tempfile
from pathlib import Path

ARCH = 90
KERNELS = ("contact", "rut", "fused")
SPECIAL = ("ex2", "lg2", "sin", "cos", "sqrt", "rsqrt", "rcp", "tanh")  # the SFU's (approximate under fast math)


def _opcodes(ptx: str) -> list[str]:
    """The instructions of the kernel's forward entry, predicates stripped."""
    entry = re.search(r"\.entry\s+\S*forward\S*\((.*?)\n\}", ptx, re.S)
    lines = (entry.group(1) if entry else ptx).splitlines()
    ops = []
    for line in lines:
        line = line.strip()
        if not line or line.startswith(("//", ".", "{", "}", ")", "$")) or line.endswith(":"):
            continue
        words = line.split()
        ops.append(words[1] if words[0].startswith("@") and len(words) > 1 else words[0].rstrip(";"))
    return ops


def census(opcodes: list[str]) -> dict:
    """Counts by class, in this order of tests: integer divisions (32-bit or 64-bit), loads and stores, selects and
    compares, special functions, other float arithmetic, other 64-bit integer arithmetic (addresses), control, and
    the rest (32-bit integer arithmetic and moves)."""
    counts = collections.Counter()
    for op in opcodes:
        base, floating = op.split(".")[0], ".f32" in op or ".f64" in op
        if base in ("div", "rem") and not floating:
            kind = "integer division (64-bit)" if "64" in op else "integer division (32-bit)"
        elif base in ("ld", "st", "red", "atom", "shfl"):
            kind = "load / store"
        elif base in ("selp", "setp", "set"):
            kind = "select / compare"
        elif base in SPECIAL:
            kind = "special function"
        elif floating:
            kind = "float"
        elif "64" in op:
            kind = "integer (64-bit)"
        elif base in ("bra", "ret", "bar", "exit", "call"):
            kind = "control"
        else:
            kind = "integer (32-bit), moves"
        counts[kind] += 1
    counts["total"] = len(opcodes)
    return dict(counts)


def run(quick: bool = False) -> list[dict]:
    import warp as wp

    from terrasim.kernels.registry import get_backend

    wp.init()
    kernels = get_backend("warp", "cpu").kernels(2)  # the same kernels a CUDA backend builds (fast math on)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for name in KERNELS:
            module = getattr(kernels, name).module
            try:
                wp.compile_aot_module(module, arch=ARCH, use_ptx=True, module_dir=str(Path(folder) / name))
            except Exception as error:  # NVRTC missing from this warp build: say so, the other suites still run
                print(f"skip ptx census of {name}: {error}")
                continue
            ptx = next((Path(folder) / name).rglob("*.ptx")).read_text(errors="replace")
            rows.append({"suite": "ptx", "case": f"{name} kernel, sm_{ARCH}", "backend": "warp",
                         "device": f"PTX (NVRTC), sm_{ARCH}", **census(_opcodes(ptx))})
    return rows
