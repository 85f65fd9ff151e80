"""Packaging guards: every mapped sub-package is listed (else it is missing from the wheel), and ``import terrasim``
stays light (neither Warp nor Taichi)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from terrasim.scene.files import tomllib

ROOT = Path(__file__).resolve().parents[1]


def _pyproject():
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_every_package_folder_is_listed_in_pyproject():
    """setuptools does not discover packages under mapped folders: an unlisted one works editable, not installed."""
    config = _pyproject()["tool"]["setuptools"]
    listed, mapping = set(config["packages"]), config["package-dir"]
    found = set()
    for package, folder in mapping.items():
        base = ROOT / folder
        for init in base.rglob("__init__.py"):
            relative = init.parent.relative_to(base)
            found.add(".".join([package, *relative.parts]) if relative.parts else package)
        for data_folder in base.rglob("*"):
            holds_data = any(data_folder.glob("*.toml")) or any(data_folder.glob("*.csv"))
            if data_folder.is_dir() and holds_data and "__pycache__" not in data_folder.parts:
                relative = data_folder.relative_to(base)
                found.add(".".join([package, *relative.parts]) if relative.parts else package)
    missing = found - listed
    assert not missing, f"add to [tool.setuptools] packages: {sorted(missing)}"


def test_import_terrasim_loads_neither_warp_nor_taichi(tmp_path):
    """Run outside the checkout (cwd = tmp) so the installed package is imported, as a user would."""
    code = "import sys, terrasim, terrasim.analytic, terrasim.vehicle, terrasim.scene; " \
           "print(any(m.split('.')[0] in ('warp', 'taichi') for m in sys.modules))"
    output = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                            cwd=tmp_path).stdout
    assert output.strip() == "False"


def test_analytic_never_imports_kernels():
    """The ground truth stays independent of what it checks: no kernels, Warp or Taichi imports in analytic/."""
    import re

    banned = re.compile(r"^\s*(from|import)\s+(terrasim\.kernels|warp|taichi)\b", re.MULTILINE)
    for source in (ROOT / "analytic").rglob("*.py"):
        assert not banned.search(source.read_text()), source


def test_the_checkout_root_does_not_shadow_the_installed_package():
    """Child processes (``python -m terrasim``, Ray workers) start with the checkout root first on sys.path; a
    ``terrasim/`` folder there would hide the installed package and its mapped sub-packages (the source lives under
    ``src/`` for this reason)."""
    assert not (ROOT / "terrasim").exists()
    code = "import terrasim.analytic, terrasim.design, terrasim.cli; print(terrasim.analytic.__name__)"
    output = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT).stdout
    assert output.strip() == "terrasim.analytic"


def test_shipped_data_files_are_in_the_installed_package():
    from importlib import resources

    scenes = resources.files("terrasim.scenes")
    assert any(entry.name.endswith(".toml") for entry in scenes.iterdir())
    assert any(entry.name.endswith(".csv") for entry in scenes.joinpath("curves").iterdir())
