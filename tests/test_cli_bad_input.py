"""Bad input on the command line: every command refuses it before the work, with exit code 2 and a message that
names the field, the value and what is accepted; an outcome the physics cannot reach is a result that says so; a
defect of ours is one line, not a traceback. (Scene files: test_fuzz_scenes.py; the analytic API:
test_analytic_bad_input.py.)"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from terrasim import io
from terrasim.cli import main
from terrasim.errors import InputError

SWEEP = "sweep-coarse"
CURVES = Path(__file__).resolve().parents[1] / "scenes" / "curves" / "muro1997-front-synthetic.csv"


@pytest.mark.parametrize("axis, value, accepted", [
    ("eccentricity", "[5.0]", "accepted <= 0.3, as the scene's vehicle.eccentricity"),
    ("slope", "[1.6]", "accepted < 1.5708"),
    ("pull_height", "[-3.0]", "accepted >= 0"),
    ("weight", "[0.0]", "accepted > 0"),
    ("eccentricity", '["abc"]', "accepted a number"),
    ("cell_size", "[0.5]", "accepted a number in (0, 0.03]"),  # the grid wheel's R/5
    ("samples", "[0]", "accepted >= 1"),
    ("samples", "[2.5]", "accepted an integer"),
    ("backend", '["cuda"]', "accepted one of 'numpy', 'warp' or 'taichi'"),
    ("soil_mode", '["foo"]', "accepted one of 'paper' or 'memory'"),
    ('"soil.n"', "[-1.0]", "accepted a number in (0, 2]"),
    ("load", "[-5.0]", "accepted a number > 0"),
])
def test_a_sweep_axis_value_out_of_range_is_refused_before_any_scenario(tmp_path, capsys, axis, value, accepted):
    """The scene field's own rules (as ``terrasim run`` applies them), not a row of errors after the work."""
    out = tmp_path / "sweep"
    assert main(["sweep", SWEEP, "--out", str(out), "--quiet", "--set", f"sweep.axes.{axis}={value}"]) == 2
    error = capsys.readouterr().err
    assert f"sweep.axes.{axis.strip(chr(34))} = " in error and accepted in error
    assert not out.exists()


def test_sweep_step_ranges_and_chunk_sizes_are_bounded(tmp_path, capsys):
    out = str(tmp_path / "sweep")
    assert main(["sweep", SWEEP, "--out", out, "--set", "sweep.axes.slope={start=0, stop=0.5, step=1e-8}"]) == 2
    assert "more than 100000 values" in capsys.readouterr().err
    assert main(["sweep", SWEEP, "--out", out, "--chunk-size", "0"]) == 2
    assert "--chunk-size = 0" in capsys.readouterr().err


def test_a_sweep_and_a_run_never_share_a_folder(tmp_path, capsys):
    run_folder = tmp_path / "run"
    run_folder.mkdir()
    (run_folder / "terrain_final.npz").write_bytes(b"")  # what marks a run's folder
    assert main(["sweep", SWEEP, "--out", str(run_folder), "--quiet"]) == 2
    assert "not one holding a terrasim run" in capsys.readouterr().err
    sweep_folder = tmp_path / "sweep"
    sweep_folder.mkdir()
    (sweep_folder / "manifest.json").write_text("{}")
    assert main(["run", "muro1997-4wd", "--out", str(sweep_folder), "--quiet"]) == 2
    assert "not one holding a terrasim sweep" in capsys.readouterr().err


def test_resuming_a_folder_that_holds_another_scenes_run_is_refused(tmp_path, capsys):
    """Not re-run over it silently: a plain run overwrites a finished run, --resume only continues its own."""
    folder = tmp_path / "other"
    folder.mkdir()
    io.write_json(folder / "summary.json", {"complete": True, "scene": {"name": "muro1997-rwd", "hash": "0" * 64}})
    assert main(["run", "muro1997-4wd", "--out", str(folder), "--resume", "--quiet"]) == 2
    assert "muro1997-rwd's" in capsys.readouterr().err


