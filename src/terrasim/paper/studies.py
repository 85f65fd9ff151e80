"""Every study of the paper, run once: the tables behind Figs 7-18, e_opt, beta_max and the effect of H.

``run_studies`` returns a ``PaperResults`` that the figures, the claims and the report read; nothing there
recomputes physics. Independent studies run in worker processes when ``workers > 1``.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import multiprocessing
import time

import numpy as np
import pandas as pd

from terrasim.gc_guard import collections_on_this_thread
from terrasim.vehicle import studies
from terrasim.vehicle.geometry import BRAKING_LAYOUTS, DRIVING_LAYOUTS, STABLE_ECCENTRICITY, Layout
from terrasim.vehicle.studies import BRAKING_SKID, PAPER_OPTIMUM, PAPER_PULL_HEIGHT, PAPER_SLOPE, Study


@dataclasses.dataclass(frozen=True)
class Resolution:
    """Grid sizes of the studies. ``paper()`` is the full run; ``quick()`` a coarse one for tests."""

    eccentricity_step: float = 0.01
    slip_step: float = 0.01
    slope_count: int = 25
    pull_heights: tuple = (0.0, 0.10, 0.20, 0.30, 0.35, 0.40, 0.50, 0.60)

    @classmethod
    def paper(cls) -> "Resolution":
        return cls()

    @classmethod
    def quick(cls) -> "Resolution":
        return cls(eccentricity_step=0.05, slip_step=0.05, slope_count=7, pull_heights=(0.0, 0.35, 0.60))

    def eccentricities(self) -> np.ndarray:
        """[-0.3, 0.3] on the step, with the stability bounds +-1/6 and the paper's -0.10 always included."""
        grid = np.round(np.arange(-0.30, 0.30 + 1e-9, self.eccentricity_step), 10)
        return np.unique(np.concatenate([grid, [-STABLE_ECCENTRICITY, STABLE_ECCENTRICITY, -0.10]]))

    def slips(self) -> np.ndarray:
        return np.round(np.arange(0.0, 0.40 + 1e-9, self.slip_step), 10)


@dataclasses.dataclass
class PaperResults:
    """Tables (SI) and scalars of the whole paper run."""

    tdmax_vs_eccentricity: pd.DataFrame
    traction_vs_slip: pd.DataFrame
    tb20_vs_eccentricity: pd.DataFrame
    braking_vs_skid: pd.DataFrame
    tdmax_vs_slope: pd.DataFrame
    tb20_vs_slope: pd.DataFrame
    tb20_vs_slope_our_optimum: pd.DataFrame
    pull_height_effect: pd.DataFrame
    optimum_driving: dict
    optimum_braking: dict
    beta_max_paper_optimum: dict
    beta_max_our_optimum: dict
    seconds: dict

    def tables(self) -> dict[str, pd.DataFrame]:
        """The study tables under their CSV names."""
        return {
            "traction_vs_slip": self.traction_vs_slip,
            "tdmax_vs_eccentricity": self.tdmax_vs_eccentricity,
            "tdmax_vs_slope": self.tdmax_vs_slope,
            "braking_vs_skid": self.braking_vs_skid,
            "tb20_vs_eccentricity": self.tb20_vs_eccentricity,
            "tb20_vs_slope": self.tb20_vs_slope,
            "tb20_vs_slope_our_optimum": self.tb20_vs_slope_our_optimum,
            "pull_height_effect": self.pull_height_effect,
        }


# Each task is a module-level function so worker processes can run it.
def _tdmax_vs_eccentricity(study, resolution):
    return studies.tdmax_vs_eccentricity(study, resolution.eccentricities())


def _tb20_vs_eccentricity(study, resolution):
    return studies.braking_effort_vs_eccentricity(study, resolution.eccentricities())


def _traction_vs_slip(study, resolution):
    return studies.effort_curves(study, DRIVING_LAYOUTS, PAPER_SLOPE, resolution.slips())


def _braking_vs_skid(study, resolution):
    return studies.effort_curves(study, BRAKING_LAYOUTS, -PAPER_SLOPE, -resolution.slips())


def _tdmax_vs_slope(study, resolution):
    return studies.tdmax_vs_slope(study, np.linspace(0.0, np.pi / 12, resolution.slope_count))


def _tb20_vs_slope(study, resolution, eccentricity=None):
    return studies.braking_effort_vs_slope(study, np.linspace(-np.pi / 12, 0.0, resolution.slope_count), eccentricity)


