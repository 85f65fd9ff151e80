"""Instruction census of Warp's CUDA cell kernels, without a GPU: each kernel is compiled to PTX for sm_90 (H100 /
H200) by NVRTC, which the warp-lang wheel carries, and the instructions of its entry are counted by class.

The cell kernels are compute-bound on the GPU (Nsight Compute: 68-82 % of the SM's issue slots, DRAM <= 12 %), so
instructions per cell are what a change must cut. PTX is one step before the machine code (SASS): a 64-bit integer
division is one PTX instruction but a software routine of many SASS instructions, a fast-math ``div.approx`` about
two. Counts are per kernel body (the straight-line code a thread runs per cell or per loop trip), not per launch.

Where ``ptxas`` is found (on PATH, or from ``pip install "terrasim[ptxas]"``: NVIDIA's nvidia-cuda-nvcc wheel), the PTX
is also assembled for sm_90, and each row gets the registers a thread uses (what sets the occupancy: Nsight Compute
reports the same numbers) and the kernel's size in SASS instructions (static: every path counted once).
"""

from __future__ import annotations

import collections
import importlib.util
import re
import shutil
import struct
import subprocess
import tempfile
from pathlib import Path

ARCH = 90
KERNELS = ("contact", "rut", "fused", "bounding_rut", "boxed")
SPECIAL = ("ex2", "lg2", "sin", "cos", "sqrt", "rsqrt", "rcp", "tanh")  # the SFU's (approximate under fast math)


def _program(ptx: str):
    """The forward entry's instructions (opcodes, predicates stripped), where its labels stand (label -> index of
    the next instruction) and each instruction's branch target (None where it is no branch)."""
    entry = re.search(r"\.entry\s+\S*forward\S*\((.*?)\n\}", ptx, re.S)
    opcodes, labels, targets = [], {}, []
    for line in (entry.group(1) if entry else ptx).splitlines():
        line = line.strip()
        if not line or line.startswith(("//", ".", "{", "}", ")")):
            continue
        if line.endswith(":"):
            labels[line[:-1]] = len(opcodes)
            continue
        words = line.rstrip(";").split()
        opcode = words[1] if words[0].startswith("@") and len(words) > 1 else words[0]
        opcodes.append(opcode)
        targets.append(words[-1] if opcode.startswith("bra") else None)
    return opcodes, labels, targets


def _opcodes(ptx: str) -> list[str]:
    return _program(ptx)[0]


def cell_loop(ptx: str) -> dict:
    """PTX instructions of one trip of the cell loop, every path counted once (a cell the guard lets through runs
    nearly all of them; one it rules out skips the stress evaluation). The cell loop is the largest loop nested in
    Warp's grid-stride loop, or that loop where none is."""
    opcodes, labels, targets = _program(ptx)
    loops = sorted(((labels[t], k) for k, t in enumerate(targets) if t in labels and labels[t] <= k),
                   key=lambda span: span[1] - span[0], reverse=True)
    if not loops:
        return {}
    outer = loops[0]
    inner = [span for span in loops[1:] if outer[0] <= span[0] and span[1] <= outer[1]]
    start, end = inner[0] if inner else outer
    return {"cell loop (PTX)": end - start + 1}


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


def _ptxas() -> str | None:
    """The ptxas of NVIDIA's CUDA 13 nvcc wheel (it reads the PTX version warp-lang's NVRTC writes), else one on
    PATH, else None."""
    spec = importlib.util.find_spec("nvidia")
    for root in (spec.submodule_search_locations or []) if spec else []:
        candidate = Path(root) / "cu13" / "bin" / "ptxas"
        if candidate.is_file():
            return str(candidate)
    return shutil.which("ptxas")


def _text_size(cubin: bytes) -> int:
    """Bytes of code in an ELF cubin's .text sections (SASS for sm_90 is 16 bytes an instruction)."""
    section_offset = struct.unpack_from("<Q", cubin, 0x28)[0]
    entry_size, count, names_index = struct.unpack_from("<HHH", cubin, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", cubin, section_offset + k * entry_size) for k in range(count)]
    names = sections[names_index][4]  # file offset of the section-name table

    def name(section) -> bytes:
        start = names + section[0]
        return cubin[start:cubin.index(b"\0", start)]

    return sum(section[5] for section in sections if name(section).startswith(b".text"))


def assemble(ptxas: str, ptx_file: Path) -> dict:
    """Registers per thread and static SASS instructions of the PTX's forward kernel, by ptxas for sm_ARCH."""
    cubin, text = ptx_file.with_suffix(".cubin"), ptx_file.with_suffix(".text.ptx")
    # a copy in the census's temporary folder without the NUL that ends NVRTC's PTX (ptxas rejects it)
    text.write_bytes(ptx_file.read_bytes().rstrip(b"\0"))  # temporary
    report = subprocess.run([ptxas, f"-arch=sm_{ARCH}", "-O3", "-v", str(text), "-o", str(cubin)],
                            capture_output=True, text=True)
    if report.returncode != 0:
        raise RuntimeError(report.stderr.strip().splitlines()[0] if report.stderr else "ptxas failed")
    registers = re.findall(r"forward[\s\S]*?Used (\d+) registers", report.stderr)
    spills = re.findall(r"forward[\s\S]*?(\d+) bytes spill stores", report.stderr)
    return {"registers (ptxas)": int(registers[-1]) if registers else None,
            "spill stores (bytes)": int(spills[-1]) if spills else None,
            "SASS instructions (static)": _text_size(cubin.read_bytes()) // 16}


def run(quick: bool = False, schedule=None) -> list[dict]:
    """The kernels a CUDA backend builds under its default schedule with ``schedule``'s fields (``field=value,...``)."""
    import warp as wp

    from benchmarks.backends import schedules
    from terrasim.kernels.backends.warp_kernels import cell_kernels

    wp.init()
    kernels = cell_kernels(schedules(schedule, ["warp"], ["cuda:0"])["warp", "cuda:0"], 2)
    ptxas = _ptxas()
    if ptxas is None:
        print('no ptxas here: registers and SASS sizes need it (pip install "terrasim[ptxas]")')
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for name in KERNELS:
            module = getattr(kernels, name).module
            try:
                wp.compile_aot_module(module, arch=ARCH, use_ptx=True, module_dir=str(Path(folder) / name))
            except Exception as error:  # NVRTC missing from this warp build: say so, the other suites still run
                print(f"skip ptx census of {name}: {error}")
                continue
            ptx_file = next((Path(folder) / name).rglob("*.ptx"))
            ptx_text = ptx_file.read_text(errors="replace")
            row = {"suite": "ptx", "case": f"{name} kernel, sm_{ARCH}", "backend": "warp",
                   "device": f"PTX (NVRTC), sm_{ARCH}", **census(_opcodes(ptx_text))}
            row.update(cell_loop(ptx_text))
            if ptxas:
                try:
                    row.update(assemble(ptxas, ptx_file))
                except (RuntimeError, OSError, struct.error) as error:  # e.g. a ptxas older than NVRTC's PTX
                    print(f"ptxas could not assemble {name}: {error}")
            rows.append(row)
    return rows
