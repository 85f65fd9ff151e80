"""Shared fixtures: the paper's soils and wheel, and a scratch output folder."""

from __future__ import annotations

import pytest

from terrasim.analytic import Wheel
from terrasim.scene import load_soil, load_vehicle

PAPER_WHEEL_LOAD = 1470.0  # N per wheel: W / 4 of the 5.88 kN vehicle ("line pressure 0.147 kN/cm")


@pytest.fixture(scope="session")
def front_soil():
    return load_soil("front")


@pytest.fixture(scope="session")
def rear_soil():
    return load_soil("rear")


@pytest.fixture(scope="session")
def paper_wheel() -> Wheel:
    return load_vehicle("muro1997").front_wheel


@pytest.fixture(scope="session")
def paper_vehicle():
    return load_vehicle("muro1997")


# --- kernel backends ------------------------------------------------------------------------------------------------
# CPU backends run everywhere. CUDA ones run only when asked, with --backend (repeatable) or TERRASIM_TEST_BACKENDS
# (comma-separated, e.g. "warp-cuda,taichi-cuda"), and then must be present: a missing device fails, it is never
# skipped silently. Taichi's runtime is process-global, so taichi-cpu and taichi-cuda cannot share a run.
import os  # noqa: E402

CPU_BACKENDS = ["numpy", "warp-cpu", "taichi-cpu"]


def pytest_addoption(parser):
    parser.addoption("--backend", action="append", default=[], help="kernel backends to test (numpy, warp-cpu, "
                     "taichi-cpu, warp-cuda, taichi-cuda); default: the CPU ones")


def selected_backends(config) -> list[str]:
    chosen = list(config.getoption("--backend")) or [
        b.strip() for b in os.environ.get("TERRASIM_TEST_BACKENDS", "").split(",") if b.strip()]
    return chosen or CPU_BACKENDS


def pytest_generate_tests(metafunc):
    explicit = any("backend" in str(marker.args[0]) for marker in metafunc.definition.iter_markers("parametrize"))
    if "backend" in metafunc.fixturenames and not explicit:
        metafunc.parametrize("backend", selected_backends(metafunc.config), indirect=True)


@pytest.fixture
def backend(request):
    from terrasim.kernels.registry import parse_backend

    return parse_backend(request.param)


def with_schedule(backend, **changes):
    """The same backend (name and device) under its schedule with ``changes``: a test's variant of a kernel."""
    import dataclasses

    from terrasim.kernels.registry import get_backend

    return get_backend(backend.name, backend.device, dataclasses.replace(backend.schedule, **changes))


def taichi_running_on() -> str | None:
    """The arch Taichi's process-global runtime already runs on ("cpu", "cuda"), None before its first ``ti.init``."""
    import taichi as ti

    if ti.lang.impl.get_runtime().prog is None:
        return None
    return "cuda" if ti.lang.impl.current_cfg().arch == ti.cuda else "cpu"


def particle_backend(name: str):
    """The particle backend ``name`` on the CPU; Taichi's on the arch its runtime already runs on (a GPU run of the
    suite starts it on CUDA first, and it cannot run on two)."""
    from terrasim.particles.backends import get_particle_backend

    return get_particle_backend(name, (taichi_running_on() or "cpu") if name == "taichi" else "cpu")


def float_tolerance(backend) -> float:
    """Relative tolerance of one backend's arithmetic: float64 NumPy vs float32 Warp/Taichi."""
    import numpy as np

    return 1e-10 if np.dtype(backend.dtype) == np.float64 else 2e-5


# --- property and fuzz tests ----------------------------------------------------------------------------------------
# CI runs a fixed, bounded set of examples (derandomized: the same examples every run). For a deeper search set
# TERRASIM_HYPOTHESIS_RANDOM=1 (fresh random examples) and TERRASIM_HYPOTHESIS_SCALE=10 (ten times as many).
def hypothesis_profile(max_examples: int):
    from hypothesis import HealthCheck, settings

    scale = float(os.environ.get("TERRASIM_HYPOTHESIS_SCALE", "1"))
    return settings(max_examples=max(1, int(max_examples * scale)), deadline=None,
                    derandomize=not os.environ.get("TERRASIM_HYPOTHESIS_RANDOM"), database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
