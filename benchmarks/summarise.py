"""One line per row of ``benchmarks --out`` result folders: what a GPU call prints back when it ran many variants
(``gpu_session.sh walks``): ``python -m benchmarks.summarise DIR...``."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def lines(folder: Path) -> list[str]:
    """The folder's name and the settings of its run, then case, backend, seconds, cells/s, fraction of copy,
    solves/s, host seconds, seconds with launches packed anew and ratio of each row (blank where a row has none)."""
    results = json.loads((folder / "results.json").read_text())
    rows, settings = results["rows"], results.get("meta", {}).get("settings", {})
    out = [f"== {folder.name}" + "".join(f" {name}={value}" for name, value in settings.items())]
    for row in rows:
        numbers = [f"{row[key]:.4g}" if isinstance(row.get(key), (int, float)) else "" for key in
                   ("seconds", "cells_per_second", "fraction_of_copy", "solves_per_second", "host_seconds",
                                "packed_seconds", "ratio")]
        out.append(" | ".join([row.get("case", ""), row.get("backend", ""), *numbers]))
    return out


if __name__ == "__main__":
    for name in sys.argv[1:]:
        try:
            print("\n".join(lines(Path(name))))
        except (OSError, ValueError, KeyError) as error:  # a variant that did not finish: say so, go on
            print(f"== {name}: no results ({error})")