@pytest.mark.parametrize("arguments, field", [
    (["wheel", "--slip", "0:nan:0.01"], "--slip"),
    (["wheel", "--slip", "0:inf:0.1"], "--slip"),
    (["wheel", "--slip", "0:0.4:1e-9"], "--slip"),  # 4e8 points: a hang, not a curve
    # 1 um cells need more memory than any machine has (26 TiB for NumPy's window, 6 TiB of the rig's terrain); at
    # 10 um the rig's 63 GiB fit the GPU machine's 128 GiB host, which then ran 30 000 steps of a 6e8-cell window
    (["wheel", "--model", "grid", "--backend", "numpy", "--cell-size", "1e-6"], "--cell-size"),
    (["rig", "--cell-size", "1e-6", "--slip", "0.1"], "--cell-size"),  # the rig names its options, not its arguments
    (["rig", "--distance", "500", "--slip", "0.1"], "--distance"),
    (["run", "muro1997-4wd", "--max-steps", "-1"], "--max-steps"),
    (["run", "muro1997-4wd", "--checkpoint-every", "0"], "--checkpoint-every"),
    (["optimise", "muro1997-4wd", "--compare-grid", "0"], "--compare-grid"),  # before the search: see below
    (["optimise", "muro1997-4wd", "--over", "pull_height", "--bounds", "pull_height=-5:100"], "--bounds pull_height"),
    (["optimise", "muro1997-4wd", "--bounds", "eccentricity=-inf:inf"], "--bounds eccentricity"),
    (["identify", str(CURVES), "--fit", "k_c,k_c"], "--fit"),
    (["wheel", "--soil", "nosuch.toml"], "--soil"),
])
def test_bad_options_exit_2_before_the_work(tmp_path, capsys, arguments, field):
    out = tmp_path / "out"
    assert main([*arguments, "--out", str(out)]) == 2
    assert f"{field} = " in capsys.readouterr().err
    assert not out.exists()


def test_an_output_path_that_is_a_file_is_refused_before_the_work(tmp_path, capsys):
    target = tmp_path / "a_file"
    target.write_text("")
    assert main(["wheel", "--slip", "0.1", "--skid", "-0.1", "--out", str(target)]) == 2
    assert "this path is a file" in capsys.readouterr().err


def test_a_defect_is_one_line_not_a_traceback(monkeypatch, capsys):
    import terrasim.cli.doctor as doctor

    monkeypatch.delenv("TERRASIM_DEBUG", raising=False)
    monkeypatch.setattr(doctor, "run", lambda args: 1 / 0)
    assert main(["doctor"]) == 1
    error = capsys.readouterr().err
    assert "internal error: ZeroDivisionError" in error and "Traceback" not in error
    monkeypatch.setenv("TERRASIM_DEBUG", "1")
    with pytest.raises(ZeroDivisionError):
        main(["doctor"])


def test_json_outputs_hold_no_bare_nan(tmp_path):
    """A quantity a solve does not have is null (strict JSON), not NaN or Infinity, nested or as numpy."""
    import numpy as np

    path = io.write_json(tmp_path / "x.json", {"a": float("nan"), "b": [1.0, np.float32("inf")], "c": np.array([2.0, np.nan])})
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": None, "b": [1.0, None], "c": [2.0, None]}


def test_a_terrain_too_fine_for_memory_is_an_input_error_before_it_is_allocated():
    from terrasim.kernels.registry import get_backend
    from terrasim.kernels.terrain import build_terrain
    from terrasim.scene import load_soil

    with pytest.raises(InputError, match=r"terrain.cell_size = 1e-05.*fits in memory"):
        build_terrain(get_backend("numpy"), length=1.0, width=1.0, cell_size=1e-5, soils=[load_soil("front")])


