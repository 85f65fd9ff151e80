"""The rigid wheel in the particles (CPU, a coarse bin): its boundary keeps the particles out of the rim (and with
the boundary off they fill it), the soil carries its load, and the rig's outputs follow the wheel's motion."""

from __future__ import annotations

import pytest

from terrasim.errors import InputError
from terrasim.particles.material import SandMaterial
from terrasim.particles.rig import run_particle_wheel
from terrasim.particles.wheel import ParticleWheel

CELL = 0.02  # R = 7.5 h
SOIL = SandMaterial(cohesion=5.0e3)  # carries 500 N on the 10 cm rim (a cohesionless sand of 23.5 deg does not)
WHEEL = ParticleWheel(load=500.0, speed=0.2, slip=0.2)
BIN = (0.42, 0.18, 0.08)


def short_run(contact: bool = True, **options):
    return run_particle_wheel(WHEEL, SOIL, cell_size=CELL, bin_size=BIN, distance=0.04, lower_time=0.06,
                              contact=contact, **options)


@pytest.fixture(scope="module")
def rolled():
    return short_run()


def test_no_particle_enters_the_wheel(rolled):
    """Checked after every chunk of 200 steps (and every ramp step) of lowering and driving."""
    assert rolled.summary["deepest_inside_rim"] <= 0.0


def test_with_the_boundary_off_the_particles_fill_the_wheel():
    """The same run with the rim's boundary off: the wheel falls through the sand, and particles lie deep inside."""
    result = short_run(contact=False)
    assert result.summary["deepest_inside_rim"] > 0.25 * WHEEL.radius


def test_the_sand_carries_the_load_and_the_wheel_drives(rolled):
    """Over the drive the soil's vertical force on the wheel averages its load (the wheel's vertical acceleration
    averages to nothing), the driven wheel needs a positive torque, and it sinks but stays above the floor."""
    drive = rolled.table[rolled.table["phase"] == "drive"]
    assert drive["vertical_force"].mean() == pytest.approx(WHEEL.load, rel=0.1)
    assert (drive["torque"] > 0.0).all()
    assert 0.0 < drive["sinkage"].mean() < 0.5 * BIN[2]
    assert drive["travel"].iloc[-1] == pytest.approx(0.04 - 0.5 * 0.05 * WHEEL.speed, abs=0.006)
    assert rolled.summary["fastest_particle"] < rolled.summary["speed_bound"]


def test_a_bin_smaller_than_the_wheel_is_refused_before_any_work():
    with pytest.raises(InputError) as caught:
        run_particle_wheel(WHEEL, SOIL, cell_size=CELL, bin_size=(0.30, 0.18, 0.08), distance=0.04)
    assert caught.value.field == "bin.length" and "2 R + travel" in str(caught.value)
    with pytest.raises(InputError) as caught:
        run_particle_wheel(WHEEL, SOIL, cell_size=CELL, bin_size=(0.42, 0.10, 0.08), distance=0.04)
    assert caught.value.field == "bin.width"


def test_a_modulus_too_low_to_carry_the_wheel_is_refused_saying_why():
    with pytest.raises(InputError) as caught:
        run_particle_wheel(ParticleWheel(), SandMaterial(young_modulus=2.0e5), cell_size=CELL, bin_size=BIN,
                           distance=0.04)
    assert caught.value.field == "material.young_modulus" and "mostly elastic" in str(caught.value)


def test_the_slip_sets_omega():
    for slip in (-0.2, 0.0, 0.2, 0.4):
        wheel = ParticleWheel(slip=slip)
        assert 1.0 - wheel.speed / (wheel.omega * wheel.radius) == pytest.approx(slip)
    with pytest.raises(InputError):
        ParticleWheel(slip=1.0)
