"""`terrasim scene-keys`: every key a scene takes, from the schema; docs/scenes.md holds the same table; the keys
listed are the keys --set takes, and an unknown one is refused."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from terrasim.cli import main
from terrasim.cli.scene_keys import generated_part, markdown
from terrasim.scene.files import read_toml
from terrasim.scene.keys import scene_keys
from terrasim.scene.library import scenes_folder
from terrasim.sweep.run import plan

DOC = Path(__file__).resolve().parents[1] / "docs" / "scenes.md"
SECTIONS, KEYS = scene_keys()
LISTED = {k.key for k in KEYS}
INLINE = {"terrain.soil", "vehicle.inline"}  # the sections of the soil and vehicle file tables


def toml_value(value) -> str:
    """A Python value as a TOML inline value, as --set reads it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return json.dumps(value)


def flattened(table: dict, prefix: str = "") -> dict[str, object]:
    """The dotted keys of a parsed TOML file's values (not of its tables), ``[]`` for each table of an array (as the
    reference writes them)."""
    keys = {}
    for name, value in table.items():
        key = f"{prefix}{name}"
        if isinstance(value, dict):
            keys.update(flattened(value, f"{key}."))
            continue
        keys[key] = value
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for item in value:
                keys.update(flattened(item, f"{key}[]."))
    return keys


def test_docs_hold_the_table_the_schema_gives_now():
    """docs/scenes.md's generated part is exactly what the generator writes from today's schema; a key added or
    changed in the schema without `terrasim scene-keys --update docs/scenes.md` fails here."""
    part = generated_part(DOC.read_text(encoding="utf-8"))
    assert part is not None, "docs/scenes.md lost its scene-keys markers"
    assert part == markdown(SECTIONS, KEYS)
    for key in ("terrain.cell_size", "drive.soil_mode", "terrain.features[].height", "sweep.axes.<axis>",
                "terrain.soil.loading.k_c", "vehicle.inline.front_wheel.radius"):
        assert f"| `{key}` |" in part


def test_every_key_says_what_it_is_and_every_number_its_unit():
    assert len(LISTED) == len(KEYS) > 100  # no key twice
    for key in KEYS:
        assert key.meaning, f"{key.key}: no description in the schema"
        if re.search(r"\b(float|integer)\b", key.type):
            assert key.unit, f"{key.key}: a number without a unit in the schema"
    rows = {k.key: k for k in KEYS}
    assert (rows["terrain.cell_size"].unit, rows["terrain.cell_size"].range) == ("m", "(0, 1]")
    assert (rows["run.samples"].default, rows["run.samples"].range) == ("4", "[1, 16]")
    assert rows["drive.layout"].range == "one of: 4WD, RWD, FWD, 4WB, RWB, FWB"
    assert rows["terrain.slope"].range == "(-pi/2, pi/2)" and rows["terrain.slope"].unit == "rad"
    assert rows["terrain.soil.shear.m_c"].unit == "kPa | Pa"  # the soil file's units decide


def _scene_samples():
    """(key, value) for each key of the scene's own tables settable alone on muro1997-4wd: its default, else the
    scene's own value (keys with neither, such as run.start, are not set here)."""
    scene = flattened(read_toml(scenes_folder() / "muro1997-4wd.toml"))
    optional_tables = {k.key for k in KEYS if k.type == "table" and k.default == "unset"}  # height_map: needs file
    samples = []
    for key in KEYS:
        if key.section in INLINE or key.section == "sweep" or "[]" in key.key or key.type.startswith("table") \
                or key.key.rsplit(".", 1)[0] in optional_tables:
            continue
        if key.default not in ("required", "unset", ""):
            samples.append((key.key, key.default))
        elif key.key in scene:
            samples.append((key.key, toml_value(scene[key.key])))
    return samples


@pytest.mark.parametrize("key, value", _scene_samples(), ids=lambda item: str(item))
def test_a_listed_key_is_accepted_by_set(key, value, capsys):
    assert main(["run", "muro1997-4wd", "--check", "--set", f"{key}={value}"]) == 0, capsys.readouterr().err
    assert "muro1997-4wd: valid" in capsys.readouterr().out


def test_the_sweep_keys_are_accepted_by_set():
    """What `terrasim sweep` checks before any work (sweep.run.plan), with each [sweep] key set to its default or to
    sweep-coarse's own value; an axis as an array and as each kind of range."""
    coarse = flattened(read_toml(scenes_folder() / "sweep-coarse.toml"))
    tried = 0
    for key in (k for k in KEYS if k.section == "sweep" and "<" not in k.key):
        value = key.default if key.default not in ("required", "unset", "") else coarse.get(key.key)
        if value is not None:
            value = value if isinstance(value, str) else toml_value(value)
            plan("sweep-coarse", ["terrain.cell_size=0.015", f"{key.key}={value}"])
            tried += 1
    assert tried >= 6
    ranges = sorted(k.key.rsplit(".", 1)[1] for k in KEYS if k.key.startswith("sweep.axes.<axis>."))
    assert ranges == ["count", "start", "step", "stop"]
    for axis in ("slip=[0.1, 0.2]", "slip={start=0.1, stop=0.3, step=0.1}", "slip={start=0.1, stop=0.3, count=3}"):
        assert plan("sweep-coarse", ["terrain.cell_size=0.015", f"sweep.axes.{axis}"]).scenario_count > 1


