"""docs/model.md is the project's own model document: nothing that ships points outside the repository for the model
(the team's notes are not there for a user), every section cited as "docs/model.md §N.M" exists as a heading, and the
document is reachable: linked from the README, installed with the package, cited by ``terrasim paper``'s report and
the ``--help`` texts."""

from __future__ import annotations

import re
import subprocess
import types
from pathlib import Path

import pandas as pd
import pytest

from terrasim.cli import main
from terrasim.scene.files import tomllib

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "docs" / "model.md"
# references to the reconstruction notes, which live outside the repository
OUTSIDE = re.compile(r"\.\./shared|muro_model|shared/docs", re.IGNORECASE)
HEADING = re.compile(r"^#{2,4} (\d+(?:\.\d+)*)\.? ", re.MULTILINE)
# a section, or a range of them: §5.8, §9, §5.8-5.10
CITATION = re.compile(r"§\s?(\d+(?:\.\d+)*)(?:\s?-\s?(\d+(?:\.\d+)*))?")
SHIPPED_FOLDERS = ("analytic", "benchmarks", "docs", "kernels", "scenes", "src", "vehicle", ".ci")


def shipped_files() -> list[Path]:
    """Every file of the repository but tests/ and .git: tracked, or new and not ignored (git), else a walk."""
    try:
        listed = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                                capture_output=True, text=True, check=True).stdout.splitlines()
        paths = [ROOT / name for name in listed]
    except (OSError, subprocess.CalledProcessError):  # not a git checkout (an unpacked sdist)
        paths = [ROOT / "README.md", ROOT / "pyproject.toml"]
        paths += [p for folder in SHIPPED_FOLDERS for p in (ROOT / folder).rglob("*") if "__pycache__" not in p.parts]
    return sorted(p for p in paths if p.is_file() and p.relative_to(ROOT).parts[0] not in ("tests", ".git"))


def text_of(path: Path) -> str | None:
    """The file's text, or None for a binary file (images, archives)."""
    data = path.read_bytes()
    if b"\0" in data:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def headings() -> set[str]:
    return set(HEADING.findall(MODEL.read_text()))


def cited_sections(text: str) -> list[str]:
    """Every section a text cites, both ends of a range."""
    return [number for match in CITATION.finditer(text) for number in match.groups() if number]


def missing_sections(text: str, known: set[str]) -> list[str]:
    return sorted(set(cited_sections(text)) - known, key=lambda s: [int(p) for p in s.split(".")])


def test_nothing_that_ships_points_at_the_team_notes():
    """A user of the repository has no ../shared: the model is cited from docs/model.md only."""
    offenders = []
    for path in shipped_files():
        text = text_of(path)
        if text is None:
            continue
        for number, line in enumerate(text.splitlines(), 1):
            if OUTSIDE.search(line):
                offenders.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not offenders, "cite docs/model.md §N instead:\n" + "\n".join(offenders)


def test_the_scan_sees_a_stray_reference(tmp_path):
    """The patterns catch the forms the old references took (so the scan above can fail)."""
    for line in ("see muro_model 3.8", "`../shared/docs/muro_model.md` decodes", "``muro_model.md`` 1.2"):
        assert OUTSIDE.search(line), line
    assert not OUTSIDE.search("docs/model.md §5.8; shared-memory tables")


def test_model_document_is_numbered_and_complete():
    """Sections 1-11 in order, each subsection under its section; every equation of the paper (1-32), every SCM
    law the code cites (S1-S5) and every particle-model label the code cites (C, W, M, B, H, P, V, T, R) is written out
    in it."""
    text = MODEL.read_text()
    numbers = HEADING.findall(text)
    assert [n for n in numbers if "." not in n] == [str(k) for k in range(1, 12)]
    top = "0"
    for number in numbers:
        if "." not in number:
            top = number
        else:
            assert number.split(".")[0] == top, f"§{number} sits under §{top}"
    assert len(numbers) == len(set(numbers)), "a section number is used twice"
    equations = set(re.findall(r"^\((\d+)\) ", text, re.MULTILINE))
    assert equations >= {str(k) for k in range(1, 33)}, sorted(set(map(str, range(1, 33))) - equations, key=int)
    assert set(re.findall(r"^(S[1-5]) ", text, re.MULTILINE)) == {"S1", "S2", "S3", "S4", "S5"}
    cited = set()
    for path in (ROOT / "particles").rglob("*.py"):  # "eq. T1", and every label of a range "eqs. T2-T4"
        for letter, first, last in re.findall(r"eqs?\. ([CWMBHPVTR])(\d)(?:-[CWMBHPVTR]?(\d))?", path.read_text()):
            cited |= {f"{letter}{k}" for k in range(int(first), int(last or first) + 1)}
    written = set(re.findall(r"^([CWMBHPVTR]\d)  ", text, re.MULTILINE))
    assert cited and cited <= written, sorted(cited - written)


