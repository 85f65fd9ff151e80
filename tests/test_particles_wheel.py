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


@pytest.mark.parametrize("backend", ["warp", "taichi"])
def test_the_clearance_moves_centres_out_of_the_rim_and_keeps_mass_and_momentum(backend):
    """eq. B2: particle centres seeded inside a resting wheel and within its clearance end one step at the clearance
    or beyond, each moved along the rim's normal (no closer than it came); their velocities and the grid's mass are
    M2's; with the clearance 0 (the grid's band alone) centres stay inside."""
    import numpy as np

    from terrasim.particles.model import Lattice, ParticleModel, RigidBody
    from terrasim.particles.simulation import ParticleRun

    from .conftest import particle_backend

    cell, radius, half_width = 0.02, 0.1, 0.05
    lattice = Lattice.around((0.4, 0.2, 0.3), cell, headroom=0.0)
    centre = lattice.inner_low + np.array([0.2, 0.1, 0.15])
    rng = np.random.default_rng(4)
    angle = rng.uniform(0.0, 2.0 * np.pi, 400)
    radial = radius + rng.uniform(-0.3, 0.2, 400) * cell  # inside the rim to just outside its clearance
    across = rng.uniform(-0.9, 0.9, 400) * half_width
    position = np.stack([centre[0] + radial * np.sin(angle), centre[1] + across, centre[2] - radial * np.cos(angle)],
                        axis=1).astype(np.float32)
    ends = {}
    for clearance in (0.0, 0.25 * cell):
        wheel = RigidBody("cylinder", tuple(centre), (radius, half_width, 0.0), band=0.7 * cell, clearance=clearance)
        model = ParticleModel(lattice, SandMaterial(young_modulus=1.0e6), speed_bound=0.0, gravity=(0.0, 0.0, 0.0),
                              bodies=(wheel,))
        run = ParticleRun(particle_backend(backend), model, position)
        run.run(1, record=False)
        ends[clearance] = (run.positions().astype(float), run.particles()["velocity"].astype(float),
                           run.grid_mass().astype(float).sum(), run.inspect().deepest[0])
    guarded, free = ends[0.25 * cell], ends[0.0]
    assert free[3] > 0.2 * cell  # the band alone leaves the seeded centres inside
    assert guarded[3] <= -0.25 * cell * (1.0 - 1e-4)
    beside = np.abs(guarded[0][:, 1] - centre[1]) < half_width  # the device's depth, on the host: the rim's face
    radial = np.hypot(guarded[0][beside, 0] - centre[0], guarded[0][beside, 2] - centre[2])
    assert guarded[3] == pytest.approx((radius - radial).max(), abs=1e-6)
    moved = np.linalg.norm(guarded[0] - free[0], axis=1)
    assert moved.max() <= 0.55 * cell and moved.max() > 0.4 * cell  # out to the clearance along the normal, no more
    assert np.array_equal(guarded[1], free[1]) and guarded[2] == pytest.approx(free[2], rel=1e-7)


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


def test_the_rims_stresses_add_up_to_the_wheels_forces_and_peak_ahead_of_its_bottom(rolled):
    """The rim's normal and shear stresses by angle (over the drive's last half) integrate to the wheel's vertical
    force and torque (the rim face carries the load: the sides and corners little at this sinkage), the shear
    resists the driven rim's turning, and the pressure peaks ahead of the bottom, none beyond a quarter turn."""
    import numpy as np

    rim, resultant = rolled.rim, rolled.summary["rim"]
    assert resultant["vertical_force"] == pytest.approx(rolled.steady["vertical_force"], rel=0.01)
    assert resultant["torque"] == pytest.approx(rolled.steady["torque"], rel=0.04)
    assert resultant["drawbar_pull"] == pytest.approx(rolled.steady["drawbar_pull"], abs=0.01 * WHEEL.load)
    assert resultant["drawbar_pull"] == pytest.approx(resultant["thrust"] - resultant["normal_resistance"])
    assert resultant["thrust"] > 0.0 and resultant["normal_resistance"] > 0.0
    peak = rim["angle"].iloc[int(rim["normal_stress"].to_numpy().argmax())]
    assert 0.0 < peak < 0.5
    far = np.abs(rim["angle"]) > 0.5 * np.pi
    assert np.abs(rim.loc[far, "normal_stress"]).max() < 1e-3 * rim["normal_stress"].max()


def test_the_backends_give_one_rim(rolled):
    """The same run on Taichi's CPU: the rim's stresses (R2) bin by bin within 1e-4 of the peak pressure (the two
    CPU backends add in different orders), their resultants within 0.02 N."""
    import numpy as np

    other = short_run(backend="taichi")
    peak = rolled.rim["normal_stress"].max()
    for name in ("normal_stress", "shear_stress"):
        assert np.abs(other.rim[name] - rolled.rim[name]).max() < 1e-4 * peak
    for name, value in rolled.summary["rim"].items():
        assert other.summary["rim"][name] == pytest.approx(value, abs=0.02), name


def test_a_half_bin_by_symmetry_gives_the_whole_bins_wheel(monkeypatch):
    """eq. B3: the bin's half beside the wheel's mid-plane (half the particles, a mirror plane there) against the
    whole bin seeded as the half and its mirror image (a symmetric bed; the lattice's node plane on the wheel's
    mid-plane in both): the wheel's sinkage within 1 %, its vertical force and torque within 1 %, its pull within
    0.005 W (a whole bed's flow stays symmetric only to float32's rounding, which the slip's instability grows).
    Without the mirror images the half sank 7 % less (a wall's rule at the plane) or 13 % more (images within 1.5 h
    only: the node beyond the plane, which the nearest particles read, missed the rest)."""
    import numpy as np

    from terrasim.particles import rig

    width = 0.20  # 10 cells: the mid-plane on a node plane, as the half's mirror plane is
    seeded = rig.seed_box

    def symmetric(low, high, cell_size, count=2, seed=0):
        middle = low[1] + 0.5 * width
        half = seeded(low, np.array([high[0], middle, high[2]]), cell_size, count, seed=seed)
        if high[1] - low[1] < 0.75 * width:  # the half bin's own seeding
            return half
        image = half.copy()
        image[:, 1] = 2.0 * middle - half[:, 1]
        return np.concatenate([half, image]).astype(np.float32)

    monkeypatch.setattr(rig, "seed_box", symmetric)
    options = dict(cell_size=CELL, bin_size=(0.42, width, 0.08), distance=0.04, lower_time=0.06)
    whole = rig.run_particle_wheel(WHEEL, SOIL, **options)
    half = rig.run_particle_wheel(WHEEL, SOIL, half=True, **options)
    assert half.summary["particles"] * 2 == whole.summary["particles"] and half.summary["half"]
    assert half.steady["sinkage"] == pytest.approx(whole.steady["sinkage"], rel=0.01)
    assert half.steady["vertical_force"] == pytest.approx(whole.steady["vertical_force"], rel=0.01)
    assert half.steady["torque"] == pytest.approx(whole.steady["torque"], rel=0.01)
    assert half.steady["drawbar_pull"] == pytest.approx(whole.steady["drawbar_pull"], abs=0.005 * WHEEL.load)
    assert half.summary["rim"]["vertical_force"] == pytest.approx(whole.summary["rim"]["vertical_force"], rel=0.01)
