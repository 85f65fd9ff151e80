"""The tables commands print (rich): each number's header carries its unit in brackets (``sinkage [mm]``, ``[-]``
for a pure number), read as plain text (rich would take ``[mm]`` for a style tag and drop it), and no header or
value is ever cut to an ellipsis: rich fits a table into the console's width (80 columns when piped), so a table
is printed at least as wide as its narrowest layout (each column as wide as its longest word), wrapping at spaces.
"""

from __future__ import annotations

import re

from rich.console import Console
from rich.measure import Measurement
from rich.padding import Padding
from rich.table import Table
from rich.text import Text

UNIT = re.compile(r"\[([^\]]+)\]")


def new_table(title: str, headers) -> Table:
    """A table whose title and headers are plain text (brackets shown as written)."""
    table = Table(title=Text(title), title_justify="left")
    for header in headers:
        table.add_column(Text(header))
    return table


def print_table(table: Table, console: Console | None = None) -> None:
    """``table`` on ``console`` (stdout by default), laid out by ``fit_columns``."""
    console = console or Console()
    width = console.width
    console.width = fit_columns(table, width, console)
    try:
        console.print(table)
    finally:
        console.width = width


def fit_columns(table: Table, width: int, console: Console) -> int:
    """Fix each column's width so that no word is cut, and return the width to print at: ``width``, or wider where
    the narrowest layout needs it (on a narrow terminal the lines then wrap, but nothing is lost). Each column gets
    its longest word, header included; what ``width`` leaves goes to the columns that still wrap, the least needy
    first (max-min fair), so short headers stay on one line. (rich collapses the widest columns first, below their
    longest word, and cuts that word to an ellipsis.)"""
    options = console.options.update_width(10_000)
    ranges = [[Measurement.get(console, options, cell) for cell in (column.header, *column.cells)]
              for column in table.columns]
    least = [max(r.minimum for r in column) for column in ranges]
    most = [max(r.maximum for r in column) for column in ranges]
    _, right, _, left = Padding.unpack(table.padding)
    frame = len(table.columns) + 1 + len(table.columns) * (left + right)  # the box's edges and each cell's padding
    room = width - frame
    if sum(most) <= room:
        return width  # rich's own layout: nothing wraps
    spare, wanted = max(room - sum(least), 0), [b - a for a, b in zip(least, most)]
    shares, order = [0] * len(wanted), sorted(range(len(wanted)), key=lambda k: wanted[k])
    for position, k in enumerate(order):  # the least needy first: short headers stay on one line
        shares[k] = min(wanted[k], spare // (len(order) - position))
        spare -= shares[k]
    shares[order[-1]] += spare  # the rounding's remainder
    for column, low, share in zip(table.columns, least, shares):
        column.width = low + share
    return max(width, sum(least) + frame)


SOLVED = "ok"  # the status of a solved point (a wheel's, a rig slip's, a vehicle's) in every result table


def symbol_and_unit(description: str) -> tuple[str, str]:
    """``"H, the height of the drawbar pull [m]"`` -> ``("H", "m")``: a design variable's symbol and unit."""
    unit = UNIT.findall(description)
    return description.split(",")[0].strip(), unit[-1] if unit else "-"


def soil_units() -> dict[str, str]:
    """Each soil constant's SI unit, as ``Soil``'s docstring lists it (``k_c: ... [N m^-(n+1)].``)."""
    from terrasim import Soil

    return dict(re.findall(r"^ {8}(\w+): [^\n]*?\[([^\]]+)\]", Soil.__doc__, flags=re.MULTILINE))
