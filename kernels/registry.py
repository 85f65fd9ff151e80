"""One place that picks a backend, device and schedule: ``get_backend("warp", "cuda:0")``. Never a silent fallback.

Backends are built once per (name, device, schedule) and cached, so Warp code generation and Taichi's process-global
runtime are set up once; their libraries start inside ``start_up_output.quiet_start`` (their banners hidden unless the
entry point shows them). A schedule (``terrasim.kernels.schedule``) is how the kernels run on the device, by default
the measured one for it.
"""

from __future__ import annotations

import functools
import importlib

from terrasim.errors import BackendUnavailableError, InputError
from terrasim.kernels.schedule import SCHEDULES
from terrasim.kernels.start_up_output import quiet_start

BACKENDS = {
    "numpy": ("terrasim.kernels.backends.numpy_backend", "NumpyBackend"),
    "warp": ("terrasim.kernels.backends.warp_backend", "WarpBackend"),
    "taichi": ("terrasim.kernels.backends.taichi_backend", "TaichiBackend"),
}
DEFAULT_BACKEND = "warp"
DEFAULT_DEVICE = "cpu"


def _normalise_device(device: str) -> str:
    device = (device or DEFAULT_DEVICE).lower()
    if device == "cuda":
        return "cuda:0"
    if device != "cpu" and not (device.startswith("cuda:") and device[5:].isdigit()):
        raise InputError("device", device, "cpu, cuda or cuda:N")
    return device


@functools.cache
def cuda_device_count() -> int | None:
    """How many CUDA devices this machine has, as its driver tells Warp (0 without a driver or a GPU; None when Warp
    is not installed, so nothing can be said before a backend is asked). Taichi has no such query; both see the same
    devices. Asked once a process (a sweep asks before each chunk)."""
    try:
        import warp as wp
    except ImportError:
        return None
    with quiet_start():
        wp.init()
    return int(wp.get_cuda_device_count())


def check_device(name: str = DEFAULT_BACKEND, device: str = DEFAULT_DEVICE, here: bool = True) -> str:
    """The device ``device`` for the backend ``name``, normalised (``cuda`` -> ``cuda:0``), if this machine has it
    (``here``; else only its spelling is checked, for work that runs on other machines); else an ``InputError`` on
    ``device`` that names what it has. Nothing is built: a sweep checks its chunks' device this way before any of
    them runs."""
    name = (name or DEFAULT_BACKEND).lower()
    if name not in BACKENDS:
        raise InputError("backend", name, "one of " + ", ".join(BACKENDS))
    given, device = device, _normalise_device(device)
    if name == "numpy" and device != "cpu":
        raise InputError("device", given, "cpu (the numpy backend runs on the CPU only)")
    if device != "cpu" and here:
        count = cuda_device_count()
        if count is not None and int(device[5:]) >= count:
            raise InputError("device", given, devices_here(count))
    return device


def devices_here(count: int) -> str:
    """The devices of a machine with ``count`` CUDA devices, as an accepted-phrase."""
    if count == 0:
        return "cpu (no CUDA device on this machine)"
    return "cpu, " + ", ".join(f"cuda:{k}" for k in range(count)) + f" (the CUDA device{'s' if count > 1 else ''} " \
        "on this machine)"


@functools.cache
def _cached(name: str, device: str, schedule):
    module_name, class_name = BACKENDS[name]
    with quiet_start():  # the library's banner and driver notices (start_up_output says which)
        try:
            module = importlib.import_module(module_name)
        except ImportError as error:
            raise BackendUnavailableError(f"backend {name!r} is not installed: {error}") from error
        return getattr(module, class_name)(device, schedule)


def get_backend(name: str = DEFAULT_BACKEND, device: str = DEFAULT_DEVICE, schedule=None):
    """The backend ``name`` (numpy, warp, taichi) on ``device`` (cpu, cuda, cuda:N) under ``schedule`` (its
    ``schedule.SCHEDULES`` kind; None: ``default_for(device)``).

    A device this machine does not have, or a schedule of another kind or one the device cannot run, is an
    ``InputError`` raised before anything is built; a backend that is not installed, or that cannot use a device the
    machine has (Taichi falling back to the CPU), is a ``BackendUnavailableError``: a failure of the install, not of
    the input."""
    name = (name or DEFAULT_BACKEND).lower()
    device = check_device(name, device)
    kind = SCHEDULES[name]
    schedule = kind.default_for(device) if schedule is None else schedule
    if type(schedule) is not kind:
        raise InputError("schedule", schedule, f"a {kind.__name__} (the {name} backend's)")
    schedule.check_device(device)
    return _cached(name, device, schedule)


def parse_backend(text: str, schedule=None):
    """``warp``, ``warp-cpu``, ``warp-cuda``, ``taichi-cuda:0``, ``numpy`` -> backend (under ``schedule``)."""
    name, _, device = str(text).partition("-")
    return get_backend(name, device or DEFAULT_DEVICE, schedule)
