"""The public Python API: what ``terrasim.__all__`` names is documented, importing it stays light, its errors are the
CLI's, and the examples and the README's first session run."""

import re
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import terrasim

ROOT = Path(__file__).resolve().parents[1]


def test_importing_terrasim_loads_neither_warp_nor_taichi():
    code = "import sys, terrasim; terrasim.load_soil('front'); print('warp' in sys.modules, 'taichi' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split() \
        == ["False", "False"]


@pytest.mark.parametrize("name", terrasim.__all__)
def test_every_public_name_resolves_is_documented_and_listed_in_the_package_help(name):
    value = getattr(terrasim, name)
    assert (value.__doc__ or "").strip(), name
    assert re.search(rf"\b{name}\b", terrasim.__doc__), f"{name} missing from help(terrasim)"


# arguments (or fields) that carry a physical quantity: a public object taking one states units in its docstring
PHYSICAL = {"load", "slip", "slips", "skids", "radius", "width", "cell_size", "distance", "speed", "slope",
            "time_step", "duration", "bin_size", "step", "step_length", "weight", "density", "young_modulus",
            "cohesion", "friction_angle", "vehicle", "Bekker_Kphi", "k_c"}


@pytest.mark.parametrize("name", terrasim.__all__)
def test_a_public_object_with_a_physical_argument_states_its_units(name):
    import inspect

    value = getattr(terrasim, name)
    try:
        parameters = set(inspect.signature(value).parameters)
    except (TypeError, ValueError):
        parameters = set()
    if parameters & PHYSICAL:
        assert re.search(r"\[[^\]]+\]|\bSI\b", inspect.getdoc(value)), (name, sorted(parameters & PHYSICAL))


def test_no_public_name_is_also_a_submodule():
    """A submodule of the same name would replace the name on the package once anything imports it."""
    import importlib.util

    assert [name for name in terrasim.__all__ if importlib.util.find_spec(f"terrasim.{name}") is not None] == []


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'solve_everything'"):
        terrasim.solve_everything  # noqa: B018


def test_bad_input_is_the_clis_input_error_in_one_line():
    soil, wheel = terrasim.load_soil("front"), terrasim.load_vehicle().front_wheel
    with pytest.raises(terrasim.InputError) as error:
        terrasim.solve_wheel(soil, wheel, -5.0, np.array([0.1]))
    assert "\n" not in str(error.value) and "load" in str(error.value)


def test_the_readmes_python_session_runs(capsys):
    text = (ROOT / "README.md").read_text()
    session = re.search(r"```python\n(.*?)```", text, re.S)
    assert session, "the README shows a Python session"
    exec(compile(session.group(1), "README.md", "exec"), {})
    assert capsys.readouterr().out.strip()


def test_the_wheel_curves_example_fits_the_measured_soil(tmp_path):
    """examples/wheel_curves_vs_measured.py at its small size: the fit recovers the stand-in measurement's soil
    (k_phi 0.8 and shear rate 0.7 of Table 1's front soil) within the 2 % noise, and draws its figure."""
    example = runpy.run_path(str(ROOT / "examples" / "wheel_curves_vs_measured.py"))
    figure = example["main"](tmp_path, small=True)
    assert figure.stat().st_size > 10_000
    fit = terrasim.identify(terrasim.read_curves(tmp_path / "measured.csv"), terrasim.load_soil("front"),
                            parameters=("k_phi", "shear_rate"), max_evaluations=20)
    front = terrasim.load_soil("front")
    assert fit["soil"].k_phi == pytest.approx(0.8 * front.k_phi, rel=0.03)
    assert fit["soil"].shear_rate == pytest.approx(0.7 * front.shear_rate, rel=0.03)


