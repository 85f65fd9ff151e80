"""Every shipped scene: it validates, runs a few steps on CPU through ``terrasim run``, and its outputs load back.
Bad scenes fail before any work, naming the field."""

from __future__ import annotations

import json

import numpy as np
import pytest

from terrasim.cli import main
from terrasim.scene.scene import load_scene, shipped_scenes
from terrasim.simulation.outputs import read_run

SCENES = [path.stem for path in shipped_scenes()]


def test_the_required_scenes_ship():
    """The paper's six layouts, a 4WD on a steepening slope, an RWD over a soft patch, an FWB going down."""
    required = {f"muro1997-{k}" for k in ("4wd", "rwd", "fwd", "4wb", "rwb", "fwb")}
    required |= {"4wd-steepening-slope", "rwd-soft-patch", "fwb-descent"}
    assert required <= set(SCENES)


@pytest.mark.parametrize("name", SCENES)
def test_scene_runs_and_its_outputs_load(tmp_path, name):
    out = tmp_path / name
    assert main(["run", name, "--out", str(out), "--max-steps", "3", "--quiet"]) == 0
    run = read_run(out)
    assert run["summary"]["complete"] and run["summary"]["status"] in ("max-steps", "immobilised")
    series = run["timeseries"]
    assert len(series) == 4 and (series["status"] == "ok").all()
    assert np.all(np.isfinite(series[["front_load_N", "rear_load_N", "effective_effort_N"]].to_numpy()))
    terrain = run["terrain"]
    assert terrain["height_m"].shape == terrain["rut_depth_m"].shape == terrain["sinkage_max_m"].shape
    assert float(terrain["cell_size_m"]) == load_scene(name).spec.terrain.cell_size
    assert run["frames"]["height_m"].ndim == 3 and len(run["frames"]["time_s"]) == run["frames"]["height_m"].shape[0]


def test_same_scene_same_backend_same_results(tmp_path):
    for folder in ("a", "b"):
        assert main(["run", "muro1997-rwd", "--out", str(tmp_path / folder), "--max-steps", "4", "--quiet"]) == 0
    a, b = read_run(tmp_path / "a"), read_run(tmp_path / "b")
    columns = ["front_load_N", "sinkage_front_m", "sinkage_rear_m", "effective_effort_N"]
    np.testing.assert_array_equal(a["timeseries"][columns].to_numpy(), b["timeseries"][columns].to_numpy())
    np.testing.assert_array_equal(a["terrain"]["height_m"], b["terrain"]["height_m"])


def _scene_with(tmp_path, text_changes: dict, name="muro1997-4wd"):
    path = load_scene(name).source
    text = open(path).read()
    for old, new in text_changes.items():
        assert old in text, old
        text = text.replace(old, new)
    target = tmp_path / "scene.toml"
    target.write_text(text)
    return target


@pytest.mark.parametrize("changes, field", [
    ({"cell_size = 0.005": "cell_sise = 0.005"}, "terrain.cell_sise"),
    ({"cell_size = 0.005": 'cell_size = "5 mm"'}, "terrain.cell_size"),
    ({"slip = 0.2": "slip = 1.5"}, "drive.slip"),
    ({"eccentricity = -0.1": "eccentricity = -0.5"}, "vehicle.eccentricity"),
    ({"length = 2.9": "length = 0.5"}, "terrain.length"),
    ({'layout = "4WD"': 'layout = "AWD"'}, "drive.layout"),
    ({"distance = 2.0": "distance = 20.0"}, "run.distance"),
])
def test_bad_scene_exits_2_naming_the_field_before_any_work(tmp_path, capsys, changes, field):
    scene = _scene_with(tmp_path, changes)
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 2
    assert field in capsys.readouterr().err
    assert not out.exists()


def test_height_map_that_does_not_load_is_named(tmp_path, capsys):
    (tmp_path / "map.png").write_text("not an image")
    scene = _scene_with(tmp_path, {'soil = "muro1997-loose"': 'soil = "muro1997-loose"\nheight_map = { file = "map.png" }'})
    assert main(["run", str(scene), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert "terrain.height_map.file" in capsys.readouterr().err


def test_height_map_and_override_are_applied(tmp_path):
    import cv2

    ramp = np.tile(np.linspace(0, 255, 64, dtype=np.uint8), (8, 1))
    cv2.imwrite(str(tmp_path / "ramp.png"), ramp)
    scene = _scene_with(tmp_path, {'soil = "muro1997-loose"': 'soil = "muro1997-loose"\nheight_map = { file = "ramp.png", scale = 0.02 }'})
    loaded = load_scene(scene, ["vehicle.eccentricity=0.05", "drive.slip=0.3"])
    assert loaded.vehicle.eccentricity == 0.05 and loaded.spec.drive.slip == 0.3
    assert loaded.heights[:, 0].max() < 0.001 and abs(loaded.heights[:, -1].mean() - 0.02) < 0.001


def test_summary_carries_the_scene_and_versions(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "muro1997-4wd", "--out", str(out), "--max-steps", "2", "--quiet",
                 "--set", "vehicle.eccentricity=-0.05"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scene"]["content"]["vehicle"]["eccentricity"] == -0.05
    assert summary["versions"]["terrasim"] and summary["backend"]["name"] == "warp"
    assert len(summary["scene"]["hash"]) == 64
