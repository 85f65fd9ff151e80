"""Schedules: how a backend lays its kernels out on a device, as values.

A schedule holds what changes how a kernel runs but not what it computes: the threads of a block, the window cells a
block takes, the order its threads walk a window, register caps, whether Warp's fused pass runs split, fast math, and
the on-device solve's candidates. ``default_for(device)`` gives the choices the measurements made
(``docs/performance.md``); a backend is built for one (``get_backend(name, device, schedule)``) and compiles its
kernels for it. A value out of range is an ``InputError`` naming the field when the schedule is built, before any
kernel is compiled; what only a device rules out (a CPU block is one thread) when a backend is built for it.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import itertools

from terrasim.errors import InputError

WARP_LANES = 32  # a CUDA warp's threads: the warp reductions take whole warps
MOST_BLOCK_THREADS = 1024  # CUDA's largest block
REGISTERS_PER_SM = 65536  # a block's threads times their register cap must fit one SM (sm_70 on)
FEWEST_REGISTERS = 24  # ptxas raises a smaller cap to 24 on sm_90 (``python -m benchmarks ptx``)
MOST_REGISTERS = 255  # the most registers a CUDA thread can address
WALKS = ("rows", "columns", "band")
SPLITS = ("auto", "always", "never")
TAICHI_FAST_FUNCTIONS = ("pow", "sin", "sqrt")  # ``taichi_fast_math.FAST_FUNCTIONS``' names


def _is_cuda(device: str) -> bool:
    return str(device).startswith("cuda")


def _whole(field: str, value, low: int, high: int | None = None, none: bool = False) -> None:
    """A whole number in [low, high] (or None where ``none``), else an ``InputError`` on ``field``."""
    if none and value is None:
        return
    if isinstance(value, bool) or not isinstance(value, int) or value < low or (high is not None and value > high):
        span = f"a whole number from {low} to {high}" if high is not None else f"a whole number >= {low}"
        raise InputError(field, value, span + (", or none (the compiler's choice)" if none else ""))


def _one_of(field: str, value, choices) -> None:
    if value not in choices:
        raise InputError(field, value, "one of " + ", ".join(map(str, choices)))


def _flag(field: str, value) -> None:
    if not isinstance(value, bool):
        raise InputError(field, value, "true or false")


def _section(schedule) -> None:
    _whole("section_candidates", schedule.section_candidates, 1)
    _whole("section_cells", schedule.section_cells, 1)
    _whole("spin_candidates", schedule.spin_candidates, 1, 255)


@dataclasses.dataclass(frozen=True)
class NumpySchedule:
    """NumPy evaluates a whole window at once: nothing to schedule."""

    @classmethod
    def default_for(cls, device: str = "cpu") -> NumpySchedule:
        return cls()

    def check_device(self, device: str) -> None:
        """Nothing a device rules out."""


@dataclasses.dataclass(frozen=True)
class WarpSchedule:
    """How Warp's cell kernels run: blocks of threads, each block a share of one world's window."""

    block_dim_contact: int = 64
    """Threads a block of the stress evaluation and the wheel solve's [threads]: whole warps on CUDA, 1 on the CPU."""
    block_dim_rut: int = 128
    """Threads a block of the soil update [threads]."""
    block_dim_fused: int = 128
    """Threads a block of the one-launch fused pass [threads]."""
    block_dim_split: int = 64
    """Threads a block of both launches of the split fused pass [threads]."""
    cells_per_block: int = 2048
    """Most window cells a block of the stress evaluation or the fused pass reduces [cells]."""
    cells_per_block_rut: int = 512
    """Most window cells a block of the soil update (plain or the split's first launch) writes [cells]."""
    cells_per_block_boxed: int = 4096
    """Most window cells a block of the split's stress evaluation takes, of the window's share [cells]."""
    walk_contact: str = "columns"
    """Order a block's threads take a window's cells in, stress evaluation: rows, columns or band."""
    walk_fused: str = "band"
    """The same for the one-launch fused pass (band: the columns in contact first, then the rest, row by row)."""
    max_registers_contact: int | None = 128
    """Register cap of the stress evaluation [registers a thread]; none: ptxas's choice (CUDA only)."""
    max_registers_fused: int | None = 128
    """Register cap of the one-launch fused pass [registers a thread]."""
    max_registers_boxed: int | None = 128
    """Register cap of the split's stress evaluation [registers a thread]."""
    max_registers_rut: int | None = 72
    """Register cap of the soil update, the split's first launch too [registers a thread]."""
    split_fused: str = "auto"
    """Fused pass as two launches split by the contact guard: always, never, or auto (over split_fused_min_cells)."""
    split_fused_min_cells: int = 1 << 20
    """Window cells of all worlds above which auto splits the fused pass [cells]."""
    fast_math: bool = True
    """CUDA's fast intrinsics (__powf, approximate division and square root) in the cell kernels (the CPU: never)."""
    lineinfo: bool = False
    """Compile the cell kernels with line info, for a profiler's source view (the same machine code)."""
    launch_cache: int = 32
    """Recorded launches kept for replay, the least recently used dropped first [launches]; 0: each one packed."""
    capture_graphs: bool = True
    """Fixed launch sequences (a batch's step, the SCM rig's, a solve's rounds) replayed as graphs (CPU: cache 0)."""
    section_candidates: int = 16
    """Most candidate axle heights a world of the on-device solve takes a round (1: bisection)."""
    section_cells: int = 1 << 17
    """Window cells of all candidates a round's launch may walk before candidates are dropped [cells]."""
    spin_candidates: int = 15
    """Spins an SCM towed wheel's round tries, its bracket narrowed to 2^-16 (1: bisection, 16 rounds; 15: 4)."""

    @classmethod
    def default_for(cls, device: str) -> WarpSchedule:
        """The measured defaults on CUDA; on the CPU a block is one thread walking whole rows (its cache lines), the
        fused pass never splits and the solve bisects (its one core is busy with one candidate)."""
        if _is_cuda(device):
            return cls()
        return cls(block_dim_contact=1, block_dim_rut=1, block_dim_fused=1, block_dim_split=1, walk_contact="rows",
                   walk_fused="rows", split_fused="never", section_candidates=1, capture_graphs=False,
                   spin_candidates=1)

    def __post_init__(self):
        for name in BLOCK_DIMS:
            threads = getattr(self, name)
            if threads != 1 and (isinstance(threads, bool) or not isinstance(threads, int) or threads % WARP_LANES
                                 or not WARP_LANES <= threads <= MOST_BLOCK_THREADS):
                raise InputError(name, threads, f"1 (the CPU) or a whole number of warps: a multiple of {WARP_LANES} "
                                 f"from {WARP_LANES} to {MOST_BLOCK_THREADS} (CUDA)")
        for name in ("cells_per_block", "cells_per_block_rut", "cells_per_block_boxed"):
            _whole(name, getattr(self, name), 1)
        for name in ("walk_contact", "walk_fused"):
            _one_of(name, getattr(self, name), WALKS)
        for cap, blocks in REGISTER_CAPS.items():
            registers = getattr(self, cap)
            _whole(cap, registers, FEWEST_REGISTERS, MOST_REGISTERS, none=True)
            for block in blocks:
                threads = getattr(self, block)
                if registers is not None and registers * threads > REGISTERS_PER_SM:
                    raise InputError(cap, registers, f"at most {REGISTERS_PER_SM // threads} with {block} = "
                                     f"{threads} (a block's registers must fit an SM's {REGISTERS_PER_SM})")
        _one_of("split_fused", self.split_fused, SPLITS)
        _whole("split_fused_min_cells", self.split_fused_min_cells, 0)
        _flag("fast_math", self.fast_math)
        _flag("lineinfo", self.lineinfo)
        _whole("launch_cache", self.launch_cache, 0)
        _flag("capture_graphs", self.capture_graphs)
        _section(self)

    def check_device(self, device: str) -> None:
        """Block sizes the device takes: whole warps on CUDA (the reductions shuffle across a warp's lanes), one
        thread on the CPU (a block there is one thread looping over its share); on the CPU, graphs only without
        recorded launches."""
        for name in BLOCK_DIMS:
            threads = getattr(self, name)
            if _is_cuda(device) and threads == 1:
                raise InputError(name, threads, f"a whole number of warps on {device}: a multiple of {WARP_LANES} "
                                 f"from {WARP_LANES} to {MOST_BLOCK_THREADS}")
            if not _is_cuda(device) and threads != 1:
                raise InputError(name, threads, "1 on the CPU (a block there is one thread)")
        if not _is_cuda(device) and self.capture_graphs and self.launch_cache:
            raise InputError("capture_graphs", True, f"false on the CPU while launch_cache is {self.launch_cache} "
                             "(Warp's CPU capture takes no recorded launch; launch_cache=0 allows it)")

    def splits(self, cells: int) -> bool:
        """Whether a fused pass over ``cells`` window cells (all worlds') runs as two launches."""
        return self.split_fused == "always" or (self.split_fused == "auto" and cells > self.split_fused_min_cells)


