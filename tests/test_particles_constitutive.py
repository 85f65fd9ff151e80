"""The particle soil's stress update at a material point, through each backend's compiled physics
(``update_points``): the cone's fits reproduce the friction angle on their own stress paths, the apex, the volume
correction and the dilatancy. The cone's algebra (terrasim.particles.material) is checked against Mohr-Coulomb too.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from terrasim.errors import InputError
from terrasim.particles.material import FRONT_SOIL_FRICTION, SandMaterial, plane_strain_slopes, triaxial_slope

from .conftest import particle_backend

PARTICLE_BACKENDS = ["warp", "taichi"]


@pytest.fixture(params=PARTICLE_BACKENDS)
def particles_backend(request):
    return particle_backend(request.param)


def drive(backend, material, increments, start=None):
    """F <- dF F for each dF of ``increments`` at one material point; the Kirchhoff stress, loose volume and
    dilation after each (host float64)."""
    start = np.eye(3) if start is None else start
    deformation = backend.array(start[None], "mat3")
    loose = backend.array(np.zeros(1), "f")
    dilation = backend.array(np.zeros(1), "f")
    stress = backend.array(np.zeros((1, 3, 3)), "mat3")
    constants = np.asarray(material.constants())
    stresses, looses, dilations = [], [], []
    for increment in increments:
        backend.assign(deformation, (increment @ backend.to_numpy(deformation)[0])[None])
        backend.update_points(deformation, loose, dilation, constants, stress)
        stresses.append(backend.to_numpy(stress)[0].astype(float))
        looses.append(float(backend.to_numpy(loose)[0]))
        dilations.append(float(backend.to_numpy(dilation)[0]))
    return np.array(stresses), np.array(looses), np.array(dilations)


def mobilised_friction(stress: np.ndarray, cohesion: float = 0.0, friction: float = 0.0) -> float:
    """Mohr-Coulomb's angle of the stress's largest circle: sin(phi) = (s1 - s3) / (s1 + s3 + 2 c cot(phi)),
    compression positive (for c > 0, with the apex of ``friction``) [rad]."""
    principal = np.sort(-np.linalg.eigvalsh(stress))[::-1]
    shift = 2.0 * cohesion / math.tan(friction) if cohesion > 0.0 else 0.0
    return math.asin((principal[0] - principal[-1]) / (principal[0] + principal[-1] + shift))


def isotropic(stretch: float) -> np.ndarray:
    return np.eye(3) * stretch


def triaxial_increment(step: float) -> np.ndarray:
    """Isochoric axial compression along x: sigma_2 = sigma_3 (the compressive meridian)."""
    return np.diag([1.0 - step, (1.0 - step) ** -0.5, (1.0 - step) ** -0.5])


def plane_strain_increment(step: float) -> np.ndarray:
    """Isochoric compression along x, extension along z, none along y: a plane-strain limit state."""
    return np.diag([1.0 - step, 1.0, 1.0 / (1.0 - step)])


SOFT = {"young_modulus": 1.0e6, "poisson_ratio": 0.3}
COMPRESS = [isotropic(0.995)]  # p = K 0.015 ~ 12.5 kPa before shearing


def test_triaxial_fit_reproduces_the_friction_angle_in_triaxial_compression(particles_backend):
    material = SandMaterial(**SOFT, fit="triaxial_compression")
    stresses, _, _ = drive(particles_backend, material, COMPRESS + [triaxial_increment(1e-4)] * 400)
    assert mobilised_friction(stresses[0]) == pytest.approx(0.0, abs=1e-4)  # isotropic: no shear
    assert mobilised_friction(stresses[-1]) == pytest.approx(FRONT_SOIL_FRICTION, rel=2e-4)


def test_plane_strain_fit_reproduces_the_friction_angle_in_plane_strain(particles_backend):
    material = SandMaterial(**SOFT)  # the default fit
    stresses, _, _ = drive(particles_backend, material, COMPRESS + [plane_strain_increment(1e-4)] * 400)
    assert mobilised_friction(stresses[-1]) == pytest.approx(FRONT_SOIL_FRICTION, rel=2e-4)


def test_the_two_fits_differ_as_derived_on_the_other_path(particles_backend):
    """The triaxial cone sheared in plane strain shows asin(A_tc) = 32.0 degrees, not 23.5 (material's docstring)."""
    material = SandMaterial(**SOFT, fit="triaxial_compression")
    stresses, _, _ = drive(particles_backend, material, COMPRESS + [plane_strain_increment(1e-4)] * 500)
    expected = math.asin(triaxial_slope(FRONT_SOIL_FRICTION))
    assert math.degrees(expected) == pytest.approx(32.01, abs=0.01)
    assert mobilised_friction(stresses[-1]) == pytest.approx(expected, rel=2e-4)


def test_cohesion_shifts_the_apex_by_c_cot_phi(particles_backend):
    cohesion = 3.0e3
    material = SandMaterial(**SOFT, cohesion=cohesion, fit="triaxial_compression")
    stresses, _, _ = drive(particles_backend, material, COMPRESS + [triaxial_increment(1e-4)] * 500)
    assert mobilised_friction(stresses[-1], cohesion, FRONT_SOIL_FRICTION) == pytest.approx(FRONT_SOIL_FRICTION,
                                                                                           rel=5e-4)
    assert mobilised_friction(stresses[-1]) > FRONT_SOIL_FRICTION * 1.1  # the cohesion carries shear too


def test_tension_goes_to_the_apex_and_the_volume_comes_back_before_stress(particles_backend):
    """A cohesionless particle stretched carries no stress and keeps the volume it gained; compressed back by as
    much it is stress-free again, and only further compression loads it (eq. V1)."""
    material = SandMaterial(**SOFT)
    stresses, loose, _ = drive(particles_backend, material, [isotropic(1.01), isotropic(1.0 / 1.01),
                                                             isotropic(0.99)])
    assert np.abs(stresses[0]).max() == 0.0
    assert loose[0] == pytest.approx(3.0 * math.log(1.01), rel=1e-4)  # float32: F = 1.01 holds 1.01 to 1e-7
    rounding = 1e-6 * material.constrained_modulus  # the stress of float32's rounding of a unit stretch
    assert np.abs(stresses[1]).max() < rounding and loose[1] < 1e-6
    pressure = -np.trace(stresses[2]) / 3.0
    bulk = material.lame + 2.0 * material.shear_modulus / 3.0
    assert pressure == pytest.approx(-bulk * 3.0 * math.log(0.99), rel=1e-4)


def test_without_the_volume_correction_a_stretched_particle_would_load_at_once(particles_backend):
    """The same compression from rest (nothing loose) stresses the particle: the previous test's zero stress is the
    volume correction's doing, not a broken update."""
    material = SandMaterial(**SOFT)
    stresses, _, _ = drive(particles_backend, material, [isotropic(1.0 / 1.01)])
    assert -np.trace(stresses[0]) / 3.0 > 1e4


def test_dilatancy_adds_plastic_volume_until_its_limit(particles_backend):
    """In triaxial compression the cone's flow adds 3 alpha_psi per unit of the deviatoric flow (eq. P2), until
    the plastic log-volume reaches dilation_limit; the stress state stays on the cone."""
    angle = math.radians(10.0)
    material = SandMaterial(**SOFT, dilatancy_angle=angle, dilation_limit=0.004, fit="triaxial_compression")
    stresses, _, dilation = drive(particles_backend, material, COMPRESS + [triaxial_increment(1e-4)] * 600)
    assert dilation[0] == 0.0
    assert dilation.max() == pytest.approx(0.004, rel=0.02)  # reached, overshot by at most one step
    assert np.all(np.diff(dilation) >= 0.0)
    assert mobilised_friction(stresses[-1]) == pytest.approx(FRONT_SOIL_FRICTION, rel=2e-4)


def test_an_elastic_state_held_for_many_steps_keeps_its_volume(particles_backend):
    """F held (no motion) inside the cone for 3000 updates: its determinant, the particle's elastic volume, stays put.
    Rebuilding F from the decomposition each step (F <- U U^T F, U orthogonal only to rounding: 1 + t^2 for a
    rotation by t below float32's 1 + t^2 = 1) compounded into a volume drift of 1.3e-3 in these 3000 steps, which in
    a wheel run moved the bed's surface and the sinkage by a millimetre."""
    rng = np.random.default_rng(3)
    count = 256
    rotations = np.linalg.qr(rng.normal(size=(count, 3, 3)))[0]
    stretches = 1.0 - rng.uniform(2e-4, 6e-4, size=(count, 3))  # compressed, a little deviatoric: inside the cone
    start = np.einsum("nij,nj,nkj->nik", rotations, stretches, rotations)
    material = SandMaterial(cohesion=5e3)
    deformation = particles_backend.array(start, "mat3")
    loose = particles_backend.array(np.zeros(count), "f")
    dilation = particles_backend.array(np.zeros(count), "f")
    stress = particles_backend.array(np.zeros((count, 3, 3)), "mat3")
    before = np.linalg.det(particles_backend.to_numpy(deformation).astype(float))
    for _ in range(3000):
        particles_backend.update_points(deformation, loose, dilation, np.asarray(material.constants()), stress)
    after = np.linalg.det(particles_backend.to_numpy(deformation).astype(float))
    assert np.abs(particles_backend.to_numpy(dilation)).max() == 0.0  # elastic throughout
    assert np.abs(after / before - 1.0).max() < 1e-6


def test_the_cone_fits_match_mohr_coulomb_and_each_other():
    """eq. C2 and C3 at phi = 23.5 degrees; C3 with psi = phi is the textbook associated fit; the fits' ratio."""
    s = math.sin(FRONT_SOIL_FRICTION)
    assert triaxial_slope(FRONT_SOIL_FRICTION) == pytest.approx(0.5301, abs=1e-4)
    slope, flow = plane_strain_slopes(FRONT_SOIL_FRICTION, 0.0)
    assert slope == pytest.approx(s) and flow == 0.0
    associated, _ = plane_strain_slopes(FRONT_SOIL_FRICTION, FRONT_SOIL_FRICTION)
    assert associated == pytest.approx(3.0 * s / math.sqrt(9.0 + 3.0 * s * s))
    # the plane-strain cone is 25 % (psi = 0) to 27 % (psi = phi) weaker than the triaxial one
    assert 1.0 - slope / triaxial_slope(FRONT_SOIL_FRICTION) == pytest.approx(0.25, abs=0.005)
    assert 1.0 - associated / triaxial_slope(FRONT_SOIL_FRICTION) == pytest.approx(0.27, abs=0.005)
    for fit in ("plane_strain", "triaxial_compression"):
        cone = SandMaterial(fit=fit, dilatancy_angle=math.radians(15.0)).cone()
        own = cone.plane_strain_friction() if fit == "plane_strain" else cone.triaxial_friction()
        assert own == pytest.approx(FRONT_SOIL_FRICTION, rel=1e-12)


@pytest.mark.parametrize("field, value, words", [
    ("friction_angle", 0.0, "(0, 1.5708) rad"),
    ("friction_angle", math.pi / 2, "0-90 degrees"),
    ("dilatancy_angle", 0.5, "[0, 0.409"),
    ("poisson_ratio", 0.5, "[0, 0.5)"),
    ("young_modulus", -1.0, "> 0"),
    ("fit", "cubic", "plane_strain, triaxial_compression"),
])
def test_bad_sand_is_refused_naming_the_field(field, value, words):
    with pytest.raises(InputError) as caught:
        SandMaterial(**{field: value})
    assert caught.value.field == f"material.{field}" and words in str(caught.value)
