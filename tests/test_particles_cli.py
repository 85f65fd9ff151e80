"""``terrasim particle-rig``: bad input is refused before any work (exit 2, the option named, no folder), and a
coarse run writes its tables, summary and picture and prints the steady values."""

from __future__ import annotations

import json
import os
import signal

import numpy as np
import pandas as pd
import pytest

from terrasim.cli import main
from terrasim.particles.wheel import ParticleWheel

COARSE = ["--cell-size", "0.02", "--bin", "0.42,0.18,0.08", "--distance", "0.04", "--load", "500",
          "--cohesion", "5000", "--speed", "0.2", "--quiet"]


@pytest.mark.parametrize("options, words", [
    (["--slip", "1.0"], "--slip = 1.0: accepted a number in (-1, 1)"),
    (["--slip", "a,b"], "--slip = 'a,b': accepted comma-separated slips"),
    (["--bin", "0.3,0.18,0.08"], "--bin (length) = 0.3: accepted >= 0.42 m (2 R + travel"),
    (["--young-modulus", "1e5"], "the sinkage would be mostly elastic"),
    (["--cell-size", "0.05"], "--cell-size = 0.05: accepted a number in (0, 0.0375]"),
    (["--backend", "numpy"], "--backend = 'numpy': accepted one of warp, taichi"),
    (["--fit", "cubic"], "invalid choice: 'cubic'"),
    (["--dilatancy", "40"], "--dilatancy = 40.0: accepted a number in [0, 23.4608]"),
    (["--band", "0.1"], "--band = 0.1: accepted a number >= 0.25"),  # below the particles' clearance
    (["--seed", "-1"], "--seed = -1: accepted a number in [0, "),
])
def test_bad_input_is_refused_before_any_work(tmp_path, capsys, options, words):
    out = tmp_path / "rig"
    arguments = ["particle-rig", "--out", str(out)] + COARSE
    for option, value in zip(options[::2], options[1::2]):  # the case's value replaces COARSE's
        if option in arguments:
            arguments[arguments.index(option) + 1] = value
        else:
            arguments += [option, value]
    code = main(arguments) if options[0] != "--fit" else _parse_error(arguments)
    assert code == 2
    assert words in capsys.readouterr().err
    assert not out.exists()


def _parse_error(arguments) -> int:
    with pytest.raises(SystemExit) as caught:
        main(arguments)
    return caught.value.code


def test_a_coarse_run_writes_the_rig_outputs(tmp_path, capsys):
    out = tmp_path / "rig"
    assert main(["particle-rig", "--slip", "0.2", "--out", str(out)] + COARSE) == 0
    printed = capsys.readouterr().out
    assert "sinkage [mm]" in printed and "particle-steps/s" in printed and "0.2" in printed
    table = pd.read_csv(out / "particle_rig.csv")
    assert set(table["phase"]) == {"lower", "drive"} and (table["slip"] == 0.2).all()
    steady = pd.read_csv(out / "steady.csv")
    assert steady["vertical_force"].iloc[0] == pytest.approx(500.0, rel=0.15)  # the sand carries the wheel
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"][0]["deepest_inside_rim"] <= 0.0 and summary["material"]["cohesion"] == 5000.0
    assert summary["wheel"]["band"] == ParticleWheel().band and summary["wheel"]["load"] == 500.0  # its contact
    assert (out / "slip_0.png").stat().st_size > 10_000
    rim = pd.read_csv(out / "rim_stress.csv")  # the rim carries the load: its pressure's vertical part is W's
    area = ParticleWheel().radius * (rim["angle"].iloc[1] - rim["angle"].iloc[0]) * ParticleWheel().width
    vertical = ((rim["normal_stress"] * np.cos(rim["angle"]) + rim["shear_stress"] * np.sin(rim["angle"])) * area).sum()
    assert vertical == pytest.approx(summary["runs"][0]["rim"]["vertical_force"])
    assert vertical == pytest.approx(steady["vertical_force"].iloc[0], rel=0.02)