BLOCK_DIMS = ("block_dim_contact", "block_dim_rut", "block_dim_fused", "block_dim_split")
# each register cap and the block sizes of the launches it caps
REGISTER_CAPS = {"max_registers_contact": ("block_dim_contact",), "max_registers_fused": ("block_dim_fused",),
                 "max_registers_boxed": ("block_dim_split",), "max_registers_rut": ("block_dim_rut", "block_dim_split")}


@dataclasses.dataclass(frozen=True)
class TaichiSchedule:
    """How Taichi's cell kernels run: a thread per (world, window row, lane), a row's lanes interleaved."""

    lanes_contact: int = 1
    """Threads sharing a window row in the stress evaluation and the wheel solve's [threads]."""
    lanes_fused: int = 8
    """Threads sharing a window row in the fused pass [threads]."""
    spread_threads: int = 32768
    """Threads a small problem's rows are spread over, each lane keeping 4 cells or more [threads]; 0: none."""
    fast_math: tuple[str, ...] = ("pow", "sqrt")
    """Functions built from cheaper parts than libdevice's on CUDA (pow, sin, sqrt; the CPU keeps LLVM's math)."""
    section_candidates: int = 16
    """Most candidate axle heights a world of the on-device solve takes a round (1: bisection)."""
    section_cells: int = 1 << 17
    """Window cells of all candidates a round's launch may walk before candidates are dropped [cells]."""
    spin_candidates: int = 15
    """Spins an SCM towed wheel's round tries, its bracket narrowed to 2^-16 (1: bisection, 16 rounds; 15: 4)."""

    @classmethod
    def default_for(cls, device: str) -> TaichiSchedule:
        """The measured defaults on CUDA; on the CPU one lane a row, the solve bisects, LLVM's math."""
        if _is_cuda(device):
            return cls()
        return cls(lanes_fused=1, spread_threads=0, fast_math=(), section_candidates=1, spin_candidates=3)

    def __post_init__(self):
        _whole("lanes_contact", self.lanes_contact, 1)
        _whole("lanes_fused", self.lanes_fused, 1)
        _whole("spread_threads", self.spread_threads, 0)
        names = self.fast_math
        if not isinstance(names, tuple) or not set(names) <= set(TAICHI_FAST_FUNCTIONS):
            raise InputError("fast_math", names, "a subset of " + ", ".join(TAICHI_FAST_FUNCTIONS) + " (joined by +), "
                             "or none")
        object.__setattr__(self, "fast_math", tuple(sorted(set(names))))  # one value a set: one cache entry
        _section(self)

    def check_device(self, device: str) -> None:
        """Nothing a device rules out (the CPU ignores ``fast_math``)."""