def test_the_trafficability_example_ranks_the_layouts_as_the_paper_does():
    """examples/trafficability_map.py at its small size (3 layouts x 0, 3, 6 deg, 0.2 m, one batch): on every slope
    T_D orders 4WD > RWD > FWD (Muro's ranking), falls with the slope, and all three climb level ground."""
    example = runpy.run_path(str(ROOT / "examples" / "trafficability_map.py"))
    slopes, effort, climbs, _ = example["trafficability"](small=True)
    assert np.all(effort[0] > effort[1]) and np.all(effort[1] > effort[2])
    assert np.all(np.diff(effort, axis=1) < 0) and climbs[:, 0].all()


# the public modules beside ``__all__`` (named in help(terrasim) and the API page)
PUBLIC_MODULES = {"terrasim.errors", "terrasim.io", "terrasim.progress", "terrasim.stopping", "terrasim.plots.style",
                  "terrasim.render.fields"}


def _imports(path: Path):
    """Each (module, name) a file imports from terrasim: ``from M import n`` gives (M, n), ``import M`` (M, None)."""
    import ast

    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "terrasim":
            yield from ((node.module, alias.name) for alias in node.names)
        elif isinstance(node, ast.Import):
            yield from ((alias.name, None) for alias in node.names if alias.name.split(".")[0] == "terrasim")


def _private(module: str, name) -> bool:
    if module.startswith("terrasim.cli"):
        return False  # the CLI's own modules
    if module == "terrasim":
        return name not in terrasim.__all__ and name != "__version__" and f"terrasim.{name}" not in PUBLIC_MODULES
    return module not in PUBLIC_MODULES


def test_the_cli_calls_only_the_public_api():
    """``terrasim/cli`` imports what a user can: the names of ``terrasim.__all__``, the public modules (errors,
    io, progress, the figures' style, the render's fields) and its own modules; nothing internal."""
    cli = ROOT / "src" / "terrasim" / "cli"
    private = [f"{path.name}: {module}{'.' + name if name else ''}" for path in sorted(cli.glob("*.py"))
               for module, name in _imports(path) if _private(module, name)]
    assert not private, private
    # the rule itself: a public name reached through its internal module is private; an unlisted name too
    assert _private("terrasim.simulation.run", "run_scene") and _private("terrasim", "BatchTraverse")
    assert not _private("terrasim", "run_batch") and not _private("terrasim", "io")


def test_the_public_modules_are_named_in_the_package_help():
    for module in PUBLIC_MODULES:
        assert f"``{module}``" in terrasim.__doc__, module


def test_the_design_study_example_finds_wide_wheels_and_the_4wds_forward_centre_of_gravity(tmp_path):
    """examples/design_study.py at its small size (4WD on 10 deg, a 4 x 4 grid of e and B): on loose sand T_Dmax
    rises with the wheel width at every e; the optimiser ends on the widest wheel with the centre of gravity ahead
    of the middle (e < 0, the paper's e_opt -0.10), at a T_Dmax no grid point beats, and draws its figure."""
    example = runpy.run_path(str(ROOT / "examples" / "design_study.py"))
    study = example["design_study"]("4wd", 10.0, small=True)
    landscape, best = study["T_Dmax"], study["optimum"]
    assert np.all(np.diff(landscape, axis=0) > 0)  # rows: widths, increasing
    assert best["converged"] and best["design"]["width"] == pytest.approx(study["width"][-1], rel=1e-3)
    assert -1 / 6 < best["design"]["eccentricity"] < 0.0
    assert best["objective_N"] >= np.nanmax(landscape) - 0.5
    assert example["_figure"](tmp_path / "study.png", [study], 10.0).stat().st_size > 10_000


