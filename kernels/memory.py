"""How much memory a grid takes, checked before it is allocated: a cell size too fine for the machine is an input
error that names it, not an out-of-memory kill halfway through (the kernel's OOM killer leaves no message)."""

from __future__ import annotations

import os

from terrasim.errors import InputError

# Per terrain cell: the model's initial height and soil index, the state's five fields, a host copy of each while
# they are built, all float64 at worst (the NumPy backend).
TERRAIN_BYTES_PER_CELL = 2 * 7 * 8
# NumPy evaluates a wheel's window at once: ~60 float64 temporaries per cell sample.
NUMPY_BYTES_PER_SAMPLE = 60 * 8
MEMORY_SHARE = 0.8  # of the machine's physical memory (or a GPU's), the most one grid may plan for
# Per terrain cell and world on a GPU (float32 and int32): the model's initial height and soil index, the state's five
# fields and the five a soil update writes beside them.
DEVICE_BYTES_PER_CELL = 4 * (2 + 2 * 5)


def physical_memory() -> float:
    """This machine's physical memory [bytes] (8 GiB where the OS does not say)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return 8.0 * 2**30


def cuda_memory(ordinal: int = 0) -> float | None:
    """CUDA device ``ordinal``'s total memory [bytes], as Warp reads it from the driver (Taichi has no query; both
    address the same devices); without Warp, from the driver itself; None where neither answers (not checked)."""
    try:
        import warp as wp
    except ImportError:
        return _driver_memory(ordinal)
    return float(wp.get_cuda_device(ordinal).total_memory)


def device_memory_of(device: str) -> float | None:
    """The total memory [bytes] of ``device`` ("cuda", "cuda:N"), None for the CPU or where the GPU's is unknown."""
    if not device.startswith("cuda"):
        return None
    return cuda_memory(int(device.split(":")[1]) if ":" in device else 0)


def _driver_memory(ordinal: int) -> float | None:
    """``cuDeviceTotalMem`` of the CUDA driver API (libcuda), None where the driver is missing or fails."""
    import ctypes

    try:
        driver = ctypes.CDLL("libcuda.so.1")
    except OSError:
        return None
    device, total = ctypes.c_int(), ctypes.c_size_t()
    if driver.cuInit(0) or driver.cuDeviceGet(ctypes.byref(device), ordinal) \
            or driver.cuDeviceTotalMem_v2(ctypes.byref(total), device):
        return None
    return float(total.value)


def check_fits_device(backend, field: str, value: object, cells: float, what: str) -> None:
    """``check_fits`` against the GPU's memory for ``cells`` terrain cells (``DEVICE_BYTES_PER_CELL`` each) where
    ``backend`` keeps its arrays on one: it may hold less than the host, and an allocation past it would fail inside
    the backend."""
    memory = backend.device_memory()
    if memory is not None:
        check_fits(field, value, cells * DEVICE_BYTES_PER_CELL, f"{what} on {backend.describe()}",
                   MEMORY_SHARE * memory)


def check_fits(field: str, value: object, need_bytes: float, what: str, limit_bytes: float | None = None) -> None:
    """Raise ``InputError`` on ``field`` when ``need_bytes`` exceed the limit (default: ``MEMORY_SHARE`` of RAM)."""
    limit = MEMORY_SHARE * physical_memory() if limit_bytes is None else limit_bytes
    if need_bytes > limit:
        raise InputError(field, value, f"a value for which {what} fits in memory: it would need "
                         f"{_size(need_bytes)}, the limit is {_size(limit)}")


def _size(size_bytes: float) -> str:
    return f"{size_bytes / 2**30:.1f} GiB" if size_bytes >= 2**30 else f"{size_bytes / 2**20:.1f} MiB"
