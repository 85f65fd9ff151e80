"""Issue 9, diagnostics: ``terrasim doctor`` reports versions and backends, and its self-check solves one analytic
wheel and one grid wheel per installed backend, each grid wheel within the stated tolerance of the analytic one; a
backend or device that is broken is reported as a failed check (exit 1), not a crash."""

from __future__ import annotations

import json

from terrasim import diagnostics
from terrasim.cli import main


def test_doctor_passes_on_this_install(capsys):
    assert main(["doctor", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] and report["versions"]["terrasim"] and report["versions"]["numpy"]
    assert report["analytic"]["ok"]
    checked = {(check["backend"], check["device"]) for check in report["grid"] if not check.get("skipped")}
    assert {("numpy", "cpu"), ("warp", "cpu")} <= checked  # required dependencies are checked, not skipped
    for check in report["grid"]:
        if not check.get("skipped"):
            assert abs(check["sinkage_error"]) <= diagnostics.TOLERANCE
            assert abs(check["torque_error"]) <= diagnostics.TOLERANCE


def test_a_missing_device_is_a_failed_check_not_a_crash():
    check = diagnostics._child("warp", "cuda:7")  # no machine running these tests has 8 GPUs visible to Warp
    assert check["ok"] is False and check["problems"]
    assert "cuda:7" in " ".join(check["problems"]) or "not" in " ".join(check["problems"]).lower()


def test_doctor_table_says_which_check_failed(monkeypatch, capsys):
    real = diagnostics.grid_check

    def broken(backend_name, device):  # a backend whose numbers are wrong, as a broken install could give
        result = real(backend_name, device)
        result.update(ok=False, problems=["grid vs analytic: sinkage +40.0 %"])
        return result

    monkeypatch.setattr(diagnostics, "_child", lambda name, device: broken(name, device))
    assert main(["doctor", "--backend", "numpy"]) == 1
    out = capsys.readouterr().out
    assert "FAILED" in out and "grid wheel numpy cpu: grid vs analytic: sinkage +40.0 %" in out