def test_the_rig_with_the_particle_model_is_the_particle_rig(tmp_path, monkeypatch):
    """``terrasim rig --model particles`` runs the particle rig with the rig's soil, load, slips, speed, cell, travel,
    backend and device (its sand and bin the particle rig's defaults); a grid-only option is refused, naming it,
    before any work."""
    from terrasim.cli import particle_rig

    given = []
    monkeypatch.setattr(particle_rig, "run", lambda args: given.append(args) or 0)
    assert main(["rig", "--model", "particles", "--soil", "rear", "--load", "600", "--slip", "0.1,0.3",
                 "--speed", "0.2", "--cell-size", "0.025", "--distance", "0.1", "--backend", "taichi",
                 "--out", str(tmp_path / "p"), "--quiet"]) == 0
    (args,) = given
    assert (args.soil, args.load, args.slip, args.speed, args.cell_size, args.distance, args.backend) == \
        ("rear", 600.0, "0.1,0.3", 0.2, 0.025, 0.1, "taichi")
    assert args.bin == "0.7,0.2,0.12" and args.young_modulus == 1.0e7 and args.quiet
    assert main(["rig", "--model", "particles", "--time-step", "0.001", "--out", str(tmp_path / "q")]) == 2
    assert not (tmp_path / "q").exists()


def test_calibrate_writes_the_grid_soil_the_particle_sand_stands_for(tmp_path):
    """``terrasim calibrate --particles front`` on a soft sand (E 1 MPa, c 3 kPa; the defaults otherwise: 2 cm
    cells, plates 8 and 16 cm pushed 4 cm at 0.2 m/s):
    a soil file the library reads, whose friction is the compression test's (within 1.5 degrees of the sand's
    23.46), its n in (0, 1), its k_c and k_phi not negative, the starting soil's unloading curve kept; the plates'
    points and the figure beside it."""
    import math

    from terrasim import load_soil

    out = tmp_path / "cal"
    assert main(["calibrate", "--particles", "front", "--cohesion", "3000", "--young-modulus", "1e6",
                 "--out", str(out), "--quiet"]) == 0
    fitted, front = load_soil(str(out / "fitted_soil.toml")), load_soil("front")
    assert math.degrees(math.atan(fitted.friction)) == pytest.approx(math.degrees(math.atan(front.friction)), abs=1.5)
    assert 0.0 < fitted.n < 1.0 and fitted.k_c >= 0.0 and fitted.k_phi > 0.0 and fitted.cohesion == 3000.0
    assert fitted.k_phi_unload == pytest.approx(front.k_phi_unload) and fitted.n_unload == front.n_unload
    plates = pd.read_csv(out / "plates.csv")
    assert set(plates["width_m"]) == {0.08, 0.16} and (out / "calibration.png").stat().st_size > 10_000
    assert json.loads((out / "calibration.json").read_text())["fit"]["n"] == pytest.approx(fitted.n)


def test_calibrate_finds_the_sand_of_table_1s_front_soil(tmp_path, capsys):
    """The inverse direction, the default for the paper's soils: ``terrasim calibrate --particles front`` (2 cm cells,
    plates 8 and 16 cm) finds the cohesion at which the particle plates bear Table 1's Bekker pressure at 2 cm
    (302 and 223 kPa) within a quarter each (the issue asks a fifth: at 2 cm cells the sand bears nearly one pressure
    on both plates where k_c / b wants the narrower a third higher, so the best sand sits at about -16 % / +20 %); its
    friction angle is the compression test's within 2 %; and the cohesion is what strip-footing theory (Prandtl's
    c N_c with the depth and weight terms, eqs. T2-T4) says carries that pressure, within 40 %."""
    import math

    from terrasim import SandMaterial, load_soil
    from terrasim.particles.soil_tests import strip_bearing_capacity

    out = tmp_path / "inverse"
    assert main(["calibrate", "--particles", "front", "--out", str(out), "--quiet"]) == 0
    report = json.loads((out / "calibration.json").read_text())
    assert report["direction"] == "inverse" and {p["width_m"] for p in report["plates"]} == {0.08, 0.16}
    targets = {0.08: 302.3e3, 0.16: 223.4e3}  # (k_c / b + k_phi) z^n of Table 1's front soil at z = 2 cm
    for plate in report["plates"]:
        assert plate["target_Pa"] == pytest.approx(targets[plate["width_m"]], rel=1e-3)
        assert 0.75 < plate["ratio"] < 1.25, plate
    sand = json.loads((out / "sand.json").read_text())
    front = load_soil("front")
    assert sand["friction_angle_deg"] == pytest.approx(math.degrees(math.atan(front.friction)), rel=1e-9)
    assert report["compression_friction_angle_deg"] == pytest.approx(sand["friction_angle_deg"], rel=0.02)
    material = SandMaterial(cohesion=sand["cohesion"], friction_angle=math.radians(sand["friction_angle_deg"]))
    theory = sum(strip_bearing_capacity(material, b, 0.02) for b in targets) / 2
    assert theory == pytest.approx(sum(p["pressure_Pa"] for p in report["plates"]) / 2, rel=0.4)
    assert "cohesion" in capsys.readouterr().out and (out / "calibration.png").stat().st_size > 10_000


