"""Whether two trees give the same results: the paper's claims and every shipped scene's run, on the CPU.

    python -m benchmarks.equivalence run OUT [--only SCENE ...] [--backend warp]
    python -m benchmarks.equivalence compare BEFORE AFTER [--rtol 1e-9]

``run`` writes ``OUT/paper/claims.csv`` (``terrasim paper``) and ``OUT/scenes/NAME/`` (``terrasim run NAME``) for each
shipped scene, with the installed terrasim; ``compare`` prints, file by file, the largest relative difference of
every numeric column (timings and file paths left out) and exits 1 where one exceeds ``--rtol`` or a text column differs. A
refactoring that claims no behaviour change runs ``run`` on the commit before it and after it, then ``compare``.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

# what differs between two runs of the same results: timings, versions, where the scene file lay
IGNORED_KEYS = ("timing", "seconds", "steps_per_second", "written", "versions", "provenance", "created", "source")


def shipped_scenes() -> list[str]:
    """The shipped scenes a traverse runs (the sweeps' files, with a [sweep] table, are not traverses)."""
    from terrasim.scene.files import read_toml
    from terrasim.scene.scene import shipped_scenes as scenes

    return [path.stem for path in scenes() if "sweep" not in read_toml(path)]


def run(out: Path, only: list[str] | None, backend: str) -> int:
    out.mkdir(parents=True, exist_ok=True)
    jobs = [("paper", ["paper", "--out", str(out / "paper"), "--quiet"])] if not only or "paper" in only else []
    jobs += [(name, ["run", name, "--out", str(out / "scenes" / name), "--backend", backend, "--quiet"])
             for name in shipped_scenes() if not only or name in only]
    failed = 0
    for count, (name, arguments) in enumerate(jobs, start=1):
        print(f"[{count}/{len(jobs)}] terrasim {' '.join(arguments)}", flush=True)
        code = subprocess.call([sys.executable, "-m", "terrasim", *arguments])
        failed += code not in (0, 1)  # 1: a run that ended immobilised or with failed rows is still a result
    return 1 if failed else 0


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    both_nan = np.isnan(a) & np.isnan(b)
    scale = np.maximum(np.maximum(np.abs(a), np.abs(b)), 1e-300)
    difference = np.where(both_nan, 0.0, np.abs(a - b) / scale)
    return float(np.nanmax(np.where(np.isnan(difference), np.inf, difference))) if difference.size else 0.0


def _compare_tables(before: pd.DataFrame, after: pd.DataFrame) -> tuple[float, list[str]]:
    problems = []
    if list(before.columns) != list(after.columns) or len(before) != len(after):
        return math.inf, [f"shape {before.shape} / {after.shape}, columns differ: "
                          f"{sorted(set(before.columns) ^ set(after.columns))}"]
    worst = 0.0
    for column in before.columns:
        if pd.api.types.is_numeric_dtype(before[column]) and pd.api.types.is_numeric_dtype(after[column]):
            worst = max(worst, _relative(before[column].to_numpy(), after[column].to_numpy()))
        elif not before[column].astype(str).equals(after[column].astype(str)):
            problems.append(f"text column {column!r} differs")
    return worst, problems


def _flatten(data, prefix="") -> dict:
    if isinstance(data, dict):
        out = {}
        for key, value in data.items():
            if key in IGNORED_KEYS:
                continue
            out.update(_flatten(value, f"{prefix}{key}."))
        return out
    return {prefix.rstrip("."): data}


def _compare_json(before: dict, after: dict) -> tuple[float, list[str]]:
    a, b = _flatten(before), _flatten(after)
    problems = [f"keys differ: {sorted(set(a) ^ set(b))}"] if set(a) != set(b) else []
    worst = 0.0
    for key in sorted(set(a) & set(b)):
        x, y = a[key], b[key]
        if isinstance(x, (int, float)) and isinstance(y, (int, float)) and not isinstance(x, bool):
            worst = max(worst, _relative(np.array([x]), np.array([y])))
        elif x != y:
            problems.append(f"{key}: {x!r} / {y!r}")
    return worst, problems


def compare(before: Path, after: Path, rtol: float) -> int:
    pairs = [("paper/claims.csv", "csv")]
    for folder in sorted((before / "scenes").glob("*")):
        pairs += [(f"scenes/{folder.name}/summary.json", "json"), (f"scenes/{folder.name}/timeseries.parquet",
                                                                     "parquet")]
    bad = 0
    print(f"{'file':60s} {'max relative difference':>24s}  verdict")
    for name, kind in pairs:
        a, b = before / name, after / name
        if not a.is_file() or not b.is_file():
            print(f"{name:60s} {'missing':>24s}  {'-' if not a.is_file() else 'FAIL'}")
            bad += a.is_file()
            continue
        if kind == "json":
            worst, problems = _compare_json(json.loads(a.read_text()), json.loads(b.read_text()))
        else:
            read = pd.read_csv if kind == "csv" else pd.read_parquet
            worst, problems = _compare_tables(read(a), read(b))
        ok = worst <= rtol and not problems
        bad += not ok
        print(f"{name:60s} {worst:24.3e}  {'same' if ok else 'FAIL'}")
        for problem in problems[:5]:
            print(f"    {problem}")
    print(f"{len(pairs) - bad} of {len(pairs)} files within {rtol:g}")
    return 1 if bad else 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.equivalence", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    run_parser = commands.add_parser("run", help="write the paper's claims and every shipped scene's run")
    run_parser.add_argument("out", type=Path)
    run_parser.add_argument("--only", nargs="*", default=None, help="scene names (or 'paper') to run")
    run_parser.add_argument("--backend", default="warp")
    compare_parser = commands.add_parser("compare", help="compare two folders written by run")
    compare_parser.add_argument("before", type=Path)
    compare_parser.add_argument("after", type=Path)
    compare_parser.add_argument("--rtol", type=float, default=1e-9)
    args = parser.parse_args(argv)
    if args.command == "run":
        return run(args.out, args.only, args.backend)
    return compare(args.before, args.after, args.rtol)


if __name__ == "__main__":
    sys.exit(main())
