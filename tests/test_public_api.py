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
