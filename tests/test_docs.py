"""The documentation (``mkdocs.yml``, ``docs/``) builds with warnings as errors: every page, link and anchor
resolves; the command and API references are generated from the parsers and the public objects."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    if shutil.which("mkdocs") is None and subprocess.run([sys.executable, "-m", "mkdocs", "--version"],
                                                          capture_output=True).returncode:
        pytest.skip("mkdocs is not installed (pip install '.[test]')")
    out = tmp_path_factory.mktemp("site")
    build = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-f", str(ROOT / "mkdocs.yml"),
                            "-d", str(out)], capture_output=True, text=True, cwd=ROOT)
    assert build.returncode == 0, build.stdout + build.stderr
    return out


def test_the_docs_build_without_warnings(site):
    for page in ("index.html", "model/index.html", "scenes/index.html", "cli/index.html", "api/index.html",
                 "performance/index.html", "gpu/index.html"):
        assert (site / page).is_file(), page


def test_the_references_are_generated_from_the_code(site):
    import terrasim

    api = (site / "api" / "index.html").read_text()
    for name in terrasim.__all__:
        assert f"terrasim.{name}" in api, name
    cli = (site / "cli" / "index.html").read_text()
    for command in ("terrasim run", "terrasim sweep", "terrasim rig", "--soil-law"):
        assert command in cli, command