def test_a_terrain_too_large_for_the_gpu_is_refused_before_it_is_allocated(monkeypatch):
    """On a GPU the grids live in its memory (48 B a cell and world), which may hold less than the host: a terrain past
    0.8 of it is refused naming the cell size, counting every world, before any array is made on the device."""
    from terrasim.kernels.memory import DEVICE_BYTES_PER_CELL
    from terrasim.kernels.registry import get_backend
    from terrasim.kernels.terrain import build_terrain
    from terrasim.scene import load_soil

    backend, soil = get_backend("numpy"), load_soil("front")
    monkeypatch.setattr(backend, "device_memory", lambda: 64 * 2**20)  # a 64 MiB GPU: a 51.2 MiB limit
    one_world = np.zeros((1000, 1000))  # 1 m x 1 m at 1 mm: 45.8 MiB a world
    assert 1e6 * DEVICE_BYTES_PER_CELL < 0.8 * 64 * 2**20 < 2e6 * DEVICE_BYTES_PER_CELL
    model, state = build_terrain(backend, length=1.0, width=1.0, cell_size=1e-3, soils=[soil], height=one_world)
    assert state.worlds == 1
    with pytest.raises(InputError, match=r"terrain.cell_size = 0.001: .*1000 x 1000 cells, 2 worlds\) on numpy.*"
                                         r"need 91.6 MiB, the limit is 51.2 MiB"):
        build_terrain(backend, length=1.0, width=1.0, cell_size=1e-3, soils=[soil], height=np.stack([one_world] * 2))


def test_a_backend_reports_its_gpu_memory_only_on_cuda(backend):
    memory = backend.device_memory()
    if "cuda" in backend.describe():
        assert memory > 2**30  # every CUDA GPU we run on has more than 1 GiB
    else:
        assert memory is None


def test_a_quoted_override_key_is_one_key():
    from terrasim.scene.scene import parse_override

    assert parse_override('sweep.axes."soil.n"=[0.3]') == (["sweep", "axes", "soil.n"], [0.3])
    with pytest.raises(InputError, match="dotted key"):
        parse_override("a..b=1")


def test_optimise_says_when_no_design_climbs(tmp_path, capsys):
    """A slope beyond every design's beta_max: the least bad design, and a verdict that says it cannot climb."""
    assert main(["optimise", "muro1997-4wd", "--out", str(tmp_path), "--set", "terrain.slope=0.7"]) == 0
    result = json.loads((tmp_path / "optimise.json").read_text())
    assert result["objective_N"] < 0.0 and result["verdict"] == "cannot climb"
    assert "verdict: cannot climb" in capsys.readouterr().err


def test_beta_max_without_a_crossing_says_why():
    import pandas as pd

    from terrasim.sweep.derive import beta_max

    table = pd.DataFrame({"layout": ["4WD"] * 3, "slope": [0.0, 0.02, 0.04], "max_tractive_effort_N": [900., 600., 300.]})
    row = beta_max(table).iloc[0]
    assert math.isnan(row["beta_max"]) and "above 0.04 rad" in row["note"]


def test_a_bad_grid_step_is_refused_before_the_search(monkeypatch, tmp_path, capsys):
    import terrasim.design.optimise as optimise

    def no_search(*args, **kwargs):
        raise AssertionError("the search ran before --compare-grid was checked")

    monkeypatch.setattr(optimise, "optimise", no_search)
    assert main(["optimise", "muro1997-4wd", "--compare-grid", "0", "--out", str(tmp_path / "o")]) == 2
    assert "--compare-grid = 0.0" in capsys.readouterr().err


def test_a_sweep_layout_or_backend_in_any_case_still_runs(tmp_path):
    """The checks take the spellings the solvers take ("4wd", "NumPy"), as before they existed."""
    from terrasim.sweep.run import plan

    sweep = plan(SWEEP, ["sweep.axes.layout=['4wd', 'Rwd']", "sweep.axes.backend=['NumPy']"])
    assert sweep.scenario_count > 0


def test_a_sweep_with_failed_rows_exits_1_with_one_line_a_chunk(monkeypatch, tmp_path, capsys):
    """A solver failure is a row of status error (the sweep goes on), one stderr line a chunk, and exit code 1."""
    import terrasim.sweep.evaluate as evaluate

    def broken(*args, **kwargs):
        raise RuntimeError("a solver that broke")

    monkeypatch.delenv("TERRASIM_DEBUG", raising=False)
    monkeypatch.setattr(evaluate, "_solve", broken)
    out = tmp_path / "sweep"
    assert main(["sweep", SWEEP, "--out", str(out), "--quiet", "--set", "sweep.models=['analytic']",
                 "--set", "sweep.axes.layout=['4WD']"]) == 1
    error = capsys.readouterr().err
    assert "chunk 0, analytic model: RuntimeError: a solver that broke" in error and "Traceback" not in error
    assert "status 'error'" in error


