"""Chrono SCM's soil law beside Muro's (issue 12): closed forms of the plate, the shear and the patch b; the law on
every backend; grid against the analytic wheel under SCM; the rig; SCM parameter files and their bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from terrasim.analytic import laws, solve_wheel
from terrasim.analytic.scm import PRESETS, ScmSoil, hull_bekker_width, plate_path, rectangle_bekker_width
from terrasim.cli import main
from terrasim.errors import InputError
from terrasim.kernels import flat_patch_wheel, get_backend

from .conftest import float_tolerance
from .pointwise import pointwise

K, R_DAMPING = 5e8, 3e4  # the comparison's elastic stiffness [Pa/m] and damping [Pa s/m]


@pytest.fixture(scope="module")
def scm_front(front_soil):
    """Table 1's front soil under SCM (its loading and shear constants; K, R as the issue asks)."""
    return ScmSoil.from_muro(front_soil, K, R_DAMPING).to_soil()


# --- closed forms -----------------------------------------------------------------------------------------------------
def _plate_closed_form(kc, kphi, n, elastic, b, path):
    """SCM's node by hand (S1-S2): elastic trial K (z - z_p); above the yield pressure, Bekker, which moves z_p."""
    plastic, yield_pressure, pressures = 0.0, 0.0, []
    for z in path:
        trial = elastic * (z - plastic)
        if trial > yield_pressure:
            bekker = (kc / b + kphi) * z ** n
            trial = bekker
            yield_pressure, plastic = bekker, z - bekker / elastic
        pressures.append(max(trial, 0.0))
    return np.array(pressures)


# press to 20 mm, unload to 19.9 mm (0.1 mm, past the elastic rebound), reload to 20 mm and on to 30 mm
PLATE_PATH = np.concatenate([np.linspace(1e-4, 0.02, 40), np.linspace(0.02, 0.0199, 21)[1:],
                             np.linspace(0.0199, 0.02, 21)[1:], np.linspace(0.0201, 0.03, 20)])


def test_plate_follows_bekker_then_elastic_unloading_and_reloading(scm_front):
    b = 0.1
    expected = _plate_closed_form(scm_front.k_c, scm_front.k_phi, scm_front.n, K, b, PLATE_PATH)
    pressures, plastic = plate_path(scm_front, b, PLATE_PATH)
    np.testing.assert_allclose(pressures, expected, rtol=1e-12, atol=1e-6)
    # loading: Bekker's curve on virgin soil
    bekker = (scm_front.k_c / b + scm_front.k_phi) * PLATE_PATH[:40] ** scm_front.n
    np.testing.assert_allclose(pressures[:40], bekker, rtol=1e-12)
    # unloading at slope K until the contact opens (the rebound sigma_y / K is ~0.23 mm here: 0.1 mm stays in touch)
    unloading = pressures[40:60]
    np.testing.assert_allclose(-np.diff(np.concatenate([[pressures[39]], unloading])) / 5e-6, K, rtol=1e-6)
    # reloading along K back to the yield pressure, then Bekker again; the plastic sinkage moves only when yielding
    np.testing.assert_allclose(pressures[79], pressures[39], rtol=1e-9)
    assert np.all(np.diff(plastic[40:80]) == 0.0) and np.all(np.diff(plastic[80:]) > 0.0)


def test_the_kernel_pressure_law_is_the_plate_on_every_backend(backend, scm_front):
    b = 0.1
    memory = np.maximum.accumulate(np.concatenate([[0.0], PLATE_PATH[:-1]]))
    got = pointwise(backend, "pressure", PLATE_PATH, memory, np.full_like(PLATE_PATH, scm_front.loading_modulus(b)),
                    np.full_like(PLATE_PATH, scm_front.n), np.full_like(PLATE_PATH, K),
                    np.full_like(PLATE_PATH, 1.0))
    expected = _plate_closed_form(scm_front.k_c, scm_front.k_phi, scm_front.n, K, b, PLATE_PATH)
    # float32: the unloading pressure is K times a difference of sinkages (~1e-7 m of rounding -> ~50 Pa)
    np.testing.assert_allclose(got, expected, rtol=50 * float_tolerance(backend), atol=100.0)