def _pull_height_effect(study, resolution):
    return studies.pull_height_effect(study, np.asarray(resolution.pull_heights))


def _beta_max(study, resolution, layout, eccentricity):
    return studies.maximum_slope(study, layout, eccentricity)


TASKS = {
    "tdmax_vs_eccentricity": _tdmax_vs_eccentricity,
    "tb20_vs_eccentricity": _tb20_vs_eccentricity,
    "traction_vs_slip": _traction_vs_slip,
    "braking_vs_skid": _braking_vs_skid,
    "tdmax_vs_slope": _tdmax_vs_slope,
    "tb20_vs_slope": _tb20_vs_slope,
    "pull_height_effect": _pull_height_effect,
}


def _timed(task, *args):
    started = time.perf_counter()
    result = task(*args)
    return result, time.perf_counter() - started


def _run(jobs: dict, workers: int, progress, results: dict, seconds: dict) -> None:
    """Run ``{name: (task, args)}``, in worker processes when ``workers > 1``."""
    if workers > 1 and len(jobs) > 1:
        # spawned, not forked: a fork of a process that already holds a CUDA context (Taichi or Warp on the GPU,
        # e.g. in the test suite) crashes in the child when the inherited context is torn down
        context = multiprocessing.get_context("spawn")
        with collections_on_this_thread(), \
                concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = {pool.submit(_timed, task, *args): name for name, (task, args) in jobs.items()}
            for future in concurrent.futures.as_completed(futures):
                name = futures[future]
                results[name], seconds[name] = future.result()
                if progress:
                    progress(name)
        return
    for name, (task, args) in jobs.items():
        results[name], seconds[name] = _timed(task, *args)
        if progress:
            progress(name)


def run_studies(study: Study, resolution: Resolution = Resolution.paper(), *, workers: int = 1,
                progress=None) -> PaperResults:
    """Run every study; ``progress(name)`` is called as each finishes.

    Phase 1 runs the sweeps (figures at the paper's e_opt, and the e sweeps that give ours); phase 2 what needs our
    e_opt: beta_max there, and T_B-20 against slope at our braking optimum (where the paper's lifts an axle off).
    """
    results, seconds = {}, {}
    jobs = {name: (task, (study, resolution)) for name, task in TASKS.items()}
    for layout in DRIVING_LAYOUTS:
        jobs[f"beta_max_{layout.value}"] = (_beta_max, (study, resolution, layout, PAPER_OPTIMUM[layout]))
    _run(jobs, workers, progress, results, seconds)

    optimum_driving = studies.optimum_eccentricity(results["tdmax_vs_eccentricity"], "max_tractive_effort_N")
    optimum_braking = studies.optimum_eccentricity(results["tb20_vs_eccentricity"], "effective_braking_effort_N",
                                                   minimise=True)
    jobs = {f"beta_max_ours_{layout.value}": (_beta_max, (study, resolution, layout, optimum_driving[layout.value]))
            for layout in DRIVING_LAYOUTS}
    jobs["tb20_vs_slope_our_optimum"] = (_tb20_vs_slope, (study, resolution, optimum_braking))
    _run(jobs, workers, progress, results, seconds)
    return PaperResults(
        tdmax_vs_eccentricity=results["tdmax_vs_eccentricity"],
        traction_vs_slip=results["traction_vs_slip"],
        tb20_vs_eccentricity=results["tb20_vs_eccentricity"],
        braking_vs_skid=results["braking_vs_skid"],
        tdmax_vs_slope=results["tdmax_vs_slope"],
        tb20_vs_slope=results["tb20_vs_slope"],
        tb20_vs_slope_our_optimum=results["tb20_vs_slope_our_optimum"],
        pull_height_effect=results["pull_height_effect"],
        optimum_driving=optimum_driving,
        optimum_braking=optimum_braking,
        beta_max_paper_optimum={layout.value: results[f"beta_max_{layout.value}"] for layout in DRIVING_LAYOUTS},
        beta_max_our_optimum={layout.value: results[f"beta_max_ours_{layout.value}"] for layout in DRIVING_LAYOUTS},
        seconds=seconds,
    )


def task_count() -> int:
    """Number of progress steps ``run_studies`` reports."""
    return len(TASKS) + 2 * len(DRIVING_LAYOUTS) + 1


__all__ = ["Resolution", "PaperResults", "run_studies", "task_count", "Layout", "PAPER_PULL_HEIGHT", "BRAKING_SKID"]