def test_wheel_curves_without_a_single_solved_point_exit_1(tmp_path, capsys):
    """100 kN on one wheel sinks it past its radius at every slip: the table says so, and so does the exit code;
    the towed wheel, unsolved too, is reported as such, not with a skid it never had."""
    assert main(["wheel", "--load", "1e5", "--slip", "0.1", "--skid", "-0.1", "--out", str(tmp_path / "w")]) == 1
    printed = capsys.readouterr()
    assert "no point solved" in printed.err
    assert "towed wheel not solved" in printed.out and "towed skid" not in printed.out


def test_identify_on_curves_no_soil_can_give_ends_without_a_traceback(tmp_path, capsys):
    """All-zero sinkages: no soil reproduces them, the model's derivatives are not finite there. The fit ends with
    its result written (converged or not: exit 0 or 1), never a NaN error from the least-squares solver."""
    curves = tmp_path / "zero.csv"
    rows = [f"{slip:.2f},1470,0.12,0.15,0.0" for slip in np.linspace(-0.3, 0.4, 15)]
    curves.write_text("slip,load,width,radius,sinkage\n" + "\n".join(rows) + "\n")
    code = main(["identify", str(curves), "--out", str(tmp_path / "fit"), ])
    error = capsys.readouterr().err
    assert code in (0, 1) and "internal error" not in error and "Traceback" not in error
    assert json.loads((tmp_path / "fit" / "identify.json").read_text())["rms_residual"] is not None


def test_an_input_error_shows_numpy_values_as_plain_numbers():
    """The user typed 1.5, not np.float64(1.5): NumPy scalars and arrays are shown as the numbers they hold."""
    assert str(InputError("slip", np.float64(1.5), "in (-1, 1)")) == "slip = 1.5: accepted in (-1, 1)"
    assert str(InputError("samples", np.int32(0), ">= 1")) == "samples = 0: accepted >= 1"
    pair = (np.float64(0.25), np.array([1.0, 2.0]))
    assert str(InputError("x", pair, "...")) == "x = (0.25, [1.0, 2.0]): accepted ..."


@pytest.mark.parametrize("override, expected", [
    ("drive.slip=1.5", "drive.slip = 1.5: accepted < 1"),
    ("drive.slip=-1.5", "drive.slip = -1.5: accepted > -1"),
    ("vehicle.eccentricity=0.5", "vehicle.eccentricity = 0.5: accepted <= 0.3"),
    ("vehicle.eccentricity='abc'", "vehicle.eccentricity = 'abc': accepted a number"),
    ("drive.layout='AWD'", "drive.layout = 'AWD': accepted one of '4WD', 'RWD', 'FWD', '4WB', 'RWB' or 'FWB'"),
    ("drive.slip=-0.2", "drive = '{...}': accepted slips in [0, 1) for 4WD, a driving layout (got [-0.2])"),
    ("terrain.slope_deg=5",
     "terrain = '{...}': accepted one of slope, slope_deg, slope_profile (got slope, slope_deg)"),
])
def test_a_scene_field_out_of_range_says_what_is_accepted_in_words_that_read_after_accepted(capsys, override,
                                                                                               expected):
    """Each problem line reads "FIELD = VALUE: accepted WHAT", WHAT a phrase (< 1), not pydantic's "less than 1"."""
    assert main(["run", "muro1997-4wd", "--check", "--set", override]) == 2
    assert f"  {expected}\n" in capsys.readouterr().err


def test_run_check_makes_the_memory_checks_the_run_makes_and_the_run_makes_them_before_any_output(
        monkeypatch, tmp_path, capsys):
    """On a machine of 4 GiB (limit 3.2 GiB), 0.1 mm cells over muro1997-4wd's 2.9 x 0.16 m need 4.8 GiB: --check
    refuses it as the run does (it said "valid"), and the run refuses it before its folder or a progress line."""
    from terrasim.kernels import memory

    monkeypatch.setattr(memory, "physical_memory", lambda: 4.0 * 2**30)
    expected = ("terrain.cell_size = 0.0001: accepted a value for which a 2.9 x 0.16 m terrain (29000 x 1600 cells) "
                "fits in memory: it would need 4.8 GiB, the limit is 3.2 GiB")
    assert main(["run", "muro1997-4wd", "--check", "--set", "terrain.cell_size=1e-4"]) == 2
    printed = capsys.readouterr()
    assert expected in printed.err and "valid" not in printed.out
    out = tmp_path / "run"
    assert main(["run", "muro1997-4wd", "--out", str(out), "--set", "terrain.cell_size=1e-4"]) == 2
    printed = capsys.readouterr()
    assert expected in printed.err and "step" not in printed.err + printed.out
    assert not out.exists()


