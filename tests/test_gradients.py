"""Gradients (issue 10): the grid wheel's tape + implicit-function theorem, the analytic wheel's and the vehicle's
sensitivities, each against central finite differences of the same physics; then what is built on them,
``terrasim optimise`` and ``terrasim identify``.

Tolerances: 1e-3 relative to the largest finite difference of an output over the batch (the acceptance figure). The
grid tape runs in Warp's float32; its reference is the float64 NumPy mirror of the same kernel source on the same
grid (float32 finite differences are ~1e-2 noisy: the solve's own rounding divided by a small step), and a looser
check against float32 differences of the Warp backend itself shows the tape differentiates that backend's function.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from terrasim.analytic import solve_towed_wheel
from terrasim.analytic.sensitivity import SOIL_PARAMETERS, wheel_sensitivities
from terrasim.cli import main
from terrasim.errors import InputError
from terrasim.kernels import flat_patch_wheel, get_backend
from terrasim.kernels.gradients import grid_wheel_sensitivities

RELATIVE = 1e-3
LOADS = np.array([1470.0, 1470.0, 1000.0, 2000.0])
SLIPS = np.array([0.2, -0.2, 0.1, 0.0])  # driving, braking, light, pure rolling
CELL_FRACTION = 15  # R / 15 = 1 cm: the gradient identities do not depend on the resolution
GRID_OUTPUTS = ("sinkage", "torque", "effective_force", "recovery", "compaction_resistance")


def _relative_error(derivative, reference) -> float:
    scale = float(np.max(np.abs(reference)))
    return float(np.max(np.abs(np.asarray(derivative) - reference))) / scale if scale > 0 else 0.0


def _agrees_in_elasticity(derivative, reference, value, outputs, relative, floor) -> bool:
    """Compare p d(out)/dp (the change of an output per relative change of the input) within ``relative`` of the
    largest over the batch, or within ``floor`` of the output's size: a towed wheel's skid hardly moves with the
    shear constants (with c = 0, tau scales with m_f and Q = 0 does not move at all), and 'zero' is then all the
    differences can tell."""
    scaled, scaled_reference = np.asarray(derivative) * np.abs(value), np.asarray(reference) * np.abs(value)
    gap = float(np.max(np.abs(scaled - scaled_reference)))
    return gap <= relative * float(np.max(np.abs(scaled_reference))) + floor * float(np.max(np.abs(outputs)))


def _value_of(name, soil, wheel, loads, slips):
    return {"load": loads, "slip": slips, "radius": wheel.radius, "width": wheel.width}.get(name) \
        if name in ("load", "slip", "radius", "width") else getattr(soil, name)


def _changed(name, value, soil, wheel, loads, slips):
    if name == "load":
        return soil, wheel, value, slips
    if name == "slip":
        return soil, wheel, loads, value
    if name in ("radius", "width"):
        return soil, dataclasses.replace(wheel, **{name: float(value)}), loads, slips
    return soil.replace(**{name: float(value)}), wheel, loads, slips


def _central(evaluate, name, soil, wheel, loads, slips, relative_step, floor):
    value = _value_of(name, soil, wheel, loads, slips)
    step = np.maximum(relative_step * np.abs(value), floor)
    if name not in ("load", "slip"):
        step = float(np.max(step))
    above = evaluate(*_changed(name, value + step, soil, wheel, loads, slips))
    try:
        below = evaluate(*_changed(name, value - step, soil, wheel, loads, slips))
    except InputError:  # at the edge of the input's domain (a damping of 0): one-sided
        return above, evaluate(soil, wheel, loads, slips), step
    return above, below, 2.0 * step


# --- the grid wheel: tape + implicit-function theorem ---------------------------------------------------------------
GRID_PARAMETERS = ("load", "slip", "radius", "width", *SOIL_PARAMETERS)


@pytest.fixture(scope="module")
def grid_case(paper_wheel, front_soil):
    soil = front_soil.replace(cohesion=200.0)  # c > 0: a central difference in c exists (c = 0 is the domain's edge)
    cell = paper_wheel.radius / CELL_FRACTION
    solution = flat_patch_wheel(get_backend("warp"), soil, paper_wheel, cell).solve(LOADS, SLIPS)
    assert np.all(solution.status == "ok")
    return soil, cell, solution, grid_wheel_sensitivities(solution, GRID_PARAMETERS, GRID_OUTPUTS)


@pytest.mark.parametrize("name", GRID_PARAMETERS)
def test_grid_tape_matches_float64_differences_of_the_same_kernels(grid_case, paper_wheel, name):
    soil, cell, _, sensitivities = grid_case
    numpy_backend = get_backend("numpy")

    def evaluate(s, w, q, i):  # the same grid: the cell size stays that of the original wheel
        return flat_patch_wheel(numpy_backend, s, w, cell).solve(q, i)

    # absolute steps where the value may be 0 (a damping of 0 Pa s/m: one-sided, 1 Pa s/m)
    floor = {"slip": 1e-6, "cohesion": 1e-6, "damping": 1.0}.get(name, 1e-12)
    above, below, span = _central(evaluate, name, soil, paper_wheel, LOADS, SLIPS, 1e-6, floor)
    moved = False
    for out in GRID_OUTPUTS:
        reference = (getattr(above, out) - getattr(below, out)) / span
        moved |= bool(np.any(reference != 0.0))
        assert _relative_error(sensitivities[out][name], reference) < RELATIVE, (out, name)
    assert moved, f"the differences in {name} moved no output: the check would be empty"


@pytest.mark.parametrize("name", ["load", "slip", "k_phi", "n", "friction", "width"])
def test_grid_tape_differentiates_the_warp_backend_itself(grid_case, paper_wheel, name):
    """Float32 differences of the Warp solve with a step large enough to rise above its rounding (1 %): they agree
    with the tape to their own accuracy (truncation ~1e-4, rounding ~1e-3 of the outputs), 3e-2. Slip steps by 2e-3 only:
    at i = 0 the driving and braking shear states meet, and a wider step straddles the change."""
    soil, cell, _, sensitivities = grid_case
    warp_backend = get_backend("warp")
    above, below, span = _central(lambda s, w, q, i: flat_patch_wheel(warp_backend, s, w, cell).solve(q, i),
                                  name, soil, paper_wheel, LOADS, SLIPS, 1e-2, 2e-3 if name == "slip" else 0.0)
    for out in ("sinkage", "torque", "effective_force"):
        reference = (getattr(above, out) - getattr(below, out)) / span
        assert _relative_error(sensitivities[out][name], reference) < 3e-2, (out, name)


def test_towed_grid_wheel_gradient_includes_the_moving_skid(paper_wheel, front_soil):
    """A towed wheel's skid solves Q = 0 and moves with the soil: d(skid)/dp by the implicit-function theorem
    matches differences of the towed solve itself."""
    cell = paper_wheel.radius / CELL_FRACTION
    loads = np.array([1000.0, 1470.0])
    towed = flat_patch_wheel(get_backend("warp"), front_soil, paper_wheel, cell).solve_towed(loads)
    names = ("load", "k_phi", "friction")
    sens = grid_wheel_sensitivities(towed, names, ("sinkage", "effective_force"), towed=True)
    numpy_backend = get_backend("numpy")
    for name in names:
        above, below, span = _central(lambda s, w, q, i: flat_patch_wheel(numpy_backend, s, w, cell).solve_towed(q),
                                      name, front_soil, paper_wheel, loads, None, 1e-5, 1e-12)
        for out in ("slip", "sinkage", "effective_force"):
            reference = (getattr(above, out) - getattr(below, out)) / span
            value = _value_of(name, front_soil, paper_wheel, loads, None)
            # float32 tape: a floor of 1e-5 of the output (a 1 % change of the input moving it by 1e-7)
            assert _agrees_in_elasticity(sens[out][name], reference, value, getattr(towed, out), 5e-3, 1e-5), \
                (out, name, sens[out][name], reference)


def test_grid_gradients_refuse_what_they_cannot_differentiate(paper_wheel, front_soil):
    from terrasim.errors import InputError

    solution = flat_patch_wheel(get_backend("numpy"), front_soil, paper_wheel, 0.01).solve(LOADS[:1], SLIPS[:1])
    with pytest.raises(InputError, match="warp"):
        grid_wheel_sensitivities(solution, ("k_phi",), ("torque",))


# --- the analytic wheel: towed by the implicit-function theorem -----------------------------------------------------
@pytest.mark.parametrize("name", ["load", "width", "k_c", "k_phi", "n", "friction", "shear_rate", "cohesion"])
def test_analytic_towed_sensitivities_match_differences_of_the_towed_solve(paper_wheel, front_soil, name):
    loads = np.array([800.0, 1470.0, 2500.0])
    slips = solve_towed_wheel(front_soil, paper_wheel, loads).slip
    sens = wheel_sensitivities(front_soil, paper_wheel, loads, slips, (name,), ("slip", "sinkage", "effective_force"),
                               towed=True)
    floor = 1e-3 if name == "cohesion" else 1e-12
    above, below, span = _central(lambda s, w, q, i: solve_towed_wheel(s, w, q), name, front_soil.replace(cohesion=50.0)
                                  if name == "cohesion" else front_soil, paper_wheel, loads, None, 1e-5, floor)
    if name == "cohesion":  # re-take the sensitivities at the soil the differences were taken at
        soil = front_soil.replace(cohesion=50.0)
        slips = solve_towed_wheel(soil, paper_wheel, loads).slip
        sens = wheel_sensitivities(soil, paper_wheel, loads, slips, (name,), ("slip", "sinkage", "effective_force"),
                                   towed=True)
    value = _value_of(name, front_soil, paper_wheel, loads, None) if name != "cohesion" else 50.0
    towed = solve_towed_wheel(front_soil, paper_wheel, loads)
    for out in ("slip", "sinkage", "effective_force"):
        reference = (getattr(above, out) - getattr(below, out)) / span
        assert _agrees_in_elasticity(sens[out][name], reference, value, getattr(towed, out), RELATIVE, 1e-6), \
            (out, name, sens[out][name], reference)


def test_analytic_wheel_sensitivity_signs_are_physical(paper_wheel, front_soil):
    """Heavier load sinks deeper; stiffer soil sinks less; more friction pulls harder; more slip pulls harder
    below the peak (the paper's T(i) rises with i up to ~20 %)."""
    sens = wheel_sensitivities(front_soil, paper_wheel, np.array([1470.0]), np.array([0.1]),
                               ("load", "k_phi", "friction", "slip"), ("sinkage", "effective_force"))
    assert sens["sinkage"]["load"][0] > 0 and sens["sinkage"]["k_phi"][0] < 0
    assert sens["effective_force"]["friction"][0] > 0 and sens["effective_force"]["slip"][0] > 0


# --- the vehicle: implicit-function theorem on the moment balance (eq 9 / 26) ----------------------------------------
VEHICLE_CASES = [("4WD", np.pi / 36, 0.15), ("RWD", np.pi / 36, 0.2), ("FWD", np.pi / 60, 0.15),
                 ("4WB", -np.pi / 36, -0.2), ("FWB", -np.pi / 36, -0.2)]
VEHICLE_PARAMETERS = ("slope", "slip", "eccentricity", "pull_height", "width", "k_phi", "rear.friction")


@pytest.mark.parametrize("layout,slope,slip", VEHICLE_CASES, ids=[c[0] for c in VEHICLE_CASES])
def test_vehicle_sensitivities_match_differences_of_the_equilibrium(paper_vehicle, front_soil, rear_soil, layout,
                                                                    slope, slip):
    from terrasim.vehicle.equilibrium import VehicleSolver
    from terrasim.vehicle.geometry import Layout
    from terrasim.vehicle.sensitivity import vehicle_sensitivities
    from terrasim.vehicle.wheel_model import AnalyticWheelModel

    def solver_for(vehicle=paper_vehicle, front=front_soil, rear=rear_soil):
        return VehicleSolver(vehicle, Layout(layout), AnalyticWheelModel(front, vehicle.front_wheel),
                             AnalyticWheelModel(rear, vehicle.rear_wheel))

    point = {"slope": slope, "slip": slip, "eccentricity": 0.05, "pull_height": 0.35}
    solver = solver_for()
    state = solver.solve(**point)
    assert str(state.status[()]) == "ok"
    outputs = ("effort", "front_load", "total_sinkage", "inclination")
    sens = vehicle_sensitivities(solver, state, VEHICLE_PARAMETERS, outputs)

    def solved(name, sign):
        changed = dict(point)
        if name in point:
            step = 1e-5 * max(abs(point[name]), 0.1)
            changed[name] = point[name] + sign * step
            return solver_for().solve(**changed), step
        if name == "width":
            step = 1e-5 * paper_vehicle.front_wheel.width
            vehicle = dataclasses.replace(
                paper_vehicle, front_wheel=dataclasses.replace(paper_vehicle.front_wheel, width=0.1 + sign * step),
                rear_wheel=dataclasses.replace(paper_vehicle.rear_wheel, width=0.1 + sign * step))
            return solver_for(vehicle=vehicle).solve(**changed), step
        end, _, constant = name.rpartition(".")
        value = getattr(front_soil, constant)
        step = 1e-5 * value
        front = front_soil if end == "rear" else front_soil.replace(**{constant: value + sign * step})
        rear_value = getattr(rear_soil, constant)
        rear = rear_soil if end == "front" else rear_soil.replace(**{constant: rear_value + sign * step * rear_value
                                                                      / value})
        return solver_for(front=front, rear=rear).solve(**changed), step * (rear_value / value if end == "rear" else 1)

    assert paper_vehicle.front_wheel.width == paper_vehicle.rear_wheel.width == 0.1
    for name in VEHICLE_PARAMETERS:
        (above, step), (below, _) = solved(name, +1), solved(name, -1)
        for out in outputs:
            reference = (float(getattr(above, out)) - float(getattr(below, out))) / (2.0 * step)
            derivative = float(np.asarray(sens[out][name]).reshape(-1)[0])
            # an absolute floor: FWD/FWB's undriven rear wheel makes some derivatives zero to rounding
            floor = {"effort": 1e-2, "front_load": 1e-2, "total_sinkage": 1e-7, "inclination": 1e-7}[out]
            assert abs(derivative - reference) <= RELATIVE * abs(reference) + floor, \
                (layout, out, name, derivative, reference)


# --- terrasim optimise ----------------------------------------------------------------------------------------------
def test_optimise_finds_the_grid_search_optimum_with_fewer_equilibria(paper_vehicle, front_soil, rear_soil):
    from terrasim.design.optimise import Problem, grid_search, optimise
    from terrasim.vehicle.geometry import Layout
    from terrasim.vehicle.wheel_model import AnalyticWheelModel

    def problem():
        return Problem(paper_vehicle, lambda v: (AnalyticWheelModel(front_soil, v.front_wheel),
                                                 AnalyticWheelModel(rear_soil, v.rear_wheel)),
                       Layout("4WD"), np.pi / 36, ("eccentricity",), {"eccentricity": (-1 / 6, 1 / 6)},
                       {"eccentricity": 0.0, "pull_height": paper_vehicle.pull_height})

    found, searched = optimise(problem()), grid_search(problem(), step=0.01)
    assert found["converged"], found["message"]
    assert abs(found["design"]["eccentricity"] - searched["eccentricity"]) <= 0.01
    assert found["objective_N"] >= searched["objective_N"] - 1e-6  # at least as good as the best grid point
    assert found["equilibria"] < searched["equilibria"]


def test_optimise_command_writes_its_report(tmp_path):
    out = tmp_path / "opt"
    assert main(["optimise", "muro1997-4wd", "--out", str(out), "--compare-grid", "0.02"]) == 0
    report = json.loads((out / "optimise.json").read_text())
    assert report["converged"] and report["objective"] == "T_Dmax"
    assert abs(report["design"]["eccentricity"] - report["grid_search"]["eccentricity"]) <= 0.02
    assert (out / "optimise.png").stat().st_size > 0 and (out / "history.csv").exists()


def test_optimise_that_does_not_converge_exits_1_with_the_last_iterate(tmp_path, capsys):
    out = tmp_path / "opt"
    assert main(["optimise", "muro1997-4wd", "--out", str(out), "--max-iterations", "1"]) == 1
    report = json.loads((out / "optimise.json").read_text())
    assert not report["converged"] and np.isfinite(report["design"]["eccentricity"])
    assert "did not converge" in capsys.readouterr().err


# --- terrasim identify ----------------------------------------------------------------------------------------------
FITTED = ("k_c", "k_phi", "n", "friction", "shear_rate")


def _perturbed(soil):
    return soil.replace(k_c=soil.k_c * 1.5, k_phi=soil.k_phi * 0.6, n=soil.n * 1.25, friction=soil.friction * 0.8,
                        shear_rate=soil.shear_rate * 1.6)


def test_identify_recovers_table_1_front_constants_from_the_shipped_curves(front_soil):
    """Three widths x three loads x 15 slips, 2 % noise (scenes/curves): every constant within 10 % from a start
    25-60 % off, and within 3 of its own reported standard deviations."""
    from importlib import resources

    from terrasim.design.identify import identify, read_curves

    path = resources.files("terrasim.scenes").joinpath("curves", "muro1997-front-synthetic.csv")
    report = identify(read_curves(path), _perturbed(front_soil), FITTED)
    assert report["converged"], report["reason"]
    for name in FITTED:
        error = report["values"][name] / getattr(front_soil, name) - 1.0
        assert abs(error) < 0.10, (name, error)
        assert abs(error) < 3.0 * report["relative_std"][name] + 0.01, (name, error, report["relative_std"][name])
        assert report["identifiable"][name]
    assert 0.01 < report["rms_residual"] < 0.04  # the fit sits at the noise (2 % of each curve's rms)


def test_identify_names_what_one_wheel_width_cannot_separate(front_soil):
    """At one width k_c and k_phi enter only as k_c/b + k_phi (eq 3): flagged, the modulus recovered, the rest fitted."""
    from terrasim.design.identify import check_curves, identify, synthetic_curves

    curves = check_curves(synthetic_curves(front_soil, wheel_widths=(0.10,), loads=(1000.0, 2000.0), seed=3))
    report = identify(curves, _perturbed(front_soil), FITTED)
    assert not report["identifiable"]["k_c"] and not report["identifiable"]["k_phi"]
    assert any("k_c/b + k_phi" in note for note in report["notes"])
    modulus = report["values"]["k_c"] / 0.10 + report["values"]["k_phi"]
    assert modulus == pytest.approx(front_soil.k_c / 0.10 + front_soil.k_phi, rel=0.05)
    for name in ("n", "friction", "shear_rate"):
        assert report["identifiable"][name]
        assert report["values"][name] == pytest.approx(getattr(front_soil, name), rel=0.10)


def test_identify_command_writes_a_soil_file_scenes_can_read(tmp_path, front_soil):
    from importlib import resources

    from terrasim.scene import load_soil

    path = resources.files("terrasim.scenes").joinpath("curves", "muro1997-front-synthetic.csv")
    out = tmp_path / "fit"
    assert main(["identify", str(path), "--out", str(out)]) == 0
    fitted = load_soil(str(out / "fitted_soil.toml"))
    assert fitted.k_phi == pytest.approx(front_soil.k_phi, rel=0.10)
    report = json.loads((out / "identify.json").read_text())
    assert report["converged"] and set(report["relative_std"]) == set(FITTED)
    assert (out / "fit.png").stat().st_size > 0 and (out / "fit.csv").exists()


BAD_CURVES = {
    "no slip column": ("load,sinkage\n1470,0.02\n", "slip"),
    "nothing measured": ("slip,load\n0.1,1470\n0.2,1470\n", "at least one of"),
    "not a number": ("slip,effective_force\n0.1,12.5\n0.2,lots\n", "line 3: effective_force = 'lots'"),
    "slip out of range": ("slip,effective_force\n0.1,12.5\n1.5,20\n", "line 3: slip = 1.5: accepted in (-1, 1)"),
    "too few points": ("slip,effective_force\n0.1,12.5\n0.2,20\n", "more than the 5 constants"),
    "negative load": ("slip,load,effective_force\n0.1,-5,12.5\n0.2,1470,20\n", "load"),
}


@pytest.mark.parametrize("case", BAD_CURVES, ids=list(BAD_CURVES))
def test_bad_curve_files_are_refused_with_a_clear_error(tmp_path, capsys, case):
    text, expected = BAD_CURVES[case]
    path = tmp_path / "curves.csv"
    path.write_text(text)
    assert main(["identify", str(path), "--out", str(tmp_path / "out"), "--load", "1470"]) == 2
    assert expected in capsys.readouterr().err
    assert not (tmp_path / "out" / "identify.json").exists()


def test_a_fit_that_does_not_converge_exits_1_with_the_last_iterate(tmp_path, capsys):
    from importlib import resources

    path = resources.files("terrasim.scenes").joinpath("curves", "muro1997-front-synthetic.csv")
    out = tmp_path / "fit"
    assert main(["identify", str(path), "--out", str(out), "--soil", "rear", "--max-evaluations", "2"]) == 1
    report = json.loads((out / "identify.json").read_text())
    assert not report["converged"] and "maximum number" in report["reason"]
    assert all(np.isfinite(value) for value in report["values"].values())  # the last iterate, reported
    error = capsys.readouterr().err
    assert "did not converge" in error and "last iterate" in error
