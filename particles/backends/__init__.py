"""``get_particle_backend(name, device)``: the particle soil's backends, built once per (name, device); their
libraries start quietly (``terrasim.kernels.start_up_output``). Never a silent fallback."""

from __future__ import annotations

import functools
import importlib

from terrasim.errors import InputError

BACKENDS = {
    "warp": ("terrasim.particles.backends.warp_ops", "WarpParticles"),
    "taichi": ("terrasim.particles.backends.taichi_ops", "TaichiParticles"),
}


def _device(device: str) -> str:
    device = (device or "cpu").lower()
    if device == "cuda":
        return "cuda:0"
    if device != "cpu" and not (device.startswith("cuda:") and device[5:].isdigit()):
        raise InputError("device", device, "cpu, cuda or cuda:N")
    return device


def get_particle_backend(name: str = "warp", device: str = "cpu"):
    """The backend ``name`` ("warp" or "taichi") on ``device`` ("cpu", "cuda", "cuda:N")."""
    name = (name or "warp").lower()
    if name not in BACKENDS:
        raise InputError("backend", name, "one of " + ", ".join(BACKENDS))
    return _build(name, _device(device))


@functools.cache
def _build(name: str, device: str):
    from terrasim.kernels.start_up_output import quiet_start

    module_name, class_name = BACKENDS[name]
    with quiet_start():
        module = importlib.import_module(module_name)
        return getattr(module, class_name)(device)
