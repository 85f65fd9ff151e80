"""The paper run behind ``terrasim paper``: studies, figures, claims, report, and the single wheel, in one folder."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from terrasim import io
from terrasim.analytic import DEFAULT_OPTIONS, WheelOptions
from terrasim.paper.claims import claims_table, evaluate
from terrasim.paper.figures import write_figures
from terrasim.paper.report import report_markdown
from terrasim.paper.studies import Resolution, run_studies, task_count
from terrasim.scene import load_soil, load_vehicle
from terrasim.vehicle.studies import Study
from terrasim.vehicle.wheel_model import AnalyticWheelModel


def paper_study(options: WheelOptions = DEFAULT_OPTIONS, vehicle: str = "muro1997") -> Study:
    """The paper's vehicle on the front (loose) and rear (compacted) soils of Table 1, analytic wheels."""
    car = load_vehicle(vehicle)
    return Study(car, AnalyticWheelModel(load_soil("front"), car.front_wheel, options),
                 AnalyticWheelModel(load_soil("rear"), car.rear_wheel, options))


def default_workers() -> int:
    return max(1, min(4, os.cpu_count() or 1))


def run_paper(out: Path, *, resolution: Resolution | str = "paper", workers: int | None = None,
              options: WheelOptions = DEFAULT_OPTIONS, show_progress: bool = True):
    """Write the whole paper into ``out`` (Figs 7-18, report.md, claims.csv): its studies at the paper's
    ``resolution`` or ``"quick"`` (coarser steps in e, slip and slope), on ``workers`` processes; returns (results,
    claims table, seconds)."""
    from terrasim.errors import InputError
    from terrasim.progress import Progress

    if isinstance(resolution, str):
        if resolution not in ("paper", "quick"):
            raise InputError("resolution", resolution, "paper or quick (or a Resolution)")
        resolution = Resolution.paper() if resolution == "paper" else Resolution.quick()

    workers = default_workers() if workers is None else workers
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    study = paper_study(options)
    started = time.perf_counter()
    with Progress("paper", total=task_count() + 3, units="parts", show=show_progress) as progress:
        advance = lambda name: progress.advance(detail=name)  # noqa: E731 - the part just done
        results = run_studies(study, resolution, workers=workers, progress=advance)
        for name, table in results.tables().items():
            io.write_csv(out / f"{name}.csv", table)
        write_figures(out, results)
        advance("figures")
        claims = claims_table(evaluate(results, study))
        io.write_csv(out / "claims.csv", claims)
        advance("claims")
        _write_wheel(out / "wheel", study, resolution)
        advance("single wheel")
    seconds = time.perf_counter() - started
    readings = (f"force angle {options.force_angle}, vertical balance {options.vertical_balance}, slip sinkage "
                f"{'SS1 (added to the sinkage)' if options.slip_sinkage else 'off'}, rear wheel R1 (rear soil on the rut)")
    io.write_text(out / "report.md", report_markdown(claims, results, seconds=seconds, workers=workers, readings=readings))
    return results, claims, seconds


def _write_wheel(folder: Path, study: Study, resolution: Resolution) -> None:
    from terrasim.curves import wheel_curves, write_wheel_outputs

    model = study.front_model
    slips = resolution.slips()
    load = study.vehicle.weight / (2 * study.vehicle.wheels_per_axle)
    table, solutions = wheel_curves(model.soil, model.wheel, load, slips, -slips, model.options)
    write_wheel_outputs(folder, table, solutions, f"{model.soil.name}, W = {load:.0f} N per wheel")


__all__ = ["run_paper", "paper_study", "np"]
