"""Run benchmark suites and print one table.

Usage: python -m benchmarks [analytic ...] [--quick] [--out DIR] [--schedule field=value,...]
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
    "traverse": "benchmarks.traverse",
}


def _schedule_help() -> str:
    """The schedule fields, what each controls and its defaults on the CPU and on CUDA, for ``--help``."""
    from terrasim.kernels.schedule import TaichiSchedule, WarpSchedule, field_docs

    lines = ["--schedule fields (field: CPU default / CUDA default; docs/performance.md says why):"]
    for kind in (WarpSchedule, TaichiSchedule):
        cpu, cuda = kind.default_for("cpu"), kind.default_for("cuda:0")
        lines.append(f"  {kind.__name__}:")
        for field, doc in field_docs(kind).items():
            values = [_shown(getattr(schedule, field)) for schedule in (cpu, cuda)]
            lines.append(f"    {field}: {' / '.join(values)}. {doc}")
    return "\n".join(lines)


def _shown(value) -> str:
    if isinstance(value, tuple):
        return "+".join(value) or "none"
    return "none" if value is None else str(value).lower() if isinstance(value, bool) else str(value)


def main(argv=None) -> int:
    from terrasim.errors import InputError

    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0],
                                     epilog=_schedule_help(), formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("suites", nargs="*", default=list(SUITES), choices=[[], *SUITES], help="suites to run")
    parser.add_argument("--quick", action="store_true", help="fewer repeats and smaller problems")
    parser.add_argument("--out", type=Path, help="also write results.csv and results.json here")
    parser.add_argument("--backends", default=None, help="comma-separated subset of numpy,warp,taichi")
    parser.add_argument("--devices", default=None, help="comma-separated devices, e.g. cpu or cuda:0 (Taichi holds one "
                        "per process)")
    parser.add_argument("--schedule", default=None, help="field=value,... of the backends' schedules, each backend "
                        "taking the fields its schedule has (a variant of the defaults; the fields are listed below)")
    args = parser.parse_args(argv)
    options = {}
    if args.backends:
        options["names"] = tuple(args.backends.split(","))
    if args.devices:
        options["devices"] = tuple(args.devices.split(","))
    if args.schedule:
        options["schedule"] = args.schedule
        try:  # every field and value checked before any suite runs
            from benchmarks.backends import schedules

            schedules(args.schedule, options.get("names", ("numpy", "warp", "taichi")),
                      options.get("devices", ("cpu", "cuda:0")))
        except InputError as error:
            print(f"python -m benchmarks: {error}", file=sys.stderr)
            return 2
    rows = []
    for suite in args.suites or list(SUITES):
        module = importlib.import_module(SUITES[suite])
        accepted = {k: v for k, v in options.items() if k in module.run.__code__.co_varnames}
        rows += module.run(quick=args.quick, **accepted)
    print_table(rows)
    meta = run_meta(rows, args.schedule)
    if meta["settings"]:  # a variant's table says what it is a variant of
        print("settings: " + " ".join(f"{name}={value}" for name, value in meta["settings"].items()))
    if args.out:
        import pandas as pd

        from terrasim import io

        args.out.mkdir(parents=True, exist_ok=True)
        io.write_csv(args.out / "results.csv", pd.DataFrame(rows))
        io.write_json(args.out / "results.json", {"meta": meta, "rows": rows})
    return 0


# the environment variables that change on how many threads a library runs its kernels
SETTING_PREFIXES = ("TI_", "WARP_")


def run_meta(rows: list[dict], schedule: str | None = None) -> dict:
    """What a run was measured on and under: Python, machine, devices, the installed backends' versions, the
    ``--schedule`` and the libraries' settings (a variant run's numbers are only comparable with its settings)."""
    from importlib import metadata

    versions = {}
    for package in ("numpy", "warp-lang", "taichi"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    settings = {name: value for name, value in sorted(os.environ.items()) if name.startswith(SETTING_PREFIXES)}
    if schedule:
        settings = {"schedule": schedule, **settings}
    return {"python": sys.version.split()[0], "machine": platform.machine(), "processor": platform.processor(),
            "devices": sorted({str(row.get("device")) for row in rows}), "versions": versions, "settings": settings}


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
