"""``terrasim paper``: the output folder's stable interface (figures, claims.csv, report.md, study CSVs)."""

from __future__ import annotations

import pandas as pd

from terrasim.cli import main


def test_paper_command_writes_the_interface(tmp_path):
    out = tmp_path / "paper"
    assert main(["paper", "--quick", "--workers", "2", "--out", str(out)]) == 0
    for number in range(7, 19):
        assert (out / f"fig{number:02d}.png").stat().st_size > 20_000
    claims = pd.read_csv(out / "claims.csv")
    assert list(claims.columns[:6]) == ["claim", "description", "paper_value", "our_value", "tolerance", "passed"]
    assert {"beta_max_4wd", "e_opt_rwd", "tdmax_order", "tb20_order"} <= set(claims["claim"])
    report = (out / "report.md").read_text()
    assert "beta_max_4wd" in report and "| claim |" in report
    assert "docs/model.md §1.3" in report  # where the readings it names are documented
    for name in ("traction_vs_slip", "tdmax_vs_eccentricity", "tdmax_vs_slope", "braking_vs_skid",
                 "tb20_vs_eccentricity", "tb20_vs_slope"):
        table = pd.read_csv(out / f"{name}.csv")
        assert "layout" in table.columns and set(table["layout"]) and len(table) > 3
    assert "effective_tractive_effort_N" in pd.read_csv(out / "traction_vs_slip.csv").columns
    assert "sinkage_front_m" in pd.read_csv(out / "braking_vs_skid.csv").columns
    assert (out / "wheel" / "wheel.csv").exists()
