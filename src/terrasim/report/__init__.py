"""``terrasim report``: one self-contained HTML page of a run folder or a sweep folder, every picture and the video
inside it, for a browser (no network, no other file)."""

from __future__ import annotations

from pathlib import Path

from terrasim import io
from terrasim.errors import InputError
from terrasim.simulation.outputs import RUN_FILES

REPORT_NAME = "report.html"


def report_path(folder: str | Path, out: str | Path | None) -> Path:
    """Where the page goes: ``out`` (an .html file, not a folder) or FOLDER/report.html."""
    if out is None:
        return Path(folder) / REPORT_NAME
    out = Path(out)
    if out.is_dir():
        raise InputError("--out", str(out), "an .html file to write (this path is a folder)")
    if out.suffix.lower() not in (".html", ".htm"):
        raise InputError("--out", str(out), "a file ending in .html")
    return out


def folder_kind(folder: str | Path) -> str:
    """``"sweep"`` (its manifest.json) or ``"run"`` (any of a run's files: the run's reader names what is missing)."""
    folder = Path(folder)
    accepted = "a folder written by terrasim run (summary.json, ...) or terrasim sweep (manifest.json)"
    if not folder.is_dir():
        raise InputError("report folder", str(folder), accepted + "; this folder does not exist")
    if (folder / "manifest.json").is_file():
        return "sweep"
    if any((folder / name).is_file() for name in RUN_FILES + ("checkpoint.npz",)):
        return "run"
    raise InputError("report folder", str(folder), accepted + "; this folder holds neither")


def write_report(folder: str | Path, out: str | Path | None = None, world: int | None = None) -> Path:
    """Write the page of a run or sweep folder (or, with ``world``, of that world of a traverse sweep, default
    FOLDER/report-world-ID.html) and return its path; every input error is raised before anything is drawn or
    written."""
    if world is not None:
        from terrasim.sweep.traverse import world_folder

        folder, out = world_folder(folder, world), out or Path(folder) / f"report-world-{world}.html"
    from terrasim.report.run_page import run_page
    from terrasim.report.sweep_page import sweep_page

    target = report_path(folder, out)
    page = sweep_page(folder) if folder_kind(folder) == "sweep" else run_page(folder)
    io.write_text(target, page)
    return target