def test_janosi_shear_approaches_mohr_coulomb_over_j(backend):
    """tau = tau_max (1 - exp(-j/J)): 1 - 1/e of the limit at j = J, within 1 % of it by 4.7 J; the limit is
    c + sigma tan(phi)."""
    J, cohesion, phi, sigma = 0.01, 800.0, math.radians(30.0), 5e4
    strength = float(laws.shear_strength(sigma, cohesion, math.tan(phi)))
    assert strength == pytest.approx(cohesion + sigma * math.tan(phi))
    j = np.array([0.0, J, 2 * J, 4.7 * J, 20 * J])
    tau = pointwise(backend, "shear_stress_scm", j, j, np.full_like(j, strength), np.full_like(j, 1.0 / J))
    tolerance = float_tolerance(backend)
    np.testing.assert_allclose(tau / strength, 1.0 - np.exp(-j / J), rtol=tolerance, atol=tolerance)
    assert tau[3] / strength > 0.99 and tau[4] / strength == pytest.approx(1.0, abs=1e-6)


def test_scm_shear_opposes_the_reversed_sliding_at_once():
    """Behind a braked wheel's peak the sliding reverses: SCM's stress turns at once (magnitude from the whole path
    2 j_p - j), where Muro's unloads linearly through the untraction state."""
    strength, rate, peak = 1e4, 100.0, 0.01
    just_after = np.array([peak - 1e-6])
    scm = laws.shear_stress_scm(just_after, peak, strength, rate)
    muro = laws.shear_stress(just_after, peak, strength, rate)
    assert scm[0] == pytest.approx(-strength * (1 - math.exp(-rate * (peak + 1e-6))), rel=1e-9)
    assert muro[0] > 0.0  # still positive: untraction


def test_patch_b_of_a_rectangle_is_two_area_over_perimeter():
    for length, width in ((0.08, 0.1), (0.3, 0.05), (0.1, 0.1)):
        corners = np.array([[0, 0], [length, 0], [length, width], [0, width]])
        inside = np.random.default_rng(0).uniform([0, 0], [length, width], (50, 2))  # interior points change nothing
        expected = 2.0 * (length * width) / (2.0 * (length + width))
        assert hull_bekker_width(np.vstack([corners, inside])) == pytest.approx(expected, rel=1e-12)
        assert rectangle_bekker_width(length, width) == pytest.approx(expected, rel=1e-12)
    assert hull_bekker_width([[0, 0], [1, 0]]) == 0.0  # no area: no patch


def test_grid_patch_b_is_the_fixed_point_of_its_own_contact(paper_wheel, scm_front):
    grid = flat_patch_wheel(get_backend("warp"), scm_front, paper_wheel, 0.005, bekker_width="patch")
    solution = grid.solve(np.full(3, 1470.0), np.array([0.0, 0.2, -0.2]))
    assert np.all(solution.status == "ok")
    length = paper_wheel.radius * (np.sin(solution.entry_angle) + np.sin(solution.exit_angle))
    np.testing.assert_allclose(solution.bekker_width, rectangle_bekker_width(length, paper_wheel.width), rtol=2e-4)
    # a smaller b stiffens the soil (k_c / b grows): the patch wheel sinks less than the fixed-b one
    fixed = flat_patch_wheel(get_backend("warp"), scm_front, paper_wheel, 0.005).solve(np.full(3, 1470.0),
                                                                                     np.array([0.0, 0.2, -0.2]))
    assert np.all(solution.bekker_width < paper_wheel.width) and np.all(solution.sinkage < fixed.sinkage)


def test_a_plate_pressed_again_to_the_same_load_adds_no_plastic_sinkage(backend, scm_front):
    """Load a plate to p, unload it, load it to p again: the reloading runs along K from the plastic sinkage and
    meets p exactly at the first pass's sinkage, so the memory (and the plastic sinkage) stay put; only a larger
    load yields further. The kernel's law on every backend, against the closed form."""
    b, target = 0.1, 8e4  # Pa
    modulus = scm_front.loading_modulus(b)
    first = (target / modulus) ** (1.0 / scm_front.n)  # Bekker's sinkage at p
    plastic = first - target / K
    reload = np.linspace(plastic, first + 2e-4, 401)
    constants = [np.full_like(reload, v) for v in (modulus, scm_front.n, K, 1.0)]
    got = pointwise(backend, "pressure", reload, np.full_like(reload, first), *constants)
    expected = _plate_closed_form(scm_front.k_c, scm_front.k_phi, scm_front.n, K, b,
                                  np.concatenate([[first, plastic], reload]))[2:]
    np.testing.assert_allclose(got, expected, rtol=50 * float_tolerance(backend), atol=100.0)
    below = reload <= first
    assert np.all(got[below] <= target * (1 + 1e-5))  # never above p before the first sinkage: nothing yields
    reached = reload[np.argmax(got >= target * (1 - 1e-4))]
    assert reached == pytest.approx(first, abs=2e-6)  # p is met again at the first pass's sinkage
    _, plastic_path = plate_path(scm_front, b, [first, plastic, first])
    assert plastic_path[2] == pytest.approx(plastic_path[0], rel=1e-12)