def test_the_particles_example_drives_the_same_wheel_in_both_soils(tmp_path):
    """examples/particles_vs_grid.py at its small size (slip 0.2, a coarse bin): the grid rig reproduces Muro's
    analytic wheel (drawbar pull and torque within 5 %); in the particles of the same strength the wheel pulls
    and takes a torque of the same order (within a factor of 2 of the grid's: the two are not calibrated)."""
    example = runpy.run_path(str(ROOT / "examples" / "particles_vs_grid.py"))
    results = example["compare"](small=True)
    slips, grid = results["grid"]
    curve_slips, analytic = results["analytic"]
    _, particles = results["particles"]
    at = [float(np.interp(slips[0], curve_slips, values)) for values in analytic]
    assert grid[1][0] == pytest.approx(at[1], rel=0.05) and grid[2][0] == pytest.approx(at[2], rel=0.05)
    assert particles[1][0] > 0.0 and 0.5 < particles[2][0] / grid[2][0] < 2.0
    assert example["_figure"](tmp_path / "compare.png", results).stat().st_size > 10_000


def test_the_calibrated_comparison_sets_the_shipped_gpu_runs_beside_the_grid_wheel(tmp_path):
    """examples/calibrated_particles_vs_grid.py on the GPU runs shipped in examples/data (1 cm, Warp on a GPU): each
    slip's grid point is the grid rig's own, and docs/model.md's claim holds: driving (0.1-0.4) the particle wheel's
    pull is 0.04-0.065 W under the grid's (the issue's 0.05 W met at 0.4 alone), its torque under it by less than
    20 %, its sinkage about half of it (no compaction: a cone without a cap)."""
    example = runpy.run_path(str(ROOT / "examples" / "calibrated_particles_vs_grid.py"))
    figure = example["main"]([ROOT / "examples" / "data" / "calibrated_particles" / "warp_1cm"], "front", tmp_path)
    assert figure.stat().st_size > 10_000
    import pandas as pd

    table = pd.read_csv(tmp_path / "comparison.csv")
    driven = table[table["slip"] > 0.0]
    assert len(driven) == 4 and driven["pull_diff_W"].between(-0.065, -0.04).all()
    assert driven["torque_diff"].between(-0.2, 0.0).all() and driven["sinkage_diff"].between(-0.6, -0.45).all()
    pulls = (driven["pull_N"] - driven["grid_pull_N"]) / 1470.0
    assert np.allclose(pulls, driven["pull_diff_W"])


def test_the_rim_stresses_put_the_pulls_shortfall_in_the_thrust_at_low_slip(tmp_path):
    """examples/particle_rim_stresses.py on the shipped 1 cm runs (R2), docs/model.md §10.3's claims: the particle
    rim's integrals give its pull (within 0.01 W of the steady one); at 0.1 and 0.2 the thrust carries 85 % or more
    of the pull's shortfall; the particle rim's mean tau/sigma is below Muro's at every driving slip, the gap
    narrowing as the slip grows; at 0.3 and 0.4 the particles' resistance exceeds Muro's by over 30 N (their heap
    ahead of the rim)."""
    import pandas as pd

    example = runpy.run_path(str(ROOT / "examples" / "particle_rim_stresses.py"))
    folder = ROOT / "examples" / "data" / "calibrated_particles" / "warp_1cm"
    figure = example["main"]([folder], "front", tmp_path)
    assert figure.stat().st_size > 10_000
    split = pd.read_csv(tmp_path / "rim_split.csv").set_index("slip")
    steady = pd.read_csv(folder / "steady.csv").set_index("slip")
    assert np.allclose(split["particles pull [N]"], steady.loc[split.index, "drawbar_pull"], atol=0.01 * 1470.0)
    driven = split[split.index > 0.0]
    shortfall = driven["particles pull [N]"] - driven["Muro pull [N]"]
    from_thrust = driven["particles thrust [N]"] - driven["Muro thrust [N]"]
    assert (shortfall < 0.0).all() and (from_thrust.loc[[0.1, 0.2]] / shortfall.loc[[0.1, 0.2]] >= 0.85).all()
    gap = driven["Muro mean tau/sigma"] - driven["particles mean tau/sigma"]
    assert (gap > 0.0).all() and (np.diff(gap.to_numpy()) < 0.0).all()
    extra = driven["particles resistance [N]"] - driven["Muro resistance [N]"]
    assert (extra.loc[[0.3, 0.4]] > 30.0).all()


