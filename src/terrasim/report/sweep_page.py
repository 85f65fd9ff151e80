"""The report page of a sweep folder: what was swept, its results as one row per scenario and model (units in the
headers), its derived tables, and the plots of terrasim.sweep.plot (drawn in a scratch copy of the folder's tables,
so the sweep folder is left as it was)."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pandas as pd

from terrasim import __version__, io
from terrasim.errors import InputError
from terrasim.report import html
from terrasim.report.quantities import sweep_header
from terrasim.sweep.spec import DERIVED
from terrasim.sweep.store import MANIFEST_VERSION

MAX_ROWS = 1000  # rows of the results table on the page; results.parquet holds them all
BOOKKEEPING = ("output", "value", "chunk", "seconds")  # columns of the long table that are not a scenario's


def read_sweep(folder: str | Path) -> dict:
    """The manifest, results and derived tables of a finished sweep; a missing file, another format version or an
    unfinished sweep is an ``InputError`` that says which."""
    folder = Path(folder)
    manifest = io.read_json(folder / "manifest.json", "sweep folder", "a sweep's manifest (JSON)")
    version = manifest.get("format_version") if isinstance(manifest, dict) else None
    if version != MANIFEST_VERSION:
        raise InputError("sweep folder", str(folder), f"format version {MANIFEST_VERSION} (this folder is version "
                         f"{version})")
    if not manifest.get("complete"):
        raise InputError("sweep folder", str(folder), "a finished sweep (manifest.json says it is not complete; "
                         "terrasim sweep --resume finishes it)")
    if not (folder / "results.parquet").is_file():
        raise InputError("sweep folder", str(folder), "a finished sweep; missing: results.parquet")
    def read(path: Path) -> pd.DataFrame:
        return io.read_checked(path, pd.read_parquet, "sweep folder", f"a sweep table ({path.name})")

    return {"manifest": manifest, "results": read(folder / "results.parquet"),
            "derived": {name: read(folder / f"{name}.parquet") for name in DERIVED
                        if (folder / f"{name}.parquet").is_file()}}


def sweep_page(folder: str | Path) -> str:
    folder = Path(folder)
    sweep = read_sweep(folder)
    manifest, wide = sweep["manifest"], scenario_table(sweep["results"])
    fixed = [column for column in wide.columns if column not in ("scenario", "model", "status")
             and column in _axes(sweep["results"]) and wide[column].nunique(dropna=False) == 1]
    shown = wide.drop(columns=fixed)
    rows = shown.head(MAX_ROWS)
    table = [html.table([sweep_header(c) for c in shown.columns], rows.astype(object).to_numpy().tolist(),
                         scroll=True)]
    if len(shown) > MAX_ROWS:
        table.insert(0, html.notice(f"The first {MAX_ROWS} of {len(shown)} rows; results.parquet holds them all."))
    sections = [html.section("Sweep", _about(manifest))]
    if fixed:
        sections.append(html.section("Values common to every scenario", html.table(
            ["quantity", "value"], [[sweep_header(c), wide[c].iloc[0]] for c in fixed])))
    sections.append(html.section("Results: one row per scenario and model", *table))
    for name, derived in sweep["derived"].items():
        derived = derived.drop(columns=[c for c in fixed if c in derived])  # listed once, above
        sections.append(html.section(f"Derived: {name}", html.table(
            [sweep_header(c) for c in derived.columns], derived.astype(object).to_numpy().tolist(), scroll=True)))
    sections.append(html.section("Plots", _plots(folder)))
    spec = manifest.get("spec", {})
    lead = (f"{manifest['scenarios']} scenarios, {spec.get('kind', 'vehicle')} sweep of the scene "
            f"{manifest['scene']['name']}, models {', '.join(spec.get('models', []))}; this page by terrasim "
            f"{__version__} from {folder.resolve()}")
    return html.page(f"terrasim sweep: {manifest['scene']['name']}", lead, sections)


def _axes(results: pd.DataFrame) -> list[str]:
    return [c for c in results.columns if c not in BOOKKEEPING + ("scenario", "model", "status", "reason")]


def scenario_table(results: pd.DataFrame) -> pd.DataFrame:
    """The long table (scenario x model x output) as one row per scenario and model: its axes, status, one column
    per output and the reason where any row has one."""
    key = ["scenario", "model"]
    outputs = list(dict.fromkeys(results["output"]))
    attributes = results.drop_duplicates(key).set_index(key).drop(columns=[c for c in BOOKKEEPING if c in results])
    values = results.pivot(index=key, columns="output", values="value")[outputs]
    wide = attributes.join(values).reset_index()
    order = ["scenario"] + _axes(results) + ["model", "status"] + outputs
    if "reason" in wide and (wide["reason"].fillna("") != "").any():
        order.append("reason")
    return wide[order]


def _about(manifest: dict) -> str:
    spec = manifest.get("spec", {})
    rows = [["scene", manifest["scene"]["name"]], ["scenarios", manifest["scenarios"]],
            ["chunks", manifest.get("chunks_total")], ["executor", manifest.get("executor")],
            ["device", manifest.get("device")], ["backends", ", ".join(manifest.get("backends", []))],
            ["swept axes", ", ".join(spec.get("axes", {}))], ["outputs", ", ".join(spec.get("outputs") or [])],
            ["derived", ", ".join(spec.get("derived", [])) or "none"],
            ["status per scenario and model", ", ".join(f"{k}: {v}" for k, v in manifest.get("status", {}).items())],
            ["started", manifest.get("started")], ["finished", manifest.get("finished")]]
    return html.table(None, rows)


def _plots(folder: Path) -> str:
    """terrasim.sweep.plot's figures; where they cannot be drawn for this sweep (no derived table, a column they
    need), a one-line notice: the table above is the page's result."""
    from terrasim.sweep.plot import plot_sweep

    with tempfile.TemporaryDirectory(prefix="terrasim-report-") as scratch:
        for path in folder.iterdir():  # the tables and manifest, not the parts: what a plot may read
            if path.is_file() and path.suffix in (".parquet", ".json"):
                shutil.copy(path, scratch)
        try:
            drawn = plot_sweep(scratch)
        except InputError as error:
            return html.notice(f"No plots for this sweep: they need {error.accepted}.")
        except KeyError as error:
            return html.notice(f"No plots for this sweep: a column they need is missing ({error}).")
        except ValueError as error:
            return html.notice(f"No plots for this sweep: they could not be drawn ({error}).")
        return "".join(html.png(Path(path), Path(path).stem, Path(path).name) for path in drawn)
