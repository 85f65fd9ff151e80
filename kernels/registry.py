"""One place that picks a backend and device: ``get_backend("warp", "cuda:0")``. Never a silent fallback.

Backends are built once per (name, device) and cached, so Warp code generation and Taichi's process-global runtime
are set up once; their libraries start inside ``start_up_output.quiet_start`` (their banners hidden unless the entry
point shows them).
"""

from __future__ import annotations

import functools
import importlib

from terrasim.errors import BackendUnavailableError, InputError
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
def _cached(name: str, device: str):
    module_name, class_name = BACKENDS[name]
    with quiet_start():  # the library's banner and driver notices (start_up_output says which)
        try:
            module = importlib.import_module(module_name)
        except ImportError as error:
            raise BackendUnavailableError(f"backend {name!r} is not installed: {error}") from error
        return getattr(module, class_name)(device)


def get_backend(name: str = DEFAULT_BACKEND, device: str = DEFAULT_DEVICE):
    """The backend ``name`` (numpy, warp, taichi) on ``device`` (cpu, cuda, cuda:N)."""
    name = (name or DEFAULT_BACKEND).lower()
    if name not in BACKENDS:
        raise InputError("backend", name, "one of " + ", ".join(BACKENDS))
    device = _normalise_device(device)
    if name == "numpy" and device != "cpu":
        raise InputError("device", device, "cpu (the numpy backend runs on the CPU only)")
    return _cached(name, device)


def parse_backend(text: str):
    """``warp``, ``warp-cpu``, ``warp-cuda``, ``taichi-cuda:0``, ``numpy`` -> backend."""
    name, _, device = str(text).partition("-")
    return get_backend(name, device or DEFAULT_DEVICE)
