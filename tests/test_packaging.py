"""Packaging guards: every mapped sub-package is listed (else it is missing from the wheel), and ``import terrasim``
stays light (neither Warp nor Taichi)."""

from __future__ import annotations

import ast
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


def _module_of(path: Path, root: Path, mapping: dict[str, str]) -> tuple[str, bool]:
    """The dotted name a source file is imported under (pyproject's package-dir, else its path from the root), and
    whether it is a package."""
    relative_path = path.resolve().relative_to(root.resolve()).as_posix()
    for package, folder in sorted(mapping.items(), key=lambda item: -len(item[1])):
        prefix = folder.rstrip("/") + "/"
        if relative_path.startswith(prefix):
            parts = relative_path[len(prefix):].removesuffix(".py").split("/")
            if parts[-1] == "__init__":
                return ".".join([package, *parts[:-1]]), True
            return ".".join([package, *parts]), False
    parts = relative_path.removesuffix(".py").split("/")  # outside the package (benchmarks/): run from the root
    return (".".join(parts[:-1]), True) if parts[-1] == "__init__" else (".".join(parts), False)


# the checkout's folders also import bare (``import kernels`` from the root): ruff bans it, the rules below see it
BARE = {"kernels": "terrasim.kernels", "vehicle": "terrasim.vehicle", "analytic": "terrasim.analytic"}


def _unbare(name: str) -> str:
    head, _, rest = name.partition(".")
    return BARE[head] + (f".{rest}" if rest else "") if head in BARE else name


def _called_name(call: ast.Call) -> str:
    return getattr(call.func, "attr", getattr(call.func, "id", ""))


def imported_modules(path: Path, root: Path = ROOT, mapping: dict[str, str] | None = None) -> set[str]:
    """Every module a file imports, at any depth of the file (inside functions, under TYPE_CHECKING): ``from a
    import b`` counts as both ``a`` and ``a.b`` (b may be a sub-module), relative imports resolved, and
    ``importlib.import_module("...")`` with a literal name."""
    module, is_package = _module_of(path, root, mapping or _pyproject()["tool"]["setuptools"]["package-dir"])
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = module.split(".")
                anchor = parts[: len(parts) - node.level + (1 if is_package else 0)]
                base = ".".join([*anchor, base] if base else anchor)
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names if alias.name != "*")
        elif isinstance(node, ast.Call) and _called_name(node) == "import_module" and node.args \
                and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
            found.add(node.args[0].value)
    return {_unbare(name) for name in found}


def _within(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


# (the folders whose files are checked, files and folders among them that are exempt, the packages they may not
# import, why)
LAYERS = [
    (("kernels",), (), ("terrasim.vehicle", "terrasim.simulation", "terrasim.scene", "terrasim.cli"),
     "the grid kernels know wheels and soil, not vehicles, scenes, runs or the command line"),
    (("analytic",), (),
     ("terrasim.kernels", "terrasim.vehicle", "terrasim.simulation", "terrasim.cli", "warp", "taichi"),
     "the ground truth stays independent of what it checks and of what is built on it"),
    (("src", "analytic", "kernels", "vehicle", "scenes", "docs", "benchmarks"),
     ("src/terrasim/cli", "src/terrasim/__main__.py"),
     ("terrasim.cli",), "the command line is the top layer: the library under it never reaches up into it"),
]


def layer_offences(folders, exempt, banned, root: Path = ROOT, mapping: dict[str, str] | None = None) -> list[str]:
    def is_exempt(source: Path) -> bool:
        where = source.relative_to(root).as_posix().removesuffix(".py")
        return any(where == place.removesuffix(".py") or where.startswith(place + "/") for place in exempt)

    sources = [source for folder in folders for source in (root / folder).rglob("*.py") if not is_exempt(source)]
    return sorted(f"{source.relative_to(root).as_posix()} imports {name}" for source in sources
                  for name in imported_modules(source, root, mapping) if any(_within(name, b) for b in banned))


def test_each_layer_imports_only_the_layers_below_it():
    """Parsed imports, not a grep: a lazy import inside a function counts as much as one at the top."""
    offences = [f"{line} ({why})" for folders, exempt, banned, why in LAYERS
                for line in layer_offences(folders, exempt, banned)]
    assert not offences, "\n".join(offences)


def test_the_layer_scan_sees_every_form_of_import(tmp_path):
    """Absolute, from-, relative, bare, nested, TYPE_CHECKING and import_module imports of a banned package are all
    reported (so the test above can fail); a name that merely starts like one (terrasim.scenes) is not."""
    forms = {"absolute.py": "import terrasim.vehicle.geometry\n",
             "from_package.py": "from terrasim import scene\n",
             "relative.py": "def f():\n    from ..simulation import run\n",
             "bare.py": "import vehicle\n",
             "dynamic.py": "import importlib\nimportlib.import_module('terrasim.cli.wheel')\n",
             "typing_only.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                               "    from terrasim.cli import main\n",
             "allowed.py": "import terrasim.scenes\nfrom terrasim.errors import InputError\nfrom . import terrain\n"}
    fake = tmp_path / "kernels"
    fake.mkdir()
    for name, text in forms.items():
        (fake / name).write_text(text)
    folders, exempt, banned, _ = next(rule for rule in LAYERS if rule[0] == ("kernels",))
    mapping = {"terrasim": "src/terrasim", "terrasim.kernels": "kernels"}
    offenders = {line.split(" ")[0] for line in layer_offences(folders, exempt, banned, tmp_path, mapping)}
    assert offenders == {f"kernels/{name}" for name in forms if name != "allowed.py"}


def test_only_the_command_line_and_main_may_import_it(tmp_path):
    """The command-line rule exempts src/terrasim/cli/ and __main__.py, and nothing else: a library module or a
    benchmark that imports terrasim.cli is reported."""
    files = {"src/terrasim/cli/run.py": "from terrasim.cli.wheel import run\n",
             "src/terrasim/__main__.py": "from terrasim.cli import main\n",
             "src/terrasim/paper/run.py": "def f():\n    from terrasim.cli.wheel import write_wheel_outputs\n",
             "src/terrasim/climate.py": "from terrasim import cli\n",
             "benchmarks/timing.py": "import terrasim.cli\n"}
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    folders, exempt, banned, _ = next(rule for rule in LAYERS if rule[2] == ("terrasim.cli",))
    mapping = {"terrasim": "src/terrasim"}
    folders = [folder for folder in folders if (tmp_path / folder).is_dir()]
    offenders = {line.split(" ")[0] for line in layer_offences(folders, exempt, banned, tmp_path, mapping)}
    assert offenders == {"src/terrasim/paper/run.py", "src/terrasim/climate.py", "benchmarks/timing.py"}
