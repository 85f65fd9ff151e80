"""Soil identification: fit soil constants to measured wheel curves by least squares with gradients.

Measured curves: one row per operating point, SI columns ``slip`` and at least one of ``effective_force`` [N],
``sinkage`` [m], ``torque`` [N m]; optional ``load`` [N], ``width`` and ``radius`` [m] per row (several loads or
wheel widths in one file). The model is the analytic wheel (sensitivities by finite differences) or the grid wheel
(Warp's tape and the implicit-function theorem); SciPy's ``least_squares`` fits the logarithms of the constants, so
they stay positive and the covariance reads as relative uncertainty.

Each kind of measurement is scaled by its own root-mean-square, so forces and sinkages weigh alike. The uncertainty
is the Gauss-Newton covariance s^2 (J^T J)^-1 at the fit, s^2 the residual variance. Constants the data cannot tell
apart are named: with one wheel width, for instance, k_c and k_phi enter only as k_c/b + k_phi.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from terrasim.analytic import Soil, Wheel, WheelOptions
from terrasim.analytic.sensitivity import SOIL_PARAMETERS
from terrasim.analytic.wheel import STATUS_OK
from terrasim.errors import InputError

MEASURED = ("effective_force", "sinkage", "torque")
DEFAULT_FIT = ("k_c", "k_phi", "n", "friction", "shear_rate")
IDENTIFIABLE_STD = 0.5  # a constant with a relative standard deviation above this is reported as not identifiable
CORRELATED = 0.995


@dataclasses.dataclass
class Curves:
    """Measured operating points, validated."""

    table: pd.DataFrame
    measured: tuple  # which of MEASURED the file has
    skipped: tuple = ()  # (where, value, accepted) of each row left out (``skip_bad_rows``)

    @property
    def count(self) -> int:
        return int(sum(self.table[name].notna().sum() for name in self.measured))


def read_curves(path, load=None, wheel: Wheel | None = None, skip_bad_rows: bool = False) -> Curves:
    """Read and check a curve file (SI columns: ``slip`` [-], at least one of ``effective_force`` [N], ``sinkage``
    [m], ``torque`` [N m]; optional ``load`` [N], ``width`` and ``radius`` [m]); ``load`` and ``wheel`` fill the
    columns a file does not have. A bad value is
    named by its line in the file (``curves.csv line 7: slip = 1.5``), as an editor numbers the lines."""
    try:
        # every cell as its text (a value is shown as written); only an empty cell is missing, "nan" is a value
        table = pd.read_csv(path, comment="#", dtype=str, keep_default_na=False, na_values=[""])
        text = Path(path).read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        raise InputError("curves", str(path), "an existing CSV file") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as error:
        raise InputError("curves", str(path), f"a CSV file ({error})") from None
    return check_curves(table, load, wheel, source=str(path), lines=_data_lines(text, len(table)),
                        skip_bad_rows=skip_bad_rows)


def _data_lines(text: str, rows: int) -> list[int] | None:
    """The file's line number of each data row: the lines pandas reads (not blank, not a comment) after the header;
    None where they do not add up (a quoted field across lines): the rows are then numbered instead."""
    lines = [number for number, line in enumerate(text.splitlines(), start=1) if line.split("#", 1)[0].strip()]
    return lines[1:] if len(lines) == rows + 1 else None


def check_curves(table: pd.DataFrame, load=None, wheel: Wheel | None = None, source: str = "curves",
                 lines: list[int] | None = None, skip_bad_rows: bool = False) -> Curves:
    """Check measured curves (a file's, or a table's); returns them with the SI columns as numbers.

    An empty cell of a measured column means "not measured there" (the row's other measurements count); any other
    value that is not a finite number in its range (``nan``, ``inf``, ``lots``, a slip of 1.5) is an ``InputError``
    naming the row (``lines[k]``, the file's line, else ``row k + 1``), the column and the value, unless
    ``skip_bad_rows``: such rows are then left out, and listed in ``Curves.skipped``."""
    table = table.copy()
    table.columns = [str(c).strip() for c in table.columns]
    if "slip" not in table.columns:
        raise InputError(f"{source}: columns", list(table.columns), "a 'slip' column and one of " + ", ".join(MEASURED))
    measured = tuple(name for name in MEASURED if name in table.columns)
    if not measured:
        raise InputError(f"{source}: columns", list(table.columns), "at least one of " + ", ".join(MEASURED))
    defaults = {"load": load, "width": wheel.width if wheel else None, "radius": wheel.radius if wheel else None}
    for name, value in defaults.items():
        if name not in table.columns:
            if value is None:
                raise InputError(f"{source}: {name}", "missing", f"a '{name}' column or the --{name} option")
            table[name] = value
    table = table.reset_index(drop=True)
    columns = ("slip", "load", "width", "radius", *measured)
    numbers = {name: pd.to_numeric(table[name].map(_stripped), errors="coerce") for name in columns}
    problems = {}  # row -> (where, value, accepted) of its first bad value
    for row in range(len(table)):
        for name in columns:
            problem = _problem(name, table[name].iloc[row], numbers[name].iloc[row])
            if problem is not None:
                where = f"{source} line {lines[row]}" if lines is not None else f"{source} row {row + 1}"
                problems[row] = (f"{where}: {name}", *problem)
                break
    if problems and not skip_bad_rows:
        raise InputError(*problems[min(problems)])
    kept = [row for row in range(len(table)) if row not in problems]
    for name in columns:
        table[name] = numbers[name]
    return Curves(table.iloc[kept].reset_index(drop=True), measured, tuple(problems[row] for row in sorted(problems)))


def _stripped(value):
    return value.strip() if isinstance(value, str) else value


# the accepted interval of each column that has one (the measured columns take any finite number)
_RANGES = {"slip": ("in (-1, 1)", lambda v: -1.0 < v < 1.0), "load": ("> 0", lambda v: v > 0.0),
           "width": ("> 0", lambda v: v > 0.0), "radius": ("> 0", lambda v: v > 0.0)}


def _problem(name: str, text, number) -> tuple[object, str] | None:
    """(value as shown, accepted) when a cell is bad, else None. An empty cell is bad only where a value is needed."""
    if pd.isna(text) or (isinstance(text, str) and not text.strip()):
        return None if name in MEASURED else ("empty", "a number (SI)")
    if not np.isfinite(number):  # no number (shown as written: 'lots'), or not a finite one (nan, inf)
        unreadable = np.isnan(number) and str(text).strip().lower() != "nan"
        return (_stripped(text) if unreadable else float(number)), "a finite number (SI)"
    if name in _RANGES and not _RANGES[name][1](float(number)):
        return float(number), _RANGES[name][0]
    return None


@dataclasses.dataclass
class WheelModelFactory:
    """Builds the model's predictions: ``predict(soil, curves) -> {measured: array}`` and their sensitivities."""

    kind: str = "analytic"
    options: WheelOptions = dataclasses.field(default_factory=WheelOptions)
    backend: object = None
    cell_fraction: int = 25  # grid: cell size R / cell_fraction

    def groups(self, curves: Curves):
        keys = curves.table[["radius", "width"]].drop_duplicates().itertuples(index=False)
        for radius, width in keys:
            rows = np.flatnonzero(((curves.table["radius"] == radius) & (curves.table["width"] == width)).to_numpy())
            yield Wheel(radius=float(radius), width=float(width)), rows

    def evaluate(self, soil: Soil, curves: Curves, parameters, with_gradient: bool):
        """(predictions {name: (rows,)}, sensitivities {name: {parameter: (rows,)}} or None, statuses)."""
        count = len(curves.table)
        predictions = {name: np.full(count, np.nan) for name in curves.measured}
        gradients = {name: {p: np.full(count, np.nan) for p in parameters} for name in curves.measured}
        status = np.full(count, STATUS_OK, dtype=object)
        for wheel, rows in self.groups(curves):
            load = curves.table["load"].to_numpy()[rows]
            slip = curves.table["slip"].to_numpy()[rows]
            solution, model = self._solve(soil, wheel, load, slip)
            status[rows] = np.asarray(solution.status, dtype=object).reshape(-1)
            for name in curves.measured:
                predictions[name][rows] = np.asarray(getattr(solution, name), dtype=float).reshape(-1)
            if with_gradient:
                sens = model.sensitivities(solution, parameters, curves.measured)
                for name in curves.measured:
                    for p in parameters:
                        gradients[name][p][rows] = np.asarray(sens[name][p], dtype=float).reshape(-1)
        return predictions, (gradients if with_gradient else None), status

    def _solve(self, soil, wheel, load, slip):
        if self.kind == "analytic":
            from terrasim.vehicle.wheel_model import AnalyticWheelModel

            model = AnalyticWheelModel(soil, wheel, self.options)
            return model.solve(load, slip), model
        from terrasim.kernels.grid_wheel import flat_patch_wheel

        model = flat_patch_wheel(self.backend, soil, wheel, wheel.radius / self.cell_fraction, self.options)
        return model.solve(load, slip), model


def identify(curves: Curves, start: Soil, parameters=DEFAULT_FIT, model: WheelModelFactory | str | None = None,
             max_evaluations: int = 200, progress=None) -> dict:
    """Least-squares fit of ``parameters`` (names of ``Soil`` fields) from ``start``; returns the report. The
    ``model``: ``"analytic"`` (Muro's wheel, the default), ``"grid"`` (the grid wheel, Warp on the CPU) or a
    ``WheelModelFactory``. ``progress(count)`` after each model evaluation (with or without sensitivities)."""
    parameters = tuple(parameters)
    if not parameters:
        raise InputError("--fit", "", "at least one soil constant: " + ", ".join(SOIL_PARAMETERS))
    if len(set(parameters)) < len(parameters):
        raise InputError("--fit", ",".join(parameters), "each soil constant once")
    for name in parameters:
        if name not in SOIL_PARAMETERS:
            raise InputError("--fit", name, "soil constants: " + ", ".join(SOIL_PARAMETERS))
        if getattr(start, name) <= 0.0:
            raise InputError(f"start.{name}", getattr(start, name), "> 0 (constants are fitted in log space)")
    if curves.count <= len(parameters):
        raise InputError("curves", f"{curves.count} measured values",
                         f"more than the {len(parameters)} constants fitted ({', '.join(parameters)})")
    model = _model_factory(model)
    measured = {name: curves.table[name].to_numpy(dtype=float) for name in curves.measured}
    scale = {name: float(np.sqrt(np.nanmean(values ** 2))) or 1.0 for name, values in measured.items()}
    present = {name: np.isfinite(values) for name, values in measured.items()}
    counter = {"evaluations": 0, "jacobians": 0}
    cache = {}

    def soil_at(theta):
        return start.replace(**{name: float(np.exp(t)) for name, t in zip(parameters, theta)})

    def evaluate(theta, with_gradient):
        key = (tuple(np.round(theta, 15)), with_gradient)
        if key not in cache:
            counter["jacobians" if with_gradient else "evaluations"] += 1
            if progress:
                progress(counter["evaluations"] + counter["jacobians"])
            cache.clear()
            cache[key] = model.evaluate(soil_at(theta), curves, parameters, with_gradient)
        return cache[key]

    def residuals(theta):
        predictions, _, status = evaluate(theta, False)
        # a point that did not solve, or solved to no finite value, weighs as a large miss
        parts = [np.nan_to_num(np.where(status == STATUS_OK, (predictions[n] - measured[n]) / scale[n], 1e3),
                               nan=1e3, posinf=1e3, neginf=-1e3)[present[n]] for n in curves.measured]
        return np.concatenate(parts)

    def jacobian(theta):
        _, gradients, status = evaluate(theta, True)
        values = np.exp(theta)
        columns = []
        for k, p in enumerate(parameters):
            # no finite derivative (e.g. a sinkage of 0, where the power law's slope is not finite): no direction
            column = [np.nan_to_num(np.where(status == STATUS_OK, gradients[n][p] * values[k] / scale[n], 0.0),
                                    nan=0.0, posinf=0.0, neginf=0.0)[present[n]] for n in curves.measured]
            columns.append(np.concatenate(column))
        return np.stack(columns, axis=1)

    theta0 = np.log([getattr(start, name) for name in parameters])
    started = time.perf_counter()
    try:
        fit = least_squares(residuals, theta0, jac=jacobian, method="trf", x_scale=1.0, max_nfev=max_evaluations,
                            bounds=(theta0 - np.log(100.0), theta0 + np.log(100.0)))
        converged, reason, theta = bool(fit.success) and fit.status > 0, str(fit.message), fit.x
    except InputError as error:  # a trial soil outside the domain of the laws
        converged, reason, theta = False, f"a trial soil left the laws' domain: {error}", theta0
        fit = None
    final_soil = soil_at(theta)
    predictions, _, status = model.evaluate(final_soil, curves, parameters, False)
    r = residuals(theta)
    J = jacobian(theta)
    report = _uncertainty(J, r, parameters, theta, curves)
    report.update(
        converged=converged and bool(np.all(status == STATUS_OK)),
        reason=reason if np.all(status == STATUS_OK) else f"{reason}; some points did not solve: {sorted(set(status))}",
        soil=final_soil, start=start, parameters=parameters, model=model.kind,
        rms_residual=float(np.sqrt(np.mean(r ** 2))), scale=scale, evaluations=counter["evaluations"],
        jacobians=counter["jacobians"], seconds=time.perf_counter() - started,
        predictions=_predictions(curves, measured, predictions, status),
    )
    return report


def _predictions(curves: Curves, measured: dict, predictions: dict, status) -> pd.DataFrame:
    """Each operating point: its conditions, the measured and the fitted values, the solve's status."""
    table = curves.table
    return pd.DataFrame({**{name: table[name] for name in ("slip", "load", "width", "radius")},
                         **{f"{n}_measured": measured[n] for n in curves.measured},
                         **{f"{n}_fitted": predictions[n] for n in curves.measured}, "status": status})


def _uncertainty(J, r, parameters, theta, curves) -> dict:
    """Relative standard deviations and correlations from the Gauss-Newton covariance; the combinations the data
    cannot resolve (near-null directions of J^T J)."""
    dof = max(len(r) - len(parameters), 1)
    variance = float(np.sum(r ** 2) / dof)
    _, singular, vt = np.linalg.svd(J, full_matrices=False)
    tolerance = singular[0] * 1e-8 if singular.size else 0.0
    # the pseudo-inverse over the directions the data resolve; a constant with weight in a direction they do not
    # resolve has no finite uncertainty
    resolved = singular > tolerance
    if variance > 0:
        resolved &= np.sqrt(variance) / np.maximum(singular, 1e-300) <= IDENTIFIABLE_STD
    inverse = np.where(resolved, 1.0 / np.maximum(singular, 1e-300) ** 2, 0.0)
    covariance = (vt.T * inverse) @ vt * variance
    std = np.sqrt(np.clip(np.diag(covariance), 0.0, np.inf))
    unresolved = []
    for k in np.flatnonzero(~resolved):
        weights = vt[k]
        involved = np.abs(weights) > 0.2
        std = np.where(involved, np.inf, std)
        names = [parameters[i] for i in np.argsort(-np.abs(weights)) if involved[i]]
        unresolved.append({"combination": {parameters[i]: float(weights[i]) for i in range(len(parameters))
                                           if involved[i]}, "names": names})
    with np.errstate(invalid="ignore", divide="ignore"):
        finite = np.where(np.isfinite(std) & (std > 0), std, np.nan)
        correlation = covariance / np.outer(finite, finite)
    widths = sorted(set(curves.table["width"]))
    notes = []
    for item in unresolved:
        names = set(item["names"])
        if {"k_c", "k_phi"} <= names and len(widths) == 1:
            values = dict(zip(parameters, np.exp(theta)))
            modulus = values["k_c"] / widths[0] + values["k_phi"]
            notes.append(f"k_c and k_phi enter only as k_c/b + k_phi at the one wheel width b = {widths[0]:g} m "
                         f"(fitted: {modulus:.4g} N m^-(n+2)): curves at a second width separate them")
        else:
            notes.append("the data constrain only a combination of " + ", ".join(item["names"]))
    return {
        "values": {name: float(np.exp(t)) for name, t in zip(parameters, theta)},
        "relative_std": {name: float(s) for name, s in zip(parameters, std)},  # std of log(value)
        "correlation": {a: {b: float(correlation[i, j]) if np.isfinite(correlation[i, j]) else None
                            for j, b in enumerate(parameters)} for i, a in enumerate(parameters)},
        "identifiable": {name: bool(np.isfinite(s) and s <= IDENTIFIABLE_STD) for name, s in zip(parameters, std)},
        "unresolved": unresolved, "notes": notes, "residual_std": float(np.sqrt(variance)),
    }


def _model_factory(model) -> WheelModelFactory:
    if model is None or isinstance(model, WheelModelFactory):
        return model or WheelModelFactory()
    if model not in ("analytic", "grid"):
        raise InputError("--model", model, "analytic or grid")
    factory = WheelModelFactory(kind=model)
    if model == "grid":
        from terrasim.kernels.registry import get_backend

        factory.backend = get_backend("warp")
    return factory


def soil_toml(soil: Soil, description: str) -> str:
    """A soil file (SI units) that scenes and ``terrasim wheel --soil`` read."""
    return "\n".join([
        f'name = "{soil.name}"', f'description = "{description}"', 'units = "SI"', "",
        "[loading]", f"k_c = {soil.k_c!r}", f"k_phi = {soil.k_phi!r}", f"n = {soil.n!r}", "",
        "[unloading]", f"k_c = {soil.k_c_unload!r}", f"k_phi = {soil.k_phi_unload!r}", f"n = {soil.n_unload!r}", "",
        "[shear]", f"m_c = {soil.cohesion!r}", f"m_f = {soil.friction!r}", f"a = {soil.shear_rate!r}", "",
        "[slip_sinkage]", f"c0 = {soil.slip_sinkage_coefficient!r}", f"c1 = {soil.slip_sinkage_pressure_exponent!r}",
        f"c2 = {soil.slip_sinkage_slippage_exponent!r}", ""])


def synthetic_curves(soil: Soil, wheel_widths=(0.10,), loads=(1470.0,), radius: float = 0.15,
                     slips=np.round(np.arange(-0.30, 0.401, 0.05), 3), noise: float = 0.02, seed: int = 0,
                     options: WheelOptions | None = None) -> pd.DataFrame:
    """Curves made by the analytic wheel with multiplicative Gaussian noise (for tests and demonstrations)."""
    from terrasim.analytic import solve_wheel

    rng = np.random.default_rng(seed)
    rows = []
    for width in wheel_widths:
        for load in loads:
            solution = solve_wheel(soil, Wheel(radius=radius, width=width), load, np.asarray(slips, dtype=float),
                                   options or WheelOptions())
            for k, slip in enumerate(slips):
                row = {"slip": float(slip), "load": load, "width": width, "radius": radius}
                for name in MEASURED:
                    row[name] = float(solution.__dict__[name][k]) * (1.0 + noise * rng.standard_normal())
                rows.append(row)
    return pd.DataFrame(rows)


__all__ = ["identify", "read_curves", "check_curves", "synthetic_curves", "Curves", "WheelModelFactory"]
