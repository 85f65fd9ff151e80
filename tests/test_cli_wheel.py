"""``terrasim wheel``: the stable CSV interface and PNGs, and exit code 2 with a named field on bad input."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from terrasim.cli import main
from terrasim.curves import WHEEL_COLUMNS


def test_wheel_command_writes_csv_and_pictures(tmp_path, capsys):
    out = tmp_path / "wheel"
    code = main(["wheel", "--soil", "front", "--load", "1470", "--slip", "0:0.4:0.1", "--skid", "-0.4:0:0.1",
                 "--out", str(out)])
    assert code == 0
    table = pd.read_csv(out / "wheel.csv")
    assert list(table.columns[: len(WHEEL_COLUMNS)]) == WHEEL_COLUMNS
    assert (table["mode"] == "driving").sum() == 5 and (table["mode"] == "braking").sum() == 5
    towed = table[table["mode"] == "towed"]
    assert len(towed) == 1 and towed["slip"].iloc[0] < 0 and abs(towed["torque_Nm"].iloc[0]) < 1e-6
    assert (table["status"] == "ok").all()
    assert np.all(table.loc[table["mode"] == "braking", "slip"] <= 0.0)
    for picture in ("wheel_curves.png", "stress_distribution.png"):
        assert (out / picture).stat().st_size > 10_000


@pytest.mark.parametrize(
    "arguments, field",
    [
        (["--load", "-5"], "--load"),
        (["--slip", "0:1.2:0.1"], "--slip"),
        (["--skid", "0:0.2:0.1"], "--skid"),
        (["--soil", "beach"], "--soil"),
        (["--width", "0"], "--width"),
    ],
)
def test_bad_wheel_arguments_exit_2_naming_the_field(tmp_path, capsys, arguments, field):
    code = main(["wheel", "--out", str(tmp_path / "x"), *arguments])
    assert code == 2
    assert field in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
