"""Run benchmark suites and print one table.

Usage: python -m benchmarks [analytic ...] [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import importlib
import os
import platform
import sys
from pathlib import Path

SUITES = {
    "analytic": "benchmarks.analytic_wheel",
    "grid": "benchmarks.grid_kernels",
    "paper-vs-memory": "benchmarks.paper_vs_memory",
    "render": "benchmarks.render_video",
    "sweep": "benchmarks.sweep_batching",
    "roofline": "benchmarks.roofline",
    "scm-rig": "benchmarks.scm_rig",
    "sweep-scaling": "benchmarks.sweep_scaling",
    "ptx": "benchmarks.ptx_census",
    "contact-share": "benchmarks.contact_share",
    "fused-split": "benchmarks.fused_split",
    "recorded-launches": "benchmarks.recorded_launches",
    "particles": "benchmarks.particles",
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    parser.add_argument("suites", nargs="*", default=list(SUITES), choices=[[], *SUITES], help="suites to run")
    parser.add_argument("--quick", action="store_true", help="fewer repeats and smaller problems")
    parser.add_argument("--out", type=Path, help="also write results.csv and results.json here")
    parser.add_argument("--backends", default=None, help="comma-separated subset of numpy,warp,taichi")
    parser.add_argument("--devices", default=None, help="comma-separated devices, e.g. cpu or cuda:0 (Taichi holds one per"
                        " process)")
    args = parser.parse_args(argv)
    options = {}
    if args.backends:
        options["names"] = tuple(args.backends.split(","))
    if args.devices:
        options["devices"] = tuple(args.devices.split(","))
    rows = []
    for suite in args.suites or list(SUITES):
        module = importlib.import_module(SUITES[suite])
        accepted = {k: v for k, v in options.items() if k in module.run.__code__.co_varnames}
        rows += module.run(quick=args.quick, **accepted)
    print_table(rows)
    meta = run_meta(rows)
    if meta["settings"]:  # a variant's table says what it is a variant of
        print("settings: " + " ".join(f"{name}={value}" for name, value in meta["settings"].items()))
    if args.out:
        import pandas as pd

        from terrasim import io

        args.out.mkdir(parents=True, exist_ok=True)
        io.write_csv(args.out / "results.csv", pd.DataFrame(rows))
        io.write_json(args.out / "results.json", {"meta": meta, "rows": rows})
    return 0


# the environment variables that change what a kernel runs (TERRASIM_* knobs) or on how many threads
SETTING_PREFIXES = ("TERRASIM_", "TI_", "WARP_")


def run_meta(rows: list[dict]) -> dict:
    """What a run was measured on and under: Python, machine, devices, the installed backends' versions and every
    setting that changes the kernels (a variant run's numbers are only comparable with its settings)."""
    from importlib import metadata

    versions = {}
    for package in ("numpy", "warp-lang", "taichi"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return {"python": sys.version.split()[0], "machine": platform.machine(), "processor": platform.processor(),
            "devices": sorted({str(row.get("device")) for row in rows}), "versions": versions,
            "settings": {name: value for name, value in sorted(os.environ.items())
                         if name.startswith(SETTING_PREFIXES)}}


def print_table(rows: list[dict]) -> None:
    from rich.console import Console
    from rich.table import Table

    columns = list(dict.fromkeys(key for row in rows for key in row))
    table = Table(title="terrasim benchmarks")
    for column in columns:
        table.add_column(column, justify="right" if column not in ("suite", "case", "backend", "device") else "left")
    for row in rows:
        table.add_row(*[_format(row.get(column)) for column in columns])
    Console(width=200).print(table)


def _format(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


if __name__ == "__main__":
    sys.exit(main())
