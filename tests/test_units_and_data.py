"""Units at the edge and the shipped data files (Tables 1 and 2): conversions, round trips, validation errors."""

from __future__ import annotations

import numpy as np
import pytest

from terrasim import units
from terrasim.analytic import laws
from terrasim.errors import InputError
from terrasim.scene import load_soil, load_vehicle, read_toml, validate
from terrasim.scene.library import scenes_folder, soil_file
from terrasim.scene.schema import SoilFile, VehicleFile


def test_table1_constant_round_trips_through_si():
    """k_c = 85.9 N cm^-(n+1) -> SI -> paper returns 85.9 (1e-12), and its SI value is 85.9 * 100^1.554."""
    n = 0.554
    si = units.modulus_to_si(85.9, n + 1.0)
    np.testing.assert_allclose(si, 85.9 * 100.0**1.554, rtol=1e-14)
    np.testing.assert_allclose(units.modulus_to_paper(si, n + 1.0), 85.9, rtol=1e-12)
    c0 = units.slip_sinkage_coefficient_to_si(3.58e-3, 0.773, 1.446)
    np.testing.assert_allclose(units.slip_sinkage_coefficient_to_paper(c0, 0.773, 1.446), 3.58e-3, rtol=1e-12)
    for there, back, value in [
        (units.cm_to_m, units.m_to_cm, 15.0),
        (units.kn_to_n, units.n_to_kn, 5.88),
        (units.kpa_to_pa, units.pa_to_kpa, 1.0),
        (units.per_cm_to_per_m, units.per_m_to_per_cm, 2.66),
    ]:
        np.testing.assert_allclose(back(there(value)), value, rtol=1e-14)


def test_si_laws_give_the_paper_units_answer(front_soil):
    """Same physics in both unit systems: p(1 cm) in N cm^-2 from Table 1 equals the SI law at 0.01 m (/1e4 Pa).

    And the slip sinkage s_s = c0 p^c1 j^c2 with p = 250 kPa, j = 1.7 cm, in cm, equals the SI law's metres * 100.
    """
    width_cm = 10.0
    k_paper = 85.9 / width_cm + 9.85  # N cm^-(n+2)
    pressure_paper = k_paper * 1.0**0.554  # N cm^-2 at z = 1 cm
    pressure_si = laws.pressure_loading(0.01, front_soil.loading_modulus(0.10), front_soil.n)
    np.testing.assert_allclose(pressure_si / units.PASCAL_PER_N_PER_CM2, pressure_paper, rtol=1e-12)
    sinkage_cm = 3.58e-3 * 250.0**0.773 * 1.7**1.446
    sinkage_m = laws.slip_sinkage(250e3, 0.017, front_soil.slip_sinkage_coefficient, 0.773, 1.446)
    np.testing.assert_allclose(sinkage_m * 100.0, sinkage_cm, rtol=1e-12)


def test_table2_vehicle_in_si(paper_vehicle):
    """Table 2 in SI: W 5880 N, R 0.15 m, B 0.10 m, D 0.5 m, hg 0.2 m, L 0.5 m, H 0.35 m, V 0.0707 m/s."""
    v = paper_vehicle
    np.testing.assert_allclose(
        [v.weight, v.front_wheel.radius, v.rear_wheel.width, v.wheelbase, v.cg_height, v.pull_offset, v.pull_height,
         v.speed], [5880.0, 0.15, 0.10, 0.5, 0.2, 0.5, 0.35, 0.0707], rtol=1e-12)
    np.testing.assert_allclose(v.line_pressure, 14.7e3, rtol=1e-12)  # "line pressure 14.7 kN m^-1"


def test_both_table1_columns_load():
    """Front (loose) and rear (compacted) soils load under their names and aliases, and differ as Table 1 does."""
    loose, compacted = load_soil("muro1997-loose"), load_soil("muro1997-compacted")
    assert load_soil("front") == loose and load_soil("rear") == compacted
    assert compacted.n == 0.551 and loose.n == 0.554
    assert compacted.shear_rate == pytest.approx(268.0)


def _soil_data():
    return read_toml(scenes_folder() / "soils" / "muro1997-loose.toml")


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d["loading"].pop("n"), "loading.n"),
        (lambda d: d["loading"].update(n=-0.5), "loading.n"),
        (lambda d: d["loading"].update(n=0.0), "loading.n"),
        (lambda d: d["shear"].update(m_f="0.434"), "shear.m_f"),
        (lambda d: d["shear"].update(friction_angle=23.5), "shear.friction_angle"),
        (lambda d: d.update(units="imperial"), "units"),
        (lambda d: d.pop("units"), "units"),
    ],
)
def test_bad_soil_file_names_the_field(mutate, field):
    """A missing, unknown, mistyped or out-of-range key is an error naming it, its value and what is accepted."""
    data = _soil_data()
    mutate(data)
    with pytest.raises(InputError) as error:
        validate(SoilFile, data, source="muro1997-loose.toml", prefix="soil").to_soil()
    assert f"soil.{field}" in str(error.value)
    assert "accepted" in str(error.value) or ":" in str(error.value)


def test_broken_toml_and_missing_file_are_input_errors(tmp_path):
    broken = tmp_path / "broken.toml"
    broken.write_text("name = \n")
    with pytest.raises(InputError, match="valid TOML"):
        read_toml(broken)
    with pytest.raises(InputError, match="existing TOML file"):
        read_toml(tmp_path / "absent.toml")


def test_unknown_soil_name_lists_the_library():
    with pytest.raises(InputError) as error:
        load_soil("beach")
    assert "muro1997-loose" in str(error.value) and "front" in str(error.value)


def test_vehicle_file_rejects_out_of_range_eccentricity():
    data = read_toml(scenes_folder() / "vehicles" / "muro1997.toml")
    data["eccentricity"] = 0.5
    with pytest.raises(InputError, match="eccentricity"):
        validate(VehicleFile, data, source="muro1997.toml", prefix="vehicle")


def test_physics_dataclasses_validate_too(front_soil):
    """Soil and Wheel check their own ranges: n <= 0 or a zero width never reach a solver."""
    from terrasim.analytic import Wheel

    with pytest.raises(InputError, match=r"\.n = "):
        front_soil.replace(n=0.0)
    with pytest.raises(InputError, match="wheel.width"):
        Wheel(radius=0.15, width=0.0)
    assert soil_file("front").source.startswith("T. Muro")
    assert load_vehicle().wheels_per_axle == 2
