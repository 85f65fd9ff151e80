"""Every test a shipped file cites (``tests/test_x.py``, a bare ``test_x.py``, ``tests/test_x.py::test_name``, a
path under ``tests/``) exists: renaming or deleting a test cannot leave a docstring pointing at nothing. Tests are
scanned too (they cite each other), this file aside: its examples cite missing tests on purpose."""

from __future__ import annotations

import ast
import re
from pathlib import Path

from .test_model_doc import ROOT, shipped_files, text_of

# a path under tests/ ("$R/tests/..." in a script counts), then any ::names (a class, its method; [params] dropped)
TESTS_PATH = re.compile(r"(?<![\w.-])(tests/[\w/.-]*)((?:::\w+)*)")
# a test file named alone, not as part of another path
BARE_FILE = re.compile(r"(?<![\w/.-])(test_\w+\.py)((?:::\w+)*)")


def citations(text: str) -> list[tuple[str, list[str]]]:
    """(path under the root, [names after ::]) for each test a text cites."""
    found = [(path.rstrip("."), names) for path, names in TESTS_PATH.findall(text)]
    found += [(f"tests/{name}", names) for name, names in BARE_FILE.findall(text)]
    return [(path, [n for n in names.split("::") if n]) for path, names in found]


def defines(path: Path, names: list[str]) -> bool:
    """Whether a test file defines ``a`` (a function or class at its top level), ``a::b`` (method b of class a)..."""
    scope = ast.parse(path.read_text()).body
    for name in names:
        match = next((node for node in scope if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef)
                      and node.name == name), None)
        if match is None:
            return False
        scope = match.body if isinstance(match, ast.ClassDef) else []
    return True


def missing_citations(text: str, root: Path = ROOT) -> list[str]:
    problems = []
    for path, names in citations(text):
        target = root / path
        if not target.exists():
            problems.append(f"{path}: no such file")
        elif names and not (target.suffix == ".py" and defines(target, names)):
            problems.append(f"{path}::{'::'.join(names)}: no such test")
    return problems


def test_every_cited_test_exists():
    this = Path(__file__).resolve()
    citing = [p for p in shipped_files() + sorted((ROOT / "tests").rglob("*.py")) if p != this]
    problems = []
    for path in citing:
        text = text_of(path)
        if text is None or "test" not in text:
            continue
        for number, line in enumerate(text.splitlines(), 1):
            problems += [f"{path.relative_to(ROOT)}:{number}: {problem}" for problem in missing_citations(line)]
    assert not problems, "cited, but not in tests/:\n" + "\n".join(problems)


def test_a_stale_citation_is_caught(tmp_path):
    """Each form of citation is read, and a missing file, function, class or method is reported (so the test above
    can fail); existing ones, a folder and a sentence's full stop are not."""
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "test_here.py").write_text("def test_kept():\n    pass\n\n\nclass TestGroup:\n"
                                                       "    def test_member(self):\n        pass\n")
    fine = ("``tests/test_here.py`` checks it.", "(tests/test_here.py::test_kept[warp-cpu])", "see test_here.py",
            "tests/test_here.py::TestGroup::test_member", "the `tests/` folder", '"$R/tests/test_here.py" > out')
    for text in fine:
        assert missing_citations(text, tmp_path) == [], text
    stale = {"``tests/test_gone.py`` checks it": "tests/test_gone.py: no such file",
             "see test_gone.py": "tests/test_gone.py: no such file",
             "tests/test_here.py::test_renamed": "tests/test_here.py::test_renamed: no such test",
             "tests/test_here.py::TestGroup::test_other": "tests/test_here.py::TestGroup::test_other: no such test",
             "tests/test_here.py::test_kept::test_kept": "tests/test_here.py::test_kept::test_kept: no such test",
             "tests/data/curves.csv": "tests/data/curves.csv: no such file"}
    for text, problem in stale.items():
        assert missing_citations(text, tmp_path) == [problem], text
