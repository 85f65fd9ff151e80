"""Virtual soil tests on the particle soil (CPU, a few thousand particles): compression tests between smooth rigid
platens reproduce the input friction angle within 2 % (the issue's acceptance) on the stress path the cone was fitted
to, and show the other fit's strength on the other path; a slowly released column stands at the angle of repose
the cone predicts, within 2 degrees."""

from __future__ import annotations

import math

import numpy as np
import pytest

from terrasim.particles.material import FRONT_SOIL_FRICTION, SandMaterial, triaxial_slope
from terrasim.particles.soil_tests import angle_of_repose, compression_test

# 8 cells across the 6 cm sample: at 6 (h = 1 cm) the platens read 2.3 % low (the stress in the cell next to each
# platen is higher than inside), at 8 within 0.5 % (the interior sits on the cone, 23.45 degrees, at both)
CELL = 0.0075


def test_a_triaxial_test_reproduces_the_friction_angle_of_the_triaxial_fit():
    result = compression_test("triaxial", SandMaterial(young_modulus=2.0e6, fit="triaxial_compression"),
                              cell_size=CELL)
    assert result.sigma_3.mean() == pytest.approx(10.0e3, rel=0.02)  # the side platens hold the confinement
    assert result.axial_strain[-1] == pytest.approx(0.04, rel=0.1)
    assert result.friction_angle == pytest.approx(FRONT_SOIL_FRICTION, rel=0.02)


def test_a_plane_strain_test_reproduces_the_friction_angle_of_the_plane_strain_fit():
    result = compression_test("plane_strain", SandMaterial(young_modulus=2.0e6), cell_size=CELL)
    assert result.friction_angle == pytest.approx(FRONT_SOIL_FRICTION, rel=0.02)


def test_the_triaxial_cone_in_plane_strain_is_as_much_stronger_as_derived():
    """The triaxial fit sheared in the plane-strain apparatus shows asin(A_tc) = 32.0 degrees, not 23.5: the
    particle soil carries the cones' difference (material's docstring) through to a virtual test. Within 3 %: at
    the test's 4 % axial strain the intermediate stress is still settling to its plane-strain value (31.2 degrees
    there; 32.0 at 5.5 %, 32.5 at 6 %, then the sample localises)."""
    result = compression_test("plane_strain", SandMaterial(young_modulus=2.0e6, fit="triaxial_compression"),
                              cell_size=CELL)
    assert result.friction_angle == pytest.approx(math.asin(triaxial_slope(FRONT_SOIL_FRICTION)), rel=0.03)
    assert result.friction_angle > 1.3 * FRONT_SOIL_FRICTION


def test_a_slowly_released_column_stands_at_the_predicted_angle_of_repose():
    """The prediction: atan(A) = atan(sin 23.46 deg) = 21.7 degrees (the plane-strain cone with psi = 0; a layer
    flowing down the slope in simple shear stops there, ``Cone.repose_angle``), not phi = 23.5: a non-associated
    cone's simple-shear strength is sin(phi), not tan(phi). The gate withdrawn at 0.075 m/s keeps the flow slow (at
    0.1 m/s the slope came out 20.6 degrees, at 0.05 m/s 21.1: the gap is the flow's inertia)."""
    result = angle_of_repose(SandMaterial(young_modulus=1.0e5), gate_speed=0.075, duration=2.6)
    assert math.degrees(result.predicted) == pytest.approx(21.71, abs=0.01)
    assert result.summary["final_speed"] < 0.01  # at rest
    assert abs(math.degrees(result.angle - result.predicted)) < 2.0


def test_a_plate_pressed_into_cohesive_sand_bears_prandtls_strip_pressure():
    """The plate sinkage test (a strip plate 8 cm wide, 2 cm cells, c = 5 kPa, phi = atan 0.434): past the first
    centimetre the pressure under the plate stands at the strip footing's bearing capacity (Prandtl's c N_c with
    Terzaghi's depth and weight terms, ~98 kPa here) within 25 % (the soil's flow is non-associated, which carries
    less than Prandtl's associated solution; the grid's node planes make the pressure ripple as the face crosses
    them), far above the overburden at that depth (0.5 kPa)."""
    from terrasim.particles.soil_tests import plate_sinkage_test, strip_bearing_capacity

    sand = SandMaterial(cohesion=5.0e3)
    plate = plate_sinkage_test(sand, plate_width=0.08, cell_size=0.02, sinkage=0.03, speed=0.2)
    past = plate.sinkage > 0.01
    bearing = strip_bearing_capacity(sand, 0.08, float(plate.sinkage[past].mean()))
    assert plate.pressure[past].mean() == pytest.approx(bearing, rel=0.25)
    assert plate.pressure[past].min() > 20.0 * sand.density * 9.81 * 0.03


def test_bekkers_law_is_recovered_from_plates_that_follow_it():
    """``fit_bekker`` on plates whose pressure is Bekker's law exactly (Table 1's front soil, b 5 and 10 cm) gives
    k_c, k_phi and n back, with errors of nothing; one plate width cannot part k_c from k_phi (an InputError)."""
    import types

    from terrasim.errors import InputError
    from terrasim.particles.soil_tests import fit_bekker

    k_c, k_phi, n = 1.1015e5, 1.2631e6, 0.554  # SI, the front soil
    z = np.linspace(0.002, 0.04, 12)
    plates = [types.SimpleNamespace(width=b, sinkage=z, pressure=(k_c / b + k_phi) * z ** n) for b in (0.05, 0.1)]
    fit = fit_bekker(plates)
    assert (fit.k_c, fit.k_phi, fit.n) == (pytest.approx(k_c, rel=1e-9), pytest.approx(k_phi, rel=1e-9),
                                           pytest.approx(n, rel=1e-9))
    assert fit.rms_log_residual < 1e-12 and fit.k_c_error < 1e-6 * k_c
    with pytest.raises(InputError, match="at least two widths"):
        fit_bekker(plates[:1])