def test_run_check_validates_the_run_options_too(capsys):
    assert main(["run", "muro1997-4wd", "--check", "--max-steps", "0"]) == 2
    assert "--max-steps = 0: accepted a number >= 1" in capsys.readouterr().err


@pytest.mark.parametrize("arguments, expected", [
    (["run", "muro1997-4wd", "--device", "cuda:0"], "--device = 'cuda:0'"),
    (["run", "muro1997-4wd", "--set", 'run.device="cuda"'], "run.device = 'cuda'"),
    (["sweep", SWEEP, "--device", "cuda", "--quiet"], "--device = 'cuda'"),
    (["rig", "--device", "cuda:0", "--quiet"], "--device = 'cuda:0'"),
    (["wheel", "--model", "grid", "--device", "cuda:0"], "--device = 'cuda:0'"),
])
def test_a_cuda_device_this_machine_lacks_is_invalid_input_before_any_work(monkeypatch, tmp_path, capsys, arguments,
                                                                           expected):
    """Exit 2 (it was 1, "failed"), naming the option or scene field, the value and what this machine has; a
    machine without a GPU is simulated (its driver reports 0 devices), so the test runs the same on one with."""
    from terrasim.kernels import registry

    monkeypatch.setattr(registry, "cuda_device_count", lambda: 0)
    out = tmp_path / "out"
    assert main([*arguments, "--out", str(out)]) == 2
    assert f"invalid input: {expected}: accepted cpu (no CUDA device on this machine)\n" in capsys.readouterr().err
    assert not out.exists()


def _curves_with(tmp_path, bad_row: str) -> Path:
    """The shipped curves (a comment block, the header, 135 rows) with data row 6 replaced by ``bad_row``."""
    lines = CURVES.read_text().splitlines()
    header = next(k for k, line in enumerate(lines) if line.startswith("slip,"))
    lines[header + 6] = bad_row
    path = tmp_path / "curves.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_identify_names_the_line_the_column_and_the_value_of_a_bad_slip(tmp_path, capsys):
    """Slip 1.5 on line 10 (data row 6): that line and value, not row 0's slip of -0.3 as np.float64(-0.3)."""
    path = _curves_with(tmp_path, "1.5,1000,0.08,0.15,-200.0,0.02,-20.0")
    line = path.read_text().splitlines().index("1.5,1000,0.08,0.15,-200.0,0.02,-20.0") + 1
    assert main(["identify", str(path), "--out", str(tmp_path / "fit")]) == 2
    error = capsys.readouterr().err
    assert f"{path} line {line}: slip = 1.5: accepted in (-1, 1)\n" in error
    assert "np.float64" not in error and not (tmp_path / "fit").exists()


def test_identify_refuses_a_nan_unless_asked_to_skip_its_row(tmp_path, capsys):
    """A NaN was dropped silently; now it is refused by line and column, or, with --skip-bad-rows, left out and
    counted, in the output and in identify.json."""
    path = _curves_with(tmp_path, "0.05,1000,0.08,0.15,nan,0.02,-20.0")
    line = path.read_text().splitlines().index("0.05,1000,0.08,0.15,nan,0.02,-20.0") + 1
    assert main(["identify", str(path), "--out", str(tmp_path / "fit")]) == 2
    assert f"{path} line {line}: effective_force = nan: accepted a finite number (SI)\n" in capsys.readouterr().err
    assert main(["identify", str(path), "--out", str(tmp_path / "fit"), "--skip-bad-rows"]) == 0
    assert (f"skipped 1 row with a bad value (--skip-bad-rows): {path} line {line}: effective_force = nan"
            in capsys.readouterr().err)
    report = json.loads((tmp_path / "fit" / "identify.json").read_text())
    assert report["skipped_rows"] == [{"row": f"{path} line {line}: effective_force", "value": "nan",
                                       "accepted": "a finite number (SI)"}]
    assert len((tmp_path / "fit" / "fit.csv").read_text().splitlines()) == 1 + 134  # a header, 135 rows but one