def test_every_cited_section_exists():
    """Every "docs/model.md §N.M" in code, --help texts, READMEs, scenes and tests, and every §N.M inside the document
    itself, is a heading of docs/model.md: renumbering the document cannot leave a reference dangling."""
    known = headings()
    problems = []
    this = Path(__file__).resolve()  # (its own examples cite missing sections on purpose)
    citing = [p for p in shipped_files() + sorted((ROOT / "tests").rglob("*.py")) if p not in (MODEL, this)]
    for path in citing:
        text = text_of(path)
        if text is None or "docs/model.md" not in text:
            continue
        for number, line in enumerate(text.splitlines(), 1):
            for section in missing_sections(line, known):
                problems.append(f"{path.relative_to(ROOT)}:{number}: §{section}")
    for section in missing_sections(MODEL.read_text(), known):
        problems.append(f"docs/model.md: §{section}")
    assert not problems, "no such section in docs/model.md:\n" + "\n".join(problems)


def test_a_broken_section_reference_is_caught():
    known = headings()
    assert missing_sections("(docs/model.md §5.8, §5.9)", known) == []
    assert missing_sections("docs/model.md §5.8-5.10", known) == []
    assert missing_sections("docs/model.md §5.8-5.99 and §42", known) == ["5.99", "42"]


def test_the_readme_links_the_model_document():
    readme = (ROOT / "README.md").read_text()
    assert "](docs/model.md)" in readme


def test_the_model_document_is_installed_with_the_package():
    """pyproject maps docs/ to terrasim.docs and ships model.md, so an installed package has terrasim/docs/model.md."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert config["package-dir"]["terrasim.docs"] == "docs"
    assert "terrasim.docs" in config["packages"]
    assert "model.md" in config["package-data"]["terrasim.docs"]
    assert (ROOT / "docs" / "__init__.py").is_file()


def test_report_cites_the_model_document_by_section():
    """report.md names where the readings are documented, by sections that exist."""
    from terrasim.paper.report import report_markdown

    claims = pd.DataFrame([{"claim": "beta_max_fwd", "description": "d", "paper_value": "0.017 pi",
                            "our_value": "0.0189 pi", "tolerance": "10 %", "passed": False,
                            "note": "11 % above the paper (docs/model.md §9.6)."}])
    layouts = ("4WD", "RWD", "FWD", "4WB", "RWB", "FWB")
    results = types.SimpleNamespace(optimum_driving=dict.fromkeys(layouts, 0.0), optimum_braking=dict.fromkeys(layouts, 0.0),
                                    beta_max_paper_optimum={}, beta_max_our_optimum={})
    report = report_markdown(claims, results, seconds=1.0, workers=1, readings="force angle centroid")
    assert "docs/model.md §1.3" in report and "`docs/model.md` (§9)" in report
    assert "terrasim/docs/model.md" in report
    assert missing_sections(report, headings()) == []


@pytest.mark.parametrize("command, sections", [("wheel", ("§5.8", "§5.9", "§5.10")),
                                               ("paper", ("§5.8", "§5.9", "§5.10"))])
def test_help_cites_the_model_document(capsys, command, sections):
    with pytest.raises(SystemExit) as stop:
        main([command, "--help"])
    assert stop.value.code == 0
    shown = " ".join(capsys.readouterr().out.split())  # argparse wraps the help lines
    for section in sections:
        assert f"docs/model.md {section}" in shown, section
