"""Check the install: versions, kernel backends and devices found, and a short self-check of the physics.

Usage: terrasim doctor [--json]
Solves one analytic wheel and one grid wheel on each installed backend and device (numpy, Warp and Taichi on the
CPU, Warp and Taichi on each CUDA device), each in its own process, and compares the grid with the analytic wheel.
Exit code 0 when every check passes, 1 when one fails (the table says which and why).
"""

from __future__ import annotations

import argparse
import json

from terrasim import check_install


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument("--backend", action="append", choices=["numpy", "warp", "taichi"], default=None,
                        help="check only this backend (repeatable)")


def run(args: argparse.Namespace) -> int:
    report = check_install(tuple(args.backend or ("numpy", "warp", "taichi")))
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        _print(report)
    return 0 if report["ok"] else 1


def _print(report: dict) -> None:
    from rich.console import Console

    from terrasim.cli.tables import new_table, print_table

    console = Console()
    packages = new_table("installed", ("package", "version", "for"))
    packages.add_row("python", report["versions"]["python"], "")
    for name, purpose in report["purposes"].items():
        version = report["versions"][name]
        packages.add_row(name, version or "[yellow]not installed", purpose)
    print_table(packages, console)
    gpus = report["cuda_devices"]
    console.print(f"CUDA devices: {', '.join(f'cuda:{k} {name}' for k, name in enumerate(gpus)) or 'none found'}")

    # the analytic wheel's sinkage and torque; each grid wheel's as its relative difference from them
    self_check = report["self_check"]
    checks = new_table(f"self-check: wheel at W = {self_check['load_N']:.0f} N, slip {self_check['slip']}, "
                       f"grid R/{self_check['cell_fraction']} vs analytic (Δ: the grid's relative difference)",
                       ("check", "result", "sinkage [mm]", "torque [N m]", "Δ sinkage [%]", "Δ torque [%]",
                        "solve [ms]", "total [s]"))
    analytic = report["analytic"]
    checks.add_row("analytic wheel", _verdict(analytic), f"{1e3 * analytic['sinkage_m']:.2f}",
                   f"{analytic['torque_Nm']:.1f}", "", "", "", f"{analytic['seconds']:.2f}")
    for check in report["grid"]:
        if check.get("skipped") or not check["ok"]:
            checks.add_row(check["check"], _verdict(check), "", "", "", "", "", f"{check.get('seconds', 0):.2f}")
            continue
        checks.add_row(check["check"], _verdict(check), "", "", f"{100 * check['sinkage_error']:+.2f}",
                       f"{100 * check['torque_error']:+.2f}", f"{1e3 * check['solve_seconds']:.1f}",
                       f"{check['seconds']:.2f}")
    print_table(checks, console)
    for check in [report["analytic"], *report["grid"]]:
        for problem in check.get("problems", []):
            console.print(f"[{'yellow' if check.get('skipped') else 'red'}]{check['check']}: {problem}")
    console.print(("[green]all checks passed" if report["ok"] else "[red]a check failed: see above")
                  + f" ({report['seconds']:.1f} s)")


def _verdict(check: dict) -> str:
    if check.get("skipped"):
        return "[yellow]skipped"
    return "[green]ok" if check["ok"] else "[red]FAILED"