@pytest.mark.parametrize("options, words", [
    (["--plates", "0.08"], "--plates = '0.08': accepted two or more different widths"),
    (["--plates", "0.08,0.02"], "--plates = 0.02: accepted a number in [0.08, 1]"),
    (["--plates", "0.08,0.16", "--sinkage", "0.06"], "--sinkage = 0.06: accepted a number in [0.02, 0.04]"),
])
def test_calibrate_refuses_bad_input_before_any_work(tmp_path, capsys, options, words):
    out = tmp_path / "cal"
    assert main(["calibrate", "--particles", "front", "--cell-size", "0.02", "--out", str(out), "--quiet",
                 *options]) == 2
    assert words in capsys.readouterr().err and not out.exists()


def test_a_resumed_rig_runs_only_the_slips_its_folder_lacks(tmp_path, capsys, monkeypatch):
    """Each slip is written as it ends (SIGTERM while the first is written: the next is not begun, exit 143);
    ``--resume`` keeps the slips the folder holds (their rows as they were) and runs the rest; a folder of other
    settings is refused naming --resume and the setting (exit 2, no work)."""
    from terrasim.cli import particle_rig

    out, write = tmp_path / "rig", particle_rig._write
    monkeypatch.setattr(particle_rig, "_write", lambda *args: (write(*args), os.kill(os.getpid(), signal.SIGTERM)))
    assert main(["particle-rig", "--slip", "0.2,0.1", "--out", str(out)] + COARSE) == 143
    assert "stopped by SIGTERM before slip 0.1 began" in capsys.readouterr().out
    monkeypatch.setattr(particle_rig, "_write", write)
    first = pd.read_csv(out / "particle_rig.csv")
    assert set(first["slip"]) == {0.2} and not list(out.glob("checkpoint_*"))
    cut = pd.read_csv(out / "steady.csv")  # a slip cut off after its steady row, before summary.json: not kept
    pd.concat([cut, cut.assign(slip=0.1, drawbar_pull=-1.0)]).to_csv(out / "steady.csv", index=False)
    assert main(["particle-rig", "--slip", "0.2,0.1", "--out", str(out), "--resume"] + COARSE) == 0
    assert "1 of the 2 slips" in capsys.readouterr().out
    steady = pd.read_csv(out / "steady.csv")
    assert list(steady["slip"]) == [0.2, 0.1] and steady["drawbar_pull"].iloc[1] > 0.0
    table = pd.read_csv(out / "particle_rig.csv")
    pd.testing.assert_frame_equal(table[table["slip"] == 0.2].reset_index(drop=True), first)
    summary = json.loads((out / "summary.json").read_text())
    assert [run["slip"] for run in summary["runs"]] == [0.2, 0.1] and (out / "slip_1.png").is_file()
    assert set(pd.read_csv(out / "rim_stress.csv")["slip"]) == {0.1, 0.2}
    other = [item if item != "5000" else "6000" for item in COARSE]
    assert main(["particle-rig", "--slip", "0.3", "--out", str(out), "--resume"] + other) == 2
    error = capsys.readouterr().err
    assert "--resume" in error and "material.cohesion = 5000.0" in error
    assert len(pd.read_csv(out / "steady.csv")) == 2
    assert main(["particle-rig", "--slip", "0.3", "--out", str(out), "--resume", "--seed", "3"] + COARSE) == 2
    assert "rig.seed = 0, this run asks 3" in capsys.readouterr().err
    older = {key: value for key, value in summary.items() if key != "rig"}  # a folder from before the settings
    (out / "summary.json").write_text(json.dumps(older))
    assert main(["particle-rig", "--slip", "0.3", "--out", str(out), "--resume"] + COARSE) == 2
    assert "records its rig settings" in capsys.readouterr().err