def test_every_key_of_the_shipped_files_is_listed():
    """The scenes, soils and vehicles that ship name no key the reference lacks: soil and vehicle files under the
    inline tables' keys, a sweep's axes under sweep.axes.<axis>."""
    found = set()
    for path in sorted(scenes_folder().glob("*.toml")):
        for key in flattened(read_toml(path)):
            # an axis is a name (a vehicle sweep's) or a scene key (a traverse sweep's "terrain.slope"), with a
            # range's keys under it
            found.add(re.sub(r"^sweep\.axes\.(.+?)(\.(start|stop|step|count))?$", r"sweep.axes.<axis>\2", key))
    for folder, prefix in (("soils", "terrain.soil."), ("vehicles", "vehicle.inline.")):
        for path in sorted((scenes_folder() / folder).glob("*.toml")):
            found |= {prefix + key for key in flattened(read_toml(path))}
    found = {key for key in found if not key.startswith("sweep.points[].")}  # a point's keys are axis names
    assert found - LISTED == set()
    assert len(found & LISTED) > 70


def test_inline_tables_and_arrays_of_tables_from_the_shipped_files_are_accepted_by_set(capsys):
    """The keys listed under terrain.soil, vehicle.inline, terrain.patches[] and terrain.features[], set as whole
    tables (a library soil and vehicle, a shipped scene's patch and ditch) on muro1997-4wd."""
    soil = read_toml(scenes_folder() / "soils" / "soft-sand.toml")
    vehicle = read_toml(scenes_folder() / "vehicles" / "muro1997.toml")
    patches = read_toml(scenes_folder() / "rwd-soft-patch.toml")["terrain"]["patches"]
    features = read_toml(scenes_folder() / "fwb-descent.toml")["terrain"]["features"]
    for key, value in (("terrain.soil", soil), ("vehicle.inline", vehicle), ("terrain.patches", patches),
                       ("terrain.features", features)):
        assert main(["run", "muro1997-4wd", "--check", "--set", f"{key}={toml_value(value)}"]) == 0, key
        assert "valid" in capsys.readouterr().out


@pytest.mark.parametrize("key", ["terrain.slope_degrees=5", "run.sample=4", "vehicle.colour=\"red\""])
def test_an_unknown_key_is_refused_with_exit_2(key, capsys):
    name = key.split("=")[0]
    assert name not in LISTED
    assert main(["run", "muro1997-4wd", "--check", "--set", key]) == 2
    error = capsys.readouterr().err
    assert f"{name} = " in error and "no such field (unknown key)" in error


def test_the_command_prints_a_table_markdown_and_json(tmp_path):
    def printed(*arguments):
        done = subprocess.run([sys.executable, "-m", "terrasim", "scene-keys", *arguments], capture_output=True,
                              text=True, env={**os.environ, "COLUMNS": "80"}, timeout=120, check=False)
        assert done.returncode == 0, done.stderr
        return done.stdout

    table = printed()
    assert "…" not in table and "terrain.cell_size" in table and "[low, high]" in table  # plain text, not markup
    assert printed("--format", "markdown") == markdown(SECTIONS, KEYS)
    data = json.loads(printed("--format", "json"))
    assert [row["key"] for row in data["keys"]] == [k.key for k in KEYS]
    assert [s["name"] for s in data["sections"]][:3] == ["scene", "terrain", "terrain.soil"]
    copy = tmp_path / "scenes.md"
    copy.write_text(DOC.read_text(encoding="utf-8").replace("| `terrain.length` |", "| `terrain.len` |"))
    printed("--update", str(copy))
    assert copy.read_text(encoding="utf-8") == DOC.read_text(encoding="utf-8")  # regenerated, the rest kept
    (tmp_path / "plain.md").write_text("# no markers\n")
    assert main(["scene-keys", "--update", str(tmp_path / "plain.md")]) == 2


def test_the_example_scene_of_the_docs_is_valid(tmp_path, capsys):
    example = re.search(r"## Example.*?```toml\n(.*?)```", DOC.read_text(encoding="utf-8"), re.DOTALL).group(1)
    (tmp_path / "example.toml").write_text(example)
    assert main(["run", str(tmp_path / "example.toml"), "--check"]) == 0
    assert "4wd-bump-and-patch: valid" in capsys.readouterr().out