def test_a_second_wheel_pass_sinks_less_than_the_first(paper_wheel, scm_front):
    """A wheel is not a plate: on its own flat rut only the bottom of the rim reaches the yield pressure, so a
    second pass at the same load compacts further (multi-pass sinkage), but by less than the first pass."""
    backend = get_backend("warp")
    soil = scm_front.replace(damping=0.0)
    grid = flat_patch_wheel(backend, soil, paper_wheel, paper_wheel.radius / 20)
    first = grid.solve(1470.0, 0.0)
    after_first = grid.leave_rut(first)
    again = flat_patch_wheel(backend, soil, paper_wheel, paper_wheel.radius / 20)
    again.state = after_first
    second = again.solve(1470.0, 0.0)
    after_second = again.leave_rut(second, state=after_first)
    memory_first = float(backend.to_numpy(after_first.sinkage_max).max())
    memory_second = float(backend.to_numpy(after_second.sinkage_max).max())
    assert memory_first == pytest.approx(float(first.sinkage_static), rel=1e-4)
    assert 0.0 < memory_second - memory_first < memory_first


# --- the wheel under SCM: grid against analytic, every backend ---------------------------------------------------------
SLIPS = np.array([0.0, 0.1, 0.2, 0.3, -0.1, -0.2])


@pytest.fixture(scope="module")
def scm_analytic(paper_wheel, scm_front):
    solution = solve_wheel(scm_front, paper_wheel, np.full(SLIPS.shape, 1470.0), SLIPS)
    assert np.all(solution.status == "ok")
    return solution


def test_grid_scm_wheel_matches_the_analytic_scm_wheel(backend, paper_wheel, scm_front, scm_analytic):
    """At R/20: sinkage, torque and effective force within 1 % of each quantity's range (measured: <= 0.4 %);
    the same tolerance as Muro's law at this resolution."""
    grid = flat_patch_wheel(backend, scm_front, paper_wheel, paper_wheel.radius / 20)
    solution = grid.solve(np.full(SLIPS.shape, 1470.0), SLIPS)
    assert np.all(solution.status == "ok")
    for name in ("sinkage", "torque", "effective_force"):
        reference = getattr(scm_analytic, name)
        error = np.max(np.abs(getattr(solution, name) - reference)) / np.max(np.abs(reference))
        assert error < 0.01, (name, error)


def test_scm_and_muro_differ_where_their_laws_do(paper_wheel, front_soil, scm_front):
    """Same loading and shear constants: SCM rebounds elastically by u = sigma_y / K (Muro's unloading curve by
    (sigma_y / k_u)^(1/n_u), here ~15 times less), and without slip sinkage a driven SCM wheel sinks less; the
    damping adds to the pressure."""
    load, slips = np.full(2, 1470.0), np.array([0.0, 0.2])
    muro = solve_wheel(front_soil, paper_wheel, load, slips)
    scm = solve_wheel(scm_front, paper_wheel, load, slips)
    np.testing.assert_allclose(scm.recovery, scm.pressure_max / K, rtol=1e-12)
    assert np.all(scm.recovery > 5 * muro.recovery)
    assert scm.sinkage[1] < muro.sinkage[1]
    undamped = solve_wheel(scm_front.replace(damping=0.0), paper_wheel, load, slips)
    assert np.all(scm.sinkage < undamped.sinkage)  # the damped soil carries more: the wheel sinks less