def test_a_scene_takes_its_overrides_as_a_dict_of_python_values():
    """``load_scene(name, {"terrain.slope": np.radians(5)})``: NumPy's scalars (whose repr, np.float64(...), is no
    TOML value) are taken as numbers, and the scene is the one the ``--set`` text gives; a bad value names its key."""
    by_dict = terrasim.load_scene("muro1997-4wd", {"terrain.slope": np.radians(5.0), "run.distance": np.float32(0.25)})
    by_text = terrasim.load_scene("muro1997-4wd", [f"terrain.slope={float(np.radians(5.0))}",
                                                   f"run.distance={float(np.float32(0.25))}"])
    assert by_dict.spec == by_text.spec and by_dict.digest() == by_text.digest()
    with pytest.raises(terrasim.InputError, match="terrain.slope"):
        terrasim.load_scene("muro1997-4wd", {"terrain.slope": "steep"})


def test_the_travel_example_shows_the_coarse_lattices_digging_in(tmp_path, capsys):
    """examples/particle_rig_travel.py on the shipped slip-0.2 runs, docs/model.md §10.5's claims: over 0.03-0.07 m of
    travel the 2 cm, 1 cm and 5 mm wheels sink alike (each halving within 5 %); over 0.2-0.35 m the 2 cm and 1 cm
    wheels have dug in (over 15 % deeper than early on), the 5 mm wheel has not (within 5 %); a folder without the
    slip asked for is refused naming it (exit 2)."""
    example = runpy.run_path(str(ROOT / "examples" / "particle_rig_travel.py"))
    data = ROOT / "examples" / "data" / "calibrated_particles"
    names = ["warp_2cm", "warp_1cm", "warp_5mm", "taichi_2cm_long", "taichi_1cm_long", "warp_5mm_long"]
    figure = example["main"]([data / name for name in names], 0.2, [(0.03, 0.07), (0.2, 0.35)], tmp_path)
    assert figure.stat().st_size > 10_000
    import pandas as pd

    table = pd.read_csv(tmp_path / "windows.csv")
    early = table[table["from_m"] == 0.03].set_index("run")["sinkage"]
    late = table[table["from_m"] == 0.2].set_index("run")["sinkage"]
    by = {name: next(label for label in early.index if label.startswith(name + " ")) for name in names}
    lattices = [early[by[name]] for name in names[:3]]
    assert all(abs(finer / coarser - 1.0) < 0.05 for coarser, finer in zip(lattices, lattices[1:]))
    assert late[by["taichi_2cm_long"]] > 1.15 * early[by["taichi_2cm_long"]]
    assert late[by["taichi_1cm_long"]] > 1.15 * early[by["taichi_1cm_long"]]
    assert late[by["warp_5mm_long"]] == pytest.approx(early[by["warp_5mm_long"]], rel=0.05)
    with pytest.raises(SystemExit) as refused:
        example["main"]([data / "warp_2cm"], 0.3, [(0.03, 0.07)], tmp_path / "no")
    assert refused.value.code == 2 and "warp_2cm ran slips [0.2]" in capsys.readouterr().err