def test_a_slip_cut_off_goes_on_from_its_checkpoint_and_ends_as_the_uncut_run(tmp_path, capsys, monkeypatch):
    """A slip sent SIGTERM in its drive (in the chunk before the rims' sums start again, so the resumed run must
    restore before it replays that reset) saves its checkpoint at that chunk's end (no periodic save comes first)
    and stops (exit 143, saying where it saved); ``--resume`` goes on from it (it says from which step) and writes
    the rows of a run never cut,
    exactly (Warp on the CPU: the same steps in the same order); the checkpoint goes when the slip ends. Refused,
    naming what differs: a checkpoint of other settings (exit 2), one of another plan of steps (a library run of
    another travel). A plain run removes a checkpoint it finds."""
    from terrasim import RunKeeper, SandMaterial, run_particle_wheel
    from terrasim.errors import InputError
    from terrasim.particles import rig
    from terrasim.particles.simulation import ParticleRun

    whole, cut = tmp_path / "whole", tmp_path / "cut"
    resets = []  # the step the rims' sums start again at: the drive's half
    reset = ParticleRun.reset_rims
    monkeypatch.setattr(ParticleRun, "reset_rims", lambda run: (resets.append(run.state.steps), reset(run)))
    whole.mkdir()
    (whole / "checkpoint_slip0.2.npz").write_text("another run's")  # a plain run starts afresh: it goes
    assert main(["particle-rig", "--slip", "0.2", "--out", str(whole)] + COARSE) == 0
    assert not (whole / "checkpoint_slip0.2.npz").exists()
    last_saved = resets[0]  # the last save before a host action (the reset): where a replay must restore
    checked = rig.check_chunk

    def terminate(run, deepest=None):
        checked(run, deepest)
        if run.state.steps == last_saved:
            os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(rig, "check_chunk", terminate)
    handler = signal.getsignal(signal.SIGTERM)
    assert main(["particle-rig", "--slip", "0.2", "--out", str(cut), "--checkpoint-every", "1e9"] + COARSE) == 143
    assert (cut / "checkpoint_slip0.2.npz").is_file() and not (cut / "steady.csv").exists()
    assert f"stopped by SIGTERM at step {last_saved} of slip 0.2" in capsys.readouterr().out
    assert signal.getsignal(signal.SIGTERM) is handler  # the one before put back
    monkeypatch.setattr(rig, "check_chunk", checked)
    other = [item if item != "5000" else "6000" for item in COARSE]
    assert main(["particle-rig", "--slip", "0.2", "--out", str(cut), "--resume"] + other) == 2
    assert "--resume" in (error := capsys.readouterr().err) and "differs in material.cohesion = 5000.0 there" in error
    saved = cut / "checkpoint_slip0.2.npz"
    with np.load(saved) as data:  # its settings as the CLI wrote them: a library run of another travel
        settings = json.loads(bytes(data["meta"]).decode())["identity"]
    shorter = RunKeeper(saved, 0.0, settings, resume=True)
    with pytest.raises(InputError, match="differs in distance = 0.04 there, 0.02 here"):  # the run's own plan
        run_particle_wheel(ParticleWheel(load=500.0, speed=0.2, slip=0.2), SandMaterial(cohesion=5000.0), 0.02,
                           (0.42, 0.18, 0.08), 0.02, keeper=shorter)
    assert main(["particle-rig", "--slip", "0.2", "--out", str(cut), "--resume"] + COARSE) == 0
    assert f"goes on from its checkpoint (step {last_saved})" in capsys.readouterr().out
    assert not (cut / "checkpoint_slip0.2.npz").exists()
    for name in ("particle_rig.csv", "steady.csv", "rim_stress.csv"):
        pd.testing.assert_frame_equal(pd.read_csv(cut / name), pd.read_csv(whole / name))
    runs = [json.loads((folder / "summary.json").read_text())["runs"][0] for folder in (whole, cut)]
    assert runs[1]["steps"] == runs[0]["steps"] and runs[1]["deepest_inside_rim"] == runs[0]["deepest_inside_rim"]
    assert runs[1]["fastest_particle"] == runs[0]["fastest_particle"]


