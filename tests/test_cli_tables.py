"""The tables commands print: every number's header carries its unit in brackets, and no header or value is cut to
an ellipsis, at 80 columns (the width rich assumes when piped) or narrower."""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys

import pytest
from rich.console import Console

from terrasim.cli.tables import new_table, print_table

UNIT = re.compile(r"\[[^\]]+\]$")


def headers(printed: str) -> list[list[str]]:
    """Each table's headers, each rejoined from the lines it wraps over (rich's heavy box: ┏ ┃ ┡)."""
    tables, parts = [], None
    for line in printed.splitlines():
        if line.startswith("┏"):
            parts = None
        elif line.startswith("┃"):
            cells = [cell.strip() for cell in line.strip().strip("┃").split("┃")]
            parts = parts or [[] for _ in cells]
            for part, cell in zip(parts, cells):
                part.extend([cell] if cell else [])
        elif line.startswith("┡") and parts:
            tables.append([" ".join(part) for part in parts])
    return tables


def printed_by(arguments: list[str], tmp_path) -> str:
    done = subprocess.run([sys.executable, "-m", "terrasim", *arguments], cwd=tmp_path, capture_output=True,
                          text=True, env={**os.environ, "COLUMNS": "80"}, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_the_rig_table_names_every_unit_and_cuts_no_header_at_80_columns(tmp_path):
    printed = printed_by(["rig", "--slip", "0.2", "--cell-size", "0.015", "--distance", "0.1", "--quiet", "--out",
                          str(tmp_path / "rig")], tmp_path)
    (table,) = headers(printed)
    assert table == ["slip [-]", "sinkage [mm]", "pull T [N]", "torque Q [N m]", "b [mm]", "status"]
    assert all(UNIT.search(header) for header in table if header != "status")
    assert "…" not in printed
    assert max(len(line) for line in printed.splitlines()) <= 80


COMMANDS = {  # a small run of each command, and its columns that hold words, not numbers
    "optimise": (["optimise", "muro1997-4wd", "--compare-grid", "0.05", "--out", "{out}"], {"method", "note"}),
    "identify": (["identify", "{curves}", "--max-evaluations", "5", "--out", "{out}"],
                 {"constant", "unit (SI)", "identifiable"}),
    "doctor": (["doctor", "--backend", "numpy"], {"package", "version", "for", "check", "result"}),
}


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_table_names_its_units_and_cuts_nothing(tmp_path, command):
    from terrasim.scene.library import scenes_folder

    arguments, words = COMMANDS[command]
    curves = scenes_folder() / "curves" / "muro1997-front-synthetic.csv"
    printed = printed_by([a.format(out=tmp_path / "out", curves=curves) for a in arguments], tmp_path)
    tables = headers(printed)
    assert "…" not in printed
    numbers = [[header for header in table if header not in words] for table in tables]
    assert any(numbers)  # (doctor's first table, of versions, has none)
    for table in numbers:
        assert all(UNIT.search(header) for header in table), table


def test_a_table_wider_than_the_console_is_widened_not_cut():
    """Rich would cut the longest words of a table whose columns do not fit (``eccentri…``); it is printed as wide
    as its longest words need instead, every header whole."""
    table = new_table("a title longer than the console's forty columns", (
        "method", "eccentricity [-]", "pull_height [m]", "T_Dmax [N]", "equilibria [-]", "note"))
    table.add_row("gradient (L-BFGS-B)", "-0.0805", "0.1309", "881.05", "25", "NOT converged (see the json)")
    out = io.StringIO()
    print_table(table, Console(file=out, width=40))
    printed = out.getvalue()
    assert "…" not in printed
    assert headers(printed) == [["method", "eccentricity [-]", "pull_height [m]", "T_Dmax [N]", "equilibria [-]",
                                 "note"]]
    assert "L-BFGS-B)" in printed and "converged" in printed