ANALYTIC_SWEEP = ["--set", "sweep.models=['analytic']", "--set", "sweep.axes.layout=['4WD']"]


def test_a_ray_sweep_without_ray_is_refused_before_anything_is_written(monkeypatch, tmp_path, capsys):
    """Ray is a test extra, so its absence is simulated (its import fails). The refusal names --executor (exit 2)
    and leaves no folder: the retry into the same folder, locally, runs (it was refused: a manifest.json was left)."""
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    out = tmp_path / "sweep"
    assert main(["sweep", SWEEP, "--out", str(out), "--quiet", "--executor", "ray", *ANALYTIC_SWEEP]) == 2
    assert ("invalid input: --executor = 'ray': accepted local, or ray once Ray is installed (pip install "
            "'terrasim[cluster]'; it is not installed here)") in capsys.readouterr().err
    assert not out.exists()
    assert main(["sweep", SWEEP, "--out", str(out), "--quiet", *ANALYTIC_SWEEP]) == 0


def test_a_resume_with_another_chunk_size_says_that_is_what_differs(tmp_path, capsys):
    """It said the folder "holds a sweep of another scene or spec". Chunks are what a resume continues (and a grid
    chunk's numbers depend on its batch in their last bits), so the chunk size is refused by name, with the folder's;
    any other difference is named too."""
    out = tmp_path / "sweep"
    assert main(["sweep", SWEEP, "--out", str(out), "--quiet", "--chunk-size", "16", *ANALYTIC_SWEEP]) == 0
    capsys.readouterr()
    assert main(["sweep", SWEEP, "--out", str(out), "--quiet", "--resume", "--chunk-size", "8", *ANALYTIC_SWEEP]) == 2
    assert (f"invalid input: --chunk-size = 8: accepted 16, the chunk size of the sweep in {out} (a resume continues "
            "its chunks), or a new --out for chunks of 8\n") in capsys.readouterr().err
    assert main(["sweep", SWEEP, "--out", str(out), "--quiet", "--resume", *ANALYTIC_SWEEP,
                 "--set", "sweep.chunk_size=8"]) == 2  # the scene's own chunk size: its field
    assert "invalid input: sweep.chunk_size = 8: accepted 16, the chunk size" in capsys.readouterr().err
    assert main(["sweep", SWEEP, "--out", str(out), "--quiet", "--resume", "--chunk-size", "16", *ANALYTIC_SWEEP,
                 "--set", "sweep.axes.slope=[0.1]"]) == 2
    assert "(this one holds a sweep that differs in sweep.axes; without --resume" in capsys.readouterr().err
    assert main(["sweep", SWEEP, "--out", str(out), "--quiet", "--resume", "--chunk-size", "16", *ANALYTIC_SWEEP,
                 "--set", "vehicle.weight=6000"]) == 2
    assert ("(this one holds a sweep that differs in the scene ('sweep-coarse': its file or its --set overrides); "
            "without --resume" in capsys.readouterr().err)


def test_a_run_that_ends_before_its_steady_state_says_how_far_it_went_and_where_that_state_begins(tmp_path,
                                                                                                  capsys):
    """0.2 m of muro1997-4wd: the note gave the second half's start (0.1 m) as the distance travelled."""
    out = tmp_path / "run"
    assert main(["run", "muro1997-4wd", "--out", str(out), "--quiet", "--set", "run.distance=0.2"]) == 0
    results = json.loads((out / "summary.json").read_text())["results"]
    assert results["steady_reached"] is False and results["distance_m"] == pytest.approx(0.2)
    settled = 2.0 * 0.5 + 0.15  # 2 D + R of Table 2's vehicle: the rear wheel in the front wheel's steady rut
    assert (f"note: the run ended at 0.200 m travelled, before its steady state (from {settled:.3f} m, the rear wheel "
            "in the front wheel's steady rut): the steady values above are the means from 0.100 m, start-up "
            "included\n") in capsys.readouterr().out