def test_the_rig_reaches_the_steady_wheel(paper_wheel, scm_front):
    """Driven along fresh soil at constant slip, the wheel settles (after the first contact length) where the
    steady-rolling solve puts it: same sinkage, pull and torque."""
    from terrasim.simulation.wheel_rig import run_wheel_rig

    backend = get_backend("warp")
    slips = np.array([0.0, 0.2])
    result = run_wheel_rig(backend, scm_front, paper_wheel, 1470.0, slips, 0.01, distance=0.1)
    steady = flat_patch_wheel(backend, scm_front, paper_wheel, 0.01).solve(np.full(2, 1470.0), slips)
    assert list(result.steady["status"]) == ["ok", "ok"] and result.steps == 11
    for name in ("sinkage", "effective_force", "torque"):
        np.testing.assert_allclose(result.steady[f"{name}_mean"], getattr(steady, name), rtol=1e-3, atol=0.05)
    rut = -result.final_height[:, result.final_height.shape[1] // 2, :].min(axis=1)
    np.testing.assert_allclose(rut, steady.sinkage - steady.recovery, rtol=0.02)  # the rut depth s - u


# --- files, commands, bad input -------------------------------------------------------------------------------------------
def test_shipped_scm_presets_load_under_scm_names():
    from terrasim.scene import load_soil

    for name, preset in PRESETS.items():
        soil = load_soil(name)
        assert soil == preset.to_soil() and soil.law == "scm"
        assert soil.k_phi_unload == preset.elastic_K and soil.n_unload == 1.0 and soil.slip_sinkage_coefficient == 0
        assert soil.friction == pytest.approx(math.tan(math.radians(preset.Mohr_friction)))
        assert soil.shear_rate == pytest.approx(1.0 / preset.Janosi_shear)


def test_wheel_command_under_scm_writes_the_same_columns(tmp_path):
    import pandas as pd

    common = ["wheel", "--model", "grid", "--cell-size", "0.01", "--slip", "0:0.2:0.1", "--skid", "-0.1:0:0.1"]
    assert main([*common, "--out", str(tmp_path / "muro")]) == 0
    assert main([*common, "--soil-law", "muro-rim-scm", "--bekker-b", "patch", "--out", str(tmp_path / "scm")]) == 0
    muro, scm = pd.read_csv(tmp_path / "muro" / "wheel.csv"), pd.read_csv(tmp_path / "scm" / "wheel.csv")
    assert list(scm.columns) == list(muro.columns)
    assert (scm["status"] == "ok").all() and not np.allclose(scm["sinkage_m"], muro["sinkage_m"])


def test_rig_command_reports_the_steady_state(tmp_path):
    import json

    out = tmp_path / "rig"
    assert main(["rig", "--soil", "scm-default", "--soil-law", "muro-rim-scm", "--slip", "0,0.2", "--cell-size",
                 "0.01", "--distance", "0.06", "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["law"] == "muro-rim-scm" and summary["steps"] == 7 and summary["seconds_per_step"] > 0
    assert [row["status"] for row in summary["steady"]] == ["ok", "ok"]
    assert (out / "rig.png").stat().st_size > 0


SCM_GOOD = dict(Bekker_Kphi=2e6, Bekker_Kc=0.0, Bekker_n=1.1, Mohr_cohesion=0.0, Mohr_friction=30.0,
                Janosi_shear=0.01, elastic_K=2e8, damping_R=3e4)


@pytest.mark.parametrize("field,value,expected", [
    ("elastic_K", 1e6, "> Bekker_Kphi"),
    ("damping_R", -1.0, "damping_R"),
    ("Mohr_friction", 0.0, "Mohr_friction"),
    ("Mohr_friction", 90.0, "Mohr_friction"),
    ("Janosi_shear", 0.0, "Janosi_shear"),
])
def test_bad_scm_parameters_are_refused_naming_the_field(field, value, expected):
    with pytest.raises(InputError, match=expected) as error:
        ScmSoil(name="bad", **{**SCM_GOOD, field: value})
    assert field in str(error.value)


@pytest.mark.parametrize("field,value,expected", [
    ("elastic_K", "1e6", "scm = '{...}': accepted elastic_K > Bekker_Kphi = 2e+06 Pa/m"),
    ("Mohr_friction", "95.0", "Mohr_friction"),
    ("damping_R", "-3e4", "damping_R"),
])
def test_bad_scm_soil_files_exit_2_naming_the_field(tmp_path, capsys, field, value, expected):
    lines = ['name = "bad-scm"', 'units = "SI"', 'law = "scm"', "", "[scm]"]
    lines += [f"{k} = {value if k == field else v}" for k, v in SCM_GOOD.items()]
    path = tmp_path / "bad.toml"
    path.write_text("\n".join(lines) + "\n")
    assert main(["wheel", "--soil", str(path), "--slip", "0:0.1:0.1", "--skid", "-0.1:0:0.1",
                 "--out", str(tmp_path / "out")]) == 2
    assert expected in capsys.readouterr().err


def test_bekker_b_must_be_fixed_or_patch(capsys, tmp_path, paper_wheel, scm_front):
    with pytest.raises(InputError, match="fixed, patch"):
        flat_patch_wheel(get_backend("numpy"), scm_front, paper_wheel, 0.01, bekker_width="hull")
    with pytest.raises(SystemExit) as exit_code:  # argparse's choices: exit 2 with the accepted values
        main(["wheel", "--bekker-b", "hull", "--out", str(tmp_path)])
    assert exit_code.value.code == 2 and "invalid choice" in capsys.readouterr().err
    assert main(["wheel", "--soil-law", "muro-rim-scm", "--bekker-b", "patch", "--out", str(tmp_path)]) == 2  # analytic


def test_an_scm_soil_has_no_muro_reading(capsys, tmp_path):
    assert main(["wheel", "--soil", "scm-soft", "--soil-law", "muro", "--out", str(tmp_path)]) == 2
    assert "muro-rim-scm or auto" in capsys.readouterr().err


def test_the_shipped_scm_front_soil_is_table_1_under_scm(front_soil, scm_front):
    from terrasim.scene import load_soil

    shipped = load_soil("front-scm")
    for name in ("k_c", "k_phi", "n", "cohesion", "friction", "shear_rate", "k_phi_unload", "n_unload", "damping"):
        assert getattr(shipped, name) == pytest.approx(getattr(scm_front, name), rel=1e-12), name


def test_one_scene_under_both_laws(tmp_path):
    """The paper's 4WD traverse on Table 1's front soil and on the same soil under SCM: both run; SCM's elastic
    rebound sigma/K (~0.5 mm) exceeds Muro's unloading-curve rebound (~0.03 mm) under the front wheel."""
    import pandas as pd

    from terrasim.simulation.run import run_scene

    results = {}
    for name, soil in (("muro", "muro1997-loose"), ("scm", "muro1997-loose-scm")):
        summary = run_scene("muro1997-4wd", tmp_path / name, overrides=[f"terrain.soil={soil}", "run.distance=0.05",
                                                                        "drive.soil_mode=paper"],
                            backend_name="warp", show_progress=False)
        assert summary["complete"], summary
        results[name] = pd.read_parquet(tmp_path / name / "timeseries.parquet").iloc[-1]
    assert results["scm"]["recovery_front_m"] > 5 * results["muro"]["recovery_front_m"]
    assert np.isfinite(results["scm"]["effective_effort_N"]) and np.isfinite(results["muro"]["effective_effort_N"])


def test_rig_under_scm_runs_scms_own_contact_time_stepped(tmp_path, capsys):
    """``--soil-law scm`` (and an SCM soil under ``auto``) is the time-stepped rig of SCM's own contact: its files,
    a step a millisecond, the load carried; a steady wheel cannot take it (exit 2 naming the rig)."""
    import json

    import pandas as pd

    for name, arguments in (("front", ["--soil-law", "scm"]), ("default", ["--soil", "scm-default"])):
        out = tmp_path / name
        assert main(["rig", *arguments, "--slip", "0,0.2", "--cell-size", "0.01", "--distance", "0.07",
                     "--out", str(out), "--quiet"]) == 0
        summary = json.loads((out / "summary.json").read_text())
        assert summary["law"] == "scm" and summary["time_step_s"] == 1e-3 and summary["steps"] == 990
        steady = pd.read_csv(out / "steady.csv")
        assert np.allclose(steady["vertical_force_N"], 1470.0, rtol=5e-3)
        assert (out / "rig.png").stat().st_size > 0
    assert main(["wheel", "--soil-law", "scm", "--out", str(tmp_path / "w")]) == 2
    assert "terrasim rig --soil-law scm" in capsys.readouterr().err
    assert main(["rig", "--soil-law", "scm", "--time-step", "0.05", "--out", str(tmp_path / "dt")]) == 2
    assert "--time-step" in capsys.readouterr().err
