"""Issue 9, fuzzed scene files: random mutations of the shipped scenes (deleted keys, wrong types, units as strings,
huge, negative and non-finite numbers, unknown keys, broken TOML, a height map that is not an image, the soil and
vehicle tables inlined and mutated) give either a valid scene or exit code 2 with a message that names the field, the
value and what is accepted, and leave no output folder. Nothing in a scene file is evaluated or imported.

Every mutation goes through ``terrasim run --check`` (the validation a run does before it touches its output folder),
and a bounded share of them through ``terrasim run --max-steps 1`` itself.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

tomli_w = pytest.importorskip("tomli_w", reason="tomli-w is a test extra (pip install '.[test]')")
from hypothesis import event, given
from hypothesis import strategies as st

from .conftest import hypothesis_profile

from terrasim.cli import main
from terrasim.scene.files import tomllib  # tomli on Python 3.10
from terrasim.scene.scene import load_scene, shipped_scenes

SCENES = [path for path in shipped_scenes() if not path.stem.startswith("sweep-")]
SOILS = Path(shipped_scenes()[0]).parent / "soils"
PROFILE = hypothesis_profile(300)
# One problem: "terrasim run: invalid input: FIELD = VALUE: accepted WHAT"; several (a scene file's validation):
# "terrasim run: invalid input: FILE: N invalid field(s)" then one "  FIELD = VALUE: accepted WHAT" line per problem.
MESSAGE = re.compile(r"^terrasim run: invalid input: (?P<field>\S.*?) = (?P<value>.+?): accepted (?P<accepted>.+)$")
HEADER = re.compile(r"^terrasim run: invalid input: .+: (?P<count>\d+) invalid field\(s\)$")
PROBLEM = re.compile(r"^  (?P<field>\S+) = (?P<value>.+?): accepted (?P<accepted>.+)$")


def _inlined(path: Path) -> dict:
    """The scene as a dict, with its soil table copied in (so the soil's constants are fuzzed too)."""
    data = tomllib.loads(path.read_text())
    soil = data.get("terrain", {}).get("soil", "muro1997-loose")
    soil_file = SOILS / f"{soil}.toml"
    if isinstance(soil, str) and soil_file.is_file():
        data["terrain"]["soil"] = tomllib.loads(soil_file.read_text())
    return data


def _leaves(data, prefix=()):
    """(path, value) of every key of the nested tables (lists of tables included)."""
    for key, value in data.items():
        path = (*prefix, key)
        yield path, value
        if isinstance(value, dict):
            yield from _leaves(value, path)
        elif isinstance(value, list):
            for index, item in enumerate(value):
                if isinstance(item, dict):
                    yield from _leaves(item, (*path, index))


def _parent(data, path):
    for key in path[:-1]:
        data = data[key]
    return data


REPLACEMENTS = st.one_of(
    st.sampled_from(["0.5 m", "5 cm", "20 %", "pi/36", "__import__('os').system('touch pwned')", "", "nan"]),
    st.sampled_from([-1.0, -1e9, 0.0, 1e300, -1e-300, math.inf, -math.inf, math.nan, 1e6, 10**30, -7]),
    st.sampled_from([True, [], [1, 2, 3], {"x": 1}, {}, ["a"]]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-10**6, 10**6),
    st.text(max_size=8),
)


@st.composite
def mutated_scenes(draw):
    """(TOML text, what was done) for one random mutation of a shipped scene."""
    source = draw(st.sampled_from(SCENES))
    data = _inlined(source)
    kind = draw(st.sampled_from(["delete", "replace", "replace", "replace", "unknown-key", "broken-toml",
                                 "height-map", "scale"]))
    leaves = [path for path, _ in _leaves(data)]
    path = draw(st.sampled_from(leaves))
    parent = _parent(data, path)
    if kind == "delete":
        del parent[path[-1]]
    elif kind == "replace":
        parent[path[-1]] = draw(REPLACEMENTS)
    elif kind == "unknown-key":
        target = parent if isinstance(parent, dict) else data
        target[draw(st.sampled_from(["colour", "slope_degrees", "Length", "cellsize", "__class__"]))] = 1.0
    elif kind == "height-map":
        data["terrain"]["height_map"] = {"file": draw(st.sampled_from(["not-an-image.png", "missing.png",
                                                                       "../../etc/passwd", "text.npy"]))}
    elif kind == "scale":  # a number scaled far out of its range, kept a number
        value = parent[path[-1]]
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            parent[path[-1]] = value * draw(st.sampled_from([-1.0, 1e6, 1e-9, -1e6]))
    try:
        text = tomli_w.dumps(data)
    except (TypeError, ValueError):  # a value TOML cannot hold (tomli_w refuses e.g. None): write it broken
        text = "not [valid toml"
    if kind == "broken-toml":
        cut = draw(st.integers(1, max(1, len(text) - 1)))
        text = text[:cut] + draw(st.sampled_from(["[[", "= =", "\"unterminated", "[terrain]\n[terrain]\n", "\x00"]))
    return text, f"{source.stem}: {kind} {'.'.join(map(str, path))}"


def _write(folder: Path, text: str) -> Path:
    (folder / "not-an-image.png").write_text("this is not an image")
    (folder / "text.npy").write_text("nor is this an array")
    scene = folder / "scene.toml"
    scene.write_text(text)
    return scene


def _check_outcome(code: int, stderr: str, what: str, out: Path) -> None:
    assert code in (0, 2), f"{what}: exit code {code}: {stderr}"
    if code == 2:
        assert "Traceback" not in stderr
        lines = stderr.strip().splitlines()
        start = next(k for k, line in enumerate(lines) if line.startswith("terrasim run:"))
        header = HEADER.match(lines[start])
        if header:
            problems = lines[start + 1:]
            assert len(problems) == int(header["count"]) and all(PROBLEM.match(p) for p in problems), (
                f"{what}: a problem line does not name field, value, range: {stderr!r}")
        else:
            assert MESSAGE.match(lines[start]) and start == len(lines) - 1, (
                f"{what}: message does not name field, value, range: {stderr!r}")
        assert not out.exists(), f"{what}: an invalid scene left an output folder"


@PROFILE
@given(mutation=mutated_scenes())
def test_mutated_scene_is_valid_or_names_the_field(tmp_path_factory, capsys, mutation):
    text, what = mutation
    folder = tmp_path_factory.mktemp("fuzz")
    scene = _write(folder, text)
    out = folder / "out"
    code = main(["run", str(scene), "--check"])
    event(f"{what.split(': ')[1].split(' ')[0]}: exit {code}")  # --hypothesis-show-statistics shows the mix
    _check_outcome(code, capsys.readouterr().err, what, out)
    assert not (Path.cwd() / "pwned").exists() and not (folder / "pwned").exists()  # nothing was evaluated


@hypothesis_profile(40)
@given(mutation=mutated_scenes())
def test_mutated_scene_runs_or_fails_before_any_work(tmp_path_factory, capsys, mutation):
    """The real run on a share of the mutations: what --check accepts runs one step without a traceback, what it
    refuses, the run refuses the same way before creating its output folder."""
    text, what = mutation
    folder = tmp_path_factory.mktemp("fuzzrun")
    scene = _write(folder, text)
    checked = main(["run", str(scene), "--check"])
    capsys.readouterr()
    if checked == 0:
        try:  # keep the run short: a mutation may have made the grid finer or the terrain larger
            cells = load_scene(scene).heights.size
        except Exception as error:  # noqa: BLE001 - --check said valid, so loading must work
            pytest.fail(f"{what}: --check accepted a scene that does not load: {error}")
        if cells > 200_000:
            return
    out = folder / "out"
    code = main(["run", str(scene), "--out", str(out), "--max-steps", "1", "--quiet"])
    stderr = capsys.readouterr().err
    assert code == checked or (checked == 0 and code == 0), f"{what}: --check gave {checked}, run {code}: {stderr}"
    _check_outcome(code, stderr, what, out)
    if code == 0:
        assert (out / "summary.json").is_file()


def test_scene_values_are_data_not_code(tmp_path, capsys):
    """A string that would run code if evaluated is refused as a value, and nothing runs."""
    text = (Path(shipped_scenes()[0])).read_text()
    text = re.sub(r"(?m)^slip = .*$", 'slip = "__import__(\'os\').system(\'touch pwned\')"', text, count=1)
    scene = tmp_path / "scene.toml"
    scene.write_text(text)
    assert main(["run", str(scene), "--check"]) == 2
    assert "drive.slip" in capsys.readouterr().err
    assert not (tmp_path / "pwned").exists() and not Path("pwned").exists()