SCHEDULES = {"numpy": NumpySchedule, "warp": WarpSchedule, "taichi": TaichiSchedule}


def default_for(name: str, device: str):
    """Backend ``name``'s schedule on ``device``."""
    return SCHEDULES[name].default_for(device)


def field_docs(kind) -> dict[str, str]:
    """Each field of a schedule class and its one-line docstring, in order (for ``--help``)."""
    return dict(_field_docs(kind))


@functools.cache
def _field_docs(kind) -> tuple:
    tree = ast.parse(inspect.getsource(kind))
    body = tree.body[0].body
    docs = []
    for statement, following in itertools.pairwise(body):
        if isinstance(statement, ast.AnnAssign) and isinstance(following, ast.Expr) and isinstance(
                following.value, ast.Constant):
            docs.append((statement.target.id, following.value.value))
    return tuple(docs)


def _parse_value(kind, name: str, text: str):
    """A field's value from its text: a whole number, true/false, none, a choice, or names joined by +."""
    default = getattr(kind(), name)
    text = text.strip()
    if isinstance(default, bool):
        if text.lower() not in ("true", "false", "on", "off", "1", "0"):
            raise InputError(name, text, "true or false")
        return text.lower() in ("true", "on", "1")
    if isinstance(default, tuple):
        return () if text.lower() == "none" else tuple(part.strip() for part in text.split("+") if part.strip())
    if isinstance(default, str):
        return text
    if text.lower() == "none" and name.startswith("max_registers"):
        return None
    try:
        return int(text)
    except ValueError:
        raise InputError(name, text, "a whole number") from None


def parse_settings(text: str) -> dict[str, str]:
    """``field=value,...`` as {field: value text}; a part without ``=`` is an ``InputError``."""
    settings = {}
    for item in (part.strip() for part in (text or "").split(",") if part.strip()):
        field, equals, value = item.partition("=")
        if not equals or not field.strip():
            raise InputError("--schedule", item, "field=value, comma-separated")
        settings[field.strip()] = value
    return settings


def schedule_with(name: str, device: str, settings: dict[str, str]):
    """Backend ``name``'s default schedule on ``device`` with ``settings`` (``parse_settings``) applied: a field the
    schedule does not have, or a value out of range, is an ``InputError`` naming it."""
    kind = SCHEDULES[name]
    fields = field_docs(kind)
    for field in settings:
        if field not in fields:
            raise InputError("--schedule", field, f"a field of {kind.__name__}: " + ", ".join(fields) if fields
                             else f"no field ({kind.__name__} has none)")
    changes = {field: _parse_value(kind, field, value) for field, value in settings.items()}
    return dataclasses.replace(kind.default_for(device), **changes)


def parse_schedule(text: str, name: str, device: str):
    """``schedule_with`` of ``field=value,...``."""
    return schedule_with(name, device, parse_settings(text))
