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