def test_the_bin_study_example_shows_two_states_and_the_bin_within_3_percent_of_each(tmp_path, capsys):
    """examples/particle_bin_study.py on the shipped bin study, docs/model.md §10.5's claims: the 5 mm runs' last
    halves in the 0.3 m wide bins fall in two states (each within 2 % of sinkage and of pull, the spread its runs
    show: 1.9 % and 1.3 %; 4 % of sinkage
    and 8 % of pull apart), the bin (0.21 -> 0.27 m deep, 0.6 -> 0.8 -> 1.1 m long) moves a state's means by under
    3 %, and one bin holds both states; the 0.2 m wide bins sink the 5 mm wheel deeper and pull less than either
    state, 0.6 -> 0.8 m long within 3 %; there the cell halved to 2.5 mm moves sinkage, pull and torque by under 5 %
    and its wheel has stopped sinking; every 1 cm wheel still sinks over the last quarter of its travel; a folder
    without rig settings is refused naming it (exit 2)."""
    import pandas as pd

    example = runpy.run_path(str(ROOT / "examples" / "particle_bin_study.py"))
    data = ROOT / "examples" / "data" / "calibrated_particles"
    folders = sorted((data / "bin_study").iterdir())
    figure = example["main"](folders, 0.2, tmp_path)
    assert figure.stat().st_size > 10_000
    runs = pd.read_csv(tmp_path / "runs.csv")
    width = runs["bin"].str.split("x").str[1].astype(float)
    fine, narrow = runs[(runs["cell_mm"] == 5) & (width == 0.3)], runs[(runs["cell_mm"] == 5) & (width == 0.2)]
    middle = 0.5 * (fine["sinkage"].min() + fine["sinkage"].max())
    states = [fine[fine["sinkage"] < middle], fine[fine["sinkage"] >= middle]]
    for state in states:
        assert state["sinkage"].max() < 1.02 * state["sinkage"].min()
        assert state["drawbar_pull"].max() < 1.02 * state["drawbar_pull"].min()
        means = state.groupby("bin")[["sinkage", "drawbar_pull", "torque"]].mean()
        assert ((means.max() / means.min() - 1.0) < 0.03).all()  # the bin, within a state
    low, high = (state[["sinkage", "drawbar_pull"]].mean() for state in states)
    assert high["sinkage"] > 1.04 * low["sinkage"] and high["drawbar_pull"] < 0.92 * low["drawbar_pull"]
    assert set(states[0]["bin"]) & set(states[1]["bin"])  # one bin, both states: not the bin's doing
    # the side walls 0.05 m from the tyre (mirrors: a row of wheels 0.2 m apart) against 0.1 m
    assert narrow["sinkage"].min() > fine["sinkage"].max() and narrow["drawbar_pull"].max() < fine["drawbar_pull"].min()
    lengths = narrow[narrow["seed"] == 0].groupby("bin")[["sinkage", "drawbar_pull", "torque"]].mean()
    assert len(lengths) == 2 and ((lengths.max() / lengths.min() - 1.0) < 0.03).all()
    short = narrow[narrow["bin"] == "0.6x0.2x0.21"][["sinkage", "drawbar_pull", "torque"]]
    halved = runs[runs["cell_mm"] == 2.5]
    assert len(short) == 3 and list(halved["bin"]) == ["0.6x0.2x0.21"]
    assert ((halved[short.columns].iloc[0] / short.mean() - 1.0).abs() < 0.05).all()  # the cell halved: within 5 %
    rows = pd.read_csv(data / "bin_study" / halved["run"].iloc[0] / "particle_rig.csv")
    drive = rows[rows["phase"] == "drive"]
    late, end = (drive[drive["travel"].between(start, stop)]["sinkage"].mean() for start, stop in ((0.1, 0.12),
                                                                                               (0.13, 0.15)))
    assert abs(end - late) < 1e-4  # the 2.5 mm wheel has stopped sinking (within 0.1 mm over 0.03 m)
    for run in runs[runs["cell_mm"] == 10]["run"]:
        rows = pd.read_csv(data / "bin_study" / run / "particle_rig.csv")
        drive = rows[rows["phase"] == "drive"]
        late, end = (drive[drive["travel"].between(start, stop)]["sinkage"].mean()
                     for start, stop in ((0.1, 0.12), (0.13, 0.15)))
        assert end > late + 2e-4  # still digging: 0.2 mm deeper within 0.03 m
    with pytest.raises(SystemExit) as refused:
        example["main"]([data / "warp_5mm"], 0.2, tmp_path / "no")
    assert refused.value.code == 2 and "records no rig settings" in capsys.readouterr().err