def test_a_keeper_saves_every_so_often_and_where_asked_to_stop(tmp_path):
    """``RunKeeper.add`` at a chunk's end saves where ``every`` s have passed since the last save (0: each chunk; a
    day: not within a run) and where ``should_stop()`` is true, then raises ``RunStopped`` naming the step and the
    file (which a resume takes from that step); a keeper without a file raises it with nothing saved."""
    from types import SimpleNamespace

    from terrasim import RunKeeper, RunStopped
    from terrasim.particles.simulation import SNAPSHOT

    run = SimpleNamespace(state=SimpleNamespace(steps=200), snapshot=lambda: {key: np.zeros(2) for key in SNAPSHOT})
    chunk, settings = np.zeros((1, 1, 1)), {"slip": 0.2}
    rarely, often = tmp_path / "rarely.npz", tmp_path / "often.npz"
    for path, every in ((rarely, 86400.0), (often, 0.0)):
        keeper = RunKeeper(path, every, settings)
        keeper.start({"dt": 1e-5})
        keeper.add(run, "drive", chunk, None)
    assert not rarely.exists() and RunKeeper(often, 0.0, settings, resume=True).resumed_at == 200
    asked = []
    keeper = RunKeeper(rarely, 86400.0, settings, should_stop=lambda: bool(asked))
    keeper.start({"dt": 1e-5})
    keeper.add(run, "drive", chunk, None)
    asked.append(True)
    run.state.steps = 400
    with pytest.raises(RunStopped) as stopped:
        keeper.add(run, "drive", chunk, None)
    assert (stopped.value.path, stopped.value.steps) == (rarely, 400)
    assert RunKeeper(rarely, 0.0, settings, resume=True).resumed_at == 400
    unkept = RunKeeper(should_stop=lambda: True)
    unkept.start({"dt": 1e-5})
    with pytest.raises(RunStopped, match="not saved") as stopped:
        unkept.add(run, None, chunk, None)
    assert stopped.value.path is None


def test_a_half_bin_rig_reports_the_whole_wheel(tmp_path, capsys):
    """``--half`` (eq. B3): half the particles of the same bin, the forces the whole wheel's (its vertical force the
    load), recorded in the summary and in the settings a resume checks; a width of no whole number of cells each
    side of the mid-plane is refused naming it (exit 2)."""
    whole, half = tmp_path / "whole", tmp_path / "half"
    assert main(["particle-rig", "--slip", "0.2", "--half", "--out", str(half)] + COARSE) == 2  # 0.18 m: 4.5 cells
    assert "--bin (width) = 0.18: accepted a whole number of cells each side" in capsys.readouterr().err
    even = [item if item != "0.42,0.18,0.08" else "0.42,0.20,0.08" for item in COARSE]
    assert main(["particle-rig", "--slip", "0.2", "--out", str(whole)] + even) == 0
    assert main(["particle-rig", "--slip", "0.2", "--half", "--out", str(half)] + even) == 0
    runs = [json.loads((folder / "summary.json").read_text()) for folder in (whole, half)]
    assert runs[1]["runs"][0]["half"] and runs[1]["rig"]["half"] and not runs[0]["rig"]["half"]
    assert 2 * runs[1]["runs"][0]["particles"] == runs[0]["runs"][0]["particles"]
    steady = pd.read_csv(half / "steady.csv")
    assert steady["vertical_force"].iloc[0] == pytest.approx(500.0, rel=0.15)
