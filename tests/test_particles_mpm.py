"""The particle soil's MLS-MPM step on the CPU at small sizes: the transfer conserves mass and momentum, a column of
sand settles under gravity to the stresses equilibrium and elasticity (or the cone) give, the time step's limit is a
stability limit and an input above it is refused, and Warp and Taichi agree on the same run."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from terrasim.errors import InputError
from terrasim.particles.backends import get_particle_backend
from terrasim.particles.material import SandMaterial
from terrasim.particles.model import Lattice, ParticleModel, seed_box
from terrasim.particles.simulation import SNAPSHOT, ParticleRun
from terrasim.particles.time_step import WAVE_COURANT, wave_limit

from .conftest import particle_backend, taichi_running_on

GRAVITY = 9.81
CELL = 0.01


def column(height=0.16, width=0.04, material=None, damping=None, backend="warp", dt=None, seed=1):
    """A column of sand filling a frictionless bin of ``width`` x ``width``, released stress-free under gravity;
    ``damping`` None damps the first mode critically (2 omega_1, omega_1 = pi c / 2 H)."""
    material = material or SandMaterial(young_modulus=1.0e6, poisson_ratio=0.4)
    lattice = Lattice.around((width, width, height), CELL, headroom=0.02)
    rate = 2.0 * math.pi * material.wave_speed / (2.0 * height) if damping is None else damping
    model = ParticleModel(lattice, material, speed_bound=0.0, damping=rate, wall_friction=(0.0,) * 6, dt=dt)
    position = seed_box(lattice.inner_low, lattice.inner_low + np.array([width, width, height]), CELL, seed=seed)
    return ParticleRun(particle_backend(backend), model, position), position


def layers(position0, particles, height, count=8):
    """Per horizontal layer of the initial column: its mean initial height and mean stress (count, 3, 3)."""
    z0 = position0[:, 2].astype(float)
    edges = np.linspace(0.0, height, count + 1)
    heights, stresses = [], []
    for low, high in itertools.pairwise(edges):
        chosen = (z0 >= low) & (z0 < high)
        heights.append(z0[chosen].mean())
        stresses.append(particles["stress"][chosen].astype(float).mean(axis=0))
    return np.array(heights), np.array(stresses)


# --- the transfer -------------------------------------------------------------------------------------------------
def test_the_grid_holds_the_particles_mass_and_momentum():
    """A scatter's node masses sum to the particles' mass and its node momenta to theirs (the weights' partition of
    unity; the affine and stress terms add nothing net, as sum w d = 0), to float32's rounding, mid-collapse with
    random velocities, affine fields and stresses."""
    backend = get_particle_backend("warp", "cpu")
    lattice = Lattice.around((0.1, 0.04, 0.06), CELL, headroom=0.02)
    model = ParticleModel(lattice, SandMaterial(young_modulus=1.0e6), speed_bound=2.0, gravity=(0.0, 0.0, 0.0))
    position = seed_box(lattice.inner_low + 0.01, lattice.inner_low + np.array([0.06, 0.03, 0.05]), CELL, seed=2)
    velocity = np.random.default_rng(3).normal(0.0, 0.1, position.shape).astype(np.float32)
    run = ParticleRun(backend, model, position, velocity=velocity)
    run.run(30, record=False)  # the affine fields and stresses are now what the sand made of them
    particles = run.particles()
    state = run.state
    backend.clear_grid(state.grid)
    backend.scatter(state.particles, run._step, state.grid)
    mass = backend.to_numpy(state.grid.mass).astype(float).sum()
    momentum = backend.to_numpy(state.grid.momentum).astype(float).reshape(-1, 3).sum(axis=0)
    particles_momentum = model.particle_mass * particles["velocity"].astype(float).sum(axis=0)
    total = position.shape[0] * model.particle_mass
    assert abs(mass / total - 1.0) < 1e-6
    assert np.abs(momentum - particles_momentum).max() < 1e-5 * total * np.abs(particles["velocity"]).max()
    assert np.abs(particles["affine"]).max() > 0.1 and np.abs(particles["stress"]).max() > 10.0  # not trivial


@pytest.mark.parametrize("bad", [np.nan, np.inf])
@pytest.mark.parametrize("backend", ["warp", "taichi"])
def test_a_blown_up_particle_stops_the_run_saying_so(backend, bad):
    """The guards' largest speed is a max, which passes over a NaN: a particle whose velocity is NaN (or infinite)
    is flagged, and ``check_speeds`` stops the run naming it, with the speed bound off (0) as with it on."""
    from terrasim.errors import TerrasimError

    lattice = Lattice.around((0.1, 0.04, 0.06), CELL, headroom=0.02)
    position = seed_box(lattice.inner_low + 0.01, lattice.inner_low + np.array([0.06, 0.03, 0.05]), CELL, seed=2)
    velocity = np.zeros(position.shape, dtype=np.float32)
    for bound in (0.0, 2.0):
        model = ParticleModel(lattice, SandMaterial(young_modulus=1.0e6), speed_bound=bound, gravity=(0.0, 0.0, 0.0))
        run = ParticleRun(particle_backend(backend), model, position, velocity=velocity)
        assert run.check_speeds() == 0.0
        velocity[len(velocity) // 2, 2] = bad
        run = ParticleRun(particle_backend(backend), model, position, velocity=velocity)
        with pytest.raises(TerrasimError, match="NaN or infinite"):
            run.check_speeds()
        velocity[:] = 0.0


@pytest.mark.parametrize("backend", ["warp", "taichi"])
def test_a_restored_snapshot_goes_on_as_the_run_it_was_taken_from(backend):
    """``ParticleRun.snapshot`` / ``restore`` (a rig's checkpoint): a fresh run of the same model given the snapshot
    of a column thrown onto the floor takes the next steps as the original does, particles and counters, within
    float32's reduction order (Taichi's CPU threads add in any order: 1e-5 m, Warp's CPU in one: exactly)."""
    STEPS = 200  # noqa: N806
    still, position = column(height=0.08, width=0.03, damping=0.0, backend=backend)
    thrown = np.tile(np.array([[0.3, 0.0, -0.5]], dtype=np.float32), (len(position), 1))  # onto the floor
    run = ParticleRun(still.backend, still.model, position, velocity=thrown)
    run.run(STEPS, record=False)
    run.check_speeds()  # the largest speed seen: a counter the snapshot carries
    saved = run.snapshot()
    assert set(saved) == set(SNAPSHOT) and run.fastest > 0.0
    run.run(STEPS, record=False)
    again = ParticleRun(run.backend, run.model, position)
    again.restore(saved)
    assert again.state.steps == STEPS and again.fastest == float(saved["fastest"])
    again.run(STEPS, record=False)
    bound = 0.0 if backend == "warp" else 1e-5
    for name, value in run.particles().items():
        assert np.abs(again.particles()[name] - value).max() <= bound * max(1.0, np.abs(value).max()), name
    assert again.state.steps == run.state.steps == 2 * STEPS
    moved = np.abs(run.positions() - saved["particles.position"]).max()
    assert moved > 1e-4  # the column moved between the snapshot and the end: the check is not of a still state


def test_mass_is_conserved_and_no_particle_is_lost_in_a_collapse():
    run, position = column(height=0.08, width=0.04, damping=0.0, material=SandMaterial(young_modulus=1.0e6))
    run.run(300, record=False)
    particles = run.particles()
    assert np.isfinite(particles["position"]).all() and np.isfinite(particles["stress"]).all()
    low, high = run.model.lattice.inner_low, run.model.lattice.inner_high
    assert (particles["position"] >= low - CELL).all() and (particles["position"] <= high + CELL).all()
    total = position.shape[0] * run.model.particle_mass
    assert abs(run.grid_mass().astype(float).sum() / total - 1.0) < 1e-6


# --- a column under gravity -------------------------------------------------------------------------------------
def test_an_elastic_column_settles_to_its_weight_and_the_at_rest_ratio():
    """nu = 0.4: the at-rest state (sigma_h / sigma_v = nu / (1 - nu) = 2/3) lies inside the cone, so the column
    stays elastic: sigma_zz = -rho g (H - z) (equilibrium), sigma_xx = sigma_yy = 2/3 sigma_zz, and the particles
    sink on average by rho g H^2 / (3 M) (uniaxial strain, M = lambda + 2 mu)."""
    height = 0.16
    material = SandMaterial(young_modulus=1.0e6, poisson_ratio=0.4)
    run, position = column(height=height, material=material)
    run.run(400, record=False)  # 0.053 s: 18 periods of the first mode, critically damped
    particles = run.particles()
    heights, stresses = layers(position, particles, height)
    middle = slice(1, 7)  # the floor's and the surface's layers hold the boundary's half cells
    weight = material.density * GRAVITY * (height - heights[middle])
    np.testing.assert_allclose(-stresses[middle, 2, 2], weight, rtol=0.03)
    # the walls give a little (~3e-5 lateral strain at h = 1 cm, 30-40 Pa of lateral stress in every layer), which
    # shows most where the weight is least: the lower half's ratio
    lower = slice(1, 5)
    np.testing.assert_allclose(stresses[lower, 0, 0] / stresses[lower, 2, 2], 2.0 / 3.0, rtol=0.05)
    np.testing.assert_allclose(stresses[lower, 1, 1] / stresses[lower, 2, 2], 2.0 / 3.0, rtol=0.05)
    settlement = -(particles["position"][:, 2] - position[:, 2]).astype(float).mean()
    expected = material.density * GRAVITY * height ** 2 / (3.0 * material.constrained_modulus)
    assert settlement == pytest.approx(expected, rel=0.2)
    assert np.abs(particles["velocity"]).max() < 1e-3  # at rest


def test_a_column_whose_at_rest_state_is_outside_the_cone_yields_onto_it():
    """nu = 0.3: the elastic at-rest ratio nu / (1 - nu) = 0.43 shears the sand beyond the cone, so it yields and
    its lateral stress rises until the state (sigma_h = K sigma_v on both sides) sits on the cone, sqrt(J2) = A p:
    K = (3 - sqrt(3) A) / (3 + 2 sqrt(3) A) = 0.528 at A = sin(23.46 deg). The damped overshoot unloads it a little
    into the cone (K slightly higher), never below it."""
    height = 0.16
    material = SandMaterial(young_modulus=1.0e6, poisson_ratio=0.3)
    run, position = column(height=height, material=material)
    run.run(400, record=False)
    _, stresses = layers(position, run.particles(), height)
    a = material.cone().slope
    expected = (3.0 - math.sqrt(3.0) * a) / (3.0 + 2.0 * math.sqrt(3.0) * a)
    ratio = stresses[1:7, 0, 0] / stresses[1:7, 2, 2]
    assert expected == pytest.approx(0.528, abs=1e-3)
    assert np.all(ratio > expected - 0.005) and np.all(ratio < expected + 0.03)  # the elastic 0.43 is far below


# --- the time step ------------------------------------------------------------------------------------------------
def test_a_time_step_above_the_limit_is_refused_naming_it():
    material = SandMaterial(young_modulus=1.0e7)
    lattice = Lattice.around((0.1, 0.1, 0.1), 0.005)
    limit = wave_limit(material, 0.005)
    assert limit == pytest.approx(WAVE_COURANT * 0.005 / math.sqrt(material.constrained_modulus / material.density))
    assert ParticleModel(lattice, material, speed_bound=0.5).dt == pytest.approx(limit)
    with pytest.raises(InputError) as caught:
        ParticleModel(lattice, material, speed_bound=0.5, dt=1.5 * limit)
    assert caught.value.field == "dt" and caught.value.value == 1.5 * limit
    assert f"(0, {limit:.4g}] s: the elastic-wave limit" in str(caught.value)
    with pytest.raises(InputError) as caught:  # a fast wheel: the CFL limit binds
        ParticleModel(lattice, material, speed_bound=500.0, dt=0.9 * limit)
    assert "the CFL limit" in str(caught.value) and "v_max = 500 m/s" in str(caught.value)


def test_time_step_limit_is_a_stability_limit():
    """An undamped elastic column (cohesion 1 MPa: no yield) stays bounded at the limit and blows up at 3x it: the
    limit is not arbitrary, and half of it would not be needed either."""
    material = SandMaterial(young_modulus=1.0e6, poisson_ratio=0.3, friction_angle=1.5, cohesion=1.0e6)
    limit = wave_limit(material, CELL)
    speeds = {}
    for factor in (1.0, 3.0):
        run, _ = column(height=0.12, width=0.06, material=material, damping=0.0)
        object.__setattr__(run.model, "dt", factor * limit)  # past the model's own check, on purpose
        run._step = run.model.step_vector()
        run.run(200, record=False)
        speeds[factor] = float(np.abs(run.particles()["velocity"]).max())
    free_fall = GRAVITY * 200 * limit  # the speed after falling the whole time at the limit's step
    assert speeds[1.0] < free_fall and speeds[3.0] > 10.0 * free_fall


# --- the backends -------------------------------------------------------------------------------------------------
def test_warp_and_taichi_agree_on_a_collapsing_column():
    """The same seed and model on both backends: a column against a wall collapses (0.47 m/s after 400 steps).
    Both run in particle order on the CPU (Warp's CPU launches are serial; Taichi's scatter is serialised), so the
    difference is the compilers' float32 arithmetic (contractions, exp and log), which the flow amplifies: after 400
    steps, positions within 1e-4 h, velocities within 1e-3 of the fastest, 99 % of the stresses within 0.5 % of the
    largest. (On a GPU the atomics' order adds reduction rounding of the same order each step.)"""
    lattice = Lattice.around((0.16, 0.04, 0.10), CELL, headroom=0.02)
    model = ParticleModel(lattice, SandMaterial(young_modulus=1.0e6), speed_bound=2.0)
    position = seed_box(lattice.inner_low, lattice.inner_low + np.array([0.06, 0.04, 0.08]), CELL, seed=3)
    if taichi_running_on() == "cuda":
        pytest.skip("Taichi runs on CUDA in this process: its atomics' order is not the CPU's particle order")
    result = {}
    for name in ("warp", "taichi"):
        run = ParticleRun(get_particle_backend(name, "cpu"), model, position)
        run.run(400, record=False)
        result[name] = run.particles()
    a, b = result["warp"], result["taichi"]
    fastest = np.abs(a["velocity"]).max()
    assert fastest > 0.3  # the column did collapse
    assert np.abs(a["position"] - b["position"]).max() < 1e-4 * CELL
    assert np.abs(a["velocity"] - b["velocity"]).max() < 1e-3 * fastest
    stress_difference = np.abs(a["stress"] - b["stress"]).reshape(len(position), 9).max(axis=1)
    assert np.quantile(stress_difference, 0.99) < 5e-3 * np.abs(a["stress"]).max()
    moved = np.abs(a["position"] - position).max()
    assert moved > CELL  # far more than the difference


def test_a_restarted_taichi_runtime_is_reported_not_a_crash(tmp_path):
    """A second ``ti.init`` (the grid kernels' Taichi backend does one when it starts after the particles) frees the
    particles' arrays: the run says so and what to do; a run made afterwards works. In a child process, so that the
    restart touches no other test's Taichi state."""
    import subprocess
    import sys

    script = """
import taichi as ti
from terrasim.particles.backends import get_particle_backend
from terrasim.particles.material import SandMaterial
from terrasim.particles.model import Lattice, ParticleModel, seed_box
from terrasim.particles.simulation import ParticleRun
backend = get_particle_backend("taichi", "cpu")
lattice = Lattice.around((0.04, 0.04, 0.04), 0.01)
model = ParticleModel(lattice, SandMaterial(young_modulus=1e6), speed_bound=1.0)
make = lambda: ParticleRun(backend, model, seed_box(lattice.inner_low, lattice.inner_low + 0.04, 0.01))
old = make()
old.run(2)
ti.init(arch=ti.cpu, default_fp=ti.f32)
try:
    old.run(2)
except Exception as error:
    print(type(error).__name__, error)
fresh = make()
fresh.run(2)
print("fresh run", fresh.state.steps)
"""
    output = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path,
                            timeout=300, check=True).stdout
    assert "BackendUnavailableError taichi's runtime was restarted after this run's arrays were made" in output
    assert "fresh run 2" in output
